//! The valve's reach on a road of discrete obstacles: the best spool
//! trajectory any controller could send, found on the nonlinear plant.
//!
//! The bound of [`crate::bound`] is for a stationary random road and an
//! ideal force actuator. On a road of single obstacles (the paper's bumps
//! and pothole, a speed hump) the question is a different one: is there a
//! spool command, through the real valve, its flow limit and the
//! supervisor's spool limits, that rides the road better than the
//! hydropneumatic car with its valve neutral? If none exists, no controller
//! can; if one does, a miss is the controller's.
//!
//! The command is neutral except in a window at each obstacle. A window
//! opens `preview_s` before the road first leaves its flat level there (0:
//! no preview, only what a causal controller could start from; negative: a
//! controller that reacts that long after the obstacle) and lasts
//! `window_s`; within it the command is piecewise linear between knots
//! `knot_s` apart, free at both ends (it may jump there, through the rate
//! limit, as a controller reacting at once could). The command goes through the
//! supervisor's spool limit and rate limit, is encoded as hpsd's valve frame
//! and applied by the bench's valve driver, exactly as the controller core's
//! would be ([`crate::sim`]'s lockstep run, with the trajectory in place of
//! the core).
//!
//! A command can buy comfort by parking the body low (oil moved out of the
//! strut and left out), which no controller with a levelling loop would
//! do; so the stroke must be back within [`LEVEL_TOLERANCE_M`] of its
//! setpoint, on average over [`LEVEL_AVERAGE_S`], before the next window
//! and at the end of the run, or the trajectory is penalised by its excess
//! in units of the tolerance.
//!
//! The knots are searched by CMA-ES ([`Cmaes`], Hansen's (μ/μ_w, λ) with
//! rank-one and rank-μ covariance updates) on the worst of the ratios of the
//! run's metrics to the hydro-neutral car's ([`Objective`]). It is a local
//! search from the neutral valve: what it finds is achievable, so it bounds
//! the best ride from above; it does not prove that no better one exists.
use crate::bench::{Bench, Record};
use crate::metrics::RideMetrics;
use crate::model::params::PlantParams;
use crate::output;
use crate::plants;
use crate::road::Road;
use crate::scenario::{Scenario, Variant};
use crate::sim::{self, SimError};
use hps::config::Config;
use hps::protocol::{self, AliveCounter, Message, ValveCommand, ValveMode};
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::Serialize;

/// How near its setpoint the stroke must be again before the next
/// obstacle and at the end, m: the levelling goal's 2 mm.
pub const LEVEL_TOLERANCE_M: f64 = 2e-3;

/// The stretch the level is averaged over, s.
pub const LEVEL_AVERAGE_S: f64 = 0.2;

/// Road height or rate beyond which the road is not flat, m and m/s.
const FLAT_Z_M: f64 = 1e-6;
const FLAT_RATE_M_S: f64 = 1e-4;

/// Why a reach search cannot run.
#[derive(Debug, thiserror::Error)]
pub enum ReachError {
    /// The plant or controller configuration is refused.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A setting out of its range.
    #[error("{0}")]
    Setting(String),
    /// The road has no flat stretch between obstacles.
    #[error(
        "the road has no discrete obstacles to open windows at ({0}): the reach search is for \
         roads of single obstacles (paper, hump); a random road's limit is `hps-sim bound`"
    )]
    NotDiscrete(String),
}

/// Where the command may move, and how finely.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WindowSpec {
    /// Length of each window, s.
    pub window_s: f64,
    /// Knot spacing, s.
    pub knot_s: f64,
    /// How long before the obstacle a window opens, s (negative: a
    /// reaction delay after it).
    pub preview_s: f64,
    /// Least flat time between two obstacles for each to have its own
    /// window, s.
    pub gap_s: f64,
}

impl Default for WindowSpec {
    fn default() -> Self {
        Self {
            window_s: 1.0,
            knot_s: 0.05,
            preview_s: 0.0,
            gap_s: 0.5,
        }
    }
}

/// One window of free command: knots at `start_s + i·knot_s`, i = 0..=n.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Window {
    /// Where the road leaves its level (the obstacle's arrival), s.
    pub obstacle_s: f64,
    /// The window's first knot, s.
    pub start_s: f64,
    /// Knot intervals in the window (n + 1 knots).
    pub intervals: usize,
}

/// The command: windows with their knot values, neutral elsewhere.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trajectory {
    /// Knot spacing, s.
    pub knot_s: f64,
    /// The windows.
    pub windows: Vec<Window>,
    /// Free knot values, window after window (spool, −1..=1 after the
    /// supervisor's limit).
    pub knots: Vec<f64>,
}

impl Trajectory {
    /// The neutral command over `windows`.
    pub fn neutral(knot_s: f64, windows: Vec<Window>) -> Self {
        let n = windows.iter().map(|w| w.intervals + 1).sum();
        Self {
            knot_s,
            windows,
            knots: vec![0.0; n],
        }
    }

    /// Number of free knots.
    pub fn dim(&self) -> usize {
        self.knots.len()
    }

    /// The command at `t_s`.
    pub fn at(&self, t_s: f64) -> f64 {
        let mut offset = 0;
        for w in &self.windows {
            let x = (t_s - w.start_s) / self.knot_s;
            // A knot's own time counts in, up to float rounding.
            if (-1e-9..=w.intervals as f64 + 1e-9).contains(&x) {
                let i = (x.max(0.0).floor() as usize).min(w.intervals - 1);
                let f = (x - i as f64).clamp(0.0, 1.0);
                let k = &self.knots[offset..];
                return k[i] * (1.0 - f) + k[i + 1] * f;
            }
            offset += w.intervals + 1;
        }
        0.0
    }
}

/// The windows of `road` over `duration_s`, sampled every `period_s`.
pub fn windows(
    road: &Road,
    duration_s: f64,
    period_s: f64,
    spec: &WindowSpec,
) -> Result<Vec<Window>, ReachError> {
    if !(spec.window_s > 0.0 && spec.knot_s > 0.0 && spec.knot_s * 2.0 <= spec.window_s) {
        return Err(ReachError::Setting(format!(
            "window_s {} and knot_s {} must be > 0 with at least two knot intervals a window",
            spec.window_s, spec.knot_s
        )));
    }
    if !(spec.preview_s.is_finite() && spec.gap_s > 0.0) {
        return Err(ReachError::Setting(format!(
            "preview_s {} must be finite and gap_s {} > 0",
            spec.preview_s, spec.gap_s
        )));
    }
    let n = (duration_s / period_s).floor() as usize;
    let mut starts = Vec::new();
    let mut last_active: Option<f64> = None;
    for k in 0..=n {
        let t = k as f64 * period_s;
        let r = road.at(t);
        if r.z_m.abs() > FLAT_Z_M || r.rate_m_s.abs() > FLAT_RATE_M_S {
            if last_active.is_none_or(|l| t - l > spec.gap_s) {
                starts.push(t);
            }
            last_active = Some(t);
        }
    }
    if starts.is_empty() {
        return Err(ReachError::NotDiscrete("the road is flat".into()));
    }
    let active_s = last_active.unwrap_or(0.0) - starts[0];
    if starts.len() == 1 && active_s > 0.8 * duration_s {
        return Err(ReachError::NotDiscrete(format!(
            "one obstacle {active_s:.1} s long"
        )));
    }
    let intervals = (spec.window_s / spec.knot_s).round() as usize;
    let mut out: Vec<Window> = Vec::new();
    for s in starts {
        let start = (s - spec.preview_s).max(0.0);
        if let Some(prev) = out.last() {
            if start < prev.start_s + prev.intervals as f64 * spec.knot_s {
                return Err(ReachError::Setting(format!(
                    "obstacles at {:.3} s and {s:.3} s are closer than a window ({} s): \
                     shorten --window-s",
                    prev.obstacle_s, spec.window_s
                )));
            }
        }
        out.push(Window {
            obstacle_s: s,
            start_s: start,
            intervals,
        });
    }
    Ok(out)
}

/// A scenario's run with the command of a trajectory instead of a
/// controller (see the module doc).
pub struct OpenLoop<'a> {
    scenario: &'a Scenario,
    road: &'a Road,
    params: &'a PlantParams,
    controller: &'a Config,
}

impl<'a> OpenLoop<'a> {
    /// The runs of `scenario` on `road` with `params`, the supervisor's
    /// limits of `controller`.
    pub fn new(
        scenario: &'a Scenario,
        road: &'a Road,
        params: &'a PlantParams,
        controller: &'a Config,
    ) -> Self {
        Self {
            scenario,
            road,
            params,
            controller,
        }
    }

    /// The ride metrics of the hydropneumatic car under `traj`.
    pub fn metrics(&self, traj: &Trajectory) -> Result<RideMetrics, ReachError> {
        Ok(self.run(traj)?.0)
    }

    /// The stroke's mean offset from its setpoint, m, over the last
    /// [`LEVEL_AVERAGE_S`] before each window after the first and before
    /// the end of `records` (one per window).
    pub fn level_errors_m(&self, traj: &Trajectory, records: &[Record]) -> Vec<f64> {
        let setpoint = sim::core_config(self.controller, Variant::HydroNeutral).setpoint_m;
        let end = records.last().map_or(0.0, |r| r.t_s);
        let mut ends: Vec<f64> = traj.windows.iter().skip(1).map(|w| w.start_s).collect();
        ends.push(end);
        ends.iter()
            .map(|&to| {
                let from = to - LEVEL_AVERAGE_S;
                let (sum, n) = records
                    .iter()
                    .filter(|r| r.t_s > from && r.t_s <= to)
                    .fold((0.0, 0usize), |(s, n), r| {
                        (s + r.truth.stroke_m - setpoint, n + 1)
                    });
                if n > 0 {
                    sum / n as f64
                } else {
                    f64::NAN
                }
            })
            .collect()
    }

    /// The penalty of `level_errors_m`: their excess over
    /// [`LEVEL_TOLERANCE_M`], in tolerances (NaN: infinite).
    pub fn level_penalty(errors_m: &[f64]) -> f64 {
        errors_m
            .iter()
            .map(|e| {
                if e.is_nan() {
                    f64::INFINITY
                } else {
                    (e.abs() - LEVEL_TOLERANCE_M).max(0.0) / LEVEL_TOLERANCE_M
                }
            })
            .sum()
    }

    /// The run under `traj`: its metrics and its ground truth at every
    /// sensor period (the command in `spool_u`).
    pub fn run(&self, traj: &Trajectory) -> Result<(RideMetrics, Vec<Record>), ReachError> {
        let core_cfg = sim::core_config(self.controller, Variant::HydroNeutral);
        let plant = plants::build(
            Variant::HydroNeutral,
            self.params,
            self.scenario.initial.body_offset_m,
        )
        .map_err(SimError::from)?;
        let mut bench = Bench::new(
            plant,
            self.road.clone(),
            self.scenario.clone(),
            self.params.vehicle.g_m_s2,
            self.params.bench,
            self.params.sensors,
        );
        let sup = core_cfg.supervisor;
        let dt = self.params.bench.sensor_period_s;
        let step = if sup.spool_rate_limit_per_s > 0.0 {
            sup.spool_rate_limit_per_s * dt
        } else {
            f64::INFINITY
        };
        let corner = bench.corner();
        let mut counter = AliveCounter::new();
        let mut sent = 0.0_f64;
        while !bench.done() {
            bench.advance();
            let t = bench.time_s();
            let want = traj.at(t).clamp(-sup.spool_limit, sup.spool_limit);
            sent = want.clamp(sent - step, sent + step);
            let frame = protocol::encode(
                &Message::ValveCommand(
                    corner,
                    ValveCommand {
                        spool: sent,
                        mode: ValveMode::Active,
                    },
                ),
                counter.next(),
            );
            bench.on_frame(&frame);
        }
        let ctx = sim::metrics_context(self.scenario, self.params, &core_cfg);
        let metrics = output::ride_metrics(bench.records(), dt, &ctx);
        Ok((metrics, bench.into_records()))
    }
}

/// The metrics a trajectory is judged on, each as a ratio to the reference
/// car's (the hydro-neutral car): the objective is the worst ratio, so below
/// 1 all of them are better.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Objective {
    /// The reference's Wk rms, m/s².
    pub wk_rms_m_s2: f64,
    /// The reference's peak body displacement, m.
    pub peak_body_disp_m: f64,
    /// The reference's DTL rms.
    pub dtl_rms: f64,
}

impl Objective {
    /// Judged against `reference`'s metrics.
    pub fn against(reference: &RideMetrics) -> Self {
        Self {
            wk_rms_m_s2: reference.wk_rms_m_s2,
            peak_body_disp_m: reference.peak_body_disp_m,
            dtl_rms: reference.dtl_rms,
        }
    }

    /// The three ratios: Wk, peak body displacement, DTL.
    pub fn ratios(&self, m: &RideMetrics) -> [f64; 3] {
        [
            m.wk_rms_m_s2 / self.wk_rms_m_s2,
            m.peak_body_disp_m / self.peak_body_disp_m,
            m.dtl_rms / self.dtl_rms,
        ]
    }

    /// The worst ratio (NaN counts as infinitely bad).
    pub fn value(&self, m: &RideMetrics) -> f64 {
        self.ratios(m)
            .into_iter()
            .map(|r| if r.is_nan() { f64::INFINITY } else { r })
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// CMA-ES settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CmaesSettings {
    /// Initial step size.
    pub sigma0: f64,
    /// Population size λ (0: 4 + ⌊3 ln n⌋).
    pub lambda: usize,
    /// Evaluation budget.
    pub max_evals: usize,
    /// Seed of the sampling.
    pub seed: u64,
}

impl CmaesSettings {
    /// Refuse a step size that is not above 0 or an empty budget.
    pub fn check(&self) -> Result<(), ReachError> {
        if self.sigma0 > 0.0 && self.sigma0.is_finite() && self.max_evals > 0 {
            Ok(())
        } else {
            Err(ReachError::Setting(format!(
                "sigma0 {} must be above 0 and the evaluation budget {} at least 1",
                self.sigma0, self.max_evals
            )))
        }
    }
}

/// Hansen's CMA-ES, minimising. Deterministic for a seed: a generation's
/// candidates are drawn before they are evaluated, and evaluated in parallel
/// with their order kept.
pub struct Cmaes {
    n: usize,
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chi_n: f64,
    mean: DVector<f64>,
    sigma: f64,
    cov: DMatrix<f64>,
    b: DMatrix<f64>,
    d: DVector<f64>,
    pc: DVector<f64>,
    ps: DVector<f64>,
    generation: usize,
    rng: ChaCha8Rng,
    /// Best point and value so far.
    pub best: (DVector<f64>, f64),
    /// Evaluations so far.
    pub evals: usize,
}

impl Cmaes {
    /// A search from `x0` with `settings`.
    pub fn new(x0: &[f64], settings: &CmaesSettings) -> Self {
        let n = x0.len().max(1);
        let nf = n as f64;
        let lambda = if settings.lambda > 0 {
            settings.lambda.max(2)
        } else {
            4 + (3.0 * nf.ln()).floor() as usize
        };
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - ((i + 1) as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cc = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let cs = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let cmu =
            (1.0 - c1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        let damps = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        let mean = DVector::from_column_slice(x0);
        Self {
            n,
            lambda,
            mu,
            weights,
            mu_eff,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chi_n,
            best: (mean.clone(), f64::INFINITY),
            mean,
            sigma: settings.sigma0,
            cov: DMatrix::identity(n, n),
            b: DMatrix::identity(n, n),
            d: DVector::from_element(n, 1.0),
            pc: DVector::zeros(n),
            ps: DVector::zeros(n),
            generation: 0,
            rng: ChaCha8Rng::seed_from_u64(settings.seed),
            evals: 0,
        }
    }

    /// Population size.
    pub fn lambda(&self) -> usize {
        self.lambda
    }

    /// The current step size.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// One generation: draw λ candidates, evaluate them with `f` (in
    /// parallel), update the distribution. Returns the generation's best
    /// value.
    pub fn step<F>(&mut self, f: F) -> f64
    where
        F: Fn(&[f64]) -> f64 + Sync,
    {
        let n = self.n;
        let zs: Vec<DVector<f64>> = (0..self.lambda)
            .map(|_| DVector::from_fn(n, |_, _| StandardNormal.sample(&mut self.rng)))
            .collect();
        let bd = &self.b * DMatrix::from_diagonal(&self.d);
        let xs: Vec<DVector<f64>> = zs
            .iter()
            .map(|z| &self.mean + self.sigma * (&bd * z))
            .collect();
        let values: Vec<f64> = xs
            .par_iter()
            .map(|x| {
                let v = f(x.as_slice());
                if v.is_nan() {
                    f64::INFINITY
                } else {
                    v
                }
            })
            .collect();
        self.evals += self.lambda;
        let mut order: Vec<usize> = (0..self.lambda).collect();
        order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
        if values[order[0]] < self.best.1 {
            self.best = (xs[order[0]].clone(), values[order[0]]);
        }
        let old = self.mean.clone();
        let mut mean = DVector::zeros(n);
        for (w, &i) in self.weights.iter().zip(&order) {
            mean += *w * &xs[i];
        }
        self.mean = mean;
        let y = (&self.mean - &old) / self.sigma;
        // C^-1/2 y = B D^-1 B' y.
        let inv_d = self.d.map(|v| 1.0 / v);
        let c_inv_half_y = &self.b * DMatrix::from_diagonal(&inv_d) * self.b.transpose() * &y;
        self.ps = (1.0 - self.cs) * &self.ps
            + (self.cs * (2.0 - self.cs) * self.mu_eff).sqrt() * c_inv_half_y;
        self.generation += 1;
        let ps_norm = self.ps.norm();
        let h_sig =
            ps_norm / (1.0 - (1.0 - self.cs).powi(2 * self.generation as i32)).sqrt() / self.chi_n
                < 1.4 + 2.0 / (n as f64 + 1.0);
        let h = if h_sig { 1.0 } else { 0.0 };
        self.pc =
            (1.0 - self.cc) * &self.pc + h * (self.cc * (2.0 - self.cc) * self.mu_eff).sqrt() * &y;
        let mut rank_mu = DMatrix::zeros(n, n);
        for (w, &i) in self.weights.iter().zip(&order).take(self.mu) {
            let yi = (&xs[i] - &old) / self.sigma;
            rank_mu += *w * &yi * yi.transpose();
        }
        let delta_h = (1.0 - h) * self.cc * (2.0 - self.cc);
        self.cov = (1.0 - self.c1 - self.cmu) * &self.cov
            + self.c1 * (&self.pc * self.pc.transpose() + delta_h * &self.cov)
            + self.cmu * rank_mu;
        self.sigma *= ((self.cs / self.damps) * (ps_norm / self.chi_n - 1.0)).exp();
        let sym = (&self.cov + self.cov.transpose()) * 0.5;
        let eig = SymmetricEigen::new(sym.clone());
        self.cov = sym;
        self.b = eig.eigenvectors;
        self.d = eig.eigenvalues.map(|v| v.max(1e-20).sqrt());
        values[order[0]]
    }
}

/// What a reach search found.
#[derive(Debug, Clone, Serialize)]
pub struct Reach {
    /// The reference (hydro-neutral) car's metrics.
    pub reference: RideMetrics,
    /// The best trajectory found.
    pub trajectory: Trajectory,
    /// Its metrics.
    pub metrics: RideMetrics,
    /// Its ratios to the reference: Wk, peak body displacement, DTL.
    pub ratios: [f64; 3],
    /// The objective (the worst ratio).
    pub objective: f64,
    /// The stroke's offset from its setpoint before each next window and
    /// at the end, m ([`OpenLoop::level_errors_m`]).
    pub level_errors_m: Vec<f64>,
    /// Evaluations spent.
    pub evaluations: usize,
    /// The best objective after each generation.
    pub history: Vec<f64>,
    /// The run under the trajectory found, at every sensor period.
    #[serde(skip)]
    pub records: Vec<Record>,
}

/// Search the best trajectory over `windows` by CMA-ES; `progress` is
/// called after every generation with (evaluations, best so far).
pub fn search(
    open: &OpenLoop<'_>,
    knot_s: f64,
    windows: Vec<Window>,
    settings: &CmaesSettings,
    mut progress: impl FnMut(usize, f64),
) -> Result<Reach, ReachError> {
    settings.check()?;
    let neutral = Trajectory::neutral(knot_s, windows);
    let reference = open.metrics(&neutral)?;
    let objective = Objective::against(&reference);
    let limit = sim::core_config(open.controller, Variant::HydroNeutral)
        .supervisor
        .spool_limit;
    let judge = |x: &[f64]| {
        let mut t = neutral.clone();
        // Knots outside the spool limit are clamped (the trajectory judged
        // is the one reported); a small penalty keeps the search from
        // drifting out there.
        for (k, v) in t.knots.iter_mut().zip(x) {
            *k = v.clamp(-limit, limit);
        }
        let excess: f64 = x.iter().map(|v| (v.abs() - limit).max(0.0).powi(2)).sum();
        match open.run(&t) {
            Ok((m, records)) => {
                let level = OpenLoop::level_penalty(&open.level_errors_m(&t, &records));
                objective.value(&m) + level + 1e-3 * excess
            }
            Err(_) => f64::INFINITY,
        }
    };
    let mut es = Cmaes::new(&neutral.knots, settings);
    let mut history = Vec::new();
    let mut best = (neutral.knots.clone(), objective.value(&reference));
    while es.evals + es.lambda() <= settings.max_evals.max(es.lambda()) {
        es.step(judge);
        if es.best.1 < best.1 {
            best = (es.best.0.as_slice().to_vec(), es.best.1);
        }
        history.push(best.1);
        progress(es.evals, best.1);
        if es.sigma() < 1e-6 {
            break;
        }
    }
    let mut trajectory = neutral;
    trajectory.knots = best.0;
    for k in &mut trajectory.knots {
        *k = k.clamp(-limit, limit);
    }
    let (metrics, records) = open.run(&trajectory)?;
    Ok(Reach {
        reference,
        level_errors_m: open.level_errors_m(&trajectory, &records),
        ratios: objective.ratios(&metrics),
        objective: objective.value(&metrics),
        trajectory,
        metrics,
        evaluations: es.evals,
        history,
        records,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cmaes_finds_the_minimum_of_a_rotated_ill_conditioned_quadratic() {
        // f(x) = Σ 10^(3i/(n-1)) (Rx - c)_i², minimum 0 at R'c.
        let n = 6;
        let c: Vec<f64> = (0..n).map(|i| 0.3 * (i as f64) - 0.5).collect();
        let theta: f64 = 0.7;
        let f = |x: &[f64]| {
            let mut s = 0.0;
            for i in 0..n {
                // A rotation in the (i, i+1 mod n) plane couples the axes.
                let j = (i + 1) % n;
                let xi = theta.cos() * x[i] - theta.sin() * x[j];
                s += 10f64.powf(3.0 * i as f64 / (n - 1) as f64) * (xi - c[i]).powi(2);
            }
            s
        };
        let best_after_400 = || {
            let mut es = Cmaes::new(
                &vec![0.0; n],
                &CmaesSettings {
                    sigma0: 0.5,
                    lambda: 0,
                    max_evals: 0,
                    seed: 3,
                },
            );
            for _ in 0..400 {
                es.step(f);
            }
            es.best.1
        };
        let best = best_after_400();
        assert!(best < 1e-10, "best {best}");
        // Deterministic for a seed.
        let again = best_after_400();
        assert_eq!(again, best);
    }

    #[test]
    fn the_trajectory_is_piecewise_linear_and_neutral_outside_its_windows() {
        let w = |start_s, intervals| Window {
            obstacle_s: start_s,
            start_s,
            intervals,
        };
        let t = Trajectory {
            knot_s: 0.1,
            windows: vec![w(1.0, 2), w(2.0, 1)],
            knots: vec![0.4, 0.5, -0.5, 1.0, 0.2],
        };
        assert_eq!(t.dim(), 5);
        for (time, want) in [
            (0.5, 0.0),
            (0.9999, 0.0),
            (1.0, 0.4),
            (1.05, 0.45),
            (1.1, 0.5),
            (1.15, 0.0),
            (1.2, -0.5),
            (1.2001, 0.0),
            (1.5, 0.0),
            (2.0, 1.0),
            (2.05, 0.6),
            (2.1, 0.2),
            (2.2, 0.0),
        ] {
            assert!(
                (t.at(time) - want).abs() < 1e-12,
                "u({time}) = {}",
                t.at(time)
            );
        }
    }
}
