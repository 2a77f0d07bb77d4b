//! `vehicle`: the vehicle as seen by the wheel shaft: its mass as inertia, road load and
//! brakes, with an exact standstill.

use std::borrow::Cow;

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, Mechanics};
use blocksim_engine::ports::{
    Coupling, CouplingSpec, Flange, FlangeSpec, Input, Output, PortDecl, ZeroCrossing, ZeroCrossingDecl,
};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCause, EventCtx, ModelError, ParamKind,
    ParamSpec, Ports, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "vehicle",
    category: "driveline",
    summary: "Vehicle longitudinal dynamics on the wheel shaft: mass, road load, brakes, standstill",
    description: "Flange `wheel`: the wheel (drive) shaft, speed w, vehicle speed v = r w. The vehicle \
        mass appears on it as the inertia m r^2 + J_wheel.\n\
        Road load (seed 003, eq. 30): T_v = r (m g sin(theta) + K_rr m g cos(theta) + rho C_d A v^2 / \
        2), theta the road gradient angle (uphill positive; the parameter `grade`, or the `grade` \
        input with grade_input = true). The gradient term acts in every mode; the aerodynamic term \
        opposes the motion as rho C_d A v |v| / 2 (continuous); rolling resistance and the brake \
        torque T_b (input, >= 0, negative values count as 0) are friction: while rolling their \
        direction comes from the mode (forward / backward), fixed at the event that started the \
        motion, never from sign(w).\n\
        Modes: rolling forward, rolling backward, stopped. Stopped is a rigid coupling w = 0 to the \
        ground (as `fixed`): the network gives the torque lambda it takes to hold the shaft (the \
        drive torque plus the gradient torque), output as hold_torque. Events: stopping when w \
        reaches zero (then event iteration checks the holding capacity); moving off when the \
        static resistance T_b + r K_rr m g cos(theta) falls below |lambda| (zero crossing of their \
        difference), in the direction of lambda. Outputs: v, distance (a state, the integral of \
        v), the road load force (gradient + rolling + aerodynamic, positive against forward \
        motion; only the gradient force while stopped, where the rolling resistance is part of \
        the hold), and the power dissipated by brake, rolling resistance and drag.",
    params: &[
        ParamSpec::required("r", ParamKind::Scalar(Some(Dim::LENGTH)), "wheel (rolling) radius")
            .bounded(Bound::Positive),
        ParamSpec::required("m", ParamKind::Scalar(Some(Dim::MASS)), "vehicle mass").bounded(Bound::Positive),
        ParamSpec::optional(
            "J_wheel",
            ParamKind::Scalar(Some(Dim::INERTIA)),
            "0 kg*m^2",
            "inertia of the wheels and axle on the wheel shaft",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "K_rr",
            ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
            "0.01",
            "rolling resistance coefficient",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional("C_d", ParamKind::Scalar(Some(Dim::DIMENSIONLESS)), "0", "aerodynamic drag coefficient")
            .bounded(Bound::NonNegative),
        ParamSpec::optional("A", ParamKind::Scalar(Some(Dim::AREA)), "0 m^2", "frontal area")
            .bounded(Bound::NonNegative),
        ParamSpec::optional("rho", ParamKind::Scalar(Some(Dim::DENSITY)), "1.2 kg/m^3", "air density")
            .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "g",
            ParamKind::Scalar(Some(Dim::ACCELERATION)),
            "9.81 m/s^2",
            "gravitational acceleration",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "grade",
            ParamKind::Scalar(Some(Dim::ANGLE)),
            "0 rad",
            "road gradient angle theta (uphill positive), without grade_input",
        ),
        ParamSpec::optional("grade_input", ParamKind::Bool, "false", "take theta from the `grade` input"),
        ParamSpec::omittable("v0", ParamKind::Scalar(Some(Dim::SPEED)), "initial vehicle speed").bounded(Bound::Finite),
    ],
    inputs: &[
        PortDecl::input("brake", "brake torque on the wheel shaft T_b, >= 0").dim(Dim::TORQUE).feedthrough(),
        PortDecl::input("grade", "road gradient angle theta (rad), only with grade_input = true")
            .unit(SignalUnit::RADIAN)
            .feedthrough()
            .optional(),
    ],
    outputs: &[
        PortDecl::output("speed", "vehicle speed v = r w").dim(Dim::SPEED),
        PortDecl::output("distance", "distance travelled, the integral of v").dim(Dim::LENGTH),
        PortDecl::output("road_load", "road load force").dim(Dim::FORCE),
        PortDecl::output("mode", "1 rolling forward, 0 stopped, -1 rolling backward").unit(SignalUnit::NUMBER),
        PortDecl::output("hold_torque", "torque lambda the standstill holds; 0 while rolling")
            .dim(Dim::TORQUE)
            .stage(1),
        PortDecl::output("power_loss", "power dissipated by brake, rolling resistance and drag").dim(Dim::POWER),
    ],
    flanges: &[FlangeSpec { name: "wheel", doc: "the driven wheels' shaft" }],
    couplings: &[CouplingSpec { name: "standstill", doc: "w = 0 while stopped" }],
    zero_crossings: &[
        ZeroCrossingDecl { name: "stop", direction: Direction::Falling, doc: "rolling: the wheel speed reaches zero" },
        ZeroCrossingDecl {
            name: "move_off",
            direction: Direction::Falling,
            doc: "stopped: the held torque exceeds what brake and rolling resistance can hold",
        },
    ],
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Stopped,
    /// Rolling with w of this sign (+1 or -1).
    Rolling(f64),
}

const BRAKE: Input = Input::named(&SPEC, "brake");
const GRADE: Input = Input::named(&SPEC, "grade");
const SPEED: Output = Output::named(&SPEC, "speed");
const DISTANCE: Output = Output::named(&SPEC, "distance");
const ROAD_LOAD: Output = Output::named(&SPEC, "road_load");
const MODE: Output = Output::named(&SPEC, "mode");
const HOLD_TORQUE: Output = Output::named(&SPEC, "hold_torque");
const POWER_LOSS: Output = Output::named(&SPEC, "power_loss");
const WHEEL: Flange = Flange::named(&SPEC, "wheel");
const STANDSTILL: Coupling = Coupling::named(&SPEC, "standstill");
const ZC_STOP: ZeroCrossing = ZeroCrossing::named(&SPEC, "stop");
const ZC_MOVE_OFF: ZeroCrossing = ZeroCrossing::named(&SPEC, "move_off");

#[derive(Clone)]
struct Vehicle {
    mechanics: Mechanics,
    radius_m: f64,
    mass_kg: f64,
    rolling_coefficient: f64,
    /// rho C_d A / 2 (kg/m).
    drag_factor: f64,
    gravity: f64,
    /// sin and cos of the `grade` parameter, computed once.
    grade_sin_cos: (f64, f64),
    grade_input: bool,
    mode: Mode,
    /// When it last moved off: it does not stop again at that instant.
    moved_off_at: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let radius_m = ctx.scalar("r")?;
    let mass_kg = ctx.scalar("m")?;
    let wheel_inertia = ctx.scalar("J_wheel")?;
    let rolling_coefficient = ctx.scalar("K_rr")?;
    let drag = ctx.scalar("C_d")?;
    let area = ctx.scalar("A")?;
    let density = ctx.scalar("rho")?;
    let gravity = ctx.scalar("g")?;
    let grade_rad = ctx.scalar("grade")?;
    if grade_rad.is_nan() || grade_rad.abs() >= std::f64::consts::FRAC_PI_2 {
        return Err(ctx.error("grade", format!("the gradient angle must lie within +-90 deg, not {grade_rad} rad")));
    }
    let grade_input = ctx.boolean("grade_input")?;
    if grade_input && ctx.is_set("grade") {
        return Err(
            ctx.error("grade", "with grade_input = true the gradient comes from the `grade` input: drop the parameter")
        );
    }
    let v0 = ctx.optional_scalar("v0")?;
    let wheel = FlangeDecl {
        inertia_kg_m2: mass_kg * radius_m * radius_m + wheel_inertia,
        initial_speed_rad_s: v0.map(|v0| v0 / radius_m),
        ..FlangeDecl::new(WHEEL)
    };
    let v0 = v0.unwrap_or(0.0);
    let mode = if v0 > 0.0 {
        Mode::Rolling(1.0)
    } else if v0 < 0.0 {
        Mode::Rolling(-1.0)
    } else {
        Mode::Stopped
    };
    let mechanics = Mechanics {
        flanges: vec![wheel],
        couplings: vec![CouplingDecl {
            engaged_at_start: mode == Mode::Stopped,
            switchable: true,
            ..CouplingDecl::between(STANDSTILL, CouplingKind::Velocity, WHEEL, None, 1.0)
        }],
        same_shaft: Vec::new(),
    };
    Ok(Box::new(Vehicle {
        mechanics,
        radius_m,
        mass_kg,
        rolling_coefficient,
        drag_factor: density * drag * area / 2.0,
        gravity,
        grade_sin_cos: grade_rad.sin_cos(),
        grade_input,
        mode,
        moved_off_at: f64::NAN,
    }))
}

fn sign_of(v: f64) -> f64 {
    if v < 0.0 {
        -1.0
    } else {
        1.0
    }
}

/// The forces of seed 003 eq. 30 at one instant.
struct RoadLoad {
    gradient_n: f64,
    /// Magnitude of the rolling resistance.
    rolling_n: f64,
    /// Signed against the motion: positive while moving forward.
    aerodynamic_n: f64,
}

impl Vehicle {
    fn brake(&self, u: &[f64]) -> f64 {
        u[BRAKE].max(0.0)
    }

    fn speed(&self, u: &[f64]) -> f64 {
        u[WHEEL.speed()]
    }

    fn road_load(&self, u: &[f64]) -> RoadLoad {
        let (sin, cos) = if self.grade_input { u[GRADE].sin_cos() } else { self.grade_sin_cos };
        let weight = self.mass_kg * self.gravity;
        let v = self.speed(u) * self.radius_m;
        RoadLoad {
            gradient_n: weight * sin,
            rolling_n: self.rolling_coefficient * weight * cos,
            aerodynamic_n: self.drag_factor * v * v.abs(),
        }
    }

    /// Brake and rolling resistance torque that can hold the vehicle at rest.
    fn static_resistance(&self, u: &[f64]) -> f64 {
        self.brake(u) + self.radius_m * self.road_load(u).rolling_n
    }

    fn hold_torque(&self, u: &[f64]) -> f64 {
        u[STANDSTILL.torque()]
    }

    fn consistent_mode(&self, t: f64, u: &[f64]) -> Mode {
        let hold = self.hold_torque(u);
        match self.mode {
            Mode::Stopped if hold.abs() > self.static_resistance(u) => Mode::Rolling(sign_of(hold)),
            Mode::Rolling(dir) if dir * self.speed(u) <= 0.0 && self.moved_off_at != t => Mode::Stopped,
            m => m,
        }
    }
}

impl Block for Vehicle {
    fn mode_name(&self) -> Option<Cow<'_, str>> {
        Some(
            match self.mode {
                Mode::Stopped => "stopped",
                Mode::Rolling(dir) if dir > 0.0 => "rolling forward",
                Mode::Rolling(_) => "rolling backward",
            }
            .into(),
        )
    }

    fn ports(&self, spec: &BlockSpec) -> Ports {
        Ports::declared(spec).without(GRADE, self.grade_input)
    }

    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn num_states(&self) -> usize {
        1
    }

    fn state_names(&self) -> Vec<String> {
        vec!["distance".into()]
    }

    fn output_reads(&self, ports: &Ports) -> Option<Vec<Vec<usize>>> {
        // A driver reads the speed and brakes: the brake reaches the wheel torque and the
        // losses, not the speed, so the two close no algebraic loop.
        let speed: &[Input] = &[WHEEL.speed()];
        Some(ports.output_reads(&[(SPEED, speed), (DISTANCE, &[]), (ROAD_LOAD, &[WHEEL.speed(), GRADE]), (MODE, &[])]))
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let w = self.speed(ctx.u);
        let load = self.road_load(ctx.u);
        let r = self.radius_m;
        let (torque, road_load, mode, hold, loss) = match self.mode {
            Mode::Rolling(dir) => {
                let friction = self.brake(ctx.u) + r * load.rolling_n;
                (
                    -dir * friction - r * (load.gradient_n + load.aerodynamic_n),
                    load.gradient_n + dir * load.rolling_n + load.aerodynamic_n,
                    dir,
                    0.0,
                    friction * w.abs() + load.aerodynamic_n * w * r,
                )
            }
            Mode::Stopped => (-r * load.gradient_n, load.gradient_n, 0.0, self.hold_torque(ctx.u), 0.0),
        };
        y[SPEED] = w * r;
        y[DISTANCE] = ctx.x[0];
        y[ROAD_LOAD] = road_load;
        y[MODE] = mode;
        y[HOLD_TORQUE] = hold;
        y[POWER_LOSS] = loss;
        y[WHEEL.torque()] = torque;
        let state = CouplingState::engaged_if(self.mode == Mode::Stopped);
        STANDSTILL.set_state(y, state);
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        dx[0] = self.speed(ctx.u) * self.radius_m;
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        // Functions that do not apply in the current mode are held at a constant, so that
        // round-off around a held standstill raises no events.
        z[ZC_STOP] = match self.mode {
            Mode::Rolling(dir) => dir * self.speed(ctx.u),
            Mode::Stopped => 1.0,
        };
        z[ZC_MOVE_OFF] = match self.mode {
            Mode::Stopped => self.static_resistance(ctx.u) - self.hold_torque(ctx.u).abs(),
            Mode::Rolling(_) => 1.0,
        };
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let next = match ev.cause {
            EventCause::ZeroCrossing { index: ZC_STOP, .. } => Mode::Stopped,
            EventCause::ZeroCrossing { index: ZC_MOVE_OFF, .. } => Mode::Rolling(sign_of(self.hold_torque(ev.u))),
            _ => self.consistent_mode(ev.t, ev.u),
        };
        if next == self.mode {
            return;
        }
        let message = match next {
            Mode::Stopped => format!("stopped (speed {:.3e} m/s)", self.speed(ev.u) * self.radius_m),
            Mode::Rolling(dir) => {
                self.moved_off_at = ev.t;
                format!(
                    "moves off {}: |hold torque| {:.6} N m > brake + rolling resistance {:.6} N m",
                    if dir > 0.0 { "forward" } else { "backward" },
                    self.hold_torque(ev.u).abs(),
                    self.static_resistance(ev.u)
                )
            }
        };
        self.mode = next;
        ev.changed(message);
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{assert_output_reads_hold, full_ports, run};
    use super::*;
    use blocksim_engine::library::build_block;

    #[test]
    fn outputs_read_what_they_declare_rolling_either_way_and_stopped() {
        for (v0, grade) in [("20 m/s", "false"), ("-3 m/s", "true"), ("0 m/s", "false"), ("0 m/s", "true")] {
            let params = format!(
                "r = \"0.3 m\"\nm = \"1400 kg\"\nC_d = 0.3\nA = \"2 m^2\"\nv0 = \"{v0}\"\ngrade_input = {grade}"
            );
            let block = build_block(&TYPE, &params).unwrap_or_else(|e| panic!("{}", e.message));
            let mut u = vec![0.0; full_ports(block.as_ref(), &SPEC).inputs.len()];
            u[BRAKE] = 300.0;
            u[GRADE] = 0.05;
            u[WHEEL.speed()] = 12.0;
            u[STANDSTILL.torque()] = 40.0;
            assert_output_reads_hold(block.as_ref(), &SPEC, &[5.0], &u);
        }
    }

    const G: f64 = 9.81;

    fn last(mem: &blocksim_engine::MemorySink, name: &str) -> f64 {
        mem.rows.last().unwrap()[mem.column(name).unwrap_or_else(|| panic!("no {name}"))]
    }

    #[test]
    fn rolling_resistance_alone_decelerates_uniformly_and_stops_for_good() {
        // m v' = -K_rr m g (J_wheel = 0): stops at t = v0 / (K_rr g), after v0^2 / (2 K_rr g).
        let (mem, events) = run(r#"
            [simulation]
            stop_time = "60 s"
            solver = { method = "dopri5", rtol = 1e-10, atol = 1e-12 }
            output = { step = "100 ms" }
            [blocks.car]
            type = "vehicle"
            r = "0.3 m"
            m = "1200 kg"
            K_rr = 0.015
            v0 = "5 m/s"
            [blocks.no_brake]
            type = "constant"
            value = "0 N*m"
            [connections]
            c = ["no_brake.out -> car.brake"]
        "#);
        let t_stop = 5.0 / (0.015 * G);
        let stops: Vec<_> = events.iter().filter(|e| e.message.starts_with("stopped")).collect();
        assert_eq!(stops.len(), 1, "{events:?}");
        assert!((stops[0].t - t_stop).abs() < 1e-8 * t_stop, "stopped at {} vs {t_stop}", stops[0].t);
        let distance = 5.0 * 5.0 / (2.0 * 0.015 * G);
        assert!((last(&mem, "car.distance") - distance).abs() < 1e-6 * distance);
        assert_eq!(last(&mem, "car.speed"), 0.0);
        assert_eq!(last(&mem, "car.mode"), 0.0);
        assert!(!events.iter().any(|e| e.message.starts_with("moves off")), "{events:?}");
    }

    #[test]
    fn held_on_a_slope_by_the_brake_until_it_is_released() {
        // 5 % slope: the gradient torque r m g sin(theta) wants to roll it back; the brake
        // holds it until it ramps below that minus the rolling resistance.
        let (mem, events) = run(r#"
            [simulation]
            stop_time = "3 s"
            solver = { method = "dopri5", rtol = 1e-10, atol = 1e-12 }
            output = { step = "10 ms" }
            [blocks.car]
            type = "vehicle"
            r = "0.3 m"
            m = "1000 kg"
            K_rr = 0.01
            grade = 0.04995839572194276
            [blocks.brake]
            type = "ramp"
            initial = "500 N*m"
            slope = "-500 N*m/s"
            start_time = "0 s"
            [connections]
            c = ["brake.out -> car.brake"]
        "#);
        let theta = 0.05f64.atan();
        let gradient = 0.3 * 1000.0 * G * theta.sin();
        let rolling = 0.3 * 0.01 * 1000.0 * G * theta.cos();
        // Released when 500 - 500 t + rolling = gradient.
        let t_release = (500.0 + rolling - gradient) / 500.0;
        let off: Vec<_> = events.iter().filter(|e| e.message.starts_with("moves off backward")).collect();
        assert_eq!(off.len(), 1, "{events:?}");
        assert!((off[0].t - t_release).abs() < 1e-9, "released at {} vs {t_release}", off[0].t);
        let hold = mem.column("car.hold_torque").unwrap();
        let first = &mem.rows[0];
        assert!((first[hold] + gradient).abs() < 1e-9, "hold torque {} vs {}", first[hold], -gradient);
        assert!(last(&mem, "car.speed") < 0.0);
    }

    #[test]
    fn a_drive_torque_moves_it_off_once_it_exceeds_brake_and_rolling_resistance() {
        let (_, events) = run(r#"
            [simulation]
            stop_time = "2 s"
            solver = { method = "dopri5", rtol = 1e-10, atol = 1e-12 }
            [blocks.car]
            type = "vehicle"
            r = "0.5 m"
            m = "2000 kg"
            K_rr = 0.01
            [blocks.brake]
            type = "constant"
            value = "100 N*m"
            [blocks.drive]
            type = "torque_source"
            [blocks.torque]
            type = "ramp"
            slope = "100 N*m/s"
            start_time = "0 s"
            [connections]
            c = ["brake.out -> car.brake", "torque.out -> drive.tau", "drive.flange -- car.wheel"]
        "#);
        // 100 t = 100 + 0.5 * 0.01 * 2000 * g.
        let t = (100.0 + 0.5 * 0.01 * 2000.0 * G) / 100.0;
        let off: Vec<_> = events.iter().filter(|e| e.message.starts_with("moves off forward")).collect();
        assert_eq!(off.len(), 1, "{events:?}");
        assert!((off[0].t - t).abs() < 1e-9, "{} vs {t}", off[0].t);
    }
}
