//! The macro takes the Builder's options: `device_file!` with `no_std` and `f32` gives the
//! same f32 design (series branch re-derived for f32) as `Builder::f32(true).no_std(true)`.

mod f32dev {
    mirror_derive::device_file!("geometries/rectangular.toml", no_std = true, f32 = true);
}

mod f64dev {
    mirror_derive::device_file!("geometries/rectangular.toml");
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
