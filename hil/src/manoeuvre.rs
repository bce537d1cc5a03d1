//! The design note's manoeuvres as the vehicle's lateral and longitudinal
//! acceleration over time, `a_y(t)`, `a_x(t)` (fullcar.md, "Manoeuvres"),
//! and the yaw rate and speed a vehicle's bus would report with them.
//! Pure functions of time; no controller, no plant.
//!
//! - [`Manoeuvre::RampSteer`] (ISO 4138 style): a_y 0 → `peak` over `ramp_s`,
//!   hold `hold_s`.
//! - [`Manoeuvre::StepSteer`] (ISO 7401 style): a_y 0 → `peak` in `rise_s`
//!   (linear), hold `hold_s`.
//! - [`Manoeuvre::Braking`]: a_x 0 → `peak` (negative) in `rise_s`, hold
//!   `hold_s`, release in `rise_s`.
//! - [`Manoeuvre::DoubleLaneChange`] (ISO 3888-1 style): a full sine period
//!   of a_y, amplitude `peak`, over `period_s`, a pause `pause_s`, then the
//!   opposite period.
//!
//! Every manoeuvre starts at `start_s`; before it and after its end the
//! accelerations are 0 (the ramp and the step hold their peak to the end).

/// g as the design note uses it, m/s².
pub const G_M_S2: f64 = 9.81;

/// A manoeuvre profile. Accelerations in m/s², times in s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Manoeuvre {
    /// Quasi-steady ramp of a_y.
    RampSteer {
        /// Start, s.
        start_s: f64,
        /// a_y at the end of the ramp, m/s².
        peak_m_s2: f64,
        /// Ramp time, s.
        ramp_s: f64,
        /// Hold time, s.
        hold_s: f64,
    },
    /// Step of a_y.
    StepSteer {
        /// Start, s.
        start_s: f64,
        /// a_y held, m/s².
        peak_m_s2: f64,
        /// Rise time, s.
        rise_s: f64,
        /// Hold time, s.
        hold_s: f64,
    },
    /// Braking step of a_x (and release).
    Braking {
        /// Start, s.
        start_s: f64,
        /// a_x held, m/s² (negative: braking).
        peak_m_s2: f64,
        /// Rise (and release) time, s.
        rise_s: f64,
        /// Hold time, s.
        hold_s: f64,
    },
    /// Two opposite sine periods of a_y.
    DoubleLaneChange {
        /// Start, s.
        start_s: f64,
        /// Amplitude of a_y, m/s².
        peak_m_s2: f64,
        /// One sine period, s.
        period_s: f64,
        /// Pause between the periods, s.
        pause_s: f64,
    },
}

impl Manoeuvre {
    /// The design note's ramp: 0 → 0.6 g over 6 s, hold 2 s, from `start_s`.
    pub fn ramp_steer(start_s: f64) -> Self {
        Self::RampSteer {
            start_s,
            peak_m_s2: 0.6 * G_M_S2,
            ramp_s: 6.0,
            hold_s: 2.0,
        }
    }

    /// The design note's step steer: 0 → 0.4 g in 0.15 s, hold 3 s.
    pub fn step_steer(start_s: f64) -> Self {
        Self::StepSteer {
            start_s,
            peak_m_s2: 0.4 * G_M_S2,
            rise_s: 0.15,
            hold_s: 3.0,
        }
    }

    /// The design note's braking: 0 → −0.8 g in 0.3 s, hold 2 s, release 0.3 s.
    pub fn braking(start_s: f64) -> Self {
        Self::Braking {
            start_s,
            peak_m_s2: -0.8 * G_M_S2,
            rise_s: 0.3,
            hold_s: 2.0,
        }
    }

    /// The design note's double lane change: ±0.5 g, 2.5 s periods, 1 s pause.
    pub fn double_lane_change(start_s: f64) -> Self {
        Self::DoubleLaneChange {
            start_s,
            peak_m_s2: 0.5 * G_M_S2,
            period_s: 2.5,
            pause_s: 1.0,
        }
    }

    /// When the manoeuvre's last change is over, s.
    pub fn end_s(&self) -> f64 {
        match *self {
            Self::RampSteer {
                start_s,
                ramp_s,
                hold_s,
                ..
            } => start_s + ramp_s + hold_s,
            Self::StepSteer {
                start_s,
                rise_s,
                hold_s,
                ..
            } => start_s + rise_s + hold_s,
            Self::Braking {
                start_s,
                rise_s,
                hold_s,
                ..
            } => start_s + 2.0 * rise_s + hold_s,
            Self::DoubleLaneChange {
                start_s,
                period_s,
                pause_s,
                ..
            } => start_s + 2.0 * period_s + pause_s,
        }
    }

    /// `(a_x, a_y)` at `t_s`, m/s².
    pub fn accel_m_s2(&self, t_s: f64) -> (f64, f64) {
        let ramp = |t: f64, len: f64| (t / len).clamp(0.0, 1.0);
        match *self {
            Self::RampSteer {
                start_s,
                peak_m_s2,
                ramp_s,
                ..
            } => (0.0, peak_m_s2 * ramp(t_s - start_s, ramp_s)),
            Self::StepSteer {
                start_s,
                peak_m_s2,
                rise_s,
                ..
            } => (0.0, peak_m_s2 * ramp(t_s - start_s, rise_s)),
            Self::Braking {
                start_s,
                peak_m_s2,
                rise_s,
                hold_s,
            } => {
                let t = t_s - start_s;
                let up = ramp(t, rise_s);
                let down = ramp(t - rise_s - hold_s, rise_s);
                (peak_m_s2 * (up - down), 0.0)
            }
            Self::DoubleLaneChange {
                start_s,
                peak_m_s2,
                period_s,
                pause_s,
            } => {
                let t = t_s - start_s;
                let w = 2.0 * std::f64::consts::PI / period_s;
                let a = if (0.0..period_s).contains(&t) {
                    (w * t).sin()
                } else if (period_s + pause_s..2.0 * period_s + pause_s).contains(&t) {
                    -(w * (t - period_s - pause_s)).sin()
                } else {
                    0.0
                };
                (0.0, peak_m_s2 * a)
            }
        }
    }

    /// The yaw rate a vehicle at `speed_m_s` reports with this a_y (steady
    /// cornering, `r = a_y/v`), rad/s.
    pub fn yaw_rate_rad_s(&self, t_s: f64, speed_m_s: f64) -> f64 {
        if speed_m_s > 0.0 {
            self.accel_m_s2(t_s).1 / speed_m_s
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_have_the_design_notes_shape() {
        let r = Manoeuvre::ramp_steer(1.0);
        assert_eq!(r.accel_m_s2(0.5), (0.0, 0.0));
        assert!((r.accel_m_s2(4.0).1 - 0.3 * G_M_S2).abs() < 1e-12);
        assert!((r.accel_m_s2(8.5).1 - 0.6 * G_M_S2).abs() < 1e-12);
        assert_eq!(r.end_s(), 9.0);
        let s = Manoeuvre::step_steer(0.0);
        assert!((s.accel_m_s2(0.075).1 - 0.2 * G_M_S2).abs() < 1e-12);
        let b = Manoeuvre::braking(0.0);
        assert!((b.accel_m_s2(1.0).0 + 0.8 * G_M_S2).abs() < 1e-12);
        assert!((b.accel_m_s2(2.45).0 + 0.4 * G_M_S2).abs() < 1e-12);
        assert_eq!(b.accel_m_s2(2.7), (0.0, 0.0));
        let d = Manoeuvre::double_lane_change(0.0);
        assert!((d.accel_m_s2(0.625).1 - 0.5 * G_M_S2).abs() < 1e-12);
        assert_eq!(d.accel_m_s2(3.0).1, 0.0);
        assert!((d.accel_m_s2(3.5 + 0.625).1 + 0.5 * G_M_S2).abs() < 1e-12);
        assert!((d.yaw_rate_rad_s(0.625, 22.0) - 0.5 * G_M_S2 / 22.0).abs() < 1e-12);
    }
}
