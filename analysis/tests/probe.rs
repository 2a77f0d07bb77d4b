//! The engine's linear-analysis hooks (engine/src/compile/system/linear.rs): perturbed
//! evaluations, the engaged coupling rows, the shafts' states. (Here, not in the engine:
//! its unit tests cannot use the block library, which depends on it.)

use blocksim_engine::compile::{Perturbation, RowTerm};
use blocksim_engine::{Dim, Simulation, System};

const MODEL: &str = r#"
[model]
name = "probe"
[simulation]
stop_time = "1 s"
[blocks.source]
type = "constant"
value = 2.0
[blocks.k]
type = "gain"
k = 3.0
[blocks.other]
type = "gain"
k = 5.0
[blocks.x]
type = "integrator"
[blocks.y]
type = "integrator"
[blocks.a]
type = "inertia"
J = "0.5 kg*m^2"
w0 = "10 rad/s"
[blocks.b]
type = "inertia"
J = "1.5 kg*m^2"
w0 = "10 rad/s"
[blocks.clutch]
type = "dry_clutch"
locked = true
R = "0.1 m"
[blocks.drive]
type = "torque_source"
[connections]
s = ["source.out -> k.in, other.in, clutch.normal_force, drive.tau", "k.out -> x.in", "other.out -> y.in"]
d = ["drive.flange -- a.flange_a", "a.flange_b -- clutch.flange_a", "clutch.flange_b -- b.flange_a"]
"#;

fn system() -> System {
    let sim = Simulation::from_text(MODEL, "probe.toml", &[], &blocksim_blocks::library()).unwrap();
    sim.system().clone()
}

fn index(system: &System, name: &str) -> usize {
    system.blocks_info().iter().position(|b| b.name == name).unwrap()
}

#[test]
fn an_output_perturbation_reaches_every_reader_an_input_one_only_its_block() {
    let system = system();
    let (source, k) = (index(&system, "source"), index(&system, "k"));
    let x = system.blocks_info()[index(&system, "x")].states.start;
    let y = system.blocks_info()[index(&system, "y")].states.start;
    let state = system.initial_states();
    let mut dx = vec![0.0; system.n_states()];
    let mut out = system.probe(&[Perturbation::Output { block: source, port: 0 }]);
    out.evaluate(0.0, &state, &[0.5], &mut dx).unwrap();
    assert_eq!((dx[x], dx[y]), (3.0 * 2.5, 5.0 * 2.5));
    assert_eq!(out.output(source, 0), 2.5);
    // Evaluated again with another amount: the old one does not stay on.
    out.evaluate(0.0, &state, &[-1.0], &mut dx).unwrap();
    assert_eq!((dx[x], dx[y], out.output(source, 0)), (3.0, 5.0, 1.0));
    let mut input = system.probe(&[Perturbation::Input { block: k, port: 0 }]);
    input.evaluate(0.0, &state, &[0.5], &mut dx).unwrap();
    assert_eq!((dx[x], dx[y]), (3.0 * 2.5, 5.0 * 2.0));
    assert_eq!(input.input(k, 0), 2.0, "the signal itself is not perturbed");
}

#[test]
fn a_staged_output_is_perturbed_once_per_evaluation() {
    // The locked clutch's transmitted torque is a stage-1 output of a block evaluated
    // in two stages.
    let system = system();
    let clutch = index(&system, "clutch");
    let torque = system.blocks_info()[clutch].ports.outputs.iter().position(|p| p.name == "torque").unwrap();
    let state = system.initial_states();
    let mut dx = vec![0.0; system.n_states()];
    let mut probe = system.probe(&[Perturbation::Output { block: clutch, port: torque }]);
    probe.evaluate(0.0, &state, &[0.0], &mut dx).unwrap();
    let nominal = probe.output(clutch, torque);
    // (J_a + J_b) w' = T: the clutch passes J_b w' = 1.5 / 2 * 2 N m.
    assert!((nominal - 1.5).abs() < 1e-12, "{nominal}");
    for _ in 0..3 {
        probe.evaluate(0.0, &state, &[0.25], &mut dx).unwrap();
        assert!((probe.output(clutch, torque) - (nominal + 0.25)).abs() < 1e-12);
    }
}

#[test]
fn the_engaged_rows_follow_the_mode_and_the_shafts_name_their_states() {
    let system = system();
    let mut probe = system.probe(&[]);
    let state = system.initial_states();
    let mut dx = vec![0.0; system.n_states()];
    probe.evaluate(0.0, &state, &[], &mut dx).unwrap();
    let rows = probe.system().engaged_constraints();
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].label, "clutch lock-up");
    assert_eq!(rows[0].terms, vec![RowTerm { shaft: 0, coefficient: 1.0 }, RowTerm { shaft: 1, coefficient: -1.0 }]);
    let shafts = probe.system().shafts();
    assert_eq!(shafts.len(), 2);
    assert_eq!(shafts[1].inertia_kg_m2, 1.5);
    let dims = probe.system().state_dims();
    assert_eq!(dims[shafts[0].speed_state], Some(Dim::ANGULAR_SPEED));
    assert_eq!(dims[shafts[0].angle_state], Some(Dim::ANGLE));
}
