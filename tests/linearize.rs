//! The linearisation (`mirror::linearize`) against the model written by hand at θ* = 0, and
//! against finite differences of the nonlinear plant and law elsewhere.

use mirror::linearize::{linearize, operating_points, poles};
use mirror_codegen::{derive, parse_spec, Design, InterpretedDevice};
use mirror_runtime::{LoopController, Plant};
use mirror_symbolic::Evaluator;
use nalgebra::DMatrix;

fn design(name: &str) -> Design {
    let src = mirror::builtin::source(name).expect("a built-in");
    derive(&parse_spec(src).expect("parses")).expect("derives")
}

/// The rectangular plant at rest written by hand from the model: θ̇ = ω; J ω̇ = −kθ − bω +
/// ½C0(γ′(θ)V_ap² − γ′(−θ)V_B²); (Cp + C0γ)V̇_ap = (V_sp − V_ap)/R − C0γ′(θ)ω V_ap. At θ = 0,
/// ω = 0, V_ap = V_sp = V_B: the spring softened by C0γ″(0)V_B², the electrostatic gain
/// C0γ′(0)V_B of V_ap on the torque, the same coupling of ω into the amplifier, and the RC
/// pole 1/(R(Cp + C0γ(0))).
#[test]
fn open_loop_poles_at_rest_are_the_hand_written_model() {
    for name in ["rectangular", "parallel_plate", "partial_electrode"] {
        let d = design(name);
        let p = &d.params;
        let g = Evaluator::new(&d.family).eval_vec(&[0.0]);
        let (vb, c) = (p.v_bias, p.cp + p.c0 * g[0]);
        let a = DMatrix::from_row_slice(
            3,
            3,
            &[
                0.0,
                1.0,
                0.0,
                (-p.k + p.c0 * g[2] * vb * vb) / p.j,
                -p.b / p.j,
                p.c0 * g[1] * vb / p.j,
                0.0,
                -p.c0 * g[1] * vb / c,
                -1.0 / (p.r * c),
            ],
        );
        let dev = InterpretedDevice::new(&d);
        let lin = linearize(&dev, &dev, 0.0, vb).expect("linearises");
        let want = poles(&a);
        for (got, want) in lin.open_loop_poles.iter().zip(&want) {
            let rel = (got - want).norm() / want.norm();
            assert!(
                rel < 1e-9,
                "{name}: pole {got} against {want} (rel {rel:.1e})"
            );
        }
        // The hand-written B: only V̇_ap feels V_sp, through 1/(R(Cp + C0γ)).
        assert!(
            (lin.b[2] - 1.0 / (p.r * c)).abs() < 1e-12 * lin.b[2].abs(),
            "{name}"
        );
        assert_eq!((lin.b[0], lin.b[1]), (0.0, 0.0), "{name}");
        // The paper's law holds the flat position: every closed-loop pole is stable.
        assert!(
            lin.closed_loop_poles.iter().all(|z| z.re < 0.0),
            "{name}: {:?}",
            lin.closed_loop_poles
        );
    }
}

/// Central differences of f at x in each coordinate, relative step `h`.
fn fd(f: &dyn Fn(&[f64]) -> Vec<f64>, x: &[f64], h: f64) -> DMatrix<f64> {
    let n = f(x).len();
    DMatrix::from_fn(n, x.len(), |i, j| {
        let step = h * x[j].abs().max(1e-3);
        let (mut a, mut b) = (x.to_vec(), x.to_vec());
        a[j] += step;
        b[j] -= step;
        (f(&a)[i] - f(&b)[i]) / (2.0 * step)
    })
}

#[test]
fn plant_and_closed_loop_match_finite_differences_off_rest() {
    let d = design("rectangular");
    let dev = InterpretedDevice::new(&d);
    let points = operating_points(&d, 7);
    assert!(points.len() >= 7, "{points:?}");
    let mut checked = 0;
    for &(theta, vap) in points.iter().filter(|(t, _)| *t != 0.0).take(3) {
        let lin = linearize(&dev, &dev, theta, vap).expect("linearises");
        let vsp = lin.vsp;
        let plant = |x: &[f64]| dev.rhs(&[x[0], x[1], x[2]], vsp).to_vec();
        let a_fd = fd(&plant, &[theta, 0.0, vap], 1e-6);
        let yd = [theta, 0.0, 0.0, 0.0];
        let closed = |x: &[f64]| {
            let s = [x[0], x[1], x[2]];
            let u = dev.control(&[], &s, &yd).u;
            dev.rhs(&s, u + dev.bias()).to_vec()
        };
        let acl_fd = fd(&closed, &[theta, 0.0, vap], 1e-6);
        for (what, exact, approx) in [("A", &lin.a, &a_fd), ("A_cl", &lin.a_cl, &acl_fd)] {
            for i in 0..3 {
                let scale = (0..3).map(|j| exact[(i, j)].abs()).fold(0.0, f64::max);
                for j in 0..3 {
                    let e = (exact[(i, j)] - approx[(i, j)]).abs();
                    assert!(
                        e <= 1e-6 * scale,
                        "{what}[{i}][{j}] at θ = {theta:e}: {} against {} (FD)",
                        exact[(i, j)],
                        approx[(i, j)]
                    );
                }
            }
        }
        checked += 1;
    }
    assert_eq!(checked, 3);
}

#[test]
fn an_observer_law_is_linearised_at_its_equilibrium() {
    let src = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/no-std/rectangular_observer.toml"
    ))
    .expect("the observer spec");
    let d = derive(&parse_spec(&src).expect("parses")).expect("derives");
    let dev = InterpretedDevice::new(&d);
    let (theta, vap) = operating_points(&d, 3)[1];
    let lin = linearize(&dev, &dev, theta, vap).expect("linearises");
    assert_eq!(lin.xc.len(), dev.states());
    assert_eq!(lin.a_cl.nrows(), 3 + dev.states());
    // At the equilibrium the estimates are the state: θ̂ = θ*, ω̂ = 0.
    assert!(
        (lin.xc[0] - theta).abs() < 1e-9 * theta.abs().max(1e-3),
        "{:?}",
        lin.xc
    );
    assert!(lin.xc[1].abs() < 1e-6, "{:?}", lin.xc);
    assert!(
        lin.closed_loop_poles.iter().all(|z| z.re < 0.0),
        "{:?}",
        lin.closed_loop_poles
    );
}

/// The paper's law makes the error dynamics ż_i = −c_i z_i plus couplings that are
/// triangular at a held reference, so its closed loop linearises to the poles −c1, −c2, −c3
/// at every operating point, past pull-in too, where the open loop has an unstable pole.
#[test]
fn the_backstepping_loop_has_its_gains_as_poles_everywhere() {
    let d = design("rectangular");
    let dev = InterpretedDevice::new(&d);
    let mut c = d.gains.c.to_vec();
    c.sort_by(|a, b| b.total_cmp(a));
    let mut unstable_open = 0;
    for (theta, vap) in operating_points(&d, 13) {
        let lin = linearize(&dev, &dev, theta, vap).expect("linearises");
        for (z, ci) in lin.closed_loop_poles.iter().zip(&c) {
            assert!(
                (z.re + ci).abs() < 1e-9 * ci && z.im.abs() < 1e-9 * ci,
                "θ* = {theta:e}: pole {z} against −{ci:e}"
            );
        }
        unstable_open += usize::from(lin.open_loop_poles.iter().any(|z| z.re > 0.0));
    }
    // Past the pull-in angle (1.31°) the open loop has a pole in the right half-plane.
    assert!(unstable_open >= 5, "{unstable_open}");
}

/// The loop broken at the plant input: its return difference 1 + L(s) vanishes at the
/// closed loop's poles (the two are computed independently: L from A, B and the law's
/// partials, the poles from the closed loop's matrix), for a static law and an observer law.
#[test]
fn the_return_difference_vanishes_at_the_closed_loop_poles() {
    let observer = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/no-std/rectangular_observer.toml"
    ))
    .expect("the observer spec");
    for d in [
        design("rectangular"),
        derive(&parse_spec(&observer).unwrap()).unwrap(),
    ] {
        let dev = InterpretedDevice::new(&d);
        for (theta, vap) in operating_points(&d, 4) {
            let lin = linearize(&dev, &dev, theta, vap).expect("linearises");
            // A closed-loop pole that is also a pole of the plant or of the law's own state
            // block (a mode the loop does not move: an observer's, say) makes L infinite
            // rather than −1; the others are roots of 1 + L.
            let own: Vec<_> = poles(&lin.a).into_iter().chain(poles(&lin.h_c)).collect();
            let mut roots = 0;
            for z in &lin.closed_loop_poles {
                if own.iter().any(|p| (p - z).norm() < 1e-6 * z.norm()) {
                    continue;
                }
                roots += 1;
                let l = lin.loop_gain(*z);
                let one = (nalgebra::Complex::new(1.0, 0.0) + l).norm();
                assert!(
                    one < 1e-6 * l.norm().max(1.0),
                    "{}: θ* = {theta:e}: |1 + L| = {one:e} at the pole {z} (|L| = {:e})",
                    d.spec.name,
                    l.norm()
                );
            }
            assert!(roots >= 3, "{}: only {roots} poles checked", d.spec.name);
        }
    }
}

#[test]
fn margins_of_the_paper_law_at_rest() {
    let d = design("rectangular");
    let dev = InterpretedDevice::new(&d);
    let lin = linearize(&dev, &dev, 0.0, d.params.v_bias).expect("linearises");
    let m = mirror::linearize::margins(&lin, 1e1, 1e9, 2000);
    let wc = m.gain_crossover.expect("a gain crossover");
    let pm = m.phase_margin_deg.expect("a phase margin");
    assert!(pm > 0.0 && pm < 180.0, "{pm}");
    // At the crossover |L| = 1 to the bisection's precision.
    assert!((lin.loop_gain(nalgebra::Complex::new(0.0, wc)).norm() - 1.0).abs() < 1e-9);
    let dm = m.delay_margin.expect("a delay margin");
    assert!((dm - pm.to_radians() / wc).abs() < 1e-15 * dm.max(1.0));
    assert!(
        m.ms.is_finite() && m.ms > 0.0 && m.mt.is_finite(),
        "Ms {} Mt {}",
        m.ms,
        m.mt
    );
}

/// The adaptive law's estimates stand still wherever the errors vanish: at rest its closed
/// loop is near the paper's −c1, −c2, −c3 (within 1e-4) with one pole at 0 per estimate. The derivative of the
/// projection's |r| at r = 0 is a finite subgradient, so the gradient program is finite there.
#[test]
fn the_adaptive_law_is_linearised_with_its_estimates_at_rest() {
    let src = mirror::builtin::source("rectangular")
        .expect("a built-in")
        .replace(
            "sigma = [0.5, 0.5]",
            "sigma = [0.5, 0.5]\nlaw = \"adaptive_barrier\"",
        );
    let d = derive(&parse_spec(&src).expect("parses")).expect("derives");
    let dev = InterpretedDevice::new(&d);
    let lin = linearize(&dev, &dev, 0.0, d.params.v_bias).expect("linearises");
    let n_est = dev.states();
    assert_eq!(n_est, 6);
    let big = lin
        .closed_loop_poles
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    let zeros = lin
        .closed_loop_poles
        .iter()
        .filter(|z| z.norm() <= 1e-9 * big)
        .count();
    assert_eq!(zeros, n_est, "{:?}", lin.closed_loop_poles);
    let mut c = d.gains.c.to_vec();
    c.sort_by(|a, b| b.total_cmp(a));
    let moving: Vec<_> = lin
        .closed_loop_poles
        .iter()
        .filter(|z| z.norm() > 1e-9 * big)
        .collect();
    for (z, ci) in moving.iter().zip(&c) {
        assert!(
            (z.re + ci).abs() < 1e-4 * ci && z.im == 0.0,
            "{z} against −{ci:e}"
        );
    }
}

/// `mirror linearize --predict-rate` on the nominal plant, and `mirror robust` at 0.85× and
/// 1.15× the rate it predicts: the sampled loop loses tracking just below the prediction and
/// tracks just above, for the paper's law and the flatness baseline on two built-ins.
#[test]
fn the_predicted_lowest_rate_is_where_robust_stops_tracking() {
    let bin = env!("CARGO_BIN_EXE_mirror");
    let run = |args: &[&str]| -> serde_json::Value {
        let o = std::process::Command::new(bin)
            .args(args)
            .output()
            .expect("mirror runs");
        serde_json::from_slice(&o.stdout)
            .unwrap_or_else(|e| panic!("{args:?}: {e}: {}", String::from_utf8_lossy(&o.stderr)))
    };
    for device in ["rectangular", "parallel_plate"] {
        for law in ["barrier_backstepping", "flatness_feedback"] {
            let base = ["--device", device, "--law", law];
            let mut args = vec!["linearize", "--predict-rate", "--json"];
            args.extend(base);
            let rate = run(&args)["predicted_min_sample_rate_hz"]
                .as_f64()
                .unwrap_or_else(|| panic!("{device}/{law}: no predicted rate"));
            for (factor, tracks) in [(0.85, false), (1.15, true)] {
                let f = format!("{}", (rate * factor).round());
                let mut args = vec![
                    "robust",
                    "--samples",
                    "1",
                    "--k-tol",
                    "0",
                    "--c0-tol",
                    "0",
                    "--require-ok",
                    "0",
                    "--json",
                    "--sample-rate-hz",
                    &f,
                ];
                args.extend(base);
                let v = run(&args);
                assert_eq!(
                    v["fraction_tracking_ok"].as_f64() == Some(1.0),
                    tracks,
                    "{device}/{law}: predicted {rate:.4e} Hz, robust at {f} Hz: {}",
                    v["center"]
                );
            }
        }
    }
}

/// The linear plant's frequency response against the nonlinear plant: from rest at an
/// operating point, V_sp = V_sp* + δ·sin ωt with δ = 1e-3·V_sp*, integrated (RK4, steps of
/// at most 1 µs and 1/100 of a period) until the transient has decayed (3 ms, about 16 of
/// the mechanical time constants 1/(ζω_n)), then θ − θ* fitted with a·sin ωt + b·cos ωt + c
/// over two periods. |G(jω)| and its phase, G = C(jωI − A)⁻¹B with C = [1, 0, 0], match
/// within 1 % and 1° at ten frequencies from 1e3 to 3e5 rad/s, at two stable points.
#[test]
fn the_linear_plant_matches_a_small_sinusoid_through_the_nonlinear_plant() {
    use nalgebra::Complex;
    let d = design("rectangular");
    let dev = InterpretedDevice::new(&d);
    let mut st = Evaluator::new(&d.static_vap2);
    for theta in [0.0, 0.5f64.to_radians()] {
        let vap = st.eval_vec(&[theta])[0].sqrt();
        let lin = linearize(&dev, &dev, theta, vap).expect("linearises");
        // The plant alone at V_sp* = V_ap*: the amplifier holds V_ap at rest.
        let vsp0 = vap;
        let delta = 1e-3 * vsp0;
        for k in 0..10 {
            let w = 1e3 * 300f64.powf(k as f64 / 9.0);
            // G(jω) from the linearisation.
            let n = 3;
            let m = DMatrix::from_fn(n, n, |i, j| {
                let diag = if i == j {
                    Complex::new(0.0, w)
                } else {
                    Complex::new(0.0, 0.0)
                };
                diag - Complex::new(lin.a[(i, j)], 0.0)
            });
            let b = DMatrix::from_fn(n, 1, |i, _| Complex::new(lin.b[(i, 0)], 0.0));
            let x = m.lu().solve(&b).expect("jω is not a pole");
            let g = x[(0, 0)];
            // The nonlinear plant, from rest at the operating point.
            let period = std::f64::consts::TAU / w;
            let settle = 3e-3;
            let t_end = settle + 2.0 * period;
            let h = (1e-6f64).min(period / 100.0);
            let steps = (t_end / h).ceil() as u64;
            let (mut ss, mut sc, mut s1) = (Vec::new(), Vec::new(), Vec::new());
            let mut ys = Vec::new();
            let f = |t: f64, y: &[f64; 3]| dev.rhs(y, vsp0 + delta * (w * t).sin());
            let on = |t: f64, y: &[f64; 3]| {
                if t >= settle {
                    ss.push((w * t).sin());
                    sc.push((w * t).cos());
                    s1.push(1.0);
                    ys.push(y[0] - theta);
                }
            };
            mirror_runtime::integrate::rk4_integrate(f, 0.0, [theta, 0.0, vap], t_end, steps, on)
                .expect("the plant integrates");
            // Least squares θ − θ* = a sin + b cos + c.
            let rows = ys.len();
            let a_m = DMatrix::from_fn(rows, 3, |i, j| [ss[i], sc[i], s1[i]][j]);
            let y_v = DMatrix::from_fn(rows, 1, |i, _| ys[i]);
            let coef = (a_m.transpose() * &a_m)
                .lu()
                .solve(&(a_m.transpose() * y_v))
                .expect("the fit");
            let measured = Complex::new(coef[0], coef[1]) / delta;
            let mag_err = (measured.norm() / g.norm() - 1.0).abs();
            let phase_err = ((measured / g).arg()).to_degrees().abs();
            assert!(
                mag_err < 0.01 && phase_err < 1.0,
                "θ* = {theta:e}, ω = {w:.3e} rad/s: |G| {:.5e} vs {:.5e} ({:.2} %), phase off {phase_err:.3}°",
                measured.norm(),
                g.norm(),
                100.0 * mag_err
            );
        }
    }
}
