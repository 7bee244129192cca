//! Diagnostics that name why γ cannot be used on the range: an operation outside its domain
//! or an overflow ([`DomainProblem`], found by a scan outward from θ = 0), and breakdown
//! kinds in words. They run only once a check has failed.

use mirror_symbolic::{BreakdownKind, Graph, NodeId, SymbolId};

/// Where and why γ's closed form (or a derivative) stops being a finite real number on the
/// range: the first operation, nearest the flat position, that turns finite operands into a
/// non-finite value, other than the zero denominators and zero log arguments that
/// [`mirror_symbolic::breakdown_points`] locates and classifies.
#[derive(Clone, Debug, PartialEq)]
pub struct DomainProblem {
    /// The angle, rad.
    pub theta: f64,
    /// What fails there, e.g. "square root of a negative number, sqrt(-1e-2)".
    pub what: String,
    /// Whether it is an overflow (a value beyond the f64 range) rather than an operation
    /// outside its domain.
    pub overflow: bool,
}

impl DomainProblem {
    /// One sentence: "γ is undefined at θ = … rad (…°): …" or "γ overflows at θ = …: …".
    pub fn message(&self, of: &str) -> String {
        format!(
            "{of} {} at θ = {:.6e} rad ({:.4}°): {}",
            if self.overflow {
                "overflows"
            } else {
                "is undefined"
            },
            self.theta,
            self.theta.to_degrees(),
            self.what
        )
    }
}

/// What goes wrong when a node with finite operands `args` gives the non-finite `v`; `None`
/// for a zero denominator or a zero log argument (located by the breakdown points instead).
fn domain_origin(node: &mirror_symbolic::Node, args: &[f64], v: f64) -> Option<(String, bool)> {
    use mirror_symbolic::{Func, Node};
    let a = args.first().copied().unwrap_or(f64::NAN);
    let overflow = |what: String| Some((what, true));
    let domain = |what: String| Some((what, false));
    match node {
        Node::Pow(_, n) if *n < 0 && a == 0.0 => None,
        Node::Powf(..) if a == 0.0 => None,
        Node::Powf(..) if a < 0.0 => domain(format!(
            "powf of a negative base, powf({a:.6e}, {:.6e}) (a real power needs a base ≥ 0)",
            args[1]
        )),
        Node::Call(Func::Ln | Func::Log10, _) if a == 0.0 => None,
        Node::Call(Func::Ln1p, _) if a == -1.0 => None,
        Node::Call(f @ (Func::Ln | Func::Log10), _) if a < 0.0 => domain(format!(
            "logarithm of a negative number, {}({a:.6e})",
            f.name()
        )),
        Node::Call(Func::Ln1p, _) if a < -1.0 => {
            domain(format!("ln_1p of a number below −1, ln_1p({a:.6e})"))
        }
        Node::Call(Func::Sqrt, _) if a < 0.0 => {
            domain(format!("square root of a negative number, sqrt({a:.6e})"))
        }
        Node::Call(f @ (Func::Asin | Func::Acos), _) => {
            domain(format!("{}({a:.6e}) is outside [−1, 1]", f.name()))
        }
        Node::Call(f @ (Func::Exp | Func::ExpM1 | Func::Sinh | Func::Cosh), _) => {
            overflow(format!(
                "{}({a:.6e}) is beyond the f64 range (its argument must stay below ≈ 709.78)",
                f.name()
            ))
        }
        Node::Pow(..) | Node::Powf(..) | Node::Mul(_) | Node::Add(_) | Node::Poly(..)
            if v.is_infinite() =>
        {
            overflow("a product, power or sum is beyond the f64 range (≈ 1.8e308)".into())
        }
        _ => domain("a value is not a finite real number".into()),
    }
}

/// The first [`DomainProblem`] of `roots` (functions of `var`, kernels expanded) on
/// `[lo, hi]`, scanning a grid outward from θ = 0. Only run when a check has failed.
pub(crate) fn domain_problem(
    g: &mut Graph,
    roots: &[NodeId],
    var: SymbolId,
    lo: f64,
    hi: f64,
) -> Option<DomainProblem> {
    use mirror_symbolic::Node;
    let roots: Vec<NodeId> = roots.iter().map(|&r| g.expand_kernels(r)).collect();
    if g.exhausted() {
        return None;
    }
    let order = g.topo_order(&roots);
    let slot: std::collections::HashMap<NodeId, usize> =
        order.iter().enumerate().map(|(i, &id)| (id, i)).collect();
    let kids: Vec<Vec<usize>> = order
        .iter()
        .map(|&id| g.children(id).iter().map(|c| slot[c]).collect())
        .collect();
    const GRID: usize = 1024;
    let mut xs: Vec<f64> = (0..=GRID)
        .map(|i| lo + (hi - lo) * i as f64 / GRID as f64)
        .collect();
    if lo < 0.0 && hi > 0.0 {
        xs.push(0.0);
    }
    xs.sort_by(|a, b| a.abs().total_cmp(&b.abs()).then(a.total_cmp(b)));
    let mut val = vec![0.0f64; order.len()];
    let mut args: Vec<f64> = Vec::new();
    for &x in &xs {
        for (i, &id) in order.iter().enumerate() {
            args.clear();
            args.extend(kids[i].iter().map(|&k| val[k]));
            let node = g.node(id);
            let v = match node {
                Node::Const(b) => f64::from_bits(*b),
                Node::Sym(s) if *s == var => x,
                Node::Sym(s) => g.named_value(*s).unwrap_or(f64::NAN),
                Node::Add(_) => args.iter().sum(),
                Node::Mul(_) => args.iter().product(),
                Node::Pow(_, n) => args[0].powi(*n),
                Node::Powf(..) => args[0].powf(args[1]),
                Node::Call(f, _) => f.apply(args[0]),
                Node::Apply(..) => f64::NAN,
                Node::Poly(_, c) => c
                    .iter()
                    .rev()
                    .fold(0.0, |acc, &k| acc * args[0] + f64::from_bits(k)),
            };
            val[i] = v;
            if !v.is_finite() && args.iter().all(|a| a.is_finite()) {
                // A zero denominator or log argument is not reported here (a removable 0/0
                // is fine); what depends on it has non-finite operands and is not either.
                if let Some((what, overflow)) = domain_origin(node, &args, v) {
                    return Some(DomainProblem {
                        theta: x,
                        what,
                        overflow,
                    });
                }
            }
        }
    }
    None
}

/// Words for a breakdown kind, after "where".
pub(crate) fn breakdown_words(kind: BreakdownKind) -> &'static str {
    match kind {
        BreakdownKind::ZeroDenominator => {
            "a denominator of γ reaches zero and γ has no finite limit"
        }
        BreakdownKind::LogArgumentZero => "the argument of a logarithm in γ reaches zero",
        BreakdownKind::SqrtArgumentZero => "the argument of a square root in γ reaches zero",
        BreakdownKind::NonFinite => "γ is not finite",
    }
}
