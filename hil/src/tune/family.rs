//! Controller families: what the tuner can search.
//!
//! A family names its design weights (the plan's axes must be among them)
//! and turns one candidate's weights into a validated controller
//! configuration. A family is added by implementing [`Family`] and adding a
//! line to [`family`] (and its name to [`FAMILIES`]).
//!
//! - `skyhook` ([`Skyhook`]): hpsd's skyhook comfort strategy
//!   (`control.strategy = "skyhook"`); its weights are the fields of
//!   `[control.skyhook]`, range-checked by hpsd's own validation. A weight
//!   the plan does not search keeps the base configuration's value; the
//!   rest of the base configuration is used as loaded.
//! - `lqg` ([`Lqg`]): hpsd's LQG strategy (`control.strategy = "lqg"`),
//!   designed by [`crate::lqg::design`] on the plan's plant for each
//!   candidate; its weights are the design options
//!   ([`crate::lqg::DesignOptions`]: the cost weights, the filter's noise
//!   assumptions, the load filter). An option the plan does not search
//!   takes its default. The design's period is the base configuration's,
//!   its pressure schedule the plant's (`[bench] pressure_every`). The
//!   names [`REFLEX_WEIGHTS`] add the lift-off reflex to the design
//!   (`reflex.spool` gives it; `reflex.liftoff_load_share` defaults to
//!   0.05, `reflex.max_wheel_accel_rms_m_s2` to always on; the overload
//!   floor, `reflex.overload_load_share` with `reflex.overload_spool_min`,
//!   to none, its gate `reflex.overload_max_wheel_accel_rms_m_s2` to the
//!   reflex's; the guards, `reflex.rebound_stop_stroke_m` with
//!   `reflex.rebound_stop_spool_max` and `reflex.peak_body_accel_m_s2` with
//!   `reflex.peak_spool`, to off).
use super::TuneError;
use crate::lqg::{DesignOptions, ReflexOptions, ScheduleOptions, REFLEX_WEIGHTS};
use crate::model::params::PlantParams;
use hps::config::{Config, RawConfig};
use hps::control::strategy::Strategy;
use std::collections::BTreeMap;
use std::sync::Arc;

/// A controller family the tuner can search.
pub trait Family: Sync + Send {
    /// The family's name in a plan file (`family = "..."`).
    fn name(&self) -> &'static str;

    /// The weights a plan may search (its axis names).
    fn weights(&self) -> &'static [&'static str];

    /// Whether `name` is one of its weights (beyond [`Family::weights`], a
    /// family may take names that depend on its setup).
    fn accepts(&self, name: &str) -> bool {
        self.weights().contains(&name)
    }

    /// Its weights' names, for messages.
    fn weight_names(&self) -> String {
        self.weights().join(", ")
    }

    /// The controller of one candidate: `weights` (a value for some or all
    /// of [`Family::weights`]) applied to the `base` configuration, for the
    /// nominal plant `params` (a model-based family designs on it; the
    /// robustness check keeps this design on the perturbed plants). The
    /// result must be validated as hpsd would validate its file. Called
    /// once per candidate in a run (from any thread), and once more by
    /// `hps-tune check`.
    fn controller(
        &self,
        weights: &BTreeMap<String, f64>,
        params: &PlantParams,
        base: &Config,
    ) -> Result<Config, TuneError>;

    /// Whether [`Family::controller`] will accept `weights`, checked for
    /// every candidate when a plan is loaded (before any run, in every
    /// shard). The default builds the controller; a family whose design is
    /// expensive checks the ranges only.
    fn check(
        &self,
        weights: &BTreeMap<String, f64>,
        params: &PlantParams,
        base: &Config,
    ) -> Result<(), TuneError> {
        self.controller(weights, params, base).map(|_| ())
    }
}

/// Names of the families [`family`] knows.
pub const FAMILIES: &[&str] = &["skyhook", "lqg"];

/// The family called `name`, if there is one.
pub fn family(name: &str) -> Option<Box<dyn Family>> {
    match name {
        "skyhook" => Some(Box::new(Skyhook)),
        "lqg" => Some(Box::new(Lqg::default())),
        _ => None,
    }
}

/// hpsd's skyhook strategy; the weights are `[control.skyhook]`'s fields.
#[derive(Debug, Clone, Copy, Default)]
pub struct Skyhook;

impl Family for Skyhook {
    fn name(&self) -> &'static str {
        "skyhook"
    }

    fn weights(&self) -> &'static [&'static str] {
        &[
            "velocity_gain_s_m",
            "accel_gain_s2_m",
            "velocity_highpass_s",
            "accel_lowpass_s",
            "stroke_lowpass_s",
        ]
    }

    fn controller(
        &self,
        weights: &BTreeMap<String, f64>,
        _params: &PlantParams,
        base: &Config,
    ) -> Result<Config, TuneError> {
        let mut k = base.raw.control.skyhook;
        for (name, &v) in weights {
            let slot = match name.as_str() {
                "velocity_gain_s_m" => &mut k.velocity_gain_s_m,
                "accel_gain_s2_m" => &mut k.accel_gain_s2_m,
                "velocity_highpass_s" => &mut k.velocity_highpass_s,
                "accel_lowpass_s" => &mut k.accel_lowpass_s,
                "stroke_lowpass_s" => &mut k.stroke_lowpass_s,
                other => {
                    return Err(TuneError::Family {
                        family: self.name(),
                        message: format!(
                            "no weight `{other}`; the weights are {}",
                            self.weights().join(", ")
                        ),
                    })
                }
            };
            *slot = v;
        }
        // hpsd's own range checks of [control.skyhook], on a default
        // configuration carrying these values: the rest of `base` was
        // validated when it was loaded (with the files it names relative to
        // its own folder), and is not validated again here.
        let mut probe = RawConfig::default();
        probe.control.strategy = "skyhook".into();
        probe.control.skyhook = k;
        Config::validate(probe, "hpsd config").map_err(|e| TuneError::Family {
            family: self.name(),
            message: e.to_string(),
        })?;
        let mut cfg = base.clone();
        cfg.raw.control.strategy = "skyhook".into();
        cfg.raw.control.skyhook = k;
        cfg.core.strategy = Strategy::Skyhook(k);
        Ok(cfg)
    }
}

/// hpsd's LQG strategy; the weights are the design options.
#[derive(Debug, Clone, Default)]
pub struct Lqg {
    /// The plan's gain schedule (`schedule = FILE`), whose numbers the axes
    /// `schedule.…` set.
    pub schedule: Option<ScheduleOptions>,
}

impl Lqg {
    #[allow(clippy::type_complexity)]
    fn options(
        &self,
        weights: &BTreeMap<String, f64>,
        params: &PlantParams,
    ) -> Result<
        (
            DesignOptions,
            Option<ScheduleOptions>,
            Option<hps::control::lqg::Reflex>,
        ),
        TuneError,
    > {
        let err = |e: crate::lqg::DesignError| TuneError::Family {
            family: "lqg",
            message: e.to_string(),
        };
        let mut o = DesignOptions::default();
        let mut schedule = self.schedule.clone();
        for (name, &v) in weights {
            if REFLEX_WEIGHTS.contains(&name.as_str()) {
                continue;
            }
            match (name.strip_prefix("schedule."), schedule.as_mut()) {
                (Some(rest), Some(s)) => s.set(rest, v).map_err(err)?,
                _ => o.set(name, v).map_err(err)?,
            }
        }
        let reflex = match ReflexOptions::from_weights(weights) {
            Err(message) => {
                return Err(TuneError::Family {
                    family: "lqg",
                    message,
                })
            }
            Ok(None) => None,
            Ok(Some(ro)) => Some(crate::lqg::reflex(params, &ro).map_err(err)?),
        };
        Ok((o, schedule, reflex))
    }
}

impl Family for Lqg {
    fn name(&self) -> &'static str {
        "lqg"
    }

    fn weights(&self) -> &'static [&'static str] {
        &crate::lqg::OPTION_NAMES
    }

    fn accepts(&self, name: &str) -> bool {
        self.weights().contains(&name)
            || REFLEX_WEIGHTS.contains(&name)
            || self
                .schedule
                .as_ref()
                .is_some_and(|s| s.names().iter().any(|n| n == name))
    }

    fn weight_names(&self) -> String {
        let mut v: Vec<String> = self.weights().iter().map(|s| s.to_string()).collect();
        v.extend(REFLEX_WEIGHTS.iter().map(|s| s.to_string()));
        if let Some(s) = &self.schedule {
            v.extend(s.names());
        }
        v.join(", ")
    }

    fn controller(
        &self,
        weights: &BTreeMap<String, f64>,
        params: &PlantParams,
        base: &Config,
    ) -> Result<Config, TuneError> {
        let (o, schedule, reflex) = self.options(weights, params)?;
        let mut d = crate::lqg::design_scheduled(
            params,
            &o,
            schedule.as_ref(),
            base.core.period_s,
            params.bench.pressure_every as usize,
        )
        .map_err(|e| TuneError::Family {
            family: self.name(),
            message: e.to_string(),
        })?;
        d.gains.reflex = reflex;
        let mut cfg = base.clone();
        cfg.raw.control.strategy = "lqg".into();
        cfg.core.strategy = Strategy::Lqg;
        cfg.lqg = Some(Arc::new(d.gains));
        Ok(cfg)
    }

    /// The options' ranges only (a design takes some 50 ms).
    fn check(
        &self,
        weights: &BTreeMap<String, f64>,
        params: &PlantParams,
        _base: &Config,
    ) -> Result<(), TuneError> {
        self.options(weights, params).map(|_| ())
    }
}

/// `name=value, ...` of some weights, for messages.
pub fn describe(weights: &BTreeMap<String, f64>) -> String {
    weights
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}
