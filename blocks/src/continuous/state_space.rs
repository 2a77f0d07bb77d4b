//! `state_space`: a linear time-invariant system dx/dt = A x + B u, y = C x + D u.

use blocksim_engine::build::{Matrix, MatrixShape};
use blocksim_engine::ports::{Input, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, ModelError, ParamKind, ParamSpec, Port, Ports, SignalUnit,
};
use nalgebra::{DMatrix, DVector};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "state_space",
    category: "continuous",
    summary: "Linear time-invariant system in state-space form",
    description: "dx/dt = A x + B u, y = C x + D u, x(t0) = x0, with N states, M inputs and P outputs: \
        A is N x N, B is N x M, C is P x N, D is P x M.\n\
        Matrices are arrays of rows, e.g. A = [[0, 1], [-4, -0.4]]. A flat array is a matrix \
        that is a single row or column, read against the sizes already known (A gives N, B gives \
        M, C gives P): B flat is a column of N entries (M = 1) when N > 1 and a row of M entries \
        when N = 1; C flat is a row of N entries (P = 1) when N > 1 and a column of P entries when \
        N = 1; D flat is a row when P = 1, a column when M = 1; A flat only when N = 1.\n\
        Input j is direct feedthrough iff column j of D is non-zero. No modes or events.",
    params: &[
        ParamSpec::required("A", ParamKind::Matrix, "state matrix, N x N (1/s)").bounded(Bound::Finite),
        ParamSpec::required("B", ParamKind::Matrix, "input matrix, N x M (state unit per input unit per second)")
            .bounded(Bound::Finite),
        ParamSpec::required("C", ParamKind::Matrix, "output matrix, P x N (output unit per state unit)")
            .bounded(Bound::Finite),
        ParamSpec::omittable(
            "D",
            ParamKind::Matrix,
            "feedthrough matrix, P x M (output unit per input unit); left out: all zeros",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional("x0", ParamKind::List(None), "[]", "initial state, N entries (state units); [] = zeros"),
    ],
    inputs: &[PortDecl::input("in1..inM", "u_j (`in` when M = 1); direct feedthrough iff column j of D is non-zero")],
    outputs: &[PortDecl::output("out1..outP", "y_i = sum_k C_ik x_k + sum_j D_ij u_j (`out` when P = 1)")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

/// A linear system in state-space form, evaluated in place without allocation; also the
/// runtime of `transfer_fcn` (its controllable canonical realization).
#[derive(Clone)]
pub(crate) struct LinearSystem {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    x0: DVector<f64>,
    /// Input j is read by `outputs` iff column j of D is non-zero.
    feedthrough: Vec<bool>,
    /// A single-input, single-output system's output unit over its input's, where known
    /// (a transfer function's: num's over den's); `None`: the output's unit is not known.
    gain_unit: Option<SignalUnit>,
}

impl LinearSystem {
    /// Dimensions must agree (A N x N, B N x M, C P x N, D P x M, x0 N); callers check them.
    pub(crate) fn new(a: DMatrix<f64>, b: DMatrix<f64>, c: DMatrix<f64>, d: DMatrix<f64>, x0: DVector<f64>) -> Self {
        let feedthrough = (0..d.ncols()).map(|j| d.column(j).iter().any(|&v| v != 0.0)).collect();
        LinearSystem { a, b, c, d, x0, feedthrough, gain_unit: None }
    }

    /// The same system, its output in its input's unit times `gain_unit` (if known).
    pub(crate) fn with_gain_unit(mut self, gain_unit: Option<SignalUnit>) -> Self {
        self.gain_unit = gain_unit;
        self
    }
}

impl Block for LinearSystem {
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        if let (Some(gain), [Some(input)], [output]) = (self.gain_unit, inputs, outputs) {
            *output = input.times(gain);
        }
    }
    /// From the first input and output `spec` declares: the pattern `in1..inM` /
    /// `out1..outP` of `state_space`, or `transfer_fcn`'s single `in` and `out`.
    fn ports(&self, spec: &BlockSpec) -> Ports {
        let mut inputs = Port::numbered(&spec.inputs[0], self.b.ncols());
        for (port, &ft) in inputs.iter_mut().zip(&self.feedthrough) {
            port.feedthrough = ft;
        }
        Ports { inputs, outputs: Port::numbered(&spec.outputs[0], self.c.nrows()) }
    }

    fn num_states(&self) -> usize {
        self.a.nrows()
    }

    fn initial_states(&self, x0: &mut [f64]) {
        x0.copy_from_slice(self.x0.as_slice());
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate() {
            let mut acc = 0.0;
            for (k, &xk) in ctx.x.iter().enumerate() {
                acc += self.c[(i, k)] * xk;
            }
            for (j, &ft) in self.feedthrough.iter().enumerate() {
                if ft {
                    acc += self.d[(i, j)] * ctx.u[Input::nth(j)];
                }
            }
            *yi = acc;
        }
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        for (i, dxi) in dx.iter_mut().enumerate() {
            let mut acc = 0.0;
            for (k, &xk) in ctx.x.iter().enumerate() {
                acc += self.a[(i, k)] * xk;
            }
            for (j, &uj) in ctx.u.iter().enumerate() {
                acc += self.b[(i, j)] * uj;
            }
            *dxi = acc;
        }
    }
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    // The engine has read each matrix (at least one entry, rows of equal length, finite
    // entries); its sizes against the others' are the block's to check.
    let a = matrix(ctx, "A", ctx.table("A")?, Shape { rows: None, cols: None })?;
    let n = a.nrows();
    if a.ncols() != n {
        return Err(ctx.error("A", format!("A must be square (N x N), found {} x {}", a.nrows(), a.ncols())));
    }
    let b = matrix(ctx, "B", ctx.table("B")?, Shape { rows: Some(n), cols: None })?;
    let c = matrix(ctx, "C", ctx.table("C")?, Shape { rows: None, cols: Some(n) })?;
    let (m, p) = (b.ncols(), c.nrows());
    let d = match ctx.optional_table("D")? {
        Some(d) => matrix(ctx, "D", d, Shape { rows: Some(p), cols: Some(m) })?,
        None => DMatrix::zeros(p, m),
    };
    let x0 = ctx.list("x0")?;
    let x0 = match x0.len() {
        0 => DVector::zeros(n),
        len if len == n => DVector::from_column_slice(x0),
        len => return Err(ctx.error("x0", format!("x0 must have N = {n} entries (one per row of A), found {len}"))),
    };
    Ok(Box::new(LinearSystem::new(a, b, c, d, x0)))
}

/// Sizes of a matrix already fixed by the matrices read before it.
#[derive(Clone, Copy)]
struct Shape {
    rows: Option<usize>,
    cols: Option<usize>,
}

impl Shape {
    fn describe(self) -> String {
        let side = |s: Option<usize>, what: &str| s.map_or_else(|| what.to_string(), |v| v.to_string());
        format!("{} x {}", side(self.rows, "any"), side(self.cols, "any"))
    }
}

/// Matrix `name` as `written`, checked against `shape`: a flat array is the row or the
/// column `shape` leaves room for (see the spec).
fn matrix(ctx: &BuildCtx, name: &str, written: &Matrix, shape: Shape) -> Result<DMatrix<f64>, ModelError> {
    let expected = shape.describe();
    let m = match written.shape {
        MatrixShape::Rows | MatrixShape::Single => DMatrix::from_row_slice(written.rows, written.cols, &written.values),
        MatrixShape::Flat => {
            let k = written.values.len();
            let as_row = DMatrix::from_row_slice(1, k, &written.values);
            let as_col = DMatrix::from_column_slice(k, 1, &written.values);
            match (shape.rows, shape.cols) {
                (None, None) if k == 1 => as_row,
                (None, None) => {
                    return Err(ctx.error(name, format!("{name} must be square: write it as an array of rows")));
                }
                (Some(1), None) => as_row,
                (Some(r), None) if k == r => as_col,
                (None, Some(1)) => as_col,
                (None, Some(c)) if k == c => as_row,
                (Some(1), Some(c)) if k == c => as_row,
                (Some(r), Some(1)) if k == r => as_col,
                _ => {
                    return Err(ctx.error(
                        name,
                        format!("{name} must be {expected}; a flat array of {k} entries does not fit (write it as an array of rows)"),
                    ));
                }
            }
        }
    };
    let fits = |want: Option<usize>, got: usize| want.is_none_or(|w| w == got);
    if !fits(shape.rows, m.nrows()) || !fits(shape.cols, m.ncols()) {
        return Err(ctx.error(name, format!("{name} must be {expected}, found {} x {}", m.nrows(), m.ncols())));
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ModelErrorKind;

    fn build(params: &str) -> Box<dyn Block> {
        match build_block(&TYPE, params) {
            Ok(b) => b,
            Err(e) => panic!("build failed: {}", e.message),
        }
    }

    /// The error building from `params`, with its place: `<test>:line:column: message`.
    fn error(params: &str) -> String {
        let Err(e) = build_block(&TYPE, params) else { panic!("accepted {params}") };
        assert_eq!(e.kind, ModelErrorKind::BadValue);
        e.to_string()
    }

    #[test]
    fn mass_spring_damper() {
        // x = [position, speed], u = force, m = 2, k = 8, c = 0.4: y1 = position, y2 = speed.
        let b = build("A = [[0, 1], [-4, -0.2]]\nB = [0, 0.5]\nC = [[1, 0], [0, 1]]\nx0 = [0.1, 0]");
        assert_eq!(b.num_states(), 2);
        assert_eq!(b.state_names(), vec!["x1".to_string(), "x2".to_string()]);
        let mut x0 = [f64::NAN; 2];
        b.initial_states(&mut x0);
        assert_eq!(x0, [0.1, 0.0]);
        let ports = b.ports(&SPEC);
        assert_eq!(ports.inputs, vec![Port::input("in", false)]);
        assert_eq!(ports.outputs.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(), ["out1", "out2"]);
        let ctx = Ctx { t: 0.0, x: &[0.1, -0.5], u: &[3.0] };
        let mut dx = [f64::NAN; 2];
        b.derivatives(&ctx, &mut dx);
        assert_eq!(dx, [-0.5, -4.0 * 0.1 - 0.2 * -0.5 + 0.5 * 3.0]);
        let mut y = [f64::NAN; 2];
        b.outputs(&ctx, &mut y);
        assert_eq!(y, [0.1, -0.5]);
    }

    #[test]
    fn feedthrough_per_column_of_d() {
        let b = build("A = [[-1]]\nB = [[1, 2, 3]]\nC = [[1], [2]]\nD = [[0, 5, 0], [0, 1, 0]]");
        let ports = b.ports(&SPEC);
        let names: Vec<_> = ports.inputs.iter().map(|p| (p.name.as_str(), p.feedthrough)).collect();
        assert_eq!(names, [("in1", false), ("in2", true), ("in3", false)]);
        let mut y = [f64::NAN; 2];
        // Non-feedthrough inputs are NaN here: outputs must not read them.
        b.outputs(&Ctx { t: 0.0, x: &[2.0], u: &[f64::NAN, 10.0, f64::NAN] }, &mut y);
        assert_eq!(y, [2.0 + 50.0, 4.0 + 10.0]);
        let mut dx = [f64::NAN];
        b.derivatives(&Ctx { t: 0.0, x: &[2.0], u: &[1.0, 1.0, 1.0] }, &mut dx);
        assert_eq!(dx, [-2.0 + 6.0]);
    }

    #[test]
    fn flat_vectors_and_scalars() {
        // N = 1: B flat is a row (M = 2), C flat is a column (P = 3).
        let b = build("A = -2\nB = [1, 1]\nC = [1, 2, 3]\nD = [[0, 0], [0, 0], [1, 0]]");
        let ports = b.ports(&SPEC);
        assert_eq!(ports.inputs.len(), 2);
        assert_eq!(ports.outputs.len(), 3);
        // N = 2: C flat is a row (P = 1), D a lone number.
        let b = build("A = [[0, 1], [0, 0]]\nB = [0, 1]\nC = [1, 0]\nD = 2");
        assert_eq!(b.ports(&SPEC).outputs, vec![Port::output("out")]);
        assert_eq!(b.ports(&SPEC).inputs, vec![Port::input("in", true)]);
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[3.0, 4.0], u: &[0.5] }, &mut y);
        assert_eq!(y, [4.0]);
    }

    #[test]
    fn shape_errors_name_matrix_and_shape() {
        let m = error("A = [[0, 1], [0, 0], [1, 1]]\nB = [0, 1]\nC = [1, 0]");
        assert!(m.contains("A must be square") && m.contains("3 x 2"), "{m}");
        let m = error("A = [[0, 1], [0, 0]]\nB = [[1], [2], [3]]\nC = [1, 0]");
        assert!(m.contains("B must be 2 x any, found 3 x 1"), "{m}");
        let m = error("A = [[0, 1], [0, 0]]\nB = [0, 1, 2]\nC = [1, 0]");
        assert!(m.contains("B must be 2 x any") && m.contains("flat array of 3"), "{m}");
        let m = error("A = [[0, 1], [0, 0]]\nB = [0, 1]\nC = [[1, 0, 0]]");
        assert!(m.contains("C must be any x 2, found 1 x 3"), "{m}");
        let m = error("A = [[0, 1], [0, 0]]\nB = [0, 1]\nC = [1, 0]\nD = [[1, 2]]");
        assert!(m.contains("D must be 1 x 1, found 1 x 2"), "{m}");
        let m = error("A = [[0, 1], [0]]\nB = [0, 1]\nC = [1, 0]");
        assert_eq!(m, "<test>:1:14: row 1 of `A` has 1 values, row 0 has 2");
        let m = error("A = [1, 2]\nB = [0, 1]\nC = [1, 0]");
        assert!(m.contains("A must be square"), "{m}");
        let m = error("A = [[0, 1], [0, 0]]\nB = [0, 1]\nC = [1, 0]\nx0 = [1, 2, 3]");
        assert!(m.contains("x0 must have N = 2 entries"), "{m}");
        let m = error("A = []\nB = []\nC = []");
        assert_eq!(m, "<test>:1:5: parameter `A` of block `test` must have at least one entry");
        let m = error("A = [[1, [2]], [0, 0]]\nB = [0, 1]\nC = [1, 0]");
        assert!(!m.is_empty());
        let m = error("A = { a = 1 }\nB = [0, 1]\nC = [1, 0]");
        assert_eq!(
            m,
            "<test>:1:5: parameter `A` of block `test` must be an array of rows such as [[1, 2], [3, 4]], a flat array \
             or a number, not a table"
        );
        let m = error("A = [[0, 1], [0, 0]]\nB = [0, 1]\nC = [1, 0]\nD = \"inf\"");
        assert_eq!(m, "<test>:4:5: every element of parameter `D` of block `test` must be finite, not inf");
    }

    #[test]
    fn required_matrices() {
        let Err(e) = build_block(&TYPE, "A = [[1]]\nB = [[1]]") else { panic!("built without C") };
        assert_eq!(e.kind, ModelErrorKind::MissingParameter);
    }
}
