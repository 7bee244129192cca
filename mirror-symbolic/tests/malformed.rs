//! Malformed expressions: each gives an error that names the construct, at its span.

use mirror_symbolic::{parse_str, Graph, Scope};

fn errors(src: &str) -> Vec<(String, Option<std::ops::Range<usize>>)> {
    let mut g = Graph::new();
    let mut scope = Scope::new();
    for n in ["theta", "d", "L"] {
        let v = g.var(n);
        scope.insert(n.to_string(), v);
    }
    match parse_str(&mut g, src, &scope) {
        Ok(id) => panic!("`{src}` parsed as {}", g.to_source(id)),
        Err(es) => es
            .into_iter()
            .map(|e| (e.full_message(), e.range))
            .collect(),
    }
}

#[test]
fn malformed_expressions_name_the_construct_and_its_span() {
    // (source, substring of the message, the text the span must cover)
    let cases: &[(&str, &str, &str)] = &[
        ("foo(theta)", "unknown function `foo`", "foo"),
        ("sinn(theta)", "did you mean `sin`", "sinn"),
        ("theta + x", "unknown name `x`", "x"),
        ("Lx * theta", "did you mean `L`", "Lx"),
        ("theta ^ 2", "`^` is bitwise XOR", "^"),
        ("2theta", "directly followed by `theta`", "2theta"),
        ("", "empty expression", ""),
        ("   ", "empty expression", "   "),
        ("(theta + 1", "unclosed `(`", "("),
        ("theta + 1)", "unmatched `)`", ")"),
        ("(theta]", "mismatched brackets", "(theta]"),
        ("\"abc\"", "string literals", "\""),
        ("|x| x + 1", "closures are not supported", "|x| x + 1"),
        (
            "sin(theta, 1)",
            "takes 1 argument, found 2",
            "sin(theta, 1)",
        ),
        ("powi(theta)", "takes 2 arguments", "powi(theta)"),
        ("powi(theta, 0.5)", "integer literal exponent", "0.5"),
        ("theta / 0", "division by zero", "0"),
        ("theta / (2 - 2)", "division by zero", "(2 - 2)"),
        ("1e999 * theta", "not a finite f64", "1e999"),
        ("theta % 2", "operator `%` is not supported", "%"),
        (
            "if theta { 1 } else { 2 }",
            "`if` expressions are not supported",
            "if theta { 1 } else { 2 }",
        ),
        ("theta as f32", "casts (`as`)", "theta as f32"),
        ("theta[0]", "indexing", "theta[0]"),
        ("2.0f32 * theta", "type suffix `f32`", "2.0f32"),
        (
            "std::f64::consts::PI * theta",
            "paths",
            "std::f64::consts::PI",
        ),
        ("PI * theta", "write `pi`", "PI"),
        ("log(theta)", "ln(x)", "log"),
        ("ln(0)", "evaluates to -inf", "ln(0)"),
        ("sqrt(-1.0) + theta", "evaluates to NaN", "sqrt(-1.0)"),
        ("theta +", "syntax error", ""),
        ("theta.foo()", "unknown function `foo`", "foo"),
        ("true + theta", "booleans", "true"),
        ("x!()", "macro invocations", "x!()"),
    ];
    assert!(cases.len() >= 20);
    for (src, msg, covered) in cases {
        let errs = errors(src);
        let (m, range) = &errs[0];
        assert!(m.contains(msg), "`{src}`: message `{m}` lacks `{msg}`");
        let range = range.clone().unwrap_or_else(|| panic!("`{src}`: no span"));
        if !covered.is_empty() {
            assert_eq!(
                &src[range.clone()],
                *covered,
                "`{src}`: span {range:?} for `{m}`"
            );
        }
    }
}

#[test]
fn deep_nesting_and_long_sums_do_not_overflow() {
    let deep = format!("{}theta{}", "(".repeat(1000), ")".repeat(1000));
    let errs = errors(&deep);
    assert!(errs[0].0.contains("nested deeper"), "{errs:?}");
    let mut g = Graph::new();
    let mut scope = Scope::new();
    let v = g.var("theta");
    scope.insert("theta".into(), v);
    let long = vec!["theta"; 10_000].join(" + ");
    let id = parse_str(&mut g, &long, &scope).expect("long sums parse");
    assert_eq!(g.to_source(id), "10000.0 * theta");
}

#[test]
fn overflowing_coefficients_are_not_distributed_into_powers() {
    // sinh(625)·x squared: distributing would give inf·x², NaN for tiny x.
    let mut g = Graph::new();
    let mut scope = Scope::new();
    let v = g.var("x");
    scope.insert("x".into(), v);
    let id = parse_str(&mut g, "powi(sinh(625.0) * x, 2)", &scope).expect("parses");
    let s = g.find_symbol("x").expect("x");
    let mut env = std::collections::BTreeMap::new();
    env.insert(s, 1e-200);
    let val = g.eval(id, &env);
    assert!(val.is_finite(), "{val}");
    let src = g.to_source(id);
    assert!(!src.contains("inf"), "{src}");
    parse_str(&mut g, &src, &scope).expect("prints back");
}
