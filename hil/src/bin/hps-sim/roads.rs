//! `hps-sim roads SCENARIO --seeds SPEC`: a quarter-car ISO 8608 scenario on
//! many realisations of its road (seeds), each variant against the passive
//! car over the ensemble ([`hps_hil::roads`]): a controller checked on roads
//! it was not tuned on, where one seed is one sample.
//!
//! Writes `DIR/roads.csv` (a row per seed and variant: the seed, the
//! variant, the metrics compared) and `DIR/roads.json` (the scenario, the
//! seeds, the config and plant files, every seed's metrics, the summary),
//! and prints a table: per variant each metric's mean ratio to passive over
//! the seeds, its worst per-seed ratio and that seed, the seeds above 1.1,
//! and the lift-off summed over the seeds against passive's sum. Nothing is
//! written unless every run succeeds.
use anyhow::{Context, Result};
use clap::Parser;
use hps::config::Config;
use hps_hil::model::params::PlantParams;
use hps_hil::roads::{self, Metric, SeedRun, SeedSet, Summary, METRICS, WORSE_RATIO};
use hps_hil::scenario::{Scenario, Variant};
use serde_json::json;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(
    name = "hps-sim roads",
    about = "A quarter-car ISO 8608 scenario over many road seeds, each variant against passive over the ensemble"
)]
pub struct RoadsArgs {
    /// Scenario file (TOML) with an ISO 8608 road, e.g. config/scenarios/iso8608-d-10ms.toml.
    scenario: PathBuf,
    /// The road seeds: comma-separated seeds N and inclusive ranges A-B,
    /// e.g. 2-25, 2,5,9 or 2-5,14-25 (the scenario's own seed is replaced).
    #[arg(long, value_name = "SPEC")]
    seeds: String,
    /// Output directory.
    #[arg(long, default_value = "out/roads")]
    out: PathBuf,
    #[command(flatten)]
    files: super::InputFiles,
    /// Run these variants (default: the scenario's list); passive is
    /// always run, first, as the reference.
    #[arg(long = "variant", value_enum)]
    variants: Vec<super::VariantArg>,
    /// Run length, s, overriding the scenario's `duration_s`.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Worker threads (default: the CPUs this process may use).
    #[arg(long)]
    jobs: Option<usize>,
}

/// Header of `roads.csv`.
const CSV_HEADER: &str = "seed,variant,wk_rms_m_s2,peak_body_accel_m_s2,vdv_m_s175,dtl_rms,liftoff_s,stroke_peak_m,peak_body_disp_m";

/// Passive first, then the others in the order given, each once.
fn with_passive_first(given: impl IntoIterator<Item = Variant>) -> Vec<Variant> {
    let mut out = vec![Variant::Passive];
    for v in given {
        if !out.contains(&v) {
            out.push(v);
        }
    }
    out
}

/// `roads.csv`: a row per seed and variant.
fn csv(runs: &[SeedRun]) -> String {
    let mut s = format!("{CSV_HEADER}\n");
    for r in runs {
        for (v, m) in &r.runs {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{}",
                r.seed,
                v.name(),
                m.wk_rms_m_s2,
                m.peak_body_accel_m_s2,
                m.vdv_m_s175,
                m.dtl_rms,
                m.liftoff_s,
                m.stroke_peak_m,
                m.peak_body_disp_m
            );
        }
    }
    s
}

/// Run `hps-sim roads` with `argv` (its own name first).
pub fn run(argv: impl Iterator<Item = String>) -> Result<()> {
    let args = RoadsArgs::parse_from(argv);
    let seeds: SeedSet = args
        .seeds
        .parse()
        .with_context(|| format!("--seeds {}", args.seeds))?;
    let mut scenario = Scenario::load(&args.scenario)?;
    roads::check(&scenario).with_context(|| args.scenario.display().to_string())?;
    if let Some(d) = args.duration {
        scenario.set_duration(d).context("--duration")?;
    }
    let variants = if args.variants.is_empty() {
        with_passive_first(scenario.variants.iter().copied())
    } else {
        with_passive_first(args.variants.iter().map(|&v| v.into()))
    };
    let pc = PlantParams::load(&args.files.plant)?;
    let cfg = Config::load(&args.files.config)?;
    let threads = hps_hil::cli::pool(args.jobs)?;
    let wall = Instant::now();
    let runs = threads
        .install(|| roads::run(&scenario, &seeds, &pc, &cfg, &variants))
        .with_context(|| args.scenario.display().to_string())?;
    eprintln!(
        "roads: {} runs of {} s in {:.1} s",
        seeds.len() * variants.len(),
        scenario.duration_s,
        wall.elapsed().as_secs_f64()
    );
    let summary = roads::summarise(&runs);

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let csv_path = args.out.join("roads.csv");
    std::fs::write(&csv_path, csv(&runs))
        .with_context(|| format!("writing {}", csv_path.display()))?;
    let per_seed: Vec<serde_json::Value> = runs
        .iter()
        .map(|r| {
            json!({
                "seed": r.seed,
                "runs": r.runs.iter().map(|(v, m)| json!({"variant": v, "metrics": m})).collect::<Vec<_>>(),
            })
        })
        .collect();
    let report = json!({
        "scenario": {
            "name": scenario.name,
            "file": args.scenario,
            "description": scenario.description,
            "duration_s": scenario.duration_s,
            "speed_m_s": scenario.speed_m_s,
            "road": scenario.road,
        },
        "seeds": seeds,
        "seeds_spec": seeds.to_string(),
        "config": args.files.config,
        "plant": args.files.plant,
        "variants": variants,
        "worse_ratio": WORSE_RATIO,
        "runs": per_seed,
        "summary": summary,
    });
    let json_path = args.out.join("roads.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("writing {}", json_path.display()))?;

    print!("{}", table(&scenario, &seeds, &summary));
    println!("wrote {} and {}", csv_path.display(), json_path.display());
    Ok(())
}

/// Short column names of [`METRICS`] and the unit and scale of passive's means.
fn column(metric: Metric) -> (&'static str, &'static str, f64) {
    match metric {
        Metric::WkRmsMS2 => ("Wk rms", "m/s²", 1.0),
        Metric::PeakBodyAccelMS2 => ("peak a_s", "m/s²", 1.0),
        Metric::VdvMS175 => ("VDV", "m/s^1.75", 1.0),
        Metric::DtlRms => ("DTL rms", "", 1.0),
        Metric::StrokePeakM => ("peak s", "mm", 1e3),
        Metric::PeakBodyDispM => ("peak z_s", "mm", 1e3),
    }
}

/// The printed summary: passive's means, then a row per other variant.
fn table(scenario: &Scenario, seeds: &SeedSet, summary: &Summary) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "scenario {}: {}; {} seeds ({}), {} s each",
        scenario.name,
        scenario.description,
        seeds.len(),
        seeds,
        scenario.duration_s
    );
    let Some(passive) = summary
        .variants
        .iter()
        .find(|v| v.variant == Variant::Passive)
    else {
        return t;
    };
    let means: Vec<String> = METRICS
        .iter()
        .map(|&m| {
            let (name, unit, scale) = column(m);
            format!("{name} {:.4} {unit}", passive.metric(m).mean * scale)
                .trim_end()
                .to_string()
        })
        .collect();
    let _ = writeln!(
        t,
        "passive, mean over the seeds: {}; lift-off {:.3} s in all, on {} seeds",
        means.join(", "),
        passive.liftoff.total_s,
        passive.liftoff.seeds_with_liftoff
    );
    let _ = writeln!(t);
    let _ = writeln!(
        t,
        "ratio to passive seed by seed: the mean, the worst (@ its seed), the seeds above {WORSE_RATIO}; lift-off summed over the seeds"
    );
    let mut head = format!("{:<14}", "variant");
    let mut sub = format!("{:<14}", "");
    for &m in &METRICS {
        let _ = write!(head, " | {:<21}", column(m).0);
        let _ = write!(sub, " | {:>5} {:>10} {:>4}", "mean", "worst@seed", ">1.1");
    }
    let _ = write!(head, " | {:<20}", "lift-off");
    let _ = write!(sub, " | {:>7} {:>6} {:>5}", "total s", "ratio", "seeds");
    let _ = writeln!(t, "{head}");
    let _ = writeln!(t, "{sub}");
    for v in summary
        .variants
        .iter()
        .filter(|v| v.variant != Variant::Passive)
    {
        let _ = write!(t, "{:<14}", v.variant.name());
        for &m in &METRICS {
            let s = v.metric(m);
            let worst = format!("{:.3}@{}", s.worst_ratio, s.worst_seed);
            let _ = write!(
                t,
                " | {:>5.3} {:>10} {:>4}",
                s.mean_ratio, worst, s.seeds_above
            );
        }
        let l = &v.liftoff;
        let _ = writeln!(
            t,
            " | {:>7.3} {:>6} {:>5}",
            l.total_s,
            l.ratio_of_totals
                .map_or_else(|| "-".to_string(), |r| format!("{r:.3}")),
            l.seeds_with_liftoff
        );
    }
    t
}
