//! The blocksim block library. One block per file, grouped by section; each file holds
//! the block's spec (equations, ports, parameters with units and defaults) and its tests.

use blocksim_engine::{BlockType, Library};

pub mod actuators;
pub mod continuous;
pub mod control;
pub mod discrete;
pub mod driveline;
pub mod equations;
pub mod hydraulics;
pub mod logic;
pub mod lookup;
pub mod math;
pub mod sources;
pub mod thermal;
pub mod units;

/// Sections in reference order; each section lists its block types in its `mod.rs`.
const SECTIONS: &[&[BlockType]] = &[
    sources::TYPES,
    math::TYPES,
    continuous::TYPES,
    discrete::TYPES,
    lookup::TYPES,
    logic::TYPES,
    control::TYPES,
    hydraulics::TYPES,
    driveline::TYPES,
    thermal::TYPES,
    actuators::TYPES,
    &[equations::TYPE],
];

/// Every block type shipped with blocksim, in reference order.
pub fn library() -> Library {
    let mut lib = Library::new();
    for ty in SECTIONS.iter().flat_map(|s| s.iter()) {
        lib.register(*ty);
    }
    lib
}

#[cfg(test)]
mod tests {
    use blocksim_engine::library::build_block;
    use blocksim_engine::Ctx;

    /// Every block type that builds from its defaults alone and declares that its outputs
    /// and derivatives do not read the time (`Block::reads_time`) gives the same ones, bit
    /// for bit, at other times with the same states and inputs (tests/declarations.rs checks
    /// the types of the shipped models along their runs; this reaches the others).
    #[test]
    fn blocks_declared_not_to_read_the_time_do_not() {
        // Parameters for the types that need some (the others build from defaults).
        let bodies: &[(&str, &str)] = &[
            ("band_brake", "R = \"0.1 m\"\nwrap_angle = 4.0"),
            ("convection", "G = \"10 W/K\""),
            ("dead_zone", "start = -0.5\nend = 0.5"),
            ("detent", "F_y = \"50 N\"\ntravel = \"2 mm\""),
            ("leakage", "diameter = \"10 mm\"\nradial_clearance = \"5 um\""),
            ("logic", "operator = \"and\""),
            ("lookup_2d", "row_breakpoints = [0, 1]\ncolumn_breakpoints = [0, 2]\ntable = [[1, 2], [3, 5]]"),
            ("planetary_double_pinion", "z_sun = 30\nz_ring = 90"),
            ("state_space", "A = [[-1.0]]\nB = [[1.0]]\nC = [[2.0]]"),
            ("gain", "k = 2.5"),
            ("constant", "value = 3"),
            ("inertia", "J = \"0.2 kg*m^2\""),
            ("shaft", "k = \"100 N*m\""),
            ("gear", "ratio = 3.5"),
        ];
        let lib = super::library();
        for (name, _) in bodies {
            assert!(lib.get(name).is_some(), "no block type {name}");
        }
        let mut checked = Vec::new();
        for ty in lib.iter() {
            let body = bodies.iter().find(|(name, _)| *name == ty.spec.type_name).map_or("", |(_, body)| body);
            let block = match build_block(ty, body) {
                Ok(block) => block,
                Err(e) if !body.is_empty() => panic!("{}: {e}", ty.spec.type_name),
                Err(_) => continue,
            };
            if block.reads_time() {
                continue;
            }
            let ports = crate::driveline::testing::full_ports(&*block, ty.spec);
            let n_states = block.num_states();
            let mut x = vec![0.0; n_states];
            block.initial_states(&mut x);
            for (k, v) in x.iter_mut().enumerate() {
                *v += 0.37 * (k as f64 + 1.0);
            }
            let u: Vec<f64> = (0..ports.inputs.len()).map(|k| 1.25 - 0.61 * k as f64).collect();
            let at = |t: f64| {
                let ctx = Ctx { t, x: &x, u: &u };
                let (mut y, mut dx) = (vec![0.0; ports.outputs.len()], vec![0.0; n_states]);
                block.outputs(&ctx, &mut y);
                block.derivatives(&ctx, &mut dx);
                (y.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), dx.iter().map(|v| v.to_bits()).collect::<Vec<_>>())
            };
            for later in [0.7, 13.0, 1e4] {
                assert_eq!(at(0.3), at(later), "{} reads the time (at {later} s)", ty.spec.type_name);
            }
            checked.push(ty.spec.type_name);
        }
        assert!(checked.len() >= 40, "{checked:?}");
    }
}
