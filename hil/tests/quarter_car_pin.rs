//! Regression pin of the quarter car's results on the paper scenario.
//!
//! The paper road (`config/scenarios/paper.toml`) through `sim::run` with the
//! shipped `config/plant.toml` and `config/hpsd.toml`, for the passive car, the
//! valve-neutral hydropneumatic car and the paper's levelling PID. The figures
//! were recorded from the quarter-car code before the strut was factored out
//! as a reusable unit for the full car (commit 77bb694): the refactor must not
//! change the quarter car's physics or its integration, so they must hold to a
//! relative 1e-9 (in practice they are bit-identical).
use hps::config::Config;
use hps_hil::model::params::PlantParams;
use hps_hil::scenario::{Scenario, Variant};
use hps_hil::sim;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `(Wk rms m/s², peak |stroke − s_ref| m, DTL rms, peak |z_s| m)` of one variant.
fn figures(variant: Variant) -> [f64; 4] {
    let params = PlantParams::load(&repo().join("config/plant.toml")).unwrap();
    let cfg = Config::load(&repo().join("config/hpsd.toml")).unwrap();
    let scenario = Scenario::load(&repo().join("config/scenarios/paper.toml")).unwrap();
    let road = scenario.road(params.tyre.radius_m).unwrap();
    let m = sim::run(&scenario, &road, &params, &cfg, variant)
        .unwrap()
        .metrics;
    [
        m.wk_rms_m_s2,
        m.stroke_peak_m,
        m.dtl_rms,
        m.peak_body_disp_m,
    ]
}

fn check(variant: Variant, pinned: [f64; 4]) {
    let got = figures(variant);
    let names = ["Wk rms", "peak stroke", "DTL rms", "peak z_s"];
    for ((name, g), p) in names.iter().zip(got).zip(pinned) {
        eprintln!("{variant:?} {name}: {g:?} (pinned {p:?})");
    }
    for ((name, g), p) in names.iter().zip(got).zip(pinned) {
        assert!(
            (g - p).abs() <= 1e-9 * p.abs(),
            "{variant:?} {name}: {g:?}, pinned {p:?}"
        );
    }
}

#[test]
fn paper_scenario_passive_is_pinned() {
    check(
        Variant::Passive,
        [
            0.9941185650476966,
            0.05550276658466938,
            0.18129607318816535,
            0.019621696972068114,
        ],
    );
}

#[test]
fn paper_scenario_hydro_neutral_is_pinned() {
    check(
        Variant::HydroNeutral,
        [
            0.8230867145265633,
            0.06268744376126037,
            0.21319137628921184,
            0.023868612871492584,
        ],
    );
}

#[test]
fn paper_scenario_hydro_pid_is_pinned() {
    check(
        Variant::HydroPid,
        [
            0.8309646837674537,
            0.06226574204004259,
            0.21465707520557983,
            0.026778477025002096,
        ],
    );
}
