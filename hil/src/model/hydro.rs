//! Hydropneumatic vehicles of `C` struts under one body with `B` degrees of
//! freedom, integrated by a linearly implicit, L-stable Rosenbrock method;
//! [`HydroCar`] is the quarter car of the plant model, the
//! one-corner vehicle (`B = 1`, `C = 1`); the full car
//! ([`super::fullcar::FullCar`]) is four corners under a heave-roll-pitch body.
//!
//! # Equations and state
//! Each corner: a wheel with a tyre that can lift off, and one
//! `super::strut::Strut` (double-acting cylinder, damping manifold —
//! regularised bleed orifice + blow-off each way — to a diaphragm
//! accumulator on each chamber, or on B only with `rod_accumulator = false`;
//! 4/3 servo valve between an ideal pump and the reservoir, second-order
//! spool with a stop at ±1, seal friction, end stops, cavitation floor). Body,
//! wheels, tyres and bars: `super::chassis`. States: the body's `q, q̇`
//! (`z_s, ż_s` for the quarter car), and per corner `z_u, ż_u, W_B, W_A,
//! V_oB, V_oA, x, ẋ` plus the integrated valve flow `∫Q_v dt` for the oil
//! bookkeeping (ten states for the quarter car, 38 + 4 for the full car).
//!
//! # Oil bookkeeping and compressibility
//! A chamber's state is its oil content `W` (m³ of oil at the chamber's static
//! pressure `p_ref`), not its pressure. The pressure follows from the
//! constant-bulk-modulus law `dρ/ρ = dp/β`:
//! `p = p_ref + β·ln(W/V)`, with `V = V_B0 + A_B·s` (or `V_A0 − A_A·s`).
//! Flows are volumes at `p_ref`, so `Ẇ_B = Q_vB − Q_oB`, `V̇_oB = Q_oB` (oil in
//! the accumulator is incompressible), and the oil held by chambers and
//! accumulators, `W_B + W_A + V_oB + V_oA`, changes only by the valve flow —
//! exactly, and the Rosenbrock method preserves this linear invariant to
//! round-off. Differentiating gives `ṗ_B = β/V_B·(e^{−(p_B−p_ref)/β}·(Q_vB − Q_oB) − A_B·ṡ)`:
//! model.md's equation except for the factor `e^{−(p−p_ref)/β}` on the flows,
//! which is 1 at the static state (the linearisation is identical) and within
//! 0.5 % of 1 for pressures within 60 bar of static. Cavitation falls out of
//! the same law: when `W/V` is below `e^{(p_min−p_ref)/β}` the chamber holds a
//! vapour void and its pressure is `p_min`; it does not fall further.
//!
//! # Integration
//! The plant is stiff (manifold relaxation 20–220 µs, oil column ≈ 56 Hz) and
//! must run far faster than real time. Each `step(dt)` takes
//! `n = ceil(dt / max_substep_s)` equal sub-steps (default 0.25 ms, 4
//! per 1 ms HIL step) of ROS2 (Verwer, Spee, Blom & Hundsdorfer 1999): two
//! stages, order 2 for any Jacobian approximation (a W-method), L-stable with
//! `γ = 1 + 1/√2`, one factorisation of `I − γh·J` per sub-step, two
//! right-hand sides. The Jacobian is analytic (checked against finite
//! differences in the tests) except for the anti-roll bars, which it leaves
//! out (a W-method keeps order 2 with any matrix; the bars are soft against
//! the tyres and struts, so stability does not need them); the road within a
//! step is `road_m + road_rate_m_s·τ` (the time derivative enters through
//! ROS2's `f_t` term). The spool stop is a projection after each sub-step
//! (`x` clipped to ±1, outward `ẋ` zeroed).
//!
//! The linear solve exploits the structure. The kinematic rows (`ż = v` for
//! body, wheels and spools) and each spool (which nothing feeds back into)
//! are eliminated exactly. What is left is block-arrow: each corner's wheel
//! velocity and four hydraulic states form a 5×5 block that couples to the
//! body only through the body's velocity at that corner, `ς_i = G_i·k_q̇`
//! (its stroke and stroke rate), and the body feels the corner only through
//! its strut force. Each block is itself an arrow (the two chambers with
//! their accumulators meet only at the wheel) and is eliminated as two 2×2s
//! and a scalar; the body's `B×B` Schur complement `M − c·Σ σ_i·G_iᵀG_i`
//! is assembled from one extra block solve per corner (and inverted by its
//! adjugate for `B = 3`), and a solve is: one block solve per corner, the
//! small body solve, one update per corner. The Jacobian's structural zeros
//! are neither stored nor multiplied: the tyre enters only the wheel row,
//! the spool only the chamber rows. The cost grows linearly with the number
//! of corners.
//!
//! Cost: every transcendental of an evaluation (the chambers' `ln(W/V)`, by
//! its series in `(W − V)/(W + V)` near the static fill; an `ln`+`exp` per
//! gas spring, libm's: inlined polynomials were slower; the square roots
//! of the four turbulent laws, in one four-lane call; one `exp` for the
//! friction `tanh`) sits in the strut's state part
//! (`super::strut::StrutEval`), evaluated twice per sub-step; the vehicle
//! keeps the one of its current state, so `truth()` and the next step's first
//! stage cost no further evaluation. Accuracy against a Dormand–Prince
//! reference at rtol 1e-9 ([`super::reference`]) and the step-halving order
//! are pinned by tests, for the quarter car and the full car; so is the full
//! car's accuracy at three sub-steps per 1 ms step (about twice the default's
//! error, about 1.4× faster).
//!
//! Nothing here reads a clock, does I/O or allocates in `step`.
// Index loops over corners and body freedoms read as the equations.
#![allow(clippy::needless_range_loop)]
use super::chassis::{Chassis, CornerIn, TyreOut, VehicleIn, Wheel};
use super::params::{ParamError, PlantParams};
use super::strut::{CornerState, Strut, StrutEval, NC, QV, VOA, VOB, VU, WA, WB, X, XD, ZU};
use super::{Inputs, Plant, StaticState, Truth};

/// The state of a vehicle: body positions and velocities, and each corner's row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct VState<const B: usize, const C: usize> {
    pub q: [f64; B],
    pub qd: [f64; B],
    pub c: [CornerState; C],
}

impl<const B: usize, const C: usize> VState<B, C> {
    pub(crate) fn zeros() -> Self {
        Self {
            q: [0.0; B],
            qd: [0.0; B],
            c: [[0.0; NC]; C],
        }
    }

    /// Element-wise `f(self, o)`.
    #[inline(always)]
    pub(crate) fn zip(&self, o: &Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut r = *self;
        r.zip_in_place(o, f);
        r
    }

    /// Element-wise `self = f(self, o)` (plain loops: they vectorise).
    #[inline(always)]
    pub(crate) fn zip_in_place(&mut self, o: &Self, f: impl Fn(f64, f64) -> f64) {
        for j in 0..B {
            self.q[j] = f(self.q[j], o.q[j]);
            self.qd[j] = f(self.qd[j], o.qd[j]);
        }
        for i in 0..C {
            for k in 0..NC {
                self.c[i][k] = f(self.c[i][k], o.c[i][k]);
            }
        }
    }

    /// `self + a·o`.
    #[inline(always)]
    pub(crate) fn axpy(&self, a: f64, o: &Self) -> Self {
        self.zip(o, |x, y| x + a * y)
    }

    /// The states as one flat list: `q`, `q̇`, then corner by corner.
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) fn flat(&self) -> impl Iterator<Item = f64> + '_ {
        self.q
            .iter()
            .chain(&self.qd)
            .chain(self.c.iter().flatten())
            .copied()
    }

    /// Mutable access by flat index (see [`Self::flat`]).
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) fn at_mut(&mut self, k: usize) -> &mut f64 {
        if k < B {
            &mut self.q[k]
        } else if k < 2 * B {
            &mut self.qd[k - B]
        } else {
            let r = k - 2 * B;
            &mut self.c[r / NC][r % NC]
        }
    }

    /// Number of states.
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) const LEN: usize = 2 * B + NC * C;
}

/// The right-hand side at one state and time, and what the inputs add to it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rhs<const B: usize, const C: usize> {
    pub f: VState<B, C>,
    /// `∂(ż_u)/∂t` of each corner (the road ramp through the tyre).
    pub ft_vu: [f64; C],
    pub tyre: [TyreOut; C],
}

/// Jacobian of one corner in the form the solver uses. Block rows, in order,
/// are `ż_u, Ẇ_B, Ẇ_A, V̇_oB, V̇_oA`; each depends on the body only through the
/// stroke `s = G·q − z_u` and its rate.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct CornerJac {
    /// `∂row/∂s`, `∂row/∂ṡ`.
    r_s: [f64; 5],
    r_sd: [f64; 5],
    /// The wheel row's direct `∂/∂z_u`, `∂/∂ż_u` (the tyre), beyond the
    /// stroke's: the tyre enters no other row, so these are all the solver
    /// stores of it (no multiplications by structural zeros).
    dzu: f64,
    dvu: f64,
    /// `∂row/∂(W_B, W_A, V_oB, V_oA)`.
    dw: [[f64; 4]; 5],
    /// `∂Ẇ_B/∂x`, `∂Ẇ_A/∂x` (the valve): the spool enters no other row.
    dx: [f64; 2],
    /// Strut force partials: `∂F/∂s`, `∂F/∂ṡ`, `∂F/∂W_B`, `∂F/∂W_A`.
    df_ds: f64,
    df_dsd: f64,
    f_wb: f64,
    f_wa: f64,
    /// Valve flow partials: `∂/∂s`, `∂/∂W_B`, `∂/∂W_A`, `∂/∂x`.
    q_s: f64,
    q_wb: f64,
    q_wa: f64,
    q_x: f64,
    /// Spool row `ẍ`: `∂/∂x`, `∂/∂ẋ`.
    xd_x: f64,
    xd_xd: f64,
}

/// Corner-block unknowns: the state index of each block row/column.
const BLK: [usize; 5] = [VU, WB, WA, VOB, VOA];

/// ROS2 coefficient `γ = 1 + 1/√2`.
pub(crate) const GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;

/// A factored 5×5 corner block of `I − c·J`, unknowns `(ż_u, W_B, W_A,
/// V_oB, V_oA)`. The block is itself an arrow: chamber B and its accumulator
/// couple to chamber A and its accumulator only through the wheel (the
/// stroke), and the wheel row sees the chambers' oil but not the
/// accumulators'. So each chamber pair is a 2×2 (in m³, well conditioned:
/// `I − c·J` of a relaxing manifold), eliminated in terms of `ż_u`, and the
/// wheel's own Schur complement is a scalar.
#[derive(Debug, Clone, Copy, Default)]
struct CornerBlock {
    /// Inverses of the `(W_B, V_oB)` and `(W_A, V_oA)` blocks.
    pb_inv: [[f64; 2]; 2],
    pa_inv: [[f64; 2]; 2],
    /// Each pair's response to a unit `ż_u`.
    beta_b: [f64; 2],
    beta_a: [f64; 2],
    /// The wheel row's `W_B` and `W_A` entries.
    m01: f64,
    m02: f64,
    /// Reciprocal of the wheel's Schur complement.
    inv_d: f64,
}

/// Inverse of a 2×2, `None` if singular.
#[inline(always)]
fn inv2(a: f64, b: f64, c: f64, d: f64) -> Option<[[f64; 2]; 2]> {
    let det = a * d - b * c;
    if det.abs() <= 1e-300 || !det.is_finite() {
        return None;
    }
    let r = 1.0 / det;
    Some([[d * r, -b * r], [-c * r, a * r]])
}

impl CornerBlock {
    /// Factor the block `m` (rows and columns `ż_u, W_B, W_A, V_oB, V_oA`),
    /// whose zero pattern is the strut's; `None` if singular.
    #[inline(always)]
    fn factor(m: &[[f64; 5]; 5]) -> Option<Self> {
        let pb_inv = inv2(m[1][1], m[1][3], m[3][1], m[3][3])?;
        let pa_inv = inv2(m[2][2], m[2][4], m[4][2], m[4][4])?;
        let beta_b = [
            pb_inv[0][0] * m[1][0] + pb_inv[0][1] * m[3][0],
            pb_inv[1][0] * m[1][0] + pb_inv[1][1] * m[3][0],
        ];
        let beta_a = [
            pa_inv[0][0] * m[2][0] + pa_inv[0][1] * m[4][0],
            pa_inv[1][0] * m[2][0] + pa_inv[1][1] * m[4][0],
        ];
        let d = m[0][0] - m[0][1] * beta_b[0] - m[0][2] * beta_a[0];
        if d.abs() <= 1e-300 || !d.is_finite() {
            return None;
        }
        Some(Self {
            pb_inv,
            pa_inv,
            beta_b,
            beta_a,
            m01: m[0][1],
            m02: m[0][2],
            inv_d: 1.0 / d,
        })
    }

    /// Solve `m·y = r` for the block `m` this was built from.
    #[inline(always)]
    fn solve(&self, r: &[f64; 5]) -> [f64; 5] {
        let (p, q) = (&self.pb_inv, &self.pa_inv);
        let ab = [
            p[0][0] * r[1] + p[0][1] * r[3],
            p[1][0] * r[1] + p[1][1] * r[3],
        ];
        let aa = [
            q[0][0] * r[2] + q[0][1] * r[4],
            q[1][0] * r[2] + q[1][1] * r[4],
        ];
        let vu = (r[0] - self.m01 * ab[0] - self.m02 * aa[0]) * self.inv_d;
        [
            vu,
            ab[0] - self.beta_b[0] * vu,
            aa[0] - self.beta_a[0] * vu,
            ab[1] - self.beta_b[1] * vu,
            aa[1] - self.beta_a[1] * vu,
        ]
    }
}

/// Invert a small `B×B` matrix: a reciprocal for `B = 1`, the adjugate over
/// the determinant for `B = 3` (one division; the body's Schur complement is
/// symmetric and dominated by its diagonal, the mass matrix), Gauss–Jordan
/// with partial pivoting otherwise. `None` if singular.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn invert_small<const B: usize>(m: &[[f64; B]; B]) -> Option<[[f64; B]; B]> {
    if B == 1 {
        let d = m[0][0];
        if d.abs() <= 1e-300 || !d.is_finite() {
            return None;
        }
        let mut inv = [[0.0; B]; B];
        inv[0][0] = 1.0 / d;
        return Some(inv);
    }
    if B == 3 {
        let a = |r: usize, k: usize| m[r][k];
        let c00 = a(1, 1) * a(2, 2) - a(1, 2) * a(2, 1);
        let c01 = a(1, 2) * a(2, 0) - a(1, 0) * a(2, 2);
        let c02 = a(1, 0) * a(2, 1) - a(1, 1) * a(2, 0);
        let det = a(0, 0) * c00 + a(0, 1) * c01 + a(0, 2) * c02;
        if det.abs() <= 1e-300 || !det.is_finite() {
            return None;
        }
        let r = 1.0 / det;
        let mut inv = [[0.0; B]; B];
        inv[0][0] = c00 * r;
        inv[1][0] = c01 * r;
        inv[2][0] = c02 * r;
        inv[0][1] = (a(0, 2) * a(2, 1) - a(0, 1) * a(2, 2)) * r;
        inv[1][1] = (a(0, 0) * a(2, 2) - a(0, 2) * a(2, 0)) * r;
        inv[2][1] = (a(0, 1) * a(2, 0) - a(0, 0) * a(2, 1)) * r;
        inv[0][2] = (a(0, 1) * a(1, 2) - a(0, 2) * a(1, 1)) * r;
        inv[1][2] = (a(0, 2) * a(1, 0) - a(0, 0) * a(1, 2)) * r;
        inv[2][2] = (a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0)) * r;
        return Some(inv);
    }
    let mut a = *m;
    let mut inv = [[0.0; B]; B];
    for (j, row) in inv.iter_mut().enumerate() {
        row[j] = 1.0;
    }
    for col in 0..B {
        let mut p = col;
        for r in col + 1..B {
            if a[r][col].abs() > a[p][col].abs() {
                p = r;
            }
        }
        if a[p][col].abs() <= 1e-300 || !a[p][col].is_finite() {
            return None;
        }
        a.swap(col, p);
        inv.swap(col, p);
        let d = 1.0 / a[col][col];
        for k in 0..B {
            a[col][k] *= d;
            inv[col][k] *= d;
        }
        for r in 0..B {
            if r != col {
                let f = a[r][col];
                if f != 0.0 {
                    for k in 0..B {
                        a[r][k] -= f * a[col][k];
                        inv[r][k] -= f * inv[col][k];
                    }
                }
            }
        }
    }
    Some(inv)
}

/// The factored iteration matrix `I − c·J` of a vehicle.
#[derive(Debug, Clone, Copy)]
pub(crate) struct IterMatrix<const B: usize, const C: usize> {
    c: f64,
    /// What the solve needs of each corner's Jacobian.
    rows: [SolveRows; C],
    blk: [CornerBlock; C],
    /// `A_i⁻¹·b_i`: a block's response to a unit body velocity at its corner.
    v: [[f64; 5]; C],
    /// The block's force row `a_i` (over the block unknowns) and `e_F,i`.
    a: [[f64; 3]; C],
    /// `1/(1 − c·∂ẍ/∂ẋ − c²·∂ẍ/∂x)` of each spool.
    inv_den_xd: [f64; C],
    s_inv: [[f64; B]; B],
    ok: bool,
}

/// The parts of a corner's Jacobian that enter the right-hand sides of a
/// solve (the rest is in the factors).
#[derive(Debug, Clone, Copy, Default)]
struct SolveRows {
    r_s: [f64; 5],
    dzu: f64,
    dx: [f64; 2],
    df_ds: f64,
    q_s: f64,
    q_wb: f64,
    q_wa: f64,
    q_x: f64,
    xd_x: f64,
}

/// Derived constants of a hydropneumatic vehicle: its chassis and struts.
#[derive(Debug, Clone)]
pub(crate) struct Model<const B: usize, const C: usize> {
    pub chassis: Chassis<B, C>,
    pub struts: [Strut; C],
}

impl<const B: usize, const C: usize> Model<B, C> {
    /// Stroke and stroke rate of corner `i`.
    #[inline(always)]
    pub(crate) fn stroke(&self, y: &VState<B, C>, i: usize) -> (f64, f64) {
        (
            self.chassis.at(i, &y.q) - y.c[i][ZU],
            self.chassis.at(i, &y.qd) - y.c[i][VU],
        )
    }

    /// The struts' state parts at `y`.
    #[inline(always)]
    pub(crate) fn evals(&self, y: &VState<B, C>) -> [StrutEval; C] {
        let mut h = [StrutEval::default(); C];
        self.evals_into(y, &mut h);
        h
    }

    /// The struts' state parts at `y` without the partials (right-hand
    /// sides only).
    #[inline(always)]
    pub(crate) fn evals_values(&self, y: &VState<B, C>) -> [StrutEval; C] {
        let mut h = [StrutEval::default(); C];
        for i in 0..C {
            let (s, sd) = self.stroke(y, i);
            h[i] = self.struts[i].eval_values(s, sd, &y.c[i]);
        }
        h
    }

    /// The struts' state parts at `y`, into `h`.
    #[inline(always)]
    pub(crate) fn evals_into(&self, y: &VState<B, C>, h: &mut [StrutEval; C]) {
        for i in 0..C {
            let (s, sd) = self.stroke(y, i);
            h[i] = self.struts[i].eval(s, sd, &y.c[i]);
        }
    }

    /// Right-hand side at `y` (whose strut parts are `h`), `tau` into a step.
    #[inline(always)]
    pub(crate) fn rhs(
        &self,
        y: &VState<B, C>,
        h: &[StrutEval; C],
        tau: f64,
        inp: &VehicleIn<B, C>,
    ) -> Rhs<B, C> {
        let ch = &self.chassis;
        let mut f_body = [0.0; C];
        for i in 0..C {
            f_body[i] = h[i].f_strut;
        }
        if ch.n_bars > 0 {
            let mut s = [0.0; C];
            for i in 0..C {
                s[i] = self.stroke(y, i).0;
            }
            let bars = ch.bar_forces(&s);
            for i in 0..C {
                f_body[i] += bars[i];
            }
        }
        let mut r = Rhs {
            f: VState::zeros(),
            ft_vu: [0.0; C],
            tyre: [TyreOut::default(); C],
        };
        r.f.q = y.qd;
        r.f.qd = ch.body_accel(&f_body, &inp.ext);
        for i in 0..C {
            let c = &y.c[i];
            let ci = &inp.corner[i];
            let t = ch.tyre(i, c[ZU], c[VU], tau, ci);
            let fc = &mut r.f.c[i];
            fc[ZU] = c[VU];
            fc[VU] = ch.wheel_accel(i, f_body[i], t.f_n, ci);
            self.struts[i].rates(&h[i], c, ci.u, fc);
            if t.contact {
                r.ft_vu[i] = ch.wheels[i].k_t * ci.road_rate_m_s / ch.wheels[i].m_u;
            }
            r.tyre[i] = t;
        }
        r
    }

    /// The Jacobian of each corner from the strut parts and tyre contacts.
    #[inline(always)]
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) fn jac(&self, h: &[StrutEval; C], tyre: &[TyreOut; C]) -> [CornerJac; C] {
        std::array::from_fn(|i| self.corner_jac(i, &h[i], &tyre[i]))
    }

    /// The Jacobian of corner `i` from its strut part and tyre contact.
    #[inline(always)]
    fn corner_jac(&self, i: usize, hh: &StrutEval, tyre: &TyreOut) -> CornerJac {
        {
            let st = &self.struts[i];
            let sj = st.jac(hh);
            let w: &Wheel = &self.chassis.wheels[i];
            let (kt, ct) = if tyre.contact {
                (w.k_t, w.c_t)
            } else {
                (0.0, 0.0)
            };
            let inv_mu = 1.0 / w.m_u;
            let mut j = CornerJac {
                df_ds: hh.df_ds,
                df_dsd: hh.df_dsd,
                f_wb: sj.f_wb,
                f_wa: sj.f_wa,
                q_s: sj.q_s,
                q_wb: sj.q_wb,
                q_wa: sj.q_wa,
                q_x: sj.q_x,
                xd_x: -st.omega2,
                xd_xd: -st.two_zeta_omega,
                ..Default::default()
            };
            // Wheel row.
            j.r_s[0] = -hh.df_ds * inv_mu;
            j.r_sd[0] = -hh.df_dsd * inv_mu;
            j.dzu = -kt * inv_mu;
            j.dvu = -ct * inv_mu;
            j.dw[0] = [-sj.f_wb * inv_mu, -sj.f_wa * inv_mu, 0.0, 0.0];
            // Hydraulic rows (`sj.dx` is 0 beyond the chambers).
            j.dx = [sj.dx[0], sj.dx[1]];
            for r in 0..4 {
                j.r_s[r + 1] = sj.ds[r];
                j.dw[r + 1] = sj.dh[r];
            }
            j
        }
    }

    /// Factor `I − c·J` of the Jacobian `jac` (see the module doc).
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) fn factor(&self, jac: &[CornerJac; C], c: f64) -> IterMatrix<B, C> {
        self.factor_with(c, |i| jac[i])
    }

    /// Factor `I − c·J` of the Jacobian at the strut parts `h` and tyre
    /// contacts `tyre`, one corner's Jacobian at a time.
    #[inline(always)]
    pub(crate) fn factor_at(
        &self,
        h: &[StrutEval; C],
        tyre: &[TyreOut; C],
        c: f64,
    ) -> IterMatrix<B, C> {
        self.factor_with(c, |i| self.corner_jac(i, &h[i], &tyre[i]))
    }

    #[inline(always)]
    fn factor_with(&self, c: f64, jac_of: impl Fn(usize) -> CornerJac) -> IterMatrix<B, C> {
        let c2 = c * c;
        let mut rows = [SolveRows::default(); C];
        let mut ok = true;
        let mut blk = [CornerBlock::default(); C];
        let mut v = [[0.0; 5]; C];
        let mut a = [[0.0; 3]; C];
        let mut inv_den_xd = [0.0; C];
        let mut s: [[f64; B]; B] = [[0.0; B]; B];
        for j in 0..B {
            s[j][j] = self.chassis.mass[j];
        }
        for i in 0..C {
            let jc = &jac_of(i);
            rows[i] = SolveRows {
                r_s: jc.r_s,
                dzu: jc.dzu,
                dx: jc.dx,
                df_ds: jc.df_ds,
                q_s: jc.q_s,
                q_wb: jc.q_wb,
                q_wa: jc.q_wa,
                q_x: jc.q_x,
                xd_x: jc.xd_x,
            };
            let mut m = [[0.0; 5]; 5];
            let mut bcol = [0.0; 5];
            for r in 0..5 {
                // The tyre's direct terms are the wheel row's alone.
                m[r][0] = if r == 0 {
                    -c * (-jc.r_sd[0] + jc.dvu) - c2 * (-jc.r_s[0] + jc.dzu)
                } else {
                    c * jc.r_sd[r] + c2 * jc.r_s[r]
                };
                for k in 0..4 {
                    m[r][k + 1] = -c * jc.dw[r][k];
                }
                m[r][r] += 1.0;
                bcol[r] = -c * (jc.r_sd[r] + c * jc.r_s[r]);
            }
            match CornerBlock::factor(&m) {
                Some(lu) => {
                    blk[i] = lu;
                    v[i] = lu.solve(&bcol);
                }
                None => ok = false,
            }
            let e_f = jc.df_dsd + c * jc.df_ds;
            a[i] = [-e_f, jc.f_wb, jc.f_wa];
            let sigma = e_f - (a[i][0] * v[i][0] + a[i][1] * v[i][1] + a[i][2] * v[i][2]);
            let g = &self.chassis.geo[i];
            for r in 0..B {
                for k in 0..B {
                    s[r][k] -= c * sigma * g[r] * g[k];
                }
            }
            let den_xd = 1.0 - c * jc.xd_xd - c2 * jc.xd_x;
            ok &= den_xd != 0.0;
            inv_den_xd[i] = 1.0 / den_xd;
        }
        let s_inv = match invert_small(&s) {
            Some(inv) => inv,
            None => {
                ok = false;
                [[0.0; B]; B]
            }
        };
        IterMatrix {
            c,
            rows,
            blk,
            v,
            a,
            inv_den_xd,
            s_inv,
            ok,
        }
    }

    /// Solve `(I − c·J)·k = r` with the factored `m`.
    #[inline(always)]
    pub(crate) fn solve(&self, m: &IterMatrix<B, C>, r: &VState<B, C>) -> VState<B, C> {
        if !m.ok {
            // Singular iteration matrix (not seen in practice): explicit stage.
            return *r;
        }
        let c = m.c;
        let ch = &self.chassis;
        let mut k = VState::zeros();
        let mut u = [[0.0; 5]; C];
        let mut rb: [f64; B] = std::array::from_fn(|j| ch.mass[j] * r.qd[j]);
        for i in 0..C {
            let jc = &m.rows[i];
            let ri = &r.c[i];
            let ki = &mut k.c[i];
            ki[XD] = (ri[XD] + c * jc.xd_x * ri[X]) * m.inv_den_xd[i];
            ki[X] = ri[X] + c * ki[XD];
            let rs = ch.at(i, &r.q) - ri[ZU];
            // Only the wheel row sees the tyre, only the chambers the spool.
            let rhs = [
                ri[VU] + c * (jc.r_s[0] * rs + jc.dzu * ri[ZU]),
                ri[WB] + c * (jc.r_s[1] * rs + jc.dx[0] * ki[X]),
                ri[WA] + c * (jc.r_s[2] * rs + jc.dx[1] * ki[X]),
                ri[VOB] + c * (jc.r_s[3] * rs),
                ri[VOA] + c * (jc.r_s[4] * rs),
            ];
            u[i] = m.blk[i].solve(&rhs);
            let alpha = m.a[i][0] * u[i][0] + m.a[i][1] * u[i][1] + m.a[i][2] * u[i][2];
            let t = c * (jc.df_ds * rs + alpha);
            let g = &ch.geo[i];
            for j in 0..B {
                rb[j] += g[j] * t;
            }
        }
        for j in 0..B {
            let mut acc = 0.0;
            for l in 0..B {
                acc += m.s_inv[j][l] * rb[l];
            }
            k.qd[j] = acc;
            k.q[j] = r.q[j] + c * acc;
        }
        for i in 0..C {
            let jc = &m.rows[i];
            let vs = ch.at(i, &k.qd);
            let ri = &r.c[i];
            let ki = &mut k.c[i];
            for a in 0..5 {
                ki[BLK[a]] = u[i][a] - m.v[i][a] * vs;
            }
            ki[ZU] = ri[ZU] + c * ki[VU];
            let ks = ch.at(i, &k.q) - ki[ZU];
            ki[QV] =
                ri[QV] + c * (jc.q_s * ks + jc.q_wb * ki[WB] + jc.q_wa * ki[WA] + jc.q_x * ki[X]);
        }
        k
    }

    /// Spool stops of every corner.
    #[inline(always)]
    pub(crate) fn project(y: &mut VState<B, C>) {
        for c in &mut y.c {
            Strut::project(c);
        }
    }

    /// One ROS2 sub-step of length `h` from `y` (strut parts `hy`) at `tau`.
    #[inline(always)]
    pub(crate) fn ros2_step(
        &self,
        y: &VState<B, C>,
        hy: &[StrutEval; C],
        tau: f64,
        h: f64,
        inp: &VehicleIn<B, C>,
    ) -> VState<B, C> {
        let gh = GAMMA * h;
        let r1 = self.rhs(y, hy, tau, inp);
        // A fresh Jacobian every sub-step: freezing it over a 1 ms call
        // was measured to cost p_B accuracy (blow-off and lift-off switch
        // within a call) for a ~10 % gain.
        let m = self.factor_at(hy, &r1.tyre, gh);
        let mut rhs1 = r1.f;
        rhs1.zip_in_place(&r1.f, |x, _| x * h);
        let mut ft = [0.0; C];
        for i in 0..C {
            ft[i] = gh * h * r1.ft_vu[i];
            rhs1.c[i][VU] += ft[i];
        }
        let k1 = self.solve(&m, &rhs1);
        let y2 = y.axpy(1.0, &k1);
        let r2 = self.rhs(&y2, &self.evals_values(&y2), tau + h, inp);
        let mut rhs2 = r2.f;
        rhs2.zip_in_place(&k1, |f, k| f * h - k * 2.0);
        for i in 0..C {
            rhs2.c[i][VU] -= ft[i];
        }
        let k2 = self.solve(&m, &rhs2);
        let mut y_new = *y;
        y_new.zip_in_place(&k1, |a, b| a + b * 1.5);
        y_new.zip_in_place(&k2, |a, b| a + b * 0.5);
        Self::project(&mut y_new);
        y_new
    }

    /// Truth of corner `i` from the right-hand side `r` at `y` (strut part `h`).
    pub(crate) fn corner_truth(
        &self,
        y: &VState<B, C>,
        h: &[StrutEval; C],
        r: &Rhs<B, C>,
        i: usize,
        inp: &VehicleIn<B, C>,
    ) -> Truth {
        let (k, d) = self.struts[i].stiffness_damping(&h[i]);
        let c = &y.c[i];
        let z_s = self.chassis.at(i, &y.q);
        Truth {
            z_r_m: r.tyre[i].z_r_m,
            z_s_m: z_s,
            z_u_m: c[ZU],
            stroke_m: z_s - c[ZU],
            a_s_m_s2: self.chassis.at(i, &r.f.qd),
            a_u_m_s2: r.f.c[i][VU],
            tyre_force_n: r.tyre[i].f_n,
            p_b_pa: h[i].p_b,
            p_a_pa: h[i].p_a,
            p_gb_pa: h[i].p_gb,
            p_ga_pa: h[i].p_ga,
            stiffness_n_m: k,
            damping_n_s_m: d,
            spool_x: c[X].clamp(-1.0, 1.0),
            spool_u: inp.corner[i].u,
        }
    }
}

/// A hydropneumatic vehicle in motion: its model, state and clock. The
/// vehicles the bench runs ([`HydroCar`], [`super::fullcar::FullCar`]) wrap
/// one of these.
#[derive(Debug, Clone)]
pub(crate) struct Sim<const B: usize, const C: usize> {
    pub model: Model<B, C>,
    pub y: VState<B, C>,
    /// Strut parts at `y` (kept in step with `y`): `truth()` reads them, the
    /// next step's first stage reuses them.
    pub hyd: [StrutEval; C],
    pub t_s: f64,
    pub last: VehicleIn<B, C>,
    pub last_dt_s: f64,
    pub max_substep_s: f64,
}

impl<const B: usize, const C: usize> Sim<B, C> {
    /// At `y` (a static equilibrium), with sub-steps of at most
    /// `max_substep_s`; `nominal` are the inputs `truth()` assumes before
    /// the first step (gravity, no payload).
    pub(crate) fn new(
        model: Model<B, C>,
        y: VState<B, C>,
        nominal: VehicleIn<B, C>,
        max_substep_s: f64,
    ) -> Self {
        let hyd = model.evals(&y);
        Self {
            model,
            y,
            hyd,
            t_s: 0.0,
            last: nominal,
            last_dt_s: 0.0,
            max_substep_s,
        }
    }

    /// Advance by `dt_s` with `inp` held (road ramped).
    #[inline]
    pub(crate) fn step(&mut self, dt_s: f64, inp: &VehicleIn<B, C>) {
        let Some((n, h)) = super::substeps(dt_s, self.max_substep_s) else {
            return;
        };
        let (mut y, mut hy) = (self.y, self.hyd);
        for k in 0..n {
            let tau = k as f64 * h;
            y = self.model.ros2_step(&y, &hy, tau, h, inp);
            self.model.evals_into(&y, &mut hy);
        }
        self.y = y;
        self.hyd = hy;
        self.t_s += dt_s;
        self.last = *inp;
        self.last_dt_s = dt_s;
    }

    /// Right-hand side at the current state (end of the last step).
    pub(crate) fn rhs_now(&self) -> Rhs<B, C> {
        self.model
            .rhs(&self.y, &self.hyd, self.last_dt_s, &self.last)
    }

    /// Set a state and re-evaluate the strut parts.
    pub(crate) fn set_state(&mut self, y: VState<B, C>) {
        self.y = y;
        self.hyd = self.model.evals(&y);
    }
}

/// The quarter car's model from its parameters: one corner under a heave-only
/// body of mass `m_s`.
pub(crate) fn quarter_model(params: &PlantParams) -> Result<Model<1, 1>, ParamError> {
    params.validate("parameters")?;
    let v = &params.vehicle;
    let strut = Strut::new(params, v.m_s_kg * v.g_m_s2, "vehicle.m_s_kg")?;
    Ok(Model {
        chassis: Chassis {
            mass: [v.m_s_kg],
            geo: [[1.0]],
            wheels: [Wheel {
                m_u: v.m_u_kg,
                k_t: params.tyre.k_t_n_m,
                c_t: params.tyre.c_t_n_s_m,
                delta0: (v.m_s_kg + v.m_u_kg) * v.g_m_s2 / params.tyre.k_t_n_m,
            }],
            bars: Default::default(),
            n_bars: 0,
            g: v.g_m_s2,
        },
        struts: [strut],
    })
}

/// The quarter car's static state with the body `offset_m` above ride height.
pub(crate) fn quarter_static(model: &Model<1, 1>, offset_m: f64) -> VState<1, 1> {
    let mut y = VState::zeros();
    y.q[0] = offset_m;
    model.struts[0].static_state(offset_m, &mut y.c[0]);
    y
}

/// The quarter car's step inputs.
pub(crate) fn quarter_inputs(p: &Chassis<1, 1>, i: &Inputs) -> VehicleIn<1, 1> {
    let load = super::chassis::finite_or_zero(i.load_n);
    VehicleIn {
        corner: [CornerIn::new(i.spool_cmd, i.road_m, i.road_rate_m_s, 0.0)],
        ext: [-p.mass[0] * p.g - load],
    }
}

/// The hydropneumatic quarter car (model.md), the plant the bench runs: the
/// one-corner vehicle.
#[derive(Debug, Clone)]
pub struct HydroCar {
    sim: Sim<1, 1>,
}

impl HydroCar {
    /// At static equilibrium on a flat road with the valve neutral, the body
    /// `body_offset_m` above ride height (chamber B holds `A_B·offset` of extra
    /// oil). Errors if the parameters are invalid or the offset is not strictly
    /// between the stops.
    pub fn new(params: &PlantParams, body_offset_m: f64) -> Result<Self, ParamError> {
        let model = quarter_model(params)?;
        params.check_offset(body_offset_m)?;
        let y = quarter_static(&model, body_offset_m);
        let nominal = quarter_inputs(&model.chassis, &Inputs::default());
        Ok(Self {
            sim: Sim::new(model, y, nominal, params.solver.max_substep_s),
        })
    }

    /// Override the largest sub-step, s (for convergence studies).
    pub fn set_max_substep_s(&mut self, h_s: f64) {
        self.sim.max_substep_s = h_s;
    }

    /// Oil held by both chambers and both accumulators, m³ (as volumes at each
    /// chamber's static pressure; see the module doc).
    pub fn oil_volume_m3(&self) -> f64 {
        let c = &self.sim.y.c[0];
        c[WB] + c[WA] + c[VOB] + c[VOA]
    }

    /// Oil the valve has delivered into the strut since the start, m³.
    pub fn valve_volume_m3(&self) -> f64 {
        self.sim.y.c[0][QV]
    }

    /// Set body and wheel velocities, m/s (to start a free response).
    pub fn set_velocities(&mut self, v_s_m_s: f64, v_u_m_s: f64) {
        let mut y = self.sim.y;
        y.qd[0] = v_s_m_s;
        y.c[0][VU] = v_u_m_s;
        self.sim.set_state(y);
    }
}

impl Plant for HydroCar {
    fn step(&mut self, dt_s: f64, inputs: &Inputs) {
        let inp = quarter_inputs(&self.sim.model.chassis, inputs);
        self.sim.step(dt_s, &inp);
    }

    fn time_s(&self) -> f64 {
        self.sim.t_s
    }

    fn truth(&self) -> Truth {
        let s = &self.sim;
        let r = s.rhs_now();
        s.model.corner_truth(&s.y, &s.hyd, &r, 0, &s.last)
    }

    fn static_state(&self) -> Option<StaticState> {
        let (p_b_pa, p_a_pa) = self.sim.model.struts[0].static_pressures_pa();
        Some(StaticState { p_b_pa, p_a_pa })
    }
}

/// Test support: the dense Jacobian of a vehicle and flat state vectors.
#[cfg(test)]
pub(crate) mod dense {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    pub(crate) fn to_vec<const B: usize, const C: usize>(y: &VState<B, C>) -> DVector<f64> {
        DVector::from_iterator(VState::<B, C>::LEN, y.flat())
    }

    /// The dense Jacobian the structured solver factors.
    pub(crate) fn jacobian<const B: usize, const C: usize>(
        m: &Model<B, C>,
        jac: &[CornerJac; C],
    ) -> DMatrix<f64> {
        let n = VState::<B, C>::LEN;
        let ch = &m.chassis;
        let mut j = DMatrix::zeros(n, n);
        let base = |i: usize| 2 * B + NC * i;
        for b in 0..B {
            j[(b, B + b)] = 1.0;
        }
        for (i, jc) in jac.iter().enumerate() {
            let g = &ch.geo[i];
            let o = base(i);
            for r in 0..B {
                let mr = ch.mass[r];
                for k in 0..B {
                    j[(B + r, k)] += g[r] * jc.df_ds * g[k] / mr;
                    j[(B + r, B + k)] += g[r] * jc.df_dsd * g[k] / mr;
                }
                j[(B + r, o + ZU)] = -g[r] * jc.df_ds / mr;
                j[(B + r, o + VU)] = -g[r] * jc.df_dsd / mr;
                j[(B + r, o + WB)] = g[r] * jc.f_wb / mr;
                j[(B + r, o + WA)] = g[r] * jc.f_wa / mr;
            }
            j[(o + ZU, o + VU)] = 1.0;
            for (a, &row) in BLK.iter().enumerate() {
                for k in 0..B {
                    j[(o + row, k)] = jc.r_s[a] * g[k];
                    j[(o + row, B + k)] = jc.r_sd[a] * g[k];
                }
                let (dzu, dvu) = if a == 0 { (jc.dzu, jc.dvu) } else { (0.0, 0.0) };
                j[(o + row, o + ZU)] = -jc.r_s[a] + dzu;
                j[(o + row, o + VU)] = -jc.r_sd[a] + dvu;
                for (w, &col) in [WB, WA, VOB, VOA].iter().enumerate() {
                    j[(o + row, o + col)] = jc.dw[a][w];
                }
                if a == 1 || a == 2 {
                    j[(o + row, o + X)] = jc.dx[a - 1];
                }
            }
            j[(o + X, o + XD)] = 1.0;
            j[(o + XD, o + X)] = jc.xd_x;
            j[(o + XD, o + XD)] = jc.xd_xd;
            for k in 0..B {
                j[(o + QV, k)] = jc.q_s * g[k];
            }
            j[(o + QV, o + ZU)] = -jc.q_s;
            j[(o + QV, o + WB)] = jc.q_wb;
            j[(o + QV, o + WA)] = jc.q_wa;
            j[(o + QV, o + X)] = jc.q_x;
        }
        j
    }

    /// Check the analytic Jacobian at `y` against central differences of the
    /// right-hand side; `steps[k]` is the difference step of flat state `k`.
    pub(crate) fn check_jacobian<const B: usize, const C: usize>(
        m: &Model<B, C>,
        y: &VState<B, C>,
        inp: &VehicleIn<B, C>,
        steps: &[f64],
    ) {
        let h = m.evals(y);
        let r = m.rhs(y, &h, 0.0, inp);
        let ana = jacobian(m, &m.jac(&h, &r.tyre));
        let f0 = to_vec(&r.f);
        let n = VState::<B, C>::LEN;
        for col in 0..n {
            let mut yp = *y;
            *yp.at_mut(col) += steps[col];
            let mut ym = *y;
            *ym.at_mut(col) -= steps[col];
            let fp = to_vec(&m.rhs(&yp, &m.evals(&yp), 0.0, inp).f);
            let fm = to_vec(&m.rhs(&ym, &m.evals(&ym), 0.0, inp).f);
            for row in 0..n {
                let num = (fp[row] - fm[row]) / (2.0 * steps[col]);
                let a = ana[(row, col)];
                let tol = 1e-5 * num.abs().max(a.abs()) + 1e-9 * f0[row].abs() / steps[col] + 1e-14;
                assert!(
                    (num - a).abs() <= tol,
                    "J[{row},{col}] analytic {a} vs fd {num}"
                );
            }
        }
    }

    /// Check the structured solve against a dense LU of `I − c·J`.
    pub(crate) fn check_solve<const B: usize, const C: usize>(
        m: &Model<B, C>,
        jac: &[CornerJac; C],
        c: f64,
        r: &VState<B, C>,
    ) {
        let n = VState::<B, C>::LEN;
        let dj = jacobian(m, jac);
        let it = m.factor(jac, c);
        let k = to_vec(&m.solve(&it, r));
        let dense = (DMatrix::identity(n, n) - dj * c)
            .lu()
            .solve(&to_vec(r))
            .unwrap();
        for i in 0..n {
            let tol = 1e-9 * dense[i].abs() + 1e-12 * dense.amax() * 1e-9;
            assert!(
                (k[i] - dense[i]).abs() <= tol,
                "c {c} k[{i}] {} vs {}",
                k[i],
                dense[i]
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::dense::*;
    use super::*;

    /// Difference steps of the quarter car's states.
    const QSTEPS: [f64; 11] = [
        1e-6, 1e-5, 1e-6, 1e-5, 1e-12, 1e-12, 1e-9, 1e-9, 1e-5, 1e-3, 1e-12,
    ];

    fn moving_quarter(dy: &Model<1, 1>) -> VState<1, 1> {
        let mut y = quarter_static(dy, 0.01);
        // A state off equilibrium: moving, pressures off static, spool open,
        // blow-off open in B, tyre in contact.
        y.qd[0] = 0.3;
        let c = &mut y.c[0];
        c[VU] = -0.5;
        c[ZU] = 0.004;
        c[WB] *= 1.0 + 15e5 / 1.2e9;
        c[WA] *= 1.0 - 3e5 / 1.2e9;
        c[X] = 0.4;
        c[XD] = 20.0;
        y
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let p = PlantParams::default();
        let dy = quarter_model(&p).unwrap();
        let y = moving_quarter(&dy);
        for u in [0.6, -0.6] {
            let mut y = y;
            y.c[0][X] = u * 0.7;
            let inp = VehicleIn {
                corner: [CornerIn {
                    u,
                    road0_m: 0.01,
                    road_rate_m_s: 0.2,
                    geo_load_n: 0.0,
                }],
                ext: [-p.vehicle.m_s_kg * p.vehicle.g_m_s2 - 100.0],
            };
            check_jacobian(&dy, &y, &inp, &QSTEPS);
        }
    }

    #[test]
    fn structured_solve_matches_dense_lu() {
        let p = PlantParams::default();
        let dy = quarter_model(&p).unwrap();
        let mut y = quarter_static(&dy, 0.02);
        y.qd[0] = 0.8;
        y.c[0][WB] *= 1.0 + 40e5 / 1.2e9;
        y.c[0][X] = -0.5;
        let inp = quarter_inputs(
            &dy.chassis,
            &Inputs {
                spool_cmd: -0.5,
                ..Default::default()
            },
        );
        let h = dy.evals(&y);
        let r = dy.rhs(&y, &h, 0.0, &inp);
        let jac = dy.jac(&h, &r.tyre);
        for c in [1e-5, 2.5e-4 * GAMMA, 1e-2] {
            let mut rr = r.f;
            for k in 0..VState::<1, 1>::LEN {
                *rr.at_mut(k) *= 1e-3 * (1.0 + k as f64);
            }
            check_solve(&dy, &jac, c, &rr);
        }
    }

    #[test]
    fn structured_solve_matches_dense_lu_on_a_random_jacobian() {
        // A pseudo-random corner Jacobian, dense wherever the strut's
        // structure allows (chamber B and its accumulator do not see chamber
        // A or its accumulator; the wheel row sees no accumulator; only the
        // wheel row sees the tyre, only the chambers the spool).
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let dy = quarter_model(&PlantParams::default()).unwrap();
        let mut jc = CornerJac::default();
        for a in 0..5 {
            jc.r_s[a] = 3.0 * rnd();
            jc.r_sd[a] = 3.0 * rnd();
            if a == 0 {
                jc.dzu = 3.0 * rnd();
                jc.dvu = 3.0 * rnd();
            }
            if a == 1 || a == 2 {
                jc.dx[a - 1] = 3.0 * rnd();
            }
            for w in 0..4 {
                let structural = match a {
                    0 => w < 2,
                    1 | 3 => w == 0 || w == 2,
                    _ => w == 1 || w == 3,
                };
                if structural {
                    jc.dw[a][w] = 3.0 * rnd();
                }
            }
        }
        jc.df_ds = 300.0 * rnd();
        jc.df_dsd = 300.0 * rnd();
        jc.f_wb = 300.0 * rnd();
        jc.f_wa = 300.0 * rnd();
        jc.q_s = rnd();
        jc.q_x = rnd();
        jc.xd_x = -4.0;
        jc.xd_xd = -1.0;
        let mut r = VState::<1, 1>::zeros();
        for k in 0..VState::<1, 1>::LEN {
            *r.at_mut(k) = rnd();
        }
        for c in [0.3, 1.0, 2.0] {
            check_solve(&dy, &[jc], c, &r);
        }
    }

    #[test]
    fn static_state_is_an_equilibrium() {
        let p = PlantParams::default();
        let dy = quarter_model(&p).unwrap();
        for off in [0.0, 0.01, -0.02] {
            let y = quarter_static(&dy, off);
            let inp = quarter_inputs(&dy.chassis, &Inputs::default());
            let h = dy.evals(&y);
            let f = dy.rhs(&y, &h, 0.0, &inp).f;
            assert!(
                f.qd[0].abs() < 1e-9 && f.c[0][VU].abs() < 1e-9,
                "{off}: {f:?}"
            );
            assert!(f.c[0][WB].abs() < 1e-18 && f.c[0][VOB].abs() < 1e-18);
            assert!((h[0].p_b - p.static_pressures_pa().0).abs() < 1e-6);
        }
    }
}
