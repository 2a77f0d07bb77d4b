//! What the rotational network costs as the driveline grows: chains of N inertias, each
//! joined to the next by a `shaft` (a spring-damper: N shafts of the network, no
//! coupling) or by a `gear` (a rigid coupling: N shafts and 2 (N - 1) coupling rows, the
//! mesh engaged and the stuck row released), timed per right-hand-side evaluation
//! (`System` as an `OdeSystem`, at the initial state), per compile of the flat model, and
//! per build of the network alone (`NetworkBuilder::build` and the summary `blocksim
//! check` prints: the network's share of the compile).
//!
//! ```sh
//! cargo bench -p blocksim-engine --bench network_chain
//! cargo bench -p blocksim-engine --bench network_chain -- rhs/gear   # a subset
//! ```
//!
//! A chain the engine refuses (a network larger than it supports) is left out with a
//! line on stderr, so the same benchmark runs before and after a change of that limit.
//! Both costs grow linearly in N when time / N stays flat: criterion's `elements`
//! throughput reports exactly that (N per second).

mod common;

use blocksim_engine::compile;
use blocksim_solvers::OdeSystem;
use common::{builder, chain, declarations, Joint};
use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion, Throughput};

/// Chain lengths (inertias).
const SIZES: [usize; 7] = [10, 30, 80, 100, 250, 1000, 3000];

fn network_chain(c: &mut Criterion) {
    let library = blocksim_blocks::library();
    for joint in [Joint::Shaft, Joint::Gear] {
        let mut rhs = c.benchmark_group(format!("rhs/{}", joint.name()));
        let mut models = Vec::new();
        for n in SIZES {
            let model = chain(joint, n);
            let mut system = match compile(&model, &library) {
                Ok(system) => system,
                Err(e) => {
                    eprintln!("{} chain of {n}: not compiled ({e})", joint.name());
                    continue;
                }
            };
            let x = system.initial_states();
            let mut dx = vec![0.0; x.len()];
            system.rhs(0.0, &x, &mut dx).expect("a finite right-hand side");
            assert!(dx.iter().any(|d| *d != 0.0), "the chain moves");
            rhs.throughput(Throughput::Elements(n as u64));
            rhs.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
                b.iter(|| system.rhs(0.0, std::hint::black_box(&x), &mut dx).unwrap())
            });
            models.push((n, model));
        }
        rhs.finish();
        let mut compiling = c.benchmark_group(format!("compile/{}", joint.name()));
        for (n, model) in &models {
            compiling.throughput(Throughput::Elements(*n as u64));
            compiling.bench_with_input(BenchmarkId::from_parameter(n), model, |b, model| {
                b.iter(|| compile(model, &library).unwrap())
            });
        }
        compiling.finish();
        let mut network = c.benchmark_group(format!("network/{}", joint.name()));
        for (n, model) in &models {
            let declared = declarations(model, &library);
            network.throughput(Throughput::Elements(*n as u64));
            network.bench_with_input(BenchmarkId::from_parameter(n), model, |b, model| {
                b.iter_batched(
                    || builder(model, &declared),
                    |network| network.build().map(|built| built.network.summary()).unwrap(),
                    BatchSize::LargeInput,
                )
            });
        }
        network.finish();
    }
}

criterion_group! {
    name = benches;
    config = common::config();
    targets = network_chain
}
criterion_main!(benches);
