//! Robertson's kinetics to t = 1e11 under blocksim's BDF and under diffsol's BDF, in one
//! process, for the speed target "Robertson from a TOML `equations` block at most 1.0x
//! diffsol's BDF in-process".
//!
//! Cases, all at the same rtol and atol, all integrated to the same final time:
//! - `blocksim toml`: models/validation/robertson.toml through `Simulation::from_path`, its
//!   solver switched to bdf, the whole `sim.run(&mut [])` (its Jacobian from the
//!   `equations` block's symbolic partials);
//! - `blocksim hand`: blocksim's BDF alone on the right-hand side written in Rust with its
//!   analytic Jacobian, with the options the engine's run uses (its step capped at 1/50 of
//!   the span, blocksim_engine::defaults::MAX_STEP_FRACTION);
//! - `blocksim hand, no cap`: the same without that cap (diffsol has none);
//! - `diffsol`: diffsol's BDF on nalgebra dense matrices and its dense LU, the right-hand
//!   side and the Jacobian's action as closures (the form of diffsol's own Robertson test
//!   model), stepped to the stop time; then diffsol at tighter tolerances, to compare at
//!   similar accuracy.
//!
//! Every repetition runs each case once (rotating which goes first), and each case's time
//! is the median of its runs: the machine is shared, and interleaving slows all alike.
//! Accuracy is the test set's scd, -log10 of the largest relative error of the final state
//! against the ROBER reference (as solvers/examples/work_precision.rs computes it).
//!
//! ```sh
//! cargo run --release --manifest-path benches/diffsol_peer/Cargo.toml
//! ```

use std::time::{Duration, Instant};

use blocksim_engine::Simulation;
use blocksim_solvers::{new_integrator, Jacobian, Method, OdeSystem, RhsError, SolverOptions, SolverStats, Sparsity};
use diffsol::{NalgebraLU, NalgebraMat, OdeBuilder, OdeEquations, OdeSolverMethod, OdeSolverStopReason, Op};

/// Tolerances of the bdf case of benches/engine_overhead.rs (y2 ends near 1e-13, so atol
/// must be far below it).
const RTOL: f64 = 1e-8;
const ATOL: f64 = 1e-14;
/// Tighter tolerances diffsol also runs at (atol / rtol kept at 1e-6).
const DIFFSOL_TIGHTER_RTOL: [f64; 2] = [1e-9, 1e-10];
const T_END: f64 = 1e11;
/// Interleaved runs of each case.
const REPEATS: usize = 201;

const K1: f64 = 0.04;
const K2: f64 = 3e7;
const K3: f64 = 1e4;

/// ROBER at t = 1e11 from the Test Set for IVP Solvers (Mazzia & Magherini, University of
/// Bari, release 2.4, rober.f), as in solvers/tests/problems/mod.rs.
// Digits as published; more than f64 holds.
#[allow(clippy::excessive_precision)]
const ROBER_REF: [f64; 3] = [0.2083340149701255e-07, 0.8333360770334713e-13, 0.9999999791665050];

/// What one run did and where it ended.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Work {
    steps: u64,
    rejected: u64,
    rhs: u64,
    jacobians: u64,
    lu: u64,
    y: [f64; 3],
}

impl Work {
    /// What blocksim's solver counted, ending at `y`.
    fn of_blocksim(s: &SolverStats, y: [f64; 3]) -> Work {
        Work {
            steps: s.steps,
            rejected: s.rejected_steps,
            rhs: s.rhs_evals,
            jacobians: s.jacobian_evals,
            lu: s.lu_decompositions,
            y,
        }
    }
}

/// The test set's scd: -log10 of the largest relative error over the components.
fn significant_digits(y: &[f64; 3]) -> f64 {
    y.iter().zip(ROBER_REF).map(|(a, r)| -((a - r).abs() / r.abs()).max(1e-300).log10()).fold(f64::INFINITY, f64::min)
}

/// models/validation/robertson.toml under bdf at `rtol`, `atol`, stopping at `T_END`.
struct FromToml {
    sim: Simulation,
    /// Where `rober.y1`, `rober.y2`, `rober.y3` are among the logged signals.
    columns: [usize; 3],
    logged: Vec<f64>,
}

impl FromToml {
    fn load(rtol: f64, atol: f64) -> FromToml {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/validation/robertson.toml");
        let library = blocksim_blocks::library();
        let mut sim = Simulation::from_path(path, &[], &library).unwrap_or_else(|e| panic!("{path}: {e:?}"));
        sim.set_solver(Method::Bdf, None).expect("bdf is variable-step");
        sim.set_stop_time(T_END).expect("a stop time after the start");
        let options = &mut sim.spec_mut().solver.options;
        options.rtol = rtol;
        options.atol = atol;
        let names: Vec<String> = sim.system().logged().iter().map(|(info, _)| info.name()).collect();
        let column =
            |name: &str| names.iter().position(|n| n == name).unwrap_or_else(|| panic!("no {name} in {names:?}"));
        let columns = [column("rober.y1"), column("rober.y2"), column("rober.y3")];
        FromToml { logged: vec![0.0; names.len()], sim, columns }
    }

    /// The engine's options for this run, as its loop sets them (the step capped at a
    /// fraction of the span unless the model gives one).
    fn options(&self) -> SolverOptions {
        let spec = self.sim.spec();
        let mut options = spec.solver.options;
        if !spec.solver.max_step_given {
            options.max_step = (spec.stop_time_s - spec.start_time_s) * blocksim_engine::defaults::MAX_STEP_FRACTION;
        }
        options
    }

    fn run(&mut self) -> Work {
        let result = self.sim.run(&mut []);
        result.outcome.as_ref().unwrap_or_else(|e| panic!("robertson.toml: {e}"));
        // After a run the system holds the state it ended in, its outputs evaluated there.
        self.sim.system().logged_values(&mut self.logged);
        Work::of_blocksim(&result.stats, self.columns.map(|c| self.logged[c]))
    }
}

/// Robertson's kinetics by hand, with its analytic Jacobian (as in benches/engine_overhead.rs).
struct HandRobertson {
    sparsity: Sparsity,
}

impl OdeSystem for HandRobertson {
    fn dimension(&self) -> usize {
        3
    }

    fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        dy[0] = -K1 * y[0] + K3 * y[1] * y[2];
        dy[1] = K1 * y[0] - K3 * y[1] * y[2] - K2 * (y[1] * y[1]);
        dy[2] = K2 * (y[1] * y[1]);
        Ok(())
    }

    fn jacobian_sparsity(&self) -> Option<&Sparsity> {
        Some(&self.sparsity)
    }

    fn jacobian(&mut self, _t: f64, y: &[f64], jac: &mut Jacobian) -> Result<bool, RhsError> {
        jac.fill_zero();
        jac.set(0, 0, -K1);
        jac.set(0, 1, K3 * y[2]);
        jac.set(0, 2, K3 * y[1]);
        jac.set(1, 0, K1);
        jac.set(1, 1, -K3 * y[2] - 2.0 * K2 * y[1]);
        jac.set(1, 2, -K3 * y[1]);
        jac.set(2, 1, 2.0 * K2 * y[1]);
        Ok(true)
    }
}

/// blocksim's BDF alone from y(0) = (1, 0, 0) to `T_END`, stepping straight to it.
fn hand_run(options: &SolverOptions) -> Work {
    let mut sys = HandRobertson { sparsity: Sparsity::dense(3) };
    let mut integrator = new_integrator(Method::Bdf, options, 3).expect("bdf");
    integrator.restart(&mut sys, 0.0, &[1.0, 0.0, 0.0]).expect("restart");
    while integrator.t() < T_END {
        integrator.step(&mut sys, T_END).expect("step");
    }
    let x = integrator.x();
    Work::of_blocksim(&integrator.stats(), [x[0], x[1], x[2]])
}

/// diffsol's BDF at `rtol`, `atol`: the problem built once, each call a new solver from
/// y(0) to `T_END` (its initial step and first factorisation included, as blocksim's
/// restart is).
fn diffsol_case(rtol: f64, atol: f64) -> Box<dyn FnMut() -> Work> {
    let problem = OdeBuilder::<NalgebraMat<f64>>::new()
        .rtol(rtol)
        .atol([atol])
        .p([K1, K2, K3])
        .rhs_implicit(
            |y, p, _t, dy| {
                dy[0] = -p[0] * y[0] + p[2] * y[1] * y[2];
                dy[1] = p[0] * y[0] - p[2] * y[1] * y[2] - p[1] * (y[1] * y[1]);
                dy[2] = p[1] * (y[1] * y[1]);
            },
            // J v
            |y, p, _t, v, jv| {
                jv[0] = -p[0] * v[0] + p[2] * y[2] * v[1] + p[2] * y[1] * v[2];
                jv[1] = p[0] * v[0] - (p[2] * y[2] + 2.0 * p[1] * y[1]) * v[1] - p[2] * y[1] * v[2];
                jv[2] = 2.0 * p[1] * y[1] * v[1];
            },
        )
        .init(|_p, _t, y| y.copy_from_slice(&[1.0, 0.0, 0.0]), 3)
        .build()
        .expect("diffsol problem");
    Box::new(move || {
        // The right-hand side's counters live in the problem and add up over runs.
        let before = problem.eqn.rhs().statistics();
        let mut solver = problem.bdf::<NalgebraLU<f64>>().expect("diffsol bdf");
        solver.set_stop_time(T_END).expect("stop time");
        while !matches!(solver.step().expect("diffsol step"), OdeSolverStopReason::TstopReached) {}
        let s = solver.get_statistics();
        let after = problem.eqn.rhs().statistics();
        let y = &solver.state().y;
        Work {
            steps: s.number_of_steps as u64,
            rejected: (s.number_of_error_test_failures + s.number_of_nonlinear_solver_fails) as u64,
            rhs: (after.number_of_calls - before.number_of_calls) as u64,
            jacobians: (after.number_of_matrix_evals - before.number_of_matrix_evals) as u64,
            lu: s.number_of_linear_solver_setups as u64,
            y: [y[0], y[1], y[2]],
        }
    })
}

struct Case {
    name: String,
    run: Box<dyn FnMut() -> Work>,
    times: Vec<Duration>,
    work: Option<Work>,
}

impl Case {
    fn new(name: impl Into<String>, run: Box<dyn FnMut() -> Work>) -> Case {
        Case { name: name.into(), run, times: Vec::with_capacity(REPEATS), work: None }
    }

    /// One timed run; every run must do the same work as the first (it starts afresh).
    fn timed_run(&mut self) {
        let start = Instant::now();
        let work = std::hint::black_box((self.run)());
        self.times.push(start.elapsed());
        match self.work {
            None => self.work = Some(work),
            Some(first) => assert_eq!(first, work, "{}: a run did other work than the first", self.name),
        }
    }

    fn median(&self) -> Duration {
        let mut t = self.times.clone();
        t.sort();
        t[t.len() / 2]
    }
}

fn main() {
    let mut toml = FromToml::load(RTOL, ATOL);
    let capped = toml.options();
    let uncapped = SolverOptions { max_step: f64::INFINITY, ..capped };
    let mut cases = vec![
        Case::new("blocksim toml", Box::new(move || toml.run())),
        Case::new("blocksim hand", Box::new(move || hand_run(&capped))),
        Case::new("blocksim hand, no cap", Box::new(move || hand_run(&uncapped))),
        Case::new("diffsol", diffsol_case(RTOL, ATOL)),
    ];
    for rtol in DIFFSOL_TIGHTER_RTOL {
        cases.push(Case::new(format!("diffsol rtol {rtol:.0e}"), diffsol_case(rtol, rtol * ATOL / RTOL)));
    }

    // One untimed round first: code and caches warm, the first run of each checked.
    for case in &mut cases {
        case.timed_run();
        case.times.clear();
    }
    for rep in 0..REPEATS {
        let n = cases.len();
        for k in 0..n {
            cases[(rep + k) % n].timed_run();
        }
    }

    println!("Robertson to t = {T_END:e}, bdf, median of {REPEATS} interleaved runs per case");
    println!("(tolerances rtol {RTOL:e}, atol {ATOL:e} unless the name says; atol / rtol kept)\n");
    println!(
        "{:<24} {:>10} {:>6} {:>4} {:>6} {:>5} {:>5} {:>6}   y(1e11)",
        "case", "ms/run", "steps", "rej", "rhs", "jac", "LU", "scd"
    );
    for case in &cases {
        let w = case.work.expect("run at least once");
        println!(
            "{:<24} {:>10.3} {:>6} {:>4} {:>6} {:>5} {:>5} {:>6.2}   [{:.10e}, {:.10e}, {:.10e}]",
            case.name,
            case.median().as_secs_f64() * 1e3,
            w.steps,
            w.rejected,
            w.rhs,
            w.jacobians,
            w.lu,
            significant_digits(&w.y),
            w.y[0],
            w.y[1],
            w.y[2]
        );
    }
    let time = |name: &str| cases.iter().find(|c| c.name == name).expect("a case of that name").median().as_secs_f64();
    let diffsol = time("diffsol");
    println!("\nratios at equal tolerance (target: blocksim toml / diffsol <= 1.0):");
    for name in ["blocksim toml", "blocksim hand", "blocksim hand, no cap"] {
        println!("  {name:<22} / diffsol = {:.2}", time(name) / diffsol);
    }
    println!(
        "\ndiffsol's rejected steps are its error-test and Newton failures; its LU column counts its \
         linear-solver setups.\nEqual tolerance is not equal accuracy: compare the scd column too."
    );
}
