//! Scenarios: what a run drives the car through, from a TOML file.
//!
//! ```toml
//! name = "paper"
//! description = "The paper's road: sine bump, square bump, pothole at 10 m/s"
//! duration_s = 8.0
//! speed_m_s = 10.0
//! variants = ["passive", "hydro-neutral", "hydro-pid"]
//! [road]
//! kind = "paper"
//! [initial]
//! body_offset_m = 0.0
//! [payload]
//! mass_kg = 100.0
//! start_s = 2.0
//! ```
//! A full-car scenario says `car = "full"` and drives the car with a
//! manoeuvre (the vehicle's `a_y`, `a_x` over time, [`manoeuvre`])
//! and a payload that stands at a point of the body:
//! ```toml
//! name = "boot-payload"
//! car = "full"
//! duration_s = 20.0
//! speed_m_s = 10.0
//! variants = ["passive", "hydro-neutral"]
//! [road]
//! kind = "flat"
//! [manoeuvre.a_y]
//! segments = [{ shape = "ramp", to_g = 0.6, duration_s = 6.0 }]
//! [payload]
//! mass_kg = 150.0
//! x_m = -1.65    # ahead of the centre of gravity, m (full car only)
//! y_m = 0.0      # left of the centre line, m (full car only)
//! start_s = 2.0
//! ```
//! Its road is a single-track road (both tracks the same) or a two-track one
//! (`iso8608-two-track`, or a CSV `x,z_left,z_right`), see [`crate::road`].
//! Parsed strictly (unknown keys are errors that name the file and line);
//! a key that does not fit the car (a manoeuvre or a payload position in a
//! quarter-car scenario, a quarter-car controller variant in a full-car
//! one) is an error naming the line it is on.
pub mod manoeuvre;

use crate::road::{CsvEnd, Road, RoadError, RoadSpec, TwoTrackRoad};
use manoeuvre::{Manoeuvre, ManoeuvreSpec};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Scenario errors.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Unreadable file.
    /// The cause is in the message, not also a `source()`: a chain printer
    /// (anyhow's `{:#}`) would print it twice.
    #[error("{}: cannot read scenario: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// Bad TOML or an unknown key.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A value out of range.
    #[error("{path}: {key} = {value} is not allowed: {allowed}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The key.
        key: &'static str,
        /// The value found.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
    /// A run length set after loading ([`Scenario::set_duration`]) that
    /// the scenario cannot take.
    #[error("a run of {duration_s} s is not allowed: {allowed}")]
    Duration {
        /// The length asked for, s.
        duration_s: f64,
        /// What is allowed.
        allowed: String,
    },
}

/// `[initial]`: the starting state.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Initial {
    /// The car starts at rest with the body this far above ride height
    /// (extra oil in the strut), m.
    pub body_offset_m: f64,
}

/// `[payload]`: a payload step (levelling test).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Payload {
    /// Added mass on the corner (the quarter car) or the body (the full
    /// car), kg (negative: removed).
    pub mass_kg: f64,
    /// When it is added, s.
    pub start_s: f64,
    /// Full car: where it stands, ahead of the centre of gravity, m (0 if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_m: Option<f64>,
    /// Full car: where it stands, left of the centre line, m (0 if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_m: Option<f64>,
}

/// Which car a scenario drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Car {
    /// The quarter car (one corner), the default.
    #[default]
    Quarter,
    /// The full car: four corners under one body ([`crate::model::fullcar`]).
    Full,
}

impl Car {
    fn is_quarter(&self) -> bool {
        *self == Car::Quarter
    }
}

/// A plant variant a run can use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// The conventional passive car (linear spring and damper).
    Passive,
    /// Hydropneumatic strut, valve held neutral.
    HydroNeutral,
    /// Hydropneumatic strut with the paper's PID through hpsd's core.
    HydroPid,
    /// Hydropneumatic strut with the skyhook comfort strategy through hpsd's core.
    HydroSkyhook,
    /// Hydropneumatic strut with the LQG strategy through hpsd's core (the
    /// gains file of the controller config's `control.lqg.gains_file`).
    HydroLqg,
    /// Full car: the hydropneumatic car under hpsd's four-corner controller
    /// core (`CarCore`, on the CAN FD frames).
    Active,
}

impl Variant {
    /// Name used in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Passive => "passive",
            Variant::HydroNeutral => "hydro-neutral",
            Variant::HydroPid => "hydro-pid",
            Variant::HydroSkyhook => "hydro-skyhook",
            Variant::HydroLqg => "hydro-lqg",
            Variant::Active => "active",
        }
    }

    /// Whether the controller core drives the valve in this variant.
    pub fn controlled(self) -> bool {
        matches!(
            self,
            Variant::HydroPid | Variant::HydroSkyhook | Variant::HydroLqg | Variant::Active
        )
    }

    /// Whether `car` can run this variant: the quarter car every variant but
    /// `active`; the full car `passive`, `hydro-neutral` and `active`.
    pub fn fits(self, car: Car) -> bool {
        match car {
            Car::Quarter => self != Variant::Active,
            Car::Full => matches!(
                self,
                Variant::Passive | Variant::HydroNeutral | Variant::Active
            ),
        }
    }
}

/// The variants a scenario runs when it names none.
fn default_variants(car: Car) -> Vec<Variant> {
    match car {
        Car::Quarter => vec![Variant::Passive, Variant::HydroNeutral, Variant::HydroPid],
        Car::Full => vec![Variant::Passive, Variant::HydroNeutral, Variant::Active],
    }
}

/// A scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name (used in reports).
    pub name: String,
    /// The car driven (`"quarter"`, the default, or `"full"`).
    #[serde(default, skip_serializing_if = "Car::is_quarter")]
    pub car: Car,
    /// What it shows.
    #[serde(default)]
    pub description: String,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Vehicle speed, m/s (distance-based roads).
    #[serde(default)]
    pub speed_m_s: f64,
    /// The road.
    pub road: RoadSpec,
    /// The starting state.
    #[serde(default)]
    pub initial: Initial,
    /// Optional payload step.
    #[serde(default)]
    pub payload: Option<Payload>,
    /// Full car: the manoeuvre (`a_y`, `a_x` profiles) as written.
    #[serde(default, rename = "manoeuvre", skip_serializing_if = "Option::is_none")]
    pub manoeuvre_spec: Option<ManoeuvreSpec>,
    /// The variants as written (None: the car's default).
    #[serde(default, rename = "variants", skip_serializing)]
    variants_given: Option<Vec<Variant>>,
    /// Variants hps-sim runs (default: passive, hydro-neutral, hydro-pid for
    /// the quarter car; passive, hydro-neutral, active for the full car).
    #[serde(skip_deserializing)]
    pub variants: Vec<Variant>,
    /// The compiled manoeuvre (no profile: 0 g on that axis).
    #[serde(skip)]
    pub manoeuvre: Manoeuvre,
    /// Directory the file was read from (relative paths in it resolve here).
    #[serde(skip)]
    pub base_dir: PathBuf,
}

/// The longest run a scenario can ask for, s.
pub const MAX_DURATION_S: f64 = 3600.0;

/// 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// 1-based line where the top-level `key` (a `key = ...` line or a
/// `[key]`/`[key.sub]` table) is written; 1 if it is not found.
fn key_line(text: &str, key: &str) -> usize {
    text.lines()
        .position(|l| {
            let l = l.trim_start();
            l.strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
                || l.strip_prefix('[')
                    .and_then(|r| r.trim_start().strip_prefix(key))
                    .is_some_and(|rest| rest.starts_with(']') || rest.starts_with('.'))
        })
        .map_or(1, |i| i + 1)
}

impl Scenario {
    /// The scenario's road at its speed and duration, seen through a tyre of
    /// `tyre_radius_m` (a CSV road is read relative to the scenario's folder).
    pub fn road(&self, tyre_radius_m: f64) -> Result<Road, RoadError> {
        Road::build(
            &self.road,
            self.speed_m_s,
            self.duration_s,
            tyre_radius_m,
            &self.base_dir,
        )
    }

    /// The full car's road: the scenario's road on the left and right
    /// tracks `track_m` apart (a single-track road on both), the rear wheels
    /// `wheelbase_m` behind the front ones, each track through a tyre of
    /// `tyre_radius_m`. A CSV road is read relative to the scenario's folder.
    pub fn two_track_road(
        &self,
        tyre_radius_m: f64,
        track_m: f64,
        wheelbase_m: f64,
    ) -> Result<TwoTrackRoad, RoadError> {
        TwoTrackRoad::build(
            &self.road,
            self.speed_m_s,
            self.duration_s,
            tyre_radius_m,
            track_m,
            wheelbase_m,
            &self.base_dir,
        )
    }

    /// Run for `duration_s` instead of the file's `duration_s`: more than 0,
    /// at most 3600 s, and after the payload step if there is one.
    pub fn set_duration(&mut self, duration_s: f64) -> Result<(), ScenarioError> {
        let bad = |allowed: String| ScenarioError::Duration {
            duration_s,
            allowed,
        };
        if !(duration_s > 0.0 && duration_s <= MAX_DURATION_S) {
            return Err(bad(format!("greater than 0, at most {MAX_DURATION_S} s")));
        }
        if let Some(p) = &self.payload {
            if p.start_s >= duration_s {
                return Err(bad(format!(
                    "the payload step is at {} s: the run must go on past it",
                    p.start_s
                )));
            }
        }
        self.duration_s = duration_s;
        Ok(())
    }

    /// Where the scenario's CSV road ends (None for the other roads) and
    /// when the run is there, s: when the quarter car's wheel, or the full
    /// car's rear wheels `wheelbase_m` behind the front ones, are on the
    /// last row (give 0 for the quarter car).
    pub fn csv_road_end(&self, wheelbase_m: f64) -> Option<Result<(CsvEnd, f64), RoadError>> {
        let end = self.road.csv_end(&self.base_dir, self.car == Car::Full)?;
        Some(end.and_then(|end| {
            let t = end.time_s(self.speed_m_s)?;
            let rear_s = if self.speed_m_s > 0.0 {
                wheelbase_m / self.speed_m_s
            } else {
                0.0
            };
            Ok((end, t + rear_s))
        }))
    }

    /// Read and validate a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|error| ScenarioError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        let at_line = |line: usize, message: String| ScenarioError::Parse {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut s: Scenario = toml::from_str(&text).map_err(|e| {
            let off = e.span().map_or(0, |s| s.start);
            at_line(line_of(&text, off), e.message().trim().replace('\n', " "))
        })?;
        s.variants = s
            .variants_given
            .clone()
            .unwrap_or_else(|| default_variants(s.car));
        if let Some(spec) = &s.manoeuvre_spec {
            if s.car == Car::Quarter {
                return Err(at_line(
                    key_line(&text, "manoeuvre"),
                    "a manoeuvre drives the full car: add `car = \"full\"`".into(),
                ));
            }
            s.manoeuvre = Manoeuvre::compile(spec).map_err(|e| {
                let line = e.span.map_or_else(
                    || key_line(&text, "manoeuvre"),
                    |sp| line_of(&text, sp.start),
                );
                at_line(line, e.message)
            })?;
        }
        if let Some(v) = s.variants.iter().find(|v| !v.fits(s.car)) {
            let why = match s.car {
                Car::Quarter => "is the full car's variant (car = \"full\")",
                Car::Full => {
                    "is a quarter-car variant; the full car runs passive, hydro-neutral and active"
                }
            };
            return Err(at_line(
                key_line(&text, "variants"),
                format!("variant `{}` {why}", v.name()),
            ));
        }
        s.base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let bad = |key, value: f64, allowed| ScenarioError::Invalid {
            path: path.to_path_buf(),
            key,
            value: value.to_string(),
            allowed,
        };
        if !(s.duration_s > 0.0 && s.duration_s <= MAX_DURATION_S) {
            return Err(bad(
                "duration_s",
                s.duration_s,
                "greater than 0, at most 3600 s (MAX_DURATION_S)",
            ));
        }
        if !(s.speed_m_s >= 0.0 && s.speed_m_s <= 70.0) {
            return Err(bad("speed_m_s", s.speed_m_s, "0 to 70 m/s"));
        }
        if s.car == Car::Full && s.initial.body_offset_m != 0.0 {
            return Err(at_line(
                key_line(&text, "initial"),
                "initial.body_offset_m is for the quarter car; the full car starts at its static equilibrium".into(),
            ));
        }
        if s.initial.body_offset_m.abs() > 0.05 || !s.initial.body_offset_m.is_finite() {
            return Err(bad(
                "initial.body_offset_m",
                s.initial.body_offset_m,
                "-0.05 to 0.05 m",
            ));
        }
        if let Some(p) = &s.payload {
            match s.car {
                Car::Quarter => {
                    if p.x_m.is_some() || p.y_m.is_some() {
                        return Err(at_line(
                            key_line(&text, "payload"),
                            "payload.x_m and payload.y_m place a payload on the full car's body (car = \"full\")".into(),
                        ));
                    }
                    if p.mass_kg.is_nan() || p.mass_kg.abs() > 300.0 {
                        return Err(bad("payload.mass_kg", p.mass_kg, "-300 to 300 kg"));
                    }
                }
                Car::Full => {
                    if p.mass_kg.is_nan() || p.mass_kg.abs() > 1000.0 {
                        return Err(bad("payload.mass_kg", p.mass_kg, "-1000 to 1000 kg"));
                    }
                    let (x, y) = (p.x_m.unwrap_or(0.0), p.y_m.unwrap_or(0.0));
                    if !(x.is_finite() && x.abs() <= 5.0) {
                        return Err(bad(
                            "payload.x_m",
                            x,
                            "-5 to 5 m from the centre of gravity",
                        ));
                    }
                    if !(y.is_finite() && y.abs() <= 2.0) {
                        return Err(bad("payload.y_m", y, "-2 to 2 m from the centre line"));
                    }
                }
            }
            if !(p.start_s >= 0.0 && p.start_s < s.duration_s) {
                return Err(bad("payload.start_s", p.start_s, "0 up to duration_s"));
            }
        }
        if s.variants.is_empty() {
            return Err(bad("variants", 0.0, "at least one variant"));
        }
        Ok(s)
    }

    /// Payload force on the body at `t_s`, N, downward positive.
    pub fn load_n(&self, t_s: f64, g_m_s2: f64) -> f64 {
        match &self.payload {
            Some(p) if t_s >= p.start_s => p.mass_kg * g_m_s2,
            _ => 0.0,
        }
    }

    /// Where the payload stands on the full car's body, `(x, y)` from the
    /// centre of gravity, m (0, 0 without a payload or a position).
    pub fn payload_xy_m(&self) -> (f64, f64) {
        self.payload
            .as_ref()
            .map_or((0.0, 0.0), |p| (p.x_m.unwrap_or(0.0), p.y_m.unwrap_or(0.0)))
    }
}
