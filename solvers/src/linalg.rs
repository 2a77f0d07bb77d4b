//! Linear algebra of the implicit methods: LU factorisation of the iteration matrix
//! `shift * M - J` (real shift for BDF, ode14x and Radau's real eigenvalue, complex shift
//! for Radau's complex pair) and solves with it.
//!
//! One interface, three factorisations, chosen by the size and storage of the Jacobian
//! (ARCHITECTURE.md, "Linear algebra by size"; timings from solvers/tests/linalg.rs,
//! `crossover_timings`, in defaults.rs):
//! - small dense matrices, up to [`FAER_DENSE_LU_MIN_DIMENSION_REAL`] for f64 and
//!   [`FAER_DENSE_LU_MIN_DIMENSION_COMPLEX`] for [`C64`]: `SmallDenseLu`, nalgebra's LU
//!   algorithm operation for operation (so its factors and solutions are nalgebra's, bit
//!   for bit) on storage kept between factorisations, skipping the entries that are
//!   exactly zero. A driveline's Jacobian can be mostly exact zeros where its declared
//!   pattern is dense: amt4_us06's 35 x 35 Jacobians have 75-100 nonzeros of the 546 in
//!   their pattern and 100-200 off the diagonal of their LU factors, which factor 3-4x
//!   and solve 2-4x faster than in nalgebra's LU (solvers/benches/linalg.rs);
//! - larger dense ones: faer's LU with partial pivoting (blocked, SIMD);
//! - a Jacobian stored on a pattern that [`Sparsity::favours_sparse_lu`] (more than
//!   [`crate::defaults::SPARSE_LU_MIN_DIMENSION`] states, little predicted fill): faer's
//!   sparse LU with partial pivoting, whose symbolic analysis (COLAMD column ordering,
//!   elimination tree, supernodes) is computed once per sparsity pattern and reused by
//!   every numeric refactorisation.
//!
//! Work memory is allocated at the first factorisation (and, for sparse LU, again only
//! when the pattern changes), never per factorisation or solve.

use std::sync::{Arc, Mutex};

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::lu::partial_pivoting::{factor as dense_factor, solve as dense_solve};
use faer::perm::PermRef;
use faer::sparse::linalg::lu::{self as sparse_lu, LuRef, NumericLu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, MatRef, Par};
use nalgebra::ComplexField;

use crate::defaults::{FAER_DENSE_LU_MIN_DIMENSION_COMPLEX, FAER_DENSE_LU_MIN_DIMENSION_REAL};
use crate::jacobian::{Jacobian, Sparsity};

pub use nalgebra::Complex;
/// Complex scalar of the Radau IIA complex iteration matrix (the same type as faer's c64).
pub type C64 = Complex<f64>;

/// The iteration matrix was singular (to working precision) and could not be factored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("singular iteration matrix")]
pub struct Singular;

/// Scalars an iteration matrix may have: f64 and [`C64`].
pub trait Scalar: ComplexField<RealField = f64> + faer::traits::ComplexField + Copy {
    /// Dense matrices larger than this use faer's LU, smaller ones nalgebra's.
    const FAER_DENSE_MIN_DIMENSION: usize;
}

impl Scalar for f64 {
    const FAER_DENSE_MIN_DIMENSION: usize = FAER_DENSE_LU_MIN_DIMENSION_REAL;
}

impl Scalar for C64 {
    const FAER_DENSE_MIN_DIMENSION: usize = FAER_DENSE_LU_MIN_DIMENSION_COMPLEX;
}

/// Which factorisation an [`IterationMatrix`] uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LuBackend {
    /// Dense LU with partial pivoting in nalgebra's arithmetic, skipping zeros.
    SmallDense,
    /// faer's dense LU with partial pivoting.
    FaerDense,
    /// faer's sparse LU with partial pivoting and a reused symbolic analysis.
    FaerSparse,
}

/// An LU factorisation of `shift * M - J`, where M = diag(1 for differential, 0 for
/// algebraic components).
pub struct IterationMatrix<T: Scalar> {
    n: usize,
    /// Fixed choice (tests, benchmarks); `None` chooses by size and storage.
    forced: Option<LuBackend>,
    /// The factorisation that is current, if any.
    current: Option<LuBackend>,
    small: Option<SmallDenseLu<T>>,
    dense: Option<DenseLu<T>>,
    sparse: Option<SparseLu<T>>,
    /// The last sparse pattern found too dense for sparse LU (not analysed again).
    dense_pattern: Option<Arc<Sparsity>>,
}

impl<T: Scalar> IterationMatrix<T> {
    pub fn new(n: usize) -> Self {
        IterationMatrix { n, forced: None, current: None, small: None, dense: None, sparse: None, dense_pattern: None }
    }

    /// An iteration matrix that always uses `backend` (a dense Jacobian counts as fully
    /// populated for the sparse one).
    pub fn with_backend(n: usize, backend: LuBackend) -> Self {
        IterationMatrix { forced: Some(backend), ..IterationMatrix::new(n) }
    }

    /// The factorisation of the current factors, `None` if nothing is factored.
    pub fn backend(&self) -> Option<LuBackend> {
        self.current
    }

    fn choose(&mut self, jac: &Jacobian) -> LuBackend {
        if let Some(b) = self.forced {
            return b;
        }
        let dense = if self.n <= T::FAER_DENSE_MIN_DIMENSION { LuBackend::SmallDense } else { LuBackend::FaerDense };
        let Some(p) = jac.shared_sparsity() else {
            return dense;
        };
        if self.sparse.as_ref().is_some_and(|s| Arc::ptr_eq(&s.pattern, p)) {
            return LuBackend::FaerSparse;
        }
        if self.dense_pattern.as_ref().is_some_and(|d| Arc::ptr_eq(d, p)) {
            return dense;
        }
        if p.favours_sparse_lu() {
            LuBackend::FaerSparse
        } else {
            self.dense_pattern = Some(p.clone());
            dense
        }
    }

    /// Factor `shift * M - J`. `algebraic[i] == true` makes M_ii = 0.
    pub fn factor(&mut self, jac: &Jacobian, algebraic: Option<&[bool]>, shift: T) -> Result<(), Singular> {
        debug_assert_eq!(jac.dimension(), self.n);
        self.current = None;
        let backend = self.choose(jac);
        let shift_at = |i: usize| if algebraic.is_some_and(|m| m[i]) { T::from_real(0.0) } else { shift };
        match backend {
            LuBackend::SmallDense => {
                let n = self.n;
                self.small.get_or_insert_with(|| SmallDenseLu::new(n)).factor(jac, shift_at)?;
            }
            LuBackend::FaerDense => {
                let n = self.n;
                let dense = self.dense.get_or_insert_with(|| DenseLu::new(n));
                dense.factor(jac, shift_at)?;
            }
            LuBackend::FaerSparse => {
                let pattern = match jac.shared_sparsity() {
                    Some(p) => p.clone(),
                    None => match &self.sparse {
                        Some(s) if s.pattern.nnz() == self.n * self.n => s.pattern.clone(),
                        _ => Arc::new(Sparsity::dense(self.n)),
                    },
                };
                let reuse = self.sparse.as_mut().is_some_and(|s| s.adopt(&pattern));
                if !reuse {
                    self.sparse = None;
                    self.sparse = Some(SparseLu::new(pattern)?);
                }
                if let Some(s) = self.sparse.as_mut() {
                    s.factor(jac, shift_at)?;
                }
            }
        }
        self.current = Some(backend);
        Ok(())
    }

    /// Solve (shift M - J) y = b in place. Fails if nothing is factored.
    pub fn solve_in_place(&self, b: &mut [T]) -> Result<(), Singular> {
        match self.current.ok_or(Singular)? {
            LuBackend::SmallDense => {
                self.small.as_ref().ok_or(Singular)?.solve(b);
                Ok(())
            }
            LuBackend::FaerDense => self.dense.as_ref().ok_or(Singular)?.solve(b),
            LuBackend::FaerSparse => self.sparse.as_ref().ok_or(Singular)?.solve(b),
        }
    }
}

/// The pattern of `shift M - J` for a Jacobian pattern: column pointers, rows (the
/// Jacobian's plus the diagonal, sorted), the position of each Jacobian entry and of each
/// diagonal entry in it.
fn with_diagonal(pattern: &Sparsity) -> (Vec<usize>, Vec<usize>, Vec<usize>, Vec<usize>) {
    let n = pattern.dimension();
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx = Vec::with_capacity(pattern.nnz() + n);
    let mut from_jacobian = Vec::with_capacity(pattern.nnz());
    let mut diagonal = vec![0; n];
    col_ptr.push(0);
    for j in 0..n {
        let mut diagonal_done = false;
        for &i in pattern.column(j) {
            if i > j && !diagonal_done {
                diagonal[j] = row_idx.len();
                row_idx.push(j);
                diagonal_done = true;
            }
            if i == j {
                diagonal[j] = row_idx.len();
                diagonal_done = true;
            }
            from_jacobian.push(row_idx.len());
            row_idx.push(i);
        }
        if !diagonal_done {
            diagonal[j] = row_idx.len();
            row_idx.push(j);
        }
        col_ptr.push(row_idx.len());
    }
    (col_ptr, row_idx, from_jacobian, diagonal)
}

/// Predicted size of the LU factors of `shift M - J` relative to dense ones (n^2
/// entries): the symbolic sparse QR of the pattern (COLAMD order), whose factors bound
/// those of LU with any row pivoting (George & Ng 1987). Fill, not density, decides
/// whether sparse LU pays: a random pattern with 1% density fills in almost completely,
/// a band of 20% does not.
pub fn predicted_lu_fill(pattern: &Sparsity) -> f64 {
    let n = pattern.dimension();
    if n == 0 {
        return 0.0;
    }
    let (col_ptr, row_idx, _, _) = with_diagonal(pattern);
    let structure = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
    match faer::sparse::linalg::qr::factorize_symbolic_qr(structure, Default::default()) {
        Ok(qr) => qr.len_val() as f64 / (n as f64 * n as f64),
        Err(_) => 1.0,
    }
}

/// Calls `f(row, col, value)` for every stored entry of `jac`.
fn for_each_entry(jac: &Jacobian, mut f: impl FnMut(usize, usize, f64)) {
    let n = jac.dimension();
    let values = jac.values();
    match jac.sparsity() {
        None => {
            for j in 0..n {
                for i in 0..n {
                    f(i, j, values[j * n + i]);
                }
            }
        }
        Some(p) => {
            for j in 0..n {
                let start = p.col_starts()[j];
                for (k, &i) in p.column(j).iter().enumerate() {
                    f(i, j, values[start + k]);
                }
            }
        }
    }
}

/// `shift_at(i)` on the diagonal minus `jac`, into the column-major `n x n` buffer `a`.
fn fill_iteration_matrix<T: Scalar>(a: &mut [T], n: usize, jac: &Jacobian, shift_at: impl Fn(usize) -> T) {
    a.iter_mut().for_each(|v| *v = T::from_real(0.0));
    for_each_entry(jac, |i, j, v| a[j * n + i] = T::from_real(-v));
    for i in 0..n {
        a[i * n + i] += shift_at(i);
    }
}

/// Exactly zero (either sign; both parts for a complex number).
fn is_zero<T: Scalar>(v: T) -> bool {
    v == T::from_real(0.0)
}

fn is_regular_pivot<T: Scalar>(pivot: T) -> bool {
    let m = ComplexField::modulus(pivot);
    m > 0.0 && m.is_finite()
}

/// The rows `lo..hi` of `column` that hold its nonzeros among `rows` (empty if none).
fn nonzero_span<T: Scalar>(column: &[T], rows: std::ops::Range<usize>) -> (usize, usize) {
    let entries = &column[rows.clone()];
    match entries.iter().position(|&v| !is_zero(v)) {
        None => (rows.start, rows.start),
        Some(first) => {
            let last = entries.iter().rposition(|&v| !is_zero(v)).unwrap_or(first);
            (rows.start + first, rows.start + last + 1)
        }
    }
}

/// `y = a * x + y`, as nalgebra's `axpy` computes it.
fn axpy<T: Scalar>(a: T, x: &[T], y: &mut [T]) {
    for (y, &x) in y.iter_mut().zip(x) {
        *y = a * x + *y;
    }
}

/// Dense LU with partial pivoting, P A = L U, in buffers kept between factorisations:
/// the algorithm of nalgebra's `LU` (Golub & Van Loan, algorithm 3.4.1: the pivot is the
/// first entry of largest 1-norm in its column, multipliers are scaled by the reciprocal
/// of the pivot, then a rank-one update of the trailing columns) with the same operations
/// in the same order, so that factors and solutions are nalgebra's bit for bit (up to the
/// sign of zeros). It skips products with an exact zero, which change no sum: a rank-one
/// update only touches the columns whose pivot-row entry is nonzero, on the rows from the
/// first to the last nonzero multiplier; a solve only the rows from the first to the last
/// nonzero of each column of a factor (its envelope, Duff, Erisman & Reid, chapter 10).
/// A dense matrix costs about what it does in nalgebra; a driveline's, whose zeros mostly stay
/// zeros through elimination, much less.
struct SmallDenseLu<T: Scalar> {
    n: usize,
    /// The factors L (unit lower, below the diagonal) and U, column-major.
    lu: Vec<T>,
    /// The row interchanges (i, pivot row) of the elimination, in order.
    swaps: Vec<(usize, usize)>,
    /// Rows `lo..hi` of the nonzeros of each column of L below the diagonal, and of U
    /// above it.
    lower: Vec<(usize, usize)>,
    upper: Vec<(usize, usize)>,
}

impl<T: Scalar> SmallDenseLu<T> {
    fn new(n: usize) -> Self {
        SmallDenseLu {
            n,
            lu: vec![T::from_real(0.0); n * n],
            swaps: Vec::with_capacity(n),
            lower: vec![(0, 0); n],
            upper: vec![(0, 0); n],
        }
    }

    /// Factors `shift_at(i)` on the diagonal minus `jac`.
    fn factor(&mut self, jac: &Jacobian, shift_at: impl Fn(usize) -> T) -> Result<(), Singular> {
        fill_iteration_matrix(&mut self.lu, self.n, jac, shift_at);
        self.factor_in_place()
    }

    /// Factors the matrix in `lu` in place. Singular when a column has no nonzero pivot
    /// (nalgebra's `LU::is_invertible` is false then).
    fn factor_in_place(&mut self) -> Result<(), Singular> {
        let n = self.n;
        let lu = &mut self.lu;
        self.swaps.clear();
        for i in 0..n {
            let column = &lu[i * n..(i + 1) * n];
            // nalgebra's icamax: the first of the largest 1-norms (|re| + |im|).
            let mut pivot = i;
            let mut largest = ComplexField::norm1(column[i]);
            for (r, &v) in column.iter().enumerate().skip(i + 1) {
                let size = ComplexField::norm1(v);
                if size > largest {
                    largest = size;
                    pivot = r;
                }
            }
            let diagonal = column[pivot];
            if is_zero(diagonal) {
                return Err(Singular);
            }
            if pivot != i {
                self.swaps.push((i, pivot));
                for j in 0..n {
                    lu.swap(j * n + i, j * n + pivot);
                }
            }
            let (left, right) = lu.split_at_mut((i + 1) * n);
            let multipliers = &mut left[i * n..];
            let inverse = T::from_real(1.0) / diagonal;
            multipliers[i + 1..].iter_mut().for_each(|m| *m *= inverse);
            let (lo, hi) = nonzero_span(multipliers, i + 1..n);
            for column in right.chunks_exact_mut(n) {
                let a = -column[i];
                if !is_zero(a) {
                    axpy(a, &multipliers[lo..hi], &mut column[lo..hi]);
                }
            }
        }
        for j in 0..n {
            let column = &lu[j * n..(j + 1) * n];
            self.lower[j] = nonzero_span(column, j + 1..n);
            self.upper[j] = nonzero_span(column, 0..j);
        }
        Ok(())
    }

    /// Solves in place with the factors (nalgebra's `LU::solve_mut`: the interchanges,
    /// forward substitution with L column by column, back substitution with U).
    fn solve(&self, b: &mut [T]) {
        let n = self.n;
        for &(i, pivot) in &self.swaps {
            b.swap(i, pivot);
        }
        for j in 0..n {
            let c = b[j];
            let (lo, hi) = self.lower[j];
            if !is_zero(c) {
                axpy(-c, &self.lu[j * n + lo..j * n + hi], &mut b[lo..hi]);
            }
        }
        for j in (0..n).rev() {
            let c = b[j] / self.lu[j * n + j];
            b[j] = c;
            let (lo, hi) = self.upper[j];
            if !is_zero(c) {
                axpy(-c, &self.lu[j * n + lo..j * n + hi], &mut b[lo..hi]);
            }
        }
    }
}

/// faer's dense LU with partial pivoting, in buffers kept between factorisations.
struct DenseLu<T: Scalar> {
    n: usize,
    /// The factors L (unit lower, below the diagonal) and U, column-major.
    lu: Vec<T>,
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
    factor_mem: MemBuffer,
    /// Work memory of solves (`solve_in_place` takes `&self`).
    solve_mem: Mutex<MemBuffer>,
}

impl<T: Scalar> DenseLu<T> {
    fn new(n: usize) -> Self {
        DenseLu {
            n,
            lu: vec![T::from_real(0.0); n * n],
            perm: vec![0; n],
            perm_inv: vec![0; n],
            factor_mem: MemBuffer::new(dense_factor::lu_in_place_scratch::<usize, T>(
                n,
                n,
                Par::Seq,
                Default::default(),
            )),
            solve_mem: Mutex::new(MemBuffer::new(dense_solve::solve_in_place_scratch::<usize, T>(n, 1, Par::Seq))),
        }
    }

    fn factor(&mut self, jac: &Jacobian, shift_at: impl Fn(usize) -> T) -> Result<(), Singular> {
        let n = self.n;
        fill_iteration_matrix(&mut self.lu, n, jac, shift_at);
        dense_factor::lu_in_place(
            MatMut::from_column_major_slice_mut(&mut self.lu, n, n),
            &mut self.perm,
            &mut self.perm_inv,
            Par::Seq,
            MemStack::new(&mut self.factor_mem),
            Default::default(),
        );
        // faer does not stop at a zero pivot; nalgebra's test: U has a zero on its diagonal.
        if (0..n).all(|i| is_regular_pivot(self.lu[i * n + i])) {
            Ok(())
        } else {
            Err(Singular)
        }
    }

    fn solve(&self, b: &mut [T]) -> Result<(), Singular> {
        let n = self.n;
        let factors = MatRef::from_column_major_slice(&self.lu, n, n);
        let perm = PermRef::new_checked(&self.perm, &self.perm_inv, n);
        let mut mem = self.solve_mem.lock().unwrap_or_else(|e| e.into_inner());
        dense_solve::solve_in_place_with_conj(
            factors,
            factors,
            perm,
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut b[..n], n, 1),
            Par::Seq,
            MemStack::new(&mut mem),
        );
        Ok(())
    }
}

/// faer's sparse LU of `shift M - J` on the pattern of J plus the diagonal, with the
/// symbolic analysis of that pattern kept for every numeric refactorisation.
struct SparseLu<T: Scalar> {
    /// The Jacobian pattern the analysis belongs to.
    pattern: Arc<Sparsity>,
    /// Pattern of the iteration matrix: the Jacobian's plus the diagonal.
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// For each stored Jacobian entry, its index in `values`; index of each (i, i).
    from_jacobian: Vec<usize>,
    diagonal: Vec<usize>,
    values: Vec<T>,
    symbolic: SymbolicLu<usize>,
    numeric: NumericLu<usize, T>,
    factor_mem: MemBuffer,
    solve_mem: Mutex<MemBuffer>,
    /// Right-hand side of the solve that checks a fresh factorisation for zero pivots.
    probe: Vec<T>,
}

impl<T: Scalar> SparseLu<T> {
    /// The symbolic analysis of `pattern` (with the diagonal added).
    fn new(pattern: Arc<Sparsity>) -> Result<Self, Singular> {
        let n = pattern.dimension();
        let (col_ptr, row_idx, from_jacobian, diagonal) = with_diagonal(&pattern);
        let structure = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let symbolic = sparse_lu::factorize_symbolic_lu(structure, Default::default()).map_err(|_| Singular)?;
        let factor_mem = MemBuffer::new(symbolic.factorize_numeric_lu_scratch::<T>(Par::Seq, Default::default()));
        let solve_mem = Mutex::new(MemBuffer::new(symbolic.solve_in_place_scratch::<T>(1, Par::Seq)));
        Ok(SparseLu {
            pattern,
            values: vec![T::from_real(0.0); row_idx.len()],
            col_ptr,
            row_idx,
            from_jacobian,
            diagonal,
            symbolic,
            numeric: NumericLu::new(),
            factor_mem,
            solve_mem,
            probe: vec![T::from_real(0.0); n],
        })
    }

    /// Whether the analysis serves `pattern` (the same one, or an equal one).
    fn adopt(&mut self, pattern: &Arc<Sparsity>) -> bool {
        if Arc::ptr_eq(&self.pattern, pattern) {
            return true;
        }
        if *self.pattern == **pattern {
            self.pattern = pattern.clone();
            return true;
        }
        false
    }

    fn factor(&mut self, jac: &Jacobian, shift_at: impl Fn(usize) -> T) -> Result<(), Singular> {
        let n = self.pattern.dimension();
        self.values.iter_mut().for_each(|v| *v = T::from_real(0.0));
        match jac.sparsity() {
            Some(_) => {
                for (&k, &v) in self.from_jacobian.iter().zip(jac.values()) {
                    self.values[k] = T::from_real(-v);
                }
            }
            // A dense Jacobian on the full pattern (forced sparse backend).
            None => {
                let (col_ptr, row_idx, values) = (&self.col_ptr, &self.row_idx, &mut self.values);
                for j in 0..n {
                    for k in col_ptr[j]..col_ptr[j + 1] {
                        values[k] = T::from_real(-jac.get(row_idx[k], j));
                    }
                }
            }
        }
        for i in 0..n {
            self.values[self.diagonal[i]] += shift_at(i);
        }
        let structure = SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row_idx);
        self.symbolic
            .factorize_numeric_lu(
                &mut self.numeric,
                SparseColMatRef::new(structure, &self.values),
                Par::Seq,
                MemStack::new(&mut self.factor_mem),
                Default::default(),
            )
            .map_err(|_| Singular)?;
        // faer stops only at a structurally singular column; a numerically zero pivot
        // leaves infinities in the factors, which a solve exposes.
        let mut probe = std::mem::take(&mut self.probe);
        probe.iter_mut().for_each(|v| *v = T::from_real(1.0));
        self.solve(&mut probe)?;
        let regular = probe.iter().all(|&v| ComplexField::is_finite(&v));
        self.probe = probe;
        if regular {
            Ok(())
        } else {
            Err(Singular)
        }
    }

    fn solve(&self, b: &mut [T]) -> Result<(), Singular> {
        let n = self.pattern.dimension();
        let mut mem = self.solve_mem.lock().unwrap_or_else(|e| e.into_inner());
        LuRef::new_unchecked(&self.symbolic, &self.numeric).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut b[..n], n, 1),
            Par::Seq,
            MemStack::new(&mut mem),
        );
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::defaults::SPARSE_LU_MIN_DIMENSION;

    #[test]
    fn real_and_complex_solves() {
        let mut jac = Jacobian::zeros(2);
        jac.set(0, 0, -2.0);
        jac.set(0, 1, 1.0);
        jac.set(1, 0, 0.5);
        jac.set(1, 1, -1.0);
        // (3 I - J) = [[5, -1], [-0.5, 4]]
        let mut m = IterationMatrix::<f64>::new(2);
        m.factor(&jac, None, 3.0).unwrap();
        let mut b = [4.0, 3.5];
        m.solve_in_place(&mut b).unwrap();
        assert!((5.0 * b[0] - b[1] - 4.0).abs() < 1e-12 && (-0.5 * b[0] + 4.0 * b[1] - 3.5).abs() < 1e-12);

        let mut mc = IterationMatrix::<C64>::new(2);
        let shift = C64::new(1.0, 2.0);
        mc.factor(&jac, None, shift).unwrap();
        let mut bc = [C64::new(1.0, 0.0), C64::new(0.0, 1.0)];
        let orig = bc;
        mc.solve_in_place(&mut bc).unwrap();
        let a00 = shift + C64::new(2.0, 0.0);
        let a11 = shift + C64::new(1.0, 0.0);
        let r0 = a00 * bc[0] - bc[1] - orig[0];
        let r1 = C64::new(-0.5, 0.0) * bc[0] + a11 * bc[1] - orig[1];
        assert!(r0.norm() < 1e-12 && r1.norm() < 1e-12);
    }

    #[test]
    fn algebraic_rows_drop_the_shift_and_singular_is_reported() {
        let jac = Jacobian::zeros(1);
        for backend in [LuBackend::SmallDense, LuBackend::FaerDense, LuBackend::FaerSparse] {
            let mut m = IterationMatrix::<f64>::with_backend(1, backend);
            assert_eq!(m.factor(&jac, Some(&[true]), 2.0), Err(Singular), "{backend:?}");
            assert!(m.solve_in_place(&mut [1.0]).is_err());
            assert_eq!(m.backend(), None);
            m.factor(&jac, None, 2.0).unwrap();
            let mut b = [1.0];
            m.solve_in_place(&mut b).unwrap();
            assert_eq!(b, [0.5]);
        }
    }

    #[test]
    fn size_and_storage_choose_the_backend() {
        let n = SPARSE_LU_MIN_DIMENSION + 10;
        let columns: Vec<Vec<usize>> = (0..n).map(|j| vec![j.saturating_sub(1), j, (j + 1).min(n - 1)]).collect();
        let pattern = Sparsity::from_columns(n, &columns);
        let mut sparse = Jacobian::with_sparsity(&pattern);
        let mut dense = Jacobian::zeros(n);
        for j in 0..n {
            for &i in pattern.column(j) {
                let v = if i == j { -2.0 } else { 1.0 };
                sparse.set(i, j, v);
                dense.set(i, j, v);
            }
        }
        let mut m = IterationMatrix::<f64>::new(n);
        m.factor(&sparse, None, 1.0).unwrap();
        assert_eq!(m.backend(), Some(LuBackend::FaerSparse));
        // Dense storage: by size and scalar.
        m.factor(&dense, None, 1.0).unwrap();
        let expected = if n > FAER_DENSE_LU_MIN_DIMENSION_REAL { LuBackend::FaerDense } else { LuBackend::SmallDense };
        assert_eq!(m.backend(), Some(expected));
        let mut mc = IterationMatrix::<C64>::new(n);
        mc.factor(&dense, None, C64::new(1.0, 1.0)).unwrap();
        assert_eq!(mc.backend(), Some(LuBackend::FaerDense));
        mc.factor(&sparse, None, C64::new(1.0, 1.0)).unwrap();
        assert_eq!(mc.backend(), Some(LuBackend::FaerSparse));
        let mut small = IterationMatrix::<f64>::new(3);
        small.factor(&Jacobian::zeros(3), None, 1.0).unwrap();
        assert_eq!(small.backend(), Some(LuBackend::SmallDense));
        // A sparse pattern with too much fill is factored densely.
        let full = Jacobian::with_sparsity(&Sparsity::dense(n));
        m.factor(&full, None, 1.0).unwrap();
        assert_eq!(m.backend(), Some(expected));
    }
}
