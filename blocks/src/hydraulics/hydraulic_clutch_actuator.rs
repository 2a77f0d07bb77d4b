//! `hydraulic_clutch_actuator`: the lumped electro-hydraulic clutch actuator of seed 000
//! (eq. 5-9, Table 1): piston, seal drag, return spring, centrifugal pressure, orifice feed.

use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCause, EventCtx, ModelError, ParamKind,
    ParamSpec, Partials,
};

use super::end_stops::{EndStops, STOP_ZCS};
use super::{flow_coefficient, orifice_flow};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "hydraulic_clutch_actuator",
    category: "hydraulics",
    summary: "Electro-hydraulic clutch actuator of seed 000 (eq. 5-9): chamber pressure, piston, normal force",
    description: "States x1 = x_p (piston stroke), x2 = dx_p/dt, x3 = p_p (chamber pressure, absolute); \
        input u = p_s (supply pressure command), seed 000 eq. 5:\n\
        dx1/dt = x2,\n\
        M_p dx2/dt = A_p (x3 + P_c - P_atm) - D_p x2 - F_drag(x3 + P_c) tanh(x2 / a) - K_p (x1 + x_p0) - F_N,\n\
        dx3/dt = beta / (V_0 + A_p x1) (q_orifice(u - x3) - A_p x2),\n\
        with the seal drag F_drag(P) = 0.0006 P + 30 (eq. 6, coefficients as parameters) and the \
        orifice flow q_orifice(dp) = C_d A_orifice sqrt(2 |dp| / rho) sign(dp), linear below |dp| = p_t \
        as in `orifice` (the seed's square root has an infinite slope at dp = 0).\n\
        Centrifugal pressure, eq. 8-9 integrated over the piston face r_pi..r_po with the fluid \
        starting at r_st: P_c = pi rho w^2 / A_p ((r_po^4 - r_pi^4) / 4 - r_st^2 (r_po^2 - r_pi^2) / 2); \
        with Table 1's radii P_c = 2.8164e4 Pa (Table 1's value) at w = 2000 rpm.\n\
        Normal force: eq. 7 derives F_N from the clutch torque; as a causal block the actuator \
        computes it from a clutch pack of stiffness k_pack that the piston touches at stroke \
        x_c (the fill stroke): F_N = k_pack (x1 - x_c) in mode contact, 0 in mode free; a zero crossing \
        of x1 - x_c (either direction) switches the mode, so the kink in F_N falls on a step boundary.\n\
        End stop at x1 = 0 (the piston housing), modes and events as `piston`: a falling crossing \
        of x1 clamps it and resets x2 = 0; the piston leaves when the net force at rest \
        becomes positive. It starts at rest at x1 = 0 (seed: x(0) = (0, 0, u(0)); set p0 to \
        the initial supply pressure), where event iteration puts it on the stop if the \
        spring preload holds it there.\n\
        Defaults are seed 000 Table 1. The inputs are not direct feedthrough.",
    params: &[
        ParamSpec::optional("piston_mass", ParamKind::Scalar(Some(Dim::MASS)), "0.4 kg", "M_p")
            .bounded(Bound::Positive),
        ParamSpec::optional("piston_area", ParamKind::Scalar(Some(Dim::AREA)), "0.00704 m^2", "A_p")
            .bounded(Bound::Positive),
        ParamSpec::optional("damping", ParamKind::Scalar(Some(Dim::DAMPING)), "30 N*s/m", "D_p")
            .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "seal_drag_slope",
            ParamKind::Scalar(Some(Dim::AREA)),
            "0.0006 m^2",
            "dF_drag/dP of eq. 6 (0.0006 N/Pa)",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional("seal_drag_offset", ParamKind::Scalar(Some(Dim::FORCE)), "30 N", "F_drag at P = 0 (eq. 6)")
            .bounded(Bound::Finite),
        ParamSpec::optional(
            "seal_velocity",
            ParamKind::Scalar(Some(Dim::SPEED)),
            "1 m/s",
            "a: piston seal damping coefficient, the speed scale of tanh(x2 / a)",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "spring_stiffness",
            ParamKind::Scalar(Some(Dim::STIFFNESS)),
            "151180 N/m",
            "K_p: return spring",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "spring_preload_position",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "0.00357 m",
            "x_p0: spring preload as a compression (preload force K_p x_p0)",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional("bulk_modulus", ParamKind::Scalar(Some(Dim::PRESSURE)), "17000 bar", "beta")
            .bounded(Bound::Positive),
        ParamSpec::optional(
            "chamber_volume",
            ParamKind::Scalar(Some(Dim::VOLUME)),
            "0.00005 m^3",
            "V_0: chamber volume at x1 = 0",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional("discharge_coefficient", ParamKind::Scalar(Some(Dim::DIMENSIONLESS)), "0.7", "C_d")
            .bounded(Bound::Positive),
        ParamSpec::optional("orifice_area", ParamKind::Scalar(Some(Dim::AREA)), "3.4076e-6 m^2", "A_orifice")
            .bounded(Bound::Positive),
        ParamSpec::optional("density", ParamKind::Scalar(Some(Dim::DENSITY)), "813.79 kg/m^3", "rho")
            .bounded(Bound::Positive),
        ParamSpec::optional(
            "atmospheric_pressure",
            ParamKind::Scalar(Some(Dim::PRESSURE)),
            "1 bar",
            "P_atm, on the dry side of the piston",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional("piston_outer_radius", ParamKind::Scalar(Some(Dim::LENGTH)), "63.9572 mm", "r_po, > r_pi")
            .bounded(Bound::Positive),
        ParamSpec::optional("piston_inner_radius", ParamKind::Scalar(Some(Dim::LENGTH)), "43.0022 mm", "r_pi")
            .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "fluid_start_radius",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "37.3126 mm",
            "r_st: radius where the rotating fluid starts (eq. 8)",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "contact_position",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "2 mm",
            "x_c: stroke at which the piston touches the clutch pack (not in seed 000); inf: never",
        ),
        ParamSpec::optional(
            "pack_stiffness",
            ParamKind::Scalar(Some(Dim::STIFFNESS)),
            "1e7 N/m",
            "k_pack: stiffness of the clutch pack (plates and linings) beyond contact (not in seed 000)",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "transition_pressure",
            ParamKind::Scalar(Some(Dim::PRESSURE)),
            "0.01 bar",
            "p_t: laminar region of the feed orifice",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "p0",
            ParamKind::Scalar(Some(Dim::PRESSURE)),
            "1 bar",
            "initial chamber pressure (the seed starts at the supply pressure u(0))",
        )
        .bounded(Bound::Finite),
    ],
    inputs: &[
        PortDecl::input("p_supply", "supply pressure command u = p_s (absolute)").dim(Dim::PRESSURE),
        PortDecl::input("drum_speed", "clutch drum speed w (centrifugal pressure, eq. 8-9)").dim(Dim::ANGULAR_SPEED),
    ],
    outputs: &[
        PortDecl::output("normal_force", "F_N on the clutch pack").dim(Dim::FORCE),
        PortDecl::output("x", "piston stroke x1").dim(Dim::LENGTH),
        PortDecl::output("v", "piston velocity x2").dim(Dim::SPEED),
        PortDecl::output("p", "chamber pressure x3 (absolute)").dim(Dim::PRESSURE),
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const P_SUPPLY: Input = Input::named(&SPEC, "p_supply");
const DRUM_SPEED: Input = Input::named(&SPEC, "drum_speed");
const NORMAL_FORCE: Output = Output::named(&SPEC, "normal_force");
const X: Output = Output::named(&SPEC, "x");
const V: Output = Output::named(&SPEC, "v");
const P: Output = Output::named(&SPEC, "p");

/// States: stroke, velocity, chamber pressure.
const S_X: usize = 0;
const S_V: usize = 1;
const S_P: usize = 2;
const N_STATES: usize = 3;

/// The contact zero crossing follows the end stops' functions; it exists only with a
/// finite contact position, so the spec declares none of them.
const ZC_CONTACT: ZeroCrossing = ZeroCrossing::nth(STOP_ZCS);

#[derive(Clone)]
struct ClutchActuator {
    mass_kg: f64,
    area_m2: f64,
    damping_n_s_m: f64,
    drag_slope_m2: f64,
    drag_offset_n: f64,
    seal_velocity_m_s: f64,
    spring_n_m: f64,
    preload_position_m: f64,
    bulk_modulus_pa: f64,
    volume_m3: f64,
    /// C_d A_orifice sqrt(2 / rho).
    orifice_coefficient: f64,
    transition_pa: f64,
    atmospheric_pa: f64,
    /// P_c / w^2, Pa s^2.
    centrifugal_pa_s2: f64,
    contact_m: f64,
    pack_n_m: f64,
    p0_pa: f64,
    stops: EndStops,
    contact: bool,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let area_m2 = ctx.scalar("piston_area")?;
    let density = ctx.scalar("density")?;
    let r_outer = ctx.scalar("piston_outer_radius")?;
    let r_inner = ctx.scalar("piston_inner_radius")?;
    let r_start = ctx.scalar("fluid_start_radius")?;
    if r_inner >= r_outer {
        return Err(ctx.error(
            "piston_inner_radius",
            format!("the inner radius {r_inner} m is not below the outer radius {r_outer} m"),
        ));
    }
    let contact_m = ctx.scalar("contact_position")?;
    if contact_m.is_nan() || contact_m <= 0.0 {
        return Err(
            ctx.error("contact_position", "the contact position must be above 0 (the piston's rest stop) or inf")
        );
    }
    let bracket =
        (r_outer.powi(4) - r_inner.powi(4)) / 4.0 - r_start * r_start * (r_outer.powi(2) - r_inner.powi(2)) / 2.0;
    Ok(Box::new(ClutchActuator {
        mass_kg: ctx.scalar("piston_mass")?,
        area_m2,
        damping_n_s_m: ctx.scalar("damping")?,
        drag_slope_m2: ctx.scalar("seal_drag_slope")?,
        drag_offset_n: ctx.scalar("seal_drag_offset")?,
        seal_velocity_m_s: ctx.scalar("seal_velocity")?,
        spring_n_m: ctx.scalar("spring_stiffness")?,
        preload_position_m: ctx.scalar("spring_preload_position")?,
        bulk_modulus_pa: ctx.scalar("bulk_modulus")?,
        volume_m3: ctx.scalar("chamber_volume")?,
        orifice_coefficient: flow_coefficient(
            ctx.scalar("discharge_coefficient")?,
            ctx.scalar("orifice_area")?,
            density,
        ),
        transition_pa: ctx.scalar("transition_pressure")?,
        atmospheric_pa: ctx.scalar("atmospheric_pressure")?,
        centrifugal_pa_s2: std::f64::consts::PI * density / area_m2 * bracket,
        contact_m,
        pack_n_m: ctx.scalar("pack_stiffness")?,
        p0_pa: ctx.scalar("p0")?,
        stops: EndStops::new(0.0, f64::INFINITY),
        contact: false,
    }))
}

/// Terms of the right-hand side shared by the derivatives, the partials and the events.
struct Terms {
    force: f64,
    tanh_v: f64,
    drag_n: f64,
    volume_m3: f64,
    flow: f64,
    flow_slope: f64,
}

impl ClutchActuator {
    fn terms(&self, x: &[f64], u: &[f64]) -> Terms {
        let (stroke, velocity, pressure) = (x[S_X], x[S_V], x[S_P]);
        let centrifugal_pa = self.centrifugal_pa_s2 * u[DRUM_SPEED] * u[DRUM_SPEED];
        let normal_force = if self.contact { self.pack_n_m * (stroke - self.contact_m) } else { 0.0 };
        let tanh_v = (velocity / self.seal_velocity_m_s).tanh();
        let drag_n = self.drag_slope_m2 * (pressure + centrifugal_pa) + self.drag_offset_n;
        let force = self.area_m2 * (pressure + centrifugal_pa - self.atmospheric_pa)
            - self.damping_n_s_m * velocity
            - drag_n * tanh_v
            - self.spring_n_m * (stroke + self.preload_position_m)
            - normal_force;
        let (flow, flow_slope) = orifice_flow(u[P_SUPPLY] - pressure, self.orifice_coefficient, self.transition_pa);
        let volume_m3 = self.volume_m3 + self.area_m2 * stroke.max(0.0);
        Terms { force, tanh_v, drag_n, volume_m3, flow, flow_slope }
    }

    fn force_at_rest(&self, x: &[f64], u: &[f64]) -> f64 {
        self.terms(&[x[S_X], 0.0, x[S_P]], u).force
    }
}

impl Block for ClutchActuator {
    fn num_states(&self) -> usize {
        N_STATES
    }

    fn state_names(&self) -> Vec<String> {
        vec!["x".into(), "v".into(), "p".into()]
    }

    fn initial_states(&self, x0: &mut [f64]) {
        x0[S_X] = 0.0;
        x0[S_V] = 0.0;
        x0[S_P] = self.p0_pa;
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[NORMAL_FORCE] = if self.contact { self.pack_n_m * (ctx.x[S_X] - self.contact_m) } else { 0.0 };
        y[X] = ctx.x[S_X];
        y[V] = ctx.x[S_V];
        y[P] = ctx.x[S_P];
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        let terms = self.terms(ctx.x, ctx.u);
        let free = self.stops.free();
        dx[S_X] = if free { ctx.x[S_V] } else { 0.0 };
        dx[S_V] = if free { terms.force / self.mass_kg } else { 0.0 };
        dx[S_P] = self.bulk_modulus_pa / terms.volume_m3 * (terms.flow - self.area_m2 * ctx.x[S_V]);
    }

    fn partials(&self, ctx: &Ctx, p: &mut Partials) -> bool {
        let terms = self.terms(ctx.x, ctx.u);
        let (m, a) = (self.mass_kg, self.area_m2);
        let (n, nu) = (N_STATES, p.n_inputs);
        if self.stops.free() {
            let pack = if self.contact { self.pack_n_m } else { 0.0 };
            let sech = 1.0 / (ctx.x[S_V] / self.seal_velocity_m_s).cosh();
            let dforce_dpressure = a - self.drag_slope_m2 * terms.tanh_v;
            p.df_dx[S_X * n + S_V] = 1.0;
            p.df_dx[S_V * n + S_X] = -(self.spring_n_m + pack) / m;
            p.df_dx[S_V * n + S_V] = -(self.damping_n_s_m + terms.drag_n * sech * sech / self.seal_velocity_m_s) / m;
            p.df_dx[S_V * n + S_P] = dforce_dpressure / m;
            p.df_du[S_V * nu + DRUM_SPEED.index()] =
                dforce_dpressure * 2.0 * self.centrifugal_pa_s2 * ctx.u[DRUM_SPEED] / m;
        }
        let stiffness = self.bulk_modulus_pa / terms.volume_m3;
        let dvolume_dx = if ctx.x[S_X] > 0.0 { a } else { 0.0 };
        p.df_dx[S_P * n + S_X] = -stiffness / terms.volume_m3 * dvolume_dx * (terms.flow - a * ctx.x[S_V]);
        p.df_dx[S_P * n + S_V] = -stiffness * a;
        p.df_dx[S_P * n + S_P] = -stiffness * terms.flow_slope;
        p.df_du[S_P * nu + P_SUPPLY.index()] = stiffness * terms.flow_slope;
        if self.contact {
            p.dy_dx[NORMAL_FORCE.index() * n + S_X] = self.pack_n_m;
        }
        p.dy_dx[X.index() * n + S_X] = 1.0;
        p.dy_dx[V.index() * n + S_V] = 1.0;
        p.dy_dx[P.index() * n + S_P] = 1.0;
        true
    }

    fn num_zero_crossings(&self) -> usize {
        STOP_ZCS + usize::from(self.contact_m.is_finite())
    }

    fn zero_crossing_direction(&self, index: usize) -> Direction {
        if index == ZC_CONTACT.index() {
            Direction::Both
        } else {
            EndStops::direction(index)
        }
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        if index == ZC_CONTACT.index() {
            Some("contact".to_string())
        } else {
            EndStops::name(index)
        }
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        self.stops.zero_crossings(ctx.x[S_X], self.force_at_rest(ctx.x, ctx.u), z);
        if self.contact_m.is_finite() {
            z[ZC_CONTACT] = ctx.x[S_X] - self.contact_m;
        }
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        if self.contact_m.is_finite() {
            let stroke = ev.x[S_X];
            let touching = match ev.cause {
                EventCause::ZeroCrossing { index: ZC_CONTACT, direction } => direction == Direction::Rising,
                // On the contact position exactly, keep the mode a located crossing chose.
                _ if stroke == self.contact_m => self.contact,
                _ => stroke > self.contact_m,
            };
            if touching != self.contact {
                self.contact = touching;
                ev.changed(if touching {
                    "piston touches the clutch pack"
                } else {
                    "piston lifts off the clutch pack"
                });
            }
        }
        let force_at_rest = self.force_at_rest(ev.x, ev.u);
        let index = EndStops::own_index(ev.cause);
        self.stops.on_event(ev, index, S_X, S_V, force_at_rest);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ModelErrorKind;

    use crate::hydraulics::end_stops::ZC_LEAVE_LOWER;

    fn build(params: &str) -> Box<dyn Block> {
        build_block(&TYPE, params).unwrap_or_else(|e| panic!("build failed: {}", e.message))
    }

    fn deriv(b: &dyn Block, x: [f64; 3], u: [f64; 2]) -> [f64; 3] {
        let mut dx = [f64::NAN; 3];
        b.derivatives(&Ctx { t: 0.0, x: &x, u: &u }, &mut dx);
        dx
    }

    fn mode_check(b: &mut dyn Block, x: [f64; 3], u: [f64; 2]) -> (bool, [f64; 3]) {
        let mut msgs = Vec::new();
        let mut xs = x;
        let mut ev = EventCtx::new(0.0, EventCause::ModeCheck, &mut xs, &u, &mut msgs);
        b.on_event(&mut ev);
        (ev.has_changed(), xs)
    }

    const RPM_2000: f64 = 2000.0 * std::f64::consts::PI / 30.0;

    #[test]
    fn centrifugal_pressure_matches_table_1_at_2000_rpm() {
        let b = build("seal_drag_slope = 0\nseal_drag_offset = 0\ndamping = 0\nspring_stiffness = 0");
        // With no other force than pressure, M dv/dt = A_p (p + P_c - P_atm) at p = P_atm.
        let d = deriv(b.as_ref(), [1e-3, 0.0, 1e5], [1e5, RPM_2000]);
        let centrifugal = d[1] * 0.4 / 0.00704;
        assert!((centrifugal - 2.8164e4).abs() < 0.002 * 2.8164e4, "P_c = {centrifugal} Pa");
    }

    #[test]
    fn equation_5_by_hand() {
        let b = build("");
        let (x1, x2, x3) = (1e-3, 0.02, 5e5);
        let (u, w) = (8e5, 100.0);
        let pc = 2.8164e4 * (w / RPM_2000).powi(2);
        let drag = 0.0006 * (x3 + pc) + 30.0;
        let force = 0.00704 * (x3 + pc - 1e5) - 30.0 * x2 - drag * (x2 / 1.0f64).tanh() - 151180.0 * (x1 + 0.00357);
        let flow = 0.7 * 3.4076e-6 * (2.0 * (u - x3) / 813.79f64).sqrt();
        let dp = 1.7e9 / (5e-5 + 0.00704 * x1) * (flow - 0.00704 * x2);
        let d = deriv(b.as_ref(), [x1, x2, x3], [u, w]);
        assert_eq!(d[0], x2);
        assert!((d[1] - force / 0.4).abs() < 2e-3 * (force / 0.4).abs(), "{} vs {}", d[1], force / 0.4);
        assert!((d[2] - dp).abs() < 1e-9 * dp.abs(), "{} vs {dp}", d[2]);
    }

    #[test]
    fn rests_on_its_stop_then_strokes_and_touches_the_pack() {
        let mut b = build("");
        let mut x0 = [f64::NAN; 3];
        b.initial_states(&mut x0);
        assert_eq!(x0, [0.0, 0.0, 1e5]);
        let (changed, _) = mode_check(b.as_mut(), x0, [1e5, 0.0]);
        assert!(changed, "the preload holds the piston on its stop");
        assert_eq!(deriv(b.as_ref(), x0, [1e5, 0.0])[..2], [0.0, 0.0]);
        assert!(deriv(b.as_ref(), x0, [5e5, 0.0])[2] > 0.0, "the chamber fills while the piston rests");
        // Released at 2 bar: A_p (2e5 - 1e5) = 704 N > K_p x_p0 = 539.7 N.
        assert_eq!(b.num_zero_crossings(), 5);
        assert_eq!(b.zero_crossing_direction(ZC_CONTACT.index()), Direction::Both);
        let names: Vec<_> = (0..5).map(|i| b.zero_crossing_name(i).unwrap()).collect();
        assert_eq!(names, ["reach_upper", "reach_lower", "leave_upper", "leave_lower", "contact"]);
        assert_eq!(b.zero_crossing_name(ZC_LEAVE_LOWER.index()).as_deref(), Some("leave_lower"));
        let mut z = [0.0; 5];
        b.zero_crossings(&Ctx { t: 0.0, x: &[0.0, 0.0, 2e5], u: &[2e5, 0.0] }, &mut z);
        assert!((z[ZC_LEAVE_LOWER] - (704.0 - 151180.0 * 0.00357)).abs() < 1e-6, "{z:?}");
        assert!(mode_check(b.as_mut(), [0.0, 0.0, 2e5], [2e5, 0.0]).0);
        // Past the contact position: F_N = k_pack (x - x_c).
        let (changed, _) = mode_check(b.as_mut(), [2.5e-3, 0.0, 10e5], [10e5, 0.0]);
        assert!(changed);
        let mut y = [f64::NAN; 4];
        b.outputs(&Ctx { t: 0.0, x: &[2.5e-3, 0.0, 10e5], u: &[10e5, 0.0] }, &mut y);
        assert!((y[NORMAL_FORCE] - 1e7 * 0.5e-3).abs() < 1e-6, "{y:?}");
        assert_eq!([y[X], y[V], y[P]], [2.5e-3, 0.0, 10e5]);
    }

    #[test]
    fn partials_match_finite_differences() {
        let mut b = build("");
        for (x, u) in [([1e-3, 0.02, 5e5], [8e5, 100.0]), ([2.4e-3, -0.01, 9e5], [9e5 + 50.0, 300.0])] {
            mode_check(b.as_mut(), x, u);
            let mut p = Partials::new(3, 2, 4);
            assert!(b.partials(&Ctx { t: 0.0, x: &x, u: &u }, &mut p));
            let f0 = deriv(b.as_ref(), x, u);
            for j in 0..5 {
                let (mut xp, mut up) = (x, u);
                let h = if j < 3 { 1e-7 * x[j].abs() } else { 1e-7 * u[j - 3].abs() };
                if j < 3 {
                    xp[j] += h;
                } else {
                    up[j - 3] += h;
                }
                let f1 = deriv(b.as_ref(), xp, up);
                for i in 0..3 {
                    let fd = (f1[i] - f0[i]) / h;
                    let a = if j < 3 { p.df_dx[i * 3 + j] } else { p.df_du[i * 2 + j - 3] };
                    assert!((a - fd).abs() <= 1e-4 * fd.abs().max(1.0), "at {x:?}: df{i}/d{j}: {a} vs {fd}");
                }
            }
        }
    }

    #[test]
    fn rejects_bad_geometry() {
        for (body, needle) in [
            ("piston_inner_radius = \"70 mm\"", "inner radius"),
            ("contact_position = 0", "contact position"),
            ("chamber_volume = 0", "chamber_volume"),
            ("transition_pressure = \"-1 bar\"", "transition_pressure"),
        ] {
            let Err(e) = build_block(&TYPE, body) else { panic!("accepted {body}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue, "{body}");
            assert!(e.message.contains(needle), "{body}: {}", e.message);
        }
    }
}
