//! Bounded work: expression size and depth after helper substitution, long chains parsed in
//! n log n, and the graph's node budget stopping a derivative that grows too fast.

use mirror_symbolic::parse::{MAX_GRAPH_DEPTH, MAX_NODES};
use mirror_symbolic::{parse_str, Graph, Scope};

fn theta_scope(g: &mut Graph) -> Scope {
    let mut scope = Scope::new();
    let v = g.var("theta");
    scope.insert("theta".into(), v);
    scope
}

#[test]
fn expressions_over_the_node_limit_are_rejected_after_parsing() {
    let mut g = Graph::new();
    let scope = theta_scope(&mut g);
    // ≈ 5 nodes per term: 3 000 terms pass, 10 000 do not.
    let sum = |n: usize| {
        (1..=n)
            .map(|i| format!("{i}.0e-6 * sin({i}.0 * theta)"))
            .collect::<Vec<_>>()
            .join(" + ")
    };
    let ok = parse_str(&mut g, &sum(1_000), &scope).expect("1 000 terms parse");
    assert!(g.size_and_depth(ok).0 <= MAX_NODES);
    let errs = parse_str(&mut g, &sum(10_000), &scope).expect_err("10 000 terms");
    let m = errs[0].full_message();
    assert!(
        m.contains("distinct nodes") && m.contains(&MAX_NODES.to_string()),
        "{m}"
    );
    assert_eq!(
        errs[0].range.as_ref().map(|r| r.start),
        Some(0),
        "at the start"
    );
}

#[test]
fn depth_counts_substituted_helpers() {
    // A chain of helpers, each one level deeper: each parses alone within the bracket limit,
    // but the substituted graph passes MAX_GRAPH_DEPTH.
    let mut g = Graph::new();
    let mut scope = theta_scope(&mut g);
    let mut prev = "theta".to_string();
    let mut first_error = None;
    for i in 0..(MAX_GRAPH_DEPTH + 10) {
        let name = format!("h{i}");
        match parse_str(&mut g, &format!("ln(1.0 + {prev})"), &scope) {
            Ok(id) => {
                scope.insert(name.clone(), id);
                prev = name;
            }
            Err(es) => {
                first_error = Some((i, es[0].full_message()));
                break;
            }
        }
    }
    let (i, m) = first_error.expect("the chain is rejected");
    assert!(
        m.contains("levels deep") && m.contains(&MAX_GRAPH_DEPTH.to_string()),
        "{m}"
    );
    assert!(i + 1 >= MAX_GRAPH_DEPTH / 2, "rejected at helper {i}");
}

#[test]
fn long_runs_build_the_same_canonical_node() {
    // Past 32 operands a run is combined at once: the result is the canonical node that
    // pairwise building gives (n log n work instead of n²).
    let mut g = Graph::new();
    let scope = theta_scope(&mut g);
    let factors: Vec<String> = (1..=500)
        .map(|i| format!("(1.0 + {i}.0e-4 * sin(theta))"))
        .collect();
    let parsed = parse_str(&mut g, &factors.join(" * "), &scope).expect("parses");
    // No partial product per factor was interned (pairwise: ≈ 125 000 operands).
    assert!(g.operand_total() < 5_000, "{} operands", g.operand_total());
    let mut pairwise = None;
    for f in &factors {
        let id = parse_str(&mut g, f, &scope).expect("factor");
        pairwise = Some(match pairwise {
            None => id,
            Some(acc) => g.mul(acc, id),
        });
    }
    assert_eq!(Some(parsed), pairwise);
    let terms: Vec<String> = (1..=500)
        .map(|i| format!("{i}.0 * sin({i}.0 * theta)"))
        .collect();
    let src = format!("{} - 3.0 * theta / 2.0 + theta", terms.join(" - "));
    let parsed = parse_str(&mut g, &src, &scope).expect("parses");
    let mut acc = parse_str(&mut g, &terms[0], &scope).expect("term");
    for t in &terms[1..] {
        let id = parse_str(&mut g, t, &scope).expect("term");
        acc = g.sub(acc, id);
    }
    let tail = parse_str(&mut g, "3.0 * theta / 2.0", &scope).expect("tail");
    acc = g.sub(acc, tail);
    let th = g.var("theta");
    acc = g.add(acc, th);
    assert_eq!(parsed, acc);
}

#[test]
fn the_node_budget_stops_a_derivative_that_grows_too_fast() {
    // d³/dθ³ of a product of 300 factors has ~300³ operand references.
    let mut g = Graph::new();
    let scope = theta_scope(&mut g);
    let src = (1..=300)
        .map(|i| format!("(1.0 + {i}.0e-4 * sin(theta + {i}.0e-3))"))
        .collect::<Vec<_>>()
        .join(" * ");
    let p = parse_str(&mut g, &src, &scope).expect("parses");
    assert!(!g.exhausted());
    g.set_budget(50_000, 200_000);
    let s = g.find_symbol("theta").expect("theta");
    let d3 = g.derivative_n(p, s, 3);
    assert!(g.exhausted(), "the budget is reached");
    assert!(g.len() <= 50_001 && g.operand_total() <= 200_000);
    // What an exhausted graph hands out is a NaN placeholder, and further work is refused.
    assert!(g.as_const(d3).is_some_and(f64::is_nan));
    let n = g.len();
    let again = g.derivative(d3, s);
    assert!(g.as_const(again).is_some_and(f64::is_nan) && g.len() == n);
}

#[test]
fn the_default_budget_has_room_for_a_moderate_design() {
    // The rectangular γ, differentiated three times, stays far below the default budget.
    let mut g = Graph::new();
    let mut scope = theta_scope(&mut g);
    for (n, v) in [("d", 12e-6), ("L", 230e-6), ("l", 40e-6)] {
        let c = g.constant(v);
        scope.insert(n.into(), c);
    }
    let src = "d / (L * sin(theta)) * ln((d - 0.5 * l * tan(theta)) / (d - L * sin(theta)))";
    let gamma = parse_str(&mut g, src, &scope).expect("parses");
    let s = g.find_symbol("theta").expect("theta");
    g.derivative_n(gamma, s, 3);
    assert!(!g.exhausted());
    assert!(
        g.len() * 100 < g.node_budget() && g.operand_total() * 100 < g.operand_budget(),
        "{} nodes, {} operands",
        g.len(),
        g.operand_total()
    );
}
