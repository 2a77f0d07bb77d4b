//! Criterion timings of the LU factorisation and solve of iteration matrices
//! `shift I - J` at the sizes of driveline models, for each factorisation behind
//! `IterationMatrix` and for nalgebra's `LU` as it was used before (a matrix allocated per
//! factorisation), in the same run:
//!
//! ```sh
//! cargo bench -p blocksim-solvers --bench linalg
//! cargo bench -p blocksim-solvers --bench linalg -- amt4     # a subset
//! ```
//!
//! Cases: amt4_us06's recorded Jacobians (35 states, about 80 nonzeros; `data/`) at
//! ode14x's shift for a 1 ms step, with faer's sparse LU on the declared pattern (546
//! entries) and on the nonzeros; dense random matrices; a driveline chain (shafts coupled
//! to their neighbours: angle and speed states, a band of half-width 3 with 4 entries per
//! column), n = 10 to 60. Group `lu_factor` times a factorisation, `lu_solve` one solve
//! with it (the implicit solvers do several per factorisation: ode14x about 20).

#[path = "common/recorded_jacobians.rs"]
mod recorded_jacobians;

use std::hint::black_box;
use std::time::Duration;

use blocksim_solvers::linalg::{IterationMatrix, LuBackend};
use blocksim_solvers::{Jacobian, Sparsity};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::{DMatrix, DVector, LU};

/// A matrix to factor: the Jacobian, stored densely and on a pattern, and the shift.
struct Case {
    name: String,
    dense: Jacobian,
    /// For faer's sparse LU: (label, Jacobian stored on a pattern).
    on_patterns: Vec<(&'static str, Jacobian)>,
    shift: f64,
}

fn on_pattern(dense: &Jacobian, pattern: &Sparsity) -> Jacobian {
    let mut jac = Jacobian::with_sparsity(pattern);
    for j in 0..pattern.dimension() {
        for &i in pattern.column(j) {
            jac.set(i, j, dense.get(i, j));
        }
    }
    jac
}

fn nonzero_pattern(jac: &Jacobian) -> Sparsity {
    let n = jac.dimension();
    let columns: Vec<Vec<usize>> = (0..n).map(|j| (0..n).filter(|&i| jac.get(i, j) != 0.0).collect()).collect();
    Sparsity::from_columns(n, &columns)
}

/// Reproducible values in [-1, 1) (xorshift64*).
struct Rng(u64);

impl Rng {
    fn signed(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        2.0 * ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }
}

fn random_on(pattern: &Sparsity, rng: &mut Rng) -> Jacobian {
    let n = pattern.dimension();
    let mut jac = Jacobian::zeros(n);
    for j in 0..n {
        for &i in pattern.column(j) {
            jac.set(i, j, if i == j { -4.0 + rng.signed() } else { rng.signed() });
        }
    }
    jac
}

/// Shafts in a chain, states (angle, speed) interleaved: an angle's rate is its speed,
/// a speed's rate depends on the neighbouring shafts' angles and speeds.
fn chain_pattern(n: usize) -> Sparsity {
    let shaft = |i: usize| i / 2;
    let columns: Vec<Vec<usize>> = (0..n)
        .map(|j| {
            (0..n)
                .filter(|&i| {
                    let speed_row = i % 2 == 1;
                    (speed_row && shaft(i).abs_diff(shaft(j)) <= 1) || (!speed_row && j == i + 1) || i == j
                })
                .collect()
        })
        .collect();
    Sparsity::from_columns(n, &columns)
}

fn cases() -> Vec<Case> {
    let mut cases = Vec::new();
    let recording = recorded_jacobians::amt4_us06();
    for (t, jac) in &recording.jacobians {
        let on_patterns = vec![
            ("declared", on_pattern(jac, &recording.pattern)),
            ("nonzeros", on_pattern(jac, &nonzero_pattern(jac))),
        ];
        cases.push(Case { name: format!("amt4_t{t}"), dense: jac.clone(), on_patterns, shift: 1e3 });
    }
    let mut rng = Rng(0x2545_F491);
    for n in [10, 20, 35, 48, 60] {
        let dense = random_on(&Sparsity::dense(n), &mut rng);
        cases.push(Case { name: format!("dense_n{n}"), dense, on_patterns: Vec::new(), shift: 2.0 });
        let pattern = chain_pattern(n);
        let dense = random_on(&pattern, &mut rng);
        let on_patterns = vec![("chain", on_pattern(&dense, &pattern))];
        cases.push(Case { name: format!("chain_n{n}"), dense, on_patterns, shift: 2.0 });
    }
    cases
}

/// The removed code path: a fresh nalgebra matrix and `LU::new` per factorisation.
fn nalgebra_factor(jac: &Jacobian, shift: f64) -> LU<f64, nalgebra::Dyn, nalgebra::Dyn> {
    let n = jac.dimension();
    let mut a = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        for i in 0..n {
            a[(i, j)] = -jac.get(i, j);
        }
        a[(j, j)] += shift;
    }
    let lu = LU::new(a);
    assert!(lu.is_invertible());
    lu
}

fn backends(case: &Case) -> Vec<(String, LuBackend, &Jacobian)> {
    let mut list = vec![
        ("small_dense".to_string(), LuBackend::SmallDense, &case.dense),
        ("faer_dense".to_string(), LuBackend::FaerDense, &case.dense),
    ];
    for (label, jac) in &case.on_patterns {
        list.push((format!("faer_sparse_{label}"), LuBackend::FaerSparse, jac));
    }
    list
}

fn lu_factor(c: &mut Criterion) {
    let mut group = c.benchmark_group("lu_factor");
    for case in cases() {
        group.bench_function(BenchmarkId::new(&case.name, "nalgebra"), |b| {
            b.iter(|| black_box(nalgebra_factor(black_box(&case.dense), case.shift)))
        });
        for (label, backend, jac) in backends(&case) {
            let mut m = IterationMatrix::<f64>::with_backend(jac.dimension(), backend);
            m.factor(jac, None, case.shift).unwrap(); // sparse LU's symbolic analysis, once
            group.bench_function(BenchmarkId::new(&case.name, label), |b| {
                b.iter(|| m.factor(black_box(jac), None, case.shift).unwrap())
            });
        }
    }
    group.finish();
}

fn lu_solve(c: &mut Criterion) {
    let mut group = c.benchmark_group("lu_solve");
    for case in cases() {
        let n = case.dense.dimension();
        let rhs: Vec<f64> = (0..n).map(|i| 1.0 + (i as f64).sin()).collect();
        let lu = nalgebra_factor(&case.dense, case.shift);
        let mut x = DVector::from_column_slice(&rhs);
        group.bench_function(BenchmarkId::new(&case.name, "nalgebra"), |b| {
            b.iter(|| {
                x.copy_from_slice(&rhs);
                assert!(lu.solve_mut(black_box(&mut x)));
            })
        });
        for (label, backend, jac) in backends(&case) {
            let mut m = IterationMatrix::<f64>::with_backend(n, backend);
            m.factor(jac, None, case.shift).unwrap();
            let mut y = rhs.clone();
            group.bench_function(BenchmarkId::new(&case.name, label), |b| {
                b.iter(|| {
                    y.copy_from_slice(&rhs);
                    m.solve_in_place(black_box(&mut y)).unwrap();
                })
            });
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_millis(800));
    targets = lu_factor, lu_solve
}
criterion_main!(benches);
