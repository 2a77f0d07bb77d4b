//! A number with an optional dimension, as model parameters evaluate to.

use crate::dim::Dim;

/// A value in SI units. `dim` is `None` for a plain number written without units in a
/// model file: it is taken as SI in whatever dimension the parameter declares. Literal
/// numbers inside expressions are dimensionless (`Some(DIMENSIONLESS)`), so `2*Jm` keeps
/// the dimension of `Jm`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantity {
    /// The magnitude in SI units (`800 rpm` holds 83.78 rad/s).
    pub value: f64,
    /// The dimension; `None` for a plain number of unknown dimension (see above).
    pub dim: Option<Dim>,
}

impl Quantity {
    /// A value of a known dimension, `value` already in SI.
    pub fn new(value: f64, dim: Dim) -> Self {
        Quantity { value, dim: Some(dim) }
    }
    /// A plain SI number of unspecified dimension.
    pub fn plain(value: f64) -> Self {
        Quantity { value, dim: None }
    }
    /// A number known to be dimensionless (a literal in an expression, a ratio).
    pub fn dimensionless(value: f64) -> Self {
        Quantity { value, dim: Some(Dim::DIMENSIONLESS) }
    }
    /// Whether this value may stand where `expected` is declared: true unless both
    /// dimensions are known and differ (a plain value, or no declared dimension, fits).
    pub fn fits(&self, expected: Option<Dim>) -> bool {
        match (self.dim, expected) {
            (Some(d), Some(e)) => d == e,
            _ => true,
        }
    }
}
