//! The controller core: frames in, frames out, time passed in.
//!
//! [`Core`] is everything hpsd decides, as pure code: it takes received frames
//! with their receive time ([`Core::on_frame`]), checks them (length, CRC,
//! alive counter, valid bits), and at each control instant ([`Core::tick`])
//! runs the supervisor and the PID and returns the valve-command frame (and,
//! at the status rate, the status frame) to send. The daemon wraps it in a
//! real-time cycle on SocketCAN; the offline simulator calls the same code with
//! simulated time. Nothing here reads a clock, touches a socket or allocates.
pub mod car;
pub mod carctl;
pub mod faults;
pub mod feedforward;
pub mod lqg;
pub mod modal;
pub mod pid;
mod rx;
mod shared;
pub mod strategy;
pub mod supervisor;

use crate::protocol::{
    self, AliveCounter, ControllerState, ControllerStatus, Corner, E2eRx, Faults, Frame, Message,
    MessageKind, ValveCommand,
};
use faults::{FaultEvent, FaultMemory};
use lqg::{LqgGains, LqgInput, LqgState};
use pid::{Pid, PidGains};
use rx::{CornerRx, RideRx, RxBook, StrokeLimits};
use shared::{CycleBook, LiveReasons};
use strategy::{SkyhookState, Strategy};
use supervisor::{Supervisor, SupervisorConfig};

/// The sensor frame's cycle time, s (the protocol's `GenMsgCycleTime`).
fn sensor_cycle_s() -> f64 {
    f64::from(protocol::message_spec(MessageKind::CornerSensors).cycle_time_ms) * 1e-3
}

/// Everything the core needs, validated (see `config`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreConfig {
    /// The corner this controller serves.
    pub corner: Corner,
    /// Control period, s.
    pub period_s: f64,
    /// Stroke setpoint (ride height), m, extension positive; 0 = nominal.
    pub setpoint_m: f64,
    /// PID on the stroke.
    pub pid: PidGains,
    /// What the command is made of.
    pub strategy: Strategy,
    /// Fail-safe tuning.
    pub supervisor: SupervisorConfig,
    /// Period of the status frame, s.
    pub status_period_s: f64,
    /// Age beyond which strut pressures count as missing, s.
    pub pressure_timeout_s: f64,
    /// Age beyond which a ride request is ignored and the default used, s.
    pub ride_request_timeout_s: f64,
    /// Largest accepted ride-height offset from a ride request, m.
    pub ride_offset_limit_m: f64,
    /// Largest counter step accepted as "no frames lost".
    pub max_counter_jump: u8,
    /// Plausibility: largest stroke magnitude a sensor may report, m.
    pub stroke_limit_m: f64,
    /// Plausibility: largest stroke change between two valid sensor frames,
    /// per second of sample time between them, m/s (plus one stroke LSB of
    /// 1e-5 m). The sample time is the larger of the arrival gap and the
    /// alive-counter steps times the frame's cycle time (1 ms): frames that
    /// transport jitter delivered back to back are judged by when they were
    /// sampled, not by when they arrived.
    pub max_stroke_rate_m_s: f64,
    /// A latched fault clears once its condition has been absent this long, s
    /// (see [`faults`]).
    pub fault_clear_s: f64,
}

impl Default for CoreConfig {
    fn default() -> Self {
        Self {
            corner: Corner::FrontLeft,
            period_s: 1e-3,
            setpoint_m: 0.0,
            pid: PidGains::default(),
            strategy: Strategy::Levelling,
            supervisor: SupervisorConfig::default(),
            status_period_s: 0.1,
            pressure_timeout_s: 0.1,
            ride_request_timeout_s: 0.5,
            ride_offset_limit_m: 0.05,
            max_counter_jump: 2,
            stroke_limit_m: 0.15,
            max_stroke_rate_m_s: 5.0,
            fault_clear_s: 1.0,
        }
    }
}

/// Counts of what the receive path saw, since start.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RxCounters {
    /// Frames of ours that passed every check.
    pub ok: u64,
    /// Frames with a wrong CRC.
    pub crc_errors: u64,
    /// Frames of a known ID with the wrong length or format (an FD frame on
    /// a classic ID, or a classic frame on an FD one).
    pub length_errors: u64,
    /// Of `length_errors`, the frames of the wrong format.
    pub format_errors: u64,
    /// Frames whose counter repeated the previous one (stale data).
    pub counter_repeats: u64,
    /// Frames whose counter jumped beyond the accepted step (frames lost), or
    /// carried the never-sent value 15.
    pub counter_jumps: u64,
    /// Sensor frames with a valid bit cleared or an undecodable enum.
    pub invalid_signals: u64,
    /// Sensor frames whose values are implausible (stroke out of range or
    /// changing faster than the strut can).
    pub implausible: u64,
    /// Valve-command frames for our corner that someone else sent.
    pub foreign_commands: u64,
    /// Frames with an ID the protocol does not define (ignored).
    pub unrelated: u64,
}

/// Latest valid corner-sensor sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorSample {
    /// Strut stroke, m.
    pub stroke_m: f64,
    /// Body vertical acceleration, m/s².
    pub body_accel_m_s2: f64,
    /// Wheel vertical acceleration, m/s².
    pub wheel_accel_m_s2: f64,
}

/// What one control instant produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// The valve command after the supervisor (what is sent).
    pub command: ValveCommand,
    /// Its frame.
    pub valve_frame: Frame,
    /// The status frame, when one is due.
    pub status_frame: Option<Frame>,
    /// Supervisor state after this tick.
    pub state: ControllerState,
    /// Faults latched at this tick (what the status frame carries).
    pub faults: Faults,
}

/// The controller core. See the module doc.
#[derive(Debug, Clone)]
pub struct Core {
    cfg: CoreConfig,
    pid: Pid,
    skyhook: SkyhookState,
    supervisor: Supervisor,
    sensor_rx: E2eRx,
    pressure_rx: E2eRx,
    ride: RideRx,
    valve_tx: AliveCounter,
    status_tx: AliveCounter,
    book: RxBook,
    sensor: CornerRx,
    last_pressure_s: Option<f64>,
    /// Latest valid chamber pressures `(p_B, p_A)`, Pa.
    pressures_pa: (f64, f64),
    /// A valid sensor / pressure frame arrived since the last tick.
    sensor_fresh: bool,
    pressure_fresh: bool,
    /// The LQG design (`strategy = "lqg"`), boxed once at start or reload.
    lqg_gains: Option<Box<LqgGains>>,
    lqg: LqgState,
    prev_tick_s: Option<f64>,
    cyc: CycleBook,
}

impl Core {
    /// A core in `Init`, valve neutral.
    pub fn new(cfg: CoreConfig) -> Self {
        Self {
            pid: Pid::new(cfg.pid),
            skyhook: SkyhookState::default(),
            supervisor: Supervisor::new(cfg.supervisor),
            sensor_rx: E2eRx::new(cfg.max_counter_jump),
            pressure_rx: E2eRx::new(cfg.max_counter_jump),
            ride: RideRx::new(cfg.max_counter_jump),
            valve_tx: AliveCounter::default(),
            status_tx: AliveCounter::default(),
            book: RxBook::default(),
            sensor: CornerRx::default(),
            last_pressure_s: None,
            pressures_pa: (0.0, 0.0),
            sensor_fresh: false,
            pressure_fresh: false,
            lqg_gains: None,
            lqg: LqgState::default(),
            prev_tick_s: None,
            cyc: CycleBook::new(cfg.fault_clear_s),
            cfg,
        }
    }

    /// A core with the LQG design `gains` loaded (what `strategy = "lqg"`
    /// runs; other strategies ignore it).
    pub fn with_lqg(cfg: CoreConfig, gains: &LqgGains) -> Self {
        let mut core = Self::new(cfg);
        core.set_lqg_gains(gains);
        core
    }

    /// New LQG gains at a cycle boundary, bumpless: the estimate is kept and
    /// the stroke integral set so the command carries on from where it was
    /// (see [`LqgState::retune`]). Allocates only on the first call (a later one copies the numbers into place).
    pub fn set_lqg_gains(&mut self, gains: &LqgGains) {
        match self.lqg_gains.as_mut() {
            Some(old) => {
                self.lqg.retune(old, gains);
                old.copy_numbers_from(gains);
            }
            None => self.lqg_gains = Some(Box::new(gains.clone())),
        }
    }

    /// The LQG filter (estimate and integral).
    pub fn lqg_state(&self) -> &LqgState {
        &self.lqg
    }

    /// The configuration in use.
    pub fn config(&self) -> &CoreConfig {
        &self.cfg
    }

    /// Receive-path counters.
    pub fn counters(&self) -> &RxCounters {
        &self.book.counters
    }

    /// Supervisor state.
    pub fn state(&self) -> ControllerState {
        self.supervisor.state()
    }

    /// The last valid sensor sample.
    pub fn sample(&self) -> &SensorSample {
        &self.sensor.sample
    }

    /// Receive time of the last valid sensor frame, s.
    pub fn last_sensor_rx_s(&self) -> Option<f64> {
        self.sensor.health.last_valid_s
    }

    /// The fault memory: latched faults with their reasons.
    pub fn fault_memory(&self) -> &FaultMemory {
        &self.cyc.memory
    }

    /// The next fault latch or clear not yet taken (for the log), oldest first.
    pub fn pop_fault_event(&mut self) -> Option<FaultEvent> {
        self.cyc.memory.pop_event()
    }

    /// The PID (for its saturation flag and count).
    pub fn pid(&self) -> &Pid {
        &self.pid
    }

    /// Cycle statistics from the shell, reported in the status frame.
    pub fn set_cycle_stats(&mut self, overruns: u32, worst_period_error_s: f64) {
        self.cyc.overruns = overruns;
        self.cyc.worst_period_error_s = worst_period_error_s;
    }

    /// Whether the shell's CAN bus is in error (down, gone, bus-off). While
    /// set, [`Faults::BUS_ERROR`] is a present condition (latched, so the
    /// status frames after the bus is back still carry it for the healing
    /// time). When it clears, a status frame is due at the next tick, so the
    /// bus learns at once what happened meanwhile (the state, fail-safe by
    /// then, and the fault). The supervisor is not told: it sees the missing
    /// frames and times out by itself.
    pub fn set_bus_fault(&mut self, in_error: bool) {
        self.cyc.set_bus_fault(in_error);
    }

    /// New tunables at a cycle boundary, bumpless: the PID takes its new
    /// gains and limits through [`Pid::set_gains`] (the integrator keeps its
    /// output share), the supervisor keeps its state, the E2E receivers keep
    /// their counters. The strategy, setpoint, supervisor tuning, status and
    /// ride-request settings are taken as given; `corner`, `period_s` and
    /// `max_counter_jump` are kept (they need a restart). A change of strategy starts the skyhook
    /// filters afresh.
    pub fn reconfigure(&mut self, cfg: &CoreConfig) {
        let mut new = *cfg;
        new.corner = self.cfg.corner;
        new.period_s = self.cfg.period_s;
        new.supervisor.period_s = self.cfg.supervisor.period_s;
        new.max_counter_jump = self.cfg.max_counter_jump;
        self.pid.set_gains(new.pid);
        self.supervisor.set_config(new.supervisor);
        self.cyc.memory.set_clear_after_s(new.fault_clear_s);
        if new.strategy != self.cfg.strategy {
            self.skyhook.reset();
            self.lqg.reset();
        }
        self.cfg = new;
    }

    /// A frame arrived at `rx_time_s` (receive time on the core's clock).
    pub fn on_frame(&mut self, rx_time_s: f64, frame: &Frame) {
        let corner = self.cfg.corner;
        let id = frame.id;
        let sensor_id = protocol::ID_CORNER_SENSORS_BASE + corner.index() as u32;
        let decoded = match self.book.decode(frame) {
            Ok(d) => d,
            Err(why) => {
                if let (Some(why), true) = (why, id == sensor_id) {
                    self.sensor.reject(why);
                }
                return;
            }
        };
        match decoded.msg {
            Message::CornerSensors(c, s) if c == corner => {
                if let Err(why) = self
                    .book
                    .check_counter(&mut self.sensor_rx, id, decoded.counter)
                {
                    self.sensor.reject(why);
                    return;
                }
                let lim = StrokeLimits {
                    stroke_limit_m: self.cfg.stroke_limit_m,
                    max_stroke_rate_m_s: self.cfg.max_stroke_rate_m_s,
                    cycle_s: sensor_cycle_s(),
                };
                let sample = SensorSample {
                    stroke_m: s.stroke_m,
                    body_accel_m_s2: s.body_accel_m_s2,
                    wheel_accel_m_s2: s.wheel_accel_m_s2,
                };
                let valid = s.stroke_valid && s.body_accel_valid && s.wheel_accel_valid;
                if self
                    .sensor
                    .accept(
                        &mut self.book,
                        &lim,
                        rx_time_s,
                        decoded.counter,
                        valid,
                        sample,
                    )
                    .is_ok()
                {
                    self.book.counters.ok += 1;
                    self.sensor_fresh = true;
                }
            }
            Message::StrutPressures(c, p) if c == corner => {
                if self
                    .book
                    .check_counter(&mut self.pressure_rx, id, decoded.counter)
                    .is_err()
                {
                    return;
                }
                self.book.counters.ok += 1;
                if p.p_a_valid && p.p_b_valid {
                    self.last_pressure_s = Some(rx_time_s);
                    self.pressures_pa = (p.p_b_pa, p.p_a_pa);
                    self.pressure_fresh = true;
                }
            }
            Message::RideRequest(r) => {
                let limit = self.cfg.ride_offset_limit_m;
                self.ride
                    .on_request(&mut self.book, rx_time_s, id, decoded.counter, &r, limit);
            }
            Message::ValveCommand(c, _) if c == corner => {
                // Our own frames are not looped back to our socket: a valve
                // command for our corner on the bus came from another sender.
                self.book.counters.foreign_commands += 1;
                self.book.foreign_id = id;
            }
            _ => {}
        }
    }

    /// The fault conditions present at `now_s`, into the fault memory; returns
    /// the latched set. Live conditions: sensor timeout and invalid (the
    /// supervisor's, which has no timeout before the first frame within the
    /// start-up grace), pressure timeout (likewise none for pressures never
    /// received within the grace), bus error. Event conditions, present
    /// when their counter moved since the last update: E2E errors, foreign
    /// valve commands, cycle overruns.
    fn update_faults(&mut self, now_s: f64) -> Faults {
        let mut f = self.supervisor.faults();
        let age = |t: Option<f64>| t.map(|t| now_s - t);
        let pressure_age = age(self.last_pressure_s);
        // Never received: a fault once the start-up grace is over.
        let pressure_missing = match pressure_age {
            Some(a) => a > self.cfg.pressure_timeout_s,
            None => !self.supervisor.within_startup_grace(now_s),
        };
        if pressure_missing {
            f.insert(Faults::PRESSURE_TIMEOUT);
        }
        let live = LiveReasons {
            sensor_age_s: age(self.sensor.health.last_valid_s),
            sensor_rejection: self.sensor.rejection,
            pressure_age_s: pressure_age,
        };
        self.cyc.latch(now_s, f, &self.book, live)
    }

    /// One control instant at `now_s`: supervisor, PID, command frame, and the
    /// status frame when due.
    pub fn tick(&mut self, now_s: f64) -> Tick {
        let before = self.supervisor.state();
        let state = self.supervisor.update(now_s, &self.sensor.health);
        let dt_s = match self.prev_tick_s {
            // In whole periods: the loops do not see the scheduler's jitter.
            Some(p) => self
                .supervisor
                .in_whole_periods_s((now_s - p).clamp(1e-6, 0.1)),
            None => self.cfg.period_s,
        };
        self.prev_tick_s = Some(now_s);
        let requested = if state == ControllerState::Active {
            if before != ControllerState::Active {
                self.pid.reset();
                self.skyhook.reset();
                self.lqg.reset();
            }
            let offset = self.ride.offset_m(now_s, self.cfg.ride_request_timeout_s);
            let setpoint = self.cfg.setpoint_m + offset;
            match self.cfg.strategy {
                Strategy::Levelling => self.pid.step(setpoint, self.sensor.sample.stroke_m, dt_s),
                Strategy::Skyhook(p) => {
                    let (stroke, sky) = self.skyhook.update(
                        &p,
                        self.sensor.sample.stroke_m,
                        self.sensor.sample.body_accel_m_s2,
                        dt_s,
                    );
                    self.pid.step(setpoint, stroke, dt_s) + sky
                }
                Strategy::Lqg => match self.lqg_gains.as_deref() {
                    Some(g) => {
                        let s = &self.sensor.sample;
                        let input = LqgInput {
                            stroke_error_m: s.stroke_m - setpoint,
                            body_accel_m_s2: s.body_accel_m_s2,
                            wheel_accel_m_s2: s.wheel_accel_m_s2,
                            p_b_pa: self.pressures_pa.0,
                            p_a_pa: self.pressures_pa.1,
                            sensors_fresh: self.sensor_fresh,
                            pressures_fresh: self.pressure_fresh,
                        };
                        self.lqg.update(g, &input)
                    }
                    // No design loaded (config refuses this): valve neutral.
                    None => 0.0,
                },
            }
        } else {
            0.0
        };
        self.sensor_fresh = false;
        self.pressure_fresh = false;
        if state != before {
            // A state change is on the bus at once, not at the next period.
            self.cyc.status_now(now_s);
        }
        let command = self.supervisor.gate(requested, dt_s);
        if let (Strategy::Lqg, ControllerState::Active, Some(g)) =
            (self.cfg.strategy, state, self.lqg_gains.as_deref())
        {
            let sent = match command.mode {
                protocol::ValveMode::Active => command.spool,
                protocol::ValveMode::Neutral => 0.0,
            };
            self.lqg.commit(g, sent);
        }
        self.emit(now_s, command)
    }

    /// Shutdown: enter `Stopping` and return the neutral command (and a status
    /// frame saying so) to send before exiting.
    pub fn stop(&mut self, now_s: f64) -> Tick {
        self.supervisor.stop();
        self.cyc.next_status_s = now_s;
        let command = self.supervisor.gate(0.0, self.cfg.period_s);
        self.emit(now_s, command)
    }

    fn emit(&mut self, now_s: f64, command: ValveCommand) -> Tick {
        let state = self.supervisor.state();
        let faults = self.update_faults(now_s);
        let valve_frame = protocol::encode(
            &Message::ValveCommand(self.cfg.corner, command),
            self.valve_tx.next(),
        );
        let status_frame = if self.cyc.status_due(now_s, self.cfg.status_period_s) {
            let status = ControllerStatus {
                state,
                faults,
                overruns: self.cyc.overruns_u16(),
                worst_period_error_s: self.cyc.worst_period_error_s,
            };
            Some(protocol::encode(
                &Message::ControllerStatus(status),
                self.status_tx.next(),
            ))
        } else {
            None
        };
        Tick {
            command,
            valve_frame,
            status_frame,
            state,
            faults,
        }
    }
}

/// What one control instant of any core put on the bus, for the shell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleOut {
    /// The valve-command frame (classic for one corner, FD for the car).
    pub valve_frame: Frame,
    /// The status frame, when one is due.
    pub status_frame: Option<Frame>,
    /// Supervisor state after this instant.
    pub state: ControllerState,
    /// Faults latched at this instant.
    pub faults: Faults,
}

/// The core a configuration runs: the four-corner [`car::CarCore`] for
/// `[can] corners = [0, 1, 2, 3]`, else the one-corner [`Core`]; with the
/// LQG design if the configuration loaded one (what hpsd and `hps-replay`
/// build).
pub fn core_of(
    cfg: &crate::config::Config,
) -> Result<Box<dyn CycleCore + Send>, modal::ModalError> {
    if cfg.four_corners {
        let mut car = car::CarCore::new(cfg.core, cfg.car)?;
        if let Some(g) = &cfg.lqg {
            car.set_lqg_gains(g);
        }
        Ok(Box::new(car))
    } else {
        Ok(match &cfg.lqg {
            Some(g) => Box::new(Core::with_lqg(cfg.core, g)),
            None => Box::new(Core::new(cfg.core)),
        })
    }
}

/// What the real-time shell drives: the one-corner [`Core`] or the
/// four-corner [`car::CarCore`], frames in and out with time passed in.
pub trait CycleCore {
    /// The IDs this core listens to (its receive filter).
    fn rx_ids(&self) -> [u32; 4];
    /// A frame arrived at `rx_time_s`.
    fn on_frame(&mut self, rx_time_s: f64, frame: &Frame);
    /// One control instant.
    fn tick(&mut self, now_s: f64) -> CycleOut;
    /// Shutdown: neutral and a status frame.
    fn stop(&mut self, now_s: f64) -> CycleOut;
    /// The shell's bus is in error (or back).
    fn set_bus_fault(&mut self, in_error: bool);
    /// Cycle statistics for the status frame.
    fn set_cycle_stats(&mut self, overruns: u32, worst_period_error_s: f64);
    /// The next fault latch or clear, oldest first.
    fn pop_fault_event(&mut self) -> Option<FaultEvent>;
    /// Receive counters.
    fn counters(&self) -> &RxCounters;
    /// The fault memory.
    fn fault_memory(&self) -> &FaultMemory;
    /// Receive time of the (oldest corner's) last valid sensor frame, s.
    fn last_sensor_rx_s(&self) -> Option<f64>;
    /// Whether a complete new sample has arrived since the last tick (one
    /// corner: its sensor frame; the whole car: every corner's sensor data),
    /// valid and accepted, with the slower frame of its period when one is
    /// due (`shared::slow_frame_due`: the corner's pressures if the
    /// strategy is the LQG, which uses them; the car's vehicle dynamics, for
    /// its feed-forward): what starts a sensor-triggered cycle
    /// (`[cycle] trigger = "sensor"`). A tick clears it.
    fn sample_complete(&self) -> bool;
    /// New shared tunables at a cycle boundary, bumpless.
    fn reconfigure(&mut self, cfg: &CoreConfig);
    /// A new LQG design at a cycle boundary, bumpless (the one-corner core;
    /// the configuration refuses `strategy = "lqg"` for the whole car, whose
    /// core has no LQG and ignores it).
    fn set_lqg_gains(&mut self, gains: &LqgGains);
}

impl From<Tick> for CycleOut {
    fn from(t: Tick) -> Self {
        Self {
            valve_frame: t.valve_frame,
            status_frame: t.status_frame,
            state: t.state,
            faults: t.faults,
        }
    }
}

impl CycleCore for Core {
    fn rx_ids(&self) -> [u32; 4] {
        let c = self.cfg.corner.index() as u32;
        [
            protocol::ID_CORNER_SENSORS_BASE + c,
            protocol::ID_STRUT_PRESSURES_BASE + c,
            protocol::ID_RIDE_REQUEST,
            protocol::ID_VALVE_COMMAND_BASE + c,
        ]
    }
    fn on_frame(&mut self, rx_time_s: f64, frame: &Frame) {
        Core::on_frame(self, rx_time_s, frame)
    }
    fn tick(&mut self, now_s: f64) -> CycleOut {
        Core::tick(self, now_s).into()
    }
    fn stop(&mut self, now_s: f64) -> CycleOut {
        Core::stop(self, now_s).into()
    }
    fn set_bus_fault(&mut self, in_error: bool) {
        Core::set_bus_fault(self, in_error)
    }
    fn set_cycle_stats(&mut self, overruns: u32, worst_period_error_s: f64) {
        Core::set_cycle_stats(self, overruns, worst_period_error_s)
    }
    fn pop_fault_event(&mut self) -> Option<FaultEvent> {
        Core::pop_fault_event(self)
    }
    fn counters(&self) -> &RxCounters {
        Core::counters(self)
    }
    fn fault_memory(&self) -> &FaultMemory {
        Core::fault_memory(self)
    }
    fn last_sensor_rx_s(&self) -> Option<f64> {
        Core::last_sensor_rx_s(self)
    }
    fn sample_complete(&self) -> bool {
        let pressure_cycle_s =
            f64::from(protocol::message_spec(MessageKind::StrutPressures).cycle_time_ms) * 1e-3;
        // Only the LQG uses the pressures: the other strategies do not wait.
        self.sensor_fresh
            && (self.pressure_fresh
                || self.cfg.strategy != Strategy::Lqg
                || !self.sensor.health.last_valid_s.is_some_and(|rx| {
                    shared::slow_frame_due(
                        rx,
                        self.last_pressure_s,
                        pressure_cycle_s,
                        self.cfg.period_s,
                    )
                }))
    }
    fn reconfigure(&mut self, cfg: &CoreConfig) {
        Core::reconfigure(self, cfg)
    }
    fn set_lqg_gains(&mut self, gains: &LqgGains) {
        Core::set_lqg_gains(self, gains)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{CornerSensors, FrameFormat, ValveMode};
    use faults::{Reason, Rejection};

    fn pressures() -> Message {
        Message::StrutPressures(
            Corner::FrontLeft,
            crate::protocol::StrutPressures {
                p_b_pa: 68e5,
                p_a_pa: 15e5,
                p_b_valid: true,
                p_a_valid: true,
            },
        )
    }

    fn sensors(stroke_m: f64) -> Message {
        Message::CornerSensors(
            Corner::FrontLeft,
            CornerSensors {
                body_accel_m_s2: 0.0,
                wheel_accel_m_s2: 0.0,
                stroke_m,
                body_accel_valid: true,
                wheel_accel_valid: true,
                stroke_valid: true,
            },
        )
    }

    /// Feed 1 kHz sensor frames with `stroke_m` from `t0` for `n` periods,
    /// ticking after each; returns the last tick.
    fn run(core: &mut Core, tx: &mut AliveCounter, t0: f64, n: usize, stroke_m: f64) -> Tick {
        let mut last = None;
        for k in 0..n {
            let t = t0 + k as f64 * 1e-3;
            let f = protocol::encode(&sensors(stroke_m), tx.next());
            core.on_frame(t, &f);
            last = Some(core.tick(t + 2e-4));
        }
        last.unwrap()
    }

    fn decode_status(f: &Frame) -> ControllerStatus {
        match protocol::decode(f).unwrap().msg {
            Message::ControllerStatus(s) => s,
            m => panic!("not a status frame: {m:?}"),
        }
    }

    #[test]
    fn a_sample_is_complete_on_a_valid_sensor_frame_only_until_the_tick() {
        // The PID does not use the pressures: a sensor frame alone completes
        // the sample whenever it comes.
        let mut core = Core::new(CoreConfig::default());
        let (mut tx, mut ptx) = (AliveCounter::default(), AliveCounter::default());
        core.on_frame(0.0, &protocol::encode(&pressures(), ptx.next()));
        core.on_frame(0.0101, &protocol::encode(&sensors(0.0), tx.next()));
        assert!(CycleCore::sample_complete(&core));
        // The LQG does: it waits for the pressures of the period.
        let cfg = CoreConfig {
            strategy: Strategy::Lqg,
            ..CoreConfig::default()
        };
        let mut core = Core::new(cfg);
        let c: &mut dyn CycleCore = &mut core;
        assert!(!c.sample_complete());
        let (mut tx, mut ptx) = (AliveCounter::default(), AliveCounter::default());
        // A pressure frame does not complete a sample.
        c.on_frame(0.0, &protocol::encode(&pressures(), ptx.next()));
        assert!(!c.sample_complete());
        c.on_frame(0.0001, &protocol::encode(&sensors(0.0), tx.next()));
        assert!(c.sample_complete());
        c.tick(0.0002);
        assert!(!c.sample_complete(), "the tick used it");
        // A corrupted sensor frame (CRC) does not either.
        let mut bad = protocol::encode(&sensors(0.0), tx.next());
        bad.data[0] ^= 0xff;
        c.on_frame(0.001, &bad);
        assert!(!c.sample_complete());
        c.on_frame(0.0011, &protocol::encode(&sensors(0.0), tx.next()));
        assert!(c.sample_complete());
        c.tick(0.0012);
        // Ten periods after the pressures: a sensor frame waits for the
        // pressure frame of its period.
        c.on_frame(0.0101, &protocol::encode(&sensors(0.0), tx.next()));
        assert!(!c.sample_complete(), "the pressures are due");
        c.on_frame(0.01012, &protocol::encode(&pressures(), ptx.next()));
        assert!(c.sample_complete());
        c.tick(0.0102);
        // The pressure sender gone (16 periods): no longer waited for.
        c.on_frame(0.0261, &protocol::encode(&sensors(0.0), tx.next()));
        assert!(c.sample_complete());
    }

    #[test]
    fn closed_loop_command_follows_the_pid() {
        let mut core = Core::new(CoreConfig::default());
        let mut tx = AliveCounter::default();
        let t = run(&mut core, &mut tx, 0.0, 10, 0.01);
        assert_eq!(t.state, ControllerState::Active);
        assert_eq!(t.command.mode, ValveMode::Active);
        // 10 mm high: P alone is −0.046, plus a little integral.
        assert!(
            t.command.spool < -0.046 && t.command.spool > -0.047,
            "{:?}",
            t.command
        );
        let d = protocol::decode(&t.valve_frame).unwrap();
        match d.msg {
            Message::ValveCommand(Corner::FrontLeft, v) => {
                assert_eq!(v.mode, ValveMode::Active);
                assert!((v.spool - t.command.spool).abs() <= 0.5 / 32767.0 + 1e-12);
            }
            m => panic!("{m:?}"),
        }
    }

    #[test]
    fn stale_sensors_give_neutral_within_the_timeout_and_a_fault_bit() {
        let mut core = Core::new(CoreConfig::default());
        let mut tx = AliveCounter::default();
        run(&mut core, &mut tx, 0.0, 100, 0.01);
        let last_rx = 0.099;
        let mut neutral_at = None;
        let mut fault_seen = false;
        for k in 1..200 {
            let now = last_rx + k as f64 * 1e-3 + 2e-4;
            let t = core.tick(now);
            if t.command.mode == ValveMode::Neutral && neutral_at.is_none() {
                neutral_at = Some(now);
                assert_eq!(t.command.spool, 0.0);
            }
            if let Some(s) = t.status_frame {
                let s = decode_status(&s);
                if s.state == ControllerState::FailSafe {
                    fault_seen |= s.faults.contains(Faults::SENSOR_TIMEOUT);
                }
            }
        }
        let latency = neutral_at.unwrap() - last_rx;
        // Timeout 20 ms less one period and the 2 ms wake margin.
        assert!(latency <= 0.0172 + 1e-12, "neutral after {latency} s");
        assert!(latency > 0.016, "neutral too early: {latency} s");
        assert!(fault_seen);
        // Frames resume: Active again after three valid frames.
        let t = run(&mut core, &mut tx, 1.0, 3, 0.0);
        assert_eq!(t.state, ControllerState::Active);
    }

    #[test]
    fn corrupted_and_repeated_frames_are_rejected_and_counted() {
        let mut core = Core::new(CoreConfig::default());
        let mut tx = AliveCounter::default();
        run(&mut core, &mut tx, 0.0, 10, 0.0);
        // Bad CRC carrying a huge stroke: must not reach the PID.
        let mut f = protocol::encode(&sensors(0.2), tx.next());
        f.payload_mut()[7] ^= 0x01;
        core.on_frame(0.0101, &f);
        // A repeat of the previous counter.
        let good = protocol::encode(&sensors(0.0), tx.next());
        core.on_frame(0.0102, &good);
        core.on_frame(0.0103, &good);
        // Wrong length.
        let short = Frame::new(good.id, FrameFormat::Classic, &good.payload()[..7]).unwrap();
        core.on_frame(0.0104, &short);
        assert_eq!(core.counters().length_errors, 1);
        // The same bytes as an FD frame: the wrong format, counted with the
        // length errors.
        let fd = Frame::new(good.id, FrameFormat::Fd, good.payload()).unwrap();
        core.on_frame(0.0105, &fd);
        assert_eq!(core.counters().crc_errors, 1);
        assert_eq!(core.counters().counter_repeats, 1);
        assert_eq!(core.counters().length_errors, 2);
        assert_eq!(core.counters().format_errors, 1);
        assert_eq!(core.sample().stroke_m, 0.0);
    }

    #[test]
    fn implausible_strokes_are_rejected_and_counted() {
        let mut core = Core::new(CoreConfig::default());
        let mut tx = AliveCounter::default();
        run(&mut core, &mut tx, 0.0, 10, 0.0);
        // Beyond the stroke limit (0.15 m), with a valid CRC and counter.
        let f = protocol::encode(&sensors(0.2), tx.next());
        core.on_frame(0.0101, &f);
        // 20 mm in 1 ms: 20 m/s, faster than the 5 m/s a strut can move.
        let f = protocol::encode(&sensors(0.02), tx.next());
        core.on_frame(0.0102, &f);
        assert_eq!(core.counters().implausible, 2);
        assert_eq!(core.sample().stroke_m, 0.0);
        // 4 mm in 1 ms is possible (4 m/s): accepted.
        let f = protocol::encode(&sensors(0.004), tx.next());
        core.on_frame(0.0111, &f);
        assert!((core.sample().stroke_m - 0.004).abs() < 1e-5);
        assert_eq!(core.counters().implausible, 2);
    }

    #[test]
    fn bunched_frames_are_judged_by_their_sample_time() {
        // The sender was held up and two frames arrive 20 us apart; their
        // counters say they were sampled 1 ms (and then 2 ms) apart.
        let mut core = Core::new(CoreConfig::default());
        let mut tx = AliveCounter::default();
        run(&mut core, &mut tx, 0.0, 10, 0.0);
        let late = 0.0150;
        // 3 mm in one sample period (3 m/s, a pothole): accepted.
        let f = protocol::encode(&sensors(0.003), tx.next());
        core.on_frame(late, &f);
        let f = protocol::encode(&sensors(0.006), tx.next());
        core.on_frame(late + 2e-5, &f);
        assert_eq!(core.counters().implausible, 0);
        assert!((core.sample().stroke_m - 0.006).abs() < 1e-5);
        // One frame lost (counter step 2): 8 mm over 2 ms is 4 m/s, accepted.
        tx.next();
        let f = protocol::encode(&sensors(0.014), tx.next());
        core.on_frame(late + 4e-5, &f);
        assert_eq!(core.counters().implausible, 0);
        // 6 mm in one sample period is 6 m/s, beyond 5 m/s: still rejected.
        let f = protocol::encode(&sensors(0.020), tx.next());
        core.on_frame(late + 6e-5, &f);
        assert_eq!(core.counters().implausible, 1);
        assert!((core.sample().stroke_m - 0.014).abs() < 1e-5);
    }

    #[test]
    fn a_foreign_valve_command_is_reported() {
        let mut core = Core::new(CoreConfig::default());
        let mut tx = AliveCounter::default();
        run(&mut core, &mut tx, 0.0, 10, 0.0);
        let cmd = ValveCommand {
            spool: 0.5,
            mode: ValveMode::Active,
        };
        let f = protocol::encode(&Message::ValveCommand(Corner::FrontLeft, cmd), 0);
        core.on_frame(0.0105, &f);
        assert_eq!(core.counters().foreign_commands, 1);
        let t = core.tick(0.0106);
        assert!(t.faults.contains(Faults::FOREIGN_SENDER));
    }

    #[test]
    fn reconfigure_is_bumpless_and_keeps_the_state() {
        let mut core = Core::new(CoreConfig::default());
        let mut tx = AliveCounter::default();
        let before = run(&mut core, &mut tx, 0.0, 200, 0.01).command.spool;
        assert!(core.pid().integral() < 0.0);
        let mut cfg = CoreConfig::default();
        cfg.pid.kp = 9.2;
        cfg.supervisor.spool_limit = 0.5;
        cfg.corner = Corner::RearRight;
        core.reconfigure(&cfg);
        assert_eq!(core.state(), ControllerState::Active);
        assert_eq!(core.pid().gains().kp, 9.2);
        assert_eq!(
            core.config().corner,
            Corner::FrontLeft,
            "corner needs a restart"
        );
        assert_eq!(core.config().supervisor.spool_limit, 0.5);
        // Same error, doubled kp: the PID moves the P change into the
        // integrator, so the command carries on from where it was (plus one
        // step of integration), no bump.
        let t = run(&mut core, &mut tx, 0.2, 1, 0.01);
        assert_eq!(t.state, ControllerState::Active);
        assert!(
            (t.command.spool - before).abs() < 1e-4,
            "{:?} vs {before}",
            t.command
        );
        // The new gain acts on new errors: a further 1 mm moves it by 9.2 mm⁻¹·1 mm.
        let t2 = run(&mut core, &mut tx, 0.201, 1, 0.011);
        assert!(
            ((t2.command.spool - t.command.spool) + 0.0092).abs() < 1e-3,
            "{:?} vs {:?}",
            t2.command,
            t.command
        );
    }

    fn shipped_lqg() -> LqgGains {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/lqg-quarter.toml");
        LqgGains::load(std::path::Path::new(path)).unwrap()
    }

    fn lqg_core() -> Core {
        Core::with_lqg(
            CoreConfig {
                strategy: Strategy::Lqg,
                ..CoreConfig::default()
            },
            &shipped_lqg(),
        )
    }

    #[test]
    fn lqg_levels_a_low_stroke_and_fails_safe_like_the_pid() {
        let mut core = lqg_core();
        let mut tx = AliveCounter::default();
        // The body sits 10 mm low and still: the filter sees it and the
        // integral raises it (a positive, growing command).
        let first = run(&mut core, &mut tx, 0.0, 50, -0.01);
        assert_eq!(first.state, ControllerState::Active);
        let later = run(&mut core, &mut tx, 0.05, 500, -0.01);
        assert!(later.command.spool > 0.0, "{:?}", later.command);
        assert!(core.lqg_state().integral_m_s() < 0.0);
        // Sensors stop: neutral within the timeout, whatever the filter says.
        let t = (1..=100)
            .map(|k| core.tick(0.55 + k as f64 * 1e-3))
            .find(|t| t.state == ControllerState::FailSafe)
            .expect("FailSafe after the sensors stop");
        assert_eq!(t.command.mode, crate::protocol::ValveMode::Neutral);
    }

    #[test]
    fn new_lqg_gains_are_bumpless() {
        let mut core = lqg_core();
        let mut tx = AliveCounter::default();
        run(&mut core, &mut tx, 0.0, 300, -0.01);
        // The same core with the new gains and without them, one period on.
        let mut same = core.clone();
        let mut tx_same = tx;
        let mut g = shipped_lqg();
        g.k_integral *= 2.0;
        for v in g.k.iter_mut() {
            *v *= 1.2;
        }
        // What switching without the integral's correction would request.
        let x = core.lqg_state().estimate();
        let jump = -((g.k - shipped_lqg().k) * x)[(0, 0)]
            - (g.k_integral - shipped_lqg().k_integral) * core.lqg_state().integral_m_s();
        assert!(jump.abs() > 0.02, "the change is a real one: {jump}");
        core.set_lqg_gains(&g);
        let t = run(&mut core, &mut tx, 0.3, 1, -0.01).command.spool;
        let u = run(&mut same, &mut tx_same, 0.3, 1, -0.01).command.spool;
        assert!(
            (t - u).abs() < 0.05 * jump.abs(),
            "with new gains {t}, without {u}, an unmatched switch jumps {jump}"
        );
    }

    #[test]
    fn bus_fault_stays_latched_for_the_healing_time_after_the_bus_returns() {
        let mut core = Core::new(CoreConfig::default());
        let mut tx = AliveCounter::default();
        let t = run(&mut core, &mut tx, 0.0, 10, 0.0);
        assert!(!t.faults.contains(Faults::BUS_ERROR));
        while core.pop_fault_event().is_some() {}
        core.set_bus_fault(true);
        assert!(core.tick(0.0102).faults.contains(Faults::BUS_ERROR));
        match core.pop_fault_event() {
            Some(FaultEvent::Latched(r)) => {
                assert_eq!(r.fault, Faults::BUS_ERROR);
                assert_eq!(r.reason, Reason::Bus);
            }
            e => panic!("expected the bus fault to latch, got {e:?}"),
        }
        // Back between two status frames: a status goes out at the next tick
        // and says so; the regular ones after it do too, until the fault has
        // been absent for fault_clear_s (1 s).
        core.set_bus_fault(false);
        let mut reported = Vec::new();
        for k in 0..1200 {
            let t = 0.0103 + k as f64 * 1e-3;
            if let Some(f) = core.tick(t).status_frame {
                let s = decode_status(&f);
                reported.push((k, s.faults.contains(Faults::BUS_ERROR)));
            }
        }
        // No sensor frames in this loop: the fail-safe at k = 16 (age past
        // timeout − period − wake margin) is a state change, sent at once.
        assert_eq!(reported[..2], [(0, true), (16, true)]);
        assert_eq!(reported.len(), 13, "{reported:?}");
        for &(k, bus) in &reported {
            // Last present at 0.0102 s; ticks at 0.0103 + k ms.
            assert_eq!(bus, k < 1000, "status at k = {k}: {reported:?}");
        }
        let cleared = std::iter::from_fn(|| core.pop_fault_event()).find_map(|e| match e {
            FaultEvent::Cleared { record, cleared_s } if record.fault == Faults::BUS_ERROR => {
                Some(cleared_s)
            }
            _ => None,
        });
        let cleared_s = cleared.expect("a clear event for the bus fault");
        assert!(
            (cleared_s - 1.0102).abs() < 1.5e-3,
            "cleared at {cleared_s}"
        );
    }

    #[test]
    fn each_fault_latches_with_its_reason() {
        let mut core = Core::new(CoreConfig::default());
        let mut tx = AliveCounter::default();
        run(&mut core, &mut tx, 0.0, 10, 0.0);
        // A bad CRC on the sensor ID.
        let good = protocol::encode(&sensors(0.0), tx.next());
        let mut bad = good;
        bad.payload_mut()[7] ^= 0xFF;
        core.on_frame(0.0101, &bad);
        core.tick(0.0102);
        assert_eq!(
            core.fault_memory().record(Faults::E2E).map(|r| r.reason),
            Some(Reason::E2e(good.id, Rejection::Crc))
        );
        assert_eq!(
            core.fault_memory()
                .record(Faults::SENSOR_INVALID)
                .map(|r| r.reason),
            Some(Reason::SensorRejected(Rejection::Crc))
        );
        // A foreign valve command names its ID.
        let cmd = ValveCommand {
            spool: 0.5,
            mode: ValveMode::Active,
        };
        let f = protocol::encode(&Message::ValveCommand(Corner::FrontLeft, cmd), 0);
        core.on_frame(0.0103, &f);
        core.tick(0.0104);
        assert_eq!(
            core.fault_memory()
                .record(Faults::FOREIGN_SENDER)
                .map(|r| r.reason),
            Some(Reason::ForeignCommand(f.id))
        );
        // No pressure frames yet, within the start-up grace: no fault.
        assert_eq!(core.fault_memory().record(Faults::PRESSURE_TIMEOUT), None);
        // Overruns from the shell latch with their count.
        core.set_cycle_stats(3, 0.002);
        core.tick(0.0105);
        assert_eq!(
            core.fault_memory()
                .record(Faults::OVERRUN)
                .map(|r| r.reason),
            Some(Reason::Overruns(3))
        );
        // Sensors stop: the timeout latches with the age it saw, and the
        // event faults clear 1 s after their last occurrence while the
        // timeout, still present, stays.
        for k in 0..1100 {
            core.tick(0.0106 + k as f64 * 1e-3);
        }
        match core
            .fault_memory()
            .record(Faults::SENSOR_TIMEOUT)
            .map(|r| r.reason)
        {
            Some(Reason::SensorAge(Some(a))) => assert!(a > 0.016 && a < 0.019, "age {a}"),
            r => panic!("sensor timeout reason {r:?}"),
        }
        let latched = core.fault_memory().latched();
        assert!(latched.contains(Faults::SENSOR_TIMEOUT));
        // No pressure frames at all, and the grace (1 s from the first tick
        // at 0.2 ms) is over: latched as never received, at its end.
        let p = core
            .fault_memory()
            .record(Faults::PRESSURE_TIMEOUT)
            .unwrap();
        assert_eq!(p.reason, Reason::PressureAge(None));
        assert!((p.first_s - 1.0002).abs() < 1.1e-3, "{}", p.first_s);
        for gone in [Faults::E2E, Faults::FOREIGN_SENDER, Faults::OVERRUN] {
            assert!(!latched.contains(gone), "{} still latched", gone.name());
        }
    }

    #[test]
    fn status_frames_come_at_the_status_rate() {
        let mut core = Core::new(CoreConfig::default());
        let mut tx = AliveCounter::default();
        let mut at = Vec::new();
        for k in 0..1100 {
            let t = k as f64 * 1e-3;
            let f = protocol::encode(&sensors(0.0), tx.next());
            core.on_frame(t, &f);
            if core.tick(t).status_frame.is_some() {
                at.push(k);
            }
        }
        // One at start (Init), one at once when Active is reached (third
        // valid frame), then every 100 ms from there.
        assert_eq!(&at[..3], &[0, 2, 102], "{at:?}");
        assert_eq!(at.iter().filter(|&&k| (100..1100).contains(&k)).count(), 10);
    }

    #[test]
    fn a_normal_start_is_init_then_active_with_nothing_latched() {
        // Regression: every start latched FaultSensorTimeout (and
        // FaultPressureTimeout) and showed Init → FailSafe → Active.
        let mut core = Core::new(CoreConfig::default());
        let mut tx = AliveCounter::default();
        let mut ptx = AliveCounter::default();
        let mut states = Vec::new();
        // The cycle runs 300 ms before the plant's first frame.
        for k in 0..300 {
            let t = core.tick(k as f64 * 1e-3);
            assert_eq!(
                (t.state, t.command.mode),
                (ControllerState::Init, ValveMode::Neutral)
            );
        }
        for k in 300..1500 {
            let now = k as f64 * 1e-3;
            let f = protocol::encode(&sensors(0.0), tx.next());
            core.on_frame(now, &f);
            if k % 10 == 0 {
                let p = protocol::encode(&pressures(), ptx.next());
                core.on_frame(now, &p);
            }
            let t = core.tick(now + 2e-4);
            if states.last() != Some(&t.state) {
                states.push(t.state);
            }
            assert_eq!(t.faults, Faults::empty(), "at {now} s");
        }
        assert_eq!(states, [ControllerState::Init, ControllerState::Active]);
        assert_eq!(core.pop_fault_event(), None, "nothing latched");
    }

    #[test]
    fn frames_still_missing_after_the_startup_grace_are_a_fault() {
        let mut core = Core::new(CoreConfig::default());
        let mut first_failsafe = None;
        for k in 0..1100 {
            let now = k as f64 * 1e-3;
            let t = core.tick(now);
            if t.state == ControllerState::FailSafe && first_failsafe.is_none() {
                first_failsafe = Some(now);
                assert!(t.faults.contains(Faults::SENSOR_TIMEOUT));
                assert!(t.faults.contains(Faults::PRESSURE_TIMEOUT));
                assert!(t.status_frame.is_some(), "the change is on the bus at once");
            }
        }
        let at = first_failsafe.expect("FailSafe after the grace");
        assert!((at - 1.0).abs() < 1.5e-3, "FailSafe at {at} s");
        assert_eq!(
            core.fault_memory()
                .record(Faults::SENSOR_TIMEOUT)
                .map(|r| r.reason),
            Some(Reason::SensorAge(None))
        );
    }

    #[test]
    fn a_state_change_sends_a_status_frame_at_once() {
        let mut core = Core::new(CoreConfig::default());
        let mut tx = AliveCounter::default();
        run(&mut core, &mut tx, 0.0, 50, 0.0);
        // Sensors stop: the tick that enters FailSafe carries the status.
        // Bounded, so a supervisor that never fails safe fails the test
        // rather than hanging it.
        let t = (1..=100)
            .map(|k| core.tick(0.049 + k as f64 * 1e-3))
            .find(|t| t.state == ControllerState::FailSafe)
            .expect("FailSafe within 100 ms of the last sensor frame");
        let s = decode_status(&t.status_frame.expect("status on the change"));
        assert_eq!(s.state, ControllerState::FailSafe);
        assert!(s.faults.contains(Faults::SENSOR_TIMEOUT));
    }
}
