//! Simulation snapshots a control engineer can review: every built-in device under every law,
//! on the 5 ms scan (Fig. 6) and the 2.5° → 0 set-point (Fig. 7): the run's metrics and a
//! trace decimated to 50 points, rounded as [`SIG`] and [`resolution`] state, so that a
//! platform's libm (last-bit differences, which integration amplifies) cannot flip a digit.
//! `rounding_survives_a_perturbed_run` holds the rounding to that: a run with k perturbed by
//! 1e-12 relative gives the same text (under the adaptive law, u may move by one unit of
//! its last printed digit, see [`U_RESOLUTION_WITH_STATES`]).

use std::fmt::Write;

use mirror::paper::{paper_scenarios, run_scenario, RunOptions, Scenario};
use mirror_codegen::{builtin_devices, derive, laws, parse_spec, InterpretedDevice};
use mirror_runtime::reference::{DEFAULT_HOLD, DEFAULT_MOVE};

/// Significant digits of every printed value.
const SIG: i32 = 4;

/// Points of the decimated trace.
const POINTS: usize = 50;

/// The absolute resolution of a signal: below it a value is integration noise and prints as
/// 0, and no digit finer than it is printed. Tied to the integrator's absolute tolerances
/// (DP45 atol 1e-10 rad, 1e-6 rad/s, 1e-6 V, see `tests/figures.rs`'s `floor`), times 100
/// (voltages times 1000: u at a hold has 1e-4 V of noise).
fn resolution(signal: &str) -> f64 {
    match signal {
        "theta" | "error" => 1e-8,
        "omega" => 1e-4,
        "vap" | "u" => 1e-3,
        "z1/κ1" => 1e-8 / 0.0035,
        "z2/κ2" => 1e-4,
        "z3/κ3" => 1e-4 * 2.0 * 350.0 / 25.0,
        "t" => 1e-7,
        _ => 0.0,
    }
}

/// The resolution of u under a law with internal states (estimates, an observer): the
/// states are integrated to the simulator's relative tolerance on their own scale, and the
/// adaptive law's 1e7 rad/s adaptation loops turn that into about 1e-2 V of noise on u
/// (measured: a 1e-12 change of k moves u at 86 V by 0.01 V, and at 0.1 V resolution two
/// of the 200 printed u flip), so u is printed to 1 V, 100× above that noise.
const U_RESOLUTION_WITH_STATES: f64 = 1.0;

/// A noise-level measure (a tracking error, |z_i|/κ_i): `< res` below its floor, else as
/// [`round`].
fn bound(x: f64, res: f64) -> String {
    if x.abs() < res {
        format!("< {res:.0e}")
    } else {
        round(x, res)
    }
}

/// `x` to [`SIG`] significant digits, no finer than `res`; 0 below it (integration noise).
fn round(x: f64, res: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x.abs() < res {
        return "0".into();
    }
    let e = x.abs().log10().floor() as i32;
    let finest = if res > 0.0 {
        (res.log10() - 1e-9).ceil() as i32
    } else {
        e - SIG + 1
    };
    let digits = (e - finest + 1).clamp(1, SIG);
    format!("{:.*e}", (digits - 1) as usize, x)
}

/// The snapshot text of one run, and whether u is printed at [`U_RESOLUTION_WITH_STATES`].
fn run_text(
    spec_src: &str,
    law: &'static str,
    scenario: &Scenario,
    k_scale: f64,
) -> (String, bool) {
    let mut spec = parse_spec(spec_src).expect("spec");
    spec.controller.law = law;
    spec.mechanics.k *= k_scale;
    let d = derive(&spec).expect("design");
    let dev = InterpretedDevice::new(&d);
    let range = [d.params.theta_min, d.params.theta_max];
    let (r, trace) = run_scenario(&dev, scenario, &RunOptions::new(range)).expect("runs");
    let m = &r.metrics;
    let coarse_u = !d.controller_states.is_empty();
    let u_res = if coarse_u {
        U_RESOLUTION_WITH_STATES
    } else {
        resolution("u")
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} under {law}, {}: {} significant digits, noise floors θ {:.0e} rad, ω {:.0e} rad/s, V {:.0e} V",
        spec.name,
        scenario.name,
        SIG,
        resolution("theta"),
        resolution("omega"),
        resolution("u")
    );
    if u_res != resolution("u") {
        s.pop();
        let _ = writeln!(s, ", u {u_res:.0e} V (a law with internal states)");
    }
    let _ = writeln!(s, "stop reason {}", r.stop_reason.as_str());
    let _ = writeln!(s, "t_final_s {}", round(r.t_final, resolution("t")));
    // Integrator work, to two significant digits: an adaptive step sequence moves by a step
    // under a last-ulp change of the right-hand side (a platform's libm, a reordered sum).
    let _ = writeln!(s, "accepted_steps ≈ {:.1e}", m.stats.accepted as f64);
    let _ = writeln!(
        s,
        "max_abs_error_rad {}",
        bound(m.max_abs_error, resolution("error"))
    );
    for (name, range, res) in [
        ("theta_rad", &m.theta, resolution("theta")),
        ("omega_rad_s", &m.omega, resolution("omega")),
        ("vap_v", &m.vap, resolution("vap")),
        ("u_v", &m.u, u_res),
    ] {
        let _ = writeln!(
            s,
            "{name} [{}, {}]",
            round(range.min, res),
            round(range.max, res)
        );
    }
    let zk: Vec<String> = (0..3)
        .map(|i| {
            let name = format!("z{}/κ{}", i + 1, i + 1);
            format!("{name} {}", bound(m.max_z_over_kappa[i], resolution(&name)))
        })
        .collect();
    let _ = writeln!(s, "max {}", zk.join(", "));
    let _ = writeln!(s, "barrier_violated {}", m.barrier_violated);
    let _ = writeln!(s, "trace: t_s theta_rad omega_rad_s vap_v u_v");
    let n = trace.samples.len();
    let step = (n / POINTS).max(1);
    for sm in trace.samples.iter().step_by(step).take(POINTS) {
        let _ = writeln!(
            s,
            "{} {} {} {} {}",
            round(sm.t, resolution("t")),
            round(sm.theta, resolution("theta")),
            round(sm.omega, resolution("omega")),
            round(sm.vap, resolution("vap")),
            round(sm.u, u_res)
        );
    }
    (s, coarse_u)
}

/// The scan (5 ms) and set-point (2.5° → 0) scenarios; for a device whose range excludes
/// θ = 0 (one-sided), where both start, set-points 1.5° → 2.25° → 1.5° (what `mirror
/// simulate --scenario setpoint` runs by default on the one-sided built-in).
fn scenarios(src: &str) -> Vec<Scenario> {
    let spec = parse_spec(src).expect("spec");
    if spec.operation.theta_min > 0.0 {
        let deg = std::f64::consts::PI / 180.0;
        let sp = Scenario::setpoints_from(
            "setpoint_1p5_2p25deg",
            1.5 * deg,
            &[2.25 * deg, 1.5 * deg],
            DEFAULT_MOVE,
            DEFAULT_HOLD,
        )
        .expect("fits");
        return vec![sp];
    }
    paper_scenarios()
        .into_iter()
        .filter(|s| s.name == "fig6_scan_5ms" || s.name == "fig7_setpoint_2p5deg")
        .collect()
}

#[test]
fn simulations_of_every_builtin_and_law() {
    for (name, src) in builtin_devices() {
        for law in laws() {
            for sc in scenarios(src) {
                let (text, _) = run_text(src, law.name(), &sc, 1.0);
                insta::assert_snapshot!(format!("sim_{name}_{}_{}", law.name(), sc.name), text);
            }
        }
    }
}

#[test]
fn rounding_survives_a_perturbed_run() {
    // The rounding rules do not depend on the device: the built-in device under every law
    // (the full set would double the suite's simulation time for no more coverage).
    for (_, src) in builtin_devices().iter().take(1) {
        for law in laws() {
            for sc in scenarios(src) {
                let (a, coarse_u) = run_text(src, law.name(), &sc, 1.0);
                let (b, _) = run_text(src, law.name(), &sc, 1.0 + 1e-12);
                if !coarse_u {
                    assert_eq!(a, b, "a perturbation of 1e-12 in k flips a digit");
                    continue;
                }
                // u of a law with states (see `U_RESOLUTION_WITH_STATES`): its noise is 1 % of
                // the printed resolution, so a value next to a rounding boundary may move by
                // one unit of its last digit; everything else must not move at all.
                for (la, lb) in a.lines().zip(b.lines()) {
                    if la == lb {
                        continue;
                    }
                    let (fa, fb): (Vec<&str>, Vec<&str>) =
                        (la.split(' ').collect(), lb.split(' ').collect());
                    assert_eq!(fa[..fa.len() - 1], fb[..fb.len() - 1], "{la} | {lb}");
                    let (ua, ub): (f64, f64) = (
                        fa[fa.len() - 1].parse().expect("u"),
                        fb[fb.len() - 1].parse().expect("u"),
                    );
                    assert!(
                        (ua - ub).abs() <= 1.0 + 1e-9,
                        "u moves by more than its last digit: {la} | {lb}"
                    );
                }
            }
        }
    }
}

#[test]
fn rounding_rules() {
    assert_eq!(round(341.7123, 1e-4), "3.417e2");
    assert_eq!(round(-0.0123456, 1e-4), "-1.23e-2");
    assert_eq!(round(3e-13, 1e-8), "0");
    assert_eq!(bound(3e-13, 1e-8), "< 1e-8");
    assert_eq!(bound(0.25, 1e-4), "2.500e-1");
    assert_eq!(round(0.0, 1e-8), "0");
    assert_eq!(round(2.5e-5, 1e-8), "2.500e-5");
}
