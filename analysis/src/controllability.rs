//! Controllability and observability of a linear model, for any subset of its inputs or
//! outputs.
//!
//! The rank of the controllability matrix `[B, AB, ..., A^(n-1) B]` (Kalman) is the
//! dimension of the Krylov space of A on B. Its powers of A make the matrix itself useless
//! in floating point beyond a few states (a driveline's eigenvalues span six decades), so
//! the space is built by orthonormalisation instead (the controllability staircase,
//! Van Dooren 1981): with A (states in their SI units) scaled to `|A|_F = 1` and the input
//! columns normalised, each new direction `A v` is
//! orthogonalised (twice) against the basis so far and kept if what remains has norm
//! above `rtol` ([`DEFAULT_RTOL`] unless asked otherwise). The rank is the basis size;
//! the uncontrollable directions are its orthogonal complement, mapped back to the model's
//! states: each is a combination `c' x` of the states that no input can move from rest
//! (seed 000, section 3.4: with the clutch torque alone, the slipping driveline's angular
//! momentum `J_e w_e + J_c w_c + J_w w_w / (i_g i_d)` is such a combination when the load
//! torque does not depend on the speed). Observability is the same test on `(A', C')`;
//! its directions are the state combinations the outputs do not see.
//!
//! Each mode of A is also checked by the PBH test: `sigma_min([A - lambda I, B])`
//! relative to `|[A, B]|` (each input column scaled to `|A|_F`;
//! `[A' - lambda I, C']` for observability) is reported per mode, near zero for a mode
//! the inputs cannot excite. It counts only one direction per Jordan block, so the rank
//! is the staircase's.

use nalgebra::{Complex, DMatrix, DVector};

use crate::modes::eigen;
use crate::{AnalysisError, LinearModel};

/// Default relative tolerance: a new direction `A v` of the Krylov space counts if its
/// part orthogonal to the space so far is above this fraction of its norm. The
/// finite-difference Jacobians are exact to some 1e-13 of |A| for a linear network (a
/// central difference of a linear function leaves round-off only).
pub const DEFAULT_RTOL: f64 = 1e-8;

/// A product `A v` (A scaled to unit Frobenius norm, `v` of unit norm) below this is
/// round-off: `v` is in the null space of A and adds no direction.
const NOISE_FLOOR: f64 = 1e-11;

/// Which test a [`Rank`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RankTest {
    /// From the inputs.
    Controllability,
    /// From the outputs.
    Observability,
}

/// One state's part in a [`Direction`].
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    /// The state's name.
    pub state: String,
    /// Its coefficient (the largest is 1).
    pub coefficient: f64,
}

/// An uncontrollable combination of the states (`c' x`, for controllability) or an
/// unobservable direction of the states (`x`, for observability).
#[derive(Debug, Clone, PartialEq)]
pub struct Direction {
    /// The nonzero components, in state order.
    pub components: Vec<Component>,
}

/// The PBH test of one mode.
#[derive(Debug, Clone, PartialEq)]
pub struct PbhMode {
    /// The eigenvalue (1/s).
    pub eigenvalue: Complex<f64>,
    /// `sigma_min([A - lambda I, B]) / |[A, B]|` (or with C for observability).
    pub relative_sigma: f64,
}

/// The result of [`controllability`] or [`observability`].
#[derive(Debug, Clone, PartialEq)]
pub struct Rank {
    /// Which test.
    pub test: RankTest,
    /// The inputs (or outputs) used, by name.
    pub signals: Vec<String>,
    /// Number of states.
    pub n: usize,
    /// The rank found.
    pub rank: usize,
    /// The tolerance used.
    pub rtol: f64,
    /// The relative norm of the new part of each direction kept, in order (all above
    /// `rtol`).
    pub kept: Vec<f64>,
    /// The largest such relative norm among the directions dropped (at most `rtol`), 0 if
    /// none.
    pub largest_dropped: f64,
    /// A basis of the uncontrollable (unobservable) directions, in reduced row echelon form.
    pub directions: Vec<Direction>,
    /// Every mode's PBH test, by increasing modulus (one of each complex pair).
    pub modes: Vec<PbhMode>,
}

impl Rank {
    /// Whether the rank is full.
    pub fn is_full(&self) -> bool {
        self.rank == self.n
    }
}

/// Controllability of `model` from its inputs `inputs` (indices into `model.inputs`).
pub fn controllability(model: &LinearModel, inputs: &[usize], rtol: f64) -> Result<Rank, AnalysisError> {
    check(rtol, inputs, model.inputs.len(), "input")?;
    let b = DMatrix::from_fn(model.a.nrows(), inputs.len(), |i, j| model.b[(i, inputs[j])]);
    let names = inputs.iter().map(|&k| model.inputs[k].name.clone()).collect();
    rank_test(model, &model.a, &b, rtol, RankTest::Controllability, names)
}

/// Observability of `model` from its outputs `outputs` (indices into `model.outputs`).
pub fn observability(model: &LinearModel, outputs: &[usize], rtol: f64) -> Result<Rank, AnalysisError> {
    check(rtol, outputs, model.outputs.len(), "output")?;
    let c = DMatrix::from_fn(outputs.len(), model.a.ncols(), |i, j| model.c[(outputs[i], j)]);
    let names = outputs.iter().map(|&k| model.outputs[k].name.clone()).collect();
    rank_test(model, &model.a, &c, rtol, RankTest::Observability, names)
}

fn check(rtol: f64, which: &[usize], len: usize, what: &str) -> Result<(), AnalysisError> {
    if !(rtol.is_finite() && rtol > 0.0 && rtol < 1.0) {
        return Err(AnalysisError::Argument(format!("tolerance {rtol}: expected a number between 0 and 1")));
    }
    if let Some(k) = which.iter().find(|&&k| k >= len) {
        return Err(AnalysisError::Argument(format!("{what} {k}: the model has {len}")));
    }
    Ok(())
}

fn rank_test(
    model: &LinearModel,
    a: &DMatrix<f64>,
    bc: &DMatrix<f64>,
    rtol: f64,
    test: RankTest,
    signals: Vec<String>,
) -> Result<Rank, AnalysisError> {
    let n = a.nrows();
    // No balancing: a diagonal similarity that evens A's rows and columns (Osborne) drives
    // the scales of a driveline's decoupled states (an engine speed no state acts on) apart
    // by 1e11 and makes the input columns parallel; the states stay in their SI units.
    let d = vec![1.0; n];
    // A_hat = D^-1 A D; B_hat = D^-1 B; C_hat = C D. Observability works on (A', C').
    let a_hat = DMatrix::from_fn(n, n, |i, j| a[(i, j)] * d[j] / d[i]);
    let (op, starts) = match test {
        RankTest::Controllability => {
            let b_hat = DMatrix::from_fn(n, bc.ncols(), |i, j| bc[(i, j)] / d[i]);
            (a_hat, b_hat)
        }
        RankTest::Observability => {
            let c_hat = DMatrix::from_fn(bc.nrows(), n, |i, j| bc[(i, j)] * d[j]);
            (a_hat.transpose(), c_hat.transpose())
        }
    };
    let norm = op.norm();
    let op_unit = if norm > 0.0 { &op / norm } else { op.clone() };
    let mut basis: Vec<DVector<f64>> = Vec::new();
    let mut kept = Vec::new();
    let mut largest_dropped = 0.0f64;
    let mut candidates: Vec<DVector<f64>> = (0..starts.ncols())
        .map(|j| starts.column(j).into_owned())
        .filter(|c| c.norm() > 0.0)
        .map(|c| c.normalize())
        .collect();
    while !candidates.is_empty() && basis.len() < n {
        let mut new = Vec::new();
        for mut w in candidates {
            let before = w.norm();
            if before <= NOISE_FLOOR {
                continue;
            }
            for _ in 0..2 {
                for v in &basis {
                    let p = v.dot(&w);
                    w.axpy(-p, v, 1.0);
                }
            }
            let r = w.norm() / before;
            if r > rtol && basis.len() < n {
                kept.push(r);
                let r = w.norm();
                let v = w / r;
                new.push(v.clone());
                basis.push(v);
            } else {
                largest_dropped = largest_dropped.max(r);
            }
        }
        candidates = new.iter().map(|v| &op_unit * v).collect();
    }
    // The complement, then on the model's states (D = I: no balancing): a left vector
    // l of the scaled system is D^-1 l on the states (controllability); a right vector
    // x is D x (observability).
    let mut complement: Vec<DVector<f64>> = Vec::new();
    for i in 0..n {
        let mut w = DVector::zeros(n);
        w[i] = 1.0;
        for _ in 0..2 {
            for v in basis.iter().chain(&complement) {
                let p = v.dot(&w);
                w.axpy(-p, v, 1.0);
            }
        }
        let r = w.norm();
        if r > 0.5 && complement.len() + basis.len() < n {
            complement.push(w / r);
        }
    }
    let mut rows = DMatrix::zeros(complement.len(), n);
    for (k, w) in complement.iter().enumerate() {
        for j in 0..n {
            rows[(k, j)] = match test {
                RankTest::Controllability => w[j] / d[j],
                RankTest::Observability => w[j] * d[j],
            };
        }
    }
    let directions = echelon(rows)
        .into_iter()
        .map(|row| Direction {
            components: row
                .iter()
                .enumerate()
                .filter(|(_, c)| c.abs() > 1e-9)
                .map(|(j, &c)| Component { state: model.states[j].name.clone(), coefficient: c })
                .collect(),
        })
        .collect();
    let modes = pbh(&op, &starts)?;
    Ok(Rank { test, signals, n, rank: basis.len(), rtol, kept, largest_dropped, directions, modes })
}

/// PBH per eigenvalue of `a`: sigma_min([A - lambda I, B]) / |[A, B]|_2.
fn pbh(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<Vec<PbhMode>, AnalysisError> {
    let n = a.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    let values = eigen(a)?.values;
    let m = b.ncols();
    let mut ab = DMatrix::zeros(n, n + m);
    ab.view_mut((0, 0), (n, n)).copy_from(a);
    // Each input column scaled to |A|, so that neither part of [A, B] hides the other.
    let a_norm = a.norm().max(f64::MIN_POSITIVE);
    for j in 0..m {
        let c = b.column(j);
        let scale = if c.norm() > 0.0 { a_norm / c.norm() } else { 0.0 };
        ab.view_mut((0, n + j), (n, 1)).copy_from(&(c * scale));
    }
    let scale = ab.clone().svd(false, false).singular_values.max().max(f64::MIN_POSITIVE);
    let mut modes: Vec<PbhMode> = Vec::new();
    for lambda in values.into_iter().filter(|l| l.im >= 0.0) {
        let mut mc = ab.map(|v| Complex::new(v, 0.0));
        for i in 0..n {
            mc[(i, i)] -= lambda;
        }
        let s = mc.svd(false, false).singular_values;
        let smin = s.iter().copied().fold(f64::INFINITY, f64::min);
        modes.push(PbhMode { eigenvalue: lambda, relative_sigma: smin / scale });
    }
    modes.sort_by(|x, y| x.eigenvalue.norm().total_cmp(&y.eigenvalue.norm()));
    Ok(modes)
}

/// Rows in reduced row echelon form (partial pivoting), each scaled to a largest
/// coefficient of 1 and cleaned of round-off.
fn echelon(mut m: DMatrix<f64>) -> Vec<Vec<f64>> {
    let (rows, cols) = m.shape();
    let mut r = 0;
    for c in 0..cols {
        if r == rows {
            break;
        }
        let Some(p) = (r..rows).max_by(|&i, &j| m[(i, c)].abs().total_cmp(&m[(j, c)].abs())) else { break };
        let scale = m.row(p).amax();
        if m[(p, c)].abs() <= 1e-9 * scale.max(f64::MIN_POSITIVE) {
            continue;
        }
        m.swap_rows(r, p);
        let lead = m[(r, c)];
        for j in 0..cols {
            m[(r, j)] /= lead;
        }
        for i in 0..rows {
            if i != r {
                let f = m[(i, c)];
                if f != 0.0 {
                    for j in 0..cols {
                        let v = m[(r, j)];
                        m[(i, j)] -= f * v;
                    }
                }
            }
        }
        r += 1;
    }
    (0..r)
        .map(|i| {
            let row: Vec<f64> = m.row(i).iter().copied().collect();
            let peak = row.iter().fold(0.0f64, |a, v| if v.abs() > a.abs() { *v } else { a });
            row.iter().map(|v| if (v / peak).abs() < 1e-12 { 0.0 } else { v / peak }).collect()
        })
        .collect()
}
