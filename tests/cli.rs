//! End-to-end tests of the `mirror` binary: the JSON contracts, the paper scenarios, the
//! compiled vs interpreted backends, and the handling of bad input.

mod limited;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

const RECT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/geometries/rectangular.toml");

fn mirror(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mirror"))
        .args(args)
        .output()
        .expect("the mirror binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs and parses stdout as JSON, requiring exit code `code`.
fn json(args: &[&str], code: i32) -> Value {
    let o = mirror(args);
    assert_eq!(
        o.status.code(),
        Some(code),
        "mirror {args:?}\nstdout: {}\nstderr: {}",
        stdout(&o),
        stderr(&o)
    );
    serde_json::from_str(&stdout(&o)).unwrap_or_else(|e| panic!("{e}: {}", stdout(&o)))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn arr(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(f)
        .collect()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mirror-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn check_json_default_device() {
    let v = json(&["check", "--json"], 0);
    let g0 = arr(&v["gamma_at_zero"]);
    assert_eq!(g0.len(), 4);
    // paper-corrections §1: γ(0) = 1 − l/(2L) with l = 40 µm, L = 230 µm.
    assert!(
        (g0[0] - 0.9130434782608696).abs() < 1e-13,
        "γ(0) = {}",
        g0[0]
    );
    assert!(f(&v["touch_angle_rad"]) > 0.0);
    assert_eq!(v["structural_assumption_holds"], Value::Bool(true));
    let dg = arr(&v["dgamma_range"]);
    assert!(dg.len() == 2 && 0.0 < dg[0] && dg[0] < dg[1]);
    for k in ["c1", "c2", "c3", "sigma1", "sigma2"] {
        assert!(f(&v["gains"][k]) > 0.0, "gain {k}");
    }
    for k in ["eq18", "eq19", "eq25", "eq26"] {
        assert_eq!(v["conditions"][k], Value::Bool(true), "condition {k}");
    }
    let vap = arr(&v["vap_static_range_v"]);
    assert!(vap.len() == 2 && 0.0 < vap[0] && vap[0] < vap[1]);
    let pi = &v["pull_in"];
    assert!(f(&pi["voltage_v"]) > 0.0 && f(&pi["angle_rad"]) > 0.0);
}

#[test]
fn check_text_report() {
    let o = mirror(&["check"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    insta::assert_snapshot!("check_rectangular", stdout(&o));
}

fn simulate(extra: &[&str]) -> Value {
    let mut args = vec!["simulate", "--json"];
    args.extend_from_slice(extra);
    json(&args, 0)
}

/// The CLI flags of the four paper scenarios.
const PAPER: [(&str, &[&str]); 4] = [
    (
        "fig6_scan_20ms",
        &["--scenario", "scan", "--period-ms", "20"],
    ),
    ("fig6_scan_5ms", &["--scenario", "scan", "--period-ms", "5"]),
    (
        "fig7_setpoint_2p5deg",
        &["--scenario", "setpoint", "--setpoints-deg", "2.5,0"],
    ),
    (
        "fig7_setpoint_0p5deg",
        &["--scenario", "setpoint", "--setpoints-deg", "0.5,0"],
    ),
];

fn assert_paper_run(name: &str, v: &Value) {
    let z = arr(&v["max_abs_z"]);
    let kappa = arr(&v["kappa"]);
    for i in 0..3 {
        assert!(
            z[i] < kappa[i],
            "{name}: |z{}| = {} ≥ κ = {}",
            i + 1,
            z[i],
            kappa[i]
        );
    }
    assert_eq!(v["barrier_violated"], Value::Bool(false), "{name}");
    assert_eq!(v["stop_reason"], "completed", "{name}");
    let th = arr(&v["theta_range_rad"]);
    let (lo, hi) = (-0.2f64.to_radians(), 2.7f64.to_radians());
    assert!(lo <= th[0] && th[1] <= hi, "{name}: θ range {th:?}");
    let e = f(&v["max_tracking_error_rad"]);
    assert!(e < 1e-3 * kappa[0], "{name}: tracking error {e}");
    assert!(f(&v["rms_tracking_error_rad"]) <= e);
    assert_eq!(arr(&v["z0"]).len(), 3);
    assert_eq!(arr(&v["gains"]).len(), 3);
    for k in ["omega_range_rad_s", "vap_range_v", "u_range_v"] {
        let r = arr(&v[k]);
        assert!(r.len() == 2 && r[0] <= r[1], "{name}: {k}");
    }
    assert!(v["steps"].as_u64().unwrap() > 0);
    assert!(v["rhs_evaluations"].as_u64().unwrap() > v["steps"].as_u64().unwrap());
}

#[test]
fn paper_scenarios_hold_the_constraints() {
    for (name, flags) in PAPER {
        let v = simulate(flags);
        assert_eq!(v["backend"], "compiled");
        assert_paper_run(name, &v);
        // The set-point reference starts at rest, so even `--start rest` starts inside.
        if flags.contains(&"setpoint") {
            let mut rest = flags.to_vec();
            rest.extend(["--start", "rest"]);
            let r = simulate(&rest);
            assert_eq!(
                r["barrier_violated"],
                Value::Bool(false),
                "{name} from rest"
            );
        }
    }
}

/// Relative agreement of two JSON documents' numbers (recursively), ignoring `backend`.
fn assert_close(a: &Value, b: &Value, path: &str) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            let tol = 1e-9 * x.abs().max(y.abs()) + 1e-300;
            assert!((x - y).abs() <= tol, "{path}: {x} vs {y}");
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}");
            for (i, (x, y)) in x.iter().zip(y).enumerate() {
                assert_close(x, y, &format!("{path}[{i}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            for (k, xv) in x {
                if k != "backend" {
                    assert_close(xv, &y[k], &format!("{path}.{k}"));
                }
            }
        }
        _ => assert_eq!(a, b, "{path}"),
    }
}

#[test]
fn rodas_integrator_runs_the_paper_scans_and_agrees_with_dp45() {
    for flags in [PAPER[0].1, PAPER[3].1] {
        let dp = simulate(flags);
        let mut with = vec!["--integrator", "rodas"];
        with.extend_from_slice(flags);
        let ro = simulate(&with);
        assert_eq!(ro["stop_reason"], "completed", "{ro}");
        assert_eq!(ro["barrier_violated"], false, "{ro}");
        assert_eq!(dp["jacobian_evaluations"], 0);
        let (steps, jac) = (f(&ro["steps"]), f(&ro["jacobian_evaluations"]));
        assert!(steps > 0.0 && jac == steps, "{ro}");
        // Both integrators at rtol 1e-8: the same trajectory to well below the tracking
        // error's scale (|θ − y_d| ≈ 1e-12 rad).
        for k in ["max_tracking_error_rad", "rms_tracking_error_rad"] {
            assert!(f(&ro[k]) < 1e-10, "{k}: {ro}");
        }
        let (a, b) = (arr(&dp["theta_range_rad"]), arr(&ro["theta_range_rad"]));
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-10, "θ range {a:?} vs {b:?}");
        }
    }
    // A device file runs interpreted, with the design's exact Jacobian: no RHS evaluations
    // go to it (1 + 6 per accepted step + 5 per rejected one); the compiled built-in runs
    // its module's emitted `plant_jacobian` and `control_gradient`, and no RHS evaluations
    // go to its Jacobians either (finite differences would cost N + 1 = 4 more per step).
    let counts = |v: &Value| {
        let g = |k: &str| v[k].as_u64().unwrap();
        (g("steps"), g("rejected_steps"), g("rhs_evaluations"))
    };
    let (s, r, rhs) = counts(&simulate(&[
        "--integrator",
        "rodas",
        RECT,
        "--period-ms",
        "5",
    ]));
    assert_eq!(
        rhs,
        1 + 6 * s + 5 * r,
        "interpreted exact: {s} steps, {r} rejected, {rhs} rhs"
    );
    let (s, r, rhs) = counts(&simulate(&["--integrator", "rodas", "--period-ms", "5"]));
    assert_eq!(
        rhs,
        1 + 6 * s + 5 * r,
        "compiled exact: {s} steps, {r} rejected, {rhs} rhs"
    );
    // Rodas5P: 8 stages, 1 + 8 per accepted step + 7 per rejected one.
    let (s, r, rhs) = counts(&simulate(&["--integrator", "rodas5p", "--period-ms", "5"]));
    assert_eq!(
        rhs,
        1 + 8 * s + 7 * r,
        "compiled exact Rodas5P: {s} steps, {r} rejected, {rhs} rhs"
    );
    let bad = mirror(&["simulate", "--integrator", "euler"]);
    assert_eq!(bad.status.code(), Some(2), "{}", stderr(&bad));
}

#[test]
fn compiled_and_interpreted_agree() {
    for flags in [PAPER[1].1, PAPER[3].1] {
        let compiled = simulate(flags);
        let mut with_file = vec![RECT];
        with_file.extend_from_slice(flags);
        let interpreted = simulate(&with_file);
        assert_eq!(compiled["backend"], "compiled");
        assert_eq!(interpreted["backend"], "interpreted");
        assert_close(&compiled, &interpreted, "simulate");
    }
    let thetas = "-0.003,0,1e-9,0.001,0.02,0.047";
    let c = json(&["eval", &format!("--theta={thetas}"), "--json"], 0);
    let i = json(&["eval", RECT, &format!("--theta={thetas}"), "--json"], 0);
    assert_eq!(c["backend"], "compiled");
    assert_eq!(i["backend"], "interpreted");
    assert_eq!(c["points"].as_array().unwrap().len(), 6);
    assert_close(&c, &i, "eval");
    let p0 = &c["points"][1];
    assert_eq!(f(&p0["theta"]), 0.0);
    assert!((f(&p0["gamma"]) - 0.9130434782608696).abs() < 1e-13);
    for k in ["dgamma", "d2gamma", "d3gamma"] {
        assert!(f(&p0[k]).is_finite(), "{k} at θ = 0");
    }
}

#[test]
fn scan_from_rest_leaves_the_barrier_domain() {
    let o = mirror(&[
        "simulate",
        "--scenario",
        "scan",
        "--start",
        "rest",
        "--json",
    ]);
    // A run that fails its constraints exits 1, with the summary still on stdout.
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["barrier_violated"], Value::Bool(true));
    let z0 = arr(&v["z0"]);
    let kappa = arr(&v["kappa"]);
    assert!(z0[2].abs() >= kappa[2], "z3(0) = {}", z0[2]);
    let err = stderr(&o);
    for needle in [
        "z3(0)",
        "κ3",
        "ÿ_d(0)",
        "--start precharge",
        "soft-start",
        "larger κ3",
    ] {
        assert!(err.contains(needle), "stderr lacks {needle:?}:\n{err}");
    }
}

fn assert_bad_input(args: &[&str], needle: &str) {
    let o = mirror(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "mirror {args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains(needle), "stderr lacks {needle:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn bad_input_is_reported_with_locations() {
    let dir = scratch("bad");
    let good = std::fs::read_to_string(RECT).unwrap();
    let missing = dir.join("missing.toml").display().to_string();
    assert_bad_input(&["check", &missing], "missing.toml: error: cannot read");

    let syntax = write(&dir, "syntax.toml", "[device\nname = \"x\"\n");
    assert_bad_input(&["check", &syntax], &format!("{syntax}:1:8: error:"));

    let unknown = write(
        &dir,
        "unknown.toml",
        &good.replace("zeta = 0.2", "zeta = 0.2\nzetta = 1.0"),
    );
    let line = good.lines().position(|l| l.starts_with("zeta")).unwrap() + 2;
    assert_bad_input(
        &["simulate", &unknown],
        &format!("{unknown}:{line}:1: error:"),
    );
    assert_bad_input(&["eval", &unknown, "--theta", "0"], "mechanics.zetta");

    let gamma_line = good.lines().position(|l| l.starts_with("gamma")).unwrap() + 1;
    let xor = write(
        &dir,
        "xor.toml",
        &good
            .lines()
            .map(|l| {
                if l.starts_with("gamma") {
                    "gamma = \"d / (L * theta^2)\"".to_string()
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n"),
    );
    assert_bad_input(&["check", &xor, "--json"], &format!("{xor}:{gamma_line}:"));
    assert_bad_input(&["simulate", &xor], "capacitance.gamma");

    assert_bad_input(&["check", "--device", "nope"], "unknown built-in device");
    assert_bad_input(&["eval", "--theta", "nan"], "--theta");
    assert_bad_input(&["simulate", "--period-ms", "0"], "--period-ms");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn paper_writes_figures_and_table() {
    let dir = scratch("paper");
    let out = dir.join("out");
    let o = mirror(&["paper", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    for (name, _) in PAPER {
        for ext in ["svg", "csv"] {
            let p = out.join(format!("{name}.{ext}"));
            let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            assert!(len > 0, "{} missing or empty", p.display());
        }
        let row = text
            .lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("no table row for {name}:\n{text}"));
        assert_eq!(row.split_whitespace().nth(1), Some("yes"), "{row}");
    }
    // Fig. 5: the figure and its data, with units in the header, one row per bias.
    assert!(out.join("fig5_dynamic_range.svg").exists());
    let fig5 = std::fs::read_to_string(out.join("fig5_bias_sweep.csv")).unwrap();
    let mut rows = fig5.lines();
    assert_eq!(
        rows.next(),
        Some("bias_v,u_min_v,u_max_v,u_dynamic_range_v,infeasible_count")
    );
    assert_eq!(rows.count(), 31, "{fig5}");
    for f in ["fig5_bias_sweep.csv", "fig5_dynamic_range.svg"] {
        assert!(
            text.contains(&format!("wrote {}", out.join(f).display())),
            "{text}"
        );
    }
    let svg = std::fs::read_to_string(out.join("fig5_dynamic_range.svg")).unwrap();
    assert!(
        svg.contains("design V_B = 200 V"),
        "the design bias is marked"
    );
    assert!(
        svg.contains("minimum 182.5 V at V_B = 240 V"),
        "the minimum is marked"
    );
    // Figs. 6–7: titled with the device and the scenario.
    let svg = std::fs::read_to_string(out.join("fig6_scan_20ms.svg")).unwrap();
    assert!(
        svg.contains("rectangular (barrier_backstepping law): scan A = 2.500°, T = 20 ms"),
        "figure title"
    );
    assert!(svg.contains("(b) tracking error") && svg.contains("(f) barrier errors"));
    // The README shows this figure; its copy must be what `mirror paper` writes today.
    let shown = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/docs/img/fig6_scan_20ms.svg"
    ))
    .expect("docs/img/fig6_scan_20ms.svg");
    assert!(
        shown == svg,
        "docs/img/fig6_scan_20ms.svg differs from what `mirror paper` writes; run \
         scripts/readme-figure.sh"
    );
    let help = stdout(&mirror(&["paper", "--help"]));
    assert!(
        help.contains("Figs. 5–7") && help.contains("fig5_bias_sweep.csv"),
        "{help}"
    );
    let csv = std::fs::read_to_string(out.join("fig7_setpoint_0p5deg.csv")).unwrap();
    assert!(csv.starts_with("t_s,theta_rad,omega_rad_s,vap_v,yd_rad,u_v,z1_rad,z2_rad_s,z3_v2"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn paper_scenarios_from_the_library() {
    // The library runner on the interpreted design gives the same rows as the CLI's.
    let spec = mirror::codegen::load_spec(Path::new(RECT)).unwrap();
    let design = mirror::codegen::derive(&spec).unwrap();
    let dev = mirror::codegen::InterpretedDevice::new(&design);
    let range = [design.params.theta_min, design.params.theta_max];
    let sc = &mirror::paper::paper_scenarios()[3];
    let (r, trace) =
        mirror::paper::run_scenario(&dev, sc, &mirror::paper::RunOptions::new(range)).unwrap();
    assert!(!r.metrics.barrier_violated);
    assert!(
        (sc.duration - 16e-3).abs() < 1e-15,
        "3 holds of 2 ms + 2 moves of 5 ms"
    );
    assert_eq!(trace.len(), 1601);
    let v = simulate(PAPER[3].1);
    let e = f(&v["max_tracking_error_rad"]);
    assert!(
        (e - r.metrics.max_abs_error).abs() <= 1e-9 * e,
        "{e} vs {}",
        r.metrics.max_abs_error
    );
}

#[test]
fn generate_and_analyze() {
    let dir = scratch("gen");
    let out = dir.join("rect.rs");
    let o = mirror(&["generate", RECT, "-o", out.to_str().unwrap(), "--f32"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let code = std::fs::read_to_string(&out).unwrap();
    assert!(code.contains("pub mod rectangular") && code.contains("f32"));
    let o = mirror(&["generate"]);
    assert_eq!(o.status.code(), Some(0));
    let full = stdout(&o);
    assert!(full.contains("pub struct Device"));
    // The exact derivatives by default; `--no-derivatives` leaves them (and only them) out.
    assert!(full.contains("pub fn plant_jacobian") && full.contains("pub fn control_gradient"));
    let o = mirror(&["generate", "--no-derivatives"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let lean = stdout(&o);
    assert!(lean.contains("pub fn controller(") && lean.contains("pub struct Device"));
    assert!(!lean.contains("plant_jacobian") && !lean.contains("control_gradient"));
    assert!(!lean.contains("fn jacobian") && !lean.contains("fn gradient"));

    let v = json(
        &[
            "analyze",
            "--bias-from",
            "0",
            "--bias-to",
            "250",
            "--bias-steps",
            "6",
            "--json",
        ],
        0,
    );
    assert_eq!(v["bias_sweep"]["bias_v"].as_array().unwrap().len(), 6);
    assert!(f(&v["pull_in"]["voltage_v"]) > 0.0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The exit-code rows of `mirror --help` (`code`, meaning).
fn exit_code_rows(help: &str) -> Vec<(String, String)> {
    let block = help
        .split("Exit codes (every command):\n")
        .nth(1)
        .unwrap_or_else(|| panic!("no exit-code table in:\n{help}"));
    block
        .lines()
        .take_while(|l| l.starts_with("  "))
        .map(|l| {
            let l = l.trim_start();
            let (code, meaning) = l.split_once(' ').expect("code and meaning");
            (code.to_string(), meaning.trim_start().to_string())
        })
        .collect()
}

#[test]
fn exit_code_table_is_in_every_help_and_the_readme() {
    let top = stdout(&mirror(&["--help"]));
    let rows = exit_code_rows(&top);
    let codes: Vec<&str> = rows.iter().map(|(c, _)| c.as_str()).collect();
    assert_eq!(codes, ["0", "1", "2", "141"]);
    for cmd in [
        "check", "eval", "simulate", "paper", "analyze", "generate", "robust", "tune", "bench",
        "explain",
    ] {
        let o = mirror(&[cmd, "--help"]);
        assert_eq!(o.status.code(), Some(0));
        assert_eq!(exit_code_rows(&stdout(&o)), rows, "mirror {cmd} --help");
    }
    assert!(stdout(&mirror(&["check", "--help"])).contains("exits 2 if a check fails"));
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    for (code, meaning) in &rows {
        let row = format!("| {code} | {meaning} |");
        assert!(readme.contains(&row), "README lacks the row\n{row}");
    }
}

/// A spec derived from the built-in rectangular device with one substitution.
fn variant(dir: &Path, name: &str, from: &str, to: &str) -> String {
    let good = std::fs::read_to_string(RECT).unwrap();
    assert!(good.contains(from), "{from}");
    write(dir, name, &good.replace(from, to))
}

#[test]
fn exit_code_0_for_success() {
    for args in [
        &["check"][..],
        &["eval", "--theta", "0"],
        &["generate"],
        &["analyze", "--bias-steps", "2"],
        &[
            "simulate",
            "--scenario",
            "setpoint",
            "--setpoints-deg",
            "0.5,0",
        ],
    ] {
        let o = mirror(args);
        assert_eq!(o.status.code(), Some(0), "mirror {args:?}: {}", stderr(&o));
    }
}

#[test]
fn exit_code_1_for_runs_that_fail_their_constraints() {
    // Sampled at 200 kHz the loop diverges: barrier violated, then θ leaves the range.
    let args = [
        "simulate",
        "--scenario",
        "setpoint",
        "--setpoints-deg",
        "1.5,0",
        "--sample-rate-hz",
        "200000",
        "--json",
    ];
    let v = json(&args, 1);
    assert_eq!(v["barrier_violated"], Value::Bool(true));
    let err = stderr(&mirror(&args));
    let last = err.lines().last().unwrap_or("");
    assert!(
        last.starts_with("error: the run failed its constraints:")
            && last.contains("barrier violated"),
        "{err}"
    );
    // A run that stops early (θ out of range) fails even without --json.
    let o = mirror(&args[..7]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stdout(&o).contains("barrier violated: true"));
    assert!(stderr(&o).contains("stopped early"), "{}", stderr(&o));

    // robust: 0 of 2 ok is below the default --require-ok 1; --require-ok 0 accepts it.
    let robust = [
        "robust",
        "--setpoints-deg",
        "1,0",
        "--move-ms",
        "1",
        "--hold-ms",
        "0.5",
        "--samples",
        "2",
        "--k-tol",
        "0.1",
        "--c0-tol",
        "0.1",
        "--json",
    ];
    let v = json(&robust, 1);
    assert!(f(&v["fraction_ok"]) < 1.0, "{v}");
    let err = stderr(&mirror(&robust));
    assert!(err.contains("below --require-ok 1"), "{err}");
    let mut lenient = robust.to_vec();
    lenient.extend(["--require-ok", "0"]);
    json(&lenient, 0);
}

#[test]
fn exit_code_2_for_bad_input_and_failed_checks() {
    let dir = scratch("exit2");
    let bad = variant(
        &dir,
        "gains.toml",
        "sigma = [0.5, 0.5]",
        "c = [1.0e5, 2.0e5, 6.0e5]",
    );
    for args in [
        vec!["check", bad.as_str()],
        vec!["robust", bad.as_str(), "--samples", "1"],
        vec!["simulate", bad.as_str()],
        vec!["explain", bad.as_str()],
    ] {
        let o = mirror(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "mirror {args:?}: {err}");
        assert!(err.contains("gain condition (18) fails"), "{err}");
    }
    // Bad options and command lines (clap's own errors included).
    assert_eq!(mirror(&["check", "--no-such-flag"]).status.code(), Some(2));
    assert_eq!(
        mirror(&["robust", "--require-ok", "1.5"]).status.code(),
        Some(2)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_readme_flags_are_checked_before_measuring() {
    let dir = scratch("bench-readme");
    let plain = dir.join("plain.md");
    std::fs::write(&plain, "# no generated blocks\n").unwrap();
    let unended = dir.join("unended.md");
    std::fs::write(&unended, "<!-- bench:begin bench-calls -->\n| a | 1 |\n").unwrap();
    let missing = dir.join("missing.md");
    let (plain, unended, missing) = (
        plain.to_str().unwrap(),
        unended.to_str().unwrap(),
        missing.to_str().unwrap(),
    );
    for (args, needle) in [
        (vec!["bench", "--update-readme", missing], "cannot read"),
        (
            vec!["bench", "--update-readme", plain],
            "no block `bench-method`",
        ),
        (vec!["bench", "--update-readme", unended], "never ended"),
        (
            vec!["bench", "--update-readme", "/dev/zero"],
            "not a regular file",
        ),
        (
            vec!["bench", "--update-readme", dir.to_str().unwrap()],
            "not a regular file",
        ),
        (
            vec!["bench", "--update-readme", plain, "--no-paper-process"],
            "needs every measurement",
        ),
        (
            vec!["bench", "--update-readme", plain, "--max-terms", "4"],
            "needs every measurement",
        ),
        (vec!["bench", "--markdown", "--json"], "cannot be used with"),
        (
            vec!["bench", "--scan-only", "--markdown"],
            "cannot be used with",
        ),
        (
            vec!["bench", "--scan-only", "--run-repeats", "0"],
            "at least 1",
        ),
    ] {
        let o = mirror(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "mirror {args:?}: {err}");
        assert!(err.contains(needle), "mirror {args:?}: {err}");
        assert!(!err.contains("panicked"), "mirror {args:?}: {err}");
        // Under --json the refusal is an error document; otherwise nothing is printed.
        let json = args.contains(&"--json");
        assert!(
            if json {
                limited::is_empty_or_error_json(&stdout(&o)) && !o.stdout.is_empty()
            } else {
                o.stdout.is_empty()
            },
            "mirror {args:?}: printed {}",
            stdout(&o)
        );
    }
    // The file was not touched.
    assert_eq!(
        std::fs::read_to_string(plain).unwrap(),
        "# no generated blocks\n"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_times_whole_paper_processes() {
    let exe = Path::new(env!("CARGO_BIN_EXE_mirror"));
    let said = std::sync::Mutex::new(Vec::new());
    let say = |m: &str| said.lock().unwrap().push(m.to_string());
    let p = mirror::bench::paper_process(exe, 1, &say).expect("mirror paper runs");
    assert_eq!(p.runs, 1);
    assert!(p.min_ms <= p.median_ms && p.median_ms <= p.max_ms, "{p:?}");
    assert_eq!(said.lock().unwrap().len(), 1);
    let dir = std::env::temp_dir().join(format!("mirror-bench-paper-{}", std::process::id()));
    assert!(!dir.exists(), "{} left behind", dir.display());
    // A missing executable is an error, not a panic.
    let e = mirror::bench::paper_process(Path::new("/nonexistent/mirror"), 1, &|_: &str| {})
        .expect_err("no such executable");
    assert!(e.contains("cannot run"), "{e}");
}

#[test]
fn exit_code_141_when_stdout_is_closed() {
    // A pipe whose reader has already exited: the write end of `true`'s stdin, after `true`
    // is gone. Printing then fails with a broken pipe and the process ends quietly.
    let mut reader = Command::new("true")
        .stdin(std::process::Stdio::piped())
        .spawn()
        .expect("`true` runs");
    let write_end = reader.stdin.take().expect("piped stdin");
    reader.wait().expect("`true` exits");
    let o = Command::new(env!("CARGO_BIN_EXE_mirror"))
        .arg("check")
        .stdout(std::process::Stdio::from(write_end))
        .stderr(std::process::Stdio::piped())
        .output()
        .expect("mirror runs");
    assert_eq!(o.status.code(), Some(141), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}

#[test]
fn references_follow_the_device_range() {
    let dir = scratch("range");
    let small = variant(
        &dir,
        "small.toml",
        "theta_max_deg = 2.7",
        "theta_max_deg = 2.0",
    );
    // Defaults: 2.5° does not fit a 2° range, so 90 % of θ_max (1.8°) is used.
    let v = json(&["simulate", &small, "--scenario", "setpoint", "--json"], 0);
    assert_eq!(
        v["scenario"],
        "set-points 0° → 1.8° → 0° (5 ms moves, 2 ms holds)"
    );
    assert_eq!(v["stop_reason"], "completed");
    let v = json(&["simulate", &small, "--period-ms", "5", "--json"], 0);
    assert!(
        v["scenario"]
            .as_str()
            .unwrap()
            .starts_with("scan A = 1.800°"),
        "{v}"
    );
    // The built-in keeps the paper's 2.5°.
    let v = json(&["simulate", "--scenario", "setpoint", "--json"], 0);
    assert!(v["scenario"].as_str().unwrap().contains("→ 2.5° →"), "{v}");
    // An explicit reference outside the range is refused before running, naming the flag.
    assert_bad_input(
        &[
            "simulate",
            &small,
            "--scenario",
            "setpoint",
            "--setpoints-deg",
            "2.5,0",
        ],
        "error: --setpoints-deg 2.5° is outside the operating range [-0.2000°, 2.0000°]",
    );
    assert_bad_input(
        &["simulate", &small, "--amplitude-deg", "2.1"],
        "error: --amplitude-deg 2.1° is outside the operating range",
    );
    assert_bad_input(
        &["robust", &small, "--setpoints-deg=-0.5,0"],
        "error: --setpoints-deg -0.5° is outside the operating range",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn early_stop_is_marked_in_the_summary_and_the_plot() {
    let dir = scratch("stop");
    let svg = dir.join("stop.svg");
    let o = mirror(&[
        "simulate",
        "--scenario",
        "setpoint",
        "--setpoints-deg",
        "1.5,0",
        "--sample-rate-hz",
        "200000",
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let text = stdout(&o);
    let line = text
        .lines()
        .find(|l| l.contains("STOPPED EARLY"))
        .unwrap_or_else(|| panic!("{text}"));
    assert!(line.contains("of 16.0000 ms: theta_out_of_range"), "{line}");
    let plot = std::fs::read_to_string(&svg).unwrap();
    assert_eq!(plot.matches("stopped: theta_out_of_range").count(), 6);
    // A completed run has no marker.
    let o = mirror(&[
        "simulate",
        "--scenario",
        "setpoint",
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0));
    assert!(!stdout(&o).contains("STOPPED"));
    assert!(!std::fs::read_to_string(&svg).unwrap().contains("stopped:"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn plausibility_errors_and_warnings() {
    let dir = scratch("plausible");
    // d in metres: the geometry, not the bias, is named first.
    let d = variant(&dir, "d.toml", "d = 12e-6", "d = 12");
    let o = mirror(&["check", &d]);
    assert_eq!(o.status.code(), Some(2));
    let first = stderr(&o).lines().next().unwrap_or("").to_string();
    assert!(first.ends_with("(key `geometry.d`)"), "{first}");
    assert!(
        first.contains("`geometry.d` = 1.2e1 reads as µm"),
        "{first}"
    );
    // Unused names are warnings with their location; the design still passes.
    let unused = variant(
        &dir,
        "unused.toml",
        "eps = 8.85e-12",
        "eps = 8.85e-12\nspare = 1.0",
    );
    let o = mirror(&["check", &unused]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let line = 1 + std::fs::read_to_string(&unused)
        .unwrap()
        .lines()
        .position(|l| l.starts_with("spare"))
        .unwrap();
    assert_eq!(
        stderr(&o).trim_end(),
        format!(
            "{unused}:{line}:1: warning: geometry parameter `spare` is not used by γ, C0 or any \
             helper they use (key `geometry.spare`)"
        )
    );
    let v = json(&["check", &unused, "--json"], 0);
    assert_eq!(v["warnings"].as_array().unwrap().len(), 1);
    // The built-in devices use every name.
    for dev in mirror::builtin::names() {
        let o = mirror(&["check", "--device", dev]);
        assert_eq!(o.status.code(), Some(0));
        assert!(stderr(&o).is_empty(), "{dev}: {}", stderr(&o));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn negative_numbers_in_every_numeric_option() {
    let v = json(&["eval", "--theta", "0", "-1e-3", "--json"], 0);
    let thetas: Vec<f64> = v["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| f(&p["theta"]))
        .collect();
    assert_eq!(thetas, [0.0, -1e-3]);
    let v = json(&["eval", "--theta", "-1e-3,2e-3", "--json"], 0);
    assert_eq!(v["points"].as_array().unwrap().len(), 2);
    let v = json(
        &[
            "simulate",
            "--scenario",
            "setpoint",
            "--setpoints-deg",
            "-0.1,0",
            "--json",
        ],
        0,
    );
    assert!(v["scenario"].as_str().unwrap().contains("-0.1°"), "{v}");
    // Negative values reach the option's own check (one line, exit 2), not clap's.
    assert_bad_input(
        &["simulate", "--duration-ms", "-1"],
        "--duration-ms must be finite and > 0",
    );
    assert_bad_input(&["robust", "--k-tol", "-1e-1"], "error:");
    // --json errors are JSON on stdout too.
    let v = json(&["eval", "--theta", "nan", "--json"], 2);
    assert_eq!(v["errors"][0]["message"], "--theta must be finite, got NaN");
}

/// `mirror laws` lists every law with its keys, and `--law` picks one for any command.
#[test]
fn laws_are_listed_and_chosen_by_name() {
    let o = mirror(&["laws"]);
    assert_eq!(o.status.code(), Some(0));
    let out = stdout(&o);
    for law in ["barrier_backstepping", "flatness_feedback"] {
        assert!(out.contains(law), "{out}");
    }
    assert!(out.contains("keys: kappa, bandwidth_hz"), "{out}");
    let v = json(&["check", "--law", "flatness_feedback", "--json"], 0);
    assert_eq!(v["law"], "flatness_feedback");
    assert_eq!(v["conditions"]["drive"], Value::Bool(true));
    let o = mirror(&["check", "--law", "flatness_fedback"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("unknown control law `flatness_fedback`"));
}

/// The flatness-based baseline tracks the four paper scenarios on the built-in device,
/// interpreted (the compiled built-in carries the paper's law).
#[test]
fn flatness_feedback_tracks_the_paper_scenarios() {
    for (name, flags) in PAPER {
        let mut args = vec!["--law", "flatness_feedback"];
        args.extend_from_slice(flags);
        let v = simulate(&args);
        assert_eq!(v["backend"], "interpreted", "{name}");
        assert_eq!(v["stop_reason"], "completed", "{name}");
        let e = f(&v["max_tracking_error_rad"]);
        assert!(e < 1e-9, "{name}: tracking error {e}");
    }
}

/// An unknown law in a spec is a located error with a suggestion.
#[test]
fn unknown_law_in_a_spec_is_located() {
    let dir = scratch("unknown_law");
    let text = std::fs::read_to_string(RECT)
        .expect("rectangular.toml")
        .replace(
            "sigma = [0.5, 0.5]",
            "sigma = [0.5, 0.5]\nlaw = \"barrier_backsteping\"",
        );
    let file = write(&dir, "dev.toml", &text);
    let o = mirror(&["check", &file]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains(
            "unknown control law `barrier_backsteping`; did you mean `barrier_backstepping`?"
        ),
        "{err}"
    );
    assert!(err.contains(":52:7:"), "{err}");
}

#[test]
fn argument_limits_and_culprits() {
    // Each runs under the wall-clock and memory limits: before the limits these aborted on
    // allocation failure, ran for minutes, or printed NaN/null with exit 0.
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["eval", "--theta", "0.06", "--json"],
            &["touch angle", "2.9907°", "operating range"],
        ),
        (&["eval", "--theta", "1e308"], &["±90°", "operating range"]),
        (&["eval", "--theta=-1e308"], &["±90°"]),
        (
            &["robust", "--samples", "1", "--scale", "k=2,k=3"],
            &["duplicate key `k`", "k=2", "k=3"],
        ),
        (
            &["simulate", "--output-us", "1e-300"],
            &["--output-us", "trace samples", "1e6"],
        ),
        (
            &["simulate", "--duration-ms", "1e9"],
            &["--duration-ms", "1000 ms"],
        ),
        (
            &["simulate", "--period-ms", "1e9"],
            &["--period-ms", "1000 ms"],
        ),
        (
            &["simulate", "--sample-rate-hz", "1e300"],
            &["--sample-rate-hz", "2e6"],
        ),
        (
            &["robust", "--samples", "1000000000"],
            &["--samples", "10000"],
        ),
        (
            &["robust", "--samples", "1", "--sample-rate-hz", "1e300"],
            &["--sample-rate-hz", "2e6"],
        ),
        (&["robust", "--threads", "100000"], &["--threads", "256"]),
        (
            &["bench", "--max-terms", "1000000000"],
            &["--max-terms", "512"],
        ),
        (
            &["bench", "--repeats", "1000000000"],
            &["--repeats", "10000"],
        ),
        (
            &["bench", "--run-repeats", "1000000000"],
            &["--run-repeats", "100"],
        ),
    ];
    for (args, needles) in cases {
        let args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        let r = limited::run_limited(&args);
        let what = format!("mirror {}", args.join(" "));
        assert!(!r.timed_out, "{what}: hung");
        assert_eq!(r.code, Some(2), "{what}: {}", r.stderr);
        assert_eq!(
            r.stderr.trim_end().lines().count(),
            1,
            "{what}: {}",
            r.stderr
        );
        assert!(!r.stderr.contains("panicked"), "{what}: {}", r.stderr);
        for n in *needles {
            assert!(
                r.stderr.contains(n),
                "{what}: stderr lacks {n:?}: {}",
                r.stderr
            );
        }
        assert!(
            limited::is_empty_or_error_json(&r.stdout),
            "{what}: printed {}",
            r.stdout
        );
    }
    let many: Vec<String> = (0..1001).map(|i| format!("{}", i % 3)).collect();
    let r = limited::run_limited(&[
        "simulate".into(),
        "--scenario".into(),
        "setpoint".into(),
        format!("--setpoints-deg={}", many.join(",")),
    ]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("--setpoints-deg") && r.stderr.contains("1000"),
        "{}",
        r.stderr
    );
    // Inside the range eval prints numbers only: no NaN, no null.
    let r = limited::run_limited(&[
        "eval".into(),
        "--theta".into(),
        "0,0.01,0.047".into(),
        "--json".into(),
    ]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        !limited::prints_nan(&r.stdout) && !r.stdout.contains("null"),
        "{}",
        r.stdout
    );
}

/// A description cannot drive the terminal: control characters are escaped in the report.
#[test]
fn check_escapes_control_characters_of_the_description() {
    let dir = scratch("ansi_description");
    let text = std::fs::read_to_string(RECT).expect("rectangular.toml").replace(
        "description = \"Rectangular electrostatic torsional micro-mirror (paper section 4, Table 1)\"",
        "description = \"evil \\u001b[31mred\\u001b[0m \\r done \\u202e\"",
    );
    assert!(text.contains("evil"));
    let file = write(&dir, "dev.toml", &text);
    let o = mirror(&["check", &file]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(!out.contains('\u{1b}') && !out.contains('\r') && !out.contains('\u{202e}'));
    assert!(out.contains("evil \\u{1b}[31mred"), "{out}");
}

/// A short robust run (2 samples, a 2.5 ms set-point time line).
const SHORT_ROBUST: [&str; 9] = [
    "robust",
    "--setpoints-deg",
    "0.5",
    "--move-ms",
    "1",
    "--hold-ms",
    "0.25",
    "--samples",
    "2",
];

#[test]
fn json_runs_print_no_progress() {
    // `--json` output is for programs: stderr stays empty (no progress, no notes).
    let mut robust = SHORT_ROBUST.to_vec();
    robust.extend(["--require-ok", "0", "--json"]);
    let analyze = ["analyze", "--bias-steps", "5", "--json"];
    for args in [&robust[..], &analyze[..]] {
        let o = mirror(args);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        assert_eq!(stderr(&o), "", "{args:?}");
        serde_json::from_str::<Value>(&stdout(&o)).expect("JSON on stdout");
    }
}

#[test]
fn progress_only_on_a_terminal_and_never_with_json() {
    // Under `script`, stderr is a terminal (a pty): progress is shown without --json and not
    // with it. Without a terminal (every other test) it is never shown.
    let has_script = Command::new("script")
        .args(["-qec", "true", "/dev/null"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_script {
        println!("note: `script` (util-linux) is not installed; the terminal case is skipped");
        return;
    }
    let bin = env!("CARGO_BIN_EXE_mirror");
    let in_pty = |args: &[&str]| {
        let cmd = std::iter::once(bin)
            .chain(args.iter().copied())
            .collect::<Vec<_>>()
            .join(" ");
        let o = Command::new("script")
            .args(["-qec", &cmd, "/dev/null"])
            .output()
            .expect("script runs");
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let mut robust = SHORT_ROBUST.to_vec();
    robust.extend(["--require-ok", "0"]);
    let text = in_pty(&robust);
    // The 4 corners of the k, C0 box, the 2 samples and the center run.
    assert!(text.contains("robust runs: 7/7"), "{text}");
    robust.push("--json");
    let text = in_pty(&robust);
    assert!(
        text.contains("fraction_ok") && !text.contains("robust runs:"),
        "{text}"
    );
    let text = in_pty(&["analyze", "--bias-steps", "5"]);
    assert!(text.contains("bias sweep: 5/5"), "{text}");
    let text = in_pty(&["analyze", "--bias-steps", "5", "--json"]);
    assert!(
        text.contains("bias_sweep") && !text.contains("bias sweep:"),
        "{text}"
    );
    let o = mirror(&SHORT_ROBUST);
    assert!(!stderr(&o).contains("robust runs:"), "not a terminal");
}

#[test]
fn explain_prints_the_libraries_explanation() {
    for (args, name, law) in [
        (vec!["explain"], "rectangular", "barrier_backstepping"),
        (
            vec![
                "explain",
                "--device",
                "partial_electrode",
                "--law",
                "flatness_feedback",
            ],
            "partial_electrode",
            "flatness_feedback",
        ),
        (vec!["explain", RECT], "rectangular", "barrier_backstepping"),
    ] {
        let o = mirror(&args);
        assert_eq!(o.status.code(), Some(0), "mirror {args:?}: {}", stderr(&o));
        let src = mirror_codegen::builtin_devices()
            .iter()
            .find(|(n, _)| *n == name)
            .expect("built-in")
            .1;
        let mut spec = mirror_codegen::parse_spec(src).expect("spec");
        spec.controller.law = mirror_codegen::law(law).expect("law").name();
        let d = mirror_codegen::derive(&spec).expect("design");
        assert_eq!(
            stdout(&o),
            mirror_codegen::explain(&d).expect("explains"),
            "{args:?}"
        );
    }
}

/// Output feedback from the command line: `--observer` reads θ and V_ap only, `check`
/// reports the observer and the internal states, `simulate` tracks the paper's scan with the
/// observer's states as CSV columns, and an unknown kind is a one-line input error.
#[test]
fn observer_flag_runs_output_feedback() {
    let c = json(&["check", "--observer", "extended_state", "--json"], 0);
    assert_eq!(c["observer"]["kind"], "extended_state");
    assert_eq!(c["measured_states"], serde_json::json!(["theta", "vap"]));
    let names: Vec<&str> = c["controller_states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["theta_hat", "omega_hat", "d_hat"]);
    assert_eq!(c["conditions"]["obs"], true);
    let dir = scratch("observer");
    let csv = dir.join("trace.csv");
    let v = json(
        &[
            "simulate",
            "--observer",
            "high_gain",
            "--json",
            "--csv",
            csv.to_str().unwrap(),
        ],
        0,
    );
    assert_eq!(v["stop_reason"], "completed");
    assert!(f(&v["max_tracking_error_rad"]) < 1e-9, "{v}");
    assert_eq!(v["control"], "continuous");
    let text = std::fs::read_to_string(&csv).unwrap();
    let header = text.lines().next().unwrap();
    assert!(header.ends_with(",theta_hat,omega_hat"), "{header}");
    // ω̂ follows ω on the nominal plant: column 2 (ω) against the last (ω̂).
    let worst = text
        .lines()
        .skip(1)
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (c[2] - c[c.len() - 1]).abs()
        })
        .fold(0.0, f64::max);
    // Measured 2.3e-5 rad/s of a 6.9 rad/s peak (integration tolerance, rtol 1e-9).
    assert!(worst < 1e-4, "max |ω̂ − ω| = {worst:e} rad/s");
    assert_bad_input(
        &["check", "--observer", "kalman"],
        "unknown observer kind `kalman`",
    );
}

/// The one-sided built-in through the CLI: checked (with what the missing bias costs),
/// generated, simulated on its default set-points (starting at the first one, inside the
/// range), and the scan, which starts at θ = 0 outside its range, refused with exit 2.
#[test]
fn one_sided_builtin_is_checked_generated_and_simulated() {
    let o = mirror(&["check", "--device", "one_sided"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("drive layout                  one-sided"),
        "{text}"
    );
    assert!(
        text.contains("what the missing bias costs   no θ ≤ 0 can be held"),
        "{text}"
    );
    let j = json(&["check", "--device", "one_sided", "--json"], 0);
    assert_eq!(j["drive_layout"]["one_sided"], true);
    assert_eq!(
        j["drive_layout"]["electrodes"].as_array().map(Vec::len),
        Some(1)
    );
    let r = json(&["check", "--json"], 0);
    assert_eq!(r["drive_layout"]["one_sided"], false);
    assert_eq!(r["drive_layout"]["electrodes"][1]["mirror_of"], "positive");
    assert_eq!(r["drive_layout"]["electrodes"][1]["voltage_v"], 200.0);
    let o = mirror(&["generate", "--device", "one_sided"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("pub mod one_sided"));
    for law in ["barrier_backstepping", "flatness_feedback"] {
        let s = simulate(&[
            "--device",
            "one_sided",
            "--scenario",
            "setpoint",
            "--law",
            law,
        ]);
        assert_eq!(s["stop_reason"], "completed", "{law}");
        assert_eq!(s["barrier_violated"], false, "{law}");
        let x0 = s["x0"][0].as_f64().expect("θ(0)");
        assert!(
            (x0 - 1.5f64.to_radians()).abs() < 1e-15,
            "{law}: starts at {x0}"
        );
        let e = s["max_tracking_error_rad"].as_f64().expect("error");
        assert!(e < 1e-10, "{law}: {e}");
    }
    let o = mirror(&["simulate", "--device", "one_sided", "--scenario", "scan"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("the scan runs from θ = 0, outside the operating range"));
    // The paper's scenarios start at the flat position too: refused before anything is written.
    let out = scratch("one_sided_paper").join("out");
    let o = mirror(&[
        "paper",
        "--device",
        "one_sided",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("the paper's scenarios start at θ = 0"));
    assert!(!out.exists(), "nothing is written");
}
