//! Zero-crossing bookkeeping and Zeno detection.

use std::collections::VecDeque;

use crate::block::Direction;
use crate::defaults::{
    CHATTER_EVENT_COUNT, CHATTER_GEOMETRIC_COUNT, CHATTER_SPAN_PER_EVENT, CHATTER_TINY_INTERVAL_REL,
};

/// Sign of a zero-crossing function, 0 for exactly zero.
fn sign(z: f64) -> i8 {
    if z > 0.0 {
        1
    } else if z < 0.0 {
        -1
    } else {
        0
    }
}

/// The last nonzero sign of each zero-crossing function at an accepted point. A function
/// that lands exactly on zero keeps its old sign, so that it triggers once, when it
/// really leaves to the other side, and never twice for one crossing.
pub struct Crossings {
    pub last_sign: Vec<i8>,
    pub directions: Vec<Direction>,
    /// Functions that sit on their root, up to round-off, at the start of the current
    /// step (just after an event).
    pub at_root: Vec<bool>,
}

impl Crossings {
    pub fn new(directions: Vec<Direction>) -> Self {
        Crossings { last_sign: vec![0; directions.len()], at_root: vec![false; directions.len()], directions }
    }

    /// Record values at an accepted point.
    pub fn accept(&mut self, z: &[f64]) {
        for (i, &v) in z.iter().enumerate() {
            self.accept_one(i, v);
        }
    }

    pub fn accept_one(&mut self, i: usize, z: f64) {
        let n = sign(z);
        if n != 0 {
            self.last_sign[i] = n;
        }
    }

    /// Function `i` sits exactly on its threshold at an event instant: on neither side.
    pub fn on_threshold(&mut self, i: usize) {
        self.last_sign[i] = 0;
    }

    /// Whether function `i` has crossed, in a direction that triggers it, if it now has
    /// value `z`. Returns the direction of the crossing (which may not trigger).
    ///
    /// A function that has been exactly zero since the start (a force `max(0, ...)` that
    /// has not begun to rise) crosses when it leaves zero: starting on the threshold is
    /// being on neither side, and leaving it is the crossing a block waits for.
    pub fn crossed(&self, i: usize, z: f64) -> Option<(Direction, bool)> {
        let (old, new) = (self.last_sign[i], sign(z));
        if new == 0 || old == new {
            return None;
        }
        let dir = if new > 0 { Direction::Rising } else { Direction::Falling };
        Some((dir, self.triggers(i, dir)))
    }

    /// Whether a crossing of function `i` in `dir` triggers an event.
    pub fn triggers(&self, i: usize, dir: Direction) -> bool {
        self.directions[i] == Direction::Both || self.directions[i] == dir
    }

    /// After an event triggered by function `i` crossing in `dir`: it is now on the new
    /// side, even if the event left it exactly at zero.
    pub fn set_crossed(&mut self, i: usize, dir: Direction) {
        self.last_sign[i] = if dir == Direction::Rising { 1 } else { -1 };
    }
}

/// Detects events piling up towards one instant (Zeno behaviour, chattering modes).
pub struct ChatterMonitor {
    times: VecDeque<f64>,
}

impl Default for ChatterMonitor {
    fn default() -> Self {
        ChatterMonitor { times: VecDeque::with_capacity(CHATTER_EVENT_COUNT) }
    }
}

impl ChatterMonitor {
    /// Note an event instant; if the recent events pile up (`CHATTER_EVENT_COUNT` within
    /// the chattering span, or a shrinking geometric sequence), returns the time of the
    /// first of them and how many they are.
    pub fn note(&mut self, t: f64) -> Option<(f64, usize)> {
        if self.times.len() == CHATTER_EVENT_COUNT {
            self.times.pop_front();
        }
        self.times.push_back(t);
        let first = *self.times.front()?;
        let span = CHATTER_SPAN_PER_EVENT * CHATTER_EVENT_COUNT as f64 * t.abs().max(1.0);
        if self.times.len() == CHATTER_EVENT_COUNT && t - first < span {
            return Some((first, CHATTER_EVENT_COUNT));
        }
        self.geometric_accumulation(t).map(|since| (since, CHATTER_GEOMETRIC_COUNT + 1))
    }

    /// Events whose intervals shrink at every event and are already tiny: a fast Zeno
    /// sequence (a ball with low restitution) runs out of floating-point resolution long
    /// before `CHATTER_EVENT_COUNT` events, and its crossings would then be missed.
    fn geometric_accumulation(&self, t: f64) -> Option<f64> {
        let n = self.times.len();
        if n <= CHATTER_GEOMETRIC_COUNT {
            return None;
        }
        let recent: Vec<f64> = self.times.range(n - CHATTER_GEOMETRIC_COUNT - 1..).copied().collect();
        let intervals: Vec<f64> = recent.windows(2).map(|w| w[1] - w[0]).collect();
        let shrinking = intervals.windows(2).all(|w| w[1] < w[0] && w[1] > 0.0);
        let tiny = intervals.last().is_some_and(|&dt| dt < CHATTER_TINY_INTERVAL_REL * t.abs().max(1.0));
        (shrinking && tiny).then_some(recent[0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_keeps_the_old_sign() {
        let mut c = Crossings::new(vec![Direction::Falling]);
        c.accept(&[1.0]);
        assert_eq!(c.crossed(0, 0.0), None);
        c.accept(&[0.0]);
        assert_eq!(c.crossed(0, -1.0), Some((Direction::Falling, true)));
        assert_eq!(c.crossed(0, 2.0), None);
    }

    #[test]
    fn leaving_zero_from_the_start_is_a_crossing() {
        let mut c = Crossings::new(vec![Direction::Both, Direction::Falling]);
        c.accept(&[0.0, 0.0]);
        assert_eq!(c.crossed(0, 0.0), None);
        assert_eq!(c.crossed(0, 2.0), Some((Direction::Rising, true)));
        assert_eq!(c.crossed(1, 2.0), Some((Direction::Rising, false)));
        assert_eq!(c.crossed(1, -2.0), Some((Direction::Falling, true)));
    }

    #[test]
    fn direction_filter() {
        let mut c = Crossings::new(vec![Direction::Rising]);
        c.accept(&[1.0]);
        assert_eq!(c.crossed(0, -1.0), Some((Direction::Falling, false)));
    }

    #[test]
    fn chatter_needs_many_close_events() {
        let mut m = ChatterMonitor::default();
        for k in 0..CHATTER_EVENT_COUNT {
            assert!(m.note(k as f64 * 0.01).is_none());
        }
        let mut m = ChatterMonitor::default();
        let hits: Vec<_> = (0..CHATTER_EVENT_COUNT).map(|k| m.note(1.0 + k as f64 * 1e-12)).collect();
        assert!(hits.last().unwrap().is_some());
    }
}
