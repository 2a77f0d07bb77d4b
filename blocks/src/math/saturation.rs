//! `saturation`: limit a signal to [lower, upper], with the active limit held as a mode.

use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing, ZeroCrossingDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, Direction, EventCause, EventCtx, ModelError, ParamKind, ParamSpec,
    SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "saturation",
    category: "math",
    summary: "Limit a signal to a range",
    description: "y = lower if u < lower, y = u if lower <= u <= upper, y = upper if u > upper.\n\
        Modes: lower / linear / upper, held while the solver integrates (in linear, y = u even if \
        u is slightly past a limit within a step). Zero crossings: z1 = u - upper, z2 = u - lower \
        (both directions): z1 rising -> upper, z1 falling -> linear, z2 falling -> lower, z2 \
        rising -> linear. ModeCheck keeps the mode if u is consistent with it and otherwise \
        selects it from u. Infinite limits never cross.",
    params: &[
        ParamSpec::optional("upper", ParamKind::Scalar(None), "inf", "upper limit (unit of the input, SI); >= lower"),
        ParamSpec::optional("lower", ParamKind::Scalar(None), "-inf", "lower limit (unit of the input, SI)"),
    ],
    inputs: &[PortDecl::input("in", "u").feedthrough()],
    outputs: &[PortDecl::output("out", "y = u limited to [lower, upper] (from the mode), in u's unit")],
    zero_crossings: &[
        ZeroCrossingDecl { name: "upper_limit", direction: Direction::Both, doc: "z1 = u - upper" },
        ZeroCrossingDecl { name: "lower_limit", direction: Direction::Both, doc: "z2 = u - lower" },
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN: Input = Input::named(&SPEC, "in");
const OUT: Output = Output::named(&SPEC, "out");
const ZC_UPPER: ZeroCrossing = ZeroCrossing::named(&SPEC, "upper_limit");
const ZC_LOWER: ZeroCrossing = ZeroCrossing::named(&SPEC, "lower_limit");

/// Where the input is relative to a range [lo, hi]: the mode of `saturation` and `dead_zone`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Region {
    Below,
    Inside,
    Above,
}

/// The block's zero crossings of u - hi and u - lo, each watched both ways.
#[derive(Debug, Clone, Copy)]
pub(super) struct Edges {
    pub(super) hi: ZeroCrossing,
    pub(super) lo: ZeroCrossing,
}

/// The region after an event: the one a zero crossing (`edges.hi`: u - hi, `edges.lo`:
/// u - lo) points into, or the current one, kept if `u` is consistent with it and otherwise
/// chosen from u. Preferring the current/crossed region makes a crossing that lands exactly
/// on a limit switch, and keeps a mode at a limit from flipping back and forth.
pub(super) fn next_region(current: Region, u: f64, lo: f64, hi: f64, cause: EventCause, edges: Edges) -> Region {
    let preferred = match cause {
        EventCause::ZeroCrossing { index, direction } if index == edges.hi => match direction {
            Direction::Rising => Region::Above,
            _ => Region::Inside,
        },
        EventCause::ZeroCrossing { index, direction } if index == edges.lo => match direction {
            Direction::Falling => Region::Below,
            _ => Region::Inside,
        },
        _ => current,
    };
    let consistent = match preferred {
        Region::Below => u <= lo,
        Region::Inside => lo <= u && u <= hi,
        Region::Above => u >= hi,
    };
    if consistent {
        preferred
    } else if u > hi {
        Region::Above
    } else if u < lo {
        Region::Below
    } else {
        Region::Inside
    }
}

#[derive(Clone)]
struct Saturation {
    upper: f64,
    lower: f64,
    mode: Region,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let (upper, lower) = (ctx.scalar("upper")?, ctx.scalar("lower")?);
    if lower > upper {
        return Err(ctx.error("lower", format!("lower limit {lower} is above the upper limit {upper}")));
    }
    Ok(Box::new(Saturation { upper, lower, mode: Region::Inside }))
}

impl Block for Saturation {
    /// The output is in the unit of the input.
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = crate::units::first_known(inputs);
    }
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = match self.mode {
            Region::Below => self.lower,
            Region::Inside => ctx.u[IN],
            Region::Above => self.upper,
        };
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        z[ZC_UPPER] = ctx.u[IN] - self.upper;
        z[ZC_LOWER] = ctx.u[IN] - self.lower;
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let edges = Edges { hi: ZC_UPPER, lo: ZC_LOWER };
        let mode = next_region(self.mode, ev.u[IN], self.lower, self.upper, ev.cause, edges);
        if mode != self.mode {
            self.mode = mode;
            ev.changed(match mode {
                Region::Below => "saturated at lower",
                Region::Inside => "linear",
                Region::Above => "saturated at upper",
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;

    fn built(body: &str) -> Box<dyn Block> {
        build_block(&TYPE, body).unwrap_or_else(|e| panic!("{e}"))
    }

    fn out(b: &dyn Block, u: f64) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[u] }, &mut y);
        y[0]
    }

    fn event(b: &mut dyn Block, u: f64, cause: EventCause) -> bool {
        let mut msgs = Vec::new();
        let mut x = [];
        let u = [u];
        let mut ev = EventCtx::new(0.0, cause, &mut x, &u, &mut msgs);
        b.on_event(&mut ev);
        ev.has_changed()
    }

    #[test]
    fn modes_switch_on_mode_check() {
        let mut b = built("upper = 2\nlower = -1");
        assert!(!event(b.as_mut(), 0.5, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), 0.5), 0.5);
        assert_eq!(out(b.as_ref(), 2.1), 2.1, "linear mode holds within a step");
        assert!(event(b.as_mut(), 2.1, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), 3.0), 2.0);
        assert!(!event(b.as_mut(), 3.0, EventCause::ModeCheck));
        assert!(event(b.as_mut(), -4.0, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), -4.0), -1.0);
        assert!(event(b.as_mut(), 0.0, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), 0.25), 0.25);
    }

    #[test]
    fn starts_saturated() {
        let mut b = built("upper = 1\nlower = 0");
        assert!(event(b.as_mut(), 5.0, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), 5.0), 1.0);
    }

    #[test]
    fn zero_crossing_functions() {
        let b = built("upper = 2\nlower = -1");
        assert_eq!(SPEC.zero_crossings.len(), 2);
        assert!(SPEC.zero_crossings.iter().all(|z| z.direction == Direction::Both));
        assert!(b.ports(&SPEC).inputs[IN.index()].feedthrough);
        let mut z = [f64::NAN; 2];
        let mut signs = |u: f64| {
            b.zero_crossings(&Ctx { t: 0.0, x: &[], u: &[u] }, &mut z);
            (z[ZC_UPPER].signum(), z[ZC_LOWER].signum())
        };
        assert_eq!(signs(-2.0), (-1.0, -1.0));
        assert_eq!(signs(0.0), (-1.0, 1.0));
        assert_eq!(signs(3.0), (1.0, 1.0));
        b.zero_crossings(&Ctx { t: 0.0, x: &[], u: &[0.5] }, &mut z);
        assert_eq!(z, [0.5 - 2.0, 0.5 + 1.0]);
    }

    #[test]
    fn crossing_exactly_at_limit_switches() {
        let mut b = built("upper = 2\nlower = -1");
        let up = EventCause::ZeroCrossing { index: ZC_UPPER, direction: Direction::Rising };
        assert!(event(b.as_mut(), 2.0, up));
        assert!(!event(b.as_mut(), 2.0, EventCause::ModeCheck), "at the limit the upper mode is consistent");
        assert_eq!(out(b.as_ref(), 2.0001), 2.0);
        let back = EventCause::ZeroCrossing { index: ZC_UPPER, direction: Direction::Falling };
        assert!(event(b.as_mut(), 2.0, back));
        assert_eq!(out(b.as_ref(), 1.9), 1.9);
        let down = EventCause::ZeroCrossing { index: ZC_LOWER, direction: Direction::Falling };
        assert!(event(b.as_mut(), -1.0, down));
        assert_eq!(out(b.as_ref(), -1.1), -1.0);
    }

    #[test]
    fn defaults_are_unbounded() {
        let mut b = built("");
        assert!(!event(b.as_mut(), 1e300, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), -1e300), -1e300);
        let mut z = [0.0; 2];
        b.zero_crossings(&Ctx { t: 0.0, x: &[], u: &[1.0] }, &mut z);
        assert!(z[ZC_UPPER] < 0.0 && z[ZC_LOWER] > 0.0);
    }

    #[test]
    fn rejects_inverted_limits() {
        let Err(err) = build_block(&TYPE, "upper = 1\nlower = 2") else { panic!("accepted lower > upper") };
        assert_eq!(err.kind, blocksim_engine::ModelErrorKind::BadValue);
        assert!(err.message.contains("lower"), "{}", err.message);
    }

    #[test]
    fn limits_with_units() {
        let mut b = built("upper = \"5 mm\"\nlower = \"-5 mm\"");
        assert!(event(b.as_mut(), 0.01, EventCause::ModeCheck));
        assert!((out(b.as_ref(), 0.01) - 0.005).abs() < 1e-15);
    }
}
