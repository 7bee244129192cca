//! The macro takes the Builder's options: `device_file!` with `no_std` and `f32` gives the
//! same f32 design (series branch re-derived for f32) as `Builder::f32(true).no_std(true)`.

mod f32dev {
    mirror_derive::device_file!("geometries/rectangular.toml", no_std = true, f32 = true);
}

mod f64dev {
    mirror_derive::device_file!("geometries/rectangular.toml");
}

/// `tests/no-std/hostile.toml` (a description and a γ comment that try to become code)
/// through the file macro, and a description with code fences, raw CR, NUL, U+2028 and a
/// comment end through the inline one: both compile (a raw CR in a doc comment would not).
mod hostile {
    mirror_derive::device_file!("tests/no-std/hostile.toml", no_std = true);

    mirror_derive::device! {
        name = inline_hostile,
        description = "x\n\n```rust\ncompile_error!(\"ran\");\n```\n\n    indented();\r\0\u{2028}\u{202E} */ #![deny(warnings)]",
        geometry { W = 500e-6, L = 230e-6, d = 10e-6, eps = 8.85e-12 },
        gamma = d / (L * sin(theta)) * ln(d / (d - L * sin(theta))),
        c0 = eps * W * L / d,
        mechanics { k = 3.9e-6, omega_n = 26500.0, zeta = 0.2 },
        electrical { r = 100.0, cp = 3.0e-7 },
        operation { v_bias = 150.0, theta_min_deg = -0.2, theta_max_deg = 2.2 },
        controller { kappa = [0.0035, 1.0, 25.0], k = [1.0, 1.0, 1.0], sigma = [0.5, 0.5] },
    }
}

#[test]
fn hostile_text_through_the_macros_is_only_docs() {
    // The modules compiled; they are the same devices as their plain counterparts.
    assert_eq!(
        hostile::hostile_text::GAINS,
        mirror::builtin::rectangular::GAINS
    );
    let g = hostile::inline_hostile::gamma_family(0.01);
    assert!(g.iter().all(|x| x.is_finite()));
}

#[test]
fn f32_no_std_module_from_the_macro() {
    use mirror_codegen::{builtin_devices, derive_for, parse_spec, ModuleOptions};
    let spec = parse_spec(builtin_devices()[0].1).expect("spec");
    let opts = ModuleOptions {
        float: mirror_symbolic::FloatTy::F32,
        no_std: true,
        ..ModuleOptions::default()
    };
    let d = derive_for(&spec, &opts).expect("design");
    let r = d.branch_at_zero().expect("branch").radius as f32;
    assert_eq!(f32dev::rectangular::SERIES_RADIUS, r);
    assert_ne!(
        f64dev::rectangular::SERIES_RADIUS as f32,
        r,
        "f32 radius must be re-derived"
    );
    let g32: [f32; 4] = f32dev::rectangular::gamma_family(0.0);
    let g64 = f64dev::rectangular::gamma_family(0.0);
    for k in 0..4 {
        assert!(
            ((g32[k] as f64 - g64[k]) / g64[k]).abs() < 1e-6,
            "γ^({k})(0)"
        );
    }
    // The f64 macro module is the same code as the built-in one.
    assert_eq!(
        f64dev::rectangular::GAINS,
        mirror::builtin::rectangular::GAINS
    );
}
