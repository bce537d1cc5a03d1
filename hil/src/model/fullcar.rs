//! The full car: four corners under one body that heaves, rolls and pitches
//! (ISO 8855 axes, small angles), as the hydropneumatic plant ([`FullCar`]),
//! its tight-tolerance reference ([`ReferenceFullCar`]) and the conventional
//! passive baseline ([`PassiveFullCar`]).
//!
//! Corners `i`: 0 front-left `(a, +t_f/2)`, 1 front-right `(a, −t_f/2)`,
//! 2 rear-left `(−b, +t_r/2)`, 3 rear-right `(−b, −t_r/2)`. Body states:
//! heave `z` (up +), roll `φ` (about x, left side up +), pitch `θ` (about y,
//! nose down +); the body's displacement over corner `i` is
//! `z + y_i·φ − x_i·θ`. Each corner is the quarter car's corner (the same
//! `super::strut::Strut` or `super::passive::PassiveStrut`, wheel and
//! tyre with lift-off); an anti-roll bar per axle; the same integrators as
//! the quarter car (the quarter car is the one-corner vehicle of the same
//! code). Loads:
//! - manoeuvres from the vehicle's lateral and longitudinal acceleration
//!   `a_y`, `a_x` (a tyre model is out of scope): a roll moment
//!   `M_s·a_y·(h − h_rc)` and a pitch moment `−M_s·a_x·(h − h_pc)` on the
//!   body, and the share through the roll and pitch centres straight to the
//!   tyres (`M_s·a_y·h_rc·w_axle/t` more on each outer wheel, less on the
//!   inner, `w_front = b/(a+b)`; `M_s·a_x·h_pc/(a+b)` split over an axle's
//!   two wheels, front loaded in braking);
//! - a payload force at a point `(x, y)` of the body.
//!
//! The static equilibrium is computed, not integrated to: each corner's strut
//! carries its share of the body's weight at mid-stroke (lever rule over the
//! axles, equal left and right), its tyre that plus the wheel's weight.
//! Pure step functions: no clock, no I/O, no allocation in `step`.
use super::chassis::{finite_or_zero, Bar, Chassis, CornerIn, VehicleIn, Wheel};
use super::hydro::{Model, Sim, VState};
use super::params::{FullCarParams, ParamError, PlantParams};
use super::passive::{PState, PassiveSim, PassiveStrut};
use super::reference::Reference;
use super::strut::{Strut, VOA, VOB, WA, WB};
use super::{StaticState, Truth};
use serde::Serialize;

/// Number of corners of the full car.
pub const CORNERS: usize = 4;
/// Corner names in index order.
pub const CORNER_NAMES: [&str; CORNERS] = ["FL", "FR", "RL", "RR"];

/// What drives the full car over one step. Held constant over the step
/// (the road ramped by its rate).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FullInputs {
    /// Commanded spool of each corner, normalised, clamped to [-1, 1]; + raises
    /// the body. Ignored by the passive car.
    pub spool_cmd: [f64; CORNERS],
    /// Road height under each tyre after the envelope filter, m, up +.
    pub road_m: [f64; CORNERS],
    /// Time derivative of `road_m`, m/s.
    pub road_rate_m_s: [f64; CORNERS],
    /// Lateral acceleration of the vehicle, m/s², + to the left (a left turn).
    pub a_y_m_s2: f64,
    /// Longitudinal acceleration of the vehicle, m/s², + forward (braking < 0).
    pub a_x_m_s2: f64,
    /// Payload force on the body, N, down + (0 = nominal load).
    pub payload_n: f64,
    /// Where the payload stands: ahead of the centre of gravity, m.
    pub payload_x_m: f64,
    /// Where the payload stands: left of the centre line, m.
    pub payload_y_m: f64,
}

/// Ground truth of the full car at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct FullTruth {
    /// Each corner as the quarter car reports it (`z_s_m` and `a_s_m_s2` are
    /// the body's over that corner).
    pub corner: [Truth; CORNERS],
    /// Body heave at the centre of gravity, m, up +, from static equilibrium.
    pub heave_m: f64,
    /// Body roll, rad, left side up +.
    pub roll_rad: f64,
    /// Body pitch, rad, nose down +.
    pub pitch_rad: f64,
    /// Heave rate, m/s.
    pub heave_rate_m_s: f64,
    /// Roll rate, rad/s.
    pub roll_rate_rad_s: f64,
    /// Pitch rate, rad/s.
    pub pitch_rate_rad_s: f64,
    /// Heave acceleration, gravity removed, m/s².
    pub heave_accel_m_s2: f64,
    /// Roll acceleration, rad/s².
    pub roll_accel_rad_s2: f64,
    /// Pitch acceleration, rad/s².
    pub pitch_accel_rad_s2: f64,
}

/// A full-car plant: a pure step function over its own state.
pub trait FullPlant {
    /// Advance the state by `dt_s` seconds with `inputs` held constant.
    fn step(&mut self, dt_s: f64, inputs: &FullInputs);
    /// Simulated time since the start, s.
    fn time_s(&self) -> f64;
    /// Ground truth at the current state.
    fn truth(&self) -> FullTruth;
    /// The static equilibrium of each corner, if the car is hydropneumatic.
    fn static_state(&self) -> Option<[StaticState; CORNERS]> {
        None
    }
}

/// Geometry derived from the parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Geometry {
    fc: FullCarParams,
    g: f64,
}

impl Geometry {
    /// `(x_i, y_i)` of corner `i` relative to the centre of gravity, m.
    fn corner_xy(&self, i: usize) -> (f64, f64) {
        let f = &self.fc;
        match i {
            0 => (f.a_m, 0.5 * f.track_front_m),
            1 => (f.a_m, -0.5 * f.track_front_m),
            2 => (-f.b_m, 0.5 * f.track_rear_m),
            _ => (-f.b_m, -0.5 * f.track_rear_m),
        }
    }

    fn chassis(&self, p: &PlantParams) -> Chassis<3, CORNERS> {
        let f = &self.fc;
        let loads = f.corner_loads_n(self.g);
        Chassis {
            mass: [f.m_s_kg, f.i_xx_kg_m2, f.i_yy_kg_m2],
            geo: std::array::from_fn(|i| {
                let (x, y) = self.corner_xy(i);
                [1.0, y, -x]
            }),
            wheels: std::array::from_fn(|i| Wheel {
                m_u: f.m_u_kg,
                k_t: p.tyre.k_t_n_m,
                c_t: p.tyre.c_t_n_s_m,
                delta0: (loads[i] + f.m_u_kg * self.g) / p.tyre.k_t_n_m,
            }),
            bars: [
                Bar {
                    left: 0,
                    right: 1,
                    k_n_m: f.k_bar_front_n_m,
                },
                Bar {
                    left: 2,
                    right: 3,
                    k_n_m: f.k_bar_rear_n_m,
                },
            ],
            n_bars: 2,
            g: self.g,
        }
    }

    /// The vehicle inputs of one step: per-corner spool and road, the load
    /// through the links to each tyre, and the body's external loads.
    #[inline]
    fn inputs(&self, i: &FullInputs) -> VehicleIn<3, CORNERS> {
        let f = &self.fc;
        let a_y = finite_or_zero(i.a_y_m_s2);
        let a_x = finite_or_zero(i.a_x_m_s2);
        let fp = finite_or_zero(i.payload_n);
        let (xp, yp) = (finite_or_zero(i.payload_x_m), finite_or_zero(i.payload_y_m));
        let l = f.a_m + f.b_m;
        // Lateral share through the roll centre: + on the right (outer in a
        // left turn) wheels, − on the left; longitudinal through the pitch
        // centre: + on the front wheels in braking (a_x < 0).
        let lat_f = f.m_s_kg * a_y * f.h_rc_m * (f.b_m / l) / f.track_front_m;
        let lat_r = f.m_s_kg * a_y * f.h_rc_m * (f.a_m / l) / f.track_rear_m;
        let lon = -0.5 * f.m_s_kg * a_x * f.h_pc_m / l;
        let geo = [-lat_f + lon, lat_f + lon, -lat_r - lon, lat_r - lon];
        VehicleIn {
            corner: std::array::from_fn(|k| {
                CornerIn::new(i.spool_cmd[k], i.road_m[k], i.road_rate_m_s[k], geo[k])
            }),
            ext: [
                -f.m_s_kg * self.g - fp,
                f.m_s_kg * a_y * (f.h_cg_m - f.h_rc_m) - yp * fp,
                -f.m_s_kg * a_x * (f.h_cg_m - f.h_pc_m) + xp * fp,
            ],
        }
    }
}

/// Body truth from positions, velocities and accelerations.
fn body_truth(corner: [Truth; CORNERS], q: &[f64; 3], qd: &[f64; 3], qdd: &[f64; 3]) -> FullTruth {
    FullTruth {
        corner,
        heave_m: q[0],
        roll_rad: q[1],
        pitch_rad: q[2],
        heave_rate_m_s: qd[0],
        roll_rate_rad_s: qd[1],
        pitch_rate_rad_s: qd[2],
        heave_accel_m_s2: qdd[0],
        roll_accel_rad_s2: qdd[1],
        pitch_accel_rad_s2: qdd[2],
    }
}

/// The hydropneumatic model and static state of the full car.
fn hydro_model(
    p: &PlantParams,
) -> Result<(Geometry, Model<3, CORNERS>, VState<3, CORNERS>), ParamError> {
    p.validate("parameters")?;
    let geo = Geometry {
        fc: p.fullcar,
        g: p.vehicle.g_m_s2,
    };
    let loads = p.fullcar.corner_loads_n(geo.g);
    let mut struts = Vec::with_capacity(CORNERS);
    for (i, &load) in loads.iter().enumerate() {
        struts.push(Strut::new(
            p,
            load,
            &format!("fullcar corner {}", CORNER_NAMES[i]),
        )?);
    }
    let struts: [Strut; CORNERS] = std::array::from_fn(|i| struts[i]);
    let model = Model {
        chassis: geo.chassis(p),
        struts,
    };
    let mut y = VState::zeros();
    for (i, c) in y.c.iter_mut().enumerate() {
        model.struts[i].static_state(0.0, c);
    }
    Ok((geo, model, y))
}

/// The hydropneumatic full car.
#[derive(Debug, Clone)]
pub struct FullCar {
    geo: Geometry,
    sim: Sim<3, CORNERS>,
}

impl FullCar {
    /// At static equilibrium on a flat road, valves neutral, every strut at
    /// mid-stroke carrying its corner's share of the body.
    pub fn new(params: &PlantParams) -> Result<Self, ParamError> {
        let (geo, model, y) = hydro_model(params)?;
        let nominal = geo.inputs(&FullInputs::default());
        Ok(Self {
            geo,
            sim: Sim::new(model, y, nominal, params.solver.max_substep_s),
        })
    }

    /// Override the largest sub-step, s (for convergence studies).
    pub fn set_max_substep_s(&mut self, h_s: f64) {
        self.sim.max_substep_s = h_s;
    }

    /// Oil held by corner `i`'s chambers and accumulators, m³.
    pub fn oil_volume_m3(&self, i: usize) -> f64 {
        let c = &self.sim.y.c[i];
        c[WB] + c[WA] + c[VOB] + c[VOA]
    }

    /// Oil corner `i`'s valve has delivered since the start, m³.
    pub fn valve_volume_m3(&self, i: usize) -> f64 {
        self.sim.y.c[i][super::strut::QV]
    }

    /// `(x, y)` of corner `i` from the centre of gravity, m.
    pub fn corner_xy_m(&self, i: usize) -> (f64, f64) {
        self.geo.corner_xy(i)
    }
}

impl FullPlant for FullCar {
    #[inline]
    fn step(&mut self, dt_s: f64, inputs: &FullInputs) {
        let inp = self.geo.inputs(inputs);
        self.sim.step(dt_s, &inp);
    }

    fn time_s(&self) -> f64 {
        self.sim.t_s
    }

    fn truth(&self) -> FullTruth {
        let s = &self.sim;
        let r = s.rhs_now();
        let corner = std::array::from_fn(|i| s.model.corner_truth(&s.y, &s.hyd, &r, i, &s.last));
        body_truth(corner, &s.y.q, &s.y.qd, &r.f.qd)
    }

    fn static_state(&self) -> Option<[StaticState; CORNERS]> {
        Some(std::array::from_fn(|i| {
            let (p_b_pa, p_a_pa) = self.sim.model.struts[i].static_pressures_pa();
            StaticState { p_b_pa, p_a_pa }
        }))
    }
}

/// The full car's equations integrated by the Dormand–Prince reference at a
/// relative tolerance `rtol` (tests only: far slower than real time).
#[derive(Debug, Clone)]
pub struct ReferenceFullCar {
    geo: Geometry,
    r: Reference<3, CORNERS>,
}

impl ReferenceFullCar {
    /// Same initial state as [`FullCar::new`].
    pub fn new(params: &PlantParams, rtol: f64) -> Result<Self, ParamError> {
        let (geo, model, y) = hydro_model(params)?;
        let nominal = geo.inputs(&FullInputs::default());
        Ok(Self {
            geo,
            r: Reference::new(model, y, nominal, rtol),
        })
    }
}

impl FullPlant for ReferenceFullCar {
    fn step(&mut self, dt_s: f64, inputs: &FullInputs) {
        let inp = self.geo.inputs(inputs);
        self.r.step(dt_s, &inp);
    }

    fn time_s(&self) -> f64 {
        self.r.t_s
    }

    fn truth(&self) -> FullTruth {
        let m = &self.r.model;
        let h = m.evals(&self.r.y);
        let r = m.rhs(&self.r.y, &h, self.r.last_dt_s, &self.r.last);
        let corner = std::array::from_fn(|i| m.corner_truth(&self.r.y, &h, &r, i, &self.r.last));
        body_truth(corner, &self.r.y.q, &self.r.y.qd, &r.f.qd)
    }
}

/// The conventional passive full car: the passive quarter car's spring,
/// damper, friction and stops at every corner, the same bars.
#[derive(Debug, Clone)]
pub struct PassiveFullCar {
    geo: Geometry,
    sim: PassiveSim<3, CORNERS>,
}

impl PassiveFullCar {
    /// At static equilibrium on a flat road, each spring preloaded to carry
    /// its corner's share of the body at mid-stroke.
    pub fn new(params: &PlantParams) -> Result<Self, ParamError> {
        params.validate("parameters")?;
        let geo = Geometry {
            fc: params.fullcar,
            g: params.vehicle.g_m_s2,
        };
        let loads = params.fullcar.corner_loads_n(geo.g);
        let struts = std::array::from_fn(|i| PassiveStrut::new(params, loads[i], 0.0));
        let y = PState {
            q: [0.0; 3],
            qd: [0.0; 3],
            zu: [0.0; CORNERS],
            vu: [0.0; CORNERS],
        };
        let nominal = geo.inputs(&FullInputs::default());
        Ok(Self {
            sim: PassiveSim::new(
                geo.chassis(params),
                struts,
                y,
                nominal,
                params.solver.max_substep_s,
            ),
            geo,
        })
    }
}

impl FullPlant for PassiveFullCar {
    #[inline]
    fn step(&mut self, dt_s: f64, inputs: &FullInputs) {
        let inp = self.geo.inputs(inputs);
        self.sim.step(dt_s, &inp);
    }

    fn time_s(&self) -> f64 {
        self.sim.t_s
    }

    fn truth(&self) -> FullTruth {
        let r = self.sim.rhs_now();
        let corner = std::array::from_fn(|i| self.sim.corner_truth(&r, i));
        body_truth(corner, &self.sim.y.q, &self.sim.y.qd, &r.f.qd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::hydro::dense::check_solve;
    use crate::model::hydro::GAMMA;
    use crate::model::strut::{VU, X};

    #[test]
    fn structured_solve_matches_dense_lu_for_the_full_car() {
        // A state off equilibrium: the body heaving, rolling and pitching,
        // each corner's wheel moving, chamber B off static, spool open.
        let p = PlantParams::default();
        let (geo, model, mut y) = hydro_model(&p).unwrap();
        y.q = [0.01, 0.005, -0.003];
        y.qd = [0.3, 0.2, -0.1];
        for (i, c) in y.c.iter_mut().enumerate() {
            let k = i as f64;
            c[VU] = -0.4 + 0.2 * k;
            c[WB] *= 1.0 + (10e5 + 5e5 * k) / 1.2e9;
            c[X] = 0.3 - 0.2 * k;
        }
        let inp = geo.inputs(&FullInputs {
            a_y_m_s2: 3.0,
            ..Default::default()
        });
        let h = model.evals(&y);
        let r = model.rhs(&y, &h, 0.0, &inp);
        let jac = model.jac(&h, &r.tyre);
        for c in [1e-5, 2.5e-4 * GAMMA, 1e-2] {
            let mut rr = r.f;
            for k in 0..VState::<3, CORNERS>::LEN {
                *rr.at_mut(k) *= 1e-3 * (1.0 + k as f64);
            }
            check_solve(&model, &jac, c, &rr);
        }
    }
}
