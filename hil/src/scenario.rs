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
//! Parsed strictly (unknown keys are errors that name the file and line).
use crate::road::{Road, RoadError, RoadSpec};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Scenario errors.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Unreadable file.
    #[error("{path}: cannot read scenario: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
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
    /// Added mass on the corner, kg (negative: removed).
    pub mass_kg: f64,
    /// When it is added, s.
    pub start_s: f64,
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
}

impl Variant {
    /// Name used in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Passive => "passive",
            Variant::HydroNeutral => "hydro-neutral",
            Variant::HydroPid => "hydro-pid",
            Variant::HydroSkyhook => "hydro-skyhook",
        }
    }

    /// Whether the controller core drives the valve in this variant.
    pub fn controlled(self) -> bool {
        matches!(self, Variant::HydroPid | Variant::HydroSkyhook)
    }
}

fn default_variants() -> Vec<Variant> {
    vec![Variant::Passive, Variant::HydroNeutral, Variant::HydroPid]
}

/// A scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name (used in reports).
    pub name: String,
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
    /// Variants hps-sim runs (default: passive, hydro-neutral, hydro-pid).
    #[serde(default = "default_variants")]
    pub variants: Vec<Variant>,
    /// Directory the file was read from (relative paths in it resolve here).
    #[serde(skip)]
    pub base_dir: PathBuf,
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

    /// Read and validate a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut s: Scenario = toml::from_str(&text).map_err(|e| {
            let off = e.span().map_or(0, |s| s.start).min(text.len());
            ScenarioError::Parse {
                path: path.to_path_buf(),
                line: text[..off].matches('\n').count() + 1,
                message: e.message().trim().replace('\n', " "),
            }
        })?;
        s.base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let bad = |key, value: f64, allowed| ScenarioError::Invalid {
            path: path.to_path_buf(),
            key,
            value: value.to_string(),
            allowed,
        };
        if !(s.duration_s > 0.0 && s.duration_s <= 3600.0) {
            return Err(bad(
                "duration_s",
                s.duration_s,
                "greater than 0, at most 3600 s",
            ));
        }
        if !(s.speed_m_s >= 0.0 && s.speed_m_s <= 70.0) {
            return Err(bad("speed_m_s", s.speed_m_s, "0 to 70 m/s"));
        }
        if s.initial.body_offset_m.abs() > 0.05 || !s.initial.body_offset_m.is_finite() {
            return Err(bad(
                "initial.body_offset_m",
                s.initial.body_offset_m,
                "-0.05 to 0.05 m",
            ));
        }
        if let Some(p) = &s.payload {
            if p.mass_kg.is_nan() || p.mass_kg.abs() > 300.0 {
                return Err(bad("payload.mass_kg", p.mass_kg, "-300 to 300 kg"));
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
}
