//! One hydropneumatic strut, the unit every corner of every vehicle is built
//! from: double-acting cylinder, the two chambers' oil contents, the damping
//! manifolds (regularised bleed orifice + blow-off each way) to a diaphragm
//! accumulator on each chamber (or on B only with `rod_accumulator = false`),
//! the 4/3 servo valve between an ideal pump and the reservoir, the
//! second-order spool with its stop at ±1, seal friction and end stops.
//!
//! The strut sees the vehicle only through its stroke `s` and stroke rate
//! `ṡ` (extension +) and returns the force it puts on the body (up +, the
//! static part included), the rates of its own states and the partial
//! derivatives the implicit integrator of [`super::hydro`] builds its
//! Jacobian from. It knows nothing of masses, tyres or body geometry: those
//! are composed around it ([`super::chassis`]). Chamber law, oil bookkeeping
//! and cavitation: see the module doc of [`super::hydro`].
//!
//! A strut's states live in its corner's state row ([`CornerState`]), next to
//! its wheel's: `W_B, W_A, V_oB, V_oA, x, ẋ` and the integrated valve flow.
//! Pure scalar arithmetic: no clock, no I/O, no allocation.
use super::elements::{end_stop, friction, friction_value, manifold_with, phi4};
use super::params::{ParamError, PlantParams};

/// Number of states of one corner: wheel position and velocity, the strut's
/// six states, the integrated valve flow.
pub(crate) const NC: usize = 9;
/// The state of one corner (wheel + strut), in the order of the indices below.
pub(crate) type CornerState = [f64; NC];

/// Wheel position `z_u`, m (from its static equilibrium, up +).
pub(crate) const ZU: usize = 0;
/// Wheel velocity, m/s.
pub(crate) const VU: usize = 1;
/// Chamber B oil content, m³ at its static pressure.
pub(crate) const WB: usize = 2;
/// Chamber A oil content, m³ at its static pressure.
pub(crate) const WA: usize = 3;
/// Oil in accumulator B, m³.
pub(crate) const VOB: usize = 4;
/// Oil in accumulator A, m³.
pub(crate) const VOA: usize = 5;
/// Spool position, normalised.
pub(crate) const X: usize = 6;
/// Spool velocity, 1/s.
pub(crate) const XD: usize = 7;
/// Oil the valve delivered into the strut since the start, m³ (bookkeeping).
pub(crate) const QV: usize = 8;

/// The strut's state-dependent part of an evaluation: chamber and gas
/// pressures, manifold and valve flows, the force, and the partials the
/// Jacobian is built from. It holds every transcendental function of an
/// evaluation (two `ln` for the chambers, an `ln` + `exp` per gas spring,
/// the `sqrt`s of the four `φ`, one `exp` for the friction `tanh`).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct StrutEval {
    pub p_b: f64,
    pub dpb_dw: f64,
    pub dpb_ds: f64,
    pub p_a: f64,
    pub dpa_dw: f64,
    pub dpa_ds: f64,
    pub p_gb: f64,
    pub dpgb: f64,
    pub vgb: f64,
    pub p_ga: f64,
    pub dpga: f64,
    pub vga: f64,
    pub q_ob: f64,
    pub dqob_ddp: f64,
    pub dqob_dvo_x: f64,
    pub q_oa: f64,
    pub dqoa_ddp: f64,
    pub dqoa_dvo_x: f64,
    pub q_vb: f64,
    pub dqvb_dx: f64,
    pub dqvb_dpb: f64,
    pub q_va: f64,
    pub dqva_dx: f64,
    pub dqva_dpa: f64,
    pub live_x: f64,
    /// Strut force on the body, N, up + (static part included).
    pub f_strut: f64,
    /// `∂F/∂s`, N/m.
    pub df_ds: f64,
    /// `∂F/∂ṡ`, N·s/m.
    pub df_dsd: f64,
}

/// Partial derivatives of the strut's hydraulic rows (`Ẇ_B, Ẇ_A, V̇_oB,
/// V̇_oA`, in that order) and of its valve flow, from one [`StrutEval`].
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct StrutJac {
    /// `∂/∂s` of each hydraulic row.
    pub ds: [f64; 4],
    /// `∂/∂(W_B, W_A, V_oB, V_oA)` of each hydraulic row.
    pub dh: [[f64; 4]; 4],
    /// `∂/∂x` of each hydraulic row.
    pub dx: [f64; 4],
    /// `∂F/∂W_B`, `∂F/∂W_A`.
    pub f_wb: f64,
    pub f_wa: f64,
    /// Valve flow `Q_vB + Q_vA`: `∂/∂s`, `∂/∂W_B`, `∂/∂W_A`, `∂/∂x`.
    pub q_s: f64,
    pub q_wb: f64,
    pub q_wa: f64,
    pub q_x: f64,
}

/// Derived constants of one strut.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Strut {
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
    pub(crate) omega2: f64,
    pub(crate) two_zeta_omega: f64,
    g_leak: f64,
    f_v: f64,
    f_c: f64,
    v_eps: f64,
    band: f64,
}

/// Chamber pressure from content and volume: `(p, ∂p/∂W, ∂p/∂s)` (the
/// partials 0 unless `P`).
#[inline(always)]
fn chamber<const P: bool>(
    w: f64,
    v: f64,
    dv_ds: f64,
    p_ref: f64,
    r_min: f64,
    beta: f64,
    p_min: f64,
) -> (f64, f64, f64) {
    if w > r_min * v {
        let p = p_ref + beta * ln_ratio(w, v);
        if P {
            (p, beta / w, -beta * dv_ds / v)
        } else {
            (p, 0.0, 0.0)
        }
    } else {
        (p_min, 0.0, 0.0)
    }
}

/// `ln(w/v)` for positive `w`, `v`: by the series of `2·atanh(u)`,
/// `u = (w − v)/(w + v)`, when `w/v` is within 1/64 of 1 (a chamber within
/// ≈190 bar of its static pressure: nearly always), libm's `ln(w/v)`
/// otherwise. One division (`w − v` is exact there), where `ln(r)` of the
/// rounded ratio `r = w/v` takes two and loses the low digits of `r − 1`.
/// The series is truncated where its next term is below 1e-22 of the
/// result, so it agrees with `ln` to round-off (see the test).
#[inline(always)]
pub(crate) fn ln_ratio(w: f64, v: f64) -> f64 {
    let d = w - v;
    if d.abs() < v * (1.0 / 64.0) {
        let u = d / (w + v);
        let u2 = u * u;
        let poly = 1.0
            + u2 * (1.0 / 3.0
                + u2 * (1.0 / 5.0 + u2 * (1.0 / 7.0 + u2 * (1.0 / 9.0 + u2 * (1.0 / 11.0)))));
        2.0 * u * poly
    } else {
        (w / v).ln()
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

/// Gas pressure, `∂p_g/∂V_o` (0 unless `P`) and gas volume for oil content `v_o`.
#[inline(always)]
fn gas<const P: bool>(v_o: f64, v0: f64, pgs: f64, vgs: f64, n: f64) -> (f64, f64, f64) {
    let vg_min = 1e-3 * vgs;
    let raw = v0 - v_o;
    let (vg, live) = if raw > vg_min {
        (raw, 1.0)
    } else {
        (vg_min, 0.0)
    };
    // (V_gs/V_g)^n as exp(n·ln(V_gs/V_g)): two cheap libm calls instead of
    // powf; one division for the ratio and the stiffness.
    let inv_vg = 1.0 / vg;
    let p = pgs * (n * (vgs * inv_vg).ln()).exp();
    (p, if P { live * n * p * inv_vg } else { 0.0 }, vg)
}

impl Strut {
    /// The strut of `p` carrying `static_force_n` (N, on the body, up +) at
    /// mid-stroke with the nominal oil fill: `p_A` as chosen, `p_B` from the
    /// force balance, both accumulators at that pressure. `key` names the
    /// load in an error (the corner it belongs to). The rest of `p` must
    /// have been validated.
    pub(crate) fn new(p: &PlantParams, static_force_n: f64, key: &str) -> Result<Self, ParamError> {
        let (p_bs, p_as) = p.static_pressures_for_pa(static_force_n);
        p.check_static_pressures(
            &format!("{key} (static load {static_force_n:.1} N)"),
            p_bs,
            p_as,
        )?;
        let beta = p.oil.bulk_modulus_pa;
        let k_or = (2.0 / p.oil.density_kg_m3).sqrt();
        let ab = &p.accumulator_b;
        let aa = &p.accumulator_a;
        let v = &p.valve;
        Ok(Self {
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
        })
    }

    /// Static chamber pressures `(p_B, p_A)`, Pa.
    pub(crate) fn static_pressures_pa(&self) -> (f64, f64) {
        (self.p_ref_b, self.p_ref_a)
    }

    /// Write the strut's static state into `c` for a stroke `offset_m` above
    /// mid-stroke: the nominal pressures, chamber B holding `A_B·offset` more
    /// oil (chamber A `A_A·offset` less), accumulators at their static fill,
    /// spool centred and at rest, no valve flow yet.
    pub(crate) fn static_state(&self, offset_m: f64, c: &mut CornerState) {
        c[WB] = self.v_b0 + self.a_b * offset_m;
        c[WA] = self.v_a0 - self.a_a * offset_m;
        c[VOB] = self.v0_b - self.vgs_b;
        c[VOA] = if self.rod_acc {
            self.v0_a - self.vgs_a
        } else {
            0.0
        };
        c[X] = 0.0;
        c[XD] = 0.0;
        c[QV] = 0.0;
    }

    /// The state part of the strut at stroke `s`, rate `sd` and corner state
    /// `c` (inlined at each call so the partials a caller does not read vanish).
    #[inline(always)]
    pub(crate) fn eval(&self, s: f64, sd: f64, c: &CornerState) -> StrutEval {
        self.eval_impl::<true>(s, sd, c)
    }

    /// As [`Self::eval`] without the partial derivatives (they are 0): what a
    /// right-hand side alone needs (ROS2's second stage, the reference).
    #[inline(always)]
    pub(crate) fn eval_values(&self, s: f64, sd: f64, c: &CornerState) -> StrutEval {
        self.eval_impl::<false>(s, sd, c)
    }

    #[inline(always)]
    fn eval_impl<const P: bool>(&self, s: f64, sd: f64, c: &CornerState) -> StrutEval {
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
        let (p_b, dpb_dw, dpb_ds) = chamber::<P>(
            c[WB],
            vb,
            dvb,
            self.p_ref_b,
            self.r_min_b,
            self.beta,
            self.p_min,
        );
        let (p_a, dpa_dw, dpa_ds) = chamber::<P>(
            c[WA],
            va,
            dva,
            self.p_ref_a,
            self.r_min_a,
            self.beta,
            self.p_min,
        );

        // Gas springs.
        let (p_gb, dpgb, vgb) = gas::<P>(c[VOB], self.v0_b, self.pgs_b, self.vgs_b, self.n_b);
        let (p_ga, dpga, vga) = if self.rod_acc {
            gas::<P>(c[VOA], self.v0_a, self.pgs_a, self.vgs_a, self.n_a)
        } else {
            (f64::NAN, 0.0, f64::NAN)
        };

        // The four turbulent laws at once: manifolds B and A, the two valve
        // lands the spool's side opens.
        let x_raw = c[X];
        let x = x_raw.clamp(-1.0, 1.0);
        let live_x = if x_raw.abs() <= 1.0 { 1.0 } else { 0.0 };
        let dp_a = if self.rod_acc { p_a - p_ga } else { 0.0 };
        let (dv1, dv2) = if x >= 0.0 {
            (self.p_s - p_b, p_a - self.p_r)
        } else {
            (p_b - self.p_r, self.p_s - p_a)
        };
        let (ph, dph) = phi4::<P>(
            [p_b - p_gb, dp_a, dv1, dv2],
            [self.dptr_b, self.dptr_a, self.dptr_v, self.dptr_v],
        );

        // Manifold B.
        let (qb, dqb) = manifold_with(p_b - p_gb, ph[0], dph[0], self.g_ob, self.k_bo, self.dp_bo);
        let (q_ob, dqob_ddp, dqob_dvo_x) = bottoming(qb, dqb, c[VOB], self.band);

        // Manifold A.
        let (q_oa, dqoa_ddp, dqoa_dvo_x) = if self.rod_acc {
            let (qa, dqa) = manifold_with(dp_a, ph[1], dph[1], self.g_oa, self.k_bo, self.dp_bo);
            bottoming(qa, dqa, c[VOA], self.band)
        } else {
            (0.0, 0.0, 0.0)
        };

        // Valve.
        let kv = self.k_v;
        let (f1, d1, f2, d2) = (ph[2], dph[2], ph[3], dph[3]);
        let (mut q_vb, dqvb_dx, mut dqvb_dpb, mut q_va, dqva_dx, mut dqva_dpa);
        q_vb = kv * x * f1;
        dqvb_dx = kv * f1;
        q_va = -kv * x * f2;
        dqva_dx = -kv * f2;
        if x >= 0.0 {
            dqvb_dpb = -kv * x * d1;
            dqva_dpa = -kv * x * d2;
        } else {
            dqvb_dpb = kv * x * d1;
            dqva_dpa = kv * x * d2;
        }
        if self.g_leak > 0.0 {
            q_vb += self.g_leak * (self.p_s + self.p_r - 2.0 * p_b);
            dqvb_dpb -= 2.0 * self.g_leak;
            q_va += self.g_leak * (self.p_s + self.p_r - 2.0 * p_a);
            dqva_dpa -= 2.0 * self.g_leak;
        }

        // Strut force on the body.
        let (ff, dff) = if P {
            friction(sd, self.f_v, self.f_c, self.v_eps)
        } else {
            (friction_value(sd, self.f_v, self.f_c, self.v_eps), 0.0)
        };
        let (fs, dfs_ds, dfs_dsd) =
            end_stop(s, sd, self.s_min, self.s_max, self.k_stop, self.c_stop);
        let f_strut = self.a_b * p_b - self.a_a * p_a - ff + fs;

        StrutEval {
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

    /// Rates of the strut's states (`W_B … ẋ`, the valve flow) into `f` for
    /// spool command `u` (already clamped); the wheel entries are left alone.
    #[inline]
    pub(crate) fn rates(&self, h: &StrutEval, c: &CornerState, u: f64, f: &mut CornerState) {
        f[WB] = h.q_vb - h.q_ob;
        f[WA] = h.q_va - h.q_oa;
        f[VOB] = h.q_ob;
        f[VOA] = h.q_oa;
        f[X] = c[XD];
        f[XD] = self.omega2 * (u - c[X]) - self.two_zeta_omega * c[XD];
        f[QV] = h.q_vb + h.q_va;
    }

    /// Partials of the hydraulic rows and the valve flow at `h`.
    #[inline]
    pub(crate) fn jac(&self, h: &StrutEval) -> StrutJac {
        let (qob_s, qoa_s) = (h.dpb_ds * h.dqob_ddp, h.dpa_ds * h.dqoa_ddp);
        let (qvb_s, qva_s) = (h.dpb_ds * h.dqvb_dpb, h.dpa_ds * h.dqva_dpa);
        let (qob_w, qoa_w) = (h.dpb_dw * h.dqob_ddp, h.dpa_dw * h.dqoa_ddp);
        let (qvb_w, qva_w) = (h.dpb_dw * h.dqvb_dpb, h.dpa_dw * h.dqva_dpa);
        let qob_vo = -h.dqob_ddp * h.dpgb + h.dqob_dvo_x;
        let qoa_vo = -h.dqoa_ddp * h.dpga + h.dqoa_dvo_x;
        let (qvb_x, qva_x) = (h.dqvb_dx * h.live_x, h.dqva_dx * h.live_x);
        StrutJac {
            ds: [qvb_s - qob_s, qva_s - qoa_s, qob_s, qoa_s],
            dh: [
                [qvb_w - qob_w, 0.0, -qob_vo, 0.0],
                [0.0, qva_w - qoa_w, 0.0, -qoa_vo],
                [qob_w, 0.0, qob_vo, 0.0],
                [0.0, qoa_w, 0.0, qoa_vo],
            ],
            dx: [qvb_x, qva_x, 0.0, 0.0],
            f_wb: self.a_b * h.dpb_dw,
            f_wa: -self.a_a * h.dpa_dw,
            q_s: qvb_s + qva_s,
            q_wb: qvb_w,
            q_wa: qva_w,
            q_x: qvb_x + qva_x,
        }
    }

    /// Spool stop: clip `x` to ±1 and stop outward motion there.
    #[inline]
    pub(crate) fn project(c: &mut CornerState) {
        if c[X] > 1.0 {
            c[X] = 1.0;
            c[XD] = c[XD].min(0.0);
        } else if c[X] < -1.0 {
            c[X] = -1.0;
            c[XD] = c[XD].max(0.0);
        }
    }

    /// Gas stiffness and orifice damping at the wheel, `(N/m, N·s/m)`:
    /// outputs only.
    pub(crate) fn stiffness_damping(&self, h: &StrutEval) -> (f64, f64) {
        let mut k_gas = self.n_b * h.p_gb * self.a_b * self.a_b / h.vgb;
        let mut c_or = self.a_b * self.a_b / h.dqob_ddp.max(1e-30);
        if self.rod_acc {
            k_gas += self.n_a * h.p_ga * self.a_a * self.a_a / h.vga;
            c_or += self.a_a * self.a_a / h.dqoa_ddp.max(1e-30);
        }
        (k_gas, c_or)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_ratio_is_ln_to_round_off() {
        let v = 1.7e-4;
        let mut worst = 0.0f64;
        let mut r = 1.0 - 1.0 / 60.0;
        while r < 1.0 + 1.0 / 60.0 {
            let w = v * r;
            let (a, b) = (ln_ratio(w, v), (w / v).ln());
            if (w - v).abs() < v / 64.0 {
                // The series, against ln of the exact ratio (`w − v` is
                // exact): a few ulps; and within an ulp of `r` of ln of the
                // rounded ratio `r = w/v`.
                let exact = ((w - v) / v).ln_1p();
                if exact != 0.0 {
                    worst = worst.max(((a - exact) / exact).abs());
                }
                assert!((a - b).abs() <= 4e-16, "{r}: {a} vs {b}");
            } else {
                assert_eq!(a, b, "{r}");
            }
            r += 1.37e-6;
        }
        // A few ulps.
        assert!(worst < 1e-15, "relative error {worst:e}");
        assert_eq!(ln_ratio(v, v), 0.0);
        for r in [0.5, 0.98, 1.02, 3.0] {
            assert_eq!(ln_ratio(v * r, v), f64::ln(v * r / v));
        }
    }
}
