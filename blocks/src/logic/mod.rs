//! Logic blocks: comparisons, boolean operators and switching, all with located events.

use blocksim_engine::ports::ZeroCrossing;
use blocksim_engine::{BlockType, Direction, EventCause, EventCtx};

// Files are named after their block type, and `logic` is both the section and a type.
#[allow(clippy::module_inception)]
pub mod logic;
pub mod relational;
pub mod switch;

/// The logic block types, in reference order.
pub const TYPES: &[BlockType] = &[relational::TYPE, logic::TYPE, switch::TYPE];

/// When and which way one zero-crossing function last crossed.
///
/// The loop may stop at a located crossing with the function exactly at zero (root
/// location accepts zero as the new side, and a secant step on a linear signal lands on
/// it) and then counts it as crossed, so no second event comes when the function moves
/// on. A block deciding its mode from that zero would stay on the old side for the
/// whole next interval. So, at the instant of the crossing (in its handler and in the
/// event iteration that follows), an exact zero is read as just past zero on the side
/// the function crossed to.
#[derive(Debug, Clone, Copy, Default)]
struct LastCrossing(Option<(f64, Direction)>);

impl LastCrossing {
    /// Remember the crossing if `ev` is one of function `index`.
    fn note(&mut self, ev: &EventCtx, index: ZeroCrossing) {
        if let EventCause::ZeroCrossing { index: i, direction } = ev.cause {
            if i == index {
                self.0 = Some((ev.t, direction));
            }
        }
    }

    /// The value `z` of the function at `t` as the mode should see it: `z`, or, when it
    /// is exactly zero at the instant of the crossing, the smallest value on the new side.
    fn side(&self, t: f64, z: f64) -> f64 {
        match self.0 {
            Some((tc, Direction::Rising)) if z == 0.0 && tc == t => f64::MIN_POSITIVE,
            Some((tc, Direction::Falling)) if z == 0.0 && tc == t => -f64::MIN_POSITIVE,
            _ => z,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_zero_reads_as_the_side_crossed_to_at_that_instant_only() {
        let mut last = LastCrossing::default();
        assert_eq!(last.side(1.0, 0.0), 0.0);
        let mut msgs = Vec::new();
        let cause = EventCause::ZeroCrossing { index: ZeroCrossing::nth(2), direction: Direction::Falling };
        last.note(&EventCtx::new(1.0, cause, &mut [], &[], &mut msgs), ZeroCrossing::nth(1));
        assert_eq!(last.side(1.0, 0.0), 0.0, "another function's crossing");
        last.note(&EventCtx::new(1.0, cause, &mut [], &[], &mut msgs), ZeroCrossing::nth(2));
        assert!(last.side(1.0, 0.0) < 0.0);
        assert_eq!(last.side(1.0, 0.5), 0.5, "nonzero values are kept");
        assert_eq!(last.side(2.0, 0.0), 0.0, "a later instant is exact again");
    }
}
