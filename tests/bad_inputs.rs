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
    /// The key the first error names (`-`: none), under `--json`.
    key: String,
    message: String,
}

fn corpus() -> Vec<Case> {
    let text = include_str!("bad-inputs/EXPECTED");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad-inputs");
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let mut parts = l.splitn(4, " | ");
            let (n, loc, key, msg) = (parts.next(), parts.next(), parts.next(), parts.next());
            let name = n.expect("name").to_string();
            let path = dir.join(format!("{name}.toml"));
            assert!(path.exists(), "missing corpus file {}", path.display());
            Case {
                file: format!("tests/bad-inputs/{name}.toml"),
                name,
                location: loc.expect("location").to_string(),
                key: key.expect("key").to_string(),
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
        key: "-".to_string(),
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
        vec!["linearize", file, "--points", "2", "--json"],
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
            let key = e["key"].as_str().unwrap_or("-");
            if e["file"] != c.file.as_str()
                || at != c.location
                || key != c.key
                || !msg.starts_with(&c.message)
            {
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

/// The hostile command lines (issue 26): flags that would skip the spec's limits, limits that
/// must hold before any work, parse errors under `--json`. Each: exit 2, one error line that
/// names the culprit (the flag), no panic, under `--json` an error document and no NaN or
/// null printed as a result.
#[test]
fn hostile_command_lines_are_refused_naming_the_flag() {
    let grid: Vec<String> = vec!["0.5".to_string(); 64];
    let grid = grid.join(",");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "check",
                "--observer",
                "extended_state",
                "--observer-bandwidth-hz",
                "1e300",
            ],
            "--observer-bandwidth-hz must be finite, > 0 and at most 1e10 Hz",
        ),
        (
            vec![
                "generate",
                "--observer",
                "extended_state",
                "--observer-bandwidth-hz",
                "1e300",
            ],
            "--observer-bandwidth-hz must be finite, > 0 and at most 1e10 Hz",
        ),
        (
            vec![
                "robust",
                "--samples",
                "1",
                "--noise-theta",
                "1e300",
                "--json",
            ],
            "--noise-theta: a noise σ on θ of 1e300 rad is not a sensor's",
        ),
        (
            vec!["robust", "--samples", "1", "--noise-vap", "1e9"],
            "--noise-vap: a noise σ on V_ap of 1e9 V is not a sensor's",
        ),
        (
            vec!["simulate", "--period-ms", "1e-300"],
            "--period-ms 1e-300 has an absurd magnitude",
        ),
        (
            vec!["tune", "--kappa2-factors", &grid, "--kappa3-factors", &grid],
            "the grids give up to 49170 candidates",
        ),
        (
            vec![
                "tune",
                "--law",
                "barrier_backstepping",
                "--kappa2-factors",
                "1e-25",
                "--kappa3-factors",
                "1",
                "--sigmas",
                "0.5",
                "--samples",
                "1",
                "--sample-rate-hz",
                "1e6",
            ],
            "the design refused every knob set of the grids (1 of them)",
        ),
        (
            vec!["robust", "--samples", "abc", "--json"],
            "invalid value 'abc' for '--samples",
        ),
        (
            vec!["eval", "--json"],
            "the following required arguments were not provided",
        ),
        (
            vec!["simulate", "--scenario", "nope", "--json"],
            "invalid value 'nope'",
        ),
        (vec!["bench", "--markdown", "--json"], "cannot be used with"),
    ];
    let mut bad = Vec::new();
    for (args, needle) in &cases {
        let args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        let r = run_limited(&args);
        let what = format!("`mirror {}`", args.join(" "));
        let errors: Vec<&str> = r.stderr.lines().filter(|l| l.contains("error")).collect();
        if r.timed_out || r.code != Some(2) {
            bad.push(format!("{what}: exit {:?}\n{}", r.code, r.stderr));
        }
        if errors.first().is_none_or(|l| !l.contains(needle)) {
            bad.push(format!(
                "{what}: first error lacks {needle:?}:\n{}",
                r.stderr
            ));
        }
        if r.stderr.contains("panicked") {
            bad.push(format!("{what}: panicked\n{}", r.stderr));
        }
        if args.iter().any(|a| a == "--json") {
            let doc: serde_json::Value = serde_json::from_str(&r.stdout).unwrap_or_default();
            let msg = doc["errors"][0]["message"].as_str().unwrap_or("");
            if !msg.contains(needle) {
                bad.push(format!(
                    "{what}: JSON errors[0] lacks {needle:?}: {}",
                    r.stdout
                ));
            }
        }
        if prints_nan(&r.stdout) || r.stdout.contains("null, null") {
            bad.push(format!("{what}: a non-finite result:\n{}", r.stdout));
        }
    }
    assert!(
        bad.is_empty(),
        "{} problems:\n{}",
        bad.len(),
        bad.join("\n")
    );
}

/// Keys the design's law does not read (issue 26, class 3) are accepted with a warning that
/// names the law that reads them, and so are a bias past the critical bias and a κ1 that
/// reaches the touch angle; the run itself succeeds.
#[test]
fn keys_no_law_reads_are_warned_naming_the_reader() {
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR")).join("unread-keys");
    std::fs::create_dir_all(&tmp).expect("tmp dir");
    let rect = include_str!("../geometries/rectangular.toml");
    let flat = include_str!("no-std/rectangular_flatness.toml");
    let cases = [
        (
            "bandwidth_under_backstepping",
            rect.replace("sigma = [0.5, 0.5]", "sigma = [0.5, 0.5]\nbandwidth_hz = 5000.0"),
            "`controller.bandwidth_hz` is read only by the `flatness_feedback` law; the law in use, `barrier_backstepping`, ignores it",
        ),
        (
            "c_under_flatness",
            flat.replace("bandwidth_hz = 5000.0", "bandwidth_hz = 5000.0\nc = [1e5, 2e5, 6e5]"),
            "`controller.c` is read only by the `barrier_backstepping` and `adaptive_barrier` laws; the law in use, `flatness_feedback`, ignores it",
        ),
        (
            "uncertainty_under_backstepping",
            format!("{rect}\n[uncertainty]\nk = 0.1\n"),
            "[uncertainty] is read only by the `adaptive_barrier` law",
        ),
        // The physics a designer should hear about (issue 25): past the critical bias, and a
        // tracking bound that reaches the electrode.
        (
            "past_the_critical_bias",
            rect.replace("v_bias = 200.0 ", "v_bias = 600.0 "),
            "V_B = 600 V is past the critical bias 4.3353e2 V",
        ),
        (
            "kappa1_reaches_the_touch_angle",
            rect.replace("theta_max_deg = 2.7", "theta_max_deg = 2.8")
                .replace("kappa = [0.0035,", "kappa = [0.0034,"),
            "θ_max + κ1 = 5.226922e-2 rad reaches the touch angle 5.219761e-2 rad",
        ),
    ];
    for (name, text, needle) in cases {
        assert_ne!(text, rect, "{name}: the edit did not apply");
        let path = tmp.join(format!("{name}.toml"));
        std::fs::write(&path, &text).expect("write the case");
        let r = run_limited(&["check".to_string(), path.display().to_string()]);
        assert_eq!(r.code, Some(0), "{name}: {}", r.stderr);
        let warning = r
            .stderr
            .lines()
            .find(|l| l.contains(": warning: "))
            .unwrap_or_else(|| panic!("{name}: no warning:\n{}", r.stderr));
        assert!(warning.contains(needle), "{name}: {warning}");
        assert!(
            warning.starts_with(&path.display().to_string()),
            "{name}: unlocated: {warning}"
        );
    }
}
