//! Compile-fail cases of the `device!` macro: each error points at the offending token.
#[test]
fn compile_fail() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/*.rs");
}
