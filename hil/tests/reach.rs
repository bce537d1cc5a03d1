//! The reach search on the paper road: the open-loop run is the lockstep
//! run's plant and valve path, the command acts, and the search improves on
//! the neutral valve.
use hps::config::Config;
use hps_hil::model::params::PlantParams;
use hps_hil::reach::{self, CmaesSettings, Objective, OpenLoop, Trajectory, WindowSpec};
use hps_hil::scenario::{Scenario, Variant};
use hps_hil::sim;
use std::path::PathBuf;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

struct Case {
    scenario: Scenario,
    road: hps_hil::road::Road,
    params: PlantParams,
    config: Config,
}

fn paper() -> Case {
    let params = PlantParams::load(&repo().join("config/plant.toml")).unwrap();
    let config = Config::load(&repo().join("config/hpsd.toml")).unwrap();
    let scenario = Scenario::load(&repo().join("config/scenarios/paper.toml")).unwrap();
    let road = scenario.road(params.tyre.radius_m).unwrap();
    Case {
        scenario,
        road,
        params,
        config,
    }
}

fn windows(c: &Case) -> Vec<reach::Window> {
    reach::windows(
        &c.road,
        c.scenario.duration_s,
        c.params.bench.sensor_period_s,
        &WindowSpec::default(),
    )
    .unwrap()
}

#[test]
fn the_paper_road_has_three_obstacles_and_the_neutral_command_is_the_hydro_neutral_car() {
    let c = paper();
    let w = windows(&c);
    // Flat for 1 s, then an obstacle every 20 m at 10 m/s (the tyre
    // envelope reaches each a little before its edge).
    let at: Vec<f64> = w.iter().map(|w| w.obstacle_s).collect();
    assert_eq!(at.len(), 3, "{at:?}");
    for (t, want) in at.iter().zip([1.0, 3.0, 5.0]) {
        assert!((t - want).abs() < 0.05, "{at:?}");
    }
    let open = OpenLoop::new(&c.scenario, &c.road, &c.params, &c.config);
    let neutral = Trajectory::neutral(0.05, w);
    let m = open.metrics(&neutral).unwrap();
    let hn = sim::run(
        &c.scenario,
        &c.road,
        &c.params,
        &c.config,
        Variant::HydroNeutral,
    )
    .unwrap()
    .metrics;
    assert_eq!(m, hn);
    // The command acts: half a spool open in the first window moves the car.
    let mut open_half = neutral.clone();
    open_half.knots[..21].fill(0.5);
    let moved = open.metrics(&open_half).unwrap();
    assert!(
        (moved.peak_body_disp_m - hn.peak_body_disp_m).abs() > 1e-3,
        "{moved:?}"
    );
}

#[test]
fn a_search_on_the_first_bump_rides_it_better_than_the_neutral_valve_on_all_three_and_levels() {
    let mut c = paper();
    // The sine bump alone (the square bump comes at 3 s).
    c.scenario.duration_s = 2.9;
    let open = OpenLoop::new(&c.scenario, &c.road, &c.params, &c.config);
    let w = windows(&c);
    assert_eq!(w.len(), 1);
    let settings = CmaesSettings {
        sigma0: 0.03,
        lambda: 0,
        max_evals: 1000,
        seed: 1,
    };
    let found = reach::search(&open, 0.05, w, &settings, |_, _| {}).unwrap();
    let o = Objective::against(&found.reference);
    assert_eq!(found.ratios, o.ratios(&found.metrics));
    // Measured: 0.966 on Wk and DTL, 0.66 on peak z_s.
    assert!(found.objective < 0.98, "{:?}", found.ratios);
    assert!(found.ratios.iter().all(|r| *r < 0.98), "{:?}", found.ratios);
    assert!(found.history.windows(2).all(|h| h[1] <= h[0]));
    // The body is back at its ride height: the search may not buy comfort
    // by parking it low.
    assert_eq!(found.level_errors_m.len(), 1);
    assert!(
        found.level_errors_m[0].abs() <= reach::LEVEL_TOLERANCE_M,
        "{:?}",
        found.level_errors_m
    );
}

#[test]
fn a_body_parked_low_is_penalised_and_a_random_road_is_refused() {
    let c = paper();
    let open = OpenLoop::new(&c.scenario, &c.road, &c.params, &c.config);
    let mut low = Trajectory::neutral(0.05, windows(&c));
    // Oil out of the strut through the first window, never put back.
    low.knots[..21].fill(-0.05);
    let (_, records) = open.run(&low).unwrap();
    let e = open.level_errors_m(&low, &records);
    assert_eq!(e.len(), 3);
    assert!(e.iter().all(|e| *e < -reach::LEVEL_TOLERANCE_M), "{e:?}");
    assert!(OpenLoop::level_penalty(&e) > 1.0);
    let d = Scenario::load(&repo().join("config/scenarios/iso8608-d-20ms.toml")).unwrap();
    let road = d.road(c.params.tyre.radius_m).unwrap();
    let err = reach::windows(
        &road,
        d.duration_s,
        c.params.bench.sensor_period_s,
        &WindowSpec::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("hps-sim bound"), "{err}");
}
