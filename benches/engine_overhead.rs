//! What the engine costs per right-hand-side evaluation: a model run through the engine
//! from its TOML file (blocks, signal buffers, the rotational network, the hybrid loop with
//! its zero-crossing checks) against the same right-hand side written by hand in Rust and
//! integrated by the same solver with the same options, stepping straight to the stop
//! time. Both runs must take the same steps and evaluations (asserted), so the ratio of
//! times is the ratio of the cost of one evaluation.
//!
//! - `clutch`: benches/models/clutch_slipping.toml, a dry clutch slipping between an engine
//!   inertia and a spring-held load, dopri5 (rtol 1e-8, atol 1e-10), 2 s.
//! - `robertson`: models/validation/robertson.toml, Robertson's kinetics as an `equations`
//!   block (its Jacobian from the symbolic partials), bdf (rtol 1e-8, atol 1e-14) to 1e11;
//!   the hand-written system gives the analytic Jacobian too.
//!
//! ```sh
//! cargo bench --bench engine_overhead              # criterion timings, then the ratios
//! cargo bench --bench engine_overhead -- clutch    # one case
//! ```
//!
//! Criterion times each run (engine and hand-written, `engine_overhead/<case>/...`); the
//! ratios printed at the end come from runs of the two interleaved in the same loop, so
//! that a machine shared with other work slows both alike.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use blocksim_engine::Simulation;
use blocksim_solvers::{new_integrator, Jacobian, Method, OdeSystem, RhsError, SolverOptions, SolverStats, Sparsity};
use criterion::{criterion_group, Criterion};

/// Interleaved runs of each side for the printed ratio (median of each).
const RATIO_REPEATS: usize = 41;

/// The clutch model's constants (benches/models/clutch_slipping.toml).
mod clutch {
    pub const J_E: f64 = 0.2;
    pub const J_L: f64 = 1.5;
    pub const T_E: f64 = 100.0;
    /// n mu_k R F = 2 * 0.3 * 0.1 m * 1500 N.
    pub const T_C: f64 = 2.0 * 0.3 * 0.1 * 1500.0;
    pub const K: f64 = 2000.0;
    pub const D: f64 = 5.0;
}

/// benches/models/clutch_slipping.toml by hand, in the engine's state order: the angles of
/// the three shafts (engine, load, ground), then their speeds.
struct HandClutch;

impl OdeSystem for HandClutch {
    fn dimension(&self) -> usize {
        6
    }

    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), RhsError> {
        use clutch::*;
        let (w_e, w_l, w_g) = (x[3], x[4], x[5]);
        let spring = K * (x[1] - x[2]) + D * (w_l - w_g);
        dx[0] = w_e;
        dx[1] = w_l;
        dx[2] = w_g;
        // Over the inertia, as the network's sparse LU divides by its pivot.
        dx[3] = (T_E - T_C) / J_E;
        dx[4] = (T_C - spring) / J_L;
        dx[5] = 0.0;
        Ok(())
    }
}

/// Robertson's kinetics (models/validation/robertson.toml) by hand, with its Jacobian.
struct HandRobertson {
    sparsity: Sparsity,
}

const K1: f64 = 0.04;
const K2: f64 = 3e7;
const K3: f64 = 1e4;

impl HandRobertson {
    fn new() -> Self {
        HandRobertson { sparsity: Sparsity::dense(3) }
    }
}

impl OdeSystem for HandRobertson {
    fn dimension(&self) -> usize {
        3
    }

    fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        dy[0] = -K1 * y[0] + K3 * y[1] * y[2];
        // y2^2 squared first, as the compiled expression `k2*y2^2` does.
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

/// One benchmarked model: the engine's run and the hand-written one.
struct Case {
    name: &'static str,
    sim: Simulation,
    hand: fn() -> Box<dyn OdeSystem>,
    x0: Vec<f64>,
}

impl Case {
    fn load(name: &'static str, model: &str, method: Method, hand: fn() -> Box<dyn OdeSystem>) -> Case {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(model);
        let library = blocksim_blocks::library();
        let mut sim = Simulation::from_path(&path, &[], &library).unwrap_or_else(|e| panic!("{model}: {e:?}"));
        sim.set_solver(method, None).expect("a variable-step method");
        let x0 = sim.system().initial_states();
        Case { name, sim, hand, x0 }
    }

    /// The options the engine's run uses (its loop caps the step of a variable-step
    /// method at a fraction of the span unless the model gives one).
    fn options(&self) -> SolverOptions {
        let spec = self.sim.spec();
        let mut options = spec.solver.options;
        if !spec.solver.max_step_given {
            options.max_step = (spec.stop_time_s - spec.start_time_s) * blocksim_engine::defaults::MAX_STEP_FRACTION;
        }
        options
    }

    fn engine_run(&mut self) -> SolverStats {
        let result = self.sim.run(&mut []);
        result.outcome.as_ref().unwrap_or_else(|e| panic!("{}: {e}", self.name));
        assert!(result.events.iter().all(|e| e.t == 0.0), "{}: an event after the start", self.name);
        result.stats
    }

    fn hand_run(&self) -> SolverStats {
        let spec = self.sim.spec();
        let mut sys = (self.hand)();
        let mut integrator = new_integrator(spec.solver.method, &self.options(), self.x0.len()).expect("solver");
        integrator.restart(&mut *sys, spec.start_time_s, &self.x0).expect("restart");
        while integrator.t() < spec.stop_time_s {
            integrator.step(&mut *sys, spec.stop_time_s).expect("step");
        }
        integrator.stats()
    }

    /// Both runs take the same steps and evaluations: the same equations, to round-off.
    fn check_same_work(&mut self) -> SolverStats {
        let (engine, hand) = (self.engine_run(), self.hand_run());
        let work = |s: &SolverStats| (s.steps, s.rejected_steps, s.rhs_evals, s.jacobian_evals, s.lu_decompositions);
        assert_eq!(work(&engine), work(&hand), "{}: engine {engine:?} vs hand-written {hand:?}", self.name);
        engine
    }
}

fn cases() -> Vec<Case> {
    vec![
        Case::load("clutch", "benches/models/clutch_slipping.toml", Method::Dopri5, || Box::new(HandClutch)),
        Case::load("robertson", "models/validation/robertson.toml", Method::Bdf, || Box::new(HandRobertson::new())),
    ]
}

/// The case names the command line selects (`cargo bench --bench engine_overhead -- clutch`).
fn selected(case: &Case) -> bool {
    let filters: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    filters.is_empty() || filters.iter().any(|f| case.name.contains(f.as_str()) || f.contains(case.name))
}

fn median(mut d: Vec<Duration>) -> Duration {
    d.sort();
    d[d.len() / 2]
}

fn timed(f: &mut dyn FnMut()) -> Duration {
    let start = Instant::now();
    f();
    start.elapsed()
}

fn engine_overhead(c: &mut Criterion) {
    for mut case in cases().into_iter().filter(selected) {
        let stats = case.check_same_work();
        eprintln!(
            "{}: {} steps ({} rejected), {} RHS evaluations, {} Jacobians, {} LU, in both runs",
            case.name,
            stats.steps,
            stats.rejected_steps,
            stats.rhs_evals,
            stats.jacobian_evals,
            stats.lu_decompositions
        );
        let mut group = c.benchmark_group(format!("engine_overhead/{}", case.name));
        group.bench_function("engine", |b| b.iter(|| std::hint::black_box(case.engine_run())));
        group.bench_function("hand_written", |b| b.iter(|| std::hint::black_box(case.hand_run())));
        group.finish();
    }
}

/// Per case, the time per evaluation of each side from interleaved runs, and the ratio.
fn ratios() {
    println!("\ntime per RHS evaluation, median of {RATIO_REPEATS} interleaved runs:");
    for mut case in cases().into_iter().filter(selected) {
        let evals = case.check_same_work().rhs_evals as f64;
        let (mut engine, mut hand) = (Vec::new(), Vec::new());
        for _ in 0..RATIO_REPEATS {
            engine.push(timed(&mut || {
                std::hint::black_box(case.engine_run());
            }));
            hand.push(timed(&mut || {
                std::hint::black_box(case.hand_run());
            }));
        }
        let per_eval = |d: Duration| d.as_secs_f64() / evals * 1e6;
        let (e, h) = (per_eval(median(engine)), per_eval(median(hand)));
        println!("  {:<10} engine {e:8.4} us   hand-written {h:8.4} us   ratio {:6.2}", case.name, e / h);
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    targets = engine_overhead
}

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    ratios();
}
