//! Jacobians df/dx for the implicit methods: the structure the system reports, storage,
//! and evaluation (the system's own analytic Jacobian, or forward differences over
//! groups of structurally independent columns, so that a sparse system costs a few
//! right-hand-side evaluations instead of one per state).
//!
//! A Jacobian is stored densely, or on its sparsity pattern (compressed sparse columns)
//! when the system is large and sparse enough for the sparse LU of [`crate::linalg`] to
//! pay: the [`JacobianEvaluator`] chooses, so an integrator only ever holds a `Jacobian`.

use std::sync::Arc;

use crate::defaults;
use crate::error::SolverError;
use crate::integrator::{OdeSystem, SolverStats};

/// Which entries of an n x n Jacobian may be nonzero, column by column (compressed
/// sparse column pattern; rows sorted, without duplicates).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sparsity {
    n: usize,
    col_starts: Vec<usize>,
    row_indices: Vec<usize>,
}

impl Sparsity {
    /// From the rows of each column (any order; duplicates and out-of-range rows dropped).
    pub fn from_columns(n: usize, columns: &[Vec<usize>]) -> Sparsity {
        let mut col_starts = Vec::with_capacity(n + 1);
        let mut row_indices = Vec::new();
        col_starts.push(0);
        for j in 0..n {
            let mut rows: Vec<usize> =
                columns.get(j).map(|c| c.iter().copied().filter(|&i| i < n).collect()).unwrap_or_default();
            rows.sort_unstable();
            rows.dedup();
            row_indices.extend(rows);
            col_starts.push(row_indices.len());
        }
        Sparsity { n, col_starts, row_indices }
    }

    /// Every entry possibly nonzero.
    pub fn dense(n: usize) -> Sparsity {
        let columns: Vec<Vec<usize>> = (0..n).map(|_| (0..n).collect()).collect();
        Sparsity::from_columns(n, &columns)
    }

    pub fn dimension(&self) -> usize {
        self.n
    }

    /// Rows of column `j` that may be nonzero.
    pub fn column(&self, j: usize) -> &[usize] {
        &self.row_indices[self.col_starts[j]..self.col_starts[j + 1]]
    }

    pub fn nnz(&self) -> usize {
        self.row_indices.len()
    }

    /// Where entry (row, col) sits among the pattern's entries (column by column), if it
    /// is in the pattern.
    pub fn position(&self, row: usize, col: usize) -> Option<usize> {
        let start = self.col_starts[col];
        self.column(col).binary_search(&row).ok().map(|k| start + k)
    }

    /// Start of each column's entries, and one past the last (n + 1 offsets).
    pub fn col_starts(&self) -> &[usize] {
        &self.col_starts
    }

    /// Row of each entry, column by column.
    pub fn row_indices(&self) -> &[usize] {
        &self.row_indices
    }

    /// Greedy colouring of the columns: columns in one group share no row, so one
    /// perturbation of all of them at once recovers each column. Returns the groups.
    pub fn column_groups(&self) -> Vec<Vec<usize>> {
        let mut groups: Vec<Vec<usize>> = Vec::new();
        // For each group, which rows its columns already touch.
        let mut touched: Vec<Vec<bool>> = Vec::new();
        for j in 0..self.n {
            let rows = self.column(j);
            let fit = touched.iter().position(|t| rows.iter().all(|&i| !t[i]));
            let g = match fit {
                Some(g) => g,
                None => {
                    groups.push(Vec::new());
                    touched.push(vec![false; self.n]);
                    groups.len() - 1
                }
            };
            groups[g].push(j);
            for &i in rows {
                touched[g][i] = true;
            }
        }
        groups
    }

    /// Whether a Jacobian with this pattern is large and sparse enough that sparse LU
    /// beats dense LU: more than [`defaults::SPARSE_LU_MIN_DIMENSION`] states and LU
    /// factors of `shift M - J` predicted to fill at most [`defaults::SPARSE_LU_MAX_FILL`]
    /// of n^2 (a symbolic analysis, O(fill); callers keep the answer).
    pub fn favours_sparse_lu(&self) -> bool {
        let n = self.n;
        if n <= defaults::SPARSE_LU_MIN_DIMENSION {
            return false;
        }
        // The factors hold at least the pattern: skip the analysis for dense ones.
        let limit = defaults::SPARSE_LU_MAX_FILL * (n as f64) * (n as f64);
        (self.nnz() as f64) <= limit && crate::linalg::predicted_lu_fill(self) <= defaults::SPARSE_LU_MAX_FILL
    }
}

/// The pattern a system's Jacobian has now ([`OdeSystem::current_sparsity`]).
#[derive(Debug, Clone, Copy)]
pub struct CurrentSparsity<'a> {
    /// A number that changes whenever the pattern does.
    pub generation: u64,
    /// A subset of the system's [`OdeSystem::jacobian_sparsity`].
    pub pattern: &'a Sparsity,
}

/// An n x n Jacobian: dense and column-major ([`Jacobian::zeros`]), or only the entries of
/// a sparsity pattern ([`Jacobian::with_sparsity`]). `get` and `set` work on both; an
/// entry outside the pattern reads as zero.
#[derive(Debug, Clone, PartialEq)]
pub struct Jacobian {
    n: usize,
    /// `None`: dense. `Some`: `values` holds the pattern's entries, column by column.
    /// Shared (not copied) with the evaluator and the LU that use the same pattern.
    pattern: Option<Arc<Sparsity>>,
    values: Vec<f64>,
}

impl Jacobian {
    /// A dense n x n Jacobian of zeros.
    pub fn zeros(n: usize) -> Jacobian {
        Jacobian { n, pattern: None, values: vec![0.0; n * n] }
    }

    /// Zeros on `pattern`, stored sparsely (the entries of `pattern` only).
    pub fn with_sparsity(pattern: &Sparsity) -> Jacobian {
        Jacobian::on_pattern(Arc::new(pattern.clone()))
    }

    fn on_pattern(pattern: Arc<Sparsity>) -> Jacobian {
        Jacobian { n: pattern.dimension(), values: vec![0.0; pattern.nnz()], pattern: Some(pattern) }
    }

    pub fn dimension(&self) -> usize {
        self.n
    }

    /// The pattern the entries are stored on; `None` when dense.
    pub fn sparsity(&self) -> Option<&Sparsity> {
        self.pattern.as_deref()
    }

    /// The shared pattern, for the LU to recognise one it has analysed.
    pub(crate) fn shared_sparsity(&self) -> Option<&Arc<Sparsity>> {
        self.pattern.as_ref()
    }

    pub fn get(&self, row: usize, col: usize) -> f64 {
        match &self.pattern {
            None => self.values[col * self.n + row],
            Some(p) => p.position(row, col).map_or(0.0, |k| self.values[k]),
        }
    }

    /// Sets entry (row, col). A nonzero outside the sparsity pattern (a system whose
    /// analytic Jacobian disagrees with the sparsity it reported) turns the storage
    /// dense rather than losing the entry.
    pub fn set(&mut self, row: usize, col: usize, value: f64) {
        let n = self.n;
        match &self.pattern {
            None => self.values[col * n + row] = value,
            Some(p) => match p.position(row, col) {
                Some(k) => self.values[k] = value,
                None if value == 0.0 => {}
                None => {
                    self.make_dense();
                    self.values[col * n + row] = value;
                }
            },
        }
    }

    fn make_dense(&mut self) {
        if let Some(p) = self.pattern.take() {
            let mut dense = vec![0.0; self.n * self.n];
            for j in 0..self.n {
                for (k, &i) in p.column(j).iter().enumerate() {
                    dense[j * self.n + i] = self.values[p.col_starts[j] + k];
                }
            }
            self.values = dense;
        }
    }

    pub fn fill_zero(&mut self) {
        self.values.iter_mut().for_each(|v| *v = 0.0);
    }

    /// The stored values: for a dense Jacobian all n * n entries column-major; for a
    /// sparse one the pattern's entries, column by column (see [`Sparsity::col_starts`]).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// `out = J v`.
    pub fn mul_vec(&self, v: &[f64], out: &mut [f64]) {
        let n = self.n;
        out[..n].fill(0.0);
        for (j, &vj) in v.iter().enumerate().take(n) {
            if vj == 0.0 {
                continue;
            }
            match &self.pattern {
                None => {
                    for (o, &a) in out.iter_mut().zip(&self.values[j * n..(j + 1) * n]) {
                        *o += a * vj;
                    }
                }
                Some(p) => {
                    let start = p.col_starts[j];
                    for (k, &i) in p.column(j).iter().enumerate() {
                        out[i] += self.values[start + k] * vj;
                    }
                }
            }
        }
    }
}

/// Evaluates the Jacobian of one system, reusing its buffers and its column grouping.
pub struct JacobianEvaluator {
    n: usize,
    sparsity: Arc<Sparsity>,
    groups: Vec<Vec<usize>>,
    x_perturbed: Vec<f64>,
    f_perturbed: Vec<f64>,
    increment_floor: f64,
    /// Algebraic rows (empty for an ODE), and which columns have entries in them.
    algebraic: Vec<bool>,
    touches_algebraic: Vec<bool>,
    redo: Vec<Redo>,
    /// Store J on the system's pattern (so that the LU can be sparse). Cleared for good
    /// if the system's analytic Jacobian writes outside that pattern.
    sparse_storage: bool,
    /// The system's finer pattern now, if it reports one: finite differences perturb its
    /// column groups instead (models/amt4_us06.toml: 7 instead of 26 for 35 states).
    current: Option<CurrentPattern>,
}

/// A system's current pattern ([`OdeSystem::current_sparsity`]) and what finite
/// differences derive from it, kept until its generation changes.
struct CurrentPattern {
    generation: u64,
    pattern: Sparsity,
    groups: Vec<Vec<usize>>,
    /// Per entry of `pattern`, its position among the entries of the reported pattern
    /// (where a Jacobian stored on that pattern keeps it).
    position: Vec<usize>,
}

/// Where a Jacobian is evaluated: the time, the state and the right-hand side there.
#[derive(Clone, Copy)]
struct Point<'a> {
    t: f64,
    x: &'a [f64],
    fx: &'a [f64],
}

/// The pattern finite differences follow for one Jacobian, and its column groups.
#[derive(Clone, Copy)]
struct Columns<'a> {
    pattern: &'a Sparsity,
    groups: &'a [Vec<usize>],
    /// For the current pattern: where its entries sit in the reported one.
    position: Option<&'a [usize]>,
}

impl JacobianEvaluator {
    /// For `sys`, with the increment floor [`defaults::DEFAULT_FD_INCREMENT_FLOOR`].
    pub fn new(sys: &dyn OdeSystem) -> JacobianEvaluator {
        let n = sys.dimension();
        let reported = sys.jacobian_sparsity().filter(|s| s.dimension() == n);
        let sparse_storage = reported.is_some_and(Sparsity::favours_sparse_lu);
        let sparsity = Arc::new(reported.cloned().unwrap_or_else(|| Sparsity::dense(n)));
        let groups = sparsity.column_groups();
        let algebraic = sys.algebraic_components().filter(|m| m.len() == n).map(<[bool]>::to_vec).unwrap_or_default();
        let touches_algebraic =
            (0..n).map(|j| sparsity.column(j).iter().any(|&i| algebraic.get(i).copied().unwrap_or(false))).collect();
        JacobianEvaluator {
            n,
            sparsity,
            groups,
            x_perturbed: vec![0.0; n],
            f_perturbed: vec![0.0; n],
            increment_floor: defaults::DEFAULT_FD_INCREMENT_FLOOR,
            algebraic,
            touches_algebraic,
            redo: vec![Redo::No; n],
            sparse_storage,
            current: None,
        }
    }

    /// Sets the magnitude below which a state counts as zero when choosing its
    /// finite-difference increment; pass the absolute tolerance. A floor that is not
    /// positive and finite (atol = 0, pure relative control) keeps the previous one.
    pub fn with_increment_floor(mut self, floor: f64) -> JacobianEvaluator {
        if floor > 0.0 && floor.is_finite() {
            self.increment_floor = floor;
        }
        self
    }

    /// Right-hand-side evaluations one finite-difference Jacobian costs (with the
    /// system's current pattern, as of the last evaluation).
    pub fn groups(&self) -> usize {
        self.current.as_ref().map_or(self.groups.len(), |c| c.groups.len())
    }

    /// Takes the system's current pattern if it reports one (a subset of the pattern it
    /// reported first; one that is not is a system's mistake, and ignored), deriving its
    /// column groups when its generation is new: at a change of mode, not per Jacobian.
    fn follow_current_pattern(&mut self, sys: &mut dyn OdeSystem) {
        let Some(now) = sys.current_sparsity().filter(|c| c.pattern.dimension() == self.n) else {
            self.current = None;
            return;
        };
        if self.current.as_ref().is_some_and(|c| c.generation == now.generation) {
            return;
        }
        let position: Option<Vec<usize>> = (0..self.n)
            .flat_map(|j| now.pattern.column(j).iter().map(move |&i| (i, j)))
            .map(|(i, j)| self.sparsity.position(i, j))
            .collect();
        self.current = position.map(|position| CurrentPattern {
            generation: now.generation,
            pattern: now.pattern.clone(),
            groups: now.pattern.column_groups(),
            position,
        });
    }

    /// Finite-difference increment of state j at value `xj`. Three regimes:
    /// - |x_j| >= 1: sqrt(eps) |x_j|, the textbook relative increment (Dennis & Schnabel
    ///   5.4), so that a pressure in Pa gets the same relative increment as one in bar;
    /// - moderate states: RADAU5's sqrt(eps max(1e-5, |x_j|)) (Hairer & Wanner IV.8),
    ///   larger than sqrt(eps) |x_j| and so less exposed to round-off;
    /// - tiny states: at most [`FD_MAX_RELATIVE_INCREMENT`] max(|x_j|, floor), floor = atol
    ///   (scipy's `num_jac` also floors at atol). RADAU5's increment is 5e-11 there, which
    ///   swamps a concentration of 1e-13 (Robertson's y2): its truncation error
    ///   3e7 * 5e-11 in d(3e7 y2^2)/d y2 = 6e-6 is 200 times the entry, and Newton crawls.
    fn increment(&self, xj: f64) -> f64 {
        let a = xj.abs();
        let relative = f64::EPSILON.sqrt() * a;
        let capped = FD_MAX_RELATIVE_INCREMENT * a.max(self.increment_floor);
        relative.max(radau_increment(a).min(capped))
    }

    /// RADAU5's increment, where it is the larger one, for rows that the tiny-state
    /// increment cannot resolve against round-off: algebraic rows (a residual near 0
    /// whose terms have the size of the states, e.g. y1 + y2 + y3 - 1 at y3 = 0, where a
    /// change of 1e-22 vanishes), and columns whose differences were lost in rounding.
    fn rounding_increment(&self, xj: f64) -> Option<f64> {
        let h = radau_increment(xj.abs());
        (h > self.increment(xj)).then_some(h)
    }

    /// Whether the differences of column j (in `f_perturbed`) on differential rows are at
    /// the level of round-off of f: scipy's test `max |df| < eps^0.875 max(|f|, |f + df|)`
    /// at the row of the largest change, or no change at all.
    fn lost_in_rounding(&self, columns: Columns, j: usize, fx: &[f64]) -> bool {
        let mut worst: Option<(usize, f64)> = None;
        for &i in columns.pattern.column(j) {
            if self.is_algebraic(i) {
                continue;
            }
            let d = (self.f_perturbed[i] - fx[i]).abs();
            if worst.is_none_or(|(_, w)| d > w) {
                worst = Some((i, d));
            }
        }
        match worst {
            None => false,
            Some((_, 0.0)) => true,
            Some((i, d)) => d < FD_ROUNDING_REJECT * fx[i].abs().max(self.f_perturbed[i].abs()),
        }
    }

    fn is_algebraic(&self, i: usize) -> bool {
        self.algebraic.get(i).copied().unwrap_or(false)
    }

    /// Rows of column j (all, or only the algebraic ones) from `f_perturbed`, perturbed by
    /// the increment now in `x_perturbed`.
    fn write_column(
        &self,
        jac: &mut Jacobian,
        columns: Columns,
        direct: bool,
        j: usize,
        x: &[f64],
        fx: &[f64],
        algebraic_only: bool,
    ) {
        // The increment actually applied, after rounding x_j + h.
        let h = self.x_perturbed[j] - x[j];
        let start = columns.pattern.col_starts[j];
        for (k, &i) in columns.pattern.column(j).iter().enumerate() {
            if algebraic_only && !self.is_algebraic(i) {
                continue;
            }
            let d = (self.f_perturbed[i] - fx[i]) / h;
            if direct {
                let at = columns.position.map_or(start + k, |p| p[start + k]);
                jac.values[at] = d;
            } else {
                jac.set(i, j, d);
            }
        }
    }

    /// df/dx at (t, x), where `fx` = f(t, x) is already known. Counts the evaluation and
    /// the right-hand sides it used in `stats`. For a large sparse system `jac` is
    /// re-laid on the system's pattern at the first call (one allocation).
    ///
    /// Forward differences, one right-hand side per group of structurally independent
    /// columns, plus one for a group where some column needs the larger increment (see
    /// `rounding_increment`).
    pub fn evaluate(
        &mut self,
        sys: &mut dyn OdeSystem,
        t: f64,
        x: &[f64],
        fx: &[f64],
        jac: &mut Jacobian,
        stats: &mut SolverStats,
    ) -> Result<(), SolverError> {
        stats.jacobian_evals += 1;
        let on_pattern = jac.shared_sparsity().is_some_and(|p| Arc::ptr_eq(p, &self.sparsity));
        if self.sparse_storage && !on_pattern {
            *jac = Jacobian::on_pattern(self.sparsity.clone());
        }
        if sys.jacobian(t, x, jac).map_err(|e| SolverError::Rhs { t, message: e.message })? {
            if self.sparse_storage && jac.sparsity().is_none() {
                // It wrote outside its own pattern (and `set` kept the entry densely).
                self.sparse_storage = false;
            }
            return Ok(());
        }
        let direct = jac.shared_sparsity().is_some_and(|p| Arc::ptr_eq(p, &self.sparsity));
        self.follow_current_pattern(sys);
        if !direct {
            jac.fill_zero();
        } else if self.current.is_some() {
            // The entries outside the current pattern are zero in this mode.
            jac.values.fill(0.0);
        }
        // Taken out for the loop, which perturbs and writes through `self`.
        let current = self.current.take();
        let groups = std::mem::take(&mut self.groups);
        let reported = Arc::clone(&self.sparsity);
        let columns = match &current {
            Some(c) => Columns { pattern: &c.pattern, groups: &c.groups, position: Some(&c.position) },
            None => Columns { pattern: &reported, groups: &groups, position: None },
        };
        let result = self.differences(sys, Point { t, x, fx }, columns, (jac, direct), stats);
        self.groups = groups;
        self.current = current;
        result?;
        debug_assert_eq!(self.n, jac.dimension());
        Ok(())
    }

    /// The forward differences of [`JacobianEvaluator::evaluate`] at `at` over `columns`,
    /// written into `jac` (in place on its pattern if `direct`).
    fn differences(
        &mut self,
        sys: &mut dyn OdeSystem,
        at: Point,
        columns: Columns,
        (jac, direct): (&mut Jacobian, bool),
        stats: &mut SolverStats,
    ) -> Result<(), SolverError> {
        let Point { t, x, fx } = at;
        self.x_perturbed.copy_from_slice(x);
        for group in columns.groups {
            for &j in group {
                self.x_perturbed[j] = x[j] + self.increment(x[j]);
            }
            stats.rhs_evals += 1;
            sys.rhs(t, &self.x_perturbed, &mut self.f_perturbed)
                .map_err(|e| SolverError::Rhs { t, message: e.message })?;
            let mut again = false;
            for &j in group {
                self.write_column(jac, columns, direct, j, x, fx, false);
                self.x_perturbed[j] = x[j];
                self.redo[j] = Redo::No;
                if let Some(h) = self.rounding_increment(x[j]) {
                    self.redo[j] = if self.lost_in_rounding(columns, j, fx) {
                        Redo::Column
                    } else if self.touches_algebraic[j] {
                        Redo::AlgebraicRows
                    } else {
                        continue;
                    };
                    self.x_perturbed[j] = x[j] + h;
                    again = true;
                }
            }
            if again {
                stats.rhs_evals += 1;
                sys.rhs(t, &self.x_perturbed, &mut self.f_perturbed)
                    .map_err(|e| SolverError::Rhs { t, message: e.message })?;
                for &j in group {
                    if self.redo[j] != Redo::No {
                        self.write_column(jac, columns, direct, j, x, fx, self.redo[j] == Redo::AlgebraicRows);
                        self.x_perturbed[j] = x[j];
                    }
                }
            }
        }
        Ok(())
    }
}

/// Which rows of a column a second, larger finite-difference increment recomputes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Redo {
    No,
    AlgebraicRows,
    Column,
}

/// RADAU5's finite-difference increment sqrt(eps max(1e-5, |x|)) (Hairer & Wanner IV.8).
fn radau_increment(magnitude: f64) -> f64 {
    (f64::EPSILON * magnitude.max(1e-5)).sqrt()
}

/// Largest finite-difference increment relative to a tiny state (or to the floor):
/// truncation error stays ~1e-5 relative for a quadratic term, and round-off is still
/// ~1e-11 relative. RADAU5's increment applies where it is smaller than this, i.e. for
/// |x| > eps / 1e-10 = 2.2e-6.
const FD_MAX_RELATIVE_INCREMENT: f64 = 1e-5;

/// scipy's NUM_JAC_DIFF_REJECT = eps^0.875: a finite difference smaller than this
/// relative to f is round-off (scipy/integrate/_ivp/common.py).
const FD_ROUNDING_REJECT: f64 = 2.0e-14;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrator::FnSystem;

    #[test]
    fn tridiagonal_needs_three_groups() {
        let n: usize = 10;
        let columns: Vec<Vec<usize>> =
            (0..n).map(|j: usize| vec![j.saturating_sub(1), j, (j + 1).min(n - 1)]).collect();
        let s = Sparsity::from_columns(n, &columns);
        let groups = s.column_groups();
        assert_eq!(groups.len(), 3);
        for g in &groups {
            for (a, &ja) in g.iter().enumerate() {
                for &jb in &g[a + 1..] {
                    assert!(s.column(ja).iter().all(|r| !s.column(jb).contains(r)));
                }
            }
        }
    }

    #[test]
    fn finite_differences_match_the_analytic_jacobian() {
        let mut sys = FnSystem::new(2, |_t, x: &[f64], dx: &mut [f64]| {
            dx[0] = x[1] * x[0];
            dx[1] = x[0].sin() - 3.0 * x[1];
            Ok(())
        });
        let x = [0.7, -1.3];
        let mut fx = [0.0; 2];
        sys.rhs(0.0, &x, &mut fx).unwrap();
        let mut ev = JacobianEvaluator::new(&sys);
        let mut jac = Jacobian::zeros(2);
        let mut stats = SolverStats::default();
        ev.evaluate(&mut sys, 0.0, &x, &fx, &mut jac, &mut stats).unwrap();
        let exact = [[x[1], x[0]], [x[0].cos(), -3.0]];
        for i in 0..2 {
            for j in 0..2 {
                assert!((jac.get(i, j) - exact[i][j]).abs() < 1e-7, "({i},{j})");
            }
        }
        assert_eq!(stats.rhs_evals, 2);
        assert_eq!(stats.jacobian_evals, 1);
    }

    /// x' = f(x) on n states: each derivative reads its own state, and the first also
    /// the last while `coupled` (a mode in which a coupling joins them). The pattern it
    /// reports for every mode is dense; in the current mode, what it reads now (or, with
    /// `claim_outside`, an entry the dense pattern lacks: a system's mistake).
    struct Switched {
        n: usize,
        coupled: bool,
        generation: u64,
        every_mode: Sparsity,
        now: Sparsity,
    }

    impl Switched {
        fn new(n: usize, every_mode: Sparsity) -> Self {
            let mut s = Switched { n, coupled: true, generation: 0, every_mode, now: Sparsity::dense(1) };
            s.switch(true);
            s
        }

        fn switch(&mut self, coupled: bool) {
            self.coupled = coupled;
            self.generation += 1;
            let mut columns: Vec<Vec<usize>> = (0..self.n).map(|j| vec![j]).collect();
            if coupled {
                columns[self.n - 1].push(0);
            }
            self.now = Sparsity::from_columns(self.n, &columns);
        }
    }

    impl OdeSystem for Switched {
        fn dimension(&self) -> usize {
            self.n
        }
        fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), crate::RhsError> {
            for i in 0..self.n {
                dx[i] = -(i as f64 + 1.0) * x[i] * x[i];
            }
            if self.coupled {
                dx[0] += 3.0 * x[self.n - 1];
            }
            Ok(())
        }
        fn jacobian_sparsity(&self) -> Option<&Sparsity> {
            Some(&self.every_mode)
        }
        fn current_sparsity(&mut self) -> Option<CurrentSparsity<'_>> {
            Some(CurrentSparsity { generation: self.generation, pattern: &self.now })
        }
    }

    /// The exact Jacobian of [`Switched`] at x.
    fn switched_jacobian(sys: &Switched, x: &[f64]) -> Vec<Vec<f64>> {
        let n = sys.n;
        let mut exact = vec![vec![0.0; n]; n];
        for i in 0..n {
            exact[i][i] = -2.0 * (i as f64 + 1.0) * x[i];
        }
        if sys.coupled {
            exact[0][n - 1] = 3.0;
        }
        exact
    }

    #[test]
    fn finite_differences_follow_the_current_pattern_and_its_changes() {
        let n = 6;
        let mut sys = Switched::new(n, Sparsity::dense(n));
        let x: Vec<f64> = (0..n).map(|i| 0.5 + 0.25 * i as f64).collect();
        let mut ev = JacobianEvaluator::new(&sys);
        for coupled in [true, false, true] {
            sys.switch(coupled);
            let mut fx = vec![0.0; n];
            sys.rhs(0.0, &x, &mut fx).unwrap();
            // Filled with garbage: an entry outside the current pattern must come out zero.
            let mut jac = Jacobian::zeros(n);
            (0..n).for_each(|j| (0..n).for_each(|i| jac.set(i, j, 9.0)));
            let mut stats = SolverStats::default();
            ev.evaluate(&mut sys, 0.0, &x, &fx, &mut jac, &mut stats).unwrap();
            // Coupled, the last column shares row 0 with the first: two groups, else one
            // (the dense pattern for every mode would take n).
            let groups = if coupled { 2 } else { 1 };
            assert_eq!((ev.groups(), stats.rhs_evals), (groups, groups as u64), "coupled {coupled}");
            let exact = switched_jacobian(&sys, &x);
            for i in 0..n {
                for j in 0..n {
                    assert!(
                        (jac.get(i, j) - exact[i][j]).abs() < 1e-6,
                        "coupled {coupled}: ({i},{j}) {}",
                        jac.get(i, j)
                    );
                }
            }
        }
    }

    #[test]
    fn on_a_sparse_pattern_the_current_one_is_written_in_place() {
        // Large and sparse enough for sparse storage: tridiagonal and the (0, n - 1) entry
        // for every mode; the current pattern uses the diagonal and that entry.
        let n: usize = 60;
        let mut columns: Vec<Vec<usize>> =
            (0..n).map(|j: usize| vec![j.saturating_sub(1), j, (j + 1).min(n - 1)]).collect();
        columns[n - 1].push(0);
        let mut sys = Switched::new(n, Sparsity::from_columns(n, &columns));
        let x: Vec<f64> = (0..n).map(|i| 1.0 + 0.01 * i as f64).collect();
        let mut fx = vec![0.0; n];
        sys.rhs(0.0, &x, &mut fx).unwrap();
        let mut ev = JacobianEvaluator::new(&sys);
        assert!(ev.sparse_storage, "the pattern favours sparse LU");
        let mut jac = Jacobian::zeros(n);
        let mut stats = SolverStats::default();
        ev.evaluate(&mut sys, 0.0, &x, &fx, &mut jac, &mut stats).unwrap();
        assert!(jac.sparsity().is_some(), "stored on the pattern");
        // Three groups or more for the reported pattern; two for the current one.
        assert!(Sparsity::from_columns(n, &columns).column_groups().len() >= 3);
        assert_eq!(stats.rhs_evals, 2);
        let exact = switched_jacobian(&sys, &x);
        for i in 0..n {
            for j in 0..n {
                // Forward differences of -(i + 1) x^2: truncation error (i + 1) h, h ~ 1.5e-8 x.
                let bound = 1e-6 * exact[i][j].abs().max(1.0);
                assert!((jac.get(i, j) - exact[i][j]).abs() < bound, "({i},{j}) {} vs {}", jac.get(i, j), exact[i][j]);
            }
        }
    }

    #[test]
    fn a_current_pattern_outside_the_reported_one_is_ignored() {
        let n = 4;
        // For every mode only the diagonal: the coupled entry (0, n - 1) lies outside it.
        let diagonal = Sparsity::from_columns(n, &(0..n).map(|j| vec![j]).collect::<Vec<_>>());
        let mut sys = Switched::new(n, diagonal);
        let x = vec![1.0; n];
        let mut fx = vec![0.0; n];
        sys.rhs(0.0, &x, &mut fx).unwrap();
        let mut ev = JacobianEvaluator::new(&sys);
        let mut jac = Jacobian::zeros(n);
        let mut stats = SolverStats::default();
        ev.evaluate(&mut sys, 0.0, &x, &fx, &mut jac, &mut stats).unwrap();
        // The reported pattern's single group, as without a current pattern.
        assert_eq!((ev.groups(), stats.rhs_evals), (1, 1));
    }

    #[test]
    fn the_increment_follows_the_floor_for_tiny_states() {
        // f = x^2 at x = 1e-13: the exact derivative is 2e-13. RADAU5's increment (5e-11)
        // gives 5e-11; the capped one (1e-5 x) gives it to 1e-5 relative.
        let mut sys = FnSystem::new(1, |_t, x: &[f64], dx: &mut [f64]| {
            dx[0] = x[0] * x[0];
            Ok(())
        });
        let x = [1e-13];
        let mut fx = [0.0];
        sys.rhs(0.0, &x, &mut fx).unwrap();
        let mut ev = JacobianEvaluator::new(&sys).with_increment_floor(1e-20);
        let mut jac = Jacobian::zeros(1);
        ev.evaluate(&mut sys, 0.0, &x, &fx, &mut jac, &mut SolverStats::default()).unwrap();
        assert!((jac.get(0, 0) - 2e-13).abs() < 2e-5 * 2e-13, "{}", jac.get(0, 0));
        // The three regimes, and a zero floor keeps the default rather than h = 0.
        assert_eq!(ev.increment(4.0), f64::EPSILON.sqrt() * 4.0);
        assert_eq!(ev.increment(1e-3), (f64::EPSILON * 1e-3).sqrt());
        assert_eq!(ev.increment(0.0), 1e-25);
        let ev = JacobianEvaluator::new(&sys).with_increment_floor(0.0);
        assert_eq!(ev.increment(0.0), 1e-5 * crate::defaults::DEFAULT_FD_INCREMENT_FLOOR);
    }

    #[test]
    fn sparse_storage_reads_writes_and_multiplies_like_dense() {
        let s = Sparsity::from_columns(3, &[vec![0, 2], vec![1], vec![0, 2]]);
        let mut sparse = Jacobian::with_sparsity(&s);
        let mut dense = Jacobian::zeros(3);
        for (i, j, v) in [(0, 0, 1.0), (2, 0, -2.0), (1, 1, 3.0), (0, 2, 4.0), (2, 2, 5.0)] {
            sparse.set(i, j, v);
            dense.set(i, j, v);
        }
        assert_eq!(sparse.values(), &[1.0, -2.0, 3.0, 4.0, 5.0]);
        sparse.set(1, 0, 0.0); // a zero outside the pattern is no change
        assert!(sparse.sparsity().is_some());
        let v = [1.0, -1.0, 0.5];
        let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
        sparse.mul_vec(&v, &mut a);
        dense.mul_vec(&v, &mut b);
        assert_eq!(a, b);
        for i in 0..3 {
            for j in 0..3 {
                assert_eq!(sparse.get(i, j), dense.get(i, j));
            }
        }
        // A nonzero outside the pattern keeps the entry, densely.
        sparse.set(1, 0, 7.0);
        assert!(sparse.sparsity().is_none());
        dense.set(1, 0, 7.0);
        assert_eq!(sparse, dense);
    }
}
