//! Tests of the two back ends: the evaluator and the Rust emitter.

mod support;

use mirror_symbolic::{
    emit_expr, emit_fn, format_items, Block, EmitOptions, Evaluator, FloatTy, Func, Guard, Let,
    MathLib, Op, Operand, Program, Variant,
};
use std::f64::consts::PI;
use std::fmt::Write as _;

use Operand::{Const as C, Input as I, Reg as R};

fn lets(ops: Vec<Op>) -> Vec<Let> {
    ops.into_iter()
        .enumerate()
        .map(|(k, op)| Let { dst: k as u32, op })
        .collect()
}

fn names(n: &[&str]) -> Vec<String> {
    n.iter().map(|s| (*s).to_string()).collect()
}

/// Arithmetic: every binary op, negation, positive and negative powi, powf, a constant that
/// is `PI` exactly, negative constants and one dead let.
fn arith() -> Program {
    Program {
        constants: Vec::new(),
        inputs: names(&["x", "y"]),
        outputs: names(&["a", "b", "c", "d", "e"]),
        variants: vec![],
        fallback: Block {
            lets: lets(vec![
                Op::Mul(I(0), I(1)),        // 0: x y
                Op::Add(R(0), C(1.5)),      // 1: x y + 1.5
                Op::Sub(I(0), C(-0.25)),    // 2: x + 0.25
                Op::Div(R(1), R(2)),        // 3
                Op::Neg(R(3)),              // 4
                Op::Powi(I(0), 3),          // 5: x^3
                Op::Powi(I(1), -2),         // 6: y^-2
                Op::Powf(R(2), C(0.7)),     // 7
                Op::Mul(C(PI), R(5)),       // 8
                Op::Add(R(8), R(6)),        // 9
                Op::Call(Func::Sin, I(0)),  // 10: dead
                Op::Powi(R(2), 13),         // 11
                Op::Powi(I(1), -6),         // 12
                Op::Sub(R(11), R(12)),      // 13
                Op::Neg(C(-2.0)),           // 14: 2
                Op::Mul(R(14), C(-1e-300)), // 15
            ]),
            outputs: vec![R(4), R(9), R(7), R(13), R(15)],
            fused_calls: 0,
        },
    }
}

fn arith_direct(x: f64, y: f64) -> Vec<f64> {
    let r2 = x - -0.25;
    let r3 = (x * y + 1.5) / r2;
    vec![
        -r3,
        PI * x.powi(3) + y.powi(-2),
        r2.powf(0.7),
        r2.powi(13) - y.powi(-6),
        2.0 * -1e-300,
    ]
}

/// Every function once, on an input in (0, 1), plus a call on a negative constant and an
/// output that is a constant or an input directly.
fn funcs() -> Program {
    let mut ops: Vec<Op> = Func::ALL.iter().map(|&f| Op::Call(f, I(0))).collect();
    ops.push(Op::Call(Func::Cos, C(-0.5)));
    ops.push(Op::Call(Func::Abs, C(-0.0)));
    let n = ops.len() as u32;
    let mut outputs: Vec<Operand> = (0..n).map(R).collect();
    outputs.push(C(-3.25));
    outputs.push(I(0));
    Program {
        constants: Vec::new(),
        inputs: names(&["u"]),
        outputs: (0..outputs.len()).map(|k| format!("f{k}")).collect(),
        variants: vec![],
        fallback: Block {
            lets: lets(ops),
            outputs,
            fused_calls: 0,
        },
    }
}

fn funcs_direct(u: f64) -> Vec<f64> {
    let mut v: Vec<f64> = Func::ALL.iter().map(|f| f.apply(u)).collect();
    v.extend([(-0.5f64).cos(), 0.0, -3.25, u]);
    v
}

const SERIES: [f64; 5] = [1.0, 0.0, -1.0 / 6.0, 0.0, 1.0 / 120.0];

/// sin θ / θ with series variants at 0 and at 2 (a second guard with a non-zero centre),
/// a Poly, powi, an unused input `k` and `θ³`-scaled second output.
fn sinc() -> Program {
    Program {
        constants: Vec::new(),
        inputs: names(&["theta", "k"]),
        outputs: names(&["sinc", "cube"]),
        variants: vec![
            Variant {
                guard: Guard {
                    input: 0,
                    center: 0.0,
                    radius: 1e-3,
                },
                block: Block {
                    lets: lets(vec![Op::Poly(I(0), SERIES.to_vec()), Op::Powi(I(0), 3)]),
                    outputs: vec![R(0), R(1)],
                    fused_calls: 0,
                },
            },
            Variant {
                guard: Guard {
                    input: 0,
                    center: 2.0,
                    radius: 0.125,
                },
                block: Block {
                    lets: lets(vec![
                        Op::Sub(I(0), C(2.0)),
                        Op::Poly(R(0), vec![-2.5, 0.75]),
                        Op::Poly(R(0), vec![7.0]),
                    ]),
                    outputs: vec![R(1), R(2)],
                    fused_calls: 0,
                },
            },
        ],
        fallback: Block {
            lets: lets(vec![
                Op::Call(Func::Sin, I(0)),
                Op::Div(R(0), I(0)),
                Op::Powi(I(0), -3),
                Op::Mul(R(2), C(std::f64::consts::LN_2)),
            ]),
            outputs: vec![R(1), R(3)],
            fused_calls: 0,
        },
    }
}

fn sinc_direct(t: f64) -> Vec<f64> {
    if t.abs() < 1e-3 {
        let (last, rest) = SERIES.split_last().unwrap();
        let p = rest.iter().rev().fold(*last, |acc, &c| c + t * acc);
        vec![p, t.powi(3)]
    } else if (t - 2.0).abs() < 0.125 {
        vec![-2.5 + (t - 2.0) * 0.75, 7.0]
    } else {
        vec![t.sin() / t, t.powi(-3) * std::f64::consts::LN_2]
    }
}

/// Inputs named like the default register prefix force another one.
fn clash() -> Program {
    Program {
        constants: Vec::new(),
        inputs: names(&["t0", "t1x"]),
        outputs: names(&["s"]),
        variants: vec![],
        fallback: Block {
            lets: lets(vec![Op::Add(I(0), I(1)), Op::Mul(R(0), R(0))]),
            outputs: vec![R(1)],
            fused_calls: 0,
        },
    }
}

/// `sin_cos`: both halves read, tan as their quotient, a `sin_cos` whose cos half is dead
/// and one whose sin half is dead (the emitter binds `_`).
fn sincos() -> Program {
    let l = |dst, op| Let { dst, op };
    Program {
        constants: Vec::new(),
        inputs: names(&["x"]),
        outputs: names(&["s", "c", "t", "st", "ch"]),
        variants: vec![],
        fallback: Block {
            lets: vec![
                l(0, Op::SinCos(I(0))),          // 0: sin x, 1: cos x
                l(2, Op::Div(R(0), R(1))),       // 2: tan x
                l(3, Op::SinCos(R(2))),          // 3: sin tan x, 4: dead
                l(5, Op::SinCos(C(-0.5))),       // 5: dead, 6: cos(−0.5)
                l(7, Op::Call(Func::Sin, I(0))), // 7: dead
            ],
            outputs: vec![R(0), R(1), R(2), R(3), R(6)],
            fused_calls: 2,
        },
    }
}

/// A program with its direct implementation and evaluation points.
struct Case {
    name: &'static str,
    program: Program,
    direct: fn(&[f64]) -> Vec<f64>,
    points: Vec<Vec<f64>>,
}

fn cases() -> Vec<Case> {
    vec![
        Case {
            name: "arith",
            program: arith(),
            direct: |p| arith_direct(p[0], p[1]),
            points: vec![
                vec![0.5, 2.0],
                vec![1.25, -0.75],
                vec![0.1, 3.0],
                vec![2.5, 0.3],
            ],
        },
        Case {
            name: "funcs",
            program: funcs(),
            direct: |p| funcs_direct(p[0]),
            points: vec![vec![0.1], vec![0.5], vec![0.77]],
        },
        Case {
            name: "sinc",
            program: sinc(),
            direct: |p| sinc_direct(p[0]),
            points: vec![
                vec![0.0, 1.0],
                vec![1e-4, 1.0],
                vec![-9e-4, 1.0],
                vec![0.5, 1.0],
                vec![2.05, 1.0],
                vec![1.9, 1.0],
                vec![-3.0, 1.0],
            ],
        },
        Case {
            name: "sincos",
            program: sincos(),
            direct: |p| {
                let t = p[0].sin() / p[0].cos();
                vec![p[0].sin(), p[0].cos(), t, t.sin(), (-0.5f64).cos()]
            },
            points: vec![vec![0.1], vec![-1.3], vec![2.5]],
        },
        Case {
            name: "clash",
            program: clash(),
            direct: |p| vec![(p[0] + p[1]) * (p[0] + p[1])],
            points: vec![vec![1.0, 2.0], vec![-0.5, 0.25]],
        },
    ]
}

use support::ulps;

#[test]
fn evaluator_matches_direct_computation() {
    for case in cases() {
        let mut ev = Evaluator::new(&case.program);
        assert_eq!(ev.n_inputs(), case.program.inputs.len());
        assert_eq!(ev.n_outputs(), case.program.outputs.len());
        let mut out = vec![0.0; ev.n_outputs()];
        for p in &case.points {
            ev.eval(p, &mut out);
            let want = (case.direct)(p);
            assert_eq!(out, ev.eval_vec(p));
            for (k, (&got, &want)) in out.iter().zip(&want).enumerate() {
                assert!(
                    got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                    "{} output {k} at {p:?}: evaluator {got:e}, direct {want:e}",
                    case.name
                );
            }
        }
    }
}

#[test]
fn evaluator_takes_first_matching_variant() {
    let mut p = sinc();
    // An overlapping second guard never wins over the first.
    p.variants[1].guard = Guard {
        input: 0,
        center: 0.0,
        radius: 1.0,
    };
    let mut ev = Evaluator::new(&p);
    assert_eq!(ev.eval_vec(&[0.0, 0.0]), vec![1.0, 0.0]);
    assert_eq!(
        ev.eval_vec(&[0.5, 0.0]),
        vec![-2.5 + (0.5 - 2.0) * 0.75, 7.0]
    );
    // NaN satisfies no guard: the fallback runs.
    assert!(ev.eval_vec(&[f64::NAN, 0.0])[0].is_nan());
    // The boundary is exclusive.
    let at = ev.eval_vec(&[1.0, 0.0]);
    assert_eq!(at[0], 1.0f64.sin());
}

#[test]
#[should_panic(expected = "expected 2 inputs, got 1")]
fn evaluator_panics_on_input_length() {
    Evaluator::new(&sinc()).eval_vec(&[1.0]);
}

#[test]
#[should_panic(expected = "output slice of length 2, got 3")]
fn evaluator_panics_on_output_length() {
    let mut out = [0.0; 3];
    Evaluator::new(&sinc()).eval(&[1.0, 0.0], &mut out);
}

#[test]
#[should_panic(expected = "register 5 is used before it is defined")]
fn evaluator_rejects_undefined_register() {
    let p = Program {
        constants: Vec::new(),
        inputs: names(&["x"]),
        outputs: names(&["y"]),
        variants: vec![],
        fallback: Block {
            lets: lets(vec![Op::Add(I(0), R(5))]),
            outputs: vec![R(0)],
            fused_calls: 0,
        },
    };
    Evaluator::new(&p);
}

fn lit(v: f64) -> String {
    format!("f64::from_bits({:#x})", v.to_bits())
}

/// Emits every case with `opts` and a `main` printing `{:e}` of every output at every point;
/// returns the source and the evaluator's values in the same order (inputs rounded to the
/// float type first).
fn bundle(opts: &EmitOptions) -> (String, Vec<f64>) {
    let (ty, round): (&str, fn(f64) -> f64) = match opts.float {
        FloatTy::F64 => ("", |v| v),
        FloatTy::F32 => (" as f32", |v| f64::from(v as f32)),
    };
    let mut src = String::new();
    let mut main = String::from("fn main() {\n");
    let mut expected = Vec::new();
    for case in cases() {
        let f = emit_fn(
            &case.program,
            case.name,
            &format!("The `{}` case.", case.name),
            opts,
        );
        src.push_str(&format_items(&f).expect("emitted fn parses"));
        let mut ev = Evaluator::new(&case.program);
        for p in &case.points {
            let args: Vec<String> = p.iter().map(|&v| format!("{}{ty}", lit(v))).collect();
            writeln!(
                main,
                "    for v in {}({}) {{ println!(\"{{:e}}\", v); }}",
                case.name,
                args.join(", ")
            )
            .unwrap();
            let rounded: Vec<f64> = p.iter().map(|&v| round(v)).collect();
            expected.extend(ev.eval_vec(&rounded));
        }
    }
    main.push_str("}\n");
    src.push_str(&main);
    (src, expected)
}

#[test]
fn emitted_f64_std_matches_evaluator() {
    let (src, expected) = bundle(&EmitOptions::default());
    let stdout = support::compile_and_run("emit_f64_std", &src);
    let got: Vec<f64> = stdout.lines().map(|l| l.parse().unwrap()).collect();
    assert_eq!(got.len(), expected.len(), "{stdout}");
    for (k, (&g, &e)) in got.iter().zip(&expected).enumerate() {
        let rel = ((g - e) / e).abs();
        assert!(
            ulps(g, e) <= 4 || rel <= 1e-15,
            "value {k}: compiled {g:e}, evaluator {e:e}"
        );
    }
}

/// A `libm` stand-in backed by std, so the `Libm` emission can be compiled and run here.
fn libm_shim() -> String {
    let mut s = String::from("#[allow(dead_code)]\nmod libm {\n");
    for f in Func::ALL {
        writeln!(
            s,
            "    pub fn {}(x: f64) -> f64 {{ x.{}() }}",
            f.libm_name(),
            f.name()
        )
        .unwrap();
    }
    s.push_str("    pub fn pow(x: f64, y: f64) -> f64 { x.powf(y) }\n");
    s.push_str("    pub fn sincos(x: f64) -> (f64, f64) { x.sin_cos() }\n}\n");
    s
}

#[test]
fn emitted_f64_libm_matches_evaluator() {
    let opts = EmitOptions {
        math: MathLib::Libm,
        ..EmitOptions::default()
    };
    let (src, expected) = bundle(&opts);
    let stdout = support::compile_and_run("emit_f64_libm", &(libm_shim() + &src));
    let got: Vec<f64> = stdout.lines().map(|l| l.parse().unwrap()).collect();
    assert_eq!(got.len(), expected.len(), "{stdout}");
    for (k, (&g, &e)) in got.iter().zip(&expected).enumerate() {
        assert!(
            ulps(g, e) <= 4,
            "value {k}: compiled {g:e}, evaluator {e:e}"
        );
    }
}

#[test]
fn emitted_f32_std_matches_evaluator() {
    let opts = EmitOptions {
        float: FloatTy::F32,
        ..EmitOptions::default()
    };
    let (src, expected) = bundle(&opts);
    let stdout = support::compile_and_run("emit_f32_std", &src);
    let got: Vec<f64> = stdout
        .lines()
        .map(|l| f64::from(l.parse::<f32>().unwrap()))
        .collect();
    assert_eq!(got.len(), expected.len(), "{stdout}");
    for (k, (&g, &e)) in got.iter().zip(&expected).enumerate() {
        let ok = if e.abs() < 1e-30 {
            g.abs() < 1e-30
        } else {
            ((g - e) / e).abs() <= 1e-5
        };
        assert!(ok, "value {k}: compiled f32 {g:e}, evaluator {e:e}");
    }
}

#[test]
fn emitter_is_deterministic_and_avoids_prefix_clash() {
    let opts = EmitOptions::default();
    for case in cases() {
        let a = format_items(&emit_fn(&case.program, "f", "", &opts)).unwrap();
        let b = format_items(&emit_fn(&case.program.clone(), "f", "", &opts)).unwrap();
        assert_eq!(a, b);
    }
    let text = format_items(&emit_fn(&clash(), "f", "", &opts)).unwrap();
    assert!(text.contains("let tt0 = t0 + t1x;"), "{text}");
}

#[test]
fn emitter_literals_and_paths() {
    let text = format_items(&emit_fn(&arith(), "f", "", &EmitOptions::default())).unwrap();
    assert!(text.contains("::core::f64::consts::PI * "), "{text}");
    assert!(text.contains("x - -0.25_f64"), "{text}");
    assert!(text.contains("-1.0e-300_f64"), "{text}");
    assert!(!text.contains(".sin()"), "dead let emitted:\n{text}");
    let expr = emit_expr(&funcs(), &EmitOptions::default()).to_string();
    assert!(expr.starts_with('{'), "{expr}");
    // Non-finite constants are emitted as paths, never as panics or bare text.
    let nonfinite = Program {
        constants: Vec::new(),
        inputs: names(&["x"]),
        outputs: names(&["a", "b", "c"]),
        variants: vec![],
        fallback: Block {
            lets: vec![],
            outputs: vec![C(f64::NAN), C(f64::INFINITY), C(f64::NEG_INFINITY)],
            fused_calls: 0,
        },
    };
    let text = format_items(&emit_fn(&nonfinite, "g", "", &EmitOptions::default())).unwrap();
    assert!(text.contains("let _ = x;"), "{text}");
    assert!(
        text.contains("[f64::NAN, f64::INFINITY, -f64::INFINITY]"),
        "{text}"
    );
}

#[test]
fn snapshot_f64_std() {
    let text = format_items(&emit_fn(
        &sinc(),
        "sinc",
        "sin θ / θ with series branches.\n\nSecond line.",
        &EmitOptions::default(),
    ))
    .unwrap();
    insta::assert_snapshot!("sinc_f64_std", text);
}

#[test]
fn snapshot_f32_libm() {
    let opts = EmitOptions {
        float: FloatTy::F32,
        math: MathLib::Libm,
        libm_path: "::mirror_runtime::libm".to_string(),
        ..EmitOptions::default()
    };
    let text = format_items(&emit_fn(&sinc(), "sinc", "sin θ / θ.", &opts)).unwrap();
    assert!(
        text.contains("::mirror_runtime::libm::sinf(theta)"),
        "{text}"
    );
    assert!(
        text.contains("::mirror_runtime::libm::fabsf(theta - 2.0_f32)"),
        "{text}"
    );
    assert!(
        !text.contains(".sin()") && !text.contains(".powi("),
        "{text}"
    );
    insta::assert_snapshot!("sinc_f32_libm", text);
    let arith = format_items(&emit_fn(&arith(), "arith", "Arithmetic.", &opts)).unwrap();
    assert!(arith.contains("::mirror_runtime::libm::powf("), "{arith}");
    insta::assert_snapshot!("arith_f32_libm", arith);
}

#[test]
fn libm_f64_uses_plain_names() {
    let opts = EmitOptions {
        math: MathLib::Libm,
        ..EmitOptions::default()
    };
    let text = format_items(&emit_fn(&funcs(), "funcs", "All functions.", &opts)).unwrap();
    for f in Func::ALL {
        let call = format!("libm::{}(u)", f.libm_name());
        assert!(text.contains(&call), "missing {call}:\n{text}");
    }
    assert!(!text.contains("abs()"), "{text}");
}

#[test]
fn sin_cos_emits_one_call_and_binds_unread_halves_to_underscore() {
    let std = format_items(&emit_fn(&sincos(), "f", "", &EmitOptions::default())).unwrap();
    assert!(std.contains("let (t0, t1) = x.sin_cos();"), "{std}");
    assert!(std.contains("let (t3, _) = t2.sin_cos();"), "{std}");
    assert!(std.contains("let (_, t6) = (-0.5_f64).sin_cos();"), "{std}");
    assert!(!std.contains("t7"), "dead let emitted:\n{std}");
    let opts = EmitOptions {
        float: FloatTy::F32,
        math: MathLib::Libm,
        libm_path: "::mirror_runtime::libm".to_string(),
        ..EmitOptions::default()
    };
    let f32 = format_items(&emit_fn(&sincos(), "f", "", &opts)).unwrap();
    assert!(
        f32.contains("let (t0, t1) = ::mirror_runtime::libm::sincosf(x);"),
        "{f32}"
    );
    let c = sincos().fallback.op_counts();
    assert_eq!(c.calls.get("sin_cos"), Some(&3), "{c:?}");
    assert_eq!(c.calls.get("sin"), Some(&1), "{c:?}");
    assert_eq!((c.transcendental(), c.transcendental_unfused()), (4, 6));
    assert_eq!(c.transcendental_label(), "6 → 4");
}

#[test]
fn rect_reference_csv_parses() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/rect_reference.csv");
    let text = std::fs::read_to_string(path).expect("read rect_reference.csv");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("theta,gamma,d1gamma,d2gamma,d3gamma"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 12);
    for r in &rows {
        assert_eq!(r.len(), 5);
        assert!(r.iter().all(|v| v.is_finite()), "{r:?}");
    }
    assert_eq!(rows[0][0], 0.0);
    assert_eq!(rows[11][0], 0.0471);
}

#[test]
fn named_constants_are_written_by_name_and_evaluated_by_value() {
    // y = (c·d)·x: c·d is arithmetic on constants alone, a const item; c and d by name.
    let mut g = mirror_symbolic::Graph::new();
    let x = g.var("x");
    let c = g.named_constant("c", 3.0);
    let d = g.named_constant("d", 0.1);
    let y = g.product(&[x, c, d]);
    let xs = g.symbol("x");
    let p = mirror_symbolic::lower(
        &mut g,
        &[("x".to_string(), xs)],
        &[("y".to_string(), y)],
        &[],
        &mirror_symbolic::LowerOptions::default(),
    )
    .unwrap();
    assert_eq!(p.constants.len(), 2, "{p:?}");
    let ops = p.fallback.op_counts();
    assert_eq!((ops.arithmetic(), ops.constant), (1, 1), "{ops:?}");
    let mut opts = EmitOptions::default();
    opts.constants.insert("c".into(), "C".into());
    opts.constants.insert("d".into(), "D[1]".into());
    let text = format_items(&emit_fn(&p, "f", "", &opts)).unwrap();
    assert!(text.contains("const T0: f64 = C * D[1];"), "{text}");
    assert!(text.contains("T0 * x"), "{text}");
    // Without names the values are written, and the evaluator uses them: (3·0.1)·2.
    let plain = format_items(&emit_fn(&p, "f", "", &EmitOptions::default())).unwrap();
    assert!(plain.contains("3.0_f64 * 0.1_f64"), "{plain}");
    let v = Evaluator::new(&p).eval_vec(&[2.0])[0];
    assert_eq!(v, (3.0 * 0.1) * 2.0);
}
