//! `phase_scheduler`: the phase of a timed sequence started by a trigger (seed 000's
//! controller switching 0.2, 0.4 and 1.1 s after a shift request).

use std::borrow::Cow;

use super::{reached, EdgeDetector, TRIGGER_CHOICES};
use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCtx, ModelError, ParamKind, ParamSpec,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "phase_scheduler",
    category: "control",
    summary: "Phase index of a timed sequence that a trigger starts (exact time events)",
    description: concat!(
        "\
A trigger edge at t_s starts a timer; with boundaries b_1 < b_2 < ... < b_n (times after the
trigger) the phase output is
  0      idle: no trigger yet
  1      t_s <= t < t_s + b_1
  k      t_s + b_(k-1) <= t < t_s + b_k
  n + 1  t >= t_s + b_n (the sequence is over)
and elapsed = t - t_s (0 while idle). Seed 000 (AMT controller switching, Fig. 8): boundaries =
[\"0.2 s\", \"0.4 s\", \"1.1 s\"] gives 1 slipping-opening, 2 synchronising, 3 go-to-slipping and
slipping-closing, 4 engaged again. Every boundary t_s + b_k is a time event (computed as that
sum, so it is exact to round-off), logged \"phase k\"; the trigger is logged \"triggered\". A new
trigger while a sequence runs restarts it at phase 1 (seed 000: the start time t_s is reset).
The phase is a mode: the trigger input is not direct feedthrough.
",
        trigger_doc!()
    ),
    params: &[
        ParamSpec::required(
            "boundaries",
            ParamKind::List(Some(Dim::TIME)),
            "phase boundaries after the trigger (s), strictly increasing, e.g. [\"0.2 s\", \"0.4 s\", \"1.1 s\"]",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "trigger",
            ParamKind::Text { choices: TRIGGER_CHOICES },
            "rising",
            "which edge of the input starts the sequence: rising, falling, either (of in > threshold) or change (any jump)",
        ),
        ParamSpec::optional(
            "threshold",
            ParamKind::Scalar(None),
            "0.5",
            "level for rising / falling / either (unit of the input)",
        )
        .bounded(Bound::Finite),
    ],
    inputs: &[PortDecl::input("trigger", "the shift request (a 0/1 pulse, a gear command, ...)")],
    outputs: &[
        PortDecl::output("phase", "0 idle, k in the k-th interval, n + 1 after the last boundary")
            .dim(Dim::DIMENSIONLESS),
        PortDecl::output("elapsed", "time since the last trigger; 0 while idle").dim(Dim::TIME),
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const TRIGGER: Input = Input::named(&SPEC, "trigger");
const PHASE: Output = Output::named(&SPEC, "phase");
const ELAPSED: Output = Output::named(&SPEC, "elapsed");
/// The trigger's zero crossing, when it has one (`change` has none, so the spec declares
/// none).
const ZC_TRIGGER: ZeroCrossing = ZeroCrossing::nth(0);

#[derive(Clone)]
struct PhaseScheduler {
    boundaries: Vec<f64>,
    edge: EdgeDetector,
    /// Time of the last trigger; NaN while idle.
    started: f64,
    phase: usize,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let boundaries = ctx.list("boundaries")?.to_vec();
    if boundaries.is_empty() {
        return Err(ctx.error("boundaries", "at least one boundary is needed, e.g. [\"0.2 s\"]"));
    }
    if let Some(i) = (1..boundaries.len()).find(|&i| boundaries[i] <= boundaries[i - 1]) {
        return Err(ctx.error(
            "boundaries",
            format!(
                "boundaries must be strictly increasing: boundaries[{i}] = {} s is not after boundaries[{}] = {} s",
                boundaries[i],
                i - 1,
                boundaries[i - 1]
            ),
        ));
    }
    let edge = EdgeDetector::from_params(ctx, "trigger", "threshold")?;
    Ok(Box::new(PhaseScheduler { boundaries, edge, started: f64::NAN, phase: 0 }))
}

impl PhaseScheduler {
    fn running(&self) -> bool {
        (1..=self.boundaries.len()).contains(&self.phase)
    }

    /// End of the current phase, while running.
    fn phase_end(&self) -> f64 {
        self.started + self.boundaries[self.phase - 1]
    }
}

impl Block for PhaseScheduler {
    fn mode_name(&self) -> Option<Cow<'_, str>> {
        // Asked at every mode check (each sample hit of a 1 ms controller): the common
        // names without an allocation.
        const NAMES: [&str; 8] =
            ["phase 0", "phase 1", "phase 2", "phase 3", "phase 4", "phase 5", "phase 6", "phase 7"];
        Some(match NAMES.get(self.phase) {
            Some(name) => Cow::Borrowed(name),
            None => Cow::Owned(format!("phase {}", self.phase)),
        })
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[PHASE] = self.phase as f64;
        y[ELAPSED] = if self.started.is_nan() { 0.0 } else { ctx.t - self.started };
    }

    fn num_zero_crossings(&self) -> usize {
        usize::from(self.edge.has_zero_crossing())
    }

    fn zero_crossing_direction(&self, _index: usize) -> Direction {
        self.edge.direction()
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        (index == ZC_TRIGGER.index() && self.edge.has_zero_crossing()).then(|| "trigger".to_string())
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        if self.edge.has_zero_crossing() {
            z[ZC_TRIGGER] = self.edge.zero_crossing(ctx.u[TRIGGER]);
        }
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        if self.edge.edge(ev, ZC_TRIGGER, ev.u[TRIGGER]) {
            self.started = ev.t;
            self.phase = 1;
            ev.changed("triggered: phase 1");
        }
        let before = self.phase;
        while self.running() && reached(self.phase_end(), ev.t) {
            self.phase += 1;
        }
        if self.phase != before {
            ev.changed(format!("phase {}", self.phase));
        }
    }

    fn next_time_event(&self, t: f64) -> Option<f64> {
        if !self.running() {
            return None;
        }
        // The current phase's end, or (should the loop ask from a later time) the next one.
        self.boundaries[self.phase - 1..].iter().map(|b| self.started + b).find(|&te| te > t)
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{build, build_error, event, outputs};
    use super::*;
    use blocksim_engine::EventCause;

    #[test]
    fn mode_names_count_the_phases() {
        for phase in 0..12 {
            let b = PhaseScheduler {
                boundaries: vec![1.0],
                edge: EdgeDetector {
                    trigger: super::super::Trigger::Rising,
                    threshold: 0.5,
                    last: None,
                    crossed: None,
                },
                started: f64::NAN,
                phase,
            };
            assert_eq!(b.mode_name().as_deref(), Some(format!("phase {phase}").as_str()));
        }
    }

    /// Drive the block from event to event as the loop does, with a trigger input that
    /// is 1 from `trigger_at` on; returns (time, phase after).
    fn run(b: &mut dyn Block, trigger_at: &[f64], t_end: f64) -> Vec<(f64, f64)> {
        let level = |t: f64| trigger_at.iter().filter(|&&tt| tt <= t).count() as f64 % 2.0;
        let mut t = 0.0;
        event(b, t, EventCause::ModeCheck, &mut [], &[level(t)]);
        let mut log = Vec::new();
        loop {
            let next_trigger = trigger_at.iter().copied().find(|&tt| tt > t);
            let te = [b.next_time_event(t), next_trigger].into_iter().flatten().fold(f64::INFINITY, f64::min);
            if te > t_end {
                return log;
            }
            let msgs = event(b, te, EventCause::TimeEvent, &mut [], &[level(te)]);
            let more = event(b, te, EventCause::ModeCheck, &mut [], &[level(te)]);
            if !msgs.is_empty() || !more.is_empty() {
                log.push((te, outputs(&SPEC, b, te, &[], &[level(te)])[0]));
            }
            t = te;
        }
    }

    #[test]
    fn seed_000_phases_after_a_trigger() {
        let mut b = build(&TYPE, "boundaries = [\"0.2 s\", \"0.4 s\", \"1.1 s\"]");
        assert!(!b.ports(&SPEC).inputs[TRIGGER.index()].feedthrough);
        assert_eq!(outputs(&SPEC, b.as_ref(), 0.0, &[], &[0.0]), [0.0, 0.0], "idle");
        let log = run(b.as_mut(), &[0.3], 5.0);
        let want = [(0.3, 1.0), (0.5, 2.0), (0.7, 3.0), (1.4, 4.0)];
        assert_eq!(log.len(), want.len(), "{log:?}");
        for ((t, phase), (wt, wp)) in log.iter().zip(want) {
            assert!((t - wt).abs() < 1e-15, "{log:?}");
            assert_eq!(*phase, wp);
        }
        assert!((outputs(&SPEC, b.as_ref(), 2.0, &[], &[1.0])[1] - 1.7).abs() < 1e-15, "elapsed");
        assert_eq!(b.next_time_event(2.0), None, "over");
    }

    #[test]
    fn retrigger_restarts_and_change_trigger() {
        let mut b = build(&TYPE, "boundaries = [1.0, 2.0]\ntrigger = \"change\"");
        assert_eq!(b.num_zero_crossings(), 0);
        // The input toggles at 1 and 2.5 (value changes both times).
        let log = run(b.as_mut(), &[1.0, 2.5], 10.0);
        let want = [(1.0, 1.0), (2.0, 2.0), (2.5, 1.0), (3.5, 2.0), (4.5, 3.0)];
        assert_eq!(log.len(), want.len(), "{log:?}");
        for ((t, phase), (wt, wp)) in log.iter().zip(want) {
            assert!((t - wt).abs() < 1e-15 && *phase == wp, "{log:?}");
        }
    }

    #[test]
    fn located_trigger_crossing() {
        let mut b = build(&TYPE, "boundaries = [0.5]\ntrigger = \"falling\"\nthreshold = 2");
        assert_eq!(b.zero_crossing_direction(0), Direction::Falling);
        assert_eq!(b.num_zero_crossings(), 1);
        assert_eq!(b.zero_crossing_name(ZC_TRIGGER.index()).as_deref(), Some("trigger"));
        let mut z = [f64::NAN];
        b.zero_crossings(&Ctx { t: 0.0, x: &[], u: &[3.0] }, &mut z);
        assert_eq!(z[0], 1.0);
        event(b.as_mut(), 0.0, EventCause::ModeCheck, &mut [], &[3.0]);
        let cause = EventCause::ZeroCrossing { index: ZC_TRIGGER, direction: Direction::Falling };
        assert_eq!(event(b.as_mut(), 0.25, cause, &mut [], &[2.0]), ["triggered: phase 1"]);
        assert_eq!(b.next_time_event(0.25), Some(0.75));
        assert!(event(b.as_mut(), 0.25, EventCause::ModeCheck, &mut [], &[2.0]).is_empty());
        assert_eq!(event(b.as_mut(), 0.75, EventCause::TimeEvent, &mut [], &[1.0]), ["phase 2"]);
    }

    #[test]
    fn rejects_bad_boundaries() {
        assert!(build_error(&TYPE, "boundaries = []").contains("at least one"));
        assert!(build_error(&TYPE, "boundaries = [0.2, 0.2]").contains("strictly increasing"));
        let e = build_error(&TYPE, "boundaries = [0, 1]");
        assert!(e.contains("every element of parameter `boundaries` of block `test` must be > 0, not 0"), "{e}");
        assert!(build_error(&TYPE, "boundaries = [\"1 m\"]").contains("time"));
        let e = build_error(&TYPE, "boundaries = [1]\nthreshold = \"inf\"");
        assert!(e.contains("parameter `threshold` of block `test` must be finite, not inf"), "{e}");
    }
}
