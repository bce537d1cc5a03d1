//! `hps-sim roads` end to end: its per-seed metrics equal plain `hps-sim`
//! runs of the scenario with the seed edited in, its summary is computed
//! from them, and bad input is refused with one line and nothing written.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hps-sim-roads-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hps-sim"))
        .current_dir(repo())
        .args(args)
        .output()
        .unwrap()
}

fn ok(o: Output) -> Output {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

fn one_line_error(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "succeeded: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    err
}

const SCENARIO: &str = "config/scenarios/iso8608-d-10ms.toml";
const METRICS: [&str; 7] = [
    "wk_rms_m_s2",
    "peak_body_accel_m_s2",
    "vdv_m_s175",
    "dtl_rms",
    "liftoff_s",
    "stroke_peak_m",
    "peak_body_disp_m",
];

#[test]
fn each_seed_equals_a_plain_run_of_the_scenario_with_that_seed() {
    let out = tmp("ensemble");
    let o = ok(sim(&[
        "roads",
        SCENARIO,
        "--seeds",
        "7,3",
        "--duration",
        "4",
        "--variant",
        "hydro-lqg",
        "--jobs",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("2 seeds (3,7)"), "{stdout}");
    assert!(stdout.contains("hydro-lqg"), "{stdout}");
    assert!(!stdout.contains("hydro-skyhook"), "{stdout}");

    // roads.csv: passive first on each seed, seeds ascending.
    let csv = std::fs::read_to_string(out.join("roads.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..2], ["seed", "variant"]);
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let keys: Vec<(&str, &str)> = rows.iter().map(|r| (r[0], r[1])).collect();
    assert_eq!(
        keys,
        [
            ("3", "passive"),
            ("3", "hydro-lqg"),
            ("7", "passive"),
            ("7", "hydro-lqg")
        ]
    );

    // Each seed against a plain run of a scenario file with that seed.
    let text = std::fs::read_to_string(repo().join(SCENARIO)).unwrap();
    assert!(
        text.contains("\nseed = 2\n"),
        "the scenario's seed line moved"
    );
    let mut wk = std::collections::HashMap::new();
    for seed in ["3", "7"] {
        let dir = tmp(&format!("plain-{seed}"));
        let file = dir.join("scenario.toml");
        std::fs::write(
            &file,
            text.replace("\nseed = 2\n", &format!("\nseed = {seed}\n")),
        )
        .unwrap();
        ok(sim(&[
            file.to_str().unwrap(),
            "--duration",
            "4",
            "--variant",
            "passive",
            "--variant",
            "hydro-lqg",
            "--out",
            dir.to_str().unwrap(),
        ]));
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap())
                .unwrap();
        for run in report["runs"].as_array().unwrap() {
            let name = run["name"].as_str().unwrap();
            let row = rows
                .iter()
                .find(|r| r[0] == seed && r[1] == name)
                .unwrap_or_else(|| panic!("no row for seed {seed} {name}"));
            for metric in METRICS {
                let col = header.iter().position(|h| *h == metric).unwrap();
                let got: f64 = row[col].parse().unwrap();
                let want = run["metrics"][metric].as_f64().unwrap();
                assert_eq!(got, want, "seed {seed} {name} {metric}");
            }
            wk.insert(
                (seed, name.to_string()),
                run["metrics"]["wk_rms_m_s2"].as_f64().unwrap(),
            );
        }
    }

    // roads.json's summary: the mean of the per-seed Wk ratios.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("roads.json")).unwrap()).unwrap();
    assert_eq!(report["seeds"], serde_json::json!([3, 7]));
    assert_eq!(report["seeds_spec"], "3,7");
    let lqg = &report["summary"]["variants"][1];
    assert_eq!(lqg["variant"], "hydro-lqg");
    let wk_summary = &lqg["metrics"][0];
    assert_eq!(wk_summary["metric"], "wk_rms_m_s2");
    let r = |s: &str| wk[&(s, "hydro-lqg".to_string())] / wk[&(s, "passive".to_string())];
    let mean = (r("3") + r("7")) / 2.0;
    let got = wk_summary["mean_ratio"].as_f64().unwrap();
    assert!((got - mean).abs() < 1e-12, "{got} against {mean}");
    let worst = r("3").max(r("7"));
    assert!((wk_summary["worst_ratio"].as_f64().unwrap() - worst).abs() < 1e-12);
    let worst_seed = if r("3") >= r("7") { 3 } else { 7 };
    assert_eq!(wk_summary["worst_seed"], worst_seed);
}

#[test]
fn bad_input_is_refused_with_one_line_and_nothing_written() {
    let out = tmp("refused");
    let dir = out.join("never");
    let d = dir.to_str().unwrap();
    for (args, needle) in [
        (
            vec![
                "roads",
                "config/scenarios/paper.toml",
                "--seeds",
                "2-3",
                "--out",
                d,
            ],
            "not `iso8608`",
        ),
        (
            vec!["roads", SCENARIO, "--seeds", "5-3", "--out", d],
            "reversed",
        ),
        (vec!["roads", SCENARIO, "--seeds", "2,x", "--out", d], "`x`"),
        (
            vec!["roads", SCENARIO, "--seeds", "2,2", "--out", d],
            "twice",
        ),
        (
            vec!["roads", SCENARIO, "--seeds", "2", "--jobs", "0", "--out", d],
            "--jobs 0",
        ),
        (
            vec![
                "roads",
                SCENARIO,
                "--seeds",
                "2",
                "--duration=-1",
                "--out",
                d,
            ],
            "--duration",
        ),
        (
            vec![
                "roads",
                "config/scenarios/no-such.toml",
                "--seeds",
                "2",
                "--out",
                d,
            ],
            "no-such.toml",
        ),
    ] {
        let err = one_line_error(&sim(&args));
        assert!(err.starts_with("hps-sim roads: error:"), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!dir.exists(), "{args:?} wrote {d}");
    }
}
