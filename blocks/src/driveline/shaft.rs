//! `shaft`: a torsional spring-damper between two flanges, optionally with backlash.

use blocksim_engine::mechanics::{FlangeDecl, Mechanics};
use blocksim_engine::ports::{Flange, FlangeSpec, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCtx, ModelError, ParamKind, ParamSpec,
    SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "shaft",
    category: "driveline",
    summary: "Torsional spring-damper between two flanges, with an optional backlash dead band",
    description: "Twist delta = phi_a - phi_b, twist rate d(delta)/dt = w_a - w_b. Without backlash: \
        T = k delta + d (w_a - w_b) (seed 000, eq. 1-3: the driveshaft k_s, c_s). With backlash b \
        (total play), the dead band |delta| <= b/2 carries no torque; in contact \
        T = k (delta -+ b/2) + d (w_a - w_b), never pulling (clamped at zero). Modes: free / \
        contact forward / contact backward; zero crossings delta -+ b/2 switch them at the exact \
        contact instants. T is passed from flange_a to flange_b: flange_a gets -T, flange_b +T. \
        Energy: the spring stores k (delta -+ b/2)^2 / 2 in contact; the damper dissipates \
        d (w_a - w_b)^2 (output `power_loss`).",
    params: &[
        ParamSpec::required("k", ParamKind::Scalar(Some(Dim::TORSIONAL_STIFFNESS)), "stiffness (N m/rad)")
            .bounded(Bound::NonNegative),
        ParamSpec::optional("d", ParamKind::Scalar(Some(Dim::TORSIONAL_DAMPING)), "0 N*m*s/rad", "damping")
            .bounded(Bound::NonNegative),
        ParamSpec::optional("backlash", ParamKind::Scalar(Some(Dim::ANGLE)), "0 rad", "total play (rad)")
            .bounded(Bound::NonNegative),
    ],
    outputs: &[
        PortDecl::output("torque", "torque passed from flange_a to flange_b").dim(Dim::TORQUE),
        PortDecl::output("twist", "phi_a - phi_b (rad)").unit(SignalUnit::RADIAN),
        PortDecl::output("power_loss", "power dissipated in the damper").dim(Dim::POWER),
    ],
    flanges: &[FlangeSpec { name: "flange_a", doc: "one end" }, FlangeSpec { name: "flange_b", doc: "the other end" }],
    ..BlockSpec::EMPTY
};

const TORQUE: Output = Output::named(&SPEC, "torque");
const TWIST: Output = Output::named(&SPEC, "twist");
const POWER_LOSS: Output = Output::named(&SPEC, "power_loss");
const FLANGE_A: Flange = Flange::named(&SPEC, "flange_a");
const FLANGE_B: Flange = Flange::named(&SPEC, "flange_b");
// Only a shaft with backlash has them, so they are not declared in the spec.
const ZC_FORWARD: ZeroCrossing = ZeroCrossing::nth(0);
const ZC_BACKWARD: ZeroCrossing = ZeroCrossing::nth(1);
const ZC_NAMES: [&str; 2] = ["contact_forward", "contact_backward"];

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

/// Relative distance from a contact boundary within which event iteration keeps the
/// contact state the located crossing chose (root location stops a little short).
const BOUNDARY_TOLERANCE: f64 = 1e-9;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Contact {
    Free,
    Forward,
    Backward,
}

#[derive(Clone)]
struct Shaft {
    mechanics: Mechanics,
    stiffness: f64,
    damping: f64,
    half_play: f64,
    contact: Contact,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let stiffness = ctx.scalar("k")?;
    let damping = ctx.scalar("d")?;
    let play = ctx.scalar("backlash")?;
    let mechanics =
        Mechanics { flanges: vec![FlangeDecl::new(FLANGE_A), FlangeDecl::new(FLANGE_B)], ..Default::default() };
    Ok(Box::new(Shaft { mechanics, stiffness, damping, half_play: play / 2.0, contact: Contact::Forward }))
}

impl Shaft {
    fn has_backlash(&self) -> bool {
        self.half_play > 0.0
    }

    fn contact_for(&self, twist: f64) -> Contact {
        if twist > self.half_play {
            Contact::Forward
        } else if twist < -self.half_play {
            Contact::Backward
        } else {
            Contact::Free
        }
    }

    fn torque(&self, twist: f64, rate: f64) -> f64 {
        if !self.has_backlash() {
            return self.stiffness * twist + self.damping * rate;
        }
        match self.contact {
            Contact::Free => 0.0,
            Contact::Forward => (self.stiffness * (twist - self.half_play) + self.damping * rate).max(0.0),
            Contact::Backward => (self.stiffness * (twist + self.half_play) + self.damping * rate).min(0.0),
        }
    }
}

impl Block for Shaft {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let twist = ctx.u[FLANGE_A.angle()] - ctx.u[FLANGE_B.angle()];
        let rate = ctx.u[FLANGE_A.speed()] - ctx.u[FLANGE_B.speed()];
        let torque = self.torque(twist, rate);
        let in_contact = !self.has_backlash() || self.contact != Contact::Free;
        y[TORQUE] = torque;
        y[TWIST] = twist;
        y[POWER_LOSS] = if in_contact && torque != 0.0 { self.damping * rate * rate } else { 0.0 };
        y[FLANGE_A.torque()] = -torque;
        y[FLANGE_B.torque()] = torque;
    }

    fn num_zero_crossings(&self) -> usize {
        if self.has_backlash() {
            2
        } else {
            0
        }
    }

    fn zero_crossing_direction(&self, _index: usize) -> Direction {
        Direction::Both
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        ZC_NAMES.get(index).map(|name| name.to_string())
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        let twist = ctx.u[FLANGE_A.angle()] - ctx.u[FLANGE_B.angle()];
        z[ZC_FORWARD] = twist - self.half_play;
        z[ZC_BACKWARD] = twist + self.half_play;
    }

    fn has_modes(&self) -> bool {
        self.has_backlash()
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let twist = ev.u[FLANGE_A.angle()] - ev.u[FLANGE_B.angle()];
        let near_boundary = (twist.abs() - self.half_play).abs() <= BOUNDARY_TOLERANCE * self.half_play;
        let mut next = if near_boundary { self.contact } else { self.contact_for(twist) };
        // At a located crossing the twist sits on the boundary: take the side it moves to.
        if let blocksim_engine::EventCause::ZeroCrossing { index, direction } = ev.cause {
            next = match (index, direction) {
                (ZC_FORWARD, Direction::Rising) => Contact::Forward,
                (ZC_FORWARD, _) | (ZC_BACKWARD, Direction::Rising) => Contact::Free,
                _ => Contact::Backward,
            };
        }
        if next != self.contact {
            self.contact = next;
            ev.changed(match next {
                Contact::Free => "backlash: contact lost",
                Contact::Forward => "backlash: contact (forward)",
                Contact::Backward => "backlash: contact (backward)",
            });
        }
    }
}
