//! `ravigneaux`: a Ravigneaux compound planetary set (two suns, one ring, one carrier with
//! short and long planets), its kinematics two exact constraints of the network.

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, Mechanics};

use super::{flange_with_inertia, member_inertia};
use blocksim_engine::ports::{Coupling, CouplingSpec, Flange, FlangeSpec, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "ravigneaux",
    category: "driveline",
    summary: "Ravigneaux set: small and large sun, one ring, one carrier with short and long planets",
    description: "The large sun meshes the long planets, which mesh the ring: a simple set, \
        w_l + k_l w_r - (1 + k_l) w_c = 0 with k_l = z_ring / z_sun_large. The small sun meshes \
        the short planets, which mesh the long ones: a double-pinion set, \
        w_s - k_s w_r + (k_s - 1) w_c = 0 with k_s = z_ring / z_sun_small. Two rigid couplings of \
        the network over four flanges (two degrees of freedom). Their constraint torques are the \
        torques the set takes from the small sun (lambda_s) and the large sun (lambda_l); it takes \
        -k_s lambda_s + k_l lambda_l from the ring and (k_s - 1) lambda_s - (1 + k_l) lambda_l from \
        the carrier, which add up to zero with the suns'. Ratios with two members fixed by the \
        rest of the gearbox follow from the two rows (e.g. small sun driven, carrier held, ring \
        out: w_s / w_r = k_s; large sun held: w_s / w_r = (k_s + k_l) / (1 + k_l)). As the rear set \
        of a Lepelletier six-speed automatic (models/automatic6.toml).",
    params: &[
        ParamSpec::required("z_sun_small", ParamKind::Integer, "teeth on the small sun (short planets)")
            .bounded(Bound::AtLeast(1.0)),
        ParamSpec::required("z_sun_large", ParamKind::Integer, "teeth on the large sun (long planets)")
            .bounded(Bound::AtLeast(1.0)),
        ParamSpec::required("z_ring", ParamKind::Integer, "teeth on the ring (long planets)")
            .bounded(Bound::AtLeast(1.0)),
        member_inertia("J_sun_small", "inertia of the small sun"),
        member_inertia("J_sun_large", "inertia of the large sun"),
        member_inertia("J_ring", "inertia of the ring"),
        member_inertia("J_carrier", "inertia of the carrier with the planets on their orbit"),
    ],
    outputs: &[
        PortDecl::output("sun_small_torque", "torque the set takes from the small sun, lambda_s")
            .dim(Dim::TORQUE)
            .stage(1),
        PortDecl::output("sun_large_torque", "torque the set takes from the large sun, lambda_l")
            .dim(Dim::TORQUE)
            .stage(1),
        PortDecl::output("ring_torque", "torque the set takes from the ring").dim(Dim::TORQUE).stage(1),
        PortDecl::output("carrier_torque", "torque the set takes from the carrier").dim(Dim::TORQUE).stage(1),
    ],
    flanges: &[
        FlangeSpec { name: "sun_small", doc: "small sun (meshes the short planets)" },
        FlangeSpec { name: "sun_large", doc: "large sun (meshes the long planets)" },
        FlangeSpec { name: "ring", doc: "ring gear (meshes the long planets)" },
        FlangeSpec { name: "carrier", doc: "the common planet carrier" },
    ],
    couplings: &[
        CouplingSpec { name: "short_mesh", doc: "w_s - k_s w_r + (k_s - 1) w_c = 0, always" },
        CouplingSpec { name: "long_mesh", doc: "w_l + k_l w_r - (1 + k_l) w_c = 0, always" },
    ],
    ..BlockSpec::EMPTY
};

const SUN_SMALL: Flange = Flange::named(&SPEC, "sun_small");
const SUN_LARGE: Flange = Flange::named(&SPEC, "sun_large");
const RING: Flange = Flange::named(&SPEC, "ring");
const CARRIER: Flange = Flange::named(&SPEC, "carrier");
const SHORT_MESH: Coupling = Coupling::named(&SPEC, "short_mesh");
const LONG_MESH: Coupling = Coupling::named(&SPEC, "long_mesh");
const SUN_SMALL_TORQUE: Output = Output::named(&SPEC, "sun_small_torque");
const SUN_LARGE_TORQUE: Output = Output::named(&SPEC, "sun_large_torque");
const RING_TORQUE: Output = Output::named(&SPEC, "ring_torque");
const CARRIER_TORQUE: Output = Output::named(&SPEC, "carrier_torque");

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Clone)]
struct Ravigneaux {
    mechanics: Mechanics,
    /// z_ring / z_sun_small and z_ring / z_sun_large.
    k_small: f64,
    k_large: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let z_ring = ctx.integer("z_ring")?;
    for sun in ["z_sun_small", "z_sun_large"] {
        let z_sun = ctx.integer(sun)?;
        if z_ring <= z_sun {
            return Err(
                ctx.error("z_ring", format!("the ring must have more teeth than `{sun}` ({z_ring} <= {z_sun})"))
            );
        }
    }
    let (k_small, k_large) =
        (z_ring as f64 / ctx.integer("z_sun_small")? as f64, z_ring as f64 / ctx.integer("z_sun_large")? as f64);
    let mechanics = Mechanics {
        flanges: vec![
            flange_with_inertia(ctx, SUN_SMALL, "J_sun_small")?,
            flange_with_inertia(ctx, SUN_LARGE, "J_sun_large")?,
            flange_with_inertia(ctx, RING, "J_ring")?,
            flange_with_inertia(ctx, CARRIER, "J_carrier")?,
        ],
        couplings: vec![
            CouplingDecl::row(
                SHORT_MESH,
                CouplingKind::Velocity,
                &[(SUN_SMALL, 1.0), (RING, -k_small), (CARRIER, k_small - 1.0)],
            ),
            CouplingDecl::row(
                LONG_MESH,
                CouplingKind::Velocity,
                &[(SUN_LARGE, 1.0), (RING, k_large), (CARRIER, -(1.0 + k_large))],
            ),
        ],
        same_shaft: Vec::new(),
    };
    Ok(Box::new(Ravigneaux { mechanics, k_small, k_large }))
}

impl Block for Ravigneaux {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let (lambda_s, lambda_l) = (ctx.u[SHORT_MESH.torque()], ctx.u[LONG_MESH.torque()]);
        y[SUN_SMALL_TORQUE] = lambda_s;
        y[SUN_LARGE_TORQUE] = lambda_l;
        y[RING_TORQUE] = -self.k_small * lambda_s + self.k_large * lambda_l;
        y[CARRIER_TORQUE] = (self.k_small - 1.0) * lambda_s - (1.0 + self.k_large) * lambda_l;
        for member in [SUN_SMALL, SUN_LARGE, RING, CARRIER] {
            y[member.torque()] = 0.0;
        }
        SHORT_MESH.set_state(y, CouplingState::ENGAGED);
        LONG_MESH.set_state(y, CouplingState::ENGAGED);
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::run;

    /// 1 s of 10 N m on the small sun (0.01 kg m^2) of a 30/38/86 set, the large sun held,
    /// a 2 kg m^2 load on the ring, the carrier free and massless.
    #[test]
    fn small_sun_in_large_sun_held_ring_out() {
        let (mem, _) = run(r#"
            [simulation]
            stop_time = "1 s"
            solver = { method = "dopri5", rtol = 1e-10, atol = 1e-10 }
            [blocks.set]
            type = "ravigneaux"
            z_sun_small = 30
            z_sun_large = 38
            z_ring = 86
            J_sun_small = "0.01 kg*m^2"
            [blocks.ground]
            type = "fixed"
            [blocks.out]
            type = "inertia"
            J = "2 kg*m^2"
            [blocks.drive]
            type = "torque_source"
            [blocks.torque]
            type = "constant"
            value = "10 N*m"
            [connections]
            c = ["torque.out -> drive.tau", "drive.flange -- set.sun_small", "set.sun_large -- ground.flange",
                 "set.ring -- out.flange"]
        "#);
        let last = |signal: &str| mem.rows.last().unwrap()[mem.column(signal).unwrap()];
        // Large sun held: w_c = k_l / (1 + k_l) w_r; then the short mesh gives
        // w_s = k_s w_r - (k_s - 1) w_c = i w_r with i = (k_s + k_l) / (1 + k_l).
        let (k_s, k_l) = (86.0 / 30.0, 86.0 / 38.0);
        let i = (k_s + k_l) / (1.0 + k_l);
        // Power balance of the ideal set: T w_s = J_s w_s dw_s + J_out w_r dw_r.
        let accel_ring = i * 10.0 / (2.0 + i * i * 0.01);
        assert!((last("out.w") - accel_ring).abs() < 1e-9, "{} vs {accel_ring}", last("out.w"));
        let taken: f64 =
            ["sun_small", "sun_large", "ring", "carrier"].iter().map(|m| last(&format!("set.{m}_torque"))).sum();
        assert!(taken.abs() < 1e-9, "the torques the set takes add up to zero: {taken}");
        assert!(last("set.carrier_torque").abs() < 1e-9, "the free massless carrier carries no torque");
    }
}
