//! The CSE-free baseline: a block lowered again, every shared value recomputed at each use.

use std::collections::HashMap;

use mirror_codegen::Design;
use mirror_symbolic::{
    format_items, lower, Block, Evaluator, Func, Graph, LowerOptions, Op, Operand, Program,
};

use super::measure::{per_call_ns, sum5};
use super::{Naive, Ops, NAIVE_OP_CAP};

fn operands(op: &Op) -> Vec<Operand> {
    match op {
        Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) | Op::Powf(a, b) => {
            vec![*a, *b]
        }
        Op::Neg(a) | Op::Powi(a, _) | Op::Call(_, a) | Op::Poly(a, _) | Op::SinCos(a) => {
            vec![*a]
        }
    }
}

/// The op count of `block` with every register recomputed at each use (the tree it computes).
pub fn unfolded_ops(block: &Block) -> f64 {
    let mut cost: HashMap<u32, f64> = HashMap::new();
    let reg_cost = |cost: &HashMap<u32, f64>, o: &Operand| match o {
        Operand::Reg(r) => cost.get(r).copied().unwrap_or(0.0),
        _ => 0.0,
    };
    for (l, constant) in block.lets.iter().zip(block.constant_lets()) {
        let own = match &l.op {
            // Arithmetic on constants alone is folded at compile time.
            _ if constant => 0.0,
            Op::Poly(_, k) => 2.0 * k.len().saturating_sub(1) as f64,
            _ => 1.0,
        };
        let c = own
            + operands(&l.op)
                .iter()
                .map(|o| reg_cost(&cost, o))
                .sum::<f64>();
        for k in 0..l.op.results() {
            cost.insert(l.dst + k, c);
        }
    }
    block.outputs.iter().map(|o| reg_cost(&cost, o)).sum()
}

/// Lowers `block` of `program` again without CSE: the block is turned back into a graph
/// (registers become nodes) and lowered with `LowerOptions { cse: false, .. }`, which
/// recomputes every shared node at each use. The fusion is undone too: a `sin_cos` becomes
/// sin and cos, and the quotient of its halves tan again. Returns a program with that block
/// only.
pub fn naive_program(program: &Program, block: &Block) -> Result<Program, String> {
    let opts = LowerOptions {
        cse: false,
        accuracy_rewrites: true,
        fuse: false,
        reciprocals: false,
    };
    relower(program, block, &opts)
}

/// The run-time divisions of `block` lowered again with CSE and call fusion but without
/// the reciprocal sharing (`LowerOptions::reciprocals`): the divisions that pass saves.
pub fn unshared_divisions(program: &Program, block: &Block) -> Result<usize, String> {
    let opts = LowerOptions {
        reciprocals: false,
        ..LowerOptions::default()
    };
    Ok(relower(program, block, &opts)?.fallback.op_counts().div)
}

/// `block` of `program` turned back into a graph (registers become nodes; a `sin_cos`
/// becomes sin and cos) and lowered with `opts`; a program with that block only.
fn relower(program: &Program, block: &Block, opts: &LowerOptions) -> Result<Program, String> {
    let mut g = Graph::new();
    let syms: Vec<_> = program.inputs.iter().map(|n| g.symbol(n)).collect();
    let ins: Vec<_> = syms.iter().map(|&s| g.sym(s)).collect();
    let mut regs: HashMap<u32, mirror_symbolic::NodeId> = HashMap::new();
    let node = |g: &mut Graph,
                regs: &HashMap<u32, mirror_symbolic::NodeId>,
                o: &Operand|
     -> Result<mirror_symbolic::NodeId, String> {
        match *o {
            Operand::Reg(r) => regs
                .get(&r)
                .copied()
                .ok_or(format!("register {r} undefined")),
            Operand::Input(i) => ins
                .get(i as usize)
                .copied()
                .ok_or(format!("input {i} undefined")),
            Operand::Const(c) => Ok(g.constant(c)),
            Operand::Named(i) => program
                .constants
                .get(i as usize)
                .map(|c| g.named_constant(&c.name, c.value))
                .ok_or(format!("named constant {i} undefined")),
        }
    };
    // The sin register of each `sin_cos`, with its argument.
    let mut sincos: HashMap<u32, mirror_symbolic::NodeId> = HashMap::new();
    for l in &block.lets {
        let n = match &l.op {
            Op::Div(Operand::Reg(s), Operand::Reg(c)) if *c == s + 1 && sincos.contains_key(s) => {
                g.call(Func::Tan, sincos[s])
            }
            Op::Add(a, b) => {
                let (a, b) = (node(&mut g, &regs, a)?, node(&mut g, &regs, b)?);
                g.add(a, b)
            }
            Op::Sub(a, b) => {
                let (a, b) = (node(&mut g, &regs, a)?, node(&mut g, &regs, b)?);
                g.sub(a, b)
            }
            Op::Mul(a, b) => {
                let (a, b) = (node(&mut g, &regs, a)?, node(&mut g, &regs, b)?);
                g.mul(a, b)
            }
            Op::Div(a, b) => {
                let (a, b) = (node(&mut g, &regs, a)?, node(&mut g, &regs, b)?);
                g.div(a, b)
            }
            Op::Powf(a, b) => {
                let (a, b) = (node(&mut g, &regs, a)?, node(&mut g, &regs, b)?);
                g.powf(a, b)
            }
            Op::Neg(a) => {
                let a = node(&mut g, &regs, a)?;
                g.neg(a)
            }
            Op::Powi(a, n) => {
                let a = node(&mut g, &regs, a)?;
                g.powi(a, *n)
            }
            Op::Call(f, a) => {
                let a = node(&mut g, &regs, a)?;
                g.call(*f, a)
            }
            Op::Poly(a, k) => {
                let a = node(&mut g, &regs, a)?;
                g.poly(a, k)
            }
            Op::SinCos(a) => {
                let a = node(&mut g, &regs, a)?;
                let cos = g.call(Func::Cos, a);
                regs.insert(l.dst + 1, cos);
                sincos.insert(l.dst, a);
                g.call(Func::Sin, a)
            }
        };
        regs.insert(l.dst, n);
    }
    let mut outs = Vec::new();
    for (name, o) in program.outputs.iter().zip(&block.outputs) {
        outs.push((name.clone(), node(&mut g, &regs, o)?));
    }
    let inputs: Vec<(String, _)> = program.inputs.iter().cloned().zip(syms).collect();
    lower(&mut g, &inputs, &outs, &[], opts).map_err(|e| e.to_string())
}

pub(super) fn naive_baseline(
    design: &Design,
    table: &[[f64; 7]],
    repeats: usize,
) -> Result<Naive, String> {
    let prog = &design.controller;
    let closed = Program {
        inputs: prog.inputs.clone(),
        outputs: prog.outputs.clone(),
        variants: Vec::new(),
        fallback: prog.fallback.clone(),
        constants: prog.constants.clone(),
    };
    let mut ev = Evaluator::new(&closed);
    let mut out = [0.0; 5];
    let cse_ns = per_call_ns(table, repeats, |s| {
        ev.eval(s, &mut out);
        sum5(out)
    });
    let est = unfolded_ops(&prog.fallback);
    let cse_ops = Ops::of(&prog.fallback.op_counts());
    let divisions_unshared = unshared_divisions(prog, &prog.fallback)?;
    if est > NAIVE_OP_CAP {
        return Ok(Naive {
            cse_ops,
            divisions_unshared,
            unfolded_ops_estimate: est,
            naive_ops: None,
            cse_interpreted_ns: cse_ns,
            naive_interpreted_ns: None,
            max_rel_diff_u: None,
            note: format!("tree expansion has {est:.3e} ops > cap {NAIVE_OP_CAP:e}; not lowered"),
            rust_source: None,
        });
    }
    let naive = naive_program(prog, &prog.fallback)?;
    let mut nev = Evaluator::new(&naive);
    let mut nout = [0.0; 5];
    let naive_ns = per_call_ns(table, repeats, |s| {
        nev.eval(s, &mut nout);
        sum5(nout)
    });
    let mut worst: f64 = 0.0;
    for s in table {
        ev.eval(s, &mut out);
        nev.eval(s, &mut nout);
        let d = (out[0] - nout[0]).abs() / out[0].abs().max(1e-300);
        worst = worst.max(d);
    }
    let tokens = mirror_symbolic::emit_fn(
        &naive,
        "controller_naive",
        "The control law without CSE (closed-form block).",
        &mirror_symbolic::EmitOptions::default(),
    );
    let rust_source = format_items(&tokens).ok();
    Ok(Naive {
        cse_ops,
        divisions_unshared,
        unfolded_ops_estimate: est,
        naive_ops: Some(Ops::of(&naive.fallback.op_counts())),
        cse_interpreted_ns: cse_ns,
        naive_interpreted_ns: Some(naive_ns),
        max_rel_diff_u: Some(worst),
        note: "closed-form block re-lowered with LowerOptions { cse: false } (every register \
               inlined at each use), both run in the evaluator on closed-form states"
            .into(),
        rust_source,
    })
}
