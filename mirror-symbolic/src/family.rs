//! Kernels: a one-variable function such as γ(θ), its derivative family and its series
//! branches, designed once and reused by every program that applies the kernel.

use crate::graph::{FnId, Graph, NodeId, SymbolId};
use crate::lower::{lower, KernelBranches, LowerError, LowerOptions};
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
    /// One series branch per removable point.
    pub branches: Vec<SeriesBranch>,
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
            branches: self.branches.clone(),
        }
    }
}

/// Finds the breakdown points of kernel `f` in `[lo, hi]` and designs a series branch at each
/// removable one, for derivatives up to `max_order` at unit roundoff `eps`.
///
/// Each branch stays within half the distance to the nearest other breakdown point, so that
/// no two branches overlap and none reaches a point where the closed form breaks down.
pub fn design_kernel(
    graph: &mut Graph,
    f: FnId,
    lo: f64,
    hi: f64,
    max_order: usize,
    eps: f64,
) -> Result<KernelDesign, SeriesError> {
    design_kernel_apart(graph, f, lo, hi, max_order, eps, false)
}

/// As [`design_kernel`] on `[−span, span]`, for a kernel that is applied at both `x` and
/// `−x` (as γ(θ) and γ(−θ) are): branches also stay within half the distance to the mirror
/// images of the breakdown points, where the other application's branches sit.
pub fn design_symmetric_kernel(
    graph: &mut Graph,
    f: FnId,
    span: f64,
    max_order: usize,
    eps: f64,
) -> Result<KernelDesign, SeriesError> {
    design_kernel_apart(graph, f, -span, span, max_order, eps, true)
}

fn design_kernel_apart(
    graph: &mut Graph,
    f: FnId,
    lo: f64,
    hi: f64,
    max_order: usize,
    eps: f64,
    mirrored: bool,
) -> Result<KernelDesign, SeriesError> {
    let def = graph.function(f).clone();
    let breakdowns = breakdown_points(graph, def.body, def.var, lo, hi);
    let scale = (hi - lo).abs().max(1e-300);
    let mut others: Vec<f64> = breakdowns.iter().map(|b| b.x).collect();
    if mirrored {
        others.extend(breakdowns.iter().map(|b| -b.x));
    }
    let mut branches = Vec::new();
    for b in breakdowns.iter().filter(|b| b.removable) {
        let apart = others
            .iter()
            .map(|&o| (o - b.x).abs())
            .filter(|&d| d > 0.0)
            .fold(f64::INFINITY, f64::min);
        branches.push(design_branch(
            graph,
            def.body,
            def.var,
            b.x,
            &BranchTarget {
                max_order,
                eps,
                scale,
                max_radius: 0.5 * apart,
            },
        )?);
    }
    Ok(KernelDesign {
        function: f,
        interval: (lo, hi),
        breakdowns,
        branches,
    })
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
