//! Lowering named outputs into one CSE'd straight-line [`Program`].
//!
//! Sharing comes from two levels: the graph is hash-consed, so equal subexpressions are one
//! node and lower to one register; and the lowering value-numbers every binary operation,
//! so equal partial products and sums inside n-ary nodes are computed once too. Kernel
//! applications (γ⁽ⁿ⁾(a)) are expanded into closed forms for the fallback block and into
//! Taylor polynomials for the series variants at their removable singularities.

mod builder;
mod fuse;
mod recip;
mod rewrite;
mod series;

pub use fuse::fuse_calls;
pub use recip::share_reciprocals;

use std::collections::HashMap;

use crate::graph::{FnId, Graph, Node, NodeId, SymbolId};
use crate::program::{Block, Func, NamedConst, Program};
use crate::series::SeriesBranch;

use builder::build_block;
use series::series_variants;

/// Lowers the graph nodes `roots` into one block through the pipeline, in order, each pass
/// followed by the verifier ([`Program::verify`]) in debug builds:
///
/// 1. `build` ([`build_block`]): value numbering into lets, CSE when `opts.cse`;
/// 2. `fuse` ([`fuse_calls`], when `opts.fuse`): sin and cos of one argument as one
///    `sin_cos`, tan as their quotient, log10 from a live ln;
/// 3. `share_reciprocals` ([`share_reciprocals`], when `opts.reciprocals`): quotients by
///    one run-time divisor as products with its reciprocal, then the dead-let sweep.
pub(super) fn lower_block(
    graph: &mut Graph,
    roots: &[NodeId],
    inputs: &HashMap<SymbolId, u32>,
    named: &mut Vec<SymbolId>,
    opts: &LowerOptions,
) -> Result<Block, LowerError> {
    let mut block = build_block(graph, roots, inputs, named, opts)?;
    verify_pass("build", &block, inputs.len(), named.len());
    if opts.fuse {
        block = fuse_calls(&block);
        verify_pass("fuse", &block, inputs.len(), named.len());
    }
    if opts.reciprocals {
        block = share_reciprocals(&block);
        verify_pass("share_reciprocals", &block, inputs.len(), named.len());
    }
    Ok(block)
}

/// In debug builds, panics naming `pass` when the block it produced breaks the IR's
/// invariants (a bug in the pass, never a property of the input).
fn verify_pass(pass: &str, block: &Block, n_inputs: usize, n_named: usize) {
    if !cfg!(debug_assertions) {
        return;
    }
    let shell = Program {
        inputs: (0..n_inputs).map(|i| format!("i{i}")).collect(),
        outputs: (0..block.outputs.len()).map(|i| format!("o{i}")).collect(),
        variants: Vec::new(),
        fallback: block.clone(),
        constants: (0..n_named)
            .map(|i| NamedConst {
                name: format!("n{i}"),
                value: 0.0,
            })
            .collect(),
    };
    if let Err(e) = shell.verify() {
        panic!("the lowering pass `{pass}` broke the IR: {e}");
    }
}

/// Why lowering failed.
#[derive(Clone, Debug, PartialEq)]
pub enum LowerError {
    /// An output depends on a symbol that is not an input.
    FreeSymbol(String),
    /// A kernel is applied to an argument that is not affine in one input.
    NonAffineKernelArgument(String),
    /// Two names collide or are not identifiers.
    BadName(String),
}

impl std::fmt::Display for LowerError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LowerError::FreeSymbol(s) => {
                write!(f, "`{s}` is neither an input nor a known parameter")
            }
            LowerError::NonAffineKernelArgument(s) => {
                write!(
                    f,
                    "kernel argument `{s}` must be affine in one input for its series branch"
                )
            }
            LowerError::BadName(s) => write!(f, "bad name `{s}`"),
        }
    }
}

impl std::error::Error for LowerError {}

/// Series branches of one kernel (user function) at its removable singularities.
#[derive(Clone, Debug)]
pub struct KernelBranches {
    /// The kernel.
    pub function: FnId,
    /// Its body as a sum of parts (in the kernel's variable), each with the branches at its
    /// own removable points: a part's closed form is used away from its own branches only.
    pub parts: Vec<KernelPart>,
}

/// One additive part of a kernel's body and its series branches.
#[derive(Clone, Debug)]
pub struct KernelPart {
    /// The part, an expression in the kernel's variable.
    pub body: NodeId,
    /// Its branches, one per removable point of the part.
    pub branches: Vec<SeriesBranch>,
}

/// Options of the lowering.
#[derive(Clone, Debug)]
pub struct LowerOptions {
    /// Rewrite `ln(A/B)` as `ln_1p((A−B)/B)` when `A − B` simplifies (exact cancellation),
    /// `ln(1 + x)` as `ln_1p(x)` and `exp(x) − 1` as `exp_m1(x)`.
    pub accuracy_rewrites: bool,
    /// Value-number binary operations (CSE inside n-ary sums and products). Turning this
    /// off, together with the graph's node sharing, gives the naive baseline.
    pub cse: bool,
    /// Run the call-fusion pass on each lowered block ([`fuse_calls`]): sin and cos of one
    /// argument as one `sin_cos`, tan as sin/cos when either is live, log10 from a live ln.
    pub fuse: bool,
    /// Run the reciprocal-sharing pass after it ([`share_reciprocals`]): quotients by one
    /// run-time divisor as products with its reciprocal, computed once.
    pub reciprocals: bool,
}

impl Default for LowerOptions {
    fn default() -> Self {
        LowerOptions {
            accuracy_rewrites: true,
            cse: true,
            fuse: true,
            reciprocals: true,
        }
    }
}

fn is_ident(s: &str) -> bool {
    let mut cs = s.chars();
    matches!(cs.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && cs.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && syn::parse_str::<syn::Ident>(s).is_ok()
}

/// Lowers `outputs` over `inputs` into a program with series variants for `kernels`.
pub fn lower(
    graph: &mut Graph,
    inputs: &[(String, SymbolId)],
    outputs: &[(String, NodeId)],
    kernels: &[KernelBranches],
    opts: &LowerOptions,
) -> Result<Program, LowerError> {
    check_names(inputs, outputs)?;
    let input_index: HashMap<SymbolId, u32> = inputs
        .iter()
        .enumerate()
        .map(|(i, (_, s))| (*s, i as u32))
        .collect();
    let roots: Vec<NodeId> = outputs.iter().map(|o| o.1).collect();

    // Closed-form block.
    let closed: Vec<NodeId> = roots.iter().map(|&r| graph.expand_kernels(r)).collect();
    let closed = prepare(graph, &closed, opts);
    let mut named = Vec::new();
    let fallback = lower_block(graph, &closed, &input_index, &mut named, opts)?;

    let variants = series_variants(graph, &roots, kernels, &input_index, &mut named, opts)?;
    let constants = named
        .iter()
        .map(|&s| NamedConst {
            name: graph.symbol_name(s).to_string(),
            value: graph.named_value(s).unwrap_or(f64::NAN),
        })
        .collect();
    let program = Program {
        inputs: inputs.iter().map(|i| i.0.clone()).collect(),
        outputs: outputs.iter().map(|o| o.0.clone()).collect(),
        variants,
        fallback,
        constants,
    };
    if cfg!(debug_assertions) {
        if let Err(e) = program.verify() {
            panic!("the lowered program breaks the IR: {e}");
        }
    }
    Ok(program)
}

/// Every input and output name is an identifier, and no input name repeats.
fn check_names(
    inputs: &[(String, SymbolId)],
    outputs: &[(String, NodeId)],
) -> Result<(), LowerError> {
    let mut names: Vec<&str> = inputs.iter().map(|i| i.0.as_str()).collect();
    names.extend(outputs.iter().map(|o| o.0.as_str()));
    for n in &names {
        if !is_ident(n) {
            return Err(LowerError::BadName(n.to_string()));
        }
    }
    let mut sorted = inputs.iter().map(|i| i.0.as_str()).collect::<Vec<_>>();
    sorted.sort();
    if sorted.windows(2).any(|w| w[0] == w[1]) {
        return Err(LowerError::BadName("duplicate input".into()));
    }
    Ok(())
}

/// Applies the exact accuracy rewrites to every output.
fn prepare(graph: &mut Graph, roots: &[NodeId], opts: &LowerOptions) -> Vec<NodeId> {
    if !opts.accuracy_rewrites {
        return roots.to_vec();
    }
    roots
        .iter()
        .map(|&r| {
            graph.rewrite(r, |g, id| match g.node(id).clone() {
                Node::Call(Func::Ln, a) => accurate_ln(g, a).unwrap_or(id),
                Node::Add(ts) => accurate_expm1(g, &ts).unwrap_or(id),
                _ => id,
            })
        })
        .collect()
}

/// `ln(1 + x) → ln_1p(x)`; `ln(A/B) → ln_1p((A − B)/B)` when `A − B` is smaller than A.
fn accurate_ln(g: &mut Graph, a: NodeId) -> Option<NodeId> {
    match g.node(a).clone() {
        Node::Add(ts) => {
            let one = g.constant(1.0);
            if ts.contains(&one) {
                let x = g.sub(a, one);
                return Some(g.call(Func::Ln1p, x));
            }
            None
        }
        Node::Mul(fs) => {
            let (num, den): (Vec<NodeId>, Vec<NodeId>) = fs
                .iter()
                .partition(|&&f| !matches!(g.node(f), Node::Pow(_, n) if *n < 0));
            if den.is_empty() || num.is_empty() {
                return None;
            }
            let numer = g.product(&num);
            let inv = g.product(&den);
            let denom = g.powi(inv, -1);
            let diff = g.sub(numer, denom);
            let terms = |g: &Graph, x: NodeId| match g.node(x) {
                Node::Add(ts) => ts.len(),
                _ => 1,
            };
            // Exact cancellation (typically of the constant terms) makes A − B shorter.
            let shrinks = terms(g, diff) < terms(g, numer) + terms(g, denom);
            if !shrinks || g.as_const(diff).is_some() {
                return None;
            }
            let q = g.div(diff, denom);
            Some(g.call(Func::Ln1p, q))
        }
        _ => None,
    }
}

/// `exp(x) − 1 → exp_m1(x)` inside a sum.
fn accurate_expm1(g: &mut Graph, ts: &[NodeId]) -> Option<NodeId> {
    let m1 = g.constant(-1.0);
    if !ts.contains(&m1) {
        return None;
    }
    let e = ts
        .iter()
        .copied()
        .find(|&t| matches!(g.node(t), Node::Call(Func::Exp, _)))?;
    let Node::Call(_, x) = g.node(e).clone() else {
        return None;
    };
    let em1 = g.call(Func::ExpM1, x);
    let rest: Vec<NodeId> = ts
        .iter()
        .copied()
        .filter(|&t| t != m1 && t != e)
        .chain([em1])
        .collect();
    Some(g.sum(&rest))
}

/// Helpers of the passes' unit tests.
#[cfg(test)]
pub(crate) mod test_util {
    use super::{lower, LowerOptions};
    use crate::eval::Evaluator;
    use crate::graph::Graph;
    use crate::parse::{parse_str, Scope};
    use crate::program::Program;

    /// Lowers `src` (an expression over x and y, output `f`) with the default options and
    /// with `other`.
    pub(crate) fn lowered_xy(src: &str, other: &LowerOptions) -> (Program, Program) {
        let mut g = Graph::new();
        let mut scope = Scope::new();
        let (x, y) = (g.symbol("x"), g.symbol("y"));
        scope.insert("x".into(), g.sym(x));
        scope.insert("y".into(), g.sym(y));
        let e = parse_str(&mut g, src, &scope).expect("parses");
        let ins = [("x".to_string(), x), ("y".to_string(), y)];
        let outs = [("f".to_string(), e)];
        let default = lower(&mut g, &ins, &outs, &[], &LowerOptions::default()).expect("lowers");
        let other = lower(&mut g, &ins, &outs, &[], other).expect("lowers");
        (default, other)
    }

    /// `a` and `b` (programs over x and y) agree to `rel` relative (with a floor of 1 in
    /// the scale) at a few points.
    pub(crate) fn agree(a: &Program, b: &Program, rel: f64) {
        let (mut ea, mut eb) = (Evaluator::new(a), Evaluator::new(b));
        for (x, y) in [
            (0.3, 0.7),
            (-1.1, 2.5),
            (2.0, -0.25),
            (0.05, 1e-3),
            (-1.1, 0.7),
        ] {
            let (u, v) = (ea.eval_vec(&[x, y])[0], eb.eval_vec(&[x, y])[0]);
            assert!(
                (u - v).abs() <= rel * v.abs().max(1.0),
                "{u} vs {v} at ({x}, {y})"
            );
        }
    }
}
