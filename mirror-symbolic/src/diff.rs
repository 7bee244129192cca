//! Differentiation, substitution and kernel expansion on the graph.
//!
//! Derivatives are memoised per (node, symbol), so an n-th derivative costs n passes over
//! shared structure, never a tree walk. All traversals are iterative or bounded by the
//! graph's depth, which the parser limits.

use std::collections::{BTreeMap, HashMap};

use crate::graph::{Graph, Node, NodeId, SymbolId};
use crate::program::Func;

impl Graph {
    /// Rebuilds node `id` with new children through the canonicalising constructors.
    pub(crate) fn rebuild(&mut self, id: NodeId, kids: &[NodeId]) -> NodeId {
        match self.node(id).clone() {
            Node::Const(_) | Node::Sym(_) => id,
            Node::Add(_) => self.sum(kids),
            Node::Mul(_) => self.product(kids),
            Node::Pow(_, n) => self.powi(kids[0], n),
            Node::Powf(_, _) => self.powf(kids[0], kids[1]),
            Node::Call(f, _) => self.call(f, kids[0]),
            Node::Apply(f, n, _) => self.apply(f, n, kids[0]),
            Node::Poly(_, c) => {
                let c: Vec<f64> = c.iter().map(|b| f64::from_bits(*b)).collect();
                self.poly(kids[0], &c)
            }
        }
    }

    /// Rewrites every node of `root` bottom-up with `f`, which sees the node rebuilt on its
    /// rewritten children and may replace it.
    pub fn rewrite(
        &mut self,
        root: NodeId,
        mut f: impl FnMut(&mut Graph, NodeId) -> NodeId,
    ) -> NodeId {
        let order = self.topo_order(&[root]);
        let mut map: HashMap<NodeId, NodeId> = HashMap::with_capacity(order.len());
        for id in order {
            if self.exhausted() {
                return self.poison();
            }
            let kids: Vec<NodeId> = self.children(id).iter().map(|c| map[c]).collect();
            let same = kids == self.children(id);
            let rebuilt = if same { id } else { self.rebuild(id, &kids) };
            let out = f(self, rebuilt);
            map.insert(id, out);
        }
        map[&root]
    }

    /// Substitutes symbols by expressions: `θ → −θ`, parameters → constants.
    pub fn substitute(&mut self, root: NodeId, map: &BTreeMap<SymbolId, NodeId>) -> NodeId {
        self.rewrite(root, |g, id| match g.node(id) {
            Node::Sym(s) => map.get(s).copied().unwrap_or(id),
            _ => id,
        })
    }

    /// Replaces every kernel application `f⁽ⁿ⁾(a)` by the n-th derivative of `f`'s body at `a`.
    pub fn expand_kernels(&mut self, root: NodeId) -> NodeId {
        self.rewrite(root, |g, id| match g.node(id).clone() {
            Node::Apply(f, n, a) => g.kernel_closed_form(f, n, a),
            _ => id,
        })
    }

    /// The closed form of `f⁽ⁿ⁾(a)`.
    pub fn kernel_closed_form(&mut self, f: crate::graph::FnId, n: u8, a: NodeId) -> NodeId {
        let def = self.function(f).clone();
        let d = self.derivative_n(def.body, def.var, n as usize);
        let mut m = BTreeMap::new();
        m.insert(def.var, a);
        self.substitute(d, &m)
    }

    /// The `n`-th partial derivative of `id` with respect to `s`.
    pub fn derivative_n(&mut self, id: NodeId, s: SymbolId, n: usize) -> NodeId {
        let mut d = id;
        for _ in 0..n {
            if self.exhausted() {
                return self.poison();
            }
            d = self.derivative(d, s);
        }
        d
    }

    /// The partial derivative of `id` with respect to `s` (memoised).
    pub fn derivative(&mut self, root: NodeId, s: SymbolId) -> NodeId {
        if let Some(&d) = self.diff_memo.get(&(root, s)) {
            return d;
        }
        let order = self.topo_order(&[root]);
        for id in order {
            if self.exhausted() {
                return self.poison();
            }
            if self.diff_memo.contains_key(&(id, s)) {
                continue;
            }
            let d = self.derivative_step(id, s);
            self.diff_memo.insert((id, s), d);
        }
        self.diff_memo[&(root, s)]
    }

    fn d(&self, id: NodeId, s: SymbolId) -> NodeId {
        self.diff_memo[&(id, s)]
    }

    /// One differentiation rule, assuming the children's derivatives are memoised.
    fn derivative_step(&mut self, id: NodeId, s: SymbolId) -> NodeId {
        let zero = self.constant(0.0);
        match self.node(id).clone() {
            Node::Const(_) => zero,
            Node::Sym(x) => self.constant(if x == s { 1.0 } else { 0.0 }),
            Node::Add(ts) => {
                let ds: Vec<NodeId> = ts.iter().map(|&t| self.d(t, s)).collect();
                self.sum(&ds)
            }
            Node::Mul(fs) => {
                let mut terms = Vec::with_capacity(fs.len());
                for i in 0..fs.len() {
                    let di = self.d(fs[i], s);
                    if di == zero {
                        continue;
                    }
                    let mut parts: Vec<NodeId> = Vec::with_capacity(fs.len());
                    parts.extend(
                        fs.iter()
                            .enumerate()
                            .filter(|(j, _)| *j != i)
                            .map(|(_, &f)| f),
                    );
                    parts.push(di);
                    terms.push(self.product(&parts));
                }
                self.sum(&terms)
            }
            Node::Pow(b, n) => {
                let db = self.d(b, s);
                if db == zero {
                    return zero;
                }
                let p = self.powi(b, n - 1);
                let k = self.constant(n as f64);
                self.product(&[k, p, db])
            }
            Node::Powf(b, e) => {
                // d(b^e) = b^e · (e'·ln b + e·b'/b)
                let db = self.d(b, s);
                let de = self.d(e, s);
                let lnb = self.call(Func::Ln, b);
                let t1 = self.mul(de, lnb);
                let q = self.div(db, b);
                let t2 = self.mul(e, q);
                let inner = self.add(t1, t2);
                self.mul(id, inner)
            }
            Node::Call(f, a) => {
                let da = self.d(a, s);
                if da == zero {
                    return zero;
                }
                if let (Func::Ln, Node::Mul(fs)) = (f, self.node(a).clone()) {
                    // Logarithmic derivative of a product: Σ eᵢ·fᵢ′/fᵢ (valid for any signs,
                    // since d ln|x| = x′/x), which keeps ln(N/D)′ = N′/N − D′/D compact.
                    let mut terms = Vec::with_capacity(fs.len());
                    for &fac in fs.iter() {
                        let (base, e) = match self.node(fac) {
                            Node::Pow(b, n) => (*b, *n as f64),
                            _ => (fac, 1.0),
                        };
                        let db = self.d(base, s);
                        if db == zero {
                            continue;
                        }
                        let q = self.div(db, base);
                        terms.push(self.scale(e, q));
                    }
                    return self.sum(&terms);
                }
                let outer = self.func_derivative(f, a);
                self.mul(outer, da)
            }
            Node::Apply(f, n, a) => {
                let da = self.d(a, s);
                if da == zero {
                    return zero;
                }
                let next = self.apply(f, n.saturating_add(1), a);
                self.mul(next, da)
            }
            Node::Poly(x, c) => {
                let dx = self.d(x, s);
                if dx == zero {
                    return zero;
                }
                let dc: Vec<f64> = c
                    .iter()
                    .enumerate()
                    .skip(1)
                    .map(|(k, b)| k as f64 * f64::from_bits(*b))
                    .collect();
                let p = self.poly(x, &dc);
                self.mul(p, dx)
            }
        }
    }

    /// f′(a) for a function of the language.
    fn func_derivative(&mut self, f: Func, a: NodeId) -> NodeId {
        let one = self.constant(1.0);
        match f {
            Func::Sin => self.call(Func::Cos, a),
            Func::Cos => {
                let s = self.call(Func::Sin, a);
                self.neg(s)
            }
            Func::Tan => {
                let t = self.call(Func::Tan, a);
                let t2 = self.powi(t, 2);
                self.add(one, t2)
            }
            Func::Asin | Func::Acos => {
                let a2 = self.powi(a, 2);
                let r = self.sub(one, a2);
                let sq = self.call(Func::Sqrt, r);
                let inv = self.powi(sq, -1);
                if f == Func::Asin {
                    inv
                } else {
                    self.neg(inv)
                }
            }
            Func::Atan => {
                let a2 = self.powi(a, 2);
                let r = self.add(one, a2);
                self.powi(r, -1)
            }
            Func::Sinh => self.call(Func::Cosh, a),
            Func::Cosh => self.call(Func::Sinh, a),
            Func::Tanh => {
                let t = self.call(Func::Tanh, a);
                let t2 = self.powi(t, 2);
                self.sub(one, t2)
            }
            Func::Exp | Func::ExpM1 => self.call(Func::Exp, a),
            Func::Ln => self.powi(a, -1),
            Func::Ln1p => {
                let r = self.add(one, a);
                self.powi(r, -1)
            }
            Func::Log10 => {
                let inv = self.powi(a, -1);
                self.scale(1.0 / std::f64::consts::LN_10, inv)
            }
            Func::Sqrt => {
                let sq = self.call(Func::Sqrt, a);
                let inv = self.powi(sq, -1);
                self.scale(0.5, inv)
            }
            Func::Abs => {
                // sign(a) as a/(|a| + m), m the smallest normal f32: exactly ±1 for
                // |a| > 1e-22 in f64 (and for every normal |a| in f32), and 0 at a = 0, a
                // subgradient of the kink where a/|a| would be 0/0.
                let ab = self.call(Func::Abs, a);
                let tiny = self.constant(f64::from(f32::MIN_POSITIVE));
                let den = self.add(ab, tiny);
                let inv = self.powi(den, -1);
                self.mul(a, inv)
            }
        }
    }
}
