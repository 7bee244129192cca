//! The build.rs Builder: writes only when the content changes, and renders errors as
//! `file:line:col`.

use std::path::PathBuf;

use mirror_codegen::Builder;

fn geometry(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../geometries")
        .join(name)
}

#[test]
fn writes_once_and_only_when_changed() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("builder_write_once");
    let _ = std::fs::remove_dir_all(&dir);
    let build = || {
        Builder::new()
            .device(geometry("rectangular.toml"))
            .out_dir(&dir)
            .cargo_directives(false)
            .compile()
            .expect("builds")
    };
    let path = build();
    let first = std::fs::metadata(&path)
        .expect("written")
        .modified()
        .expect("mtime");
    let text = std::fs::read_to_string(&path).expect("readable");
    assert!(text.contains("pub mod rectangular"));
    std::thread::sleep(std::time::Duration::from_millis(20));
    let again = build();
    assert_eq!(path, again);
    let second = std::fs::metadata(&again)
        .expect("still there")
        .modified()
        .expect("mtime");
    assert_eq!(
        first, second,
        "an unchanged build must not rewrite the file"
    );
    // No temporary files are left next to it.
    let entries: Vec<_> = std::fs::read_dir(&dir).expect("dir").collect();
    assert_eq!(entries.len(), 1);
}

/// Builds the rectangular spec with one substitution in its own scratch folder, which must
/// fail: (the folder, the spec's path, the error).
fn failing_build(
    name: &str,
    (from, to): (&str, &str),
    why: &str,
) -> (PathBuf, PathBuf, mirror_codegen::BuildError) {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).expect("dir");
    let bad = dir.join("bad.toml");
    let src = std::fs::read_to_string(geometry("rectangular.toml")).expect("geometry");
    assert!(src.contains(from), "{from}");
    std::fs::write(&bad, src.replace(from, to)).expect("write");
    let err = Builder::new()
        .device(&bad)
        .out_dir(&dir)
        .cargo_directives(false)
        .compile()
        .expect_err(why);
    (dir, bad, err)
}

#[test]
fn errors_name_file_line_and_column() {
    let (dir, bad, err) = failing_build(
        "builder_errors",
        ("theta_max_deg = 2.7", "theta_max_deg = 3.5"),
        "touch angle inside the range",
    );
    let msg = err.to_string();
    let want = format!("{}:", bad.display());
    assert!(msg.starts_with(&want), "{msg}");
    let line = msg.lines().next().unwrap_or("");
    let rest = &line[want.len()..];
    let mut parts = rest.splitn(3, ':');
    let (l, c) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    assert!(
        l.parse::<usize>().is_ok() && c.parse::<usize>().is_ok(),
        "{line}"
    );
    assert!(line.contains("operation.theta_max"), "{line}");
    assert!(
        !dir.join("mirror_devices.rs").exists(),
        "nothing is written on error"
    );
}

/// A failed design check is located too, and the error prints the same lines through
/// `Debug`, which is what a build script returning it with `?` shows.
#[test]
fn failed_checks_are_located_and_debug_prints_the_lines() {
    let (_, bad, err) = failing_build(
        "builder_check_errors",
        ("sigma = [0.5, 0.5]", "c = [1.0e5, 2.0e5, 6.0e5]"),
        "gain conditions fail",
    );
    let d = &err.diagnostics[0];
    assert_eq!(d.key.as_deref(), Some("controller.c"));
    assert!(d.location.is_some(), "{d:?}");
    assert!(d.message.starts_with("gain condition"), "{d:?}");
    let debug = format!("{err:?}");
    assert_eq!(debug, err.to_string());
    assert!(
        debug.starts_with(&format!("{}:", bad.display()))
            && debug.contains(": error: gain condition"),
        "{debug}"
    );
    assert!(!debug.contains("BuildError"), "{debug}");
}
