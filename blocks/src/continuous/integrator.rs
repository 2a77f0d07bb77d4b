//! `integrator`: the integral of the input, with optional limits and an external reset.

use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCause, EventCtx, ModelError, ParamKind,
    ParamSpec, Ports, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "integrator",
    category: "continuous",
    summary: "Integrate the input, optionally between limits and with a reset input",
    description: "dx/dt = u, y = x, x(t0) = x0.\n\
        Limits (modes free / at upper / at lower): in mode free dx/dt = u; zero crossings x - upper \
        (rising) and x - lower (falling) end it, clamp the state exactly to the limit and enter \
        at upper / at lower, where dx/dt = 0 whatever the input. The block leaves a limit at a zero \
        crossing of u: falling through zero at the upper limit, rising through zero at the lower \
        one. Event iteration (ModeCheck) puts a state at or past a limit with the input pushing \
        outward into the limit mode (clamping it), and releases a limit the input no longer \
        pushes against, so a simulation may start at a limit. With both limits infinite the \
        block has no modes and no zero crossings.\n\
        Reset: with reset = rising / falling / either the block has a `reset` input; an edge of \
        that signal in the chosen direction sets x = x0 and re-enters mode free (logged \
        \"reset\"). An edge is a located zero crossing of the signal (zero-crossing function: the \
        signal itself) or, for a signal that jumps at an event (a pulse, a step), a change of \
        its sign between events seen by event iteration: rising when the sign increases \
        (-1 -> 0 -> 1), falling when it decreases, so a 0/1 pulse gives a rising edge at each \
        high edge. The sign at the start is recorded, not an edge. The reset acts on the \
        state, so neither input is direct feedthrough.",
    params: &[
        ParamSpec::optional(
            "x0",
            ParamKind::Scalar(None),
            "0",
            "initial state and reset value (unit of the output); lower <= x0 <= upper",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional(
            "upper",
            ParamKind::Scalar(None),
            "inf",
            "upper limit of the state (unit of the output); inf: none",
        ),
        ParamSpec::optional(
            "lower",
            ParamKind::Scalar(None),
            "-inf",
            "lower limit of the state (unit of the output); -inf: none",
        ),
        ParamSpec::optional(
            "reset",
            ParamKind::Text { choices: &["none", "rising", "falling", "either"] },
            "none",
            "which edge of the `reset` input (sign change) resets the state to x0; none: no reset input",
        ),
    ],
    inputs: &[
        PortDecl::input("in", "u = dx/dt (unit of the output per second)"),
        PortDecl::input("reset", "reset trigger, only when reset != none: an edge in the chosen direction sets x = x0")
            .optional(),
    ],
    outputs: &[PortDecl::output("out", "y = x, in the unit x0 or a limit is written in, else in's times s")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Free,
    AtUpper,
    AtLower,
}

const IN: Input = Input::named(&SPEC, "in");
const RESET: Input = Input::named(&SPEC, "reset");
const OUT: Output = Output::named(&SPEC, "out");

/// Zero-crossing functions when the state is limited, in this order; the reset trigger
/// follows them (or is the only one when there are no limits). Their number depends on
/// the parameters, so the spec declares none.
const ZC_REACH_UPPER: ZeroCrossing = ZeroCrossing::nth(0);
const ZC_REACH_LOWER: ZeroCrossing = ZeroCrossing::nth(1);
const ZC_LEAVE_UPPER: ZeroCrossing = ZeroCrossing::nth(2);
const ZC_LEAVE_LOWER: ZeroCrossing = ZeroCrossing::nth(3);
const LIMIT_ZCS: usize = 4;
/// Names of the limit functions above, by index, for the event log.
const LIMIT_ZC_NAMES: [&str; LIMIT_ZCS] = ["reach_upper", "reach_lower", "leave_upper", "leave_lower"];

#[derive(Clone)]
struct Integrator {
    x0: f64,
    upper: f64,
    lower: f64,
    limited: bool,
    reset: Option<Direction>,
    mode: Mode,
    /// Sign of the reset input at the last event (after a located crossing: the side it
    /// crossed to); `None` before the first event.
    reset_level: Option<i8>,
    /// Time of the last located crossing of the reset input (NaN: none).
    reset_crossed_at: f64,
    /// The unit `x0`, `upper` or `lower` is written in, if one is written with one.
    written_unit: Option<SignalUnit>,
}

fn sign(v: f64) -> i8 {
    if v > 0.0 {
        1
    } else if v < 0.0 {
        -1
    } else {
        0
    }
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let x0 = ctx.scalar("x0")?;
    let upper = ctx.scalar("upper")?;
    let lower = ctx.scalar("lower")?;
    if lower > upper {
        return Err(ctx.error("lower", format!("the lower limit {lower} is above the upper limit {upper}")));
    }
    if x0 > upper || x0 < lower {
        return Err(ctx.error("x0", format!("x0 = {x0} is outside the limits [{lower}, {upper}]")));
    }
    let reset = match ctx.text("reset")? {
        "rising" => Some(Direction::Rising),
        "falling" => Some(Direction::Falling),
        "either" => Some(Direction::Both),
        _ => None,
    };
    let limited = upper.is_finite() || lower.is_finite();
    let written_unit =
        Some(crate::units::of_values(ctx, &["x0", "upper", "lower"])?).filter(|u| *u != SignalUnit::NUMBER);
    Ok(Box::new(Integrator {
        written_unit,
        x0,
        upper,
        lower,
        limited,
        reset,
        mode: Mode::Free,
        reset_level: None,
        reset_crossed_at: f64::NAN,
    }))
}

impl Integrator {
    fn zc_reset(&self) -> ZeroCrossing {
        ZeroCrossing::nth(if self.limited { LIMIT_ZCS } else { 0 })
    }

    /// Enter the limit mode a state at or past a limit belongs to, clamping it; leave a
    /// limit the input no longer pushes against.
    fn check_mode(&mut self, ev: &mut EventCtx) {
        let (x, u) = (ev.x[0], ev.u[IN]);
        match self.mode {
            Mode::Free if x >= self.upper && u > 0.0 => self.enter(ev, Mode::AtUpper),
            Mode::Free if x <= self.lower && u < 0.0 => self.enter(ev, Mode::AtLower),
            Mode::Free => {
                let clamped = x.clamp(self.lower, self.upper);
                if clamped != x {
                    ev.x[0] = clamped;
                    ev.changed("state clamped to its limit");
                }
            }
            Mode::AtUpper if u < 0.0 => self.leave(ev),
            Mode::AtLower if u > 0.0 => self.leave(ev),
            Mode::AtUpper | Mode::AtLower => {}
        }
    }

    /// Whether the reset input has a triggering edge now: its located zero crossing, or,
    /// at any other event, a change of its sign since the last event in the triggering
    /// direction (a trigger that jumps at an event, such as a pulse, never makes a
    /// located crossing). The first event only records the sign.
    fn reset_due(&mut self, ev: &EventCtx) -> bool {
        let Some(trigger) = self.reset else { return false };
        if let EventCause::ZeroCrossing { index, direction } = ev.cause {
            if index == self.zc_reset() {
                self.reset_level = Some(if direction == Direction::Rising { 1 } else { -1 });
                self.reset_crossed_at = ev.t;
                return true;
            }
        }
        let level = sign(ev.u[RESET]);
        let Some(previous) = self.reset_level else {
            self.reset_level = Some(level);
            return false;
        };
        // A located crossing may stop exactly at zero; at that instant it is already past.
        if level == previous || (level == 0 && ev.t == self.reset_crossed_at) {
            return false;
        }
        self.reset_level = Some(level);
        let edge = if level > previous { Direction::Rising } else { Direction::Falling };
        trigger == Direction::Both || trigger == edge
    }

    fn enter(&mut self, ev: &mut EventCtx, mode: Mode) {
        let (limit, what) = match mode {
            Mode::AtUpper => (self.upper, "at upper limit"),
            _ => (self.lower, "at lower limit"),
        };
        ev.x[0] = limit;
        if self.mode != mode {
            self.mode = mode;
            ev.changed(what);
        }
    }

    fn leave(&mut self, ev: &mut EventCtx) {
        if self.mode != Mode::Free {
            self.mode = Mode::Free;
            ev.changed("left limit");
        }
    }
}

impl Block for Integrator {
    /// The state is in the unit its initial value or limits are written in (`x0 = "10
    /// mm"`), else in the input's unit times seconds (a power's integral: an energy).
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        let integral = inputs[IN.index()].and_then(|u| u.times(SignalUnit::of(Dim::TIME)));
        outputs[OUT.index()] = self.written_unit.or(integral);
    }
    fn ports(&self, spec: &BlockSpec) -> Ports {
        Ports::declared(spec).without(RESET, self.reset.is_some())
    }

    fn num_states(&self) -> usize {
        1
    }

    fn state_names(&self) -> Vec<String> {
        vec!["x".into()]
    }

    fn initial_states(&self, x0: &mut [f64]) {
        x0[0] = self.x0;
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = ctx.x[0];
    }

    fn outputs_are_states(&self) -> Option<Vec<usize>> {
        Some(vec![0])
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        dx[0] = match self.mode {
            Mode::Free => ctx.u[IN],
            Mode::AtUpper | Mode::AtLower => 0.0,
        };
    }

    fn num_zero_crossings(&self) -> usize {
        let limits = if self.limited { LIMIT_ZCS } else { 0 };
        limits + usize::from(self.reset.is_some())
    }

    fn zero_crossing_direction(&self, index: usize) -> Direction {
        if !self.limited || index >= LIMIT_ZCS {
            return self.reset.unwrap_or(Direction::Both);
        }
        match ZeroCrossing::nth(index) {
            ZC_REACH_UPPER | ZC_LEAVE_LOWER => Direction::Rising,
            _ => Direction::Falling,
        }
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        let name = if !self.limited || index >= LIMIT_ZCS { "reset" } else { LIMIT_ZC_NAMES[index] };
        Some(name.to_string())
    }

    /// Functions of modes other than the current one are held at a constant of the sign
    /// that does not trigger, so only the current mode's boundaries produce events.
    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        let (x, u) = (ctx.x[0], ctx.u[IN]);
        if self.limited {
            let free = self.mode == Mode::Free;
            z[ZC_REACH_UPPER] = if free { x - self.upper } else { -1.0 };
            z[ZC_REACH_LOWER] = if free { x - self.lower } else { 1.0 };
            z[ZC_LEAVE_UPPER] = if self.mode == Mode::AtUpper { u } else { 1.0 };
            z[ZC_LEAVE_LOWER] = if self.mode == Mode::AtLower { u } else { -1.0 };
        }
        if self.reset.is_some() {
            z[self.zc_reset()] = ctx.u[RESET];
        }
    }

    fn has_modes(&self) -> bool {
        self.limited || self.reset.is_some()
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        if self.reset_due(ev) {
            ev.x[0] = self.x0;
            self.mode = Mode::Free;
            ev.changed("reset");
            if self.limited {
                self.check_mode(ev);
            }
            return;
        }
        match ev.cause {
            EventCause::ZeroCrossing { index: ZC_REACH_UPPER, .. } if self.limited && self.mode == Mode::Free => {
                self.enter(ev, Mode::AtUpper);
            }
            EventCause::ZeroCrossing { index: ZC_REACH_LOWER, .. } if self.limited && self.mode == Mode::Free => {
                self.enter(ev, Mode::AtLower);
            }
            EventCause::ZeroCrossing { index: ZC_LEAVE_UPPER, .. } if self.mode == Mode::AtUpper => self.leave(ev),
            EventCause::ZeroCrossing { index: ZC_LEAVE_LOWER, .. } if self.mode == Mode::AtLower => self.leave(ev),
            _ if self.limited => self.check_mode(ev),
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ports::PortRole;
    use blocksim_engine::ModelErrorKind;

    fn build(params: &str) -> Box<dyn Block> {
        let Ok(b) = build_block(&TYPE, params) else { panic!("build failed: {params}") };
        b
    }

    fn deriv(b: &dyn Block, x: f64, u: &[f64]) -> f64 {
        let mut dx = [f64::NAN];
        b.derivatives(&Ctx { t: 0.0, x: &[x], u }, &mut dx);
        dx[0]
    }

    fn zcs(b: &dyn Block, x: f64, u: &[f64]) -> Vec<f64> {
        let mut z = vec![f64::NAN; b.num_zero_crossings()];
        b.zero_crossings(&Ctx { t: 0.0, x: &[x], u }, &mut z);
        z
    }

    /// Runs one event; returns (changed, state after, messages).
    fn event(b: &mut dyn Block, cause: EventCause, x: f64, u: &[f64]) -> (bool, f64, Vec<String>) {
        let mut msgs = Vec::new();
        let mut xs = [x];
        let mut ev = EventCtx::new(1.0, cause, &mut xs, u, &mut msgs);
        b.on_event(&mut ev);
        let changed = ev.has_changed();
        (changed, xs[0], msgs)
    }

    fn zc(index: ZeroCrossing, direction: Direction) -> EventCause {
        EventCause::ZeroCrossing { index, direction }
    }

    #[test]
    fn unlimited_integrates_input() {
        let b = build("x0 = 3");
        let mut x0 = [f64::NAN];
        b.initial_states(&mut x0);
        assert_eq!(x0[0], 3.0);
        assert_eq!(deriv(b.as_ref(), 3.0, &[-2.5]), -2.5);
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[7.0], u: &[100.0] }, &mut y);
        assert_eq!(y[0], 7.0);
        assert!(!b.has_modes());
        assert_eq!(b.num_zero_crossings(), 0);
        let ports = b.ports(&SPEC);
        assert_eq!(ports.inputs.len(), 2, "the reset input keeps its slot");
        assert!(!ports.inputs[IN.index()].feedthrough);
        assert_eq!(ports.inputs[RESET.index()].role, PortRole::Absent);
        assert!(!ports.inputs[RESET.index()].is_connectable());
        assert_eq!(b.state_names(), vec!["x".to_string()]);
    }

    #[test]
    fn reaches_upper_limit_clamps_and_holds() {
        let mut b = build("upper = 1\nlower = -1");
        assert!(b.has_modes());
        assert_eq!(b.num_zero_crossings(), 4);
        assert_eq!(b.zero_crossing_direction(ZC_REACH_UPPER.index()), Direction::Rising);
        assert_eq!(b.zero_crossing_direction(ZC_REACH_LOWER.index()), Direction::Falling);
        assert_eq!(b.zero_crossing_name(ZC_LEAVE_UPPER.index()).as_deref(), Some("leave_upper"));
        let z = zcs(b.as_ref(), 0.5, &[2.0]);
        assert_eq!(z[ZC_REACH_UPPER.index()], -0.5);
        assert_eq!(z[ZC_REACH_LOWER.index()], 1.5);
        assert_eq!(deriv(b.as_ref(), 0.5, &[2.0]), 2.0);

        let (changed, x, msgs) = event(b.as_mut(), zc(ZC_REACH_UPPER, Direction::Rising), 1.0 + 1e-12, &[2.0]);
        assert!(changed);
        assert_eq!(x, 1.0, "state clamped exactly to the limit");
        assert_eq!(msgs, vec!["at upper limit".to_string()]);
        assert_eq!(deriv(b.as_ref(), 1.0, &[2.0]), 0.0, "input pushes outward: held");
        assert_eq!(deriv(b.as_ref(), 1.0, &[-0.001]), 0.0, "mode fixed during a step");
        let (changed, _, _) = event(b.as_mut(), EventCause::ModeCheck, 1.0, &[2.0]);
        assert!(!changed, "ModeCheck agrees with the event");

        let z = zcs(b.as_ref(), 1.0, &[0.5]);
        assert_eq!(z[ZC_LEAVE_UPPER.index()], 0.5);
        assert!(
            z[ZC_REACH_UPPER.index()] < 0.0 && z[ZC_REACH_LOWER.index()] > 0.0 && z[ZC_LEAVE_LOWER.index()] < 0.0,
            "{z:?}"
        );
        let (changed, x, _) = event(b.as_mut(), zc(ZC_LEAVE_UPPER, Direction::Falling), 1.0, &[-1e-9]);
        assert!(changed);
        assert_eq!(x, 1.0);
        assert_eq!(deriv(b.as_ref(), 1.0, &[-0.5]), -0.5, "free again");
    }

    #[test]
    fn lower_limit_and_release_by_mode_check() {
        let mut b = build("upper = 1\nlower = -1\nx0 = -1");
        let (changed, x, msgs) = event(b.as_mut(), EventCause::ModeCheck, -1.0, &[-3.0]);
        assert!(changed, "starting at the limit with the input pushing out");
        assert_eq!(x, -1.0);
        assert_eq!(msgs, vec!["at lower limit".to_string()]);
        assert_eq!(deriv(b.as_ref(), -1.0, &[-3.0]), 0.0);
        assert_eq!(zcs(b.as_ref(), -1.0, &[-3.0])[ZC_LEAVE_LOWER.index()], -3.0);
        assert_eq!(b.zero_crossing_direction(ZC_LEAVE_LOWER.index()), Direction::Rising);
        let (changed, _, _) = event(b.as_mut(), EventCause::ModeCheck, -1.0, &[0.0]);
        assert!(!changed, "zero input does not release");
        let (changed, _, _) = event(b.as_mut(), EventCause::ModeCheck, -1.0, &[0.2]);
        assert!(changed);
        assert_eq!(deriv(b.as_ref(), -1.0, &[0.2]), 0.2);
    }

    #[test]
    fn mode_check_clamps_state_past_a_limit() {
        let mut b = build("upper = 1");
        let (changed, x, _) = event(b.as_mut(), EventCause::ModeCheck, 1.5, &[-1.0]);
        assert!(changed);
        assert_eq!(x, 1.0, "clamped, but free because the input points inward");
        assert_eq!(deriv(b.as_ref(), 1.0, &[-1.0]), -1.0);
        let (changed, x, _) = event(b.as_mut(), EventCause::ModeCheck, 0.5, &[1.0]);
        assert!(!changed);
        assert_eq!(x, 0.5);
    }

    #[test]
    fn reset_on_rising_edge() {
        let mut b = build("x0 = 0.25\nreset = \"rising\"\nupper = 1");
        let ports = b.ports(&SPEC);
        assert_eq!(ports.inputs.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(), ["in", "reset"]);
        assert!(ports.inputs.iter().all(|p| !p.feedthrough && p.is_connectable()));
        assert_eq!(b.num_zero_crossings(), 5);
        assert_eq!(b.zero_crossing_direction(4), Direction::Rising);
        assert_eq!(b.zero_crossing_name(4).as_deref(), Some("reset"));
        assert_eq!(zcs(b.as_ref(), 0.5, &[1.0, -0.3])[4], -0.3);

        event(b.as_mut(), zc(ZC_REACH_UPPER, Direction::Rising), 1.0, &[1.0, -1.0]);
        assert_eq!(deriv(b.as_ref(), 1.0, &[1.0, -1.0]), 0.0);
        let (changed, x, msgs) = event(b.as_mut(), zc(ZeroCrossing::nth(4), Direction::Rising), 1.0, &[1.0, 1e-9]);
        assert!(changed);
        assert_eq!(x, 0.25);
        assert_eq!(msgs, vec!["reset".to_string()]);
        assert_eq!(deriv(b.as_ref(), 0.25, &[1.0, 1.0]), 1.0, "free after the reset");
    }

    #[test]
    fn reset_without_limits() {
        let mut b = build("x0 = -2\nreset = \"either\"");
        assert_eq!(b.num_zero_crossings(), 1);
        assert_eq!(b.zero_crossing_direction(0), Direction::Both);
        assert_eq!(zcs(b.as_ref(), 5.0, &[0.0, 0.7]), vec![0.7]);
        let (changed, x, _) = event(b.as_mut(), zc(ZeroCrossing::nth(0), Direction::Falling), 5.0, &[0.0, -0.1]);
        assert!(changed);
        assert_eq!(x, -2.0);
        let b = build("reset = \"falling\"");
        assert_eq!(b.zero_crossing_direction(0), Direction::Falling);
    }

    #[test]
    fn reset_by_a_jump_at_an_event() {
        let mut b = build("x0 = 1\nreset = \"rising\"");
        assert!(b.has_modes(), "needs event iteration to see jumps of the reset input");
        let (changed, _, _) = event(b.as_mut(), EventCause::ModeCheck, 5.0, &[1.0, 1.0]);
        assert!(!changed, "the level at the start is recorded, not an edge");
        let (changed, _, _) = event(b.as_mut(), EventCause::ModeCheck, 5.0, &[1.0, 0.0]);
        assert!(!changed, "falling edge: no reset");
        let (changed, x, msgs) = event(b.as_mut(), EventCause::ModeCheck, 5.0, &[1.0, 1.0]);
        assert!(changed, "pulse high: rising edge");
        assert_eq!((x, msgs), (1.0, vec!["reset".to_string()]));
        let (changed, _, _) = event(b.as_mut(), EventCause::ModeCheck, 1.0, &[1.0, 1.0]);
        assert!(!changed, "no second reset while high");

        let mut b = build("reset = \"either\"");
        event(b.as_mut(), EventCause::ModeCheck, 5.0, &[0.0, 0.0]);
        assert!(event(b.as_mut(), EventCause::ModeCheck, 5.0, &[0.0, -2.0]).0, "0 -> -2 falls");
        assert!(event(b.as_mut(), EventCause::ModeCheck, 5.0, &[0.0, 3.0]).0, "-2 -> 3 rises");
    }

    #[test]
    fn located_reset_crossing_stopping_at_zero_resets_once() {
        let mut b = build("x0 = 2\nreset = \"falling\"");
        event(b.as_mut(), EventCause::ModeCheck, 3.0, &[0.0, 1.0]);
        let (changed, x, _) = event(b.as_mut(), zc(ZeroCrossing::nth(0), Direction::Falling), 3.0, &[0.0, 0.0]);
        assert!(changed);
        assert_eq!(x, 2.0);
        let (changed, _, _) = event(b.as_mut(), EventCause::ModeCheck, 3.0, &[0.0, 0.0]);
        assert!(!changed, "event iteration at the crossing instant sees no new edge");
        let (changed, _, _) = event(b.as_mut(), EventCause::ModeCheck, 3.0, &[0.0, -0.5]);
        assert!(!changed, "still the same side");
    }

    #[test]
    fn rejects_x0_outside_limits() {
        let Err(e) = build_block(&TYPE, "x0 = 2\nupper = 1") else { panic!("accepted x0 > upper") };
        assert_eq!(e.kind, ModelErrorKind::BadValue);
        assert!(e.message.contains("x0"), "{}", e.message);
        let Err(e) = build_block(&TYPE, "x0 = -2\nlower = -1") else { panic!("accepted x0 < lower") };
        assert!(e.message.contains("outside"), "{}", e.message);
    }

    #[test]
    fn rejects_crossed_limits_and_bad_reset() {
        let Err(e) = build_block(&TYPE, "upper = -1\nlower = 1") else { panic!("accepted lower > upper") };
        assert!(e.message.contains("above"), "{}", e.message);
        let Err(e) = build_block(&TYPE, "reset = \"up\"") else { panic!("accepted reset = up") };
        assert_eq!(e.kind, ModelErrorKind::BadValue);
        let Err(e) = build_block(&TYPE, "x0 = \"inf\"") else { panic!("accepted infinite x0") };
        assert_eq!(e.kind, ModelErrorKind::BadValue);
        assert!(e.message.contains("parameter `x0` of block `test` must be finite, not inf"), "{}", e.message);
        // Refused where it was written (line 1), before the limits are compared.
        assert!(e.location.as_deref().is_some_and(|l| l.contains(":1:")), "at {:?}", e.location);
    }
}
