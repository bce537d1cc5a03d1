//! The full car's ride on rough two-track roads, and the levelling loops'
//! stability margins measured on the plant, so that the rough-road roll
//! limit cycle (issue: the active car on the class C two-track road at
//! 20 m/s broke into a 2.2 Hz roll oscillation after 13.5 s, spools at ±1,
//! 7.9° peak roll, 20 s of lift-off) cannot come back unnoticed.
//!
//! - **Ride** (`hps-sim`'s full-car run, [`hps_hil::fullsim::run`], through
//!   the FD frames with the bench's sensor noise): on the class C and class B
//!   two-track roads at 20 m/s the active car's seat Wk and every wheel's
//!   dynamic tyre load are at most the passive car's + 5 %, no wheel lifts
//!   off and no strut touches a stop more than on the passive car, the peak
//!   roll is at most the passive car's and no spool saturates. The shipped
//!   configuration (skyhook per mode) and the levelling alone on class C.
//! - **Loop margins**: each levelling loop's gain `L(jω)` measured on the
//!   full-car plant by a sinusoid injected at the spools along the mode
//!   (`L = −U_level/(U_level + D)` at the injected frequency, the other
//!   loops and the skyhook terms closed): phase margin at the first
//!   crossover and gain margin where the phase first reaches −180°. Roll is
//!   measured on the class C road with both tracks equal (the road works the
//!   seals and dampers as it does on the two-track road, but excites no
//!   roll, so what rolls is the injection), heave and pitch on a flat road at
//!   an amplitude that slides the seals. The old tuning (roll kp 20, ki 20 on
//!   the raw strokes) is measured too: the test must see its gain margin of
//!   about 1 at the roll mode.
//!
//! Run with `cargo test -p hps-hil --release --test fullcar_ride -- --nocapture`.
use hps::config::Config;
use hps::control::carctl::{CarControlConfig, CarController, CarInputs, CarStrategy, ModalLowpass};
use hps::control::modal::Modes;
use hps::control::pid::PidGains;
use hps_hil::fullsim::{self, FullRunResult, VehicleMetrics};
use hps_hil::model::{FullCar, FullInputs, FullPlant, PlantParams};
use hps_hil::road::{RoadSpec, TwoTrackRoad};
use hps_hil::scenario::{Scenario, Variant};
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

const DT: f64 = 1e-3;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn params() -> PlantParams {
    PlantParams::load(&repo().join("config/plant.toml")).unwrap()
}

fn shipped() -> Config {
    Config::load(&repo().join("config/hpsd.toml")).unwrap()
}

fn class_c() -> Scenario {
    Scenario::load(&repo().join("config/scenarios/iso8608-c-20ms-two-track.toml")).unwrap()
}

fn class_b() -> Scenario {
    Scenario::load(&repo().join("config/scenarios/iso8608-b-20ms-two-track.toml")).unwrap()
}

fn run(s: &Scenario, cfg: &Config, variant: Variant) -> FullRunResult {
    let p = params();
    let f = &p.fullcar;
    let road = s
        .two_track_road(p.tyre.radius_m, f.track_front_m, f.a_m + f.b_m)
        .unwrap();
    fullsim::run(s, &road, &p, cfg, variant).unwrap()
}

/// Time any strut spends on a stop, summed over the corners, s.
fn stop_time_s(r: &FullRunResult, p: &PlantParams) -> f64 {
    let dt = r.records[1].t_s - r.records[0].t_s;
    r.records
        .iter()
        .flat_map(|x| x.truth.corner.iter())
        .filter(|c| c.stroke_m >= p.stops.s_max_m || c.stroke_m <= p.stops.s_min_m)
        .count() as f64
        * dt
}

fn lift_off_s(m: &VehicleMetrics) -> f64 {
    m.corners.iter().map(|c| c.lift_off_s).sum()
}

/// The ride goals of the issue on `s`: the active car (controller `cfg`)
/// against the passive car; its peak roll at most `roll_factor` times the
/// passive car's (a limit cycle is tens of times it).
fn assert_ride_no_worse_than_passive(what: &str, s: &Scenario, cfg: &Config, roll_factor: f64) {
    let p = params();
    let passive = run(s, cfg, Variant::Passive);
    let active = run(s, cfg, Variant::Active);
    let (pm, am) = (&passive.metrics, &active.metrics);
    let peak_spool = active
        .records
        .iter()
        .flat_map(|x| x.truth.corner.iter())
        .fold(0.0f64, |a, c| a.max(c.spool_x.abs()));
    let dtl = |m: &VehicleMetrics| -> Vec<String> {
        m.corners
            .iter()
            .map(|c| format!("{} {:.4}", c.corner, c.dtl_rms))
            .collect()
    };
    eprintln!(
        "{what}: seat Wk active {:.3} m/s², passive {:.3} ({:+.1} %); CG Wk {:.3} vs {:.3} ({:+.1} %); \
         DTL active [{}] passive [{}]; peak roll {:.3}° vs {:.3}°, peak pitch {:.3}° vs {:.3}°; \
         lift-off {:.3} s vs {:.3} s; on the stops {:.3} s vs {:.3} s; worst stroke {:.1} mm vs {:.1} mm; \
         peak |spool| {peak_spool:.2}",
        am.wk_rms_seat_m_s2,
        pm.wk_rms_seat_m_s2,
        100.0 * (am.wk_rms_seat_m_s2 / pm.wk_rms_seat_m_s2 - 1.0),
        am.wk_rms_cg_m_s2,
        pm.wk_rms_cg_m_s2,
        100.0 * (am.wk_rms_cg_m_s2 / pm.wk_rms_cg_m_s2 - 1.0),
        dtl(am).join(", "),
        dtl(pm).join(", "),
        am.roll_peak_deg,
        pm.roll_peak_deg,
        am.pitch_peak_deg,
        pm.pitch_peak_deg,
        lift_off_s(am),
        lift_off_s(pm),
        stop_time_s(&active, &p),
        stop_time_s(&passive, &p),
        am.corners.iter().map(|c| c.stroke_peak_m).fold(0.0, f64::max) * 1e3,
        pm.corners.iter().map(|c| c.stroke_peak_m).fold(0.0, f64::max) * 1e3,
    );
    assert!(
        am.wk_rms_seat_m_s2 <= 1.05 * pm.wk_rms_seat_m_s2,
        "{what}: seat Wk {} vs passive {}",
        am.wk_rms_seat_m_s2,
        pm.wk_rms_seat_m_s2
    );
    for (a, b) in am.corners.iter().zip(&pm.corners) {
        assert!(
            a.dtl_rms <= 1.05 * b.dtl_rms,
            "{what}: {} DTL {} vs passive {}",
            a.corner,
            a.dtl_rms,
            b.dtl_rms
        );
        assert!(
            a.lift_off_s <= b.lift_off_s,
            "{what}: {} lift-off {} s vs passive {} s",
            a.corner,
            a.lift_off_s,
            b.lift_off_s
        );
    }
    assert!(
        stop_time_s(&active, &p) <= stop_time_s(&passive, &p),
        "{what}: on the stops"
    );
    assert!(
        am.roll_peak_deg <= roll_factor * pm.roll_peak_deg,
        "{what}: peak roll {} vs passive {}",
        am.roll_peak_deg,
        pm.roll_peak_deg
    );
    assert!(peak_spool < 1.0, "{what}: a spool saturated");
}

#[test]
fn class_c_two_track_ride_is_no_worse_than_the_passive_cars() {
    assert_ride_no_worse_than_passive(
        "class C, shipped (skyhook per mode)",
        &class_c(),
        &shipped(),
        1.0,
    );
}

#[test]
fn class_c_two_track_ride_with_the_levelling_alone_is_no_worse_than_the_passive_cars() {
    let mut cfg = shipped();
    cfg.car.strategy = CarStrategy::Levelling;
    // Without the skyhook nothing damps the roll more than the valve-neutral
    // car's dampers (it rolls 0.47° on this road, the passive car 0.44°).
    assert_ride_no_worse_than_passive("class C, levelling alone", &class_c(), &cfg, 1.25);
}

#[test]
fn class_b_two_track_ride_is_no_worse_than_the_passive_cars() {
    assert_ride_no_worse_than_passive(
        "class B, shipped (skyhook per mode)",
        &class_b(),
        &shipped(),
        1.0,
    );
}

// ------------------------------------------------------ loop margins ----

mod car_loop;

/// `L(jω)` of mode `mode` (0 heave, 1 roll, 2 pitch) at `f_hz`: the
/// controller `cfg` closed around the full-car plant at 1 kHz (strokes
/// quantised as on the bus, pressures at 100 Hz, the supervisor's gate), a
/// sinusoid of `amp` spool added along the mode from 0.5 s on; after
/// `settle_s`, Hann-windowed Fourier coefficients at `f_hz` of the levelling
/// PID's output `u` and of `u + d` over whole periods: `L = −U/(U + D)`, as
/// `(|L|, arg L in degrees)`.
fn loop_gain(
    cfg: &CarControlConfig,
    mode: usize,
    f_hz: f64,
    amp: f64,
    road: Option<&TwoTrackRoad>,
) -> (f64, f64) {
    let settle_s = 4.0;
    let periods = ((f_hz * 8.0).ceil()).max(3.0);
    let t_end = settle_s + periods / f_hz;
    let mut car = FullCar::new(&PlantParams::default()).unwrap();
    let mut ctl = CarController::new(*cfg).unwrap();
    let mut gates = car_loop::Gates::new();
    let pattern = {
        let mut m = [0.0; 4];
        m[mode] = 1.0;
        ctl.transform().to_corners(&Modes::from_array(m))
    };
    let w = TAU * f_hz;
    let mut inp = CarInputs::default();
    let mut truth = car.truth();
    // Σ win·x·e^{−jωt} of the PID's share and of the total.
    let (mut u_re, mut u_im, mut t_re, mut t_im) = (0.0, 0.0, 0.0, 0.0);
    let n = (t_end / DT).round() as usize;
    for k in 0..n {
        let t = k as f64 * DT;
        car_loop::sense(&mut inp, &truth, k, &[0.0; 4]);
        let out = ctl.step(t, DT, &inp);
        let u = out.command_level.to_array()[mode];
        let d = if t >= 0.5 {
            amp * (w * (t - 0.5)).sin()
        } else {
            0.0
        };
        let requested: [f64; 4] = std::array::from_fn(|i| out.spool[i] + d * pattern[i]);
        let spool = gates.apply(t, k, DT, &requested);
        let r = road.map(|r| r.at(t + 0.5 * DT));
        car.step(
            DT,
            &FullInputs {
                spool_cmd: spool,
                road_m: r.map_or([0.0; 4], |r| r.map(|x| x.z_m)),
                road_rate_m_s: r.map_or([0.0; 4], |r| r.map(|x| x.rate_m_s)),
                ..Default::default()
            },
        );
        truth = car.truth();
        if t >= settle_s {
            let win = 0.5 * (1.0 - (TAU * (t - settle_s) / (t_end - settle_s)).cos());
            let (c, s) = (win * (w * t).cos(), -win * (w * t).sin());
            u_re += u * c;
            u_im += u * s;
            t_re += (u + d) * c;
            t_im += (u + d) * s;
        }
    }
    // −U/T as a complex number.
    let den = t_re * t_re + t_im * t_im;
    let l_re = -(u_re * t_re + u_im * t_im) / den;
    let l_im = -(u_im * t_re - u_re * t_im) / den;
    (l_re.hypot(l_im), l_im.atan2(l_re).to_degrees())
}

/// The margins of a measured `L` on an ascending frequency grid.
#[derive(Debug)]
struct Margins {
    /// First gain crossover, Hz, and the phase margin there, °.
    crossover_hz: f64,
    phase_margin_deg: f64,
    /// Where the phase first reaches −180°, Hz, and 1/|L| there.
    phase_crossover_hz: f64,
    gain_margin: f64,
}

fn margins(f_hz: &[f64], l: &[(f64, f64)]) -> Margins {
    // Unwrap the phase from the first point, taken in (−360°, 0°].
    let mut ph = Vec::with_capacity(l.len());
    let mut prev = if l[0].1 > 0.0 { l[0].1 - 360.0 } else { l[0].1 };
    for (k, &(_, p)) in l.iter().enumerate() {
        let mut p = p;
        if k > 0 {
            while p - prev > 180.0 {
                p -= 360.0;
            }
            while p - prev < -180.0 {
                p += 360.0;
            }
        } else {
            p = prev;
        }
        ph.push(p);
        prev = p;
    }
    let lerp = |k: usize, x0: f64, x1: f64, target: f64| {
        let a = (target - x0) / (x1 - x0);
        (
            f_hz[k] * (f_hz[k + 1] / f_hz[k]).powf(a),
            a, // fraction of the way from k to k + 1
        )
    };
    let mut m = Margins {
        crossover_hz: f64::NAN,
        phase_margin_deg: f64::NAN,
        phase_crossover_hz: f64::NAN,
        gain_margin: f64::INFINITY,
    };
    for k in 0..l.len() - 1 {
        if l[k].0 >= 1.0 && l[k + 1].0 < 1.0 {
            let (f, a) = lerp(k, l[k].0.ln(), l[k + 1].0.ln(), 0.0);
            m.crossover_hz = f;
            m.phase_margin_deg = 180.0 + ph[k] + a * (ph[k + 1] - ph[k]);
            break;
        }
    }
    for k in 0..l.len() - 1 {
        if ph[k] > -180.0 && ph[k + 1] <= -180.0 {
            let (f, a) = lerp(k, ph[k], ph[k + 1], -180.0);
            m.phase_crossover_hz = f;
            m.gain_margin = 1.0 / (l[k].0.ln() + a * (l[k + 1].0.ln() - l[k].0.ln())).exp();
            break;
        }
    }
    m
}

fn measure(
    what: &str,
    cfg: &CarControlConfig,
    mode: usize,
    amp: f64,
    road: Option<&TwoTrackRoad>,
    f_hz: &[f64],
) -> Margins {
    let l: Vec<(f64, f64)> = f_hz
        .iter()
        .map(|&f| loop_gain(cfg, mode, f, amp, road))
        .collect();
    let m = margins(f_hz, &l);
    let pts: Vec<String> = f_hz
        .iter()
        .zip(&l)
        .map(|(f, (g, p))| format!("{f} Hz {g:.3}∠{p:.0}°"))
        .collect();
    eprintln!(
        "{what}: crossover {:.2} Hz, phase margin {:.0}°; phase −180° at {:.2} Hz, gain margin {:.2}; L: {}",
        m.crossover_hz,
        m.phase_margin_deg,
        m.phase_crossover_hz,
        m.gain_margin,
        pts.join(", ")
    );
    m
}

/// The class C road with the left track under both wheels.
fn equal_tracks_class_c() -> TwoTrackRoad {
    let p = params();
    TwoTrackRoad::build(
        &RoadSpec::iso8608("C", 1),
        20.0,
        20.0,
        p.tyre.radius_m,
        p.fullcar.track_front_m,
        p.fullcar.a_m + p.fullcar.b_m,
        &repo(),
    )
    .unwrap()
}

const ROLL_F_HZ: [f64; 13] = [
    0.2, 0.3, 0.45, 0.6, 0.8, 1.0, 1.2, 1.5, 1.8, 2.0, 2.2, 2.4, 2.7,
];

#[test]
fn the_roll_levelling_loop_keeps_its_margins_on_the_class_c_road() {
    let road = equal_tracks_class_c();
    let cfg = shipped().car;
    let m = measure(
        "roll, shipped (skyhook per mode)",
        &cfg,
        1,
        0.02,
        Some(&road),
        &ROLL_F_HZ,
    );
    assert!(m.phase_margin_deg >= 40.0, "{m:?}");
    assert!(m.gain_margin >= 2.5, "{m:?}");
    let lev = CarControlConfig {
        strategy: CarStrategy::Levelling,
        ..cfg
    };
    let m = measure(
        "roll, levelling alone",
        &lev,
        1,
        0.02,
        Some(&road),
        &ROLL_F_HZ,
    );
    assert!(m.phase_margin_deg >= 45.0, "{m:?}");
    assert!(m.gain_margin >= 2.5, "{m:?}");
    // The tuning that limit-cycled: the levelling on the raw strokes,
    // heave kp 4.6 / ki 2, roll 20 / 20, pitch 6 / 2. Its roll loop gain
    // stays near 1 from 0.6 Hz to the roll mode, where the phase reaches
    // −180°.
    let pi = |kp, ki| PidGains {
        kp,
        ki,
        ..PidGains::default()
    };
    let old = CarControlConfig {
        strategy: CarStrategy::Levelling,
        heave: pi(4.6, 2.0),
        roll: pi(20.0, 20.0),
        pitch: pi(6.0, 2.0),
        level_lowpass: ModalLowpass {
            heave_s: 0.0,
            roll_s: 0.0,
            pitch_s: 0.0,
        },
        ..cfg
    };
    let m = measure(
        "roll, the old tuning",
        &old,
        1,
        0.02,
        Some(&road),
        &ROLL_F_HZ,
    );
    assert!(m.gain_margin < 1.3, "{m:?}");
}

#[test]
fn the_heave_and_pitch_levelling_loops_have_their_margins() {
    let cfg = shipped().car;
    let f = [0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0, 1.2];
    for (mode, name) in [(0, "heave"), (2, "pitch")] {
        let m = measure(
            &format!("{name}, shipped, flat road"),
            &cfg,
            mode,
            0.1,
            None,
            &f,
        );
        assert!(m.phase_margin_deg >= 40.0, "{name}: {m:?}");
        assert!(m.gain_margin >= 2.5, "{name}: {m:?}");
        assert!(
            m.crossover_hz > 0.15 && m.crossover_hz < 0.4,
            "{name}: {m:?}"
        );
    }
}
