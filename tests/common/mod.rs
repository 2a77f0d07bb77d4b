//! Helpers shared by the integration tests: run a model through the library, as the CLI
//! does, into memory.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use blocksim_engine::{MemorySink, ModelError, Override, RunResult, Simulation, Sink};

pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn model_path(relative: &str) -> PathBuf {
    repo_root().join(relative)
}

/// Every model file under `dir` and its subdirectories that has a `[simulation]` table
/// (not the subsystems of models/lib/), in sorted order.
pub fn runnable_models(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir).expect("models/").flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            runnable_models(&p, out);
        } else if p.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&p).unwrap_or_default();
            if text.lines().any(|l| l.trim() == "[simulation]") {
                out.push(p);
            }
        }
    }
}

/// Whether python3 can import `module`, for the tests that read blocksim's files with an
/// independent reader (scipy for MAT, pyarrow for Parquet). In CI it must: .ci/run
/// installs them; elsewhere their absence is said and the reading skipped.
pub fn python_has(module: &str) -> bool {
    match std::process::Command::new("python3").args(["-c", &format!("import {module}")]).output() {
        Ok(o) if o.status.success() => true,
        _ if std::env::var_os("CI").is_some() => panic!("CI installs {module} (.ci/run)"),
        _ => {
            eprintln!("python3 with {module} not found: not tried");
            false
        }
    }
}

/// A directory of one test's own under the system's temp directory
/// (`blocksim-<name>-<pid>`, emptied first), removed with its files when dropped, at the
/// end of the test; after a failed assertion (a panic) the files stay for a look and the
/// test's output names the directory. Derefs to the directory's path.
pub struct Scratch(PathBuf);

impl Scratch {
    pub fn new(name: &str) -> Scratch {
        let dir = std::env::temp_dir().join(format!("blocksim-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("creating {}: {e}", dir.display()));
        Scratch(dir)
    }
}

impl std::ops::Deref for Scratch {
    type Target = Path;

    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("the failed test's files are in {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// Overrides from `NAME=VALUE` strings.
pub fn overrides(sets: &[&str]) -> Vec<Override> {
    sets.iter().map(|s| s.parse().expect("NAME=VALUE")).collect()
}

/// pyarrow (Arrow's C++ reader, not the writer's own code) reads the Parquet file
/// `parquet` as the CSV file `csv` says: the same columns in order, texts as texts, empty
/// fields as nulls, every number to the bit (the CSV's shortest round-trip texts are
/// exact), each unit of a header (`[N*m]`) its field's `unit` metadata; then `also`, more
/// Python over `t` (the table) and `meta` (the file's key-value metadata). Without pyarrow
/// outside CI ([`python_has`]) it checks nothing.
pub fn assert_parquet_matches_csv(parquet: &Path, csv: &Path, also: &str) {
    if !python_has("pyarrow") {
        return;
    }
    let check = format!(
        r#"
import csv, math, pyarrow.parquet as pq
t = pq.read_table({parquet:?})
meta = pq.read_metadata({parquet:?}).metadata
rows = list(csv.reader(open({csv:?})))
assert t.column_names == rows[0], (t.column_names, rows[0])
assert t.num_rows == len(rows) - 1, (t.num_rows, len(rows))
for k, name in enumerate(rows[0]):
    kind = str(t.schema.field(k).type)
    for value, text in zip(t.column(k).to_pylist(), [r[k] for r in rows[1:]]):
        if text == "":
            assert value is None, (name, value)
        elif kind == "string":
            assert value == text, (name, value, text)
        else:
            assert kind in ("double", "uint64"), (name, kind)
            same = value == float(text) or (math.isnan(value) and math.isnan(float(text)))
            assert same, (name, value, text)
    if name.endswith("]"):
        assert t.schema.field(k).metadata[b"unit"].decode() == name.split(" [")[1][:-1], name
{also}
"#,
        parquet = parquet.display().to_string(),
        csv = csv.display().to_string()
    );
    let o = std::process::Command::new("python3").args(["-c", &check]).output().unwrap();
    assert!(o.status.success(), "pyarrow: {}", String::from_utf8_lossy(&o.stderr));
}

/// A finished run: what the sinks got and what the loop reported.
pub struct Outcome {
    pub memory: MemorySink,
    pub result: RunResult,
}

impl Outcome {
    pub fn series(&self, name: &str) -> Vec<f64> {
        self.memory.series(name).unwrap_or_else(|| panic!("no signal {name}; have {:?}", self.memory.signals))
    }

    /// Synchroniser dogs released and engaged again at the same instant ("t block"): what
    /// a mode check on inconsistent inputs (a new gear with the old controller phase) logs.
    pub fn dog_bounces(&self) -> Vec<String> {
        let events = &self.result.events;
        events
            .iter()
            .filter(|e| e.message.contains("dog released"))
            .filter(|r| events.iter().any(|e| e.t == r.t && e.block == r.block && e.message.contains("dog engaged")))
            .map(|r| format!("{} {}", r.t, r.block))
            .collect()
    }
}

/// Load, compile and run a model; `stop_time` overrides the model's when given.
pub fn run_model(
    path: &Path,
    sets: &[&str],
    stop_time: Option<f64>,
    extra: &mut [&mut dyn Sink],
) -> Result<Outcome, ModelError> {
    let mut sim = Simulation::from_path(path, &overrides(sets), &blocksim_blocks::library())?;
    if let Some(t) = stop_time {
        sim.set_stop_time(t)?;
    }
    let mut memory = MemorySink::default();
    let mut sinks: Vec<&mut dyn Sink> = vec![&mut memory];
    for s in extra.iter_mut() {
        sinks.push(&mut **s);
    }
    let result = sim.run(&mut sinks);
    drop(sinks);
    Ok(Outcome { memory, result })
}

pub fn run_ok(relative: &str) -> Outcome {
    let out = run_model(&model_path(relative), &[], None, &mut []).unwrap_or_else(|e| panic!("{}", e.render()));
    if let Err(e) = &out.result.outcome {
        panic!("{relative} failed: {e}");
    }
    out
}

/// Run a model with another solver: `method` by name, `step` for fixed-step ones,
/// tolerances for variable-step ones.
pub fn run_with_solver(relative: &str, method: &str, step: Option<f64>, rtol: f64, atol: f64) -> Outcome {
    let mut sim = Simulation::from_path(model_path(relative), &[], &blocksim_blocks::library())
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let spec = sim.spec_mut();
    spec.solver.method = blocksim_solvers::Method::from_name(method).expect("a solver name");
    spec.solver.options.step = step;
    spec.solver.options.rtol = rtol;
    spec.solver.options.atol = atol;
    let mut memory = MemorySink::default();
    let result = sim.run(&mut [&mut memory]);
    if let Err(e) = &result.outcome {
        panic!("{relative} with {method} failed: {e}");
    }
    Outcome { memory, result }
}
