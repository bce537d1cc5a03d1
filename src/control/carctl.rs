//! The four-corner controller: modal levelling of heave, pitch and roll,
//! warp held at its neutral share, feed-forward of the load transfer from
//! a_y and a_x, and the comfort strategy per mode. One pure step for the
//! whole car: typed corner samples in, four spool requests out (for the
//! supervisor to gate). No clock, no I/O, no allocation.
//!
//! # Why modes
//! Four corners under one rigid body are a four-legged table: four stroke
//! loops with integrators each drive their own corner's height, and any
//! disagreement (a sensor offset, unequal valves, a payload) winds their
//! integrators against each other through the tyres: the body cannot warp,
//! so the oil goes into diagonal load (one diagonal's struts pushing, the
//! other's pulling) while every stroke error stays. Here the strokes are
//! transformed to heave, roll, pitch and warp ([`super::modal`]) and only the
//! three rigid-body modes are levelled, each by its own [`Pid`] (gains in
//! spool per corner metre, the paper's kind). Their commands go back to the
//! corners along the same modes, so levelling moves no oil into warp.
//!
//! # Warp: held at its neutral share by force, not by stroke
//! The warp stroke is left alone (it is not a height any corner must
//! reach; integrating it is what makes the legs fight). What warp *does*
//! set is how the load is shared between the two diagonals, and that is
//! measured: the strut forces follow from the pressures (`F = p_B·A_B −
//! p_A·A_A`), their warp force `W_F = F_FL − F_FR − F_RL + F_RR` ([`super::modal`])
//! is low-passed and driven towards its neutral value (that of the static
//! corner loads: 0 for a car symmetric left to right) by a slow
//! proportional loop along the warp mode. The valve is a flow source into a
//! gas spring, so `W_F` integrates the command: `dW_F/dt ≈ G·u_w` with `G`
//! the force rate per unit spool ([`StrutModel::force_rate_per_spool`]), and
//! `u_w = (W_F* − W_F)/(G·τ_w)` closes a first-order loop of time constant
//! `τ_w`, the gain derived from the strut at its static point. A payload or
//! a sensor offset then never builds diagonal load, and the loop stays far
//! below the levelling bandwidth (damper and friction pressure ripple is
//! filtered out). Without valid pressures the warp command is 0 (warp
//! uncommanded, which is safe: the modal levelling cannot wind it).
//!
//! # Feed-forward
//! [`super::feedforward`]: the rate of the load transfer, divided by the
//! corner's force rate per spool at its measured pressures, is added to each
//! corner's spool; the stroke each corner must take for the body to stay
//! level with the *ground* (the tyres deflect under the same load transfer)
//! is added to the roll and pitch setpoints. Both are weighted by the
//! feed-forward's weight, which ramps out when the vehicle-dynamics input is
//! lost or implausible; levelling goes on.
//!
//! # Levelling bandwidth: why the levelling sees low-passed strokes
//! The valve is a flow source into the gas spring: below the body modes the
//! stroke integrates the spool, `s(jω) ≈ K_k·u/(jω)`, with `K_k` the stroke
//! rate per unit spool of mode k: the valve's flow over the bore (0.59 m/s
//! per unit spool at the static point, `G/k_strut` with `G ≈ 7.6 kN/s` from
//! [`StrutModel::force_rate_per_spool`] and the strut's 12.9 kN/m) for heave
//! and pitch, and 36 % of that (0.21 m/s) for roll, whose stroke the anti-roll
//! bars (23 kN/m a corner against the strut's 12.9) resist. A PI of gain
//! `kp` crosses over at `kp·K_k`. Above the crossover sit the body modes
//! (heave 1.0 Hz, pitch 1.15 Hz, roll 2.0 Hz with the tyres in series),
//! where the phase of stroke over spool falls by another 180°.
//!
//! The first tuning (heave kp 4.6 / ki 2, roll 20 / 20, pitch 6 / 2, on the
//! raw strokes) put the roll loop right under its mode: measured on the
//! plant (`hil/tests/fullcar_ride.rs`, a sinusoid injected along the mode on
//! the class C road with both tracks equal, so only the injection rolls),
//! its gain stays at 1.15–1.37 from 1 to 2.2 Hz, and at 2.4 Hz it is 0.88
//! at −177°: gain margin 1.2, phase margin 9° at a crossover of 2.3 Hz. On
//! a flat road at 0.02 spool the seals stick (the seal friction's 40 N over
//! its 5 mm/s tanh scale is 8 kN·s/m of damping at tiny strokes) and damp
//! the roll mode: |L| = 0.16 at 2.2 Hz, stable.
//! A rough road keeps the seals sliding and the dampers past their blow-off
//! (where the damping coefficient is about a fifth of the bleed orifice's:
//! `K_bo` 8.3e-10 against `g_o` 2.3e-10 m³/(s·Pa)): the roll mode's damping
//! falls, its resonance lifts the loop gain above 1 where the phase is −180°, and
//! the oscillation grows until the spools saturate at ±1, whose describing
//! function brings the loop gain back to 1: the 2.2 Hz limit cycle of the
//! class C two-track road (7.9° peak roll, struts on their stops). Runs with
//! each part switched off on that road: roll levelling off, 0.46° peak roll
//! (stable); the feed-forward off (no a_y, a_x on a straight road) or the
//! supervisor's rate limit off (200 /s, far above the cycle's 2π·2.2 ≈ 14 /s),
//! the same 7.86°; the sensor noise off, 7.86°; warp loop off, 8.3°; heave
//! or pitch levelling off, 1.0° and 8.4°. The low-pass alone with the old
//! gains is stable (0.69°) but leaves the seat Wk 8 % above the passive
//! car's: the gains had to come down as well. The heave and pitch loops at
//! kp 4.6 and 6 were stable but thin (measured on a flat road at 0.1 spool:
//! gain 0.8–0.9 from 0.8 to 1.2 Hz, gain margins 2.2 and 2.0 at 1.4 and
//! 1.6 Hz), and acting on the road's stroke content they cost 26 % of seat
//! Wk even with roll off.
//!
//! The design now: a levelling loop only needs the mean ride height and slow
//! loads (payload, fuel); manoeuvre transients are the feed-forward's. Each
//! PI sees its modal stroke through a first-order low-pass (0.2 s heave and
//! pitch, 0.15 s roll: [`ModalLowpass`] for `Levelling`,
//! [`SkyhookParams::stroke_lowpass_s`] for `Skyhook`) and crosses over well
//! below its mode: `kp = ω_c/K_k` for 0.25 Hz (heave, pitch: kp 2.7) and
//! 0.37 Hz (roll: kp 11), the PI zero `ki/kp` a quarter of `ω_c` below.
//! The integrator, the filter's lag at the crossover (17–19°) and the PI
//! zero's (13°) leave about 60° by the model; measured on the plant with
//! the skyhook per mode closed: heave and pitch cross over at 0.26 Hz with
//! 45° phase margin and gain margins 3.9 and 4.4 (at 0.75 and 0.78 Hz);
//! roll at 0.55 Hz with 47° and gain margin 3.5 (at 1.47 Hz) on the class C
//! road (the skyhook terms inside the loop raise the gain it sees, 0.38 m/s
//! per unit spool at 0.2 Hz against the model's 0.21); the levelling alone,
//! roll 0.42 Hz (0.25 m/s per unit spool at 0.2 Hz, near the design's
//! 0.37 Hz), 63°, gain margin 3.2 (at 1.87 Hz). The integrators
//! are conditional ([`Pid`]): they do not wind while a mode's own output is
//! at its limit, nor ([`Pid::step_held`]) the way that would push a corner
//! clamped at the last step (the sum of the modes and the feed-forward
//! beyond ±1) further into its clamp. On the class C road the largest spool
//! is 0.53; the clamp is for what the road or a fault may still bring.
//!
//! # Comfort per mode
//! [`CarStrategy::Skyhook`] (the default) runs [`super::strategy`]'s skyhook
//! on each of heave, roll and pitch: the modal body acceleration (from the
//! four body accelerometers, same transform) gives the skyhook term, and that
//! mode's levelling PID acts on its low-passed modal stroke. The valve being
//! an integrator, the acceleration term is a skyhook damper of
//! `accel_gain·G ≈ 0.12·7.6 kN/s ≈ 0.9 kN·s/m` a corner. On the class C
//! two-track road it takes the seat Wk 4 % below the passive car's (the
//! levelling alone: 4 % above it, the valve-neutral car's 2.6 % plus the
//! levelling's slow road following), each wheel's dynamic tyre load within
//! 1.4 % of the passive car's.
//!
//! [`CarStrategy::Lqg`] puts the quarter car's LQG design
//! ([`super::lqg`], the gains file of `control.lqg.gains_file`, made with the
//! pressures every period) at every corner as the ride term, on that
//! corner's stroke (from its share of the modal setpoints), accelerations
//! and pressures, without its stroke integral. The modal levelling PIs, the
//! feed-forward and the warp loop stay as in [`CarStrategy::Levelling`].
//! The warp part of the four corners' load estimates is taken out of their
//! load feed-forward, since four strokes cannot also fix the warp force. On
//! the class C two-track road the seat Wk is 23 % below the passive car's,
//! with the wheels' DTL up to 6 % above.
//!
//! Must not: read clocks, allocate, log, or know about frames (that is the
//! frame core's business).
use super::feedforward::{
    BodyParams, FeedForward, FeedForwardParams, FfOutput, LoadTransfer, StrutModel, VehicleSample,
};
use super::lqg::{LqgGains, LqgInput, LqgState, LOAD_STATE};
use super::modal::{CarGeometry, ModalError, ModalTransform, Modes, CORNERS};
use super::pid::{Hold, Pid, PidGains};
use super::strategy::{SkyhookParams, SkyhookState};
use serde::{Deserialize, Serialize};

/// One corner's latest measurements.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CornerSample {
    /// Strut stroke, m, extension +.
    pub stroke_m: f64,
    /// Body vertical acceleration over the corner, gravity removed, m/s².
    pub body_accel_m_s2: f64,
    /// Wheel vertical acceleration, m/s².
    pub wheel_accel_m_s2: f64,
    /// Chamber B pressure, Pa absolute.
    pub p_b_pa: f64,
    /// Chamber A pressure, Pa absolute.
    pub p_a_pa: f64,
    /// Whether the pressures are valid and fresh.
    pub pressures_valid: bool,
}

/// What the controller sees at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CarInputs {
    /// Corner 0 FL, 1 FR, 2 RL, 3 RR.
    pub corners: [CornerSample; CORNERS],
    /// The latest vehicle-dynamics sample, if any was ever received.
    pub vehicle: Option<VehicleSample>,
    /// Ride-height offset requested by the vehicle, m, added to the heave
    /// setpoint.
    pub setpoint_offset_m: f64,
    /// Per corner: a new sensor sample arrived since the last instant
    /// (the LQG's filter corrects only with new samples).
    pub sensors_new: [bool; CORNERS],
    /// Per corner: new pressures arrived since the last instant.
    pub pressures_new: [bool; CORNERS],
}

/// Per-mode skyhook tuning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModalSkyhook {
    /// Heave.
    pub heave: SkyhookParams,
    /// Roll (velocity and acceleration in corner metres).
    pub roll: SkyhookParams,
    /// Pitch (likewise).
    pub pitch: SkyhookParams,
}

impl Default for ModalSkyhook {
    /// The quarter car's skyhook on every mode; roll's levelling sees its
    /// stroke through a faster filter (0.15 s), its crossover being higher
    /// (see the module doc).
    fn default() -> Self {
        let p = SkyhookParams::default();
        Self {
            heave: p,
            roll: SkyhookParams {
                stroke_lowpass_s: 0.15,
                ..p
            },
            pitch: p,
        }
    }
}

/// Time constants of the first-order low-pass on each modal stroke the
/// levelling PIDs of [`CarStrategy::Levelling`] see, s (0: none). The
/// skyhook strategy has its own per mode ([`SkyhookParams::stroke_lowpass_s`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModalLowpass {
    /// Heave, s.
    pub heave_s: f64,
    /// Roll, s.
    pub roll_s: f64,
    /// Pitch, s.
    pub pitch_s: f64,
}

impl Default for ModalLowpass {
    /// The skyhook strategy's defaults: 0.2 s on heave and pitch, 0.15 s on roll.
    fn default() -> Self {
        let s = ModalSkyhook::default();
        Self {
            heave_s: s.heave.stroke_lowpass_s,
            roll_s: s.roll.stroke_lowpass_s,
            pitch_s: s.pitch.stroke_lowpass_s,
        }
    }
}

/// What the command is made of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CarStrategy {
    /// Modal levelling on the low-passed modal strokes ([`ModalLowpass`]),
    /// plus feed-forward and warp.
    Levelling,
    /// Skyhook per mode, levelling on the low-passed modal strokes.
    Skyhook(ModalSkyhook),
    /// The quarter car's LQG design at every corner as the ride term (its
    /// filter on the corner's stroke, accelerations and pressures, its state
    /// feedback without the stroke integral, the stroke taken from the
    /// corner's setpoint), levelling on the low-passed modal strokes as
    /// [`CarStrategy::Levelling`]. The gains come from `control.lqg.gains_file`.
    Lqg,
}

/// The warp loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WarpParams {
    /// Closed-loop time constant of the warp force, s (0: warp uncommanded).
    pub time_constant_s: f64,
    /// Low-pass on the measured warp force, s.
    pub filter_s: f64,
    /// Largest warp command per corner, spool fraction.
    pub spool_limit: f64,
}

impl Default for WarpParams {
    fn default() -> Self {
        Self {
            time_constant_s: 1.0,
            filter_s: 0.2,
            spool_limit: 0.2,
        }
    }
}

/// Everything the four-corner controller needs, validated by `config`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarControlConfig {
    /// Corner positions.
    pub geometry: CarGeometry,
    /// Body mass, heights, tyre and bar rates.
    pub body: BodyParams,
    /// The strut and valve.
    pub strut: StrutModel,
    /// Ride-height (heave) setpoint, m, extension +.
    pub setpoint_m: f64,
    /// Levelling PID of heave (spool per m).
    pub heave: PidGains,
    /// Levelling PID of roll (spool per corner metre).
    pub roll: PidGains,
    /// Levelling PID of pitch (spool per corner metre).
    pub pitch: PidGains,
    /// Low-pass on the modal strokes the levelling PIDs see (strategy
    /// `Levelling`).
    pub level_lowpass: ModalLowpass,
    /// Warp loop.
    pub warp: WarpParams,
    /// Feed-forward input handling.
    pub feedforward: FeedForwardParams,
    /// Scale on the rate feed-forward (1 = the derived law).
    pub ff_rate_gain: f64,
    /// Comfort or levelling.
    pub strategy: CarStrategy,
}

impl Default for CarControlConfig {
    /// The tuning of the module doc: crossovers 0.25 Hz (heave, pitch) and
    /// 0.37 Hz (roll), the PI zeros a quarter of that below, skyhook per mode.
    fn default() -> Self {
        let level = PidGains {
            kp: 2.7,
            ki: 1.0,
            ..PidGains::default()
        };
        Self {
            geometry: CarGeometry::default(),
            body: BodyParams::default(),
            strut: StrutModel::default(),
            setpoint_m: 0.0,
            heave: level,
            roll: PidGains {
                kp: 11.0,
                ki: 6.0,
                ..PidGains::default()
            },
            pitch: level,
            level_lowpass: ModalLowpass::default(),
            warp: WarpParams::default(),
            feedforward: FeedForwardParams::default(),
            ff_rate_gain: 1.0,
            strategy: CarStrategy::Skyhook(ModalSkyhook::default()),
        }
    }
}

/// What one step produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarOutput {
    /// Spool request per corner (before the supervisor), [−1, 1].
    pub spool: [f64; CORNERS],
    /// The feed-forward's share of it.
    pub spool_ff: [f64; CORNERS],
    /// Measured modes (strokes).
    pub modes: Modes,
    /// The levelling setpoints of the modes (warp: not levelled, 0).
    pub setpoints: Modes,
    /// The modal command (spool per mode, warp included).
    pub command: Modes,
    /// The levelling PIDs' share of `command` (heave, roll, pitch; warp 0):
    /// `command` less the skyhook terms and the warp loop.
    pub command_level: Modes,
    /// Filtered warp force, N (NaN before valid pressures).
    pub warp_force_n: f64,
    /// The feed-forward input's state and weight.
    pub ff: FfOutput,
}

/// The four-corner controller. See the module doc.
#[derive(Debug, Clone)]
pub struct CarController {
    cfg: CarControlConfig,
    t: ModalTransform,
    lt: LoadTransfer,
    pids: [Pid; 3],
    /// The low-passed modal strokes of the levelling strategy, m.
    level_lp_m: [Option<f64>; 3],
    /// Each corner's spool beyond its clamp at the last step (request −
    /// applied; 0 inside), for the modal integrators' anti-windup.
    corner_excess: [f64; CORNERS],
    /// The corner pattern of one unit of heave, roll and pitch command.
    patterns: [[f64; CORNERS]; 3],
    sky: [SkyhookState; 3],
    ff: FeedForward,
    warp_force_n: Option<f64>,
    warp_target_n: f64,
    warp_gain_per_n: f64,
    static_p: [(f64, f64); CORNERS],
    /// The LQG ride term's design and per-corner filters ([`CarStrategy::Lqg`]).
    lqg_gains: Option<Box<LqgGains>>,
    lqg: [LqgState; CORNERS],
    /// Each corner's request at the last step besides the LQG ride term
    /// (levelling, warp, rate feed-forward): the ride term's share of the
    /// spool sent is the rest.
    other_request: [f64; CORNERS],
}

impl CarController {
    /// A controller at rest. Fails on a geometry the modes cannot be built from.
    pub fn new(cfg: CarControlConfig) -> Result<Self, ModalError> {
        let t = ModalTransform::new(&cfg.geometry)?;
        let lt = LoadTransfer::new(&cfg.body, &t);
        let loads = lt.static_loads_n();
        let static_p =
            std::array::from_fn(|i| (cfg.strut.p_b_static_pa(loads[i]), cfg.strut.p_a_static_pa));
        let warp_target_n = t.forces_to_modes(&loads).warp_n;
        let mut c = Self {
            pids: [Pid::new(cfg.heave), Pid::new(cfg.roll), Pid::new(cfg.pitch)],
            level_lp_m: [None; 3],
            corner_excess: [0.0; CORNERS],
            patterns: std::array::from_fn(|k| {
                let mut m = [0.0; CORNERS];
                m[k] = 1.0;
                t.to_corners(&Modes::from_array(m))
            }),
            sky: [SkyhookState::default(); 3],
            ff: FeedForward::new(cfg.feedforward),
            warp_force_n: None,
            warp_target_n,
            warp_gain_per_n: 0.0,
            static_p,
            lqg_gains: None,
            lqg: [LqgState::default(); CORNERS],
            other_request: [0.0; CORNERS],
            cfg,
            t,
            lt,
        };
        c.warp_gain_per_n = c.derive_warp_gain();
        Ok(c)
    }

    /// `1/(G·τ_w)`: G the mean of the raising and lowering force rate per
    /// unit spool of the corners at their static points.
    fn derive_warp_gain(&self) -> f64 {
        let tau = self.cfg.warp.time_constant_s;
        if tau <= 0.0 {
            return 0.0;
        }
        let loads = self.lt.static_loads_n();
        let g: f64 = (0..CORNERS)
            .map(|i| {
                let (pb, pa) = self.static_p[i];
                0.5 * (self.cfg.strut.force_rate_per_spool(pb, pa, loads[i], true)
                    + self.cfg.strut.force_rate_per_spool(pb, pa, loads[i], false))
            })
            .sum::<f64>()
            / CORNERS as f64;
        1.0 / (g * tau)
    }

    /// The configuration in use.
    pub fn config(&self) -> &CarControlConfig {
        &self.cfg
    }

    /// The modal transform.
    pub fn transform(&self) -> &ModalTransform {
        &self.t
    }

    /// The load transfer per unit a_y, a_x.
    pub fn load_transfer(&self) -> &LoadTransfer {
        &self.lt
    }

    /// The warp loop's gain, spool per N of warp force (derived).
    pub fn warp_gain_per_n(&self) -> f64 {
        self.warp_gain_per_n
    }

    /// The levelling PIDs: heave, roll, pitch.
    pub fn pids(&self) -> &[Pid; 3] {
        &self.pids
    }

    /// New tunables, bumpless (the PIDs through [`Pid::set_gains`]); the
    /// geometry, body and strut are kept (they need a restart).
    pub fn reconfigure(&mut self, cfg: &CarControlConfig) {
        let mut new = *cfg;
        new.geometry = self.cfg.geometry;
        new.body = self.cfg.body;
        new.strut = self.cfg.strut;
        self.pids[0].set_gains(new.heave);
        self.pids[1].set_gains(new.roll);
        self.pids[2].set_gains(new.pitch);
        self.ff.set_params(new.feedforward);
        if new.strategy != self.cfg.strategy {
            self.sky = [SkyhookState::default(); 3];
            self.level_lp_m = [None; 3];
            self.lqg = [LqgState::default(); CORNERS];
        }
        self.cfg = new;
        self.warp_gain_per_n = self.derive_warp_gain();
    }

    /// The LQG design of the ride term ([`CarStrategy::Lqg`]), bumpless on a
    /// change (see [`LqgState::retune`]). Allocates only on the first call (a later one copies the numbers into place).
    pub fn set_lqg_gains(&mut self, gains: &LqgGains) {
        match self.lqg_gains.as_mut() {
            Some(old) => {
                for l in &mut self.lqg {
                    l.retune(old, gains);
                }
                old.copy_numbers_from(gains);
            }
            None => self.lqg_gains = Some(Box::new(gains.clone())),
        }
    }

    /// The LQG ride term's filters, per corner.
    pub fn lqg_states(&self) -> &[LqgState; CORNERS] {
        &self.lqg
    }

    /// The spools sent at this instant (after the supervisor): the LQG ride
    /// term's filters predict with them. Neutral corners send 0.
    pub fn commit(&mut self, sent: &[f64; CORNERS]) {
        if let (CarStrategy::Lqg, Some(g)) = (self.cfg.strategy, self.lqg_gains.as_deref()) {
            for ((l, &u), &other) in self.lqg.iter_mut().zip(sent).zip(&self.other_request) {
                l.commit_without_integral(g, u, u - other);
            }
        }
    }

    /// Forget the loops' history (on entering `Active` again).
    pub fn reset(&mut self) {
        for p in &mut self.pids {
            p.reset();
        }
        self.sky = [SkyhookState::default(); 3];
        self.level_lp_m = [None; 3];
        self.corner_excess = [0.0; CORNERS];
        self.warp_force_n = None;
        self.lqg = [LqgState::default(); CORNERS];
        self.other_request = [0.0; CORNERS];
    }

    /// Anti-windup of mode `k`: its integrator may not move the way that
    /// pushes a corner clamped at the last step further into its clamp.
    fn hold(&self, k: usize) -> Hold {
        let mut h = Hold::default();
        for (x, g) in self.corner_excess.iter().zip(&self.patterns[k]) {
            let push = x * g;
            h.rise |= push > 0.0;
            h.fall |= push < 0.0;
        }
        h
    }

    /// One control instant at `now_s`, `dt_s` after the previous.
    pub fn step(&mut self, now_s: f64, dt_s: f64, inp: &CarInputs) -> CarOutput {
        let ff = self.ff.step(now_s, dt_s, inp.vehicle.as_ref());
        let strokes: [f64; CORNERS] = std::array::from_fn(|i| inp.corners[i].stroke_m);
        let modes = self.t.to_modes(&strokes);
        let w = ff.weight;

        // Setpoints: the ride height, and the strokes that keep the body
        // level with the ground while the tyres deflect.
        let tyre = self.lt.tyre_strokes_m(w * ff.a_y_m_s2, w * ff.a_x_m_s2);
        let tm = self.t.to_modes(&tyre);
        let setpoints = Modes {
            heave: self.cfg.setpoint_m + inp.setpoint_offset_m + tm.heave,
            roll: tm.roll,
            pitch: tm.pitch,
            warp: 0.0,
        };

        // Levelling (and comfort) per mode.
        let sp = [setpoints.heave, setpoints.roll, setpoints.pitch];
        let ms = [modes.heave, modes.roll, modes.pitch];
        let mut cmd = [0.0; 3];
        let mut level_cmd = [0.0; 3];
        let mut ride = [0.0; CORNERS];
        match self.cfg.strategy {
            CarStrategy::Levelling | CarStrategy::Lqg => {
                let l = self.cfg.level_lowpass;
                let tau = [l.heave_s, l.roll_s, l.pitch_s];
                for k in 0..3 {
                    let lp = match self.level_lp_m[k] {
                        Some(prev) => prev + dt_s / (tau[k] + dt_s).max(1e-12) * (ms[k] - prev),
                        None => ms[k],
                    };
                    self.level_lp_m[k] = Some(lp);
                    let hold = self.hold(k);
                    level_cmd[k] = self.pids[k].step_held(sp[k], lp, dt_s, hold);
                    cmd[k] = level_cmd[k];
                }
                if let (CarStrategy::Lqg, Some(g)) = (self.cfg.strategy, self.lqg_gains.as_deref())
                {
                    // Each corner's stroke from its share of the modal setpoints.
                    let sp_corner = self.t.to_corners(&setpoints);
                    for (i, c) in inp.corners.iter().enumerate() {
                        let y = LqgInput {
                            stroke_error_m: c.stroke_m - sp_corner[i],
                            body_accel_m_s2: c.body_accel_m_s2,
                            wheel_accel_m_s2: c.wheel_accel_m_s2,
                            p_b_pa: c.p_b_pa,
                            p_a_pa: c.p_a_pa,
                            sensors_fresh: inp.sensors_new[i],
                            pressures_fresh: inp.pressures_new[i] && c.pressures_valid,
                        };
                        ride[i] = self.lqg[i].update(g, &y);
                    }
                    // Each corner's load feed-forward holds its own stroke
                    // against its own load; the warp part of the four loads
                    // is the warp loop's (four strokes cannot also fix the
                    // warp force), so it is taken out of the ride term.
                    let kd = g.k[(0, LOAD_STATE)];
                    let loads: [f64; CORNERS] =
                        std::array::from_fn(|i| self.lqg[i].estimate()[LOAD_STATE]);
                    let warp = self.t.to_corners(&Modes {
                        heave: 0.0,
                        roll: 0.0,
                        pitch: 0.0,
                        warp: self.t.to_modes(&loads).warp,
                    });
                    for i in 0..CORNERS {
                        ride[i] += kd * warp[i];
                    }
                }
            }
            CarStrategy::Skyhook(p) => {
                let acc: [f64; CORNERS] = std::array::from_fn(|i| inp.corners[i].body_accel_m_s2);
                let am = self.t.to_modes(&acc);
                let am = [am.heave, am.roll, am.pitch];
                let params = [p.heave, p.roll, p.pitch];
                for k in 0..3 {
                    let (lp, sky) = self.sky[k].update(&params[k], ms[k], am[k], dt_s);
                    let hold = self.hold(k);
                    level_cmd[k] = self.pids[k].step_held(sp[k], lp, dt_s, hold);
                    cmd[k] = level_cmd[k] + sky;
                }
            }
        }

        // Warp force from the pressures, towards its neutral value.
        let pressures_ok = inp
            .corners
            .iter()
            .all(|c| c.pressures_valid && c.p_b_pa.is_finite() && c.p_a_pa.is_finite());
        let mut u_w = 0.0;
        if pressures_ok {
            let f: [f64; CORNERS] = std::array::from_fn(|i| {
                self.cfg
                    .strut
                    .force_n(inp.corners[i].p_b_pa, inp.corners[i].p_a_pa)
            });
            let wf = self.t.forces_to_modes(&f).warp_n;
            let a = dt_s / (self.cfg.warp.filter_s + dt_s).max(1e-12);
            let filt = match self.warp_force_n {
                Some(prev) => prev + a * (wf - prev),
                None => wf,
            };
            self.warp_force_n = Some(filt);
            // The warp command goes to each corner as ±¼ of it.
            let l = 4.0 * self.cfg.warp.spool_limit;
            u_w = (self.warp_gain_per_n * (self.warp_target_n - filt)).clamp(-l, l);
        } else {
            self.warp_force_n = None;
        }

        let command = Modes {
            heave: cmd[0],
            roll: cmd[1],
            pitch: cmd[2],
            warp: u_w,
        };
        let level = self.t.to_corners(&command);

        // Rate feed-forward: the load transfer's rate over the force rate
        // per spool at the corner's pressures.
        let rate = self.lt.strut_n(ff.a_y_rate_m_s3, ff.a_x_rate_m_s3);
        let loads = self.lt.static_loads_n();
        let spool_ff: [f64; CORNERS] = std::array::from_fn(|i| {
            let c = &inp.corners[i];
            let (pb, pa) = if pressures_ok {
                (c.p_b_pa, c.p_a_pa)
            } else {
                self.static_p[i]
            };
            let dfdt = w * self.cfg.ff_rate_gain * rate[i];
            let g = self
                .cfg
                .strut
                .force_rate_per_spool(pb, pa, loads[i], dfdt >= 0.0);
            if g > 0.0 {
                (dfdt / g).clamp(-1.0, 1.0)
            } else {
                0.0
            }
        });
        self.other_request = std::array::from_fn(|i| level[i] + spool_ff[i]);
        let request: [f64; CORNERS] = std::array::from_fn(|i| level[i] + ride[i] + spool_ff[i]);
        let spool = request.map(|u| u.clamp(-1.0, 1.0));
        self.corner_excess = std::array::from_fn(|i| request[i] - spool[i]);
        CarOutput {
            spool,
            spool_ff,
            modes,
            setpoints,
            command,
            command_level: Modes {
                heave: level_cmd[0],
                roll: level_cmd[1],
                pitch: level_cmd[2],
                warp: 0.0,
            },
            warp_force_n: self.warp_force_n.unwrap_or(f64::NAN),
            ff,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::feedforward::{FfStatus, VehicleDynamics};

    fn level_inputs(strokes: [f64; 4]) -> CarInputs {
        let s = StrutModel::default();
        let load = 1200.0 * 9.81 / 4.0;
        CarInputs {
            corners: std::array::from_fn(|i| CornerSample {
                stroke_m: strokes[i],
                p_b_pa: s.p_b_static_pa(load),
                p_a_pa: s.p_a_static_pa,
                pressures_valid: true,
                ..Default::default()
            }),
            vehicle: None,
            setpoint_offset_m: 0.0,
            sensors_new: [true; 4],
            pressures_new: [true; 4],
        }
    }

    #[test]
    fn a_heave_error_commands_all_corners_alike_and_no_warp() {
        let cfg = CarControlConfig::default();
        let mut c = CarController::new(cfg).unwrap();
        let out = c.step(0.0, 1e-3, &level_inputs([0.01; 4]));
        assert!((out.modes.heave - 0.01).abs() < 1e-15);
        // P on 10 mm (the filter starts at the first stroke), plus one step
        // of integral; the body does not accelerate: no skyhook term.
        let expect = -(cfg.heave.kp * 0.01 + cfg.heave.ki * 0.01 * 1e-3);
        for u in out.spool {
            assert!(
                (u - out.spool[0]).abs() < 1e-15 && (u - expect).abs() < 1e-12,
                "{u} vs {expect}"
            );
        }
        assert_eq!(out.command.warp, 0.0);
        assert_eq!(out.command_level.heave, out.command.heave);
    }

    #[test]
    fn levelling_sees_the_modal_strokes_low_passed() {
        // A roll stroke step of 10 mm after rest: the roll PI sees
        // 10 mm·dt/(τ + dt) at once, and the filter's response after.
        let cfg = CarControlConfig {
            strategy: CarStrategy::Levelling,
            ..CarControlConfig::default()
        };
        let tau = cfg.level_lowpass.roll_s;
        let mut c = CarController::new(cfg).unwrap();
        c.step(0.0, 1e-3, &level_inputs([0.0; 4]));
        let r = 0.01;
        let out = c.step(1e-3, 1e-3, &level_inputs([r, -r, r, -r]));
        assert!((out.modes.roll - r).abs() < 1e-15);
        let seen = r * 1e-3 / (tau + 1e-3);
        let expect = -(cfg.roll.kp * seen + cfg.roll.ki * seen * 1e-3);
        assert!(
            (out.command.roll - expect).abs() < 1e-12,
            "{} vs {expect}",
            out.command.roll
        );
        // One time constant later the PI sees 1 − 1/e of it.
        let mut out = out;
        let n = (tau / 1e-3).round() as usize;
        for k in 0..n - 1 {
            out = c.step((k + 2) as f64 * 1e-3, 1e-3, &level_inputs([r, -r, r, -r]));
        }
        let p_share = out.command.roll - c.pids()[1].integral();
        let seen = -p_share / cfg.roll.kp;
        assert!((seen / r - (1.0 - (-1.0f64).exp())).abs() < 0.01, "{seen}");
        // A heave the PIs do not see unfiltered either, and reset forgets.
        c.reset();
        let out = c.step(1.0, 1e-3, &level_inputs([0.0; 4]));
        assert_eq!(out.command.roll, 0.0);
    }

    #[test]
    fn integrators_do_not_wind_against_a_clamped_corner() {
        // Heave and roll each ask 0.6 of spool (within their own limits):
        // the left corners are asked 1.2 and clamped at 1, the right ones 0.
        let cfg = CarControlConfig {
            strategy: CarStrategy::Levelling,
            ..CarControlConfig::default()
        };
        let (h, r) = (-0.6 / cfg.heave.kp, -0.6 / cfg.roll.kp);
        let inp = level_inputs([h + r, h - r, h + r, h - r]);
        let mut c = CarController::new(cfg).unwrap();
        let mut out = c.step(0.0, 1e-3, &inp);
        for k in 1..2000 {
            out = c.step(k as f64 * 1e-3, 1e-3, &inp);
        }
        assert_eq!(out.spool[0], 1.0);
        assert_eq!(out.spool[2], 1.0);
        // One step of integral (before the clamp was seen), no more.
        let one = |g: &PidGains, e: f64| g.ki * e * 1e-3;
        assert!(
            (c.pids()[0].integral() - one(&cfg.heave, -h)).abs() < 1e-12,
            "{}",
            c.pids()[0].integral()
        );
        assert!(
            (c.pids()[1].integral() - one(&cfg.roll, -r)).abs() < 1e-12,
            "{}",
            c.pids()[1].integral()
        );
        // Without the clamp the same errors integrate.
        let small = level_inputs([0.1 * (h + r), 0.1 * (h - r), 0.1 * (h + r), 0.1 * (h - r)]);
        let mut c = CarController::new(cfg).unwrap();
        for k in 0..2000 {
            c.step(k as f64 * 1e-3, 1e-3, &small);
        }
        assert!(c.pids()[0].integral() > 1000.0 * one(&cfg.heave, -0.1 * h));
    }

    #[test]
    fn a_warp_of_the_strokes_is_not_levelled() {
        // Four-legged table: one corner reads 4 mm high against the other
        // three. Four stroke integrators would wind against each other; the
        // modal levelling sees heave, roll and pitch of 1 mm each and no
        // command that would load the diagonal.
        let mut c = CarController::new(CarControlConfig::default()).unwrap();
        let inp = level_inputs([0.004, 0.0, 0.0, 0.0]);
        let mut out = None;
        for k in 0..5000 {
            out = Some(c.step(k as f64 * 1e-3, 1e-3, &inp));
        }
        let out = out.unwrap();
        let m = out.modes;
        assert!(
            (m.heave - 0.001).abs() < 1e-15 && (m.warp - 0.004).abs() < 1e-15,
            "{m:?}"
        );
        // The pressures show no warp force: the warp command stays 0, and
        // the spool pattern has no diagonal component.
        let u = out.spool;
        assert!((u[0] - u[1] - u[2] + u[3]).abs() < 1e-12, "{u:?}");
        assert_eq!(out.command.warp, 0.0);
    }

    #[test]
    fn a_warp_force_is_driven_back_along_the_diagonal() {
        let mut c = CarController::new(CarControlConfig::default()).unwrap();
        let mut inp = level_inputs([0.0; 4]);
        // 400 N of diagonal load: FL and RR +100 N, FR and RL −100 N.
        for (i, sign) in [1.0, -1.0, -1.0, 1.0].iter().enumerate() {
            inp.corners[i].p_b_pa += sign * 100.0 / 5e-4;
        }
        let out = c.step(0.0, 1e-3, &inp);
        assert!(
            (out.warp_force_n - 400.0).abs() < 1e-6,
            "{}",
            out.warp_force_n
        );
        // u_w = −W/(G·τ): lowers FL and RR, raises FR and RL, ±¼ each.
        let u = out.spool;
        assert!(
            u[0] < 0.0 && u[3] < 0.0 && u[1] > 0.0 && u[2] > 0.0,
            "{u:?}"
        );
        let expect = -400.0 * c.warp_gain_per_n() / 4.0;
        assert!((u[0] - expect).abs() < 1e-12, "{u:?} vs {expect}");
        // G at the static point ≈ 7.9 kN/s, τ_w 1 s.
        assert!(
            (c.warp_gain_per_n() * 7.9e3 - 1.0).abs() < 0.05,
            "{}",
            c.warp_gain_per_n()
        );
        // Without valid pressures: warp uncommanded.
        inp.corners[2].pressures_valid = false;
        let out = c.step(1e-3, 1e-3, &inp);
        assert_eq!(out.command.warp, 0.0);
        assert!(out.warp_force_n.is_nan());
    }

    #[test]
    fn a_left_turn_feeds_oil_to_the_right_and_sets_the_tyre_lean() {
        let mut c = CarController::new(CarControlConfig::default()).unwrap();
        let mut inp = level_inputs([0.0; 4]);
        let mut out = None;
        // a_y ramps at 20 m/s³ from 0.6 s (the weight has ramped in by
        // then), 100 Hz samples.
        for k in 0..800 {
            let t = k as f64 * 1e-3;
            if k % 10 == 0 {
                let a_y = 20.0 * (t - 0.6).max(0.0);
                inp.vehicle = Some(VehicleSample {
                    rx_s: t,
                    sample_s: t,
                    dynamics: VehicleDynamics {
                        a_y_m_s2: a_y,
                        yaw_rate_rad_s: a_y / 22.0,
                        speed_m_s: 22.0,
                        ..Default::default()
                    },
                    valid: true,
                });
            }
            out = Some(c.step(t + 2e-4, 1e-3, &inp));
        }
        let out = out.unwrap();
        assert_eq!(out.ff.status, FfStatus::Active);
        let u = out.spool_ff;
        // Right side (1, 3) raised, left lowered, by the derived law:
        // dF/dt = 20 m/s³ · M·(h − h_rc)/(2t) ≈ 3.5 kN/s at ≈ 7.6 kN/s per spool.
        assert!(
            u[1] > 0.0 && u[3] > 0.0 && u[0] < 0.0 && u[2] < 0.0,
            "{u:?}"
        );
        assert!(u[1] > 0.35 && u[1] < 0.6, "{u:?}");
        // The roll setpoint leans the suspension into the turn (right
        // side extends: roll negative) by the tyres' deflection.
        assert!(out.setpoints.roll < 0.0, "{:?}", out.setpoints);
    }

    #[test]
    fn skyhook_acts_per_mode_from_the_four_accelerometers() {
        let cfg = CarControlConfig {
            strategy: CarStrategy::Skyhook(ModalSkyhook::default()),
            ..CarControlConfig::default()
        };
        // The body accelerating up as a whole: every corner lowers alike.
        let mut c = CarController::new(cfg).unwrap();
        let mut inp = level_inputs([0.0; 4]);
        for s in &mut inp.corners {
            s.body_accel_m_s2 = 2.0;
        }
        let mut out = None;
        for k in 0..50 {
            out = Some(c.step(k as f64 * 1e-3, 1e-3, &inp));
        }
        let u = out.unwrap().spool;
        assert!(
            u.iter().all(|&x| x < 0.0 && (x - u[0]).abs() < 1e-12),
            "{u:?}"
        );
        // Rolling to the left (left side accelerating up): the left corners
        // lower, the right ones raise, by the same amount; no heave, no warp.
        let mut c = CarController::new(cfg).unwrap();
        let mut inp = level_inputs([0.0; 4]);
        for (i, a) in [2.0, -2.0, 2.0, -2.0].iter().enumerate() {
            inp.corners[i].body_accel_m_s2 = *a;
        }
        let mut out = None;
        for k in 0..50 {
            out = Some(c.step(k as f64 * 1e-3, 1e-3, &inp));
        }
        let o = out.unwrap();
        let u = o.spool;
        assert!(
            u[0] < 0.0 && u[2] < 0.0 && u[1] > 0.0 && u[3] > 0.0,
            "{u:?}"
        );
        assert!(
            (u[0] + u[1]).abs() < 1e-12 && (u[0] - u[2]).abs() < 1e-12,
            "{u:?}"
        );
        assert!(o.command.heave.abs() < 1e-15 && o.command.pitch.abs() < 1e-15);
    }
}
