//! Snapshots of the generated module and the design report of every built-in geometry,
//! and the op-count budget of the rectangular control law.

use mirror_codegen::{builtin_devices, derive, emit_module, parse_spec, Design, ModuleOptions};

fn designs() -> Vec<(&'static str, Design)> {
    builtin_devices()
        .iter()
        .map(|(n, src)| (*n, derive(&parse_spec(src).expect("spec")).expect("design")))
        .collect()
}

/// A fixed-precision report, so that snapshots are stable and diffs readable.
fn report(d: &Design) -> String {
    let c = &d.checks;
    let p = &d.params;
    let b = d.branch_at_zero();
    let ops = d.controller.fallback.op_counts();
    let cond = |c: &mirror_codegen::design::Condition| {
        format!(
            "{} ({:.6e} ≥ {:.6e})",
            if c.holds { "holds" } else { "FAILS" },
            c.value,
            c.bound
        )
    };
    format!(
        "device {name}\n\
         gamma_at_zero [{:.12e}, {:.12e}, {:.12e}, {:.12e}] (is one: {})\n\
         touch_angle_rad {:.9e}\n\
         structural_assumption_holds {}\n\
         dgamma_range [{:.9e}, {:.9e}]\n\
         vap_static_range_v [{:.6}, {:.6}]\n\
         infeasible_static_angles {}\n\
         C0 {:.9e} F, J {:.9e} kg m2, b {:.9e}\n\
         gains c = [{:.6e}, {:.6e}, {:.6e}], sigma = [{}, {}], {:?}\n\
         {conds}\n\
         series branch: {}\n\
         controller closed form: {} arithmetic ops (and {} on named constants alone, const items evaluated at compile time), {} transcendental calls (before → after fusion) {:?}\n\
         controller variants {}\n",
        c.gamma_at_zero[0],
        c.gamma_at_zero[1],
        c.gamma_at_zero[2],
        c.gamma_at_zero[3],
        c.gamma0_is_one,
        c.touch_angle.unwrap_or(f64::NAN),
        c.structural_assumption_holds,
        c.dgamma_range[0],
        c.dgamma_range[1],
        c.vap_static_range[0],
        c.vap_static_range[1],
        c.infeasible_static_angles,
        p.c0,
        p.j,
        p.b,
        d.gains.c[0],
        d.gains.c[1],
        d.gains.c[2],
        d.gains.sigma[0],
        d.gains.sigma[1],
        d.gains.source,
        match b {
            Some(b) => format!(
                "|θ| < {:.6e} rad, {} terms, agreement {:?}",
                b.radius,
                b.coeffs.len(),
                b.agreement
                    .iter()
                    .map(|a| format!("{a:.1e}"))
                    .collect::<Vec<_>>()
            ),
            None => "none".into(),
        },
        ops.arithmetic(),
        ops.constant,
        ops.transcendental_label(),
        ops.calls,
        d.controller.variants.len(),
        name = d.spec.name,
        conds = d
            .conditions
            .iter()
            .map(|c| format!("{} {}", c.label, cond(c)))
            .collect::<Vec<_>>()
            .join("\n"),
    )
}

#[test]
fn generated_modules_and_reports() {
    for (name, d) in designs() {
        assert!(d.failures().is_empty(), "{name}: {:?}", d.failures());
        let code = emit_module(&d, &ModuleOptions::default()).expect("emits");
        // Deterministic: a second derivation prints byte-identical code.
        let again = derive(&d.spec).expect("design");
        assert_eq!(
            code,
            emit_module(&again, &ModuleOptions::default()).expect("emits"),
            "{name}: output not deterministic"
        );
        insta::assert_snapshot!(format!("module_{name}"), code);
        insta::assert_snapshot!(format!("report_{name}"), report(&d));
    }
}

#[test]
fn rectangular_control_law_op_budget() {
    let (_, d) = designs().into_iter().next().expect("rectangular first");
    let ops = d.controller.fallback.op_counts();
    assert!(ops.arithmetic() <= 190, "{ops:?}");
    assert!(ops.transcendental() <= 6, "{ops:?}");
    // sin, cos and tan of θ as one sin_cos, plus the two ln_1p of γ(θ) and γ(−θ).
    assert_eq!(ops.transcendental_unfused(), 5, "{ops:?}");
    assert_eq!(ops.transcendental(), 3, "{ops:?}");
    assert_eq!(ops.calls.get("sin_cos"), Some(&1), "{ops:?}");
    // The emitted exact derivatives (closed form; measured: the plant's Jacobian 114 + 3,
    // u's gradient 356 + 3) call no more transcendentals than u: every derivative of sin,
    // cos, ln_1p is CSE'd onto the same calls.
    let j = d
        .derivatives
        .plant
        .as_ref()
        .expect("Jacobian")
        .fallback
        .op_counts();
    let g = d
        .derivatives
        .law
        .as_ref()
        .expect("gradient")
        .fallback
        .op_counts();
    assert!(j.arithmetic() <= 130, "{j:?}");
    assert!(g.arithmetic() <= 400, "{g:?}");
    for c in [&j, &g] {
        assert_eq!(c.transcendental(), 3, "{c:?}");
        assert_eq!(c.calls.get("sin_cos"), Some(&1), "{c:?}");
    }
}

#[test]
fn explicit_gains_are_checked_and_the_failing_condition_named() {
    let src = builtin_devices()[0]
        .1
        .replace("sigma = [0.5, 0.5]", "c = [1.0e5, 2.0e5, 6.0e5]");
    let d = derive(&parse_spec(&src).expect("spec")).expect("design");
    // c1 = 1e5 is below (18)'s bound for every σ1 that (19) allows with c2 = 2e5.
    let failing = d.conditions.failing();
    assert!(
        failing.contains(&"(18)") || failing.contains(&"(19)"),
        "{failing:?}"
    );
    assert!(
        d.failures().iter().any(|f| f.contains("gain condition")),
        "{:?}",
        d.failures()
    );
}

#[test]
fn normalize_divides_gamma_by_its_flat_value() {
    let src = builtin_devices()[0].1;
    let plain = derive(&parse_spec(src).expect("spec")).expect("design");
    let norm_src = src.replace("normalize = false", "normalize = true");
    let norm = derive(&parse_spec(&norm_src).expect("spec")).expect("design");
    let g0 = plain.checks.gamma_at_zero[0];
    assert!((norm.checks.gamma_at_zero[0] - 1.0).abs() < 1e-15);
    assert!(norm.checks.gamma0_is_one && !plain.checks.gamma0_is_one);
    for k in 1..4 {
        let want = plain.checks.gamma_at_zero[k] / g0;
        assert!(
            ((norm.checks.gamma_at_zero[k] - want) / want).abs() < 1e-13,
            "order {k}"
        );
    }
    assert!(norm.branch_at_zero().is_some());
}

/// The second law on the paper's device: its module and report are snapshotted like the
/// paper's law, its gains place the three error poles at −2π·bandwidth_hz, and it shares
/// the plant (and so the plant program) with the paper's law.
#[test]
fn flatness_feedback_module_and_report() {
    let src = builtin_devices()[0].1.replace(
        "sigma = [0.5, 0.5]",
        "law = \"flatness_feedback\"\nbandwidth_hz = 5000.0",
    );
    let d = derive(&parse_spec(&src).expect("spec")).expect("design");
    assert_eq!(d.law, "flatness_feedback");
    assert!(d.failures().is_empty(), "{:?}", d.failures());
    let wb = 2.0 * std::f64::consts::PI * 5000.0;
    let want = [wb * wb * wb, 3.0 * wb * wb, 3.0 * wb];
    for (g, w) in d.gains.c.iter().zip(want) {
        assert!((g - w).abs() <= 1e-12 * w, "{:?}", d.gains.c);
    }
    let paper = &designs()[0].1;
    assert_eq!(paper.plant, d.plant, "the plant does not depend on the law");
    let code = emit_module(&d, &ModuleOptions::default()).expect("emits");
    insta::assert_snapshot!("module_rectangular_flatness", code);
    insta::assert_snapshot!("report_rectangular_flatness", report(&d));
}

/// A controller with internal states: the flatness law reading θ and V_ap only, with an
/// extended-state observer. The module carries `controller_state`, the consts `STATES`,
/// `STATE_NAMES`, `INITIAL_STATE`, `MEASURED`, and a `StatefulController` impl; the
/// observer's gains are those of (s + ω_o)³.
#[test]
fn observer_module_is_stateful() {
    let src = builtin_devices()[0].1.replace(
        "sigma = [0.5, 0.5]",
        "law = \"flatness_feedback\"\nbandwidth_hz = 5000.0\n\n[measurement]\nstates = [\"theta\", \"vap\"]\n\n[observer]\nkind = \"extended_state\"\nbandwidth_hz = 16000.0",
    );
    let d = derive(&parse_spec(&src).expect("spec")).expect("design");
    assert!(d.failures().is_empty(), "{:?}", d.failures());
    assert_eq!(d.measured, [true, false, true]);
    let names: Vec<&str> = d
        .controller_states
        .iter()
        .map(|s| s.name.as_str())
        .collect();
    assert_eq!(names, ["theta_hat", "omega_hat", "d_hat"]);
    assert_eq!(
        d.controller_inputs,
        [
            "theta",
            "vap",
            "yd",
            "yd1",
            "yd2",
            "yd3",
            "theta_hat",
            "omega_hat",
            "d_hat"
        ]
    );
    let (_, wo) = d.observer.expect("an observer");
    assert!((wo - 2.0 * std::f64::consts::PI * 16000.0).abs() < 1e-9 * wo);
    // ẋ_c at θ̂ = θ + e (ω̂ = 0, d̂ = 0 at rest): the innovation terms are l_i·e with
    // (s + ω_o)³ = s³ + 3ω_o s² + 3ω_o² s + ω_o³.
    let mut ev = mirror_symbolic::Evaluator::new(d.controller_state.as_ref().expect("ẋ_c"));
    let e = 1e-7;
    let vb = d.params.v_bias;
    let mut at = |th_hat: f64| {
        let mut out = [0.0; 3];
        ev.eval(&[0.0, vb, 0.0, 0.0, 0.0, 0.0, th_hat, 0.0, 0.0], &mut out);
        out
    };
    let (base, moved) = (at(0.0), at(-e));
    let want = [3.0 * wo, 3.0 * wo * wo, wo.powi(3)];
    for k in 0..3 {
        let l = (moved[k] - base[k]) / e;
        assert!(
            (l - want[k]).abs() < 1e-6 * want[k],
            "l{} = {l:e}, want {:e}",
            k + 1,
            want[k]
        );
    }
    let code = emit_module(&d, &ModuleOptions::default()).expect("emits");
    assert!(code.contains("impl ::mirror_runtime::StatefulController<f64, 3, 2, 5> for Device"));
    // The design's gains are those of (s + ω_o)³, and the module's L is built from them.
    assert_eq!(d.observer_gains, want);
    assert!(code.contains("pub const OBSERVER_L: SMatrix<f64, 3, 1>"));
    assert!(code.contains("ArrayStorage([OBSERVER_GAINS])"));
    assert!(code.contains("pub const INITIAL_STATE: SVector<f64, 3>"));
    assert!(!code.contains("impl ::mirror_runtime::Controller<f64> for Device"));
    insta::assert_snapshot!("module_rectangular_observer", code);
}

/// The paper's device written as `[[electrode]]` tables (amplifier `positive` with γ, fixed
/// `negative` = mirror of `positive` at 200 V) is the shorthand's design: the same module,
/// byte for byte.
#[test]
fn written_out_layout_emits_the_shorthands_module() {
    let src = builtin_devices()[0].1;
    let cap = "[capacitance]\n";
    let start = src.find(cap).expect("[capacitance]");
    let end = start + src[start..].find("[mechanics]").expect("[mechanics]");
    let gamma = src[start..end]
        .lines()
        .find(|l| l.starts_with("gamma = "))
        .expect("gamma");
    let layout = format!(
        "[[electrode]]\nname = \"positive\"\ndrive = \"amplifier\"\n{gamma}\nc0 = \"eps * W * L / d\"\n\n\
         [[electrode]]\nname = \"negative\"\ndrive = \"fixed\"\nvoltage = 200.0\nmirror_of = \"positive\"\n\n"
    );
    let written = format!("{}{layout}{}", &src[..start], &src[end..])
        .replace("v_bias = 200.0        # bias V_B, V (section 4)\n", "");
    let a = derive(&parse_spec(src).expect("spec")).expect("design");
    let b = derive(&parse_spec(&written).expect("written-out spec")).expect("design");
    let opts = ModuleOptions::default();
    assert_eq!(
        emit_module(&a, &opts).expect("emits"),
        emit_module(&b, &opts).expect("emits")
    );
    assert_eq!(a.statics, b.statics);
}

/// The exact derivatives are additions only: without them (`derivatives: false`) the module
/// is the default one with `plant_jacobian`, `control_gradient` and the trait methods that
/// return them left out, every other line the same and in the same order.
#[test]
fn derivatives_are_additions_that_the_option_leaves_out() {
    for (name, d) in designs() {
        let full = emit_module(&d, &ModuleOptions::default()).expect("emits");
        let lean = emit_module(
            &d,
            &ModuleOptions {
                derivatives: false,
                ..ModuleOptions::default()
            },
        )
        .expect("emits");
        for f in [
            "pub fn plant_jacobian(",
            "fn jacobian(",
            "pub fn control_gradient(",
        ] {
            assert!(full.contains(f), "{name}: {f}");
            assert!(!lean.contains(f), "{name}: {f}");
        }
        // The lean module's lines are a subsequence of the full module's.
        let mut rest = full.lines();
        for line in lean.lines() {
            assert!(
                rest.any(|l| l == line),
                "{name}: `{line}` is not in the full module (in order)"
            );
        }
    }
}
