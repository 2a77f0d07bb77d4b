//! `inertia`: a rigid rotating body.

use blocksim_engine::mechanics::{FlangeDecl, Mechanics};
use blocksim_engine::ports::{Flange, FlangeSpec, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec, Ports, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "inertia",
    category: "driveline",
    summary: "Rigid rotating body with moment of inertia J",
    description: "J dw/dt = sum of the torques on its shaft (seed 000, eq. 1-3: every J term). \
        Its flanges `flange`, `flange_a` and `flange_b` are one rigid body: connect whichever reads \
        best. The network sums the inertias of everything on one shaft, so two inertias joined by \
        `--` act as one of J1 + J2. Sets the shaft's initial angle, and its initial speed if `w0` \
        is given (blocks on one shaft must agree; a shaft no block sets a speed on starts at 0). \
        The start projects the speeds onto the engaged couplings with angular momentum conserved, \
        and warns when that changes a given `w0`.",
    params: &[
        ParamSpec::required("J", ParamKind::Scalar(Some(Dim::INERTIA)), "moment of inertia (kg m^2)")
            .bounded(Bound::Positive),
        ParamSpec::optional("w0", ParamKind::Scalar(Some(Dim::ANGULAR_SPEED)), "0 rad/s", "initial speed")
            .bounded(Bound::Finite),
        ParamSpec::optional("phi0", ParamKind::Scalar(Some(Dim::ANGLE)), "0 rad", "initial angle")
            .bounded(Bound::Finite),
    ],
    outputs: &[
        PortDecl::output("w", "speed").dim(Dim::ANGULAR_SPEED),
        PortDecl::output("phi", "angle (rad)").unit(SignalUnit::RADIAN),
    ],
    flanges: &[
        FlangeSpec { name: "flange", doc: "the body" },
        FlangeSpec { name: "flange_a", doc: "the body, by another name (one end)" },
        FlangeSpec { name: "flange_b", doc: "the body, by another name (the other end)" },
    ],
    ..BlockSpec::EMPTY
};

const W: Output = Output::named(&SPEC, "w");
const PHI: Output = Output::named(&SPEC, "phi");
const BODY: Flange = Flange::named(&SPEC, "flange");
const FLANGE_A: Flange = Flange::named(&SPEC, "flange_a");
const FLANGE_B: Flange = Flange::named(&SPEC, "flange_b");

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Clone)]
struct Inertia {
    mechanics: Mechanics,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let inertia = ctx.scalar("J")?;
    let w0 = ctx.scalar("w0")?;
    let phi0 = ctx.scalar("phi0")?;
    let body = FlangeDecl {
        inertia_kg_m2: inertia,
        // Only a given w0 is one the start may warn about changing; without it the shaft
        // follows whatever it is coupled to.
        initial_speed_rad_s: ctx.is_set("w0").then_some(w0),
        initial_angle_rad: Some(phi0),
        ..FlangeDecl::new(BODY)
    };
    let mechanics = Mechanics {
        flanges: vec![body, FlangeDecl::new(FLANGE_A), FlangeDecl::new(FLANGE_B)],
        couplings: Vec::new(),
        same_shaft: vec![(BODY.index(), FLANGE_A.index()), (BODY.index(), FLANGE_B.index())],
    };
    Ok(Box::new(Inertia { mechanics }))
}

impl Block for Inertia {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    /// Its speed and angle are its shaft's; its flange torques are zero (the network
    /// carries the inertia), reading nothing, so the shaft's angle is not taken for an
    /// input of every acceleration in its train.
    fn output_reads(&self, ports: &Ports) -> Option<Vec<Vec<usize>>> {
        Some(ports.output_reads(&[
            (W, &[BODY.speed()]),
            (PHI, &[BODY.angle()]),
            (BODY.torque(), &[]),
            (FLANGE_A.torque(), &[]),
            (FLANGE_B.torque(), &[]),
        ]))
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[W] = ctx.u[BODY.speed()];
        y[PHI] = ctx.u[BODY.angle()];
        for flange in [BODY, FLANGE_A, FLANGE_B] {
            y[flange.torque()] = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{assert_output_reads_hold, full_ports, run};
    use super::*;
    use blocksim_engine::library::build_block;

    #[test]
    fn outputs_read_what_they_declare() {
        let block = build_block(&TYPE, "J = \"0.5 kg*m^2\"").unwrap_or_else(|e| panic!("{}", e.message));
        let u: Vec<f64> = (0..full_ports(block.as_ref(), &SPEC).inputs.len()).map(|i| 1.0 + i as f64).collect();
        assert_output_reads_hold(block.as_ref(), &SPEC, &[], &u);
    }

    #[test]
    fn a_constant_torque_accelerates_it_at_tau_over_j() {
        let (mem, _) = run(r#"
            [simulation]
            stop_time = "2 s"
            solver = { method = "rk4", step = "1 ms" }
            [blocks.body]
            type = "inertia"
            J = "0.5 kg*m^2"
            w0 = "10 rad/s"
            [blocks.drive]
            type = "torque_source"
            [blocks.torque]
            type = "constant"
            value = "2 N*m"
            [connections]
            c = ["drive.flange -- body.flange_b", "torque.out -> drive.tau"]
        "#);
        let w = mem.rows.last().unwrap()[mem.column("body.w").unwrap()];
        let phi = mem.rows.last().unwrap()[mem.column("body.phi").unwrap()];
        // w = w0 + tau/J t, phi = w0 t + tau/(2J) t^2
        assert!((w - (10.0 + 4.0 * 2.0)).abs() < 1e-12, "w = {w}");
        assert!((phi - (10.0 * 2.0 + 2.0 * 4.0)).abs() < 1e-10, "phi = {phi}");
    }
}
