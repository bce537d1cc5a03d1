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
use super::hydro::{Dynamics, State, StepInputs, N};
use super::params::{ParamError, PlantParams};
use super::{Inputs, Plant, StaticState, Truth};

/// Absolute error scales of the states (same units as the state).
const ATOL: [f64; N] = [
    1e-12, 1e-11, 1e-12, 1e-11, 1e-18, 1e-18, 1e-15, 1e-15, 1e-11, 1e-9,
];

/// The reference solver around the hydropneumatic equations.
#[derive(Debug, Clone)]
pub struct ReferenceCar {
    dy: Dynamics,
    y: State,
    q_m3: f64,
    t_s: f64,
    h_s: f64,
    rtol: f64,
    last: StepInputs,
    last_dt_s: f64,
    /// Accepted steps since the start.
    pub steps: u64,
    /// Rejected steps since the start.
    pub rejected: u64,
}

// Dormand–Prince 5(4) tableau.
const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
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

impl ReferenceCar {
    /// Same initial state as [`super::HydroCar::new`]; relative tolerance `rtol`.
    pub fn new(params: &PlantParams, body_offset_m: f64, rtol: f64) -> Result<Self, ParamError> {
        let dy = Dynamics::new(params)?;
        params.check_offset(body_offset_m)?;
        let y = dy.static_state(body_offset_m);
        Ok(Self {
            dy,
            y,
            q_m3: 0.0,
            t_s: 0.0,
            h_s: 1e-5,
            rtol,
            last: StepInputs::default(),
            last_dt_s: 0.0,
            steps: 0,
            rejected: 0,
        })
    }

    /// Oil held by chambers and accumulators, m³ (as [`super::HydroCar::oil_volume_m3`]).
    pub fn oil_volume_m3(&self) -> f64 {
        use super::hydro::{VOA, VOB, WA, WB};
        self.y[WB] + self.y[WA] + self.y[VOB] + self.y[VOA]
    }

    /// Set body and wheel velocities, m/s.
    pub fn set_velocities(&mut self, v_s_m_s: f64, v_u_m_s: f64) {
        use super::hydro::{VS, VU};
        self.y[VS] = v_s_m_s;
        self.y[VU] = v_u_m_s;
    }

    fn rhs(&self, y: &State, tau: f64, inp: &StepInputs) -> (State, f64) {
        let e = self.dy.eval::<false>(y, tau, inp);
        (e.f, e.fq)
    }
}

impl Plant for ReferenceCar {
    fn step(&mut self, dt_s: f64, inputs: &Inputs) {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        let inp = StepInputs::new(inputs);
        let mut tau = 0.0;
        let mut h = self.h_s.min(dt_s);
        let (mut y, mut q) = (self.y, self.q_m3);
        let mut k = [State::zeros(); 7];
        let mut kq = [0.0; 7];
        (k[0], kq[0]) = self.rhs(&y, tau, &inp);
        while tau < dt_s {
            let last = tau + h >= dt_s * (1.0 - 1e-12);
            if last {
                h = dt_s - tau;
            }
            for s in 1..7 {
                let mut ys = y;
                let mut qs = q;
                for (j, a) in A[s].iter().enumerate().take(s) {
                    if *a != 0.0 {
                        ys += k[j] * (h * a);
                        qs += kq[j] * h * a;
                    }
                }
                (k[s], kq[s]) = self.rhs(&ys, tau + C[s] * h, &inp);
                if s == 6 {
                    // FSAL: stage 7 is evaluated at the 5th-order solution.
                    let mut err = 0.0f64;
                    for i in 0..N {
                        let mut e = 0.0;
                        for (m, em) in E.iter().enumerate() {
                            e += em * k[m][i];
                        }
                        let sc = ATOL[i] + self.rtol * y[i].abs().max(ys[i].abs());
                        err = err.max((h * e / sc).abs());
                    }
                    if err <= 1.0 || h < 1e-12 {
                        let mut y_new = ys;
                        Dynamics::project(&mut y_new);
                        let projected = y_new != ys;
                        y = y_new;
                        q = qs;
                        tau += h;
                        self.steps += 1;
                        if projected {
                            (k[6], kq[6]) = self.rhs(&y, tau, &inp);
                        }
                        k[0] = k[6];
                        kq[0] = kq[6];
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
        self.q_m3 = q;
        self.t_s += dt_s;
        self.last = inp;
        self.last_dt_s = dt_s;
    }

    fn time_s(&self) -> f64 {
        self.t_s
    }

    fn truth(&self) -> Truth {
        self.dy.truth(&self.y, self.last_dt_s, &self.last)
    }

    fn static_state(&self) -> Option<StaticState> {
        Some(self.dy.static_pressures())
    }
}
