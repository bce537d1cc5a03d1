//! The tuner: plan parsing and its errors, the candidates' order, shards,
//! merge (equal to the unsharded run, refusing bad shard sets), the Pareto
//! set, the robustness check, case limits, plans with a gain schedule, and
//! `hps-tune`'s command line.
//! Runs are kept short (2 s cases) so the file takes seconds.
use hps_hil::tune::check;
use hps_hil::tune::eval::{self, Shard};
use hps_hil::tune::plan::Plan;
use hps_hil::tune::result::{self, merge, pareto_set, ShardFile, TuneResult};
use hps_hil::tune::TuneError;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Where test plans pretend to live, so `../scenarios/...` resolves.
fn plan_path() -> PathBuf {
    repo().join("config/tune/test-plan.toml")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hps-tune-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A skyhook plan: `axes` (TOML lines of `[axes]`), then `cases` (its
/// `[[cases]]` tables).
fn plan_with_cases(axes: &str, cases: &str) -> String {
    format!(
        r#"name = "test"
family = "skyhook"
controller = "../hpsd.toml"
plant = "../plant.toml"
dtl_allowance = 1.5

[axes]
{axes}
{cases}"#
    )
}

/// A small plan: `axes` (TOML lines of `[axes]`) on two 2 s cases.
fn plan_text(axes: &str) -> String {
    plan_with_cases(
        axes,
        r#"
[[cases]]
scenario = "../scenarios/iso8608-c-20ms.toml"
duration_s = 2.0

[[cases]]
scenario = "../scenarios/paper.toml"
name = "paper-loaded"
payload_kg = 50.0
duration_s = 2.0
"#,
    )
}

const AXES_2X3: &str =
    "velocity_gain_s_m = [0.05, 0.2]\naccel_gain_s2_m = { log_from = 0.03, log_to = 0.27, n = 3 }";

fn parse(text: &str) -> Result<Plan, TuneError> {
    Plan::parse(text, &plan_path())
}

fn parse_err(text: &str) -> String {
    match parse(text) {
        Ok(_) => panic!("parsed: {text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn candidates_are_in_a_fixed_mixed_radix_order() {
    let p = parse(&plan_text(AXES_2X3)).unwrap();
    assert_eq!(p.n_candidates(), 6);
    // Axes by name: accel_gain_s2_m, then velocity_gain_s_m (fastest).
    let names: Vec<&str> = p.axes.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, ["accel_gain_s2_m", "velocity_gain_s_m"]);
    assert_eq!(p.axes[0].values, [0.03, 0.09, 0.27]);
    let got: Vec<(f64, f64)> = (0..6)
        .map(|i| {
            let c = p.candidate(i);
            assert_eq!(c.index, i);
            (c.weights["accel_gain_s2_m"], c.weights["velocity_gain_s_m"])
        })
        .collect();
    assert_eq!(
        got,
        [
            (0.03, 0.05),
            (0.03, 0.2),
            (0.09, 0.05),
            (0.09, 0.2),
            (0.27, 0.05),
            (0.27, 0.2)
        ]
    );
    // The same text gives the same plan identity; another value another one.
    let again = parse(&plan_text(AXES_2X3)).unwrap();
    assert_eq!(p.hash, again.hash);
    let other = parse(&plan_text(&AXES_2X3.replace("0.2]", "0.3]"))).unwrap();
    assert_ne!(p.hash, other.hash);
    // The candidate's controller is the skyhook strategy with its weights.
    let cfg = p.controller_of(&p.candidate(5)).unwrap();
    assert_eq!(cfg.raw.control.strategy, "skyhook");
    assert_eq!(cfg.raw.control.skyhook.accel_gain_s2_m, 0.27);
    assert_eq!(cfg.raw.control.skyhook.velocity_gain_s_m, 0.2);
    match cfg.core.strategy {
        hps::control::strategy::Strategy::Skyhook(k) => {
            assert_eq!((k.accel_gain_s2_m, k.velocity_gain_s_m), (0.27, 0.2));
            assert_eq!(
                k.stroke_lowpass_s,
                p.controller.raw.control.skyhook.stroke_lowpass_s
            );
        }
        other => panic!("core strategy {other:?}"),
    }
    // The payload is added sprung mass.
    assert_eq!(
        p.cases[1].plant.vehicle.m_s_kg,
        p.plant.vehicle.m_s_kg + 50.0
    );
    assert_eq!(p.cases[0].plant.vehicle.m_s_kg, p.plant.vehicle.m_s_kg);
    assert_eq!(p.cases[0].scenario.duration_s, 2.0);
}

#[test]
fn plan_errors_name_the_file_and_the_key() {
    let file = plan_path().display().to_string();
    let unknown = parse_err(&plan_text(AXES_2X3).replace("dtl_allowance", "dtl_alowance"));
    assert!(unknown.starts_with(&format!("{file}:5:")), "{unknown}");
    assert!(
        unknown.contains("unknown field `dtl_alowance`"),
        "{unknown}"
    );

    let in_case = parse_err(&plan_text(AXES_2X3).replace("payload_kg", "payload"));
    assert!(in_case.contains("unknown field `payload`"), "{in_case}");
    assert!(in_case.starts_with(&format!("{file}:18:")), "{in_case}");

    let empty = parse_err(&plan_text("velocity_gain_s_m = []"));
    assert!(empty.contains("axes.velocity_gain_s_m"), "{empty}");
    assert!(empty.contains("at least one value"), "{empty}");

    let no_axes = parse_err(&plan_text(""));
    assert!(no_axes.contains(": axes = {} is not allowed"), "{no_axes}");

    let weight = parse_err(&plan_text("damping = [1.0]"));
    assert!(weight.contains("axes.damping"), "{weight}");
    assert!(
        weight.contains("velocity_gain_s_m, accel_gain_s2_m"),
        "{weight}"
    );

    let log = parse_err(&plan_text(
        "accel_gain_s2_m = { log_from = 0.0, log_to = 1.0, n = 3 }",
    ));
    assert!(
        log.contains("log_from and log_to must be finite and > 0"),
        "{log}"
    );
    let log_key = parse_err(&plan_text(
        "accel_gain_s2_m = { from = 0.1, log_to = 1.0, n = 3 }",
    ));
    assert!(log_key.contains("unknown key `from`"), "{log_key}");
    let twice = parse_err(&plan_text("accel_gain_s2_m = [0.1, 0.1]"));
    assert!(twice.contains("appears twice"), "{twice}");

    let family = parse_err(&plan_text(AXES_2X3).replace("\"skyhook\"", "\"pid\""));
    assert!(
        family.contains("family = \"pid\" is not allowed: one of skyhook"),
        "{family}"
    );

    let full = parse_err(&plan_text(AXES_2X3).replace("paper.toml", "boot-payload.toml"));
    assert!(full.contains("cases[1].scenario"), "{full}");
    assert!(full.contains("quarter-car scenario"), "{full}");

    let speed = parse_err(&plan_text(AXES_2X3).replace(
        "duration_s = 2.0\n\n[[cases]]",
        "duration_s = 2.0\nspeed_m_s = -1.0\n\n[[cases]]",
    ));
    assert!(
        speed.contains("cases[0].speed_m_s = -1 is not allowed"),
        "{speed}"
    );

    let range = parse_err(&plan_text("accel_gain_s2_m = [-5.0]"));
    assert!(range.contains("candidate 0"), "{range}");
    assert!(range.contains("control.skyhook.accel_gain_s2_m"), "{range}");

    let dup = parse_err(
        &plan_text(AXES_2X3).replace("name = \"paper-loaded\"", "name = \"iso8608-c-20ms\""),
    );
    assert!(dup.contains("cases[1].name"), "{dup}");

    let missing = match Plan::load(Path::new("/nonexistent/plan.toml")) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("loaded a missing file"),
    };
    assert!(
        missing.starts_with("/nonexistent/plan.toml: cannot read plan"),
        "{missing}"
    );
}

#[test]
fn bad_shards_are_refused_clearly() {
    assert_eq!("1/3".parse::<Shard>().unwrap(), Shard { k: 1, count: 3 });
    for (arg, why) in [
        ("2/2", "K must be below N"),
        ("0/0", "N must be at least 1"),
        ("a/2", "is not a whole number"),
        ("-1/2", "is not a whole number"),
        ("3", "expected K/N"),
    ] {
        let e = arg.parse::<Shard>().unwrap_err().to_string();
        assert!(e.starts_with(&format!("--shard {arg}: ")), "{e}");
        assert!(e.contains(why), "{arg}: {e}");
    }
}

#[test]
fn shards_partition_the_candidates() {
    for count in 1..=7 {
        for index in 0..50 {
            let holders = (0..count)
                .filter(|&k| Shard { k, count }.holds(index))
                .count();
            assert_eq!(holders, 1, "candidate {index} of {count} shards");
        }
    }
}

/// Evaluate `shard` of `plan` as a shard file read back from its JSON.
fn shard_file(plan: &Plan, shard: Shard) -> ShardFile {
    let e = eval::evaluate(plan, shard, &|_, _| {}).unwrap();
    assert!(e.candidates.iter().all(|c| shard.holds(c.index)));
    let f = ShardFile::new(plan, shard, e);
    let text = result::to_json(&f);
    let back: ShardFile = serde_json::from_str(&text).unwrap();
    assert_eq!(result::to_json(&back), text, "the JSON round trip is exact");
    back
}

fn merged(shards: Vec<ShardFile>) -> Result<TuneResult, TuneError> {
    let files: Vec<(PathBuf, ShardFile)> = shards
        .into_iter()
        .enumerate()
        .map(|(i, s)| (PathBuf::from(format!("s{i}.json")), s))
        .collect();
    merge(&files)
}

#[test]
fn merged_shards_equal_the_unsharded_run_and_bad_sets_are_refused() {
    let plan = parse(&plan_text(AXES_2X3)).unwrap();
    let whole = merged(vec![shard_file(&plan, Shard::WHOLE)]).unwrap();
    assert_eq!(whole.candidates.len(), 6);
    assert!(whole
        .candidates
        .iter()
        .enumerate()
        .all(|(i, c)| c.index == i));
    assert!(!whole.pareto.is_empty());
    let s: Vec<ShardFile> = (0..3)
        .map(|k| shard_file(&plan, Shard { k, count: 3 }))
        .collect();
    // Any order of the shards gives the unsharded result, byte for byte.
    let m = merged(vec![s[2].clone(), s[0].clone(), s[1].clone()]).unwrap();
    assert_eq!(result::to_json(&m), result::to_json(&whole));
    assert_eq!(result::candidates_csv(&m), result::candidates_csv(&whole));

    let err = |v: Vec<ShardFile>| merged(v).unwrap_err().to_string();
    let e = err(vec![s[0].clone(), s[2].clone()]);
    assert!(e.contains("shard 1/3 missing"), "{e}");
    let e = err(vec![s[0].clone(), s[1].clone(), s[1].clone(), s[2].clone()]);
    assert!(
        e.contains("shard 1/3 given twice: s1.json and s2.json"),
        "{e}"
    );
    let e = err(vec![]);
    assert!(e.contains("no shard files"), "{e}");

    let other = parse(&plan_text(&AXES_2X3.replace("0.2]", "0.3]"))).unwrap();
    let foreign = shard_file(&other, Shard { k: 1, count: 3 });
    let e = err(vec![s[0].clone(), foreign, s[2].clone()]);
    assert!(e.contains("s1.json is from plan `test` (hash"), "{e}");
    assert!(e.contains("shards of one plan only"), "{e}");

    let two = shard_file(&plan, Shard { k: 1, count: 2 });
    let e = err(vec![s[0].clone(), two]);
    assert!(e.contains("one shard count for all"), "{e}");

    // A candidate moved into another shard's file: not its shard.
    let mut moved = s[0].clone();
    moved.candidates.push(s[1].candidates[0].clone());
    let e = err(vec![moved, s[1].clone(), s[2].clone()]);
    assert!(
        e.contains("s0.json: candidate 1 does not belong to shard 0/3"),
        "{e}"
    );
    // A candidate lost from a shard's file.
    let mut lost = s[2].clone();
    lost.candidates.pop();
    let e = err(vec![s[0].clone(), s[1].clone(), lost]);
    assert!(
        e.contains("1 candidate(s) missing from the shards: 5"),
        "{e}"
    );
    // A candidate twice in one file.
    let mut twice = s[0].clone();
    twice.candidates.push(s[0].candidates[0].clone());
    let e = err(vec![twice, s[1].clone(), s[2].clone()]);
    assert!(e.contains("candidate 0 appears twice"), "{e}");
}

#[test]
fn pareto_set_of_a_hand_made_set() {
    // (index, Wk ratio, DTL ratio)
    let pts = [
        (0, 0.9, 1.0),
        (1, 0.8, 1.1),
        (2, 0.85, 1.2), // dominated by 1
        (3, 0.7, 1.3),
        (4, 0.7, 1.3), // equal to 3: both kept
        (5, 0.95, 0.9),
        (6, 0.95, 1.0), // dominated by 5 (and 0)
        (7, 0.6, 1.5),
        (8, 0.6, 1.6), // dominated by 7
    ];
    assert_eq!(pareto_set(&pts), [7, 3, 4, 1, 0, 5]);
    assert!(pareto_set(&[]).is_empty());
    assert_eq!(pareto_set(&[(3, 1.0, 1.0)]), [3]);
}

#[test]
fn chosen_is_the_lowest_wk_within_the_allowance() {
    let plan = parse(&plan_text(AXES_2X3)).unwrap();
    let r = merged(vec![shard_file(&plan, Shard::WHOLE)]).unwrap();
    let within: Vec<usize> = r
        .pareto
        .iter()
        .copied()
        .filter(|&i| r.candidates[i].aggregate.dtl_ratio <= 1.5)
        .collect();
    assert_eq!(r.chosen, within.first().copied());
    let best = result::choose(&r.candidates, &r.pareto, 0.0);
    assert_eq!(best, None, "no candidate has a DTL ratio <= 0");
    let any = result::choose(&r.candidates, &r.pareto, f64::INFINITY);
    assert_eq!(any, r.pareto.first().copied());
}

#[test]
fn robustness_check_runs_every_perturbation_and_validates_them() {
    let plan = parse(&plan_text(AXES_2X3)).unwrap();
    let r = merged(vec![shard_file(&plan, Shard::WHOLE)]).unwrap();
    let c = check::check(&plan, &r, Some(4)).unwrap();
    assert_eq!(c.candidate, 4);
    assert_eq!(c.rows.len(), 7, "nominal + mass x2 + precharge B x2 + A x2");
    assert_eq!(c.rows[0].perturbation, "nominal");
    assert!(c.rows[0].wk_gain_m_s2 > 0.0);
    assert_eq!(c.rows[0].gain_kept, 1.0);
    assert_eq!(c.pass, c.rows.iter().all(|r| r.pass));
    // A precharge a +15 % perturbation puts above its static pressure.
    let dir = tmp("precharge");
    let plant = dir.join("plant.toml");
    std::fs::write(&plant, "[accumulator_a]\nprecharge_pa = 14e5\n").unwrap();
    let text = plan_text(AXES_2X3).replace(
        "\"../plant.toml\"",
        &format!("{:?}", plant.display().to_string()),
    );
    let tight = parse(&text).unwrap();
    let rt = merged(vec![shard_file(&tight, Shard::WHOLE)]).unwrap();
    let e = check::check(&tight, &rt, Some(0)).unwrap_err().to_string();
    assert!(e.contains("perturbation `precharge A +15 %`"), "{e}");
    assert!(e.contains("accumulator_a.precharge_pa"), "{e}");
    // A result of another plan is refused.
    let e = check::check(&tight, &r, Some(0)).unwrap_err().to_string();
    assert!(e.contains("the result is of plan `test`"), "{e}");
}

fn tune(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hps-tune"))
        .current_dir(repo())
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn command_line_writes_the_files_and_errors_in_one_line() {
    let dir = tmp("cli");
    let plan = dir.join("plan.toml");
    let text = plan_text("accel_gain_s2_m = [0.06, 0.24]")
        .replace("../", &format!("{}/config/", repo().display()));
    std::fs::write(&plan, text).unwrap();
    let p = plan.to_str().unwrap();
    let out = dir.join("whole");
    let o = tune(&["run", p, "--out", out.to_str().unwrap(), "--jobs", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["result.json", "candidates.csv", "pareto.svg"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(out.join("candidates.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3);
    assert!(
        csv.starts_with("index,accel_gain_s2_m,wk_ratio,dtl_ratio,"),
        "{csv}"
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("hps-tune: 6/6 runs (100 %)"), "{stderr}");
    let json = std::fs::read_to_string(out.join("result.json")).unwrap();
    assert!(
        !json.contains(&dir.display().to_string()),
        "no paths in the result"
    );

    let shard = dir.join("s1");
    let o = tune(&["run", p, "--shard", "1/2", "--out", shard.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(shard.join("shard.json").is_file());

    for (args, msg) in [
        (
            vec!["run", p, "--out", "x", "--shard", "2/2"],
            "hps-tune: error: --shard 2/2: K must be below N",
        ),
        (
            vec![
                "merge",
                "--out",
                "x",
                shard.join("shard.json").to_str().unwrap(),
            ],
            "hps-tune: error: merge: shard 0/2 missing (of 2)",
        ),
        (
            vec![
                "merge",
                "--out",
                "x",
                out.join("result.json").to_str().unwrap(),
            ],
            "format is \"hps-tune-result/2\", expected \"hps-tune-shard/2\"",
        ),
        (
            vec![
                "check",
                p,
                out.join("result.json").to_str().unwrap(),
                "--out",
                "x",
                "--candidate",
                "9",
            ],
            "hps-tune: error: candidate 9: the plan has 2 candidates",
        ),
    ] {
        let o = tune(&args);
        assert!(!o.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(msg), "{args:?}: {err}");
    }
}

#[test]
fn a_design_that_hits_the_stops_fails_the_check_with_exit_1() {
    // Strong skyhook with slow levelling, loaded car on a rough road at
    // 10 m/s: the strut reaches its end stops.
    let dir = tmp("fails");
    let config = repo().join("config");
    let plan = dir.join("plan.toml");
    std::fs::write(
        &plan,
        format!(
            r#"name = "fails"
family = "skyhook"
controller = "{c}/hpsd.toml"
plant = "{c}/plant.toml"
[axes]
accel_gain_s2_m = [0.96]
stroke_lowpass_s = [0.5]
[[cases]]
scenario = "{c}/scenarios/iso8608-c-20ms.toml"
speed_m_s = 10.0
payload_kg = 100.0
duration_s = 20.0
"#,
            c = config.display()
        ),
    )
    .unwrap();
    let (p, out) = (plan.to_str().unwrap(), dir.join("run"));
    let o = tune(&["run", p, "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("1 candidates, 0 feasible, Pareto set of 0"),
        "{stdout}"
    );
    assert!(stdout.contains("no candidate chosen"), "{stdout}");
    let res = out.join("result.json");
    let chk = dir.join("check");
    // No chosen candidate: check asks for one.
    let o = tune(&[
        "check",
        p,
        res.to_str().unwrap(),
        "--out",
        chk.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("no chosen candidate"), "{err}");
    assert!(err.contains("give --candidate I"), "{err}");
    let o = tune(&[
        "check",
        p,
        res.to_str().unwrap(),
        "--out",
        chk.to_str().unwrap(),
        "--candidate",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("s on an end stop"), "{stdout}");
    assert!(stdout.contains("FAIL: not stable"), "{stdout}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("hps-tune: error: candidate 0 fails the robustness check"),
        "{err}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(chk.join("check.json")).unwrap()).unwrap();
    assert_eq!(report["pass"], false);
    assert_eq!(report["rows"][0]["stable"], false);
}

/// The LQG family end to end: a small plan designs and simulates each
/// candidate; `hps-tune design --from-result` writes the chosen design as a
/// gains file hpsd loads, and it is the design of the chosen weights;
/// design errors name the option.
#[test]
fn lqg_plan_runs_and_its_choice_becomes_a_gains_file() {
    let dir = tmp("lqg");
    let out = dir.join("run");
    let o = tune(&[
        "run",
        "config/tune/lqg-quick.toml",
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = hps_hil::tune::result::read_result(&out.join("result.json")).unwrap();
    assert_eq!(r.plan.family, "lqg");
    assert_eq!(r.candidates.len(), 4);
    let chosen = r.chosen.expect("a chosen candidate");
    // Every candidate rides better than the passive car on these roads.
    for c in &r.candidates {
        assert!(c.aggregate.wk_ratio < 1.0, "{:?}", c.aggregate);
    }
    let gains = dir.join("gains.toml");
    let result = out.join("result.json");
    let o = tune(&[
        "design",
        "--from-result",
        result.to_str().unwrap(),
        "--out",
        gains.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let g = hps::control::lqg::LqgGains::load(&gains).unwrap();
    for (name, v) in &r.candidates[chosen].weights {
        assert_eq!(g.design[name], *v, "{name}");
    }
    // A skyhook result is not an LQG design; an unknown option is named.
    let o = tune(&[
        "design",
        "--out",
        gains.to_str().unwrap(),
        "--set",
        "rho_x=1",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("rho_x"), "{err}");
    let sky = dir.join("sky");
    let o = tune(&[
        "run",
        "config/tune/skyhook-quick.toml",
        "--out",
        sky.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = tune(&[
        "design",
        "--from-result",
        sky.join("result.json").to_str().unwrap(),
        "--out",
        gains.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("not of `lqg`"), "{err}");
}

/// Write `plan` (its `../` paths made the repository's config folder) to
/// `dir/plan.toml`, `hps-tune run` it into `dir/run`, which must succeed;
/// returns `dir/run`.
fn run_plan_file(dir: &Path, plan: &str) -> PathBuf {
    let plan_file = dir.join("plan.toml");
    let config_dir = format!("{}/", repo().join("config").display());
    std::fs::write(&plan_file, plan.replace("../", &config_dir)).unwrap();
    let out = dir.join("run");
    let o = tune(&[
        "run",
        plan_file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// `hps-tune design` of candidate 1 of `result` with the shipped schedule
/// into `gains`, which must succeed; the file as hpsd loads it.
fn design_candidate_1(result: &Path, gains: &Path) -> hps::control::lqg::LqgGains {
    let o = tune(&[
        "design",
        "--from-result",
        result.to_str().unwrap(),
        "--candidate",
        "1",
        "--schedule",
        "config/lqg-schedule.toml",
        "--out",
        gains.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    hps::control::lqg::LqgGains::load(gains).unwrap()
}

/// A one-case LQG plan with a gain schedule and a limit on its case.
fn schedule_plan(limit: &str, axes: &str) -> String {
    format!(
        r#"name = "sched"
family = "lqg"
controller = "../hpsd.toml"
plant = "../plant.toml"
schedule = "../lqg-schedule.toml"

[axes]
rho_stroke = [500.0]
{axes}

[[cases]]
scenario = "../scenarios/paper.toml"
duration_s = 3.0
{limit}
"#
    )
}

#[test]
fn case_limits_and_schedule_axes_are_checked_with_the_key() {
    let axes = "\"schedule.point0.rho_dtl\" = [30.0, 80.0]";
    let ok = parse(&schedule_plan("[cases.limit]\nratio = 1.1", axes)).unwrap();
    assert_eq!(ok.n_candidates(), 2);
    let l = ok.cases[0].limit.as_ref().unwrap();
    assert_eq!(
        (l.against.as_str(), l.ratio, l.metrics.len()),
        ("passive", 1.1, 8)
    );
    for (limit, want) in [
        (
            "[cases.limit]\nratio = 1.1\nagainst = \"skyhook\"",
            "cases[0].limit.against = \"skyhook\" is not allowed",
        ),
        ("[cases.limit]\nratio = -1.0", "cases[0].limit.ratio = -1"),
        (
            "[cases.limit]\nratio = 1.1\nmetrics = [\"comfort\"]",
            "cases[0].limit.metrics = \"comfort\" is not allowed: some of wk_rms, peak_body_accel",
        ),
        (
            "[cases.limit]\nratio = 1.1\nmetrics = []",
            "cases[0].limit.metrics = []",
        ),
        ("[cases.limit]\nratio = 1.1\nmax = 2", "unknown field `max`"),
    ] {
        let e = parse_err(&schedule_plan(limit, axes));
        assert!(e.contains(want), "{want:?} not in {e}");
    }
    // Schedule axes need a schedule, and one of its points.
    let e =
        parse_err(&schedule_plan("", axes).replace("schedule = \"../lqg-schedule.toml\"\n", ""));
    assert!(
        e.contains("axes.schedule.point0.rho_dtl") && e.contains("not a weight"),
        "{e}"
    );
    let e = parse_err(&schedule_plan("", "\"schedule.point7.rho_dtl\" = [30.0]"));
    assert!(e.contains("axes.schedule.point7.rho_dtl"), "{e}");
    let e = parse_err(&schedule_plan(
        "",
        "\"schedule.point0.road_gd0_m3\" = [1e-3]",
    ));
    assert!(
        e.contains("schedule.point0.rho_dtl"),
        "the names are listed: {e}"
    );
    let e = parse_err(&plan_text(AXES_2X3).replace(
        "dtl_allowance = 1.5",
        "dtl_allowance = 1.5\nschedule = \"../lqg-schedule.toml\"",
    ));
    assert!(e.contains("lqg family only"), "{e}");
}

#[test]
fn a_limit_decides_feasibility_and_a_scheduled_choice_becomes_a_gains_file() {
    use hps_hil::tune::eval::{evaluate, Metric, METRICS};
    let axes = "\"schedule.point2.rho_dtl\" = [30.0, 80.0]";
    // Against the hydro-neutral car, on the metrics the paper-road goal names.
    let limit = "[cases.limit]\nagainst = \"hydro-neutral\"\nratio = 1.05\n\
                 metrics = [\"wk_rms\", \"peak_body_disp\", \"dtl_rms\"]";
    let plan = parse(&schedule_plan(limit, axes)).unwrap();
    let ev = evaluate(&plan, Shard::WHOLE, &|_, _| {}).unwrap();
    let neutral = ev.baselines[0]
        .neutral
        .clone()
        .expect("the hydro-neutral reference");
    assert_ne!(neutral, ev.baselines[0].metrics);
    for c in &ev.candidates {
        let lr = c.cases[0].limit.as_ref().expect("a limit result");
        // The worst ratio, recomputed from the metrics.
        let m = &c.cases[0].metrics;
        let worst = [Metric::WkRms, Metric::PeakBodyDisp, Metric::DtlRms]
            .iter()
            .map(|k| k.of(m) / k.of(&neutral))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            (lr.worst_ratio - worst).abs() < 1e-12,
            "{lr:?} against {worst}"
        );
        assert_eq!(lr.within, worst <= 1.05);
        assert_eq!(
            c.aggregate.feasible,
            lr.within && c.aggregate.stop_contact_s == 0.0
        );
    }
    // A limit no car meets: nothing is feasible.
    let strict = parse(&schedule_plan("[cases.limit]\nratio = 0.01", axes)).unwrap();
    let ev = evaluate(&strict, Shard::WHOLE, &|_, _| {}).unwrap();
    assert!(ev.candidates.iter().all(|c| !c.aggregate.feasible));
    assert_eq!(METRICS.len(), 8);

    // The command line: run, then design the choice with the plan's schedule.
    let dir = tmp("sched");
    let out = run_plan_file(&dir, &schedule_plan(limit, axes));
    let result = out.join("result.json");
    let gains = dir.join("g.toml");
    let o = tune(&[
        "design",
        "--from-result",
        result.to_str().unwrap(),
        "--candidate",
        "1",
        "--out",
        gains.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("give the plan's schedule file with --schedule"),
        "{err}"
    );
    let g = design_candidate_1(&result, &gains);
    let s = g.schedule.expect("a schedule");
    let rough = (0..s.len)
        .max_by(|&a, &b| s.wheel_accel_rms_m_s2[a].total_cmp(&s.wheel_accel_rms_m_s2[b]))
        .unwrap();
    assert_eq!(g.schedule_design[rough]["rho_dtl"], 80.0);
}

/// The LQG family's reflex weights: a plan searches the reflex's spool,
/// each candidate's design carries it, and `hps-tune design --from-result`
/// writes it into the gains file; a reflex setting without its spool is
/// refused at load.
#[test]
fn reflex_weights_reach_the_design_and_the_gains_file() {
    let axes = "\"reflex.spool\" = [0.0, -0.5]\n\"reflex.max_wheel_accel_rms_m_s2\" = [32.0]\n\
                \"reflex.overload_load_share\" = [1.5]\n\"reflex.overload_spool_min\" = [0.1]";
    let plan = parse(&schedule_plan("", axes)).unwrap();
    assert_eq!(plan.n_candidates(), 2);
    let ev = evaluate_plan(&plan);
    // The reflex acts in the paper road's first 3 s (the sine bump's
    // lift-off): the two spools ride it differently.
    let m: Vec<_> = ev.iter().map(|c| c.cases[0].metrics.clone()).collect();
    assert_ne!(m[0], m[1]);
    let e = parse_err(&schedule_plan("", "\"reflex.liftoff_load_share\" = [0.1]"));
    assert!(e.contains("reflex.spool"), "{e}");
    let e = parse_err(&schedule_plan("", "\"reflex.spool\" = [-2.0]"));
    assert!(e.contains("reflex.spool"), "{e}");
    let e = parse_err(&schedule_plan(
        "",
        "\"reflex.spool\" = [-0.5]\n\"reflex.overload_load_share\" = [1.5]",
    ));
    assert!(e.contains("go together"), "{e}");
    let e = parse_err(&schedule_plan(
        "",
        "\"reflex.spool\" = [-0.5]\n\"reflex.overload_load_share\" = [0.5]\n\
         \"reflex.overload_spool_min\" = [0.1]",
    ));
    assert!(e.contains("reflex.overload_load_share"), "{e}");

    let dir = tmp("reflex");
    let out = run_plan_file(&dir, &schedule_plan("", axes));
    let gains = dir.join("g.toml");
    let g = design_candidate_1(&out.join("result.json"), &gains);
    let r = g.reflex.expect("the candidate's reflex");
    assert_eq!((r.spool, r.max_wheel_accel_rms_m_s2), (-0.5, 32.0));
    assert_eq!(r.liftoff_load_share, 0.05);
    assert_eq!((r.overload_load_share, r.overload_spool_min), (1.5, 0.1));
}

fn evaluate_plan(plan: &Plan) -> Vec<hps_hil::tune::eval::CandidateResult> {
    hps_hil::tune::eval::evaluate(plan, Shard::WHOLE, &|_, _| {})
        .unwrap()
        .candidates
}

/// The shipped class D scenario (its road's seed is 2).
fn d_scenario() -> PathBuf {
    repo().join("config/scenarios/iso8608-d-10ms.toml")
}

/// [`d_scenario`] on `seed`, written into `dir`; its path.
fn d_road_on_seed(dir: &Path, seed: u64) -> PathBuf {
    let text = std::fs::read_to_string(d_scenario()).unwrap();
    assert_eq!(text.matches("\nseed = 2\n").count(), 1, "{text}");
    let path = dir.join(format!("d-seed{seed}.toml"));
    std::fs::write(
        &path,
        text.replace("\nseed = 2\n", &format!("\nseed = {seed}\n")),
    )
    .unwrap();
    path
}

/// A `[[cases]]` table on `scenario` at 12 m/s for 2 s, with `extra` lines.
fn d_case(scenario: &Path, extra: &str) -> String {
    format!(
        "\n[[cases]]\nscenario = {:?}\nspeed_m_s = 12.0\nduration_s = 2.0\n{extra}\n",
        scenario.display().to_string()
    )
}

/// The plan of `axes` on one [`d_case`] of the shipped scenario with
/// `seeds = SEEDS` and `limit`.
fn ensemble_plan(axes: &str, seeds: &str, limit: &str) -> Plan {
    let case = d_case(&d_scenario(), &format!("seeds = \"{seeds}\"\n{limit}"));
    parse(&plan_with_cases(axes, &case)).unwrap()
}

/// The plan of `axes` on two [`d_case`]s without `seeds`, `seed3` and
/// `seed5`, on the scenario edited to seed 3 and 5 (files in `dir`), each
/// with `limit`.
fn seed_apart_plan(dir: &Path, axes: &str, limit: &str) -> Plan {
    let cases: String = [3, 5]
        .iter()
        .map(|&s| {
            d_case(
                &d_road_on_seed(dir, s),
                &format!("name = \"seed{s}\"\n{limit}"),
            )
        })
        .collect();
    parse(&plan_with_cases(axes, &cases)).unwrap()
}

/// Assert `got` is, field by field within 1e-12 relative, the mean of
/// `runs` (averaged here from their JSON, not by the tuner's code).
fn assert_mean_of(got: &eval::CaseMetrics, runs: &[&eval::CaseMetrics], what: &str) {
    let got = serde_json::to_value(got).unwrap();
    let runs: Vec<serde_json::Value> = runs
        .iter()
        .map(|r| serde_json::to_value(r).unwrap())
        .collect();
    let fields = got.as_object().unwrap();
    assert_eq!(fields.len(), 9, "{what}: every field of CaseMetrics");
    for (key, v) in fields {
        let want = runs.iter().map(|r| r[key].as_f64().unwrap()).sum::<f64>() / runs.len() as f64;
        let v = v.as_f64().unwrap();
        assert!(
            (v - want).abs() <= 1e-12 * want.abs(),
            "{what}: {key} = {v}, the mean of the seeds is {want}"
        );
    }
}

const D_LIMIT: &str = "[cases.limit]\nagainst = \"hydro-neutral\"\nratio = 1.05\n\
                       metrics = [\"wk_rms\", \"peak_body_disp\", \"dtl_rms\"]";

/// `seeds = "3,5"` on the seed-2 scenario: every car's metrics (passive,
/// hydro-neutral, each candidate, the check's runs) are the means of two
/// cases on scenario files edited to seed 3 and 5, the speed and duration
/// overrides on each road; the progress counts a run per seed.
#[test]
fn a_case_over_seeds_is_the_mean_of_the_cases_on_each_seed() {
    let axes = "accel_gain_s2_m = [0.06, 0.24]";
    let ensemble = ensemble_plan(axes, "3,5", D_LIMIT);
    let c = &ensemble.cases[0];
    assert_eq!(c.seeds.as_ref().unwrap().seeds(), [3, 5]);
    let seeds: Vec<Option<u64>> = c.roads.iter().map(|r| r.seed).collect();
    assert_eq!(seeds, [Some(3), Some(5)]);
    for r in &c.roads {
        assert_eq!((r.scenario.speed_m_s, r.scenario.duration_s), (12.0, 2.0));
    }
    let apart = seed_apart_plan(&tmp("seeds-mean"), axes, D_LIMIT);

    let calls = std::sync::atomic::AtomicUsize::new(0);
    let totals = std::sync::Mutex::new(std::collections::BTreeSet::new());
    let ev = eval::evaluate(&ensemble, Shard::WHOLE, &|_, total| {
        calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        totals.lock().unwrap().insert(total);
    })
    .unwrap();
    // Two seeds, for the passive car and the two candidates.
    assert_eq!(calls.into_inner(), 6);
    let totals: Vec<usize> = totals.into_inner().unwrap().into_iter().collect();
    assert_eq!(totals, [6]);
    let sep = eval::evaluate(&apart, Shard::WHOLE, &|_, _| {}).unwrap();
    let (b, s3, s5) = (&ev.baselines[0], &sep.baselines[0], &sep.baselines[1]);
    assert_ne!(s3.metrics, s5.metrics, "two roads");
    assert_eq!(b.seeds.as_deref(), Some(&[3, 5][..]));
    assert_eq!((s3.seeds.as_ref(), s5.seeds.as_ref()), (None, None));
    assert_mean_of(&b.metrics, &[&s3.metrics, &s5.metrics], "passive");
    let neutral = |b: &eval::Baseline| b.neutral.clone().expect("the hydro-neutral reference");
    assert_mean_of(&neutral(b), &[&neutral(s3), &neutral(s5)], "hydro-neutral");
    for (e, a) in ev.candidates.iter().zip(&sep.candidates) {
        let what = format!("candidate {}", e.index);
        let m = &e.cases[0].metrics;
        assert_mean_of(m, &[&a.cases[0].metrics, &a.cases[1].metrics], &what);
        // The ratios are of the ensemble means.
        let wk = m.wk_rms_m_s2 / b.metrics.wk_rms_m_s2;
        assert!((e.cases[0].wk_ratio - wk).abs() <= 1e-12 * wk, "{what}");
        assert!(e.cases[0].wk_ratio != a.cases[0].wk_ratio, "{what}");
    }

    // The check runs each case through the same path: its nominal row is
    // the evaluation's runs, bit for bit.
    let r = merged(vec![shard_file(&ensemble, Shard::WHOLE)]).unwrap();
    assert_eq!(r.baselines[0].seeds.as_deref(), Some(&[3, 5][..]));
    let chk = check::check(&ensemble, &r, Some(1)).unwrap();
    assert_eq!(chk.rows[0].cases[0].passive, b.metrics);
    assert_eq!(
        chk.rows[0].cases[0].active,
        ev.candidates[1].cases[0].metrics
    );
}

/// `seeds = "2"` on a scenario whose own seed is 2 evaluates bit for bit
/// as the case without `seeds`; only the identity and the baseline's
/// `seeds` differ. A plan without `seeds` has the key nowhere, and its
/// result (as one written before `seeds` existed) reads back.
#[test]
fn the_scenarios_own_seed_as_seeds_changes_no_result() {
    let axes = "accel_gain_s2_m = [0.06, 0.24]";
    let plain = parse(&plan_with_cases(axes, &d_case(&d_scenario(), D_LIMIT))).unwrap();
    let seeded = ensemble_plan(axes, "2", D_LIMIT);
    assert_eq!(plain.cases[0].roads.len(), 1);
    assert_eq!(plain.cases[0].roads[0].seed, None);
    assert_eq!(seeded.cases[0].roads[0].seed, Some(2));
    assert!(plain.cases[0].seeds.is_none());
    assert_ne!(plain.hash, seeded.hash, "the seeds are in the identity");
    assert!(!plain.identity().to_string().contains("seeds"));
    let p = eval::evaluate(&plain, Shard::WHOLE, &|_, _| {}).unwrap();
    let s = eval::evaluate(&seeded, Shard::WHOLE, &|_, _| {}).unwrap();
    assert_eq!(
        result::to_json(&p.candidates),
        result::to_json(&s.candidates)
    );
    assert_eq!(p.baselines[0].metrics, s.baselines[0].metrics);
    assert_eq!(p.baselines[0].neutral, s.baselines[0].neutral);
    assert_eq!(s.baselines[0].seeds.as_deref(), Some(&[2][..]));
    let json = result::to_json(&merged(vec![shard_file(&plain, Shard::WHOLE)]).unwrap());
    assert!(!json.contains("seeds"), "{json}");
    let file = tmp("seeds-old").join("result.json");
    std::fs::write(&file, &json).unwrap();
    let back = result::read_result(&file).unwrap();
    assert_eq!(back.baselines[0].seeds, None);
    assert_eq!(result::to_json(&back), json);
    let with = result::to_json(&merged(vec![shard_file(&seeded, Shard::WHOLE)]).unwrap());
    assert!(with.contains("\"seeds\": [\n        2\n      ]"), "{with}");
}

#[test]
fn seeds_are_refused_off_an_iso8608_road_and_when_malformed() {
    let on_c = |seeds: &str| {
        plan_text(AXES_2X3).replacen(
            "duration_s = 2.0\n",
            &format!("duration_s = 2.0\nseeds = {seeds}\n"),
            1,
        )
    };
    let c = "iso8608-c-20ms";
    for (plan, key, case, why) in [
        (
            plan_text(AXES_2X3).replace("payload_kg = 50.0", "payload_kg = 50.0\nseeds = \"2-5\""),
            "cases[1].seeds = \"2-5\" is not allowed",
            "paper-loaded",
            "is `paper`, not `iso8608`",
        ),
        (
            on_c("\"5-3\""),
            "cases[0].seeds = \"5-3\" is not allowed",
            c,
            "seed range `5-3` is reversed",
        ),
        (
            on_c("\"2,x\""),
            "cases[0].seeds = \"2,x\" is not allowed",
            c,
            "seed item `x` is not a seed",
        ),
        (
            on_c("2.5"),
            "cases[0].seeds = 2.5 is not allowed",
            c,
            "as a string",
        ),
        (
            on_c("\"0-1000\""),
            "cases[0].seeds = \"0-1000\" is not allowed",
            c,
            "at most 1000 seeds per case (1001 given)",
        ),
        (
            on_c("\"0-200000\""),
            "cases[0].seeds = \"0-200000\" is not allowed",
            c,
            "at most 1000 seeds per case (200001 or more given)",
        ),
    ] {
        let e = parse_err(&plan);
        assert!(e.contains(key), "{key:?} not in {e}");
        assert!(e.contains(&format!("(case `{case}`)")), "{e}");
        assert!(e.contains(why), "{why:?} not in {e}");
    }
    // One seed may be written as an integer.
    let p = parse(&on_c("7")).unwrap();
    assert_eq!(p.cases[0].seeds.as_ref().unwrap().seeds(), [7]);
    assert_eq!(p.runs_per_car(), 2);
}

/// A limit on an ensemble case is decided by the ensemble's means: a ratio
/// between the means' worst ratio and the worst single seed's makes the
/// candidate feasible though one seed alone is not within it.
#[test]
fn a_limit_over_seeds_is_decided_by_the_means() {
    let dir = tmp("seeds-limit");
    let axes = "accel_gain_s2_m = [0.06]";
    let at = |ratio: f64| D_LIMIT.replace("ratio = 1.05", &format!("ratio = {ratio}"));
    let apart = evaluate_plan(&seed_apart_plan(&dir, axes, D_LIMIT));
    let worst_seed = apart[0]
        .cases
        .iter()
        .map(|c| c.limit.as_ref().unwrap().worst_ratio)
        .fold(f64::NEG_INFINITY, f64::max);
    let ev = evaluate_plan(&ensemble_plan(axes, "3,5", D_LIMIT));
    let mean = ev[0].cases[0].limit.as_ref().unwrap().worst_ratio;
    // A ratio of sums lies between the seeds' ratios.
    assert!(mean < worst_seed, "{mean} against {worst_seed}");
    assert_eq!(ev[0].aggregate.stop_contact_s, 0.0);
    let between = (mean + worst_seed) / 2.0;
    let ev = evaluate_plan(&ensemble_plan(axes, "3,5", &at(between)));
    let lr = ev[0].cases[0].limit.as_ref().unwrap();
    assert!(lr.within && ev[0].aggregate.feasible, "{lr:?}");
    assert_eq!(lr.worst_ratio, mean);
    let apart = evaluate_plan(&seed_apart_plan(&dir, axes, &at(between)));
    assert!(!apart[0].aggregate.feasible, "one seed alone is beyond it");
    // Below the means' ratio: infeasible.
    let tight = evaluate_plan(&ensemble_plan(axes, "3,5", &at(mean * 0.99)));
    assert!(!tight[0].aggregate.feasible);
}

/// Every plan shipped in config/tune loads (its scenarios, overrides, seeds,
/// limits and axes all valid); the schedule file beside them is not a plan.
#[test]
fn every_shipped_plan_loads() {
    let dir = repo().join("config/tune");
    let mut plans = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        if !text.lines().any(|l| l.starts_with("family = ")) {
            assert!(
                text.contains("[[point]]"),
                "{} is neither a plan nor a schedule",
                path.display()
            );
            continue;
        }
        let plan = Plan::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(plan.n_candidates() > 0, "{}", path.display());
        plans.push(plan.name.clone());
    }
    plans.sort();
    assert!(plans.len() >= 8, "{plans:?}");
    assert!(plans.contains(&"lqg-rough-seeds".to_string()), "{plans:?}");
}

#[test]
fn the_shipped_gains_files_regenerate_from_their_own_headers() {
    // Each shipped gains file says how it was made (its `# Regenerate:`
    // line: every option and every reflex setting, the guards included):
    // running that line gives the same file, byte for byte, but for the
    // path it is written to.
    for name in ["lqg-quarter.toml", "lqg-fullcar.toml"] {
        let shipped = std::fs::read_to_string(repo().join("config").join(name)).unwrap();
        let line = shipped
            .lines()
            .find_map(|l| l.strip_prefix("# Regenerate: hps-tune "))
            .unwrap_or_else(|| panic!("{name} has no Regenerate line"));
        let target = format!("config/{name}");
        let out = tmp(name).join(name).display().to_string();
        let args: Vec<&str> = line
            .split(' ')
            .map(|a| if a == target { out.as_str() } else { a })
            .collect();
        let o = tune(&args);
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let again = std::fs::read_to_string(&out)
            .unwrap()
            .replace(&out, &target);
        assert!(again == shipped, "{name}: regenerated differently");
    }
}
