//! The block contract, from the engine's side, with mock blocks: ports, optional inputs,
//! zero crossings and parameter bounds as a spec declares them, and the errors for a
//! block that does not keep its declaration.

use blocksim_engine::mechanics::{FlangeDecl, Mechanics};
use blocksim_engine::ports::{Flange, FlangeSpec, Input, Output, PortDecl, ZeroCrossing, ZeroCrossingDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Direction, EventCtx, EventKind, Library, MemorySink, ModelError,
    ParamKind, ParamSpec, Ports, Simulation,
};

/// `y = a + 10 opt + 100 b`, with `opt` there only if `with_opt`; a zero crossing
/// `t - at` (rising) that logs an event; `gain` > 0 scales y, `limit` may be left out.
#[derive(Clone)]
struct Probe {
    with_opt: bool,
    gain: f64,
    limit: Option<f64>,
    at_s: f64,
    crossed: bool,
}

const PROBE: BlockSpec = BlockSpec {
    type_name: "probe",
    category: "test",
    summary: "A block that shows what the engine made of its declaration",
    params: &[
        ParamSpec::optional("with_opt", ParamKind::Bool, "false", "whether it has the input `opt`"),
        ParamSpec::optional("gain", ParamKind::Scalar(None), "1", "factor on y").bounded(Bound::Positive),
        ParamSpec::omittable("limit", ParamKind::Scalar(None), "upper limit of y; left out: none"),
        ParamSpec::optional("at", ParamKind::Scalar(None), "0.5", "when the zero crossing rises"),
    ],
    inputs: &[
        PortDecl::input("a", "first").feedthrough(),
        PortDecl::input("opt", "only with with_opt = true").feedthrough().optional(),
        PortDecl::input("b", "last").feedthrough(),
    ],
    outputs: &[PortDecl::output("y", "gain (a + 10 opt + 100 b), limited")],
    zero_crossings: &[ZeroCrossingDecl { name: "passed", direction: Direction::Rising, doc: "t passes `at`" }],
    ..BlockSpec::EMPTY
};
const A: Input = Input::named(&PROBE, "a");
const OPT: Input = Input::named(&PROBE, "opt");
const B: Input = Input::named(&PROBE, "b");
const Y: Output = Output::named(&PROBE, "y");
const PASSED: ZeroCrossing = ZeroCrossing::named(&PROBE, "passed");

fn build_probe(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    Ok(Box::new(Probe {
        with_opt: ctx.boolean("with_opt")?,
        gain: ctx.scalar("gain")?,
        limit: ctx.optional_scalar("limit")?,
        at_s: ctx.scalar("at")?,
        crossed: false,
    }))
}

impl Block for Probe {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        Ports::declared(spec).without(OPT, self.with_opt)
    }
    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let y_raw = self.gain * (ctx.u[A] + 10.0 * ctx.u[OPT] + 100.0 * ctx.u[B]);
        y[Y] = self.limit.map_or(y_raw, |limit| y_raw.min(limit));
    }
    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        z[PASSED] = ctx.t - self.at_s;
    }
    fn on_event(&mut self, ev: &mut EventCtx) {
        if !self.crossed {
            self.crossed = true;
            ev.changed("passed");
        }
    }
}

/// A mechanical block whose `Mechanics` names a flange its spec does not declare.
#[derive(Clone)]
struct Misdeclared;

const MISDECLARED: BlockSpec = BlockSpec {
    type_name: "misdeclared",
    category: "test",
    summary: "Declares flange `a`, builds flange `b`",
    flanges: &[FlangeSpec { name: "a", doc: "the declared one" }],
    ..BlockSpec::EMPTY
};
const FLANGE_A: Flange = Flange::named(&MISDECLARED, "a");

impl Block for Misdeclared {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(Mechanics {
            flanges: vec![FlangeDecl { name: "b".into(), ..FlangeDecl::new(FLANGE_A) }],
            ..Default::default()
        })
    }
    fn outputs(&self, _ctx: &Ctx, y: &mut [f64]) {
        y[FLANGE_A.torque()] = 0.0;
    }
}

/// A block that leaves out an input its spec does not call optional.
#[derive(Clone)]
struct DropsRequired;

const DROPS_REQUIRED: BlockSpec = BlockSpec {
    type_name: "drops_required",
    category: "test",
    summary: "Leaves out a required input",
    inputs: &[PortDecl::input("in", "required")],
    ..BlockSpec::EMPTY
};

impl Block for DropsRequired {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        Ports::declared(spec).without(Input::named(&DROPS_REQUIRED, "in"), false)
    }
    fn outputs(&self, _ctx: &Ctx, _y: &mut [f64]) {}
}

/// Declares `gain` > 0 with the default 0: a sentinel its bound refuses.
const SENTINEL: BlockSpec = BlockSpec {
    type_name: "sentinel",
    category: "test",
    summary: "A default outside its own bound",
    params: &[ParamSpec::optional("gain", ParamKind::Scalar(None), "0", "factor").bounded(Bound::Positive)],
    ..BlockSpec::EMPTY
};

fn library() -> Library {
    let mut library = blocksim_blocks::library();
    library.register(BlockType { spec: &PROBE, build: build_probe });
    library.register(BlockType { spec: &MISDECLARED, build: |_| Ok(Box::new(Misdeclared)) });
    library.register(BlockType { spec: &DROPS_REQUIRED, build: |_| Ok(Box::new(DropsRequired)) });
    library.register(BlockType { spec: &SENTINEL, build: |_| Ok(Box::new(DropsRequired)) });
    library
}

const SOURCES: &str = r#"
[model]
name = "contract"
[simulation]
stop_time = "1 s"
solver = { method = "rk4", step = "0.1 s" }
output = { step = "0.5 s" }
[blocks.one]
type = "constant"
value = 1
[blocks.two]
type = "constant"
value = 2
[blocks.three]
type = "constant"
value = 3
"#;

fn compile(extra: &str) -> Result<Simulation, ModelError> {
    Simulation::from_text(&format!("{SOURCES}{extra}"), "contract.toml", &[], &library())
}

fn last_y(extra: &str) -> f64 {
    let mut sim = compile(extra).unwrap_or_else(|e| panic!("{}", e.render()));
    let mut memory = MemorySink::default();
    let result = sim.run(&mut [&mut memory]);
    assert!(result.outcome.is_ok(), "{:?}", result.outcome);
    *memory.series("p.y").unwrap().last().unwrap()
}

#[test]
fn an_optional_input_left_out_keeps_its_slot_reads_zero_and_cannot_be_connected() {
    let without = "[blocks.p]\ntype = \"probe\"\n[connections]\nc = [\"one.out -> p.a\", \"three.out -> p.b\"]\n";
    assert_eq!(last_y(without), 1.0 + 300.0, "`b` is read at its declared slot, `opt` reads 0");

    let with = "[blocks.p]\ntype = \"probe\"\nwith_opt = true\n[connections]\n\
                c = [\"one.out -> p.a\", \"two.out -> p.opt\", \"three.out -> p.b\"]\n";
    assert_eq!(last_y(with), 1.0 + 20.0 + 300.0);

    let connected = "[blocks.p]\ntype = \"probe\"\n[connections]\n\
                     c = [\"one.out -> p.a\", \"two.out -> p.opt\", \"three.out -> p.b\"]\n";
    let err = compile(connected).err().expect("`opt` is not there to connect");
    assert!(err.message.contains("was built without its optional input `opt`"), "{}", err.message);

    let unconnected = "[blocks.p]\ntype = \"probe\"\nwith_opt = true\n[connections]\n\
                       c = [\"one.out -> p.a\", \"three.out -> p.b\"]\n";
    let err = compile(unconnected).err().expect("a present optional input must be driven");
    assert!(err.message.contains("input `p.opt` is not connected"), "{}", err.message);
}

#[test]
fn a_declared_zero_crossing_names_its_event_and_watches_its_direction() {
    let model =
        "[blocks.p]\ntype = \"probe\"\nat = 0.25\n[connections]\nc = [\"one.out -> p.a\", \"three.out -> p.b\"]\n";
    let mut sim = compile(model).unwrap_or_else(|e| panic!("{}", e.render()));
    let result = sim.run(&mut []);
    assert!(result.outcome.is_ok(), "{:?}", result.outcome);
    let passed: Vec<_> = result
        .events
        .iter()
        .filter(
            |e| matches!(&e.cause, EventKind::ZeroCrossing { name, direction: Direction::Rising } if name == "passed"),
        )
        .collect();
    assert_eq!(passed.len(), 1, "{:?}", result.events);
    assert!((passed[0].t - 0.25).abs() < 1e-9, "{}", passed[0].t);
}

#[test]
fn a_bounded_parameter_is_refused_where_it_is_written_and_an_omitted_one_is_none() {
    let model =
        "[blocks.p]\ntype = \"probe\"\ngain = -2\n[connections]\nc = [\"one.out -> p.a\", \"three.out -> p.b\"]\n";
    let err = compile(model).err().expect("gain must be > 0");
    assert!(err.message.contains("parameter `gain` of block `p` must be > 0, not -2"), "{}", err.message);
    let rendered = err.render();
    assert!(rendered.contains("contract.toml:19:8"), "points at the value: {rendered}");

    let limited = "[blocks.p]\ntype = \"probe\"\ngain = 2\nlimit = 500\n[connections]\n\
                   c = [\"one.out -> p.a\", \"three.out -> p.b\"]\n";
    assert_eq!(last_y(limited), 500.0);
    let unlimited =
        "[blocks.p]\ntype = \"probe\"\ngain = 2\n[connections]\nc = [\"one.out -> p.a\", \"three.out -> p.b\"]\n";
    assert_eq!(last_y(unlimited), 602.0, "no limit when it is left out");
}

#[test]
fn a_block_that_breaks_its_declaration_is_reported_as_a_library_bug() {
    let err = compile("[blocks.m]\ntype = \"misdeclared\"\n").err().expect("flange `b` is not declared");
    assert!(err.message.contains("has flanges [\"b\"] but declares [\"a\"] (a library bug)"), "{}", err.message);

    let err = compile("[blocks.d]\ntype = \"drops_required\"\n").err().expect("`in` is not optional");
    assert!(err.message.contains("leaves out input `in`, which its spec does not declare optional"), "{}", err.message);

    let err = compile("[blocks.s]\ntype = \"sentinel\"\n").err().expect("the default 0 is outside > 0");
    assert!(
        err.message.contains("the default 0 of `gain` in block type `sentinel` is outside its bound"),
        "{}",
        err.message
    );
}

#[test]
fn simulation_settings_are_checked_by_the_same_declarations() {
    let model = |solver: &str| format!("[model]\nname = \"s\"\n[simulation]\nstop_time = \"1 s\"\nsolver = {solver}\n");
    let load = |text: &str| Simulation::from_text(text, "s.toml", &[], &library()).err().expect("refused");

    let err = load(&model("{ method = \"dopri5\", rtol = -1 }"));
    assert!(err.message.contains("`rtol` in [simulation] solver must be > 0, not -1"), "{}", err.message);
    assert!(err.render().contains("s.toml:5:38"), "{}", err.render());

    let err = load(&model("{ method = \"bdf\", max_order = 7 }"));
    assert!(err.message.contains("`max_order` in [simulation] solver must be in [1, 5], not 7"), "{}", err.message);

    let err = load(&model("{ method = \"dopri5\", rtoll = 1e-6 }"));
    assert!(err.message.contains("unknown key `rtoll` in [simulation] solver"), "{}", err.message);
    assert!(err.render().contains("rtol"), "suggests the key: {}", err.render());

    let err = load(&model("{ method = \"dopri4\" }"));
    assert!(err.message.contains("unknown solver method `dopri4`"), "{}", err.message);

    let err = load("[model]\nname = \"s\"\n[simulation]\nstart_time = \"2 s\"\nstop_time = \"1 s\"\n");
    assert!(err.message.contains("stop_time must be after start_time"), "{}", err.message);
}
