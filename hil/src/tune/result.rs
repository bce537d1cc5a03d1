//! Shard and result files, the merge, the Pareto set and the chosen
//! candidate, and what `hps-tune` writes for a spreadsheet and for the eye.
//!
//! A **shard file** (`shard.json`, format [`SHARD_FORMAT`]) holds the plan's
//! identity, the shard (`k` of `count`), the passive baselines and the
//! shard's candidates. A **result file** (`result.json`, format
//! [`RESULT_FORMAT`]) holds every candidate in index order, the Pareto set
//! and the chosen candidate. An unsharded run goes through the same
//! [`merge`] as the shards of a sharded one (its single shard is `0/1`), so
//! the result of `hps-tune merge` over the shards of a plan is byte for
//! byte the result of the unsharded run. Neither file holds a time, a host
//! or a path: timings go to the log.
//!
//! **Pareto set**: the feasible candidates (every metric finite, no stop
//! contact) that no other feasible candidate dominates on (aggregate Wk
//! ratio, aggregate DTL ratio), both to be minimised; ordered by Wk ratio,
//! then DTL ratio, then index. **Chosen**: the member of the Pareto set
//! with the lowest Wk ratio whose DTL ratio is at most the plan's
//! `dtl_allowance` (the lowest index on a tie); none if no member is.
use super::eval::{Baseline, CandidateResult, Evaluation, Shard};
use super::plan::{Axis, Plan};
use super::TuneError;
use crate::plots;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// `format` of a shard file.
/// (2: the case metrics gained the peak acceleration, VDV and body
/// displacement, and a case its limit.)
pub const SHARD_FORMAT: &str = "hps-tune-shard/2";
/// `format` of a result file.
pub const RESULT_FORMAT: &str = "hps-tune-result/2";

/// What identifies a plan in shard and result files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanId {
    /// The plan's name.
    pub name: String,
    /// [`Plan::hash`].
    pub hash: String,
    /// The controller family.
    pub family: String,
    /// Number of candidates.
    pub candidates: usize,
    /// The axes, ordered by name.
    pub axes: Vec<Axis>,
    /// The cases' names, in the plan's order.
    pub cases: Vec<String>,
    /// The chosen candidate's largest DTL ratio.
    pub dtl_allowance: f64,
}

impl PlanId {
    /// The identity of `plan`.
    pub fn of(plan: &Plan) -> PlanId {
        PlanId {
            name: plan.name.clone(),
            hash: plan.hash.clone(),
            family: plan.family.name().to_string(),
            candidates: plan.n_candidates(),
            axes: plan.axes.clone(),
            cases: plan.cases.iter().map(|c| c.name.clone()).collect(),
            dtl_allowance: plan.dtl_allowance,
        }
    }

    /// The weights of candidate `index` (as [`Plan::candidate`] gives them).
    pub fn weights(&self, index: usize) -> BTreeMap<String, f64> {
        let mut rest = index;
        let mut w = BTreeMap::new();
        for a in self.axes.iter().rev() {
            let n = a.values.len().max(1);
            if let Some(&v) = a.values.get(rest % n) {
                w.insert(a.name.clone(), v);
            }
            rest /= n;
        }
        w
    }
}

/// A shard file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardFile {
    /// [`SHARD_FORMAT`].
    pub format: String,
    /// The plan.
    pub plan: PlanId,
    /// Which slice.
    pub shard: Shard,
    /// The passive car on each case.
    pub baselines: Vec<Baseline>,
    /// The slice's candidates, in index order.
    pub candidates: Vec<CandidateResult>,
}

impl ShardFile {
    /// The shard file of `evaluation`, shard `shard` of `plan`.
    pub fn new(plan: &Plan, shard: Shard, evaluation: Evaluation) -> ShardFile {
        ShardFile {
            format: SHARD_FORMAT.into(),
            plan: PlanId::of(plan),
            shard,
            baselines: evaluation.baselines,
            candidates: evaluation.candidates,
        }
    }
}

/// A result file: the whole plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TuneResult {
    /// [`RESULT_FORMAT`].
    pub format: String,
    /// The plan.
    pub plan: PlanId,
    /// The passive car on each case.
    pub baselines: Vec<Baseline>,
    /// Every candidate, in index order.
    pub candidates: Vec<CandidateResult>,
    /// Indices of the Pareto set, by Wk ratio.
    pub pareto: Vec<usize>,
    /// The chosen candidate's index.
    pub chosen: Option<usize>,
    /// How it was chosen, in words.
    pub rule: String,
}

/// The Pareto set of `points` `(index, wk_ratio, dtl_ratio)` (all
/// feasible, finite): the indices of the points no other point dominates,
/// ordered by Wk ratio, DTL ratio, index. Equal points are all kept.
pub fn pareto_set(points: &[(usize, f64, f64)]) -> Vec<usize> {
    let dominates = |a: &(usize, f64, f64), b: &(usize, f64, f64)| {
        a.1 <= b.1 && a.2 <= b.2 && (a.1 < b.1 || a.2 < b.2)
    };
    let mut front: Vec<&(usize, f64, f64)> = points
        .iter()
        .filter(|p| !points.iter().any(|q| dominates(q, p)))
        .collect();
    front.sort_by(|a, b| {
        a.1.total_cmp(&b.1)
            .then(a.2.total_cmp(&b.2))
            .then(a.0.cmp(&b.0))
    });
    front.into_iter().map(|p| p.0).collect()
}

/// The chosen member of `front` (indices into `candidates`, by Wk ratio):
/// the first with a DTL ratio ≤ `dtl_allowance`.
pub fn choose(
    candidates: &[CandidateResult],
    front: &[usize],
    dtl_allowance: f64,
) -> Option<usize> {
    front
        .iter()
        .copied()
        .find(|&i| candidates[i].aggregate.dtl_ratio <= dtl_allowance)
}

/// Join shard files (each with the file it came from, for messages) into
/// the plan's result: all from one plan, of one shard count, every shard
/// once, every candidate once.
pub fn merge(shards: &[(PathBuf, ShardFile)]) -> Result<TuneResult, TuneError> {
    let Some((first_path, first)) = shards.first() else {
        return Err(TuneError::Merge("no shard files given".into()));
    };
    let count = first.shard.count;
    let mut by_k: BTreeMap<usize, &PathBuf> = BTreeMap::new();
    for (path, s) in shards {
        if s.plan.hash != first.plan.hash || s.plan != first.plan {
            return Err(TuneError::Merge(format!(
                "{} is from plan `{}` (hash {}), {} from plan `{}` (hash {}): shards of one plan only",
                path.display(),
                s.plan.name,
                s.plan.hash,
                first_path.display(),
                first.plan.name,
                first.plan.hash
            )));
        }
        if s.shard.count != count {
            return Err(TuneError::Merge(format!(
                "{} is shard {} and {} is shard {}: one shard count for all",
                path.display(),
                s.shard,
                first_path.display(),
                first.shard
            )));
        }
        if let Some(other) = by_k.insert(s.shard.k, path) {
            return Err(TuneError::Merge(format!(
                "shard {} given twice: {} and {}",
                s.shard,
                other.display(),
                path.display()
            )));
        }
        if s.baselines != first.baselines {
            return Err(TuneError::Merge(format!(
                "{} and {} have different passive baselines: the runs were not the same program on the same plan",
                path.display(),
                first_path.display()
            )));
        }
    }
    let missing: Vec<String> = (0..count)
        .filter(|k| !by_k.contains_key(k))
        .map(|k| format!("{k}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(TuneError::Merge(format!(
            "shard {} missing (of {count})",
            missing.join(", ")
        )));
    }
    let n = first.plan.candidates;
    let mut slots: Vec<Option<CandidateResult>> = vec![None; n];
    for (path, s) in shards {
        for c in &s.candidates {
            let bad = |message: String| TuneError::File {
                path: path.clone(),
                message,
            };
            if c.index >= n {
                return Err(bad(format!(
                    "candidate {} is not in the plan (it has {n})",
                    c.index
                )));
            }
            if !s.shard.holds(c.index) {
                return Err(bad(format!(
                    "candidate {} does not belong to shard {}",
                    c.index, s.shard
                )));
            }
            if c.weights != first.plan.weights(c.index) {
                return Err(bad(format!(
                    "candidate {} has weights other than the plan's for it",
                    c.index
                )));
            }
            if c.cases.len() != first.plan.cases.len()
                || c.cases
                    .iter()
                    .zip(&first.plan.cases)
                    .any(|(r, n)| &r.case != n)
            {
                return Err(bad(format!(
                    "candidate {} does not have one result per case of the plan",
                    c.index
                )));
            }
            if slots[c.index].replace(c.clone()).is_some() {
                return Err(bad(format!("candidate {} appears twice", c.index)));
            }
        }
    }
    let absent: Vec<usize> = (0..n).filter(|&i| slots[i].is_none()).collect();
    if !absent.is_empty() {
        let shown: Vec<String> = absent.iter().take(10).map(|i| i.to_string()).collect();
        return Err(TuneError::Merge(format!(
            "{} candidate(s) missing from the shards: {}{}",
            absent.len(),
            shown.join(", "),
            if absent.len() > 10 { ", …" } else { "" }
        )));
    }
    let candidates: Vec<CandidateResult> = slots.into_iter().flatten().collect();
    let points: Vec<(usize, f64, f64)> = candidates
        .iter()
        .filter(|c| c.aggregate.feasible)
        .map(|c| (c.index, c.aggregate.wk_ratio, c.aggregate.dtl_ratio))
        .collect();
    let pareto = pareto_set(&points);
    let chosen = choose(&candidates, &pareto, first.plan.dtl_allowance);
    Ok(TuneResult {
        format: RESULT_FORMAT.into(),
        rule: format!(
            "the Pareto set's lowest aggregate Wk ratio with an aggregate DTL ratio <= {}",
            first.plan.dtl_allowance
        ),
        plan: first.plan.clone(),
        baselines: first.baselines.clone(),
        candidates,
        pareto,
        chosen,
    })
}

/// The JSON text of a file (pretty, newline-terminated).
pub fn to_json<T: Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).expect("tuner results serialise") + "\n"
}

fn write_file(path: &Path, text: &str) -> Result<(), TuneError> {
    std::fs::write(path, text).map_err(|error| TuneError::Io {
        path: path.to_path_buf(),
        what: "cannot write",
        error,
    })
}

fn create_dir(dir: &Path) -> Result<(), TuneError> {
    std::fs::create_dir_all(dir).map_err(|error| TuneError::Io {
        path: dir.to_path_buf(),
        what: "cannot create directory",
        error,
    })
}

/// Read a JSON file of `format`.
fn read_json<T: serde::de::DeserializeOwned>(path: &Path, format: &str) -> Result<T, TuneError> {
    let text = std::fs::read_to_string(path).map_err(|error| TuneError::Io {
        path: path.to_path_buf(),
        what: "cannot read",
        error,
    })?;
    let bad = |message: String| TuneError::File {
        path: path.to_path_buf(),
        message,
    };
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
    match v.get("format").and_then(|f| f.as_str()) {
        Some(f) if f == format => {}
        Some(f) => return Err(bad(format!("format is {f:?}, expected {format:?}"))),
        None => {
            return Err(bad(format!(
                "no `format` key: not an hps-tune {format} file"
            )))
        }
    }
    serde_json::from_value(v).map_err(|e| bad(format!("{e}")))
}

/// Read a shard file.
pub fn read_shard(path: &Path) -> Result<ShardFile, TuneError> {
    read_json(path, SHARD_FORMAT)
}

/// Read a result file.
pub fn read_result(path: &Path) -> Result<TuneResult, TuneError> {
    read_json(path, RESULT_FORMAT)
}

/// Write `DIR/shard.json`; returns its path.
pub fn write_shard(dir: &Path, shard: &ShardFile) -> Result<PathBuf, TuneError> {
    create_dir(dir)?;
    let path = dir.join("shard.json");
    write_file(&path, &to_json(shard))?;
    Ok(path)
}

/// The candidates as CSV: index, the weights, the aggregates, whether
/// feasible, on the Pareto set, chosen; with case limits in the plan also
/// the limits missed (`case:metric=ratio`, space-separated). Non-finite
/// values are empty cells.
pub fn candidates_csv(r: &TuneResult) -> String {
    let mut out = Vec::new();
    let names: Vec<&str> = r.plan.axes.iter().map(|a| a.name.as_str()).collect();
    let limits = r
        .candidates
        .iter()
        .any(|c| c.cases.iter().any(|k| k.limit.is_some()));
    let _ = writeln!(
        out,
        "index,{},wk_ratio,dtl_ratio,stroke_peak_m,stop_contact_s,liftoff_s,feasible,pareto,chosen{}",
        names.join(","),
        if limits { ",limits_missed" } else { "" }
    );
    let num = |v: f64| {
        if v.is_finite() {
            format!("{v}")
        } else {
            String::new()
        }
    };
    for c in &r.candidates {
        let a = &c.aggregate;
        let w: Vec<String> = names.iter().map(|n| num(c.weights[*n])).collect();
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{}",
            c.index,
            w.join(","),
            num(a.wk_ratio),
            num(a.dtl_ratio),
            num(a.stroke_peak_m),
            num(a.stop_contact_s),
            num(a.liftoff_s),
            a.feasible,
            r.pareto.contains(&c.index),
            r.chosen == Some(c.index)
        );
        if limits {
            let missed: Vec<String> = c
                .cases
                .iter()
                .filter_map(|k| {
                    let l = k.limit.as_ref().filter(|l| !l.within)?;
                    Some(format!(
                        "{}:{}={:.3}",
                        k.case,
                        l.worst.name(),
                        l.worst_ratio
                    ))
                })
                .collect();
            // Before the line's newline: the column closes the row.
            out.pop();
            let _ = writeln!(out, ",{}", missed.join(" "));
        }
    }
    String::from_utf8(out).expect("CSV is UTF-8")
}

/// Write `DIR/result.json`, `DIR/candidates.csv` and `DIR/pareto.svg`;
/// returns their paths.
pub fn write_result(dir: &Path, r: &TuneResult) -> Result<Vec<PathBuf>, TuneError> {
    create_dir(dir)?;
    let json = dir.join("result.json");
    write_file(&json, &to_json(r))?;
    let csv = dir.join("candidates.csv");
    write_file(&csv, &candidates_csv(r))?;
    let svg = dir.join("pareto.svg");
    let pt = |i: usize| {
        let a = &r.candidates[i].aggregate;
        (a.dtl_ratio, a.wk_ratio)
    };
    let feasible: Vec<(f64, f64)> = r
        .candidates
        .iter()
        .filter(|c| c.aggregate.feasible)
        .map(|c| pt(c.index))
        .collect();
    let mut front: Vec<(f64, f64)> = r.pareto.iter().map(|&i| pt(i)).collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    let infeasible = r.candidates.len() - feasible.len();
    let title = format!(
        "{}: {} candidates ({} infeasible), Pareto set of {}",
        r.plan.name,
        r.candidates.len(),
        infeasible,
        r.pareto.len()
    );
    let chosen = r.chosen.map(|i| (format!("chosen #{i}"), pt(i)));
    plots::write_pareto_plot(
        &svg,
        &title,
        &feasible,
        &front,
        chosen.as_ref().map(|(l, p)| (l.as_str(), *p)),
        r.plan.dtl_allowance,
    )?;
    Ok(vec![json, csv, svg])
}
