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
        // The three built-ins and `hostile.toml`.
        assert_eq!(src.matches("pub mod ").count(), 4);
    }
    assert!(F64_SRC.contains("::mirror_runtime::libm::log1p("));
}

#[test]
fn f32_series_branches_are_documented_as_designed_for_f32() {
    assert_eq!(
        F32_SRC
            .matches("designed for f32 (unit roundoff 5.96")
            .count(),
        4
    );
    assert_eq!(
        F64_SRC.matches("designed for unit roundoff 1.11").count(),
        4
    );
}
