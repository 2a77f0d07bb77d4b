//! The three factorisations behind `IterationMatrix` (small dense in nalgebra's
//! arithmetic, faer dense, faer sparse) against each other and against nalgebra's LU,
//! singular matrices, column colouring of finite-difference Jacobians, and (ignored by
//! default, run in release) the timings that set the constants of `defaults.rs`
//! (`FAER_DENSE_LU_MIN_DIMENSION_*`, `SPARSE_LU_MAX_FILL`; factor and solve separately at
//! n = 10 to 60: solvers/benches/linalg.rs):
//!
//! `cargo test --release -p blocksim-solvers --test linalg -- --ignored --nocapture`

use std::time::Instant;

#[path = "../benches/common/recorded_jacobians.rs"]
mod recorded_jacobians;

use blocksim_solvers::defaults::{SPARSE_LU_MAX_FILL, SPARSE_LU_MIN_DIMENSION};
use blocksim_solvers::linalg::{predicted_lu_fill, IterationMatrix, LuBackend, Scalar, Singular, C64};
use blocksim_solvers::{Jacobian, JacobianEvaluator, OdeSystem, RhsError, SolverStats, Sparsity};

const BACKENDS: [LuBackend; 3] = [LuBackend::SmallDense, LuBackend::FaerDense, LuBackend::FaerSparse];

/// xorshift64*: reproducible test matrices without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [-1, 1).
    fn signed(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
}

/// A random pattern with about `density` of the entries, always containing the diagonal.
fn random_pattern(n: usize, density: f64, rng: &mut Rng) -> Sparsity {
    let columns: Vec<Vec<usize>> =
        (0..n).map(|j| (0..n).filter(|&i| i == j || rng.next() < density).collect()).collect();
    Sparsity::from_columns(n, &columns)
}

fn banded_pattern(n: usize, half_bandwidth: usize) -> Sparsity {
    let columns: Vec<Vec<usize>> =
        (0..n).map(|j| (j.saturating_sub(half_bandwidth)..(j + half_bandwidth + 1).min(n)).collect()).collect();
    Sparsity::from_columns(n, &columns)
}

/// Random values on `pattern`, sparse and dense copies. A negative, dominant diagonal
/// keeps `shift M - J` well conditioned for shifts with nonnegative real part.
fn random_jacobian(pattern: &Sparsity, rng: &mut Rng) -> (Jacobian, Jacobian) {
    let n = pattern.dimension();
    let mut sparse = Jacobian::with_sparsity(pattern);
    let mut dense = Jacobian::zeros(n);
    for j in 0..n {
        for &i in pattern.column(j) {
            let v = if i == j { -(pattern.column(j).len() as f64) - 1.0 - rng.next() } else { rng.signed() };
            sparse.set(i, j, v);
            dense.set(i, j, v);
        }
    }
    (sparse, dense)
}

/// || (shift M - J) y - b ||_inf.
fn residual<T: Scalar>(jac: &Jacobian, mask: Option<&[bool]>, shift: T, y: &[T], b: &[T]) -> f64 {
    let n = jac.dimension();
    let mut r: Vec<T> = b.iter().map(|&v| -v).collect();
    for j in 0..n {
        for i in 0..n {
            let a = jac.get(i, j);
            if a != 0.0 {
                r[i] -= T::from_real(a) * y[j];
            }
        }
        if !mask.is_some_and(|m| m[j]) {
            r[j] += shift * y[j];
        }
    }
    r.iter().map(|v| v.modulus()).fold(0.0, f64::max)
}

fn solve_with<T: Scalar>(
    backend: LuBackend,
    jac: &Jacobian,
    mask: Option<&[bool]>,
    shift: T,
    b: &[T],
) -> Result<Vec<T>, Singular> {
    let mut m = IterationMatrix::<T>::with_backend(jac.dimension(), backend);
    m.factor(jac, mask, shift)?;
    assert_eq!(m.backend(), Some(backend));
    let mut y = b.to_vec();
    m.solve_in_place(&mut y)?;
    Ok(y)
}

fn check_agreement<T: Scalar>(n: usize, density: f64, shift: T, algebraic: bool, rng: &mut Rng) {
    let pattern = random_pattern(n, density, rng);
    let (sparse, dense) = random_jacobian(&pattern, rng);
    let mask: Vec<bool> = (0..n).map(|i| algebraic && i % 4 == 3).collect();
    let mask = algebraic.then_some(&mask[..]);
    let b: Vec<T> = (0..n).map(|_| T::from_real(rng.signed()) * shift + T::from_real(rng.signed())).collect();
    let reference = solve_with(LuBackend::SmallDense, &dense, mask, shift, &b).unwrap();
    let scale = reference.iter().map(|v| v.modulus()).fold(0.0, f64::max);
    for backend in BACKENDS {
        for jac in [&sparse, &dense] {
            let y = solve_with(backend, jac, mask, shift, &b).unwrap();
            let r = residual(&dense, mask, shift, &y, &b);
            let d = y.iter().zip(&reference).map(|(a, c)| (*a - *c).modulus()).fold(0.0, f64::max);
            let stored = if jac.sparsity().is_some() { "sparse" } else { "dense" };
            assert!(r < 1e-12 * n as f64, "n {n} {backend:?} ({stored} J): residual {r:e}");
            assert!(d < 1e-12 * scale * n as f64, "n {n} {backend:?} ({stored} J): differs by {d:e}");
        }
    }
}

#[test]
fn the_three_factorisations_agree_on_random_matrices() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for &n in &[1, 2, 5, 20, 21, 47, 120] {
        for &density in &[0.05, 0.3, 1.0] {
            for algebraic in [false, true] {
                check_agreement(n, density, 2.5f64, algebraic, &mut rng);
                check_agreement(n, density, C64::new(1.5, -3.0), algebraic, &mut rng);
                check_agreement(n, density, C64::new(0.0, 7.0), algebraic, &mut rng);
            }
        }
    }
}

/// nalgebra's LU of the dense `shift M - J` and its solution of `b`.
fn nalgebra_solution<T: Scalar>(jac: &Jacobian, mask: Option<&[bool]>, shift: T, b: &[T]) -> Vec<T> {
    let n = jac.dimension();
    let a = nalgebra::DMatrix::<T>::from_fn(n, n, |i, j| {
        let diagonal = if i == j && !mask.is_some_and(|m| m[i]) { shift } else { T::from_real(0.0) };
        diagonal - T::from_real(jac.get(i, j))
    });
    let lu = nalgebra::LU::new(a);
    assert!(lu.is_invertible());
    let mut y = nalgebra::DVector::from_column_slice(b);
    assert!(lu.solve_mut(&mut y));
    y.as_slice().to_vec()
}

/// The small dense LU reproduces nalgebra's arithmetic: the same solution bit for bit.
fn check_bitwise_nalgebra<T: Scalar>(jac: &Jacobian, mask: Option<&[bool]>, shift: T, rng: &mut Rng) {
    let n = jac.dimension();
    let b: Vec<T> = (0..n).map(|_| T::from_real(rng.signed()) * shift + T::from_real(rng.signed())).collect();
    let expected = nalgebra_solution(jac, mask, shift, &b);
    let mut m = IterationMatrix::<T>::with_backend(n, LuBackend::SmallDense);
    // Twice: the second factorisation reuses the buffers of the first.
    for _ in 0..2 {
        m.factor(jac, mask, shift).unwrap();
        let mut y = b.clone();
        m.solve_in_place(&mut y).unwrap();
        assert!(y == expected, "n {n}: differs from nalgebra's LU");
    }
}

#[test]
fn the_small_dense_lu_is_nalgebras_bit_for_bit() {
    let mut rng = Rng(0x5DEE_CE66_D1CE_4E5B);
    for &n in &[1, 2, 5, 12, 35, 48] {
        for &density in &[0.05, 0.2, 1.0] {
            for algebraic in [false, true] {
                let pattern = random_pattern(n, density, &mut rng);
                // Signed values without a dominant diagonal, so that rows are interchanged.
                let mut jac = Jacobian::zeros(n);
                for j in 0..n {
                    for &i in pattern.column(j) {
                        jac.set(i, j, 3.0 * rng.signed());
                    }
                }
                let mask: Vec<bool> = (0..n).map(|i| algebraic && i % 4 == 3).collect();
                let mask = algebraic.then_some(&mask[..]);
                check_bitwise_nalgebra(&jac, mask, 0.5f64, &mut rng);
                check_bitwise_nalgebra(&jac, mask, C64::new(0.5, -2.0), &mut rng);
            }
        }
    }
    // A driveline's Jacobians (mostly zeros) at ode14x's shifts for 1 ms steps.
    let recording = recorded_jacobians::amt4_us06();
    assert_eq!(recording.jacobians.len(), 4);
    // Its declared pattern is too dense for sparse LU, so it is stored and factored densely.
    assert!(!recording.pattern.favours_sparse_lu());
    for (t, jac) in &recording.jacobians {
        let outside = (0..35).flat_map(|j| (0..35).map(move |i| (i, j)));
        let mut outside = outside.filter(|&(i, j)| recording.pattern.position(i, j).is_none());
        assert!(outside.all(|(i, j)| jac.get(i, j) == 0.0), "t = {t}: an entry outside the pattern");
    }
    for (_, jac) in &recording.jacobians {
        for shift in [1e3, 2e3] {
            check_bitwise_nalgebra(jac, None, shift, &mut rng);
        }
    }
}

#[test]
fn a_factorisation_is_reused_and_patterns_may_change() {
    let mut rng = Rng(7);
    let n = 60;
    let mut m = IterationMatrix::<f64>::new(n);
    for pattern in
        [banded_pattern(n, 1), banded_pattern(n, 1), banded_pattern(n, 2), random_pattern(n, 0.015, &mut rng)]
    {
        assert!(pattern.favours_sparse_lu());
        for _ in 0..3 {
            let (sparse, dense) = random_jacobian(&pattern, &mut rng);
            m.factor(&sparse, None, 1.0).unwrap();
            assert_eq!(m.backend(), Some(LuBackend::FaerSparse));
            let b: Vec<f64> = (0..n).map(|_| rng.signed()).collect();
            let mut y = b.clone();
            m.solve_in_place(&mut y).unwrap();
            // Several solves per factorisation, as in a Newton iteration.
            let mut y2 = b.clone();
            m.solve_in_place(&mut y2).unwrap();
            assert_eq!(y, y2);
            assert!(residual(&dense, None, 1.0, &y, &b) < 1e-12);
        }
    }
}

#[test]
fn singular_matrices_are_reported_by_every_factorisation() {
    for &n in &[4, 30] {
        // shift I - J with a zero column (J_jj = shift, nothing else in column j): the
        // structure is regular, the values are not.
        let pattern = banded_pattern(n, 1);
        let mut rng = Rng(11);
        let (mut sparse, mut dense) = random_jacobian(&pattern, &mut rng);
        let j = n / 2;
        for &i in pattern.column(j) {
            let v = if i == j { 2.0 } else { 0.0 };
            sparse.set(i, j, v);
            dense.set(i, j, v);
        }
        // Two equal rows among the algebraic ones (M = 0 there): rank deficient.
        let mut equal_rows = Jacobian::zeros(n);
        for i in 0..n {
            equal_rows.set(i, i, -3.0);
        }
        for k in 0..n {
            equal_rows.set(1, k, 1.0);
            equal_rows.set(2, k, 1.0);
        }
        let mask: Vec<bool> = (0..n).map(|i| i == 1 || i == 2).collect();
        for backend in BACKENDS {
            for jac in [&sparse, &dense] {
                let mut m = IterationMatrix::<f64>::with_backend(n, backend);
                assert_eq!(m.factor(jac, None, 2.0), Err(Singular), "n {n} {backend:?}");
                assert_eq!(m.backend(), None);
                assert_eq!(m.solve_in_place(&mut vec![1.0; n]), Err(Singular));
                // The same matrix with a regular shift factors again.
                m.factor(jac, None, 3.0).unwrap();
                let mut mc = IterationMatrix::<C64>::with_backend(n, backend);
                assert_eq!(mc.factor(jac, None, C64::new(2.0, 0.0)), Err(Singular), "n {n} {backend:?} complex");
                mc.factor(jac, None, C64::new(2.0, 1.0)).unwrap();
            }
            let mut m = IterationMatrix::<f64>::with_backend(n, backend);
            assert_eq!(m.factor(&equal_rows, Some(&mask), 1.0), Err(Singular), "n {n} {backend:?} equal rows");
        }
    }
}

/// u_i' = (u_{i-1} - 2 u_i + u_{i+1}) + sin(u_i) on a chain, or a band of half-width `w`
/// (u_i' = sum over |k - i| <= w of c_k u_k^2 / (1 + k)), with its pattern.
struct Banded {
    n: usize,
    w: usize,
    pattern: Sparsity,
    rhs_calls: u64,
}

impl OdeSystem for Banded {
    fn dimension(&self) -> usize {
        self.n
    }
    fn jacobian_sparsity(&self) -> Option<&Sparsity> {
        Some(&self.pattern)
    }
    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), RhsError> {
        self.rhs_calls += 1;
        for i in 0..self.n {
            let lo = i.saturating_sub(self.w);
            let hi = (i + self.w + 1).min(self.n);
            dx[i] = x[i].sin() + (lo..hi).map(|k| x[k] * x[k] / (1.0 + (k + i) as f64)).sum::<f64>();
        }
        Ok(())
    }
}

fn banded_exact(x: &[f64], w: usize, i: usize, j: usize) -> f64 {
    if i.abs_diff(j) > w {
        return 0.0;
    }
    let diag = if i == j { x[i].cos() } else { 0.0 };
    diag + 2.0 * x[j] / (1.0 + (i + j) as f64)
}

#[test]
fn colouring_makes_a_banded_jacobian_cost_its_bandwidth() {
    for &(n, w) in &[(10, 1), (200, 1), (200, 2), (500, 3)] {
        let mut sys = Banded { n, w, pattern: banded_pattern(n, w), rhs_calls: 0 };
        let x: Vec<f64> = (0..n).map(|i| 0.3 + (i as f64 * 0.7).sin()).collect();
        let mut fx = vec![0.0; n];
        sys.rhs(0.0, &x, &mut fx).unwrap();
        let mut ev = JacobianEvaluator::new(&sys).with_increment_floor(1e-8);
        assert_eq!(ev.groups(), 2 * w + 1, "n {n} w {w}");
        let mut jac = Jacobian::zeros(n);
        let mut stats = SolverStats::default();
        sys.rhs_calls = 0;
        ev.evaluate(&mut sys, 0.0, &x, &fx, &mut jac, &mut stats).unwrap();
        assert_eq!(stats.rhs_evals, (2 * w + 1) as u64);
        assert_eq!(sys.rhs_calls, stats.rhs_evals);
        // Large systems are stored on the pattern, small ones densely.
        assert_eq!(jac.sparsity().is_some(), n > SPARSE_LU_MIN_DIMENSION, "n {n}");
        for j in 0..n {
            for i in j.saturating_sub(w + 2)..(j + w + 3).min(n) {
                let (a, e) = (jac.get(i, j), banded_exact(&x, w, i, j));
                assert!((a - e).abs() < 1e-6 * (1.0 + e.abs()), "n {n} w {w} J[{i}][{j}] = {a}, exact {e}");
            }
        }
        // A second evaluation reuses the storage.
        let before = jac.values().as_ptr();
        ev.evaluate(&mut sys, 0.0, &x, &fx, &mut jac, &mut stats).unwrap();
        assert_eq!(before, jac.values().as_ptr());
    }
}

/// Tiny states in an algebraic sum of O(1) terms: the entry must survive round-off.
#[test]
fn algebraic_rows_are_resolved_for_tiny_states() {
    struct Dae(Vec<bool>);
    impl OdeSystem for Dae {
        fn dimension(&self) -> usize {
            3
        }
        fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), RhsError> {
            dx[0] = -0.04 * x[0] + 1e4 * x[1] * x[2];
            dx[1] = 0.04 * x[0] - 1e4 * x[1] * x[2] - 3e7 * x[1] * x[1];
            dx[2] = x[0] + x[1] + x[2] - 1.0;
            Ok(())
        }
        fn algebraic_components(&self) -> Option<&[bool]> {
            Some(&self.0)
        }
    }
    let mut sys = Dae(vec![false, false, true]);
    for x in [[1.0, 0.0, 0.0], [0.02, 1e-13, 0.98]] {
        let mut fx = [0.0; 3];
        sys.rhs(0.0, &x, &mut fx).unwrap();
        let mut ev = JacobianEvaluator::new(&sys).with_increment_floor(1e-14);
        let mut jac = Jacobian::zeros(3);
        ev.evaluate(&mut sys, 0.0, &x, &fx, &mut jac, &mut SolverStats::default()).unwrap();
        for j in 0..3 {
            assert!((jac.get(2, j) - 1.0).abs() < 1e-4, "x {x:?}: dg/dx{j} = {}", jac.get(2, j));
        }
        if x[1] > 0.0 {
            // d f2 / d y2 = -1e4 y3 - 6e7 y2 and d f1 / d y2 = 1e4 y3, to FD accuracy.
            let (j22, j12) = (-1e4 * x[2] - 6e7 * x[1], 1e4 * x[2]);
            assert!((jac.get(1, 1) - j22).abs() < 1e-6 * j22.abs(), "{} vs {j22}", jac.get(1, 1));
            assert!((jac.get(0, 1) - j12).abs() < 1e-6 * j12.abs(), "{} vs {j12}", jac.get(0, 1));
        }
        let mut m = IterationMatrix::<f64>::new(3);
        m.factor(&jac, sys.algebraic_components(), 1e3).unwrap();
    }
}

/// Fastest time of `f` over `reps` runs, in microseconds (the least disturbed by other
/// work on a shared machine).
fn time_us(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[0]
}

fn factor_and_solve_us<T: Scalar>(backend: LuBackend, jac: &Jacobian, shift: T, reps: usize) -> f64 {
    let n = jac.dimension();
    let mut m = IterationMatrix::<T>::with_backend(n, backend);
    m.factor(jac, None, shift).unwrap(); // the symbolic analysis, once per pattern
    let mut b = vec![T::from_real(1.0); n];
    time_us(reps, || {
        m.factor(jac, None, shift).unwrap();
        m.solve_in_place(&mut b).unwrap();
    })
}

#[test]
#[ignore = "timings; run in release with --ignored --nocapture"]
fn crossover_timings() {
    let mut rng = Rng(3);
    println!("dense LU, factor + solve, fastest us (real | complex):");
    println!("     n      small      faer  ratio |     small      faer  ratio");
    for &n in &[4, 8, 12, 16, 20, 24, 32, 48, 64, 100, 200, 400] {
        let (_, dense) = random_jacobian(&Sparsity::dense(n), &mut rng);
        let reps = (200_000 / (n * n)).clamp(5, 2000);
        let shift = C64::new(2.0, 3.0);
        let (a, b) = (
            factor_and_solve_us(LuBackend::SmallDense, &dense, 2.0, reps),
            factor_and_solve_us(LuBackend::FaerDense, &dense, 2.0, reps),
        );
        let (c, d) = (
            factor_and_solve_us(LuBackend::SmallDense, &dense, shift, reps),
            factor_and_solve_us(LuBackend::FaerDense, &dense, shift, reps),
        );
        println!("{n:>6} {a:>10.1} {b:>9.1} {:>6.2} | {c:>9.1} {d:>9.1} {:>6.2}", a / b, c / d);
    }
    println!("\ntridiagonal, real, fastest us: where sparse LU starts to pay");
    println!("     n      small  faer dense  faer sparse");
    for &n in &[8, 12, 16, 20, 24, 32] {
        let (sparse, dense) = random_jacobian(&banded_pattern(n, 1), &mut rng);
        let reps = 2000;
        let a = factor_and_solve_us(LuBackend::SmallDense, &dense, 2.0, reps);
        let b = factor_and_solve_us(LuBackend::FaerDense, &dense, 2.0, reps);
        let c = factor_and_solve_us(LuBackend::FaerSparse, &sparse, 2.0, reps);
        println!("{n:>6} {a:>10.1} {b:>11.1} {c:>12.1}");
    }
    println!("\nsparse vs dense (faer) LU, factor + solve, fastest us, real | complex:");
    println!("     n  pattern        nnz/n^2  fill    dense   sparse  ratio |    dense   sparse  ratio");
    for &n in &[30, 50, 100, 200, 500, 1000] {
        let mut patterns: Vec<(String, Sparsity)> =
            vec![("tridiagonal".into(), banded_pattern(n, 1)), ("band w=5".into(), banded_pattern(n, 5))];
        for &d in &[0.01, 0.03, 0.05, 0.1, 0.2, 0.3] {
            if d * n as f64 >= 1.0 {
                patterns.push((format!("random {d}"), random_pattern(n, d, &mut rng)));
            }
        }
        for (name, pattern) in patterns {
            let (sparse, dense) = random_jacobian(&pattern, &mut rng);
            let density = pattern.nnz() as f64 / (n * n) as f64;
            let reps = (2_000_000 / (n * n)).clamp(5, 2000);
            let shift = C64::new(2.0, 3.0);
            let dr = factor_and_solve_us(LuBackend::FaerDense, &dense, 2.0, reps);
            let sr = factor_and_solve_us(LuBackend::FaerSparse, &sparse, 2.0, reps);
            let dc = factor_and_solve_us(LuBackend::FaerDense, &dense, shift, reps);
            let sc = factor_and_solve_us(LuBackend::FaerSparse, &sparse, shift, reps);
            let auto = if pattern.favours_sparse_lu() { "sparse" } else { "dense" };
            let fill = predicted_lu_fill(&pattern);
            print!("{n:>6}  {name:<13} {density:>7.3} {fill:>5.3} ");
            println!("{dr:>9.1} {sr:>8.1} {:>6.2} | {dc:>8.1} {sc:>8.1} {:>6.2}  auto: {auto}", dr / sr, dc / sc);
        }
    }
    println!("\nSPARSE_LU_MIN_DIMENSION = {SPARSE_LU_MIN_DIMENSION}, SPARSE_LU_MAX_FILL = {SPARSE_LU_MAX_FILL}");
}
