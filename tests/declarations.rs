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

use blocksim_engine::{RunControl, Simulation, Sink, System};

/// What a run that fails part way does to the walk.
#[derive(Clone, Copy, PartialEq)]
enum Faults {
    /// Every model loads and runs to its end: a failure fails the test.
    Fail,
    /// A model that does not load is left out, one whose run fails (a fault model) is
    /// checked up to there.
    StopThere,
}

/// A check at one point of a run: the model's path, its system there, the time, the states.
type Check<'a> = dyn FnMut(&str, &System, f64, &[f64]) + 'a;

/// Every runnable model under `dirs`, run through 13 points of its span (the US06 cycle's
/// first minute: a launch and shifts, in a tenth of the run), `check(model, system, t, x)`
/// at each.
fn at_points_along_every_run(dirs: &[&str], faults: Faults, check: &mut Check) {
    let lib = blocksim_blocks::library();
    let mut models = Vec::new();
    for dir in dirs {
        common::runnable_models(&common::model_path(dir), &mut models);
    }
    assert!(models.len() >= 30, "{models:?}");
    for path in &models {
        let model = path.strip_prefix(common::repo_root()).unwrap().display().to_string();
        let mut sim = match Simulation::from_path(path, &[], &lib) {
            Ok(sim) => sim,
            Err(_) if faults == Faults::StopThere => continue,
            Err(e) => panic!("{model}: {}", e.render()),
        };
        let (start, stop) = (sim.spec().start_time_s, sim.spec().stop_time_s);
        let stop = stop.min(start + 60.0);
        let mut sinks: [&mut dyn Sink; 0] = [];
        let mut run = sim.start(&mut sinks, RunControl::default());
        let mut checked = 0;
        for k in 0..=12 {
            let t = start + (stop - start) * k as f64 / 12.0;
            run.advance_to(t);
            if run.error().is_some() && faults == Faults::StopThere {
                break;
            }
            assert!(run.error().is_none(), "{model}: {:?}", run.error());
            let (t, x) = (run.time(), run.states().to_vec());
            check(&model, run.system(), t, &x);
            checked += 1;
        }
        assert!(checked == 13 || faults == Faults::StopThere, "{model}: {checked} points");
    }
}

#[test]
fn blocks_declared_not_to_read_the_time_do_not_along_every_shipped_model() {
    at_points_along_every_run(&["models"], Faults::Fail, &mut |model, system, t, x| {
        for later in [t + 0.37, t + 1e4] {
            let found = system.undeclared_time_readers(t, x, later);
            assert!(found.is_empty(), "{model} at {t} s: these blocks read the time: {found:?}");
        }
    });
}

#[test]
fn blocks_declaring_their_outputs_to_be_their_states_give_them_along_every_shipped_model() {
    let mut declaring = std::collections::BTreeSet::new();
    at_points_along_every_run(&["models", "tests/models"], Faults::StopThere, &mut |model, system, t, x| {
        let wrong = system.undeclared_state_outputs(t, x);
        assert!(wrong.is_empty(), "{model} at {t} s: these blocks' outputs are not their states: {wrong:?}");
        declaring
            .extend(system.blocks_info().iter().filter(|b| b.state_outputs.is_some()).map(|b| b.type_name.clone()));
    });
    // Each declaring block type was checked somewhere.
    for ty in ["integrator", "hydraulic_volume", "piston", "equations"] {
        assert!(declaring.contains(ty), "no shipped model has a `{ty}` that declares its outputs: {declaring:?}");
    }
}
