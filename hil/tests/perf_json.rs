//! hil/figures/perf.json (the committed run of `hil/bench.sh`) and the
//! README's table: `hil/perf.py check` accepts the file and refuses it with
//! a figure missing, a ratio that is not value / floor, a value that is not
//! a number and a `met` that contradicts the goal; the README's section
//! "Performance against the floors" holds exactly the table
//! `hil/perf.py render` makes of it. The figures themselves are not judged.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("hil/ has a parent")
        .to_path_buf()
}

fn perf_py(args: &[&str]) -> Output {
    Command::new("python3")
        .arg(root().join("hil/perf.py"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("python3 runs")
}

fn committed() -> serde_json::Value {
    let path = root().join("hil/figures/perf.json");
    serde_json::from_str(&std::fs::read_to_string(&path).expect("hil/figures/perf.json"))
        .expect("perf.json is JSON")
}

/// `perf.py check` on `doc` written to a file of its own: (accepted, stderr).
fn check(doc: &serde_json::Value, name: &str) -> (bool, String) {
    let dir = std::env::temp_dir().join(format!("hps-perf-json-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.json"));
    // NaN is not JSON; Python's reader takes the bare token.
    let text = serde_json::to_string_pretty(doc)
        .unwrap()
        .replace("\"__NaN__\"", "NaN");
    std::fs::write(&path, text).unwrap();
    let out = perf_py(&["check", path.to_str().unwrap()]);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_committed_file_is_complete() {
    let (ok, err) = check(&committed(), "as-committed");
    assert!(ok, "perf.py check refused hil/figures/perf.json:\n{err}");
}

/// A way of breaking a perf.json.
type Breaker = Box<dyn Fn(&mut serde_json::Value)>;

#[test]
fn an_incomplete_or_inconsistent_file_is_refused() {
    let base = committed();
    let first = |d: &mut serde_json::Value| -> String {
        d["figures"]
            .as_object()
            .unwrap()
            .keys()
            .next()
            .unwrap()
            .clone()
    };
    let cases: Vec<(&str, Breaker, &str)> = vec![
        (
            "missing",
            Box::new(move |d| {
                let k = first(d);
                d["figures"].as_object_mut().unwrap().remove(&k);
            }),
            "missing",
        ),
        (
            "ratio",
            Box::new(move |d| {
                let k = first(d);
                let r = d["figures"][&k]["ratio"].as_f64().unwrap();
                d["figures"][&k]["ratio"] = (r * 1.01).into();
            }),
            "is not value / floor",
        ),
        (
            "nan",
            Box::new(move |d| {
                let k = first(d);
                d["figures"][&k]["value"] = "__NaN__".into();
            }),
            "finite numbers",
        ),
        (
            "met",
            Box::new(|d| {
                let figs = d["figures"].as_object_mut().unwrap();
                let (_, f) = figs
                    .iter_mut()
                    .find(|(_, f)| f["met"].is_boolean())
                    .expect("a figure with a goal");
                let met = f["met"].as_bool().unwrap();
                f["met"] = (!met).into();
            }),
            "met is",
        ),
        (
            "machine",
            Box::new(|d| {
                d["machine"].as_object_mut().unwrap().remove("cpu_model");
            }),
            "machine.cpu_model missing",
        ),
    ];
    for (name, break_it, says) in cases {
        let mut doc = base.clone();
        break_it(&mut doc);
        let (ok, err) = check(&doc, name);
        assert!(!ok, "{name}: perf.py check accepted it");
        assert!(err.contains(says), "{name}: expected {says:?} in:\n{err}");
    }
}

#[test]
fn the_readme_table_is_the_committed_files() {
    let out = perf_py(&["readme", "hil/figures/perf.json", "README.md"]);
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
