//! Printing graph nodes back as expression-language source (parse ∘ print is the identity
//! on canonical graphs).

use std::fmt::Write;

use crate::graph::{Graph, Node, NodeId};

/// Binding strength of the printed form, for parenthesisation.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Prec {
    Sum = 1,
    Product = 2,
    Unary = 3,
    Atom = 4,
}

/// Formats an `f64` so that Rust (and the expression parser) reads back the same value.
pub fn float_literal(x: f64) -> String {
    let s = format!("{:?}", x.abs());
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

impl Graph {
    /// Source text for `id` in the expression language.
    pub fn to_source(&self, id: NodeId) -> String {
        self.print(id).0
    }

    fn wrap(&self, id: NodeId, min: Prec) -> String {
        let (s, p) = self.print(id);
        if p < min {
            format!("({s})")
        } else {
            s
        }
    }

    fn print(&self, id: NodeId) -> (String, Prec) {
        match self.node(id) {
            Node::Const(b) => {
                let x = f64::from_bits(*b);
                if x < 0.0 {
                    (format!("-{}", float_literal(x)), Prec::Unary)
                } else {
                    (float_literal(x), Prec::Atom)
                }
            }
            Node::Sym(s) => (self.symbol_name(*s).to_string(), Prec::Atom),
            Node::Add(ts) => {
                // Constant last reads more naturally: `x + 1`. The other terms are ordered by
                // their text, not by node id, so that the printed form does not depend on the
                // order in which the graph was built (printing is then a fixpoint of
                // parse ∘ print in any graph, not only in the one that built the expression).
                let mut terms: Vec<(bool, String)> = ts
                    .iter()
                    .copied()
                    .filter(|t| self.as_const(*t).is_none())
                    .map(|t| self.negated(t))
                    .collect();
                terms.sort_by(|a, b| (&a.1, a.0).cmp(&(&b.1, b.0)));
                terms.extend(
                    ts.iter()
                        .copied()
                        .filter(|t| self.as_const(*t).is_some())
                        .map(|t| self.negated(t)),
                );
                let mut out = String::new();
                for (i, (neg, body)) in terms.into_iter().enumerate() {
                    match (i, neg) {
                        (0, false) => out.push_str(&body),
                        (0, true) => {
                            let _ = write!(out, "-{body}");
                        }
                        (_, false) => {
                            let _ = write!(out, " + {body}");
                        }
                        (_, true) => {
                            let _ = write!(out, " - {body}");
                        }
                    }
                }
                (out, Prec::Sum)
            }
            Node::Mul(_) => {
                let (neg, body) = self.negated(id);
                if neg {
                    (format!("-{body}"), Prec::Unary)
                } else {
                    (body, Prec::Product)
                }
            }
            Node::Pow(b, n) => {
                if *n < 0 {
                    let inner = if *n == -1 {
                        self.wrap(*b, Prec::Unary)
                    } else {
                        format!("powi({}, {})", self.to_source(*b), -n)
                    };
                    (format!("1.0 / {inner}"), Prec::Product)
                } else {
                    (format!("powi({}, {n})", self.to_source(*b)), Prec::Atom)
                }
            }
            Node::Powf(a, b) => (
                format!("powf({}, {})", self.to_source(*a), self.to_source(*b)),
                Prec::Atom,
            ),
            Node::Call(f, a) => (format!("{}({})", f.name(), self.to_source(*a)), Prec::Atom),
            Node::Apply(f, n, a) => {
                let name = &self.function(*f).name;
                let d = if *n == 0 {
                    String::new()
                } else {
                    format!("_d{n}")
                };
                (format!("{name}{d}({})", self.to_source(*a)), Prec::Atom)
            }
            Node::Poly(x, c) => {
                let xs = self.wrap(*x, Prec::Unary);
                let mut s = String::new();
                let k: Vec<f64> = c.iter().map(|b| f64::from_bits(*b)).collect();
                for (i, v) in k.iter().enumerate() {
                    let lit = if *v < 0.0 {
                        format!("-{}", float_literal(*v))
                    } else {
                        float_literal(*v)
                    };
                    if i + 1 == k.len() {
                        s.push_str(&lit);
                        s.push_str(&")".repeat(i));
                    } else {
                        let _ = write!(s, "{lit} + {xs} * (");
                    }
                }
                (format!("({s})"), Prec::Atom)
            }
        }
    }

    /// Prints a term as (is it negative, its magnitude), for `a - b` and `-x*y` forms.
    fn negated(&self, t: NodeId) -> (bool, String) {
        match self.node(t) {
            Node::Const(b) => {
                let x = f64::from_bits(*b);
                (x < 0.0, float_literal(x))
            }
            Node::Mul(fs) => {
                let mut coeff = 1.0;
                let mut num = Vec::new();
                let mut den = Vec::new();
                for &f in fs.iter() {
                    match self.node(f) {
                        Node::Const(b) => coeff *= f64::from_bits(*b),
                        Node::Pow(b, n) if *n < 0 => {
                            if *n == -1 {
                                den.push(self.wrap(*b, Prec::Unary));
                            } else {
                                den.push(format!("powi({}, {})", self.to_source(*b), -n));
                            }
                        }
                        _ => num.push(self.wrap(f, Prec::Product)),
                    }
                }
                // By text, not by node id (see `Node::Add` in `print`).
                num.sort();
                den.sort();
                let neg = coeff < 0.0;
                let mag = coeff.abs();
                if mag != 1.0 || num.is_empty() {
                    num.insert(0, float_literal(mag));
                }
                let mut s = num.join(" * ");
                for d in den {
                    let _ = write!(s, " / {d}");
                }
                (neg, s)
            }
            _ => {
                let (s, p) = self.print(t);
                if p == Prec::Sum {
                    (false, format!("({s})"))
                } else {
                    (false, s)
                }
            }
        }
    }
}
