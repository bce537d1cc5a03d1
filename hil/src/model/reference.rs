//! Tight-tolerance reference solution of the hydropneumatic plant, for tests.
//!
//! [`ReferenceCar`] integrates exactly the equations of [`super::HydroCar`]
//! (the same right-hand side, the same inputs convention: spool and load held,
//! road ramped over each `step` call, spool stop projected after each step)
//! with an adaptive explicit Dormand–Prince 5(4) method at a relative
//! tolerance of 1e-9 by default. It restarts at every `step` boundary, where
//! the inputs jump. Explicit: its steps are bounded by the plant's stiffness
//! (tens of µs) as well as by the tolerance, so it runs roughly 100× slower
//! than real time — never use it in the bench. The step loop has no I/O and no
//! allocation.
use super::chassis::VehicleIn;
use super::hydro::{quarter_inputs, quarter_model, quarter_static, Model, VState};
use super::params::{ParamError, PlantParams};
use super::strut::{NC, VOA, VOB, VU, WA, WB};
use super::{Inputs, Plant, StaticState, Truth};

/// Absolute error scales of a corner's states (same units as the state); the
/// integrated valve flow is bookkeeping, not error-controlled.
const ATOL_CORNER: [f64; NC] = [
    1e-12,
    1e-11,
    1e-18,
    1e-18,
    1e-15,
    1e-15,
    1e-11,
    1e-9,
    f64::INFINITY,
];
/// Absolute error scales of the body's positions (m, rad) and velocities.
const ATOL_Q: f64 = 1e-12;
const ATOL_QD: f64 = 1e-11;

/// The Dormand–Prince solver around a vehicle's equations (any number of
/// corners): the reference of the quarter car and of the full car.
#[derive(Debug, Clone)]
pub(crate) struct Reference<const B: usize, const C: usize> {
    pub model: Model<B, C>,
    pub y: VState<B, C>,
    pub t_s: f64,
    h_s: f64,
    rtol: f64,
    pub last: VehicleIn<B, C>,
    pub last_dt_s: f64,
    pub steps: u64,
    pub rejected: u64,
}

/// The reference solver around the hydropneumatic quarter car.
#[derive(Debug, Clone)]
pub struct ReferenceCar {
    r: Reference<1, 1>,
    /// Accepted steps since the start.
    pub steps: u64,
    /// Rejected steps since the start.
    pub rejected: u64,
}

// Dormand–Prince 5(4) tableau.
const C_DP: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// 5th-order minus 4th-order weights.
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

impl<const B: usize, const C: usize> Reference<B, C> {
    /// From `y`, relative tolerance `rtol`; `nominal` are the inputs
    /// `truth()` assumes before the first step.
    pub(crate) fn new(
        model: Model<B, C>,
        y: VState<B, C>,
        nominal: VehicleIn<B, C>,
        rtol: f64,
    ) -> Self {
        Self {
            model,
            y,
            t_s: 0.0,
            h_s: 1e-5,
            rtol,
            last: nominal,
            last_dt_s: 0.0,
            steps: 0,
            rejected: 0,
        }
    }

    fn rhs(&self, y: &VState<B, C>, tau: f64, inp: &VehicleIn<B, C>) -> VState<B, C> {
        self.model.rhs(y, &self.model.evals_values(y), tau, inp).f
    }

    /// Largest scaled error component of the embedded estimate `e` (already
    /// times `h`) between `y` and `ys`.
    fn err(&self, e: &VState<B, C>, y: &VState<B, C>, ys: &VState<B, C>) -> f64 {
        let mut err = 0.0f64;
        let mut put = |e: f64, a: f64, b: f64, atol: f64| {
            let sc = atol + self.rtol * a.abs().max(b.abs());
            err = err.max((e / sc).abs());
        };
        for j in 0..B {
            put(e.q[j], y.q[j], ys.q[j], ATOL_Q);
            put(e.qd[j], y.qd[j], ys.qd[j], ATOL_QD);
        }
        for i in 0..C {
            for (k, atol) in ATOL_CORNER.iter().enumerate() {
                put(e.c[i][k], y.c[i][k], ys.c[i][k], *atol);
            }
        }
        err
    }

    /// Advance by `dt_s` with `inp` held (road ramped), restarting at the
    /// step boundary where the inputs jump.
    pub(crate) fn step(&mut self, dt_s: f64, inp: &VehicleIn<B, C>) {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        let mut tau = 0.0;
        let mut h = self.h_s.min(dt_s);
        let mut y = self.y;
        let mut k = [VState::<B, C>::zeros(); 7];
        k[0] = self.rhs(&y, tau, inp);
        while tau < dt_s {
            let last = tau + h >= dt_s * (1.0 - 1e-12);
            if last {
                h = dt_s - tau;
            }
            for s in 1..7 {
                let mut ys = y;
                for (j, a) in A[s].iter().enumerate().take(s) {
                    if *a != 0.0 {
                        ys = ys.axpy(h * a, &k[j]);
                    }
                }
                k[s] = self.rhs(&ys, tau + C_DP[s] * h, inp);
                if s == 6 {
                    // FSAL: stage 7 is evaluated at the 5th-order solution.
                    let mut e = VState::zeros();
                    for (m, em) in E.iter().enumerate() {
                        e = e.axpy(h * em, &k[m]);
                    }
                    let err = self.err(&e, &y, &ys);
                    if err <= 1.0 || h < 1e-12 {
                        let mut y_new = ys;
                        Model::project(&mut y_new);
                        let projected = y_new != ys;
                        y = y_new;
                        tau += h;
                        self.steps += 1;
                        if projected {
                            k[6] = self.rhs(&y, tau, inp);
                        }
                        k[0] = k[6];
                        let fac = if err == 0.0 {
                            5.0
                        } else {
                            (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
                        };
                        if !last {
                            self.h_s = h * fac;
                        }
                        h *= fac;
                        if last {
                            tau = dt_s;
                        }
                    } else {
                        self.rejected += 1;
                        h *= (0.9 * err.powf(-0.2)).clamp(0.1, 0.9);
                    }
                }
            }
        }
        self.y = y;
        self.t_s += dt_s;
        self.last = *inp;
        self.last_dt_s = dt_s;
    }

    /// Truth of corner `i` at the current state.
    pub(crate) fn corner_truth(&self, i: usize) -> Truth {
        let h = self.model.evals(&self.y);
        let r = self.model.rhs(&self.y, &h, self.last_dt_s, &self.last);
        self.model.corner_truth(&self.y, &h, &r, i, &self.last)
    }
}

impl ReferenceCar {
    /// Same initial state as [`super::HydroCar::new`]; relative tolerance `rtol`.
    pub fn new(params: &PlantParams, body_offset_m: f64, rtol: f64) -> Result<Self, ParamError> {
        let model = quarter_model(params)?;
        params.check_offset(body_offset_m)?;
        let y = quarter_static(&model, body_offset_m);
        let nominal = quarter_inputs(&model.chassis, &Inputs::default());
        Ok(Self {
            r: Reference::new(model, y, nominal, rtol),
            steps: 0,
            rejected: 0,
        })
    }

    /// Oil held by chambers and accumulators, m³ (as [`super::HydroCar::oil_volume_m3`]).
    pub fn oil_volume_m3(&self) -> f64 {
        let c = &self.r.y.c[0];
        c[WB] + c[WA] + c[VOB] + c[VOA]
    }

    /// Set body and wheel velocities, m/s.
    pub fn set_velocities(&mut self, v_s_m_s: f64, v_u_m_s: f64) {
        self.r.y.qd[0] = v_s_m_s;
        self.r.y.c[0][VU] = v_u_m_s;
    }
}

impl Plant for ReferenceCar {
    fn step(&mut self, dt_s: f64, inputs: &Inputs) {
        let inp = quarter_inputs(&self.r.model.chassis, inputs);
        self.r.step(dt_s, &inp);
        self.steps = self.r.steps;
        self.rejected = self.r.rejected;
    }

    fn time_s(&self) -> f64 {
        self.r.t_s
    }

    fn truth(&self) -> Truth {
        self.r.corner_truth(0)
    }

    fn static_state(&self) -> Option<StaticState> {
        let (p_b_pa, p_a_pa) = self.r.model.struts[0].static_pressures_pa();
        Some(StaticState { p_b_pa, p_a_pa })
    }
}
