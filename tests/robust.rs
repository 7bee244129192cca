//! `mirror robust`: nominal runs match `mirror simulate`, the Monte Carlo is reproducible and
//! each sample can be re-run on its own, an amplifier limit breaks the set-point, bad options
//! exit 2. Short scenarios and few samples keep it quick.

use std::process::{Command, Output};

use mirror::codegen::{derive, parse_spec, InterpretedDevice};
use mirror::paper::{self, RunOptions, Scenario};
use mirror::robust::{self, perturbed_spec, NoisyController, Rng, SaturatedPlant, Settings};
use mirror::runtime::{simulate, NoObserver};
use serde_json::Value;

const RECT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/geometries/rectangular.toml");

/// A short set-point time line: 0 → 1° → 0 with 1 ms moves and 0.5 ms holds (3.5 ms).
const SHORT: [&str; 8] = [
    "--scenario",
    "setpoint",
    "--setpoints-deg",
    "1,0",
    "--move-ms",
    "1",
    "--hold-ms",
    "0.5",
];

fn short_scenario() -> Scenario {
    let deg = std::f64::consts::PI / 180.0;
    Scenario::setpoints("setpoint", &[1.0 * deg, 0.0], 1e-3, 0.5e-3).unwrap()
}

fn mirror(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mirror"))
        .args(args)
        .output()
        .expect("the mirror binary runs")
}

fn json(args: &[&str]) -> Value {
    let o = mirror(args);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "mirror {args:?}\nstdout: {out}\nstderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn arr(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap_or_else(|| panic!("not a number: {x}")))
        .collect()
}

fn robust_json(extra: &[&str]) -> Value {
    let mut args = vec!["robust"];
    args.extend_from_slice(&SHORT);
    args.extend_from_slice(extra);
    // These tests read the report whatever the fraction ok (its exit code is tested in
    // tests/cli.rs).
    args.extend_from_slice(&["--require-ok", "0", "--json"]);
    json(&args)
}

#[test]
fn nominal_matches_simulate() {
    let v = robust_json(&["--samples", "2", "--k-tol", "0", "--c0-tol", "0"]);
    assert_eq!(v["samples"], 2);
    assert_eq!(v["fraction_ok"].as_f64(), Some(1.0));
    assert_eq!(v["stop_reasons"]["completed"], 2);
    let mut sim = vec!["simulate", RECT];
    sim.extend_from_slice(&SHORT);
    sim.push("--json");
    let s = json(&sim);
    assert_eq!(s["backend"], "interpreted");
    // The nominal run of the paper runner (same options: pre-charged, 10 µs output grid).
    let spec = parse_spec(mirror::builtin::source("rectangular").unwrap()).unwrap();
    let d = derive(&spec).unwrap();
    let dev = InterpretedDevice::new(&d);
    let sc = short_scenario();
    let opts = RunOptions::new([d.params.theta_min, d.params.theta_max]);
    let (r, _) = paper::run_scenario(&dev, &sc, &opts).unwrap();
    let want = r.metrics.max_z_over_kappa;
    let got = arr(&v["worst_max_z_over_kappa"]);
    let center = arr(&v["center"]["max_z_over_kappa"]);
    for i in 0..3 {
        assert!(
            (got[i] - want[i]).abs() <= 1e-15 * want[i],
            "{got:?} vs {want:?}"
        );
        assert_eq!(got[i], center[i]);
    }
    // `mirror simulate` on the same file: its output grid is 10 × 1e-6 s, one rounding away
    // from 1e-5 s, which moves the z2 samples (z2 ≈ 1e-7 rad/s is integration noise here).
    let sim = arr(&s["max_z_over_kappa"]);
    // z1 and z3 agree to rounding (z3 ≈ 4e-10 V² is itself at noise level here).
    assert!((sim[0] - want[0]).abs() <= 1e-12 * want[0]);
    assert!((sim[2] - want[2]).abs() <= 1e-12 * want[2]);
    assert!((sim[1] - want[1]).abs() < 1e-2 * want[1]);
    let ss = v["worst_steady_state_error_rad"].as_f64().unwrap();
    assert!((0.0..1e-9).contains(&ss), "steady-state error {ss}");
    assert_eq!(v["settings"]["mode"], "continuous");
}

#[test]
fn monte_carlo_is_reproducible_and_rerunnable() {
    let args = ["--samples", "3", "--k-tol", "0.05", "--c0-tol", "0.05"];
    let mut a = args.to_vec();
    a.extend_from_slice(&["--seed", "7"]);
    let v1 = robust_json(&a);
    let v2 = robust_json(&a);
    assert_eq!(v1, v2, "same seed, same JSON");
    let mut b = args.to_vec();
    b.extend_from_slice(&["--seed", "8"]);
    let v3 = robust_json(&b);
    assert_ne!(v1["rows"], v3["rows"]);
    assert_ne!(v1["rows"][0]["factors"], v3["rows"][0]["factors"]);

    // The factors are the library's draws: uniform within ±5 % on k and C0, 1 elsewhere.
    let mut st = Settings::new(short_scenario(), 3);
    st.seed = 7;
    st.tol[0] = 0.05;
    st.tol[1] = 0.05;
    let rows = v1["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    for (i, row) in rows.iter().enumerate() {
        let f = st.sample_factors(i as u64);
        for (j, name) in robust::PARAMS.iter().enumerate() {
            let got = row["factors"][name].as_f64().unwrap();
            assert!((got - f[j]).abs() <= 1e-15, "sample {i} {name}");
        }
        assert!((0.95..=1.05).contains(&f[0]) && (0.95..=1.05).contains(&f[1]));
        assert_eq!(&f[2..], &[1.0; 4]);
    }

    // Re-run sample 1 directly: perturbed spec → derive → its plant, the nominal controller.
    let spec = parse_spec(mirror::builtin::source("rectangular").unwrap()).unwrap();
    let nominal = derive(&spec).unwrap();
    let f = st.sample_factors(1);
    let perturbed = derive(&perturbed_spec(&spec, &f).unwrap()).unwrap();
    assert!((perturbed.params.k / nominal.params.k - f[0]).abs() < 1e-15);
    assert!((perturbed.params.c0 / nominal.params.c0 - f[1]).abs() < 1e-14);
    assert_eq!(perturbed.params.j, nominal.params.j);
    let plant = InterpretedDevice::new(&perturbed);
    let ctrl = InterpretedDevice::new(&nominal);
    let sc = short_scenario();
    let theta = [nominal.params.theta_min, nominal.params.theta_max];
    let opts = st.run_options(theta).sim_options(&sc);
    let r = simulate(&plant, &ctrl, &sc.reference, &opts, &mut NoObserver).unwrap();
    let got = arr(&rows[1]["max_z_over_kappa"]);
    for (g, w) in got.iter().zip(r.metrics.max_z_over_kappa) {
        assert!((g - w).abs() <= 1e-14 * w.abs(), "{got:?} vs {w}");
    }
    assert_eq!(rows[1]["stop_reason"], r.stop_reason.as_str());
    // A 5 % plant error keeps the tracking bound with a wide margin...
    assert!(got[0] < 0.1, "|z1|/κ1 = {}", got[0]);
    assert_eq!(v1["fraction_tracking_ok"].as_f64(), Some(1.0));
    // ...but not the paper's tight κ2 = 1 rad/s, κ3 = 25 V² barriers.
    assert!(v1["fraction_ok"].as_f64().unwrap() < 1.0);
    assert!(v1["violations"]["z3"].as_u64().unwrap() >= 1);
}

#[test]
fn tight_amplifier_limit_breaks_the_setpoint() {
    let v = json(&[
        "robust",
        "--scenario",
        "setpoint",
        "--setpoints-deg",
        "2.5,0",
        "--move-ms",
        "2",
        "--hold-ms",
        "1",
        "--samples",
        "1",
        "--k-tol",
        "0",
        "--c0-tol",
        "0",
        "--vmax",
        "250",
        "--require-ok",
        "0",
        "--json",
    ]);
    assert_eq!(v["fraction_ok"].as_f64(), Some(0.0));
    assert_eq!(v["fraction_tracking_ok"].as_f64(), Some(0.0));
    let row = &v["rows"][0];
    assert_eq!(row["saturated"], true);
    let viol: Vec<&str> = row["violated"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert!(viol.contains(&"z1"), "violated {viol:?}");
    assert!(arr(&v["worst_max_z_over_kappa"])[0] >= 1.0);
    assert!(arr(&row["vsp_range_v"])[1] > 250.0);
    assert_eq!(v["settings"]["vmax_v"].as_f64(), Some(250.0));
}

#[test]
fn invalid_options_exit_2_with_one_line() {
    for bad in [
        &["--k-tol", "-0.1"][..],
        &["--c0-tol", "1.5"],
        &["--samples", "0"],
        &["--vmax", "0"],
        &["--noise-theta=-1e-6"],
        &["--sample-rate-hz", "-5"],
        &["--scale", "q=2"],
        &["--scale", "k=-1"],
        &["--setpoints-deg", "nan"],
        &["--threads", "0"],
        &["--device", "nonexistent"],
    ] {
        let mut args = vec!["robust"];
        args.extend_from_slice(bad);
        let o = mirror(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{bad:?}: {err}");
        assert!(err.starts_with("error:"), "{bad:?}: {err}");
        assert!(o.stdout.is_empty(), "{bad:?}");
    }
}

#[test]
fn noise_is_seeded_and_sampled() {
    let args = [
        "--samples",
        "1",
        "--k-tol",
        "0",
        "--c0-tol",
        "0",
        "--noise-theta",
        "1e-6",
        "--sample-rate-hz",
        "2e6",
    ];
    let v1 = robust_json(&args);
    let v2 = robust_json(&args);
    assert_eq!(v1, v2);
    assert_eq!(v1["settings"]["mode"], "sampled");
    assert_eq!(v1["settings"]["sample_rate_hz"].as_f64(), Some(2e6));
    // Noise moves the errors off the noise-free sampled run.
    let mut quiet = args.to_vec();
    quiet[7] = "0";
    let q = robust_json(&quiet);
    assert_ne!(
        v1["rows"][0]["max_z_over_kappa"],
        q["rows"][0]["max_z_over_kappa"]
    );
}

#[test]
fn wrappers_and_generator() {
    // xoshiro256** through splitmix64: deterministic, roughly standard normal.
    let mut a = Rng::new(42);
    let mut b = Rng::new(42);
    assert_eq!(a.next_u64(), b.next_u64());
    let n = 20_000;
    let xs: Vec<f64> = (0..n).map(|_| a.gauss()).collect();
    let mean = xs.iter().sum::<f64>() / n as f64;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
    assert!(
        mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
        "{mean} {var}"
    );

    // The amplifier limit clamps V_sp; zero noise is the plain controller.
    let spec = parse_spec(mirror::builtin::source("rectangular").unwrap()).unwrap();
    let d = derive(&spec).unwrap();
    let dev = InterpretedDevice::new(&d);
    use mirror::runtime::{Controller, LoopController, Plant};
    let x = [0.01, 0.0, 250.0];
    let sat = SaturatedPlant::new(&dev, 300.0);
    assert_eq!(sat.rhs(&x, 400.0), dev.rhs(&x, 300.0));
    assert_eq!(sat.rhs(&x, 280.0), dev.rhs(&x, 280.0));
    let yd = [0.01, 0.0, 0.0, 0.0];
    let quiet = NoisyController::new(&dev, [0.0; 3], 1);
    assert_eq!(
        quiet.control(&[], &x, &yd),
        Controller::control(&dev, &x, &yd)
    );
    let noisy = NoisyController::new(&dev, [1e-5, 0.0, 0.0], 1);
    let o = noisy.control(&[], &x, &yd);
    assert_eq!(
        o.z,
        Controller::control(&dev, &x, &yd).z,
        "z is the true error"
    );
    assert_ne!(o.u, Controller::control(&dev, &x, &yd).u);
}

/// Output feedback under sensor noise: θ and V_ap measured (ω from an observer), θ noise
/// σ = 1e-7 rad and V_ap noise 0.01 V, sampled at 1 MHz, on the four paper scenarios. The
/// flatness law with either observer tracks every sample and keeps |z1| ≤ κ1/2 (measured
/// with 8 samples: worst |z1|/κ1 0.014 with the extended-state observer, 0.007 high-gain).
#[test]
fn output_feedback_tracks_the_paper_scenarios_under_sensor_noise() {
    let scenarios: [&[&str]; 4] = [
        &["--scenario", "scan", "--period-ms", "20"],
        &["--scenario", "scan", "--period-ms", "5"],
        &["--scenario", "setpoint", "--setpoints-deg", "2.5,0"],
        &["--scenario", "setpoint", "--setpoints-deg", "0.5,0"],
    ];
    for observer in ["extended_state", "high_gain"] {
        for sc in scenarios {
            let mut args = vec![
                "robust",
                "--law",
                "flatness_feedback",
                "--observer",
                observer,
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
            args.extend_from_slice(sc);
            let v = json(&args);
            assert_eq!(
                v["fraction_tracking_ok"].as_f64(),
                Some(1.0),
                "{observer} {sc:?}: {v}"
            );
            let z = arr(&v["worst_max_z_over_kappa"]);
            assert!(z[0] <= 0.5, "{observer} {sc:?}: |z1|/κ1 = {}", z[0]);
        }
    }
}

/// #15's firmware target: a design `mirror tune` once chose at 100 kHz (`flatness_feedback`
/// at 3 kHz, extended-state observer at 9 kHz, θ and V_ap measured, the rate declared so
/// that u carries the zero-order-hold correction of the drive), under ±10 % in k and C0 with
/// θ noise 1e-7 rad and V_ap noise 0.01 V. Its random draws all track with |z1| ≤ κ1/2
/// (here the first 4: 0.34), which is what tune saw; the corner k × 0.9, C0 × 1.1 overshoots
/// the 2.5° hold by κ1 and leaves the range. Only the corners find it.
#[test]
fn the_tuned_100_khz_design_tracks_its_draws_but_not_a_corner() {
    // `[controller]` is the built-in's last table: its keys, then the new tables, follow σ.
    let src = include_str!("../geometries/rectangular.toml").replace(
        "sigma = [0.5, 0.5]",
        "sigma = [0.5, 0.5]\nlaw = \"flatness_feedback\"\nbandwidth_hz = 3000.0\nsample_rate_hz = 1e5\n\n\
         [measurement]\nstates = [\"theta\", \"vap\"]\n\n[observer]\nkind = \"extended_state\"\nbandwidth_hz = 9000.0",
    );
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("tuned_100khz.toml");
    std::fs::write(&path, src).expect("write the spec");
    let v = json(&[
        "robust",
        path.to_str().expect("utf-8 path"),
        "--samples",
        "4",
        "--k-tol",
        "0.1",
        "--c0-tol",
        "0.1",
        "--noise-theta",
        "1e-7",
        "--noise-vap",
        "0.01",
        "--require-ok",
        "0",
        "--json",
    ]);
    assert_eq!(v["settings"]["sample_rate_hz"].as_f64(), Some(1e5), "{v}");
    let draws = v["rows"].as_array().expect("rows");
    assert_eq!(draws.len(), 4);
    for r in draws {
        assert_eq!(r["tracking_ok"], true, "{r}");
        assert!(arr(&r["max_z_over_kappa"])[0] <= 0.5, "{r}");
    }
    let corners = v["corner_rows"].as_array().expect("corner rows");
    assert_eq!(corners.len(), 4);
    for c in corners {
        let bad = c["corner"] == "k−, c0+";
        assert_eq!(c["tracking_ok"], !bad, "{c}");
        if bad {
            assert_eq!(c["stop_reason"], "theta_out_of_range", "{c}");
        }
    }
    assert_eq!(v["fraction_tracking_ok"].as_f64(), Some(7.0 / 8.0), "{v}");
}

/// `[measurement]` noise keys: `mirror robust` adds the declared noise by default (and a
/// flag overrides it); noise on an unmeasured ω is refused at its key.
#[test]
fn declared_sensor_noise_is_robust_s_default() {
    let base = include_str!("../geometries/rectangular.toml").replace(
        "sigma = [0.5, 0.5]",
        "sigma = [0.5, 0.5]\nlaw = \"flatness_feedback\"\n\n[measurement]\nstates = [\"theta\", \"vap\"]\n\
         noise_theta = 1e-7\nnoise_vap = 0.01\n\n[observer]\nkind = \"extended_state\"",
    );
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join("declared_noise.toml");
    std::fs::write(&path, &base).expect("write the spec");
    let p = path.to_str().expect("utf-8 path");
    let common = [
        "--samples",
        "1",
        "--k-tol",
        "0",
        "--c0-tol",
        "0",
        "--require-ok",
        "0",
    ];
    let mut args = vec!["robust", p];
    args.extend_from_slice(&common);
    args.push("--json");
    let v = json(&args);
    let noise = &v["settings"]["noise"];
    assert_eq!(noise["theta_rad"].as_f64(), Some(1e-7), "{v}");
    assert_eq!(noise["vap_v"].as_f64(), Some(0.01), "{v}");
    // Noise needs sampled control: 1 MHz by default, as for the flags.
    assert_eq!(v["settings"]["sample_rate_hz"].as_f64(), Some(1e6), "{v}");
    let mut args = vec!["robust", p, "--noise-theta", "0"];
    args.extend_from_slice(&common);
    args.push("--json");
    let v = json(&args);
    assert_eq!(
        v["settings"]["noise"]["theta_rad"].as_f64(),
        Some(0.0),
        "{v}"
    );
    assert_eq!(v["settings"]["noise"]["vap_v"].as_f64(), Some(0.01), "{v}");
    // ω is not measured: its noise is an error at the key.
    let bad = dir.join("omega_noise.toml");
    std::fs::write(
        &bad,
        base.replace("noise_vap = 0.01", "noise_vap = 0.01\nnoise_omega = 0.1"),
    )
    .expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_mirror"))
        .args(["check", bad.to_str().expect("utf-8")])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("measurement.noise_omega"), "{err}");
    assert!(err.contains("not measured"), "{err}");
}

/// Boxes are boxes: every corner of the tolerance box runs before the draws, each at
/// scale·(1 ± tol) on its axes, and counts in the fractions; `--no-corners` skips them.
/// Each hold of the set-points has its own steady-state error: at ±10 % in k and C0 the
/// paper's law holds 2.5° with a quasi-static error far above the final 0° hold's.
#[test]
fn corners_run_first_and_every_hold_has_its_error() {
    let args = [
        "robust",
        "--samples",
        "2",
        "--k-tol",
        "0.1",
        "--c0-tol",
        "0.05",
        "--require-ok",
        "0",
        "--json",
    ];
    let v = json(&args);
    assert_eq!(v["samples"], 2);
    assert_eq!(v["corners"], 4);
    let corners = v["corner_rows"].as_array().expect("corner rows");
    let labels: Vec<&str> = corners
        .iter()
        .map(|c| c["corner"].as_str().unwrap())
        .collect();
    assert_eq!(labels, ["k−, c0−", "k+, c0−", "k−, c0+", "k+, c0+"]);
    for c in corners {
        let label = c["corner"].as_str().unwrap();
        let k = if label.starts_with("k+") { 1.1 } else { 0.9 };
        let c0 = if label.ends_with("c0+") { 1.05 } else { 0.95 };
        assert!((f(&c["factors"]["k"]) - k).abs() < 1e-15, "{c}");
        assert!((f(&c["factors"]["c0"]) - c0).abs() < 1e-15, "{c}");
        assert_eq!(f(&c["factors"]["zeta"]), 1.0);
        assert!(c["index"].is_null());
    }
    // The fractions count the corners: 6 judged runs, so multiples of 1/6.
    let frac = f(&v["fraction_tracking_ok"]) * 6.0;
    assert!((frac - frac.round()).abs() < 1e-12, "{v}");
    // Holds at 0° (start), 2.5° and 0° (end), pooled by angle.
    let holds = v["worst_hold_errors"].as_array().expect("hold errors");
    let angles: Vec<f64> = holds.iter().map(|h| f(&h["angle_deg"])).collect();
    assert_eq!(angles, [0.0, 2.5]);
    let at = |deg: f64| {
        holds
            .iter()
            .find(|h| f(&h["angle_deg"]) == deg)
            .map(|h| f(&h["worst_mean_abs_error_rad"]))
            .unwrap()
    };
    assert!(at(2.5) > 1e-5, "the 2.5° hold: {}", at(2.5));
    assert!(at(2.5) > 1e3 * f(&v["worst_steady_state_error_rad"]), "{v}");
    let no = json(&[&args[..], &["--no-corners"]].concat());
    assert_eq!(no["corners"], 0);
    assert_eq!(
        no["rows"], v["rows"],
        "the draws do not depend on the corners"
    );
}
