//! `piston`: a translational mass (valve spool, clutch or damper piston) driven by
//! pressures on its areas, with a preloaded spring, damping and end stops.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCtx, ModelError, ParamKind, ParamSpec,
    Partials, Port, Ports,
};

use super::end_stops::EndStops;
use super::MAX_LIKE_PORTS;

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "piston",
    category: "hydraulics",
    summary: "Spool or piston: mass with pressure forces, preloaded spring, damping and end stops",
    description: "Seed 002 eq. 3.20 (spool) and 3.21 (damper piston), seed 000 eq. 5 (clutch piston):\n\
        dx/dt = v, m dv/dt = F, F = sum_i A_i p_i + f_ext - k x - F_0 - c v - F_c tanh(v / v_c),\n\
        with signed areas A_i (positive: p_i pushes towards +x), spring stiffness k (the net of \
        all springs, e.g. K - K_r of eq. 3.20) and preload F_0 (the spring force at x = 0, \
        pushing towards -x when positive), viscous damping c, and a seal or land friction F_c \
        against the motion, smoothed over v_c (as the seal drag of seed 000 eq. 5).\n\
        End stops (modes free / at lower / at upper): zero crossings x - upper (rising) and \
        x - lower (falling) end mode free, clamp x to the stop and reset v = 0 (a plastic \
        impact, logged with the impact speed); at a stop dx/dt = dv/dt = 0 until the net force \
        at rest F(v = 0) crosses zero away from it (falling at the upper stop, rising at the \
        lower one). Event iteration puts a mass at or past a stop and pushed into it into the \
        stop mode, so a simulation may start at a stop. With no finite stop the block has \
        no modes.\n\
        Outputs are the states, so no input is direct feedthrough.",
    params: &[
        ParamSpec::required("mass", ParamKind::Scalar(Some(Dim::MASS)), "m: moving mass (spool plus solenoid core)")
            .bounded(Bound::Positive),
        ParamSpec::required(
            "areas",
            ParamKind::List(Some(Dim::AREA)),
            "A_i: one signed area per pressure input p1..pN (`p` for one); at most 256",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional("spring_stiffness", ParamKind::Scalar(Some(Dim::STIFFNESS)), "0 N/m", "k")
            .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "spring_preload",
            ParamKind::Scalar(Some(Dim::FORCE)),
            "0 N",
            "F_0: spring force at x = 0, towards -x when positive",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional("damping", ParamKind::Scalar(Some(Dim::DAMPING)), "0 N*s/m", "c: viscous damping")
            .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "friction_force",
            ParamKind::Scalar(Some(Dim::FORCE)),
            "0 N",
            "F_c: friction against the motion at speeds well above v_c",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "friction_velocity",
            ParamKind::Scalar(Some(Dim::SPEED)),
            "1 mm/s",
            "v_c: speed scale of the tanh friction",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional("lower_stop", ParamKind::Scalar(Some(Dim::LENGTH)), "-inf", "lower end stop; -inf: none"),
        ParamSpec::optional("upper_stop", ParamKind::Scalar(Some(Dim::LENGTH)), "inf", "upper end stop; inf: none"),
        ParamSpec::optional("x0", ParamKind::Scalar(Some(Dim::LENGTH)), "0 m", "initial position, between the stops")
            .bounded(Bound::Finite),
        ParamSpec::optional("v0", ParamKind::Scalar(Some(Dim::SPEED)), "0 m/s", "initial velocity")
            .bounded(Bound::Finite),
        ParamSpec::optional(
            "external_force",
            ParamKind::Bool,
            "false",
            "add a `force` input f_ext (a solenoid, a clutch pack reaction)",
        ),
    ],
    // The optional `force` comes before the numbered pressures: an absent input keeps the
    // slot its declaration gives it, which only a port ahead of the pattern has.
    inputs: &[
        PortDecl::input("force", "external force f_ext towards +x (only with external_force = true)")
            .dim(Dim::FORCE)
            .optional(),
        PortDecl::input("p1..pN", "pressures on the areas A_i (`p` for one area)").dim(Dim::PRESSURE),
    ],
    outputs: &[PortDecl::output("x", "position").dim(Dim::LENGTH), PortDecl::output("v", "velocity").dim(Dim::SPEED)],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const FORCE: Input = Input::named(&SPEC, "force");
/// The declared pattern of the pressure inputs, and the slot of the first of them.
const PRESSURES: usize = Input::named(&SPEC, "p1..pN").index();
const X: Output = Output::named(&SPEC, "x");
const V: Output = Output::named(&SPEC, "v");

/// States: position and velocity.
const S_X: usize = 0;
const S_V: usize = 1;

#[derive(Clone)]
struct Piston {
    mass_kg: f64,
    areas_m2: Vec<f64>,
    stiffness_n_m: f64,
    preload_n: f64,
    damping_n_s_m: f64,
    friction_n: f64,
    friction_velocity_m_s: f64,
    external_force: bool,
    x0_m: f64,
    v0_m_s: f64,
    stops: EndStops,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let areas = ctx.list("areas")?;
    if areas.is_empty() || areas.len() as i64 > MAX_LIKE_PORTS {
        return Err(ctx.error("areas", format!("`areas` needs 1 to {MAX_LIKE_PORTS} areas, found {}", areas.len())));
    }
    let lower = ctx.scalar("lower_stop")?;
    let upper = ctx.scalar("upper_stop")?;
    if lower.is_nan() || upper.is_nan() || lower == f64::INFINITY || upper == f64::NEG_INFINITY {
        return Err(
            ctx.error("lower_stop", "the stops must be numbers, the lower one below +inf, the upper above -inf")
        );
    }
    if lower >= upper {
        return Err(ctx.error("lower_stop", format!("the lower stop {lower} m is not below the upper stop {upper} m")));
    }
    let x0_m = ctx.scalar("x0")?;
    if x0_m < lower || x0_m > upper {
        return Err(ctx.error("x0", format!("x0 = {x0_m} m is outside the stops [{lower}, {upper}] m")));
    }
    Ok(Box::new(Piston {
        mass_kg: ctx.scalar("mass")?,
        areas_m2: areas.to_vec(),
        stiffness_n_m: ctx.scalar("spring_stiffness")?,
        preload_n: ctx.scalar("spring_preload")?,
        damping_n_s_m: ctx.scalar("damping")?,
        friction_n: ctx.scalar("friction_force")?,
        friction_velocity_m_s: ctx.scalar("friction_velocity")?,
        external_force: ctx.boolean("external_force")?,
        x0_m,
        v0_m_s: ctx.scalar("v0")?,
        stops: EndStops::new(lower, upper),
    }))
}

impl Piston {
    /// Input of the pressure on area `i`.
    fn pressure(i: usize) -> Input {
        Input::nth(PRESSURES + i)
    }

    /// Net force at position x and velocity v.
    fn force(&self, x: f64, v: f64, u: &[f64]) -> f64 {
        let mut f: f64 = self.areas_m2.iter().enumerate().map(|(i, a)| a * u[Self::pressure(i)]).sum();
        if self.external_force {
            f += u[FORCE];
        }
        f - self.stiffness_n_m * x
            - self.preload_n
            - self.damping_n_s_m * v
            - self.friction_n * (v / self.friction_velocity_m_s).tanh()
    }
}

impl Block for Piston {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        let mut ports = Ports::declared(spec).without(FORCE, self.external_force);
        ports.inputs.truncate(PRESSURES);
        ports.inputs.extend(Port::numbered(&spec.inputs[PRESSURES], self.areas_m2.len()));
        ports
    }

    fn num_states(&self) -> usize {
        2
    }

    fn state_names(&self) -> Vec<String> {
        vec!["x".into(), "v".into()]
    }

    fn initial_states(&self, x0: &mut [f64]) {
        x0[S_X] = self.x0_m;
        x0[S_V] = self.v0_m_s;
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[X] = ctx.x[S_X];
        y[V] = ctx.x[S_V];
    }

    fn outputs_are_states(&self) -> Option<Vec<usize>> {
        let mut states = vec![0; 2];
        states[X.index()] = S_X;
        states[V.index()] = S_V;
        Some(states)
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        if self.stops.free() {
            dx[S_X] = ctx.x[S_V];
            dx[S_V] = self.force(ctx.x[S_X], ctx.x[S_V], ctx.u) / self.mass_kg;
        } else {
            dx[S_X] = 0.0;
            dx[S_V] = 0.0;
        }
    }

    fn partials(&self, ctx: &Ctx, p: &mut Partials) -> bool {
        let n = p.n_states;
        p.dy_dx[X.index() * n + S_X] = 1.0;
        p.dy_dx[V.index() * n + S_V] = 1.0;
        if !self.stops.free() {
            return true;
        }
        let m = self.mass_kg;
        let sech = 1.0 / (ctx.x[S_V] / self.friction_velocity_m_s).cosh();
        let friction_slope = self.friction_n / self.friction_velocity_m_s * sech * sech;
        p.df_dx[S_X * n + S_V] = 1.0;
        p.df_dx[S_V * n + S_X] = -self.stiffness_n_m / m;
        p.df_dx[S_V * n + S_V] = -(self.damping_n_s_m + friction_slope) / m;
        let row = S_V * p.n_inputs;
        for (i, a) in self.areas_m2.iter().enumerate() {
            p.df_du[row + Self::pressure(i).index()] = a / m;
        }
        if self.external_force {
            p.df_du[row + FORCE.index()] = 1.0 / m;
        }
        true
    }

    fn num_zero_crossings(&self) -> usize {
        self.stops.num_zero_crossings()
    }

    fn zero_crossing_direction(&self, index: usize) -> Direction {
        EndStops::direction(index)
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        EndStops::name(index)
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        if self.stops.limited() {
            self.stops.zero_crossings(ctx.x[S_X], self.force(ctx.x[S_X], 0.0, ctx.u), z);
        }
    }

    fn has_modes(&self) -> bool {
        self.stops.limited()
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let force_at_rest = self.force(ev.x[S_X], 0.0, ev.u);
        let index = EndStops::own_index(ev.cause);
        self.stops.on_event(ev, index, S_X, S_V, force_at_rest);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ports::PortRole;
    use blocksim_engine::{EventCause, ModelErrorKind};

    use crate::hydraulics::end_stops::{ZC_LEAVE_UPPER, ZC_REACH_UPPER};

    fn build(params: &str) -> Box<dyn Block> {
        build_block(&TYPE, params).unwrap_or_else(|e| panic!("build failed: {}", e.message))
    }

    fn deriv(b: &dyn Block, x: [f64; 2], u: &[f64]) -> [f64; 2] {
        let mut dx = [f64::NAN; 2];
        b.derivatives(&Ctx { t: 0.0, x: &x, u }, &mut dx);
        dx
    }

    /// The VFS spool of seed 002 eq. 3.20 in round numbers: feedback areas on both ends.
    const SPOOL: &str = "mass = \"20 g\"\nareas = [\"-50 mm^2\", \"38 mm^2\"]\nspring_stiffness = \"2000 N/m\"\n\
                         spring_preload = \"1 N\"\ndamping = \"2 N*s/m\"\nexternal_force = true\n\
                         lower_stop = \"0 mm\"\nupper_stop = \"1 mm\"";

    #[test]
    fn force_balance_of_seed_002_eq_3_20() {
        let b = build(SPOOL);
        let ports = b.ports(&SPEC);
        let names: Vec<_> = ports.inputs.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["force", "p1", "p2"]);
        assert!(ports.inputs.iter().all(|p| p.is_connectable() && !p.feedthrough));
        assert_eq!(ports.inputs[1].dim, Some(Dim::PRESSURE));
        // F = -50e-6 * 6e5 + 38e-6 * 5e5 + 12 - 2000 * 4e-4 - 1 - 2 * 0.05 = -30 + 19 + 12 - 0.8 - 1 - 0.1.
        let d = deriv(b.as_ref(), [4e-4, 0.05], &[12.0, 6e5, 5e5]);
        assert_eq!(d[0], 0.05);
        assert!((d[1] - (-0.9) / 0.02).abs() < 1e-9, "{}", d[1]);
        let b = build("mass = 1\nareas = [\"1 cm^2\"]\nfriction_force = \"10 N\"\nfriction_velocity = \"1 m/s\"");
        let ports = b.ports(&SPEC);
        let names: Vec<_> = ports.inputs.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["force", "p"]);
        assert_eq!(ports.inputs[FORCE.index()].role, PortRole::Absent, "no external_force: the slot stays, absent");
        let d = deriv(b.as_ref(), [0.0, 0.5], &[0.0, 1e5]);
        assert!((d[1] - (10.0 - 10.0 * 0.5f64.tanh())).abs() < 1e-12);
        assert!(!b.has_modes());
    }

    #[test]
    fn stop_holds_until_the_force_reverses() {
        let mut b = build(SPOOL);
        assert_eq!(b.num_zero_crossings(), 4);
        let names: Vec<_> = (0..4).map(|i| b.zero_crossing_name(i).unwrap()).collect();
        assert_eq!(names, ["reach_upper", "reach_lower", "leave_upper", "leave_lower"]);
        assert_eq!(b.zero_crossing_name(ZC_LEAVE_UPPER.index()).as_deref(), Some("leave_upper"));
        let u = [20.0, 1e5, 1e5];
        let mut msgs = Vec::new();
        let mut x = [1e-3 + 1e-12, 0.2];
        let cause = EventCause::ZeroCrossing { index: ZC_REACH_UPPER, direction: Direction::Rising };
        let mut ev = EventCtx::new(0.0, cause, &mut x, &u, &mut msgs);
        b.on_event(&mut ev);
        assert!(ev.has_changed());
        assert_eq!(x, [1e-3, 0.0]);
        assert_eq!(deriv(b.as_ref(), x, &u), [0.0, 0.0]);
        let mut z = [0.0; 4];
        b.zero_crossings(&Ctx { t: 0.0, x: &x, u: &u }, &mut z);
        // At rest: -5 + 3.8 + 20 - 2 - 1 = 15.8 N into the stop.
        assert!((z[ZC_LEAVE_UPPER] - 15.8).abs() < 1e-9, "{z:?}");
        let weak = [1.0, 1e5, 1e5];
        let mut ev = EventCtx::new(0.0, EventCause::ModeCheck, &mut x, &weak, &mut msgs);
        b.on_event(&mut ev);
        assert!(ev.has_changed(), "released");
        assert!(deriv(b.as_ref(), x, &weak)[1] < 0.0);
    }

    #[test]
    fn partials_match_finite_differences() {
        let b = build(&format!("{SPOOL}\nfriction_force = \"0.5 N\"\nfriction_velocity = \"0.1 m/s\""));
        let (x, u) = ([4e-4, 0.05], [12.0, 6e5, 5e5]);
        let mut p = Partials::new(2, 3, 2);
        assert!(b.partials(&Ctx { t: 0.0, x: &x, u: &u }, &mut p));
        let f0 = deriv(b.as_ref(), x, &u);
        for j in 0..2 {
            let mut xp = x;
            let h = 1e-7 * x[j].abs();
            xp[j] += h;
            let f1 = deriv(b.as_ref(), xp, &u);
            for i in 0..2 {
                let fd = (f1[i] - f0[i]) / h;
                assert!((p.df_dx[i * 2 + j] - fd).abs() < 1e-5 * fd.abs().max(1.0), "df{i}/dx{j}");
            }
        }
        // Row v of df/du, inputs (force, p1, p2).
        assert!((p.df_du[3 + 1] - (-50e-6 / 0.02)).abs() < 1e-12);
        assert!((p.df_du[3 + 2] - 38e-6 / 0.02).abs() < 1e-12);
        assert!((p.df_du[3 + FORCE.index()] - 50.0).abs() < 1e-12);
        assert_eq!(p.df_du[..3], [0.0; 3], "no input enters dx/dt = v");
    }

    #[test]
    fn rejects_bad_parameters() {
        for (body, needle) in [
            ("mass = 0\nareas = [1]", "mass"),
            ("mass = 1\nareas = []", "areas"),
            ("mass = 1\nareas = [1]\nlower_stop = 1\nupper_stop = 0", "not below"),
            ("mass = 1\nareas = [1]\nlower_stop = 0\nx0 = -1", "outside"),
            ("mass = 1\nareas = [1]\ndamping = -1", "damping"),
        ] {
            let Err(e) = build_block(&TYPE, body) else { panic!("accepted {body}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue, "{body}");
            assert!(e.message.contains(needle), "{body}: {}", e.message);
        }
    }
}
