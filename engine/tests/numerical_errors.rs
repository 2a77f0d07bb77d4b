//! Numerical trouble stops a run with a structured error that names the time, the block
//! and the port or state, not a message to parse: the engine's own test, with mock blocks.

use blocksim_engine::model::ModelBuilder;
use blocksim_engine::ports::{Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, Library, MemorySink, ModelError, ParamKind, ParamSpec, SimError,
    Simulation,
};
use blocksim_solvers::Method;

/// One state from x(0) = 1, output `y = x`, failing as `what` says: a NaN output from
/// t = 1 s, a NaN derivative from t = 1 s, or `dx/dt = x^2`, whose solution has a pole at
/// t = 1 s (else `dx/dt = -x`).
#[derive(Clone)]
struct Trouble {
    what: &'static str,
}

const SPEC: BlockSpec = BlockSpec {
    type_name: "trouble",
    category: "test",
    summary: "A block that fails numerically in the way its parameter says",
    params: &[ParamSpec::required(
        "what",
        ParamKind::Text { choices: &["nan_output", "nan_derivative", "blow_up"] },
        "how it fails",
    )],
    outputs: &[PortDecl::output("y", "a signal that turns NaN at t = 1 s (nan_output)")],
    ..BlockSpec::EMPTY
};
const Y: Output = Output::named(&SPEC, "y");

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let what = match ctx.text("what")? {
        "nan_output" => "nan_output",
        "nan_derivative" => "nan_derivative",
        _ => "blow_up",
    };
    Ok(Box::new(Trouble { what }))
}

impl Block for Trouble {
    fn num_states(&self) -> usize {
        1
    }
    fn initial_states(&self, x0: &mut [f64]) {
        x0[0] = 1.0;
    }
    fn state_names(&self) -> Vec<String> {
        vec!["level".into()]
    }
    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[Y] = if self.what == "nan_output" && ctx.t >= 1.0 { f64::NAN } else { ctx.x[0] };
    }
    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        dx[0] = match self.what {
            "nan_derivative" if ctx.t >= 1.0 => f64::NAN,
            // x' = x^2 from x(0) = 1: x = 1 / (1 - t), a pole at t = 1 s.
            "blow_up" => ctx.x[0] * ctx.x[0],
            _ => -ctx.x[0],
        };
    }
}

fn run(what: &str) -> SimError {
    let mut library = Library::new();
    library.register(BlockType { spec: &SPEC, build });
    let mut model = ModelBuilder::new("trouble");
    model.stop_time(2.0).solver(Method::Dopri5, None);
    model.block("b", "trouble").param("what", what);
    let mut sim = Simulation::new(model.build(), &library).unwrap_or_else(|e| panic!("{}", e.render()));
    let mut memory = MemorySink::default();
    let result = sim.run(&mut [&mut memory]);
    assert!(!memory.rows.is_empty(), "what was computed before the failure is kept");
    result.outcome.expect_err("the run fails")
}

#[test]
fn a_nan_output_names_block_port_and_time() {
    match run("nan_output") {
        SimError::NonFiniteOutput { t, at_s, block, port, value, .. } => {
            assert_eq!((block.as_str(), port.as_str()), ("b", "y"));
            assert!(value.is_nan());
            // NaN from 1 s on: found at a trial point at or after it, in a step that starts
            // before it (its last stage is at its end).
            assert!(t < 1.0 && at_s >= 1.0 && at_s - t < 0.1, "t = {t}, at {at_s}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_nan_derivative_names_block_state_and_time() {
    match run("nan_derivative") {
        SimError::NonFiniteDerivative { t, at_s, block, state, .. } => {
            assert_eq!((block.as_str(), state.as_str()), ("b", "level"));
            // NaN from 1 s on: found at a trial point at or after it, in a step that starts
            // before it (its last stage is at its end).
            assert!(t < 1.0 && at_s >= 1.0 && at_s - t < 0.1, "t = {t}, at {at_s}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_solution_with_a_pole_stops_at_the_pole_naming_the_state() {
    match run("blow_up") {
        SimError::StepSizeUnderflow { t, block, state, method, .. } => {
            assert_eq!((block.as_str(), state.as_str(), method), ("b", "level", "dopri5"));
            assert!((t - 1.0).abs() < 1e-3, "the pole of x = 1 / (1 - t) is at 1 s, not {t}");
        }
        SimError::NonFiniteState { t, block, state, .. } => {
            assert_eq!((block.as_str(), state.as_str()), ("b", "level"));
            assert!((t - 1.0).abs() < 1e-3, "t = {t}");
        }
        other => panic!("{other:?}"),
    }
}
