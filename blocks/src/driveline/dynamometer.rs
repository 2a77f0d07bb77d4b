//! `dynamometer`: a speed-controlled absorber with limited torque, as on a test bench.

use blocksim_engine::mechanics::{FlangeDecl, Mechanics};
use blocksim_engine::ports::{Flange, FlangeSpec, Input, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "dynamometer",
    category: "driveline",
    summary: "Dynamometer: a PI speed controller with a torque limit that loads a shaft to a speed set-point",
    description: "A PI speed controller on the shaft at `flange` applies the torque T = clamp(T_c, -T_max, \
        T_max), T_c = K_p e + z, e = w_ref - w, with the integral state z (N m) and back-calculation \
        anti-windup: dz/dt = K_i e + (T - T_c) / T_t, T_t = K_p / K_i unless given. T, min and max are \
        continuous, so there are no events. The measured (absorbed) torque is -T, the absorbed \
        power -T w.\n\
        Why a controller and not a rigid speed coupling (`speed_source`): a test-bench \
        dynamometer is a speed-controlled absorber of finite torque and bandwidth (seed 004, \
        section 3.2: held at 1100 rpm engine speed while the output torque is measured, eq. 15); a \
        rigid coupling would hold any speed with any torque, hiding the driveline's own dynamics \
        and an overload (a set-point the engine cannot be held at). At steady state the integral \
        action removes the speed error, so the mean measured torque is the driveline's output \
        torque. Optional own inertia J on the flange.",
    params: &[
        ParamSpec::required(
            "K_p",
            ParamKind::Scalar(Some(Dim::TORSIONAL_DAMPING)),
            "proportional gain (N m per rad/s)",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "K_i",
            ParamKind::Scalar(Some(Dim::TORSIONAL_STIFFNESS)),
            "0 N*m/rad",
            "integral gain (N m per rad of speed error integrated)",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional("T_max", ParamKind::Scalar(Some(Dim::TORQUE)), "inf", "torque limit, > 0"),
        ParamSpec::omittable(
            "T_t",
            ParamKind::Scalar(Some(Dim::TIME)),
            "anti-windup tracking time constant; left out or 0: K_p / K_i",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional("T0", ParamKind::Scalar(Some(Dim::TORQUE)), "0 N*m", "initial integral torque z(0)")
            .bounded(Bound::Finite),
        ParamSpec::optional("J", ParamKind::Scalar(Some(Dim::INERTIA)), "0 kg*m^2", "own inertia on the flange")
            .bounded(Bound::NonNegative),
        ParamSpec::omittable(
            "w0",
            ParamKind::Scalar(Some(Dim::ANGULAR_SPEED)),
            "initial speed of the flange's shaft, if given (with J > 0 it otherwise starts at rest)",
        )
        .bounded(Bound::Finite),
    ],
    inputs: &[PortDecl::input("w_ref", "speed set-point").dim(Dim::ANGULAR_SPEED).feedthrough()],
    outputs: &[
        PortDecl::output("torque", "torque the dynamometer applies to the shaft T").dim(Dim::TORQUE),
        PortDecl::output("load_torque", "measured (absorbed) torque -T").dim(Dim::TORQUE),
        PortDecl::output("power", "absorbed power -T w").dim(Dim::POWER),
        PortDecl::output("speed", "shaft speed w").dim(Dim::ANGULAR_SPEED),
    ],
    flanges: &[FlangeSpec { name: "flange", doc: "the shaft it drives or absorbs" }],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const W_REF: Input = Input::named(&SPEC, "w_ref");
const TORQUE: Output = Output::named(&SPEC, "torque");
const LOAD_TORQUE: Output = Output::named(&SPEC, "load_torque");
const POWER: Output = Output::named(&SPEC, "power");
const SPEED: Output = Output::named(&SPEC, "speed");
const FLANGE: Flange = Flange::named(&SPEC, "flange");

#[derive(Clone)]
struct Dynamometer {
    mechanics: Mechanics,
    proportional: f64,
    integral: f64,
    torque_limit: f64,
    tracking_s: f64,
    initial_torque: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let proportional = ctx.scalar("K_p")?;
    let integral = ctx.scalar("K_i")?;
    let torque_limit = ctx.scalar("T_max")?;
    if torque_limit.is_nan() || torque_limit <= 0.0 {
        return Err(ctx.error("T_max", format!("the torque limit must be positive, not {torque_limit} N m")));
    }
    let mut tracking_s = ctx.optional_scalar("T_t")?.unwrap_or(0.0);
    if tracking_s == 0.0 && integral > 0.0 {
        tracking_s = proportional / integral;
    }
    let initial_torque = ctx.scalar("T0")?;
    let inertia = ctx.scalar("J")?;
    let flange = FlangeDecl {
        inertia_kg_m2: inertia,
        initial_speed_rad_s: ctx.optional_scalar("w0")?,
        ..FlangeDecl::new(FLANGE)
    };
    let mechanics = Mechanics { flanges: vec![flange], couplings: Vec::new(), same_shaft: Vec::new() };
    Ok(Box::new(Dynamometer { mechanics, proportional, integral, torque_limit, tracking_s, initial_torque }))
}

impl Dynamometer {
    fn has_integral(&self) -> bool {
        self.integral > 0.0
    }

    /// Speed error, commanded and applied torque.
    fn control(&self, ctx: &Ctx) -> (f64, f64, f64) {
        let error = ctx.u[W_REF] - ctx.u[FLANGE.speed()];
        let integral = if self.has_integral() { ctx.x[0] } else { 0.0 };
        let command = self.proportional * error + integral;
        (error, command, command.clamp(-self.torque_limit, self.torque_limit))
    }
}

impl Block for Dynamometer {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn num_states(&self) -> usize {
        usize::from(self.has_integral())
    }

    fn state_names(&self) -> Vec<String> {
        if self.has_integral() {
            vec!["integral_torque".into()]
        } else {
            Vec::new()
        }
    }

    fn initial_states(&self, x0: &mut [f64]) {
        if self.has_integral() {
            x0[0] = self.initial_torque;
        }
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let (_, _, torque) = self.control(ctx);
        let w = ctx.u[FLANGE.speed()];
        y[TORQUE] = torque;
        y[LOAD_TORQUE] = -torque;
        y[POWER] = -torque * w;
        y[SPEED] = w;
        y[FLANGE.torque()] = torque;
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        if self.has_integral() {
            let (error, command, torque) = self.control(ctx);
            dx[0] = self.integral * error + (torque - command) / self.tracking_s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::run;

    fn last(mem: &blocksim_engine::MemorySink, name: &str) -> f64 {
        mem.rows.last().unwrap()[mem.column(name).unwrap_or_else(|| panic!("no {name}"))]
    }

    const BENCH: &str = r#"
        [simulation]
        stop_time = "5 s"
        solver = { method = "dopri5", rtol = 1e-9, atol = 1e-10 }
        output = { step = "10 ms" }
        [blocks.shaft]
        type = "inertia"
        J = "2 kg*m^2"
        w0 = "150 rad/s"
        [blocks.drive]
        type = "torque_source"
        [blocks.torque]
        type = "constant"
        value = "800 N*m"
        [blocks.dyno]
        type = "dynamometer"
        K_p = "200 N*m*s/rad"
        K_i = "2000 N*m/rad"
        T_max = "TMAX"
        [blocks.set_point]
        type = "constant"
        value = "115 rad/s"
        [connections]
        c = ["drive.flange -- shaft.flange_a", "shaft.flange_b -- dyno.flange", "torque.out -> drive.tau",
             "set_point.out -> dyno.w_ref"]
    "#;

    #[test]
    fn holds_the_set_point_and_measures_the_drive_torque() {
        let (mem, _) = run(&BENCH.replace("TMAX", "5000 N*m"));
        assert!((last(&mem, "dyno.speed") - 115.0).abs() < 1e-6, "speed {}", last(&mem, "dyno.speed"));
        assert!((last(&mem, "dyno.load_torque") - 800.0).abs() < 1e-4, "torque {}", last(&mem, "dyno.load_torque"));
        assert!((last(&mem, "dyno.power") - 800.0 * 115.0).abs() < 1e-1);
    }

    #[test]
    fn an_overload_saturates_without_windup() {
        // 600 N m cannot hold 800 N m: the shaft accelerates at (800 - 600)/2 rad/s^2, the
        // dynamometer stays at its limit, and its integral state does not run away.
        let (mem, _) = run(&BENCH.replace("TMAX", "600 N*m"));
        assert!((last(&mem, "dyno.load_torque") - 600.0).abs() < 1e-9);
        let w = mem.series("dyno.speed").unwrap();
        let slope = (w[w.len() - 1] - w[w.len() - 101]) / 1.0;
        assert!((slope - 100.0).abs() < 1e-6, "acceleration {slope}");
    }
}
