//! Every figure of the built-in devices against a committed table, to 1e-12 relative: the
//! gains and their conditions, the design checks, the statics (pull-in, biased pull-in, the
//! static V_ap curve), the Fig. 5 sweep and the four paper scenarios (compiled devices).
//! Simulation figures that lie below the integrator's tolerance (integration noise) are
//! compared at a thousandth of that tolerance instead ([`floor`]).
//!
//! The table `tests/data/figures.json` was written before the staged-derivation refactor, so
//! a refactor that changes the shape of the derivation or of the generated code must keep
//! every value. Rewrite it deliberately (and review the diff) with
//! `MIRROR_BLESS_FIGURES=1 cargo test --test figures`.

use std::collections::BTreeMap;

use mirror::analyze::{analyze_design, BiasSweep};
use mirror::builtin;
use mirror::paper::{paper_scenarios, run_scenario, RunOptions};
use mirror_codegen::{derive, parse_spec, Design};
use mirror_runtime::{Controller, LoopController, Plant};

const TABLE: &str = "tests/data/figures.json";
const REL: f64 = 1e-12;

fn design(name: &str) -> Design {
    let src = builtin::source(name).expect("built-in");
    derive(&parse_spec(src).expect("spec")).expect("design")
}

/// Collects named numbers; `None` (no such figure) is recorded as NaN, which must match NaN.
#[derive(Default)]
struct Table(BTreeMap<String, f64>);

impl Table {
    fn put(&mut self, key: String, v: f64) {
        assert!(
            self.0.insert(key.clone(), v).is_none(),
            "duplicate figure {key}"
        );
    }
    fn opt(&mut self, key: String, v: Option<f64>) {
        self.put(key, v.unwrap_or(f64::NAN));
    }
}

fn design_figures(t: &mut Table, name: &str, d: &Design) {
    let k = |s: &str| format!("{name}.{s}");
    for i in 0..3 {
        t.put(k(&format!("gain.c{}", i + 1)), d.gains.c[i]);
    }
    t.put(k("gain.sigma1"), d.gains.sigma[0]);
    t.put(k("gain.sigma2"), d.gains.sigma[1]);
    for cond in d.conditions.iter() {
        let n = cond.label.trim_start_matches('(').trim_end_matches(')');
        t.put(k(&format!("condition.{n}.bound")), cond.bound);
    }
    let ch = &d.checks;
    for i in 0..4 {
        t.put(k(&format!("check.gamma_at_zero.{i}")), ch.gamma_at_zero[i]);
    }
    t.opt(k("check.touch_angle"), ch.touch_angle);
    t.opt(k("check.touch_angle_negative"), ch.touch_angle_negative);
    t.put(k("check.dgamma_min"), ch.dgamma_range[0]);
    t.put(k("check.dgamma_max"), ch.dgamma_range[1]);
    t.put(k("check.vap_static_min"), ch.vap_static_range[0]);
    t.put(k("check.vap_static_max"), ch.vap_static_range[1]);
    t.put(
        k("check.infeasible_static_angles"),
        ch.infeasible_static_angles as f64,
    );
}

fn static_figures(t: &mut Table, name: &str, d: &Design) {
    let k = |s: &str| format!("{name}.{s}");
    let a = analyze_design(d, &BiasSweep::default());
    t.opt(k("pull_in.angle"), a.pull_in.map(|p| p.angle_rad));
    t.opt(k("pull_in.voltage"), a.pull_in.map(|p| p.voltage_v));
    t.opt(
        k("biased_pull_in.angle"),
        a.biased_pull_in.map(|p| p.angle_rad),
    );
    t.opt(k("biased_pull_in.vap"), a.biased_pull_in.map(|p| p.vap_v));
    let sc = &a.static_curve;
    let n = sc.theta_rad.len();
    for i in (0..n).step_by((n / 16).max(1)) {
        t.opt(k(&format!("static_curve.{i:04}")), sc.vap_v[i]);
    }
    t.put(k("k_eff_over_k"), a.k_eff_over_k);
    t.opt(k("critical_bias"), a.critical_bias_v);
    for p in &a.bias_sweep {
        let b = format!("fig5.{:05.1}V", p.bias_v);
        t.opt(k(&format!("{b}.u_min")), p.u_min_v);
        t.opt(k(&format!("{b}.u_max")), p.u_max_v);
        t.put(k(&format!("{b}.infeasible")), p.infeasible_count as f64);
    }
}

fn scenario_figures<D: Plant + Controller + LoopController>(
    t: &mut Table,
    name: &str,
    dev: &D,
    d: &Design,
) {
    let range = [d.params.theta_min, d.params.theta_max];
    for s in paper_scenarios() {
        let (r, _) = run_scenario(dev, &s, &RunOptions::new(range)).expect("runs");
        let k = |x: &str| format!("{name}.{}.{x}", s.name);
        let m = &r.metrics;
        t.put(k("max_abs_error"), m.max_abs_error);
        t.put(k("rms_error"), m.rms_error);
        t.put(k("theta_max"), m.theta.max);
        t.put(k("vap_max"), m.vap.max);
        t.put(k("u_min"), m.u.min);
        t.put(k("u_max"), m.u.max);
        for i in 0..3 {
            t.put(k(&format!("z{}_over_kappa", i + 1)), m.max_z_over_kappa[i]);
        }
        t.put(k("accepted_steps"), m.stats.accepted as f64);
        t.put(k("t_final"), r.t_final);
    }
}

fn figures() -> BTreeMap<String, f64> {
    let mut t = Table::default();
    for b in builtin::DEVICES {
        let d = design(b.name);
        design_figures(&mut t, b.name, &d);
        static_figures(&mut t, b.name, &d);
        // The paper's scenarios start at θ = 0, outside a one-sided device's range.
        if d.params.theta_min <= 0.0 {
            scenario_figures(&mut t, b.name, b, &d);
        }
    }
    t.0
}

/// The absolute floor below which a simulation figure is integration noise: a thousandth of
/// the integrator's absolute tolerance for that signal (DP45 atol 1e-10 rad, 1e-6 rad/s,
/// 1e-6 V; z3 = V_ap² − α2 in V² carries 2·V_ap·1e-6 V² at V_ap ≈ 340 V, and u, in V, is
/// held to 1e-6 V). The
/// tracking errors of the paper's law sit near 1e-12 rad, far below the tolerance, and a
/// rounding change in one gain (1 ulp) moves them by 1e-4 relative; above the floor every
/// figure must hold to 1e-12 relative.
fn floor(key: &str) -> f64 {
    let kappa = [0.0035, 1.0, 25.0];
    match key.rsplit('.').next().unwrap_or("") {
        "max_abs_error" | "rms_error" => 1e-13,
        "z1_over_kappa" => 1e-13 / kappa[0],
        "z2_over_kappa" => 1e-9 / kappa[1],
        "z3_over_kappa" => 7e-7 / kappa[2],
        "u_min" | "u_max" => 1e-6,
        _ => 0.0,
    }
}

fn same(key: &str, a: f64, b: f64) -> bool {
    // A step count is integrator work, not a figure of the design: a 1-ulp difference of a
    // platform's libm can move it by a step or two; it must stay within 0.1 %.
    let steps = key.ends_with(".accepted_steps");
    (a.is_nan() && b.is_nan())
        || a == b
        || (a - b).abs() <= REL * a.abs().max(b.abs())
        || (a - b).abs() <= floor(key)
        || (steps && (a - b).abs() <= (1e-3 * a.abs()).max(2.0))
}

#[test]
fn every_figure_matches_the_table_written_before_the_refactor() {
    let got = figures();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(TABLE);
    if std::env::var_os("MIRROR_BLESS_FIGURES").is_some() {
        // Non-finite values are written as null.
        let doc: BTreeMap<&String, Option<f64>> = got
            .iter()
            .map(|(k, v)| (k, v.is_finite().then_some(*v)))
            .collect();
        let text = serde_json::to_string_pretty(&doc).expect("json") + "\n";
        std::fs::write(&path, text).expect("write the table");
        return;
    }
    let text = std::fs::read_to_string(&path).expect("the committed table");
    let want: BTreeMap<String, Option<f64>> = serde_json::from_str(&text).expect("json");
    let mut bad = Vec::new();
    for (k, w) in &want {
        let w = w.unwrap_or(f64::NAN);
        match got.get(k) {
            None => bad.push(format!("{k}: missing (table {w:e})")),
            Some(&g) if !same(k, g, w) => bad.push(format!(
                "{k}: {g:e}, table {w:e} (rel {:.1e})",
                ((g - w) / w).abs()
            )),
            _ => {}
        }
    }
    for k in got.keys().filter(|k| !want.contains_key(*k)) {
        bad.push(format!("{k}: not in the table"));
    }
    assert!(
        bad.is_empty(),
        "{} of {} figures differ:\n{}",
        bad.len(),
        want.len(),
        bad.join("\n")
    );
    assert!(want.len() > 300, "the table has {} figures", want.len());
}
