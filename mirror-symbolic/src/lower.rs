//! Lowering named outputs into one CSE'd straight-line [`Program`].
//!
//! Sharing comes from two levels: the graph is hash-consed, so equal subexpressions are one
//! node and lower to one register; and the lowering value-numbers every binary operation,
//! so equal partial products and sums inside n-ary nodes are computed once too. Kernel
//! applications (γ⁽ⁿ⁾(a)) are expanded into closed forms for the fallback block and into
//! Taylor polynomials for the series variants at their removable singularities.

use std::collections::{BTreeMap, HashMap};

use crate::graph::{FnId, Graph, Node, NodeId, SymbolId};
use crate::program::{Block, Func, Guard, Let, Op, Operand, Program, Variant};
use crate::series::SeriesBranch;

/// Why lowering failed.
#[derive(Clone, Debug, PartialEq)]
pub enum LowerError {
    /// An output depends on a symbol that is not an input.
    FreeSymbol(String),
    /// A kernel is applied to an argument that is not affine in one input.
    NonAffineKernelArgument(String),
    /// Two names collide or are not identifiers.
    BadName(String),
}

impl std::fmt::Display for LowerError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LowerError::FreeSymbol(s) => {
                write!(f, "`{s}` is neither an input nor a known parameter")
            }
            LowerError::NonAffineKernelArgument(s) => {
                write!(
                    f,
                    "kernel argument `{s}` must be affine in one input for its series branch"
                )
            }
            LowerError::BadName(s) => write!(f, "bad name `{s}`"),
        }
    }
}

impl std::error::Error for LowerError {}

/// Series branches of one kernel (user function) at its removable singularities.
#[derive(Clone, Debug)]
pub struct KernelBranches {
    /// The kernel.
    pub function: FnId,
    /// Its body as a sum of parts (in the kernel's variable), each with the branches at its
    /// own removable points: a part's closed form is used away from its own branches only.
    pub parts: Vec<KernelPart>,
}

/// One additive part of a kernel's body and its series branches.
#[derive(Clone, Debug)]
pub struct KernelPart {
    /// The part, an expression in the kernel's variable.
    pub body: NodeId,
    /// Its branches, one per removable point of the part.
    pub branches: Vec<SeriesBranch>,
}

/// Options of the lowering.
#[derive(Clone, Debug)]
pub struct LowerOptions {
    /// Rewrite `ln(A/B)` as `ln_1p((A−B)/B)` when `A − B` simplifies (exact cancellation),
    /// `ln(1 + x)` as `ln_1p(x)` and `exp(x) − 1` as `exp_m1(x)`.
    pub accuracy_rewrites: bool,
    /// Value-number binary operations (CSE inside n-ary sums and products). Turning this
    /// off, together with the graph's node sharing, gives the naive baseline.
    pub cse: bool,
    /// Run the call-fusion pass on each lowered block ([`fuse_calls`]): sin and cos of one
    /// argument as one `sin_cos`, tan as sin/cos when either is live, log10 from a live ln.
    pub fuse: bool,
}

impl Default for LowerOptions {
    fn default() -> Self {
        LowerOptions {
            accuracy_rewrites: true,
            cse: true,
            fuse: true,
        }
    }
}

fn is_ident(s: &str) -> bool {
    let mut cs = s.chars();
    matches!(cs.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && cs.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && syn::parse_str::<syn::Ident>(s).is_ok()
}

/// Lowers `outputs` over `inputs` into a program with series variants for `kernels`.
pub fn lower(
    graph: &mut Graph,
    inputs: &[(String, SymbolId)],
    outputs: &[(String, NodeId)],
    kernels: &[KernelBranches],
    opts: &LowerOptions,
) -> Result<Program, LowerError> {
    let mut names: Vec<&str> = inputs.iter().map(|i| i.0.as_str()).collect();
    names.extend(outputs.iter().map(|o| o.0.as_str()));
    for n in &names {
        if !is_ident(n) {
            return Err(LowerError::BadName(n.to_string()));
        }
    }
    let mut sorted = inputs.iter().map(|i| i.0.as_str()).collect::<Vec<_>>();
    sorted.sort();
    if sorted.windows(2).any(|w| w[0] == w[1]) {
        return Err(LowerError::BadName("duplicate input".into()));
    }
    let input_index: HashMap<SymbolId, u32> = inputs
        .iter()
        .enumerate()
        .map(|(i, (_, s))| (*s, i as u32))
        .collect();
    let roots: Vec<NodeId> = outputs.iter().map(|o| o.1).collect();

    // Closed-form block.
    let closed: Vec<NodeId> = roots.iter().map(|&r| graph.expand_kernels(r)).collect();
    let closed = prepare(graph, &closed, opts);
    let fallback = lower_block(graph, &closed, &input_index, opts)?;

    // Series variants: one per elementary interval of an input on which some set of branches
    // is active. Every kernel application picks its own branches (per part of the kernel),
    // so branches of different applications or parts may overlap freely.
    let apps: Vec<(FnId, u8, NodeId)> = graph
        .topo_order(&roots)
        .into_iter()
        .filter_map(|id| match graph.node(id) {
            Node::Apply(f, n, a) => Some((*f, *n, *a)),
            _ => None,
        })
        .collect();
    // One interval of the input per (application, part, branch).
    struct Span {
        input: u32,
        lo: f64,
        hi: f64,
        app: usize,
        part: usize,
        branch: usize,
    }
    let mut spans: Vec<Span> = Vec::new();
    for (ai, (f, _, a)) in apps.iter().enumerate() {
        let Some(kb) = kernels.iter().find(|k| k.function == *f) else {
            continue;
        };
        let (input, alpha, beta) = affine(graph, *a, &input_index)?;
        for (part, kp) in kb.parts.iter().enumerate() {
            for (branch, b) in kp.branches.iter().enumerate() {
                let t = (b.center - beta) / alpha;
                let r = b.radius / alpha.abs();
                spans.push(Span {
                    input,
                    lo: t - r,
                    hi: t + r,
                    app: ai,
                    part,
                    branch,
                });
            }
        }
    }
    // Elementary intervals between consecutive endpoints, with their active sets; neighbours
    // with the same active set are merged.
    // (input, lo, hi, active (application, part, branch) triples)
    type Segment = (u32, f64, f64, Vec<(usize, usize, usize)>);
    let mut segments: Vec<Segment> = Vec::new();
    let mut inputs_used: Vec<u32> = spans.iter().map(|s| s.input).collect();
    inputs_used.sort();
    inputs_used.dedup();
    for inp in inputs_used {
        let mine: Vec<&Span> = spans.iter().filter(|s| s.input == inp).collect();
        let mut ends: Vec<f64> = mine.iter().flat_map(|s| [s.lo, s.hi]).collect();
        ends.sort_by(f64::total_cmp);
        ends.dedup();
        for w in ends.windows(2) {
            let mid = 0.5 * (w[0] + w[1]);
            let mut active: Vec<(usize, usize, usize)> = mine
                .iter()
                .filter(|s| s.lo < mid && mid < s.hi)
                .map(|s| (s.app, s.part, s.branch))
                .collect();
            if active.is_empty() {
                continue;
            }
            active.sort();
            match segments.last_mut() {
                Some(last) if last.0 == inp && last.2 == w[0] && last.3 == active => last.2 = w[1],
                _ => segments.push((inp, w[0], w[1], active)),
            }
        }
    }
    // Where two segments meet, open guards would leave the shared endpoint to the closed
    // form: widen those segments by a relative 1e-12 so that neighbours overlap.
    let touching: Vec<bool> = (0..segments.len())
        .map(|i| {
            let (inp, lo, hi, _) = &segments[i];
            segments
                .iter()
                .enumerate()
                .any(|(j, o)| j != i && o.0 == *inp && (o.1 == *hi || o.2 == *lo))
        })
        .collect();
    let mut variants = Vec::new();
    for (si, (inp, lo, hi, active)) in segments.into_iter().enumerate() {
        let mut repl: BTreeMap<NodeId, NodeId> = BTreeMap::new();
        for (ai, &(f, n, a)) in apps.iter().enumerate() {
            if !active.iter().any(|x| x.0 == ai) {
                continue;
            }
            let kb = kernels
                .iter()
                .find(|k| k.function == f)
                .expect("active applications have kernel branches");
            let var = graph.function(f).var;
            let mut terms = Vec::with_capacity(kb.parts.len());
            for (pi, part) in kb.parts.iter().enumerate() {
                // The part's branch active here (the nearest centre, should two overlap).
                let at = |b: &SeriesBranch| 0.5 * (lo + hi) - b.center;
                let chosen = active
                    .iter()
                    .filter(|x| x.0 == ai && x.1 == pi)
                    .map(|x| &part.branches[x.2])
                    .min_by(|p, q| at(p).abs().total_cmp(&at(q).abs()));
                terms.push(match chosen {
                    Some(b) => {
                        let c = graph.constant(b.center);
                        let h = graph.sub(a, c);
                        let coeffs = b.derivative_coeffs(n as usize);
                        even_odd_poly(graph, h, &coeffs)
                    }
                    None => {
                        let d = graph.derivative_n(part.body, var, n as usize);
                        let mut m = BTreeMap::new();
                        m.insert(var, a);
                        graph.substitute(d, &m)
                    }
                });
            }
            let sum = graph.sum(&terms);
            repl.insert(graph.apply(f, n, a), sum);
        }
        let (t, r) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        let outs: Vec<NodeId> = roots
            .iter()
            .map(|&r| {
                let r2 = graph.rewrite(r, |g, id| match g.node(id) {
                    Node::Apply(..) => repl.get(&id).copied().unwrap_or(id),
                    _ => id,
                });
                graph.expand_kernels(r2)
            })
            .collect();
        let outs = prepare(graph, &outs, opts);
        let block = lower_block(graph, &outs, &input_index, opts)?;
        variants.push(Variant {
            guard: Guard {
                input: inp,
                center: t,
                radius: if touching[si] { r * (1.0 + 1e-12) } else { r },
            },
            block,
        });
    }
    Ok(Program {
        inputs: inputs.iter().map(|i| i.0.clone()).collect(),
        outputs: outputs.iter().map(|o| o.0.clone()).collect(),
        variants,
        fallback,
    })
}

/// `Σ c_k h^k` as `E(h²) + h·O(h²)`. The two halves depend on h² only, so a kernel applied
/// at θ and at −θ (γ(θ) and γ(−θ) about 0) shares them and pays one extra multiply-add.
fn even_odd_poly(graph: &mut Graph, h: NodeId, coeffs: &[f64]) -> NodeId {
    let even: Vec<f64> = coeffs.iter().step_by(2).copied().collect();
    let odd: Vec<f64> = coeffs.iter().skip(1).step_by(2).copied().collect();
    let h2 = graph.powi(h, 2);
    let e = graph.poly(h2, &even);
    let o = graph.poly(h2, &odd);
    let ho = graph.mul(h, o);
    graph.add(e, ho)
}

/// Writes `a` as `α·x + β` for one input `x`.
fn affine(
    graph: &mut Graph,
    a: NodeId,
    inputs: &HashMap<SymbolId, u32>,
) -> Result<(u32, f64, f64), LowerError> {
    let bad = |g: &Graph| LowerError::NonAffineKernelArgument(g.to_source(a));
    let syms = graph.free_symbols(a);
    if syms.len() != 1 {
        return Err(bad(graph));
    }
    let s = syms[0];
    let Some(&inp) = inputs.get(&s) else {
        return Err(bad(graph));
    };
    let d = graph.derivative(a, s);
    let Some(alpha) = graph.as_const(d) else {
        return Err(bad(graph));
    };
    let x = graph.sym(s);
    let ax = graph.scale(alpha, x);
    let rest = graph.sub(a, ax);
    let Some(beta) = graph.as_const(rest) else {
        return Err(bad(graph));
    };
    if alpha == 0.0 {
        return Err(bad(graph));
    }
    Ok((inp, alpha, beta))
}

/// Applies the exact accuracy rewrites to every output.
fn prepare(graph: &mut Graph, roots: &[NodeId], opts: &LowerOptions) -> Vec<NodeId> {
    if !opts.accuracy_rewrites {
        return roots.to_vec();
    }
    roots
        .iter()
        .map(|&r| {
            graph.rewrite(r, |g, id| match g.node(id).clone() {
                Node::Call(Func::Ln, a) => accurate_ln(g, a).unwrap_or(id),
                Node::Add(ts) => accurate_expm1(g, &ts).unwrap_or(id),
                _ => id,
            })
        })
        .collect()
}

/// `ln(1 + x) → ln_1p(x)`; `ln(A/B) → ln_1p((A − B)/B)` when `A − B` is smaller than A.
fn accurate_ln(g: &mut Graph, a: NodeId) -> Option<NodeId> {
    match g.node(a).clone() {
        Node::Add(ts) => {
            let one = g.constant(1.0);
            if ts.contains(&one) {
                let x = g.sub(a, one);
                return Some(g.call(Func::Ln1p, x));
            }
            None
        }
        Node::Mul(fs) => {
            let (num, den): (Vec<NodeId>, Vec<NodeId>) = fs
                .iter()
                .partition(|&&f| !matches!(g.node(f), Node::Pow(_, n) if *n < 0));
            if den.is_empty() || num.is_empty() {
                return None;
            }
            let numer = g.product(&num);
            let inv = g.product(&den);
            let denom = g.powi(inv, -1);
            let diff = g.sub(numer, denom);
            let terms = |g: &Graph, x: NodeId| match g.node(x) {
                Node::Add(ts) => ts.len(),
                _ => 1,
            };
            // Exact cancellation (typically of the constant terms) makes A − B shorter.
            let shrinks = terms(g, diff) < terms(g, numer) + terms(g, denom);
            if !shrinks || g.as_const(diff).is_some() {
                return None;
            }
            let q = g.div(diff, denom);
            Some(g.call(Func::Ln1p, q))
        }
        _ => None,
    }
}

/// `exp(x) − 1 → exp_m1(x)` inside a sum.
fn accurate_expm1(g: &mut Graph, ts: &[NodeId]) -> Option<NodeId> {
    let m1 = g.constant(-1.0);
    if !ts.contains(&m1) {
        return None;
    }
    let e = ts
        .iter()
        .copied()
        .find(|&t| matches!(g.node(t), Node::Call(Func::Exp, _)))?;
    let Node::Call(_, x) = g.node(e).clone() else {
        return None;
    };
    let em1 = g.call(Func::ExpM1, x);
    let rest: Vec<NodeId> = ts
        .iter()
        .copied()
        .filter(|&t| t != m1 && t != e)
        .chain([em1])
        .collect();
    Some(g.sum(&rest))
}

/// Hashable form of an operand (f64 by bits).
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Key {
    Reg(u32),
    Input(u32),
    Const(u64),
}

fn key(o: Operand) -> Key {
    match o {
        Operand::Reg(r) => Key::Reg(r),
        Operand::Input(i) => Key::Input(i),
        Operand::Const(c) => Key::Const(c.to_bits()),
    }
}

#[derive(Clone, PartialEq, Eq, Hash)]
enum OpKey {
    Bin(u8, Key, Key),
    Neg(Key),
    Powi(Key, i32),
    Powf(Key, Key),
    Call(Func, Key),
    Poly(Key, Vec<u64>),
    SinCos(Key),
}

struct Builder<'g, 'i> {
    graph: &'g mut Graph,
    inputs: &'i HashMap<SymbolId, u32>,
    lets: Vec<Let>,
    node_memo: HashMap<NodeId, Operand>,
    op_memo: HashMap<OpKey, Operand>,
    cse: bool,
}

fn lower_block(
    graph: &mut Graph,
    roots: &[NodeId],
    inputs: &HashMap<SymbolId, u32>,
    opts: &LowerOptions,
) -> Result<Block, LowerError> {
    let mut b = Builder {
        graph,
        inputs,
        lets: Vec::new(),
        node_memo: HashMap::new(),
        op_memo: HashMap::new(),
        cse: opts.cse,
    };
    let mut outputs = Vec::with_capacity(roots.len());
    for &r in roots {
        outputs.push(b.node(r)?);
    }
    let block = Block {
        lets: b.lets,
        outputs,
        fused_calls: 0,
    };
    Ok(if opts.fuse { fuse_calls(&block) } else { block })
}

/// A group of live calls on one argument that the fusion pass computes together.
#[derive(Default)]
struct CallGroup {
    sin: Option<usize>,
    cos: Option<usize>,
    tan: Option<usize>,
    ln: Option<usize>,
    log10: Option<usize>,
}

impl CallGroup {
    /// sin and cos from one `sin_cos`: both live, or tan with either of them.
    fn trig(&self) -> bool {
        let sc = usize::from(self.sin.is_some()) + usize::from(self.cos.is_some());
        sc == 2 || (sc == 1 && self.tan.is_some())
    }

    /// log10 as ln·log10(e) when ln of the argument is live anyway.
    fn logs(&self) -> bool {
        self.ln.is_some() && self.log10.is_some()
    }

    /// The first let of the group's fused members (where the shared call goes).
    fn first_trig(&self) -> Option<usize> {
        [self.sin, self.cos, self.tan].into_iter().flatten().min()
    }

    fn first_log(&self) -> Option<usize> {
        [self.ln, self.log10].into_iter().flatten().min()
    }
}

/// The call-fusion pass over a lowered block (registers renumbered in order):
///
/// - sin x and cos x, both live, become one `SinCos(x)` ([`Op::SinCos`]: `f64::sin_cos`,
///   `libm::sincos`), placed at the first of them;
/// - tan x, when sin x or cos x is live, becomes `sin x / cos x` of that `SinCos` (two calls
///   become one; the quotient is within 1.5 ulp of tan x: no cancellation);
/// - log10 x, when ln x is live, becomes `ln x · log10(e)` (one rounding more than `log10`).
///
/// Equal calls are already one register (value numbering); logarithms of different arguments
/// are not merged: `ln a − ln b → ln(a/b)` rounds a/b, which is exact only in cases the
/// graph's constant folding already covers, so no such rewrite is made. Dead lets are kept
/// and never fused. The number of calls removed is recorded in [`Block::fused_calls`].
pub fn fuse_calls(block: &Block) -> Block {
    let live = crate::eval::live_lets(block);
    let mut groups: BTreeMap<Key, CallGroup> = BTreeMap::new();
    for (k, l) in block.lets.iter().enumerate() {
        let Op::Call(f, a) = &l.op else { continue };
        if !live[k] {
            continue;
        }
        let g = groups.entry(key(*a)).or_default();
        let slot = match f {
            Func::Sin => &mut g.sin,
            Func::Cos => &mut g.cos,
            Func::Tan => &mut g.tan,
            Func::Ln => &mut g.ln,
            Func::Log10 => &mut g.log10,
            _ => continue,
        };
        slot.get_or_insert(k);
    }
    // Let index → (group key, whether the trig or the log part of that group).
    let mut member: HashMap<usize, (Key, bool)> = HashMap::new();
    let mut fused_calls = block.fused_calls;
    for (k, g) in &groups {
        if g.trig() {
            for i in [g.sin, g.cos, g.tan].into_iter().flatten() {
                member.insert(i, (*k, true));
            }
            fused_calls += [g.sin, g.cos, g.tan].iter().flatten().count() - 1;
        }
        if g.logs() {
            for i in [g.ln, g.log10].into_iter().flatten() {
                member.insert(i, (*k, false));
            }
            fused_calls += 1;
        }
    }
    if member.is_empty() {
        return block.clone();
    }
    let mut out: Vec<Let> = Vec::with_capacity(block.lets.len());
    let mut map: HashMap<u32, Operand> = HashMap::new();
    let re = |map: &HashMap<u32, Operand>, o: Operand| match o {
        Operand::Reg(r) => map[&r],
        o => o,
    };
    let push = |out: &mut Vec<Let>, op: Op| -> u32 {
        let dst = out.last().map_or(0, |l: &Let| l.dst + l.op.results());
        out.push(Let { dst, op });
        dst
    };
    for (k, l) in block.lets.iter().enumerate() {
        let Some(&(gk, trig)) = member.get(&k) else {
            let op = match &l.op {
                Op::Add(a, b) => Op::Add(re(&map, *a), re(&map, *b)),
                Op::Sub(a, b) => Op::Sub(re(&map, *a), re(&map, *b)),
                Op::Mul(a, b) => Op::Mul(re(&map, *a), re(&map, *b)),
                Op::Div(a, b) => Op::Div(re(&map, *a), re(&map, *b)),
                Op::Powf(a, b) => Op::Powf(re(&map, *a), re(&map, *b)),
                Op::Neg(a) => Op::Neg(re(&map, *a)),
                Op::Powi(a, n) => Op::Powi(re(&map, *a), *n),
                Op::Call(f, a) => Op::Call(*f, re(&map, *a)),
                Op::Poly(a, c) => Op::Poly(re(&map, *a), c.clone()),
                Op::SinCos(a) => Op::SinCos(re(&map, *a)),
            };
            let results = op.results();
            let dst = push(&mut out, op);
            for i in 0..results {
                map.insert(l.dst + i, Operand::Reg(dst + i));
            }
            continue;
        };
        let g = &groups[&gk];
        let first = if trig { g.first_trig() } else { g.first_log() };
        if first != Some(k) {
            continue; // computed with the first member of its group
        }
        let Op::Call(_, a) = &l.op else {
            unreachable!("group members are calls")
        };
        let a = re(&map, *a);
        let reg_of = |i: Option<usize>| i.map(|i| block.lets[i].dst);
        if trig {
            let sc = push(&mut out, Op::SinCos(a));
            let (s, c) = (Operand::Reg(sc), Operand::Reg(sc + 1));
            for (r, v) in [(reg_of(g.sin), s), (reg_of(g.cos), c)] {
                if let Some(r) = r {
                    map.insert(r, v);
                }
            }
            if let Some(t) = reg_of(g.tan) {
                let q = push(&mut out, Op::Div(s, c));
                map.insert(t, Operand::Reg(q));
            }
        } else {
            let ln = push(&mut out, Op::Call(Func::Ln, a));
            map.insert(reg_of(g.ln).expect("log group has ln"), Operand::Reg(ln));
            let e = Operand::Const(std::f64::consts::LOG10_E);
            let lg = push(&mut out, Op::Mul(Operand::Reg(ln), e));
            map.insert(
                reg_of(g.log10).expect("log group has log10"),
                Operand::Reg(lg),
            );
        }
    }
    let outputs = block.outputs.iter().map(|&o| re(&map, o)).collect();
    Block {
        lets: out,
        outputs,
        fused_calls,
    }
}

impl Builder<'_, '_> {
    fn emit(&mut self, op: Op) -> Operand {
        let k = match &op {
            Op::Add(a, b) | Op::Mul(a, b) => {
                let (x, y) = (key(*a).min(key(*b)), key(*a).max(key(*b)));
                OpKey::Bin(if matches!(op, Op::Add(..)) { 0 } else { 2 }, x, y)
            }
            Op::Sub(a, b) => OpKey::Bin(1, key(*a), key(*b)),
            Op::Div(a, b) => OpKey::Bin(3, key(*a), key(*b)),
            Op::Neg(a) => OpKey::Neg(key(*a)),
            Op::Powi(a, n) => OpKey::Powi(key(*a), *n),
            Op::Powf(a, b) => OpKey::Powf(key(*a), key(*b)),
            Op::Call(f, a) => OpKey::Call(*f, key(*a)),
            Op::Poly(a, c) => OpKey::Poly(key(*a), c.iter().map(|x| x.to_bits()).collect()),
            Op::SinCos(a) => OpKey::SinCos(key(*a)),
        };
        if self.cse {
            if let Some(&o) = self.op_memo.get(&k) {
                return o;
            }
        }
        let dst = self.lets.len() as u32;
        self.lets.push(Let { dst, op });
        let o = Operand::Reg(dst);
        self.op_memo.insert(k, o);
        o
    }

    fn node(&mut self, id: NodeId) -> Result<Operand, LowerError> {
        if let Some(&o) = self.node_memo.get(&id) {
            if self.cse {
                return Ok(o);
            }
        }
        let o = self.node_uncached(id)?;
        self.node_memo.insert(id, o);
        Ok(o)
    }

    fn node_uncached(&mut self, id: NodeId) -> Result<Operand, LowerError> {
        Ok(match self.graph.node(id).clone() {
            Node::Const(b) => Operand::Const(f64::from_bits(b)),
            Node::Sym(s) => match self.inputs.get(&s) {
                Some(&i) => Operand::Input(i),
                None => {
                    return Err(LowerError::FreeSymbol(
                        self.graph.symbol_name(s).to_string(),
                    ))
                }
            },
            Node::Add(ts) => {
                let mut pos = Vec::new();
                let mut neg = Vec::new();
                for &t in ts.iter() {
                    let (c, rest) = self.graph.split_coeff(t);
                    if c < 0.0 {
                        let mag = match rest {
                            Some(r) => self.graph.scale(-c, r),
                            None => self.graph.constant(-c),
                        };
                        neg.push(mag);
                    } else {
                        pos.push(t);
                    }
                }
                // Constants last: `x + c` reads better and shares prefixes.
                let is_c = |g: &Graph, n: &NodeId| g.as_const(*n).is_some();
                pos.sort_by_key(|n| is_c(self.graph, n));
                neg.sort_by_key(|n| is_c(self.graph, n));
                let mut acc: Option<Operand> = None;
                for t in pos {
                    let v = self.node(t)?;
                    acc = Some(match acc {
                        None => v,
                        Some(a) => self.emit(Op::Add(a, v)),
                    });
                }
                match acc {
                    Some(mut a) => {
                        for t in neg {
                            let v = self.node(t)?;
                            a = self.emit(Op::Sub(a, v));
                        }
                        a
                    }
                    None => {
                        let mut s: Option<Operand> = None;
                        for t in neg {
                            let v = self.node(t)?;
                            s = Some(match s {
                                None => v,
                                Some(a) => self.emit(Op::Add(a, v)),
                            });
                        }
                        let s = s.unwrap_or(Operand::Const(0.0));
                        self.emit(Op::Neg(s))
                    }
                }
            }
            Node::Mul(fs) => {
                let mut coeff = 1.0;
                let mut num = Vec::new();
                let mut den = Vec::new();
                for &f in fs.iter() {
                    match self.graph.node(f).clone() {
                        Node::Const(b) => coeff *= f64::from_bits(b),
                        Node::Pow(b, n) if n < 0 => den.push(self.graph.powi(b, -n)),
                        _ => num.push(f),
                    }
                }
                let mut acc: Option<Operand> = None;
                for f in num {
                    let v = self.node(f)?;
                    acc = Some(match acc {
                        None => v,
                        Some(a) => self.emit(Op::Mul(a, v)),
                    });
                }
                let negate = coeff == -1.0;
                if coeff != 1.0 && !negate {
                    acc = Some(match acc {
                        None => Operand::Const(coeff),
                        Some(a) => self.emit(Op::Mul(Operand::Const(coeff), a)),
                    });
                }
                let mut d: Option<Operand> = None;
                for f in den {
                    let v = self.node(f)?;
                    d = Some(match d {
                        None => v,
                        Some(a) => self.emit(Op::Mul(a, v)),
                    });
                }
                let v = match (acc, d) {
                    (Some(a), Some(d)) => self.emit(Op::Div(a, d)),
                    (None, Some(d)) => self.emit(Op::Div(Operand::Const(1.0), d)),
                    (Some(a), None) => a,
                    (None, None) => Operand::Const(1.0),
                };
                if negate {
                    self.emit(Op::Neg(v))
                } else {
                    v
                }
            }
            Node::Pow(b, n) => {
                if n < 0 {
                    let p = self.graph.powi(b, -n);
                    let v = self.node(p)?;
                    self.emit(Op::Div(Operand::Const(1.0), v))
                } else if n <= 16 {
                    if n % 2 == 0 {
                        let h = self.graph.powi(b, n / 2);
                        let v = self.node(h)?;
                        self.emit(Op::Mul(v, v))
                    } else {
                        let h = self.graph.powi(b, n - 1);
                        let v = self.node(h)?;
                        let x = self.node(b)?;
                        self.emit(Op::Mul(v, x))
                    }
                } else {
                    let x = self.node(b)?;
                    self.emit(Op::Powi(x, n))
                }
            }
            Node::Powf(a, b) => {
                let x = self.node(a)?;
                let y = self.node(b)?;
                self.emit(Op::Powf(x, y))
            }
            Node::Call(f, a) => {
                let x = self.node(a)?;
                self.emit(Op::Call(f, x))
            }
            Node::Poly(x, c) => {
                let v = self.node(x)?;
                self.emit(Op::Poly(v, c.iter().map(|b| f64::from_bits(*b)).collect()))
            }
            Node::Apply(f, n, a) => {
                // Not expanded (no kernel branch applies): use the closed form.
                let e = self.graph.kernel_closed_form(f, n, a);
                self.node(e)?
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::Evaluator;
    use crate::parse::{parse_str, Scope};

    /// Lowers `src` (over x and y) with and without the fusion pass.
    fn lowered(src: &str) -> (Program, Program) {
        let mut g = Graph::new();
        let mut scope = Scope::new();
        let (x, y) = (g.symbol("x"), g.symbol("y"));
        scope.insert("x".into(), g.sym(x));
        scope.insert("y".into(), g.sym(y));
        let e = parse_str(&mut g, src, &scope).expect("parses");
        let ins = [("x".to_string(), x), ("y".to_string(), y)];
        let outs = [("f".to_string(), e)];
        let fused = lower(&mut g, &ins, &outs, &[], &LowerOptions::default()).expect("lowers");
        let opts = LowerOptions {
            fuse: false,
            ..LowerOptions::default()
        };
        let plain = lower(&mut g, &ins, &outs, &[], &opts).expect("lowers");
        (fused, plain)
    }

    fn calls(p: &Program) -> Vec<(&'static str, usize)> {
        let c = p.fallback.op_counts();
        c.calls.into_iter().collect()
    }

    /// Fused and unfused agree to a few ulps at a few points.
    fn agree(a: &Program, b: &Program) {
        let (mut ea, mut eb) = (Evaluator::new(a), Evaluator::new(b));
        for x in [0.3, -1.1, 2.0, 0.05] {
            let (u, v) = (ea.eval_vec(&[x, 0.7])[0], eb.eval_vec(&[x, 0.7])[0]);
            assert!(
                (u - v).abs() <= 1e-14 * v.abs().max(1.0),
                "{u} vs {v} at {x}"
            );
        }
    }

    #[test]
    fn sin_cos_and_tan_of_one_argument_lower_to_one_sin_cos() {
        let (fused, plain) = lowered("sin(x + y) * y + cos(x + y) - tan(x + y) / y");
        assert_eq!(calls(&plain), [("cos", 1), ("sin", 1), ("tan", 1)]);
        assert_eq!(calls(&fused), [("sin_cos", 1)]);
        let c = fused.fallback.op_counts();
        assert_eq!((c.transcendental_unfused(), c.transcendental()), (3, 1));
        assert_eq!(c.transcendental_label(), "3 → 1");
        // The tan became the quotient of the two halves.
        let sc = fused
            .fallback
            .lets
            .iter()
            .find(|l| matches!(l.op, Op::SinCos(_)))
            .expect("one sin_cos")
            .dst;
        let (s, c) = (Operand::Reg(sc), Operand::Reg(sc + 1));
        assert!(fused.fallback.lets.iter().any(|l| l.op == Op::Div(s, c)));
        agree(&fused, &plain);
    }

    #[test]
    fn tan_with_only_sin_or_cos_live_still_fuses_but_alone_does_not() {
        let (fused, plain) = lowered("sin(x) + tan(x)");
        assert_eq!(calls(&fused), [("sin_cos", 1)]);
        agree(&fused, &plain);
        let (fused, _) = lowered("tan(x) + cos(y)");
        assert_eq!(calls(&fused), [("cos", 1), ("tan", 1)]);
        assert_eq!(fused.fallback.fused_calls, 0);
    }

    #[test]
    fn log10_shares_a_live_ln_and_different_arguments_stay_apart() {
        let (fused, plain) = lowered("ln(x * x + 1.5) * y + log10(x * x + 1.5)");
        assert_eq!(calls(&fused), [("ln", 1)]);
        assert_eq!(fused.fallback.fused_calls, 1);
        agree(&fused, &plain);
        // ln a − ln b stays two calls: a/b would round.
        let (fused, _) = lowered("ln(x * x + 1.5) - ln(y * y + 2.5)");
        assert_eq!(calls(&fused), [("ln", 2)]);
    }

    #[test]
    fn fused_registers_are_numbered_in_definition_order() {
        let (fused, _) = lowered("cos(x) * sin(y) + sin(x) * cos(y) + tan(x)");
        let mut next = 0;
        for l in &fused.fallback.lets {
            assert_eq!(l.dst, next, "{:?}", fused.fallback.lets);
            next += l.op.results();
        }
        assert_eq!(calls(&fused), [("sin_cos", 2)]);
    }
}
