//! Electro-mechanical actuator blocks after seed 003: DC motor, LuGre friction and the
//! self-energizing clutch actuator.
//!
//! The three compose causally around one inertia, the motor's: `dc_motor` integrates the
//! motor shaft (eq. 3, 5-6) and outputs its angle and speed; `self_energizing_actuator`
//! maps the motor angle to the clutch normal force and returns the reaction torque on the
//! motor (eq. 1-4, 8); `lugre_friction` maps the motor speed to the friction torque T_f*
//! (eq. 7). A `sum` of the two torques drives the motor's `load_torque` input.

use blocksim_engine::BlockType;

pub mod dc_motor;
pub mod lugre_friction;
pub mod self_energizing_actuator;

/// The electro-mechanical actuator block types, in reference order.
pub const TYPES: &[BlockType] = &[dc_motor::TYPE, lugre_friction::TYPE, self_energizing_actuator::TYPE];
