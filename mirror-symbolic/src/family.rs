//! Kernels: a one-variable function such as γ(θ), its derivative family and its series
//! branches, designed once and reused by every program that applies the kernel.

use crate::graph::{FnId, Graph, Node, NodeId, SymbolId};
use crate::lower::{lower, KernelBranches, KernelPart, LowerError, LowerOptions};
use crate::program::Program;
use crate::series::{
    breakdown_points, design_branch, BranchTarget, Breakdown, SeriesBranch, SeriesError,
};

/// The analysis of a kernel over an interval: where it breaks down and its series branches.
#[derive(Clone, Debug)]
pub struct KernelDesign {
    /// The kernel.
    pub function: FnId,
    /// The interval analysed.
    pub interval: (f64, f64),
    /// Every breakdown point of the closed form in the interval, removable or not.
    pub breakdowns: Vec<Breakdown>,
    /// One series branch per removable point, sorted by centre (every part's).
    pub branches: Vec<SeriesBranch>,
    /// The body as additive parts with the branches at their own removable points.
    pub parts: Vec<KernelPart>,
}

impl KernelDesign {
    /// The breakdown points that are not removable (the kernel is undefined there).
    pub fn genuine_singularities(&self) -> Vec<&Breakdown> {
        self.breakdowns.iter().filter(|b| !b.removable).collect()
    }

    /// The branches in the form the lowering takes.
    pub fn lowering_branches(&self) -> KernelBranches {
        KernelBranches {
            function: self.function,
            parts: self.parts.clone(),
        }
    }
}

/// Finds the breakdown points of kernel `f` in `[lo, hi]` and designs a series branch at each
/// removable one, for derivatives up to `max_order` at unit roundoff `eps`.
///
/// The body is split into additive parts that share no breakdown point (terms that break down
/// at a common point stay together, so poles that cancel in a sum are analysed as the sum).
/// Each part gets branches at its own removable points only, so that a part's closed form is
/// never evaluated near another part's 0/0, and its branches stay within half the distance
/// to the part's other breakdown points.
pub fn design_kernel(
    graph: &mut Graph,
    f: FnId,
    lo: f64,
    hi: f64,
    max_order: usize,
    eps: f64,
) -> Result<KernelDesign, SeriesError> {
    let def = graph.function(f).clone();
    let body = graph.expand_kernels(def.body);
    let mut breakdowns = Vec::new();
    let mut branches = Vec::new();
    let mut parts = Vec::new();
    for part in split_parts(graph, body, def.var, lo, hi) {
        let bs = breakdown_points(graph, part, def.var, lo, hi);
        let mut pb = Vec::new();
        for b in bs.iter().filter(|b| b.removable) {
            let apart = bs
                .iter()
                .map(|o| (o.x - b.x).abs())
                .filter(|&d| d > 0.0)
                .fold(f64::INFINITY, f64::min);
            pb.push(design_branch(
                graph,
                part,
                def.var,
                b.x,
                &BranchTarget {
                    max_order,
                    eps,
                    interval: (lo, hi),
                    max_radius: 0.5 * apart,
                },
            )?);
        }
        breakdowns.extend(bs);
        branches.extend(pb.iter().cloned());
        parts.push(KernelPart {
            body: part,
            branches: pb,
        });
    }
    breakdowns.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.kind.cmp(&b.kind)));
    branches.sort_by(|a, b| a.center.total_cmp(&b.center));
    Ok(KernelDesign {
        function: f,
        interval: (lo, hi),
        breakdowns,
        branches,
        parts,
    })
}

/// The additive terms of `body` (a constant factor distributed over a sum), grouped so that
/// terms breaking down at a common point of `[lo, hi]` share a part; terms that break down
/// nowhere form one regular part. Parts sum to `body`; their order follows the terms'.
fn split_parts(graph: &mut Graph, body: NodeId, var: SymbolId, lo: f64, hi: f64) -> Vec<NodeId> {
    let terms: Vec<NodeId> = match graph.node(body).clone() {
        Node::Add(ts) => ts.to_vec(),
        Node::Mul(fs) => {
            let (k, rest): (Vec<NodeId>, Vec<NodeId>) =
                fs.iter().partition(|f| graph.as_const(**f).is_some());
            match (k.as_slice(), rest.as_slice()) {
                ([k], [sum]) if matches!(graph.node(*sum), Node::Add(_)) => {
                    let c = graph.as_const(*k).unwrap_or(1.0);
                    let Node::Add(ts) = graph.node(*sum).clone() else {
                        unreachable!()
                    };
                    ts.iter().map(|&t| graph.scale(c, t)).collect()
                }
                _ => vec![body],
            }
        }
        _ => vec![body],
    };
    if terms.len() < 2 {
        return vec![body];
    }
    let points: Vec<Vec<f64>> = terms
        .iter()
        .map(|&t| {
            breakdown_points(graph, t, var, lo, hi)
                .iter()
                .map(|b| b.x)
                .collect()
        })
        .collect();
    // Union-find over terms sharing a point.
    let mut group: Vec<usize> = (0..terms.len()).collect();
    fn root(g: &mut [usize], i: usize) -> usize {
        let mut r = i;
        while g[r] != r {
            r = g[r];
        }
        g[i] = r;
        r
    }
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()));
    for i in 0..terms.len() {
        for j in 0..i {
            if points[i]
                .iter()
                .any(|&a| points[j].iter().any(|&b| same(a, b)))
            {
                let (ri, rj) = (root(&mut group, i), root(&mut group, j));
                group[ri] = rj;
            }
        }
    }
    let mut order: Vec<usize> = Vec::new();
    let mut members: Vec<Vec<NodeId>> = Vec::new();
    let mut regular: Vec<NodeId> = Vec::new();
    for i in 0..terms.len() {
        if points[i].is_empty() {
            regular.push(terms[i]);
            continue;
        }
        let r = root(&mut group, i);
        match order.iter().position(|&o| o == r) {
            Some(k) => members[k].push(terms[i]),
            None => {
                order.push(r);
                members.push(vec![terms[i]]);
            }
        }
    }
    let mut parts: Vec<NodeId> = members.iter().map(|m| graph.sum(m)).collect();
    if !regular.is_empty() {
        parts.push(graph.sum(&regular));
    }
    parts
}

/// The program `x ↦ [f(x), f′(x), …, f⁽ᵐ⁾(x)]` with outputs `{name}`, `d1{name}`, ….
pub fn family_program(
    graph: &mut Graph,
    design: &KernelDesign,
    input: &str,
    max_order: u8,
    opts: &LowerOptions,
) -> Result<Program, LowerError> {
    let def = graph.function(design.function).clone();
    let var: SymbolId = graph.symbol(input);
    let x: NodeId = graph.sym(var);
    let outputs: Vec<(String, NodeId)> = (0..=max_order)
        .map(|n| {
            let name = if n == 0 {
                def.name.clone()
            } else {
                format!("d{n}{}", def.name)
            };
            (name, graph.apply(design.function, n, x))
        })
        .collect();
    lower(
        graph,
        &[(input.to_string(), var)],
        &outputs,
        &[design.lowering_branches()],
        opts,
    )
}
