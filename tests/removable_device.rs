//! A device whose γ has a second removable 0/0 away from θ = 0 (the rectangular γ plus
//! `1e-3·sin(θ + 0.01)/(θ + 0.01)`): the design gives each point its own branch, γ(0) is the
//! true value (not 0), and the law is finite wherever γ(θ) or γ(−θ) meets a 0/0.

use mirror_codegen::{builtin_devices, derive, derive_with, parse_spec, InterpretedDevice};
use mirror_runtime::{Controller, Plant};

const EXTRA: &str = " + 1e-3 * sin(theta + 0.01) / (theta + 0.01)";

fn spec_source() -> String {
    let rect = builtin_devices()
        .iter()
        .find(|(n, _)| *n == "rectangular")
        .expect("built-in")
        .1;
    let line = rect
        .lines()
        .find(|l| l.starts_with("gamma = "))
        .expect("gamma line");
    let patched = format!("{}{EXTRA}\"", line.trim_end().trim_end_matches('"'));
    rect.replace(line, &patched)
}

/// 300-digit values of [γ, γ′, γ″, γ‴] from
/// `mirror-symbolic/tests/data/gen_removable_reference.py` (its CSV rows for these θ).
const REFERENCE: [(f64, [f64; 4]); 4] = [
    (
        0.0,
        [
            0.9140434615942862,
            9.510866231917392,
            244.65908696652167,
            10551.082429536209,
        ],
    ),
    (
        -0.01,
        [
            0.8296417675695952,
            7.501996721870024,
            164.59787284835664,
            6011.683659821608,
        ],
    ),
    (
        0.01,
        [
            1.0234646044419469,
            12.619589186700734,
            393.87568569509045,
            20787.793314234663,
        ],
    ),
    (
        -0.0035,
        [
            0.8821824008699585,
            8.714864887578775,
            211.35238226176645,
            8570.57458807242,
        ],
    ),
];

#[test]
fn each_removable_point_has_a_branch_and_gamma_is_right_at_both() {
    let spec = parse_spec(&spec_source()).expect("spec");
    let design = derive(&spec).unwrap_or_else(|e| panic!("{e:?}"));
    let centres: Vec<f64> = design.kernel.branches.iter().map(|b| b.center).collect();
    assert_eq!(centres, vec![-0.01, 0.0]);
    assert!(design.failures().is_empty(), "{:?}", design.failures());
    let dev = InterpretedDevice::new(&design);
    let tol = [1e-13, 1e-12, 1e-10, 1e-8];
    for (t, want) in REFERENCE {
        let got = dev.gamma_family(t);
        for k in 0..4 {
            let rel = ((got[k] - want[k]) / want[k]).abs();
            assert!(
                rel <= tol[k],
                "γ^({k})({t}) = {:e}, reference {:e}",
                got[k],
                want[k]
            );
        }
    }
    // γ′ at rest is the real one, so the law does not divide by 0 there.
    assert!(design.checks.gamma_at_zero[1] > 9.0);
}

#[test]
fn the_law_and_plant_are_finite_where_gamma_or_its_mirror_has_a_removable_point() {
    let design = derive(&parse_spec(&spec_source()).expect("spec")).expect("design");
    let dev = InterpretedDevice::new(&design);
    let (lo, hi) = (design.params.theta_min, design.params.theta_max);
    let mut thetas: Vec<f64> = (0..=2000)
        .map(|i| lo + (hi - lo) * i as f64 / 2000.0)
        .collect();
    for c in [0.0, 0.01] {
        for h in [0.0, 1e-12, -1e-12, 1e-9, -1e-9, 1e-6, -1e-6] {
            thetas.push(c + h);
        }
    }
    for t in thetas {
        for vap in [150.0, 200.0, 300.0] {
            let x = [t, 0.3, vap];
            let u = dev.control(&x, &[0.01, 0.0, 0.0, 0.0]);
            assert!(
                u.u.is_finite() && u.z.iter().all(|z| z.is_finite()),
                "θ = {t:e}: {u:?}"
            );
            let f = dev.rhs(&x, 200.0);
            assert!(f.iter().all(|v| v.is_finite()), "θ = {t:e}: {f:?}");
        }
    }
}

#[test]
fn the_f32_design_also_branches_at_both_points() {
    let design = derive_with(&parse_spec(&spec_source()).expect("spec"), 2f64.powi(-24))
        .unwrap_or_else(|e| panic!("{e:?}"));
    let centres: Vec<f64> = design.kernel.branches.iter().map(|b| b.center).collect();
    assert_eq!(centres, vec![-0.01, 0.0]);
}
