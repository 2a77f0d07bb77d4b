//! The system's evaluation plan, fixed when it is compiled: the order blocks are
//! evaluated in (once per port stage), where the algebraic loops start, the subsets of
//! blocks the loop visits at mode checks, sample hits, major steps and derivatives, and
//! which inputs each evaluation gathers.

use std::ops::Range;

use super::{BlockInfo, LoopInfo};

/// What is evaluated when, in which order.
#[derive(Clone)]
pub(crate) struct Plan {
    /// Evaluation order (indices into the blocks); algebraic loops occupy ranges of it.
    /// A block with several port stages appears once per stage.
    pub(crate) order: Vec<usize>,
    /// For each position in `order`: whether it is the block's last (complete) evaluation.
    pub(crate) final_eval: Vec<bool>,
    /// For each position in `order`, the loop that starts there.
    pub(crate) loop_at: Vec<Option<usize>>,
    /// For each position in `order`, the loop it belongs to.
    pub(crate) in_loop: Vec<Option<usize>>,
    /// Blocks with modes, in data-flow order: the order of mode checks.
    pub(crate) mode_blocks: Vec<usize>,
    /// Blocks with a sample time, in evaluation order.
    pub(crate) sampled_blocks: Vec<usize>,
    /// Blocks with a major-step hook, in evaluation order.
    pub(crate) major_step_blocks: Vec<usize>,
    /// Blocks with continuous states, in evaluation order.
    pub(crate) state_blocks: Vec<usize>,
    /// Blocks with zero-crossing functions, in block order.
    pub(crate) crossing_blocks: Vec<usize>,
    /// Which inputs each evaluation copies from the signal buffer.
    pub(crate) gathers: Gathers,
    /// Per position in `order`, what its evaluation reads.
    pub(crate) places: Places,
    /// Per position in `order`: whether a right-hand side evaluates it ([`rhs_needs`]).
    pub(crate) rhs_needs: Vec<bool>,
    /// The units of evaluation in order, each a position: a block's place, or the first
    /// of an algebraic loop's (solved whole). All of them, those a right-hand side
    /// evaluates, and those it leaves out.
    pub(crate) units: Units,
}

/// [`Plan::units`]: the three lists one after the other in `list`, where `at` says, in
/// [`UnitsOf`]'s order.
#[derive(Clone, Default)]
pub(crate) struct Units {
    pub(crate) list: Vec<usize>,
    at: [Range<usize>; 3],
}

/// Which of [`Plan::units`] an evaluation covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum UnitsOf {
    All,
    /// Those a right-hand side evaluates.
    Rhs,
    /// Those it leaves out.
    LeftOut,
}

impl Units {
    /// The units of evaluation of `order` (with its `loops`), those `needs` marks apart.
    fn new(order: &[usize], loop_at: &[Option<usize>], loops: &[LoopInfo], needs: &[bool]) -> Self {
        let mut all = Vec::new();
        let mut k = 0;
        while k < order.len() {
            all.push(k);
            k = match loop_at[k] {
                Some(l) => loops[l].range.end,
                None => k + 1,
            };
        }
        let (n, n_rhs) = (all.len(), all.iter().filter(|&&k| needs[k]).count());
        let mut list = all.clone();
        list.extend(all.iter().filter(|&&k| needs[k]));
        list.extend(all.iter().filter(|&&k| !needs[k]));
        Units { list, at: [0..n, n..n + n_rhs, n + n_rhs..2 * n] }
    }

    /// Where in `list` the units `which` are.
    pub(crate) fn range(&self, which: UnitsOf) -> Range<usize> {
        self.at[which as usize].clone()
    }

    /// Whether a right-hand side leaves any unit out.
    pub(crate) fn any_left_out(&self) -> bool {
        !self.range(UnitsOf::LeftOut).is_empty()
    }
}

/// The positions of the evaluation order as their evaluations read them.
#[derive(Clone, Default)]
pub(crate) struct Places {
    /// One per position in the order.
    pub(crate) at: Vec<Place>,
    /// The (signal slot, index in the state vector) pairs of the places that copy their
    /// block's states ([`Place::copies_states`]).
    pub(crate) state_copies: Vec<(usize, usize)>,
}

/// One position of the evaluation order as its evaluation reads it: the block, the stage
/// it evaluates ([`crate::compile::graph::Plan::stages`]), the entries it copies and the
/// block's ranges (those of its [`BlockInfo`]), so that an evaluation indexes one record
/// instead of four tables.
#[derive(Clone, Debug)]
pub(crate) struct Place {
    pub(crate) block: usize,
    pub(crate) stage: u8,
    /// The block's outputs are its own states ([`crate::Block::outputs_are_states`]):
    /// the place copies them instead of calling the block. Not for a block with a
    /// sample time (whose outputs at a hit come from [`crate::Block::sample_outputs`]),
    /// with staged ports, or with inputs to gather there.
    pub(crate) copies_states: bool,
    /// Its entries: among [`Gathers`]' (input, slot) pairs, those it gathers before the
    /// call; or, when it copies states, among [`Places::state_copies`].
    pub(crate) entries: Range<usize>,
    /// The block's states, inputs and output slots.
    pub(crate) states: Range<usize>,
    pub(crate) inputs: Range<usize>,
    pub(crate) outputs: Range<usize>,
}

impl Places {
    /// The places of `order` (with `stages`), gathering as `gathers` says.
    fn new(info: &[BlockInfo], order: &[usize], stages: &[u8], gathers: &Gathers) -> Self {
        let mut places_of = vec![0usize; info.len()];
        for &b in order {
            places_of[b] += 1;
        }
        let mut copies = Vec::new();
        let at = order
            .iter()
            .enumerate()
            .map(|(k, &b)| {
                let block = &info[b];
                let gathered = gathers.at_place[k].clone();
                let declared = block.state_outputs.as_deref().filter(|states| {
                    places_of[b] == 1
                        && block.sample_time.is_none()
                        && gathered.is_empty()
                        && !states.is_empty()
                        && states.len() == block.outputs.len()
                        && states.iter().all(|&i| i < block.states.len())
                });
                let entries = match declared {
                    Some(states) => {
                        let start = copies.len();
                        copies
                            .extend(block.outputs.clone().zip(states).map(|(slot, &i)| (slot, block.states.start + i)));
                        start..copies.len()
                    }
                    None => gathered,
                };
                Place {
                    block: b,
                    stage: stages[k],
                    copies_states: declared.is_some(),
                    entries,
                    states: block.states.clone(),
                    inputs: block.inputs.clone(),
                    outputs: block.outputs.clone(),
                }
            })
            .collect();
        Places { at, state_copies: copies }
    }
}

/// The inputs an evaluation copies into the input buffer, as (input, signal slot) pairs.
///
/// `Block::outputs` reads only feedthrough inputs, and of those only the ones of the
/// stage it is evaluated for are current (`Ctx::u`). So an evaluation at a place in the
/// order gathers the feedthrough inputs whose sources have been evaluated before that
/// place (or have no source block: absent inputs, the guesses of torn connections);
/// an input whose source comes later would only be copied stale. A block with several
/// stages (the rotational network: its angles and speeds, then its torques) so gathers
/// nothing at its first place and everything at its last.
///
/// Derivatives and zero-crossing functions are evaluated after a pass over all outputs,
/// in which each block's last evaluation gathered every feedthrough input after its
/// source (sources of feedthrough inputs come first in the order; a block an
/// incremental pass reaches is evaluated again there, its last place included). They
/// gather only the inputs that are not feedthrough, whose sources may come later; all
/// inputs when no derivative reads an output, since a right-hand side then evaluates no
/// output ([`Gathers::derivatives_read_outputs`]).
#[derive(Clone, Default)]
pub(crate) struct Gathers {
    entries: Vec<(usize, usize)>,
    /// Per place in the order: its entries.
    at_place: Vec<Range<usize>>,
    /// Per block: what derivatives and zero crossings gather.
    after_outputs: Vec<Range<usize>>,
    /// Whether any derivative reads an output: an input of a block with continuous states
    /// (algebraic ones included, whose derivatives are residuals) has a source block.
    /// Without, a right-hand side evaluates no output (models/validation/robertson.toml's
    /// `equations` in its states alone), and no output it could see goes non-finite.
    pub(crate) derivatives_read_outputs: bool,
}

impl Gathers {
    /// For `info`'s blocks evaluated in `order`, reading signal slots `input_slots` (per
    /// block input).
    fn new(info: &[BlockInfo], order: &[usize], input_slots: &[usize]) -> Self {
        let n_slots = input_slots.iter().map(|&s| s + 1).max().unwrap_or(0);
        let mut source = vec![usize::MAX; n_slots];
        for (b, block) in info.iter().enumerate() {
            for slot in block.outputs.clone().filter(|&s| s < n_slots) {
                source[slot] = b;
            }
        }
        let mut first_place = vec![usize::MAX; info.len()];
        for (k, &b) in order.iter().enumerate().rev() {
            first_place[b] = k;
        }
        let derivatives_read_outputs = info
            .iter()
            .filter(|b| !b.states.is_empty())
            .any(|b| b.inputs.clone().any(|i| source[input_slots[i]] != usize::MAX));
        let mut gathers = Gathers { derivatives_read_outputs, ..Gathers::default() };
        let feedthrough = |b: usize, i: usize| info[b].ports.inputs[i - info[b].inputs.start].feedthrough;
        for (k, &b) in order.iter().enumerate() {
            let start = gathers.entries.len();
            for i in info[b].inputs.clone() {
                let slot = input_slots[i];
                let evaluated_before = source[slot] == usize::MAX || first_place[source[slot]] < k;
                if feedthrough(b, i) && evaluated_before {
                    gathers.entries.push((i, slot));
                }
            }
            gathers.at_place.push(start..gathers.entries.len());
        }
        for b in 0..info.len() {
            let start = gathers.entries.len();
            for i in info[b].inputs.clone().filter(|&i| !derivatives_read_outputs || !feedthrough(b, i)) {
                gathers.entries.push((i, input_slots[i]));
            }
            gathers.after_outputs.push(start..gathers.entries.len());
        }
        gathers
    }

    /// The (input, slot) pairs at `entries` (a [`Place`]'s).
    pub(crate) fn entries(&self, entries: Range<usize>) -> &[(usize, usize)] {
        &self.entries[entries]
    }

    /// The (input, slot) pairs block `b`'s derivatives and zero crossings gather.
    pub(crate) fn after_outputs(&self, b: usize) -> &[(usize, usize)] {
        &self.entries[self.after_outputs[b].clone()]
    }
}

impl Plan {
    /// The plan for blocks `info` evaluated in `order` with algebraic `loops`, their inputs
    /// reading signal slots `input_slots`; mode checks in evaluation order until
    /// [`Plan::order_mode_checks`] says otherwise.
    pub(crate) fn new(
        info: &[BlockInfo],
        order: Vec<usize>,
        stages: Vec<u8>,
        loops: &[LoopInfo],
        input_slots: &[usize],
    ) -> Self {
        // A block with several stages appears once per stage in `order`; its final
        // evaluation (all outputs valid) is the last.
        let mut final_eval = vec![false; order.len()];
        let mut seen = vec![false; info.len()];
        for k in (0..order.len()).rev() {
            final_eval[k] = !std::mem::replace(&mut seen[order[k]], true);
        }
        let unique: Vec<usize> = order.iter().zip(&final_eval).filter(|(_, &f)| f).map(|(&b, _)| b).collect();
        let select =
            |f: &dyn Fn(&BlockInfo) -> bool| unique.iter().copied().filter(|&b| f(&info[b])).collect::<Vec<_>>();
        let mut loop_at = vec![None; order.len()];
        let mut in_loop = vec![None; order.len()];
        for (l, lp) in loops.iter().enumerate() {
            loop_at[lp.range.start] = Some(l);
            in_loop[lp.range.clone()].iter_mut().for_each(|p| *p = Some(l));
        }
        let gathers = Gathers::new(info, &order, input_slots);
        let places = Places::new(info, &order, &stages, &gathers);
        let rhs_needs = rhs_needs(info, &places.at, (loops, &in_loop), &gathers, input_slots);
        let units = Units::new(&order, &loop_at, loops, &rhs_needs);
        Plan {
            units,
            rhs_needs,
            mode_blocks: select(&|b| b.has_modes),
            sampled_blocks: select(&|b| b.sample_time.is_some()),
            major_step_blocks: select(&|b| b.wants_major_steps),
            state_blocks: select(&|b| !b.states.is_empty()),
            crossing_blocks: (0..info.len()).filter(|&b| !info[b].zero_crossings.is_empty()).collect(),
            places,
            gathers,
            order,
            final_eval,
            loop_at,
            in_loop,
        }
    }

    /// Check the mode blocks in `flow` order (every block once; see
    /// [`crate::compile::graph::data_flow_order`]) instead of evaluation order.
    pub(crate) fn order_mode_checks(&mut self, info: &[BlockInfo], flow: &[usize]) {
        self.mode_blocks = flow.iter().copied().filter(|&b| info[b].has_modes).collect();
    }
}

/// Per place of the evaluation order: whether the derivatives read, through what it
/// feeds, an output it makes right. A right-hand side evaluates only these: what reaches
/// only the sinks, zero-crossing functions or event handlers (a gear's or a clutch's
/// final stage, their torques taken from the network's solve; a counter of shift phases)
/// is evaluated where the loop reads the whole buffer, at a step's end, a grid point, an
/// event. Derivatives read every input of a block with states; a place reads the inputs
/// gathered at it and at its block's earlier places (a later stage's call finds what those
/// wrote, [`crate::Block::outputs_of_stage`]), so a needed place needs its block's earlier
/// places too; an output's value comes from the first place of its block at or after the
/// output's stage (the last place of a block evaluated in passes over a cyclic component).
/// A block with states is evaluated at all its places (they gather the inputs its
/// derivatives read), and an algebraic loop (`in_loop`, per place) is solved whole or not
/// at all.
fn rhs_needs(
    info: &[BlockInfo],
    places: &[Place],
    (loops, in_loop): (&[LoopInfo], &[Option<usize>]),
    gathers: &Gathers,
    input_slots: &[usize],
) -> Vec<bool> {
    let mut places_of: Vec<Vec<usize>> = vec![Vec::new(); info.len()];
    for (k, place) in places.iter().enumerate() {
        places_of[place.block].push(k);
    }
    let n_slots = info.iter().map(|b| b.outputs.end).max().unwrap_or(0);
    let mut source: Vec<Option<(usize, usize)>> = vec![None; n_slots];
    for (b, block) in info.iter().enumerate() {
        for (o, slot) in block.outputs.clone().enumerate() {
            source[slot] = Some((b, o));
        }
    }
    let mut marks = Marks { needs: vec![false; places.len()], pending: Vec::new() };
    // The place that makes output slot `slot` right, and its block's earlier ones.
    let need_slot = |slot: usize, marks: &mut Marks| {
        let Some((b, o)) = source.get(slot).copied().flatten() else { return };
        let own = &places_of[b];
        let stage = info[b].ports.outputs[o].stage;
        let in_passes = own.iter().any(|&p| places[p].stage == crate::block::ALL_STAGES);
        let makes = own.iter().position(|&p| !in_passes && places[p].stage >= stage).unwrap_or(own.len() - 1);
        own[..=makes].iter().for_each(|&p| marks.need(p));
    };
    for (b, block) in info.iter().enumerate().filter(|(_, block)| !block.states.is_empty()) {
        places_of[b].iter().for_each(|&p| marks.need(p));
        for i in block.inputs.clone() {
            need_slot(input_slots[i], &mut marks);
        }
    }
    while let Some(k) = marks.pending.pop() {
        for &p in places_of[places[k].block].iter().take_while(|&&p| p <= k) {
            marks.need(p);
            for &(_, slot) in gathers.entries(gathers.at_place[p].clone()) {
                need_slot(slot, &mut marks);
            }
        }
        if let Some(l) = in_loop[k] {
            loops[l].range.clone().for_each(|p| marks.need(p));
        }
    }
    marks.needs
}

/// The places found needed so far, and those whose reads are still to follow.
struct Marks {
    needs: Vec<bool>,
    pending: Vec<usize>,
}

impl Marks {
    fn need(&mut self, k: usize) {
        if !std::mem::replace(&mut self.needs[k], true) {
            self.pending.push(k);
        }
    }
}
