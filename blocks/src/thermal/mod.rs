//! Thermal blocks: heat capacities whose temperature is a state, and the heat flows
//! between them and their surroundings. Temperatures in K, heat flows in W. A friction
//! element's `power_loss` output is the heat it gives a `thermal_mass`.

use blocksim_engine::BlockType;

pub mod convection;
pub mod thermal_mass;

/// The thermal block types, in reference order.
pub const TYPES: &[BlockType] = &[thermal_mass::TYPE, convection::TYPE];
