//! Building the plant a variant names, from the plant parameters.
use crate::model::hydro::HydroCar;
use crate::model::params::{ParamError, PlantParams};
use crate::model::passive::PassiveCar;
use crate::model::Plant;
use crate::scenario::Variant;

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
    })
}
