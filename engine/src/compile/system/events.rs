//! Event dispatch: a block's event handler with its mode before and after, the log's
//! kind of event, time events, sample hits and major steps, in the orders the plan fixed.

use super::{ModeChange, System};
use crate::block::{Ctx, EventCause, EventCtx};

impl System {
    /// Call block `b`'s event handler; returns whether it changed anything, with its
    /// messages appended to `messages` and its mode before and after in `modes`.
    pub fn handle_event(
        &mut self,
        b: usize,
        t: f64,
        cause: EventCause,
        x: &mut [f64],
        messages: &mut Vec<String>,
        modes: &mut ModeChange,
    ) -> bool {
        modes.before.set(self.blocks[b].mode_name().as_deref());
        self.gather(b);
        let info = &self.info[b];
        let mut ev =
            EventCtx::new(t, cause, &mut x[info.states.clone()], &self.input_buf[info.inputs.clone()], messages);
        self.blocks[b].on_event(&mut ev);
        if let Some(why) = ev.take_failure() {
            self.event_failure.get_or_insert((b, t, why));
        }
        let changed = ev.has_changed();
        // A handler reports every change it makes (`EventCtx::changed`): one that
        // reports none left the outputs as they were.
        if changed {
            self.block_changed(b);
            if self.mode_pattern.blocks.contains(&b) {
                self.mode_pattern.stale = true;
            }
        }
        modes.after.set(self.blocks[b].mode_name().as_deref());
        changed
    }

    /// The log's kind of event for `cause` at block `b`, its zero crossing named.
    pub fn event_kind(&self, b: usize, cause: EventCause) -> crate::sink::EventKind {
        match cause {
            EventCause::ZeroCrossing { index, direction } => crate::sink::EventKind::ZeroCrossing {
                name: self.info[b].watched[index.index()].name.clone(),
                direction,
            },
            EventCause::TimeEvent => crate::sink::EventKind::TimeEvent,
            EventCause::ModeCheck => crate::sink::EventKind::ModeCheck,
        }
    }

    /// Block `b`'s next time event after `t` ([`Block::next_time_event`](crate::Block::next_time_event)).
    pub fn next_time_event(&self, b: usize, t: f64) -> Option<f64> {
        self.blocks[b].next_time_event(t)
    }

    /// At a sample hit of the blocks in `hits` (in evaluation order): latch their outputs
    /// in one ordered pass over all blocks, then advance their discrete states.
    pub fn sample_hit(&mut self, t: f64, x: &[f64], hits: &[bool]) {
        if self.holds_all(t, x) && !self.dae.eliminate && !self.evaluated.skipped() {
            self.sample_pass_incremental(t, x, hits);
        } else {
            self.sample_pass(t, x, hits);
        }
        for k in 0..self.plan.sampled_blocks.len() {
            let b = self.plan.sampled_blocks[k];
            if hits[b] {
                self.gather(b);
                let info = &self.info[b];
                let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
                self.blocks[b].sample_update(&ctx);
            }
        }
    }

    /// The ordered pass of a sample hit over all blocks: the outputs of the blocks that
    /// hit latched at their final stage, the others evaluated (a loop's blocks once, with
    /// the current guesses).
    fn sample_pass(&mut self, t: f64, x: &[f64], hits: &[bool]) {
        self.outputs_changed();
        for k in 0..self.plan.order.len() {
            let b = self.plan.order[k];
            self.gather(b);
            let info = &self.info[b];
            let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
            let y = &mut self.signals[info.outputs.clone()];
            if hits[b] && self.plan.final_eval[k] {
                self.blocks[b].sample_outputs(&ctx, y);
            } else {
                self.blocks[b].outputs(&ctx, y);
            }
        }
    }

    /// After an accepted step (outputs current): the major-step hooks. True if any
    /// block's outputs changed.
    pub fn major_step(&mut self, t: f64, x: &[f64]) -> bool {
        let mut changed = false;
        for k in 0..self.plan.major_step_blocks.len() {
            let b = self.plan.major_step_blocks[k];
            self.block_changed(b);
            self.gather(b);
            let info = &self.info[b];
            let ctx = Ctx { t, x: &x[info.states.clone()], u: &self.input_buf[info.inputs.clone()] };
            changed |= self.blocks[b].major_step(&ctx);
        }
        changed
    }

    /// The block owning zero-crossing function `i`.
    pub fn zero_crossing_owner(&self, i: usize) -> usize {
        self.info.iter().position(|b| b.zero_crossings.contains(&i)).unwrap_or(0)
    }

    /// The direction that triggers zero-crossing function `i` (global index), as its block
    /// declares.
    pub fn zero_crossing_direction(&self, i: usize) -> crate::block::Direction {
        let b = self.zero_crossing_owner(i);
        self.info[b].watched[i - self.info[b].zero_crossings.start].direction
    }
}
