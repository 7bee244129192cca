//! The `f64` evaluator: a [`Program`] resolved once into flat register-file code.
//!
//! [`Evaluator::new`] lays out one register file — inputs first, then every distinct
//! constant (preloaded), then the registers of the blocks (blocks share that last region,
//! since only one block runs per call) — and translates each live [`Let`] into a compact
//! instruction with `u32` slot indices. Lets on constants alone ([`Block::constant_lets`],
//! which the emitter writes as `const` items) are folded here, once, into the constant
//! table; `Poly` coefficients live in a side table. Each block is then scheduled into runs
//! of one kind (`code.rs`). [`Evaluator::eval`] copies the inputs in, picks the block by
//! the guards and runs its runs; it never allocates.

use std::collections::BTreeMap;

use crate::program::{Block, Guard, Let, Op, Operand, Program};

mod code;

use code::{schedule, Code, Ins};

/// A guard after resolution.
#[derive(Clone, Copy, Debug)]
struct SlotGuard {
    input: usize,
    center: f64,
    radius: f64,
}

/// A [`Program`] compiled for repeated, allocation-free evaluation at `f64`.
#[derive(Clone, Debug)]
pub struct Evaluator {
    n_inputs: usize,
    n_outputs: usize,
    slots: Vec<f64>,
    coeffs: Vec<f64>,
    /// Working space of Estrin's scheme, as long as the longest `Poly`.
    scratch: Vec<f64>,
    guards: Vec<SlotGuard>,
    /// The variant blocks in order, then the fallback block last.
    blocks: Vec<Code>,
}

/// Builds the constant table and resolves blocks; shared state of [`Evaluator::new`].
struct Builder<'p> {
    program: &'p Program,
    /// Constants by bit pattern, in first-seen order (the map is only used for lookup).
    const_index: BTreeMap<u64, u32>,
    consts: Vec<f64>,
    coeffs: Vec<f64>,
    /// The most coefficients of one `Poly` (Estrin's working space).
    longest_poly: usize,
    /// Per block (in [`Builder::scan_consts`] order), the values of its constant lets
    /// ([`Block::constant_lets`]) by register: folded once here, as the emitter makes them
    /// `const` items, and read from the constant table at run time.
    folded: Vec<BTreeMap<u32, f64>>,
}

impl Builder<'_> {
    fn n_inputs(&self) -> u32 {
        to_u32(self.program.inputs.len())
    }

    /// Registers a constant; returns its index in the constant table.
    fn constant(&mut self, c: f64) -> u32 {
        let next = to_u32(self.consts.len());
        let idx = *self.const_index.entry(c.to_bits()).or_insert(next);
        if idx == next {
            self.consts.push(c);
        }
        idx
    }

    /// First pass over a block: fold its constant lets and collect its constants (the
    /// operands of the lets left, the outputs, and the folded values that those read).
    fn scan_consts(&mut self, block: &Block) {
        let live = live_lets(block);
        let constant = block.constant_lets();
        let mut folded = BTreeMap::new();
        for ((l, &is_live), &k) in block.lets.iter().zip(&live).zip(&constant) {
            if is_live && k {
                // The same IEEE operation the run-time loop (and a Rust `const`) performs.
                let v = |o: Operand| match o {
                    Operand::Reg(r) => folded.get(&r).copied().unwrap_or(f64::NAN),
                    _ => self.literal(o).unwrap_or(f64::NAN),
                };
                let x = match l.op {
                    Op::Add(a, b) => v(a) + v(b),
                    Op::Sub(a, b) => v(a) - v(b),
                    Op::Mul(a, b) => v(a) * v(b),
                    Op::Div(a, b) => v(a) / v(b),
                    Op::Neg(a) => -v(a),
                    _ => unreachable!("constant_lets marks + − × ÷ and negation only"),
                };
                folded.insert(l.dst, x);
            }
        }
        let collect = |b: &mut Self, o: Operand| match o {
            Operand::Reg(r) => {
                if let Some(&x) = folded.get(&r) {
                    b.constant(x);
                }
            }
            _ => {
                if let Some(c) = b.literal(o) {
                    b.constant(c);
                }
            }
        };
        for ((l, &is_live), &k) in block.lets.iter().zip(&live).zip(&constant) {
            if is_live && !k {
                for o in op_operands(&l.op) {
                    collect(self, o);
                }
            }
        }
        for &o in &block.outputs {
            collect(self, o);
        }
        self.folded.push(folded);
    }

    /// The value of a literal or named-constant operand.
    fn literal(&self, o: Operand) -> Option<f64> {
        match o {
            Operand::Const(c) => Some(c),
            Operand::Named(i) => Some(
                self.program
                    .constants
                    .get(i as usize)
                    .unwrap_or_else(|| {
                        panic!(
                            "Evaluator::new: named constant {i} out of range (the program has {})",
                            self.program.constants.len()
                        )
                    })
                    .value,
            ),
            Operand::Reg(_) | Operand::Input(_) => None,
        }
    }

    /// Second pass: resolve block number `index` with registers starting at slot
    /// `reg_base`; its folded constant lets become constant-table slots. Returns the code
    /// and the number of register slots it uses.
    fn resolve(&mut self, index: usize, block: &Block, reg_base: u32, what: &str) -> (Code, u32) {
        let folded = std::mem::take(&mut self.folded[index]);
        assert_eq!(
            block.outputs.len(),
            self.program.outputs.len(),
            "Evaluator::new: the {what} block has {} outputs but the program names {}",
            block.outputs.len(),
            self.program.outputs.len()
        );
        let n_inputs = self.n_inputs();
        let const_base = n_inputs;
        let live = live_lets(block);
        // Register number -> slot, for registers defined so far in this block.
        let mut reg_slot: BTreeMap<u32, u32> = BTreeMap::new();
        let mut next = reg_base;
        let mut ins = Vec::with_capacity(block.lets.len());
        let slot_of = |b: &mut Self, reg_slot: &BTreeMap<u32, u32>, o: Operand| -> u32 {
            match o {
                Operand::Input(i) => {
                    assert!(
                        i < n_inputs,
                        "Evaluator::new: input {i} out of range in the {what} block \
                         (the program has {n_inputs} inputs)"
                    );
                    i
                }
                Operand::Const(_) | Operand::Named(_) => {
                    let c = b.literal(o).unwrap_or(f64::NAN);
                    const_base + b.constant(c)
                }
                Operand::Reg(r) => match folded.get(&r) {
                    Some(&x) => const_base + b.constant(x),
                    None => *reg_slot.get(&r).unwrap_or_else(|| {
                        panic!("Evaluator::new: register {r} is used before it is defined in the {what} block")
                    }),
                },
            }
        };
        for (Let { dst, op }, &is_live) in block.lets.iter().zip(&live) {
            if !is_live || folded.contains_key(dst) {
                continue;
            }
            let d = next;
            let i = match op {
                Op::Add(a, b) => Ins::Add(
                    d,
                    slot_of(self, &reg_slot, *a),
                    slot_of(self, &reg_slot, *b),
                ),
                Op::Sub(a, b) => Ins::Sub(
                    d,
                    slot_of(self, &reg_slot, *a),
                    slot_of(self, &reg_slot, *b),
                ),
                Op::Mul(a, b) => Ins::Mul(
                    d,
                    slot_of(self, &reg_slot, *a),
                    slot_of(self, &reg_slot, *b),
                ),
                Op::Div(a, b) => Ins::Div(
                    d,
                    slot_of(self, &reg_slot, *a),
                    slot_of(self, &reg_slot, *b),
                ),
                Op::Neg(a) => Ins::Neg(d, slot_of(self, &reg_slot, *a)),
                Op::Powi(a, n) => Ins::Powi(d, slot_of(self, &reg_slot, *a), *n),
                Op::Powf(a, b) => Ins::Powf(
                    d,
                    slot_of(self, &reg_slot, *a),
                    slot_of(self, &reg_slot, *b),
                ),
                Op::Call(f, a) => Ins::Call(d, *f, slot_of(self, &reg_slot, *a)),
                Op::Poly(a, c) => {
                    assert!(
                        !c.is_empty(),
                        "Evaluator::new: a Poly with no coefficients in the {what} block"
                    );
                    let start = to_u32(self.coeffs.len());
                    self.coeffs.extend_from_slice(c);
                    self.longest_poly = self.longest_poly.max(c.len());
                    Ins::Poly(d, slot_of(self, &reg_slot, *a), start, to_u32(c.len()))
                }
                Op::SinCos(a) => Ins::SinCos(d, d + 1, slot_of(self, &reg_slot, *a)),
            };
            ins.push(i);
            for k in 0..op.results() {
                let r = dst + k;
                assert!(
                    reg_slot.insert(r, d + k).is_none(),
                    "Evaluator::new: register {r} is written twice in the {what} block"
                );
            }
            next += op.results();
        }
        let outputs = block
            .outputs
            .iter()
            .map(|&o| slot_of(self, &reg_slot, o))
            .collect();
        (schedule(&ins, outputs), next - reg_base)
    }
}

fn to_u32(n: usize) -> u32 {
    u32::try_from(n).expect("Evaluator::new: program too large for u32 slot indices")
}

/// The operands an op reads, in order.
pub(crate) fn op_operands(op: &Op) -> impl Iterator<Item = Operand> {
    let (a, b) = match op {
        Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) | Op::Powf(a, b) => {
            (*a, Some(*b))
        }
        Op::Neg(a) | Op::Powi(a, _) | Op::Call(_, a) | Op::Poly(a, _) | Op::SinCos(a) => (*a, None),
    };
    std::iter::once(a).chain(b)
}

/// The inputs a program reads anywhere: its guards, its blocks' live lets and outputs (the
/// emitters silence the others).
pub(crate) fn used_inputs(p: &crate::program::Program) -> std::collections::BTreeSet<u32> {
    let mut used: std::collections::BTreeSet<u32> =
        p.variants.iter().map(|v| v.guard.input).collect();
    for b in p.variants.iter().map(|v| &v.block).chain([&p.fallback]) {
        let live = live_lets(b);
        let read = b
            .lets
            .iter()
            .zip(&live)
            .filter(|(_, &is_live)| is_live)
            .flat_map(|(l, _)| op_operands(&l.op))
            .chain(b.outputs.iter().copied());
        for o in read {
            if let Operand::Input(i) = o {
                used.insert(i);
            }
        }
    }
    used
}

/// Which lets of a block contribute to its outputs (a backward liveness pass).
pub(crate) fn live_lets(block: &Block) -> Vec<bool> {
    live(block).0
}

/// The registers a block reads (in live lets and its outputs).
pub(crate) fn read_regs(block: &Block) -> std::collections::BTreeSet<u32> {
    live(block).1
}

/// Live lets, and the registers read by live lets or outputs.
fn live(block: &Block) -> (Vec<bool>, std::collections::BTreeSet<u32>) {
    let mut live_regs = std::collections::BTreeSet::new();
    for o in &block.outputs {
        if let Operand::Reg(r) = o {
            live_regs.insert(*r);
        }
    }
    let mut live = vec![false; block.lets.len()];
    for (k, l) in block.lets.iter().enumerate().rev() {
        if (0..l.op.results()).any(|i| live_regs.contains(&(l.dst + i))) {
            live[k] = true;
            for o in op_operands(&l.op) {
                if let Operand::Reg(r) = o {
                    live_regs.insert(r);
                }
            }
        }
    }
    (live, live_regs)
}

impl Evaluator {
    /// Resolves `program` into register-file code (done once; evaluation then never allocates).
    ///
    /// Lets that no output depends on are dropped.
    ///
    /// # Panics
    ///
    /// If the program is malformed: a block whose output count differs from
    /// `program.outputs.len()`, an input index out of range (in an operand or a guard), a
    /// register read before the `Let` defining it (in the same block), a register written
    /// twice, or a `Poly` without coefficients.
    pub fn new(program: &Program) -> Evaluator {
        let mut b = Builder {
            program,
            const_index: BTreeMap::new(),
            consts: Vec::new(),
            coeffs: Vec::new(),
            longest_poly: 0,
            folded: Vec::new(),
        };
        let n_inputs = program.inputs.len();
        let blocks: Vec<&Block> = program
            .variants
            .iter()
            .map(|v| &v.block)
            .chain(std::iter::once(&program.fallback))
            .collect();
        for blk in &blocks {
            b.scan_consts(blk);
        }
        let reg_base = to_u32(n_inputs + b.consts.len());
        let mut n_regs = 0;
        let mut code = Vec::with_capacity(blocks.len());
        for (k, blk) in blocks.iter().enumerate() {
            let what = if k < program.variants.len() {
                format!("variant {k}")
            } else {
                "fallback".to_string()
            };
            let (c, used) = b.resolve(k, blk, reg_base, &what);
            n_regs = n_regs.max(used);
            code.push(c);
        }
        let guards = program
            .variants
            .iter()
            .enumerate()
            .map(|(k, v)| {
                let Guard {
                    input,
                    center,
                    radius,
                } = v.guard;
                assert!(
                    (input as usize) < n_inputs,
                    "Evaluator::new: the guard of variant {k} tests input {input}, \
                     but the program has {n_inputs} inputs"
                );
                SlotGuard {
                    input: input as usize,
                    center,
                    radius,
                }
            })
            .collect();
        let mut slots = vec![0.0; reg_base as usize + n_regs as usize];
        slots[n_inputs..reg_base as usize].copy_from_slice(&b.consts);
        Evaluator {
            n_inputs,
            n_outputs: program.outputs.len(),
            slots,
            scratch: vec![0.0; b.longest_poly.max(1)],
            coeffs: b.coeffs,
            guards,
            blocks: code,
        }
    }

    /// The number of inputs `eval` expects.
    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }

    /// The number of outputs `eval` writes.
    pub fn n_outputs(&self) -> usize {
        self.n_outputs
    }

    /// Evaluates the program at `inputs`, writing one value per program output into `out`.
    ///
    /// The first variant whose guard `|inputs[g.input] − g.center| < g.radius` holds is
    /// run, else the fallback block. Does not allocate.
    ///
    /// # Panics
    ///
    /// If `inputs.len()` differs from the number of program inputs or `out.len()` from the
    /// number of program outputs.
    #[inline]
    pub fn eval(&mut self, inputs: &[f64], out: &mut [f64]) {
        assert_eq!(
            inputs.len(),
            self.n_inputs,
            "Evaluator::eval: expected {} inputs, got {}",
            self.n_inputs,
            inputs.len()
        );
        assert_eq!(
            out.len(),
            self.n_outputs,
            "Evaluator::eval: expected an output slice of length {}, got {}",
            self.n_outputs,
            out.len()
        );
        let chosen = self
            .guards
            .iter()
            .position(|g| (inputs[g.input] - g.center).abs() < g.radius)
            .unwrap_or(self.guards.len());
        let s = &mut self.slots[..];
        s[..inputs.len()].copy_from_slice(inputs);
        let code = &self.blocks[chosen];
        code.run(s, &self.coeffs, &mut self.scratch);
        for (o, &slot) in out.iter_mut().zip(&code.outputs) {
            *o = s[slot as usize];
        }
    }

    /// Evaluates the program at `inputs` into a new vector (allocates; see [`Evaluator::eval`]).
    ///
    /// # Panics
    ///
    /// If `inputs.len()` differs from the number of program inputs.
    pub fn eval_vec(&mut self, inputs: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.n_outputs];
        self.eval(inputs, &mut out);
        out
    }
}

#[cfg(test)]
mod tests;
