//! The LQG strategy (`strategy = "lqg"`): a Kalman filter on what the bus
//! carries and state feedback to the spool, designed offline and loaded from
//! a gains file. Pure: no clock, no I/O, and the cycle ([`LqgState::update`],
//! [`LqgState::commit`]) allocates nothing (nalgebra fixed-size matrices).
//!
//! # What the file holds
//! `hps-tune design` (crate `hps-hil`, module `lqg`) linearises the quarter
//! car of the plant file about its static state, discretises it at the
//! control period, and writes:
//! - the design model `x⁺ = A x + b u`, `y = C x` with the states
//!   [`STATE_NAMES`] (stroke, body and wheel velocity, tyre deflection, the
//!   four pressures, spool and spool rate, a load disturbance on the body,
//!   and the eight states of the ISO 2631-1 Wk filter driven by the body
//!   acceleration) and the measurements [`OUTPUT_NAMES`], as deviations
//!   from the operating point (stroke setpoint, zero accelerations, static
//!   pressures);
//! - the Kalman gains `L_j`, one per phase `j` of the pressure frame: the
//!   corner-sensor frame comes every period, the pressure frame every
//!   `pressure_every` periods, so the filter is the periodic (steady-state)
//!   Kalman filter of that schedule; phase 0 is a period with a fresh
//!   pressure frame, phase `j` the `j`-th period after one. Periods beyond
//!   the last phase (pressures late or gone) keep the last gain, which uses
//!   the corner sensors only;
//! - the state feedback `u = −k·x̂ − k_i·z − k_p·u_prev` (`k_p`, the
//!   feedback of the command sent the period before, only when the design
//!   weighs the command's change per period), the LQR of the model with the
//!   Wk-weighted body acceleration, the dynamic tyre load, the stroke, the
//!   spool and the stroke integral `z` (levelling) in its cost; its entry
//!   on the load state is the load's feed-forward (aim at the steady state
//!   that carries the estimated load), applied to the load estimate through
//!   a low-pass of `load_filter_s`;
//! - optionally a gain schedule on the road's roughness (`[schedule]`,
//!   [`Schedule`]): further regulators of the same model and filter with
//!   other weights (a grip design for rough roads, say), each at a
//!   wheel-acceleration rms; the cycle blends the two that bracket an
//!   envelope of the measured wheel acceleration;
//! - optionally a lift-off reflex (`[reflex]`, [`Reflex`]): while the two
//!   accelerometers say the tyre has left the road, a fixed spool instead
//!   of the regulator's. The linear design's tyre is a spring that pulls
//!   as well as pushes; off the road the regulator, seeing the tyre
//!   "stretched", drives the wheel down hard, and the tyre lands on that.
//!   With it, optionally an overload floor: while they say the tyre is
//!   compressed hard (a wheel hop follows), the command is held at or
//!   above a floor, so the regulator does not soften the strut for comfort
//!   just as the tyre's stored energy launches the wheel. And optionally
//!   two guards of the strut's limits after all of that: a rebound-stop
//!   guard (no command that extends the strut further while it extends
//!   near its rebound stop) and a peak guard (while the body's
//!   acceleration is beyond a limit, a command at least that large against
//!   it).
//!
//! # One period
//! [`LqgState::update`]: if a new corner-sensor sample arrived, correct the
//! estimate with the innovation `y − C x̂` (the pressure rows only when the
//! pressure frame is fresh) through the phase's gain; return the requested
//! spool `−k·x̂ − k_i·z`. The supervisor gates it (limits, rate, fail-safe)
//! exactly as for the PID; [`LqgState::commit`] then predicts the next
//! estimate with the command actually sent (`x̂⁺ = A x̂ + b u_sent`) and
//! integrates the stroke, holding the integral while the command is limited
//! in the direction it pushes (anti-windup).
//!
//! # Checks on load ([`LqgGains::from_toml_str`])
//! Format tag, state and output names (so a file of another layout is
//! refused, not misread), every dimension, every value finite, the period
//! equal to the control period (checked by `config`), and stability: the
//! regulator's closed loop on the model (without the load state, which no
//! input moves) and the estimator's error dynamics over one pressure period
//! (and with each scheduled regulator, and blends of neighbouring ones)
//! must have every eigenvalue inside the unit circle; with the corner
//! sensors alone (pressure frames gone) none outside it (the load estimate,
//! which only the pressures show, then holds).
use nalgebra::{DMatrix, SMatrix, SVector};
use serde::Deserialize;
use std::collections::BTreeMap;

/// Number of estimator states.
pub const NX: usize = 19;
/// Number of measurements.
pub const NY: usize = 5;
/// Most pressure phases a file may hold.
pub const MAX_PHASES: usize = 16;
/// Index of the load-disturbance state (not moved by the valve).
pub const LOAD_STATE: usize = 10;
/// Index of the first pressure measurement (the rows the pressure frame carries).
pub const FIRST_PRESSURE_OUTPUT: usize = 3;
/// The file format this build reads.
pub const FORMAT: &str = "hps-lqg/1";
/// Most regulators a gain schedule may hold (the nominal one included).
pub const MAX_SCHEDULE: usize = 4;
/// Blends between two neighbouring scheduled regulators whose closed loop
/// is checked on load (besides the regulators themselves).
const SCHEDULE_CHECKS: [f64; 3] = [0.25, 0.5, 0.75];

/// The states, in order, with their units.
pub const STATE_NAMES: [&str; NX] = [
    "stroke_m",
    "body_velocity_m_s",
    "tyre_deflection_m",
    "wheel_velocity_m_s",
    "p_b_pa",
    "p_a_pa",
    "p_gas_b_pa",
    "p_gas_a_pa",
    "spool",
    "spool_rate_per_s",
    "load_n",
    "wk_1",
    "wk_2",
    "wk_3",
    "wk_4",
    "wk_5",
    "wk_6",
    "wk_7",
    "wk_8",
];

/// The measurements, in order: stroke from the setpoint, body and wheel
/// acceleration (gravity removed), chamber pressures from their static values.
pub const OUTPUT_NAMES: [&str; NY] = [
    "stroke_m",
    "body_accel_m_s2",
    "wheel_accel_m_s2",
    "p_b_pa",
    "p_a_pa",
];

/// What is wrong with a gains file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LqgError {
    /// Not TOML, or a key of the wrong type.
    #[error("{origin}: {message}")]
    Parse {
        /// The file.
        origin: String,
        /// What the parser said.
        message: String,
    },
    /// A value or dimension is wrong.
    #[error("{origin}: {what}")]
    Invalid {
        /// The file.
        origin: String,
        /// What is wrong, naming the key.
        what: String,
    },
    /// The design is not stable.
    #[error(
        "{origin}: unstable: {what} has an eigenvalue of magnitude {radius:.6} (must be below 1)"
    )]
    Unstable {
        /// The file.
        origin: String,
        /// Which loop.
        what: String,
        /// Its spectral radius.
        radius: f64,
    },
}

/// A validated gains file.
#[derive(Debug, Clone, PartialEq)]
pub struct LqgGains {
    /// Period the design is discretised at, s.
    pub dt_s: f64,
    /// Periods between two pressure frames (phases of the filter).
    pub pressure_every: usize,
    /// Static chamber B pressure the pressure measurement is taken from, Pa.
    pub p_b_op_pa: f64,
    /// Static chamber A pressure, Pa.
    pub p_a_op_pa: f64,
    /// Model, `x⁺ = A x + b u`.
    pub a: SMatrix<f64, NX, NX>,
    /// Input column.
    pub b: SVector<f64, NX>,
    /// Measurements, `y = C x`.
    pub c: SMatrix<f64, NY, NX>,
    /// Kalman gains per phase (the first `pressure_every` are used).
    pub l: [SMatrix<f64, NX, NY>; MAX_PHASES],
    /// State feedback.
    pub k: SMatrix<f64, 1, NX>,
    /// Feedback of the stroke integral, 1/(m·s).
    pub k_integral: f64,
    /// Feedback of the command sent the period before, `u = … − k_p·u_prev`
    /// (0 unless the design weighs the command's change per period).
    pub k_previous: f64,
    /// Largest magnitude of the stroke integral, m·s.
    pub integral_limit_m_s: f64,
    /// Time constant of the low-pass on the load estimate the feedback's
    /// load term uses, s (0: none). The load feed-forward has a large gain
    /// (it cancels the steady state a load moves every state to); the
    /// filter keeps the load estimate's road-frequency wander, which a
    /// model error puts there, out of the command.
    pub load_filter_s: f64,
    /// The regulators scheduled on the road's roughness, if the file has a
    /// `[schedule]` (else `k`, `k_integral` always).
    pub schedule: Option<Schedule>,
    /// The lift-off reflex, if the file has a `[reflex]`.
    pub reflex: Option<Reflex>,
    /// What the file says about its design (weights, predicted figures),
    /// for the log and reports.
    pub design: BTreeMap<String, f64>,
    /// The design weights of each scheduled regulator, in the schedule's
    /// order (empty without a schedule).
    pub schedule_design: Vec<BTreeMap<String, f64>>,
}

/// The lift-off reflex: while the tyre is judged off the road, request
/// `spool` instead of the regulator's command.
///
/// The tyre's load is the Newton estimate of the two accelerometers,
/// `m_s·(a_s + g) + m_u·(a_u + g)` (the quarter car's masses; the
/// accelerations with gravity removed, as the corner sensor sends them);
/// the tyre is off the road while that is below `liftoff_load_share` of
/// the static load `(m_s + m_u)·g`, judged at each fresh corner-sensor
/// sample. The estimator, the integral and the schedule's envelope carry on
/// (the estimate is predicted with the command sent, whatever it was). With
/// a gain schedule, the reflex acts only while the roughness envelope is
/// below `max_wheel_accel_rms_m_s2`: on a rough road the schedule's grip
/// regulator has the tyre, and a reflex at every one of its many short
/// lift-offs shakes the body (class D at 30 m/s: a 30 % higher peak
/// acceleration).
///
/// The overload floor (`overload_load_share`, `overload_spool_min`; off
/// when the share is infinite): while the same estimate is above
/// `overload_load_share` of the static load, the command is at least
/// `overload_spool_min`, gated by the same envelope. A tyre compressed to
/// one and a half times its static load stores the energy that throws the
/// wheel off the road a few tens of milliseconds later (the strut's
/// blow-off valves cap its damping at the hop's speed); the comfort
/// regulator asks for a negative spool just then, which drains the
/// chamber and lets the wheel go. The floor keeps the strut from being
/// softened through that compression. Its own roughness gate,
/// `overload_max_wheel_accel_rms_m_s2`, is the reflex's unless the file
/// gives one (`inf`: on every road).
///
/// The guards ([`Reflex::guard`]) act on the command after the reflex and
/// the floor, on every road, each off while its limit is infinite:
/// - the rebound-stop guard (`rebound_stop_stroke_m`,
///   `rebound_stop_spool_max`): while the stroke is more than
///   `rebound_stop_stroke_m` above its setpoint and the estimate says the
///   strut extends, the command is at most `rebound_stop_spool_max`. A
///   positive spool fills the bore side and extends the strut; on a wheel
///   that drops into a dip just after a lift-off the regulator asks for it
///   (to put the tyre back on the road) and drives the strut into its
///   rebound stop (class D at 30 m/s with the floor on: a body peak twice
///   the passive car's at the stop);
/// - the peak guard (`peak_body_accel_m_s2`, `peak_spool`): while the
///   body's measured acceleration is below −`peak_body_accel_m_s2`, the
///   command is at least `peak_spool` (fill the bore side, vent the
///   annulus: the strut pushes the body up), above it at most
///   −`peak_spool`. The strut's orifices and blow-off valves set the
///   body's peaks on a rough road (the annulus at 12 MPa in a fast rebound
///   pulls the body down at 12 m/s²); the regulator, weighing the tyre
///   there, may ask for a spool that adds to them.
///
/// The rebound-stop guard has the last word: pushing the body up while the
/// strut extends near its stop drives it into the stop (class D at 30 m/s
/// with the peak guard last: a peak 1.5 to 1.9 times the passive car's
/// there, at a guard of 6.5 to 7 m/s²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reflex {
    /// Sprung mass of the estimate, kg.
    pub sprung_mass_kg: f64,
    /// Unsprung mass, kg.
    pub unsprung_mass_kg: f64,
    /// Gravity, m/s².
    pub g_m_s2: f64,
    /// Share of the static tyre load below which the tyre is off the road.
    pub liftoff_load_share: f64,
    /// The spool requested while it is.
    pub spool: f64,
    /// Roughness envelope (wheel-acceleration rms) at and above which the
    /// reflex is off, m/s² (infinite: always on).
    pub max_wheel_accel_rms_m_s2: f64,
    /// Share of the static tyre load above which the tyre is overloaded
    /// (infinite: no overload floor).
    pub overload_load_share: f64,
    /// The lowest command while it is.
    pub overload_spool_min: f64,
    /// Roughness envelope at and above which the overload floor is off,
    /// m/s² (infinite: always on).
    pub overload_max_wheel_accel_rms_m_s2: f64,
    /// Stroke above its setpoint beyond which, while the strut extends,
    /// the command is at most `rebound_stop_spool_max`, m (infinite: off).
    pub rebound_stop_stroke_m: f64,
    /// The highest command while it is.
    pub rebound_stop_spool_max: f64,
    /// Body acceleration beyond which the command is at least `peak_spool`
    /// against it, m/s² (infinite: off).
    pub peak_body_accel_m_s2: f64,
    /// The least command against the acceleration while it is.
    pub peak_spool: f64,
}

impl Reflex {
    /// The checks a gains file's `[reflex]` gets on load; `origin` names
    /// the file in the error, which names the key.
    pub fn check(&self, origin: &str) -> Result<(), LqgError> {
        let invalid = |what: String| LqgError::Invalid {
            origin: origin.into(),
            what,
        };
        for (key, v) in [
            ("sprung_mass_kg", self.sprung_mass_kg),
            ("unsprung_mass_kg", self.unsprung_mass_kg),
            ("g_m_s2", self.g_m_s2),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(format!("reflex.{key} = {v}: must be above 0")));
            }
        }
        let share = self.liftoff_load_share;
        if !(share.is_finite() && (0.0..1.0).contains(&share)) {
            return Err(invalid(format!(
                "reflex.liftoff_load_share = {share}: must be 0 to below 1 (a share of the static tyre load)"
            )));
        }
        let over = self.overload_load_share;
        if over.is_nan() || over <= 1.0 {
            return Err(invalid(format!(
                "reflex.overload_load_share = {over}: must be above 1 (a share of the static tyre load above it)"
            )));
        }
        for (key, v) in [
            ("spool", self.spool),
            ("overload_spool_min", self.overload_spool_min),
            ("rebound_stop_spool_max", self.rebound_stop_spool_max),
        ] {
            if !(v.is_finite() && (-1.0..=1.0).contains(&v)) {
                return Err(invalid(format!("reflex.{key} = {v}: must be −1 to 1")));
            }
        }
        if !(self.peak_spool.is_finite() && (0.0..=1.0).contains(&self.peak_spool)) {
            return Err(invalid(format!(
                "reflex.peak_spool = {}: must be 0 to 1 (the command against the acceleration)",
                self.peak_spool
            )));
        }
        // The limits: above 0, or infinite (what that means in the hint).
        for (key, v, infinite) in [
            (
                "max_wheel_accel_rms_m_s2",
                self.max_wheel_accel_rms_m_s2,
                "leave it out: always on",
            ),
            (
                "overload_max_wheel_accel_rms_m_s2",
                self.overload_max_wheel_accel_rms_m_s2,
                "inf: on every road",
            ),
            (
                "rebound_stop_stroke_m",
                self.rebound_stop_stroke_m,
                "inf: off",
            ),
            (
                "peak_body_accel_m_s2",
                self.peak_body_accel_m_s2,
                "inf: off",
            ),
        ] {
            if v.is_nan() || v <= 0.0 {
                return Err(invalid(format!(
                    "reflex.{key} = {v}: must be above 0 ({infinite})"
                )));
            }
        }
        Ok(())
    }

    /// The command `spool` through the guards, for the stroke's error from
    /// its setpoint, its rate (extending: positive) and the body's
    /// measured acceleration (see [`Reflex`]).
    pub fn guard(
        &self,
        spool: f64,
        stroke_error_m: f64,
        stroke_rate_m_s: f64,
        body_accel_m_s2: f64,
    ) -> f64 {
        let mut u = spool;
        if body_accel_m_s2 < -self.peak_body_accel_m_s2 {
            u = u.max(self.peak_spool);
        } else if body_accel_m_s2 > self.peak_body_accel_m_s2 {
            u = u.min(-self.peak_spool);
        }
        if stroke_error_m > self.rebound_stop_stroke_m && stroke_rate_m_s > 0.0 {
            u = u.min(self.rebound_stop_spool_max);
        }
        u
    }

    /// The tyre's load by these accelerations as a share of the static
    /// load.
    pub fn load_share(&self, body_accel_m_s2: f64, wheel_accel_m_s2: f64) -> f64 {
        let g = self.g_m_s2;
        let load = self.sprung_mass_kg * (body_accel_m_s2 + g)
            + self.unsprung_mass_kg * (wheel_accel_m_s2 + g);
        load / ((self.sprung_mass_kg + self.unsprung_mass_kg) * g)
    }

    /// Both judgements of the tyre by these accelerations, from one
    /// estimate of its load: `(airborne, overloaded)` (overloaded never
    /// without an overload floor).
    pub fn judge(&self, body_accel_m_s2: f64, wheel_accel_m_s2: f64) -> (bool, bool) {
        let share = self.load_share(body_accel_m_s2, wheel_accel_m_s2);
        (
            share < self.liftoff_load_share,
            share > self.overload_load_share,
        )
    }

    /// Whether the tyre is off the road by these accelerations.
    pub fn airborne(&self, body_accel_m_s2: f64, wheel_accel_m_s2: f64) -> bool {
        self.judge(body_accel_m_s2, wheel_accel_m_s2).0
    }

    /// Whether the tyre is overloaded by these accelerations (never without
    /// an overload floor).
    pub fn overloaded(&self, body_accel_m_s2: f64, wheel_accel_m_s2: f64) -> bool {
        self.judge(body_accel_m_s2, wheel_accel_m_s2).1
    }

    /// The overload floor's `(overload_load_share, overload_spool_min)`
    /// from its two optional settings, wherever they come from (a gains
    /// file, a tuner candidate's weights): both, or neither for no floor
    /// (an infinite share); one alone is refused with the message returned.
    pub fn overload_floor(
        share: Option<f64>,
        spool_min: Option<f64>,
    ) -> Result<(f64, f64), &'static str> {
        together(
            share,
            spool_min,
            "reflex.overload_load_share and reflex.overload_spool_min go together \
             (the overload floor needs both)",
        )
    }

    /// The rebound-stop guard's `(rebound_stop_stroke_m,
    /// rebound_stop_spool_max)` from its two optional settings, as
    /// [`Reflex::overload_floor`] (neither: off).
    pub fn rebound_stop(
        stroke: Option<f64>,
        spool_max: Option<f64>,
    ) -> Result<(f64, f64), &'static str> {
        together(
            stroke,
            spool_max,
            "reflex.rebound_stop_stroke_m and reflex.rebound_stop_spool_max go together \
             (the rebound-stop guard needs both)",
        )
    }

    /// The peak guard's `(peak_body_accel_m_s2, peak_spool)` from its two
    /// optional settings, as [`Reflex::overload_floor`] (neither: off).
    pub fn peak_guard(accel: Option<f64>, spool: Option<f64>) -> Result<(f64, f64), &'static str> {
        together(
            accel,
            spool,
            "reflex.peak_body_accel_m_s2 and reflex.peak_spool go together \
             (the peak guard needs both)",
        )
    }
}

/// A limit and its command, both or neither (an infinite limit: off).
fn together(
    limit: Option<f64>,
    spool: Option<f64>,
    refusal: &'static str,
) -> Result<(f64, f64), &'static str> {
    match (limit, spool) {
        (Some(limit), Some(spool)) => Ok((limit, spool)),
        (None, None) => Ok((f64::INFINITY, 0.0)),
        _ => Err(refusal),
    }
}

/// Regulators scheduled on the wheel acceleration's rms, the measure of the
/// road's roughness the corner sensor gives without a model: a comfort
/// design where the road is smooth, a grip design where it is rough.
///
/// The rms is an envelope of `a_u²` (a first-order low-pass that rises
/// with `attack_s` and falls with `release_s`); the regulator in use is the
/// linear blend, in the logarithm of that rms, of the two regulators whose
/// points bracket it (the first below the lowest point, the last above the
/// highest). The estimator is the same for all: only `k` and `k_i` blend,
/// so the estimate and the integral carry on, and a blend moves the command
/// no faster than the envelope moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    /// Rise time constant of the roughness envelope, s.
    pub attack_s: f64,
    /// Fall time constant, s.
    pub release_s: f64,
    /// Number of regulators in use (2 to [`MAX_SCHEDULE`]).
    pub len: usize,
    /// Wheel-acceleration rms of each regulator, ascending, m/s².
    pub wheel_accel_rms_m_s2: [f64; MAX_SCHEDULE],
    /// State feedback of each.
    pub k: [SMatrix<f64, 1, NX>; MAX_SCHEDULE],
    /// Integral feedback of each, 1/(m·s).
    pub k_integral: [f64; MAX_SCHEDULE],
    /// Feedback of the previous command of each.
    pub k_previous: [f64; MAX_SCHEDULE],
    /// Which of them is the file's `[regulator]`.
    pub nominal: usize,
}

/// One regulator of a schedule being put together ([`Schedule::assemble`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ScheduledRegulator {
    /// Wheel-acceleration rms at which it applies, m/s².
    pub wheel_accel_rms_m_s2: f64,
    /// The regulator.
    pub feedback: Feedback,
    /// Its design weights (for reports).
    pub design: BTreeMap<String, f64>,
    /// Whether it is the file's `[regulator]`.
    pub nominal: bool,
}

impl Schedule {
    /// The schedule of `regulators` (the nominal one among them), sorted by
    /// their points, with each one's design weights in that order; on error,
    /// what is wrong (the count, or two at one point).
    pub fn assemble(
        attack_s: f64,
        release_s: f64,
        mut regulators: Vec<ScheduledRegulator>,
    ) -> Result<(Schedule, Vec<BTreeMap<String, f64>>), String> {
        if regulators.len() < 2 || regulators.len() > MAX_SCHEDULE {
            return Err(format!(
                "schedule.point: {} points, must be 1 to {} (besides the nominal regulator)",
                regulators.len().saturating_sub(1),
                MAX_SCHEDULE - 1
            ));
        }
        regulators.sort_by(|a, b| a.wheel_accel_rms_m_s2.total_cmp(&b.wheel_accel_rms_m_s2));
        for w in regulators.windows(2) {
            if w[1].wheel_accel_rms_m_s2 <= w[0].wheel_accel_rms_m_s2 * (1.0 + 1e-9) {
                return Err(format!(
                    "schedule: two regulators at wheel_accel_rms_m_s2 = {}: each point needs its own",
                    w[0].wheel_accel_rms_m_s2
                ));
            }
        }
        let mut s = Schedule {
            attack_s,
            release_s,
            len: regulators.len(),
            wheel_accel_rms_m_s2: [0.0; MAX_SCHEDULE],
            k: [SMatrix::zeros(); MAX_SCHEDULE],
            k_integral: [0.0; MAX_SCHEDULE],
            k_previous: [0.0; MAX_SCHEDULE],
            nominal: 0,
        };
        let mut designs = Vec::with_capacity(regulators.len());
        for (i, r) in regulators.into_iter().enumerate() {
            s.wheel_accel_rms_m_s2[i] = r.wheel_accel_rms_m_s2;
            s.k[i] = r.feedback.k;
            s.k_integral[i] = r.feedback.k_integral;
            s.k_previous[i] = r.feedback.k_previous;
            if r.nominal {
                s.nominal = i;
            }
            designs.push(r.design);
        }
        Ok((s, designs))
    }

    /// The blend at the wheel-acceleration mean square `au2`: the lower
    /// regulator's index and the weight of the next one.
    pub fn position(&self, au2_m2_s4: f64) -> (usize, f64) {
        let r = &self.wheel_accel_rms_m_s2[..self.len];
        let rms = au2_m2_s4.max(0.0).sqrt();
        if rms <= r[0] {
            return (0, 0.0);
        }
        for i in 0..self.len - 1 {
            if rms < r[i + 1] {
                let w = (rms.ln() - r[i].ln()) / (r[i + 1].ln() - r[i].ln());
                return (i, w);
            }
        }
        (self.len - 2, 1.0)
    }

    /// The regulator of the blend `(i, w)`.
    pub fn blend(&self, i: usize, w: f64) -> Feedback {
        let mix = |a: f64, b: f64| a * (1.0 - w) + b * w;
        Feedback {
            k: self.k[i] * (1.0 - w) + self.k[i + 1] * w,
            k_integral: mix(self.k_integral[i], self.k_integral[i + 1]),
            k_previous: mix(self.k_previous[i], self.k_previous[i + 1]),
        }
    }
}

/// A regulator: `u = −k·x̂ − k_i·z − k_p·u_prev` (the load term of `k`
/// through the load filter).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    /// State feedback.
    pub k: SMatrix<f64, 1, NX>,
    /// Integral feedback, 1/(m·s).
    pub k_integral: f64,
    /// Feedback of the previous period's sent command.
    pub k_previous: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGains {
    format: String,
    dt_s: f64,
    pressure_every: usize,
    p_b_op_pa: f64,
    p_a_op_pa: f64,
    states: Vec<String>,
    outputs: Vec<String>,
    #[serde(default)]
    design: BTreeMap<String, f64>,
    model: RawModel,
    estimator: RawEstimator,
    regulator: RawRegulator,
    #[serde(default)]
    schedule: Option<RawSchedule>,
    #[serde(default)]
    reflex: Option<RawReflex>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawReflex {
    sprung_mass_kg: f64,
    unsprung_mass_kg: f64,
    g_m_s2: f64,
    liftoff_load_share: f64,
    spool: f64,
    #[serde(default)]
    max_wheel_accel_rms_m_s2: Option<f64>,
    #[serde(default)]
    overload_load_share: Option<f64>,
    #[serde(default)]
    overload_spool_min: Option<f64>,
    #[serde(default)]
    overload_max_wheel_accel_rms_m_s2: Option<f64>,
    #[serde(default)]
    rebound_stop_stroke_m: Option<f64>,
    #[serde(default)]
    rebound_stop_spool_max: Option<f64>,
    #[serde(default)]
    peak_body_accel_m_s2: Option<f64>,
    #[serde(default)]
    peak_spool: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSchedule {
    attack_s: f64,
    release_s: f64,
    nominal_wheel_accel_rms_m_s2: f64,
    point: Vec<RawPoint>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPoint {
    wheel_accel_rms_m_s2: f64,
    k: Vec<f64>,
    k_integral: f64,
    #[serde(default)]
    k_previous_command: f64,
    /// The design weights of this regulator (for reports).
    #[serde(default)]
    design: BTreeMap<String, f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    a: Vec<Vec<f64>>,
    b: Vec<f64>,
    c: Vec<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEstimator {
    l: Vec<Vec<Vec<f64>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRegulator {
    k: Vec<f64>,
    k_integral: f64,
    #[serde(default)]
    k_previous_command: f64,
    integral_limit_m_s: f64,
    #[serde(default)]
    load_filter_s: f64,
}

fn parse_reflex(origin: &str, r: &RawReflex) -> Result<Reflex, LqgError> {
    let invalid = |what: &str| LqgError::Invalid {
        origin: origin.into(),
        what: what.into(),
    };
    let (overload_load_share, overload_spool_min) =
        Reflex::overload_floor(r.overload_load_share, r.overload_spool_min).map_err(invalid)?;
    let (rebound_stop_stroke_m, rebound_stop_spool_max) =
        Reflex::rebound_stop(r.rebound_stop_stroke_m, r.rebound_stop_spool_max).map_err(invalid)?;
    let (peak_body_accel_m_s2, peak_spool) =
        Reflex::peak_guard(r.peak_body_accel_m_s2, r.peak_spool).map_err(invalid)?;
    let max_wheel_accel_rms_m_s2 = r.max_wheel_accel_rms_m_s2.unwrap_or(f64::INFINITY);
    let reflex = Reflex {
        sprung_mass_kg: r.sprung_mass_kg,
        unsprung_mass_kg: r.unsprung_mass_kg,
        g_m_s2: r.g_m_s2,
        liftoff_load_share: r.liftoff_load_share,
        spool: r.spool,
        max_wheel_accel_rms_m_s2,
        overload_load_share,
        overload_spool_min,
        overload_max_wheel_accel_rms_m_s2: r
            .overload_max_wheel_accel_rms_m_s2
            .unwrap_or(max_wheel_accel_rms_m_s2),
        rebound_stop_stroke_m,
        rebound_stop_spool_max,
        peak_body_accel_m_s2,
        peak_spool,
    };
    reflex.check(origin)?;
    Ok(reflex)
}

fn matrix<const R: usize, const C: usize>(
    origin: &str,
    key: &str,
    rows: &[Vec<f64>],
) -> Result<SMatrix<f64, R, C>, LqgError> {
    let bad = |what: String| LqgError::Invalid {
        origin: origin.into(),
        what: format!("{key}: {what}"),
    };
    if rows.len() != R {
        return Err(bad(format!("{} rows, expected {R}", rows.len())));
    }
    let mut m = SMatrix::<f64, R, C>::zeros();
    for (i, row) in rows.iter().enumerate() {
        if row.len() != C {
            return Err(bad(format!(
                "row {i} has {} columns, expected {C}",
                row.len()
            )));
        }
        for (j, &v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(bad(format!("element ({i}, {j}) is {v}")));
            }
            m[(i, j)] = v;
        }
    }
    Ok(m)
}

/// Spectral radius of a square matrix (load time only: allocates). The
/// matrix is balanced first (a diagonal similarity, [`balance`]): in SI the
/// model's entries span some twenty decades (pressures per stroke rate
/// against strokes per pressure), and unbalanced the eigenvalues near the
/// unit circle come out wrong in the fourth decimal.
///
/// NaN if the eigenvalues do not converge within a bounded number of QR
/// sweeps (nalgebra's default is to iterate without limit, which a
/// pathological file could turn into a hang at load): the checks treat NaN
/// as unstable.
pub fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    let n = m.nrows().max(1);
    match nalgebra::linalg::Schur::try_new(balance(m), f64::EPSILON, 1000 * n) {
        Some(schur) => schur
            .complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max),
        None => f64::NAN,
    }
}

/// Osborne's balancing: `D⁻¹ M D` with `D` diagonal (powers of 2, so
/// exact), each row and column brought to the same norm. Same eigenvalues,
/// far better conditioned for computing them.
pub fn balance(m: &DMatrix<f64>) -> DMatrix<f64> {
    let n = m.nrows();
    let mut b = m.clone();
    for _ in 0..100 {
        let mut done = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for j in 0..n {
                if j != i {
                    c += b[(j, i)].abs();
                    r += b[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let mut f = 1.0;
            let s = c + r;
            let (mut c2, mut r2) = (c, r);
            while c2 < r2 / 2.0 {
                f *= 2.0;
                c2 *= 2.0;
                r2 /= 2.0;
            }
            while c2 > r2 * 2.0 {
                f /= 2.0;
                c2 /= 2.0;
                r2 *= 2.0;
            }
            if (c2 + r2) < 0.95 * s {
                done = false;
                for j in 0..n {
                    b[(i, j)] /= f;
                    b[(j, i)] *= f;
                }
            }
        }
        if done {
            break;
        }
    }
    b
}

fn to_dyn<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |i, j| m[(i, j)])
}

/// The `[schedule]` of a file, its points and the nominal regulator sorted
/// by their wheel-acceleration rms.
fn parse_schedule(
    origin: &str,
    rs: RawSchedule,
    nominal: Feedback,
) -> Result<(Schedule, Vec<BTreeMap<String, f64>>), LqgError> {
    let invalid = |what: String| LqgError::Invalid {
        origin: origin.into(),
        what,
    };
    for (key, v) in [("attack_s", rs.attack_s), ("release_s", rs.release_s)] {
        if !(v.is_finite() && (0.0..=100.0).contains(&v)) {
            return Err(invalid(format!(
                "schedule.{key} = {v}: must be 0 (none) to 100 s"
            )));
        }
    }
    if rs.point.len() > MAX_SCHEDULE - 1 {
        // Before reading the points: a long list is refused as a whole.
        return Err(invalid(format!(
            "schedule.point: {} points, must be 1 to {} (besides the nominal regulator)",
            rs.point.len(),
            MAX_SCHEDULE - 1
        )));
    }
    let rms_ok = |key: String, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(invalid(format!("{key} = {v}: must be above 0 m/s²")))
        }
    };
    let mut all = vec![ScheduledRegulator {
        wheel_accel_rms_m_s2: rms_ok(
            "schedule.nominal_wheel_accel_rms_m_s2".into(),
            rs.nominal_wheel_accel_rms_m_s2,
        )?,
        feedback: nominal,
        design: BTreeMap::new(),
        nominal: true,
    }];
    for (i, p) in rs.point.into_iter().enumerate() {
        let key = format!("schedule.point[{i}]");
        let rms = rms_ok(
            format!("{key}.wheel_accel_rms_m_s2"),
            p.wheel_accel_rms_m_s2,
        )?;
        let kp = matrix::<1, NX>(origin, &format!("{key}.k"), std::slice::from_ref(&p.k))?;
        for (name, v) in [
            ("k_integral", p.k_integral),
            ("k_previous_command", p.k_previous_command),
        ] {
            if !v.is_finite() {
                return Err(invalid(format!("{key}.{name} = {v}: not finite")));
            }
        }
        if let Some((name, v)) = p.design.iter().find(|(_, v)| !v.is_finite()) {
            return Err(invalid(format!("{key}.design.{name} = {v}: not finite")));
        }
        all.push(ScheduledRegulator {
            wheel_accel_rms_m_s2: rms,
            feedback: Feedback {
                k: kp,
                k_integral: p.k_integral,
                k_previous: p.k_previous_command,
            },
            design: p.design,
            nominal: false,
        });
    }
    Schedule::assemble(rs.attack_s, rs.release_s, all).map_err(invalid)
}

impl LqgGains {
    /// Read and validate a gains file.
    pub fn load(path: &std::path::Path) -> Result<LqgGains, LqgError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| LqgError::Parse {
            origin: origin.clone(),
            message: format!("cannot read gains file: {e}"),
        })?;
        Self::from_toml_str(&text, &origin)
    }

    /// Parse and validate TOML text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<LqgGains, LqgError> {
        let raw: RawGains = toml::from_str(text).map_err(|e| LqgError::Parse {
            origin: origin.into(),
            message: e.to_string().trim().replace('\n', " "),
        })?;
        let invalid = |what: String| LqgError::Invalid {
            origin: origin.into(),
            what,
        };
        if raw.format != FORMAT {
            return Err(invalid(format!(
                "format = {:?}: this hpsd reads {FORMAT:?}",
                raw.format
            )));
        }
        if raw.states != STATE_NAMES {
            return Err(invalid(format!(
                "states = {:?}: this hpsd's LQG has the states {STATE_NAMES:?}",
                raw.states
            )));
        }
        if raw.outputs != OUTPUT_NAMES {
            return Err(invalid(format!(
                "outputs = {:?}: this hpsd's LQG measures {OUTPUT_NAMES:?}",
                raw.outputs
            )));
        }
        if !(raw.dt_s.is_finite() && raw.dt_s > 0.0 && raw.dt_s <= 0.1) {
            return Err(invalid(format!(
                "dt_s = {}: must be above 0, at most 0.1 s",
                raw.dt_s
            )));
        }
        if !(1..=MAX_PHASES).contains(&raw.pressure_every) {
            return Err(invalid(format!(
                "pressure_every = {}: must be 1 to {MAX_PHASES}",
                raw.pressure_every
            )));
        }
        for (key, v) in [("p_b_op_pa", raw.p_b_op_pa), ("p_a_op_pa", raw.p_a_op_pa)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(format!("{key} = {v}: must be a positive pressure")));
            }
        }
        let r = &raw.regulator;
        for (name, v) in [
            ("k_integral", r.k_integral),
            ("k_previous_command", r.k_previous_command),
        ] {
            if !v.is_finite() {
                return Err(invalid(format!("regulator.{name} = {v}: not finite")));
            }
        }
        if !(r.load_filter_s.is_finite() && (0.0..=100.0).contains(&r.load_filter_s)) {
            return Err(invalid(format!(
                "regulator.load_filter_s = {}: must be 0 (none) to 100 s",
                r.load_filter_s
            )));
        }
        if !(r.integral_limit_m_s.is_finite() && r.integral_limit_m_s >= 0.0) {
            return Err(invalid(format!(
                "regulator.integral_limit_m_s = {}: must be 0 or more",
                r.integral_limit_m_s
            )));
        }
        let a = matrix::<NX, NX>(origin, "model.a", &raw.model.a)?;
        let b = matrix::<NX, 1>(
            origin,
            "model.b",
            &raw.model.b.iter().map(|&v| vec![v]).collect::<Vec<_>>(),
        )?;
        let c = matrix::<NY, NX>(origin, "model.c", &raw.model.c)?;
        let k = matrix::<1, NX>(origin, "regulator.k", std::slice::from_ref(&r.k))?;
        if raw.estimator.l.len() != raw.pressure_every {
            return Err(invalid(format!(
                "estimator.l: {} gains, expected one per phase (pressure_every = {})",
                raw.estimator.l.len(),
                raw.pressure_every
            )));
        }
        let mut l = [SMatrix::<f64, NX, NY>::zeros(); MAX_PHASES];
        for (j, lj) in raw.estimator.l.iter().enumerate() {
            l[j] = matrix::<NX, NY>(origin, &format!("estimator.l[{j}]"), lj)?;
        }
        for (name, v) in &raw.design {
            if !v.is_finite() {
                return Err(invalid(format!("design.{name} = {v}: not finite")));
            }
        }
        let (schedule, schedule_design) = match raw.schedule {
            None => (None, Vec::new()),
            Some(rs) => {
                let nominal = Feedback {
                    k,
                    k_integral: r.k_integral,
                    k_previous: r.k_previous_command,
                };
                let (s, d) = parse_schedule(origin, rs, nominal)?;
                (Some(s), d)
            }
        };
        let reflex = match raw.reflex {
            None => None,
            Some(rr) => Some(parse_reflex(origin, &rr)?),
        };
        let g = LqgGains {
            dt_s: raw.dt_s,
            pressure_every: raw.pressure_every,
            p_b_op_pa: raw.p_b_op_pa,
            p_a_op_pa: raw.p_a_op_pa,
            a,
            b,
            c,
            l,
            k,
            k_integral: r.k_integral,
            k_previous: r.k_previous_command,
            integral_limit_m_s: r.integral_limit_m_s,
            load_filter_s: r.load_filter_s,
            schedule,
            reflex,
            design: raw.design,
            schedule_design,
        };
        g.check_stable(origin)?;
        Ok(g)
    }

    /// Take `other`'s numbers (model, gains, limits), not its `design`
    /// table, which the cycle does not use: no allocation, so a reload at a
    /// cycle boundary allocates nothing.
    pub fn copy_numbers_from(&mut self, other: &LqgGains) {
        self.dt_s = other.dt_s;
        self.pressure_every = other.pressure_every;
        self.p_b_op_pa = other.p_b_op_pa;
        self.p_a_op_pa = other.p_a_op_pa;
        self.a = other.a;
        self.b = other.b;
        self.c = other.c;
        self.l = other.l;
        self.k = other.k;
        self.k_integral = other.k_integral;
        self.k_previous = other.k_previous;
        self.integral_limit_m_s = other.integral_limit_m_s;
        self.load_filter_s = other.load_filter_s;
        self.schedule = other.schedule;
        self.reflex = other.reflex;
    }

    /// The regulator's closed loop on the model, with the stroke integral
    /// and without the load state (which no input moves).
    pub fn regulator_loop(&self) -> DMatrix<f64> {
        self.regulator_loop_with(&self.nominal_feedback())
    }

    /// The file's `[regulator]`.
    pub fn nominal_feedback(&self) -> Feedback {
        Feedback {
            k: self.k,
            k_integral: self.k_integral,
            k_previous: self.k_previous,
        }
    }

    /// [`LqgGains::regulator_loop`] with the feedback `f`: the states
    /// without the load, the stroke integral, and (if it is fed back) the
    /// previous command.
    pub fn regulator_loop_with(&self, f: &Feedback) -> DMatrix<f64> {
        let keep: Vec<usize> = (0..NX).filter(|&i| i != LOAD_STATE).collect();
        if f.k_previous == 0.0 {
            let n = keep.len() + 1;
            let mut m = DMatrix::zeros(n, n);
            for (r, &i) in keep.iter().enumerate() {
                for (c, &j) in keep.iter().enumerate() {
                    m[(r, c)] = self.a[(i, j)] - self.b[i] * f.k[(0, j)];
                }
                m[(r, n - 1)] = -self.b[i] * f.k_integral;
            }
            // z⁺ = z + dt·s (the stroke is state 0).
            m[(n - 1, 0)] = self.dt_s;
            m[(n - 1, n - 1)] = 1.0;
            return m;
        }
        let n = keep.len() + 2;
        let (iz, iu) = (n - 2, n - 1);
        let mut m = DMatrix::zeros(n, n);
        // u = −k x − k_i z − k_p u_prev: its row, then x⁺ = A x + b u.
        let mut u_row = DMatrix::zeros(1, n);
        for (c, &j) in keep.iter().enumerate() {
            u_row[(0, c)] = -f.k[(0, j)];
        }
        u_row[(0, iz)] = -f.k_integral;
        u_row[(0, iu)] = -f.k_previous;
        for (r, &i) in keep.iter().enumerate() {
            for (c, &j) in keep.iter().enumerate() {
                m[(r, c)] = self.a[(i, j)];
            }
            for c in 0..n {
                m[(r, c)] += self.b[i] * u_row[(0, c)];
            }
        }
        // z⁺ = z + dt·s (the stroke is state 0); u_prev⁺ = u.
        m[(iz, 0)] = self.dt_s;
        m[(iz, iz)] = 1.0;
        for c in 0..n {
            m[(iu, c)] = u_row[(0, c)];
        }
        m
    }

    /// The estimator's error dynamics at phase `j`: `A (I − L_j C_j)`, with
    /// `C_j` the rows measured at that phase.
    pub fn estimator_step(&self, j: usize) -> DMatrix<f64> {
        let mut c = self.c;
        if j > 0 {
            for r in FIRST_PRESSURE_OUTPUT..NY {
                c.row_mut(r).fill(0.0);
            }
        }
        let e = SMatrix::<f64, NX, NX>::identity() - self.l[j] * c;
        to_dyn(&(self.a * e))
    }

    fn check_stable(&self, origin: &str) -> Result<(), LqgError> {
        let unstable = |what: &str, radius: f64| LqgError::Unstable {
            origin: origin.into(),
            what: what.into(),
            radius,
        };
        let r = spectral_radius(&self.regulator_loop());
        if r.is_nan() || r >= 1.0 {
            return Err(unstable("the regulator's closed loop", r));
        }
        if let Some(s) = &self.schedule {
            for i in 0..s.len {
                let f = Feedback {
                    k: s.k[i],
                    k_integral: s.k_integral[i],
                    k_previous: s.k_previous[i],
                };
                let r = spectral_radius(&self.regulator_loop_with(&f));
                if r.is_nan() || r >= 1.0 {
                    return Err(unstable(
                        &format!(
                            "the scheduled regulator at {} m/s²",
                            s.wheel_accel_rms_m_s2[i]
                        ),
                        r,
                    ));
                }
            }
            for i in 0..s.len - 1 {
                for w in SCHEDULE_CHECKS {
                    let r = spectral_radius(&self.regulator_loop_with(&s.blend(i, w)));
                    if r.is_nan() || r >= 1.0 {
                        return Err(unstable(
                            &format!(
                                "the blend {w} of the scheduled regulators at {} and {} m/s²",
                                s.wheel_accel_rms_m_s2[i],
                                s.wheel_accel_rms_m_s2[i + 1]
                            ),
                            r,
                        ));
                    }
                }
            }
        }
        let mut period = DMatrix::<f64>::identity(NX, NX);
        for j in 0..self.pressure_every {
            period = self.estimator_step(j) * period;
        }
        let r = spectral_radius(&period);
        if r.is_nan() || r >= 1.0 {
            return Err(unstable(
                "the estimator's error over one pressure period",
                r,
            ));
        }
        // Without pressure frames the load estimate holds (it is seen
        // through the pressures only): a unit eigenvalue is allowed, none
        // beyond it.
        let last = self.estimator_step(self.pressure_every - 1);
        let r = spectral_radius(&last);
        if r.is_nan() || r > 1.0 + 1e-9 {
            return Err(unstable("the estimator's error without pressure frames", r));
        }
        Ok(())
    }
}

/// One period's measurements, SI, as received (not yet deviations).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LqgInput {
    /// Stroke minus its setpoint, m.
    pub stroke_error_m: f64,
    /// Body acceleration, m/s² (gravity removed).
    pub body_accel_m_s2: f64,
    /// Wheel acceleration, m/s².
    pub wheel_accel_m_s2: f64,
    /// Chamber B pressure, Pa (absolute).
    pub p_b_pa: f64,
    /// Chamber A pressure, Pa.
    pub p_a_pa: f64,
    /// A corner-sensor sample arrived since the last period.
    pub sensors_fresh: bool,
    /// A pressure frame arrived since the last period.
    pub pressures_fresh: bool,
}

/// The filter's state between periods.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqgState {
    x: SVector<f64, NX>,
    z_m_s: f64,
    /// The low-passed load estimate, N (None: not started).
    load_lp_n: Option<f64>,
    since_pressure: usize,
    requested: f64,
    /// The wheel acceleration's mean-square envelope of the gain schedule,
    /// m²/s⁴ (None: not started; it starts at the nominal regulator's).
    au2_m2_s4: Option<f64>,
    /// The command sent the period before (after the supervisor).
    prev_sent: f64,
    /// The reflex judged the tyre off the road at the last sample.
    airborne: bool,
    /// The reflex judged the tyre overloaded at the last sample.
    overloaded: bool,
    /// The stroke's error and the body's acceleration at the last sample,
    /// for the reflex's guards.
    guarded: (f64, f64),
}

impl Default for LqgState {
    fn default() -> Self {
        Self {
            x: SVector::zeros(),
            z_m_s: 0.0,
            load_lp_n: None,
            // No pressure frame yet: the corner-sensor-only gain.
            since_pressure: MAX_PHASES,
            requested: 0.0,
            au2_m2_s4: None,
            prev_sent: 0.0,
            airborne: false,
            overloaded: false,
            guarded: (0.0, 0.0),
        }
    }
}

impl LqgState {
    /// Forget the estimate and the integral (at the start of `Active`).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// The state estimate.
    pub fn estimate(&self) -> &SVector<f64, NX> {
        &self.x
    }

    /// The stroke integral, m·s.
    pub fn integral_m_s(&self) -> f64 {
        self.z_m_s
    }

    /// The load estimate the feedback uses (low-passed), N.
    pub fn load_n(&self) -> f64 {
        self.load_lp_n.unwrap_or(self.x[LOAD_STATE])
    }

    /// The wheel acceleration's rms as the gain schedule sees it, m/s²
    /// (None: no schedule, or not started).
    pub fn wheel_accel_rms_m_s2(&self) -> Option<f64> {
        self.au2_m2_s4.map(f64::sqrt)
    }

    /// The feedback in use: the file's regulator, or the schedule's blend at
    /// the roughness envelope.
    pub fn feedback(&self, g: &LqgGains) -> Feedback {
        match (&g.schedule, self.au2_m2_s4) {
            (Some(s), Some(au2)) => {
                let (i, w) = s.position(au2);
                s.blend(i, w)
            }
            _ => g.nominal_feedback(),
        }
    }

    fn command(&self, g: &LqgGains) -> f64 {
        let f = self.feedback(g);
        let kd = f.k[(0, LOAD_STATE)];
        -(f.k * self.x)[(0, 0)] + kd * (self.x[LOAD_STATE] - self.load_n())
            - f.k_integral * self.z_m_s
            - f.k_previous * self.prev_sent
    }

    /// Move the schedule's envelope by one sample of the wheel acceleration.
    fn track_roughness(&mut self, g: &LqgGains, wheel_accel_m_s2: f64) {
        let Some(s) = &g.schedule else {
            return;
        };
        let nominal = s.wheel_accel_rms_m_s2[s.nominal];
        let prev = self.au2_m2_s4.unwrap_or(nominal * nominal);
        let sample = wheel_accel_m_s2 * wheel_accel_m_s2;
        let tau = if sample > prev {
            s.attack_s
        } else {
            s.release_s
        };
        self.au2_m2_s4 = Some(prev + g.dt_s / (tau + g.dt_s) * (sample - prev));
    }

    /// Correct the estimate with this period's measurements and return the
    /// requested spool.
    pub fn update(&mut self, g: &LqgGains, y: &LqgInput) -> f64 {
        let phase = if y.pressures_fresh {
            self.since_pressure = 0;
            0
        } else {
            self.since_pressure = self.since_pressure.saturating_add(1);
            self.since_pressure.min(g.pressure_every - 1)
        };
        if y.sensors_fresh {
            let meas = SVector::<f64, NY>::from([
                y.stroke_error_m,
                y.body_accel_m_s2,
                y.wheel_accel_m_s2,
                y.p_b_pa - g.p_b_op_pa,
                y.p_a_pa - g.p_a_op_pa,
            ]);
            let mut e = meas - g.c * self.x;
            if phase > 0 {
                for r in FIRST_PRESSURE_OUTPUT..NY {
                    e[r] = 0.0;
                }
            }
            self.x += g.l[phase] * e;
            self.track_roughness(g, y.wheel_accel_m_s2);
            if let Some(r) = &g.reflex {
                (self.airborne, self.overloaded) = r.judge(y.body_accel_m_s2, y.wheel_accel_m_s2);
                self.guarded = (y.stroke_error_m, y.body_accel_m_s2);
            }
        }
        let d = self.x[LOAD_STATE];
        self.load_lp_n = Some(match self.load_lp_n {
            Some(prev) if g.load_filter_s > 0.0 => {
                prev + g.dt_s / (g.load_filter_s + g.dt_s) * (d - prev)
            }
            _ => d,
        });
        self.requested = match &g.reflex {
            Some(r) => {
                let u = if self.reflex_active(r) {
                    r.spool
                } else if self.overloaded && self.below(r.overload_max_wheel_accel_rms_m_s2) {
                    self.command(g).max(r.overload_spool_min)
                } else {
                    self.command(g)
                };
                let (stroke_error_m, body_accel_m_s2) = self.guarded;
                r.guard(u, stroke_error_m, self.stroke_rate_m_s(), body_accel_m_s2)
            }
            None => self.command(g),
        };
        self.requested
    }

    /// The estimate's stroke rate (body velocity less wheel velocity;
    /// extending: positive), m/s.
    pub fn stroke_rate_m_s(&self) -> f64 {
        self.x[1] - self.x[3]
    }

    /// Whether the reflex has the valve this period: the tyre is off the
    /// road and the road is not rough (see [`Reflex`]).
    fn reflex_active(&self, r: &Reflex) -> bool {
        self.airborne && self.below(r.max_wheel_accel_rms_m_s2)
    }

    /// Whether the roughness envelope is below `max_m_s2` (always, without
    /// a schedule).
    fn below(&self, max_m_s2: f64) -> bool {
        self.wheel_accel_rms_m_s2().is_none_or(|rms| rms < max_m_s2)
    }

    /// Whether the lift-off reflex judged the tyre off the road at the last
    /// sample.
    pub fn airborne(&self) -> bool {
        self.airborne
    }

    /// Whether the reflex judged the tyre overloaded at the last sample.
    pub fn overloaded(&self) -> bool {
        self.overloaded
    }

    /// [`LqgState::commit`] without the stroke integral (which stays 0):
    /// the full car's ride term, whose levelling is the modal PIs'. The
    /// estimate predicts with the whole spool `sent`; the feedback of the
    /// previous command (`k_previous_command`) takes `own_share`, the part
    /// of `sent` that was this term's (sent minus the other terms' requests).
    /// With the whole of it, that feedback would repeat the levelling's and
    /// feed-forward's commands of the period before on top of this period's.
    pub fn commit_without_integral(&mut self, g: &LqgGains, sent: f64, own_share: f64) {
        self.z_m_s = 0.0;
        self.x = g.a * self.x + g.b * sent;
        self.prev_sent = own_share;
    }

    /// The command sent this period (after the supervisor): predict the next
    /// estimate with it and integrate the stroke, unless the command was
    /// limited and the integral would push further into the limit.
    pub fn commit(&mut self, g: &LqgGains, sent: f64) {
        let dz = g.dt_s * self.x[0];
        let limited = (sent - self.requested).abs() > 1e-12;
        // The integral's share of the command moves by −k_i·dz.
        let k_integral = self.feedback(g).k_integral;
        let pushes_into_limit = limited && (-k_integral * dz) * (self.requested - sent) > 0.0;
        if !pushes_into_limit {
            self.z_m_s = (self.z_m_s + dz).clamp(-g.integral_limit_m_s, g.integral_limit_m_s);
        }
        self.x = g.a * self.x + g.b * sent;
        self.prev_sent = sent;
    }

    /// New gains at a cycle boundary, bumpless: the estimate is kept (the
    /// states mean the same in every file of this format) and the integral
    /// is set so that the new gains request the same command as the old.
    pub fn retune(&mut self, old: &LqgGains, new: &LqgGains) {
        let before = self.command(old);
        let saved = self.z_m_s;
        self.z_m_s = 0.0;
        let feedback = self.command(new);
        self.z_m_s = saved;
        let new_k_integral = self.feedback(new).k_integral;
        self.z_m_s = if new_k_integral != 0.0 {
            ((feedback - before) / new_k_integral)
                .clamp(-new.integral_limit_m_s, new.integral_limit_m_s)
        } else {
            0.0
        };
        self.since_pressure = self.since_pressure.min(MAX_PHASES);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small valid file: a stable diagonal model, a filter that measures
    /// the stroke and the pressures, a regulator on the stroke.
    pub(crate) fn toml_text(a_diag: f64, k0: f64) -> String {
        let row = |i: usize, v: f64| {
            let r: Vec<String> = (0..NX)
                .map(|j| if i == j { format!("{v}") } else { "0.0".into() })
                .collect();
            format!("[{}]", r.join(", "))
        };
        let a: Vec<String> = (0..NX)
            .map(|i| row(i, if i == LOAD_STATE { 1.0 } else { a_diag }))
            .collect();
        let b: Vec<String> = (0..NX)
            .map(|i| if i == 0 { "0.001".into() } else { "0.0".into() })
            .collect();
        let c: Vec<String> = (0..NY)
            .map(|r| {
                let col = match r {
                    0 => 0,
                    1 => 1,
                    2 => 3,
                    3 => 4,
                    _ => LOAD_STATE,
                };
                row(col, 1.0)
            })
            .collect();
        let l_row = |i: usize| {
            let v: Vec<String> = (0..NY)
                .map(|r| {
                    let col = [0, 1, 3, 4, LOAD_STATE][r];
                    if col == i {
                        "0.5".into()
                    } else {
                        "0.0".into()
                    }
                })
                .collect();
            format!("[{}]", v.join(", "))
        };
        let l1: Vec<String> = (0..NX).map(l_row).collect();
        let l = format!("[{}]", l1.join(", "));
        let names = |n: &[&str]| {
            n.iter()
                .map(|s| format!("{s:?}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let k: Vec<String> = (0..NX)
            .map(|i| {
                if i == 0 {
                    format!("{k0}")
                } else {
                    "0.0".into()
                }
            })
            .collect();
        format!(
            "format = \"hps-lqg/1\"\ndt_s = 0.001\npressure_every = 2\n\
             p_b_op_pa = 68e5\np_a_op_pa = 15e5\nstates = [{}]\noutputs = [{}]\n\
             [design]\nrho_wk = 1.0\n\
             [model]\na = [{}]\nb = [{}]\nc = [{}]\n\
             [estimator]\nl = [{l}, {l}]\n\
             [regulator]\nk = [{}]\nk_integral = 2.0\nintegral_limit_m_s = 0.1\n",
            names(&STATE_NAMES),
            names(&OUTPUT_NAMES),
            a.join(", "),
            b.join(", "),
            c.join(", "),
            k.join(", "),
        )
    }

    #[test]
    fn a_valid_file_loads() {
        let g = LqgGains::from_toml_str(&toml_text(0.9, 10.0), "t.toml").unwrap();
        assert_eq!(g.pressure_every, 2);
        assert_eq!(g.k[(0, 0)], 10.0);
        assert_eq!(g.design["rho_wk"], 1.0);
    }

    #[test]
    fn bad_files_are_refused_with_the_reason() {
        let ok = toml_text(0.9, 10.0);
        let cases = [
            (ok.replace("hps-lqg/1", "hps-lqg/9"), "format"),
            (
                ok.replace("\"stroke_m\", \"body_velocity", "\"x\", \"body_velocity"),
                "states",
            ),
            (
                ok.replace("pressure_every = 2", "pressure_every = 3"),
                "one per phase",
            ),
            (
                ok.replace("pressure_every = 2", "pressure_every = 0"),
                "pressure_every",
            ),
            (ok.replace("dt_s = 0.001", "dt_s = -1"), "dt_s"),
            (
                ok.replace("k_integral = 2.0", "k_integral = nan"),
                "k_integral",
            ),
            (ok.replace("b = [0.001, ", "b = [0.001, 1.0, "), "model.b"),
            (ok.replace("rho_wk = 1.0", "rho_wk = inf"), "design.rho_wk"),
            (
                ok.replace("[regulator]", "[regulator]\nextra = 1"),
                "unknown field",
            ),
        ];
        for (text, want) in cases {
            let e = LqgGains::from_toml_str(&text, "g.toml")
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("g.toml: "), "{e}");
            assert!(e.contains(want), "{want:?} not in {e}");
        }
    }

    #[test]
    fn unstable_designs_are_refused() {
        // A model pole outside the unit circle the regulator does not move.
        let e = LqgGains::from_toml_str(&toml_text(1.01, 10.0), "g.toml").unwrap_err();
        assert!(
            matches!(&e, LqgError::Unstable { what, radius, .. }
                if what.contains("regulator") && *radius > 1.0),
            "{e}"
        );
        // A regulator gain that pushes the stroke pole out: 0.9 − 0.001·k < −1.
        let e = LqgGains::from_toml_str(&toml_text(0.9, 2500.0), "g.toml").unwrap_err();
        assert!(matches!(e, LqgError::Unstable { .. }), "{e}");
    }

    #[test]
    fn the_filter_follows_its_measurements_and_feeds_back() {
        let g = LqgGains::from_toml_str(&toml_text(0.9, 10.0), "t.toml").unwrap();
        let mut s = LqgState::default();
        let y = LqgInput {
            stroke_error_m: 0.01,
            sensors_fresh: true,
            p_b_pa: 68e5,
            p_a_pa: 15e5,
            ..LqgInput::default()
        };
        let u = s.update(&g, &y);
        assert!((s.estimate()[0] - 0.005).abs() < 1e-15);
        assert!((u + 10.0 * 0.005).abs() < 1e-15, "{u}");
        s.commit(&g, u);
        // x⁺ = 0.9·0.005 + 0.001·u; z = dt·0.005.
        assert!((s.estimate()[0] - (0.9 * 0.005 + 0.001 * u)).abs() < 1e-15);
        assert!((s.integral_m_s() - 5e-6).abs() < 1e-18);
        // A stale pressure is not used: only a fresh one moves the pressure state.
        let mut y2 = y;
        y2.p_b_pa = 69e5;
        s.update(&g, &y2);
        assert_eq!(s.estimate()[4], 0.0);
        y2.pressures_fresh = true;
        s.update(&g, &y2);
        assert!((s.estimate()[4] - 0.5e5).abs() < 1e-6);
        // No fresh sample: no correction.
        let before = *s.estimate();
        let y3 = LqgInput {
            stroke_error_m: 1.0,
            ..LqgInput::default()
        };
        s.update(&g, &y3);
        assert_eq!(*s.estimate(), before);
    }

    #[test]
    fn the_integral_holds_while_limited_in_its_direction() {
        let g = LqgGains::from_toml_str(&toml_text(0.9, 10.0), "t.toml").unwrap();
        let mut s = LqgState::default();
        let y = LqgInput {
            stroke_error_m: 0.01,
            sensors_fresh: true,
            ..LqgInput::default()
        };
        let u = s.update(&g, &y);
        assert!(u < 0.0);
        // Limited to less than requested: the integral (which makes u more
        // negative for a positive stroke) holds.
        s.commit(&g, u * 0.5);
        assert_eq!(s.integral_m_s(), 0.0);
        // Unlimited: it integrates.
        let u = s.update(&g, &y);
        s.commit(&g, u);
        assert!(s.integral_m_s() > 0.0);
    }

    #[test]
    fn retune_is_bumpless() {
        let g1 = LqgGains::from_toml_str(&toml_text(0.9, 10.0), "t.toml").unwrap();
        let g2 = LqgGains::from_toml_str(&toml_text(0.9, 20.0), "t.toml").unwrap();
        let mut s = LqgState::default();
        let y = LqgInput {
            stroke_error_m: 0.01,
            sensors_fresh: true,
            ..LqgInput::default()
        };
        for _ in 0..50 {
            let u = s.update(&g1, &y);
            s.commit(&g1, u);
        }
        let before = s.command(&g1);
        s.retune(&g1, &g2);
        assert!((s.command(&g2) - before).abs() < 1e-12);
    }

    /// `toml_text` with a schedule: the nominal regulator at 10 m/s², a
    /// second one (stroke gain `k0_rough`) at 40 m/s².
    fn scheduled_text(k0: f64, k0_rough: f64, extra: &str) -> String {
        let k: Vec<String> = (0..NX)
            .map(|i| {
                if i == 0 {
                    format!("{k0_rough}")
                } else {
                    "0.0".into()
                }
            })
            .collect();
        format!(
            "{}\n[schedule]\nattack_s = 0.01\nrelease_s = 1.0\n\
             nominal_wheel_accel_rms_m_s2 = 10.0\n{extra}\n\
             [[schedule.point]]\nwheel_accel_rms_m_s2 = 40.0\nk = [{}]\nk_integral = 4.0\n\
             design = {{ rho_dtl = 50.0 }}\n",
            toml_text(0.9, k0),
            k.join(", ")
        )
    }

    #[test]
    fn a_schedule_loads_sorted_with_its_nominal_regulator() {
        let g = LqgGains::from_toml_str(&scheduled_text(10.0, 30.0, ""), "s.toml").unwrap();
        let s = g.schedule.unwrap();
        assert_eq!(s.len, 2);
        assert_eq!(s.nominal, 0);
        assert_eq!(s.wheel_accel_rms_m_s2[..2], [10.0, 40.0]);
        assert_eq!((s.k[0][(0, 0)], s.k_integral[0]), (10.0, 2.0));
        assert_eq!((s.k[1][(0, 0)], s.k_integral[1]), (30.0, 4.0));
        assert_eq!(g.schedule_design[1]["rho_dtl"], 50.0);
        // The blend is linear in the logarithm of the rms: at the
        // geometric mean (20 m/s²) halfway, clamped beyond the ends.
        let (i, w) = s.position(400.0);
        assert_eq!(i, 0);
        assert!((w - 0.5).abs() < 1e-12, "{w}");
        assert_eq!(s.position(1.0), (0, 0.0));
        assert_eq!(s.position(1e6), (0, 1.0));
        let f = s.blend(0, 0.5);
        assert_eq!((f.k[(0, 0)], f.k_integral), (20.0, 3.0));
    }

    #[test]
    fn bad_schedules_are_refused_with_the_reason() {
        let dup = "[[schedule.point]]\nwheel_accel_rms_m_s2 = 10.0\nk = [1.0]\nk_integral = 1.0\n";
        let cases = [
            (
                scheduled_text(10.0, 30.0, "").replace("attack_s = 0.01", "attack_s = -1"),
                "schedule.attack_s",
            ),
            (
                scheduled_text(10.0, 30.0, "").replace(
                    "nominal_wheel_accel_rms_m_s2 = 10.0",
                    "nominal_wheel_accel_rms_m_s2 = 40.0",
                ),
                "two regulators at wheel_accel_rms_m_s2 = 40",
            ),
            (
                scheduled_text(10.0, 30.0, "")
                    .replace("wheel_accel_rms_m_s2 = 40.0", "wheel_accel_rms_m_s2 = 0.0"),
                "schedule.point[0].wheel_accel_rms_m_s2",
            ),
            (
                scheduled_text(10.0, 30.0, "").replace("k_integral = 4.0", "k_integral = inf"),
                "schedule.point[0].k_integral",
            ),
            (
                scheduled_text(10.0, 30.0, "").replace("rho_dtl = 50.0", "rho_dtl = nan"),
                "schedule.point[0].design.rho_dtl",
            ),
            (
                format!("{}{dup}", scheduled_text(10.0, 30.0, "")),
                "schedule.point[1].k",
            ),
            (
                format!("{}{dup}{dup}{dup}", scheduled_text(10.0, 30.0, "")),
                "4 points, must be 1 to 3",
            ),
        ];
        for (text, want) in cases {
            let e = LqgGains::from_toml_str(&text, "g.toml")
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("g.toml: "), "{e}");
            assert!(e.contains(want), "{want:?} not in {e}");
        }
        // A scheduled regulator that destabilises the loop: 0.9 − 0.001·k < −1.
        let e = LqgGains::from_toml_str(&scheduled_text(10.0, 2500.0, ""), "g.toml").unwrap_err();
        assert!(
            matches!(&e, LqgError::Unstable { what, .. } if what.contains("scheduled regulator at 40")),
            "{e}"
        );
    }

    #[test]
    fn the_schedule_follows_the_roughness_envelope() {
        let g = LqgGains::from_toml_str(&scheduled_text(10.0, 30.0, ""), "s.toml").unwrap();
        let plain = LqgGains::from_toml_str(&toml_text(0.9, 10.0), "t.toml").unwrap();
        let mut s = LqgState::default();
        // Before any sample: the nominal regulator.
        assert_eq!(s.feedback(&g), g.nominal_feedback());
        assert_eq!(s.wheel_accel_rms_m_s2(), None);
        let mut y = LqgInput {
            sensors_fresh: true,
            wheel_accel_m_s2: 80.0,
            ..LqgInput::default()
        };
        // A rough road: the envelope rises with the 10 ms attack, to the
        // rough regulator (clamped at the last point).
        for _ in 0..200 {
            let u = s.update(&g, &y);
            s.commit(&g, u);
        }
        let rms = s.wheel_accel_rms_m_s2().unwrap();
        assert!((rms - 80.0).abs() < 0.1, "{rms}");
        assert_eq!(s.feedback(&g).k[(0, 0)], 30.0);
        // Smooth again: it falls with the 1 s release, not at once.
        y.wheel_accel_m_s2 = 0.0;
        for _ in 0..100 {
            let u = s.update(&g, &y);
            s.commit(&g, u);
        }
        let rms = s.wheel_accel_rms_m_s2().unwrap();
        assert!(rms > 70.0 && rms < 80.0, "{rms}");
        for _ in 0..10_000 {
            let u = s.update(&g, &y);
            s.commit(&g, u);
        }
        assert_eq!(s.feedback(&g).k[(0, 0)], 10.0);
        // Without a schedule the envelope is not kept.
        let mut p = LqgState::default();
        p.update(&plain, &y);
        assert_eq!(p.wheel_accel_rms_m_s2(), None);
    }

    const REFLEX: &str = "\n[reflex]\nsprung_mass_kg = 300.0\nunsprung_mass_kg = 40.0\n\
         g_m_s2 = 9.81\nliftoff_load_share = 0.05\nspool = -0.5\n";

    #[test]
    fn the_reflex_judges_lift_off_by_the_tyre_load_of_the_two_accelerometers() {
        let g = LqgGains::from_toml_str(&(toml_text(0.9, 10.0) + REFLEX), "r.toml").unwrap();
        let r = g.reflex.unwrap();
        assert_eq!(r.max_wheel_accel_rms_m_s2, f64::INFINITY);
        // At rest the tyre carries (300 + 40)·9.81 = 3335 N.
        assert!(!r.airborne(0.0, 0.0));
        // Body and wheel falling freely: no load at all.
        assert!(r.airborne(-9.81, -9.81));
        // 5 % of 3335 N is 166.8 N: the body at −9.81 carries nothing, the
        // wheel's 40 kg at a_u = −5.64 carries 166.8 N, just at the edge.
        assert!(!r.airborne(-9.81, -5.6));
        assert!(r.airborne(-9.81, -5.7));
        // A hard push of the body up, the wheel falling: still loaded.
        assert!(!r.airborne(5.0, -30.0));
    }

    #[test]
    fn the_reflex_has_the_valve_while_the_tyre_is_off_and_the_road_not_rough() {
        let g = LqgGains::from_toml_str(&(toml_text(0.9, 10.0) + REFLEX), "r.toml").unwrap();
        let plain = LqgGains::from_toml_str(&toml_text(0.9, 10.0), "t.toml").unwrap();
        let on_road = LqgInput {
            stroke_error_m: 0.01,
            sensors_fresh: true,
            p_b_pa: 68e5,
            p_a_pa: 15e5,
            ..LqgInput::default()
        };
        let off = LqgInput {
            body_accel_m_s2: -9.81,
            wheel_accel_m_s2: -9.81,
            ..on_road
        };
        let (mut s, mut p) = (LqgState::default(), LqgState::default());
        // On the road the reflex's file commands what the plain one does.
        for _ in 0..5 {
            let (u, v) = (s.update(&g, &on_road), p.update(&plain, &on_road));
            assert_eq!(u, v);
            assert!(!s.airborne());
            s.commit(&g, u);
            p.commit(&plain, v);
        }
        // Off the road: the reflex's spool; the estimate and the integral
        // carry on with the command sent.
        let z = s.integral_m_s();
        let u = s.update(&g, &off);
        assert!(s.airborne());
        assert_eq!(u, -0.5);
        s.commit(&g, u);
        assert!(s.integral_m_s() != z);
        // A period without a fresh sample keeps the judgement.
        let stale = LqgInput {
            sensors_fresh: false,
            ..on_road
        };
        assert_eq!(s.update(&g, &stale), -0.5);
        s.commit(&g, -0.5);
        // Back on the road: the regulator again.
        let u = s.update(&g, &on_road);
        assert!(!s.airborne() && u != -0.5, "{u}");
        // With a schedule, off at and above max_wheel_accel_rms_m_s2.
        let gated = scheduled_text(10.0, 30.0, "") + REFLEX + "max_wheel_accel_rms_m_s2 = 20.0\n";
        let g = LqgGains::from_toml_str(&gated, "r.toml").unwrap();
        let mut s = LqgState::default();
        let u = s.update(&g, &off);
        assert_eq!(u, -0.5, "smooth (the nominal 10 m/s²)");
        s.commit(&g, u);
        let rough = LqgInput {
            wheel_accel_m_s2: 80.0,
            ..on_road
        };
        for _ in 0..200 {
            let u = s.update(&g, &rough);
            s.commit(&g, u);
        }
        let u = s.update(&g, &off);
        assert!(s.airborne() && u != -0.5, "rough: the regulator ({u})");
    }

    #[test]
    fn the_overload_floor_holds_the_command_up_while_the_tyre_is_compressed_hard() {
        const FLOOR: &str = "overload_load_share = 1.5\noverload_spool_min = 0.1\n";
        let g =
            LqgGains::from_toml_str(&(toml_text(0.9, 10.0) + REFLEX + FLOOR), "f.toml").unwrap();
        let plain = LqgGains::from_toml_str(&(toml_text(0.9, 10.0) + REFLEX), "r.toml").unwrap();
        let r = g.reflex.unwrap();
        // The Newton estimate: 1.72 of the static load with the wheel at
        // 60 m/s² up, 1.49 at 41.
        assert!(r.overloaded(0.0, 60.0) && !r.overloaded(0.0, 41.0));
        assert!(
            !plain.reflex.unwrap().overloaded(0.0, 1e3),
            "no floor: never"
        );
        let y = |stroke_error_m: f64, wheel_accel_m_s2: f64| LqgInput {
            stroke_error_m,
            wheel_accel_m_s2,
            sensors_fresh: true,
            p_b_pa: 68e5,
            p_a_pa: 15e5,
            ..LqgInput::default()
        };
        // Whatever the regulator asks below the floor while overloaded is
        // raised to it; above it, and while not overloaded, it is the
        // regulator's own (the same state, the file without the floor).
        let mut s = LqgState::default();
        let mut raised = 0;
        for i in 0..400 {
            let a_u = if (i / 20) % 2 == 1 { 60.0 } else { 0.0 };
            let input = y(if i < 200 { 0.01 } else { -0.01 }, a_u);
            let own = {
                let mut c = s;
                c.update(&plain, &input)
            };
            let u = s.update(&g, &input);
            assert_eq!(s.overloaded(), a_u > 0.0);
            if s.overloaded() {
                assert_eq!(u, own.max(0.1), "period {i}");
                raised += usize::from(own < 0.1);
            } else {
                assert_eq!(u, own, "period {i}");
            }
            s.commit(&g, u);
        }
        assert!(raised > 20, "the floor acted in {raised} periods");
        // With a schedule, off at and above max_wheel_accel_rms_m_s2, as the
        // lift-off reflex.
        let gated =
            scheduled_text(10.0, 30.0, "") + REFLEX + FLOOR + "max_wheel_accel_rms_m_s2 = 20.0\n";
        let g = LqgGains::from_toml_str(&gated, "r.toml").unwrap();
        let mut s = LqgState::default();
        for _ in 0..300 {
            let u = s.update(&g, &y(0.0, 80.0));
            s.commit(&g, u);
        }
        assert!(s.wheel_accel_rms_m_s2().unwrap() > 20.0);
        let mut ungated = g.clone();
        ungated.reflex = plain.reflex;
        assert!(s.overloaded());
        let mut below = 0;
        for e in [0.01, -0.01] {
            let own = {
                let mut c = s;
                c.update(&ungated, &y(e, 80.0))
            };
            let mut c = s;
            assert_eq!(c.update(&g, &y(e, 80.0)), own, "rough: the regulator");
            below += usize::from(own < 0.1);
        }
        assert!(below > 0, "a command the floor would have raised");
        // Its own gate: `inf`, on every road (the lift-off reflex still
        // gated at 20).
        let everywhere = LqgGains::from_toml_str(
            &(gated.clone() + "overload_max_wheel_accel_rms_m_s2 = inf\n"),
            "r.toml",
        )
        .unwrap();
        let r = everywhere.reflex.unwrap();
        assert_eq!(
            (
                r.max_wheel_accel_rms_m_s2,
                r.overload_max_wheel_accel_rms_m_s2
            ),
            (20.0, f64::INFINITY)
        );
        assert_eq!(g.reflex.unwrap().overload_max_wheel_accel_rms_m_s2, 20.0);
        for e in [0.01, -0.01] {
            let own = {
                let mut c = s;
                c.update(&ungated, &y(e, 80.0))
            };
            let mut c = s;
            assert_eq!(
                c.update(&everywhere, &y(e, 80.0)),
                own.max(0.1),
                "rough, ungated"
            );
        }
    }

    const GUARDS: &str = "rebound_stop_stroke_m = 0.05\nrebound_stop_spool_max = 0.0\n\
         peak_body_accel_m_s2 = 6.0\npeak_spool = 0.6\n";

    #[test]
    fn the_guards_bound_the_command_at_the_rebound_stop_and_at_the_bodys_peaks() {
        let g =
            LqgGains::from_toml_str(&(toml_text(0.9, 10.0) + REFLEX + GUARDS), "g.toml").unwrap();
        let r = g.reflex.unwrap();
        // The rebound stop: above 50 mm and extending, nothing above 0.
        assert_eq!(r.guard(0.7, 0.06, 0.3, 0.0), 0.0);
        assert_eq!(r.guard(-0.4, 0.06, 0.3, 0.0), -0.4);
        assert_eq!(r.guard(0.7, 0.06, -0.3, 0.0), 0.7, "closing: free");
        assert_eq!(r.guard(0.7, 0.04, 0.3, 0.0), 0.7, "below 50 mm: free");
        // The peaks: pulled down beyond 6 m/s², at least 0.6 up; pushed up,
        // at least 0.6 down; within ±6, free.
        assert_eq!(r.guard(-0.3, 0.0, 0.0, -6.5), 0.6);
        assert_eq!(r.guard(0.9, 0.0, 0.0, -6.5), 0.9);
        assert_eq!(r.guard(0.3, 0.0, 0.0, 6.5), -0.6);
        assert_eq!(r.guard(-0.9, 0.0, 0.0, 6.5), -0.9);
        assert_eq!(r.guard(-0.3, 0.0, 0.0, -5.9), -0.3);
        assert_eq!(r.guard(0.3, 0.0, 0.0, 5.9), 0.3);
        // Both: the rebound stop has the last word (the peak guard's 0.6
        // would drive the strut into its stop).
        assert_eq!(r.guard(0.7, 0.06, 0.3, -7.0), 0.0);
        assert_eq!(r.guard(-0.7, 0.06, 0.3, -7.0), 0.0);
        assert_eq!(r.guard(-0.7, 0.04, 0.3, -7.0), 0.6);
        // Without them (the reflex alone) nothing is bounded.
        let plain = LqgGains::from_toml_str(&(toml_text(0.9, 10.0) + REFLEX), "r.toml").unwrap();
        let p = plain.reflex.unwrap();
        assert_eq!(
            (p.rebound_stop_stroke_m, p.peak_body_accel_m_s2),
            (f64::INFINITY, f64::INFINITY)
        );
        assert_eq!(p.guard(0.7, 0.08, 1.0, -50.0), 0.7);
        // In the cycle: the regulator's command (the same state, the file
        // without the guards) through the guard, on the sample's stroke and
        // acceleration and the estimate's stroke rate.
        let mut s = LqgState::default();
        let mut bounded = 0;
        for i in 0..400 {
            let y = LqgInput {
                stroke_error_m: 0.07 * ((i as f64) * 0.05).sin(),
                body_accel_m_s2: 9.0 * ((i as f64) * 0.031).sin(),
                sensors_fresh: true,
                p_b_pa: 68e5,
                p_a_pa: 15e5,
                ..LqgInput::default()
            };
            let own = {
                let mut c = s;
                c.update(&plain, &y)
            };
            let u = s.update(&g, &y);
            let want = r.guard(
                own,
                y.stroke_error_m,
                s.stroke_rate_m_s(),
                y.body_accel_m_s2,
            );
            assert_eq!(u, want, "period {i}");
            bounded += usize::from(u != own);
            s.commit(&g, u);
        }
        assert!(bounded > 20, "the guards acted in {bounded} periods");
        // A stale period keeps the last sample's judgement.
        let stale = LqgInput {
            sensors_fresh: false,
            body_accel_m_s2: 0.0,
            ..LqgInput::default()
        };
        let mut c = s;
        let pulled = LqgInput {
            body_accel_m_s2: -8.0,
            sensors_fresh: true,
            p_b_pa: 68e5,
            p_a_pa: 15e5,
            ..LqgInput::default()
        };
        assert!(c.update(&g, &pulled) >= 0.6);
        c.commit(&g, 0.6);
        assert!(c.update(&g, &stale) >= 0.6);
    }

    #[test]
    fn bad_reflexes_are_refused_and_a_reload_takes_the_reflex() {
        let ok = toml_text(0.9, 10.0) + REFLEX;
        for (text, want) in [
            (ok.replace("spool = -0.5", "spool = -1.5"), "reflex.spool"),
            (
                ok.replace("liftoff_load_share = 0.05", "liftoff_load_share = 1.0"),
                "reflex.liftoff_load_share",
            ),
            (
                ok.replace("sprung_mass_kg = 300.0", "sprung_mass_kg = 0.0"),
                "reflex.sprung_mass_kg",
            ),
            (ok.replace("g_m_s2 = 9.81", "g_m_s2 = nan"), "reflex.g_m_s2"),
            (
                ok.clone() + "max_wheel_accel_rms_m_s2 = -1.0\n",
                "reflex.max_wheel_accel_rms_m_s2",
            ),
            (
                ok.replace("spool = -0.5", "spool = -0.5\nextra = 1"),
                "unknown field",
            ),
            (ok.replace("spool = -0.5\n", ""), "spool"),
            (
                ok.clone() + "overload_load_share = 0.9\noverload_spool_min = 0.1\n",
                "reflex.overload_load_share = 0.9",
            ),
            (
                ok.clone() + "overload_load_share = 1.5\noverload_spool_min = 1.5\n",
                "reflex.overload_spool_min = 1.5",
            ),
            (ok.clone() + "overload_load_share = 1.5\n", "go together"),
            (ok.clone() + "overload_spool_min = 0.1\n", "go together"),
            (
                ok.clone() + "overload_max_wheel_accel_rms_m_s2 = 0.0\n",
                "reflex.overload_max_wheel_accel_rms_m_s2 = 0",
            ),
            (
                ok.clone() + "rebound_stop_stroke_m = 0.05\n",
                "reflex.rebound_stop_stroke_m and reflex.rebound_stop_spool_max go together",
            ),
            (
                ok.clone() + "peak_spool = 0.5\n",
                "reflex.peak_body_accel_m_s2 and reflex.peak_spool go together",
            ),
            (
                ok.clone() + &GUARDS.replace("stroke_m = 0.05", "stroke_m = -0.01"),
                "reflex.rebound_stop_stroke_m = -0.01",
            ),
            (
                ok.clone() + &GUARDS.replace("spool_max = 0.0", "spool_max = 1.5"),
                "reflex.rebound_stop_spool_max = 1.5",
            ),
            (
                ok.clone() + &GUARDS.replace("accel_m_s2 = 6.0", "accel_m_s2 = nan"),
                "reflex.peak_body_accel_m_s2 = NaN",
            ),
            (
                ok.clone() + &GUARDS.replace("peak_spool = 0.6", "peak_spool = -0.2"),
                "reflex.peak_spool = -0.2",
            ),
        ] {
            let e = LqgGains::from_toml_str(&text, "g.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{want:?} not in {e}");
        }
        let mut g = LqgGains::from_toml_str(&toml_text(0.9, 10.0), "t.toml").unwrap();
        let with = LqgGains::from_toml_str(&ok, "r.toml").unwrap();
        g.copy_numbers_from(&with);
        assert_eq!(g.reflex, with.reflex);
        // The check on load is the reflex's own, for the design tool too.
        let r = with.reflex.unwrap();
        assert!(r.check("r").is_ok());
        let e = Reflex { spool: 2.0, ..r }
            .check("r")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("r: reflex.spool = 2"), "{e}");
    }

    #[test]
    fn retune_to_a_schedule_is_bumpless() {
        let g1 = LqgGains::from_toml_str(&toml_text(0.9, 10.0), "t.toml").unwrap();
        let g2 = LqgGains::from_toml_str(&scheduled_text(10.0, 30.0, ""), "s.toml").unwrap();
        let mut s = LqgState::default();
        let y = LqgInput {
            stroke_error_m: 0.01,
            wheel_accel_m_s2: 40.0,
            sensors_fresh: true,
            ..LqgInput::default()
        };
        for _ in 0..50 {
            let u = s.update(&g2, &y);
            s.commit(&g2, u);
        }
        let before = s.command(&g2);
        s.retune(&g2, &g1);
        assert!((s.command(&g1) - before).abs() < 1e-12);
        let before = s.command(&g1);
        s.retune(&g1, &g2);
        assert!((s.command(&g2) - before).abs() < 1e-12);
    }

    #[test]
    fn the_previous_command_is_fed_back_and_checked() {
        let text = toml_text(0.9, 10.0).replace(
            "k_integral = 2.0",
            "k_integral = 2.0\nk_previous_command = -0.5",
        );
        let g = LqgGains::from_toml_str(&text, "t.toml").unwrap();
        assert_eq!(g.k_previous, -0.5);
        let mut s = LqgState::default();
        let y = LqgInput {
            sensors_fresh: true,
            ..LqgInput::default()
        };
        // Nothing measured: the command is −k_p times the one sent before.
        assert_eq!(s.update(&g, &y), 0.0);
        s.commit(&g, 0.4);
        let u = s.update(&g, &y);
        assert!(
            (u - (0.5 * 0.4 - 10.0 * s.estimate()[0])).abs() < 1e-12,
            "{u}"
        );
        // The full car's ride term: the estimate predicts with the whole
        // spool sent, the feedback takes the term's own share of it.
        let mut whole = LqgState::default();
        let mut share = LqgState::default();
        whole.update(&g, &y);
        share.update(&g, &y);
        whole.commit_without_integral(&g, 0.4, 0.4);
        share.commit_without_integral(&g, 0.4, 0.1);
        assert_eq!(whole.estimate(), share.estimate());
        let (uw, us) = (whole.update(&g, &y), share.update(&g, &y));
        assert!((uw - us - 0.5 * (0.4 - 0.1)).abs() < 1e-12, "{uw} {us}");
        // |k_p| > 1 alone makes the command grow each period: refused.
        let bad = toml_text(0.9, 0.0).replace(
            "k_integral = 2.0",
            "k_integral = 0.0\nk_previous_command = -1.5",
        );
        let e = LqgGains::from_toml_str(&bad, "g.toml").unwrap_err();
        assert!(matches!(e, LqgError::Unstable { .. }), "{e}");
        let nan = text.replace("k_previous_command = -0.5", "k_previous_command = nan");
        let e = LqgGains::from_toml_str(&nan, "g.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("regulator.k_previous_command"), "{e}");
    }

    #[test]
    fn eigenvalues_that_do_not_converge_give_nan_not_a_hang() {
        // 19 decoupled poles at 0.9, the first fed to a last state whose
        // column is empty: nalgebra's unbounded Schur iteration never ended
        // on this (a file could hang hpsd at load); bounded, it answers.
        let n = 20;
        let mut m = DMatrix::<f64>::zeros(n, n);
        for i in 0..n - 1 {
            m[(i, i)] = 0.9;
        }
        m[(0, 0)] = 0.87;
        m[(0, n - 2)] = -0.004;
        m[(n - 2, 0)] = 0.001;
        m[(n - 2, n - 2)] = 1.0;
        m[(n - 1, 0)] = -30.0;
        m[(n - 1, n - 2)] = -4.0;
        let r = spectral_radius(&m);
        assert!(r.is_nan() || (0.0..2.0).contains(&r), "{r}");
    }
}
