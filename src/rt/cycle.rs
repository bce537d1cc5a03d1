//! A fixed-rate cycle on absolute deadlines.
//!
//! Deadlines lie on a fixed grid (`next += period`), so the cycle never drifts.
//! A wake-up later than a whole period is an *overrun*. What happens to the
//! deadlines that passed meanwhile is the caller's policy, `max_catch_up`:
//! up to that many past deadlines are still served, back to back (a plant must
//! simulate every period; a controller may serve one late cycle to keep its
//! rate), and any beyond are *skipped* — never served in a burst. With
//! `max_catch_up = 0` every passed deadline is skipped.
//! [`advance`] is the pure rule; [`Ticker`] applies it to the monotonic clock.
use super::clock;

/// The deadline to serve after `deadline_ns`, given the wake-up at `woke_ns`:
/// `(next deadline, deadlines skipped)`. Past deadlines beyond
/// `max_catch_up` are skipped; the next deadline stays on the grid.
pub fn advance(deadline_ns: i64, period_ns: i64, woke_ns: i64, max_catch_up: u64) -> (i64, u64) {
    let next = deadline_ns + period_ns;
    if woke_ns < next {
        return (next, 0);
    }
    // Deadlines at or before the wake-up that have not been served.
    let behind = ((woke_ns - next) / period_ns + 1) as u64;
    let skip = behind.saturating_sub(max_catch_up);
    (next + skip as i64 * period_ns, skip)
}

/// One wake-up of the cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wake {
    /// The deadline this wake-up served, ns (CLOCK_MONOTONIC).
    pub deadline_ns: i64,
    /// When the thread actually woke, ns.
    pub woke_ns: i64,
    /// Deadlines skipped just before this one.
    pub skipped: u64,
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
    max_catch_up: u64,
    skipped_pending: u64,
    overruns: u64,
    skipped: u64,
}

impl Ticker {
    /// First deadline one period from now; `max_catch_up` as in the module doc.
    pub fn new(period_ns: i64, max_catch_up: u64) -> Self {
        assert!(period_ns > 0, "period must be positive");
        Self {
            period_ns,
            next_ns: clock::monotonic_ns() + period_ns,
            max_catch_up,
            skipped_pending: 0,
            overruns: 0,
            skipped: 0,
        }
    }

    /// First deadline at `first_ns` (CLOCK_MONOTONIC), then every period:
    /// a ticker that keeps a chosen phase to another one.
    pub fn starting_at(first_ns: i64, period_ns: i64, max_catch_up: u64) -> Self {
        Self {
            next_ns: first_ns,
            ..Self::new(period_ns, max_catch_up)
        }
    }

    /// Period, ns.
    pub fn period_ns(&self) -> i64 {
        self.period_ns
    }

    /// Wake-ups that came a whole period or more after their deadline.
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// Deadlines skipped (not served) since start.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Sleep until the next deadline and schedule the one after it.
    pub fn wait(&mut self) -> Wake {
        let deadline = self.next_ns;
        clock::sleep_until_ns(deadline);
        let woke = clock::monotonic_ns();
        if woke - deadline >= self.period_ns {
            self.overruns += 1;
        }
        let skipped = self.skipped_pending;
        let (next, skip) = advance(deadline, self.period_ns, woke, self.max_catch_up);
        self.next_ns = next;
        self.skipped_pending = skip;
        self.skipped += skip;
        Wake {
            deadline_ns: deadline,
            woke_ns: woke,
            skipped,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_time_wakeups_step_by_one_period() {
        assert_eq!(advance(1_000, 100, 1_000, 0), (1_100, 0));
        assert_eq!(advance(1_000, 100, 1_099, 0), (1_100, 0));
    }

    #[test]
    fn without_catch_up_late_wakeups_skip_ahead_and_count() {
        // Woke exactly at the next deadline: that one is skipped.
        assert_eq!(advance(1_000, 100, 1_100, 0), (1_200, 1));
        // 3.5 periods late: three deadlines skipped, next on the grid.
        assert_eq!(advance(1_000, 100, 1_350, 0), (1_400, 3));
    }

    #[test]
    fn catch_up_serves_past_deadlines_up_to_the_limit() {
        // One period late with catch-up 1: the passed deadline is served now.
        assert_eq!(advance(1_000, 100, 1_150, 1), (1_100, 0));
        // 3.5 periods late with catch-up 1: two skipped, one served at once.
        assert_eq!(advance(1_000, 100, 1_350, 1), (1_300, 2));
        // A plant with a deep catch-up serves all of them.
        assert_eq!(advance(1_000, 100, 1_350, 100), (1_100, 0));
    }

    #[test]
    fn deadlines_stay_on_the_grid() {
        let mut d = 0;
        for woke in [5, 130, 260, 999, 1_001] {
            let (n, _) = advance(d, 100, woke.max(d), 0);
            assert_eq!(n % 100, 0);
            assert!(n > woke);
            d = n;
        }
    }

    #[test]
    fn ticker_holds_its_rate() {
        let mut t = Ticker::new(1_000_000, 0);
        let first = t.wait();
        let mut last = first;
        // The deadlines skipped between `first` and `last`: those before
        // each wake-up. (`Ticker::skipped` also counts the ones skipped
        // after `last`, if its wake-up was late.)
        let mut skipped = 0;
        for _ in 0..50 {
            last = t.wait();
            skipped += last.skipped;
        }
        assert_eq!(
            last.deadline_ns - first.deadline_ns,
            (50 + skipped as i64) * 1_000_000
        );
        assert_eq!(skipped + t.skipped_pending, t.skipped());
    }
}
