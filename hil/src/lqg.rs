//! The LQG design for hpsd's `strategy = "lqg"`: the quarter car of the
//! plant file linearised with its valve, gas springs and oil columns, a
//! periodic Kalman filter on the bus signals and an LQR with Wk in its cost,
//! written to the gains file hpsd loads ([`hps::control::lqg`]). Pure: no
//! I/O (the CLI writes the file).
//!
//! # The linear model (continuous, SI, deviations from the static state)
//! States in the order of [`hps::control::lqg::STATE_NAMES`]: stroke `s`,
//! body velocity `v_s`, tyre deflection `δ` (compression +), wheel velocity
//! `v_u`, chamber pressures `p_B`, `p_A`, gas pressures `p_gB`, `p_gA`,
//! spool `x` and its rate, a load `d` on the body (down +; a payload, a
//! model error), and the eight states of the ISO 2631-1 Wk filter driven by
//! the body acceleration. With `ṡ = v_s − v_u` and
//! `F = A_B p_B − A_A p_A − c_f ṡ`:
//! ```text
//! m_s v̇_s = F − d                 δ̇ = w − v_u
//! m_u v̇_u = −F + k_t δ + c_t (w − v_u)
//! ṗ_B  = β/V_B0 · ( K_B x − g_B (p_B − p_gB) − A_B ṡ − λ_B p_B)
//! ṗ_A  = β/V_A0 · (−K_A x − g_A (p_A − p_gA) + A_A ṡ − λ_A p_A)
//! ṗ_gB = κ_B g_B (p_B − p_gB)      ṗ_gA = κ_A g_A (p_A − p_gA)
//! ẍ    = ω_v² (u − x) − 2 ζ_v ω_v ẋ
//! ```
//! - `g` is the manifold's bleed conductance at zero drop,
//!   `C_d A_0 √(2/ρ) / √Δp_tr` (the blow-off is closed below its crack);
//!   `κ = n p_s / V_gs` the gas spring's pressure per volume at the static
//!   state; `K_B`, `K_A` the valve's flow gains per unit spool, the mean of
//!   the two spool directions' `K_v φ(Δp)` at the static pressures.
//! - `c_f` is the seal friction's viscous part plus the Coulomb part by
//!   Gaussian equivalent linearisation at the design's stroke-rate rms.
//! - `λ` is a small fictitious leak (time constant [`DesignOptions::leak_tau_s`],
//!   default 30 s). Without it the two chambers' oil contents are two pure
//!   integrators driven by one spool, so one combination of them (oil moved
//!   from one side to the other at constant force) can be neither steered
//!   nor, without pressures, seen, and no Riccati equation has a stabilising
//!   solution. The leak makes that mode slowly stable; the stroke integral
//!   does the levelling.
//! - The road enters as white velocity `w` of the intensity of the design
//!   road (ISO 8608 class and speed, as in [`crate::bound`]).
//!
//! The model is discretised at the control period by the matrix exponential
//! (zero-order hold on `u`), the process noise by Van Loan's method.
//!
//! # The filter
//! Measurements: stroke, body and wheel acceleration every period, chamber
//! pressures every `pressure_every` periods (the 100 Hz pressure frame of
//! the one-corner bus). The Kalman gains are the periodic steady state of
//! the Riccati recursion over that schedule ([`periodic_kalman`]), one gain
//! per phase. Noise: the sensors' noise and quantisation (white), the road,
//! a random-walk load, and white flow errors on both chambers (the valve's
//! direction-dependent gains and the orifices' nonlinearity).
//!
//! # The regulator
//! The discrete LQR ([`dare`], solved by the structure-preserving doubling
//! algorithm and checked by its residual) of the model without the load
//! state, augmented with the stroke integral `z⁺ = z + dt·s`, minimising
//! `Σ ρ_wk a_w² + ρ_a z̈_s² + ρ_dtl (k_t δ / F_static)² + ρ_s s² + ρ_z z² + r u²`
//! (`a_w` the Wk-weighted and `z̈_s` the plain body acceleration).
use crate::bound::{gaussian_tanh_gain, wk_state_space, RoadInput};
use crate::model::params::PlantParams;
use hps::control::lqg::{self as rt, LqgGains, NX, NY};
use nalgebra::{DMatrix, DVector, SMatrix};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// What can go wrong in a design.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// The plant cannot be designed for.
    #[error("the LQG design needs {0}")]
    Plant(&'static str),
    /// A design option is out of range.
    #[error("design option {key} = {value}: {allowed}")]
    Option {
        /// The option.
        key: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// A Riccati iteration did not converge.
    #[error("the {0} Riccati equation did not converge")]
    NoConvergence(&'static str),
    /// A solution failed its check.
    #[error("the {what} failed its check: {detail}")]
    Check {
        /// What was checked.
        what: &'static str,
        /// How it failed.
        detail: String,
    },
    /// No design option of this name.
    #[error("no design option {0:?} (options: {options})", options = OPTION_NAMES.join(", "))]
    UnknownOption(String),
    /// The result did not pass hpsd's own validation.
    #[error("hpsd refuses the design: {0}")]
    Refused(String),
}

/// The names of the design options, in the order of
/// [`DesignOptions::entries`] (what [`DesignOptions::set`] takes, and the
/// tuner's `lqg` family searches).
pub const OPTION_NAMES: [&str; 15] = [
    "rho_wk",
    "rho_accel",
    "rho_dtl",
    "rho_stroke",
    "rho_integral",
    "r_spool",
    "r_spool_step",
    "road_gd0_m3",
    "speed_m_s",
    "load_intensity_n2_s",
    "flow_intensity_m6_s",
    "stroke_rate_rms_m_s",
    "leak_tau_s",
    "integral_limit_m_s",
    "load_filter_s",
];

/// The design weights and noise assumptions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DesignOptions {
    /// Weight on the Wk-weighted body acceleration, 1/(m/s²)².
    pub rho_wk: f64,
    /// Weight on the unweighted body acceleration, 1/(m/s²)² (keeps the
    /// peaks down that Wk does not see).
    pub rho_accel: f64,
    /// Weight on the dynamic tyre load (fraction of the static load).
    pub rho_dtl: f64,
    /// Weight on the stroke, 1/m².
    pub rho_stroke: f64,
    /// Weight on the stroke integral, 1/(m·s)².
    pub rho_integral: f64,
    /// Weight on the spool command.
    pub r_spool: f64,
    /// Weight on the command's change from one period to the next (0:
    /// none). It keeps the command inside the supervisor's rate limit and
    /// the sensors' noise off the valve; with it the regulator feeds the
    /// previous command back.
    pub r_spool_step: f64,
    /// ISO 8608 `G_d(n0)` of the design road, m³ (class C: 256e-6).
    pub road_gd0_m3: f64,
    /// Speed of the design road, m/s.
    pub speed_m_s: f64,
    /// Random-walk intensity of the load on the body, N²/s.
    pub load_intensity_n2_s: f64,
    /// White flow-error intensity on each chamber, (m³/s)²·s.
    pub flow_intensity_m6_s: f64,
    /// Stroke-rate rms for the Coulomb friction's equivalent damping, m/s.
    pub stroke_rate_rms_m_s: f64,
    /// Time constant of the fictitious leak that makes the oil-transfer
    /// mode stable, s.
    pub leak_tau_s: f64,
    /// Largest stroke integral, m·s (anti-windup clamp).
    pub integral_limit_m_s: f64,
    /// Low-pass on the load estimate of the load feed-forward, s.
    pub load_filter_s: f64,
}

impl Default for DesignOptions {
    fn default() -> Self {
        Self {
            rho_wk: 1.0,
            rho_accel: 0.0,
            rho_dtl: 20.0,
            rho_stroke: 2000.0,
            rho_integral: 2000.0,
            r_spool: 0.02,
            r_spool_step: 0.0,
            road_gd0_m3: 256e-6,
            speed_m_s: 20.0,
            load_intensity_n2_s: 1e5,
            flow_intensity_m6_s: 1e-11,
            stroke_rate_rms_m_s: 0.1,
            leak_tau_s: 30.0,
            integral_limit_m_s: 0.5,
            load_filter_s: 0.5,
        }
    }
}

impl DesignOptions {
    fn check(&self) -> Result<(), DesignError> {
        let pos = |key, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(DesignError::Option {
                    key,
                    value,
                    allowed: "must be above 0",
                })
            }
        };
        let nonneg = |key, value: f64| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(DesignError::Option {
                    key,
                    value,
                    allowed: "must be 0 or more",
                })
            }
        };
        pos("rho_wk", self.rho_wk)?;
        nonneg("rho_accel", self.rho_accel)?;
        nonneg("rho_dtl", self.rho_dtl)?;
        nonneg("rho_stroke", self.rho_stroke)?;
        pos("rho_integral", self.rho_integral)?;
        pos("r_spool", self.r_spool)?;
        nonneg("r_spool_step", self.r_spool_step)?;
        pos("road_gd0_m3", self.road_gd0_m3)?;
        pos("speed_m_s", self.speed_m_s)?;
        pos("load_intensity_n2_s", self.load_intensity_n2_s)?;
        pos("flow_intensity_m6_s", self.flow_intensity_m6_s)?;
        pos("stroke_rate_rms_m_s", self.stroke_rate_rms_m_s)?;
        pos("leak_tau_s", self.leak_tau_s)?;
        nonneg("integral_limit_m_s", self.integral_limit_m_s)?;
        nonneg("load_filter_s", self.load_filter_s)
    }

    /// Set the option `name` (as in [`DesignOptions::entries`]).
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), DesignError> {
        let slot = match name {
            "rho_wk" => &mut self.rho_wk,
            "rho_accel" => &mut self.rho_accel,
            "rho_dtl" => &mut self.rho_dtl,
            "rho_stroke" => &mut self.rho_stroke,
            "rho_integral" => &mut self.rho_integral,
            "r_spool" => &mut self.r_spool,
            "r_spool_step" => &mut self.r_spool_step,
            "road_gd0_m3" => &mut self.road_gd0_m3,
            "speed_m_s" => &mut self.speed_m_s,
            "load_intensity_n2_s" => &mut self.load_intensity_n2_s,
            "flow_intensity_m6_s" => &mut self.flow_intensity_m6_s,
            "stroke_rate_rms_m_s" => &mut self.stroke_rate_rms_m_s,
            "leak_tau_s" => &mut self.leak_tau_s,
            "integral_limit_m_s" => &mut self.integral_limit_m_s,
            "load_filter_s" => &mut self.load_filter_s,
            _ => return Err(DesignError::UnknownOption(name.to_string())),
        };
        *slot = value;
        self.check()
    }

    /// The options as `(name, value)` pairs (the gains file's `[design]`).
    pub fn entries(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("rho_wk", self.rho_wk),
            ("rho_accel", self.rho_accel),
            ("rho_dtl", self.rho_dtl),
            ("rho_stroke", self.rho_stroke),
            ("rho_integral", self.rho_integral),
            ("r_spool", self.r_spool),
            ("r_spool_step", self.r_spool_step),
            ("road_gd0_m3", self.road_gd0_m3),
            ("speed_m_s", self.speed_m_s),
            ("load_intensity_n2_s", self.load_intensity_n2_s),
            ("flow_intensity_m6_s", self.flow_intensity_m6_s),
            ("stroke_rate_rms_m_s", self.stroke_rate_rms_m_s),
            ("leak_tau_s", self.leak_tau_s),
            ("integral_limit_m_s", self.integral_limit_m_s),
            ("load_filter_s", self.load_filter_s),
        ]
    }
}

/// State indices of the model.
pub mod idx {
    /// Stroke.
    pub const S: usize = 0;
    /// Body velocity.
    pub const VS: usize = 1;
    /// Tyre deflection.
    pub const DELTA: usize = 2;
    /// Wheel velocity.
    pub const VU: usize = 3;
    /// Chamber B pressure.
    pub const PB: usize = 4;
    /// Chamber A pressure.
    pub const PA: usize = 5;
    /// Gas pressure B.
    pub const PGB: usize = 6;
    /// Gas pressure A.
    pub const PGA: usize = 7;
    /// Spool.
    pub const X: usize = 8;
    /// Spool rate.
    pub const XD: usize = 9;
    /// Load.
    pub const D: usize = hps::control::lqg::LOAD_STATE;
    /// First Wk state.
    pub const WK: usize = 11;
}

/// The continuous linear model.
#[derive(Debug, Clone)]
pub struct LinearModel {
    /// n×n.
    pub a: DMatrix<f64>,
    /// Spool command column.
    pub b_u: DMatrix<f64>,
    /// Noise inputs: road velocity (m/s), load rate (N/s), flow errors on
    /// B and A (m³/s).
    pub g: DMatrix<f64>,
    /// Measurements (NY×n).
    pub c: DMatrix<f64>,
    /// Wk-weighted body acceleration row.
    pub c_wk: DMatrix<f64>,
    /// Dynamic tyre load row (fraction of static load).
    pub c_dtl: DMatrix<f64>,
    /// Static chamber pressures `(p_B, p_A)`, Pa.
    pub p_static_pa: (f64, f64),
    /// Static tyre load, N.
    pub f_static_n: f64,
}

impl LinearModel {
    /// Linearise the quarter car of `p` (see the module doc).
    pub fn new(p: &PlantParams, o: &DesignOptions) -> Result<LinearModel, DesignError> {
        use idx::*;
        if !p.rod_accumulator {
            return Err(DesignError::Plant(
                "the rod-side accumulator (rod_accumulator = true): with chamber A trapped the strut locks on its oil column",
            ));
        }
        let wk = wk_state_space();
        let nw = wk.a.nrows();
        assert_eq!(WK + nw, NX, "the Wk filter has {nw} states");
        let n = NX;
        let (ms, mu) = (p.vehicle.m_s_kg, p.vehicle.m_u_kg);
        let (kt, ct) = (p.tyre.k_t_n_m, p.tyre.c_t_n_s_m);
        let cy = &p.cylinder;
        let (ab, aa) = (cy.area_b_m2, cy.area_a_m2);
        let beta = p.oil.bulk_modulus_pa;
        let (pbs, pas) = p.static_pressures_pa();
        let cond = |o: &crate::model::params::Orifice| {
            o.c_d * o.area_m2 * (2.0 / p.oil.density_kg_m3).sqrt() / o.dp_transition_pa.sqrt()
        };
        let (gb, ga) = (cond(&p.orifice_b), cond(&p.orifice_a));
        let kappa = |acc: &crate::model::params::Accumulator, ps: f64| {
            let vgs = acc.precharge_pa * acc.volume_m3 / ps;
            acc.polytropic_n * ps / vgs
        };
        let (kb, ka) = (kappa(&p.accumulator_b, pbs), kappa(&p.accumulator_a, pas));
        let v = &p.valve;
        let kv = v.q_nominal_m3_s / v.dp_nominal_pa.sqrt();
        let phi = |dp: f64| crate::model::elements::phi(dp, v.dp_transition_pa).0;
        let k_b = kv * 0.5 * (phi(v.supply_pa - pbs) + phi(pbs - v.reservoir_pa));
        let k_a = kv * 0.5 * (phi(pas - v.reservoir_pa) + phi(v.supply_pa - pas));
        let f = &p.friction;
        let cf = f.f_v_n_s_m + f.f_c_n * gaussian_tanh_gain(o.stroke_rate_rms_m_s, f.v_eps_m_s);
        let (lb, la) = (1.0 / (kb * o.leak_tau_s), 1.0 / (ka * o.leak_tau_s));
        let (eb, ea) = (beta / cy.volume_b0_m3, beta / cy.volume_a0_m3);

        let mut a = DMatrix::zeros(n, n);
        // Force row (per unit of each state): F = A_B p_B − A_A p_A − c_f (v_s − v_u).
        let mut force = DMatrix::zeros(1, n);
        force[(0, PB)] = ab;
        force[(0, PA)] = -aa;
        force[(0, VS)] = -cf;
        force[(0, VU)] = cf;
        a[(S, VS)] = 1.0;
        a[(S, VU)] = -1.0;
        for j in 0..n {
            a[(VS, j)] = force[(0, j)] / ms;
            a[(VU, j)] = -force[(0, j)] / mu;
        }
        a[(VS, D)] -= 1.0 / ms;
        a[(DELTA, VU)] = -1.0;
        a[(VU, DELTA)] += kt / mu;
        a[(VU, VU)] -= ct / mu;
        // Chamber B.
        a[(PB, X)] = eb * k_b;
        a[(PB, PB)] = -eb * (gb + lb);
        a[(PB, PGB)] = eb * gb;
        a[(PB, VS)] = -eb * ab;
        a[(PB, VU)] = eb * ab;
        // Chamber A.
        a[(PA, X)] = -ea * k_a;
        a[(PA, PA)] = -ea * (ga + la);
        a[(PA, PGA)] = ea * ga;
        a[(PA, VS)] = ea * aa;
        a[(PA, VU)] = -ea * aa;
        // Gas springs.
        a[(PGB, PB)] = kb * gb;
        a[(PGB, PGB)] = -kb * gb;
        a[(PGA, PA)] = ka * ga;
        a[(PGA, PGA)] = -ka * ga;
        // Spool.
        let (w, z) = (v.omega_rad_s, v.zeta);
        a[(X, XD)] = 1.0;
        a[(XD, X)] = -w * w;
        a[(XD, XD)] = -2.0 * z * w;
        let mut b_u = DMatrix::zeros(n, 1);
        b_u[(XD, 0)] = w * w;
        // Wk driven by the body acceleration (row VS).
        let acc_row = a.rows(VS, 1).clone_owned();
        for i in 0..nw {
            for j in 0..nw {
                a[(WK + i, WK + j)] = wk.a[(i, j)];
            }
            for j in 0..n {
                a[(WK + i, j)] += wk.b[(i, 0)] * acc_row[(0, j)];
            }
        }
        // Noise inputs.
        let mut g = DMatrix::zeros(n, 4);
        g[(DELTA, 0)] = 1.0;
        g[(VU, 0)] = ct / mu;
        g[(D, 1)] = 1.0;
        g[(PB, 2)] = eb;
        g[(PA, 3)] = ea;
        // Measurements.
        let mut c = DMatrix::zeros(NY, n);
        c[(0, S)] = 1.0;
        c.row_mut(1).copy_from(&a.row(VS));
        c.row_mut(2).copy_from(&a.row(VU));
        c[(3, PB)] = 1.0;
        c[(4, PA)] = 1.0;
        let mut c_wk = DMatrix::zeros(1, n);
        for i in 0..nw {
            c_wk[(0, WK + i)] = wk.c[(0, i)];
        }
        let f_static_n = (ms + mu) * p.vehicle.g_m_s2;
        let mut c_dtl = DMatrix::zeros(1, n);
        c_dtl[(0, DELTA)] = kt / f_static_n;
        Ok(LinearModel {
            a,
            b_u,
            g,
            c,
            c_wk,
            c_dtl,
            p_static_pa: (pbs, pas),
            f_static_n,
        })
    }
}

/// Matrix exponential of `[A B; 0 0]·dt`: `(Φ, Γ)` of the zero-order hold.
pub fn c2d(a: &DMatrix<f64>, b: &DMatrix<f64>, dt_s: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut big = DMatrix::zeros(n + m, n + m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * dt_s));
    big.view_mut((0, n), (n, m)).copy_from(&(b * dt_s));
    let e = big.exp();
    (
        e.view((0, 0), (n, n)).clone_owned(),
        e.view((0, n), (n, m)).clone_owned(),
    )
}

/// Van Loan: the discrete process-noise covariance `∫₀^dt e^{Aτ} Q e^{Aᵀτ} dτ`
/// of the continuous intensity `Q`.
pub fn van_loan(a: &DMatrix<f64>, q: &DMatrix<f64>, dt_s: f64) -> DMatrix<f64> {
    let n = a.nrows();
    let mut big = DMatrix::zeros(2 * n, 2 * n);
    big.view_mut((0, 0), (n, n)).copy_from(&(-a * dt_s));
    big.view_mut((0, n), (n, n)).copy_from(&(q * dt_s));
    big.view_mut((n, n), (n, n))
        .copy_from(&(a.transpose() * dt_s));
    let e = big.exp();
    let phi_t = e.view((n, n), (n, n)).clone_owned();
    let m12 = e.view((0, n), (n, n)).clone_owned();
    let qd = phi_t.transpose() * m12;
    (&qd + qd.transpose()) * 0.5
}

/// The stabilising solution `X` of the discrete algebraic Riccati equation
/// `X = AᵀXA − AᵀXB (R + BᵀXB)⁻¹ BᵀXA + Q` by the structure-preserving
/// doubling algorithm (`A₀ = A`, `G₀ = B R⁻¹ Bᵀ`, `H₀ = Q`; quadratic
/// convergence), with its relative residual checked below 1e-8.
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    what: &'static str,
) -> Result<DMatrix<f64>, DesignError> {
    let n = a.nrows();
    let r_inv = r.clone().try_inverse().ok_or(DesignError::Check {
        what,
        detail: "R is singular".into(),
    })?;
    let mut ak = a.clone();
    let mut gk = b * &r_inv * b.transpose();
    let mut hk = q.clone();
    let eye = DMatrix::<f64>::identity(n, n);
    let mut converged = false;
    for _ in 0..200 {
        let w = (&eye + &gk * &hk).lu();
        let w_a = w.solve(&ak).ok_or(DesignError::NoConvergence(what))?;
        let w_g = w.solve(&gk).ok_or(DesignError::NoConvergence(what))?;
        let h_next = &hk + ak.transpose() * &hk * &w_a;
        let g_next = &gk + &ak * &w_g * ak.transpose();
        let a_next = &ak * &w_a;
        let change = (&h_next - &hk).norm() / h_next.norm().max(f64::MIN_POSITIVE);
        hk = (&h_next + h_next.transpose()) * 0.5;
        gk = (&g_next + g_next.transpose()) * 0.5;
        ak = a_next;
        if !hk.iter().all(|v| v.is_finite()) {
            return Err(DesignError::NoConvergence(what));
        }
        if change < 1e-14 {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(DesignError::NoConvergence(what));
    }
    let x = hk;
    let s = r + b.transpose() * &x * b;
    let s_inv = s.try_inverse().ok_or(DesignError::NoConvergence(what))?;
    let res =
        a.transpose() * &x * a - a.transpose() * &x * b * &s_inv * b.transpose() * &x * a + q - &x;
    let rel = res.norm() / x.norm().max(f64::MIN_POSITIVE);
    if rel.is_nan() || rel >= 1e-8 {
        return Err(DesignError::Check {
            what,
            detail: format!("relative residual {rel:.3e}"),
        });
    }
    Ok(x)
}

/// The periodic steady-state Kalman gains of `x⁺ = A x + w` (`cov w = Q`),
/// `y = C x + v` (`cov v = R`), where the rows `slow` of `y` are measured
/// only at phase 0 of every `period` steps: gains `L_j` of the measurement
/// update (`x̂ += L_j (y − C x̂)`, rows not measured at phase `j` have zero
/// columns). Iterates the Riccati recursion from the every-step steady state
/// until the phase-0 prior changes by less than 1e-12 relative.
pub fn periodic_kalman(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    slow: std::ops::Range<usize>,
    period: usize,
) -> Result<Vec<DMatrix<f64>>, DesignError> {
    let n = a.nrows();
    let ny = c.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    // Start from the every-step filter (the dual DARE).
    let mut p = dare(&a.transpose(), &c.transpose(), q, r, "estimator")?;
    let gain = |p: &DMatrix<f64>, phase: usize| -> Result<DMatrix<f64>, DesignError> {
        let rows: Vec<usize> = (0..ny)
            .filter(|i| phase == 0 || !slow.contains(i))
            .collect();
        let cj = c.select_rows(&rows);
        let rj = r.select_rows(&rows).select_columns(&rows);
        let s = &cj * p * cj.transpose() + rj;
        let s_inv = s.try_inverse().ok_or(DesignError::Check {
            what: "estimator",
            detail: "singular innovation covariance".into(),
        })?;
        let lj = p * cj.transpose() * s_inv;
        let mut full = DMatrix::zeros(n, ny);
        for (k, &i) in rows.iter().enumerate() {
            full.set_column(i, &lj.column(k));
        }
        Ok(full)
    };
    for _ in 0..100_000 {
        let start = p.clone();
        for phase in 0..period {
            let l = gain(&p, phase)?;
            // Joseph form with the full C and R: unmeasured rows have zero gain.
            let ikc = &eye - &l * c;
            let post = &ikc * &p * ikc.transpose() + &l * r * l.transpose();
            p = a * post * a.transpose() + q;
            p = (&p + p.transpose()) * 0.5;
        }
        let change = (&p - &start).norm() / p.norm();
        if !change.is_finite() {
            return Err(DesignError::NoConvergence("periodic estimator"));
        }
        if change < 1e-12 {
            return (0..period)
                .map(|j| {
                    let mut pj = p.clone();
                    for phase in 0..j {
                        let l = gain(&pj, phase)?;
                        let ikc = &eye - &l * c;
                        let post = &ikc * &pj * ikc.transpose() + &l * r * l.transpose();
                        pj = a * post * a.transpose() + q;
                    }
                    gain(&pj, j)
                })
                .collect();
        }
    }
    Err(DesignError::NoConvergence("periodic estimator"))
}

/// A finished design: the gains hpsd loads and what the linear model
/// predicts for them.
#[derive(Debug, Clone)]
pub struct Design {
    /// The gains.
    pub gains: LqgGains,
    /// The options it was made with.
    pub options: DesignOptions,
    /// Predicted closed-loop figures on the design road (linear model).
    pub predicted: Predicted,
}

/// What the linear closed loop predicts on the design road.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Predicted {
    /// Wk-weighted body acceleration rms, m/s².
    pub wk_rms_m_s2: f64,
    /// Dynamic tyre load rms / static load.
    pub dtl_rms: f64,
    /// Stroke rms, m.
    pub stroke_rms_m: f64,
    /// Spool command rms.
    pub spool_rms: f64,
}

fn design_scales(n: usize) -> DVector<f64> {
    use idx::*;
    let mut s = DVector::from_element(n, 1.0);
    s[S] = 0.01;
    s[VS] = 0.1;
    s[DELTA] = 1e-3;
    s[VU] = 0.3;
    for i in [PB, PA, PGB, PGA] {
        s[i] = 1e5;
    }
    s[X] = 0.1;
    s[XD] = 50.0;
    s[D] = 100.0;
    s
}

/// The model of a plant discretised at the control period, in the scaled
/// coordinates the design computes in (`x = T x̃`, `y = Y ỹ`), with its
/// process and measurement noise.
struct Discrete {
    model: LinearModel,
    ad: DMatrix<f64>,
    bd: DMatrix<f64>,
    c_s: DMatrix<f64>,
    qd: DMatrix<f64>,
    rd: DMatrix<f64>,
    t: DVector<f64>,
    ys: DVector<f64>,
}

impl Discrete {
    fn new(p: &PlantParams, o: &DesignOptions, dt_s: f64) -> Result<Discrete, DesignError> {
        let m = LinearModel::new(p, o)?;
        let t = design_scales(NX);
        let tm = DMatrix::from_diagonal(&t);
        let tm_inv = DMatrix::from_diagonal(&t.map(|v| 1.0 / v));
        let ys = DVector::from_row_slice(&[1e-3, 1.0, 10.0, 1e5, 1e5]);
        let ym_inv = DMatrix::from_diagonal(&ys.map(|v| 1.0 / v));
        let a_s = &tm_inv * &m.a * &tm;
        let b_s = &tm_inv * &m.b_u;
        let g_s = &tm_inv * &m.g;
        let c_s = &ym_inv * &m.c * &tm;
        let (ad, bd) = c2d(&a_s, &b_s, dt_s);
        let road = RoadInput::new(o.road_gd0_m3, o.speed_m_s).map_err(|e| DesignError::Check {
            what: "design road",
            detail: e.to_string(),
        })?;
        let w_int = DMatrix::from_diagonal(&DVector::from_row_slice(&[
            road.velocity_intensity_m2_s(),
            o.load_intensity_n2_s,
            o.flow_intensity_m6_s,
            o.flow_intensity_m6_s,
        ]));
        let qd = van_loan(&a_s, &(&g_s * &w_int * g_s.transpose()), dt_s);
        // Measurement noise: the sensors' noise and their CAN quantisation.
        let sp = &p.sensors;
        let q2 = |lsb: f64| lsb * lsb / 12.0;
        let r_si = [
            sp.stroke_noise_m.powi(2) + q2(1e-5),
            sp.body_accel_noise_m_s2.powi(2) + q2(1e-3),
            sp.wheel_accel_noise_m_s2.powi(2) + q2(1e-2),
            sp.pressure_noise_pa.powi(2) + q2(1e3),
            sp.pressure_noise_pa.powi(2) + q2(1e3),
        ];
        let rd = DMatrix::from_diagonal(&DVector::from_iterator(
            NY,
            r_si.iter().zip(ys.iter()).map(|(r, s)| r / (s * s)),
        ));
        Ok(Discrete {
            model: m,
            ad,
            bd,
            c_s,
            qd,
            rd,
            t,
            ys,
        })
    }

    /// The plant in SI: `(A, b, C, Q_d, R_d)`.
    fn si(&self) -> SiPlant {
        let tm = DMatrix::from_diagonal(&self.t);
        let tm_inv = DMatrix::from_diagonal(&self.t.map(|v| 1.0 / v));
        let ys = &self.ys;
        let rd = DMatrix::from_fn(NY, NY, |i, j| self.rd[(i, j)] * ys[i] * ys[j]);
        (
            &tm * &self.ad * &tm_inv,
            &tm * &self.bd,
            self.model.c.clone(),
            &tm * &self.qd * &tm,
            rd,
        )
    }
}

/// The nominal design `g` on the plant `p` (the design road and noise of
/// `o`): what the linear closed loop predicts, and the spectral radius of
/// its map over one pressure period (below 1: stable; the load state and
/// the oil-transfer mode, which no loop moves, left out). For the
/// robustness check on perturbed plants.
pub fn evaluate_on(
    p: &PlantParams,
    o: &DesignOptions,
    g: &LqgGains,
) -> Result<(Predicted, f64), DesignError> {
    let d = Discrete::new(p, o, g.dt_s)?;
    let plant = d.si();
    // The oil-transfer mode: the open loop's real eigenvalue nearest the
    // fictitious leak's rate.
    let leak = d
        .model
        .a
        .complex_eigenvalues()
        .iter()
        .filter(|z| z.im == 0.0)
        .map(|z| z.re)
        .min_by(|a, b| {
            (a + 1.0 / o.leak_tau_s)
                .abs()
                .total_cmp(&(b + 1.0 / o.leak_tau_s).abs())
        })
        .unwrap_or(0.0);
    let transfer = (leak * g.dt_s * g.pressure_every as f64).exp();
    let radius = closed_loop_radius(&plant, g, transfer);
    if radius.is_nan() || radius >= 1.0 {
        return Ok((
            Predicted {
                wk_rms_m_s2: f64::INFINITY,
                dtl_rms: f64::INFINITY,
                stroke_rms_m: f64::INFINITY,
                spool_rms: f64::INFINITY,
            },
            radius,
        ));
    }
    Ok((predict(&d.model, &plant, g)?, radius))
}

/// The feedback on the load state that makes `u = −k x̂` regulate to the
/// steady state `x*(d)` carrying the load `d` at zero stroke error: with
/// `(A − I) x* + b u* = 0`, `s* = 0` and `d` given, `u = −k_free (x̂ − x*)
/// + u*` is `−k x̂` with `k_d = −(k_free·x*/d + u*/d)`.
fn load_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &SMatrix<f64, 1, NX>,
    k_previous: f64,
) -> Result<f64, DesignError> {
    let n = NX;
    let free: Vec<usize> = (0..n).filter(|&i| i != idx::D).collect();
    let rows: Vec<usize> = (0..n).filter(|&i| i != idx::D).collect();
    // Unknowns: x_free (n − 1) and u*; equations: the n − 1 state rows and s = 0.
    let m = free.len() + 1;
    let mut lhs = DMatrix::<f64>::zeros(m, m);
    let mut rhs = DVector::<f64>::zeros(m);
    for (r, &i) in rows.iter().enumerate() {
        for (c, &j) in free.iter().enumerate() {
            lhs[(r, c)] = a[(i, j)] - if i == j { 1.0 } else { 0.0 };
        }
        lhs[(r, m - 1)] = b[(i, 0)];
        rhs[r] = -a[(i, idx::D)];
    }
    lhs[(m - 1, idx::S)] = 1.0;
    // Row scaling for the solve (the pressure rows are large).
    for r in 0..m {
        let sc = lhs.row(r).amax().max(f64::MIN_POSITIVE);
        for c in 0..m {
            lhs[(r, c)] /= sc;
        }
        rhs[r] /= sc;
    }
    let sol = lhs
        .svd(true, true)
        .solve(&rhs, 1e-14)
        .map_err(|e| DesignError::Check {
            what: "load feed-forward",
            detail: e.to_string(),
        })?;
    let mut kx = 0.0;
    for (c, &j) in free.iter().enumerate() {
        kx += k[(0, j)] * sol[c];
    }
    let u_star = sol[m - 1];
    // u* = −k_x x* − k_d − k_p u* at the steady state.
    let g = -(kx + (1.0 + k_previous) * u_star);
    if !g.is_finite() {
        return Err(DesignError::Check {
            what: "load feed-forward",
            detail: format!("gain {g}"),
        });
    }
    Ok(g)
}

/// The design options a scheduled regulator may change (the rest, the
/// model's and the filter's, are the nominal design's: one estimator serves
/// every regulator).
/// (The first seven of [`OPTION_NAMES`].)
pub const SCHEDULE_OPTION_NAMES: &[&str] = OPTION_NAMES.split_at(7).0;

/// A gain schedule to design (`hps-tune design --schedule FILE`): the
/// roughness envelope's time constants, where the nominal design sits, and
/// the other regulators, each at its wheel-acceleration rms with the weights
/// it changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleOptions {
    /// Rise time constant of the roughness envelope, s.
    pub attack_s: f64,
    /// Fall time constant, s.
    pub release_s: f64,
    /// Wheel-acceleration rms at which the nominal design applies, m/s².
    pub nominal_wheel_accel_rms_m_s2: f64,
    /// The other regulators.
    pub point: Vec<SchedulePoint>,
}

/// One scheduled regulator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SchedulePoint {
    /// Wheel-acceleration rms at which it applies, m/s².
    pub wheel_accel_rms_m_s2: f64,
    /// The weights it changes ([`SCHEDULE_OPTION_NAMES`]).
    #[serde(flatten)]
    pub weights: BTreeMap<String, f64>,
}

impl ScheduleOptions {
    /// Parse a schedule file's text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<ScheduleOptions, DesignError> {
        let so: ScheduleOptions = toml::from_str(text).map_err(|e| DesignError::Check {
            what: "schedule file",
            detail: format!("{origin}: {}", e.to_string().trim().replace('\n', " ")),
        })?;
        for (i, pt) in so.point.iter().enumerate() {
            for name in pt.weights.keys() {
                if !SCHEDULE_OPTION_NAMES.contains(&name.as_str()) {
                    return Err(DesignError::Check {
                        what: "schedule file",
                        detail: format!(
                            "{origin}: point[{i}]: `{name}` is not a regulator weight; a point may set {}",
                            SCHEDULE_OPTION_NAMES.join(", ")
                        ),
                    });
                }
            }
        }
        Ok(so)
    }

    /// Set `name` (without the `schedule.` prefix): `attack_s`,
    /// `release_s`, `nominal_wheel_accel_rms_m_s2`, or `point<i>.<key>` with
    /// `<key>` the point's `wheel_accel_rms_m_s2` or one of
    /// [`SCHEDULE_OPTION_NAMES`] (what the tuner's axes `schedule.…` set).
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), DesignError> {
        let unknown = || DesignError::UnknownOption(format!("schedule.{name}"));
        match name {
            "attack_s" => self.attack_s = value,
            "release_s" => self.release_s = value,
            "nominal_wheel_accel_rms_m_s2" => self.nominal_wheel_accel_rms_m_s2 = value,
            _ => {
                let (point, key) = name
                    .strip_prefix("point")
                    .and_then(|r| r.split_once('.'))
                    .ok_or_else(unknown)?;
                let i: usize = point.parse().map_err(|_| unknown())?;
                let pt = self.point.get_mut(i).ok_or_else(unknown)?;
                if key == "wheel_accel_rms_m_s2" {
                    pt.wheel_accel_rms_m_s2 = value;
                } else if SCHEDULE_OPTION_NAMES.contains(&key) {
                    pt.weights.insert(key.to_string(), value);
                } else {
                    return Err(unknown());
                }
            }
        }
        Ok(())
    }

    /// The names [`ScheduleOptions::set`] takes for this schedule, with the
    /// `schedule.` prefix.
    pub fn names(&self) -> Vec<String> {
        let mut v: Vec<String> = ["attack_s", "release_s", "nominal_wheel_accel_rms_m_s2"]
            .iter()
            .map(|n| format!("schedule.{n}"))
            .collect();
        for i in 0..self.point.len() {
            v.push(format!("schedule.point{i}.wheel_accel_rms_m_s2"));
            for n in SCHEDULE_OPTION_NAMES {
                v.push(format!("schedule.point{i}.{n}"));
            }
        }
        v
    }

    /// The options of point `i`: the nominal ones with its weights.
    pub fn point_options(
        &self,
        nominal: &DesignOptions,
        i: usize,
    ) -> Result<DesignOptions, DesignError> {
        let mut o = *nominal;
        for (name, &v) in &self.point[i].weights {
            o.set(name, v)?;
        }
        Ok(o)
    }
}

/// The regulators of a schedule, the nominal `(k, k_i)` among them, in the
/// order and layout hpsd reads; and each one's design weights.
fn scheduled_regulators(
    dm: &Discrete,
    a_si: &DMatrix<f64>,
    b_si: &DMatrix<f64>,
    o: &DesignOptions,
    so: &ScheduleOptions,
    nominal: rt::Feedback,
    dt_s: f64,
) -> Result<(rt::Schedule, Vec<BTreeMap<String, f64>>), DesignError> {
    let mut all = vec![rt::ScheduledRegulator {
        wheel_accel_rms_m_s2: so.nominal_wheel_accel_rms_m_s2,
        feedback: nominal,
        design: BTreeMap::new(),
        nominal: true,
    }];
    for (i, pt) in so.point.iter().enumerate() {
        let oi = so.point_options(o, i)?;
        all.push(rt::ScheduledRegulator {
            wheel_accel_rms_m_s2: pt.wheel_accel_rms_m_s2,
            feedback: regulator(dm, a_si, b_si, &oi, dt_s)?,
            design: pt.weights.clone(),
            nominal: false,
        });
    }
    rt::Schedule::assemble(so.attack_s, so.release_s, all).map_err(|detail| DesignError::Check {
        what: "schedule",
        detail,
    })
}

/// The LQR of the weights of `o` on the discretised model `dm` (SI model
/// `a_si`, `b_si` for the load feed-forward): the state feedback, its entry
/// on the load state the load's feed-forward, and the integral feedback.
fn regulator(
    dm: &Discrete,
    a_si: &DMatrix<f64>,
    b_si: &DMatrix<f64>,
    o: &DesignOptions,
    dt_s: f64,
) -> Result<rt::Feedback, DesignError> {
    let m = &dm.model;
    let (ad, bd, t) = (&dm.ad, &dm.bd, &dm.t);
    let n = NX;
    let t_inv = t.map(|v| 1.0 / v);
    let tm = DMatrix::from_diagonal(t);
    // Regulator: the model without the load state, plus the stroke integral.
    let keep: Vec<usize> = (0..n).filter(|&i| i != idx::D).collect();
    let nr = keep.len() + 1;
    let mut ar = DMatrix::zeros(nr, nr);
    let mut br = DMatrix::zeros(nr, 1);
    for (r, &i) in keep.iter().enumerate() {
        for (c, &j) in keep.iter().enumerate() {
            ar[(r, c)] = ad[(i, j)];
        }
        br[(r, 0)] = bd[(i, 0)];
    }
    // z⁺ = z + dt·s, with s = T_s·s̃; z scaled by 1e-3 m·s.
    let z_scale = 1e-3;
    ar[(nr - 1, 0)] = dt_s * t[idx::S] / z_scale;
    ar[(nr - 1, nr - 1)] = 1.0;
    let cost_rows = |row: &DMatrix<f64>| -> DMatrix<f64> {
        let scaled = row * &tm;
        DMatrix::from_fn(1, nr, |_, c| {
            if c < keep.len() {
                scaled[(0, keep[c])]
            } else {
                0.0
            }
        })
    };
    let c_wk = cost_rows(&m.c_wk);
    let c_dtl = cost_rows(&m.c_dtl);
    let c_acc = cost_rows(&m.a.rows(idx::VS, 1).clone_owned());
    let mut c_s_row = DMatrix::zeros(1, nr);
    c_s_row[(0, 0)] = t[idx::S];
    let mut c_z = DMatrix::zeros(1, nr);
    c_z[(0, nr - 1)] = z_scale;
    let qr = c_wk.transpose() * &c_wk * o.rho_wk
        + c_acc.transpose() * &c_acc * o.rho_accel
        + c_dtl.transpose() * &c_dtl * o.rho_dtl
        + c_s_row.transpose() * &c_s_row * o.rho_stroke
        + c_z.transpose() * &c_z * o.rho_integral;
    let lqr = |a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: f64| {
        let rr = DMatrix::from_element(1, 1, r);
        let x = dare(a, b, q, &rr, "regulator")?;
        let s = &rr + b.transpose() * &x * b;
        Ok::<_, DesignError>(
            s.try_inverse()
                .ok_or(DesignError::NoConvergence("regulator"))?
                * b.transpose()
                * &x
                * a,
        )
    };
    // Without a weight on the command's change: u = −k_r x_r. With one,
    // the previous command is a state and its change the input,
    // u = u_prev + v, v = −K [x_r; u_prev], the spool weight on u_prev
    // (the cost shifted by one period, so no cross term):
    // u = −K_x x_r − (K_u − 1) u_prev.
    let (k_r, k_previous) = if o.r_spool_step > 0.0 {
        let na = nr + 1;
        let mut aa = DMatrix::zeros(na, na);
        aa.view_mut((0, 0), (nr, nr)).copy_from(&ar);
        aa.view_mut((0, nr), (nr, 1)).copy_from(&br);
        aa[(nr, nr)] = 1.0;
        let mut ba = DMatrix::zeros(na, 1);
        ba.view_mut((0, 0), (nr, 1)).copy_from(&br);
        ba[(nr, 0)] = 1.0;
        let mut qa = DMatrix::zeros(na, na);
        qa.view_mut((0, 0), (nr, nr)).copy_from(&qr);
        qa[(nr, nr)] = o.r_spool;
        let ka = lqr(&aa, &ba, &qa, o.r_spool_step)?;
        (ka.columns(0, nr).clone_owned(), ka[(0, nr)] - 1.0)
    } else {
        (lqr(&ar, &br, &qr, o.r_spool)?, 0.0)
    };
    // Back to SI: x̃ = T⁻¹ x, so k_SI = k̃ T⁻¹, L_SI = T L̃ Y⁻¹, A_SI = T Ã T⁻¹.
    let mut k = SMatrix::<f64, 1, NX>::zeros();
    for (c, &j) in keep.iter().enumerate() {
        k[(0, j)] = k_r[(0, c)] * t_inv[j];
    }
    let k_integral = k_r[(0, nr - 1)] / z_scale;
    // The load's feed-forward: regulate to the steady state that carries
    // the estimated load at the stroke setpoint, not to the unloaded one
    // (else the feedback fights a payload or a load transfer until the
    // integral, or the full car's levelling, undoes it).
    k[(0, idx::D)] = load_gain(a_si, b_si, &k, k_previous)?;
    Ok(rt::Feedback {
        k,
        k_integral,
        k_previous,
    })
}

/// The lift-off reflex's settings ([`rt::Reflex`]); its masses and gravity
/// come from the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReflexOptions {
    /// Share of the static tyre load below which the tyre is off the road.
    pub liftoff_load_share: f64,
    /// The spool requested while it is.
    pub spool: f64,
    /// Roughness envelope at and above which the reflex is off, m/s²
    /// (infinite: always on).
    pub max_wheel_accel_rms_m_s2: f64,
    /// The overload floor: share of the static tyre load above which the
    /// command is at least `overload_spool_min` (infinite: no floor).
    pub overload_load_share: f64,
    /// The overload floor's lowest command.
    pub overload_spool_min: f64,
    /// Roughness envelope at and above which the overload floor is off,
    /// m/s² (infinite: always on).
    pub overload_max_wheel_accel_rms_m_s2: f64,
    /// The rebound-stop guard's stroke above the setpoint, m (infinite:
    /// off), and its highest command.
    pub rebound_stop_stroke_m: f64,
    /// The rebound-stop guard's highest command.
    pub rebound_stop_spool_max: f64,
    /// The peak guard's body acceleration, m/s² (infinite: off).
    pub peak_body_accel_m_s2: f64,
    /// The peak guard's least command against the acceleration.
    pub peak_spool: f64,
}

/// The load share of [`ReflexOptions`] unless one is given.
pub const DEFAULT_LIFTOFF_LOAD_SHARE: f64 = 0.05;

/// The names of [`ReflexOptions`]' settings among a tuner candidate's
/// weights.
pub const REFLEX_WEIGHTS: [&str; 10] = [
    "reflex.spool",
    "reflex.liftoff_load_share",
    "reflex.max_wheel_accel_rms_m_s2",
    "reflex.overload_load_share",
    "reflex.overload_spool_min",
    "reflex.overload_max_wheel_accel_rms_m_s2",
    "reflex.rebound_stop_stroke_m",
    "reflex.rebound_stop_spool_max",
    "reflex.peak_body_accel_m_s2",
    "reflex.peak_spool",
];

impl ReflexOptions {
    /// The reflex the `reflex.…` entries of `weights` give (other entries
    /// are ignored): none without any; `reflex.spool` is needed, the load
    /// share defaults to [`DEFAULT_LIFTOFF_LOAD_SHARE`], the roughness
    /// limit to always on, the overload floor to none (its share and its
    /// spool go together), its roughness limit to the reflex's, the guards
    /// to off (each limit and its spool go together). Errs naming what is
    /// missing.
    pub fn from_weights(weights: &BTreeMap<String, f64>) -> Result<Option<Self>, String> {
        let get = |name: &str| weights.get(name).copied();
        let named = weights.keys().any(|k| REFLEX_WEIGHTS.contains(&k.as_str()));
        let (overload_load_share, overload_spool_min) = rt::Reflex::overload_floor(
            get("reflex.overload_load_share"),
            get("reflex.overload_spool_min"),
        )?;
        let (rebound_stop_stroke_m, rebound_stop_spool_max) = rt::Reflex::rebound_stop(
            get("reflex.rebound_stop_stroke_m"),
            get("reflex.rebound_stop_spool_max"),
        )?;
        let (peak_body_accel_m_s2, peak_spool) =
            rt::Reflex::peak_guard(get("reflex.peak_body_accel_m_s2"), get("reflex.peak_spool"))?;
        let max_wheel_accel_rms_m_s2 =
            get("reflex.max_wheel_accel_rms_m_s2").unwrap_or(f64::INFINITY);
        match get("reflex.spool") {
            None if named => {
                Err("a reflex setting without `reflex.spool`: the reflex needs its spool".into())
            }
            None => Ok(None),
            Some(spool) => Ok(Some(Self {
                liftoff_load_share: get("reflex.liftoff_load_share")
                    .unwrap_or(DEFAULT_LIFTOFF_LOAD_SHARE),
                spool,
                max_wheel_accel_rms_m_s2,
                overload_load_share,
                overload_spool_min,
                overload_max_wheel_accel_rms_m_s2: get("reflex.overload_max_wheel_accel_rms_m_s2")
                    .unwrap_or(max_wheel_accel_rms_m_s2),
                rebound_stop_stroke_m,
                rebound_stop_spool_max,
                peak_body_accel_m_s2,
                peak_spool,
            })),
        }
    }
}

/// The reflex of `o` for the quarter car of `p`, checked as hpsd checks it.
pub fn reflex(p: &PlantParams, o: &ReflexOptions) -> Result<rt::Reflex, DesignError> {
    let r = rt::Reflex {
        sprung_mass_kg: p.vehicle.m_s_kg,
        unsprung_mass_kg: p.vehicle.m_u_kg,
        g_m_s2: p.vehicle.g_m_s2,
        liftoff_load_share: o.liftoff_load_share,
        spool: o.spool,
        max_wheel_accel_rms_m_s2: o.max_wheel_accel_rms_m_s2,
        overload_load_share: o.overload_load_share,
        overload_spool_min: o.overload_spool_min,
        overload_max_wheel_accel_rms_m_s2: o.overload_max_wheel_accel_rms_m_s2,
        rebound_stop_stroke_m: o.rebound_stop_stroke_m,
        rebound_stop_spool_max: o.rebound_stop_spool_max,
        peak_body_accel_m_s2: o.peak_body_accel_m_s2,
        peak_spool: o.peak_spool,
    };
    r.check("the reflex")
        .map_err(|e| DesignError::Refused(e.to_string()))?;
    Ok(r)
}

fn reflex_toml(s: &mut String, r: &rt::Reflex) {
    let _ = writeln!(s, "sprung_mass_kg = {:e}", r.sprung_mass_kg);
    let _ = writeln!(s, "unsprung_mass_kg = {:e}", r.unsprung_mass_kg);
    let _ = writeln!(s, "g_m_s2 = {:e}", r.g_m_s2);
    let _ = writeln!(s, "liftoff_load_share = {:e}", r.liftoff_load_share);
    let _ = writeln!(s, "spool = {:e}", r.spool);
    if r.max_wheel_accel_rms_m_s2.is_finite() {
        let _ = writeln!(
            s,
            "max_wheel_accel_rms_m_s2 = {:e}",
            r.max_wheel_accel_rms_m_s2
        );
    }
    // Each limit with its command, where the limit is on (finite).
    let pairs = [
        (
            "overload_load_share",
            r.overload_load_share,
            "overload_spool_min",
            r.overload_spool_min,
        ),
        (
            "rebound_stop_stroke_m",
            r.rebound_stop_stroke_m,
            "rebound_stop_spool_max",
            r.rebound_stop_spool_max,
        ),
        (
            "peak_body_accel_m_s2",
            r.peak_body_accel_m_s2,
            "peak_spool",
            r.peak_spool,
        ),
    ];
    for (limit_key, limit, spool_key, spool) in pairs {
        if limit.is_finite() {
            let _ = writeln!(s, "{limit_key} = {limit:e}");
            let _ = writeln!(s, "{spool_key} = {spool:e}");
        }
    }
    // The floor's gate only where it is not the reflex's (`inf`: TOML's
    // infinity, on every road).
    if r.overload_max_wheel_accel_rms_m_s2 != r.max_wheel_accel_rms_m_s2 {
        let _ = writeln!(
            s,
            "overload_max_wheel_accel_rms_m_s2 = {:e}",
            r.overload_max_wheel_accel_rms_m_s2
        );
    }
}

/// Design the LQG of the quarter car of `p` at the control period `dt_s`
/// with the pressure frame every `pressure_every` periods.
pub fn design(
    p: &PlantParams,
    o: &DesignOptions,
    dt_s: f64,
    pressure_every: usize,
) -> Result<Design, DesignError> {
    design_scheduled(p, o, None, dt_s, pressure_every)
}

/// [`design`] with the regulators of `schedule` besides the nominal one
/// (each the LQR of the nominal options with the point's weights), for
/// hpsd's gain schedule on the road's roughness ([`rt::Schedule`]).
pub fn design_scheduled(
    p: &PlantParams,
    o: &DesignOptions,
    schedule: Option<&ScheduleOptions>,
    dt_s: f64,
    pressure_every: usize,
) -> Result<Design, DesignError> {
    o.check()?;
    if !(1..=rt::MAX_PHASES).contains(&pressure_every) {
        return Err(DesignError::Option {
            key: "pressure_every",
            value: pressure_every as f64,
            allowed: "must be 1 to 16 periods",
        });
    }
    let dm = Discrete::new(p, o, dt_s)?;
    let m = &dm.model;
    let (ad, t) = (&dm.ad, &dm.t);
    let tm = DMatrix::from_diagonal(t);
    let ym_inv = DMatrix::from_diagonal(&dm.ys.map(|v| 1.0 / v));
    let l_s = periodic_kalman(
        ad,
        &dm.c_s,
        &dm.qd,
        &dm.rd,
        rt::FIRST_PRESSURE_OUTPUT..NY,
        pressure_every,
    )?;
    let plant_si = dm.si();
    let (a_si, b_si, c_si, _, _) = &plant_si;
    let nominal = regulator(&dm, a_si, b_si, o, dt_s)?;
    let (k, k_integral, k_previous) = (nominal.k, nominal.k_integral, nominal.k_previous);
    let (schedule, schedule_design) = match schedule {
        None => (None, Vec::new()),
        Some(so) => {
            let (s, d) = scheduled_regulators(&dm, a_si, b_si, o, so, nominal, dt_s)?;
            (Some(s), d)
        }
    };
    let mut l = [SMatrix::<f64, NX, NY>::zeros(); rt::MAX_PHASES];
    for (j, lj) in l_s.iter().enumerate() {
        let si = &tm * lj * &ym_inv;
        l[j] = SMatrix::<f64, NX, NY>::from_fn(|r, c| si[(r, c)]);
    }
    let mut design_map = BTreeMap::new();
    for (name, v) in o.entries() {
        design_map.insert(name.to_string(), v);
    }
    let gains = LqgGains {
        dt_s,
        pressure_every,
        p_b_op_pa: m.p_static_pa.0,
        p_a_op_pa: m.p_static_pa.1,
        a: SMatrix::<f64, NX, NX>::from_fn(|i, j| a_si[(i, j)]),
        b: SMatrix::<f64, NX, 1>::from_fn(|i, _| b_si[(i, 0)]),
        c: SMatrix::<f64, NY, NX>::from_fn(|i, j| c_si[(i, j)]),
        l,
        k,
        k_integral,
        k_previous,
        integral_limit_m_s: o.integral_limit_m_s,
        load_filter_s: o.load_filter_s,
        schedule,
        reflex: None,
        design: design_map,
        schedule_design,
    };
    let predicted = predict(m, &plant_si, &gains)?;
    let mut gains = gains;
    for (name, v) in [
        ("predicted_wk_rms_m_s2", predicted.wk_rms_m_s2),
        ("predicted_dtl_rms", predicted.dtl_rms),
        ("predicted_stroke_rms_m", predicted.stroke_rms_m),
        ("predicted_spool_rms", predicted.spool_rms),
    ] {
        gains.design.insert(name.into(), v);
    }
    // hpsd's own checks, on the text it will read.
    let text = to_toml(&gains, "");
    let back = LqgGains::from_toml_str(&text, "the design")
        .map_err(|e| DesignError::Refused(e.to_string()))?;
    Ok(Design {
        gains: back,
        options: *o,
        predicted,
    })
}

/// A plant in SI: `(A, b, C, Q_d, R_d)`.
type SiPlant = (
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
);

/// One period of the closed loop of `plant` with the controller `g`, per
/// phase `j`: the map `F_j` of `[x, x̂⁻, z, d_lp]`, its noise covariance,
/// and the command's rows over the state and the measurement noise.
type StepMap = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

fn step_maps(plant: &SiPlant, g: &LqgGains) -> Vec<StepMap> {
    let n = NX;
    // [x, x̂⁻, z, d_lp]
    let nc = 2 * n + 2;
    let (iz, il) = (2 * n, 2 * n + 1);
    let (a_p, b_p, c_p, qd, rd) = plant;
    let a = DMatrix::from_fn(n, n, |i, j| g.a[(i, j)]);
    let b = DMatrix::from_fn(n, 1, |i, _| g.b[i]);
    let c = DMatrix::from_fn(NY, n, |i, j| g.c[(i, j)]);
    // The load term goes through the low-pass: u = −k' x̂ − k_d d_lp⁺ − k_i z,
    // d_lp⁺ = (1 − α) d_lp + α x̂_D.
    let kd = g.k[(0, idx::D)];
    let alpha = if g.load_filter_s > 0.0 {
        g.dt_s / (g.load_filter_s + g.dt_s)
    } else {
        1.0
    };
    let k_eff = DMatrix::from_fn(
        1,
        n,
        |_, j| {
            if j == idx::D {
                alpha * kd
            } else {
                g.k[(0, j)]
            }
        },
    );
    let u_l = -kd * (1.0 - alpha);
    let eye = DMatrix::<f64>::identity(n, n);
    let mut maps = Vec::new();
    for j in 0..g.pressure_every {
        let mut lj = DMatrix::from_fn(n, NY, |r, cc| g.l[j][(r, cc)]);
        if j > 0 {
            for r in rt::FIRST_PRESSURE_OUTPUT..NY {
                lj.column_mut(r).fill(0.0);
            }
        }
        // Posterior x̂ = x̂⁻ + L (C_p x + v − C x̂⁻);
        // x⁺ = A_p x + b_p u + w; x̂⁻⁺ = A x̂ + b u; z⁺ = z + dt x̂_s.
        let post_x = &lj * c_p;
        let post_xh = &eye - &lj * &c;
        let u_x = -&k_eff * &post_x;
        let u_xh = -&k_eff * &post_xh;
        let u_z = -g.k_integral;
        let u_v = -&k_eff * &lj;
        let mut f = DMatrix::zeros(nc, nc);
        f.view_mut((0, 0), (n, n)).copy_from(&(a_p + b_p * &u_x));
        f.view_mut((0, n), (n, n)).copy_from(&(b_p * &u_xh));
        f.view_mut((0, iz), (n, 1)).copy_from(&(b_p * u_z));
        f.view_mut((0, il), (n, 1)).copy_from(&(b_p * u_l));
        f.view_mut((n, 0), (n, n))
            .copy_from(&(&a * &post_x + &b * &u_x));
        f.view_mut((n, n), (n, n))
            .copy_from(&(&a * &post_xh + &b * &u_xh));
        f.view_mut((n, iz), (n, 1)).copy_from(&(&b * u_z));
        f.view_mut((n, il), (n, 1)).copy_from(&(&b * u_l));
        for cc in 0..n {
            f[(iz, cc)] = g.dt_s * post_x[(0, cc)];
            f[(iz, n + cc)] = g.dt_s * post_xh[(0, cc)];
            f[(il, cc)] = alpha * post_x[(idx::D, cc)];
            f[(il, n + cc)] = alpha * post_xh[(idx::D, cc)];
        }
        f[(iz, iz)] = 1.0;
        f[(il, il)] = 1.0 - alpha;
        let mut gn = DMatrix::zeros(nc, n + NY);
        gn.view_mut((0, 0), (n, n)).copy_from(&eye);
        gn.view_mut((0, n), (n, NY)).copy_from(&(b_p * &u_v));
        gn.view_mut((n, n), (n, NY))
            .copy_from(&(&a * &lj + &b * &u_v));
        for cc in 0..NY {
            gn[(iz, n + cc)] = g.dt_s * lj[(0, cc)];
            gn[(il, n + cc)] = alpha * lj[(idx::D, cc)];
        }
        let mut noise = DMatrix::zeros(n + NY, n + NY);
        noise.view_mut((0, 0), (n, n)).copy_from(qd);
        noise.view_mut((n, n), (NY, NY)).copy_from(rd);
        let qn = &gn * noise * gn.transpose();
        // The command's row over the state, with its z and d_lp entries.
        let mut cu = DMatrix::zeros(1, nc);
        cu.view_mut((0, 0), (1, n)).copy_from(&u_x);
        cu.view_mut((0, n), (1, n)).copy_from(&u_xh);
        cu[(0, iz)] = u_z;
        cu[(0, il)] = u_l;
        maps.push((f, qn, cu, u_v));
    }
    maps
}

/// Spectral radius of the closed loop of `plant` and `g` over one pressure
/// period, without the load states (a random walk no loop acts on) and
/// without the oil-transfer mode at `transfer` (the multiplier of the
/// fictitious leak's mode: no input moves it, so it is the same in every
/// loop and says nothing about the controller).
fn closed_loop_radius(plant: &SiPlant, g: &LqgGains, transfer: f64) -> f64 {
    let n = NX;
    let nc = 2 * n + 2;
    let mut phi = DMatrix::<f64>::identity(nc, nc);
    for (f, ..) in step_maps(plant, g) {
        phi = f * phi;
    }
    let keep: Vec<usize> = (0..nc)
        .filter(|&i| i != idx::D && i != n + idx::D)
        .collect();
    let reduced = rt::balance(&phi.select_rows(&keep).select_columns(&keep));
    let mut mags: Vec<(f64, f64)> = reduced
        .complex_eigenvalues()
        .iter()
        .map(|z| ((z.re - transfer).abs() + z.im.abs(), z.norm()))
        .collect();
    mags.sort_by(|a, b| a.0.total_cmp(&b.0));
    if mags.first().is_some_and(|m| m.0 < 1e-6) {
        mags.remove(0);
    }
    mags.iter().map(|m| m.1).fold(0.0, f64::max)
}

/// The linear closed loop's stationary figures: the plant `plant` (SI)
/// under the controller `g` (estimator with its phase gains, feedback,
/// integral), the periodic covariance over whole pressure periods, averaged
/// over the phases.
fn predict(m: &LinearModel, plant: &SiPlant, g: &LqgGains) -> Result<Predicted, DesignError> {
    let n = NX;
    let nc = 2 * n + 2;
    let rd = plant.4.clone();
    let step_maps = step_maps(plant, g);
    // The load state is a random walk: drop its noise for the stationary figures.
    let drop_load = |s: &mut DMatrix<f64>| {
        for i in [idx::D, n + idx::D] {
            s.row_mut(i).fill(0.0);
            s.column_mut(i).fill(0.0);
        }
    };
    // One pressure period as one map: Σ⁺ = Φ Σ Φᵀ + Q_P; its fixed point by
    // doubling (S ← S + A S Aᵀ, A ← A²), which settles in a few dozen steps
    // where stepping would take the slowest mode's 10⁵ periods.
    let mut phi = DMatrix::<f64>::identity(nc, nc);
    let mut q_p = DMatrix::<f64>::zeros(nc, nc);
    for (f, qn, ..) in &step_maps {
        let mut qn = qn.clone();
        drop_load(&mut qn);
        q_p = f * &q_p * f.transpose() + qn;
        phi = f * phi;
    }
    drop_load(&mut phi);
    let mut sums = [0.0f64; 4];
    let mut converged = false;
    let (mut a_k, mut s_k) = (phi, q_p);
    for _ in 0..64 {
        let next = &s_k + &a_k * &s_k * a_k.transpose();
        let change = (&next - &s_k).norm() / next.norm().max(f64::MIN_POSITIVE);
        s_k = next;
        a_k = &a_k * &a_k;
        if !change.is_finite() {
            break;
        }
        if change < 1e-13 {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(DesignError::Check {
            what: "closed-loop prediction",
            detail: "the covariance did not settle (unstable or too slow)".into(),
        });
    }
    let mut sigma = s_k;
    let c_wk = DMatrix::from_fn(1, nc, |_, j| if j < n { m.c_wk[(0, j)] } else { 0.0 });
    let c_dtl = DMatrix::from_fn(1, nc, |_, j| if j < n { m.c_dtl[(0, j)] } else { 0.0 });
    let c_s = DMatrix::from_fn(1, nc, |_, j| if j == idx::S { 1.0 } else { 0.0 });
    for (f, qn, cu, u_v) in &step_maps {
        let var = |row: &DMatrix<f64>| (row * &sigma * row.transpose())[(0, 0)];
        sums[0] += var(&c_wk);
        sums[1] += var(&c_dtl);
        sums[2] += var(&c_s);
        let vv = (u_v * &rd * u_v.transpose())[(0, 0)];
        sums[3] += var(cu) + vv;
        let mut qn = qn.clone();
        drop_load(&mut qn);
        sigma = f * &sigma * f.transpose() + qn;
    }
    let p = g.pressure_every as f64;
    Ok(Predicted {
        wk_rms_m_s2: (sums[0] / p).sqrt(),
        dtl_rms: (sums[1] / p).sqrt(),
        stroke_rms_m: (sums[2] / p).sqrt(),
        spool_rms: (sums[3] / p).sqrt(),
    })
}

fn fmt_row(row: impl Iterator<Item = f64>) -> String {
    let v: Vec<String> = row.map(|x| format!("{x:e}")).collect();
    format!("[{}]", v.join(", "))
}

/// The gains file's text (the format [`LqgGains::from_toml_str`] reads),
/// with `header` as leading comment lines.
pub fn to_toml(g: &LqgGains, header: &str) -> String {
    let mut s = String::new();
    for line in header.lines() {
        let _ = writeln!(s, "# {line}");
    }
    let names = |n: &[&str]| {
        n.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(s, "format = {:?}", rt::FORMAT);
    let _ = writeln!(s, "dt_s = {:e}", g.dt_s);
    let _ = writeln!(s, "pressure_every = {}", g.pressure_every);
    let _ = writeln!(s, "p_b_op_pa = {:e}", g.p_b_op_pa);
    let _ = writeln!(s, "p_a_op_pa = {:e}", g.p_a_op_pa);
    let _ = writeln!(s, "states = [{}]", names(&rt::STATE_NAMES));
    let _ = writeln!(s, "outputs = [{}]", names(&rt::OUTPUT_NAMES));
    let _ = writeln!(s, "\n[design]");
    for (k, v) in &g.design {
        let _ = writeln!(s, "{k} = {v:e}");
    }
    let _ = writeln!(s, "\n[model]\na = [");
    for i in 0..NX {
        let _ = writeln!(s, "  {},", fmt_row(g.a.row(i).iter().copied()));
    }
    let _ = writeln!(s, "]\nb = {}", fmt_row(g.b.iter().copied()));
    let _ = writeln!(s, "c = [");
    for i in 0..NY {
        let _ = writeln!(s, "  {},", fmt_row(g.c.row(i).iter().copied()));
    }
    let _ = writeln!(s, "]\n\n[estimator]\nl = [");
    for j in 0..g.pressure_every {
        let _ = writeln!(s, "  [ # phase {j}");
        for i in 0..NX {
            let _ = writeln!(s, "    {},", fmt_row(g.l[j].row(i).iter().copied()));
        }
        let _ = writeln!(s, "  ],");
    }
    let _ = writeln!(s, "]\n\n[regulator]\nk = {}", fmt_row(g.k.iter().copied()));
    let _ = writeln!(s, "k_integral = {:e}", g.k_integral);
    if g.k_previous != 0.0 {
        let _ = writeln!(s, "k_previous_command = {:e}", g.k_previous);
    }
    let _ = writeln!(s, "integral_limit_m_s = {:e}", g.integral_limit_m_s);
    let _ = writeln!(s, "load_filter_s = {:e}", g.load_filter_s);
    if let Some(sc) = &g.schedule {
        let _ = writeln!(s, "\n[schedule]");
        let _ = writeln!(s, "attack_s = {:e}", sc.attack_s);
        let _ = writeln!(s, "release_s = {:e}", sc.release_s);
        let _ = writeln!(
            s,
            "nominal_wheel_accel_rms_m_s2 = {:e}",
            sc.wheel_accel_rms_m_s2[sc.nominal]
        );
        for i in (0..sc.len).filter(|&i| i != sc.nominal) {
            let _ = writeln!(s, "\n[[schedule.point]]");
            let _ = writeln!(s, "wheel_accel_rms_m_s2 = {:e}", sc.wheel_accel_rms_m_s2[i]);
            let _ = writeln!(s, "k = {}", fmt_row(sc.k[i].iter().copied()));
            let _ = writeln!(s, "k_integral = {:e}", sc.k_integral[i]);
            if sc.k_previous[i] != 0.0 {
                let _ = writeln!(s, "k_previous_command = {:e}", sc.k_previous[i]);
            }
            if let Some(d) = g.schedule_design.get(i).filter(|d| !d.is_empty()) {
                let v: Vec<String> = d.iter().map(|(k, v)| format!("{k} = {v:e}")).collect();
                let _ = writeln!(s, "design = {{ {} }}", v.join(", "));
            }
        }
    }
    if let Some(r) = &g.reflex {
        let _ = writeln!(s, "\n[reflex]");
        reflex_toml(&mut s, r);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_option_has_its_name_and_round_trips() {
        let d = DesignOptions::default();
        let names: Vec<&str> = d.entries().iter().map(|e| e.0).collect();
        assert_eq!(names, OPTION_NAMES);
        for (name, v) in d.entries() {
            let mut o = DesignOptions::default();
            o.set(name, v * 2.0 + 1.0).unwrap();
            let got = o.entries().into_iter().find(|e| e.0 == name).unwrap().1;
            assert_eq!(got, v * 2.0 + 1.0, "{name}");
        }
        let e = DesignOptions::default()
            .set("rho_x", 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("rho_x") && e.contains("load_filter_s"), "{e}");
    }

    #[test]
    fn dare_matches_the_scalar_closed_form() {
        // x⁺ = a x + b u, cost q x² + r u²: X solves b² X² + (r − a² r − q b²) X − q r = 0.
        let (a, b, q, r): (f64, f64, f64, f64) = (1.2, 0.5, 2.0, 0.3);
        let (qa, qb, qc) = (b * b, r - a * a * r - q * b * b, -q * r);
        let x = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
        let m = |v| DMatrix::from_element(1, 1, v);
        let got = dare(&m(a), &m(b), &m(q), &m(r), "test").unwrap();
        assert!(
            (got[(0, 0)] / x - 1.0).abs() < 1e-12,
            "{} vs {x}",
            got[(0, 0)]
        );
    }

    #[test]
    fn c2d_of_a_first_order_lag_is_exact() {
        let (a, b, dt) = (-3.0, 2.0, 0.01);
        let (phi, gamma) = c2d(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, b),
            dt,
        );
        assert!((phi[(0, 0)] - (a * dt).exp()).abs() < 1e-15);
        assert!((gamma[(0, 0)] - b / a * ((a * dt).exp() - 1.0)).abs() < 1e-15);
        // Van Loan of ẋ = a x + w: ∫ e^{2aτ} W dτ = W (e^{2a dt} − 1)/(2a).
        let w = 5.0;
        let qd = van_loan(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, w),
            dt,
        );
        let want = w * ((2.0 * a * dt).exp() - 1.0) / (2.0 * a);
        assert!((qd[(0, 0)] / want - 1.0).abs() < 1e-12);
    }

    #[test]
    fn periodic_kalman_of_period_one_is_the_steady_state_filter() {
        // Random walk x⁺ = x + w measured directly: P⁻ solves P² = Q (P + R),
        // gain L = P⁻/(P⁻ + R).
        let (q, r): (f64, f64) = (0.5, 2.0);
        let m = |v| DMatrix::from_element(1, 1, v);
        let p = (q + (q * q + 4.0 * q * r).sqrt()) / 2.0;
        let l = periodic_kalman(&m(1.0), &m(1.0), &m(q), &m(r), 1..1, 1).unwrap();
        assert!((l[0][(0, 0)] - p / (p + r)).abs() < 1e-12);
        // Measured every second step only (the row is "slow"): phase 0 has
        // the larger prior and so the larger gain; phase 1 measures nothing.
        let l2 = periodic_kalman(&m(1.0), &m(1.0), &m(q), &m(r), 0..1, 2).unwrap();
        assert!(l2[0][(0, 0)] > p / (p + r));
        assert_eq!(l2[1][(0, 0)], 0.0);
    }

    #[test]
    fn the_default_design_is_stable_and_accepted_by_hpsd() {
        let p = PlantParams::default();
        let d = design(&p, &DesignOptions::default(), 1e-3, 10).unwrap();
        let g = &d.gains;
        assert_eq!(g.pressure_every, 10);
        assert!(rt::spectral_radius(&g.regulator_loop()) < 1.0);
        let text = to_toml(g, "test");
        let back = LqgGains::from_toml_str(&text, "t").unwrap();
        assert_eq!(&back, g);
        assert!(d.predicted.wk_rms_m_s2 > 0.0 && d.predicted.wk_rms_m_s2.is_finite());
    }
}
