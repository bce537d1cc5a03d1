//! `hps-sim bound SCENARIO`: the ideal-actuator bound on the scenario's
//! ISO 8608 road ([`hps_hil::bound`]), with the project's cars on it.
//!
//! Writes `DIR/bound.json` (the fronts, the passive car's H2 point, every
//! variant's simulated point and its distance from the bound at its own DTL
//! and stroke), `DIR/bound.csv` (the front's points) and `DIR/bound.svg`
//! (Wk rms against DTL), and prints a table.
//!
//! Where the simulated passive car's tyre leaves the road, it adds the grip
//! bound (`grip` in the JSON): each car's lift-off time against the Gaussian
//! tail of its DTL rms, the largest DTL rms at which lift-off stays within
//! [`LIFTOFF_ALLOWANCE`] of the passive car's, and the bound's Wk there: the
//! most comfort any controller can buy without lifting the tyre longer.
use anyhow::{bail, Context, Result};
use clap::Parser;
use hps::config::Config;
use hps_hil::bound::{
    best_at_dtl, dtl_for_liftoff_ratio, gaussian_liftoff_fraction, logspace, pareto, sweep,
    sweep_weights, Augmented, FrontPoint, H2Point, QuarterCar, RoadInput, RHO_S_GRID,
};
use hps_hil::model::params::PlantParams;
use hps_hil::plots;
use hps_hil::road::{iso8608_gd0_m3, RoadSpec};
use hps_hil::scenario::{Car, Scenario, Variant};
use hps_hil::sim;
use serde_json::json;
use std::fmt::Write as _;
use std::path::PathBuf;

/// The lift-off the grip bound allows, as a ratio of the passive car's
/// (issue 10's "no metric more than 10 % worse than passive").
pub const LIFTOFF_ALLOWANCE: f64 = 1.10;

#[derive(Parser, Debug)]
#[command(
    name = "hps-sim bound",
    about = "The ideal force actuator's bound (LQR, H2 on the ISO 8608 road) with the project's cars on it"
)]
pub struct BoundArgs {
    /// Scenario file (TOML) with an ISO 8608 road, e.g. config/scenarios/iso8608-c-20ms.toml.
    scenario: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "out/bound")]
    out: PathBuf,
    #[command(flatten)]
    files: super::InputFiles,
    /// Simulated duration of the variants' runs, s (default: the scenario's).
    #[arg(long)]
    duration_s: Option<f64>,
    /// Stroke rms limit of the plotted front, m (default: a sixth of the
    /// stroke range, three standard deviations to either stop).
    #[arg(long)]
    stroke_limit_m: Option<f64>,
    /// Control weight r on (F / static tyre load)² of the LQR sweep.
    #[arg(long, default_value_t = 1e-4)]
    r: f64,
    /// Tyre weights of the sweep: this many from 1e-2 to 1e4 (log).
    #[arg(long, default_value_t = 31)]
    rho_t_points: usize,
}

fn point_json(p: &H2Point) -> serde_json::Value {
    json!({
        "wk_rms_m_s2": p.wk_rms_m_s2,
        "dtl_rms": p.dtl_rms,
        "stroke_rms_m": p.stroke_rms_m,
        "force_rms_n": p.force_rms_n,
    })
}

fn front_json(f: &FrontPoint) -> serde_json::Value {
    let mut v = point_json(&f.h2);
    v["rho_a_s4_m2"] = json!(f.weights.rho_a);
    v["rho_t"] = json!(f.weights.rho_t);
    v["rho_s_1_m2"] = json!(f.weights.rho_s);
    v["r"] = json!(f.weights.r);
    v
}

/// Run `hps-sim bound` with `argv` (its own name first).
pub fn run(argv: impl Iterator<Item = String>) -> Result<()> {
    let args = BoundArgs::parse_from(argv);
    let mut scenario = Scenario::load(&args.scenario)?;
    if scenario.car != Car::Quarter {
        bail!(
            "bound: {} is a full-car scenario; the bound is the quarter car's",
            args.scenario.display()
        );
    }
    let RoadSpec::Iso8608 { class, .. } = &scenario.road else {
        bail!(
            "bound: the road of {} is `{}`, not `iso8608`; the bound needs an ISO 8608 road (its PSD)",
            args.scenario.display(),
            scenario.road.kind()
        );
    };
    let class = class.clone();
    if !(scenario.speed_m_s.is_finite() && scenario.speed_m_s > 0.0) {
        bail!(
            "bound: the speed of {} is {} m/s; the bound needs a speed > 0",
            args.scenario.display(),
            scenario.speed_m_s
        );
    }
    let pc = PlantParams::load(&args.files.plant)?;
    let cfg = Config::load(&args.files.config)?;
    let input = RoadInput::new(iso8608_gd0_m3(&class)?, scenario.speed_m_s)?;
    let linear = QuarterCar::passive(&pc);
    let car = linear.with_coulomb(pc.friction.f_c_n, pc.friction.v_eps_m_s, &input)?;
    let passive_h2 = Augmented::new(&car, &input).h2(None)?;
    // The LQR's plant: F is free, so the open loop's spring and damper only
    // make K = 0 stabilising; the front does not depend on them.
    let sys = Augmented::new(&linear, &input);
    let stroke_limit_m = args
        .stroke_limit_m
        .unwrap_or((pc.stops.s_max_m - pc.stops.s_min_m) / 6.0);
    let weights = sweep_weights(
        &logspace(1e-2, 1e4, args.rho_t_points.max(2)),
        &RHO_S_GRID,
        &[args.r],
    );
    let pts = sweep(&sys, &weights)?;
    let front = pareto(&pts, true);
    let within: Vec<FrontPoint> = pts
        .iter()
        .filter(|p| p.h2.stroke_rms_m <= stroke_limit_m)
        .copied()
        .collect();
    let front_limited = pareto(&within, false);

    if let Some(d) = args.duration_s {
        scenario.duration_s = d;
    }
    let road = scenario.road(pc.tyre.radius_m)?;
    let mut variants = Vec::new();
    let mut table = String::new();
    writeln!(
        table,
        "{:<22} {:>10} {:>8} {:>10} {:>10} {:>8} {:>9} {:>10} {:>8} {:>9}",
        "car",
        "Wk m/s²",
        "DTL",
        "stroke mm",
        "bound Wk",
        "above %",
        "of cut %",
        "bound(lim)",
        "above %",
        "of cut %"
    )?;
    // `of cut`: the car's Wk reduction from the simulated passive car, as a
    // share of the bound's reduction at the car's DTL (and stroke).
    let row = |name: &str,
               p: &H2Point,
               passive_wk: Option<f64>,
               table: &mut String|
     -> Result<serde_json::Value> {
        // The bound at the car's DTL with no more stroke rms than the car,
        // and with the stroke rms only within the working-space limit.
        let at = best_at_dtl(&sys, p.dtl_rms, p.stroke_rms_m, args.r)?;
        let at_lim = best_at_dtl(&sys, p.dtl_rms, stroke_limit_m, args.r)?;
        let above =
            |at: Option<FrontPoint>| at.map(|a| (p.wk_rms_m_s2 / a.h2.wk_rms_m_s2 - 1.0) * 100.0);
        let share = |at: Option<FrontPoint>| match (at, passive_wk) {
            (Some(a), Some(w0)) if w0 > a.h2.wk_rms_m_s2 => {
                Some((w0 - p.wk_rms_m_s2) / (w0 - a.h2.wk_rms_m_s2) * 100.0)
            }
            _ => None,
        };
        let f = |v: Option<f64>, d: usize| v.map_or("-".into(), |v| format!("{v:.d$}"));
        writeln!(
            table,
            "{:<22} {:>10.4} {:>8.4} {:>10.2} {:>10} {:>8} {:>9} {:>10} {:>8} {:>9}",
            name,
            p.wk_rms_m_s2,
            p.dtl_rms,
            p.stroke_rms_m * 1e3,
            f(at.map(|a| a.h2.wk_rms_m_s2), 4),
            f(above(at), 0),
            f(share(at), 0),
            f(at_lim.map(|a| a.h2.wk_rms_m_s2), 4),
            f(above(at_lim), 0),
            f(share(at_lim), 0),
        )?;
        Ok(json!({
            "name": name,
            "point": point_json(p),
            "bound_at_dtl_and_stroke": at.as_ref().map(front_json),
            "wk_above_bound_pct": above(at),
            "share_of_bound_reduction_pct": share(at),
            "bound_at_dtl_within_stroke_limit": at_lim.as_ref().map(front_json),
            "wk_above_bound_within_stroke_limit_pct": above(at_lim),
            "share_of_bound_reduction_within_stroke_limit_pct": share(at_lim),
        }))
    };
    let passive_entry = row("passive (H2, linear)", &passive_h2, None, &mut table)?;
    let mut passive_wk = None;
    for &v in &scenario.variants {
        let r = sim::run(&scenario, &road, &pc, &cfg, v)
            .with_context(|| format!("simulating {}", v.name()))?;
        let p = H2Point {
            wk_rms_m_s2: r.metrics.wk_rms_m_s2,
            dtl_rms: r.metrics.dtl_rms,
            stroke_rms_m: r.metrics.stroke_rms_m,
            force_rms_n: f64::NAN,
        };
        if v == Variant::Passive {
            passive_wk = Some(p.wk_rms_m_s2);
        }
        let mut e = row(
            v.name(),
            &p,
            passive_wk.filter(|_| v != Variant::Passive),
            &mut table,
        )?;
        e["simulated_s"] = json!(scenario.duration_s);
        e["point"]["force_rms_n"] = serde_json::Value::Null;
        e["liftoff_s"] = json!(r.metrics.liftoff_s);
        variants.push((v.name(), p, e, r.metrics.liftoff_s));
    }
    let passive_sim = variants
        .iter()
        .find(|v| v.0 == Variant::Passive.name())
        .map(|v| (v.1, v.3));
    let mut grip_text = String::new();
    let grip = match passive_sim {
        Some((p0, l0)) if l0 > 0.0 => {
            let f0 = gaussian_liftoff_fraction(p0.dtl_rms);
            let dtl_max = dtl_for_liftoff_ratio(p0.dtl_rms, LIFTOFF_ALLOWANCE);
            let at = match dtl_max {
                Some(d) => best_at_dtl(&sys, d, stroke_limit_m, args.r)?,
                None => None,
            };
            let cut = at.map(|a| (1.0 - a.h2.wk_rms_m_s2 / p0.wk_rms_m_s2) * 100.0);
            writeln!(
                grip_text,
                "grip: lift-off against the Gaussian tail of the DTL (fraction of time Φ(−1/DTL rms))"
            )?;
            writeln!(
                grip_text,
                "{:<22} {:>10} {:>11} {:>12} {:>12} {:>9}",
                "car", "lift-off s", "Gaussian s", "× passive", "Gaussian ×", "Wk cut %"
            )?;
            let mut cars = Vec::new();
            for &(name, p, _, l) in &variants {
                let g = gaussian_liftoff_fraction(p.dtl_rms) * scenario.duration_s;
                let gr = gaussian_liftoff_fraction(p.dtl_rms) / f0;
                let wk_cut = (1.0 - p.wk_rms_m_s2 / p0.wk_rms_m_s2) * 100.0;
                writeln!(
                    grip_text,
                    "{:<22} {:>10.3} {:>11.3} {:>12.2} {:>12.2} {:>9.1}",
                    name,
                    l,
                    g,
                    l / l0,
                    gr,
                    wk_cut
                )?;
                cars.push(json!({
                    "name": name,
                    "liftoff_s": l,
                    "gaussian_liftoff_s": g,
                    "liftoff_ratio_to_passive": l / l0,
                    "gaussian_liftoff_ratio_to_passive": gr,
                    "wk_cut_pct": wk_cut,
                    "dtl_ratio_to_passive": p.dtl_rms / p0.dtl_rms,
                }));
            }
            match (dtl_max, cut) {
                (Some(d), Some(c)) => writeln!(
                    grip_text,
                    "lift-off within {:.0} % of the passive car's needs DTL rms ≤ {:.4} ({:+.1} %); the bound's Wk there, stroke rms within {:.0} mm, is a cut of {:.1} %: no controller does better without lifting the tyre longer",
                    (LIFTOFF_ALLOWANCE - 1.0) * 100.0,
                    d,
                    (d / p0.dtl_rms - 1.0) * 100.0,
                    stroke_limit_m * 1e3,
                    c
                )?,
                _ => writeln!(
                    grip_text,
                    "the bound's front does not reach the DTL that keeps lift-off within {:.0} % of the passive car's",
                    (LIFTOFF_ALLOWANCE - 1.0) * 100.0
                )?,
            }
            json!({
                "liftoff_allowance": LIFTOFF_ALLOWANCE,
                "dtl_rms_max": dtl_max,
                "bound_at_dtl_max": at.as_ref().map(front_json),
                "bound_wk_cut_pct": cut,
                "cars": cars,
            })
        }
        Some(_) => {
            writeln!(
                grip_text,
                "grip: the passive car's tyre never leaves the road here (no lift-off to bound)"
            )?;
            serde_json::Value::Null
        }
        None => serde_json::Value::Null,
    };

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let report = json!({
        "scenario": scenario.name,
        "road": {
            "class": class,
            "gd0_m3": input.gd0_m3,
            "speed_m_s": input.speed_m_s,
            "velocity_intensity_m2_s": input.velocity_intensity_m2_s(),
        },
        "equivalent_damping_n_s_m": car.c_n_s_m,
        "stroke_limit_m": stroke_limit_m,
        "front": front.iter().map(front_json).collect::<Vec<_>>(),
        "front_within_stroke_limit": front_limited.iter().map(front_json).collect::<Vec<_>>(),
        "passive_h2": passive_entry,
        "variants": variants.iter().map(|v| v.2.clone()).collect::<Vec<_>>(),
        "grip": grip,
    });
    let json_path = args.out.join("bound.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    let mut csv = String::from(
        "wk_rms_m_s2,dtl_rms,stroke_rms_m,force_rms_n,rho_a_s4_m2,rho_t,rho_s_1_m2,r,within_stroke_limit\n",
    );
    for f in &front {
        writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{}",
            f.h2.wk_rms_m_s2,
            f.h2.dtl_rms,
            f.h2.stroke_rms_m,
            f.h2.force_rms_n,
            f.weights.rho_a,
            f.weights.rho_t,
            f.weights.rho_s,
            f.weights.r,
            f.h2.stroke_rms_m <= stroke_limit_m
        )?;
    }
    let csv_path = args.out.join("bound.csv");
    std::fs::write(&csv_path, csv).with_context(|| format!("writing {}", csv_path.display()))?;
    let label = format!("LQR bound, stroke rms ≤ {:.0} mm", stroke_limit_m * 1e3);
    let mut points: Vec<plots::LabelledPoint<'_>> =
        vec![("passive (H2)", passive_h2.dtl_rms, passive_h2.wk_rms_m_s2)];
    points.extend(variants.iter().map(|v| (v.0, v.1.dtl_rms, v.1.wk_rms_m_s2)));
    // The figure shows the front around the cars: up to twice their largest
    // DTL and Wk rms (the CSV and JSON have all of it).
    let dtl_max = 2.0 * points.iter().map(|p| p.1).fold(0.0, f64::max);
    let wk_max = 2.0 * points.iter().map(|p| p.2).fold(0.0, f64::max);
    let line: Vec<(f64, f64)> = front_limited
        .iter()
        .map(|f| (f.h2.dtl_rms, f.h2.wk_rms_m_s2))
        .filter(|&(d, w)| d <= dtl_max && w <= wk_max)
        .collect();
    let svg_path = args.out.join("bound.svg");
    plots::write_bound_plot(
        &svg_path,
        &format!(
            "{}: ideal actuator bound, class {class} at {} m/s",
            scenario.name, scenario.speed_m_s
        ),
        &[(label.as_str(), line)],
        &points,
    )?;
    println!(
        "bound on {} (class {class}, {} m/s; W = {:.4e} m²/s), front {} points, {} within stroke rms {:.0} mm",
        scenario.name,
        scenario.speed_m_s,
        input.velocity_intensity_m2_s(),
        front.len(),
        front_limited.len(),
        stroke_limit_m * 1e3
    );
    print!("{table}");
    println!(
        "(bound Wk: the LQR's at the car's DTL with no more stroke rms; of cut: the car's Wk reduction from the simulated passive car as a share of the bound's there; bound(lim): the same with the stroke rms only within {:.0} mm; variants simulated {} s)",
        stroke_limit_m * 1e3,
        scenario.duration_s
    );
    print!("{grip_text}");
    for p in [&json_path, &csv_path, &svg_path] {
        println!("wrote {}", p.display());
    }
    Ok(())
}
