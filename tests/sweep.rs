//! `blocksim sweep plan/run/merge` end to end on a first-order decay whose final value is
//! known in closed form (tests/models/sweeps/decay.toml): plans are deterministic and
//! their ids stable, failures are rows, a resumed run skips what is done, and the merged
//! table is the same bit for bit whatever the threads and shards.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;

const MODEL: &str = "tests/models/sweeps/decay.toml";

fn blocksim(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_blocksim"));
    cmd.args(args).env("NO_COLOR", "1");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("run blocksim")
}

fn ok(args: &[&str], env: &[(&str, &str)]) -> String {
    let out = blocksim(args, env);
    assert!(
        out.status.success(),
        "blocksim {args:?}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A fresh directory for one test (removed at its end), with the sweep file `sweep` in it.
fn scratch(test: &str, sweep: &str) -> (common::Scratch, PathBuf) {
    let dir = common::Scratch::new(&format!("sweep-{test}"));
    let file = dir.join("sweep.toml");
    std::fs::write(&file, sweep).unwrap();
    (dir, file)
}

fn plan(file: &Path, out: &Path) {
    ok(&["sweep", "plan", MODEL, file.to_str().unwrap(), "-o", out.to_str().unwrap()], &[]);
}

fn read(path: impl AsRef<Path>) -> String {
    std::fs::read_to_string(path.as_ref()).unwrap_or_else(|e| panic!("{}: {e}", path.as_ref().display()))
}

/// The table's rows as maps from header to field.
fn rows(table: &str) -> Vec<std::collections::HashMap<String, String>> {
    let mut r = csv::Reader::from_reader(table.as_bytes());
    let headers: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records().map(|rec| headers.iter().cloned().zip(rec.unwrap().iter().map(String::from)).collect()).collect()
}

/// `results.parquet` of `dir` holds what `results.csv` does, typed.
fn parquet_matches_csv(dir: &Path) {
    let also =
        r#"assert str(t.schema.field("steps").type) == "uint64" and str(t.schema.field("status").type) == "string""#;
    common::assert_parquet_matches_csv(&dir.join("results.parquet"), &dir.join("results.csv"), also);
}

const GRID: &str = r#"
[[axis]]
name = "tau"
values = ["0.25 s", "500 ms", "1 s"]

[[axis]]
name = "t_fail"
values = ["10 s", "0.6 s"]
"#;

#[test]
fn plans_are_deterministic_and_ids_name_values() {
    let (dir, file) = scratch("plan", GRID);
    plan(&file, &dir.join("a"));
    plan(&file, &dir.join("b"));
    let cases = read(dir.join("a/cases.csv"));
    assert_eq!(cases, read(dir.join("b/cases.csv")));
    assert_eq!(read(dir.join("a/plan.json")), read(dir.join("b/plan.json")));
    let table = rows(&cases);
    assert_eq!(table.len(), 6, "the full grid: 3 x 2\n{cases}");
    assert_eq!(table[1]["tau [s]"], "0.25");
    assert_eq!(table[1]["t_fail [s]"], "0.6", "the last axis varies fastest");

    // One more value on an axis: the cases that were there keep their ids.
    let (_more_dir, more) = scratch("plan-more", &GRID.replace("\"1 s\"]", "\"1 s\", \"2 s\"]"));
    plan(&more, &dir.join("c"));
    let grown = rows(&read(dir.join("c/cases.csv")));
    assert_eq!(grown.len(), 8);
    for case in &table {
        let same = grown.iter().find(|g| g["tau [s]"] == case["tau [s]"] && g["t_fail [s]"] == case["t_fail [s]"]);
        assert_eq!(same.map(|g| &g["case_id"]), Some(&case["case_id"]));
    }

    // Planning a different sweep into a directory that holds a plan is refused.
    let out = blocksim(&["sweep", "plan", MODEL, more.to_str().unwrap(), "-o", dir.join("a").to_str().unwrap()], &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("another plan"));
}

#[test]
fn figures_are_final_values_and_failures_are_rows() {
    let (dir, file) = scratch("figures", GRID);
    let plan_dir = dir.join("p");
    plan(&file, &plan_dir);
    let p = plan_dir.to_str().unwrap();
    // One worker: it compiles the model for its first case and keeps the plan for the
    // other five, so the closed forms below check values set into a kept plan.
    ok(&["sweep", "run", p, "-j", "1"], &[]);
    // Two cases fail: merge writes the table and says so by its exit code.
    let out = blocksim(&["sweep", "merge", p], &[]);
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    parquet_matches_csv(&plan_dir);
    let timings = rows(&read(plan_dir.join("timings.csv")));
    let kept = timings.iter().filter(|t| t["plan kept"] == "true").count();
    assert_eq!(kept, 5, "all but the worker's first case keep its plan: {timings:?}");
    let table = rows(&read(plan_dir.join("results.csv")));
    assert_eq!(table.len(), 6);
    for row in &table {
        let tau: f64 = row["tau [s]"].parse().unwrap();
        if row["t_fail [s]"] == "10" {
            assert_eq!(row["status"], "ok", "{row:?}");
            assert_eq!(row["end_time [s]"], "1");
            let x: f64 = row["final decay.x"].parse().unwrap();
            // x(1 s) = exp(-1 s / tau), to the solver's tolerance (rtol 1e-10).
            assert!((x - (-1.0 / tau).exp()).abs() < 1e-8, "tau {tau}: x {x}");
            // The model's KPI has its column: the smallest x, the same closed form.
            let x_min: f64 = row["x_min"].parse().unwrap();
            assert!((x_min - (-1.0 / tau).exp()).abs() < 1e-8, "tau {tau}: x_min {x_min}");
            assert!(row["steps"].parse::<u64>().unwrap() > 0 && row["rhs_evals"].parse::<u64>().unwrap() > 0);
        } else {
            assert_eq!(row["status"], "failed", "{row:?}");
            assert!(row["error"].contains("is NaN"), "{}", row["error"]);
            // The run stops at the first step past 0.6 s, where the root's argument is
            // negative; the error says when.
            let t: f64 = row["end_time [s]"].parse().unwrap();
            assert!((0.5..0.6).contains(&t), "stopped at {t}");
            assert!(row["error"].contains("simulated time reached"), "{}", row["error"]);
        }
    }
}

#[test]
fn a_case_that_does_not_load_is_a_row_too() {
    // A mass where a time is expected: the axis mixes dimensions, and the sweep file is
    // refused before any case.
    let (dir, file) = scratch("load", "[[axis]]\nname = \"tau\"\nvalues = [\"1 s\", \"2 kg\"]\n");
    let err = blocksim(&["sweep", "plan", MODEL, file.to_str().unwrap(), "-o", dir.join("x").to_str().unwrap()], &[]);
    assert_eq!(err.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&err.stderr).contains("value 2 is in kg"));

    // A model axis whose second model file does not exist: that case's row says so.
    let model = std::fs::canonicalize(MODEL).unwrap();
    let missing = model.with_file_name("no_such_model.toml");
    let sweep = format!(
        "[[axis]]\nname = \"model\"\nvalues = [{:?}, {:?}]\n",
        model.display().to_string(),
        missing.display().to_string()
    );
    let (dir, file) = scratch("load2", &sweep);
    let p = dir.join("p");
    plan(&file, &p);
    ok(&["sweep", "run", p.to_str().unwrap(), "-j", "2"], &[]);
    assert_eq!(blocksim(&["sweep", "merge", p.to_str().unwrap()], &[]).status.code(), Some(1));
    let table = rows(&read(p.join("results.csv")));
    assert_eq!(table.len(), 2, "no case dropped");
    assert_eq!(table[0]["status"], "ok");
    assert_eq!(table[1]["status"], "error");
    assert!(table[1]["error"].contains("cannot read model file"), "{}", table[1]["error"]);
    assert_eq!(table[1]["end_time [s]"], "", "no run, no time");
}

#[test]
fn resume_skips_finished_cases_and_shards_merge_to_the_threaded_table() {
    let sweep = r#"
[sweep]
method = "lhs"
samples = 9
seed = 4
[[axis]]
name = "tau"
uniform = { low = "0.2 s", high = "2 s" }
[[axis]]
name = "t_fail"
values = ["10 s", "0.6 s"]
"#;
    let (dir, file) = scratch("shards", sweep);
    let (threads, shards) = (dir.join("threads"), dir.join("shards"));
    plan(&file, &threads);
    plan(&file, &shards);

    ok(&["sweep", "run", threads.to_str().unwrap(), "-j", "2"], &[]);
    blocksim(&["sweep", "merge", threads.to_str().unwrap()], &[]);

    let s = shards.to_str().unwrap();
    // Shard 0 of 3 by hand, shard 1 as a Slurm array task (--array=1-3, task 2).
    ok(&["sweep", "run", s, "--shard", "0/3", "-j", "1"], &[]);
    let slurm = [
        ("SLURM_ARRAY_TASK_ID", "2"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
        ("SLURM_ARRAY_TASK_MAX", "3"),
        ("SLURM_ARRAY_TASK_COUNT", "3"),
    ];
    let said = ok(&["sweep", "run", s, "--shard", "auto", "-j", "1"], &slurm);
    assert!(said.contains("shard 1/3: 6 of 18 cases ran"), "{said}");
    // Merging now names what is missing.
    let out = blocksim(&["sweep", "merge", s], &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("6 of 18 cases have no result"));

    // Running the whole plan again without --resume is refused; with it, only shard 2's
    // cases run, and the finished ones' results are not rewritten.
    let done: Vec<(PathBuf, std::time::SystemTime)> = std::fs::read_dir(shards.join("cases"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| (p.clone(), std::fs::metadata(&p).unwrap().modified().unwrap()))
        .collect();
    assert_eq!(done.len(), 12);
    let out = blocksim(&["sweep", "run", s], &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--resume"));
    let said = ok(&["sweep", "run", s, "--resume", "-j", "2"], &[]);
    assert!(said.contains("6 of 18 cases ran") && said.contains("12 skipped"), "{said}");
    for (p, t) in &done {
        assert_eq!(std::fs::metadata(p).unwrap().modified().unwrap(), *t, "{} rewritten", p.display());
    }
    blocksim(&["sweep", "merge", s], &[]);

    let (a, b) = (read(threads.join("results.csv")), read(shards.join("results.csv")));
    assert_eq!(a, b, "the table depends on the plan only");
    assert_eq!(rows(&a).len(), 18);
    let parquet = |dir: &Path| std::fs::read(dir.join("results.parquet")).unwrap();
    assert_eq!(parquet(&threads), parquet(&shards), "so does its Parquet file, byte for byte");
}

/// The shipped example plans: 1,000 Latin-hypercube cases over amt4, whose first case
/// loads (plan checks it), each within its axis's bounds.
#[test]
fn the_shipped_amt4_sweep_plans() {
    let scratch = common::Scratch::new("sweep-shipped");
    let dir = scratch.join("plan");
    ok(&["sweep", "plan", "models/amt4.toml", "studies/amt4_engagement.toml", "-o", dir.to_str().unwrap()], &[]);
    let table = rows(&read(dir.join("cases.csv")));
    assert_eq!(table.len(), 1000);
    for row in &table {
        let r_slip: f64 = row["actuation.r_slip [W]"].parse().unwrap();
        let p_eng: f64 = row["actuation.p_eng [Pa]"].parse().unwrap();
        assert!((200.0..=800.0).contains(&r_slip) && (12e5..=18e5).contains(&p_eng), "{row:?}");
    }
}

/// A drive-cycle axis: the `from_file` block's file name as a block key, set in the model
/// text per case; a file that does not exist fails its case at load, as a row.
#[test]
fn a_block_key_axis_over_drive_cycle_files() {
    let data = std::fs::canonicalize("models/data/us06.csv").unwrap();
    let sweep = format!(
        "[sweep]\nstop_time = \"0.5 s\"\nrecord = [\"cycle.speed_mph\"]\n[[axis]]\nname = \"cycle.file\"\nvalues = [{:?}, \"data/no_such_cycle.csv\"]\n",
        data.display().to_string()
    );
    let (dir, file) = scratch("cycle", &sweep);
    let p = dir.join("p");
    ok(&["sweep", "plan", "models/amt4_us06.toml", file.to_str().unwrap(), "-o", p.to_str().unwrap()], &[]);
    ok(&["sweep", "run", p.to_str().unwrap(), "-j", "2"], &[]);
    assert_eq!(blocksim(&["sweep", "merge", p.to_str().unwrap()], &[]).status.code(), Some(1));
    let table = rows(&read(p.join("results.csv")));
    assert_eq!(table[0]["status"], "ok", "{:?}", table[0]);
    assert_eq!(table[0]["end_time [s]"], "0.5");
    // The US06 cycle starts at rest: its first two samples are 0 mph.
    assert_eq!(table[0]["final cycle.speed_mph [m/s]"], "0");
    assert_eq!(table[1]["status"], "error");
    assert!(table[1]["error"].contains("no_such_cycle.csv"), "{}", table[1]["error"]);
}
