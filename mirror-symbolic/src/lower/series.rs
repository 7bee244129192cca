//! The series variants: kernel applications, branch spans, elementary segments, replacements.

use std::collections::{BTreeMap, HashMap};

use super::lower_block;
use super::{prepare, KernelBranches, LowerError, LowerOptions};
use crate::graph::{FnId, Graph, Node, NodeId, SymbolId};
use crate::program::{Guard, Variant};
use crate::series::SeriesBranch;

/// A kernel application in the outputs: f⁽ⁿ⁾(a) as (function, derivative order, argument).
type Application = (FnId, u8, NodeId);

/// One interval of an input on which one branch of one part of one application is valid.
struct Span {
    input: u32,
    lo: f64,
    hi: f64,
    app: usize,
    part: usize,
    branch: usize,
}

/// An elementary interval of one input and the (application, part, branch) triples active
/// on all of it.
struct Segment {
    input: u32,
    lo: f64,
    hi: f64,
    active: Vec<(usize, usize, usize)>,
}

/// Series variants: one per elementary interval of an input on which some set of branches
/// is active. Every kernel application picks its own branches (per part of the kernel),
/// so branches of different applications or parts may overlap freely.
pub(super) fn series_variants(
    graph: &mut Graph,
    roots: &[NodeId],
    kernels: &[KernelBranches],
    input_index: &HashMap<SymbolId, u32>,
    named: &mut Vec<SymbolId>,
    opts: &LowerOptions,
) -> Result<Vec<Variant>, LowerError> {
    let apps = applications(graph, roots);
    let spans = branch_spans(graph, &apps, kernels, input_index)?;
    let segments = elementary_segments(&spans);
    let touching = touching(&segments);
    let mut variants = Vec::new();
    for (seg, touches) in segments.iter().zip(touching) {
        let repl = replacements(graph, &apps, kernels, seg);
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
        let block = lower_block(graph, &outs, input_index, named, opts)?;
        let (t, r) = (0.5 * (seg.lo + seg.hi), 0.5 * (seg.hi - seg.lo));
        variants.push(Variant {
            guard: Guard {
                input: seg.input,
                center: t,
                radius: if touches { r * (1.0 + 1e-12) } else { r },
            },
            block,
        });
    }
    Ok(variants)
}

/// The kernel applications reachable from `roots`, in topological order.
fn applications(graph: &Graph, roots: &[NodeId]) -> Vec<Application> {
    graph
        .topo_order(roots)
        .into_iter()
        .filter_map(|id| match graph.node(id) {
            Node::Apply(f, n, a) => Some((*f, *n, *a)),
            _ => None,
        })
        .collect()
}

/// One interval of the input per (application, part, branch).
fn branch_spans(
    graph: &mut Graph,
    apps: &[Application],
    kernels: &[KernelBranches],
    input_index: &HashMap<SymbolId, u32>,
) -> Result<Vec<Span>, LowerError> {
    let mut spans: Vec<Span> = Vec::new();
    for (ai, (f, _, a)) in apps.iter().enumerate() {
        let Some(kb) = kernels.iter().find(|k| k.function == *f) else {
            continue;
        };
        let (input, alpha, beta) = affine(graph, *a, input_index)?;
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
    Ok(spans)
}

/// Elementary intervals between consecutive endpoints, with their active sets; neighbours
/// with the same active set are merged.
fn elementary_segments(spans: &[Span]) -> Vec<Segment> {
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
                Some(last) if last.input == inp && last.hi == w[0] && last.active == active => {
                    last.hi = w[1]
                }
                _ => segments.push(Segment {
                    input: inp,
                    lo: w[0],
                    hi: w[1],
                    active,
                }),
            }
        }
    }
    segments
}

/// Whether each segment meets another: there, open guards would leave the shared endpoint to
/// the closed form, so those segments are widened by a relative 1e-12 to overlap.
fn touching(segments: &[Segment]) -> Vec<bool> {
    segments
        .iter()
        .enumerate()
        .map(|(i, s)| {
            segments
                .iter()
                .enumerate()
                .any(|(j, o)| j != i && o.input == s.input && (o.lo == s.hi || o.hi == s.lo))
        })
        .collect()
}

/// The replacement of every application active on `seg`: the sum over the kernel's parts of
/// the part's active branch polynomial (the nearest centre, should two overlap) or, where
/// none is active, the part's closed-form derivative.
fn replacements(
    graph: &mut Graph,
    apps: &[Application],
    kernels: &[KernelBranches],
    seg: &Segment,
) -> BTreeMap<NodeId, NodeId> {
    let (lo, hi, active) = (seg.lo, seg.hi, &seg.active);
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
    repl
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
