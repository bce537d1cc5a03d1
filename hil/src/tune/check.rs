//! The robustness check of a design: the candidate's controller (designed
//! on the nominal plant) re-run on perturbed plants.
//!
//! Perturbations ([`PERTURBATIONS`]): the sprung mass ×0.8 and ×1.2 (before
//! a case's payload is added), accumulator B's gas precharge ×0.85 and
//! ×1.15, and accumulator A's likewise (only with `rod_accumulator = true`).
//! A perturbed plant must still be a valid one: a precharge at or above the
//! static gas pressure (an empty accumulator at rest) is an error naming
//! the perturbation, not a failed row.
//!
//! Per perturbation, on every case of the plan, the candidate and the
//! passive car under the **same** perturbation (the passive car has no
//! accumulator, so a precharge perturbation leaves it as it is); a case with
//! `seeds` runs all its roads and its metrics are the means over them, as
//! in the search ([`run_case`]):
//!
//! - **stable**: every run finished with finite metrics, no stop contact,
//!   and the stroke peak below the travel to the nearer stop;
//! - **gain kept** = Σ_cases (Wk_passive,p − Wk_p) / Σ_cases
//!   (Wk_passive,nominal − Wk_nominal): the share of the nominal reduction
//!   of the Wk rms against the passive car that is left on the perturbed
//!   plant, each against the passive car on the same plant;
//! - **pass**: stable and gain kept ≥ [`MIN_GAIN_KEPT`].
//!
//! The nominal row is computed the same way (its gain kept is 1 by
//! definition) and must be stable; a design with no nominal gain (≤ 0)
//! fails the check as a whole.
use super::eval::{run_case, CaseMetrics};
use super::plan::{with_payload, Plan};
use super::result::{PlanId, TuneResult};
use super::TuneError;
use crate::model::params::PlantParams;
use crate::scenario::Variant;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The least share of the nominal Wk gain a perturbed plant must keep.
pub const MIN_GAIN_KEPT: f64 = 0.5;
/// `format` of a check file.
pub const CHECK_FORMAT: &str = "hps-tune-check/1";

/// A plant perturbation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Perturbation {
    /// Its name in the table.
    pub name: &'static str,
    /// The plant parameter scaled.
    pub key: &'static str,
    /// The factor.
    pub factor: f64,
}

/// The perturbations checked, after the nominal plant.
pub const PERTURBATIONS: [Perturbation; 6] = [
    Perturbation {
        name: "sprung mass -20 %",
        key: "vehicle.m_s_kg",
        factor: 0.8,
    },
    Perturbation {
        name: "sprung mass +20 %",
        key: "vehicle.m_s_kg",
        factor: 1.2,
    },
    Perturbation {
        name: "precharge B -15 %",
        key: "accumulator_b.precharge_pa",
        factor: 0.85,
    },
    Perturbation {
        name: "precharge B +15 %",
        key: "accumulator_b.precharge_pa",
        factor: 1.15,
    },
    Perturbation {
        name: "precharge A -15 %",
        key: "accumulator_a.precharge_pa",
        factor: 0.85,
    },
    Perturbation {
        name: "precharge A +15 %",
        key: "accumulator_a.precharge_pa",
        factor: 1.15,
    },
];

/// The nominal plant as a perturbation.
pub const NOMINAL: Perturbation = Perturbation {
    name: "nominal",
    key: "-",
    factor: 1.0,
};

/// `plant` with `p` applied (unvalidated).
pub fn perturb(plant: &PlantParams, p: &Perturbation) -> PlantParams {
    let mut q = *plant;
    match p.key {
        "vehicle.m_s_kg" => q.vehicle.m_s_kg *= p.factor,
        "accumulator_b.precharge_pa" => q.accumulator_b.precharge_pa *= p.factor,
        "accumulator_a.precharge_pa" => q.accumulator_a.precharge_pa *= p.factor,
        _ => {}
    }
    q
}

/// One case of one row: the candidate and the passive car.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckCase {
    /// The case.
    pub case: String,
    /// The candidate's run.
    pub active: CaseMetrics,
    /// The passive car's run on the same perturbed plant.
    pub passive: CaseMetrics,
}

/// One row of the check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckRow {
    /// The perturbation's name.
    pub perturbation: String,
    /// The parameter scaled (`-` for the nominal row).
    pub key: String,
    /// The factor.
    pub factor: f64,
    /// Stable (see the module's documentation).
    pub stable: bool,
    /// Why not stable (empty when stable).
    pub unstable_because: Vec<String>,
    /// Σ (Wk_passive − Wk) over the cases, m/s².
    #[serde(with = "super::eval::nan_as_null")]
    pub wk_gain_m_s2: f64,
    /// The gain as a share of the nominal gain.
    #[serde(with = "super::eval::nan_as_null")]
    pub gain_kept: f64,
    /// Stable and gain kept ≥ [`MIN_GAIN_KEPT`].
    pub pass: bool,
    /// Per case.
    pub cases: Vec<CheckCase>,
}

/// The check's file (`check.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckReport {
    /// [`CHECK_FORMAT`].
    pub format: String,
    /// The plan.
    pub plan: PlanId,
    /// The candidate checked.
    pub candidate: usize,
    /// Its weights.
    pub weights: BTreeMap<String, f64>,
    /// [`MIN_GAIN_KEPT`].
    pub min_gain_kept: f64,
    /// The nominal row first, then one per perturbation.
    pub rows: Vec<CheckRow>,
    /// Every row passed and the nominal gain is positive.
    pub pass: bool,
}

/// Check `candidate` (default: the result's chosen one) of `plan`, whose
/// result `result` is.
pub fn check(
    plan: &Plan,
    result: &TuneResult,
    candidate: Option<usize>,
) -> Result<CheckReport, TuneError> {
    if result.plan.hash != plan.hash {
        return Err(TuneError::Mismatch(format!(
            "the result is of plan `{}` (hash {}), the plan file {} is `{}` (hash {})",
            result.plan.name,
            result.plan.hash,
            plan.path.display(),
            plan.name,
            plan.hash
        )));
    }
    let index = match candidate.or(result.chosen) {
        Some(i) => i,
        None => {
            return Err(TuneError::Mismatch(format!(
                "the result has no chosen candidate ({}: none qualifies); give --candidate I",
                result.rule
            )))
        }
    };
    if index >= plan.n_candidates() {
        return Err(TuneError::Candidate {
            index,
            message: format!("the plan has {} candidates", plan.n_candidates()),
        });
    }
    let cand = plan.candidate(index);
    let controller = plan.controller_of(&cand)?;
    let mut perts = vec![NOMINAL];
    perts.extend(
        PERTURBATIONS
            .iter()
            .filter(|p| plan.plant.rod_accumulator || p.key != "accumulator_a.precharge_pa"),
    );
    // The perturbed plant of every (perturbation, case), validated.
    let mut plants = Vec::with_capacity(perts.len());
    for p in &perts {
        let base = perturb(&plan.plant, p);
        let per_case = plan
            .cases
            .iter()
            .map(|c| {
                with_payload(
                    &base,
                    c.payload_kg,
                    &format!("perturbation `{}` of case `{}`", p.name, c.name),
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        plants.push(per_case);
    }
    let n_cases = plan.cases.len();
    let runs: Vec<Result<(CaseMetrics, CaseMetrics), TuneError>> = (0..perts.len() * n_cases)
        .into_par_iter()
        .map(|pair| {
            let (pi, ci) = (pair / n_cases, pair % n_cases);
            let (case, plant) = (&plan.cases[ci], &plants[pi][ci]);
            Ok((
                run_case(case, plant, &controller, Variant::Active, &|| {})?,
                run_case(case, plant, &plan.controller, Variant::Passive, &|| {})?,
            ))
        })
        .collect();
    let mut runs = runs.into_iter();
    let mut rows: Vec<CheckRow> = Vec::with_capacity(perts.len());
    let mut nominal_gain = f64::NAN;
    for (pi, p) in perts.iter().enumerate() {
        let mut cases = Vec::with_capacity(n_cases);
        let mut why = Vec::new();
        for (ci, case) in plan.cases.iter().enumerate() {
            let (active, passive) = runs.next().expect("one run per pair")?;
            let plant = &plants[pi][ci];
            let travel = (plant.stops.s_max_m - controller.core.setpoint_m)
                .min(controller.core.setpoint_m - plant.stops.s_min_m);
            if !active.finite() || !passive.finite() {
                why.push(format!("{}: non-finite metrics", case.name));
            } else if active.stop_contact_s > 0.0 {
                why.push(format!(
                    "{}: {:.3} s on an end stop",
                    case.name, active.stop_contact_s
                ));
            } else if active.stroke_peak_m >= travel {
                why.push(format!(
                    "{}: stroke peak {:.1} mm reaches the travel {:.1} mm",
                    case.name,
                    active.stroke_peak_m * 1e3,
                    travel * 1e3
                ));
            }
            cases.push(CheckCase {
                case: case.name.clone(),
                active,
                passive,
            });
        }
        let gain: f64 = cases
            .iter()
            .map(|c| c.passive.wk_rms_m_s2 - c.active.wk_rms_m_s2)
            .sum();
        if pi == 0 {
            nominal_gain = gain;
        }
        let kept = if nominal_gain.is_finite() && nominal_gain > 0.0 {
            gain / nominal_gain
        } else {
            f64::NAN
        };
        let stable = why.is_empty();
        rows.push(CheckRow {
            perturbation: p.name.into(),
            key: p.key.into(),
            factor: p.factor,
            stable,
            unstable_because: why,
            wk_gain_m_s2: gain,
            gain_kept: kept,
            pass: stable && kept >= MIN_GAIN_KEPT,
            cases,
        });
    }
    let pass = nominal_gain > 0.0 && rows.iter().all(|r| r.pass);
    Ok(CheckReport {
        format: CHECK_FORMAT.into(),
        plan: result.plan.clone(),
        candidate: index,
        weights: cand.weights,
        min_gain_kept: MIN_GAIN_KEPT,
        rows,
        pass,
    })
}

/// The check as a table (one line per row, then the verdict).
pub fn table(r: &CheckReport) -> String {
    let mut s = format!(
        "robustness of candidate {} ({}) of plan `{}`\n{:<20} {:>7} {:>12} {:>10} {:>6}  {}\n",
        r.candidate,
        super::family::describe(&r.weights),
        r.plan.name,
        "perturbation",
        "stable",
        "Wk gain m/s²",
        "gain kept",
        "pass",
        "why not stable"
    );
    for row in &r.rows {
        s.push_str(&format!(
            "{:<20} {:>7} {:>12.4} {:>10.3} {:>6}  {}\n",
            row.perturbation,
            if row.stable { "yes" } else { "NO" },
            row.wk_gain_m_s2,
            row.gain_kept,
            if row.pass { "ok" } else { "FAIL" },
            row.unstable_because.join("; ")
        ));
    }
    let nominal = r.rows.first().map_or(f64::NAN, |n| n.wk_gain_m_s2);
    s.push_str(&if r.pass {
        format!(
            "pass: stable under every perturbation, at least {:.0} % of the nominal Wk gain kept\n",
            r.min_gain_kept * 100.0
        )
    } else if nominal.is_nan() || nominal <= 0.0 {
        format!("FAIL: no nominal Wk gain over the passive car ({nominal:.4} m/s²)\n")
    } else {
        format!(
            "FAIL: not stable, or less than {:.0} % of the nominal Wk gain kept, under some perturbation\n",
            r.min_gain_kept * 100.0
        )
    });
    s
}
