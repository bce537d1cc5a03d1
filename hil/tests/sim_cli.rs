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

/// Run hps-sim, which must succeed.
fn sim_ok(args: &[&str]) -> std::process::Output {
    let o = sim(args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

/// The stderr of a failed run, checked to be one line.
fn one_line_error(o: &std::process::Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "succeeded: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    err
}

#[test]
fn writes_report_csv_and_plots_for_every_variant() {
    let out = tmp("paper");
    let o = sim_ok(&[
        "config/scenarios/paper.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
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
        [
            "passive",
            "hydro-neutral",
            "hydro-pid",
            "hydro-skyhook",
            "hydro-lqg"
        ]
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
    sim_ok(&[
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
    let err = one_line_error(&o);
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
    let err = one_line_error(&o);
    assert!(err.contains("accumulator_b.volume_m3"), "{err}");
}

/// The report keys of a full-car run's metrics (units in their names).
const FULL_KEYS: [&str; 15] = [
    "roll_peak_deg",
    "roll_steady_deg",
    "roll_steady_suspension_deg",
    "roll_gradient_deg_per_g",
    "roll_gradient_suspension_deg_per_g",
    "roll_rate_peak_deg_s",
    "pitch_peak_deg",
    "pitch_steady_deg",
    "pitch_steady_suspension_deg",
    "pitch_rate_peak_deg_s",
    "heave_peak_m",
    "warp_peak_m",
    "wk_rms_cg_m_s2",
    "wk_rms_seat_m_s2",
    "corners",
];

fn read_report(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

#[test]
fn full_car_scenario_writes_report_csv_and_figures() {
    let out = tmp("ramp");
    let o = sim_ok(&[
        "config/scenarios/ramp-steer.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("ramp-steer (full car)"), "{stdout}");
    let report = read_report(&out);
    assert_eq!(report["car"], "full");
    assert_eq!(
        report["scenario"]["manoeuvre"]["a_y"]["segments"][0]["shape"],
        "ramp"
    );
    assert!(
        report["params"]["plant"]["fullcar"]["m_s_kg"]
            .as_f64()
            .unwrap()
            > 1000.0
    );
    let runs = report["runs"].as_array().unwrap();
    let names: Vec<&str> = runs.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["passive", "hydro-neutral", "active"]);
    for r in runs {
        let name = r["name"].as_str().unwrap();
        let m = &r["metrics"];
        for k in FULL_KEYS {
            assert!(
                m.as_object().unwrap().contains_key(k),
                "{name} lacks {k}: {m}"
            );
        }
        for k in FULL_KEYS.iter().filter(|k| !k.starts_with("pitch_steady")) {
            assert!(!m[k].is_null(), "{name}: {k} is null: {m}");
        }
        assert!(m["pitch_steady_deg"].is_null(), "no a_x: no steady pitch");
        let g = m["roll_gradient_deg_per_g"].as_f64().unwrap();
        if name == "active" {
            assert!(g.abs() < 0.4, "{name}: the core takes the roll out: {g}");
        } else {
            assert!(g > 3.5 && g < 5.0, "{name}: {g}");
        }
        let corners = m["corners"].as_array().unwrap();
        let cn: Vec<&str> = corners
            .iter()
            .map(|c| c["corner"].as_str().unwrap())
            .collect();
        assert_eq!(cn, ["FL", "FR", "RL", "RR"]);
        for c in corners {
            for k in ["dtl_rms", "lift_off_s", "stroke_peak_m", "stroke_margin_m"] {
                assert!(c[k].is_number(), "{name} {c}: {k}");
            }
        }
        if name != "passive" {
            assert!(r["static"][0]["p_b_pa"].as_f64().unwrap() > 6e6);
        }
        assert_eq!(r["bench"]["sensor_frames"], 9000, "{name}");
        assert_eq!(r["vehicle_frames"], 900, "{name}");
        let csv = std::fs::read_to_string(out.join(format!("{name}.csv"))).unwrap();
        let mut lines = csv.lines();
        assert_eq!(
            lines.next().unwrap(),
            "t,a_y,a_x,heave,roll,pitch,s_FL,s_FR,s_RL,s_RR,x_spool_FL,x_spool_FR,x_spool_RL,x_spool_RR,F_t_FL,F_t_FR,F_t_RL,F_t_RR,z_r_FL,z_r_FR,z_r_RL,z_r_RR,z_u_FL,z_u_FR,z_u_RL,z_u_RR"
        );
        let last: Vec<&str> = lines.clone().last().unwrap().split(',').collect();
        assert_eq!(last.len(), 26);
        // 0.6 g at the end, as m/s².
        assert!((last[1].parse::<f64>().unwrap() - 0.6 * 9.81).abs() < 1e-6);
        assert_eq!(
            lines.count(),
            9001,
            "{name}: one row per ms for 9 s plus t = 0"
        );
    }
    for f in ["roll_gradient", "roll_pitch", "strokes", "comparison"] {
        let svg = std::fs::read_to_string(out.join(format!("{f}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.len() > 2000, "{f}.svg");
        assert!(svg.contains("ramp-steer"), "{f}.svg");
    }
    assert!(std::fs::read_to_string(out.join("roll_gradient.svg"))
        .unwrap()
        .contains("°/g"));
}

#[test]
fn full_car_payload_report_and_two_track_csv_override() {
    let out = tmp("boot");
    sim_ok(&[
        "config/scenarios/boot-payload.toml",
        "--variant",
        "passive",
        "--out",
        out.to_str().unwrap(),
    ]);
    let report = read_report(&out);
    let corners = report["runs"][0]["metrics"]["corners"].as_array().unwrap();
    let rear = corners[2]["ride_height_m"].as_f64().unwrap();
    assert!(rear < -0.04 && rear > -0.06, "{rear}");
    assert!(corners[2]["settle_time_s"].as_f64().unwrap() > 0.0);
    assert!(
        report["runs"][0]["metrics"]["pitch_steady_deg"]
            .as_f64()
            .unwrap()
            < 0.0
    );
    assert!(
        !out.join("roll_gradient.svg").exists(),
        "no ramp, no gradient figure"
    );

    let out = tmp("two-track-csv");
    let road = out.join("road.csv");
    std::fs::write(
        &road,
        "x,z_left,z_right\n0,0,0\n20,0,0\n20.5,0.03,0\n21,0,0\n100,0,0\n",
    )
    .unwrap();
    sim_ok(&[
        "config/scenarios/iso8608-c-20ms-two-track.toml",
        "--road-csv",
        road.to_str().unwrap(),
        "--variant",
        "passive",
        "--out",
        out.to_str().unwrap(),
    ]);
    let report = read_report(&out);
    assert_eq!(report["scenario"]["road"]["kind"], "csv");
    // A bump under the left wheels only: the car rolls.
    assert!(
        report["runs"][0]["metrics"]["roll_peak_deg"]
            .as_f64()
            .unwrap()
            > 0.1
    );
    let bad = out.join("bad.csv");
    std::fs::write(&bad, "x,z_left,z_right\n0,0,0\n1,0\n").unwrap();
    let o = sim(&[
        "config/scenarios/ramp-steer.toml",
        "--road-csv",
        bad.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = one_line_error(&o);
    assert!(
        err.contains("bad.csv:3: expected 3 comma-separated numbers"),
        "{err}"
    );
}

#[test]
fn full_car_variants_the_car_cannot_run_are_one_line_errors() {
    let out = tmp("full-variants");
    for (variant, needle) in [
        ("hydro-pid", "does not run on the full car"),
        ("hydro-skyhook", "does not run on the full car"),
    ] {
        let o = sim(&[
            "config/scenarios/step-steer.toml",
            "--variant",
            variant,
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = one_line_error(&o);
        assert!(err.contains(needle), "{variant}: {err}");
    }
    let o = sim(&[
        "config/scenarios/paper.toml",
        "--variant",
        "active",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("does not run on the quarter car"),
        "{err}"
    );
}

#[test]
fn bound_writes_json_csv_svg_and_rejects_a_road_that_is_not_iso8608() {
    let out = tmp("bound");
    let o = sim_ok(&[
        "bound",
        "config/scenarios/iso8608-c-20ms.toml",
        "--out",
        out.to_str().unwrap(),
        "--duration-s",
        "4",
        "--rho-t-points",
        "7",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("hydro-skyhook"), "{stdout}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("bound.json")).unwrap()).unwrap();
    let front = j["front"].as_array().unwrap();
    assert!(front.len() >= 3, "{front:?}");
    for key in [
        "wk_rms_m_s2",
        "dtl_rms",
        "stroke_rms_m",
        "force_rms_n",
        "rho_t",
        "r",
    ] {
        assert!(
            front[0][key].is_f64(),
            "front point without {key}: {}",
            front[0]
        );
    }
    let passive = &j["passive_h2"];
    let bound_wk = passive["bound_at_dtl_and_stroke"]["wk_rms_m_s2"]
        .as_f64()
        .unwrap();
    assert!(bound_wk < passive["point"]["wk_rms_m_s2"].as_f64().unwrap());
    let names: Vec<&str> = j["variants"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "passive",
            "hydro-neutral",
            "hydro-pid",
            "hydro-skyhook",
            "hydro-lqg"
        ]
    );
    let csv = std::fs::read_to_string(out.join("bound.csv")).unwrap();
    assert!(csv.starts_with("wk_rms_m_s2,dtl_rms,stroke_rms_m"), "{csv}");
    assert_eq!(csv.lines().count(), front.len() + 1);
    let svg = std::fs::read_to_string(out.join("bound.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("hydro-pid"));
    // Class C: the passive car's tyre stays on the road, no grip bound.
    assert!(j["grip"].is_null(), "{}", j["grip"]);
    assert!(stdout.contains("never leaves the road"), "{stdout}");

    let o = sim(&[
        "bound",
        "config/scenarios/paper.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = one_line_error(&o);
    assert!(err.contains("not `iso8608`"), "{err}");
}

#[test]
fn bound_grip_on_class_d_predicts_the_lift_off_ratio_from_the_dtl() {
    // Class D at 20 m/s, 30 s: the passive car's tyre is off the road
    // 0.64 s. The Gaussian tail of each car's DTL rms must predict its
    // lift-off against the passive car's (the simulated ratio is nonlinear
    // and sampled, so within 10 %), and the DTL that keeps lift-off within
    // 10 % of the passive car's lies a few per cent above the passive DTL.
    let out = tmp("bound-grip");
    let o = sim_ok(&[
        "bound",
        "config/scenarios/iso8608-d-20ms.toml",
        "--out",
        out.to_str().unwrap(),
        "--rho-t-points",
        "7",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("lift-off within 10 %"), "{stdout}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("bound.json")).unwrap()).unwrap();
    let grip = &j["grip"];
    let cars = grip["cars"].as_array().unwrap();
    let car = |name: &str| cars.iter().find(|c| c["name"] == name).unwrap();
    let passive = car("passive");
    assert!(passive["liftoff_s"].as_f64().unwrap() > 0.3, "{passive}");
    // The hydropneumatic strut with its valve neutral lifts off longer than
    // the passive car (1.40×); the tail predicts it, and the cars that lift
    // off about as long as the passive one (the scheduled LQG's grip
    // regulator: 1.03×).
    let ratio = |name: &str| car(name)["liftoff_ratio_to_passive"].as_f64().unwrap();
    assert!(ratio("hydro-neutral") > 1.1, "{}", car("hydro-neutral"));
    for name in ["hydro-neutral", "hydro-skyhook", "hydro-lqg"] {
        let c = car(name);
        let sim = ratio(name);
        let gauss = c["gaussian_liftoff_ratio_to_passive"].as_f64().unwrap();
        assert!((gauss / sim - 1.0).abs() < 0.10, "{name}: {c}");
    }
    let passive_dtl = j["variants"][0]["point"]["dtl_rms"].as_f64().unwrap();
    let dtl_max = grip["dtl_rms_max"].as_f64().unwrap();
    assert!(
        dtl_max / passive_dtl > 1.005 && dtl_max / passive_dtl < 1.05,
        "{dtl_max} against {passive_dtl}"
    );
    let cut = grip["bound_wk_cut_pct"].as_f64().unwrap();
    assert!(cut > 0.0 && cut < 50.0, "{cut}");
    let at = grip["bound_at_dtl_max"]["dtl_rms"].as_f64().unwrap();
    assert!((at / dtl_max - 1.0).abs() < 1e-3, "{at} against {dtl_max}");
}

/// Data rows of `DIR/<variant>.csv`.
fn csv_rows(out: &Path, variant: &str) -> usize {
    std::fs::read_to_string(out.join(format!("{variant}.csv")))
        .unwrap()
        .lines()
        .count()
        - 1
}

#[test]
fn a_csv_road_runs_to_its_end_unless_duration_says_otherwise() {
    let out = tmp("csv-length");
    // 150 m of road: the paper scenario (8 s at 10 m/s) would stop at 80 m.
    let road = out.join("road.csv");
    std::fs::write(&road, "x,z\n0,0\n100,0\n100.5,0.02\n101,0\n150,0\n").unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec![
            "config/scenarios/paper.toml",
            "--road-csv",
            road.to_str().unwrap(),
            "--variant",
            "passive",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = sim_ok(&args);
        let report = read_report(&out);
        (
            String::from_utf8_lossy(&o.stderr).into_owned(),
            report["scenario"]["duration_s"].as_f64().unwrap(),
        )
    };
    // To its end, 15 s, and silently.
    let (err, d) = run(&[]);
    assert_eq!((err.as_str(), d), ("", 15.0));
    assert_eq!(
        csv_rows(&out, "passive"),
        15001,
        "one row per ms for 15 s plus t = 0"
    );
    let o = sim_ok(&[
        "config/scenarios/paper.toml",
        "--road-csv",
        road.to_str().unwrap(),
        "--print-duration",
    ]);
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), "15");

    // Shorter: said on stderr, the run is cut where asked.
    let (err, d) = run(&["--duration", "4"]);
    assert_eq!(d, 4.0);
    assert_eq!(csv_rows(&out, "passive"), 4001);
    assert!(
        err.starts_with("hps-sim: note: the run ends at 4 s, before the end of road CSV ")
            && err.contains("road.csv (x = 150 m, where the wheel is at 15 s): the rest of the road is not driven"),
        "{err}"
    );
    // Longer: a warning, and the road held at its last height.
    let (err, d) = run(&["--duration", "17.5"]);
    assert_eq!(d, 17.5);
    assert_eq!(csv_rows(&out, "passive"), 17501);
    assert!(
        err.starts_with("hps-sim: warning: the run goes on 2.5 s past the end of road CSV ")
            && err.contains("the road is held at its last height after it"),
        "{err}"
    );
    // A scenario's own duration_s does not cut a --road-csv road, but
    // --duration also sets the length of a scenario's own road.
    let o = sim_ok(&[
        "config/scenarios/paper.toml",
        "--duration",
        "3",
        "--print-duration",
    ]);
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), "3");

    // Lengths the scenario cannot take are one-line errors.
    for (args, needle) in [
        (
            vec!["config/scenarios/paper.toml", "--duration", "0"],
            "--duration: a run of 0 s is not allowed: greater than 0, at most 3600 s",
        ),
        (
            vec!["config/scenarios/payload-step.toml", "--duration", "0.5"],
            "--duration: a run of 0.5 s is not allowed: the payload step is at",
        ),
    ] {
        let err = one_line_error(&sim(&args));
        assert!(err.contains(needle), "{err}");
    }
    let behind = out.join("behind.csv");
    std::fs::write(&behind, "x,z\n-5,0\n0,0\n").unwrap();
    let err = one_line_error(&sim(&[
        "config/scenarios/paper.toml",
        "--road-csv",
        behind.to_str().unwrap(),
    ]));
    assert!(
        err.contains(
            "behind.csv: ends at x = 0 m, at or before the start of the run (0): nothing to drive"
        ),
        "{err}"
    );
}

#[test]
fn a_two_track_csv_road_runs_until_the_rear_wheels_are_at_its_end() {
    let out = tmp("csv-length-full");
    let road = out.join("road.csv");
    std::fs::write(
        &road,
        "x,z_left,z_right\n0,0,0\n40,0,0\n40.5,0.02,0\n41,0,0\n60,0,0\n",
    )
    .unwrap();
    let args = [
        "config/scenarios/iso8608-c-20ms-two-track.toml",
        "--road-csv",
        road.to_str().unwrap(),
        "--variant",
        "passive",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = sim_ok(&args);
    assert_eq!(String::from_utf8_lossy(&o.stderr), "");
    let report = read_report(&out);
    let plant = &report["params"]["plant"]["fullcar"];
    let wheelbase_m = plant["a_m"].as_f64().unwrap() + plant["b_m"].as_f64().unwrap();
    let d = report["scenario"]["duration_s"].as_f64().unwrap();
    // 60 m at 20 m/s, then a wheelbase more for the rear axle.
    assert!((d - (60.0 + wheelbase_m) / 20.0).abs() < 1e-12, "{d}");
    let o = sim_ok(&[&args[..], &["--duration", "1"]].concat());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("note: the run ends at 1 s, before the end of road CSV")
            && err.contains("where the rear wheels are at"),
        "{err}"
    );
}

#[test]
fn a_missing_scenario_names_its_cause_once() {
    let err = one_line_error(&sim(&["config/scenarios/no-such.toml"]));
    // The OS's words for a missing file, once (a chain printer used to add
    // them a second time: the I/O error was both in the message and the
    // error's source).
    let cause = std::fs::read("/no/such/file").unwrap_err().to_string();
    assert_eq!(
        err.trim_end(),
        format!("hps-sim: error: config/scenarios/no-such.toml: cannot read scenario: {cause}")
    );
}

#[test]
fn reach_writes_json_and_csv_and_refuses_a_random_road_and_bad_settings() {
    let out = tmp("reach");
    let o = sim_ok(&[
        "reach",
        "config/scenarios/paper.toml",
        "--duration",
        "2.9",
        "--evals",
        "60",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("hydro-neutral") && stdout.contains("reach"),
        "{stdout}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("reach.json")).unwrap()).unwrap();
    assert_eq!(r["windows"].as_array().unwrap().len(), 1);
    assert_eq!(r["knots"].as_array().unwrap().len(), 21);
    let worst = r["reach"]["objective"].as_f64().unwrap();
    assert!(worst <= 1.0, "{worst}");
    assert_eq!(r["hydro_neutral"]["objective"].as_f64().unwrap(), 1.0);
    assert_eq!(r["level_errors_m"].as_array().unwrap().len(), 1);
    let csv = std::fs::read_to_string(out.join("reach.csv")).unwrap();
    assert!(csv.starts_with("t,z_r,z_s,"), "{}", &csv[..40]);
    assert_eq!(csv.lines().count(), 2 + 2900);
    for (args, want) in [
        (
            vec!["reach", "config/scenarios/iso8608-c-20ms.toml"],
            "hps-sim bound",
        ),
        (
            vec!["reach", "config/scenarios/paper.toml", "--knot-s", "0.8"],
            "two knot intervals",
        ),
        (
            vec!["reach", "config/scenarios/paper.toml", "--window-s", "2.5"],
            "closer than a window",
        ),
        (
            vec!["reach", "config/scenarios/step-steer.toml"],
            "full-car",
        ),
        (
            vec!["reach", "config/scenarios/paper.toml", "--sigma0", "0"],
            "sigma0",
        ),
    ] {
        let mut a = args.clone();
        let o_dir = out.join("bad");
        a.extend(["--out", o_dir.to_str().unwrap()]);
        let err = one_line_error(&sim(&a));
        assert!(err.contains(want), "{args:?}: {want:?} not in {err}");
    }
}
