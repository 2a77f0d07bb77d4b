//! `blocksim linearize`, `modes` and `controllability` from the command line (the
//! numbers themselves are checked against closed forms in analysis/tests/).

use std::process::{Command, Output};

fn blocksim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_blocksim")).args(args).env("NO_COLOR", "1").output().expect("run blocksim")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

const SEED000: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/models/validation/seed000_slipping_driveline.toml");

#[test]
fn controllability_reproduces_seed_000_section_3_4() {
    let alone = blocksim(&["controllability", SEED000, "--at", "0.1 s", "--inputs", "clutch_torque.out"]);
    assert!(alone.status.success(), "{}", text(&alone.stderr));
    let out = text(&alone.stdout);
    assert!(out.contains("rank 4 of 6 with inputs [clutch_torque.out]: not controllable"), "{out}");
    assert!(
        out.contains("+0.014178 w[engine.flange] +0.002836 w[clutch.flange_b] +1.000000 w[drive_shaft.flange_b]"),
        "{out}"
    );
    let both =
        blocksim(&["controllability", SEED000, "--at", "0.1 s", "--inputs", "clutch_torque.out,engine_torque.out"]);
    let out = text(&both.stdout);
    assert!(out.contains("rank 6 of 6 with inputs [clutch_torque.out, engine_torque.out]: controllable"), "{out}");
}

#[test]
fn linearize_writes_named_matrices_with_units_and_rejects_unknown_signals() {
    let o = blocksim(&[
        "linearize",
        SEED000,
        "--at",
        "0.1 s",
        "--inputs",
        "clutch.normal_force",
        "--outputs",
        "clutch.slip_speed",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let csv = text(&o.stdout);
    assert!(csv.starts_with("matrix,row,row_unit,column,column_unit,value\n"), "{csv}");
    // dw_e/dt per newton of normal force: -n mu R / J_e.
    let row = csv.lines().find(|l| l.starts_with("B,w[engine.flange],rad/s,clutch.normal_force,N,")).expect("B entry");
    let v: f64 = row.rsplit(',').next().unwrap().parse().unwrap();
    assert!((v + 3.0 * 0.13 * 0.065 / 0.2).abs() < 1e-9, "{row}");
    assert!(csv.contains("D,clutch.slip_speed,rad/s,clutch.normal_force,N,0e0"), "{csv}");

    let json = blocksim(&["linearize", SEED000, "--at", "0.1 s", "--format", "json"]);
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).expect("JSON");
    assert_eq!(v["states"].as_array().unwrap().len(), 6);
    assert_eq!(v["engaged"][0], "gearbox mesh");

    let bad = blocksim(&["linearize", SEED000, "--at", "0.1 s", "--inputs", "clutch.normal_forc"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(text(&bad.stderr).contains("did you mean `normal_force`?"), "{}", text(&bad.stderr));
}

#[test]
fn modes_lists_each_time_asked_for() {
    let o = blocksim(&["modes", SEED000, "--at", "0.1 s,0.2 s"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    assert!(out.contains("t = 0.1 s: 6 independent states; engaged: gearbox mesh"), "{out}");
    assert!(out.contains("t = 0.2 s"), "{out}");
}
