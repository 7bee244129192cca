//! The hostile-input corpus (`tests/bad-inputs/`): every file, through every command, gives
//! a one-line error per problem that names the file and its location, exit code 2, no panic,
//! the same first error as `{"errors": [{file, line, column, key, message}]}` on stdout under
//! `--json`, and `generate` leaves no output file behind.

use std::path::Path;
use std::process::Command;

struct Case {
    name: String,
    location: String,
    message: String,
}

fn cases() -> Vec<Case> {
    let text = include_str!("bad-inputs/EXPECTED");
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let mut parts = l.splitn(3, " | ");
            let (n, loc, msg) = (parts.next(), parts.next(), parts.next());
            Case {
                name: n.expect("name").to_string(),
                location: loc.expect("location").to_string(),
                message: msg.expect("message").to_string(),
            }
        })
        .collect()
}

fn commands(file: &str, out: &Path) -> Vec<Vec<String>> {
    let o = out.display().to_string();
    [
        vec!["check", file],
        vec!["check", file, "--json"],
        vec!["eval", file, "--theta", "0.01"],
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
    ]
    .into_iter()
    .map(|v| v.into_iter().map(String::from).collect())
    .collect()
}

#[test]
fn every_bad_input_is_rejected_by_every_command() {
    let cases = cases();
    assert!(cases.len() >= 40, "the corpus has {} entries", cases.len());
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad-inputs");
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR")).join("bad-inputs");
    std::fs::create_dir_all(&tmp).expect("tmp dir");
    // Two workers: the corpus × commands is a few hundred process runs.
    let chunks: Vec<&[Case]> = cases.chunks(cases.len().div_ceil(2)).collect();
    let failures: Vec<String> = std::thread::scope(|s| {
        let handles: Vec<_> = chunks
            .iter()
            .map(|chunk| {
                let (dir, tmp) = (&dir, &tmp);
                s.spawn(move || {
                    let mut bad = Vec::new();
                    for c in chunk.iter() {
                        let file = dir.join(format!("{}.toml", c.name));
                        assert!(file.exists(), "missing corpus file {}", file.display());
                        let shown = format!("tests/bad-inputs/{}.toml", c.name);
                        let out = tmp.join(format!("{}.rs", c.name));
                        let _ = std::fs::remove_file(&out);
                        for args in commands(&shown, &out) {
                            let r = Command::new(env!("CARGO_BIN_EXE_mirror"))
                                .args(&args)
                                .current_dir(env!("CARGO_MANIFEST_DIR"))
                                .output()
                                .expect("runs");
                            let stderr = String::from_utf8_lossy(&r.stderr);
                            let first = stderr.lines().next().unwrap_or("");
                            let want = if c.location == "-" {
                                format!("{shown}: error: {}", c.message)
                            } else {
                                format!("{shown}:{}: error: {}", c.location, c.message)
                            };
                            let what = format!("{} `mirror {}`", c.name, args.join(" "));
                            if r.status.code() != Some(2) {
                                bad.push(format!("{what}: exit {:?}\n{stderr}", r.status.code()));
                            }
                            if !first.starts_with(&want) {
                                bad.push(format!("{what}: first line\n  {first}\nexpected to start with\n  {want}"));
                            }
                            if args.iter().any(|a| a == "--json") {
                                // The same first error, as JSON on stdout.
                                let out = String::from_utf8_lossy(&r.stdout);
                                let doc: serde_json::Value =
                                    serde_json::from_str(&out).unwrap_or_default();
                                let e = &doc["errors"][0];
                                let at = match (e["line"].as_u64(), e["column"].as_u64()) {
                                    (Some(l), Some(col)) => format!("{l}:{col}"),
                                    _ => "-".to_string(),
                                };
                                let msg = e["message"].as_str().unwrap_or("");
                                if e["file"] != shown.as_str()
                                    || at != c.location
                                    || !msg.starts_with(&c.message)
                                {
                                    bad.push(format!("{what}: JSON errors[0] is {e}\nstdout: {out}"));
                                }
                            }
                            if stderr.contains("panicked") {
                                bad.push(format!("{what}: panicked\n{stderr}"));
                            }
                            if stderr.lines().any(|l| !l.starts_with(&shown)) {
                                bad.push(format!("{what}: a stderr line does not name the file:\n{stderr}"));
                            }
                        }
                        if out.exists() {
                            bad.push(format!("{}: generate left {}", c.name, out.display()));
                        }
                    }
                    bad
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
