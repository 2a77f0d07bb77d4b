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
}
