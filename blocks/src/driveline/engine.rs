//! `engine`: a combustion engine as a torque map over throttle and speed, with torque lag
//! and an idle governor.

use std::cell::Cell;

use blocksim_engine::mechanics::{FlangeDecl, Mechanics};
use blocksim_engine::ports::{Flange, FlangeSpec, Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec, Ports,
};

use crate::lookup::lookup_2d::Map;

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "engine",
    category: "driveline",
    summary: "Engine torque from a throttle x speed map, with first-order torque lag and an idle governor",
    description: "Map torque T_map(x, w): bilinear interpolation in map_torque (one row per map_throttle \
        breakpoint, one value per map_speed breakpoint, as `lookup_2d`), held at the edges; the \
        throttle x is clamped to [0, 1] and w is the speed of `flange` (seed 000: the engine as a \
        torque source T_e(x, w) on the crankshaft inertia; rows at x = 0 hold the drag torque, \
        usually negative).\n\
        Idle governor (with idle_speed > 0): below the idle speed a proportional governor adds \
        torque, T_d = max(T_map(x, w), min(T_map(x, w) + k_idle (w_idle - w), T_map(1, w))): it \
        acts as extra fuel, so it never takes the demand beyond the full-load curve, and it does \
        nothing at or above idle. The kinks are continuous, so it needs no events; a proportional \
        governor leaves the usual droop: it settles where k_idle (w_idle - w) balances the load.\n\
        Torque lag (with tau > 0): dT/dt = (T_d - T)/tau, T(0) = T0 (a state); otherwise T = T_d.\n\
        The engine applies T to `flange` and puts its own inertia J (default 0: connect an \
        `inertia` for the crankshaft, or give J) on it. Outputs: delivered torque, demanded \
        torque T_d, speed, power T w.",
    params: &[
        ParamSpec::required(
            "map_throttle",
            ParamKind::List(Some(Dim::DIMENSIONLESS)),
            "throttle breakpoints of the map rows (0..1), strictly increasing, at least two",
        )
        .bounded(Bound::Finite),
        ParamSpec::required(
            "map_speed",
            ParamKind::List(Some(Dim::ANGULAR_SPEED)),
            "speed breakpoints of the map columns, strictly increasing, at least two",
        )
        .bounded(Bound::Finite),
        ParamSpec::required(
            "map_torque",
            ParamKind::Table(Some(Dim::TORQUE)),
            "one row per throttle breakpoint, each with one torque per speed breakpoint (\"1200 N*m\" or numbers in N m)",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional("tau", ParamKind::Scalar(Some(Dim::TIME)), "0 s", "torque lag time constant; 0: none")
            .bounded(Bound::NonNegative),
        ParamSpec::optional("T0", ParamKind::Scalar(Some(Dim::TORQUE)), "0 N*m", "initial torque of the lag")
            .bounded(Bound::Finite),
        ParamSpec::optional(
            "idle_speed",
            ParamKind::Scalar(Some(Dim::ANGULAR_SPEED)),
            "0 rad/s",
            "idle speed the governor holds; 0: no governor",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "idle_gain",
            ParamKind::Scalar(Some(Dim::TORSIONAL_DAMPING)),
            "0 N*m*s/rad",
            "governor gain k_idle (torque per speed below idle), > 0 with an idle speed",
        ),
        ParamSpec::optional("J", ParamKind::Scalar(Some(Dim::INERTIA)), "0 kg*m^2", "own inertia on the flange")
            .bounded(Bound::NonNegative),
        ParamSpec::omittable(
            "w0",
            ParamKind::Scalar(Some(Dim::ANGULAR_SPEED)),
            "initial speed of the flange's shaft, if given",
        ),
    ],
    inputs: &[PortDecl::input("throttle", "throttle x, 0..1 (clamped)").feedthrough()],
    outputs: &[
        PortDecl::output("torque", "torque applied to the flange T").dim(Dim::TORQUE),
        PortDecl::output("demand", "demanded torque T_d, map plus governor").dim(Dim::TORQUE),
        PortDecl::output("speed", "engine speed w").dim(Dim::ANGULAR_SPEED),
        PortDecl::output("power", "T w").dim(Dim::POWER),
    ],
    flanges: &[FlangeSpec { name: "flange", doc: "the crankshaft" }],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

/// A torque map T(throttle, speed): row-major over throttle rows and speed columns.
#[derive(Clone)]
struct TorqueMap {
    throttle: Vec<f64>,
    speed: Vec<f64>,
    torque: Vec<f64>,
}

impl TorqueMap {
    /// Bilinear interpolation, each input held at its end breakpoints.
    fn torque(&self, throttle: f64, speed: f64) -> f64 {
        let (i, f) = cell(&self.throttle, throttle);
        let (j, g) = cell(&self.speed, speed);
        let n = self.speed.len();
        let at = |r: usize, c: usize| self.torque[r * n + c];
        (1.0 - f) * ((1.0 - g) * at(i, j) + g * at(i, j + 1)) + f * ((1.0 - g) * at(i + 1, j) + g * at(i + 1, j + 1))
    }
}

/// The segment [bp[i], bp[i+1]] holding `u` (the end ones beyond the table) and the
/// position in it, limited to [0, 1].
fn cell(bp: &[f64], u: f64) -> (usize, f64) {
    let i = bp.partition_point(|&b| b <= u).saturating_sub(1).min(bp.len() - 2);
    (i, ((u - bp[i]) / (bp[i + 1] - bp[i])).clamp(0.0, 1.0))
}

/// The map from the parameters, read as `lookup_2d` reads its table.
fn torque_map(ctx: &BuildCtx) -> Result<TorqueMap, ModelError> {
    let map = Map::read(ctx, ["map_throttle", "map_speed", "map_torque"])?;
    Ok(TorqueMap { throttle: map.rows, speed: map.cols, torque: map.table })
}

const THROTTLE: Input = Input::named(&SPEC, "throttle");
const TORQUE: Output = Output::named(&SPEC, "torque");
const DEMAND: Output = Output::named(&SPEC, "demand");
const SPEED: Output = Output::named(&SPEC, "speed");
const POWER: Output = Output::named(&SPEC, "power");
const FLANGE: Flange = Flange::named(&SPEC, "flange");

#[derive(Clone)]
struct Engine {
    mechanics: Mechanics,
    map: TorqueMap,
    lag_s: f64,
    initial_torque_nm: f64,
    idle_speed_rad_s: f64,
    idle_gain: f64,
    /// The last demand and the (throttle, speed) bits it was computed for: the outputs
    /// and the derivative of one evaluation, and the evaluations of a cycle through the
    /// clutch logic, ask for the same point up to three times (an engine's map lookups
    /// were 3.5 % of amt4_us06's run).
    last_demand: Cell<Option<(u64, u64, f64)>>,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let map = torque_map(ctx)?;
    let lag_s = ctx.scalar("tau")?;
    let initial_torque_nm = ctx.scalar("T0")?;
    let idle_speed_rad_s = ctx.scalar("idle_speed")?;
    let idle_gain = ctx.scalar("idle_gain")?;
    if idle_speed_rad_s > 0.0 && !(idle_gain > 0.0 && idle_gain.is_finite()) {
        return Err(ctx.error(
            "idle_gain",
            format!(
                "an idle speed needs a positive governor gain (torque per rad/s below idle), not {idle_gain}; \
                 e.g. the full-load torque at idle over 10% of the idle speed"
            ),
        ));
    }
    let inertia = ctx.scalar("J")?;
    let flange = FlangeDecl {
        inertia_kg_m2: inertia,
        initial_speed_rad_s: ctx.optional_scalar("w0")?,
        ..FlangeDecl::new(FLANGE)
    };
    let mechanics = Mechanics { flanges: vec![flange], couplings: Vec::new(), same_shaft: Vec::new() };
    Ok(Box::new(Engine {
        mechanics,
        map,
        lag_s,
        initial_torque_nm,
        idle_speed_rad_s,
        idle_gain,
        last_demand: Cell::new(None),
    }))
}

impl Engine {
    fn demand(&self, u: &[f64]) -> f64 {
        let throttle = u[THROTTLE].clamp(0.0, 1.0);
        let speed = u[FLANGE.speed()];
        let key = (throttle.to_bits(), speed.to_bits());
        if let Some((t, s, demand)) = self.last_demand.get() {
            if (t, s) == key {
                return demand;
            }
        }
        let demand = self.demand_at(throttle, speed);
        self.last_demand.set(Some((key.0, key.1, demand)));
        demand
    }

    fn demand_at(&self, throttle: f64, speed: f64) -> f64 {
        let from_map = self.map.torque(throttle, speed);
        if self.idle_speed_rad_s <= 0.0 {
            return from_map;
        }
        let governed = from_map + self.idle_gain * (self.idle_speed_rad_s - speed).max(0.0);
        from_map.max(governed.min(self.map.torque(1.0, speed)))
    }

    fn lagged(&self) -> bool {
        self.lag_s > 0.0
    }
}

impl Block for Engine {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn num_states(&self) -> usize {
        usize::from(self.lagged())
    }

    fn state_names(&self) -> Vec<String> {
        if self.lagged() {
            vec!["torque".into()]
        } else {
            Vec::new()
        }
    }

    fn initial_states(&self, x0: &mut [f64]) {
        if self.lagged() {
            x0[0] = self.initial_torque_nm;
        }
    }

    fn output_reads(&self, ports: &Ports) -> Option<Vec<Vec<usize>>> {
        // With the lag, the delivered torque is a state: a controller that reads it and
        // sets the throttle (a shift's torque cut) closes no algebraic loop.
        self.lagged().then(|| {
            let speed: &[Input] = &[FLANGE.speed()];
            ports.output_reads(&[(TORQUE, &[]), (SPEED, speed), (POWER, speed), (FLANGE.torque(), &[])])
        })
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let demand = self.demand(ctx.u);
        let torque = if self.lagged() { ctx.x[0] } else { demand };
        let speed = ctx.u[FLANGE.speed()];
        y[TORQUE] = torque;
        y[DEMAND] = demand;
        y[SPEED] = speed;
        y[POWER] = torque * speed;
        y[FLANGE.torque()] = torque;
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        if self.lagged() {
            dx[0] = (self.demand(ctx.u) - ctx.x[0]) / self.lag_s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::run;
    use super::*;
    use blocksim_engine::library::build_block;

    /// T = 100 + 1000 x + 2 w - x w on a non-uniform grid: bilinear, so interpolation is
    /// exact inside it.
    const MAP: &str = "map_throttle = [0, 0.4, 1]\nmap_speed = [\"0 rad/s\", \"100 rad/s\", \"300 rad/s\"]\n\
        map_torque = [[100, 300, 700], [500, 660, 980], [\"1100 N*m\", \"1200 N*m\", \"1400 N*m\"]]";

    fn exact(x: f64, w: f64) -> f64 {
        100.0 + 1000.0 * x + 2.0 * w - x * w
    }

    #[test]
    fn with_a_lag_outputs_read_what_they_declare() {
        let lagged =
            build_block(&TYPE, &format!("{MAP}\ntau = \"0.1 s\"\nidle_speed = \"80 rad/s\"\nidle_gain = \"2 N*m*s\""))
                .unwrap();
        for (throttle, speed) in [(0.3, 50.0), (0.9, 250.0)] {
            super::super::testing::assert_output_reads_hold(lagged.as_ref(), &SPEC, &[420.0], &[throttle, 0.0, speed]);
        }
        // Without one, the torque is the demand: every output reads the throttle.
        let direct = build_block(&TYPE, MAP).unwrap();
        assert!(direct.output_reads(&super::super::testing::full_ports(direct.as_ref(), &SPEC)).is_none());
    }

    fn torque(b: &dyn Block, throttle: f64, speed: f64) -> f64 {
        // Inputs: throttle, then the flange's angle and speed.
        let mut y = [f64::NAN; 5];
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[throttle, 0.0, speed] }, &mut y);
        y[0]
    }

    #[test]
    fn map_lookup_is_bilinear_and_held_at_the_edges() {
        let b = build_block(&TYPE, MAP).unwrap_or_else(|e| panic!("{}", e.message));
        for (x, w) in [(0.0, 0.0), (0.4, 100.0), (0.2, 50.0), (0.7, 250.0), (1.0, 300.0), (0.9, 10.0)] {
            assert!((torque(b.as_ref(), x, w) - exact(x, w)).abs() < 1e-9, "({x}, {w})");
        }
        assert!((torque(b.as_ref(), 1.5, 400.0) - exact(1.0, 300.0)).abs() < 1e-9, "held");
        assert!((torque(b.as_ref(), -0.5, -10.0) - exact(0.0, 0.0)).abs() < 1e-9, "held");
    }

    #[test]
    fn a_remembered_demand_is_the_one_a_fresh_block_computes() {
        let params = format!("{MAP}\ntau = \"0.1 s\"\nidle_speed = \"80 rad/s\"\nidle_gain = \"10 N*m*s/rad\"");
        let kept = build_block(&TYPE, &params).unwrap();
        // The same point twice, a new throttle, a new speed, -0.0 against 0.0, and back.
        let points = [(0.3, 50.0), (0.3, 50.0), (0.7, 50.0), (0.7, 250.0), (0.0, 0.0), (-0.0, 0.0), (0.0, -0.0)];
        for (throttle, speed) in points.into_iter().chain(points.into_iter().rev()) {
            let fresh = build_block(&TYPE, &params).unwrap();
            let (mut y_kept, mut y_fresh) = ([f64::NAN; 5], [f64::NAN; 5]);
            let ctx = Ctx { t: 0.0, x: &[420.0], u: &[throttle, 0.0, speed] };
            kept.outputs(&ctx, &mut y_kept);
            fresh.outputs(&ctx, &mut y_fresh);
            assert_eq!(y_kept.map(f64::to_bits), y_fresh.map(f64::to_bits), "outputs at ({throttle}, {speed})");
            let (mut dx_kept, mut dx_fresh) = ([f64::NAN], [f64::NAN]);
            kept.derivatives(&ctx, &mut dx_kept);
            fresh.derivatives(&ctx, &mut dx_fresh);
            assert_eq!(dx_kept[0].to_bits(), dx_fresh[0].to_bits(), "derivative at ({throttle}, {speed})");
        }
    }

    #[test]
    fn idle_governor_adds_torque_below_idle_up_to_full_load() {
        let b = build_block(&TYPE, &format!("{MAP}\nidle_speed = \"80 rad/s\"\nidle_gain = \"10 N*m*s/rad\""))
            .unwrap_or_else(|e| panic!("{}", e.message));
        assert!((torque(b.as_ref(), 0.0, 90.0) - exact(0.0, 90.0)).abs() < 1e-9, "nothing above idle");
        assert!((torque(b.as_ref(), 0.0, 70.0) - (exact(0.0, 70.0) + 100.0)).abs() < 1e-9);
        assert!((torque(b.as_ref(), 0.0, 0.0) - (exact(0.0, 0.0) + 800.0)).abs() < 1e-9);
        // 130 rad/s below idle would add 1300 N m: capped at the full-load torque (the map
        // is held at its w = 0 edge).
        assert!((torque(b.as_ref(), 0.0, -50.0) - exact(1.0, 0.0)).abs() < 1e-9);
    }

    #[test]
    fn bad_maps_and_governors_are_explained() {
        let message = |params: &str| match build_block(&TYPE, params) {
            Ok(_) => panic!("accepted {params}"),
            Err(e) => e.message.clone(),
        };
        let m = message("map_throttle = [0, 1]\nmap_speed = [0, 100]\nmap_torque = [[1, 2], [3]]");
        assert!(m.contains("row 1 of `map_torque` has 1 values, row 0 has 2"), "{m}");
        let m = message("map_throttle = [0, 1]\nmap_speed = [0, 100]\nmap_torque = [[1, 2]]");
        assert!(m.contains("map_torque is 1 x 2, but map_throttle has 2 breakpoints and map_speed 2"), "{m}");
        let m = message("map_throttle = [1, 0]\nmap_speed = [0, 100]\nmap_torque = [[1, 2], [3, 4]]");
        assert!(m.contains("strictly increasing"), "{m}");
        let m = message(&format!("{MAP}\nidle_speed = \"80 rad/s\""));
        assert!(m.contains("governor gain"), "{m}");
        let m = message("map_throttle = [0, 1]\nmap_speed = [0, 100]\nmap_torque = [[1, 2], [3, \"4 m\"]]");
        assert!(!m.is_empty());
    }

    #[test]
    fn torque_lag_is_first_order() {
        // Constant map 500 N m, lag 0.1 s, engine against a large inertia held near zero
        // speed change: T(t) = 500 (1 - exp(-t/tau)).
        let (mem, _) = run(r#"
            [simulation]
            stop_time = "0.3 s"
            solver = { method = "dopri5", rtol = 1e-10, atol = 1e-12 }
            output = { step = "10 ms" }
            [blocks.engine]
            type = "engine"
            map_throttle = [0, 1]
            map_speed = ["0 rad/s", "1000 rad/s"]
            map_torque = [[500, 500], [500, 500]]
            tau = "0.1 s"
            J = "1000 kg*m^2"
            [blocks.throttle]
            type = "constant"
            value = 1
            [connections]
            c = ["throttle.out -> engine.throttle"]
        "#);
        let (torque, speed) = (mem.column("engine.torque").unwrap(), mem.column("engine.speed").unwrap());
        for (t, row) in mem.times.iter().zip(&mem.rows) {
            let expected = 500.0 * (1.0 - (-t / 0.1).exp());
            assert!((row[torque] - expected).abs() < 1e-6, "t = {t}: {} vs {expected}", row[torque]);
            // J w' = T: w = 500/J (t - tau (1 - exp(-t/tau))).
            let w = 500.0 / 1000.0 * (t - 0.1 * (1.0 - (-t / 0.1).exp()));
            assert!((row[speed] - w).abs() < 1e-8, "t = {t}: w {} vs {w}", row[speed]);
        }
    }
}
