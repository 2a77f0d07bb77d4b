//! `gear` and `final_drive`: an ideal or lossy fixed ratio between two shafts.

use std::borrow::Cow;

use super::lossy_mesh::{LossyMesh, MeshState, CROSSINGS};
use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, FlangeDecl, Mechanics};
use blocksim_engine::ports::{Coupling, CouplingSpec, Flange, FlangeSpec, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCtx, ModelError, ParamKind, ParamSpec,
    Ports, SignalUnit,
};

const DESCRIPTION: &str = "Rigid coupling w_a = i w_b (i = ratio, input speed over output speed): a \
    constraint of the network, so the inertia on flange_b appears on flange_a as J_b / i^2 (seed 000, \
    eq. 1-3: the (J_s1 + J_s2)/i_g^2 terms). The mesh torque lambda leaves flange_a; flange_b gets \
    i eta_f lambda while power flows from a to b (lambda w_a > 0) and i lambda / eta_b while it flows \
    back, so the loss (1 - eta_f) |P_a| or (1/eta_b - 1) |P_a| is always dissipated. A lossy gear has \
    the three modes of the Modelica LossyGear (Pelchen 2002): rolling forward (w_a > 0), rolling \
    backward (w_a < 0), and stuck. Rolling, the direction of power flow is a mode too, switched at \
    the zero crossing of lambda: the factor never comes from a sign function inside the equations. \
    When w_a reaches zero the mesh sticks: a second row w_a = 0 holds it, and the tooth friction \
    tau_s (the torque that row takes from flange_a; lambda = mesh + tau_s is the torque flange_a \
    gives the gear) stays within the loss the rolling modes would have, (1 - 1/eta_b) lambda <= \
    tau_s <= (1 - eta_f) lambda for lambda > 0 and (1 - eta_f) lambda <= tau_s <= (1 - 1/eta_b) \
    lambda for lambda < 0. It rolls again, forward above the upper bound and backward below the \
    lower one, when tau_s leaves that band (zero crossings). With eta_f = eta_b = 1 the block has no \
    modes. Outputs: the torque taken from flange_a (lambda), the torque delivered to flange_b, the \
    power loss, and the mode (+1 rolling forward, 0 stuck, -1 rolling backward, as Modelica's \
    gear.mode). Backlash: the mesh itself is rigid; for play in the teeth put a `shaft` with \
    `backlash` (and the tooth stiffness as its k) on flange_a, which is the same dead band referred \
    to the input side.";

const PARAMS: &[ParamSpec] = &[
    ParamSpec::required("ratio", ParamKind::Scalar(Some(Dim::DIMENSIONLESS)), "i = w_a / w_b; nonzero")
        .bounded(Bound::Finite),
    ParamSpec::optional(
        "efficiency",
        ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
        "1",
        "mesh efficiency eta_f while power flows from a to b",
    )
    .bounded(Bound::Fraction),
    ParamSpec::omittable(
        "efficiency_backward",
        ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
        "mesh efficiency eta_b while power flows from b to a; left out: equal to efficiency",
    )
    .bounded(Bound::Fraction),
];

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "gear",
    category: "driveline",
    summary: "Fixed gear ratio between two shafts, with mesh efficiency by direction of power flow",
    description: DESCRIPTION,
    params: PARAMS,
    outputs: &[
        PortDecl::output("torque", "torque taken from flange_a (lambda)").dim(Dim::TORQUE).stage(1),
        PortDecl::output("torque_out", "torque delivered to flange_b").dim(Dim::TORQUE).stage(1),
        PortDecl::output("power_loss", "dissipated power").dim(Dim::POWER).stage(1),
        PortDecl::output("mode", "+1 rolling forward, 0 stuck, -1 rolling backward (an ideal gear: sign of w_a)")
            .unit(SignalUnit::NUMBER)
            .dim(Dim::DIMENSIONLESS),
    ],
    flanges: &[
        FlangeSpec { name: "flange_a", doc: "input shaft (w_a = i w_b)" },
        FlangeSpec { name: "flange_b", doc: "output shaft" },
    ],
    couplings: &[
        CouplingSpec { name: "mesh", doc: "w_a - i w_b = 0, always" },
        CouplingSpec { name: "stuck", doc: "w_a = 0 while a lossy mesh sticks; never for an ideal gear" },
    ],
    ..BlockSpec::EMPTY
};

/// The same block under the name a driveline layout reads best with: the same ports, so
/// the handles below serve both.
pub const FINAL_DRIVE_SPEC: BlockSpec = BlockSpec {
    type_name: "final_drive",
    summary: "Final drive (axle) reduction: a gear between propeller shaft and wheels",
    ..SPEC
};

const TORQUE: Output = Output::named(&SPEC, "torque");
const TORQUE_OUT: Output = Output::named(&SPEC, "torque_out");
const POWER_LOSS: Output = Output::named(&SPEC, "power_loss");
const MODE: Output = Output::named(&SPEC, "mode");
const FLANGE_A: Flange = Flange::named(&SPEC, "flange_a");
const FLANGE_B: Flange = Flange::named(&SPEC, "flange_b");
const MESH: Coupling = Coupling::named(&SPEC, "mesh");
const STUCK: Coupling = Coupling::named(&SPEC, "stuck");

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };
pub const FINAL_DRIVE_TYPE: BlockType = BlockType { spec: &FINAL_DRIVE_SPEC, build };

#[derive(Clone)]
struct Gear {
    mechanics: Mechanics,
    ratio: f64,
    mesh: LossyMesh,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let ratio = ctx.scalar("ratio")?;
    if ratio == 0.0 {
        return Err(ctx.error("ratio", "the ratio must be nonzero"));
    }
    let mesh = LossyMesh::read(ctx, ["efficiency", "efficiency_backward"], ZeroCrossing::nth(0))?;
    let stuck = CouplingDecl {
        engaged_at_start: false,
        switchable: mesh.lossy(),
        ..CouplingDecl::between(STUCK, CouplingKind::Velocity, FLANGE_A, None, 1.0)
    };
    let mechanics = Mechanics {
        flanges: vec![FlangeDecl::new(FLANGE_A), FlangeDecl::new(FLANGE_B)],
        couplings: vec![CouplingDecl::between(MESH, CouplingKind::Velocity, FLANGE_A, Some(FLANGE_B), ratio), stuck],
        same_shaft: Vec::new(),
    };
    Ok(Box::new(Gear { mechanics, ratio, mesh }))
}

impl Gear {
    fn mesh_state(u: &[f64]) -> MeshState {
        MeshState {
            speed: u[FLANGE_A.speed()],
            speed_scale: u[FLANGE_B.speed()],
            mesh_torque: u[MESH.torque()],
            stuck_torque: u[STUCK.torque()],
        }
    }
}

impl Block for Gear {
    fn mode_name(&self) -> Option<Cow<'_, str>> {
        self.mesh.mode_name()
    }

    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    /// The torques come from the network's coupling rows, the loss and mode also from the
    /// input speed; the flange torques are zero (the rows carry the mesh) and the coupling
    /// states follow the mode. Nothing reads the angles: without this, every flange
    /// torque on a gear's shafts would seem to read them, and the Jacobian's pattern would
    /// join each shaft's angle to every acceleration of its train.
    fn output_reads(&self, ports: &Ports) -> Option<Vec<Vec<usize>>> {
        let (mesh, stuck, speed) = (MESH.torque(), STUCK.torque(), FLANGE_A.speed());
        let mut reads = ports.output_reads(&[
            (TORQUE, &[mesh, stuck]),
            (TORQUE_OUT, &[mesh]),
            (POWER_LOSS, &[mesh, speed]),
            (MODE, &[speed]),
            (FLANGE_A.torque(), &[]),
            (FLANGE_B.torque(), &[]),
        ]);
        // The couplings' states, after the last flange's torque.
        reads[FLANGE_B.torque().index() + 1..].iter_mut().for_each(Vec::clear);
        Some(reads)
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let s = Gear::mesh_state(ctx.u);
        let factor = self.mesh.factor();
        y[TORQUE] = self.mesh.lambda(&s);
        y[TORQUE_OUT] = self.ratio * factor * s.mesh_torque;
        y[POWER_LOSS] = self.mesh.power_loss(&s);
        y[MODE] = self.mesh.mode_value(&s);
        y[FLANGE_A.torque()] = 0.0;
        y[FLANGE_B.torque()] = 0.0;
        MESH.set_state(y, CouplingState { efficiency_factor: factor, ..CouplingState::ENGAGED });
        STUCK.set_state(y, CouplingState::engaged_if(self.mesh.stuck()));
    }

    fn num_zero_crossings(&self) -> usize {
        self.mesh.num_crossings()
    }

    fn zero_crossing_direction(&self, index: usize) -> Direction {
        LossyMesh::crossing_direction(index)
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        Some(CROSSINGS[index].0.into())
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        self.mesh.zero_crossings(&Gear::mesh_state(ctx.u), z);
    }

    fn has_modes(&self) -> bool {
        self.mesh.lossy()
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        let s = Gear::mesh_state(ev.u);
        self.mesh.on_event(ev, &s);
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{assert_output_reads_hold, full_ports, run};
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::EventCause;

    #[test]
    fn outputs_read_what_they_declare_in_every_mode() {
        for params in ["ratio = 3", "ratio = 3\nefficiency = 0.9\nefficiency_backward = 0.6"] {
            let mut block = build_block(&TYPE, params).unwrap_or_else(|e| panic!("{}", e.message));
            let inputs = full_ports(block.as_ref(), &SPEC).inputs.len();
            let mut modes = std::collections::BTreeSet::new();
            // Rolling forward, backward, and at rest with a small mesh torque (stuck).
            for (speed, mesh_torque) in [(30.0, 5.0), (-30.0, 5.0), (0.0, 1e-3)] {
                let mut u: Vec<f64> = (0..inputs).map(|i| 1.0 + i as f64).collect();
                u[FLANGE_A.speed()] = speed;
                u[FLANGE_B.speed()] = speed / 3.0;
                u[MESH.torque()] = mesh_torque;
                let mut messages = Vec::new();
                block.on_event(&mut EventCtx::new(0.0, EventCause::ModeCheck, &mut [], &u, &mut messages));
                modes.insert(block.mode_name().map(|m| m.into_owned()));
                assert_output_reads_hold(block.as_ref(), &SPEC, &[], &u);
            }
            assert!(modes.len() >= 2 || !params.contains("efficiency"), "modes reached: {modes:?}");
        }
    }

    /// Inertias J_a = 0.5 and J_b = 2 kg m^2 at rest through a gear of ratio 3 with
    /// efficiencies 0.9 forward and 0.6 backward, a constant torque of 4 N m on the shaft
    /// `driven` ("a" or "b"), its power loss heating a housing; returns the state after
    /// 1 s and the gear's events.
    fn spin_up(driven: &str) -> (SpunUp, Vec<String>) {
        let (mem, events) = run(&format!(
            "[simulation]\nstop_time = \"1 s\"\nsolver = {{ method = \"dopri5\", rtol = 1e-10, atol = 1e-12 }}\n\
             [blocks.a]\ntype = \"inertia\"\nJ = \"0.5 kg*m^2\"\n\
             [blocks.b]\ntype = \"inertia\"\nJ = \"2 kg*m^2\"\n\
             [blocks.gear]\ntype = \"gear\"\nratio = 3\nefficiency = 0.9\nefficiency_backward = 0.6\n\
             [blocks.tau]\ntype = \"constant\"\nvalue = \"4 N*m\"\n\
             [blocks.drive]\ntype = \"torque_source\"\n\
             [blocks.housing]\ntype = \"thermal_mass\"\nC = \"500 J/K\"\ncooling = false\n\
             [connections]\nc = [\"a.flange_b -- gear.flange_a\", \"gear.flange_b -- b.flange_a\", \
             \"drive.flange -- {driven}.flange_a\", \"tau.out -> drive.tau\", \"gear.power_loss -> housing.heat_in\"]\n"
        ));
        let last = |signal: &str| *mem.series(signal).unwrap().last().unwrap();
        let spun = SpunUp { w_b: last("b.w"), heat_j: last("housing.energy") };
        (spun, events.into_iter().filter(|e| e.block == "gear").map(|e| e.message).collect())
    }

    /// After 1 s: the output's speed and the heat the gear gave its housing.
    struct SpunUp {
        w_b: f64,
        heat_j: f64,
    }

    #[test]
    fn from_rest_it_breaks_away_at_once_and_rolls_with_the_efficiency_of_its_power_flow() {
        let (i, j_a, j_b, tau) = (3.0, 0.5, 2.0, 4.0);
        // Driven on a: J_b dw_b/dt = i eta_f lambda, J_a dw_a/dt = tau - lambda, w_a = i w_b.
        let (spun, events) = spin_up("a");
        let exact = i * 0.9 * tau / (j_b + i * i * 0.9 * j_a);
        assert!((spun.w_b - exact).abs() < 1e-9 * exact, "driven on a: w_b {}, exact {exact}", spun.w_b);
        // The loss (1 - eta_f) lambda w_a heats the housing: lambda = tau - J_a dw_a/dt is
        // constant and w_a = i w_b rises linearly, so the heat is half the final loss.
        let lambda = tau - j_a * i * exact;
        let heat = 0.5 * (1.0 - 0.9) * lambda * i * exact;
        assert!((spun.heat_j - heat).abs() < 1e-9 * heat, "heat {}, closed form {heat}", spun.heat_j);
        assert!(events[0].starts_with("stuck") && events[1].starts_with("breakaway, rolling forward, power a -> b"));
        // Driven on b, power flows back: J_b dw_b/dt = tau + i lambda / eta_b, lambda = -J_a i dw_b/dt.
        let (spun, events) = spin_up("b");
        let exact = tau / (j_b + i * i * j_a / 0.6);
        assert!((spun.w_b - exact).abs() < 1e-9 * exact, "driven on b: w_b {}, exact {exact}", spun.w_b);
        // Backward, the loss is (1/eta_b - 1) |lambda w_a| with lambda = -J_a i dw_b/dt.
        let loss = (1.0 / 0.6 - 1.0) * j_a * i * exact * i * exact;
        assert!((spun.heat_j - 0.5 * loss).abs() < 1e-9 * loss, "heat {}, closed form {}", spun.heat_j, 0.5 * loss);
        assert!(events[1].starts_with("breakaway, rolling forward, power b -> a"), "{events:?}");
        assert_eq!(events.len(), 2, "{events:?}");
    }
}
