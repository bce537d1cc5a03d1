//! The offline lockstep run: the bench and hpsd's controller core, frame for
//! frame, without a bus.
//!
//! Each sensor period the bench advances the plant and produces its encoded
//! sensor frames; the core receives them (same decode, E2E and supervisor
//! code as in hpsd), ticks, and its encoded valve command goes back to the
//! bench's valve driver, applied over the next period. Time is the bench's
//! simulated time, so runs are deterministic and much faster than real time.
use crate::bench::{Bench, BenchStats, Record};
use crate::metrics::RideMetrics;
use crate::model::params::{ParamError, PlantParams};
use crate::model::StaticState;
use crate::output::{self, MetricsContext};
use crate::plants;
use crate::road::Road;
use crate::scenario::{Scenario, Variant};
use hps::config::Config;
use hps::control::strategy::Strategy;
use hps::control::{Core, CoreConfig};
use std::time::Instant;

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The plant parameters are refused.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// `hydro-lqg` without a design.
    #[error("variant hydro-lqg needs an LQG design: {0}")]
    NoLqgGains(String),
}

/// What one variant's run produced.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The variant.
    pub variant: Variant,
    /// Ground truth at every sensor period, from t = 0.
    pub records: Vec<Record>,
    /// Ride metrics of the run.
    pub metrics: RideMetrics,
    /// Static equilibrium of a hydropneumatic plant.
    pub static_state: Option<StaticState>,
    /// Frame counts of the bench.
    pub stats: BenchStats,
    /// Wall-clock time of the run, s.
    pub wall_s: f64,
}

/// Metrics context of a scenario run with these parameters and controller.
pub fn metrics_context(
    scenario: &Scenario,
    params: &PlantParams,
    core: &CoreConfig,
) -> MetricsContext {
    MetricsContext {
        s_ref_m: core.setpoint_m,
        s_min_m: params.stops.s_min_m,
        s_max_m: params.stops.s_max_m,
        settle_from_s: scenario.payload.as_ref().map(|p| p.start_s),
    }
}

/// The controller core a variant runs: `hydro-pid` always the paper's
/// levelling PID, `hydro-skyhook` the skyhook strategy with the config's
/// tuning, other variants the config as it is.
pub fn core_config(controller: &Config, variant: Variant) -> CoreConfig {
    let mut c = controller.core;
    match variant {
        Variant::HydroPid => c.strategy = Strategy::Levelling,
        Variant::HydroSkyhook => c.strategy = Strategy::Skyhook(controller.raw.control.skyhook),
        Variant::HydroLqg => c.strategy = Strategy::Lqg,
        Variant::Passive | Variant::HydroNeutral | Variant::Active => {}
    }
    c
}

/// Run `variant` of `scenario` on `road` to the end, with the controller of
/// `controller` (see [`core_config`]).
pub fn run(
    scenario: &Scenario,
    road: &Road,
    params: &PlantParams,
    controller: &Config,
    variant: Variant,
) -> Result<RunResult, SimError> {
    let core_cfg = &core_config(controller, variant);
    let plant = plants::build(variant, params, scenario.initial.body_offset_m)?;
    let static_state = plant.static_state();
    let mut bench = Bench::new(
        plant,
        road.clone(),
        scenario.clone(),
        params.vehicle.g_m_s2,
        params.bench,
        params.sensors,
    );
    if variant == Variant::HydroLqg && controller.lqg.is_none() {
        return Err(SimError::NoLqgGains(controller.lqg_unloaded.clone().unwrap_or_else(
            || "set control.lqg.gains_file in the controller config (hps-tune design writes one)".into(),
        )));
    }
    let mut core = variant.controlled().then(|| match &controller.lqg {
        Some(g) => Core::with_lqg(*core_cfg, g),
        None => Core::new(*core_cfg),
    });
    let wall = Instant::now();
    while !bench.done() {
        let out = bench.advance();
        if let Some(core) = core.as_mut() {
            let t = bench.time_s();
            core.on_frame(t, &out.sensors);
            if let Some(p) = out.pressures {
                core.on_frame(t, &p);
            }
            let tick = core.tick(t);
            bench.on_frame(&tick.valve_frame);
        }
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let ctx = metrics_context(scenario, params, core_cfg);
    let metrics = output::ride_metrics(bench.records(), params.bench.sensor_period_s, &ctx);
    let stats = bench.stats();
    Ok(RunResult {
        variant,
        records: bench.into_records(),
        metrics,
        static_state,
        stats,
        wall_s,
    })
}
