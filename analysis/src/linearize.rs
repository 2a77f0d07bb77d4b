//! A model linearised about its simulated state at a time, in the mode it is in then:
//!
//! ```text
//!   dz/dt = A z + B u,   y = C z + D u       (deviations from the operating point)
//! ```
//!
//! `A = df/dx`, `B = df/du`, `C = dy/dx`, `D = dy/du` by central differences of the
//! model's own right-hand side ([`blocksim_engine::compile::Probe`]) with every block's
//! mode, discrete state and held sample frozen: a hybrid model is smooth within a mode, and
//! the linearisation is that mode's. Algebraic states are eliminated,
//! `A = f_x - f_a g_a^-1 g_x` (and likewise B, C, D) with `g` their residuals.
//!
//! **Independent states.** The rotational network keeps the angle and speed of every
//! shaft, and an engaged coupling (a locked clutch, a gear mesh) ties them with a row of
//! `G w = 0` (ARCHITECTURE.md, "Rigid couplings"). The constrained directions are not
//! states of the mode: with `N` a basis of the null space of the engaged rows,
//! `phi = phi_0 + N q`, `w = N v`, and the reduced model is `A_r = S A T` with
//! `T = diag(N, N, I)` and `S` the rows of the representative shafts (`S T = I`; the
//! accelerations satisfy `G dw/dt = 0`, so `A T` stays in the range of `T`). `N` is the
//! reduced row echelon basis that keeps the first shaft of each group of coupled shafts:
//! its reduced states are that shaft's angle and speed in rad and rad/s, and the others
//! follow with the ratios of the couplings. A locked two-inertia clutch is then one speed
//! state, not two with a singular A.
//!
//! **Inputs.** `block.port` names an output (perturbed after its block computes it, so
//! every reader sees it: `engine_torque.out`) or an input (perturbed as that block alone
//! reads it: `clutch.normal_force`). Outputs name block outputs.

use blocksim_engine::compile::{Perturbation, Probe};
use blocksim_engine::error::suggestion;
use blocksim_engine::{Dim, RunControl, Simulation, Sink, System};
use nalgebra::DMatrix;

use crate::AnalysisError;

/// Relative step of the central differences: `h = FD_STEP_REL * max(|v|, 1)` in the
/// value's SI unit. A mode's right-hand side is mostly linear in the states (its
/// truncation error vanishes) and smooth otherwise; at 1e-6 the round-off error is some
/// 1e-10 of the entries.
const FD_STEP_REL: f64 = 1e-6;

/// Rows of the engaged couplings whose remaining entries are below this, relative to the
/// row's largest, are combinations of the others (redundant, as the network treats them).
const REDUNDANT_ROW_TOLERANCE: f64 = 1e-10;

/// What [`linearize`] is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearizeSpec {
    /// Time of the operating point (s): the model is simulated from its start to there.
    pub time_s: f64,
    /// Input signals, `block.port` (an output or an input port).
    pub inputs: Vec<String>,
    /// Output signals, `block.port` (outputs).
    pub outputs: Vec<String>,
}

impl LinearizeSpec {
    /// At `time_s`, without inputs or outputs (A only: enough for [`crate::modes`]).
    pub fn at(time_s: f64) -> Self {
        LinearizeSpec { time_s, inputs: Vec::new(), outputs: Vec::new() }
    }
}

/// Whether a signal is a block's output or one of its inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignalKind {
    /// An output: as an input of the linear model, every reader sees the perturbation.
    Output,
    /// An input port: only its block sees the perturbation.
    Input,
}

/// An input or output of the linear model.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// `block.port`.
    pub name: String,
    /// Its SI unit (`N*m`, `1` for a dimensionless signal, empty if the port declares none).
    pub unit: String,
    /// Output or input port.
    pub kind: SignalKind,
    /// Block index in the system.
    pub block: usize,
    /// Port index among the block's outputs or inputs.
    pub port: usize,
}

/// A state of the linear model.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// `phi[shaft]`, `w[shaft]` for a shaft group (named after its first flange), else
    /// `block.state`.
    pub name: String,
    /// Its SI unit (`rad`, `rad/s`), empty where the engine does not know it.
    pub unit: String,
    /// The block that owns it (`rotational_network` for shafts).
    pub block: String,
    /// For a shaft group: every shaft that moves with it and its ratio; else empty.
    pub description: String,
}

/// How the reduced angle states move every shaft of the network: the angle of shaft `i`
/// is `sum_k basis[(i, k)] z[angle_states[k]]` (the speeds likewise with `speed_states`).
#[derive(Debug, Clone, PartialEq)]
pub struct ShaftMap {
    /// Each shaft's short name (its first flange).
    pub names: Vec<String>,
    /// Each shaft's flanges, as `blocksim check` lists them.
    pub labels: Vec<String>,
    /// The inertia on each shaft (kg m^2).
    pub inertias_kg_m2: Vec<f64>,
    /// Reduced state index of each group's angle.
    pub angle_states: Vec<usize>,
    /// Reduced state index of each group's speed.
    pub speed_states: Vec<usize>,
    /// n_shafts x n_groups: the null space basis of the engaged rows.
    pub basis: DMatrix<f64>,
}

/// A model linearised at one time in one mode.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearModel {
    /// Time of the operating point (s).
    pub time_s: f64,
    /// The independent states.
    pub states: Vec<State>,
    /// The inputs, in the order asked for.
    pub inputs: Vec<Signal>,
    /// The outputs, in the order asked for.
    pub outputs: Vec<Signal>,
    /// n x n.
    pub a: DMatrix<f64>,
    /// n x inputs.
    pub b: DMatrix<f64>,
    /// outputs x n.
    pub c: DMatrix<f64>,
    /// outputs x inputs.
    pub d: DMatrix<f64>,
    /// The states at the operating point.
    pub x0: Vec<f64>,
    /// Their derivatives there (zero at an equilibrium): the linear model of the deviations
    /// from the trajectory through the operating point is `dz/dt = dx0 + A z + B u`.
    pub dx0: Vec<f64>,
    /// The inputs at the operating point.
    pub u0: Vec<f64>,
    /// The outputs at the operating point.
    pub y0: Vec<f64>,
    /// The shafts and how the reduced states move them.
    pub shafts: ShaftMap,
    /// The couplings engaged at the operating point (`clutch lock-up`).
    pub engaged: Vec<String>,
}

/// `block.port` of `system`: an output, or (with `allow_input`) an input port; internal
/// ports are not signals. An unknown name is an error with a suggestion.
pub fn resolve_signal(system: &System, name: &str, allow_input: bool) -> Result<Signal, AnalysisError> {
    let info = system.blocks_info();
    let Some((block_name, port_name)) = name.rsplit_once('.') else {
        return Err(AnalysisError::UnknownSignal {
            message: format!("`{name}` is not a signal: expected block.port"),
            help: Some("name a port as the model's connections do, e.g. engine.speed".into()),
        });
    };
    let model_blocks = || info.iter().filter(|b| b.name != blocksim_engine::compile::NETWORK_BLOCK);
    let Some(b) = model_blocks().position(|b| b.name == block_name) else {
        return Err(AnalysisError::UnknownSignal {
            message: format!("no block named `{block_name}` (in `{name}`)"),
            help: suggestion(block_name, model_blocks().map(|b| b.name.as_str())),
        });
    };
    // `position` counted model blocks only; they come before the network, so it is the index.
    let bi = &info[b];
    let unit = |dim: Option<Dim>| dim.map(Dim::si_unit).unwrap_or_default();
    if let Some(p) = bi.ports.outputs.iter().position(|p| p.name == port_name && p.is_connectable()) {
        if allow_input && bi.ports.inputs.iter().any(|q| q.name == port_name && q.is_connectable()) {
            return Err(AnalysisError::UnknownSignal {
                message: format!("`{name}` is both an input and an output of `{block_name}`"),
                help: Some("perturb the signal that drives the input instead (its block.port)".into()),
            });
        }
        return Ok(Signal {
            name: name.to_string(),
            unit: unit(bi.ports.outputs[p].dim),
            kind: SignalKind::Output,
            block: b,
            port: p,
        });
    }
    let input = bi.ports.inputs.iter().position(|p| p.name == port_name && p.is_connectable());
    match input {
        Some(p) if allow_input => Ok(Signal {
            name: name.to_string(),
            unit: unit(bi.ports.inputs[p].dim),
            kind: SignalKind::Input,
            block: b,
            port: p,
        }),
        Some(_) => Err(AnalysisError::UnknownSignal {
            message: format!("`{name}` is an input; an output of the linear model is a block output"),
            help: Some("name the output that drives it".into()),
        }),
        None => {
            let mut ports: Vec<&str> =
                bi.ports.outputs.iter().filter(|p| p.is_connectable()).map(|p| p.name.as_str()).collect();
            if allow_input {
                ports.extend(bi.ports.inputs.iter().filter(|p| p.is_connectable()).map(|p| p.name.as_str()));
            }
            let help = suggestion(port_name, ports.iter().copied())
                .or_else(|| Some(format!("`{block_name}` has {}", ports.join(", "))));
            Err(AnalysisError::UnknownSignal {
                message: format!("`{block_name}` has no {} `{port_name}`", if allow_input { "port" } else { "output" }),
                help,
            })
        }
    }
}

/// Simulate `sim` from its start to `spec.time_s` and linearise it there, in the mode it
/// is in (see the module docs). The stop time is moved out to the operating point if it
/// lies beyond.
pub fn linearize(sim: &mut Simulation, spec: &LinearizeSpec) -> Result<LinearModel, AnalysisError> {
    let t = spec.time_s;
    let start = sim.spec().start_time_s;
    if !t.is_finite() || t < start {
        return Err(AnalysisError::BadTime { time_s: t, why: format!("expected a finite time from {start} s on") });
    }
    let inputs = spec.inputs.iter().map(|n| resolve_signal(sim.system(), n, true)).collect::<Result<Vec<_>, _>>()?;
    let outputs = spec.outputs.iter().map(|n| resolve_signal(sim.system(), n, false)).collect::<Result<Vec<_>, _>>()?;
    if t > sim.spec().stop_time_s {
        sim.set_stop_time(t).map_err(|e| AnalysisError::BadTime { time_s: t, why: e.message.clone() })?;
    }
    let perturbations: Vec<Perturbation> = inputs
        .iter()
        .map(|s| match s.kind {
            SignalKind::Output => Perturbation::Output { block: s.block, port: s.port },
            SignalKind::Input => Perturbation::Input { block: s.block, port: s.port },
        })
        .collect();
    let mut sinks: [&mut dyn Sink; 0] = [];
    let mut run = sim.start(&mut sinks, RunControl::default());
    run.advance_to(t);
    let failure = run.error().map(|e| e.to_string());
    let reached = run.time();
    let x = run.states().to_vec();
    let probe = run.system().probe(&perturbations);
    drop(run.finish());
    if let Some(why) = failure {
        return Err(AnalysisError::Run(why));
    }
    linearize_probe(probe, reached, x, inputs, outputs)
}

/// Linearise `probe` (made with one perturbation per input, in order) about `(t, x)`.
pub fn linearize_probe(
    mut probe: Probe,
    t: f64,
    mut x: Vec<f64>,
    inputs: Vec<Signal>,
    outputs: Vec<Signal>,
) -> Result<LinearModel, AnalysisError> {
    let n = x.len();
    let (m, p) = (inputs.len(), outputs.len());
    let algebraic = probe.system().algebraic().to_vec();
    if algebraic.iter().any(|&a| a) {
        probe
            .make_consistent(t, &mut x)
            .map_err(|f| AnalysisError::Algebraic(format!("{} (residual {:e})", f.description, f.residual)))?;
    }
    let evaluate = |probe: &mut Probe, x: &[f64], deltas: &[f64], dx: &mut [f64], y: &mut [f64]| {
        probe.evaluate(t, x, deltas, dx).map_err(|e| AnalysisError::Evaluation { time_s: t, message: e.message })?;
        for (k, o) in outputs.iter().enumerate() {
            y[k] = probe.output(o.block, o.port);
        }
        Ok::<(), AnalysisError>(())
    };
    let zero = vec![0.0; m];
    let mut f0 = vec![0.0; n];
    let mut y0 = vec![0.0; p];
    evaluate(&mut probe, &x, &zero, &mut f0, &mut y0)?;
    let u0: Vec<f64> = inputs
        .iter()
        .map(|s| match s.kind {
            SignalKind::Output => probe.output(s.block, s.port),
            SignalKind::Input => probe.input(s.block, s.port),
        })
        .collect();
    let engaged = probe.system().engaged_constraints();
    let shafts = probe.system().shafts();
    let dims = probe.system().state_dims();
    let names = state_names(probe.system());

    // Full Jacobians by central differences.
    let (mut fa, mut fb, mut ya, mut yb) = (vec![0.0; n], vec![0.0; n], vec![0.0; p], vec![0.0; p]);
    let mut a_full = DMatrix::zeros(n, n);
    let mut c_full = DMatrix::zeros(p, n);
    let mut xp = x.clone();
    for j in 0..n {
        let h = FD_STEP_REL * x[j].abs().max(1.0);
        xp[j] = x[j] + h;
        evaluate(&mut probe, &xp, &zero, &mut fa, &mut ya)?;
        xp[j] = x[j] - h;
        evaluate(&mut probe, &xp, &zero, &mut fb, &mut yb)?;
        xp[j] = x[j];
        for i in 0..n {
            a_full[(i, j)] = (fa[i] - fb[i]) / (2.0 * h);
        }
        for i in 0..p {
            c_full[(i, j)] = (ya[i] - yb[i]) / (2.0 * h);
        }
    }
    let mut b_full = DMatrix::zeros(n, m);
    let mut d_full = DMatrix::zeros(p, m);
    let mut du = zero.clone();
    for j in 0..m {
        let h = FD_STEP_REL * u0[j].abs().max(1.0);
        du[j] = h;
        evaluate(&mut probe, &x, &du, &mut fa, &mut ya)?;
        du[j] = -h;
        evaluate(&mut probe, &x, &du, &mut fb, &mut yb)?;
        du[j] = 0.0;
        for i in 0..n {
            b_full[(i, j)] = (fa[i] - fb[i]) / (2.0 * h);
        }
        for i in 0..p {
            d_full[(i, j)] = (ya[i] - yb[i]) / (2.0 * h);
        }
    }
    // Leave the probe at the operating point.
    evaluate(&mut probe, &x, &zero, &mut f0, &mut y0)?;

    // Algebraic states eliminated: the differential ones remain, in order.
    let diff: Vec<usize> = (0..n).filter(|&i| !algebraic[i]).collect();
    let alg: Vec<usize> = (0..n).filter(|&i| algebraic[i]).collect();
    let full = Matrices { a: a_full, b: b_full, c: c_full, d: d_full };
    let Matrices { a: a_d, b: b_d, c: c_d, d: d_d } = eliminate_algebraic(&full, &diff, &alg)?;

    // The reduction onto the independent shaft directions.
    let position = |i: usize| diff.iter().position(|&d| d == i);
    let n_shafts = shafts.len();
    let mut g = DMatrix::zeros(engaged.len(), n_shafts);
    for (r, row) in engaged.iter().enumerate() {
        for term in &row.terms {
            g[(r, term.shaft)] += term.coefficient;
        }
    }
    let (basis, free) = null_space_keeping_first(&g);
    let groups = free.len();
    let short: Vec<String> =
        shafts.iter().map(|s| s.label.split(" = ").next().unwrap_or(&s.label).to_string()).collect();
    // Columns of T and rows of S, in the order of the differential states: each network
    // angle (speed) state of a representative shaft becomes its group's angle (speed).
    let nd = diff.len();
    let mut t_cols: Vec<Vec<(usize, f64)>> = Vec::new();
    let mut s_rows: Vec<usize> = Vec::new();
    let mut states = Vec::new();
    let mut angle_states = vec![0; groups];
    let mut speed_states = vec![0; groups];
    let angle_of: Vec<Option<usize>> = shafts.iter().map(|s| position(s.angle_state)).collect();
    let speed_of: Vec<Option<usize>> = shafts.iter().map(|s| position(s.speed_state)).collect();
    let info = probe.system().blocks_info();
    for (k, &i) in diff.iter().enumerate() {
        let shaft_angle = shafts.iter().position(|s| s.angle_state == i);
        let shaft_speed = shafts.iter().position(|s| s.speed_state == i);
        let (shaft, is_angle) = match (shaft_angle, shaft_speed) {
            (Some(s), _) => (s, true),
            (_, Some(s)) => (s, false),
            _ => {
                t_cols.push(vec![(k, 1.0)]);
                s_rows.push(k);
                let owner = info.iter().find(|b| b.states.contains(&i)).map_or("?", |b| b.name.as_str());
                states.push(State {
                    name: names[i].clone(),
                    unit: dims[i].map(Dim::si_unit).unwrap_or_default(),
                    block: owner.to_string(),
                    description: String::new(),
                });
                continue;
            }
        };
        let Some(group) = free.iter().position(|&f| f == shaft) else { continue };
        let of = if is_angle { &angle_of } else { &speed_of };
        let col: Vec<(usize, f64)> = (0..n_shafts)
            .filter(|&s| basis[(s, group)] != 0.0)
            .filter_map(|s| Some((of[s]?, basis[(s, group)])))
            .collect();
        let members: Vec<String> = (0..n_shafts)
            .filter(|&s| basis[(s, group)] != 0.0 && s != shaft)
            .map(|s| format!("{} x {}", short[s], fmt_ratio(basis[(s, group)])))
            .collect();
        if is_angle {
            angle_states[group] = states.len();
        } else {
            speed_states[group] = states.len();
        }
        t_cols.push(col);
        s_rows.push(k);
        states.push(State {
            name: format!("{}[{}]", if is_angle { "phi" } else { "w" }, short[shaft]),
            unit: if is_angle { "rad".into() } else { "rad/s".into() },
            block: blocksim_engine::compile::NETWORK_BLOCK.into(),
            description: if members.is_empty() { String::new() } else { format!("with {}", members.join(", ")) },
        });
    }
    let nr = states.len();
    let mut t_mat = DMatrix::zeros(nd, nr);
    for (c, col) in t_cols.iter().enumerate() {
        for &(r, v) in col {
            t_mat[(r, c)] = v;
        }
    }
    let mut s_mat = DMatrix::zeros(nr, nd);
    for (r, &k) in s_rows.iter().enumerate() {
        s_mat[(r, k)] = 1.0;
    }
    let a = &s_mat * &a_d * &t_mat;
    let b = &s_mat * &b_d;
    let c = &c_d * &t_mat;
    let xd: Vec<f64> = diff.iter().map(|&i| x[i]).collect();
    let x0: Vec<f64> = s_rows.iter().map(|&k| xd[k]).collect();
    let dx0: Vec<f64> = s_rows.iter().map(|&k| f0[diff[k]]).collect();
    Ok(LinearModel {
        time_s: t,
        states,
        inputs,
        outputs,
        a,
        b,
        c,
        d: d_d,
        x0,
        dx0,
        u0,
        y0,
        shafts: ShaftMap {
            names: short,
            labels: shafts.iter().map(|s| s.label.clone()).collect(),
            inertias_kg_m2: shafts.iter().map(|s| s.inertia_kg_m2).collect(),
            angle_states,
            speed_states,
            basis,
        },
        engaged: engaged.iter().map(|r| r.label.clone()).collect(),
    })
}

/// `1`, `2.393`, `-0.5`: a ratio as short as it is exact to 1e-12.
fn fmt_ratio(v: f64) -> String {
    let s = format!("{v:.12}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// `block.state` for every state; the network's as `phi[label]`, `w[label]` by shaft.
fn state_names(system: &System) -> Vec<String> {
    let mut names = vec![String::new(); system.n_states()];
    for b in system.blocks_info() {
        for (k, i) in b.states.clone().enumerate() {
            let state = b.state_names.get(k).map_or("x", String::as_str);
            names[i] = format!("{}.{state}", b.name);
        }
    }
    names
}

/// The four matrices of a linear model.
struct Matrices {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
}

/// A, B, C, D on the differential states `diff`, the algebraic ones `alg` eliminated
/// through their residual rows: `A = A_dd - A_da A_aa^-1 A_ad` and so on.
fn eliminate_algebraic(m: &Matrices, diff: &[usize], alg: &[usize]) -> Result<Matrices, AnalysisError> {
    let Matrices { a, b, c, d } = m;
    let pick = |m: &DMatrix<f64>, rows: &[usize], cols: &[usize]| {
        DMatrix::from_fn(rows.len(), cols.len(), |i, j| m[(rows[i], cols[j])])
    };
    let all_rows = |m: &DMatrix<f64>| (0..m.nrows()).collect::<Vec<usize>>();
    let all_cols = |m: &DMatrix<f64>| (0..m.ncols()).collect::<Vec<usize>>();
    let a_dd = pick(a, diff, diff);
    let b_d = pick(b, diff, &all_cols(b));
    let c_d = pick(c, &all_rows(c), diff);
    if alg.is_empty() {
        return Ok(Matrices { a: a_dd, b: b_d, c: c_d, d: d.clone() });
    }
    let a_aa = pick(a, alg, alg);
    let Some(inv) = a_aa.clone().lu().try_inverse() else {
        return Err(AnalysisError::Algebraic("the residuals' Jacobian in the algebraic states is singular".into()));
    };
    let a_da = pick(a, diff, alg);
    let a_ad = pick(a, alg, diff);
    let b_a = pick(b, alg, &all_cols(b));
    let c_a = pick(c, &all_rows(c), alg);
    let a_r = &a_dd - &a_da * &inv * &a_ad;
    let b_r = &b_d - &a_da * &inv * &b_a;
    let c_r = &c_d - &c_a * &inv * &a_ad;
    let d_r = d - &c_a * &inv * &b_a;
    Ok(Matrices { a: a_r, b: b_r, c: c_r, d: d_r })
}

/// A basis of the null space of `g` (rows: engaged couplings, columns: shafts) in
/// reduced row echelon form with the pivots taken as far right as the rows allow, so the
/// free columns are the first shaft of each group of coupled shafts: column `k` of the
/// basis is 1 on free shaft `free[k]`, 0 on the other free shafts, and the coupling
/// ratios on the shafts that follow it. Redundant rows are skipped.
pub(crate) fn null_space_keeping_first(g: &DMatrix<f64>) -> (DMatrix<f64>, Vec<usize>) {
    let n = g.ncols();
    let mut rows: Vec<(usize, Vec<f64>)> = Vec::new();
    for r in 0..g.nrows() {
        let mut row: Vec<f64> = g.row(r).iter().copied().collect();
        let scale = row.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for (p, brow) in &rows {
            let f = row[*p];
            if f != 0.0 {
                row.iter_mut().zip(brow).for_each(|(x, y)| *x -= f * y);
            }
        }
        let largest = row.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if largest <= REDUNDANT_ROW_TOLERANCE * scale.max(1.0) {
            continue;
        }
        // The rightmost entry not much smaller than the largest: a stable pivot that
        // leaves the earlier shafts free.
        let Some(p) = (0..n).rev().find(|&j| row[j].abs() >= 0.1 * largest) else { continue };
        let lead = row[p];
        row.iter_mut().for_each(|v| *v /= lead);
        row[p] = 1.0;
        for (_, brow) in rows.iter_mut() {
            let f = brow[p];
            if f != 0.0 {
                brow.iter_mut().zip(&row).for_each(|(x, y)| *x -= f * y);
                brow[p] = 0.0;
            }
        }
        rows.push((p, row));
    }
    let pivots: Vec<usize> = rows.iter().map(|(p, _)| *p).collect();
    let free: Vec<usize> = (0..n).filter(|j| !pivots.contains(j)).collect();
    let mut basis = DMatrix::zeros(n, free.len());
    for (k, &f) in free.iter().enumerate() {
        basis[(f, k)] = 1.0;
        for (p, row) in &rows {
            let v = -row[f];
            if v.abs() > 1e-14 {
                basis[(*p, k)] = v;
            }
        }
    }
    (basis, free)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_null_space_keeps_the_first_shaft_of_a_gear_train() {
        // w0 = w1 (a locked clutch), w1 = 2.5 w2 (a gear); shaft 3 free.
        let g = DMatrix::from_row_slice(2, 4, &[1.0, -1.0, 0.0, 0.0, 0.0, 1.0, -2.5, 0.0]);
        let (basis, free) = null_space_keeping_first(&g);
        assert_eq!(free, vec![0, 3]);
        assert!((&g * &basis).abs().max() < 1e-15);
        assert_eq!(basis.column(0).iter().copied().collect::<Vec<_>>(), vec![1.0, 1.0, 0.4, 0.0]);
        assert_eq!(basis.column(1).iter().copied().collect::<Vec<_>>(), vec![0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn a_redundant_row_is_skipped() {
        let g = DMatrix::from_row_slice(2, 2, &[1.0, -1.0, 2.0, -2.0]);
        let (basis, free) = null_space_keeping_first(&g);
        assert_eq!(free, vec![0]);
        assert_eq!(basis.column(0).iter().copied().collect::<Vec<_>>(), vec![1.0, 1.0]);
    }
}
