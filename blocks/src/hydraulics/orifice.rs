//! `orifice`: a sharp-edged orifice, flow from the pressure difference across it.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec, Partials, Ports,
};

use super::{flow_coefficient, orifice_flow, Fluid, DENSITY, DISCHARGE_COEFFICIENT, TRANSITION_PRESSURE};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "orifice",
    category: "hydraulics",
    summary: "Sharp-edged orifice: turbulent flow with a laminar region near zero pressure difference",
    description: "Seed 002 eq. 3.5 (and the orifice term of seed 000 eq. 5), dp = p_a - p_b:\n\
        q = Cd A sqrt(2 |dp| / rho) sign(dp) for |dp| >= p_t,\n\
        q = Cd A sqrt(2 / rho) dp / sqrt(p_t) for |dp| < p_t (laminar region),\n\
        positive from a to b. The two laws agree at |dp| = p_t, so q is continuous; its slope \
        dq/d(dp) is finite everywhere (Cd A sqrt(2/rho) / sqrt(p_t) at dp = 0) and halves at the \
        transition. A is the area parameter, pi D^2 / 4 from `diameter`, or, with \
        area_input = true, the `area` input (negative values count as 0). Static, no states or events.",
    params: &[
        ParamSpec::omittable(
            "area",
            ParamKind::Scalar(Some(Dim::AREA)),
            "A: flow area; give `area` or `diameter` (not both) unless area_input = true",
        )
        .bounded(Bound::Positive),
        ParamSpec::omittable(
            "diameter",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "D: orifice diameter, A = pi D^2 / 4 (seed 002 eq. 3.5)",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional("area_input", ParamKind::Bool, "false", "take A from the `area` input instead"),
        DISCHARGE_COEFFICIENT,
        DENSITY,
        TRANSITION_PRESSURE,
    ],
    inputs: &[
        PortDecl::input("p_a", "pressure upstream (side a)").dim(Dim::PRESSURE).feedthrough(),
        PortDecl::input("p_b", "pressure downstream (side b)").dim(Dim::PRESSURE).feedthrough(),
        PortDecl::input("area", "flow area (only with area_input = true)").dim(Dim::AREA).feedthrough().optional(),
    ],
    outputs: &[PortDecl::output("q", "flow from a to b").dim(Dim::FLOW)],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const P_A: Input = Input::named(&SPEC, "p_a");
const P_B: Input = Input::named(&SPEC, "p_b");
const AREA: Input = Input::named(&SPEC, "area");
const Q: Output = Output::named(&SPEC, "q");

#[derive(Clone)]
struct Orifice {
    /// Cd sqrt(2/rho), times the area parameter unless the area is an input.
    coefficient: f64,
    transition_pa: f64,
    area_input: bool,
}

/// The area from `area` or `diameter`, exactly one of them set (each bounded > 0).
pub(crate) fn area_parameter(ctx: &BuildCtx) -> Result<f64, ModelError> {
    match (ctx.optional_scalar("area")?, ctx.optional_scalar("diameter")?) {
        (Some(_), Some(_)) => Err(ctx.error("diameter", "give either `area` or `diameter`, not both")),
        (None, None) => Err(ctx
            .error("area", "the orifice needs a flow area")
            .with_help("add `area = \"3.4 mm^2\"` or `diameter = \"2 mm\"`, or area_input = true")),
        (Some(area), None) => Ok(area),
        (None, Some(d)) => Ok(std::f64::consts::PI * d * d / 4.0),
    }
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let fluid = Fluid::from_ctx(ctx)?;
    let area_input = ctx.boolean("area_input")?;
    let area = if area_input {
        if ctx.is_set("area") || ctx.is_set("diameter") {
            let name = if ctx.is_set("area") { "area" } else { "diameter" };
            return Err(ctx.error(name, "with area_input = true the area comes from the `area` input"));
        }
        1.0
    } else {
        area_parameter(ctx)?
    };
    Ok(Box::new(Orifice {
        coefficient: flow_coefficient(fluid.discharge_coefficient, area, fluid.density_kg_m3),
        transition_pa: fluid.transition_pa,
        area_input,
    }))
}

impl Orifice {
    /// (q, dq/dp_a, dq/dA).
    fn flow(&self, u: &[f64]) -> (f64, f64, f64) {
        let area = if self.area_input { u[AREA].max(0.0) } else { 1.0 };
        let (q_unit, slope) = orifice_flow(u[P_A] - u[P_B], self.coefficient, self.transition_pa);
        let dq_darea = if self.area_input && u[AREA] > 0.0 { q_unit } else { 0.0 };
        (area * q_unit, area * slope, dq_darea)
    }
}

impl Block for Orifice {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        Ports::declared(spec).without(AREA, self.area_input)
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[Q] = self.flow(ctx.u).0;
    }

    fn partials(&self, ctx: &Ctx, p: &mut Partials) -> bool {
        let (_, dq_dp, dq_darea) = self.flow(ctx.u);
        let row = Q.index() * p.n_inputs;
        p.dy_du[row + P_A.index()] = dq_dp;
        p.dy_du[row + P_B.index()] = -dq_dp;
        if self.area_input {
            p.dy_du[row + AREA.index()] = dq_darea;
        }
        true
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

    fn flow(b: &dyn Block, u: &[f64]) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[], u }, &mut y);
        y[Q]
    }

    #[test]
    fn seed_000_orifice_flow() {
        // Table 1: Cd 0.7, A 3.4076e-6 m^2, rho 813.79 kg/m^3; 10 bar across it.
        let b = build("area = \"3.4076e-6 m^2\"");
        let exact = 0.7 * 3.4076e-6 * (2.0 * 1e6 / 813.79f64).sqrt();
        assert!((exact - 1.18258e-4).abs() < 1e-8, "hand value {exact}");
        // Without area_input the `area` slot is absent and reads 0.
        assert!((flow(b.as_ref(), &[11e5, 1e5, 0.0]) - exact).abs() < 1e-15);
        assert!((flow(b.as_ref(), &[1e5, 11e5, 0.0]) + exact).abs() < 1e-15, "reverse flow");
        let ports = b.ports(&SPEC);
        assert!(ports.inputs.iter().all(|p| p.feedthrough));
        assert_eq!(ports.inputs.len(), 3);
        assert_eq!(ports.inputs[AREA.index()].role, PortRole::Absent);
        assert!(ports.inputs[P_A.index()].is_connectable() && ports.inputs[P_B.index()].is_connectable());
    }

    #[test]
    fn laminar_region_and_diameter() {
        let b = build("diameter = \"2 mm\"\ndischarge_coefficient = 0.6\ndensity = \"850 kg/m^3\"\ntransition_pressure = \"0.1 bar\"");
        let area = std::f64::consts::PI * 1e-6;
        let k = 0.6 * area * (2.0 / 850.0f64).sqrt();
        // 2000 Pa is below the 10 kPa transition: q = k dp / sqrt(p_t).
        assert!((flow(b.as_ref(), &[2000.0, 0.0, 0.0]) - k * 2000.0 / 1e4f64.sqrt()).abs() < 1e-15);
        assert!((flow(b.as_ref(), &[1e4, 0.0, 0.0]) - k * 100.0).abs() < 1e-15);
        assert_eq!(flow(b.as_ref(), &[3e5, 3e5, 0.0]), 0.0);
        let mut p = Partials::new(0, 3, 1);
        assert!(b.partials(&Ctx { t: 0.0, x: &[], u: &[1e5, 0.0, 0.0] }, &mut p));
        let slope = k / (2.0 * 1e5f64.sqrt());
        assert!((p.dy_du[0] - slope).abs() < 1e-15 && (p.dy_du[1] + slope).abs() < 1e-15);
        assert_eq!(p.dy_du[2], 0.0, "no slope in an absent input");
    }

    #[test]
    fn area_input_scales_the_flow() {
        let b = build("area_input = true");
        let ports = b.ports(&SPEC);
        assert_eq!(ports.inputs.len(), 3);
        assert!(ports.inputs.iter().all(|p| p.is_connectable()));
        let unit = flow(b.as_ref(), &[5e5, 1e5, 1.0]);
        assert!((flow(b.as_ref(), &[5e5, 1e5, 2e-6]) - 2e-6 * unit).abs() < 1e-18);
        assert_eq!(flow(b.as_ref(), &[5e5, 1e5, -1e-6]), 0.0, "negative area closes the orifice");
        let mut p = Partials::new(0, 3, 1);
        b.partials(&Ctx { t: 0.0, x: &[], u: &[5e5, 1e5, 2e-6] }, &mut p);
        assert!((p.dy_du[2] - unit).abs() < 1e-12 * unit);
    }

    #[test]
    fn rejects_missing_or_double_area() {
        for (body, needle) in [
            ("", "flow area"),
            ("area = \"1 mm^2\"\ndiameter = \"1 mm\"", "not both"),
            ("area = \"-1 mm^2\"", "area"),
            ("area = \"1 mm^2\"\narea_input = true", "input"),
            ("area = \"1 mm^2\"\ntransition_pressure = 0", "transition_pressure"),
            ("area = \"1 mm^2\"\ndensity = \"-1 kg/m^3\"", "density"),
        ] {
            let Err(e) = build_block(&TYPE, body) else { panic!("accepted {body}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue, "{body}");
            assert!(e.message.contains(needle), "{body}: {}", e.message);
        }
    }
}
