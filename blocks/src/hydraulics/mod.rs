//! Hydraulic blocks: volumes (pressure states), restrictions (orifices, leakage, spool
//! ports), spools and pistons, solenoids, sources, and the lumped clutch actuator of seed 000.
//! Pressures in Pa, flows in m^3/s.
//!
//! The blocks are causal: a volume turns the flows into it into a pressure (a state), a
//! restriction turns two pressures into a flow, a piston turns pressures into a position
//! and a velocity. A circuit is therefore a loop-free signal graph whose states are the
//! volume pressures and the piston motions. Pressures are all absolute or all gauge, as
//! the model chooses; the defaults (tank at 1 bar, vapour pressure 0 Pa) assume absolute.

use blocksim_engine::{BlockType, Bound, BuildCtx, Dim, ModelError, ParamKind, ParamSpec};

pub mod end_stops;
pub mod hydraulic_clutch_actuator;
pub mod hydraulic_volume;
pub mod leakage;
pub mod orifice;
pub mod piston;
pub mod pressure_source;
pub mod solenoid;
pub mod spool_port;
pub mod tank;

/// The hydraulic block types, in reference order.
pub const TYPES: &[BlockType] = &[
    pressure_source::TYPE,
    tank::TYPE,
    hydraulic_volume::TYPE,
    orifice::TYPE,
    leakage::TYPE,
    spool_port::TYPE,
    piston::TYPE,
    solenoid::TYPE,
    hydraulic_clutch_actuator::TYPE,
];

/// Most like ports a block may have (flow inputs of a volume, pressure areas of a piston):
/// a bound on what a model can make the library allocate.
pub(crate) const MAX_LIKE_PORTS: i64 = 256;

/// Turbulent orifice law with a laminar region, seed 002 eq. 3.5:
/// q = k sign(dp) sqrt(|dp|) for |dp| >= p_t, q = k dp / sqrt(p_t) below, with
/// k = Cd A sqrt(2/rho). Returns (q, dq/d(dp)).
///
/// The square root has an infinite slope at dp = 0, which Newton iterations of implicit
/// solvers cannot use; the linear region keeps the slope at k / sqrt(p_t) and meets the
/// turbulent law in value at |dp| = p_t.
pub(crate) fn orifice_flow(dp: f64, k: f64, transition_pa: f64) -> (f64, f64) {
    let magnitude = dp.abs();
    if magnitude >= transition_pa {
        let root = magnitude.sqrt();
        (k * root * dp.signum(), 0.5 * k / root)
    } else {
        let slope = k / transition_pa.sqrt();
        (slope * dp, slope)
    }
}

/// Flow coefficient k = Cd A sqrt(2/rho) of [`orifice_flow`].
pub(crate) fn flow_coefficient(discharge_coefficient: f64, area_m2: f64, density_kg_m3: f64) -> f64 {
    discharge_coefficient * area_m2 * (2.0 / density_kg_m3).sqrt()
}

/// The common fluid and restriction parameters of the orifice-type blocks.
pub(crate) struct Fluid {
    pub discharge_coefficient: f64,
    pub density_kg_m3: f64,
    pub transition_pa: f64,
}

impl Fluid {
    pub(crate) fn from_ctx(ctx: &BuildCtx) -> Result<Self, ModelError> {
        Ok(Fluid {
            discharge_coefficient: ctx.scalar("discharge_coefficient")?,
            density_kg_m3: ctx.scalar("density")?,
            transition_pa: ctx.scalar("transition_pressure")?,
        })
    }
}

/// The fluid parameters of every orifice-type block, documented alike.
pub(crate) const DISCHARGE_COEFFICIENT: ParamSpec = ParamSpec::optional(
    "discharge_coefficient",
    ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
    "0.7",
    "Cd (seed 000 Table 1: 0.7)",
)
.bounded(Bound::Positive);
pub(crate) const DENSITY: ParamSpec = ParamSpec::optional(
    "density",
    ParamKind::Scalar(Some(Dim::DENSITY)),
    "813.79 kg/m^3",
    "fluid density rho (seed 000 Table 1)",
)
.bounded(Bound::Positive);
pub(crate) const TRANSITION_PRESSURE: ParamSpec = ParamSpec::optional(
    "transition_pressure",
    ParamKind::Scalar(Some(Dim::PRESSURE)),
    "0.01 bar",
    "p_t: for |dp| < p_t the flow is linear in dp (laminar region)",
)
.bounded(Bound::Positive);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orifice_law_turbulent_and_laminar() {
        let k = flow_coefficient(0.7, 3.4076e-6, 813.79);
        assert!((k - 0.7 * 3.4076e-6 * (2.0f64 / 813.79).sqrt()).abs() < 1e-20);
        let (q, dq) = orifice_flow(4e5, k, 1e3);
        assert!((q - k * 4e5f64.sqrt()).abs() < 1e-15);
        assert!((dq - k / (2.0 * 4e5f64.sqrt())).abs() < 1e-18);
        let (q, _) = orifice_flow(-4e5, k, 1e3);
        assert!((q + k * 4e5f64.sqrt()).abs() < 1e-15, "antisymmetric");
        // Laminar: linear, and equal to the turbulent value at the transition.
        let (q_half, slope) = orifice_flow(500.0, k, 1e3);
        assert!((q_half - k * 500.0 / 1e3f64.sqrt()).abs() < 1e-18);
        assert!((slope - k / 1e3f64.sqrt()).abs() < 1e-18);
        let below = orifice_flow(1e3 * (1.0 - 1e-12), k, 1e3).0;
        let at = orifice_flow(1e3, k, 1e3).0;
        assert!((below - at).abs() < 1e-12 * at, "continuous at the transition: {below} vs {at}");
        assert_eq!(orifice_flow(0.0, k, 1e3), (0.0, k / 1e3f64.sqrt()), "finite slope at dp = 0");
    }
}
