//! Compile-fail cases of the `device!` macro: each error points at the offending token.
//!
//! The cases live in this crate rather than in the workspace root so that trybuild's own
//! build (in `target/tests/trybuild`, a separate target directory it always uses) compiles
//! only this crate's dependencies, not the `mirror` binary crate and its build script.
#[test]
fn compile_fail() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/*.rs");
}
