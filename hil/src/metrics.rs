//! Ride metrics: comfort (ISO 2631-1), road holding, working space, levelling.
//!
//! [`RideMetrics::compute`] turns a recorded run ([`Series`], uniformly
//! sampled) into the numbers a report compares: Wk-weighted RMS body
//! acceleration with its crest factor, VDV and MTVV; unweighted peaks and RMS
//! of body acceleration and displacement; dynamic tyre load and lift-off
//! time; stroke RMS, peak and margin to the end stops; levelling error and
//! settling time after a payload step. Also the building blocks: the Wk
//! weighting ([`wk_gain`], [`WkFilter`]) and a Welch PSD ([`welch_psd`]).
//!
//! Offline analysis of a finished run: allocates, reads no clock, does no I/O.
use serde::{Deserialize, Serialize};

mod psd;
mod wk;

pub use psd::welch_psd;
pub use wk::{wk_gain, wk_sections, WkFilter};

/// Window of the running RMS behind MTVV (ISO 2631-1 §6.3.2), s.
pub const MTVV_WINDOW_S: f64 = 1.0;
/// Span at the end of a run over which the levelling error is averaged, s.
pub const LEVELLING_WINDOW_S: f64 = 1.0;

/// A recorded run, one sample every `dt_s`; all slices the same length.
#[derive(Clone, Copy, Debug)]
pub struct Series<'a> {
    /// Sample interval, s (> 0).
    pub dt_s: f64,
    /// Body acceleration, gravity removed, m/s², up positive.
    pub a_s_m_s2: &'a [f64],
    /// Body displacement from static equilibrium, m, up positive.
    pub z_s_m: &'a [f64],
    /// Strut stroke `z_s − z_u`, m, extension positive.
    pub stroke_m: &'a [f64],
    /// Tyre vertical force on the wheel, N, ≥ 0 (0 in lift-off).
    pub tyre_force_n: &'a [f64],
}

/// What the metrics are measured against.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsConfig {
    /// Static tyre force `(m_s + m_u)·g`, N (> 0).
    pub static_tyre_force_n: f64,
    /// Ride-height (stroke) setpoint, m.
    pub s_ref_m: f64,
    /// Bump stop (lowest stroke), m.
    pub s_min_m: f64,
    /// Rebound stop (highest stroke), m.
    pub s_max_m: f64,
    /// Time of the payload step the settling time is measured from, s; None: no step.
    pub settle_from_s: Option<f64>,
    /// Band around `s_ref_m` the stroke must stay within to count as settled, m.
    pub settle_band_m: f64,
}

/// Why metrics could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum MetricsError {
    /// The series is empty or its slices differ in length.
    #[error(
        "metrics series: a_s_m_s2 has {a} samples, z_s_m {z}, stroke_m {s}, tyre_force_n {f}; all must be equal and > 0"
    )]
    Lengths {
        /// Samples of `a_s_m_s2`.
        a: usize,
        /// Samples of `z_s_m`.
        z: usize,
        /// Samples of `stroke_m`.
        s: usize,
        /// Samples of `tyre_force_n`.
        f: usize,
    },
    /// A scalar input is out of range.
    #[error("metrics: {key} = {value} is not allowed: {allowed}")]
    Invalid {
        /// The key (`dt_s`, `static_tyre_force_n`, ...).
        key: &'static str,
        /// Its value.
        value: f64,
        /// What would be accepted.
        allowed: &'static str,
    },
}

/// The numbers of one run. Accelerations m/s², lengths m, times s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RideMetrics {
    /// RMS of the Wk-weighted body acceleration `a_w`, m/s².
    pub wk_rms_m_s2: f64,
    /// RMS of the unweighted body acceleration, m/s².
    pub rms_body_accel_m_s2: f64,
    /// Peak |unweighted body acceleration|, m/s².
    pub peak_body_accel_m_s2: f64,
    /// Peak |a_w| / wk_rms (0 when wk_rms is 0).
    pub crest_factor: f64,
    /// Vibration dose value `(∫ a_w⁴ dt)^¼`, m/s^1.75.
    pub vdv_m_s175: f64,
    /// Maximum transient vibration value: the largest 1 s running RMS of `a_w`
    /// (the whole run's RMS if it is shorter than 1 s), m/s².
    pub mtvv_m_s2: f64,
    /// Peak |body displacement|, m.
    pub peak_body_disp_m: f64,
    /// RMS body displacement, m.
    pub rms_body_disp_m: f64,
    /// Dynamic tyre load `rms(F_t − F_static)/F_static` (dimensionless).
    pub dtl_rms: f64,
    /// Total time with the tyre force ≤ 0 (lift-off), s.
    pub liftoff_s: f64,
    /// Peak |s − s_ref|, m.
    pub stroke_peak_m: f64,
    /// RMS of s − s_ref, m.
    pub stroke_rms_m: f64,
    /// Smallest distance from the stroke to either end stop over the run, m
    /// (negative: the strut went into a stop).
    pub stroke_margin_m: f64,
    /// Mean |s − s_ref| over the last second of the run, m.
    pub levelling_error_m: f64,
    /// After `settle_from_s`: time until |s − s_ref| stays within the band to
    /// the end of the run, s. None without a step, or if it never settles.
    pub settling_time_s: Option<f64>,
}

/// RMS of the values, 0 when there are none.
pub fn rms(x: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = x.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 {
        0.0
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Largest |value|, 0 when there are none.
pub fn peak_abs(x: impl Iterator<Item = f64>) -> f64 {
    x.fold(0.0, |m, v| m.max(v.abs()))
}

/// The Wk-weighted acceleration `a_w` of `a_m_s2` sampled every `dt_s`
/// (the filter starting at rest), m/s².
///
/// # Panics
/// If `dt_s` is not finite and > 0.
pub fn wk_weighted(a_m_s2: &[f64], dt_s: f64) -> Vec<f64> {
    let mut wk = WkFilter::new(1.0 / dt_s);
    a_m_s2.iter().map(|&a| wk.filter(a)).collect()
}

impl RideMetrics {
    /// Compute the metrics of `series` against `cfg`.
    ///
    /// # Panics
    /// Where [`RideMetrics::try_compute`] returns an error: slices of
    /// different lengths or empty, `dt_s` or `static_tyre_force_n` not > 0.
    pub fn compute(series: &Series, cfg: &MetricsConfig) -> RideMetrics {
        match Self::try_compute(series, cfg) {
            Ok(m) => m,
            Err(e) => panic!("{e}"),
        }
    }

    /// Compute the metrics of `series` against `cfg`, or say what is wrong.
    pub fn try_compute(series: &Series, cfg: &MetricsConfig) -> Result<RideMetrics, MetricsError> {
        let n = series.a_s_m_s2.len();
        if n == 0
            || series.z_s_m.len() != n
            || series.stroke_m.len() != n
            || series.tyre_force_n.len() != n
        {
            return Err(MetricsError::Lengths {
                a: n,
                z: series.z_s_m.len(),
                s: series.stroke_m.len(),
                f: series.tyre_force_n.len(),
            });
        }
        let dt = series.dt_s;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(MetricsError::Invalid {
                key: "dt_s",
                value: dt,
                allowed: "a finite interval > 0 s",
            });
        }
        let f_static = cfg.static_tyre_force_n;
        if !(f_static.is_finite() && f_static > 0.0) {
            return Err(MetricsError::Invalid {
                key: "static_tyre_force_n",
                value: f_static,
                allowed: "a finite force > 0 N",
            });
        }
        if !(cfg.settle_band_m.is_finite() && cfg.settle_band_m > 0.0) {
            return Err(MetricsError::Invalid {
                key: "settle_band_m",
                value: cfg.settle_band_m,
                allowed: "a finite band > 0 m",
            });
        }

        let a_w = wk_weighted(series.a_s_m_s2, dt);
        let wk_rms = rms(a_w.iter().copied());
        let peak_w = peak_abs(a_w.iter().copied());
        let vdv = (a_w.iter().map(|a| a.powi(4)).sum::<f64>() * dt).powf(0.25);

        // MTVV: largest RMS over any window of MTVV_WINDOW_S, by prefix sums.
        let win = ((MTVV_WINDOW_S / dt).round() as usize).clamp(1, n);
        let mut prefix = Vec::with_capacity(n + 1);
        prefix.push(0.0);
        for a in &a_w {
            let last = prefix[prefix.len() - 1];
            prefix.push(last + a * a);
        }
        let mtvv = (win..=n)
            .map(|end| ((prefix[end] - prefix[end - win]) / win as f64).max(0.0))
            .fold(0.0, f64::max)
            .sqrt();

        let err: Vec<f64> = series.stroke_m.iter().map(|s| s - cfg.s_ref_m).collect();
        let stroke_margin = series
            .stroke_m
            .iter()
            .map(|&s| (cfg.s_max_m - s).min(s - cfg.s_min_m))
            .fold(f64::INFINITY, f64::min);
        let lev_n = ((LEVELLING_WINDOW_S / dt).round() as usize).clamp(1, n);
        let levelling = err[n - lev_n..].iter().map(|e| e.abs()).sum::<f64>() / lev_n as f64;

        let settling = cfg.settle_from_s.and_then(|t0| {
            // The first sample at or after t0 (a hair of slack for t0/dt rounding).
            let first = (t0 / dt - 1e-9).ceil().max(0.0) as usize;
            if first >= n {
                return None;
            }
            match err[first..]
                .iter()
                .rposition(|e| e.abs() > cfg.settle_band_m)
            {
                None => Some((first as f64 * dt - t0).max(0.0)),
                Some(j) if first + j + 1 >= n => None,
                Some(j) => Some((first + j + 1) as f64 * dt - t0),
            }
        });

        let liftoff_samples = series.tyre_force_n.iter().filter(|&&f| f <= 0.0).count();

        Ok(RideMetrics {
            wk_rms_m_s2: wk_rms,
            rms_body_accel_m_s2: rms(series.a_s_m_s2.iter().copied()),
            peak_body_accel_m_s2: peak_abs(series.a_s_m_s2.iter().copied()),
            crest_factor: if wk_rms > 0.0 { peak_w / wk_rms } else { 0.0 },
            vdv_m_s175: vdv,
            mtvv_m_s2: mtvv,
            peak_body_disp_m: peak_abs(series.z_s_m.iter().copied()),
            rms_body_disp_m: rms(series.z_s_m.iter().copied()),
            dtl_rms: rms(series.tyre_force_n.iter().map(|f| f - f_static)) / f_static,
            liftoff_s: liftoff_samples as f64 * dt,
            stroke_peak_m: peak_abs(err.iter().copied()),
            stroke_rms_m: rms(err.iter().copied()),
            stroke_margin_m: stroke_margin,
            levelling_error_m: levelling,
            settling_time_s: settling,
        })
    }
}
