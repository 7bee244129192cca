//! Where closed forms break down on an interval, and the series branches that replace them
//! near removable points: [`breakdown_points`], [`design_branch`].

// Coefficient arrays are indexed at related offsets; index loops read like the formulas.
#![allow(clippy::needless_range_loop)]

use std::collections::HashMap;

use super::growth::Growth;
use super::locate::nearest_singular_distance;
use super::verify::{verify, MIN_POINTS};
use super::{taylor, SeriesError};
use crate::graph::{Graph, Node, NodeId, SymbolId};
use crate::program::Func;

/// Evaluates a fixed set of nodes at many values of one variable (other symbols → NaN).
pub struct PointEval {
    order: Vec<NodeId>,
    roots: Vec<usize>,
    var: SymbolId,
    vals: Vec<f64>,
    ops: Vec<EvalOp>,
}

enum EvalOp {
    Const(f64),
    Var,
    Nan,
    Add(Vec<usize>),
    Mul(Vec<usize>),
    Pow(usize, i32),
    Powf(usize, usize),
    Call(Func, usize),
    Poly(usize, Vec<f64>),
}

impl PointEval {
    /// Prepares evaluation of `roots` (kernels must be expanded) as functions of `var`.
    pub fn new(graph: &Graph, roots: &[NodeId], var: SymbolId) -> Self {
        let order = graph.topo_order(roots);
        let pos: HashMap<NodeId, usize> = order.iter().enumerate().map(|(i, &n)| (n, i)).collect();
        let ops = order
            .iter()
            .map(|&id| match graph.node(id) {
                Node::Const(b) => EvalOp::Const(f64::from_bits(*b)),
                Node::Sym(s) if *s == var => EvalOp::Var,
                Node::Sym(s) => graph.named_value(*s).map_or(EvalOp::Nan, EvalOp::Const),
                Node::Apply(..) => EvalOp::Nan,
                Node::Add(ts) => EvalOp::Add(ts.iter().map(|t| pos[t]).collect()),
                Node::Mul(fs) => EvalOp::Mul(fs.iter().map(|t| pos[t]).collect()),
                Node::Pow(b, n) => EvalOp::Pow(pos[b], *n),
                Node::Powf(a, b) => EvalOp::Powf(pos[a], pos[b]),
                Node::Call(f, a) => EvalOp::Call(*f, pos[a]),
                Node::Poly(x, c) => {
                    EvalOp::Poly(pos[x], c.iter().map(|b| f64::from_bits(*b)).collect())
                }
            })
            .collect();
        let roots = roots.iter().map(|r| pos[r]).collect();
        let n = order.len();
        PointEval {
            order,
            roots,
            var,
            vals: vec![0.0; n],
            ops,
        }
    }

    /// The values of the roots at `x`.
    pub fn eval(&mut self, x: f64) -> Vec<f64> {
        for i in 0..self.ops.len() {
            let v = match &self.ops[i] {
                EvalOp::Const(c) => *c,
                EvalOp::Var => x,
                EvalOp::Nan => f64::NAN,
                EvalOp::Add(ts) => ts.iter().map(|&t| self.vals[t]).sum(),
                EvalOp::Mul(fs) => fs.iter().map(|&t| self.vals[t]).product(),
                EvalOp::Pow(b, n) => self.vals[*b].powi(*n),
                EvalOp::Powf(a, b) => self.vals[*a].powf(self.vals[*b]),
                EvalOp::Call(f, a) => f.apply(self.vals[*a]),
                EvalOp::Poly(x, c) => {
                    let x = self.vals[*x];
                    c.iter().rev().fold(0.0, |acc, &k| acc * x + k)
                }
            };
            self.vals[i] = v;
        }
        self.roots.iter().map(|&r| self.vals[r]).collect()
    }

    /// The variable this evaluator is a function of.
    pub fn var(&self) -> SymbolId {
        self.var
    }

    /// Number of nodes evaluated per point.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    /// Whether there is nothing to evaluate.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }
}

/// What goes wrong at a point where a closed form breaks down.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum BreakdownKind {
    /// A denominator is zero.
    ZeroDenominator,
    /// The argument of a logarithm reaches zero.
    LogArgumentZero,
    /// The argument of a square root reaches zero.
    SqrtArgumentZero,
    /// A value becomes non-finite for another reason.
    NonFinite,
}

/// A point where some subexpression of a closed form breaks down.
#[derive(Clone, Debug, PartialEq)]
pub struct Breakdown {
    /// Where.
    pub x: f64,
    /// What breaks.
    pub kind: BreakdownKind,
    /// Whether the whole expression has a finite limit there (a removable singularity).
    pub removable: bool,
}

/// Finds the points of `[lo, hi]` where a denominator, a log argument or a square-root
/// argument of `root` (kernels expanded) reaches zero, and classifies each as removable
/// (finite limit, proven by a Taylor expansion) or not. Sorted by position.
pub fn breakdown_points(
    graph: &mut Graph,
    root: NodeId,
    var: SymbolId,
    lo: f64,
    hi: f64,
) -> Vec<Breakdown> {
    let root = graph.expand_kernels(root);
    let mut cands: Vec<(NodeId, BreakdownKind)> = Vec::new();
    for id in graph.topo_order(&[root]) {
        match graph.node(id) {
            Node::Pow(b, n) if *n < 0 => cands.push((*b, BreakdownKind::ZeroDenominator)),
            Node::Call(Func::Ln | Func::Log10, a) => {
                cands.push((*a, BreakdownKind::LogArgumentZero))
            }
            Node::Call(Func::Sqrt, a) => cands.push((*a, BreakdownKind::SqrtArgumentZero)),
            Node::Call(Func::Tan, a) => {
                // tan has poles where cos(a) = 0.
                let c = graph.call(Func::Cos, *a);
                cands.push((c, BreakdownKind::ZeroDenominator));
            }
            _ => {}
        }
    }
    cands.retain(|(c, _)| graph.depends_on(*c, var));
    cands.sort();
    cands.dedup();
    if cands.is_empty() || lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less) {
        return vec![];
    }
    let nodes: Vec<NodeId> = cands.iter().map(|c| c.0).collect();
    let mut pe = PointEval::new(graph, &nodes, var);
    const GRID: usize = 4096;
    let mut xs: Vec<f64> = (0..=GRID)
        .map(|i| lo + (hi - lo) * i as f64 / GRID as f64)
        .collect();
    if lo < 0.0 && hi > 0.0 {
        xs.push(0.0);
    }
    xs.sort_by(f64::total_cmp);
    let vals: Vec<Vec<f64>> = xs.iter().map(|&x| pe.eval(x)).collect();
    let mut found: Vec<(f64, BreakdownKind)> = Vec::new();
    for (ci, &(_, kind)) in cands.iter().enumerate() {
        for i in 0..xs.len() {
            let v = vals[i][ci];
            if v == 0.0 {
                found.push((xs[i], kind));
                continue;
            }
            if i + 1 < xs.len() {
                let w = vals[i + 1][ci];
                if v.is_finite() && w.is_finite() && w != 0.0 && (v < 0.0) != (w < 0.0) {
                    let x = bisect(&mut pe, ci, xs[i], xs[i + 1], v);
                    found.push((x, kind));
                }
            }
        }
    }
    found.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    found.dedup_by(|a, b| (a.0 - b.0).abs() <= 1e-12 * (1.0 + a.0.abs()) && a.1 == b.1);
    let scale = (hi - lo).abs().max(f64::MIN_POSITIVE);
    found
        .into_iter()
        .map(|(x, kind)| {
            let removable = kind == BreakdownKind::ZeroDenominator
                && taylor(graph, root, var, x, 24, scale * 0.01).is_ok_and(|s| s.valid > 4);
            Breakdown { x, kind, removable }
        })
        .collect()
}

/// A series branch for a function and its derivatives up to `max_order` about `center`.
#[derive(Clone, Debug, PartialEq)]
pub struct SeriesBranch {
    /// The expansion point.
    pub center: f64,
    /// The branch is taken for `|x − center| < radius`.
    pub radius: f64,
    /// Taylor coefficients of the function about `center` (`terms` of them).
    pub coeffs: Vec<f64>,
    /// Highest derivative order the radius was chosen for.
    pub max_order: usize,
    /// Estimated truncation error at the radius, relative, per derivative order.
    pub truncation: Vec<f64>,
    /// Measured relative difference between the f64 closed form and the series at the
    /// switch-over points `center ± radius` inside the interval (0 where the branch covers
    /// it), per derivative order.
    pub agreement: Vec<f64>,
    /// The unit roundoff the branch was designed for.
    pub eps: f64,
    /// The truncation bound the radius was chosen for (≤ `eps`; tighter for f32, where
    /// more terms push the switch-over out of the closed form's cancellation region).
    pub truncation_target: f64,
    /// The radius of convergence the design assumed: the fitted growth of the coefficients,
    /// capped at the nearest singular point located in the expression.
    pub convergence_radius: f64,
    /// The error the branch claims, per derivative order: the largest, over the points it
    /// was verified at, of (tail bound + coefficient rounding) / term magnitude plus the
    /// rounding of an f64 polynomial evaluation, relative to the magnitude of the terms.
    pub bound: Vec<f64>,
    /// The measured error at the verification points, per derivative order: the largest
    /// |branch − reference| / term magnitude (reference: the Taylor arithmetic of the closed
    /// form about each point). A point fails when this exceeds `bound` by more than the
    /// reference's own rounding bound there.
    pub measured: Vec<f64>,
    /// The reference's rounding bound at the verification points, per derivative order
    /// (largest, same measure): how finely `measured` resolves the branch's error.
    pub resolution: Vec<f64>,
    /// How many points of the interval the branch serves it was verified at: ≥ 16, or
    /// fewer only where the closed form is too ill-conditioned to be a reference there and
    /// the radius is at most half the radius of convergence.
    pub verified_points: usize,
}

impl SeriesBranch {
    /// Taylor coefficients of the `m`-th derivative about the centre.
    pub fn derivative_coeffs(&self, m: usize) -> Vec<f64> {
        let n = self.coeffs.len();
        (0..n.saturating_sub(m))
            .map(|k| {
                let mut f = 1.0;
                for j in 1..=m {
                    f *= (k + j) as f64;
                }
                self.coeffs[k + m] * f
            })
            .collect()
    }
}

fn poly_eval(c: &[f64], h: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &k| acc * h + k)
}

/// The largest h in [ρ·1e-9, ρ] with `ok(h)` (bisection on a log scale, to 1e-6 relative),
/// or `None` when even ρ·1e-9 fails.
fn largest_radius(ok: impl Fn(f64) -> bool, rho: f64) -> Option<f64> {
    let (mut a, mut b) = (rho * 1e-9, rho);
    if !ok(a) {
        return None;
    }
    if ok(b) {
        return Some(b);
    }
    for _ in 0..100 {
        let m = (a * b).sqrt();
        if ok(m) {
            a = m;
        } else {
            b = m;
        }
        if b / a < 1.0 + 1e-6 {
            break;
        }
    }
    Some(a)
}

/// The relative difference, per derivative order, between the closed form (`pe`) and the
/// polynomials `dcs` at the switch-over points `center ± r` that lie inside `interval`
/// (0 where the branch covers it), relative to the magnitude of the polynomial's terms, so
/// that a derivative crossing zero at the switch-over is not mistaken for a disagreement.
fn switch_over_agreement(
    pe: &mut PointEval,
    dcs: &[Vec<f64>],
    center: f64,
    r: f64,
    (lo, hi): (f64, f64),
) -> Vec<f64> {
    let mut agreement = vec![0.0f64; dcs.len()];
    for h in [r, -r]
        .into_iter()
        .filter(|h| (lo..=hi).contains(&(center + h)))
    {
        let closed = pe.eval(center + h);
        for (m, d) in dcs.iter().enumerate() {
            let s = poly_eval(d, h);
            let mag = d
                .iter()
                .rev()
                .fold(0.0, |acc: f64, &k| acc * h.abs() + k.abs());
            let rel = ((closed[m] - s) / mag.max(f64::MIN_POSITIVE)).abs();
            let rel = if rel.is_nan() { f64::INFINITY } else { rel };
            agreement[m] = agreement[m].max(rel);
        }
    }
    agreement
}

/// What a series branch is designed for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BranchTarget {
    /// Highest derivative order the branch must serve.
    pub max_order: usize,
    /// Unit roundoff of the target precision (f64: 2⁻⁵³; f32: 2⁻²⁴).
    pub eps: f64,
    /// The interval the function is used on: the radius is at most its width, and only
    /// switch-over points inside it must agree with the closed form.
    pub interval: (f64, f64),
    /// The largest radius allowed (half the distance to the next singular point).
    pub max_radius: f64,
}

/// Designs the series branch of `body` (a function of `var`) at a removable point `center`
/// for `target`: derivatives up to `max_order`, unit roundoff `eps`, radius ≤ `max_radius`.
///
/// The radius of convergence comes from the fitted growth of the trusted coefficients
/// ([`Growth`]), capped at the nearest singular point the expression shows within twice the
/// interval's width (past the interval too). For each candidate number of terms and
/// truncation target (`eps` itself; for f32 also tighter ones) it takes the largest radius at
/// which the tail bound of every derivative stays below the target, measures how well the
/// f64 closed form agrees with the series at the switch-over, scales that cancellation error
/// to `eps`, and prefers the candidate whose predicted error there is smallest. The chosen
/// branch is then verified against an accurate evaluation of the closed form at ≥ 16 points
/// of the part of the interval it serves; a branch whose measured error exceeds its claim is
/// dropped for the next candidate, and when none holds the design fails with the measured
/// disagreement. Coefficients must be finite in the target precision (f32 coefficients of γ‴
/// overflow for long series).
pub fn design_branch(
    graph: &mut Graph,
    body: NodeId,
    var: SymbolId,
    center: f64,
    target: &BranchTarget,
) -> Result<SeriesBranch, SeriesError> {
    let BranchTarget {
        max_order,
        eps,
        interval: (lo, hi),
        max_radius,
    } = *target;
    let scale = (hi - lo).abs().max(1e-300);
    let body = graph.expand_kernels(body);
    let work = 64;
    let full = taylor(graph, body, var, center, work, scale)?;
    let cap = nearest_singular_distance(graph, body, var, center, 2.0 * scale);
    let growth = Growth::fit(&full, cap);
    let convergence_radius = growth.rho().min(cap);
    let derivs: Vec<NodeId> = (0..=max_order)
        .map(|m| graph.derivative_n(body, var, m))
        .collect();
    let mut pe = PointEval::new(graph, &derivs, var);
    let eps64 = f64::EPSILON / 2.0;
    let single = eps > 1e-10;
    let targets: &[f64] = if single {
        &[eps, 1e-9, 1e-11, 1e-13]
    } else {
        &[eps]
    };
    let rho = convergence_radius.min(scale).min(max_radius);
    let mut candidates: Vec<(f64, SeriesBranch)> = Vec::new();
    let plan = targets
        .iter()
        .flat_map(|&t| [12usize, 16, 20, 24, 28, 32, 40, 48].map(|n| (n, t)));
    for (terms, target) in plan {
        let terms = terms.min(full.valid);
        if terms <= max_order + 2 {
            continue;
        }
        let proto = SeriesBranch {
            center,
            radius: 0.0,
            coeffs: full.c[..terms].to_vec(),
            max_order,
            truncation: vec![],
            agreement: vec![],
            eps,
            truncation_target: target,
            convergence_radius,
            bound: vec![],
            measured: vec![],
            resolution: vec![],
            verified_points: 0,
        };
        let dcs: Vec<Vec<f64>> = (0..=max_order)
            .map(|m| proto.derivative_coeffs(m))
            .collect();
        // The tail bound of each derivative relative to its value at ±h.
        let trunc = |h: f64| -> Vec<f64> {
            dcs.iter()
                .enumerate()
                .map(|(m, d)| {
                    let tail = growth.tail(&full, terms, m, h);
                    let mag = poly_eval(d, h).abs().min(poly_eval(d, -h).abs());
                    if tail == 0.0 {
                        0.0
                    } else {
                        tail / mag.max(f64::MIN_POSITIVE)
                    }
                })
                .collect()
        };
        if single && dcs.iter().flatten().any(|c| !(*c as f32).is_finite()) {
            continue;
        }
        let ok = |h: f64| trunc(h).iter().all(|t| *t <= target);
        let Some(r) = largest_radius(ok, rho) else {
            continue;
        };
        let agreement = switch_over_agreement(&mut pe, &dcs, center, r, (lo, hi));
        let branch = SeriesBranch {
            radius: r,
            truncation: trunc(r),
            agreement: agreement.clone(),
            ..proto
        };
        let worst = agreement.iter().fold(0.0f64, |a, &b| a.max(b)) * (eps / eps64);
        let score = worst
            .max(eps)
            .max(branch.truncation.iter().fold(0.0, |a: f64, &b| a.max(b)));
        candidates.push((score, branch));
    }
    // In plan order, a later candidate replaces the preferred one only when it predicts
    // less than half the error; a preferred one that fails verification is dropped.
    let mut refusal: Option<String> = None;
    while !candidates.is_empty() {
        let mut pick = 0;
        for (i, (score, _)) in candidates.iter().enumerate() {
            if *score < candidates[pick].0 * 0.5 {
                pick = i;
            }
        }
        let (_, mut branch) = candidates.remove(pick);
        let v = verify(
            graph,
            body,
            var,
            &full,
            &growth,
            branch.coeffs.len(),
            (center, branch.radius),
            (lo, hi),
            max_order,
        );
        // Where the closed form is too ill-conditioned to be a reference anywhere in the
        // served region (its 0/0 cancels over the whole range: the singular points are far),
        // a branch within half its radius of convergence is taken on its tail bound, whose
        // extrapolation then has a factor 2^terms to spare; `verified_points` says so.
        let unverifiable_but_safe = v.violation.is_none()
            && v.points < MIN_POINTS
            && branch.radius <= 0.5 * convergence_radius;
        if v.holds() || unverifiable_but_safe {
            branch.bound = v.bound;
            branch.measured = v.measured;
            branch.resolution = v.resolution;
            branch.verified_points = v.points;
            return accept(branch, max_radius);
        }
        refusal.get_or_insert_with(|| match v.violation {
            Some((x, m, measured, claim)) => format!(
                "the {}-term series with radius {:.3e} is off by {measured:.1e} in γ⁽{m}⁾ at \
                 θ = {x:.6e}, against the closed form evaluated there (it claims at most \
                 {claim:.1e}; radius of convergence {convergence_radius:.3e})",
                branch.coeffs.len(),
                branch.radius
            ),
            None => format!(
                "the closed form is too ill-conditioned to verify the {}-term series with \
                 radius {:.3e}: an accurate reference at only {} of the points it serves \
                 (at least {MIN_POINTS} needed, or a radius within half the radius of \
                 convergence {convergence_radius:.3e})",
                branch.coeffs.len(),
                branch.radius,
                v.points
            ),
        });
    }
    Err(SeriesError::NoBranch {
        center,
        reason: refusal
            .unwrap_or_else(|| "no truncation of the series is accurate at any radius".into()),
    })
}

/// The verified `branch`, if it agrees with the closed form where it hands over: never
/// silently not.
fn accept(branch: SeriesBranch, max_radius: f64) -> Result<SeriesBranch, SeriesError> {
    let tol = branch.eps.sqrt();
    let worst = branch.agreement.iter().fold(0.0f64, |a, &b| a.max(b));
    if !worst.partial_cmp(&tol).is_some_and(|o| o.is_le()) {
        return Err(SeriesError::NoBranch {
            center: branch.center,
            reason: format!(
                "at the best radius {:.3e} the series and the closed form still disagree by \
                 {worst:.1e} (relative, worst of γ…γ⁽{}⁾; at most {tol:.1e} is \
                 accepted){}",
                branch.radius,
                branch.max_order,
                if branch.radius >= max_radius * 0.999 {
                    " — the radius is capped at half the distance to the next singular point"
                } else {
                    ""
                }
            ),
        });
    }
    Ok(branch)
}

/// The float in `[a, b]` nearest a sign change of candidate `ci` of `pe` (bisection to
/// adjacent floats; `fa` is its value at `a`): where it is exactly 0, or the end nearer 0.
pub(super) fn bisect(pe: &mut PointEval, ci: usize, mut a: f64, mut b: f64, mut fa: f64) -> f64 {
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        let fm = pe.eval(m)[ci];
        if fm == 0.0 {
            return m;
        }
        if (fm < 0.0) == (fa < 0.0) {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
    }
    if pe.eval(a)[ci].abs() <= pe.eval(b)[ci].abs() {
        a
    } else {
        b
    }
}
