//! `differential`: an open (bevel-gear) differential, its kinematics one exact constraint
//! of the rotational network.

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, Mechanics};

use super::{flange_with_inertia, member_inertia};
use blocksim_engine::ports::{Coupling, CouplingSpec, Flange, FlangeSpec, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, ModelError};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "differential",
    category: "driveline",
    summary: "Open differential: the carrier's speed is the mean of the half-shafts', the torque splits equally",
    description: "w_left + w_right - 2 w_carrier = 0 (a planetary set with stationary ratio 1): one \
        rigid coupling of the network over three flanges. Its constraint torque lambda is taken \
        from each half-shaft, 2 lambda given to the carrier, so an open differential delivers \
        the same torque -lambda to both wheels whatever their speeds, and stores or dissipates \
        no power. The final drive's reduction is a `final_drive` (or `gear`) on the carrier's \
        flange. Not modelled yet: internal friction (a limited-slip differential is this block \
        with a `dry_clutch` between the half-shafts).",
    params: &[member_inertia("J_carrier", "inertia of the carrier (case, crown wheel and pinions on their orbit)")],
    outputs: &[
        PortDecl::output("torque", "torque delivered to each half-shaft, -lambda").dim(Dim::TORQUE).stage(1),
        PortDecl::output("speed_difference", "w_left - w_right").dim(Dim::ANGULAR_SPEED),
    ],
    flanges: &[
        FlangeSpec { name: "carrier", doc: "differential case, driven by the final drive" },
        FlangeSpec { name: "left", doc: "left half-shaft" },
        FlangeSpec { name: "right", doc: "right half-shaft" },
    ],
    couplings: &[CouplingSpec { name: "bevel", doc: "w_left + w_right - 2 w_carrier = 0, always" }],
    ..BlockSpec::EMPTY
};

const CARRIER: Flange = Flange::named(&SPEC, "carrier");
const LEFT: Flange = Flange::named(&SPEC, "left");
const RIGHT: Flange = Flange::named(&SPEC, "right");
const BEVEL: Coupling = Coupling::named(&SPEC, "bevel");
const TORQUE: Output = Output::named(&SPEC, "torque");
const SPEED_DIFFERENCE: Output = Output::named(&SPEC, "speed_difference");

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Clone)]
struct Differential {
    mechanics: Mechanics,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let mechanics = Mechanics {
        flanges: vec![flange_with_inertia(ctx, CARRIER, "J_carrier")?, FlangeDecl::new(LEFT), FlangeDecl::new(RIGHT)],
        couplings: vec![CouplingDecl::over_flanges(BEVEL, CouplingKind::Velocity, &[-2.0, 1.0, 1.0])],
        same_shaft: Vec::new(),
    };
    Ok(Box::new(Differential { mechanics }))
}

impl Block for Differential {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[TORQUE] = -ctx.u[BEVEL.torque()];
        y[SPEED_DIFFERENCE] = ctx.u[LEFT.speed()] - ctx.u[RIGHT.speed()];
        for flange in [CARRIER, LEFT, RIGHT] {
            y[flange.torque()] = 0.0;
        }
        BEVEL.set_state(y, CouplingState::ENGAGED);
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::run;

    #[test]
    fn the_torque_splits_equally_and_the_carrier_turns_at_the_mean_speed() {
        // 10 N m on the carrier (J_c = 0.5), wheels of 1 and 3 kg m^2: with lambda the
        // constraint torque, J_l a_l = J_r a_r = -lambda, J_c a_c = 10 + 2 lambda and
        // a_l + a_r = 2 a_c, so -lambda = 10 / (2 + J_c (1/J_l + 1/J_r) / 2).
        let (mem, _) = run(r#"
            [simulation]
            stop_time = "1 s"
            solver = { method = "dopri5", rtol = 1e-10, atol = 1e-10 }
            [blocks.diff]
            type = "differential"
            J_carrier = "0.5 kg*m^2"
            [blocks.left]
            type = "inertia"
            J = "1 kg*m^2"
            [blocks.right]
            type = "inertia"
            J = "3 kg*m^2"
            [blocks.drive]
            type = "torque_source"
            [blocks.torque]
            type = "constant"
            value = "10 N*m"
            [connections]
            c = ["torque.out -> drive.tau", "drive.flange -- diff.carrier", "diff.left -- left.flange",
                 "diff.right -- right.flange"]
        "#);
        let last = |signal: &str| mem.rows.last().unwrap()[mem.column(signal).unwrap()];
        let wheel_torque = 10.0 / (2.0 + 0.5 * (1.0 + 1.0 / 3.0) / 2.0);
        assert!((last("diff.torque") - wheel_torque).abs() < 1e-9, "{}", last("diff.torque"));
        assert!((last("left.w") - wheel_torque).abs() < 1e-8, "{}", last("left.w"));
        assert!((last("right.w") - wheel_torque / 3.0).abs() < 1e-8, "{}", last("right.w"));
        assert!((last("diff.speed_difference") - wheel_torque * 2.0 / 3.0).abs() < 1e-8);
    }
}
