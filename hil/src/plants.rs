//! Building the plant a variant names, from the plant parameters: the
//! quarter car ([`build`]) or the full car ([`build_full`]).
use crate::model::fullcar::{FullCar, FullPlant, PassiveFullCar};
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
        Variant::HydroNeutral
        | Variant::HydroPid
        | Variant::HydroSkyhook
        | Variant::HydroLqg
        | Variant::Active => Box::new(HydroCar::new(p, body_offset_m)?),
    })
}

/// The full car of `variant` at its static equilibrium: the passive car, or
/// the hydropneumatic one (whose valves the variant's controller drives, or
/// nothing for `hydro-neutral`).
pub fn build_full(
    variant: Variant,
    p: &PlantParams,
) -> Result<Box<dyn FullPlant + Send>, ParamError> {
    Ok(match variant {
        Variant::Passive => Box::new(PassiveFullCar::new(p)?),
        Variant::HydroNeutral
        | Variant::HydroPid
        | Variant::HydroSkyhook
        | Variant::HydroLqg
        | Variant::Active => Box::new(FullCar::new(p)?),
    })
}
