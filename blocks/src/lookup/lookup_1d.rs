//! `lookup_1d`: a one-dimensional table y = f(u) interpolated between breakpoints.

use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Direction, EventCause, EventCtx, ModelError, ParamKind,
    ParamSpec, SignalUnit,
};

use super::{breakpoints, fraction, segment};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "lookup_1d",
    category: "lookup",
    summary: "One-dimensional lookup table",
    description: "Breakpoints u_0 < u_1 < ... < u_(n-1) with table values y_0 .. y_(n-1).\n\
        linear: y = y_i + (u - u_i) (y_(i+1) - y_i) / (u_(i+1) - u_i) on the segment holding u \
        (found by binary search); beyond the ends, extrapolation = clamp holds y_0 / y_(n-1) and \
        extrapolation = linear extends the first / last segment. The output is continuous in u, \
        with kinks at the breakpoints, so it needs no events.\n\
        nearest: y = y_i of the nearest breakpoint (midpoints go up); previous: y = y_i of the \
        last breakpoint <= u (y_0 below u_0). These jump, so they are modes: the cell i holding \
        u is fixed during a step and zero crossings u - (upper edge of the cell) (rising) and \
        u - (lower edge) (falling) mark where u leaves it (edges: the midpoints for nearest, \
        the breakpoints for previous); event iteration (ModeCheck) sets the cell from u (an edge belongs to the cell above it, except at the instant of a falling crossing that stopped exactly on it). Flat \
        interpolation holds the end values beyond the ends, so it requires extrapolation = clamp.",
    params: &[
        ParamSpec::required(
            "breakpoints",
            ParamKind::List(None),
            "input values u_i, strictly increasing, at least two (unit of the input)",
        )
        .bounded(Bound::Finite),
        ParamSpec::required(
            "table",
            ParamKind::List(None),
            "output values y_i, one per breakpoint (unit of the output)",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional(
            "interpolation",
            ParamKind::Text { choices: &["linear", "nearest", "previous"] },
            "linear",
            "between breakpoints: linear, nearest breakpoint's value, or previous breakpoint's value",
        ),
        ParamSpec::optional(
            "extrapolation",
            ParamKind::Text { choices: &["clamp", "linear"] },
            "clamp",
            "beyond the ends: hold the end value, or extend the end segment (linear interpolation only)",
        ),
    ],
    inputs: &[PortDecl::input("in", "u").feedthrough()],
    outputs: &[PortDecl::output("out", "y = f(u), in the unit the table is written in")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN: Input = Input::named(&SPEC, "in");
const OUT: Output = Output::named(&SPEC, "out");
/// Flat interpolation only (linear has no zero crossings, so the spec declares none):
/// u - (upper edge of the cell), then u - (lower edge).
const ZC_UPPER_EDGE: ZeroCrossing = ZeroCrossing::nth(0);
const ZC_LOWER_EDGE: ZeroCrossing = ZeroCrossing::nth(1);

#[derive(Clone)]
enum Method {
    Linear {
        extrapolate: bool,
    },
    /// Flat interpolation: `edges` are the n - 1 inner cell boundaries (cell i holds
    /// edges[i-1] <= u < edges[i]); `cell` is the mode.
    Flat {
        edges: Vec<f64>,
        cell: usize,
        /// Time of the last falling crossing of a lower edge (NaN: none). The loop may stop
        /// at it with u exactly on the edge, which belongs to the cell above; at that
        /// instant u counts as just below the edge, where it is heading.
        fell_at: f64,
    },
}

#[derive(Clone)]
struct Lookup1d {
    breakpoints: Vec<f64>,
    table: Vec<f64>,
    method: Method,
    /// The output's unit: that of the table's values as written.
    unit: SignalUnit,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let bp = breakpoints(ctx, "breakpoints")?;
    let table = ctx.list("table")?;
    if table.len() != bp.len() {
        return Err(ctx.error(
            "table",
            format!(
                "table has {} values but there are {} breakpoints; they must match one to one",
                table.len(),
                bp.len()
            ),
        ));
    }
    let extrapolate = ctx.text("extrapolation")? == "linear";
    let method = match ctx.text("interpolation")? {
        "linear" => Method::Linear { extrapolate },
        flat => {
            if extrapolate {
                return Err(ctx.error(
                    "extrapolation",
                    format!("linear extrapolation needs linear interpolation; \"{flat}\" holds the end values (use \"clamp\")"),
                ));
            }
            let edges =
                if flat == "nearest" { bp.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect() } else { bp[1..].to_vec() };
            Method::Flat { edges, cell: 0, fell_at: f64::NAN }
        }
    };
    Ok(Box::new(Lookup1d { breakpoints: bp.to_vec(), table: table.to_vec(), method, unit: ctx.unit_of("table")? }))
}

/// The cell of `u` among cells separated by `edges`.
fn cell_of(edges: &[f64], u: f64) -> usize {
    edges.partition_point(|&e| e <= u)
}

impl Block for Lookup1d {
    /// The output is in the unit its table's values are written in.
    fn infer_units(&self, _inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = Some(self.unit);
    }
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = match &self.method {
            Method::Linear { extrapolate } => {
                let (bp, u) = (&self.breakpoints, ctx.u[IN]);
                let i = segment(bp, u);
                let f = fraction(bp, i, u, *extrapolate);
                self.table[i] + f * (self.table[i + 1] - self.table[i])
            }
            Method::Flat { cell, .. } => self.table[*cell],
        };
    }

    fn num_zero_crossings(&self) -> usize {
        match self.method {
            Method::Linear { .. } => 0,
            Method::Flat { .. } => 2,
        }
    }

    fn zero_crossing_direction(&self, index: usize) -> Direction {
        if index == ZC_UPPER_EDGE.index() {
            Direction::Rising
        } else {
            Direction::Falling
        }
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        let name = if index == ZC_UPPER_EDGE.index() { "upper_edge" } else { "lower_edge" };
        Some(name.to_string())
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        if let Method::Flat { edges, cell, .. } = &self.method {
            let upper = edges.get(*cell).copied().unwrap_or(f64::INFINITY);
            let lower = if *cell == 0 { f64::NEG_INFINITY } else { edges[*cell - 1] };
            z[ZC_UPPER_EDGE] = ctx.u[IN] - upper;
            z[ZC_LOWER_EDGE] = ctx.u[IN] - lower;
        }
    }

    fn has_modes(&self) -> bool {
        matches!(self.method, Method::Flat { .. })
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        if let Method::Flat { edges, cell, fell_at } = &mut self.method {
            if let EventCause::ZeroCrossing { index: ZC_LOWER_EDGE, .. } = ev.cause {
                *fell_at = ev.t;
            }
            let u = ev.u[IN];
            let mut new = cell_of(edges, u);
            if new > 0 && u == edges[new - 1] && ev.t == *fell_at {
                new -= 1;
            }
            if new != *cell {
                *cell = new;
                ev.changed(format!("table value {} (breakpoint {new})", self.table[new]));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::{EventCause, ModelErrorKind};

    fn build(params: &str) -> Box<dyn Block> {
        match build_block(&TYPE, params) {
            Ok(b) => b,
            Err(e) => panic!("build failed: {}", e.message),
        }
    }

    fn out(b: &dyn Block, u: f64) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[u] }, &mut y);
        y[0]
    }

    fn mode_check(b: &mut dyn Block, u: f64) -> bool {
        let mut msgs = Vec::new();
        let u = [u];
        let mut ev = EventCtx::new(0.0, EventCause::ModeCheck, &mut [], &u, &mut msgs);
        b.on_event(&mut ev);
        ev.has_changed()
    }

    fn zcs(b: &dyn Block, u: f64) -> [f64; 2] {
        let mut z = [f64::NAN; 2];
        b.zero_crossings(&Ctx { t: 0.0, x: &[], u: &[u] }, &mut z);
        z
    }

    const TABLE: &str = "breakpoints = [0, 1, 3]\ntable = [10, 20, 0]";

    #[test]
    fn linear_at_between_and_beyond_breakpoints() {
        let b = build(TABLE);
        assert!(b.ports(&SPEC).inputs[IN.index()].feedthrough);
        assert!(!b.has_modes());
        assert_eq!(b.num_zero_crossings(), 0);
        assert_eq!(out(b.as_ref(), 0.0), 10.0);
        assert_eq!(out(b.as_ref(), 1.0), 20.0);
        assert_eq!(out(b.as_ref(), 3.0), 0.0);
        assert_eq!(out(b.as_ref(), 0.25), 12.5);
        assert_eq!(out(b.as_ref(), 2.5), 5.0);
        assert_eq!(out(b.as_ref(), -1.0), 10.0, "clamped below");
        assert_eq!(out(b.as_ref(), 9.0), 0.0, "clamped above");
        assert!(out(b.as_ref(), f64::NAN).is_nan());
    }

    #[test]
    fn linear_extrapolation() {
        let b = build(&format!("{TABLE}\nextrapolation = \"linear\""));
        assert_eq!(out(b.as_ref(), -1.0), 0.0, "first segment extended: slope 10");
        assert_eq!(out(b.as_ref(), 5.0), -20.0, "last segment extended: slope -10");
        assert_eq!(out(b.as_ref(), 2.0), 10.0);
    }

    #[test]
    fn previous_is_a_mode_with_located_edges() {
        let mut b = build(&format!("{TABLE}\ninterpolation = \"previous\""));
        assert!(b.has_modes());
        assert_eq!(b.num_zero_crossings(), 2);
        assert_eq!(b.zero_crossing_direction(ZC_UPPER_EDGE.index()), Direction::Rising);
        assert_eq!(b.zero_crossing_direction(ZC_LOWER_EDGE.index()), Direction::Falling);
        assert_eq!(b.zero_crossing_name(ZC_LOWER_EDGE.index()).as_deref(), Some("lower_edge"));
        assert!(!mode_check(b.as_mut(), 0.5));
        assert_eq!(out(b.as_ref(), 0.5), 10.0);
        assert_eq!(out(b.as_ref(), 1.2), 10.0, "mode is fixed during a step");
        assert_eq!(zcs(b.as_ref(), 0.5), [-0.5, f64::INFINITY]);
        assert!(mode_check(b.as_mut(), 1.0));
        assert_eq!(out(b.as_ref(), 1.0), 20.0);
        assert_eq!(zcs(b.as_ref(), 2.0), [-1.0, 1.0]);
        assert!(mode_check(b.as_mut(), 7.0));
        assert_eq!(out(b.as_ref(), 7.0), 0.0);
        assert_eq!(zcs(b.as_ref(), 7.0)[0], f64::NEG_INFINITY);
        assert!(mode_check(b.as_mut(), -4.0));
        assert_eq!(out(b.as_ref(), -4.0), 10.0);
    }

    #[test]
    fn falling_crossing_that_stops_exactly_on_an_edge() {
        let mut b = build(&format!("{TABLE}\ninterpolation = \"previous\""));
        assert!(mode_check(b.as_mut(), 2.0));
        assert_eq!(out(b.as_ref(), 2.0), 20.0);
        let mut msgs = Vec::new();
        let u = [1.0];
        let falling = EventCause::ZeroCrossing { index: ZC_LOWER_EDGE, direction: Direction::Falling };
        let mut ev = EventCtx::new(0.0, falling, &mut [], &u, &mut msgs);
        b.on_event(&mut ev);
        assert!(ev.has_changed(), "on its way below breakpoint 1");
        assert_eq!(out(b.as_ref(), 1.0), 10.0);
        assert!(!mode_check(b.as_mut(), 1.0), "event iteration at that instant agrees");
    }

    #[test]
    fn nearest_switches_at_midpoints() {
        let mut b = build(&format!("{TABLE}\ninterpolation = \"nearest\""));
        assert!(!mode_check(b.as_mut(), 0.49));
        assert_eq!(out(b.as_ref(), 0.49), 10.0);
        assert_eq!(zcs(b.as_ref(), 0.25), [-0.25, f64::INFINITY]);
        assert!(mode_check(b.as_mut(), 0.5), "midpoint goes up");
        assert_eq!(out(b.as_ref(), 0.5), 20.0);
        assert_eq!(zcs(b.as_ref(), 1.5), [-0.5, 1.0], "cell 1 spans [0.5, 2)");
        assert!(mode_check(b.as_mut(), 2.5));
        assert_eq!(out(b.as_ref(), 2.5), 0.0);
    }

    #[test]
    fn rejects_bad_tables() {
        let err = |params: &str| {
            let Err(e) = build_block(&TYPE, params) else { panic!("accepted {params}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue);
            e.message.clone()
        };
        let m = err("breakpoints = [0, 2, 1, 3]\ntable = [1, 2, 3, 4]");
        assert!(m.contains("breakpoints[2] = 1 is not greater than breakpoints[1] = 2"), "{m}");
        let m = err("breakpoints = [0, 1, 1]\ntable = [1, 2, 3]");
        assert!(m.contains("strictly increasing"), "{m}");
        let m = err("breakpoints = [0, 1]\ntable = [1, 2, 3]");
        assert!(m.contains("table has 3 values but there are 2 breakpoints"), "{m}");
        let m = err("breakpoints = [0]\ntable = [1]");
        assert!(m.contains("at least two"), "{m}");
        let m = err("breakpoints = [0, \"inf\"]\ntable = [1, 2]");
        assert!(m.contains("every element of parameter `breakpoints` of block `test` must be finite, not inf"), "{m}");
        let Err(e) = build_block(&TYPE, "breakpoints = [0, 1]\ntable = [1, \"-inf\"]") else { panic!("accepted -inf") };
        assert!(
            e.message.contains("every element of parameter `table` of block `test` must be finite, not -inf"),
            "{}",
            e.message
        );
        // Refused where it was written: line 2.
        assert!(e.location.as_deref().is_some_and(|l| l.contains(":2:")), "at {:?}", e.location);
        let m = err(&format!("{TABLE}\ninterpolation = \"previous\"\nextrapolation = \"linear\""));
        assert!(m.contains("linear extrapolation needs linear interpolation"), "{m}");
        let m = err(&format!("{TABLE}\ninterpolation = \"cubic\""));
        assert!(m.contains("cubic"), "{m}");
    }
}
