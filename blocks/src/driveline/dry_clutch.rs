//! `dry_clutch` and `brake`: a friction clutch with exact lock-up and breakaway, between
//! two shafts or between a shaft and the ground.

use std::borrow::Cow;

use crate::lookup::lookup_2d::{Lookup2d, Map};
use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, Mechanics};
use blocksim_engine::ports::{
    Coupling, CouplingSpec, Flange, FlangeSpec, Input, Output, PortDecl, ZeroCrossing, ZeroCrossingDecl,
};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dependencies, Dim, Direction, EventCause, EventCtx, ModelError,
    ParamKind, ParamSpec, Ports, Reads, SignalUnit,
};

const MU_K: ParamSpec =
    ParamSpec::optional("mu_k", ParamKind::Scalar(Some(Dim::DIMENSIONLESS)), "0.3", "kinetic friction coefficient")
        .bounded(Bound::NonNegative);
const MU_S: ParamSpec = ParamSpec::omittable(
    "mu_s",
    ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
    "static friction coefficient for breakaway; left out: equal to mu_k",
)
.bounded(Bound::NonNegative);
const MU_SLIP: ParamSpec = ParamSpec::optional(
    "mu_slip",
    ParamKind::List(Some(Dim::ANGULAR_SPEED)),
    "[]",
    "slip speeds of the mu_table entries (rad/s), increasing",
)
.bounded(Bound::NonNegative);
const MU_TABLE: ParamSpec = ParamSpec::optional(
    "mu_table",
    ParamKind::List(Some(Dim::DIMENSIONLESS)),
    "[]",
    "kinetic friction coefficient at each mu_slip; empty: constant mu_k",
)
.bounded(Bound::NonNegative);
const LOCKED: ParamSpec = ParamSpec::optional("locked", ParamKind::Bool, "false", "locked at the start (if F > 0)");

const SURFACES: ParamSpec =
    ParamSpec::optional("n", ParamKind::Integer, "2", "number of friction surfaces").bounded(Bound::AtLeast(1.0));
const RADIUS: ParamSpec =
    ParamSpec::omittable("R", ParamKind::Scalar(Some(Dim::LENGTH)), "effective (mean) radius; or give D and d")
        .bounded(Bound::Positive);
const OUTER_DIAMETER: ParamSpec =
    ParamSpec::omittable("D", ParamKind::Scalar(Some(Dim::LENGTH)), "outer lining diameter (with d)")
        .bounded(Bound::Positive);
const INNER_DIAMETER: ParamSpec =
    ParamSpec::omittable("d", ParamKind::Scalar(Some(Dim::LENGTH)), "inner lining diameter (with D)")
        .bounded(Bound::NonNegative);
const PRESSURE_DISTRIBUTION: ParamSpec = ParamSpec::optional(
    "pressure",
    ParamKind::Text { choices: &["uniform_wear", "uniform_pressure"] },
    "uniform_wear",
    "pressure distribution that gives R from D and d",
);

/// A disc clutch's or brake's parameters: the friction and the lining's geometry.
const DISC_PARAMS: &[ParamSpec] =
    &[MU_K, MU_S, SURFACES, RADIUS, OUTER_DIAMETER, INNER_DIAMETER, PRESSURE_DISTRIBUTION, MU_SLIP, MU_TABLE, LOCKED];

/// A wet multi-plate clutch's: friction over slip speed and temperature, the plates'
/// geometry, the piston and the oil's drag.
const WET_PARAMS: &[ParamSpec] = &[
    ParamSpec::required(
        "mu_slip",
        ParamKind::List(Some(Dim::ANGULAR_SPEED)),
        "slip speeds of the mu_table rows (rad/s), increasing",
    )
    .bounded(Bound::NonNegative),
    ParamSpec::required(
        "mu_temperature",
        ParamKind::List(Some(Dim::TEMPERATURE)),
        "temperatures of the mu_table columns (K), increasing",
    )
    .bounded(Bound::Positive),
    ParamSpec::required(
        "mu_table",
        ParamKind::Table(Some(Dim::DIMENSIONLESS)),
        "kinetic friction coefficient: one row per mu_slip, one value per mu_temperature",
    )
    .bounded(Bound::NonNegative),
    ParamSpec::omittable(
        "mu_s",
        ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
        "static friction coefficient; left out: mu_table at zero slip and the plates' temperature",
    )
    .bounded(Bound::Positive),
    ParamSpec::optional("n", ParamKind::Integer, "8", "number of friction interfaces").bounded(Bound::AtLeast(1.0)),
    RADIUS,
    OUTER_DIAMETER,
    INNER_DIAMETER,
    PRESSURE_DISTRIBUTION,
    ParamSpec::required("piston_area", ParamKind::Scalar(Some(Dim::AREA)), "piston area A").bounded(Bound::Positive),
    ParamSpec::optional(
        "return_spring",
        ParamKind::Scalar(Some(Dim::FORCE)),
        "0 N",
        "return spring's force against the piston, F_s (its preload at the touch point)",
    )
    .bounded(Bound::NonNegative),
    ParamSpec::optional(
        "drag",
        ParamKind::Scalar(Some(Dim::TORSIONAL_DAMPING)),
        "0 N*m*s/rad",
        "viscous drag of the oil between the plates, c: torque c w_rel while not locked",
    )
    .bounded(Bound::NonNegative),
    LOCKED,
];

/// A band brake's: the friction and the band's wrap on its drum.
const BAND_PARAMS: &[ParamSpec] = &[
    MU_K,
    MU_S,
    ParamSpec::required("R", ParamKind::Scalar(Some(Dim::LENGTH)), "drum radius").bounded(Bound::Positive),
    ParamSpec::required(
        "wrap_angle",
        ParamKind::Scalar(Some(Dim::ANGLE)),
        "angle the band wraps the drum (rad, or \"270 deg\")",
    )
    .bounded(Bound::Positive),
    ParamSpec::optional(
        "energizing",
        ParamKind::Text { choices: &["forward", "backward"] },
        "forward",
        "the drum's direction of turning in which friction pulls the band tighter",
    ),
    MU_SLIP,
    MU_TABLE,
    LOCKED,
];

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "dry_clutch",
    category: "driveline",
    summary: "Dry friction clutch: slipping, locked (a rigid coupling) or open, by normal force and slip",
    description: "Slip speed w_rel = w_a - w_b. Friction torque while slipping T = n mu_k R F \
        (seed 000, eq. 4), with F the normal force, n the number of friction surfaces and R the \
        effective radius: given directly, or from the lining diameters D (outer) and d (inner) under \
        uniform wear, R = (D + d)/4 (seed 004, eq. 1-4; eq. 4 as printed has D - d, a misprint: \
        eq. 2 and 3 give D + d), or uniform pressure, R = (D^3 - d^3) / (3 (D^2 - d^2)) (seed 004, \
        eq. 5-8). mu_k is constant or a table over |w_rel| (mu_table at the slip speeds mu_slip, \
        linear, held at the ends). Static capacity T_s = n mu_s R F.\n\
        Modes: open (F <= 0: no torque), slipping (torque -+T on flange_a / flange_b in the \
        direction of the slip, fixed by the mode, never sign(w_rel) inside the equations), locked \
        (a rigid coupling w_a = w_b of the network; the transmitted torque is its constraint \
        torque lambda).\n\
        Events: lock-up when the slip speed reaches zero (then the network projects the speeds \
        with angular momentum conserved, and event iteration checks |lambda| <= T_s, else the \
        clutch slips on in the direction of lambda); breakaway when T_s - |lambda| falls through \
        zero (it slips in the direction of lambda); opening and closing at the zero crossings of F.",
    params: DISC_PARAMS,
    inputs: &[PortDecl::input("normal_force", "clamping force F").dim(Dim::FORCE).feedthrough()],
    outputs: &[
        PortDecl::output("slip_speed", "w_a - w_b").dim(Dim::ANGULAR_SPEED),
        PortDecl::output("torque", "torque transmitted from flange_a to flange_b").dim(Dim::TORQUE).stage(TORQUE_STAGE),
        PortDecl::output("mode", "0 open, 1 slipping, 2 locked").unit(SignalUnit::NUMBER),
        PortDecl::output("power_loss", "friction power T |w_rel|").dim(Dim::POWER),
        PortDecl::output("capacity", "static capacity T_s").dim(Dim::TORQUE),
    ],
    flanges: &[
        FlangeSpec { name: "flange_a", doc: "driving side (the engine's)" },
        FlangeSpec { name: "flange_b", doc: "driven side (the gearbox input's)" },
    ],
    couplings: &[CouplingSpec { name: "lock-up", doc: "w_a = w_b while locked" }],
    zero_crossings: &[
        ZeroCrossingDecl { name: "slip", direction: Direction::Falling, doc: "slipping: the slip speed reaches zero" },
        ZeroCrossingDecl {
            name: "breakaway",
            direction: Direction::Falling,
            doc: "locked: the static capacity falls below the transmitted torque",
        },
        ZeroCrossingDecl { name: "normal_force", direction: Direction::Both, doc: "the clutch opens or closes" },
    ],
};

/// The clutch with its second side the ground (a brake band or disc on a housing): the
/// same parameters, ports, modes and events; one flange.
pub const BRAKE_SPEC: BlockSpec = BlockSpec {
    type_name: "brake",
    summary: "Friction brake to ground: slipping, locked (the shaft held) or open, by normal force and slip",
    description: "A dry_clutch whose flange_b is the ground (w_b = 0): slip speed w_rel = w of its \
        flange, braking torque while slipping T = n mu_k R F against the slip (seed 000, eq. 4, with \
        the housing as the other side), locked: a rigid coupling w = 0 whose constraint torque is \
        the holding torque, with breakaway when that exceeds the static capacity n mu_s R F. \
        Parameters, outputs, modes and events as dry_clutch's (see there: radius from D and d, \
        mu over slip speed); `torque` is the torque the brake takes from the shaft. As the \
        Modelica Brake with cgeo = n R and fn_max scaling its normal force.",
    flanges: &[FlangeSpec { name: "flange", doc: "the braked shaft" }],
    couplings: &[CouplingSpec { name: "lock-up", doc: "w = 0 while locked" }],
    ..SPEC
};

/// The brake with a band around a drum instead of discs: self-energizing one way.
pub const BAND_SPEC: BlockSpec = BlockSpec {
    type_name: "band_brake",
    summary: "Band brake: a band wrapped round a drum, self-energizing in one direction of turning",
    description: "A `brake` whose friction is a band on a drum (Euler-Eytelwein): with F the \
        actuator's pull on the band's applied end, mu the friction coefficient, theta the wrap angle \
        and R the drum radius, the braking torque is T = F R (e^(mu theta) - 1) when the drum turns \
        (or, locked, is driven) in the `energizing` direction, friction pulling the band tighter \
        onto the drum, and T = F R (1 - e^(-mu theta)) the other way. Kinetic torque with mu_k \
        (or mu_table over the slip speed), static capacity with mu_s, each in the direction of \
        the slip or of the holding torque. Modes, events and outputs as `brake`'s (`capacity` in \
        the direction of the slip or of the holding torque).",
    params: BAND_PARAMS,
    ..BRAKE_SPEC
};

/// The clutch in oil: plates pressed by a piston, friction over slip and temperature.
pub const WET_SPEC: BlockSpec = BlockSpec {
    type_name: "wet_clutch",
    summary: "Wet multi-plate clutch: piston pressure against a return spring, friction over slip and temperature",
    description: "A dry_clutch (same modes, events and outputs) whose plates run in oil: normal force \
        F = p A - F_s from the piston pressure p (input piston_pressure) on the piston area A against \
        the return spring F_s (the clutch opens when p A falls to F_s); n friction interfaces at \
        the effective radius R (or from D and d, as dry_clutch); kinetic friction coefficient \
        mu(|w_rel|, T) bilinear in the table mu_table over the slip speeds mu_slip and the \
        temperatures mu_temperature (held beyond them), at the plates' temperature T (input \
        temperature, e.g. a `thermal_mass` warmed by this clutch's power_loss); static \
        coefficient mu_s, or mu(0, T). Slipping torque n mu R F, static capacity n mu_s R F; open \
        or slipping, the oil's viscous drag adds c w_rel from flange_a to flange_b (and to the \
        power loss).",
    params: WET_PARAMS,
    inputs: &[
        PortDecl::input("piston_pressure", "pressure on the piston p").dim(Dim::PRESSURE).feedthrough(),
        PortDecl::input("temperature", "the plates' temperature T").dim(Dim::TEMPERATURE).feedthrough(),
    ],
    ..SPEC
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build: |ctx| build_dry(ctx, CLUTCH_SIDES, disc_friction(ctx)?) };
pub const WET_TYPE: BlockType = BlockType { spec: &WET_SPEC, build: build_wet };
pub const BRAKE_TYPE: BlockType =
    BlockType { spec: &BRAKE_SPEC, build: |ctx| build_dry(ctx, BRAKE_SIDES, disc_friction(ctx)?) };
pub const BAND_TYPE: BlockType =
    BlockType { spec: &BAND_SPEC, build: |ctx| build_dry(ctx, BAND_SIDES, band_friction(ctx)?) };

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Open,
    /// Slipping with `w_a - w_b` of this sign (+1 or -1).
    Slipping(f64),
    Locked,
}

const NORMAL_FORCE: Input = Input::named(&SPEC, "normal_force");
const PISTON_PRESSURE: Input = Input::named(&WET_SPEC, "piston_pressure");
const TEMPERATURE: Input = Input::named(&WET_SPEC, "temperature");
const SLIP_SPEED: Output = Output::named(&SPEC, "slip_speed");
const TORQUE: Output = Output::named(&SPEC, "torque");
/// `torque`'s port stage: locked, it is the lock-up row's torque, which the rotational
/// network solves for after reading the flanges' torques (stage 0).
const TORQUE_STAGE: u8 = 1;
const MODE: Output = Output::named(&SPEC, "mode");
const POWER_LOSS: Output = Output::named(&SPEC, "power_loss");
const CAPACITY: Output = Output::named(&SPEC, "capacity");
/// The sides a clutch or a brake rubs between: the handles differ, since the network's
/// ports follow the flanges each spec declares.
#[derive(Debug, Clone, Copy)]
struct Sides {
    a: Flange,
    /// `None` for a brake: the ground.
    b: Option<Flange>,
    lock_up: Coupling,
}

const CLUTCH_SIDES: Sides = Sides {
    a: Flange::named(&SPEC, "flange_a"),
    b: Some(Flange::named(&SPEC, "flange_b")),
    lock_up: Coupling::named(&SPEC, "lock-up"),
};
const BRAKE_SIDES: Sides =
    Sides { a: Flange::named(&BRAKE_SPEC, "flange"), b: None, lock_up: Coupling::named(&BRAKE_SPEC, "lock-up") };
const BAND_SIDES: Sides =
    Sides { a: Flange::named(&BAND_SPEC, "flange"), b: None, lock_up: Coupling::named(&BAND_SPEC, "lock-up") };
const WET_SIDES: Sides = Sides {
    a: Flange::named(&WET_SPEC, "flange_a"),
    b: Some(Flange::named(&WET_SPEC, "flange_b")),
    lock_up: Coupling::named(&WET_SPEC, "lock-up"),
};

/// What presses the friction surfaces together.
#[derive(Debug, Clone, Copy)]
enum Actuation {
    /// The input normal_force.
    Force(Input),
    /// A piston of `area_m2` against a return spring of `spring_n`: F = p A - F_s.
    Piston { pressure: Input, area_m2: f64, spring_n: f64 },
}

impl Actuation {
    fn force(self, u: &[f64]) -> f64 {
        match self {
            Actuation::Force(input) => u[input],
            Actuation::Piston { pressure, area_m2, spring_n } => u[pressure] * area_m2 - spring_n,
        }
    }
}

/// The kinetic friction coefficient.
#[derive(Clone)]
enum KineticMu {
    Constant(f64),
    /// Over |w_rel|, linear, held at the ends.
    OverSlip {
        slip: Vec<f64>,
        mu: Vec<f64>,
    },
    /// Over |w_rel| and the plates' temperature (an input), bilinear, held at the ends.
    OverSlipAndTemperature {
        map: Lookup2d,
        temperature: Input,
    },
}

impl KineticMu {
    fn at(&self, slip: f64, u: &[f64]) -> f64 {
        match self {
            KineticMu::Constant(mu) => *mu,
            KineticMu::OverSlip { slip: speeds, mu } => super::interpolate(speeds, mu, slip.abs()),
            KineticMu::OverSlipAndTemperature { map, temperature } => map.at(slip.abs(), u[*temperature]),
        }
    }
}

/// How the normal force becomes torque at a friction coefficient.
#[derive(Debug, Clone, Copy)]
enum Friction {
    /// n surfaces at the effective radius: T = n mu R F (seed 000, eq. 4).
    Disc { surfaces: f64, radius_m: f64 },
    /// A band on a drum: T = F R (e^(mu theta) - 1) turning the `energizing` way (+1
    /// forward, -1 backward), F R (1 - e^(-mu theta)) the other.
    Band { radius_m: f64, wrap_rad: f64, energizing: f64 },
}

impl Friction {
    /// The friction torque at `mu` and `force`, the drum turning (or driven) in
    /// `direction` (+1 or -1).
    fn torque(self, mu: f64, force: f64, direction: f64) -> f64 {
        match self {
            Friction::Disc { surfaces, radius_m } => surfaces * mu * radius_m * force,
            Friction::Band { radius_m, wrap_rad, energizing } if direction == energizing => {
                force * radius_m * (mu * wrap_rad).exp_m1()
            }
            Friction::Band { radius_m, wrap_rad, .. } => -force * radius_m * (-mu * wrap_rad).exp_m1(),
        }
    }
}
const ZC_SLIP: ZeroCrossing = ZeroCrossing::named(&SPEC, "slip");
const ZC_BREAKAWAY: ZeroCrossing = ZeroCrossing::named(&SPEC, "breakaway");
const ZC_FORCE: ZeroCrossing = ZeroCrossing::named(&SPEC, "normal_force");

/// Slip speeds this small, relative to the shaft speeds, count as zero when a clutch
/// closes on shafts already turning together.
const ZERO_SLIP_TOLERANCE: f64 = 1e-12;

#[derive(Clone)]
struct DryClutch {
    sides: Sides,
    mechanics: Mechanics,
    actuation: Actuation,
    kinetic: KineticMu,
    /// `None`: the kinetic coefficient at zero slip (a wet clutch without mu_s).
    mu_static: Option<f64>,
    friction: Friction,
    /// Viscous drag torque per slip speed while not locked (N m s/rad).
    drag: f64,
    mode: Mode,
    /// When it last broke away: it does not lock again at that instant.
    released_at: f64,
    /// When its normal force last left zero (its rising crossing): it stays closed at
    /// that instant, though the force still reads 0 N.
    closed_at: f64,
}

/// The disc geometry: n surfaces at R, or R from the lining's diameters.
fn disc_friction(ctx: &BuildCtx) -> Result<Friction, ModelError> {
    let surfaces = ctx.integer("n")?;
    let radius = ctx.optional_scalar("R")?;
    let (outer, inner) = (ctx.optional_scalar("D")?, ctx.optional_scalar("d")?);
    let radius_m = match (radius, outer.is_some() || inner.is_some()) {
        (Some(_), true) => return Err(ctx.error("R", "give either the radius R or the diameters D and d, not both")),
        (None, false) => return Err(ctx.error("R", "the clutch needs its radius: give R, or D and d")),
        (Some(radius), false) => radius,
        (None, true) => {
            let (outer, inner) = (outer.unwrap_or(0.0), inner.unwrap_or(0.0));
            if outer <= inner {
                return Err(ctx.error("D", format!("the lining needs D > d, not D = {outer} m, d = {inner} m")));
            }
            match ctx.text("pressure")? {
                "uniform_pressure" => (outer.powi(3) - inner.powi(3)) / (3.0 * (outer * outer - inner * inner)),
                _ => (outer + inner) / 4.0,
            }
        }
    };
    Ok(Friction::Disc { surfaces: surfaces as f64, radius_m })
}

fn band_friction(ctx: &BuildCtx) -> Result<Friction, ModelError> {
    Ok(Friction::Band {
        radius_m: ctx.scalar("R")?,
        wrap_rad: ctx.scalar("wrap_angle")?,
        energizing: if ctx.text("energizing")? == "forward" { 1.0 } else { -1.0 },
    })
}

/// The friction coefficients of a dry lining: mu_k, or a table over the slip speed, and
/// mu_s.
fn dry_coefficients(ctx: &BuildCtx) -> Result<Coefficients, ModelError> {
    let mu_kinetic = ctx.scalar("mu_k")?;
    let uses_mu_k = ctx.list("mu_table")?.is_empty();
    if mu_kinetic == 0.0 && (uses_mu_k || !ctx.is_set("mu_s")) {
        let what = if uses_mu_k { "no torque while it slips" } else { "no torque when locked (mu_s defaults to mu_k)" };
        return Err(ctx
            .error("mu_k", format!("mu_k = 0: block `{}` is a clutch that transmits {what}", ctx.block_name))
            .with_help(
                "give the lining's friction coefficient (dry organic linings about 0.3, wet clutches about \
                 0.12); a clutch that should pass no torque is an open one: drive its normal_force with 0",
            ));
    }
    let mu_static = ctx.optional_scalar("mu_s")?.unwrap_or(mu_kinetic);
    if mu_static == 0.0 && ctx.is_set("mu_s") {
        return Err(ctx
            .error(
                "mu_s",
                format!("mu_s = 0: block `{}` is a clutch that breaks away under any torque", ctx.block_name),
            )
            .with_help("give the static friction coefficient (>= mu_k as a rule), or leave mu_s out to take mu_k"));
    }
    let mu_slip = ctx.list("mu_slip")?.to_vec();
    let mu_table = ctx.list("mu_table")?.to_vec();
    if mu_slip.len() != mu_table.len() {
        return Err(
            ctx.error("mu_table", format!("mu_table has {} entries but mu_slip has {}", mu_table.len(), mu_slip.len()))
        );
    }
    if mu_slip.windows(2).any(|w| w[1] <= w[0]) {
        return Err(ctx.error("mu_slip", "the slip speeds must increase"));
    }
    if !mu_table.is_empty() && mu_table.iter().all(|m| *m == 0.0) {
        return Err(ctx
            .error(
                "mu_table",
                format!(
                    "mu_table = 0 at every slip speed: block `{}` is a clutch that transmits no torque while it slips",
                    ctx.block_name
                ),
            )
            .with_help("give the lining's friction coefficient at each slip speed of mu_slip"));
    }
    let kinetic = if mu_table.is_empty() {
        KineticMu::Constant(mu_kinetic)
    } else {
        KineticMu::OverSlip { slip: mu_slip, mu: mu_table }
    };
    Ok(Coefficients { kinetic, mu_static: Some(mu_static) })
}

/// A wet clutch's: mu over the slip speed and the temperature input, mu_s or mu(0, T).
fn wet_coefficients(ctx: &BuildCtx) -> Result<Coefficients, ModelError> {
    let map = Map::read(ctx, ["mu_slip", "mu_temperature", "mu_table"])?;
    if map.table.iter().all(|m| *m == 0.0) {
        return Err(ctx.error("mu_table", "mu_table = 0 everywhere: a clutch that transmits no torque while it slips"));
    }
    Ok(Coefficients {
        kinetic: KineticMu::OverSlipAndTemperature { map: Lookup2d::new(map, false), temperature: TEMPERATURE },
        mu_static: ctx.optional_scalar("mu_s")?,
    })
}

/// The friction coefficients an element works with.
struct Coefficients {
    kinetic: KineticMu,
    /// `None`: the kinetic one at zero slip.
    mu_static: Option<f64>,
}

fn build_wet(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let actuation = Actuation::Piston {
        pressure: PISTON_PRESSURE,
        area_m2: ctx.scalar("piston_area")?,
        spring_n: ctx.scalar("return_spring")?,
    };
    build(ctx, WET_SIDES, disc_friction(ctx)?, actuation, wet_coefficients(ctx)?, ctx.scalar("drag")?)
}

/// A dry element (clutch, brake, band brake): the input normal_force, no drag.
fn build_dry(ctx: &BuildCtx, sides: Sides, friction: Friction) -> Result<Box<dyn Block>, ModelError> {
    build(ctx, sides, friction, Actuation::Force(NORMAL_FORCE), dry_coefficients(ctx)?, 0.0)
}

fn build(
    ctx: &BuildCtx,
    sides: Sides,
    friction: Friction,
    actuation: Actuation,
    coefficients: Coefficients,
    drag: f64,
) -> Result<Box<dyn Block>, ModelError> {
    let locked = ctx.boolean("locked")?;
    let mechanics = Mechanics {
        flanges: std::iter::once(sides.a).chain(sides.b).map(FlangeDecl::new).collect(),
        couplings: vec![CouplingDecl {
            engaged_at_start: locked,
            switchable: true,
            ..CouplingDecl::between(sides.lock_up, CouplingKind::Velocity, sides.a, sides.b, 1.0)
        }],
        same_shaft: Vec::new(),
    };
    Ok(Box::new(DryClutch {
        sides,
        mechanics,
        actuation,
        kinetic: coefficients.kinetic,
        mu_static: coefficients.mu_static,
        friction,
        drag,
        mode: if locked { Mode::Locked } else { Mode::Open },
        released_at: f64::NAN,
        closed_at: f64::NAN,
    }))
}

fn sign_of(v: f64) -> f64 {
    if v < 0.0 {
        -1.0
    } else {
        1.0
    }
}

impl DryClutch {
    fn slip(&self, u: &[f64]) -> f64 {
        u[self.sides.a.speed()] - self.speed_b(u)
    }

    fn speed_b(&self, u: &[f64]) -> f64 {
        self.sides.b.map_or(0.0, |b| u[b.speed()])
    }

    fn lambda(&self, u: &[f64]) -> f64 {
        u[self.sides.lock_up.torque()]
    }

    /// The slipping mode's name: which side is faster, or which way a braked shaft turns.
    fn slipping_text(&self, dir: f64) -> &'static str {
        match (self.sides.b.is_some(), dir > 0.0) {
            (true, true) => "slipping (a faster)",
            (true, false) => "slipping (b faster)",
            (false, true) => "slipping (turning forward)",
            (false, false) => "slipping (turning backward)",
        }
    }

    /// Kinetic friction torque magnitude at normal force `force`, slipping with `slip`
    /// in `direction` (the mode's). Not clamped at F = 0: the mode is open there, and
    /// inside the step that crosses F = 0 the smooth continuation keeps the solver's
    /// interpolant (on which the crossing is located and the state at the event read)
    /// accurate.
    fn kinetic_torque(&self, force: f64, slip: f64, direction: f64, u: &[f64]) -> f64 {
        self.friction.torque(self.kinetic.at(slip, u), force, direction)
    }

    /// Static capacity against a torque in `direction`; like the kinetic torque, not
    /// clamped at F = 0.
    fn static_capacity(&self, force: f64, direction: f64, u: &[f64]) -> f64 {
        let mu = self.mu_static.unwrap_or_else(|| self.kinetic.at(0.0, u));
        self.friction.torque(mu, force, direction)
    }

    /// The mode its inputs call for, from `self.mode`, at an instant that is not a
    /// located crossing of its own.
    fn consistent_mode(&self, t: f64, u: &[f64]) -> Mode {
        let force = self.actuation.force(u);
        let slip = self.slip(u);
        let lambda = self.lambda(u);
        // Exactly zero force opens the clutch, except at the instant its rising crossing
        // closed it: the engine fires that crossing where the force leaves zero, while it
        // still reads 0 N.
        if force < 0.0 || (force == 0.0 && self.closed_at != t) {
            return Mode::Open;
        }
        let zero_slip =
            slip.abs() <= ZERO_SLIP_TOLERANCE * (1.0 + u[self.sides.a.speed()].abs() + self.speed_b(u).abs());
        match self.mode {
            Mode::Open if zero_slip => Mode::Locked,
            Mode::Open => Mode::Slipping(sign_of(slip)),
            Mode::Slipping(dir) if dir * slip <= 0.0 && self.released_at != t => Mode::Locked,
            Mode::Locked if lambda.abs() > self.static_capacity(force, sign_of(lambda), u) => {
                Mode::Slipping(sign_of(lambda))
            }
            m => m,
        }
    }
}

impl Block for DryClutch {
    fn mode_name(&self) -> Option<Cow<'_, str>> {
        Some(
            match self.mode {
                Mode::Open => "open",
                Mode::Slipping(dir) => self.slipping_text(dir),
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

    /// Locked, the clutch rubs nothing: its flange torques are zero and its torque is the
    /// lock-up row's. Open, only a wet clutch's drag reads the speeds. In every mode the
    /// mode code and the row's state follow the mode alone and the slip reads the speeds;
    /// the rest reads what it does in every mode.
    fn mode_dependencies(&self, ports: &Ports) -> Option<Dependencies> {
        let every = Reads { states: (0..self.num_states()).collect(), inputs: (0..ports.inputs.len()).collect() };
        let nothing = Reads::default();
        let speeds = Reads {
            states: Vec::new(),
            inputs: std::iter::once(self.sides.a.speed())
                .chain(self.sides.b.map(|b| b.speed()))
                .map(|i| i.index())
                .collect(),
        };
        let last_flange = self.sides.b.unwrap_or(self.sides.a);
        let mut outputs = vec![every.clone(); ports.outputs.len()];
        outputs[SLIP_SPEED.index()] = speeds.clone();
        outputs[MODE.index()] = nothing.clone();
        // The lock-up row's state, after the last flange's torque.
        outputs[last_flange.torque().index() + 1..].fill(nothing.clone());
        let rubbing = match self.mode {
            Mode::Slipping(_) => None,
            Mode::Open if self.drag > 0.0 => Some(speeds),
            Mode::Open | Mode::Locked => Some(nothing.clone()),
        };
        if let Some(reads) = rubbing {
            let flanges = std::iter::once(self.sides.a).chain(self.sides.b);
            for o in [TORQUE, POWER_LOSS].into_iter().chain(flanges.map(|f| f.torque())) {
                outputs[o.index()] = reads.clone();
            }
        }
        if self.mode == Mode::Locked {
            outputs[TORQUE.index()] = Reads { states: Vec::new(), inputs: vec![self.sides.lock_up.torque().index()] };
            outputs[POWER_LOSS.index()] = nothing;
        }
        Some(Dependencies::from_lists(outputs, vec![every; self.num_states()]))
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let force = self.actuation.force(ctx.u);
        let slip = self.slip(ctx.u);
        let (mut torque, mode_code, mut loss) = match self.mode {
            Mode::Open => (0.0, 0.0, 0.0),
            Mode::Slipping(dir) => {
                let t = self.kinetic_torque(force, slip, dir, ctx.u);
                (dir * t, 1.0, t * dir * slip)
            }
            Mode::Locked => (self.lambda(ctx.u), 2.0, 0.0),
        };
        // The oil's drag while the plates are apart or slipping (a wet clutch's only).
        if self.drag > 0.0 && self.mode != Mode::Locked {
            torque += self.drag * slip;
            loss += self.drag * slip * slip;
        }
        y[SLIP_SPEED] = slip;
        y[TORQUE] = torque;
        y[MODE] = mode_code;
        y[POWER_LOSS] = loss;
        let direction = match self.mode {
            Mode::Slipping(dir) => dir,
            _ => sign_of(self.lambda(ctx.u)),
        };
        y[CAPACITY] = self.static_capacity(force.max(0.0), direction, ctx.u);
        let friction = if self.mode == Mode::Locked { 0.0 } else { torque };
        y[self.sides.a.torque()] = -friction;
        if let Some(b) = self.sides.b {
            y[b.torque()] = friction;
        }
        let state = match self.mode {
            Mode::Locked => CouplingState::ENGAGED,
            Mode::Slipping(_) => CouplingState::SLIPPING,
            Mode::Open => CouplingState::RELEASED,
        };
        self.sides.lock_up.set_state(y, state);
    }

    /// Evaluated again at its final stage (`torque`'s) only because the lock-up row's
    /// torque, a later input than the rest, has been solved for: the outputs that read it
    /// are the locked clutch's torque, and its capacity (a band's depends on the sense of
    /// the holding torque). The stage-0 call left the others right, from inputs that have
    /// not moved since, so they are not computed again.
    fn outputs_of_stage(&self, ctx: &Ctx, stage: u8, y: &mut [f64]) {
        if stage != TORQUE_STAGE {
            return self.outputs(ctx, y);
        }
        if self.mode == Mode::Locked {
            let lambda = self.lambda(ctx.u);
            y[TORQUE] = lambda;
            y[CAPACITY] = self.static_capacity(self.actuation.force(ctx.u).max(0.0), sign_of(lambda), ctx.u);
        }
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        let force = self.actuation.force(ctx.u);
        // Functions that do not apply in the current mode are held at a constant, so that
        // round-off around zero (a locked clutch's slip) raises no events.
        z[ZC_SLIP] = match self.mode {
            Mode::Slipping(dir) => dir * self.slip(ctx.u),
            _ => 1.0,
        };
        z[ZC_BREAKAWAY] = match self.mode {
            Mode::Locked => {
                let lambda = self.lambda(ctx.u);
                self.static_capacity(force, sign_of(lambda), ctx.u) - lambda.abs()
            }
            _ => 1.0,
        };
        z[ZC_FORCE] = force;
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let force = self.actuation.force(ev.u);
        let next = match ev.cause {
            EventCause::ZeroCrossing { index: ZC_SLIP, .. } if force > 0.0 => Mode::Locked,
            EventCause::ZeroCrossing { index: ZC_BREAKAWAY, .. } => {
                self.released_at = ev.t;
                Mode::Slipping(sign_of(self.lambda(ev.u)))
            }
            EventCause::ZeroCrossing { index: ZC_FORCE, direction: Direction::Falling, .. } => Mode::Open,
            // The force leaves zero now (it may still read exactly 0 N): the clutch closes,
            // slipping, or locked if its sides already turn together.
            EventCause::ZeroCrossing { index: ZC_FORCE, direction: Direction::Rising, .. } => {
                self.closed_at = ev.t;
                let closing = Mode::Slipping(sign_of(self.slip(ev.u)));
                let closed = Mode::Locked;
                match self.mode {
                    Mode::Open if self.slip(ev.u) == 0.0 => closed,
                    Mode::Open => closing,
                    mode => mode,
                }
            }
            _ => {
                let next = self.consistent_mode(ev.t, ev.u);
                if self.mode == Mode::Locked && matches!(next, Mode::Slipping(_)) {
                    self.released_at = ev.t;
                }
                next
            }
        };
        if next != self.mode {
            let lambda = self.lambda(ev.u);
            let message = match (self.mode, next) {
                (_, Mode::Locked) => format!("locked (slip {:.3e} rad/s)", self.slip(ev.u)),
                (Mode::Locked, Mode::Slipping(_)) => format!(
                    "breakaway: |torque| {:.6} N m > static capacity {:.6} N m",
                    lambda.abs(),
                    self.static_capacity(force, sign_of(lambda), ev.u)
                ),
                (_, Mode::Slipping(dir)) => self.slipping_text(dir).to_string(),
                (_, Mode::Open) => "open (no normal force)".to_string(),
            };
            self.mode = next;
            ev.changed(message);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{assert_mode_dependencies_hold, run, two_flywheels};
    use super::*;
    use blocksim_engine::library::build_block;

    /// A 2 kg m^2 flywheel braked by `brake` (F = 100 N, n = 1, mu = 0.5, R = 0.1 m: 5 N m),
    /// `locked` at the start or not, with the blocks `extra` and connections `connections`.
    fn braked(
        w0: &str,
        locked: bool,
        extra: &str,
        connections: &str,
    ) -> (blocksim_engine::MemorySink, Vec<blocksim_engine::EventRecord>) {
        run(&format!(
            r#"
            [simulation]
            stop_time = "10 s"
            solver = {{ method = "dopri5", rtol = 1e-9, atol = 1e-9 }}
            output = {{ step = "0.5 s" }}
            [blocks.wheel]
            type = "inertia"
            J = "2 kg*m^2"
            w0 = "{w0}"
            [blocks.brake]
            type = "brake"
            mu_k = 0.5
            n = 1
            R = "0.1 m"
            locked = {locked}
            [blocks.force]
            type = "constant"
            value = "100 N"
            {extra}
            [connections]
            c = ["force.out -> brake.normal_force", "wheel.flange -- brake.flange", {connections}]
            "#
        ))
    }

    fn at(mem: &blocksim_engine::MemorySink, signal: &str, t: f64) -> f64 {
        let row = mem.times.iter().rposition(|s| (s - t).abs() < 1e-9).expect("a row at t");
        mem.rows[row][mem.column(signal).unwrap()]
    }

    #[test]
    fn outputs_read_what_they_declare_in_every_mode() {
        let wet = "mu_slip = [0, 100]\nmu_temperature = [\"300 K\", \"400 K\"]\n\
                   mu_table = [[0.10, 0.14], [0.10, 0.14]]\nR = \"0.1 m\"\npiston_area = \"0.01 m^2\"\n\
                   return_spring = \"1 kN\"\ndrag = \"0.5 N*m*s/rad\"";
        for (ty, spec, params, press, sides) in [
            (&TYPE, &SPEC, "mu_k = 0.3\nR = \"0.1 m\"", NORMAL_FORCE, CLUTCH_SIDES),
            (&WET_TYPE, &WET_SPEC, wet, PISTON_PRESSURE, WET_SIDES),
        ] {
            let mut block = build_block(ty, params).unwrap_or_else(|e| panic!("{}", e.message));
            let slots = spec.slots();
            let mut modes = std::collections::BTreeSet::new();
            // Mode checks at these actuations and slips bring it to each mode: open, slipping
            // either way, locked (with a lock-up torque within its capacity).
            for (actuation, slip) in [(0.0, 10.0), (3e5, 10.0), (3e5, -10.0), (3e5, 0.0), (0.0, 0.0)] {
                let mut u = vec![0.0; slots.inputs];
                u[press] = actuation;
                u[sides.a.speed()] = 100.0;
                if let Some(b) = sides.b {
                    u[b.speed()] = 100.0 - slip;
                }
                u[sides.lock_up.torque()] = 2.5;
                if spec.type_name == "wet_clutch" {
                    u[TEMPERATURE] = 350.0;
                }
                let mut messages = Vec::new();
                block.on_event(&mut EventCtx::new(0.0, EventCause::ModeCheck, &mut [], &u, &mut messages));
                modes.insert(block.mode_name().unwrap().into_owned());
                assert_mode_dependencies_hold(block.as_ref(), spec, &[], &u);
            }
            assert!(modes.len() >= 3, "{}: modes reached: {modes:?}", spec.type_name);
        }
    }

    /// The final-stage call (after the lock-up row's torque is solved for) leaves every
    /// output as a full evaluation with that torque gives, bit for bit, in every mode of
    /// every variant (clutch, brake, band brake, wet clutch): the band's capacity reads the
    /// torque's sense.
    #[test]
    fn the_final_stage_gives_what_a_full_evaluation_gives() {
        let band = "mu_k = 0.3\nmu_s = 0.35\nR = \"0.1 m\"\nwrap_angle = \"270 deg\"";
        let disc = "mu_k = 0.3\nmu_s = 0.35\nR = \"0.1 m\"";
        let wet = "mu_slip = [0, 100]\nmu_temperature = [\"300 K\", \"400 K\"]\n\
                   mu_table = [[0.10, 0.14], [0.10, 0.14]]\nR = \"0.1 m\"\npiston_area = \"0.01 m^2\"\n\
                   return_spring = \"1 kN\"\ndrag = \"0.5 N*m*s/rad\"";
        for (ty, spec, params, actuation, sides) in [
            (&TYPE, &SPEC, disc, NORMAL_FORCE, CLUTCH_SIDES),
            (&BRAKE_TYPE, &BRAKE_SPEC, disc, NORMAL_FORCE, BRAKE_SIDES),
            (&BAND_TYPE, &BAND_SPEC, band, NORMAL_FORCE, BAND_SIDES),
            (&WET_TYPE, &WET_SPEC, wet, PISTON_PRESSURE, WET_SIDES),
        ] {
            let mut block = build_block(ty, params).unwrap_or_else(|e| panic!("{}", e.message));
            let slots = spec.slots();
            let mut modes = std::collections::BTreeSet::new();
            // A wet clutch's piston pressure: 3e5 Pa on 0.01 m^2 against the 1 kN spring.
            let pressed = if actuation == PISTON_PRESSURE { 3e5 } else { 3e3 };
            for (applied, slip) in [(0.0, 10.0), (pressed, 10.0), (pressed, -10.0), (pressed, 0.0)] {
                let mut u = vec![0.0; slots.inputs];
                u[actuation] = applied;
                if spec.type_name == "wet_clutch" {
                    u[TEMPERATURE] = 350.0;
                }
                match sides.b {
                    Some(b) => {
                        u[sides.a.speed()] = 100.0;
                        u[b.speed()] = 100.0 - slip;
                    }
                    None => u[sides.a.speed()] = slip,
                }
                u[sides.lock_up.torque()] = 2.5;
                let mut messages = Vec::new();
                block.on_event(&mut EventCtx::new(0.0, EventCause::ModeCheck, &mut [], &u, &mut messages));
                modes.insert(block.mode_name().unwrap().into_owned());
                // The row's torque moves between the two stages, to either sense.
                for solved in [40.0, -40.0, 0.0] {
                    let mut staged = vec![0.0; slots.outputs];
                    block.outputs_of_stage(&Ctx { t: 0.0, x: &[], u: &u }, 0, &mut staged);
                    let mut later = u.clone();
                    later[sides.lock_up.torque()] = solved;
                    let ctx = Ctx { t: 0.0, x: &[], u: &later };
                    block.outputs_of_stage(&ctx, TORQUE_STAGE, &mut staged);
                    let mut full = vec![0.0; slots.outputs];
                    block.outputs(&ctx, &mut full);
                    let bits = |y: &[f64]| y.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert_eq!(
                        bits(&staged),
                        bits(&full),
                        "{} {:?}, lock-up torque {solved}",
                        spec.type_name,
                        block.mode_name()
                    );
                }
            }
            assert!(modes.len() >= 3 && modes.contains("locked"), "{}: modes reached: {modes:?}", spec.type_name);
        }
    }

    #[test]
    fn a_brake_stops_a_flywheel_exactly_and_holds_it() {
        // 5 N m against 10 rad/s on 2 kg m^2: -2.5 rad/s^2, at rest at t = 4 s.
        let (mem, events) = braked("10 rad/s", false, "", "");
        let lock = events.iter().find(|e| e.block == "brake" && e.message.starts_with("locked")).expect("it locks");
        assert!((lock.t - 4.0).abs() < 1e-9, "locks at {}", lock.t);
        assert!((at(&mem, "wheel.w", 2.0) - 5.0).abs() < 1e-9);
        assert_eq!(at(&mem, "wheel.w", 8.0), 0.0, "held at rest");
        assert!((at(&mem, "brake.torque", 2.0) - 5.0).abs() < 1e-9, "slipping: the kinetic torque");
        assert_eq!(at(&mem, "brake.mode", 8.0), 2.0);
    }

    #[test]
    fn a_locked_brake_breaks_away_when_the_torque_exceeds_its_capacity() {
        // Held from the start against a torque ramp of 1 N m/s: breakaway at 5 N m, t = 5 s,
        // then 2 dw/dt = t - 5: w(10 s) = 25 / 4.
        let (mem, events) = braked(
            "0 rad/s",
            true,
            "[blocks.drive]\ntype = \"torque_source\"\n[blocks.ramp]\ntype = \"ramp\"\nslope = 1\n",
            "\"ramp.out -> drive.tau\", \"drive.flange -- wheel.flange\"",
        );
        let breakaway =
            events.iter().find(|e| e.block == "brake" && e.message.starts_with("breakaway")).expect("it breaks away");
        assert!((breakaway.t - 5.0).abs() < 1e-9, "breaks away at {}", breakaway.t);
        assert!((at(&mem, "brake.torque", 2.0) - 2.0).abs() < 1e-9, "holding torque = drive torque");
        assert_eq!(at(&mem, "wheel.w", 4.5), 0.0);
        assert!((at(&mem, "wheel.w", 10.0) - 25.0 / 4.0).abs() < 1e-6, "{}", at(&mem, "wheel.w", 10.0));
    }

    #[test]
    fn a_clutch_whose_force_starts_rising_at_a_time_event_closes_there() {
        // F = 5000 N/s (t - 0.1 s) from a ramp whose start is a time event, on two
        // flywheels (0.2 kg m^2 at 200 rad/s, 1.5 kg m^2 at 50 rad/s): the slip falls as
        // s0 - n mu R k (1/J1 + 1/J2) (t - t0)^2 / 2 and reaches zero at
        // t0 + sqrt(2 s0 / (n mu R k (1/J1 + 1/J2))) = 0.520084 s.
        let (_, events) = two_flywheels(
            "stop_time = \"1 s\"\nsolver = { method = \"dopri5\", rtol = 1e-10, atol = 1e-12 }",
            "type = \"dry_clutch\"\nmu_k = 0.3\nn = 2\nR = \"0.1 m\"",
            "[blocks.force]\ntype = \"ramp\"\nslope = \"5000 N/s\"\nstart_time = \"0.1 s\"",
            "\"force.out -> clutch.normal_force\"",
        );
        let clutch =
            |prefix: &str| events.iter().find(|e| e.block == "clutch" && e.message.starts_with(prefix)).map(|e| e.t);
        assert_eq!(clutch("slipping"), Some(0.1), "it closes when the force leaves zero: {events:?}");
        let exact = 0.1 + (2.0f64 * 150.0 / (2.0 * 0.3 * 0.1 * 5000.0 * (1.0 / 0.2 + 1.0 / 1.5))).sqrt();
        let lock = clutch("locked").expect("it locks");
        assert!((lock - exact).abs() < 1e-7, "locks at {lock}, exactly {exact}");
    }

    /// A 2 kg m^2 flywheel at `w0` braked by a band (R = 0.1 m, 270 deg, mu = 0.3, pulled
    /// with 100 N, energizing forward): the time it stops at.
    fn band_stop_time(w0: &str) -> f64 {
        let (_, events) = run(&format!(
            r#"
            [simulation]
            stop_time = "10 s"
            solver = {{ method = "dopri5", rtol = 1e-10, atol = 1e-10 }}
            [blocks.wheel]
            type = "inertia"
            J = "2 kg*m^2"
            w0 = "{w0}"
            [blocks.band]
            type = "band_brake"
            mu_k = 0.3
            R = "0.1 m"
            wrap_angle = "270 deg"
            [blocks.pull]
            type = "constant"
            value = "100 N"
            [connections]
            c = ["pull.out -> band.normal_force", "wheel.flange -- band.flange"]
            "#
        ));
        events.iter().find(|e| e.block == "band" && e.message.starts_with("locked")).expect("it stops").t
    }

    #[test]
    fn a_band_brake_is_self_energizing_one_way_only() {
        // T = F R (e^(mu theta) - 1) forward, F R (1 - e^(-mu theta)) backward; the
        // flywheel stops after J |w0| / T.
        let mu_theta = 0.3 * 1.5 * std::f64::consts::PI;
        let forward = 2.0 * 10.0 / (100.0 * 0.1 * mu_theta.exp_m1());
        let backward = 2.0 * 10.0 / (100.0 * 0.1 * -(-mu_theta).exp_m1());
        let (t_forward, t_backward) = (band_stop_time("10 rad/s"), band_stop_time("-10 rad/s"));
        assert!((t_forward - forward).abs() < 1e-8, "forward: stops at {t_forward}, exactly {forward}");
        assert!((t_backward - backward).abs() < 1e-8, "backward: stops at {t_backward}, exactly {backward}");
        // The wrap multiplies the pull by e^(mu theta) = 4.1 one way only.
        assert!((t_backward / t_forward - mu_theta.exp()).abs() < 1e-6);
    }

    /// Flywheels of 0.2 kg m^2 at 200 rad/s and 1.5 kg m^2 at 50 rad/s through a wet clutch
    /// (8 interfaces at 0.1 m, a 0.01 m^2 piston against 1 kN, mu 0.10 at 300 K and 0.14 at
    /// 400 K whatever the slip, drag 0.5 N m s/rad) at `pressure` and 350 K.
    fn wet(pressure: &str) -> (blocksim_engine::MemorySink, Vec<blocksim_engine::EventRecord>) {
        two_flywheels(
            "stop_time = \"1 s\"\nsolver = { method = \"dopri5\", rtol = 1e-10, atol = 1e-12 }\n\
             output = { step = \"0.25 s\" }",
            "type = \"wet_clutch\"\nmu_slip = [0, 100]\nmu_temperature = [\"300 K\", \"400 K\"]\n\
             mu_table = [[0.10, 0.14], [0.10, 0.14]]\nR = \"0.1 m\"\npiston_area = \"0.01 m^2\"\n\
             return_spring = \"1 kN\"\ndrag = \"0.5 N*m*s/rad\"",
            &format!(
                "[blocks.pressure]\ntype = \"constant\"\nvalue = \"{pressure}\"\n\
                 [blocks.oil]\ntype = \"constant\"\nvalue = \"350 K\""
            ),
            "\"pressure.out -> clutch.piston_pressure\", \"oil.out -> clutch.temperature\"",
        )
    }

    #[test]
    fn a_wet_clutch_presses_with_pressure_less_spring_at_the_temperature_s_friction() {
        // F = 3 bar * 0.01 m^2 - 1 kN = 2 kN, mu(350 K) = 0.12: the slip of 150 rad/s falls
        // at n mu R F (1/J1 + 1/J2) (drag adds c s (1/J1 + 1/J2)): s' = -(a + b s) with
        // a = 8 * 0.12 * 0.1 * 2000 * k, b = 0.5 k, k = 1/0.2 + 1/1.5; zero at
        // t = ln(1 + b s0 / a) / b.
        let (_, events) = wet("3 bar");
        let k = 1.0 / 0.2 + 1.0 / 1.5;
        let (a, b) = (8.0 * 0.12 * 0.1 * 2000.0 * k, 0.5 * k);
        let exact = (1.0f64 + b * 150.0 / a).ln() / b;
        let lock = events.iter().find(|e| e.block == "clutch" && e.message.starts_with("locked")).expect("it locks");
        assert!((lock.t - exact).abs() < 1e-8, "locks at {}, exactly {exact}", lock.t);
    }

    #[test]
    fn an_open_wet_clutch_drags_its_sides_together_through_the_oil() {
        // 0.5 bar * 0.01 m^2 < 1 kN: open; the drag alone takes the slip down as
        // s0 e^(-c (1/J1 + 1/J2) t).
        let (mem, _) = wet("0.5 bar");
        let k = 1.0 / 0.2 + 1.0 / 1.5;
        for (t, row) in mem.times.iter().zip(&mem.rows) {
            assert_eq!(row[mem.column("clutch.mode").unwrap()], 0.0, "open");
            let exact = 150.0 * (-0.5 * k * t).exp();
            let slip = row[mem.column("clutch.slip_speed").unwrap()];
            assert!((slip - exact).abs() < 1e-7, "at {t}: {slip} vs {exact}");
            let drag = row[mem.column("clutch.torque").unwrap()];
            assert!(
                (drag - 0.5 * slip).abs() < 1e-9
                    && (row[mem.column("clutch.power_loss").unwrap()] - drag * slip).abs() < 1e-6
            );
        }
    }
}
