//! Replaying the HIL logs in `tests/data/` (recorded in the VM with
//! `hil/run.sh --vm`, hpsd and hps-plant on vcan0, the shipped configs)
//! reproduces hpsd's recorded valve commands within `DEFAULT_TOL`, for the
//! one-corner classic config and the full car on CAN FD; a changed controller
//! gain makes the comparison fail; a log written from the offline lockstep
//! replays too; and the `hps-replay` binary says so in its exit code, with
//! one line per problem of a damaged log.
use hps::config::Config;
use hps::protocol::{ControllerState, ValveMode};
use hps_hil::replay::{self, ReplayOptions, DEFAULT_TOL, SPOOL_LSB};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn config(name: &str) -> Config {
    let path = root().join("config").join(name);
    Config::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn log(name: &str) -> String {
    let path = root().join("tests/data").join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

const QUARTER: &str = "replay-quarter-paper.log";
const FULL: &str = "replay-fullcar-step-steer.log";

#[test]
fn the_quarter_car_hil_log_replays_within_a_wire_step() {
    let r = replay::replay(
        &config("hpsd.toml"),
        &log(QUARTER),
        &ReplayOptions::default(),
    )
    .unwrap();
    assert!(r.problems.is_empty(), "{:?}", r.problems);
    assert_eq!(r.iface, "vcan0");
    assert!(r.cycles.len() > 2500, "{} cycles", r.cycles.len());
    // The log holds the whole session: Init, Active with the plant, and
    // hpsd's stop tick at the end.
    let active = r
        .cycles
        .iter()
        .filter(|c| c.out.state == ControllerState::Active)
        .count();
    assert!(active > 2000, "{active} active cycles");
    let last = r.cycles.last().unwrap();
    assert!(last.stop && last.out.state == ControllerState::Stopping);
    let moving = r
        .cycles
        .iter()
        .filter(|c| c.commands[0].mode == ValveMode::Active && c.commands[0].spool.abs() > 0.05)
        .count();
    assert!(moving > 100, "the valve moved: {moving} cycles");
    assert_eq!(r.stats.rx.ok as usize, r.stats.inputs);
    let c = replay::compare(&r);
    println!("{c:?}");
    assert_eq!(c.cycles, r.cycles.len());
    assert!(c.passes(DEFAULT_TOL), "{c:?}");
    // Not merely within a step: every frame is the recorded one (the core
    // counts tick intervals in whole periods; one in a thousand is room for
    // a sensor frame that meets a tick in a recording).
    assert!(c.frames_differ * 1000 <= c.cycles, "{c:?}");
}

#[test]
fn the_full_car_hil_log_replays_within_a_wire_step() {
    let r = replay::replay(
        &config("hpsd-fullcar.toml"),
        &log(FULL),
        &ReplayOptions::default(),
    )
    .unwrap();
    assert!(r.problems.is_empty(), "{:?}", r.problems);
    assert_eq!(r.corners, [0, 1, 2, 3]);
    assert!(r.cycles.len() > 1200, "{} cycles", r.cycles.len());
    let active = r
        .cycles
        .iter()
        .filter(|c| c.out.state == ControllerState::Active)
        .count();
    assert!(active > 800, "{active} active cycles");
    let c = replay::compare(&r);
    println!("{c:?}");
    assert_eq!(c.spool.len(), 4);
    assert!(c.passes(DEFAULT_TOL), "{c:?}");
    assert!(c.frames_differ * 1000 <= c.cycles, "{c:?}");
}

#[test]
fn a_changed_gain_fails_the_comparison_of_either_log() {
    let mut quarter = config("hpsd.toml");
    quarter.core.pid.kp *= 1.05;
    let c = replay::compare(
        &replay::replay(&quarter, &log(QUARTER), &ReplayOptions::default()).unwrap(),
    );
    assert!(!c.passes(DEFAULT_TOL), "{c:?}");
    assert!(c.max_spool_diff() > 10.0 * SPOOL_LSB, "{c:?}");
    let mut car = config("hpsd-fullcar.toml");
    car.car.roll.kp *= 1.05;
    let c = replay::compare(&replay::replay(&car, &log(FULL), &ReplayOptions::default()).unwrap());
    assert!(!c.passes(DEFAULT_TOL), "{c:?}");
    assert!(c.max_spool_diff() > 10.0 * SPOOL_LSB, "{c:?}");
}

/// A log written from the offline lockstep (`hps_hil::sim`'s loop: the
/// quarter-car bench and the core built as hpsd builds it, on the paper
/// road), each command 400 µs after the sample it answers: its replay ticks
/// at the same instants but for the clock's origin and the microsecond
/// stamps, so what is left is float rounding of dt.
#[test]
fn a_log_of_the_lockstep_simulation_replays_within_float_rounding() {
    use hps::protocol::candump;
    use hps_hil::bench::Bench;
    use hps_hil::model::params::PlantParams;
    use hps_hil::scenario::{Scenario, Variant};
    let params = PlantParams::load(&root().join("config/plant.toml")).unwrap();
    let scenario = Scenario::load(&root().join("config/scenarios/paper.toml")).unwrap();
    let road = scenario.road(params.tyre.radius_m).unwrap();
    let plant = hps_hil::plants::build(Variant::HydroPid, &params, 0.0).unwrap();
    let g = params.vehicle.g_m_s2;
    let mut bench = Bench::new(plant, road, scenario, g, params.bench, params.sensors);
    let cfg = config("hpsd.toml");
    let mut core = replay::build_core(&cfg).unwrap();
    let stamp = |t_s: f64, delay_us: i64| {
        (1_700_000_000_000_000 + (t_s * 1e6).round() as i64 + delay_us) as f64 * 1e-6
    };
    let mut log = String::new();
    let mut put = |t: f64, f: &hps::protocol::Frame| {
        log.push_str(&candump::format_line(t, "vcan0", f));
        log.push('\n');
    };
    while bench.time_s() < 2.0 {
        let out = bench.advance();
        let t = bench.time_s();
        for f in std::iter::once(&out.sensors).chain(out.pressures.as_ref()) {
            core.on_frame(t, f);
            put(stamp(t, 0), f);
        }
        let tick = core.tick(t);
        put(stamp(t, 400), &tick.valve_frame);
        if let Some(f) = &tick.status_frame {
            put(stamp(t, 409), f);
        }
        bench.on_frame(&tick.valve_frame);
    }
    let r = replay::replay(&cfg, &log, &ReplayOptions::default()).unwrap();
    assert!(r.problems.is_empty(), "{:?}", r.problems);
    let c = replay::compare(&r);
    println!("{c:?}");
    assert!(c.cycles > 1900, "{c:?}");
    let active = r
        .cycles
        .iter()
        .filter(|c| c.out.state == ControllerState::Active)
        .count();
    assert!(active > 1500, "{active} active cycles");
    assert!(c.passes(DEFAULT_TOL), "{c:?}");
    assert!(c.frames_differ * 100 < c.cycles, "{c:?}");
}

fn hps_replay(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hps-replay"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap()
}

#[test]
fn the_binary_passes_the_recorded_log_and_fails_a_changed_config() {
    let dir = std::env::temp_dir().join(format!("hps-replay-test-{}", std::process::id()));
    let out = dir.join("out");
    let data = root().join("tests/data").join(QUARTER);
    let o = hps_replay(&[
        data.to_str().unwrap(),
        "--config",
        "config/hpsd.toml",
        "--out",
        out.to_str().unwrap(),
        "--compare",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("PASS"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("replay.csv")).unwrap();
    let dump = std::fs::read_to_string(out.join("replay.log")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + dump.lines().filter(|l| l.contains(" 0A0#")).count()
    );
    // The same config with a 5 % larger kp (the gains file by its path).
    let text = std::fs::read_to_string(root().join("config/hpsd.toml")).unwrap();
    let gains = root().join("config/lqg-quarter.toml");
    let changed = text.replacen("kp = 4.6", "kp = 4.83", 1).replacen(
        "gains_file = \"lqg-quarter.toml\"",
        &format!("gains_file = {:?}", gains.to_str().unwrap()),
        1,
    );
    assert_ne!(changed, text);
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("hpsd-kp.toml");
    std::fs::write(&cfg, changed).unwrap();
    let o = hps_replay(&[
        data.to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--compare",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("FAIL"), "{stdout}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_damaged_log_gets_a_line_per_problem_and_the_rest_replays() {
    let dir = std::env::temp_dir().join(format!("hps-replay-damaged-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut lines: Vec<String> = log(QUARTER).lines().map(String::from).collect();
    lines.insert(99, "garbage in the middle".into());
    lines.insert(199, "(1797431433.743000) vcan0 7E5#00".into());
    lines.insert(299, "(1797431433.843000) vcan0 7E5#01".into());
    lines.insert(399, "(1797431433.943000) can1 100#0011223344556677".into());
    let damaged = dir.join("damaged.log");
    std::fs::write(&damaged, lines.join("\n") + "\n").unwrap();
    let o = hps_replay(&[
        damaged.to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
        "--compare",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stdout}{stderr}");
    assert!(
        stderr.contains("line 100: not a candump -L line"),
        "{stderr}"
    );
    assert!(
        stderr.contains("line 200: id 0x7E5 is not in the protocol"),
        "{stderr}"
    );
    assert!(
        stderr.contains("unknown id 0x7E5: 2 lines in all"),
        "{stderr}"
    );
    assert!(
        stderr.contains("line 400: frame on interface \"can1\""),
        "{stderr}"
    );
    assert!(
        !stderr.contains("line 300"),
        "a repeated problem is counted: {stderr}"
    );
    assert!(stdout.contains("4 problems"), "{stdout}");
    std::fs::remove_dir_all(&dir).unwrap();
}
