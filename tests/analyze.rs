//! Static analyses (`mirror::analyze`), checked by independent means: grid searches, finite
//! differences, torque balances, the symbolic static program, a hand-written γ, and Degani's
//! normalised pull-in angle.

use mirror::analyze::{analyze, analyze_design, write_csv, Analysis, BiasSweep, StaticParams};
use mirror_codegen::{builtin_devices, derive, parse_spec, Design, InterpretedDevice};
use mirror_symbolic::Evaluator;
use serde_json::Value;

fn design(name: &str) -> Design {
    let (_, src) = builtin_devices()
        .iter()
        .find(|(n, _)| *n == name)
        .expect("built-in device");
    let spec = parse_spec(src).expect("spec parses");
    derive(&spec).unwrap_or_else(|e| panic!("{name}: {e:?}"))
}

/// The interpreted family, single-threaded (independent of the analysis' evaluator pool).
fn family_of(d: &Design) -> impl Fn(f64) -> [f64; 4] {
    let dev = InterpretedDevice::new(d);
    move |t| dev.gamma_family(t)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(f64::MIN_POSITIVE)
}

/// A small sweep to keep the tests quick.
fn small_sweep() -> BiasSweep {
    BiasSweep {
        from: 0.0,
        to: 300.0,
        steps: 7,
    }
}

#[test]
fn pull_in_is_the_maximum_of_the_one_electrode_curve() {
    for (name, _) in builtin_devices() {
        let d = design(name);
        let a = analyze_design(&d, &small_sweep());
        let pi = a.pull_in.expect("pull-in exists");
        let fam = family_of(&d);
        let (k, c0) = (d.params.k, d.params.c0);
        let touch = a.touch_angle_rad.expect("touch angle");
        // Independent: a dense grid search of V(θ) = √(2kθ/(C0γ′(θ))) over (0, θ_touch).
        let n = 200_000;
        let (mut best_v, mut best_t) = (0.0f64, 0.0);
        for i in 1..n {
            let t = touch * i as f64 / n as f64;
            let v = (2.0 * k * t / (c0 * fam(t)[1])).sqrt();
            if v > best_v {
                best_v = v;
                best_t = t;
            }
        }
        println!(
            "{name}: pull-in {:.6}° {:.4} V (grid {:.6}° {:.4} V), θ/θ_touch = {:.5}",
            pi.angle_rad.to_degrees(),
            pi.voltage_v,
            best_t.to_degrees(),
            best_v,
            pi.normalized_angle.unwrap()
        );
        assert!(rel(pi.voltage_v, best_v) < 1e-6, "{name}");
        assert!(
            pi.voltage_v >= best_v * (1.0 - 1e-12),
            "{name}: solver below grid max"
        );
        assert!((pi.angle_rad - best_t).abs() < 3.0 * touch / n as f64 + 1e-9 * touch);
        assert!(rel(pi.normalized_angle.unwrap(), pi.angle_rad / touch) < 1e-15);
    }
}

#[test]
fn parallel_plate_pull_in_matches_degani() {
    // Degani et al. (1998): a full electrode (β = 1) pulls in at 0.4404 of the touch angle.
    // Our γ uses sin θ instead of θ, a 1e-4-level difference at these angles.
    let a = analyze_design(&design("parallel_plate"), &small_sweep());
    let n = a.pull_in.unwrap().normalized_angle.unwrap();
    assert!((n - 0.4404).abs() < 1e-3, "{n}");
    // The touch angle is asin(d/L).
    let touch = (12e-6f64 / 230e-6).asin();
    assert!(rel(a.touch_angle_rad.unwrap(), touch) < 1e-12);
}

#[test]
fn rectangular_pull_in_is_plausible() {
    let a = analyze_design(&design("rectangular"), &small_sweep());
    let pi = a.pull_in.unwrap();
    let deg = pi.angle_rad.to_degrees();
    println!(
        "rectangular: pull-in {deg:.4}°, {:.2} V (paper: measured ~1°, ~280 V)",
        pi.voltage_v
    );
    assert!((0.5..2.5).contains(&deg), "{deg}");
    assert!((100.0..500.0).contains(&pi.voltage_v), "{}", pi.voltage_v);
}

#[test]
fn interpreted_family_matches_direct_f64() {
    let d = design("rectangular");
    let fam = family_of(&d);
    let (l_m, l_e, gap) = (230e-6f64, 40e-6f64, 12e-6f64);
    let g =
        |t: f64| gap / (l_m * t.sin()) * ((gap - 0.5 * l_e * t.tan()) / (gap - l_m * t.sin())).ln();
    for &t in &[-0.04, -0.01, -0.003, 0.003, 0.01, 0.02, 0.04, 0.045] {
        let f = fam(t);
        assert!(rel(f[0], g(t)) < 1e-12, "γ({t})");
        let h = 1e-6;
        let d1 = (g(t + h) - g(t - h)) / (2.0 * h);
        assert!(rel(f[1], d1) < 1e-6, "γ′({t}): {} vs {d1}", f[1]);
        let h = 1e-5;
        let d2 = (g(t + h) - 2.0 * g(t) + g(t - h)) / (h * h);
        assert!(rel(f[2], d2) < 1e-4, "γ″({t}): {} vs {d2}", f[2]);
    }
    // paper-corrections §1: γ(0) = 1 − l/(2L).
    assert!(rel(fam(0.0)[0], 1.0 - l_e / (2.0 * l_m)) < 1e-13);
}

/// The statics program (derived from the actuator stage) against the torque balance written
/// out by hand from the compiled γ family, kθ = (C0/2)(γ′(θ)V_ap² − γ′(−θ)V_B²) with the
/// V_B term only where the layout has a bias electrode, and the stiffness with V_ap held,
/// k − (C0/2)(γ″(θ)V_ap² + γ″(−θ)V_B²), over the range at three biases.
#[test]
fn statics_program_is_the_torque_balance_of_the_layout() {
    for (name, _) in builtin_devices() {
        let d = design(name);
        let fam = mirror::builtin::gamma_family(name).expect("compiled built-in");
        let st = mirror::analyze::InterpretedStatics::new(&d);
        let p = &d.params;
        let bias = if p.bias_electrode { 1.0 } else { 0.0 };
        for vb in [0.0, 120.0, 250.0] {
            for i in 0..=50 {
                let t = p.theta_min + (p.theta_max - p.theta_min) * i as f64 / 50.0;
                let (a, b) = (fam(t), fam(-t));
                let v2 = (2.0 * p.k * t / p.c0 + bias * b[1] * vb * vb) / a[1];
                let held = p.k - 0.5 * p.c0 * (a[2] * v2 + bias * b[2] * vb * vb);
                let s = st.eval(t, vb);
                assert!(
                    (s[0] - v2).abs() <= 1e-12 * v2.abs().max(1.0),
                    "{name} θ={t} vb={vb}: {} vs {v2}",
                    s[0]
                );
                assert!(
                    (s[1] - held).abs() <= 1e-9 * p.k,
                    "{name} θ={t} vb={vb}: {} vs {held}",
                    s[1]
                );
            }
        }
        // At V_B = 0 the stiffness at rest is k; the bias softens it by C0·γ″(0)·V_B² with a
        // bias electrode, by half that (one electrode) without.
        let s0 = st.eval(0.0, 0.0);
        assert!(
            (s0[2] - p.k).abs() <= 1e-12 * p.k,
            "{name}: {} vs k = {}",
            s0[2],
            p.k
        );
        let soft = p.c0 * fam(0.0)[2] * if p.bias_electrode { 1.0 } else { 0.5 };
        assert!(
            (st.eval(0.0, 1.0)[3] - soft).abs() <= 1e-12 * soft,
            "{name}"
        );
    }
}

#[test]
fn compiled_and_interpreted_paths_agree() {
    for (name, _) in builtin_devices() {
        let d = design(name);
        let compiled = mirror::builtin::gamma_family(name).expect("compiled built-in");
        let sweep = small_sweep();
        let a = analyze_design(&d, &sweep);
        let st = mirror::analyze::InterpretedStatics::new(&d);
        let statics = |t: f64, vb: f64| st.eval(t, vb);
        let b = analyze(&compiled, &statics, &StaticParams::from(&d.params), &sweep);
        let (pa, pb) = (a.pull_in.unwrap(), b.pull_in.unwrap());
        assert!(rel(pa.angle_rad, pb.angle_rad) < 1e-9, "{name}");
        assert!(rel(pa.voltage_v, pb.voltage_v) < 1e-9, "{name}");
        assert!(rel(a.k_eff_over_k, b.k_eff_over_k) < 1e-9, "{name}");
        for (x, y) in a.bias_sweep.iter().zip(&b.bias_sweep) {
            assert_eq!(x.infeasible_count, y.infeasible_count);
            if let (Some(p), Some(q)) = (x.u_dynamic_range_v, y.u_dynamic_range_v) {
                assert!((p - q).abs() < 1e-9 * p.abs().max(1.0), "{name}");
            }
        }
    }
}

#[test]
fn static_curve_balances_the_torques() {
    for (name, _) in builtin_devices() {
        let d = design(name);
        let a = analyze_design(&d, &small_sweep());
        let fam = family_of(&d);
        let (k, c0, vb) = (d.params.k, d.params.c0, d.params.v_bias);
        let c = &a.static_curve;
        assert_eq!(c.theta_rad.len(), c.vap_v.len());
        assert_eq!(c.bias_v, vb);
        let mut st = Evaluator::new(&d.static_vap2);
        for (&t, v) in c.theta_rad.iter().zip(&c.vap_v) {
            // The symbolic static program, an independent derivation of V_ap².
            let v2 = st.eval_vec(&[t])[0];
            match v {
                Some(v) => {
                    let spring = k * t;
                    let pos = 0.5 * c0 * fam(t)[1] * v * v;
                    let neg = 0.5 * c0 * fam(-t)[1] * vb * vb;
                    let scale = spring.abs().max(pos.abs()).max(neg.abs());
                    assert!(
                        (spring - (pos - neg)).abs() <= 1e-12 * scale,
                        "{name} θ={t}: {spring} vs {}",
                        pos - neg
                    );
                    assert!(rel(v * v, v2) < 1e-10, "{name} θ={t}");
                }
                None => assert!(v2 < 0.0, "{name} θ={t}: infeasible but v_ap² = {v2}"),
            }
        }
        assert_eq!(
            c.infeasible_angles().len(),
            c.vap_v.iter().filter(|v| v.is_none()).count()
        );
    }
}

#[test]
fn spring_softening_is_the_slope_of_the_net_torque() {
    for (name, _) in builtin_devices() {
        let d = design(name);
        let a = analyze_design(&d, &small_sweep());
        if !d.params.bias_electrode {
            // One-sided: nothing to soften the spring at rest (V_B = 0), no critical bias.
            assert_eq!(a.k_eff_over_k, 1.0, "{name}");
            assert_eq!(a.critical_bias_v, None, "{name}");
            continue;
        }
        let fam = family_of(&d);
        let (k, c0) = (d.params.k, d.params.c0);
        let torque = |t: f64, vb: f64| k * t - 0.5 * c0 * (fam(t)[1] - fam(-t)[1]) * vb * vb;
        let slope = |t: f64, vb: f64| {
            let h = 1e-6;
            (torque(t + h, vb) - torque(t - h, vb)) / (2.0 * h)
        };
        let vb = d.params.v_bias;
        let fd = slope(0.0, vb) / k;
        println!(
            "{name}: k_eff/k = {:.6} (fd {fd:.6}), V_crit = {:?}, stable range = {:?}",
            a.k_eff_over_k, a.critical_bias_v, a.open_loop_stable_range_rad
        );
        assert!((a.k_eff_over_k - fd).abs() < 1e-6, "{name}");
        // At the critical bias the slope at 0 vanishes.
        let vc = a.critical_bias_v.expect("softening");
        assert!(slope(0.0, vc).abs() / k < 1e-6, "{name}");
        assert!(slope(0.0, 0.99 * vc) > 0.0 && slope(0.0, 1.01 * vc) < 0.0);
        // The stable range: positive slope inside, zero at its ends (FD of the torque).
        let [lo, hi] = a.open_loop_stable_range_rad.expect("stable at the bias");
        assert!(lo < 0.0 && hi > 0.0);
        for &e in &[lo, hi] {
            assert!(slope(e, vb).abs() / k < 1e-5, "{name}: slope at {e}");
        }
        for i in 1..100 {
            let t = lo + (hi - lo) * i as f64 / 100.0;
            assert!(slope(t, vb) > 0.0, "{name}: slope at {t}");
        }
        assert!(slope(hi * 1.01, vb) < 0.0 && slope(lo * 1.01, vb) < 0.0);
    }
}

#[test]
fn bias_sweep_properties() {
    let d = design("rectangular");
    let a = analyze_design(&d, &BiasSweep::default());
    let p = &d.params;
    assert_eq!(a.bias_sweep.len(), 31);
    // At zero bias V_ap² = 2kθ/(C0γ′(θ)) < 0 exactly on the negative angles of the grid.
    let n = mirror::analyze::SWEEP_GRID_POINTS;
    let negative = (0..n)
        .filter(|&i| {
            p.theta_min + (p.theta_max - p.theta_min) * (i as f64) / ((n - 1) as f64) < 0.0
        })
        .count();
    let s0 = a.bias_sweep[0];
    assert_eq!(s0.bias_v, 0.0);
    assert_eq!(s0.infeasible_count, negative);
    // The range passes the pull-in angle, so max u at zero bias is (a grid sample of) the
    // pull-in voltage.
    let vpin = a.pull_in.unwrap().voltage_v;
    let umax = s0.u_max_v.unwrap();
    assert!(umax <= vpin * (1.0 + 1e-12) && umax > vpin * (1.0 - 1e-4));
    for s in &a.bias_sweep {
        if let (Some(lo), Some(hi), Some(r)) = (s.u_min_v, s.u_max_v, s.u_dynamic_range_v) {
            assert!(rel(r, hi - lo) < 1e-15 && r >= 0.0);
        }
    }
    // Large sweeps run in parallel; the result is in order and equals one-bias runs.
    let big = BiasSweep {
        from: 50.0,
        to: 250.0,
        steps: 401,
    };
    let b = analyze_design(&d, &big);
    for &i in &[0usize, 1, 77, 200, 333, 400] {
        let one = BiasSweep {
            from: b.bias_sweep[i].bias_v,
            to: b.bias_sweep[i].bias_v,
            steps: 1,
        };
        let c = analyze_design(&d, &one);
        assert_eq!(c.bias_sweep[0], b.bias_sweep[i], "index {i}");
    }
    // CSV.
    let mut buf = Vec::new();
    write_csv(&a, &mut buf).unwrap();
    let csv = String::from_utf8(buf).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("bias_v,u_min_v,u_max_v,u_dynamic_range_v,infeasible_count")
    );
    assert_eq!(lines.count(), 31);
    let m = a.min_dynamic_range().unwrap();
    println!(
        "rectangular: Fig. 5 minimum dynamic range {:.3} V at {} V",
        m.u_dynamic_range_v.unwrap(),
        m.bias_v
    );
}

#[test]
fn bad_input_does_not_panic() {
    let d = design("rectangular");
    let fam = |_: f64| [f64::NAN; 4];
    let statics = |_: f64, _: f64| [f64::NAN; 4];
    let p = StaticParams {
        k: f64::NAN,
        c0: 0.0,
        v_bias: f64::INFINITY,
        theta_min: 1.0,
        theta_max: -1.0,
        bias_electrode: true,
    };
    let a = analyze(
        &fam,
        &statics,
        &p,
        &BiasSweep {
            from: f64::NAN,
            to: 1.0,
            steps: 3,
        },
    );
    assert!(a.pull_in.is_none());
    let _ = a.to_json();
    let _ = mirror::analyze::static_curve_svg(&a);
    let _ = mirror::analyze::fig5_svg(&a);
    let a = analyze_design(
        &d,
        &BiasSweep {
            from: 0.0,
            to: 0.0,
            steps: 0,
        },
    );
    assert!(a.bias_sweep.is_empty());
    let _ = mirror::analyze::fig5_svg(&a);
}

/// Rounds every number to 10 significant digits so snapshots are stable.
fn rounded(v: &Value) -> Value {
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) if n.is_f64() => {
                let r: f64 = format!("{x:.9e}").parse().unwrap();
                serde_json::json!(r)
            }
            _ => v.clone(),
        },
        Value::Array(a) => Value::Array(a.iter().map(rounded).collect()),
        Value::Object(o) => Value::Object(o.iter().map(|(k, v)| (k.clone(), rounded(v))).collect()),
        _ => v.clone(),
    }
}

fn snapshot(name: &str) -> Analysis {
    let a = analyze_design(&design(name), &BiasSweep::default());
    let j = a.to_json();
    for key in [
        "pull_in",
        "static_curve",
        "k_eff_over_k",
        "critical_bias_v",
        "open_loop_stable_range_rad",
        "bias_sweep",
    ] {
        assert!(j.get(key).is_some(), "{key}");
    }
    insta::assert_json_snapshot!(name, rounded(&j));
    if std::env::var_os("MIRROR_ANALYZE_SVG").is_some() {
        std::fs::write(
            format!("/tmp/analyze_{name}_static.svg"),
            mirror::analyze::static_curve_svg(&a),
        )
        .unwrap();
        std::fs::write(
            format!("/tmp/analyze_{name}_fig5.svg"),
            mirror::analyze::fig5_svg(&a),
        )
        .unwrap();
    }
    a
}

fn report(name: &str, a: &Analysis) {
    let pi = a.pull_in.unwrap();
    let m = a.min_dynamic_range().unwrap();
    println!(
        "{name}: pull-in {:.4}° ({:.4} of touch) {:.2} V; k_eff/k {:.4}; V_crit {:.2} V; \
         stable range [{:.4}°, {:.4}°]; biased pull-in {:?}; Fig. 5 min range {:.2} V at {} V",
        pi.angle_rad.to_degrees(),
        pi.normalized_angle.unwrap(),
        pi.voltage_v,
        a.k_eff_over_k,
        a.critical_bias_v.unwrap(),
        a.open_loop_stable_range_rad.unwrap()[0].to_degrees(),
        a.open_loop_stable_range_rad.unwrap()[1].to_degrees(),
        a.biased_pull_in
            .map(|b| (b.angle_rad.to_degrees(), b.vap_v)),
        m.u_dynamic_range_v.unwrap(),
        m.bias_v
    );
}

#[test]
fn snapshot_rectangular() {
    report("rectangular", &snapshot("rectangular"));
}

#[test]
fn snapshot_parallel_plate() {
    report("parallel_plate", &snapshot("parallel_plate"));
}

#[test]
fn snapshot_partial_electrode() {
    report("partial_electrode", &snapshot("partial_electrode"));
}

/// The one-sided built-in: what the missing bias electrode costs. No angle θ ≤ 0 has a
/// static V_ap (the only torque pulls towards θ > 0), the spring is not softened, and the
/// static equilibria beyond the one-electrode pull-in are open-loop unstable (the biased
/// pull-in at V_B = 0 is the pull-in itself).
#[test]
fn snapshot_one_sided() {
    let a = snapshot("one_sided");
    let pi = a.pull_in.expect("pull-in before touch");
    let b = a.biased_pull_in.expect("the pull-in at V_B = 0");
    assert_eq!(b.angle_rad, pi.angle_rad);
    assert!((pi.angle_rad.to_degrees() - 1.3145).abs() < 1e-4, "{pi:?}");
    assert!((pi.voltage_v - 322.51).abs() < 0.01, "{pi:?}");
    assert_eq!(a.k_eff_over_k, 1.0);
    assert_eq!(a.critical_bias_v, None);
    // At V_B = 0 every angle of [0.5°, 2.5°] is feasible: the range holds.
    assert!(a.static_curve.infeasible_angles().is_empty());
    // The rectangular device's own sweep at V_B = 0 has every θ < 0 infeasible.
    let rect = analyze_design(&design("rectangular"), &BiasSweep::default());
    assert!(rect.bias_sweep[0].infeasible_count > 0);
}
