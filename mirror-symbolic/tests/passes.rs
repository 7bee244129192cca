//! Each lowering pass on its own, as "expression in, IR text out" (the text form of
//! `Program`'s `Display`): a pass change touches the few lines of its own cases, not a module
//! snapshot. Every case is verified (`Program::verify`) as well.

use mirror_symbolic::{lower, parse_str, Graph, LowerOptions, Program, Scope};

/// Lowers `src` over `x` (and `y` when it appears) with the passes `opts` selects.
fn lowered(src: &str, opts: &LowerOptions) -> Program {
    let mut g = Graph::new();
    let names = ["x", "y"];
    let mut scope = Scope::new();
    for n in names {
        let v = g.var(n);
        scope.insert(n.to_string(), v);
    }
    let e = parse_str(&mut g, src, &scope).expect("parses");
    let inputs: Vec<(String, _)> = names.iter().map(|n| (n.to_string(), g.symbol(n))).collect();
    let p = lower(&mut g, &inputs, &[("f".to_string(), e)], &[], opts).expect("lowers");
    p.verify().expect("verified");
    p
}

/// Only the `build` pass (and CSE when `cse`).
fn build_only(cse: bool) -> LowerOptions {
    LowerOptions {
        accuracy_rewrites: false,
        cse,
        fuse: false,
        reciprocals: false,
    }
}

fn text(src: &str, opts: &LowerOptions) -> String {
    lowered(src, opts).to_string()
}

#[test]
fn build_numbers_values_and_shares_common_subexpressions() {
    let want = "\
program ($x, $y) -> (f)
fallback:
  %0 = sin $x
  %1 = mul %0 %0
  %2 = add $y %1
  f = %2
";
    assert_eq!(text("sin(x) * sin(x) + y", &build_only(true)), want);
}

#[test]
fn fuse_computes_sin_and_cos_of_one_argument_once() {
    let before = text("sin(x) + cos(x)", &build_only(true));
    assert_eq!(before.matches(" = sin ").count(), 1, "{before}");
    assert_eq!(before.matches(" = cos ").count(), 1, "{before}");
    let opts = LowerOptions {
        fuse: true,
        ..build_only(true)
    };
    let want = "\
program ($x, $y) -> (f)
fallback:
  %0, %1 = sin_cos $x
  %2 = add %0 %1
  f = %2
";
    assert_eq!(text("sin(x) + cos(x)", &opts), want);
}

#[test]
fn fuse_writes_tan_as_a_quotient_when_sin_or_cos_is_live() {
    let opts = LowerOptions {
        fuse: true,
        ..build_only(true)
    };
    let t = text("tan(x) + sin(x)", &opts);
    assert!(!t.contains(" = tan "), "{t}");
    assert!(t.contains(" = sin_cos $x"), "{t}");
    assert!(t.contains(" = div %0 %1"), "{t}");
}

#[test]
fn share_reciprocals_divides_once_per_divisor() {
    let src = "x / (y + 1.0) + sin(x) / (y + 1.0)";
    let before = text(src, &build_only(true));
    assert_eq!(before.matches(" = div ").count(), 2, "{before}");
    let opts = LowerOptions {
        reciprocals: true,
        ..build_only(true)
    };
    let after = text(src, &opts);
    assert_eq!(after.matches(" = div ").count(), 1, "{after}");
    assert!(after.contains(" = div 1 "), "one reciprocal: {after}");
}

#[test]
fn the_default_pipeline_verifies_on_a_derivative_heavy_expression() {
    // Every pass together on the kind of expression the laws produce.
    let p = lowered(
        "ln((1.0 - 0.5 * tan(x)) / (1.0 - sin(x))) / sin(x) + y / cos(x)",
        &LowerOptions::default(),
    );
    let t = p.to_string();
    assert!(t.starts_with("program ($x, $y) -> (f)\nfallback:\n"), "{t}");
    assert!(t.contains("sin_cos $x"), "{t}");
}
