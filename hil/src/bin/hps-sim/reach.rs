//! `hps-sim reach SCENARIO`: the best spool trajectory found for a road of
//! single obstacles, on the nonlinear plant through the valve
//! ([`hps_hil::reach`]), against the hydro-neutral car and hpsd's LQG.
//!
//! Writes `DIR/reach.json` (settings, windows, knots, the three cars'
//! metrics and ratios, the search's history) and `DIR/reach.csv` (the run
//! under the trajectory found, the columns of hps-sim's variant CSVs, the
//! command in `u`), and prints a table. The search is
//! deterministic for a seed; wall-clock time goes to stderr only.
use anyhow::{bail, Context, Result};
use clap::Parser;
use hps::config::Config;
use hps_hil::metrics::RideMetrics;
use hps_hil::model::params::PlantParams;
use hps_hil::output;
use hps_hil::reach::{self, CmaesSettings, Objective, OpenLoop, WindowSpec};
use hps_hil::scenario::{Car, Scenario, Variant};
use hps_hil::sim;
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(
    name = "hps-sim reach",
    about = "The best spool trajectory through the valve on a road of single obstacles, against hydro-neutral and the LQG"
)]
pub struct ReachArgs {
    /// Scenario file (TOML) with a road of single obstacles, e.g. config/scenarios/paper.toml.
    scenario: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "out/reach")]
    out: PathBuf,
    #[command(flatten)]
    files: super::InputFiles,
    /// Run length, s, overriding the scenario's `duration_s` (the
    /// obstacles beyond it are not driven).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Length of the command's window at each obstacle, s.
    #[arg(long, default_value_t = 1.0)]
    window_s: f64,
    /// Knot spacing of the command, s.
    #[arg(long, default_value_t = 0.05)]
    knot_s: f64,
    /// How long before each obstacle its window opens, s (0: a causal
    /// controller's start, at the obstacle; negative: a reaction delay).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    preview_s: f64,
    /// Evaluations of the nonlinear run the search may spend.
    #[arg(long, default_value_t = 3000)]
    evals: usize,
    /// Initial step size of the search (spool).
    #[arg(long, default_value_t = 0.05)]
    sigma0: f64,
    /// Seed of the search.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (default: the CPUs this process may use).
    #[arg(long)]
    jobs: Option<usize>,
}

fn metrics_json(m: &RideMetrics, o: &Objective) -> serde_json::Value {
    let r = o.ratios(m);
    json!({
        "wk_rms_m_s2": m.wk_rms_m_s2,
        "peak_body_disp_m": m.peak_body_disp_m,
        "dtl_rms": m.dtl_rms,
        "liftoff_s": m.liftoff_s,
        "peak_body_accel_m_s2": m.peak_body_accel_m_s2,
        "stroke_peak_m": m.stroke_peak_m,
        "ratios": {"wk": r[0], "peak_body_disp": r[1], "dtl": r[2]},
        "objective": o.value(m),
    })
}

/// Run `hps-sim reach` with `argv` (its own name first).
pub fn run(argv: impl Iterator<Item = String>) -> Result<()> {
    let args = ReachArgs::parse_from(argv);
    let mut scenario = Scenario::load(&args.scenario)?;
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("reach: --duration {d} must be a time > 0 s");
        }
        scenario.duration_s = d;
    }
    if scenario.car != Car::Quarter {
        bail!(
            "reach: {} is a full-car scenario; the reach search is the quarter car's",
            args.scenario.display()
        );
    }
    let pc = PlantParams::load(&args.files.plant)?;
    let cfg = Config::load(&args.files.config)?;
    let road = scenario.road(pc.tyre.radius_m)?;
    let spec = WindowSpec {
        window_s: args.window_s,
        knot_s: args.knot_s,
        preview_s: args.preview_s,
        ..WindowSpec::default()
    };
    let windows = reach::windows(&road, scenario.duration_s, pc.bench.sensor_period_s, &spec)
        .with_context(|| format!("reach: {}", args.scenario.display()))?;
    let settings = CmaesSettings {
        sigma0: args.sigma0,
        lambda: 0,
        max_evals: args.evals,
        seed: args.seed,
    };
    settings.check().context("reach")?;
    if let Some(j) = args.jobs {
        rayon::ThreadPoolBuilder::new()
            .num_threads(j.max(1))
            .build_global()
            .context("reach: worker threads")?;
    }
    let open = OpenLoop::new(&scenario, &road, &pc, &cfg);
    let dim = reach::Trajectory::neutral(args.knot_s, windows.clone()).dim();
    eprintln!(
        "reach: {} windows ({}), {dim} knots, {} evaluations",
        windows.len(),
        windows
            .iter()
            .map(|w| format!("{:.2} s", w.obstacle_s))
            .collect::<Vec<_>>()
            .join(", "),
        args.evals
    );
    let wall = Instant::now();
    let mut next_report = 0.1;
    let found = reach::search(&open, args.knot_s, windows, &settings, |evals, best| {
        let share = evals as f64 / args.evals as f64;
        if share >= next_report {
            eprintln!("reach: {evals} evaluations, best {best:.4}");
            next_report += 0.1;
        }
    })?;
    eprintln!("reach: {:.1} s", wall.elapsed().as_secs_f64());
    let objective = Objective::against(&found.reference);
    let lqg = match &cfg.lqg {
        Some(_) => Some(sim::run(&scenario, &road, &pc, &cfg, Variant::HydroLqg)?.metrics),
        None => None,
    };

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let csv_path = args.out.join("reach.csv");
    output::write_csv(&csv_path, &found.records)
        .with_context(|| format!("writing {}", csv_path.display()))?;
    let report = json!({
        "scenario": scenario.name,
        "settings": {
            "window_s": spec.window_s,
            "knot_s": spec.knot_s,
            "preview_s": spec.preview_s,
            "gap_s": spec.gap_s,
            "evaluations": found.evaluations,
            "sigma0": settings.sigma0,
            "seed": settings.seed,
            "spool_limit": cfg.core.supervisor.spool_limit,
            "spool_rate_limit_per_s": cfg.core.supervisor.spool_rate_limit_per_s,
        },
        "windows": found.trajectory.windows,
        "knots": found.trajectory.knots,
        "hydro_neutral": metrics_json(&found.reference, &objective),
        "reach": metrics_json(&found.metrics, &objective),
        "hydro_lqg": lqg.as_ref().map(|m| metrics_json(m, &objective)),
        "level_errors_m": found.level_errors_m,
        "level_tolerance_m": reach::LEVEL_TOLERANCE_M,
        "history": found.history,
    });
    let json_path = args.out.join("reach.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", json_path.display()))?;

    println!(
        "{:<14} {:>10} {:>8} {:>12} {:>8} {:>8} {:>10}",
        "car", "Wk m/s²", "×", "peak z_s mm", "×", "DTL", "×"
    );
    let row = |name: &str, m: &RideMetrics| {
        let r = objective.ratios(m);
        println!(
            "{:<14} {:>10.4} {:>8.3} {:>12.2} {:>8.3} {:>8.4} {:>10.3}",
            name,
            m.wk_rms_m_s2,
            r[0],
            m.peak_body_disp_m * 1e3,
            r[1],
            m.dtl_rms,
            r[2]
        );
    };
    row("hydro-neutral", &found.reference);
    if let Some(m) = &lqg {
        row("hydro-lqg", m);
    }
    row("reach", &found.metrics);
    println!(
        "level before each next obstacle and at the end: {} (tolerance ±{:.1} mm)",
        found
            .level_errors_m
            .iter()
            .map(|e| format!("{:+.2} mm", e * 1e3))
            .collect::<Vec<_>>()
            .join(", "),
        reach::LEVEL_TOLERANCE_M * 1e3
    );
    println!(
        "worst ratio of the reach: {:.4} ({} evaluations); {} and {}",
        found.objective,
        found.evaluations,
        json_path.display(),
        csv_path.display()
    );
    Ok(())
}
