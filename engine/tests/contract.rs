//! The block contract, from the engine's side, with mock blocks and models built in Rust
//! (no TOML): ports, optional inputs, zero crossings, parameter bounds and nested
//! parameters as a spec declares them, and the errors for a block that does not keep its
//! declaration.

use blocksim_engine::build::Selection;
use blocksim_engine::mechanics::{FlangeDecl, Mechanics};
use blocksim_engine::model::{BlockBuilder, ModelBuilder};
use blocksim_engine::ports::{Flange, FlangeSpec, Input, Output, PortDecl, ZeroCrossing, ZeroCrossingDecl};
use blocksim_engine::value::Value;
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Direction, EventCtx, EventKind, Library, MemorySink, ModelError,
    ParamKind, ParamSpec, Ports, Simulation,
};
use blocksim_solvers::Method;

/// `out = value`: the sources of these models.
#[derive(Clone)]
struct Source {
    value: f64,
}

const SOURCE: BlockSpec = BlockSpec {
    type_name: "source",
    category: "test",
    summary: "A constant",
    params: &[ParamSpec::required("value", ParamKind::Scalar(None), "the output")],
    outputs: &[PortDecl::output("out", "value")],
    ..BlockSpec::EMPTY
};
const SOURCE_OUT: Output = Output::named(&SOURCE, "out");

impl Block for Source {
    fn outputs(&self, _ctx: &Ctx, y: &mut [f64]) {
        y[SOURCE_OUT] = self.value;
    }
}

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

/// The declaration of one record of `Nested`'s `events`.
const EVENT: BlockSpec = BlockSpec {
    type_name: "an event",
    params: &[
        ParamSpec::required("when", ParamKind::Expression, "condition"),
        ParamSpec::optional(
            "direction",
            ParamKind::Text { choices: &["rising", "falling", "both"] },
            "both",
            "which way",
        ),
        ParamSpec::optional("delay", ParamKind::Scalar(None), "0", "after how long").bounded(Bound::NonNegative),
        ParamSpec::optional("set", ParamKind::Map(&ParamKind::Expression), "{}", "assignments"),
    ],
    ..BlockSpec::EMPTY
};

/// Every nested kind, read back into what its output `n` counts: the block checks what
/// the engine gave it against what the test wrote, through `expect`.
#[derive(Clone)]
struct Nested;

const NESTED: BlockSpec = BlockSpec {
    type_name: "nested",
    category: "test",
    summary: "Nested parameters of every kind",
    params: &[
        ParamSpec::optional("names", ParamKind::Names, "[]", "some names"),
        ParamSpec::omittable("from", ParamKind::Selection, "some names, or all"),
        ParamSpec::omittable("matrix", ParamKind::Matrix, "a matrix"),
        ParamSpec::optional("events", ParamKind::Records(&EVENT), "[]", "events"),
        ParamSpec::optional(
            "outputs",
            ParamKind::Map(&ParamKind::Map(&ParamKind::Expression)),
            "{}",
            "per port, per state",
        ),
        ParamSpec::required("expect", ParamKind::Text { choices: &[] }, "what the block must have read"),
    ],
    ..BlockSpec::EMPTY
};

/// What `Nested` read, as one line, to compare with `expect`.
fn describe(ctx: &BuildCtx) -> Result<String, ModelError> {
    let mut parts = Vec::new();
    let names: Vec<&str> = ctx.names("names")?.iter().map(|n| n.value.as_str()).collect();
    parts.push(format!("names {names:?}"));
    match ctx.selection("from")? {
        None => {}
        Some(Selection::All) => parts.push("from all".into()),
        Some(Selection::Names(names)) => {
            parts.push(format!("from {:?}", names.iter().map(|n| n.value.as_str()).collect::<Vec<_>>()))
        }
    }
    if let Some(m) = ctx.optional_table("matrix")? {
        parts.push(format!("matrix {}x{} {:?} {:?}", m.rows, m.cols, m.shape, m.values));
    }
    for event in ctx.records("events")? {
        let set: Vec<String> = event
            .entries("set")?
            .iter()
            .map(|e| Ok(format!("{}={}", e.name, e.expression()?.text)))
            .collect::<Result<_, ModelError>>()?;
        parts.push(format!(
            "event {} {} {} {set:?}",
            event.expression("when")?.text,
            event.text("direction")?,
            event.scalar("delay")?
        ));
    }
    for port in ctx.entries("outputs")? {
        let per_state: Vec<String> = port
            .entries()?
            .iter()
            .map(|e| Ok(format!("{}={}", e.name, e.expression()?.text)))
            .collect::<Result<_, ModelError>>()?;
        parts.push(format!("output {} {per_state:?}", port.name));
    }
    Ok(parts.join("; "))
}

fn build_nested(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let read = describe(ctx)?;
    let expected = ctx.text("expect")?;
    if read != expected {
        return Err(ctx.error("expect", format!("read `{read}`")));
    }
    Ok(Box::new(Nested))
}

impl Block for Nested {
    fn outputs(&self, _ctx: &Ctx, _y: &mut [f64]) {}
}

fn library() -> Library {
    let mut library = Library::new();
    library.register(BlockType { spec: &SOURCE, build: |ctx| Ok(Box::new(Source { value: ctx.scalar("value")? })) });
    library.register(BlockType { spec: &PROBE, build: build_probe });
    library.register(BlockType { spec: &MISDECLARED, build: |_| Ok(Box::new(Misdeclared)) });
    library.register(BlockType { spec: &DROPS_REQUIRED, build: |_| Ok(Box::new(DropsRequired)) });
    library.register(BlockType { spec: &SENTINEL, build: |_| Ok(Box::new(DropsRequired)) });
    library.register(BlockType { spec: &NESTED, build: build_nested });
    library
}

/// Sources `one`, `two` and `three` (values 1, 2, 3), 1 s of rk4 at 0.1 s, logged every
/// 0.5 s, and what `add` adds.
fn model(add: impl FnOnce(&mut ModelBuilder)) -> ModelBuilder {
    let mut model = ModelBuilder::new("contract");
    model.solver(Method::Rk4, Some(0.1)).output_step(0.5);
    for (name, value) in [("one", 1.0), ("two", 2.0), ("three", 3.0)] {
        model.block(name, "source").param("value", value);
    }
    add(&mut model);
    model
}

/// A probe `p` driven by `one` (a) and `three` (b), its other parameters set by `params`.
fn probe<'m>(model: &'m mut ModelBuilder, params: impl FnOnce(BlockBuilder<'m>) -> BlockBuilder<'m>) {
    params(model.block("p", "probe"));
}

fn compile(model: ModelBuilder) -> Result<Simulation, ModelError> {
    Simulation::new(model.build(), &library())
}

fn last_y(model: ModelBuilder) -> f64 {
    let mut sim = compile(model).unwrap_or_else(|e| panic!("{}", e.render()));
    let mut memory = MemorySink::default();
    let result = sim.run(&mut [&mut memory]);
    assert!(result.outcome.is_ok(), "{:?}", result.outcome);
    *memory.series("p.y").unwrap().last().unwrap()
}

/// `p` with `a` and `b` driven, and `opt` driven too if `connect_opt`.
fn probe_model(connect_opt: bool, params: impl FnOnce(BlockBuilder) -> BlockBuilder) -> ModelBuilder {
    model(|m| {
        probe(m, params);
        m.connect("one.out", "p.a").connect("three.out", "p.b");
        if connect_opt {
            m.connect("two.out", "p.opt");
        }
    })
}

#[test]
fn an_optional_input_left_out_keeps_its_slot_reads_zero_and_cannot_be_connected() {
    assert_eq!(last_y(probe_model(false, |p| p)), 1.0 + 300.0, "`b` is read at its declared slot, `opt` reads 0");
    assert_eq!(last_y(probe_model(true, |p| p.param("with_opt", true))), 1.0 + 20.0 + 300.0);

    let err = compile(probe_model(true, |p| p)).err().expect("`opt` is not there to connect");
    assert!(err.message.contains("was built without its optional input `opt`"), "{}", err.message);

    let err = compile(probe_model(false, |p| p.param("with_opt", true)))
        .err()
        .expect("a present optional input must be driven");
    assert!(err.message.contains("input `p.opt` is not connected"), "{}", err.message);
}

#[test]
fn a_declared_zero_crossing_names_its_event_and_watches_its_direction() {
    let mut sim = compile(probe_model(false, |p| p.param("at", 0.25))).unwrap_or_else(|e| panic!("{}", e.render()));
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

    // Run again without recompiling: the same events, at the same time.
    let again = sim.run(&mut []);
    assert_eq!(again.events.len(), result.events.len());
    assert_eq!(
        again.events.iter().map(|e| e.t).collect::<Vec<_>>(),
        result.events.iter().map(|e| e.t).collect::<Vec<_>>()
    );
}

#[test]
fn a_bounded_parameter_is_refused_where_it_is_written_and_an_omitted_one_is_none() {
    let err = compile(probe_model(false, |p| p.param("gain", -2.0))).err().expect("gain must be > 0");
    assert!(err.message.contains("parameter `gain` of block `p` must be > 0, not -2"), "{}", err.message);
    let rendered = err.render();
    assert!(rendered.contains("contract (built in Rust):9:10"), "points at the value in the listing: {rendered}");
    assert!(rendered.contains("gain = -2.0"), "{rendered}");

    assert_eq!(last_y(probe_model(false, |p| p.param("gain", 2.0).param("limit", 500.0))), 500.0);
    assert_eq!(last_y(probe_model(false, |p| p.param("gain", 2.0))), 602.0, "no limit when it is left out");
}

#[test]
fn a_block_that_breaks_its_declaration_is_reported_as_a_library_bug() {
    let err = compile(model(|m| {
        m.block("m", "misdeclared");
    }))
    .err()
    .expect("flange `b` is not declared");
    assert!(err.message.contains("has flanges [\"b\"] but declares [\"a\"] (a library bug)"), "{}", err.message);

    let err = compile(model(|m| {
        m.block("d", "drops_required");
    }))
    .err()
    .expect("`in` is not optional");
    assert!(err.message.contains("leaves out input `in`, which its spec does not declare optional"), "{}", err.message);

    let err = compile(model(|m| {
        m.block("s", "sentinel");
    }))
    .err()
    .expect("the default 0 is outside > 0");
    assert!(
        err.message.contains("the default 0 of `gain` in block type `sentinel` is outside its bound"),
        "{}",
        err.message
    );
}

fn nested(params: impl FnOnce(BlockBuilder) -> BlockBuilder) -> Result<Simulation, ModelError> {
    compile(model(|m| {
        params(m.block("n", "nested"));
    }))
}

#[test]
fn nested_parameters_are_read_into_typed_values() {
    let expect = "names [\"a\", \"b\"]; from all; matrix 2x2 Rows [1.0, 2.0, 3.0, 4.0]; \
                  event x > 1 both 0 [\"v=-v\", \"k=2\"]; event 2.5 rising 0.5 []; \
                  output clutch [\"open=0\", \"closing=elapsed / 0.7\"]";
    nested(|n| {
        n.param("names", vec!["a", "b"])
            .param("from", "*")
            .param("matrix", vec![vec![1.0, 2.0], vec![3.0, 4.0]])
            .param(
                "events",
                vec![
                    Value::table([("when", Value::from("x > 1")), ("set", Value::table([("v", "-v"), ("k", "2")]))]),
                    Value::table([
                        ("when", Value::from(2.5)),
                        ("direction", Value::from("rising")),
                        ("delay", Value::from("0.5 s / 1 s")),
                    ]),
                ],
            )
            .param(
                "outputs",
                Value::table([(
                    "clutch",
                    Value::table([("open", 0i64.into()), ("closing", Value::from("elapsed / 0.7"))]),
                )]),
            )
            .param("expect", expect)
    })
    .unwrap_or_else(|e| panic!("{}", e.render()));

    // Left out: empty lists and maps, no selection or matrix; one name is a list of one;
    // a flat array is one row and a number 1 x 1.
    nested(|n| n.param("expect", "names []")).unwrap_or_else(|e| panic!("{}", e.render()));
    nested(|n| {
        n.param("names", "a")
            .param("from", "s1")
            .param("matrix", vec![1.0, 2.0])
            .param("expect", "names [\"a\"]; from [\"s1\"]; matrix 1x2 Flat [1.0, 2.0]")
    })
    .unwrap_or_else(|e| panic!("{}", e.render()));
    nested(|n| n.param("matrix", 7.0).param("expect", "names []; matrix 1x1 Single [7.0]"))
        .unwrap_or_else(|e| panic!("{}", e.render()));
}

#[test]
fn nested_parameters_are_checked_where_they_are_written() {
    let refused =
        |params: fn(BlockBuilder) -> BlockBuilder| nested(|n| params(n).param("expect", "")).err().expect("refused");
    let err = refused(|n| n.param("events", vec![Value::table([("when", "x"), ("directoin", "rising")])]));
    assert!(err.message.contains("unknown key `directoin` in `events[0]` of block `n`"), "{}", err.message);
    assert_eq!(err.help.as_deref(), Some("did you mean `direction`?"), "{:?}", err.help);

    let err = refused(|n| n.param("events", vec![Value::table([("direction", "rising")])]));
    assert!(err.message.contains("`events[0]` of block `n` needs `when`"), "{}", err.message);

    let err = refused(|n| n.param("events", vec![Value::table([("when", "x"), ("direction", "up")])]));
    assert!(err.message.contains("`direction` in `events[0]` of block `n` cannot be \"up\""), "{}", err.message);

    let err =
        refused(|n| n.param("events", vec![Value::table([("when", Value::from("x")), ("delay", Value::from(-1.0))])]));
    assert!(err.message.contains("`delay` in `events[0]` of block `n` must be >= 0, not -1"), "{}", err.message);

    let err = refused(|n| n.param("events", vec![Value::from(3.0)]));
    assert!(err.message.contains("`events[0]` must be a table { when = ... }, not a number"), "{}", err.message);

    let err = refused(|n| n.param("names", vec!["a", "b", "a"]));
    assert!(err.message.contains("`a` is listed twice in parameter `names` of block `n`"), "{}", err.message);

    let err = refused(|n| n.param("outputs", Value::table([("clutch", Value::table([("open", vec![1.0])]))])));
    assert!(
        err.message.contains("parameter `outputs.clutch.open` of block `n` must be a number or an expression string"),
        "{}",
        err.message
    );

    let err = refused(|n| n.param("matrix", vec![vec![1.0, 2.0], vec![3.0]]));
    assert!(err.message.contains("row 1 of `matrix` has 1 values, row 0 has 2"), "{}", err.message);
}

const SETTINGS_MODEL: &str = "[model]\nname = \"s\"\n[simulation]\nstop_time = \"1 s\"\nsolver = ";

#[test]
fn simulation_settings_are_checked_by_the_same_declarations() {
    // The settings are read from TOML: that reading is what this checks.
    let model = |solver: &str| format!("{SETTINGS_MODEL}{solver}\n");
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
