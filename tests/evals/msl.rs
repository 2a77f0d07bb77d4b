//! Examples of the Modelica Standard Library's rotational package, rebuilt as blocksim
//! models (models/validation/msl_*.toml), against the MSL's own reference results
//! (tests/data/msl/, sampled from github.com/modelica/MAP-LIB_ReferenceResults v4.0.0):
//! within csv-compare tubes of tolerance 2e-3 (the MSL's regression criterion), under
//! each suitable solver, plus the closed forms the examples are built around.

use blocksim_viz::Tube;

use crate::common::{run_with_solver, Outcome};

/// An MSL reference result: its time column and named signal columns.
struct Reference {
    names: Vec<String>,
    times: Vec<f64>,
    columns: Vec<Vec<f64>>,
}

impl Reference {
    fn read(relative: &str) -> Reference {
        let path = crate::common::model_path(relative);
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut lines = text.lines().filter(|l| !l.starts_with('#'));
        let header: Vec<String> = lines.next().expect("a header").split(',').map(str::to_string).collect();
        let mut columns = vec![Vec::new(); header.len()];
        for line in lines {
            for (column, value) in columns.iter_mut().zip(line.split(',')) {
                column.push(value.parse::<f64>().expect("a number"));
            }
        }
        let times = columns.remove(0);
        Reference { names: header[1..].to_vec(), times, columns }
    }

    fn column(&self, name: &str) -> &[f64] {
        let i = self.names.iter().position(|n| n == name).unwrap_or_else(|| panic!("no column {name}"));
        &self.columns[i]
    }

    /// Times at which column `name` (a mode) changes value.
    fn changes(&self, name: &str) -> Vec<f64> {
        let values = self.column(name);
        (1..values.len()).filter(|&k| values[k] != values[k - 1]).map(|k| self.times[k]).collect()
    }
}

/// Each of `signals` within the reference's tube of tolerance 2e-3; returns the largest
/// pointwise difference, for the record.
fn within_tubes(out: &Outcome, reference: &Reference, signals: &[&str], what: &str) -> f64 {
    let mut largest = 0.0f64;
    for signal in signals {
        let tube = Tube::new(&reference.times, reference.column(signal), 2e-3);
        let ours = out.series(signal);
        if let Some(v) = tube.first_violation(&out.memory.times, &ours) {
            panic!("{what}: {signal} leaves the tube at t = {} s: {} outside [{}, {}]", v.t, v.value, v.lower, v.upper);
        }
        for (&t, &y) in out.memory.times.iter().zip(&ours) {
            let k = reference.times.partition_point(|&s| s < t).min(reference.times.len() - 1);
            if reference.times[k] == t {
                largest = largest.max((y - reference.column(signal)[k]).abs());
            }
        }
    }
    largest
}

/// The times `block` logs a message starting with one of `prefixes`.
fn event_times(out: &Outcome, block: &str, prefixes: &[&str]) -> Vec<f64> {
    out.result
        .events
        .iter()
        .filter(|e| e.block == block && prefixes.iter().any(|p| e.message.starts_with(p)))
        .map(|e| e.t)
        .collect()
}

const SOLVERS: [(&str, Option<f64>, f64); 3] =
    [("dopri5", None, 1e-8), ("radau5", None, 1e-8), ("rk4", Some(1e-4), 1e-6)];

#[test]
fn simple_gear_shift_matches_the_msl_reference() {
    let reference = Reference::read("tests/data/msl/simple_gear_shift.csv");
    // Reference modes: the brake slides from its breakaway, the clutch sticks at lock-up.
    let brake_breakaway = reference.changes("brake.mode")[0];
    let clutch_lock = *reference.changes("clutch.mode").last().expect("the clutch locks");
    for (method, step, rtol) in SOLVERS {
        let out = run_with_solver("models/validation/msl_simple_gear_shift.toml", method, step, rtol, rtol * 1e-2);
        let what = format!("SimpleGearShift, {method}");
        let largest = within_tubes(&out, &reference, &["engine.w", "load.w"], &what);
        println!("{what}: within the tubes; largest difference at the reference's samples {largest:.2e} rad/s");

        let breakaway = event_times(&out, "brake", &["breakaway"]);
        let lock = event_times(&out, "clutch", &["locked"]);
        println!(
            "{what}: brake breakaway {breakaway:?} (MSL {brake_breakaway}), clutch lock {lock:?} (MSL {clutch_lock})"
        );
        assert_eq!((breakaway.len(), lock.len()), (1, 1), "{what}: {:?}", out.result.events);
        assert!((breakaway[0] - brake_breakaway).abs() < 1e-6, "{what}: breakaway at {}", breakaway[0]);
        assert!((lock[0] - clutch_lock).abs() < 1e-6, "{what}: lock at {}", lock[0]);

        // Closed forms: ring held, load / engine = 1 / (1 + 75/50); locked, one speed.
        let (engine, load) = (out.series("engine.w"), out.series("load.w"));
        for (k, &t) in out.memory.times.iter().enumerate() {
            if t > 0.6 && t < 2.0 {
                assert!((load[k] / engine[k] - 0.4).abs() < 1e-9, "{what}: ratio {} at {t}", load[k] / engine[k]);
            } else if t > lock[0] {
                assert!((load[k] - engine[k]).abs() < 1e-9 * engine[k].abs().max(1.0), "{what}: at {t}");
            }
        }
    }
}

#[test]
fn one_way_clutch_matches_the_msl_reference() {
    let reference = Reference::read("tests/data/msl/one_way_clutch.csv");
    for (method, step, rtol) in SOLVERS {
        let out = run_with_solver("models/validation/msl_one_way_clutch.toml", method, step, rtol, rtol * 1e-2);
        let what = format!("OneWayClutch, {method}");
        let largest = within_tubes(&out, &reference, &["inertiaIn.w"], &what);
        println!("{what}: within the tubes; largest difference at the reference's samples {largest:.2e} rad/s");

        // Never a negative overrun (b slower than a) beyond the accuracy of the located lock
        // (radau5's dense output, read at the samples just before it, is good to ~1e-8),
        // and locked: one speed.
        let (overrun, mode) = (out.series("oneWayClutch.overrun_speed"), out.series("oneWayClutch.mode"));
        assert!(
            overrun.iter().all(|&w| w > -1e-7),
            "{what}: min overrun {:?}",
            overrun.iter().cloned().fold(0.0, f64::min)
        );
        assert!(overrun.iter().zip(&mode).filter(|(_, &m)| m == 2.0).all(|(w, _)| w.abs() < 1e-9));
        // Locks three times with the clutch off (catching up) and on, frees as the reference does.
        let locks = event_times(&out, "oneWayClutch", &["locked"]);
        let frees = event_times(&out, "oneWayClutch", &["freed"]);
        println!("{what}: locked at {locks:?}, freed at {frees:?}");
        // At 1.5 s the overrun comes back to zero tangentially (the drive torque's
        // integral over 7 pi .. 9 pi is zero): a solver may lock there for an instant and
        // free again at once, as the reference itself does (1.4997 .. 1.5000 s).
        let touch = |t: &f64| (t - 1.5).abs() < 1e-6;
        let (locks, frees): (Vec<f64>, Vec<f64>) = (
            locks.iter().copied().filter(|t| !touch(t)).collect(),
            frees.iter().copied().filter(|t| !touch(t)).collect(),
        );
        assert_eq!((locks.len(), frees.len()), (4, 3), "{what}: {:?}", out.result.events);
        // Disengaged and locked, the freewheel frees when the drive torque turns negative:
        // 10 sin(2 pi 3 t) changes sign at t = 1/6 s.
        assert!((frees[0] - 1.0 / 6.0).abs() < 1e-6, "{what}: freed at {}", frees[0]);
        // The engagement pulse ends at 0.95 s, when the clutch held the shafts together
        // against a negative drive torque: the freewheel frees at once.
        assert!((frees[1] - 0.95).abs() < 1e-9, "{what}: freed at {}", frees[1]);
    }
}
