//! The four-corner controller core: CAN FD frames in, frames out, time
//! passed in. What [`super::Core`] is for one corner, [`CarCore`] is for the
//! whole car in one real-time cycle.
//!
//! Receive ([`CarCore::on_frame`]): the FD sensor frame (`FdSensors`, all
//! four corners with their pressures) through its E2E receiver (format,
//! length, CRC, alive counter), then each corner on its own (valid bits,
//! stroke plausibility, health: the per-corner code [`super::Core`] uses);
//! the vehicle-dynamics frame through its own E2E receiver (its timeout and
//! plausibility are the feed-forward's, [`super::feedforward`]); the ride
//! request as in `Core`. Every rejection is counted ([`RxCounters`]), a
//! classic frame on an FD ID among them (`format_errors`).
//!
//! Tick ([`CarCore::tick`]): one supervisor for the car, judging the *worst*
//! corner: any corner's data stale or invalid makes the whole car `FailSafe`
//! and all four valves neutral (a car half driven rolls unevenly), within
//! the sensor timeout; it is `Active` again only when every corner has
//! `resume_valid_frames` fresh valid frames. The start-up grace is the
//! supervisor's (no fault before the first frame). The controller
//! ([`super::carctl`]) runs only while `Active`, and every spool passes the
//! supervisor's gate (limit, rate limit, neutral). Out: one FD valve-command
//! frame for the four corners, and the `FullCarStatus` frame at the status
//! rate and at once on a change of state, naming the corners at fault and
//! whether the feed-forward is off.
//!
//! Must not: read clocks, touch sockets, allocate.
use super::carctl::{CarControlConfig, CarController, CarInputs, CarOutput, CornerSample};
use super::faults::{FaultEvent, FaultMemory, Rejection};
use super::feedforward::VehicleSample;
use super::modal::{ModalError, CORNERS};
use super::rx::{CornerRx, RideRx, RxBook, StrokeLimits};
use super::shared::{CycleBook, LiveReasons};
use super::supervisor::{SensorHealth, Supervisor};
use super::{CoreConfig, CycleCore, CycleOut, RxCounters, SensorSample};
use crate::protocol::{
    self, e2e::COUNTER_MODULUS, AliveCounter, ControllerState, Corner, CornerFaults, E2eRx, Faults,
    Frame, FullCarStatus, Message, MessageKind, ValveCommand,
};

/// What one control instant of the car produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarTick {
    /// The valve commands after the supervisor, `[corner index]`.
    pub commands: [ValveCommand; CORNERS],
    /// Their FD frame.
    pub valve_frame: Frame,
    /// The status frame, when one is due.
    pub status_frame: Option<Frame>,
    /// Supervisor state after this tick.
    pub state: ControllerState,
    /// Faults latched at this tick.
    pub faults: Faults,
    /// Per-corner faults present at this tick.
    pub corner_faults: [CornerFaults; CORNERS],
    /// The feed-forward's input is lost or implausible.
    pub feed_forward_off: bool,
}

/// The four-corner core. See the module doc.
#[derive(Debug, Clone)]
pub struct CarCore {
    cfg: CoreConfig,
    ctl: CarController,
    supervisor: Supervisor,
    sensor_rx: E2eRx,
    vehicle_rx: E2eRx,
    ride: RideRx,
    valve_tx: AliveCounter,
    status_tx: AliveCounter,
    book: RxBook,
    corners: [CornerRx; CORNERS],
    /// Latest pressures per corner, Pa (B, A), and when they were valid.
    pressures: [(f64, f64); CORNERS],
    last_pressure_s: [Option<f64>; CORNERS],
    /// Per corner: a valid sample / valid pressures arrived since the last tick.
    sensor_new: [bool; CORNERS],
    pressure_new: [bool; CORNERS],
    /// A vehicle-dynamics frame was accepted since the last tick.
    vehicle_new: bool,
    vehicle: Option<VehicleSample>,
    /// The last accepted vehicle-dynamics frame: its counter, sample time
    /// and receive time (see [`VehicleSample::sample_s`]).
    vehicle_clock: Option<(u8, f64, f64)>,
    last_spool: [f64; CORNERS],
    last_output: Option<CarOutput>,
    prev_tick_s: Option<f64>,
    cyc: CycleBook,
    prev_corner_faults: [CornerFaults; CORNERS],
    prev_ff_off: bool,
}

/// The health of the worst corner: the oldest last valid frame (none if a
/// corner never had one), the fewest valid frames in a row, any rejected.
fn worst_health(c: &[CornerRx; CORNERS]) -> SensorHealth {
    let mut h = SensorHealth {
        last_valid_s: Some(f64::INFINITY),
        consecutive_valid: u32::MAX,
        last_invalid: false,
    };
    for r in c {
        h.last_valid_s = match (h.last_valid_s, r.health.last_valid_s) {
            (Some(a), Some(b)) => Some(a.min(b)),
            _ => None,
        };
        h.consecutive_valid = h.consecutive_valid.min(r.health.consecutive_valid);
        h.last_invalid |= r.health.last_invalid;
    }
    h
}

impl CarCore {
    /// A core in `Init`, valves neutral. `core` gives the shared settings
    /// (period, supervisor, status, plausibility, ride request, fault
    /// healing; its `corner`, `pid` and `strategy` are not used), `car` the
    /// four-corner controller.
    pub fn new(core: CoreConfig, car: CarControlConfig) -> Result<Self, ModalError> {
        let ctl = CarController::new(CarControlConfig {
            setpoint_m: core.setpoint_m,
            ..car
        })?;
        let loads = ctl.load_transfer().static_loads_n();
        let s = car.strut;
        Ok(Self {
            ctl,
            supervisor: Supervisor::new(core.supervisor),
            sensor_rx: E2eRx::new(core.max_counter_jump),
            vehicle_rx: E2eRx::new(core.max_counter_jump),
            ride: RideRx::new(core.max_counter_jump),
            valve_tx: AliveCounter::default(),
            status_tx: AliveCounter::default(),
            book: RxBook::default(),
            corners: [CornerRx::default(); CORNERS],
            pressures: std::array::from_fn(|i| (s.p_b_static_pa(loads[i]), s.p_a_static_pa)),
            last_pressure_s: [None; CORNERS],
            sensor_new: [false; CORNERS],
            pressure_new: [false; CORNERS],
            vehicle_new: false,
            vehicle: None,
            vehicle_clock: None,
            last_spool: [0.0; CORNERS],
            last_output: None,
            prev_tick_s: None,
            cyc: CycleBook::new(core.fault_clear_s),
            prev_corner_faults: [CornerFaults::default(); CORNERS],
            prev_ff_off: false,
            cfg: core,
        })
    }

    /// Receive-path counters.
    pub fn counters(&self) -> &RxCounters {
        &self.book.counters
    }

    /// Supervisor state.
    pub fn state(&self) -> ControllerState {
        self.supervisor.state()
    }

    /// The last valid sample of a corner.
    pub fn sample(&self, c: Corner) -> &SensorSample {
        &self.corners[c.index()].sample
    }

    /// The four-corner controller (for its figures).
    pub fn controller(&self) -> &CarController {
        &self.ctl
    }

    /// The controller's output of the last `Active` tick.
    pub fn last_output(&self) -> Option<&CarOutput> {
        self.last_output.as_ref()
    }

    /// The fault memory.
    pub fn fault_memory(&self) -> &FaultMemory {
        &self.cyc.memory
    }

    /// The next fault latch or clear not yet taken, oldest first.
    pub fn pop_fault_event(&mut self) -> Option<FaultEvent> {
        self.cyc.memory.pop_event()
    }

    /// Cycle statistics from the shell, reported in the status frame.
    pub fn set_cycle_stats(&mut self, overruns: u32, worst_period_error_s: f64) {
        self.cyc.overruns = overruns;
        self.cyc.worst_period_error_s = worst_period_error_s;
    }

    /// Whether the shell's CAN bus is in error (as [`super::Core::set_bus_fault`]).
    pub fn set_bus_fault(&mut self, in_error: bool) {
        self.cyc.set_bus_fault(in_error);
    }

    /// New shared tunables at a cycle boundary: the ride-height setpoint,
    /// the supervisor's tuning, the plausibility, status, pressure and
    /// ride-request settings and the fault healing time; the period, the
    /// counter jump and the four-corner controller's own tables are kept
    /// (they need a restart).
    pub fn reconfigure(&mut self, cfg: &CoreConfig) {
        let mut new = *cfg;
        new.period_s = self.cfg.period_s;
        new.supervisor.period_s = self.cfg.supervisor.period_s;
        new.max_counter_jump = self.cfg.max_counter_jump;
        self.supervisor.set_config(new.supervisor);
        self.cyc.memory.set_clear_after_s(new.fault_clear_s);
        let car = CarControlConfig {
            setpoint_m: new.setpoint_m,
            ..*self.ctl.config()
        };
        self.ctl.reconfigure(&car);
        self.cfg = new;
    }

    fn reject_all(&mut self, why: Rejection) {
        for c in &mut self.corners {
            c.reject(why);
        }
    }

    /// A frame arrived at `rx_time_s`.
    pub fn on_frame(&mut self, rx_time_s: f64, frame: &Frame) {
        let id = frame.id;
        let decoded = match self.book.decode(frame) {
            Ok(d) => d,
            Err(why) => {
                if let (Some(why), true) = (why, id == protocol::ID_FD_SENSORS) {
                    self.reject_all(why);
                }
                return;
            }
        };
        match decoded.msg {
            Message::FdSensors(g) => {
                if let Err(why) = self
                    .book
                    .check_counter(&mut self.sensor_rx, id, decoded.counter)
                {
                    self.reject_all(why);
                    return;
                }
                let lim = StrokeLimits {
                    stroke_limit_m: self.cfg.stroke_limit_m,
                    max_stroke_rate_m_s: self.cfg.max_stroke_rate_m_s,
                    cycle_s: f64::from(
                        protocol::message_spec(MessageKind::FdSensors).cycle_time_ms,
                    ) * 1e-3,
                };
                let mut all_ok = true;
                for c in Corner::ALL {
                    let i = c.index();
                    let Some(s) = g.get(c).copied() else {
                        self.book.counters.invalid_signals += 1;
                        self.corners[i].reject(Rejection::InvalidSignal);
                        all_ok = false;
                        continue;
                    };
                    let valid = s.stroke_valid && s.body_accel_valid && s.wheel_accel_valid;
                    let sample = SensorSample {
                        stroke_m: s.stroke_m,
                        body_accel_m_s2: s.body_accel_m_s2,
                        wheel_accel_m_s2: s.wheel_accel_m_s2,
                    };
                    let accepted = self.corners[i]
                        .accept(
                            &mut self.book,
                            &lim,
                            rx_time_s,
                            decoded.counter,
                            valid,
                            sample,
                        )
                        .is_ok();
                    all_ok &= accepted;
                    self.sensor_new[i] |= accepted;
                    if s.pressures_valid && s.p_b_pa.is_finite() && s.p_a_pa.is_finite() {
                        self.pressures[i] = (s.p_b_pa, s.p_a_pa);
                        self.last_pressure_s[i] = Some(rx_time_s);
                        self.pressure_new[i] = true;
                    }
                }
                if all_ok {
                    self.book.counters.ok += 1;
                }
            }
            Message::VehicleDynamics(v) => {
                if self
                    .book
                    .check_counter(&mut self.vehicle_rx, id, decoded.counter)
                    .is_err()
                {
                    return;
                }
                self.book.counters.ok += 1;
                self.vehicle_new = true;
                let sample_s = self.vehicle_sample_time(rx_time_s, decoded.counter);
                self.vehicle = Some(VehicleSample {
                    rx_s: rx_time_s,
                    sample_s,
                    dynamics: super::feedforward::VehicleDynamics {
                        a_x_m_s2: v.a_x_m_s2,
                        a_y_m_s2: v.a_y_m_s2,
                        yaw_rate_rad_s: v.yaw_rate_rad_s,
                        speed_m_s: v.speed_m_s,
                    },
                    valid: v.a_x_valid && v.a_y_valid && v.yaw_rate_valid && v.speed_valid,
                });
            }
            Message::RideRequest(r) => {
                let limit = self.cfg.ride_offset_limit_m;
                self.ride
                    .on_request(&mut self.book, rx_time_s, id, decoded.counter, &r, limit);
            }
            Message::ValveCommands(_) => {
                // Our own frames are not looped back: someone else sent it.
                self.book.counters.foreign_commands += 1;
                self.book.foreign_id = id;
            }
            _ => {}
        }
    }

    /// The sample time of an accepted vehicle-dynamics frame received at
    /// `rx_s` with alive counter `counter`: the previous one's plus the
    /// counter steps times the frame's cycle time, while those account for
    /// the receive gap within one cycle (an unbroken run); otherwise the
    /// previous one's plus the receive gap (the first frame: its receive
    /// time).
    fn vehicle_sample_time(&mut self, rx_s: f64, counter: u8) -> f64 {
        let cycle_s =
            f64::from(protocol::message_spec(MessageKind::VehicleDynamics).cycle_time_ms) * 1e-3;
        let sample_s = match self.vehicle_clock {
            Some((c, t, rx)) => {
                let steps = f64::from((counter + COUNTER_MODULUS - c) % COUNTER_MODULUS);
                let gap_s = rx_s - rx;
                if (gap_s - steps * cycle_s).abs() <= cycle_s {
                    t + steps * cycle_s
                } else {
                    t + gap_s
                }
            }
            None => rx_s,
        };
        self.vehicle_clock = Some((counter, sample_s, rx_s));
        sample_s
    }

    /// One control instant at `now_s`.
    pub fn tick(&mut self, now_s: f64) -> CarTick {
        let before = self.supervisor.state();
        let health = worst_health(&self.corners);
        let state = self.supervisor.update(now_s, &health);
        let dt_s = match self.prev_tick_s {
            // In whole periods: the loops do not see the scheduler's jitter.
            Some(p) => self
                .supervisor
                .in_whole_periods_s((now_s - p).clamp(1e-6, 0.1)),
            None => self.cfg.period_s,
        };
        self.prev_tick_s = Some(now_s);
        let pressure_fresh: [bool; CORNERS] = std::array::from_fn(|i| {
            self.last_pressure_s[i].is_some_and(|t| now_s - t <= self.cfg.pressure_timeout_s)
        });
        let inputs = CarInputs {
            corners: std::array::from_fn(|i| {
                let s = &self.corners[i].sample;
                CornerSample {
                    stroke_m: s.stroke_m,
                    body_accel_m_s2: s.body_accel_m_s2,
                    wheel_accel_m_s2: s.wheel_accel_m_s2,
                    p_b_pa: self.pressures[i].0,
                    p_a_pa: self.pressures[i].1,
                    pressures_valid: pressure_fresh[i],
                }
            }),
            vehicle: self.vehicle,
            setpoint_offset_m: self.ride.offset_m(now_s, self.cfg.ride_request_timeout_s),
            sensors_new: self.sensor_new,
            pressures_new: self.pressure_new,
        };
        self.sensor_new = [false; CORNERS];
        self.pressure_new = [false; CORNERS];
        self.vehicle_new = false;
        let requested = if state == ControllerState::Active {
            if before != ControllerState::Active {
                self.ctl.reset();
            }
            let out = self.ctl.step(now_s, dt_s, &inputs);
            self.last_output = Some(out);
            out.spool
        } else {
            [0.0; CORNERS]
        };
        let sup = &self.supervisor;
        let last = &mut self.last_spool;
        let commands: [ValveCommand; CORNERS] =
            std::array::from_fn(|i| sup.gate_valve(requested[i], dt_s, &mut last[i]));
        if state == ControllerState::Active {
            let sent = commands.map(|c| match c.mode {
                crate::protocol::ValveMode::Active => c.spool,
                crate::protocol::ValveMode::Neutral => 0.0,
            });
            self.ctl.commit(&sent);
        }
        // Per corner: stale (after the start-up wait), rejected, pressures.
        let waiting = self.supervisor.within_startup_grace(now_s);
        let corner_faults: [CornerFaults; CORNERS] = std::array::from_fn(|i| {
            let h = &self.corners[i].health;
            let mut f = 0u8;
            let never = h.last_valid_s.is_none();
            let excused = never && waiting;
            if !(self.supervisor.is_fresh(now_s, h.last_valid_s) || excused) {
                f |= CornerFaults::SENSOR_TIMEOUT.0;
            }
            if h.last_invalid {
                f |= CornerFaults::SENSOR_INVALID.0;
            }
            let excused = self.last_pressure_s[i].is_none() && waiting;
            if !(pressure_fresh[i] || excused) {
                f |= CornerFaults::PRESSURE.0;
            }
            CornerFaults(f)
        });
        // The feed-forward's verdict of the last controlled instant.
        let ff_off = self.last_output.is_some_and(|o| o.ff.status.is_fault());
        if state != before || corner_faults != self.prev_corner_faults || ff_off != self.prev_ff_off
        {
            // A change is on the bus at once, naming the corner.
            self.cyc.status_now(now_s);
        }
        self.prev_corner_faults = corner_faults;
        self.prev_ff_off = ff_off;
        self.emit(now_s, commands, corner_faults, ff_off)
    }

    /// Shutdown: `Stopping`, all valves neutral, and a status frame.
    pub fn stop(&mut self, now_s: f64) -> CarTick {
        self.supervisor.stop();
        self.cyc.next_status_s = now_s;
        let (sup, dt) = (&self.supervisor, self.cfg.period_s);
        let last = &mut self.last_spool;
        let commands: [ValveCommand; CORNERS] =
            std::array::from_fn(|i| sup.gate_valve(0.0, dt, &mut last[i]));
        let cf = self.prev_corner_faults;
        let ff = self.prev_ff_off;
        self.emit(now_s, commands, cf, ff)
    }

    fn update_faults(&mut self, now_s: f64, corner_faults: &[CornerFaults; CORNERS]) -> Faults {
        let mut f = self.supervisor.faults();
        let pressure_missing = corner_faults
            .iter()
            .any(|c| c.contains(CornerFaults::PRESSURE));
        if pressure_missing {
            f.insert(Faults::PRESSURE_TIMEOUT);
        }
        let age = |t: Option<f64>| t.map(|t| now_s - t);
        // The oldest corner's pressures (None: a corner never had any).
        let pressure_age = self
            .last_pressure_s
            .iter()
            .try_fold(0.0f64, |a, t| age(*t).map(|b| a.max(b)));
        let live = LiveReasons {
            sensor_age_s: age(worst_health(&self.corners).last_valid_s),
            sensor_rejection: self
                .corners
                .iter()
                .find(|c| c.health.last_invalid)
                .map_or(Rejection::Crc, |c| c.rejection),
            pressure_age_s: pressure_age,
        };
        self.cyc.latch(now_s, f, &self.book, live)
    }

    fn emit(
        &mut self,
        now_s: f64,
        commands: [ValveCommand; CORNERS],
        corner_faults: [CornerFaults; CORNERS],
        feed_forward_off: bool,
    ) -> CarTick {
        let state = self.supervisor.state();
        let faults = self.update_faults(now_s, &corner_faults);
        let valve_frame = protocol::encode(&Message::ValveCommands(commands), self.valve_tx.next());
        let status_frame = if self.cyc.status_due(now_s, self.cfg.status_period_s) {
            let status = FullCarStatus {
                state,
                faults,
                corner_faults,
                feed_forward_off,
                overruns: self.cyc.overruns_u16(),
                worst_period_error_s: self.cyc.worst_period_error_s,
            };
            Some(protocol::encode(
                &Message::FullCarStatus(status),
                self.status_tx.next(),
            ))
        } else {
            None
        };
        CarTick {
            commands,
            valve_frame,
            status_frame,
            state,
            faults,
            corner_faults,
            feed_forward_off,
        }
    }
}

impl From<CarTick> for CycleOut {
    fn from(t: CarTick) -> Self {
        Self {
            valve_frame: t.valve_frame,
            status_frame: t.status_frame,
            state: t.state,
            faults: t.faults,
        }
    }
}

impl CarCore {
    /// The LQG design of the ride term (`car.strategy = "lqg"`), bumpless
    /// on a change; other strategies keep it unused.
    pub fn set_lqg_gains(&mut self, gains: &crate::control::lqg::LqgGains) {
        self.ctl.set_lqg_gains(gains)
    }
}

impl CycleCore for CarCore {
    fn rx_ids(&self) -> [u32; 4] {
        [
            protocol::ID_FD_SENSORS,
            protocol::ID_VEHICLE_DYNAMICS,
            protocol::ID_RIDE_REQUEST,
            protocol::ID_VALVE_COMMANDS,
        ]
    }
    fn on_frame(&mut self, rx_time_s: f64, frame: &Frame) {
        CarCore::on_frame(self, rx_time_s, frame)
    }
    fn tick(&mut self, now_s: f64) -> CycleOut {
        CarCore::tick(self, now_s).into()
    }
    fn stop(&mut self, now_s: f64) -> CycleOut {
        CarCore::stop(self, now_s).into()
    }
    fn set_bus_fault(&mut self, in_error: bool) {
        CarCore::set_bus_fault(self, in_error)
    }
    fn set_cycle_stats(&mut self, overruns: u32, worst_period_error_s: f64) {
        CarCore::set_cycle_stats(self, overruns, worst_period_error_s)
    }
    fn pop_fault_event(&mut self) -> Option<FaultEvent> {
        CarCore::pop_fault_event(self)
    }
    fn counters(&self) -> &RxCounters {
        CarCore::counters(self)
    }
    fn fault_memory(&self) -> &FaultMemory {
        CarCore::fault_memory(self)
    }
    fn last_sensor_rx_s(&self) -> Option<f64> {
        worst_health(&self.corners).last_valid_s
    }
    fn sample_complete(&self) -> bool {
        let vehicle_cycle_s =
            f64::from(protocol::message_spec(MessageKind::VehicleDynamics).cycle_time_ms) * 1e-3;
        let vehicle_due = worst_health(&self.corners).last_valid_s.is_some_and(|rx| {
            super::shared::slow_frame_due(
                rx,
                self.vehicle.map(|v| v.rx_s),
                vehicle_cycle_s,
                self.cfg.period_s,
            )
        });
        self.sensor_new.iter().all(|&n| n) && (self.vehicle_new || !vehicle_due)
    }
    fn reconfigure(&mut self, cfg: &CoreConfig) {
        CarCore::reconfigure(self, cfg)
    }
    fn set_lqg_gains(&mut self, gains: &crate::control::lqg::LqgGains) {
        CarCore::set_lqg_gains(self, gains)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{
        CornerSample as WireSample, FrameFormat, SensorGroup, ValveMode, VehicleDynamics,
    };

    fn wire(stroke_m: f64, valid: bool) -> WireSample {
        WireSample {
            stroke_m,
            p_b_pa: 67.9e5,
            p_a_pa: 15e5,
            stroke_valid: valid,
            body_accel_valid: valid,
            wheel_accel_valid: valid,
            pressures_valid: valid,
            ..Default::default()
        }
    }

    fn sensors(strokes: [f64; 4], valid: [bool; 4], counter: u8) -> Frame {
        let g = SensorGroup::all(std::array::from_fn(|i| wire(strokes[i], valid[i])));
        protocol::encode(&Message::FdSensors(g), counter)
    }

    fn vehicle(a_y: f64, counter: u8) -> Frame {
        let v = VehicleDynamics {
            a_y_m_s2: a_y,
            yaw_rate_rad_s: a_y / 20.0,
            speed_m_s: 20.0,
            a_x_valid: true,
            a_y_valid: true,
            yaw_rate_valid: true,
            speed_valid: true,
            ..Default::default()
        };
        protocol::encode(&Message::VehicleDynamics(v), counter)
    }

    fn core() -> CarCore {
        CarCore::new(CoreConfig::default(), CarControlConfig::default()).unwrap()
    }

    fn status(f: &Frame) -> FullCarStatus {
        match protocol::decode(f).unwrap().msg {
            Message::FullCarStatus(s) => s,
            m => panic!("{m:?}"),
        }
    }

    /// `n` ms of 1 kHz sensor frames from `t0` (with `valid` per corner)
    /// and 100 Hz vehicle frames, a tick after each; the ticks.
    fn run(
        c: &mut CarCore,
        tx: &mut [AliveCounter; 2],
        t0: f64,
        n: usize,
        strokes: [f64; 4],
        valid: [bool; 4],
    ) -> Vec<CarTick> {
        (0..n)
            .map(|k| {
                let t = t0 + k as f64 * 1e-3;
                c.on_frame(t, &sensors(strokes, valid, tx[0].next()));
                if k % 10 == 0 {
                    c.on_frame(t, &vehicle(0.0, tx[1].next()));
                }
                c.tick(t + 2e-4)
            })
            .collect()
    }

    #[test]
    fn a_sample_is_complete_when_every_corner_is_new_and_valid_until_the_tick() {
        let mut car = core();
        let c: &mut dyn CycleCore = &mut car;
        let mut tx = [AliveCounter::default(), AliveCounter::default()];
        assert!(!c.sample_complete());
        c.on_frame(0.0, &vehicle(0.0, tx[1].next()));
        assert!(!c.sample_complete(), "the vehicle frame is not a sample");
        c.on_frame(0.0001, &sensors([0.0; 4], [true; 4], tx[0].next()));
        assert!(c.sample_complete());
        c.tick(0.0002);
        assert!(!c.sample_complete(), "the tick used it");
        // One corner invalid: not complete.
        c.on_frame(
            0.001,
            &sensors([0.0; 4], [true, true, false, true], tx[0].next()),
        );
        assert!(!c.sample_complete());
        c.on_frame(0.002, &sensors([0.0; 4], [true; 4], tx[0].next()));
        assert!(c.sample_complete());
        c.tick(0.0021);
        // Ten periods after the vehicle frame: the sample waits for the
        // vehicle frame of its period.
        c.on_frame(0.0101, &sensors([0.0; 4], [true; 4], tx[0].next()));
        assert!(!c.sample_complete(), "the vehicle frame is due");
        c.on_frame(0.01012, &vehicle(0.0, tx[1].next()));
        assert!(c.sample_complete());
        c.tick(0.0102);
        c.on_frame(0.0111, &sensors([0.0; 4], [true; 4], tx[0].next()));
        assert!(c.sample_complete(), "not due a period later");
        c.tick(0.0112);
        // The vehicle sender gone (16 periods): no longer waited for.
        c.on_frame(0.0261, &sensors([0.0; 4], [true; 4], tx[0].next()));
        assert!(c.sample_complete());
    }

    #[test]
    fn vehicle_samples_are_timed_by_their_counters_not_their_arrival() {
        let mut c = core();
        // 100 Hz frames arriving with jitter, one lost: the sample times step
        // by whole cycles.
        let rx = [(0u8, 1.0), (1, 1.0103), (3, 1.0298), (4, 1.0391)];
        let mut got = Vec::new();
        for (counter, t) in rx {
            c.on_frame(t, &vehicle(1.0, counter));
            got.push(c.vehicle.expect("accepted").sample_s);
        }
        for (g, want) in got.iter().zip([1.0, 1.01, 1.03, 1.04]) {
            assert!((g - want).abs() < 1e-12, "{got:?}");
        }
        // A gap the counters do not account for (170 ms, one step): the
        // receive gap is taken for that frame.
        c.on_frame(1.2091, &vehicle(1.0, 5));
        let s = c.vehicle.unwrap().sample_s;
        assert!((s - (1.04 + 0.17)).abs() < 1e-12, "{s}");
    }

    #[test]
    fn a_normal_start_drives_all_four_valves_from_one_frame() {
        let mut c = core();
        let mut tx = [AliveCounter::default(), AliveCounter::default()];
        let ticks = run(&mut c, &mut tx, 0.0, 600, [0.01, 0.01, 0.0, 0.0], [true; 4]);
        let states: Vec<_> = ticks.iter().map(|t| t.state).collect();
        assert_eq!(
            states[..3],
            [
                ControllerState::Init,
                ControllerState::Init,
                ControllerState::Active
            ]
        );
        let last = ticks.last().unwrap();
        assert_eq!(last.faults, Faults::empty());
        assert_eq!(last.corner_faults, [CornerFaults::default(); 4]);
        assert!(!last.feed_forward_off);
        // Front 10 mm high: the front valves lower, the rear ones raise
        // (heave down, pitch nose down), all through one FD frame.
        match protocol::decode(&last.valve_frame).unwrap().msg {
            Message::ValveCommands(v) => {
                assert!(v.iter().all(|v| v.mode == ValveMode::Active));
                assert!(v[0].spool < 0.0 && v[1].spool < 0.0, "{v:?}");
                assert!((v[0].spool - v[1].spool).abs() < 1e-4, "{v:?}");
            }
            m => panic!("{m:?}"),
        }
        assert_eq!(last.valve_frame.format, FrameFormat::Fd);
        assert_eq!(c.pop_fault_event(), None, "nothing latched at start");
    }

    #[test]
    fn one_bad_corner_makes_all_four_neutral_and_the_status_names_it() {
        let mut c = core();
        let mut tx = [AliveCounter::default(), AliveCounter::default()];
        run(&mut c, &mut tx, 0.0, 200, [0.0; 4], [true; 4]);
        // Rear-left's valid bits cleared from 0.2 s on.
        let bad = [true, true, false, true];
        let ticks = run(&mut c, &mut tx, 0.2, 40, [0.0; 4], bad);
        let (k, t) = ticks
            .iter()
            .enumerate()
            .find(|(_, t)| t.state == ControllerState::FailSafe)
            .expect("FailSafe");
        // The last valid frame of RL came at 0.199 s: neutral within the
        // 20 ms timeout (less a period and the wake margin).
        let at = 0.2 + k as f64 * 1e-3 + 2e-4;
        assert!(
            at - 0.199 <= 0.0172 + 1e-9,
            "neutral {} s after",
            at - 0.199
        );
        assert!(t
            .commands
            .iter()
            .all(|v| v.mode == ValveMode::Neutral && v.spool == 0.0));
        let s = status(t.status_frame.as_ref().expect("a status frame at once"));
        assert_eq!(s.state, ControllerState::FailSafe);
        assert!(s.corner_faults[2].contains(CornerFaults::SENSOR_INVALID));
        assert!(s.corner_faults[2].contains(CornerFaults::SENSOR_TIMEOUT));
        for i in [0, 1, 3] {
            assert_eq!(s.corner_faults[i], CornerFaults::default(), "corner {i}");
        }
        // RL back, but FR now bad: still FailSafe; all four good: Active
        // after resume_valid_frames.
        let ticks = run(
            &mut c,
            &mut tx,
            0.3,
            20,
            [0.0; 4],
            [true, false, true, true],
        );
        assert!(ticks.iter().all(|t| t.state == ControllerState::FailSafe));
        let ticks = run(&mut c, &mut tx, 0.32, 3, [0.0; 4], [true; 4]);
        assert_eq!(ticks[1].state, ControllerState::FailSafe);
        assert_eq!(ticks[2].state, ControllerState::Active);
    }

    #[test]
    fn rejected_frames_are_counted_a_classic_frame_on_the_fd_id_among_them() {
        let mut c = core();
        let mut tx = [AliveCounter::default(), AliveCounter::default()];
        run(&mut c, &mut tx, 0.0, 10, [0.0; 4], [true; 4]);
        let good = sensors([0.0; 4], [true; 4], tx[0].next());
        let classic = Frame::new(good.id, FrameFormat::Classic, &good.payload()[..8]).unwrap();
        c.on_frame(0.0101, &classic);
        assert_eq!(c.counters().format_errors, 1);
        let mut bad = good;
        bad.payload_mut()[3] ^= 0x10;
        c.on_frame(0.0102, &bad);
        assert_eq!(c.counters().crc_errors, 1);
        c.on_frame(0.0103, &good);
        c.on_frame(0.0104, &good);
        assert_eq!(c.counters().counter_repeats, 1);
        // A stroke jump on one corner: that corner implausible, not the frame's others.
        c.on_frame(
            0.0114,
            &sensors([0.0, 0.05, 0.0, 0.0], [true; 4], tx[0].next()),
        );
        assert_eq!(c.counters().implausible, 1);
        assert_eq!(c.sample(Corner::FrontRight).stroke_m, 0.0);
        let t = c.tick(0.0115);
        assert!(t.faults.contains(Faults::E2E));
        assert!(t.corner_faults[1].contains(CornerFaults::SENSOR_INVALID));
        assert!(!t.corner_faults[0].contains(CornerFaults::SENSOR_INVALID));
        // Someone else's valve commands on our ID.
        c.on_frame(0.0116, &t.valve_frame);
        assert_eq!(c.counters().foreign_commands, 1);
        assert!(c.tick(0.0117).faults.contains(Faults::FOREIGN_SENDER));
    }

    #[test]
    fn lost_vehicle_dynamics_turn_the_feed_forward_off_and_levelling_goes_on() {
        let mut c = core();
        let mut tx = [AliveCounter::default(), AliveCounter::default()];
        let t = run(&mut c, &mut tx, 0.0, 1000, [0.0; 4], [true; 4]);
        assert!(!t.last().unwrap().feed_forward_off);
        // Sensor frames only from 1 s on: the vehicle frame times out (30 ms).
        let mut ticks = Vec::new();
        for k in 0..100 {
            let t = 1.0 + k as f64 * 1e-3;
            c.on_frame(t, &sensors([0.002; 4], [true; 4], tx[0].next()));
            ticks.push(c.tick(t + 2e-4));
        }
        let off = ticks
            .iter()
            .position(|t| t.feed_forward_off)
            .expect("ff off");
        assert!(
            (0.02..0.04).contains(&(off as f64 * 1e-3)),
            "off after {off} ms"
        );
        let s = ticks[off]
            .status_frame
            .as_ref()
            .expect("status on the change");
        assert!(status(s).feed_forward_off);
        let last = ticks.last().unwrap();
        assert_eq!(last.state, ControllerState::Active);
        assert!(
            last.commands.iter().all(|v| v.spool < 0.0),
            "levelling goes on"
        );
        let ff = c.last_output().unwrap().ff;
        assert!(
            ff.weight < 1.0 && ff.weight > 0.8,
            "ramping out: {}",
            ff.weight
        );
    }

    #[test]
    fn reconfigure_takes_the_setpoint_and_the_supervisor_tuning() {
        let mut c = core();
        let mut tx = [AliveCounter::default(), AliveCounter::default()];
        run(&mut c, &mut tx, 0.0, 100, [0.0; 4], [true; 4]);
        let cfg = CoreConfig {
            setpoint_m: 0.01,
            supervisor: crate::control::supervisor::SupervisorConfig {
                spool_limit: 0.5,
                ..Default::default()
            },
            ..CoreConfig::default()
        };
        c.reconfigure(&cfg);
        assert_eq!(c.controller().config().setpoint_m, 0.01);
        // 10 mm below the new ride height: every corner raises.
        let t = run(&mut c, &mut tx, 0.1, 200, [0.0; 4], [true; 4]);
        let last = t.last().unwrap();
        assert!(
            last.commands
                .iter()
                .all(|v| v.spool > 0.0 && v.spool <= 0.5),
            "{:?}",
            last.commands
        );
    }
}
