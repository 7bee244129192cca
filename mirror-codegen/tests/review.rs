//! The README's recipe for reviewing generated code from your own crate ("Review the
//! generated law in your own crate"), run on `examples/own-crate`'s device: the module as
//! the Builder generates it, and its explanation, each under an insta snapshot. A test's
//! working directory is its crate's root, as in the README (there the path is
//! `devices/my_mirror.toml`).

const DEVICE: &str = "../examples/own-crate/devices/my_mirror.toml";

#[test]
fn generated_module_is_reviewed() {
    let code = mirror_codegen::Builder::new()
        .device(DEVICE)
        .cargo_directives(false)
        .generate()
        .expect("generates");
    insta::assert_snapshot!(code);
}

#[test]
fn explanation_is_reviewed() {
    let spec = mirror_codegen::load_spec(std::path::Path::new(DEVICE)).expect("spec");
    let design = mirror_codegen::derive(&spec).expect("design");
    insta::assert_snapshot!(mirror_codegen::explain(&design).expect("explains"));
}
