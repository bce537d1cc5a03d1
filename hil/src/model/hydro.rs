//! The hydropneumatic quarter car of `shared/design/model.md`, integrated by a
//! linearly implicit, L-stable Rosenbrock method.
//!
//! # Equations and state
//! Quarter car with tyre lift-off, double-acting cylinder, damping manifold
//! (regularised bleed orifice + blow-off each way) to a diaphragm accumulator
//! on each chamber (or on B only with `rod_accumulator = false`), 4/3 servo
//! valve between an ideal pump and the reservoir, second-order spool with a
//! stop at ±1, seal friction, end stops, cavitation floor. Ten states:
//! `z_s, ż_s, z_u, ż_u, W_B, W_A, V_oB, V_oA, x, ẋ`, plus the integrated valve
//! flow `∫Q_v dt` for the oil bookkeeping.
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
//! `n = ceil(dt / solver.max_substep_s)` equal sub-steps (default 0.25 ms, 4
//! per 1 ms HIL step) of ROS2 (Verwer, Spee, Blom & Hundsdorfer 1999): two
//! stages, order 2 for any Jacobian approximation (a W-method), L-stable with
//! `γ = 1 + 1/√2`, one LU per sub-step (of the 6×6 left after eliminating the
//! kinematic rows and the spool), two right-hand sides. The
//! Jacobian is analytic (checked against finite differences in the tests);
//! the road within a step is `road_m + road_rate_m_s·τ` (the time derivative
//! enters through ROS2's `f_t` term). The spool stop is a projection after each
//! sub-step (`x` clipped to ±1, outward `ẋ` zeroed). The system is diagonally
//! rescaled before the LU so the pivots see comparable magnitudes.
//! Cost: every transcendental of an evaluation (two `ln` for the chambers, an
//! `ln`+`exp` per gas spring, eight `sqrt` in the four `φ`, one `exp` for the
//! friction `tanh`) sits in the state part [`Hyd`], evaluated twice per
//! sub-step; the car keeps the one of its current state, so `truth()` and the
//! next step's first stage cost no further evaluation.
//! Accuracy against a Dormand–Prince reference at rtol 1e-9
//! ([`super::reference`]) and the step-halving order are pinned by tests.
//!
//! Nothing here reads a clock, does I/O or allocates in `step`.
use super::elements::{end_stop, friction, manifold, phi};
use super::params::{ParamError, PlantParams};
use super::{Inputs, Plant, StaticState, Truth};
use nalgebra::{SMatrix, SVector};

/// Number of states.
pub(crate) const N: usize = 10;
/// A state vector.
pub(crate) type State = SVector<f64, N>;
type Jac = SMatrix<f64, N, N>;

pub(crate) const ZS: usize = 0;
pub(crate) const VS: usize = 1;
pub(crate) const ZU: usize = 2;
pub(crate) const VU: usize = 3;
pub(crate) const WB: usize = 4;
pub(crate) const WA: usize = 5;
pub(crate) const VOB: usize = 6;
pub(crate) const VOA: usize = 7;
pub(crate) const X: usize = 8;
pub(crate) const XD: usize = 9;

/// Inputs of one step call, sanitised.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct StepInputs {
    /// Spool command clamped to [-1, 1] (a non-finite command is 0).
    pub u: f64,
    /// Road height at the start of the step, m.
    pub road0_m: f64,
    /// Road rate over the step, m/s.
    pub road_rate_m_s: f64,
    /// Payload, N, down +.
    pub load_n: f64,
}

impl StepInputs {
    pub(crate) fn new(i: &Inputs) -> Self {
        let fin = |v: f64| if v.is_finite() { v } else { 0.0 };
        Self {
            u: fin(i.spool_cmd).clamp(-1.0, 1.0),
            road0_m: fin(i.road_m),
            road_rate_m_s: fin(i.road_rate_m_s),
            load_n: fin(i.load_n),
        }
    }
}

/// One evaluation of the right-hand side (and, if asked, its Jacobian), as
/// the reference solver and the tests use it; the integrator uses the parts
/// ([`Hyd`], [`Rhs`], [`JacRows`]) directly.
#[derive(Debug, Clone)]
// The Jacobian and pressures are read by the unit tests only.
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) struct Eval {
    pub f: State,
    /// Total valve flow into the strut, m³/s (derivative of `∫Q_v`).
    pub fq: f64,
    pub jac: Jac,
    /// Gradient of `fq`.
    pub jq: State,
    pub p_b: f64,
}

/// The part of the right-hand side that depends on the state alone (not on
/// the inputs or the time): chamber and gas pressures, manifold and valve
/// flows, strut force, and the partial derivatives the Jacobian is built from.
/// It holds every transcendental function of an evaluation, so the
/// integrator computes it once per state and [`HydroCar`] keeps the one of its
/// current state for `truth()` and the next step.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Hyd {
    p_b: f64,
    dpb_dw: f64,
    dpb_ds: f64,
    p_a: f64,
    dpa_dw: f64,
    dpa_ds: f64,
    p_gb: f64,
    dpgb: f64,
    vgb: f64,
    p_ga: f64,
    dpga: f64,
    vga: f64,
    q_ob: f64,
    dqob_ddp: f64,
    dqob_dvo_x: f64,
    q_oa: f64,
    dqoa_ddp: f64,
    dqoa_dvo_x: f64,
    q_vb: f64,
    dqvb_dx: f64,
    dqvb_dpb: f64,
    q_va: f64,
    dqva_dx: f64,
    dqva_dpa: f64,
    live_x: f64,
    f_strut: f64,
    df_ds: f64,
    df_dsd: f64,
}

/// Right-hand side at one state and time: `f`, the valve flow and the parts
/// that depend on the inputs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rhs {
    f: State,
    fq: f64,
    ft_vu: f64,
    contact: bool,
    f_tyre: f64,
    z_r: f64,
}

/// The Jacobian in the form the solver uses: the six dynamic rows
/// (`ż_s`, `ż_u`, `W_B`, `W_A`, `V_oB`, `V_oA`, in [`RED`] order) as dense
/// rows over all states, and the spool row. The kinematic rows (`ż = v` for
/// body, wheel and spool) are ones, implicit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct JacRows {
    red: [[f64; N]; 6],
    xd_x: f64,
    xd_xd: f64,
}

impl JacRows {
    /// The dense `N×N` matrix.
    pub(crate) fn to_dense(self) -> Jac {
        let mut j = Jac::zeros();
        j[(ZS, VS)] = 1.0;
        j[(ZU, VU)] = 1.0;
        j[(X, XD)] = 1.0;
        j[(XD, X)] = self.xd_x;
        j[(XD, XD)] = self.xd_xd;
        for (a, &i) in RED.iter().enumerate() {
            for c in 0..N {
                j[(i, c)] = self.red[a][c];
            }
        }
        j
    }

    /// The rows of a dense Jacobian with the plant's kinematic rows.
    #[cfg(test)]
    pub(crate) fn from_dense(jac: &Jac) -> Self {
        let mut red = [[0.0; N]; 6];
        for (a, &i) in RED.iter().enumerate() {
            for c in 0..N {
                red[a][c] = jac[(i, c)];
            }
        }
        Self {
            red,
            xd_x: jac[(XD, X)],
            xd_xd: jac[(XD, XD)],
        }
    }
}
/// Derived constants of the hydropneumatic plant.
#[derive(Debug, Clone)]
pub(crate) struct Dynamics {
    m_s: f64,
    m_u: f64,
    g: f64,
    k_t: f64,
    c_t: f64,
    delta0: f64,
    a_b: f64,
    a_a: f64,
    v_b0: f64,
    v_a0: f64,
    s_min: f64,
    s_max: f64,
    k_stop: f64,
    c_stop: f64,
    beta: f64,
    p_min: f64,
    p_ref_b: f64,
    p_ref_a: f64,
    r_min_b: f64,
    r_min_a: f64,
    g_ob: f64,
    dptr_b: f64,
    g_oa: f64,
    dptr_a: f64,
    dp_bo: f64,
    k_bo: f64,
    v0_b: f64,
    pgs_b: f64,
    vgs_b: f64,
    n_b: f64,
    v0_a: f64,
    pgs_a: f64,
    vgs_a: f64,
    n_a: f64,
    rod_acc: bool,
    p_s: f64,
    p_r: f64,
    k_v: f64,
    dptr_v: f64,
    /// Spool `ω_v²` and `2·ζ_v·ω_v`.
    omega2: f64,
    two_zeta_omega: f64,
    g_leak: f64,
    f_v: f64,
    f_c: f64,
    v_eps: f64,
    band: f64,
    pub(crate) max_substep_s: f64,
}

/// Chamber pressure from content and volume: `(p, ∂p/∂W, ∂p/∂s)`.
#[inline]
fn chamber(
    w: f64,
    v: f64,
    dv_ds: f64,
    p_ref: f64,
    r_min: f64,
    beta: f64,
    p_min: f64,
) -> (f64, f64, f64) {
    let r = w / v;
    if r > r_min {
        (p_ref + beta * r.ln(), beta / w, -beta * dv_ds / v)
    } else {
        (p_min, 0.0, 0.0)
    }
}

/// Diaphragm bottoming: outflow fades to 0 as `V_o` goes to 0 over `band`.
/// Returns `(Q, ∂Q/∂Δp, extra ∂Q/∂V_o)`.
#[inline]
fn bottoming(q: f64, dq: f64, v_o: f64, band: f64) -> (f64, f64, f64) {
    if q >= 0.0 || v_o >= band {
        (q, dq, 0.0)
    } else if v_o <= 0.0 {
        (0.0, 0.0, 0.0)
    } else {
        let f = v_o / band;
        (q * f, dq * f, q / band)
    }
}

/// Gas pressure and `∂p_g/∂V_o` for oil content `v_o`.
#[inline]
fn gas(v_o: f64, v0: f64, pgs: f64, vgs: f64, n: f64) -> (f64, f64, f64) {
    let vg_min = 1e-3 * vgs;
    let raw = v0 - v_o;
    let (vg, live) = if raw > vg_min {
        (raw, 1.0)
    } else {
        (vg_min, 0.0)
    };
    // (V_gs/V_g)^n as exp(n·ln(V_gs/V_g)): two cheap libm calls instead of powf.
    let p = pgs * (n * (vgs / vg).ln()).exp();
    (p, live * n * p / vg, vg)
}

impl Dynamics {
    pub(crate) fn new(p: &PlantParams) -> Result<Self, ParamError> {
        p.validate("parameters")?;
        let (p_bs, p_as) = p.static_pressures_pa();
        let beta = p.oil.bulk_modulus_pa;
        let k_or = (2.0 / p.oil.density_kg_m3).sqrt();
        let ab = &p.accumulator_b;
        let aa = &p.accumulator_a;
        let v = &p.valve;
        Ok(Self {
            m_s: p.vehicle.m_s_kg,
            m_u: p.vehicle.m_u_kg,
            g: p.vehicle.g_m_s2,
            k_t: p.tyre.k_t_n_m,
            c_t: p.tyre.c_t_n_s_m,
            delta0: (p.vehicle.m_s_kg + p.vehicle.m_u_kg) * p.vehicle.g_m_s2 / p.tyre.k_t_n_m,
            a_b: p.cylinder.area_b_m2,
            a_a: p.cylinder.area_a_m2,
            v_b0: p.cylinder.volume_b0_m3,
            v_a0: p.cylinder.volume_a0_m3,
            s_min: p.stops.s_min_m,
            s_max: p.stops.s_max_m,
            k_stop: p.stops.k_stop_n_m,
            c_stop: p.stops.c_stop_n_s_m,
            beta,
            p_min: p.oil.p_min_pa,
            p_ref_b: p_bs,
            p_ref_a: p_as,
            r_min_b: ((p.oil.p_min_pa - p_bs) / beta).exp(),
            r_min_a: ((p.oil.p_min_pa - p_as) / beta).exp(),
            g_ob: p.orifice_b.c_d * p.orifice_b.area_m2 * k_or,
            dptr_b: p.orifice_b.dp_transition_pa,
            g_oa: p.orifice_a.c_d * p.orifice_a.area_m2 * k_or,
            dptr_a: p.orifice_a.dp_transition_pa,
            dp_bo: p.blow_off.dp_crack_pa,
            k_bo: p.blow_off.k_m3_s_pa,
            v0_b: ab.volume_m3,
            pgs_b: p_bs,
            vgs_b: ab.precharge_pa * ab.volume_m3 / p_bs,
            n_b: ab.polytropic_n,
            v0_a: aa.volume_m3,
            pgs_a: p_as,
            vgs_a: aa.precharge_pa * aa.volume_m3 / p_as,
            n_a: aa.polytropic_n,
            rod_acc: p.rod_accumulator,
            p_s: v.supply_pa,
            p_r: v.reservoir_pa,
            k_v: v.q_nominal_m3_s / v.dp_nominal_pa.sqrt(),
            dptr_v: v.dp_transition_pa,
            omega2: v.omega_rad_s * v.omega_rad_s,
            two_zeta_omega: 2.0 * v.zeta * v.omega_rad_s,
            g_leak: v.leakage_m3_s_pa,
            f_v: p.friction.f_v_n_s_m,
            f_c: p.friction.f_c_n,
            v_eps: p.friction.v_eps_m_s,
            band: p.solver.diaphragm_band_m3,
            max_substep_s: p.solver.max_substep_s,
        })
    }

    /// Static equilibrium with the body `offset` above ride height: the
    /// pressures of the nominal state, chamber B holding `A_B·offset` more oil
    /// (chamber A `A_A·offset` less), accumulators at their static fill.
    pub(crate) fn static_state(&self, offset_m: f64) -> State {
        let mut y = State::zeros();
        y[ZS] = offset_m;
        y[WB] = self.v_b0 + self.a_b * offset_m;
        y[WA] = self.v_a0 - self.a_a * offset_m;
        y[VOB] = self.v0_b - self.vgs_b;
        y[VOA] = if self.rod_acc {
            self.v0_a - self.vgs_a
        } else {
            0.0
        };
        y
    }

    pub(crate) fn static_pressures(&self) -> StaticState {
        StaticState {
            p_b_pa: self.p_ref_b,
            p_a_pa: self.p_ref_a,
        }
    }

    /// The state-only part of the right-hand side at `y`, with the partials
    /// (inlined at each call so the partials a caller does not read vanish).
    #[inline(always)]
    pub(crate) fn hyd(&self, y: &State) -> Hyd {
        let s = y[ZS] - y[ZU];
        let sd = y[VS] - y[VU];

        // Chambers.
        let vb_raw = self.v_b0 + self.a_b * s;
        let (vb, dvb) = if vb_raw > 1e-3 * self.v_b0 {
            (vb_raw, self.a_b)
        } else {
            (1e-3 * self.v_b0, 0.0)
        };
        let va_raw = self.v_a0 - self.a_a * s;
        let (va, dva) = if va_raw > 1e-3 * self.v_a0 {
            (va_raw, -self.a_a)
        } else {
            (1e-3 * self.v_a0, 0.0)
        };
        let (p_b, dpb_dw, dpb_ds) = chamber(
            y[WB],
            vb,
            dvb,
            self.p_ref_b,
            self.r_min_b,
            self.beta,
            self.p_min,
        );
        let (p_a, dpa_dw, dpa_ds) = chamber(
            y[WA],
            va,
            dva,
            self.p_ref_a,
            self.r_min_a,
            self.beta,
            self.p_min,
        );

        // Manifold B.
        let (p_gb, dpgb, vgb) = gas(y[VOB], self.v0_b, self.pgs_b, self.vgs_b, self.n_b);
        let (qb, dqb) = manifold(p_b - p_gb, self.g_ob, self.dptr_b, self.k_bo, self.dp_bo);
        let (q_ob, dqob_ddp, dqob_dvo_x) = bottoming(qb, dqb, y[VOB], self.band);

        // Manifold A.
        let (p_ga, dpga, vga, q_oa, dqoa_ddp, dqoa_dvo_x) = if self.rod_acc {
            let (p_ga, dpga, vga) = gas(y[VOA], self.v0_a, self.pgs_a, self.vgs_a, self.n_a);
            let (qa, dqa) = manifold(p_a - p_ga, self.g_oa, self.dptr_a, self.k_bo, self.dp_bo);
            let (q, dq, dx) = bottoming(qa, dqa, y[VOA], self.band);
            (p_ga, dpga, vga, q, dq, dx)
        } else {
            (f64::NAN, 0.0, f64::NAN, 0.0, 0.0, 0.0)
        };

        // Valve.
        let x_raw = y[X];
        let x = x_raw.clamp(-1.0, 1.0);
        let live_x = if x_raw.abs() <= 1.0 { 1.0 } else { 0.0 };
        let kv = self.k_v;
        let (mut q_vb, dqvb_dx, mut dqvb_dpb, mut q_va, dqva_dx, mut dqva_dpa);
        if x >= 0.0 {
            let (f1, d1) = phi(self.p_s - p_b, self.dptr_v);
            let (f2, d2) = phi(p_a - self.p_r, self.dptr_v);
            q_vb = kv * x * f1;
            dqvb_dx = kv * f1;
            dqvb_dpb = -kv * x * d1;
            q_va = -kv * x * f2;
            dqva_dx = -kv * f2;
            dqva_dpa = -kv * x * d2;
        } else {
            let (f1, d1) = phi(p_b - self.p_r, self.dptr_v);
            let (f2, d2) = phi(self.p_s - p_a, self.dptr_v);
            q_vb = kv * x * f1;
            dqvb_dx = kv * f1;
            dqvb_dpb = kv * x * d1;
            q_va = -kv * x * f2;
            dqva_dx = -kv * f2;
            dqva_dpa = kv * x * d2;
        }
        if self.g_leak > 0.0 {
            q_vb += self.g_leak * (self.p_s + self.p_r - 2.0 * p_b);
            dqvb_dpb -= 2.0 * self.g_leak;
            q_va += self.g_leak * (self.p_s + self.p_r - 2.0 * p_a);
            dqva_dpa -= 2.0 * self.g_leak;
        }

        // Strut force on the body.
        let (ff, dff) = friction(sd, self.f_v, self.f_c, self.v_eps);
        let (fs, dfs_ds, dfs_dsd) =
            end_stop(s, sd, self.s_min, self.s_max, self.k_stop, self.c_stop);
        let f_strut = self.a_b * p_b - self.a_a * p_a - ff + fs;

        Hyd {
            p_b,
            dpb_dw,
            dpb_ds,
            p_a,
            dpa_dw,
            dpa_ds,
            p_gb,
            dpgb,
            vgb,
            p_ga,
            dpga,
            vga,
            q_ob,
            dqob_ddp,
            dqob_dvo_x,
            q_oa,
            dqoa_ddp,
            dqoa_dvo_x,
            q_vb,
            dqvb_dx,
            dqvb_dpb,
            q_va,
            dqva_dx,
            dqva_dpa,
            live_x,
            f_strut,
            df_ds: self.a_b * dpb_ds - self.a_a * dpa_ds + dfs_ds,
            df_dsd: -dff + dfs_dsd,
        }
    }

    /// Right-hand side at state `y` (whose state part is `h`), time `tau`
    /// into the step.
    #[inline]
    pub(crate) fn rhs(&self, y: &State, h: &Hyd, tau: f64, inp: &StepInputs) -> Rhs {
        // Tyre.
        let z_r = inp.road0_m + inp.road_rate_m_s * tau;
        let delta = self.delta0 + z_r - y[ZU];
        let ft_raw = self.k_t * delta + self.c_t * (inp.road_rate_m_s - y[VU]);
        let contact = delta > 0.0 && ft_raw > 0.0;
        let f_tyre = if contact { ft_raw } else { 0.0 };

        let mut f = State::zeros();
        f[ZS] = y[VS];
        f[VS] = (h.f_strut - self.m_s * self.g - inp.load_n) / self.m_s;
        f[ZU] = y[VU];
        f[VU] = (-h.f_strut + f_tyre - self.m_u * self.g) / self.m_u;
        f[WB] = h.q_vb - h.q_ob;
        f[WA] = h.q_va - h.q_oa;
        f[VOB] = h.q_ob;
        f[VOA] = h.q_oa;
        f[X] = y[XD];
        f[XD] = self.omega2 * (inp.u - y[X]) - self.two_zeta_omega * y[XD];
        Rhs {
            f,
            fq: h.q_vb + h.q_va,
            ft_vu: if contact {
                self.k_t * inp.road_rate_m_s / self.m_u
            } else {
                0.0
            },
            contact,
            f_tyre,
            z_r,
        }
    }

    /// Jacobian of the right-hand side from the state part `h` (and whether
    /// the tyre is in contact), and the gradient of the valve flow.
    #[inline]
    pub(crate) fn jac_rows(&self, h: &Hyd, contact: bool) -> (JacRows, State) {
        let mut red = [[0.0; N]; 6];
        // ∂/∂(z_s, z_u) of a function of s = z_s − z_u: (d, −d).
        let (qob_s, qoa_s) = (h.dpb_ds * h.dqob_ddp, h.dpa_ds * h.dqoa_ddp);
        let (qvb_s, qva_s) = (h.dpb_ds * h.dqvb_dpb, h.dpa_ds * h.dqva_dpa);
        let (qob_w, qoa_w) = (h.dpb_dw * h.dqob_ddp, h.dpa_dw * h.dqoa_ddp);
        let (qvb_w, qva_w) = (h.dpb_dw * h.dqvb_dpb, h.dpa_dw * h.dqva_dpa);
        let qob_vo = -h.dqob_ddp * h.dpgb + h.dqob_dvo_x;
        let qoa_vo = -h.dqoa_ddp * h.dpga + h.dqoa_dvo_x;
        let (qvb_x, qva_x) = (h.dqvb_dx * h.live_x, h.dqva_dx * h.live_x);
        let (f_wb, f_wa) = (self.a_b * h.dpb_dw, -self.a_a * h.dpa_dw);

        // ż_s.
        let r = &mut red[0];
        r[ZS] = h.df_ds / self.m_s;
        r[ZU] = -h.df_ds / self.m_s;
        r[VS] = h.df_dsd / self.m_s;
        r[VU] = -h.df_dsd / self.m_s;
        r[WB] = f_wb / self.m_s;
        r[WA] = f_wa / self.m_s;
        // ż_u.
        let (kt, ct) = if contact {
            (self.k_t, self.c_t)
        } else {
            (0.0, 0.0)
        };
        let r = &mut red[1];
        r[ZS] = -h.df_ds / self.m_u;
        r[ZU] = (h.df_ds - kt) / self.m_u;
        r[VS] = -h.df_dsd / self.m_u;
        r[VU] = (h.df_dsd - ct) / self.m_u;
        r[WB] = -f_wb / self.m_u;
        r[WA] = -f_wa / self.m_u;
        // W_B.
        let r = &mut red[2];
        r[ZS] = qvb_s - qob_s;
        r[ZU] = -qvb_s - -qob_s;
        r[WB] = qvb_w - qob_w;
        r[VOB] = -qob_vo;
        r[X] = qvb_x;
        // W_A.
        let r = &mut red[3];
        r[ZS] = qva_s - qoa_s;
        r[ZU] = -qva_s - -qoa_s;
        r[WA] = qva_w - qoa_w;
        r[VOA] = -qoa_vo;
        r[X] = qva_x;
        // V_oB.
        let r = &mut red[4];
        r[ZS] = qob_s;
        r[ZU] = -qob_s;
        r[WB] = qob_w;
        r[VOB] = qob_vo;
        // V_oA.
        let r = &mut red[5];
        r[ZS] = qoa_s;
        r[ZU] = -qoa_s;
        r[WA] = qoa_w;
        r[VOA] = qoa_vo;

        let mut jq = State::zeros();
        jq[ZS] = qvb_s + qva_s;
        jq[ZU] = -qvb_s + -qva_s;
        jq[WB] = qvb_w;
        jq[WA] = qva_w;
        jq[X] = qvb_x + qva_x;
        (
            JacRows {
                red,
                xd_x: -self.omega2,
                xd_xd: -self.two_zeta_omega,
            },
            jq,
        )
    }

    /// Right-hand side at state `y`, time `tau` into the step; Jacobian if `JAC`.
    pub(crate) fn eval<const JAC: bool>(&self, y: &State, tau: f64, inp: &StepInputs) -> Eval {
        let h = self.hyd(y);
        let r = self.rhs(y, &h, tau, inp);
        let (jac, jq) = if JAC {
            let (rows, jq) = self.jac_rows(&h, r.contact);
            (rows.to_dense(), jq)
        } else {
            (Jac::zeros(), State::zeros())
        };
        Eval {
            f: r.f,
            fq: r.fq,
            jac,
            jq,
            p_b: h.p_b,
        }
    }

    /// Spool stop: clip `x` to ±1 and stop outward motion there.
    #[inline]
    pub(crate) fn project(y: &mut State) {
        if y[X] > 1.0 {
            y[X] = 1.0;
            y[XD] = y[XD].min(0.0);
        } else if y[X] < -1.0 {
            y[X] = -1.0;
            y[XD] = y[XD].max(0.0);
        }
    }

    /// Truth at state `y` (time `tau` into a step with inputs `inp`).
    pub(crate) fn truth(&self, y: &State, tau: f64, inp: &StepInputs) -> Truth {
        self.truth_with(y, &self.hyd(y), tau, inp)
    }

    /// Truth at state `y` whose state part `h` is already known.
    pub(crate) fn truth_with(&self, y: &State, h: &Hyd, tau: f64, inp: &StepInputs) -> Truth {
        let r = self.rhs(y, h, tau, inp);
        // Gas stiffness and orifice damping at the wheel: outputs only.
        let mut k_gas = self.n_b * h.p_gb * self.a_b * self.a_b / h.vgb;
        let mut c_or = self.a_b * self.a_b / h.dqob_ddp.max(1e-30);
        if self.rod_acc {
            k_gas += self.n_a * h.p_ga * self.a_a * self.a_a / h.vga;
            c_or += self.a_a * self.a_a / h.dqoa_ddp.max(1e-30);
        }
        Truth {
            z_r_m: r.z_r,
            z_s_m: y[ZS],
            z_u_m: y[ZU],
            stroke_m: y[ZS] - y[ZU],
            a_s_m_s2: r.f[VS],
            a_u_m_s2: r.f[VU],
            tyre_force_n: r.f_tyre,
            p_b_pa: h.p_b,
            p_a_pa: h.p_a,
            p_gb_pa: h.p_gb,
            p_ga_pa: h.p_ga,
            stiffness_n_m: k_gas,
            damping_n_s_m: c_or,
            spool_x: y[X].clamp(-1.0, 1.0),
            spool_u: inp.u,
        }
    }
}

/// States solved by the reduced dense system; the positions and the spool
/// are eliminated by hand (their rows of `J` are kinematic).
const RED: [usize; 6] = [VS, VU, WB, WA, VOB, VOA];

/// Scales for the diagonal rescaling of the reduced solve: one unit of each
/// state is a comparable physical amount (≈1 cm/s, ≈1e-9 m³ of chamber oil
/// ≈ 0.2 bar, ≈1 cm³ of accumulator oil ≈ 0.5 bar of gas). Powers of two
/// (2⁻⁷, 2⁻³⁰, 2⁻²⁰), so the rescaling itself is exact.
const RED_SCALE: [f64; 6] = [
    1.0 / (1u64 << 7) as f64,
    1.0 / (1u64 << 7) as f64,
    1.0 / (1u64 << 30) as f64,
    1.0 / (1u64 << 30) as f64,
    1.0 / (1u64 << 20) as f64,
    1.0 / (1u64 << 20) as f64,
];

/// ROS2 coefficient `γ = 1 + 1/√2`.
const GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;

/// LU factors of `I − c·J` exploiting its structure: `ż = v` rows and the
/// spool block (which nothing feeds back into) are eliminated exactly, leaving
/// a 6×6 system in `(ż_s, ż_u, W_B, W_A, V_oB, V_oA)`, factored with partial
/// pivoting after diagonal rescaling.
#[derive(Debug, Clone)]
pub(crate) struct IterMatrix {
    c: f64,
    lu: [[f64; 6]; 6],
    /// Reciprocals of the pivots.
    inv_diag: [f64; 6],
    piv: [usize; 6],
    den_xd: f64,
    ok: bool,
}

/// Step `K` of the LU with partial pivoting of a 6×6: choose the pivot of
/// column `K`, swap it into row `K`, eliminate below. False if the pivot is
/// zero or not finite.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // the textbook LU
fn lu_column<const K: usize>(
    lu: &mut [[f64; 6]; 6],
    piv: &mut [usize; 6],
    inv_diag: &mut [f64; 6],
) -> bool {
    let mut p = K;
    let mut best = lu[K][K].abs();
    for r in K + 1..6 {
        let v = lu[r][K].abs();
        if v > best {
            p = r;
            best = v;
        }
    }
    piv[K] = p;
    if p != K {
        let (top, bottom) = lu.split_at_mut(p);
        std::mem::swap(&mut top[K], &mut bottom[0]);
    }
    let d = lu[K][K];
    if d.abs() < 1e-300 || !d.is_finite() {
        return false;
    }
    let inv = 1.0 / d;
    inv_diag[K] = inv;
    let pivot_row = lu[K];
    for r in K + 1..6 {
        let f = lu[r][K] * inv;
        lu[r][K] = f;
        for col in K + 1..6 {
            lu[r][col] -= f * pivot_row[col];
        }
    }
    true
}

// Index loops read as the textbook LU; iterator chains would obscure it.
#[allow(clippy::needless_range_loop)]
impl IterMatrix {
    /// Factor `I − c·J` of a dense Jacobian with the plant's kinematic rows.
    #[cfg(test)]
    pub(crate) fn new(jac: &Jac, c: f64) -> Self {
        Self::factor(&JacRows::from_dense(jac), c)
    }

    /// Solve `(I − c·J)·k = r`. `jac` must be the matrix this was built from.
    #[cfg(test)]
    pub(crate) fn solve(&self, jac: &Jac, r: &State) -> State {
        self.solve_rows(&JacRows::from_dense(jac), r)
    }

    /// Factor `I − c·J`.
    #[inline]
    pub(crate) fn factor(jac: &JacRows, c: f64) -> Self {
        let mut lu = [[0.0; 6]; 6];
        let c2 = c * c;
        for a in 0..6 {
            let row = &jac.red[a];
            for (b, &j) in RED.iter().enumerate() {
                let mut m = -c * row[j];
                if j == VS {
                    m -= c2 * row[ZS];
                } else if j == VU {
                    m -= c2 * row[ZU];
                }
                if a == b {
                    m += 1.0;
                }
                // Exact: the scales are powers of two.
                lu[a][b] = m * (RED_SCALE[b] / RED_SCALE[a]);
            }
        }
        let mut piv = [0usize; 6];
        let mut inv_diag = [0.0; 6];
        // Column by column with constant bounds, so each step unrolls fully.
        let ok = lu_column::<0>(&mut lu, &mut piv, &mut inv_diag)
            && lu_column::<1>(&mut lu, &mut piv, &mut inv_diag)
            && lu_column::<2>(&mut lu, &mut piv, &mut inv_diag)
            && lu_column::<3>(&mut lu, &mut piv, &mut inv_diag)
            && lu_column::<4>(&mut lu, &mut piv, &mut inv_diag)
            && lu_column::<5>(&mut lu, &mut piv, &mut inv_diag);
        let den_xd = 1.0 - c * jac.xd_xd - c2 * jac.xd_x;
        Self {
            c,
            lu,
            inv_diag,
            piv,
            den_xd,
            ok: ok && den_xd != 0.0,
        }
    }

    /// Solve `(I − c·J)·k = r`. `jac` must be the matrix this was built from.
    #[inline]
    pub(crate) fn solve_rows(&self, jac: &JacRows, r: &State) -> State {
        let c = self.c;
        let mut k = State::zeros();
        if !self.ok {
            // Singular iteration matrix (not seen in practice): explicit stage.
            return *r;
        }
        k[XD] = (r[XD] + c * jac.xd_x * r[X]) / self.den_xd;
        k[X] = r[X] + c * k[XD];
        let mut b = [0.0; 6];
        for (a, &i) in RED.iter().enumerate() {
            let row = &jac.red[a];
            // Exact: the scales are powers of two.
            b[a] = (r[i]
                + c * (row[ZS] * r[ZS] + row[ZU] * r[ZU] + row[X] * k[X] + row[XD] * k[XD]))
                * (1.0 / RED_SCALE[a]);
        }
        // The factorisation swapped whole rows (multipliers included): apply
        // every interchange first, then substitute.
        for kk in 0..6 {
            b.swap(kk, self.piv[kk]);
        }
        for kk in 0..6 {
            for r2 in kk + 1..6 {
                b[r2] -= self.lu[r2][kk] * b[kk];
            }
        }
        for kk in (0..6).rev() {
            let mut v = b[kk];
            for col in kk + 1..6 {
                v -= self.lu[kk][col] * b[col];
            }
            b[kk] = v * self.inv_diag[kk];
        }
        for (a, &i) in RED.iter().enumerate() {
            k[i] = b[a] * RED_SCALE[a];
        }
        k[ZS] = r[ZS] + c * k[VS];
        k[ZU] = r[ZU] + c * k[VU];
        k
    }
}

/// One ROS2 sub-step of length `h` from `(y, q)` at `tau`: `r1` is the
/// right-hand side at `y`, `jac`/`jq` its Jacobian and valve-flow gradient
/// (ROS2 keeps order 2 with any Jacobian, a W-method), `m` the factored
/// `I − γh·J`. Returns the new state and integrated valve volume.
#[inline]
#[allow(clippy::too_many_arguments)] // the hot path: no bundling struct
fn ros2_step(
    dy: &Dynamics,
    m: &IterMatrix,
    jac: &JacRows,
    jq: &State,
    r1: &Rhs,
    y: &State,
    q: f64,
    tau: f64,
    h: f64,
    inp: &StepInputs,
) -> (State, f64) {
    let gh = GAMMA * h;
    let ft = gh * h * r1.ft_vu;
    let mut rhs1 = r1.f * h;
    rhs1[VU] += ft;
    let k1 = m.solve_rows(jac, &rhs1);
    let k1q = h * r1.fq + gh * jq.dot(&k1);
    let y2 = y + k1;
    let r2 = dy.rhs(&y2, &dy.hyd(&y2), tau + h, inp);
    let mut rhs2 = r2.f * h - k1 * 2.0;
    rhs2[VU] -= ft;
    let k2 = m.solve_rows(jac, &rhs2);
    let k2q = h * r2.fq - 2.0 * k1q + gh * jq.dot(&k2);
    let mut y_new = y + k1 * 1.5 + k2 * 0.5;
    Dynamics::project(&mut y_new);
    (y_new, q + 1.5 * k1q + 0.5 * k2q)
}

/// The hydropneumatic quarter car (model.md), the plant the bench runs.
#[derive(Debug, Clone)]
pub struct HydroCar {
    dy: Dynamics,
    y: State,
    /// State part of the right-hand side at `y` (kept in step with `y`):
    /// `truth()` reads it, the next step's first stage reuses it.
    hyd: Hyd,
    q_valve_m3: f64,
    t_s: f64,
    last: StepInputs,
    last_dt_s: f64,
    max_substep_s: f64,
}

impl HydroCar {
    /// At static equilibrium on a flat road with the valve neutral, the body
    /// `body_offset_m` above ride height (chamber B holds `A_B·offset` of extra
    /// oil). Errors if the parameters are invalid or the offset is not strictly
    /// between the stops.
    pub fn new(params: &PlantParams, body_offset_m: f64) -> Result<Self, ParamError> {
        let dy = Dynamics::new(params)?;
        params.check_offset(body_offset_m)?;
        let y = dy.static_state(body_offset_m);
        let max_substep_s = dy.max_substep_s;
        Ok(Self {
            hyd: dy.hyd(&y),
            dy,
            y,
            q_valve_m3: 0.0,
            t_s: 0.0,
            last: StepInputs::default(),
            last_dt_s: 0.0,
            max_substep_s,
        })
    }

    /// Override the largest sub-step, s (for convergence studies).
    pub fn set_max_substep_s(&mut self, h_s: f64) {
        self.max_substep_s = h_s;
    }

    /// Oil held by both chambers and both accumulators, m³ (as volumes at each
    /// chamber's static pressure; see the module doc).
    pub fn oil_volume_m3(&self) -> f64 {
        self.y[WB] + self.y[WA] + self.y[VOB] + self.y[VOA]
    }

    /// Oil the valve has delivered into the strut since the start, m³.
    pub fn valve_volume_m3(&self) -> f64 {
        self.q_valve_m3
    }

    /// Set body and wheel velocities, m/s (to start a free response).
    pub fn set_velocities(&mut self, v_s_m_s: f64, v_u_m_s: f64) {
        self.y[VS] = v_s_m_s;
        self.y[VU] = v_u_m_s;
        self.hyd = self.dy.hyd(&self.y);
    }
}

impl Plant for HydroCar {
    fn step(&mut self, dt_s: f64, inputs: &Inputs) {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        let inp = StepInputs::new(inputs);
        let n = (dt_s / self.max_substep_s - 1e-9).ceil().max(1.0) as usize;
        let h = dt_s / n as f64;
        let c = GAMMA * h;
        let (mut y, mut q, mut hy) = (self.y, self.q_valve_m3, self.hyd);
        for k in 0..n {
            let tau = k as f64 * h;
            // A fresh Jacobian every sub-step: freezing it over a 1 ms call
            // was measured to cost p_B accuracy (blow-off and lift-off switch
            // within a call) for a ~10 % gain.
            let r1 = self.dy.rhs(&y, &hy, tau, &inp);
            let (jac, jq) = self.dy.jac_rows(&hy, r1.contact);
            let m = IterMatrix::factor(&jac, c);
            (y, q) = ros2_step(&self.dy, &m, &jac, &jq, &r1, &y, q, tau, h, &inp);
            hy = self.dy.hyd(&y);
        }
        self.y = y;
        self.hyd = hy;
        self.q_valve_m3 = q;
        self.t_s += dt_s;
        self.last = inp;
        self.last_dt_s = dt_s;
    }

    fn time_s(&self) -> f64 {
        self.t_s
    }

    fn truth(&self) -> Truth {
        self.dy
            .truth_with(&self.y, &self.hyd, self.last_dt_s, &self.last)
    }

    fn static_state(&self) -> Option<StaticState> {
        Some(self.dy.static_pressures())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let p = PlantParams::default();
        let dy = Dynamics::new(&p).unwrap();
        let mut y = dy.static_state(0.01);
        // A state off equilibrium: moving, pressures off static, spool open,
        // blow-off open in B, tyre in contact.
        y[VS] = 0.3;
        y[VU] = -0.5;
        y[ZU] = 0.004;
        y[WB] *= 1.0 + 15e5 / 1.2e9;
        y[WA] *= 1.0 - 3e5 / 1.2e9;
        y[X] = 0.4;
        y[XD] = 20.0;
        for u in [0.6, -0.6] {
            let mut y = y;
            y[X] = u * 0.7;
            let inp = StepInputs {
                u,
                road0_m: 0.01,
                road_rate_m_s: 0.2,
                load_n: 100.0,
            };
            let e = dy.eval::<true>(&y, 0.0, &inp);
            for j in 0..N {
                let h = [1e-3, 1e-2, 1e-3, 1e-2, 1e-9, 1e-9, 1e-6, 1e-6, 1e-2, 1.0][j] * 1e-3;
                let mut yp = y;
                yp[j] += h;
                let mut ym = y;
                ym[j] -= h;
                let fp = dy.eval::<false>(&yp, 0.0, &inp);
                let fm = dy.eval::<false>(&ym, 0.0, &inp);
                for i in 0..N {
                    let num = (fp.f[i] - fm.f[i]) / (2.0 * h);
                    let ana = e.jac[(i, j)];
                    let tol = 1e-5 * (num.abs().max(ana.abs())) + 1e-9 * e.f[i].abs() / h + 1e-14;
                    assert!(
                        (num - ana).abs() <= tol,
                        "J[{i},{j}] analytic {ana} vs fd {num} (u={u})"
                    );
                }
                let num_q = (fp.fq - fm.fq) / (2.0 * h);
                assert!((num_q - e.jq[j]).abs() <= 1e-5 * num_q.abs().max(e.jq[j].abs()) + 1e-14);
            }
        }
    }

    #[test]
    fn structured_solve_matches_dense_lu() {
        let p = PlantParams::default();
        let dy = Dynamics::new(&p).unwrap();
        let mut y = dy.static_state(0.02);
        y[VS] = 0.8;
        y[WB] *= 1.0 + 40e5 / 1.2e9;
        y[X] = -0.5;
        let inp = StepInputs {
            u: -0.5,
            ..Default::default()
        };
        let e = dy.eval::<true>(&y, 0.0, &inp);
        for c in [1e-5, 2.5e-4 * GAMMA, 1e-2] {
            let mut r = State::zeros();
            for i in 0..N {
                r[i] = e.f[i] * 1e-3 * (1.0 + i as f64);
            }
            let k = IterMatrix::new(&e.jac, c).solve(&e.jac, &r);
            let dense = (Jac::identity() - e.jac * c).lu().solve(&r).unwrap();
            for i in 0..N {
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

    #[test]
    fn structured_solve_pivots_correctly() {
        // A dense pseudo-random Jacobian with the plant's kinematic rows, so
        // partial pivoting has to swap rows.
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut jac = Jac::zeros();
        for &i in &RED {
            for j in 0..N {
                jac[(i, j)] = 3.0 * rnd();
            }
        }
        jac[(ZS, VS)] = 1.0;
        jac[(ZU, VU)] = 1.0;
        jac[(X, XD)] = 1.0;
        jac[(XD, X)] = -4.0;
        jac[(XD, XD)] = -1.0;
        let r = State::from_fn(|_, _| rnd());
        for c in [0.3, 1.0, 2.0] {
            let k = IterMatrix::new(&jac, c).solve(&jac, &r);
            let dense = (Jac::identity() - jac * c).lu().solve(&r).unwrap();
            assert!(
                (k - dense).amax() < 1e-9 * dense.amax(),
                "c {c}: {k} vs {dense}"
            );
        }
    }

    #[test]
    fn static_state_is_an_equilibrium() {
        let p = PlantParams::default();
        let dy = Dynamics::new(&p).unwrap();
        for off in [0.0, 0.01, -0.02] {
            let y = dy.static_state(off);
            let e = dy.eval::<false>(&y, 0.0, &StepInputs::default());
            assert!(
                e.f[VS].abs() < 1e-9 && e.f[VU].abs() < 1e-9,
                "{off}: {:?}",
                e.f
            );
            assert!(e.f[WB].abs() < 1e-18 && e.f[VOB].abs() < 1e-18);
            assert!((e.p_b - p.static_pressures_pa().0).abs() < 1e-6);
        }
    }
}
