//! The bound's H2 computation against cases with a known answer: the white
//! road velocity against the project's time-domain ISO 8608 generator, the
//! passive car's H2 figures against `hps-sim`'s simulated passive run on a
//! long class C road at 20 m/s, the LQR front against the passive point and
//! a degenerate weight's limit.
use hps::config::Config;
use hps_hil::bound::{
    best_at_dtl, logspace, pareto, sweep, sweep_weights, Augmented, QuarterCar, RoadInput, Weights,
};
use hps_hil::model::params::PlantParams;
use hps_hil::road::{iso8608_gd0_m3, Road, RoadSpec};
use hps_hil::scenario::{Scenario, Variant};
use hps_hil::sim;
use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn params() -> PlantParams {
    PlantParams::load(&repo().join("config/plant.toml")).unwrap()
}

fn class_c_20() -> RoadInput {
    RoadInput::new(iso8608_gd0_m3("C").unwrap(), 20.0).unwrap()
}

/// The road displacement through `s/(s + a)` (a first-order high-pass, i.e.
/// the road velocity through `1/(s + a)`) has the variance
/// `W/(π a)·(atan(ω_max/a) − atan(ω_min/a))` on the generator's band
/// `[ω_min, ω_max] = 2π·V·[n_min, n_max]`; the generator's road must give it.
#[test]
fn white_road_velocity_intensity_matches_the_iso8608_generator() {
    let v = 20.0;
    let duration_s = 400.0;
    let spec = RoadSpec::iso8608("C", 7);
    let RoadSpec::Iso8608 {
        n_min_cycles_m,
        n_max_cycles_m,
        ..
    } = spec.clone()
    else {
        unreachable!()
    };
    let road = Road::build(&spec, v, duration_s, 0.30, Path::new(".")).unwrap();
    let z = road.heights_m();
    let dt = road.grid_step() / v;
    let w = class_c_20().velocity_intensity_m2_s();
    for f_c in [1.0, 4.0] {
        let a = TAU * f_c;
        let decay = (-a * dt).exp();
        let (mut y, mut acc, mut n) = (0.0, 0.0, 0usize);
        let skip = (20.0 / dt) as usize;
        for (i, pair) in z.windows(2).enumerate() {
            // y' = −a y + ż_r, exact for ż_r constant over the step.
            y = decay * y + (pair[1] - pair[0]) / dt * (1.0 - decay) / a;
            if i > skip {
                acc += y * y;
                n += 1;
            }
        }
        let got = acc / n as f64;
        let (w_lo, w_hi) = (TAU * v * n_min_cycles_m, TAU * v * n_max_cycles_m);
        let want = w / (PI * a) * ((w_hi / a).atan() - (w_lo / a).atan());
        eprintln!("high-pass {f_c} Hz: generator {got:.4e} m², white velocity {want:.4e} m²");
        assert!((got / want - 1.0).abs() < 0.05, "{f_c} Hz: {got} vs {want}");
    }
}

#[test]
fn passive_h2_matches_the_simulated_passive_run_within_3_percent() {
    let p = params();
    let cfg = Config::load(&repo().join("config/hpsd.toml")).unwrap();
    let mut s = Scenario::load(&repo().join("config/scenarios/iso8608-c-20ms.toml")).unwrap();
    s.duration_s = 300.0;
    let road = s.road(p.tyre.radius_m).unwrap();
    let run = sim::run(&s, &road, &p, &cfg, Variant::Passive).unwrap();
    let m = &run.metrics;

    let input = RoadInput::new(iso8608_gd0_m3("C").unwrap(), s.speed_m_s).unwrap();
    let linear = QuarterCar::passive(&p);
    let car = linear
        .with_coulomb(p.friction.f_c_n, p.friction.v_eps_m_s, &input)
        .unwrap();
    let h2 = Augmented::new(&car, &input).h2(None).unwrap();
    let h2_viscous = Augmented::new(&linear, &input).h2(None).unwrap();
    eprintln!(
        "simulated 300 s: Wk {:.4} m/s², DTL {:.4}, stroke {:.5} m",
        m.wk_rms_m_s2, m.dtl_rms, m.stroke_rms_m
    );
    eprintln!(
        "H2 (Coulomb as equivalent damper, c = {:.0} N·s/m): Wk {:.4}, DTL {:.4}, stroke {:.5}",
        car.c_n_s_m, h2.wk_rms_m_s2, h2.dtl_rms, h2.stroke_rms_m
    );
    eprintln!(
        "H2 (viscous only, c = {:.0} N·s/m): Wk {:.4}, DTL {:.4}, stroke {:.5}",
        linear.c_n_s_m, h2_viscous.wk_rms_m_s2, h2_viscous.dtl_rms, h2_viscous.stroke_rms_m
    );
    for (name, got, want) in [
        ("Wk rms", h2.wk_rms_m_s2, m.wk_rms_m_s2),
        ("DTL rms", h2.dtl_rms, m.dtl_rms),
        ("stroke rms", h2.stroke_rms_m, m.stroke_rms_m),
    ] {
        assert!(
            (got / want - 1.0).abs() < 0.03,
            "{name}: H2 {got} vs simulated {want}"
        );
    }
}

#[test]
fn lqr_front_dominates_the_passive_point_and_zero_weights_give_the_passive_car() {
    let p = params();
    let input = class_c_20();
    let car = QuarterCar::passive(&p);
    let sys = Augmented::new(&car, &input);
    let passive = sys.h2(None).unwrap();

    // No weight on any output: doing nothing is optimal, K = 0.
    let k = sys
        .lqr(&Weights {
            rho_a: 0.0,
            rho_t: 0.0,
            rho_s: 0.0,
            r: 1.0,
        })
        .unwrap();
    assert!(k.norm() < 1e-9, "K = {k}");
    let zero = sys.h2(Some(&k)).unwrap();
    assert!((zero.wk_rms_m_s2 / passive.wk_rms_m_s2 - 1.0).abs() < 1e-9);

    // Expensive control: the LQR tends to the passive car.
    let k = sys
        .lqr(&Weights {
            rho_a: 1.0,
            rho_t: 1.0,
            rho_s: 0.0,
            r: 1e9,
        })
        .unwrap();
    let exp = sys.h2(Some(&k)).unwrap();
    assert!((exp.wk_rms_m_s2 / passive.wk_rms_m_s2 - 1.0).abs() < 1e-3);

    let w = sweep_weights(
        &logspace(1e-2, 1e3, 11),
        &[0.0, 1e3],
        &logspace(1e-6, 1.0, 7),
    );
    let pts = sweep(&sys, &w).unwrap();
    let front = pareto(&pts, false);
    assert!(front.len() >= 3, "{} front points", front.len());
    // Every sweep point is a feasible closed loop, so the front's lower
    // envelope at the passive car's DTL and stroke lies below it.
    let at = best_at_dtl(&sys, passive.dtl_rms, passive.stroke_rms_m, 1e-4)
        .unwrap()
        .expect("a weight reaches the passive DTL");
    eprintln!(
        "passive Wk {:.4} DTL {:.4} stroke {:.4}; LQR at its DTL: Wk {:.4} stroke {:.4} {:?}",
        passive.wk_rms_m_s2,
        passive.dtl_rms,
        passive.stroke_rms_m,
        at.h2.wk_rms_m_s2,
        at.h2.stroke_rms_m,
        at.weights
    );
    assert!((at.h2.dtl_rms / passive.dtl_rms - 1.0).abs() < 1e-3);
    assert!(at.h2.stroke_rms_m <= passive.stroke_rms_m);
    assert!(at.h2.wk_rms_m_s2 < passive.wk_rms_m_s2);
    // No front point is dominated by the passive car.
    assert!(front
        .iter()
        .all(|f| !hps_hil::bound::dominates(&passive, &f.h2, false)));
    // A heavier tyre weight lowers the DTL (same r, ρ_s).
    let dtl = |rho_t: f64| {
        let k = sys
            .lqr(&Weights {
                rho_a: 1.0,
                rho_t,
                rho_s: 0.0,
                r: 1e-3,
            })
            .unwrap();
        sys.h2(Some(&k)).unwrap().dtl_rms
    };
    assert!(dtl(100.0) < dtl(0.1));
}
