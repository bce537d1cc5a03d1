//! The HIL plant's real-time loop, shared by the quarter car ([`Bench`])
//! and the full car ([`FullBench`]): one bench period per wall-clock period
//! on absolute deadlines, on a CAN socket.
//!
//! Before its first step the loop listens to the controller's valve
//! commands for a moment and puts its own deadlines half a period after
//! their phase ([`crate::phase`]), so that the controller ticks between each
//! sample and the plant's next step, as in the offline lockstep (`free_running`
//! starts at once on an arbitrary phase instead). A warm-up period comes
//! first (the process's first timed wake-up can be late; its lateness is
//! reported). Each period it drains the socket into the bench's valve
//! driver, advances the bench and sends the frames it sampled. Late
//! wake-ups are caught up (up to [`MAX_CATCH_UP`] periods behind), so
//! simulated time keeps pace with the wall clock; the rest is counted
//! ([`Timing`]).
//!
//! The lockstep seen from the plant: the newest valve command a step applies
//! must have arrived after the plant's previous sample went out, or it
//! answers an older sample and the loop runs a period behind the offline
//! simulation (`stale_command_steps`; a command that arrives after the
//! wake-up it was meant for shows only here: on the bus it is still before
//! the next sample).
use crate::bench::{Bench, BenchStats};
use crate::fullsim::FullBench;
use hps::protocol::{self, Frame};
use hps::rt::bus::CanBus;
use hps::rt::clock;
use hps::rt::cycle::Ticker;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};

/// Periods a late plant catches up at once (200 ms at 1 kHz).
pub const MAX_CATCH_UP: u64 = 200;

/// Commands measured for the phase.
const ALIGN_COMMANDS: usize = 32;

/// What the real-time loop needs of a bench.
pub trait RtBench {
    /// The CAN ID of the valve commands the bench's driver takes (the one
    /// the receive filter passes and the phase is measured on).
    fn command_id(&self) -> u32;
    /// A frame from the bus.
    fn on_frame(&mut self, frame: &Frame);
    /// Advance one period and hand each frame it sampled to `send`.
    fn step(&mut self, send: &mut dyn FnMut(&Frame));
    /// Whether the scenario is over.
    fn done(&self) -> bool;
    /// Simulated time, s.
    fn time_s(&self) -> f64;
    /// The bench's counts.
    fn stats(&self) -> BenchStats;
}

impl RtBench for Bench {
    fn command_id(&self) -> u32 {
        protocol::ID_VALVE_COMMAND_BASE + self.corner().index() as u32
    }
    fn on_frame(&mut self, frame: &Frame) {
        Bench::on_frame(self, frame)
    }
    fn step(&mut self, send: &mut dyn FnMut(&Frame)) {
        let out = self.advance();
        send(&out.sensors);
        if let Some(p) = &out.pressures {
            send(p);
        }
    }
    fn done(&self) -> bool {
        Bench::done(self)
    }
    fn time_s(&self) -> f64 {
        Bench::time_s(self)
    }
    fn stats(&self) -> BenchStats {
        Bench::stats(self)
    }
}

impl RtBench for FullBench {
    fn command_id(&self) -> u32 {
        protocol::ID_VALVE_COMMANDS
    }
    fn on_frame(&mut self, frame: &Frame) {
        FullBench::on_frame(self, frame)
    }
    fn step(&mut self, send: &mut dyn FnMut(&Frame)) {
        let out = self.advance();
        send(&out.sensors);
        if let Some(v) = &out.vehicle {
            send(v);
        }
    }
    fn done(&self) -> bool {
        FullBench::done(self)
    }
    fn time_s(&self) -> f64 {
        FullBench::time_s(self)
    }
    fn stats(&self) -> BenchStats {
        FullBench::stats(self)
    }
}

/// The plant's alignment to the controller (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Alignment {
    /// Phase of the controller's commands on the period grid, ns.
    pub controller_phase_ns: i64,
    /// Largest distance of one command's phase from it, ns.
    pub spread_ns: i64,
    /// Commands it was measured on.
    pub commands: usize,
}

/// How the loop runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopOptions {
    /// The period, ns.
    pub period_ns: i64,
    /// Start at once, without aligning to the controller.
    pub free_running: bool,
    /// How long to wait for commands to align to, s.
    pub align_timeout_s: f64,
}

/// What the loop measured of itself.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Timing {
    /// Periods stepped.
    pub periods: u64,
    /// Wake-ups later than a whole period.
    pub overruns: u64,
    /// Periods skipped (more than [`MAX_CATCH_UP`] behind).
    pub skipped: u64,
    /// Worst wake-up lateness after the first step, s.
    pub worst_late_s: f64,
    /// Lateness of the warm-up period's wake-up, s.
    pub warm_up_late_s: f64,
    /// Steps whose newest command arrived before the previous sample went
    /// out (see the module doc).
    pub stale_command_steps: u64,
    /// Wall-clock time from the first step to the last, s.
    pub wall_s: f64,
    /// Periods per wall-clock second.
    pub rate_hz: f64,
    /// Frames the socket refused.
    pub send_errors: u64,
    /// Mean time of one bench step, s.
    pub step_mean_s: f64,
    /// Longest bench step, s.
    pub step_max_s: f64,
}

/// Align (unless free-running), then run `bench` on `bus` until it is done
/// or `stop` is set. Returns the alignment (None: none was made) and the
/// loop's timing.
pub fn run(
    bus: &mut CanBus,
    bench: &mut dyn RtBench,
    opts: &LoopOptions,
    stop: &AtomicBool,
) -> (Option<Alignment>, Timing) {
    let period_ns = opts.period_ns;
    let cmd_id = bench.command_id();
    let phase = if opts.free_running {
        None
    } else {
        align(bus, bench, cmd_id, period_ns, opts.align_timeout_s)
    };
    match &phase {
        Some(p) => tracing::info!(
            controller_phase_us = p.controller_phase_ns as f64 / 1e3,
            spread_us = p.spread_ns as f64 / 1e3,
            commands = p.commands,
            "aligned: sampling half a period before the controller's tick"
        ),
        None if !opts.free_running => tracing::warn!(
            timeout_s = opts.align_timeout_s,
            "no valve commands to align to; free-running on an arbitrary phase"
        ),
        None => {}
    }
    // The first deadline from a clock read after the log lines above (a
    // write to a slow log file must not eat into the first period).
    let mut ticker = match &phase {
        Some(p) => Ticker::starting_at(
            crate::phase::first_deadline(
                clock::monotonic_ns(),
                period_ns,
                p.controller_phase_ns,
                period_ns / 2,
            ),
            period_ns,
            MAX_CATCH_UP,
        ),
        None => Ticker::new(period_ns, MAX_CATCH_UP),
    };
    let mut t = Timing::default();
    let mut step_sum_ns = 0i64;
    let mut step_max_ns = 0i64;
    let mut worst_late_ns = 0i64;
    // A warm-up period: the process's first timed wake-up came up to 0.7 ms
    // late in the VM (the first step then ran on the controller's previous
    // tick), the second one is on time. Its lateness is reported.
    let warm_up = ticker.wait();
    let first = ticker.wait();
    let mut wake = first;
    let mut newest_cmd_ns: Option<i64> = None;
    let mut sample_sent_ns: Option<i64> = None;
    loop {
        let real_minus_mono = clock::realtime_minus_monotonic_ns();
        while let Some(f) = bus.recv().unwrap_or(None) {
            if f.frame.id == cmd_id {
                newest_cmd_ns = Some(f.rx_monotonic_ns(real_minus_mono));
            }
            bench.on_frame(&f.frame);
        }
        if let (Some(sent), Some(cmd)) = (sample_sent_ns, newest_cmd_ns) {
            if cmd < sent {
                t.stale_command_steps += 1;
            }
        }
        let t_step = clock::monotonic_ns();
        let mut frames: [Option<Frame>; 2] = [None; 2];
        let mut n = 0;
        bench.step(&mut |f| {
            if let Some(slot) = frames.get_mut(n) {
                *slot = Some(*f);
            }
            n += 1;
        });
        let step_ns = clock::monotonic_ns() - t_step;
        step_sum_ns += step_ns;
        step_max_ns = step_max_ns.max(step_ns);
        t.periods += 1;
        sample_sent_ns = Some(clock::monotonic_ns());
        for f in frames.iter().flatten() {
            if bus.send(f).is_err() {
                t.send_errors += 1;
            }
        }
        if bench.done() || stop.load(Ordering::SeqCst) {
            break;
        }
        wake = ticker.wait();
        worst_late_ns = worst_late_ns.max(wake.late_ns());
    }
    t.wall_s = (wake.woke_ns - first.woke_ns) as f64 * 1e-9;
    t.rate_hz = if t.wall_s > 0.0 {
        (t.periods - 1) as f64 / t.wall_s
    } else {
        0.0
    };
    t.overruns = ticker.overruns();
    t.skipped = ticker.skipped();
    t.worst_late_s = worst_late_ns as f64 * 1e-9;
    t.warm_up_late_s = warm_up.late_ns() as f64 * 1e-9;
    t.step_mean_s = step_sum_ns as f64 * 1e-9 / t.periods.max(1) as f64;
    t.step_max_s = step_max_ns as f64 * 1e-9;
    (phase, t)
}

/// Listen to the controller's valve commands (handing each to the bench's
/// valve driver) until [`ALIGN_COMMANDS`] arrived or `timeout_s` passed,
/// and measure their phase.
fn align(
    bus: &mut CanBus,
    bench: &mut dyn RtBench,
    cmd_id: u32,
    period_ns: i64,
    timeout_s: f64,
) -> Option<Alignment> {
    let end_ns = clock::monotonic_ns() + (timeout_s * 1e9) as i64;
    let mut times = Vec::with_capacity(ALIGN_COMMANDS);
    while times.len() < ALIGN_COMMANDS && clock::monotonic_ns() < end_ns {
        let real_minus_mono = clock::realtime_minus_monotonic_ns();
        match bus.recv() {
            Ok(Some(f)) => {
                bench.on_frame(&f.frame);
                if f.frame.id == cmd_id {
                    times.push(f.rx_monotonic_ns(real_minus_mono));
                }
            }
            _ => clock::sleep_until_ns(clock::monotonic_ns() + 100_000),
        }
    }
    if times.len() < 4 {
        return None;
    }
    Some(Alignment {
        controller_phase_ns: crate::phase::phase_of(&times, period_ns)?,
        spread_ns: crate::phase::phase_spread_ns(&times, period_ns)?,
        commands: times.len(),
    })
}
