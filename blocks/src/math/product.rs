//! `product`: multiply and divide inputs, with operations given as a string.

use blocksim_engine::ports::{Output, Port, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, ModelError, ParamKind, ParamSpec, Ports, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "product",
    category: "math",
    summary: "Multiply and divide inputs",
    description: "y = prod_i u_i^(e_i), with e_i = +1 for '*' and -1 for '/' at the i-th character \
        of `ops`, applied left to right starting from 1 (\"*/\" gives in1/in2, \"/\" gives 1/in). \
        One input per operation: in1..inN, or `in` when there is a single one. Spaces and '|' \
        are ignored. Division by zero follows IEEE arithmetic (inf or NaN); no states or modes.",
    params: &[ParamSpec::optional(
        "ops",
        ParamKind::Text { choices: &[] },
        "**",
        "one '*' (multiply) or '/' (divide) per input, e.g. \"**/\" for in1*in2/in3; at least one",
    )],
    inputs: &[PortDecl::input("in1..inN", "u_i, one per operation (`in` if there is only one)").feedthrough()],
    outputs: &[PortDecl::output("out", "y = product of u_i^(+-1), in the product of their units")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const OUT: Output = Output::named(&SPEC, "out");

#[derive(Clone)]
struct Product {
    /// true: divide by the input; false: multiply.
    divide: Vec<bool>,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let text = ctx.text("ops")?;
    let mut divide = Vec::new();
    for c in text.chars() {
        match c {
            '*' => divide.push(false),
            '/' => divide.push(true),
            ' ' | '|' => {}
            other => {
                return Err(ctx
                    .error("ops", format!("`ops` may hold only '*' and '/' (one per input), found '{other}'"))
                    .with_help("e.g. ops = \"*/\" for in1 / in2"));
            }
        }
    }
    if divide.is_empty() {
        return Err(ctx.error("ops", "`ops` needs at least one '*' or '/'").with_help("e.g. ops = \"**\""));
    }
    Ok(Box::new(Product { divide }))
}

impl Block for Product {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        Ports { inputs: Port::numbered(&spec.inputs[0], self.divide.len()), ..Ports::declared(spec) }
    }

    /// The product's unit, once every factor's is known.
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        let mut unit = Some(SignalUnit::NUMBER);
        for (&div, u) in self.divide.iter().zip(inputs) {
            unit = match (unit, u) {
                (Some(p), Some(u)) => {
                    if div {
                        p.per(*u)
                    } else {
                        p.times(*u)
                    }
                }
                _ => None,
            };
        }
        outputs[OUT.index()] = unit;
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let mut p = 1.0;
        for (&div, &u) in self.divide.iter().zip(ctx.u) {
            if div {
                p /= u;
            } else {
                p *= u;
            }
        }
        y[OUT] = p;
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

    #[test]
    fn default_multiplies_two() {
        let b = built("");
        let names: Vec<_> = b.ports(&SPEC).inputs.into_iter().map(|p| p.name).collect();
        assert_eq!(names, ["in1", "in2"]);
        assert_eq!(out(b.as_ref(), &[3.0, -2.5]), -7.5);
    }

    #[test]
    fn mixed_ops() {
        let b = built("ops = \"*/ *\"");
        assert_eq!(b.ports(&SPEC).inputs.len(), 3);
        assert_eq!(out(b.as_ref(), &[6.0, 4.0, 3.0]), 6.0 / 4.0 * 3.0);
    }

    #[test]
    fn single_divide_is_reciprocal() {
        let b = built("ops = \"/\"");
        assert_eq!(b.ports(&SPEC).inputs[0].name, "in");
        assert_eq!(out(b.as_ref(), &[4.0]), 0.25);
    }

    #[test]
    fn rejects_bad_ops() {
        for body in ["ops = \"*+\"", "ops = \"\"", "ops = \"x\""] {
            let Err(err) = build_block(&TYPE, body) else { panic!("accepted {body}") };
            assert!(err.message.contains("ops"), "{}", err.message);
        }
    }
}
