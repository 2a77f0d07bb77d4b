//! `max`: the largest of N inputs, with the selected input held as a mode.

use blocksim_engine::ports::{Input, Output, Port, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Direction, EventCause, EventCtx, ModelError, ModelErrorKind,
    ParamKind, ParamSpec, Ports, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "max",
    category: "math",
    summary: "Largest of several inputs",
    description: "y = max_i u_i, computed as y = u_s where s (the mode) is the selected input.\n\
        Modes: s = index of the selected input, held while the solver integrates. Zero \
        crossings z_i = u_i - u_s (i = 1..N, rising): input i overtakes the selected one. At \
        the crossing input i is selected; ModeCheck re-selects the largest input if another \
        input is strictly larger than u_s (ties keep the current selection, then the lowest \
        index).",
    params: &[ParamSpec::optional("inputs", ParamKind::Integer, "2", "number of inputs N, at most 1024")
        .bounded(Bound::AtLeast(2.0))],
    inputs: &[PortDecl::input("in1..inN", "u_i, all of one unit").feedthrough()],
    outputs: &[PortDecl::output("out", "y = max of u_i (the selected input), in their unit")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

/// The output of `max`, and of `min`, whose spec declares the same one.
pub(super) const OUT: Output = Output::named(&SPEC, "out");

/// Most inputs a `min`/`max` block may have (each adds a port and a zero crossing).
const MAX_INPUTS: i64 = 1024;

/// Runtime of `max` (largest = true) and `min` (largest = false).
#[derive(Clone)]
pub(super) struct Select {
    n: usize,
    largest: bool,
    selected: usize,
}

pub(super) fn build_select(ctx: &BuildCtx, largest: bool) -> Result<Box<dyn Block>, ModelError> {
    let n = ctx.integer("inputs")?;
    if n > MAX_INPUTS {
        return Err(ctx
            .error_at(ModelErrorKind::Limit, ctx.span_of("inputs"), format!("at most {MAX_INPUTS} inputs, not {n}"))
            .with_label(format!("in block `{}`", ctx.block_name)));
    }
    Ok(Box::new(Select { n: n as usize, largest, selected: 0 }))
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    build_select(ctx, true)
}

impl Select {
    /// Whether `a` is strictly preferred to `b`.
    fn beats(&self, a: f64, b: f64) -> bool {
        if self.largest {
            a > b
        } else {
            a < b
        }
    }
}

impl Block for Select {
    /// The output is in the unit of the input.
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = crate::units::first_known(inputs);
    }
    fn ports(&self, spec: &BlockSpec) -> Ports {
        Ports { inputs: Port::numbered(&spec.inputs[0], self.n), ..Ports::declared(spec) }
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = ctx.u[Input::nth(self.selected)];
    }

    /// One per input (z_i = u_i - u_s), that of the selected input included: their number
    /// depends on `inputs`, so the spec declares none.
    fn num_zero_crossings(&self) -> usize {
        self.n
    }

    fn zero_crossing_direction(&self, _index: usize) -> Direction {
        if self.largest {
            Direction::Rising
        } else {
            Direction::Falling
        }
    }

    /// Named after the input that crosses the selected one.
    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        Some(format!("in{}", index + 1))
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        let us = ctx.u[Input::nth(self.selected)];
        for (zi, ui) in z.iter_mut().zip(ctx.u) {
            *zi = ui - us;
        }
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let u = ev.u;
        let mut s = self.selected;
        if let EventCause::ZeroCrossing { index, .. } = ev.cause {
            let i = index.index();
            if i < self.n && !self.beats(u[Input::nth(s)], u[Input::nth(i)]) {
                s = i;
            }
        }
        for j in 0..self.n {
            if self.beats(u[Input::nth(j)], u[Input::nth(s)]) {
                s = j;
            }
        }
        if s != self.selected {
            self.selected = s;
            ev.changed(format!("selected in{}", s + 1));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ports::ZeroCrossing;

    fn built(body: &str) -> Box<dyn Block> {
        build_block(&TYPE, body).unwrap_or_else(|e| panic!("{e}"))
    }

    fn out(b: &dyn Block, u: &[f64]) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[], u }, &mut y);
        y[0]
    }

    fn event(b: &mut dyn Block, u: &[f64], cause: EventCause) -> bool {
        let mut msgs = Vec::new();
        let mut x = [];
        let mut ev = EventCtx::new(0.0, cause, &mut x, u, &mut msgs);
        b.on_event(&mut ev);
        ev.has_changed()
    }

    #[test]
    fn selects_largest_through_mode_check() {
        let mut b = built("inputs = 3");
        let ports = b.ports(&SPEC);
        assert_eq!(ports.inputs.len(), 3);
        assert_eq!(ports.inputs[2].name, "in3");
        assert!(ports.inputs.iter().all(|p| p.feedthrough));
        let u = [1.0, 5.0, 2.0];
        assert!(event(b.as_mut(), &u, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), &u), 5.0);
        assert!(!event(b.as_mut(), &u, EventCause::ModeCheck));
        // Within a step the selection holds even if in3 has just passed in2.
        assert_eq!(out(b.as_ref(), &[1.0, 5.0, 5.1]), 5.0);
        assert!(event(b.as_mut(), &[1.0, 5.0, 5.1], EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), &[1.0, 5.0, 5.1]), 5.1);
    }

    #[test]
    fn zero_crossings_against_selected() {
        let mut b = built("");
        let u = [3.0, 1.0];
        event(b.as_mut(), &u, EventCause::ModeCheck);
        assert_eq!(b.num_zero_crossings(), 2);
        assert_eq!(b.zero_crossing_direction(1), Direction::Rising);
        assert_eq!(b.zero_crossing_name(1).as_deref(), Some("in2"));
        let mut z = [f64::NAN; 2];
        b.zero_crossings(&Ctx { t: 0.0, x: &[], u: &u }, &mut z);
        assert_eq!(z, [0.0, -2.0]);
        // in2 rises through in1: z[1] goes from < 0 to > 0.
        b.zero_crossings(&Ctx { t: 0.0, x: &[], u: &[3.0, 3.5] }, &mut z);
        assert!(z[1] > 0.0);
    }

    #[test]
    fn crossing_at_a_tie_selects_the_crossing_input() {
        let mut b = built("");
        event(b.as_mut(), &[3.0, 1.0], EventCause::ModeCheck);
        let cause = EventCause::ZeroCrossing { index: ZeroCrossing::nth(1), direction: Direction::Rising };
        assert!(event(b.as_mut(), &[3.0, 3.0], cause));
        assert_eq!(out(b.as_ref(), &[3.0, 3.2]), 3.2);
        assert!(!event(b.as_mut(), &[3.0, 3.0], EventCause::ModeCheck), "a tie keeps the selection");
    }

    #[test]
    fn rejects_bad_input_counts() {
        for (body, value) in [("inputs = 1", "1"), ("inputs = 0", "0"), ("inputs = -3", "-3")] {
            let Err(err) = build_block(&TYPE, body) else { panic!("accepted {body}") };
            assert_eq!(err.kind, ModelErrorKind::BadValue);
            let expected = format!("parameter `inputs` of block `test` must be >= 2, not {value}");
            assert!(err.message.contains(&expected), "{}", err.message);
        }
        let Err(err) = build_block(&TYPE, "inputs = 100000") else { panic!("accepted 100000 inputs") };
        assert_eq!(err.kind, ModelErrorKind::Limit);
        let Err(err) = build_block(&TYPE, "inputs = 2.5") else { panic!("accepted 2.5 inputs") };
        assert_eq!(err.kind, ModelErrorKind::BadValue);
    }
}
