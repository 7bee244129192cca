//! `examples/own-crate` is a crate outside mirror's workspace that uses it the way a
//! downstream crate does (path dependencies, a build.rs with the Builder, the proc-macro, the
//! runtime's closed loop). Building and running it is the test; it has its own target folder,
//! so the first run compiles its dependencies once.

use std::path::Path;
use std::process::Command;

#[test]
fn own_crate_builds_and_runs_its_closed_loops() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let target = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("target folder")
        .join("own-crate");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let o = Command::new(cargo)
        .args(["run", "-j1", "--quiet", "--manifest-path"])
        .arg(root.join("examples/own-crate/Cargo.toml"))
        .env("CARGO_TARGET_DIR", &target)
        .output()
        .expect("cargo runs");
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "stdout:\n{out}\nstderr:\n{err}");
    assert!(out.contains("my_mirror: completed"), "{out}");
    assert!(out.contains("short_gap: completed"), "{out}");
    assert!(!err.contains("warning"), "{err}");
}
