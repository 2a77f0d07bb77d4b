//! `detent`: the ball-and-spring detent that holds a synchroniser sleeve in neutral.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec};

/// The detent law in words, shared with the synchroniser's description.
pub(crate) const DETENT_LAW: &str = "Detent (seed 004, eq. 16): n_s balls, each pressed into a \
    V-groove of flank angle alpha_b by a spring of force F_y, resist an axial displacement x of \
    the sleeve from neutral with F_x = n_s F_y / (X - mu_b), X = (sin(alpha_b/2) - mu_b \
    cos(alpha_b/2)) / (mu_b sin(alpha_b/2) + cos(alpha_b/2)), mu_b the friction coefficient at \
    the flank and at the ball's bore. (The seed's text shows no operator between X and mu_b; a \
    product would make F_x infinite for a frictionless ball, whose force is n_s F_y \
    cot(alpha_b/2), while the force balance on the ball, flank friction plus bore friction, \
    gives X - mu_b.) X - mu_b <= 0 is a self-locking groove and is rejected. Profile against \
    |x|: the ball climbs the flank, lifting by |x| cot(alpha_b/2), so F_y = F_y0 + k_y |x| \
    cot(alpha_b/2) on the flank (x_c <= |x| <= x_d, x_d the detent travel, where the ball reaches \
    the crest); seated (|x| < x_c) the ball touches both flanks and the force rises linearly from \
    0 to F_x(x_c), a stiff contact zone standing for the set-valued force at the groove centre so \
    that neutral is an ordinary equilibrium; over the rounded crest (x_d < |x| < x_d + x_c) it \
    falls linearly to 0; beyond, the ball runs on the land: 0. The force is odd in x and \
    continuous, and the pushing-out value is used in both directions of motion (no hysteresis).";

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "detent",
    category: "driveline",
    summary: "Ball-and-spring detent: restoring force against the displacement of a sleeve",
    description: DETENT_LAW,
    params: &[
        ParamSpec::required("F_y", ParamKind::Scalar(Some(Dim::FORCE)), "spring force on each ball in the groove")
            .bounded(Bound::Positive),
        ParamSpec::optional(
            "k_y",
            ParamKind::Scalar(Some(Dim::STIFFNESS)),
            "0 N/m",
            "spring rate of each ball's spring (N/m)",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional("n_s", ParamKind::Integer, "3", "number of detents in the synchroniser")
            .bounded(Bound::AtLeast(1.0)),
        ParamSpec::optional(
            "alpha_b",
            ParamKind::Scalar(Some(Dim::ANGLE)),
            "90 deg",
            "flank angle of the groove the ball sits in (included angle), 0 < alpha_b < 180 deg",
        ),
        ParamSpec::optional(
            "mu_b",
            ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
            "0.1",
            "friction coefficient between the ball and the flank and bore",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::required(
            "travel",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "x_d: sleeve displacement at which the ball reaches the crest of the groove",
        )
        .bounded(Bound::Positive),
        ParamSpec::omittable(
            "contact",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "x_c: width of the seated zone and of the rounded crest, x_c < x_d; left out or 0: x_d / 20",
        )
        .bounded(Bound::NonNegative),
    ],
    inputs: &[PortDecl::input("x", "sleeve displacement from neutral").dim(Dim::LENGTH).feedthrough()],
    outputs: &[
        PortDecl::output("force", "force the detent applies to the sleeve, -sign(x) F_x").dim(Dim::FORCE),
        PortDecl::output("spring_force", "spring force on each ball F_y").dim(Dim::FORCE),
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

/// The parameters of eq. 16 and of the force profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DetentLaw {
    balls: f64,
    preload_n: f64,
    rate_n_m: f64,
    /// tan(alpha_b / 2), computed once: the synchroniser evaluates the law at every
    /// evaluation point.
    tan_half_angle: f64,
    /// X - mu_b of eq. 16, computed once.
    x_minus_mu: f64,
    travel_m: f64,
    contact_m: f64,
}

/// Parameter names of a detent, so that the synchroniser can read its own (`detent_F_y`).
pub(crate) struct DetentParams {
    pub preload: &'static str,
    pub rate: &'static str,
    pub balls: &'static str,
    pub angle: &'static str,
    pub mu: &'static str,
    pub travel: &'static str,
    pub contact: &'static str,
}

const X: Input = Input::named(&SPEC, "x");
const FORCE: Output = Output::named(&SPEC, "force");
const SPRING_FORCE: Output = Output::named(&SPEC, "spring_force");

const OWN_PARAMS: DetentParams = DetentParams {
    preload: "F_y",
    rate: "k_y",
    balls: "n_s",
    angle: "alpha_b",
    mu: "mu_b",
    travel: "travel",
    contact: "contact",
};

impl DetentLaw {
    /// Read and check the parameters named by `names`; a travel left out or given as 0
    /// takes `default_travel_m`. The plain ranges are the specs' bounds (the same in
    /// `detent` and `synchroniser`): a preload > 0 (the synchroniser reads its detent only
    /// for a nonzero one), a rate and a friction coefficient >= 0, at least one ball, a
    /// travel > 0 (or >= 0 with a positive default) and a contact width >= 0.
    pub(crate) fn from_params(ctx: &BuildCtx, names: &DetentParams, default_travel_m: f64) -> Result<Self, ModelError> {
        let preload_n = ctx.scalar(names.preload)?;
        let rate_n_m = ctx.scalar(names.rate)?;
        let balls = ctx.integer(names.balls)?;
        let angle = ctx.scalar(names.angle)?;
        if !(angle > 0.0 && angle < std::f64::consts::PI) {
            return Err(ctx.error(
                names.angle,
                format!("the flank angle must lie between 0 and 180 deg, not {:.4} deg", angle.to_degrees()),
            ));
        }
        let mu = ctx.scalar(names.mu)?;
        let travel_m = match ctx.optional_scalar(names.travel)? {
            Some(travel) if travel > 0.0 => travel,
            _ => default_travel_m,
        };
        let contact_m = match ctx.optional_scalar(names.contact)? {
            Some(contact) if contact > 0.0 => contact,
            _ => travel_m / 20.0,
        };
        if contact_m >= travel_m {
            return Err(ctx.error(
                names.contact,
                format!("the contact width must lie between 0 and the travel {travel_m} m, not {contact_m} m"),
            ));
        }
        let half_angle_rad = angle / 2.0;
        let law = DetentLaw {
            balls: balls as f64,
            preload_n,
            rate_n_m,
            tan_half_angle: half_angle_rad.tan(),
            x_minus_mu: x_minus_mu(half_angle_rad, mu),
            travel_m,
            contact_m,
        };
        if law.x_minus_mu <= 0.0 {
            return Err(ctx.error(
                names.mu,
                format!(
                    "with alpha_b = {:.3} deg and mu_b = {mu} the groove is self-locking (X - mu_b = {:.4} <= 0 in eq. 16): \
                     no axial force pushes the ball out; use a flatter groove (larger alpha_b) or less friction",
                    angle.to_degrees(),
                    law.x_minus_mu
                ),
            ));
        }
        Ok(law)
    }

    /// Spring force on each ball with the sleeve at `|x| = distance` on the flank.
    pub(crate) fn spring_force(&self, distance_m: f64) -> f64 {
        let lift = distance_m.clamp(0.0, self.travel_m) / self.tan_half_angle;
        self.preload_n + self.rate_n_m * lift
    }

    /// Eq. 16 on the flank: the axial force that pushes the balls out at `|x| = distance`.
    fn push_out_force(&self, distance_m: f64) -> f64 {
        self.balls * self.spring_force(distance_m) / self.x_minus_mu
    }

    /// The largest force the detent resists with (at the crest): the force the sleeve
    /// needs to leave the groove.
    pub(crate) fn breakthrough_force(&self) -> f64 {
        self.push_out_force(self.travel_m)
    }

    /// Sleeve displacement beyond which the detent applies no force.
    pub(crate) fn reach(&self) -> f64 {
        self.travel_m + self.contact_m
    }
}

/// X - mu_b of eq. 16 for a groove of half flank angle `half_angle_rad` and ball
/// friction `mu`.
fn x_minus_mu(half_angle_rad: f64, mu: f64) -> f64 {
    let (s, c) = half_angle_rad.sin_cos();
    (s - mu * c) / (mu * s + c) - mu
}

/// Force with which the detent resists the displacement `x` (odd in x, positive for
/// x > 0): the sleeve feels `-detent_force(law, x)`.
pub(crate) fn detent_force(law: &DetentLaw, x: f64) -> f64 {
    let distance = x.abs();
    let magnitude = if distance < law.contact_m {
        law.push_out_force(law.contact_m) * distance / law.contact_m
    } else if distance <= law.travel_m {
        law.push_out_force(distance)
    } else if distance < law.reach() {
        law.push_out_force(law.travel_m) * (1.0 - (distance - law.travel_m) / law.contact_m)
    } else {
        0.0
    };
    magnitude.copysign(x)
}

#[derive(Clone)]
struct Detent {
    law: DetentLaw,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    Ok(Box::new(Detent { law: DetentLaw::from_params(ctx, &OWN_PARAMS, 0.0)? }))
}

impl Block for Detent {
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let x = ctx.u[X];
        y[FORCE] = -detent_force(&self.law, x);
        y[SPRING_FORCE] = self.law.spring_force(x.abs());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;

    fn build(params: &str) -> Box<dyn Block> {
        build_block(&TYPE, params).unwrap_or_else(|e| panic!("build failed: {}", e.message))
    }

    fn outputs(b: &dyn Block, x: f64) -> [f64; 2] {
        let mut y = [f64::NAN; 2];
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[x] }, &mut y);
        y
    }

    const DETENT: &str = "F_y = \"100 N\"\nk_y = \"20000 N/m\"\nn_s = 3\nalpha_b = \"90 deg\"\nmu_b = 0.1\n\
                          travel = \"2 mm\"\ncontact = \"0.2 mm\"";

    /// Eq. 16 at flank angle 90 deg and mu 0.1: X = (s - 0.1 c)/(0.1 s + c) = 0.9/1.1.
    fn eq16(spring: f64) -> f64 {
        3.0 * spring / (0.9 / 1.1 - 0.1)
    }

    #[test]
    fn force_follows_eq_16_on_the_flank_and_is_odd() {
        let b = build(DETENT);
        for x in [0.2e-3, 0.5e-3, 1.0e-3, 2.0e-3] {
            // Lift = x cot(45 deg) = x.
            let spring = 100.0 + 20000.0 * x;
            let [force, f_y] = outputs(b.as_ref(), x);
            assert!((f_y - spring).abs() < 1e-9, "F_y at {x}: {f_y}");
            assert!((force + eq16(spring)).abs() < 1e-9 * eq16(spring), "force at {x}: {force} vs {}", -eq16(spring));
            let [back, _] = outputs(b.as_ref(), -x);
            assert_eq!(back, -force, "odd");
        }
    }

    #[test]
    fn seated_zone_and_crest_are_linear_and_the_land_is_free() {
        let b = build(DETENT);
        let at_contact = eq16(100.0 + 20000.0 * 0.2e-3);
        let at_crest = eq16(100.0 + 20000.0 * 2.0e-3);
        assert_eq!(outputs(b.as_ref(), 0.0)[0], 0.0);
        assert!((outputs(b.as_ref(), 0.1e-3)[0] + at_contact / 2.0).abs() < 1e-9);
        assert!((outputs(b.as_ref(), 2.1e-3)[0] + at_crest / 2.0).abs() < 1e-9);
        assert_eq!(outputs(b.as_ref(), 2.2e-3)[0], 0.0);
        assert_eq!(outputs(b.as_ref(), 5e-3)[0], 0.0);
    }

    #[test]
    fn a_frictionless_ball_gives_cot_half_angle() {
        let b = build("F_y = \"50 N\"\nn_s = 1\nalpha_b = \"60 deg\"\nmu_b = 0\ntravel = \"1 mm\"");
        let expected = 50.0 / (30f64.to_radians().tan());
        assert!((outputs(b.as_ref(), 0.5e-3)[0] + expected).abs() < 1e-9);
    }

    #[test]
    fn bad_parameters_are_explained() {
        let message = |params: &str| match build_block(&TYPE, params) {
            Ok(_) => panic!("accepted {params}"),
            Err(e) => e.message.clone(),
        };
        let m = message("F_y = \"100 N\"\nalpha_b = \"20 deg\"\nmu_b = 0.3\ntravel = \"2 mm\"");
        assert!(m.contains("self-locking"), "{m}");
        let m = message("F_y = \"-1 N\"\ntravel = \"2 mm\"");
        assert!(m.contains("parameter `F_y` of block `test` must be > 0, not -1"), "{m}");
        let m = message("F_y = \"1 N\"\ntravel = \"2 mm\"\ncontact = \"3 mm\"");
        assert!(m.contains("contact width"), "{m}");
        let m = message("F_y = \"1 N\"\ntravel = \"2 mm\"\nn_s = 0");
        assert!(m.contains("parameter `n_s` of block `test` must be >= 1, not 0"), "{m}");
    }
}
