//! Tests of the hydropneumatic and passive plants against model.md's numbers,
//! hand-derived linearisations and a tight-tolerance reference solve.
use hps_hil::model::{HydroCar, Inputs, PassiveCar, Plant, PlantParams, ReferenceCar, Truth};

const DT: f64 = 1e-3;

/// model.md's sine bump: `h/2·(1 − cos 2πx/L)`, h = 0.05 m, L = 1 m, 10 m/s,
/// starting at `t0_s`. Returns `(z, ż)`.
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

fn bump_inputs(k: usize, t0_s: f64) -> Inputs {
    let (z, zd) = sine_bump(k as f64 * DT, t0_s);
    Inputs {
        road_m: z,
        road_rate_m_s: zd,
        ..Default::default()
    }
}

fn run(plant: &mut impl Plant, steps: usize, inputs: impl Fn(usize) -> Inputs) -> Vec<Truth> {
    (0..steps)
        .map(|k| {
            plant.step(DT, &inputs(k));
            plant.truth()
        })
        .collect()
}

#[test]
fn static_equilibrium_holds_for_5_s() {
    let p = PlantParams::default();
    let (p_b, p_a) = p.static_pressures_pa();
    for offset in [0.0, 0.01] {
        let mut car = HydroCar::new(&p, offset).unwrap();
        let st = car.static_state().unwrap();
        assert_eq!((st.p_b_pa, st.p_a_pa), (p_b, p_a));
        let tr = run(&mut car, 5000, |_| Inputs::default());
        let last = tr.last().unwrap();
        let max_dev = tr
            .iter()
            .map(|t| (t.stroke_m - offset).abs())
            .fold(0.0, f64::max);
        assert!(
            max_dev < 1e-4,
            "offset {offset}: stroke deviates {max_dev} m"
        );
        assert!((last.p_b_pa / p_b - 1.0).abs() < 1e-3, "{}", last.p_b_pa);
        assert!((last.p_a_pa / p_a - 1.0).abs() < 1e-3, "{}", last.p_a_pa);
        assert!((last.z_s_m - offset).abs() < 1e-4 && last.z_u_m.abs() < 1e-4);
    }
}

#[test]
fn passive_static_equilibrium_holds() {
    let mut car = PassiveCar::new(&PlantParams::default(), 0.01).unwrap();
    let tr = run(&mut car, 5000, |_| Inputs::default());
    assert!((tr.last().unwrap().stroke_m - 0.01).abs() < 1e-9);
}

#[test]
fn payload_sag_matches_model_md() {
    let p = PlantParams::default();
    let load = Inputs {
        load_n: 100.0 * p.vehicle.g_m_s2,
        ..Default::default()
    };
    let mut passive = PassiveCar::new(&p, 0.0).unwrap();
    let sag_p = -run(&mut passive, 10_000, |_| load).last().unwrap().stroke_m;
    assert!((sag_p - 0.061).abs() < 2e-3, "passive sag {sag_p}");
    let mut hydro = HydroCar::new(&p, 0.0).unwrap();
    let sag_h = -run(&mut hydro, 10_000, |_| load).last().unwrap().stroke_m;
    assert!((sag_h - 0.064).abs() < 3e-3, "hydro sag {sag_h}");

    // And against the nonlinear static solution: oil incompressible, both gas
    // springs polytropic from the static state, friction zero at rest.
    let (p_bs, p_as) = p.static_pressures_pa();
    let (ab, aa) = (p.cylinder.area_b_m2, p.cylinder.area_a_m2);
    let vgb = p.accumulator_b.precharge_pa * p.accumulator_b.volume_m3 / p_bs;
    let vga = p.accumulator_a.precharge_pa * p.accumulator_a.volume_m3 / p_as;
    let n = p.accumulator_b.polytropic_n;
    let force = |s: f64| {
        ab * p_bs * (vgb / (vgb + ab * s)).powf(n) - aa * p_as * (vga / (vga - aa * s)).powf(n)
    };
    let target = p.vehicle.m_s_kg * p.vehicle.g_m_s2 + load.load_n;
    let (mut lo, mut hi) = (-0.089, 0.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if force(mid) > target {
            lo = mid
        } else {
            hi = mid
        }
    }
    assert!(
        (sag_h + lo).abs() < 0.5e-3,
        "hydro sag {sag_h} vs static solution {}",
        -lo
    );
}

#[test]
fn spool_raises_and_lowers_and_stops_at_one() {
    let p = PlantParams::default();
    for (u, sign) in [(0.3, 1.0), (-0.3, -1.0)] {
        let mut car = HydroCar::new(&p, 0.0).unwrap();
        let tr = run(&mut car, 300, |_| Inputs {
            spool_cmd: u,
            ..Default::default()
        });
        let s = tr.last().unwrap().stroke_m;
        assert!(sign * s > 0.01, "u = {u}: stroke {s} after 0.3 s");
    }
    // Commanding beyond the stop: the spool sits at exactly 1 and no further.
    let mut car = HydroCar::new(&p, 0.0).unwrap();
    let tr = run(&mut car, 100, |_| Inputs {
        spool_cmd: 3.0,
        ..Default::default()
    });
    let max_x = tr.iter().map(|t| t.spool_x).fold(f64::MIN, f64::max);
    assert_eq!(max_x, 1.0);
    assert_eq!(tr.last().unwrap().spool_x, 1.0);
    assert_eq!(tr.last().unwrap().spool_u, 1.0);
    // Full spool: the body reaches the rebound stop region within 0.5 s,
    // the spool still at its stop.
    let tr = run(&mut car, 400, |_| Inputs {
        spool_cmd: 1.0,
        ..Default::default()
    });
    let s = tr.last().unwrap().stroke_m;
    assert!(s > 0.085, "stroke {s} after 0.5 s at full spool");
    assert!(tr.iter().all(|t| t.spool_x == 1.0));
}

#[test]
fn oil_volume_changes_only_by_valve_flow() {
    let p = PlantParams::default();
    let mut car = HydroCar::new(&p, 0.0).unwrap();
    let v0 = car.oil_volume_m3();
    let mut worst = 0.0f64;
    let mut independent = 0.0;
    let mut prev_q = None;
    for k in 0..6000 {
        let t = k as f64 * DT;
        let mut i = bump_inputs(k, 1.0);
        let (z2, zd2) = sine_bump(t, 3.0);
        i.road_m += z2;
        i.road_rate_m_s += zd2;
        i.spool_cmd = if (2.0..2.5).contains(&t) {
            0.8
        } else if (4.0..4.6).contains(&t) {
            -0.9
        } else {
            0.2 * (7.0 * t).sin()
        };
        car.step(DT, &i);
        let tr = car.truth();
        // Independent trapezoidal estimate of the valve flow from the truth.
        let q = valve_flow(&p, &tr);
        if let Some(q0) = prev_q {
            independent += 0.5 * (q0 + q) * DT;
        }
        prev_q = Some(q);
        let err = car.oil_volume_m3() - v0 - car.valve_volume_m3();
        worst = worst.max(err.abs());
    }
    assert!(worst < 1e-9, "oil bookkeeping drifts by {worst} m³");
    let moved = car.valve_volume_m3();
    assert!(moved.abs() > 1e-5, "the spool must have moved oil: {moved}");
    assert!(
        (independent - moved).abs() < 0.02 * moved.abs().max(1e-5),
        "valve volume {moved} vs trapezoid {independent}"
    );
}

/// model.md's valve law evaluated on the recorded truth (no leakage).
fn valve_flow(p: &PlantParams, t: &Truth) -> f64 {
    let v = &p.valve;
    let kv = v.q_nominal_m3_s / v.dp_nominal_pa.sqrt();
    let phi = |dp: f64| dp / (dp * dp + v.dp_transition_pa.powi(2)).powf(0.25);
    let x = t.spool_x;
    if x >= 0.0 {
        kv * x * phi(v.supply_pa - t.p_b_pa) - kv * x * phi(t.p_a_pa - v.reservoir_pa)
    } else {
        kv * x * phi(t.p_b_pa - v.reservoir_pa) - kv * x * phi(v.supply_pa - t.p_a_pa)
    }
}

#[test]
fn paper_topology_runs_a_bump() {
    let p = PlantParams {
        rod_accumulator: false,
        ..Default::default()
    };
    let mut car = HydroCar::new(&p, 0.0).unwrap();
    let tr = run(&mut car, 3000, |k| bump_inputs(k, 1.0));
    assert!(tr
        .iter()
        .all(|t| t.z_s_m.is_finite() && t.p_b_pa.is_finite() && t.p_a_pa.is_finite()));
    assert!(tr.iter().all(|t| t.p_ga_pa.is_nan()));
    let peak_a = tr.iter().map(|t| t.a_s_m_s2.abs()).fold(0.0, f64::max);
    let peak_s = tr.iter().map(|t| t.stroke_m.abs()).fold(0.0, f64::max);
    let min_pa = tr.iter().map(|t| t.p_a_pa).fold(f64::MAX, f64::min);
    let max_pa = tr.iter().map(|t| t.p_a_pa).fold(0.0, f64::max);
    eprintln!(
        "paper topology bump: peak |a_s| {peak_a:.2} m/s², peak |s| {:.2} mm, p_A {:.2}..{:.2} bar",
        peak_s * 1e3,
        min_pa / 1e5,
        max_pa / 1e5
    );
    // Chamber A is trapped with the valve neutral: in compression its volume
    // grows with nothing to fill it, so it cavitates (p_A at the floor) and
    // the strut strokes freely on the B side; in rebound the trapped oil
    // column (β·A_A²/V_A = 2.7 MN/m) spikes p_A far above the supply pressure.
    assert!(
        min_pa <= p.oil.p_min_pa * 1.0001,
        "chamber A should cavitate: {min_pa}"
    );
    assert!(
        max_pa > p.valve.supply_pa,
        "rebound spike expected: {max_pa}"
    );
    let mut def = HydroCar::new(&PlantParams::default(), 0.0).unwrap();
    let tr_def = run(&mut def, 3000, |k| bump_inputs(k, 1.0));
    let def_a = tr_def.iter().map(|t| t.a_s_m_s2.abs()).fold(0.0, f64::max);
    let def_pa = tr_def.iter().map(|t| t.p_a_pa).fold(0.0, f64::max);
    eprintln!(
        "default topology bump: peak |a_s| {def_a:.2} m/s², max p_A {:.2} bar",
        def_pa / 1e5
    );
    assert!(def_pa < p.valve.supply_pa);
    // Settles back to ride height 2 s after the bump? Trapped A keeps whatever
    // oil it has: report the final stroke.
    eprintln!(
        "paper topology final stroke {:.3} mm",
        tr.last().unwrap().stroke_m * 1e3
    );
}

#[test]
fn param_errors_name_the_key() {
    let err =
        PlantParams::from_toml_str("[cylinder]\nvolume_b0_m3 = -1e-6\n", "t.toml").unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("cylinder.volume_b0_m3") && msg.contains("> 0"),
        "{msg}"
    );

    let err = PlantParams::from_toml_str(
        "[accumulator_b]\nvolume_m3 = 4e-4\nprecharge_pa = 70e5\npolytropic_n = 1.4\n",
        "t.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("accumulator_b.precharge_pa") && err.contains("static gas pressure"),
        "{err}"
    );

    let err = PlantParams::from_toml_str(
        "rod_accumulator = true\n[valve]\nsupply_pa = 150e5\nbogus_key = 1\n",
        "plant.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("bogus_key") && err.contains("plant.toml:4"),
        "{err}"
    );

    let err = PlantParams::from_toml_str("[stops]\ns_min_m = -0.05\ns_max_m = -0.06\n", "t.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("stops.s_max_m"), "{err}");

    let err = PlantParams::from_toml_str("[valve]\nzeta = 0.0\n", "t.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("valve.zeta"), "{err}");

    let err = HydroCar::new(&PlantParams::default(), 0.2)
        .unwrap_err()
        .to_string();
    assert!(err.contains("body_offset_m"), "{err}");
}

#[test]
fn shipped_plant_toml_is_the_defaults() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/plant.toml");
    let p = PlantParams::load(&path).unwrap();
    assert_eq!(p, PlantParams::default());
}

/// Run the production integrator and the reference side by side; returns the
/// max abs errors `(z_s, s, p_B)`.
fn compare_with_reference(
    p: &PlantParams,
    steps: usize,
    inputs: impl Fn(usize) -> Inputs,
) -> (f64, f64, f64) {
    let mut car = HydroCar::new(p, 0.0).unwrap();
    let mut reference = ReferenceCar::new(p, 0.0, 1e-9).unwrap();
    let (mut ez, mut es, mut ep) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..steps {
        let i = inputs(k);
        car.step(DT, &i);
        reference.step(DT, &i);
        let (a, b) = (car.truth(), reference.truth());
        ez = ez.max((a.z_s_m - b.z_s_m).abs());
        es = es.max((a.stroke_m - b.stroke_m).abs());
        ep = ep.max((a.p_b_pa - b.p_b_pa).abs());
    }
    (ez, es, ep)
}

#[test]
fn agrees_with_reference_on_the_sine_bump() {
    let mut p = PlantParams::default();
    for h in [5e-4, 1e-3 / 3.0, 2.5e-4, 1.25e-4] {
        p.solver.max_substep_s = h;
        let (ez, es, ep) = compare_with_reference(&p, 1500, |k| bump_inputs(k, 0.5));
        eprintln!("h {h:.2e}: bump vs reference: z_s {ez:.3e} m, s {es:.3e} m, p_B {ep:.3e} Pa");
    }
    p.solver.max_substep_s = PlantParams::default().solver.max_substep_s;
    let (ez, es, ep) = compare_with_reference(&p, 2500, |k| bump_inputs(k, 0.5));
    assert!(ez < 2e-5 && es < 1.5e-4 && ep < 0.5e5, "{ez} {es} {ep}");
}

#[test]
fn agrees_with_reference_on_a_spool_step() {
    let p = PlantParams::default();
    let (ez, es, ep) = compare_with_reference(&p, 1500, |k| Inputs {
        spool_cmd: if (100..600).contains(&k) { 0.5 } else { 0.0 },
        ..Default::default()
    });
    eprintln!(
        "spool step vs reference: z_s {:.3e} m, s {:.3e} m, p_B {:.3e} Pa",
        ez, es, ep
    );
    assert!(ez < 2e-4 && es < 2e-4 && ep < 0.2e5, "{ez} {es} {ep}");
}

#[test]
fn step_halving_converges_at_second_order() {
    // Smooth excitation (spool sine, a gentle long bump: no lift-off, no
    // blow-off) so the asymptotic order shows.
    let p = PlantParams::default();
    let inputs = |k: usize| {
        let t = k as f64 * DT;
        let w = 2.0 * std::f64::consts::PI * 2.0;
        Inputs {
            spool_cmd: 0.3 * (w * t).sin(),
            road_m: 0.01 * (1.0 - (w * t).cos()),
            road_rate_m_s: 0.01 * w * (w * t).sin(),
            ..Default::default()
        }
    };
    let trajectory = |h: f64| {
        let mut car = HydroCar::new(&p, 0.0).unwrap();
        car.set_max_substep_s(h);
        run(&mut car, 1000, inputs)
    };
    let hs = [1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5];
    let sols: Vec<Vec<Truth>> = hs.iter().map(|&h| trajectory(h)).collect();
    // Max over the trajectory of the difference to the run with half the step.
    let err: Vec<(f64, f64)> = (0..hs.len() - 1)
        .map(|i| {
            sols[i]
                .iter()
                .zip(&sols[i + 1])
                .fold((0.0f64, 0.0f64), |(es, ep), (a, b)| {
                    (
                        es.max((a.stroke_m - b.stroke_m).abs()),
                        ep.max((a.p_b_pa - b.p_b_pa).abs()),
                    )
                })
        })
        .collect();
    for (h, e) in hs.iter().zip(&err) {
        eprintln!(
            "h {h:.3e}: |s_h - s_h/2| {:.3e} m, |p_B,h - p_B,h/2| {:.3e} Pa",
            e.0, e.1
        );
    }
    for i in 0..err.len() - 1 {
        let (rs, rp) = (err[i].0 / err[i + 1].0, err[i].1 / err[i + 1].1);
        eprintln!("h {:.3e}: ratio {rs:.2} (s), {rp:.2} (p_B)", hs[i]);
        // Second order: halving the step divides the error by 4.
        assert!(rs > 3.5 && rs < 4.5, "order of s: ratio {rs}");
        // The pressures are in the stiff pre-asymptotic regime (h·|λ| ≫ 1 for
        // the manifold relaxation) at the coarse steps; from the default 0.25 ms
        // down they converge at order 2 too.
        if hs[i] <= 2.5e-4 {
            assert!(rp > 3.5 && rp < 4.5, "order of p_B: ratio {rp}");
        }
    }
}

/// Damped frequency, Hz, from the mean spacing of zero crossings of `x` at
/// samples `DT` apart, in the index window `[from, to)`.
fn zero_crossing_freq(x: &[f64], from: usize, to: usize) -> f64 {
    let mut t = Vec::new();
    for k in from.max(1)..to.min(x.len()) {
        if (x[k - 1] < 0.0) != (x[k] < 0.0) {
            let frac = x[k - 1] / (x[k - 1] - x[k]);
            t.push((k - 1) as f64 * DT + frac * DT);
        }
    }
    assert!(t.len() >= 3, "too few zero crossings: {}", t.len());
    let half_period = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    1.0 / (2.0 * half_period)
}

#[test]
fn free_response_frequencies_match_the_linearisation() {
    use nalgebra::SMatrix;
    // Coulomb friction off: its tanh slope (8 kN·s/m) would overdamp a small
    // free response; everything else at the defaults.
    let mut p = PlantParams::default();
    p.friction.f_c_n = 0.0;
    let (p_bs, p_as) = p.static_pressures_pa();
    let beta = p.oil.bulk_modulus_pa;
    let (ab, aa) = (p.cylinder.area_b_m2, p.cylinder.area_a_m2);
    // Per chamber: oil column in series with (gas spring ∥ linearised orifice).
    let lin = |a: f64,
               v0: f64,
               acc: &hps_hil::model::params::Accumulator,
               or: &hps_hil::model::params::Orifice,
               p_s: f64| {
        let k_oil = beta * a * a / v0;
        let v_gs = acc.precharge_pa * acc.volume_m3 / p_s;
        let k_gas = acc.polytropic_n * p_s * a * a / v_gs;
        let g =
            or.c_d * or.area_m2 * (2.0 / p.oil.density_kg_m3).sqrt() / or.dp_transition_pa.sqrt();
        (k_oil, k_gas, a * a / g)
    };
    let (kob, kgb, cb) = lin(
        ab,
        p.cylinder.volume_b0_m3,
        &p.accumulator_b,
        &p.orifice_b,
        p_bs,
    );
    let (koa, kga, ca) = lin(
        aa,
        p.cylinder.volume_a0_m3,
        &p.accumulator_a,
        &p.orifice_a,
        p_as,
    );
    let (ms, mu, kt, ct, fv) = (
        p.vehicle.m_s_kg,
        p.vehicle.m_u_kg,
        p.tyre.k_t_n_m,
        p.tyre.c_t_n_s_m,
        p.friction.f_v_n_s_m,
    );
    // States: z_s, v_s, z_u, v_u, y_B, y_A (gas-side displacements).
    #[rustfmt::skip]
    let a = SMatrix::<f64, 6, 6>::from_row_slice(&[
        0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
        -(kob + koa) / ms, -fv / ms, (kob + koa) / ms, fv / ms, kob / ms, koa / ms,
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
        (kob + koa) / mu, fv / mu, -(kob + koa + kt) / mu, -(fv + ct) / mu, -kob / mu, -koa / mu,
        kob / cb, 0.0, -kob / cb, 0.0, -(kob + kgb) / cb, 0.0,
        koa / ca, 0.0, -koa / ca, 0.0, 0.0, -(koa + kga) / ca,
    ]);
    let mut f: Vec<f64> = a
        .complex_eigenvalues()
        .iter()
        .filter(|l| l.im > 0.0)
        .map(|l| l.im / (2.0 * std::f64::consts::PI))
        .collect();
    f.sort_by(f64::total_cmp);
    assert_eq!(f.len(), 2, "two oscillatory modes expected: {f:?}");
    let (f_body, f_wheel) = (f[0], f[1]);
    let k_strut = 1.0 / (1.0 / kob + 1.0 / kgb) + 1.0 / (1.0 / koa + 1.0 / kga);
    eprintln!(
        "linearised: strut {k_strut:.0} N/m, body {f_body:.3} Hz, wheel hop {f_wheel:.3} Hz (damped)"
    );

    let mut car = HydroCar::new(&p, 0.0).unwrap();
    car.set_velocities(0.05, 0.0);
    let tr = run(&mut car, 3000, |_| Inputs::default());
    let zs: Vec<f64> = tr.iter().map(|t| t.z_s_m).collect();
    let sim_body = zero_crossing_freq(&zs, 200, 3000);

    let mut car = HydroCar::new(&p, 0.0).unwrap();
    car.set_velocities(0.0, 0.1);
    let tr = run(&mut car, 300, |_| Inputs::default());
    let au: Vec<f64> = tr.iter().map(|t| t.a_u_m_s2).collect();
    let sim_wheel = zero_crossing_freq(&au, 5, 300);
    eprintln!("simulated: body {sim_body:.3} Hz, wheel hop {sim_wheel:.3} Hz");
    assert!(
        (sim_body / f_body - 1.0).abs() < 0.03,
        "body {sim_body} vs {f_body}"
    );
    assert!(
        (sim_wheel / f_wheel - 1.0).abs() < 0.03,
        "wheel {sim_wheel} vs {f_wheel}"
    );
    // model.md's hand checks: body ≈ 1.0 Hz, wheel hop ≈ 11 Hz.
    assert!((f_body - 1.0).abs() < 0.15 && (f_wheel - 11.0).abs() < 1.0);
}
