//! The conventional passive suspension: the baseline the paper compares the
//! hydropneumatic suspension against, as a quarter car ([`PassiveCar`]) and,
//! with the same corner, under the full car's body
//! ([`super::fullcar::PassiveFullCar`]).
//!
//! Each corner: same masses, tyre (with lift-off), end stops and seal friction
//! as the hydropneumatic strut; a linear spring `k_s` preloaded to carry the
//! corner's static load at `s = offset` and a linear damper `c_s`
//! (`PassiveStrut`); body, wheels, tyres and bars are `super::chassis`'s.
//! The plant is not stiff (fastest mode: the friction slope on the wheel,
//! ≈ 230 /s), so each step takes `ceil(dt / solver.max_substep_s)` classic RK4
//! sub-steps with the road ramped as `road_m + road_rate_m_s·τ`. Pure: no
//! clock, no I/O, no allocation.
// Index loops over corners and body freedoms read as the equations.
#![allow(clippy::needless_range_loop)]
use super::chassis::{finite_or_zero, Chassis, CornerIn, TyreOut, VehicleIn, Wheel};
use super::elements::{end_stop, friction};
use super::params::{ParamError, PlantParams};
use super::{Inputs, Plant, Truth};

/// One conventional strut: preloaded spring, damper, seal friction, end stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PassiveStrut {
    static_force_n: f64,
    offset_m: f64,
    pub(crate) k_s: f64,
    pub(crate) c_s: f64,
    f_v: f64,
    f_c: f64,
    v_eps: f64,
    s_min: f64,
    s_max: f64,
    k_stop: f64,
    c_stop: f64,
}

impl PassiveStrut {
    /// The strut of `p` carrying `static_force_n` at stroke `offset_m`.
    pub(crate) fn new(p: &PlantParams, static_force_n: f64, offset_m: f64) -> Self {
        Self {
            static_force_n,
            offset_m,
            k_s: p.passive.k_s_n_m,
            c_s: p.passive.c_s_n_s_m,
            f_v: p.friction.f_v_n_s_m,
            f_c: p.friction.f_c_n,
            v_eps: p.friction.v_eps_m_s,
            s_min: p.stops.s_min_m,
            s_max: p.stops.s_max_m,
            k_stop: p.stops.k_stop_n_m,
            c_stop: p.stops.c_stop_n_s_m,
        }
    }

    /// Force on the body, N, up +, at stroke `s` and rate `sd`.
    #[inline(always)]
    pub(crate) fn force(&self, s: f64, sd: f64) -> f64 {
        let (ff, _) = friction(sd, self.f_v, self.f_c, self.v_eps);
        let (fs, _, _) = end_stop(s, sd, self.s_min, self.s_max, self.k_stop, self.c_stop);
        self.static_force_n - self.k_s * (s - self.offset_m) - self.c_s * sd - ff + fs
    }
}

/// State of a passive vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PState<const B: usize, const C: usize> {
    pub q: [f64; B],
    pub qd: [f64; B],
    pub zu: [f64; C],
    pub vu: [f64; C],
}

impl<const B: usize, const C: usize> PState<B, C> {
    #[inline(always)]
    fn axpy(&self, a: f64, k: &Self) -> Self {
        Self {
            q: std::array::from_fn(|j| self.q[j] + a * k.q[j]),
            qd: std::array::from_fn(|j| self.qd[j] + a * k.qd[j]),
            zu: std::array::from_fn(|j| self.zu[j] + a * k.zu[j]),
            vu: std::array::from_fn(|j| self.vu[j] + a * k.vu[j]),
        }
    }
}

/// What a passive vehicle's right-hand side produces besides the rates.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PRhs<const B: usize, const C: usize> {
    pub f: PState<B, C>,
    pub tyre: [TyreOut; C],
}

/// A passive vehicle in motion: chassis, struts, state and clock.
#[derive(Debug, Clone)]
pub(crate) struct PassiveSim<const B: usize, const C: usize> {
    pub chassis: Chassis<B, C>,
    pub struts: [PassiveStrut; C],
    pub y: PState<B, C>,
    pub t_s: f64,
    pub last: VehicleIn<B, C>,
    pub last_dt_s: f64,
    pub max_substep_s: f64,
}

impl<const B: usize, const C: usize> PassiveSim<B, C> {
    /// At `y` (a static equilibrium); `nominal` are the inputs `truth()`
    /// assumes before the first step (gravity, no payload).
    pub(crate) fn new(
        chassis: Chassis<B, C>,
        struts: [PassiveStrut; C],
        y: PState<B, C>,
        nominal: VehicleIn<B, C>,
        max_substep_s: f64,
    ) -> Self {
        Self {
            chassis,
            struts,
            y,
            t_s: 0.0,
            last: nominal,
            last_dt_s: 0.0,
            max_substep_s,
        }
    }

    /// Stroke and rate of corner `i`.
    #[inline(always)]
    fn stroke(&self, y: &PState<B, C>, i: usize) -> (f64, f64) {
        (
            self.chassis.at(i, &y.q) - y.zu[i],
            self.chassis.at(i, &y.qd) - y.vu[i],
        )
    }

    #[inline(always)]
    pub(crate) fn rhs(&self, y: &PState<B, C>, tau: f64, inp: &VehicleIn<B, C>) -> PRhs<B, C> {
        let ch = &self.chassis;
        let mut s = [0.0; C];
        let mut f_body: [f64; C] = std::array::from_fn(|i| {
            let (si, sd) = self.stroke(y, i);
            s[i] = si;
            self.struts[i].force(si, sd)
        });
        if ch.n_bars > 0 {
            let bars = ch.bar_forces(&s);
            for i in 0..C {
                f_body[i] += bars[i];
            }
        }
        let tyre: [TyreOut; C] =
            std::array::from_fn(|i| ch.tyre(i, y.zu[i], y.vu[i], tau, &inp.corner[i]));
        PRhs {
            f: PState {
                q: y.qd,
                qd: ch.body_accel(&f_body, &inp.ext),
                zu: y.vu,
                vu: std::array::from_fn(|i| {
                    ch.wheel_accel(i, f_body[i], tyre[i].f_n, &inp.corner[i])
                }),
            },
            tyre,
        }
    }

    #[inline]
    pub(crate) fn step(&mut self, dt_s: f64, inp: &VehicleIn<B, C>) {
        let Some((n, h)) = super::substeps(dt_s, self.max_substep_s) else {
            return;
        };
        let mut y = self.y;
        for k in 0..n {
            let t = k as f64 * h;
            let k1 = self.rhs(&y, t, inp).f;
            let k2 = self.rhs(&y.axpy(h / 2.0, &k1), t + h / 2.0, inp).f;
            let k3 = self.rhs(&y.axpy(h / 2.0, &k2), t + h / 2.0, inp).f;
            let k4 = self.rhs(&y.axpy(h, &k3), t + h, inp).f;
            let comb =
                |y: f64, a: f64, b: f64, c: f64, d: f64| y + h / 6.0 * (a + 2.0 * b + 2.0 * c + d);
            y = PState {
                q: std::array::from_fn(|j| comb(y.q[j], k1.q[j], k2.q[j], k3.q[j], k4.q[j])),
                qd: std::array::from_fn(|j| comb(y.qd[j], k1.qd[j], k2.qd[j], k3.qd[j], k4.qd[j])),
                zu: std::array::from_fn(|j| comb(y.zu[j], k1.zu[j], k2.zu[j], k3.zu[j], k4.zu[j])),
                vu: std::array::from_fn(|j| comb(y.vu[j], k1.vu[j], k2.vu[j], k3.vu[j], k4.vu[j])),
            };
        }
        self.y = y;
        self.t_s += dt_s;
        self.last = *inp;
        self.last_dt_s = dt_s;
    }

    /// Right-hand side at the current state (end of the last step).
    pub(crate) fn rhs_now(&self) -> PRhs<B, C> {
        self.rhs(&self.y, self.last_dt_s, &self.last)
    }

    /// Truth of corner `i` from the right-hand side `r` at the current state.
    pub(crate) fn corner_truth(&self, r: &PRhs<B, C>, i: usize) -> Truth {
        let z_s = self.chassis.at(i, &self.y.q);
        Truth {
            z_r_m: r.tyre[i].z_r_m,
            z_s_m: z_s,
            z_u_m: self.y.zu[i],
            stroke_m: z_s - self.y.zu[i],
            a_s_m_s2: self.chassis.at(i, &r.f.qd),
            a_u_m_s2: r.f.vu[i],
            tyre_force_n: r.tyre[i].f_n,
            p_b_pa: f64::NAN,
            p_a_pa: f64::NAN,
            p_gb_pa: f64::NAN,
            p_ga_pa: f64::NAN,
            stiffness_n_m: self.struts[i].k_s,
            damping_n_s_m: self.struts[i].c_s,
            spool_x: f64::NAN,
            spool_u: f64::NAN,
        }
    }
}

/// The passive baseline quarter car: the one-corner passive vehicle.
#[derive(Debug, Clone)]
pub struct PassiveCar {
    sim: PassiveSim<1, 1>,
}

impl PassiveCar {
    /// At static equilibrium on a flat road, body `body_offset_m` above ride
    /// height (the spring seat is shifted by the offset).
    pub fn new(params: &PlantParams, body_offset_m: f64) -> Result<Self, ParamError> {
        params.validate("parameters")?;
        params.check_offset(body_offset_m)?;
        let v = &params.vehicle;
        let chassis = Chassis {
            mass: [v.m_s_kg],
            geo: [[1.0]],
            wheels: [Wheel {
                m_u: v.m_u_kg,
                k_t: params.tyre.k_t_n_m,
                c_t: params.tyre.c_t_n_s_m,
                delta0: (v.m_s_kg + v.m_u_kg) * v.g_m_s2 / params.tyre.k_t_n_m,
            }],
            bars: Default::default(),
            n_bars: 0,
            g: v.g_m_s2,
        };
        let strut = PassiveStrut::new(params, v.m_s_kg * v.g_m_s2, body_offset_m);
        let y = PState {
            q: [body_offset_m],
            qd: [0.0],
            zu: [0.0],
            vu: [0.0],
        };
        let nominal = passive_quarter_inputs(&chassis, &Inputs::default());
        Ok(Self {
            sim: PassiveSim::new(chassis, [strut], y, nominal, params.solver.max_substep_s),
        })
    }
}

/// The passive quarter car's step inputs (no spool).
fn passive_quarter_inputs(ch: &Chassis<1, 1>, inputs: &Inputs) -> VehicleIn<1, 1> {
    VehicleIn {
        corner: [CornerIn::new(0.0, inputs.road_m, inputs.road_rate_m_s, 0.0)],
        ext: [-ch.mass[0] * ch.g - finite_or_zero(inputs.load_n)],
    }
}

impl Plant for PassiveCar {
    fn step(&mut self, dt_s: f64, inputs: &Inputs) {
        let inp = passive_quarter_inputs(&self.sim.chassis, inputs);
        self.sim.step(dt_s, &inp);
    }

    fn time_s(&self) -> f64 {
        self.sim.t_s
    }

    fn truth(&self) -> Truth {
        let r = self.sim.rhs_now();
        self.sim.corner_truth(&r, 0)
    }
}
