//! Golden files: every runnable model under models/ (a file with [simulation]) is run and
//! compared, signal by signal, with tests/golden/<path under models>.csv (over its whole run,
//! or the first part of it for the models of GOLDEN_STOP_TIME_S).
//! `BLESS=1`-style regeneration: `BLOCKSIM_BLESS=1 cargo test --test golden`.
//!
//! Goldens only guard against regressions; correctness is checked against analytic and
//! published references in tests/evals.

mod common;

use std::path::{Path, PathBuf};

use blocksim_viz::compare::parse_csv;
use blocksim_viz::{compare_tables, read_csv, CsvSink, Tolerances};

/// Golden comparison tolerance: tight, since the same code on the same kind of machine
/// should reproduce a run to round-off; relative to each signal's peak.
const GOLDEN: Tolerances = Tolerances { rtol: 1e-7, atol: 1e-12 };

/// Models whose golden file covers only the start of the run (path under models/, stop
/// time in s): amt4_us06's whole 600 s cycle would be a 6 MB golden file. Its first 60 s
/// hold a launch, the shifts 1 -> 4 and back, and a stop; tests/evals/amt4.rs runs and
/// checks the whole cycle.
const GOLDEN_STOP_TIME_S: &[(&str, f64)] = &[("amt4_us06.toml", 60.0)];

/// Every model file a user finds under models/ runs: a file without [simulation] is a
/// subsystem and lives in models/lib/ (a subsystem elsewhere fails when run as a model).
/// With the golden test, which runs every file that has [simulation], each one runs.
#[test]
fn every_model_file_outside_lib_is_runnable() {
    let models_dir = common::repo_root().join("models");
    let mut all = Vec::new();
    toml_files(&models_dir, &mut all);
    let mut runnable = Vec::new();
    common::runnable_models(&models_dir, &mut runnable);
    let lib = models_dir.join("lib");
    let subsystems_outside_lib: Vec<String> = all
        .iter()
        .filter(|p| !p.starts_with(&lib) && !runnable.contains(p))
        .map(|p| p.strip_prefix(&models_dir).unwrap().display().to_string())
        .collect();
    assert!(all.len() > 20, "{} model files found", all.len());
    assert!(
        subsystems_outside_lib.is_empty(),
        "model files without [simulation] outside models/lib/: {subsystems_outside_lib:?}"
    );
    assert!(runnable.iter().all(|p| !p.starts_with(&lib)), "a runnable model in models/lib/");
}

fn toml_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for p in std::fs::read_dir(dir).expect("models/").flatten().map(|e| e.path()) {
        if p.is_dir() {
            toml_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "toml") {
            out.push(p);
        }
    }
}

#[test]
fn every_model_matches_its_golden_file() {
    let root = common::repo_root();
    let models_dir = root.join("models");
    let mut models = Vec::new();
    common::runnable_models(&models_dir, &mut models);
    assert!(!models.is_empty(), "no runnable models found under {}", models_dir.display());
    let bless = std::env::var_os("BLOCKSIM_BLESS").is_some_and(|v| v == "1");
    let mut failures = Vec::new();
    for model in &models {
        let rel = model.strip_prefix(&models_dir).unwrap().with_extension("csv");
        let golden = root.join("tests/golden").join(&rel);
        let mut csv = CsvSink::new(Vec::new());
        let stop_time = GOLDEN_STOP_TIME_S.iter().find(|(m, _)| models_dir.join(m) == *model).map(|&(_, t)| t);
        let outcome = match common::run_model(model, &[], stop_time, &mut [&mut csv]) {
            Ok(o) => o,
            Err(e) => {
                failures.push(format!("{}: does not load:\n{}", rel.display(), e.render()));
                continue;
            }
        };
        if let Err(e) = &outcome.result.outcome {
            failures.push(format!("{}: run failed: {e}", rel.display()));
            continue;
        }
        let text = String::from_utf8(csv.into_inner()).expect("CSV is UTF-8");
        if bless {
            std::fs::create_dir_all(golden.parent().unwrap()).unwrap();
            std::fs::write(&golden, &text).unwrap();
            eprintln!("blessed {}", golden.display());
            continue;
        }
        if !golden.exists() {
            failures.push(format!(
                "{}: no golden file {}; check the run, then create it with BLOCKSIM_BLESS=1 cargo test --test golden",
                rel.display(),
                golden.display()
            ));
            continue;
        }
        let reference = read_csv(&golden).expect("golden file readable");
        let actual = parse_csv(&text, "run").expect("own CSV readable");
        let cmp = compare_tables(&reference, &actual, GOLDEN);
        if !cmp.passed() {
            failures.push(format!("{} differs from {}:\n{}", rel.display(), golden.display(), cmp.report()));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}
