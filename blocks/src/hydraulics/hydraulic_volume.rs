//! `hydraulic_volume`: a control volume whose pressure is a state, fed by flows and
//! optionally changed by a piston.

use std::ops::Range;

use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCause, EventCtx, ModelError, ParamKind,
    ParamSpec, Partials, Port, Ports,
};

use super::MAX_LIKE_PORTS;

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "hydraulic_volume",
    category: "hydraulics",
    summary: "Control volume: pressure from the net flow into it and its volume change",
    description: "Mass conservation with a compressible fluid, seed 002 eq. 3.9-3.13:\n\
        dp/dt = beta / V (sum_i q_i - sum_j qout_j - dV/dt), with constant bulk modulus beta.\n\
        Without a piston V = V0. With a piston (piston_area set: inputs x and v), \
        V = max(V0 + A x, V_dead) and dV/dt = A v while V0 + A x > V_dead (seed 002 eq. 3.8, \
        Q_V = A_p dx/dt), 0 below; A may be negative for a chamber that shrinks as x grows. The dead \
        volume V_dead keeps V > 0 whatever the piston does.\n\
        Vapour pressure (modes normal / clamped): in mode normal a falling zero crossing of \
        p - p_vap ends it, sets p = p_vap and enters clamped (logged \"cavitation\"), where \
        dp/dt = 0 while the net inflow sum q - dV/dt is negative (the liquid cannot be stretched; the \
        vapour that forms is not modelled); a rising zero crossing of the net inflow leaves \
        it. Event iteration clamps a pressure found below p_vap. vapour_pressure = -inf: no \
        clamp, no modes.\n\
        The inputs are not direct feedthrough (the output is the state), so volumes and \
        restrictions can be wired in any loop without an algebraic loop.",
    params: &[
        ParamSpec::required(
            "volume",
            ParamKind::Scalar(Some(Dim::VOLUME)),
            "V0: volume at x = 0 (or the constant volume without a piston)",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "dead_volume",
            ParamKind::Scalar(Some(Dim::VOLUME)),
            "0.01 cm^3",
            "V_dead: the smallest volume the chamber can have (ports, bores)",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "bulk_modulus",
            ParamKind::Scalar(Some(Dim::PRESSURE)),
            "17000 bar",
            "beta: effective bulk modulus of the fluid (seed 000 Table 1: 17000 bar)",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional("p0", ParamKind::Scalar(Some(Dim::PRESSURE)), "1 bar", "initial pressure, >= p_vap")
            .bounded(Bound::Finite),
        ParamSpec::optional(
            "vapour_pressure",
            ParamKind::Scalar(Some(Dim::PRESSURE)),
            "0 Pa",
            "p_vap: the pressure is clamped at it; with gauge pressures use about -1 bar; -inf: no clamp",
        ),
        ParamSpec::optional(
            "inflows",
            ParamKind::Integer,
            "1",
            "number of flow inputs counted into the volume: q (one) or q1..qN",
        )
        .bounded(Bound::Between(0.0, MAX_LIKE_PORTS as f64)),
        ParamSpec::optional(
            "outflows",
            ParamKind::Integer,
            "0",
            "number of flow inputs counted out of the volume: qout (one) or qout1..qoutM",
        )
        .bounded(Bound::Between(0.0, MAX_LIKE_PORTS as f64)),
        ParamSpec::omittable(
            "piston_area",
            ParamKind::Scalar(Some(Dim::AREA)),
            "A: when set, the volume has inputs x and v and V = V0 + A x; may be negative",
        )
        .bounded(Bound::Finite),
    ],
    // The optional piston inputs come before the numbered flows: an absent input keeps the
    // slot its declaration gives it, which only a port ahead of the patterns has.
    inputs: &[
        PortDecl::input("x", "piston displacement (only with piston_area)").dim(Dim::LENGTH).optional(),
        PortDecl::input("v", "piston velocity (only with piston_area)").dim(Dim::SPEED).optional(),
        PortDecl::input("q1..qN", "flows into the volume (`q` when inflows = 1)").dim(Dim::FLOW),
        PortDecl::input("qout1..qoutM", "flows out of the volume (`qout` when outflows = 1)").dim(Dim::FLOW),
    ],
    outputs: &[PortDecl::output("p", "pressure in the volume").dim(Dim::PRESSURE)],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const X: Input = Input::named(&SPEC, "x");
const V: Input = Input::named(&SPEC, "v");
/// The declared pattern of the inflows, and the slot of the first flow (the outflows
/// follow the inflows).
const INFLOWS: usize = Input::named(&SPEC, "q1..qN").index();
/// The declared pattern of the outflows (not a slot: they start after the inflows).
const OUTFLOWS: usize = Input::named(&SPEC, "qout1..qoutM").index();
const P: Output = Output::named(&SPEC, "p");

/// Zero-crossing functions, in this order, when there is a vapour pressure (so their
/// number depends on the parameters and the spec declares none).
const ZC_CAVITATES: ZeroCrossing = ZeroCrossing::nth(0);
const ZC_REFILLS: ZeroCrossing = ZeroCrossing::nth(1);
/// Names of the functions above, by index, for the event log.
const ZC_NAMES: [&str; 2] = ["cavitation", "refill"];

#[derive(Clone)]
struct HydraulicVolume {
    volume_m3: f64,
    dead_volume_m3: f64,
    bulk_modulus_pa: f64,
    p0_pa: f64,
    vapour_pa: f64,
    inflows: usize,
    outflows: usize,
    /// `Some(A)` when the volume has piston inputs x and v.
    piston_area_m2: Option<f64>,
    clamped: bool,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let volume_m3 = ctx.scalar("volume")?;
    let dead_volume_m3 = ctx.scalar("dead_volume")?;
    let bulk_modulus_pa = ctx.scalar("bulk_modulus")?;
    let p0_pa = ctx.scalar("p0")?;
    let vapour_pa = ctx.scalar("vapour_pressure")?;
    if vapour_pa == f64::INFINITY {
        return Err(ctx.error("vapour_pressure", "the vapour pressure must be finite or -inf (no clamp)"));
    }
    if p0_pa < vapour_pa {
        return Err(ctx.error("p0", format!("p0 = {p0_pa} Pa is below the vapour pressure {vapour_pa} Pa")));
    }
    let inflows = ctx.integer("inflows")? as usize;
    let outflows = ctx.integer("outflows")? as usize;
    let piston_area_m2 = ctx.optional_scalar("piston_area")?;
    if inflows + outflows == 0 && piston_area_m2.is_none() {
        return Err(ctx
            .error("inflows", "a volume needs at least one flow input or a piston")
            .with_help("e.g. inflows = 1 (input `q`)"));
    }
    Ok(Box::new(HydraulicVolume {
        volume_m3,
        dead_volume_m3,
        bulk_modulus_pa,
        p0_pa,
        vapour_pa,
        inflows,
        outflows,
        piston_area_m2,
        clamped: false,
    }))
}

impl HydraulicVolume {
    /// Slots of the flow inputs, inflows then outflows.
    fn flows(&self) -> Range<usize> {
        INFLOWS..INFLOWS + self.inflows + self.outflows
    }

    fn has_vapour_clamp(&self) -> bool {
        self.vapour_pa > f64::NEG_INFINITY
    }

    /// (V, dV/dx) at piston position x.
    fn volume(&self, u: &[f64]) -> (f64, f64) {
        match self.piston_area_m2 {
            Some(area) => {
                let v = self.volume_m3 + area * u[X];
                if v > self.dead_volume_m3 {
                    (v, area)
                } else {
                    (self.dead_volume_m3, 0.0)
                }
            }
            None => (self.volume_m3.max(self.dead_volume_m3), 0.0),
        }
    }

    /// sum q_in - sum q_out - dV/dt.
    fn net_inflow(&self, u: &[f64]) -> f64 {
        let (inflow, outflow) = u[self.flows()].split_at(self.inflows);
        let mut net = inflow.iter().sum::<f64>() - outflow.iter().sum::<f64>();
        if let Some(area) = self.piston_area_m2 {
            if self.volume(u).1 != 0.0 {
                net -= area * u[V];
            }
        }
        net
    }
}

impl Block for HydraulicVolume {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        let piston = self.piston_area_m2.is_some();
        let mut ports = Ports::declared(spec).without(X, piston).without(V, piston);
        ports.inputs.truncate(INFLOWS);
        ports.inputs.extend(Port::numbered(&spec.inputs[INFLOWS], self.inflows));
        ports.inputs.extend(Port::numbered(&spec.inputs[OUTFLOWS], self.outflows));
        ports
    }

    fn num_states(&self) -> usize {
        1
    }

    fn state_names(&self) -> Vec<String> {
        vec!["p".into()]
    }

    fn initial_states(&self, x0: &mut [f64]) {
        x0[0] = self.p0_pa;
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[P] = ctx.x[0];
    }

    fn outputs_are_states(&self) -> Option<Vec<usize>> {
        Some(vec![0])
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        let net = self.net_inflow(ctx.u);
        dx[0] = if self.clamped && net <= 0.0 { 0.0 } else { self.bulk_modulus_pa / self.volume(ctx.u).0 * net };
    }

    /// One state and one output: `df_du` is a single row, indexed by input slot.
    fn partials(&self, ctx: &Ctx, p: &mut Partials) -> bool {
        p.dy_dx[P.index()] = 1.0;
        let net = self.net_inflow(ctx.u);
        if self.clamped && net <= 0.0 {
            return true;
        }
        let (volume, dvolume_dx) = self.volume(ctx.u);
        let stiffness = self.bulk_modulus_pa / volume;
        for (k, slot) in self.flows().enumerate() {
            p.df_du[slot] = if k < self.inflows { stiffness } else { -stiffness };
        }
        if let Some(area) = self.piston_area_m2 {
            p.df_du[X.index()] = -stiffness / volume * dvolume_dx * net;
            if dvolume_dx != 0.0 {
                p.df_du[V.index()] = -stiffness * area;
            }
        }
        true
    }

    fn num_zero_crossings(&self) -> usize {
        if self.has_vapour_clamp() {
            2
        } else {
            0
        }
    }

    fn zero_crossing_direction(&self, index: usize) -> Direction {
        if index == ZC_CAVITATES.index() {
            Direction::Falling
        } else {
            Direction::Rising
        }
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        ZC_NAMES.get(index).map(|name| name.to_string())
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        if self.has_vapour_clamp() {
            z[ZC_CAVITATES] = if self.clamped { 1.0 } else { ctx.x[0] - self.vapour_pa };
            z[ZC_REFILLS] = if self.clamped { self.net_inflow(ctx.u) } else { -1.0 };
        }
    }

    fn has_modes(&self) -> bool {
        self.has_vapour_clamp()
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        if !self.has_vapour_clamp() {
            return;
        }
        let net = self.net_inflow(ev.u);
        let located = |zc: ZeroCrossing| matches!(ev.cause, EventCause::ZeroCrossing { index, .. } if index == zc);
        if !self.clamped && (located(ZC_CAVITATES) || (ev.x[0] <= self.vapour_pa && net < 0.0)) {
            self.clamped = true;
            ev.x[0] = self.vapour_pa;
            ev.changed(format!("cavitation: pressure clamped to the vapour pressure {} Pa", self.vapour_pa));
        } else if !self.clamped && ev.x[0] < self.vapour_pa {
            ev.x[0] = self.vapour_pa;
            ev.changed(format!("pressure raised to the vapour pressure {} Pa", self.vapour_pa));
        } else if self.clamped && (located(ZC_REFILLS) || net > 0.0) {
            self.clamped = false;
            ev.changed("net inflow positive: pressure free again");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ports::PortRole;
    use blocksim_engine::ModelErrorKind;

    fn build(params: &str) -> Box<dyn Block> {
        build_block(&TYPE, params).unwrap_or_else(|e| panic!("build failed: {}", e.message))
    }

    fn deriv(b: &dyn Block, p: f64, u: &[f64]) -> f64 {
        let mut dx = [f64::NAN];
        b.derivatives(&Ctx { t: 0.0, x: &[p], u }, &mut dx);
        dx[0]
    }

    fn event(b: &mut dyn Block, cause: EventCause, p: f64, u: &[f64]) -> (bool, f64, Vec<String>) {
        let mut msgs = Vec::new();
        let mut xs = [p];
        let mut ev = EventCtx::new(0.0, cause, &mut xs, u, &mut msgs);
        b.on_event(&mut ev);
        let changed = ev.has_changed();
        (changed, xs[0], msgs)
    }

    /// The inputs a model may connect.
    fn input_names(b: &dyn Block) -> Vec<String> {
        b.ports(&SPEC).inputs.into_iter().filter(|p| p.is_connectable()).map(|p| p.name).collect()
    }

    #[test]
    fn constant_volume_integrates_net_flow() {
        let b = build("volume = \"0.5 L\"\ninflows = 2\noutflows = 1\nbulk_modulus = \"15000 bar\"\np0 = \"2 bar\"");
        assert_eq!(input_names(b.as_ref()), ["q1", "q2", "qout"]);
        let ports = b.ports(&SPEC);
        assert!(ports.inputs.iter().all(|p| !p.feedthrough));
        let names: Vec<_> = ports.inputs.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["x", "v", "q1", "q2", "qout"], "without a piston x and v keep their slots");
        assert_eq!([ports.inputs[X.index()].role, ports.inputs[V.index()].role], [PortRole::Absent; 2]);
        assert!(ports.inputs[INFLOWS..].iter().all(|p| p.dim == Some(Dim::FLOW)));
        let mut x0 = [0.0];
        b.initial_states(&mut x0);
        assert_eq!(x0[0], 2e5);
        // beta / V = 1.5e9 / 5e-4 = 3e12 Pa/m^3; net flow 1e-5 + 2e-5 - 0.5e-5 m^3/s.
        let dp = deriv(b.as_ref(), 2e5, &[0.0, 0.0, 1e-5, 2e-5, 0.5e-5]);
        assert!((dp - 3e12 * 2.5e-5).abs() < 1e-3, "{dp}");
    }

    #[test]
    fn piston_changes_the_volume() {
        let b = build("volume = \"50 cm^3\"\npiston_area = \"0.00704 m^2\"\ninflows = 1");
        assert_eq!(input_names(b.as_ref()), ["x", "v", "q"]);
        // Seed 000 eq. 5: dp/dt = beta/(V0 + Ap x) (q - Ap v).
        let (beta, v0, ap) = (1.7e9, 5e-5, 0.00704);
        let (q, x, v) = (3e-5, 0.002, 0.01);
        let exact = beta / (v0 + ap * x) * (q - ap * v);
        let dp = deriv(b.as_ref(), 1e5, &[x, v, q]);
        assert!((dp - exact).abs() < 1e-9 * exact.abs(), "{dp} vs {exact}");
        // Piston pulled far out of a shrinking chamber: the dead volume holds, dV/dt = 0.
        let b = build("volume = \"1 cm^3\"\npiston_area = \"-1 cm^2\"\ndead_volume = \"0.1 cm^3\"");
        let dp = deriv(b.as_ref(), 1e5, &[0.5, 3.0, 1e-6]);
        assert!((dp - 1.7e9 / 1e-7 * 1e-6).abs() < 1e-3, "{dp}");
    }

    #[test]
    fn partials_match_finite_differences() {
        let b = build("volume = \"50 cm^3\"\npiston_area = \"0.00704 m^2\"\ninflows = 2\noutflows = 1");
        let u = [0.002, 0.01, 3e-5, 1e-6, 2e-6];
        let mut p = Partials::new(1, 5, 1);
        assert!(b.partials(&Ctx { t: 0.0, x: &[1e5], u: &u }, &mut p));
        assert_eq!(p.dy_dx[0], 1.0);
        for j in 0..5 {
            let h = 1e-7 * u[j].abs();
            let mut up = u;
            up[j] += h;
            let fd = (deriv(b.as_ref(), 1e5, &up) - deriv(b.as_ref(), 1e5, &u)) / h;
            assert!((p.df_du[j] - fd).abs() < 1e-5 * fd.abs(), "input {j}: {} vs {fd}", p.df_du[j]);
        }
    }

    #[test]
    fn cavitation_clamps_and_releases() {
        let mut b = build("volume = \"1 L\"\nvapour_pressure = \"0.02 bar\"\np0 = \"1 bar\"");
        assert!(b.has_modes());
        assert_eq!(b.num_zero_crossings(), 2);
        assert_eq!(b.zero_crossing_direction(ZC_CAVITATES.index()), Direction::Falling);
        assert_eq!(b.zero_crossing_direction(ZC_REFILLS.index()), Direction::Rising);
        let names: Vec<_> = (0..2).map(|i| b.zero_crossing_name(i).unwrap()).collect();
        assert_eq!(names, ["cavitation", "refill"]);
        assert_eq!(b.zero_crossing_name(ZC_CAVITATES.index()).as_deref(), Some("cavitation"));
        assert_eq!(b.zero_crossing_name(ZC_REFILLS.index()).as_deref(), Some("refill"));
        // Inputs (x, v, q): no piston, so x and v are absent and read 0.
        let drain = [0.0, 0.0, -1e-4];
        let mut z = [0.0; 2];
        b.zero_crossings(&Ctx { t: 0.0, x: &[1e5], u: &drain }, &mut z);
        assert_eq!(z, [1e5 - 2e3, -1.0]);
        let cause = EventCause::ZeroCrossing { index: ZC_CAVITATES, direction: Direction::Falling };
        let (changed, p, msgs) = event(b.as_mut(), cause, 2e3 - 1e-9, &drain);
        assert!(changed);
        assert_eq!(p, 2e3);
        assert!(msgs[0].contains("cavitation"), "{msgs:?}");
        assert_eq!(deriv(b.as_ref(), 2e3, &drain), 0.0, "held while drained");
        b.zero_crossings(&Ctx { t: 0.0, x: &[2e3], u: &drain }, &mut z);
        assert_eq!(z[ZC_CAVITATES], 1.0);
        assert_eq!(z[ZC_REFILLS], -1e-4);
        assert!(!event(b.as_mut(), EventCause::ModeCheck, 2e3, &drain).0);
        let (changed, _, _) = event(b.as_mut(), EventCause::ModeCheck, 2e3, &[0.0, 0.0, 1e-6]);
        assert!(changed, "refilled");
        assert!(deriv(b.as_ref(), 2e3, &[0.0, 0.0, 1e-6]) > 0.0);
        let mut b = build("volume = \"1 L\"\nvapour_pressure = \"-inf\"");
        assert!(!b.has_modes());
        assert_eq!(b.num_zero_crossings(), 0);
        assert!(!event(b.as_mut(), EventCause::ModeCheck, -1e9, &[0.0, 0.0, -1.0]).0);
    }

    #[test]
    fn rejects_bad_parameters() {
        for (body, needle) in [
            ("volume = \"-1 L\"", "volume"),
            ("volume = \"1 L\"\ndead_volume = 0", "dead_volume"),
            ("volume = \"1 L\"\nbulk_modulus = \"0 bar\"", "bulk_modulus"),
            ("volume = \"1 L\"\ninflows = -1", "inflows"),
            ("volume = \"1 L\"\ninflows = 100000000000", "inflows"),
            ("volume = \"1 L\"\ninflows = 0", "at least one"),
            ("volume = \"1 L\"\np0 = \"-1 bar\"", "below the vapour"),
            ("volume = \"1 L\"\nvapour_pressure = \"inf\"", "vapour"),
            ("volume = \"1 L\"\npiston_area = \"inf\"", "piston_area"),
        ] {
            let Err(e) = build_block(&TYPE, body) else { panic!("accepted {body}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue, "{body}");
            assert!(e.message.contains(needle), "{body}: {}", e.message);
        }
        let Err(e) = build_block(&TYPE, "volume = \"1 bar\"") else { panic!("accepted a pressure") };
        assert_eq!(e.kind, ModelErrorKind::Dimension);
    }

    #[test]
    fn bounded_parameters_are_refused_where_written() {
        // The bounds of the spec, checked before the constructor, at the value's place.
        for (params, message, line) in [
            (
                "volume = \"1 L\"\nbulk_modulus = \"-1 bar\"",
                "parameter `bulk_modulus` of block `test` must be > 0, not -100000",
                2,
            ),
            ("volume = \"-1 L\"", "parameter `volume` of block `test` must be >= 0, not -0.001", 1),
            (
                "volume = \"1 L\"\noutflows = 257",
                "parameter `outflows` of block `test` must be in [0, 256], not 257",
                2,
            ),
            (
                "volume = \"1 L\"\npiston_area = \"-inf\"",
                "parameter `piston_area` of block `test` must be finite, not -inf",
                2,
            ),
        ] {
            let Err(e) = build_block(&TYPE, params) else { panic!("accepted {params}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue, "{params}");
            assert!(e.message.contains(message), "{params}: {}", e.message);
            let at = e.location.clone().unwrap_or_default();
            assert!(at.starts_with(&format!("<test>:{line}:")), "{params}: at {at}");
        }
        // piston_area may be left out (no piston) or written, 0 included.
        let b = build_block(&TYPE, "volume = \"1 L\"\ninflows = 0\npiston_area = 0").unwrap();
        assert_eq!(b.ports(&SPEC).inputs.iter().filter(|p| p.is_connectable()).count(), 2, "x and v");
    }
}
