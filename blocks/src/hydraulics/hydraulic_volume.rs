//! `hydraulic_volume`: a control volume whose pressure is a state, fed by flows and
//! optionally changed by a piston.

use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, Direction, EventCause, EventCtx, ModelError, ParamKind, ParamSpec,
    Partials, Port, PortDoc, Ports,
};

use super::{finite, non_negative, numbered_inputs, port_count, positive};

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
            "V0: volume at x = 0 (or the constant volume without a piston), >= 0",
        ),
        ParamSpec::optional(
            "dead_volume",
            ParamKind::Scalar(Some(Dim::VOLUME)),
            "0.01 cm^3",
            "V_dead: the smallest volume the chamber can have (ports, bores), > 0",
        ),
        ParamSpec::optional(
            "bulk_modulus",
            ParamKind::Scalar(Some(Dim::PRESSURE)),
            "17000 bar",
            "beta: effective bulk modulus of the fluid (seed 000 Table 1: 17000 bar), > 0",
        ),
        ParamSpec::optional("p0", ParamKind::Scalar(Some(Dim::PRESSURE)), "1 bar", "initial pressure, >= p_vap"),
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
            "number of flow inputs counted into the volume: q (one) or q1..qN; 0..256",
        ),
        ParamSpec::optional(
            "outflows",
            ParamKind::Integer,
            "0",
            "number of flow inputs counted out of the volume: qout (one) or qout1..qoutM; 0..256",
        ),
        ParamSpec::optional(
            "piston_area",
            ParamKind::Scalar(Some(Dim::AREA)),
            "0 m^2",
            "A: when set, the volume has inputs x and v and V = V0 + A x; finite, may be negative",
        ),
    ],
    inputs: &[
        PortDoc { name: "q1..qN", doc: "flows into the volume, m^3/s (`q` when inflows = 1)" },
        PortDoc { name: "qout1..qoutM", doc: "flows out of the volume, m^3/s (`qout` when outflows = 1)" },
        PortDoc { name: "x", doc: "piston displacement, m (only with piston_area)" },
        PortDoc { name: "v", doc: "piston velocity, m/s (only with piston_area)" },
    ],
    outputs: &[PortDoc { name: "p", doc: "pressure in the volume, Pa" }],
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

/// Zero-crossing functions, in this order, when there is a vapour pressure.
const ZC_CAVITATES: usize = 0;
const ZC_REFILLS: usize = 1;

#[derive(Clone)]
struct HydraulicVolume {
    volume_m3: f64,
    dead_volume_m3: f64,
    bulk_modulus_pa: f64,
    p0_pa: f64,
    vapour_pa: f64,
    inflows: usize,
    outflows: usize,
    /// `Some(A)` when the volume has piston inputs x and v (after the flows).
    piston_area_m2: Option<f64>,
    clamped: bool,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let volume_m3 = non_negative(ctx, "volume")?;
    let dead_volume_m3 = positive(ctx, "dead_volume")?;
    let bulk_modulus_pa = positive(ctx, "bulk_modulus")?;
    let p0_pa = finite(ctx, "p0")?;
    let vapour_pa = ctx.scalar("vapour_pressure")?;
    if vapour_pa == f64::INFINITY {
        return Err(ctx.error("vapour_pressure", "the vapour pressure must be finite or -inf (no clamp)"));
    }
    if p0_pa < vapour_pa {
        return Err(ctx.error("p0", format!("p0 = {p0_pa} Pa is below the vapour pressure {vapour_pa} Pa")));
    }
    let inflows = port_count(ctx, "inflows", 0)?;
    let outflows = port_count(ctx, "outflows", 0)?;
    let piston_area_m2 = if ctx.is_set("piston_area") { Some(finite(ctx, "piston_area")?) } else { None };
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
    fn flows(&self) -> usize {
        self.inflows + self.outflows
    }

    fn has_vapour_clamp(&self) -> bool {
        self.vapour_pa > f64::NEG_INFINITY
    }

    /// (V, dV/dx) at piston position x.
    fn volume(&self, u: &[f64]) -> (f64, f64) {
        match self.piston_area_m2 {
            Some(area) => {
                let v = self.volume_m3 + area * u[self.flows()];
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
        let (inflow, outflow) = u[..self.flows()].split_at(self.inflows);
        let mut net = inflow.iter().sum::<f64>() - outflow.iter().sum::<f64>();
        if let Some(area) = self.piston_area_m2 {
            if self.volume(u).1 != 0.0 {
                net -= area * u[self.flows() + 1];
            }
        }
        net
    }
}

impl Block for HydraulicVolume {
    fn ports(&self) -> Ports {
        let flow = Some(Dim::FLOW);
        let mut inputs: Vec<Port> = numbered_inputs("q", self.inflows, false).map(|p| p.with_dim(flow)).collect();
        inputs.extend(numbered_inputs("qout", self.outflows, false).map(|p| p.with_dim(flow)));
        if self.piston_area_m2.is_some() {
            inputs.push(Port::input("x", false).with_dim(Some(Dim::LENGTH)));
            inputs.push(Port::input("v", false).with_dim(Some(Dim::SPEED)));
        }
        Ports { inputs, outputs: vec![Port::output("p").with_dim(Some(Dim::PRESSURE))] }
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

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[0] = ctx.x[0];
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        let net = self.net_inflow(ctx.u);
        dx[0] = if self.clamped && net <= 0.0 { 0.0 } else { self.bulk_modulus_pa / self.volume(ctx.u).0 * net };
    }

    fn partials(&self, ctx: &Ctx, p: &mut Partials) -> bool {
        p.dy_dx[0] = 1.0;
        let net = self.net_inflow(ctx.u);
        if self.clamped && net <= 0.0 {
            return true;
        }
        let (volume, dvolume_dx) = self.volume(ctx.u);
        let stiffness = self.bulk_modulus_pa / volume;
        for i in 0..self.flows() {
            p.df_du[i] = if i < self.inflows { stiffness } else { -stiffness };
        }
        if let Some(area) = self.piston_area_m2 {
            let n = self.flows();
            p.df_du[n] = -stiffness / volume * dvolume_dx * net;
            if dvolume_dx != 0.0 {
                p.df_du[n + 1] = -stiffness * area;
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
        if index == ZC_CAVITATES {
            Direction::Falling
        } else {
            Direction::Rising
        }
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
        let located = |i: usize| matches!(ev.cause, EventCause::ZeroCrossing { index, .. } if index == i);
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

    fn input_names(b: &dyn Block) -> Vec<String> {
        b.ports().inputs.into_iter().map(|p| p.name).collect()
    }

    #[test]
    fn constant_volume_integrates_net_flow() {
        let b = build("volume = \"0.5 L\"\ninflows = 2\noutflows = 1\nbulk_modulus = \"15000 bar\"\np0 = \"2 bar\"");
        assert_eq!(input_names(b.as_ref()), ["q1", "q2", "qout"]);
        assert!(b.ports().inputs.iter().all(|p| !p.feedthrough));
        let mut x0 = [0.0];
        b.initial_states(&mut x0);
        assert_eq!(x0[0], 2e5);
        // beta / V = 1.5e9 / 5e-4 = 3e12 Pa/m^3; net flow 1e-5 + 2e-5 - 0.5e-5 m^3/s.
        let dp = deriv(b.as_ref(), 2e5, &[1e-5, 2e-5, 0.5e-5]);
        assert!((dp - 3e12 * 2.5e-5).abs() < 1e-3, "{dp}");
    }

    #[test]
    fn piston_changes_the_volume() {
        let b = build("volume = \"50 cm^3\"\npiston_area = \"0.00704 m^2\"\ninflows = 1");
        assert_eq!(input_names(b.as_ref()), ["q", "x", "v"]);
        // Seed 000 eq. 5: dp/dt = beta/(V0 + Ap x) (q - Ap v).
        let (beta, v0, ap) = (1.7e9, 5e-5, 0.00704);
        let (q, x, v) = (3e-5, 0.002, 0.01);
        let exact = beta / (v0 + ap * x) * (q - ap * v);
        let dp = deriv(b.as_ref(), 1e5, &[q, x, v]);
        assert!((dp - exact).abs() < 1e-9 * exact.abs(), "{dp} vs {exact}");
        // Piston pulled far out of a shrinking chamber: the dead volume holds, dV/dt = 0.
        let b = build("volume = \"1 cm^3\"\npiston_area = \"-1 cm^2\"\ndead_volume = \"0.1 cm^3\"");
        let dp = deriv(b.as_ref(), 1e5, &[1e-6, 0.5, 3.0]);
        assert!((dp - 1.7e9 / 1e-7 * 1e-6).abs() < 1e-3, "{dp}");
    }

    #[test]
    fn partials_match_finite_differences() {
        let b = build("volume = \"50 cm^3\"\npiston_area = \"0.00704 m^2\"\ninflows = 2\noutflows = 1");
        let u = [3e-5, 1e-6, 2e-6, 0.002, 0.01];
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
        assert_eq!(b.zero_crossing_direction(ZC_CAVITATES), Direction::Falling);
        let mut z = [0.0; 2];
        b.zero_crossings(&Ctx { t: 0.0, x: &[1e5], u: &[-1e-4] }, &mut z);
        assert_eq!(z, [1e5 - 2e3, -1.0]);
        let cause = EventCause::ZeroCrossing { index: ZC_CAVITATES, direction: Direction::Falling };
        let (changed, p, msgs) = event(b.as_mut(), cause, 2e3 - 1e-9, &[-1e-4]);
        assert!(changed);
        assert_eq!(p, 2e3);
        assert!(msgs[0].contains("cavitation"), "{msgs:?}");
        assert_eq!(deriv(b.as_ref(), 2e3, &[-1e-4]), 0.0, "held while drained");
        b.zero_crossings(&Ctx { t: 0.0, x: &[2e3], u: &[-1e-4] }, &mut z);
        assert_eq!(z, [1.0, -1e-4]);
        assert!(!event(b.as_mut(), EventCause::ModeCheck, 2e3, &[-1e-4]).0);
        let (changed, _, _) = event(b.as_mut(), EventCause::ModeCheck, 2e3, &[1e-6]);
        assert!(changed, "refilled");
        assert!(deriv(b.as_ref(), 2e3, &[1e-6]) > 0.0);
        let mut b = build("volume = \"1 L\"\nvapour_pressure = \"-inf\"");
        assert!(!b.has_modes());
        assert_eq!(b.num_zero_crossings(), 0);
        assert!(!event(b.as_mut(), EventCause::ModeCheck, -1e9, &[-1.0]).0);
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
}
