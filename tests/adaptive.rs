//! The `adaptive_barrier` law: its Lyapunov function never increases along the closed loop
//! with the true parameters off by ±10 % and ±30 % (evaluated with the true parameter
//! errors, which the test knows), its estimates stay in their projection boxes, with an
//! exact model it tracks within 2× of the paper's law and its estimates stay put, and the
//! ±10 % k/C0 Monte Carlo keeps every barrier (fraction ok ≥ 0.95) on the set-point and scan
//! scenarios where the paper's law keeps none.

use mirror::codegen::law::{estimates, internal_gains, parameter_box, ESTIMATES};
use mirror::codegen::{derive, parse_spec, Design, InterpretedDevice};
use mirror::paper::{paper_scenarios, RunOptions, Scenario};
use mirror::robust::{self, perturbed_spec, Settings};
use mirror::runtime::{simulate_loop, Observer, Sample};

const PP: &str = include_str!("../geometries/parallel_plate.toml");

/// The parallel-plate built-in with `law = "adaptive_barrier"` (default box and gains).
fn adaptive_spec() -> String {
    PP.replace(
        "sigma = [0.5, 0.5]",
        "sigma = [0.5, 0.5]\nlaw = \"adaptive_barrier\"",
    )
}

fn design(src: &str) -> Design {
    let spec = parse_spec(src).expect("spec parses");
    derive(&spec).expect("design derives")
}

/// 0 → 1° → 0 with 1 ms moves and 0.5 ms holds (3.5 ms): short enough for a debug build.
fn short() -> Scenario {
    Scenario::setpoints("short", &[1f64.to_radians(), 0.0], 1e-3, 0.5e-3).unwrap()
}

#[derive(Default)]
struct Trace {
    s: Vec<Sample>,
    xc: Vec<Vec<f64>>,
}

impl Observer for Trace {
    fn on_sample(&mut self, s: &Sample) {
        self.s.push(*s);
    }
    fn on_controller_state(&mut self, _t: f64, xc: &[f64]) {
        self.xc.push(xc.to_vec());
    }
}

/// Runs the nominal controller of `nominal` on the plant scaled by `factors`
/// ([k, c0, cp, r, zeta, d]) through `scenario`.
fn run(nominal: &Design, factors: [f64; 6], scenario: &Scenario) -> (Trace, Design) {
    let spec = perturbed_spec(&nominal.spec, &factors).unwrap();
    let plant_design = derive(&spec).unwrap();
    let plant = InterpretedDevice::new(&plant_design);
    let ctrl = InterpretedDevice::new(nominal);
    let p = &nominal.params;
    let opts = RunOptions::new([p.theta_min, p.theta_max]).sim_options(scenario);
    let mut tr = Trace::default();
    let r = simulate_loop(&plant, &ctrl, &scenario.reference, &opts, &mut tr).unwrap();
    assert_eq!(
        r.stop_reason,
        mirror::runtime::StopReason::Completed,
        "{factors:?}"
    );
    assert!(tr.xc.is_empty() || tr.s.len() == tr.xc.len());
    (tr, plant_design)
}

/// V = k1·BLF1 + k2·a·BLF2 + k3·BLF3 + ½Σ(x_i − x̂_i)²/Γ_i with the true parameters of
/// `truth`, along the trace.
fn lyapunov(nominal: &Design, truth: &Design, tr: &Trace) -> Vec<f64> {
    let p = &nominal.params;
    let t = &truth.params;
    let bx = parameter_box(&nominal.spec, p).unwrap();
    let est = estimates(p, &bx);
    let gam = internal_gains(p, nominal.gains.c, [1e7; 3], nominal.g2_abs_max);
    let truth_x = [
        t.j / t.c0,
        t.k / t.c0,
        t.b / t.c0,
        t.c0 / t.j,
        t.k / t.j,
        t.b / t.j,
    ];
    let blf = |z: f64, k: f64| 0.5 * (k * k / (k * k - z * z)).ln();
    tr.s.iter()
        .zip(&tr.xc)
        .map(|(s, xc)| {
            let mut v = p.kk[0] * blf(s.z1, p.kappa[0])
                + p.kk[1] * (t.j / t.c0) * blf(s.z2, p.kappa[1])
                + p.kk[2] * blf(s.z3, p.kappa[2]);
            for i in 0..6 {
                let e = truth_x[i] / est[i].scale - xc[i];
                v += 0.5 * e * e / gam[i];
            }
            v
        })
        .collect()
}

#[test]
fn lyapunov_never_increases_with_wrong_parameters() {
    let nominal = design(&adaptive_spec());
    for factors in [
        [1.1, 0.9, 1.0, 1.0, 1.0, 1.0],
        [0.9, 1.1, 1.0, 1.0, 1.1, 1.0],
        [1.3, 0.7, 1.0, 1.0, 0.7, 1.0],
        [0.7, 1.3, 1.0, 1.0, 1.3, 1.0],
    ] {
        let (tr, truth) = run(&nominal, factors, &short());
        let v = lyapunov(&nominal, &truth, &tr);
        assert!(v[0] > 0.0 && v.iter().all(|x| x.is_finite()), "{factors:?}");
        // Integration noise: relative 1e-6 of V(0) per output interval.
        let mut worst = 0.0f64;
        for w in v.windows(2) {
            worst = worst.max((w[1] - w[0]) / v[0]);
        }
        assert!(
            worst <= 1e-6,
            "{factors:?}: V increased by {worst:e}·V(0) in one output interval (V(0) = {:e}, V(end) = {:e})",
            v[0],
            v[v.len() - 1]
        );
        assert!(v[v.len() - 1] < v[0], "{factors:?}: V did not decrease");
    }
}

#[test]
fn estimates_stay_in_their_boxes() {
    let nominal = design(&adaptive_spec());
    let p = &nominal.params;
    let est = estimates(p, &parameter_box(&nominal.spec, p).unwrap());
    for factors in [
        [1.29, 0.71, 1.0, 1.0, 1.29, 1.0],
        [0.71, 1.29, 1.0, 1.0, 0.71, 1.0],
    ] {
        let (tr, _) = run(&nominal, factors, &short());
        for (i, e) in est.iter().enumerate() {
            let [lo, hi] = e.relative();
            let (mn, mx) = tr
                .xc
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |a, x| {
                    (a.0.min(x[i]), a.1.max(x[i]))
                });
            // The projection stops an estimate at lo − δ or hi + δ in continuous time; the
            // integrator's steps (the update is fast) may pass it by a little.
            let slack = 1.1 * e.layer;
            assert!(
                mn >= lo - slack && mx <= hi + slack,
                "{} left [{lo}, {hi}] ± {}: [{mn}, {mx}]",
                ESTIMATES[i].0,
                e.layer
            );
        }
    }
}

#[test]
fn exact_model_tracks_like_the_paper_and_estimates_stay_put() {
    let adaptive = design(&adaptive_spec());
    let paper = design(PP);
    let sc = short();
    let (tr, _) = run(&adaptive, [1.0; 6], &sc);
    let (tp, _) = run(&paper, [1.0; 6], &sc);
    let max = |t: &Trace| t.s.iter().map(|s| s.z1.abs()).fold(0.0, f64::max);
    let (ma, mp) = (max(&tr), max(&tp));
    assert!(
        ma <= 2.0 * mp,
        "adaptive max |z1| {ma:e} > 2 × paper {mp:e}"
    );
    let drift = tr
        .xc
        .iter()
        .flat_map(|x| x.iter().map(|v| (v - 1.0).abs()))
        .fold(0.0, f64::max);
    assert!(
        drift < 1e-5,
        "estimates drifted by {drift:e} with an exact model"
    );
}

/// ±10 % uniform in k and C0, 8 samples, seed 1, on one scenario: the fraction of samples
/// that keep all three barriers and the range, and the worst steady-state error at the hold.
fn ten_percent(scenario: Scenario) -> (f64, Option<f64>) {
    let nominal = design(&adaptive_spec());
    let mut s = Settings::new(scenario, 8);
    s.tol[0] = 0.1;
    s.tol[1] = 0.1;
    s.threads = 2;
    let r = robust::run(&nominal, &s, &|_, _| {}).unwrap();
    (r.fraction_ok(), r.worst_steady_state_error())
}

#[test]
fn ten_percent_keeps_the_barriers_on_the_setpoint() {
    let sc = paper_scenarios().remove(2);
    assert_eq!(sc.name, "fig7_setpoint_2p5deg");
    let (f, steady) = ten_percent(sc);
    assert!(f >= 0.95, "fraction ok {f}");
    let e = steady.expect("a hold");
    assert!(e <= 1e-6, "steady-state error at the 2.5° hold {e:e} rad");
}

#[test]
fn ten_percent_keeps_the_barriers_on_the_scan() {
    let sc = paper_scenarios().remove(0);
    let (f, _) = ten_percent(sc);
    assert!(f >= 0.95, "fraction ok {f}");
}
