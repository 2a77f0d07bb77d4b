//! `thermal_mass`: a lumped heat capacity (a clutch pack, a gear and its oil), its
//! temperature the integral of the heat flowing in.

use blocksim_engine::ports::{Input, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, ModelError, ParamKind, ParamSpec, Ports, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "thermal_mass",
    category: "thermal",
    summary: "Lumped heat capacity: temperature from the heat flowing in and out",
    description: "C dT/dt = Q_in - Q_out, T(t0) = T0, with C = m c (the heat capacity, J/K). \
        Q_in is the heat given to the mass (a clutch's power_loss), Q_out what it gives away \
        (a `convection`'s heat flow, fed back from the temperature; leave it unconnected with \
        cooling = false). The energy stored above T0 is C (T - T0). No modes or events.",
    params: &[
        ParamSpec::required(
            "C",
            ParamKind::Scalar(Some(Dim::HEAT_CAPACITY)),
            "heat capacity m c (J/K, e.g. \"0.9 kg * 460 J/(kg*K)\")",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional("T0", ParamKind::Scalar(Some(Dim::TEMPERATURE)), "293.15 K", "initial temperature (K)")
            .bounded(Bound::Positive),
        ParamSpec::optional("cooling", ParamKind::Bool, "true", "whether it has the input heat_out"),
    ],
    inputs: &[
        PortDecl::input("heat_in", "heat flow into the mass, Q_in").dim(Dim::POWER),
        PortDecl::input("heat_out", "heat flow out of the mass, Q_out (with cooling)").dim(Dim::POWER).optional(),
    ],
    outputs: &[
        PortDecl::output("T", "temperature").dim(Dim::TEMPERATURE),
        PortDecl::output("energy", "heat stored above T0, C (T - T0)").unit(SignalUnit::JOULE),
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const HEAT_IN: Input = Input::named(&SPEC, "heat_in");
const HEAT_OUT: Input = Input::named(&SPEC, "heat_out");
const T: Output = Output::named(&SPEC, "T");
const ENERGY: Output = Output::named(&SPEC, "energy");

#[derive(Clone)]
struct ThermalMass {
    heat_capacity_j_k: f64,
    initial_k: f64,
    cooling: bool,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    Ok(Box::new(ThermalMass {
        heat_capacity_j_k: ctx.scalar("C")?,
        initial_k: ctx.scalar("T0")?,
        cooling: ctx.boolean("cooling")?,
    }))
}

impl Block for ThermalMass {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        Ports::declared(spec).without(HEAT_OUT, self.cooling)
    }
    fn num_states(&self) -> usize {
        1
    }
    fn state_names(&self) -> Vec<String> {
        vec!["T".into()]
    }
    fn initial_states(&self, x0: &mut [f64]) {
        x0[0] = self.initial_k;
    }
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[T] = ctx.x[0];
        y[ENERGY] = self.heat_capacity_j_k * (ctx.x[0] - self.initial_k);
    }
    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        // An absent heat_out reads 0.
        dx[0] = (ctx.u[HEAT_IN] - ctx.u[HEAT_OUT]) / self.heat_capacity_j_k;
    }
}

#[cfg(test)]
mod tests {
    use crate::driveline::testing::two_flywheels;
    use blocksim_engine::{MemorySink, Simulation};

    fn run(model: &str) -> MemorySink {
        let mut sim = Simulation::from_text(model, "test.toml", &[], &crate::library())
            .unwrap_or_else(|e| panic!("{}", e.render()));
        let mut memory = MemorySink::default();
        let result = sim.run(&mut [&mut memory]);
        assert!(result.outcome.is_ok(), "{:?}", result.outcome);
        memory
    }

    #[test]
    fn a_clutch_engagement_heats_its_pack_by_the_kinetic_energy_it_dissipates() {
        // Two flywheels (0.2 kg m^2 at 200 rad/s, 1.5 kg m^2 at 50 rad/s) joined by a
        // clutch until it locks: momentum conserved, so the clutch turns
        // KE_0 - KE_end = 5875 J - 1.7 (115 / 1.7)^2 / 2 J into heat, which a 500 J/K pack
        // without cooling keeps.
        let (memory, _) = two_flywheels(
            "stop_time = \"2 s\"\nsolver = { method = \"dopri5\", rtol = 1e-10, atol = 1e-10 }",
            "type = \"dry_clutch\"\nmu_k = 0.3\nn = 2\nR = \"0.1 m\"",
            "[blocks.force]\ntype = \"constant\"\nvalue = \"2 kN\"\n\
             [blocks.pack]\ntype = \"thermal_mass\"\nC = \"500 J/K\"\ncooling = false",
            "\"force.out -> clutch.normal_force\", \"clutch.power_loss -> pack.heat_in\"",
        );
        let kinetic_start = 0.5 * 0.2 * 200.0 * 200.0 + 0.5 * 1.5 * 50.0 * 50.0;
        let w_end = (0.2 * 200.0 + 1.5 * 50.0) / 1.7;
        let heat = kinetic_start - 0.5 * 1.7 * w_end * w_end;
        let rise = memory.series("pack.T").unwrap().last().unwrap() - 293.15;
        assert!((rise - heat / 500.0).abs() < 1e-6 * rise, "{rise} K vs {} K", heat / 500.0);
        assert!((memory.series("pack.energy").unwrap().last().unwrap() - heat).abs() < 1e-6 * heat);
    }

    #[test]
    fn convection_cools_a_mass_to_the_oil_with_time_constant_c_over_g() {
        // T(t) = T_oil + (T0 - T_oil) e^(-G t / C): 400 K in 350 K oil, C / G = 100 J/K / 20 W/K.
        let memory = run(r#"
            [simulation]
            stop_time = "10 s"
            solver = { method = "dopri5", rtol = 1e-10, atol = 1e-12 }
            output = { step = "1 s" }
            [blocks.pack]
            type = "thermal_mass"
            C = "100 J/K"
            T0 = "400 K"
            [blocks.no_heat]
            type = "constant"
            value = "0 W"
            [blocks.oil]
            type = "convection"
            G = "20 W/K"
            T_fluid = "350 K"
            [connections]
            c = ["no_heat.out -> pack.heat_in", "pack.T -> oil.T", "oil.heat -> pack.heat_out"]
        "#);
        let temperatures = memory.series("pack.T").unwrap();
        for (t, temperature) in memory.times.iter().zip(temperatures) {
            let exact = 350.0 + 50.0 * (-20.0 * t / 100.0).exp();
            assert!((temperature - exact).abs() < 1e-7, "at {t} s: {temperature} vs {exact}");
        }
    }
}
