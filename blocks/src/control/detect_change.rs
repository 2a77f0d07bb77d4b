//! `detect_change`: a pulse and a count at each change or edge of the input (seed 000:
//! Simulink's "detect change" capturing the gearshift request).

use super::{reached, EdgeDetector, TRIGGER_CHOICES};
use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCtx, ModelError, ParamKind, ParamSpec,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "detect_change",
    category: "control",
    summary: "Pulse (and count) at each change, rising or falling edge of the input",
    description: concat!(
        "\
out = 1 at a detected edge, else 0; count = the number of edges so far. Seed 000 uses
Simulink's detect-change block to capture the gearshift request (a change of the gear command).
Representing a pulse at an event instant: signals hold values between events and the loop
records both sides of an event, so a pulse of zero duration cannot be a recorded value.
width = 0 (the default): out is 1 only within the event iteration at the edge instant: the
round after the edge sees out = 1, the next round sees 0 again. Blocks with modes downstream
(an integrator reset, a phase_scheduler or state_machine trigger, a PID track_enable) see the
pulse and react at that instant; the recorded output stays 0 on both sides, and count (which
steps by one at the edge, recorded on both sides) is the visible record. width > 0: out = 1
on [t_e, t_e + width), the end a time event, so the pulse is visible in the output and to
sampled blocks (for a discrete controller, width = its sample time: one sample, as in Simulink).
An edge during a pulse restarts it.
",
        trigger_doc!()
    ),
    params: &[
        ParamSpec::optional(
            "trigger",
            ParamKind::Text { choices: TRIGGER_CHOICES },
            "change",
            "what counts: change (any jump of the value), rising, falling or either (of in > threshold)",
        ),
        ParamSpec::optional(
            "threshold",
            ParamKind::Scalar(None),
            "0.5",
            "level for rising / falling / either (unit of the input)",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional(
            "width",
            ParamKind::Scalar(Some(Dim::TIME)),
            "0 s",
            "pulse duration (s); 0: only within the event iteration at the edge",
        )
        .bounded(Bound::NonNegative),
    ],
    inputs: &[PortDecl::input("in", "the watched signal (a gear command, a request, ...)")],
    outputs: &[
        PortDecl::output("out", "1 during the pulse, else 0").dim(Dim::DIMENSIONLESS),
        PortDecl::output("count", "number of edges detected so far").dim(Dim::DIMENSIONLESS),
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN: Input = Input::named(&SPEC, "in");
const OUT: Output = Output::named(&SPEC, "out");
const COUNT: Output = Output::named(&SPEC, "count");
/// The edge's zero crossing, when the trigger has one (`change` has none, so the spec
/// declares none).
const ZC_EDGE: ZeroCrossing = ZeroCrossing::nth(0);

#[derive(Clone)]
struct DetectChange {
    edge: EdgeDetector,
    width: f64,
    /// Start of the current pulse; NaN: none.
    pulse_at: f64,
    count: u64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let edge = EdgeDetector::from_params(ctx, "trigger", "threshold")?;
    let width = ctx.scalar("width")?;
    Ok(Box::new(DetectChange { edge, width, pulse_at: f64::NAN, count: 0 }))
}

impl Block for DetectChange {
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, _ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = if self.pulse_at.is_nan() { 0.0 } else { 1.0 };
        y[COUNT] = self.count as f64;
    }

    fn num_zero_crossings(&self) -> usize {
        usize::from(self.edge.has_zero_crossing())
    }

    fn zero_crossing_direction(&self, _index: usize) -> Direction {
        self.edge.direction()
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        (index == ZC_EDGE.index() && self.edge.has_zero_crossing()).then(|| "edge".to_string())
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        if self.edge.has_zero_crossing() {
            z[ZC_EDGE] = self.edge.zero_crossing(ctx.u[IN]);
        }
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        if self.edge.edge(ev, ZC_EDGE, ev.u[IN]) {
            self.count += 1;
            self.pulse_at = ev.t;
            ev.changed(format!("edge {} at in = {}", self.count, ev.u[IN]));
            return;
        }
        if self.pulse_at.is_nan() {
            return;
        }
        // A zero-width pulse ends at the first round that did not start it.
        if self.width == 0.0 || reached(self.pulse_at + self.width, ev.t) {
            self.pulse_at = f64::NAN;
            ev.changed("pulse end");
        }
    }

    fn next_time_event(&self, t: f64) -> Option<f64> {
        let end = self.pulse_at + self.width;
        (self.width > 0.0 && end > t).then_some(end)
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{build, build_error, event, outputs, settle};
    use super::*;
    use blocksim_engine::EventCause;

    #[test]
    fn zero_width_pulse_lives_within_the_event_iteration() {
        let mut b = build(&TYPE, "");
        assert_eq!(b.num_zero_crossings(), 0, "change: no zero crossing");
        assert!(settle(b.as_mut(), 0.0, &mut [], &[1.0]).is_empty(), "start recorded");
        assert_eq!(outputs(&SPEC, b.as_ref(), 0.0, &[], &[1.0]), [0.0, 0.0]);
        // Gear 1 -> 2 at t = 3: round 1 starts the pulse, round 2 ends it.
        assert_eq!(event(b.as_mut(), 3.0, EventCause::ModeCheck, &mut [], &[2.0]), ["edge 1 at in = 2"]);
        assert_eq!(outputs(&SPEC, b.as_ref(), 3.0, &[], &[2.0]), [1.0, 1.0], "seen by the next round");
        assert_eq!(event(b.as_mut(), 3.0, EventCause::ModeCheck, &mut [], &[2.0]), ["pulse end"]);
        assert_eq!(outputs(&SPEC, b.as_ref(), 3.0, &[], &[2.0]), [0.0, 1.0], "count keeps the record");
        assert!(event(b.as_mut(), 3.0, EventCause::ModeCheck, &mut [], &[2.0]).is_empty());
        assert_eq!(b.next_time_event(3.0), None);
    }

    #[test]
    fn pulse_with_width_ends_at_a_time_event() {
        let mut b = build(&TYPE, "trigger = \"rising\"\nwidth = \"1 ms\"");
        assert_eq!(b.num_zero_crossings(), 1);
        assert_eq!(b.zero_crossing_direction(0), Direction::Rising);
        assert_eq!(b.zero_crossing_name(ZC_EDGE.index()).as_deref(), Some("edge"));
        settle(b.as_mut(), 0.0, &mut [], &[0.0]);
        let rising = EventCause::ZeroCrossing { index: ZC_EDGE, direction: Direction::Rising };
        assert_eq!(event(b.as_mut(), 0.5, rising, &mut [], &[0.5]).len(), 1);
        assert!(settle(b.as_mut(), 0.5, &mut [], &[0.5]).is_empty(), "the pulse lasts");
        assert_eq!(outputs(&SPEC, b.as_ref(), 0.5004, &[], &[0.9])[0], 1.0);
        assert_eq!(b.next_time_event(0.5), Some(0.501));
        assert_eq!(event(b.as_mut(), 0.501, EventCause::TimeEvent, &mut [], &[0.9]), ["pulse end"]);
        assert_eq!(outputs(&SPEC, b.as_ref(), 0.501, &[], &[0.9]), [0.0, 1.0]);
        assert!(settle(b.as_mut(), 0.7, &mut [], &[0.0]).is_empty(), "falling edge: not counted");
        assert_eq!(settle(b.as_mut(), 0.8, &mut [], &[1.0]).len(), 1, "a jump is a rising edge too");
        assert_eq!(outputs(&SPEC, b.as_ref(), 0.8, &[], &[1.0]), [1.0, 2.0]);
    }

    #[test]
    fn rejects_bad_width() {
        let e = build_error(&TYPE, "width = -1");
        assert!(e.contains("parameter `width` of block `test` must be >= 0, not -1"), "{e}");
        let e = build_error(&TYPE, "threshold = \"inf\"");
        assert!(e.contains("parameter `threshold` of block `test` must be finite, not inf"), "{e}");
        assert!(build_error(&TYPE, "trigger = \"up\"").contains("up"));
    }
}
