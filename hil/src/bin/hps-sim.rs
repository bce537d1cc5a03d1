//! `hps-sim`: plant and hpsd's controller core in lockstep, offline.
//!
//! Runs every variant the scenario names (conventional passive, hydropneumatic
//! with the valve neutral, hydropneumatic with the paper's PID) through the
//! same bench the HIL plant uses, with the controller core of hpsd fed the same
//! encoded frames it would get from the bus, as fast as the machine allows.
//! Writes `DIR/<variant>.csv` and `DIR/report.json` and prints a metrics table.
use anyhow::{Context, Result};
use clap::Parser;
use hps::config::Config;
use hps::control::Core;
use hps_hil::bench::Bench;
use hps_hil::model::params::PlantParams;
use hps_hil::output::{self, MetricsContext};
use hps_hil::plants;
use hps_hil::road::{Road, RoadSpec};
use hps_hil::scenario::{Scenario, Variant};
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(about = "Offline lockstep simulator: plant + hpsd's controller core, no CAN")]
struct Args {
    /// Scenario file (TOML), e.g. config/scenarios/paper.toml.
    scenario: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "out/sim")]
    out: PathBuf,
    /// hpsd configuration (controller gains, supervisor).
    #[arg(long, default_value = "config/hpsd.toml")]
    config: PathBuf,
    /// Plant parameters.
    #[arg(long, default_value = "config/plant.toml")]
    plant: PathBuf,
    /// Plant parameters overriding --plant.
    #[arg(long)]
    params: Option<PathBuf>,
    /// A road CSV (`x,z` or `t,z`) overriding the scenario's road.
    #[arg(long)]
    road_csv: Option<PathBuf>,
    /// Run only these variants (default: the scenario's list).
    #[arg(long = "variant", value_enum)]
    variants: Vec<VariantArg>,
    /// Print the scenario's duration in seconds and exit.
    #[arg(long)]
    print_duration: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum VariantArg {
    Passive,
    HydroNeutral,
    HydroPid,
    LinearPid,
}

impl From<VariantArg> for Variant {
    fn from(v: VariantArg) -> Self {
        match v {
            VariantArg::Passive => Variant::Passive,
            VariantArg::HydroNeutral => Variant::HydroNeutral,
            VariantArg::HydroPid => Variant::HydroPid,
            VariantArg::LinearPid => Variant::LinearPid,
        }
    }
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hps-sim: error: {e:#}");
            std::process::ExitCode::from(1)
        }
    }
}

fn run() -> Result<()> {
    let args = Args::parse();
    let mut scenario = Scenario::load(&args.scenario)?;
    if args.print_duration {
        println!("{}", scenario.duration_s);
        return Ok(());
    }
    if let Some(csv) = &args.road_csv {
        let abs =
            std::fs::canonicalize(csv).with_context(|| format!("road CSV {}", csv.display()))?;
        scenario.road = RoadSpec::Csv { path: abs };
    }
    let plant_path = args.params.as_ref().unwrap_or(&args.plant);
    let pc = PlantParams::load(plant_path)?;
    let cfg = Config::load(&args.config)?;
    let variants: Vec<Variant> = if args.variants.is_empty() {
        scenario.variants.clone()
    } else {
        args.variants.iter().map(|&v| v.into()).collect()
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;

    let road = Road::build(
        &scenario.road,
        scenario.speed_m_s,
        scenario.duration_s,
        pc.tyre.radius_m,
        &scenario.base_dir,
    )?;
    let dt = pc.bench.sensor_period_s;
    let ctx = MetricsContext {
        s_ref_m: cfg.core.setpoint_m,
        s_min_m: pc.stops.s_min_m,
        s_max_m: pc.stops.s_max_m,
        settle_from_s: scenario.payload.as_ref().map(|p| p.start_s),
    };
    let mut runs = Vec::new();
    for &variant in &variants {
        let plant = plants::build(variant, &pc, scenario.initial.body_offset_m)?;
        let static_state = plant.static_state();
        let mut bench = Bench::new(
            plant,
            road.clone(),
            scenario.clone(),
            pc.vehicle.g_m_s2,
            pc.bench,
            pc.sensors,
        );
        let mut core = variant.controlled().then(|| Core::new(cfg.core));
        let wall = Instant::now();
        while !bench.done() {
            let out = bench.advance();
            if let Some(core) = core.as_mut() {
                let t = bench.time_s();
                core.on_frame(t, out.sensors.id, &out.sensors.data);
                if let Some(p) = out.pressures {
                    core.on_frame(t, p.id, &p.data);
                }
                let tick = core.tick(t);
                bench.on_frame(tick.valve_frame.id, &tick.valve_frame.data);
            }
        }
        let wall_s = wall.elapsed().as_secs_f64();
        let csv = args.out.join(format!("{}.csv", variant.name()));
        output::write_csv(&csv, bench.records())
            .with_context(|| format!("writing {}", csv.display()))?;
        let metrics = output::ride_metrics(bench.records(), dt, &ctx);
        runs.push(json!({
            "name": variant.name(),
            "metrics": metrics,
            "static": static_state,
            "bench": bench.stats(),
            "realtime_factor": scenario.duration_s / wall_s.max(1e-9),
        }));
    }
    let report = json!({
        "scenario": scenario,
        "params": { "plant": pc, "controller": cfg.raw },
        "runs": runs,
    });
    let path = args.out.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    print_table(&scenario, &report["runs"]);
    println!("wrote {}", path.display());
    Ok(())
}

fn print_table(scenario: &Scenario, runs: &serde_json::Value) {
    println!("scenario {}: {}", scenario.name, scenario.description);
    println!(
        "{:<14} {:>11} {:>11} {:>11} {:>10} {:>10} {:>9} {:>10}",
        "variant", "Wk rms", "peak a_s", "peak z_s", "rms z_s", "peak s", "DTL rms", "lift-off"
    );
    println!(
        "{:<14} {:>11} {:>11} {:>11} {:>10} {:>10} {:>9} {:>10}",
        "", "m/s²", "m/s²", "mm", "mm", "mm", "", "s"
    );
    for r in runs.as_array().into_iter().flatten() {
        let m = &r["metrics"];
        let f = |k: &str| m[k].as_f64().unwrap_or(f64::NAN);
        println!(
            "{:<14} {:>11.4} {:>11.3} {:>11.2} {:>10.2} {:>10.2} {:>9.4} {:>10.3}",
            r["name"].as_str().unwrap_or("?"),
            f("wk_rms_m_s2"),
            f("peak_body_accel_m_s2"),
            f("peak_body_disp_m") * 1e3,
            f("rms_body_disp_m") * 1e3,
            f("stroke_peak_m") * 1e3,
            f("dtl_rms"),
            f("liftoff_s"),
        );
    }
}
