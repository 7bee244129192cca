//! Compiles the built-in devices into the `mirror` binary through the Builder (dogfooding).
fn main() {
    let mut b = mirror_codegen::Builder::new().file_name("builtin_devices.rs");
    for name in ["rectangular", "parallel_plate", "partial_electrode"] {
        b = b.device(format!("geometries/{name}.toml"));
    }
    if let Err(e) = b.compile() {
        panic!("built-in devices failed to generate:\n{e}");
    }
}
