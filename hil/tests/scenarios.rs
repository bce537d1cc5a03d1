//! Closed-loop scenario tests: the shipped scenarios through the plant and
//! hpsd's controller core in lockstep, against the numbers model.md predicts.
use hps::config::Config;
use hps_hil::model::params::PlantParams;
use hps_hil::road::RoadSpec;
use hps_hil::scenario::{Scenario, Variant};
use hps_hil::sim::{self, RunResult};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn run(scenario: &Scenario, variant: Variant) -> RunResult {
    let params = PlantParams::load(&repo().join("config/plant.toml")).unwrap();
    let cfg = Config::load(&repo().join("config/hpsd.toml")).unwrap();
    let road = scenario.road(params.tyre.radius_m).unwrap();
    sim::run(scenario, &road, &params, &cfg, variant).unwrap()
}

fn scenario(name: &str) -> Scenario {
    Scenario::load(&repo().join("config/scenarios").join(name)).unwrap()
}

#[test]
fn payload_step_pid_levels_back_and_passive_sags_61_mm() {
    let s = scenario("payload-step.toml");
    let pid = run(&s, Variant::HydroPid);
    let final_pid = pid.records.last().unwrap().truth.stroke_m;
    assert!(final_pid.abs() < 0.002, "PID final stroke {final_pid} m");
    assert!(pid.metrics.levelling_error_m < 0.002, "{:?}", pid.metrics);
    let settle = pid.metrics.settling_time_s.expect("PID settles");
    assert!(settle > 0.5 && settle < 15.0, "settling {settle} s");

    let sky = run(&s, Variant::HydroSkyhook);
    assert!(
        sky.metrics.levelling_error_m < 0.002,
        "skyhook levelling {:?}",
        sky.metrics
    );

    let passive = run(&s, Variant::Passive);
    let sag = -passive.records.last().unwrap().truth.stroke_m;
    assert!((sag - 0.061).abs() < 0.002, "passive sag {sag} m");
    let neutral = run(&s, Variant::HydroNeutral);
    let sag_n = -neutral.records.last().unwrap().truth.stroke_m;
    assert!((sag_n - 0.064).abs() < 0.003, "valve-neutral sag {sag_n} m");
}

#[test]
fn offset_recovery_returns_within_1_mm_only_with_the_loop_closed() {
    let s = scenario("offset-recovery.toml");
    let pid = run(&s, Variant::HydroPid);
    let end = pid.records.last().unwrap().truth.stroke_m;
    assert!(end.abs() < 0.001, "PID final stroke {end} m");
    let neutral = run(&s, Variant::HydroNeutral);
    let end_n = neutral.records.last().unwrap().truth.stroke_m;
    assert!(
        (end_n - 0.010).abs() < 1e-4,
        "neutral stays at 10 mm: {end_n}"
    );
}

#[test]
fn pothole_at_20_m_s_lifts_the_tyre_off_and_it_is_counted() {
    let mut s = scenario("paper.toml");
    s.speed_m_s = 20.0;
    s.duration_s = 4.0;
    // Lead-in 1 s (20 m), obstacles 20 m apart: the pothole starts at 60 m, t = 3 s.
    let r = run(&s, Variant::Passive);
    let off: Vec<f64> = r
        .records
        .iter()
        .filter(|x| x.truth.tyre_force_n <= 0.0)
        .map(|x| x.t_s)
        .collect();
    assert!(!off.is_empty(), "no lift-off");
    let in_pothole = off.iter().filter(|&&t| (3.0..3.15).contains(&t)).count();
    assert!(in_pothole > 0, "lift-off times {off:?}");
    assert!(
        r.metrics.liftoff_s >= 0.005,
        "lift-off {} s",
        r.metrics.liftoff_s
    );
    let counted = off.len() as f64 * 1e-3;
    assert!(
        (r.metrics.liftoff_s - counted).abs() <= 1e-3 + 1e-9,
        "{} vs {counted}",
        r.metrics.liftoff_s
    );
    let h = run(&s, Variant::HydroPid);
    assert!(h.metrics.liftoff_s > 0.0);
}

#[test]
fn a_csv_road_drives_the_same_pipeline() {
    let mut s = scenario("paper.toml");
    s.road = RoadSpec::Csv {
        path: repo().join("config/roads/sample-xz.csv"),
    };
    s.duration_s = 3.0;
    let r = run(&s, Variant::HydroPid);
    assert!(r.metrics.wk_rms_m_s2 > 0.01, "{:?}", r.metrics);
    assert!(r.records.iter().any(|x| x.truth.z_r_m.abs() > 0.005));
}

#[test]
fn skyhook_is_more_comfortable_than_the_paper_pid_on_bumps() {
    for name in ["paper.toml", "speed-hump.toml"] {
        let s = scenario(name);
        let pid = run(&s, Variant::HydroPid);
        let sky = run(&s, Variant::HydroSkyhook);
        let passive = run(&s, Variant::Passive);
        assert!(
            sky.metrics.wk_rms_m_s2 < 0.97 * pid.metrics.wk_rms_m_s2,
            "{name}: skyhook {} vs pid {}",
            sky.metrics.wk_rms_m_s2,
            pid.metrics.wk_rms_m_s2
        );
        assert!(
            sky.metrics.wk_rms_m_s2 < passive.metrics.wk_rms_m_s2,
            "{name}"
        );
        assert!(sky.metrics.stroke_peak_m < 0.09, "{name}: hits the stops");
    }
}

#[test]
fn lockstep_applies_one_fresh_command_every_period() {
    let s = scenario("offset-recovery.toml");
    let pid = run(&s, Variant::HydroPid);
    let b = pid.stats;
    assert_eq!(b.steps as usize + 1, pid.records.len());
    // The core's first command answers the first sample: every period but
    // the first applies a fresh one.
    assert_eq!(b.commands_applied, b.steps - 1, "{b:?}");
    assert_eq!(b.commands_superseded, 0, "{b:?}");
    assert_eq!(b.commands_ok, b.steps, "{b:?}");
    assert_eq!((b.commands_rejected, b.command_timeouts), (0, 0), "{b:?}");
    // Without a controller nothing is applied, and the valve driver's
    // timeout never fires on a spool that is already neutral.
    let neutral = run(&s, Variant::HydroNeutral);
    assert_eq!(neutral.stats.commands_applied, 0);
    assert_eq!(neutral.stats.steps, b.steps);
}

#[test]
fn two_commands_in_one_period_count_one_superseded() {
    use hps::protocol::{self, Corner, Message, ValveCommand, ValveMode};
    use hps_hil::bench::Bench;
    let s = scenario("offset-recovery.toml");
    let params = PlantParams::load(&repo().join("config/plant.toml")).unwrap();
    let plant = hps_hil::plants::build(Variant::HydroPid, &params, 0.0).unwrap();
    let road = s.road(params.tyre.radius_m).unwrap();
    let mut bench = Bench::new(plant, road, s, 9.81, params.bench, params.sensors);
    let mut counter = protocol::AliveCounter::new();
    let mut send = |bench: &mut Bench, n: usize| {
        for _ in 0..n {
            let cmd = ValveCommand {
                spool: 0.1,
                mode: ValveMode::Active,
            };
            let f = protocol::encode(
                &Message::ValveCommand(Corner::FrontLeft, cmd),
                counter.next(),
            );
            bench.on_frame(&f);
        }
    };
    // Queued before the first period: not a supersession.
    send(&mut bench, 3);
    bench.advance();
    send(&mut bench, 1);
    bench.advance();
    bench.advance(); // none: not applied
    send(&mut bench, 2);
    bench.advance();
    let b = bench.stats();
    assert_eq!(
        (b.steps, b.commands_applied, b.commands_superseded),
        (4, 3, 1),
        "{b:?}"
    );
    assert_eq!(b.commands_ok, 6);
}
