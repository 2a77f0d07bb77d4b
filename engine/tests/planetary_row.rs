//! A rigid coupling over three flanges is a block-only addition: a planetary set written
//! here, outside the block library, as one `CouplingDecl` row (Willis's equation), runs
//! through the compiler, the rotational network and the loop like any shipped block.

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, Mechanics};
use blocksim_engine::model::ModelBuilder;
use blocksim_engine::ports::{Coupling, CouplingSpec, Flange, FlangeSpec, Output, PortDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, Library, MemorySink, ModelError, ParamKind, ParamSpec, Simulation,
};
use blocksim_solvers::Method;

/// Sun, ring and carrier with their inertias on one block, constant torques on each, and
/// the Willis row `w_s + k w_r - (1 + k) w_c = 0` (`k` = ring teeth / sun teeth).
#[derive(Clone)]
struct LoadedPlanetary {
    mechanics: Mechanics,
    torques_nm: [f64; 3],
}

const FLANGES: [&str; 3] = ["sun", "ring", "carrier"];
const MEMBERS: [Flange; 3] =
    [Flange::named(&SPEC, "sun"), Flange::named(&SPEC, "ring"), Flange::named(&SPEC, "carrier")];
const SPEEDS: [Output; 3] =
    [Output::named(&SPEC, "sun"), Output::named(&SPEC, "ring"), Output::named(&SPEC, "carrier")];
const WILLIS: Coupling = Coupling::named(&SPEC, "willis");
const INERTIAS_KG_M2: [f64; 3] = [0.01, 0.05, 0.2];
const TORQUES_NM: [f64; 3] = [10.0, -4.0, 2.5];
const W0_RAD_S: [f64; 2] = [100.0, 20.0];

const SPEC: BlockSpec = BlockSpec {
    type_name: "loaded_planetary",
    category: "test",
    summary: "A planetary set with inertias and torques on its three shafts",
    description: "A test block: one coupling row over three flanges.",
    params: &[ParamSpec::required("k", ParamKind::Scalar(Some(Dim::DIMENSIONLESS)), "ring / sun teeth")],
    outputs: &[
        PortDecl::output("sun", "sun speed").dim(Dim::ANGULAR_SPEED),
        PortDecl::output("ring", "ring speed").dim(Dim::ANGULAR_SPEED),
        PortDecl::output("carrier", "carrier speed").dim(Dim::ANGULAR_SPEED),
    ],
    flanges: &[
        FlangeSpec { name: "sun", doc: "sun gear" },
        FlangeSpec { name: "ring", doc: "ring gear" },
        FlangeSpec { name: "carrier", doc: "planet carrier" },
    ],
    couplings: &[CouplingSpec { name: "willis", doc: "w_s + k w_r - (1 + k) w_c = 0" }],
    ..BlockSpec::EMPTY
};

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let k = ctx.scalar("k")?;
    let w_carrier = (W0_RAD_S[0] + k * W0_RAD_S[1]) / (1.0 + k);
    let speeds = [W0_RAD_S[0], W0_RAD_S[1], w_carrier];
    let mechanics = Mechanics {
        flanges: (0..3)
            .map(|i| FlangeDecl {
                inertia_kg_m2: INERTIAS_KG_M2[i],
                initial_speed_rad_s: Some(speeds[i]),
                ..FlangeDecl::new(MEMBERS[i])
            })
            .collect(),
        couplings: vec![CouplingDecl::over_flanges(WILLIS, CouplingKind::Velocity, &[1.0, k, -(1.0 + k)])],
        same_shaft: Vec::new(),
    };
    Ok(Box::new(LoadedPlanetary { mechanics, torques_nm: TORQUES_NM }))
}

impl Block for LoadedPlanetary {
    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        for ((member, speed), torque_nm) in MEMBERS.iter().zip(SPEEDS).zip(self.torques_nm) {
            y[speed] = ctx.u[member.speed()];
            y[member.torque()] = torque_nm;
        }
        WILLIS.set_state(y, CouplingState::ENGAGED);
    }
}

#[test]
fn a_planetary_set_declared_as_one_row_runs_to_the_closed_form() {
    let mut library = Library::new();
    library.register(BlockType { spec: &SPEC, build });
    let mut model = ModelBuilder::new("planetary");
    model.stop_time(1.0).solver(Method::Dopri5, None).tolerances(1e-10, 1e-10).output_step(0.1);
    model.block("set", "loaded_planetary").param("k", 1.5);
    let mut sim = Simulation::new(model.build(), &library).unwrap_or_else(|e| panic!("{}", e.render()));
    assert_eq!(sim.warnings().count(), 0, "the declared speeds keep the row");
    let mut memory = MemorySink::default();
    let result = sim.run(&mut [&mut memory]);
    assert!(result.outcome.is_ok(), "{:?}", result.outcome);

    // Constant torques: constant accelerations J_i dw_i = T_i - c_i lambda, with
    // lambda = sum(c_i T_i / J_i) / sum(c_i^2 / J_i).
    let k = 1.5;
    let c = [1.0, k, -(1.0 + k)];
    let lambda = (0..3).map(|i| c[i] * TORQUES_NM[i] / INERTIAS_KG_M2[i]).sum::<f64>()
        / (0..3).map(|i| c[i] * c[i] / INERTIAS_KG_M2[i]).sum::<f64>();
    let w0 = [W0_RAD_S[0], W0_RAD_S[1], (W0_RAD_S[0] + k * W0_RAD_S[1]) / (1.0 + k)];
    for (i, name) in FLANGES.iter().enumerate() {
        let w_end = *memory.series(&format!("set.{name}")).unwrap().last().unwrap();
        let exact = w0[i] + (TORQUES_NM[i] - c[i] * lambda) / INERTIAS_KG_M2[i] * 1.0;
        assert!((w_end - exact).abs() < 1e-8 * exact.abs().max(1.0), "{name}: {w_end} vs {exact}");
    }
    let summary = sim.system().mechanics_summary().unwrap_or_default().to_string();
    assert!(summary.contains("degrees of freedom at start: 2"), "{summary}");
}
