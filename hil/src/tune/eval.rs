//! Running a plan: every (candidate, case) pair of one shard on the
//! nonlinear lockstep simulation, in parallel, and the passive car once per
//! case as the reference of the ratios.
//!
//! A case with `seeds` runs every one of its roads, in seed order, and its
//! metrics are the mean over the seeds of each field ([`run_case`], the one
//! path every car of a case goes through: candidates, baselines and the
//! robustness check).
//!
//! Each run is sequential and deterministic; rayon only spreads the runs
//! over threads and the results are collected in (candidate, case) order,
//! so a result does not depend on the thread count or on the shard it was
//! evaluated in. Non-finite metrics (a run that blew up) are stored as NaN
//! (`null` in JSON) and make the candidate infeasible.
use super::plan::{Candidate, Case, CaseRoad, Plan};
use super::TuneError;
use crate::bench::Record;
use crate::scenario::Variant;
use crate::sim;
use hps::config::Config;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};

/// `f64` in JSON with NaN as `null` (serde_json writes non-finite numbers
/// as `null` but does not read them back).
pub mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Write `v`, `null` if it is not finite.
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    /// Read a number, `null` as NaN.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// `v` if finite, else NaN (one non-finite value, so a result read back
/// from JSON is the one written).
fn finite_or_nan(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        f64::NAN
    }
}

/// The metrics of one run the tuner compares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseMetrics {
    /// Wk-weighted rms body acceleration, m/s².
    #[serde(with = "nan_as_null")]
    pub wk_rms_m_s2: f64,
    /// Dynamic tyre load, rms / static load.
    #[serde(with = "nan_as_null")]
    pub dtl_rms: f64,
    /// Peak |stroke − setpoint|, m.
    #[serde(with = "nan_as_null")]
    pub stroke_peak_m: f64,
    /// Time the stroke spent beyond an end stop (in contact with it), s.
    #[serde(with = "nan_as_null")]
    pub stop_contact_s: f64,
    /// Time with the tyre off the road, s.
    #[serde(with = "nan_as_null")]
    pub liftoff_s: f64,
    /// Peak |body acceleration|, m/s².
    #[serde(with = "nan_as_null")]
    pub peak_body_accel_m_s2: f64,
    /// Vibration dose value of the Wk-weighted body acceleration, m/s^1.75.
    #[serde(with = "nan_as_null")]
    pub vdv_m_s175: f64,
    /// Peak |body displacement|, m.
    #[serde(with = "nan_as_null")]
    pub peak_body_disp_m: f64,
    /// Rms body displacement, m.
    #[serde(with = "nan_as_null")]
    pub rms_body_disp_m: f64,
}

/// Lift-off within this much of a limit counts as within it (two samples
/// of the 1 kHz corner sensor: a few milliseconds of lift-off over a run
/// are noise, and a ratio of them says nothing).
pub const LIFTOFF_SLACK_S: f64 = 0.002;

impl CaseMetrics {
    /// Whether every value is finite.
    pub fn finite(&self) -> bool {
        METRICS.iter().all(|m| m.of(self).is_finite()) && self.stop_contact_s.is_finite()
    }

    /// Every field, mutably (destructured, so a new field is a compile
    /// error here rather than a field [`CaseMetrics::mean`] forgets).
    fn fields_mut(&mut self) -> [&mut f64; 9] {
        let CaseMetrics {
            wk_rms_m_s2,
            dtl_rms,
            stroke_peak_m,
            stop_contact_s,
            liftoff_s,
            peak_body_accel_m_s2,
            vdv_m_s175,
            peak_body_disp_m,
            rms_body_disp_m,
        } = self;
        [
            wk_rms_m_s2,
            dtl_rms,
            stroke_peak_m,
            stop_contact_s,
            liftoff_s,
            peak_body_accel_m_s2,
            vdv_m_s175,
            peak_body_disp_m,
            rms_body_disp_m,
        ]
    }

    /// The mean of each field over `runs`, summed in their order (NaN where
    /// a run's value is NaN); one run's mean is that run, bit for bit.
    /// `None` if `runs` is empty.
    pub fn mean(runs: &[CaseMetrics]) -> Option<CaseMetrics> {
        let (first, rest) = runs.split_first()?;
        let mut sum = first.clone();
        for r in rest {
            let mut r = r.clone();
            for (s, v) in sum.fields_mut().into_iter().zip(r.fields_mut()) {
                *s += *v;
            }
        }
        let n = runs.len() as f64;
        for s in sum.fields_mut() {
            *s = finite_or_nan(*s / n);
        }
        Some(sum)
    }
}

/// A ride metric a case's limit may bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// [`CaseMetrics::wk_rms_m_s2`].
    WkRms,
    /// [`CaseMetrics::peak_body_accel_m_s2`].
    PeakBodyAccel,
    /// [`CaseMetrics::vdv_m_s175`].
    Vdv,
    /// [`CaseMetrics::peak_body_disp_m`].
    PeakBodyDisp,
    /// [`CaseMetrics::rms_body_disp_m`].
    RmsBodyDisp,
    /// [`CaseMetrics::stroke_peak_m`].
    StrokePeak,
    /// [`CaseMetrics::dtl_rms`].
    DtlRms,
    /// [`CaseMetrics::liftoff_s`].
    Liftoff,
}

/// Every [`Metric`], in the order of the README's tables.
pub const METRICS: [Metric; 8] = [
    Metric::WkRms,
    Metric::PeakBodyAccel,
    Metric::Vdv,
    Metric::PeakBodyDisp,
    Metric::RmsBodyDisp,
    Metric::StrokePeak,
    Metric::DtlRms,
    Metric::Liftoff,
];

impl Metric {
    /// Its name in plans and results.
    pub fn name(self) -> &'static str {
        match self {
            Metric::WkRms => "wk_rms",
            Metric::PeakBodyAccel => "peak_body_accel",
            Metric::Vdv => "vdv",
            Metric::PeakBodyDisp => "peak_body_disp",
            Metric::RmsBodyDisp => "rms_body_disp",
            Metric::StrokePeak => "stroke_peak",
            Metric::DtlRms => "dtl_rms",
            Metric::Liftoff => "liftoff",
        }
    }

    /// The metric of `name`.
    pub fn from_name(name: &str) -> Option<Metric> {
        METRICS.iter().copied().find(|m| m.name() == name)
    }

    /// Its value in `m`.
    pub fn of(self, m: &CaseMetrics) -> f64 {
        match self {
            Metric::WkRms => m.wk_rms_m_s2,
            Metric::PeakBodyAccel => m.peak_body_accel_m_s2,
            Metric::Vdv => m.vdv_m_s175,
            Metric::PeakBodyDisp => m.peak_body_disp_m,
            Metric::RmsBodyDisp => m.rms_body_disp_m,
            Metric::StrokePeak => m.stroke_peak_m,
            Metric::DtlRms => m.dtl_rms,
            Metric::Liftoff => m.liftoff_s,
        }
    }

    /// How far `value` is from `ratio` times the reference `reference`, as a
    /// ratio (≤ `ratio`: within). Lift-off within [`LIFTOFF_SLACK_S`] of the
    /// limit counts as at it; a zero reference with a zero value is 0.
    pub fn ratio(self, value: f64, reference: f64, ratio: f64) -> f64 {
        let slack = if self == Metric::Liftoff {
            LIFTOFF_SLACK_S
        } else {
            0.0
        };
        if value <= ratio * reference + slack {
            if reference > 0.0 {
                (value / reference).min(ratio)
            } else {
                0.0
            }
        } else if reference > 0.0 {
            value / reference
        } else {
            f64::INFINITY
        }
    }
}

/// A case's limit (a plan's `[cases.limit]`): every named metric at most
/// `ratio` times the reference car's on the same case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limit {
    /// The reference car: `passive` or `hydro-neutral`.
    pub against: String,
    /// The largest ratio allowed.
    pub ratio: f64,
    /// The metrics bounded.
    pub metrics: Vec<Metric>,
}

/// A candidate's run of one case, with its ratios to the passive car.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseResult {
    /// The case's name.
    pub case: String,
    /// The run's metrics.
    pub metrics: CaseMetrics,
    /// Wk rms / the passive car's.
    #[serde(with = "nan_as_null")]
    pub wk_ratio: f64,
    /// DTL rms / the passive car's.
    #[serde(with = "nan_as_null")]
    pub dtl_ratio: f64,
    /// With a limit: the worst of its metrics against the reference (as
    /// [`Metric::ratio`]) and which it is; the candidate is infeasible if
    /// it is above the limit's ratio.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<LimitResult>,
}

/// How a case's run stands against its limit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitResult {
    /// The worst metric's ratio to the reference.
    #[serde(with = "nan_as_null")]
    pub worst_ratio: f64,
    /// The worst metric.
    pub worst: Metric,
    /// Whether every metric is within the limit.
    pub within: bool,
}

/// A candidate's numbers over the whole training set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aggregate {
    /// Mean over the cases of the Wk ratio.
    #[serde(with = "nan_as_null")]
    pub wk_ratio: f64,
    /// Mean over the cases of the DTL ratio.
    #[serde(with = "nan_as_null")]
    pub dtl_ratio: f64,
    /// Largest stroke peak of any case, m.
    #[serde(with = "nan_as_null")]
    pub stroke_peak_m: f64,
    /// Stop contact time summed over the cases, s.
    #[serde(with = "nan_as_null")]
    pub stop_contact_s: f64,
    /// Lift-off time summed over the cases, s.
    #[serde(with = "nan_as_null")]
    pub liftoff_s: f64,
    /// Every metric finite and no stop contact: only feasible candidates
    /// enter the Pareto set.
    pub feasible: bool,
}

impl Aggregate {
    /// The aggregate of `cases` (NaN as soon as one value is NaN).
    pub fn of(cases: &[CaseResult]) -> Aggregate {
        let n = cases.len() as f64;
        let nan_max = |a: f64, b: f64| {
            if a.is_nan() || b.is_nan() {
                f64::NAN
            } else {
                a.max(b)
            }
        };
        let wk_ratio = finite_or_nan(cases.iter().map(|c| c.wk_ratio).sum::<f64>() / n);
        let dtl_ratio = finite_or_nan(cases.iter().map(|c| c.dtl_ratio).sum::<f64>() / n);
        let stroke_peak_m = cases
            .iter()
            .map(|c| c.metrics.stroke_peak_m)
            .fold(0.0, nan_max);
        let stop_contact_s = finite_or_nan(cases.iter().map(|c| c.metrics.stop_contact_s).sum());
        let liftoff_s = finite_or_nan(cases.iter().map(|c| c.metrics.liftoff_s).sum());
        let feasible = !cases.is_empty()
            && cases.iter().all(|c| c.metrics.finite())
            && cases
                .iter()
                .all(|c| c.limit.as_ref().is_none_or(|l| l.within))
            && wk_ratio.is_finite()
            && dtl_ratio.is_finite()
            && stop_contact_s == 0.0;
        Aggregate {
            wk_ratio,
            dtl_ratio,
            stroke_peak_m,
            stop_contact_s,
            liftoff_s,
            feasible,
        }
    }
}

/// One evaluated candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CandidateResult {
    /// Its index in the plan.
    pub index: usize,
    /// Its weights.
    pub weights: BTreeMap<String, f64>,
    /// One entry per case, in the plan's order.
    pub cases: Vec<CaseResult>,
    /// Over the training set.
    pub aggregate: Aggregate,
}

/// The passive car's run of one case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Baseline {
    /// The case's name.
    pub case: String,
    /// The case's seeds (`seeds = "..."`), whose mean the metrics are;
    /// absent for a case without (one road, the scenario's own).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seeds: Option<Vec<u64>>,
    /// The passive car's metrics.
    pub metrics: CaseMetrics,
    /// The hydro-neutral car's, for a case whose limit is against it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub neutral: Option<CaseMetrics>,
}

/// One slice of a plan: candidates with `index % count == k`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    /// This slice, 0 ≤ k < count.
    pub k: usize,
    /// Number of slices.
    pub count: usize,
}

impl Shard {
    /// The whole plan.
    pub const WHOLE: Shard = Shard { k: 0, count: 1 };

    /// Whether candidate `index` is in this shard.
    pub fn holds(&self, index: usize) -> bool {
        index % self.count == self.k
    }
}

impl std::str::FromStr for Shard {
    type Err = TuneError;

    /// `K/N` with 0 ≤ K < N.
    fn from_str(s: &str) -> Result<Shard, TuneError> {
        let bad = |allowed: String| TuneError::Shard {
            value: s.to_string(),
            allowed,
        };
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| bad("expected K/N (this task's slice K of N, e.g. 0/4)".into()))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| bad(format!("K = {k:?} is not a whole number ≥ 0")))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| bad(format!("N = {n:?} is not a whole number ≥ 1")))?;
        if n == 0 {
            return Err(bad("N must be at least 1".into()));
        }
        if k >= n {
            return Err(bad(format!(
                "K must be below N: the slices of {n} are 0/{n} to {}/{n}",
                n - 1
            )));
        }
        Ok(Shard { k, count: n })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.count)
    }
}

/// What [`evaluate`] produced: the passive baselines and this shard's
/// candidates, in index order.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// One per case.
    pub baselines: Vec<Baseline>,
    /// The shard's candidates.
    pub candidates: Vec<CandidateResult>,
}

/// Time beyond an end stop in `records` (one every `dt_s`), s.
pub fn stop_contact_s(records: &[Record], dt_s: f64, s_min_m: f64, s_max_m: f64) -> f64 {
    let n = records
        .iter()
        .filter(|r| r.truth.stroke_m < s_min_m || r.truth.stroke_m > s_max_m)
        .count();
    n as f64 * dt_s
}

/// Run `case` with `variant` under `controller` on `plant` (the case's own
/// plant or a perturbed one): every road of the case in order, sequentially,
/// calling `tick` after each; the metrics are the mean over the roads of
/// each field ([`CaseMetrics::mean`]; a case without `seeds` has one road,
/// whose metrics they are).
pub fn run_case(
    case: &Case,
    plant: &crate::model::params::PlantParams,
    controller: &Config,
    variant: Variant,
    tick: &dyn Fn(),
) -> Result<CaseMetrics, TuneError> {
    let runs = case
        .roads
        .iter()
        .map(|r| {
            let m = run_road(case, r, plant, controller, variant);
            tick();
            m
        })
        .collect::<Result<Vec<CaseMetrics>, TuneError>>()?;
    CaseMetrics::mean(&runs).ok_or_else(|| TuneError::Run {
        case: case.name.clone(),
        message: "the case has no road".into(),
    })
}

/// One run of `case` on its road `road`.
fn run_road(
    case: &Case,
    road: &CaseRoad,
    plant: &crate::model::params::PlantParams,
    controller: &Config,
    variant: Variant,
) -> Result<CaseMetrics, TuneError> {
    let r = sim::run(&road.scenario, &road.road, plant, controller, variant).map_err(|e| {
        TuneError::Run {
            case: case.name.clone(),
            message: match road.seed {
                Some(seed) => format!("seed {seed}: {e}"),
                None => e.to_string(),
            },
        }
    })?;
    let m = &r.metrics;
    Ok(CaseMetrics {
        wk_rms_m_s2: finite_or_nan(m.wk_rms_m_s2),
        dtl_rms: finite_or_nan(m.dtl_rms),
        stroke_peak_m: finite_or_nan(m.stroke_peak_m),
        stop_contact_s: finite_or_nan(stop_contact_s(
            &r.records,
            plant.bench.sensor_period_s,
            plant.stops.s_min_m,
            plant.stops.s_max_m,
        )),
        liftoff_s: finite_or_nan(m.liftoff_s),
        peak_body_accel_m_s2: finite_or_nan(m.peak_body_accel_m_s2),
        vdv_m_s175: finite_or_nan(m.vdv_m_s175),
        peak_body_disp_m: finite_or_nan(m.peak_body_disp_m),
        rms_body_disp_m: finite_or_nan(m.rms_body_disp_m),
    })
}

/// The passive car on every case, checked to be a usable reference (Wk and
/// DTL finite and > 0); `tick` is called after each of its runs (one per
/// road of a case; the hydro-neutral reference's runs do not tick).
pub fn baselines(plan: &Plan, tick: &(dyn Fn() + Sync)) -> Result<Vec<Baseline>, TuneError> {
    type Runs = (
        Result<CaseMetrics, TuneError>,
        Option<Result<CaseMetrics, TuneError>>,
    );
    let runs: Vec<Runs> = plan
        .cases
        .par_iter()
        .map(|c| {
            let r = run_case(c, &c.plant, &plan.controller, Variant::Passive, tick);
            let neutral = c
                .limit
                .as_ref()
                .filter(|l| l.against == "hydro-neutral")
                .map(|_| run_case(c, &c.plant, &plan.controller, Variant::HydroNeutral, &|| {}));
            (r, neutral)
        })
        .collect();
    plan.cases
        .iter()
        .zip(runs)
        .map(|(c, (m, neutral))| {
            let m = m?;
            let neutral = neutral.transpose()?;
            for (what, v) in [("Wk rms", m.wk_rms_m_s2), ("DTL rms", m.dtl_rms)] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(TuneError::Baseline {
                        case: c.name.clone(),
                        message: format!(
                            "the passive car's {what} is {v}, not a reference for a ratio (a flat road without excitation?)"
                        ),
                    });
                }
            }
            Ok(Baseline {
                case: c.name.clone(),
                seeds: c.seeds.as_ref().map(|s| s.seeds().to_vec()),
                metrics: m,
                neutral,
            })
        })
        .collect()
}

/// How `m` stands against the limit `l` with the reference of `b`.
pub fn limit_result(l: &Limit, b: &Baseline, m: &CaseMetrics) -> LimitResult {
    let reference = match (l.against.as_str(), &b.neutral) {
        ("hydro-neutral", Some(n)) => n,
        _ => &b.metrics,
    };
    let mut worst = (f64::NEG_INFINITY, l.metrics[0]);
    for &metric in &l.metrics {
        let r = metric.ratio(metric.of(m), metric.of(reference), l.ratio);
        // NaN (a run that blew up) is the worst.
        let r = if r.is_nan() { f64::INFINITY } else { r };
        if r > worst.0 {
            worst = (r, metric);
        }
    }
    LimitResult {
        worst_ratio: finite_or_nan(worst.0),
        worst: worst.1,
        within: worst.0 <= l.ratio,
    }
}

/// A candidate's case results and aggregate from its runs and the baselines.
pub fn candidate_result(
    candidate: Candidate,
    plan: &Plan,
    baselines: &[Baseline],
    runs: Vec<CaseMetrics>,
) -> CandidateResult {
    let cases: Vec<CaseResult> = plan
        .cases
        .iter()
        .zip(baselines)
        .zip(runs)
        .map(|((c, b), m)| CaseResult {
            case: c.name.clone(),
            wk_ratio: finite_or_nan(m.wk_rms_m_s2 / b.metrics.wk_rms_m_s2),
            dtl_ratio: finite_or_nan(m.dtl_rms / b.metrics.dtl_rms),
            limit: c.limit.as_ref().map(|l| limit_result(l, b, &m)),
            metrics: m,
        })
        .collect();
    CandidateResult {
        index: candidate.index,
        weights: candidate.weights,
        aggregate: Aggregate::of(&cases),
        cases,
    }
}

/// Evaluate `shard` of `plan` on the current rayon pool. `progress(done,
/// total)` is called after every run of a road (from any thread): a case
/// with 24 seeds is 24 runs; `total` ([`Plan::runs_per_car`] per candidate
/// and for the passive car) counts the passive runs too.
pub fn evaluate(
    plan: &Plan,
    shard: Shard,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Evaluation, TuneError> {
    let candidates: Vec<Candidate> = (0..plan.n_candidates())
        .filter(|&i| shard.holds(i))
        .map(|i| plan.candidate(i))
        .collect();
    let total = plan.runs_per_car() * (candidates.len() + 1);
    let done = AtomicUsize::new(0);
    let tick = || {
        progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
    };

    let baselines = baselines(plan, &tick)?;

    // Each candidate's controller is built once, in its own task, and its
    // cases run as nested tasks (rayon balances both levels); results come
    // back in (candidate, case) order.
    let results: Vec<Result<CandidateResult, TuneError>> = candidates
        .into_par_iter()
        .map(|cand| {
            let cfg = plan.controller_of(&cand)?;
            let runs = plan
                .cases
                .par_iter()
                .map(|case| run_case(case, &case.plant, &cfg, Variant::Active, &tick))
                .collect::<Result<Vec<CaseMetrics>, TuneError>>()?;
            Ok(candidate_result(cand, plan, &baselines, runs))
        })
        .collect();
    let out = results
        .into_iter()
        .collect::<Result<Vec<CandidateResult>, TuneError>>()?;
    Ok(Evaluation {
        baselines,
        candidates: out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Metrics whose field `i` is `base + i`.
    fn metrics(base: f64) -> CaseMetrics {
        let mut m = CaseMetrics {
            wk_rms_m_s2: 0.0,
            dtl_rms: 0.0,
            stroke_peak_m: 0.0,
            stop_contact_s: 0.0,
            liftoff_s: 0.0,
            peak_body_accel_m_s2: 0.0,
            vdv_m_s175: 0.0,
            peak_body_disp_m: 0.0,
            rms_body_disp_m: 0.0,
        };
        for (i, f) in m.fields_mut().into_iter().enumerate() {
            *f = base + i as f64;
        }
        m
    }

    #[test]
    fn the_mean_of_runs_is_field_by_field_and_one_run_is_itself() {
        assert_eq!(CaseMetrics::mean(&[]), None);
        let mut one = metrics(0.1);
        one.liftoff_s = f64::NAN;
        let m = CaseMetrics::mean(std::slice::from_ref(&one)).unwrap();
        for (a, b) in m
            .clone()
            .fields_mut()
            .into_iter()
            .zip(one.clone().fields_mut())
        {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        let mut m = CaseMetrics::mean(&[metrics(1.0), metrics(2.0), metrics(6.0)]).unwrap();
        for (i, f) in m.fields_mut().into_iter().enumerate() {
            assert!((*f - (3.0 + i as f64)).abs() < 1e-12, "field {i}: {f}");
        }
        // A run that blew up makes the mean of its field NaN, not the others.
        let m = CaseMetrics::mean(&[metrics(1.0), one]).unwrap();
        assert!(m.liftoff_s.is_nan() && !m.finite());
        assert_eq!(m.wk_rms_m_s2, 0.55);
        assert_eq!(m.rms_body_disp_m, 8.55);
    }

    #[test]
    fn a_ratio_is_within_its_limit_and_lift_off_has_two_samples_of_slack() {
        let r = |m: Metric, v: f64, reference: f64| m.ratio(v, reference, 1.1);
        assert_eq!(r(Metric::DtlRms, 0.2, 0.25), 0.8);
        assert!((r(Metric::DtlRms, 0.3, 0.25) - 1.2).abs() < 1e-12);
        // 11 ms of lift-off against 9 ms: 9.9 ms plus 2 ms allowed.
        assert!(r(Metric::Liftoff, 0.011, 0.009) <= 1.1);
        assert!(r(Metric::Liftoff, 0.013, 0.009) > 1.1);
        // No lift-off in the reference: 2 ms allowed, more is infinitely worse.
        assert_eq!(r(Metric::Liftoff, 0.001, 0.0), 0.0);
        assert_eq!(r(Metric::Liftoff, 0.003, 0.0), f64::INFINITY);
        for m in METRICS {
            assert_eq!(Metric::from_name(m.name()), Some(m));
        }
    }
}
