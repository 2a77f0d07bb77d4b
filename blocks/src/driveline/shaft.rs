//! `shaft`: a torsional spring-damper between two flanges, optionally with backlash.

use blocksim_engine::mechanics::{FlangeDecl, MechanicalPorts, Mechanics};
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, Direction, EventCtx, ModelError, ParamKind, ParamSpec, Port,
    PortDoc, Ports,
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
        ParamSpec::required("k", ParamKind::Scalar(Some(Dim::TORSIONAL_STIFFNESS)), "stiffness (N m/rad), >= 0"),
        ParamSpec::optional("d", ParamKind::Scalar(Some(Dim::TORSIONAL_DAMPING)), "0 N*m*s/rad", "damping, >= 0"),
        ParamSpec::optional("backlash", ParamKind::Scalar(Some(Dim::ANGLE)), "0 rad", "total play (rad), >= 0"),
    ],
    inputs: &[],
    outputs: &[
        PortDoc { name: "torque", doc: "torque passed from flange_a to flange_b (N m)" },
        PortDoc { name: "twist", doc: "phi_a - phi_b (rad)" },
        PortDoc { name: "power_loss", doc: "power dissipated in the damper (W)" },
    ],
};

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
    io: MechanicalPorts,
    stiffness: f64,
    damping: f64,
    half_play: f64,
    contact: Contact,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let stiffness = ctx.scalar("k")?;
    let damping = ctx.scalar("d")?;
    let play = ctx.scalar("backlash")?;
    for (name, v) in [("k", stiffness), ("d", damping), ("backlash", play)] {
        if !(v >= 0.0 && v.is_finite()) {
            return Err(ctx.error(name, format!("`{name}` must be finite and >= 0, not {v}")));
        }
    }
    let mechanics =
        Mechanics { flanges: vec![FlangeDecl::new("flange_a"), FlangeDecl::new("flange_b")], ..Default::default() };
    let io = MechanicalPorts::new(&mechanics, 0, 3);
    Ok(Box::new(Shaft { mechanics, io, stiffness, damping, half_play: play / 2.0, contact: Contact::Forward }))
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
    fn ports(&self) -> Ports {
        self.io.ports(
            &self.mechanics,
            Vec::new(),
            vec![
                Port::output("torque").with_dim(Some(Dim::TORQUE)),
                Port::output("twist").with_dim(Some(Dim::ANGLE)),
                Port::output("power_loss").with_dim(Some(Dim::POWER)),
            ],
        )
    }

    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let twist = self.io.angle(ctx.u, 0) - self.io.angle(ctx.u, 1);
        let rate = self.io.speed(ctx.u, 0) - self.io.speed(ctx.u, 1);
        let torque = self.torque(twist, rate);
        let in_contact = !self.has_backlash() || self.contact != Contact::Free;
        y[0] = torque;
        y[1] = twist;
        y[2] = if in_contact && torque != 0.0 { self.damping * rate * rate } else { 0.0 };
        self.io.apply_torque(y, 0, -torque);
        self.io.apply_torque(y, 1, torque);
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

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        let twist = self.io.angle(ctx.u, 0) - self.io.angle(ctx.u, 1);
        z[0] = twist - self.half_play;
        z[1] = twist + self.half_play;
    }

    fn has_modes(&self) -> bool {
        self.has_backlash()
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let twist = self.io.angle(ev.u, 0) - self.io.angle(ev.u, 1);
        let near_boundary = (twist.abs() - self.half_play).abs() <= BOUNDARY_TOLERANCE * self.half_play;
        let mut next = if near_boundary { self.contact } else { self.contact_for(twist) };
        // At a located crossing the twist sits on the boundary: take the side it moves to.
        if let blocksim_engine::EventCause::ZeroCrossing { index, direction } = ev.cause {
            next = match (index, direction) {
                (0, Direction::Rising) => Contact::Forward,
                (0, _) | (1, Direction::Rising) => Contact::Free,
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
