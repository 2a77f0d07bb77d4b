//! `torque_converter`: a hydrodynamic torque converter (impeller, turbine, stator on a
//! freewheel to the housing) from its characteristic tables.

use blocksim_engine::mechanics::Mechanics;

use super::{flange_with_inertia, member_inertia};
use blocksim_engine::ports::{Flange, FlangeSpec, Output, PortDecl};
use blocksim_engine::{Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "torque_converter",
    category: "driveline",
    summary: "Torque converter from its capacity and torque-ratio tables over the speed ratio",
    description: "Quasi-static characteristic (the converter's own fluid dynamics are fast against \
        the driveline's): speed ratio nu = w_t / w_p (0 for w_p = 0); impeller torque \
        T_p = C(nu) w_p |w_p| with the capacity factor C = 1 / K^2 (K, the K-factor, \
        w_p / sqrt(T_p), in rad/s per sqrt(N m)), taken from the impeller; turbine torque \
        T_t = TR(nu) T_p, given to the turbine; the stator reaction T_t - T_p goes to the housing \
        (its freewheel is part of the tables: TR = 1 above the coupling point). The tables run \
        over the speed ratios `speed_ratio`, linear between them and held outside: drive \
        (nu < 1) and coast (nu > 1, the turbine driving, T_p and T_t negative: C is read at nu \
        and the sign follows 1 - nu), so C(1) = 0 for a converter that transmits no torque at \
        equal speeds. Stall (turbine held): T_p = C(0) w_p^2, so an engine torque T_e holds the \
        impeller at w_stall = sqrt(T_e / C(0)) = K(0) sqrt(T_e). Power loss T_p w_p - T_t w_t, \
        never negative for TR <= 1 / nu. A lock-up clutch is a `dry_clutch` between the two \
        flanges: locked, nu = 1 and the converter carries nothing. No modes or events: the \
        tables' kinks are left to the solver's error control.",
    params: &[
        ParamSpec::required(
            "speed_ratio",
            ParamKind::List(Some(Dim::DIMENSIONLESS)),
            "speed ratios nu of the table rows, increasing, from 0",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::omittable(
            "capacity",
            ParamKind::List(Some(Dim::INERTIA)),
            "capacity factor C = T_p / w_p^2 at each speed ratio (N m s^2 = kg m^2); or give k_factor",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::omittable(
            "k_factor",
            ParamKind::List(Some(Dim::DIMENSIONLESS)),
            "K-factor w_p / sqrt(T_p) at each speed ratio, in rad/s per sqrt(N m) (inf: no torque); or give capacity",
        ),
        ParamSpec::required(
            "torque_ratio",
            ParamKind::List(Some(Dim::DIMENSIONLESS)),
            "torque ratio TR = T_t / T_p at each speed ratio",
        )
        .bounded(Bound::NonNegative),
        member_inertia("J_impeller", "impeller inertia"),
        member_inertia("J_turbine", "turbine inertia"),
    ],
    outputs: &[
        PortDecl::output("speed_ratio", "nu = w_t / w_p").dim(Dim::DIMENSIONLESS),
        PortDecl::output("impeller_torque", "T_p, taken from the impeller").dim(Dim::TORQUE),
        PortDecl::output("turbine_torque", "T_t, given to the turbine").dim(Dim::TORQUE),
        PortDecl::output("stator_torque", "T_t - T_p, reacted by the housing").dim(Dim::TORQUE),
        PortDecl::output("power_loss", "T_p w_p - T_t w_t, into the oil").dim(Dim::POWER),
    ],
    flanges: &[
        FlangeSpec { name: "impeller", doc: "pump, on the engine side" },
        FlangeSpec { name: "turbine", doc: "turbine, on the gearbox input" },
    ],
    ..BlockSpec::EMPTY
};

const IMPELLER: Flange = Flange::named(&SPEC, "impeller");
const TURBINE: Flange = Flange::named(&SPEC, "turbine");
const SPEED_RATIO: Output = Output::named(&SPEC, "speed_ratio");
const IMPELLER_TORQUE: Output = Output::named(&SPEC, "impeller_torque");
const TURBINE_TORQUE: Output = Output::named(&SPEC, "turbine_torque");
const STATOR_TORQUE: Output = Output::named(&SPEC, "stator_torque");
const POWER_LOSS: Output = Output::named(&SPEC, "power_loss");

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

#[derive(Clone)]
struct TorqueConverter {
    mechanics: Mechanics,
    speed_ratio: Vec<f64>,
    capacity: Vec<f64>,
    torque_ratio: Vec<f64>,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let speed_ratio = ctx.list("speed_ratio")?.to_vec();
    if speed_ratio.is_empty() || speed_ratio.windows(2).any(|w| w[1] <= w[0]) {
        return Err(ctx.error("speed_ratio", "the speed ratios must be at least one, increasing"));
    }
    let capacity = match (ctx.is_set("capacity"), ctx.is_set("k_factor")) {
        (true, false) => ctx.list("capacity")?.to_vec(),
        (false, true) => {
            let k_factor = ctx.list("k_factor")?;
            if let Some(k) = k_factor.iter().find(|k| k.is_nan() || **k <= 0.0) {
                return Err(ctx.error("k_factor", format!("a K-factor must be > 0 (or inf for no torque), not {k}")));
            }
            k_factor.iter().map(|k| 1.0 / (k * k)).collect()
        }
        (true, true) => return Err(ctx.error("k_factor", "give either capacity or k_factor, not both")),
        (false, false) => {
            return Err(ctx
                .error("capacity", "the converter needs its capacity: give capacity (C) or k_factor (K)")
                .with_help("C = T_p / w_p^2 = 1 / K^2 at each speed ratio"))
        }
    };
    let torque_ratio = ctx.list("torque_ratio")?.to_vec();
    let key = if ctx.is_set("capacity") { "capacity" } else { "k_factor" };
    for (name, table) in [(key, &capacity), ("torque_ratio", &torque_ratio)] {
        if table.len() != speed_ratio.len() {
            return Err(ctx
                .error(name, format!("{name} has {} entries but speed_ratio has {}", table.len(), speed_ratio.len())));
        }
    }
    let mechanics = Mechanics {
        flanges: vec![
            flange_with_inertia(ctx, IMPELLER, "J_impeller")?,
            flange_with_inertia(ctx, TURBINE, "J_turbine")?,
        ],
        ..Default::default()
    };
    Ok(Box::new(TorqueConverter { mechanics, speed_ratio, capacity, torque_ratio }))
}

impl Block for TorqueConverter {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let (w_p, w_t) = (ctx.u[IMPELLER.speed()], ctx.u[TURBINE.speed()]);
        let nu = if w_p == 0.0 { 0.0 } else { w_t / w_p };
        let capacity = super::interpolate(&self.speed_ratio, &self.capacity, nu);
        // Coast (nu > 1): the turbine drives, the torques reverse.
        let direction = if nu > 1.0 { -1.0 } else { 1.0 };
        let impeller_torque = direction * capacity * w_p * w_p.abs();
        let turbine_torque = super::interpolate(&self.speed_ratio, &self.torque_ratio, nu) * impeller_torque;
        y[SPEED_RATIO] = nu;
        y[IMPELLER_TORQUE] = impeller_torque;
        y[TURBINE_TORQUE] = turbine_torque;
        y[STATOR_TORQUE] = turbine_torque - impeller_torque;
        y[POWER_LOSS] = impeller_torque * w_p - turbine_torque * w_t;
        y[IMPELLER.torque()] = -impeller_torque;
        y[TURBINE.torque()] = turbine_torque;
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::run;

    /// A converter with K(0) = 10 rad/s per sqrt(N m) (C(0) = 0.01 kg m^2), TR(0) = 2.
    const TABLES: &str = "speed_ratio = [0, 0.85, 1, 2]\n\
                          k_factor = [10, 12, inf, 12]\n\
                          torque_ratio = [2, 1, 1, 1]\n";

    #[test]
    fn at_stall_the_impeller_runs_up_to_k_times_the_root_of_the_torque() {
        // Turbine held, 100 N m on a 0.5 kg m^2 impeller from rest: J dw/dt = T - C w^2,
        // w(t) = w_s tanh(sqrt(T C) t / J) with w_s = K(0) sqrt(T) = 100 rad/s.
        let (mem, _) = run(&format!(
            r#"
            [simulation]
            stop_time = "3 s"
            solver = {{ method = "dopri5", rtol = 1e-10, atol = 1e-10 }}
            output = {{ step = "0.5 s" }}
            [blocks.converter]
            type = "torque_converter"
            {TABLES}
            J_impeller = "0.5 kg*m^2"
            [blocks.ground]
            type = "fixed"
            [blocks.engine]
            type = "torque_source"
            [blocks.torque]
            type = "constant"
            value = "100 N*m"
            [blocks.speed]
            type = "speed_sensor"
            [connections]
            c = ["torque.out -> engine.tau", "engine.flange -- converter.impeller", "converter.turbine -- ground.flange",
                 "converter.impeller -- speed.flange"]
            "#
        ));
        let column = |name: &str| mem.column(name).unwrap();
        for (t, row) in mem.times.iter().zip(&mem.rows) {
            let exact = 100.0 * ((100.0f64 * 0.01).sqrt() * t / 0.5).tanh();
            assert!((row[column("speed.w")] - exact).abs() < 1e-7, "at {t}: {} vs {exact}", row[column("speed.w")]);
            // Stall: the turbine torque is TR(0) = 2 times the impeller's, the stator takes
            // the difference, and all the power goes into the oil.
            let (t_p, t_t) = (row[column("converter.impeller_torque")], row[column("converter.turbine_torque")]);
            assert!((t_t - 2.0 * t_p).abs() < 1e-9 && (row[column("converter.stator_torque")] - t_p).abs() < 1e-9);
            assert!((row[column("converter.power_loss")] - t_p * row[column("speed.w")]).abs() < 1e-7);
        }
    }

    #[test]
    fn with_the_turbine_faster_it_drives_the_impeller_and_torques_reverse() {
        // Coast: impeller 100 rad/s, turbine 150 rad/s (heavy flywheels), nu = 1.5. The K-factors become
        // capacities row by row (C(1) = 1/inf^2 = 0, C(2) = 1/144), interpolated to
        // C(1.5) = 1/288; T_p = -C w_p^2 and T_t = TR T_p = T_p.
        let (mem, _) = run(&format!(
            r#"
            [simulation]
            stop_time = "1 ms"
            solver = {{ method = "rk4", step = "1 ms" }}
            [blocks.converter]
            type = "torque_converter"
            {TABLES}
            [blocks.pump]
            type = "inertia"
            J = "1000 kg*m^2"
            w0 = "100 rad/s"
            [blocks.turbine]
            type = "inertia"
            J = "1000 kg*m^2"
            w0 = "150 rad/s"
            [connections]
            c = ["pump.flange -- converter.impeller", "turbine.flange -- converter.turbine"]
            "#
        ));
        let first = |name: &str| mem.rows[0][mem.column(name).unwrap()];
        let t_p = -(1.0 / 288.0) * 100.0 * 100.0;
        assert!((first("converter.impeller_torque") - t_p).abs() < 1e-9, "{}", first("converter.impeller_torque"));
        assert!((first("converter.turbine_torque") - t_p).abs() < 1e-9);
        // The turbine delivers T_t w_t, the impeller takes back T_p w_p: the rest is heat.
        assert!((first("converter.power_loss") - (t_p * 100.0 - t_p * 150.0)).abs() < 1e-6);
        assert!(first("converter.power_loss") > 0.0);
    }

    #[test]
    fn a_lock_up_clutch_across_it_locks_and_the_converter_then_carries_nothing() {
        // Impeller 0.2 kg m^2 at 200 rad/s, turbine 2 kg m^2 at 100 rad/s, no outside
        // torque; the lock-up clutch closes at 0.5 s and locks. Then nu = 1 and C(1) = 0:
        // no converter torque, one constant speed.
        let (mem, events) = run(&format!(
            r#"
            [simulation]
            stop_time = "2 s"
            solver = {{ method = "dopri5", rtol = 1e-9, atol = 1e-9 }}
            output = {{ step = "0.1 s" }}
            [blocks.converter]
            type = "torque_converter"
            {TABLES}
            [blocks.pump]
            type = "inertia"
            J = "0.2 kg*m^2"
            w0 = "200 rad/s"
            [blocks.turbine]
            type = "inertia"
            J = "2 kg*m^2"
            w0 = "100 rad/s"
            [blocks.lock_up]
            type = "dry_clutch"
            mu_k = 0.1
            n = 2
            R = "0.1 m"
            [blocks.force]
            type = "step"
            time = "0.5 s"
            final = "2 kN"
            [connections]
            c = ["pump.flange -- converter.impeller", "turbine.flange -- converter.turbine",
                 "pump.flange -- lock_up.flange_a", "lock_up.flange_b -- turbine.flange", "force.out -> lock_up.normal_force"]
            "#
        ));
        let lock = events.iter().find(|e| e.block == "lock_up" && e.message.starts_with("locked")).expect("it locks");
        let column = |name: &str| mem.column(name).unwrap();
        let after: Vec<&Vec<f64>> =
            mem.times.iter().zip(&mem.rows).filter(|(t, _)| **t > lock.t).map(|(_, r)| r).collect();
        assert!(!after.is_empty());
        let w = after[0][column("pump.w")];
        for row in after {
            assert_eq!(row[column("converter.speed_ratio")], 1.0);
            assert_eq!((row[column("converter.impeller_torque")], row[column("converter.turbine_torque")]), (0.0, 0.0));
            assert!((row[column("turbine.w")] - w).abs() < 1e-9 && (row[column("pump.w")] - w).abs() < 1e-9);
        }
    }
}
