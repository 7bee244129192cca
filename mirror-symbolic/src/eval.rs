//! The `f64` evaluator: a [`Program`] resolved once into flat register-file code.
//!
//! [`Evaluator::new`] lays out one register file — inputs first, then every distinct
//! constant (preloaded), then the registers of the blocks (blocks share that last region,
//! since only one block runs per call) — and translates each live [`Let`] into a compact
//! instruction with `u32` slot indices. Lets on constants alone ([`Block::constant_lets`],
//! which the emitter writes as `const` items) are folded here, once, into the constant table. `Poly` coefficients live in a side table.
//! [`Evaluator::eval`] then copies the inputs in, picks the block by the guards and runs a
//! tight `match` loop; it never allocates.

use std::collections::BTreeMap;

use crate::program::{estrin, horner, Block, Func, Guard, Let, Op, Operand, Program, ESTRIN_FROM};

/// One resolved instruction: every operand and destination is a register-file slot.
#[derive(Clone, Copy, Debug)]
enum Ins {
    Add(u32, u32, u32),
    Sub(u32, u32, u32),
    Mul(u32, u32, u32),
    Div(u32, u32, u32),
    Neg(u32, u32),
    Powi(u32, u32, i32),
    Powf(u32, u32, u32),
    Call(u32, Func, u32),
    /// `dst, x, first coefficient index, coefficient count`.
    Poly(u32, u32, u32, u32),
    /// `sin dst, cos dst, x`.
    SinCos(u32, u32, u32),
}

/// What a [`Run`] executes: the four arithmetic operations and negation each have a
/// loop of their own; everything else (powers, calls, series, `sin_cos`) is `Other`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    Add,
    Sub,
    Mul,
    Div,
    Neg,
    Other,
}

impl Kind {
    fn of(ins: &Ins) -> Kind {
        match ins {
            Ins::Add(..) => Kind::Add,
            Ins::Sub(..) => Kind::Sub,
            Ins::Mul(..) => Kind::Mul,
            Ins::Div(..) => Kind::Div,
            Ins::Neg(..) => Kind::Neg,
            _ => Kind::Other,
        }
    }
}

/// A run of instructions of one [`Kind`], each after those computing its operands:
/// `start..end` of that kind's array.
#[derive(Clone, Copy, Debug)]
struct Run {
    kind: Kind,
    start: u32,
    end: u32,
}

/// A block after resolution and scheduling ([`schedule`]): its instructions grouped into
/// runs of one kind, each kind's operands in a flat array of its own, so that the loop
/// dispatches once per run rather than once per instruction.
#[derive(Clone, Debug, Default)]
struct Code {
    runs: Vec<Run>,
    /// `[dst, a, b]` of the binary runs (add, sub, mul, div), run after run.
    bin: Vec<[u32; 3]>,
    /// `[dst, a]` of the negations.
    neg: Vec<[u32; 2]>,
    /// Everything else, by the general match.
    other: Vec<Ins>,
    outputs: Vec<u32>,
}

impl Code {
    /// Runs the block's runs on the register file `s` (`coeffs`: the `Poly` coefficients,
    /// `scratch`: Estrin's working space).
    /// Not inlined: one copy of the loop, laid out once, whatever calls it.
    #[inline(never)]
    fn run(&self, s: &mut [f64], coeffs: &[f64], scratch: &mut [f64]) {
        for run in &self.runs {
            let (a, b) = (run.start as usize, run.end as usize);
            match run.kind {
                Kind::Add => {
                    for &[d, x, y] in &self.bin[a..b] {
                        s[d as usize] = s[x as usize] + s[y as usize];
                    }
                }
                Kind::Sub => {
                    for &[d, x, y] in &self.bin[a..b] {
                        s[d as usize] = s[x as usize] - s[y as usize];
                    }
                }
                Kind::Mul => {
                    for &[d, x, y] in &self.bin[a..b] {
                        s[d as usize] = s[x as usize] * s[y as usize];
                    }
                }
                Kind::Div => {
                    for &[d, x, y] in &self.bin[a..b] {
                        s[d as usize] = s[x as usize] / s[y as usize];
                    }
                }
                Kind::Neg => {
                    for &[d, x] in &self.neg[a..b] {
                        s[d as usize] = -s[x as usize];
                    }
                }
                Kind::Other => {
                    for ins in &self.other[a..b] {
                        other(s, coeffs, scratch, ins);
                    }
                }
            }
        }
    }

    /// The number of instructions executed per call.
    #[cfg(test)]
    fn len(&self) -> usize {
        self.bin.len() + self.neg.len() + self.other.len()
    }
}

/// The slots an instruction reads.
fn reads(ins: &Ins) -> impl Iterator<Item = u32> {
    let (a, b) = match *ins {
        Ins::Add(_, a, b) | Ins::Sub(_, a, b) | Ins::Mul(_, a, b) | Ins::Div(_, a, b) => {
            (a, Some(b))
        }
        Ins::Powf(_, a, b) => (a, Some(b)),
        Ins::Neg(_, a) | Ins::Powi(_, a, _) | Ins::Call(_, _, a) | Ins::Poly(_, a, _, _) => {
            (a, None)
        }
        Ins::SinCos(_, _, a) => (a, None),
    };
    std::iter::once(a).chain(b)
}

/// The slots an instruction writes.
fn writes(ins: &Ins) -> impl Iterator<Item = u32> {
    let (a, b) = match *ins {
        Ins::Add(d, ..)
        | Ins::Sub(d, ..)
        | Ins::Mul(d, ..)
        | Ins::Div(d, ..)
        | Ins::Neg(d, _)
        | Ins::Powi(d, ..)
        | Ins::Powf(d, ..)
        | Ins::Call(d, ..)
        | Ins::Poly(d, ..) => (d, None),
        Ins::SinCos(s, c, _) => (s, Some(c)),
    };
    std::iter::once(a).chain(b)
}

/// Groups a block's instructions (in program order, each slot written once) into runs of
/// one kind by list scheduling. The kinds take turns in a fixed cycle (add, sub, mul, div,
/// neg, other): the next kind in the cycle with an instruction whose operands are all
/// computed is emitted as one run, with those instructions in program order, then the
/// instructions of that kind that they make ready, and so on (a chain of multiplications is
/// one run). Every instruction comes after the instructions that compute its operands, in
/// its run or an earlier one, so it computes exactly the IEEE operation it did in program
/// order: the values are bit-identical. (Taking turns gave the fastest loop of the
/// heuristics tried on the rectangular law: fewer runs than emitting the kind with the most
/// ready instructions first, once chains are allowed.)
fn schedule(ins: &[Ins], outputs: Vec<u32>) -> Code {
    let mut producer: BTreeMap<u32, usize> = BTreeMap::new();
    for (i, x) in ins.iter().enumerate() {
        for w in writes(x) {
            producer.insert(w, i);
        }
    }
    let mut waiting = vec![0usize; ins.len()];
    let mut users: Vec<Vec<usize>> = vec![Vec::new(); ins.len()];
    for (i, x) in ins.iter().enumerate() {
        let mut deps: Vec<usize> = reads(x).filter_map(|r| producer.get(&r).copied()).collect();
        deps.sort_unstable();
        deps.dedup();
        waiting[i] = deps.len();
        for d in deps {
            users[d].push(i);
        }
    }
    // Ready instructions by kind, in program order.
    let mut ready: BTreeMap<Kind, std::collections::BTreeSet<usize>> = BTreeMap::new();
    for (i, &w) in waiting.iter().enumerate() {
        if w == 0 {
            ready.entry(Kind::of(&ins[i])).or_default().insert(i);
        }
    }
    let mut code = Code {
        outputs,
        ..Code::default()
    };
    // The kinds in a fixed cycle; `next` is where the search for a ready kind starts.
    let cycle = [
        Kind::Add,
        Kind::Sub,
        Kind::Mul,
        Kind::Div,
        Kind::Neg,
        Kind::Other,
    ];
    let mut next = 0;
    loop {
        let best = (0..cycle.len())
            .map(|k| (next + k) % cycle.len())
            .find(|&c| ready.get(&cycle[c]).is_some_and(|v| !v.is_empty()));
        let Some(c) = best else { break };
        next = (c + 1) % cycle.len();
        let kind = cycle[c];
        let start = match kind {
            Kind::Neg => code.neg.len(),
            Kind::Other => code.other.len(),
            _ => code.bin.len(),
        };
        loop {
            let batch = std::mem::take(ready.get_mut(&kind).expect("kind is ready"));
            if batch.is_empty() {
                break;
            }
            for &i in &batch {
                match ins[i] {
                    Ins::Add(d, a, b)
                    | Ins::Sub(d, a, b)
                    | Ins::Mul(d, a, b)
                    | Ins::Div(d, a, b) => code.bin.push([d, a, b]),
                    Ins::Neg(d, a) => code.neg.push([d, a]),
                    other => code.other.push(other),
                }
            }
            for &i in &batch {
                for &u in &users[i] {
                    waiting[u] -= 1;
                    if waiting[u] == 0 {
                        ready.entry(Kind::of(&ins[u])).or_default().insert(u);
                    }
                }
            }
        }
        let end = match kind {
            Kind::Neg => code.neg.len(),
            Kind::Other => code.other.len(),
            _ => code.bin.len(),
        };
        code.runs.push(Run {
            kind,
            start: to_u32(start),
            end: to_u32(end),
        });
    }
    debug_assert_eq!(
        code.bin.len() + code.neg.len() + code.other.len(),
        ins.len(),
        "every instruction scheduled once"
    );
    code
}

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

/// Runs one instruction of an `Other` run (powers, calls, series, `sin_cos`).
#[inline]
fn other(s: &mut [f64], coeffs: &[f64], scratch: &mut [f64], ins: &Ins) {
    match *ins {
        Ins::Add(d, a, b) => s[d as usize] = s[a as usize] + s[b as usize],
        Ins::Sub(d, a, b) => s[d as usize] = s[a as usize] - s[b as usize],
        Ins::Mul(d, a, b) => s[d as usize] = s[a as usize] * s[b as usize],
        Ins::Div(d, a, b) => s[d as usize] = s[a as usize] / s[b as usize],
        Ins::Neg(d, a) => s[d as usize] = -s[a as usize],
        Ins::Powi(d, a, n) => s[d as usize] = s[a as usize].powi(n),
        Ins::Powf(d, a, b) => s[d as usize] = s[a as usize].powf(s[b as usize]),
        Ins::Call(d, f, a) => s[d as usize] = f.apply(s[a as usize]),
        Ins::SinCos(ds, dc, a) => {
            let (sin, cos) = s[a as usize].sin_cos();
            s[ds as usize] = sin;
            s[dc as usize] = cos;
        }
        Ins::Poly(d, a, start, len) => {
            let x = s[a as usize];
            let c = &coeffs[start as usize..(start + len) as usize];
            s[d as usize] = if c.len() >= ESTRIN_FROM {
                estrin(c, x, scratch)
            } else {
                horner(c, x)
            };
        }
    }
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
mod tests {
    use super::*;
    use crate::program::NamedConst;

    /// Program-order evaluation of a block's lets, straight from the IR (the reference the
    /// scheduled runs must reproduce bit for bit).
    fn in_order(p: &Program, inputs: &[f64]) -> Vec<f64> {
        let mut regs: BTreeMap<u32, f64> = BTreeMap::new();
        let v = |regs: &BTreeMap<u32, f64>, o: Operand| match o {
            Operand::Reg(r) => regs[&r],
            Operand::Input(i) => inputs[i as usize],
            Operand::Const(c) => c,
            Operand::Named(i) => p.constants[i as usize].value,
        };
        for l in &p.fallback.lets {
            let x = match &l.op {
                Op::Add(a, b) => v(&regs, *a) + v(&regs, *b),
                Op::Sub(a, b) => v(&regs, *a) - v(&regs, *b),
                Op::Mul(a, b) => v(&regs, *a) * v(&regs, *b),
                Op::Div(a, b) => v(&regs, *a) / v(&regs, *b),
                Op::Neg(a) => -v(&regs, *a),
                Op::Powi(a, n) => v(&regs, *a).powi(*n),
                Op::Powf(a, b) => v(&regs, *a).powf(v(&regs, *b)),
                Op::Call(f, a) => f.apply(v(&regs, *a)),
                Op::SinCos(a) => {
                    let (s, c) = v(&regs, *a).sin_cos();
                    regs.insert(l.dst + 1, c);
                    s
                }
                Op::Poly(a, c) if c.len() >= ESTRIN_FROM => {
                    estrin(c, v(&regs, *a), &mut vec![0.0; c.len()])
                }
                Op::Poly(a, c) => horner(c, v(&regs, *a)),
            };
            regs.insert(l.dst, x);
        }
        p.fallback.outputs.iter().map(|&o| v(&regs, o)).collect()
    }

    /// Estrin's scheme against Horner's rule on polynomials of 1…40 coefficients of both
    /// signs: both are backward stable, so they agree within a few roundings of Σ|c_k x^k|;
    /// and the op counts price the squarings.
    #[test]
    fn estrin_agrees_with_horner_within_its_error_bound() {
        use crate::program::{estrin_levels, horner};
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut scratch = vec![0.0; 40];
        for n in 1..=40 {
            let c: Vec<f64> = (0..n).map(|_| next() * 10f64.powf(3.0 * next())).collect();
            for x in [0.0, 0.3, -0.7, 1.0, -1.3, 1e-3] {
                let (e, h) = (estrin(&c, x, &mut scratch), horner(&c, x));
                let scale: f64 = c
                    .iter()
                    .enumerate()
                    .map(|(k, ck)| (ck * x.powi(k as i32)).abs())
                    .sum();
                let bound = 4.0 * (n as f64) * f64::EPSILON * scale;
                assert!(
                    (e - h).abs() <= bound,
                    "n = {n}, x = {x}: {e} vs {h} (bound {bound})"
                );
            }
        }
        assert_eq!(
            (1..=9).map(estrin_levels).collect::<Vec<_>>(),
            [0, 1, 2, 2, 3, 3, 3, 3, 4]
        );
        let block = Block {
            lets: vec![Let {
                dst: 0,
                op: Op::Poly(Operand::Input(0), vec![1.0; 20]),
            }],
            outputs: vec![Operand::Reg(0)],
            fused_calls: 0,
        };
        let c = block.op_counts();
        // 19 multiply–adds and 4 squarings (x², x⁴, x⁸, x¹⁶) over 5 levels.
        assert_eq!((c.mul, c.add), (19 + 4, 19));
    }

    /// The scheduled runs compute every value exactly as program order does, and group
    /// the instructions into fewer runs than there are instructions.
    #[test]
    fn scheduled_runs_match_program_order_bit_for_bit() {
        use crate::graph::Graph;
        use crate::lower::{lower, LowerOptions};
        use crate::parse::{parse_str, Scope};
        let mut g = Graph::new();
        let mut scope = Scope::new();
        let (x, y) = (g.symbol("x"), g.symbol("y"));
        scope.insert("x".into(), g.sym(x));
        scope.insert("y".into(), g.sym(y));
        let src = [
            "(x * y + 3.0) / (x - y * y) - sin(x) * cos(y) / (x * x + 1.0)",
            "ln(1.0 + x * x) * (y - 2.0) / (x * y + 5.0) + tan(x + y) - (x * y + 3.0).powi(3)",
            "-(x / (y * y + 1.0)) + (2.0 * x - y) * (3.0 * y + x) / (x * x + 1.0) + sqrt(x * x + y * y)",
        ];
        let outs: Vec<(String, _)> = src
            .iter()
            .enumerate()
            .map(|(k, e)| {
                (
                    format!("f{k}"),
                    parse_str(&mut g, e, &scope).expect("parses"),
                )
            })
            .collect();
        let ins = [("x".to_string(), x), ("y".to_string(), y)];
        let p = lower(&mut g, &ins, &outs, &[], &LowerOptions::default()).expect("lowers");
        let mut ev = Evaluator::new(&p);
        let code = &ev.blocks[0];
        assert!(
            code.runs.len() < code.len(),
            "{} runs for {} instructions",
            code.runs.len(),
            code.len()
        );
        for (x, y) in [
            (0.3, 0.7),
            (-1.1, 2.5),
            (2.0, -0.25),
            (0.05, 1e-3),
            (7.5, -3.0),
        ] {
            let want = in_order(&p, &[x, y]);
            let got = ev.eval_vec(&[x, y]);
            for (w, g) in want.iter().zip(&got) {
                assert_eq!(w.to_bits(), g.to_bits(), "at ({x}, {y}): {w} vs {g}");
            }
        }
    }

    /// Lets on constants alone are folded when the evaluator is built, with the IEEE results
    /// the run-time loop would give, and are not run per call.
    #[test]
    fn constant_lets_are_folded_once() {
        let (j, r) = (5.553577785688857e-15, 100.0);
        let let_ = |dst, op| Let { dst, op };
        let block = Block {
            lets: vec![
                // t0 = J·R, t1 = t0 / 3, t2 = −t1: constants only.
                let_(0, Op::Mul(Operand::Named(0), Operand::Named(1))),
                let_(1, Op::Div(Operand::Reg(0), Operand::Const(3.0))),
                let_(2, Op::Neg(Operand::Reg(1))),
                // t3 = x·t2, t4 = t3 + t0: on the input.
                let_(3, Op::Mul(Operand::Input(0), Operand::Reg(2))),
                let_(4, Op::Add(Operand::Reg(3), Operand::Reg(0))),
            ],
            outputs: vec![Operand::Reg(4), Operand::Reg(1)],
            fused_calls: 0,
        };
        let program = Program {
            inputs: vec!["x".into()],
            outputs: vec!["y".into(), "c".into()],
            variants: Vec::new(),
            fallback: block,
            constants: vec![
                NamedConst {
                    name: "J".into(),
                    value: j,
                },
                NamedConst {
                    name: "R".into(),
                    value: r,
                },
            ],
        };
        let mut ev = Evaluator::new(&program);
        assert_eq!(ev.blocks[0].len(), 2, "{:?}", ev.blocks[0]);
        for x in [0.0, 1.5, -3.25e7] {
            let t0 = j * r;
            let t1 = t0 / 3.0;
            let want = [x * -t1 + t0, t1];
            let got = ev.eval_vec(&[x]);
            assert_eq!(got[0].to_bits(), want[0].to_bits(), "x = {x}");
            assert_eq!(got[1].to_bits(), want[1].to_bits());
        }
    }
}
