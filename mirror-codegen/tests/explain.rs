//! `explain`: the derivation in named steps, one snapshot per built-in device and law.

use mirror_codegen::{builtin_devices, derive, explain, laws, parse_spec};

/// Every built-in device under every law: (snapshot name, explanation).
fn explanations() -> Vec<(String, String)> {
    let mut out = Vec::new();
    for (name, src) in builtin_devices() {
        for law in laws() {
            let mut spec = parse_spec(src).expect("spec");
            spec.controller.law = law.name();
            let d = derive(&spec).expect("design");
            out.push((
                format!("explain_{name}_{}", law.name()),
                explain(&d).expect("explains"),
            ));
        }
    }
    out
}

#[test]
fn explanations_of_every_builtin_and_law() {
    for (name, text) in explanations() {
        insta::assert_snapshot!(name, text);
    }
}

/// The sections 1–5 (formulas) of an explanation, without the numeric sign ranges.
fn formulas(text: &str) -> Vec<&str> {
    text.lines()
        .skip_while(|l| !l.starts_with("1. "))
        .take_while(|l| !l.starts_with("6. "))
        .filter(|l| !l.starts_with("  on the range:"))
        .collect()
}

#[test]
fn parameters_stay_symbolic_and_their_values_are_listed_once() {
    let src = builtin_devices()[0].1;
    let spec = parse_spec(src).expect("spec");
    let base = explain(&derive(&spec).expect("design")).expect("explains");
    let mut stiffer = spec.clone();
    stiffer.mechanics.k *= 1.5;
    stiffer.operation.v_bias = 210.0;
    let other = explain(&derive(&stiffer).expect("design")).expect("explains");
    assert_ne!(base, other);
    assert_eq!(formulas(&base), formulas(&other));
    assert!(base.contains("k = 3.9e−6 N·m/rad"), "{base}");
    assert!(other.contains("k = 5.85e−6 N·m/rad"), "{other}");
    assert_eq!(base.matches("V_B = 200 V").count(), 1, "{base}");
    // Named steps and the gains' conditions with their inputs.
    for needle in [
        "γ′(θ) = ",
        "T_e = (C0·γ′(θ)·V_ap² − C0·γ′(−θ)·V_B²)/2",
        "g2 = C0·γ′(θ)/(2·J)",
        "α1 = −c1·z1 + ẏ_d",
        "α̇1 = ∂α1/∂θ·ω + ∂α1/∂y_d·ẏ_d + ∂α1/∂ẏ_d·ÿ_d",
        "α̇2 = ∂α2/∂θ·ω + ∂α2/∂ω·ω̇",
        "(18) c1 ≥ κ2²/(κ1²σ1²) + 1/2: bound 326531 from κ1 = 0.0035, κ2 = 1, σ1 = 0.5; holds with equality: sets it",
    ] {
        assert!(base.contains(needle), "missing {needle:?} in\n{base}");
    }
}

#[test]
fn long_formulas_are_named_with_their_length() {
    // The synthetic γ of many strips makes γ‴ and u long.
    let src = builtin_devices()[0].1.replace(
        "gamma = \"d / (L * sin(theta)) * ln((d - 0.5 * l * tan(theta)) / (d - L * sin(theta)))\"",
        "gamma = \"d / (L * sin(theta)) * ln((d - 0.5 * l * tan(theta)) / (d - L * sin(theta))) * (1 + 0.01 * cos(theta) * cos(2 * theta))\"",
    );
    let d = derive(&parse_spec(&src).expect("spec")).expect("design");
    let text = explain(&d).expect("explains");
    assert!(
        text.lines().any(
            |l| l.starts_with("  γ‴(θ): ") && l.ends_with("characters, not printed (cap 1500)")
        ),
        "{text}"
    );
}
