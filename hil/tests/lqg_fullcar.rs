//! The full car's per-corner LQG (`config/hpsd-fullcar-lqg.toml`, the
//! design `config/lqg-fullcar.toml` at every corner) on plants it was not
//! designed for: the body's mass ±20 % (its inertias with it, the geometry
//! kept) and the gas precharge ±15 % (both accumulators of every strut), the
//! gains kept. Each case must keep the per-corner linear closed loop stable
//! (the design's quarter-car model at each corner's static load) and, on
//! the two-track ISO 8608 class C road at 20 m/s, the nonlinear full car
//! finite, off the stops at every corner, and at least half the nominal
//! seat-Wk reduction against the passive car of the same mass and
//! precharge. `--nocapture` prints the figures.
use hps::config::Config;
use hps::control::lqg::LqgGains;
use hps_hil::fullsim::{self, FullRunResult};
use hps_hil::lqg::{self, DesignOptions};
use hps_hil::model::params::PlantParams;
use hps_hil::scenario::{Scenario, Variant};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn params() -> PlantParams {
    PlantParams::load(&repo().join("config/plant.toml")).unwrap()
}

fn config() -> Config {
    Config::load(&repo().join("config/hpsd-fullcar-lqg.toml")).unwrap()
}

/// The options a gains file records in its `[design]` table.
fn options_of(g: &LqgGains) -> DesignOptions {
    let mut o = DesignOptions::default();
    for (name, _) in DesignOptions::default().entries() {
        if let Some(&v) = g.design.get(name) {
            o.set(name, v).unwrap();
        }
    }
    o
}

/// The quarter car the per-corner design sees at corner `i` of the full car
/// `p`: that corner's static share of the body and the full car's unsprung
/// mass, every strut table as it is.
fn corner_quarter_car(p: &PlantParams, i: usize) -> PlantParams {
    let mut q = *p;
    let g = p.vehicle.g_m_s2;
    q.vehicle.m_s_kg = p.fullcar.corner_loads_n(g)[i] / g;
    q.vehicle.m_u_kg = p.fullcar.m_u_kg;
    q
}

fn class_c() -> Scenario {
    Scenario::load(&repo().join("config/scenarios/iso8608-c-20ms-two-track.toml")).unwrap()
}

fn full_run(s: &Scenario, p: &PlantParams, cfg: &Config, v: Variant) -> FullRunResult {
    let f = &p.fullcar;
    let road = s
        .two_track_road(p.tyre.radius_m, f.track_front_m, f.a_m + f.b_m)
        .unwrap();
    fullsim::run(s, &road, p, cfg, v).unwrap()
}

/// Seat Wk of the LQG car and of the passive car, and the largest corner
/// DTL of each, on `p`.
struct Ride {
    wk_lqg: f64,
    wk_passive: f64,
    dtl_lqg: f64,
    dtl_passive: f64,
    margin_m: f64,
    stroke_peak_m: f64,
}

fn ride(s: &Scenario, p: &PlantParams, cfg: &Config) -> Ride {
    let lqg = full_run(s, p, cfg, Variant::Active).metrics;
    let passive = full_run(s, p, cfg, Variant::Passive).metrics;
    let max = |it: &mut dyn Iterator<Item = f64>| it.fold(f64::NEG_INFINITY, f64::max);
    Ride {
        wk_lqg: lqg.wk_rms_seat_m_s2,
        wk_passive: passive.wk_rms_seat_m_s2,
        dtl_lqg: max(&mut lqg.corners.iter().map(|c| c.dtl_rms)),
        dtl_passive: max(&mut passive.corners.iter().map(|c| c.dtl_rms)),
        margin_m: lqg
            .corners
            .iter()
            .map(|c| c.stroke_margin_m)
            .fold(f64::INFINITY, f64::min),
        stroke_peak_m: max(&mut lqg.corners.iter().map(|c| c.stroke_peak_m)),
    }
}

type Perturb = fn(&mut PlantParams);

const CASES: [(&str, Perturb); 4] = [
    ("body mass -20 %", |p| scale_body(p, 0.8)),
    ("body mass +20 %", |p| scale_body(p, 1.2)),
    ("precharge -15 %", |p| scale_precharge(p, 0.85)),
    ("precharge +15 %", |p| scale_precharge(p, 1.15)),
];

/// The body `f` times as heavy: mass and both inertias (the same body
/// scaled, the centre of gravity where it is).
fn scale_body(p: &mut PlantParams, f: f64) {
    p.fullcar.m_s_kg *= f;
    p.fullcar.i_xx_kg_m2 *= f;
    p.fullcar.i_yy_kg_m2 *= f;
}

fn scale_precharge(p: &mut PlantParams, f: f64) {
    p.accumulator_b.precharge_pa *= f;
    p.accumulator_a.precharge_pa *= f;
}

#[test]
fn the_full_cars_per_corner_lqg_is_robust_to_mass_and_precharge() {
    let nominal = params();
    let cfg = config();
    let g = cfg.lqg.clone().unwrap();
    let o = options_of(&g);
    // The premise of a per-corner design: each corner of the nominal car is
    // the quarter car the gains were designed on (config/plant.toml).
    for i in 0..4 {
        let q = corner_quarter_car(&nominal, i);
        assert_eq!(
            (q.vehicle.m_s_kg, q.vehicle.m_u_kg),
            (nominal.vehicle.m_s_kg, nominal.vehicle.m_u_kg),
            "corner {i}: not the design's quarter car"
        );
    }
    let s = class_c();
    let mut plants = vec![("nominal", nominal)];
    for (name, perturb) in CASES {
        let mut p = nominal;
        perturb(&mut p);
        p.validate(name).unwrap();
        plants.push((name, p));
    }
    // The ten full-car runs side by side.
    let rides: Vec<Ride> = std::thread::scope(|sc| {
        let handles: Vec<_> = plants
            .iter()
            .map(|(_, p)| sc.spawn(|| ride(&s, p, &cfg)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let gain = |r: &Ride| 1.0 - r.wk_lqg / r.wk_passive;
    let gain0 = gain(&rides[0]);
    assert!(gain0 > 0.1, "nominal seat-Wk reduction {gain0}");
    let mut failures = Vec::new();
    for ((name, p), r) in plants.iter().zip(&rides) {
        // The per-corner linear closed loop of this plant and the nominal gains.
        let radius = (0..4)
            .map(|i| {
                let (_, radius) = lqg::evaluate_on(&corner_quarter_car(p, i), &o, &g).unwrap();
                radius
            })
            .fold(f64::NEG_INFINITY, f64::max);
        let kept = gain(r) / gain0;
        let kept_abs = (r.wk_passive - r.wk_lqg) / (rides[0].wk_passive - rides[0].wk_lqg);
        eprintln!(
            "{name}: per-corner linear radius {radius:.6}; seat Wk {:.4} against passive {:.4} m/s² \
             ({:+.1} %), reduction kept {:.0} % (in m/s²: {:.0} %); DTL max {:.4} against {:.4} \
             ({:+.1} %); peak stroke {:.1} mm, margin to the stops {:.1} mm",
            r.wk_lqg,
            r.wk_passive,
            -100.0 * gain(r),
            100.0 * kept,
            100.0 * kept_abs,
            r.dtl_lqg,
            r.dtl_passive,
            100.0 * (r.dtl_lqg / r.dtl_passive - 1.0),
            1e3 * r.stroke_peak_m,
            1e3 * r.margin_m
        );
        if radius.is_nan() || radius >= 1.0 {
            failures.push(format!("{name}: linear closed loop radius {radius}"));
        }
        if !(r.wk_lqg.is_finite() && r.dtl_lqg.is_finite() && r.margin_m > 0.0) {
            failures.push(format!(
                "{name}: not stable off the stops: seat Wk {}, DTL {}, stroke margin {} m",
                r.wk_lqg, r.dtl_lqg, r.margin_m
            ));
        }
        if kept.is_nan() || kept < 0.5 {
            failures.push(format!(
                "{name}: seat Wk {:.4} against passive {:.4}: {:.0} % of the nominal reduction (at least 50 %)",
                r.wk_lqg,
                r.wk_passive,
                100.0 * kept
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The rms of the spool's fast part at corner `i` over `[from_s, to_s)`:
/// the spool minus its centred 21-period mean, which a limit cycle at the
/// valve's rate limit (tens of Hz) fills and the manoeuvre's slow command
/// does not.
fn spool_chatter_rms(r: &FullRunResult, i: usize, from_s: f64, to_s: f64) -> f64 {
    const HALF: usize = 10;
    let x: Vec<f64> = r
        .records
        .iter()
        .map(|k| k.truth.corner[i].spool_x)
        .collect();
    let mut sum2 = 0.0;
    let mut n = 0usize;
    for (j, rec) in r.records.iter().enumerate().skip(HALF) {
        if j + HALF >= x.len() || rec.t_s < from_s || rec.t_s >= to_s {
            continue;
        }
        let mean = x[j - HALF..=j + HALF].iter().sum::<f64>() / (2 * HALF + 1) as f64;
        sum2 += (x[j] - mean).powi(2);
        n += 1;
    }
    (sum2 / n.max(1) as f64).sqrt()
}

#[test]
fn the_step_steers_hold_has_no_spool_limit_cycle_and_the_body_stays_level() {
    // The design of r_spool_step = 0 fell into a limit cycle at the spool
    // rate limit in this hold (about 70 Hz, a fast part of 0.38 rms); the
    // shipped design weighs the command's change, and the ride term's
    // previous-command feedback takes its own share of the spool only.
    let s = Scenario::load(&repo().join("config/scenarios/step-steer.toml")).unwrap();
    let p = params();
    let cfg = config();
    let active = full_run(&s, &p, &cfg, Variant::Active);
    let passive = full_run(&s, &p, &cfg, Variant::Passive);
    // The hold: from 0.5 s after the step's rise to its end (0.65 to 3.65 s).
    let (from_s, to_s) = (1.15, 3.65);
    for i in 0..4 {
        let rms = spool_chatter_rms(&active, i, from_s, to_s);
        eprintln!("corner {i}: spool's fast part in the hold {rms:.4} rms");
        assert!(
            rms < 0.1,
            "corner {i}: spool's fast part {rms:.3} rms in the hold: a limit cycle"
        );
    }
    let peak = |r: &FullRunResult| {
        r.records
            .iter()
            .map(|k| k.truth.roll_rad.abs())
            .fold(0.0, f64::max)
            .to_degrees()
    };
    let (a, pa) = (peak(&active), peak(&passive));
    eprintln!("peak roll {a:.4}° against passive {pa:.3}°");
    assert!(a <= 0.05 * pa, "peak roll {a}° against passive {pa}°");
}
