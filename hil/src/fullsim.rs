//! The full car's offline run: a full-car plant on its two-track road,
//! driven by the scenario's manoeuvre and payload, one sensor period at a
//! time, and the vehicle metrics of the run ([`metrics`]).
//!
//! [`FullBench`] is pure (time is the step count, no clock, no I/O): each
//! period it holds the valve commands, samples the road under each tyre, the
//! manoeuvre's `a_y`, `a_x` and the payload at the middle of each sub-step,
//! steps the plant and records the ground truth. The variants it runs are
//! the passive full car and the hydropneumatic one with its valves neutral;
//! the `active` variant (hpsd's four-corner core in lockstep) needs that core
//! and is refused with [`FullSimError::NoCarController`] until it exists.
use crate::bench::BenchParams;
use crate::model::fullcar::{FullInputs, FullPlant, FullTruth};
use crate::model::params::{ParamError, PlantParams};
use crate::model::StaticState;
use crate::plants;
use crate::road::TwoTrackRoad;
use crate::scenario::{Car, Scenario, Variant};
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
    #[error("variant `{0}` does not run on the full car: passive, hydro-neutral")]
    Variant(&'static str),
    /// The `active` variant needs hpsd's four-corner controller core, which
    /// this build does not have.
    #[error(
        "variant `active` needs hpsd's four-corner controller core, which this hps-sim does not have yet; run passive or hydro-neutral"
    )]
    NoCarController,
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

/// The full car's bench: plant, road, manoeuvre and payload. See the module doc.
pub struct FullBench {
    plant: Box<dyn FullPlant + Send>,
    road: TwoTrackRoad,
    scenario: Scenario,
    g_m_s2: f64,
    params: BenchParams,
    k: u64,
    spool_cmd: [f64; 4],
    records: Vec<FullRecord>,
}

impl FullBench {
    /// A bench at t = 0 around `plant` (at its initial state).
    pub fn new(
        plant: Box<dyn FullPlant + Send>,
        road: TwoTrackRoad,
        scenario: Scenario,
        g_m_s2: f64,
        params: BenchParams,
    ) -> Self {
        let n = (scenario.duration_s / params.sensor_period_s).ceil() as usize + 1;
        let mut b = Self {
            plant,
            road,
            scenario,
            g_m_s2,
            params,
            k: 0,
            spool_cmd: [0.0; 4],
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
        crate::bench::finished(self.time_s(), &self.scenario)
    }

    /// The plant's inputs at `t_s` with the current valve commands.
    pub fn inputs(&self, t_s: f64) -> FullInputs {
        let road = self.road.at(t_s);
        let (x, y) = self.scenario.payload_xy_m();
        FullInputs {
            spool_cmd: self.spool_cmd,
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

    /// Advance one sensor period and record the truth at the new time.
    pub fn advance(&mut self) {
        let n = self.params.substeps.max(1);
        let h = self.params.sensor_period_s / n as f64;
        let t0 = self.time_s();
        for j in 0..n {
            let inputs = self.inputs(t0 + (j as f64 + 0.5) * h);
            self.plant.step(h, &inputs);
        }
        self.k += 1;
        self.record();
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
    /// Wall-clock time of the run, s.
    pub wall_s: f64,
}

/// Run `variant` of the full-car `scenario` on `road` to the end.
pub fn run(
    scenario: &Scenario,
    road: &TwoTrackRoad,
    params: &PlantParams,
    variant: Variant,
) -> Result<FullRunResult, FullSimError> {
    if scenario.car != Car::Full {
        return Err(FullSimError::NotFullCar(scenario.name.clone()));
    }
    match variant {
        Variant::Passive | Variant::HydroNeutral => {}
        Variant::Active => return Err(FullSimError::NoCarController),
        Variant::HydroPid | Variant::HydroSkyhook => {
            return Err(FullSimError::Variant(variant.name()))
        }
    }
    let plant = plants::build_full(variant, params)?;
    let static_state = plant.static_state();
    let mut bench = FullBench::new(
        plant,
        road.clone(),
        scenario.clone(),
        params.vehicle.g_m_s2,
        params.bench,
    );
    let wall = Instant::now();
    while !bench.done() {
        bench.advance();
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let ctx = metrics::Context::new(scenario, params);
    let metrics = VehicleMetrics::compute(bench.records(), &ctx);
    Ok(FullRunResult {
        variant,
        records: bench.into_records(),
        metrics,
        static_state,
        wall_s,
    })
}
