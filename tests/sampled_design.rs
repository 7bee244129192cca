//! The sampled-data drive correction (`[controller] sample_rate_hz`, see
//! `mirror_codegen`'s `sampled` stage): a law derived in continuous time loses a/2 of its
//! drive gain to the zero-order hold on the amplifier circuit (a = T/τ, τ = R·(Cp + C0·γ)),
//! which biases every move. Declaring the rate folds the exact ZOH discretisation of the
//! circuit into u. Measured here on the built-in device under `flatness_feedback` at 1 kHz
//! with the full state measured, sampled at 1 MHz: the same law with the rate declared
//! tracks 32× closer than without it (worst |z1|/κ1 0.49 → 0.015).

use mirror::codegen::explain::explain;
use mirror::codegen::{derive, parse_spec, Design};
use mirror::paper::Scenario;
use mirror::robust::{self, Settings};

const RECT: &str = include_str!("../geometries/rectangular.toml");

/// The built-in device's spec under `flatness_feedback` at 1 kHz, with `extra` in
/// `[controller]`.
fn spec_text(extra: &str) -> String {
    RECT.replace(
        "sigma = [0.5, 0.5]",
        &format!("sigma = [0.5, 0.5]\nlaw = \"flatness_feedback\"\nbandwidth_hz = 1000.0\n{extra}"),
    )
}

/// The design of [`spec_text`]`(extra)`.
fn design(extra: &str) -> Design {
    derive(&parse_spec(&spec_text(extra)).expect("spec parses")).expect("design derives")
}

/// 0 → 2.5° → 0 with 5 ms moves and 2 ms holds (`mirror robust`'s default set-point),
/// sampled at `rate`, nominal plant: the worst |z1|/κ1.
fn worst_z1(d: &Design, rate: f64) -> f64 {
    let sc = Scenario::setpoints("setpoint", &[2.5f64.to_radians(), 0.0], 5e-3, 2e-3).unwrap();
    let mut s = Settings::new(sc, 1);
    s.tol = [0.0; mirror::robust::NPARAMS];
    s.sample_rate_hz = Some(rate);
    s.threads = 1;
    let r = robust::run(d, &s, &|_, _| {}).expect("runs");
    assert_eq!(r.fraction_tracking_ok(), 1.0);
    r.worst_max_z_over_kappa()[0]
}

#[test]
fn declaring_the_rate_removes_the_hold_bias() {
    let plain = worst_z1(&design(""), 1e6);
    let sampled = worst_z1(&design("sample_rate_hz = 1e6"), 1e6);
    eprintln!(
        "worst |z1|/κ1 at 1 MHz: continuous design {plain:.3e}, sampled design {sampled:.3e}"
    );
    assert!(
        sampled * 20.0 < plain,
        "the correction gains less than 20×: {plain:e} → {sampled:e}"
    );
}

#[test]
fn explain_shows_the_corrected_drive() {
    let src = RECT.replace(
        "sigma = [0.5, 0.5]",
        "sigma = [0.5, 0.5]\nlaw = \"flatness_feedback\"\nsample_rate_hz = 2e5",
    );
    let d = derive(&parse_spec(&src).expect("spec")).expect("design");
    let text = explain(&d).expect("explains");
    assert!(
        text.contains("u_s = u + (ρ − 1)·V̇_ap(x, u + V_B)/b"),
        "{text}"
    );
    assert!(text.contains("T_s"), "{text}");
}

/// `--sample-rate-hz` designs the controller for its rate, as declaring it in the spec does:
/// `simulate` and `robust` on the built-in with the flag give the numbers of a spec that
/// declares the rate.
#[test]
fn the_rate_flag_designs_for_its_rate() {
    let dir = std::env::temp_dir().join(format!("mirror-rate-flag-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let declared = dir.join("declared.toml");
    std::fs::write(&declared, spec_text("sample_rate_hz = 2e5")).unwrap();
    let run = |args: &[&str]| -> serde_json::Value {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_mirror"))
            .args(args)
            .output()
            .expect("mirror runs");
        serde_json::from_slice(&o.stdout)
            .unwrap_or_else(|e| panic!("{args:?}: {e}: {}", String::from_utf8_lossy(&o.stderr)))
    };
    let d = declared.to_str().unwrap();
    let flat = dir.join("flat.toml");
    std::fs::write(&flat, spec_text("")).unwrap();
    let f = flat.to_str().unwrap();
    let sim = ["--setpoints-deg", "2.5,0", "--json"];
    let by_spec = run(&[&["simulate", d][..], &sim].concat());
    let by_flag = run(&[&["simulate", f, "--sample-rate-hz", "2e5"][..], &sim].concat());
    let peaks = |v: &serde_json::Value| (v["max_abs_z"].clone(), v["u_range_v"].clone());
    assert_eq!(peaks(&by_spec), peaks(&by_flag), "{by_spec}\n{by_flag}");
    let rob = ["--samples", "2", "--require-ok", "0", "--json"];
    let by_spec = run(&[&["robust", d][..], &rob].concat());
    let by_flag = run(&[&["robust", f, "--sample-rate-hz", "2e5"][..], &rob].concat());
    assert_eq!(
        by_spec["worst_max_z_over_kappa"], by_flag["worst_max_z_over_kappa"],
        "{by_spec}\n{by_flag}"
    );
    assert_eq!(by_flag["settings"]["sample_rate_source"], "given");
    let _ = std::fs::remove_dir_all(&dir);
}
