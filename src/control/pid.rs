//! PID on one controlled variable: pure, no clock, no allocation.
//!
//! The paper's controller feeds back the strut stroke (ride height) and drives
//! the servo-valve spool. Error is `setpoint - measurement` in metres, output is
//! the spool command as a fraction of full opening. The derivative acts on the
//! measurement (no kick on setpoint changes) through a first-order filter, the
//! output is clamped, and the integrator only integrates while that does not
//! push a saturated output further into saturation (conditional integration).
//!
//! The integrator is kept as its contribution to the output (`ki·∫e`), so a gain
//! change does not bump the output.
use serde::{Deserialize, Serialize};

/// PID gains and limits. Units for a stroke loop: error in m, output in spool
/// fraction (−1…1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidGains {
    /// Proportional gain, output per unit error (1/m for a stroke loop).
    pub kp: f64,
    /// Integral gain, output per unit error·second (1/(m·s)).
    pub ki: f64,
    /// Derivative gain, output per unit error rate (s/m).
    pub kd: f64,
    /// Time constant of the first-order filter on the derivative, s (0 = none).
    pub derivative_filter_s: f64,
    /// Output clamp: |u| ≤ this, in (0, 1].
    pub output_limit: f64,
    /// Clamp on the integrator's contribution to the output, ≥ 0.
    pub integrator_limit: f64,
}

impl Default for PidGains {
    /// The paper's gains: kp 4.6, ki 2, kd 0, full-range output.
    fn default() -> Self {
        Self {
            kp: 4.6,
            ki: 2.0,
            kd: 0.0,
            derivative_filter_s: 0.005,
            output_limit: 1.0,
            integrator_limit: 1.0,
        }
    }
}

/// PID state.
#[derive(Debug, Clone)]
pub struct Pid {
    gains: PidGains,
    integral: f64,
    prev_measurement: Option<f64>,
    derivative: f64,
    saturated: bool,
    saturation_count: u64,
}

impl Pid {
    /// A PID at rest (integrator empty).
    pub fn new(gains: PidGains) -> Self {
        Self {
            gains,
            integral: 0.0,
            prev_measurement: None,
            derivative: 0.0,
            saturated: false,
            saturation_count: 0,
        }
    }

    /// The gains in use.
    pub fn gains(&self) -> &PidGains {
        &self.gains
    }

    /// Change gains without a bump: the integrator keeps its output share.
    pub fn set_gains(&mut self, gains: PidGains) {
        self.gains = gains;
        self.integral = self
            .integral
            .clamp(-gains.integrator_limit, gains.integrator_limit);
    }

    /// Empty the integrator and forget the derivative history (used when the
    /// loop is re-enabled after a fail-safe).
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.prev_measurement = None;
        self.derivative = 0.0;
        self.saturated = false;
    }

    /// Integrator contribution to the output.
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Whether the last output was clamped.
    pub fn saturated(&self) -> bool {
        self.saturated
    }

    /// How many steps the output has been clamped since start.
    pub fn saturation_count(&self) -> u64 {
        self.saturation_count
    }

    /// One step: returns the clamped output. `dt_s` must be > 0.
    pub fn step(&mut self, setpoint: f64, measurement: f64, dt_s: f64) -> f64 {
        let g = self.gains;
        let error = setpoint - measurement;

        // Derivative on the measurement, filtered.
        let raw_rate = match self.prev_measurement {
            Some(prev) => -(measurement - prev) / dt_s,
            None => 0.0,
        };
        self.prev_measurement = Some(measurement);
        let alpha = dt_s / (g.derivative_filter_s + dt_s);
        self.derivative += alpha * (raw_rate - self.derivative);

        let p_d = g.kp * error + g.kd * self.derivative;
        let limit = g.output_limit;
        let candidate =
            (self.integral + g.ki * error * dt_s).clamp(-g.integrator_limit, g.integrator_limit);
        let unclamped = p_d + candidate;
        // Conditional integration: keep the new integral unless the output is
        // saturated and integrating would push it further out.
        let winding = unclamped.abs() > limit && (candidate - self.integral) * unclamped > 0.0;
        if !winding {
            self.integral = candidate;
        }
        let u = p_d + self.integral;
        self.saturated = u.abs() > limit;
        if self.saturated {
            self.saturation_count += 1;
        }
        u.clamp(-limit, limit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proportional_and_integral_act_as_specified() {
        let mut pid = Pid::new(PidGains::default());
        // 10 mm low: P gives 4.6·0.01 = 0.046; the integral grows 2·0.01 per s.
        let u0 = pid.step(0.0, -0.01, 1e-3);
        assert!((u0 - (0.046 + 2.0 * 0.01 * 1e-3)).abs() < 1e-12, "{u0}");
        for _ in 0..999 {
            pid.step(0.0, -0.01, 1e-3);
        }
        assert!((pid.integral() - 0.02).abs() < 1e-9, "{}", pid.integral());
    }

    #[test]
    fn output_is_clamped_and_integrator_does_not_wind_up() {
        let mut pid = Pid::new(PidGains::default());
        for _ in 0..10_000 {
            let u = pid.step(0.0, -1.0, 1e-3);
            assert!(u <= 1.0);
        }
        assert!(pid.saturated());
        // P alone saturates at 4.6: the integrator must not have grown.
        assert!(pid.integral().abs() < 1e-12, "{}", pid.integral());
        assert_eq!(pid.saturation_count(), 10_000);
        // Back inside the band the output follows the error at once.
        let u = pid.step(0.0, 0.01, 1e-3);
        assert!((u - (-0.046 - 2e-5)).abs() < 1e-9, "{u}");
    }

    #[test]
    fn derivative_acts_on_measurement_not_setpoint() {
        let gains = PidGains {
            kp: 0.0,
            ki: 0.0,
            kd: 1.0,
            derivative_filter_s: 0.0,
            ..Default::default()
        };
        let mut pid = Pid::new(gains);
        pid.step(0.0, 0.0, 1e-3);
        // Setpoint jump: no kick.
        assert_eq!(pid.step(1.0, 0.0, 1e-3), 0.0);
        // Measurement rising at 0.1 m/s gives −0.1.
        let u = pid.step(1.0, 1e-4, 1e-3);
        assert!((u + 0.1).abs() < 1e-12, "{u}");
    }

    #[test]
    fn gain_change_is_bumpless() {
        let mut pid = Pid::new(PidGains {
            kp: 0.0,
            ..Default::default()
        });
        for _ in 0..1000 {
            pid.step(0.0, -0.01, 1e-3);
        }
        let before = pid.step(0.0, 0.0, 1e-3);
        pid.set_gains(PidGains {
            kp: 10.0,
            ki: 5.0,
            ..Default::default()
        });
        let after = pid.step(0.0, 0.0, 1e-3);
        assert!((before - after).abs() < 1e-12, "{before} vs {after}");
    }
}
