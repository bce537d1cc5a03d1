//! Roads and ride metrics against numbers worked out by hand: ISO 2631-1 Wk
//! gains, ISO 8608 class PSDs, tyre-envelope geometry, CSV parsing, and the
//! comfort / road-holding / levelling metrics of known signals.
use hps_hil::metrics::{welch_psd, wk_gain, MetricsConfig, RideMetrics, Series, WkFilter};
use hps_hil::road::{
    coherence_default, iso8608_gd0_m3, two_track_coherence, Road, RoadAxis, RoadError, RoadSpec,
    TwoTrackRoad, WaveSpacing, DISTANCE_GRID_M,
};
use serde::Deserialize;
use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

const R_TYRE_M: f64 = 0.30;

fn no_dir() -> &'static Path {
    Path::new(".")
}

fn config_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config")
}

/// Heights on the grid of a distance road driven at 10 m/s for `length_m`.
fn heights(spec: &RoadSpec, length_m: f64, radius_m: f64) -> Vec<f64> {
    Road::build(spec, 10.0, length_m / 10.0, radius_m, no_dir())
        .unwrap()
        .heights_m()
        .to_vec()
}

// ---------------------------------------------------------------- Wk ----

const WK_TABLE: [(f64, f64); 5] = [
    (0.5, 0.418),
    (1.0, 0.482),
    (4.0, 0.967),
    (6.3, 1.054),
    (20.0, 0.636),
];

#[test]
fn analytic_wk_gain_matches_model_md_within_2_percent() {
    for (f, g) in WK_TABLE {
        let got = wk_gain(f);
        eprintln!("wk_gain({f} Hz) = {got:.4} (model.md {g})");
        assert!((got / g - 1.0).abs() < 0.02, "{f} Hz: {got} vs {g}");
    }
}

/// RMS of the steady-state response to a unit sine, over whole periods.
fn measured_gain(filter: &mut WkFilter, f_hz: f64, fs_hz: f64) -> f64 {
    let settle_s = 30.0;
    let periods = (10.0 * f_hz).ceil().max(5.0);
    let n_settle = (settle_s * fs_hz) as usize;
    let n_meas = (periods / f_hz * fs_hz).round() as usize;
    let mut acc = 0.0;
    for i in 0..n_settle + n_meas {
        let y = filter.filter((TAU * f_hz * i as f64 / fs_hz).sin());
        if i >= n_settle {
            acc += y * y;
        }
    }
    (acc / n_meas as f64).sqrt() * 2f64.sqrt()
}

#[test]
fn discrete_wk_filter_steady_state_gain_matches_within_2_percent() {
    let fs = 1000.0;
    let mut filter = WkFilter::new(fs);
    for (f, g) in WK_TABLE {
        filter.reset();
        let got = measured_gain(&mut filter, f, fs);
        eprintln!(
            "WkFilter @1 kHz, {f} Hz: sine response {got:.4}, coefficient response {:.4} (model.md {g})",
            filter.gain(f)
        );
        assert!((got / g - 1.0).abs() < 0.02, "{f} Hz: {got} vs {g}");
        assert!((filter.gain(f) / got - 1.0).abs() < 1e-3);
    }
}

#[test]
fn wk_filter_reset_returns_it_to_rest() {
    let mut a = WkFilter::new(500.0);
    for i in 0..1000 {
        a.filter((i as f64 * 0.1).sin());
    }
    a.reset();
    let mut b = WkFilter::new(500.0);
    for i in 0..100 {
        let x = (i as f64 * 0.37).cos();
        assert_eq!(a.filter(x), b.filter(x));
    }
}

// --------------------------------------------------------- ISO 8608 ----

fn iso(class: &str, seed: u64) -> RoadSpec {
    RoadSpec::Iso8608 {
        class: class.into(),
        seed,
        n_min_cycles_m: 0.011,
        n_max_cycles_m: 2.83,
        waves: 2000,
        spacing: WaveSpacing::Log,
        fade_in_m: 0.0,
    }
}

#[test]
fn iso8608_class_c_psd_is_within_20_percent_of_the_class_in_octave_bands() {
    let length_m = 2000.0;
    let road = Road::build(&iso("C", 42), 1.0, length_m, 0.0, no_dir()).unwrap();
    let dx = 0.02;
    let n = (length_m / dx) as usize;
    let z: Vec<f64> = (0..n).map(|i| road.at(i as f64 * dx).z_m).collect();
    let (f, p) = welch_psd(&z, 1.0 / dx, 8192);
    let gd0 = iso8608_gd0_m3("C").unwrap();
    let df = f[1] - f[0];
    let mut lo = 0.0625;
    while lo < 2.0 {
        let hi = 2.0 * lo;
        let measured: f64 = f
            .iter()
            .zip(&p)
            .filter(|(&fk, _)| fk >= lo && fk < hi)
            .map(|(_, &pk)| pk * df)
            .sum();
        // ∫ G0 (n/n0)^-2 dn over the bins' span [first − df/2, last + df/2].
        let bins: Vec<f64> = f
            .iter()
            .copied()
            .filter(|&fk| fk >= lo && fk < hi)
            .collect();
        let (a, b) = (bins[0] - df / 2.0, bins[bins.len() - 1] + df / 2.0);
        let expected = gd0 * 0.01 * (1.0 / a - 1.0 / b);
        let err = measured / expected - 1.0;
        eprintln!(
            "class C band {lo:.4}-{hi:.4} cycles/m: power {measured:.3e} vs {expected:.3e} m², error {:+.1} %",
            100.0 * err
        );
        // The lowest band holds few independent bins: its error scatters by
        // about ±15 % with the seed (phases beat within a segment); the
        // upper bands stay within a few per cent.
        assert!(err.abs() < 0.20, "band {lo}-{hi}: {measured} vs {expected}");
        lo = hi;
    }
}

#[test]
fn iso8608_class_h_is_128_times_class_a_in_height_for_the_same_seed() {
    let a = heights(&iso("A", 7), 100.0, 0.0);
    let h = heights(&iso("H", 7), 100.0, 0.0);
    let ratio = (iso8608_gd0_m3("H").unwrap() / iso8608_gd0_m3("A").unwrap()).sqrt();
    assert_eq!(ratio, 128.0);
    for (za, zh) in a.iter().zip(&h) {
        assert!(
            (zh - 128.0 * za).abs() <= 1e-12 * zh.abs().max(1e-6),
            "{zh} vs {za}"
        );
    }
    let rms_a = (a.iter().map(|z| z * z).sum::<f64>() / a.len() as f64).sqrt();
    assert!(rms_a > 1e-4, "class A rms {rms_a} m");
}

#[test]
fn same_seed_same_road_other_seed_other_road() {
    let a = heights(&iso("C", 1), 200.0, R_TYRE_M);
    let b = heights(&iso("C", 1), 200.0, R_TYRE_M);
    let c = heights(&iso("C", 2), 200.0, R_TYRE_M);
    assert_eq!(a, b);
    let rms = (a.iter().map(|z| z * z).sum::<f64>() / a.len() as f64).sqrt();
    let diff =
        (a.iter().zip(&c).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt();
    assert!(
        diff > 0.5 * rms,
        "seeds 1 and 2: rms difference {diff} vs rms {rms}"
    );
}

#[test]
fn iso8608_fades_in_from_level_ground() {
    let raw = Road::build(&RoadSpec::iso8608("D", 5), 10.0, 5.0, 0.0, no_dir()).unwrap();
    let env = Road::build(&RoadSpec::iso8608("D", 5), 10.0, 5.0, R_TYRE_M, no_dir()).unwrap();
    // Raw: exactly level at the start; through the tyre, within a fraction of a mm.
    assert_eq!(raw.at(0.0).z_m, 0.0);
    assert!(env.at(0.0).z_m.abs() < 2e-4, "{}", env.at(0.0).z_m);
    // Past the 5 m fade-in the class D road is rough.
    assert!(raw.heights_m().iter().skip(k(10.0)).any(|z| z.abs() > 5e-3));
}

#[test]
fn bad_iso_class_is_an_error_naming_the_key_and_the_choices() {
    let e = Road::build(&iso("Q", 1), 10.0, 1.0, R_TYRE_M, no_dir())
        .unwrap_err()
        .to_string();
    assert!(e.contains("class = \"Q\"") && e.contains("\"A\""), "{e}");
}

// ------------------------------------------------- paper, hump, flat ----

fn paper_with_pothole_depth(depth_m: f64) -> RoadSpec {
    let mut spec = RoadSpec::paper();
    if let RoadSpec::Paper {
        pothole_depth_m, ..
    } = &mut spec
    {
        *pothole_depth_m = depth_m;
    }
    spec
}

/// Grid index of distance `x_m`.
fn k(x_m: f64) -> usize {
    (x_m / DISTANCE_GRID_M).round() as usize
}

#[test]
fn paper_sine_bump_peaks_at_5_cm_before_and_after_the_envelope() {
    let speed = 10.0;
    let raw = Road::build(&RoadSpec::paper(), speed, 7.0, 0.0, no_dir()).unwrap();
    let env = Road::build(&RoadSpec::paper(), speed, 7.0, R_TYRE_M, no_dir()).unwrap();
    // Flat for 1 s at 10 m/s: the bump spans 10..11 m, peak at t = 1.05 s.
    assert_eq!(raw.at(0.99).z_m, 0.0);
    assert!(
        (raw.at(1.05).z_m - 0.05).abs() < 1e-9,
        "{}",
        raw.at(1.05).z_m
    );
    let peak = env.heights_m()[k(9.0)..k(12.0)]
        .iter()
        .fold(f64::MIN, |m, &z| m.max(z));
    assert!((peak - 0.05).abs() < 1e-9, "{peak}");
}

#[test]
fn pothole_reaches_its_depth_only_if_the_tyre_fits() {
    let r = R_TYRE_M;
    let half = 0.2;
    let reach = r - (r * r - half * half).sqrt(); // 76.4 mm for R = 0.3 m
    for depth in [0.05, 0.10] {
        let raw = heights(&paper_with_pothole_depth(depth), 60.0, 0.0);
        let env = heights(&paper_with_pothole_depth(depth), 60.0, r);
        let hole = k(49.5)..k(51.0);
        let raw_min = raw[hole.clone()].iter().fold(f64::MAX, |m, &z| m.min(z));
        let env_min = env[hole.clone()].iter().fold(f64::MAX, |m, &z| m.min(z));
        let area = |z: &[f64]| z.iter().sum::<f64>() * DISTANCE_GRID_M;
        assert_eq!(raw_min, -depth);
        let expect = -depth.min(reach);
        eprintln!("pothole {depth} m deep: raw min {raw_min}, enveloped min {env_min:.4} (geometric {expect:.4})");
        assert!((env_min - expect).abs() < 1e-3, "{env_min} vs {expect}");
        // The tyre bridges the edges: the enveloped hole holds less volume.
        let (a_raw, a_env) = (area(&raw[hole.clone()]), area(&env[hole]));
        eprintln!(
            "pothole {depth} m deep: cross-section raw {a_raw:.5} m², enveloped {a_env:.5} m²"
        );
        assert!(
            (a_raw + depth * 0.4).abs() < 2.0 * depth * DISTANCE_GRID_M,
            "{a_raw}"
        );
        assert!(
            a_env > 0.7 * a_raw,
            "enveloped hole not smaller: {a_env} vs {a_raw}"
        );
    }
}

#[test]
fn envelope_never_lies_below_the_raw_profile_and_bounds_the_slope() {
    let raw = Road::build(&RoadSpec::paper(), 10.0, 6.0, 0.0, no_dir()).unwrap();
    let env = Road::build(&RoadSpec::paper(), 10.0, 6.0, R_TYRE_M, no_dir()).unwrap();
    assert_eq!(raw.heights_m().len(), env.heights_m().len());
    for (e, r) in env.heights_m().iter().zip(raw.heights_m()) {
        assert!(e >= r, "envelope {e} below raw {r}");
    }
    // Square bump 30..30.5 m: raw ramps are 3 m/m; the tyre rides a circle
    // whose steepest point is sqrt(2Rh − h²)/(R − h) = 0.485 for h = 30 mm.
    let (h, r) = (0.03, R_TYRE_M);
    let bound = (2.0 * r * h - h * h).sqrt() / (r - h);
    let slope = |road: &Road| {
        (k(29.0)..k(31.5))
            .map(|i| {
                road.at(i as f64 * DISTANCE_GRID_M / 10.0 + 1e-6)
                    .rate_m_s
                    .abs()
                    / 10.0
            })
            .fold(0.0, f64::max)
    };
    let (s_raw, s_env) = (slope(&raw), slope(&env));
    eprintln!("square bump slope: raw {s_raw:.3}, enveloped {s_env:.3}, bound {bound:.3}");
    assert!((s_raw - 3.0).abs() < 1e-6, "{s_raw}");
    assert!(
        s_env <= bound * 1.01 && s_env > 0.8 * bound,
        "{s_env} vs {bound}"
    );
}

#[test]
fn speed_hump_peaks_at_75_mm_in_its_middle() {
    let spec = RoadSpec::speed_hump(10.0);
    let speed = 20.0 / 3.6;
    let road = Road::build(&spec, speed, 5.0, R_TYRE_M, no_dir()).unwrap();
    let t_mid = (10.0 + 3.7 / 2.0) / speed;
    let top = road.at(t_mid).z_m;
    assert!((top - 0.075).abs() < 1e-6, "{top}");
    let peak = road.heights_m().iter().fold(f64::MIN, |m, &z| m.max(z));
    assert!((peak - 0.075).abs() < 1e-6, "{peak}");
    assert!((road.distance_m(t_mid) - 11.85).abs() < 1e-12);
    // Rate is the derivative of height: compare with a central difference.
    let t = (10.0 + 1.0) / speed;
    let dt = 1e-3;
    let fd = (road.at(t + dt).z_m - road.at(t - dt).z_m) / (2.0 * dt);
    let rate = road.at(t).rate_m_s;
    // Analytic: h·π/L·sin(2π u/L)·v at u = 1 m.
    let exact = 0.075 * PI / 3.7 * (TAU * 1.0 / 3.7).sin() * speed;
    assert!((rate / exact - 1.0).abs() < 0.01, "{rate} vs {exact}");
    assert!((fd / exact - 1.0).abs() < 0.01, "{fd} vs {exact}");
}

#[test]
fn flat_road_is_exactly_zero_at_any_speed() {
    for speed in [0.0, 10.0] {
        let road = Road::build(&RoadSpec::Flat, speed, 10.0, R_TYRE_M, no_dir()).unwrap();
        for t in [-1.0, 0.0, 0.37, 5.0, 1e6] {
            assert_eq!(
                road.at(t),
                hps_hil::road::RoadSample {
                    z_m: 0.0,
                    rate_m_s: 0.0
                }
            );
        }
    }
}

#[test]
fn distance_roads_need_a_positive_speed() {
    for spec in [
        RoadSpec::paper(),
        RoadSpec::iso8608("C", 1),
        RoadSpec::speed_hump(5.0),
    ] {
        let e = Road::build(&spec, 0.0, 10.0, R_TYRE_M, no_dir()).unwrap_err();
        assert!(matches!(e, RoadError::SpeedRequired { .. }), "{e}");
        assert!(e.to_string().contains("needs speed_m_s > 0, got 0"), "{e}");
    }
    let e = Road::build(&RoadSpec::paper(), -3.0, 10.0, R_TYRE_M, no_dir()).unwrap_err();
    assert!(e.to_string().contains("speed_m_s = -3"), "{e}");
}

#[test]
fn a_run_too_long_for_memory_is_refused() {
    let e = Road::build(&RoadSpec::iso8608("C", 1), 30.0, 1e6, R_TYRE_M, no_dir()).unwrap_err();
    assert!(matches!(e, RoadError::TooLong { .. }), "{e}");
}

// -------------------------------------------------------------- CSV ----

struct TempFile(PathBuf);

impl TempFile {
    fn new(name: &str, text: &str) -> TempFile {
        let dir = std::env::temp_dir().join(format!("hps-road-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        TempFile(path)
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn csv_spec(path: &Path) -> RoadSpec {
    RoadSpec::Csv {
        path: path.to_path_buf(),
    }
}

#[test]
fn csv_x_z_is_interpolated_in_distance() {
    let f = TempFile::new("xz.csv", "x,z\n0,0\n1,0.1\n2,0\n");
    let road = Road::build(&csv_spec(&f.0), 2.0, 2.0, 0.0, no_dir()).unwrap();
    assert_eq!(road.axis(), RoadAxis::Distance);
    // t = 0.25 s at 2 m/s is x = 0.5 m: half-way up at 0.1 m/m × 2 m/s.
    let s = road.at(0.25);
    assert!((s.z_m - 0.05).abs() < 1e-12, "{s:?}");
    assert!((s.rate_m_s - 0.2).abs() < 1e-9, "{s:?}");
    let s = road.at(0.8); // x = 1.6 m, coming down
    assert!(
        (s.z_m - 0.04).abs() < 1e-12 && (s.rate_m_s + 0.2).abs() < 1e-9,
        "{s:?}"
    );
    assert_eq!(road.at(1.5).z_m, 0.0); // beyond the file: last value held
}

#[test]
fn csv_t_z_replays_in_time_without_speed_and_in_distance_with_it() {
    let f = TempFile::new("tz.csv", "t , z\n0,0\n1,0.02\n3,0\n");
    let still = Road::build(&csv_spec(&f.0), 0.0, 4.0, R_TYRE_M, no_dir()).unwrap();
    assert_eq!(still.axis(), RoadAxis::Time);
    let s = still.at(0.5);
    assert!(
        (s.z_m - 0.01).abs() < 1e-12 && (s.rate_m_s - 0.02).abs() < 1e-9,
        "{s:?}"
    );
    let s = still.at(2.0);
    assert!(
        (s.z_m - 0.01).abs() < 1e-12 && (s.rate_m_s + 0.01).abs() < 1e-9,
        "{s:?}"
    );
    let moving = Road::build(&csv_spec(&f.0), 5.0, 4.0, 0.0, no_dir()).unwrap();
    assert_eq!(moving.axis(), RoadAxis::Distance);
    let s = moving.at(0.5);
    assert!(
        (s.z_m - 0.01).abs() < 1e-9 && (s.rate_m_s - 0.02).abs() < 1e-6,
        "{s:?}"
    );
}

#[test]
fn bad_csv_files_are_errors_naming_file_and_line() {
    let cases = [
        ("noheader.csv", "0,0\n1,1\n", ":1: missing header"),
        (
            "nan.csv",
            "x,z\n0,0\n1,zero\n",
            ":3: z = `zero` is not a finite number",
        ),
        (
            "back.csv",
            "x,z\n0,0\n2,1\n\n1.5,1\n",
            ":5: x = 1.5 is not greater than the previous x = 2",
        ),
        (
            "fields.csv",
            "t,z\n0\n",
            ":2: expected 2 comma-separated numbers",
        ),
    ];
    for (name, text, want) in cases {
        let f = TempFile::new(name, text);
        let e = Road::build(&csv_spec(&f.0), 10.0, 1.0, R_TYRE_M, no_dir())
            .unwrap_err()
            .to_string();
        assert!(e.contains(name) && e.contains(want), "{name}: {e}");
    }
    let e = Road::build(
        &csv_spec(Path::new("no/such.csv")),
        10.0,
        1.0,
        R_TYRE_M,
        Path::new("/base"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("/base/no/such.csv") && e.contains("cannot read"),
        "{e}"
    );
}

#[test]
fn sample_csv_loads_relative_to_the_base_dir_and_reproduces_its_rows() {
    let spec = csv_spec(Path::new("roads/sample-xz.csv"));
    let road = Road::build(&spec, 1.0, 31.0, 0.0, &config_dir()).unwrap();
    let text = std::fs::read_to_string(config_dir().join("roads/sample-xz.csv")).unwrap();
    let rows: Vec<(f64, f64)> = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('x'))
        .map(|l| {
            let (x, z) = l.split_once(',').unwrap();
            (x.parse().unwrap(), z.parse().unwrap())
        })
        .collect();
    assert_eq!(rows.len(), 601);
    assert_eq!(rows.last().unwrap().0, 30.0);
    for &(x, z) in rows.iter().step_by(7) {
        let got = road.at(x).z_m;
        assert!((got - z).abs() < 1e-9, "x = {x}: {got} vs {z}");
    }
    // Through a tyre the 20 mm bump at 12 m is still there, and the road never dips below the raw one.
    let env = Road::build(&spec, 1.0, 31.0, R_TYRE_M, &config_dir()).unwrap();
    let rise = env.at(12.4).z_m - env.at(11.6).z_m;
    assert!(rise > 0.015, "{rise}");
    for (e, r) in env.heights_m().iter().zip(road.heights_m()) {
        assert!(e >= r);
    }
}

// ------------------------------------------------------------- TOML ----

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Scenario {
    road: RoadSpec,
}

fn road_toml(text: &str) -> Result<RoadSpec, toml::de::Error> {
    toml::from_str::<Scenario>(text).map(|s| s.road)
}

#[test]
fn road_specs_read_from_toml_with_defaults() {
    let spec = road_toml("[road]\nkind = \"iso8608\"\nclass = \"C\"\nseed = 1\n").unwrap();
    assert_eq!(spec, RoadSpec::iso8608("C", 1));
    assert_eq!(
        road_toml("[road]\nkind = \"paper\"\n").unwrap(),
        RoadSpec::paper()
    );
    let hump = road_toml("[road]\nkind = \"speed-hump\"\nstart_m = 12.5\n").unwrap();
    assert_eq!(hump, RoadSpec::speed_hump(12.5));
    assert_eq!(
        road_toml("[road]\nkind = \"flat\"\n").unwrap(),
        RoadSpec::Flat
    );
    let csv = road_toml("[road]\nkind = \"csv\"\npath = \"roads/sample-xz.csv\"\n").unwrap();
    assert_eq!(csv, csv_spec(Path::new("roads/sample-xz.csv")));
    let lin = road_toml(
        "[road]\nkind = \"iso8608\"\nclass = \"B\"\nseed = 3\nspacing = \"linear\"\nwaves = 500\n",
    )
    .unwrap();
    assert!(matches!(
        lin,
        RoadSpec::Iso8608 {
            spacing: WaveSpacing::Linear,
            waves: 500,
            ..
        }
    ));
}

#[test]
fn unknown_road_keys_and_kinds_are_rejected() {
    let e = road_toml("[road]\nkind = \"paper\"\nspacing = 3.0\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `spacing`"), "{e}");
    let e = road_toml("[road]\nkind = \"cobbles\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("cobbles"), "{e}");
    let e = road_toml("[road]\nkind = \"iso8608\"\nclass = \"C\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("seed"), "{e}");
}

// ---------------------------------------------------------- metrics ----

fn cfg() -> MetricsConfig {
    MetricsConfig {
        static_tyre_force_n: 3335.4,
        s_ref_m: 0.0,
        s_min_m: -0.09,
        s_max_m: 0.09,
        settle_from_s: None,
        settle_band_m: 0.002,
    }
}

fn metrics_of(
    a: &[f64],
    z: &[f64],
    s: &[f64],
    f: &[f64],
    dt: f64,
    c: &MetricsConfig,
) -> RideMetrics {
    RideMetrics::compute(
        &Series {
            dt_s: dt,
            a_s_m_s2: a,
            z_s_m: z,
            stroke_m: s,
            tyre_force_n: f,
        },
        c,
    )
}

fn sine(amp: f64, f_hz: f64, dt: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| amp * (TAU * f_hz * i as f64 * dt).sin())
        .collect()
}

#[test]
fn comfort_metrics_of_a_pure_1_hz_sine() {
    let (amp, dt, dur) = (0.8, 1e-3, 120.0);
    let n = (dur / dt) as usize;
    let a = sine(amp, 1.0, dt, n);
    let zeros = vec![0.0; n];
    let force = vec![3335.4; n];
    let m = metrics_of(&a, &zeros, &zeros, &force, dt, &cfg());
    let b = amp * wk_gain(1.0); // weighted amplitude
    eprintln!("1 Hz sine A = {amp}: wk_rms {:.5} (A/√2·|Wk| = {:.5}), VDV {:.5} (analytic {:.5}), MTVV {:.5}, crest {:.4}",
        m.wk_rms_m_s2, b / 2f64.sqrt(), m.vdv_m_s175, b * (3.0 * dur / 8.0).powf(0.25), m.mtvv_m_s2, m.crest_factor);
    assert!((m.wk_rms_m_s2 / (b / 2f64.sqrt()) - 1.0).abs() < 0.01);
    // ∫ (B sin ωt)⁴ dt = 3B⁴T/8.
    assert!((m.vdv_m_s175 / (b * (3.0 * dur / 8.0).powf(0.25)) - 1.0).abs() < 0.01);
    assert!((m.rms_body_accel_m_s2 - amp / 2f64.sqrt()).abs() < 1e-6);
    assert!((m.peak_body_accel_m_s2 - amp).abs() < 1e-6);
    // An abrupt start rings the 0.4 Hz high-pass and lifts MTVV and the
    // crest factor by ~6 %; faded in over 10 s (as a real run starts from
    // rest) MTVV is the steady sine's B/√2, and the crest factor √2 over the
    // RMS dilution of the fade (mean square of a Hann half over 10 s: 3/8).
    let fade_s = 10.0;
    let faded: Vec<f64> = a
        .iter()
        .enumerate()
        .map(|(i, v)| v * (0.5 * (1.0 - (PI * (i as f64 * dt / fade_s).min(1.0)).cos())))
        .collect();
    let m = metrics_of(&faded, &zeros, &zeros, &force, dt, &cfg());
    let dilution = ((dur - fade_s + 0.375 * fade_s) / dur).sqrt();
    eprintln!(
        "faded 1 Hz sine: MTVV {:.5} (B/√2 {:.5}), crest {:.4} (√2/{dilution:.4} = {:.4})",
        m.mtvv_m_s2,
        b / 2f64.sqrt(),
        m.crest_factor,
        2f64.sqrt() / dilution
    );
    assert!((m.mtvv_m_s2 / (b / 2f64.sqrt()) - 1.0).abs() < 0.01);
    assert!((m.wk_rms_m_s2 / (b / 2f64.sqrt() * dilution) - 1.0).abs() < 0.01);
    assert!((m.crest_factor / (2f64.sqrt() / dilution) - 1.0).abs() < 0.01);
}

#[test]
fn mtvv_catches_a_one_second_burst() {
    let dt = 1e-3;
    let n = 20_000;
    // Quiet, then 1 s of 4 Hz at 2 m/s², then quiet.
    let a: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 * dt;
            if (10.0..11.0).contains(&t) {
                2.0 * (TAU * 4.0 * t).sin()
            } else {
                0.0
            }
        })
        .collect();
    let zeros = vec![0.0; n];
    let force = vec![1000.0; n];
    let m = metrics_of(&a, &zeros, &zeros, &force, dt, &cfg());
    let burst = 2.0 * wk_gain(4.0) / 2f64.sqrt();
    // The weighted burst rings a little past its second; MTVV ≈ the burst RMS,
    // while the run's RMS is diluted by √20.
    assert!(
        (m.mtvv_m_s2 / burst - 1.0).abs() < 0.05,
        "{} vs {burst}",
        m.mtvv_m_s2
    );
    assert!(m.wk_rms_m_s2 < 0.3 * m.mtvv_m_s2, "{}", m.wk_rms_m_s2);
}

#[test]
fn liftoff_time_counts_samples_at_or_below_zero_force() {
    let dt = 0.002;
    let force: Vec<f64> = (0..1000)
        .map(|i| match i % 10 {
            0..=2 => 0.0,
            3 => -5.0,
            _ => 3000.0,
        })
        .collect();
    let zeros = vec![0.0; force.len()];
    let m = metrics_of(&zeros, &zeros, &zeros, &force, dt, &cfg());
    assert_eq!(m.liftoff_s, 400.0 * dt);
}

#[test]
fn dynamic_tyre_load_of_a_square_wave_is_its_amplitude_over_static() {
    let c = cfg();
    let force: Vec<f64> = (0..2000)
        .map(|i| c.static_tyre_force_n + if i % 2 == 0 { 400.0 } else { -400.0 })
        .collect();
    let zeros = vec![0.0; force.len()];
    let m = metrics_of(&zeros, &zeros, &zeros, &force, 1e-3, &c);
    assert!((m.dtl_rms - 400.0 / 3335.4).abs() < 1e-12, "{}", m.dtl_rms);
    assert_eq!(m.liftoff_s, 0.0);
}

#[test]
fn stroke_body_and_levelling_metrics_of_a_payload_step() {
    // Stroke sags 60 mm at t = 2 s, then recovers as e^(−(t−2)/τ), τ = 1.5 s.
    let (dt, tau, sag) = (1e-3, 1.5, 0.06);
    let n = 20_000;
    let c = MetricsConfig {
        s_ref_m: 0.01,
        settle_from_s: Some(2.0),
        ..cfg()
    };
    let stroke: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 * dt;
            c.s_ref_m
                - if t < 2.0 {
                    0.0
                } else {
                    sag * (-(t - 2.0) / tau).exp()
                }
        })
        .collect();
    let z: Vec<f64> = stroke.iter().map(|s| 0.5 * (s - c.s_ref_m)).collect();
    let zeros = vec![0.0; n];
    let force = vec![3335.4; n];
    let m = metrics_of(&zeros, &z, &stroke, &force, dt, &c);
    assert!((m.stroke_peak_m - sag).abs() < 1e-12);
    assert!((m.peak_body_disp_m - sag / 2.0).abs() < 1e-12);
    // Margin: the lowest stroke, s_ref − sag, to the bump stop at −0.09.
    assert!((m.stroke_margin_m - (c.s_ref_m - sag + 0.09)).abs() < 1e-12);
    // Settled when sag·e^(−t/τ) ≤ 2 mm: t = τ·ln(30).
    let expect = tau * (sag / c.settle_band_m).ln();
    let got = m.settling_time_s.unwrap();
    assert!((got - expect).abs() <= 1.5 * dt, "{got} vs {expect}");
    // Levelling error: mean of sag·e^(−(t−2)/τ) over the last second, t = 19..20 s.
    let expect_lev = sag * tau * ((-(17.0) / tau).exp() - (-(18.0) / tau).exp());
    assert!(
        (m.levelling_error_m / expect_lev - 1.0).abs() < 0.01,
        "{} vs {expect_lev}",
        m.levelling_error_m
    );
    // ∫ e^(−2u/τ) over 18 s for the RMS, analytic.
    let expect_rms = (sag * sag * tau / 2.0 * (1.0 - (-36.0 / tau).exp()) / 20.0).sqrt();
    assert!(
        (m.stroke_rms_m / expect_rms - 1.0).abs() < 1e-3,
        "{} vs {expect_rms}",
        m.stroke_rms_m
    );
}

#[test]
fn settling_is_none_without_a_step_or_if_it_never_settles() {
    let n = 3000;
    let stroke: Vec<f64> = (0..n).map(|i| if i < 2000 { 0.0 } else { -0.01 }).collect();
    let zeros = vec![0.0; n];
    let force = vec![3335.4; n];
    let no_step = metrics_of(&zeros, &zeros, &stroke, &force, 1e-3, &cfg());
    assert_eq!(no_step.settling_time_s, None);
    let c = MetricsConfig {
        settle_from_s: Some(1.5),
        ..cfg()
    };
    let never = metrics_of(&zeros, &zeros, &stroke, &force, 1e-3, &c);
    assert_eq!(never.settling_time_s, None);
    assert!((never.levelling_error_m - 0.01).abs() < 1e-12);
}

#[test]
fn mismatched_series_are_an_error_naming_the_lengths() {
    let a = [0.0; 10];
    let b = [0.0; 9];
    let e = RideMetrics::try_compute(
        &Series {
            dt_s: 0.01,
            a_s_m_s2: &a,
            z_s_m: &a,
            stroke_m: &b,
            tyre_force_n: &a,
        },
        &cfg(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("stroke_m 9") && e.contains("a_s_m_s2 has 10"),
        "{e}"
    );
}

#[test]
fn welch_finds_a_sine_at_its_frequency_with_its_power() {
    let fs = 100.0;
    let x = sine(3.0, 12.5, 1.0 / fs, 1 << 14);
    let (f, p) = welch_psd(&x, fs, 1024);
    let (kmax, _) = p.iter().enumerate().fold(
        (0, f64::MIN),
        |(ki, m), (i, &v)| if v > m { (i, v) } else { (ki, m) },
    );
    assert!((f[kmax] - 12.5).abs() < 1e-9);
    let power: f64 = p.iter().sum::<f64>() * (f[1] - f[0]);
    assert!((power / 4.5 - 1.0).abs() < 0.01, "{power}");
}

// ---------------------------------------------------------- two tracks ----

/// Welch cross-spectral density of `x` and `y` (real part), the same
/// segments and window as [`welch_psd`], by the polarisation identity
/// `Re G_xy = (G_{x+y} − G_{x−y})/4`.
fn welch_co_spectrum(x: &[f64], y: &[f64], fs: f64, seg: usize) -> Vec<f64> {
    let sum: Vec<f64> = x.iter().zip(y).map(|(a, b)| a + b).collect();
    let diff: Vec<f64> = x.iter().zip(y).map(|(a, b)| a - b).collect();
    let (_, ps) = welch_psd(&sum, fs, seg);
    let (_, pd) = welch_psd(&diff, fs, seg);
    ps.iter().zip(&pd).map(|(s, d)| (s - d) / 4.0).collect()
}

#[test]
fn two_track_class_c_has_the_class_psd_on_each_track_and_the_coherence_of_the_model() {
    let track_m = 1.55;
    let spec = RoadSpec::Iso8608TwoTrack {
        class: "C".into(),
        seed: 42,
        n_min_cycles_m: 0.011,
        n_max_cycles_m: 2.83,
        waves: 2000,
        spacing: WaveSpacing::Log,
        fade_in_m: 0.0,
        coherence_omega_p_rad: None,
        coherence_p: None,
    };
    let length_m = 4000.0;
    let road = TwoTrackRoad::build(&spec, 1.0, length_m, 0.0, track_m, 2.7, no_dir()).unwrap();
    let dx = 0.02;
    let n = (length_m / dx) as usize;
    let zl: Vec<f64> = (0..n).map(|i| road.left().at(i as f64 * dx).z_m).collect();
    let zr: Vec<f64> = (0..n).map(|i| road.right().at(i as f64 * dx).z_m).collect();
    let seg = 8192;
    let (f, pl) = welch_psd(&zl, 1.0 / dx, seg);
    let (_, pr) = welch_psd(&zr, 1.0 / dx, seg);
    let co = welch_co_spectrum(&zl, &zr, 1.0 / dx, seg);
    let gd0 = iso8608_gd0_m3("C").unwrap();
    let gd = |n: f64| gd0 * (0.1 / n).powi(2);
    let (op, p) = coherence_default("C").unwrap();
    let mut lo = 0.0625;
    let mut gammas = Vec::new();
    while lo < 2.0 {
        let hi = 2.0 * lo;
        let band: Vec<usize> = (0..f.len()).filter(|&k| f[k] >= lo && f[k] < hi).collect();
        let df = f[1] - f[0];
        let (a, b) = (f[band[0]] - df / 2.0, f[band[band.len() - 1]] + df / 2.0);
        let expected = gd0 * 0.01 * (1.0 / a - 1.0 / b);
        let power = |ps: &[f64]| band.iter().map(|&k| ps[k] * df).sum::<f64>();
        let (l, r, c) = (power(&pl), power(&pr), power(&co));
        // The band's coherency: Re ΣG_LR / sqrt(ΣG_LL·ΣG_RR), against the
        // model's γ weighted by the class's PSD over the same bins.
        let measured = c / (l * r).sqrt();
        let model = band
            .iter()
            .map(|&k| two_track_coherence(f[k], track_m, op, p) * gd(f[k]))
            .sum::<f64>()
            / band.iter().map(|&k| gd(f[k])).sum::<f64>();
        eprintln!(
            "two-track class C {lo:.4}-{hi:.4} cycles/m: left {:+.1} %, right {:+.1} % of the class; coherency {measured:.3} (model {model:.3})",
            100.0 * (l / expected - 1.0),
            100.0 * (r / expected - 1.0)
        );
        assert!(
            (l / expected - 1.0).abs() < 0.20,
            "left band {lo}: {l} vs {expected}"
        );
        assert!(
            (r / expected - 1.0).abs() < 0.20,
            "right band {lo}: {r} vs {expected}"
        );
        assert!(
            (measured - model).abs() < 0.1,
            "band {lo}: coherency {measured} vs {model}"
        );
        gammas.push(measured);
        lo = hi;
    }
    // Well correlated at long wavelengths, nearly independent at short ones.
    assert!(
        gammas[0] > 0.7 && *gammas.last().unwrap() < 0.1,
        "{gammas:?}"
    );
}

#[test]
fn two_track_roads_put_the_rear_wheels_on_the_front_tracks_a_wheelbase_later() {
    let spec = RoadSpec::Iso8608TwoTrack {
        class: "D".into(),
        seed: 3,
        n_min_cycles_m: 0.011,
        n_max_cycles_m: 2.83,
        waves: 500,
        spacing: WaveSpacing::Log,
        fade_in_m: 5.0,
        coherence_omega_p_rad: None,
        coherence_p: None,
    };
    let (v, l) = (20.0, 2.7);
    let road = TwoTrackRoad::build(&spec, v, 10.0, R_TYRE_M, 1.55, l, no_dir()).unwrap();
    assert!((road.delay_s() - l / v).abs() < 1e-15);
    for k in 0..200 {
        let t = 0.2 + 0.0437 * k as f64;
        let w = road.at(t);
        let later = road.at(t + l / v);
        assert_eq!(w[0].z_m, road.left().at(t).z_m);
        assert_eq!(w[1].z_m, road.right().at(t).z_m);
        assert!((later[2].z_m - w[0].z_m).abs() < 1e-12 && (later[3].z_m - w[1].z_m).abs() < 1e-12);
    }
    // The tracks differ (through the envelope too) and start level.
    let diff = (0..2000)
        .map(|k| {
            (road.at(k as f64 * 0.005).map(|s| s.z_m)[0] - road.at(k as f64 * 0.005)[1].z_m).abs()
        })
        .fold(0.0, f64::max);
    assert!(diff > 1e-3, "{diff}");
    assert!(road.at(0.0).iter().all(|s| s.z_m.abs() < 2e-4));
    // A single-track road is the same on both tracks; the quarter car
    // refuses a two-track road.
    let one =
        TwoTrackRoad::build(&RoadSpec::paper(), 10.0, 8.0, R_TYRE_M, 1.55, l, no_dir()).unwrap();
    for k in 0..800 {
        let w = one.at(k as f64 * 0.01);
        assert_eq!(w[0], w[1]);
        assert_eq!(w[2], w[3]);
    }
    let e = Road::build(&spec, v, 1.0, R_TYRE_M, no_dir())
        .unwrap_err()
        .to_string();
    assert!(e.contains("iso8608-two-track") && e.contains("full"), "{e}");
    // Class F has no measured coherence: its parameters must be given.
    let mut f = spec.clone();
    if let RoadSpec::Iso8608TwoTrack { class, .. } = &mut f {
        *class = "F".into();
    }
    let e = TwoTrackRoad::build(&f, v, 1.0, R_TYRE_M, 1.55, l, no_dir())
        .unwrap_err()
        .to_string();
    assert!(e.contains("coherence_omega_p_rad"), "{e}");
}

#[test]
fn full_coherence_gives_the_single_track_road_on_both_tracks() {
    // γ = 1 everywhere (Ω_p huge): both tracks are the iso8608 road of the same seed.
    let two = RoadSpec::Iso8608TwoTrack {
        class: "C".into(),
        seed: 11,
        n_min_cycles_m: 0.011,
        n_max_cycles_m: 2.83,
        waves: 300,
        spacing: WaveSpacing::Log,
        fade_in_m: 5.0,
        coherence_omega_p_rad: Some(1e12),
        coherence_p: Some(1.0),
    };
    let mut single = iso("C", 11);
    if let RoadSpec::Iso8608 {
        waves, fade_in_m, ..
    } = &mut single
    {
        *waves = 300;
        *fade_in_m = 5.0;
    }
    let pair = TwoTrackRoad::build(&two, 10.0, 10.0, R_TYRE_M, 1.55, 2.7, no_dir()).unwrap();
    let one = Road::build(&single, 10.0, 10.0, R_TYRE_M, no_dir()).unwrap();
    let worst = one
        .heights_m()
        .iter()
        .zip(pair.left().heights_m())
        .zip(pair.right().heights_m())
        .map(|((a, b), c)| (a - b).abs().max((a - c).abs()))
        .fold(0.0, f64::max);
    assert!(worst < 1e-12, "{worst}");
}

#[test]
fn two_track_csv_files_feed_each_track_and_errors_name_the_line() {
    let good = TempFile::new(
        "two-track.csv",
        "# left bump, right flat\nx,z_left,z_right\n0,0,0\n10,0,0\n10.5,0.04,0\n11,0,0\n30,0,0\n",
    );
    let road =
        TwoTrackRoad::build(&csv_spec(&good.0), 10.0, 2.0, 0.0, 1.55, 2.7, no_dir()).unwrap();
    let w = road.at(1.05);
    assert!((w[0].z_m - 0.04).abs() < 1e-9 && w[1].z_m == 0.0, "{w:?}");
    let rear = road.at(1.05 + 0.27);
    assert!(
        (rear[2].z_m - 0.04).abs() < 1e-9 && rear[3].z_m == 0.0,
        "{rear:?}"
    );
    let bad = TempFile::new("two-track-bad.csv", "x,z_left,z_right\n0,0,0\n1,0.1\n");
    let e = TwoTrackRoad::build(&csv_spec(&bad.0), 10.0, 2.0, 0.0, 1.55, 2.7, no_dir())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("two-track-bad.csv:3: expected 3 comma-separated numbers"),
        "{e}"
    );
}
