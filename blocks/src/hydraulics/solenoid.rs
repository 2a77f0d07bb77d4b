//! `solenoid`: the magnetic force of a proportional (variable-force) solenoid, mapped
//! over coil current and armature position.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec, Partials,
};

use crate::lookup::lookup_2d::{self, Map};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "solenoid",
    category: "hydraulics",
    summary: "Solenoid force from a map over coil current and armature position",
    description: "F_MMF = T(i, x): the magneto-motive force of seed 002 section 3.4 (eq. 3.20), \
        measured by holding position and current and tabulated, as the seed does (\"a lookup \
        table using position and current defines the output magneto motive force\").\n\
        The table is interpolated by `lookup_2d` (bilinear; current along the rows, position \
        along the columns; extrapolation clamp or linear), so its rules and messages apply: \
        breakpoints strictly increasing, one table row per current breakpoint, one value \
        per position breakpoint, forces in N or as quantities (\"12 N\"). The force is \
        continuous in i and x; static, no states or events. Coil electrical dynamics \
        (L di/dt) are not included: drive the current input from a current-controlled \
        driver model or a lag.",
    params: &[
        ParamSpec::required(
            "current_breakpoints",
            ParamKind::List(Some(Dim::CURRENT)),
            "coil currents of the table rows, strictly increasing, at least two",
        ),
        ParamSpec::required(
            "position_breakpoints",
            ParamKind::List(Some(Dim::LENGTH)),
            "armature positions of the table columns, strictly increasing, at least two",
        ),
        ParamSpec::required(
            "force_table",
            ParamKind::Table(Some(Dim::FORCE)),
            "one row per current breakpoint, each with one force per position breakpoint",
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
        PortDecl::input("current", "coil current i").dim(Dim::CURRENT).feedthrough(),
        PortDecl::input("x", "armature (spool) position").dim(Dim::LENGTH).feedthrough(),
    ],
    outputs: &[PortDecl::output("force", "magnetic force F_MMF").dim(Dim::FORCE)],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const CURRENT: Input = Input::named(&SPEC, "current");
const X: Input = Input::named(&SPEC, "x");
const FORCE: Output = Output::named(&SPEC, "force");

#[derive(Clone)]
struct Solenoid {
    /// The `lookup_2d` block that interpolates the map (current -> in1, position -> in2).
    map: lookup_2d::Lookup2d,
    currents: Vec<f64>,
    positions: Vec<f64>,
    extrapolate: bool,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let map = Map::read(ctx, ["current_breakpoints", "position_breakpoints", "force_table"])?;
    let extrapolate = ctx.text("extrapolation")? == "linear";
    let (currents, positions) = (map.rows.clone(), map.cols.clone());
    Ok(Box::new(Solenoid { map: lookup_2d::Lookup2d::new(map, extrapolate), currents, positions, extrapolate }))
}

impl Solenoid {
    fn force(&self, current: f64, x: f64) -> f64 {
        // The map's only output, from its two inputs in the order `lookup_2d` declares them.
        let mut y = [0.0];
        self.map.outputs(&Ctx { t: 0.0, x: &[], u: &[current, x] }, &mut y);
        let [force] = y;
        force
    }

    /// The cell [lo, hi] of `bp` holding `u` (the edge cell beyond the ends), or `None` where
    /// a clamped table is flat in `u`.
    fn cell(&self, bp: &[f64], u: f64) -> Option<(f64, f64)> {
        let last = bp.len() - 1;
        if !self.extrapolate && (u < bp[0] || u > bp[last]) {
            return None;
        }
        let i = bp.partition_point(|&b| b <= u).saturating_sub(1).min(last - 1);
        Some((bp[i], bp[i + 1]))
    }
}

impl Block for Solenoid {
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[FORCE] = self.force(ctx.u[CURRENT], ctx.u[X]);
    }

    /// Bilinear interpolation is linear in each input within a cell, so the difference
    /// across the cell's edges is the exact partial derivative.
    fn partials(&self, ctx: &Ctx, p: &mut Partials) -> bool {
        let (current, x) = (ctx.u[CURRENT], ctx.u[X]);
        let row = FORCE.index() * p.n_inputs;
        if let Some((lo, hi)) = self.cell(&self.currents, current) {
            p.dy_du[row + CURRENT.index()] = (self.force(hi, x) - self.force(lo, x)) / (hi - lo);
        }
        if let Some((lo, hi)) = self.cell(&self.positions, x) {
            p.dy_du[row + X.index()] = (self.force(current, hi) - self.force(current, lo)) / (hi - lo);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ModelErrorKind;

    /// Force rises with current and falls slightly with stroke, as a VFS characteristic.
    const MAP: &str = "current_breakpoints = [\"0 A\", \"0.5 A\", \"1 A\"]\n\
                       position_breakpoints = [\"0 mm\", \"1 mm\"]\n\
                       force_table = [[0, 0], [\"6 N\", \"5.8 N\"], [12, 11.4]]";

    fn build(params: &str) -> Box<dyn Block> {
        build_block(&TYPE, params).unwrap_or_else(|e| panic!("build failed: {}", e.message))
    }

    fn force(b: &dyn Block, i: f64, x: f64) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[i, x] }, &mut y);
        y[FORCE]
    }

    #[test]
    fn interpolates_the_map() {
        let b = build(MAP);
        assert_eq!(b.ports(&SPEC).outputs[FORCE.index()].dim, Some(Dim::FORCE));
        assert!((force(b.as_ref(), 0.5, 0.0) - 6.0).abs() < 1e-12);
        // Bilinear at (0.75 A, 0.5 mm): mean of 6, 5.8, 12, 11.4.
        assert!((force(b.as_ref(), 0.75, 0.5e-3) - 8.8).abs() < 1e-12);
        assert!((force(b.as_ref(), 2.0, 2e-3) - 11.4).abs() < 1e-12, "clamped");
    }

    #[test]
    fn partials_are_the_cell_slopes() {
        let b = build(MAP);
        let mut p = Partials::new(0, 2, 1);
        assert!(b.partials(&Ctx { t: 0.0, x: &[], u: &[0.75, 0.5e-3] }, &mut p));
        // dF/di = ((12 + 11.4)/2 - (6 + 5.8)/2) / 0.5; dF/dx = ((5.8 + 11.4)/2 - (6 + 12)/2) / 1e-3.
        assert!((p.dy_du[0] - 11.6).abs() < 1e-9, "{}", p.dy_du[0]);
        assert!((p.dy_du[1] + 400.0).abs() < 1e-6, "{}", p.dy_du[1]);
        p.clear();
        b.partials(&Ctx { t: 0.0, x: &[], u: &[1.5, 0.5e-3] }, &mut p);
        assert_eq!(p.dy_du[0], 0.0, "flat beyond the clamped end");
    }

    #[test]
    fn errors_speak_of_the_solenoid_parameters() {
        let err = |body: &str| {
            let Err(e) = build_block(&TYPE, body) else { panic!("accepted {body}") };
            e
        };
        let e = err("current_breakpoints = [1, 0]\nposition_breakpoints = [0, 1]\nforce_table = [[1, 2], [3, 4]]");
        assert_eq!(e.kind, ModelErrorKind::BadValue);
        assert!(e.message.contains("current_breakpoints[1] = 0 is not greater"), "{}", e.message);
        let e = err("current_breakpoints = [0, 1]\nposition_breakpoints = [0, 1]\nforce_table = [[1, 2], [3]]");
        assert!(e.message.contains("row 1 of `force_table` has 1 values, row 0 has 2"), "{}", e.message);
        let e =
            err("current_breakpoints = [0, 1]\nposition_breakpoints = [0, 1]\nforce_table = [[\"1 bar\", 2], [3, 4]]");
        assert_eq!(e.kind, ModelErrorKind::Dimension);
        let e =
            err("current_breakpoints = [\"0 V\", 1]\nposition_breakpoints = [0, 1]\nforce_table = [[1, 2], [3, 4]]");
        assert_eq!(e.kind, ModelErrorKind::Dimension);
        let e = err("current_breakpoints = [0, 1]\nposition_breakpoints = [0, 1]");
        assert_eq!(e.kind, ModelErrorKind::MissingParameter);
    }
}
