//! `pulse`: a periodic rectangular pulse train with exact edges.

use blocksim_engine::ports::{Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, EventCtx, ModelError, ParamKind, ParamSpec, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "pulse",
    category: "sources",
    summary: "A periodic rectangular pulse train",
    description: "Rising edges at t_k = delay + k*period (k = 0, 1, ...), falling edges at \
        t_k + duty*period. y = base + amplitude while high, y = base while low (and before delay).\n\
        Modes: high / low. Every edge is a time event, so the solver stops exactly on it and the \
        output is recorded on both sides; the output is computed from the mode. Event iteration \
        (ModeCheck) also sets the mode from t. duty = 0 never goes high; duty = 1 stays high \
        from delay on.",
    params: &[
        ParamSpec::optional(
            "amplitude",
            ParamKind::Scalar(None),
            "1",
            "height of the pulse above base (output unit, SI)",
        ),
        ParamSpec::required("period", ParamKind::Scalar(Some(Dim::TIME)), "pulse period (s)").bounded(Bound::Positive),
        ParamSpec::optional(
            "duty",
            ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
            "0.5",
            "fraction of the period spent high (\"50 %\" works)",
        )
        .bounded(Bound::Between(0.0, 1.0)),
        ParamSpec::optional("delay", ParamKind::Scalar(Some(Dim::TIME)), "0 s", "time of the first rising edge (s)")
            .bounded(Bound::Finite),
        ParamSpec::optional("base", ParamKind::Scalar(None), "0", "output while low (output unit, SI)"),
    ],
    outputs: &[PortDecl::output("out", "y = base + amplitude while high, base while low, in their unit")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const OUT: Output = Output::named(&SPEC, "out");

#[derive(Clone)]
struct Pulse {
    amplitude: f64,
    period: f64,
    duty: f64,
    /// duty * period (s).
    width: f64,
    delay: f64,
    base: f64,
    high: bool,
    /// The output's unit: that of the values as written.
    unit: SignalUnit,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let period = ctx.scalar("period")?;
    let duty = ctx.scalar("duty")?;
    let delay = ctx.scalar("delay")?;
    Ok(Box::new(Pulse {
        amplitude: ctx.scalar("amplitude")?,
        period,
        duty,
        width: duty * period,
        delay,
        base: ctx.scalar("base")?,
        high: false,
        unit: crate::units::of_values(ctx, &["amplitude", "base"])?,
    }))
}

impl Pulse {
    fn rise(&self, k: f64) -> f64 {
        self.delay + k * self.period
    }

    /// Index of the last rising edge at or before `t` (t >= delay), robust to rounding in
    /// the division so that `rise(k) <= t < rise(k + 1)` holds for the edge times used
    /// by the events.
    fn last_rise(&self, t: f64) -> f64 {
        let mut k = ((t - self.delay) / self.period).floor().max(0.0);
        if self.rise(k) > t && k > 0.0 {
            k -= 1.0;
        }
        if self.rise(k + 1.0) <= t {
            k += 1.0;
        }
        k
    }

    fn is_high(&self, t: f64) -> bool {
        if t < self.delay || self.duty == 0.0 {
            return false;
        }
        self.duty >= 1.0 || t < self.rise(self.last_rise(t)) + self.width
    }
}

impl Block for Pulse {
    /// The output is in the unit its values are written in.
    fn infer_units(&self, _inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = Some(self.unit);
    }
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, _ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = if self.high { self.base + self.amplitude } else { self.base };
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let high = self.is_high(ev.t);
        if high != self.high {
            self.high = high;
            ev.changed(if high { "pulse high" } else { "pulse low" });
        }
    }

    fn next_time_event(&self, t: f64) -> Option<f64> {
        if self.duty == 0.0 {
            return None;
        }
        if t < self.delay {
            return Some(self.delay);
        }
        if self.duty >= 1.0 {
            return None;
        }
        let k = self.last_rise(t);
        let fall = self.rise(k) + self.width;
        Some(if t < fall { fall } else { self.rise(k + 1.0) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;

    fn built(body: &str) -> Box<dyn Block> {
        build_block(&TYPE, body).unwrap_or_else(|e| panic!("{e}"))
    }
    use blocksim_engine::{EventCause, ModelErrorKind};

    fn out(b: &dyn Block, t: f64) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t, x: &[], u: &[] }, &mut y);
        y[0]
    }

    fn event(b: &mut dyn Block, t: f64, cause: EventCause) -> bool {
        let mut msgs = Vec::new();
        let mut x = [];
        let mut ev = EventCtx::new(t, cause, &mut x, &[], &mut msgs);
        b.on_event(&mut ev);
        ev.has_changed()
    }

    /// Drive the block from event to event as the loop does; returns (time, output after).
    fn run(b: &mut dyn Block, t0: f64, t_end: f64) -> Vec<(f64, f64)> {
        event(b, t0, EventCause::ModeCheck);
        let mut t = t0;
        let mut edges = Vec::new();
        while let Some(te) = b.next_time_event(t) {
            if te > t_end {
                break;
            }
            assert!(te > t, "next event {te} not after {t}");
            event(b, te, EventCause::TimeEvent);
            event(b, te, EventCause::ModeCheck);
            edges.push((te, out(b, te)));
            t = te;
        }
        edges
    }

    #[test]
    fn edges_are_exact_events() {
        let mut b = built("amplitude = 2\nperiod = 0.1\nduty = 0.25\ndelay = 0.05\nbase = 1");
        let edges = run(b.as_mut(), 0.0, 0.31);
        let want = [(0.05, 3.0), (0.075, 1.0), (0.15, 3.0), (0.175, 1.0), (0.25, 3.0), (0.275, 1.0)];
        assert_eq!(edges.len(), want.len(), "{edges:?}");
        for ((t, y), (wt, wy)) in edges.iter().zip(want) {
            assert!((t - wt).abs() < 1e-12, "{edges:?}");
            assert_eq!(*y, wy, "at {t}");
        }
    }

    #[test]
    fn output_from_mode_not_time() {
        let mut b = built("period = 1");
        event(b.as_mut(), 0.0, EventCause::ModeCheck);
        assert_eq!(out(b.as_ref(), 0.0), 1.0);
        assert_eq!(b.next_time_event(0.0), Some(0.5));
        // End of the step that reaches the falling edge: still high until the event.
        assert_eq!(out(b.as_ref(), 0.5), 1.0);
        assert!(event(b.as_mut(), 0.5, EventCause::TimeEvent));
        assert_eq!(out(b.as_ref(), 0.5), 0.0);
        assert_eq!(b.next_time_event(0.5), Some(1.0));
        assert!(!event(b.as_mut(), 0.7, EventCause::ModeCheck));
    }

    #[test]
    fn many_periods_no_drift() {
        let mut b = built("period = 0.001\nduty = 0.3");
        let edges = run(b.as_mut(), 0.0, 1.0 - 1e-9);
        assert_eq!(edges.len(), 1999, "one falling edge per period and rising edges at k*period, k >= 1");
        for (i, (t, y)) in edges.iter().enumerate() {
            let k = (i / 2) as f64 + if i % 2 == 0 { 0.0 } else { 1.0 };
            let want_t = if i % 2 == 0 { k * 0.001 + 0.0003 } else { k * 0.001 };
            assert!((t - want_t).abs() < 1e-12, "edge {i} at {t}, want {want_t}");
            assert_eq!(*y, if i % 2 == 0 { 0.0 } else { 1.0 });
        }
    }

    #[test]
    fn starts_mid_period() {
        let mut b = built("period = 2\nduty = 0.5");
        assert!(!event(b.as_mut(), 3.0, EventCause::ModeCheck), "t = 3 is in the low half of period 1");
        assert_eq!(b.next_time_event(3.0), Some(4.0));
        assert!(event(b.as_mut(), 4.5, EventCause::ModeCheck));
        assert_eq!(b.next_time_event(4.5), Some(5.0));
    }

    #[test]
    fn duty_extremes() {
        let mut never = built("period = 1\nduty = 0");
        assert!(!event(never.as_mut(), 0.0, EventCause::ModeCheck));
        assert_eq!(never.next_time_event(0.0), None);
        let mut always = built("period = 1\nduty = 1\ndelay = 0.5");
        assert!(!event(always.as_mut(), 0.0, EventCause::ModeCheck));
        assert_eq!(always.next_time_event(0.0), Some(0.5));
        assert!(event(always.as_mut(), 0.5, EventCause::TimeEvent));
        assert_eq!(always.next_time_event(0.5), None);
        assert!(!event(always.as_mut(), 7.0, EventCause::ModeCheck));
    }

    #[test]
    fn rejects_bad_period_and_duty() {
        let Err(err) = build_block(&TYPE, "") else { panic!("built without period") };
        assert_eq!(err.kind, ModelErrorKind::MissingParameter);
        for (body, value) in [("period = 0", "0"), ("period = -1", "-1"), ("period = \"inf\"", "inf")] {
            let Err(err) = build_block(&TYPE, body) else { panic!("accepted {body}") };
            assert_eq!(err.kind, ModelErrorKind::BadValue);
            let expected = format!("parameter `period` of block `test` must be > 0, not {value}");
            assert!(err.message.contains(&expected), "{}", err.message);
        }
        for (body, value) in [("period = 1\nduty = 1.5", "1.5"), ("period = 1\nduty = -0.1", "-0.1")] {
            let Err(err) = build_block(&TYPE, body) else { panic!("accepted {body}") };
            let expected = format!("parameter `duty` of block `test` must be in [0, 1], not {value}");
            assert!(err.message.contains(&expected), "{}", err.message);
            // Refused where it was written: line 2.
            assert!(err.location.as_deref().is_some_and(|l| l.contains(":2:")), "at {:?}", err.location);
        }
        let Err(err) = build_block(&TYPE, "period = 1\ndelay = \"-inf\"") else { panic!("accepted delay = -inf") };
        assert!(err.message.contains("parameter `delay` of block `test` must be finite, not -inf"), "{}", err.message);
    }

    #[test]
    fn quantities_with_units() {
        let mut b = built("period = \"20 ms\"\nduty = \"25 %\"\ndelay = \"5 ms\"");
        assert!(!event(b.as_mut(), 0.0, EventCause::ModeCheck));
        assert_eq!(b.next_time_event(0.0), Some(0.005));
        event(b.as_mut(), 0.005, EventCause::TimeEvent);
        let fall = b.next_time_event(0.005).unwrap_or(f64::NAN);
        assert!((fall - 0.010).abs() < 1e-15, "{fall}");
        let Err(err) = build_block(&TYPE, "period = \"1 m\"") else { panic!("accepted a length as period") };
        assert_eq!(err.kind, ModelErrorKind::Dimension);
    }
}
