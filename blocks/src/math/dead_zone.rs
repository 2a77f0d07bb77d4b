//! `dead_zone`: zero output inside [start, end], offset input outside, with the region held as a mode.

use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing, ZeroCrossingDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Direction, EventCtx, ModelError, ParamKind, ParamSpec,
    SignalUnit,
};

use super::saturation::{next_region, Edges, Region};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "dead_zone",
    category: "math",
    summary: "Zero output inside a band around zero",
    description: "y = u - start if u < start, y = 0 if start <= u <= end, y = u - end if u > end.\n\
        Modes: below / dead / above, held while the solver integrates. Zero crossings: \
        z1 = u - end, z2 = u - start (both directions): z1 rising -> above, z1 falling -> dead, \
        z2 falling -> below, z2 rising -> dead. ModeCheck keeps the mode if u is consistent with \
        it and otherwise selects it from u (as `saturation`).",
    params: &[
        ParamSpec::required("start", ParamKind::Scalar(None), "lower edge of the dead band (unit of the input, SI)")
            .bounded(Bound::Finite),
        ParamSpec::required(
            "end",
            ParamKind::Scalar(None),
            "upper edge of the dead band (unit of the input, SI); >= start",
        )
        .bounded(Bound::Finite),
    ],
    inputs: &[PortDecl::input("in", "u").feedthrough()],
    outputs: &[PortDecl::output("out", "y = u - start below, 0 inside, u - end above (from the mode), in u's unit")],
    zero_crossings: &[
        ZeroCrossingDecl { name: "band_end", direction: Direction::Both, doc: "z1 = u - end" },
        ZeroCrossingDecl { name: "band_start", direction: Direction::Both, doc: "z2 = u - start" },
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN: Input = Input::named(&SPEC, "in");
const OUT: Output = Output::named(&SPEC, "out");
const ZC_END: ZeroCrossing = ZeroCrossing::named(&SPEC, "band_end");
const ZC_START: ZeroCrossing = ZeroCrossing::named(&SPEC, "band_start");

#[derive(Clone)]
struct DeadZone {
    start: f64,
    end: f64,
    mode: Region,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let (start, end) = (ctx.scalar("start")?, ctx.scalar("end")?);
    if start > end {
        return Err(ctx.error("start", format!("start {start} is above end {end}")));
    }
    Ok(Box::new(DeadZone { start, end, mode: Region::Inside }))
}

impl Block for DeadZone {
    /// The output is in the unit of the input.
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        outputs[OUT.index()] = crate::units::first_known(inputs);
    }
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = match self.mode {
            Region::Below => ctx.u[IN] - self.start,
            Region::Inside => 0.0,
            Region::Above => ctx.u[IN] - self.end,
        };
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        z[ZC_END] = ctx.u[IN] - self.end;
        z[ZC_START] = ctx.u[IN] - self.start;
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let edges = Edges { hi: ZC_END, lo: ZC_START };
        let mode = next_region(self.mode, ev.u[IN], self.start, self.end, ev.cause, edges);
        if mode != self.mode {
            self.mode = mode;
            ev.changed(match mode {
                Region::Below => "below dead band",
                Region::Inside => "in dead band",
                Region::Above => "above dead band",
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::{EventCause, ModelErrorKind};

    fn built(body: &str) -> Box<dyn Block> {
        build_block(&TYPE, body).unwrap_or_else(|e| panic!("{e}"))
    }

    fn out(b: &dyn Block, u: f64) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[u] }, &mut y);
        y[0]
    }

    fn event(b: &mut dyn Block, u: f64, cause: EventCause) -> bool {
        let mut msgs = Vec::new();
        let mut x = [];
        let u = [u];
        let mut ev = EventCtx::new(0.0, cause, &mut x, &u, &mut msgs);
        b.on_event(&mut ev);
        ev.has_changed()
    }

    #[test]
    fn values_in_each_mode() {
        let mut b = built("start = -0.5\nend = 1");
        assert!(!event(b.as_mut(), 0.3, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), 0.3), 0.0);
        assert_eq!(out(b.as_ref(), 1.2), 0.0, "dead mode holds within a step");
        assert!(event(b.as_mut(), 1.2, EventCause::ModeCheck));
        assert!((out(b.as_ref(), 3.0) - 2.0).abs() < 1e-15);
        assert!(event(b.as_mut(), -2.0, EventCause::ModeCheck));
        assert_eq!(out(b.as_ref(), -2.0), -1.5);
        assert!(!event(b.as_mut(), -2.0, EventCause::ModeCheck));
    }

    #[test]
    fn zero_crossings_and_directions() {
        let mut b = built("start = -0.5\nend = 1");
        assert_eq!(SPEC.zero_crossings.len(), 2);
        assert!(SPEC.zero_crossings.iter().all(|z| z.direction == Direction::Both));
        assert!(b.ports(&SPEC).inputs[IN.index()].feedthrough);
        let mut z = [f64::NAN; 2];
        b.zero_crossings(&Ctx { t: 0.0, x: &[], u: &[0.25] }, &mut z);
        assert_eq!((z[ZC_END], z[ZC_START]), (0.25 - 1.0, 0.25 + 0.5));
        let up = EventCause::ZeroCrossing { index: ZC_END, direction: Direction::Rising };
        assert!(event(b.as_mut(), 1.0, up));
        assert!((out(b.as_ref(), 1.5) - 0.5).abs() < 1e-15);
        let back = EventCause::ZeroCrossing { index: ZC_END, direction: Direction::Falling };
        assert!(event(b.as_mut(), 1.0, back));
        assert_eq!(out(b.as_ref(), 0.9), 0.0);
        let down = EventCause::ZeroCrossing { index: ZC_START, direction: Direction::Falling };
        assert!(event(b.as_mut(), -0.5, down));
        assert_eq!(out(b.as_ref(), -0.75), -0.25);
    }

    #[test]
    fn rejects_bad_band() {
        let Err(err) = build_block(&TYPE, "start = 1") else { panic!("built without end") };
        assert_eq!(err.kind, ModelErrorKind::MissingParameter);
        let Err(err) = build_block(&TYPE, "start = 1\nend = 0") else { panic!("accepted start > end") };
        assert!(err.message.contains("start"), "{}", err.message);
        let Err(err) = build_block(&TYPE, "start = 0\nend = \"inf\"") else { panic!("accepted an infinite edge") };
        assert!(err.message.contains("parameter `end` of block `test` must be finite, not inf"), "{}", err.message);
        // Refused where it was written: line 2.
        assert!(err.location.as_deref().is_some_and(|l| l.contains(":2:")), "at {:?}", err.location);
    }
}
