//! Control strategies: what the spool command is made of. Pure, no allocation.
//!
//! - **Levelling** (the paper's): the PID on the stroke, `u = PID(s_ref − s)`.
//!   It holds the ride height against payload, but at its crossover (≈ 0.4 Hz)
//!   it also makes the body follow slow road undulations.
//! - **Skyhook** (comfort): the levelling PID acts on a low-passed stroke (so it
//!   only corrects the mean ride height), and a skyhook term opposes the
//!   body's absolute motion, estimated from the body accelerometer:
//!   `u = PID(s_ref − LP(s)) − k_v·v̂_s − k_a·â_s`, with `v̂_s` the leaky
//!   (high-passed) integral of the body acceleration. The valve is a flow
//!   source in series with the gas spring, so the strut force responds to the
//!   *integral* of the command: the `k_a` term acts as a skyhook damper, the
//!   `k_v` term as a skyhook spring.
//! - **LQG** (model-based comfort with levelling): see [`super::lqg`].
use serde::{Deserialize, Serialize};

/// Skyhook tuning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SkyhookParams {
    /// Spool per unit body velocity, s/m (skyhook spring through the valve).
    pub velocity_gain_s_m: f64,
    /// Spool per unit body acceleration, s²/m (skyhook damper through the valve).
    pub accel_gain_s2_m: f64,
    /// Time constant of the leak on the velocity estimate, s (removes drift
    /// and accelerometer bias).
    pub velocity_highpass_s: f64,
    /// Time constant of the low-pass on the acceleration, s.
    pub accel_lowpass_s: f64,
    /// Time constant of the low-pass on the stroke seen by the levelling PID, s.
    pub stroke_lowpass_s: f64,
}

impl Default for SkyhookParams {
    fn default() -> Self {
        Self {
            velocity_gain_s_m: 0.1,
            accel_gain_s2_m: 0.12,
            velocity_highpass_s: 1.0,
            accel_lowpass_s: 0.01,
            stroke_lowpass_s: 0.2,
        }
    }
}

/// Which strategy runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Strategy {
    /// The paper's PID on the stroke.
    Levelling,
    /// Skyhook comfort with slow levelling.
    Skyhook(SkyhookParams),
    /// Kalman filter and state feedback from a gains file ([`super::lqg`]).
    Lqg,
}

/// Filters of the skyhook strategy.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SkyhookState {
    velocity_m_s: f64,
    accel_m_s2: f64,
    stroke_m: Option<f64>,
}

fn lowpass(y: f64, x: f64, tau_s: f64, dt_s: f64) -> f64 {
    y + dt_s / (tau_s + dt_s) * (x - y)
}

impl SkyhookState {
    /// Forget the filter states.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Estimated body velocity, m/s.
    pub fn velocity_m_s(&self) -> f64 {
        self.velocity_m_s
    }

    /// Update the filters with one sample; returns `(stroke for the PID,
    /// skyhook spool term)`.
    pub fn update(
        &mut self,
        p: &SkyhookParams,
        stroke_m: f64,
        body_accel_m_s2: f64,
        dt_s: f64,
    ) -> (f64, f64) {
        self.velocity_m_s += (body_accel_m_s2 - self.velocity_m_s / p.velocity_highpass_s) * dt_s;
        self.accel_m_s2 = lowpass(self.accel_m_s2, body_accel_m_s2, p.accel_lowpass_s, dt_s);
        let s = match self.stroke_m {
            Some(prev) => lowpass(prev, stroke_m, p.stroke_lowpass_s, dt_s),
            None => stroke_m,
        };
        self.stroke_m = Some(s);
        (
            s,
            -p.velocity_gain_s_m * self.velocity_m_s - p.accel_gain_s2_m * self.accel_m_s2,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn velocity_estimate_integrates_and_leaks() {
        let p = SkyhookParams::default();
        let mut s = SkyhookState::default();
        // 1 m/s² for 0.1 s: about 0.1 m/s (minus a 5 % leak).
        for _ in 0..100 {
            s.update(&p, 0.0, 1.0, 1e-3);
        }
        assert!(
            (s.velocity_m_s() - 0.095).abs() < 0.002,
            "{}",
            s.velocity_m_s()
        );
        // A constant bias does not grow without bound: v → a·τ.
        for _ in 0..20_000 {
            s.update(&p, 0.0, 0.05, 1e-3);
        }
        assert!(
            (s.velocity_m_s() - 0.05).abs() < 1e-3,
            "{}",
            s.velocity_m_s()
        );
    }

    #[test]
    fn body_moving_up_gives_a_lowering_command() {
        let p = SkyhookParams::default();
        let mut s = SkyhookState::default();
        let mut term = 0.0;
        for _ in 0..50 {
            term = s.update(&p, 0.0, 2.0, 1e-3).1;
        }
        assert!(term < 0.0);
    }

    #[test]
    fn stroke_seen_by_levelling_is_low_passed() {
        let p = SkyhookParams::default();
        let mut s = SkyhookState::default();
        s.update(&p, 0.0, 0.0, 1e-3);
        let (lp, _) = s.update(&p, 0.01, 0.0, 1e-3);
        let expect = 0.01 * 1e-3 / (p.stroke_lowpass_s + 1e-3);
        assert!((lp - expect).abs() < 1e-15, "{lp} vs {expect}");
    }
}
