//! End stops of a translational mass (a spool, a piston): the modes, zero crossings and
//! event handling shared by `piston` and `hydraulic_clutch_actuator`. Not a block.
//!
//! Modes free / at lower / at upper, as the integrator's limits: in mode free the mass
//! moves; zero crossings x - upper (rising) and x - lower (falling) end it, clamp x to the
//! stop and reset v = 0 (a fully plastic impact), and hold x and v while the net force
//! pushes into the stop. The mass leaves a stop where the net force (evaluated with v = 0)
//! crosses zero away from it: falling at the upper stop, rising at the lower one.
//!
//! The stops' four functions exist only when the mass has a finite stop, so the number of
//! a block's functions depends on its parameters: it answers `num_zero_crossings`,
//! `zero_crossing_direction` and `zero_crossing_name` itself (with the stops' functions
//! first) instead of declaring them in its spec.

use blocksim_engine::ports::ZeroCrossing;
use blocksim_engine::{Direction, EventCause, EventCtx};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum StopMode {
    Free,
    AtLower,
    AtUpper,
}

/// Zero-crossing functions, in this order, the block's first when the mass has a finite
/// stop.
pub(crate) const ZC_REACH_UPPER: ZeroCrossing = ZeroCrossing::nth(0);
pub(crate) const ZC_REACH_LOWER: ZeroCrossing = ZeroCrossing::nth(1);
pub(crate) const ZC_LEAVE_UPPER: ZeroCrossing = ZeroCrossing::nth(2);
pub(crate) const ZC_LEAVE_LOWER: ZeroCrossing = ZeroCrossing::nth(3);
pub(crate) const STOP_ZCS: usize = 4;
/// Names of the stops' functions above, by index, for the event log (as the integrator's
/// limits).
const STOP_ZC_NAMES: [&str; STOP_ZCS] = ["reach_upper", "reach_lower", "leave_upper", "leave_lower"];

/// How far a mass is set off a stop it leaves: 1e-9 of the stop's distance from 0, at
/// least 1e-12 m (the stop at 0 of a clutch piston); far below any modelled compliance.
fn clearance(stop_m: f64) -> f64 {
    (1e-9 * stop_m.abs()).max(1e-12)
}

/// The stops of one mass and its current mode.
#[derive(Debug, Clone)]
pub(crate) struct EndStops {
    pub lower_m: f64,
    pub upper_m: f64,
    pub mode: StopMode,
}

impl EndStops {
    pub(crate) fn new(lower_m: f64, upper_m: f64) -> Self {
        EndStops { lower_m, upper_m, mode: StopMode::Free }
    }

    /// Whether there is any finite stop (otherwise no zero crossings and no modes).
    pub(crate) fn limited(&self) -> bool {
        self.lower_m.is_finite() || self.upper_m.is_finite()
    }

    pub(crate) fn num_zero_crossings(&self) -> usize {
        if self.limited() {
            STOP_ZCS
        } else {
            0
        }
    }

    pub(crate) fn free(&self) -> bool {
        self.mode == StopMode::Free
    }

    /// The direction function `index` (one of the stops') watches.
    pub(crate) fn direction(index: usize) -> Direction {
        match ZeroCrossing::nth(index) {
            ZC_REACH_UPPER | ZC_LEAVE_LOWER => Direction::Rising,
            _ => Direction::Falling,
        }
    }

    /// The name of function `index` (one of the stops'), for the event log.
    pub(crate) fn name(index: usize) -> Option<String> {
        STOP_ZC_NAMES.get(index).map(|name| name.to_string())
    }

    /// Writes the four functions; those of other modes are held at a constant of the
    /// sign that does not trigger. `force_at_rest` is the net force with v = 0.
    pub(crate) fn zero_crossings(&self, x: f64, force_at_rest: f64, z: &mut [f64]) {
        let free = self.free();
        z[ZC_REACH_UPPER] = if free { x - self.upper_m } else { -1.0 };
        z[ZC_REACH_LOWER] = if free { x - self.lower_m } else { 1.0 };
        z[ZC_LEAVE_UPPER] = if self.mode == StopMode::AtUpper { force_at_rest } else { 1.0 };
        z[ZC_LEAVE_LOWER] = if self.mode == StopMode::AtLower { force_at_rest } else { -1.0 };
    }

    /// Handles an event of the stops. `index` is the stops' function that crossed
    /// ([`EndStops::own_index`]), `None` for a mode check or another function's event;
    /// `x_index` and `v_index` locate position and velocity in `ev.x`; `force_at_rest` is
    /// the net force with v = 0 at the event's states and inputs.
    pub(crate) fn on_event(
        &mut self,
        ev: &mut EventCtx,
        index: Option<ZeroCrossing>,
        x_index: usize,
        v_index: usize,
        force_at_rest: f64,
    ) {
        if !self.limited() {
            return;
        }
        match (index, self.mode) {
            (Some(ZC_REACH_UPPER), StopMode::Free) => self.enter(ev, StopMode::AtUpper, x_index, v_index),
            (Some(ZC_REACH_LOWER), StopMode::Free) => self.enter(ev, StopMode::AtLower, x_index, v_index),
            (Some(ZC_LEAVE_UPPER), StopMode::AtUpper) | (Some(ZC_LEAVE_LOWER), StopMode::AtLower) => {
                self.leave(ev, x_index)
            }
            _ => self.check(ev, x_index, v_index, force_at_rest),
        }
    }

    /// The stops' function a zero-crossing cause names, if it is one of them.
    pub(crate) fn own_index(cause: EventCause) -> Option<ZeroCrossing> {
        match cause {
            EventCause::ZeroCrossing { index, .. } if index.index() < STOP_ZCS => Some(index),
            _ => None,
        }
    }

    /// Event iteration: put a mass at or past a stop and moving or pushed into it into the
    /// stop mode; release a stop the force no longer pushes into.
    fn check(&mut self, ev: &mut EventCtx, x_index: usize, v_index: usize, force_at_rest: f64) {
        let (x, v) = (ev.x[x_index], ev.x[v_index]);
        let into_upper = v > 0.0 || (v == 0.0 && force_at_rest > 0.0);
        let into_lower = v < 0.0 || (v == 0.0 && force_at_rest < 0.0);
        match self.mode {
            StopMode::Free if x >= self.upper_m && into_upper => self.enter(ev, StopMode::AtUpper, x_index, v_index),
            StopMode::Free if x <= self.lower_m && into_lower => self.enter(ev, StopMode::AtLower, x_index, v_index),
            StopMode::Free => {
                let clamped = x.clamp(self.lower_m, self.upper_m);
                if clamped != x {
                    ev.x[x_index] = clamped;
                    ev.changed("position clamped to its stop");
                }
            }
            StopMode::AtUpper if force_at_rest < 0.0 => self.leave(ev, x_index),
            StopMode::AtLower if force_at_rest > 0.0 => self.leave(ev, x_index),
            StopMode::AtUpper | StopMode::AtLower => {}
        }
    }

    fn enter(&mut self, ev: &mut EventCtx, mode: StopMode, x_index: usize, v_index: usize) {
        let (stop, what) = match mode {
            StopMode::AtUpper => (self.upper_m, "upper"),
            _ => (self.lower_m, "lower"),
        };
        let impact_speed = ev.x[v_index];
        ev.x[x_index] = stop;
        ev.x[v_index] = 0.0;
        if self.mode != mode {
            self.mode = mode;
            ev.changed(format!("at {what} stop x = {stop} m (impact at v = {impact_speed:.6e} m/s, reset to 0)"));
        }
    }

    /// Leaves the stop with the position moved off it by a picometre-sized `STOP_CLEARANCE`:
    /// from exactly on the stop, a force that turns back before the mass has moved by more
    /// than a rounding unit would bring the reach function from 0 to positive, which is not
    /// a sign change, and the mass would pass through the stop unseen.
    fn leave(&mut self, ev: &mut EventCtx, x_index: usize) {
        if self.mode != StopMode::Free {
            let x = ev.x[x_index];
            ev.x[x_index] = match self.mode {
                StopMode::AtUpper => x.min(self.upper_m - clearance(self.upper_m)),
                _ => x.max(self.lower_m + clearance(self.lower_m)),
            };
            self.mode = StopMode::Free;
            ev.changed("left stop");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(stops: &mut EndStops, cause: EventCause, x: [f64; 2], force: f64) -> (bool, [f64; 2], Vec<String>) {
        let mut msgs = Vec::new();
        let mut xs = x;
        let mut ev = EventCtx::new(0.0, cause, &mut xs, &[], &mut msgs);
        stops.on_event(&mut ev, EndStops::own_index(cause), 0, 1, force);
        let changed = ev.has_changed();
        (changed, xs, msgs)
    }

    fn zc(index: ZeroCrossing) -> EventCause {
        EventCause::ZeroCrossing { index, direction: EndStops::direction(index.index()) }
    }

    #[test]
    fn reach_hold_and_leave_upper() {
        let mut s = EndStops::new(0.0, 0.01);
        let mut z = [0.0; 4];
        s.zero_crossings(0.005, 3.0, &mut z);
        assert_eq!(z, [-0.005, 0.005, 1.0, -1.0]);
        let (changed, x, msgs) = event(&mut s, zc(ZC_REACH_UPPER), [0.01 + 1e-12, 0.3], 3.0);
        assert!(changed);
        assert_eq!(x, [0.01, 0.0], "clamped and velocity reset");
        assert!(msgs[0].contains("upper stop") && msgs[0].contains("3.0"), "{msgs:?}");
        assert_eq!(s.mode, StopMode::AtUpper);
        s.zero_crossings(0.01, 2.0, &mut z);
        assert_eq!(z[ZC_LEAVE_UPPER], 2.0);
        assert!(z[ZC_REACH_UPPER] < 0.0 && z[ZC_REACH_LOWER] > 0.0 && z[ZC_LEAVE_LOWER] < 0.0);
        assert!(!event(&mut s, EventCause::ModeCheck, [0.01, 0.0], 2.0).0, "still pushed into the stop");
        let (changed, x, msgs) = event(&mut s, zc(ZC_LEAVE_UPPER), [0.01, 0.0], -1e-9);
        assert!(changed);
        assert_eq!(msgs, ["left stop"]);
        assert!(x[0] < 0.01 && x[0] > 0.01 - 1e-10, "set just off the stop, so reaching it again is a sign change");
        assert!(s.free());
    }

    #[test]
    fn names_by_index() {
        let names: Vec<_> = (0..STOP_ZCS).map(|i| EndStops::name(i).unwrap()).collect();
        assert_eq!(names, ["reach_upper", "reach_lower", "leave_upper", "leave_lower"]);
        assert_eq!(EndStops::name(ZC_REACH_UPPER.index()).as_deref(), Some("reach_upper"));
        assert_eq!(EndStops::name(ZC_REACH_LOWER.index()).as_deref(), Some("reach_lower"));
        assert_eq!(EndStops::name(ZC_LEAVE_UPPER.index()).as_deref(), Some("leave_upper"));
        assert_eq!(EndStops::name(ZC_LEAVE_LOWER.index()).as_deref(), Some("leave_lower"));
        assert_eq!(EndStops::name(STOP_ZCS), None);
    }

    #[test]
    fn mode_check_at_the_start_and_release() {
        let mut s = EndStops::new(0.0, f64::INFINITY);
        assert!(s.limited());
        let (changed, x, _) = event(&mut s, EventCause::ModeCheck, [0.0, 0.0], -540.0);
        assert!(changed, "at rest on the lower stop, pushed into it");
        assert_eq!(x, [0.0, 0.0]);
        assert_eq!(s.mode, StopMode::AtLower);
        assert!(!event(&mut s, EventCause::ModeCheck, [0.0, 0.0], 0.0).0, "zero force does not release");
        assert!(event(&mut s, EventCause::ModeCheck, [0.0, 0.0], 1.0).0);
        assert!(s.free());
        let (changed, x, _) = event(&mut s, EventCause::ModeCheck, [-1e-6, 0.2], -5.0);
        assert!(changed, "past the stop but moving away: clamped, still free");
        assert_eq!(x, [0.0, 0.2]);
        assert!(s.free());
        assert!(!EndStops::new(f64::NEG_INFINITY, f64::INFINITY).limited());
    }
}
