//! `mirror tune`: the written design passes `check` and reproduces its frontier row under
//! `mirror robust`; the requirements at small sample counts; bad input; the second
//! built-in device.

use std::path::PathBuf;
use std::process::{Command, Output};

use serde_json::Value;

fn mirror(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mirror"))
        .args(args)
        .output()
        .expect("the mirror binary runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Runs, requires exit code `code`, parses stdout as JSON.
fn json(args: &[&str], code: i32) -> Value {
    let o = mirror(args);
    assert_eq!(
        o.status.code(),
        Some(code),
        "mirror {args:?}\nstdout: {}\nstderr: {}",
        text(&o.stdout),
        text(&o.stderr)
    );
    serde_json::from_str(&text(&o.stdout)).unwrap_or_else(|e| panic!("{e}: {}", text(&o.stdout)))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mirror-tune-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The short set-point of these tests and the Monte Carlo settings, shared by tune and robust.
const SHORT: [&str; 6] = [
    "--setpoints-deg",
    "0.5,0",
    "--move-ms",
    "1",
    "--hold-ms",
    "0.5",
];
const MC: [&str; 12] = [
    "--samples",
    "3",
    "--seed",
    "7",
    "--k-tol",
    "0.1",
    "--c0-tol",
    "0.1",
    "--noise-theta",
    "1e-7",
    "--noise-vap",
    "0.01",
];

#[test]
fn written_design_passes_check_and_reproduces_its_row() {
    let dir = scratch("row");
    let out = dir.join("tuned.toml");
    let plot = dir.join("frontier.svg");
    let (o, p) = (out.to_str().unwrap(), plot.to_str().unwrap());
    let mut args = vec![
        "tune",
        "--law",
        "flatness_feedback",
        "--bandwidths-hz",
        "3000,5000",
        "--observer-multiples",
        "3",
        "--sample-rate-hz",
        "1e6,2e5",
        "--out",
        o,
        "--plot",
        p,
        "--json",
    ];
    args.extend(SHORT);
    args.extend(MC);
    let v = json(&args, 0);
    let rows = v["frontier"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(f(&rows[0]["sample_rate_hz"]), 1e6, "highest rate first");
    let chosen = &v["chosen"];
    let e = &chosen["evaluation"];
    assert_eq!(e["meets_requirement"], Value::Bool(true));
    // The chosen design is the best at the lowest rate that meets the requirement.
    let lowest = rows
        .iter()
        .rev()
        .find(|r| r["meets_requirement"] == Value::Bool(true))
        .unwrap();
    assert_eq!(lowest["best"], *e);
    assert_eq!(chosen["sample_rate_hz"], lowest["sample_rate_hz"]);
    let written = std::fs::read_to_string(&out).unwrap();
    assert_eq!(chosen["toml"].as_str().unwrap(), written);
    assert!(written.contains("law = \"flatness_feedback\""), "{written}");
    assert!(
        written.contains("states = [\"theta\", \"vap\"]"),
        "{written}"
    );
    // The noise the design was verified with is declared, so robust adds it by default.
    assert!(
        written.contains("noise_theta = 1e-7\nnoise_vap = 0.01\n"),
        "{written}"
    );
    // Every other table is the input's.
    let builtin = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/geometries/rectangular.toml"
    ))
    .unwrap();
    let mechanics = builtin.split("[mechanics]").nth(1).unwrap();
    let mechanics = mechanics.split("[controller]").next().unwrap();
    assert!(written.contains(mechanics), "{written}");
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("flatness_feedback + extended_state"));

    // `check` accepts it (warnings about the rate are allowed, failures are not).
    let c = mirror(&["check", o]);
    assert_eq!(c.status.code(), Some(0), "{}", text(&c.stderr));
    // `mirror robust` on it, with the same samples, seed and tolerances (the noise from its
    // `[measurement]`), gives the same numbers.
    let mut rargs = vec!["robust", o, "--require-ok", "0", "--json"];
    rargs.extend(SHORT);
    rargs.extend(&MC[..8]);
    let r = json(&rargs, 0);
    assert_eq!(r["settings"]["sample_rate_hz"], chosen["sample_rate_hz"]);
    assert_eq!(
        r["settings"]["sample_rate_source"],
        "the spec's [controller] sample_rate_hz"
    );
    assert_eq!(r["fraction_ok"], e["fraction_ok"]);
    assert_eq!(r["fraction_tracking_ok"], e["fraction_tracking_ok"]);
    assert_eq!(r["worst_max_z_over_kappa"], e["worst_max_z_over_kappa"]);
    assert_eq!(
        r["worst_steady_state_error_rad"],
        e["worst_steady_state_error_rad"]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn no_design_is_exit_1_with_the_reason() {
    // The paper's own knobs at 50 kHz: the loop is far too fast for the rate and diverges.
    let mut args = vec![
        "tune",
        "--law",
        "barrier_backstepping",
        "--kappa2-factors",
        "1",
        "--kappa3-factors",
        "1",
        "--sigmas",
        "0.5",
        "--observer",
        "none",
        "--sample-rate-hz",
        "5e4",
        "--max-rate-period",
        "100",
    ];
    args.extend(SHORT);
    args.extend(MC);
    let o = mirror(&args);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(
        err.contains("error: no candidate meets tracking ok ≥ 1")
            && err.contains("at 50000 Hz, best candidate: the screening sample did not track"),
        "{err}"
    );
    assert!(text(&o.stdout).contains("no design meets the requirement"));
    // Pruned by the rate alone: every candidate is too fast.
    let mut pruned = args.clone();
    let i = pruned.iter().position(|a| *a == "100").unwrap();
    pruned[i] = "1";
    let o = mirror(&pruned);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("too fast for this rate"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn bad_options_exit_2_with_one_line() {
    for (args, needle) in [
        (&["--law", "pid"][..], "--law `pid`"),
        (&["--observer", "kalman"], "unknown observer kind `kalman`"),
        (&["--sigmas", "1.5"], "--sigmas values must be in (0, 1)"),
        (
            &["--sample-rate-hz=-1"],
            "--sample-rate-hz must be finite and > 0",
        ),
        (
            &["--require-tracking", "2"],
            "--require-tracking must be a fraction",
        ),
        (&["--per-rate", "0"], "--per-rate must be between 1"),
        (
            &["--bandwidths-hz", "0"],
            "--bandwidths-hz values must be finite and > 0",
        ),
    ] {
        let mut a = vec!["tune"];
        a.extend(args);
        let o = mirror(&a);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{a:?}: {err}");
        assert!(err.contains(needle), "{a:?}: {err}");
    }
}

/// The must-hold items at small sample counts: the design `tune` chooses on the rectangular
/// device (θ and V_ap measured, ±10 % k and C0, θ noise 1e-7 rad, V_ap noise 0.01 V) tracks
/// with |z1|/κ1 ≤ 0.5 at its rate, and at 1 MHz on the four paper scenarios.
#[test]
fn chosen_design_tracks_on_the_paper_scenarios() {
    let dir = scratch("paper");
    let out = dir.join("tuned.toml");
    let o = out.to_str().unwrap();
    let v = json(
        &[
            "tune",
            "--law",
            "flatness_feedback",
            "--bandwidths-hz",
            "5000",
            "--observer-multiples",
            "3",
            "--sample-rate-hz",
            "2e5",
            "--samples",
            "4",
            "--out",
            o,
            "--json",
        ],
        0,
    );
    let e = &v["chosen"]["evaluation"];
    assert_eq!(f(&e["fraction_tracking_ok"]), 1.0);
    assert!(f(&e["worst_max_z_over_kappa"][0]) <= 0.5, "{e}");
    let noise = [
        "--samples",
        "2",
        "--k-tol",
        "0",
        "--c0-tol",
        "0",
        "--noise-theta",
        "1e-7",
        "--noise-vap",
        "0.01",
        "--sample-rate-hz",
        "1e6",
        "--require-ok",
        "0",
        "--json",
    ];
    for scenario in [
        &["--scenario", "scan", "--period-ms", "20"][..],
        &["--scenario", "scan", "--period-ms", "5"],
        &["--setpoints-deg", "2.5,0"],
        &["--setpoints-deg", "0.5,0"],
    ] {
        let mut a = vec!["robust", o];
        a.extend(scenario);
        a.extend(noise);
        let r = json(&a, 0);
        assert_eq!(f(&r["fraction_tracking_ok"]), 1.0, "{scenario:?}: {r}");
        let z1 = f(&r["worst_max_z_over_kappa"][0]);
        assert!(z1 <= 0.5, "{scenario:?}: |z1|/κ1 = {z1}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The second built-in device: the same search finds a design, or says why none exists.
#[test]
fn parallel_plate_finds_a_design_or_says_why() {
    let mut args = vec![
        "tune",
        "--device",
        "parallel_plate",
        "--law",
        "flatness_feedback",
        "--bandwidths-hz",
        "3000,5000",
        "--observer-multiples",
        "3,8",
        "--sample-rate-hz",
        "1e6,2e5",
        "--json",
    ];
    args.extend(SHORT);
    args.extend(MC);
    let o = mirror(&args);
    let v: Value = serde_json::from_str(&text(&o.stdout)).expect("JSON");
    match o.status.code() {
        Some(0) => assert!(v["chosen"]["toml"]
            .as_str()
            .unwrap()
            .contains("name = \"parallel_plate\"")),
        Some(1) => assert!(v["why_none"].as_str().is_some_and(|w| !w.is_empty()), "{v}"),
        c => panic!("exit {c:?}: {}", text(&o.stderr)),
    }
}

/// tune's noise is the flag's, else the spec's `[measurement]` keys, else its own defaults.
#[test]
fn noise_defaults_to_the_spec_s_declaration() {
    let dir = scratch("noise");
    let spec = dir.join("noisy.toml");
    let builtin = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/geometries/rectangular.toml"
    ))
    .unwrap();
    std::fs::write(
        &spec,
        format!(
            "{builtin}\n[measurement]\nstates = [\"theta\", \"omega\", \"vap\"]\n\
             noise_theta = 2e-7\nnoise_vap = 0.02\n"
        ),
    )
    .unwrap();
    // θ's and V_ap's noise of a one-sample search on `spec` (the built-in without).
    let noise = |spec: Option<&str>, extra: &[&str]| {
        let mut a = vec!["tune"];
        a.extend(spec);
        a.extend([
            "--law",
            "flatness_feedback",
            "--bandwidths-hz",
            "3000",
            "--observer",
            "none",
            "--sample-rate-hz",
            "1e6",
            "--samples",
            "1",
            "--require-tracking",
            "0",
            "--max-z1",
            "1e9",
            "--json",
        ]);
        a.extend(SHORT);
        a.extend(extra);
        let v = json(&a, 0);
        let n = &v["settings"]["robust"]["noise"];
        [f(&n["theta_rad"]), f(&n["vap_v"])]
    };
    let s = spec.to_str();
    assert_eq!(noise(s, &[]), [2e-7, 0.02]);
    assert_eq!(noise(s, &["--noise-theta", "3e-7"]), [3e-7, 0.02]);
    assert_eq!(noise(None, &[]), [1e-7, 0.01]);
    let _ = std::fs::remove_dir_all(&dir);
}
