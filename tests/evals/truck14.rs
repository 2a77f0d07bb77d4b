//! Evaluations of models/truck14.toml (seed 004, section 3.1: the 30 s upshift sequence of a
//! 14-speed truck transmission) and models/truck14_dyno.toml (section 3.2: the dynamometer
//! check, 8451 N m). Figures are printed: `cargo test --test evals truck14 -- --nocapture`.

use super::common;

use std::f64::consts::PI;
use std::sync::OnceLock;

use blocksim_engine::EventRecord;

use common::{run_ok, Outcome};

const TRUCK: &str = "models/truck14.toml";
const DYNO: &str = "models/truck14_dyno.toml";

const RPM: f64 = 2.0 * PI / 60.0;

/// The parameters of models/truck14.toml used by the checks.
mod truck {
    pub const I_5: f64 = 1.00;
    pub const I_3: f64 = 2.10;
    pub const I_L: f64 = 1.29;
    pub const I_H: f64 = 1950.0 / 3189.0 / I_5;
    pub const T_GC: f64 = 1.1;
    pub const T_OPEN: f64 = 0.2;
    /// (signal, inertia kg m^2) of every rigid body of the model.
    pub const INERTIAS: [(&str, f64); 17] = [
        ("engine.speed", 3.0),
        ("input_shaft.w", 0.25),
        ("countershaft.w", 0.30),
        ("mainshaft.w", 0.20),
        ("range_counter.w", 0.20),
        ("range_out.w", 0.15),
        ("red_counter.w", 0.15),
        ("output_shaft.w", 40.3),
        ("u12/wheel_left.w", 0.03),
        ("u12/wheel_right.w", 0.03),
        ("u34/wheel_left.w", 0.03),
        ("u34/wheel_right.w", 0.03),
        ("u5r/wheel_left.w", 0.03),
        ("u5r/wheel_right.w", 0.03),
        ("range/wheel_left.w", 0.05),
        ("range/wheel_right.w", 0.05),
        ("red/wheel_left.w", 0.05),
    ];
    pub const LAST_WHEEL: (&str, f64) = ("red/wheel_right.w", 0.05);
}

fn truck_run() -> &'static Outcome {
    static RUN: OnceLock<Outcome> = OnceLock::new();
    RUN.get_or_init(|| run_ok(TRUCK))
}

fn events_of<'a>(events: &'a [EventRecord], block: &str) -> Vec<&'a EventRecord> {
    events.iter().filter(|e| e.block == block).collect()
}

/// The first event of `block` whose message starts with `starts_with`, at or after `after`.
fn first_event(events: &[EventRecord], block: &str, starts_with: &str, after: f64) -> Option<f64> {
    events.iter().find(|e| e.block == block && e.t >= after && e.message.starts_with(starts_with)).map(|e| e.t)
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
    println!("{what:<60} simulated {simulated:>12.4}  reference {reference:>12.4}  rel. error {e:.2e}");
    e
}

/// The scheduled sequence: (transition message, sleeves that must synchronise and engage,
/// with the side) for each upshift 1R 2R 3R 4R 5R 6R 7R 7N.
const SEQUENCE: [(&str, &[(&str, &str)]); 7] = [
    ("g1r -> g2r", &[("u12/sync", "right")]),
    ("g2r -> g3r", &[("u34/sync", "left")]),
    ("g3r -> g4r", &[("u34/sync", "right")]),
    ("g4r -> g5r", &[("u5r/sync", "left")]),
    ("g5r -> g6r", &[("u34/sync", "right"), ("range/sync", "right")]),
    ("g6r -> g7r", &[("u5r/sync", "left")]),
    ("g7r -> g7n", &[("red/sync", "right")]),
];

#[test]
fn truck14_gear_sequence_and_every_shift_completes_in_1_1_s() {
    let out = truck_run();
    let events = &out.result.events;
    assert_eq!(out.dog_bounces(), Vec::<String>::new(), "a dog released and engaged again at one instant");
    // The gear sequence: exactly the scheduled transitions, in order.
    let logic: Vec<&str> = events_of(events, "logic").iter().map(|e| e.message.as_str()).collect();
    println!("truck14 gear sequence (state machine `logic`): {logic:?}");
    assert_eq!(logic.len(), SEQUENCE.len(), "one transition per scheduled upshift");
    for (message, (expected, _)) in logic.iter().zip(SEQUENCE.iter()) {
        assert!(message.starts_with(expected), "{message} where {expected} was scheduled");
    }
    // The start: 1st reduction (u12 left, range low, reduction) engaged before the launch.
    for unit in ["u12/sync", "range/sync", "red/sync"] {
        let t = first_event(events, unit, "left dog engaged", 0.0).expect("1R engaged at the start");
        assert!(t < 1.0, "{unit} engaged at {t} s, before the clutch engages at 1 s");
        assert_eq!(value_at(out, &format!("{unit}.phase"), 0.99), 3.0);
    }
    println!(
        "{:<12} {:>10} {:>10} {:>10} {:>10} {:>10}   synchronisers (sync start / synchronised / dog engaged, s after release)",
        "shift", "release s", "re-eng. s", "gear chg s", "lock-up s", "w_e rpm"
    );
    for (k, (message, sleeves)) in SEQUENCE.iter().enumerate() {
        let t_req = events.iter().find(|e| e.block == "logic" && e.message.starts_with(message)).map(|e| e.t).unwrap();
        // Clutch release at the request, re-engagement (closing: slipping) 1.1 s later.
        let release = first_event(events, "clutch", "open", t_req).expect("clutch released");
        let reengaged = first_event(events, "clutch", "slipping", release).expect("clutch re-engaged");
        let locked = first_event(events, "clutch", "locked", reengaged).expect("clutch locked up again");
        let change = reengaged - release;
        let next_request = SEQUENCE
            .get(k + 1)
            .map(|(m, _)| events.iter().find(|e| e.block == "logic" && e.message.starts_with(m)).map(|e| e.t).unwrap());
        assert!((release - t_req).abs() < 1e-12, "clutch released at the request");
        assert!((change - truck::T_GC).abs() < 1e-9, "gear change {change} s, not 1.1 s");
        assert!(next_request.is_none_or(|t| locked < t), "clutch locked before the next request");
        let mut figures = String::new();
        for (unit, side) in sleeves.iter() {
            // Synchronising starts after the forks move (phase 2), the dog engages before the
            // clutch re-engages.
            let fork_start = release + truck::T_OPEN;
            let start = first_event(events, unit, &format!("synchronising {side}"), fork_start)
                .unwrap_or_else(|| panic!("{message}: {unit} never synchronises {side}"));
            let synced = first_event(events, unit, &format!("synchronised {side}"), start).unwrap();
            let engaged = first_event(events, unit, &format!("{side} dog engaged"), synced).unwrap();
            assert!(start >= fork_start && start < synced && synced <= engaged && engaged < reengaged);
            let code = if *side == "left" { -1.0 } else { 1.0 };
            assert_eq!(value_at(out, &format!("{unit}.phase"), reengaged), 3.0, "{unit} engaged (phase 3)");
            assert_eq!(value_at(out, &format!("{unit}.side"), reengaged), code);
            figures +=
                &format!("  {unit} {side} {:.3}/{:.3}/{:.3}", start - release, synced - release, engaged - release);
        }
        println!(
            "{:<12} {release:>10.4} {reengaged:>10.4} {change:>10.6} {locked:>10.4} {:>10.0} {figures}",
            message,
            value_at(out, "engine.speed", release) / RPM
        );
        // The engine speed after the change stays above the speed of maximum torque (1100 rpm).
        let lowest = out
            .memory
            .times
            .iter()
            .zip(out.series("engine.speed"))
            .filter(|(t, _)| **t >= release && **t <= locked)
            .map(|(_, w)| w)
            .fold(f64::INFINITY, f64::min);
        assert!(lowest > 1100.0 * RPM, "{message}: engine down to {} rpm", lowest / RPM);
    }
    // In top gear (7th normal) the gear is 8 and the sleeves sit as scheduled.
    let end = *out.memory.times.last().unwrap();
    assert_eq!(value_at(out, "logic.gear", end), 8.0);
    for (unit, side) in [("u5r/sync", -1.0), ("range/sync", 1.0), ("red/sync", 1.0)] {
        assert_eq!(value_at(out, &format!("{unit}.phase"), end), 3.0);
        assert_eq!(value_at(out, &format!("{unit}.side"), end), side);
    }
    for unit in ["u12/sync", "u34/sync"] {
        assert_eq!(value_at(out, &format!("{unit}.phase"), end), 0.0, "{unit} in neutral");
    }
}

#[test]
fn truck14_top_gear_gives_3189_rpm_at_1950_rpm() {
    let out = truck_run();
    let (times, w_e, w_out) = (&out.memory.times, out.series("engine.speed"), out.series("output_shaft.w"));
    let top = first_event(&out.result.events, "logic", "g7r -> g7n", 0.0).unwrap();
    let locked = first_event(&out.result.events, "clutch", "locked", top).unwrap();
    // Kinematic ratio over the rows in top gear with the clutch locked.
    let rows: Vec<usize> = (0..times.len()).filter(|&k| times[k] > locked + 0.05).collect();
    let (lo, hi) =
        rows.iter().map(|&k| w_out[k] / w_e[k]).fold((f64::INFINITY, 0.0f64), |(a, b), r| (a.min(r), b.max(r)));
    println!("truck14 top gear (7th normal), {} rows: w_out / w_e from {lo:.9} to {hi:.9}", rows.len());
    let e = report("top gear: output speed at 1950 rpm engine speed (rpm)", 1950.0 * lo, 3189.0);
    assert!(e < 1e-6 && (hi - lo) < 1e-9);
    assert!(relative_error(lo, 1.0 / (truck::I_5 * truck::I_H)) < 1e-9);
    // The crossing of 1950 rpm on the output grid, interpolated.
    let k = rows.iter().copied().find(|&k| w_e[k] >= 1950.0 * RPM).expect("engine reaches 1950 rpm in top gear");
    let s = (1950.0 * RPM - w_e[k - 1]) / (w_e[k] - w_e[k - 1]);
    let at = (w_out[k - 1] + s * (w_out[k] - w_out[k - 1])) / RPM;
    let e = report(&format!("output speed as the engine passes 1950 rpm (t = {:.2} s) (rpm)", times[k]), at, 3189.0);
    assert!(e < 1e-4);
    println!(
        "governed end: engine {:.1} rpm, output {:.1} rpm",
        w_e.last().unwrap() / RPM,
        w_out.last().unwrap() / RPM
    );
}

#[test]
fn truck14_energy_balance() {
    // Engine work = kinetic energy change + clutch heat + cone heat (ideal meshes). The dogs
    // engage with the slip the event leaves (the network projects the speeds with angular
    // momentum conserved, which loses a little kinetic energy that no heat integrator sees).
    let out = truck_run();
    let mut bodies = truck::INERTIAS.to_vec();
    bodies.push(truck::LAST_WHEEL);
    let kinetic = |k: usize| -> f64 { bodies.iter().map(|(name, j)| 0.5 * j * out.series(name)[k].powi(2)).sum() };
    let last = out.memory.times.len() - 1;
    let work = out.series("work_engine.out")[last];
    let clutch = out.series("heat_clutch.out")[last];
    let cones = out.series("heat_sync.out")[last];
    let dke = kinetic(last) - kinetic(0);
    println!("truck14 energy over 30 s: engine work {work:.1} J, kinetic energy change {dke:.1} J, clutch heat {clutch:.1} J, cone heat {cones:.1} J");
    let residual = work - dke - clutch - cones;
    println!(
        "residual (dog engagement impacts, integration error) {residual:.2} J = {:.2e} of the work",
        residual / work
    );
    report("engine work = kinetic energy change + heat (J)", dke + clutch + cones, work);
    assert!(residual.abs() / work < 1e-3);
}

#[test]
fn truck14_dyno_output_torque_matches_seed_004_section_3_2() {
    let out = run_ok(DYNO);
    let times = &out.memory.times;
    let window: Vec<usize> = (0..times.len()).filter(|&k| times[k] >= 2.0).collect();
    let mean = |name: &str| -> f64 {
        let s = out.series(name);
        window.iter().map(|&k| s[k]).sum::<f64>() / window.len() as f64
    };
    let i_red = 8451.0 / (2104.0 * 0.922 * truck::I_3 * truck::I_L);
    let i_total = truck::I_3 * truck::I_L * i_red;
    println!("truck14_dyno: 3rd reduction, i = {i_total:.5}, full throttle, mean over 2-3 s:");
    let rpm = mean("engine.speed") / RPM;
    report("engine speed (rpm)", rpm, 1100.0);
    report("engine torque (N m)", mean("engine.torque"), 2104.0);
    let expected = 2104.0 * i_total * 0.922;
    let e = report("mean output (dynamometer) torque M_out = M_e i eta_g (N m)", mean("dyno.load_torque"), expected);
    report("against the seed's printed 8451 N m", mean("dyno.load_torque"), 8451.0);
    assert!(e < 0.005, "output torque off by {e}");
    assert!(relative_error(rpm, 1100.0) < 1e-3);
    for unit in ["u34/sync", "range/sync", "red/sync"] {
        assert_eq!(value_at(&out, &format!("{unit}.phase"), 1.0), 3.0, "{unit} engaged");
    }
    // Mesh losses at steady state: (1 - eta_g) of the engine power.
    let (w, d) = (out.series("work_engine.out"), out.series("mesh_loss.out"));
    let (k0, k1) = (window[0], *window.last().unwrap());
    let dt = times[k1] - times[k0];
    let engine_power = (w[k1] - w[k0]) / dt;
    let loss = (d[k1] - d[k0]) / dt;
    let e = report("mesh power loss / engine power at steady state", loss / engine_power, 1.0 - 0.922);
    assert!(e < 1e-3);
}
