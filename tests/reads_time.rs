//! The blocks that declare their outputs and derivatives do not read the time
//! (`Block::reads_time`, which lets the engine skip them at a new time when their states
//! and inputs have not moved) give the same outputs and derivatives, bit for bit, at a
//! later time, at points along a run of every shipped model (their modes as the run
//! takes them: clutches slipping and locked, synchronisers travelling, controllers in
//! each phase).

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
