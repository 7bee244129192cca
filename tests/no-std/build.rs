//! Generates every built-in device twice, as `no_std` code: `devices_f64.rs` and
//! `devices_f32.rs` (the f32 one with series branches re-derived for f32), and with them
//! `hostile.toml`, a device whose description and γ comment try to become code, and
//! `rectangular_flatness.toml`, the paper's mirror under the `flatness_feedback` law, and
//! `rectangular_observer.toml`, the same law reading θ and V_ap only, with an
//! extended-state observer (a controller with internal states).
fn main() {
    // The built-ins from the one list, `mirror_codegen::builtin_devices()`.
    let devices: Vec<String> = mirror_codegen::builtin_devices()
        .iter()
        .map(|(n, _)| format!("../../geometries/{n}.toml"))
        .chain([
            "hostile.toml".into(),
            "rectangular_flatness.toml".into(),
            "rectangular_observer.toml".into(),
        ])
        .collect();
    for (f32, file) in [(false, "devices_f64.rs"), (true, "devices_f32.rs")] {
        devices
            .iter()
            .fold(mirror_codegen::Builder::new(), |b, d| b.device(d))
            .no_std(true)
            .f32(f32)
            .runtime_path("::mirror_runtime")
            .file_name(file)
            .compile()
            .unwrap_or_else(|e| panic!("{e}"));
    }
}
