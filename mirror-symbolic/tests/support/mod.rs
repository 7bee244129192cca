//! Shared helpers for integration tests: compile generated Rust with `rustc` and run it.
#![allow(dead_code)]

use std::path::PathBuf;

use mirror_symbolic::{parse_str, FnId, Graph, Scope};
use std::process::Command;

/// Writes `source` to `$CARGO_TARGET_TMPDIR/<name>/main.rs`, compiles it with
/// `rustc --edition 2021 -O -D warnings`, runs the binary and returns its stdout.
///
/// `rustc` is `$RUSTC` when set. Panics with rustc's stderr (and the source path) when
/// compilation fails, and with the program's stderr when it exits unsuccessfully.
pub fn compile_and_run(name: &str, source: &str) -> String {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).expect("create test tmp dir");
    let src = dir.join("main.rs");
    std::fs::write(&src, source).expect("write main.rs");
    let bin = dir.join(if cfg!(windows) { "main.exe" } else { "main" });
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".to_string());
    let out = Command::new(&rustc)
        .args(["--edition", "2021", "-O", "-D", "warnings", "-o"])
        .arg(&bin)
        .arg(&src)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {rustc}: {e}"));
    assert!(
        out.status.success(),
        "rustc failed on {}:\n{}",
        src.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let run = Command::new(&bin)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", bin.display()));
    assert!(
        run.status.success(),
        "{} failed:\n{}",
        bin.display(),
        String::from_utf8_lossy(&run.stderr)
    );
    String::from_utf8(run.stdout).expect("program output is UTF-8")
}

/// Distance in units in the last place (0 for equal values, including two NaNs).
pub fn ulps(a: f64, b: f64) -> u64 {
    if a.is_nan() && b.is_nan() {
        return 0;
    }
    let key = |v: f64| {
        let i = v.to_bits() as i64;
        if i < 0 {
            i64::MIN - i
        } else {
            i
        }
    };
    key(a).abs_diff(key(b))
}

/// A graph with the rectangular mirror's parameters (d, L, l of Table 1) and θ in scope, and
/// `src` parsed and defined as the kernel `gamma(theta)`.
pub fn rect_kernel(src: &str) -> (Graph, FnId) {
    let mut g = Graph::new();
    let mut scope = Scope::new();
    for (n, v) in [("d", 12e-6), ("L", 230e-6), ("l", 40e-6)] {
        let c = g.constant(v);
        scope.insert(n.to_string(), c);
    }
    let th = g.var("theta");
    scope.insert("theta".into(), th);
    let body = parse_str(&mut g, src, &scope).expect("γ parses");
    let var = g.find_symbol("theta").expect("theta");
    let f = g.define_function("gamma", var, body);
    (g, f)
}
