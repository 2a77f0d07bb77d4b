//! `shift_schedule`: the gear command from up- and down-shift lines over vehicle speed
//! and throttle, with hysteresis.

use blocksim_engine::build::Matrix;
use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing, ZeroCrossingDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCause, EventCtx, ModelError, ParamKind,
    ParamSpec,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "shift_schedule",
    category: "control",
    summary: "Gear command from up- and down-shift lines over vehicle speed and throttle",
    description: "\
Shift lines are speeds as functions of throttle, linear between the throttle breakpoints
theta_j and held beyond them. upshift[g-1] is the line of the shift g -> g+1, downshift[g-1]
that of g+1 -> g (one row per gear pair, one speed per throttle breakpoint; n gears need n - 1
rows). With h = hysteresis, in gear g the block shifts
  up   to g + 1 when v >= up_g(theta) + h/2        (g < n)
  down to g - 1 when v <= down_(g-1)(theta) - h/2  (g > 1)
Without a downshift table, down = up, so the band of width h around each upshift line is the
hysteresis. Every line must satisfy down - h/2 < up + h/2 at each breakpoint (strict), so a
shift can never be undone at the same speed.
The gear is a mode, the block's output: gear changes are events, zero crossings of
v - (upshift line) (rising) and v - (downshift line) (falling) of the current gear, located in
time (the lines move with the throttle too). Event iteration (ModeCheck) brings the gear in
line with the inputs (at the start, after a throttle jump: kickdown over several gears at
once). Each change is logged \"gear a -> b\". The inputs are not direct feedthrough: the gear
changes only at events, so a driveline loop through the schedule is no algebraic loop.
Example (4 speeds, seed 000's AMT):
  throttle_points = [0.0, 1.0]
  upshift = [[\"15 km/h\", \"30 km/h\"], [\"30 km/h\", \"55 km/h\"], [\"45 km/h\", \"80 km/h\"]]
  downshift = [[\"10 km/h\", \"20 km/h\"], [\"20 km/h\", \"40 km/h\"], [\"35 km/h\", \"65 km/h\"]]",
    params: &[
        ParamSpec::required(
            "throttle_points",
            ParamKind::List(Some(Dim::DIMENSIONLESS)),
            "throttle breakpoints theta_j (0..1), strictly increasing, at least one",
        )
        .bounded(Bound::Finite),
        ParamSpec::required(
            "upshift",
            ParamKind::Table(Some(Dim::SPEED)),
            "n-1 rows (gear g -> g+1), each the shift speeds at the throttle breakpoints",
        )
        .bounded(Bound::Finite),
        ParamSpec::omittable(
            "downshift",
            ParamKind::Table(Some(Dim::SPEED)),
            "n-1 rows (gear g+1 -> g), like upshift; left out: the upshift lines",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional(
            "hysteresis",
            ParamKind::Scalar(Some(Dim::SPEED)),
            "0 m/s",
            "speed band between the up and down lines (m/s); > 0 without a downshift table",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional("initial_gear", ParamKind::Integer, "1", "gear before the first event, at most n")
            .bounded(Bound::AtLeast(1.0)),
    ],
    inputs: &[
        PortDecl::input("speed", "vehicle speed v").dim(Dim::SPEED),
        PortDecl::input("throttle", "throttle theta (0..1)").dim(Dim::DIMENSIONLESS),
    ],
    outputs: &[PortDecl::output("gear", "gear command 1..n").dim(Dim::DIMENSIONLESS)],
    zero_crossings: &[
        ZeroCrossingDecl {
            name: "upshift",
            direction: Direction::Rising,
            doc: "v - (upshift line out of the current gear): the speed reaches it (held at -1 in top gear)",
        },
        ZeroCrossingDecl {
            name: "downshift",
            direction: Direction::Falling,
            doc: "v - (downshift line out of the current gear): the speed falls to it (held at 1 in first gear)",
        },
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const SPEED: Input = Input::named(&SPEC, "speed");
const THROTTLE: Input = Input::named(&SPEC, "throttle");
const GEAR: Output = Output::named(&SPEC, "gear");
const ZC_UP: ZeroCrossing = ZeroCrossing::named(&SPEC, "upshift");
const ZC_DOWN: ZeroCrossing = ZeroCrossing::named(&SPEC, "downshift");

#[derive(Clone)]
struct ShiftSchedule {
    throttle_points: Vec<f64>,
    /// Row-major, one row per gear pair: the upshift speeds with h/2 added.
    up: Vec<f64>,
    /// Row-major: the downshift speeds with h/2 subtracted.
    down: Vec<f64>,
    gears: usize,
    gear: usize,
}

/// An error unless each line of shift table `name` has one speed per throttle breakpoint.
fn check_breakpoints(ctx: &BuildCtx, name: &str, table: &Matrix, breakpoints: usize) -> Result<(), ModelError> {
    if table.cols == breakpoints {
        return Ok(());
    }
    Err(ctx.error(
        name,
        format!("the lines of {name} have {} speeds, but there are {breakpoints} throttle breakpoints", table.cols),
    ))
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let throttle_points = ctx.list("throttle_points")?.to_vec();
    if throttle_points.is_empty() {
        return Err(ctx.error("throttle_points", "at least one throttle breakpoint is needed"));
    }
    if let Some(i) = (1..throttle_points.len()).find(|&i| throttle_points[i] <= throttle_points[i - 1]) {
        return Err(ctx.error("throttle_points", format!("throttle_points must be strictly increasing (at {i})")));
    }
    let columns = throttle_points.len();
    // The engine has read the tables (at least one line, lines of equal length, finite
    // speeds); their sizes against the breakpoints and each other are the block's to check.
    let up = ctx.table("upshift")?;
    check_breakpoints(ctx, "upshift", up, columns)?;
    let hysteresis = ctx.scalar("hysteresis")?;
    let down = match ctx.optional_table("downshift")? {
        Some(down) => {
            check_breakpoints(ctx, "downshift", down, columns)?;
            if down.rows != up.rows {
                return Err(ctx.error(
                    "downshift",
                    format!("downshift has {} lines, upshift has {}: one per gear pair each", down.rows, up.rows),
                ));
            }
            down
        }
        None if hysteresis > 0.0 => up,
        None => {
            return Err(ctx
                .error("hysteresis", "without a downshift table the hysteresis must be > 0")
                .with_help("set hysteresis = \"2 km/h\" or give downshift lines below the upshift lines"));
        }
    };
    let half = hysteresis / 2.0;
    for g in 0..up.rows {
        if let Some(j) = (0..columns).find(|&j| down.at(g, j) - half >= up.at(g, j) + half) {
            return Err(ctx.error(
                "downshift",
                format!(
                    "the downshift line {} -> {} is not below the upshift line {} -> {} at throttle {}: {} m/s vs {} m/s",
                    g + 2,
                    g + 1,
                    g + 1,
                    g + 2,
                    throttle_points[j],
                    down.at(g, j) - half,
                    up.at(g, j) + half
                ),
            ));
        }
    }
    let gears = up.rows + 1;
    let initial = ctx.integer("initial_gear")?;
    // >= 1 is the bound; the top gear depends on the tables.
    if initial > gears as i64 {
        return Err(ctx.error("initial_gear", format!("the initial gear must be 1..{gears}, found {initial}")));
    }
    Ok(Box::new(ShiftSchedule {
        throttle_points,
        up: up.values.iter().map(|s| s + half).collect(),
        down: down.values.iter().map(|s| s - half).collect(),
        gears,
        gear: initial as usize,
    }))
}

impl ShiftSchedule {
    /// Row `pair` of `table` at throttle `theta`: linear between breakpoints, held beyond.
    fn line(&self, table: &[f64], pair: usize, theta: f64) -> f64 {
        let bp = &self.throttle_points;
        let row = &table[pair * bp.len()..(pair + 1) * bp.len()];
        if bp.len() == 1 || theta <= bp[0] {
            return row[0];
        }
        let i = bp.partition_point(|&b| b <= theta);
        if i >= bp.len() {
            return row[bp.len() - 1];
        }
        let f = (theta - bp[i - 1]) / (bp[i] - bp[i - 1]);
        row[i - 1] + f * (row[i] - row[i - 1])
    }

    /// Upshift speed out of the current gear, if there is a higher one.
    fn up_speed(&self, theta: f64) -> Option<f64> {
        (self.gear < self.gears).then(|| self.line(&self.up, self.gear - 1, theta))
    }

    /// Downshift speed out of the current gear, if there is a lower one.
    fn down_speed(&self, theta: f64) -> Option<f64> {
        (self.gear > 1).then(|| self.line(&self.down, self.gear - 2, theta))
    }
}

impl Block for ShiftSchedule {
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, _ctx: &Ctx, y: &mut [f64]) {
        y[GEAR] = self.gear as f64;
    }

    /// A function with no line in this gear is held at a constant that never triggers.
    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        let (v, theta) = (ctx.u[SPEED], ctx.u[THROTTLE]);
        z[ZC_UP] = self.up_speed(theta).map_or(-1.0, |s| v - s);
        z[ZC_DOWN] = self.down_speed(theta).map_or(1.0, |s| v - s);
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let (v, theta) = (ev.u[SPEED], ev.u[THROTTLE]);
        let before = self.gear;
        // The located crossing itself shifts, even if root location left v a hair short.
        match ev.cause {
            EventCause::ZeroCrossing { index: ZC_UP, .. } if self.gear < self.gears => self.gear += 1,
            EventCause::ZeroCrossing { index: ZC_DOWN, .. } if self.gear > 1 => self.gear -= 1,
            _ => {}
        }
        if self.gear == before {
            while self.up_speed(theta).is_some_and(|s| v >= s) {
                self.gear += 1;
            }
            while self.down_speed(theta).is_some_and(|s| v <= s) {
                self.gear -= 1;
            }
        }
        if self.gear != before {
            ev.changed(format!("gear {before} -> {} at v = {v} m/s, throttle {theta}", self.gear));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{build, build_error, event, outputs, settle, zero_crossings};
    use super::*;
    use blocksim_engine::library::build_block;

    const FOUR_SPEED: &str = "throttle_points = [0.0, 1.0]\n\
        upshift = [[4, 8], [8, 16], [12, 24]]\n\
        downshift = [[2, 6], [6, 12], [10, 20]]";

    #[test]
    fn lines_interpolate_over_throttle() {
        let mut b = build(&TYPE, FOUR_SPEED);
        assert!(b.ports(&SPEC).inputs.iter().all(|p| !p.feedthrough));
        assert_eq!(outputs(&SPEC, b.as_ref(), 0.0, &[], &[0.0, 0.5]), [1.0]);
        // Gear 1 at half throttle: up line 6 m/s; no down line.
        assert_eq!(zero_crossings(&SPEC, b.as_ref(), 0.0, &[], &[5.0, 0.5]), [-1.0, 1.0]);
        assert_eq!(zero_crossings(&SPEC, b.as_ref(), 0.0, &[], &[5.0, 2.0]), [-3.0, 1.0], "held beyond 1");
        let up = EventCause::ZeroCrossing { index: ZC_UP, direction: Direction::Rising };
        let msgs = event(b.as_mut(), 1.0, up, &mut [], &[6.0, 0.5]);
        assert_eq!(msgs.len(), 1);
        assert!(msgs[0].starts_with("gear 1 -> 2"), "{msgs:?}");
        // Gear 2 at half throttle: up 12, down 4.
        assert_eq!(zero_crossings(&SPEC, b.as_ref(), 1.0, &[], &[6.0, 0.5]), [-6.0, 2.0]);
        assert!(settle(b.as_mut(), 1.0, &mut [], &[6.0, 0.5]).is_empty(), "consistent after the shift");
    }

    #[test]
    fn hysteresis_holds_the_gear_between_the_lines() {
        let mut b = build(&TYPE, "throttle_points = [0.5]\nupshift = [[10]]\nhysteresis = 2");
        settle(b.as_mut(), 0.0, &mut [], &[0.0, 0.5]);
        assert!(settle(b.as_mut(), 1.0, &mut [], &[10.9, 0.5]).is_empty(), "below 10 + 1");
        assert_eq!(settle(b.as_mut(), 1.0, &mut [], &[11.0, 0.5]).len(), 1, "at 10 + 1: up");
        assert!(settle(b.as_mut(), 2.0, &mut [], &[9.1, 0.5]).is_empty(), "above 10 - 1: stays in 2");
        let z = zero_crossings(&SPEC, b.as_ref(), 2.0, &[], &[9.1, 0.5]);
        assert_eq!(z[0], -1.0, "top gear: no upshift line");
        assert!((z[1] - 0.1).abs() < 1e-12, "{z:?}");
        assert_eq!(settle(b.as_mut(), 2.0, &mut [], &[9.0, 0.5]).len(), 1, "at 10 - 1: down");
        assert_eq!(outputs(&SPEC, b.as_ref(), 2.0, &[], &[9.0, 0.5]), [1.0]);
    }

    #[test]
    fn kickdown_over_several_gears() {
        let mut b = build(&TYPE, &format!("{FOUR_SPEED}\ninitial_gear = 4"));
        assert!(settle(b.as_mut(), 0.0, &mut [], &[13.0, 0.0]).is_empty(), "4th at 13 m/s, closed throttle");
        // Full throttle: down lines 20, 12, 6: 13 <= 20 -> 3rd, 13 > 12 stays.
        let msgs = settle(b.as_mut(), 1.0, &mut [], &[13.0, 1.0]);
        assert!(msgs[0].starts_with("gear 4 -> 3"), "{msgs:?}");
        let mut b = build(&TYPE, &format!("{FOUR_SPEED}\ninitial_gear = 4"));
        let msgs = settle(b.as_mut(), 0.0, &mut [], &[1.0, 0.0]);
        assert!(msgs[0].starts_with("gear 4 -> 1"), "{msgs:?}");
    }

    #[test]
    fn rejects_inconsistent_tables() {
        assert!(build_error(&TYPE, "throttle_points = [0, 1]\nupshift = [[4, 8]]\ndownshift = [[5, 6]]")
            .contains("not below"));
        assert!(build_error(&TYPE, "throttle_points = [0, 1]\nupshift = [[4]]\nhysteresis = 1").contains("2 throttle"));
        assert!(build_error(&TYPE, "throttle_points = [0, 1]\nupshift = [[4, 8]]").contains("hysteresis"));
        assert!(
            build_error(&TYPE, "throttle_points = [1, 0]\nupshift = [[4, 8]]\nhysteresis = 1").contains("increasing")
        );
        assert!(build_error(&TYPE, "throttle_points = [0]\nupshift = [[4]]\nhysteresis = 1\ninitial_gear = 3")
            .contains("1..2"));
        assert!(build_error(&TYPE, "throttle_points = [0]\nupshift = [[\"4 s\"]]\nhysteresis = 1").contains("speed"));
        let Err(e) = build_block(&TYPE, "throttle_points = [0]\nupshift = []\nhysteresis = 1") else {
            panic!("accepted an empty upshift")
        };
        assert_eq!(
            e.to_string(),
            "<test>:2:11: parameter `upshift` of block `test` must be an array of rows such as [[1, 2], [3, 4]]; it has none"
        );
        assert!(build_error(&TYPE, "throttle_points = [0]\nupshift = [[4]]\ndownshift = [[3], [2]]\nhysteresis = 1")
            .contains("one per gear pair"));
    }

    #[test]
    fn bounds_refuse_values_where_written() {
        let e = build_error(&TYPE, "throttle_points = [0, \"inf\"]\nupshift = [[4, 8]]\nhysteresis = 1");
        assert!(
            e.contains("every element of parameter `throttle_points` of block `test` must be finite, not inf"),
            "{e}"
        );
        let e = build_error(&TYPE, "throttle_points = [0]\nupshift = [[4], [\"inf\"]]\nhysteresis = 1");
        assert!(e.contains("every element of parameter `upshift` of block `test` must be finite, not inf"), "{e}");
        let e = build_error(&TYPE, "throttle_points = [0]\nupshift = [[4]]\nhysteresis = -1");
        assert!(e.contains("parameter `hysteresis` of block `test` must be >= 0, not -1"), "{e}");
        let e = build_error(&TYPE, "throttle_points = [0]\nupshift = [[4]]\nhysteresis = 1\ninitial_gear = 0");
        assert!(e.contains("parameter `initial_gear` of block `test` must be >= 1, not 0"), "{e}");
    }
}
