//! Evaluations of the hydraulics blocks against analytic and published references.

use super::common;

use std::path::PathBuf;

use blocksim_engine::{prepare, MemorySink, Simulation};
use blocksim_solvers::{Jacobian, Method, OdeSystem};

use common::{model_path, run_ok, Outcome};

/// Writes `text` as a model file in a directory of its own (tests run in parallel);
/// returns the directory (the file lasts as long as it) and the path.
fn scratch_model(name: &str, text: &str) -> (common::Scratch, PathBuf) {
    let dir = common::Scratch::new(&format!("hydraulics-{name}"));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).expect("write model");
    (dir, path)
}

fn run_path(path: &std::path::Path) -> Outcome {
    let out = common::run_model(path, &[], None, &mut []).unwrap_or_else(|e| panic!("{}", e.render()));
    if let Err(e) = &out.result.outcome {
        panic!("{} failed: {e}", path.display());
    }
    out
}

/// Runs a model with its solver replaced.
fn run_with(relative: &str, method: Method, step: Option<f64>) -> Outcome {
    let library = blocksim_blocks::library();
    let mut sim =
        Simulation::from_path(model_path(relative), &[], &library).unwrap_or_else(|e| panic!("{}", e.render()));
    let spec = sim.spec_mut();
    spec.solver.method = method;
    spec.solver.options.step = step;
    let mut memory = MemorySink::default();
    let result = sim.run(&mut [&mut memory]);
    if let Err(e) = &result.outcome {
        panic!("{relative} with {method:?} failed: {e}");
    }
    Outcome { memory, result }
}

const RHO: f64 = 813.79;

/// Turbulent orifice law with the laminar region of the blocks (seed 002 eq. 3.5).
fn orifice_law(dp: f64, area: f64, cd: f64, transition: f64) -> f64 {
    let k = cd * area * (2.0 / RHO).sqrt();
    if dp.abs() >= transition {
        k * dp.abs().sqrt() * dp.signum()
    } else {
        k * dp / transition.sqrt()
    }
}

#[test]
fn orifice_and_leakage_flows_match_their_formulas() {
    // p_a sweeps -20 .. +20 bar against p_b = 1 bar, through both laws' regions.
    let (_dir, path) = scratch_model(
        "restrictions",
        r#"
[simulation]
stop_time = "1 s"
solver = { method = "rk4", step = "10 ms" }
output = { step = "10 ms" }

[blocks.sweep]
type = "ramp"
slope = "40 bar/s"
initial = "-20 bar"
start_time = "0 s"

[blocks.upstream]
type = "pressure_source"
source = "input"

[blocks.downstream]
type = "tank"

[blocks.orifice]
type = "orifice"
diameter = "1.2 mm"
transition_pressure = "0.5 bar"

[blocks.clearance]
type = "leakage"
diameter = "8 mm"
radial_clearance = "5 um"
transition_pressure = "0.5 bar"

[blocks.annulus]
type = "leakage"
law = "laminar"
diameter = "8 mm"
radial_clearance = "5 um"
length = "4 mm"
viscosity = "0.02 Pa*s"

[connections]
c = [
  "sweep.out -> upstream.p_command",
  "upstream.p -> orifice.p_a, clearance.p_a, annulus.p_a",
  "downstream.p -> orifice.p_b, clearance.p_b, annulus.p_b",
]
"#,
    );
    let out = run_path(&path);
    let p_a = out.series("upstream.p");
    let (q_orifice, q_clearance, q_annulus) =
        (out.series("orifice.q"), out.series("clearance.q"), out.series("annulus.q"));
    let orifice_area = std::f64::consts::PI * 1.2e-3f64.powi(2) / 4.0;
    let clearance_area = std::f64::consts::PI * 8e-3 * 5e-6;
    let conductance = std::f64::consts::PI * 8e-3 * 5e-6f64.powi(3) / (12.0 * 0.02 * 4e-3);
    let mut worst: f64 = 0.0;
    let mut laminar_points = 0;
    for (i, &t) in out.memory.times.iter().enumerate() {
        let dp = p_a[i] - 1e5;
        assert!((p_a[i] - (-20e5 + 40e5 * t)).abs() < 1e-6, "sweep at {t}");
        laminar_points += usize::from(dp.abs() < 0.5e5);
        let exact =
            [orifice_law(dp, orifice_area, 0.7, 0.5e5), orifice_law(dp, clearance_area, 0.7, 0.5e5), conductance * dp];
        for (q, e) in [q_orifice[i], q_clearance[i], q_annulus[i]].iter().zip(exact) {
            worst = worst.max((q - e).abs() / e.abs().max(1e-12));
        }
    }
    assert!(laminar_points >= 2, "the sweep must cross the laminar region");
    println!("restriction flows: worst relative error {worst:.2e} over {} points", out.memory.times.len());
    assert!(worst < 1e-12, "{worst:e}");
}

#[test]
fn closed_volume_pressure_rises_as_the_analytic_value() {
    // A constant 0.1 L/min into a closed 0.5 L volume: p = p0 + beta q t / V (linear);
    // a second, piston-driven volume with no flow, its piston withdrawn at constant speed:
    // dp/dt = -beta A v / (V0 + A v t), p = p0 - beta ln(1 + A v t / V0); the third is
    // drained at constant flow and cavitates at t* = (p0 - p_vap) V / (beta q).
    let (_dir, path) = scratch_model(
        "closed_volume",
        r#"
[simulation]
stop_time = "2 s"
solver = { method = "radau5", rtol = 1e-10, atol = 1e-10 }
output = { step = "20 ms" }

[blocks.feed]
type = "constant"
value = "0.1 lpm"

[blocks.volume]
type = "hydraulic_volume"
volume = "0.5 L"
bulk_modulus = "15000 bar"
p0 = "1 bar"

[blocks.stroke]
type = "ramp"
slope = "1 mm/s"
start_time = "0 s"

[blocks.speed]
type = "constant"
value = "1 mm/s"

[blocks.expanding]
type = "hydraulic_volume"
volume = "20 cm^3"
piston_area = "2 cm^2"
inflows = 0
bulk_modulus = "15000 bar"
p0 = "50 bar"
vapour_pressure = "-inf"

[blocks.drain]
type = "constant"
value = "0.05 lpm"

[blocks.drained]
type = "hydraulic_volume"
volume = "1 L"
inflows = 0
outflows = 1
bulk_modulus = "15000 bar"
p0 = "10 bar"
vapour_pressure = "0.1 bar"

[connections]
c = [
  "feed.out -> volume.q",
  "stroke.out -> expanding.x",
  "speed.out -> expanding.v",
  "drain.out -> drained.qout",
]
"#,
    );
    let out = run_path(&path);
    let (beta, q) = (15000e5, 0.1e-3 / 60.0);
    let (a, v, v0) = (2e-4, 1e-3, 20e-6);
    let p = out.series("volume.p");
    let p_expanding = out.series("expanding.p");
    let (mut worst, mut worst_expanding): (f64, f64) = (0.0, 0.0);
    for (i, &t) in out.memory.times.iter().enumerate() {
        let exact = 1e5 + beta * q * t / 0.5e-3;
        worst = worst.max((p[i] - exact).abs() / exact);
        let exact = 50e5 - beta * (1.0 + a * v * t / v0).ln();
        worst_expanding = worst_expanding.max((p_expanding[i] - exact).abs() / 50e5);
    }
    println!(
        "closed volume: final p = {:.6} bar (exact {:.6} bar), worst relative error {worst:.2e}; \
         piston-driven volume: worst error {worst_expanding:.2e} of p0",
        p.last().unwrap() / 1e5,
        (1e5 + beta * q * 2.0 / 0.5e-3) / 1e5
    );
    assert!(worst < 1e-9, "{worst:e}");
    assert!(worst_expanding < 1e-7, "{worst_expanding:e}");

    let cavitation = (10e5 - 0.1e5) * 1e-3 / (beta * 0.05e-3 / 60.0);
    let events: Vec<_> = out.result.events.iter().filter(|e| e.block == "drained").collect();
    assert_eq!(events.len(), 1, "{events:?}");
    assert!(events[0].message.contains("cavitation"), "{}", events[0].message);
    assert!((events[0].t - cavitation).abs() < 1e-6, "cavitation at {} s, exact {cavitation} s", events[0].t);
    let p_drained = out.series("drained.p");
    assert!((p_drained.last().unwrap() - 0.1e5).abs() < 1e-9, "held at the vapour pressure");
}

#[test]
fn analytic_jacobian_of_a_hydraulic_circuit_matches_finite_differences() {
    // Only hydraulic blocks, so the engine assembles the Jacobian from their partials.
    let (_dir, path) = scratch_model(
        "jacobian_circuit",
        r#"
[simulation]
stop_time = "0.1 s"
solver = { method = "radau5" }

[blocks.line]
type = "pressure_source"
pressure = "20 bar"

[blocks.sump]
type = "tank"

[blocks.feed]
type = "orifice"
diameter = "1 mm"

[blocks.chamber]
type = "hydraulic_volume"
volume = "2 cm^3"
piston_area = "1 cm^2"
inflows = 1
outflows = 2
p0 = "5 bar"

[blocks.seal]
type = "leakage"
diameter = "11.3 mm"
radial_clearance = "10 um"
law = "laminar"

[blocks.relief]
type = "spool_port"
diameter = "4 mm"
radial_clearance = "3 um"
overlap = "1 mm"

[blocks.plunger]
type = "piston"
mass = "50 g"
areas = ["1 cm^2", "-1 cm^2"]
spring_stiffness = "20000 N/m"
spring_preload = "10 N"
damping = "20 N*s/m"
friction_force = "1 N"
friction_velocity = "1 cm/s"

[connections]
c = [
  "line.p -> feed.p_a",
  "chamber.p -> feed.p_b, seal.p_a, relief.p_a, plunger.p1",
  "sump.p -> seal.p_b, relief.p_b, plunger.p2",
  "feed.q -> chamber.q",
  "seal.q -> chamber.qout1",
  "relief.q -> chamber.qout2",
  "plunger.x -> chamber.x, relief.x",
  "plunger.v -> chamber.v",
]
"#,
    );
    let lib = blocksim_blocks::library();
    let mut p = prepare(&path, &[], &lib).unwrap_or_else(|e| panic!("{}", e.render()));
    let sys = &mut p.system;
    let n = sys.n_states();
    assert_eq!(n, 3);
    for x in [[8e5, 1.4e-3, 0.05], [3e5, 0.2e-3, -0.02]] {
        let mut jac = Jacobian::zeros(n);
        assert!(sys.jacobian(0.0, &x, &mut jac).unwrap(), "analytic Jacobian available");
        let mut f0 = vec![0.0; n];
        sys.rhs(0.0, &x, &mut f0).unwrap();
        for j in 0..n {
            let h = 1e-7 * x[j].abs();
            let mut xp = x;
            xp[j] += h;
            let mut f1 = vec![0.0; n];
            sys.rhs(0.0, &xp, &mut f1).unwrap();
            for i in 0..n {
                let fd = (f1[i] - f0[i]) / h;
                let a = jac.get(i, j);
                assert!((a - fd).abs() <= 1e-5 * fd.abs().max(1.0), "at {x:?}: J[{i}][{j}] analytic {a}, FD {fd}");
            }
        }
    }
}

/// Seed 000's actuator settles where A_p (u + P_c - P_atm) = K_p (x + x_p0) + k_pack (x - x_c).
fn actuator_end_state() -> (f64, f64) {
    let (ap, kp, xp0, k_pack, xc) = (0.00704, 151180.0, 0.00357, 1e7, 2e-3);
    let pc = std::f64::consts::PI * RHO * (2000.0 * std::f64::consts::PI / 30.0f64).powi(2) / ap
        * ((63.9572e-3f64.powi(4) - 43.0022e-3f64.powi(4)) / 4.0
            - 37.3126e-3f64.powi(2) * (63.9572e-3f64.powi(2) - 43.0022e-3f64.powi(2)) / 2.0);
    let x = (ap * (10e5 + pc - 1e5) - kp * xp0 + k_pack * xc) / (kp + k_pack);
    (x, k_pack * (x - xc))
}

#[test]
fn clutch_actuator_step_ode14x_against_radau5() {
    let model = "models/hydraulics/clutch_actuator_step.toml";
    let reference = run_ok(model);
    let (x_end, force_end) = actuator_end_state();
    let x = reference.series("actuator.x");
    let force = reference.series("actuator.normal_force");
    let p = reference.series("actuator.p");
    println!(
        "actuator end state (radau5): x = {:.6} mm (analytic {:.6} mm), F_N = {:.3} N (analytic {:.3} N), p = {:.6} bar",
        x.last().unwrap() * 1e3,
        x_end * 1e3,
        force.last().unwrap(),
        force_end,
        p.last().unwrap() / 1e5
    );
    assert!((x.last().unwrap() - x_end).abs() < 1e-9, "settled stroke");
    assert!((force.last().unwrap() - force_end).abs() < 1e-2, "settled normal force");
    let touch = reference.result.events.iter().find(|e| e.message.contains("touches")).expect("contact event");
    let leave = reference.result.events.iter().find(|e| e.message.contains("left stop")).expect("leaves its stop");
    assert!(leave.t < touch.t && touch.t < 0.3, "leaves at {} s, touches at {} s", leave.t, touch.t);

    let fixed = run_with(model, Method::Ode14x, Some(1e-4));
    assert_eq!(fixed.memory.times.len(), reference.memory.times.len());
    let mut worst = [0.0f64; 3];
    let mut worst_at = [0.0f64; 3];
    let scales = [x_end, force_end, 10e5];
    for (k, name) in ["actuator.x", "actuator.normal_force", "actuator.p"].iter().enumerate() {
        let (a, b) = (fixed.series(name), reference.series(name));
        for i in 0..a.len() {
            let deviation = (a[i] - b[i]).abs() / scales[k];
            if fixed.memory.times[i] == reference.memory.times[i] && deviation > worst[k] {
                worst[k] = deviation;
                worst_at[k] = fixed.memory.times[i];
            }
        }
    }
    // The step excites the piston on the fluid spring (about 10 kHz); ode14x at 0.1 ms
    // damps that ringing in the first milliseconds instead of resolving it.
    let (p_fixed, p_reference) = (fixed.series("actuator.p"), reference.series("actuator.p"));
    let settled_p = (0..p_fixed.len())
        .filter(|&i| fixed.memory.times[i] >= 5e-3 && fixed.memory.times[i] == reference.memory.times[i])
        .map(|i| (p_fixed[i] - p_reference[i]).abs() / 10e5)
        .fold(0.0, f64::max);
    println!("worst deviations at t = {worst_at:?} s; p after 5 ms: {settled_p:.2e}");
    assert!(settled_p < 1e-3, "{settled_p:e}");
    println!(
        "ode14x (0.1 ms) vs radau5 (rtol 1e-9): worst deviation x {:.2e}, F_N {:.2e}, p {:.2e} (of the end values / 10 bar); \
         ode14x touch at {:.6} s vs radau5 {:.6} s",
        worst[0],
        worst[1],
        worst[2],
        fixed.result.events.iter().find(|e| e.message.contains("touches")).map_or(f64::NAN, |e| e.t),
        touch.t
    );
    assert!(worst[0] < 1e-4 && worst[1] < 1e-4 && worst[2] < 2e-2, "{worst:?}");
}

#[test]
fn vfs_clutch_pressure_follows_its_command_in_steady_state() {
    let out = run_ok("models/hydraulics/vfs_clutch_circuit.toml");
    let times = &out.memory.times;
    let command = out.series("command.out");
    let clutch = out.series("clutch.p");
    let valve = out.series("valve/output.p");
    let stroke = out.series("clutch_piston.x");
    // Bound on the steady-state error: the driver calibrates at the middle of the port
    // window (0.23 .. 0.27 mm); with no load flow the spool settles where inlet and
    // exhaust flows balance, inside the window, so at most 20 um from where the driver
    // assumed it. Over 20 um the spring (3000 N/m) and the solenoid map's position slope
    // (2 % of 25 N/A per mm at up to 0.75 A: 375 N/m) shift the force balance by
    // 3375 N/m * 20 um = 0.0675 N, i.e. 0.0675 N / A_fb (19.6 mm^2) = 0.034 bar.
    let a_fb = std::f64::consts::PI / 4.0 * 25e-6;
    let bound = (3000.0 + 375.0) * 0.02e-3 / a_fb;
    let spool = out.series("valve/spool.x");
    let mut report = Vec::new();
    for t_check in [0.35, 0.65, 0.95] {
        let i = times.iter().position(|t| (t - t_check).abs() < 1e-9).expect("grid point");
        let target = command[i] + 1e5;
        let error = clutch[i] - target;
        report.push(format!(
            "t = {t_check} s: command {:.3} bar, clutch {:.4} bar (error {:+.4} bar), valve {:.4} bar",
            command[i] / 1e5,
            clutch[i] / 1e5 - 1.0,
            error / 1e5,
            valve[i] / 1e5 - 1.0
        ));
        assert!(error.abs() < bound, "{}", report.join("\n"));
        assert!((clutch[i] - valve[i]).abs() < 1e3, "no flow to a clutch at rest");
        // Settled: the last 50 ms stay within a tenth of the bound.
        let window = &clutch[i - 50..=i];
        let spread = window.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - window.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(spread < 0.1 * bound, "still moving at {t_check} s: spread {spread} Pa");
        assert!((stroke[i] - 1.5e-3).abs() < 1e-12, "the piston holds against the pack");
        assert!(spool[i] > 0.23e-3 && spool[i] < 0.27e-3, "spool in its port window: {} mm", spool[i] * 1e3);
    }
    println!("VFS clutch circuit (bound {:.4} bar):\n{}", bound / 1e5, report.join("\n"));
}
