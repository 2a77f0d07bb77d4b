//! Math blocks: static functions of their inputs.

use blocksim_engine::{BlockType, Port, PortDecl};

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

/// The `n` inputs of a block whose spec declares them as the pattern `decl` (`in1..inN`):
/// `in` for one, `in1..inN` otherwise, each as `decl` declares it.
fn numbered_inputs(decl: &PortDecl, n: usize) -> Vec<Port> {
    if n == 1 {
        vec![Port::like(decl, "in")]
    } else {
        (1..=n).map(|i| Port::like(decl, format!("in{i}"))).collect()
    }
}
