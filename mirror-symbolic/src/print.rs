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

/// Binding strength of the mathematical notation of [`Graph::to_math`].
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum MathPrec {
    Sum = 1,
    Product = 2,
    Power = 3,
    Atom = 4,
}

/// A number in mathematical notation: integers plainly, moderate magnitudes in shortest
/// decimal form, others in scientific form.
pub fn math_number(x: f64) -> String {
    let a = x.abs();
    if (a.fract() == 0.0 && a < 1e7) || (1e-4..1e7).contains(&a) {
        format!("{a}")
    } else {
        format!("{a:e}")
    }
}

/// `n` in superscript digits (with a superscript minus).
fn superscript(n: i64) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if n < 0 {
        s.push('⁻');
    }
    for c in n.unsigned_abs().to_string().chars() {
        s.push(DIGITS[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

/// Primes for a derivative order: `′`, `″`, `‴`, then `⁽⁴⁾`.
fn primes(n: u8) -> String {
    match n {
        0 => String::new(),
        1 => "′".into(),
        2 => "″".into(),
        3 => "‴".into(),
        _ => format!("⁽{}⁾", superscript(n as i64).trim_start_matches('⁻')),
    }
}

impl Graph {
    /// `id` in mathematical notation for people: `·` for products, `/` for the negative
    /// powers of a term, superscript powers, `γ′(−θ)` for kernel derivatives, `−` for minus,
    /// terms in construction order (the derivation's). `name` gives the display name of a
    /// symbol (or of a kernel), `None` keeping its own. One line; callers wrap it.
    pub fn to_math(&self, id: NodeId, name: &dyn Fn(&str) -> Option<String>) -> String {
        self.math(id, name).0
    }

    fn math_wrap(
        &self,
        id: NodeId,
        min: MathPrec,
        name: &dyn Fn(&str) -> Option<String>,
    ) -> String {
        let (s, p) = self.math(id, name);
        if p < min {
            format!("({s})")
        } else {
            s
        }
    }

    fn math(&self, id: NodeId, name: &dyn Fn(&str) -> Option<String>) -> (String, MathPrec) {
        match self.node(id) {
            Node::Const(b) => {
                let x = f64::from_bits(*b);
                if x < 0.0 {
                    (format!("−{}", math_number(x)), MathPrec::Product)
                } else {
                    (math_number(x), MathPrec::Atom)
                }
            }
            Node::Sym(s) => {
                let n = self.symbol_name(*s);
                (name(n).unwrap_or_else(|| n.to_string()), MathPrec::Atom)
            }
            Node::Add(ts) => {
                // Constants last; the other terms in construction order.
                let mut order: Vec<NodeId> = ts
                    .iter()
                    .copied()
                    .filter(|t| self.as_const(*t).is_none())
                    .collect();
                order.extend(ts.iter().copied().filter(|t| self.as_const(*t).is_some()));
                let mut out = String::new();
                for (i, t) in order.into_iter().enumerate() {
                    let (neg, body) = self.math_signed(t, name);
                    match (i, neg) {
                        (0, false) => out.push_str(&body),
                        (0, true) => {
                            let _ = write!(out, "−{body}");
                        }
                        (_, false) => {
                            let _ = write!(out, " + {body}");
                        }
                        (_, true) => {
                            let _ = write!(out, " − {body}");
                        }
                    }
                }
                (out, MathPrec::Sum)
            }
            Node::Mul(_) | Node::Pow(_, _) => {
                let (neg, body) = self.math_signed(id, name);
                match (neg, self.node(id)) {
                    (true, _) => (format!("−{body}"), MathPrec::Product),
                    (false, Node::Pow(_, n)) if *n > 0 => (body, MathPrec::Power),
                    _ => (body, MathPrec::Product),
                }
            }
            Node::Powf(a, b) => {
                if self.as_const(*b) == Some(0.5) {
                    return (format!("√({})", self.to_math(*a, name)), MathPrec::Atom);
                }
                (
                    format!(
                        "{}^{}",
                        self.math_wrap(*a, MathPrec::Atom, name),
                        self.math_wrap(*b, MathPrec::Atom, name)
                    ),
                    MathPrec::Power,
                )
            }
            Node::Call(f, a) => {
                let arg = self.to_math(*a, name);
                let s = match f {
                    crate::program::Func::Sqrt => format!("√({arg})"),
                    crate::program::Func::Abs => format!("|{arg}|"),
                    f => format!("{}({arg})", f.name()),
                };
                (s, MathPrec::Atom)
            }
            Node::Apply(f, n, a) => {
                let fname = &self.function(*f).name;
                let fname = name(fname).unwrap_or_else(|| fname.clone());
                (
                    format!("{fname}{}({})", primes(*n), self.to_math(*a, name)),
                    MathPrec::Atom,
                )
            }
            Node::Poly(x, c) => {
                let xs = self.math_wrap(*x, MathPrec::Power, name);
                let terms: Vec<String> = c
                    .iter()
                    .enumerate()
                    .map(|(k, b)| {
                        let v = f64::from_bits(*b);
                        match k {
                            0 => format!("{v:e}"),
                            1 => format!("{v:e}·{xs}"),
                            _ => format!("{v:e}·{xs}{}", superscript(k as i64)),
                        }
                    })
                    .collect();
                (format!("({})", terms.join(" + ")), MathPrec::Atom)
            }
        }
    }

    /// A term as (is it negative, its magnitude): the coefficient's sign taken out, the
    /// negative powers as a denominator, `1/n` coefficients as a factor `n` below.
    fn math_signed(&self, t: NodeId, name: &dyn Fn(&str) -> Option<String>) -> (bool, String) {
        let factors: Vec<NodeId> = match self.node(t) {
            Node::Mul(fs) => fs.to_vec(),
            Node::Pow(..) => vec![t],
            Node::Const(b) => {
                let x = f64::from_bits(*b);
                return (x < 0.0, math_number(x));
            }
            _ => {
                let (s, p) = self.math(t, name);
                return if p == MathPrec::Sum {
                    (false, format!("({s})"))
                } else {
                    (false, s)
                };
            }
        };
        let mut coeff = 1.0;
        let mut num = Vec::new();
        let mut den = Vec::new();
        for f in factors {
            match self.node(f) {
                Node::Const(b) => coeff *= f64::from_bits(*b),
                Node::Pow(b, n) if *n < 0 => {
                    let base = self.math_wrap(*b, MathPrec::Atom, name);
                    den.push(if *n == -1 {
                        self.math_wrap(*b, MathPrec::Power, name)
                    } else {
                        format!("{base}{}", superscript(-(*n as i64)))
                    });
                }
                Node::Pow(b, n) => {
                    let base = self.math_wrap(*b, MathPrec::Atom, name);
                    num.push(format!("{base}{}", superscript(*n as i64)));
                }
                _ => num.push(self.math_wrap(f, MathPrec::Power, name)),
            }
        }
        let neg = coeff < 0.0;
        let mag = coeff.abs();
        // 1/n for a small integer n reads better below the line: C0·γ′(θ)/(2·J).
        let below = (2..=16).find(|&n| mag * n as f64 == 1.0);
        match below {
            Some(n) if !num.is_empty() => den.insert(0, n.to_string()),
            _ if mag != 1.0 || num.is_empty() => num.insert(0, math_number(mag)),
            _ => {}
        }
        let mut s = num.join("·");
        match den.len() {
            0 => {}
            1 => {
                let _ = write!(s, "/{}", den[0]);
            }
            _ => {
                let _ = write!(s, "/({})", den.join("·"));
            }
        }
        (neg, s)
    }
}
