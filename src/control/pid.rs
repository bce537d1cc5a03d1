//! PID on one controlled variable, with the feature set of LinuxCNC's `pid`
//! component: pure, no clock, no allocation.
//!
//! The paper's controller feeds back the strut stroke (ride height) and drives
//! the servo-valve spool. Error is `setpoint - measurement` in metres, output is
//! the spool command as a fraction of full opening. One step computes
//!
//! ```text
//! e   = deadband(setpoint − measurement)           (|e| ≤ deadband_m → 0, else shrunk by it)
//! P   = kp · clamp(e, max_error_m)
//! I  += ki · clamp(e, max_error_i_m) · dt           (conditional, |I| ≤ integrator_limit)
//! D   = kd · clamp(LP(−d measurement/dt), max_error_d_m_s)
//! FF  = ff0 · setpoint + ff1 · LP(d setpoint/dt)
//! u   = clamp(bias + P + I + D + FF, output_limit)
//! ```
//!
//! A limit of 0 means "no limit" (as in LinuxCNC). The derivative acts on the
//! measurement (no kick on setpoint changes); it and the setpoint rate of `ff1`
//! go through the same first-order filter (`derivative_filter_s`). The
//! integrator only integrates while that does not push a saturated output
//! further into saturation (conditional integration), nor while a saturation
//! downstream says so ([`Pid::step_held`]: the four-corner controller's modal
//! PIDs feed clamped corners); every clamped step sets the saturation flag and
//! adds one to the saturation count.
//!
//! The integrator is kept as its contribution to the output (`ki·∫e`), so a
//! change of `ki` does not bump the output. A change of the other terms
//! (`kp`, `kd`, `ff0`, `ff1`, `bias`, the error limits) is made bumpless by
//! moving the difference it makes at the last step's signals into the
//! integrator, which the integral action then works off; this needs `ki > 0`
//! (with `ki = 0` nothing would ever work the offset off, so the change takes
//! effect at once).
//!
//! Differences from LinuxCNC, on purpose: `max_error_m` limits only the error
//! seen by P; `max_error_i_m` limits the error *integrated* (the integration
//! rate) while `integrator_limit` clamps the integrator itself; there is no FF2
//! (the valve is a flow source, a setpoint acceleration term has no use here).
//! Must not: read clocks, allocate, log or panic in [`Pid::step`].
use serde::{Deserialize, Serialize};

/// PID gains and limits. Units for a stroke loop: setpoint, measurement and
/// error in m (extension positive), output in spool fraction (−1…1, positive
/// extends). Every new term defaults to 0, which leaves it out.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidGains {
    /// Proportional gain, output per unit error (1/m for a stroke loop), ≥ 0.
    pub kp: f64,
    /// Integral gain, output per unit error·second (1/(m·s)), ≥ 0.
    pub ki: f64,
    /// Derivative gain, output per unit error rate (s/m), ≥ 0; acts on the
    /// measurement's rate with the sign of the error's (−d measurement/dt).
    pub kd: f64,
    /// Time constant of the first-order filter on the derivative and on the
    /// setpoint rate of `ff1`, s (0 = none).
    pub derivative_filter_s: f64,
    /// Output clamp: |u| ≤ this, in (0, 1]. LinuxCNC's `maxoutput` (but never
    /// 0 = unlimited: the spool has a full opening).
    pub output_limit: f64,
    /// Clamp on the integrator's contribution to the output, ≥ 0.
    pub integrator_limit: f64,
    /// Deadband, m, ≥ 0: an error of magnitude ≤ this is taken as 0; a larger
    /// one is reduced by it (no step at the edge). LinuxCNC's `deadband`.
    pub deadband_m: f64,
    /// Limit on the error used by P, m, ≥ 0 (0 = no limit): P sees
    /// `clamp(e, ±max_error_m)`. LinuxCNC's `maxerror`.
    pub max_error_m: f64,
    /// Limit on the error integrated, m, ≥ 0 (0 = no limit): the integrator
    /// grows at most `ki · max_error_i_m` per second. LinuxCNC's `maxerrorI`.
    pub max_error_i_m: f64,
    /// Limit on the (filtered) derivative D acts on, m/s, ≥ 0 (0 = no limit).
    /// LinuxCNC's `maxerrorD`.
    pub max_error_d_m_s: f64,
    /// Feed-forward on the setpoint, output per m of setpoint (1/m), either
    /// sign. LinuxCNC's `FF0`.
    pub ff0: f64,
    /// Feed-forward on the setpoint's rate, output per m/s (s/m), either sign;
    /// the rate goes through the derivative filter. LinuxCNC's `FF1`.
    pub ff1: f64,
    /// Constant added to the output, spool fraction, either sign (e.g. the
    /// valve's null offset). LinuxCNC's `bias`.
    pub bias: f64,
}

impl Default for PidGains {
    /// The paper's gains: kp 4.6, ki 2, kd 0, full-range output; no deadband,
    /// no error limits, no feed-forward, no bias.
    fn default() -> Self {
        Self {
            kp: 4.6,
            ki: 2.0,
            kd: 0.0,
            derivative_filter_s: 0.005,
            output_limit: 1.0,
            integrator_limit: 1.0,
            deadband_m: 0.0,
            max_error_m: 0.0,
            max_error_i_m: 0.0,
            max_error_d_m_s: 0.0,
            ff0: 0.0,
            ff1: 0.0,
            bias: 0.0,
        }
    }
}

/// `x` clamped to ±`limit`; `limit` 0 (or less) means no limit.
fn limit(x: f64, limit: f64) -> f64 {
    if limit > 0.0 {
        x.clamp(-limit, limit)
    } else {
        x
    }
}

/// `e` with the deadband taken out: 0 inside ±`band`, shrunk by `band` outside.
fn deadband(e: f64, band: f64) -> f64 {
    if e > band {
        e - band
    } else if e < -band {
        e + band
    } else {
        0.0
    }
}

/// The signals of one step that the non-integral terms act on.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Signals {
    /// setpoint − measurement, m (before the deadband).
    error_m: f64,
    /// Filtered −d measurement/dt, m/s (before the limit).
    derivative_m_s: f64,
    /// Setpoint, m.
    setpoint_m: f64,
    /// Filtered d setpoint/dt, m/s.
    setpoint_rate_m_s: f64,
}

impl Signals {
    /// bias + P + D + FF for gains `g`: everything but the integrator.
    fn non_integral(&self, g: &PidGains) -> f64 {
        let e = deadband(self.error_m, g.deadband_m);
        g.bias
            + g.kp * limit(e, g.max_error_m)
            + g.kd * limit(self.derivative_m_s, g.max_error_d_m_s)
            + g.ff0 * self.setpoint_m
            + g.ff1 * self.setpoint_rate_m_s
    }
}

/// Which way the integrator must not move this step (anti-windup against a
/// saturation after the PID's own clamp).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Hold {
    /// The integrator may not rise.
    pub rise: bool,
    /// The integrator may not fall.
    pub fall: bool,
}

/// PID state.
#[derive(Debug, Clone)]
pub struct Pid {
    gains: PidGains,
    integral: f64,
    prev_measurement: Option<f64>,
    prev_setpoint: f64,
    last: Signals,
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
            prev_setpoint: 0.0,
            last: Signals::default(),
            saturated: false,
            saturation_count: 0,
        }
    }

    /// The gains in use.
    pub fn gains(&self) -> &PidGains {
        &self.gains
    }

    /// Change gains without a bump: the integrator keeps its output share (so
    /// a change of `ki` alone changes nothing at once), and, when the new `ki`
    /// is > 0 and the PID has run, the change the other terms would make at
    /// the last step's signals is moved into the integrator (as far as
    /// `integrator_limit` allows).
    pub fn set_gains(&mut self, gains: PidGains) {
        if self.prev_measurement.is_some() && gains.ki > 0.0 {
            self.integral += self.last.non_integral(&self.gains) - self.last.non_integral(&gains);
        }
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
        self.prev_setpoint = 0.0;
        self.last = Signals::default();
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
        self.step_held(setpoint, measurement, dt_s, Hold::default())
    }

    /// One step, as [`Pid::step`], with anti-windup against a saturation
    /// downstream: the integrator may not rise with `hold.rise`, nor fall
    /// with `hold.fall` (e.g. when that would push a clamped actuator this
    /// output feeds further into its clamp).
    pub fn step_held(&mut self, setpoint: f64, measurement: f64, dt_s: f64, hold: Hold) -> f64 {
        let g = self.gains;
        let alpha = dt_s / (g.derivative_filter_s + dt_s);

        // Derivative on the measurement and the setpoint rate, both filtered;
        // both start at rest on the first step after `new`/`reset`.
        let (raw_rate, raw_setpoint_rate) = match self.prev_measurement {
            Some(prev) => (
                -(measurement - prev) / dt_s,
                (setpoint - self.prev_setpoint) / dt_s,
            ),
            None => (0.0, 0.0),
        };
        self.prev_measurement = Some(measurement);
        self.prev_setpoint = setpoint;
        let s = &mut self.last;
        s.error_m = setpoint - measurement;
        s.setpoint_m = setpoint;
        s.derivative_m_s += alpha * (raw_rate - s.derivative_m_s);
        s.setpoint_rate_m_s += alpha * (raw_setpoint_rate - s.setpoint_rate_m_s);

        let rest = s.non_integral(&g);
        let error_i = limit(deadband(s.error_m, g.deadband_m), g.max_error_i_m);
        let out_limit = g.output_limit;
        let candidate =
            (self.integral + g.ki * error_i * dt_s).clamp(-g.integrator_limit, g.integrator_limit);
        let unclamped = rest + candidate;
        // Conditional integration: keep the new integral unless the output is
        // saturated and integrating would push it further out.
        let step = candidate - self.integral;
        let winding = (unclamped.abs() > out_limit && step * unclamped > 0.0)
            || (hold.rise && step > 0.0)
            || (hold.fall && step < 0.0);
        if !winding {
            self.integral = candidate;
        }
        let u = rest + self.integral;
        self.saturated = u.abs() > out_limit;
        if self.saturated {
            self.saturation_count += 1;
        }
        u.clamp(-out_limit, out_limit)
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
    fn a_hold_stops_the_integrator_one_way_only() {
        let mut pid = Pid::new(PidGains::default());
        let rise = Hold {
            rise: true,
            fall: false,
        };
        // 10 mm low: the integral would rise; held, it stays, P acts.
        let u = pid.step_held(0.0, -0.01, 1e-3, rise);
        assert_eq!(pid.integral(), 0.0);
        assert!((u - 0.046).abs() < 1e-15, "{u}");
        // 10 mm high: it may fall.
        pid.step_held(0.0, 0.01, 1e-3, rise);
        assert!((pid.integral() + 2e-5).abs() < 1e-15, "{}", pid.integral());
        let both = Hold {
            rise: true,
            fall: true,
        };
        pid.step_held(0.0, 0.01, 1e-3, both);
        assert!((pid.integral() + 2e-5).abs() < 1e-15, "{}", pid.integral());
        // No hold: as step.
        pid.step_held(0.0, 0.01, 1e-3, Hold::default());
        assert!((pid.integral() + 4e-5).abs() < 1e-15, "{}", pid.integral());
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
    /// Gains with every term off; tests switch on what they exercise.
    fn zero() -> PidGains {
        PidGains {
            kp: 0.0,
            ki: 0.0,
            kd: 0.0,
            derivative_filter_s: 0.0,
            ..Default::default()
        }
    }

    #[test]
    fn deadband_zeroes_small_errors_and_shrinks_larger_ones() {
        let g = PidGains {
            kp: 10.0,
            ki: 100.0,
            deadband_m: 0.002,
            ..zero()
        };
        let mut pid = Pid::new(g);
        for _ in 0..100 {
            assert_eq!(pid.step(0.0, -0.0015, 1e-3), 0.0);
        }
        assert_eq!(pid.integral(), 0.0);
        // 5 mm error: P and I see 3 mm.
        let u = pid.step(0.0, -0.005, 1e-3);
        assert!(
            (u - (10.0 * 0.003 + 100.0 * 0.003 * 1e-3)).abs() < 1e-12,
            "{u}"
        );
        let u = pid.step(0.0, 0.005, 1e-3);
        assert!((u - (-0.03)).abs() < 1e-12, "{u}");
    }

    #[test]
    fn max_error_clamps_the_proportional_term_only() {
        let g = PidGains {
            kp: 10.0,
            ki: 1.0,
            max_error_m: 0.01,
            ..zero()
        };
        let mut pid = Pid::new(g);
        // 50 mm error: P sees 10 mm (0.1), I integrates the full 50 mm.
        let u = pid.step(0.05, 0.0, 1e-3);
        assert!((u - (0.1 + 0.05e-3)).abs() < 1e-12, "{u}");
        assert!((pid.integral() - 0.05e-3).abs() < 1e-15);
        // Inside the limit P is untouched.
        let u = pid.step(0.004, 0.0, 1e-3);
        assert!((u - (0.04 + 0.05e-3 + 0.004e-3)).abs() < 1e-12, "{u}");
    }

    #[test]
    fn max_error_i_limits_the_integration_rate() {
        let g = PidGains {
            ki: 2.0,
            max_error_i_m: 0.01,
            ..zero()
        };
        let mut pid = Pid::new(g);
        // 100 mm error for 1 s: the integral grows at 2·0.01 per s, not 2·0.1.
        for _ in 0..1000 {
            pid.step(0.1, 0.0, 1e-3);
        }
        assert!((pid.integral() - 0.02).abs() < 1e-9, "{}", pid.integral());
        // Below the limit it integrates the error itself.
        for _ in 0..1000 {
            pid.step(-0.005, 0.0, 1e-3);
        }
        assert!((pid.integral() - 0.01).abs() < 1e-9, "{}", pid.integral());
    }

    #[test]
    fn max_error_d_clamps_the_derivative() {
        let g = PidGains {
            kd: 1.0,
            max_error_d_m_s: 0.05,
            ..zero()
        };
        let mut pid = Pid::new(g);
        pid.step(0.0, 0.0, 1e-3);
        // Measurement rising at 0.1 m/s: D sees −0.05 m/s, not −0.1.
        let u = pid.step(0.0, 1e-4, 1e-3);
        assert!((u + 0.05).abs() < 1e-12, "{u}");
        // 0.02 m/s is inside the limit.
        let u = pid.step(0.0, 1e-4 + 2e-5, 1e-3);
        assert!((u + 0.02).abs() < 1e-12, "{u}");
    }

    #[test]
    fn feed_forward_and_bias_add_exactly() {
        let g = PidGains {
            ff0: 3.0,
            ff1: 2.0,
            bias: 0.1,
            ..zero()
        };
        let mut pid = Pid::new(g);
        // First step: no setpoint history, so ff1 contributes nothing.
        let u = pid.step(0.01, 0.01, 1e-3);
        assert!((u - (0.1 + 3.0 * 0.01)).abs() < 1e-12, "{u}");
        // Setpoint ramp at 0.1 m/s (measurement following, error 0).
        let u = pid.step(0.0101, 0.0101, 1e-3);
        assert!((u - (0.1 + 3.0 * 0.0101 + 2.0 * 0.1)).abs() < 1e-12, "{u}");
    }

    #[test]
    fn ff1_goes_through_the_derivative_filter() {
        let g = PidGains {
            ff1: 1.0,
            derivative_filter_s: 0.004,
            ..zero()
        };
        let mut pid = Pid::new(g);
        pid.step(0.0, 0.0, 1e-3);
        // A 0.1 m/s setpoint ramp: alpha = 1/(4+1) = 0.2 of it after one step.
        let u = pid.step(1e-4, 0.0, 1e-3);
        assert!((u - 0.02).abs() < 1e-12, "{u}");
        let u = pid.step(2e-4, 0.0, 1e-3);
        assert!((u - (0.02 + 0.2 * 0.08)).abs() < 1e-12, "{u}");
    }

    #[test]
    fn bias_saturation_is_flagged_and_counted() {
        let g = PidGains {
            kp: 1.0,
            bias: 0.9,
            output_limit: 0.95,
            ..zero()
        };
        let mut pid = Pid::new(g);
        // 0.9 + 0.1: clamped to 0.95, three times.
        for _ in 0..3 {
            assert_eq!(pid.step(0.1, 0.0, 1e-3), 0.95);
            assert!(pid.saturated());
        }
        // 0.9 + 0.01: inside the limit, not counted.
        let u = pid.step(0.01, 0.0, 1e-3);
        assert!((u - 0.91).abs() < 1e-12, "{u}");
        assert!(!pid.saturated());
        assert_eq!(pid.saturation_count(), 3);
        // Negative side counts too.
        assert_eq!(pid.step(-2.0, 0.0, 1e-3), -0.95);
        assert_eq!(pid.saturation_count(), 4);
    }

    #[test]
    fn ki_change_keeps_the_integral_share() {
        let mut pid = Pid::new(PidGains { kp: 1.0, ..zero() });
        let mut g = PidGains {
            kp: 1.0,
            ki: 2.0,
            ..zero()
        };
        pid.set_gains(g);
        for _ in 0..500 {
            pid.step(0.01, 0.0, 1e-3);
        }
        let share = pid.integral();
        assert!((share - 0.01).abs() < 1e-12, "{share}");
        g.ki = 8.0;
        pid.set_gains(g);
        assert_eq!(pid.integral(), share);
        // Next step: P 0.01, the kept share, and the new ki's increment.
        let u = pid.step(0.01, 0.0, 1e-3);
        assert!((u - (0.01 + share + 8.0 * 0.01e-3)).abs() < 1e-12, "{u}");
    }

    #[test]
    fn kp_change_at_nonzero_error_is_bumpless() {
        let g = PidGains {
            kp: 4.0,
            ki: 2.0,
            ..zero()
        };
        let mut pid = Pid::new(g);
        let mut before = 0.0;
        for _ in 0..1000 {
            before = pid.step(0.02, 0.0, 1e-3);
        }
        // 0.08 from P plus 0.04 of integral.
        assert!((before - 0.12).abs() < 1e-9, "{before}");
        pid.set_gains(PidGains { kp: 10.0, ..g });
        // P would jump by 6·0.02 = 0.12: the integrator takes it.
        assert!((pid.integral() - (0.04 - 0.12)).abs() < 1e-9);
        let after = pid.step(0.02, 0.0, 1e-3);
        assert!(
            (after - (before + 2.0 * 0.02e-3)).abs() < 1e-12,
            "{before} vs {after}"
        );
        // Without integral action there is nothing to hold the offset: the new
        // gain acts at once.
        let mut pid = Pid::new(PidGains { kp: 4.0, ..zero() });
        pid.step(0.02, 0.0, 1e-3);
        pid.set_gains(PidGains { kp: 10.0, ..zero() });
        assert_eq!(pid.integral(), 0.0);
        assert!((pid.step(0.02, 0.0, 1e-3) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn new_terms_at_their_defaults_change_nothing() {
        let mut a = Pid::new(PidGains {
            kd: 0.3,
            ..Default::default()
        });
        let mut b = a.clone();
        b.set_gains(PidGains {
            deadband_m: 0.0,
            max_error_m: 0.0,
            max_error_i_m: 0.0,
            max_error_d_m_s: 0.0,
            ff0: 0.0,
            ff1: 0.0,
            bias: 0.0,
            ..*a.gains()
        });
        for k in 0..2000 {
            let t = k as f64 * 1e-3;
            let (sp, m) = (0.01 * (3.0 * t).sin(), 0.02 * (7.0 * t).cos());
            assert_eq!(a.step(sp, m, 1e-3).to_bits(), b.step(sp, m, 1e-3).to_bits());
        }
    }
}
