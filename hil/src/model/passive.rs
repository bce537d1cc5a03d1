//! The conventional passive quarter car: the baseline the paper compares the
//! hydropneumatic suspension against.
//!
//! Same masses, tyre (with lift-off), end stops and seal friction as
//! [`super::HydroCar`]; a linear spring `k_s` preloaded to carry `m_s·g` at
//! `s = body_offset_m` and a linear damper `c_s`. The plant is not stiff
//! (fastest mode: the friction slope on the wheel, ≈ 230 /s), so each step
//! takes `ceil(dt / solver.max_substep_s)` classic RK4 sub-steps with the road
//! ramped as `road_m + road_rate_m_s·τ`. Pure: no clock, no I/O, no allocation.
use super::elements::{end_stop, friction};
use super::hydro::StepInputs;
use super::params::{ParamError, PlantParams};
use super::{Inputs, Plant, Truth};

type State = [f64; 4];

/// The passive baseline car.
#[derive(Debug, Clone)]
pub struct PassiveCar {
    p: PlantParams,
    offset_m: f64,
    delta0_m: f64,
    y: State,
    t_s: f64,
    last: StepInputs,
    last_dt_s: f64,
}

impl PassiveCar {
    /// At static equilibrium on a flat road, body `body_offset_m` above ride
    /// height (the spring seat is shifted by the offset).
    pub fn new(params: &PlantParams, body_offset_m: f64) -> Result<Self, ParamError> {
        params.validate("parameters")?;
        params.check_offset(body_offset_m)?;
        let v = &params.vehicle;
        Ok(Self {
            p: *params,
            offset_m: body_offset_m,
            delta0_m: (v.m_s_kg + v.m_u_kg) * v.g_m_s2 / params.tyre.k_t_n_m,
            y: [body_offset_m, 0.0, 0.0, 0.0],
            t_s: 0.0,
            last: StepInputs::default(),
            last_dt_s: 0.0,
        })
    }

    /// `(strut force on body, tyre force)`, N.
    fn forces(&self, y: &State, tau: f64, i: &StepInputs) -> (f64, f64) {
        let p = &self.p;
        let s = y[0] - y[2];
        let sd = y[1] - y[3];
        let (ff, _) = friction(
            sd,
            p.friction.f_v_n_s_m,
            p.friction.f_c_n,
            p.friction.v_eps_m_s,
        );
        let st = &p.stops;
        let (fs, _, _) = end_stop(
            s,
            sd,
            st.s_min_m,
            st.s_max_m,
            st.k_stop_n_m,
            st.c_stop_n_s_m,
        );
        let strut = p.vehicle.m_s_kg * p.vehicle.g_m_s2
            - p.passive.k_s_n_m * (s - self.offset_m)
            - p.passive.c_s_n_s_m * sd
            - ff
            + fs;
        let delta = self.delta0_m + i.road0_m + i.road_rate_m_s * tau - y[2];
        let tyre = if delta > 0.0 {
            (p.tyre.k_t_n_m * delta + p.tyre.c_t_n_s_m * (i.road_rate_m_s - y[3])).max(0.0)
        } else {
            0.0
        };
        (strut, tyre)
    }

    fn deriv(&self, y: &State, tau: f64, i: &StepInputs) -> State {
        let v = &self.p.vehicle;
        let (strut, tyre) = self.forces(y, tau, i);
        [
            y[1],
            (strut - v.m_s_kg * v.g_m_s2 - i.load_n) / v.m_s_kg,
            y[3],
            (-strut + tyre - v.m_u_kg * v.g_m_s2) / v.m_u_kg,
        ]
    }
}

fn axpy(a: f64, k: &State, x: &State) -> State {
    std::array::from_fn(|j| x[j] + a * k[j])
}

impl Plant for PassiveCar {
    fn step(&mut self, dt_s: f64, inputs: &Inputs) {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        let inp = StepInputs::new(inputs);
        let n = (dt_s / self.p.solver.max_substep_s - 1e-9).ceil().max(1.0) as usize;
        let h = dt_s / n as f64;
        let mut y = self.y;
        for k in 0..n {
            let t = k as f64 * h;
            let k1 = self.deriv(&y, t, &inp);
            let k2 = self.deriv(&axpy(h / 2.0, &k1, &y), t + h / 2.0, &inp);
            let k3 = self.deriv(&axpy(h / 2.0, &k2, &y), t + h / 2.0, &inp);
            let k4 = self.deriv(&axpy(h, &k3, &y), t + h, &inp);
            y = std::array::from_fn(|j| {
                y[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            });
        }
        self.y = y;
        self.t_s += dt_s;
        self.last = inp;
        self.last_dt_s = dt_s;
    }

    fn time_s(&self) -> f64 {
        self.t_s
    }

    fn truth(&self) -> Truth {
        let d = self.deriv(&self.y, self.last_dt_s, &self.last);
        let (_, tyre) = self.forces(&self.y, self.last_dt_s, &self.last);
        Truth {
            z_r_m: self.last.road0_m + self.last.road_rate_m_s * self.last_dt_s,
            z_s_m: self.y[0],
            z_u_m: self.y[2],
            stroke_m: self.y[0] - self.y[2],
            a_s_m_s2: d[1],
            a_u_m_s2: d[3],
            tyre_force_n: tyre,
            p_b_pa: f64::NAN,
            p_a_pa: f64::NAN,
            p_gb_pa: f64::NAN,
            p_ga_pa: f64::NAN,
            stiffness_n_m: self.p.passive.k_s_n_m,
            damping_n_s_m: self.p.passive.c_s_n_s_m,
            spool_x: f64::NAN,
            spool_u: f64::NAN,
        }
    }
}
