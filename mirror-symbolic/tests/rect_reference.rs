//! The rectangular micro-mirror's γ family (paper (30), Table 1) against a 50-digit
//! reference computed by `tests/data/gen_rect_reference.py` (sympy exact derivatives and
//! mpmath high-precision differentiation, cross-checked; see the script's header).

mod support;

use mirror_symbolic::{
    design_kernel, emit_fn, family_program, format_items, parse_str, EmitOptions, Evaluator, Graph,
    KernelDesign, LowerOptions, Program, Scope,
};

const GAMMA: &str = "d / (L * sin(theta)) * ln((d - 0.5 * l * tan(theta)) / (d - L * sin(theta)))";

fn rect_family(max_order: u8) -> (Program, KernelDesign) {
    let (mut g, f) = support::rect_kernel(GAMMA);
    let design = design_kernel(&mut g, f, -0.0475, 0.0475, 3, f64::EPSILON / 2.0).expect("design");
    let p = family_program(
        &mut g,
        &design,
        "theta",
        max_order,
        &LowerOptions::default(),
    )
    .expect("lower");
    (p, design)
}

fn reference() -> Vec<[f64; 5]> {
    let text = include_str!("data/rect_reference.csv");
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.trim().parse().expect("number"))
                .collect();
            [v[0], v[1], v[2], v[3], v[4]]
        })
        .collect()
}

const TOL: [f64; 4] = [1e-13, 1e-12, 1e-10, 1e-8];

fn check(label: &str, theta: f64, got: &[f64], want: &[f64]) {
    for k in 0..4 {
        let rel = ((got[k] - want[k]) / want[k]).abs();
        assert!(
            rel <= TOL[k],
            "{label}: γ^({k})({theta:e}) = {:e}, reference {:e}, rel error {rel:e} > {:e}",
            got[k],
            want[k],
            TOL[k]
        );
    }
}

#[test]
fn the_removable_singularity_is_found_and_proven() {
    let (_, d) = rect_family(3);
    assert_eq!(d.branches.len(), 1, "{:?}", d.breakdowns);
    let b = &d.branches[0];
    assert_eq!(b.center, 0.0);
    assert!(b.radius > 1e-3 && b.radius < 0.05, "radius {}", b.radius);
    // The two branches agree at the switch-over to near machine precision, order by order.
    for (k, a) in b.agreement.iter().enumerate() {
        assert!(
            *a <= [1e-15, 1e-14, 1e-13, 1e-12][k],
            "order {k}: agreement {a:e}"
        );
    }
    assert!(d.genuine_singularities().is_empty());
}

#[test]
fn evaluator_matches_the_high_precision_reference() {
    let (p, _) = rect_family(3);
    let mut ev = Evaluator::new(&p);
    let refs = reference();
    assert_eq!(refs.len(), 12);
    for r in &refs {
        let got = ev.eval_vec(&[r[0]]);
        check("evaluator", r[0], &got, &r[1..]);
    }
}

#[test]
fn emitted_code_matches_the_high_precision_reference() {
    let (p, _) = rect_family(3);
    let f = emit_fn(
        &p,
        "gamma_family",
        "γ, γ′, γ″, γ‴ of the rectangular mirror.",
        &EmitOptions::default(),
    );
    let code = format_items(&f).expect("formats");
    let refs = reference();
    let thetas: Vec<String> = refs.iter().map(|r| format!("{:e}_f64", r[0])).collect();
    let src = format!(
        "{code}\nfn main() {{\n    for t in [{}] {{\n        let v = gamma_family(t);\n        println!(\"{{:e}} {{:e}} {{:e}} {{:e}}\", v[0], v[1], v[2], v[3]);\n    }}\n}}\n",
        thetas.join(", ")
    );
    let out = support::compile_and_run("rect_gamma_family", &src);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), refs.len());
    let mut ev = Evaluator::new(&p);
    for (line, r) in lines.iter().zip(&refs) {
        let got: Vec<f64> = line.split(' ').map(|x| x.parse().expect("float")).collect();
        check("compiled", r[0], &got, &r[1..]);
        // And the two back ends agree with each other.
        let e = ev.eval_vec(&[r[0]]);
        for k in 0..4 {
            assert!(
                ((got[k] - e[k]) / e[k]).abs() <= 1e-15,
                "backends differ at {:e}",
                r[0]
            );
        }
    }
}

#[test]
fn no_nan_or_infinity_on_a_dense_grid() {
    let (p, _) = rect_family(3);
    let mut ev = Evaluator::new(&p);
    let (lo, hi) = (-0.005f64, 0.0475f64);
    let n = 100_000;
    let mut out = [0.0; 4];
    let mut xs: Vec<f64> = (0..=n)
        .map(|i| lo + (hi - lo) * i as f64 / n as f64)
        .collect();
    xs.extend([0.0, -0.0, 1e-300, -1e-300, f64::MIN_POSITIVE]);
    for x in xs {
        ev.eval(&[x], &mut out);
        assert!(
            out.iter().all(|v| v.is_finite()),
            "non-finite at θ = {x:e}: {out:?}"
        );
    }
}

#[test]
fn op_counts_of_gamma_and_two_derivatives() {
    let (p, _) = rect_family(2);
    let c = p.fallback.op_counts();
    assert!(c.arithmetic() <= 70, "{c:?}");
    assert!(c.transcendental() <= 4, "{c:?}");
    insta::assert_snapshot!(
        "rect_gamma_d2_op_counts",
        format!(
            "arithmetic {} (add {}, sub {}, mul {}, div {}, neg {}, powi {})\ncalls {:?}\ntranscendental {} (before → after fusion)\nseries variants {}",
            c.arithmetic(),
            c.add,
            c.sub,
            c.mul,
            c.div,
            c.neg,
            c.powi,
            c.calls,
            c.transcendental_label(),
            p.variants.len()
        )
    );
}

/// γ written as a sum of pole terms that cancel (an expanded logarithm, and 1/θ − cot θ):
/// the Laurent arithmetic still proves the singularity removable and the branch matches
/// the product form.
#[test]
fn removable_singularities_of_sums_of_poles() {
    let family = |src: &str| {
        let mut g = Graph::new();
        let mut scope = Scope::new();
        for (n, v) in [("d", 12e-6), ("L", 230e-6)] {
            let c = g.constant(v);
            scope.insert(n.to_string(), c);
        }
        let th = g.var("theta");
        scope.insert("theta".into(), th);
        let body = parse_str(&mut g, src, &scope).expect("parses");
        let var = g.find_symbol("theta").expect("theta");
        let f = g.define_function("gamma", var, body);
        let design =
            design_kernel(&mut g, f, -0.0475, 0.0475, 3, f64::EPSILON / 2.0).expect("design");
        assert_eq!(design.branches.len(), 1, "{src}: {:?}", design.breakdowns);
        let p =
            family_program(&mut g, &design, "theta", 3, &LowerOptions::default()).expect("lower");
        Evaluator::new(&p)
    };
    let mut product = family("d / (L * sin(theta)) * ln(d / (d - L * sin(theta)))");
    let mut sum =
        family("d / (L * sin(theta)) * ln(d) - d / (L * sin(theta)) * ln(d - L * sin(theta))");
    for t in [0.0, 1e-9, -1e-6, 0.003, -0.0035, 0.01, 0.03] {
        let (a, b) = (product.eval_vec(&[t]), sum.eval_vec(&[t]));
        for k in 0..3 {
            assert!(
                ((a[k] - b[k]) / a[k]).abs() < 1e-9,
                "γ^({k})({t}): {} vs {}",
                a[k],
                b[k]
            );
        }
    }
    let mut cot = family("1.0 / theta - cos(theta) / sin(theta)");
    let v = cot.eval_vec(&[0.0]);
    assert_eq!(v[0], 0.0);
    assert!((v[1] - 1.0 / 3.0).abs() < 1e-14, "{v:?}");
    assert!(v.iter().all(|x| x.is_finite()));
}
