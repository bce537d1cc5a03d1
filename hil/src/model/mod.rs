//! Pure physics of the plants the bench can simulate: the quarter car and the
//! full car, built from one strut model (`strut`) with the body, wheels and
//! tyres composed around it (`chassis`).
//!
//! Every plant is a step function: [`Plant::step`] advances the state by `dt_s`
//! under the given [`Inputs`] and touches no clock, socket or file. The real-time
//! plant process and the offline simulator both drive the same plants.
//!
//! Coordinates (see `docs/model.md`): `z_s`, `z_u` up positive from
//! static equilibrium on a flat road; stroke `s = z_s - z_u`, positive in
//! extension. SI units throughout; pressures absolute.
use serde::Serialize;

pub(crate) mod chassis;
pub mod elements;
pub mod fullcar;
pub mod hydro;
pub mod params;
pub mod passive;
pub mod reference;
pub(crate) mod strut;

pub use fullcar::{FullCar, FullInputs, FullPlant, FullTruth, PassiveFullCar, ReferenceFullCar};
pub use hydro::HydroCar;
pub use params::{FullCarParams, ParamError, PlantParams};
pub use passive::PassiveCar;
pub use reference::ReferenceCar;

/// What drives a plant over one step. Held constant over the step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Inputs {
    /// Commanded spool position, normalised, clamped to [-1, 1] by the plant.
    /// Positive raises the body. Ignored by passive plants.
    pub spool_cmd: f64,
    /// Road height under the tyre after the envelope filter, m, up positive.
    pub road_m: f64,
    /// Time derivative of `road_m`, m/s.
    pub road_rate_m_s: f64,
    /// Payload force on the body, N, downward positive (0 = nominal load).
    pub load_n: f64,
}

/// Ground truth of a plant at one instant: what the CSV records and what the
/// sensors sample. Fields a plant does not have are `f64::NAN`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Truth {
    /// Road height under the tyre, m.
    pub z_r_m: f64,
    /// Body (sprung mass) displacement from static equilibrium, m.
    pub z_s_m: f64,
    /// Wheel (unsprung mass) displacement from static equilibrium, m.
    pub z_u_m: f64,
    /// Strut stroke `z_s - z_u`, m, extension positive.
    pub stroke_m: f64,
    /// Body vertical acceleration, gravity removed, m/s².
    pub a_s_m_s2: f64,
    /// Wheel vertical acceleration, gravity removed, m/s².
    pub a_u_m_s2: f64,
    /// Tyre vertical force on the wheel, N (0 in lift-off).
    pub tyre_force_n: f64,
    /// Chamber B (full bore, load chamber) pressure, Pa absolute.
    pub p_b_pa: f64,
    /// Chamber A (rod annulus) pressure, Pa absolute.
    pub p_a_pa: f64,
    /// Gas pressure of accumulator B, Pa absolute.
    pub p_gb_pa: f64,
    /// Gas pressure of accumulator A, Pa absolute.
    pub p_ga_pa: f64,
    /// Instantaneous suspension stiffness at the wheel, N/m.
    pub stiffness_n_m: f64,
    /// Instantaneous damping coefficient at the wheel, N·s/m.
    pub damping_n_s_m: f64,
    /// Actual spool position, normalised [-1, 1].
    pub spool_x: f64,
    /// Commanded spool position the plant is applying, normalised [-1, 1].
    pub spool_u: f64,
}

/// Static equilibrium of a hydropneumatic plant, computed (not integrated to).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StaticState {
    /// Chamber B pressure at static equilibrium, Pa absolute.
    pub p_b_pa: f64,
    /// Chamber A pressure at static equilibrium, Pa absolute.
    pub p_a_pa: f64,
}

/// The equal sub-steps a fixed-step integrator takes for one `step(dt_s)`:
/// `(count, length)`, as few as keep each at most `max_substep_s` (a step
/// that is a hair longer than a whole number of them takes no extra one).
/// `None` for a step that is not a positive number: the plant stays.
pub(crate) fn substeps(dt_s: f64, max_substep_s: f64) -> Option<(usize, f64)> {
    if dt_s.is_nan() || dt_s <= 0.0 {
        return None;
    }
    let n = (dt_s / max_substep_s - 1e-9).ceil().max(1.0) as usize;
    Some((n, dt_s / n as f64))
}

/// A quarter-car plant: a pure step function over its own state.
pub trait Plant {
    /// Advance the state by `dt_s` seconds with `inputs` held constant.
    fn step(&mut self, dt_s: f64, inputs: &Inputs);
    /// Simulated time since the start, s.
    fn time_s(&self) -> f64;
    /// Ground truth at the current state.
    fn truth(&self) -> Truth;
    /// The static equilibrium the plant started from, if it is hydropneumatic.
    fn static_state(&self) -> Option<StaticState> {
        None
    }
}
