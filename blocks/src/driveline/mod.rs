//! Driveline blocks: mechanical blocks with flanges, joined into one rotational network
//! by `a.flange -- b.flange` connections (see `blocksim_engine::mechanics`). Each block
//! declares the inertia it puts on its flanges and the rigid couplings it may engage;
//! compliant and slipping elements apply torques. Angles in rad, speeds in rad/s,
//! torques in N m.

use blocksim_engine::mechanics::FlangeDecl;
use blocksim_engine::ports::Flange;
use blocksim_engine::{BlockType, Bound, BuildCtx, Dim, ModelError, ParamKind, ParamSpec};

pub mod detent;
pub mod differential;
pub mod dry_clutch;
pub mod dynamometer;
pub mod engine;
pub mod fixed;
pub mod gear;
pub mod inertia;
mod lossy_mesh;
pub mod one_way_clutch;
pub mod planetary;
pub mod ravigneaux;
pub mod shaft;
pub mod speed_sensor;
pub mod speed_source;
pub mod synchroniser;
pub mod torque_converter;
pub mod torque_sensor;
pub mod torque_source;
pub mod vehicle;

/// The driveline block types, in reference order.
pub const TYPES: &[BlockType] = &[
    inertia::TYPE,
    fixed::TYPE,
    shaft::TYPE,
    torque_source::TYPE,
    speed_source::TYPE,
    speed_sensor::TYPE,
    torque_sensor::TYPE,
    dry_clutch::TYPE,
    dry_clutch::BRAKE_TYPE,
    dry_clutch::BAND_TYPE,
    dry_clutch::WET_TYPE,
    one_way_clutch::TYPE,
    gear::TYPE,
    gear::FINAL_DRIVE_TYPE,
    planetary::TYPE,
    planetary::DOUBLE_PINION_TYPE,
    ravigneaux::TYPE,
    torque_converter::TYPE,
    differential::TYPE,
    detent::TYPE,
    synchroniser::TYPE,
    engine::TYPE,
    vehicle::TYPE,
    dynamometer::TYPE,
];

/// An inertia a block puts on one of its flanges (a gear set's member, a converter's
/// impeller), 0 kg m^2 unless given; read it with [`flange_with_inertia`].
pub(crate) const fn member_inertia(name: &'static str, doc: &'static str) -> ParamSpec {
    ParamSpec::optional(name, ParamKind::Scalar(Some(Dim::INERTIA)), "0 kg*m^2", doc).bounded(Bound::NonNegative)
}

/// Flange `flange` carrying the inertia of parameter `inertia` (a [`member_inertia`]).
pub(crate) fn flange_with_inertia(ctx: &BuildCtx, flange: Flange, inertia: &str) -> Result<FlangeDecl, ModelError> {
    Ok(FlangeDecl { inertia_kg_m2: ctx.scalar(inertia)?, ..FlangeDecl::new(flange) })
}

/// Piecewise-linear interpolation in a table with increasing `xs`, held constant
/// outside it.
pub(crate) fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    match xs.iter().position(|&v| v > x) {
        Some(0) => ys[0],
        Some(i) => ys[i - 1] + (ys[i] - ys[i - 1]) * (x - xs[i - 1]) / (xs[i] - xs[i - 1]),
        None => ys[ys.len() - 1],
    }
}

#[cfg(test)]
pub(crate) mod testing {
    //! Running small driveline models from TOML text in unit tests, and checking what a
    //! block declares of itself.
    use blocksim_engine::{Block, BlockSpec, Ctx, MemorySink, Ports, Sink};

    /// The ports the compiler gives `block`: its own, then those of its flanges and
    /// couplings.
    pub fn full_ports(block: &dyn Block, spec: &BlockSpec) -> Ports {
        let mut ports = block.ports(spec);
        if let Some(mechanics) = block.mechanics() {
            ports.append_network(&mechanics);
        }
        ports
    }

    /// Checks `block`'s [`Block::output_reads`] at states `x` and inputs `u` in its
    /// current mode: every output keeps its value, bit for bit, when an input its list
    /// leaves out changes (each input in turn, to a different value of either sign).
    pub fn assert_output_reads_hold(block: &dyn Block, spec: &BlockSpec, x: &[f64], u: &[f64]) {
        let ports = full_ports(block, spec);
        let reads = block.output_reads(&ports).expect("the block declares what its outputs read");
        assert_eq!(reads.len(), ports.outputs.len());
        let outputs = |u: &[f64]| {
            let mut y = vec![0.0; ports.outputs.len()];
            block.outputs(&Ctx { t: 0.0, x, u }, &mut y);
            y
        };
        let base = outputs(u);
        for (i, input) in ports.inputs.iter().enumerate() {
            for changed in [1.5 * u[i] + 7.25, -3.0 * u[i] - 11.5] {
                let mut moved = u.to_vec();
                moved[i] = changed;
                let y = outputs(&moved);
                for (o, output) in ports.outputs.iter().enumerate().filter(|(o, _)| !reads[*o].contains(&i)) {
                    assert_eq!(
                        y[o].to_bits(),
                        base[o].to_bits(),
                        "output `{}` changes with input `{}`, which it does not declare ({} -> {})",
                        output.name,
                        input.name,
                        base[o],
                        y[o]
                    );
                }
            }
        }
    }

    /// Checks `block`'s [`Block::mode_dependencies`] at states `x` and inputs `u` in its
    /// current mode: every output and every derivative keeps its value, bit for bit, when
    /// an input or a state its list leaves out changes (each in turn, to a different value
    /// of either sign).
    pub fn assert_mode_dependencies_hold(block: &dyn Block, spec: &BlockSpec, x: &[f64], u: &[f64]) {
        let ports = full_ports(block, spec);
        let deps = block.mode_dependencies(&ports).expect("the block declares its mode's dependencies");
        assert!(deps.fit(x.len(), ports.inputs.len(), ports.outputs.len()), "dependencies that fit the ports");
        let evaluate = |x: &[f64], u: &[f64]| {
            let (mut y, mut dx) = (vec![0.0; ports.outputs.len()], vec![0.0; x.len()]);
            block.outputs(&Ctx { t: 0.0, x, u }, &mut y);
            block.derivatives(&Ctx { t: 0.0, x, u }, &mut dx);
            (y, dx)
        };
        let (y0, dx0) = evaluate(x, u);
        let moved = |v: f64| [1.5 * v + 7.25, -3.0 * v - 11.5];
        let unchanged = |what: &str, (y, dx): (Vec<f64>, Vec<f64>), reads: &dyn Fn(&blocksim_engine::Reads) -> bool| {
            for (o, output) in ports.outputs.iter().enumerate().filter(|(o, _)| !reads(&deps.reads[deps.outputs[*o]])) {
                assert_eq!(
                    y[o].to_bits(),
                    y0[o].to_bits(),
                    "output `{}` changes with {what} ({} -> {})",
                    output.name,
                    y0[o],
                    y[o]
                );
            }
            for k in (0..x.len()).filter(|&k| !reads(&deps.reads[deps.derivatives[k]])) {
                assert_eq!(
                    dx[k].to_bits(),
                    dx0[k].to_bits(),
                    "derivative {k} changes with {what} ({} -> {})",
                    dx0[k],
                    dx[k]
                );
            }
        };
        for (i, input) in ports.inputs.iter().enumerate() {
            for changed in moved(u[i]) {
                let mut u_moved = u.to_vec();
                u_moved[i] = changed;
                unchanged(&format!("input `{}`", input.name), evaluate(x, &u_moved), &|r| r.inputs.contains(&i));
            }
        }
        for k in 0..x.len() {
            for changed in moved(x[k]) {
                let mut x_moved = x.to_vec();
                x_moved[k] = changed;
                unchanged(&format!("state {k}"), evaluate(&x_moved, u), &|r| r.states.contains(&k));
            }
        }
    }

    /// Run `toml` (a whole model) and return the memory sink and the event log.
    pub fn run(toml: &str) -> (MemorySink, Vec<blocksim_engine::EventRecord>) {
        let lib = crate::library();
        let mut sim = blocksim_engine::Simulation::from_text(toml, "test.toml", &[], &lib)
            .unwrap_or_else(|e| panic!("{}", e.render()));
        let mut mem = MemorySink::default();
        let result = sim.run(&mut [&mut mem as &mut dyn Sink]);
        result.outcome.as_ref().unwrap_or_else(|e| panic!("{e}"));
        (mem, result.events)
    }

    /// Flywheels `engine` (0.2 kg m^2 at 200 rad/s) and `load` (1.5 kg m^2 at 50 rad/s)
    /// on the flanges `flange_a` and `flange_b` of the block `clutch` (`clutch` holds the
    /// lines of its table, its type first), with the `[simulation]` lines `simulation`, the
    /// further blocks `extra` and the connections `connections` (TOML strings, comma
    /// separated). Slip 150 rad/s at the start; equal speeds after it locks,
    /// (0.2 * 200 + 1.5 * 50) / 1.7 rad/s by momentum.
    pub fn two_flywheels(
        simulation: &str,
        clutch: &str,
        extra: &str,
        connections: &str,
    ) -> (MemorySink, Vec<blocksim_engine::EventRecord>) {
        run(&format!(
            "[simulation]\n{simulation}\n\
             [blocks.engine]\ntype = \"inertia\"\nJ = \"0.2 kg*m^2\"\nw0 = \"200 rad/s\"\n\
             [blocks.load]\ntype = \"inertia\"\nJ = \"1.5 kg*m^2\"\nw0 = \"50 rad/s\"\n\
             [blocks.clutch]\n{clutch}\n{extra}\n\
             [connections]\n\
             c = [\"engine.flange -- clutch.flange_a\", \"clutch.flange_b -- load.flange\", {connections}]\n"
        ))
    }
}
