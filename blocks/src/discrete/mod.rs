//! Discrete blocks: sampled holds and delays, and the major-step memory.

use blocksim_engine::{BlockType, Bound, BuildCtx, Dim, ModelError, ParamKind, ParamSpec, SampleTime};

pub mod memory;
pub mod unit_delay;
pub mod zero_order_hold;

/// The discrete block types, in reference order.
pub const TYPES: &[BlockType] = &[zero_order_hold::TYPE, unit_delay::TYPE, memory::TYPE];

/// The `sample_time` and `offset` parameters of a sampled block (their spec bounds them:
/// [`SAMPLE_TIME`], [`OFFSET`]).
fn sample_time(ctx: &BuildCtx) -> Result<SampleTime, ModelError> {
    Ok(SampleTime { period_s: ctx.scalar("sample_time")?, offset_s: ctx.scalar("offset")? })
}

/// The `sample_time` parameter of a sampled block.
const SAMPLE_TIME: ParamSpec =
    ParamSpec::required("sample_time", ParamKind::Scalar(Some(Dim::TIME)), "sample period (s)")
        .bounded(Bound::Positive);

/// The `offset` parameter of a sampled block.
const OFFSET: ParamSpec =
    ParamSpec::optional("offset", ParamKind::Scalar(Some(Dim::TIME)), "0 s", "time of the first hit (s)")
        .bounded(Bound::NonNegative);

/// Shared test helpers: build a block, evaluate its output.
#[cfg(test)]
mod test_util {
    use blocksim_engine::library::build_block;
    use blocksim_engine::{Block, BlockType, Ctx};

    pub fn build(ty: &BlockType, params: &str) -> Box<dyn Block> {
        match build_block(ty, params) {
            Ok(b) => b,
            Err(e) => panic!("build failed: {}", e.message),
        }
    }

    pub fn out(b: &dyn Block, t: f64, u: f64) -> f64 {
        let mut y = [f64::NAN];
        b.outputs(&Ctx { t, x: &[], u: &[u] }, &mut y);
        y[0]
    }
}
