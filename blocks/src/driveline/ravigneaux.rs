//! `ravigneaux`: a Ravigneaux compound planetary set (two suns, one ring, one carrier with
//! short and long planets), its kinematics two exact constraints of the network.

use std::borrow::Cow;

use blocksim_engine::mechanics::{CouplingDecl, CouplingKind, CouplingState, Mechanics};

use super::lossy_mesh::{LossyMesh, MeshState, CROSSINGS, MODE_TEXTS};
use super::planetary::carrier_frame_losses;
use super::{flange_with_inertia, member_inertia};
use blocksim_engine::ports::{Coupling, CouplingSpec, Flange, FlangeSpec, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCtx, ModelError, ParamKind, ParamSpec,
    SignalUnit,
};

const fn efficiency(name: &'static str, doc: &'static str) -> ParamSpec {
    ParamSpec::optional(name, ParamKind::Scalar(Some(Dim::DIMENSIONLESS)), "1", doc).bounded(Bound::Fraction)
}

const fn efficiency_backward(name: &'static str, doc: &'static str) -> ParamSpec {
    ParamSpec::omittable(name, ParamKind::Scalar(Some(Dim::DIMENSIONLESS)), doc).bounded(Bound::Fraction)
}

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "ravigneaux",
    category: "driveline",
    summary: "Ravigneaux set: small and large sun, one ring, one carrier with short and long planets",
    description: "The large sun meshes the long planets, which mesh the ring: a simple set, \
        w_l + k_l w_r - (1 + k_l) w_c = 0 with k_l = z_ring / z_sun_large. The small sun meshes \
        the short planets, which mesh the long ones: a double-pinion set, \
        w_s - k_s w_r + (k_s - 1) w_c = 0 with k_s = z_ring / z_sun_small. Two rigid couplings of \
        the network over four flanges (two degrees of freedom). Their constraint torques are the \
        torques the set takes from the small sun (lambda_s) and the large sun (lambda_l); it takes \
        -k_s lambda_s + k_l lambda_l from the ring and (k_s - 1) lambda_s - (1 + k_l) lambda_l from \
        the carrier, which add up to zero with the suns'. Ratios with two members fixed by the \
        rest of the gearbox follow from the two rows (e.g. small sun driven, carrier held, ring \
        out: w_s / w_r = k_s; large sun held: w_s / w_r = (k_s + k_l) / (1 + k_l)). Mesh losses \
        per train, in the carrier's frame as for `planetary`: the train from each sun to the ring \
        passes the ring's share of its row with the factor eta_f while the sun drives it and \
        1/eta_b while the ring does, the carrier taking the difference; each train has the lossy \
        gear's modes (rolling forward or backward, stuck: its sun held to the carrier by the tooth \
        friction), with w_sun - w_c for w_a. (The small sun's train passes three meshes and the \
        large sun's two: give each the product of its meshes' efficiencies.) As the rear set of a \
        Lepelletier six-speed automatic (models/automatic6.toml).",
    params: &[
        ParamSpec::required("z_sun_small", ParamKind::Integer, "teeth on the small sun (short planets)")
            .bounded(Bound::AtLeast(1.0)),
        ParamSpec::required("z_sun_large", ParamKind::Integer, "teeth on the large sun (long planets)")
            .bounded(Bound::AtLeast(1.0)),
        ParamSpec::required("z_ring", ParamKind::Integer, "teeth on the ring (long planets)")
            .bounded(Bound::AtLeast(1.0)),
        member_inertia("J_sun_small", "inertia of the small sun"),
        member_inertia("J_sun_large", "inertia of the large sun"),
        member_inertia("J_ring", "inertia of the ring"),
        member_inertia("J_carrier", "inertia of the carrier with the planets on their orbit"),
        efficiency("efficiency_small", "efficiency eta_f of the train small sun -> ring while the sun drives it"),
        efficiency_backward(
            "efficiency_small_backward",
            "efficiency eta_b of that train while the ring drives it; left out: equal to efficiency_small",
        ),
        efficiency("efficiency_large", "efficiency eta_f of the train large sun -> ring while the sun drives it"),
        efficiency_backward(
            "efficiency_large_backward",
            "efficiency eta_b of that train while the ring drives it; left out: equal to efficiency_large",
        ),
    ],
    outputs: &[
        PortDecl::output("sun_small_torque", "torque the set takes from the small sun").dim(Dim::TORQUE).stage(1),
        PortDecl::output("sun_large_torque", "torque the set takes from the large sun").dim(Dim::TORQUE).stage(1),
        PortDecl::output("ring_torque", "torque the set takes from the ring").dim(Dim::TORQUE).stage(1),
        PortDecl::output("carrier_torque", "torque the set takes from the carrier").dim(Dim::TORQUE).stage(1),
        PortDecl::output("power_loss", "power dissipated in both trains").dim(Dim::POWER).stage(1),
        PortDecl::output("mode_small", "small sun's train: +1 rolling forward, 0 stuck, -1 rolling backward")
            .unit(SignalUnit::NUMBER)
            .dim(Dim::DIMENSIONLESS),
        PortDecl::output("mode_large", "large sun's train: +1 rolling forward, 0 stuck, -1 rolling backward")
            .unit(SignalUnit::NUMBER)
            .dim(Dim::DIMENSIONLESS),
    ],
    flanges: &[
        FlangeSpec { name: "sun_small", doc: "small sun (meshes the short planets)" },
        FlangeSpec { name: "sun_large", doc: "large sun (meshes the long planets)" },
        FlangeSpec { name: "ring", doc: "ring gear (meshes the long planets)" },
        FlangeSpec { name: "carrier", doc: "the common planet carrier" },
    ],
    couplings: &[
        CouplingSpec { name: "short_mesh", doc: "w_s - k_s w_r + (k_s - 1) w_c = 0, always" },
        CouplingSpec { name: "long_mesh", doc: "w_l + k_l w_r - (1 + k_l) w_c = 0, always" },
        CouplingSpec { name: "short_stuck", doc: "w_s - w_c = 0 while the small sun's lossy train sticks" },
        CouplingSpec { name: "long_stuck", doc: "w_l - w_c = 0 while the large sun's lossy train sticks" },
    ],
    ..BlockSpec::EMPTY
};

const SUN_SMALL: Flange = Flange::named(&SPEC, "sun_small");
const SUN_LARGE: Flange = Flange::named(&SPEC, "sun_large");
const RING: Flange = Flange::named(&SPEC, "ring");
const CARRIER: Flange = Flange::named(&SPEC, "carrier");
const MEMBERS: [Flange; 4] = [SUN_SMALL, SUN_LARGE, RING, CARRIER];
const TORQUES: [Output; 4] = [
    Output::named(&SPEC, "sun_small_torque"),
    Output::named(&SPEC, "sun_large_torque"),
    Output::named(&SPEC, "ring_torque"),
    Output::named(&SPEC, "carrier_torque"),
];
const POWER_LOSS: Output = Output::named(&SPEC, "power_loss");

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

/// One sun's train to the ring: its Willis row over [`MEMBERS`], its stuck row, and its
/// mesh modes.
#[derive(Clone)]
struct Train {
    sun: Flange,
    mesh_row: Coupling,
    stuck_row: Coupling,
    mode_output: Output,
    /// Willis's coefficients and their loss coefficients over [`MEMBERS`]: the torque the
    /// set takes from each is `(row + (f - 1) losses) lambda`.
    row: [f64; 4],
    losses: [f64; 4],
    mesh: LossyMesh,
}

impl Train {
    /// The train of `sun` (its flange, then its rows and mode output by name) with the
    /// ring's coefficient `ring` in its row (the carrier's is -(1 + ring)), its mesh's
    /// efficiencies the parameters `efficiencies` (forward, backward) and its
    /// zero-crossing functions from `first_crossing` on.
    fn new(
        ctx: &BuildCtx,
        sun: Flange,
        [mesh_row, stuck_row, mode_output]: [&str; 3],
        ring: f64,
        efficiencies: [&str; 2],
        first_crossing: usize,
    ) -> Result<Train, ModelError> {
        let mut row = [0.0, 0.0, ring, -(1.0 + ring)];
        row[sun.index()] = 1.0;
        let [_, ring_loss, carrier_loss] = carrier_frame_losses(ring);
        Ok(Train {
            sun,
            mesh_row: Coupling::named(&SPEC, mesh_row),
            stuck_row: Coupling::named(&SPEC, stuck_row),
            mode_output: Output::named(&SPEC, mode_output),
            row,
            losses: [0.0, 0.0, ring_loss, carrier_loss],
            mesh: LossyMesh::read(ctx, efficiencies, ZeroCrossing::nth(first_crossing))?,
        })
    }

    fn state(&self, u: &[f64]) -> MeshState {
        MeshState {
            speed: u[self.sun.speed()] - u[CARRIER.speed()],
            speed_scale: u[self.sun.speed()].abs() + u[CARRIER.speed()].abs(),
            mesh_torque: u[self.mesh_row.torque()],
            stuck_torque: u[self.stuck_row.torque()],
        }
    }

    fn couplings(&self) -> [CouplingDecl; 2] {
        let terms: Vec<(Flange, f64)> = MEMBERS.into_iter().zip(self.row).filter(|(_, c)| *c != 0.0).collect();
        let losses: Vec<f64> =
            MEMBERS.iter().zip(self.row).zip(self.losses).filter(|((_, c), _)| *c != 0.0).map(|(_, l)| l).collect();
        let mesh = CouplingDecl::row(self.mesh_row, CouplingKind::Velocity, &terms).with_loss_coefficients(&losses);
        let stuck = CouplingDecl {
            engaged_at_start: false,
            switchable: self.mesh.lossy(),
            ..CouplingDecl::row(self.stuck_row, CouplingKind::Velocity, &[(self.sun, 1.0), (CARRIER, -1.0)])
        };
        [mesh, stuck]
    }
}

#[derive(Clone)]
struct Ravigneaux {
    mechanics: Mechanics,
    trains: [Train; 2],
    /// The set's mode names, by its trains' [`LossyMesh::mode_number`]s (small sun's
    /// times [`MODE_TEXTS`]' length plus large sun's), made once so that naming the mode
    /// at every event check allocates nothing.
    mode_names: Vec<String>,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let z_ring = ctx.integer("z_ring")?;
    for sun in ["z_sun_small", "z_sun_large"] {
        let z_sun = ctx.integer(sun)?;
        if z_ring <= z_sun {
            return Err(
                ctx.error("z_ring", format!("the ring must have more teeth than `{sun}` ({z_ring} <= {z_sun})"))
            );
        }
    }
    let (k_small, k_large) =
        (z_ring as f64 / ctx.integer("z_sun_small")? as f64, z_ring as f64 / ctx.integer("z_sun_large")? as f64);
    let short = Train::new(
        ctx,
        SUN_SMALL,
        ["short_mesh", "short_stuck", "mode_small"],
        -k_small,
        ["efficiency_small", "efficiency_small_backward"],
        0,
    )?;
    let long = Train::new(
        ctx,
        SUN_LARGE,
        ["long_mesh", "long_stuck", "mode_large"],
        k_large,
        ["efficiency_large", "efficiency_large_backward"],
        CROSSINGS.len(),
    )?;
    let [short_mesh, short_stuck] = short.couplings();
    let [long_mesh, long_stuck] = long.couplings();
    let mechanics = Mechanics {
        flanges: vec![
            flange_with_inertia(ctx, SUN_SMALL, "J_sun_small")?,
            flange_with_inertia(ctx, SUN_LARGE, "J_sun_large")?,
            flange_with_inertia(ctx, RING, "J_ring")?,
            flange_with_inertia(ctx, CARRIER, "J_carrier")?,
        ],
        // In the spec's order.
        couplings: vec![short_mesh, long_mesh, short_stuck, long_stuck],
        same_shaft: Vec::new(),
    };
    let mode_names = MODE_TEXTS
        .iter()
        .flat_map(|small| MODE_TEXTS.iter().map(move |large| format!("small sun {small}, large sun {large}")))
        .collect();
    Ok(Box::new(Ravigneaux { mechanics, trains: [short, long], mode_names }))
}

impl Ravigneaux {
    fn lossy(&self) -> bool {
        self.trains.iter().any(|t| t.mesh.lossy())
    }
}

impl Block for Ravigneaux {
    fn mode_name(&self) -> Option<Cow<'_, str>> {
        let [short, long] = &self.trains;
        match (short.mesh.mode_number(), long.mesh.mode_number()) {
            (0, 0) => None,
            (small, large) => Some(self.mode_names[small * MODE_TEXTS.len() + large].as_str().into()),
        }
    }

    fn mechanics(&self) -> Option<Mechanics> {
        Some(self.mechanics.clone())
    }

    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let mut taken = [0.0; 4];
        let mut loss = 0.0;
        for train in &self.trains {
            let s = train.state(ctx.u);
            let factor = train.mesh.factor();
            for (k, t) in taken.iter_mut().enumerate() {
                *t += (train.row[k] + (factor - 1.0) * train.losses[k]) * s.mesh_torque;
            }
            // The stuck row holds the sun to the carrier.
            let friction = train.mesh.friction(&s);
            taken[train.sun.index()] += friction;
            taken[CARRIER.index()] -= friction;
            loss += train.mesh.power_loss(&s);
            y[train.mode_output] = train.mesh.mode_value(&s);
            train.mesh_row.set_state(y, CouplingState { efficiency_factor: factor, ..CouplingState::ENGAGED });
            let stuck = CouplingState::engaged_if(train.mesh.stuck());
            train.stuck_row.set_state(y, stuck);
        }
        for (output, t) in TORQUES.into_iter().zip(taken) {
            y[output] = t;
        }
        y[POWER_LOSS] = loss;
        for member in MEMBERS {
            y[member.torque()] = 0.0;
        }
    }

    // Both trains' functions, or none (an ideal set has no modes).
    fn num_zero_crossings(&self) -> usize {
        if self.lossy() {
            2 * CROSSINGS.len()
        } else {
            0
        }
    }

    fn zero_crossing_direction(&self, index: usize) -> Direction {
        LossyMesh::crossing_direction(index)
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        let train = if index < CROSSINGS.len() { "small" } else { "large" };
        Some(format!("{}_{train}", CROSSINGS[index % CROSSINGS.len()].0))
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        for train in &self.trains {
            train.mesh.zero_crossings(&train.state(ctx.u), z);
        }
    }

    fn has_modes(&self) -> bool {
        self.lossy()
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        for train in &mut self.trains {
            let s = train.state(ev.u);
            train.mesh.on_event(ev, &s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::run;

    /// 1 s of 10 N m on the small sun (0.01 kg m^2) of a 30/38/86 set with the lines
    /// `losses` (efficiencies), the large sun held, a 2 kg m^2 load on the ring, the
    /// carrier free and massless.
    fn small_sun_in_large_sun_held(losses: &str) -> blocksim_engine::MemorySink {
        small_sun_in_large_sun_held_with_events(losses).0
    }

    fn small_sun_in_large_sun_held_with_events(
        losses: &str,
    ) -> (blocksim_engine::MemorySink, Vec<blocksim_engine::EventRecord>) {
        run(&format!(
            r#"
            [simulation]
            stop_time = "1 s"
            solver = {{ method = "dopri5", rtol = 1e-10, atol = 1e-12 }}
            output = {{ step = "1 ms" }}
            [blocks.set]
            type = "ravigneaux"
            z_sun_small = 30
            z_sun_large = 38
            z_ring = 86
            J_sun_small = "0.01 kg*m^2"
            {losses}
            [blocks.ground]
            type = "fixed"
            [blocks.out]
            type = "inertia"
            J = "2 kg*m^2"
            [blocks.drive]
            type = "torque_source"
            [blocks.torque]
            type = "constant"
            value = "10 N*m"
            [connections]
            c = ["torque.out -> drive.tau", "drive.flange -- set.sun_small", "set.sun_large -- ground.flange",
                 "set.ring -- out.flange"]
            "#
        ))
    }

    /// The set's mode names both trains' modes, an ideal train's as "ideal": at rest at
    /// the start the small sun's train sticks, then breaks away forward under the drive.
    #[test]
    fn modes_are_named_by_both_trains() {
        let (_, events) = small_sun_in_large_sun_held_with_events("efficiency_small = 0.9");
        let modes: Vec<(Option<&str>, Option<&str>)> = events
            .iter()
            .filter(|e| e.block == "set")
            .map(|e| (e.mode_before.as_deref(), e.mode_after.as_deref()))
            .collect();
        assert!(!modes.is_empty(), "the set changes mode");
        for (before, after) in &modes {
            for name in [before, after] {
                let name = name.expect("a lossy set has modes");
                assert!(name.starts_with("small sun ") && name.ends_with(", large sun ideal"), "{name}");
            }
        }
        let (rolling, stuck) = (
            Some("small sun rolling forward, power a -> b, large sun ideal"),
            Some("small sun stuck, large sun ideal"),
        );
        assert_eq!(modes, [(rolling, stuck), (stuck, rolling)]);
        let (_, both) = small_sun_in_large_sun_held_with_events("efficiency_small = 0.9\nefficiency_large = 0.95");
        let named: Vec<&str> =
            both.iter().filter(|e| e.block == "set").filter_map(|e| e.mode_after.as_deref()).collect();
        assert!(!named.is_empty() && named.iter().all(|n| !n.contains("ideal")), "{named:?}");
    }

    #[test]
    fn small_sun_in_large_sun_held_ring_out() {
        let mem = small_sun_in_large_sun_held("");
        let last = |signal: &str| mem.rows.last().unwrap()[mem.column(signal).unwrap()];
        // Large sun held: w_c = k_l / (1 + k_l) w_r; then the short mesh gives
        // w_s = k_s w_r - (k_s - 1) w_c = i w_r with i = (k_s + k_l) / (1 + k_l).
        let (k_s, k_l) = (86.0 / 30.0, 86.0 / 38.0);
        let i = (k_s + k_l) / (1.0 + k_l);
        // Power balance of the ideal set: T w_s = J_s w_s dw_s + J_out w_r dw_r.
        let accel_ring = i * 10.0 / (2.0 + i * i * 0.01);
        assert!((last("out.w") - accel_ring).abs() < 1e-9, "{} vs {accel_ring}", last("out.w"));
        let taken: f64 =
            ["sun_small", "sun_large", "ring", "carrier"].iter().map(|m| last(&format!("set.{m}_torque"))).sum();
        assert!(taken.abs() < 1e-9, "the torques the set takes add up to zero: {taken}");
        assert!(last("set.carrier_torque").abs() < 1e-9, "the free massless carrier carries no torque");
    }

    #[test]
    fn lossy_trains_dissipate_what_the_drive_puts_in_beyond_the_kinetic_energy() {
        // Both trains lossy, and one (the other train ideal, without modes).
        for losses in ["efficiency_small = 0.9\nefficiency_large = 0.95", "efficiency_small = 0.9"] {
            lossy_set_balances(losses);
        }
    }

    fn lossy_set_balances(losses: &str) {
        let mem = small_sun_in_large_sun_held(losses);
        let series = |name: &str| mem.series(name).unwrap();
        let (sun, ring) = (series("set.sun_small_torque"), series("set.ring_torque"));
        let (large, carrier) = (series("set.sun_large_torque"), series("set.carrier_torque"));
        for i in 0..sun.len() {
            assert!((sun[i] + large[i] + ring[i] + carrier[i]).abs() < 1e-12 * sun[i].abs().max(1.0));
        }
        // The drive's work = kinetic energy of the sun and the load + the trains' heat
        // (trapezoidal on the 1 ms grid; every signal is linear in t here).
        let (times, loss, w_ring) = (&mem.times, series("set.power_loss"), series("out.w"));
        let heat: f64 = (1..times.len()).map(|i| 0.5 * (loss[i] + loss[i - 1]) * (times[i] - times[i - 1])).sum();
        let (k_s, k_l) = (86.0 / 30.0, 86.0 / 38.0);
        let i = (k_s + k_l) / (1.0 + k_l);
        let w_r = *w_ring.last().unwrap();
        let w_s = i * w_r;
        let (work, kinetic) = (10.0 * 0.5 * w_s, 0.5 * 0.01 * w_s * w_s + 0.5 * 2.0 * w_r * w_r);
        assert!(heat > 0.01 * work, "the trains lose: heat {heat} of work {work}");
        assert!((work - kinetic - heat).abs() < 1e-9 * work, "work {work}, kinetic {kinetic}, heat {heat}");
        // Lossless, the ring would accelerate faster.
        let ideal = i * 10.0 / (2.0 + i * i * 0.01);
        assert!(w_r < ideal, "{w_r} vs the ideal set's {ideal}");
    }
}
