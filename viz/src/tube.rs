//! Tube comparison of a signal with a reference in time and value, as the Modelica
//! regression tests (csv-compare) judge results: an event that moves by a little shifts a
//! jump sideways, which a row-by-row comparison sees as an error of the full jump height,
//! and a tube does not.
//!
//! The reference y_ref(t) (piecewise linear between its samples) gets a tube: at time t,
//! the lowest and highest reference values within `delta_t` either side, widened by
//! `delta_y`. With a relative tolerance `tol`, `delta_t = tol (t_last - t_first)` and
//! `delta_y = tol (y_max - y_min)` of the reference (`tol max(|y|, 1)` for a constant one),
//! as csv-compare sizes its tubes. A signal passes if every sample lies in the tube.

use crate::compare::CsvTable;

/// Where a signal first leaves the tube.
#[derive(Debug, Clone, PartialEq)]
pub struct TubeViolation {
    /// Time of the sample (s).
    pub t: f64,
    /// The signal's value there.
    pub value: f64,
    /// The tube's bounds there.
    pub lower: f64,
    /// See `lower`.
    pub upper: f64,
}

/// A reference curve and the tube around it.
#[derive(Debug, Clone)]
pub struct Tube<'r> {
    times: &'r [f64],
    values: &'r [f64],
    /// Half-width in time (s).
    pub delta_t: f64,
    /// Half-height in value.
    pub delta_y: f64,
}

impl<'r> Tube<'r> {
    /// The tube of relative tolerance `tol` around the reference `values` at `times`
    /// (increasing; at least two samples).
    pub fn new(times: &'r [f64], values: &'r [f64], tol: f64) -> Self {
        assert!(times.len() == values.len() && times.len() >= 2, "a reference needs two samples or more");
        let (min, max) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &y| (lo.min(y), hi.max(y)));
        let range = max - min;
        let delta_y = if range > 0.0 { tol * range } else { tol * max.abs().max(1.0) };
        Tube { times, values, delta_t: tol * (times[times.len() - 1] - times[0]), delta_y }
    }

    /// The reference at `t`, linear between samples, held outside them.
    fn at(&self, t: f64) -> f64 {
        let k = self.times.partition_point(|&s| s <= t);
        match k {
            0 => self.values[0],
            k if k == self.times.len() => self.values[k - 1],
            k => {
                let (t0, t1) = (self.times[k - 1], self.times[k]);
                let (y0, y1) = (self.values[k - 1], self.values[k]);
                // Two samples at one time (both sides of an event): the later one.
                if t1 == t0 {
                    y1
                } else {
                    y0 + (y1 - y0) * (t - t0) / (t1 - t0)
                }
            }
        }
    }

    /// The tube's bounds at `t`: the extremes of the reference over `[t - delta_t, t + delta_t]`
    /// (at the window's ends or at samples inside it), widened by `delta_y`.
    pub fn bounds(&self, t: f64) -> (f64, f64) {
        let (from, to) = (t - self.delta_t, t + self.delta_t);
        let (first, last) = (self.times.partition_point(|&s| s < from), self.times.partition_point(|&s| s <= to));
        let inside = self.values[first..last].iter().copied();
        let (lo, hi) = [self.at(from), self.at(to)]
            .into_iter()
            .chain(inside)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| (lo.min(y), hi.max(y)));
        (lo - self.delta_y, hi + self.delta_y)
    }

    /// The first sample of the signal (`times`, `values`) outside the tube, if any; a NaN
    /// is outside.
    pub fn first_violation(&self, times: &[f64], values: &[f64]) -> Option<TubeViolation> {
        times.iter().zip(values).find_map(|(&t, &value)| {
            let (lower, upper) = self.bounds(t);
            (!(lower..=upper).contains(&value)).then_some(TubeViolation { t, value, lower, upper })
        })
    }
}

/// Two results compared signal by signal in tubes around the reference.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TubeComparison {
    /// The relative tolerance of the tubes.
    pub tolerance: f64,
    /// Each signal both have, in the reference's order, and where it leaves its tube.
    pub signals: Vec<(String, Option<TubeViolation>)>,
    /// In the reference but not in the actual result.
    pub missing: Vec<String>,
    /// In the actual result but not in the reference.
    pub extra: Vec<String>,
}

impl TubeComparison {
    /// Every signal there and inside its tube.
    pub fn passed(&self) -> bool {
        self.missing.is_empty() && self.extra.is_empty() && self.signals.iter().all(|(_, v)| v.is_none())
    }

    /// The signal that leaves its tube first, and where: where the two runs diverge.
    pub fn first_divergence(&self) -> Option<(&str, &TubeViolation)> {
        self.signals
            .iter()
            .filter_map(|(name, v)| v.as_ref().map(|v| (name.as_str(), v)))
            .min_by(|a, b| a.1.t.total_cmp(&b.1.t))
    }

    /// One line per signal that leaves its tube (in order of time), then what is
    /// missing, then the first divergence.
    pub fn report(&self) -> String {
        let mut failing: Vec<(&str, &TubeViolation)> =
            self.signals.iter().filter_map(|(name, v)| v.as_ref().map(|v| (name.as_str(), v))).collect();
        failing.sort_by(|a, b| a.1.t.total_cmp(&b.1.t));
        let mut lines: Vec<String> = failing
            .iter()
            .map(|(name, v)| {
                format!(
                    "FAIL {name:<40} leaves its tube at t = {}: {} outside [{}, {}]",
                    v.t, v.value, v.lower, v.upper
                )
            })
            .collect();
        lines.extend(self.missing.iter().map(|m| format!("FAIL {m}: missing from the result")));
        lines.extend(self.extra.iter().map(|e| format!("FAIL {e}: not in the reference")));
        let inside = self.signals.len() - failing.len();
        lines.push(format!("{inside} of {} signals within tubes of tolerance {}", self.signals.len(), self.tolerance));
        if let Some((name, v)) = self.first_divergence() {
            lines.push(format!("the runs diverge first at t = {} s, in {name}", v.t));
        }
        lines.join("\n")
    }
}

/// `actual` against `reference` (blocksim CSVs, or any with time first), each common
/// signal in its tube of relative tolerance `tol`; the time axes may differ.
pub fn compare_in_tubes(reference: &CsvTable, actual: &CsvTable, tol: f64) -> TubeComparison {
    // Columns match by name, with or without the unit blocksim writes after it
    // (`engine.w [rad/s]` is `engine.w` of a reference result that has none).
    let bare = |c: &str| c.split(" [").next().unwrap_or(c).to_string();
    let mut cmp = TubeComparison { tolerance: tol, ..Default::default() };
    for (c, name) in reference.columns.iter().enumerate() {
        let Some(a) = actual.columns.iter().position(|n| bare(n) == bare(name)) else {
            cmp.missing.push(name.clone());
            continue;
        };
        let violation = if reference.times.len() < 2 {
            None
        } else {
            Tube::new(&reference.times, &reference.data[c], tol).first_violation(&actual.times, &actual.data[a])
        };
        cmp.signals.push((name.clone(), violation));
    }
    cmp.extra =
        actual.columns.iter().filter(|n| !reference.columns.iter().any(|r| bare(r) == bare(n))).cloned().collect();
    cmp
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_jump_that_moves_a_little_stays_in_the_tube_and_one_that_moves_much_does_not() {
        // A step from 0 to 1 at t = 1 in a reference over [0, 2]: tol 1e-2 gives 0.02 s.
        let reference_t = [0.0, 1.0, 1.0, 2.0];
        let reference_y = [0.0, 0.0, 1.0, 1.0];
        let tube = Tube::new(&reference_t, &reference_y, 1e-2);
        let grid: Vec<f64> = (0..=200).map(|k| k as f64 * 0.01).collect();
        let step_at = |t0: f64| grid.iter().map(|&t| if t >= t0 { 1.0 } else { 0.0 }).collect::<Vec<_>>();
        assert_eq!(tube.first_violation(&grid, &step_at(1.01)), None, "10 ms late: inside");
        let late = tube.first_violation(&grid, &step_at(1.05)).expect("50 ms late: outside");
        assert!((late.t - 1.03).abs() < 1e-9 && late.value == 0.0, "{late:?}");
        let mut off = step_at(1.0);
        off[50] += 0.011;
        let high = tube.first_violation(&grid, &off).expect("above the band");
        assert!((high.t - 0.5).abs() < 1e-12 && (high.upper - 0.01).abs() < 1e-12, "{high:?}");
        let mut nan = step_at(1.0);
        nan[7] = f64::NAN;
        assert!(tube.first_violation(&grid, &nan).is_some());
    }

    #[test]
    fn two_runs_are_compared_in_tubes_and_the_first_divergence_is_named() {
        let reference = crate::compare::parse_csv("time,a,b\n0,0,1\n1,0,1\n1,1,1\n2,1,3\n", "r.csv").unwrap();
        // `a` jumps 10 ms late (inside 2e-2 * 2 s), `b` is off by 0.5 from t = 1.5.
        let actual =
            crate::compare::parse_csv("time,a,b,c\n0,0,1,0\n1.01,0,1,0\n1.01,1,1,0\n1.5,1,2.5,0\n2,1,3,0\n", "a.csv")
                .unwrap();
        let cmp = compare_in_tubes(&reference, &actual, 2e-2);
        assert!(!cmp.passed());
        assert_eq!(cmp.signals[0], ("a".to_string(), None));
        let (name, v) = cmp.first_divergence().expect("b leaves its tube");
        assert_eq!((name, v.t, v.value), ("b", 1.5, 2.5));
        assert_eq!(cmp.extra, ["c"]);
        let report = cmp.report();
        assert!(report.contains("the runs diverge first at t = 1.5 s, in b"), "{report}");
        assert!(report.contains("1 of 2 signals within tubes of tolerance 0.02"), "{report}");
    }
}
