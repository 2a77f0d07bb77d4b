//! What the rotational network costs per evaluation on small drivelines, where the
//! per-call overhead counts more than the factors' size: `evaluation/amt4` times the
//! network block alone over the calls one evaluation point makes of it (its stage-0 and
//! stage-1 outputs, its derivatives) on models/amt4.toml's driveline in its start mode,
//! once as it was (the sparse LU, solved at every call) and by each solve path with the
//! last solution reused; `solve/` times one solve (new inputs every time) of gear chains
//! of 2 to 32 shafts by the sparse LU and by the dense solution operator (the unknowns
//! are the shafts and the engaged gears: 2 N - 1).
//!
//! ```sh
//! cargo bench -p blocksim-engine --bench network_small
//! ```

mod common;

use blocksim_engine::mechanics::{Mechanics, RotationalNetwork, SolvePath};
use blocksim_engine::ports::Ports;
use blocksim_engine::{Block, BuildCtx, Ctx, FlatModel, Library, Simulation};
use common::{builder, chain, declarations, Joint};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

/// The network of `model` as the compiler builds it, in its start mode.
fn network_of(model: &FlatModel, library: &Library) -> RotationalNetwork {
    let declared = declarations_of_mechanical(model, library);
    builder(model, &declared).build().expect("a valid network").network
}

/// As [`declarations`], for the mechanical blocks of a model that has others too.
fn declarations_of_mechanical(model: &FlatModel, library: &Library) -> Vec<(String, Mechanics, Ports)> {
    let mut mechanical = model.clone();
    mechanical.blocks.retain(|fb| {
        let ty = library.get(&fb.type_name).expect("a library type");
        let ctx = BuildCtx::new(&fb.name, ty.spec, &fb.params, &model.sources, &fb.scope, &fb.base_dir, fb.span)
            .expect("valid parameters");
        (ty.build)(&ctx).expect("a block").mechanics().is_some()
    });
    declarations(&mechanical, library)
}

/// Two input vectors of `network` (flange torques of either sign and some zero, the
/// couplings' states as at the start: efficiency 1, no prescribed acceleration), so that
/// every evaluation point has inputs other than the last one's.
fn two_inputs(network: &RotationalNetwork) -> [Vec<f64>; 2] {
    let ports = network.network_ports();
    let flanges = ports.inputs.iter().filter(|p| p.name == "@tau").count();
    let input = |phase: f64| -> Vec<f64> {
        let mut u: Vec<f64> =
            (0..flanges).map(|g| if g % 3 == 2 { 0.0 } else { 50.0 * (g as f64 * 0.7 + phase).sin() }).collect();
        // Per coupling: engaged, efficiency, acceleration, applied.
        while u.len() < ports.inputs.len() {
            u.extend([0.0, 1.0, 0.0, 0.0]);
        }
        u
    };
    [input(0.0), input(1.0)]
}

/// One evaluation point's calls of the network block: its stage-0 outputs (the stage-1
/// inputs still the last point's), its stage-1 outputs and its derivatives.
fn evaluate_point(network: &RotationalNetwork, x: &[f64], last: &[f64], u: &[f64], y: &mut [f64], dx: &mut [f64]) {
    network.outputs(&Ctx { t: 0.0, x, u: last }, y);
    network.outputs(&Ctx { t: 0.0, x, u }, y);
    network.derivatives(&Ctx { t: 0.0, x, u }, dx);
}

fn small_networks(c: &mut Criterion) {
    let library = blocksim_blocks::library();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/amt4.toml");
    let simulation = Simulation::from_path(path, &[], &library).expect("models/amt4.toml loads");
    let amt4 = network_of(simulation.model(), &library);
    let mut evaluation = c.benchmark_group("evaluation/amt4");
    let configurations = [
        ("sparse, every call (before)", SolvePath::Sparse, false),
        ("sparse, reused", SolvePath::Sparse, true),
        ("dense, reused", SolvePath::Dense, true),
    ];
    for (name, path, reuse) in configurations {
        let mut network = amt4.clone();
        network.set_solve(path, reuse).expect("the start mode factors");
        let mut x = vec![0.0; network.num_states()];
        network.initial_states(&mut x);
        let ports = network.network_ports();
        let (mut y, mut dx) = (vec![0.0; ports.outputs.len()], vec![0.0; x.len()]);
        let [a, b] = two_inputs(&network);
        // Two points per iteration, each with the other's inputs as the stale ones.
        evaluation.throughput(Throughput::Elements(2));
        evaluation.bench_function(name, |bench| {
            bench.iter(|| {
                evaluate_point(&network, &x, &b, std::hint::black_box(&a), &mut y, &mut dx);
                evaluate_point(&network, &x, &a, std::hint::black_box(&b), &mut y, &mut dx);
            })
        });
    }
    evaluation.finish();
    let mut solve = c.benchmark_group("solve");
    for n in [2, 4, 6, 8, 10, 12, 14, 16, 24, 32] {
        let model = chain(Joint::Gear, n);
        let built = network_of(&model, &library);
        for (name, path) in [("sparse", SolvePath::Sparse), ("dense", SolvePath::Dense)] {
            let mut network = built.clone();
            network.set_solve(path, true).expect("the chain factors");
            let x = vec![0.0; network.num_states()];
            let mut y = vec![0.0; network.network_ports().outputs.len()];
            let [a, b] = two_inputs(&network);
            solve.throughput(Throughput::Elements(2));
            solve.bench_with_input(BenchmarkId::new(format!("{name}/shafts"), n), &n, |bench, _| {
                bench.iter(|| {
                    network.outputs(&Ctx { t: 0.0, x: &x, u: std::hint::black_box(&a) }, &mut y);
                    network.outputs(&Ctx { t: 0.0, x: &x, u: std::hint::black_box(&b) }, &mut y);
                })
            });
        }
    }
    solve.finish();
}

criterion_group! {
    name = benches;
    config = common::config();
    targets = small_networks
}
criterion_main!(benches);
