//! The stiff validation models (models/validation) under each implicit solver against
//! the Test Set for IVP Solvers references (Mazzia & Magherini, Bari): ROBER at t = 1e11,
//! VDPOL (epsilon = 1e-6) at t = 2. The accuracy asked of a solver at rtol = 10^-d is at
//! least d - 1 significant correct digits (the test set's scd measure).

use crate::common::{model_path, run_model};

// Digits as published; more than f64 holds.
#[allow(clippy::excessive_precision)]
const ROBER_REF: [f64; 3] = [0.2083340149701255e-07, 0.8333360770334713e-13, 0.9999999791665050];
#[allow(clippy::excessive_precision)]
const VDPOL_REF: [f64; 2] = [0.1706167732170483e+01, -0.8928097010247975e+00];
/// ROBER at t = 40, the value every stiff-solver suite prints (e.g. SUNDIALS cvRoberts).
#[allow(clippy::excessive_precision)]
const ROBER_40: [f64; 3] = [0.7158270687193433, 9.185534764557338e-06, 0.2841637457458968];

fn significant_digits(y: &[f64], reference: &[f64]) -> f64 {
    y.iter().zip(reference).map(|(a, r)| -((a - r).abs() / r.abs()).max(1e-300).log10()).fold(f64::INFINITY, f64::min)
}

/// Final values of the given signals after running `model` with `sets` overrides.
fn final_values(model: &str, sets: &[&str], signals: &[&str], stop: Option<f64>) -> (Vec<f64>, String) {
    let out = run_model(&model_path(model), sets, stop, &mut []).unwrap_or_else(|e| panic!("{}", e.render()));
    if let Err(e) = &out.result.outcome {
        panic!("{model} {sets:?}: {e}");
    }
    let values = signals.iter().map(|s| *out.series(s).last().unwrap()).collect();
    let s = out.result.stats;
    let summary = format!(
        "{} steps, {} rejected, {} rhs, {} jacobians, {} LU",
        s.steps, s.rejected_steps, s.rhs_evals, s.jacobian_evals, s.lu_decompositions
    );
    (values, summary)
}

fn check(model: &str, method: &str, rtol_digits: i32, signals: &[&str], reference: &[f64], atol: f64) {
    let rtol = 10f64.powi(-rtol_digits);
    let path = model_path(model);
    let lib = blocksim_blocks::library();
    let mut sim = blocksim_engine::Simulation::from_path(&path, &[], &lib).unwrap();
    let spec = sim.spec_mut();
    spec.solver.method = blocksim_solvers::Method::from_name(method).unwrap();
    spec.solver.options.rtol = rtol;
    spec.solver.options.atol = atol;
    let mut memory = blocksim_engine::MemorySink::default();
    let result = sim.run(&mut [&mut memory]);
    if let Err(e) = &result.outcome {
        panic!("{model} with {method} at rtol {rtol:e}: {e}");
    }
    let y: Vec<f64> = signals.iter().map(|s| *memory.series(s).unwrap().last().unwrap()).collect();
    let scd = significant_digits(&y, reference);
    let s = result.stats;
    println!(
        "{model:<40} {method:<7} rtol 1e-{rtol_digits}: scd {scd:.2}, {} steps, {} rejected, {} rhs, {} jac, {} LU",
        s.steps, s.rejected_steps, s.rhs_evals, s.jacobian_evals, s.lu_decompositions
    );
    assert!(
        scd >= (rtol_digits - 1) as f64,
        "{model} {method} rtol 1e-{rtol_digits}: only {scd:.2} correct digits: {y:?}"
    );
}

const ROBER: &str = "models/validation/robertson.toml";
const ROBER_DAE: &str = "models/validation/robertson_dae.toml";
const VDPOL: &str = "models/validation/van_der_pol.toml";
const Y3: [&str; 3] = ["rober.y1", "rober.y2", "rober.y3"];

#[test]
fn robertson_with_radau5_and_bdf() {
    for method in ["radau5", "bdf"] {
        for d in [4, 6, 8] {
            // y2 is ~1e-13 at the end: its absolute tolerance must be far below that.
            check(ROBER, method, d, &Y3, &ROBER_REF, 1e-6 * 10f64.powi(-d) * 1e-8);
        }
    }
}

#[test]
fn van_der_pol_with_radau5_and_bdf() {
    for method in ["radau5", "bdf"] {
        for d in [4, 6, 8] {
            // atol = rtol / 100: y2 jumps by O(1) in the relaxation, where an absolute
            // tolerance equal to rtol lets bdf lose a few tenths of a digit.
            check(VDPOL, method, d, &["vdp.y1", "vdp.y2"], &VDPOL_REF, 1e-2 * 10f64.powi(-d));
        }
    }
}

#[test]
fn robertson_dae_with_radau5() {
    for d in [4, 6, 8] {
        check(ROBER_DAE, "radau5", d, &Y3, &ROBER_REF, 1e-6 * 10f64.powi(-d) * 1e-8);
    }
}

#[test]
fn robertson_dae_with_an_explicit_solver_eliminates_the_algebraic_variable() {
    // dopri5 cannot integrate 0 = y1 + y2 + y3 - 1; the engine solves it at every evaluation.
    let (y, _) = final_values(ROBER_DAE, &[], &Y3, Some(40.0));
    let lib = blocksim_blocks::library();
    let mut sim = blocksim_engine::Simulation::from_path(model_path(ROBER_DAE), &[], &lib).unwrap();
    sim.set_stop_time(40.0).unwrap();
    let spec = sim.spec_mut();
    spec.solver.method = blocksim_solvers::Method::Dopri5;
    spec.solver.options.rtol = 1e-8;
    spec.solver.options.atol = 1e-14;
    let mut memory = blocksim_engine::MemorySink::default();
    let result = sim.run(&mut [&mut memory]);
    assert!(result.outcome.is_ok(), "{:?}", result.outcome);
    let y_explicit: Vec<f64> = Y3.iter().map(|s| *memory.series(s).unwrap().last().unwrap()).collect();
    assert!(significant_digits(&y_explicit, &ROBER_40) >= 7.0, "{y_explicit:?}");
    assert!(significant_digits(&y, &ROBER_40) >= 7.0, "radau5 {y:?}");
    for row in &memory.rows {
        let sum: f64 = row.iter().sum();
        assert!((sum - 1.0).abs() < 1e-10, "conservation: y1 + y2 + y3 = {sum}");
    }
}
