//! `lugre_friction`: the LuGre dynamic friction model on a rotating shaft (seed 003,
//! eq. 7, after Canudas de Wit et al. 1995).

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec, Partials, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "lugre_friction",
    category: "actuators",
    summary: "LuGre friction: bristle state with a Stribeck curve, speed in, friction torque out",
    description: "Seed 003, eq. 7 (friction T_f* on the actuator motor):\n\
        T_f = sigma0 z + sigma1 dz/dt + sigma2 w,\n\
        dz/dt = w - sigma0 |w| z / g(w),\n\
        g(w) = Fc + (Fs - Fc) exp(-(w / vs)^2)   (the seed writes sigma0 g_s(w) = g(w)).\n\
        State: bristle deflection z (rad). In steady sliding at speed w, z = sign(w) g(w) / sigma0 \
        and T_f = sign(w) g(w) + sigma2 w: the Stribeck curve, from Fs at rest down to Fc. For small \
        motions about rest (|z| much below Fs / sigma0) the bristles act as a spring of stiffness \
        sigma0 with damping sigma1 + sigma2 (pre-sliding). The friction opposes the speed, so \
        `torque` is connected with a + sign to the load of the shaft it acts on (dc_motor \
        `load_torque`).\n\
        The seed tunes sigma0, sigma1, sigma2, Fc, Fs and vs to its test bench without giving \
        values; the defaults are plausible for its 41 W actuator motor (motor torque 64 mN*m at \
        4 A): Coulomb 2 mN*m, static 3 mN*m, a bristle deflection of about 2 mrad at sliding. \
        Sliding at speed w makes z relax with rate sigma0 |w| / g(w) (1e5 1/s at 200 rad/s): \
        stiff, so prefer radau5, bdf or ode14x. Analytic partials are supplied (at w = 0 the \
        subgradient sign(0) = 0 is used). The speed input is direct feedthrough. No modes or events.",
    params: &[
        ParamSpec::optional(
            "Fc",
            ParamKind::Scalar(Some(Dim::TORQUE)),
            "0.002 N*m",
            "Coulomb friction torque f_Coulomb (N*m); assumed: not in the seed",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "Fs",
            ParamKind::Scalar(Some(Dim::TORQUE)),
            "0.003 N*m",
            "static (breakaway) friction torque f_static (N*m); >= Fc (assumed)",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "vs",
            ParamKind::Scalar(Some(Dim::ANGULAR_SPEED)),
            "2 rad/s",
            "Stribeck speed w_s (rad/s); assumed",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "sigma0",
            ParamKind::Scalar(Some(Dim::TORSIONAL_STIFFNESS)),
            "1.5 N*m/rad",
            "bristle stiffness sigma_0 (N*m/rad); assumed",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "sigma1",
            ParamKind::Scalar(Some(Dim::TORSIONAL_DAMPING)),
            "0.005 N*m*s/rad",
            "bristle damping sigma_1 (N*m*s/rad); assumed",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "sigma2",
            ParamKind::Scalar(Some(Dim::TORSIONAL_DAMPING)),
            "1e-5 N*m*s/rad",
            "viscous friction sigma_2 (N*m*s/rad); assumed",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional("z0", ParamKind::Scalar(Some(Dim::ANGLE)), "0 rad", "initial bristle deflection (rad)")
            .bounded(Bound::Finite),
    ],
    inputs: &[PortDecl::input("speed", "relative speed of the rubbing surfaces w")
        .dim(Dim::ANGULAR_SPEED)
        .feedthrough()],
    outputs: &[
        PortDecl::output("torque", "friction torque T_f, positive for positive speed (it opposes the motion)")
            .dim(Dim::TORQUE),
        PortDecl::output("deflection", "bristle deflection z (rad)").unit(SignalUnit::RADIAN),
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const SPEED: Input = Input::named(&SPEC, "speed");
const Y_TORQUE: Output = Output::named(&SPEC, "torque");
const Y_DEFLECTION: Output = Output::named(&SPEC, "deflection");

#[derive(Clone)]
struct LugreFriction {
    coulomb: f64,
    stribeck_rise: f64,
    stribeck_speed: f64,
    stiffness: f64,
    bristle_damping: f64,
    viscous: f64,
    z0: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let coulomb = ctx.scalar("Fc")?;
    let fs = ctx.scalar("Fs")?;
    if fs < coulomb {
        return Err(
            ctx.error("Fs", format!("the static friction Fs = {fs} is below the Coulomb friction Fc = {coulomb}"))
        );
    }
    Ok(Box::new(LugreFriction {
        coulomb,
        stribeck_rise: fs - coulomb,
        stribeck_speed: ctx.scalar("vs")?,
        stiffness: ctx.scalar("sigma0")?,
        bristle_damping: ctx.scalar("sigma1")?,
        viscous: ctx.scalar("sigma2")?,
        z0: ctx.scalar("z0")?,
    }))
}

impl LugreFriction {
    /// The Stribeck curve g(w) and its slope dg/dw.
    fn stribeck(&self, w: f64) -> (f64, f64) {
        let r = w / self.stribeck_speed;
        let decay = self.stribeck_rise * (-r * r).exp();
        (self.coulomb + decay, -2.0 * r / self.stribeck_speed * decay)
    }

    /// dz/dt at (z, w). g >= Fc > 0, so the division is safe for any input.
    fn bristle_rate(&self, z: f64, w: f64) -> f64 {
        let (g, _) = self.stribeck(w);
        w - self.stiffness * w.abs() * z / g
    }
}

impl Block for LugreFriction {
    fn num_states(&self) -> usize {
        1
    }

    fn state_names(&self) -> Vec<String> {
        vec!["z".into()]
    }

    fn initial_states(&self, x0: &mut [f64]) {
        x0[0] = self.z0;
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let (z, w) = (ctx.x[0], ctx.u[SPEED]);
        let rate = self.bristle_rate(z, w);
        y[Y_TORQUE] = self.stiffness * z + self.bristle_damping * rate + self.viscous * w;
        y[Y_DEFLECTION] = z;
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        dx[0] = self.bristle_rate(ctx.x[0], ctx.u[SPEED]);
    }

    fn partials(&self, ctx: &Ctx, p: &mut Partials) -> bool {
        let (z, w) = (ctx.x[0], ctx.u[SPEED]);
        let (g, dg) = self.stribeck(w);
        // d(|w| / g)/dw = sign(w) / g - |w| g' / g^2.
        let relax = self.stiffness * w.abs() / g;
        let drate_dw = 1.0 - self.stiffness * z * (w.signum() * f64::from(w != 0.0) / g - w.abs() * dg / (g * g));
        // One state and one input: the rows of the partials are the outputs.
        p.df_dx[0] = -relax;
        p.df_du[SPEED.index()] = drate_dw;
        p.dy_dx[Y_TORQUE.index()] = self.stiffness - self.bristle_damping * relax;
        p.dy_dx[Y_DEFLECTION.index()] = 1.0;
        p.dy_du[Y_TORQUE.index() * p.n_inputs + SPEED.index()] = self.bristle_damping * drate_dw + self.viscous;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ModelErrorKind;

    fn build(params: &str) -> Box<dyn Block> {
        match build_block(&TYPE, params) {
            Ok(b) => b,
            Err(e) => panic!("build failed: {}", e.message),
        }
    }

    fn eval(b: &dyn Block, z: f64, w: f64) -> (f64, f64) {
        let ctx = Ctx { t: 0.0, x: &[z], u: &[w] };
        let (mut y, mut dz) = ([f64::NAN; 2], [f64::NAN]);
        b.outputs(&ctx, &mut y);
        b.derivatives(&ctx, &mut dz);
        (y[Y_TORQUE], dz[0])
    }

    const PARAMS: &str = "Fc = 1.0\nFs = 1.5\nvs = 0.1\nsigma0 = 1e5\nsigma1 = 300.0\nsigma2 = 0.4";

    #[test]
    fn stribeck_curve_is_the_sliding_steady_state() {
        let b = build(PARAMS);
        for w in [-2.0, -0.1, 0.03, 0.1, 0.25, 3.0] {
            // g(w) = 1 + 0.5 exp(-(w/0.1)^2); z_ss = sign(w) g / sigma0 makes dz/dt = 0.
            let g = 1.0 + 0.5 * f64::exp(-(w / 0.1) * (w / 0.1));
            let z = w.signum() * g / 1e5;
            let (torque, dz) = eval(b.as_ref(), z, w);
            assert!(dz.abs() < 1e-12, "w = {w}: dz/dt = {dz}");
            let expected = w.signum() * g + 0.4 * w;
            assert!((torque - expected).abs() < 1e-12, "w = {w}: {torque} vs {expected}");
        }
        // At w = vs the curve has fallen to Fc + (Fs - Fc)/e.
        let z = (1.0 + 0.5 / std::f64::consts::E) / 1e5;
        assert!((eval(b.as_ref(), z, 0.1).0 - (1.0 + 0.5 / std::f64::consts::E + 0.04)).abs() < 1e-12);
    }

    #[test]
    fn hand_computed_transient_point() {
        let b = build(PARAMS);
        // z = 5e-6, w = 0.2: g = 1 + 0.5 e^-4 = 1.009157819; |w| sigma0 z / g = 0.2*0.5/g
        let g = 1.0 + 0.5 * f64::exp(-4.0);
        let dz = 0.2 - 0.2 * 1e5 * 5e-6 / g;
        let (torque, rate) = eval(b.as_ref(), 5e-6, 0.2);
        assert!((rate - dz).abs() < 1e-14);
        assert!((torque - (0.5 + 300.0 * dz + 0.08)).abs() < 1e-12, "{torque}");
        assert!((dz - 0.100_907_4).abs() < 1e-6, "{dz}");
    }

    #[test]
    fn presliding_acts_as_spring_sigma0() {
        let b = build(PARAMS);
        // At rest the bristles are a spring: T = sigma0 z, and dz/dt = w exactly.
        let (torque, dz) = eval(b.as_ref(), 3e-6, 0.0);
        assert_eq!(torque, 0.3);
        assert_eq!(dz, 0.0);
        let (_, dz) = eval(b.as_ref(), 0.0, 1e-3);
        assert_eq!(dz, 1e-3, "no deflection, no relaxation: z follows the motion");
        let b = build("z0 = \"0.2 mrad\"");
        let mut x0 = [f64::NAN];
        b.initial_states(&mut x0);
        assert!((x0[0] - 2e-4).abs() < 1e-18);
        assert!(b.ports(&SPEC).inputs[SPEED.index()].feedthrough);
    }

    #[test]
    fn partials_match_finite_differences() {
        let b = build(PARAMS);
        for (z, w) in [(5e-6, 0.2), (-8e-6, -0.05), (1e-5, 0.0013), (2e-6, -3.0)] {
            let mut p = Partials::new(1, 1, 2);
            assert!(b.partials(&Ctx { t: 0.0, x: &[z], u: &[w] }, &mut p));
            let (t0, f0) = eval(b.as_ref(), z, w);
            let hz = 1e-12;
            let (tz, fz) = eval(b.as_ref(), z + hz, w);
            let hw = 1e-8;
            let (tw, fw) = eval(b.as_ref(), z, w + hw);
            let close = |a: f64, fd: f64| (a - fd).abs() <= 1e-4 * fd.abs().max(1.0);
            assert!(close(p.df_dx[0], (fz - f0) / hz), "df/dz at {z}, {w}: {} vs {}", p.df_dx[0], (fz - f0) / hz);
            assert!(close(p.df_du[0], (fw - f0) / hw), "df/dw at {z}, {w}: {} vs {}", p.df_du[0], (fw - f0) / hw);
            assert!(close(p.dy_dx[0], (tz - t0) / hz), "dT/dz at {z}, {w}");
            assert!(close(p.dy_du[0], (tw - t0) / hw), "dT/dw at {z}, {w}: {} vs {}", p.dy_du[0], (tw - t0) / hw);
            assert_eq!(p.dy_dx[1], 1.0);
        }
    }

    #[test]
    fn rejects_non_physical_parameters() {
        for (params, name) in [
            ("Fc = 0", "Fc"),
            ("Fc = 0.01\nFs = 0.005", "Fs"),
            ("vs = \"0 rad/s\"", "vs"),
            ("sigma0 = -1", "sigma0"),
            ("sigma1 = \"-0.1 N*m*s/rad\"", "sigma1"),
            ("z0 = \"inf\"", "z0"),
        ] {
            let Err(e) = build_block(&TYPE, params) else { panic!("accepted {params}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue, "{params}: {}", e.message);
            assert!(e.message.contains(name), "{params}: {}", e.message);
        }
        let Err(e) = build_block(&TYPE, "Fc = \"1 N\"") else { panic!("accepted a force") };
        assert_eq!(e.kind, ModelErrorKind::Dimension);
    }
}
