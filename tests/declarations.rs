//! What blocks declare so that the engine may do less, checked at points along a run of
//! every shipped model, in the modes the run takes them through (clutches slipping and
//! locked, synchronisers travelling, controllers in each phase, integrators at and off
//! their limits, pistons on their end stops):
//! - the blocks that declare their outputs and derivatives do not read the time
//!   (`Block::reads_time`, which lets the engine skip them at a new time when their states
//!   and inputs have not moved) give the same outputs and derivatives, bit for bit, at a
//!   later time;
//! - the blocks that declare their outputs to be their own states
//!   (`Block::outputs_are_states`, which lets the engine copy the states into the output
//!   slots instead of calling the block) give exactly those states, bit for bit; and
//!   every kind of block that declares so is among them.

mod common;

use blocksim_engine::{RunControl, Simulation, Sink};

#[test]
fn blocks_declared_not_to_read_the_time_do_not_along_every_shipped_model() {
    let lib = blocksim_blocks::library();
    let mut models = Vec::new();
    common::runnable_models(&common::model_path("models"), &mut models);
    assert!(models.len() >= 30, "{models:?}");
    for path in &models {
        let model = path.strip_prefix(common::repo_root()).unwrap().display();
        let mut sim = Simulation::from_path(path, &[], &lib).unwrap_or_else(|e| panic!("{model}: {}", e.render()));
        let (start, stop) = (sim.spec().start_time_s, sim.spec().stop_time_s);
        // The US06 cycle's first minute: a launch and shifts, in a tenth of the run.
        let stop = stop.min(start + 60.0);
        let mut sinks: [&mut dyn Sink; 0] = [];
        let mut run = sim.start(&mut sinks, RunControl::default());
        let mut checked = 0;
        for k in 0..=12 {
            let t = start + (stop - start) * k as f64 / 12.0;
            run.advance_to(t);
            assert!(run.error().is_none(), "{model}: {:?}", run.error());
            let (t, x) = (run.time(), run.states().to_vec());
            for later in [t + 0.37, t + 1e4] {
                let found = run.system().undeclared_time_readers(t, &x, later);
                assert!(found.is_empty(), "{model} at {t} s: these blocks read the time: {found:?}");
            }
            checked += 1;
        }
        assert_eq!(checked, 13);
    }
}

#[test]
fn blocks_declaring_their_outputs_to_be_their_states_give_them_along_every_shipped_model() {
    let lib = blocksim_blocks::library();
    let mut models = Vec::new();
    common::runnable_models(&common::model_path("models"), &mut models);
    common::runnable_models(&common::model_path("tests/models"), &mut models);
    assert!(models.len() >= 30, "{models:?}");
    let mut declaring = std::collections::BTreeSet::new();
    for path in &models {
        let model = path.strip_prefix(common::repo_root()).unwrap().display();
        let Ok(mut sim) = Simulation::from_path(path, &[], &lib) else { continue };
        let (start, stop) = (sim.spec().start_time_s, sim.spec().stop_time_s);
        // The US06 cycle's first minute: a launch and shifts, in a tenth of the run.
        let stop = stop.min(start + 60.0);
        let mut sinks: [&mut dyn Sink; 0] = [];
        let mut run = sim.start(&mut sinks, RunControl::default());
        for k in 0..=12 {
            let t = start + (stop - start) * k as f64 / 12.0;
            run.advance_to(t);
            if run.error().is_some() {
                // A fault model: what it computed up to here was checked.
                break;
            }
            let (t, x) = (run.time(), run.states().to_vec());
            let wrong = run.system().undeclared_state_outputs(t, &x);
            assert!(wrong.is_empty(), "{model} at {t} s: these blocks' outputs are not their states: {wrong:?}");
        }
        for info in run.system().blocks_info() {
            if info.state_outputs.is_some() {
                declaring.insert(info.type_name.clone());
            }
        }
    }
    // Each declaring block type was checked somewhere.
    for ty in ["integrator", "hydraulic_volume", "piston", "equations"] {
        assert!(declaring.contains(ty), "no shipped model has a `{ty}` that declares its outputs: {declaring:?}");
    }
}
