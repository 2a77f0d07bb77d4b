//! From a flat model to a [`System`]: build each block from the library, resolve every
//! connection to a slot in the flat signal buffer, check that each input is driven exactly
//! once, and sort the blocks once into evaluation order.

mod dot;
mod graph;
mod system;

pub use dot::to_dot;

pub use graph::Edge;
pub use system::{
    BlockInfo, BlockReport, ConstraintRow, LoopFailure, LoopInfo, ModeChange, NetworkLayout, Perturbation, Probe,
    RhsFailure, RowTerm, ShaftLayout, ShaftStates, System, SystemReport, TornInput, WatchedCrossing,
};

use crate::block::{Block, BlockSpec};
use crate::build::BuildCtx;
use crate::error::{suggestion, ModelError, ModelErrorKind};
use crate::library::Library;
use crate::mechanics::network::{BuiltNetwork, FlangeLookup};
use crate::mechanics::{Mechanics, NetworkBuilder};
use crate::model::{Endpoint, FlatBlock, FlatModel};
use crate::ports::{PortRole, Ports};
use crate::sink::SignalInfo;
use crate::source::Span;
use crate::value::{Spanned, Value};

/// Build and wire the blocks of `model`.
pub fn compile(model: &FlatModel, library: &Library) -> Result<System, ModelError> {
    compile_reusing(model, library, None).map(|c| c.system)
}

/// A system compiled again, and whether it kept the earlier compile's plan.
pub struct Recompiled {
    /// The system, its blocks built from the new model.
    pub system: System,
    /// The earlier system's evaluation order, slots, algebraic loops and Jacobian
    /// sparsity were kept: the new model has the same blocks, ports, states and
    /// connections, only other parameter values.
    pub plan_kept: bool,
}

/// Build the blocks of `model` (the model of `previous` with other parameter values, as
/// a sweep's cases are) and wire them. When they have the shape they had in `previous`
/// and the same connections, the plan `previous` was compiled into (the part of
/// compiling that grows faster than the model: sorting, tearing loops, the Jacobian's
/// sparsity) is kept; otherwise the model is compiled from scratch.
pub fn recompile(model: &FlatModel, library: &Library, previous: &System) -> Result<Recompiled, ModelError> {
    compile_reusing(model, library, Some(previous))
}

fn compile_reusing(model: &FlatModel, library: &Library, previous: Option<&System>) -> Result<Recompiled, ModelError> {
    let sources = &model.sources;
    let mut blocks = Vec::with_capacity(model.blocks.len());
    let mut infos = Vec::with_capacity(model.blocks.len());
    let (mut n_states, mut n_signals, mut n_inputs, mut n_zc) = (0, 0, 0, 0);
    let mut network = NetworkBuilder::new();
    for fb in &model.blocks {
        let ty = library.get(&fb.type_name).ok_or_else(|| {
            let help = suggestion(&fb.type_name, library.names())
                .unwrap_or_else(|| "`blocksim blocks` lists the block types".to_string());
            ModelError::at(
                ModelErrorKind::UnknownBlockType,
                sources,
                fb.type_span,
                format!("unknown block type `{}` for block `{}`", fb.type_name, fb.name),
            )
            .with_label("not a block type")
            .with_help(help)
        })?;
        let built = BuildCtx::new(&fb.name, ty.spec, &fb.params, sources, &fb.scope, &fb.base_dir, fb.span)
            .and_then(|ctx| (ty.build)(&ctx));
        let block = built.map_err(|e| with_derivations(e, fb))?;
        let mut ports = block.ports(ty.spec);
        let undeclared_absence = ports.inputs.iter().enumerate().find(|(i, p)| {
            p.role == PortRole::Absent && !ty.spec.inputs.get(*i).is_some_and(|d| d.optional && d.name == p.name)
        });
        if let Some((_, p)) = undeclared_absence {
            return Err(ModelError::at(
                ModelErrorKind::BadValue,
                sources,
                fb.span,
                format!(
                    "block type `{}` leaves out input `{}`, which its spec does not declare optional (a library bug)",
                    fb.type_name, p.name
                ),
            ));
        }
        if let Some(m) = block.mechanics() {
            if let Some(why) = undeclared_mechanics(ty.spec, &m, &ports) {
                return Err(ModelError::at(
                    ModelErrorKind::BadValue,
                    sources,
                    fb.span,
                    format!("block type `{}` {why} (a library bug)", fb.type_name),
                ));
            }
            network.add_element(blocks.len(), &fb.name, m, &mut ports);
        }
        let ns = block.num_states();
        let watched = watched_crossings(ty.spec, block.as_ref());
        let nz = watched.len();
        let info = BlockInfo {
            name: fb.name.clone(),
            type_name: fb.type_name.clone(),
            span: fb.span,
            state_names: block.state_names(),
            states: n_states..n_states + ns,
            outputs: n_signals..n_signals + ports.outputs.len(),
            inputs: n_inputs..n_inputs + ports.inputs.len(),
            zero_crossings: n_zc..n_zc + nz,
            watched,
            has_modes: block.has_modes(),
            sample_time: block.sample_time(),
            wants_major_steps: block.wants_major_steps(),
            reads_time: block.reads_time(),
            dependencies: block.dependencies(),
            output_reads: block.output_reads(&ports),
            state_outputs: block.outputs_are_states(),
            ports,
        };
        n_states += ns;
        n_signals += info.ports.outputs.len();
        n_inputs += info.ports.inputs.len();
        n_zc += nz;
        infos.push(info);
        blocks.push(block);
    }

    // Only the model's blocks can be named in connections, not the network block; the
    // model's blocks are `infos`' first, in order.
    let by_name: std::collections::HashMap<&str, usize> = model
        .blocks
        .iter()
        .enumerate()
        .filter(|(_, b)| b.name != NETWORK_BLOCK)
        .map(|(i, b)| (b.name.as_str(), i))
        .collect();
    for f in &model.flanges {
        let a = flange(&network, &infos, &by_name, &f.a, sources)?;
        let b = flange(&network, &infos, &by_name, &f.b, sources)?;
        network.connect(a, b);
    }
    let mut counts = Counts { states: n_states, signals: n_signals, inputs: n_inputs, zero_crossings: n_zc };
    let AttachedNetwork { summary: mechanics_summary, wires: network_wires, warnings, layout: network_layout } =
        attach_network(network, model, &mut infos, &mut blocks, &mut counts)?;
    let Counts { states: n_states, signals: n_signals, inputs: n_inputs, zero_crossings: n_zc } = counts;

    let find_block = |ep: &Endpoint| -> Result<usize, ModelError> {
        by_name.get(ep.block.as_str()).copied().ok_or_else(|| {
            ModelError::at(ModelErrorKind::BadConnection, sources, ep.span, format!("no block named `{}`", ep.block))
        })
    };

    // Which signal slot drives each input, and where that connection was written.
    let mut input_source: Vec<Option<(usize, Span)>> = vec![None; n_inputs];
    let mut edges = Vec::new();
    let mut wires = network_wires;
    for &((from_b, from_p), (to_b, to_p), span) in &wires {
        input_source[infos[to_b].inputs.start + to_p] = Some((infos[from_b].outputs.start + from_p, span));
    }
    for c in &model.signals {
        let from_b = find_block(&c.from)?;
        let from_p = port_index(&infos[from_b], &c.from, false, sources)?;
        let to_b = find_block(&c.to)?;
        let to_p = port_index(&infos[to_b], &c.to, true, sources)?;
        let input = infos[to_b].inputs.start + to_p;
        if let Some((_, first)) = input_source[input] {
            return Err(ModelError::at(
                ModelErrorKind::BadConnection,
                sources,
                c.to.span,
                format!("input `{}.{}` is already driven (at {})", c.to.block, c.to.port, sources.location(first)),
            )
            .with_help("an input has exactly one source; use a `sum` block to add signals"));
        }
        input_source[input] = Some((infos[from_b].outputs.start + from_p, c.to.span));
        wires.push(((from_b, from_p), (to_b, to_p), c.to.span));
    }
    infer_units(&blocks, &mut infos, &input_source);
    let block_connections: Vec<(usize, usize)> =
        wires.iter().map(|&((from_b, _), (to_b, _), _)| (from_b, to_b)).collect();
    let wiring: Vec<system::Wiring> = wires.iter().map(|&(from, to, _)| system::Wiring { from, to }).collect();
    if let Some(previous) = previous.filter(|p| p.has_shape(&infos, &wiring)) {
        let logged = logged_signals(model, &infos)?;
        let mut system = previous.with_blocks(blocks, infos, logged);
        system.mechanics_summary = mechanics_summary;
        system.network_layout = network_layout;
        system.warnings.extend(warnings);
        return Ok(Recompiled { system, plan_kept: true });
    }
    for ((from_b, from_p), (to_b, to_p), _) in wires {
        let to_port = &infos[to_b].ports.inputs[to_p];
        if to_port.feedthrough {
            edges.push(Edge {
                from_block: from_b,
                from_port: from_p,
                to_block: to_b,
                to_port: to_p,
                from_stage: infos[from_b].ports.outputs[from_p].stage,
                to_stage: to_port.stage,
            });
        }
    }
    // Optional inputs an instance was built without read a slot that stays 0.
    let zero_slot = n_signals;
    let mut n_signals = n_signals;
    let mut input_slots: Vec<usize> = Vec::with_capacity(n_inputs);
    for (info, input) in infos.iter().flat_map(|b| b.inputs.clone().map(move |i| (b, i))) {
        match input_source[input] {
            Some((slot, _)) => input_slots.push(slot),
            None if info.ports.inputs[input - info.inputs.start].role == PortRole::Absent => {
                n_signals = zero_slot + 1;
                input_slots.push(zero_slot);
            }
            None => {
                let port = &info.ports.inputs[input - info.inputs.start].name;
                return Err(ModelError::at(
                    ModelErrorKind::UnconnectedInput,
                    sources,
                    info.span,
                    format!("input `{}.{port}` is not connected", info.name),
                )
                .with_label(format!("block `{}`", info.name))
                .with_help(format!(
                    "add a connection such as \"source.out -> {}.{port}\" to [connections]",
                    info.name
                )));
            }
        }
    }

    let stages: Vec<u8> = infos
        .iter()
        .map(|b| b.ports.inputs.iter().chain(&b.ports.outputs).map(|p| p.stage).max().unwrap_or(0) + 1)
        .collect();
    let plan = graph::evaluation_plan(&stages, &edges, &|b| infos[b].reads_of_outputs());
    // Each torn connection gets a signal slot of its own that holds Newton's guess; the
    // torn input reads the guess instead of its source.
    let mut loops = Vec::new();
    let mut n_guess = 0;
    for lp in &plan.loops {
        let mut torn = Vec::new();
        for e in &lp.torn {
            let input = infos[e.to_block].inputs.start + e.to_port;
            let guess_slot = n_signals + n_guess;
            n_guess += 1;
            torn.push(system::TornInput { source_slot: input_slots[input], guess_slot });
            input_slots[input] = guess_slot;
        }
        let blocks: Vec<String> = plan.order[lp.range.clone()].iter().map(|&b| infos[b].name.clone()).collect();
        loops.push(system::LoopInfo {
            range: lp.range.clone(),
            torn,
            description: loop_description(&infos, &lp.torn, &blocks),
        });
    }
    let (order, stages) = (plan.order, plan.stages);

    let logged = logged_signals(model, &infos)?;
    let n_signals = n_signals + n_guess;
    let mut system = System::new(blocks, infos, order, stages, loops, input_slots, n_states, n_signals, n_zc, logged);
    system.mechanics_summary = mechanics_summary;
    system.network_layout = network_layout;
    system.warnings.extend(warnings);
    system.order_mode_checks(&graph::data_flow_order(&block_connections, &system.plan.order));
    system.wiring = wiring;
    Ok(Recompiled { system, plan_kept: false })
}

/// Gives outputs whose blocks do not declare their units the units that follow along the
/// connections ([`Block::infer_units`]): sweeps over the blocks until a sweep learns
/// nothing. Each sweep only adds units, so there are at most as many as outputs.
fn infer_units(blocks: &[Box<dyn Block>], infos: &mut [BlockInfo], input_source: &[Option<(usize, Span)>]) {
    // The block and output of every signal slot.
    let owner: Vec<(usize, usize)> =
        infos.iter().enumerate().flat_map(|(b, info)| (0..info.outputs.len()).map(move |k| (b, k))).collect();
    let mut inputs = Vec::new();
    let mut outputs = Vec::new();
    loop {
        let mut learned = false;
        for (b, block) in blocks.iter().enumerate() {
            let info = &infos[b];
            inputs.clear();
            inputs.extend(info.inputs.clone().map(|i| {
                input_source[i]
                    .and_then(|(slot, _)| owner.get(slot))
                    .and_then(|&(from, k)| infos[from].ports.outputs[k].unit())
            }));
            outputs.clear();
            outputs.extend(info.ports.outputs.iter().map(|p| p.unit()));
            block.infer_units(&inputs, &mut outputs);
            for (port, unit) in infos[b].ports.outputs.iter_mut().zip(&outputs) {
                if port.dim.is_none() && unit.is_some() {
                    *port = port.clone().with_unit(*unit);
                    learned = true;
                }
            }
        }
        if !learned {
            return;
        }
    }
}

/// `err`, rejecting a parameter of block `fb`, with how each `--set` that reached the
/// parameter's value did: the value is then not the one the model file shows. The
/// parameter is the one whose value holds the place the error points at; an error
/// about the block as a whole (or a place in no parameter) may concern any of them.
fn with_derivations(err: ModelError, fb: &FlatBlock) -> ModelError {
    if fb.derivations.is_empty() {
        return err;
    }
    let holds = |v: &Spanned<Value>| {
        err.place().is_some_and(|p| p.file == v.span.file && v.span.start <= p.start && p.end <= v.span.end)
    };
    let written: Vec<&Spanned<Value>> = fb.params.iter().map(|(_, _, v)| v).collect();
    let pointed: Vec<&Spanned<Value>> = written.iter().copied().filter(|v| holds(v)).collect();
    let concerned = if pointed.is_empty() { written } else { pointed };
    let names: Vec<String> = concerned.into_iter().flat_map(crate::model::used_names).collect();
    let notes = crate::model::derivation_notes(names.iter().map(String::as_str), &fb.scope, &fb.derivations);
    notes.into_iter().fold(err, ModelError::with_note)
}

/// Running totals of the system's states, signals, inputs and zero-crossing functions.
struct Counts {
    states: usize,
    signals: usize,
    inputs: usize,
    zero_crossings: usize,
}

/// A connection to make: (block, output) -> (block, input), and where it was written.
type Wire = ((usize, usize), (usize, usize), Span);

/// What [`attach_network`] adds to the system besides the network block.
#[derive(Default)]
struct AttachedNetwork {
    /// Shafts, couplings and degrees of freedom, for `blocksim check`.
    summary: Option<String>,
    /// The connections between the network and the mechanical blocks.
    wires: Vec<Wire>,
    /// Declared initial speeds the start-up projection changed.
    warnings: Vec<crate::Warning>,
    /// Shafts and coupling rows, for linear analysis.
    layout: Option<NetworkLayout>,
}

/// Add the rotational network block for the model's mechanical blocks, if it has any.
fn attach_network(
    network: NetworkBuilder,
    model: &FlatModel,
    infos: &mut Vec<BlockInfo>,
    blocks: &mut Vec<Box<dyn Block>>,
    counts: &mut Counts,
) -> Result<AttachedNetwork, ModelError> {
    if network.is_empty() {
        return Ok(AttachedNetwork::default());
    }
    let sources = &model.sources;
    if let Some(fb) = model.blocks.iter().find(|b| b.name == NETWORK_BLOCK) {
        return Err(ModelError::at(
            ModelErrorKind::BadConnection,
            sources,
            fb.span,
            format!("`{NETWORK_BLOCK}` is the name of the engine's rotational network"),
        )
        .with_help("rename this block"));
    }
    let span = model.flanges.first().map_or(infos[0].span, |f| f.a.span);
    let BuiltNetwork { network: net, wires, warnings } = network.build().map_err(|why| {
        // Point at the first block the error names, else at the first flange connection.
        let at = why.blocks().first().and_then(|b| infos.iter().find(|i| i.name == *b)).map(|i| i.span);
        let label = if at.is_some() { "this block" } else { "in the rotational network of these flanges" };
        let help = why.help();
        ModelError::at(ModelErrorKind::BadConnection, sources, at.unwrap_or(span), why.to_string())
            .with_label(label)
            .with_help_opt(help.map(str::to_string))
    })?;
    let ports = net.network_ports();
    let ns = net.num_states();
    let info = BlockInfo {
        name: NETWORK_BLOCK.to_string(),
        type_name: NETWORK_BLOCK.to_string(),
        span,
        state_names: net.state_names(),
        states: counts.states..counts.states + ns,
        outputs: counts.signals..counts.signals + ports.outputs.len(),
        inputs: counts.inputs..counts.inputs + ports.inputs.len(),
        zero_crossings: counts.zero_crossings..counts.zero_crossings,
        watched: Vec::new(),
        has_modes: net.has_modes(),
        sample_time: None,
        wants_major_steps: false,
        reads_time: net.reads_time(),
        dependencies: net.dependencies(),
        output_reads: None,
        state_outputs: None,
        ports,
    };
    counts.states += ns;
    counts.signals += info.ports.outputs.len();
    counts.inputs += info.ports.inputs.len();
    infos.push(info);
    let summary = net.summary();
    let layout = net.layout();
    blocks.push(Box::new(net));
    let net_index = blocks.len() - 1;
    let wires = wires
        .into_iter()
        .map(|w| ((w.from.0.unwrap_or(net_index), w.from.1), (w.to.0.unwrap_or(net_index), w.to.1), span))
        .collect();
    Ok(AttachedNetwork { summary: Some(summary), wires, warnings, layout: Some(layout) })
}

/// Name of the block the engine adds for the rotational network.
pub const NETWORK_BLOCK: &str = "rotational_network";

/// The global flange index of a `block.flange` endpoint of a `--` connection.
fn flange(
    network: &NetworkBuilder,
    infos: &[BlockInfo],
    by_name: &std::collections::HashMap<&str, usize>,
    ep: &Endpoint,
    sources: &crate::source::SourceMap,
) -> Result<usize, ModelError> {
    let b = by_name.get(ep.block.as_str()).copied().ok_or_else(|| {
        let help = suggestion(&ep.block, infos.iter().map(|b| b.name.as_str()));
        ModelError::at(ModelErrorKind::BadConnection, sources, ep.span, format!("no block named `{}`", ep.block))
            .with_help_opt(help)
    })?;
    network.flange_index(b, &ep.port).map_err(|why| {
        let info = &infos[b];
        match why {
            FlangeLookup::NotMechanical => ModelError::at(
                ModelErrorKind::BadConnection,
                sources,
                ep.span,
                format!("block `{}` ({}) has no flanges", info.name, info.type_name),
            )
            .with_help("`--` links the flanges of mechanical blocks; signals are connected with `->`"),
            FlangeLookup::NoSuchFlange { known } => ModelError::at(
                ModelErrorKind::BadConnection,
                sources,
                ep.span,
                format!("block `{}` ({}) has no flange `{}`", info.name, info.type_name, ep.port),
            )
            .with_help(
                suggestion(&ep.port, known.iter().map(String::as_str))
                    .unwrap_or_else(|| format!("its flanges: {}", known.join(", "))),
            ),
        }
    })
}

fn port_index(
    info: &BlockInfo,
    ep: &Endpoint,
    input: bool,
    sources: &crate::source::SourceMap,
) -> Result<usize, ModelError> {
    let ports = if input { &info.ports.inputs } else { &info.ports.outputs };
    if let Some(absent) = ports.iter().find(|p| p.name == ep.port && p.role == PortRole::Absent) {
        return Err(ModelError::at(
            ModelErrorKind::BadConnection,
            sources,
            ep.span,
            format!(
                "block `{}` ({}) was built without its optional input `{}`",
                info.name, info.type_name, absent.name
            ),
        )
        .with_help(format!("`blocksim blocks {}` says which parameter gives it the input", info.type_name)));
    }
    ports.iter().position(|p| p.name == ep.port && p.is_connectable()).ok_or_else(|| {
        let (what, other) = if input { ("input", &info.ports.outputs) } else { ("output", &info.ports.inputs) };
        // The engine's own wiring to the rotational network is no port a model can name.
        let names: Vec<&str> = ports.iter().filter(|p| p.is_connectable()).map(|p| p.name.as_str()).collect();
        let mut help = suggestion(&ep.port, names.iter().copied());
        let flange_speed = format!("@{}.w", ep.port);
        if info.ports.inputs.iter().any(|p| p.is_internal() && p.name == flange_speed) {
            help = Some(format!(
                "`{}` is a flange of `{}`, not a signal: join it to another flange with `--` \
                 (`{}.{} -- other.flange`); a `speed_sensor` on it gives its speed, a `torque_source` drives it",
                ep.port, info.name, info.name, ep.port
            ));
        } else if other.iter().any(|p| p.name == ep.port) {
            help = Some(format!(
                "`{}` is an {} of `{}`, not an {what}",
                ep.port,
                if input { "output" } else { "input" },
                info.name
            ));
        } else if names.is_empty() {
            help = Some(format!("block `{}` ({}) has no {what}s", info.name, info.type_name));
        }
        ModelError::at(
            ModelErrorKind::BadConnection,
            sources,
            ep.span,
            format!("block `{}` ({}) has no {what} `{}`", info.name, info.type_name, ep.port),
        )
        .with_help_opt(help)
    })
}

/// Why a mechanical block's flanges, couplings or own ports are not the ones its spec
/// declares (the handles a block uses locate its network ports from the spec), if so.
fn undeclared_mechanics(spec: &BlockSpec, mechanics: &Mechanics, ports: &Ports) -> Option<String> {
    let flanges: Vec<&str> = mechanics.flanges.iter().map(|f| f.name.as_str()).collect();
    let declared_flanges: Vec<&str> = spec.flanges.iter().map(|f| f.name).collect();
    let couplings: Vec<&str> = mechanics.couplings.iter().map(|c| c.name.as_str()).collect();
    let declared_couplings: Vec<&str> = spec.couplings.iter().map(|c| c.name).collect();
    if flanges != declared_flanges {
        Some(format!("has flanges {flanges:?} but declares {declared_flanges:?}"))
    } else if couplings != declared_couplings {
        Some(format!("has couplings {couplings:?} but declares {declared_couplings:?}"))
    } else if ports.inputs.len() != spec.inputs.len() || ports.outputs.len() != spec.outputs.len() {
        Some(format!(
            "has {} inputs and {} outputs of its own but declares {} and {}",
            ports.inputs.len(),
            ports.outputs.len(),
            spec.inputs.len(),
            spec.outputs.len()
        ))
    } else {
        None
    }
}

/// The zero-crossing functions of a block: as its spec declares them, or, for a block
/// whose number of them depends on its parameters, as the block answers.
fn watched_crossings(spec: &BlockSpec, block: &dyn Block) -> Vec<WatchedCrossing> {
    if !spec.zero_crossings.is_empty() {
        return spec
            .zero_crossings
            .iter()
            .map(|z| WatchedCrossing { name: z.name.to_string(), direction: z.direction })
            .collect();
    }
    (0..block.num_zero_crossings())
        .map(|i| WatchedCrossing {
            name: block.zero_crossing_name(i).unwrap_or_else(|| format!("z{i}")),
            direction: block.zero_crossing_direction(i),
        })
        .collect()
}

/// "algebraic loop of a, b, c, solved by Newton on the torn connection b.out -> a.in"
fn loop_description(infos: &[BlockInfo], torn: &[Edge], blocks: &[String]) -> String {
    let edges: Vec<String> = torn
        .iter()
        .map(|e| {
            let (from, to) = (&infos[e.from_block], &infos[e.to_block]);
            format!(
                "{}.{} -> {}.{}",
                from.name, from.ports.outputs[e.from_port].name, to.name, to.ports.inputs[e.to_port].name
            )
        })
        .collect();
    format!("algebraic loop of {}, solved by Newton on the torn connection(s) {}", blocks.join(", "), edges.join(", "))
}

fn logged_signals(model: &FlatModel, infos: &[BlockInfo]) -> Result<Vec<(SignalInfo, usize)>, ModelError> {
    let all: Vec<(SignalInfo, usize)> =
        infos
            .iter()
            .flat_map(|b| {
                b.ports.outputs.iter().enumerate().filter(|(_, p)| p.is_connectable()).map(move |(i, p)| {
                    (SignalInfo::in_unit(b.name.clone(), p.name.clone(), p.unit()), b.outputs.start + i)
                })
            })
            .collect();
    let unknown = |name: &Spanned<String>, list: &[(SignalInfo, usize)], what: String| {
        let names: Vec<String> = list.iter().map(|(s, _)| s.name()).collect();
        ModelError::at(ModelErrorKind::BadConnection, &model.sources, name.span, what)
            .with_help_opt(suggestion(&name.value, names.iter().map(String::as_str)))
    };
    let Some(output) = model.simulation.as_ref().map(|s| &s.output) else {
        return Ok(all);
    };
    let mut logged = match &output.signals {
        None => all.clone(),
        Some(chosen) => {
            let mut out = Vec::new();
            for name in chosen {
                match all.iter().find(|(s, _)| s.name() == name.value) {
                    Some(found) => out.push(found.clone()),
                    None => return Err(unknown(name, &all, format!("no block output `{}` to log", name.value))),
                }
            }
            out
        }
    };
    for (group, members) in &output.groups {
        for m in members {
            match logged.iter().position(|(s, _)| s.name() == m.value) {
                Some(k) => logged[k].0.group = Some(group.clone()),
                None => {
                    let what = format!("group `{group}` names `{}`, which is not a logged signal", m.value);
                    return Err(unknown(m, &logged, what));
                }
            }
        }
    }
    Ok(logged)
}
