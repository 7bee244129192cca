//! Compiles the built-in devices into the `mirror` binary through the Builder (dogfooding),
//! and writes the registry of them (`builtin_registry.rs`): one entry per device of
//! `mirror_codegen::builtin_devices()`, the single list of built-ins.
use std::fmt::Write as _;

fn main() {
    let names: Vec<&str> = mirror_codegen::builtin_devices()
        .iter()
        .map(|(n, _)| *n)
        .collect();
    let mut b = mirror_codegen::Builder::new().file_name("builtin_devices.rs");
    for name in &names {
        b = b.device(format!("geometries/{name}.toml"));
    }
    if let Err(e) = b.compile() {
        panic!("built-in devices failed to generate:\n{e}");
    }
    // The rectangular device once more with its parameters and gains written as literals,
    // so that `mirror bench` measures what naming the consts costs (nothing, if folded).
    let literal = mirror_codegen::Builder::new()
        .file_name("bench_literal.rs")
        .literal_consts(true)
        .device("geometries/rectangular.toml");
    if let Err(e) = literal.compile() {
        panic!("the literal-consts bench module failed to generate:\n{e}");
    }
    let mut reg = String::from(
        "/// Every built-in device, the paper's rectangular mirror first.\n\
         pub const DEVICES: &[Builtin] = &[\n",
    );
    for n in &names {
        let _ = writeln!(
            reg,
            "    Builtin {{ name: {n:?}, device: &{n}::Device, gamma_family: {n}::gamma_family }},"
        );
    }
    reg.push_str("];\n");
    let out = std::path::Path::new(&std::env::var("OUT_DIR").expect("OUT_DIR"))
        .join("builtin_registry.rs");
    mirror_codegen::write_if_changed(&out, &reg).unwrap_or_else(|e| panic!("{e}"));
}
