//! `planetary` and `planetary_double_pinion`: planetary gear sets (sun, ring, planet
//! carrier), their kinematics one exact constraint of the rotational network.

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, Mechanics};

use super::{flange_with_inertia, member_inertia};
use blocksim_engine::ports::{Coupling, CouplingSpec, Flange, FlangeSpec, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec};

const PARAMS: &[ParamSpec] = &[
    ParamSpec::required("z_sun", ParamKind::Integer, "teeth on the sun gear").bounded(Bound::AtLeast(1.0)),
    ParamSpec::required("z_ring", ParamKind::Integer, "teeth on the ring gear (more than the sun)")
        .bounded(Bound::AtLeast(1.0)),
    member_inertia("J_sun", "inertia of the sun gear"),
    member_inertia("J_ring", "inertia of the ring gear"),
    member_inertia("J_carrier", "inertia of the carrier with the planets on their orbit"),
];

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "planetary",
    category: "driveline",
    summary: "Simple planetary gear set: sun, ring and carrier joined by Willis's equation",
    description: "Willis's equation w_s + k w_r - (1 + k) w_c = 0 with the stationary ratio \
        k = z_ring / z_sun (the ring turns -1/k times the sun with the carrier held): one rigid \
        coupling of the network over three flanges, not a mesh spring. Its constraint torque \
        lambda is the torque the set takes from the sun; it takes k lambda from the ring and \
        -(1 + k) lambda from the carrier (gives it (1 + k) lambda): the torques it takes add up to \
        zero, and the ideal set neither stores nor dissipates power (lambda times the left side of \
        Willis's equation, which is zero). Any member held (`fixed` or a `brake` on its flange) or \
        two joined (a clutch between them, locking the set) gives the familiar ratios: carrier \
        out, ring held: w_s / w_c = 1 + k; ring out, carrier held: w_s / w_r = -k; ring out, sun \
        held: w_c / w_r = k / (1 + k). The inertias of sun, ring and carrier (planets' mass on \
        their orbit included) may be given here or as `inertia` blocks on the flanges. Not \
        modelled yet: the planets' own spin inertia and mesh losses.",
    params: PARAMS,
    outputs: &[
        PortDecl::output("sun_torque", "torque the set takes from the sun, lambda").dim(Dim::TORQUE).stage(1),
        PortDecl::output("ring_torque", "torque the set takes from the ring").dim(Dim::TORQUE).stage(1),
        PortDecl::output("carrier_torque", "torque the set takes from the carrier").dim(Dim::TORQUE).stage(1),
    ],
    flanges: &[
        FlangeSpec { name: "sun", doc: "sun gear shaft" },
        FlangeSpec { name: "ring", doc: "ring gear" },
        FlangeSpec { name: "carrier", doc: "planet carrier" },
    ],
    couplings: &[CouplingSpec { name: "willis", doc: "w_s + k w_r - (1 + k) w_c = 0, always" }],
    ..BlockSpec::EMPTY
};

/// The same members and ports, with two meshing planets per branch between sun and ring.
pub const DOUBLE_PINION_SPEC: BlockSpec = BlockSpec {
    type_name: "planetary_double_pinion",
    summary: "Double-pinion planetary set: sun and ring turn the same way with the carrier held",
    description: "The sun meshes an inner planet, which meshes an outer planet, which meshes the \
        ring: with the carrier held the ring turns +1/k times the sun (k = z_ring / z_sun), so \
        Willis's equation is w_s - k w_r + (k - 1) w_c = 0, one rigid coupling of the network. Its \
        constraint torque lambda is the torque the set takes from the sun; it takes -k lambda from \
        the ring and (k - 1) lambda from the carrier (the torques add up to zero; no power is \
        stored or lost). Familiar ratios: ring out, carrier held: w_s / w_r = k; carrier out, \
        ring held: w_s / w_c = 1 - k; ring out, sun held: w_c / w_r = k / (k - 1). Inertias and \
        what is not modelled as for `planetary`.",
    couplings: &[CouplingSpec { name: "willis", doc: "w_s - k w_r + (k - 1) w_c = 0, always" }],
    ..SPEC
};

// Both specs declare the same flanges, outputs and coupling in the same order, so these
// handles serve both.
const SUN: Flange = Flange::named(&SPEC, "sun");
const RING: Flange = Flange::named(&SPEC, "ring");
const CARRIER: Flange = Flange::named(&SPEC, "carrier");
const WILLIS: Coupling = Coupling::named(&SPEC, "willis");
const TORQUES: [Output; 3] =
    [Output::named(&SPEC, "sun_torque"), Output::named(&SPEC, "ring_torque"), Output::named(&SPEC, "carrier_torque")];

pub const TYPE: BlockType = BlockType { spec: &SPEC, build: |ctx| build(ctx, Pinions::Single) };
pub const DOUBLE_PINION_TYPE: BlockType =
    BlockType { spec: &DOUBLE_PINION_SPEC, build: |ctx| build(ctx, Pinions::Double) };

/// Planets between sun and ring on each branch.
#[derive(Debug, Clone, Copy)]
enum Pinions {
    Single,
    Double,
}

impl Pinions {
    /// Willis's row over sun, ring and carrier for the stationary ratio `k`.
    fn row(self, k: f64) -> [f64; 3] {
        match self {
            Pinions::Single => [1.0, k, -(1.0 + k)],
            Pinions::Double => [1.0, -k, k - 1.0],
        }
    }
}

#[derive(Clone)]
struct Planetary {
    mechanics: Mechanics,
    /// Willis's coefficients for sun, ring and carrier: the torque the set takes from
    /// each is its coefficient times lambda.
    row: [f64; 3],
}

fn build(ctx: &BuildCtx, pinions: Pinions) -> Result<Box<dyn Block>, ModelError> {
    let (z_sun, z_ring) = (ctx.integer("z_sun")?, ctx.integer("z_ring")?);
    if z_ring <= z_sun {
        return Err(ctx
            .error("z_ring", format!("the ring must have more teeth than the sun ({z_ring} <= {z_sun})"))
            .with_help("the planets sit between sun and ring: z_ring = z_sun + 2 z_planet for a simple set"));
    }
    let row = pinions.row(z_ring as f64 / z_sun as f64);
    let mechanics = Mechanics {
        flanges: vec![
            flange_with_inertia(ctx, SUN, "J_sun")?,
            flange_with_inertia(ctx, RING, "J_ring")?,
            flange_with_inertia(ctx, CARRIER, "J_carrier")?,
        ],
        couplings: vec![CouplingDecl::over_flanges(WILLIS, CouplingKind::Velocity, &row)],
        same_shaft: Vec::new(),
    };
    Ok(Box::new(Planetary { mechanics, row }))
}

impl Block for Planetary {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let lambda = ctx.u[WILLIS.torque()];
        for (output, coefficient) in TORQUES.into_iter().zip(self.row) {
            y[output] = coefficient * lambda;
        }
        for member in [SUN, RING, CARRIER] {
            y[member.torque()] = 0.0;
        }
        WILLIS.set_state(y, CouplingState::ENGAGED);
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::run;

    /// 1 s of a 7 N m torque on the sun of a 30/90 set (k = 3) of type `set_type`, its
    /// other members as `members` says (TOML blocks and connections appended).
    fn drive_sun(set_type: &str, members: &str, connections: &str) -> blocksim_engine::MemorySink {
        let (mem, _) = run(&format!(
            r#"
            [simulation]
            stop_time = "1 s"
            solver = {{ method = "dopri5", rtol = 1e-10, atol = 1e-10 }}
            output = {{ step = "0.5 s" }}
            [blocks.set]
            type = "{set_type}"
            z_sun = 30
            z_ring = 90
            J_sun = "0.01 kg*m^2"
            [blocks.drive]
            type = "torque_source"
            [blocks.torque]
            type = "constant"
            value = "7 N*m"
            {members}
            [connections]
            c = ["torque.out -> drive.tau", "drive.flange -- set.sun", {connections}]
            "#
        ));
        mem
    }

    fn last(mem: &blocksim_engine::MemorySink, signal: &str) -> f64 {
        mem.rows.last().unwrap()[mem.column(signal).unwrap_or_else(|| panic!("no {signal}"))]
    }

    #[test]
    fn ring_held_carrier_out_reduces_by_one_plus_k() {
        let mem = drive_sun(
            "planetary",
            "[blocks.ground]\ntype = \"fixed\"\n[blocks.out]\ntype = \"inertia\"\nJ = \"2 kg*m^2\"\n",
            "\"set.ring -- ground.flange\", \"set.carrier -- out.flange\"",
        );
        // J_c dw_c = (1 + k) T_s with the sun's inertia referred to the carrier:
        // dw_c/dt = (1 + k) T / (J_out + (1 + k)^2 J_sun).
        let k = 3.0;
        let accel = (1.0 + k) * 7.0 / (2.0 + (1.0 + k) * (1.0 + k) * 0.01);
        assert!((last(&mem, "out.w") - accel).abs() < 1e-9, "{}", last(&mem, "out.w"));
        // The sun turns 1 + k times faster; the carrier gets (1 + k) lambda, where lambda
        // is what is left of the drive torque after accelerating the sun.
        let lambda = 7.0 - 0.01 * (1.0 + k) * accel;
        assert!((last(&mem, "set.sun_torque") - lambda).abs() < 1e-9);
        assert!((last(&mem, "set.carrier_torque") + (1.0 + k) * lambda).abs() < 1e-9);
        // The set pulls the ring with -k lambda; the ground holds it with +k lambda.
        assert!((last(&mem, "ground.torque") - k * lambda).abs() < 1e-9, "{}", last(&mem, "ground.torque"));
    }

    #[test]
    fn carrier_held_ring_out_reverses_by_k() {
        let mem = drive_sun(
            "planetary",
            "[blocks.ground]\ntype = \"fixed\"\n[blocks.out]\ntype = \"inertia\"\nJ = \"2 kg*m^2\"\n",
            "\"set.carrier -- ground.flange\", \"set.ring -- out.flange\"",
        );
        // The ring gets -k lambda, and w_s = -k w_r: J_out dw_r = -k lambda with
        // lambda = T - J_sun dw_s = T + k J_sun dw_r, so dw_r/dt = -k T / (J_out + k^2 J_sun).
        let k = 3.0;
        let accel_ring = -k * 7.0 / (2.0 + k * k * 0.01);
        assert!((last(&mem, "out.w") - accel_ring).abs() < 1e-9, "{} vs {accel_ring}", last(&mem, "out.w"));
    }

    #[test]
    fn double_pinion_carrier_held_ring_out_turns_with_the_sun_by_k() {
        let mem = drive_sun(
            "planetary_double_pinion",
            "[blocks.ground]\ntype = \"fixed\"\n[blocks.out]\ntype = \"inertia\"\nJ = \"2 kg*m^2\"\n",
            "\"set.carrier -- ground.flange\", \"set.ring -- out.flange\"",
        );
        // w_s = k w_r: the ring gets k lambda, lambda = T - J_sun k dw_r, so
        // dw_r/dt = k T / (J_out + k^2 J_sun), the same way as the sun.
        let k = 3.0;
        let accel_ring = k * 7.0 / (2.0 + k * k * 0.01);
        assert!((last(&mem, "out.w") - accel_ring).abs() < 1e-9, "{} vs {accel_ring}", last(&mem, "out.w"));
        let taken = last(&mem, "set.sun_torque") + last(&mem, "set.ring_torque") + last(&mem, "set.carrier_torque");
        assert!(taken.abs() < 1e-9, "the torques the set takes add up to zero: {taken}");
        // The ground holds the carrier against (k - 1) lambda.
        assert!((last(&mem, "ground.torque") - last(&mem, "set.carrier_torque")).abs() < 1e-9);
    }

    #[test]
    fn teeth_that_cannot_mesh_are_refused() {
        let lib = crate::library();
        let model = "[simulation]\nstop_time = \"1 s\"\n[blocks.set]\ntype = \"planetary\"\nz_sun = 40\nz_ring = 40\n";
        let err = blocksim_engine::Simulation::from_text(model, "p.toml", &[], &lib).err().expect("refused");
        assert!(err.message.contains("the ring must have more teeth than the sun (40 <= 40)"), "{}", err.message);
    }
}
