//! `lookup_2d`: a two-dimensional table y = f(u1, u2) with bilinear interpolation.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec, Ports,
};

use super::{breakpoints, fraction, segment};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "lookup_2d",
    category: "lookup",
    summary: "Two-dimensional lookup table with bilinear interpolation",
    description: "Row breakpoints r_0 < ... < r_(R-1) for in1, column breakpoints c_0 < ... < c_(C-1) \
        for in2, and a table of R rows of C values (table[i][j] is the output at (r_i, c_j)), \
        e.g. an engine torque map with throttle rows and speed columns.\n\
        With (i, j) the cell holding (u1, u2) (binary search) and fractions \
        f = (u1 - r_i)/(r_(i+1) - r_i), g = (u2 - c_j)/(c_(j+1) - c_j):\n\
        y = (1-f)(1-g) T[i][j] + (1-f) g T[i][j+1] + f (1-g) T[i+1][j] + f g T[i+1][j+1].\n\
        Beyond the breakpoints, extrapolation = clamp limits f and g to [0, 1] (each input is \
        held at its end breakpoint) and extrapolation = linear extends the edge cells. The \
        output is continuous in both inputs, so it needs no events.",
    params: &[
        ParamSpec::required(
            "row_breakpoints",
            ParamKind::List(None),
            "values of in1 at the table rows, strictly increasing, at least two",
        )
        .bounded(Bound::Finite),
        ParamSpec::required(
            "column_breakpoints",
            ParamKind::List(None),
            "values of in2 at the table columns, strictly increasing, at least two",
        )
        .bounded(Bound::Finite),
        ParamSpec::required(
            "table",
            ParamKind::Table(None),
            "one row per row breakpoint, each with one value per column breakpoint; numbers or quantities \
             such as \"120 N*m\", all of one dimension",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional(
            "extrapolation",
            ParamKind::Text { choices: &["clamp", "linear"] },
            "clamp",
            "beyond the breakpoints: hold the edge values, or extend the edge cells",
        ),
    ],
    inputs: &[
        PortDecl::input("in1", "u1, looked up along the rows").feedthrough(),
        PortDecl::input("in2", "u2, looked up along the columns").feedthrough(),
    ],
    outputs: &[PortDecl::output("out", "y = f(u1, u2), of the dimension of the table's quantities")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN1: Input = Input::named(&SPEC, "in1");
const IN2: Input = Input::named(&SPEC, "in2");
const OUT: Output = Output::named(&SPEC, "out");

#[derive(Clone)]
pub(crate) struct Lookup2d {
    rows: Vec<f64>,
    cols: Vec<f64>,
    /// Row-major, rows.len() x cols.len().
    table: Vec<f64>,
    extrapolate: bool,
    dim: Option<Dim>,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let map = Map::read(ctx, ["row_breakpoints", "column_breakpoints", "table"])?;
    Ok(Box::new(Lookup2d::new(map, ctx.text("extrapolation")? == "linear")))
}

impl Lookup2d {
    /// The lookup of `map`, extrapolating linearly beyond its breakpoints or not.
    pub(crate) fn new(map: Map, extrapolate: bool) -> Self {
        Lookup2d { dim: map.dim, rows: map.rows, cols: map.cols, table: map.table, extrapolate }
    }

    /// The map's value at (u1, u2), bilinear in the cell holding it.
    pub(crate) fn at(&self, u1: f64, u2: f64) -> f64 {
        let (i, j) = (segment(&self.rows, u1), segment(&self.cols, u2));
        let f = fraction(&self.rows, i, u1, self.extrapolate);
        let g = fraction(&self.cols, j, u2, self.extrapolate);
        let nc = self.cols.len();
        let at = |r: usize, c: usize| self.table[r * nc + c];
        (1.0 - f) * ((1.0 - g) * at(i, j) + g * at(i, j + 1)) + f * ((1.0 - g) * at(i + 1, j) + g * at(i + 1, j + 1))
    }
}

/// A map over two breakpoint lists, as `lookup_2d`, `solenoid` and `engine` read it from
/// their parameters: rows along the first list, columns along the second.
pub(crate) struct Map {
    pub rows: Vec<f64>,
    pub cols: Vec<f64>,
    /// Row-major, rows.len() x cols.len().
    pub table: Vec<f64>,
    pub dim: Option<Dim>,
}

impl Map {
    /// The parameters `[rows, cols, table]` of `ctx`: two breakpoint lists and a `Table`
    /// with one row per row breakpoint and one value per column breakpoint.
    pub(crate) fn read(ctx: &BuildCtx, [rows, cols, table]: [&str; 3]) -> Result<Map, ModelError> {
        let row_bp = breakpoints(ctx, rows)?;
        let col_bp = breakpoints(ctx, cols)?;
        let matrix = ctx.table(table)?;
        if matrix.rows != row_bp.len() || matrix.cols != col_bp.len() {
            return Err(ctx.error(
                table,
                format!(
                    "{table} is {} x {}, but {rows} has {} breakpoints and {cols} {} (one row per {rows} breakpoint, \
                     one value per {cols} breakpoint)",
                    matrix.rows,
                    matrix.cols,
                    row_bp.len(),
                    col_bp.len()
                ),
            ));
        }
        Ok(Map { rows: row_bp.to_vec(), cols: col_bp.to_vec(), table: matrix.values.clone(), dim: matrix.dim })
    }
}

impl Block for Lookup2d {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        let mut ports = Ports::declared(spec);
        // A table of bare numbers holds pure numbers.
        ports.outputs[OUT.index()].dim = Some(self.dim.unwrap_or(Dim::DIMENSIONLESS));
        ports
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = self.at(ctx.u[IN1], ctx.u[IN2]);
    }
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

    fn out(b: &dyn Block, u1: f64, u2: f64) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[u1, u2] }, &mut y);
        y[0]
    }

    /// T = 1 + u1 + 10 u2 + u1 u2 on a non-uniform grid: bilinear interpolation is exact.
    const MAP: &str = "row_breakpoints = [0, 1, 3]\ncolumn_breakpoints = [0, 2]\n\
                       table = [[1, 21], [2, 24], [4, 30]]";

    fn exact(u1: f64, u2: f64) -> f64 {
        1.0 + u1 + 10.0 * u2 + u1 * u2
    }

    #[test]
    fn bilinear_at_and_between_breakpoints() {
        let b = build(MAP);
        let ports = b.ports(&SPEC);
        assert_eq!(ports.inputs.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(), ["in1", "in2"]);
        assert!(ports.inputs.iter().all(|p| p.feedthrough));
        for (u1, u2) in [(0.0, 0.0), (1.0, 2.0), (3.0, 0.0), (0.5, 1.0), (2.0, 0.5), (2.9, 1.9)] {
            let y = out(b.as_ref(), u1, u2);
            assert!((y - exact(u1, u2)).abs() < 1e-12, "({u1}, {u2}): {y} vs {}", exact(u1, u2));
        }
    }

    #[test]
    fn clamp_and_linear_extrapolation() {
        let b = build(MAP);
        assert_eq!(out(b.as_ref(), -1.0, -5.0), 1.0, "corner held");
        assert_eq!(out(b.as_ref(), 5.0, 1.0), exact(3.0, 1.0), "rows held at the last breakpoint");
        let b = build(&format!("{MAP}\nextrapolation = \"linear\""));
        // The map is bilinear everywhere, so extending the edge cells reproduces it.
        for (u1, u2) in [(-1.0, 1.0), (1.0, 4.0), (2.0, -1.0), (5.0, 0.0), (-2.0, 7.0)] {
            let y = out(b.as_ref(), u1, u2);
            assert!((y - exact(u1, u2)).abs() < 1e-12, "({u1}, {u2}): {y} vs {}", exact(u1, u2));
        }
    }

    #[test]
    fn table_shape_errors_name_the_row() {
        let err = |params: &str| {
            let Err(e) = build_block(&TYPE, params) else { panic!("accepted {params}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue);
            e.message.clone()
        };
        let bp = "row_breakpoints = [0, 1, 3]\ncolumn_breakpoints = [0, 2]\n";
        let m = err(&format!("{bp}table = [[1, 2], [3, 4, 5], [6, 7]]"));
        assert!(m.contains("row 1 of `table` has 3 values, row 0 has 2"), "{m}");
        let m = err(&format!("{bp}table = [[1, 2], [3, 4]]"));
        assert!(m.contains("table is 2 x 2, but row_breakpoints has 3 breakpoints and column_breakpoints 2"), "{m}");
        let m = err(&format!("{bp}table = [[1, 2, 3], [3, 4, 5], [6, 7, 8]]"));
        assert!(m.contains("table is 3 x 3, but row_breakpoints has 3 breakpoints and column_breakpoints 2"), "{m}");
        let m = err(&format!("{bp}table = [[1, 2], 3, [6, 7]]"));
        assert!(
            m.contains("`table` of block `test` must be an array of rows such as [[1, 2], [3, 4]]; row 1 is"),
            "{m}"
        );
        let m = err(&format!("{bp}table = 5"));
        assert!(m.contains("`table` of block `test` must be an array of rows"), "{m}");
        let m = err("row_breakpoints = [0, 1]\ncolumn_breakpoints = [2, 1]\ntable = [[1, 2], [3, 4]]");
        assert!(m.contains("column_breakpoints[1] = 1 is not greater than column_breakpoints[0] = 2"), "{m}");
        let m = err("row_breakpoints = [0, 1]\ncolumn_breakpoints = [0, \"inf\"]\ntable = [[1, 2], [3, 4]]");
        assert!(
            m.contains("every element of parameter `column_breakpoints` of block `test` must be finite, not inf"),
            "{m}"
        );
        let m = err(&format!("{bp}table = [[1, 2], [3, \"inf\"], [6, 7]]"));
        assert!(m.contains("every element of parameter `table` of block `test` must be finite, not inf"), "{m}");
        let m = err(&format!("{bp}table = [[1, 2], [3, true], [6, 7]]"));
        assert!(!m.is_empty());
    }

    #[test]
    fn quantities_in_the_table() {
        let map = "row_breakpoints = [0, 1]\ncolumn_breakpoints = [0, 1]\n";
        let b = build(&format!("{map}table = [[\"100 N*m\", 200], [\"0.3 kN*m\", \"400 N*m\"]]"));
        assert_eq!(b.ports(&SPEC).outputs[OUT.index()].dim, Some(Dim::TORQUE));
        assert!((out(b.as_ref(), 1.0, 0.0) - 300.0).abs() < 1e-9);
        assert!((out(b.as_ref(), 0.5, 0.5) - 250.0).abs() < 1e-9);
        let Err(e) = build_block(&TYPE, &format!("{map}table = [[\"100 N*m\", 200], [\"3 kg\", 4]]")) else {
            panic!("accepted mixed dimensions")
        };
        assert_eq!(e.kind, ModelErrorKind::Dimension);
        let Ok(b) = build_block(&TYPE, &format!("{map}table = [[1, 2], [3, 4]]")) else { panic!("build failed") };
        assert_eq!(b.ports(&SPEC).outputs[OUT.index()].dim, Some(Dim::DIMENSIONLESS), "plain numbers: pure numbers");
    }

    #[test]
    fn table_is_required() {
        let Err(e) = build_block(&TYPE, "row_breakpoints = [0, 1]\ncolumn_breakpoints = [0, 1]") else {
            panic!("built without a table")
        };
        assert_eq!(e.kind, ModelErrorKind::MissingParameter);
    }
}
