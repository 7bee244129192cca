//! Hostile output targets (issue 13, class 3), through the built binary: every file the tool
//! writes goes through `mirror_codegen::write_atomic`, which never replaces a device, FIFO or
//! link, never overwrites the run's input, refuses folders, and leaves no temporary file; a
//! failing stdout is an error (exit 2), a closed one a quiet exit.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const RECT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/geometries/rectangular.toml");

fn mirror_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mirror"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .output()
        .expect("the mirror binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh scratch folder holding a copy of the rectangular spec as `spec.toml`.
fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("bad-outputs-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    std::fs::copy(RECT, d.join("spec.toml")).expect("spec copy");
    d
}

/// Temporary files left in `dir` (the writer's are `.mirror-*.tmp`, older ones `*.tmp<pid>`).
fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .expect("readable")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp") || n.starts_with(".mirror-"))
        .collect()
}

/// Requires exit code 2 and a single `error:` whose line contains every needle.
fn assert_refused(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {e}");
    let line = e
        .lines()
        .find(|l| l.contains("error:"))
        .unwrap_or_else(|| panic!("no error line: {e}"));
    assert_eq!(line.matches("error:").count(), 1, "{line}");
    for n in needles {
        assert!(line.contains(n), "{n:?} not in {line:?}");
    }
}

#[test]
fn output_equal_to_the_input_is_refused() {
    let dir = scratch("self");
    let spec = std::fs::read(dir.join("spec.toml")).expect("spec");
    // The same path, another spelling, a hard link and a symbolic link to it.
    std::fs::hard_link(dir.join("spec.toml"), dir.join("hard.toml")).expect("hard link");
    let mut outs = vec!["spec.toml", "./spec.toml", "hard.toml"];
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink("spec.toml", dir.join("link.toml")).expect("link");
        outs.push("link.toml");
    }
    for out in &outs {
        let o = mirror_in(&dir, &["generate", "spec.toml", "-o", out]);
        assert_refused(&o, &[out, "is the input spec.toml"]);
    }
    // Every writer checks it: CSV, SVG, the paper's figures, and tune's design (before its
    // search).
    for out in &outs {
        for flag in ["--out", "--plot"] {
            let o = mirror_in(&dir, &["tune", "spec.toml", flag, out, "--samples", "1"]);
            assert_refused(&o, &[out, "is the input spec.toml"]);
        }
    }
    for args in [
        &[
            "simulate",
            "spec.toml",
            "--duration-ms",
            "0.05",
            "--csv",
            "spec.toml",
        ][..],
        &[
            "simulate",
            "spec.toml",
            "--duration-ms",
            "0.05",
            "--plot",
            "hard.toml",
        ],
        &[
            "analyze",
            "spec.toml",
            "--bias-steps",
            "2",
            "--csv",
            "spec.toml",
        ],
        &[
            "robust",
            "spec.toml",
            "--samples",
            "1",
            "--move-ms",
            "0.05",
            "--hold-ms",
            "0.01",
            "--csv",
            "spec.toml",
        ],
    ] {
        let o = mirror_in(&dir, args);
        assert_refused(&o, &["is the input spec.toml"]);
    }
    assert_eq!(std::fs::read(dir.join("spec.toml")).expect("spec"), spec);
    assert_eq!(leftovers(&dir), Vec::<String>::new());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn folders_are_refused_and_paper_out_must_be_one() {
    let dir = scratch("folders");
    std::fs::create_dir(dir.join("sub")).expect("folder");
    let o = mirror_in(&dir, &["generate", "-o", "sub"]);
    assert_refused(&o, &["sub: error: is a directory"]);
    let o = mirror_in(&dir, &["simulate", "--duration-ms", "0.05", "--csv", "sub"]);
    assert_refused(&o, &["sub: error: is a directory"]);
    // `paper --out FILE`: one error, saying that FILE is not a directory.
    let o = mirror_in(&dir, &["paper", "--out", "spec.toml"]);
    assert_refused(&o, &["spec.toml: error: is not a directory"]);
    assert_eq!(leftovers(&dir), Vec::<String>::new());
    assert_eq!(leftovers(&dir.join("sub")), Vec::<String>::new());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_write_replaces_only_complete_output_and_leaves_nothing_behind() {
    let dir = scratch("replace");
    std::fs::write(dir.join("out.rs"), "old").expect("old");
    let o = mirror_in(&dir, &["generate", "-o", "out.rs"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let code = std::fs::read_to_string(dir.join("out.rs")).expect("written");
    assert!(code.contains("pub mod rectangular") && code.ends_with("}\n"));
    // A write that fails (the folder is gone) leaves no temporary file either.
    let o = mirror_in(&dir, &["generate", "-o", "missing/out.rs"]);
    assert_refused(&o, &["missing/out.rs: error: cannot write"]);
    assert_eq!(leftovers(&dir), Vec::<String>::new());
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn symbolic_links_are_written_through_not_replaced() {
    use std::os::unix::fs::symlink;
    let dir = scratch("links");
    std::fs::write(dir.join("target.rs"), "old").expect("target");
    symlink("target.rs", dir.join("link.rs")).expect("link");
    symlink("created.rs", dir.join("dangling.rs")).expect("dangling link");
    for out in ["link.rs", "dangling.rs"] {
        let o = mirror_in(&dir, &["generate", "-o", out]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let meta = std::fs::symlink_metadata(dir.join(out)).expect("still there");
        assert!(meta.file_type().is_symlink(), "{out} was replaced");
    }
    for file in ["target.rs", "created.rs"] {
        let code = std::fs::read_to_string(dir.join(file)).expect("written");
        assert!(code.contains("pub mod rectangular"), "{file}");
    }
    assert_eq!(leftovers(&dir), Vec::<String>::new());
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn devices_stay_devices() {
    use std::os::unix::fs::FileTypeExt as _;
    let is_char = |p: &str| std::fs::metadata(p).is_ok_and(|m| m.file_type().is_char_device());
    if !is_char("/dev/null") {
        eprintln!("skipped: no /dev/null");
        return;
    }
    let dir = scratch("devices");
    for args in [
        &["generate", "-o", "/dev/null"][..],
        &[
            "simulate",
            "--duration-ms",
            "0.05",
            "--csv",
            "/dev/null",
            "--plot",
            "/dev/null",
        ],
        &["analyze", "--bias-steps", "2", "--csv", "/dev/null"],
    ] {
        let o = mirror_in(&dir, args);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        assert!(is_char("/dev/null"), "{args:?} replaced /dev/null");
    }
    if is_char("/dev/full") {
        // Written through: the device's error is the command's.
        let o = mirror_in(&dir, &["generate", "-o", "/dev/full"]);
        assert_refused(&o, &["/dev/full: error: cannot write", "No space left"]);
        assert!(is_char("/dev/full"));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Linux only: the test holds the FIFO open read-write (which Linux allows without blocking)
/// so that the reader ends whatever the command does, instead of waiting forever.
#[cfg(target_os = "linux")]
#[test]
fn a_fifo_is_written_through() {
    use std::os::unix::fs::FileTypeExt as _;
    let dir = scratch("fifo");
    let fifo = dir.join("fifo");
    match Command::new("mkfifo").arg(&fifo).status() {
        Ok(s) if s.success() => {}
        _ => {
            eprintln!("skipped: mkfifo is not available");
            return;
        }
    }
    let hold = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&fifo)
        .expect("FIFO opened read-write");
    // Opened here (a writer exists, so this does not block), read in a thread.
    let mut end = std::fs::File::open(&fifo).expect("FIFO opened for reading");
    let reader = std::thread::spawn(move || {
        let mut got = String::new();
        std::io::Read::read_to_string(&mut end, &mut got).expect("reads the FIFO");
        got
    });
    let o = mirror_in(&dir, &["generate", "-o", "fifo"]);
    drop(hold);
    let got = reader.join().expect("reader");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        got.contains("pub mod rectangular"),
        "the FIFO's reader got {got:?}"
    );
    let meta = std::fs::symlink_metadata(&fifo).expect("still there");
    assert!(meta.file_type().is_fifo(), "the FIFO was replaced");
    assert_eq!(leftovers(&dir), Vec::<String>::new());
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn the_own_stdout_is_written_through() {
    // `-o /dev/stdout` with stdout redirected to a file: the redirection gets the module.
    let dir = scratch("stdout");
    let file = std::fs::File::create(dir.join("captured.rs")).expect("capture file");
    let o = Command::new(env!("CARGO_BIN_EXE_mirror"))
        .args(["generate", "-o", "/dev/stdout"])
        .current_dir(&dir)
        .stdout(file)
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let code = std::fs::read_to_string(dir.join("captured.rs")).expect("captured");
    assert!(code.contains("pub mod rectangular"));
    assert_eq!(leftovers(&dir), Vec::<String>::new());
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn a_full_stdout_is_an_error() {
    let full = || std::fs::OpenOptions::new().write(true).open("/dev/full");
    if full().is_err() {
        eprintln!("skipped: no /dev/full");
        return;
    }
    let dir = scratch("full");
    for args in [
        &["generate"][..],
        &["check"],
        &["check", "--json"],
        &["eval", "--theta", "0.01"],
        &["--version"],
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_mirror"))
            .args(args)
            .current_dir(&dir)
            .stdout(full().expect("/dev/full"))
            .output()
            .expect("runs");
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(
            e.starts_with("error: cannot write to stdout: No space left on device"),
            "{args:?}: {e}"
        );
        assert!(!e.contains("panicked"), "{e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn a_closed_stdout_ends_quietly() {
    let dir = scratch("closed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_mirror"))
        .args(["generate"])
        .current_dir(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs");
    drop(child.stdout.take());
    let o = child.wait_with_output().expect("ends");
    assert_eq!(stderr(&o), "", "a closed pipe is no error to report");
    assert_eq!(o.status.code(), Some(141));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A closed stderr (`mirror check bad.toml 2>&1 | head -1`) while errors are reported ends the
/// run like a closed stdout (141), not with a panic (101).
#[cfg(unix)]
#[test]
fn a_closed_stderr_ends_quietly() {
    let dir = scratch("closed-stderr");
    let bad = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/bad-inputs/bias_zero.toml"
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_mirror"))
        .args(["check", bad])
        .current_dir(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs");
    drop(child.stderr.take());
    let o = child.wait_with_output().expect("ends");
    assert_eq!(o.status.code(), Some(141));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Two outputs of one run naming the same file (by any spelling) are refused before the run.
#[test]
fn two_outputs_of_one_run_must_differ() {
    let d = scratch("same-output");
    std::fs::create_dir_all(d.join("sub")).expect("sub");
    let o = mirror_in(
        &d,
        &["simulate", "--csv", "out.svg", "--plot", "sub/../out.svg"],
    );
    assert_refused(&o, &["--csv and --plot name the same file"]);
    let o = mirror_in(
        &d,
        &[
            "analyze",
            "--bias-steps",
            "2",
            "--plot",
            "a.svg",
            "--static-plot",
            "./a.svg",
        ],
    );
    assert_refused(&o, &["--plot and --static-plot name the same file"]);
    assert!(!d.join("out.svg").exists() && !d.join("a.svg").exists());
}

/// A write past the file-size limit (`ulimit -f`, SIGXFSZ) is a failed write like any other:
/// exit 2, one located error, and no temporary file left beside the target.
#[cfg(unix)]
#[test]
fn a_file_size_limit_leaves_no_temporary_file() {
    let dir = scratch("fsize");
    let script = format!(
        "ulimit -f 8 && exec '{}' generate spec.toml -o out.rs",
        env!("CARGO_BIN_EXE_mirror")
    );
    let o = Command::new("sh")
        .args(["-c", &script])
        .current_dir(&dir)
        .stdin(Stdio::null())
        .output()
        .expect("sh runs");
    assert_refused(&o, &["out.rs: error: cannot write", "File too large"]);
    assert_eq!(leftovers(&dir), Vec::<String>::new());
    assert!(!dir.join("out.rs").exists());
}

/// Long runs check their outputs before the work: a folder given as `bench --emit-naive`
/// or `robust --csv`, or a path in a missing folder, is refused before anything runs (no
/// report on stdout, no note or progress on stderr: the one line is the refusal).
#[test]
fn outputs_are_refused_before_the_work() {
    let dir = scratch("early");
    std::fs::create_dir_all(dir.join("sub")).expect("sub folder");
    for (args, needle) in [
        (
            &["bench", "--emit-naive", "sub"][..],
            "sub: error: is a directory",
        ),
        (&["robust", "--csv", "sub"], "sub: error: is a directory"),
        (&["simulate", "--csv", "sub"], "sub: error: is a directory"),
        (
            &["tune", "--out", "missing/out.toml"],
            "missing/out.toml: error: cannot write: the folder missing does not exist",
        ),
    ] {
        let o = mirror_in(&dir, args);
        assert_refused(&o, &[needle]);
        assert_eq!(stderr(&o).lines().count(), 1, "{args:?}: {}", stderr(&o));
        assert!(o.stdout.is_empty(), "{args:?} printed a report");
    }
}
