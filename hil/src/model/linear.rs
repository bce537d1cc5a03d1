//! Linear quarter car with a simple hydraulic levelling actuator.
//!
//! The smallest plant that closes the loop: a linear spring and damper between
//! body and wheel, a linear tyre that can lift off, and a hydraulic ram in series
//! with the spring whose extension rate is proportional to the spool position
//! (`l̇ = q_gain · x`). It exists to test the controller and the bench on a plant
//! whose answers can be worked out by hand; the hydropneumatic model is the one
//! the paper describes. Pure: no clock, no I/O.
use super::{Inputs, Plant, Truth};
use serde::{Deserialize, Serialize};

/// Parameters of the linear plant. Defaults: model.md's passive car.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinearParams {
    /// Sprung mass, kg.
    pub m_s_kg: f64,
    /// Unsprung mass, kg.
    pub m_u_kg: f64,
    /// Suspension spring rate, N/m.
    pub k_s_n_m: f64,
    /// Suspension damping, N·s/m.
    pub c_s_n_s_m: f64,
    /// Tyre vertical stiffness, N/m.
    pub k_t_n_m: f64,
    /// Tyre damping, N·s/m.
    pub c_t_n_s_m: f64,
    /// Ram extension rate at full spool, m/s.
    pub q_gain_m_s: f64,
    /// Gravity, m/s².
    pub g_m_s2: f64,
}

impl Default for LinearParams {
    fn default() -> Self {
        Self {
            m_s_kg: 300.0,
            m_u_kg: 40.0,
            k_s_n_m: 16_000.0,
            c_s_n_s_m: 1_100.0,
            k_t_n_m: 190_000.0,
            c_t_n_s_m: 50.0,
            q_gain_m_s: 0.6,
            g_m_s2: 9.81,
        }
    }
}

/// State: `[z_s, v_s, z_u, v_u, l]` (m, m/s, m, m/s, m).
type State = [f64; 5];

/// The linear plant.
#[derive(Debug, Clone)]
pub struct LinearCar {
    p: LinearParams,
    x: State,
    t_s: f64,
    last: Inputs,
}

impl LinearCar {
    /// At static equilibrium on a flat road, body `body_offset_m` above it
    /// (wheel at rest on the tyre's static deflection).
    pub fn new(p: LinearParams, body_offset_m: f64) -> Self {
        Self {
            p,
            x: [body_offset_m, 0.0, 0.0, 0.0, 0.0],
            t_s: 0.0,
            last: Inputs::default(),
        }
    }

    fn spool(u: f64) -> f64 {
        u.clamp(-1.0, 1.0)
    }

    /// Forces `(strut on body, tyre on wheel)`, N, up positive, gravity excluded
    /// from neither.
    fn forces(&self, x: &State, i: &Inputs) -> (f64, f64) {
        let p = &self.p;
        let [z_s, v_s, z_u, v_u, l] = *x;
        let strut = p.m_s_kg * p.g_m_s2 - p.k_s_n_m * (z_s - z_u - l) - p.c_s_n_s_m * (v_s - v_u);
        let delta0 = (p.m_s_kg + p.m_u_kg) * p.g_m_s2 / p.k_t_n_m;
        let delta = delta0 + i.road_m - z_u;
        let tyre = if delta > 0.0 {
            (p.k_t_n_m * delta + p.c_t_n_s_m * (i.road_rate_m_s - v_u)).max(0.0)
        } else {
            0.0
        };
        (strut, tyre)
    }

    fn deriv(&self, x: &State, i: &Inputs) -> State {
        let p = &self.p;
        let (strut, tyre) = self.forces(x, i);
        let a_s = (strut - p.m_s_kg * p.g_m_s2 - i.load_n) / p.m_s_kg;
        let a_u = (-strut + tyre - p.m_u_kg * p.g_m_s2) / p.m_u_kg;
        [
            x[1],
            a_s,
            x[3],
            a_u,
            p.q_gain_m_s * Self::spool(i.spool_cmd),
        ]
    }
}

fn axpy(a: f64, k: &State, x: &State) -> State {
    std::array::from_fn(|j| x[j] + a * k[j])
}

impl Plant for LinearCar {
    fn step(&mut self, dt_s: f64, inputs: &Inputs) {
        // Classic RK4: the plant is smooth apart from lift-off.
        let x = self.x;
        let k1 = self.deriv(&x, inputs);
        let k2 = self.deriv(&axpy(dt_s / 2.0, &k1, &x), inputs);
        let k3 = self.deriv(&axpy(dt_s / 2.0, &k2, &x), inputs);
        let k4 = self.deriv(&axpy(dt_s, &k3, &x), inputs);
        self.x = std::array::from_fn(|j| {
            x[j] + dt_s / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        });
        self.t_s += dt_s;
        self.last = *inputs;
    }

    fn time_s(&self) -> f64 {
        self.t_s
    }

    fn truth(&self) -> Truth {
        let d = self.deriv(&self.x, &self.last);
        let (_, tyre) = self.forces(&self.x, &self.last);
        let u = Self::spool(self.last.spool_cmd);
        Truth {
            z_r_m: self.last.road_m,
            z_s_m: self.x[0],
            z_u_m: self.x[2],
            stroke_m: self.x[0] - self.x[2],
            a_s_m_s2: d[1],
            a_u_m_s2: d[3],
            tyre_force_n: tyre,
            p_b_pa: f64::NAN,
            p_a_pa: f64::NAN,
            p_gb_pa: f64::NAN,
            p_ga_pa: f64::NAN,
            stiffness_n_m: self.p.k_s_n_m,
            damping_n_s_m: self.p.c_s_n_s_m,
            spool_x: u,
            spool_u: u,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rests_at_equilibrium_on_a_flat_road() {
        let mut car = LinearCar::new(LinearParams::default(), 0.0);
        for _ in 0..5000 {
            car.step(1e-3, &Inputs::default());
        }
        let t = car.truth();
        assert!(t.z_s_m.abs() < 1e-9 && t.z_u_m.abs() < 1e-9, "{t:?}");
    }

    #[test]
    fn payload_sags_by_load_over_series_stiffness() {
        let p = LinearParams::default();
        let mut car = LinearCar::new(p, 0.0);
        let load = 100.0 * p.g_m_s2;
        let inputs = Inputs {
            load_n: load,
            ..Default::default()
        };
        for _ in 0..20_000 {
            car.step(1e-3, &inputs);
        }
        let k_series = 1.0 / (1.0 / p.k_s_n_m + 1.0 / p.k_t_n_m);
        let expect = -load / k_series;
        assert!(
            (car.truth().z_s_m - expect).abs() < 1e-5,
            "{} vs {expect}",
            car.truth().z_s_m
        );
    }

    #[test]
    fn positive_spool_raises_the_body() {
        let mut car = LinearCar::new(LinearParams::default(), 0.0);
        let inputs = Inputs {
            spool_cmd: 0.1,
            ..Default::default()
        };
        for _ in 0..1000 {
            car.step(1e-3, &inputs);
        }
        assert!(car.truth().stroke_m > 0.03);
    }
}
