//! `abs`: absolute value, with the sign held as a mode.

use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing, ZeroCrossingDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, Direction, EventCause, EventCtx, ModelError, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "abs",
    category: "math",
    summary: "Absolute value",
    description: "y = |u|, computed as y = u in mode positive and y = -u in mode negative.\n\
        Modes: positive / negative, held while the solver integrates. Zero crossing z = u \
        (both directions) marks the switch: rising -> positive, falling -> negative. ModeCheck \
        sets the mode from the sign of u (u = 0 keeps the current mode).",
    params: &[],
    inputs: &[PortDecl::input("in", "u").feedthrough()],
    outputs: &[PortDecl::output("out", "y = |u| (from the mode), in u's unit")],
    zero_crossings: &[ZeroCrossingDecl { name: "input", direction: Direction::Both, doc: "the input changes sign" }],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN: Input = Input::named(&SPEC, "in");
const OUT: Output = Output::named(&SPEC, "out");
const ZC_INPUT: ZeroCrossing = ZeroCrossing::named(&SPEC, "input");

#[derive(Clone)]
struct Abs {
    negative: bool,
}

fn build(_ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    Ok(Box::new(Abs { negative: false }))
}

impl Block for Abs {
    /// The output is in the unit of the input.
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = crate::units::first_known(inputs);
    }
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = if self.negative { -ctx.u[IN] } else { ctx.u[IN] };
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        z[ZC_INPUT] = ctx.u[IN];
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let u = ev.u[IN];
        let negative = match ev.cause {
            EventCause::ZeroCrossing { direction, .. } if u == 0.0 => direction == Direction::Falling,
            _ if u == 0.0 => self.negative,
            _ => u < 0.0,
        };
        if negative != self.negative {
            self.negative = negative;
            ev.changed(if negative { "input negative" } else { "input positive" });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;

    fn built() -> Box<dyn Block> {
        build_block(&TYPE, "").unwrap_or_else(|e| panic!("{e}"))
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
    fn output_follows_mode() {
        let mut b = built();
        assert!(b.has_modes());
        assert!(!event(b.as_mut(), 2.0, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), 2.0), 2.0);
        // Slightly past zero inside a step the mode still holds: y = u, no kink.
        assert_eq!(out(b.as_ref(), -1e-3), -1e-3);
        assert!(event(b.as_mut(), -1e-3, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), -1e-3), 1e-3);
        assert_eq!(out(b.as_ref(), -5.0), 5.0);
        assert!(!event(b.as_mut(), -5.0, EventCause::ModeCheck));
        assert!(event(b.as_mut(), 3.0, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), 3.0), 3.0);
    }

    #[test]
    fn zero_crossing_is_the_input() {
        let b = built();
        assert_eq!(SPEC.zero_crossings.len(), 1);
        assert_eq!(SPEC.zero_crossings[ZC_INPUT.index()].direction, Direction::Both);
        assert!(b.ports(&SPEC).inputs[IN.index()].feedthrough);
        let mut z = [0.0];
        for u in [-2.0, 0.5] {
            b.zero_crossings(&Ctx { t: 0.0, x: &[], u: &[u] }, &mut z);
            assert_eq!(z[ZC_INPUT], u);
        }
    }

    #[test]
    fn crossing_exactly_at_zero_uses_direction() {
        let mut b = built();
        let falling = EventCause::ZeroCrossing { index: ZC_INPUT, direction: Direction::Falling };
        assert!(event(b.as_mut(), 0.0, falling));
        assert!(!event(b.as_mut(), 0.0, EventCause::ModeCheck), "u = 0 keeps the mode");
        assert_eq!(out(b.as_ref(), -0.25), 0.25);
        let rising = EventCause::ZeroCrossing { index: ZC_INPUT, direction: Direction::Rising };
        assert!(event(b.as_mut(), 0.0, rising));
        assert_eq!(out(b.as_ref(), 0.25), 0.25);
    }
}
