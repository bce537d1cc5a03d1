//! The full car's metrics (those of its design note): roll and pitch
//! (peak, steady, roll gradient), body to ground and in the suspension, roll
//! and pitch rates, heave, warp, Wk-weighted vertical acceleration at the
//! centre of gravity and at the driver's seat, and per corner the dynamic
//! tyre load, lift-off, stroke against the stops and the ride height after a
//! payload step with its settling time.
//!
//! Definitions:
//! - body-to-ground angles are the body's roll `φ` and pitch `θ`; the
//!   suspension's share is the body's angle less the axles': roll less the
//!   mean of the axle rolls `(z_uL − z_uR)/t`, pitch less the wheels' pitch
//!   `−(z̄_u,front − z̄_u,rear)/(a + b)`;
//! - "steady" is the value at the end of the manoeuvre's last hold on that
//!   axis (`a_y` for roll, `a_x` for pitch), or at the end of the run for a
//!   payload scenario without a manoeuvre on that axis (None otherwise);
//! - the roll gradient is the least-squares slope of roll against `a_y/g`
//!   over the samples on a quasi-steady ramp (ISO 4138 style) with
//!   0.1 g ≤ |a_y| ≤ 0.5 g (None without such a ramp);
//! - warp is `s_FL − s_FR − s_RL + s_RR`;
//! - the seat point is [`SEAT_BEHIND_FRONT_AXLE_M`] behind the front axle
//!   and [`SEAT_LEFT_M`] left of the centre line: its vertical acceleration
//!   is `z̈ + y·φ̈ − x·θ̈`;
//! - per corner: the quarter car's [`RideMetrics`] of that corner (the body
//!   over it, its stroke and tyre), the static tyre load its value at t = 0;
//!   after a payload step the ride height is the mean stroke over the last
//!   [`LEVELLING_WINDOW_S`] and the settling time the time from the step
//!   until the stroke stays within [`SETTLE_BAND_M`] of it.
//!
//! Offline analysis of a finished run: allocates, no clock, no I/O.
use super::FullRecord;
use crate::metrics::{
    peak_abs, rms, wk_weighted, MetricsConfig, RideMetrics, Series, LEVELLING_WINDOW_S,
};
use crate::model::fullcar::{FullTruth, CORNERS, CORNER_NAMES};
use crate::model::params::PlantParams;
use crate::scenario::manoeuvre::Profile;
use crate::scenario::Scenario;
use serde::Serialize;

/// The driver's seat point: this far behind the front axle, m.
pub const SEAT_BEHIND_FRONT_AXLE_M: f64 = 1.0;
/// The driver's seat point: this far left of the centre line, m.
pub const SEAT_LEFT_M: f64 = 0.4;
/// Roll gradient fit: the band of |a_y| used, g.
pub const GRADIENT_BAND_G: (f64, f64) = (0.1, 0.5);
/// Band around the final ride height a corner must stay in to be settled, m.
pub const SETTLE_BAND_M: f64 = 0.001;

/// What the metrics need to know of the car and the scenario.
#[derive(Debug, Clone)]
pub struct Context {
    /// Sample interval of the records, s.
    pub dt_s: f64,
    /// Gravity, m/s².
    pub g_m_s2: f64,
    /// Centre of gravity behind the front axle and ahead of the rear one, m.
    pub a_m: f64,
    /// See `a_m`.
    pub b_m: f64,
    /// Front and rear track, m.
    pub track_front_m: f64,
    /// See `track_front_m`.
    pub track_rear_m: f64,
    /// Bump and rebound stops, m.
    pub s_min_m: f64,
    /// See `s_min_m`.
    pub s_max_m: f64,
    /// The manoeuvre's lateral profile.
    pub a_y: Option<Profile>,
    /// The manoeuvre's longitudinal profile.
    pub a_x: Option<Profile>,
    /// Time of the payload step, s.
    pub payload_at_s: Option<f64>,
}

impl Context {
    /// The context of a run of `scenario` with `params`.
    pub fn new(scenario: &Scenario, params: &PlantParams) -> Context {
        let f = &params.fullcar;
        Context {
            dt_s: params.bench.sensor_period_s,
            g_m_s2: params.vehicle.g_m_s2,
            a_m: f.a_m,
            b_m: f.b_m,
            track_front_m: f.track_front_m,
            track_rear_m: f.track_rear_m,
            s_min_m: params.stops.s_min_m,
            s_max_m: params.stops.s_max_m,
            a_y: scenario.manoeuvre.a_y.clone(),
            a_x: scenario.manoeuvre.a_x.clone(),
            payload_at_s: scenario.payload.as_ref().map(|p| p.start_s),
        }
    }

    /// Roll of the axles' mean, rad: `((z_uFL − z_uFR)/t_f + (z_uRL − z_uRR)/t_r)/2`.
    fn axle_roll_rad(&self, t: &FullTruth) -> f64 {
        let c = &t.corner;
        0.5 * ((c[0].z_u_m - c[1].z_u_m) / self.track_front_m
            + (c[2].z_u_m - c[3].z_u_m) / self.track_rear_m)
    }

    /// Pitch of the wheels, rad, nose down +.
    fn wheel_pitch_rad(&self, t: &FullTruth) -> f64 {
        let c = &t.corner;
        -(0.5 * (c[0].z_u_m + c[1].z_u_m) - 0.5 * (c[2].z_u_m + c[3].z_u_m)) / (self.a_m + self.b_m)
    }
}

/// One corner's numbers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CornerMetrics {
    /// `FL`, `FR`, `RL` or `RR`.
    pub corner: &'static str,
    /// Dynamic tyre load `rms(F_t − F_static)/F_static`.
    pub dtl_rms: f64,
    /// Time with the tyre off the road, s.
    pub lift_off_s: f64,
    /// Peak |stroke| from the static ride height, m.
    pub stroke_peak_m: f64,
    /// Smallest distance to either stop, m (negative: in a stop).
    pub stroke_margin_m: f64,
    /// After a payload step: the stroke over the last second, m (− sagged).
    pub ride_height_m: Option<f64>,
    /// After a payload step: time until the stroke stays within
    /// [`SETTLE_BAND_M`] of `ride_height_m`, s (None if it never does).
    pub settle_time_s: Option<f64>,
}

/// The numbers of one full-car run. Angles in degrees, as their names say.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehicleMetrics {
    /// Peak |roll|, body to ground, °.
    pub roll_peak_deg: f64,
    /// Roll at the end of the last `a_y` hold, body to ground, °.
    pub roll_steady_deg: Option<f64>,
    /// The suspension's share of `roll_steady_deg`, °.
    pub roll_steady_suspension_deg: Option<f64>,
    /// Roll gradient from the quasi-steady ramp, body to ground, °/g.
    pub roll_gradient_deg_per_g: Option<f64>,
    /// The suspension's share of the roll gradient, °/g.
    pub roll_gradient_suspension_deg_per_g: Option<f64>,
    /// Peak |roll rate|, °/s.
    pub roll_rate_peak_deg_s: f64,
    /// Peak |pitch|, body to ground, °.
    pub pitch_peak_deg: f64,
    /// Pitch at the end of the last `a_x` hold, body to ground, ° (nose down +).
    pub pitch_steady_deg: Option<f64>,
    /// The suspension's share of `pitch_steady_deg`, °.
    pub pitch_steady_suspension_deg: Option<f64>,
    /// Peak |pitch rate|, °/s.
    pub pitch_rate_peak_deg_s: f64,
    /// Peak |heave| from the static ride height, m.
    pub heave_peak_m: f64,
    /// Peak |warp| `s_FL − s_FR − s_RL + s_RR`, m.
    pub warp_peak_m: f64,
    /// RMS of the Wk-weighted vertical acceleration at the centre of gravity, m/s².
    pub wk_rms_cg_m_s2: f64,
    /// RMS of the Wk-weighted vertical acceleration at the driver's seat, m/s².
    pub wk_rms_seat_m_s2: f64,
    /// Per corner: FL, FR, RL, RR.
    pub corners: [CornerMetrics; CORNERS],
}

/// Least-squares slope of `y` on `x`; None for fewer than 10 points or no spread.
fn slope(points: &[(f64, f64)]) -> Option<f64> {
    let n = points.len() as f64;
    if points.len() < 10 {
        return None;
    }
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let (sxx, sxy) = points.iter().fold((0.0, 0.0), |(a, b), (x, y)| {
        (a + (x - mx).powi(2), b + (x - mx) * (y - my))
    });
    (sxx > 0.0).then(|| sxy / sxx)
}

impl VehicleMetrics {
    /// The metrics of `records` (uniformly sampled at `ctx.dt_s`, from t = 0).
    ///
    /// # Panics
    /// If `records` is empty.
    pub fn compute(records: &[FullRecord], ctx: &Context) -> VehicleMetrics {
        assert!(!records.is_empty(), "vehicle metrics of an empty run");
        let dt = ctx.dt_s;
        let last_t = records[records.len() - 1].t_s;
        let at = |t_s: f64| &records[((t_s / dt).round() as usize).min(records.len() - 1)];
        let deg = f64::to_degrees;
        let roll_susp = |r: &FullRecord| r.truth.roll_rad - ctx.axle_roll_rad(&r.truth);
        let pitch_susp = |r: &FullRecord| r.truth.pitch_rad - ctx.wheel_pitch_rad(&r.truth);
        // "Steady": the end of the axis's last hold, or the end of a payload run.
        let steady_at = |p: &Option<Profile>| match p {
            Some(p) => p.hold_end_s(),
            None => ctx.payload_at_s.map(|_| last_t),
        };
        let roll_at = steady_at(&ctx.a_y).map(at);
        let pitch_at = steady_at(&ctx.a_x).map(at);

        let quasi: Vec<&FullRecord> = match &ctx.a_y {
            Some(p) if p.has_quasi_steady() => records
                .iter()
                .filter(|r| {
                    let g = (r.a_y_m_s2 / ctx.g_m_s2).abs();
                    p.quasi_steady_at(r.t_s) && g >= GRADIENT_BAND_G.0 && g <= GRADIENT_BAND_G.1
                })
                .collect(),
            _ => Vec::new(),
        };
        let gradient = |f: &dyn Fn(&FullRecord) -> f64| {
            let pts: Vec<(f64, f64)> = quasi
                .iter()
                .map(|r| (r.a_y_m_s2 / ctx.g_m_s2, deg(f(r))))
                .collect();
            slope(&pts)
        };

        let truth = || records.iter().map(|r| &r.truth);
        let (x_seat, y_seat) = (ctx.a_m - SEAT_BEHIND_FRONT_AXLE_M, SEAT_LEFT_M);
        let a_cg: Vec<f64> = truth().map(|t| t.heave_accel_m_s2).collect();
        let a_seat: Vec<f64> = truth()
            .map(|t| {
                t.heave_accel_m_s2 + y_seat * t.roll_accel_rad_s2 - x_seat * t.pitch_accel_rad_s2
            })
            .collect();

        let corners = std::array::from_fn(|i| corner_metrics(records, i, ctx));
        VehicleMetrics {
            roll_peak_deg: deg(peak_abs(truth().map(|t| t.roll_rad))),
            roll_steady_deg: roll_at.map(|r| deg(r.truth.roll_rad)),
            roll_steady_suspension_deg: roll_at.map(|r| deg(roll_susp(r))),
            roll_gradient_deg_per_g: gradient(&|r| r.truth.roll_rad),
            roll_gradient_suspension_deg_per_g: gradient(&roll_susp),
            roll_rate_peak_deg_s: deg(peak_abs(truth().map(|t| t.roll_rate_rad_s))),
            pitch_peak_deg: deg(peak_abs(truth().map(|t| t.pitch_rad))),
            pitch_steady_deg: pitch_at.map(|r| deg(r.truth.pitch_rad)),
            pitch_steady_suspension_deg: pitch_at.map(|r| deg(pitch_susp(r))),
            pitch_rate_peak_deg_s: deg(peak_abs(truth().map(|t| t.pitch_rate_rad_s))),
            heave_peak_m: peak_abs(truth().map(|t| t.heave_m)),
            warp_peak_m: peak_abs(truth().map(|t| {
                let c = &t.corner;
                c[0].stroke_m - c[1].stroke_m - c[2].stroke_m + c[3].stroke_m
            })),
            wk_rms_cg_m_s2: rms(wk_weighted(&a_cg, dt).into_iter()),
            wk_rms_seat_m_s2: rms(wk_weighted(&a_seat, dt).into_iter()),
            corners,
        }
    }

    /// The largest of the corners' values of `f`.
    pub fn worst_corner(&self, f: impl Fn(&CornerMetrics) -> f64) -> f64 {
        self.corners.iter().map(f).fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Corner `i`'s metrics: the quarter car's ride metrics of that corner.
fn corner_metrics(records: &[FullRecord], i: usize, ctx: &Context) -> CornerMetrics {
    let col = |f: fn(&crate::model::Truth) -> f64| -> Vec<f64> {
        records.iter().map(|r| f(&r.truth.corner[i])).collect()
    };
    let (a_s, z_s, stroke, tyre) = (
        col(|c| c.a_s_m_s2),
        col(|c| c.z_s_m),
        col(|c| c.stroke_m),
        col(|c| c.tyre_force_n),
    );
    let series = Series {
        dt_s: ctx.dt_s,
        a_s_m_s2: &a_s,
        z_s_m: &z_s,
        stroke_m: &stroke,
        tyre_force_n: &tyre,
    };
    let mut cfg = MetricsConfig {
        static_tyre_force_n: tyre[0],
        s_ref_m: 0.0,
        s_min_m: ctx.s_min_m,
        s_max_m: ctx.s_max_m,
        settle_from_s: None,
        settle_band_m: SETTLE_BAND_M,
    };
    let m = RideMetrics::compute(&series, &cfg);
    let (ride_height_m, settle_time_s) = match ctx.payload_at_s {
        Some(t0) => {
            let n = stroke.len();
            let lev = ((LEVELLING_WINDOW_S / ctx.dt_s).round() as usize).clamp(1, n);
            let height = stroke[n - lev..].iter().sum::<f64>() / lev as f64;
            cfg.s_ref_m = height;
            cfg.settle_from_s = Some(t0);
            let settle = RideMetrics::compute(&series, &cfg).settling_time_s;
            (Some(height), settle)
        }
        None => (None, None),
    };
    CornerMetrics {
        corner: CORNER_NAMES[i],
        dtl_rms: m.dtl_rms,
        lift_off_s: m.liftoff_s,
        stroke_peak_m: m.stroke_peak_m,
        stroke_margin_m: m.stroke_margin_m,
        ride_height_m,
        settle_time_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_of_a_line_and_of_too_little() {
        let pts: Vec<(f64, f64)> = (0..20)
            .map(|k| (k as f64 * 0.1, 3.0 * k as f64 * 0.1 + 1.0))
            .collect();
        assert!((slope(&pts).unwrap() - 3.0).abs() < 1e-12);
        assert_eq!(slope(&pts[..5]), None);
        assert_eq!(slope(&[(1.0, 2.0); 12]), None);
    }
}
