//! `spool_port`: a valve port metered by a spool land, opening area from the spool position.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec, Partials,
};

use super::{flow_coefficient, orifice_flow, Fluid, DENSITY, DISCHARGE_COEFFICIENT, TRANSITION_PRESSURE};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "spool_port",
    category: "hydraulics",
    summary: "Spool valve port: opening area from spool position with overlap, then orifice flow",
    description: "Opening X = clamp(s x - overlap, 0, max_opening), with s = +1 if the port opens as \
        x grows (opens = positive) and -1 otherwise; overlap > 0 is a closed-centre land (the \
        spool travels that far before the port opens), overlap < 0 an underlap (open at x = 0).\n\
        Area, seed 002 eq. 3.7: A = pi D sqrt(X^2 + c_r^2), the conical surface between the \
        land edge and the port edge; a closed port (X = 0) leaves the clearance annulus pi D c_r \
        of eq. 3.6, so the closed port leaks as `leakage` does. A is continuous and, because \
        dA/dX = 0 at X = 0, also smooth where the port opens: no event is needed.\n\
        Flow: the law of `orifice` (seed 002 eq. 3.5) with area A, dp = p_a - p_b, \
        q = Cd A sqrt(2 |dp| / rho) sign(dp), linear below |dp| = p_t. Static.",
    params: &[
        ParamSpec::required("diameter", ParamKind::Scalar(Some(Dim::LENGTH)), "D: spool land diameter")
            .bounded(Bound::Positive),
        ParamSpec::required(
            "radial_clearance",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "c_r: radial clearance between land and bore",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "overlap",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "0 m",
            "spool travel (in the opening direction) before the port opens; negative: underlap",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional(
            "opens",
            ParamKind::Text { choices: &["positive", "negative"] },
            "positive",
            "direction of spool motion that opens the port",
        ),
        ParamSpec::optional(
            "max_opening",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "inf",
            "largest opening X (the port width), > 0",
        ),
        DISCHARGE_COEFFICIENT,
        DENSITY,
        TRANSITION_PRESSURE,
    ],
    inputs: &[
        PortDecl::input("x", "spool position").dim(Dim::LENGTH).feedthrough(),
        PortDecl::input("p_a", "pressure on side a").dim(Dim::PRESSURE).feedthrough(),
        PortDecl::input("p_b", "pressure on side b").dim(Dim::PRESSURE).feedthrough(),
    ],
    outputs: &[
        PortDecl::output("q", "flow from a to b").dim(Dim::FLOW),
        PortDecl::output("area", "flow area A").dim(Dim::AREA),
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const X: Input = Input::named(&SPEC, "x");
const P_A: Input = Input::named(&SPEC, "p_a");
const P_B: Input = Input::named(&SPEC, "p_b");
const Q: Output = Output::named(&SPEC, "q");
const AREA: Output = Output::named(&SPEC, "area");

#[derive(Clone)]
struct SpoolPort {
    diameter_m: f64,
    clearance_m: f64,
    overlap_m: f64,
    /// +1 or -1: the direction of x that opens the port.
    opening_sign: f64,
    max_opening_m: f64,
    /// Cd sqrt(2/rho).
    unit_coefficient: f64,
    transition_pa: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let fluid = Fluid::from_ctx(ctx)?;
    let max_opening_m = ctx.scalar("max_opening")?;
    if max_opening_m.is_nan() || max_opening_m <= 0.0 {
        return Err(ctx.error("max_opening", format!("`max_opening` must be greater than zero, not {max_opening_m}")));
    }
    Ok(Box::new(SpoolPort {
        diameter_m: ctx.scalar("diameter")?,
        clearance_m: ctx.scalar("radial_clearance")?,
        overlap_m: ctx.scalar("overlap")?,
        opening_sign: if ctx.text("opens")? == "negative" { -1.0 } else { 1.0 },
        max_opening_m,
        unit_coefficient: flow_coefficient(fluid.discharge_coefficient, 1.0, fluid.density_kg_m3),
        transition_pa: fluid.transition_pa,
    }))
}

impl SpoolPort {
    /// (A, dA/dx).
    fn area(&self, x: f64) -> (f64, f64) {
        let raw = self.opening_sign * x - self.overlap_m;
        let opening = raw.clamp(0.0, self.max_opening_m);
        let root = (opening * opening + self.clearance_m * self.clearance_m).sqrt();
        let pi_d = std::f64::consts::PI * self.diameter_m;
        let darea_dx =
            if raw > 0.0 && raw < self.max_opening_m { pi_d * opening / root * self.opening_sign } else { 0.0 };
        (pi_d * root, darea_dx)
    }
}

impl Block for SpoolPort {
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let (area, _) = self.area(ctx.u[X]);
        let (q_unit, _) = orifice_flow(ctx.u[P_A] - ctx.u[P_B], self.unit_coefficient, self.transition_pa);
        y[Q] = area * q_unit;
        y[AREA] = area;
    }

    fn partials(&self, ctx: &Ctx, p: &mut Partials) -> bool {
        let (area, darea_dx) = self.area(ctx.u[X]);
        let (q_unit, slope) = orifice_flow(ctx.u[P_A] - ctx.u[P_B], self.unit_coefficient, self.transition_pa);
        let n = p.n_inputs;
        p.dy_du[Q.index() * n + X.index()] = q_unit * darea_dx;
        p.dy_du[Q.index() * n + P_A.index()] = area * slope;
        p.dy_du[Q.index() * n + P_B.index()] = -area * slope;
        p.dy_du[AREA.index() * n + X.index()] = darea_dx;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ModelErrorKind;
    use std::f64::consts::PI;

    fn build(params: &str) -> Box<dyn Block> {
        build_block(&TYPE, params).unwrap_or_else(|e| panic!("build failed: {}", e.message))
    }

    fn eval(b: &dyn Block, u: &[f64]) -> [f64; 2] {
        let mut y = [f64::NAN; 2];
        b.outputs(&Ctx { t: 0.0, x: &[], u }, &mut y);
        y
    }

    const PORT: &str = "diameter = \"6 mm\"\nradial_clearance = \"4 um\"\noverlap = \"0.2 mm\"";

    #[test]
    fn closed_port_leaks_through_the_clearance() {
        let b = build(PORT);
        let [q, area] = eval(b.as_ref(), &[0.1e-3, 6e5, 1e5]);
        let leak_area = PI * 6e-3 * 4e-6;
        assert!((area - leak_area).abs() < 1e-18, "{area}");
        let exact = 0.7 * leak_area * (2.0 * 5e5 / 813.79f64).sqrt();
        assert!((q - exact).abs() < 1e-16, "{q} vs {exact}");
    }

    #[test]
    fn open_port_area_of_seed_002_eq_3_7() {
        let b = build(PORT);
        // x = 0.5 mm: X = 0.3 mm, A = pi D sqrt(X^2 + c^2).
        let [q, area] = eval(b.as_ref(), &[0.5e-3, 6e5, 1e5]);
        let exact_area = PI * 6e-3 * (0.3e-3f64.powi(2) + 4e-6f64.powi(2)).sqrt();
        assert!((area - exact_area).abs() < 1e-15 * exact_area.max(1.0));
        assert!((q - 0.7 * exact_area * (1e6 / 813.79f64).sqrt()).abs() < 1e-12);
        // A negative-opening port (an exhaust) with underlap is open at x = 0 and closes at x = 0.1 mm.
        let b = build("diameter = \"6 mm\"\nradial_clearance = \"4 um\"\noverlap = \"-0.1 mm\"\nopens = \"negative\"");
        let at_rest = eval(b.as_ref(), &[0.0, 3e5, 1e5])[1];
        assert!((at_rest - PI * 6e-3 * (1e-8f64 + 1.6e-11).sqrt()).abs() < 1e-12);
        assert!((eval(b.as_ref(), &[0.3e-3, 3e5, 1e5])[1] - PI * 6e-3 * 4e-6).abs() < 1e-18, "closed");
        let b = build(&format!("{PORT}\nmax_opening = \"1 mm\""));
        assert_eq!(eval(b.as_ref(), &[5e-3, 2e5, 1e5])[1], eval(b.as_ref(), &[1.2e-3, 2e5, 1e5])[1], "saturated");
    }

    #[test]
    fn partials_match_finite_differences() {
        let b = build(PORT);
        for u in [[0.5e-3, 6e5, 1e5], [0.1e-3, 1e5, 4e5], [0.3e-3, 1e5 + 10.0, 1e5]] {
            let mut p = Partials::new(0, 3, 2);
            assert!(b.partials(&Ctx { t: 0.0, x: &[], u: &u }, &mut p));
            for j in 0..3 {
                let h = 1e-7 * u[j].abs();
                let mut up = u;
                up[j] += h;
                let (y1, y0) = (eval(b.as_ref(), &up), eval(b.as_ref(), &u));
                for o in 0..2 {
                    let fd = (y1[o] - y0[o]) / h;
                    let a = p.dy_du[o * 3 + j];
                    assert!((a - fd).abs() <= 1e-5 * fd.abs().max(1e-12), "y{o}/u{j} at {u:?}: {a} vs {fd}");
                }
            }
        }
    }

    #[test]
    fn rejects_bad_parameters() {
        for body in [
            "diameter = 0\nradial_clearance = \"4 um\"",
            "diameter = \"6 mm\"\nradial_clearance = \"4 um\"\nmax_opening = 0",
            "diameter = \"6 mm\"\nradial_clearance = \"4 um\"\noverlap = \"inf\"",
            "diameter = \"6 mm\"\nradial_clearance = \"4 um\"\nopens = \"up\"",
        ] {
            let Err(e) = build_block(&TYPE, body) else { panic!("accepted {body}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue, "{body}");
        }
    }
}
