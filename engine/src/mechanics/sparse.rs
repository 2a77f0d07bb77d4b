//! Sparse linear algebra of the rotational network, so that its cost grows with the number
//! of shafts and couplings, not with its square:
//!
//! - [`SparseLu`]: the LU factors `P A Q = L U` of a KKT matrix `[J F'; G 0]`, computed
//!   once per mode by faer's left-looking LU with partial pivoting (Gilbert & Peierls,
//!   "Sparse partial pivoting in time proportional to arithmetic operations", 1988) on a
//!   COLAMD column order (Davis, Gilbert, Larimore & Ng, ACM TOMS 30, 2004), and applied
//!   at every evaluation by two triangular sweeps over the factors in flat arrays. The
//!   factors of partial pivoting lie within the pattern of the Cholesky factor of `A'A`
//!   in the same column order, whatever rows it picks (George & Ng, SIAM J. Sci. Stat.
//!   Comput. 8, 1987), and COLAMD orders the columns to keep that small. For a
//!   tree-shaped driveline (shafts joined by couplings without loops) the graph of `A'A`
//!   is the square of a tree: chordal, so it has an elimination order without fill, and
//!   of size linear in the driveline's when shafts carry a bounded number of couplings.
//!   The chain test below checks that the factors stay within twice the matrix's entries
//!   from 10 to 10 000 shafts.
//! - [`RowEchelon`]: Gaussian elimination of coupling rows one at a time into a basis in
//!   echelon form, sparse (each basis row's pivot is its first column, a new row's
//!   columns are eliminated in increasing order): which rows are independent of those
//!   before them, and which unit vectors (shafts held still) the rows span.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::perm::PermRef;
use faer::sparse::linalg::{colamd, lu::simplicial, LuError};
use faer::sparse::{FaerError, SparseColMatRef, SymbolicSparseColMatRef};

/// Why a matrix has no LU factors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum LuFailure {
    /// A zero (or non-finite) pivot: the matrix is singular.
    Singular,
    /// The factors need more memory than there is.
    OutOfMemory,
}

impl From<FaerError> for LuFailure {
    fn from(_: FaerError) -> Self {
        // faer's other error, an index beyond isize::MAX, is out of memory as well.
        LuFailure::OutOfMemory
    }
}

/// A square sparse matrix given entry by entry; entries at one place add up.
#[derive(Debug, Clone, Default)]
pub(crate) struct Triplets {
    dimension: usize,
    /// (row, column, value).
    entries: Vec<(usize, usize, f64)>,
}

impl Triplets {
    /// An empty `dimension` x `dimension` matrix.
    pub(crate) fn new(dimension: usize) -> Self {
        Triplets { dimension, entries: Vec::new() }
    }

    /// Adds `value` at (`row`, `column`).
    pub(crate) fn add(&mut self, row: usize, column: usize, value: f64) {
        self.entries.push((row, column, value));
    }

    /// Compressed columns `(col_ptr, row_idx, values)`, rows sorted and unique within
    /// each column: two counting sorts (by row, then stably by column), linear in the
    /// number of entries.
    fn compressed(&self) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
        let n = self.dimension;
        let by_row = counting_sort(&self.entries, n, |e| e.0);
        let sorted = counting_sort(&by_row, n, |e| e.1);
        let mut col_ptr = vec![0; n + 1];
        let mut row_idx = Vec::with_capacity(sorted.len());
        let mut values = Vec::with_capacity(sorted.len());
        let mut last = None;
        for &(row, column, value) in &sorted {
            if last == Some((row, column)) {
                *values.last_mut().expect("the entry before") += value;
                continue;
            }
            last = Some((row, column));
            row_idx.push(row);
            values.push(value);
            col_ptr[column + 1] += 1;
        }
        for j in 0..n {
            col_ptr[j + 1] += col_ptr[j];
        }
        (col_ptr, row_idx, values)
    }
}

/// `items` stably sorted by `key` (< `keys`).
fn counting_sort<T: Copy>(items: &[T], keys: usize, key: impl Fn(&T) -> usize) -> Vec<T> {
    let mut start = vec![0usize; keys + 1];
    for item in items {
        start[key(item) + 1] += 1;
    }
    for k in 0..keys {
        start[k + 1] += start[k];
    }
    let mut sorted = items.to_vec();
    for item in items {
        let k = key(item);
        sorted[start[k]] = *item;
        start[k] += 1;
    }
    sorted
}

/// The LU factors of a square sparse matrix `A`: `P A Q = L U` with `L` unit lower
/// triangular, `U` upper triangular, `P` the row pivoting and `Q` the fill-reducing column
/// order. Indices inside the factors are elimination steps.
#[derive(Debug, Clone, Default)]
pub(crate) struct SparseLu {
    /// Original row pivoted at each step.
    row_of_step: Vec<usize>,
    /// Original column eliminated at each step.
    column_of_step: Vec<usize>,
    /// `L` below its unit diagonal, by column.
    l_start: Vec<usize>,
    l_row: Vec<usize>,
    l_value: Vec<f64>,
    /// `U` above its diagonal, by column.
    u_start: Vec<usize>,
    u_row: Vec<usize>,
    u_value: Vec<f64>,
    u_diagonal: Vec<f64>,
}

impl SparseLu {
    /// Factor `a`.
    pub(crate) fn factor(a: &Triplets) -> Result<Self, LuFailure> {
        let n = a.dimension;
        if n == 0 {
            return Ok(SparseLu { l_start: vec![0], u_start: vec![0], ..SparseLu::default() });
        }
        let (col_ptr, row_idx, values) = a.compressed();
        let structure = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let (mut column_of_step, mut step_of_column) = (vec![0usize; n], vec![0usize; n]);
        let mut ordering = MemBuffer::try_new(colamd::order_scratch::<usize>(n, n, row_idx.len()))
            .map_err(|_| LuFailure::OutOfMemory)?;
        colamd::order(
            &mut column_of_step,
            &mut step_of_column,
            structure,
            colamd::Control::default(),
            MemStack::new(&mut ordering),
        )?;
        drop(ordering);
        let (mut row_of_step, mut step_of_row) = (vec![0usize; n], vec![0usize; n]);
        let mut lu = simplicial::SimplicialLu::<usize, f64>::new();
        let scratch = simplicial::factorize_simplicial_numeric_lu_scratch::<usize, f64>(n, n);
        let mut factoring = MemBuffer::try_new(scratch).map_err(|_| LuFailure::OutOfMemory)?;
        let factored = simplicial::factorize_simplicial_numeric_lu(
            &mut row_of_step,
            &mut step_of_row,
            &mut lu,
            SparseColMatRef::new(structure, &values),
            PermRef::new_checked(&column_of_step, &step_of_column, n),
            MemStack::new(&mut factoring),
        );
        match factored {
            Ok(()) => {}
            // A column with no entry left to pivot on: structurally singular.
            Err(LuError::SymbolicSingular { .. }) => return Err(LuFailure::Singular),
            Err(LuError::Generic(e)) => return Err(e.into()),
        }
        let mut factors = SparseLu { row_of_step, column_of_step, ..SparseLu::default() };
        // faer keeps each factor's diagonal among its column's entries; taking it out by
        // its index relies on no particular order.
        let l = lu.l_factor_unsorted();
        factors.l_start.push(0);
        for j in 0..n {
            for (&i, &v) in l.row_idx_of_col_raw(j).iter().zip(l.val_of_col(j)) {
                if i != j {
                    factors.l_row.push(i);
                    factors.l_value.push(v);
                }
            }
            factors.l_start.push(factors.l_row.len());
        }
        let u = lu.u_factor_unsorted();
        factors.u_start.push(0);
        factors.u_diagonal = vec![0.0; n];
        for j in 0..n {
            for (&i, &v) in u.row_idx_of_col_raw(j).iter().zip(u.val_of_col(j)) {
                if i == j {
                    factors.u_diagonal[j] = v;
                } else {
                    factors.u_row.push(i);
                    factors.u_value.push(v);
                }
            }
            factors.u_start.push(factors.u_row.len());
        }
        // faer stops only at a structurally singular column; a numerically zero pivot
        // leaves a zero on U's diagonal and infinities in L.
        let regular = factors.u_diagonal.iter().all(|d| *d != 0.0 && d.is_finite())
            && factors.l_value.iter().chain(&factors.u_value).all(|v| v.is_finite());
        if regular {
            Ok(factors)
        } else {
            Err(LuFailure::Singular)
        }
    }

    /// Order of the matrix.
    pub(crate) fn dimension(&self) -> usize {
        self.u_diagonal.len()
    }

    /// Entries of `L` and `U` besides `L`'s unit diagonal.
    #[cfg(test)]
    pub(crate) fn factor_entries(&self) -> usize {
        self.l_row.len() + self.u_row.len() + self.dimension()
    }

    /// Solves `A x = b` with `b[i] = rhs(i)`, in `work` (at least [`SparseLu::dimension`]
    /// long; what it held is overwritten), and hands each `(i, x[i])` to `solution`.
    /// `P A Q = L U`: `L y = P b` forward by columns, `U z = y` backward by columns,
    /// `x = Q z`.
    pub(crate) fn solve(&self, rhs: impl Fn(usize) -> f64, work: &mut [f64], mut solution: impl FnMut(usize, f64)) {
        let n = self.dimension();
        let w = &mut work[..n];
        for (wj, &row) in w.iter_mut().zip(&self.row_of_step) {
            *wj = rhs(row);
        }
        for j in 0..n {
            let yj = w[j];
            let range = self.l_start[j]..self.l_start[j + 1];
            for (&i, &l) in self.l_row[range.clone()].iter().zip(&self.l_value[range]) {
                w[i] -= l * yj;
            }
        }
        for j in (0..n).rev() {
            let zj = w[j] / self.u_diagonal[j];
            w[j] = zj;
            let range = self.u_start[j]..self.u_start[j + 1];
            for (&i, &u) in self.u_row[range.clone()].iter().zip(&self.u_value[range]) {
                w[i] -= u * zj;
            }
        }
        for (&column, &x) in self.column_of_step.iter().zip(w.iter()) {
            solution(column, x);
        }
    }
}

/// Coupling rows (sparse, over shafts) in a basis in echelon form, added one at a time:
/// each basis row's pivot is its first column, its other entries lie after it. A new row
/// is reduced by eliminating its columns in increasing order (a subtraction only adds
/// entries after the column it clears), so the work is that of the entries it meets.
#[derive(Debug, Clone)]
pub(crate) struct RowEchelon {
    /// Relative size below which an entry left by the elimination is round-off.
    tolerance: f64,
    /// The basis row whose pivot each column is.
    basis_of_column: Vec<Option<usize>>,
    /// Basis rows: pivot column and value, and the rest in `entries[start..end]`.
    pivots: Vec<(usize, f64)>,
    starts: Vec<usize>,
    entries: Vec<(usize, f64)>,
    /// The row being reduced, dense over columns but cleared where touched only.
    work: Vec<f64>,
    touched: Vec<bool>,
    touched_columns: Vec<usize>,
    queue: BinaryHeap<Reverse<usize>>,
    /// Columns the reduction left nonzero without a basis row, increasing.
    residual: Vec<usize>,
}

impl RowEchelon {
    /// An empty basis over `columns` columns; an entry a reduction leaves below
    /// `tolerance` times the larger of 1 and the row's largest coefficient is round-off.
    pub(crate) fn new(columns: usize, tolerance: f64) -> Self {
        RowEchelon {
            tolerance,
            basis_of_column: vec![None; columns],
            pivots: Vec::new(),
            starts: vec![0],
            entries: Vec::new(),
            work: vec![0.0; columns],
            touched: vec![false; columns],
            touched_columns: Vec::new(),
            queue: BinaryHeap::new(),
            residual: Vec::new(),
        }
    }

    /// Empties the basis (in the time of its size, not of the number of columns).
    pub(crate) fn clear(&mut self) {
        for &(column, _) in &self.pivots {
            self.basis_of_column[column] = None;
        }
        self.pivots.clear();
        self.starts.truncate(1);
        self.entries.clear();
    }

    /// Number of rows in the basis.
    pub(crate) fn rank(&self) -> usize {
        self.pivots.len()
    }

    /// Adds the row `terms` (`(column, coefficient)`; a column may repeat, its
    /// coefficients add up) if it is independent of the basis; whether it was.
    pub(crate) fn add(&mut self, terms: &[(usize, f64)]) -> bool {
        let threshold = self.reduce(terms);
        let Some(first) = self.residual.iter().position(|&c| self.work[c].abs() > threshold) else {
            self.reset();
            return false;
        };
        // What precedes the pivot is round-off, and so left out.
        let pivot = self.residual[first];
        self.pivots.push((pivot, self.work[pivot]));
        for &c in &self.residual[first + 1..] {
            if self.work[c] != 0.0 {
                self.entries.push((c, self.work[c]));
            }
        }
        self.starts.push(self.entries.len());
        self.basis_of_column[pivot] = Some(self.pivots.len() - 1);
        self.reset();
        true
    }

    /// Whether the row `terms` is a combination of the basis rows (to the tolerance).
    pub(crate) fn spans(&mut self, terms: &[(usize, f64)]) -> bool {
        let threshold = self.reduce(terms);
        let spanned = self.residual.iter().all(|&c| self.work[c].abs() <= threshold);
        self.reset();
        spanned
    }

    /// Each column's value in one vector of the basis rows' null space, with the free
    /// columns (those no basis row pivots on) set to generic values `free(column)`, and
    /// an upper bound of the magnitudes that went into it: back substitution in
    /// decreasing column order. A column every null vector has at zero comes out as
    /// round-off of its bound.
    pub(crate) fn null_vector(&self, free: impl Fn(usize) -> f64) -> Vec<(f64, f64)> {
        let mut x = vec![(0.0, 0.0); self.basis_of_column.len()];
        for c in (0..x.len()).rev() {
            x[c] = match self.basis_of_column[c] {
                None => {
                    let v = free(c);
                    (v, v.abs())
                }
                Some(b) => {
                    let (_, pivot) = self.pivots[b];
                    let (mut sum, mut bound) = (0.0, 0.0);
                    for &(column, coefficient) in &self.entries[self.starts[b]..self.starts[b + 1]] {
                        sum += coefficient * x[column].0;
                        bound += (coefficient * x[column].1).abs();
                    }
                    (-sum / pivot, bound / pivot.abs())
                }
            };
        }
        x
    }

    /// Loads `terms` and eliminates the basis rows from them, leaving the residual in
    /// `work` at the columns `residual`; the threshold below which its entries are
    /// round-off.
    fn reduce(&mut self, terms: &[(usize, f64)]) -> f64 {
        for &(c, v) in terms {
            self.touch(c);
            self.work[c] += v;
        }
        let scale = terms.iter().fold(0.0f64, |a, &(c, _)| a.max(self.work[c].abs()));
        self.residual.clear();
        while let Some(Reverse(c)) = self.queue.pop() {
            let v = self.work[c];
            if v == 0.0 {
                continue;
            }
            let Some(b) = self.basis_of_column[c] else {
                self.residual.push(c);
                continue;
            };
            let factor = v / self.pivots[b].1;
            self.work[c] = 0.0;
            for k in self.starts[b]..self.starts[b + 1] {
                let (column, coefficient) = self.entries[k];
                self.touch(column);
                self.work[column] -= factor * coefficient;
            }
        }
        self.tolerance * scale.max(1.0)
    }

    /// Marks column `c` as part of the row being reduced, queued for elimination.
    fn touch(&mut self, c: usize) {
        if !self.touched[c] {
            self.touched[c] = true;
            self.touched_columns.push(c);
            self.queue.push(Reverse(c));
        }
    }

    /// Clears what the last reduction touched.
    fn reset(&mut self) {
        for &c in &self.touched_columns {
            self.work[c] = 0.0;
            self.touched[c] = false;
        }
        self.touched_columns.clear();
        self.queue.clear();
    }
}

/// Test matrices: into `a`, the inertias `inertia(i)` of `n` shafts on the diagonal and
/// `n - 1` gears `w_k - r w_{k+1} = 0` (r alternating 2 and 1/2) as rows `n + k` of
/// `[J F'; G 0]`, their force columns with efficiency `eta` on the second term.
#[cfg(test)]
pub(super) fn add_gear_chain(a: &mut Triplets, n: usize, eta: f64, inertia: impl Fn(usize) -> f64) {
    for i in 0..n {
        a.add(i, i, inertia(i));
    }
    for k in 0..n - 1 {
        let r = if k.is_multiple_of(2) { 2.0 } else { 0.5 };
        let row = n + k;
        a.add(row, k, 1.0);
        a.add(row, k + 1, -r);
        a.add(k, row, 1.0);
        a.add(k + 1, row, -r * eta);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `[J F'; G 0]` of a chain of `n` shafts (inertias `1 + i % 3`) joined by `n - 1`
    /// gears, the force rows with efficiency `eta`, and a massless middle shaft.
    fn gear_chain(n: usize, eta: f64) -> Triplets {
        let mut a = Triplets::new(2 * n - 1);
        add_gear_chain(&mut a, n, eta, |i| if i == n / 2 { 0.0 } else { 1.0 + (i % 3) as f64 });
        a
    }

    fn dense(a: &Triplets) -> nalgebra::DMatrix<f64> {
        let mut d = nalgebra::DMatrix::zeros(a.dimension, a.dimension);
        for &(i, j, v) in &a.entries {
            d[(i, j)] += v;
        }
        d
    }

    /// The solve satisfies `A x = b` to round-off, for a KKT matrix with zeros on its
    /// diagonal (the coupling rows, a massless shaft) and without symmetry (efficiency).
    #[test]
    fn the_factors_solve_a_kkt_system() {
        let a = gear_chain(9, 0.9);
        let lu = SparseLu::factor(&a).unwrap();
        let b: Vec<f64> = (0..a.dimension).map(|i| (i as f64 * 0.7).sin()).collect();
        let mut x = vec![f64::NAN; a.dimension];
        let mut work = vec![f64::NAN; a.dimension];
        lu.solve(|i| b[i], &mut work, |i, v| x[i] = v);
        let residual = dense(&a) * nalgebra::DVector::from_vec(x) - nalgebra::DVector::from_vec(b);
        assert!(residual.amax() < 1e-13, "{residual}");
    }

    /// Entries given twice add up; a matrix whose column is empty, or whose pivot
    /// cancels to zero, is singular.
    #[test]
    fn duplicates_add_up_and_singular_matrices_are_refused() {
        let mut a = Triplets::new(2);
        a.add(1, 1, 1.5);
        a.add(0, 0, 1.0);
        a.add(1, 1, 0.5);
        let lu = SparseLu::factor(&a).unwrap();
        let mut x = [0.0; 2];
        lu.solve(|i| [3.0, 4.0][i], &mut [0.0; 2], |i, v| x[i] = v);
        assert_eq!(x, [3.0, 2.0]);
        let mut empty_column = Triplets::new(2);
        empty_column.add(0, 0, 1.0);
        empty_column.add(1, 0, 1.0);
        assert_eq!(SparseLu::factor(&empty_column).err(), Some(LuFailure::Singular));
        let mut cancelling = Triplets::new(2);
        for (i, j, v) in [(0, 0, 1.0), (0, 1, 2.0), (1, 0, 2.0), (1, 1, 4.0)] {
            cancelling.add(i, j, v);
        }
        assert_eq!(SparseLu::factor(&cancelling).err(), Some(LuFailure::Singular));
    }

    /// A chain's factors stay within a fixed multiple of the matrix's own entries, from
    /// 10 to 10 000 shafts: linear fill.
    #[test]
    fn a_chain_factors_with_linear_fill() {
        for n in [10, 100, 1000, 10_000] {
            let a = gear_chain(n, 1.0);
            let entries = a.entries.len();
            let lu = SparseLu::factor(&a).unwrap();
            assert!(
                lu.factor_entries() <= 2 * entries,
                "n = {n}: {} factor entries, {entries} in A",
                lu.factor_entries()
            );
        }
    }

    #[test]
    fn echelon_rows_are_independent_until_they_close_a_consistent_loop() {
        let mut e = RowEchelon::new(4, 1e-10);
        assert!(e.add(&[(1, 1.0), (2, -2.0)]));
        assert!(e.add(&[(0, 1.0), (1, -3.0)]));
        // 0 = 3 * 1 = 6 * 2: consistent, so dependent (to round-off).
        assert!(!e.add(&[(0, 1.0), (2, -6.0 * (1.0 + 1e-14))]));
        assert_eq!(e.rank(), 2);
        assert!(!e.spans(&[(2, 1.0)]), "shaft 2 is free");
        // Ratio 5 instead of 6 around the loop: only standstill is left.
        assert!(e.add(&[(0, 1.0), (2, -5.0)]));
        for shaft in 0..3 {
            assert!(e.spans(&[(shaft, 1.0)]), "shaft {shaft} held still");
        }
        assert!(!e.spans(&[(3, 1.0)]));
        e.clear();
        assert_eq!(e.rank(), 0);
        assert!(e.add(&[(0, 1.0), (0, -1.0), (3, 2.0)]), "repeated columns add up");
        assert!(e.spans(&[(3, 1.0)]));
    }

    /// The null vector keeps every row, and is zero (to round-off of its bound) exactly
    /// where the rows hold a column still.
    #[test]
    fn the_null_vector_is_zero_where_the_rows_hold_still() {
        let mut e = RowEchelon::new(5, 1e-10);
        // 0 = 2 * 1, 1 = 0.5 * 2 (free); 3 = 4 and 3 = 2 * 4: both still.
        let rows: [&[(usize, f64)]; 4] =
            [&[(0, 1.0), (1, -2.0)], &[(1, 1.0), (2, -0.5)], &[(3, 1.0), (4, -1.0)], &[(3, 1.0), (4, -2.0)]];
        for row in rows {
            assert!(e.add(row));
        }
        let x = e.null_vector(|c| 1.0 + c as f64 * 0.618);
        for row in rows {
            let sum: f64 = row.iter().map(|&(c, v)| v * x[c].0).sum();
            assert!(sum.abs() < 1e-14, "{row:?}: {sum}");
        }
        let still: Vec<bool> = x.iter().map(|&(v, bound)| v.abs() <= 1e-8 * bound).collect();
        assert_eq!(still, [false, false, false, true, true]);
    }
}
