//! Evaluations of the synchroniser, detent, engine, vehicle and dynamometer blocks against
//! seed 004 (eq. 16-18, the dynamometer check of section 3.2), seed 003 (eq. 30) and closed
//! forms. Figures are printed: `cargo test --test evals synchroniser -- --nocapture`.

use super::common;

use std::path::PathBuf;

use blocksim_engine::EventRecord;

use common::{run_ok, Outcome};

const SHIFT: &str = "models/driveline/synchroniser_shift.toml";

/// Writes `text` as a model file in a directory of its own (tests run in parallel);
/// returns the directory (the file lasts as long as it) and the path.
fn scratch_model(name: &str, text: &str) -> (common::Scratch, PathBuf) {
    let dir = common::Scratch::new(&format!("synchroniser-{name}"));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).expect("write model");
    (dir, path)
}

fn run_text(name: &str, text: &str, sets: &[&str]) -> Outcome {
    let (_dir, path) = scratch_model(name, text);
    let out = common::run_model(&path, sets, None, &mut []).unwrap_or_else(|e| panic!("{}", e.render()));
    if let Err(e) = &out.result.outcome {
        panic!("{name} failed: {e}");
    }
    out
}

fn event_time(events: &[EventRecord], block: &str, starts_with: &str) -> f64 {
    events
        .iter()
        .find(|e| e.block == block && e.message.starts_with(starts_with))
        .unwrap_or_else(|| panic!("no `{starts_with}` event of {block}: {events:#?}"))
        .t
}

/// The value of `name` at the first output row at or after `t`.
fn value_at(out: &Outcome, name: &str, t: f64) -> f64 {
    let k = out.memory.times.iter().position(|&s| s >= t).unwrap_or_else(|| panic!("no row at {t}"));
    out.series(name)[k]
}

fn relative_error(simulated: f64, reference: f64) -> f64 {
    (simulated - reference).abs() / reference.abs()
}

fn report(what: &str, simulated: f64, reference: f64) -> f64 {
    let e = relative_error(simulated, reference);
    println!("{what:<52} simulated {simulated:>14.9}  formula {reference:>14.9}  rel. error {e:.2e}");
    e
}

/// The parameters of models/driveline/synchroniser_shift.toml.
mod shift {
    pub const J_SHAFT: f64 = 0.5;
    pub const J_GEAR_RIGHT: f64 = 0.01;
    pub const J_GEAR_LEFT: f64 = 0.005;
    pub const J_COUNTER: f64 = 0.04;
    pub const I_RIGHT: f64 = 0.8;
    pub const I_LEFT: f64 = 1.6;
    pub const F_PUSH: f64 = 500.0;
    pub const F_PULL: f64 = 600.0;

    /// M_s / F_a = mu R_e / sin(alpha), R_e under uniform pressure (seed 004, eq. 15).
    pub fn torque_per_force() -> f64 {
        let (outer, inner) = (0.1f64, 0.09f64);
        let radius = (outer.powi(3) - inner.powi(3)) / (3.0 * (outer * outer - inner * inner));
        0.09 * radius / 7f64.to_radians().sin()
    }

    /// Inertia on each gear wheel with the dog open: its own plus the countershaft and the
    /// other gear wheel reflected through the meshes (w_gear = i w_counter).
    pub fn gear_side_inertia(right: bool) -> f64 {
        let (own, i_own, other, i_other) = if right {
            (J_GEAR_RIGHT, I_RIGHT, J_GEAR_LEFT, I_LEFT)
        } else {
            (J_GEAR_LEFT, I_LEFT, J_GEAR_RIGHT, I_RIGHT)
        };
        own + (J_COUNTER + other * i_other * i_other) / (i_own * i_own)
    }
}

/// Seed 004 eq. 17 with body 1 the faster one: t_s = J_1 J_2 (w_1 - w_2) / (M_s (J_1 + J_2)).
fn eq17(j1: f64, j2: f64, w1: f64, w2: f64, torque: f64) -> f64 {
    j1 * j2 * (w1 - w2) / (torque * (j1 + j2))
}

/// Seed 004 eq. 18: w_s = w_1 - M_s t_s / J_1.
fn eq18(j1: f64, w1: f64, torque: f64, time: f64) -> f64 {
    w1 - torque * time / j1
}

#[test]
fn synchronising_time_and_speed_match_seed_004_eq_17_and_18() {
    let out = run_ok(SHIFT);
    let events = &out.result.events;
    println!("seed 004 eq. 17 / 18, models/driveline/synchroniser_shift.toml:");
    // Right: the sleeve meets the ring after the push; the gear (faster) is body 1.
    let contact = event_time(events, "sync", "synchronising right");
    let synced = event_time(events, "sync", "synchronised right");
    let engaged = event_time(events, "sync", "right dog engaged");
    let torque = shift::F_PUSH * shift::torque_per_force();
    let (j_gear, j_shaft) = (shift::gear_side_inertia(true), shift::J_SHAFT);
    let (w_gear, w_shaft) = (value_at(&out, "gear_wheel_right.w", 0.0), value_at(&out, "main_shaft.w", 0.0));
    let t_s = eq17(j_gear, j_shaft, w_gear, w_shaft, torque);
    let e_time = report("right: synchronising time t_s (s)", synced - contact, t_s);
    // Between synchronisation and the push-back nothing acts: the speeds stay put.
    let w_after = value_at(&out, "gear_wheel_right.w", 0.5 * (engaged + 0.6));
    let e_speed = report("right: speed after synchronisation w_s (rad/s)", w_after, eq18(j_gear, w_gear, torque, t_s));
    let shaft_after = value_at(&out, "main_shaft.w", 0.5 * (engaged + 0.6));
    assert!((shaft_after - w_after).abs() < 1e-9, "dog engaged at equal speeds: {shaft_after} vs {w_after}");
    assert!(e_time < 1e-8 && e_speed < 1e-10, "right side off eq. 17 / 18");

    // Left, after the right dog releases: the shaft now turns with the countershaft, the
    // left gear at i_left / i_right times its speed; the pull presses the left ring.
    let contact = event_time(events, "sync", "synchronising left");
    let synced = event_time(events, "sync", "synchronised left");
    let torque = shift::F_PULL * shift::torque_per_force();
    let j_gear = shift::gear_side_inertia(false);
    let (w_gear, w_shaft) = (value_at(&out, "gear_wheel_left.w", 0.6), value_at(&out, "main_shaft.w", 0.6));
    assert!(contact > 0.6 && w_gear > w_shaft);
    let t_s = eq17(j_gear, j_shaft, w_gear, w_shaft, torque);
    let e_time = report("left: synchronising time t_s (s)", synced - contact, t_s);
    let w_after = value_at(&out, "gear_wheel_left.w", 1.15);
    let e_speed = report("left: speed after synchronisation w_s (rad/s)", w_after, eq18(j_gear, w_gear, torque, t_s));
    assert!(e_time < 1e-8 && e_speed < 1e-10, "left side off eq. 17 / 18");
    assert_eq!(value_at(&out, "sync.phase", 1.15), 3.0);
    assert_eq!(value_at(&out, "sync.side", 1.15), -1.0);
}

#[test]
fn synchronising_time_with_constant_drag_and_a_reflected_inertia() {
    // One gear wheel meshing with a countershaft that carries a constant drag torque T_c:
    // on the gear wheel that is T_d = T_c / i (power balance), J_1 = J_g + J_c / i^2, and
    //   t_s = J_1 J_2 (w_1 - w_2) / (M_s (J_1 + J_2) + T_d J_2),
    // eq. 17 when T_d = 0.
    let model = r#"
        [simulation]
        stop_time = "1 s"
        solver = { method = "dopri5", rtol = 1e-10, atol = 1e-12 }
        output = { step = "1 ms" }
        [parameters]
        drag = "4 N*m"
        [blocks.shaft]
        type = "inertia"
        J = "0.3 kg*m^2"
        w0 = "50 rad/s"
        [blocks.sync]
        type = "synchroniser"
        x_ring = "2 mm"
        x_dog = "6 mm"
        R = "40 mm"
        [blocks.idler]
        type = "inertia"
        J = "0.001 kg*m^2"
        w0 = "50 rad/s"
        [blocks.gear_wheel]
        type = "inertia"
        J = "0.02 kg*m^2"
        w0 = "150 rad/s"
        [blocks.mesh]
        type = "gear"
        ratio = 0.5
        [blocks.counter]
        type = "inertia"
        J = "0.01 kg*m^2"
        w0 = "300 rad/s"
        [blocks.drag_source]
        type = "torque_source"
        [blocks.drag_torque]
        type = "constant"
        value = "-drag"
        [blocks.force]
        type = "constant"
        value = "400 N"
        [connections]
        c = ["shaft.flange -- sync.shaft", "sync.gear_right -- gear_wheel.flange_a",
             "gear_wheel.flange_b -- mesh.flange_a", "mesh.flange_b -- counter.flange_a",
             "counter.flange_b -- drag_source.flange", "drag_torque.out -> drag_source.tau",
             "sync.gear_left -- idler.flange", "force.out -> sync.force"]
    "#;
    let torque = 400.0 * 0.09 * 0.04 / 7f64.to_radians().sin();
    let j1 = 0.02 + 0.01 / 0.25;
    let j2 = 0.3;
    println!("synchronising with a constant drag on the countershaft (i = 0.5):");
    for drag in [0.0, 4.0] {
        let out = run_text(&format!("drag{drag}"), model, &[&format!("drag={drag} N*m")]);
        let events = &out.result.events;
        let contact = event_time(events, "sync", "synchronising right");
        let synced = event_time(events, "sync", "synchronised right");
        // Before contact the drag already slows the gear side.
        let w1 = 150.0 - (drag / 0.5) / j1 * contact;
        let t_s = j1 * j2 * (w1 - 50.0) / (torque * (j1 + j2) + (drag / 0.5) * j2);
        let e = report(&format!("t_s with T_c = {drag} N m (s)"), synced - contact, t_s);
        assert!(e < 1e-8);
        if drag == 0.0 {
            assert!(relative_error(t_s, eq17(j1, j2, 150.0, 50.0, torque)) < 1e-14);
        }
    }
}

#[test]
fn kinetic_energy_lost_equals_cone_heat() {
    let out = run_ok(SHIFT);
    let kinetic = |k: usize| -> f64 {
        let w = |name: &str| out.series(name)[k];
        0.5 * shift::J_SHAFT * w("main_shaft.w").powi(2)
            + 0.5 * shift::J_GEAR_RIGHT * w("gear_wheel_right.w").powi(2)
            + 0.5 * shift::J_GEAR_LEFT * w("gear_wheel_left.w").powi(2)
            + 0.5 * shift::J_COUNTER * w("countershaft.w").powi(2)
    };
    let last = out.memory.times.len() - 1;
    let lost = kinetic(0) - kinetic(last);
    let heat = out.series("heat.out")[last];
    println!("energy balance, synchroniser_shift: kinetic energy lost {lost:.9} J, cone heat {heat:.9} J");
    // The heat is integrated by the solver alongside (rtol 1e-10 over about 250 steps).
    let e = report("kinetic energy lost = cone heat (J)", heat, lost);
    assert!(e < 1e-7);
}

#[test]
fn detent_force_curve_follows_seed_004_eq_16() {
    // The sleeve position sweeps -3 mm .. 3 mm; the force on the sleeve against eq. 16
    // evaluated here: n_s F_y(x) / (X - mu_b), F_y = F_y0 + k_y |x| cot(alpha_b / 2).
    let out = run_text(
        "detent",
        r#"
        [simulation]
        stop_time = "6 s"
        solver = { method = "rk4", step = "1 ms" }
        output = { step = "50 ms" }
        [blocks.sweep]
        type = "ramp"
        slope = "1 mm/s"
        initial = "-3 mm"
        start_time = "0 s"
        [blocks.ball]
        type = "detent"
        F_y = "60 N"
        k_y = "20000 N/m"
        n_s = 3
        alpha_b = "100 deg"
        mu_b = 0.12
        travel = "1.5 mm"
        contact = "0.1 mm"
        [connections]
        c = ["sweep.out -> ball.x"]
    "#,
        &[],
    );
    let (half, mu) = (50f64.to_radians(), 0.12);
    let x_ratio = (half.sin() - mu * half.cos()) / (mu * half.sin() + half.cos());
    let push = |d: f64| 3.0 * (60.0 + 20000.0 * d.min(1.5e-3) / half.tan()) / (x_ratio - mu);
    let expected = |x: f64| -> f64 {
        let d = x.abs();
        let magnitude = if d < 0.1e-3 {
            push(0.1e-3) * d / 0.1e-3
        } else if d <= 1.5e-3 {
            push(d)
        } else if d < 1.6e-3 {
            push(1.5e-3) * (1.0 - (d - 1.5e-3) / 0.1e-3)
        } else {
            0.0
        };
        -magnitude.copysign(x)
    };
    let (x, force) = (out.series("sweep.out"), out.series("ball.force"));
    println!("detent force curve (seed 004, eq. 16):   x (mm)   force (N)   formula (N)");
    let mut worst = 0.0f64;
    for (k, (&x, &f)) in x.iter().zip(&force).enumerate() {
        let reference = expected(x);
        worst = worst.max((f - reference).abs());
        if k % 10 == 0 {
            println!("{:>45.3} {f:>11.4} {reference:>13.4}", x * 1e3);
        }
    }
    println!("largest difference {worst:.3e} N; breakthrough force {:.4} N", push(1.5e-3));
    assert!(worst < 1e-9);
}

#[test]
fn vehicle_coast_down_matches_closed_forms() {
    let model = r#"
        [simulation]
        stop_time = "60 s"
        solver = { method = "dopri5", rtol = 1e-10, atol = 1e-12 }
        output = { step = "1 s" }
        [parameters]
        K = 0.0
        Cd = 0.0
        V0 = "30 m/s"
        [blocks.car]
        type = "vehicle"
        r = "0.32 m"
        m = "1500 kg"
        J_wheel = "2 kg*m^2"
        K_rr = "K"
        C_d = "Cd"
        A = "2.2 m^2"
        rho = "1.2 kg/m^3"
        v0 = "V0"
        [blocks.no_brake]
        type = "constant"
        value = "0 N*m"
        [blocks.dissipated]
        type = "integrator"
        [connections]
        c = ["no_brake.out -> car.brake", "car.power_loss -> dissipated.in"]
    "#;
    // Effective mass m + J_wheel / r^2.
    let m_eff = 1500.0 + 2.0 / (0.32 * 0.32);
    let energy = |v: f64| 0.5 * m_eff * v * v;
    println!("vehicle coast-down (seed 003 eq. 30):");

    // Aerodynamic drag only: m_eff v' = -k' v^2, v = v0 / (1 + k v0 t), k = rho C_d A / (2 m_eff).
    let out = run_text("aero", model, &["Cd=0.35"]);
    let k = 1.2 * 0.35 * 2.2 / (2.0 * m_eff);
    let mut worst = 0.0f64;
    for (&t, &v) in out.memory.times.iter().zip(&out.series("car.speed")) {
        worst = worst.max(relative_error(v, 30.0 / (1.0 + k * 30.0 * t)));
    }
    let v_end = *out.series("car.speed").last().unwrap();
    report("drag only (v0 = 30 m/s): v(60 s) (m/s)", v_end, 30.0 / (1.0 + k * 30.0 * 60.0));
    let d_end = *out.series("car.distance").last().unwrap();
    report("drag only: distance(60 s) = ln(1 + k v0 t)/k (m)", d_end, (1.0 + k * 30.0 * 60.0).ln() / k);
    let e = report(
        "drag only: energy dissipated (J)",
        *out.series("dissipated.out").last().unwrap(),
        energy(30.0) - energy(v_end),
    );
    println!("drag only: largest relative speed error over the run {worst:.2e}");
    assert!(worst < 1e-8 && e < 1e-8);

    // Rolling resistance only: constant deceleration K_rr m g / m_eff, then a standstill.
    let v0 = 5.0;
    let out = run_text("rolling", model, &["K=0.012", "V0=5 m/s"]);
    let deceleration = 0.012 * 1500.0 * 9.81 / m_eff;
    let t_stop = v0 / deceleration;
    let stopped = event_time(&out.result.events, "car", "stopped");
    report("rolling only (v0 = 5 m/s): stopping time (s)", stopped, t_stop);
    let d_end = *out.series("car.distance").last().unwrap();
    let e = report("rolling only: stopping distance (m)", d_end, v0 * v0 / (2.0 * deceleration));
    assert!(relative_error(stopped, t_stop) < 1e-9 && e < 1e-8);
    let heat = *out.series("dissipated.out").last().unwrap();
    let e = report("rolling only: energy dissipated (J)", heat, energy(v0));
    assert!(e < 1e-8);
    assert_eq!(*out.series("car.speed").last().unwrap(), 0.0);
    assert_eq!(out.result.events.iter().filter(|e| e.block == "car").count(), 1, "stays stopped");
}

/// A truck engine map (seed 004: 2104 N m maximum torque, reached from 1100 rpm).
const ENGINE_MAP: &str = r#"
        map_throttle = [0, 0.5, 1]
        map_speed = ["600 rpm", "800 rpm", "1100 rpm", "1500 rpm", "1900 rpm", "2100 rpm"]
        map_torque = [
            [-90, -100, -120, -150, -190, -220],
            [500, 800, 1000, 1000, 800, 300],
            [1100, 1600, 2104, 2104, 1700, 800],
        ]
"#;

#[test]
fn dynamometer_holds_1100_rpm_and_reads_seed_004_eq_15() {
    // Full throttle and a positive engine torque from the start, so that the lossy gear
    // keeps one direction of power flow: the loop reads zero-crossing directions once,
    // so the gear's backward-to-forward crossing (Rising) would go unseen.
    // Seed 004, section 3.2: full throttle, the dynamometer holds the engine at 1100 rpm
    // (maximum torque, 2104 N m); the output torque M_out = M_e i_MT i_NT eta_g, 8451 N m
    // with eta_g = 0.922 (the overall ratio i_MT i_NT is not printed: 8451 / (2104 * 0.922)).
    let ratio = 8451.0 / (2104.0 * 0.922);
    let model = format!(
        r#"
        [simulation]
        stop_time = "3 s"
        solver = {{ method = "dopri5", rtol = 1e-9, atol = 1e-10 }}
        output = {{ step = "5 ms" }}
        [blocks.engine]
        type = "engine"
        {ENGINE_MAP}
        tau = "0.1 s"
        T0 = "100 N*m"
        idle_speed = "600 rpm"
        idle_gain = "50 N*m*s/rad"
        J = "3 kg*m^2"
        w0 = "1100 rpm"
        [blocks.gearbox]
        type = "gear"
        ratio = {ratio}
        efficiency = 0.922
        [blocks.dyno]
        type = "dynamometer"
        K_p = "20000 N*m*s/rad"
        K_i = "200000 N*m/rad"
        T_max = "20000 N*m"
        J = "10 kg*m^2"
        w0 = "1100 rpm / {ratio}"
        [blocks.set_point]
        type = "constant"
        value = "1100 rpm / {ratio}"
        [blocks.throttle]
        type = "constant"
        value = 1
        [connections]
        c = ["engine.flange -- gearbox.flange_a", "gearbox.flange_b -- dyno.flange",
             "set_point.out -> dyno.w_ref", "throttle.out -> engine.throttle"]
    "#
    );
    let out = run_text("dyno", &model, &[]);
    println!("dynamometer at 1100 rpm engine speed (seed 004, section 3.2, eq. 15):");
    let rpm = *out.series("engine.speed").last().unwrap() * 60.0 / (2.0 * std::f64::consts::PI);
    report("engine speed (rpm)", rpm, 1100.0);
    report("engine torque, map at full load (N m)", *out.series("engine.torque").last().unwrap(), 2104.0);
    let e = report("dynamometer torque M_out (N m)", *out.series("dyno.load_torque").last().unwrap(), 8451.0);
    assert!(e < 1e-6 && relative_error(rpm, 1100.0) < 1e-6);
    // The lag from T0 = 100 N m at full throttle: 63 % of the way to full load after one
    // tau (the dynamometer holds the speed within a few rpm, so the map hardly moves).
    let fraction = (value_at(&out, "engine.torque", 0.1) - 100.0) / (2104.0 - 100.0);
    let e = report("engine torque lag: fraction of the step at t0 + tau", fraction, 1.0 - (-1.0f64).exp());
    assert!(e < 0.01);
}
