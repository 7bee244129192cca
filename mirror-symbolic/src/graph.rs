//! The hash-consed expression graph and its canonicalising constructors.
//!
//! Every node is interned: building the same expression twice yields the same [`NodeId`], so
//! common subexpressions are shared by construction. Constructors simplify as they build,
//! into canonical forms that never change a finite value:
//!
//! - constants fold; `x + 0`, `x·1`, `x^1` vanish; `x·0` is 0 (0 absorbs);
//! - sums and products are flattened n-ary nodes whose operands are sorted by id;
//! - like terms collect (`2x + 3x → 5x`) and powers merge (`x²·x⁻¹ → x`, `(x²)³ → x⁶`);
//! - `−x` is `(−1)·x`, so double negation disappears; `a − b` is `a + (−1)·b`, `a/b` is
//!   `a·b⁻¹`;
//! - odd and even functions absorb a sign: `sin(−x) → −sin(x)`, `cos(−x) → cos(x)`.
//!
//! Some rules can turn a NaN of the original into a number (`x/x → 1` at `x = 0`, `sqrt(x)² → x`
//! for `x < 0`): the graph treats expressions as the analytic functions they denote.
//!
//! Determinism: node ids are assigned in construction order, operands are ordered by id,
//! and no `HashMap` iteration order is ever observed (maps are used for lookup only).
//!
//! Bounded work: a graph holds at most [`Graph::node_budget`] nodes with at most
//! [`Graph::operand_budget`] operands and coefficients in total (defaults
//! [`DEFAULT_NODE_BUDGET`], [`DEFAULT_OPERAND_BUDGET`]). A constructor that would pass the
//! budget returns a NaN constant instead and marks the graph [exhausted](Graph::exhausted);
//! derivatives and rewrites of an exhausted graph stop at once. An exhausted graph's results
//! are meaningless: whoever builds on a graph checks [`Graph::exhausted`] after each stage and
//! reports an error.

use std::collections::{BTreeMap, HashMap};

use crate::program::Func;

/// Index of an interned node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub u32);

/// Index of an interned symbol name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SymbolId(pub u32);

/// Index of a user function (a kernel such as γ) registered in the graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FnId(pub u32);

/// One expression node.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A constant, stored as canonical `f64` bits (−0 is stored as +0).
    Const(u64),
    /// A free symbol: an input or a not-yet-substituted parameter.
    Sym(SymbolId),
    /// A sum of ≥ 2 terms, sorted by id, no nested sums, at most one constant.
    Add(Box<[NodeId]>),
    /// A product of ≥ 2 factors, sorted by id, no nested products, at most one constant.
    Mul(Box<[NodeId]>),
    /// `base^n` for an integer `n ∉ {0, 1, i32::MIN}`; the base is not a constant, and is a
    /// product only when distributing the power would overflow its coefficient.
    Pow(NodeId, i32),
    /// `base^exponent` for a real exponent.
    Powf(NodeId, NodeId),
    /// A function of the language applied to an argument.
    Call(Func, NodeId),
    /// The `order`-th derivative of a user function, applied to an argument.
    Apply(FnId, u8, NodeId),
    /// `Σ c[k]·x^k` (a truncated series), coefficients as canonical `f64` bits.
    Poly(NodeId, Box<[u64]>),
}

/// A user function `name(var) = body`, referenced by [`Node::Apply`].
#[derive(Clone, Debug)]
pub struct FnDef {
    /// The function's name (for printing).
    pub name: String,
    /// Its bound variable.
    pub var: SymbolId,
    /// Its body, an expression in `var` (and constants).
    pub body: NodeId,
}

/// Default [`Graph::node_budget`]: 250 000 nodes. A built-in design interns about 700
/// (γ, its derivatives, the plant, the controller, its series variants and the checks), the
/// `mirror bench` synthetic γ of 256 strips 28 000, and a γ at the parser's size limit
/// ([`crate::parse::MAX_NODES`]) of that kind about 90 000.
pub const DEFAULT_NODE_BUDGET: usize = 250_000;

/// Default [`Graph::operand_budget`]: 2 000 000 operand references and polynomial
/// coefficients summed over all nodes (built-in designs ≈ 1 600, the 256-strip synthetic γ
/// ≈ 85 000). Products of many factors pass it first: each derivative of an n-factor product
/// is n products of n factors. A derivation that reaches it has used about 25 MB and 2–3 s
/// (debug build).
pub const DEFAULT_OPERAND_BUDGET: usize = 2_000_000;

/// The interning arena of nodes and symbols, with memo tables for derivatives.
#[derive(Clone, Debug)]
pub struct Graph {
    nodes: Vec<Node>,
    index: HashMap<Node, NodeId>,
    symbols: Vec<String>,
    symbol_index: HashMap<String, SymbolId>,
    functions: Vec<FnDef>,
    named: BTreeMap<SymbolId, f64>,
    pub(crate) diff_memo: HashMap<(NodeId, SymbolId), NodeId>,
    operands: usize,
    node_budget: usize,
    operand_budget: usize,
    exhausted: bool,
}

impl Default for Graph {
    fn default() -> Self {
        Graph {
            nodes: Vec::new(),
            index: HashMap::new(),
            symbols: Vec::new(),
            symbol_index: HashMap::new(),
            functions: Vec::new(),
            named: BTreeMap::new(),
            diff_memo: HashMap::new(),
            operands: 0,
            node_budget: DEFAULT_NODE_BUDGET,
            operand_budget: DEFAULT_OPERAND_BUDGET,
            exhausted: false,
        }
    }
}

/// Operand references and coefficients a node stores.
fn operand_count(node: &Node) -> usize {
    match node {
        Node::Const(_) | Node::Sym(_) => 0,
        Node::Add(xs) | Node::Mul(xs) => xs.len(),
        Node::Pow(..) | Node::Call(..) | Node::Apply(..) => 1,
        Node::Powf(..) => 2,
        Node::Poly(_, c) => 1 + c.len(),
    }
}

fn canon_bits(x: f64) -> u64 {
    if x == 0.0 {
        0f64.to_bits()
    } else if x.is_nan() {
        f64::NAN.to_bits()
    } else {
        x.to_bits()
    }
}

impl Graph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of interned nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether no node has been interned yet.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The node behind an id.
    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.0 as usize]
    }

    /// Total operand references and coefficients of the interned nodes.
    pub fn operand_total(&self) -> usize {
        self.operands
    }

    /// The most nodes this graph interns before it is exhausted.
    pub fn node_budget(&self) -> usize {
        self.node_budget
    }

    /// The most operand references and coefficients (summed over nodes) before it is
    /// exhausted.
    pub fn operand_budget(&self) -> usize {
        self.operand_budget
    }

    /// Sets both budgets (for tests and callers that need less or more room).
    pub fn set_budget(&mut self, nodes: usize, operands: usize) {
        self.node_budget = nodes;
        self.operand_budget = operands;
    }

    /// Whether a constructor hit a budget: every result built since is meaningless.
    pub fn exhausted(&self) -> bool {
        self.exhausted
    }

    /// The NaN constant an exhausted graph hands out (interned even past the budget).
    pub(crate) fn poison(&mut self) -> NodeId {
        let nan = Node::Const(canon_bits(f64::NAN));
        if let Some(&id) = self.index.get(&nan) {
            return id;
        }
        self.push(nan)
    }

    fn push(&mut self, node: Node) -> NodeId {
        let id = NodeId(self.nodes.len() as u32);
        self.operands += operand_count(&node);
        self.nodes.push(node.clone());
        self.index.insert(node, id);
        id
    }

    fn intern(&mut self, node: Node) -> NodeId {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        if self.exhausted
            || self.nodes.len() >= self.node_budget
            || self.operands + operand_count(&node) > self.operand_budget
        {
            self.exhausted = true;
            return self.poison();
        }
        self.push(node)
    }

    /// Interns a symbol name.
    pub fn symbol(&mut self, name: &str) -> SymbolId {
        if let Some(&s) = self.symbol_index.get(name) {
            return s;
        }
        let s = SymbolId(self.symbols.len() as u32);
        self.symbols.push(name.to_string());
        self.symbol_index.insert(name.to_string(), s);
        s
    }

    /// Looks a symbol up without interning it.
    pub fn find_symbol(&self, name: &str) -> Option<SymbolId> {
        self.symbol_index.get(name).copied()
    }

    /// The name of a symbol.
    pub fn symbol_name(&self, s: SymbolId) -> &str {
        &self.symbols[s.0 as usize]
    }

    /// Registers a user function `name(var) = body`.
    pub fn define_function(&mut self, name: &str, var: SymbolId, body: NodeId) -> FnId {
        let id = FnId(self.functions.len() as u32);
        self.functions.push(FnDef {
            name: name.to_string(),
            var,
            body,
        });
        id
    }

    /// The definition of a user function.
    pub fn function(&self, f: FnId) -> &FnDef {
        &self.functions[f.0 as usize]
    }

    // ----- leaves -----

    /// A constant node.
    pub fn constant(&mut self, x: f64) -> NodeId {
        self.intern(Node::Const(canon_bits(x)))
    }

    /// A symbol node.
    pub fn sym(&mut self, s: SymbolId) -> NodeId {
        self.intern(Node::Sym(s))
    }

    /// A symbol node by name.
    pub fn var(&mut self, name: &str) -> NodeId {
        let s = self.symbol(name);
        self.sym(s)
    }

    /// The value of a constant node, if it is one.
    pub fn as_const(&self, id: NodeId) -> Option<f64> {
        match self.node(id) {
            Node::Const(b) => Some(f64::from_bits(*b)),
            _ => None,
        }
    }

    /// Splits a term into (numeric coefficient, rest): `3·x·y → (3, x·y)`.
    pub fn split_coeff(&mut self, id: NodeId) -> (f64, Option<NodeId>) {
        match self.node(id).clone() {
            Node::Const(b) => (f64::from_bits(b), None),
            Node::Mul(fs) => {
                let mut c = 1.0;
                let mut rest = Vec::with_capacity(fs.len());
                for &f in fs.iter() {
                    match self.as_const(f) {
                        Some(k) => c *= k,
                        None => rest.push(f),
                    }
                }
                if c == 1.0 {
                    return (1.0, Some(id));
                }
                let r = match rest.len() {
                    0 => None,
                    1 => Some(rest[0]),
                    _ => Some(self.intern(Node::Mul(rest.into_boxed_slice()))),
                };
                (c, r)
            }
            _ => (1.0, Some(id)),
        }
    }

    // ----- arithmetic -----

    /// `a + b`.
    pub fn add(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.sum(&[a, b])
    }

    /// `a − b`.
    pub fn sub(&mut self, a: NodeId, b: NodeId) -> NodeId {
        let nb = self.neg(b);
        self.sum(&[a, nb])
    }

    /// `−a`.
    pub fn neg(&mut self, a: NodeId) -> NodeId {
        let m1 = self.constant(-1.0);
        self.product(&[m1, a])
    }

    /// `a · b`.
    pub fn mul(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.product(&[a, b])
    }

    /// `a / b`.
    pub fn div(&mut self, a: NodeId, b: NodeId) -> NodeId {
        let rb = self.powi(b, -1);
        self.product(&[a, rb])
    }

    /// `c · a` for a numeric `c`.
    pub fn scale(&mut self, c: f64, a: NodeId) -> NodeId {
        let k = self.constant(c);
        self.product(&[k, a])
    }

    /// The canonical sum of `terms`.
    pub fn sum(&mut self, terms: &[NodeId]) -> NodeId {
        let mut flat = Vec::with_capacity(terms.len());
        for &t in terms {
            match self.node(t) {
                Node::Add(ts) => flat.extend_from_slice(ts),
                _ => flat.push(t),
            }
        }
        let mut constant = 0.0;
        // base → coefficient; BTreeMap keeps the id order deterministic.
        let mut like: BTreeMap<NodeId, f64> = BTreeMap::new();
        for t in flat {
            match self.split_coeff(t) {
                (c, None) => constant += c,
                (c, Some(base)) => *like.entry(base).or_insert(0.0) += c,
            }
        }
        let mut out = Vec::with_capacity(like.len() + 1);
        if constant != 0.0 || constant.is_nan() {
            out.push(self.constant(constant));
        }
        for (base, c) in like {
            if c == 0.0 {
                continue;
            }
            if c == 1.0 {
                out.push(base);
            } else {
                let k = self.constant(c);
                out.push(self.product(&[k, base]));
            }
        }
        match out.len() {
            0 => self.constant(0.0),
            1 => out[0],
            _ => {
                out.sort();
                self.intern(Node::Add(out.into_boxed_slice()))
            }
        }
    }

    /// The canonical product of `factors`.
    pub fn product(&mut self, factors: &[NodeId]) -> NodeId {
        let mut flat = Vec::with_capacity(factors.len());
        for &f in factors {
            match self.node(f) {
                Node::Mul(fs) => flat.extend_from_slice(fs),
                _ => flat.push(f),
            }
        }
        let mut coeff = 1.0;
        let mut powers: BTreeMap<NodeId, i64> = BTreeMap::new();
        for f in flat {
            match self.node(f).clone() {
                Node::Const(b) => coeff *= f64::from_bits(b),
                Node::Pow(base, n) => *powers.entry(base).or_insert(0) += n as i64,
                _ => *powers.entry(f).or_insert(0) += 1,
            }
        }
        if coeff == 0.0 {
            return self.constant(0.0);
        }
        let mut out = Vec::with_capacity(powers.len() + 1);
        for (base, n) in powers {
            if n == 0 {
                continue;
            }
            // ±i32::MAX, never i32::MIN: printing and lowering negate exponents.
            let n = n.clamp(-(i32::MAX as i64), i32::MAX as i64) as i32;
            let p = self.powi(base, n);
            match self.node(p).clone() {
                // Folding can produce constants or products (e.g. sqrt(x)^2 → x·…).
                Node::Const(b) => coeff *= f64::from_bits(b),
                Node::Mul(fs) => {
                    for &f in fs.iter() {
                        match self.as_const(f) {
                            Some(k) => coeff *= k,
                            None => out.push(f),
                        }
                    }
                }
                _ => out.push(p),
            }
        }
        if out.len() > 1 {
            // A folded power may have reintroduced a base already present: merge again.
            let mut seen = std::collections::BTreeSet::new();
            let dup = out.iter().any(|f| {
                let base = match self.node(*f) {
                    Node::Pow(b, _) => *b,
                    _ => *f,
                };
                !seen.insert(base)
            });
            if dup {
                let k = self.constant(coeff);
                out.push(k);
                return self.product(&out);
            }
        }
        if coeff == 0.0 {
            return self.constant(0.0);
        }
        if coeff != 1.0 {
            out.push(self.constant(coeff));
        }
        match out.len() {
            0 => self.constant(1.0),
            1 => out[0],
            _ => {
                out.sort();
                self.intern(Node::Mul(out.into_boxed_slice()))
            }
        }
    }

    /// `a^n` for an integer `n`.
    pub fn powi(&mut self, a: NodeId, n: i32) -> NodeId {
        if n == 0 {
            return self.constant(1.0);
        }
        if n == 1 {
            return a;
        }
        match self.node(a).clone() {
            Node::Const(b) => self.constant(f64::from_bits(b).powi(n)),
            Node::Pow(base, m) => match m.checked_mul(n) {
                Some(k) if k != i32::MIN => self.powi(base, k),
                _ => self.intern(Node::Pow(a, n)),
            },
            Node::Mul(fs) => {
                // (c·x)^n = cⁿ·xⁿ, unless cⁿ overflows (or underflows to 0), which would turn a
                // finite value into inf·0 = NaN: then the power stays undistributed.
                let c: f64 = fs.iter().filter_map(|&f| self.as_const(f)).product();
                let cn = c.powi(n);
                if !cn.is_finite() || cn == 0.0 {
                    return self.intern(Node::Pow(a, n));
                }
                let parts: Vec<NodeId> = fs.iter().map(|&f| self.powi(f, n)).collect();
                self.product(&parts)
            }
            Node::Call(Func::Sqrt, x) if n % 2 == 0 => self.powi(x, n / 2),
            Node::Call(Func::Abs, x) if n % 2 == 0 => self.powi(x, n),
            _ => self.intern(Node::Pow(a, n)),
        }
    }

    /// `a^b` for a real exponent.
    pub fn powf(&mut self, a: NodeId, b: NodeId) -> NodeId {
        if let Some(e) = self.as_const(b) {
            if e.fract() == 0.0 && e.abs() <= 1024.0 {
                return self.powi(a, e as i32);
            }
            if e == 0.5 {
                return self.call(Func::Sqrt, a);
            }
            if let Some(x) = self.as_const(a) {
                return self.constant(x.powf(e));
            }
        }
        self.intern(Node::Powf(a, b))
    }

    /// `f(a)`, with constant folding, parity rules and a few exact inverses.
    pub fn call(&mut self, f: Func, a: NodeId) -> NodeId {
        if let Some(x) = self.as_const(a) {
            return self.constant(f.apply(x));
        }
        let (c, rest) = self.split_coeff(a);
        if c < 0.0 {
            if let Some(r) = rest {
                let pos = self.scale(-c, r);
                match f {
                    Func::Sin | Func::Tan | Func::Asin | Func::Atan | Func::Sinh | Func::Tanh => {
                        let v = self.call(f, pos);
                        return self.neg(v);
                    }
                    Func::Cos | Func::Cosh | Func::Abs => return self.call(f, pos),
                    _ => {}
                }
            }
        }
        match (f, self.node(a).clone()) {
            (Func::Ln, Node::Call(Func::Exp, x)) => return x,
            (Func::Exp, Node::Call(Func::Ln, x)) => return x,
            (Func::Abs, Node::Call(Func::Abs, _)) => return a,
            (Func::Abs, Node::Pow(_, n)) if n % 2 == 0 => return a,
            (Func::Sqrt, Node::Pow(x, 2)) => return self.call(Func::Abs, x),
            _ => {}
        }
        self.intern(Node::Call(f, a))
    }

    /// The `order`-th derivative of user function `f` applied to `a`.
    pub fn apply(&mut self, f: FnId, order: u8, a: NodeId) -> NodeId {
        self.intern(Node::Apply(f, order, a))
    }

    /// The polynomial `Σ c[k]·x^k`.
    pub fn poly(&mut self, x: NodeId, coeffs: &[f64]) -> NodeId {
        let mut c: Vec<f64> = coeffs.to_vec();
        while c.len() > 1 && *c.last().unwrap_or(&1.0) == 0.0 {
            c.pop();
        }
        match c.len() {
            0 => self.constant(0.0),
            1 => self.constant(c[0]),
            _ => {
                if let Some(v) = self.as_const(x) {
                    let y = c.iter().rev().fold(0.0, |acc, &k| acc * v + k);
                    return self.constant(y);
                }
                let bits = c.into_iter().map(canon_bits).collect();
                self.intern(Node::Poly(x, bits))
            }
        }
    }

    // ----- queries -----

    /// The direct operands of a node.
    pub fn children(&self, id: NodeId) -> Vec<NodeId> {
        match self.node(id) {
            Node::Const(_) | Node::Sym(_) => vec![],
            Node::Add(xs) | Node::Mul(xs) => xs.to_vec(),
            Node::Pow(a, _) | Node::Call(_, a) | Node::Apply(_, _, a) | Node::Poly(a, _) => {
                vec![*a]
            }
            Node::Powf(a, b) => vec![*a, *b],
        }
    }

    /// Nodes reachable from `roots`, children before parents, in a deterministic order.
    pub fn topo_order(&self, roots: &[NodeId]) -> Vec<NodeId> {
        let mut seen = vec![false; self.nodes.len()];
        let mut out = Vec::new();
        // Iterative post-order DFS (no recursion: deep graphs must not overflow the stack).
        let mut stack: Vec<(NodeId, bool)> = roots.iter().rev().map(|&r| (r, false)).collect();
        while let Some((id, expanded)) = stack.pop() {
            if expanded {
                out.push(id);
                continue;
            }
            if seen[id.0 as usize] {
                continue;
            }
            seen[id.0 as usize] = true;
            stack.push((id, true));
            for c in self.children(id).into_iter().rev() {
                if !seen[c.0 as usize] {
                    stack.push((c, false));
                }
            }
        }
        out
    }

    /// Whether `id` depends on symbol `s` (kernel applications through their arguments).
    pub fn depends_on(&self, id: NodeId, s: SymbolId) -> bool {
        self.topo_order(&[id])
            .into_iter()
            .any(|n| matches!(self.node(n), Node::Sym(x) if *x == s))
    }

    /// The free symbols of `id`, in id order.
    pub fn free_symbols(&self, id: NodeId) -> Vec<SymbolId> {
        let mut v: Vec<SymbolId> = self
            .topo_order(&[id])
            .into_iter()
            .filter_map(|n| match self.node(n) {
                Node::Sym(s) => Some(*s),
                _ => None,
            })
            .collect();
        v.sort();
        v.dedup();
        v
    }

    /// Number of distinct nodes reachable from `roots` (a size measure).
    pub fn dag_size(&self, roots: &[NodeId]) -> usize {
        self.topo_order(roots).len()
    }

    /// The number of distinct nodes reachable from `root` and the depth of the deepest path
    /// from it to a leaf (a leaf alone has depth 1).
    pub fn size_and_depth(&self, root: NodeId) -> (usize, usize) {
        let order = self.topo_order(&[root]);
        let mut depth: HashMap<NodeId, usize> = HashMap::with_capacity(order.len());
        for &id in &order {
            let d = 1 + self
                .children(id)
                .iter()
                .map(|c| depth.get(c).copied().unwrap_or(0))
                .max()
                .unwrap_or(0);
            depth.insert(id, d);
        }
        (order.len(), depth.get(&root).copied().unwrap_or(0))
    }

    /// A named constant: the symbol `name` bound to `value`. The simplifier treats it as a
    /// symbol (nothing is folded into it, so the emitted code names it), every evaluator of
    /// the graph and lowering use the value (a lowered program refers to it by name,
    /// [`crate::Operand::Named`]). Binding a name again rebinds it.
    pub fn named_constant(&mut self, name: &str, value: f64) -> NodeId {
        let s = self.symbol(name);
        self.named.insert(s, value);
        self.sym(s)
    }

    /// The value a named constant's symbol is bound to ([`Graph::named_constant`]).
    pub fn named_value(&self, s: SymbolId) -> Option<f64> {
        self.named.get(&s).copied()
    }

    /// Whether any named constant is bound ([`Graph::named_constant`]).
    pub fn has_named_constants(&self) -> bool {
        !self.named.is_empty()
    }

    /// Evaluates `ids` at f64 with `env` giving each symbol's value (kernels expanded on the
    /// fly); a named constant not in `env` has its bound value. Missing symbols evaluate to
    /// NaN.
    pub fn eval_many(&mut self, ids: &[NodeId], env: &BTreeMap<SymbolId, f64>) -> Vec<f64> {
        let expanded: Vec<NodeId> = ids.iter().map(|&i| self.expand_kernels(i)).collect();
        let order = self.topo_order(&expanded);
        let mut val: HashMap<NodeId, f64> = HashMap::with_capacity(order.len());
        for id in order {
            let v = match self.node(id) {
                Node::Const(b) => f64::from_bits(*b),
                Node::Sym(s) => env
                    .get(s)
                    .or_else(|| self.named.get(s))
                    .copied()
                    .unwrap_or(f64::NAN),
                Node::Add(ts) => ts.iter().map(|t| val[t]).sum(),
                Node::Mul(fs) => fs.iter().map(|f| val[f]).product(),
                Node::Pow(a, n) => val[a].powi(*n),
                Node::Powf(a, b) => val[a].powf(val[b]),
                Node::Call(f, a) => f.apply(val[a]),
                Node::Apply(..) => f64::NAN,
                Node::Poly(x, c) => {
                    let x = val[x];
                    c.iter()
                        .rev()
                        .fold(0.0, |acc, &k| acc * x + f64::from_bits(k))
                }
            };
            val.insert(id, v);
        }
        expanded.iter().map(|e| val[e]).collect()
    }

    /// Evaluates one node at f64.
    pub fn eval(&mut self, id: NodeId, env: &BTreeMap<SymbolId, f64>) -> f64 {
        self.eval_many(&[id], env)[0]
    }
}
