//! `window_integral`: the integral of the input over windows that a start edge opens and a
//! stop edge closes, each window's value logged (seed 000, eq. 20: the clutch energy loss
//! of each engagement, from the start of closing to lock-up).

use super::{EdgeDetector, TRIGGER_CHOICES};
use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCtx, ModelError, ParamKind, ParamSpec,
    SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "window_integral",
    category: "control",
    summary: "Integral of the input over windows from a start edge to a stop edge, each window logged",
    description: concat!(
        "\
A start edge opens a window at t0 (the integral restarts at 0, not logged); a stop edge while a
window is open closes it at t1 and logs \"window k: integral I over [t0, t1] s (d s)\", I =
integral of in dt from t0 to t1 (an exact state of the solver, not a sum of samples). A start
edge inside an open window restarts it; a stop edge with no window open is ignored; at an
instant with both, the stop acts first. Seed 000, eq. 20: the clutch energy loss of an
engagement, E = integral of (w_e - w_c) T_c dt from the start of closing to lock-up: in = the
clutch's power_loss, start = the clutch controller's state with start = \"change\" (every
state change restarts the window, so the window that a lock-up closes began with the last
state before it: closing, or a launch), stop = the clutch mode rising through 1.5 (locked).
Modes: closed / open. State: the running integral (dI/dt = in while open, 0 while closed).
Outputs: value (the running integral while open, the last closed window's while closed, 0
before the first) and windows (the number of closed windows).
",
        trigger_doc!()
    ),
    params: &[
        ParamSpec::optional(
            "start",
            ParamKind::Text { choices: TRIGGER_CHOICES },
            "rising",
            "which edge of the `start` input opens a window: rising, falling, either (of start > start_threshold) \
             or change",
        ),
        ParamSpec::optional(
            "start_threshold",
            ParamKind::Scalar(None),
            "0.5",
            "level of the `start` input for rising / falling / either (its unit)",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional(
            "stop",
            ParamKind::Text { choices: TRIGGER_CHOICES },
            "rising",
            "which edge of the `stop` input closes the window: rising, falling, either or change",
        ),
        ParamSpec::optional(
            "stop_threshold",
            ParamKind::Scalar(None),
            "0.5",
            "level of the `stop` input for rising / falling / either (its unit)",
        )
        .bounded(Bound::Finite),
    ],
    inputs: &[
        PortDecl::input("in", "the integrand (a power, for an energy)"),
        PortDecl::input("start", "the signal whose edge opens a window (a controller phase, a request)"),
        PortDecl::input("stop", "the signal whose edge closes it (a clutch mode, ...)"),
    ],
    outputs: &[
        PortDecl::output("value", "the running integral while open, else the last window's (unit of in times s)"),
        PortDecl::output("windows", "number of windows closed so far").unit(SignalUnit::NUMBER),
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN: Input = Input::named(&SPEC, "in");
const IN_START: Input = Input::named(&SPEC, "start");
const IN_STOP: Input = Input::named(&SPEC, "stop");
const VALUE: Output = Output::named(&SPEC, "value");
const WINDOWS: Output = Output::named(&SPEC, "windows");
/// The start trigger's zero crossing, when it has one (`change` has none, so their number
/// depends on the parameters and the spec declares none).
const START_ZC: ZeroCrossing = ZeroCrossing::nth(0);

#[derive(Clone)]
struct WindowIntegral {
    start: EdgeDetector,
    stop: EdgeDetector,
    /// Start of the open window; NaN while closed.
    opened_at: f64,
    /// The last closed window's integral.
    last: f64,
    windows: u64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let start = EdgeDetector::from_params(ctx, "start", "start_threshold")?;
    let stop = EdgeDetector::from_params(ctx, "stop", "stop_threshold")?;
    Ok(Box::new(WindowIntegral { start, stop, opened_at: f64::NAN, last: 0.0, windows: 0 }))
}

impl WindowIntegral {
    fn is_open(&self) -> bool {
        !self.opened_at.is_nan()
    }

    /// Zero-crossing index of the stop trigger: after the start's, if the start has one
    /// (the start's, when it has one, is [`START_ZC`]).
    fn stop_index(&self) -> ZeroCrossing {
        ZeroCrossing::nth(usize::from(self.start.has_zero_crossing()))
    }
}

impl Block for WindowIntegral {
    /// The integral is in the input's unit times seconds (power: energy).
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[VALUE.index()] = inputs[IN.index()].and_then(|u| u.times(SignalUnit::of(Dim::TIME)));
    }
    fn num_states(&self) -> usize {
        1
    }

    fn state_names(&self) -> Vec<String> {
        vec!["integral".into()]
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[VALUE] = if self.is_open() { ctx.x[0] } else { self.last };
        y[WINDOWS] = self.windows as f64;
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        dx[0] = if self.is_open() { ctx.u[IN] } else { 0.0 };
    }

    fn num_zero_crossings(&self) -> usize {
        usize::from(self.start.has_zero_crossing()) + usize::from(self.stop.has_zero_crossing())
    }

    fn zero_crossing_direction(&self, index: usize) -> Direction {
        if self.start.has_zero_crossing() && index == START_ZC.index() {
            self.start.direction()
        } else {
            self.stop.direction()
        }
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        let name = if self.start.has_zero_crossing() && index == START_ZC.index() {
            "start"
        } else if self.stop.has_zero_crossing() && index == self.stop_index().index() {
            "stop"
        } else {
            return None;
        };
        Some(name.to_string())
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        if self.start.has_zero_crossing() {
            z[START_ZC] = self.start.zero_crossing(ctx.u[IN_START]);
        }
        if self.stop.has_zero_crossing() {
            z[self.stop_index()] = self.stop.zero_crossing(ctx.u[IN_STOP]);
        }
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        // Both detectors see every event, so each keeps its input's level current.
        let stop_index = self.stop_index();
        let (u_start, u_stop) = (ev.u[IN_START], ev.u[IN_STOP]);
        let stops = self.stop.edge(ev, stop_index, u_stop);
        let starts = self.start.edge(ev, START_ZC, u_start);
        if stops && self.is_open() {
            self.last = ev.x[0];
            self.windows += 1;
            let (t0, t1) = (self.opened_at, ev.t);
            self.opened_at = f64::NAN;
            ev.changed(format!(
                "window {}: integral {:.6} over [{t0:.9}, {t1:.9}] s ({:.6} s)",
                self.windows,
                self.last,
                t1 - t0
            ));
        }
        if starts {
            self.opened_at = ev.t;
            ev.x[0] = 0.0;
            ev.changed_quietly();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{build, build_error, event, outputs, zero_crossings};
    use super::*;
    use blocksim_engine::{EventCause, EventCtx};

    /// A mode check that opens or restarts a window: a change without a log line.
    fn quiet_event(b: &mut dyn Block, t: f64, x: &mut [f64], u: &[f64]) -> bool {
        let mut msgs = Vec::new();
        let mut ev = EventCtx::new(t, EventCause::ModeCheck, x, u, &mut msgs);
        b.on_event(&mut ev);
        let changed = ev.has_changed();
        assert!(msgs.is_empty(), "{msgs:?}");
        changed
    }

    #[test]
    fn integrates_from_a_start_edge_to_a_stop_edge() {
        let mut b = build(&TYPE, "start_threshold = 2.5\nstop_threshold = 1.5");
        assert_eq!(b.num_zero_crossings(), 2);
        let names: Vec<_> = (0..2).map(|i| b.zero_crossing_name(i).unwrap()).collect();
        assert_eq!(names, ["start", "stop"]);
        let mut x = [0.0];
        assert!(event(b.as_mut(), 0.0, EventCause::ModeCheck, &mut x, &[5.0, 0.0, 0.0]).is_empty(), "levels recorded");
        let mut dx = [f64::NAN];
        b.derivatives(&Ctx { t: 0.5, x: &x, u: &[5.0, 0.0, 0.0] }, &mut dx);
        assert_eq!(dx[0], 0.0, "closed: nothing integrates");
        // The phase jumps to 3 at t = 1: opened, the state restarts at 0.
        x[0] = 7.0;
        assert!(quiet_event(b.as_mut(), 1.0, &mut x, &[5.0, 3.0, 1.0]), "opened, without a log line");
        assert_eq!(x[0], 0.0);
        b.derivatives(&Ctx { t: 1.5, x: &x, u: &[5.0, 3.0, 1.0] }, &mut dx);
        assert_eq!(dx[0], 5.0);
        // The clutch locks (mode 2) at a located crossing at t = 1.25 with 1.25 integrated.
        x[0] = 1.25;
        assert_eq!(outputs(&SPEC, b.as_ref(), 1.25, &x, &[5.0, 3.0, 2.0]), [1.25, 0.0], "running value while open");
        let z = zero_crossings(&SPEC, b.as_ref(), 1.25, &x, &[5.0, 3.0, 1.5]);
        assert_eq!(z, [0.5, 0.0]);
        let cause = EventCause::ZeroCrossing { index: ZeroCrossing::nth(1), direction: Direction::Rising };
        let msgs = event(b.as_mut(), 1.25, cause, &mut x, &[5.0, 3.0, 1.5]);
        assert_eq!(msgs, ["window 1: integral 1.250000 over [1.000000000, 1.250000000] s (0.250000 s)"]);
        assert!(event(b.as_mut(), 1.25, EventCause::ModeCheck, &mut x, &[5.0, 3.0, 2.0]).is_empty());
        // Closed: the value holds, nothing integrates, a stop edge without a window is ignored.
        x[0] = 99.0;
        assert_eq!(outputs(&SPEC, b.as_ref(), 2.0, &x, &[5.0, 3.0, 2.0]), [1.25, 1.0]);
        b.derivatives(&Ctx { t: 2.0, x: &x, u: &[5.0, 3.0, 2.0] }, &mut dx);
        assert_eq!(dx[0], 0.0);
        event(b.as_mut(), 2.5, EventCause::ModeCheck, &mut x, &[5.0, 3.0, 0.0]);
        assert!(event(b.as_mut(), 2.6, EventCause::ModeCheck, &mut x, &[5.0, 3.0, 2.0]).is_empty());
    }

    #[test]
    fn a_start_inside_a_window_restarts_it_and_a_stop_acts_first() {
        let mut b = build(&TYPE, "start = \"change\"");
        let mut x = [0.0];
        event(b.as_mut(), 0.0, EventCause::ModeCheck, &mut x, &[1.0, 1.0, 0.0]);
        assert!(quiet_event(b.as_mut(), 1.0, &mut x, &[1.0, 2.0, 0.0]));
        x[0] = 3.0;
        assert!(quiet_event(b.as_mut(), 2.0, &mut x, &[1.0, 3.0, 0.0]));
        assert_eq!(x[0], 0.0, "restarted");
        x[0] = 4.0;
        let msgs = event(b.as_mut(), 3.0, EventCause::ModeCheck, &mut x, &[1.0, 4.0, 1.0]);
        assert_eq!(msgs.len(), 1);
        assert!(msgs[0].starts_with("window 1: integral 4.000000 over [2.000000000, 3.000000000]"), "{msgs:?}");
        assert_eq!(x[0], 0.0, "and a new window opened");
        assert_eq!(outputs(&SPEC, b.as_ref(), 3.0, &x, &[1.0, 4.0, 1.0]), [0.0, 1.0]);
        assert_eq!(b.num_zero_crossings(), 1, "change has no zero crossing; the stop's is index 0");
        assert_eq!(b.zero_crossing_name(0).as_deref(), Some("stop"));
    }

    #[test]
    fn rejects_bad_thresholds_and_triggers() {
        let e = build_error(&TYPE, "start_threshold = \"inf\"");
        assert!(e.contains("parameter `start_threshold` of block `test` must be finite, not inf"), "{e}");
        let e = build_error(&TYPE, "stop_threshold = \"-inf\"");
        assert!(e.contains("parameter `stop_threshold` of block `test` must be finite, not -inf"), "{e}");
        let e = build_error(&TYPE, "stop = \"sideways\"");
        assert!(e.contains("`stop`") && e.contains("sideways"), "{e}");
    }
}
