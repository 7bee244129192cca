//! The hostile-input corpus (`tests/bad-inputs/`): every file, through every command, gives
//! a one-line error per problem that names the file and its location, exit code 2, no panic,
//! the same first error as `{"errors": [{file, line, column, key, message}]}` on stdout under
//! `--json`, and no NaN, and `generate` leaves no output file behind. Every run is held to a wall-clock
//! limit and an address-space limit, so a hang, a runaway allocation or an abort (SIGABRT on
//! allocation failure, a stack overflow) fails the test instead of stalling or crashing it.

mod limited;

use std::path::Path;
use std::process::Command;

use limited::{prints_nan, run_limited, TIME_LIMIT};

struct Case {
    name: String,
    /// The path passed to the commands (relative to the manifest directory, or absolute),
    /// which the error messages name.
    file: String,
    location: String,
    message: String,
}

fn corpus() -> Vec<Case> {
    let text = include_str!("bad-inputs/EXPECTED");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad-inputs");
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let mut parts = l.splitn(3, " | ");
            let (n, loc, msg) = (parts.next(), parts.next(), parts.next());
            let name = n.expect("name").to_string();
            let path = dir.join(format!("{name}.toml"));
            assert!(path.exists(), "missing corpus file {}", path.display());
            Case {
                file: format!("tests/bad-inputs/{name}.toml"),
                name,
                location: loc.expect("location").to_string(),
                message: msg.expect("message").to_string(),
            }
        })
        .collect()
}

/// Paths that are not regular files: each must be refused from its metadata, before it is
/// opened (a FIFO would block the reader forever, `/dev/zero` never ends).
fn special_files(tmp: &Path) -> Vec<Case> {
    let case = |name: &str, file: &Path, message: &str| Case {
        name: name.to_string(),
        file: file.display().to_string(),
        location: "-".to_string(),
        message: format!("cannot read device spec: {message}, not a regular file"),
    };
    let mut v = vec![case(
        "directory",
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad-inputs"),
        "a directory",
    )];
    if cfg!(unix) {
        v.push(case(
            "dev_zero",
            Path::new("/dev/zero"),
            "a character device",
        ));
        let fifo = tmp.join("fifo.toml");
        let _ = std::fs::remove_file(&fifo);
        let made = Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .expect("mkfifo runs");
        assert!(made.success(), "mkfifo {}", fifo.display());
        v.push(case("fifo", &fifo, "a FIFO"));
    }
    v
}

fn commands(file: &str, out: &Path) -> Vec<Vec<String>> {
    let o = out.display().to_string();
    [
        vec!["check", file],
        vec!["check", file, "--json"],
        vec!["eval", file, "--theta", "0.01"],
        vec!["explain", file],
        vec!["generate", file, "-o", &o],
        vec![
            "simulate",
            file,
            "--scenario",
            "setpoint",
            "--duration-ms",
            "0.2",
            "--json",
        ],
        vec!["analyze", file, "--bias-steps", "2", "--json"],
        vec!["robust", file, "--samples", "1", "--json"],
        vec![
            "tune",
            file,
            "--law",
            "flatness_feedback",
            "--bandwidths-hz",
            "5000",
            "--observer-multiples",
            "3",
            "--sample-rate-hz",
            "1e6",
            "--samples",
            "1",
            "--json",
        ],
    ]
    .into_iter()
    .map(|v| v.into_iter().map(String::from).collect())
    .collect()
}

fn check_case(c: &Case, tmp: &Path) -> Vec<String> {
    let mut bad = Vec::new();
    let out = tmp.join(format!("{}.rs", c.name));
    let _ = std::fs::remove_file(&out);
    for args in commands(&c.file, &out) {
        let r = run_limited(&args);
        let first = r.stderr.lines().next().unwrap_or("");
        let want = if c.location == "-" {
            format!("{}: error: {}", c.file, c.message)
        } else {
            format!("{}:{}: error: {}", c.file, c.location, c.message)
        };
        let what = format!("{} `mirror {}`", c.name, args.join(" "));
        if r.timed_out {
            bad.push(format!(
                "{what}: killed after the {TIME_LIMIT:?} limit (hang)"
            ));
        }
        if r.code != Some(2) {
            bad.push(format!(
                "{what}: exit {:?} (None: killed by a signal, e.g. an abort or the memory limit)\n{}",
                r.code, r.stderr
            ));
        }
        if !first.starts_with(&want) {
            bad.push(format!(
                "{what}: first line\n  {first}\nexpected to start with\n  {want}"
            ));
        }
        if r.stderr.contains("panicked") {
            bad.push(format!("{what}: panicked\n{}", r.stderr));
        }
        if r.stderr.lines().any(|l| !l.starts_with(&c.file)) {
            bad.push(format!(
                "{what}: a stderr line does not name the file:\n{}",
                r.stderr
            ));
        }
        if args.iter().any(|a| a == "--json") {
            // The same first error, as JSON on stdout.
            let doc: serde_json::Value = serde_json::from_str(&r.stdout).unwrap_or_default();
            let e = &doc["errors"][0];
            let at = match (e["line"].as_u64(), e["column"].as_u64()) {
                (Some(l), Some(col)) => format!("{l}:{col}"),
                _ => "-".to_string(),
            };
            let msg = e["message"].as_str().unwrap_or("");
            if e["file"] != c.file.as_str() || at != c.location || !msg.starts_with(&c.message) {
                bad.push(format!(
                    "{what}: JSON errors[0] is {e}\nstdout: {}",
                    r.stdout
                ));
            }
        }
        // The input may say `nan` (and its error quote it); the reports never do.
        if prints_nan(&r.stdout) {
            bad.push(format!("{what}: stdout shows a NaN:\n{}", r.stdout));
        }
    }
    if out.exists() {
        bad.push(format!("{}: generate left {}", c.name, out.display()));
    }
    bad
}

#[test]
fn every_bad_input_is_rejected_by_every_command_within_limits() {
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR")).join("bad-inputs");
    std::fs::create_dir_all(&tmp).expect("tmp dir");
    let mut cases = corpus();
    assert!(cases.len() >= 60, "the corpus has {} entries", cases.len());
    cases.extend(special_files(&tmp));
    // Two workers (the machine has two cores); cases alternate between them, so the slow
    // ones (the derivation-budget cases, adjacent by name) run in parallel.
    let failures: Vec<String> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..2)
            .map(|w| {
                let (cases, tmp) = (&cases, &tmp);
                s.spawn(move || {
                    cases
                        .iter()
                        .skip(w)
                        .step_by(2)
                        .flat_map(|c| check_case(c, tmp))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("worker"))
            .collect()
    });
    assert!(
        failures.is_empty(),
        "{} problems:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
