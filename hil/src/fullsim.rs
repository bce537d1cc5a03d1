//! The full car's offline run: a full-car plant on its two-track road,
//! driven by the scenario's manoeuvre and payload, one sensor period at a
//! time, and the vehicle metrics of the run ([`metrics`]).
//!
//! [`FullBench`] is pure (time is the step count, no clock, no I/O): each
//! period it holds the valve commands, samples the road under each tyre, the
//! manoeuvre's `a_y`, `a_x` and the payload at the middle of each sub-step,
//! steps the plant and records the ground truth; then it samples the
//! sensors of all four corners into one CAN FD sensor frame (`FdSensors`:
//! noise, bias and the wire's quantisation as the quarter car's bench), and
//! at the vehicle-dynamics frame's rate (100 Hz) encodes the scenario's
//! `a_x`, `a_y`, yaw rate `a_y/V` and speed `V` as the vehicle's bus would.
//! Its valve driver takes the FD valve frame (`ValveCommands`, four
//! corners) with the quarter car's E2E checks and timeout. For the HIL
//! fault session it can put faults into its own frames ([`FrameFaults`]:
//! a corner's valid bits cleared, the vehicle-dynamics frame left out or
//! implausible, each over a window of simulated time).
//!
//! Variants: `passive` (the passive full car), `hydro-neutral` (the
//! hydropneumatic car, valves neutral) and `active`: the hydropneumatic car
//! under hpsd's four-corner core ([`hps::control::car::CarCore`]) in
//! lockstep, as the quarter car's [`crate::sim`] runs `Core`: each period
//! the bench's frames go to the core, it ticks, and its valve frame drives
//! the valves from the next period on.
use crate::bench::{BenchParams, BenchStats, Noise, SensorParams, ValveDriver};
use crate::model::fullcar::{FullInputs, FullPlant, FullTruth};
use crate::model::params::{ParamError, PlantParams};
use crate::model::StaticState;
use crate::plants;
use crate::road::TwoTrackRoad;
use crate::scenario::{Car, Scenario, Variant};
use hps::config::Config;
use hps::control::car::CarCore;
use hps::control::modal::ModalError;
use hps::protocol::{
    self, AliveCounter, CornerSample, Frame, Message, MessageKind, SensorGroup, VehicleDynamics,
};
use std::time::Instant;

pub mod metrics;

pub use metrics::{CornerMetrics, VehicleMetrics};

/// Why a full-car run could not start.
#[derive(Debug, thiserror::Error)]
pub enum FullSimError {
    /// The plant parameters are not valid for the full car.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// The scenario is not a full-car scenario.
    #[error("scenario {0}: not a full-car scenario (car = \"full\")")]
    NotFullCar(String),
    /// The variant does not run on the full car.
    #[error("variant `{0}` does not run on the full car: passive, hydro-neutral, active")]
    Variant(&'static str),
    /// The four-corner controller cannot be built from the controller's
    /// configuration. The cause is in the message, not also a `source()`
    /// (no `#[from]`): a chain printer (anyhow's `{:#}`) would print it twice.
    #[error("the four-corner controller: {0}")]
    Controller(ModalError),
}

impl From<ModalError> for FullSimError {
    fn from(e: ModalError) -> Self {
        FullSimError::Controller(e)
    }
}

/// One recorded sample of the full car.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FullRecord {
    /// Simulated time, s.
    pub t_s: f64,
    /// Lateral acceleration of the manoeuvre at `t_s`, m/s², + left.
    pub a_y_m_s2: f64,
    /// Longitudinal acceleration of the manoeuvre at `t_s`, m/s², + forward.
    pub a_x_m_s2: f64,
    /// Ground truth at `t_s`.
    pub truth: FullTruth,
}

/// Frames produced by one period of the full car's bench.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FullOut {
    /// The FD sensor frame of the four corners.
    pub sensors: Frame,
    /// The vehicle-dynamics frame, at its rate.
    pub vehicle: Option<Frame>,
}

/// A window of simulated time, `[from_s, from_s + for_s)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Start, s.
    pub from_s: f64,
    /// Length, s.
    pub for_s: f64,
}

impl Window {
    /// Whether `t_s` lies in the window.
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.from_s - 1e-9 && t_s < self.from_s + self.for_s - 1e-9
    }
}

/// Faults the bench puts into its own frames, for the HIL fault session
/// (none by default): a sensor ECU that loses a corner, a vehicle bus that
/// loses the vehicle-dynamics frame or sends it implausible.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrameFaults {
    /// The corner (index) whose valid bits FdSensors clears in the window.
    pub corner_invalid: Option<(usize, Window)>,
    /// VehicleDynamics is not sent in the window.
    pub vehicle_lost: Option<Window>,
    /// VehicleDynamics carries `a_y` = [`IMPLAUSIBLE_A_Y_M_S2`] in the
    /// window (beyond any plausible car's).
    pub vehicle_implausible: Option<Window>,
}

/// The lateral acceleration of an implausible vehicle-dynamics frame, m/s²
/// (2 g; hpsd's default limit is 12 m/s²).
pub const IMPLAUSIBLE_A_Y_M_S2: f64 = 20.0;

/// What the bench's [`FrameFaults`] did, frame by frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct FrameFaultCounts {
    /// FdSensors frames sent with a corner's valid bits cleared.
    pub corner_invalid_frames: u64,
    /// VehicleDynamics frames left out.
    pub vehicle_frames_dropped: u64,
    /// VehicleDynamics frames sent implausible.
    pub vehicle_frames_implausible: u64,
}

/// The full car's bench: plant, road, manoeuvre and payload, sensors and
/// valve driver. See the module doc.
pub struct FullBench {
    plant: Box<dyn FullPlant + Send>,
    road: TwoTrackRoad,
    scenario: Scenario,
    g_m_s2: f64,
    params: BenchParams,
    sensors: SensorParams,
    noise: Noise,
    k: u64,
    /// Periods between vehicle-dynamics frames.
    vehicle_every: u64,
    sensor_tx: AliveCounter,
    vehicle_tx: AliveCounter,
    valve: ValveDriver<4>,
    stats: BenchStats,
    vehicle_frames: u64,
    records: Vec<FullRecord>,
    faults: FrameFaults,
    fault_counts: FrameFaultCounts,
}

impl FullBench {
    /// A bench at t = 0 around `plant` (at its initial state).
    pub fn new(
        plant: Box<dyn FullPlant + Send>,
        road: TwoTrackRoad,
        scenario: Scenario,
        g_m_s2: f64,
        params: BenchParams,
        sensors: SensorParams,
    ) -> Self {
        let n = (scenario.duration_s / params.sensor_period_s).ceil() as usize + 1;
        let vehicle_s =
            f64::from(protocol::message_spec(MessageKind::VehicleDynamics).cycle_time_ms) * 1e-3;
        let mut b = Self {
            plant,
            road,
            scenario,
            g_m_s2,
            vehicle_every: ((vehicle_s / params.sensor_period_s).round() as u64).max(1),
            params,
            sensors,
            noise: Noise::new(sensors.seed),
            k: 0,
            sensor_tx: AliveCounter::default(),
            vehicle_tx: AliveCounter::default(),
            valve: ValveDriver::new(),
            stats: BenchStats::default(),
            vehicle_frames: 0,
            records: Vec::with_capacity(n),
            faults: FrameFaults::default(),
            fault_counts: FrameFaultCounts::default(),
        };
        b.record();
        b
    }

    /// The bench with `faults` in its frames.
    pub fn with_faults(mut self, faults: FrameFaults) -> Self {
        self.faults = faults;
        self
    }

    /// What the frame faults did so far.
    pub fn fault_counts(&self) -> FrameFaultCounts {
        self.fault_counts
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.k as f64 * self.params.sensor_period_s
    }

    /// Whether the scenario's duration has been simulated.
    pub fn done(&self) -> bool {
        crate::bench::finished(self.time_s(), &self.scenario)
    }

    /// The plant's inputs at `t_s` with the current valve commands.
    pub fn inputs(&self, t_s: f64) -> FullInputs {
        let road = self.road.at(t_s);
        let (x, y) = self.scenario.payload_xy_m();
        FullInputs {
            spool_cmd: self.valve.spool,
            road_m: road.map(|r| r.z_m),
            road_rate_m_s: road.map(|r| r.rate_m_s),
            a_y_m_s2: self.scenario.manoeuvre.a_y_g(t_s) * self.g_m_s2,
            a_x_m_s2: self.scenario.manoeuvre.a_x_g(t_s) * self.g_m_s2,
            payload_n: self.scenario.load_n(t_s, self.g_m_s2),
            payload_x_m: x,
            payload_y_m: y,
        }
    }

    fn record(&mut self) {
        let t_s = self.time_s();
        self.records.push(FullRecord {
            t_s,
            a_y_m_s2: self.scenario.manoeuvre.a_y_g(t_s) * self.g_m_s2,
            a_x_m_s2: self.scenario.manoeuvre.a_x_g(t_s) * self.g_m_s2,
            truth: self.plant.truth(),
        });
    }

    /// A frame from the bus (the FD valve frame is applied).
    pub fn on_frame(&mut self, frame: &Frame) {
        if frame.id != protocol::ID_VALVE_COMMANDS {
            return;
        }
        self.valve
            .on_frame(frame, self.k, &mut self.stats, |m| match m {
                Message::ValveCommands(cmds) => Some(cmds),
                _ => None,
            });
    }

    /// Advance one sensor period with the current commands, record the
    /// truth and produce the frames sampled at the new time.
    pub fn advance(&mut self) -> FullOut {
        let dt = self.params.sensor_period_s;
        self.valve
            .begin_period(self.k, dt, self.params.command_timeout_s, &mut self.stats);
        let n = self.params.substeps.max(1);
        let h = dt / n as f64;
        let t0 = self.time_s();
        for j in 0..n {
            let inputs = self.inputs(t0 + (j as f64 + 0.5) * h);
            self.plant.step(h, &inputs);
        }
        self.k += 1;
        self.record();
        self.sample()
    }

    fn sample(&mut self) -> FullOut {
        let r = *self.records.last().expect("recorded");
        let s = self.sensors;
        let noise = &mut self.noise;
        let samples = r.truth.corner.map(|c| {
            let pressures_valid = c.p_b_pa.is_finite() && c.p_a_pa.is_finite();
            let p = |v: f64, noise: &mut Noise| {
                if pressures_valid {
                    v + noise.sample(s.pressure_noise_pa)
                } else {
                    0.0
                }
            };
            CornerSample {
                stroke_m: c.stroke_m + s.stroke_bias_m + noise.sample(s.stroke_noise_m),
                body_accel_m_s2: c.a_s_m_s2
                    + s.body_accel_bias_m_s2
                    + noise.sample(s.body_accel_noise_m_s2),
                wheel_accel_m_s2: c.a_u_m_s2
                    + s.wheel_accel_bias_m_s2
                    + noise.sample(s.wheel_accel_noise_m_s2),
                p_b_pa: p(c.p_b_pa, noise),
                p_a_pa: p(c.p_a_pa, noise),
                stroke_valid: true,
                body_accel_valid: true,
                wheel_accel_valid: true,
                pressures_valid,
            }
        });
        let mut samples = samples;
        if let Some((c, w)) = self.faults.corner_invalid {
            if let Some(s) = samples.get_mut(c).filter(|_| w.contains(r.t_s)) {
                s.stroke_valid = false;
                s.body_accel_valid = false;
                s.wheel_accel_valid = false;
                s.pressures_valid = false;
                self.fault_counts.corner_invalid_frames += 1;
            }
        }
        self.stats.sensor_frames += 1;
        let sensors = protocol::encode(
            &Message::FdSensors(SensorGroup::all(samples)),
            self.sensor_tx.next(),
        );
        let due = self.k.is_multiple_of(self.vehicle_every);
        let lost = due && self.faults.vehicle_lost.is_some_and(|w| w.contains(r.t_s));
        self.fault_counts.vehicle_frames_dropped += u64::from(lost);
        let implausible = self
            .faults
            .vehicle_implausible
            .is_some_and(|w| w.contains(r.t_s));
        let vehicle = (due && !lost).then(|| {
            let v = self.scenario.speed_m_s;
            self.vehicle_frames += 1;
            self.fault_counts.vehicle_frames_implausible += u64::from(implausible);
            let vd = VehicleDynamics {
                a_x_m_s2: r.a_x_m_s2,
                a_y_m_s2: if implausible {
                    IMPLAUSIBLE_A_Y_M_S2
                } else {
                    r.a_y_m_s2
                },
                // Steady cornering: the yaw rate that goes with a_y at V.
                yaw_rate_rad_s: if v > 0.0 { r.a_y_m_s2 / v } else { 0.0 },
                speed_m_s: v,
                a_x_valid: true,
                a_y_valid: true,
                yaw_rate_valid: true,
                speed_valid: true,
            };
            protocol::encode(&Message::VehicleDynamics(vd), self.vehicle_tx.next())
        });
        FullOut { sensors, vehicle }
    }

    /// Counts so far (`pressure_frames` is 0: the FD sensor frame carries
    /// the pressures).
    pub fn stats(&self) -> BenchStats {
        self.stats
    }

    /// Vehicle-dynamics frames produced.
    pub fn vehicle_frames(&self) -> u64 {
        self.vehicle_frames
    }

    /// Ground truth recorded at every period, from t = 0.
    pub fn records(&self) -> &[FullRecord] {
        &self.records
    }

    /// The recorded ground truth, consuming the bench.
    pub fn into_records(self) -> Vec<FullRecord> {
        self.records
    }
}

/// What one variant's run of the full car produced.
#[derive(Debug, Clone)]
pub struct FullRunResult {
    /// The variant.
    pub variant: Variant,
    /// Ground truth at every sensor period, from t = 0.
    pub records: Vec<FullRecord>,
    /// The vehicle metrics of the run.
    pub metrics: VehicleMetrics,
    /// Static equilibrium of each corner of a hydropneumatic car.
    pub static_state: Option<[StaticState; 4]>,
    /// Frame counts of the bench.
    pub stats: BenchStats,
    /// Vehicle-dynamics frames the bench sent.
    pub vehicle_frames: u64,
    /// Wall-clock time of the run, s.
    pub wall_s: f64,
}

/// Run `variant` of the full-car `scenario` on `road` to the end; `active`
/// with the four-corner core of `controller` (its `[core]` settings and its
/// four-corner controller).
pub fn run(
    scenario: &Scenario,
    road: &TwoTrackRoad,
    params: &PlantParams,
    controller: &Config,
    variant: Variant,
) -> Result<FullRunResult, FullSimError> {
    if scenario.car != Car::Full {
        return Err(FullSimError::NotFullCar(scenario.name.clone()));
    }
    let mut core = match variant {
        Variant::Passive | Variant::HydroNeutral => None,
        Variant::Active => {
            let mut core = CarCore::new(controller.core, controller.car)?;
            if let Some(g) = &controller.lqg {
                core.set_lqg_gains(g);
            }
            Some(core)
        }
        Variant::HydroPid | Variant::HydroSkyhook | Variant::HydroLqg => {
            return Err(FullSimError::Variant(variant.name()))
        }
    };
    let plant = plants::build_full(variant, params)?;
    let static_state = plant.static_state();
    let mut bench = FullBench::new(
        plant,
        road.clone(),
        scenario.clone(),
        params.vehicle.g_m_s2,
        params.bench,
        params.sensors,
    );
    let wall = Instant::now();
    while !bench.done() {
        let out = bench.advance();
        if let Some(core) = core.as_mut() {
            let t = bench.time_s();
            core.on_frame(t, &out.sensors);
            if let Some(v) = &out.vehicle {
                core.on_frame(t, v);
            }
            let tick = core.tick(t);
            bench.on_frame(&tick.valve_frame);
        }
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let ctx = metrics::Context::new(scenario, params);
    let metrics = VehicleMetrics::compute(bench.records(), &ctx);
    let (stats, vehicle_frames) = (bench.stats(), bench.vehicle_frames());
    Ok(FullRunResult {
        variant,
        records: bench.into_records(),
        metrics,
        static_state,
        stats,
        vehicle_frames,
        wall_s,
    })
}
