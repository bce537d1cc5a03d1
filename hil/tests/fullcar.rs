//! Tests of the full car against the hand figures of its design note (roll
//! gradient, pitch under braking, static corner loads), against the quarter
//! car (the one-corner case), against a tight-tolerance reference solve, and
//! for the invariants (oil per strut, zero roll on a symmetric road).
use hps_hil::model::{
    FullCar, FullInputs, FullPlant, FullTruth, HydroCar, Inputs, PassiveCar, PassiveFullCar, Plant,
    PlantParams, ReferenceFullCar,
};

const DT: f64 = 1e-3;
const G: f64 = 9.81;

/// model.md's sine bump, 0.05 m × 1 m at 10 m/s from `t0_s`: `(z, ż)`.
fn sine_bump(t_s: f64, t0_s: f64) -> (f64, f64) {
    let (h, l, v) = (0.05, 1.0, 10.0);
    let x = v * (t_s - t0_s);
    if (0.0..l).contains(&x) {
        let w = 2.0 * std::f64::consts::PI / l;
        (
            h / 2.0 * (1.0 - (w * x).cos()),
            h / 2.0 * w * v * (w * x).sin(),
        )
    } else {
        (0.0, 0.0)
    }
}

fn run(
    car: &mut dyn FullPlant,
    steps: usize,
    inputs: impl Fn(usize) -> FullInputs,
) -> Vec<FullTruth> {
    (0..steps)
        .map(|k| {
            car.step(DT, &inputs(k));
            car.truth()
        })
        .collect()
}

/// Roll of each axle, rad (left wheel up +): `(z_uL − z_uR)/t`.
fn axle_rolls(t: &FullTruth, p: &PlantParams) -> (f64, f64) {
    let c = &t.corner;
    (
        (c[0].z_u_m - c[1].z_u_m) / p.fullcar.track_front_m,
        (c[2].z_u_m - c[3].z_u_m) / p.fullcar.track_rear_m,
    )
}

/// The quasi-steady ramp of the design note (a_y 0 → 0.6 g over 6 s, hold
/// 2 s): roll gradients body to ground and in the suspension, °/g, fitted by
/// least squares between 0.1 and 0.5 g.
fn roll_gradient(car: &mut dyn FullPlant, p: &PlantParams) -> (f64, f64) {
    let ay = |k: usize| 0.6 * G * (k as f64 * DT / 6.0).min(1.0);
    let tr = run(car, 8000, |k| FullInputs {
        a_y_m_s2: ay(k),
        ..Default::default()
    });
    let fit = |f: &dyn Fn(&FullTruth) -> f64| {
        let (mut n, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (k, t) in tr.iter().enumerate() {
            let x = ay(k + 1) / G;
            if (0.1..=0.5).contains(&x) {
                let y = f(t).to_degrees();
                n += 1.0;
                sx += x;
                sy += y;
                sxx += x * x;
                sxy += x * y;
            }
        }
        (n * sxy - sx * sy) / (n * sxx - sx * sx)
    };
    let body = fit(&|t| t.roll_rad);
    let susp = fit(&|t| {
        let (f, r) = axle_rolls(t, p);
        t.roll_rad - 0.5 * (f + r)
    });
    (body, susp)
}

#[test]
fn passive_roll_gradient_matches_the_hand_figure() {
    let p = PlantParams::default();
    let (body, susp) = roll_gradient(&mut PassiveFullCar::new(&p).unwrap(), &p);
    eprintln!(
        "passive roll gradient: {body:.3} °/g body to ground, {susp:.3} °/g in the suspension"
    );
    // fullcar.md: 4.07 °/g body to ground, 3.26 °/g in the suspension.
    assert!((body / 4.07 - 1.0).abs() < 0.10, "{body}");
    assert!((susp / 3.26 - 1.0).abs() < 0.10, "{susp}");
    assert!(body > 0.0, "a left turn lifts the left side");
}

#[test]
fn valve_neutral_roll_gradient_matches_the_hand_figure() {
    let p = PlantParams::default();
    let (body, susp) = roll_gradient(&mut FullCar::new(&p).unwrap(), &p);
    eprintln!("valve-neutral roll gradient: {body:.3} °/g body to ground, {susp:.3} °/g in the suspension");
    // fullcar.md: 4.35 °/g body to ground (3.54 in the suspension).
    assert!((body / 4.35 - 1.0).abs() < 0.10, "{body}");
    assert!((susp / 3.54 - 1.0).abs() < 0.10, "{susp}");
}

#[test]
fn passive_pitch_under_braking_matches_the_hand_figure() {
    let p = PlantParams::default();
    let mut car = PassiveFullCar::new(&p).unwrap();
    // a_x 0 → −0.8 g in 0.3 s, hold 2 s.
    let tr = run(&mut car, 2300, |k| FullInputs {
        a_x_m_s2: -0.8 * G * (k as f64 * DT / 0.3).min(1.0),
        ..Default::default()
    });
    let t = tr.last().unwrap();
    let l = p.fullcar.a_m + p.fullcar.b_m;
    let c = &t.corner;
    let wheels = -(0.5 * (c[0].z_u_m + c[1].z_u_m) - 0.5 * (c[2].z_u_m + c[3].z_u_m)) / l;
    let body = t.pitch_rad.to_degrees();
    let susp = (t.pitch_rad - wheels).to_degrees();
    eprintln!("passive pitch at -0.8 g: {body:.3}° body to ground, {susp:.3}° in the suspension");
    // fullcar.md: 2.76° body to ground, 2.54° in the suspension, nose down.
    assert!((body / 2.76 - 1.0).abs() < 0.10, "{body}");
    assert!((susp / 2.54 - 1.0).abs() < 0.10, "{susp}");
    assert!(
        t.roll_rad.abs() < 1e-12,
        "braking must not roll: {}",
        t.roll_rad
    );
}

#[test]
fn the_pitch_centre_moves_load_from_the_springs_to_the_links() {
    // With the pitch centre raised to 0.2 m the links carry 0.2/0.55 of the
    // braking load transfer straight to the tyres: the suspension pitches
    // less, the tyres the same (the total transfer M·a_x·h/L is unchanged).
    // Hand figures from the springs (k_s·2·(a² + b²)) and tyres (k_t).
    let mut p = PlantParams::default();
    p.fullcar.h_pc_m = 0.2;
    let f = p.fullcar;
    let a_x = -0.8 * G;
    let l = f.a_m + f.b_m;
    let k_pitch = p.passive.k_s_n_m * 2.0 * (f.a_m * f.a_m + f.b_m * f.b_m);
    let susp = (f.m_s_kg * -a_x * (f.h_cg_m - f.h_pc_m) / k_pitch).to_degrees();
    let tyre_load = f.m_s_kg * -a_x * f.h_cg_m / l / 2.0;
    let wheels = (2.0 * tyre_load / p.tyre.k_t_n_m / l).to_degrees();
    let mut car = PassiveFullCar::new(&p).unwrap();
    let tr = run(&mut car, 2300, |k| FullInputs {
        a_x_m_s2: a_x * (k as f64 * DT / 0.3).min(1.0),
        ..Default::default()
    });
    let t = tr.last().unwrap();
    let c = &t.corner;
    let sim_wheels =
        (-(0.5 * (c[0].z_u_m + c[1].z_u_m) - 0.5 * (c[2].z_u_m + c[3].z_u_m)) / l).to_degrees();
    let sim_susp = t.pitch_rad.to_degrees() - sim_wheels;
    eprintln!(
        "h_pc 0.2 m: suspension pitch {sim_susp:.3}° (hand {susp:.3}°), wheels {sim_wheels:.3}° (hand {wheels:.3}°)"
    );
    assert!((sim_susp / susp - 1.0).abs() < 0.05, "{sim_susp} vs {susp}");
    assert!(
        (sim_wheels / wheels - 1.0).abs() < 0.05,
        "{sim_wheels} vs {wheels}"
    );
    // Front tyres loaded, rear unloaded.
    let st = f.m_s_kg * G / 4.0 + f.m_u_kg * G;
    assert!(c[0].tyre_force_n > st && c[2].tyre_force_n < st);
}

#[test]
fn static_equilibrium_of_all_four_corners_is_analytic() {
    // An asymmetric car, so front and rear corners carry different loads.
    let mut p = PlantParams::default();
    p.fullcar.a_m = 1.2;
    p.fullcar.b_m = 1.5;
    let f = p.fullcar;
    let w = f.m_s_kg * G;
    let front = w * f.b_m / (f.a_m + f.b_m) / 2.0;
    let rear = w * f.a_m / (f.a_m + f.b_m) / 2.0;
    let loads = [front, front, rear, rear];
    let (ab, aa) = (p.cylinder.area_b_m2, p.cylinder.area_a_m2);
    let p_a = p.cylinder.p_a_static_pa;

    let mut car = FullCar::new(&p).unwrap();
    let st = car.static_state().unwrap();
    for i in 0..4 {
        let p_b = (loads[i] + aa * p_a) / ab;
        assert!(
            (st[i].p_b_pa / p_b - 1.0).abs() < 1e-12,
            "corner {i}: {st:?}"
        );
        assert_eq!(st[i].p_a_pa, p_a);
    }
    let mut passive = PassiveFullCar::new(&p).unwrap();
    for (name, car) in [
        ("hydro", &mut car as &mut dyn FullPlant),
        ("passive", &mut passive as &mut dyn FullPlant),
    ] {
        let t0 = car.truth();
        let tr = run(car, 3000, |_| FullInputs::default());
        let mut worst = 0.0f64;
        for t in std::iter::once(&t0).chain(&tr) {
            for (i, c) in t.corner.iter().enumerate() {
                worst = worst.max(c.stroke_m.abs());
                let tyre = loads[i] + f.m_u_kg * G;
                assert!(
                    (c.tyre_force_n / tyre - 1.0).abs() < 1e-6,
                    "{name} corner {i}: tyre {} vs {tyre}",
                    c.tyre_force_n
                );
                if name == "hydro" {
                    let p_b = (loads[i] + aa * p_a) / ab;
                    assert!((c.p_b_pa / p_b - 1.0).abs() < 1e-6, "{name} {i}");
                }
            }
            assert!(
                t.roll_rad.abs() < 1e-9 && t.pitch_rad.abs() < 1e-9,
                "{name}: {t:?}"
            );
        }
        eprintln!("{name}: largest stroke over 3 s at rest {worst:.3e} m");
        assert!(
            worst < 1e-6,
            "{name} drifts {worst} m from the static state"
        );
        assert!(t0.heave_accel_m_s2.abs() < 1e-9, "{name}: {t0:?}");
    }
}

/// Left and right tracks the same, the rear the front's delayed by the
/// wheelbase at 10 m/s; equal spool commands left and right.
fn symmetric_inputs(k: usize) -> FullInputs {
    let t = k as f64 * DT;
    let (zf, zdf) = sine_bump(t, 0.5);
    let (zr, zdr) = sine_bump(t, 0.5 + 0.27);
    let (zf2, zdf2) = sine_bump(t, 1.5);
    let (zr2, zdr2) = sine_bump(t, 1.5 + 0.27);
    let uf = 0.3 * (5.0 * t).sin();
    let ur = -0.2 * (3.0 * t).sin();
    FullInputs {
        spool_cmd: [uf, uf, ur, ur],
        road_m: [zf + zf2, zf + zf2, zr + zr2, zr + zr2],
        road_rate_m_s: [zdf + zdf2, zdf + zdf2, zdr + zdr2, zdr + zdr2],
        a_x_m_s2: if (1.0..1.5).contains(&t) { -3.0 } else { 0.0 },
        ..Default::default()
    }
}

#[test]
fn a_symmetric_road_on_a_symmetric_car_does_not_roll() {
    let p = PlantParams::default();
    for (name, car) in [
        (
            "hydro",
            Box::new(FullCar::new(&p).unwrap()) as Box<dyn FullPlant>,
        ),
        ("passive", Box::new(PassiveFullCar::new(&p).unwrap())),
    ] {
        let mut car = car;
        let tr = run(car.as_mut(), 3000, symmetric_inputs);
        let roll = tr.iter().map(|t| t.roll_rad.abs()).fold(0.0, f64::max);
        let pitch = tr.iter().map(|t| t.pitch_rad.abs()).fold(0.0, f64::max);
        let lr = tr
            .iter()
            .map(|t| (t.corner[0].stroke_m - t.corner[1].stroke_m).abs())
            .fold(0.0, f64::max);
        eprintln!("{name}: symmetric road: peak |roll| {roll:.3e} rad, |s_FL - s_FR| {lr:.3e} m, peak |pitch| {pitch:.3e} rad");
        assert!(pitch > 1e-3, "{name}: the road must pitch the car: {pitch}");
        assert!(roll < 1e-12 && lr < 1e-12, "{name}: {roll} {lr}");
    }
}

#[test]
fn the_one_corner_case_is_the_quarter_car() {
    // Every corner carries the quarter car's 300 kg (defaults), so the full
    // car driven the same at all four corners is four quarter cars.
    let p = PlantParams::default();
    assert_eq!(p.fullcar.m_s_kg, 4.0 * p.vehicle.m_s_kg);
    assert_eq!(p.fullcar.m_u_kg, p.vehicle.m_u_kg);
    let inputs = |k: usize| {
        let t = k as f64 * DT;
        let (z, zd) = sine_bump(t, 0.5);
        Inputs {
            spool_cmd: 0.4 * (4.0 * t).sin(),
            road_m: z,
            road_rate_m_s: zd,
            load_n: if t > 2.0 { 4000.0 } else { 0.0 },
        }
    };
    let full_inputs = |k: usize| {
        let i = inputs(k);
        FullInputs {
            spool_cmd: [i.spool_cmd; 4],
            road_m: [i.road_m; 4],
            road_rate_m_s: [i.road_rate_m_s; 4],
            payload_n: 4.0 * i.load_n,
            ..Default::default()
        }
    };
    type Case = (&'static str, Box<dyn Plant>, Box<dyn FullPlant>);
    let cases: [Case; 2] = [
        (
            "hydro",
            Box::new(HydroCar::new(&p, 0.0).unwrap()),
            Box::new(FullCar::new(&p).unwrap()),
        ),
        (
            "passive",
            Box::new(PassiveCar::new(&p, 0.0).unwrap()),
            Box::new(PassiveFullCar::new(&p).unwrap()),
        ),
    ];
    for (name, mut quarter, mut full) in cases {
        let (mut es, mut ep, mut ea) = (0.0f64, 0.0f64, 0.0f64);
        for k in 0..3000 {
            quarter.step(DT, &inputs(k));
            full.step(DT, &full_inputs(k));
            let q = quarter.truth();
            let f = full.truth();
            for c in &f.corner {
                es = es.max((c.stroke_m - q.stroke_m).abs());
                ea = ea.max((c.a_s_m_s2 - q.a_s_m_s2).abs());
                if name == "hydro" {
                    ep = ep.max((c.p_b_pa - q.p_b_pa).abs());
                }
            }
            assert!((f.heave_m - q.z_s_m).abs() <= 1e-9 * q.z_s_m.abs().max(1e-3));
        }
        eprintln!("{name}: full car vs quarter car: |Δs| {es:.3e} m, |Δa_s| {ea:.3e} m/s², |Δp_B| {ep:.3e} Pa");
        // Round-off only (the sums over four corners round differently).
        assert!(
            es < 1e-11 && ea < 1e-8 && ep < 1e-4,
            "{name}: {es} {ea} {ep}"
        );
    }
}

#[test]
fn oil_changes_per_strut_only_by_its_valve_flow() {
    let p = PlantParams::default();
    let mut car = FullCar::new(&p).unwrap();
    let v0: Vec<f64> = (0..4).map(|i| car.oil_volume_m3(i)).collect();
    let mut worst = [0.0f64; 4];
    for k in 0..4000 {
        let t = k as f64 * DT;
        let mut i = FullInputs::default();
        for c in 0..4 {
            let (z, zd) = sine_bump(t, 0.5 + 0.3 * c as f64);
            i.road_m[c] = z;
            i.road_rate_m_s[c] = zd;
            i.spool_cmd[c] = [0.6, -0.5, 0.3, -0.8][c] * ((2.0 + c as f64) * t).sin();
        }
        i.a_y_m_s2 = if (2.0..3.0).contains(&t) { 5.0 } else { 0.0 };
        car.step(DT, &i);
        for c in 0..4 {
            let err = car.oil_volume_m3(c) - v0[c] - car.valve_volume_m3(c);
            worst[c] = worst[c].max(err.abs());
        }
    }
    for (c, w) in worst.iter().enumerate() {
        assert!(car.valve_volume_m3(c).abs() > 1e-6, "corner {c} valve idle");
        assert!(*w < 1e-9, "corner {c}: oil drifts by {w} m³");
    }
    eprintln!("oil bookkeeping per strut: worst {worst:?} m³");
}

#[test]
fn agrees_with_the_reference_on_bumps_and_a_step_steer() {
    let p = PlantParams::default();
    let inputs = |k: usize| {
        let t = k as f64 * DT;
        let (zl, zdl) = sine_bump(t, 0.3);
        let (zr, zdr) = sine_bump(t, 0.5);
        let (zl2, zdl2) = sine_bump(t, 0.57);
        let (zr2, zdr2) = sine_bump(t, 0.77);
        FullInputs {
            spool_cmd: [0.2, -0.3, 0.0, 0.1],
            road_m: [zl, zr, zl2, zr2],
            road_rate_m_s: [zdl, zdr, zdl2, zdr2],
            a_y_m_s2: 0.4 * G * ((t - 0.9) / 0.15).clamp(0.0, 1.0),
            ..Default::default()
        }
    };
    // The default sub-step (0.25 ms, 4 per 1 ms step), three per step, two.
    let hs = [2.5e-4, 1e-3 / 3.0, 5e-4];
    let mut cars: Vec<FullCar> = hs
        .iter()
        .map(|&h| {
            let mut c = FullCar::new(&p).unwrap();
            c.set_max_substep_s(h);
            c
        })
        .collect();
    let mut reference = ReferenceFullCar::new(&p, 1e-9).unwrap();
    // Per sub-step: max errors of z_s (m), s (m), p_B (Pa) over the corners, roll (rad).
    let mut errs = vec![[0.0f64; 4]; hs.len()];
    for k in 0..2000 {
        let i = inputs(k);
        reference.step(DT, &i);
        let b = reference.truth();
        for (car, e) in cars.iter_mut().zip(errs.iter_mut()) {
            car.step(DT, &i);
            let a = car.truth();
            e[3] = e[3].max((a.roll_rad - b.roll_rad).abs());
            for c in 0..4 {
                let (x, y) = (&a.corner[c], &b.corner[c]);
                e[0] = e[0].max((x.z_s_m - y.z_s_m).abs());
                e[1] = e[1].max((x.stroke_m - y.stroke_m).abs());
                e[2] = e[2].max((x.p_b_pa - y.p_b_pa).abs());
            }
        }
    }
    for (h, e) in hs.iter().zip(&errs) {
        eprintln!(
            "h {h:.3e} s: full car vs reference: z_s {:.3e} m, s {:.3e} m, p_B {:.3e} Pa, roll {:.3e} rad",
            e[0], e[1], e[2], e[3]
        );
    }
    // At the default sub-step: the quarter car's bounds on its bump
    // (hil/tests/model.rs), roll to 2e-5 rad.
    let e = errs[0];
    assert!(
        e[0] < 2e-5 && e[1] < 1.5e-4 && e[2] < 0.5e5 && e[3] < 2e-5,
        "{e:?}"
    );
    // Three sub-steps per 1 ms step (the faster setting the bench reports):
    // about twice those errors.
    let e = errs[1];
    assert!(
        e[0] < 5e-5 && e[1] < 2.5e-4 && e[2] < 0.8e5 && e[3] < 4e-5,
        "{e:?}"
    );
    // Second order: halving 0.5 ms to 0.25 ms cuts the stroke error 3-6×.
    let ratio = errs[2][1] / errs[0][1];
    assert!(ratio > 3.0 && ratio < 6.0, "order: ratio {ratio}");
}

#[test]
fn a_payload_sags_where_it_stands() {
    let p = PlantParams::default();
    let load = 100.0 * G;
    // At the centre of gravity: the passive car sags evenly, each strut by a
    // quarter of the load over k_s.
    let mut car = PassiveFullCar::new(&p).unwrap();
    let tr = run(&mut car, 5000, |_| FullInputs {
        payload_n: load,
        ..Default::default()
    });
    let t = tr.last().unwrap();
    let expect = load / 4.0 / p.passive.k_s_n_m;
    for c in &t.corner {
        assert!(
            (-c.stroke_m / expect - 1.0).abs() < 0.02,
            "{} vs {expect}",
            c.stroke_m
        );
    }
    assert!(t.roll_rad.abs() < 1e-12 && t.pitch_rad.abs() < 1e-12);
    // Ahead and left of it: the nose and the left side go down.
    for (name, mut car) in [
        (
            "passive",
            Box::new(PassiveFullCar::new(&p).unwrap()) as Box<dyn FullPlant>,
        ),
        ("hydro", Box::new(FullCar::new(&p).unwrap())),
    ] {
        let tr = run(car.as_mut(), 5000, |_| FullInputs {
            payload_n: load,
            payload_x_m: 0.8,
            payload_y_m: 0.4,
            ..Default::default()
        });
        let t = tr.last().unwrap();
        eprintln!(
            "{name}: 100 kg at (0.8, 0.4) m: roll {:.3}°, pitch {:.3}°, strokes {:?} mm",
            t.roll_rad.to_degrees(),
            t.pitch_rad.to_degrees(),
            t.corner.map(|c| (c.stroke_m * 1e4).round() / 10.0)
        );
        assert!(t.roll_rad < 0.0 && t.pitch_rad > 0.0, "{name}: {t:?}");
        assert!(t.corner[0].stroke_m < t.corner[3].stroke_m, "{name}");
    }
}

#[test]
fn fullcar_param_errors_name_the_key() {
    let err = PlantParams::from_toml_str("[fullcar]\nh_rc_m = 0.7\n", "t.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("fullcar.h_rc_m") && err.contains("h_cg_m"),
        "{err}"
    );
    let err = PlantParams::from_toml_str("[fullcar]\nwheelbase_m = 2.7\n", "t.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("wheelbase_m"), "{err}");
    let err = PlantParams::from_toml_str("[fullcar]\ni_xx_kg_m2 = 0.0\n", "t.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("fullcar.i_xx_kg_m2"), "{err}");
    // A body too heavy for the struts: the corner that cannot carry it is named.
    let mut p = PlantParams::default();
    p.fullcar.m_s_kg = 6000.0;
    let err = FullCar::new(&p).unwrap_err().to_string();
    assert!(
        err.contains("fullcar corner FL") && err.contains("valve.supply_pa"),
        "{err}"
    );
}
