//! hpsd's configuration: raw TOML (serde, unknown keys rejected) → validated
//! [`Config`].
//!
//! Two stages, so that every error names the file, the key and what is
//! allowed: [`RawConfig`] mirrors the file one to one, [`Config::from_toml_str`]
//! parses it and checks every value against its range. A [`ConfigError`]
//! prints as one line, suitable for a terminal or the journal.
use crate::control::carctl::{
    CarControlConfig, CarStrategy, ModalLowpass, ModalSkyhook, WarpParams,
};
use crate::control::feedforward::{BodyParams, FeedForwardParams, StrutModel};
use crate::control::lqg::LqgGains;
use crate::control::modal::CarGeometry;
use crate::control::pid::PidGains;
use crate::control::strategy::{SkyhookParams, Strategy};
use crate::control::supervisor::SupervisorConfig;
use crate::control::CoreConfig;
use crate::protocol::budget::{Budget, BudgetInput, FdBudget, FdBudgetInput, FdRates};
use crate::protocol::Corner;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A configuration error. Its `Display` is one line naming file and key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read config: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why (shown in the message, not chained, to keep it one line).
        error: std::io::Error,
    },
    /// Not valid TOML, an unknown key, or a value of the wrong type.
    #[error("{origin}:{line}:{column}: {message}")]
    Parse {
        /// The file (or other origin) of the text.
        origin: String,
        /// 1-based line of the offending text.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong, naming the key.
        message: String,
    },
    /// A value outside its allowed range.
    #[error("{origin}: {key} = {value} is not allowed: {allowed}")]
    Invalid {
        /// The file (or other origin).
        origin: String,
        /// Dotted key, e.g. `cycle.rate_hz`.
        key: String,
        /// The value found.
        value: String,
        /// What is allowed.
        allowed: String,
    },
}

/// The CAN FD data-phase bitrate when `can.fd` is set and
/// `can.data_bitrate_bps` is not, bit/s: the full car's default (see
/// `protocol::budget`).
pub const DEFAULT_DATA_BITRATE_BPS: u32 = 5_000_000;

/// `[can]`: the bus.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawCan {
    /// SocketCAN interface name (`vcan0`, `can0`).
    pub interface: String,
    /// Nominal bitrate of the bus, bit/s (for the bus budget); with `fd`
    /// the arbitration-phase bitrate.
    pub bitrate_bps: u32,
    /// The full car's bus: CAN FD frames (the FD messages, four corners) on
    /// an FD-capable socket; `false` is the one-corner classic setup.
    pub fd: bool,
    /// CAN FD data-phase bitrate, bit/s (for the bus budget; only with
    /// `fd = true`, default 5 Mbit/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub data_bitrate_bps: Option<u32>,
    /// Corner served: 0 front-left, 1 front-right, 2 rear-left, 3 rear-right.
    pub corner: u8,
    /// The corners one hpsd serves in one cycle: `[]` (the default) is the
    /// one corner of `corner` (the classic one-corner [`crate::control::Core`]);
    /// `[0, 1, 2, 3]` is the whole car ([`crate::control::car::CarCore`], on CAN FD).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub corners: Vec<u8>,
    /// Worst-case bus load above which `--check-config` warns, fraction of
    /// `bitrate_bps`, (0, 1].
    pub bus_load_warn: f64,
}

impl Default for RawCan {
    fn default() -> Self {
        Self {
            interface: "vcan0".into(),
            bitrate_bps: 500_000,
            fd: false,
            data_bitrate_bps: None,
            corner: 0,
            corners: Vec::new(),
            bus_load_warn: 0.6,
        }
    }
}

/// `[cycle]`: the real-time loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawCycle {
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Deadlines that passed during an overrun and are still served at once
    /// (0: skip them all). Beyond this many, deadlines are skipped.
    pub max_catch_up: u32,
    /// What starts a cycle: `"deadline"` (the default: a fixed rate on
    /// absolute deadlines) or `"sensor"` (the sensor frame that completes a
    /// sample, with a deadline as the timeout; see [`crate::rt::cycle`]).
    pub trigger: String,
    /// SCHED_FIFO priority of the cycle thread, 1..=99; 0 = normal scheduling.
    pub sched_fifo_priority: u8,
    /// CPUs the cycle thread is pinned to (empty: any).
    pub cpu_affinity: Vec<u16>,
    /// Lock all memory (mlockall) so the cycle never page-faults.
    pub lock_memory: bool,
}

impl Default for RawCycle {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            max_catch_up: 4,
            trigger: "deadline".into(),
            sched_fifo_priority: 0,
            cpu_affinity: Vec::new(),
            lock_memory: false,
        }
    }
}

/// What starts a cycle of hpsd (`cycle.trigger`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Trigger {
    /// A fixed rate on absolute deadlines (the default).
    #[default]
    Deadline,
    /// The sensor frame that completes a sample, with a deadline one and a
    /// half periods after the last sample as the timeout.
    Sensor,
}

/// `[control]`: what the loop regulates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawControl {
    /// Stroke (ride-height) setpoint, m, extension positive.
    pub setpoint_m: f64,
    /// Control strategy: `levelling` (the paper's PID on the stroke) or
    /// `skyhook` (comfort: skyhook on the estimated body velocity, levelling
    /// on the low-passed stroke).
    pub strategy: String,
    /// PID gains on the stroke.
    pub pid: PidGains,
    /// Skyhook tuning (used by `strategy = "skyhook"`).
    pub skyhook: SkyhookParams,
    /// LQG design (used by `strategy = "lqg"`).
    pub lqg: RawLqg,
}

impl Default for RawControl {
    fn default() -> Self {
        Self {
            setpoint_m: 0.0,
            strategy: "levelling".into(),
            pid: PidGains::default(),
            skyhook: SkyhookParams::default(),
            lqg: RawLqg::default(),
        }
    }
}

/// `[control.lqg]`: where the LQG design is.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawLqg {
    /// The gains file written by `hps-tune design` (relative paths are
    /// relative to the config file's directory). Reloaded with the config on
    /// SIGHUP.
    pub gains_file: String,
}

/// `[supervisor]`: the fail-safe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawSupervisor {
    /// Longest sensor-data age at which the valve may still be driven, s.
    pub sensor_timeout_s: f64,
    /// Wake-up lateness of the cycle the timeout allows for, s.
    pub wake_margin_s: f64,
    /// Consecutive valid sensor frames needed to leave the fail-safe.
    pub resume_valid_frames: u32,
    /// Largest spool command magnitude, (0, 1].
    pub spool_limit: f64,
    /// Age beyond which strut pressures are reported missing, s.
    pub pressure_timeout_s: f64,
    /// Largest alive-counter step accepted as "no frame lost", 1..=14.
    pub max_counter_jump: u8,
    /// Largest rate of change of an active spool command, 1/s (0 = none).
    pub spool_rate_limit_per_s: f64,
    /// Plausibility: largest stroke magnitude a sensor may report, m.
    pub stroke_limit_m: f64,
    /// Plausibility: largest stroke rate between two sensor frames, m/s.
    pub max_stroke_rate_m_s: f64,
    /// A latched fault clears after its condition has been absent this long, s.
    pub fault_clear_s: f64,
    /// Start-up grace from the first cycle, s: until then missing sensor and
    /// pressure frames are no fault and the state stays `Init`.
    pub startup_grace_s: f64,
}

impl Default for RawSupervisor {
    fn default() -> Self {
        let s = SupervisorConfig::default();
        let c = CoreConfig::default();
        Self {
            sensor_timeout_s: s.sensor_timeout_s,
            wake_margin_s: s.wake_margin_s,
            resume_valid_frames: s.resume_valid_frames,
            spool_limit: s.spool_limit,
            pressure_timeout_s: c.pressure_timeout_s,
            max_counter_jump: c.max_counter_jump,
            spool_rate_limit_per_s: s.spool_rate_limit_per_s,
            stroke_limit_m: c.stroke_limit_m,
            max_stroke_rate_m_s: c.max_stroke_rate_m_s,
            fault_clear_s: c.fault_clear_s,
            startup_grace_s: s.startup_grace_s,
        }
    }
}

/// `[ride_request]`: the optional ride-height request from the vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawRideRequest {
    /// Age beyond which the request is ignored, s.
    pub timeout_s: f64,
    /// Largest accepted offset, m.
    pub offset_limit_m: f64,
}

impl Default for RawRideRequest {
    fn default() -> Self {
        let c = CoreConfig::default();
        Self {
            timeout_s: c.ride_request_timeout_s,
            offset_limit_m: c.ride_offset_limit_m,
        }
    }
}

/// `[status]`: the status frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawStatus {
    /// Status frame rate, Hz.
    pub rate_hz: f64,
}

impl Default for RawStatus {
    fn default() -> Self {
        Self { rate_hz: 10.0 }
    }
}

/// `[vehicle]`: the car the four-corner controller levels (its geometry,
/// body and tyres; the plant's `[fullcar]` and `[tyre]` values).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawVehicle {
    /// Centre of gravity behind the front axle, m.
    pub a_m: f64,
    /// Centre of gravity ahead of the rear axle, m.
    pub b_m: f64,
    /// Front track, m.
    pub track_front_m: f64,
    /// Rear track, m.
    pub track_rear_m: f64,
    /// Sprung mass, kg.
    pub m_s_kg: f64,
    /// Centre-of-gravity height, m.
    pub h_cg_m: f64,
    /// Roll-centre height, m.
    pub h_rc_m: f64,
    /// Pitch-centre height, m.
    pub h_pc_m: f64,
    /// Vertical tyre rate, N/m.
    pub k_tyre_n_m: f64,
    /// Front anti-roll bar rate at the wheel, N/m.
    pub k_bar_front_n_m: f64,
    /// Rear anti-roll bar rate at the wheel, N/m.
    pub k_bar_rear_n_m: f64,
    /// Gravity, m/s².
    pub g_m_s2: f64,
}

impl Default for RawVehicle {
    fn default() -> Self {
        let g = CarGeometry::default();
        let b = BodyParams::default();
        Self {
            a_m: g.a_m,
            b_m: g.b_m,
            track_front_m: g.track_front_m,
            track_rear_m: g.track_rear_m,
            m_s_kg: b.m_s_kg,
            h_cg_m: b.h_cg_m,
            h_rc_m: b.h_rc_m,
            h_pc_m: b.h_pc_m,
            k_tyre_n_m: b.k_tyre_n_m,
            k_bar_front_n_m: b.k_bar_front_n_m,
            k_bar_rear_n_m: b.k_bar_rear_n_m,
            g_m_s2: b.g_m_s2,
        }
    }
}

/// `[car]`: the four-corner controller (modal levelling, warp, feed-forward).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawCar {
    /// `levelling` (modal levelling) or `skyhook` (skyhook per mode).
    pub strategy: String,
    /// Scale on the derived rate feed-forward (1 = the law as derived).
    pub ff_rate_gain: f64,
    /// Heave levelling PID, spool per m.
    pub heave: PidGains,
    /// Roll levelling PID, spool per corner metre.
    pub roll: PidGains,
    /// Pitch levelling PID, spool per corner metre.
    pub pitch: PidGains,
    /// Low-pass on the modal strokes of `levelling`, s per mode.
    pub level_lowpass: ModalLowpass,
    /// The warp loop.
    pub warp: WarpParams,
    /// The vehicle-dynamics input of the feed-forward.
    pub feedforward: FeedForwardParams,
    /// Skyhook per mode (used by `strategy = "skyhook"`).
    pub skyhook: ModalSkyhook,
}

impl Default for RawCar {
    fn default() -> Self {
        let c = CarControlConfig::default();
        let (strategy, skyhook) = match c.strategy {
            CarStrategy::Levelling => ("levelling", ModalSkyhook::default()),
            CarStrategy::Skyhook(s) => ("skyhook", s),
            CarStrategy::Lqg => ("lqg", ModalSkyhook::default()),
        };
        Self {
            strategy: strategy.into(),
            ff_rate_gain: c.ff_rate_gain,
            heave: c.heave,
            roll: c.roll,
            pitch: c.pitch,
            level_lowpass: c.level_lowpass,
            warp: c.warp,
            feedforward: c.feedforward,
            skyhook,
        }
    }
}

/// `[log]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawLog {
    /// `error`, `warn`, `info`, `debug` or `trace` (RUST_LOG overrides).
    pub level: String,
}

impl Default for RawLog {
    fn default() -> Self {
        Self {
            level: "info".into(),
        }
    }
}

/// The file as written. Every section and key is optional (defaults apply);
/// unknown ones are errors.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawConfig {
    /// `[can]`
    pub can: RawCan,
    /// `[cycle]`
    pub cycle: RawCycle,
    /// `[control]`
    pub control: RawControl,
    /// `[supervisor]`
    pub supervisor: RawSupervisor,
    /// `[ride_request]`
    pub ride_request: RawRideRequest,
    /// `[status]`
    pub status: RawStatus,
    /// `[vehicle]`
    pub vehicle: RawVehicle,
    /// `[strut]`
    pub strut: StrutModel,
    /// `[car]`
    pub car: RawCar,
    /// `[log]`
    pub log: RawLog,
}

/// The validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// SocketCAN interface.
    pub interface: String,
    /// Bus bitrate, bit/s (with CAN FD: of the arbitration phase).
    pub bitrate_bps: u32,
    /// CAN FD data-phase bitrate, bit/s: `Some` exactly when `can.fd` is
    /// set (the full car on CAN FD).
    pub data_bitrate_bps: Option<u32>,
    /// Worst-case bus load above which to warn, fraction of the bitrate.
    pub bus_load_warn: f64,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Passed deadlines served at once after an overrun.
    pub max_catch_up: u64,
    /// What starts a cycle (`cycle.trigger`).
    pub trigger: Trigger,
    /// Real-time settings of the cycle thread.
    pub realtime: crate::rt::realtime::RtSettings,
    /// Everything the controller core needs.
    pub core: CoreConfig,
    /// Everything the four-corner controller needs.
    pub car: CarControlConfig,
    /// `[can] corners = [0, 1, 2, 3]`: one cycle for the whole car
    /// ([`crate::control::car::CarCore`]); `false`: the one-corner `Core`.
    pub four_corners: bool,
    /// Log level.
    pub log_level: String,
    /// The LQG design of `control.lqg.gains_file`, loaded and checked
    /// (always `Some` when a strategy runs it; `Some` too when the file is
    /// named and readable, for the simulator's `hydro-lqg`).
    pub lqg: Option<Arc<LqgGains>>,
    /// Why a named gains file no strategy runs was not loaded (the error it
    /// would have been), for the tools that would use it.
    pub lqg_unloaded: Option<String>,
    /// The raw form it came from (printed by `--check-config`).
    pub raw: RawConfig,
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, column)
}

/// The `[table]` header in force at `offset`, for naming keys in errors.
fn table_at(text: &str, offset: usize) -> Option<String> {
    text[..offset.min(text.len())]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('[') && l.ends_with(']'))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string())
}

fn check(origin: &str, key: &str, value: f64, ok: bool, allowed: &str) -> Result<(), ConfigError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            origin: origin.to_string(),
            key: key.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        })
    }
}

/// Read and check the gains file `file` (relative to `base`) for the control
/// period `period_s`.
fn read_lqg(o: &str, base: &Path, file: &str, period_s: f64) -> Result<LqgGains, ConfigError> {
    let invalid = |allowed: String| ConfigError::Invalid {
        origin: o.into(),
        key: "control.lqg.gains_file".into(),
        value: format!("{file:?}"),
        allowed,
    };
    let g = LqgGains::load(&base.join(file))
        .map_err(|e| invalid(format!("a valid gains file ({e})")))?;
    if (g.dt_s - period_s).abs() > 1e-9 * period_s {
        return Err(invalid(format!(
            "a design for the control period {period_s} s (cycle.rate_hz); this one is for {} s",
            g.dt_s
        )));
    }
    Ok(g)
}

/// The range checks of a skyhook table at `prefix` (e.g. `control.skyhook`).
fn check_skyhook(o: &str, prefix: &str, k: &SkyhookParams) -> Result<(), ConfigError> {
    check(
        o,
        &format!("{prefix}.velocity_gain_s_m"),
        k.velocity_gain_s_m,
        (0.0..=100.0).contains(&k.velocity_gain_s_m),
        "0 to 100 s/m",
    )?;
    check(
        o,
        &format!("{prefix}.accel_gain_s2_m"),
        k.accel_gain_s2_m,
        (0.0..=10.0).contains(&k.accel_gain_s2_m),
        "0 to 10 s²/m",
    )?;
    check(
        o,
        &format!("{prefix}.velocity_highpass_s"),
        k.velocity_highpass_s,
        k.velocity_highpass_s >= 0.05 && k.velocity_highpass_s <= 100.0,
        "0.05 to 100 s",
    )?;
    check(
        o,
        &format!("{prefix}.accel_lowpass_s"),
        k.accel_lowpass_s,
        (0.0..=1.0).contains(&k.accel_lowpass_s),
        "0 to 1 s",
    )?;
    check(
        o,
        &format!("{prefix}.stroke_lowpass_s"),
        k.stroke_lowpass_s,
        (0.0..=100.0).contains(&k.stroke_lowpass_s),
        "0 to 100 s",
    )?;
    Ok(())
}

/// The range checks of a PID table at `prefix` (e.g. `control.pid`).
fn check_pid(o: &str, prefix: &str, p: &PidGains) -> Result<(), ConfigError> {
    check(
        o,
        &format!("{prefix}.kp"),
        p.kp,
        (0.0..=1e4).contains(&p.kp),
        "0 to 10000 per m",
    )?;
    check(
        o,
        &format!("{prefix}.ki"),
        p.ki,
        (0.0..=1e4).contains(&p.ki),
        "0 to 10000 per m·s",
    )?;
    check(
        o,
        &format!("{prefix}.kd"),
        p.kd,
        (0.0..=1e3).contains(&p.kd),
        "0 to 1000 s/m",
    )?;
    check(
        o,
        &format!("{prefix}.derivative_filter_s"),
        p.derivative_filter_s,
        (0.0..=1.0).contains(&p.derivative_filter_s),
        "0 to 1 s",
    )?;
    check(
        o,
        &format!("{prefix}.output_limit"),
        p.output_limit,
        p.output_limit > 0.0 && p.output_limit <= 1.0,
        "greater than 0, at most 1 (full spool)",
    )?;
    check(
        o,
        &format!("{prefix}.integrator_limit"),
        p.integrator_limit,
        (0.0..=1.0).contains(&p.integrator_limit),
        "0 to 1 (spool fraction)",
    )?;
    check(
        o,
        &format!("{prefix}.deadband_m"),
        p.deadband_m,
        (0.0..=0.01).contains(&p.deadband_m),
        "0 to 0.01 m",
    )?;
    check(
        o,
        &format!("{prefix}.max_error_m"),
        p.max_error_m,
        (0.0..=0.5).contains(&p.max_error_m),
        "0 (no limit) to 0.5 m",
    )?;
    check(
        o,
        &format!("{prefix}.max_error_i_m"),
        p.max_error_i_m,
        (0.0..=0.5).contains(&p.max_error_i_m),
        "0 (no limit) to 0.5 m",
    )?;
    check(
        o,
        &format!("{prefix}.max_error_d_m_s"),
        p.max_error_d_m_s,
        (0.0..=100.0).contains(&p.max_error_d_m_s),
        "0 (no limit) to 100 m/s",
    )?;
    check(
        o,
        &format!("{prefix}.ff0"),
        p.ff0,
        p.ff0.abs() <= 1e4,
        "-10000 to 10000 per m",
    )?;
    check(
        o,
        &format!("{prefix}.ff1"),
        p.ff1,
        p.ff1.abs() <= 1e3,
        "-1000 to 1000 s/m",
    )?;
    check(
        o,
        &format!("{prefix}.bias"),
        p.bias,
        p.bias.abs() <= 1.0,
        "-1 to 1 (spool fraction)",
    )?;
    Ok(())
}

fn range(
    o: &str,
    key: &str,
    v: f64,
    lo: f64,
    hi: f64,
    lo_open: bool,
    unit: &str,
) -> Result<(), ConfigError> {
    let ok = if lo_open { v > lo } else { v >= lo } && v <= hi;
    let allowed = if lo_open {
        format!("greater than {lo}, at most {hi} {unit}")
    } else {
        format!("{lo} to {hi} {unit}")
    };
    check(o, key, v, ok, allowed.trim_end())
}

/// `[vehicle]`, `[strut]` and `[car]` into the four-corner controller's
/// configuration.
fn validate_car(
    raw: &RawConfig,
    o: &str,
    setpoint_m: f64,
) -> Result<CarControlConfig, ConfigError> {
    let v = &raw.vehicle;
    for (k, x, lo, hi) in [
        ("vehicle.a_m", v.a_m, 0.1, 5.0),
        ("vehicle.b_m", v.b_m, 0.1, 5.0),
        ("vehicle.track_front_m", v.track_front_m, 0.5, 3.0),
        ("vehicle.track_rear_m", v.track_rear_m, 0.5, 3.0),
        ("vehicle.m_s_kg", v.m_s_kg, 50.0, 20_000.0),
        ("vehicle.h_cg_m", v.h_cg_m, 0.05, 3.0),
        ("vehicle.k_tyre_n_m", v.k_tyre_n_m, 1e4, 1e7),
        ("vehicle.g_m_s2", v.g_m_s2, 9.0, 10.5),
    ] {
        let unit = match k {
            "vehicle.m_s_kg" => "kg",
            "vehicle.k_tyre_n_m" => "N/m",
            "vehicle.g_m_s2" => "m/s²",
            _ => "m",
        };
        range(o, k, x, lo, hi, false, unit)?;
    }
    range(
        o,
        "vehicle.h_rc_m",
        v.h_rc_m,
        0.0,
        v.h_cg_m,
        false,
        "m (below the centre of gravity)",
    )?;
    range(
        o,
        "vehicle.h_pc_m",
        v.h_pc_m,
        0.0,
        v.h_cg_m,
        false,
        "m (below the centre of gravity)",
    )?;
    range(
        o,
        "vehicle.k_bar_front_n_m",
        v.k_bar_front_n_m,
        0.0,
        1e6,
        false,
        "N/m",
    )?;
    range(
        o,
        "vehicle.k_bar_rear_n_m",
        v.k_bar_rear_n_m,
        0.0,
        1e6,
        false,
        "N/m",
    )?;
    let st = &raw.strut;
    range(o, "strut.area_b_m2", st.area_b_m2, 0.0, 0.05, true, "m²")?;
    range(
        o,
        "strut.area_a_m2",
        st.area_a_m2,
        0.0,
        st.area_b_m2,
        true,
        "m² (at most strut.area_b_m2)",
    )?;
    range(
        o,
        "strut.acc_b_volume_m3",
        st.acc_b_volume_m3,
        0.0,
        0.01,
        true,
        "m³",
    )?;
    range(
        o,
        "strut.acc_a_volume_m3",
        st.acc_a_volume_m3,
        0.0,
        0.01,
        true,
        "m³",
    )?;
    range(
        o,
        "strut.acc_b_precharge_pa",
        st.acc_b_precharge_pa,
        1e5,
        5e7,
        false,
        "Pa",
    )?;
    range(
        o,
        "strut.acc_a_precharge_pa",
        st.acc_a_precharge_pa,
        1e5,
        5e7,
        false,
        "Pa",
    )?;
    range(
        o,
        "strut.polytropic_n",
        st.polytropic_n,
        1.0,
        1.67,
        false,
        "",
    )?;
    range(
        o,
        "strut.p_a_static_pa",
        st.p_a_static_pa,
        st.acc_a_precharge_pa,
        5e7,
        true,
        "Pa (above strut.acc_a_precharge_pa)",
    )?;
    range(
        o,
        "strut.reservoir_pa",
        st.reservoir_pa,
        0.0,
        1e6,
        false,
        "Pa",
    )?;
    range(
        o,
        "strut.supply_pa",
        st.supply_pa,
        st.reservoir_pa,
        7e7,
        true,
        "Pa (above strut.reservoir_pa)",
    )?;
    range(
        o,
        "strut.q_nominal_m3_s",
        st.q_nominal_m3_s,
        0.0,
        0.01,
        true,
        "m³/s",
    )?;
    range(
        o,
        "strut.dp_nominal_pa",
        st.dp_nominal_pa,
        0.0,
        5e7,
        true,
        "Pa",
    )?;
    let geometry = CarGeometry {
        a_m: v.a_m,
        b_m: v.b_m,
        track_front_m: v.track_front_m,
        track_rear_m: v.track_rear_m,
    };
    let body = BodyParams {
        m_s_kg: v.m_s_kg,
        h_cg_m: v.h_cg_m,
        h_rc_m: v.h_rc_m,
        h_pc_m: v.h_pc_m,
        k_tyre_n_m: v.k_tyre_n_m,
        k_bar_front_n_m: v.k_bar_front_n_m,
        k_bar_rear_n_m: v.k_bar_rear_n_m,
        g_m_s2: v.g_m_s2,
    };
    // The static chamber B pressure of the most loaded corner must lie
    // between the precharge and the supply, or the strut cannot carry it.
    let l = geometry.wheelbase_m();
    let load = 0.5 * body.m_s_kg * body.g_m_s2 * geometry.a_m.max(geometry.b_m) / l;
    let p_b = st.p_b_static_pa(load);
    check(
        o,
        "strut.acc_b_precharge_pa",
        st.acc_b_precharge_pa,
        st.acc_b_precharge_pa < p_b && p_b < st.supply_pa,
        &format!(
            "below the static chamber B pressure ({p_b:.0} Pa for the heaviest corner of [vehicle]), which must be below strut.supply_pa"
        ),
    )?;
    let c = &raw.car;
    let strategy = match c.strategy.as_str() {
        "levelling" => CarStrategy::Levelling,
        "skyhook" => CarStrategy::Skyhook(c.skyhook),
        "lqg" => CarStrategy::Lqg,
        _ => {
            return Err(ConfigError::Invalid {
                origin: o.into(),
                key: "car.strategy".into(),
                value: format!("{:?}", c.strategy),
                allowed: "\"levelling\" (modal levelling), \"skyhook\" (skyhook per mode) or \"lqg\" (the LQG design of control.lqg.gains_file at every corner, modal levelling)".into(),
            })
        }
    };
    range(
        o,
        "car.ff_rate_gain",
        c.ff_rate_gain,
        0.0,
        3.0,
        false,
        "(1 = the derived law)",
    )?;
    check_pid(o, "car.heave", &c.heave)?;
    check_pid(o, "car.roll", &c.roll)?;
    check_pid(o, "car.pitch", &c.pitch)?;
    check_skyhook(o, "car.skyhook.heave", &c.skyhook.heave)?;
    check_skyhook(o, "car.skyhook.roll", &c.skyhook.roll)?;
    check_skyhook(o, "car.skyhook.pitch", &c.skyhook.pitch)?;
    let l = &c.level_lowpass;
    for (k, v) in [
        ("car.level_lowpass.heave_s", l.heave_s),
        ("car.level_lowpass.roll_s", l.roll_s),
        ("car.level_lowpass.pitch_s", l.pitch_s),
    ] {
        range(o, k, v, 0.0, 10.0, false, "s (0: no filter)")?;
    }
    let w = &c.warp;
    range(
        o,
        "car.warp.time_constant_s",
        w.time_constant_s,
        0.0,
        100.0,
        false,
        "s (0: warp uncommanded)",
    )?;
    range(o, "car.warp.filter_s", w.filter_s, 0.0, 10.0, false, "s")?;
    range(
        o,
        "car.warp.spool_limit",
        w.spool_limit,
        0.0,
        1.0,
        false,
        "(spool fraction)",
    )?;
    let f = &c.feedforward;
    range(
        o,
        "car.feedforward.timeout_s",
        f.timeout_s,
        0.0,
        1.0,
        true,
        "s",
    )?;
    range(
        o,
        "car.feedforward.a_y_max_m_s2",
        f.a_y_max_m_s2,
        0.0,
        30.0,
        true,
        "m/s²",
    )?;
    range(
        o,
        "car.feedforward.a_x_max_m_s2",
        f.a_x_max_m_s2,
        0.0,
        30.0,
        true,
        "m/s²",
    )?;
    range(
        o,
        "car.feedforward.speed_max_m_s",
        f.speed_max_m_s,
        0.0,
        150.0,
        true,
        "m/s",
    )?;
    range(
        o,
        "car.feedforward.consistency_tol_m_s2",
        f.consistency_tol_m_s2,
        0.0,
        30.0,
        true,
        "m/s²",
    )?;
    range(
        o,
        "car.feedforward.consistency_tol_rel",
        f.consistency_tol_rel,
        0.0,
        1.0,
        false,
        "",
    )?;
    range(
        o,
        "car.feedforward.consistency_min_speed_m_s",
        f.consistency_min_speed_m_s,
        0.0,
        150.0,
        false,
        "m/s",
    )?;
    range(
        o,
        "car.feedforward.jerk_max_m_s3",
        f.jerk_max_m_s3,
        0.0,
        10_000.0,
        true,
        "m/s³",
    )?;
    range(o, "car.feedforward.ramp_s", f.ramp_s, 0.0, 10.0, false, "s")?;
    range(
        o,
        "car.feedforward.resume_samples",
        f64::from(f.resume_samples),
        1.0,
        1000.0,
        false,
        "samples",
    )?;
    range(
        o,
        "car.feedforward.rate_filter_s",
        f.rate_filter_s,
        0.0,
        1.0,
        false,
        "s",
    )?;
    Ok(CarControlConfig {
        geometry,
        body,
        strut: *st,
        setpoint_m,
        heave: c.heave,
        roll: c.roll,
        pitch: c.pitch,
        level_lowpass: *l,
        warp: *w,
        feedforward: *f,
        ff_rate_gain: c.ff_rate_gain,
        strategy,
    })
}

impl Config {
    /// The bus budget of this configuration: corner sensors at the control
    /// rate, one valve command per cycle, status at `status.rate_hz`.
    pub fn bus_budget(&self) -> Budget {
        Budget::compute(&BudgetInput {
            sensor_rate_hz: self.rate_hz,
            control_rate_hz: self.rate_hz,
            status_rate_hz: 1.0 / self.core.status_period_s,
            bitrate_bps: self.bitrate_bps,
            warn_fraction: self.bus_load_warn,
        })
    }

    /// The bus is CAN FD (`can.fd = true`): the daemon opens an FD socket.
    pub fn fd(&self) -> bool {
        self.data_bitrate_bps.is_some()
    }

    /// The full car's bus budget on CAN FD (`can.fd = true`): every frame
    /// layout considered at 2 and 5 Mbit/s and the configured data rate, the
    /// protocol's layout at the configured rates. `None` for classic CAN.
    pub fn full_car_budget(&self) -> Option<FdBudget> {
        let data_bps = self.data_bitrate_bps?;
        Some(FdBudget::compute(&FdBudgetInput {
            control_rate_hz: self.rate_hz,
            status_rate_hz: 1.0 / self.core.status_period_s,
            rates: FdRates {
                nominal_bps: self.bitrate_bps,
                data_bps,
            },
            warn_fraction: self.bus_load_warn,
        }))
    }

    /// Read and validate a file.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        Self::from_toml_str_in(&text, &path.display().to_string(), base)
    }

    /// Parse and validate TOML text; `origin` names it in errors; files it
    /// names (the LQG gains) are relative to the working directory.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Config, ConfigError> {
        Self::from_toml_str_in(text, origin, Path::new("."))
    }

    /// [`Config::from_toml_str`] with the files it names relative to `base`.
    pub fn from_toml_str_in(text: &str, origin: &str, base: &Path) -> Result<Config, ConfigError> {
        let raw: RawConfig = toml::from_str(text).map_err(|e| {
            let offset = e.span().map_or(0, |s| s.start);
            let (line, column) = line_col(text, offset);
            let mut message = e.message().trim().replace('\n', " ");
            if let Some(span) = e.span() {
                let key = text[span.clone()].trim();
                let table = table_at(text, span.start);
                if message.starts_with("unknown field") {
                    let dotted = match table {
                        Some(t) => format!("{t}.{key}"),
                        None => key.to_string(),
                    };
                    message = message.replacen(
                        &format!("unknown field `{key}`"),
                        &format!("unknown key `{dotted}`"),
                        1,
                    );
                } else if let Some(t) = table {
                    message = format!("in [{t}]: {message}");
                }
            }
            ConfigError::Parse {
                origin: origin.to_string(),
                line,
                column,
                message,
            }
        })?;
        Self::validate_in(raw, origin, base)
    }

    /// Check every value of a parsed file against its range (files it names
    /// relative to the working directory).
    pub fn validate(raw: RawConfig, origin: &str) -> Result<Config, ConfigError> {
        Self::validate_in(raw, origin, Path::new("."))
    }

    /// [`Config::validate`] with the files it names relative to `base`.
    pub fn validate_in(raw: RawConfig, origin: &str, base: &Path) -> Result<Config, ConfigError> {
        let o = origin;
        let iface = &raw.can.interface;
        if iface.is_empty() || iface.len() > 15 || iface.contains(['/', ' ']) {
            return Err(ConfigError::Invalid {
                origin: o.into(),
                key: "can.interface".into(),
                value: format!("{iface:?}"),
                allowed:
                    "a network interface name of 1 to 15 characters, e.g. \"vcan0\" or \"can0\""
                        .into(),
            });
        }
        let b = raw.can.bitrate_bps as f64;
        check(
            o,
            "can.bitrate_bps",
            b,
            (10_000.0..=1_000_000.0).contains(&b),
            "10000 to 1000000 bit/s (classic CAN, or the CAN FD arbitration phase)",
        )?;
        let data_bitrate_bps = match (raw.can.fd, raw.can.data_bitrate_bps) {
            (false, None) => None,
            (false, Some(d)) => {
                return Err(ConfigError::Invalid {
                    origin: o.into(),
                    key: "can.data_bitrate_bps".into(),
                    value: d.to_string(),
                    allowed: "only with can.fd = true (the CAN FD data phase)".into(),
                })
            }
            (true, d) => {
                let d = d.unwrap_or(DEFAULT_DATA_BITRATE_BPS);
                check(
                    o,
                    "can.data_bitrate_bps",
                    f64::from(d),
                    d >= raw.can.bitrate_bps && d <= 8_000_000,
                    &format!(
                        "can.bitrate_bps ({}) to 8000000 bit/s (the CAN FD data phase)",
                        raw.can.bitrate_bps
                    ),
                )?;
                Some(d)
            }
        };
        let w = raw.can.bus_load_warn;
        check(
            o,
            "can.bus_load_warn",
            w,
            w > 0.0 && w <= 1.0,
            "greater than 0, at most 1 (fraction of can.bitrate_bps)",
        )?;
        let corner =
            Corner::from_index(raw.can.corner as usize).ok_or_else(|| ConfigError::Invalid {
                origin: o.into(),
                key: "can.corner".into(),
                value: raw.can.corner.to_string(),
                allowed: "0 (front-left), 1 (front-right), 2 (rear-left) or 3 (rear-right)".into(),
            })?;
        let rate = raw.cycle.rate_hz;
        check(
            o,
            "cycle.rate_hz",
            rate,
            (10.0..=10_000.0).contains(&rate),
            "10 to 10000 Hz",
        )?;
        let period_s = 1.0 / rate;
        let mc = raw.cycle.max_catch_up as f64;
        check(o, "cycle.max_catch_up", mc, mc <= 10.0, "0 to 10 deadlines")?;
        let trigger = match raw.cycle.trigger.as_str() {
            "deadline" => Trigger::Deadline,
            "sensor" => Trigger::Sensor,
            other => {
                return Err(ConfigError::Invalid {
                    origin: o.into(),
                    key: "cycle.trigger".into(),
                    value: format!("{other:?}"),
                    allowed: "\"deadline\" (a fixed rate on absolute deadlines) or \"sensor\" (each sensor sample starts the cycle, a deadline is the timeout)".into(),
                })
            }
        };
        let prio = raw.cycle.sched_fifo_priority as f64;
        check(
            o,
            "cycle.sched_fifo_priority",
            prio,
            prio <= 99.0,
            "0 (off) or 1 to 99",
        )?;
        let ncpu = std::thread::available_parallelism()
            .map_or(1024, |n| n.get())
            .max(1024);
        if let Some(&c) = raw.cycle.cpu_affinity.iter().find(|&&c| c as usize >= ncpu) {
            check(
                o,
                "cycle.cpu_affinity",
                c as f64,
                false,
                "CPU indices below 1024",
            )?;
        }
        let c = &raw.control;
        check(
            o,
            "control.setpoint_m",
            c.setpoint_m,
            c.setpoint_m.abs() <= 0.05,
            "-0.05 to 0.05 m",
        )?;
        let strategy = match c.strategy.as_str() {
            "levelling" => Strategy::Levelling,
            "skyhook" => Strategy::Skyhook(c.skyhook),
            "lqg" => Strategy::Lqg,
            _ => {
                return Err(ConfigError::Invalid {
                    origin: o.into(),
                    key: "control.strategy".into(),
                    value: format!("{:?}", c.strategy),
                    allowed:
                        "\"levelling\" (the paper's PID on the stroke), \"skyhook\" (comfort) or \"lqg\" (Kalman filter and state feedback from control.lqg.gains_file)"
                            .into(),
                })
            }
        };
        // The gains file is read here; whether a failure to read it is an
        // error depends on whether a strategy uses it (decided below, once
        // the car's strategy is known): a configuration that runs the PID
        // or the skyhook does not need the file next to it.
        let lqg_read: Result<Option<Arc<LqgGains>>, ConfigError> =
            match (strategy, c.lqg.gains_file.as_str()) {
                (Strategy::Lqg, "") => {
                    return Err(ConfigError::Invalid {
                        origin: o.into(),
                        key: "control.lqg.gains_file".into(),
                        value: "\"\"".into(),
                        allowed:
                            "the gains file of strategy = \"lqg\" (written by hps-tune design)"
                                .into(),
                    })
                }
                (_, "") => Ok(None),
                (_, file) => read_lqg(o, base, file, period_s).map(|g| Some(Arc::new(g))),
            };
        check_skyhook(o, "control.skyhook", &c.skyhook)?;
        check_pid(o, "control.pid", &c.pid)?;
        let s = &raw.supervisor;
        let min_timeout = 2.0 * period_s;
        check(
            o,
            "supervisor.sensor_timeout_s",
            s.sensor_timeout_s,
            s.sensor_timeout_s >= min_timeout && s.sensor_timeout_s <= 1.0,
            &format!("{min_timeout} s (two control periods) to 1 s"),
        )?;
        let m = s.wake_margin_s;
        let room = s.sensor_timeout_s - 2.0 * period_s;
        check(
            o,
            "supervisor.wake_margin_s",
            m,
            m >= 0.0 && m <= room + 1e-12,
            &format!("0 up to sensor_timeout_s minus two control periods ({room} s)"),
        )?;
        let r = s.resume_valid_frames as f64;
        check(
            o,
            "supervisor.resume_valid_frames",
            r,
            (1.0..=1000.0).contains(&r),
            "1 to 1000 frames",
        )?;
        check(
            o,
            "supervisor.spool_limit",
            s.spool_limit,
            s.spool_limit > 0.0 && s.spool_limit <= 1.0,
            "greater than 0, at most 1",
        )?;
        check(
            o,
            "supervisor.fault_clear_s",
            s.fault_clear_s,
            s.fault_clear_s >= 0.0 && s.fault_clear_s <= 3600.0,
            "0 to 3600 s",
        )?;
        check(
            o,
            "supervisor.pressure_timeout_s",
            s.pressure_timeout_s,
            s.pressure_timeout_s > 0.0 && s.pressure_timeout_s <= 10.0,
            "greater than 0, at most 10 s",
        )?;
        check(
            o,
            "supervisor.startup_grace_s",
            s.startup_grace_s,
            (0.0..=60.0).contains(&s.startup_grace_s),
            "0 (a missing frame is a fault from the first cycle) to 60 s",
        )?;
        let rl = s.spool_rate_limit_per_s;
        check(
            o,
            "supervisor.spool_rate_limit_per_s",
            rl,
            (0.0..=10_000.0).contains(&rl),
            "0 (none) to 10000 per s",
        )?;
        let sl = s.stroke_limit_m;
        check(
            o,
            "supervisor.stroke_limit_m",
            sl,
            sl > 0.0 && sl <= 0.3,
            "greater than 0, at most 0.3 m (the stroke signal's range)",
        )?;
        let sr = s.max_stroke_rate_m_s;
        check(
            o,
            "supervisor.max_stroke_rate_m_s",
            sr,
            sr > 0.0 && sr <= 100.0,
            "greater than 0, at most 100 m/s",
        )?;
        let j = s.max_counter_jump as f64;
        check(
            o,
            "supervisor.max_counter_jump",
            j,
            (1.0..=14.0).contains(&j),
            "1 to 14",
        )?;
        let rr = &raw.ride_request;
        check(
            o,
            "ride_request.timeout_s",
            rr.timeout_s,
            rr.timeout_s > 0.0 && rr.timeout_s <= 10.0,
            "greater than 0, at most 10 s",
        )?;
        check(
            o,
            "ride_request.offset_limit_m",
            rr.offset_limit_m,
            (0.0..=0.1).contains(&rr.offset_limit_m),
            "0 to 0.1 m",
        )?;
        let st = raw.status.rate_hz;
        check(
            o,
            "status.rate_hz",
            st,
            st >= 0.1 && st <= rate,
            &format!("0.1 Hz up to the control rate ({rate} Hz)"),
        )?;
        if !["error", "warn", "info", "debug", "trace"].contains(&raw.log.level.as_str()) {
            return Err(ConfigError::Invalid {
                origin: o.into(),
                key: "log.level".into(),
                value: format!("{:?}", raw.log.level),
                allowed: "\"error\", \"warn\", \"info\", \"debug\" or \"trace\"".into(),
            });
        }
        let core = CoreConfig {
            corner,
            period_s,
            setpoint_m: c.setpoint_m,
            pid: c.pid,
            strategy,
            supervisor: SupervisorConfig {
                period_s,
                sensor_timeout_s: s.sensor_timeout_s,
                wake_margin_s: s.wake_margin_s,
                resume_valid_frames: s.resume_valid_frames,
                spool_limit: s.spool_limit,
                spool_rate_limit_per_s: s.spool_rate_limit_per_s,
                startup_grace_s: s.startup_grace_s,
            },
            status_period_s: 1.0 / st,
            pressure_timeout_s: s.pressure_timeout_s,
            ride_request_timeout_s: rr.timeout_s,
            ride_offset_limit_m: rr.offset_limit_m,
            max_counter_jump: s.max_counter_jump,
            stroke_limit_m: s.stroke_limit_m,
            max_stroke_rate_m_s: s.max_stroke_rate_m_s,
            fault_clear_s: s.fault_clear_s,
        };
        let car = validate_car(&raw, o, c.setpoint_m)?;
        let four_corners = match raw.can.corners.as_slice() {
            [] => false,
            [0, 1, 2, 3] if raw.can.fd => true,
            cs => {
                return Err(ConfigError::Invalid {
                    origin: o.into(),
                    key: "can.corners".into(),
                    value: format!("{cs:?}"),
                    allowed: "[] (the one corner of can.corner) or [0, 1, 2, 3] (the whole car, with can.fd = true)".into(),
                })
            }
        };
        let needs_lqg =
            strategy == Strategy::Lqg || (four_corners && car.strategy == CarStrategy::Lqg);
        let (lqg, lqg_unloaded) = match lqg_read {
            Ok(g) => (g, None),
            Err(e) if needs_lqg => return Err(e),
            Err(e) => (None, Some(e.to_string())),
        };
        if four_corners && car.strategy == CarStrategy::Lqg {
            match &lqg {
                None => {
                    return Err(ConfigError::Invalid {
                        origin: o.into(),
                        key: "control.lqg.gains_file".into(),
                        value: "\"\"".into(),
                        allowed: "the gains file of car.strategy = \"lqg\" (written by hps-tune design)".into(),
                    })
                }
                Some(g) if g.pressure_every != 1 => {
                    return Err(ConfigError::Invalid {
                        origin: o.into(),
                        key: "control.lqg.gains_file".into(),
                        value: format!("{:?}", c.lqg.gains_file),
                        allowed: format!(
                            "for the full car a design with the pressures every period (its CAN FD sensor frame carries them at the control rate; hps-tune design --pressure-every 1); this one has them every {} periods",
                            g.pressure_every
                        ),
                    })
                }
                Some(_) => {}
            }
        }
        if four_corners && core.strategy == Strategy::Lqg {
            return Err(ConfigError::Invalid {
                origin: o.into(),
                key: "control.strategy".into(),
                value: "\"lqg\"".into(),
                allowed: "\"lqg\" with one corner (can.corners = []); the whole car's strategy is car.strategy".into(),
            });
        }
        Ok(Config {
            car,
            four_corners,
            interface: raw.can.interface.clone(),
            bitrate_bps: raw.can.bitrate_bps,
            data_bitrate_bps,
            bus_load_warn: w,
            rate_hz: rate,
            max_catch_up: raw.cycle.max_catch_up as u64,
            trigger,
            realtime: crate::rt::realtime::RtSettings {
                fifo_priority: (raw.cycle.sched_fifo_priority > 0)
                    .then_some(raw.cycle.sched_fifo_priority as i32),
                cpus: raw.cycle.cpu_affinity.iter().map(|&c| c as usize).collect(),
                lock_memory: raw.cycle.lock_memory,
            },
            core,
            log_level: raw.log.level.clone(),
            lqg,
            lqg_unloaded,
            raw,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_gives_the_defaults() {
        let c = Config::from_toml_str("", "t.toml").unwrap();
        assert_eq!(c.interface, "vcan0");
        assert_eq!(c.rate_hz, 1000.0);
        assert_eq!(c.core.pid.kp, 4.6);
        assert_eq!(c.core.supervisor.sensor_timeout_s, 0.020);
    }

    #[test]
    fn unknown_key_names_table_key_and_line() {
        let e = Config::from_toml_str("[control]\nsetpoint_m = 0.0\nbogus = 1\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("t.toml:3:1: unknown key `control.bogus`"),
            "{e}"
        );
        assert!(e.contains("setpoint_m"), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn out_of_range_value_names_key_and_range() {
        let e = Config::from_toml_str("[cycle]\nrate_hz = 50000\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "t.toml: cycle.rate_hz = 50000 is not allowed: 10 to 10000 Hz"
        );
        let e = Config::from_toml_str("[supervisor]\nsensor_timeout_s = 0.001\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("supervisor.sensor_timeout_s = 0.001"), "{e}");
    }

    #[test]
    fn cycle_trigger_is_deadline_by_default_sensor_on_request_else_an_error() {
        let c = Config::from_toml_str("", "t.toml").unwrap();
        assert_eq!(c.trigger, Trigger::Deadline);
        let c = Config::from_toml_str("[cycle]\ntrigger = \"sensor\"\n", "t.toml").unwrap();
        assert_eq!(c.trigger, Trigger::Sensor);
        let c = Config::from_toml_str("[cycle]\ntrigger = \"deadline\"\n", "t.toml").unwrap();
        assert_eq!(c.trigger, Trigger::Deadline);
        let e = Config::from_toml_str("[cycle]\ntrigger = \"frame\"\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("t.toml: cycle.trigger = \"frame\" is not allowed: \"deadline\""),
            "{e}"
        );
        assert!(e.contains("\"sensor\"") && !e.contains('\n'), "{e}");
    }

    #[test]
    fn wrong_type_is_a_one_line_error() {
        let e = Config::from_toml_str("[can]\ninterface = 7\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("t.toml:2:"), "{e}");
        assert!(e.contains("[can]"), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn pid_keys_are_read_and_range_checked() {
        let c = Config::from_toml_str(
            "[control.pid]\ndeadband_m = 0.001\nmax_error_m = 0.02\nmax_error_i_m = 0.01\n\
             max_error_d_m_s = 0.5\nff0 = -1.5\nff1 = 0.25\nbias = 0.05\n",
            "t.toml",
        )
        .unwrap();
        let p = c.core.pid;
        assert_eq!(
            (
                p.deadband_m,
                p.max_error_m,
                p.max_error_i_m,
                p.max_error_d_m_s
            ),
            (0.001, 0.02, 0.01, 0.5)
        );
        assert_eq!((p.ff0, p.ff1, p.bias), (-1.5, 0.25, 0.05));
        let bad = [
            (
                "deadband_m = 0.02",
                "control.pid.deadband_m = 0.02 is not allowed: 0 to 0.01 m",
            ),
            (
                "max_error_m = -0.1",
                "control.pid.max_error_m = -0.1 is not allowed: 0 (no limit) to 0.5 m",
            ),
            (
                "max_error_i_m = 1.0",
                "control.pid.max_error_i_m = 1 is not allowed: 0 (no limit) to 0.5 m",
            ),
            (
                "max_error_d_m_s = 200.0",
                "control.pid.max_error_d_m_s = 200 is not allowed: 0 (no limit) to 100 m/s",
            ),
            (
                "ff0 = 2e4",
                "control.pid.ff0 = 20000 is not allowed: -10000 to 10000 per m",
            ),
            (
                "ff1 = -2000.0",
                "control.pid.ff1 = -2000 is not allowed: -1000 to 1000 s/m",
            ),
            (
                "bias = 1.5",
                "control.pid.bias = 1.5 is not allowed: -1 to 1 (spool fraction)",
            ),
        ];
        for (line, want) in bad {
            let e = Config::from_toml_str(&format!("[control.pid]\n{line}\n"), "t.toml")
                .unwrap_err()
                .to_string();
            assert_eq!(e, format!("t.toml: {want}"));
        }
    }

    #[test]
    fn bus_budget_follows_the_config() {
        let c = Config::from_toml_str("[can]\nbitrate_bps = 1000000\n", "t.toml").unwrap();
        let b = c.bus_budget();
        assert!((b.load_worst - 2120.0 * 135.0 / 1e6).abs() < 1e-12);
        assert!(!b.over_limit());
        let c = Config::from_toml_str("[can]\nbus_load_warn = 0.5\n", "t.toml").unwrap();
        assert!(c.bus_budget().over_limit());
        let e = Config::from_toml_str("[can]\nbus_load_warn = 0.0\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "t.toml: can.bus_load_warn = 0 is not allowed: greater than 0, at most 1 (fraction of can.bitrate_bps)"
        );
    }

    #[test]
    fn startup_grace_is_read_and_range_checked() {
        let c = Config::from_toml_str("", "t.toml").unwrap();
        assert_eq!(c.core.supervisor.startup_grace_s, 1.0);
        let c = Config::from_toml_str("[supervisor]\nstartup_grace_s = 2.5\n", "t.toml").unwrap();
        assert_eq!(c.core.supervisor.startup_grace_s, 2.5);
        for bad in ["-0.1", "61.0", "nan"] {
            let e = Config::from_toml_str(
                &format!("[supervisor]\nstartup_grace_s = {bad}\n"),
                "t.toml",
            )
            .unwrap_err()
            .to_string();
            assert!(
                e.starts_with("t.toml: supervisor.startup_grace_s = ")
                    && e.ends_with("is not allowed: 0 (a missing frame is a fault from the first cycle) to 60 s"),
                "{e}"
            );
        }
    }

    #[test]
    fn the_full_cars_lqg_needs_a_design_with_pressures_every_period() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        let text = |file: &str| {
            format!(
                "[can]\nfd = true\ncorners = [0, 1, 2, 3]\n[car]\nstrategy = \"lqg\"\n\
                 [control.lqg]\ngains_file = \"{file}\"\n"
            )
        };
        let e = Config::from_toml_str_in(&text("lqg-quarter.toml"), "t.toml", &dir)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("pressures every period") && e.contains("every 10 periods"),
            "{e}"
        );
        let c = Config::from_toml_str_in(&text("lqg-fullcar.toml"), "t.toml", &dir).unwrap();
        assert_eq!(c.car.strategy, CarStrategy::Lqg);
        assert_eq!(c.lqg.unwrap().pressure_every, 1);
        // A gains file no strategy runs need not be there; one that runs it must.
        let missing = "[control.lqg]\ngains_file = \"nowhere.toml\"\n";
        let c = Config::from_toml_str_in(missing, "t.toml", &dir).unwrap();
        assert!(c.lqg.is_none());
        assert!(c.lqg_unloaded.as_deref().unwrap().contains("nowhere.toml"));
        let e = Config::from_toml_str_in(
            &format!("{missing}[control]\nstrategy = \"lqg\"\n"),
            "t.toml",
            &dir,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("nowhere.toml") && e.contains("cannot read"),
            "{e}"
        );
        // And a one-corner LQG without its file is refused.
        let e = Config::from_toml_str("[control]\nstrategy = \"lqg\"\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("control.lqg.gains_file"), "{e}");
    }

    #[test]
    fn car_sections_are_read_and_range_checked() {
        let c = Config::from_toml_str(
            "[vehicle]\na_m = 1.2\nb_m = 1.5\n[car]\nstrategy = \"levelling\"\n\
             [car.roll]\nkp = 30.0\n[car.level_lowpass]\nroll_s = 0.5\n\
             [car.warp]\ntime_constant_s = 2.0\n",
            "t.toml",
        )
        .unwrap();
        assert_eq!((c.car.geometry.a_m, c.car.geometry.b_m), (1.2, 1.5));
        assert_eq!(c.car.roll.kp, 30.0);
        assert_eq!(c.car.level_lowpass.roll_s, 0.5);
        assert_eq!(c.car.level_lowpass.heave_s, 0.2);
        assert_eq!(c.car.warp.time_constant_s, 2.0);
        assert_eq!(c.car.strategy, CarStrategy::Levelling);
        // The default: skyhook per mode.
        let d = Config::from_toml_str("", "t.toml").unwrap();
        assert!(matches!(d.car.strategy, CarStrategy::Skyhook(_)));
        let bad = [
            (
                "[vehicle]\ntrack_rear_m = 0.0\n",
                "t.toml: vehicle.track_rear_m = 0 is not allowed: 0.5 to 3 m",
            ),
            (
                "[vehicle]\nh_rc_m = 0.7\n",
                "t.toml: vehicle.h_rc_m = 0.7 is not allowed: 0 to 0.55 m (below the centre of gravity)",
            ),
            (
                "[strut]\narea_a_m2 = 6e-4\n",
                "t.toml: strut.area_a_m2 = 0.0006 is not allowed: greater than 0, at most 0.0005 m² (at most strut.area_b_m2)",
            ),
            (
                "[car.roll]\nki = -1.0\n",
                "t.toml: car.roll.ki = -1 is not allowed: 0 to 10000 per m·s",
            ),
            (
                "[car.feedforward]\ntimeout_s = 0.0\n",
                "t.toml: car.feedforward.timeout_s = 0 is not allowed: greater than 0, at most 1 s",
            ),
            (
                "[car.level_lowpass]\npitch_s = -0.1\n",
                "t.toml: car.level_lowpass.pitch_s = -0.1 is not allowed: 0 to 10 s (0: no filter)",
            ),
            (
                "[car]\nstrategy = \"lqr\"\n",
                "t.toml: car.strategy = \"lqr\" is not allowed: \"levelling\" (modal levelling), \"skyhook\" (skyhook per mode) or \"lqg\" (the LQG design of control.lqg.gains_file at every corner, modal levelling)",
            ),
            (
                "[can]\nfd = true\ncorners = [0, 1, 2, 3]\n[car]\nstrategy = \"lqg\"\n",
                "t.toml: control.lqg.gains_file = \"\" is not allowed: the gains file of car.strategy = \"lqg\" (written by hps-tune design)",
            ),
        ];
        for (text, want) in bad {
            let e = Config::from_toml_str(text, "t.toml")
                .unwrap_err()
                .to_string();
            assert_eq!(e, want);
        }
        // A car too heavy for its spheres' precharge and the pump.
        let e = Config::from_toml_str("[vehicle]\nm_s_kg = 9000.0\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(
                "t.toml: strut.acc_b_precharge_pa = 3500000 is not allowed: below the static"
            ),
            "{e}"
        );
        let e = Config::from_toml_str("[car.warp]\nbogus = 1\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown key `car.warp.bogus`"), "{e}");
    }

    #[test]
    fn fd_keys_are_read_and_checked() {
        let c = Config::from_toml_str("[can]\nfd = true\n", "t.toml").unwrap();
        assert_eq!(c.data_bitrate_bps, Some(5_000_000));
        let b = c.full_car_budget().expect("an FD budget");
        assert!((b.load.worst - 0.28).abs() < 0.001, "{b}");
        assert!(!b.over_limit());
        let c = Config::from_toml_str("[can]\nfd = true\ndata_bitrate_bps = 2000000\n", "t.toml")
            .unwrap();
        assert_eq!(c.full_car_budget().unwrap().load.rates.data_bps, 2_000_000);
        assert_eq!(
            Config::from_toml_str("", "t.toml")
                .unwrap()
                .full_car_budget(),
            None
        );
        let bad = [
            (
                "data_bitrate_bps = 2000000",
                "t.toml: can.data_bitrate_bps = 2000000 is not allowed: only with can.fd = true (the CAN FD data phase)",
            ),
            (
                "fd = true\ndata_bitrate_bps = 250000",
                "t.toml: can.data_bitrate_bps = 250000 is not allowed: can.bitrate_bps (500000) to 8000000 bit/s (the CAN FD data phase)",
            ),
            (
                "fd = true\ndata_bitrate_bps = 10000000",
                "t.toml: can.data_bitrate_bps = 10000000 is not allowed: can.bitrate_bps (500000) to 8000000 bit/s (the CAN FD data phase)",
            ),
        ];
        for (lines, want) in bad {
            let e = Config::from_toml_str(&format!("[can]\n{lines}\n"), "t.toml")
                .unwrap_err()
                .to_string();
            assert_eq!(e, want);
        }
        let e = Config::from_toml_str("[can]\nfd = 1\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("t.toml:2:") && e.contains("[can]"), "{e}");
    }

    #[test]
    fn corners_select_the_four_corner_core() {
        assert!(!Config::from_toml_str("", "t.toml").unwrap().four_corners);
        let c =
            Config::from_toml_str("[can]\nfd = true\ncorners = [0, 1, 2, 3]\n", "t.toml").unwrap();
        assert!(c.four_corners);
        let allowed =
            "[] (the one corner of can.corner) or [0, 1, 2, 3] (the whole car, with can.fd = true)";
        for (text, value) in [
            ("corners = [0, 1, 2, 3]", "[0, 1, 2, 3]"),
            ("fd = true\ncorners = [0, 1]", "[0, 1]"),
            ("fd = true\ncorners = [3, 2, 1, 0]", "[3, 2, 1, 0]"),
        ] {
            let e = Config::from_toml_str(&format!("[can]\n{text}\n"), "t.toml")
                .unwrap_err()
                .to_string();
            assert_eq!(
                e,
                format!("t.toml: can.corners = {value} is not allowed: {allowed}")
            );
        }
    }

    #[test]
    fn shipped_config_is_valid() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/hpsd.toml");
        let shipped = Config::load(&path).unwrap();
        // The file writes the defaults out: the tuned four-corner gains in
        // the file and in the code must not drift apart.
        assert_eq!(
            shipped.car,
            Config::from_toml_str("", "t.toml").unwrap().car
        );
        assert_eq!(
            shipped.core,
            Config::from_toml_str("", "t.toml").unwrap().core
        );
    }
}
