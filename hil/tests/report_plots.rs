//! `hps-report`'s figures of a HIL run directory: on the recorded quarter-car
//! run in `tests/data/hil-run-paper/` (candump.log, plant.csv and
//! plant-metrics.json of one VM run) it draws hps-sim's ground-truth figures
//! and the bus's, each a well-formed SVG with its series, names them in its
//! summary and in report.json, and draws them again the same from the same
//! files; a garbled or missing plant.csv is said in one line, its stale
//! figures go, and the bus figures and the report are still made. The full
//! car's figures are drawn from hps-sim's full-car CSV beside the recorded
//! CAN FD log: a step steer's (roll and pitch, strokes), and a steer ramp's
//! roll gradient with the suspension's share (the wheels' `z_u` columns).
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A fresh directory holding a copy of `tests/data/hil-run-paper`.
fn quarter_run(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hps-report-plots-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["candump.log", "plant.csv", "plant-metrics.json"] {
        std::fs::copy(root().join("tests/data/hil-run-paper").join(f), dir.join(f))
            .unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    dir
}

/// Run hps-report on `dir` as hil/run.sh does (scenario optional); its
/// summary.
fn report(dir: &Path, scenario: Option<&str>) -> String {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_hps-report"));
    cmd.arg("--dir")
        .arg(dir)
        .args(["--mode", "vm", "--clock", "virtual"]);
    if let Some(s) = scenario {
        cmd.arg("--scenario").arg(root().join(s));
    }
    let out = cmd.output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "hps-report failed: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

fn report_json(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

fn names(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap_or_else(|| panic!("not a list: {v}"))
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect()
}

/// Check that `text` is well-formed XML as an SVG writer produces it: one
/// `<svg>` root, every element closed in order, attributes quoted, `&`
/// only in entities, no `<` in text. Returns the number of each element.
fn well_formed_svg(file: &str, text: &str) -> std::collections::BTreeMap<String, usize> {
    let mut counts = std::collections::BTreeMap::new();
    let mut stack: Vec<String> = Vec::new();
    let mut rest = text.trim();
    if let Some(r) = rest.strip_prefix("<?xml") {
        rest = &r[r.find("?>").expect("unclosed <?xml") + 2..];
    }
    let mut roots = 0;
    let check_text = |t: &str| {
        for (i, _) in t.match_indices('&') {
            let entity = &t[i..t[i..].find(';').map_or(t.len(), |j| i + j + 1)];
            assert!(
                ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"].contains(&entity)
                    || entity.starts_with("&#"),
                "{file}: bare & in {t:?}"
            );
        }
    };
    while let Some(open) = rest.find('<') {
        check_text(&rest[..open]);
        assert!(
            !stack.is_empty() || rest[..open].trim().is_empty(),
            "{file}: text outside the root"
        );
        rest = &rest[open..];
        if let Some(r) = rest.strip_prefix("<!--") {
            rest = &r[r.find("-->").expect("unclosed comment") + 3..];
            continue;
        }
        // The tag's end: the first '>' outside a quoted attribute value.
        let mut quote = None;
        let end = rest
            .char_indices()
            .find(|&(_, c)| match (quote, c) {
                (None, '"' | '\'') => {
                    quote = Some(c);
                    false
                }
                (Some(q), c) if c == q => {
                    quote = None;
                    false
                }
                (None, '>') => true,
                _ => false,
            })
            .map(|(i, _)| i)
            .unwrap_or_else(|| panic!("{file}: unclosed tag"));
        let tag = &rest[1..end];
        rest = &rest[end + 1..];
        if let Some(name) = tag.strip_prefix('/') {
            let open = stack
                .pop()
                .unwrap_or_else(|| panic!("{file}: </{name}> unopened"));
            assert_eq!(open, name.trim(), "{file}: </{name}> closes <{open}>");
            continue;
        }
        let self_closing = tag.ends_with('/');
        let body = tag.trim_end_matches('/');
        let name: String = body.chars().take_while(|c| !c.is_whitespace()).collect();
        assert!(
            !name.is_empty()
                && name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == ':'),
            "{file}: tag {tag:?}"
        );
        // Attributes: name="value" pairs only.
        let mut attrs = body[name.len()..].trim();
        while !attrs.is_empty() {
            let eq = attrs
                .find('=')
                .unwrap_or_else(|| panic!("{file}: attribute in {tag:?}"));
            let q = attrs[eq + 1..].chars().next().unwrap();
            assert!(
                q == '"' || q == '\'',
                "{file}: unquoted attribute in {tag:?}"
            );
            let close = attrs[eq + 2..].find(q).expect("unclosed attribute") + eq + 2;
            check_text(&attrs[eq + 2..close]);
            attrs = attrs[close + 1..].trim_start();
        }
        if stack.is_empty() {
            roots += 1;
            assert_eq!(name, "svg", "{file}: root <{name}>");
        }
        *counts.entry(name.clone()).or_insert(0) += 1;
        if !self_closing {
            stack.push(name);
        }
    }
    check_text(rest);
    assert!(rest.trim().is_empty(), "{file}: text after the root");
    assert!(stack.is_empty(), "{file}: unclosed {stack:?}");
    assert_eq!(roots, 1, "{file}: {roots} roots");
    counts
}

/// The point lists of the polylines drawn in `colour` (`#RRGGBB`), as
/// `(x, y)` pixels, but the legend's samples (3 px wide).
fn polylines(text: &str, colour: &str) -> Vec<Vec<(f64, f64)>> {
    text.split("<polyline")
        .skip(1)
        .map(|p| &p[..p.find("/>").unwrap()])
        .filter(|p| {
            p.contains(&format!("stroke=\"{colour}\"")) && !p.contains("stroke-width=\"3\"")
        })
        .map(|p| {
            let pts = &p[p.find("points=\"").unwrap() + 8..];
            pts[..pts.find('"').unwrap()]
                .split_whitespace()
                .map(|xy| {
                    let (x, y) = xy.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect()
        })
        .collect()
}

/// `file`'s text, checked well-formed and holding each of `must`.
fn svg(
    dir: &Path,
    file: &str,
    must: &[&str],
) -> (String, std::collections::BTreeMap<String, usize>) {
    let text = std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
    let counts = well_formed_svg(file, &text);
    for m in must {
        assert!(text.contains(m), "{file}: no {m:?}");
    }
    (text, counts)
}

const QUARTER_FIGURES: [&str; 8] = [
    "displacement.svg",
    "acceleration.svg",
    "gas_pressure.svg",
    "gas_stiffness.svg",
    "damping.svg",
    "stroke_spool.svg",
    "bus_rates.svg",
    "sample_age.svg",
];

#[test]
fn a_recorded_quarter_car_run_gets_every_figure() {
    let dir = quarter_run("quarter");
    let summary = report(&dir, Some("tests/data/replay-paper.toml"));
    let r = report_json(&dir);
    assert_eq!(names(&r["figures"]), QUARTER_FIGURES);
    assert_eq!(r["figure_problems"], serde_json::json!([]));
    let line = summary
        .lines()
        .find(|l| l.trim_start().starts_with("figures"))
        .unwrap_or_else(|| panic!("no figures line in {summary}"));
    for f in QUARTER_FIGURES {
        assert!(line.contains(f), "summary does not name {f}: {line}");
    }
    // Not drawn for a HIL run: the comparison needs two runs, and the full
    // car's are the full car's.
    for f in ["comparison.svg", "roll_pitch.svg", "strokes.svg"] {
        assert!(!dir.join(f).exists(), "{f} drawn");
    }

    let run = "HIL, hydro plant";
    // The body z_s (blue), the wheel z_u (red) and the road z_r (grey) of
    // the plant's 1201 rows; the sine bump at 1.0 s lifts the road 50 mm.
    let (disp, _) = svg(
        &dir,
        "displacement.svg",
        &["replay-paper (HIL)", run, "body (sprung) z_s"],
    );
    for colour in ["#1F77B4", "#D62728", "#6E6E6E"] {
        let lines = polylines(&disp, colour);
        let n: usize = lines.iter().map(Vec::len).sum();
        assert!(n > 1000, "displacement.svg: {n} points in {colour}");
    }
    svg(&dir, "acceleration.svg", &[run, "body acceleration a_s"]);
    svg(
        &dir,
        "gas_pressure.svg",
        &[run, "accumulator B", "accumulator A"],
    );
    svg(&dir, "gas_stiffness.svg", &[run]);
    svg(&dir, "damping.svg", &[run]);
    svg(&dir, "stroke_spool.svg", &[run, "spool position x"]);

    // One panel and line per message of the log, at its rate.
    let (rates, _) = svg(
        &dir,
        "bus_rates.svg",
        &[
            "100 ms bins",
            "ControllerStatus",
            "CornerSensors0",
            "StrutPressures0",
            "ValveCommand0",
        ],
    );
    for (msg, colour) in [
        ("ControllerStatus", "#1F77B4"),
        ("CornerSensors0", "#D62728"),
        ("StrutPressures0", "#2CA02C"),
        ("ValveCommand0", "#FF7F0E"),
    ] {
        let n: usize = polylines(&rates, colour).iter().map(Vec::len).sum();
        // 1.5 s of log in 100 ms bins: 15 points (less the first bins
        // before the plant's messages start, which are drawn at 0 Hz).
        assert!((10..=16).contains(&n), "bus_rates.svg: {msg}: {n} points");
    }
    assert!(
        rates.contains("1000.0 Hz over its span"),
        "no 1 kHz message"
    );
    // The lockstep's ages: one bar per occupied bin, the period marked.
    let (ages, counts) = svg(
        &dir,
        "sample_age.svg",
        &[
            "commands; p50",
            "µs",
            "older than the sensor period (1000 µs)",
        ],
    );
    assert!(
        counts["rect"] >= 3,
        "sample_age.svg: {} rects",
        counts["rect"]
    );
    assert_eq!(polylines(&ages, "#D62728").len(), 1, "no period mark");
    let commands = r["lockstep"]["intervals"].as_u64().unwrap();
    assert!(
        ages.contains(&format!("{commands} commands")),
        "{commands} commands"
    );

    // Redrawn from the same files: the same figures, byte for byte.
    let before: Vec<String> = QUARTER_FIGURES
        .iter()
        .map(|f| std::fs::read_to_string(dir.join(f)).unwrap())
        .collect();
    report(&dir, None);
    for (f, b) in QUARTER_FIGURES.iter().zip(&before) {
        assert_eq!(
            &std::fs::read_to_string(dir.join(f)).unwrap(),
            b,
            "{f} redrawn differently"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_garbled_or_missing_plant_csv_is_said_and_the_bus_figures_still_drawn() {
    let dir = quarter_run("garbled");
    report(&dir, None);
    assert!(dir.join("displacement.svg").exists());
    // The file cut in the middle of row 601 (a write that stopped short).
    let csv = std::fs::read_to_string(dir.join("plant.csv")).unwrap();
    let row_601: usize = csv.match_indices('\n').nth(600).unwrap().0 + 1;
    std::fs::write(dir.join("plant.csv"), &csv[..row_601 + 40]).unwrap();
    let summary = report(&dir, None);
    let problem = summary
        .lines()
        .find(|l| l.contains("plant figures not drawn"))
        .unwrap_or_else(|| panic!("no line says so: {summary}"));
    assert!(
        problem.contains("plant.csv: line 602:") && problem.contains("cells, the header has 16"),
        "{problem}"
    );
    let r = report_json(&dir);
    assert_eq!(names(&r["figures"]), ["bus_rates.svg", "sample_age.svg"]);
    assert_eq!(names(&r["figure_problems"]), [problem.trim()]);
    // The figures of the earlier draw are gone with their data.
    for f in &QUARTER_FIGURES[..6] {
        assert!(!dir.join(f).exists(), "stale {f} kept");
    }
    svg(&dir, "bus_rates.svg", &["ValveCommand0"]);
    // The report is whole: the bus and the plant's metrics.
    assert_eq!(r["bus"]["crc_errors"], 0);
    assert!(r["plant"]["metrics"]["wk_rms_m_s2"].as_f64().unwrap() > 0.0);
    assert!(r["lockstep"]["intervals"].as_u64().unwrap() > 1000);

    // A number that is none.
    let bad = csv.replacen("e-3,", "e-3,x", 1);
    std::fs::write(dir.join("plant.csv"), bad).unwrap();
    let summary = report(&dir, None);
    assert!(
        summary.contains("plant.csv: line 3: column 2 (z_r)"),
        "{summary}"
    );

    // No plant.csv at all (the plant killed before it wrote one).
    std::fs::remove_file(dir.join("plant.csv")).unwrap();
    let summary = report(&dir, None);
    assert!(
        summary.contains("plant figures not drawn") && summary.contains("plant.csv not found"),
        "{summary}"
    );
    assert_eq!(
        names(&report_json(&dir)["figures"]),
        ["bus_rates.svg", "sample_age.svg"]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_missing_bus_log_fails_the_report_after_the_plant_figures() {
    let dir = quarter_run("no-log");
    std::fs::remove_file(dir.join("candump.log")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_hps-report"))
        .arg("--dir")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("displacement.svg"), "{stdout}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("candump.log"));
    well_formed_svg(
        "displacement.svg",
        &std::fs::read_to_string(dir.join("displacement.svg")).unwrap(),
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A full-car run directory: hps-sim's ground truth of `scenario` (the
/// plant's CSV has its columns) as `plant.csv`, beside the recorded FD
/// session of the step steer as `candump.log`. Returns the directory and
/// hps-sim's own output directory in it.
fn full_car_run_dir(tag: &str, scenario: &Path) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("hps-report-plots-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let sim = dir.join("sim");
    let st = Command::new(env!("CARGO_BIN_EXE_hps-sim"))
        .arg(scenario)
        .args(["--variant", "active", "--config"])
        .arg(root().join("config/hpsd-fullcar.toml"))
        .arg("--plant")
        .arg(root().join("config/plant.toml"))
        .arg("--out")
        .arg(&sim)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    std::fs::copy(sim.join("active.csv"), dir.join("plant.csv")).unwrap();
    std::fs::copy(
        root().join("tests/data/replay-fullcar-step-steer.log"),
        dir.join("candump.log"),
    )
    .unwrap();
    (dir, sim)
}

#[test]
fn the_full_car_figures_from_its_csv_and_the_fd_log() {
    // The full car's ground truth beside a recorded FD session of the same
    // scenario.
    let (dir, sim) = full_car_run_dir("full", &root().join("tests/data/replay-step-steer.toml"));
    // Its metrics as the plant writes them, without the geometry (a run
    // that predates it): the staged plant parameters give it.
    let sim_report: Value =
        serde_json::from_str(&std::fs::read_to_string(sim.join("report.json")).unwrap()).unwrap();
    let metrics = serde_json::json!({
        "scenario": "replay-step-steer",
        "model": "hydro",
        "car": "full",
        "metrics": sim_report["runs"][0]["metrics"],
    });
    std::fs::write(dir.join("plant-metrics.json"), metrics.to_string()).unwrap();
    let summary = report(&dir, None);
    assert!(summary.contains("full car's geometry"), "{summary}");
    assert!(!dir.join("roll_pitch.svg").exists());
    std::fs::create_dir_all(dir.join("in/config")).unwrap();
    std::fs::copy(
        root().join("config/plant.toml"),
        dir.join("in/config/plant.toml"),
    )
    .unwrap();
    let summary = report(&dir, None);
    let r = report_json(&dir);
    // No quasi-steady ramp in a step steer: no roll gradient figure.
    assert_eq!(
        names(&r["figures"]),
        [
            "roll_pitch.svg",
            "strokes.svg",
            "bus_rates.svg",
            "sample_age.svg"
        ],
        "{summary}"
    );
    let run = "HIL, hydro plant";
    let (rp, _) = svg(
        &dir,
        "roll_pitch.svg",
        &["replay-step-steer (HIL)", run, "manoeuvre a_y", "roll φ"],
    );
    assert!(
        polylines(&rp, "#1F77B4")
            .iter()
            .map(Vec::len)
            .sum::<usize>()
            > 1000
    );
    svg(&dir, "strokes.svg", &["stroke s_FL", "stroke s_RR", run]);
    svg(
        &dir,
        "bus_rates.svg",
        &[
            "FdSensors",
            "ValveCommands",
            "VehicleDynamics",
            "FullCarStatus",
        ],
    );
    svg(&dir, "sample_age.svg", &["commands; p50"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_svg_check_refuses_what_is_not_well_formed() {
    let ok = "<?xml version=\"1.0\"?>\n<svg a=\"1\"><g><text x=\"2\">a &amp; b</text></g><rect/></svg>\n";
    let counts = well_formed_svg("ok", ok);
    assert_eq!((counts["svg"], counts["g"], counts["rect"]), (1, 1, 1));
    for bad in [
        "<svg><g></svg>",
        "<svg><g></text></g></svg>",
        "<svg></svg><svg></svg>",
        "<svg><text>a & b</text></svg>",
        "<svg a=1></svg>",
        "<svg><polyline points=\"1,2\"",
        "<g></g>",
        "<svg></svg> trailing",
    ] {
        let r = std::panic::catch_unwind(|| well_formed_svg("bad", bad));
        assert!(r.is_err(), "{bad:?} passed");
    }
}

#[test]
fn a_steer_ramp_gets_the_roll_gradient_figure_with_the_suspension_share() {
    let (dir, sim) = full_car_run_dir("ramp", &root().join("config/scenarios/ramp-steer.toml"));
    let sim_report: Value =
        serde_json::from_str(&std::fs::read_to_string(sim.join("report.json")).unwrap()).unwrap();
    let m = &sim_report["runs"][0]["metrics"];
    let (body, susp) = (
        m["roll_gradient_deg_per_g"].as_f64().unwrap(),
        m["roll_gradient_suspension_deg_per_g"].as_f64().unwrap(),
    );
    // As the plant writes it, with its geometry.
    let plant = &sim_report["params"]["plant"];
    let metrics = serde_json::json!({
        "scenario": "ramp-steer",
        "model": "hydro",
        "car": "full",
        "metrics": m,
        "geometry": {
            "g_m_s2": plant["vehicle"]["g_m_s2"],
            "track_front_m": plant["fullcar"]["track_front_m"],
            "track_rear_m": plant["fullcar"]["track_rear_m"],
        },
    });
    std::fs::write(dir.join("plant-metrics.json"), metrics.to_string()).unwrap();
    report(&dir, None);
    let r = report_json(&dir);
    assert_eq!(
        names(&r["figures"]),
        [
            "roll_gradient.svg",
            "roll_pitch.svg",
            "strokes.svg",
            "bus_rates.svg",
            "sample_age.svg"
        ]
    );
    let (text, _) = svg(
        &dir,
        "roll_gradient.svg",
        &[
            "ramp-steer (HIL)",
            &format!("body to ground {body:.2} °/g, suspension {susp:.2} °/g"),
        ],
    );
    // The body's roll (the run's blue) and the suspension's (lighter: the
    // wheels' z_u from the CSV), each over the whole ramp.
    for colour in ["#1F77B4", "#8FBBDA"] {
        let n: usize = polylines(&text, colour).iter().map(Vec::len).sum();
        assert!(n > 1000, "roll_gradient.svg: {n} points in {colour}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
