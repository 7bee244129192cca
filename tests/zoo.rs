//! Devices nobody here wrote by hand into the code: the half-disk mirror, whose γ has a
//! square-root branch point at the touch angle 4.80e-2 rad, just past its range's end at
//! 0.0419 rad (87 %). Its series branch must know the true radius of convergence: γ…γ‴ match
//! a 300-digit reference (`tests/data/zoo/gen_half_disk_reference.py`) at all 413 angles of
//! the range, interpreted and compiled, f64 and f32, written with atan (`half_disk.toml`) or
//! with asin (`half_disk_asin.toml`).

use mirror_codegen::{derive, derive_for, load_spec, InterpretedDevice, ModuleOptions};
use mirror_symbolic::FloatTy;

mod f64dev {
    mirror_derive::device_file!("tests/data/zoo/half_disk.toml");
    mirror_derive::device_file!("tests/data/zoo/half_disk_asin.toml");
}

mod f32dev {
    mirror_derive::device_file!("tests/data/zoo/half_disk.toml", f32 = true);
}

/// Bounds on γ…γ‴ relative to the reference (f64).
const TOL: [f64; 4] = [1e-13, 1e-12, 1e-10, 1e-8];

/// The f32 bounds of the built-ins (`tests/no-std/tests/f32_accuracy.rs`), in units of 2⁻²⁴.
const F32_ULPS: [f64; 4] = [16.0, 128.0, 1024.0, 8192.0];

fn reference() -> Vec<(f64, [f64; 4])> {
    include_str!("data/zoo/half_disk_reference.csv")
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
            (v[0], [v[1], v[2], v[3], v[4]])
        })
        .collect()
}

/// The worst relative error of `f` over the reference, per order, with its angle.
fn worst(f: impl Fn(f64) -> [f64; 4]) -> [(f64, f64); 4] {
    let mut w = [(0.0, 0.0); 4];
    for (t, want) in reference() {
        let got = f(t);
        for m in 0..4 {
            let rel = ((got[m] - want[m]) / want[m]).abs();
            // A NaN error is the worst of all.
            if rel.is_nan() || rel > w[m].0 {
                w[m] = (rel, t);
            }
        }
    }
    w
}

fn assert_within(what: &str, w: [(f64, f64); 4], tol: [f64; 4]) {
    for m in 0..4 {
        assert!(
            w[m].0 <= tol[m],
            "{what}: γ^({m}) off by {:.2e} at θ = {:e} (bound {:.0e})",
            w[m].0,
            w[m].1,
            tol[m]
        );
    }
}

#[test]
fn half_disk_gamma_family_matches_the_reference_everywhere() {
    assert_eq!(reference().len(), 413);
    for file in [
        "tests/data/zoo/half_disk.toml",
        "tests/data/zoo/half_disk_asin.toml",
    ] {
        let design = derive(&load_spec(std::path::Path::new(file)).expect("spec")).expect("design");
        let b = design.branch_at_zero().expect("a branch at θ = 0");
        // The branch knows where the series stops converging: the touch angle.
        let touch = (12e-6f64 / 250e-6).asin();
        assert!(
            (b.convergence_radius / touch - 1.0).abs() < 1e-9,
            "{file}: convergence radius {:e}, touch angle {touch:e}",
            b.convergence_radius
        );
        assert!(b.radius < 0.5 * touch, "{file}: radius {:e}", b.radius);
        assert!(b.verified_points >= 16, "{file}: {}", b.verified_points);
        let dev = InterpretedDevice::new(&design);
        assert_within(file, worst(|t| dev.gamma_family(t)), TOL);
    }
    assert_within("compiled", worst(f64dev::half_disk::gamma_family), TOL);
    assert_within(
        "compiled (asin)",
        worst(f64dev::half_disk_asin::gamma_family),
        TOL,
    );
    // f32 against f64 at the same (f32) angles, as for the built-ins. This closed form
    // cancels more in f32 than the built-ins' (terms ~ 1/k² against γ ≈ 1), and γ‴'s f32
    // coefficients overflow past 28 terms (ρ = 0.048: c_k ~ 21^k), so the f32 branch cannot
    // reach as far out: each order is held to the built-ins' bound or to the error the f32
    // design itself predicts at its switch-over (its f64 agreement scaled by 2⁻²⁴/2⁻⁵³),
    // with the built-ins' margin of 4, whichever is larger.
    let spec = load_spec(std::path::Path::new("tests/data/zoo/half_disk.toml")).expect("spec");
    let opts = ModuleOptions {
        float: FloatTy::F32,
        ..ModuleOptions::default()
    };
    let d32 = derive_for(&spec, &opts).expect("f32 design");
    let b32 = d32.branch_at_zero().expect("f32 branch");
    let u32 = f64::from(f32::EPSILON) / 2.0;
    let u64 = f64::EPSILON / 2.0;
    let bound: Vec<f64> = (0..4)
        .map(|m| (F32_ULPS[m] * u32).max(4.0 * b32.agreement[m] * u32 / u64))
        .collect();
    let mut worst = [0.0f64; 4];
    for (t, _) in reference() {
        let t32 = t as f32;
        let g32 = f32dev::half_disk::gamma_family(t32);
        let g64 = f64dev::half_disk::gamma_family(f64::from(t32));
        for m in 0..4 {
            let rel = ((f64::from(g32[m]) - g64[m]) / g64[m]).abs();
            worst[m] = worst[m].max(rel);
        }
    }
    for m in 0..4 {
        assert!(
            worst[m] <= bound[m],
            "f32: γ^({m}) off by {:.0} u32 (bound {:.0} u32)",
            worst[m] / u32,
            bound[m] / u32
        );
    }
}
