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
