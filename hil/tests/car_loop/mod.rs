//! What the bus does between the full-car plant and the four-corner
//! controller in the frame-free closed-loop tests (`fullcar_control`,
//! `fullcar_ride`): the sensors' frames quantised as on the wire, the
//! pressures at 100 Hz, and every command through the supervisor's gate.
use hps::control::carctl::CarInputs;
use hps::control::supervisor::{SensorHealth, Supervisor, SupervisorConfig};
use hps::protocol::ControllerState;
use hps_hil::model::FullTruth;

/// `v` rounded to a multiple of `lsb`.
pub fn q(v: f64, lsb: f64) -> f64 {
    (v / lsb).round() * lsb
}

/// Sample the corners of `truth` into `inp` at step `k` (1 kHz): strokes to
/// 1e-5 m (each offset by its sensor's `stroke_bias_m`), body accelerations
/// to 1e-3 m/s², wheel accelerations to 1e-2 m/s², the pressures to 0.01 bar
/// every tenth step.
pub fn sense(inp: &mut CarInputs, truth: &FullTruth, k: usize, stroke_bias_m: &[f64; 4]) {
    for (i, c) in truth.corner.iter().enumerate() {
        let s = &mut inp.corners[i];
        s.stroke_m = q(c.stroke_m + stroke_bias_m[i], 1e-5);
        s.body_accel_m_s2 = q(c.a_s_m_s2, 1e-3);
        s.wheel_accel_m_s2 = q(c.a_u_m_s2, 1e-2);
        if k.is_multiple_of(10) {
            s.p_b_pa = q(c.p_b_pa, 1e3);
            s.p_a_pa = q(c.p_a_pa, 1e3);
            s.pressures_valid = true;
        }
    }
}

/// The four corners' supervisors, fed healthy sensors every step.
pub struct Gates([Supervisor; 4]);

impl Gates {
    /// Four supervisors with the default configuration.
    pub fn new() -> Self {
        Self(std::array::from_fn(|_| {
            Supervisor::new(SupervisorConfig::default())
        }))
    }

    /// The spools applied at step `k` (time `t`) for the `requested` ones:
    /// limited and rate limited once `Active`, neutral before.
    pub fn apply(&mut self, t: f64, k: usize, dt: f64, requested: &[f64; 4]) -> [f64; 4] {
        let health = SensorHealth {
            last_valid_s: Some(t),
            consecutive_valid: k as u32 + 1,
            last_invalid: false,
        };
        let mut spool = [0.0; 4];
        for (i, g) in self.0.iter_mut().enumerate() {
            if g.update(t, &health) == ControllerState::Active {
                spool[i] = g.gate(requested[i], dt).spool;
            }
        }
        spool
    }
}
