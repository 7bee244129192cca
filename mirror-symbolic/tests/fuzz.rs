//! Fuzzing the parse → kernel design → lowering → evaluation → emission path with proptest
//! at scale. Kept out of CI (`#[ignore]`); run it with
//! `PROPTEST_CASES=100000 cargo test --release -p mirror-symbolic --test fuzz -- --ignored`.
//! Any panic is a failure that proptest shrinks; each one found becomes a regression test in
//! `tests/malformed.rs` or `tests/rect_reference.rs`.

use mirror_symbolic::{
    design_kernel, emit_fn, family_program, format_items, parse_str, EmitOptions, Evaluator, Graph,
    LowerOptions, Scope,
};
use proptest::prelude::*;

/// Token soup biased towards the grammar, so that many inputs parse and reach the back end.
fn source() -> impl Strategy<Value = String> {
    let tok = prop_oneof![
        Just("theta".to_string()),
        Just("a".to_string()),
        Just("pi".to_string()),
        Just("+".to_string()),
        Just("-".to_string()),
        Just("*".to_string()),
        Just("/".to_string()),
        Just("^".to_string()),
        Just("(".to_string()),
        Just(")".to_string()),
        Just(",".to_string()),
        Just(".".to_string()),
        prop::sample::select(vec![
            "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "ln",
            "log10", "sqrt", "abs", "powi", "powf", "ln_1p", "exp_m1", "foo",
        ])
        .prop_map(|s| format!("{s}(")),
        (-3i32..6).prop_map(|i| i.to_string()),
        prop::sample::select(vec!["0.5", "1e-3", "2.5e2", "0.0", "1e308", "1e-320"])
            .prop_map(String::from),
        "[ -~]{0,3}",
    ];
    prop::collection::vec(tok, 0..40).prop_map(|v| v.join(" "))
}

fn run(src: &str) {
    let mut g = Graph::new();
    let mut scope = Scope::new();
    let th = g.var("theta");
    scope.insert("theta".into(), th);
    let a = g.constant(1.5);
    scope.insert("a".into(), a);
    let Ok(body) = parse_str(&mut g, src, &scope) else {
        return;
    };
    let var = g.find_symbol("theta").expect("theta");
    let f = g.define_function("gamma", var, body);
    let Ok(design) = design_kernel(&mut g, f, -0.05, 0.05, 3, f64::EPSILON / 2.0) else {
        return;
    };
    let Ok(p) = family_program(&mut g, &design, "theta", 3, &LowerOptions::default()) else {
        return;
    };
    let mut ev = Evaluator::new(&p);
    for t in [0.0, 1e-9, -0.01, 0.03] {
        let _ = ev.eval_vec(&[t]);
    }
    let code = format_items(&emit_fn(&p, "f", "fuzz", &EmitOptions::default()));
    assert!(code.is_ok(), "emitted code does not parse for `{src}`");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]
    #[test]
    #[ignore]
    fn parse_lower_emit_never_panics(src in source()) {
        run(&src);
    }
}
