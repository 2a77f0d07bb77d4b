//! `one_way_clutch`: a freewheel, with an optional friction clutch in parallel, locking
//! and freeing exactly at events.

use std::borrow::Cow;

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, Mechanics};
use blocksim_engine::ports::{
    Coupling, CouplingSpec, Flange, FlangeSpec, Input, Output, PortDecl, ZeroCrossing, ZeroCrossingDecl,
};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCause, EventCtx, ModelError, ParamKind,
    ParamSpec, Ports, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "one_way_clutch",
    category: "driveline",
    summary: "Freewheel (one-way clutch): locks when flange_b would turn slower than flange_a, overruns freely",
    description: "Overrun speed w_rel = w_b - w_a, never negative: flange_a drives flange_b, flange_b may \
        overrun it. Modes: overrunning (w_rel > 0: no torque, or with a friction clutch in parallel the \
        kinetic torque T = n mu_k R F against the overrun, T from b to a), locked (a rigid coupling \
        w_a = w_b of the network; its constraint torque lambda is the torque from a to b).\n\
        Events: locks when w_rel falls to zero (the network projects the speeds with angular momentum \
        conserved); frees when lambda falls through -T_s, the static capacity of the parallel clutch \
        (T_s = n mu_s R F, zero without normal force: the freewheel holds torque from a to b only, and \
        frees as soon as b would have to drive a); the normal force's zero crossings switch the \
        friction on and off. A state with w_rel < 0 cannot be reached: started in one, the block reports \
        it. As the Modelica OneWayClutch with cgeo = n R, peak = mu_s / mu_k and fn = F (its tiny \
        torque threshold of the free freewheel, eps0 mu0 cgeo fn_max, is zero here).",
    params: &[
        ParamSpec::optional(
            "engagement",
            ParamKind::Bool,
            "false",
            "whether it has a friction clutch in parallel, closed by the input normal_force",
        ),
        ParamSpec::optional("mu_k", ParamKind::Scalar(Some(Dim::DIMENSIONLESS)), "0.3", "kinetic friction coefficient")
            .bounded(Bound::Positive),
        ParamSpec::omittable(
            "mu_s",
            ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
            "static friction coefficient; left out: equal to mu_k",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional("n", ParamKind::Integer, "1", "number of friction surfaces").bounded(Bound::AtLeast(1.0)),
        ParamSpec::omittable("R", ParamKind::Scalar(Some(Dim::LENGTH)), "effective radius (needed with engagement)")
            .bounded(Bound::Positive),
    ],
    inputs: &[PortDecl::input("normal_force", "clamping force F of the parallel clutch (with engagement)")
        .dim(Dim::FORCE)
        .feedthrough()
        .optional()],
    outputs: &[
        PortDecl::output("overrun_speed", "w_rel = w_b - w_a").dim(Dim::ANGULAR_SPEED),
        PortDecl::output("torque", "torque transmitted from flange_a to flange_b").dim(Dim::TORQUE).stage(1),
        PortDecl::output("mode", "0 overrunning free, 1 overrunning with friction, 2 locked").unit(SignalUnit::NUMBER),
        PortDecl::output("power_loss", "friction power T w_rel").dim(Dim::POWER),
    ],
    flanges: &[
        FlangeSpec { name: "flange_a", doc: "driving side" },
        FlangeSpec { name: "flange_b", doc: "driven side, which may overrun" },
    ],
    couplings: &[CouplingSpec { name: "lock", doc: "w_a = w_b while locked" }],
    zero_crossings: &[
        ZeroCrossingDecl { name: "overrun", direction: Direction::Falling, doc: "overrunning: w_rel reaches zero" },
        ZeroCrossingDecl {
            name: "release",
            direction: Direction::Falling,
            doc: "locked: the torque from b to a exceeds the static capacity",
        },
        ZeroCrossingDecl {
            name: "normal_force",
            direction: Direction::Both,
            doc: "the parallel clutch opens or closes",
        },
    ],
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const NORMAL_FORCE: Input = Input::named(&SPEC, "normal_force");
const OVERRUN_SPEED: Output = Output::named(&SPEC, "overrun_speed");
const TORQUE: Output = Output::named(&SPEC, "torque");
const MODE: Output = Output::named(&SPEC, "mode");
const POWER_LOSS: Output = Output::named(&SPEC, "power_loss");
const FLANGE_A: Flange = Flange::named(&SPEC, "flange_a");
const FLANGE_B: Flange = Flange::named(&SPEC, "flange_b");
const LOCK: Coupling = Coupling::named(&SPEC, "lock");
const ZC_OVERRUN: ZeroCrossing = ZeroCrossing::named(&SPEC, "overrun");
const ZC_RELEASE: ZeroCrossing = ZeroCrossing::named(&SPEC, "release");
const ZC_FORCE: ZeroCrossing = ZeroCrossing::named(&SPEC, "normal_force");

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// w_rel > 0, no friction.
    Overrunning,
    /// w_rel > 0 against the parallel clutch's kinetic torque.
    Slipping,
    Locked,
}

#[derive(Clone)]
struct OneWayClutch {
    mechanics: Mechanics,
    engagement: bool,
    /// n mu_k R and n mu_s R: torque per newton of normal force.
    kinetic_m: f64,
    static_m: f64,
    mode: Mode,
    /// When it last freed: it does not lock again at that instant.
    released_at: f64,
    /// When its normal force last left zero (its rising crossing).
    friction_from: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let engagement = ctx.boolean("engagement")?;
    let radius_m = match (engagement, ctx.optional_scalar("R")?) {
        (true, None) => {
            return Err(ctx
                .error("engagement", "a one-way clutch with engagement needs the clutch's radius R")
                .with_help("add R = \"...\" (and mu_k, n as the lining has them)"))
        }
        (_, radius) => radius.unwrap_or(0.0),
    };
    let mu_kinetic = ctx.scalar("mu_k")?;
    let mu_static = ctx.optional_scalar("mu_s")?.unwrap_or(mu_kinetic);
    let surfaces = ctx.integer("n")? as f64;
    let mechanics = Mechanics {
        flanges: vec![FlangeDecl::new(FLANGE_A), FlangeDecl::new(FLANGE_B)],
        couplings: vec![CouplingDecl {
            engaged_at_start: false,
            switchable: true,
            ..CouplingDecl::between(LOCK, CouplingKind::Velocity, FLANGE_A, Some(FLANGE_B), 1.0)
        }],
        same_shaft: Vec::new(),
    };
    Ok(Box::new(OneWayClutch {
        mechanics,
        engagement,
        kinetic_m: surfaces * mu_kinetic * radius_m,
        static_m: surfaces * mu_static * radius_m,
        mode: Mode::Overrunning,
        released_at: f64::NAN,
        friction_from: f64::NAN,
    }))
}

impl OneWayClutch {
    fn overrun(&self, u: &[f64]) -> f64 {
        u[FLANGE_B.speed()] - u[FLANGE_A.speed()]
    }

    /// The parallel clutch's normal force; 0 without one (its input reads 0 then).
    fn force(&self, u: &[f64]) -> f64 {
        u[NORMAL_FORCE]
    }

    /// Static capacity against torque from b to a; zero without normal force.
    fn capacity(&self, u: &[f64]) -> f64 {
        self.static_m * self.force(u).max(0.0)
    }

    /// The mode its inputs call for, from `self.mode`, at an instant that is not one of its
    /// own located crossings.
    fn consistent_mode(&self, t: f64, u: &[f64]) -> Mode {
        let overrun = self.overrun(u);
        let lambda = u[LOCK.torque()];
        // Exactly zero force is no friction, except at the instant its rising crossing
        // turned the friction on: the engine fires that crossing where the force leaves
        // zero, while it still reads 0 N.
        let force = self.force(u);
        let friction_on = force > 0.0 || (force == 0.0 && self.friction_from == t);
        let slipping = if friction_on { Mode::Slipping } else { Mode::Overrunning };
        match self.mode {
            Mode::Locked if -lambda > self.capacity(u) => slipping,
            Mode::Locked => Mode::Locked,
            _ if overrun <= 0.0 && self.released_at != t => Mode::Locked,
            _ => slipping,
        }
    }
}

impl Block for OneWayClutch {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        Ports::declared(spec).without(NORMAL_FORCE, self.engagement)
    }

    fn mode_name(&self) -> Option<Cow<'_, str>> {
        Some(
            match self.mode {
                Mode::Overrunning => "overrunning",
                Mode::Slipping => "overrunning against friction",
                Mode::Locked => "locked",
            }
            .into(),
        )
    }

    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let overrun = self.overrun(ctx.u);
        // Not clamped at F = 0 while slipping: the force's own crossing ends the mode, and
        // the smooth continuation keeps the step that crosses it accurate.
        let friction = match self.mode {
            Mode::Slipping => self.kinetic_m * self.force(ctx.u),
            _ => 0.0,
        };
        let (torque, code) = match self.mode {
            Mode::Overrunning => (0.0, 0.0),
            Mode::Slipping => (-friction, 1.0),
            Mode::Locked => (ctx.u[LOCK.torque()], 2.0),
        };
        y[OVERRUN_SPEED] = overrun;
        y[TORQUE] = torque;
        y[MODE] = code;
        y[POWER_LOSS] = friction * overrun;
        // Friction against the overrun: it slows b and drags a along.
        y[FLANGE_A.torque()] = friction;
        y[FLANGE_B.torque()] = -friction;
        // Overrunning it still holds one way: an element of the gear train's shift
        // combination, not a member left free.
        LOCK.set_state(y, if self.mode == Mode::Locked { CouplingState::ENGAGED } else { CouplingState::SLIPPING });
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        // Functions that do not apply in the current mode are held constant, so that
        // round-off around zero (a locked clutch's overrun) raises no events.
        z[ZC_OVERRUN] = if self.mode == Mode::Locked { 1.0 } else { self.overrun(ctx.u) };
        z[ZC_RELEASE] = if self.mode == Mode::Locked { self.capacity(ctx.u) + ctx.u[LOCK.torque()] } else { 1.0 };
        z[ZC_FORCE] = self.force(ctx.u);
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let overrun = self.overrun(ev.u);
        if self.mode != Mode::Locked && overrun < -1e-9 * (1.0 + ev.u[FLANGE_A.speed()].abs()) {
            ev.fail(format!(
                "flange_b turns {:.6} rad/s slower than flange_a: a freewheel cannot be in that state",
                -overrun
            ));
            return;
        }
        let next = match ev.cause {
            EventCause::ZeroCrossing { index: ZC_OVERRUN, .. } => Mode::Locked,
            EventCause::ZeroCrossing { index: ZC_FORCE, direction: Direction::Rising, .. } => {
                self.friction_from = ev.t;
                if self.mode == Mode::Overrunning {
                    Mode::Slipping
                } else {
                    self.mode
                }
            }
            EventCause::ZeroCrossing { index: ZC_FORCE, direction: Direction::Falling, .. }
                if self.mode == Mode::Slipping =>
            {
                Mode::Overrunning
            }
            EventCause::ZeroCrossing { index: ZC_RELEASE, .. } => {
                self.released_at = ev.t;
                if self.force(ev.u) > 0.0 {
                    Mode::Slipping
                } else {
                    Mode::Overrunning
                }
            }
            _ => {
                let next = self.consistent_mode(ev.t, ev.u);
                if self.mode == Mode::Locked && next != Mode::Locked {
                    self.released_at = ev.t;
                }
                next
            }
        };
        if next != self.mode {
            let message = match next {
                Mode::Locked => format!("locked (overrun {:.3e} rad/s)", overrun),
                _ if self.mode == Mode::Locked && matches!(ev.cause, EventCause::ZeroCrossing { .. }) => {
                    format!("freed: the torque from b to a reached the static capacity {:.6} N m", self.capacity(ev.u))
                }
                _ if self.mode == Mode::Locked => format!(
                    "freed: torque {:.6} N m from b to a > static capacity {:.6} N m",
                    -ev.u[LOCK.torque()],
                    self.capacity(ev.u)
                ),
                Mode::Slipping => "overrunning against friction".to_string(),
                Mode::Overrunning => "overrunning".to_string(),
            };
            self.mode = next;
            ev.changed(message);
        }
    }
}
