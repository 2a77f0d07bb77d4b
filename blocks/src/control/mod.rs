//! Control and logic blocks for shift control: PID, phase scheduling, change detection,
//! shift schedules, state machines, a drive-cycle driver, and windowed integrals (the
//! energy of each engagement).

use blocksim_engine::defaults::SAME_INSTANT_REL;
use blocksim_engine::ports::ZeroCrossing;
use blocksim_engine::{BlockType, BuildCtx, Direction, EventCause, EventCtx, ModelError};

/// The edge convention shared by the blocks with a trigger input, for their specs.
macro_rules! trigger_doc {
    () => {
        "Edges: the input is high while in > threshold. rising / falling / either: a change \
        of that level, found as a located zero crossing of in - threshold (a continuous signal) \
        or, for a signal that jumps at an event (a pulse, a step, a gear command), as a change of \
        level between event-iteration rounds; if the loop stops at a crossing with in - threshold \
        exactly 0, the level is the side it crossed to. change: any change of the input's value \
        from one event-iteration round to the next, so only jumps count (meant for \
        piecewise-constant signals such as a gear command; a continuously varying input changes \
        between events without triggering). The level or value at the first event (the start) is \
        recorded, not an edge."
    };
}

pub mod detect_change;
pub mod driver;
pub mod phase_scheduler;
pub mod pid;
pub mod shift_schedule;
pub mod state_machine;
pub mod window_integral;

/// The control block types, in reference order.
pub const TYPES: &[BlockType] = &[
    pid::TYPE,
    phase_scheduler::TYPE,
    detect_change::TYPE,
    shift_schedule::TYPE,
    state_machine::TYPE,
    driver::TYPE,
    window_integral::TYPE,
];

/// The `trigger` choices shared by the blocks that react to edges of an input.
const TRIGGER_CHOICES: &[&str] = &["rising", "falling", "either", "change"];

/// Which change of an input counts as an edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Trigger {
    Rising,
    Falling,
    Either,
    Change,
}

impl Trigger {
    /// One of [`TRIGGER_CHOICES`] (BuildCtx has checked the text).
    fn from_choice(text: &str) -> Trigger {
        match text {
            "rising" => Trigger::Rising,
            "falling" => Trigger::Falling,
            "either" => Trigger::Either,
            _ => Trigger::Change,
        }
    }
}

/// Edge detection on one input, for triggers that may be continuous signals (located
/// crossings) or jump at events (seen by event iteration).
#[derive(Debug, Clone, Copy)]
struct EdgeDetector {
    trigger: Trigger,
    threshold: f64,
    /// The level (1 high, 0 low) or, for `change`, the value at the last event; `None`
    /// before the first event.
    last: Option<f64>,
    /// Time and direction of the last located crossing of in - threshold.
    crossed: Option<(f64, Direction)>,
}

impl EdgeDetector {
    fn new(trigger: Trigger, threshold: f64) -> Self {
        EdgeDetector { trigger, threshold, last: None, crossed: None }
    }

    /// The detector a block's parameters describe: the trigger choice `trigger_param`
    /// (one of [`TRIGGER_CHOICES`]) and the level `threshold_param` (declared
    /// `Bound::Finite`).
    fn from_params(ctx: &BuildCtx, trigger_param: &str, threshold_param: &str) -> Result<Self, ModelError> {
        let threshold = ctx.scalar(threshold_param)?;
        Ok(EdgeDetector::new(Trigger::from_choice(ctx.text(trigger_param)?), threshold))
    }

    /// Whether the detector watches a zero-crossing function (`change` does not: a value
    /// change has no function whose root it is).
    fn has_zero_crossing(&self) -> bool {
        self.trigger != Trigger::Change
    }

    fn direction(&self) -> Direction {
        match self.trigger {
            Trigger::Rising => Direction::Rising,
            Trigger::Falling => Direction::Falling,
            Trigger::Either | Trigger::Change => Direction::Both,
        }
    }

    /// Whether the input was high at the last event (level triggers).
    fn is_high(&self) -> bool {
        self.last == Some(1.0)
    }

    fn zero_crossing(&self, input: f64) -> f64 {
        input - self.threshold
    }

    fn triggers(&self, direction: Direction) -> bool {
        match self.trigger {
            Trigger::Rising => direction == Direction::Rising,
            Trigger::Falling => direction == Direction::Falling,
            Trigger::Either => true,
            Trigger::Change => false,
        }
    }

    /// Whether `ev` brings an edge of the input, whose value is `input` and whose
    /// zero-crossing function (if any) is the block's function `index`.
    fn edge(&mut self, ev: &EventCtx, index: ZeroCrossing, input: f64) -> bool {
        if self.trigger == Trigger::Change {
            let previous = self.last.replace(input);
            // NaN never equals itself: treat NaN -> NaN as no change.
            return previous.is_some_and(|p| p != input && !(p.is_nan() && input.is_nan()));
        }
        if let EventCause::ZeroCrossing { index: i, direction } = ev.cause {
            if i == index {
                self.crossed = Some((ev.t, direction));
                self.last = Some(if direction == Direction::Rising { 1.0 } else { 0.0 });
                return self.triggers(direction);
            }
        }
        let z = self.zero_crossing(input);
        let high = match self.crossed {
            // The loop may stop exactly on the root; at that instant it is already past.
            Some((t, direction)) if t == ev.t && z == 0.0 => direction == Direction::Rising,
            _ => z > 0.0,
        };
        let level = if high { 1.0 } else { 0.0 };
        match self.last.replace(level) {
            Some(previous) if previous != level => {
                self.triggers(if high { Direction::Rising } else { Direction::Falling })
            }
            _ => false,
        }
    }
}

/// Whether `now` has reached the scheduled instant `due`, with the loop's tolerance for
/// "the same instant" (a time event and the time the loop stops at may differ in the last
/// bits).
fn reached(due: f64, now: f64) -> bool {
    now >= due || (due - now).abs() <= SAME_INSTANT_REL * due.abs().max(now.abs()).max(1.0)
}

/// A three-way saturation mode, shared by the PID's limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Saturation {
    Free,
    Upper,
    Lower,
}

#[cfg(test)]
mod test_util {
    use blocksim_engine::library::build_block;
    use blocksim_engine::{Block, BlockSpec, BlockType, Ctx, EventCause, EventCtx};

    pub fn build(ty: &BlockType, params: &str) -> Box<dyn Block> {
        match build_block(ty, params) {
            Ok(b) => b,
            Err(e) => panic!("build failed: {}", e.render()),
        }
    }

    /// The build error message for `params` (panics if it builds).
    pub fn build_error(ty: &BlockType, params: &str) -> String {
        match build_block(ty, params) {
            Ok(_) => panic!("accepted {params}"),
            Err(e) => e.message.clone(),
        }
    }

    /// The outputs of `b`, a block of type `spec`, one per port its instance has.
    pub fn outputs(spec: &BlockSpec, b: &dyn Block, t: f64, x: &[f64], u: &[f64]) -> Vec<f64> {
        let mut y = vec![f64::NAN; b.ports(spec).outputs.len()];
        b.outputs(&Ctx { t, x, u }, &mut y);
        y
    }

    /// How many zero-crossing functions the engine gives `b`: those `spec` declares, or,
    /// when it declares none, as many as the block says.
    pub fn num_zero_crossings(spec: &BlockSpec, b: &dyn Block) -> usize {
        if spec.zero_crossings.is_empty() {
            b.num_zero_crossings()
        } else {
            spec.zero_crossings.len()
        }
    }

    pub fn zero_crossings(spec: &BlockSpec, b: &dyn Block, t: f64, x: &[f64], u: &[f64]) -> Vec<f64> {
        let mut z = vec![f64::NAN; num_zero_crossings(spec, b)];
        b.zero_crossings(&Ctx { t, x, u }, &mut z);
        z
    }

    /// One event; returns the messages (empty: nothing changed).
    pub fn event(b: &mut dyn Block, t: f64, cause: EventCause, x: &mut [f64], u: &[f64]) -> Vec<String> {
        let mut msgs = Vec::new();
        let mut ev = EventCtx::new(t, cause, x, u, &mut msgs);
        b.on_event(&mut ev);
        assert_eq!(ev.has_changed(), !msgs.is_empty(), "a change comes with a message");
        msgs
    }

    /// Event iteration as the loop runs it: mode checks until nothing changes.
    pub fn settle(b: &mut dyn Block, t: f64, x: &mut [f64], u: &[f64]) -> Vec<String> {
        let mut all = Vec::new();
        for _ in 0..64 {
            let msgs = event(b, t, EventCause::ModeCheck, x, u);
            if msgs.is_empty() {
                return all;
            }
            all.extend(msgs);
        }
        panic!("event iteration does not settle: {all:?}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(d: &mut EdgeDetector, t: f64, cause: EventCause, u: f64) -> bool {
        let mut msgs = Vec::new();
        let ev = EventCtx::new(t, cause, &mut [], &[], &mut msgs);
        d.edge(&ev, ZeroCrossing::nth(0), u)
    }

    #[test]
    fn level_edges_from_jumps_and_crossings() {
        let mut d = EdgeDetector::new(Trigger::Rising, 0.5);
        assert!(!check(&mut d, 0.0, EventCause::ModeCheck, 1.0), "the start is recorded, not an edge");
        assert!(!check(&mut d, 1.0, EventCause::ModeCheck, 0.0), "falling: not a rising trigger");
        assert!(check(&mut d, 2.0, EventCause::ModeCheck, 1.0));
        assert!(!check(&mut d, 2.0, EventCause::ModeCheck, 1.0), "once per edge");
        let falling = EventCause::ZeroCrossing { index: ZeroCrossing::nth(0), direction: Direction::Falling };
        assert!(!check(&mut d, 3.0, falling, 0.5));
        let rising = EventCause::ZeroCrossing { index: ZeroCrossing::nth(0), direction: Direction::Rising };
        assert!(check(&mut d, 4.0, rising, 0.5), "located crossing stopping on the threshold");
        assert!(!check(&mut d, 4.0, EventCause::ModeCheck, 0.5), "same instant: already high");
        assert!(!check(&mut d, 5.0, EventCause::ModeCheck, 0.5), "later, exactly at the threshold: low, falling");
        assert!(check(&mut d, 6.0, EventCause::ModeCheck, 0.7));
        let other = EventCause::ZeroCrossing { index: ZeroCrossing::nth(3), direction: Direction::Rising };
        assert!(!check(&mut d, 7.0, other, 0.9), "another function's crossing");
    }

    #[test]
    fn change_sees_value_jumps_only() {
        let mut d = EdgeDetector::new(Trigger::Change, 0.0);
        assert!(!d.has_zero_crossing());
        assert!(!check(&mut d, 0.0, EventCause::ModeCheck, 1.0));
        assert!(!check(&mut d, 0.5, EventCause::ModeCheck, 1.0));
        assert!(check(&mut d, 1.0, EventCause::ModeCheck, 2.0), "gear 1 -> 2");
        assert!(check(&mut d, 1.5, EventCause::ModeCheck, 1.0), "gear 2 -> 1");
        assert!(!check(&mut d, 1.5, EventCause::ModeCheck, 1.0));
        let mut e = EdgeDetector::new(Trigger::Either, 0.0);
        assert_eq!(e.direction(), Direction::Both);
        assert!(!check(&mut e, 0.0, EventCause::ModeCheck, -1.0));
        assert!(check(&mut e, 1.0, EventCause::ModeCheck, 1.0));
        assert!(check(&mut e, 2.0, EventCause::ModeCheck, -1.0));
    }

    #[test]
    fn reached_tolerates_the_last_bits() {
        assert!(reached(0.3, 0.1 + 0.2));
        assert!(reached(0.1 + 0.2, 0.3));
        assert!(!reached(0.3, 0.3 - 1e-9));
        assert!(reached(0.3, 0.4));
    }
}
