//! Chains of inertias and the network builder as the compiler has it, for the network
//! benchmarks (`network_chain.rs`, `network_small.rs`).

use std::collections::HashMap;

use blocksim_engine::mechanics::{Mechanics, NetworkBuilder};
use blocksim_engine::model::ModelBuilder;
use blocksim_engine::ports::Ports;
use blocksim_engine::{BuildCtx, FlatModel, Library};

/// How neighbouring inertias are joined.
#[derive(Debug, Clone, Copy)]
pub enum Joint {
    /// A torsional spring-damper: its torque is an input of the network, no coupling.
    #[allow(dead_code)]
    Shaft,
    /// An ideal gear: a rigid coupling row. Ratios alternate between 2 and 1/2, so the
    /// speeds along the chain stay of one size.
    Gear,
}

impl Joint {
    pub fn name(self) -> &'static str {
        match self {
            Joint::Shaft => "shaft",
            Joint::Gear => "gear",
        }
    }
}

/// N inertias `j0 .. j{N-1}`, `j{i}.flange_b -- joint{i}.flange_a` and
/// `joint{i}.flange_b -- j{i+1}.flange_a`; the speeds differ from shaft to shaft so the
/// springs carry torque (and the gears' start projection has work to do).
pub fn chain(joint: Joint, n: usize) -> FlatModel {
    let mut model = ModelBuilder::new(&format!("{}_chain_{n}", joint.name()));
    for i in 0..n {
        let inertia = format!("{} kg*m^2", 0.05 + 0.01 * (i % 7) as f64);
        let speed = format!("{} rad/s", 10.0 + (i % 5) as f64);
        model.block(&format!("j{i}"), "inertia").param("J", inertia.as_str()).param("w0", speed.as_str());
    }
    for i in 0..n.saturating_sub(1) {
        let name = format!("joint{i}");
        match joint {
            Joint::Shaft => {
                model.block(&name, "shaft").param("k", "1000 N*m/rad").param("d", "1 N*m*s/rad");
            }
            Joint::Gear => {
                model.block(&name, "gear").param("ratio", if i.is_multiple_of(2) { 2.0 } else { 0.5 });
            }
        }
        model.join(&format!("j{i}.flange_b"), &format!("{name}.flange_a"));
        model.join(&format!("{name}.flange_b"), &format!("j{}.flange_a", i + 1));
    }
    model.build()
}

/// The mechanics every block of `model` declares, as the compiler collects them: (block
/// name, its mechanics and own ports).
pub fn declarations(model: &FlatModel, library: &Library) -> Vec<(String, Mechanics, Ports)> {
    model
        .blocks
        .iter()
        .map(|fb| {
            let ty = library.get(&fb.type_name).expect("a library type");
            let ctx = BuildCtx::new(&fb.name, ty.spec, &fb.params, &model.sources, &fb.scope, &fb.base_dir, fb.span)
                .expect("valid parameters");
            let block = (ty.build)(&ctx).expect("a block");
            (fb.name.clone(), block.mechanics().expect("a mechanical block"), block.ports(ty.spec))
        })
        .collect()
}

/// The network builder of `model` with every element added and every flange joined, as
/// the compiler has it before `build`.
pub fn builder(model: &FlatModel, declared: &[(String, Mechanics, Ports)]) -> NetworkBuilder {
    let mut network = NetworkBuilder::new();
    for (k, (name, mechanics, ports)) in declared.iter().enumerate() {
        network.add_element(k, name, mechanics.clone(), &mut ports.clone());
    }
    let blocks: HashMap<&str, usize> = declared.iter().enumerate().map(|(k, (name, ..))| (name.as_str(), k)).collect();
    let index = |e: &blocksim_engine::model::Endpoint| {
        network.flange_index(blocks[e.block.as_str()], &e.port).expect("a flange of the block")
    };
    let joins: Vec<(usize, usize)> = model.flanges.iter().map(|f| (index(&f.a), index(&f.b))).collect();
    for (a, b) in joins {
        network.connect(a, b);
    }
    network
}

/// Criterion settings of the network benchmarks: few samples, short runs (each point is
/// one evaluation or compile; the sizes, not the samples, make the picture).
pub fn config() -> criterion::Criterion {
    criterion::Criterion::default()
        .sample_size(10)
        .warm_up_time(std::time::Duration::from_millis(300))
        .measurement_time(std::time::Duration::from_secs(1))
}
