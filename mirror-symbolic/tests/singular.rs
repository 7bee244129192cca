//! Series branches near genuine singular points: for each singularity type (a pole, a
//! logarithm, square-root and asin branch points, the half-disk mirror's γ) placed just past
//! the range's edge, the designed γ…γ‴ match a 300-digit reference at ≥ 100 angles within the
//! stated bounds, and no branch claims a bound that its measured error exceeds.

use mirror_symbolic::{
    design_kernel, family_program, parse_str, Evaluator, Graph, KernelDesign, LowerOptions,
    Program, Scope, SeriesError,
};

/// Where the singular point is (`s` of `data/gen_singular_reference.py`).
const S: f64 = 0.05;

/// The bounds γ…γ‴ must meet, relative to the reference value.
const TOL: [f64; 4] = [1e-13, 1e-12, 1e-10, 1e-8];

fn source(kind: &str) -> &'static str {
    match kind {
        "pole" => "sin(theta) / (theta * (1 - theta / s))",
        "log" => "-ln(1 - theta / s) / theta",
        "sqrt" => "(1 - sqrt(1 - theta / s)) / theta",
        "asin" => "asin(theta / s) / theta",
        "halfdisk" => {
            "4 / pi * (1 / kk + pi / (2 * kk * kk) - sqrt(1 - kk * kk) * (pi - 2 * atan(sqrt((1 - kk) / (1 + kk)))) / (kk * kk))"
        }
        _ => unreachable!("unknown kind {kind}"),
    }
}

/// Designs and lowers the family of `kind` on `[lo, hi]`.
fn family(kind: &str, lo: f64, hi: f64) -> Result<(Program, KernelDesign), SeriesError> {
    let mut g = Graph::new();
    let mut scope = Scope::new();
    let s = g.constant(S);
    scope.insert("s".into(), s);
    let th = g.var("theta");
    scope.insert("theta".into(), th);
    let kk = parse_str(&mut g, "sin(theta) / sin(s)", &scope).expect("k parses");
    scope.insert("kk".into(), kk);
    let body = parse_str(&mut g, source(kind), &scope).expect("γ parses");
    let var = g.find_symbol("theta").expect("theta");
    let f = g.define_function("gamma", var, body);
    let design = design_kernel(&mut g, f, lo, hi, 3, f64::EPSILON / 2.0)?;
    let p = family_program(&mut g, &design, "theta", 3, &LowerOptions::default()).expect("lower");
    Ok((p, design))
}

/// Rows of `data/singular_reference.csv`: kind, placement p, θ, f…f‴.
fn reference() -> Vec<(String, f64, f64, [f64; 4])> {
    include_str!("data/singular_reference.csv")
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let n = |i: usize| f[i].parse::<f64>().expect("number");
            (f[0].to_string(), n(1), n(2), [n(3), n(4), n(5), n(6)])
        })
        .collect()
}

/// The branch polynomial at `h` (Horner, as the verification evaluates it).
fn mirror_poly(c: &[f64], h: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &k| acc * h + k)
}

#[test]
fn every_singularity_type_at_every_placement_is_accurate_or_refused() {
    let refs = reference();
    let mut cases: Vec<(String, f64)> = refs.iter().map(|r| (r.0.clone(), r.1)).collect();
    cases.dedup();
    assert_eq!(cases.len(), 20, "5 kinds × 4 placements");
    let mut report = Vec::new();
    let mut failures = Vec::new();
    for (kind, p) in &cases {
        let rows: Vec<_> = refs.iter().filter(|r| &r.0 == kind && r.1 == *p).collect();
        assert!(rows.len() >= 100, "{kind} at {p}: {} angles", rows.len());
        let hi = p * S;
        let lo = -0.3 * hi;
        let (prog, design) = match family(kind, lo, hi) {
            Ok(x) => x,
            // Every case here has an accurate branch (the switch-over moves inwards as the
            // singular point nears): a refusal would be a regression, not a verdict.
            Err(SeriesError::NoBranch { reason, .. }) => {
                failures.push(format!("{kind} at {p}: refused ({reason})"));
                continue;
            }
            Err(e) => panic!("{kind} at {p}: {e}"),
        };
        let mut ev = Evaluator::new(&prog);
        let mut worst = [0.0f64; 4];
        // An odd derivative of an even function is 0 at θ = 0: relative to the derivative's
        // size over the range there.
        let size: Vec<f64> = (0..4)
            .map(|m| rows.iter().map(|r| r.3[m].abs()).fold(0.0, f64::max))
            .collect();
        for (_, _, t, want) in &rows {
            let got = ev.eval_vec(&[*t]);
            for m in 0..4 {
                let rel = (got[m] - want[m]).abs() / want[m].abs().max(1e-9 * size[m]);
                worst[m] = worst[m].max(rel);
            }
        }
        for b in &design.branches {
            report.push(format!(
                "{kind} at {p}: radius {:.3e} of {:.3e}, {} terms, bound {:?}, measured {:?} at {} points; worst {:?}",
                b.radius,
                b.convergence_radius,
                b.coeffs.len(),
                b.bound.iter().map(|w| format!("{w:.1e}")).collect::<Vec<_>>(),
                b.measured.iter().map(|w| format!("{w:.1e}")).collect::<Vec<_>>(),
                b.verified_points,
                worst.map(|w| format!("{w:.1e}"))
            ));
            assert!(
                b.verified_points >= 16,
                "{kind} at {p}: {} points",
                b.verified_points
            );
            // The claim holds where the branch serves: the measured error at the reference
            // angles inside its radius, relative to the terms' magnitude, is within it.
            for (_, _, t, want) in rows.iter().filter(|r| (r.2 - b.center).abs() < b.radius) {
                let h = t - b.center;
                for m in 0..4 {
                    let d = b.derivative_coeffs(m);
                    let mag = d.iter().rev().fold(0.0, |a: f64, c| a * h.abs() + c.abs());
                    let err = (mirror_poly(&d, h) - want[m]).abs() / mag.max(1e-9 * size[m]);
                    if err > b.bound[m] {
                        failures.push(format!(
                            "{kind} at {p}: γ^({m})({t:e}) off by {err:.1e}, the branch claims {:.1e}",
                            b.bound[m]
                        ));
                    }
                }
            }
        }
        for m in 0..4 {
            if worst[m] > TOL[m] {
                failures.push(format!(
                    "{kind} at {p}: γ^({m}) off by {:.2e} relative (bound {:.0e})",
                    worst[m], TOL[m]
                ));
            }
        }
    }
    println!("{}", report.join("\n"));
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
