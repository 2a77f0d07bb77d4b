//! The analytic Jacobian the engine assembles from block partials (chain rule through
//! the signal graph) against finite differences, and the sparsity it derives from the
//! graph.

mod common;

use blocksim_engine::prepare;
use blocksim_solvers::{Jacobian, OdeSystem};

fn finite_difference(sys: &mut dyn OdeSystem, t: f64, x: &[f64]) -> Vec<Vec<f64>> {
    let n = x.len();
    let mut f0 = vec![0.0; n];
    sys.rhs(t, x, &mut f0).unwrap();
    let mut out = vec![vec![0.0; n]; n];
    for j in 0..n {
        let h = 1e-7 * x[j].abs().max(1e-3);
        let mut xp = x.to_vec();
        xp[j] += h;
        let mut f1 = vec![0.0; n];
        sys.rhs(t, &xp, &mut f1).unwrap();
        for i in 0..n {
            out[i][j] = (f1[i] - f0[i]) / h;
        }
    }
    out
}

fn check(model: &str, x: &[f64]) {
    let lib = blocksim_blocks::library();
    let mut p = prepare(&common::model_path(model), &[], &lib).unwrap_or_else(|e| panic!("{}", e.render()));
    let sys = &mut p.system;
    let n = sys.n_states();
    let mut jac = Jacobian::zeros(n);
    assert!(sys.jacobian(0.3, x, &mut jac).unwrap(), "{model}: analytic Jacobian available");
    let fd = finite_difference(sys, 0.3, x);
    for i in 0..n {
        for j in 0..n {
            let (a, d) = (jac.get(i, j), fd[i][j]);
            assert!((a - d).abs() <= 1e-5 * d.abs().max(1.0), "{model} J[{i}][{j}]: analytic {a}, FD {d}");
            if a != 0.0 {
                assert!(sys.sparsity().column(j).contains(&i), "{model}: J[{i}][{j}] outside the sparsity pattern");
            }
        }
    }
}

#[test]
fn equations_block_partials_match_finite_differences() {
    check("models/validation/robertson.toml", &[0.6, 2e-5, 0.3]);
    check("models/validation/van_der_pol.toml", &[1.5, -0.7]);
    check("models/validation/robertson_dae.toml", &[0.6, 2e-5, 0.3]);
}

#[test]
fn graph_sparsity_of_block_diagrams() {
    // oscillator: position' = velocity, velocity' = -(k x + c v)/m through gains and a sum.
    let lib = blocksim_blocks::library();
    let p = prepare(&common::model_path("models/examples/oscillator.toml"), &[], &lib).unwrap();
    let s = p.system.sparsity();
    assert_eq!(s.dimension(), 2);
    assert_eq!(s.nnz(), 4, "each state feeds both derivatives through the loop");
    let p = prepare(&common::model_path("models/validation/robertson_dae.toml"), &[], &lib).unwrap();
    assert_eq!(p.system.algebraic(), vec![false, false, true]);
}

/// The sparsity the compiler derives (the rotational network declaring that a shaft's
/// acceleration reads only the torques on its coupled group), and the finer one of the
/// modes the run is in (`OdeSystem::current_sparsity`: the couplings engaged now, the
/// clutches and synchronisers in their modes), hold every entry of a dense
/// finite-difference Jacobian, at points along runs of drivelines in several modes (amt4:
/// clutch slipping, open, locked, synchronisers engaged and travelling; at6's planetary
/// train; a truck box): no dependence is left out. The current pattern lies within the
/// compiler's and, for amt4, needs fewer column groups in every mode.
#[test]
fn the_sparsity_holds_every_entry_of_the_jacobian_along_driveline_runs() {
    let lib = blocksim_blocks::library();
    for (model, times) in [
        ("models/amt4.toml", &[0.5, 1.2, 2.25, 2.6, 3.3, 4.21, 5.0][..]),
        ("models/at6.toml", &[0.5, 2.0, 4.0, 7.5][..]),
        ("models/truck14.toml", &[1.0, 5.0][..]),
    ] {
        let mut sim = blocksim_engine::Simulation::from_path(common::model_path(model), &[], &lib).unwrap();
        let mut sinks: [&mut dyn blocksim_engine::Sink; 0] = [];
        let mut run = sim.start(&mut sinks, blocksim_engine::RunControl::default());
        let mut generations = std::collections::BTreeSet::new();
        for &t in times {
            run.advance_to(t);
            let mut sys = run.system().clone();
            let x = run.states().to_vec();
            let fd = finite_difference(&mut sys, t, &x);
            let every_mode = sys.sparsity().clone();
            let current = sys.current_sparsity().expect("a driveline reports its pattern in the current modes");
            generations.insert(current.generation);
            let now = current.pattern.clone();
            let names: Vec<String> = sys
                .blocks_info()
                .iter()
                .flat_map(|b| b.state_names.iter().map(move |s| format!("{}.{s}", b.name)))
                .collect();
            for (what, pattern) in [("the sparsity", &every_mode), ("the current modes' sparsity", &now)] {
                let mut outside = Vec::new();
                for (i, row) in fd.iter().enumerate() {
                    // Finite differences of a derivative that does not depend on a state are
                    // zero up to the round-off of the perturbed evaluation.
                    let noise = 1e-4 * row.iter().fold(1e-9_f64, |m, d| m.max(d.abs()));
                    for (j, &d) in row.iter().enumerate() {
                        if d.abs() > noise && !pattern.column(j).contains(&i) {
                            outside.push(format!(
                                "d {}'/d {} = {d:e} (the row's largest {:e})",
                                names[i],
                                names[j],
                                noise * 1e4
                            ));
                        }
                    }
                }
                assert!(outside.is_empty(), "{model} at {t} s: entries outside {what}: {outside:?}");
            }
            for j in 0..now.dimension() {
                for i in now.column(j) {
                    assert!(
                        every_mode.column(j).contains(i),
                        "{model} at {t} s: ({i}, {j}) only in the current pattern"
                    );
                }
            }
            if model == "models/amt4.toml" {
                let (fewer, all) = (now.column_groups().len(), every_mode.column_groups().len());
                assert!(2 * fewer <= all, "{model} at {t} s: {fewer} column groups in the current modes, {all} in all");
            }
        }
        if model == "models/amt4.toml" {
            assert!(generations.len() >= 3, "{model}: the pattern changes with the modes ({generations:?})");
        }
    }
}

/// A chain of N inertias joined by shafts has a banded Jacobian: phi_i' = w_i, and w_i'
/// reads the angles and speeds of shaft i and its neighbours, so 7 N - 4 entries, not the
/// (2 N)^2 of a network taken as one block.
#[test]
fn a_chain_of_inertias_has_a_banded_jacobian() {
    let n = 50;
    let mut text = String::from("[simulation]\nstop_time = \"1 ms\"\n");
    for i in 0..n {
        text += &format!("[blocks.j{i}]\ntype = \"inertia\"\nJ = \"0.01 kg*m^2\"\n");
    }
    let mut joins = Vec::new();
    for i in 0..n - 1 {
        text += &format!("[blocks.s{i}]\ntype = \"shaft\"\nk = \"1000 N*m\"\nd = \"0.1 N*m*s/rad\"\n");
        joins.push(format!("\"j{i}.flange -- s{i}.flange_a\", \"s{i}.flange_b -- j{}.flange\"", i + 1));
    }
    text += &format!("[connections]\nchain = [{}]\n", joins.join(", "));
    let sim = blocksim_engine::Simulation::from_text(&text, "chain.toml", &[], &blocksim_blocks::library())
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let sparsity = sim.system().sparsity();
    assert_eq!(sparsity.dimension(), 2 * n);
    assert_eq!(sparsity.nnz(), 7 * n - 4);
}

/// A rigid train of N inertias joined by gears is one coupled group: phi_i' = w_i, and
/// every w_i' reads the torques on the whole train. A spring from each inertia to one hub
/// makes those read all 2 N angles and speeds and the hub's two states, and the hub's
/// acceleration reads them too: N + 1 + (N + 1) (2 N + 2) entries. The shared lists and
/// shortcuts that keep its compile time linear (engine/src/compile/system/jacobian.rs)
/// leave out none and add none.
#[test]
fn a_rigid_gear_train_is_one_dense_block() {
    let n = 40;
    let mut text =
        String::from("[simulation]\nstop_time = \"1 ms\"\n[blocks.hub]\ntype = \"inertia\"\nJ = \"1 kg*m^2\"\n");
    for i in 0..n {
        text += &format!("[blocks.j{i}]\ntype = \"inertia\"\nJ = \"0.01 kg*m^2\"\nw0 = \"{} rad/s\"\n", 10 + i % 3);
        text += &format!("[blocks.s{i}]\ntype = \"shaft\"\nk = \"100 N*m\"\nd = \"0.1 N*m*s/rad\"\n");
    }
    let mut joins = Vec::new();
    for i in 0..n - 1 {
        text += &format!("[blocks.g{i}]\ntype = \"gear\"\nratio = {}\n", if i % 2 == 0 { 2.0 } else { 0.5 });
        joins.push(format!("\"j{i}.flange_b -- g{i}.flange_a\", \"g{i}.flange_b -- j{}.flange_a\"", i + 1));
    }
    for i in 0..n {
        joins.push(format!("\"j{i}.flange -- s{i}.flange_a\", \"s{i}.flange_b -- hub.flange\""));
    }
    text += &format!("[connections]\ntrain = [{}]\n", joins.join(", "));
    let sim = blocksim_engine::Simulation::from_text(&text, "train.toml", &[], &blocksim_blocks::library())
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let sparsity = sim.system().sparsity();
    assert_eq!(sparsity.dimension(), 2 * (n + 1));
    assert_eq!(sparsity.nnz(), n + 1 + (n + 1) * (2 * n + 2));
    for j in 0..2 * (n + 1) {
        let rows = sparsity.column(j);
        assert!((n + 1..2 * (n + 1)).all(|w| rows.contains(&w)), "every acceleration reads state {j}");
    }
}
