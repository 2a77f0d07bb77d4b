//! `leakage`: flow through the annular clearance between a spool (or piston) and its bore.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec, Partials,
};

use super::{flow_coefficient, orifice_flow, Fluid, DENSITY, DISCHARGE_COEFFICIENT, TRANSITION_PRESSURE};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "leakage",
    category: "hydraulics",
    summary: "Annular clearance leakage between a spool and its bore",
    description: "dp = p_a - p_b, flow positive from a to b.\n\
        law = orifice (seed 002 eq. 3.6): the clearance as an orifice of area pi D c_r,\n\
        q = Cd pi D c_r sqrt(2 |dp| / rho) sign(dp), with the laminar region of `orifice` \
        below |dp| = p_t.\n\
        law = laminar: viscous flow through a concentric annulus of length L \
        (Hagen-Poiseuille between plates, valid for c_r << D),\n\
        q = pi D c_r^3 / (12 mu L) dp, linear in dp.\n\
        Static, no states or events.",
    params: &[
        ParamSpec::required("diameter", ParamKind::Scalar(Some(Dim::LENGTH)), "D: spool diameter")
            .bounded(Bound::Positive),
        ParamSpec::required(
            "radial_clearance",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "c_r: radial clearance between spool and bore",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "law",
            ParamKind::Text { choices: &["orifice", "laminar"] },
            "orifice",
            "orifice: seed 002 eq. 3.6; laminar: annular Hagen-Poiseuille flow",
        ),
        ParamSpec::optional(
            "length",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "5 mm",
            "L: sealing length of the clearance (law = laminar)",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "viscosity",
            ParamKind::Scalar(Some(Dim::VISCOSITY)),
            "0.025 Pa*s",
            "mu: dynamic viscosity (law = laminar; ATF near 40 degC)",
        )
        .bounded(Bound::Positive),
        DISCHARGE_COEFFICIENT,
        DENSITY,
        TRANSITION_PRESSURE,
    ],
    inputs: &[
        PortDecl::input("p_a", "pressure on side a").dim(Dim::PRESSURE).feedthrough(),
        PortDecl::input("p_b", "pressure on side b").dim(Dim::PRESSURE).feedthrough(),
    ],
    outputs: &[PortDecl::output("q", "leakage flow from a to b").dim(Dim::FLOW)],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const P_A: Input = Input::named(&SPEC, "p_a");
const P_B: Input = Input::named(&SPEC, "p_b");
const Q: Output = Output::named(&SPEC, "q");

#[derive(Clone)]
enum Law {
    /// Orifice coefficient Cd pi D c_r sqrt(2/rho) and transition pressure.
    Orifice { coefficient: f64, transition_pa: f64 },
    /// Conductance pi D c_r^3 / (12 mu L), m^3/(s Pa).
    Laminar { conductance: f64 },
}

#[derive(Clone)]
struct Leakage {
    law: Law,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let diameter = ctx.scalar("diameter")?;
    let clearance = ctx.scalar("radial_clearance")?;
    let fluid = Fluid::from_ctx(ctx)?;
    let law = match ctx.text("law")? {
        "laminar" => {
            let length = ctx.scalar("length")?;
            let viscosity = ctx.scalar("viscosity")?;
            Law::Laminar {
                conductance: std::f64::consts::PI * diameter * clearance.powi(3) / (12.0 * viscosity * length),
            }
        }
        _ => Law::Orifice {
            coefficient: flow_coefficient(
                fluid.discharge_coefficient,
                std::f64::consts::PI * diameter * clearance,
                fluid.density_kg_m3,
            ),
            transition_pa: fluid.transition_pa,
        },
    };
    Ok(Box::new(Leakage { law }))
}

impl Leakage {
    /// (q, dq/dp_a).
    fn flow(&self, u: &[f64]) -> (f64, f64) {
        let dp = u[P_A] - u[P_B];
        match self.law {
            Law::Orifice { coefficient, transition_pa } => orifice_flow(dp, coefficient, transition_pa),
            Law::Laminar { conductance } => (conductance * dp, conductance),
        }
    }
}

impl Block for Leakage {
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[Q] = self.flow(ctx.u).0;
    }

    fn partials(&self, ctx: &Ctx, p: &mut Partials) -> bool {
        let slope = self.flow(ctx.u).1;
        let row = Q.index() * p.n_inputs;
        p.dy_du[row + P_A.index()] = slope;
        p.dy_du[row + P_B.index()] = -slope;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ModelErrorKind;

    fn flow(b: &dyn Block, u: &[f64]) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[], u }, &mut y);
        y[Q]
    }

    #[test]
    fn orifice_law_of_seed_002() {
        let b = build_block(&TYPE, "diameter = \"8 mm\"\nradial_clearance = \"5 um\"").unwrap();
        // Cd pi D c sqrt(2 dp / rho) at 10 bar: 0.7 * pi * 8e-3 * 5e-6 * sqrt(2e6 / 813.79).
        let exact = 0.7 * std::f64::consts::PI * 8e-3 * 5e-6 * (2e6 / 813.79f64).sqrt();
        assert!((flow(b.as_ref(), &[11e5, 1e5]) - exact).abs() < 1e-15, "{exact}");
        assert!((flow(b.as_ref(), &[1e5, 11e5]) + exact).abs() < 1e-15);
    }

    #[test]
    fn laminar_annulus() {
        let b = build_block(
            &TYPE,
            "diameter = \"10 mm\"\nradial_clearance = \"10 um\"\nlaw = \"laminar\"\nlength = \"10 mm\"\nviscosity = \"0.02 Pa*s\"",
        )
        .unwrap();
        // pi * 0.01 * (1e-5)^3 / (12 * 0.02 * 0.01) = 1.309e-14 m^3/(s Pa).
        let g = std::f64::consts::PI * 0.01 * 1e-15 / (12.0 * 0.02 * 0.01);
        assert!((g - 1.3090e-14).abs() < 1e-17);
        assert!((flow(b.as_ref(), &[5e5, 0.0]) - g * 5e5).abs() < 1e-20);
        let mut p = Partials::new(0, 2, 1);
        assert!(b.partials(&Ctx { t: 0.0, x: &[], u: &[5e5, 0.0] }, &mut p));
        assert!((p.dy_du[0] - g).abs() < 1e-28 && (p.dy_du[1] + g).abs() < 1e-28);
    }

    #[test]
    fn rejects_bad_geometry() {
        let Err(e) = build_block(&TYPE, "diameter = \"8 mm\"\nradial_clearance = 0") else { panic!("accepted c = 0") };
        assert_eq!(e.kind, ModelErrorKind::BadValue);
        assert!(e.message.contains("radial_clearance"));
        let Err(e) = build_block(&TYPE, "diameter = \"8 mm\"") else { panic!("accepted no clearance") };
        assert_eq!(e.kind, ModelErrorKind::MissingParameter);
        let Err(e) =
            build_block(&TYPE, "diameter = \"8 mm\"\nradial_clearance = \"5 um\"\nlaw = \"laminar\"\nlength = 0")
        else {
            panic!("accepted L = 0")
        };
        assert!(e.message.contains("length"));
    }
}
