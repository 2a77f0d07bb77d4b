//! Math blocks: static functions of their inputs.

use blocksim_engine::BlockType;

pub mod abs;
pub mod dead_zone;
pub mod divide;
pub mod gain;
pub mod max;
pub mod min;
pub mod product;
pub mod saturation;
pub mod sum;

/// The math block types, in reference order.
pub const TYPES: &[BlockType] = &[
    gain::TYPE,
    sum::TYPE,
    product::TYPE,
    divide::TYPE,
    abs::TYPE,
    min::TYPE,
    max::TYPE,
    saturation::TYPE,
    dead_zone::TYPE,
];
