//! Removable singularities away from 0, and several of them: each gets its own series branch,
//! checked against independent references, and where no accurate branch exists the design
//! fails loudly instead of emitting wrong numbers.

mod support;

use mirror_symbolic::{
    design_kernel, emit_fn, family_program, format_items, EmitOptions, Evaluator, KernelDesign,
    LowerOptions, Program, SeriesError,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

const RECT: &str = "d / (L * sin(theta)) * ln((d - 0.5 * l * tan(theta)) / (d - L * sin(theta)))";

/// Designs and lowers the γ family of `src` (parameters d, L, l of the rectangular mirror).
fn family(src: &str, interval: (f64, f64)) -> Result<(Program, KernelDesign), SeriesError> {
    let (mut g, f) = support::rect_kernel(src);
    let eps = f64::EPSILON / 2.0;
    let design = design_kernel(&mut g, f, interval.0, interval.1, 3, eps)?;
    let p = family_program(&mut g, &design, "theta", 3, &LowerOptions::default()).expect("lower");
    Ok((p, design))
}

fn reference() -> Vec<[f64; 5]> {
    include_str!("data/removable_reference.csv")
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
            [v[0], v[1], v[2], v[3], v[4]]
        })
        .collect()
}

const TOL: [f64; 4] = [1e-13, 1e-12, 1e-10, 1e-8];

/// The hostile-inputs case: the rectangular γ plus `1e-3·sin(θ + 0.01)/(θ + 0.01)`, a second
/// 0/0 at θ = −0.01. Both the evaluator and the emitted code match a 300-digit reference
/// (`data/gen_removable_reference.py`) at and around both points, γ(0) included.
#[test]
fn a_second_removable_point_gets_its_own_branch() {
    let src = format!("{RECT} + 1e-3 * sin(theta + 0.01) / (theta + 0.01)");
    let (p, design) = family(&src, (-0.0471, 0.0471)).expect("design");
    let centres: Vec<f64> = design.branches.iter().map(|b| b.center).collect();
    assert_eq!(centres, vec![-0.01, 0.0], "{:?}", design.breakdowns);
    for b in &design.branches {
        assert!(
            b.radius > 1e-4,
            "branch at {}: radius {}",
            b.center,
            b.radius
        );
        assert!(
            b.agreement.iter().all(|a| *a < 1e-11),
            "branch at {}: agreement {:?}",
            b.center,
            b.agreement
        );
    }
    let refs = reference();
    let mut ev = Evaluator::new(&p);
    let code = format_items(&emit_fn(
        &p,
        "gamma_family",
        "γ family.",
        &EmitOptions::default(),
    ))
    .expect("formats");
    let thetas: Vec<String> = refs.iter().map(|r| format!("{:e}_f64", r[0])).collect();
    let main = format!(
        "{code}\nfn main() {{\n    for t in [{}] {{\n        let v = gamma_family(t);\n        println!(\"{{:e}} {{:e}} {{:e}} {{:e}}\", v[0], v[1], v[2], v[3]);\n    }}\n}}\n",
        thetas.join(", ")
    );
    let out = support::compile_and_run("two_removable_points", &main);
    let compiled: Vec<Vec<f64>> = out
        .lines()
        .map(|l| l.split(' ').map(|x| x.parse().expect("float")).collect())
        .collect();
    assert_eq!(compiled.len(), refs.len());
    for (r, c) in refs.iter().zip(&compiled) {
        let e = ev.eval_vec(&[r[0]]);
        for k in 0..4 {
            for (what, got) in [("evaluator", e[k]), ("compiled", c[k])] {
                let rel = ((got - r[k + 1]) / r[k + 1]).abs();
                assert!(
                    rel <= TOL[k],
                    "{what}: γ^({k})({:e}) = {got:e}, reference {:e}, rel {rel:e}",
                    r[0],
                    r[k + 1]
                );
            }
        }
    }
}

/// Two removable points 1e-4 apart in separate terms: each term is a part with its own
/// branch, so neither closed form is evaluated near the other's 0/0.
#[test]
fn close_removable_points_in_separate_terms() {
    let parts = [(Term::Sinc, 1.0, 1.0, 0.0), (Term::Sinc, 1.0, 1.0, 1e-4)];
    let (p, d) = family(&source(&parts), (-0.05, 0.05)).expect("design");
    assert_eq!(d.parts.len(), 3, "two singular parts and the regular one");
    let mut ev = Evaluator::new(&p);
    for t in [
        -0.05,
        -1e-3,
        0.0,
        1e-9,
        5e-5,
        1e-4,
        1e-4 + 1e-12,
        2e-4,
        0.03,
        0.05,
    ] {
        let got = ev.eval_vec(&[t]);
        for (m, g) in got.iter().enumerate() {
            let (want, mag) = reference_at(&parts, m, t);
            assert!(
                (g - want).abs() <= 1e-14 * mag,
                "γ^({m})({t:e}) = {g:e}, reference {want:e}"
            );
        }
    }
}

/// Two removable points 1e-4 apart in one term (one part): no branch radius is both accurate
/// and clear of the other point, so the design is refused with the point named, never
/// accepted with a branch that disagrees with the closed form.
#[test]
fn removable_points_too_close_in_one_term_fail_loudly() {
    let src = "sin(theta) * sin(theta - 1e-4) / (theta * (theta - 1e-4))";
    match family(src, (-0.05, 0.05)) {
        Err(SeriesError::NoBranch { center, reason }) => {
            assert!(center == 0.0 || center == 1e-4, "{center}");
            assert!(reason.contains("disagree"), "{reason}");
        }
        Err(e) => panic!("wrong error: {e}"),
        Ok((_, d)) => panic!("accepted: {:?}", d.branches),
    }
}

// ----- property: random sums of removable terms at random points -----

/// Entire functions with a removable 0/0 in their closed form, and their Taylor coefficients
/// about 0 (the independent reference: summed as power series, not through the library).
#[derive(Clone, Copy, Debug)]
enum Term {
    /// sin z / z
    Sinc,
    /// (1 − cos z) / z²
    Versine,
    /// (eᶻ − 1) / z
    Expm1,
    /// sinh z / z
    Sinhc,
    /// ln(1 + z) / z, for |z| < 1/2 on the interval
    Log1p,
}

impl Term {
    fn source(self, z: &str) -> String {
        match self {
            Term::Sinc => format!("sin({z}) / ({z})"),
            Term::Versine => format!("(1.0 - cos({z})) / powi({z}, 2)"),
            Term::Expm1 => format!("(exp({z}) - 1.0) / ({z})"),
            Term::Sinhc => format!("sinh({z}) / ({z})"),
            Term::Log1p => format!("ln(1.0 + {z}) / ({z})"),
        }
    }

    /// Taylor coefficient of zⁿ.
    fn coeff(self, n: usize) -> f64 {
        let fact = |k: usize| (1..=k).map(|j| j as f64).product::<f64>();
        match self {
            Term::Sinc if n.is_multiple_of(2) => (-1f64).powi((n / 2) as i32) / fact(n + 1),
            Term::Sinhc if n.is_multiple_of(2) => 1.0 / fact(n + 1),
            Term::Versine if n.is_multiple_of(2) => -(-1f64).powi((n / 2 + 1) as i32) / fact(n + 2),
            Term::Expm1 => 1.0 / fact(n + 1),
            Term::Log1p => (-1f64).powi(n as i32) / (n + 1) as f64,
            _ => 0.0,
        }
    }

    /// f⁽ᵐ⁾(z) by the power series (|z| ≤ 2, or ≤ 1/2 for Log1p), and the sum of the
    /// absolute values of its terms (the magnitude rounding is relative to).
    fn derivative(self, m: usize, z: f64) -> (f64, f64) {
        let (mut s, mut a) = (0.0, 0.0);
        for n in (m..120).rev() {
            let falling: f64 = ((n - m + 1)..=n).map(|j| j as f64).product();
            let t = self.coeff(n) * falling * z.powi((n - m) as i32);
            s += t;
            a += t.abs();
        }
        (s, a)
    }
}

/// `(term, weight a, scale b, point p)`: a·f(b·(θ − p)).
type Part = (Term, f64, f64, f64);

fn term() -> impl Strategy<Value = Term> {
    prop_oneof![
        Just(Term::Sinc),
        Just(Term::Versine),
        Just(Term::Expm1),
        Just(Term::Sinhc),
        Just(Term::Log1p),
    ]
}

/// One to three terms at distinct points of [−0.04, 0.04] (a 1e-3 grid), at least `apart`
/// grid steps apart, with scales b in `b`.
fn parts(apart: i32, b: std::ops::Range<f64>) -> impl Strategy<Value = Vec<Part>> {
    proptest::collection::vec((term(), 0.05..2.0f64, b, -40i32..=40, any::<bool>()), 1..=3)
        .prop_map(move |v| {
            let mut seen: Vec<i32> = Vec::new();
            v.into_iter()
                .filter_map(|(t, a, b, p, neg)| {
                    if seen.iter().any(|q| (q - p).abs() < apart) {
                        return None;
                    }
                    seen.push(p);
                    let b = if matches!(t, Term::Log1p) { b / 4.0 } else { b };
                    Some((t, if neg { -a } else { a }, b, p as f64 * 1e-3))
                })
                .collect()
        })
}

fn source(parts: &[Part]) -> String {
    let mut s = String::from("1.0 + 0.3 * theta");
    for &(t, a, b, p) in parts {
        let z = format!("{b:e} * (theta - ({p:e}))");
        s.push_str(&format!(" + {a:e} * {}", t.source(&z)));
    }
    s
}

/// γ⁽ᵐ⁾(θ) of the sum and its magnitude (sum of |terms|).
fn reference_at(parts: &[Part], m: usize, theta: f64) -> (f64, f64) {
    let (mut v, mut mag) = match m {
        0 => (1.0 + 0.3 * theta, 1.0 + (0.3 * theta).abs()),
        1 => (0.3, 0.3),
        _ => (0.0, 0.0),
    };
    for &(t, a, b, p) in parts {
        let (f, fa) = t.derivative(m, b * (theta - p));
        let w = a * b.powi(m as i32);
        v += w * f;
        mag += (w * fa).abs();
    }
    (v, mag)
}

fn runner() -> TestRunner {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(64);
    TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    })
}

/// Checks the designed family of `parts` against the power series at and around every
/// branch (centre, ±1e-12 … ±1e-4, both sides of the switch-over) and on a coarse grid.
/// `Ok(false)` when the design refused (loudly) and `must_design` is off.
fn check_sum(parts: &[Part], must_design: bool) -> Result<bool, TestCaseError> {
    let src = source(parts);
    let (p, design) = match family(&src, (-0.05, 0.05)) {
        Ok(x) => x,
        Err(e @ SeriesError::NoBranch { .. }) if !must_design => {
            let _ = e;
            return Ok(false);
        }
        Err(e) => return Err(TestCaseError::fail(format!("{src}: {e}"))),
    };
    prop_assert_eq!(design.branches.len(), parts.len(), "{}", src);
    let mut ev = Evaluator::new(&p);
    let mut thetas = vec![-0.05, -0.0123, 0.0, 0.0311, 0.05];
    for b in &design.branches {
        let c = b.center;
        for h in [
            0.0,
            1e-12,
            1e-9,
            1e-6,
            1e-4,
            b.radius * 0.999,
            b.radius * 1.001,
        ] {
            thetas.extend([c + h, c - h]);
        }
    }
    let tol = [1e-14, 1e-13, 1e-11, 1e-9];
    for &t in thetas.iter().filter(|t| t.abs() <= 0.05) {
        let got = ev.eval_vec(&[t]);
        for m in 0..4 {
            let (want, mag) = reference_at(parts, m, t);
            let err = (got[m] - want).abs();
            prop_assert!(
                err <= tol[m] * mag.max(1e-300),
                "{}: γ^({})({:e}) = {:e}, reference {:e} (error {:.1e} × magnitude)",
                src,
                m,
                t,
                got[m],
                want,
                err / mag
            );
        }
    }
    Ok(true)
}

/// Well-separated points (≥ 0.02 apart, scales b ≥ 5 so the closed forms are accurate
/// half-way between them): every sum is designed, and matches the reference.
#[test]
fn random_sums_of_removable_terms_match_their_power_series() {
    let result = runner().run(&parts(20, 5.0..20.0), |parts| {
        check_sum(&parts, true).map(|_| ())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
}

/// Points anywhere (as close as 1e-3, scales down to 1): a design either matches the
/// reference or is refused with `NoBranch`; it is never accepted with wrong numbers.
#[test]
fn close_removable_points_are_right_or_refused() {
    let designed = std::cell::Cell::new(0);
    let result = runner().run(&parts(1, 1.0..20.0), |parts| {
        if check_sum(&parts, false)? {
            designed.set(designed.get() + 1);
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    assert!(designed.get() > 0, "no case was designed");
}
