//! Building the plant a variant names, from the plant parameters.
use crate::model::hydro::HydroCar;
use crate::model::linear::{LinearCar, LinearParams};
use crate::model::params::{ParamError, PlantParams};
use crate::model::passive::PassiveCar;
use crate::model::Plant;
use crate::scenario::Variant;

/// The linear plant with the masses, tyre and passive spring/damper of `p`.
pub fn linear_params(p: &PlantParams) -> LinearParams {
    LinearParams {
        m_s_kg: p.vehicle.m_s_kg,
        m_u_kg: p.vehicle.m_u_kg,
        k_s_n_m: p.passive.k_s_n_m,
        c_s_n_s_m: p.passive.c_s_n_s_m,
        k_t_n_m: p.tyre.k_t_n_m,
        c_t_n_s_m: p.tyre.c_t_n_s_m,
        g_m_s2: p.vehicle.g_m_s2,
        ..LinearParams::default()
    }
}

/// The plant of `variant`, at its static equilibrium with the body
/// `body_offset_m` above ride height.
pub fn build(
    variant: Variant,
    p: &PlantParams,
    body_offset_m: f64,
) -> Result<Box<dyn Plant + Send>, ParamError> {
    Ok(match variant {
        Variant::Passive => Box::new(PassiveCar::new(p, body_offset_m)?),
        Variant::HydroNeutral | Variant::HydroPid | Variant::HydroSkyhook => {
            Box::new(HydroCar::new(p, body_offset_m)?)
        }
        Variant::LinearPid => Box::new(LinearCar::new(linear_params(p), body_offset_m)),
    })
}
