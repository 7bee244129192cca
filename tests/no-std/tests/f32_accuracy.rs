//! f32 against f64: the generated γ family and control law of every built-in device, over
//! the admissible domain.
//!
//! Both precisions are evaluated at the same inputs (f32 values, widened exactly), so the
//! difference is the rounding inside the f32 code plus its f32-rounded constants; the f64
//! result is the reference (its own error is ~2⁻²⁴ times smaller).
//!
//! # Why these bounds
//!
//! γ…γ‴: inside the series radius each is a Taylor polynomial (Estrin's scheme) with |θ/ρ| ≪ 1,
//! so its relative error is a few u₃₂ (u₃₂ = 2⁻²⁴ ≈ 6e-8). Outside, the closed form of the
//! m-th derivative is a difference of terms ~ γ/θᵐ (the removable 0/0 at θ = 0), so in f32
//! its relative error is about u₃₂·Kₘ/θᵐ, largest just outside the radius r. `derive_for`
//! designs the f32 branch to make that switch-over error small (it measures the f64
//! disagreement at ±r and scales it by u₃₂/u₆₄, predicting 1.1e-5 for γ″ and 1.5e-4 for γ‴
//! of the rectangular device; measured 1.4e-5 and 1.1e-4). The bounds `GAMMA_ULPS` are
//! these switch-over errors with a margin of 3–4. (With the series truncated at u₃₂ alone,
//! r ≈ 3e-3 rad and γ‴ was off by 3 % for rectangular, 75 % for partial_electrode.)
//!
//! u: the law (21) is a sum of products of the gains c_i ~ 1e5 1/s with z1 = θ − y_d,
//! z2 = ω − α1, z3 = V_ap² − α2 and the derivatives of γ, with α1, α2 themselves sums of
//! large terms; u (a few volts or less near equilibrium) is what is left after these
//! cancel. Backward error analysis gives |u₃₂ − u| ≲ C·u₃₂·(|u| + S), where
//! S = Σᵢ |xᵢ ∂u/∂xᵢ| over the seven inputs is the absolute condition number of the law
//! with respect to relative perturbations of its inputs (computed here by f64 central
//! differences): every rounding inside the law perturbs one of its intermediate values by a
//! relative u₃₂, and those intermediates are, up to the constant C, the terms that S weighs.
//! Relative to |u| the error is therefore unbounded where u crosses zero (S/|u| → ∞), and
//! relative to V_B it depends on how far the state is from equilibrium; relative to
//! u₃₂·(|u| + S) it is bounded, and the test bounds it by `LAW_C` (measured: ≤ 5.2, largest
//! at the series switch-over where γ‴ carries its cancellation error). It also reports the
//! error relative to V_B, which is what matters for a DAC (the amplifier input is
//! u + V_B).

use mirror_no_std::{Builtin, BUILTINS};

/// The f32 unit roundoff 2⁻²⁴.
const U32: f64 = f32::EPSILON as f64 / 2.0;

/// Bounds on the relative error of γ, γ′, γ″, γ‴ in units of `U32` (see the module doc).
const GAMMA_ULPS: [f64; 4] = [16.0, 128.0, 1024.0, 8192.0];

/// Bound on |u₃₂ − u| / (U32 · (|u| + S)).
const LAW_C: f64 = 16.0;

fn f32s(lo: f64, hi: f64, n: usize) -> Vec<f32> {
    (0..n)
        .map(|k| (lo + (hi - lo) * k as f64 / (n - 1) as f64) as f32)
        .collect()
}

/// θ samples: a uniform grid over [θ_min, θ_max], θ = 0 and both sides of each series
/// radius (f32 and f64 designs differ).
fn thetas(dev: Builtin) -> Vec<f32> {
    let p = dev.params_f64();
    let mut t = f32s(p.theta_min, p.theta_max, 41);
    t.push(0.0);
    for r in [dev.params_f32().series_radius as f64, p.series_radius] {
        for f in [0.5, 0.999, 0.99999, 1.00001, 1.001, 2.0] {
            for s in [1.0, -1.0] {
                let th = s * f * r;
                if th >= p.theta_min && th <= p.theta_max {
                    t.push(th as f32);
                }
            }
        }
    }
    t
}

#[test]
fn series_branches_are_redesigned_for_f32() {
    for dev in BUILTINS {
        let (r64, r32) = (
            dev.params_f64().series_radius,
            dev.params_f32().series_radius,
        );
        eprintln!("{}: series radius f64 {r64:e}, f32 {r32:e}", dev.name());
        assert!(r64 > 0.0 && r32 > 0.0, "{}", dev.name());
        // Not the f64 radius cast to f32.
        assert_ne!(r32, r64 as f32, "{}", dev.name());
    }
}

#[test]
fn gamma_family_f32_matches_f64() {
    let mut failures = Vec::new();
    for dev in BUILTINS {
        let mut worst = [(0.0f64, 0.0f32); 4];
        for th in thetas(dev) {
            let g64 = dev.gamma_f64(f64::from(th));
            let g32 = dev.gamma_f32(th);
            for m in 0..4 {
                assert!(
                    g32[m].is_finite(),
                    "{} γ^({m})({th}) = {}",
                    dev.name(),
                    g32[m]
                );
                let rel = (f64::from(g32[m]) - g64[m]).abs() / g64[m].abs();
                // At θ = 0 both are the series' constant terms (the 0/0 point itself).
                if th == 0.0 && rel > 2.0 * U32 {
                    failures.push(format!("{}: γ^({m})(0) rel. error {rel:e}", dev.name()));
                }
                if rel > worst[m].0 {
                    worst[m] = (rel, th);
                }
            }
        }
        for (m, (rel, th)) in worst.iter().enumerate() {
            eprintln!(
                "{}: γ^({m}) f32 rel. error max {rel:.2e} = {:.1} u32 at θ = {th:e}",
                dev.name(),
                rel / U32
            );
            if *rel > GAMMA_ULPS[m] * U32 {
                failures.push(format!(
                    "{}: γ^({m}) rel. error {rel:e} at θ = {th:e}",
                    dev.name()
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Σᵢ |xᵢ ∂u/∂xᵢ| by f64 central differences (relative step 1e-6).
fn sensitivity(dev: Builtin, x: &[f64; 3], yd: &[f64; 4]) -> f64 {
    let inputs = [x[0], x[1], x[2], yd[0], yd[1], yd[2], yd[3]];
    let u_at = |v: &[f64; 7]| {
        dev.control_f64(&[v[0], v[1], v[2]], &[v[3], v[4], v[5], v[6]])
            .u
    };
    (0..7)
        .filter(|&i| inputs[i] != 0.0)
        .map(|i| {
            let h = 1e-6 * inputs[i];
            let (mut a, mut b) = (inputs, inputs);
            a[i] += h;
            b[i] -= h;
            ((u_at(&a) - u_at(&b)) / 2e-6).abs()
        })
        .sum()
}

#[test]
fn control_law_f32_error_is_bounded_by_its_condition() {
    let mut failures = Vec::new();
    for dev in BUILTINS {
        let p = dev.params_f64();
        // The static V_ap range: √α2 at rest on the θ grid (z3 = 0 with ω = 0, y_d = θ).
        let (mut v_lo, mut v_hi) = (f64::INFINITY, 0.0f64);
        for th in f32s(p.theta_min, p.theta_max, 41) {
            let yd = [f64::from(th), 0.0, 0.0, 0.0];
            let a2 = dev.control_f64(&[yd[0], 0.0, 0.0], &yd).alpha2;
            v_lo = v_lo.min(a2.sqrt());
            v_hi = v_hi.max(a2.sqrt());
        }
        eprintln!("{}: static V_ap range [{v_lo:.1}, {v_hi:.1}] V", dev.name());
        let (mut n, mut n_in) = (0usize, 0usize);
        let mut worst_c = (0.0f64, [0.0f32; 7]);
        let mut worst_vb = 0.0f64;
        let mut worst_rel_u = 0.0f64;
        let mut worst_in = 0.0f64;
        for th in thetas(dev) {
            let th64 = f64::from(th);
            for dz in [0.0, 1e-4, -1e-4, 0.3 * p.kappa[0], -0.3 * p.kappa[0]] {
                for (yd1, yd2) in [(0.0, 0.0), (1.0, 0.0), (-1.0, 1e3)] {
                    let yd = [(th64 - dz) as f32, yd1, yd2, 0.0];
                    let yd64 = yd.map(f64::from);
                    // ω around α1 (z2 within ±κ2/2) and V_ap over the static range and
                    // around √α2 (inside the barrier, z3 within ±κ3/2).
                    let alpha1 = -dev.control_f64(&[th64, 0.0, 0.0], &yd64).z[1];
                    for dw in [0.0, 0.5 * p.kappa[1], -0.5 * p.kappa[1]] {
                        let w = (alpha1 + dw) as f32;
                        let a2 = dev.control_f64(&[th64, f64::from(w), 0.0], &yd64).alpha2;
                        let mut vs = f32s(v_lo, v_hi, 6);
                        if a2 > p.kappa[2] {
                            for dv in [0.0, 0.5, -0.5] {
                                vs.push((a2 + dv * p.kappa[2]).sqrt() as f32);
                            }
                        }
                        for v in vs {
                            let x = [th, w, v];
                            let x64 = x.map(f64::from);
                            let o64 = dev.control_f64(&x64, &yd64);
                            let u32_ = dev.control_f32(&x, &yd).u;
                            assert!(u32_.is_finite(), "{}: u32 at {x:?} {yd:?}", dev.name());
                            let err = (f64::from(u32_) - o64.u).abs();
                            let s = sensitivity(dev, &x64, &yd64);
                            let c = err / (U32 * (o64.u.abs() + s));
                            n += 1;
                            if c > worst_c.0 {
                                worst_c = (c, [x[0], x[1], x[2], yd[0], yd[1], yd[2], yd[3]]);
                            }
                            worst_vb = worst_vb.max(err / p.v_b);
                            if o64.u.abs() > 1.0 {
                                worst_rel_u = worst_rel_u.max(err / o64.u.abs());
                            }
                            if mirror_runtime::inside_barrier(&o64.z, &p.kappa) {
                                n_in += 1;
                                worst_in = worst_in.max(err / p.v_b);
                            }
                        }
                    }
                }
            }
        }
        eprintln!(
            "{}: u f32 vs f64 over {n} points ({n_in} inside the barrier): \
             max |Δu|/(u32·(|u|+S)) = {:.2} at {:?}; max |Δu|/V_B = {worst_vb:.2e} \
             (inside the barrier {worst_in:.2e}); max |Δu|/|u| for |u| > 1 V = {worst_rel_u:.2e}",
            dev.name(),
            worst_c.0,
            worst_c.1
        );
        if worst_c.0 > LAW_C {
            failures.push(format!(
                "{}: |Δu| = {:.2} u32·(|u|+S) at {:?}",
                dev.name(),
                worst_c.0,
                worst_c.1
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
