//! Natural frequencies, damping ratios and mode shapes of a linear model: the eigenvalues
//! `lambda` of its (reduced) A and their eigenvectors.
//!
//! For a complex pair `lambda = -zeta w_n +- i w_n sqrt(1 - zeta^2)`: the undamped natural
//! frequency `f_n = |lambda| / (2 pi)` and the damping ratio `zeta = -Re(lambda) / |lambda|`
//! (two inertias and a shaft: `w_n = sqrt(k (J1 + J2) / (J1 J2))`). A real eigenvalue is
//! an aperiodic mode (`zeta = +-1`, time constant `-1/lambda`); an eigenvalue of zero (to
//! [`ZERO_EIGENVALUE_REL`] of the largest) is a rigid-body motion or a pure integrator.
//!
//! A mode shape is the eigenvector's angle components mapped onto every shaft of the
//! network (through [`crate::ShaftMap`], so the shafts of a locked group move together),
//! normalised to 1 on the shaft that moves most, with each shaft's phase to it.

use nalgebra::{Complex, DMatrix};

use crate::{AnalysisError, LinearModel};

/// Eigenvalues below this fraction of the largest modulus (and below 1e-9 1/s) count as zero.
pub const ZERO_EIGENVALUE_REL: f64 = 1e-9;

/// Shafts that move less than this, relative to the one that moves most, are left out of
/// a mode shape.
const SHAPE_CUTOFF: f64 = 1e-6;

/// What kind of mode an eigenvalue is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModeKind {
    /// A complex pair: a vibration.
    Oscillatory,
    /// A real eigenvalue: an aperiodic decay (or growth).
    Aperiodic,
    /// Zero: a rigid-body motion or a pure integrator.
    Zero,
}

/// One shaft's part in a mode shape.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeEntry {
    /// The shaft's short name (its first flange).
    pub shaft: String,
    /// Its amplitude relative to the shaft that moves most (0..1).
    pub amplitude: f64,
    /// Its phase relative to that shaft (degrees, -180..180): near 0 in phase, near 180
    /// in antiphase.
    pub phase_deg: f64,
}

/// One mode of a linear model.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// The eigenvalue (1/s); of a complex pair, the one with positive imaginary part.
    pub eigenvalue: Complex<f64>,
    /// What kind of mode it is.
    pub kind: ModeKind,
    /// Undamped natural frequency `|lambda| / (2 pi)` (Hz).
    pub frequency_hz: f64,
    /// Damped frequency `Im(lambda) / (2 pi)` (Hz).
    pub damped_frequency_hz: f64,
    /// `-Re(lambda) / |lambda|`; 0 for a zero eigenvalue.
    pub damping_ratio: f64,
    /// The shafts that move, largest first; empty if the mode moves no shaft.
    pub shape: Vec<ShapeEntry>,
    /// The same by group of coupled shafts (the reduced angle states, named after the
    /// group's first shaft: a locked clutch and a gear train move as one), largest first.
    pub group_shape: Vec<ShapeEntry>,
    /// The state with the largest component in the eigenvector (scaled by the state's
    /// operating-point magnitude is not attempted: units differ), for modes that move no
    /// shaft.
    pub dominant_state: String,
}

/// The modes of `model`, by increasing natural frequency (zero eigenvalues first).
pub fn modes(model: &LinearModel) -> Result<Vec<Mode>, AnalysisError> {
    let n = model.a.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    let Eigen { values, vectors } = eigen(&model.a)?;
    let largest = values.iter().fold(0.0f64, |a, v| a.max(v.norm()));
    let zero = (ZERO_EIGENVALUE_REL * largest).max(1e-9);
    let mut modes = Vec::new();
    for (k, &lambda) in values.iter().enumerate() {
        let modulus = lambda.norm();
        let kind = if modulus <= zero {
            ModeKind::Zero
        } else if lambda.im.abs() <= 1e-9 * modulus {
            ModeKind::Aperiodic
        } else {
            ModeKind::Oscillatory
        };
        // One of each complex pair.
        if kind == ModeKind::Oscillatory && lambda.im < 0.0 {
            continue;
        }
        let v = vectors.column(k);
        let vector: Vec<Complex<f64>> = v.iter().copied().collect();
        let shape = shape(model, &vector);
        let group_shape = group_shape(model, &vector);
        let dominant = (0..n).max_by(|&i, &j| v[i].norm().total_cmp(&v[j].norm())).unwrap_or(0);
        let (frequency_hz, damping_ratio) = match kind {
            ModeKind::Zero => (0.0, 0.0),
            _ => (modulus / std::f64::consts::TAU, -lambda.re / modulus),
        };
        modes.push(Mode {
            eigenvalue: if kind == ModeKind::Oscillatory { lambda } else { Complex::new(lambda.re, 0.0) },
            kind,
            frequency_hz,
            damped_frequency_hz: if kind == ModeKind::Oscillatory { lambda.im / std::f64::consts::TAU } else { 0.0 },
            damping_ratio,
            shape,
            group_shape,
            dominant_state: model.states[dominant].name.clone(),
        });
    }
    modes.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    Ok(modes)
}

/// Eigenvalues and eigenvectors of a real square matrix.
pub(crate) struct Eigen {
    /// The eigenvalues.
    pub(crate) values: Vec<Complex<f64>>,
    /// The eigenvectors, column k for eigenvalue k.
    pub(crate) vectors: DMatrix<Complex<f64>>,
}

/// Eigenvalues and eigenvectors (columns) of a real square matrix, by faer.
pub(crate) fn eigen(a: &DMatrix<f64>) -> Result<Eigen, AnalysisError> {
    let n = a.nrows();
    let fa = faer::Mat::<f64>::from_fn(n, n, |i, j| a[(i, j)]);
    let evd = fa.eigen().map_err(|_| AnalysisError::Eigen)?;
    let s = evd.S();
    let u = evd.U();
    let values: Vec<Complex<f64>> = (0..n).map(|i| Complex::new(s[i].re, s[i].im)).collect();
    let vectors = DMatrix::from_fn(n, n, |i, j| Complex::new(u[(i, j)].re, u[(i, j)].im));
    if values.iter().any(|v| !v.re.is_finite() || !v.im.is_finite()) {
        return Err(AnalysisError::Eigen);
    }
    Ok(Eigen { values, vectors })
}

/// The eigenvector `v`'s angle components on every shaft, normalised.
fn shape(model: &LinearModel, v: &[Complex<f64>]) -> Vec<ShapeEntry> {
    let map = &model.shafts;
    let n_shafts = map.names.len();
    let mut phi = vec![Complex::new(0.0, 0.0); n_shafts];
    for (s, p) in phi.iter_mut().enumerate() {
        for (g, &state) in map.angle_states.iter().enumerate() {
            *p += v[state] * map.basis[(s, g)];
        }
    }
    // Shafts without inertia (a gear's massless side) move with their neighbours: listed
    // like the others.
    let Some(reference) = (0..n_shafts).max_by(|&i, &j| phi[i].norm().total_cmp(&phi[j].norm())) else {
        return Vec::new();
    };
    let peak = phi[reference];
    let total: f64 = v.iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt();
    if peak.norm() <= SHAPE_CUTOFF * total {
        return Vec::new();
    }
    let mut entries: Vec<ShapeEntry> = (0..n_shafts)
        .filter(|&s| phi[s].norm() > SHAPE_CUTOFF * peak.norm())
        .map(|s| {
            let r = phi[s] / peak;
            ShapeEntry { shaft: map.names[s].clone(), amplitude: r.norm(), phase_deg: r.arg().to_degrees() }
        })
        .collect();
    entries.sort_by(|a, b| b.amplitude.total_cmp(&a.amplitude));
    entries
}

/// The eigenvector `v`'s group angle components, normalised like [`shape`].
fn group_shape(model: &LinearModel, v: &[Complex<f64>]) -> Vec<ShapeEntry> {
    let map = &model.shafts;
    let phi: Vec<Complex<f64>> = map.angle_states.iter().map(|&k| v[k]).collect();
    let Some(reference) = (0..phi.len()).max_by(|&i, &j| phi[i].norm().total_cmp(&phi[j].norm())) else {
        return Vec::new();
    };
    let peak = phi[reference];
    let total: f64 = v.iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt();
    if peak.norm() <= SHAPE_CUTOFF * total {
        return Vec::new();
    }
    let mut entries: Vec<ShapeEntry> = (0..phi.len())
        .filter(|&g| phi[g].norm() > SHAPE_CUTOFF * peak.norm())
        .map(|g| {
            let r = phi[g] / peak;
            let name = &model.states[map.angle_states[g]].name;
            let shaft = name.strip_prefix("phi[").and_then(|n| n.strip_suffix(']')).unwrap_or(name);
            ShapeEntry { shaft: shaft.to_string(), amplitude: r.norm(), phase_deg: r.arg().to_degrees() }
        })
        .collect();
    entries.sort_by(|a, b| b.amplitude.total_cmp(&a.amplitude));
    entries
}
