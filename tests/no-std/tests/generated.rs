//! The generated sources themselves: f32 code is single precision throughout, both files
//! go through the runtime's libm and carry no `std` float methods.

const F64_SRC: &str = include_str!(concat!(env!("OUT_DIR"), "/devices_f64.rs"));
const F32_SRC: &str = include_str!(concat!(env!("OUT_DIR"), "/devices_f32.rs"));

#[test]
fn f32_code_has_only_f32_types_and_literals() {
    assert!(F32_SRC.contains("_f32"));
    assert!(
        !F32_SRC.contains("f64"),
        "an f64 type or literal in the f32 code"
    );
    assert!(!F32_SRC.contains("as f32"), "a cast in the f32 code");
    assert!(F32_SRC.contains("::mirror_runtime::libm::fabsf("));
    assert!(F32_SRC.contains("::mirror_runtime::libm::log1pf("));
}

#[test]
fn both_precisions_use_libm_through_the_runtime() {
    for src in [F64_SRC, F32_SRC] {
        for m in [
            ".sin()", ".cos()", ".tan()", ".ln_1p()", ".abs()", ".powi(", ".sqrt()",
        ] {
            assert!(!src.contains(m), "std float method {m} in no_std code");
        }
        // The four built-ins, `hostile.toml`, `rectangular_flatness.toml` and
        // `rectangular_observer.toml`.
        assert_eq!(src.matches("pub mod ").count(), 7);
    }
    assert!(F64_SRC.contains("::mirror_runtime::libm::log1p("));
}

#[test]
fn f32_series_branches_are_documented_as_designed_for_f32() {
    assert_eq!(
        F32_SRC
            .matches("designed for f32 (unit roundoff 5.96")
            .count(),
        7
    );
    assert_eq!(
        F64_SRC.matches("designed for unit roundoff 1.11").count(),
        7
    );
}

/// The flatness-based law, generated for `no_std` in both precisions: at rest (θ = 0, ω = 0,
/// V_ap = V_B, y_d ≡ 0) it commands nothing (u = 0) and every error is zero.
#[test]
fn flatness_law_rests_at_rest() {
    use mirror_no_std::{f32dev, f64dev};
    let r = f64dev::rectangular_flatness::controller(0.0, 0.0, 200.0, 0.0, 0.0, 0.0, 0.0);
    assert!(r[0].abs() < 1e-9, "{r:?}");
    assert!((r[4] - 200.0 * 200.0).abs() < 1e-6, "{r:?}");
    let r = f32dev::rectangular_flatness::controller(0.0, 0.0, 200.0, 0.0, 0.0, 0.0, 0.0);
    assert!(r[0].abs() < 1e-2, "{r:?}");
    assert!(r.iter().all(|v| v.is_finite()), "{r:?}");
}
