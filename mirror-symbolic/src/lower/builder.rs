//! Lowering one block: value numbering of the graph's nodes into lets.

use std::collections::HashMap;

use super::{LowerError, LowerOptions};
use crate::graph::{Graph, Node, NodeId, SymbolId};
use crate::program::{Block, Func, Let, Op, Operand};

/// Hashable form of an operand (f64 by bits).
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub(super) enum Key {
    Reg(u32),
    Input(u32),
    Const(u64),
    Named(u32),
}

pub(super) fn key(o: Operand) -> Key {
    match o {
        Operand::Reg(r) => Key::Reg(r),
        Operand::Input(i) => Key::Input(i),
        Operand::Const(c) => Key::Const(c.to_bits()),
        Operand::Named(n) => Key::Named(n),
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
    named: &'i mut Vec<SymbolId>,
    lets: Vec<Let>,
    node_memo: HashMap<NodeId, Operand>,
    constant_memo: HashMap<NodeId, bool>,
    op_memo: HashMap<OpKey, Operand>,
    cse: bool,
}

/// The `build` pass: value numbering of the graph's nodes reachable from `roots` into lets
/// (with CSE of binary operations when `opts.cse`), one output per root.
pub(super) fn build_block(
    graph: &mut Graph,
    roots: &[NodeId],
    inputs: &HashMap<SymbolId, u32>,
    named: &mut Vec<SymbolId>,
    opts: &LowerOptions,
) -> Result<Block, LowerError> {
    let mut b = Builder {
        graph,
        inputs,
        named,
        lets: Vec::new(),
        node_memo: HashMap::new(),
        constant_memo: HashMap::new(),
        op_memo: HashMap::new(),
        cse: opts.cse,
    };
    let mut outputs = Vec::with_capacity(roots.len());
    for &r in roots {
        outputs.push(b.node(r)?);
    }
    Ok(Block {
        lets: b.lets,
        outputs,
        fused_calls: 0,
    })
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

    /// Whether `id` is made of literals and named constants alone (memoised).
    fn is_constant(&mut self, id: NodeId) -> bool {
        if !self.graph.has_named_constants() {
            return self.graph.as_const(id).is_some();
        }
        if let Some(&c) = self.constant_memo.get(&id) {
            return c;
        }
        let c = match self.graph.node(id).clone() {
            Node::Const(_) => true,
            Node::Sym(s) => self.graph.named_value(s).is_some(),
            Node::Apply(..) => false,
            _ => self
                .graph
                .children(id)
                .into_iter()
                .all(|k| self.is_constant(k)),
        };
        self.constant_memo.insert(id, c);
        c
    }

    /// The terms of a sum with its constant terms (literals and named constants), when
    /// there are two or more of them and not only them, summed into one term: one constant
    /// computed at compile time.
    fn group_constant_terms(&mut self, ts: &[NodeId]) -> Vec<NodeId> {
        let (c, mut rest): (Vec<NodeId>, Vec<NodeId>) =
            ts.iter().partition(|&&t| self.is_constant(t));
        if c.len() < 2 || rest.is_empty() {
            return ts.to_vec();
        }
        rest.push(self.graph.sum(&c));
        rest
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

    #[expect(
        clippy::too_many_lines,
        reason = "over the 150-line rule; to be split along its seams"
    )]
    fn node_uncached(&mut self, id: NodeId) -> Result<Operand, LowerError> {
        Ok(match self.graph.node(id).clone() {
            Node::Const(b) => Operand::Const(f64::from_bits(b)),
            Node::Sym(s) => match self.inputs.get(&s) {
                Some(&i) => Operand::Input(i),
                None if self.graph.named_value(s).is_some() => {
                    let i = match self.named.iter().position(|&n| n == s) {
                        Some(i) => i,
                        None => {
                            self.named.push(s);
                            self.named.len() - 1
                        }
                    };
                    Operand::Named(i as u32)
                }
                None => {
                    return Err(LowerError::FreeSymbol(
                        self.graph.symbol_name(s).to_string(),
                    ))
                }
            },
            Node::Add(ts) => {
                let ts = self.group_constant_terms(&ts);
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
                let mut pos: Vec<(bool, NodeId)> =
                    pos.into_iter().map(|n| (self.is_constant(n), n)).collect();
                let mut neg: Vec<(bool, NodeId)> =
                    neg.into_iter().map(|n| (self.is_constant(n), n)).collect();
                pos.sort_by_key(|p| p.0);
                neg.sort_by_key(|p| p.0);
                let pos = pos.into_iter().map(|p| p.1);
                let neg: Vec<NodeId> = neg.into_iter().map(|p| p.1).collect();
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
                let (mut cnum, mut cden, mut constant) = (Vec::new(), Vec::new(), Vec::new());
                for &f in fs.iter() {
                    if self.graph.as_const(f).is_some() || self.is_constant(f) {
                        constant.push(f);
                    }
                    match self.graph.node(f).clone() {
                        Node::Const(b) => coeff *= f64::from_bits(b),
                        Node::Pow(b, n) if n < 0 => {
                            let p = self.graph.powi(b, -n);
                            if self.is_constant(b) {
                                cden.push(p);
                            } else {
                                den.push(p);
                            }
                        }
                        _ if self.is_constant(f) => cnum.push(f),
                        _ => num.push(f),
                    }
                }
                if (cnum.is_empty() && cden.is_empty()) || (num.is_empty() && den.is_empty()) {
                    num.extend(cnum);
                    den.extend(cden);
                } else {
                    // Named constants: their product with the coefficient is one constant
                    // (computed at compile time), which then scales the rest.
                    let k = self.graph.product(&constant);
                    coeff = 1.0;
                    num.insert(0, k);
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
