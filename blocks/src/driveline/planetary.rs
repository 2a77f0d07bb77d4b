//! `planetary` and `planetary_double_pinion`: planetary gear sets (sun, ring, planet
//! carrier), their kinematics one exact constraint of the rotational network.

use std::borrow::Cow;

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, Mechanics};

use super::lossy_mesh::{LossyMesh, MeshState, CROSSINGS};
use super::{flange_with_inertia, member_inertia};
use blocksim_engine::ports::{Coupling, CouplingSpec, Flange, FlangeSpec, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCtx, ModelError, ParamKind, ParamSpec,
    SignalUnit,
};

const PARAMS: &[ParamSpec] = &[
    ParamSpec::required("z_sun", ParamKind::Integer, "teeth on the sun gear").bounded(Bound::AtLeast(1.0)),
    ParamSpec::required("z_ring", ParamKind::Integer, "teeth on the ring gear (more than the sun)")
        .bounded(Bound::AtLeast(1.0)),
    member_inertia("J_sun", "inertia of the sun gear"),
    member_inertia("J_ring", "inertia of the ring gear"),
    member_inertia("J_carrier", "inertia of the carrier with the planets on their orbit"),
    member_inertia("J_planet", "one planet's inertia about its own axis (simple sets only)"),
    ParamSpec::optional("planets", ParamKind::Integer, "3", "number of planets").bounded(Bound::AtLeast(1.0)),
    ParamSpec::omittable(
        "z_planet",
        ParamKind::Integer,
        "teeth on a planet; left out: (z_ring - z_sun) / 2 (simple sets only)",
    )
    .bounded(Bound::AtLeast(1.0)),
    ParamSpec::optional(
        "efficiency",
        ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
        "1",
        "mesh efficiency eta_f of the train sun -> ring in the carrier's frame, while the sun drives it",
    )
    .bounded(Bound::Fraction),
    ParamSpec::omittable(
        "efficiency_backward",
        ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
        "mesh efficiency eta_b while the ring drives the train (carrier's frame); left out: equal to efficiency",
    )
    .bounded(Bound::Fraction),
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
        Willis's equation, which is zero). Mesh losses act on the power that rolls through the teeth, \
        the power in the carrier's frame, P_rel = lambda (w_s - w_c): the train sun -> ring passes \
        the ring k eta_f lambda while the sun drives it (P_rel > 0) and k lambda / eta_b while the ring \
        does, and the carrier takes what balances, -(1 + k f) lambda, so the set dissipates \
        (1 - f) P_rel >= 0 and its torques still add up to zero. A lossy set has the modes of a \
        lossy `gear` with w_s - w_c for w_a (rolling forward or backward in the carrier's frame, and \
        stuck: the whole set locked by the tooth friction while it stays within the loss band). Any member held (`fixed` or a `brake` on its flange) or \
        two joined (a clutch between them, locking the set) gives the familiar ratios: carrier \
        out, ring held: w_s / w_c = 1 + k; ring out, carrier held: w_s / w_r = -k; ring out, sun \
        held: w_c / w_r = k / (1 + k). The inertias of sun, ring and carrier (planets' mass on \
        their orbit included) may be given here or as `inertia` blocks on the flanges. The \
        planets' spin about their own axes is the internal flange `planets`, carrying `planets` \
        times J_planet: relative to the carrier a planet turns -z_sun / z_planet times the sun, so \
        the row w_p + r w_s - (1 + r) w_c = 0 (r = z_sun / z_planet) ties it to sun and carrier, and \
        its inertia appears on them as the exact kinetic energy n J_p (w_c + r (w_c - w_s))^2 / 2 \
        says; the torques the set takes from sun, ring and carrier then add up to the planets' \
        spin torque.",
    params: PARAMS,
    outputs: &[
        PortDecl::output("sun_torque", "torque the set takes from the sun, lambda").dim(Dim::TORQUE).stage(1),
        PortDecl::output("ring_torque", "torque the set takes from the ring").dim(Dim::TORQUE).stage(1),
        PortDecl::output("carrier_torque", "torque the set takes from the carrier").dim(Dim::TORQUE).stage(1),
        PortDecl::output("power_loss", "power dissipated in the meshes").dim(Dim::POWER).stage(1),
        PortDecl::output("mode", "+1 rolling forward, 0 stuck, -1 rolling backward (sign of w_s - w_c)").unit(SignalUnit::NUMBER)
            .dim(Dim::DIMENSIONLESS),
    ],
    flanges: &[
        FlangeSpec { name: "sun", doc: "sun gear shaft" },
        FlangeSpec { name: "ring", doc: "ring gear" },
        FlangeSpec { name: "carrier", doc: "planet carrier" },
        FlangeSpec {
            name: "planets",
            doc: "internal: the planets' spin about their own axes (carries their inertia); connect nothing",
        },
    ],
    couplings: &[
        CouplingSpec { name: "willis", doc: "w_s + k w_r - (1 + k) w_c = 0, always" },
        CouplingSpec { name: "stuck", doc: "w_s - w_c = 0 while lossy meshes stick; never for an ideal set" },
        CouplingSpec {
            name: "planet_spin",
            doc: "w_p + r w_s - (1 + r) w_c = 0, r = z_sun / z_planet, if J_planet > 0 (else `planets` is the carrier)",
        },
    ],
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
        the ring and (k - 1) lambda from the carrier (the torques add up to zero; an ideal set \
        stores and loses no power). Losses in the carrier's frame as for `planetary`: the ring \
        gets k f lambda, the carrier takes (k f - 1) lambda. Familiar ratios: ring out, carrier held: w_s / w_r = k; carrier out, \
        ring held: w_s / w_c = 1 - k; ring out, sun held: w_c / w_r = k / (k - 1). Inertias as \
        for `planetary`, but the planets' spin is not modelled (two planets per branch turning \
        opposite ways): J_planet must be 0 and the internal flange `planets` is the carrier's.",
    couplings: &[
        CouplingSpec { name: "willis", doc: "w_s - k w_r + (k - 1) w_c = 0, always" },
        CouplingSpec { name: "stuck", doc: "w_s - w_c = 0 while lossy meshes stick; never for an ideal set" },
        CouplingSpec { name: "planet_spin", doc: "never (the planets' spin is not modelled)" },
    ],
    ..SPEC
};

// Both specs declare the same flanges, outputs and coupling in the same order, so these
// handles serve both.
const SUN: Flange = Flange::named(&SPEC, "sun");
const RING: Flange = Flange::named(&SPEC, "ring");
const CARRIER: Flange = Flange::named(&SPEC, "carrier");
const WILLIS: Coupling = Coupling::named(&SPEC, "willis");
const STUCK: Coupling = Coupling::named(&SPEC, "stuck");
const PLANETS: Flange = Flange::named(&SPEC, "planets");
const PLANET_SPIN: Coupling = Coupling::named(&SPEC, "planet_spin");
const POWER_LOSS: Output = Output::named(&SPEC, "power_loss");
const MODE: Output = Output::named(&SPEC, "mode");
/// The stuck row over sun, ring and carrier (as the torques the set takes from them): the
/// sun turns with the carrier.
const STUCK_ROW: [f64; 3] = [1.0, 0.0, -1.0];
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

/// The loss coefficients over sun, ring and carrier of a Willis row whose ring
/// coefficient is `ring`: the efficiency factor scales the torque the train passes to the
/// ring in the carrier's frame, and the carrier takes the difference, so the set's torques
/// still add up to zero.
pub(super) fn carrier_frame_losses(ring: f64) -> [f64; 3] {
    [0.0, ring, -ring]
}

#[derive(Clone)]
struct Planetary {
    mechanics: Mechanics,
    /// Willis's coefficients for sun, ring and carrier, and their loss coefficients: the
    /// torque the set takes from each is `(row + (f - 1) losses) lambda`.
    row: [f64; 3],
    losses: [f64; 3],
    mesh: LossyMesh,
    /// r of the planet-spin row, and whether it holds (the planets have a spin inertia).
    spin_ratio: f64,
    spinning: bool,
}

fn build(ctx: &BuildCtx, pinions: Pinions) -> Result<Box<dyn Block>, ModelError> {
    let (z_sun, z_ring) = (ctx.integer("z_sun")?, ctx.integer("z_ring")?);
    if z_ring <= z_sun {
        return Err(ctx
            .error("z_ring", format!("the ring must have more teeth than the sun ({z_ring} <= {z_sun})"))
            .with_help("the planets sit between sun and ring: z_ring = z_sun + 2 z_planet for a simple set"));
    }
    let k = z_ring as f64 / z_sun as f64;
    let row = pinions.row(k);
    let losses = carrier_frame_losses(row[1]);
    let mesh = LossyMesh::read(ctx, ["efficiency", "efficiency_backward"], ZeroCrossing::nth(0))?;
    let stuck = CouplingDecl {
        engaged_at_start: false,
        switchable: mesh.lossy(),
        ..CouplingDecl::row(STUCK, CouplingKind::Velocity, &[(SUN, 1.0), (CARRIER, -1.0)])
    };
    let spin = planet_spin(ctx, pinions, z_sun, z_ring)?;
    let planets = FlangeDecl { inertia_kg_m2: spin.inertia_kg_m2, ..FlangeDecl::new(PLANETS) };
    let spinning = spin.inertia_kg_m2 > 0.0;
    let mechanics = Mechanics {
        flanges: vec![
            flange_with_inertia(ctx, SUN, "J_sun")?,
            flange_with_inertia(ctx, RING, "J_ring")?,
            flange_with_inertia(ctx, CARRIER, "J_carrier")?,
            planets,
        ],
        couplings: vec![
            CouplingDecl::over_flanges(WILLIS, CouplingKind::Velocity, &row).with_loss_coefficients(&losses),
            stuck,
            CouplingDecl {
                engaged_at_start: spinning,
                ..CouplingDecl::row(
                    PLANET_SPIN,
                    CouplingKind::Velocity,
                    &[(PLANETS, 1.0), (SUN, spin.ratio), (CARRIER, -(1.0 + spin.ratio))],
                )
            },
        ],
        // Without a spin inertia the internal flange is the carrier's, and the row never
        // holds: no shaft and no state more than the set needs.
        same_shaft: if spinning { Vec::new() } else { vec![(CARRIER.index(), PLANETS.index())] },
    };
    Ok(Box::new(Planetary { mechanics, row, losses, mesh, spin_ratio: spin.ratio, spinning }))
}

/// The planets' spin: their inertia about their own axes, all together, and `r` of the
/// row w_p + r w_s - (1 + r) w_c = 0.
struct PlanetSpin {
    inertia_kg_m2: f64,
    ratio: f64,
}

fn planet_spin(ctx: &BuildCtx, pinions: Pinions, z_sun: i64, z_ring: i64) -> Result<PlanetSpin, ModelError> {
    let j_planet = ctx.scalar("J_planet")?;
    let z_planet = ctx.optional_integer("z_planet")?;
    if let Pinions::Double = pinions {
        return match (j_planet > 0.0, z_planet) {
            (true, _) => Err(ctx
                .error("J_planet", "the planets' spin is not modelled for a double-pinion set")
                .with_help("add the planets' inertia to J_carrier, or leave J_planet out")),
            (false, Some(_)) => Err(ctx.error("z_planet", "a double-pinion set has no single planet tooth count")),
            // The internal flange then turns with the carrier, with no inertia.
            (false, None) => Ok(PlanetSpin { inertia_kg_m2: 0.0, ratio: 0.0 }),
        };
    }
    // Without a spin inertia the ratio only sets the internal flange's speed.
    let z_planet = match z_planet {
        Some(z) => z as f64,
        None if (z_ring - z_sun) % 2 == 0 || j_planet == 0.0 => (z_ring - z_sun) as f64 / 2.0,
        None => {
            return Err(ctx
                .error("z_ring", format!("z_ring - z_sun = {} is odd: give the planets' teeth", z_ring - z_sun))
                .with_help("set z_planet (a set with profile-shifted gears)"))
        }
    };
    let planets = ctx.integer("planets")?;
    Ok(PlanetSpin { inertia_kg_m2: planets as f64 * j_planet, ratio: z_sun as f64 / z_planet })
}

impl Planetary {
    /// The mesh in the carrier's frame: the sun drives it.
    fn mesh_state(u: &[f64]) -> MeshState {
        MeshState {
            speed: u[SUN.speed()] - u[CARRIER.speed()],
            speed_scale: u[SUN.speed()].abs() + u[CARRIER.speed()].abs(),
            mesh_torque: u[WILLIS.torque()],
            stuck_torque: u[STUCK.torque()],
        }
    }
}

impl Block for Planetary {
    fn mode_name(&self) -> Option<Cow<'_, str>> {
        self.mesh.mode_name()
    }

    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let s = Planetary::mesh_state(ctx.u);
        let factor = self.mesh.factor();
        let friction = self.mesh.friction(&s);
        // Zero while the row is released.
        let spin_torque = ctx.u[PLANET_SPIN.torque()];
        let spin_row = [self.spin_ratio, 0.0, -(1.0 + self.spin_ratio)];
        for (k, output) in TORQUES.into_iter().enumerate() {
            y[output] = (self.row[k] + (factor - 1.0) * self.losses[k]) * s.mesh_torque
                + STUCK_ROW[k] * friction
                + spin_row[k] * spin_torque;
        }
        y[POWER_LOSS] = self.mesh.power_loss(&s);
        y[MODE] = self.mesh.mode_value(&s);
        for member in [SUN, RING, CARRIER, PLANETS] {
            y[member.torque()] = 0.0;
        }
        PLANET_SPIN.set_state(y, CouplingState::engaged_if(self.spinning));
        WILLIS.set_state(y, CouplingState { efficiency_factor: factor, ..CouplingState::ENGAGED });
        STUCK.set_state(y, CouplingState::engaged_if(self.mesh.stuck()));
    }

    fn num_zero_crossings(&self) -> usize {
        self.mesh.num_crossings()
    }

    fn zero_crossing_direction(&self, index: usize) -> Direction {
        LossyMesh::crossing_direction(index)
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        Some(CROSSINGS[index].0.into())
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        self.mesh.zero_crossings(&Planetary::mesh_state(ctx.u), z);
    }

    fn has_modes(&self) -> bool {
        self.mesh.lossy()
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let s = Planetary::mesh_state(ev.u);
        self.mesh.on_event(ev, &s);
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::run;

    /// 1 s of a 7 N m torque on the sun of a 30/90 set (k = 3) of type `set_type` (more of
    /// its parameters in `set_lines`), its other members as `members` says (TOML blocks
    /// and connections appended).
    fn drive_sun(set_type: &str, set_lines: &str, members: &str, connections: &str) -> blocksim_engine::MemorySink {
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
            {set_lines}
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
            "",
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
            "",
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
            "",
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

    /// A 30/90 set (k = 3) with mesh efficiency 0.9 forward and 0.6 backward, its sun
    /// (J 0.01 kg m^2) driven by `sun_torque` N m, `held` grounded and `out` (2 kg m^2)
    /// free; all at rest at the start. Runs 1 s.
    fn lossy_set(sun_torque: f64, held: &str, out: &str) -> (blocksim_engine::MemorySink, Vec<String>) {
        let (mem, events) = run(&format!(
            r#"
            [simulation]
            stop_time = "1 s"
            solver = {{ method = "dopri5", rtol = 1e-10, atol = 1e-12 }}
            output = {{ step = "1 ms" }}
            [blocks.set]
            type = "planetary"
            z_sun = 30
            z_ring = 90
            J_sun = "0.01 kg*m^2"
            efficiency = 0.9
            efficiency_backward = 0.6
            [blocks.drive]
            type = "torque_source"
            [blocks.torque]
            type = "constant"
            value = "{sun_torque} N*m"
            [blocks.ground]
            type = "fixed"
            [blocks.out]
            type = "inertia"
            J = "2 kg*m^2"
            [connections]
            c = ["torque.out -> drive.tau", "drive.flange -- set.sun", "set.{held} -- ground.flange",
                 "set.{out} -- out.flange"]
            "#
        ));
        (mem, events.into_iter().filter(|e| e.block == "set").map(|e| e.message).collect())
    }

    #[test]
    fn a_lossy_set_loses_in_the_carrier_s_frame_and_its_torques_still_balance() {
        // Ring held, carrier out: the sun drives the train (w_s - w_c = k w_c > 0), the
        // carrier gets (1 + k eta) lambda, so dw_c/dt = T / ((1 + k) J_s + J_out / (1 + k eta)).
        let (k, eta, torque, j_sun, j_out) = (3.0, 0.9, 7.0, 0.01, 2.0);
        let (mem, events) = lossy_set(torque, "ring", "carrier");
        let accel = torque / ((1.0 + k) * j_sun + j_out / (1.0 + k * eta));
        assert!((last(&mem, "out.w") - accel).abs() < 1e-9 * accel, "{} vs {accel}", last(&mem, "out.w"));
        assert!(events[0].starts_with("stuck") && events[1].starts_with("breakaway, rolling forward, power a -> b"));
        // The balance: the torques the set takes add up to zero at every sample, and the
        // drive's work is the kinetic energy plus the mesh's loss (the loss integrated by
        // the trapezoidal rule on the 1 ms grid: it is linear in t here, so exactly).
        let series = |name: &str| mem.series(name).unwrap();
        let (sun, ring, carrier) = (series("set.sun_torque"), series("set.ring_torque"), series("set.carrier_torque"));
        for i in 0..sun.len() {
            assert!((sun[i] + ring[i] + carrier[i]).abs() < 1e-12 * sun[i].abs().max(1.0));
        }
        let (times, loss) = (&mem.times, series("set.power_loss"));
        let heat: f64 = (1..times.len()).map(|i| 0.5 * (loss[i] + loss[i - 1]) * (times[i] - times[i - 1])).sum();
        let w_c = last(&mem, "out.w");
        let w_s = (1.0 + k) * w_c;
        let work = torque * 0.5 * w_s; // the sun's speed rises linearly from 0
        let kinetic = 0.5 * j_sun * w_s * w_s + 0.5 * j_out * w_c * w_c;
        assert!((work - kinetic - heat).abs() < 1e-9 * work, "work {work}, kinetic {kinetic}, heat {heat}");
        // The loss is (1 - eta) of the rolling power lambda (w_s - w_c) = lambda k w_c, with
        // lambda = J_out dw_c/dt / (1 + k eta) constant and w_c rising linearly.
        let lambda = j_out * accel / (1.0 + k * eta);
        let exact = (1.0 - eta) * lambda * k * 0.5 * w_c;
        assert!((heat - exact).abs() < 1e-9 * exact, "heat {heat}, closed form {exact}");
    }

    #[test]
    fn the_planets_spin_inertia_is_referred_through_their_rolling_on_the_ring() {
        // 30/90 set, planets of 30 teeth: with the ring held a planet spins
        // w_p = (1 - z_ring / z_planet) w_c = -2 w_c, so by the power balance
        // dw_c/dt = (1 + k) T / ((1 + k)^2 J_s + J_out + n J_p (1 - z_r / z_p)^2).
        let mem = drive_sun(
            "planetary",
            "J_planet = \"0.002 kg*m^2\"\nplanets = 4",
            "[blocks.ground]\ntype = \"fixed\"\n[blocks.out]\ntype = \"inertia\"\nJ = \"2 kg*m^2\"\n",
            "\"set.ring -- ground.flange\", \"set.carrier -- out.flange\"",
        );
        let (k, n, j_p) = (3.0, 4.0, 0.002);
        let accel = (1.0 + k) * 7.0 / ((1.0 + k) * (1.0 + k) * 0.01 + 2.0 + n * j_p * 4.0);
        assert!((last(&mem, "out.w") - accel).abs() < 1e-9 * accel, "{} vs {accel}", last(&mem, "out.w"));
        // The members' torques into the set add up to what spins the planets up.
        let taken = last(&mem, "set.sun_torque") + last(&mem, "set.ring_torque") + last(&mem, "set.carrier_torque");
        let spin_up = n * j_p * (-2.0 * accel);
        assert!((taken - spin_up).abs() < 1e-9, "taken {taken}, n J_p dw_p/dt {spin_up}");
    }

    #[test]
    fn teeth_that_cannot_mesh_are_refused() {
        let lib = crate::library();
        let model = "[simulation]\nstop_time = \"1 s\"\n[blocks.set]\ntype = \"planetary\"\nz_sun = 40\nz_ring = 40\n";
        let err = blocksim_engine::Simulation::from_text(model, "p.toml", &[], &lib).err().expect("refused");
        assert!(err.message.contains("the ring must have more teeth than the sun (40 <= 40)"), "{}", err.message);
        let double = "[simulation]\nstop_time = \"1 s\"\n[blocks.set]\ntype = \"planetary_double_pinion\"\n\
                      z_sun = 30\nz_ring = 90\nJ_planet = \"1e-3 kg*m^2\"\n";
        let err = blocksim_engine::Simulation::from_text(double, "p.toml", &[], &lib).err().expect("refused");
        assert!(err.message.contains("the planets' spin is not modelled for a double-pinion set"), "{}", err.message);
        let odd = "[simulation]\nstop_time = \"1 s\"\n[blocks.set]\ntype = \"planetary\"\nz_sun = 30\nz_ring = 91\n\
                   J_planet = \"1e-3 kg*m^2\"\n";
        let err = blocksim_engine::Simulation::from_text(odd, "p.toml", &[], &lib).err().expect("refused");
        assert!(err.message.contains("z_ring - z_sun = 61 is odd"), "{}", err.message);
    }
}
