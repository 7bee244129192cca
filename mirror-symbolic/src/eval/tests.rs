//! Tests of the evaluator: constant folding, scheduling, Estrin's scheme.

use super::*;
use crate::program::{estrin, horner, NamedConst, ESTRIN_FROM};

/// Program-order evaluation of a block's lets, straight from the IR (the reference the
/// scheduled runs must reproduce bit for bit).
fn in_order(p: &Program, inputs: &[f64]) -> Vec<f64> {
    let mut regs: BTreeMap<u32, f64> = BTreeMap::new();
    let v = |regs: &BTreeMap<u32, f64>, o: Operand| match o {
        Operand::Reg(r) => regs[&r],
        Operand::Input(i) => inputs[i as usize],
        Operand::Const(c) => c,
        Operand::Named(i) => p.constants[i as usize].value,
    };
    for l in &p.fallback.lets {
        let x = match &l.op {
            Op::Add(a, b) => v(&regs, *a) + v(&regs, *b),
            Op::Sub(a, b) => v(&regs, *a) - v(&regs, *b),
            Op::Mul(a, b) => v(&regs, *a) * v(&regs, *b),
            Op::Div(a, b) => v(&regs, *a) / v(&regs, *b),
            Op::Neg(a) => -v(&regs, *a),
            Op::Powi(a, n) => v(&regs, *a).powi(*n),
            Op::Powf(a, b) => v(&regs, *a).powf(v(&regs, *b)),
            Op::Call(f, a) => f.apply(v(&regs, *a)),
            Op::SinCos(a) => {
                let (s, c) = v(&regs, *a).sin_cos();
                regs.insert(l.dst + 1, c);
                s
            }
            Op::Poly(a, c) if c.len() >= ESTRIN_FROM => {
                estrin(c, v(&regs, *a), &mut vec![0.0; c.len()])
            }
            Op::Poly(a, c) => horner(c, v(&regs, *a)),
        };
        regs.insert(l.dst, x);
    }
    p.fallback.outputs.iter().map(|&o| v(&regs, o)).collect()
}

/// Estrin's scheme against Horner's rule on polynomials of 1…40 coefficients of both
/// signs: both are backward stable, so they agree within a few roundings of Σ|c_k x^k|;
/// and the op counts price the squarings.
#[test]
fn estrin_agrees_with_horner_within_its_error_bound() {
    use crate::program::estrin_levels;
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut scratch = vec![0.0; 40];
    for n in 1..=40 {
        let c: Vec<f64> = (0..n).map(|_| next() * 10f64.powf(3.0 * next())).collect();
        for x in [0.0, 0.3, -0.7, 1.0, -1.3, 1e-3] {
            let (e, h) = (estrin(&c, x, &mut scratch), horner(&c, x));
            let scale: f64 = c
                .iter()
                .enumerate()
                .map(|(k, ck)| (ck * x.powi(k as i32)).abs())
                .sum();
            let bound = 4.0 * (n as f64) * f64::EPSILON * scale;
            assert!(
                (e - h).abs() <= bound,
                "n = {n}, x = {x}: {e} vs {h} (bound {bound})"
            );
        }
    }
    assert_eq!(
        (1..=9).map(estrin_levels).collect::<Vec<_>>(),
        [0, 1, 2, 2, 3, 3, 3, 3, 4]
    );
    let block = Block {
        lets: vec![Let {
            dst: 0,
            op: Op::Poly(Operand::Input(0), vec![1.0; 20]),
        }],
        outputs: vec![Operand::Reg(0)],
        fused_calls: 0,
    };
    let c = block.op_counts();
    // 19 multiply–adds and 4 squarings (x², x⁴, x⁸, x¹⁶) over 5 levels.
    assert_eq!((c.mul, c.add), (19 + 4, 19));
}

/// The scheduled runs compute every value exactly as program order does, and group
/// the instructions into fewer runs than there are instructions.
#[test]
fn scheduled_runs_match_program_order_bit_for_bit() {
    use crate::graph::Graph;
    use crate::lower::{lower, LowerOptions};
    use crate::parse::{parse_str, Scope};
    let mut g = Graph::new();
    let mut scope = Scope::new();
    let (x, y) = (g.symbol("x"), g.symbol("y"));
    scope.insert("x".into(), g.sym(x));
    scope.insert("y".into(), g.sym(y));
    let src = [
        "(x * y + 3.0) / (x - y * y) - sin(x) * cos(y) / (x * x + 1.0)",
        "ln(1.0 + x * x) * (y - 2.0) / (x * y + 5.0) + tan(x + y) - (x * y + 3.0).powi(3)",
        "-(x / (y * y + 1.0)) + (2.0 * x - y) * (3.0 * y + x) / (x * x + 1.0) + sqrt(x * x + y * y)",
    ];
    let outs: Vec<(String, _)> = src
        .iter()
        .enumerate()
        .map(|(k, e)| {
            (
                format!("f{k}"),
                parse_str(&mut g, e, &scope).expect("parses"),
            )
        })
        .collect();
    let ins = [("x".to_string(), x), ("y".to_string(), y)];
    let p = lower(&mut g, &ins, &outs, &[], &LowerOptions::default()).expect("lowers");
    let mut ev = Evaluator::new(&p);
    let code = &ev.blocks[0];
    assert!(
        code.runs.len() < code.len(),
        "{} runs for {} instructions",
        code.runs.len(),
        code.len()
    );
    for (x, y) in [
        (0.3, 0.7),
        (-1.1, 2.5),
        (2.0, -0.25),
        (0.05, 1e-3),
        (7.5, -3.0),
    ] {
        let want = in_order(&p, &[x, y]);
        let got = ev.eval_vec(&[x, y]);
        for (w, g) in want.iter().zip(&got) {
            assert_eq!(w.to_bits(), g.to_bits(), "at ({x}, {y}): {w} vs {g}");
        }
    }
}

/// Lets on constants alone are folded when the evaluator is built, with the IEEE results
/// the run-time loop would give, and are not run per call.
#[test]
fn constant_lets_are_folded_once() {
    let (j, r) = (5.553577785688857e-15, 100.0);
    let let_ = |dst, op| Let { dst, op };
    let block = Block {
        lets: vec![
            // t0 = J·R, t1 = t0 / 3, t2 = −t1: constants only.
            let_(0, Op::Mul(Operand::Named(0), Operand::Named(1))),
            let_(1, Op::Div(Operand::Reg(0), Operand::Const(3.0))),
            let_(2, Op::Neg(Operand::Reg(1))),
            // t3 = x·t2, t4 = t3 + t0: on the input.
            let_(3, Op::Mul(Operand::Input(0), Operand::Reg(2))),
            let_(4, Op::Add(Operand::Reg(3), Operand::Reg(0))),
        ],
        outputs: vec![Operand::Reg(4), Operand::Reg(1)],
        fused_calls: 0,
    };
    let program = Program {
        inputs: vec!["x".into()],
        outputs: vec!["y".into(), "c".into()],
        variants: Vec::new(),
        fallback: block,
        constants: vec![
            NamedConst {
                name: "J".into(),
                value: j,
            },
            NamedConst {
                name: "R".into(),
                value: r,
            },
        ],
    };
    let mut ev = Evaluator::new(&program);
    assert_eq!(ev.blocks[0].len(), 2, "{:?}", ev.blocks[0]);
    for x in [0.0, 1.5, -3.25e7] {
        let t0 = j * r;
        let t1 = t0 / 3.0;
        let want = [x * -t1 + t0, t1];
        let got = ev.eval_vec(&[x]);
        assert_eq!(got[0].to_bits(), want[0].to_bits(), "x = {x}");
        assert_eq!(got[1].to_bits(), want[1].to_bits());
    }
}
