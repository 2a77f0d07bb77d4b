//! The network's equations `[J F'; G 0] [dw; lambda] = [tau; b]` in one mode, as each
//! evaluation solves them:
//!
//! - the right-hand side from the block's inputs (each shaft's flange torques summed, each
//!   active coupling's prescribed acceleration; a coupling left out has the identity row
//!   and right-hand side 0, so its torque is 0);
//! - its solution by the mode's factors: the sparse LU of `sparse.rs`, whose cost grows
//!   with the factors' entries, not with the square of the size, or on request
//!   ([`SolvePath::Dense`]) a dense solution operator (the inverse restricted to the
//!   shafts and the active couplings, one column-oriented matrix-vector product);
//! - the last right-hand side and its solution, kept: an evaluation point asks for the
//!   same solve up to three times (the network's stage-0 outputs with its stage-1 inputs
//!   still those of the previous point, its stage-1 outputs, its derivatives), and a
//!   right-hand side equal bit for bit to the last one has the last solution, bit for bit.

use super::sparse::{LuFailure, SparseLu, Triplets};

/// Which factors the network solves its equations with.
///
/// The dense operator is faster on small networks (0.45 of the sparse solve's time at 7
/// unknowns, 0.65 at 63: `engine/benches/network_small.rs`, group `solve/`), but not the
/// default: its round-off differs from the factors', and the mode logic sees it. Shafts a
/// locked coupling joins get accelerations from two different dot products, equal only
/// to round-off, where the factors' sweeps give them the same bits; their slip then
/// drifts by round-off instead of staying exactly 0, and models/at6.toml's shift
/// elements lock and break away at other times (its golden file no longer matches,
/// amt4's synchroniser heat moves by 3e-5 of its value).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SolvePath {
    /// The sparse LU at every size.
    #[default]
    Sparse,
    /// The dense solution operator at every size (its memory grows with the square).
    Dense,
}

/// Where the right-hand side's entries come from among the block's inputs.
#[derive(Debug, Clone, Default)]
pub(crate) struct RhsLayout {
    /// Per shaft, its flange torque inputs: `torque_input[torque_start[i]..torque_start[i + 1]]`.
    torque_start: Vec<usize>,
    torque_input: Vec<usize>,
    /// Per coupling, the input of its prescribed acceleration.
    acceleration_input: Vec<usize>,
}

impl RhsLayout {
    /// For shafts with the flange torque inputs `torques` (per shaft, in the order they
    /// add up) and couplings with their acceleration inputs.
    pub(crate) fn new(torques: &[Vec<usize>], acceleration_input: Vec<usize>) -> Self {
        let mut torque_start = Vec::with_capacity(torques.len() + 1);
        torque_start.push(0);
        let mut torque_input = Vec::new();
        for inputs in torques {
            torque_input.extend_from_slice(inputs);
            torque_start.push(torque_input.len());
        }
        RhsLayout { torque_start, torque_input, acceleration_input }
    }

    fn shafts(&self) -> usize {
        self.torque_start.len() - 1
    }

    /// The right-hand side at inputs `u` into `b` (shafts, then couplings).
    fn assemble(&self, u: &[f64], active: &[bool], b: &mut [f64]) {
        let n = self.shafts();
        let (tau, rows) = b.split_at_mut(n);
        for (i, t) in tau.iter_mut().enumerate() {
            *t = self.torque_input[self.torque_start[i]..self.torque_start[i + 1]].iter().map(|&g| u[g]).sum();
        }
        for ((r, &input), &on) in rows.iter_mut().zip(&self.acceleration_input).zip(active) {
            *r = if on { u[input] } else { 0.0 };
        }
    }
}

/// `x = S b` over the unknowns kept (shafts and active couplings), `S` the inverse of the
/// mode's matrix restricted to them; the unknowns left out are 0.
#[derive(Debug, Clone, Default)]
struct DenseOperator {
    /// Original index of each kept unknown.
    kept: Vec<usize>,
    /// `S` by columns, `kept.len()` squared.
    columns: Vec<f64>,
    /// `S b` over the kept unknowns.
    product: Vec<f64>,
}

impl DenseOperator {
    /// `S` from the sparse factors: one solve per kept unknown's unit vector.
    fn new(lu: &SparseLu, kept: Vec<usize>) -> Self {
        let r = kept.len();
        let mut position = vec![usize::MAX; lu.dimension()];
        for (p, &i) in kept.iter().enumerate() {
            position[i] = p;
        }
        let mut columns = vec![0.0; r * r];
        let mut work = vec![0.0; lu.dimension()];
        for (q, &j) in kept.iter().enumerate() {
            let column = &mut columns[q * r..(q + 1) * r];
            lu.solve(
                |i| if i == j { 1.0 } else { 0.0 },
                &mut work,
                |i, v| {
                    if position[i] != usize::MAX {
                        column[position[i]] = v;
                    }
                },
            );
        }
        DenseOperator { kept, columns, product: vec![0.0; r] }
    }

    /// `x = S b`, summing column by column (each entry in the columns' order, so the
    /// sweep vectorises across entries); a zero of `b` adds nothing and is skipped
    /// (`S` is finite, [`ModeSolver::factor`] checks it).
    fn solve(&mut self, b: &[f64], x: &mut [f64]) {
        let r = self.kept.len();
        self.product.iter_mut().for_each(|p| *p = 0.0);
        for (q, &j) in self.kept.iter().enumerate() {
            let bj = b[j];
            if bj == 0.0 {
                continue;
            }
            for (p, &s) in self.product.iter_mut().zip(&self.columns[q * r..(q + 1) * r]) {
                *p += s * bj;
            }
        }
        x.iter_mut().for_each(|v| *v = 0.0);
        for (&i, &p) in self.kept.iter().zip(&self.product) {
            x[i] = p;
        }
    }
}

#[derive(Debug, Clone)]
enum Factors {
    Sparse(SparseLu),
    Dense(DenseOperator),
}

/// The mode's factors, and the last right-hand side with its solution.
#[derive(Debug, Clone)]
pub(crate) struct ModeSolver {
    factors: Factors,
    /// The last right-hand side solved for, and its solution; `holds`: they are this
    /// mode's (a new mode forgets them).
    b: Vec<f64>,
    x: Vec<f64>,
    holds: bool,
    /// Whether a right-hand side equal to the last one takes its solution.
    reuse: bool,
    /// The right-hand side being assembled, and the sparse solve's work vector.
    next_b: Vec<f64>,
    work: Vec<f64>,
}

impl Default for ModeSolver {
    fn default() -> Self {
        ModeSolver::from_factors(Factors::Sparse(SparseLu::default()), 0, true)
    }
}

impl ModeSolver {
    /// The factors of `a` by `path`; `active[k]`: coupling `k` (unknown `shafts + k`) is
    /// in the mode, the others have the identity row.
    pub(crate) fn factor(
        a: &Triplets,
        shafts: usize,
        active: &[bool],
        path: SolvePath,
        reuse: bool,
    ) -> Result<Self, LuFailure> {
        let lu = SparseLu::factor(a)?;
        let kept: Vec<usize> =
            (0..shafts).chain(active.iter().enumerate().filter(|(_, &on)| on).map(|(k, _)| shafts + k)).collect();
        let dense = path == SolvePath::Dense;
        let size = lu.dimension();
        let factors = match dense.then(|| DenseOperator::new(&lu, kept)) {
            // An inverse overflowing where its factors did not (next to singular) stays
            // with the factors: 0 times infinity in the product would be NaN.
            Some(operator) if operator.columns.iter().all(|s| s.is_finite()) => Factors::Dense(operator),
            _ => Factors::Sparse(lu),
        };
        Ok(ModeSolver::from_factors(factors, size, reuse))
    }

    fn from_factors(factors: Factors, size: usize, reuse: bool) -> Self {
        ModeSolver {
            factors,
            b: vec![0.0; size],
            x: vec![0.0; size],
            holds: false,
            reuse,
            next_b: vec![0.0; size],
            work: vec![0.0; size],
        }
    }

    /// Whether the dense solution operator serves this mode.
    #[cfg(test)]
    pub(crate) fn is_dense(&self) -> bool {
        matches!(self.factors, Factors::Dense(_))
    }

    /// The solution (shafts' accelerations, then couplings' torques) at inputs `u`, with
    /// `active` the couplings in the mode.
    pub(crate) fn solve(&mut self, layout: &RhsLayout, u: &[f64], active: &[bool]) -> &[f64] {
        layout.assemble(u, active, &mut self.next_b);
        // Bit for bit: a -0.0 torque is not the 0.0 one to every block downstream.
        let same = self.holds && self.b.iter().zip(&self.next_b).all(|(a, b)| a.to_bits() == b.to_bits());
        if !(same && self.reuse) {
            std::mem::swap(&mut self.b, &mut self.next_b);
            let (b, x) = (&self.b, &mut self.x);
            match &mut self.factors {
                Factors::Sparse(lu) => lu.solve(|i| b[i], &mut self.work, |i, v| x[i] = v),
                Factors::Dense(operator) => operator.solve(b, x),
            }
            self.holds = true;
        }
        &self.x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `[J F'; G 0]` of `n` shafts (inertias `1 + i % 3`) joined in a chain by gears of
    /// ratios 2 and 1/2 with efficiency 0.9 on the second term, and one coupling more that
    /// is left out (identity row).
    fn chain(n: usize) -> (Triplets, Vec<bool>) {
        let m = n;
        let mut a = Triplets::new(n + m);
        super::super::sparse::add_gear_chain(&mut a, n, 0.9, |i| 1.0 + (i % 3) as f64);
        a.add(n + m - 1, n + m - 1, 1.0);
        let mut active = vec![true; m];
        active[m - 1] = false;
        (a, active)
    }

    /// Shafts' torque inputs 0..n, couplings' accelerations n..n + m.
    fn layout(n: usize, m: usize) -> RhsLayout {
        RhsLayout::new(&(0..n).map(|i| vec![i]).collect::<Vec<_>>(), (n..n + m).collect())
    }

    /// The dense operator and the sparse LU agree to round-off on every size, with
    /// prescribed accelerations and zero torques among the inputs; the coupling left out
    /// carries exactly 0.
    #[test]
    fn dense_and_sparse_solves_agree() {
        for n in [2, 5, 12, 40] {
            let (a, active) = chain(n);
            let layout = layout(n, n);
            let u: Vec<f64> = (0..2 * n).map(|i| if i % 4 == 1 { 0.0 } else { (i as f64 * 0.37).sin() }).collect();
            let mut sparse = ModeSolver::factor(&a, n, &active, SolvePath::Sparse, true).unwrap();
            let mut dense = ModeSolver::factor(&a, n, &active, SolvePath::Dense, true).unwrap();
            assert!(dense.is_dense() && !sparse.is_dense());
            let xs = sparse.solve(&layout, &u, &active).to_vec();
            let xd = dense.solve(&layout, &u, &active).to_vec();
            let scale = xs.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for (i, (s, d)) in xs.iter().zip(&xd).enumerate() {
                assert!((s - d).abs() <= 1e-13 * scale, "n = {n}, unknown {i}: {s} vs {d}");
            }
            assert_eq!((xs[2 * n - 1], xd[2 * n - 1]), (0.0, 0.0));
        }
    }

    /// Solving the same inputs again gives the same bits whether the last solution is
    /// taken or solved for again, and new inputs are solved for.
    #[test]
    fn the_last_solution_is_taken_only_for_the_same_inputs() {
        let n = 6;
        let (a, active) = chain(n);
        let layout = layout(n, n);
        for path in [SolvePath::Sparse, SolvePath::Dense] {
            let mut reusing = ModeSolver::factor(&a, n, &active, path, true).unwrap();
            let mut fresh = ModeSolver::factor(&a, n, &active, path, false).unwrap();
            let mut u: Vec<f64> = (0..2 * n).map(|i| 1.0 + i as f64).collect();
            for step in 0..4 {
                if step == 2 {
                    u[3] = -0.0;
                }
                if step == 3 {
                    u[3] = 0.0;
                }
                let x1 = reusing.solve(&layout, &u, &active).to_vec();
                let x2 = reusing.solve(&layout, &u, &active).to_vec();
                let x3 = fresh.solve(&layout, &u, &active).to_vec();
                let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&x1), bits(&x3), "{path:?}, step {step}");
                assert_eq!(bits(&x2), bits(&x3), "{path:?}, step {step}");
            }
        }
    }
}
