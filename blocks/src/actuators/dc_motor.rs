//! `dc_motor`: a permanent-magnet DC motor with its armature circuit and the shaft
//! inertia it drives (seed 003, eq. 3, 5-6).

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec, Partials, SignalUnit,
};

/// V*s/rad and N*m/A: the same SI dimension (kg*m^2/(s^2*A)), as they must be for a
/// motor that converts power without loss.
const MOTOR_CONSTANT: Dim = Dim { m: 2, kg: 1, s: -2, a: -1, k: 0 };

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "dc_motor",
    category: "actuators",
    summary: "DC motor: armature circuit and shaft inertia, driven by a voltage against a load torque",
    description: "Armature (seed 003, eq. 5): L di/dt = u - ke w - R i.\n\
        Torque (eq. 6): T_m = kt i.\n\
        Shaft (eq. 3 with the actuator's reaction and friction collected in the load): \
        J dw/dt = T_m - T_load - b w, dtheta/dt = w.\n\
        States: current i, speed w, angle theta. The motor owns the inertia of the whole \
        actuation route referred to the motor shaft, J = J_a* = J_a / N_ae^2 (eq. 4; seed \
        table: 4e-5 kg*m^2), so that blocks loading it (self_energizing_actuator, \
        lugre_friction) are maps from its angle and speed to torques, summed into \
        `load_torque`. Neither input is direct feedthrough: every output is a state or \
        kt times one, so the motor closes loops through the actuator and the friction \
        without an algebraic loop.\n\
        Step response (T_load = 0): the characteristic polynomial is \
        (L s + R)(J s + b) + ke kt; with b = 0 the final speed is u / ke. The electrical \
        time constant L/R (0.44 ms) is far below the mechanical one R J / (ke kt) (0.14 s) \
        for the seed's values, so the system is stiff: prefer radau5, bdf or ode14x. \
        Analytic partials are supplied. No modes or events.",
    params: &[
        ParamSpec::optional(
            "L",
            ParamKind::Scalar(Some(Dim::INDUCTANCE)),
            "0.4 mH",
            "armature inductance L_m (H); seed 003 table",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "R",
            ParamKind::Scalar(Some(Dim::RESISTANCE)),
            "0.9 Ohm",
            "armature resistance R_m (Ohm); seed 003 table",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "ke",
            ParamKind::Scalar(Some(MOTOR_CONSTANT)),
            "0.016 V*s/rad",
            "back-emf constant k_e (V*s/rad); seed 003 table",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "kt",
            ParamKind::Scalar(Some(MOTOR_CONSTANT)),
            "0.016 N*m/A",
            "torque constant k_t (N*m/A); seed 003 table",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "J",
            ParamKind::Scalar(Some(Dim::INERTIA)),
            "4e-5 kg*m^2",
            "inertia on the motor shaft, J_a* of eq. 4 (kg*m^2); seed 003 table",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "b",
            ParamKind::Scalar(Some(Dim::TORSIONAL_DAMPING)),
            "0 N*m*s/rad",
            "viscous bearing damping (N*m*s/rad); the seed puts all friction in LuGre's T_f*",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional("i0", ParamKind::Scalar(Some(Dim::CURRENT)), "0 A", "initial current (A)")
            .bounded(Bound::Finite),
        ParamSpec::optional("w0", ParamKind::Scalar(Some(Dim::ANGULAR_SPEED)), "0 rad/s", "initial speed (rad/s)")
            .bounded(Bound::Finite),
        ParamSpec::optional("theta0", ParamKind::Scalar(Some(Dim::ANGLE)), "0 rad", "initial angle (rad)")
            .bounded(Bound::Finite),
    ],
    inputs: &[
        PortDecl::input("voltage", "terminal voltage u_m").dim(Dim::VOLTAGE),
        PortDecl::input(
            "load_torque",
            "torque the load exerts against the motor, T_load; positive opposes positive speed",
        )
        .dim(Dim::TORQUE),
    ],
    outputs: &[
        PortDecl::output("current", "armature current i").dim(Dim::CURRENT),
        PortDecl::output("torque", "electromagnetic torque T_m = kt i").dim(Dim::TORQUE),
        PortDecl::output("speed", "shaft speed w").dim(Dim::ANGULAR_SPEED),
        PortDecl::output("angle", "shaft angle theta (rad)").unit(SignalUnit::RADIAN),
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN_VOLTAGE: Input = Input::named(&SPEC, "voltage");
const IN_LOAD: Input = Input::named(&SPEC, "load_torque");

const X_CURRENT: usize = 0;
const X_SPEED: usize = 1;
const X_ANGLE: usize = 2;

const Y_CURRENT: Output = Output::named(&SPEC, "current");
const Y_TORQUE: Output = Output::named(&SPEC, "torque");
const Y_SPEED: Output = Output::named(&SPEC, "speed");
const Y_ANGLE: Output = Output::named(&SPEC, "angle");

#[derive(Clone)]
struct DcMotor {
    inductance: f64,
    resistance: f64,
    back_emf_constant: f64,
    torque_constant: f64,
    inertia: f64,
    damping: f64,
    initial: [f64; 3],
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    Ok(Box::new(DcMotor {
        inductance: ctx.scalar("L")?,
        resistance: ctx.scalar("R")?,
        back_emf_constant: ctx.scalar("ke")?,
        torque_constant: ctx.scalar("kt")?,
        inertia: ctx.scalar("J")?,
        damping: ctx.scalar("b")?,
        initial: [ctx.scalar("i0")?, ctx.scalar("w0")?, ctx.scalar("theta0")?],
    }))
}

impl Block for DcMotor {
    fn num_states(&self) -> usize {
        3
    }

    fn state_names(&self) -> Vec<String> {
        vec!["current".into(), "speed".into(), "angle".into()]
    }

    fn initial_states(&self, x0: &mut [f64]) {
        x0.copy_from_slice(&self.initial);
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[Y_CURRENT] = ctx.x[X_CURRENT];
        y[Y_TORQUE] = self.torque_constant * ctx.x[X_CURRENT];
        y[Y_SPEED] = ctx.x[X_SPEED];
        y[Y_ANGLE] = ctx.x[X_ANGLE];
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        let (i, w) = (ctx.x[X_CURRENT], ctx.x[X_SPEED]);
        let (u, load) = (ctx.u[IN_VOLTAGE], ctx.u[IN_LOAD]);
        dx[X_CURRENT] = (u - self.back_emf_constant * w - self.resistance * i) / self.inductance;
        dx[X_SPEED] = (self.torque_constant * i - load - self.damping * w) / self.inertia;
        dx[X_ANGLE] = w;
    }

    fn partials(&self, _ctx: &Ctx, p: &mut Partials) -> bool {
        let n = p.n_states;
        p.df_dx[X_CURRENT * n + X_CURRENT] = -self.resistance / self.inductance;
        p.df_dx[X_CURRENT * n + X_SPEED] = -self.back_emf_constant / self.inductance;
        p.df_dx[X_SPEED * n + X_CURRENT] = self.torque_constant / self.inertia;
        p.df_dx[X_SPEED * n + X_SPEED] = -self.damping / self.inertia;
        p.df_dx[X_ANGLE * n + X_SPEED] = 1.0;
        let m = p.n_inputs;
        p.df_du[X_CURRENT * m + IN_VOLTAGE.index()] = 1.0 / self.inductance;
        p.df_du[X_SPEED * m + IN_LOAD.index()] = -1.0 / self.inertia;
        p.dy_dx[Y_CURRENT.index() * n + X_CURRENT] = 1.0;
        p.dy_dx[Y_TORQUE.index() * n + X_CURRENT] = self.torque_constant;
        p.dy_dx[Y_SPEED.index() * n + X_SPEED] = 1.0;
        p.dy_dx[Y_ANGLE.index() * n + X_ANGLE] = 1.0;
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

    fn derivatives(b: &dyn Block, x: &[f64; 3], u: &[f64; 2]) -> [f64; 3] {
        let mut dx = [f64::NAN; 3];
        b.derivatives(&Ctx { t: 0.0, x, u }, &mut dx);
        dx
    }

    #[test]
    fn seed_defaults_give_eq_5_and_6() {
        let b = build("");
        let mut x0 = [f64::NAN; 3];
        b.initial_states(&mut x0);
        assert_eq!(x0, [0.0; 3]);
        // i = 2 A, w = 100 rad/s, u = 3 V, load 0.01 N*m:
        // di/dt = (3 - 0.016*100 - 0.9*2) / 0.4e-3 = -0.4 / 0.4e-3 = -1000 A/s
        // dw/dt = (0.016*2 - 0.01) / 4e-5 = 0.022 / 4e-5 = 550 rad/s^2
        let dx = derivatives(b.as_ref(), &[2.0, 100.0, 7.0], &[3.0, 0.01]);
        assert!((dx[0] - -1000.0).abs() < 1e-9, "{dx:?}");
        assert!((dx[1] - 550.0).abs() < 1e-9, "{dx:?}");
        assert_eq!(dx[2], 100.0);
        let mut y = [f64::NAN; 4];
        // Inputs NaN: the outputs must not read them (neither is feedthrough).
        b.outputs(&Ctx { t: 0.0, x: &[2.0, 100.0, 7.0], u: &[f64::NAN, f64::NAN] }, &mut y);
        assert_eq!(y, [2.0, 0.032, 100.0, 7.0]);
        let ports = b.ports(&SPEC);
        assert!(ports.inputs.iter().all(|p| !p.feedthrough));
        assert_eq!(ports.outputs.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(), SPEC_OUTPUTS);
    }

    const SPEC_OUTPUTS: [&str; 4] = ["current", "torque", "speed", "angle"];

    #[test]
    fn stall_and_no_load_equilibria() {
        // Stalled (w = 0): i = u / R makes di/dt vanish. Free running without load or
        // damping: w = u / ke at i = 0.
        let b = build("R = \"2 Ohm\"\nke = \"0.05 V*s/rad\"\nkt = \"0.05 N*m/A\"\nb = \"1e-4 N*m*s/rad\"");
        let dx = derivatives(b.as_ref(), &[6.0, 0.0, 0.0], &[12.0, 0.3]);
        assert_eq!(dx[0], 0.0);
        assert!((dx[1] - 0.0).abs() < 1e-9, "stall torque 0.3 N*m balances the load: {dx:?}");
        // With damping b the free-running equilibrium is w = kt u / (R b + ke kt).
        let w = 0.05 * 12.0 / (2.0 * 1e-4 + 0.05 * 0.05);
        let i = 1e-4 * w / 0.05;
        let dx = derivatives(b.as_ref(), &[i, w, 0.0], &[12.0, 0.0]);
        assert!(dx[0].abs() < 1e-9 && dx[1].abs() < 1e-9, "{dx:?}");
    }

    #[test]
    fn partials_match_finite_differences() {
        let b = build("b = \"2e-4 N*m*s/rad\"");
        let (x, u) = ([1.5, 40.0, 3.0], [2.5, 0.02]);
        let mut p = Partials::new(3, 2, 4);
        assert!(b.partials(&Ctx { t: 0.0, x: &x, u: &u }, &mut p));
        let f0 = derivatives(b.as_ref(), &x, &u);
        for j in 0..3 {
            let mut xp = x;
            xp[j] += 1e-6;
            let f1 = derivatives(b.as_ref(), &xp, &u);
            for i in 0..3 {
                let fd = (f1[i] - f0[i]) / 1e-6;
                assert!((p.df_dx[i * 3 + j] - fd).abs() <= 1e-6 * fd.abs().max(1.0), "df{i}/dx{j}");
            }
        }
        for j in 0..2 {
            let mut up = u;
            up[j] += 1e-6;
            let f1 = derivatives(b.as_ref(), &x, &up);
            for i in 0..3 {
                let fd = (f1[i] - f0[i]) / 1e-6;
                assert!((p.df_du[i * 2 + j] - fd).abs() <= 1e-6 * fd.abs().max(1.0), "df{i}/du{j}");
            }
        }
        assert_eq!(p.dy_dx[Y_TORQUE.index() * 3 + X_CURRENT], 0.016);
        assert!(p.dy_du.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn rejects_non_physical_parameters() {
        for (params, name) in [
            ("L = 0", "L"),
            ("R = \"-1 Ohm\"", "R"),
            ("J = \"inf\"", "J"),
            ("kt = \"-0.01 N*m/A\"", "kt"),
            ("b = \"-1 N*m*s/rad\"", "b"),
            ("w0 = \"inf\"", "w0"),
        ] {
            let Err(e) = build_block(&TYPE, params) else { panic!("accepted {params}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue, "{params}");
            assert!(e.message.contains(&format!("`{name}`")), "{params}: {}", e.message);
        }
        let Err(e) = build_block(&TYPE, "ke = \"0.016 N*m\"") else { panic!("accepted a torque for ke") };
        assert_eq!(e.kind, ModelErrorKind::Dimension);
    }

    #[test]
    fn bounded_parameters_are_refused_where_written() {
        // The bounds of the spec, checked before the constructor, at the value's place.
        for (params, message, line) in [
            ("L = \"0.4 mH\"\nR = \"-0.9 Ohm\"", "parameter `R` of block `test` must be > 0, not -0.9", 2),
            ("b = \"-1 N*m*s/rad\"", "parameter `b` of block `test` must be >= 0, not -1", 1),
            (
                "J = \"4e-5 kg*m^2\"\n\ntheta0 = \"inf\"",
                "parameter `theta0` of block `test` must be finite, not inf",
                3,
            ),
        ] {
            let Err(e) = build_block(&TYPE, params) else { panic!("accepted {params}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue, "{params}");
            assert!(e.message.contains(message), "{params}: {}", e.message);
            assert!(e.label.starts_with("outside "), "{params}: label {}", e.label);
            let at = e.location.clone().unwrap_or_default();
            assert!(at.starts_with(&format!("<test>:{line}:")), "{params}: at {at}");
        }
    }
}
