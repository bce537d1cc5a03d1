//! The bench: a plant, its road and payload, its sensors and its valve driver,
//! stepped one sensor period at a time. Pure (time is the step count).
//!
//! The real-time plant process (`hps-plant`) calls [`Bench::advance`] once per
//! wall-clock period and moves the frames over SocketCAN; the offline simulator
//! (`hps-sim`) calls the same function in lockstep with hpsd's controller core.
//! Both therefore integrate exactly the same physics with the same sensor
//! noise; only the transport differs.
//!
//! Sensors: zero-order hold at the sensor rate, white noise and bias, and the
//! CAN quantisation (frames are real encoded frames). Valve driver: accepts
//! valve-command frames for its corner that pass the E2E checks, goes neutral
//! on a `Neutral` mode or when no valid command arrived for
//! `command_timeout_s`.
use crate::model::{Inputs, Plant, Truth};
use crate::road::Road;
use crate::scenario::Scenario;
use hps::protocol::{
    self, AliveCounter, Corner, CornerSensors, E2eRx, Frame, Message, StrutPressures, ValveCommand,
    ValveMode,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Sensor imperfections. Noise values are standard deviations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorParams {
    /// Body accelerometer noise, m/s² rms.
    pub body_accel_noise_m_s2: f64,
    /// Body accelerometer bias, m/s².
    pub body_accel_bias_m_s2: f64,
    /// Wheel accelerometer noise, m/s² rms.
    pub wheel_accel_noise_m_s2: f64,
    /// Wheel accelerometer bias, m/s².
    pub wheel_accel_bias_m_s2: f64,
    /// Stroke sensor noise, m rms.
    pub stroke_noise_m: f64,
    /// Stroke sensor bias, m.
    pub stroke_bias_m: f64,
    /// Pressure transducer noise, Pa rms.
    pub pressure_noise_pa: f64,
    /// Seed of the noise generator (runs are reproducible).
    pub seed: u64,
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            body_accel_noise_m_s2: 0.02,
            body_accel_bias_m_s2: 0.0,
            wheel_accel_noise_m_s2: 0.2,
            wheel_accel_bias_m_s2: 0.0,
            stroke_noise_m: 2e-5,
            stroke_bias_m: 0.0,
            pressure_noise_pa: 2_000.0,
            seed: 1,
        }
    }
}

/// Bench timing and the valve driver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BenchParams {
    /// Corner simulated.
    pub corner: u8,
    /// Sensor (corner-sensor frame) period, s.
    pub sensor_period_s: f64,
    /// Strut-pressure frame period, as a multiple of the sensor period.
    pub pressure_every: u32,
    /// Valve driver goes neutral without a valid command for this long, s.
    pub command_timeout_s: f64,
    /// Plant step calls per sensor period (road re-sampled at each).
    pub substeps: u32,
}

impl Default for BenchParams {
    fn default() -> Self {
        Self {
            corner: 0,
            sensor_period_s: 1e-3,
            pressure_every: 10,
            command_timeout_s: 0.05,
            substeps: 1,
        }
    }
}

/// One recorded sample of ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Record {
    /// Simulated time, s.
    pub t_s: f64,
    /// Ground truth at `t_s`.
    pub truth: Truth,
}

/// What the bench counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct BenchStats {
    /// Corner-sensor frames produced.
    pub sensor_frames: u64,
    /// Strut-pressure frames produced.
    pub pressure_frames: u64,
    /// Valve commands accepted.
    pub commands_ok: u64,
    /// Valve commands rejected (CRC, length, counter).
    pub commands_rejected: u64,
    /// Times the valve driver went neutral for lack of commands.
    pub command_timeouts: u64,
    /// Plant periods advanced.
    pub steps: u64,
    /// Periods that applied a command accepted since the period before: in
    /// lockstep with a controller (hps-sim, or a HIL run whose controller
    /// ticks between the plant's sample and its next step) every period.
    pub commands_applied: u64,
    /// Commands accepted but replaced by a newer one before a period applied
    /// them (two commands within one period: the controller ran ahead or
    /// the plant fell behind). Commands that queued before the first period
    /// are not counted.
    pub commands_superseded: u64,
}

/// Whether a run of `scenario` is over at `t_s` (its duration reached, to
/// rounding of the step count).
pub(crate) fn finished(t_s: f64, scenario: &Scenario) -> bool {
    t_s >= scenario.duration_s - 1e-12
}

/// The valve driver of `N` corners: accepts valve-command frames that pass
/// the decode and E2E checks, goes neutral on a `Neutral` mode or when no
/// valid command arrived for the command timeout, and counts what it did
/// in [`BenchStats`].
pub(crate) struct ValveDriver<const N: usize> {
    rx: E2eRx,
    /// The spool commands being applied, normalised.
    pub(crate) spool: [f64; N],
    last_cmd_k: Option<u64>,
    /// Commands accepted since the last period.
    pending: u64,
    timed_out: bool,
}

impl<const N: usize> ValveDriver<N> {
    pub(crate) fn new() -> Self {
        Self {
            rx: E2eRx::new(2),
            spool: [0.0; N],
            last_cmd_k: None,
            pending: 0,
            timed_out: false,
        }
    }

    /// A frame already known to be for this driver, at period `k`;
    /// `commands` picks the commands out of its message (None: not ours).
    pub(crate) fn on_frame(
        &mut self,
        frame: &Frame,
        k: u64,
        stats: &mut BenchStats,
        commands: impl Fn(Message) -> Option<[ValveCommand; N]>,
    ) {
        let Ok(d) = protocol::decode(frame) else {
            stats.commands_rejected += 1;
            return;
        };
        if self.rx.check(d.counter).is_err() {
            stats.commands_rejected += 1;
            return;
        }
        if let Some(cmds) = commands(d.msg) {
            stats.commands_ok += 1;
            self.spool = cmds.map(|cmd| match cmd.mode {
                ValveMode::Active => cmd.spool.clamp(-1.0, 1.0),
                ValveMode::Neutral => 0.0,
            });
            self.last_cmd_k = Some(k);
            self.pending += 1;
            self.timed_out = false;
        }
    }

    /// The start of period `k` (of `dt_s`): the watchdog, and the counts of
    /// commands applied and superseded.
    pub(crate) fn begin_period(
        &mut self,
        k: u64,
        dt_s: f64,
        timeout_s: f64,
        stats: &mut BenchStats,
    ) {
        let silent_s = match self.last_cmd_k {
            Some(c) => (k - c) as f64 * dt_s,
            None => f64::INFINITY,
        };
        if silent_s > timeout_s && self.spool.iter().any(|&u| u != 0.0) {
            self.spool = [0.0; N];
            if !self.timed_out {
                stats.command_timeouts += 1;
                self.timed_out = true;
            }
        }
        if self.pending > 0 {
            stats.commands_applied += 1;
            if k > 0 {
                stats.commands_superseded += self.pending - 1;
            }
            self.pending = 0;
        }
        stats.steps += 1;
    }
}

/// Frames produced by one period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorOut {
    /// The corner-sensor frame.
    pub sensors: Frame,
    /// The strut-pressure frame, at its rate.
    pub pressures: Option<Frame>,
}

/// Seeded white noise of the sensors.
pub(crate) struct Noise {
    rng: ChaCha8Rng,
    unit: Normal<f64>,
}

impl Noise {
    /// A generator seeded with `seed`.
    pub(crate) fn new(seed: u64) -> Self {
        Noise {
            rng: ChaCha8Rng::seed_from_u64(seed),
            unit: Normal::new(0.0, 1.0).expect("unit normal"),
        }
    }

    /// A sample of standard deviation `sd` (0 without drawing for sd = 0).
    pub(crate) fn sample(&mut self, sd: f64) -> f64 {
        if sd > 0.0 {
            sd * self.unit.sample(&mut self.rng)
        } else {
            0.0
        }
    }
}

/// The bench. See the module doc.
pub struct Bench {
    plant: Box<dyn Plant + Send>,
    road: Road,
    scenario: Scenario,
    g_m_s2: f64,
    params: BenchParams,
    sensors: SensorParams,
    corner: Corner,
    noise: Noise,
    k: u64,
    sensor_tx: AliveCounter,
    pressure_tx: AliveCounter,
    valve: ValveDriver<1>,
    stats: BenchStats,
    records: Vec<Record>,
}

impl Bench {
    /// A bench at t = 0 around `plant` (already at its initial state).
    pub fn new(
        plant: Box<dyn Plant + Send>,
        road: Road,
        scenario: Scenario,
        g_m_s2: f64,
        params: BenchParams,
        sensors: SensorParams,
    ) -> Self {
        let corner = Corner::from_index(params.corner as usize).unwrap_or(Corner::FrontLeft);
        let n = (scenario.duration_s / params.sensor_period_s).ceil() as usize + 1;
        let mut b = Self {
            plant,
            road,
            scenario,
            g_m_s2,
            params,
            sensors,
            corner,
            noise: Noise::new(sensors.seed),
            k: 0,
            sensor_tx: AliveCounter::default(),
            pressure_tx: AliveCounter::default(),
            valve: ValveDriver::new(),
            stats: BenchStats::default(),
            records: Vec::with_capacity(n),
        };
        b.record();
        b
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.k as f64 * self.params.sensor_period_s
    }

    /// Whether the scenario's duration has been simulated.
    pub fn done(&self) -> bool {
        finished(self.time_s(), &self.scenario)
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The plant.
    pub fn plant(&self) -> &dyn Plant {
        self.plant.as_ref()
    }

    /// Counts so far.
    pub fn stats(&self) -> BenchStats {
        self.stats
    }

    /// Ground truth recorded at every period, from t = 0.
    pub fn records(&self) -> &[Record] {
        &self.records
    }

    /// The recorded ground truth, consuming the bench.
    pub fn into_records(self) -> Vec<Record> {
        self.records
    }

    /// The corner simulated.
    pub fn corner(&self) -> Corner {
        self.corner
    }

    /// The spool command the valve driver is applying.
    pub fn spool_cmd(&self) -> f64 {
        self.valve.spool[0]
    }

    fn record(&mut self) {
        let truth = self.plant.truth();
        self.records.push(Record {
            t_s: self.time_s(),
            truth,
        });
    }

    /// A frame from the bus (valve commands for this corner are applied).
    pub fn on_frame(&mut self, frame: &Frame) {
        if frame.id != protocol::ID_VALVE_COMMAND_BASE + self.corner.index() as u32 {
            return;
        }
        self.valve
            .on_frame(frame, self.k, &mut self.stats, |m| match m {
                Message::ValveCommand(_, cmd) => Some([cmd]),
                _ => None,
            });
    }

    /// Advance one sensor period with the current command, record the truth
    /// and produce the sensor frames sampled at the new time.
    pub fn advance(&mut self) -> SensorOut {
        let dt = self.params.sensor_period_s;
        self.valve
            .begin_period(self.k, dt, self.params.command_timeout_s, &mut self.stats);
        let n = self.params.substeps.max(1);
        let h = dt / n as f64;
        let t0 = self.time_s();
        for j in 0..n {
            let tm = t0 + (j as f64 + 0.5) * h;
            let r = self.road.at(tm);
            let inputs = Inputs {
                spool_cmd: self.valve.spool[0],
                road_m: r.z_m,
                road_rate_m_s: r.rate_m_s,
                load_n: self.scenario.load_n(tm, self.g_m_s2),
            };
            self.plant.step(h, &inputs);
        }
        self.k += 1;
        self.record();
        self.sample()
    }

    fn sample(&mut self) -> SensorOut {
        let t = self.records.last().expect("recorded").truth;
        let s = self.sensors;
        let cs = CornerSensors {
            body_accel_m_s2: t.a_s_m_s2
                + s.body_accel_bias_m_s2
                + self.noise.sample(s.body_accel_noise_m_s2),
            wheel_accel_m_s2: t.a_u_m_s2
                + s.wheel_accel_bias_m_s2
                + self.noise.sample(s.wheel_accel_noise_m_s2),
            stroke_m: t.stroke_m + s.stroke_bias_m + self.noise.sample(s.stroke_noise_m),
            body_accel_valid: true,
            wheel_accel_valid: true,
            stroke_valid: true,
        };
        self.stats.sensor_frames += 1;
        let sensors = protocol::encode(
            &Message::CornerSensors(self.corner, cs),
            self.sensor_tx.next(),
        );
        let pressures = if self
            .k
            .is_multiple_of(self.params.pressure_every.max(1) as u64)
        {
            let valid = t.p_b_pa.is_finite() && t.p_a_pa.is_finite();
            let p = StrutPressures {
                p_b_pa: if valid {
                    t.p_b_pa + self.noise.sample(s.pressure_noise_pa)
                } else {
                    0.0
                },
                p_a_pa: if valid {
                    t.p_a_pa + self.noise.sample(s.pressure_noise_pa)
                } else {
                    0.0
                },
                p_b_valid: valid,
                p_a_valid: valid,
            };
            self.stats.pressure_frames += 1;
            Some(protocol::encode(
                &Message::StrutPressures(self.corner, p),
                self.pressure_tx.next(),
            ))
        } else {
            None
        };
        SensorOut { sensors, pressures }
    }
}
