//! hpsd's real-time cycle: drain the socket, tick the core, send — on absolute
//! deadlines or on each sensor sample, in its own thread.
//!
//! What starts a cycle is `[cycle] trigger` (see [`super::cycle`] for the
//! rules): `"deadline"` (the default), a [`Ticker`] on a fixed grid; or
//! `"sensor"`, where the cycle waits on the socket (ppoll with the
//! [`TriggerWindow`]'s absolute timeout on CLOCK_MONOTONIC; no busy loop, no
//! allocation), feeds every frame to the core as it arrives, and ticks as
//! soon as [`CycleCore::sample_complete`] (or at the timeout without one),
//! so the command goes out within its compute time of the sample. Lateness
//! of a triggered cycle is measured from the kernel receive time of the
//! frame that completed the sample. The statistics and the summary are the
//! same in both modes; `triggered` counts the cycles a sample started.
//!
//! The loop owns the [`CanBus`] and the core, a [`CycleCore`]: the
//! one-corner `Core` or, with `[can] corners = [0, 1, 2, 3]`, the
//! four-corner `CarCore` (its FD frames on the FD socket). Each cycle it maps kernel
//! receive timestamps onto the core's monotonic time base, feeds every queued
//! frame to the core, ticks it, and sends the valve command (and the status
//! frame when due). Cycle statistics (wake-up lateness, sample age at use,
//! compute and send time) go into fixed-size histograms and are logged every
//! `summary_period_s`; nothing is logged per cycle above debug. On request
//! (SIGUSR1 in hpsd) the cycle logs its counters since the start at once.
//! When `stop` is set the core's stop tick (neutral) is sent and the loop
//! returns.
//!
//! A lost bus never ends the loop. When the interface goes down (ENETDOWN),
//! disappears (ENODEV/ENXIO) or the controller goes bus-off, the socket is
//! dropped, the core keeps ticking without frames (its supervisor goes
//! fail-safe by its own timeout) with [`CycleCore::set_bus_fault`] set, and the
//! socket is reopened at most every [`REOPEN_INTERVAL_NS`] until the interface
//! is up and running again; the cycle that gets it back sends its status
//! (fail-safe, BUS_ERROR) before it reads the first frame. One warning when
//! the bus is lost, one info line when it is back; the failed attempts are only counted. A full transmit
//! queue (ENOBUFS) drops that frame and is counted.
//!
//! New tunables arrive through a bounded channel that the cycle polls with
//! `try_recv` (no blocking, no allocation) and are applied at the start of a
//! cycle with [`CycleCore::reconfigure`]. [`Reload::plan`] decides which parts of a
//! re-read configuration can be applied that way.
use super::bus::{CanBus, ErrorFrameCounts, LinkFault, Reopen};
use super::clock;
use super::cycle::{SensorPace, Served, Ticker, TriggerWindow};
use super::realtime;
use super::stats::Histogram;
use crate::config::{Config, Trigger};
use crate::control::faults::FaultEvent;
use crate::control::lqg::LqgGains;
use crate::control::supervisor::SupervisorConfig;
use crate::control::{CoreConfig, CycleCore};
use crate::protocol::ControllerState;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::sync::Arc;

/// Shortest time between two attempts to reopen a lost bus, ns.
pub const REOPEN_INTERVAL_NS: i64 = 100_000_000;

/// Apply hpsd's receive filter, warning (and running unfiltered) if refused.
fn filter(bus: &CanBus, ids: &[u32; 4]) {
    if let Err(e) = bus.accept_only(ids) {
        tracing::warn!(error = %e, "CAN receive filter refused; receiving all frames");
    }
}

/// The bus as the cycle sees it: a socket, or none while it is lost.
struct Link {
    /// The core's receive filter.
    ids: [u32; 4],
    iface: String,
    /// The socket carries CAN FD frames (reopened the same way).
    fd: bool,
    bus: Option<CanBus>,
    reopen: Reopen,
    lost_at_ns: i64,
    /// Error frames of sockets already closed.
    closed_errors: ErrorFrameCounts,
    outages: u64,
    no_buffers: u64,
    send_errors: u64,
    recv_errors: u64,
}

impl Link {
    fn new(bus: CanBus, ids: [u32; 4]) -> Self {
        filter(&bus, &ids);
        Self {
            ids,
            iface: bus.iface().to_string(),
            fd: bus.is_fd(),
            bus: Some(bus),
            reopen: Reopen::new(REOPEN_INTERVAL_NS),
            lost_at_ns: 0,
            closed_errors: ErrorFrameCounts::default(),
            outages: 0,
            no_buffers: 0,
            send_errors: 0,
            recv_errors: 0,
        }
    }

    fn error_frames(&self) -> ErrorFrameCounts {
        let mut c = self.closed_errors;
        if let Some(b) = &self.bus {
            c.add(&b.error_frames);
        }
        c
    }

    fn lose(&mut self, fault: LinkFault, now_ns: i64, core: &mut dyn CycleCore) {
        if let Some(b) = self.bus.take() {
            self.closed_errors.add(&b.error_frames);
        }
        self.outages += 1;
        self.lost_at_ns = now_ns;
        self.reopen.lost(now_ns);
        core.set_bus_fault(true);
        tracing::warn!(
            interface = %self.iface,
            error = %fault,
            outages = self.outages,
            retry_ms = REOPEN_INTERVAL_NS / 1_000_000,
            "CAN bus lost; running without frames (fail-safe) and reopening"
        );
    }

    /// Feed every queued frame to the core, receive times mapped from the
    /// kernel's CLOCK_REALTIME stamps onto the core's time base (monotonic
    /// ns since `t0_ns`, in s) with `real_minus_mono_ns`
    /// ([`clock::realtime_minus_monotonic_ns`]); after each frame
    /// `seen(core, rx_mono_ns)`.
    fn drain(
        &mut self,
        core: &mut dyn CycleCore,
        t0_ns: i64,
        real_minus_mono_ns: i64,
        mut seen: impl FnMut(&dyn CycleCore, i64),
    ) -> Drained {
        let Some(bus) = self.bus.as_mut() else {
            return Drained::Empty;
        };
        let mono = clock::monotonic_ns();
        let read = bus.recv_queued(|f| {
            let rx_mono = f.rx_monotonic_ns(real_minus_mono_ns).min(mono);
            core.on_frame((rx_mono - t0_ns) as f64 * 1e-9, &f.frame);
            seen(&*core, rx_mono);
        });
        match read {
            Ok(()) => Drained::Empty,
            Err(e) if e.needs_reopen() => Drained::Lost(e),
            Err(e) => {
                self.recv_errors += 1;
                if self.recv_errors.is_power_of_two() {
                    tracing::warn!(error = %e, count = self.recv_errors, "CAN receive error");
                }
                Drained::Error
            }
        }
    }

    /// While lost: reopen when an attempt is due and the interface is up.
    /// Returns whether the bus came back just now.
    fn poll_reopen(&mut self, now_ns: i64, core: &mut dyn CycleCore) -> bool {
        if self.bus.is_some() || !self.reopen.try_now(now_ns) {
            return false;
        }
        let Ok(bus) = CanBus::open_with(&self.iface, self.fd) else {
            return false;
        };
        filter(&bus, &self.ids);
        if !matches!(bus.link_up(), Ok(true)) {
            return false;
        }
        core.set_bus_fault(false);
        tracing::info!(
            interface = %self.iface,
            outage_s = (now_ns - self.lost_at_ns) as f64 * 1e-9,
            attempts = self.reopen.attempts(),
            "CAN bus back"
        );
        self.bus = Some(bus);
        true
    }
}

/// How a drain of the socket ended.
enum Drained {
    /// The queue is empty (or there is no socket).
    Empty,
    /// A receive error that does not need a reopen (counted).
    Error,
    /// The bus is lost.
    Lost(LinkFault),
}

/// What paces the cycle: `[cycle] trigger`.
enum Pace {
    /// A fixed rate on absolute deadlines.
    Deadline(Ticker),
    /// Each complete sensor sample, with a timeout.
    Sensor(SensorPace),
}

impl Pace {
    fn overruns(&self) -> u64 {
        match self {
            Pace::Deadline(t) => t.overruns(),
            Pace::Sensor(p) => p.overruns(),
        }
    }

    fn skipped(&self) -> u64 {
        match self {
            Pace::Deadline(t) => t.skipped(),
            Pace::Sensor(p) => p.skipped(),
        }
    }

    /// Cycles started by a sample (0 at a fixed rate).
    fn triggered(&self) -> u64 {
        match self {
            Pace::Deadline(_) => 0,
            Pace::Sensor(p) => p.triggered(),
        }
    }
}

/// Wait in `window` for the frames that complete a sample, feeding every
/// frame to the core as it comes: the sample (at the window's hold-off if
/// it came sooner), or the timeout. Waits with ppoll on the socket up to
/// the absolute timeout; without a socket (bus lost) or after a receive
/// error it sleeps to the timeout. A bus lost meanwhile is handled here.
///
/// Between the frame and the return nothing but its read (one recvmmsg,
/// which also tells the queue is empty) and the core's `on_frame`: the
/// clocks' offset is taken before the wait, and a sample past its hold-off
/// returns without a sleep.
fn wait_for_sample(
    window: TriggerWindow,
    link: &mut Link,
    core: &mut dyn CycleCore,
    t0_ns: i64,
) -> Served {
    let mut trigger_rx_ns = None;
    let mut real_minus_mono_ns = clock::realtime_minus_monotonic_ns();
    loop {
        let drained = link.drain(core, t0_ns, real_minus_mono_ns, |c, rx_ns| {
            if trigger_rx_ns.is_none() && c.sample_complete() {
                trigger_rx_ns = Some(rx_ns);
            }
        });
        if let Some(rx_ns) = trigger_rx_ns {
            // The sample's own time (the car: its oldest corner's), on the
            // monotonic clock, phases the next window.
            let sample_rx_ns = core
                .last_sensor_rx_s()
                .map_or(rx_ns, |s| t0_ns + (s * 1e9).round() as i64);
            // A receive time is past: only a later hold-off is slept to.
            let due_ns = window.due_ns(rx_ns);
            if due_ns > rx_ns {
                clock::sleep_until_ns(due_ns);
            }
            return Served::Sample {
                trigger_rx_ns: rx_ns,
                sample_rx_ns,
            };
        }
        let ready = match drained {
            Drained::Lost(e) => {
                link.lose(e, clock::monotonic_ns(), core);
                false
            }
            Drained::Error => false,
            Drained::Empty => match link.bus.as_ref() {
                Some(bus) => {
                    real_minus_mono_ns = clock::realtime_minus_monotonic_ns();
                    clock::wait_readable_until_ns(bus.raw_fd(), window.timeout_ns).unwrap_or(false)
                }
                None => false,
            },
        };
        if !ready {
            clock::sleep_until_ns(window.timeout_ns);
            return Served::Timeout;
        }
    }
}

/// Cycle statistics over a window (or the whole run).
#[derive(Debug, Clone, Default)]
pub struct CycleStats {
    /// Cycles run.
    pub cycles: u64,
    /// Wake-up lateness, ns.
    pub late: Histogram,
    /// Age of the sensor sample the tick used, ns (Active cycles).
    pub sample_age: Histogram,
    /// Largest age of a sample at its first use, ns: with the sensor frames
    /// at the control rate, below one period while the cycle keeps its phase
    /// to the sender (each sample used in the period it arrived in).
    pub fresh_age_max_ns: i64,
    /// Active cycles that used the same sample as the cycle before (no new
    /// sample arrived in between: a frame lost, late, or the sender gone).
    pub reused_samples: u64,
    /// Wake-up to tick done (receive + control), ns.
    pub compute: Histogram,
    /// Time spent sending, ns.
    pub send: Histogram,
}

impl CycleStats {
    /// Back to no cycles, in place: the histograms keep their memory (a new
    /// one allocates; this runs on the cycle thread).
    fn reset(&mut self) {
        // Every field named: a new one does not compile until it is reset.
        let CycleStats {
            cycles,
            late,
            sample_age,
            fresh_age_max_ns,
            reused_samples,
            compute,
            send,
        } = self;
        (*cycles, *fresh_age_max_ns, *reused_samples) = (0, 0, 0);
        for h in [late, sample_age, compute, send] {
            h.reset();
        }
    }

    fn log(
        &self,
        what: &str,
        pace: &Pace,
        core: &dyn CycleCore,
        link: &Link,
        state: ControllerState,
    ) {
        let us = |h: &Histogram, q: f64| h.quantile_ns(q) as f64 / 1e3;
        let c = core.counters();
        let e = link.error_frames();
        tracing::info!(
            cycles = self.cycles,
            overruns = pace.overruns(),
            skipped = pace.skipped(),
            triggered = pace.triggered(),
            late_p50_us = us(&self.late, 0.5),
            late_p99_us = us(&self.late, 0.99),
            late_max_us = self.late.max_ns() as f64 / 1e3,
            age_p50_us = us(&self.sample_age, 0.5),
            age_p99_us = us(&self.sample_age, 0.99),
            age_max_us = self.sample_age.max_ns() as f64 / 1e3,
            fresh_age_max_us = self.fresh_age_max_ns as f64 / 1e3,
            reused_samples = self.reused_samples,
            compute_p50_us = us(&self.compute, 0.5),
            compute_p99_us = us(&self.compute, 0.99),
            compute_max_us = self.compute.max_ns() as f64 / 1e3,
            send_p99_us = us(&self.send, 0.99),
            rx_ok = c.ok,
            crc_errors = c.crc_errors,
            counter_repeats = c.counter_repeats,
            counter_jumps = c.counter_jumps,
            length_errors = c.length_errors,
            format_errors = c.format_errors,
            foreign_commands = c.foreign_commands,
            bus_off_frames = e.bus_off,
            controller_error_frames = e.controller,
            other_error_frames = e.other,
            bus_outages = link.outages,
            bus_up = link.bus.is_some(),
            tx_no_buffers = link.no_buffers,
            tx_errors = link.send_errors,
            rx_errors = link.recv_errors,
            faults_latched = core.fault_memory().latched().0,
            state = ?state,
            "{what}"
        );
    }
}

/// Seconds between cycle summaries in the log.
pub const SUMMARY_PERIOD_S: f64 = 10.0;

/// The cycle thread's stack, bytes. With `lock_memory = true`, mlockall
/// makes every page of each thread's stack resident, so std's default of
/// 2 MiB would be 2 MiB of hpsd's footprint; the cycle (four corners with
/// the LQG included) touches a few tens of KiB.
pub const CYCLE_STACK_BYTES: usize = 256 * 1024;

/// Run the cycle of `core` (the one-corner `Core` or the four-corner
/// `CarCore`, as the configuration says) until `stop` is set; returns the
/// whole-run statistics.
/// `reload` carries new tunables (see the module doc). When `dump` is set
/// (hpsd's SIGUSR1) the cycle clears it and logs its counters since the
/// start (`counters`, the fields of the closing summary), so a test or an
/// operator can difference them around an event.
pub fn run_cycle(
    cfg: &Config,
    mut core: Box<dyn CycleCore + Send>,
    bus: CanBus,
    stop: &AtomicBool,
    dump: &AtomicBool,
    reload: &Receiver<Tunables>,
) -> CycleStats {
    for w in realtime::apply(&cfg.realtime) {
        tracing::warn!("{w}");
    }
    let core = core.as_mut();
    let mut link = Link::new(bus, core.rx_ids());
    let period_ns = (1e9 / cfg.rate_hz).round() as i64;
    let mut pace = match cfg.trigger {
        Trigger::Deadline => Pace::Deadline(Ticker::new(period_ns, cfg.max_catch_up)),
        Trigger::Sensor => Pace::Sensor(SensorPace::new(period_ns, cfg.max_catch_up)),
    };
    let t0 = clock::monotonic_ns();
    let to_s = |mono_ns: i64| (mono_ns - t0) as f64 * 1e-9;
    let mut last_state = ControllerState::Init;
    let mut total = CycleStats::default();
    let mut window = CycleStats::default();
    let mut window_start = t0;
    let mut worst_late_window_ns: i64 = 0;
    // Receive time of the sample the previous Active cycle used.
    let mut used_rx_s: Option<f64> = None;
    loop {
        // `sampled`: the wait just read the queue to its end (a sample).
        let (wake, sampled) = match &mut pace {
            Pace::Deadline(t) => (t.wait(), false),
            Pace::Sensor(p) => {
                let served = wait_for_sample(p.window(), &mut link, core, t0);
                let sampled = matches!(served, Served::Sample { .. });
                (p.serve(served, clock::monotonic_ns()), sampled)
            }
        };
        if let Ok(new) = reload.try_recv() {
            core.reconfigure(&new.core);
            if let Some(g) = &new.lqg {
                core.set_lqg_gains(g);
            }
            let c = &new.core;
            tracing::info!(
                kp = c.pid.kp,
                ki = c.pid.ki,
                kd = c.pid.kd,
                output_limit = c.pid.output_limit,
                integrator_limit = c.pid.integrator_limit,
                strategy = ?c.strategy,
                setpoint_m = c.setpoint_m,
                spool_limit = c.supervisor.spool_limit,
                sensor_timeout_s = c.supervisor.sensor_timeout_s,
                t_s = to_s(wake.woke_ns),
                "configuration applied"
            );
        }
        let mono = clock::monotonic_ns();
        // The cycle that gets the bus back sends before it receives: its
        // status frame (due at once) tells the bus the state the outage left.
        // After a sample the wait has just found the queue empty: the tick
        // follows at once, without another read.
        let reopened = link.poll_reopen(mono, core);
        if !reopened && !sampled {
            let real_minus_mono_ns = clock::realtime_minus_monotonic_ns();
            if let Drained::Lost(e) = link.drain(core, t0, real_minus_mono_ns, |_, _| {}) {
                link.lose(e, mono, core);
            }
        }
        let mut lost = None;
        worst_late_window_ns = worst_late_window_ns.max(wake.late_ns());
        core.set_cycle_stats(
            pace.overruns().min(u32::MAX as u64) as u32,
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
        let mut status_sent = false;
        if let Some(bus) = link.bus.as_ref() {
            for f in std::iter::once(&tick.valve_frame).chain(tick.status_frame.as_ref()) {
                match bus.send(f) {
                    Ok(()) => status_sent |= tick.status_frame.as_ref() == Some(f),
                    Err(LinkFault::NoBuffers) => {
                        link.no_buffers += 1;
                        if link.no_buffers == 1 {
                            tracing::warn!(
                                "CAN transmit queue full (ENOBUFS): frame dropped; further ones are counted"
                            );
                        }
                    }
                    Err(e) if e.needs_reopen() => {
                        lost = Some(e);
                        break;
                    }
                    Err(e) => {
                        link.send_errors += 1;
                        if link.send_errors.is_power_of_two() {
                            tracing::warn!(error = %e, count = link.send_errors, "CAN send error");
                        }
                    }
                }
            }
        }
        if let Some(e) = lost.take() {
            link.lose(e, ticked_ns, core);
        }
        let sent_ns = clock::monotonic_ns();
        if tick.status_frame.is_some() {
            worst_late_window_ns = 0;
        }
        // Age of the sample the command was computed from (Active only).
        let used = match (tick.state, core.last_sensor_rx_s()) {
            (ControllerState::Active, Some(rx)) => Some((rx, ((now_s - rx) * 1e9) as i64)),
            _ => None,
        };
        let reused = used.is_some_and(|(rx, _)| used_rx_s == Some(rx));
        used_rx_s = used.map(|(rx, _)| rx);
        for s in [&mut total, &mut window] {
            s.cycles += 1;
            s.late.record(wake.late_ns());
            s.compute.record(ticked_ns - wake.woke_ns);
            s.send.record(sent_ns - ticked_ns);
            if let Some((_, age_ns)) = used {
                s.sample_age.record(age_ns);
                if reused {
                    s.reused_samples += 1;
                } else {
                    s.fresh_age_max_ns = s.fresh_age_max_ns.max(age_ns);
                }
            }
        }
        if tick.state != last_state {
            tracing::info!(from = ?last_state, to = ?tick.state, faults = tick.faults.0, t_s = now_s, "supervisor state");
            last_state = tick.state;
        }
        while let Some(e) = core.pop_fault_event() {
            log_fault_event(&e);
        }
        super::notify::LIVENESS.beat(tick.state);
        if stopping {
            let what = if status_sent {
                "neutral sent"
            } else {
                "stopping without the bus: neutral not sent"
            };
            total.log(what, &pace, core, &link, tick.state);
            return total;
        }
        if dump.swap(false, Ordering::Relaxed) {
            total.log("counters", &pace, core, &link, tick.state);
        }
        if (wake.woke_ns - window_start) as f64 * 1e-9 >= SUMMARY_PERIOD_S {
            window.log("cycle summary", &pace, core, &link, tick.state);
            window.reset();
            window_start = wake.woke_ns;
        }
    }
}

/// One line per fault latch (warn) and clear (info); only on a change.
fn log_fault_event(e: &FaultEvent) {
    match e {
        FaultEvent::Latched(r) => tracing::warn!(
            fault = r.fault.name(),
            reason = ?r.reason,
            t_s = r.first_s,
            "fault latched"
        ),
        FaultEvent::Cleared {
            record: r,
            cleared_s,
        } => tracing::info!(
            fault = r.fault.name(),
            reason = ?r.reason,
            first_s = r.first_s,
            last_s = r.last_s,
            occurrences = r.occurrences,
            t_s = *cleared_s,
            "fault cleared"
        ),
    }
}

/// What the SIGHUP handler hands to the cycle: the core's tunables and the
/// LQG design, applied together at a cycle boundary.
#[derive(Debug, Clone, PartialEq)]
pub struct Tunables {
    /// The core's tunables.
    pub core: CoreConfig,
    /// The LQG design (`strategy = "lqg"`).
    pub lqg: Option<Arc<LqgGains>>,
}

/// What a re-read configuration changes in the running daemon.
#[derive(Debug, Clone, PartialEq)]
pub struct Reload {
    /// The tunables to hand to the cycle ([`CycleCore::reconfigure`]).
    pub core: CoreConfig,
    /// The LQG design to hand to the cycle ([`CycleCore::set_lqg_gains`]).
    pub lqg: Option<Arc<LqgGains>>,
    /// Names of the tunables that differ from the running ones.
    pub changed: Vec<&'static str>,
    /// Names of the settings that differ but need a restart (kept as running).
    pub needs_restart: Vec<&'static str>,
}

impl Reload {
    /// Compare the running configuration with a re-read one.
    pub fn plan(running: &Config, new: &Config) -> Reload {
        let (a, b) = (&running.core, &new.core);
        let mut changed = Vec::new();
        let mut tunable = |name, differs: bool| {
            if differs {
                changed.push(name);
            }
        };
        tunable("control.pid", a.pid != b.pid);
        tunable("control.strategy", a.strategy != b.strategy);
        tunable("control.lqg", running.lqg != new.lqg);
        tunable("control.setpoint", a.setpoint_m != b.setpoint_m);
        // The whole supervisor tuning but its period, which follows the rate.
        let sb = SupervisorConfig {
            period_s: a.supervisor.period_s,
            ..b.supervisor
        };
        tunable("supervisor", a.supervisor != sb);
        tunable(
            "plausibility",
            a.stroke_limit_m != b.stroke_limit_m || a.max_stroke_rate_m_s != b.max_stroke_rate_m_s,
        );
        tunable("fault_clear_s", a.fault_clear_s != b.fault_clear_s);
        tunable("status period", a.status_period_s != b.status_period_s);
        tunable(
            "pressure timeout",
            a.pressure_timeout_s != b.pressure_timeout_s,
        );
        tunable(
            "ride request",
            a.ride_request_timeout_s != b.ride_request_timeout_s
                || a.ride_offset_limit_m != b.ride_offset_limit_m,
        );
        let mut needs_restart = Vec::new();
        let mut fixed = |name, differs: bool| {
            if differs {
                needs_restart.push(name);
            }
        };
        fixed("interface", running.interface != new.interface);
        fixed("bitrate", running.bitrate_bps != new.bitrate_bps);
        fixed("CAN FD", running.data_bitrate_bps != new.data_bitrate_bps);
        fixed("rate", running.rate_hz != new.rate_hz);
        fixed("max_catch_up", running.max_catch_up != new.max_catch_up);
        fixed("trigger", running.trigger != new.trigger);
        fixed("real-time settings", running.realtime != new.realtime);
        fixed("corner", a.corner != b.corner);
        fixed("max counter jump", a.max_counter_jump != b.max_counter_jump);
        fixed("log level", running.log_level != new.log_level);
        fixed("corners", running.four_corners != new.four_corners);
        // The four-corner controller's tables are read at start.
        fixed(
            "vehicle, strut and car",
            running.four_corners && running.car != new.car,
        );
        let mut core = *b;
        core.corner = a.corner;
        core.period_s = a.period_s;
        core.supervisor.period_s = a.supervisor.period_s;
        core.max_counter_jump = a.max_counter_jump;
        Reload {
            core,
            lqg: new.lqg.clone(),
            changed,
            needs_restart,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(extra: &str) -> Config {
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/hpsd.toml"))
                .unwrap();
        let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/config"));
        Config::from_toml_str_in(&format!("{text}\n{extra}"), "test", dir).unwrap()
    }

    #[test]
    fn reload_applies_tunables_and_refuses_restart_only_changes() {
        let running = cfg("");
        let mut new = running.clone();
        new.core.pid.kp *= 2.0;
        new.core.supervisor.spool_limit = 0.5;
        new.interface = "vcan1".into();
        new.rate_hz *= 2.0;
        new.core.period_s *= 0.5;
        new.core.supervisor.period_s *= 0.5;
        let r = Reload::plan(&running, &new);
        assert_eq!(r.changed, ["control.pid", "supervisor"]);
        assert_eq!(r.needs_restart, ["interface", "rate"]);
        assert_eq!(r.core.pid.kp, running.core.pid.kp * 2.0);
        assert_eq!(r.core.supervisor.spool_limit, 0.5);
        // The restart-only parts of the core stay as running.
        assert_eq!(r.core.period_s, running.core.period_s);
        assert_eq!(r.core.supervisor.period_s, running.core.supervisor.period_s);
        // Switching to CAN FD (or its data rate) needs another socket.
        let mut fd = running.clone();
        fd.data_bitrate_bps = Some(5_000_000);
        assert_eq!(Reload::plan(&running, &fd).needs_restart, ["CAN FD"]);
        // Nothing changed: nothing to do.
        let same = Reload::plan(&running, &running.clone());
        assert!(same.changed.is_empty() && same.needs_restart.is_empty());
        assert_eq!(same.core, running.core);
    }

    #[test]
    fn a_new_lqg_design_is_a_tunable_that_reaches_the_cycle() {
        let running = cfg("");
        assert!(
            running.lqg.is_some(),
            "the shipped config names a gains file"
        );
        let mut new = running.clone();
        let mut g = (**new.lqg.as_ref().unwrap()).clone();
        g.k_integral *= 1.5;
        new.lqg = Some(Arc::new(g.clone()));
        let r = Reload::plan(&running, &new);
        assert_eq!(r.changed, ["control.lqg"]);
        assert_eq!(r.lqg.as_deref(), Some(&g));
        assert!(Reload::plan(&running, &running.clone()).changed.is_empty());
    }

    #[test]
    fn every_tunable_alone_is_a_change_that_reaches_the_cycle() {
        let running = cfg("");
        type Edit = fn(&mut CoreConfig);
        let edits: [(&str, Edit); 6] = [
            ("supervisor", |c| c.supervisor.spool_rate_limit_per_s = 50.0),
            ("supervisor", |c| c.supervisor.resume_valid_frames = 5),
            ("plausibility", |c| c.stroke_limit_m = 0.1),
            ("plausibility", |c| c.max_stroke_rate_m_s = 2.0),
            ("fault_clear_s", |c| c.fault_clear_s = 5.0),
            ("pressure timeout", |c| c.pressure_timeout_s = 0.5),
        ];
        for (name, edit) in edits {
            let mut new = running.clone();
            edit(&mut new.core);
            let r = Reload::plan(&running, &new);
            assert_eq!(r.changed, [name]);
            assert_eq!(r.core, new.core, "{name}: the cycle gets the new value");
        }
    }

    #[test]
    fn the_corners_and_the_four_corner_tables_need_a_restart() {
        let running = cfg("");
        let mut new = running.clone();
        new.four_corners = true;
        assert_eq!(Reload::plan(&running, &new).needs_restart, ["corners"]);
        // A one-corner daemon does not use [car]: a change there is nothing.
        let mut new = running.clone();
        new.car.roll.kp *= 2.0;
        let r = Reload::plan(&running, &new);
        assert!(r.needs_restart.is_empty() && r.changed.is_empty(), "{r:?}");
        let mut four = running.clone();
        four.four_corners = true;
        let mut new = four.clone();
        new.car.roll.kp *= 2.0;
        assert_eq!(
            Reload::plan(&four, &new).needs_restart,
            ["vehicle, strut and car"]
        );
    }
}
