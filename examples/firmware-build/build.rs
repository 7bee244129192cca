//! Generates the controller module from the paper's device spec at build time.
fn main() {
    mirror_codegen::Builder::new()
        .device("../../geometries/rectangular.toml")
        .no_std(true)
        .compile()
        .unwrap_or_else(|e| panic!("{e}"));
}
