//! `blocksim optimize dp` from the command line (the DP itself is checked against closed
//! forms and an exhaustive search in analysis/tests/engagement_dp.rs), and the replay of
//! the shipped optimum through the full amt4 plant against amt4's PID engagement.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use blocksim_engine::Simulation;

mod common;

fn blocksim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_blocksim")).args(args).env("NO_COLOR", "1").output().expect("run blocksim")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn repo(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)
}

/// The shipped spec with `edit` applied, on a coarse grid, written to a scratch directory
/// (its model path made absolute): its path, and the directory (the file lasts as long
/// as it).
fn spec_variant(name: &str, edit: &Edit) -> (PathBuf, common::Scratch) {
    let dir = common::Scratch::new(&format!("optimize-{name}"));
    let shipped = std::fs::read_to_string(repo("studies/amt4_engagement_dp.toml")).unwrap();
    let amt4 = repo("models/amt4.toml");
    let coarse = shipped
        .replace("model = \"../models/amt4.toml\"", &format!("model = {:?}", amt4.display().to_string()))
        .replace("count = 157", "count = 40")
        .replace("count = 9 }", "count = 3 }");
    assert_ne!(coarse, shipped);
    let path = dir.join("spec.toml");
    std::fs::write(&path, edit(coarse)).unwrap();
    (path, dir)
}

#[test]
fn a_coarse_amt4_engagement_runs_and_writes_its_trajectory() {
    let (spec, dir) =
        spec_variant("coarse", &|s| s.replace("slip_tolerance = \"0.5 rad/s\"", "slip_tolerance = \"2 rad/s\""));
    let out_dir = dir.join("out");
    let o = blocksim(&["optimize", "dp", spec.to_str().unwrap(), "-o", out_dir.to_str().unwrap()]);
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", text(&o.stderr));
    assert!(stdout.contains("grid: 40 slip x 3 clutch speed x 41 clutch torque x 23 engine torque"), "{stdout}");
    assert!(stdout.contains("constraints: all met"), "{stdout}");
    let csv = std::fs::read_to_string(out_dir.join("trajectory.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert!(rows[0].starts_with("time_s,engine_speed_rad_s,clutch_speed_rad_s,slip_rad_s,clutch_torque_n_m"));
    assert_eq!(rows.len(), 1 + 13, "a header and N + 1 = 13 samples");
    assert!(rows[1].starts_with("2.400000000,227.891000000,159.763000000"), "{}", rows[1]);
}

/// A change to the spec's text.
type Edit = dyn Fn(String) -> String;

#[test]
fn spec_errors_name_the_key_and_suggest_a_fix() {
    let cases: [(&str, &Edit, &[&str]); 5] = [
        (
            "unknown_key",
            &|s| s.replace("max_slip_rate =", "max_slip_rat ="),
            &["unknown key `max_slip_rat` in [final]", "did you mean `max_slip_rate`?"],
        ),
        (
            "unknown_table",
            &|s| s.replace("[horizon]", "[horizn]"),
            &["unknown key `horizn`", "did you mean `horizon`?"],
        ),
        (
            "dimension",
            &|s| s.replace("duration = \"0.233149 s\"", "duration = \"0.233149 N*m\""),
            &["spec.toml:", "expected time (s), found torque (N*m)"],
        ),
        (
            "engine_block",
            &|s| s.replace("engine_block = \"engine\"", "engine_block = \"engin\""),
            &["the model has no block `engin`", "did you mean `engine`?"],
        ),
        (
            "slip_axis",
            &|s| s.replace("max = \"76 rad/s\"", "max = \"60 rad/s\""),
            &["[grid] slip must span 0 (the final slip) and the start's slip 68.1280 rad/s"],
        ),
    ];
    for (name, edit, expected) in cases {
        let (spec, dir) = spec_variant(name, edit);
        let o = blocksim(&["optimize", "dp", spec.to_str().unwrap(), "-o", dir.join("out").to_str().unwrap()]);
        let stderr = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {stderr}");
        for e in expected {
            assert!(stderr.contains(e), "{name}: expected {e:?} in\n{stderr}");
        }
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

/// The energy of the first engagement window amt4's `engagement_energy` logs, and its
/// lock-up time.
fn first_engagement(model: &str) -> (f64, f64) {
    let mut sim = Simulation::from_path(repo(model), &[], &blocksim_blocks::library())
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let result = sim.run(&mut []);
    assert!(result.outcome.is_ok(), "{model}: {:?}", result.outcome);
    let e = result.events.iter().find(|e| e.block == "engagement_energy").expect("an engagement");
    let energy = e.message.split("integral ").nth(1).and_then(|r| r.split(' ').next()).unwrap().parse().unwrap();
    (energy, e.t)
}

#[test]
fn the_replayed_optimum_dissipates_less_than_amt4s_pid_engagement() {
    // Same plant, same state at 2.4 s, same window: amt4's feedforward + PID closing
    // against the DP's torques (models/validation/amt4_dp_replay.toml).
    let (pid_j, pid_lock) = first_engagement("models/amt4.toml");
    let (dp_j, dp_lock) = first_engagement("models/validation/amt4_dp_replay.toml");
    println!("1 -> 2 engagement: PID {pid_j:.1} J (lock-up at {pid_lock:.4} s), DP replay {dp_j:.1} J (lock-up at {dp_lock:.4} s)");
    assert!((pid_j - 352.6).abs() < 0.1, "amt4's PID engagement {pid_j} J");
    // The replay locks within a few ms of t_f = 2.633149 s: the DP's torques bring the
    // slip near zero on the full plant too.
    assert!((dp_lock - 2.633149).abs() < 0.005, "lock-up at {dp_lock} s");
    // The DP's own figure on its reduced model is 311.6 J; the full plant's compliant drive
    // shaft winds up and takes some slip away. Either way clearly less than the PID's.
    assert!(dp_j < 0.9 * pid_j, "DP replay {dp_j} J against PID {pid_j} J");
}
