//! The supervisor: owns the fail-safe. Pure state machine, time passed in.
//!
//! States: `Init` (start-up: no valid sensor data yet, or fewer than
//! `resume_valid_frames` fresh ones) → `Active` → `FailSafe` (sensor data
//! stale or invalid) → `Active` again once valid frames resume, and
//! `Stopping` at shutdown.
//!
//! Start-up: the first update starts a grace of `startup_grace_s`. Until the
//! first valid frame has arrived within it, the state is `Init` and the
//! missing data is no fault (the sensors and the bus start at their own pace);
//! while fresh valid frames count up to `resume_valid_frames` the state stays
//! `Init` too, so a normal start is `Init → Active` with no fail-safe and no
//! timeout on record. Nothing at all after the grace, or data that stops
//! again before `Active`, is `FailSafe` with the timeout as at any other
//! time. The valve is neutral throughout `Init`. Every valve command passes through
//! [`Supervisor::gate`]: outside `Active` it is the neutral spool with mode
//! `Neutral`, inside it is clamped to the configured limit.
//!
//! Freshness rule: a command is held by the valve until the next one, one
//! control period later plus however late that cycle wakes up. The supervisor
//! only drives the valve if the data it used will still be younger than the
//! timeout when the command is replaced:
//! `age + period + wake_margin <= timeout`, where `wake_margin_s` is the
//! wake-up lateness the cycle is allowed. The valve is therefore never driven
//! on data older than `sensor_timeout_s` unless a cycle is later than that.
use crate::protocol::{ControllerState, Faults, ValveCommand, ValveMode};

/// How far beyond the measured time between two cycles the whole periods
/// counted for it may go, in periods ([`Supervisor::in_whole_periods_s`]):
/// more than any jitter of the cycle's wake-up, far less than a period.
pub const JITTER_ALLOWANCE: f64 = 0.1;

/// Supervisor tuning. All times in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorConfig {
    /// Control period, s.
    pub period_s: f64,
    /// Longest age of the last valid sensor frame at which the valve may still
    /// be driven, s.
    pub sensor_timeout_s: f64,
    /// Wake-up lateness of the cycle the freshness rule allows for, s.
    pub wake_margin_s: f64,
    /// Consecutive valid sensor frames needed to leave `FailSafe`.
    pub resume_valid_frames: u32,
    /// Largest spool command magnitude the supervisor lets through, (0, 1].
    pub spool_limit: f64,
    /// Largest rate of change of an active spool command, 1/s (0 = none).
    /// Going to neutral is never rate limited. Counted in whole control
    /// periods ([`Supervisor::gate`]).
    pub spool_rate_limit_per_s: f64,
    /// Time from the first update during which missing sensor data is not
    /// yet a fault (the state stays `Init`), s, ≥ 0.
    pub startup_grace_s: f64,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            period_s: 1e-3,
            sensor_timeout_s: 0.020,
            wake_margin_s: 0.002,
            resume_valid_frames: 3,
            spool_limit: 1.0,
            spool_rate_limit_per_s: 200.0,
            startup_grace_s: 1.0,
        }
    }
}

/// What the supervisor judges the sensor input by, at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorHealth {
    /// Receive time of the last valid sensor frame, s (None: never).
    pub last_valid_s: Option<f64>,
    /// Valid sensor frames received in a row since the last invalid one.
    pub consecutive_valid: u32,
    /// The most recent sensor frame was rejected (E2E, length, valid bits).
    pub last_invalid: bool,
}

/// The fail-safe state machine.
#[derive(Debug, Clone)]
pub struct Supervisor {
    cfg: SupervisorConfig,
    state: ControllerState,
    faults: Faults,
    last_spool: f64,
    /// Time of the first update, s: the start of the start-up grace.
    start_s: Option<f64>,
}

impl Supervisor {
    /// Starts in `Init`, valve neutral.
    pub fn new(cfg: SupervisorConfig) -> Self {
        Self {
            cfg,
            state: ControllerState::Init,
            faults: Faults::default(),
            last_spool: 0.0,
            start_s: None,
        }
    }

    /// New tuning from the next update on; the state and the faults stay.
    pub fn set_config(&mut self, cfg: SupervisorConfig) {
        self.cfg = cfg;
    }

    /// Current state.
    pub fn state(&self) -> ControllerState {
        self.state
    }

    /// Sensor faults found by the last update.
    pub fn faults(&self) -> Faults {
        self.faults
    }

    /// Whether data received at `last_valid_s` may still drive the valve at `now_s`.
    pub fn is_fresh(&self, now_s: f64, last_valid_s: Option<f64>) -> bool {
        match last_valid_s {
            Some(t) => {
                now_s - t + self.cfg.period_s + self.cfg.wake_margin_s <= self.cfg.sensor_timeout_s
            }
            None => false,
        }
    }

    /// Whether `now_s` is within the start-up grace (counted from the first
    /// update; before any update, every instant is).
    pub fn within_startup_grace(&self, now_s: f64) -> bool {
        self.start_s
            .is_none_or(|t0| now_s - t0 < self.cfg.startup_grace_s)
    }

    /// Re-evaluate the state at `now_s`. Returns the new state.
    pub fn update(&mut self, now_s: f64, h: &SensorHealth) -> ControllerState {
        if self.state == ControllerState::Stopping {
            return self.state;
        }
        if self.start_s.is_none() {
            self.start_s = Some(now_s);
        }
        let fresh = self.is_fresh(now_s, h.last_valid_s);
        // Start-up: nothing received yet, within the grace: not a timeout.
        let waiting = self.state == ControllerState::Init
            && h.last_valid_s.is_none()
            && self.within_startup_grace(now_s);
        let mut faults = Faults::default();
        if !fresh && !waiting {
            faults.insert(Faults::SENSOR_TIMEOUT);
        }
        if h.last_invalid {
            faults.insert(Faults::SENSOR_INVALID);
        }
        self.faults = faults;
        self.state = match self.state {
            ControllerState::Init | ControllerState::FailSafe => {
                if fresh && h.consecutive_valid >= self.cfg.resume_valid_frames {
                    ControllerState::Active
                } else if self.state == ControllerState::Init && (waiting || fresh) {
                    ControllerState::Init
                } else {
                    ControllerState::FailSafe
                }
            }
            ControllerState::Active => {
                if fresh {
                    ControllerState::Active
                } else {
                    ControllerState::FailSafe
                }
            }
            ControllerState::Stopping => ControllerState::Stopping,
        };
        self.state
    }

    /// Enter `Stopping`: from now on only neutral passes.
    pub fn stop(&mut self) {
        self.state = ControllerState::Stopping;
    }

    /// Every valve command passes here: outside `Active`, or for a
    /// non-finite request, neutral at once; inside, clamped to the spool
    /// limit and moved from the last command by at most
    /// `spool_rate_limit_per_s` times `dt_s` in whole control periods
    /// ([`Supervisor::in_whole_periods_s`]).
    pub fn gate(&mut self, requested_spool: f64, dt_s: f64) -> ValveCommand {
        let mut last = self.last_spool;
        let c = self.gate_valve(requested_spool, dt_s, &mut last);
        self.last_spool = last;
        c
    }

    /// The time since the last cycle, `dt_s`, as the loops count it: `dt_s`
    /// rounded to whole control periods (at least one), but never more than
    /// a tenth of a period beyond `dt_s`. A cycle that wakes microseconds
    /// early or late is exactly one period after the last (its integrators
    /// and filters step by one period, the rate limit allows one period's
    /// step), so the commands do not depend on the scheduler's jitter: a HIL
    /// run and hps-sim's lockstep run of the same inputs send the same
    /// commands. A cycle after a missed period counts two. The cap keeps a
    /// cycle that comes early by more than the jitter (a late sample's
    /// catch-up, or the sensor trigger's hold-off of half a period under a
    /// sender that babbles) from counting time that has not passed: the
    /// spool then moves at most 1.2 times the rate limit, never twice it.
    /// With no period configured, `dt_s` itself.
    pub fn in_whole_periods_s(&self, dt_s: f64) -> f64 {
        let p = self.cfg.period_s;
        if p > 0.0 {
            (p * (dt_s / p).round().max(1.0)).min(dt_s + JITTER_ALLOWANCE * p)
        } else {
            dt_s.max(0.0)
        }
    }

    /// [`Supervisor::gate`] for one of several valves under this
    /// supervisor, whose last command is `last_spool` (updated): all of
    /// them neutral together outside `Active`.
    pub fn gate_valve(
        &self,
        requested_spool: f64,
        dt_s: f64,
        last_spool: &mut f64,
    ) -> ValveCommand {
        if self.state == ControllerState::Active && requested_spool.is_finite() {
            let l = self.cfg.spool_limit;
            let mut spool = requested_spool.clamp(-l, l);
            let r = self.cfg.spool_rate_limit_per_s;
            if r > 0.0 {
                let step = r * self.in_whole_periods_s(dt_s);
                spool = spool.clamp(*last_spool - step, *last_spool + step);
            }
            *last_spool = spool;
            ValveCommand {
                spool,
                mode: ValveMode::Active,
            }
        } else {
            *last_spool = 0.0;
            ValveCommand {
                spool: 0.0,
                mode: ValveMode::Neutral,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn healthy(t: f64) -> SensorHealth {
        SensorHealth {
            last_valid_s: Some(t),
            consecutive_valid: 10,
            last_invalid: false,
        }
    }

    #[test]
    fn init_until_valid_frames_then_active() {
        let mut s = Supervisor::new(SupervisorConfig::default());
        assert_eq!(
            s.update(0.0, &SensorHealth::default()),
            ControllerState::Init
        );
        assert_eq!(s.gate(0.5, 1.0).mode, ValveMode::Neutral);
        assert_eq!(s.update(0.010, &healthy(0.0095)), ControllerState::Active);
        assert_eq!(
            s.gate(0.5, 1.0),
            ValveCommand {
                spool: 0.5,
                mode: ValveMode::Active
            }
        );
    }

    #[test]
    fn stale_data_trips_a_period_and_the_wake_margin_before_the_timeout() {
        let cfg = SupervisorConfig::default();
        let mut s = Supervisor::new(cfg);
        s.update(0.0, &healthy(0.0));
        // age 16.9 ms + 1 ms period + 2 ms margin < 20 ms: still allowed.
        assert_eq!(s.update(0.0169, &healthy(0.0)), ControllerState::Active);
        // age 17.1 ms: the command could outlive the timeout.
        assert_eq!(s.update(0.0171, &healthy(0.0)), ControllerState::FailSafe);
        assert!(s.faults().contains(Faults::SENSOR_TIMEOUT));
        let c = s.gate(0.7, 1.0);
        assert_eq!((c.spool, c.mode), (0.0, ValveMode::Neutral));
    }

    #[test]
    fn resumes_only_after_enough_consecutive_valid_frames() {
        let mut s = Supervisor::new(SupervisorConfig::default());
        s.update(0.0, &healthy(0.0));
        s.update(1.0, &healthy(0.0));
        assert_eq!(s.state(), ControllerState::FailSafe);
        let few = SensorHealth {
            consecutive_valid: 2,
            ..healthy(1.0)
        };
        assert_eq!(s.update(1.001, &few), ControllerState::FailSafe);
        let enough = SensorHealth {
            consecutive_valid: 3,
            ..healthy(1.001)
        };
        assert_eq!(s.update(1.002, &enough), ControllerState::Active);
    }

    #[test]
    fn stopping_is_final_and_neutral() {
        let mut s = Supervisor::new(SupervisorConfig::default());
        s.update(0.0, &healthy(0.0));
        s.stop();
        assert_eq!(s.update(0.001, &healthy(0.001)), ControllerState::Stopping);
        assert_eq!(s.gate(1.0, 1.0).mode, ValveMode::Neutral);
    }

    #[test]
    fn the_rate_limit_counts_whole_periods_not_the_jitter() {
        let mut s = Supervisor::new(SupervisorConfig::default());
        s.update(0.0, &healthy(0.0));
        // 3 µs late, 3 µs early: one period's step, 0.2, each.
        assert_eq!(s.gate(1.0, 1.003e-3).spool, 0.2);
        assert_eq!(s.gate(1.0, 0.997e-3).spool, 0.2 + 0.2);
        // A cycle after a missed period (2 ms): two periods' steps; 1.4 ms
        // is one period; 1.6 ms two, less what has not passed (1.7 ms).
        let last = s.gate(-1.0, 2e-3).spool;
        assert!((last - (0.4 - 0.4)).abs() < 1e-15, "{last}");
        assert!((s.gate(1.0, 1.6e-3).spool - 0.34).abs() < 1e-12);
        assert!((s.gate(1.0, 1.4e-3).spool - 0.54).abs() < 1e-12);
        // Early by more than any jitter (0.3 ms, the sensor trigger's
        // hold-off at 0.5 ms): the time itself and a tenth of a period, so a
        // babbling sender moves the spool at most 1.2 times the limit.
        assert!((s.gate(1.0, 0.3e-3).spool - 0.62).abs() < 1e-12);
        assert!((s.in_whole_periods_s(0.5e-3) - 0.6e-3).abs() < 1e-15);
        assert_eq!(s.in_whole_periods_s(2.49e-3), 2e-3);
        // No period configured: the time itself.
        let free = Supervisor::new(SupervisorConfig {
            period_s: 0.0,
            ..SupervisorConfig::default()
        });
        assert_eq!(free.in_whole_periods_s(1.003e-3), 1.003e-3);
        assert_eq!(free.in_whole_periods_s(-1.0), 0.0);
    }

    #[test]
    fn active_commands_are_rate_limited_but_neutral_is_immediate() {
        let mut s = Supervisor::new(SupervisorConfig::default());
        s.update(0.0, &healthy(0.0));
        // 200 /s at 1 ms: 0.2 per tick towards the request.
        assert!((s.gate(1.0, 1e-3).spool - 0.2).abs() < 1e-12);
        assert!((s.gate(1.0, 1e-3).spool - 0.4).abs() < 1e-12);
        assert!((s.gate(-1.0, 1e-3).spool - 0.2).abs() < 1e-12);
        // Stale data: neutral at once, whatever the last command was.
        s.update(1.0, &healthy(0.0));
        let c = s.gate(0.9, 1e-3);
        assert_eq!((c.spool, c.mode), (0.0, ValveMode::Neutral));
        // Back to Active: ramps up from neutral again.
        s.update(1.001, &healthy(1.0008));
        assert!((s.gate(1.0, 1e-3).spool - 0.2).abs() < 1e-12);
    }

    #[test]
    fn spool_is_clamped_and_nan_is_neutral() {
        let cfg = SupervisorConfig {
            spool_limit: 0.8,
            ..Default::default()
        };
        let mut s = Supervisor::new(cfg);
        s.update(0.0, &healthy(0.0));
        assert_eq!(s.gate(3.0, 1.0).spool, 0.8);
        assert_eq!(s.gate(-3.0, 1.0).spool, -0.8);
        assert_eq!(s.gate(f64::NAN, 1.0).mode, ValveMode::Neutral);
    }

    #[test]
    fn stale_data_keeps_init_and_failsafe_however_many_frames_came_before() {
        // A valid frame arrived once, long ago: not fresh, so neither the
        // frame count nor having left `Init` makes the valve driveable.
        let stale = healthy(0.0);
        let mut s = Supervisor::new(SupervisorConfig::default());
        assert_eq!(s.update(1.0, &stale), ControllerState::FailSafe);
        assert!(s.faults().contains(Faults::SENSOR_TIMEOUT));
        assert_eq!(s.update(1.001, &stale), ControllerState::FailSafe);
        assert_eq!(s.gate(0.5, 1.0).mode, ValveMode::Neutral);
    }

    #[test]
    fn init_stays_init_without_a_timeout_within_the_startup_grace() {
        let mut s = Supervisor::new(SupervisorConfig::default());
        let none = SensorHealth {
            last_invalid: true,
            ..SensorHealth::default()
        };
        // First update at 0.5 s: the grace (1 s) runs from here.
        assert_eq!(s.update(0.5, &none), ControllerState::Init);
        // A rejected frame is reported; the missing data is not a timeout yet.
        assert_eq!(s.faults(), Faults::SENSOR_INVALID);
        assert_eq!(
            s.update(1.499, &SensorHealth::default()),
            ControllerState::Init
        );
        assert_eq!(s.faults(), Faults::empty());
        assert!(s.within_startup_grace(1.499));
        // Still nothing when the grace is over: a fault as at any time.
        assert!(!s.within_startup_grace(1.5));
        assert_eq!(
            s.update(1.5, &SensorHealth::default()),
            ControllerState::FailSafe
        );
        assert_eq!(s.faults(), Faults::SENSOR_TIMEOUT);
        // Once in FailSafe it never returns to Init.
        assert_eq!(s.update(1.501, &none), ControllerState::FailSafe);
    }

    #[test]
    fn a_normal_start_goes_from_init_to_active_with_no_fault() {
        let mut s = Supervisor::new(SupervisorConfig::default());
        assert_eq!(
            s.update(0.0, &SensorHealth::default()),
            ControllerState::Init
        );
        // Frames 1 and 2 of the 3 needed: still Init, neutral, no fault.
        for n in 1..=2 {
            let t = 0.1 + n as f64 * 1e-3;
            let h = SensorHealth {
                consecutive_valid: n,
                ..healthy(t)
            };
            assert_eq!(s.update(t + 2e-4, &h), ControllerState::Init);
            assert_eq!(s.faults(), Faults::empty());
            assert_eq!(s.gate(0.5, 1e-3).mode, ValveMode::Neutral);
        }
        let h = SensorHealth {
            consecutive_valid: 3,
            ..healthy(0.103)
        };
        assert_eq!(s.update(0.1032, &h), ControllerState::Active);
    }

    #[test]
    fn frames_that_stop_before_active_are_a_timeout_even_within_the_grace() {
        let mut s = Supervisor::new(SupervisorConfig::default());
        s.update(0.0, &SensorHealth::default());
        let one = SensorHealth {
            consecutive_valid: 1,
            ..healthy(0.1)
        };
        assert_eq!(s.update(0.1002, &one), ControllerState::Init);
        // 30 ms later, nothing more: stale, well inside the 1 s grace.
        assert_eq!(s.update(0.130, &one), ControllerState::FailSafe);
        assert!(s.faults().contains(Faults::SENSOR_TIMEOUT));
    }

    #[test]
    fn a_zero_grace_is_the_old_rule() {
        let cfg = SupervisorConfig {
            startup_grace_s: 0.0,
            ..Default::default()
        };
        let mut s = Supervisor::new(cfg);
        assert_eq!(
            s.update(0.0, &SensorHealth::default()),
            ControllerState::FailSafe
        );
        assert_eq!(s.faults(), Faults::SENSOR_TIMEOUT);
    }

    #[test]
    fn a_zero_rate_limit_lets_the_command_through_at_once() {
        let cfg = SupervisorConfig {
            spool_rate_limit_per_s: 0.0,
            ..Default::default()
        };
        let mut s = Supervisor::new(cfg);
        s.update(0.0, &healthy(0.0));
        assert_eq!(s.gate(0.9, 1e-3).spool, 0.9);
        assert_eq!(s.gate(-0.9, 1e-3).spool, -0.9);
    }

    #[test]
    fn set_config_takes_effect_at_once_and_keeps_the_state() {
        let mut s = Supervisor::new(SupervisorConfig::default());
        s.update(0.0, &healthy(0.0));
        // Age 5 ms: fresh under the default 20 ms timeout.
        assert_eq!(s.update(0.005, &healthy(0.0)), ControllerState::Active);
        s.set_config(SupervisorConfig {
            sensor_timeout_s: 0.010,
            spool_limit: 0.3,
            spool_rate_limit_per_s: 0.0,
            ..Default::default()
        });
        assert_eq!(s.state(), ControllerState::Active, "the state stays");
        // The new limit, and no rate limit (the default would allow 0.2).
        assert_eq!(s.gate(1.0, 1e-3).spool, 0.3);
        // Age 7.1 ms + 1 ms period + 2 ms margin > 10 ms: stale under the
        // new timeout (fresh under the old one).
        assert_eq!(s.update(0.0071, &healthy(0.0)), ControllerState::FailSafe);
    }
}
