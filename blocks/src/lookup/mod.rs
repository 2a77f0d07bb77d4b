//! Lookup blocks: tables interpolated over breakpoints.

use blocksim_engine::{BlockType, BuildCtx, ModelError};

pub mod lookup_1d;
pub mod lookup_2d;

/// The lookup block types, in reference order.
pub const TYPES: &[BlockType] = &[lookup_1d::TYPE, lookup_2d::TYPE];

/// The list parameter `name` as breakpoints: at least two, strictly increasing (its spec
/// bounds them finite).
fn breakpoints<'c>(ctx: &'c BuildCtx, name: &str) -> Result<&'c [f64], ModelError> {
    let bp = ctx.list(name)?;
    if bp.len() < 2 {
        return Err(ctx.error(name, format!("{name} needs at least two breakpoints, found {}", bp.len())));
    }
    if let Some(i) = (1..bp.len()).find(|&i| bp[i] <= bp[i - 1]) {
        return Err(ctx.error(
            name,
            format!(
                "{name} must be strictly increasing: {name}[{i}] = {} is not greater than {name}[{}] = {}",
                bp[i],
                i - 1,
                bp[i - 1]
            ),
        ));
    }
    Ok(bp)
}

/// Index i of the segment [bp[i], bp[i+1]] used for `u`: the one containing it, or the
/// first / last one beyond the ends. Binary search; `bp` has at least two entries.
fn segment(bp: &[f64], u: f64) -> usize {
    bp.partition_point(|&b| b <= u).saturating_sub(1).min(bp.len() - 2)
}

/// Position of `u` in segment `i` as a fraction (0 at bp[i], 1 at bp[i+1]), limited to
/// [0, 1] unless `extrapolate`.
fn fraction(bp: &[f64], i: usize, u: f64, extrapolate: bool) -> f64 {
    let f = (u - bp[i]) / (bp[i + 1] - bp[i]);
    if extrapolate {
        f
    } else {
        f.clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments() {
        let bp = [0.0, 1.0, 3.0];
        assert_eq!(segment(&bp, -5.0), 0);
        assert_eq!(segment(&bp, 0.0), 0);
        assert_eq!(segment(&bp, 0.99), 0);
        assert_eq!(segment(&bp, 1.0), 1);
        assert_eq!(segment(&bp, 3.0), 1);
        assert_eq!(segment(&bp, 30.0), 1);
        assert_eq!(segment(&bp, f64::NAN), 0);
        assert_eq!(fraction(&bp, 1, 2.0, false), 0.5);
        assert_eq!(fraction(&bp, 1, 5.0, false), 1.0);
        assert_eq!(fraction(&bp, 1, 5.0, true), 2.0);
    }
}
