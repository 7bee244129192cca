//! `examples/own-crate` is a crate outside mirror's workspace that uses it the way a
//! downstream crate does (path dependencies, a build.rs with the Builder, the proc-macro, the
//! runtime's closed loop, the analyses in its own `cargo test`). Building, running and
//! testing it is the test; it has its own target folder, so the first run compiles its
//! dependencies once.

use std::path::Path;
use std::process::Command;

/// Runs `cargo COMMAND` on the own crate; returns its stdout and stderr, after asserting
/// that it succeeded without a warning.
fn cargo_in_own_crate(command: &str) -> (String, String) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let target = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("target folder")
        .join("own-crate");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let o = Command::new(cargo)
        .args([command, "-j1", "--quiet", "--manifest-path"])
        .arg(root.join("examples/own-crate/Cargo.toml"))
        .env("CARGO_TARGET_DIR", &target)
        .output()
        .expect("cargo runs");
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "stdout:\n{out}\nstderr:\n{err}");
    assert!(!err.contains("warning"), "{err}");
    (out, err)
}

#[test]
fn own_crate_builds_and_runs_its_closed_loops() {
    let (out, _) = cargo_in_own_crate("run");
    assert!(out.contains("my_mirror: completed"), "{out}");
    assert!(out.contains("short_gap: completed"), "{out}");
}

#[test]
fn own_crate_runs_a_robustness_check_in_its_own_tests() {
    let (out, _) = cargo_in_own_crate("test");
    assert!(out.contains("1 passed"), "{out}");
}
