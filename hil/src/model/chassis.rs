//! The mechanics composed around the struts: a rigid body with `B` degrees of
//! freedom (heave for the quarter car; heave, roll, pitch for the full car),
//! `C` wheels with point-contact tyres that can lift off, anti-roll bars
//! between the two corners of an axle, and the external loads on the body.
//!
//! Corner `i` is attached to the body at a point whose vertical displacement
//! is `G_i·q` (`G_i = [1]` for the quarter car, `[1, y_i, −x_i]` for the full
//! car: small angles, ISO 8855 axes); its stroke is `s_i = G_i·q − z_ui`. A
//! vertical force `F` on the body at that point is the generalised force
//! `G_iᵀ·F`. The body's equations are `M·q̈ = Σ G_iᵀ·(F_i + F_bar,i) + Q_ext`
//! with `M` diagonal; each wheel's `m_u·z̈_u = −F_i − F_bar,i + F_t − m_u·g −
//! ΔF_geo`. Which strut produces `F_i` (hydropneumatic or passive) is not
//! this module's business. Pure arithmetic: no clock, no I/O, no allocation.

// Index loops over corners and body freedoms read as the equations.
#![allow(clippy::needless_range_loop)]

/// One wheel and its tyre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Wheel {
    /// Unsprung mass, kg.
    pub m_u: f64,
    /// Tyre stiffness, N/m, and damping, N·s/m.
    pub k_t: f64,
    pub c_t: f64,
    /// Static tyre deflection, m (the corner's static load plus `m_u·g` over `k_t`).
    pub delta0: f64,
}

/// An anti-roll bar between corners `left` and `right`: `F_bar,L =
/// −k·(s_L − s_R)`, `F_bar,R = +k·(s_L − s_R)` (on the body, up +).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Bar {
    pub left: usize,
    pub right: usize,
    /// Rate at the wheel, N/m.
    pub k_n_m: f64,
}

/// Inputs of one corner over one step call, sanitised.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct CornerIn {
    /// Spool command clamped to [-1, 1] (a non-finite command is 0).
    pub u: f64,
    /// Road height at the start of the step, m.
    pub road0_m: f64,
    /// Road rate over the step, m/s.
    pub road_rate_m_s: f64,
    /// Load the links carry straight to this tyre (manoeuvre load through the
    /// roll and pitch centres), N, down + on the wheel.
    pub geo_load_n: f64,
}

/// Replace a non-finite input by 0.
#[inline]
pub(crate) fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        0.0
    }
}

impl CornerIn {
    pub(crate) fn new(spool_cmd: f64, road_m: f64, road_rate_m_s: f64, geo_load_n: f64) -> Self {
        Self {
            u: finite_or_zero(spool_cmd).clamp(-1.0, 1.0),
            road0_m: finite_or_zero(road_m),
            road_rate_m_s: finite_or_zero(road_rate_m_s),
            geo_load_n: finite_or_zero(geo_load_n),
        }
    }
}

/// Inputs of a vehicle over one step call: per corner, and the external
/// generalised force on the body (gravity, payload, manoeuvre moments).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct VehicleIn<const B: usize, const C: usize> {
    pub corner: [CornerIn; C],
    /// `Q_ext`: N for heave, N·m for roll and pitch.
    pub ext: [f64; B],
}

/// Tyre force on a wheel and whether it touches the road.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct TyreOut {
    pub f_n: f64,
    pub contact: bool,
    /// Road height at this instant, m.
    pub z_r_m: f64,
}

/// Body, wheels, tyres and bars of a vehicle with `B` body degrees of
/// freedom and `C` corners.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Chassis<const B: usize, const C: usize> {
    /// Diagonal of the body's mass matrix: kg for heave, kg·m² for rotations.
    pub mass: [f64; B],
    /// `G_i` of each corner.
    pub geo: [[f64; B]; C],
    pub wheels: [Wheel; C],
    /// Anti-roll bars; only the first `n_bars` are fitted.
    pub bars: [Bar; 2],
    pub n_bars: usize,
    /// Gravity, m/s².
    pub g: f64,
}

impl<const B: usize, const C: usize> Chassis<B, C> {
    /// `G_i·v`.
    #[inline(always)]
    pub(crate) fn at(&self, i: usize, v: &[f64; B]) -> f64 {
        let g = &self.geo[i];
        let mut acc = g[0] * v[0];
        for j in 1..B {
            acc += g[j] * v[j];
        }
        acc
    }

    /// Tyre force of corner `i` with the wheel at `(z_u, v_u)`, `tau` into a
    /// step with inputs `inp`.
    #[inline(always)]
    pub(crate) fn tyre(&self, i: usize, z_u: f64, v_u: f64, tau: f64, inp: &CornerIn) -> TyreOut {
        let w = &self.wheels[i];
        let z_r = inp.road0_m + inp.road_rate_m_s * tau;
        let delta = w.delta0 + z_r - z_u;
        let ft_raw = w.k_t * delta + w.c_t * (inp.road_rate_m_s - v_u);
        let contact = delta > 0.0 && ft_raw > 0.0;
        TyreOut {
            f_n: if contact { ft_raw } else { 0.0 },
            contact,
            z_r_m: z_r,
        }
    }

    /// Bar forces on the body at each corner (up +), from the strokes.
    #[inline(always)]
    pub(crate) fn bar_forces(&self, s: &[f64; C]) -> [f64; C] {
        let mut f = [0.0; C];
        for b in &self.bars[..self.n_bars] {
            let d = b.k_n_m * (s[b.left] - s[b.right]);
            f[b.left] -= d;
            f[b.right] += d;
        }
        f
    }

    /// Body accelerations from the total vertical force on the body at each
    /// corner (strut + bar), N: `q̈ = M⁻¹·(Σ G_iᵀ·F_i + Q_ext)`.
    #[inline(always)]
    pub(crate) fn body_accel(&self, f_body: &[f64; C], ext: &[f64; B]) -> [f64; B] {
        let mut gen = [0.0; B];
        for (i, g) in self.geo.iter().enumerate() {
            for j in 0..B {
                gen[j] += g[j] * f_body[i];
            }
        }
        std::array::from_fn(|j| (gen[j] + ext[j]) / self.mass[j])
    }

    /// Wheel acceleration of corner `i` from the force on the body at that
    /// corner (strut + bar) and the tyre force.
    #[inline(always)]
    pub(crate) fn wheel_accel(&self, i: usize, f_body: f64, f_tyre: f64, inp: &CornerIn) -> f64 {
        let w = &self.wheels[i];
        (-f_body + f_tyre - w.m_u * self.g - inp.geo_load_n) / w.m_u
    }
}
