//! The plan file: what `hps-tune` searches and on which training set.
//!
//! ```toml
//! name = "skyhook-quick"
//! family = "skyhook"            # the controller family (see `family.rs`)
//! controller = "../hpsd.toml"   # base controller configuration, relative to this file
//! plant = "../plant.toml"       # nominal plant parameters, relative to this file
//! dtl_allowance = 1.10          # chosen: lowest Wk ratio with a DTL ratio at most this
//!
//! schedule = "../lqg-schedule.toml"  # lqg only, optional: a gain schedule, whose
//!                               # numbers axes `schedule.attack_s`, `schedule.point0.rho_dtl`, ... set
//!
//! [axes]                        # the family's weights searched, full factorial
//! velocity_gain_s_m = [0.0, 0.1]
//! accel_gain_s2_m = { log_from = 0.03, log_to = 0.3, n = 3 }
//!
//! [[cases]]                     # the training set
//! scenario = "../scenarios/iso8608-c-20ms.toml"
//! speed_m_s = 15.0              # optional: overrides the scenario's speed
//! payload_kg = 100.0            # optional: added sprung mass (see below)
//! duration_s = 8.0              # optional: caps the scenario's duration
//! seeds = "2-25"                # optional: the ISO 8608 road on these seeds (see below)
//! name = "c-15ms-loaded"        # optional: the case's name in the results
//! [cases.limit]                 # optional: a candidate beyond it is infeasible
//! against = "passive"           # or "hydro-neutral": the reference car
//! ratio = 1.10                  # every metric at most 10 % worse than the reference's
//! metrics = ["wk_rms", "dtl_rms"]  # optional: which (default: all of them)
//! ```
//!
//! Parsed strictly: an unknown key is an error naming the file and its line;
//! a value out of range names the file and the (dotted) key.
//!
//! **Candidates.** The axes are taken in the order of their names (byte
//! order); candidate `i` is the mixed-radix number whose last axis varies
//! fastest, so the order and the indices depend only on the axes' values.
//! A log axis `{ log_from, log_to, n }` has `n` values from `log_from` to
//! `log_to` equally spaced in log (inner ones rounded to 12 significant
//! digits).
//!
//! **Payload.** `payload_kg` is mass carried from the start: it is added to
//! the plant's sprung mass (`vehicle.m_s_kg`) and the car starts at its
//! static equilibrium with it (the strut's static pressure rises with the
//! load; the passive car's spring is preloaded for it). So a loaded case
//! measures the ride of the loaded car, not the levelling transient after a
//! step, which a scenario's own `[payload]` step still gives.
//!
//! **Seeds.** `seeds` (a [`SeedSet`] spec: `"2-25"`, `"2,5,9"`,
//! `"2-5,14-25"`, or one seed as an integer) makes the case an ensemble of
//! realisations of its random road: one road per seed, each the scenario's
//! ISO 8608 road with its seed replaced ([`roads::with_seed`]) at the case's
//! speed and duration, all built when the plan is loaded. Every car (each
//! candidate, the passive and hydro-neutral references, the robustness
//! check's perturbed plants) runs every road, and the case's metrics are the
//! mean over the seeds of each field ([`super::eval::run_case`]), so limits
//! and ratios compare ensemble means. Only for a quarter-car ISO 8608
//! scenario; at most [`MAX_CASE_SEEDS`] seeds. Without it a case has one
//! road, the scenario's own.
//!
//! **Identity.** [`Plan::hash`] is a 64-bit FNV-1a hash of the canonical
//! JSON of everything that decides the results: the name, family,
//! allowance, axes' values, every case as resolved (the scenario after its
//! overrides, its seeds, its plant parameters) and the base controller
//! configuration.
//! Shards and results carry it, so a merge or a check refuses files of
//! another plan (or of the same plan file over changed scenario or
//! parameter files). It identifies, it does not authenticate.
use super::eval::{Limit, Metric, METRICS};
use super::family::{self, Family, FAMILIES};
use super::TuneError;
use crate::model::params::PlantParams;
use crate::road::Road;
use crate::roads::{self, RoadsError, SeedSet};
use crate::scenario::{Car, Scenario};
use hps::config::Config;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Most candidates a plan may have.
pub const MAX_CANDIDATES: usize = 1_000_000;
/// Most values a log-spaced axis may have.
pub const MAX_AXIS_VALUES: usize = 1000;
/// `dtl_allowance` when the plan does not give one.
pub const DEFAULT_DTL_ALLOWANCE: f64 = 1.10;
/// Most seeds a case's `seeds` may give (each is a run of the case for
/// every candidate and reference car, and a road held in memory).
pub const MAX_CASE_SEEDS: usize = 1000;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlan {
    name: String,
    #[serde(default)]
    description: String,
    family: String,
    controller: PathBuf,
    plant: PathBuf,
    #[serde(default = "default_dtl_allowance")]
    dtl_allowance: f64,
    #[serde(default)]
    schedule: Option<PathBuf>,
    axes: BTreeMap<String, toml::Value>,
    cases: Vec<RawCase>,
}

fn default_dtl_allowance() -> f64 {
    DEFAULT_DTL_ALLOWANCE
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCase {
    scenario: PathBuf,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    speed_m_s: Option<f64>,
    #[serde(default)]
    payload_kg: Option<f64>,
    #[serde(default)]
    duration_s: Option<f64>,
    /// A seed spec string, or one seed as an integer.
    #[serde(default)]
    seeds: Option<toml::Value>,
    #[serde(default)]
    limit: Option<RawLimit>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLimit {
    #[serde(default = "default_against")]
    against: String,
    ratio: f64,
    #[serde(default)]
    metrics: Option<Vec<String>>,
}

fn default_against() -> String {
    "passive".into()
}

/// One search axis: a named weight and its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// The weight's name (one of the family's).
    pub name: String,
    /// Its values, in the order written (log axes: from `log_from` to `log_to`).
    pub values: Vec<f64>,
}

/// One road of a case and the scenario that drives it.
#[derive(Debug, Clone)]
pub struct CaseRoad {
    /// The seed of its ISO 8608 road; `None` for the scenario's own road
    /// (a case without `seeds`).
    pub seed: Option<u64>,
    /// The case's scenario with the case's overrides (and the seed).
    pub scenario: Scenario,
    /// Its road at the case's speed and duration.
    pub road: Road,
}

/// One case of the training set, resolved.
#[derive(Debug, Clone)]
pub struct Case {
    /// Its name in results (unique in the plan).
    pub name: String,
    /// The scenario with the case's overrides applied (its own seed).
    pub scenario: Scenario,
    /// The seeds of `seeds = "..."`, if given.
    pub seeds: Option<SeedSet>,
    /// The roads every car runs, the case's metrics being the mean over
    /// them: the scenario's own road, or one per seed in seed order.
    pub roads: Vec<CaseRoad>,
    /// Sprung mass added to the plan's plant, kg.
    pub payload_kg: f64,
    /// The plan's plant with the payload.
    pub plant: PlantParams,
    /// Bounds on the candidate's metrics in this case (`[cases.limit]`).
    pub limit: Option<Limit>,
}

/// One candidate: its index and its weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Its stable index in the plan.
    pub index: usize,
    /// The value of every axis.
    pub weights: BTreeMap<String, f64>,
}

/// A parsed and validated plan.
pub struct Plan {
    /// The file it was read from.
    pub path: PathBuf,
    /// Short name.
    pub name: String,
    /// What it is for.
    pub description: String,
    /// The controller family.
    pub family: Box<dyn Family>,
    /// The axes, ordered by name.
    pub axes: Vec<Axis>,
    /// The training set, in the order written.
    pub cases: Vec<Case>,
    /// The chosen candidate's largest aggregate DTL ratio.
    pub dtl_allowance: f64,
    /// The nominal plant (without a case's payload).
    pub plant: PlantParams,
    /// The base controller configuration.
    pub controller: Config,
    /// The `lqg` family's gain schedule (`schedule = FILE`).
    pub schedule: Option<crate::lqg::ScheduleOptions>,
    /// The plan's identity (16 hex digits).
    pub hash: String,
}

impl std::fmt::Debug for Plan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Plan")
            .field("path", &self.path)
            .field("name", &self.name)
            .field("family", &self.family.name())
            .field("axes", &self.axes)
            .field(
                "cases",
                &self.cases.iter().map(|c| &c.name).collect::<Vec<_>>(),
            )
            .field("hash", &self.hash)
            .finish_non_exhaustive()
    }
}

/// 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// 64-bit FNV-1a of `bytes`, as 16 hex digits.
pub fn fnv1a_hex(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

impl Plan {
    /// Read and validate a plan file.
    pub fn load(path: &Path) -> Result<Plan, TuneError> {
        let text = std::fs::read_to_string(path).map_err(|error| TuneError::Io {
            path: path.to_path_buf(),
            what: "cannot read plan",
            error,
        })?;
        Self::parse(&text, path)
    }

    /// Parse and validate plan `text`, as if read from `path` (which names
    /// it in errors; relative paths in it resolve from its folder).
    pub fn parse(text: &str, path: &Path) -> Result<Plan, TuneError> {
        let raw: RawPlan = toml::from_str(text).map_err(|e| TuneError::Parse {
            path: path.to_path_buf(),
            line: line_of(text, e.span().map_or(0, |s| s.start)),
            message: e.message().trim().replace('\n', " "),
        })?;
        let bad = |key: &str, value: String, allowed: String| TuneError::Invalid {
            path: path.to_path_buf(),
            key: key.to_string(),
            value,
            allowed,
        };
        if raw.name.trim().is_empty() {
            return Err(bad("name", "\"\"".into(), "a non-empty name".into()));
        }
        let mut fam = family::family(&raw.family).ok_or_else(|| {
            bad(
                "family",
                format!("{:?}", raw.family),
                format!("one of {}", FAMILIES.join(", ")),
            )
        })?;
        let schedule = match &raw.schedule {
            None => None,
            Some(_) if raw.family != "lqg" => {
                return Err(bad(
                    "schedule",
                    format!("{:?}", raw.family),
                    "a gain schedule is for the lqg family only".into(),
                ))
            }
            Some(file) => {
                let sp = path.parent().unwrap_or(Path::new("")).join(file);
                let text = std::fs::read_to_string(&sp).map_err(|error| TuneError::Io {
                    path: sp.clone(),
                    what: "cannot read the gain schedule",
                    error,
                })?;
                let so =
                    crate::lqg::ScheduleOptions::from_toml_str(&text, &sp.display().to_string())
                        .map_err(|e| bad("schedule", file.display().to_string(), e.to_string()))?;
                fam = Box::new(family::Lqg {
                    schedule: Some(so.clone()),
                });
                Some(so)
            }
        };
        if !(raw.dtl_allowance.is_finite() && raw.dtl_allowance > 0.0) {
            return Err(bad(
                "dtl_allowance",
                raw.dtl_allowance.to_string(),
                "a finite ratio > 0 (1.10: 10 % more dynamic tyre load than passive)".into(),
            ));
        }
        let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let plant_path = base_dir.join(&raw.plant);
        let plant = PlantParams::load(&plant_path).map_err(|error| TuneError::Params {
            context: format!("{}: plant = {}", path.display(), raw.plant.display()),
            error,
        })?;
        let controller_path = base_dir.join(&raw.controller);
        let controller = Config::load(&controller_path).map_err(|error| TuneError::Config {
            context: format!(
                "{}: controller = {}",
                path.display(),
                raw.controller.display()
            ),
            error,
        })?;

        if raw.axes.is_empty() {
            return Err(bad(
                "axes",
                "{}".into(),
                format!(
                    "at least one axis, among the {} family's weights {}",
                    fam.name(),
                    fam.weight_names()
                ),
            ));
        }
        let mut axes = Vec::with_capacity(raw.axes.len());
        for (name, value) in &raw.axes {
            let key = format!("axes.{name}");
            if !fam.accepts(name) {
                return Err(bad(
                    &key,
                    value.to_string(),
                    format!(
                        "not a weight of the {} family; its weights are {}",
                        fam.name(),
                        fam.weight_names()
                    ),
                ));
            }
            let values =
                axis_values(value).map_err(|allowed| bad(&key, value.to_string(), allowed))?;
            axes.push(Axis {
                name: name.clone(),
                values,
            });
        }
        let n = axes
            .iter()
            .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
            .filter(|&n| n <= MAX_CANDIDATES);
        if n.is_none() {
            return Err(bad(
                "axes",
                axes.iter()
                    .map(|a| a.values.len().to_string())
                    .collect::<Vec<_>>()
                    .join(" x "),
                format!("at most {MAX_CANDIDATES} candidates"),
            ));
        }

        if raw.cases.is_empty() {
            return Err(bad("cases", "[]".into(), "at least one [[cases]]".into()));
        }
        let mut cases: Vec<Case> = Vec::with_capacity(raw.cases.len());
        for (i, rc) in raw.cases.iter().enumerate() {
            let case = resolve_case(path, &base_dir, i, rc, &plant)?;
            if cases.iter().any(|c| c.name == case.name) {
                return Err(bad(
                    &format!("cases[{i}].name"),
                    format!("{:?}", case.name),
                    "a name no other case has (give `name` to tell cases of one scenario apart)"
                        .into(),
                ));
            }
            cases.push(case);
        }

        let mut plan = Plan {
            path: path.to_path_buf(),
            name: raw.name,
            description: raw.description,
            family: fam,
            axes,
            cases,
            dtl_allowance: raw.dtl_allowance,
            plant,
            controller,
            schedule,
            hash: String::new(),
        };
        // Every candidate checked before any run, in parallel; the error
        // reported is the lowest index's.
        let bad = (0..plan.n_candidates())
            .into_par_iter()
            .map(|i| plan.check_candidate(&plan.candidate(i)))
            .find_first(Result::is_err);
        if let Some(e) = bad {
            e?;
        }
        plan.hash = plan.identity_hash();
        Ok(plan)
    }

    /// Runs of one car over the training set: the roads of every case (one
    /// per seed of a case with `seeds`, else one).
    pub fn runs_per_car(&self) -> usize {
        self.cases.iter().map(|c| c.roads.len()).sum()
    }

    /// Number of candidates (the product of the axes' lengths).
    pub fn n_candidates(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// Candidate `index` (< [`Plan::n_candidates`]): the last axis varies
    /// fastest.
    ///
    /// # Panics
    /// If `index` is out of range.
    pub fn candidate(&self, index: usize) -> Candidate {
        assert!(
            index < self.n_candidates(),
            "candidate {index} of a plan with {}",
            self.n_candidates()
        );
        let mut rest = index;
        let mut weights = BTreeMap::new();
        for a in self.axes.iter().rev() {
            let n = a.values.len();
            weights.insert(a.name.clone(), a.values[rest % n]);
            rest /= n;
        }
        Candidate { index, weights }
    }

    /// The controller of `candidate` (designed on the nominal plant).
    pub fn controller_of(&self, candidate: &Candidate) -> Result<Config, TuneError> {
        self.family
            .controller(&candidate.weights, &self.plant, &self.controller)
            .map_err(|e| self.candidate_error(candidate, e))
    }

    /// Whether the family accepts `candidate` ([`Family::check`]).
    pub fn check_candidate(&self, candidate: &Candidate) -> Result<(), TuneError> {
        self.family
            .check(&candidate.weights, &self.plant, &self.controller)
            .map_err(|e| self.candidate_error(candidate, e))
    }

    fn candidate_error(&self, candidate: &Candidate, e: TuneError) -> TuneError {
        TuneError::Controller {
            index: candidate.index,
            weights: family::describe(&candidate.weights),
            plan: self.path.clone(),
            error: Box::new(e),
        }
    }

    /// The identity hashed into [`Plan::hash`], as JSON.
    pub fn identity(&self) -> serde_json::Value {
        let mut id = serde_json::json!({
            "name": self.name,
            "family": self.family.name(),
            "dtl_allowance": self.dtl_allowance,
            "axes": self.axes,
            "cases": self.cases.iter().map(|c| serde_json::json!({
                "name": c.name,
                "scenario": c.scenario,
                "payload_kg": c.payload_kg,
                "plant": c.plant,
            })).collect::<Vec<_>>(),
            "controller": self.controller.raw,
        });
        // Keys only where a plan has them, so the identity of a plan
        // without them is what it was before they existed.
        for (i, c) in self.cases.iter().enumerate() {
            if let Some(l) = &c.limit {
                id["cases"][i]["limit"] = serde_json::json!(l);
            }
            if let Some(s) = &c.seeds {
                id["cases"][i]["seeds"] = serde_json::json!(s);
            }
        }
        if let Some(s) = &self.schedule {
            id["schedule"] = serde_json::json!(s);
        }
        id
    }

    fn identity_hash(&self) -> String {
        fnv1a_hex(self.identity().to_string().as_bytes())
    }
}

/// The values of an axis written as a list or as `{ log_from, log_to, n }`;
/// on error, what is allowed.
fn axis_values(v: &toml::Value) -> Result<Vec<f64>, String> {
    let num = |v: &toml::Value| match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    let values = match v {
        toml::Value::Array(items) => items
            .iter()
            .map(|x| num(x).filter(|f| f.is_finite()))
            .collect::<Option<Vec<f64>>>()
            .ok_or("a list of finite numbers, or { log_from, log_to, n }")?,
        toml::Value::Table(t) => {
            if let Some(k) = t
                .keys()
                .find(|k| !matches!(k.as_str(), "log_from" | "log_to" | "n"))
            {
                return Err(format!(
                    "unknown key `{k}`: a log-spaced axis is {{ log_from, log_to, n }}"
                ));
            }
            let get = |k: &str| {
                t.get(k).ok_or_else(|| {
                    format!("`{k}` is missing: a log-spaced axis is {{ log_from, log_to, n }}")
                })
            };
            let from = num(get("log_from")?).ok_or("log_from must be a number")?;
            let to = num(get("log_to")?).ok_or("log_to must be a number")?;
            let n = match get("n")? {
                toml::Value::Integer(n) => *n,
                _ => return Err("n must be an integer".into()),
            };
            if !(from.is_finite() && from > 0.0 && to.is_finite() && to > 0.0) {
                return Err("log_from and log_to must be finite and > 0".into());
            }
            if !(1..=MAX_AXIS_VALUES as i64).contains(&n) {
                return Err(format!("n must be 1 to {MAX_AXIS_VALUES}"));
            }
            if n == 1 && from != to {
                return Err("n = 1 needs log_from = log_to".into());
            }
            let n = n as usize;
            (0..n)
                .map(|i| {
                    if i == 0 {
                        from
                    } else if i == n - 1 {
                        to
                    } else {
                        round_sig(from * (to / from).powf(i as f64 / (n - 1) as f64))
                    }
                })
                .collect()
        }
        _ => return Err("a list of finite numbers, or { log_from, log_to, n }".into()),
    };
    if values.is_empty() {
        return Err("at least one value (an empty axis has no candidates)".into());
    }
    for (i, a) in values.iter().enumerate() {
        if values[..i].contains(a) {
            return Err(format!("{a} appears twice (each value once)"));
        }
    }
    Ok(values)
}

/// `v` rounded to 12 significant digits (a log axis's inner values read
/// as written, `0.48` rather than `0.4800000000000001`).
fn round_sig(v: f64) -> f64 {
    format!("{v:.11e}").parse().unwrap_or(v)
}

/// Resolve case `i` of the plan at `path`: its scenario with the overrides,
/// its road and its plant.
fn resolve_case(
    path: &Path,
    base_dir: &Path,
    i: usize,
    rc: &RawCase,
    plant: &PlantParams,
) -> Result<Case, TuneError> {
    let bad = |key: &str, value: String, allowed: &str| TuneError::Invalid {
        path: path.to_path_buf(),
        key: format!("cases[{i}].{key}"),
        value,
        allowed: allowed.to_string(),
    };
    let mut scenario = Scenario::load(&base_dir.join(&rc.scenario))?;
    if scenario.car == Car::Full {
        return Err(bad(
            "scenario",
            rc.scenario.display().to_string(),
            "a quarter-car scenario: the tuner runs the quarter car, and this one says car = \"full\"",
        ));
    }
    if let Some(v) = rc.speed_m_s {
        if !(v.is_finite() && v > 0.0 && v <= 70.0) {
            return Err(bad(
                "speed_m_s",
                v.to_string(),
                "more than 0, at most 70 m/s",
            ));
        }
        scenario.speed_m_s = v;
    }
    if let Some(d) = rc.duration_s {
        if !(d.is_finite() && d > 0.0) {
            return Err(bad("duration_s", d.to_string(), "a finite cap > 0 s"));
        }
        scenario.duration_s = scenario.duration_s.min(d);
        if let Some(p) = &scenario.payload {
            if p.start_s >= scenario.duration_s {
                return Err(bad(
                    "duration_s",
                    d.to_string(),
                    "a cap after the scenario's payload step (payload.start_s)",
                ));
            }
        }
    }
    let payload_kg = rc.payload_kg.unwrap_or(0.0);
    if !(payload_kg.is_finite() && payload_kg.abs() <= 300.0) {
        return Err(bad("payload_kg", payload_kg.to_string(), "-300 to 300 kg"));
    }
    let mut name = rc.name.clone().unwrap_or_else(|| {
        let mut n = scenario.name.clone();
        if let Some(v) = rc.speed_m_s {
            n.push_str(&format!("@{v}m/s"));
        }
        if payload_kg != 0.0 {
            n.push_str(&format!("{payload_kg:+}kg"));
        }
        n
    });
    if name.trim().is_empty() {
        return Err(bad("name", "\"\"".into(), "a non-empty name"));
    }
    name = name.trim().to_string();
    let context = format!("{}: case `{name}`", path.display());
    let plant = with_payload(plant, payload_kg, &context)?;
    let seeds = match &rc.seeds {
        None => None,
        Some(v) => Some(
            case_seeds(v, &scenario)
                .map_err(|(value, why)| bad("seeds", value, &format!("{why} (case `{name}`)")))?,
        ),
    };
    let build = |seed: Option<u64>, scenario: Scenario| {
        let road = scenario
            .road(plant.tyre.radius_m)
            .map_err(|error| TuneError::Road {
                context: match seed {
                    Some(s) => format!("{context}, seed {s}"),
                    None => context.clone(),
                },
                error,
            })?;
        Ok(CaseRoad {
            seed,
            scenario,
            road,
        })
    };
    let roads = match &seeds {
        None => vec![build(None, scenario.clone())?],
        Some(set) => set
            .seeds()
            .par_iter()
            .map(|&seed| {
                let s = roads::with_seed(&scenario, seed)
                    .map_err(|e| bad("seeds", set.to_string(), &format!("{e} (case `{name}`)")))?;
                build(Some(seed), s)
            })
            .collect::<Result<Vec<CaseRoad>, TuneError>>()?,
    };
    let limit = match &rc.limit {
        None => None,
        Some(l) => {
            if !["passive", "hydro-neutral"].contains(&l.against.as_str()) {
                return Err(bad(
                    "limit.against",
                    format!("{:?}", l.against),
                    "\"passive\" or \"hydro-neutral\"",
                ));
            }
            if !(l.ratio.is_finite() && l.ratio > 0.0) {
                return Err(bad(
                    "limit.ratio",
                    l.ratio.to_string(),
                    "a finite ratio > 0 (1.10: at most 10 % worse than the reference)",
                ));
            }
            let all = METRICS.map(Metric::name).join(", ");
            let metrics = match &l.metrics {
                None => METRICS.to_vec(),
                Some(names) if names.is_empty() => {
                    return Err(bad("limit.metrics", "[]".into(), &format!("some of {all}")))
                }
                Some(names) => names
                    .iter()
                    .map(|n| {
                        Metric::from_name(n).ok_or_else(|| {
                            bad("limit.metrics", format!("{n:?}"), &format!("some of {all}"))
                        })
                    })
                    .collect::<Result<Vec<_>, _>>()?,
            };
            Some(Limit {
                against: l.against.clone(),
                ratio: l.ratio,
                metrics,
            })
        }
    };
    Ok(Case {
        name,
        scenario,
        seeds,
        roads,
        payload_kg,
        plant,
        limit,
    })
}

/// The seeds of a case's `seeds = v` on `scenario`; on error, the value as
/// written and why it is refused.
fn case_seeds(v: &toml::Value, scenario: &Scenario) -> Result<SeedSet, (String, String)> {
    let spec = match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        other => {
            return Err((
                other.to_string(),
                "a seed spec as a string, seeds N or ranges A-B comma-separated (\"2-25\", \"2,5,9\"), or one seed as an integer".into(),
            ))
        }
    };
    let written = v.to_string();
    roads::check(scenario).map_err(|e| (written.clone(), e.to_string()))?;
    let too_many = |count: String| {
        format!("at most {MAX_CASE_SEEDS} seeds per case ({count} given): each seed is a run of the case for every candidate")
    };
    let set = spec.parse::<SeedSet>().map_err(|e| {
        let why = match e {
            RoadsError::TooMany { count, .. } => too_many(format!("{count} or more")),
            e => e.to_string(),
        };
        (written.clone(), why)
    })?;
    if set.len() > MAX_CASE_SEEDS {
        return Err((written, too_many(set.len().to_string())));
    }
    Ok(set)
}

/// `plant` carrying `payload_kg` more sprung mass, validated (`context`
/// names it in errors: the static pressures change with the load).
pub fn with_payload(
    plant: &PlantParams,
    payload_kg: f64,
    context: &str,
) -> Result<PlantParams, TuneError> {
    let mut p = *plant;
    p.vehicle.m_s_kg += payload_kg;
    p.validate(context).map_err(|error| TuneError::Params {
        context: format!("{context} (sprung mass {} kg)", p.vehicle.m_s_kg),
        error,
    })?;
    Ok(p)
}
