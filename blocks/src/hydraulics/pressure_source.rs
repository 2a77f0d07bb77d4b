//! `pressure_source`: an ideal pressure source (a regulated line pressure, a pump with a
//! relief valve), constant or following an input.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec, Partials, Ports,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "pressure_source",
    category: "hydraulics",
    summary: "Ideal pressure source: constant or input-driven pressure",
    description: "p = pressure (source = constant), or p = p_command (source = input: the \
        `p_command` input, direct feedthrough). Ideal: it supplies whatever flow the circuit \
        draws at that pressure, so feed volumes from it through a restriction (an `orifice`). \
        Static, no states or events.",
    params: &[
        ParamSpec::optional(
            "source",
            ParamKind::Text { choices: &["constant", "input"] },
            "constant",
            "constant: p = pressure; input: p follows the p_command input",
        ),
        ParamSpec::optional(
            "pressure",
            ParamKind::Scalar(Some(Dim::PRESSURE)),
            "1 bar",
            "the constant pressure (source = constant)",
        )
        .bounded(Bound::Finite),
    ],
    inputs: &[PortDecl::input("p_command", "pressure to deliver (only with source = input)")
        .dim(Dim::PRESSURE)
        .feedthrough()
        .optional()],
    outputs: &[PortDecl::output("p", "source pressure").dim(Dim::PRESSURE)],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const P_COMMAND: Input = Input::named(&SPEC, "p_command");
const P: Output = Output::named(&SPEC, "p");

#[derive(Clone)]
struct PressureSource {
    /// `None`: the pressure follows the input.
    constant_pa: Option<f64>,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let constant_pa = match ctx.text("source")? {
        "input" => {
            if ctx.is_set("pressure") {
                return Err(ctx.error("pressure", "with source = \"input\" the pressure comes from `p_command`"));
            }
            None
        }
        _ => Some(ctx.scalar("pressure")?),
    };
    Ok(Box::new(PressureSource { constant_pa }))
}

impl Block for PressureSource {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        Ports::declared(spec).without(P_COMMAND, self.constant_pa.is_none())
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[P] = self.constant_pa.unwrap_or_else(|| ctx.u[P_COMMAND]);
    }

    fn partials(&self, _ctx: &Ctx, p: &mut Partials) -> bool {
        if self.constant_pa.is_none() {
            p.dy_du[P.index() * p.n_inputs + P_COMMAND.index()] = 1.0;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ports::PortRole;

    fn out(b: &dyn Block, u: &[f64]) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[], u }, &mut y);
        y[P]
    }

    #[test]
    fn constant_and_input() {
        let b = build_block(&TYPE, "pressure = \"16 bar\"").unwrap();
        let ports = b.ports(&SPEC);
        assert_eq!(ports.inputs.len(), 1, "the absent input keeps its slot");
        assert_eq!(ports.inputs[P_COMMAND.index()].role, PortRole::Absent);
        // An absent input reads 0: the constant must not depend on it.
        assert_eq!(out(b.as_ref(), &[0.0]), 16e5);
        let b = build_block(&TYPE, "source = \"input\"").unwrap();
        let ports = b.ports(&SPEC);
        assert_eq!(ports.inputs[P_COMMAND.index()].name, "p_command");
        assert!(ports.inputs[P_COMMAND.index()].is_connectable());
        assert_eq!(out(b.as_ref(), &[3.5e5]), 3.5e5);
        let mut p = Partials::new(0, 1, 1);
        assert!(b.partials(&Ctx { t: 0.0, x: &[], u: &[0.0] }, &mut p));
        assert_eq!(p.dy_du[0], 1.0);
    }

    #[test]
    fn rejects_contradictions() {
        assert!(build_block(&TYPE, "source = \"input\"\npressure = \"2 bar\"").is_err());
        assert!(build_block(&TYPE, "pressure = \"inf\"").is_err());
        assert!(build_block(&TYPE, "pressure = \"2 m\"").is_err());
    }
}
