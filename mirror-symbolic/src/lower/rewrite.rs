//! A block rebuilt let by let, registers renumbered in order: what the passes over a lowered
//! block (call fusion, shared reciprocals, dead-let removal) share.

use std::collections::HashMap;

use crate::program::{Block, Let, Op, Operand};

/// The block being written, and where each register of the block being read went.
#[derive(Default)]
pub(super) struct Rewrite {
    lets: Vec<Let>,
    map: HashMap<u32, Operand>,
}

impl Rewrite {
    /// A rewrite with room for `n` lets.
    pub(super) fn with_capacity(n: usize) -> Self {
        Rewrite {
            lets: Vec::with_capacity(n),
            map: HashMap::new(),
        }
    }

    /// `o` of the old block in the new one (registers mapped, the rest as they are).
    pub(super) fn operand(&self, o: Operand) -> Operand {
        match o {
            Operand::Reg(r) => self.map[&r],
            o => o,
        }
    }

    /// Appends `op` (operands already in the new block's terms); returns its register.
    pub(super) fn push(&mut self, op: Op) -> u32 {
        let dst = self.lets.last().map_or(0, |l| l.dst + l.op.results());
        self.lets.push(Let { dst, op });
        dst
    }

    /// Records that the old register `old` is `new` in the new block.
    pub(super) fn set(&mut self, old: u32, new: Operand) {
        self.map.insert(old, new);
    }

    /// Copies the old let `l` with its operands mapped.
    pub(super) fn copy(&mut self, l: &Let) {
        let op = l.op.map_operands(|o| self.operand(o));
        let results = op.results();
        let dst = self.push(op);
        for i in 0..results {
            self.set(l.dst + i, Operand::Reg(dst + i));
        }
    }

    /// The new block, with the old block's `outputs` mapped.
    pub(super) fn finish(self, outputs: &[Operand], fused_calls: usize) -> Block {
        Block {
            outputs: outputs.iter().map(|&o| self.operand(o)).collect(),
            lets: self.lets,
            fused_calls,
        }
    }
}
