//! A fixed-rate cycle on absolute deadlines.
//!
//! `next += period` after each wake-up; a wake-up later than a whole period
//! counts the missed deadlines as overruns and skips ahead to the next deadline
//! in the future, so the cycle never drifts and never bursts to catch up.
//! [`advance`] is the pure rule; [`Ticker`] applies it to the monotonic clock.
use super::clock;

/// The next deadline after one taken at `deadline_ns` that woke at `woke_ns`,
/// and how many deadlines were missed entirely (overruns).
pub fn advance(deadline_ns: i64, period_ns: i64, woke_ns: i64) -> (i64, u64) {
    let next = deadline_ns + period_ns;
    if woke_ns < next {
        (next, 0)
    } else {
        let missed = (woke_ns - next) / period_ns + 1;
        (next + missed * period_ns, missed as u64)
    }
}

/// One wake-up of the cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wake {
    /// The deadline this wake-up served, ns (CLOCK_MONOTONIC).
    pub deadline_ns: i64,
    /// When the thread actually woke, ns.
    pub woke_ns: i64,
    /// Deadlines missed just before this one.
    pub missed: u64,
}

impl Wake {
    /// Lateness of the wake-up, ns (≥ 0).
    pub fn late_ns(&self) -> i64 {
        (self.woke_ns - self.deadline_ns).max(0)
    }
}

/// The fixed-rate ticker.
#[derive(Debug, Clone)]
pub struct Ticker {
    period_ns: i64,
    next_ns: i64,
    missed_pending: u64,
    overruns: u64,
}

impl Ticker {
    /// First deadline one period from now.
    pub fn new(period_ns: i64) -> Self {
        assert!(period_ns > 0, "period must be positive");
        Self {
            period_ns,
            next_ns: clock::monotonic_ns() + period_ns,
            missed_pending: 0,
            overruns: 0,
        }
    }

    /// Period, ns.
    pub fn period_ns(&self) -> i64 {
        self.period_ns
    }

    /// Deadlines missed since start.
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// Sleep until the next deadline and schedule the one after it.
    pub fn wait(&mut self) -> Wake {
        let deadline = self.next_ns;
        clock::sleep_until_ns(deadline);
        let woke = clock::monotonic_ns();
        let missed = self.missed_pending;
        let (next, skipped) = advance(deadline, self.period_ns, woke);
        self.next_ns = next;
        self.missed_pending = skipped;
        self.overruns += skipped;
        Wake {
            deadline_ns: deadline,
            woke_ns: woke,
            missed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_time_wakeups_step_by_one_period() {
        assert_eq!(advance(1_000, 100, 1_000), (1_100, 0));
        assert_eq!(advance(1_000, 100, 1_099), (1_100, 0));
    }

    #[test]
    fn late_wakeups_skip_ahead_and_count() {
        // Woke exactly at the next deadline: that one is missed.
        assert_eq!(advance(1_000, 100, 1_100), (1_200, 1));
        // 3.5 periods late: three deadlines missed, next on the grid.
        assert_eq!(advance(1_000, 100, 1_350), (1_400, 3));
    }

    #[test]
    fn deadlines_stay_on_the_grid() {
        let mut d = 0;
        for woke in [5, 130, 260, 999, 1_001] {
            let (n, _) = advance(d, 100, woke.max(d));
            assert_eq!(n % 100, 0);
            assert!(n > woke);
            d = n;
        }
    }

    #[test]
    fn ticker_holds_its_rate() {
        let mut t = Ticker::new(1_000_000);
        let first = t.wait();
        let mut last = first;
        for _ in 0..50 {
            last = t.wait();
        }
        let skipped: u64 = t.overruns();
        assert_eq!(
            last.deadline_ns - first.deadline_ns,
            (50 + skipped as i64) * 1_000_000
        );
    }
}
