//! Roll and pitch feed-forward from the vehicle's a_y and a_x: the load
//! transfer is known before the body moves, so the valves can deliver the
//! oil before the stroke sees it. Pure, allocation-free, time passed in.
//!
//! # The vehicle-dynamics input
//! A [`VehicleSample`] (a_x, a_y, yaw rate, speed and its receive time) comes
//! from the vehicle's bus at its own rate (e.g. 100 Hz). [`FeedForward`]
//! judges each new sample: finite, `|a_y| ≤ a_y_max`, `|a_x| ≤ a_x_max`,
//! `0 ≤ speed ≤ speed_max`, consistent (`|a_y − r·v| ≤ tol_abs + tol_rel·|a_y|`
//! above `consistency_min_speed`: a lateral acceleration the yaw rate and
//! speed do not explain is a sensor fault), and a rate of change (jerk) below
//! `jerk_max`. A sample older than `timeout_s` is lost. Lost or implausible:
//! the feed-forward weight `w` ramps to 0 over `ramp_s` (no bump: the rate
//! term stops, the stroke offset fades), levelling goes on, and the report
//! says why ([`FfStatus`]). After `resume_samples` good samples in a row it
//! ramps back in.
//!
//! # The feed-forward law, derived from the strut
//! Holding the body level while the load moves means every strut's force
//! must follow its share of the load transfer, `ΔF_i(a_y, a_x)` (from the
//! body's mass, centre-of-gravity, roll- and pitch-centre heights and the
//! modal transform: heave and warp forces unchanged, roll moment
//! `−M_s·a_y·(h − h_rc)`, pitch moment `+M_s·a_x·(h − h_pc)`; see
//! [`LoadTransfer`]). A strut holding its stroke changes its force only by
//! oil: chamber B's pressure rises by `K_B·ΔV_B`, with the gas stiffness
//! `K_B = n·p/V_g(p)` (polytropic from the static state, `V_g(p) =
//! V_gs·(p_s/p)^(1/n)`, `V_gs = p_0·V_0/p_s` for the isothermal precharge
//! `p_0` of a sphere of volume `V_0`), chamber A's falls by `K_A·ΔV_A` as oil
//! leaves it, so `dF/dt = A_B·K_B·Q_B + A_A·K_A·Q_A`. The valve delivers
//! `Q = K_v·u·√Δp` per land (`K_v = Q_n/√Δp_n`), Δp the land's drop
//! (raising: `P_s − p_B` into B, `p_A − P_r` out of A; lowering:
//! `p_B − P_r` out of B, `P_s − p_A` into A). Hence the spool for a wanted
//! force rate is
//!
//! ```text
//! u_ff,i = (dΔF_i/dt) / G_i,   G_i = K_v·(A_B·K_B·√Δp_B + A_A·K_A·√Δp_A)   [N/s per unit spool]
//! ```
//!
//! evaluated at the corner's measured pressures ([`StrutModel::force_rate_per_spool`]).
//! At the design note's static point `G ≈ 7.6 kN/s` raising and `8.2 kN/s`
//! lowering: a 0.4 g step steer in 0.15 s asks about 4.6 kN/s per corner,
//! `u ≈ 0.6`. The rate `d a/dt` is the sample-to-sample difference of
//! `a_y`, `a_x` (held between samples, 0 once they stop) through a
//! first-order low-pass (`rate_filter_s`). A filter keeps the integral of the
//! rate, so the oil delivered over a manoeuvre is the whole load transfer's;
//! what it shapes is *when*. The shaping is physics, not smoothing: oil into
//! chamber B reaches the gas through the damping orifice, so the chamber
//! pressure, and the strut force, is `p_g + Q/g_o` (`g_o = dQ/dΔp` of the
//! bleed orifice's linear regime, `C_d·A_0·√(2/ρ)/√Δp_tr`): with the stroke
//! held, `F(s) = A_B·(K_B/s + 1/g_o)·Q(s)`, and the flow that makes a wanted
//! force is the rate law above through a lag of `τ_o = 1/(K_B·g_o)`, the
//! damper's `c/k` (≈ 0.096 s with the design note's orifice and sphere:
//! `K_B ≈ 4.6e10 Pa/m³`, `g_o ≈ 2.3e-10 m³/(s·Pa)`). Without it the
//! orifice's instant share overshoots the force (a fast filter, 10 ms, left
//! 19 % of the passive step-steer roll). On the plant the best lag is about
//! half of `τ_o` (0.04–0.06 s: 3.5 % step-steer roll, 3.9 % braking pitch;
//! 0.1 s: 15 % and 10 %, with the first, faster levelling gains), since the stroke is not held exactly (the roll
//! loop's P share and the spool's lag act as well): the default is 0.05 s,
//! tuned in `hil/tests/fullcar_control.rs`. Whatever the law misses is a
//! stroke error the levelling loops remove.
//!
//! The tyres deflect under the same load transfer, which a level suspension
//! does not remove: [`LoadTransfer::tyre_strokes_m`] gives the stroke each
//! corner must take (`ΔF_tyre,i/k_t`, loaded side extended) for the body to
//! stay level with the ground; the controller adds it, weighted by `w`, to
//! the levelling setpoints.
//!
//! Must not: read clocks, allocate, know about frames.
use serde::{Deserialize, Serialize};

/// Vehicle dynamics as the vehicle's bus reports them (ISO 8855).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VehicleDynamics {
    /// Longitudinal acceleration, m/s², + forward (braking < 0).
    pub a_x_m_s2: f64,
    /// Lateral acceleration, m/s², + to the left (a left turn).
    pub a_y_m_s2: f64,
    /// Yaw rate, rad/s, + to the left.
    pub yaw_rate_rad_s: f64,
    /// Speed over ground, m/s, ≥ 0.
    pub speed_m_s: f64,
}

/// The latest vehicle-dynamics sample and when it was received.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VehicleSample {
    /// Receive time on the controller's clock, s. A sample with the same
    /// time as the previous one is the same sample.
    pub rx_s: f64,
    /// When the sender sampled it, s, on the controller's clock: the core
    /// counts the frame's alive-counter steps times its cycle time from the
    /// first frame of an unbroken run. Rates and jerk are judged over sample
    /// times, so the transport's jitter does not enter them (a frame held up
    /// 0.2 ms in a 10 ms cycle would otherwise move `d a/dt` by 2 %).
    pub sample_s: f64,
    /// The values.
    pub dynamics: VehicleDynamics,
    /// Every value's valid bit was set.
    pub valid: bool,
}

/// Timeout, plausibility and filtering of the feed-forward.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeedForwardParams {
    /// Off (`false`): levelling only, the weight stays 0.
    pub enabled: bool,
    /// Age beyond which the vehicle-dynamics sample is lost, s.
    pub timeout_s: f64,
    /// Largest plausible |a_y|, m/s².
    pub a_y_max_m_s2: f64,
    /// Largest plausible |a_x|, m/s².
    pub a_x_max_m_s2: f64,
    /// Largest plausible speed, m/s.
    pub speed_max_m_s: f64,
    /// Consistency `|a_y − r·v| ≤ tol_abs + tol_rel·|a_y|`: absolute part, m/s².
    pub consistency_tol_m_s2: f64,
    /// Consistency: relative part, fraction of |a_y|.
    pub consistency_tol_rel: f64,
    /// Below this speed the consistency is not checked (r·v is meaningless), m/s.
    pub consistency_min_speed_m_s: f64,
    /// Largest plausible rate of change of a_y or a_x between samples, m/s³.
    pub jerk_max_m_s3: f64,
    /// Time the weight takes from 1 to 0 (and back), s.
    pub ramp_s: f64,
    /// Good samples in a row before the feed-forward ramps back in.
    pub resume_samples: u32,
    /// Time constant of the low-pass on d a/dt, s.
    pub rate_filter_s: f64,
}

impl Default for FeedForwardParams {
    fn default() -> Self {
        Self {
            enabled: true,
            timeout_s: 0.030,
            a_y_max_m_s2: 12.0,
            a_x_max_m_s2: 12.0,
            speed_max_m_s: 90.0,
            consistency_tol_m_s2: 2.0,
            consistency_tol_rel: 0.3,
            consistency_min_speed_m_s: 5.0,
            jerk_max_m_s3: 100.0,
            ramp_s: 0.5,
            resume_samples: 3,
            rate_filter_s: 0.05,
        }
    }
}

/// Why the feed-forward is not (fully) on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FfStatus {
    /// On and trusted.
    Active,
    /// Switched off in the configuration.
    Disabled,
    /// No sample yet.
    NoData,
    /// The last sample is older than the timeout.
    Lost,
    /// A sample failed a plausibility check.
    Implausible(Implausibility),
    /// Good samples again, counting up to `resume_samples`.
    Resuming,
}

/// Which plausibility check a sample failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Implausibility {
    /// A value is not finite, or the sender marked it invalid.
    NotFinite,
    /// |a_y|, |a_x| or the speed beyond its limit.
    Range,
    /// a_y not explained by yaw rate × speed.
    Inconsistent,
    /// a_y or a_x changing faster than `jerk_max`.
    Jerk,
}

impl FfStatus {
    /// Whether this is a fault the status should report (lost or implausible).
    pub fn is_fault(self) -> bool {
        matches!(self, Self::Lost | Self::Implausible(_))
    }
}

/// What the feed-forward gives the controller at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FfOutput {
    /// Weight of the feed-forward, [0, 1].
    pub weight: f64,
    /// a_y, a_x of the last good sample, m/s² (0 before any).
    pub a_y_m_s2: f64,
    /// See `a_y_m_s2`.
    pub a_x_m_s2: f64,
    /// Filtered d a_y/dt, m/s³.
    pub a_y_rate_m_s3: f64,
    /// Filtered d a_x/dt, m/s³.
    pub a_x_rate_m_s3: f64,
    /// State of the input.
    pub status: FfStatus,
}

/// The vehicle-dynamics input: timeout, plausibility, weight ramp, rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeedForward {
    p: FeedForwardParams,
    /// Last sample seen (good or not), by receive time.
    last_rx_s: Option<f64>,
    /// Last good sample: sample time and values.
    good: Option<(f64, VehicleDynamics)>,
    raw_rate: [f64; 2],
    rate: [f64; 2],
    weight: f64,
    good_in_row: u32,
    status: FfStatus,
}

impl FeedForward {
    /// No sample yet, weight 0.
    pub fn new(p: FeedForwardParams) -> Self {
        Self {
            p,
            last_rx_s: None,
            good: None,
            raw_rate: [0.0; 2],
            rate: [0.0; 2],
            weight: 0.0,
            good_in_row: 0,
            status: if p.enabled {
                FfStatus::NoData
            } else {
                FfStatus::Disabled
            },
        }
    }

    /// New parameters from the next step; the state stays.
    pub fn set_params(&mut self, p: FeedForwardParams) {
        self.p = p;
    }

    /// The parameters in use.
    pub fn params(&self) -> &FeedForwardParams {
        &self.p
    }

    fn judge(&self, s: &VehicleSample) -> Result<(), Implausibility> {
        let d = &s.dynamics;
        let p = &self.p;
        if ![
            d.a_x_m_s2,
            d.a_y_m_s2,
            d.yaw_rate_rad_s,
            d.speed_m_s,
            s.rx_s,
            s.sample_s,
        ]
        .iter()
        .all(|v| v.is_finite())
        {
            return Err(Implausibility::NotFinite);
        }
        if d.a_y_m_s2.abs() > p.a_y_max_m_s2
            || d.a_x_m_s2.abs() > p.a_x_max_m_s2
            || !(0.0..=p.speed_max_m_s).contains(&d.speed_m_s)
        {
            return Err(Implausibility::Range);
        }
        if d.speed_m_s >= p.consistency_min_speed_m_s {
            let miss = (d.a_y_m_s2 - d.yaw_rate_rad_s * d.speed_m_s).abs();
            if miss > p.consistency_tol_m_s2 + p.consistency_tol_rel * d.a_y_m_s2.abs() {
                return Err(Implausibility::Inconsistent);
            }
        }
        if let Some((t, g)) = self.good {
            let dt = s.sample_s - t;
            if dt > 0.0 {
                let jerk = (d.a_y_m_s2 - g.a_y_m_s2)
                    .abs()
                    .max((d.a_x_m_s2 - g.a_x_m_s2).abs())
                    / dt;
                if jerk > p.jerk_max_m_s3 {
                    return Err(Implausibility::Jerk);
                }
            }
        }
        Ok(())
    }

    /// One control instant at `now_s`, `dt_s` after the previous, with the
    /// latest sample (if any has ever been received).
    pub fn step(&mut self, now_s: f64, dt_s: f64, sample: Option<&VehicleSample>) -> FfOutput {
        let fresh_sample = sample.filter(|s| self.last_rx_s != Some(s.rx_s));
        if let Some(s) = fresh_sample {
            self.last_rx_s = Some(s.rx_s);
            match self.judge(s) {
                Ok(()) => {
                    let d = s.dynamics;
                    self.raw_rate = match self.good {
                        // Rates only between consecutive good samples.
                        Some((t, g)) if self.good_in_row > 0 && s.sample_s > t => [
                            (d.a_y_m_s2 - g.a_y_m_s2) / (s.sample_s - t),
                            (d.a_x_m_s2 - g.a_x_m_s2) / (s.sample_s - t),
                        ],
                        _ => [0.0; 2],
                    };
                    self.good = Some((s.sample_s, d));
                    self.good_in_row = self.good_in_row.saturating_add(1);
                    self.status = if self.good_in_row >= self.p.resume_samples {
                        FfStatus::Active
                    } else {
                        FfStatus::Resuming
                    };
                }
                Err(why) => {
                    self.good_in_row = 0;
                    self.raw_rate = [0.0; 2];
                    self.status = FfStatus::Implausible(why);
                }
            }
        }
        let lost = self.last_rx_s.is_none_or(|t| now_s - t > self.p.timeout_s);
        if lost {
            self.raw_rate = [0.0; 2];
            self.good_in_row = 0;
            if self.last_rx_s.is_some() {
                self.status = FfStatus::Lost;
            }
        }
        if !self.p.enabled {
            self.status = FfStatus::Disabled;
        }
        let on = self.status == FfStatus::Active;
        let dt = dt_s.max(0.0);
        let ramp = if self.p.ramp_s > 0.0 {
            dt / self.p.ramp_s
        } else {
            1.0
        };
        self.weight = if on {
            (self.weight + ramp).min(1.0)
        } else {
            (self.weight - ramp).max(0.0)
        };
        let alpha = dt / (self.p.rate_filter_s + dt).max(1e-12);
        for k in 0..2 {
            self.rate[k] += alpha * (self.raw_rate[k] - self.rate[k]);
        }
        let g = self.good.map(|(_, d)| d).unwrap_or_default();
        FfOutput {
            weight: self.weight,
            a_y_m_s2: g.a_y_m_s2,
            a_x_m_s2: g.a_x_m_s2,
            a_y_rate_m_s3: if on { self.rate[0] } else { 0.0 },
            a_x_rate_m_s3: if on { self.rate[1] } else { 0.0 },
            status: self.status,
        }
    }
}

/// The strut as the controller knows it (the plant's `[cylinder]`,
/// `[accumulator_*]`, `[valve]` values), for forces from pressures and the
/// force rate per unit spool. All SI, pressures absolute.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StrutModel {
    /// Full-bore area, chamber B, m².
    pub area_b_m2: f64,
    /// Rod annulus, chamber A, m².
    pub area_a_m2: f64,
    /// Accumulator B: total volume, m³, precharge, Pa.
    pub acc_b_volume_m3: f64,
    /// See `acc_b_volume_m3`.
    pub acc_b_precharge_pa: f64,
    /// Accumulator A: total volume, m³, precharge, Pa.
    pub acc_a_volume_m3: f64,
    /// See `acc_a_volume_m3`.
    pub acc_a_precharge_pa: f64,
    /// Polytropic exponent of both accumulators.
    pub polytropic_n: f64,
    /// Static chamber A pressure, Pa (chamber B's follows from the load).
    pub p_a_static_pa: f64,
    /// Pump pressure, Pa.
    pub supply_pa: f64,
    /// Reservoir pressure, Pa.
    pub reservoir_pa: f64,
    /// Valve: nominal flow per land at full spool, m³/s, at `dp_nominal_pa`.
    pub q_nominal_m3_s: f64,
    /// See `q_nominal_m3_s`.
    pub dp_nominal_pa: f64,
}

impl Default for StrutModel {
    /// The design note's strut (model.md).
    fn default() -> Self {
        Self {
            area_b_m2: 5.0e-4,
            area_a_m2: 3.0e-4,
            acc_b_volume_m3: 0.40e-3,
            acc_b_precharge_pa: 35e5,
            acc_a_volume_m3: 0.20e-3,
            acc_a_precharge_pa: 10e5,
            polytropic_n: 1.4,
            p_a_static_pa: 15e5,
            supply_pa: 150e5,
            reservoir_pa: 1e5,
            q_nominal_m3_s: 2e-4,
            dp_nominal_pa: 35e5,
        }
    }
}

impl StrutModel {
    /// Strut force on the body from the chamber pressures, N (friction and
    /// stops not included): `p_B·A_B − p_A·A_A`.
    pub fn force_n(&self, p_b_pa: f64, p_a_pa: f64) -> f64 {
        p_b_pa * self.area_b_m2 - p_a_pa * self.area_a_m2
    }

    /// Static chamber B pressure for a static strut load, Pa.
    pub fn p_b_static_pa(&self, load_n: f64) -> f64 {
        (load_n + self.area_a_m2 * self.p_a_static_pa) / self.area_b_m2
    }

    /// Gas stiffness `dp/dV_oil` of an accumulator at pressure `p`, Pa/m³,
    /// polytropic from its static pressure `p_s`.
    fn gas_stiffness(&self, p_pa: f64, p_s_pa: f64, v0_m3: f64, p0_pa: f64) -> f64 {
        let n = self.polytropic_n;
        let p = p_pa.max(p0_pa);
        let v_gs = p0_pa * v0_m3 / p_s_pa;
        let v_g = v_gs * (p_s_pa / p).powf(1.0 / n);
        n * p / v_g
    }

    /// Force rate per unit spool, N/s, at the chamber pressures `p_b`, `p_a`
    /// of a strut with static load `load_n`; `raising` picks the lands
    /// (spool > 0) or the other (< 0). See the module doc.
    pub fn force_rate_per_spool(
        &self,
        p_b_pa: f64,
        p_a_pa: f64,
        load_n: f64,
        raising: bool,
    ) -> f64 {
        let k_v = self.q_nominal_m3_s / self.dp_nominal_pa.sqrt();
        let k_b = self.gas_stiffness(
            p_b_pa,
            self.p_b_static_pa(load_n),
            self.acc_b_volume_m3,
            self.acc_b_precharge_pa,
        );
        let k_a = self.gas_stiffness(
            p_a_pa,
            self.p_a_static_pa,
            self.acc_a_volume_m3,
            self.acc_a_precharge_pa,
        );
        let (dp_b, dp_a) = if raising {
            (self.supply_pa - p_b_pa, p_a_pa - self.reservoir_pa)
        } else {
            (p_b_pa - self.reservoir_pa, self.supply_pa - p_a_pa)
        };
        k_v * (self.area_b_m2 * k_b * dp_b.max(0.0).sqrt()
            + self.area_a_m2 * k_a * dp_a.max(0.0).sqrt())
    }
}

/// The body's mass and heights, and the tyre rate: what the load transfer
/// follows from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyParams {
    /// Sprung mass, kg.
    pub m_s_kg: f64,
    /// Centre-of-gravity height, m.
    pub h_cg_m: f64,
    /// Roll-centre height, m.
    pub h_rc_m: f64,
    /// Pitch-centre height, m.
    pub h_pc_m: f64,
    /// Vertical tyre rate, N/m.
    pub k_tyre_n_m: f64,
    /// Front anti-roll bar rate at the wheel, N/m.
    pub k_bar_front_n_m: f64,
    /// Rear anti-roll bar rate at the wheel, N/m.
    pub k_bar_rear_n_m: f64,
    /// Gravity, m/s².
    pub g_m_s2: f64,
}

impl Default for BodyParams {
    /// The design note's car.
    fn default() -> Self {
        Self {
            m_s_kg: 1200.0,
            h_cg_m: 0.55,
            h_rc_m: 0.10,
            h_pc_m: 0.0,
            k_tyre_n_m: 190_000.0,
            k_bar_front_n_m: 15_000.0,
            k_bar_rear_n_m: 8_000.0,
            g_m_s2: 9.81,
        }
    }
}

/// Strut and tyre load transfer per unit a_y and a_x, per corner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadTransfer {
    /// Strut force change per m/s² of a_y and of a_x, N/(m/s²).
    strut_per_a: [[f64; 2]; 4],
    /// Tyre load change per m/s² of a_y and of a_x (struts and links), N/(m/s²).
    tyre_per_a: [[f64; 2]; 4],
    k_tyre_n_m: f64,
    static_n: [f64; 4],
}

impl LoadTransfer {
    /// From the body and the modal transform. Strut shares: heave and warp
    /// forces unchanged, the roll moment `M_s·a_y·(h − h_rc)` and pitch moment
    /// `−M_s·a_x·(h − h_pc)` balanced (`G⁻ᵀ`), less the roll moment the
    /// anti-roll bars carry once the strokes follow the tyres. Links:
    /// `M_s·a_y·h_rc·w_axle/t` on each wheel of an axle (outer +),
    /// `M_s·a_x·h_pc/(a+b)` split over an axle's two wheels (front + in
    /// braking). The tyre load is strut + bar + link share, the strokes are
    /// that over `k_t`, and the bars' forces follow the strokes: a linear
    /// fixed point, solved once by iteration (each round shrinks the bar
    /// share by `2·k_bar/k_t`).
    pub fn new(body: &BodyParams, t: &super::modal::ModalTransform) -> Self {
        let g = t.geometry();
        let l = g.wheelbase_m();
        let lat_f = body.m_s_kg * body.h_rc_m * (g.b_m / l) / g.track_front_m;
        let lat_r = body.m_s_kg * body.h_rc_m * (g.a_m / l) / g.track_rear_m;
        let lon = -0.5 * body.m_s_kg * body.h_pc_m / l;
        let geo_y = [-lat_f, lat_f, -lat_r, lat_r];
        let geo_x = [lon, lon, -lon, -lon];
        let bars = |s: &[f64; 4]| {
            let (df, dr) = (s[0] - s[1], s[2] - s[3]);
            [
                -body.k_bar_front_n_m * df,
                body.k_bar_front_n_m * df,
                -body.k_bar_rear_n_m * dr,
                body.k_bar_rear_n_m * dr,
            ]
        };
        // Per unit a_y, then per unit a_x: (strut, tyre) forces.
        let solve = |a_y: f64, a_x: f64, geo: &[f64; 4]| {
            let mut s_m = [0.0; 4];
            let mut strut = [0.0; 4];
            let mut tyre = [0.0; 4];
            for _ in 0..40 {
                let bar = bars(&s_m);
                let bar_roll: f64 = (0..4).map(|i| g.corner_xy_m(i).1 * bar[i]).sum();
                strut = t.modes_to_forces(&super::modal::ModalForces {
                    heave_n: 0.0,
                    roll_n_m: -body.m_s_kg * a_y * (body.h_cg_m - body.h_rc_m) - bar_roll,
                    pitch_n_m: body.m_s_kg * a_x * (body.h_cg_m - body.h_pc_m),
                    warp_n: 0.0,
                });
                tyre = std::array::from_fn(|i| strut[i] + bar[i] + geo[i]);
                s_m = std::array::from_fn(|i| tyre[i] / body.k_tyre_n_m);
            }
            (strut, tyre)
        };
        let (sy, ty) = solve(1.0, 0.0, &geo_y);
        let (sx, tx) = solve(0.0, 1.0, &geo_x);
        let w = body.m_s_kg * body.g_m_s2;
        let front = 0.5 * w * g.b_m / l;
        let rear = 0.5 * w * g.a_m / l;
        Self {
            strut_per_a: std::array::from_fn(|i| [sy[i], sx[i]]),
            tyre_per_a: std::array::from_fn(|i| [ty[i], tx[i]]),
            k_tyre_n_m: body.k_tyre_n_m,
            static_n: [front, front, rear, rear],
        }
    }

    /// Static strut load of each corner, N (lever rule, equal left and right).
    pub fn static_loads_n(&self) -> [f64; 4] {
        self.static_n
    }

    /// Strut force change of each corner for a_y, a_x (or their rates), N
    /// (or N/s).
    pub fn strut_n(&self, a_y: f64, a_x: f64) -> [f64; 4] {
        std::array::from_fn(|i| self.strut_per_a[i][0] * a_y + self.strut_per_a[i][1] * a_x)
    }

    /// The stroke each corner must take so that the body stays level with
    /// the ground while its tyres deflect under the load transfer, m
    /// (loaded corners extend).
    pub fn tyre_strokes_m(&self, a_y: f64, a_x: f64) -> [f64; 4] {
        std::array::from_fn(|i| {
            (self.tyre_per_a[i][0] * a_y + self.tyre_per_a[i][1] * a_x) / self.k_tyre_n_m
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::modal::{CarGeometry, ModalTransform};
    use super::*;

    fn sample(t: f64, a_y: f64, a_x: f64) -> VehicleSample {
        let v = 22.0;
        VehicleSample {
            rx_s: t,
            sample_s: t,
            dynamics: VehicleDynamics {
                a_x_m_s2: a_x,
                a_y_m_s2: a_y,
                yaw_rate_rad_s: a_y / v,
                speed_m_s: v,
            },
            valid: true,
        }
    }

    /// 100 Hz samples of `a_y(t)` for `n` ms from `t0`, 1 kHz steps.
    fn drive(ff: &mut FeedForward, t0: f64, n: usize, a_y: impl Fn(f64) -> f64) -> FfOutput {
        let mut s = sample(t0, a_y(t0), 0.0);
        let mut out = None;
        for k in 0..n {
            let t = t0 + k as f64 * 1e-3;
            if k % 10 == 0 {
                s = sample(t, a_y(t), 0.0);
            }
            out = Some(ff.step(t + 2e-4, 1e-3, Some(&s)));
        }
        out.unwrap()
    }

    #[test]
    fn the_rate_integrates_to_the_change_and_the_weight_ramps_in() {
        let mut ff = FeedForward::new(FeedForwardParams::default());
        assert_eq!(ff.step(0.0, 1e-3, None).status, FfStatus::NoData);
        // Ramp a_y 0 → 4 m/s² over 1 s, then hold: ∫ rate ≈ 4.
        let mut integral = 0.0;
        let mut s = sample(0.0, 0.0, 0.0);
        let mut out = None;
        for k in 0..2000 {
            let t = k as f64 * 1e-3;
            if k % 10 == 0 {
                s = sample(t, 4.0 * t.min(1.0), 0.0);
            }
            let o = ff.step(t + 2e-4, 1e-3, Some(&s));
            integral += o.a_y_rate_m_s3 * 1e-3;
            out = Some(o);
        }
        let o = out.unwrap();
        assert_eq!(o.status, FfStatus::Active);
        assert_eq!(o.weight, 1.0);
        assert!((integral - 4.0).abs() < 0.05, "∫ rate = {integral}");
        assert!(o.a_y_rate_m_s3.abs() < 1e-6 && (o.a_y_m_s2 - 4.0).abs() < 1e-12);
    }

    #[test]
    fn a_lost_input_ramps_out_without_a_bump_and_comes_back() {
        let mut ff = FeedForward::new(FeedForwardParams::default());
        drive(&mut ff, 0.0, 1000, |_| 3.0);
        let s = sample(0.99, 3.0, 0.0);
        // No new sample: fine for 30 ms, then lost, the weight falls by
        // dt/ramp_s per step.
        let o = ff.step(1.0192, 1e-3, Some(&s));
        assert_eq!((o.status, o.weight), (FfStatus::Active, 1.0));
        let o = ff.step(1.0212, 1e-3, Some(&s));
        assert_eq!(o.status, FfStatus::Lost);
        assert!(o.status.is_fault());
        assert!((o.weight - 0.998).abs() < 1e-12, "{}", o.weight);
        assert_eq!(o.a_y_rate_m_s3, 0.0);
        let mut w = o.weight;
        for k in 0..600 {
            let o = ff.step(1.0222 + k as f64 * 1e-3, 1e-3, Some(&s));
            assert!(o.weight <= w && w - o.weight <= 0.002 + 1e-12);
            w = o.weight;
        }
        assert_eq!(w, 0.0);
        // Samples again: three to resume, then the weight ramps up.
        let o = drive(&mut ff, 2.0, 25, |_| 3.0);
        assert_eq!(o.status, FfStatus::Active);
        assert!(o.weight > 0.0 && o.weight < 0.05, "{}", o.weight);
    }

    #[test]
    fn each_plausibility_check_switches_it_off() {
        let cases: [(VehicleDynamics, Implausibility); 4] = [
            (
                VehicleDynamics {
                    a_y_m_s2: 20.0,
                    yaw_rate_rad_s: 20.0 / 22.0,
                    speed_m_s: 22.0,
                    ..Default::default()
                },
                Implausibility::Range,
            ),
            (
                VehicleDynamics {
                    a_y_m_s2: 5.0,
                    yaw_rate_rad_s: 0.0,
                    speed_m_s: 22.0,
                    ..Default::default()
                },
                Implausibility::Inconsistent,
            ),
            (
                VehicleDynamics {
                    a_y_m_s2: f64::NAN,
                    speed_m_s: 22.0,
                    ..Default::default()
                },
                Implausibility::NotFinite,
            ),
            (
                // 2 m/s² more in 10 ms: 200 m/s³.
                VehicleDynamics {
                    a_y_m_s2: 2.0,
                    yaw_rate_rad_s: 2.0 / 22.0,
                    speed_m_s: 22.0,
                    ..Default::default()
                },
                Implausibility::Jerk,
            ),
        ];
        for (d, why) in cases {
            let mut ff = FeedForward::new(FeedForwardParams::default());
            drive(&mut ff, 0.0, 1000, |_| 0.0);
            let o = ff.step(
                1.0002,
                1e-3,
                Some(&VehicleSample {
                    rx_s: 1.0,
                    sample_s: 1.0,
                    dynamics: d,
                    valid: true,
                }),
            );
            assert_eq!(o.status, FfStatus::Implausible(why), "{d:?}");
            assert!(o.weight < 1.0 && o.a_y_m_s2 == 0.0, "{o:?}");
        }
        // Slow enough at low speed: the consistency is not judged.
        let mut ff = FeedForward::new(FeedForwardParams::default());
        let o = drive(&mut ff, 0.0, 100, |_| 0.0);
        assert_eq!(o.status, FfStatus::Active);
        let parked = VehicleSample {
            rx_s: 0.1,
            sample_s: 0.1,
            dynamics: VehicleDynamics {
                a_y_m_s2: 0.5,
                speed_m_s: 1.0,
                ..Default::default()
            },
            valid: true,
        };
        assert_eq!(
            ff.step(0.1002, 1e-3, Some(&parked)).status,
            FfStatus::Active
        );
    }

    #[test]
    fn disabled_stays_off() {
        let mut ff = FeedForward::new(FeedForwardParams {
            enabled: false,
            ..Default::default()
        });
        let o = drive(&mut ff, 0.0, 500, |t| t);
        assert_eq!(
            (o.status, o.weight, o.a_y_rate_m_s3),
            (FfStatus::Disabled, 0.0, 0.0)
        );
    }

    #[test]
    fn the_force_rate_per_spool_is_the_hand_figure() {
        let s = StrutModel::default();
        let load = 1200.0 * 9.81 / 4.0;
        let p_b = s.p_b_static_pa(load);
        assert!((p_b / 1e5 - 67.9).abs() < 0.1, "{}", p_b / 1e5);
        assert!((s.force_n(p_b, s.p_a_static_pa) - load).abs() < 1e-9);
        // Gas stiffness at the static point: n·p_s²/(p_0·V_0).
        let k_b = 1.4 * p_b * p_b / (35e5 * 0.4e-3);
        let k_a = 1.4 * 15e5 * 15e5 / (10e5 * 0.2e-3);
        let k_v = 2e-4 / 35e5f64.sqrt();
        let up = k_v * (5e-4 * k_b * (150e5 - p_b).sqrt() + 3e-4 * k_a * (15e5 - 1e5f64).sqrt());
        let g = s.force_rate_per_spool(p_b, 15e5, load, true);
        assert!((g / up - 1.0).abs() < 1e-12, "{g} vs {up}");
        assert!((g - 7.6e3).abs() < 0.2e3, "{g}");
        let down = s.force_rate_per_spool(p_b, 15e5, load, false);
        assert!((down - 8.2e3).abs() < 0.3e3, "{down}");
        // Higher pressure: stiffer gas, smaller supply drop.
        assert!(s.force_rate_per_spool(p_b + 20e5, 15e5, load, true) > g);
    }

    #[test]
    fn the_load_transfer_balances_the_moments_and_keeps_heave_and_warp() {
        let body = BodyParams::default();
        for g in [
            CarGeometry::default(),
            CarGeometry {
                a_m: 1.1,
                b_m: 1.6,
                track_front_m: 1.58,
                track_rear_m: 1.52,
            },
        ] {
            let t = ModalTransform::new(&g).unwrap();
            let lt = LoadTransfer::new(&body, &t);
            let f = lt.strut_n(0.0, -2.0);
            let m = t.forces_to_modes(&f);
            assert!(m.heave_n.abs() < 1e-9 && m.warp_n.abs() < 1e-9, "{m:?}");
            assert!((m.pitch_n_m - 1200.0 * -2.0 * 0.55).abs() < 1e-9);
            // Roll: struts and bars together balance M·a_y·(h − h_rc); the
            // tyres carry the whole M·a_y·h.
            let a_y = 3.0;
            let f = lt.strut_n(a_y, 0.0);
            let m = t.forces_to_modes(&f);
            assert!(m.heave_n.abs() < 1e-9 && m.warp_n.abs() < 1e-9, "{m:?}");
            let s = lt.tyre_strokes_m(a_y, 0.0);
            let tyre: [f64; 4] = std::array::from_fn(|i| s[i] * body.k_tyre_n_m);
            let tyre_roll: f64 = (0..4).map(|i| g.corner_xy_m(i).1 * tyre[i]).sum();
            assert!(
                (tyre_roll + 1200.0 * a_y * 0.55).abs() < 1e-6,
                "{tyre_roll}"
            );
            let (df, dr) = (s[0] - s[1], s[2] - s[3]);
            let bar_roll = -15e3 * df * g.track_front_m - 8e3 * dr * g.track_rear_m;
            assert!(
                (m.roll_n_m + bar_roll + 1200.0 * a_y * 0.45).abs() < 1e-6,
                "{} + {bar_roll}",
                m.roll_n_m
            );
        }
        // Equal tracks, a = b: the loaded (right) corners extend; the tyres
        // roll 0.81 °/g as the design note has.
        let t = ModalTransform::new(&CarGeometry::default()).unwrap();
        let lt = LoadTransfer::new(&body, &t);
        let s = lt.tyre_strokes_m(9.81, 0.0);
        assert!(s[1] > 0.0 && s[0] < 0.0, "{s:?}");
        let roll = 0.5 * ((s[1] - s[0]) + (s[3] - s[2])) / 1.55;
        assert!(
            (roll.to_degrees() - 0.81).abs() < 0.01,
            "{}",
            roll.to_degrees()
        );
    }
}
