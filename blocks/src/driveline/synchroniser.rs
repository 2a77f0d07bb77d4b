//! `synchroniser`: a two-sided cone synchroniser with a sliding sleeve, blocker rings and
//! dog clutches (seed 004, section 1.2).

use std::borrow::Cow;

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, Mechanics};
use blocksim_engine::ports::{
    Coupling, CouplingSpec, Flange, FlangeSpec, Input, Output, PortDecl, ZeroCrossing, ZeroCrossingDecl,
};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dependencies, Dim, Direction, EventCause, EventCtx, ModelError,
    ParamKind, ParamSpec, Ports, Reads, SignalUnit,
};

use super::detent::{detent_force, DetentLaw, DetentParams};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "synchroniser",
    category: "driveline",
    summary: "Two-sided cone synchroniser: sleeve with detent, blocker rings, cone friction and dog clutches",
    description: "Flanges: `shaft` (the main shaft carrying the sleeve hub), `gear_left` and `gear_right` \
        (the loose gear wheels). Slip speeds w_rel = w_shaft - w_gear on each side.\n\
        Sleeve: a translational mass m with states x (position, positive towards gear_right) and v: \
        m dv/dt = F - F_det(x) - c v, dx/dt = v, with F the actuator force and F_det the detent \
        below.\n\
        Cone (seed 004, eq. 10-15): the axial force F_a pressing the ring gives the synchronising \
        torque M_s = F_a f_s R_e / sin(alpha), alpha the cone angle; R_e = (D_s + d_s)/4 under \
        uniform wear (eq. 10-12; eq. 12 as printed has D_s - d_s, the misprint of eq. 4: eq. 10 and \
        11 give D_s + d_s) or R_e = (D_s^3 - d_s^3) / (3 (D_s^2 - d_s^2)) under uniform pressure \
        (eq. 13-15, the seed's choice and the default), or R_e = R given directly. tan(alpha) <= \
        f_s is rejected: such a cone self-locks and would not release after synchronising.\n\
        Phases (output `phase`, with `side` -1 left, +1 right, 0 in neutral):\n\
        0 neutral: the sleeve moves freely between the rings, |x| < x_ring, held by the detent.\n\
        1 synchronising: the sleeve has reached a ring (|x| = x_ring) while the speeds differ; the \
        blocker chamfers hold it there (x fixed, v = 0), and the axial force balance on the sleeve \
        gives F_a = side (F - F_det(side x_ring)). The cone applies -dir M_s to the shaft and +dir \
        M_s to the gear, with dir the sign of the slip fixed at the event that started the phase \
        (never sign(w_rel) inside the equations). With constant F_a and no other torques the slip \
        reaches zero after t_s = J_1 J_2 (w_1 - w_2) / (M_s (J_1 + J_2)) (seed 004, eq. 17; J_2 is \
        the inertia on the gear side, reflected through its gear pair), at the speed w_s = w_1 - M_s \
        t_s / J_1 (eq. 18).\n\
        2 travelling: the ring has indexed (slip zero) and the sleeve moves on freely from the ring \
        towards the dogs; no cone torque.\n\
        3 engaged: the sleeve sits at the dog engagement position |x| = x_dog and the dog clutch of \
        that side is a rigid coupling w_shaft = w_gear of the rotational network (speeds projected \
        with angular momentum conserved when it engages); its constraint torque is output.\n\
        Events: ring contact at x = +-x_ring (sleeve stopped there; synchronising if the slip is not \
        zero and F_a > 0, travelling if already synchronous, back in neutral if not pushed); the slip \
        reaching zero (ring indexes: travelling); F_a falling through zero (sleeve leaves the ring: \
        neutral); x reaching +-x_dog (engaged; the sleeve stops at the dog position); x falling back \
        through +-x_ring while travelling (neutral). Disengagement: the engaged position holds the \
        sleeve in a notch of the same detent, so pulling back with side F < -F_break (F_break the \
        detent's breakthrough force at the crest, 0 without a detent) releases the dog and the sleeve \
        travels back.\n\
        Detent (parameters detent_*): the `detent` block's law, F_det(x). Seed 004 eq. 16: \
        F_x = n_s F_y / (X - mu_b), X = (sin(alpha_b/2) - mu_b cos(alpha_b/2)) / (mu_b sin(alpha_b/2) \
        + cos(alpha_b/2)), on the flank, with a linear seated zone and crest (see `detent`). Without \
        detent_F_y there is no detent.",
    params: &[
        ParamSpec::optional("m", ParamKind::Scalar(Some(Dim::MASS)), "0.5 kg", "sleeve mass (with the fork)")
            .bounded(Bound::Positive),
        ParamSpec::optional(
            "c",
            ParamKind::Scalar(Some(Dim::DAMPING)),
            "0 N*s/m",
            "viscous damping of the sleeve motion",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::required(
            "x_ring",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "sleeve travel from neutral to the blocker ring (start of synchronisation)",
        )
        .bounded(Bound::Positive),
        ParamSpec::required(
            "x_dog",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "sleeve travel from neutral to dog engagement (end of travel), > x_ring",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "mu",
            ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
            "0.09",
            "cone friction coefficient f_s (seed 004: 0.08 to 0.1 by the oil), nonzero",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "alpha",
            ParamKind::Scalar(Some(Dim::ANGLE)),
            "7 deg",
            "cone angle, with tan(alpha) > mu, < 90 deg",
        ),
        ParamSpec::omittable("R", ParamKind::Scalar(Some(Dim::LENGTH)), "effective cone radius; or give D and d")
            .bounded(Bound::Positive),
        ParamSpec::omittable("D", ParamKind::Scalar(Some(Dim::LENGTH)), "outer cone diameter D_s (with d)")
            .bounded(Bound::Positive),
        ParamSpec::omittable("d", ParamKind::Scalar(Some(Dim::LENGTH)), "inner cone diameter d_s (with D)")
            .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "pressure",
            ParamKind::Text { choices: &["uniform_pressure", "uniform_wear"] },
            "uniform_pressure",
            "pressure distribution on the cone that gives R_e from D and d",
        ),
        ParamSpec::optional(
            "initial",
            ParamKind::Text { choices: &["neutral", "left", "right"] },
            "neutral",
            "sleeve position at the start: neutral (x = 0) or engaged on one side (x = -+x_dog)",
        ),
        ParamSpec::optional(
            "detent_F_y",
            ParamKind::Scalar(Some(Dim::FORCE)),
            "0 N",
            "detent spring force on each ball; 0: no detent",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional("detent_k_y", ParamKind::Scalar(Some(Dim::STIFFNESS)), "0 N/m", "detent spring rate")
            .bounded(Bound::NonNegative),
        ParamSpec::optional("detent_n_s", ParamKind::Integer, "3", "number of detents").bounded(Bound::AtLeast(1.0)),
        ParamSpec::optional(
            "detent_alpha_b",
            ParamKind::Scalar(Some(Dim::ANGLE)),
            "90 deg",
            "detent groove flank angle",
        ),
        ParamSpec::optional(
            "detent_mu_b",
            ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
            "0.1",
            "detent ball friction coefficient",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::omittable(
            "detent_travel",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "sleeve travel to the detent crest x_d; left out or 0: x_ring / 2",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::omittable(
            "detent_contact",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "detent seated zone and crest width x_c, < x_d; left out or 0: x_d / 20",
        )
        .bounded(Bound::NonNegative),
    ],
    inputs: &[PortDecl::input("force", "actuator (fork) force on the sleeve F, positive towards gear_right")
        .dim(Dim::FORCE)
        .feedthrough()],
    outputs: &[
        PortDecl::output("position", "sleeve position x").dim(Dim::LENGTH),
        PortDecl::output("velocity", "sleeve velocity v").dim(Dim::SPEED),
        PortDecl::output("phase", "0 neutral, 1 synchronising (blocked at the ring), 2 travelling, 3 engaged")
            .unit(SignalUnit::NUMBER),
        PortDecl::output("side", "-1 left, +1 right (ring or dog the phase refers to), 0 in neutral")
            .unit(SignalUnit::NUMBER),
        PortDecl::output("axial_force", "axial force on the cone F_a while synchronising, else 0").dim(Dim::FORCE),
        PortDecl::output("cone_torque", "torque the cone applies to the gear being synchronised").dim(Dim::TORQUE),
        PortDecl::output("slip_left", "w_shaft - w_gear_left").dim(Dim::ANGULAR_SPEED),
        PortDecl::output("slip_right", "w_shaft - w_gear_right").dim(Dim::ANGULAR_SPEED),
        PortDecl::output("dog_torque", "torque the engaged dog passes from the shaft to its gear, else 0")
            .dim(Dim::TORQUE)
            .stage(1),
        PortDecl::output("power_loss", "cone friction power M_s |w_rel|").dim(Dim::POWER),
        PortDecl::output("detent_force", "force of the detent on the sleeve, -F_det(x)").dim(Dim::FORCE),
    ],
    flanges: &[
        FlangeSpec { name: "shaft", doc: "the shaft that carries the hub and sleeve" },
        FlangeSpec { name: "gear_left", doc: "the idler gear on the left" },
        FlangeSpec { name: "gear_right", doc: "the idler gear on the right" },
    ],
    couplings: &[
        CouplingSpec { name: "dog_left", doc: "w_shaft = w_gear_left while engaged left" },
        CouplingSpec { name: "dog_right", doc: "w_shaft = w_gear_right while engaged right" },
    ],
    zero_crossings: &[
        ZeroCrossingDecl {
            name: "ring_right",
            direction: Direction::Rising,
            doc: "neutral: the sleeve reaches the right ring",
        },
        ZeroCrossingDecl {
            name: "ring_left",
            direction: Direction::Rising,
            doc: "neutral: the sleeve reaches the left ring",
        },
        ZeroCrossingDecl {
            name: "synchronised",
            direction: Direction::Falling,
            doc: "synchronising: the slip reaches zero",
        },
        ZeroCrossingDecl {
            name: "axial_force",
            direction: Direction::Falling,
            doc: "synchronising: the axial force on the cone falls to zero",
        },
        ZeroCrossingDecl { name: "dog", direction: Direction::Rising, doc: "travelling: the sleeve reaches the dogs" },
        ZeroCrossingDecl {
            name: "back",
            direction: Direction::Falling,
            doc: "travelling: the sleeve falls back past the ring",
        },
        ZeroCrossingDecl {
            name: "release",
            direction: Direction::Falling,
            doc: "engaged: the pull exceeds what holds the dog in",
        },
    ],
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const DETENT_PARAMS: DetentParams = DetentParams {
    preload: "detent_F_y",
    rate: "detent_k_y",
    balls: "detent_n_s",
    angle: "detent_alpha_b",
    mu: "detent_mu_b",
    travel: "detent_travel",
    contact: "detent_contact",
};

const FORCE: Input = Input::named(&SPEC, "force");
const POSITION: Output = Output::named(&SPEC, "position");
const VELOCITY: Output = Output::named(&SPEC, "velocity");
const PHASE: Output = Output::named(&SPEC, "phase");
const SIDE: Output = Output::named(&SPEC, "side");
const AXIAL_FORCE: Output = Output::named(&SPEC, "axial_force");
const CONE_TORQUE: Output = Output::named(&SPEC, "cone_torque");
const SLIP_LEFT: Output = Output::named(&SPEC, "slip_left");
const SLIP_RIGHT: Output = Output::named(&SPEC, "slip_right");
const DOG_TORQUE: Output = Output::named(&SPEC, "dog_torque");
const POWER_LOSS: Output = Output::named(&SPEC, "power_loss");
const DETENT_FORCE: Output = Output::named(&SPEC, "detent_force");
const SHAFT: Flange = Flange::named(&SPEC, "shaft");
const GEAR_LEFT: Flange = Flange::named(&SPEC, "gear_left");
const GEAR_RIGHT: Flange = Flange::named(&SPEC, "gear_right");
const DOG_LEFT: Coupling = Coupling::named(&SPEC, "dog_left");
const DOG_RIGHT: Coupling = Coupling::named(&SPEC, "dog_right");

/// Sides are -1 (left) and +1 (right), so that `side * x` is the travel towards that side.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Neutral,
    /// At the ring of `side`, slipping with `w_shaft - w_gear` of sign `dir`.
    Synchronising {
        side: f64,
        dir: f64,
    },
    Travelling {
        side: f64,
    },
    Engaged {
        side: f64,
    },
}

const ZC_RING_RIGHT: ZeroCrossing = ZeroCrossing::named(&SPEC, "ring_right");
const ZC_RING_LEFT: ZeroCrossing = ZeroCrossing::named(&SPEC, "ring_left");
const ZC_SYNCHRONISED: ZeroCrossing = ZeroCrossing::named(&SPEC, "synchronised");
const ZC_AXIAL_FORCE: ZeroCrossing = ZeroCrossing::named(&SPEC, "axial_force");
const ZC_DOG: ZeroCrossing = ZeroCrossing::named(&SPEC, "dog");
const ZC_BACK: ZeroCrossing = ZeroCrossing::named(&SPEC, "back");
const ZC_RELEASE: ZeroCrossing = ZeroCrossing::named(&SPEC, "release");

/// Slip speeds this small, relative to the shaft speeds, count as zero when the sleeve
/// reaches a ring of a gear already turning with the shaft.
const ZERO_SLIP_TOLERANCE: f64 = 1e-12;

#[derive(Clone)]
struct Synchroniser {
    mechanics: Mechanics,
    mass_kg: f64,
    damping_n_s_m: f64,
    ring_m: f64,
    dog_m: f64,
    /// M_s / F_a = f_s R_e / sin(alpha) (m).
    torque_per_force_m: f64,
    detent: Option<DetentLaw>,
    /// Pull that releases an engaged dog (N): the detent's breakthrough force.
    release_force_n: f64,
    phase: Phase,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let mass_kg = ctx.scalar("m")?;
    let damping_n_s_m = ctx.scalar("c")?;
    let ring_m = ctx.scalar("x_ring")?;
    let dog_m = ctx.scalar("x_dog")?;
    if dog_m <= ring_m {
        return Err(ctx.error(
            "x_dog",
            format!("the dogs engage beyond the ring: x_dog must exceed x_ring = {ring_m} m, not {dog_m} m"),
        ));
    }
    let mu = ctx.scalar("mu")?;
    if mu == 0.0 {
        let why = format!("mu = 0: block `{}` has a cone without friction, which cannot synchronise", ctx.block_name);
        return Err(ctx
            .error("mu", why)
            .with_help("give the cone's friction coefficient f_s (seed 004: 0.08 to 0.1 by the oil)"));
    }
    let alpha = ctx.scalar("alpha")?;
    if !(alpha > 0.0 && alpha < std::f64::consts::FRAC_PI_2) {
        return Err(
            ctx.error("alpha", format!("the cone angle must lie between 0 and 90 deg, not {} deg", alpha.to_degrees()))
        );
    }
    if alpha.tan() <= mu {
        return Err(ctx.error(
            "alpha",
            format!(
                "tan(alpha) = {:.4} <= mu = {mu}: the cone would self-lock and the ring not release after \
                 synchronising; use a larger cone angle or a smaller friction coefficient",
                alpha.tan()
            ),
        ));
    }
    let radius_m = cone_radius(ctx)?;
    let detent = if ctx.scalar("detent_F_y")? == 0.0 {
        None
    } else {
        Some(DetentLaw::from_params(ctx, &DETENT_PARAMS, ring_m / 2.0)?)
    };
    let release_force_n = detent.as_ref().map_or(0.0, DetentLaw::breakthrough_force);
    let initial = ctx.text("initial")?;
    let phase = match initial {
        "left" => Phase::Engaged { side: -1.0 },
        "right" => Phase::Engaged { side: 1.0 },
        _ => Phase::Neutral,
    };
    let dog = |coupling: Coupling, gear: Flange| CouplingDecl {
        engaged_at_start: initial == coupling.name().trim_start_matches("dog_"),
        switchable: true,
        ..CouplingDecl::between(coupling, CouplingKind::Velocity, SHAFT, Some(gear), 1.0)
    };
    let mechanics = Mechanics {
        flanges: vec![FlangeDecl::new(SHAFT), FlangeDecl::new(GEAR_LEFT), FlangeDecl::new(GEAR_RIGHT)],
        couplings: vec![dog(DOG_LEFT, GEAR_LEFT), dog(DOG_RIGHT, GEAR_RIGHT)],
        same_shaft: Vec::new(),
    };
    Ok(Box::new(Synchroniser {
        mechanics,
        mass_kg,
        damping_n_s_m,
        ring_m,
        dog_m,
        torque_per_force_m: mu * radius_m / alpha.sin(),
        detent,
        release_force_n,
        phase,
    }))
}

/// R_e of seed 004 eq. 12 or 15, or R itself.
fn cone_radius(ctx: &BuildCtx) -> Result<f64, ModelError> {
    let radius = ctx.optional_scalar("R")?;
    let (outer, inner) = (ctx.optional_scalar("D")?, ctx.optional_scalar("d")?);
    match (radius, outer.is_some() || inner.is_some()) {
        (Some(_), true) => Err(ctx.error("R", "give either the cone radius R or the diameters D and d, not both")),
        (None, false) => Err(ctx.error("R", "the synchroniser needs its cone size: give R, or D and d")),
        (Some(radius), false) => Ok(radius),
        (None, true) => {
            let (outer, inner) = (outer.unwrap_or(0.0), inner.unwrap_or(0.0));
            if outer <= inner {
                return Err(ctx.error("D", format!("the cone needs D > d, not D = {outer} m, d = {inner} m")));
            }
            Ok(match ctx.text("pressure")? {
                "uniform_wear" => (outer + inner) / 4.0,
                _ => (outer.powi(3) - inner.powi(3)) / (3.0 * (outer * outer - inner * inner)),
            })
        }
    }
}

fn sign_of(v: f64) -> f64 {
    if v < 0.0 {
        -1.0
    } else {
        1.0
    }
}

fn side_name(side: f64) -> &'static str {
    if side < 0.0 {
        "left"
    } else {
        "right"
    }
}

impl Synchroniser {
    fn gear_flange(side: f64) -> Flange {
        if side < 0.0 {
            GEAR_LEFT
        } else {
            GEAR_RIGHT
        }
    }

    fn dog_coupling(side: f64) -> Coupling {
        if side < 0.0 {
            DOG_LEFT
        } else {
            DOG_RIGHT
        }
    }

    fn slip(&self, u: &[f64], side: f64) -> f64 {
        u[SHAFT.speed()] - u[Self::gear_flange(side).speed()]
    }

    fn is_zero_slip(&self, u: &[f64], side: f64) -> bool {
        let scale = 1.0 + u[SHAFT.speed()].abs() + u[Self::gear_flange(side).speed()].abs();
        self.slip(u, side).abs() <= ZERO_SLIP_TOLERANCE * scale
    }

    fn detent_force(&self, x: f64) -> f64 {
        self.detent.as_ref().map_or(0.0, |law| detent_force(law, x))
    }

    /// Axial force the sleeve, held at the ring of `side`, presses it with.
    fn axial_force(&self, force: f64, side: f64) -> f64 {
        side * (force - self.detent_force(side * self.ring_m))
    }

    /// How hard the sleeve is pulled out of the engaged position of `side` beyond what
    /// the notch holds: negative releases.
    fn engagement_margin(&self, force: f64, side: f64) -> f64 {
        side * force + self.release_force_n
    }

    /// The phase on reaching the ring of `side` (the sleeve is stopped there).
    fn at_ring(&self, u: &[f64], side: f64) -> Phase {
        if self.axial_force(u[FORCE], side) <= 0.0 {
            Phase::Neutral
        } else if self.is_zero_slip(u, side) {
            Phase::Travelling { side }
        } else {
            Phase::Synchronising { side, dir: sign_of(self.slip(u, side)) }
        }
    }

    /// The phase the states and inputs call for from the current one, at an instant that
    /// is not a located crossing of its own (event iteration, the start).
    fn consistent_phase(&self, x: f64, u: &[f64]) -> Phase {
        let force = u[FORCE];
        match self.phase {
            Phase::Neutral => {
                for side in [1.0, -1.0] {
                    if side * x >= self.ring_m && self.axial_force(force, side) > 0.0 {
                        return self.at_ring(u, side);
                    }
                }
                Phase::Neutral
            }
            Phase::Synchronising { side, .. } if self.axial_force(force, side) <= 0.0 => Phase::Neutral,
            Phase::Synchronising { side, dir } if dir * self.slip(u, side) <= 0.0 => Phase::Travelling { side },
            Phase::Travelling { side } if side * x >= self.dog_m && self.engagement_margin(force, side) >= 0.0 => {
                Phase::Engaged { side }
            }
            // Behind the ring only counts while nothing pushes the sleeve on: just
            // synchronised it sits at the ring, where round-off of the held position (an
            // implicit solver's Newton update) may put it a hair behind.
            Phase::Travelling { side } if side * x < self.ring_m && self.axial_force(force, side) <= 0.0 => {
                Phase::Neutral
            }
            Phase::Engaged { side } if self.engagement_margin(force, side) < 0.0 => Phase::Travelling { side },
            p => p,
        }
    }

    fn phase_code(&self) -> (f64, f64) {
        match self.phase {
            Phase::Neutral => (0.0, 0.0),
            Phase::Synchronising { side, .. } => (1.0, side),
            Phase::Travelling { side } => (2.0, side),
            Phase::Engaged { side } => (3.0, side),
        }
    }
}

impl Block for Synchroniser {
    fn mode_name(&self) -> Option<Cow<'_, str>> {
        let left = |side: f64| side < 0.0;
        Some(
            match self.phase {
                Phase::Neutral => "neutral",
                Phase::Synchronising { side, .. } if left(side) => "synchronising left",
                Phase::Synchronising { .. } => "synchronising right",
                Phase::Travelling { side } if left(side) => "travelling left",
                Phase::Travelling { .. } => "travelling right",
                Phase::Engaged { side } if left(side) => "engaged left",
                Phase::Engaged { .. } => "engaged right",
            }
            .into(),
        )
    }

    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn num_states(&self) -> usize {
        2
    }

    fn state_names(&self) -> Vec<String> {
        vec!["x".into(), "v".into()]
    }

    fn initial_states(&self, x0: &mut [f64]) {
        x0[0] = match self.phase {
            Phase::Engaged { side } => side * self.dog_m,
            _ => 0.0,
        };
        x0[1] = 0.0;
    }

    fn output_reads(&self, ports: &Ports) -> Option<Vec<Vec<usize>>> {
        // The sleeve's position, velocity and phase come from its states and mode: a shift
        // fork that reads them and pushes the sleeve closes no algebraic loop.
        let (shaft, left, right) = (SHAFT.speed(), GEAR_LEFT.speed(), GEAR_RIGHT.speed());
        Some(ports.output_reads(&[
            (POSITION, &[]),
            (VELOCITY, &[]),
            (PHASE, &[]),
            (SIDE, &[]),
            (SLIP_LEFT, &[shaft, left]),
            (SLIP_RIGHT, &[shaft, right]),
            (DETENT_FORCE, &[]),
        ]))
    }

    /// In each phase, what `outputs` and `derivatives` below compute from: the cone's
    /// outputs read the shift force (and its slip, for the power) only while it
    /// synchronises, the dog torque the network's only while engaged, and the sleeve's
    /// motion the force, position and velocity only while it moves.
    fn mode_dependencies(&self, ports: &Ports) -> Option<Dependencies> {
        let (force, shaft) = (FORCE.index(), SHAFT.speed().index());
        let reads = |states: &[usize], inputs: &[usize]| Reads { states: states.to_vec(), inputs: inputs.to_vec() };
        let mut outputs = vec![Reads::default(); ports.outputs.len()];
        outputs[POSITION.index()] = reads(&[0], &[]);
        outputs[VELOCITY.index()] = reads(&[1], &[]);
        outputs[DETENT_FORCE.index()] = reads(&[0], &[]);
        outputs[SLIP_LEFT.index()] = reads(&[], &[shaft, GEAR_LEFT.speed().index()]);
        outputs[SLIP_RIGHT.index()] = reads(&[], &[shaft, GEAR_RIGHT.speed().index()]);
        let moving = match self.phase {
            Phase::Synchronising { side, .. } => {
                let gear = Self::gear_flange(side);
                for o in [AXIAL_FORCE, CONE_TORQUE, SHAFT.torque(), gear.torque()] {
                    outputs[o.index()] = reads(&[], &[force]);
                }
                outputs[POWER_LOSS.index()] = reads(&[], &[force, shaft, gear.speed().index()]);
                false
            }
            Phase::Engaged { side } => {
                outputs[DOG_TORQUE.index()] = reads(&[], &[Self::dog_coupling(side).torque().index()]);
                false
            }
            Phase::Neutral | Phase::Travelling { .. } => true,
        };
        let derivatives =
            if moving { vec![reads(&[1], &[]), reads(&[0, 1], &[force])] } else { vec![Reads::default(); 2] };
        Some(Dependencies::from_lists(outputs, derivatives))
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let force = ctx.u[FORCE];
        let (phase, side) = self.phase_code();
        let (axial, cone_torque, loss) = match self.phase {
            Phase::Synchronising { side, dir } => {
                let axial = self.axial_force(force, side).max(0.0);
                let torque = self.torque_per_force_m * axial;
                (axial, dir * torque, torque * self.slip(ctx.u, side).abs())
            }
            _ => (0.0, 0.0, 0.0),
        };
        let dog_torque = match self.phase {
            Phase::Engaged { side } => ctx.u[Self::dog_coupling(side).torque()],
            _ => 0.0,
        };
        y[POSITION] = ctx.x[0];
        y[VELOCITY] = ctx.x[1];
        y[PHASE] = phase;
        y[SIDE] = side;
        y[AXIAL_FORCE] = axial;
        y[CONE_TORQUE] = cone_torque;
        y[SLIP_LEFT] = self.slip(ctx.u, -1.0);
        y[SLIP_RIGHT] = self.slip(ctx.u, 1.0);
        y[DOG_TORQUE] = dog_torque;
        y[POWER_LOSS] = loss;
        y[DETENT_FORCE] = -self.detent_force(ctx.x[0]);
        // The cone torque acts on the gear of the synchronising side only.
        let (left, right) = if side < 0.0 { (cone_torque, 0.0) } else { (0.0, cone_torque) };
        y[SHAFT.torque()] = -cone_torque;
        y[GEAR_LEFT.torque()] = left;
        y[GEAR_RIGHT.torque()] = right;
        for (dog, dog_side) in [(DOG_LEFT, -1.0), (DOG_RIGHT, 1.0)] {
            let engaged = self.phase == Phase::Engaged { side: dog_side };
            dog.set_state(y, CouplingState::engaged_if(engaged));
        }
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        match self.phase {
            Phase::Neutral | Phase::Travelling { .. } => {
                let (x, v) = (ctx.x[0], ctx.x[1]);
                dx[0] = v;
                dx[1] = (ctx.u[FORCE] - self.detent_force(x) - self.damping_n_s_m * v) / self.mass_kg;
            }
            // Held by the blocker ring or the dogs.
            Phase::Synchronising { .. } | Phase::Engaged { .. } => {
                dx[0] = 0.0;
                dx[1] = 0.0;
            }
        }
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        let (x, force) = (ctx.x[0], ctx.u[FORCE]);
        // Functions that do not apply in the current phase are held at a constant on their
        // quiet side, so that round-off around a held position raises no events.
        z.iter_mut().for_each(|v| *v = 1.0);
        z[ZC_RING_RIGHT] = -1.0;
        z[ZC_RING_LEFT] = -1.0;
        z[ZC_DOG] = -1.0;
        match self.phase {
            Phase::Neutral => {
                z[ZC_RING_RIGHT] = x - self.ring_m;
                z[ZC_RING_LEFT] = -x - self.ring_m;
            }
            Phase::Synchronising { side, dir } => {
                z[ZC_SYNCHRONISED] = dir * self.slip(ctx.u, side);
                z[ZC_AXIAL_FORCE] = self.axial_force(force, side);
            }
            Phase::Travelling { side } => {
                z[ZC_DOG] = side * x - self.dog_m;
                z[ZC_BACK] = side * x - self.ring_m;
            }
            Phase::Engaged { side } => z[ZC_RELEASE] = self.engagement_margin(force, side),
        }
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let force = ev.u[FORCE];
        let next = match (ev.cause, self.phase) {
            (EventCause::ZeroCrossing { index: ZC_RING_RIGHT, .. }, Phase::Neutral) => self.reach_ring(ev, 1.0),
            (EventCause::ZeroCrossing { index: ZC_RING_LEFT, .. }, Phase::Neutral) => self.reach_ring(ev, -1.0),
            (EventCause::ZeroCrossing { index: ZC_SYNCHRONISED, .. }, Phase::Synchronising { side, .. }) => {
                Phase::Travelling { side }
            }
            (EventCause::ZeroCrossing { index: ZC_AXIAL_FORCE, .. }, Phase::Synchronising { .. }) => Phase::Neutral,
            (EventCause::ZeroCrossing { index: ZC_DOG, .. }, Phase::Travelling { side }) => {
                if self.engagement_margin(force, side) < 0.0 {
                    // Arrived by momentum while pulled back: it stops at the end of travel.
                    ev.x[0] = side * self.dog_m;
                    ev.x[1] = 0.0;
                    ev.changed(format!("sleeve stopped at the {} end of travel", side_name(side)));
                    self.phase
                } else {
                    Phase::Engaged { side }
                }
            }
            (EventCause::ZeroCrossing { index: ZC_BACK, .. }, Phase::Travelling { .. }) => Phase::Neutral,
            (EventCause::ZeroCrossing { index: ZC_RELEASE, .. }, Phase::Engaged { side }) => Phase::Travelling { side },
            _ => {
                let next = self.consistent_phase(ev.x[0], ev.u);
                if let (Phase::Neutral, Phase::Synchronising { side, .. } | Phase::Travelling { side }) =
                    (self.phase, next)
                {
                    // Reached (or started at) a ring outside a located crossing.
                    return self.settle_at_ring(ev, side, next);
                }
                next
            }
        };
        self.enter(ev, next);
    }
}

impl Synchroniser {
    /// The sleeve reaches the ring of `side` at a located crossing: it stops there.
    fn reach_ring(&self, ev: &mut EventCtx, side: f64) -> Phase {
        let next = self.at_ring(ev.u, side);
        ev.x[0] = side * self.ring_m;
        ev.x[1] = 0.0;
        if next == Phase::Neutral {
            ev.changed(format!("sleeve stopped at the {} ring without axial force", side_name(side)));
        }
        next
    }

    fn settle_at_ring(&mut self, ev: &mut EventCtx, side: f64, next: Phase) {
        ev.x[0] = side * self.ring_m;
        ev.x[1] = 0.0;
        self.enter(ev, next);
    }

    /// Change to phase `next` (if it differs), placing the sleeve where that phase holds
    /// it, and log why.
    fn enter(&mut self, ev: &mut EventCtx, next: Phase) {
        if next == self.phase {
            return;
        }
        let force = ev.u[FORCE];
        let message = match (self.phase, next) {
            (_, Phase::Synchronising { side, .. }) => format!(
                "synchronising {}: sleeve at the ring, slip {:.6} rad/s, axial force {:.6} N, cone torque {:.6} N m",
                side_name(side),
                self.slip(ev.u, side),
                self.axial_force(force, side),
                self.torque_per_force_m * self.axial_force(force, side)
            ),
            (Phase::Synchronising { side, .. }, Phase::Travelling { .. }) => format!(
                "synchronised {} (slip {:.3e} rad/s): ring indexed, sleeve travels to the dogs",
                side_name(side),
                self.slip(ev.u, side)
            ),
            (Phase::Neutral, Phase::Travelling { side }) => {
                format!("sleeve at the {} ring with the speeds already equal: travels to the dogs", side_name(side))
            }
            (Phase::Engaged { side }, Phase::Travelling { .. }) => format!(
                "{} dog released: pull {:.6} N beyond the notch's {:.6} N",
                side_name(side),
                -side * force,
                self.release_force_n
            ),
            (_, Phase::Travelling { side }) => format!("sleeve travelling towards the {} dogs", side_name(side)),
            (_, Phase::Engaged { side }) => format!(
                "{} dog engaged (slip {:.3e} rad/s before the network's projection)",
                side_name(side),
                self.slip(ev.u, side)
            ),
            (Phase::Synchronising { side, .. }, Phase::Neutral) => {
                format!("sleeve leaves the {} ring (no axial force): neutral", side_name(side))
            }
            (_, Phase::Neutral) => "sleeve back in neutral".to_string(),
        };
        // Where the sleeve is held (at a ring or the dogs) it is put exactly there, at rest.
        if let Phase::Engaged { side } = next {
            ev.x[0] = side * self.dog_m;
            ev.x[1] = 0.0;
        }
        if let (Phase::Synchronising { .. }, Phase::Neutral) = (self.phase, next) {
            ev.x[1] = 0.0;
        }
        self.phase = next;
        ev.changed(message);
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{assert_mode_dependencies_hold, assert_output_reads_hold, run};
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ModelErrorKind;

    /// A shaft and one gear wheel on the right (an idler on the left), the fork force
    /// from `force`; `sync` parameters appended.
    fn model(force: &str, sync: &str) -> String {
        format!(
            r#"
            [simulation]
            stop_time = "1 s"
            solver = {{ method = "dopri5", rtol = 1e-10, atol = 1e-12 }}
            output = {{ step = "5 ms" }}
            [blocks.shaft]
            type = "inertia"
            J = "0.2 kg*m^2"
            w0 = "100 rad/s"
            [blocks.gear]
            type = "inertia"
            J = "0.05 kg*m^2"
            w0 = "40 rad/s"
            [blocks.idler]
            type = "inertia"
            J = "0.01 kg*m^2"
            w0 = "100 rad/s"
            [blocks.sync]
            type = "synchroniser"
            x_ring = "2 mm"
            x_dog = "5 mm"
            R = "50 mm"
            {sync}
            [blocks.force]
            {force}
            [connections]
            c = ["shaft.flange -- sync.shaft", "sync.gear_right -- gear.flange", "sync.gear_left -- idler.flange",
                 "force.out -> sync.force"]
        "#
        )
    }

    fn last(mem: &blocksim_engine::MemorySink, name: &str) -> f64 {
        mem.rows.last().unwrap()[mem.column(name).unwrap_or_else(|| panic!("no {name}"))]
    }

    #[test]
    fn synchronises_in_the_time_of_eq_17_and_engages_the_dog() {
        let (mem, events) = run(&model("type = \"constant\"\nvalue = \"300 N\"", ""));
        let torque = 300.0 * 0.09 * 0.05 / 7f64.to_radians().sin();
        let t_s = 0.2 * 0.05 * 60.0 / (torque * 0.25);
        let at =
            |what: &str| events.iter().find(|e| e.message.starts_with(what)).unwrap_or_else(|| panic!("{events:?}")).t;
        let measured = at("synchronised right") - at("synchronising right");
        assert!((measured - t_s).abs() < 1e-9 * t_s, "t_s {measured} vs {t_s}");
        assert!(at("right dog engaged") > at("synchronised right"));
        // Speed after synchronisation, eq. 18 (the shaft is the faster body here).
        let w_s = 100.0 - torque * t_s / 0.2;
        assert!((last(&mem, "shaft.w") - w_s).abs() < 1e-9 && (last(&mem, "gear.w") - w_s).abs() < 1e-9);
        assert_eq!(last(&mem, "sync.phase"), 3.0);
        assert_eq!(last(&mem, "sync.position"), 5e-3);
        assert_eq!(last(&mem, "sync.dog_torque"), 0.0, "nothing to transmit");
    }

    #[test]
    fn the_detent_holds_neutral_against_a_small_force() {
        // Breakthrough force 3 * 50 / (0.9/1.1 - 0.1) = 208.9 N > 150 N.
        let (mem, events) =
            run(&model("type = \"constant\"\nvalue = \"150 N\"", "detent_F_y = \"50 N\"\nc = \"50 N*s/m\""));
        assert!(events.iter().all(|e| e.block != "sync"), "{events:?}");
        let x = last(&mem, "sync.position");
        assert!(x > 0.0 && x < 1e-3, "held in the groove at {x}");
        assert!((last(&mem, "sync.detent_force") + 150.0).abs() < 1e-6, "force balance");
        assert_eq!(last(&mem, "sync.phase"), 0.0);
    }

    #[test]
    fn starts_engaged_and_releases_on_a_pull_beyond_the_detent() {
        let force = "type = \"step\"\ntime = \"0.5 s\"\ninitial = \"0 N\"\nfinal = \"-250 N\"";
        let (mem, events) = run(&model(force, "initial = \"right\"\ndetent_F_y = \"50 N\""));
        let release = events.iter().find(|e| e.message.starts_with("right dog released")).expect("released");
        assert!((release.t - 0.5).abs() < 1e-12);
        // Engaged at the start: the network locks the speeds together with momentum
        // conserved, (0.2 * 100 + 0.05 * 40) / 0.25 = 88 rad/s.
        let k = mem.column("shaft.w").unwrap();
        assert!((mem.rows[0][k] - 88.0).abs() < 1e-12, "{}", mem.rows[0][k]);
        assert_eq!(mem.rows[0][mem.column("sync.phase").unwrap()], 3.0);
        // The pull carries the sleeve on to the left ring (idler at 100 rad/s) and dog.
        assert!(events.iter().any(|e| e.message.starts_with("synchronising left")), "{events:?}");
        assert_eq!(last(&mem, "sync.phase"), 3.0);
        assert_eq!(last(&mem, "sync.side"), -1.0);
        assert_eq!(last(&mem, "sync.position"), -5e-3);
    }

    #[test]
    fn bad_parameters_are_explained() {
        let message = |params: &str| match build_block(&TYPE, params) {
            Ok(_) => panic!("accepted {params}"),
            Err(e) => e.message.clone(),
        };
        let m = message("x_ring = \"3 mm\"\nx_dog = \"2 mm\"\nR = \"50 mm\"");
        assert!(m.contains("x_dog must exceed x_ring"), "{m}");
        let m = message("x_ring = \"2 mm\"\nx_dog = \"5 mm\"\nR = \"50 mm\"\nalpha = \"3 deg\"");
        assert!(m.contains("self-lock"), "{m}");
        let m = message("x_ring = \"2 mm\"\nx_dog = \"5 mm\"\nR = \"50 mm\"\nD = \"100 mm\"\nd = \"90 mm\"");
        assert!(m.contains("not both"), "{m}");
        let m = message("x_ring = \"2 mm\"\nx_dog = \"5 mm\"");
        assert!(m.contains("cone size"), "{m}");
        let m = message(
            "x_ring = \"2 mm\"\nx_dog = \"5 mm\"\nR = \"50 mm\"\ndetent_F_y = \"50 N\"\ndetent_alpha_b = \"10 deg\"",
        );
        assert!(m.contains("self-locking"), "{m}");
    }

    #[test]
    fn bounded_parameters_are_refused_where_written() {
        // The bounds of the spec, checked before the constructor, at the value's place.
        for (params, message, line) in [
            (
                "x_ring = \"2 mm\"\nx_dog = \"5 mm\"\nR = \"-50 mm\"",
                "parameter `R` of block `test` must be > 0, not -0.05",
                3,
            ),
            (
                "x_ring = \"2 mm\"\nx_dog = \"5 mm\"\nD = \"100 mm\"\nd = \"-1 mm\"",
                "`d` of block `test` must be >= 0, not -0.001",
                4,
            ),
            (
                "x_ring = \"2 mm\"\nx_dog = \"5 mm\"\nR = \"50 mm\"\nmu = -0.1",
                "`mu` of block `test` must be >= 0, not -0.1",
                4,
            ),
            (
                "m = \"inf\"\nx_ring = \"2 mm\"\nx_dog = \"5 mm\"\nR = \"50 mm\"",
                "`m` of block `test` must be > 0, not inf",
                1,
            ),
            (
                "x_ring = \"2 mm\"\nx_dog = \"5 mm\"\nR = \"50 mm\"\ndetent_n_s = 0",
                "`detent_n_s` of block `test` must be >= 1, not 0",
                4,
            ),
        ] {
            let Err(e) = build_block(&TYPE, params) else { panic!("accepted {params}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue, "{params}");
            assert!(e.message.contains(message), "{params}: {}", e.message);
            let at = e.location.clone().unwrap_or_default();
            assert!(at.starts_with(&format!("<test>:{line}:")), "{params}: at {at}");
        }
        // A written 0 still means what the docs say: no detent, default travel and width.
        build_block(&TYPE, "x_ring = \"2 mm\"\nx_dog = \"5 mm\"\nR = \"50 mm\"\ndetent_F_y = 0")
            .unwrap_or_else(|e| panic!("{}", e.message));
        build_block(
            &TYPE,
            "x_ring = \"2 mm\"\nx_dog = \"5 mm\"\nR = \"50 mm\"\ndetent_F_y = \"50 N\"\ndetent_travel = 0\ndetent_contact = 0",
        )
        .unwrap_or_else(|e| panic!("{}", e.message));
    }

    #[test]
    fn outputs_and_derivatives_read_what_they_declare_in_every_phase() {
        let mut block = build_block(&TYPE, "x_ring = \"2 mm\"\nx_dog = \"5 mm\"\nR = \"50 mm\"")
            .unwrap_or_else(|e| panic!("{}", e.message));
        let slots = SPEC.slots();
        let mut phases = std::collections::BTreeSet::new();
        // Mode checks at these sleeve positions, forces and slips bring it to each phase.
        for (x, force, slip) in [
            (0.0, 0.0, 10.0),
            (2e-3, 100.0, 10.0),
            (3e-3, 100.0, 0.0),
            (5e-3, 100.0, 0.0),
            (-2e-3, -100.0, -10.0),
            (-5e-3, -100.0, 0.0),
        ] {
            let mut u = vec![0.0; slots.inputs];
            u[FORCE] = force;
            u[SHAFT.speed()] = 100.0;
            u[GEAR_LEFT.speed()] = 100.0 - slip;
            u[GEAR_RIGHT.speed()] = 100.0 - slip;
            u[DOG_LEFT.torque()] = 30.0;
            u[DOG_RIGHT.torque()] = -20.0;
            let mut states = [x, 0.0];
            let mut messages = Vec::new();
            block.on_event(&mut EventCtx::new(0.0, EventCause::ModeCheck, &mut states, &u, &mut messages));
            let mut y = vec![0.0; slots.outputs];
            block.outputs(&Ctx { t: 0.0, x: &states, u: &u }, &mut y);
            phases.insert(y[PHASE] as i64);
            assert_output_reads_hold(block.as_ref(), &SPEC, &states, &u);
            assert_mode_dependencies_hold(block.as_ref(), &SPEC, &states, &u);
        }
        assert!(phases.len() >= 3, "phases reached: {phases:?}");
    }

    #[test]
    fn uniform_wear_and_pressure_radii_follow_eq_12_and_15() {
        let b = |pressure: &str| {
            build_block(
                &TYPE,
                &format!(
                    "x_ring = \"2 mm\"\nx_dog = \"5 mm\"\nD = \"100 mm\"\nd = \"80 mm\"\npressure = \"{pressure}\""
                ),
            )
            .unwrap_or_else(|e| panic!("{}", e.message))
        };
        // Cone torque per newton of axial force while synchronising, read from the outputs.
        let torque_per_force = |block: &mut Box<dyn Block>| {
            let slots = SPEC.slots();
            let mut u = vec![0.0; slots.inputs];
            u[FORCE] = 100.0;
            u[SHAFT.speed()] = 10.0;
            let mut x = [2e-3, 0.0];
            let mut messages = Vec::new();
            let mut ev = EventCtx::new(0.0, EventCause::ModeCheck, &mut x, &u, &mut messages);
            block.on_event(&mut ev);
            let mut y = vec![0.0; slots.outputs];
            block.outputs(&Ctx { t: 0.0, x: &x, u: &u }, &mut y);
            y[CONE_TORQUE].abs() / 100.0
        };
        let sin = 7f64.to_radians().sin();
        let wear = torque_per_force(&mut b("uniform_wear"));
        assert!((wear - 0.09 * (0.1 + 0.08) / 4.0 / sin).abs() < 1e-12, "{wear}");
        let pressure = torque_per_force(&mut b("uniform_pressure"));
        let r = (0.1f64.powi(3) - 0.08f64.powi(3)) / (3.0 * (0.1f64.powi(2) - 0.08f64.powi(2)));
        assert!((pressure - 0.09 * r / sin).abs() < 1e-12, "{pressure}");
    }
}
