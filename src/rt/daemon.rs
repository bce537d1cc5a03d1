//! hpsd's real-time cycle: drain the socket, tick the core, send — on absolute
//! deadlines, in its own thread.
//!
//! The loop owns the [`CanBus`] and the [`Core`]. Each cycle it maps kernel
//! receive timestamps onto the core's monotonic time base, feeds every queued
//! frame to the core, ticks it, and sends the valve command (and the status
//! frame when due). Cycle statistics (wake-up lateness, sample age at use,
//! compute and send time) go into fixed-size histograms and are logged every
//! `summary_period_s`; nothing is logged per cycle above debug. When `stop` is
//! set the core's stop tick (neutral) is sent and the loop returns.
use super::bus::CanBus;
use super::clock;
use super::cycle::Ticker;
use super::realtime;
use super::stats::Histogram;
use crate::config::Config;
use crate::control::Core;
use crate::protocol::ControllerState;
use std::sync::atomic::{AtomicBool, Ordering};

/// Cycle statistics over a window (or the whole run).
#[derive(Debug, Clone, Default)]
pub struct CycleStats {
    /// Cycles run.
    pub cycles: u64,
    /// Wake-up lateness, ns.
    pub late: Histogram,
    /// Age of the sensor sample the tick used, ns.
    pub sample_age: Histogram,
    /// Wake-up to tick done (receive + control), ns.
    pub compute: Histogram,
    /// Time spent sending, ns.
    pub send: Histogram,
}

impl CycleStats {
    fn log(&self, what: &str, ticker: &Ticker, core: &Core, state: ControllerState) {
        let us = |h: &Histogram, q: f64| h.quantile_ns(q) as f64 / 1e3;
        let c = core.counters();
        tracing::info!(
            cycles = self.cycles,
            overruns = ticker.overruns(),
            skipped = ticker.skipped(),
            late_p50_us = us(&self.late, 0.5),
            late_p99_us = us(&self.late, 0.99),
            late_max_us = self.late.max_ns() as f64 / 1e3,
            age_p50_us = us(&self.sample_age, 0.5),
            age_p99_us = us(&self.sample_age, 0.99),
            compute_p99_us = us(&self.compute, 0.99),
            send_p99_us = us(&self.send, 0.99),
            rx_ok = c.ok,
            crc_errors = c.crc_errors,
            counter_repeats = c.counter_repeats,
            counter_jumps = c.counter_jumps,
            length_errors = c.length_errors,
            foreign_commands = c.foreign_commands,
            state = ?state,
            "{what}"
        );
    }
}

/// Seconds between cycle summaries in the log.
pub const SUMMARY_PERIOD_S: f64 = 10.0;

/// Run the cycle until `stop` is set; returns the whole-run statistics.
pub fn run_cycle(cfg: &Config, mut bus: CanBus, stop: &AtomicBool) -> CycleStats {
    for w in realtime::apply(&cfg.realtime) {
        tracing::warn!("{w}");
    }
    let mut core = Core::new(cfg.core);
    let period_ns = (1e9 / cfg.rate_hz).round() as i64;
    let mut ticker = Ticker::new(period_ns, cfg.max_catch_up);
    let t0 = clock::monotonic_ns();
    let to_s = |mono_ns: i64| (mono_ns - t0) as f64 * 1e-9;
    let mut last_state = ControllerState::Init;
    let mut total = CycleStats::default();
    let mut window = CycleStats::default();
    let mut window_start = t0;
    let mut worst_late_window_ns: i64 = 0;
    let (mut send_errors, mut recv_errors) = (0u64, 0u64);
    loop {
        let wake = ticker.wait();
        // Kernel receive timestamps are CLOCK_REALTIME: map them onto the
        // monotonic time base of the core.
        let mono = clock::monotonic_ns();
        let real_minus_mono = clock::realtime_ns() - mono;
        loop {
            match bus.recv() {
                Ok(Some(f)) => {
                    let rx_mono = (f.rx_realtime_ns - real_minus_mono).min(mono);
                    core.on_frame(to_s(rx_mono), f.id, f.payload());
                }
                Ok(None) => break,
                Err(e) => {
                    recv_errors += 1;
                    if recv_errors.is_power_of_two() {
                        tracing::warn!(error = %e, count = recv_errors, "CAN receive error");
                    }
                    break;
                }
            }
        }
        worst_late_window_ns = worst_late_window_ns.max(wake.late_ns());
        core.set_cycle_stats(
            ticker.overruns().min(u32::MAX as u64) as u32,
            worst_late_window_ns as f64 * 1e-9,
        );
        let now_ns = clock::monotonic_ns();
        let now_s = to_s(now_ns);
        let stopping = stop.load(Ordering::SeqCst);
        let tick = if stopping {
            core.stop(now_s)
        } else {
            core.tick(now_s)
        };
        let ticked_ns = clock::monotonic_ns();
        for f in std::iter::once(&tick.valve_frame).chain(tick.status_frame.as_ref()) {
            if let Err(e) = bus.send(f) {
                send_errors += 1;
                if send_errors.is_power_of_two() {
                    tracing::warn!(error = %e, count = send_errors, "CAN send error");
                }
            }
        }
        let sent_ns = clock::monotonic_ns();
        if tick.status_frame.is_some() {
            worst_late_window_ns = 0;
        }
        for s in [&mut total, &mut window] {
            s.cycles += 1;
            s.late.record(wake.late_ns());
            s.compute.record(ticked_ns - wake.woke_ns);
            s.send.record(sent_ns - ticked_ns);
            // Age of the sample the command was computed from (Active only).
            if let (ControllerState::Active, Some(rx)) = (tick.state, core.last_sensor_rx_s()) {
                s.sample_age.record(((now_s - rx) * 1e9) as i64);
            }
        }
        if tick.state != last_state {
            tracing::info!(from = ?last_state, to = ?tick.state, faults = tick.faults.0, t_s = now_s, "supervisor state");
            last_state = tick.state;
        }
        super::notify::LIVENESS.beat(tick.state);
        if stopping {
            total.log("neutral sent", &ticker, &core, tick.state);
            return total;
        }
        if (wake.woke_ns - window_start) as f64 * 1e-9 >= SUMMARY_PERIOD_S {
            window.log("cycle summary", &ticker, &core, tick.state);
            window = CycleStats::default();
            window_start = wake.woke_ns;
        }
    }
}
