//! The built-in devices, generated at build time by `mirror_codegen::Builder` from
//! `geometries/*.toml` (see `build.rs`) and compiled into the crate.

include!(concat!(env!("OUT_DIR"), "/builtin_devices.rs"));

/// Names of the built-in devices, the paper's rectangular mirror first.
pub const NAMES: [&str; 3] = ["rectangular", "parallel_plate", "partial_electrode"];

/// The TOML source of a built-in device.
pub fn source(name: &str) -> Option<&'static str> {
    mirror_codegen::builtin_devices()
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, s)| *s)
}

/// γ, γ′, γ″, γ‴ of a built-in device, through its compiled code.
pub fn gamma_family(name: &str) -> Option<fn(f64) -> [f64; 4]> {
    match name {
        "rectangular" => Some(rectangular::gamma_family),
        "parallel_plate" => Some(parallel_plate::gamma_family),
        "partial_electrode" => Some(partial_electrode::gamma_family),
        _ => None,
    }
}
