//! Hydraulic elements as pure scalar laws with their derivatives: the
//! regularised turbulent orifice with blow-off, the valve land law `φ`, seal
//! friction. No state, no units beyond SI, no allocation; the derivatives feed
//! the analytic Jacobian of the implicit integrator.

/// Regularised turbulent law `Δp / (Δp² + Δp_tr²)^(1/4)` and its derivative.
///
/// Linear near 0 (slope `1/sqrt(Δp_tr)`), `sign(Δp)·sqrt|Δp|` for `|Δp| ≫ Δp_tr`.
#[inline]
pub fn phi(dp_pa: f64, dp_tr_pa: f64) -> (f64, f64) {
    let w = dp_pa * dp_pa + dp_tr_pa * dp_tr_pa;
    let r = 1.0 / w.sqrt().sqrt(); // w^(-1/4)
    let value = dp_pa * r;
    let r2 = r * r; // 1/w = r⁴: no second division
    let slope = r * (0.5 * dp_pa * dp_pa + dp_tr_pa * dp_tr_pa) * (r2 * r2);
    (value, slope)
}

/// Four [`phi`]s at once, `(values, slopes)`: the same arithmetic in loops
/// over four lanes, which the compiler turns into packed square roots and
/// divisions (a strut evaluates its two manifolds and two valve lands so).
#[inline(always)]
/// The slopes only if `P` (0 otherwise).
pub fn phi4<const P: bool>(dp_pa: [f64; 4], dp_tr_pa: [f64; 4]) -> ([f64; 4], [f64; 4]) {
    let mut value = [0.0; 4];
    let mut slope = [0.0; 4];
    for k in 0..4 {
        let (dp, tr) = (dp_pa[k], dp_tr_pa[k]);
        let w = dp * dp + tr * tr;
        let r = 1.0 / w.sqrt().sqrt();
        value[k] = dp * r;
        if P {
            let r2 = r * r;
            slope[k] = r * (0.5 * dp * dp + tr * tr) * (r2 * r2);
        }
    }
    (value, slope)
}

/// Damping manifold flow, m³/s, positive from chamber to accumulator, and
/// `dQ/dΔp`: bleed orifice of gain `g = C_d·A_0·sqrt(2/ρ)` in parallel with a
/// blow-off valve each way (`k_bo` above `dp_bo`).
#[inline]
pub fn manifold(dp_pa: f64, g: f64, dp_tr_pa: f64, k_bo: f64, dp_bo_pa: f64) -> (f64, f64) {
    let (ph, dph) = phi(dp_pa, dp_tr_pa);
    manifold_with(dp_pa, ph, dph, g, k_bo, dp_bo_pa)
}

/// [`manifold`] from `φ(Δp)` and its slope already computed.
#[inline(always)]
pub fn manifold_with(
    dp_pa: f64,
    ph: f64,
    dph: f64,
    g: f64,
    k_bo: f64,
    dp_bo_pa: f64,
) -> (f64, f64) {
    let over = dp_pa.abs() - dp_bo_pa;
    if over > 0.0 {
        (g * ph + dp_pa.signum() * k_bo * over, g * dph + k_bo)
    } else {
        (g * ph, g * dph)
    }
}

/// Seal friction `f_v·v + F_c·tanh(v/v_eps)`, N, and its slope, N·s/m.
#[inline]
pub fn friction(v_m_s: f64, f_v: f64, f_c: f64, v_eps: f64) -> (f64, f64) {
    let th = tanh(v_m_s / v_eps);
    (f_v * v_m_s + f_c * th, f_v + f_c * (1.0 - th * th) / v_eps)
}

/// The value of [`friction`] alone.
#[inline(always)]
pub fn friction_value(v_m_s: f64, f_v: f64, f_c: f64, v_eps: f64) -> f64 {
    f_v * v_m_s + f_c * tanh(v_m_s / v_eps)
}

/// `tanh` from one `exp`, `sign(x)·(1 − e^{−2|x|})/(1 + e^{−2|x|})`: several
/// times cheaper than libm's `tanh`, within 4e-16 (a few ulps) of it in absolute terms
/// (relative accuracy is lost only where `|tanh x| < 1e-8`, immaterial for
/// a friction force).
#[inline]
pub fn tanh(x: f64) -> f64 {
    // Beyond |x| = 19, e^{−2|x|} < 2^−54 and (1 − e)/(1 + e) rounds to 1
    // exactly: the `exp` is skipped, the result bit for bit the same.
    if x.abs() >= 19.0 {
        return 1.0f64.copysign(x);
    }
    let e = (-2.0 * x.abs()).exp();
    ((1.0 - e) / (1.0 + e)).copysign(x)
}

/// End-stop force, N (on the body, up +), and its partials `(∂/∂s, ∂/∂ṡ)`.
#[inline]
pub fn end_stop(s_m: f64, sd_m_s: f64, s_min: f64, s_max: f64, k: f64, c: f64) -> (f64, f64, f64) {
    if s_m > s_max {
        (-k * (s_m - s_max) - c * sd_m_s, -k, -c)
    } else if s_m < s_min {
        (k * (s_min - s_m) - c * sd_m_s, -k, -c)
    } else {
        (0.0, 0.0, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd(f: impl Fn(f64) -> f64, x: f64, h: f64) -> f64 {
        (f(x + h) - f(x - h)) / (2.0 * h)
    }

    #[test]
    fn phi_is_sqrt_law_far_from_zero_and_linear_near_it() {
        let (v, _) = phi(100e5, 1e5);
        assert!((v / 100e5f64.sqrt() - 1.0).abs() < 1e-4, "{v}");
        let (v0, s0) = phi(1.0, 1e5);
        assert!((s0 - 1.0 / 1e5f64.sqrt()).abs() < 1e-9 && (v0 - s0).abs() < 1e-9);
        for dp in [-3e6, -2e5, -1.0, 0.0, 5e4, 7e6] {
            let num = fd(|x| phi(x, 1e6).0, dp, 10.0);
            assert!(
                (phi(dp, 1e6).1 - num).abs() < 1e-6 * num.abs() + 1e-12,
                "{dp}"
            );
        }
    }

    #[test]
    fn phi4_is_four_phis() {
        let dp = [-3e6, 1.0, 5e4, 7e6];
        let tr = [1e6, 1e5, 1e5, 1e6];
        let (v, s) = phi4::<true>(dp, tr);
        assert_eq!(phi4::<false>(dp, tr), (v, [0.0; 4]));
        for k in 0..4 {
            assert_eq!((v[k], s[k]), phi(dp[k], tr[k]), "{k}");
        }
    }

    #[test]
    fn manifold_blow_off_adds_flow_beyond_cracking() {
        let g = 0.7 * 6.76e-6 * (2.0f64 / 870.0).sqrt();
        let (q_below, _) = manifold(9e5, g, 10e5, 8.3e-10, 10e5);
        let (q_above, dq) = manifold(20e5, g, 10e5, 8.3e-10, 10e5);
        let (q_orifice_only, _) = manifold(20e5, g, 10e5, 0.0, 10e5);
        assert!((q_above - q_orifice_only - 8.3e-10 * 10e5).abs() < 1e-15);
        assert!(q_below > 0.0 && dq > 8.3e-10);
        let (q_neg, _) = manifold(-20e5, g, 10e5, 8.3e-10, 10e5);
        assert!((q_neg + q_above).abs() < 1e-18, "odd function");
    }

    #[test]
    fn tanh_matches_libm() {
        let mut x = -40.0;
        while x <= 40.0 {
            let (a, b) = (tanh(x), f64::tanh(x));
            assert!((a - b).abs() <= 4e-16 && a.abs() <= 1.0, "{x}: {a} vs {b}");
            x += 0.001_37;
        }
        for x in [0.0, 1e-300, -1e-12, 3e-7, 19.0, 1e3, f64::INFINITY] {
            assert!((tanh(x) - x.tanh()).abs() <= 4e-16, "{x}");
        }
        assert!(tanh(f64::NAN).is_nan());
        // The shortcut beyond |x| = 19 is the formula's own result, bit for bit.
        for x in [19.0, 19.000_001, 20.0, 37.5, 400.0, 800.0] {
            let e = (-2.0f64 * x).exp();
            assert_eq!(((1.0 - e) / (1.0 + e)).to_bits(), tanh(x).to_bits(), "{x}");
            assert_eq!((-tanh(x)).to_bits(), tanh(-x).to_bits(), "{x}");
        }
    }

    #[test]
    fn friction_slope_matches_finite_difference() {
        for v in [-0.2, -0.004, 0.0, 0.001, 0.3] {
            let num = fd(|x| friction(x, 100.0, 40.0, 5e-3).0, v, 1e-7);
            assert!((friction(v, 100.0, 40.0, 5e-3).1 - num).abs() < 1e-4 * num.abs());
        }
    }
}
