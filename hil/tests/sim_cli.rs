//! `hps-sim` end to end: the files it writes, its overrides, and its errors.
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hps-sim-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sim(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hps-sim"))
        .current_dir(repo())
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn writes_report_csv_and_plots_for_every_variant() {
    let out = tmp("paper");
    let o = sim(&[
        "config/scenarios/paper.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("79.5"), "{stdout}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["scenario"]["name"], "paper");
    assert!(
        report["params"]["plant"]["accumulator_b"]["precharge_pa"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    let runs = report["runs"].as_array().unwrap();
    let names: Vec<&str> = runs.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["passive", "hydro-neutral", "hydro-pid", "hydro-skyhook"]
    );
    for r in runs {
        for k in [
            "wk_rms_m_s2",
            "peak_body_accel_m_s2",
            "peak_body_disp_m",
            "rms_body_disp_m",
            "vdv_m_s175",
            "dtl_rms",
            "liftoff_s",
            "stroke_peak_m",
            "stroke_rms_m",
        ] {
            assert!(r["metrics"][k].is_number(), "{} lacks {k}", r["name"]);
        }
        let name = r["name"].as_str().unwrap();
        if name.starts_with("hydro") {
            assert!(r["static"]["p_b_pa"].as_f64().unwrap() > 6e6);
            assert!(r["static"]["p_a_pa"].as_f64().unwrap() > 1e6);
        }
        let csv = std::fs::read_to_string(out.join(format!("{name}.csv"))).unwrap();
        let mut lines = csv.lines();
        assert_eq!(
            lines.next().unwrap(),
            "t,z_r,z_s,z_u,s,a_s,a_u,F_t,p_B,p_A,p_gB,p_gA,K,c,x_spool,u"
        );
        assert_eq!(
            lines.count(),
            8001,
            "{name}: one row per ms for 8 s plus t = 0"
        );
    }
    for f in [
        "displacement",
        "acceleration",
        "gas_pressure",
        "gas_stiffness",
        "damping",
        "comparison",
    ] {
        let svg = std::fs::read_to_string(out.join(format!("{f}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.len() > 2000, "{f}.svg");
    }
}

#[test]
fn road_csv_and_params_override_the_scenario() {
    let out = tmp("override");
    let params = out.join("plant.toml");
    let text = std::fs::read_to_string(repo().join("config/plant.toml")).unwrap();
    // A heavier corner: 350 kg sprung mass.
    let text = text.replacen("m_s_kg = 300.0", "m_s_kg = 350.0", 1);
    assert!(text.contains("m_s_kg = 350.0"), "plant.toml layout changed");
    std::fs::write(&params, text).unwrap();
    let o = sim(&[
        "config/scenarios/paper.toml",
        "--variant",
        "passive",
        "--road-csv",
        "config/roads/sample-xz.csv",
        "--params",
        params.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["params"]["plant"]["vehicle"]["m_s_kg"], 350.0);
    assert_eq!(report["scenario"]["road"]["kind"], "csv");
}

#[test]
fn bad_inputs_give_one_line_errors() {
    let out = tmp("bad");
    let scen = out.join("bad.toml");
    std::fs::write(
        &scen,
        "name = \"x\"\nduration_s = 1.0\nspeed = 3\n[road]\nkind = \"flat\"\n",
    )
    .unwrap();
    let o = sim(&[scen.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("bad.toml:3") && err.contains("speed"), "{err}");

    let params = out.join("plant.toml");
    std::fs::write(&params, "[accumulator_b]\nvolume_m3 = -0.0004\n").unwrap();
    let o = sim(&[
        "config/scenarios/paper.toml",
        "--params",
        params.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("accumulator_b.volume_m3"), "{err}");
}
