//! `driver`: a PI driver that follows a speed trace with throttle and brake pedals.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec, Partials, Ports,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "driver",
    category: "control",
    summary: "Drive-cycle driver: PI on the speed error to throttle and brake (0..1) with a dead band",
    description: "\
e = target_speed - speed. Pedal demand d = Kp e + I, one signed signal: positive is throttle,
negative brake. With h = dead_band/2:
  throttle = min(max(d - h, 0), 1),   brake = min(max(-d - h, 0), 1)
so the two pedals are never pressed together and |d| <= h presses neither. The demand is
limited to d_s = min(max(d, -(1 + h)), 1 + h) (both pedals fully pressed at the ends) and the
integrator winds back by back-calculation: dI/dt = Ki e + (d_s - d)/Tt. The outputs are
continuous in the inputs and the state (kinks only), so the block has no events. For the seed
000 US06 cycle, feed target_speed from a from_file block (units = { speed_mph = \"mph\" }) and
speed from the vehicle model. Both inputs are direct feedthrough (through Kp); with Kp = 0 they
are not.",
    params: &[
        ParamSpec::optional(
            "Kp",
            ParamKind::Scalar(None),
            "0.5",
            "proportional gain (pedal per m/s, e.g. \"0.5 s/m\")",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional("Ki", ParamKind::Scalar(None), "0.1", "integral gain (pedal per m, e.g. \"0.1 1/m\")")
            .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "dead_band",
            ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
            "0.02",
            "width of the demand band around 0 where neither pedal is pressed; < 1",
        )
        .bounded(Bound::Between(0.0, 1.0)),
        ParamSpec::optional("Tt", ParamKind::Scalar(Some(Dim::TIME)), "1 s", "back-calculation time constant (s)")
            .bounded(Bound::Positive),
        ParamSpec::optional(
            "integral0",
            ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
            "0",
            "initial integrator value I(0) (pedal demand)",
        )
        .bounded(Bound::Finite),
    ],
    // Feedthrough as with the default Kp; none with Kp = 0 (see `ports`).
    inputs: &[
        PortDecl::input("target_speed", "the speed to follow").dim(Dim::SPEED).feedthrough(),
        PortDecl::input("speed", "the vehicle speed").dim(Dim::SPEED).feedthrough(),
    ],
    outputs: &[
        PortDecl::output("throttle", "throttle pedal 0..1").dim(Dim::DIMENSIONLESS),
        PortDecl::output("brake", "brake pedal 0..1").dim(Dim::DIMENSIONLESS),
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const TARGET: Input = Input::named(&SPEC, "target_speed");
const SPEED: Input = Input::named(&SPEC, "speed");
const THROTTLE: Output = Output::named(&SPEC, "throttle");
const BRAKE: Output = Output::named(&SPEC, "brake");

#[derive(Clone)]
struct Driver {
    kp: f64,
    ki: f64,
    half_band: f64,
    tt: f64,
    integral0: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let (kp, ki) = (ctx.scalar("Kp")?, ctx.scalar("Ki")?);
    // The bound is [0, 1]; the open end is the block's own.
    let dead_band = ctx.scalar("dead_band")?;
    if dead_band == 1.0 {
        return Err(ctx.error("dead_band", format!("the dead band must be in [0, 1), found {dead_band}")));
    }
    let tt = ctx.scalar("Tt")?;
    let integral0 = ctx.scalar("integral0")?;
    Ok(Box::new(Driver { kp, ki, half_band: dead_band / 2.0, tt, integral0 }))
}

impl Driver {
    fn demand(&self, ctx: &Ctx) -> f64 {
        self.kp * (ctx.u[TARGET] - ctx.u[SPEED]) + ctx.x[0]
    }

    fn limit(&self) -> f64 {
        1.0 + self.half_band
    }
}

/// Whether `v` lies strictly inside (lo, hi), where a clamp to [lo, hi] has slope 1.
fn inside(v: f64, lo: f64, hi: f64) -> bool {
    v > lo && v < hi
}

impl Block for Driver {
    /// The inputs reach the pedals only through Kp.
    fn ports(&self, spec: &BlockSpec) -> Ports {
        let feedthrough = self.kp != 0.0;
        Ports::declared(spec).with_feedthrough(TARGET, feedthrough).with_feedthrough(SPEED, feedthrough)
    }

    fn num_states(&self) -> usize {
        1
    }

    fn state_names(&self) -> Vec<String> {
        vec!["integral".into()]
    }

    fn initial_states(&self, x0: &mut [f64]) {
        x0[0] = self.integral0;
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let d = self.demand(ctx);
        y[THROTTLE] = (d - self.half_band).clamp(0.0, 1.0);
        y[BRAKE] = (-d - self.half_band).clamp(0.0, 1.0);
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        let d = self.demand(ctx);
        let limited = d.clamp(-self.limit(), self.limit());
        dx[0] = self.ki * (ctx.u[TARGET] - ctx.u[SPEED]) + (limited - d) / self.tt;
    }

    fn partials(&self, ctx: &Ctx, p: &mut Partials) -> bool {
        let d = self.demand(ctx);
        let h = self.half_band;
        let (ni, nx) = (p.n_inputs, p.n_states);
        // d(demand)/d(target, speed, integral) = (Kp, -Kp, 1).
        let slopes = [(THROTTLE, inside(d - h, 0.0, 1.0)), (BRAKE, inside(-d - h, 0.0, 1.0))];
        for (out, active) in slopes {
            if active {
                let sign = if out == THROTTLE { 1.0 } else { -1.0 };
                let row = out.index();
                p.dy_du[row * ni + TARGET.index()] = sign * self.kp;
                p.dy_du[row * ni + SPEED.index()] = -sign * self.kp;
                p.dy_dx[row * nx] = sign;
            }
        }
        let saturated = !inside(d, -self.limit(), self.limit());
        // dI/dt = Ki e + (sat(d) - d)/Tt: beyond the limit the second term has slope -1/Tt in d.
        let back = if saturated { -1.0 / self.tt } else { 0.0 };
        p.df_du[TARGET.index()] = self.ki + back * self.kp;
        p.df_du[SPEED.index()] = -self.ki - back * self.kp;
        p.df_dx[0] = back;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{build, build_error, outputs};
    use super::*;

    fn deriv(b: &dyn Block, x: f64, u: &[f64]) -> f64 {
        let mut dx = [f64::NAN];
        b.derivatives(&Ctx { t: 0.0, x: &[x], u }, &mut dx);
        dx[0]
    }

    #[test]
    fn pedals_with_dead_band() {
        let b = build(&TYPE, "Kp = 0.5\nKi = 0.1\ndead_band = 0.1");
        assert_eq!(b.state_names(), ["integral"]);
        // e = 1 m/s, I = 0.2: d = 0.7, throttle = 0.65.
        let y = outputs(&SPEC, b.as_ref(), 0.0, &[0.2], &[11.0, 10.0]);
        assert!((y[0] - 0.65).abs() < 1e-12 && y[1] == 0.0, "{y:?}");
        // |d| = 0.04 <= 0.05: neither pedal.
        assert_eq!(outputs(&SPEC, b.as_ref(), 0.0, &[0.04], &[10.0, 10.0]), [0.0, 0.0]);
        // d = -0.5 - 0.2 = -0.7: brake 0.65.
        let y = outputs(&SPEC, b.as_ref(), 0.0, &[-0.2], &[10.0, 11.0]);
        assert!(y[0] == 0.0 && (y[1] - 0.65).abs() < 1e-12, "{y:?}");
        assert_eq!(outputs(&SPEC, b.as_ref(), 0.0, &[0.0], &[30.0, 0.0]), [1.0, 0.0], "full throttle");
        assert!((deriv(b.as_ref(), 0.2, &[11.0, 10.0]) - 0.1).abs() < 1e-12);
        // d = 15 + 0 > 1.05: winds back by (1.05 - 15)/1.
        assert!((deriv(b.as_ref(), 0.0, &[30.0, 0.0]) - (3.0 + 1.05 - 15.0)).abs() < 1e-12);
    }

    #[test]
    fn partials_match_differences() {
        let b = build(&TYPE, "Kp = 0.5\nKi = 0.1\ndead_band = 0.1");
        for (x, u) in [(0.2, [11.0, 10.0]), (-0.2, [10.0, 11.0]), (0.0, [30.0, 0.0]), (0.01, [10.0, 10.0])] {
            let mut p = Partials::new(1, 2, 2);
            assert!(b.partials(&Ctx { t: 0.0, x: &[x], u: &u }, &mut p));
            let h = 1e-7;
            for j in 0..2 {
                let mut up = u;
                up[j] += h;
                let d = (deriv(b.as_ref(), x, &up) - deriv(b.as_ref(), x, &u)) / h;
                assert!((d - p.df_du[j]).abs() < 1e-6, "df/du{j} at {x} {u:?}");
                let (y1, y0) = (outputs(&SPEC, b.as_ref(), 0.0, &[x], &up), outputs(&SPEC, b.as_ref(), 0.0, &[x], &u));
                for i in 0..2 {
                    assert!(((y1[i] - y0[i]) / h - p.dy_du[i * 2 + j]).abs() < 1e-6, "dy{i}/du{j}");
                }
            }
            let d = (deriv(b.as_ref(), x + h, &u) - deriv(b.as_ref(), x, &u)) / h;
            assert!((d - p.df_dx[0]).abs() < 1e-6);
        }
    }

    #[test]
    fn rejects_bad_parameters() {
        let e = build_error(&TYPE, "Kp = -1");
        assert!(e.contains("parameter `Kp` of block `test` must be >= 0, not -1"), "{e}");
        assert!(build_error(&TYPE, "dead_band = 1").contains("dead band"));
        let e = build_error(&TYPE, "dead_band = -0.1");
        assert!(e.contains("parameter `dead_band` of block `test` must be in [0, 1], not -0.1"), "{e}");
        let e = build_error(&TYPE, "Tt = 0");
        assert!(e.contains("parameter `Tt` of block `test` must be > 0, not 0"), "{e}");
        let e = build_error(&TYPE, "integral0 = \"inf\"");
        assert!(e.contains("parameter `integral0` of block `test` must be finite, not inf"), "{e}");
        let b = build(&TYPE, "Kp = 0");
        assert!(b.ports(&SPEC).inputs.iter().all(|p| !p.feedthrough));
        let b = build(&TYPE, "Kp = 0.5");
        assert!(b.ports(&SPEC).inputs.iter().all(|p| p.feedthrough));
    }
}
