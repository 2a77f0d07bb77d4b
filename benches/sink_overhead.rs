//! What the Rerun sink costs a run: a model (by default the oscillator example over 20
//! simulated seconds, 20 001 rows of 6 signals) with no output, CSV, an `.rrd` recording,
//! both, and, for comparison, a naive Rerun sink that logs row by row instead of in
//! columnar batches.
//!
//!     cargo bench --bench sink_overhead                      # the oscillator
//!     cargo bench --bench sink_overhead -- models/amt4.toml  # a model, over its stop time
//!
//! Prints the median wall time of each case over a few runs and the ratios to the run
//! without output. Short by design (a few seconds once built).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use blocksim_engine::{RunEnd, RunInfo, Simulation, Sink};
use blocksim_viz::rerun;
use blocksim_viz::{CsvSink, RerunSink};

const STOP_TIME_S: f64 = 20.0;
const REPEATS: usize = 7;

/// One timed run of the model into `sinks` (to `stop_time_s` if given).
fn timed(model: &Path, stop_time_s: Option<f64>, sinks: &mut [&mut dyn Sink]) -> Duration {
    let library = blocksim_blocks::library();
    let mut sim = Simulation::from_path(model, &[], &library).expect("model");
    if let Some(t) = stop_time_s {
        sim.set_stop_time(t).expect("a stop time after the start");
    }
    let start = Instant::now();
    let result = sim.run(sinks);
    let took = start.elapsed();
    assert!(result.outcome.is_ok() && result.sink_warnings.is_empty(), "{:?}", result.sink_warnings);
    took
}

fn median(mut d: Vec<Duration>) -> Duration {
    d.sort();
    d[d.len() / 2]
}

/// The obvious way to use Rerun: log every row of every signal as it comes.
struct RowByRow {
    rec: Option<rerun::RecordingStream>,
    path: PathBuf,
    entities: Vec<String>,
}

impl Sink for RowByRow {
    fn begin(&mut self, info: &RunInfo) -> std::io::Result<()> {
        let rec =
            rerun::RecordingStreamBuilder::new("blocksim_bench").save(&self.path).map_err(std::io::Error::other)?;
        self.entities = info.signals.iter().map(|s| format!("/{}/{}", s.block, s.port)).collect();
        self.rec = Some(rec);
        Ok(())
    }
    fn sample(&mut self, t: f64, values: &[f64]) -> std::io::Result<()> {
        let rec = self.rec.as_ref().unwrap();
        rec.set_duration_secs("sim_time", t);
        for (e, v) in self.entities.iter().zip(values) {
            rec.log(e.as_str(), &rerun::Scalars::single(*v)).map_err(std::io::Error::other)?;
        }
        Ok(())
    }
    fn end(&mut self, _end: &RunEnd) -> std::io::Result<()> {
        if let Some(rec) = self.rec.take() {
            rec.flush_blocking().map_err(std::io::Error::other)?;
        }
        Ok(())
    }
    fn describe(&self) -> String {
        "row-by-row Rerun".into()
    }
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    // cargo bench passes `--bench`; a path among the arguments names the model.
    let chosen = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let (model, stop) = match &chosen {
        Some(path) => (root.join(path), None),
        None => (root.join("models/examples/oscillator.toml"), Some(STOP_TIME_S)),
    };
    let dir = std::env::temp_dir().join(format!("blocksim-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (csv, rrd, naive) = (dir.join("osc.csv"), dir.join("osc.rrd"), dir.join("naive.rrd"));

    type Case<'a> = (&'a str, Box<dyn Fn() -> Duration + 'a>);
    let cases: Vec<Case> = vec![
        ("no output", Box::new(|| timed(&model, stop, &mut []))),
        ("--csv", Box::new(|| timed(&model, stop, &mut [&mut CsvSink::create(&csv).unwrap()]))),
        ("--rrd (columnar batches)", Box::new(|| timed(&model, stop, &mut [&mut RerunSink::save(&rrd).unwrap()]))),
        (
            "--csv --rrd",
            Box::new(|| {
                timed(&model, stop, &mut [&mut CsvSink::create(&csv).unwrap(), &mut RerunSink::save(&rrd).unwrap()])
            }),
        ),
        (
            "rerun row by row",
            Box::new(|| {
                timed(&model, stop, &mut [&mut RowByRow { rec: None, path: naive.clone(), entities: Vec::new() }])
            }),
        ),
    ];

    timed(&model, stop, &mut []); // warm-up
    match &chosen {
        Some(path) => println!("{path} over its stop time, median of {REPEATS} runs:"),
        None => println!("oscillator, {STOP_TIME_S} s simulated, 20001 rows x 6 signals, median of {REPEATS} runs:"),
    }
    let mut base = None;
    let mut columnar = None;
    for (name, case) in &cases {
        let m = median((0..REPEATS).map(|_| case()).collect());
        let base_s = *base.get_or_insert(m.as_secs_f64());
        let extra = match *name {
            "--rrd (columnar batches)" => {
                columnar = Some(m.as_secs_f64() - base_s);
                String::new()
            }
            "rerun row by row" => match columnar {
                Some(c) if c > 0.0 => {
                    format!("  (sink cost {:.1}x that of columnar batches)", (m.as_secs_f64() - base_s) / c)
                }
                _ => String::new(),
            },
            _ => String::new(),
        };
        println!("  {name:<26} {:>9.2} ms   x{:.2}{extra}", m.as_secs_f64() * 1e3, m.as_secs_f64() / base_s);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
