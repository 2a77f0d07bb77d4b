//! `sum`: add and subtract inputs, with signs given as a string.

use blocksim_engine::ports::{Output, Port, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, ModelError, ParamKind, ParamSpec, Ports, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "sum",
    category: "math",
    summary: "Add and subtract inputs",
    description: "y = sum_i s_i * u_i, with s_i = +1 or -1 from the i-th character of `signs`. \
        One input per sign: in1..inN, or `in` when there is a single sign (y = +u or -u). \
        Spaces and '|' in `signs` are ignored, as in Simulink (\"|+-\"). No states or modes.",
    params: &[ParamSpec::optional(
        "signs",
        ParamKind::Text { choices: &[] },
        "++",
        "one '+' or '-' per input, e.g. \"+-\" for in1 - in2; at least one",
    )],
    inputs: &[
        PortDecl::input("in1..inN", "u_i, one per sign (`in` if there is only one); all of one unit").feedthrough()
    ],
    outputs: &[PortDecl::output("out", "y = sum of s_i u_i, in the inputs' unit")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const OUT: Output = Output::named(&SPEC, "out");

#[derive(Clone)]
struct Sum {
    signs: Vec<f64>,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let text = ctx.text("signs")?;
    let mut signs = Vec::new();
    for c in text.chars() {
        match c {
            '+' => signs.push(1.0),
            '-' => signs.push(-1.0),
            ' ' | '|' => {}
            other => {
                return Err(ctx
                    .error("signs", format!("`signs` may hold only '+' and '-' (one per input), found '{other}'"))
                    .with_help("e.g. signs = \"+-\" for in1 - in2"));
            }
        }
    }
    if signs.is_empty() {
        return Err(ctx.error("signs", "`signs` needs at least one '+' or '-'").with_help("e.g. signs = \"++\""));
    }
    Ok(Box::new(Sum { signs }))
}

impl Block for Sum {
    /// The terms are of one unit, the output's.
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = crate::units::first_known(inputs);
    }
    fn ports(&self, spec: &BlockSpec) -> Ports {
        Ports { inputs: Port::numbered(&spec.inputs[0], self.signs.len()), ..Ports::declared(spec) }
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = self.signs.iter().zip(ctx.u).map(|(s, u)| s * u).sum();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;

    fn built(body: &str) -> Box<dyn Block> {
        build_block(&TYPE, body).unwrap_or_else(|e| panic!("{e}"))
    }

    fn out(b: &dyn Block, u: &[f64]) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[], u }, &mut y);
        y[0]
    }

    fn input_names(b: &dyn Block) -> Vec<String> {
        b.ports(&SPEC).inputs.into_iter().map(|p| p.name).collect()
    }

    #[test]
    fn default_adds_two() {
        let b = built("");
        assert_eq!(input_names(b.as_ref()), ["in1", "in2"]);
        assert!(b.ports(&SPEC).inputs.iter().all(|p| p.feedthrough));
        assert_eq!(out(b.as_ref(), &[1.5, 2.25]), 3.75);
    }

    #[test]
    fn signs_with_separators() {
        let b = built("signs = \"|+ - -\"");
        assert_eq!(input_names(b.as_ref()), ["in1", "in2", "in3"]);
        assert_eq!(out(b.as_ref(), &[10.0, 3.0, 2.5]), 10.0 - 3.0 - 2.5);
    }

    #[test]
    fn single_sign_single_input() {
        let b = built("signs = \"-\"");
        assert_eq!(input_names(b.as_ref()), ["in"]);
        assert_eq!(out(b.as_ref(), &[4.0]), -4.0);
    }

    #[test]
    fn rejects_bad_signs() {
        for body in ["signs = \"+*\"", "signs = \"\"", "signs = \" | \"", "signs = \"2\""] {
            let Err(err) = build_block(&TYPE, body) else { panic!("accepted {body}") };
            assert_eq!(err.kind, blocksim_engine::ModelErrorKind::BadValue, "{body}");
            assert!(err.message.contains("signs"), "{}", err.message);
        }
    }
}
