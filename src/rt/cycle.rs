//! The cycle's pacing: a fixed rate on absolute deadlines, or triggered by
//! the sensor frames with a deadline as the timeout.
//!
//! ## Fixed rate (`[cycle] trigger = "deadline"`, the default)
//!
//! Deadlines lie on a fixed grid (`next += period`), so the cycle never drifts.
//! A wake-up later than a whole period is an *overrun*. What happens to the
//! deadlines that passed meanwhile is the caller's policy, `max_catch_up`:
//! up to that many past deadlines are still served, back to back (a plant must
//! simulate every period; a controller may serve one late cycle to keep its
//! rate), and any beyond are *skipped* — never served in a burst. With
//! `max_catch_up = 0` every passed deadline is skipped.
//! [`advance`] is the pure rule; [`Ticker`] applies it to the monotonic clock.
//!
//! ## Sensor-triggered (`[cycle] trigger = "sensor"`)
//!
//! The cycle waits on the socket (the daemon's ppoll, no busy loop) for the
//! frames that complete a sample (one corner: its sensor frame; the whole
//! car: every corner's sensor data of the period; with the slower frame of
//! the period when one is due and used, `CycleCore::sample_complete`) and ticks at once, so the
//! command follows the sample within its compute time instead of at a fixed
//! phase. Other frames that arrive meanwhile are delivered without
//! triggering. [`TriggerWindow`] is the pure rule of when the next cycle may
//! and must come, phase-locked to the sensor:
//!
//! - after a cycle on a sample received at `t`, the *timeout* is `t + 1.5 T`
//!   (`T` the period): a frame up to half a period late or early still
//!   falls in its own period, so jitter does not flip frames between
//!   periods; without a complete sample by then the cycle ticks at the
//!   timeout, and again every period (`advance`, with `max_catch_up`) while
//!   none comes. A missing frame thus yields one cycle in its place (ticks at
//!   `0, 1.5 T, 2 T, 3 T`: as many as the fixed rate's), a sender that stops
//!   leaves the cycle ticking at the control rate, so the supervisor's
//!   sensor timeout and fail-safe fire as in the fixed-rate mode (at the
//!   first cycle after the timeout, at most a period later);
//! - a cycle never comes earlier than `t + T / 2` (the *hold-off*): two
//!   frames in one period are served one after the other, half a period
//!   apart at least, so a babbling sender cannot drive the cycle beyond
//!   twice its rate; a sample that completes sooner waits for the hold-off.
//!
//! The rate is the sender's (one cycle per sample; a sender slightly faster
//! or slower than `rate_hz` is followed, never timed out, while its period
//! stays within 1.5 T). *Lateness* of a triggered cycle is its wake-up
//! minus when it was due: the kernel receive time of the frame that
//! completed the sample (or the hold-off, if later); of a timeout cycle, its
//! wake-up minus the timeout. An *overrun* is, as in the fixed-rate mode, a
//! cycle a whole period or more after it was due. [`SensorPace`] keeps the
//! window and these counters; the daemon does the waiting.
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

/// When the next sensor-triggered cycle may and must come (module doc). Pure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TriggerWindow {
    /// A sample complete before this is served at this time (the hold-off), ns.
    pub not_before_ns: i64,
    /// Without a complete sample the cycle ticks at this deadline, ns.
    pub timeout_ns: i64,
}

/// What started a sensor-triggered cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Served {
    /// A complete sample.
    Sample {
        /// Kernel receive time of the frame that completed it, ns
        /// (CLOCK_MONOTONIC): when the cycle was due (or the hold-off).
        trigger_rx_ns: i64,
        /// Receive time of the sample the cycle uses (the newest one; the
        /// full car: its oldest corner's), ns: the phase of the next window.
        sample_rx_ns: i64,
    },
    /// The window's timeout, without a complete sample.
    Timeout,
}

impl TriggerWindow {
    /// The window before any sample: no hold-off, the timeout one period
    /// after `now_ns`.
    pub fn first(now_ns: i64, period_ns: i64) -> Self {
        Self {
            not_before_ns: i64::MIN,
            timeout_ns: now_ns + period_ns,
        }
    }

    /// When a cycle on a sample completed by a frame received at
    /// `trigger_rx_ns` is due: at once, or at the hold-off.
    pub fn due_ns(&self, trigger_rx_ns: i64) -> i64 {
        trigger_rx_ns.max(self.not_before_ns)
    }

    /// The window after a cycle started by `served` that woke at `woke_ns`:
    /// `(next window, timeout deadlines skipped)`. After a sample received
    /// at `t` the timeout grid is `t + T/2 + k T` (the first `t + 1.5 T`),
    /// after a timeout the grid carries on; passed deadlines follow
    /// [`advance`] with `max_catch_up`.
    pub fn next(
        self,
        served: Served,
        period_ns: i64,
        woke_ns: i64,
        max_catch_up: u64,
    ) -> (Self, u64) {
        match served {
            Served::Sample { sample_rx_ns, .. } => {
                let not_before_ns = sample_rx_ns + period_ns / 2;
                let (timeout_ns, skip) = advance(not_before_ns, period_ns, woke_ns, max_catch_up);
                (
                    Self {
                        not_before_ns,
                        timeout_ns,
                    },
                    skip,
                )
            }
            Served::Timeout => {
                let (timeout_ns, skip) = advance(self.timeout_ns, period_ns, woke_ns, max_catch_up);
                (
                    Self {
                        not_before_ns: self.not_before_ns,
                        timeout_ns,
                    },
                    skip,
                )
            }
        }
    }
}

/// The sensor-triggered pacing: its [`TriggerWindow`] and the counters of
/// [`Ticker`] (overruns, skipped timeouts), plus how the cycles started.
/// The waiting (socket and core) is the caller's.
#[derive(Debug, Clone)]
pub struct SensorPace {
    period_ns: i64,
    max_catch_up: u64,
    window: TriggerWindow,
    skipped_pending: u64,
    overruns: u64,
    skipped: u64,
    triggered: u64,
    timeouts: u64,
}

impl SensorPace {
    /// The first timeout one period from now; `max_catch_up` as for [`Ticker`].
    pub fn new(period_ns: i64, max_catch_up: u64) -> Self {
        assert!(period_ns > 0, "period must be positive");
        Self {
            period_ns,
            max_catch_up,
            window: TriggerWindow::first(clock::monotonic_ns(), period_ns),
            skipped_pending: 0,
            overruns: 0,
            skipped: 0,
            triggered: 0,
            timeouts: 0,
        }
    }

    /// The window the next cycle waits in.
    pub fn window(&self) -> TriggerWindow {
        self.window
    }

    /// Cycles a whole period or more after they were due.
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// Timeout deadlines skipped (not served) since start.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Cycles started by a complete sample.
    pub fn triggered(&self) -> u64 {
        self.triggered
    }

    /// Cycles started by the timeout.
    pub fn timeouts(&self) -> u64 {
        self.timeouts
    }

    /// A cycle started by `served` woke at `woke_ns`: its [`Wake`] (the
    /// deadline is when it was due), and the next window.
    pub fn serve(&mut self, served: Served, woke_ns: i64) -> Wake {
        let due_ns = match served {
            Served::Sample { trigger_rx_ns, .. } => {
                self.triggered += 1;
                self.window.due_ns(trigger_rx_ns)
            }
            Served::Timeout => {
                self.timeouts += 1;
                self.window.timeout_ns
            }
        };
        if woke_ns - due_ns >= self.period_ns {
            self.overruns += 1;
        }
        let skipped = self.skipped_pending;
        let (next, skip) = self
            .window
            .next(served, self.period_ns, woke_ns, self.max_catch_up);
        self.window = next;
        self.skipped_pending = skip;
        self.skipped += skip;
        Wake {
            deadline_ns: due_ns,
            woke_ns,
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

    const T: i64 = 1_000;

    /// A sample received (and completing) at `t`.
    fn sample(t: i64) -> Served {
        Served::Sample {
            trigger_rx_ns: t,
            sample_rx_ns: t,
        }
    }

    /// Serves the sensor frames at `frames` (receive times, ascending) from
    /// `window` up to `until`, as the daemon does: a frame completes a
    /// sample; a cycle comes at the frame (or the hold-off) if that is
    /// before the timeout, else at the timeout. Cycles wake when due.
    /// Returns the cycle times and whether each was a sample's.
    fn run(frames: &[i64], mut window: TriggerWindow, until: i64) -> Vec<(i64, bool)> {
        let mut cycles = Vec::new();
        let mut next = frames.iter().copied().peekable();
        loop {
            let (at, served) = match next.peek() {
                Some(&f) if f < window.timeout_ns => {
                    next.next();
                    // Frames queued by then are read in the same cycle.
                    let due = window.due_ns(f);
                    let mut last = f;
                    while let Some(&g) = next.peek().filter(|&&g| g <= due) {
                        last = g;
                        next.next();
                    }
                    (
                        due,
                        Served::Sample {
                            trigger_rx_ns: f,
                            sample_rx_ns: last,
                        },
                    )
                }
                _ => (window.timeout_ns, Served::Timeout),
            };
            if at > until {
                return cycles;
            }
            cycles.push((at, matches!(served, Served::Sample { .. })));
            window = window.next(served, T, at, 0).0;
        }
    }

    /// Frames every `every_ns` from 300 ns on (before the first timeout at
    /// 1 000 ns), plus `jitter_ns[k % len]` each.
    fn frames(n: i64, every_ns: i64, jitter_ns: &[i64]) -> Vec<i64> {
        (0..n)
            .map(|k| 300 + k * every_ns + jitter_ns[k as usize % jitter_ns.len()])
            .collect()
    }

    fn times(c: &[(i64, bool)]) -> Vec<i64> {
        c.iter().map(|&(t, _)| t).collect()
    }

    #[test]
    fn on_time_frames_trigger_every_cycle_and_the_timeout_stays_half_a_period_behind() {
        let w = TriggerWindow::first(0, T);
        assert_eq!(w.timeout_ns, T);
        assert_eq!(w.due_ns(300), 300, "no hold-off before the first sample");
        let (w, skip) = w.next(sample(300), T, 320, 0);
        assert_eq!(skip, 0);
        assert_eq!(
            w,
            TriggerWindow {
                not_before_ns: 800,
                timeout_ns: 1_800
            }
        );
        // The next frame one period later is served at once.
        assert_eq!(w.due_ns(1_300), 1_300);
        // Frames every period, with up to ±0.2 T jitter: every one triggers,
        // at its receive time.
        let f = frames(100, T, &[0, 200, -200, 100]);
        let c = run(&f, TriggerWindow::first(0, T), 100 * T);
        assert_eq!(times(&c), f);
        assert!(c.iter().all(|&(_, s)| s));
    }

    #[test]
    fn a_missing_frame_gives_one_timeout_cycle_in_its_place() {
        // Frames at 0.3 T, 1.3 T, ... 9.3 T without the one at 4.3 T.
        let f: Vec<i64> = frames(10, T, &[0])
            .into_iter()
            .filter(|&t| t != 4_300)
            .collect();
        let c = run(&f, TriggerWindow::first(0, T), 9_300);
        assert_eq!(
            times(&c),
            [300, 1_300, 2_300, 3_300, 4_800, 5_300, 6_300, 7_300, 8_300, 9_300]
        );
        assert_eq!(c.iter().filter(|&&(_, s)| !s).count(), 1);
        assert!(!c[4].1, "the cycle at 4.8 T is the timeout's");
    }

    #[test]
    fn two_frames_in_one_period_are_served_half_a_period_apart() {
        // The frame of 2.3 T comes 0.45 T late, the one of 3.3 T 0.4 T early.
        let f = [300, 1_300, 2_750, 2_900, 4_300, 5_300];
        let c = run(&f, TriggerWindow::first(0, T), 5_300);
        assert_eq!(times(&c), [300, 1_300, 2_750, 3_250, 4_300, 5_300]);
        assert!(c.iter().all(|&(_, s)| s), "one cycle per sample: {c:?}");
        // Both queued when the cycle wakes: one cycle, phased on the newer one.
        let w = TriggerWindow::first(0, T).next(sample(300), T, 300, 0).0;
        let (w, _) = w.next(
            Served::Sample {
                trigger_rx_ns: 1_200,
                sample_rx_ns: 1_250,
            },
            T,
            1_260,
            0,
        );
        assert_eq!((w.not_before_ns, w.timeout_ns), (1_750, 2_750));
        // More than half a period late: the timeout comes first, then the
        // frame, then the next one after the hold-off.
        let f = [300, 1_300, 3_100, 3_350, 4_300];
        let c = run(&f, TriggerWindow::first(0, T), 4_300);
        assert_eq!(
            c,
            [
                (300, true),
                (1_300, true),
                (2_800, false),
                (3_100, true),
                (3_600, true),
                (4_300, true)
            ]
        );
        // A babbling sender (every T/10) drives the cycle at 2x the rate at most.
        let f = frames(100, T / 10, &[0]);
        let c = run(&f, TriggerWindow::first(0, T), 10 * T);
        assert!(c.windows(2).all(|p| p[1].0 - p[0].0 >= T / 2), "{c:?}");
        assert!(c.len() <= 21, "{}", c.len());
    }

    #[test]
    fn a_sender_that_stops_leaves_the_rate_and_one_that_comes_back_takes_over() {
        // Frames until 2.3 T, none until 8.0 T, then every period again.
        let f: Vec<i64> = [300, 1_300, 2_300]
            .into_iter()
            .chain((0..4).map(|k| 8_000 + k * T))
            .collect();
        let c = run(&f, TriggerWindow::first(0, T), 11_000);
        assert_eq!(
            times(&c),
            [300, 1_300, 2_300, 3_800, 4_800, 5_800, 6_800, 7_800, 8_000, 9_000, 10_000, 11_000]
        );
        // While the sender is gone: a cycle every period (the supervisor's
        // timeout runs at the control rate).
        assert!(c[3..8].iter().all(|&(_, s)| !s));
        assert!(c[8..].iter().all(|&(_, s)| s));
        // Nothing at all from the start: the timeout grid of the fixed rate.
        let c = run(&[], TriggerWindow::first(0, T), 5 * T);
        assert_eq!(times(&c), [1_000, 2_000, 3_000, 4_000, 5_000]);
        assert!(c.iter().all(|&(_, s)| !s));
    }

    #[test]
    fn a_sender_slightly_faster_or_slower_is_followed_without_timeouts() {
        for every_ns in [950, 990, 1_010, 1_050, 1_400] {
            let f = frames(200, every_ns, &[0]);
            let c = run(&f, TriggerWindow::first(0, T), *f.last().unwrap());
            assert_eq!(times(&c), f, "sender period {every_ns}");
            assert!(c.iter().all(|&(_, s)| s), "sender period {every_ns}");
        }
        // One slower than 1.5 T is timed out between its frames, each of
        // which still starts a cycle.
        let f = frames(10, 1_600, &[0]);
        let c = run(&f, TriggerWindow::first(0, T), *f.last().unwrap());
        assert_eq!(c.iter().filter(|&&(_, s)| !s).count(), 9);
        assert_eq!(c.iter().filter(|&&(_, s)| s).count(), 10);
    }

    #[test]
    fn a_late_triggered_cycle_counts_and_catches_up_like_the_ticker() {
        let mut p = SensorPace::new(T, 0);
        p.window = TriggerWindow::first(0, T);
        // Due at 500, woke 1.2 T later: an overrun.
        let w = p.serve(sample(500), 1_700);
        assert_eq!((w.deadline_ns, w.late_ns(), w.skipped), (500, 1_200, 0));
        assert_eq!(p.overruns(), 1);
        // The timeout grid 1 000 + k T: 2 000 is still ahead.
        assert_eq!(p.window().timeout_ns, 2_000);
        // A timeout served 3.5 periods late: three skipped, as the ticker.
        let w = p.serve(Served::Timeout, 5_500);
        assert_eq!((w.deadline_ns, w.skipped), (2_000, 0));
        assert_eq!(
            (p.window().timeout_ns, p.skipped(), p.overruns()),
            (6_000, 3, 2)
        );
        let w = p.serve(Served::Timeout, 6_010);
        assert_eq!((w.skipped, w.late_ns()), (3, 10));
        // The hold-off makes an early sample due later.
        let w = p.serve(sample(6_100), 6_110);
        assert_eq!(w.deadline_ns, 6_100);
        assert_eq!(p.window().due_ns(6_300), 6_600);
        let w = p.serve(sample(6_300), 6_610);
        assert_eq!((w.deadline_ns, w.late_ns()), (6_600, 10));
        assert_eq!((p.triggered(), p.timeouts()), (3, 2));
    }
}
