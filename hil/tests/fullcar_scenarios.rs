//! Full-car scenarios: the shipped files load into the manoeuvres they
//! describe, bad files are errors that name the file and the line, and the
//! runs give the design note's hand figures (roll gradient, pitch in braking,
//! the lever rule of a boot payload) and no roll on a symmetric road.
use hps::config::Config;
use hps_hil::fullsim::{self, FullRunResult, FullSimError, VehicleMetrics};
use hps_hil::model::PlantParams;
use hps_hil::road::RoadSpec;
use hps_hil::scenario::{Car, Scenario, ScenarioError, Variant};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scenario(name: &str) -> Scenario {
    Scenario::load(&repo().join("config/scenarios").join(name)).unwrap()
}

/// Load `text` as a scenario file named after `test`; the error as a string.
fn load_err(test: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("hps-fullcar-scen-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    std::fs::write(&path, text).unwrap();
    let e = Scenario::load(&path).unwrap_err();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(matches!(
        e,
        ScenarioError::Parse { .. } | ScenarioError::Invalid { .. }
    ));
    e.to_string()
}

const HEAD: &str =
    "name = \"x\"\ncar = \"full\"\nduration_s = 5.0\nspeed_m_s = 10.0\n[road]\nkind = \"flat\"\n";

#[test]
fn shipped_full_car_scenarios_load_with_their_manoeuvres() {
    let g = |s: &Scenario, t: f64| (s.manoeuvre.a_y_g(t), s.manoeuvre.a_x_g(t));
    let ramp = scenario("ramp-steer.toml");
    assert_eq!(ramp.car, Car::Full);
    assert_eq!(
        ramp.variants,
        [Variant::Passive, Variant::HydroNeutral, Variant::Active]
    );
    assert_eq!(g(&ramp, 0.5), (0.0, 0.0));
    assert!((g(&ramp, 3.5).0 - 0.3).abs() < 1e-12);
    assert_eq!(g(&ramp, 8.0).0, 0.6);
    let ay = ramp.manoeuvre.a_y.as_ref().unwrap();
    assert_eq!(ay.hold_end_s(), Some(8.5));
    assert!(ay.quasi_steady_at(3.0));

    let step = scenario("step-steer.toml");
    assert!((g(&step, 0.575).0 - 0.2).abs() < 1e-12);
    assert_eq!(g(&step, 3.0).0, 0.4);
    assert!(!step.manoeuvre.a_y.as_ref().unwrap().has_quasi_steady());

    let brake = scenario("braking.toml");
    assert_eq!(g(&brake, 2.0), (0.0, -0.8));
    assert!((g(&brake, 2.95).1 + 0.4).abs() < 1e-12);
    assert_eq!(g(&brake, 4.0).1, 0.0);

    let dlc = scenario("double-lane-change.toml");
    assert!((g(&dlc, 0.5 + 0.625).0 - 0.5).abs() < 1e-12);
    assert!((g(&dlc, 0.5 + 1.875).0 + 0.5).abs() < 1e-12);
    assert!(g(&dlc, 3.5).0.abs() < 1e-12);
    assert!((g(&dlc, 4.0 + 0.625).0 + 0.5).abs() < 1e-12);
    assert!((dlc.speed_m_s * 3.6 - 80.0).abs() < 0.01);

    let boot = scenario("boot-payload.toml");
    assert_eq!(boot.payload_xy_m(), (-1.65, 0.0));
    assert_eq!(boot.load_n(1.9, 9.81), 0.0);
    assert!((boot.load_n(2.0, 9.81) - 150.0 * 9.81).abs() < 1e-9);

    let iso = scenario("iso8608-c-20ms-two-track.toml");
    assert_eq!(iso.road.kind(), "iso8608-two-track");
    // The quarter-car files are still quarter-car scenarios.
    for name in ["paper.toml", "payload-step.toml", "iso8608-c-20ms.toml"] {
        let s = scenario(name);
        assert_eq!(s.car, Car::Quarter, "{name}");
        assert!(s.manoeuvre.a_y.is_none() && s.manoeuvre.a_x.is_none());
    }
}

#[test]
fn quarter_car_scenarios_keep_their_defaults_and_report_form() {
    let dir = std::env::temp_dir().join(format!("hps-fullcar-scen-{}-q", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("q.toml");
    std::fs::write(
        &path,
        "name = \"q\"\nduration_s = 1.0\n[road]\nkind = \"flat\"\n",
    )
    .unwrap();
    let s = Scenario::load(&path).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(
        s.variants,
        [Variant::Passive, Variant::HydroNeutral, Variant::HydroPid]
    );
    // What a report shows of a quarter-car scenario: no car, no manoeuvre.
    let v = serde_json::to_value(&s).unwrap();
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "description",
            "duration_s",
            "initial",
            "name",
            "payload",
            "road",
            "speed_m_s",
            "variants"
        ]
    );
}

#[test]
fn bad_full_car_scenarios_name_the_file_and_line() {
    let quarter = "name = \"x\"\nduration_s = 5.0\nspeed_m_s = 10.0\n[road]\nkind = \"flat\"\n";
    // (case, file, what the error must say)
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        // A value out of range inside a shape: the shape's line.
        (
            "level",
            format!("{HEAD}[manoeuvre.a_y]\nsegments = [\n  {{ shape = \"ramp\", to_g = 0.5, duration_s = 2.0 }},\n  {{ shape = \"ramp\", to_g = 3.0, duration_s = 2.0 }},\n]\n"),
            vec!["bad.toml:10:", "manoeuvre.a_y: to_g = 3 is not allowed"],
        ),
        // An unknown shape, an unknown key of a shape.
        (
            "shape",
            format!("{HEAD}[manoeuvre.a_y]\nsegments = [{{ shape = \"jump\", to_g = 0.5 }}]\n"),
            vec!["bad.toml:8:", "jump"],
        ),
        (
            "key",
            format!("{HEAD}[manoeuvre.a_x]\nsegments = [{{ shape = \"hold\", duration_s = 1.0, to_g = 1.0 }}]\n"),
            vec!["bad.toml:8:", "to_g"],
        ),
        // Breakpoints going back in time.
        (
            "points",
            format!("{HEAD}[manoeuvre.a_x]\npoints = [\n  [0.0, 0.0],\n  [1.0, -0.5],\n  [0.5, 0.0],\n]\n"),
            vec!["bad.toml:11:", "strictly increasing"],
        ),
        // An unknown axis, an unknown key of the manoeuvre.
        (
            "axis",
            format!("{HEAD}[manoeuvre.a_z]\npoints = [[0.0, 0.0], [1.0, 0.1]]\n"),
            vec!["bad.toml:7:", "a_z"],
        ),
        (
            "unknown",
            format!("{HEAD}[manoeuvre]\nyaw = 1.0\n"),
            vec!["bad.toml:8:", "yaw"],
        ),
        // A manoeuvre on the quarter car.
        (
            "quarter",
            format!("{quarter}[manoeuvre.a_y]\npoints = [[0.0, 0.0], [1.0, 0.1]]\n"),
            vec!["bad.toml:6:", "car = \"full\""],
        ),
        // A quarter-car controller on the full car, the full car's on the quarter car.
        (
            "variant",
            format!("variants = [\"passive\", \"hydro-pid\"]\n{HEAD}"),
            vec!["bad.toml:1:", "`hydro-pid`"],
        ),
        (
            "active-quarter",
            format!("variants = [\"active\"]\n{quarter}"),
            vec!["bad.toml:1:", "`active`"],
        ),
        // A payload position on the quarter car; a payload off the car.
        (
            "payload-quarter",
            format!("{quarter}[payload]\nmass_kg = 10.0\nstart_s = 1.0\nx_m = 1.0\n"),
            vec!["bad.toml:6:", "payload.x_m"],
        ),
        (
            "payload-far",
            format!("{HEAD}[payload]\nmass_kg = 10.0\nstart_s = 1.0\nx_m = 9.0\n"),
            vec!["payload.x_m = 9"],
        ),
        // An unknown car; a body offset on the full car.
        (
            "car",
            "name = \"x\"\ncar = \"half\"\nduration_s = 5.0\n[road]\nkind = \"flat\"\n".into(),
            vec!["bad.toml:2:", "half"],
        ),
        (
            "offset",
            format!("{HEAD}[initial]\nbody_offset_m = 0.01\n"),
            vec!["bad.toml:7:", "body_offset_m"],
        ),
    ];
    for (case, text, needles) in &cases {
        let e = load_err(case, text);
        eprintln!("{case}: {e}");
        for n in needles {
            assert!(e.contains(n), "{case}: {e:?} lacks {n:?}");
        }
    }
}

// ------------------------------------------------------------- runs ----

fn params() -> PlantParams {
    PlantParams::load(&repo().join("config/plant.toml")).unwrap()
}

fn controller() -> Config {
    Config::load(&repo().join("config/hpsd.toml")).unwrap()
}

fn run(s: &Scenario, variant: Variant) -> FullRunResult {
    let p = params();
    let f = &p.fullcar;
    let road = s
        .two_track_road(p.tyre.radius_m, f.track_front_m, f.a_m + f.b_m)
        .unwrap();
    fullsim::run(s, &road, &p, &controller(), variant).unwrap()
}

#[test]
fn ramp_steer_roll_gradients_match_the_hand_figures() {
    let s = scenario("ramp-steer.toml");
    // The design note: passive 4.07 °/g body to ground, 3.26 in the suspension;
    // valves neutral 4.35 (3.54).
    for (variant, body, susp) in [
        (Variant::Passive, 4.07, 3.26),
        (Variant::HydroNeutral, 4.35, 3.54),
    ] {
        let m = run(&s, variant).metrics;
        let (gb, gs) = (
            m.roll_gradient_deg_per_g.unwrap(),
            m.roll_gradient_suspension_deg_per_g.unwrap(),
        );
        eprintln!("{variant:?}: roll gradient {gb:.3} °/g body to ground, {gs:.3} °/g suspension; steady {:?}°", m.roll_steady_deg);
        assert!((gb / body - 1.0).abs() < 0.10, "{variant:?}: {gb}");
        assert!((gs / susp - 1.0).abs() < 0.10, "{variant:?}: {gs}");
        // At the end of the hold (0.6 g) the roll is the gradient's.
        let steady = m.roll_steady_deg.unwrap();
        assert!(
            (steady / (0.6 * gb) - 1.0).abs() < 0.03,
            "{variant:?}: {steady}"
        );
        assert!(m.pitch_steady_deg.is_none() && m.pitch_peak_deg < 0.01);
    }
}

#[test]
fn braking_pitch_matches_the_hand_figures() {
    let s = scenario("braking.toml");
    let r = run(&s, Variant::Passive);
    let m = &r.metrics;
    let (body, susp) = (
        m.pitch_steady_deg.unwrap(),
        m.pitch_steady_suspension_deg.unwrap(),
    );
    eprintln!("passive at -0.8 g: pitch {body:.3}° body to ground, {susp:.3}° in the suspension, peak {:.3}°", m.pitch_peak_deg);
    // The design note: 2.76° body to ground, 2.54° in the suspension, nose down.
    assert!((body / 2.76 - 1.0).abs() < 0.10, "{body}");
    assert!((susp / 2.54 - 1.0).abs() < 0.10, "{susp}");
    assert!(m.roll_peak_deg == 0.0 && m.warp_peak_m == 0.0, "{m:?}");
    // Released: the pitch comes back.
    let end = r.records.last().unwrap().truth.pitch_rad.to_degrees();
    assert!(end.abs() < 0.1 * body, "{end}");
}

#[test]
fn a_symmetric_road_on_a_symmetric_car_does_not_roll() {
    // The paper's obstacles on both tracks, braking over them.
    let mut s = scenario("braking.toml");
    s.road = RoadSpec::paper();
    s.speed_m_s = 10.0;
    s.duration_s = 6.0;
    for variant in [Variant::Passive, Variant::HydroNeutral] {
        let r = run(&s, variant);
        let lr = r
            .records
            .iter()
            .map(|x| {
                let c = &x.truth.corner;
                (c[0].stroke_m - c[1].stroke_m)
                    .abs()
                    .max((c[2].stroke_m - c[3].stroke_m).abs())
            })
            .fold(0.0, f64::max);
        let m = &r.metrics;
        eprintln!("{variant:?}: peak roll {:.3e}°, |s_L − s_R| {lr:.3e} m, peak pitch {:.3}°, heave {:.1} mm", m.roll_peak_deg, m.pitch_peak_deg, m.heave_peak_m * 1e3);
        assert!(
            m.pitch_peak_deg > 1.0 && m.heave_peak_m > 0.01,
            "{variant:?}: the road must move the car"
        );
        assert!(
            m.roll_peak_deg < 1e-10 && m.roll_rate_peak_deg_s < 1e-9 && lr < 1e-12,
            "{variant:?}: {m:?}"
        );
    }
}

#[test]
fn a_boot_payload_sags_the_rear_by_the_lever_rule() {
    let s = scenario("boot-payload.toml");
    let p = params();
    let f = &p.fullcar;
    let (x, _) = s.payload_xy_m();
    let w = 150.0 * p.vehicle.g_m_s2;
    let l = f.a_m + f.b_m;
    // Per corner: the rear axle carries w·(a − x)/l, the front w·(b + x)/l.
    let rear = -0.5 * w * (f.a_m - x) / l / p.passive.k_s_n_m;
    let front = -0.5 * w * (f.b_m + x) / l / p.passive.k_s_n_m;
    let m = run(&s, Variant::Passive).metrics;
    for (c, expect) in m.corners.iter().zip([front, front, rear, rear]) {
        let h = c.ride_height_m.unwrap();
        eprintln!(
            "passive {}: ride height {:.2} mm (lever rule {:.2} mm), settled in {:?} s",
            c.corner,
            h * 1e3,
            expect * 1e3,
            c.settle_time_s
        );
        assert!(
            (h / expect - 1.0).abs() < 0.03,
            "{}: {h} vs {expect}",
            c.corner
        );
        let settle = c.settle_time_s.unwrap();
        assert!(settle > 0.0 && settle < 5.0, "{settle}");
    }
    assert!(m.pitch_steady_deg.unwrap() < 0.0, "nose up");
    let n = run(&s, Variant::HydroNeutral).metrics;
    assert!(
        n.corners[2].ride_height_m.unwrap() < 0.9 * rear,
        "valves neutral do not level"
    );
}

#[test]
fn only_full_car_variants_run_on_the_full_car() {
    let s = scenario("step-steer.toml");
    let p = params();
    let road = s.two_track_road(p.tyre.radius_m, 1.55, 2.7).unwrap();
    let e = fullsim::run(&s, &road, &p, &controller(), Variant::HydroPid).unwrap_err();
    assert!(matches!(e, FullSimError::Variant("hydro-pid")), "{e}");
    let q = scenario("paper.toml");
    let e = fullsim::run(&q, &road, &p, &controller(), Variant::Passive).unwrap_err();
    assert!(e.to_string().contains("not a full-car scenario"), "{e}");
}

#[test]
fn the_four_corner_core_runs_in_lockstep_on_the_fd_frames() {
    let s = scenario("step-steer.toml");
    let r = run(&s, Variant::Active);
    let b = r.stats;
    assert_eq!(b.steps as usize + 1, r.records.len());
    // One FD sensor frame a period, the vehicle's frame at 100 Hz, and the
    // core's valve frame answering each sample from the next period on.
    assert_eq!(b.sensor_frames, b.steps, "{b:?}");
    assert_eq!(r.vehicle_frames, b.steps / 10, "{b:?}");
    assert_eq!(b.commands_ok, b.steps, "{b:?}");
    assert_eq!(b.commands_applied, b.steps - 1, "{b:?}");
    assert_eq!(
        (
            b.commands_superseded,
            b.commands_rejected,
            b.command_timeouts
        ),
        (0, 0, 0),
        "{b:?}"
    );
    // The valves moved, and only in the active run.
    let moved = r
        .records
        .iter()
        .any(|x| x.truth.corner.iter().any(|c| c.spool_x.abs() > 0.05));
    assert!(moved, "the core never drove the valves");
    let n = run(&s, Variant::HydroNeutral);
    assert_eq!((n.stats.commands_ok, n.stats.commands_applied), (0, 0));
    assert!(n
        .records
        .iter()
        .all(|x| x.truth.corner.iter().all(|c| c.spool_x == 0.0)));
}

#[test]
fn the_active_car_meets_issue_9s_goals_on_the_manoeuvres() {
    // Issue 9's goals against the passive car, as the four-corner
    // controller's own tests state them, here through the FD frames.
    let ratio = |name: &str, f: &dyn Fn(&VehicleMetrics) -> f64| {
        let s = scenario(name);
        let (a, p) = (
            run(&s, Variant::Active).metrics,
            run(&s, Variant::Passive).metrics,
        );
        let r = f(&a).abs() / f(&p).abs();
        eprintln!(
            "{name}: active {:.4} vs passive {:.4}: {:.1} %",
            f(&a),
            f(&p),
            100.0 * r
        );
        r
    };
    let gradient = |m: &VehicleMetrics| m.roll_gradient_deg_per_g.unwrap();
    assert!(ratio("ramp-steer.toml", &gradient) <= 0.10);
    assert!(ratio("step-steer.toml", &|m| m.roll_peak_deg) <= 0.30);
    assert!(ratio("braking.toml", &|m| m.pitch_peak_deg) <= 0.10);
    assert!(ratio("double-lane-change.toml", &|m| m.roll_peak_deg) <= 0.20);
    // The boot payload: every corner back within 2 mm in 10 s, no warp.
    let m = run(&scenario("boot-payload.toml"), Variant::Active).metrics;
    for c in &m.corners {
        let (h, t) = (c.ride_height_m.unwrap(), c.settle_time_s.unwrap());
        eprintln!(
            "active {}: ride height {:.2} mm, settled in {t:.2} s",
            c.corner,
            h * 1e3
        );
        assert!(h.abs() <= 0.002 && t <= 10.0, "{}: {h} m, {t} s", c.corner);
    }
    assert!(m.warp_peak_m <= 0.001, "{}", m.warp_peak_m);
}
