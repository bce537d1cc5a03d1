//! `hps-sim`: plant and hpsd's controller core in lockstep, offline.
//!
//! Runs every variant the scenario names (conventional passive, hydropneumatic
//! with the valve neutral, hydropneumatic with the paper's PID) through the
//! same bench the HIL plant uses, with the controller core of hpsd fed the same
//! encoded frames it would get from the bus, as fast as the machine allows.
//! Writes `DIR/<variant>.csv` and `DIR/report.json` and prints a metrics table.
//!
//! `hps-sim bound SCENARIO` computes the ideal force actuator's bound on the
//! scenario's ISO 8608 road instead (`bound.rs` beside this file);
//! `hps-sim reach SCENARIO` searches the best spool trajectory through the
//! valve on a road of single obstacles (`reach.rs`);
//! `hps-sim roads SCENARIO --seeds SPEC` runs a quarter-car ISO 8608
//! scenario over many seeds of its road and compares each variant with the
//! passive car over the ensemble (`roads.rs`).
//!
//! The run lasts the scenario's `duration_s`, or `--duration S`. A road
//! given with `--road-csv` is driven to its end unless `--duration` says
//! otherwise: until the quarter car's wheel, or the full car's rear wheels,
//! are on its last row. Whenever a CSV road (the scenario's own or
//! `--road-csv`) and the run's length disagree, hps-sim says so on stderr:
//! a run shorter than its road leaves the rest undriven (a note); a run
//! longer than its road goes on over the road held at its last height (the
//! CSV format's rule outside the file's range), with a warning. It is not
//! an error, so a settling tail after a short profile stays possible.
//!
//! A full-car scenario (`car = "full"`) runs the full car instead: the
//! passive car, the hydropneumatic one with its valves neutral, and under
//! hpsd's four-corner core (`active`, on the CAN FD frames), on the
//! scenario's two-track road, under its manoeuvre and payload; the report
//! has the full car's vehicle metrics ([`hps_hil::fullsim::metrics`]), the CSV a column
//! per corner, and the figures are the full car's (roll against a_y, roll
//! and pitch, strokes, comparison).
use anyhow::{Context, Result};
use clap::Parser;
use hps::config::Config;
use hps_hil::fullsim::{self, FullRunResult};
use hps_hil::model::params::PlantParams;
use hps_hil::output;
use hps_hil::plots;
use hps_hil::road::RoadSpec;
use hps_hil::scenario::{Car, Scenario, Variant};
use hps_hil::sim;
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(about = "Offline lockstep simulator: plant + hpsd's controller core, no CAN")]
struct Args {
    /// Scenario file (TOML), e.g. config/scenarios/paper.toml.
    scenario: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "out/sim")]
    out: PathBuf,
    #[command(flatten)]
    files: InputFiles,
    /// Plant parameters overriding --plant.
    #[arg(long)]
    params: Option<PathBuf>,
    /// A road CSV overriding the scenario's road: `x,z` or `t,z`; for a
    /// full-car scenario also `x,z_left,z_right` (one column per track).
    #[arg(long)]
    road_csv: Option<PathBuf>,
    /// Run length, s, overriding the scenario's `duration_s` (and, with
    /// --road-csv, the road's end). A run shorter than a CSV road is noted
    /// on stderr; a longer one is warned of and drives on over the road
    /// held at its last height.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Run only these variants (default: the scenario's list).
    #[arg(long = "variant", value_enum)]
    variants: Vec<VariantArg>,
    /// Print the run's duration in seconds (after --duration and
    /// --road-csv) and exit.
    #[arg(long)]
    print_duration: bool,
    /// Print the scenario's car (`quarter` or `full`) and exit.
    #[arg(long)]
    print_car: bool,
}

/// The controller configuration and plant parameters (also the subcommands').
#[derive(clap::Args, Debug)]
struct InputFiles {
    /// hpsd configuration (controller gains, supervisor).
    #[arg(long, default_value = "config/hpsd.toml")]
    config: PathBuf,
    /// Plant parameters (`--params` as in `hps-sim SCENARIO`).
    #[arg(long, visible_alias = "params", default_value = "config/plant.toml")]
    plant: PathBuf,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum VariantArg {
    Passive,
    HydroNeutral,
    HydroPid,
    HydroSkyhook,
    HydroLqg,
    Active,
}

impl From<VariantArg> for Variant {
    fn from(v: VariantArg) -> Self {
        match v {
            VariantArg::Passive => Variant::Passive,
            VariantArg::HydroNeutral => Variant::HydroNeutral,
            VariantArg::HydroPid => Variant::HydroPid,
            VariantArg::HydroSkyhook => Variant::HydroSkyhook,
            VariantArg::HydroLqg => Variant::HydroLqg,
            VariantArg::Active => Variant::Active,
        }
    }
}

#[path = "hps-sim/bound.rs"]
mod bound;
#[path = "hps-sim/reach.rs"]
mod reach;
#[path = "hps-sim/roads.rs"]
mod roads;

/// A subcommand's arguments: `hps-sim SUB` as its name, then the rest.
type SubArgs = std::vec::IntoIter<String>;

fn main() -> std::process::ExitCode {
    let mut argv = std::env::args();
    let sub: Option<fn(SubArgs) -> Result<()>> = match std::env::args().nth(1).as_deref() {
        Some("bound") => Some(bound::run),
        Some("reach") => Some(reach::run),
        Some("roads") => Some(roads::run),
        _ => None,
    };
    if let Some(run) = sub {
        let name = argv.next().unwrap_or_default();
        let which = argv.next().unwrap_or_default();
        let args: Vec<String> = std::iter::once(format!("{name} {which}"))
            .chain(argv)
            .collect();
        return hps_hil::cli::exit_code(&format!("hps-sim {which}"), run(args.into_iter()));
    }
    hps_hil::cli::exit_code("hps-sim", run())
}

fn run() -> Result<()> {
    let args = Args::parse();
    let mut scenario = Scenario::load(&args.scenario)?;
    if args.print_car {
        println!(
            "{}",
            if scenario.car == Car::Full {
                "full"
            } else {
                "quarter"
            }
        );
        return Ok(());
    }
    if let Some(csv) = &args.road_csv {
        let abs =
            std::fs::canonicalize(csv).with_context(|| format!("road CSV {}", csv.display()))?;
        scenario.road = RoadSpec::Csv { path: abs };
    }
    let plant_path = args.params.as_ref().unwrap_or(&args.files.plant);
    // The full car's CSV road ends when its rear wheels are on the last row:
    // its wheelbase is needed before the run's length is known.
    let mut pc = None;
    let wheelbase_m = if scenario.car == Car::Full && matches!(scenario.road, RoadSpec::Csv { .. })
    {
        let p = PlantParams::load(plant_path)?;
        let wheelbase_m = p.fullcar.a_m + p.fullcar.b_m;
        pc = Some(p);
        wheelbase_m
    } else {
        0.0
    };
    for line in settle_duration(&args, &mut scenario, wheelbase_m)? {
        eprintln!("hps-sim: {line}");
    }
    if args.print_duration {
        println!("{}", scenario.duration_s);
        return Ok(());
    }
    let pc = match pc {
        Some(p) => p,
        None => PlantParams::load(plant_path)?,
    };
    let cfg = Config::load(&args.files.config)?;
    let variants: Vec<Variant> = if args.variants.is_empty() {
        scenario.variants.clone()
    } else {
        args.variants.iter().map(|&v| v.into()).collect()
    };
    if let Some(v) = variants.iter().find(|v| !v.fits(scenario.car)) {
        anyhow::bail!(
            "variant `{}` does not run on the {} car of {}",
            v.name(),
            if scenario.car == Car::Full {
                "full"
            } else {
                "quarter"
            },
            args.scenario.display()
        );
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    if scenario.car == Car::Full {
        return run_full(&args, &scenario, &pc, &cfg, &variants);
    }

    let road = scenario.road(pc.tyre.radius_m)?;
    let results = run_variants(&args.out, &variants, |variant| {
        let r = sim::run(&scenario, &road, &pc, &cfg, variant)?;
        Ok((
            output::write_csv(&csv_path(&args.out, variant), &r.records),
            r,
        ))
    })?;
    let runs: Vec<serde_json::Value> = results
        .iter()
        .map(|r| {
            let mut run = run_json(r.variant, &r.metrics, &r.static_state, &scenario, r.wall_s);
            run["bench"] = json!(r.stats);
            run
        })
        .collect();
    let report = json!({
        "scenario": scenario,
        "params": { "plant": pc, "controller": cfg.raw },
        "runs": runs,
        "reductions_vs_passive": reductions(&results),
        "paper_claims": { "sprung_acceleration_reduction_pct": PAPER_ACCEL_REDUCTION_PCT, "sprung_displacement_reduction_pct": PAPER_DISP_REDUCTION_PCT },
    });
    let plot_runs: Vec<plots::RunPlot<'_>> = results
        .iter()
        .map(|r| plots::RunPlot {
            name: r.variant.name(),
            records: &r.records,
            metrics: &r.metrics,
        })
        .collect();
    let figures = plots::write_plots(&args.out, &scenario.name, &plot_runs)?;
    print_table(&scenario, &results);
    finish(&args.out, &report, &figures)
}

/// Set the run's length (`--duration`, or the end of a `--road-csv` road)
/// and say, in the lines returned, where it and a CSV road disagree.
fn settle_duration(args: &Args, scenario: &mut Scenario, wheelbase_m: f64) -> Result<Vec<String>> {
    let end = scenario
        .csv_road_end(wheelbase_m)
        .transpose()
        .context("finding the end of the road")?;
    if let Some(d) = args.duration {
        scenario.set_duration(d).context("--duration")?;
    } else if let (Some(_), Some((csv, t_end))) = (&args.road_csv, &end) {
        scenario.set_duration(*t_end).with_context(|| {
            format!(
                "driving to the end of road CSV {} ({}, reached at {t_end} s; --duration sets another length)",
                csv.path.display(),
                csv.describe()
            )
        })?;
    }
    let Some((csv, t_end)) = end else {
        return Ok(Vec::new());
    };
    let d = scenario.duration_s;
    let what = if scenario.car == Car::Full {
        "the rear wheels are"
    } else {
        "the wheel is"
    };
    let tol = 1e-9 * t_end.max(1.0);
    // Seconds to the microsecond, without float noise (15.27, not 15.270000000000001).
    let s = |x: f64| (x * 1e6).round() / 1e6;
    Ok(if d < t_end - tol {
        vec![format!(
            "note: the run ends at {} s, before the end of road CSV {} ({}, where {what} at {} s): the rest of the road is not driven",
            s(d),
            csv.path.display(),
            csv.describe(),
            s(t_end)
        )]
    } else if d > t_end + tol {
        vec![format!(
            "warning: the run goes on {} s past the end of road CSV {} ({}, where {what} at {} s): the road is held at its last height after it",
            s(d - t_end),
            csv.path.display(),
            csv.describe(),
            s(t_end)
        )]
    } else {
        Vec::new()
    })
}

/// One run's entry in report.json: its name, metrics, static state and how
/// much faster than real time it ran.
fn run_json(
    variant: Variant,
    metrics: &impl serde::Serialize,
    static_state: &impl serde::Serialize,
    scenario: &Scenario,
    wall_s: f64,
) -> serde_json::Value {
    json!({
        "name": variant.name(),
        "metrics": metrics,
        "static": static_state,
        "realtime_factor": scenario.duration_s / wall_s.max(1e-9),
    })
}

/// `DIR/<variant>.csv`.
fn csv_path(out: &Path, variant: Variant) -> PathBuf {
    out.join(format!("{}.csv", variant.name()))
}

/// Run each variant with `run`, which also writes its CSV and returns that
/// write's outcome beside the result.
fn run_variants<R>(
    out: &Path,
    variants: &[Variant],
    mut run: impl FnMut(Variant) -> Result<(std::io::Result<()>, R)>,
) -> Result<Vec<R>> {
    variants
        .iter()
        .map(|&v| {
            let (written, r) = run(v)?;
            written.with_context(|| format!("writing {}", csv_path(out, v).display()))?;
            Ok(r)
        })
        .collect()
}

/// Write `DIR/report.json` and say what was written.
fn finish(out: &Path, report: &serde_json::Value, figures: &[PathBuf]) -> Result<()> {
    let path = out.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(report)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    println!(
        "plots: {}",
        figures
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!("wrote {}", path.display());
    Ok(())
}

/// The full car's runs: CSV per variant, report.json, figures, the table.
fn run_full(
    args: &Args,
    scenario: &Scenario,
    pc: &PlantParams,
    cfg: &Config,
    variants: &[Variant],
) -> Result<()> {
    let f = &pc.fullcar;
    let road = scenario.two_track_road(pc.tyre.radius_m, f.track_front_m, f.a_m + f.b_m)?;
    let results = run_variants(&args.out, variants, |variant| {
        let r = fullsim::run(scenario, &road, pc, cfg, variant)?;
        Ok((
            output::write_full_csv(&csv_path(&args.out, variant), &r.records),
            r,
        ))
    })?;
    let runs: Vec<serde_json::Value> = results
        .iter()
        .map(|r| {
            let mut run = run_json(r.variant, &r.metrics, &r.static_state, scenario, r.wall_s);
            run["bench"] = json!(r.stats);
            run["vehicle_frames"] = json!(r.vehicle_frames);
            run
        })
        .collect();
    let report = json!({
        "scenario": scenario,
        "car": "full",
        "params": { "plant": pc, "controller": cfg.raw },
        "road": { "rear_delay_s": road.delay_s(), "track_m": f.track_front_m },
        "runs": runs,
    });
    let plot_runs: Vec<plots::FullRunPlot<'_>> = results
        .iter()
        .map(|r| plots::FullRunPlot {
            name: r.variant.name(),
            records: &r.records,
            metrics: &r.metrics,
            g_m_s2: pc.vehicle.g_m_s2,
            tracks_m: (f.track_front_m, f.track_rear_m),
        })
        .collect();
    let figures = plots::write_full_plots(&args.out, &scenario.name, &plot_runs)?;
    print_full_table(scenario, &results);
    finish(&args.out, &report, &figures)
}

/// `v` with `decimals`, or `-` for None.
fn opt(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{v:.decimals$}"))
}

fn print_full_table(scenario: &Scenario, results: &[FullRunResult]) {
    println!(
        "scenario {} (full car): {}",
        scenario.name, scenario.description
    );
    println!(
        "{:<14} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}",
        "variant", "roll", "roll", "grad", "grad", "r.rate", "pitch", "pitch", "heave", "warp",
        "Wk CG", "Wk seat", "DTL", "liftoff", "stroke"
    );
    println!(
        "{:<14} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}",
        "", "peak °", "stdy °", "°/g", "susp", "pk °/s", "peak °", "stdy °", "pk mm", "pk mm",
        "m/s²", "m/s²", "max", "s", "pk mm"
    );
    for r in results {
        let m = &r.metrics;
        println!(
            "{:<14} {:>7.3} {:>7} {:>7} {:>7} {:>7.2} {:>7.3} {:>7} {:>7.2} {:>7.2} {:>7.4} {:>7.4} {:>7.4} {:>7.3} {:>7.2}",
            r.variant.name(),
            m.roll_peak_deg,
            opt(m.roll_steady_deg, 3),
            opt(m.roll_gradient_deg_per_g, 3),
            opt(m.roll_gradient_suspension_deg_per_g, 3),
            m.roll_rate_peak_deg_s,
            m.pitch_peak_deg,
            opt(m.pitch_steady_deg, 3),
            m.heave_peak_m * 1e3,
            m.warp_peak_m * 1e3,
            m.wk_rms_cg_m_s2,
            m.wk_rms_seat_m_s2,
            m.worst_corner(|c| c.dtl_rms),
            m.corners.iter().map(|c| c.lift_off_s).sum::<f64>(),
            m.worst_corner(|c| c.stroke_peak_m) * 1e3,
        );
    }
    if scenario.payload.is_some() {
        println!();
        println!("ride height after the payload step (mm) and settling time to within 1 mm of it (s), per corner");
        for r in results {
            let cells: Vec<String> = r
                .metrics
                .corners
                .iter()
                .map(|c| {
                    format!(
                        "{} {} mm / {} s",
                        c.corner,
                        opt(c.ride_height_m.map(|h| h * 1e3), 1),
                        opt(c.settle_time_s, 2)
                    )
                })
                .collect();
            println!("{:<14} {}", r.variant.name(), cells.join(", "));
        }
    }
}

/// The paper's claimed reduction of the sprung-mass acceleration, %.
const PAPER_ACCEL_REDUCTION_PCT: f64 = 79.5;
/// The paper's claimed reduction of the sprung-mass displacement, %.
const PAPER_DISP_REDUCTION_PCT: f64 = 90.0;

/// Reduction of a metric against the conventional passive run, %.
fn reduction(base: f64, v: f64) -> f64 {
    100.0 * (1.0 - v / base)
}

fn reductions(results: &[sim::RunResult]) -> serde_json::Value {
    let Some(base) = results.iter().find(|r| r.variant == Variant::Passive) else {
        return serde_json::Value::Null;
    };
    let b = &base.metrics;
    let mut out = serde_json::Map::new();
    for r in results.iter().filter(|r| r.variant != Variant::Passive) {
        let m = &r.metrics;
        out.insert(
            r.variant.name().to_string(),
            json!({
                "wk_rms_pct": reduction(b.wk_rms_m_s2, m.wk_rms_m_s2),
                "peak_body_accel_pct": reduction(b.peak_body_accel_m_s2, m.peak_body_accel_m_s2),
                "peak_body_disp_pct": reduction(b.peak_body_disp_m, m.peak_body_disp_m),
                "rms_body_disp_pct": reduction(b.rms_body_disp_m, m.rms_body_disp_m),
                "vdv_pct": reduction(b.vdv_m_s175, m.vdv_m_s175),
                "dtl_rms_pct": reduction(b.dtl_rms, m.dtl_rms),
            }),
        );
    }
    serde_json::Value::Object(out)
}

fn print_table(scenario: &Scenario, results: &[sim::RunResult]) {
    println!("scenario {}: {}", scenario.name, scenario.description);
    println!(
        "{:<14} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>8}",
        "variant",
        "Wk rms",
        "peak a_s",
        "VDV",
        "peak z_s",
        "rms z_s",
        "peak s",
        "DTL rms",
        "lift-off"
    );
    println!(
        "{:<14} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>8}",
        "", "m/s²", "m/s²", "m/s^1.75", "mm", "mm", "mm", "", "s"
    );
    for r in results {
        let m = &r.metrics;
        println!(
            "{:<14} {:>9.4} {:>9.3} {:>9.4} {:>9.2} {:>9.2} {:>8.2} {:>8.4} {:>8.3}",
            r.variant.name(),
            m.wk_rms_m_s2,
            m.peak_body_accel_m_s2,
            m.vdv_m_s175,
            m.peak_body_disp_m * 1e3,
            m.rms_body_disp_m * 1e3,
            m.stroke_peak_m * 1e3,
            m.dtl_rms,
            m.liftoff_s,
        );
    }
    let Some(base) = results.iter().find(|r| r.variant == Variant::Passive) else {
        return;
    };
    let b = &base.metrics;
    println!();
    println!(
        "reduction against the conventional passive car (paper's claims: sprung acceleration {PAPER_ACCEL_REDUCTION_PCT} %, sprung displacement {PAPER_DISP_REDUCTION_PCT} %)"
    );
    println!(
        "{:<14} {:>12} {:>12} {:>12} {:>12} {:>10}",
        "variant", "Wk rms", "peak a_s", "peak z_s", "rms z_s", "DTL rms"
    );
    for r in results.iter().filter(|r| r.variant != Variant::Passive) {
        let m = &r.metrics;
        println!(
            "{:<14} {:>11.1}% {:>11.1}% {:>11.1}% {:>11.1}% {:>9.1}%",
            r.variant.name(),
            reduction(b.wk_rms_m_s2, m.wk_rms_m_s2),
            reduction(b.peak_body_accel_m_s2, m.peak_body_accel_m_s2),
            reduction(b.peak_body_disp_m, m.peak_body_disp_m),
            reduction(b.rms_body_disp_m, m.rms_body_disp_m),
            reduction(b.dtl_rms, m.dtl_rms),
        );
    }
}
