//! Parameters of the hydropneumatic and passive plants: the quarter car and
//! the full car (`[fullcar]`: body, geometry, anti-roll bars).
//!
//! Raw TOML (serde, unknown keys rejected) is parsed into [`PlantParams`], then
//! validated: every error names the key (`section.key`) and what is allowed.
//! Every default is the value in the table of `docs/model.md`; nothing here
//! is a constant in the physics code. SI units; pressures absolute; the unit is
//! in every key name. This module does no physics and reads a file only in
//! [`PlantParams::load`].
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Why a parameter set was rejected.
#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    /// The file could not be read.
    /// The cause is in the message, not also a `source()`: a chain printer
    /// (anyhow's `{:#}`) would print it twice.
    #[error("{path}: cannot read plant parameters: {error}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        error: std::io::Error,
    },
    /// The text is not valid TOML or has an unknown key or a wrong type.
    #[error("{origin}:{line}:{column}: {message}")]
    Toml {
        /// File name or other origin of the text.
        origin: String,
        /// 1-based line of the error (0 if unknown).
        line: usize,
        /// 1-based column of the error (0 if unknown).
        column: usize,
        /// What the TOML parser said.
        message: String,
    },
    /// A value is out of its allowed range.
    #[error("{origin}: `{key}` = {value}: {allowed}")]
    Invalid {
        /// File name or other origin of the parameters.
        origin: String,
        /// `section.key` of the offending parameter.
        key: String,
        /// The value given (or derived from it).
        value: f64,
        /// What is allowed, and why.
        allowed: String,
    },
}

/// `[vehicle]`: masses and gravity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Vehicle {
    /// Sprung mass (a quarter of the body), kg.
    pub m_s_kg: f64,
    /// Unsprung mass (wheel, hub, brake, half the links), kg.
    pub m_u_kg: f64,
    /// Gravitational acceleration, m/s².
    pub g_m_s2: f64,
}

impl Default for Vehicle {
    fn default() -> Self {
        Self {
            m_s_kg: 300.0,
            m_u_kg: 40.0,
            g_m_s2: 9.81,
        }
    }
}

/// `[tyre]`: point-contact tyre that can lift off.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tyre {
    /// Vertical stiffness, N/m.
    pub k_t_n_m: f64,
    /// Vertical damping (acts only in contact and while the force is ≥ 0), N·s/m.
    pub c_t_n_s_m: f64,
    /// Rolling radius for the road envelope filter, m (used by the road, not the plant).
    pub radius_m: f64,
}

impl Default for Tyre {
    fn default() -> Self {
        Self {
            k_t_n_m: 190_000.0,
            c_t_n_s_m: 50.0,
            radius_m: 0.30,
        }
    }
}

/// `[cylinder]`: double-acting strut; chamber B full bore, chamber A rod annulus.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Cylinder {
    /// Full-bore piston area (chamber B), m².
    pub area_b_m2: f64,
    /// Annulus area (chamber A, bore minus rod), m².
    pub area_a_m2: f64,
    /// Chamber B oil volume at mid-stroke `s = 0`, including the hose, m³.
    pub volume_b0_m3: f64,
    /// Chamber A oil volume at mid-stroke `s = 0`, including the hose, m³.
    pub volume_a0_m3: f64,
    /// Chosen static pressure of chamber A, Pa absolute; static `p_B` follows
    /// from the force balance.
    pub p_a_static_pa: f64,
}

impl Default for Cylinder {
    fn default() -> Self {
        Self {
            area_b_m2: 5.0e-4,
            area_a_m2: 3.0e-4,
            volume_b0_m3: 60e-6,
            volume_a0_m3: 40e-6,
            p_a_static_pa: 15e5,
        }
    }
}

/// `[stops]`: elastic end stops of the strut.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Stops {
    /// Bump (compression) stop position, m (negative).
    pub s_min_m: f64,
    /// Rebound (extension) stop position, m (positive).
    pub s_max_m: f64,
    /// Stop stiffness, N/m.
    pub k_stop_n_m: f64,
    /// Stop damping, N·s/m.
    pub c_stop_n_s_m: f64,
}

impl Default for Stops {
    fn default() -> Self {
        Self {
            s_min_m: -0.09,
            s_max_m: 0.09,
            k_stop_n_m: 5e5,
            c_stop_n_s_m: 5e3,
        }
    }
}

/// `[oil]`: hydraulic fluid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Oil {
    /// Effective bulk modulus (oil, hose and barrel compliance), Pa.
    pub bulk_modulus_pa: f64,
    /// Density, kg/m³.
    pub density_kg_m3: f64,
    /// Cavitation floor: a chamber pressure does not fall below it, Pa absolute.
    pub p_min_pa: f64,
}

impl Default for Oil {
    fn default() -> Self {
        Self {
            bulk_modulus_pa: 1.2e9,
            density_kg_m3: 870.0,
            p_min_pa: 1e3,
        }
    }
}

/// `[orifice_b]` / `[orifice_a]`: bleed orifice of a damping manifold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Orifice {
    /// Discharge coefficient, 1.
    pub c_d: f64,
    /// Orifice area, m².
    pub area_m2: f64,
    /// Pressure drop below which the turbulent law is regularised to linear, Pa.
    pub dp_transition_pa: f64,
}

impl Orifice {
    fn default_b() -> Self {
        Self {
            c_d: 0.7,
            area_m2: 6.76e-6,
            dp_transition_pa: 10e5,
        }
    }
    fn default_a() -> Self {
        Self {
            c_d: 0.7,
            area_m2: 2.68e-5,
            dp_transition_pa: 10e5,
        }
    }
}

/// A partial `[orifice_*]` section: the keys given override that orifice's
/// own defaults (B and A differ, so a plain `serde(default)` cannot serve).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PartialOrifice {
    c_d: Option<f64>,
    area_m2: Option<f64>,
    dp_transition_pa: Option<f64>,
}

impl PartialOrifice {
    fn over(self, d: Orifice) -> Orifice {
        Orifice {
            c_d: self.c_d.unwrap_or(d.c_d),
            area_m2: self.area_m2.unwrap_or(d.area_m2),
            dp_transition_pa: self.dp_transition_pa.unwrap_or(d.dp_transition_pa),
        }
    }
}

fn orifice_b<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Orifice, D::Error> {
    Ok(PartialOrifice::deserialize(d)?.over(Orifice::default_b()))
}

fn orifice_a<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Orifice, D::Error> {
    Ok(PartialOrifice::deserialize(d)?.over(Orifice::default_a()))
}

/// `[blow_off]`: blow-off valves in both directions of both manifolds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BlowOff {
    /// Cracking pressure drop, Pa.
    pub dp_crack_pa: f64,
    /// Flow gain above cracking, m³/(s·Pa).
    pub k_m3_s_pa: f64,
}

impl Default for BlowOff {
    fn default() -> Self {
        Self {
            dp_crack_pa: 10e5,
            k_m3_s_pa: 8.3e-10,
        }
    }
}

/// `[accumulator_b]` / `[accumulator_a]`: diaphragm gas spring.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Accumulator {
    /// Total (gas + oil) volume, m³.
    pub volume_m3: f64,
    /// Gas precharge with no oil inside, Pa absolute (isothermal precharge).
    pub precharge_pa: f64,
    /// Polytropic exponent from the static state, 1 (1 isothermal .. 1.4 adiabatic).
    pub polytropic_n: f64,
}

impl Accumulator {
    fn default_b() -> Self {
        Self {
            volume_m3: 0.40e-3,
            precharge_pa: 35e5,
            polytropic_n: 1.4,
        }
    }
    fn default_a() -> Self {
        Self {
            volume_m3: 0.20e-3,
            precharge_pa: 10e5,
            polytropic_n: 1.4,
        }
    }
}

/// A partial `[accumulator_*]` section over that accumulator's own defaults.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PartialAccumulator {
    volume_m3: Option<f64>,
    precharge_pa: Option<f64>,
    polytropic_n: Option<f64>,
}

impl PartialAccumulator {
    fn over(self, d: Accumulator) -> Accumulator {
        Accumulator {
            volume_m3: self.volume_m3.unwrap_or(d.volume_m3),
            precharge_pa: self.precharge_pa.unwrap_or(d.precharge_pa),
            polytropic_n: self.polytropic_n.unwrap_or(d.polytropic_n),
        }
    }
}

fn accumulator_b<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Accumulator, D::Error> {
    Ok(PartialAccumulator::deserialize(d)?.over(Accumulator::default_b()))
}

fn accumulator_a<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Accumulator, D::Error> {
    Ok(PartialAccumulator::deserialize(d)?.over(Accumulator::default_a()))
}

/// `[valve]`: 4/3 critically centred servo valve, ideal pump and reservoir.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Valve {
    /// Pump supply pressure `P_s`, Pa absolute.
    pub supply_pa: f64,
    /// Reservoir (tank) pressure `P_r`, Pa absolute.
    pub reservoir_pa: f64,
    /// Nominal flow per land at full spool, m³/s.
    pub q_nominal_m3_s: f64,
    /// Pressure drop per land at which `q_nominal_m3_s` flows, Pa.
    pub dp_nominal_pa: f64,
    /// Regularisation pressure of the valve's turbulent law, Pa.
    pub dp_transition_pa: f64,
    /// Spool natural frequency, rad/s.
    pub omega_rad_s: f64,
    /// Spool damping ratio, 1.
    pub zeta: f64,
    /// Laminar internal leakage per land (P→port and port→T), m³/(s·Pa); 0 = none.
    pub leakage_m3_s_pa: f64,
}

impl Default for Valve {
    fn default() -> Self {
        Self {
            supply_pa: 150e5,
            reservoir_pa: 1e5,
            q_nominal_m3_s: 12e-3 / 60.0,
            dp_nominal_pa: 35e5,
            dp_transition_pa: 1e5,
            omega_rad_s: 2.0 * std::f64::consts::PI * 80.0,
            zeta: 0.7,
            leakage_m3_s_pa: 0.0,
        }
    }
}

/// `[friction]`: seal friction `f_v·ṡ + F_c·tanh(ṡ/v_eps)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Friction {
    /// Viscous coefficient, N·s/m.
    pub f_v_n_s_m: f64,
    /// Coulomb level, N.
    pub f_c_n: f64,
    /// Velocity scale of the tanh regularisation, m/s.
    pub v_eps_m_s: f64,
}

impl Default for Friction {
    fn default() -> Self {
        Self {
            f_v_n_s_m: 100.0,
            f_c_n: 40.0,
            v_eps_m_s: 5e-3,
        }
    }
}

/// `[passive]`: the conventional spring and damper of the baseline car.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Passive {
    /// Spring rate, N/m (preloaded to carry `m_s·g` at `s = 0`).
    pub k_s_n_m: f64,
    /// Damper coefficient, N·s/m.
    pub c_s_n_s_m: f64,
}

impl Default for Passive {
    fn default() -> Self {
        Self {
            k_s_n_m: 16_000.0,
            c_s_n_s_m: 1_100.0,
        }
    }
}

/// `[solver]`: numerical settings (not physics).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Solver {
    /// Largest internal sub-step, s: a `step(dt)` call takes `ceil(dt / max_substep_s)`
    /// equal sub-steps.
    pub max_substep_s: f64,
    /// Oil volume over which an accumulator's outflow is faded to zero as the
    /// diaphragm closes the port (bottoming regularisation), m³.
    pub diaphragm_band_m3: f64,
}

impl Default for Solver {
    fn default() -> Self {
        Self {
            max_substep_s: 2.5e-4,
            diaphragm_band_m3: 1e-7,
        }
    }
}

/// `[fullcar]`: the full car's body, geometry and anti-roll bars (the
/// struts, tyres, valves and the passive spring and damper are the tables
/// above, the same at every corner). ISO 8855 axes: x forward, y left, z up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FullCarParams {
    /// Sprung (body) mass, kg.
    pub m_s_kg: f64,
    /// Unsprung mass per wheel, kg.
    pub m_u_kg: f64,
    /// Distance of the sprung centre of gravity behind the front axle, m.
    pub a_m: f64,
    /// Distance of the sprung centre of gravity ahead of the rear axle, m.
    pub b_m: f64,
    /// Front track, m.
    pub track_front_m: f64,
    /// Rear track, m.
    pub track_rear_m: f64,
    /// Height of the sprung centre of gravity above the ground, m.
    pub h_cg_m: f64,
    /// Roll-centre height, m.
    pub h_rc_m: f64,
    /// Pitch-centre height, m.
    pub h_pc_m: f64,
    /// Roll moment of inertia of the body about its centre of gravity, kg·m².
    pub i_xx_kg_m2: f64,
    /// Pitch moment of inertia of the body about its centre of gravity, kg·m².
    pub i_yy_kg_m2: f64,
    /// Front anti-roll bar rate at the wheel, N/m (0: no bar).
    pub k_bar_front_n_m: f64,
    /// Rear anti-roll bar rate at the wheel, N/m (0: no bar).
    pub k_bar_rear_n_m: f64,
}

impl Default for FullCarParams {
    fn default() -> Self {
        Self {
            m_s_kg: 1200.0,
            m_u_kg: 40.0,
            a_m: 1.35,
            b_m: 1.35,
            track_front_m: 1.55,
            track_rear_m: 1.55,
            h_cg_m: 0.55,
            h_rc_m: 0.10,
            h_pc_m: 0.0,
            i_xx_kg_m2: 450.0,
            i_yy_kg_m2: 1800.0,
            k_bar_front_n_m: 15_000.0,
            k_bar_rear_n_m: 8_000.0,
        }
    }
}

impl FullCarParams {
    /// Static load of each corner's strut (0 FL, 1 FR, 2 RL, 3 RR), N: the
    /// body's weight split over the axles by the lever rule, equally left and
    /// right (the centre of gravity is on the centre line).
    pub fn corner_loads_n(&self, g_m_s2: f64) -> [f64; 4] {
        let w = self.m_s_kg * g_m_s2;
        let l = self.a_m + self.b_m;
        let front = 0.5 * w * self.b_m / l;
        let rear = 0.5 * w * self.a_m / l;
        [front, front, rear, rear]
    }

    /// Check every value; the first offending key is reported.
    pub fn validate(&self, origin: &str) -> Result<(), ParamError> {
        let check = Check {
            origin,
            table: "fullcar.",
        };
        let bad = |key: &str, value: f64, allowed: &str| check.bad(key, value, allowed);
        let pos = |key: &str, v: f64| check.pos(key, v);
        let nonneg = |key: &str, v: f64| check.nonneg(key, v);
        pos("m_s_kg", self.m_s_kg)?;
        pos("m_u_kg", self.m_u_kg)?;
        pos("a_m", self.a_m)?;
        pos("b_m", self.b_m)?;
        pos("track_front_m", self.track_front_m)?;
        pos("track_rear_m", self.track_rear_m)?;
        pos("h_cg_m", self.h_cg_m)?;
        pos("i_xx_kg_m2", self.i_xx_kg_m2)?;
        pos("i_yy_kg_m2", self.i_yy_kg_m2)?;
        for (key, v) in [("h_rc_m", self.h_rc_m), ("h_pc_m", self.h_pc_m)] {
            if !(v.is_finite() && v >= 0.0 && v < self.h_cg_m) {
                return Err(bad(
                    key,
                    v,
                    "must be finite, >= 0 and below the centre of gravity `fullcar.h_cg_m`",
                ));
            }
        }
        for (key, v) in [
            ("k_bar_front_n_m", self.k_bar_front_n_m),
            ("k_bar_rear_n_m", self.k_bar_rear_n_m),
        ] {
            nonneg(key, v)?;
        }
        Ok(())
    }
}

/// The range checks of a parameter table; errors name the key with its
/// table (`table` is the prefix, e.g. `"fullcar."`, or `""` for keys that
/// carry it).
struct Check<'a> {
    origin: &'a str,
    table: &'a str,
}

impl Check<'_> {
    fn bad(&self, key: &str, value: f64, allowed: &str) -> ParamError {
        ParamError::Invalid {
            origin: self.origin.to_owned(),
            key: format!("{}{key}", self.table),
            value,
            allowed: allowed.to_owned(),
        }
    }

    /// Finite and > 0.
    fn pos(&self, key: &str, v: f64) -> Result<(), ParamError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.bad(key, v, "must be finite and > 0"))
        }
    }

    /// Finite and >= 0.
    fn nonneg(&self, key: &str, v: f64) -> Result<(), ParamError> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(self.bad(key, v, "must be finite and >= 0"))
        }
    }
}

/// All parameters of the plants. Defaults: model.md's table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantParams {
    /// `true`: chamber A has its own orifice and accumulator (default);
    /// `false`: the paper's layout, chamber A connects to the valve only.
    pub rod_accumulator: bool,
    /// Masses and gravity.
    pub vehicle: Vehicle,
    /// Tyre.
    pub tyre: Tyre,
    /// Cylinder.
    pub cylinder: Cylinder,
    /// End stops.
    pub stops: Stops,
    /// Oil.
    pub oil: Oil,
    /// Chamber B damping orifice.
    #[serde(deserialize_with = "orifice_b")]
    pub orifice_b: Orifice,
    /// Chamber A damping orifice (only with `rod_accumulator`).
    #[serde(deserialize_with = "orifice_a")]
    pub orifice_a: Orifice,
    /// Blow-off valves of both manifolds.
    pub blow_off: BlowOff,
    /// Accumulator on chamber B.
    #[serde(deserialize_with = "accumulator_b")]
    pub accumulator_b: Accumulator,
    /// Accumulator on chamber A (only with `rod_accumulator`).
    #[serde(deserialize_with = "accumulator_a")]
    pub accumulator_a: Accumulator,
    /// Servo valve, pump and reservoir.
    pub valve: Valve,
    /// Seal friction.
    pub friction: Friction,
    /// Conventional passive baseline.
    pub passive: Passive,
    /// Integrator settings.
    pub solver: Solver,
    /// Sensor imperfections (noise, bias) of the bench.
    pub sensors: crate::bench::SensorParams,
    /// Bench timing and valve driver.
    pub bench: crate::bench::BenchParams,
    /// The full car's body, geometry and bars.
    pub fullcar: FullCarParams,
}

impl Default for PlantParams {
    fn default() -> Self {
        Self {
            rod_accumulator: true,
            vehicle: Vehicle::default(),
            tyre: Tyre::default(),
            cylinder: Cylinder::default(),
            stops: Stops::default(),
            oil: Oil::default(),
            orifice_b: Orifice::default_b(),
            orifice_a: Orifice::default_a(),
            blow_off: BlowOff::default(),
            accumulator_b: Accumulator::default_b(),
            accumulator_a: Accumulator::default_a(),
            valve: Valve::default(),
            friction: Friction::default(),
            passive: Passive::default(),
            solver: Solver::default(),
            sensors: Default::default(),
            bench: Default::default(),
            fullcar: FullCarParams::default(),
        }
    }
}

impl Default for Orifice {
    fn default() -> Self {
        Self::default_b()
    }
}

impl Default for Accumulator {
    fn default() -> Self {
        Self::default_b()
    }
}

/// 1-based line and column of byte `offset` in `text`.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, column)
}

impl PlantParams {
    /// Parse and validate TOML text; `origin` (a file name) prefixes every error.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ParamError> {
        let raw: Self = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map_or((0, 0), |s| line_col(text, s.start));
            ParamError::Toml {
                origin: origin.to_owned(),
                line,
                column,
                message: e.message().to_owned(),
            }
        })?;
        raw.validate(origin)?;
        Ok(raw)
    }

    /// Read, parse and validate a plant parameter file.
    pub fn load(path: &Path) -> Result<Self, ParamError> {
        let text = std::fs::read_to_string(path).map_err(|error| ParamError::Io {
            path: path.display().to_string(),
            error,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Chamber pressures at static equilibrium `(p_B, p_A)`, Pa: `p_A` as chosen,
    /// `p_B` from `A_B·p_B − A_A·p_A = m_s·g`.
    pub fn static_pressures_pa(&self) -> (f64, f64) {
        self.static_pressures_for_pa(self.vehicle.m_s_kg * self.vehicle.g_m_s2)
    }

    /// Chamber pressures `(p_B, p_A)`, Pa, of a strut carrying `force_n` (N)
    /// at rest: `p_A` as chosen, `p_B` from `A_B·p_B − A_A·p_A = force_n`.
    pub fn static_pressures_for_pa(&self, force_n: f64) -> (f64, f64) {
        let c = &self.cylinder;
        let p_a = c.p_a_static_pa;
        let p_b = (force_n + c.area_a_m2 * p_a) / c.area_b_m2;
        (p_b, p_a)
    }

    /// Check static chamber pressures `(p_b, p_a)` against the supply and the
    /// accumulator precharges (a strut must be able to carry its load).
    pub(crate) fn check_static_pressures(
        &self,
        origin: &str,
        p_b: f64,
        p_a: f64,
    ) -> Result<(), ParamError> {
        let bad = |key: &str, value: f64, allowed: String| ParamError::Invalid {
            origin: origin.to_owned(),
            key: key.to_owned(),
            value,
            allowed,
        };
        let va = &self.valve;
        if !(p_b.is_finite() && p_b > va.reservoir_pa) {
            return Err(bad(
                "cylinder.area_b_m2",
                self.cylinder.area_b_m2,
                format!(
                    "gives a static p_B = {p_b:.0} Pa, not above the reservoir pressure: the strut's static load must be positive"
                ),
            ));
        }
        if !(va.supply_pa.is_finite() && va.supply_pa > p_b && va.supply_pa > p_a) {
            return Err(bad(
                "valve.supply_pa",
                va.supply_pa,
                format!(
                    "must exceed both static chamber pressures (p_B = {p_b:.0} Pa, p_A = {p_a:.0} Pa) or the valve cannot move the strut"
                ),
            ));
        }
        let accs: &[(&str, &Accumulator, f64)] = if self.rod_accumulator {
            &[
                ("accumulator_b", &self.accumulator_b, p_b),
                ("accumulator_a", &self.accumulator_a, p_a),
            ]
        } else {
            &[("accumulator_b", &self.accumulator_b, p_b)]
        };
        for &(name, acc, p_static) in accs {
            if acc.precharge_pa >= p_static {
                return Err(bad(
                    &format!("{name}.precharge_pa"),
                    acc.precharge_pa,
                    format!(
                        "must be below the static gas pressure {p_static:.0} Pa, or the accumulator holds no oil at rest"
                    ),
                ));
            }
            if !(acc.polytropic_n.is_finite() && (1.0..=2.0).contains(&acc.polytropic_n)) {
                return Err(bad(
                    &format!("{name}.polytropic_n"),
                    acc.polytropic_n,
                    "must be in [1, 2] (1 isothermal, 1.4 adiabatic nitrogen)".to_owned(),
                ));
            }
        }
        Ok(())
    }

    /// Check every value; the first offending key is reported.
    pub fn validate(&self, origin: &str) -> Result<(), ParamError> {
        let check = Check { origin, table: "" };
        let bad = |key: &str, value: f64, allowed: &str| check.bad(key, value, allowed);
        let pos = |key: &str, v: f64| check.pos(key, v);
        let nonneg = |key: &str, v: f64| check.nonneg(key, v);
        let (v, t, c, st, o) = (
            &self.vehicle,
            &self.tyre,
            &self.cylinder,
            &self.stops,
            &self.oil,
        );
        pos("vehicle.m_s_kg", v.m_s_kg)?;
        pos("vehicle.m_u_kg", v.m_u_kg)?;
        pos("vehicle.g_m_s2", v.g_m_s2)?;
        pos("tyre.k_t_n_m", t.k_t_n_m)?;
        nonneg("tyre.c_t_n_s_m", t.c_t_n_s_m)?;
        pos("tyre.radius_m", t.radius_m)?;
        pos("cylinder.area_b_m2", c.area_b_m2)?;
        pos("cylinder.area_a_m2", c.area_a_m2)?;
        if c.area_a_m2 >= c.area_b_m2 {
            return Err(bad(
                "cylinder.area_a_m2",
                c.area_a_m2,
                "the annulus must be smaller than the bore `cylinder.area_b_m2` (the rod has a positive area)",
            ));
        }
        pos("cylinder.volume_b0_m3", c.volume_b0_m3)?;
        pos("cylinder.volume_a0_m3", c.volume_a0_m3)?;
        if !(st.s_min_m.is_finite() && st.s_min_m < 0.0) {
            return Err(bad(
                "stops.s_min_m",
                st.s_min_m,
                "must be finite and < 0 (mid-stroke s = 0 lies between the stops)",
            ));
        }
        if !(st.s_max_m.is_finite() && st.s_max_m > st.s_min_m && st.s_max_m > 0.0) {
            return Err(bad(
                "stops.s_max_m",
                st.s_max_m,
                "must be finite, > 0 and > `stops.s_min_m`",
            ));
        }
        if c.volume_b0_m3 + c.area_b_m2 * st.s_min_m <= 0.0 {
            return Err(bad(
                "cylinder.volume_b0_m3",
                c.volume_b0_m3,
                "must exceed area_b_m2 · |stops.s_min_m| so chamber B keeps a positive volume at the bump stop",
            ));
        }
        if c.volume_a0_m3 - c.area_a_m2 * st.s_max_m <= 0.0 {
            return Err(bad(
                "cylinder.volume_a0_m3",
                c.volume_a0_m3,
                "must exceed area_a_m2 · stops.s_max_m so chamber A keeps a positive volume at the rebound stop",
            ));
        }
        nonneg("stops.k_stop_n_m", st.k_stop_n_m)?;
        nonneg("stops.c_stop_n_s_m", st.c_stop_n_s_m)?;
        pos("oil.bulk_modulus_pa", o.bulk_modulus_pa)?;
        pos("oil.density_kg_m3", o.density_kg_m3)?;
        pos("oil.p_min_pa", o.p_min_pa)?;
        for (name, or) in [
            ("orifice_b", &self.orifice_b),
            ("orifice_a", &self.orifice_a),
        ] {
            pos(&format!("{name}.c_d"), or.c_d)?;
            pos(&format!("{name}.area_m2"), or.area_m2)?;
            pos(&format!("{name}.dp_transition_pa"), or.dp_transition_pa)?;
        }
        nonneg("blow_off.dp_crack_pa", self.blow_off.dp_crack_pa)?;
        nonneg("blow_off.k_m3_s_pa", self.blow_off.k_m3_s_pa)?;
        let va = &self.valve;
        pos("valve.reservoir_pa", va.reservoir_pa)?;
        if o.p_min_pa >= va.reservoir_pa {
            return Err(bad(
                "oil.p_min_pa",
                o.p_min_pa,
                "must be below the reservoir pressure `valve.reservoir_pa`",
            ));
        }
        if !(c.p_a_static_pa.is_finite() && c.p_a_static_pa > va.reservoir_pa) {
            return Err(bad(
                "cylinder.p_a_static_pa",
                c.p_a_static_pa,
                "must be finite and above the reservoir pressure `valve.reservoir_pa`",
            ));
        }
        pos("accumulator_b.volume_m3", self.accumulator_b.volume_m3)?;
        pos(
            "accumulator_b.precharge_pa",
            self.accumulator_b.precharge_pa,
        )?;
        if self.rod_accumulator {
            pos("accumulator_a.volume_m3", self.accumulator_a.volume_m3)?;
            pos(
                "accumulator_a.precharge_pa",
                self.accumulator_a.precharge_pa,
            )?;
        }
        let (p_b, p_a) = self.static_pressures_pa();
        self.check_static_pressures(origin, p_b, p_a)?;
        pos("valve.q_nominal_m3_s", va.q_nominal_m3_s)?;
        pos("valve.dp_nominal_pa", va.dp_nominal_pa)?;
        pos("valve.dp_transition_pa", va.dp_transition_pa)?;
        pos("valve.omega_rad_s", va.omega_rad_s)?;
        pos("valve.zeta", va.zeta)?;
        nonneg("valve.leakage_m3_s_pa", va.leakage_m3_s_pa)?;
        let f = &self.friction;
        nonneg("friction.f_v_n_s_m", f.f_v_n_s_m)?;
        nonneg("friction.f_c_n", f.f_c_n)?;
        pos("friction.v_eps_m_s", f.v_eps_m_s)?;
        pos("passive.k_s_n_m", self.passive.k_s_n_m)?;
        nonneg("passive.c_s_n_s_m", self.passive.c_s_n_s_m)?;
        let s = &self.solver;
        if !(s.max_substep_s.is_finite() && s.max_substep_s > 0.0 && s.max_substep_s <= 1e-2) {
            return Err(bad(
                "solver.max_substep_s",
                s.max_substep_s,
                "must be in (0, 0.01] s",
            ));
        }
        pos("solver.diaphragm_band_m3", s.diaphragm_band_m3)?;
        self.fullcar.validate(origin)
    }

    /// Check that a body offset keeps the static state between the stops.
    pub(crate) fn check_offset(&self, body_offset_m: f64) -> Result<(), ParamError> {
        let st = &self.stops;
        if body_offset_m.is_finite() && body_offset_m > st.s_min_m && body_offset_m < st.s_max_m {
            Ok(())
        } else {
            Err(ParamError::Invalid {
                origin: "constructor".to_owned(),
                key: "body_offset_m".to_owned(),
                value: body_offset_m,
                allowed: format!(
                    "must lie strictly between stops.s_min_m = {} and stops.s_max_m = {}",
                    st.s_min_m, st.s_max_m
                ),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_match_model_md() {
        let p = PlantParams::default();
        p.validate("default").unwrap();
        let (p_b, p_a) = p.static_pressures_pa();
        // model.md: static p_B ≈ 67.9 bar, p_A = 15 bar.
        assert!((p_b - 67.86e5).abs() < 0.01e5, "{p_b}");
        assert_eq!(p_a, 15e5);
    }

    #[test]
    fn empty_text_gives_defaults() {
        let p = PlantParams::from_toml_str("", "empty.toml").unwrap();
        assert_eq!(p, PlantParams::default());
    }

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("a\nbc\nd", 4), (2, 3));
        assert_eq!(line_col("abc", 0), (1, 1));
    }
}

#[cfg(test)]
mod partial_section_tests {
    use super::*;

    #[test]
    fn a_partial_section_keeps_that_sections_own_defaults() {
        let p = PlantParams::from_toml_str(
            "[accumulator_a]\nprecharge_pa = 9e5\n[orifice_a]\nc_d = 0.6\n",
            "t.toml",
        )
        .unwrap();
        let d = PlantParams::default();
        assert_eq!(p.accumulator_a.precharge_pa, 9e5);
        assert_eq!(p.accumulator_a.volume_m3, d.accumulator_a.volume_m3);
        assert_eq!(p.orifice_a.c_d, 0.6);
        assert_eq!(p.orifice_a.area_m2, d.orifice_a.area_m2);
        assert_eq!(p.accumulator_b, d.accumulator_b);
        assert!(PlantParams::from_toml_str("[orifice_b]\nbogus = 1\n", "t.toml").is_err());
    }
}
