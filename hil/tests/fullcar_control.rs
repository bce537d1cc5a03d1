//! hpsd's four-corner controller ([`hps::control::carctl`]) closed around the
//! full-car plant at 1 kHz, against the passive full car with the same
//! anti-roll bars, on the design note's manoeuvres. Each test prints the
//! measured figure beside the passive car's and asserts the goal of issue 9:
//!
//! | manoeuvre | goal |
//! |---|---|
//! | ramp steer 0 → 0.6 g over 6 s: roll gradient (0.1–0.5 g) | ≤ 10 % of passive |
//! | step steer 0 → 0.4 g in 0.15 s: peak roll | ≤ 30 % of passive |
//! | braking 0 → −0.8 g in 0.3 s, hold 2 s, release: peak pitch | ≤ 10 % of passive |
//! | double lane change ±0.5 g: peak roll | ≤ 20 % of passive |
//! | +150 kg at x = −b − 0.3 m | every corner within 2 mm in ≤ 10 s, warp ≤ 1 mm |
//!
//! The loop carries what the bus would: strokes quantised to 1e-5 m, body
//! accelerations to 1e-3 m/s², pressures to 0.01 bar and sampled at 100 Hz,
//! the vehicle-dynamics frame (a_x, a_y, yaw rate, speed) at 100 Hz; every
//! command passes the supervisor's gate (spool limit and rate limit, as in
//! hpsd). Angles are body to ground. Run with
//! `cargo test -p hps-hil --release --test fullcar_control -- --nocapture`.
//! The last test runs the whole four-corner core (`CarCore`) on the FD
//! frames the bus would carry, with a corner dropout in the manoeuvre.
use hps::control::carctl::{CarControlConfig, CarController, CarInputs};
use hps::control::feedforward::{VehicleDynamics, VehicleSample};
use hps::control::pid::{Pid, PidGains};
use hps_hil::model::{FullCar, FullInputs, FullPlant, FullTruth, PassiveFullCar, PlantParams};
use hps_hil::scenario::{manoeuvre::Manoeuvre as Profiles, Scenario};

const DT: f64 = 1e-3;
/// The manoeuvres start after the controller has run this long (the
/// feed-forward's weight ramps in over 0.5 s).
const T0: f64 = 1.0;
/// 80 km/h.
const SPEED_M_S: f64 = 80.0 / 3.6;
/// g as the scenario files' manoeuvres are written in, m/s².
const G_M_S2: f64 = 9.81;

/// A design-note manoeuvre as its scenario file (`config/scenarios/NAME.toml`)
/// writes it, moved in time to start at [`T0`].
#[derive(Debug, Clone)]
struct Manoeuvre {
    profiles: Profiles,
    /// File time minus test time, s.
    shift_s: f64,
}

impl Manoeuvre {
    fn load(name: &str) -> Self {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config/scenarios")
            .join(format!("{name}.toml"));
        let profiles = Scenario::load(&path).unwrap().manoeuvre;
        assert!(
            profiles.end_s() > profiles.start_s(),
            "{name}: no manoeuvre"
        );
        let shift_s = profiles.start_s() - T0;
        Manoeuvre { profiles, shift_s }
    }
    fn ramp_steer() -> Self {
        Self::load("ramp-steer")
    }
    fn step_steer() -> Self {
        Self::load("step-steer")
    }
    fn braking() -> Self {
        Self::load("braking")
    }
    fn double_lane_change() -> Self {
        Self::load("double-lane-change")
    }
    /// `(a_x, a_y)` at `t_s`, m/s².
    fn accel_m_s2(&self, t_s: f64) -> (f64, f64) {
        let t = t_s + self.shift_s;
        (
            self.profiles.a_x_g(t) * G_M_S2,
            self.profiles.a_y_g(t) * G_M_S2,
        )
    }
    /// The yaw rate of steady cornering at `speed_m_s`, rad/s.
    fn yaw_rate_rad_s(&self, t_s: f64, speed_m_s: f64) -> f64 {
        self.accel_m_s2(t_s).1 / speed_m_s
    }
    /// When the last profile reaches its final level, s.
    fn end_s(&self) -> f64 {
        self.profiles.end_s() - self.shift_s
    }
}

mod car_loop;
use car_loop::q;

/// What one run recorded, per step.
#[derive(Default)]
struct Trace {
    t: Vec<f64>,
    truth: Vec<FullTruth>,
    spool: Vec<[f64; 4]>,
    valve_m3: Vec<[f64; 4]>,
}

impl Trace {
    fn peak(&self, f: impl Fn(&FullTruth) -> f64) -> f64 {
        self.truth.iter().map(|t| f(t).abs()).fold(0.0, f64::max)
    }
}

/// The hpsd controller config tested: the shipped `config/hpsd.toml`, plus
/// the TOML text of `HPS_TUNE` if set (for tuning runs; unset in the suite).
fn controller_config() -> CarControlConfig {
    let mut text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../config/hpsd.toml"))
            .unwrap();
    if let Ok(extra) = std::env::var("HPS_TUNE") {
        text = format!("{text}\n{extra}\n");
    }
    let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../config"));
    hps::config::Config::from_toml_str_in(&text, "config/hpsd.toml", dir)
        .unwrap()
        .car
}

struct Drive {
    manoeuvre: Option<Manoeuvre>,
    payload: Option<(f64, f64, f64)>,
    duration_s: f64,
    /// Offset of each corner's stroke sensor, m (a calibration error).
    stroke_bias_m: [f64; 4],
    /// The plant (the controller's `[vehicle]`/`[strut]` stay the defaults).
    params: PlantParams,
}

/// What closes the loop.
enum Control {
    /// hpsd's four-corner controller.
    Car(Box<CarControlConfig>),
    /// Four independent quarter-car levelling PIDs on the four strokes (the
    /// four-legged table, for comparison).
    PerCorner(PidGains),
}

impl Drive {
    fn inputs(&self, t: f64) -> FullInputs {
        let (a_x, a_y) = self
            .manoeuvre
            .as_ref()
            .map_or((0.0, 0.0), |m| m.accel_m_s2(t));
        let (payload_n, payload_x_m) = match self.payload {
            Some((at, n, x)) if t >= at => (n, x),
            _ => (0.0, 0.0),
        };
        FullInputs {
            a_x_m_s2: a_x,
            a_y_m_s2: a_y,
            payload_n,
            payload_x_m,
            ..Default::default()
        }
    }
}

fn run_passive(d: &Drive) -> Trace {
    let p = &d.params;
    let mut car = PassiveFullCar::new(p).unwrap();
    let mut tr = Trace::default();
    let n = (d.duration_s / DT).round() as usize;
    for k in 0..n {
        let t = k as f64 * DT;
        car.step(DT, &d.inputs(t));
        tr.t.push(t + DT);
        tr.truth.push(car.truth());
    }
    tr
}

fn run_active(d: &Drive, cfg: &CarControlConfig) -> Trace {
    run_loop(d, Control::Car(Box::new(*cfg)))
}

fn run_loop(d: &Drive, control: Control) -> Trace {
    let p = &d.params;
    let mut car = FullCar::new(p).unwrap();
    let mut ctl = CarController::new(match &control {
        Control::Car(c) => **c,
        Control::PerCorner(_) => CarControlConfig::default(),
    })
    .unwrap();
    let mut corner_pids: [Pid; 4] = std::array::from_fn(|_| {
        Pid::new(match &control {
            Control::PerCorner(g) => *g,
            Control::Car(_) => PidGains::default(),
        })
    });
    let mut gates = car_loop::Gates::new();
    let mut inp = CarInputs::default();
    let mut tr = Trace::default();
    let n = (d.duration_s / DT).round() as usize;
    let mut truth = car.truth();
    for k in 0..n {
        let t = k as f64 * DT;
        // The sensors' frames of this instant.
        car_loop::sense(&mut inp, &truth, k, &d.stroke_bias_m);
        if k % 10 == 0 {
            let m = d.manoeuvre.as_ref();
            let (a_x, a_y) = m.map_or((0.0, 0.0), |m| m.accel_m_s2(t));
            inp.vehicle = Some(VehicleSample {
                rx_s: t,
                sample_s: t,
                dynamics: VehicleDynamics {
                    a_x_m_s2: q(a_x, 1e-3),
                    a_y_m_s2: q(a_y, 1e-3),
                    yaw_rate_rad_s: m.map_or(0.0, |m| m.yaw_rate_rad_s(t, SPEED_M_S)),
                    speed_m_s: SPEED_M_S,
                },
                valid: true,
            });
        }
        let requested: [f64; 4] = match &control {
            Control::Car(_) => ctl.step(t, DT, &inp).spool,
            Control::PerCorner(_) => {
                std::array::from_fn(|i| corner_pids[i].step(0.0, inp.corners[i].stroke_m, DT))
            }
        };
        let spool = gates.apply(t, k, DT, &requested);
        car.step(
            DT,
            &FullInputs {
                spool_cmd: spool,
                ..d.inputs(t)
            },
        );
        truth = car.truth();
        tr.t.push(t + DT);
        tr.truth.push(truth);
        tr.spool.push(spool);
        tr.valve_m3
            .push(std::array::from_fn(|i| car.valve_volume_m3(i)));
    }
    tr
}

/// Least-squares slope of roll (°) over a_y (g) where 0.1 ≤ a_y/g ≤ 0.5.
fn roll_gradient_deg_per_g(tr: &Trace, m: &Manoeuvre) -> f64 {
    let (mut n, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (t, tr) in tr.t.iter().zip(&tr.truth) {
        let x = m.accel_m_s2(*t).1 / G_M_S2;
        if (0.1..=0.5).contains(&x) {
            let y = tr.roll_rad.to_degrees();
            n += 1.0;
            sx += x;
            sy += y;
            sxx += x * x;
            sxy += x * y;
        }
    }
    (n * sxy - sx * sy) / (n * sxx - sx * sx)
}

#[test]
fn ramp_steer_roll_gradient_is_at_most_a_tenth_of_the_passive_cars() {
    let m = Manoeuvre::ramp_steer();
    let d = Drive {
        manoeuvre: Some(m.clone()),
        payload: None,
        stroke_bias_m: [0.0; 4],
        params: PlantParams::default(),
        duration_s: m.end_s(),
    };
    let passive = roll_gradient_deg_per_g(&run_passive(&d), &m);
    let tr = run_active(&d, &controller_config());
    let active = roll_gradient_deg_per_g(&tr, &m);
    let end = tr.truth.last().unwrap().roll_rad.to_degrees();
    eprintln!(
        "ramp steer: roll gradient active {active:.4} °/g, passive {passive:.3} °/g: {:.1} % (goal ≤ 10 %); roll at 0.6 g held {end:.4}°",
        100.0 * active.abs() / passive
    );
    assert!(passive > 3.5, "passive {passive}");
    assert!(active.abs() <= 0.10 * passive, "{active} vs {passive}");
}

#[test]
fn step_steer_peak_roll_is_at_most_30_percent_of_the_passive_cars() {
    let m = Manoeuvre::step_steer();
    let d = Drive {
        manoeuvre: Some(m.clone()),
        payload: None,
        stroke_bias_m: [0.0; 4],
        params: PlantParams::default(),
        duration_s: m.end_s() + 0.5,
    };
    let passive = run_passive(&d).peak(|t| t.roll_rad).to_degrees();
    let tr = run_active(&d, &controller_config());
    let active = tr.peak(|t| t.roll_rad).to_degrees();
    // Oil: what the load transfer needs per corner (chamber B's gas alone
    // taking the force, the upper bound; chamber A's sphere helps) against
    // what a fully open land passes in the 0.15 s rise.
    let k0 = (T0 / DT) as usize;
    let k1 = ((T0 + 0.5) / DT) as usize;
    let cfg = controller_config();
    let ctl = CarController::new(cfg).unwrap();
    let s = cfg.strut;
    let load = 1200.0 * G_M_S2 / 4.0;
    let p_b = s.p_b_static_pa(load);
    let k_v = s.q_nominal_m3_s / s.dp_nominal_pa.sqrt();
    let k_gas = s.polytropic_n * p_b * p_b / (s.acc_b_precharge_pa * s.acc_b_volume_m3);
    let df = ctl.load_transfer().strut_n(0.4 * G_M_S2, 0.0);
    let need_m3 = df[1].abs() / (s.area_b_m2 * k_gas);
    let full_in = k_v * (s.supply_pa - p_b).sqrt() * 0.15;
    let full_out = k_v * (p_b - s.reservoir_pa).sqrt() * 0.15;
    let peak_spool = tr.spool[k0..k1]
        .iter()
        .flat_map(|u| u.iter())
        .fold(0.0f64, |a, &u| a.max(u.abs()));
    eprintln!(
        "step steer: peak roll active {active:.4}°, passive {passive:.3}°: {:.1} % (goal ≤ 30 %)",
        100.0 * active / passive
    );
    eprintln!(
        "step steer: load transfer {:.0} N per strut needs ≤ {:.1} cm³ of oil in 0.15 s; a fully open land passes \
         {:.1} cm³ in (P→B) or {:.1} cm³ out (B→T) in that time; peak |spool| {peak_spool:.2}",
        df[1].abs(),
        need_m3 * 1e6,
        full_in * 1e6,
        full_out * 1e6
    );
    assert!(peak_spool < 1.0, "the valve saturated: {peak_spool}");
    assert!(passive > 1.5, "passive {passive}");
    assert!(active <= 0.30 * passive, "{active} vs {passive}");
}

#[test]
fn braking_peak_pitch_is_at_most_a_tenth_of_the_passive_cars() {
    let m = Manoeuvre::braking();
    let d = Drive {
        manoeuvre: Some(m.clone()),
        payload: None,
        stroke_bias_m: [0.0; 4],
        params: PlantParams::default(),
        duration_s: m.end_s() + 1.0,
    };
    let passive = run_passive(&d).peak(|t| t.pitch_rad).to_degrees();
    let tr = run_active(&d, &controller_config());
    let active = tr.peak(|t| t.pitch_rad).to_degrees();
    eprintln!(
        "braking: peak pitch active {active:.4}°, passive {passive:.3}°: {:.1} % (goal ≤ 10 %)",
        100.0 * active / passive
    );
    assert!(passive > 2.5, "passive {passive}");
    assert!(active <= 0.10 * passive, "{active} vs {passive}");
}

#[test]
fn double_lane_change_peak_roll_is_at_most_a_fifth_of_the_passive_cars() {
    let m = Manoeuvre::double_lane_change();
    let d = Drive {
        manoeuvre: Some(m.clone()),
        payload: None,
        stroke_bias_m: [0.0; 4],
        params: PlantParams::default(),
        duration_s: m.end_s() + 1.0,
    };
    let passive = run_passive(&d).peak(|t| t.roll_rad).to_degrees();
    let tr = run_active(&d, &controller_config());
    let active = tr.peak(|t| t.roll_rad).to_degrees();
    eprintln!(
        "double lane change: peak roll active {active:.4}°, passive {passive:.3}°: {:.1} % (goal ≤ 20 %)",
        100.0 * active / passive
    );
    assert!(passive > 1.5, "passive {passive}");
    assert!(active <= 0.20 * passive, "{active} vs {passive}");
}

/// The payload figures of one run.
struct PayloadFigures {
    /// From the payload step to the last instant any corner was > 2 mm off, s.
    settle_s: f64,
    /// Largest |stroke| of each corner, m.
    peak_m: [f64; 4],
    /// Largest |stroke| of any corner at the end, m.
    final_m: f64,
    /// Largest |s_FL − s_FR − s_RL + s_RR| over the run (true strokes), m.
    warp_peak_m: f64,
    /// Valve effort ∫|u| dt per corner from the step, s.
    effort_s: [f64; 4],
    /// The diagonal part of the commands, ∫|u_FL − u_FR − u_RL + u_RR|/4 dt,
    /// what corners fighting each other spend, s.
    diagonal_s: f64,
    /// Change of the diagonal tyre load `F_FL − F_FR − F_RL + F_RR` from the
    /// start to the end, N.
    tyre_warp_n: f64,
}

fn payload_figures(tr: &Trace, t_on: f64) -> PayloadFigures {
    let stroke = |t: &FullTruth, i: usize| t.corner[i].stroke_m;
    let warp = |t: &FullTruth| stroke(t, 0) - stroke(t, 1) - stroke(t, 2) + stroke(t, 3);
    let last_out =
        tr.t.iter()
            .zip(&tr.truth)
            .filter(|(_, t)| (0..4).any(|i| stroke(t, i).abs() > 2e-3))
            .map(|(t, _)| *t)
            .fold(t_on, f64::max);
    let end = tr.truth.last().unwrap();
    let k_on = (t_on / DT) as usize;
    let tyre_diag = |t: &FullTruth| {
        t.corner[0].tyre_force_n - t.corner[1].tyre_force_n - t.corner[2].tyre_force_n
            + t.corner[3].tyre_force_n
    };
    PayloadFigures {
        settle_s: last_out - t_on,
        peak_m: std::array::from_fn(|i| tr.peak(|t| stroke(t, i))),
        final_m: (0..4).map(|i| stroke(end, i).abs()).fold(0.0, f64::max),
        warp_peak_m: tr.peak(warp),
        effort_s: std::array::from_fn(|i| tr.spool[k_on..].iter().map(|u| u[i].abs() * DT).sum()),
        diagonal_s: tr.spool[k_on..]
            .iter()
            .map(|u| (u[0] - u[1] - u[2] + u[3]).abs() / 4.0 * DT)
            .sum(),
        tyre_warp_n: tyre_diag(end) - tyre_diag(&tr.truth[0]),
    }
}

fn print_payload(what: &str, f: &PayloadFigures) {
    eprintln!(
        "payload, {what}: peak |s| FL {:.1} FR {:.1} RL {:.1} RR {:.1} mm; all corners within 2 mm after {:.2} s (goal ≤ 10 s), \
         final |s| max {:.3} mm; peak |warp| {:.3} mm (goal ≤ 1 mm); valve effort ∫|u|dt FL {:.3} FR {:.3} RL {:.3} RR {:.3} s, \
         diagonal share {:.4} s; diagonal tyre load change {:.1} N",
        f.peak_m[0] * 1e3,
        f.peak_m[1] * 1e3,
        f.peak_m[2] * 1e3,
        f.peak_m[3] * 1e3,
        f.settle_s,
        f.final_m * 1e3,
        f.warp_peak_m * 1e3,
        f.effort_s[0],
        f.effort_s[1],
        f.effort_s[2],
        f.effort_s[3],
        f.diagonal_s,
        f.tyre_warp_n,
    );
}

#[test]
fn a_boot_payload_is_levelled_on_every_corner_without_warp_or_fighting() {
    let p = PlantParams::default();
    let (t_on, mass) = (T0, 150.0);
    let x = -p.fullcar.b_m - 0.3;
    let mut d = Drive {
        manoeuvre: None,
        payload: Some((t_on, mass * G_M_S2, x)),
        duration_s: t_on + 12.0,
        stroke_bias_m: [0.0; 4],
        params: PlantParams::default(),
    };
    let passive = run_passive(&d);
    let pt = passive.truth.last().unwrap();
    eprintln!(
        "payload {mass} kg at x = {x:.2} m: passive sag FL {:.1} RL {:.1} mm",
        pt.corner[0].stroke_m * 1e3,
        pt.corner[2].stroke_m * 1e3
    );
    assert!(
        pt.corner[2].stroke_m < -0.03,
        "the passive car sags: {pt:?}"
    );
    let cfg = controller_config();
    let exact = payload_figures(&run_active(&d, &cfg), t_on);
    print_payload("modal, exact sensors", &exact);
    // A four-legged table only fights when the legs disagree: the front-left
    // stroke sensor reads 1 mm high (a calibration error).
    d.stroke_bias_m = [1e-3, 0.0, 0.0, 0.0];
    let biased = payload_figures(&run_active(&d, &cfg), t_on);
    print_payload("modal, FL sensor +1 mm", &biased);
    let table = payload_figures(&run_loop(&d, Control::PerCorner(cfg.heave)), t_on);
    print_payload("four corner PIDs, FL sensor +1 mm", &table);
    for f in [&exact, &biased] {
        assert!(f.settle_s <= 10.0, "settled after {} s", f.settle_s);
        assert!(f.warp_peak_m <= 1e-3, "warp {} m", f.warp_peak_m);
        let total: f64 = f.effort_s.iter().sum();
        assert!(
            f.diagonal_s <= 0.05 * total,
            "fighting: diagonal {} of {total}",
            f.diagonal_s
        );
        assert!(
            f.tyre_warp_n.abs() <= 50.0,
            "diagonal tyre load {} N",
            f.tyre_warp_n
        );
    }
    // Left and right alike with exact sensors (the payload is on the centre line).
    for (l, r) in [(0, 1), (2, 3)] {
        let e = exact.effort_s;
        assert!((e[l] - e[r]).abs() <= 0.02 * e[l].max(e[r]), "{e:?}");
    }
    // The four independent loops wind the diagonal up; the modal ones do not.
    assert!(
        table.tyre_warp_n.abs() >= 4.0 * biased.tyre_warp_n.abs().max(10.0),
        "per-corner {} N vs modal {} N",
        table.tyre_warp_n,
        biased.tyre_warp_n
    );
}

#[test]
fn the_goals_hold_on_a_heavier_car_with_softer_spheres_than_the_controller_knows() {
    // Robustness: the plant's body 10 % heavier and its spheres precharged
    // 10 % lower than the controller's [vehicle] and [strut] say.
    let mut params = PlantParams::default();
    params.fullcar.m_s_kg *= 1.1;
    params.accumulator_b.precharge_pa *= 0.9;
    params.accumulator_a.precharge_pa *= 0.9;
    let cfg = controller_config();
    for (name, m, goal, roll) in [
        ("step steer", Manoeuvre::step_steer(), 0.30, true),
        ("braking", Manoeuvre::braking(), 0.10, false),
        (
            "double lane change",
            Manoeuvre::double_lane_change(),
            0.20,
            true,
        ),
    ] {
        let d = Drive {
            manoeuvre: Some(m.clone()),
            payload: None,
            duration_s: m.end_s() + 0.5,
            stroke_bias_m: [0.0; 4],
            params,
        };
        let angle = |t: &FullTruth| if roll { t.roll_rad } else { t.pitch_rad };
        let passive = run_passive(&d).peak(angle).to_degrees();
        let active = run_active(&d, &cfg).peak(angle).to_degrees();
        eprintln!(
            "mismatched plant, {name}: peak {} active {active:.4}°, passive {passive:.3}°: {:.1} % (goal ≤ {:.0} %)",
            if roll { "roll" } else { "pitch" },
            100.0 * active / passive,
            100.0 * goal
        );
        assert!(active <= goal * passive, "{name}: {active} vs {passive}");
    }
}

/// The whole hpsd four-corner core on the bus's frames: the plant's truth
/// encoded as `FdSensors` (1 kHz) and `VehicleDynamics` (100 Hz) frames,
/// `CarCore` receiving them and sending one `ValveCommands` frame a cycle,
/// decoded into the plant's spool commands. A step steer with the
/// rear-right corner's sensors invalid for 100 ms in the middle of the hold:
/// all four valves neutral within the sensor timeout, the status naming the
/// corner, all four driven again once it is back, and the roll at the end
/// of the hold back to the frame-free controller's.
#[test]
fn car_core_on_fd_frames_levels_the_step_steer_and_drops_all_valves_for_one_bad_corner() {
    use hps::control::car::CarCore;
    use hps::control::CoreConfig;
    use hps::protocol::{
        self, AliveCounter, CornerFaults, CornerSample, Message, SensorGroup, ValveMode,
        VehicleDynamics as WireDynamics,
    };
    let m = Manoeuvre::step_steer();
    let p = PlantParams::default();
    let mut car = FullCar::new(&p).unwrap();
    let mut core = CarCore::new(CoreConfig::default(), controller_config()).unwrap();
    let (mut tx_s, mut tx_v) = (AliveCounter::default(), AliveCounter::default());
    let (bad_from, bad_to) = (T0 + 1.0, T0 + 1.1);
    let mut truth = car.truth();
    let mut neutral_at = None;
    let mut named = false;
    let mut active_again = None;
    let mut peak_roll: f64 = 0.0;
    let mut dropout_roll: f64 = 0.0;
    let n = ((m.end_s() + 0.5) / DT) as usize;
    for k in 0..n {
        let t = k as f64 * DT;
        let rr_bad = (bad_from..bad_to).contains(&t);
        let samples: [CornerSample; 4] = std::array::from_fn(|i| {
            let c = &truth.corner[i];
            let valid = !(rr_bad && i == 3);
            CornerSample {
                stroke_m: c.stroke_m,
                body_accel_m_s2: c.a_s_m_s2,
                wheel_accel_m_s2: c.a_u_m_s2,
                p_a_pa: c.p_a_pa,
                p_b_pa: c.p_b_pa,
                stroke_valid: valid,
                body_accel_valid: valid,
                wheel_accel_valid: valid,
                pressures_valid: true,
            }
        });
        let f = protocol::encode(&Message::FdSensors(SensorGroup::all(samples)), tx_s.next());
        core.on_frame(t, &f);
        if k % 10 == 0 {
            let (a_x, a_y) = m.accel_m_s2(t);
            let v = WireDynamics {
                a_x_m_s2: a_x,
                a_y_m_s2: a_y,
                yaw_rate_rad_s: m.yaw_rate_rad_s(t, SPEED_M_S),
                speed_m_s: SPEED_M_S,
                a_x_valid: true,
                a_y_valid: true,
                yaw_rate_valid: true,
                speed_valid: true,
            };
            core.on_frame(
                t,
                &protocol::encode(&Message::VehicleDynamics(v), tx_v.next()),
            );
        }
        let tick = core.tick(t + 2e-4);
        let cmds = match protocol::decode(&tick.valve_frame).unwrap().msg {
            Message::ValveCommands(c) => c,
            m => panic!("{m:?}"),
        };
        let all_neutral = cmds.iter().all(|c| c.mode == ValveMode::Neutral);
        if t >= bad_from && t < bad_to && all_neutral && neutral_at.is_none() {
            neutral_at = Some(t + 2e-4);
            let s = tick.status_frame.expect("a status frame on the fail-safe");
            if let Message::FullCarStatus(s) = protocol::decode(&s).unwrap().msg {
                named = s.corner_faults[3].contains(CornerFaults::SENSOR_INVALID)
                    && (0..3).all(|i| s.corner_faults[i] == CornerFaults::default());
            }
        }
        if t >= bad_to && active_again.is_none() && cmds.iter().all(|c| c.mode == ValveMode::Active)
        {
            active_again = Some(t);
        }
        if t >= T0 && !(bad_from - 0.5..bad_to + 1.5).contains(&t) {
            peak_roll = peak_roll.max(truth.roll_rad.abs());
        } else if t >= bad_from {
            dropout_roll = dropout_roll.max(truth.roll_rad.abs());
        }
        car.step(
            DT,
            &FullInputs {
                spool_cmd: std::array::from_fn(|i| cmds[i].spool),
                ..Drive {
                    manoeuvre: Some(m.clone()),
                    payload: None,
                    duration_s: 0.0,
                    stroke_bias_m: [0.0; 4],
                    params: p,
                }
                .inputs(t)
            },
        );
        truth = car.truth();
    }
    let neutral_at = neutral_at.expect("all four neutral while RR is bad");
    // RR's last valid frame came one period before the dropout.
    let latency = neutral_at - (bad_from - DT);
    let passive = run_passive(&Drive {
        manoeuvre: Some(m.clone()),
        payload: None,
        duration_s: m.end_s() + 0.5,
        stroke_bias_m: [0.0; 4],
        params: p,
    })
    .peak(|t| t.roll_rad);
    let back = active_again.expect("driven again") - bad_to;
    let end_roll = truth.roll_rad.to_degrees();
    eprintln!(
        "CarCore on FD frames, step steer: peak roll outside the dropout {:.4}°; RR invalid at {bad_from} s: \
         all four neutral after {:.1} ms (timeout 20 ms), status names RR only: {named}; all four Active \
         {:.1} ms after RR is back; peak roll over the dropout and the 1.4 s after it {:.4}°; \
         roll at the end of the hold {end_roll:.4}°",
        peak_roll.to_degrees(),
        latency * 1e3,
        back * 1e3,
        dropout_roll.to_degrees()
    );
    assert!(latency <= 0.020, "neutral after {latency} s");
    assert!(named, "the status must name the rear-right corner alone");
    assert!(
        back <= 0.005,
        "driven again {back} s after the corner is back"
    );
    assert!(peak_roll <= 0.30 * passive, "{peak_roll} vs {passive}");
    assert!(end_roll.abs() <= 0.05, "roll at the end {end_roll}°");
}
