//! The bound: the best ride/road-holding trade-off any controller of the
//! quarter car could reach, computed by H2 norms and LQR. Pure: no I/O.
//!
//! # The plant
//! The quarter car of `config/plant.toml`, linearised about its static
//! state on a flat road, with states
//! `x_q = [s, ż_s, δ, ż_u]` — stroke `s = z_s − z_u`, body velocity, tyre
//! deflection `δ = z_r − z_u` (compression positive, about its static value)
//! and wheel velocity — and the road velocity `w = ż_r` as the disturbance:
//! ```text
//! ṡ     = ż_s − ż_u
//! m_s·z̈_s = −k·s − c·ṡ + F
//! δ̇     = w − ż_u
//! m_u·z̈_u =  k·s + c·ṡ − F + k_t·δ + c_t·(w − ż_u)
//! ```
//! `k`, `c` are the passive spring and damper with the seal friction
//! (`c = c_s + f_v` plus, optionally, the Coulomb friction by Gaussian
//! equivalent linearisation, [`QuarterCar::with_coulomb`]); `F` is an ideal
//! force actuator between body and wheel, without valve, flow or bandwidth
//! limit. Because `F` is free, the passive spring and damper change nothing
//! in the bound (any state feedback can cancel them); they only make the open
//! loop stable, so `F = 0` is the passive car and a stabilising start for
//! the Riccati iteration.
//!
//! # The road as white velocity
//! ISO 8608 gives the one-sided displacement PSD in spatial frequency,
//! `G_d(n) = G_d(n0)·(n/n0)^−2` (m³, n in cycles/m). At speed `V`, the
//! temporal frequency is `f = V·n` and `G_z(f) = G_d(f/V)/V
//! = G_d(n0)·n0²·V / f²` (m²/Hz, one-sided). The road velocity has
//! `G_ż(f) = (2πf)²·G_z(f) = 4π²·G_d(n0)·n0²·V`: flat, white. A white noise
//! `w` of intensity `W` (`E[w(t)w(t+τ)] = W·δ(τ)`) has the two-sided PSD `W`
//! per Hz, so its one-sided PSD is `2W`, and
//! ```text
//! W = 2π²·G_d(n0)·n0²·V        (m²/s², times a second)
//! ```
//! The variance of an output `y = C x` of `ẋ = A x + B w` is then `C P Cᵀ`
//! with `A P + P Aᵀ + W·B Bᵀ = 0` (the continuous Lyapunov equation; the
//! H2 norm squared times `W`). The project's road generator is band-limited
//! (0.011–2.83 cycles/m by default); the bound uses the unlimited spectrum,
//! which differs from it only outside the car's and Wk's bands.
//!
//! # Outputs
//! - Wk-weighted body acceleration: the ISO 2631-1 weighting
//!   `Wk = H_h·H_l·H_t·H_s` of [`crate::metrics::wk_gain`] as a cascade of four
//!   second-order sections in controllable canonical form ([`wk_state_space`]),
//!   driven by `z̈_s = (−k·s − c·ṡ + F)/m_s`. Wk is strictly proper (the
//!   100 Hz low-pass), so `a_w` is a state output without feed-through.
//! - Dynamic tyre load `k_t·δ / F_static`, `F_static = (m_s + m_u)·g` (the
//!   tyre damper's `c_t·δ̇` is left out: with white road velocity it has no
//!   finite variance; on the project's band-limited roads it adds < 0.1 %).
//! - Stroke `s`.
//!
//! # The actuator bound
//! On the augmented plant (quarter car + 8 Wk states, n = 12) the full-state
//! LQR minimises
//! `E[ρ_a·a_w² + ρ_t·(k_t δ/F_static)² + ρ_s·s² + r·(F/F_static)²]`. The
//! continuous algebraic Riccati equation `AᵀX + XA − X B R⁻¹ Bᵀ X + Q = 0` is
//! solved by Newton–Kleinman from `K0 = 0` (stabilising, the passive car is
//! stable): each step solves the Lyapunov equation of the closed loop
//! `(A − B K)ᵀ X + X (A − B K) + Q + Kᵀ R K = 0` and sets `K = R⁻¹ Bᵀ X`;
//! the Riccati residual is checked at the end and every closed loop's
//! eigenvalues are checked stable. The Lyapunov equations are solved by the
//! vectorised (Kronecker) form `(I ⊗ A + A ⊗ I) vec P = −vec Q`, an LU of
//! size n², cheap at n = 12. A sweep over `(ρ_t, ρ_s, r)` with `ρ_a = 1`
//! gives the closed loops' `(Wk rms, DTL rms, stroke rms)`; the points no
//! other point beats in all three are the Pareto front ([`pareto`]).
//!
//! # Grip: the tyre off the road
//! A linear model has no lift-off, but its dynamic tyre load does tell how
//! often the tyre leaves the road: with the load Gaussian of rms `σ` (as a
//! fraction of the static load), the fraction of time below −1 is
//! `Φ(−1/σ) = erfc(1/(σ√2))/2` ([`gaussian_liftoff_fraction`]). A rare
//! event's time grows much faster than the rms: on a rough road where the
//! passive car lifts off, a DTL rms a few per cent higher raises the
//! lift-off time by tens of per cent. [`dtl_for_liftoff_ratio`] inverts it:
//! the largest rms whose lift-off stays within a ratio of a reference's;
//! the front at that DTL is then the most comfort any controller can have
//! with its tyre off the road no longer than that.
use nalgebra::{Complex, DMatrix, DVector};
use std::f64::consts::{PI, TAU};

use crate::model::params::PlantParams;
use crate::road::ISO8608_N0_CYCLES_M;

/// Why a bound computation failed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BoundError {
    /// A parameter is out of range.
    #[error("bound: {key} = {value} is not allowed: {allowed}")]
    Invalid {
        /// The parameter.
        key: &'static str,
        /// Its value.
        value: f64,
        /// What would be accepted.
        allowed: &'static str,
    },
    /// The Lyapunov equation's Kronecker matrix is singular (A has a pair
    /// of eigenvalues summing to zero, e.g. a marginally stable mode).
    #[error("bound: the Lyapunov equation is singular (the system is not asymptotically stable)")]
    SingularLyapunov,
    /// A system that must be stable has an eigenvalue with real part ≥ 0.
    #[error("bound: {what} is unstable (largest eigenvalue real part {max_re} 1/s)")]
    Unstable {
        /// Which system.
        what: &'static str,
        /// Largest real part of its eigenvalues, 1/s.
        max_re: f64,
    },
    /// Newton–Kleinman did not converge or left a large Riccati residual.
    #[error("bound: the Riccati equation did not converge ({iterations} iterations, relative residual {residual:e})")]
    Riccati {
        /// Newton steps taken.
        iterations: usize,
        /// `‖AᵀX + XA − XBR⁻¹BᵀX + Q‖ / ‖Q + ...‖` at the end.
        residual: f64,
    },
}

/// The linear quarter car (SI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuarterCar {
    /// Sprung mass, kg.
    pub m_s_kg: f64,
    /// Unsprung mass, kg.
    pub m_u_kg: f64,
    /// Tyre stiffness, N/m.
    pub k_t_n_m: f64,
    /// Tyre damping, N·s/m.
    pub c_t_n_s_m: f64,
    /// Strut spring, N/m.
    pub k_n_m: f64,
    /// Strut damping (damper and seal friction), N·s/m.
    pub c_n_s_m: f64,
    /// Gravity, m/s².
    pub g_m_s2: f64,
}

impl QuarterCar {
    /// The passive car of the parameters, linear: spring `k_s`, damping
    /// `c_s + f_v` (the Coulomb seal friction left out).
    pub fn passive(p: &PlantParams) -> QuarterCar {
        QuarterCar {
            m_s_kg: p.vehicle.m_s_kg,
            m_u_kg: p.vehicle.m_u_kg,
            k_t_n_m: p.tyre.k_t_n_m,
            c_t_n_s_m: p.tyre.c_t_n_s_m,
            k_n_m: p.passive.k_s_n_m,
            c_n_s_m: p.passive.c_s_n_s_m + p.friction.f_v_n_s_m,
            g_m_s2: p.vehicle.g_m_s2,
        }
    }

    /// This car with the Coulomb seal friction `F_c·tanh(ṡ/v_eps)` added as
    /// its Gaussian equivalent damper on `road`: `c_eq = E[F(ṡ)·ṡ]/σ²` for
    /// a zero-mean Gaussian stroke velocity of the closed loop's own `σ`,
    /// iterated to a fixed point (statistical linearisation).
    pub fn with_coulomb(
        self,
        f_c_n: f64,
        v_eps_m_s: f64,
        road: &RoadInput,
    ) -> Result<QuarterCar, BoundError> {
        let mut car = self;
        for _ in 0..50 {
            let sys = Augmented::new(&car, road);
            let p = sys.covariance(None)?;
            let cv = sys.stroke_velocity_row();
            let sigma = (&cv * &p * cv.transpose())[(0, 0)].sqrt();
            let c_new = self.c_n_s_m + f_c_n * gaussian_tanh_gain(sigma, v_eps_m_s);
            let done = (c_new - car.c_n_s_m).abs() < 1e-9 * c_new;
            car.c_n_s_m = c_new;
            if done {
                break;
            }
        }
        Ok(car)
    }

    /// Static tyre load `(m_s + m_u)·g`, N.
    pub fn static_tyre_force_n(&self) -> f64 {
        (self.m_s_kg + self.m_u_kg) * self.g_m_s2
    }
}

/// `E[tanh(v/ε)·v] / σ²` for `v ~ N(0, σ²)`, 1/(m/s) (Simpson on ±8σ).
pub(crate) fn gaussian_tanh_gain(sigma: f64, eps: f64) -> f64 {
    if sigma <= 0.0 {
        return 1.0 / eps;
    }
    let n = 4000;
    let h = 16.0 * sigma / n as f64;
    let mut acc = 0.0;
    for i in 0..=n {
        let v = -8.0 * sigma + i as f64 * h;
        let wgt = if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let pdf = (-0.5 * (v / sigma).powi(2)).exp() / (sigma * TAU.sqrt());
        acc += wgt * (v / eps).tanh() * v * pdf;
    }
    acc * h / 3.0 / (sigma * sigma)
}

/// The ISO 8608 road as white road velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoadInput {
    /// `G_d(n0)`, m³.
    pub gd0_m3: f64,
    /// Vehicle speed, m/s.
    pub speed_m_s: f64,
}

impl RoadInput {
    /// A road of class `G_d(n0) = gd0_m3` driven at `speed_m_s`.
    pub fn new(gd0_m3: f64, speed_m_s: f64) -> Result<RoadInput, BoundError> {
        if !(gd0_m3.is_finite() && gd0_m3 > 0.0) {
            return Err(BoundError::Invalid {
                key: "gd0_m3",
                value: gd0_m3,
                allowed: "a finite G_d(n0) > 0 m³",
            });
        }
        if !(speed_m_s.is_finite() && speed_m_s > 0.0) {
            return Err(BoundError::Invalid {
                key: "speed_m_s",
                value: speed_m_s,
                allowed: "a finite speed > 0 m/s",
            });
        }
        Ok(RoadInput { gd0_m3, speed_m_s })
    }

    /// Intensity `W = 2π²·G_d(n0)·n0²·V` of the white road velocity
    /// (two-sided PSD, m²/s² per Hz).
    pub fn velocity_intensity_m2_s(&self) -> f64 {
        2.0 * PI * PI * self.gd0_m3 * ISO8608_N0_CYCLES_M * ISO8608_N0_CYCLES_M * self.speed_m_s
    }
}

/// A SISO state space `(A, B, C, D)`.
#[derive(Clone, Debug, PartialEq)]
pub struct StateSpace {
    /// n×n.
    pub a: DMatrix<f64>,
    /// n×1.
    pub b: DMatrix<f64>,
    /// 1×n.
    pub c: DMatrix<f64>,
    /// Feed-through.
    pub d: f64,
}

impl StateSpace {
    /// `(b0 s² + b1 s + b2)/(a0 s² + a1 s + a2)` in controllable canonical form.
    fn biquad(b: [f64; 3], a: [f64; 3]) -> StateSpace {
        let [b0, b1, b2] = b.map(|v| v / a[0]);
        let [_, a1, a2] = a.map(|v| v / a[0]);
        StateSpace {
            a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -a2, -a1]),
            b: DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
            c: DMatrix::from_row_slice(1, 2, &[b2 - b0 * a2, b1 - b0 * a1]),
            d: b0,
        }
    }

    /// `other ∘ self`: the output of `self` drives `other`.
    fn then(&self, other: &StateSpace) -> StateSpace {
        let (n1, n2) = (self.a.nrows(), other.a.nrows());
        let n = n1 + n2;
        let mut a = DMatrix::zeros(n, n);
        a.view_mut((0, 0), (n1, n1)).copy_from(&self.a);
        a.view_mut((n1, n1), (n2, n2)).copy_from(&other.a);
        a.view_mut((n1, 0), (n2, n1))
            .copy_from(&(&other.b * &self.c));
        let mut b = DMatrix::zeros(n, 1);
        b.view_mut((0, 0), (n1, 1)).copy_from(&self.b);
        b.view_mut((n1, 0), (n2, 1)).copy_from(&(&other.b * self.d));
        let mut c = DMatrix::zeros(1, n);
        c.view_mut((0, 0), (1, n1)).copy_from(&(&self.c * other.d));
        c.view_mut((0, n1), (1, n2)).copy_from(&other.c);
        StateSpace {
            a,
            b,
            c,
            d: self.d * other.d,
        }
    }

    /// `|C (jω I − A)⁻¹ B + D|` at `f_hz`.
    pub fn gain(&self, f_hz: f64) -> f64 {
        let n = self.a.nrows();
        let jw = Complex::new(0.0, TAU * f_hz);
        let m = DMatrix::<Complex<f64>>::from_fn(n, n, |i, j| {
            let d = if i == j { jw } else { Complex::new(0.0, 0.0) };
            d - Complex::new(self.a[(i, j)], 0.0)
        });
        let b = DMatrix::<Complex<f64>>::from_fn(n, 1, |i, _| Complex::new(self.b[(i, 0)], 0.0));
        let Some(x) = m.lu().solve(&b) else {
            return f64::INFINITY;
        };
        let mut y = Complex::new(self.d, 0.0);
        for i in 0..n {
            y += x[(i, 0)] * self.c[(0, i)];
        }
        y.norm()
    }
}

/// The ISO 2631-1 Wk weighting as an 8-state state space (the sections of
/// [`crate::metrics::wk_gain`] in cascade).
pub fn wk_state_space() -> StateSpace {
    let s = crate::metrics::wk_sections();
    let mut ss = StateSpace::biquad(s[0].0, s[0].1);
    for (b, a) in &s[1..] {
        ss = ss.then(&StateSpace::biquad(*b, *a));
    }
    ss
}

/// Number of quarter-car states.
const NQ: usize = 4;

/// The quarter car with its Wk filter, force input `F` and road velocity `w`.
#[derive(Clone, Debug)]
pub struct Augmented {
    /// System matrix (n×n), the passive car with `F = 0`.
    pub a: DMatrix<f64>,
    /// Force input (n×1), N.
    pub b_f: DMatrix<f64>,
    /// Road-velocity input (n×1), m/s.
    pub b_w: DMatrix<f64>,
    /// Rows of the outputs: Wk-weighted body acceleration (m/s²), dynamic
    /// tyre load `k_t δ/F_static`, stroke (m).
    pub c_wk: DMatrix<f64>,
    /// Dynamic tyre load row.
    pub c_dtl: DMatrix<f64>,
    /// Stroke row.
    pub c_stroke: DMatrix<f64>,
    /// Static tyre force, N (the scale of `F` in the cost).
    pub f_static_n: f64,
    /// Road-velocity intensity, m²/s.
    pub w_m2_s: f64,
}

/// The H2 figures of one closed loop (rms over the stationary response).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct H2Point {
    /// Wk-weighted rms body acceleration, m/s².
    pub wk_rms_m_s2: f64,
    /// Dynamic tyre load rms / static load.
    pub dtl_rms: f64,
    /// Stroke rms, m.
    pub stroke_rms_m: f64,
    /// Actuator force rms (0 for the passive car), N.
    pub force_rms_n: f64,
}

impl Augmented {
    /// Build the augmented plant of `car` on `road`.
    pub fn new(car: &QuarterCar, road: &RoadInput) -> Augmented {
        let wk = wk_state_space();
        let nw = wk.a.nrows();
        let n = NQ + nw;
        let (ms, mu) = (car.m_s_kg, car.m_u_kg);
        let (k, c, kt, ct) = (car.k_n_m, car.c_n_s_m, car.k_t_n_m, car.c_t_n_s_m);
        let mut a = DMatrix::zeros(n, n);
        // s' = zs' - zu'
        a[(0, 1)] = 1.0;
        a[(0, 3)] = -1.0;
        // zs'' = (-k s - c (zs' - zu') + F)/ms
        a[(1, 0)] = -k / ms;
        a[(1, 1)] = -c / ms;
        a[(1, 3)] = c / ms;
        // δ' = w - zu'
        a[(2, 3)] = -1.0;
        // zu'' = (k s + c (zs' - zu') - F + kt δ + ct (w - zu'))/mu
        a[(3, 0)] = k / mu;
        a[(3, 1)] = c / mu;
        a[(3, 2)] = kt / mu;
        a[(3, 3)] = -(c + ct) / mu;
        let mut b_f = DMatrix::zeros(n, 1);
        b_f[(1, 0)] = 1.0 / ms;
        b_f[(3, 0)] = -1.0 / mu;
        let mut b_w = DMatrix::zeros(n, 1);
        b_w[(2, 0)] = 1.0;
        b_w[(3, 0)] = ct / mu;
        // Wk driven by the body acceleration: row 1 of the car's dynamics.
        let acc_row = a.view((1, 0), (1, NQ)).clone_owned();
        a.view_mut((NQ, NQ), (nw, nw)).copy_from(&wk.a);
        a.view_mut((NQ, 0), (nw, NQ)).copy_from(&(&wk.b * &acc_row));
        b_f.view_mut((NQ, 0), (nw, 1))
            .copy_from(&(&wk.b * (1.0 / ms)));
        let mut c_wk = DMatrix::zeros(1, n);
        c_wk.view_mut((0, NQ), (1, nw)).copy_from(&wk.c);
        let f_static_n = car.static_tyre_force_n();
        let mut c_dtl = DMatrix::zeros(1, n);
        c_dtl[(0, 2)] = kt / f_static_n;
        let mut c_stroke = DMatrix::zeros(1, n);
        c_stroke[(0, 0)] = 1.0;
        Augmented {
            a,
            b_f,
            b_w,
            c_wk,
            c_dtl,
            c_stroke,
            f_static_n,
            w_m2_s: road.velocity_intensity_m2_s(),
        }
    }

    fn stroke_velocity_row(&self) -> DMatrix<f64> {
        let mut r = DMatrix::zeros(1, self.a.nrows());
        r[(0, 1)] = 1.0;
        r[(0, 3)] = -1.0;
        r
    }

    /// State covariance of the loop closed by `F = −K x` (None: `F = 0`).
    pub fn covariance(&self, k: Option<&DMatrix<f64>>) -> Result<DMatrix<f64>, BoundError> {
        let acl = match k {
            Some(k) => &self.a - &self.b_f * k,
            None => self.a.clone(),
        };
        check_stable(&acl, "the closed loop")?;
        lyapunov(&acl, &(&self.b_w * self.b_w.transpose() * self.w_m2_s))
    }

    /// The H2 figures of the loop closed by `F = −K x` (None: the passive car).
    pub fn h2(&self, k: Option<&DMatrix<f64>>) -> Result<H2Point, BoundError> {
        let p = self.covariance(k)?;
        let var = |c: &DMatrix<f64>| (c * &p * c.transpose())[(0, 0)].max(0.0).sqrt();
        Ok(H2Point {
            wk_rms_m_s2: var(&self.c_wk),
            dtl_rms: var(&self.c_dtl),
            stroke_rms_m: var(&self.c_stroke),
            force_rms_n: k.map_or(0.0, var),
        })
    }

    /// The LQR gain for these weights (see the module doc).
    pub fn lqr(&self, w: &Weights) -> Result<DMatrix<f64>, BoundError> {
        w.validate()?;
        let q = self.c_wk.transpose() * &self.c_wk * w.rho_a
            + self.c_dtl.transpose() * &self.c_dtl * w.rho_t
            + self.c_stroke.transpose() * &self.c_stroke * w.rho_s;
        let r = w.r / (self.f_static_n * self.f_static_n);
        care(&self.a, &self.b_f, &q, r)
    }
}

/// LQR weights: `ρ_a` on `a_w²` ((m/s²)⁻²), `ρ_t` on `DTL²`, `ρ_s` on `s²`
/// (m⁻²), `r` on `(F/F_static)²`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Weights {
    /// On the Wk-weighted body acceleration squared, s⁴/m².
    pub rho_a: f64,
    /// On the dynamic tyre load squared.
    pub rho_t: f64,
    /// On the stroke squared, 1/m².
    pub rho_s: f64,
    /// On the normalised actuator force squared (> 0).
    pub r: f64,
}

impl Weights {
    fn validate(&self) -> Result<(), BoundError> {
        for (key, v) in [
            ("rho_a", self.rho_a),
            ("rho_t", self.rho_t),
            ("rho_s", self.rho_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(BoundError::Invalid {
                    key,
                    value: v,
                    allowed: "a finite weight ≥ 0",
                });
            }
        }
        if !(self.r.is_finite() && self.r > 0.0) {
            return Err(BoundError::Invalid {
                key: "r",
                value: self.r,
                allowed: "a finite control weight > 0",
            });
        }
        Ok(())
    }
}

fn max_real_eig(a: &DMatrix<f64>) -> f64 {
    a.complex_eigenvalues()
        .iter()
        .map(|e| e.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn check_stable(a: &DMatrix<f64>, what: &'static str) -> Result<(), BoundError> {
    let max_re = max_real_eig(a);
    if max_re < 0.0 {
        Ok(())
    } else {
        Err(BoundError::Unstable { what, max_re })
    }
}

/// The solution `P` of `A P + P Aᵀ + Q = 0` (Kronecker form, an LU of
/// size n²), symmetrised.
pub fn lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>, BoundError> {
    let n = a.nrows();
    let nn = n * n;
    // vec is column-major: vec(A P) = (I ⊗ A) vec P, vec(P Aᵀ) = (A ⊗ I) vec P.
    let mut m = DMatrix::<f64>::zeros(nn, nn);
    for j in 0..n {
        for i in 0..n {
            let row = i + j * n;
            for k in 0..n {
                // (A P)_{ij} = Σ_k A_{ik} P_{kj}
                m[(row, k + j * n)] += a[(i, k)];
                // (P Aᵀ)_{ij} = Σ_k P_{ik} A_{jk}
                m[(row, i + k * n)] += a[(j, k)];
            }
        }
    }
    let rhs = DVector::from_iterator(nn, q.iter().map(|v| -v));
    let x = m.lu().solve(&rhs).ok_or(BoundError::SingularLyapunov)?;
    let p = DMatrix::from_column_slice(n, n, x.as_slice());
    Ok((&p + p.transpose()) * 0.5)
}

/// The stabilising solution gain `K = R⁻¹ Bᵀ X` of the Riccati equation
/// `AᵀX + XA − X B R⁻¹ Bᵀ X + Q = 0` (single input, `R = r`), by
/// Newton–Kleinman from `K = 0` (`A` must be stable); the relative residual
/// is checked below 1e-8.
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: f64,
) -> Result<DMatrix<f64>, BoundError> {
    check_stable(a, "the open loop (Newton–Kleinman's start)")?;
    let n = a.nrows();
    let mut k = DMatrix::zeros(1, n);
    let mut x = DMatrix::zeros(n, n);
    let mut iterations = 0;
    for it in 1..=100 {
        iterations = it;
        let acl = a - b * &k;
        let rhs = q + k.transpose() * &k * r;
        let x_new = lyapunov(&acl.transpose(), &rhs)?;
        let k_new = b.transpose() * &x_new / r;
        let change = (&x_new - &x).norm() / x_new.norm().max(f64::MIN_POSITIVE);
        x = x_new;
        k = k_new;
        if change < 1e-12 {
            break;
        }
    }
    let xb = &x * b;
    let res = a.transpose() * &x + &x * a - &xb * xb.transpose() / r + q;
    let scale = (a.transpose() * &x).norm() + q.norm() + (&xb * xb.transpose() / r).norm();
    let residual = if scale > 0.0 { res.norm() / scale } else { 0.0 };
    if residual.is_nan() || residual >= 1e-8 {
        return Err(BoundError::Riccati {
            iterations,
            residual,
        });
    }
    check_stable(&(a - b * &k), "the LQR closed loop")?;
    Ok(k)
}

/// One point of the sweep: its weights and its H2 figures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrontPoint {
    /// The LQR weights.
    pub weights: Weights,
    /// The closed loop's figures.
    pub h2: H2Point,
}

/// The weights of the sweep: `ρ_a = 1`, `ρ_t` and `r` on log grids,
/// `ρ_s` in `rho_s` (1/m²).
pub fn sweep_weights(rho_t: &[f64], rho_s: &[f64], r: &[f64]) -> Vec<Weights> {
    let mut out = Vec::new();
    for &rs in rho_s {
        for &rt in rho_t {
            for &rr in r {
                out.push(Weights {
                    rho_a: 1.0,
                    rho_t: rt,
                    rho_s: rs,
                    r: rr,
                });
            }
        }
    }
    out
}

/// `n` points from `lo` to `hi` on a log scale.
pub fn logspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let f = if n > 1 {
                i as f64 / (n - 1) as f64
            } else {
                0.0
            };
            lo * (hi / lo).powf(f)
        })
        .collect()
}

/// The LQR closed loop of every weight set.
pub fn sweep(sys: &Augmented, weights: &[Weights]) -> Result<Vec<FrontPoint>, BoundError> {
    weights
        .iter()
        .map(|w| {
            let k = sys.lqr(w)?;
            Ok(FrontPoint {
                weights: *w,
                h2: sys.h2(Some(&k))?,
            })
        })
        .collect()
}

/// `a` dominates `b`: no worse in all of `(Wk rms, DTL, stroke)` (or, with
/// `with_stroke = false`, in the first two) and better in one.
pub fn dominates(a: &H2Point, b: &H2Point, with_stroke: bool) -> bool {
    let av = [a.wk_rms_m_s2, a.dtl_rms, a.stroke_rms_m];
    let bv = [b.wk_rms_m_s2, b.dtl_rms, b.stroke_rms_m];
    let m = if with_stroke { 3 } else { 2 };
    (0..m).all(|i| av[i] <= bv[i]) && (0..m).any(|i| av[i] < bv[i])
}

/// The points no other point dominates, sorted by DTL.
pub fn pareto(points: &[FrontPoint], with_stroke: bool) -> Vec<FrontPoint> {
    let mut out: Vec<FrontPoint> = points
        .iter()
        .filter(|p| !points.iter().any(|q| dominates(&q.h2, &p.h2, with_stroke)))
        .copied()
        .collect();
    out.sort_by(|a, b| a.h2.dtl_rms.total_cmp(&b.h2.dtl_rms));
    out
}

/// The front's smallest Wk rms at a DTL of `dtl` (linear interpolation
/// between the points of a 2-D front sorted by DTL); None outside its range.
pub fn front_wk_at_dtl(front: &[FrontPoint], dtl: f64) -> Option<f64> {
    front.windows(2).find_map(|w| {
        let (a, b) = (&w[0].h2, &w[1].h2);
        (a.dtl_rms <= dtl && dtl <= b.dtl_rms).then(|| {
            let span = b.dtl_rms - a.dtl_rms;
            if span > 0.0 {
                a.wk_rms_m_s2 + (b.wk_rms_m_s2 - a.wk_rms_m_s2) * (dtl - a.dtl_rms) / span
            } else {
                a.wk_rms_m_s2.min(b.wk_rms_m_s2)
            }
        })
    })
}

/// The fraction of time a Gaussian dynamic tyre load of rms `dtl_rms` (a
/// fraction of the static load) spends below −1, the tyre off the road:
/// `Φ(−1/σ) = erfc(1/(σ√2))/2`. 0 at `σ = 0`.
pub fn gaussian_liftoff_fraction(dtl_rms: f64) -> f64 {
    if dtl_rms <= 0.0 {
        return 0.0;
    }
    0.5 * libm::erfc(1.0 / (dtl_rms * std::f64::consts::SQRT_2))
}

/// The largest DTL rms whose Gaussian lift-off fraction is at most `ratio`
/// times that of `dtl_ref` (bisection; the fraction rises with the rms).
/// None unless `dtl_ref > 0` and `ratio ≥ 1` are finite, or if the fraction at
/// `dtl_ref` is too small to be represented (a smooth road: below 1e-300).
pub fn dtl_for_liftoff_ratio(dtl_ref: f64, ratio: f64) -> Option<f64> {
    if !(dtl_ref.is_finite() && dtl_ref > 0.0 && ratio.is_finite() && ratio >= 1.0) {
        return None;
    }
    let target = ratio * gaussian_liftoff_fraction(dtl_ref);
    if target < 1e-300 {
        return None;
    }
    let (mut lo, mut hi) = (dtl_ref, dtl_ref);
    while gaussian_liftoff_fraction(hi) <= target {
        hi *= 2.0;
        if !hi.is_finite() || gaussian_liftoff_fraction(hi) >= 0.5 {
            return (gaussian_liftoff_fraction(hi) <= target).then_some(hi);
        }
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if gaussian_liftoff_fraction(mid) <= target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(lo)
}

/// Weights on stroke of the sweep, 1/m² (0: stroke free).
pub const RHO_S_GRID: [f64; 6] = [0.0, 1e1, 1e2, 1e3, 1e4, 1e5];

/// The LQR point whose DTL is `dtl` (within 1e-4 relative) at stroke weight
/// `rho_s` and control weight `r`: `ρ_t` bisected on a log scale from 1e-4
/// to 1e6 (the DTL falls as `ρ_t` grows). None if that range cannot reach it.
pub fn at_dtl(
    sys: &Augmented,
    dtl: f64,
    rho_s: f64,
    r: f64,
) -> Result<Option<FrontPoint>, BoundError> {
    let at = |log_rho_t: f64| -> Result<FrontPoint, BoundError> {
        let weights = Weights {
            rho_a: 1.0,
            rho_t: 10f64.powf(log_rho_t),
            rho_s,
            r,
        };
        let k = sys.lqr(&weights)?;
        Ok(FrontPoint {
            weights,
            h2: sys.h2(Some(&k))?,
        })
    };
    let (mut lo, mut hi) = (-4.0, 6.0);
    let (p_lo, p_hi) = (at(lo)?, at(hi)?);
    if !(p_hi.h2.dtl_rms <= dtl && dtl <= p_lo.h2.dtl_rms) {
        return Ok(None);
    }
    let mut p = p_lo;
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        p = at(mid)?;
        if (p.h2.dtl_rms / dtl - 1.0).abs() < 1e-4 {
            break;
        }
        if p.h2.dtl_rms > dtl {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(Some(p))
}

/// The best LQR point at a dynamic tyre load of `dtl` with the stroke rms at
/// most `stroke_limit_m`, control weight `r`: without a stroke weight if
/// that is within the limit, else with `ρ_s` bisected (log scale, 1e-2 to
/// 1e8 1/m²) until the stroke rms is at the limit, each trial at the DTL by
/// [`at_dtl`]; the lowest Wk rms of the feasible trials. Every point
/// returned is a real closed loop, so a search that misses the optimum only
/// makes the bound weaker, never unachievable. None if no trial is feasible.
pub fn best_at_dtl(
    sys: &Augmented,
    dtl: f64,
    stroke_limit_m: f64,
    r: f64,
) -> Result<Option<FrontPoint>, BoundError> {
    let mut best: Option<FrontPoint> = None;
    let mut keep = |p: FrontPoint| {
        if p.h2.stroke_rms_m <= stroke_limit_m
            && best.is_none_or(|b| p.h2.wk_rms_m_s2 < b.h2.wk_rms_m_s2)
        {
            best = Some(p);
        }
    };
    match at_dtl(sys, dtl, 0.0, r)? {
        Some(p) if p.h2.stroke_rms_m <= stroke_limit_m => return Ok(Some(p)),
        Some(p) => keep(p),
        None => {}
    }
    let (mut lo, mut hi) = (-2.0f64, 8.0f64);
    for _ in 0..24 {
        let mid = 0.5 * (lo + hi);
        match at_dtl(sys, dtl, 10f64.powf(mid), r)? {
            Some(p) => {
                let over = p.h2.stroke_rms_m > stroke_limit_m;
                keep(p);
                if (p.h2.stroke_rms_m / stroke_limit_m - 1.0).abs() < 1e-4 {
                    break;
                }
                if over {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            // The DTL is out of reach at this stroke weight: weigh stroke less.
            None => hi = mid,
        }
    }
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_liftoff_matches_the_normal_tail_and_inverts() {
        // Φ(−2) = 0.02275 (σ = 0.5), Φ(−1) = 0.15866 (σ = 1).
        assert!((gaussian_liftoff_fraction(0.5) - 0.022_750_13).abs() < 1e-8);
        assert!((gaussian_liftoff_fraction(1.0) - 0.158_655_25).abs() < 1e-8);
        assert_eq!(gaussian_liftoff_fraction(0.0), 0.0);
        for (sigma, ratio) in [(0.32, 1.1), (0.47, 1.1), (0.56, 1.5), (0.3, 1.0)] {
            let d = dtl_for_liftoff_ratio(sigma, ratio).unwrap();
            let got = gaussian_liftoff_fraction(d) / gaussian_liftoff_fraction(sigma);
            assert!((got - ratio).abs() < 1e-9, "σ {sigma}: ratio {got}");
            assert!(d >= sigma);
        }
        // The tail is steep: 10 % more lift-off is 1-3 % more rms there.
        let d = dtl_for_liftoff_ratio(0.469, 1.1).unwrap();
        assert!(d / 0.469 > 1.01 && d / 0.469 < 1.03, "{d}");
        assert_eq!(dtl_for_liftoff_ratio(0.3, 0.9), None);
        assert_eq!(dtl_for_liftoff_ratio(0.0, 1.1), None);
        assert_eq!(dtl_for_liftoff_ratio(0.01, 1.1), None);
    }

    #[test]
    fn lyapunov_matches_a_first_order_and_a_second_order_case() {
        // ẋ = −a x + w: P = W/(2a).
        let a = DMatrix::from_element(1, 1, -3.0);
        let q = DMatrix::from_element(1, 1, 2.0);
        let p = lyapunov(&a, &q).unwrap();
        assert!((p[(0, 0)] - 2.0 / 6.0).abs() < 1e-14);
        // Oscillator ẍ + 2ζω ẋ + ω² x = w: var x = W/(4ζω³), var ẋ = W/(4ζω).
        let (w, z) = (5.0, 0.2);
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, -2.0 * z * w]);
        let q = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
        let p = lyapunov(&a, &q).unwrap();
        assert!((p[(0, 0)] / (1.0 / (4.0 * z * w * w * w)) - 1.0).abs() < 1e-12);
        assert!((p[(1, 1)] / (1.0 / (4.0 * z * w)) - 1.0).abs() < 1e-12);
        assert!(p[(0, 1)].abs() < 1e-12);
        // The residual of a random-ish 6×6 stable case.
        let a = DMatrix::from_fn(6, 6, |i, j| {
            if i == j {
                -1.0 - i as f64
            } else {
                ((i * 7 + j * 3) % 5) as f64 * 0.1 - 0.2
            }
        });
        let q = DMatrix::from_fn(6, 6, |i, j| if i == j { 1.0 + j as f64 } else { 0.0 });
        let p = lyapunov(&a, &q).unwrap();
        let res = &a * &p + &p * a.transpose() + &q;
        assert!(res.norm() < 1e-12 * q.norm(), "{}", res.norm());
    }

    #[test]
    fn lyapunov_of_a_marginal_system_is_an_error() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, -1.0]);
        let q = DMatrix::identity(2, 2);
        assert_eq!(lyapunov(&a, &q), Err(BoundError::SingularLyapunov));
    }

    #[test]
    fn care_matches_the_scalar_closed_form() {
        // ẋ = a x + b u, cost q x² + r u²: X = r (a + sqrt(a² + b² q / r)) / b².
        let (a, b, q, r): (f64, f64, f64, f64) = (-0.5, 2.0, 3.0, 0.7);
        let x = r * (a + (a * a + b * b * q / r).sqrt()) / (b * b);
        let k = care(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, b),
            &DMatrix::from_element(1, 1, q),
            r,
        )
        .unwrap();
        assert!((k[(0, 0)] / (b * x / r) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn wk_state_space_matches_the_analytic_gains_within_1_percent() {
        let ss = wk_state_space();
        for f in [0.5, 1.0, 4.0, 6.3, 20.0] {
            let (got, want) = (ss.gain(f), crate::metrics::wk_gain(f));
            assert!((got / want - 1.0).abs() < 0.01, "{f} Hz: {got} vs {want}");
        }
        assert_eq!(ss.d, 0.0, "Wk is strictly proper");
    }

    #[test]
    fn road_intensity_is_two_pi_squared_gd0_n0_squared_v() {
        let r = RoadInput::new(256e-6, 20.0).unwrap();
        let w = r.velocity_intensity_m2_s();
        assert!((w - 2.0 * PI * PI * 256e-6 * 0.01 * 20.0).abs() < 1e-18);
        assert!(RoadInput::new(0.0, 20.0).is_err());
        assert!(RoadInput::new(1e-4, f64::NAN).is_err());
    }

    #[test]
    fn gaussian_tanh_gain_tends_to_the_sign_limit() {
        // σ ≫ ε: E[sign(v) v]/σ² = sqrt(2/π)/σ.
        let g = gaussian_tanh_gain(1.0, 1e-4);
        assert!((g / (2.0 / PI).sqrt() - 1.0).abs() < 1e-3, "{g}");
        // σ ≪ ε: tanh(v/ε) ≈ v/ε.
        let g = gaussian_tanh_gain(1e-6, 1.0);
        assert!((g - 1.0).abs() < 1e-6, "{g}");
    }
}
