//! The LQG design against the plant it is for: the shipped gains file is
//! what `hps-tune design` makes of `config/plant.toml` with the options it
//! records; the linear model's predicted figures agree with the nonlinear
//! lockstep simulation; the design holds on plants it was not designed for
//! (sprung mass ±20 %, gas precharge ±15 %): the linear closed loop stable,
//! the simulated car stable and keeping at least half the nominal Wk gain;
//! and the full car with the design at every corner rides better than the
//! passive car and still holds the roll. A gain schedule on the road's
//! roughness (`config/lqg-schedule.toml`) designs each regulator as the
//! plain design of its weights and rides the rough road with the grip
//! regulator.
use hps::config::Config;
use hps::control::lqg::LqgGains;
use hps_hil::lqg::{self, DesignOptions, ScheduleOptions};
use hps_hil::model::params::PlantParams;
use hps_hil::scenario::{Scenario, Variant};
use hps_hil::sim;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn params() -> PlantParams {
    PlantParams::load(&repo().join("config/plant.toml")).unwrap()
}

fn config() -> Config {
    Config::load(&repo().join("config/hpsd.toml")).unwrap()
}

fn shipped() -> LqgGains {
    LqgGains::load(&repo().join("config/lqg-quarter.toml")).unwrap()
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

#[test]
fn the_shipped_gains_are_the_design_of_the_shipped_plant() {
    let g = shipped();
    let p = params();
    let d = lqg::design(&p, &options_of(&g), g.dt_s, g.pressure_every).unwrap();
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-300);
    // Same plant, same options, same numbers (to the file's printed digits).
    assert!(rel(d.gains.k_integral, g.k_integral) < 1e-9);
    for j in 0..19 {
        let (a, b) = (d.gains.k[(0, j)], g.k[(0, j)]);
        assert!(
            (a - b).abs() <= 1e-9 * b.abs().max(1e-6),
            "k[{j}]: designed {a}, shipped {b}: regenerate config/lqg-quarter.toml with hps-tune design"
        );
    }
    assert_eq!(d.gains.p_b_op_pa, g.p_b_op_pa);
    // The shipped file carries the gain schedule of config/lqg-schedule.toml:
    // each of its regulators is what the design makes of that file.
    let shipped_s = g
        .schedule
        .expect("config/lqg-quarter.toml has a [schedule]");
    let ds = lqg::design_scheduled(
        &p,
        &options_of(&g),
        Some(&schedule()),
        g.dt_s,
        g.pressure_every,
    )
    .unwrap()
    .gains
    .schedule
    .unwrap();
    assert_eq!(
        (
            shipped_s.len,
            shipped_s.nominal,
            shipped_s.wheel_accel_rms_m_s2
        ),
        (ds.len, ds.nominal, ds.wheel_accel_rms_m_s2)
    );
    assert_eq!(
        (shipped_s.attack_s, shipped_s.release_s),
        (ds.attack_s, ds.release_s)
    );
    for i in 0..ds.len {
        assert!(
            rel(ds.k_integral[i], shipped_s.k_integral[i]) < 1e-9,
            "point {i}"
        );
        for j in 0..19 {
            let (a, b) = (ds.k[i][(0, j)], shipped_s.k[i][(0, j)]);
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1e-6),
                "schedule point {i}, k[{j}]: designed {a}, shipped {b}: regenerate \
                 config/lqg-quarter.toml with hps-tune design --schedule config/lqg-schedule.toml"
            );
        }
    }
    // The lift-off reflex, with the plant's masses, off from the schedule's
    // first rough-road regulator up (a point above the nominal design's).
    let r = g.reflex.expect("config/lqg-quarter.toml has a [reflex]");
    let again = lqg::reflex(
        &p,
        &lqg::ReflexOptions {
            liftoff_load_share: r.liftoff_load_share,
            spool: r.spool,
            max_wheel_accel_rms_m_s2: r.max_wheel_accel_rms_m_s2,
            overload_load_share: r.overload_load_share,
            overload_spool_min: r.overload_spool_min,
            overload_max_wheel_accel_rms_m_s2: r.overload_max_wheel_accel_rms_m_s2,
            rebound_stop_stroke_m: r.rebound_stop_stroke_m,
            rebound_stop_spool_max: r.rebound_stop_spool_max,
            peak_body_accel_m_s2: r.peak_body_accel_m_s2,
            peak_spool: r.peak_spool,
        },
    )
    .unwrap();
    assert_eq!(r, again);
    let points = &shipped_s.wheel_accel_rms_m_s2[..shipped_s.len];
    assert!(
        points.contains(&r.max_wheel_accel_rms_m_s2),
        "reflex max rms {} is none of the schedule's points {points:?}",
        r.max_wheel_accel_rms_m_s2
    );
    assert!(r.max_wheel_accel_rms_m_s2 > points[shipped_s.nominal]);
}

/// The paper road's metrics of hydro-neutral and hydro-lqg with `cfg`.
fn paper_road(cfg: &Config) -> (hps_hil::metrics::RideMetrics, hps_hil::metrics::RideMetrics) {
    let s = Scenario::load(&repo().join("config/scenarios/paper.toml")).unwrap();
    let p = params();
    (
        run(&s, &p, cfg, Variant::HydroNeutral),
        run(&s, &p, cfg, Variant::HydroLqg),
    )
}

#[test]
fn with_the_reflex_the_paper_road_rides_better_than_hydro_neutral_on_all_three() {
    let cfg = config();
    let (hn, lqg) = paper_road(&cfg);
    for (name, a, b) in [
        ("Wk", lqg.wk_rms_m_s2, hn.wk_rms_m_s2),
        ("peak z_s", lqg.peak_body_disp_m, hn.peak_body_disp_m),
        ("DTL", lqg.dtl_rms, hn.dtl_rms),
    ] {
        assert!(a < b, "{name}: LQG {a:.5}, hydro-neutral {b:.5}");
    }
    // Without it (the same file, its [reflex] taken out) the tyre lands
    // on the regulator's push: DTL above hydro-neutral's.
    let mut g = shipped();
    g.reflex = None;
    let (_, without) = paper_road(&config_with(g));
    assert!(without.dtl_rms > hn.dtl_rms, "{without:?}");
    assert!(lqg.dtl_rms < without.dtl_rms);
}

/// The runs of `cfg`'s LQG and of the passive car on the class D scenario
/// `name` (`iso8608-d-10ms`, …) over seeds 2 to 25 (the shipped scenario
/// and 23 more): `hps-sim roads config/scenarios/NAME.toml --seeds 2-25`.
fn class_d_roads(name: &str, cfg: &Config) -> Vec<hps_hil::roads::SeedRun> {
    let s = Scenario::load(&repo().join(format!("config/scenarios/{name}.toml"))).unwrap();
    let seeds: hps_hil::roads::SeedSet = "2-25".parse().unwrap();
    hps_hil::roads::run(
        &s,
        &seeds,
        &params(),
        cfg,
        &[Variant::Passive, Variant::HydroLqg],
    )
    .unwrap()
}

/// Total lift-off time of the LQG and of the passive car in `runs`.
fn liftoff_s(runs: &[hps_hil::roads::SeedRun]) -> (f64, f64) {
    let total = |v| -> f64 { runs.iter().map(|r| r.metrics(v).unwrap().liftoff_s).sum() };
    (total(Variant::HydroLqg), total(Variant::Passive))
}

/// Total lift-off time of `cfg`'s LQG and of the passive car on class D at
/// 10 m/s over seeds 2 to 25 (720 s).
fn class_d_10_liftoff_s(cfg: &Config) -> (f64, f64) {
    liftoff_s(&class_d_roads("iso8608-d-10ms", cfg))
}

#[test]
fn the_overload_floor_cuts_the_lift_off_on_the_class_d_roads_it_was_set_on() {
    // Seeds 2 to 25 are the roads the schedule and the floor were chosen
    // on (README "The overload floor"): this pins that choice. On 24 other
    // seeds (26 to 49) the same file is 0.96x the passive car's.
    let (lqg, passive) = class_d_10_liftoff_s(&config());
    assert!(
        lqg <= 1.1 * passive,
        "LQG {lqg:.3} s, passive {passive:.3} s"
    );
    // Without the floor (the same file, the floor taken out) the comfort
    // regulator softens the strut through the hard compressions before a
    // hop: a fifth longer off the road.
    let mut g = shipped();
    let r = g.reflex.as_mut().unwrap();
    assert!(
        r.overload_load_share.is_finite(),
        "the shipped reflex has a floor"
    );
    r.overload_load_share = f64::INFINITY;
    let (without, _) = class_d_10_liftoff_s(&config_with(g));
    assert!(
        without > 1.15 * passive,
        "without {without:.3} s, passive {passive:.3} s"
    );
}

#[test]
fn the_floor_on_every_road_and_the_guards_hold_class_d_at_30() {
    // The rough road where the hydropneumatic strut lifts off most (its
    // hydro-neutral car 1.43x the passive car's over these seeds): the
    // overload floor on every road keeps the tyre down, the rebound-stop
    // guard keeps the strut off its stop, the peak guard keeps the body's
    // peaks below the passive car's (README "The guards").
    let peak = |runs: &[hps_hil::roads::SeedRun], seed: u64| {
        let r = runs.iter().find(|r| r.seed == seed).unwrap();
        let m = |v| r.metrics(v).unwrap().peak_body_accel_m_s2;
        m(Variant::HydroLqg) / m(Variant::Passive)
    };
    let runs = class_d_roads("iso8608-d-30ms", &config());
    let (lqg, passive) = liftoff_s(&runs);
    assert!(
        lqg <= 1.1 * passive,
        "LQG {lqg:.3} s, passive {passive:.3} s"
    );
    for seed in 2..=25 {
        assert!(
            peak(&runs, seed) <= 1.1,
            "seed {seed}: peak {:.3}",
            peak(&runs, seed)
        );
    }
    // The floor on every road without the guards: the regulator, putting
    // the wheel back into a dip after a hop, drives the strut into its
    // rebound stop (the scenario's own road, seed 2).
    let mut g = shipped();
    let r = g.reflex.as_mut().unwrap();
    assert!(r.overload_max_wheel_accel_rms_m_s2.is_infinite());
    assert!(r.rebound_stop_stroke_m.is_finite() && r.peak_body_accel_m_s2.is_finite());
    r.rebound_stop_stroke_m = f64::INFINITY;
    r.peak_body_accel_m_s2 = f64::INFINITY;
    let bare = class_d_roads("iso8608-d-30ms", &config_with(g.clone()));
    assert!(peak(&bare, 2) > 1.5, "seed 2: peak {:.3}", peak(&bare, 2));
    // And the floor gated as the reflex (the file before the guards): the
    // tyre is off the road longer than the passive car's by more than 10 %.
    let r = g.reflex.as_mut().unwrap();
    r.overload_max_wheel_accel_rms_m_s2 = r.max_wheel_accel_rms_m_s2;
    let (gated, _) = liftoff_s(&class_d_roads("iso8608-d-30ms", &config_with(g)));
    assert!(
        gated > 1.1 * passive,
        "gated {gated:.3} s, passive {passive:.3} s"
    );
}

fn class_c() -> Scenario {
    Scenario::load(&repo().join("config/scenarios/iso8608-c-20ms.toml")).unwrap()
}

fn run(s: &Scenario, p: &PlantParams, cfg: &Config, v: Variant) -> hps_hil::metrics::RideMetrics {
    let road = s.road(p.tyre.radius_m).unwrap();
    sim::run(s, &road, p, cfg, v).unwrap().metrics
}

#[test]
fn the_linear_prediction_agrees_with_the_nonlinear_simulation() {
    let cfg = config();
    let g = cfg.lqg.clone().unwrap();
    let m = run(&class_c(), &params(), &cfg, Variant::HydroLqg);
    for (name, predicted, simulated) in [
        ("Wk rms", g.design["predicted_wk_rms_m_s2"], m.wk_rms_m_s2),
        ("DTL rms", g.design["predicted_dtl_rms"], m.dtl_rms),
        (
            "stroke rms",
            g.design["predicted_stroke_rms_m"],
            m.stroke_rms_m,
        ),
    ] {
        let d = (predicted / simulated - 1.0).abs();
        assert!(
            d < 0.05,
            "{name}: linear {predicted:.4}, simulated {simulated:.4} ({:.1} % apart)",
            100.0 * d
        );
    }
}

#[test]
fn the_design_is_robust_to_mass_and_precharge() {
    let nominal = params();
    let cfg = config();
    let g = shipped();
    let o = options_of(&g);
    let s = class_c();
    let wk = |p: &PlantParams, v| run(&s, p, &cfg, v);
    let passive0 = wk(&nominal, Variant::Passive).wk_rms_m_s2;
    let lqg0 = wk(&nominal, Variant::HydroLqg).wk_rms_m_s2;
    // The gain is the Wk reduction against the passive car on the same
    // plant, relative (as every reduction the project reports).
    let gain0 = 1.0 - lqg0 / passive0;
    assert!(gain0 > 0.1, "nominal gain {gain0}");
    type Perturb = fn(&mut PlantParams);
    let cases: [(&str, Perturb); 4] = [
        ("sprung mass -20 %", |p| p.vehicle.m_s_kg *= 0.8),
        ("sprung mass +20 %", |p| p.vehicle.m_s_kg *= 1.2),
        ("precharge -15 %", |p| {
            p.accumulator_b.precharge_pa *= 0.85;
            p.accumulator_a.precharge_pa *= 0.85;
        }),
        ("precharge +15 %", |p| {
            p.accumulator_b.precharge_pa *= 1.15;
            p.accumulator_a.precharge_pa *= 1.15;
        }),
    ];
    for (name, perturb) in cases {
        let mut p = nominal;
        perturb(&mut p);
        p.validate("perturbed").unwrap();
        // The linear closed loop of the perturbed plant and the nominal design.
        let (_, radius) = lqg::evaluate_on(&p, &o, &g).unwrap();
        assert!(radius < 1.0, "{name}: linear closed loop radius {radius}");
        // The nonlinear car: finite, off the stops, at least half the gain.
        let m = wk(&p, Variant::HydroLqg);
        let passive = wk(&p, Variant::Passive).wk_rms_m_s2;
        assert!(
            m.wk_rms_m_s2.is_finite() && m.stroke_margin_m > 0.0,
            "{name}: {m:?}"
        );
        let kept = (1.0 - m.wk_rms_m_s2 / passive) / gain0;
        let kept_abs = (passive - m.wk_rms_m_s2) / (passive0 - lqg0);
        assert!(
            kept >= 0.5,
            "{name}: Wk {:.4} against passive {passive:.4}: {:.0} % of the nominal reduction",
            m.wk_rms_m_s2,
            100.0 * kept
        );
        eprintln!(
            "{name}: radius {radius:.6}, Wk {:.4} (passive {passive:.4}), gain kept {:.0} % (in m/s²: {:.0} %)",
            m.wk_rms_m_s2,
            100.0 * kept,
            100.0 * kept_abs
        );
    }
}

fn full_run(s: &Scenario, cfg: &Config, v: Variant) -> hps_hil::fullsim::FullRunResult {
    let p = params();
    let f = &p.fullcar;
    let road = s
        .two_track_road(p.tyre.radius_m, f.track_front_m, f.a_m + f.b_m)
        .unwrap();
    hps_hil::fullsim::run(s, &road, &p, cfg, v).unwrap()
}

/// The full car with the design at every corner (`car.strategy = "lqg"`,
/// `config/hpsd-fullcar-lqg.toml`): on the two-track class C road it rides
/// at least 15 % better than the passive car (seat Wk) with each wheel's
/// DTL at most 10 % above, and in the step steer the modal levelling and
/// feed-forward still hold the roll (peak under 10 % of the passive car's).
#[test]
fn the_full_cars_lqg_rides_better_and_still_holds_the_roll() {
    let cfg = Config::load(&repo().join("config/hpsd-fullcar-lqg.toml")).unwrap();
    assert_eq!(cfg.lqg.as_ref().unwrap().pressure_every, 1);
    let mut c =
        Scenario::load(&repo().join("config/scenarios/iso8608-c-20ms-two-track.toml")).unwrap();
    c.duration_s = 15.0;
    let passive = full_run(&c, &cfg, Variant::Passive).metrics;
    let active = full_run(&c, &cfg, Variant::Active).metrics;
    assert!(
        active.wk_rms_seat_m_s2 < 0.85 * passive.wk_rms_seat_m_s2,
        "seat Wk {} against passive {}",
        active.wk_rms_seat_m_s2,
        passive.wk_rms_seat_m_s2
    );
    for (i, (a, p)) in active.corners.iter().zip(&passive.corners).enumerate() {
        assert!(
            a.dtl_rms <= 1.10 * p.dtl_rms,
            "corner {i}: DTL {} against {}",
            a.dtl_rms,
            p.dtl_rms
        );
    }
    let s = Scenario::load(&repo().join("config/scenarios/step-steer.toml")).unwrap();
    let passive = full_run(&s, &cfg, Variant::Passive).metrics;
    let active = full_run(&s, &cfg, Variant::Active).metrics;
    assert!(
        active.roll_peak_deg < 0.1 * passive.roll_peak_deg,
        "peak roll {} against passive {}",
        active.roll_peak_deg,
        passive.roll_peak_deg
    );
}

fn schedule() -> ScheduleOptions {
    let path = repo().join("config/lqg-schedule.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    ScheduleOptions::from_toml_str(&text, "config/lqg-schedule.toml").unwrap()
}

fn config_with(g: LqgGains) -> Config {
    let mut cfg = config();
    cfg.lqg = Some(std::sync::Arc::new(g));
    cfg
}

#[test]
fn a_scheduled_design_is_the_plain_design_of_each_points_weights() {
    let p = params();
    let o = options_of(&shipped());
    let so = schedule();
    let (dt, pe) = (0.001, p.bench.pressure_every as usize);
    let d = lqg::design_scheduled(&p, &o, Some(&so), dt, pe).unwrap();
    let s = d.gains.schedule.expect("a schedule");
    assert_eq!(s.len, so.point.len() + 1);
    // The filter and the nominal regulator are the plain design's.
    let plain = lqg::design(&p, &o, dt, pe).unwrap();
    assert_eq!(d.gains.l, plain.gains.l);
    assert_eq!(
        (d.gains.k, d.gains.k_integral),
        (plain.gains.k, plain.gains.k_integral)
    );
    assert_eq!(s.k[s.nominal], plain.gains.k);
    assert_eq!(
        s.wheel_accel_rms_m_s2[s.nominal],
        so.nominal_wheel_accel_rms_m_s2
    );
    // Each point is the plain design of the nominal options with its weights.
    for i in 0..so.point.len() {
        let oi = so.point_options(&o, i).unwrap();
        let pi = lqg::design(&p, &oi, dt, pe).unwrap();
        let j = (0..s.len)
            .find(|&j| s.wheel_accel_rms_m_s2[j] == so.point[i].wheel_accel_rms_m_s2)
            .unwrap();
        assert_eq!(s.k[j], pi.gains.k, "point {i}");
        assert_eq!(s.k_integral[j], pi.gains.k_integral, "point {i}");
        assert_eq!(d.gains.schedule_design[j], so.point[i].weights);
    }
    // Points ascend.
    assert!(s.wheel_accel_rms_m_s2[..s.len]
        .windows(2)
        .all(|w| w[0] < w[1]));
    // What hpsd reads back is what was designed (the file's text).
    let back = LqgGains::from_toml_str(&lqg::to_toml(&d.gains, ""), "t").unwrap();
    assert_eq!(back.schedule, d.gains.schedule);
    // A point may change regulator weights only.
    let e = ScheduleOptions::from_toml_str(
        "attack_s = 1.0\nrelease_s = 1.0\nnominal_wheel_accel_rms_m_s2 = 20.0\n\
         [[point]]\nwheel_accel_rms_m_s2 = 40.0\nroad_gd0_m3 = 1e-3\n",
        "s.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("s.toml: point[0]: `road_gd0_m3` is not a regulator weight"),
        "{e}"
    );
}

#[test]
fn the_schedule_rides_a_rough_road_with_its_grip_regulator() {
    let p = params();
    let o = options_of(&shipped());
    // The shipped configuration (its gains file has the schedule) against
    // the comfort design alone (the nominal regulator without the schedule).
    let sched = config();
    assert!(sched.lqg.as_ref().unwrap().schedule.is_some());
    let d = lqg::design(&p, &o, 0.001, p.bench.pressure_every as usize).unwrap();
    assert!(d.gains.schedule.is_none());
    let plain = config_with(d.gains);
    let load =
        |name: &str| Scenario::load(&repo().join(format!("config/scenarios/{name}.toml"))).unwrap();
    // Class D at 20 m/s: the wheel acceleration's rms (some 46 m/s²) lies
    // beyond the grip point; the tyre leaves the road less than with the
    // comfort design alone (measured: 0.66 s against 0.96 s;
    // the passive car 0.64 s).
    let d20 = load("iso8608-d-20ms");
    let (a, b) = (
        run(&d20, &p, &plain, Variant::HydroLqg),
        run(&d20, &p, &sched, Variant::HydroLqg),
    );
    assert!(
        b.liftoff_s < 0.8 * a.liftoff_s && b.dtl_rms < a.dtl_rms,
        "lift-off {:.3} s scheduled against {:.3} s, DTL {:.4} against {:.4}",
        b.liftoff_s,
        a.liftoff_s,
        b.dtl_rms,
        a.dtl_rms
    );
    // Class C at 20 m/s, around the nominal point: the comfort kept
    // within 2 % of the plain design's.
    let c = class_c();
    let (a, b) = (
        run(&c, &p, &plain, Variant::HydroLqg),
        run(&c, &p, &sched, Variant::HydroLqg),
    );
    assert!(
        b.wk_rms_m_s2 < 1.02 * a.wk_rms_m_s2,
        "class C Wk {:.4} scheduled against {:.4}",
        b.wk_rms_m_s2,
        a.wk_rms_m_s2
    );
}

/// Share of periods in which the applied spool command moved at (97 % of)
/// the supervisor's rate limit.
fn at_rate_limit(records: &[hps_hil::bench::Record], cfg: &Config) -> f64 {
    let step = 0.97 * cfg.core.supervisor.spool_rate_limit_per_s * cfg.core.period_s;
    let n = records
        .windows(2)
        .filter(|w| (w[1].truth.spool_u - w[0].truth.spool_u).abs() >= step)
        .count();
    n as f64 / (records.len() - 1) as f64
}

#[test]
fn a_weight_on_the_commands_step_keeps_it_inside_the_rate_limit() {
    let p = params();
    let g = shipped();
    let mut o = options_of(&g);
    o.set("r_spool_step", 0.1).unwrap();
    let d = lqg::design(&p, &o, g.dt_s, g.pressure_every).unwrap();
    assert!(
        d.gains.k_previous < 0.0 && d.gains.k_previous > -1.0,
        "{}",
        d.gains.k_previous
    );
    let back = LqgGains::from_toml_str(&lqg::to_toml(&d.gains, ""), "t").unwrap();
    assert_eq!(back.k_previous, d.gains.k_previous);
    let weighted = config_with(d.gains);
    let plain = config();
    let paper = Scenario::load(&repo().join("config/scenarios/paper.toml")).unwrap();
    let road = paper.road(p.tyre.radius_m).unwrap();
    let share = |cfg: &Config| {
        let r = sim::run(&paper, &road, &p, cfg, Variant::HydroLqg).unwrap();
        (at_rate_limit(&r.records, cfg), r.metrics)
    };
    let (plain_share, plain_m) = share(&plain);
    let (weighted_share, weighted_m) = share(&weighted);
    // Measured: 32.8 % of the periods at the limit without the weight,
    // 0.9 % with it; the ride about the same.
    assert!(plain_share > 0.2, "{plain_share}");
    assert!(weighted_share < 0.03, "{weighted_share}");
    assert!(
        weighted_m.wk_rms_m_s2 < 1.02 * plain_m.wk_rms_m_s2,
        "Wk {} against {}",
        weighted_m.wk_rms_m_s2,
        plain_m.wk_rms_m_s2
    );
    // The payload is still levelled (the load feed-forward with the
    // previous command fed back).
    let step = Scenario::load(&repo().join("config/scenarios/payload-step.toml")).unwrap();
    let m = run(&step, &p, &weighted, Variant::HydroLqg);
    assert!(m.levelling_error_m.abs() < 5e-4, "{}", m.levelling_error_m);
    let settle = m.settling_time_s.expect("levelled");
    assert!(settle < 10.0, "{settle}");
}
