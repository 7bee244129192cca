//! `mirror check`: the design report.

use clap::Args;
use mirror::analyze;
use mirror::codegen::design::{Condition, GainSource};
use mirror::codegen::{Design, Drive, ElectrodeShape};
use mirror::symbolic::Program;
use serde_json::{json, Value};

use super::device::{load_unchecked, Loaded};
use super::{print_json, CliError, DeviceArgs};

/// Arguments of `mirror check`.
#[derive(Args, Debug)]
pub struct CheckArgs {
    #[command(flatten)]
    device: DeviceArgs,
    /// Print the report as JSON.
    #[arg(long)]
    pub(super) json: bool,
}

/// Runs `mirror check`.
pub fn run(args: &CheckArgs) -> Result<i32, CliError> {
    let dev = load_unchecked(&args.device)?;
    if args.json {
        print_json(&report_json(&dev));
    } else {
        out!("{}", report_text(&dev));
    }
    // The report shows what holds and what fails; failed checks then exit 2 (bad input),
    // one line each at the spec key they concern.
    let failures = dev.design.failure_errors();
    let warnings = dev.design.warnings();
    let warnings = warnings.iter().map(|w| w.render_warning(&dev.label));
    if failures.is_empty() {
        for w in warnings {
            eprintln!("{w}");
        }
        Ok(0)
    } else {
        // Errors first, then the warnings.
        let lines = failures
            .iter()
            .map(|e| e.render(&dev.label))
            .chain(warnings);
        Err(CliError::inputs(lines.collect()).after_json(args.json))
    }
}

fn ops_json(p: &Program) -> Value {
    let c = p.fallback.op_counts();
    json!({
        "arithmetic": c.arithmetic(),
        "transcendental": c.transcendental(),
        "transcendental_unfused": c.transcendental_unfused(),
        "add": c.add, "sub": c.sub, "mul": c.mul, "div": c.div, "neg": c.neg,
        "powi": c.powi, "powf": c.powf,
        "calls": c.calls,
        "variants": p.variants.len(),
    })
}

fn cond_json(c: &Condition) -> Value {
    json!({ "value": c.value, "bound": c.bound, "holds": c.holds, "gain": c.gain, "rule": c.rule })
}

/// A condition's JSON key: `(18)` → `eq18`, other labels as written.
fn cond_key(c: &Condition) -> String {
    let inner = c.label.trim_start_matches('(').trim_end_matches(')');
    if inner.chars().all(|ch| ch.is_ascii_digit()) {
        format!("eq{inner}")
    } else {
        inner.to_string()
    }
}

/// The one-electrode, unbiased, static pull-in (model value, paper-corrections §12), as JSON.
fn pull_in_json(dev: &Loaded) -> Value {
    let st = dev.statics();
    match analyze::pull_in(&*st, dev.design.checks.touch_angle) {
        Some(pi) => json!({
            "angle_rad": pi.angle_rad,
            "angle_deg": pi.angle_rad.to_degrees(),
            "voltage_v": pi.voltage_v,
            "normalized_angle": pi.normalized_angle,
            "convention": "one electrode, no bias, static; model value (not the paper's measured ~280 V)",
        }),
        None => Value::Null,
    }
}

/// The drive layout as JSON: the electrodes (name, drive, voltage, mirror_of) and whether
/// it is one-sided (no fixed electrode).
fn layout_json(d: &Design) -> Value {
    let electrodes: Vec<Value> = d
        .spec
        .electrodes
        .iter()
        .map(|e| {
            let (drive, voltage) = match e.drive {
                Drive::Amplifier => ("amplifier", None),
                Drive::Fixed(v) => ("fixed", Some(v)),
            };
            let mirror_of = match &e.shape {
                ElectrodeShape::MirrorOf(m) => Some(m.clone()),
                ElectrodeShape::Gamma => None,
            };
            json!({ "name": e.name, "drive": drive, "voltage_v": voltage, "mirror_of": mirror_of })
        })
        .collect();
    json!({ "electrodes": electrodes, "one_sided": !d.params.bias_electrode })
}

/// The layout lines of the text report, for an `[[electrode]]` layout (the shorthand
/// `[capacitance]` + `v_bias` prints none): the electrodes and, one-sided, what the missing
/// bias costs, from the checks and the pull-in.
fn layout_lines(s: &mut String, dev: &Loaded) {
    use std::fmt::Write as _;
    let d = &dev.design;
    if d.spec
        .electrodes
        .iter()
        .all(|e| !e.key.starts_with("electrode"))
    {
        return;
    }
    let words: Vec<String> = d
        .spec
        .electrodes
        .iter()
        .map(|e| {
            let shape = match &e.shape {
                ElectrodeShape::MirrorOf(m) => format!(" (mirror of `{m}`)"),
                ElectrodeShape::Gamma => String::new(),
            };
            match e.drive {
                Drive::Amplifier => format!("`{}`{shape} through the amplifier", e.name),
                Drive::Fixed(v) => format!("`{}`{shape} fixed at {v} V", e.name),
            }
        })
        .collect();
    let one_sided = !d.params.bias_electrode;
    let _ = writeln!(
        s,
        "  {:<30}{}{}",
        "drive layout",
        if one_sided { "one-sided: " } else { "" },
        words.join(", ")
    );
    if !one_sided {
        return;
    }
    let p = &d.params;
    let st = dev.statics();
    let beyond = analyze::pull_in(&*st, d.checks.touch_angle)
        .map(|pi| pi.angle_rad)
        .filter(|a| *a < p.theta_max)
        .map_or("no angle of the range is beyond the pull-in".to_string(), |a| {
            format!(
                "{:.4}° of the range lies beyond the pull-in {:.4}°, open-loop unstable (held by the loop only)",
                p.theta_max.to_degrees() - a.max(p.theta_min).to_degrees(),
                a.to_degrees()
            )
        });
    let _ = writeln!(
        s,
        "  {:<30}no θ ≤ 0 can be held (the only torque pulls towards θ > 0), and θ = 0 only by V_ap = 0, where the drive gain g3 vanishes: the range starts at θ_min = {:.4}° > 0; {beyond}; a fixed electrode `mirror_of` the amplifier one at V_B buys the range around θ = 0",
        "what the missing bias costs",
        p.theta_min.to_degrees()
    );
}

/// The `check --json` document.
pub fn report_json(dev: &Loaded) -> Value {
    let d: &Design = &dev.design;
    let ch = &d.checks;
    let g = &d.gains;
    let co = &d.conditions;
    let p = &d.params;
    let branch_json = |b: &mirror_symbolic::SeriesBranch| {
        json!({
            "center": b.center,
            "radius_rad": b.radius,
            "terms": b.coeffs.len(),
            "max_order": b.max_order,
            "truncation": b.truncation,
            "agreement": b.agreement,
            "convergence_radius_rad": b.convergence_radius,
            "bound": b.bound,
            "measured": b.measured,
            "resolution": b.resolution,
            "verified_points": b.verified_points,
        })
    };
    let branch = d.branch_at_zero().map(branch_json);
    let branches: Vec<Value> = d.kernel.branches.iter().map(branch_json).collect();
    json!({
        "device": d.spec.name,
        "source": dev.label,
        "gamma_at_zero": ch.gamma_at_zero,
        "gamma0_is_one": ch.gamma0_is_one,
        "touch_angle_rad": ch.touch_angle,
        "touch_angle_negative_rad": ch.touch_angle_negative,
        "structural_assumption_holds": ch.structural_assumption_holds,
        "dgamma_range": ch.dgamma_range,
        "dgamma_ok": ch.dgamma_ok,
        "gains": {
            "c1": g.c[0], "c2": g.c[1], "c3": g.c[2],
            "sigma1": g.sigma[0], "sigma2": g.sigma[1],
            "source": match g.source { GainSource::Synthesised => "synthesised", GainSource::Given => "given" },
        },
        "law": d.law,
        "measured_states": (0..3).filter(|&i| d.measured[i]).map(|i| mirror::codegen::spec::STATE_NAMES[i]).collect::<Vec<_>>(),
        "observer": d.observer.map(|(k, wo)| json!({"kind": k.as_str(), "omega_o_rad_s": wo})),
        "controller_states": d.controller_states.iter().map(|c| json!({"name": c.name, "unit": c.unit, "initial": c.initial, "doc": c.doc})).collect::<Vec<_>>(),
        "conditions": co.iter().map(|c| (cond_key(c), Value::Bool(c.holds))).collect::<serde_json::Map<_, _>>(),
        "condition_details": co.iter().map(|c| (cond_key(c), cond_json(c))).collect::<serde_json::Map<_, _>>(),
        "drive_layout": layout_json(d),
        "vap_static_range_v": ch.vap_static_range,
        "infeasible_static_angles": ch.infeasible_static_angles,
        "series_branch_at_zero": branch,
        "series_branches": branches,
        "params": {
            "c0_f": p.c0, "k": p.k, "j": p.j, "b": p.b, "omega_n": p.omega_n, "zeta": p.zeta,
            "r": p.r, "cp": p.cp, "v_bias": p.v_bias,
            "theta_range_rad": [p.theta_min, p.theta_max],
            "kappa": p.kappa, "k_barrier": p.kk,
        },
        "op_counts": {
            "controller": ops_json(&d.controller),
            "controller_state": d.controller_state.as_ref().map(ops_json),
            "controller_step": d.controller_step.as_ref().map(ops_json),
            "plant": ops_json(&d.plant),
            "gamma_family": ops_json(&d.family),
        },
        "failures": d.failures(),
        "errors": d.failure_errors().iter().map(|e| {
            super::error_record(Some(&dev.label), e.location, Some(&e.key), &e.message)
        }).collect::<Vec<_>>(),
        "warnings": d.warnings().iter().map(|w| w.to_string()).collect::<Vec<_>>(),
        "pull_in": pull_in_json(dev),
    })
}

fn yes(b: bool) -> &'static str {
    if b {
        "pass"
    } else {
        "FAIL"
    }
}

/// The human-readable report.
#[expect(
    clippy::too_many_lines,
    reason = "over the 150-line rule; to be split along its seams"
)]
pub fn report_text(dev: &Loaded) -> String {
    use std::fmt::Write as _;
    let d = &dev.design;
    let ch = &d.checks;
    let p = &d.params;
    let g = &d.gains;
    let mut s = String::new();
    let deg = |r: f64| r.to_degrees();
    let _ = writeln!(s, "device {} ({})", d.spec.name, dev.label);
    if !d.spec.description.is_empty() {
        let _ = writeln!(s, "  {}", terminal_safe(&d.spec.description));
    }
    let _ = writeln!(s, "\nmodel");
    let _ = writeln!(
        s,
        "  γ(0), γ′(0), γ″(0), γ‴(0)     {:.10}, {:.6}, {:.6}, {:.6}{}",
        ch.gamma_at_zero[0],
        ch.gamma_at_zero[1],
        ch.gamma_at_zero[2],
        ch.gamma_at_zero[3],
        if ch.gamma0_is_one {
            ""
        } else {
            "   (γ(0) ≠ 1: paper-corrections §1, formulas evaluated as declared)"
        }
    );
    let touch = |t: Option<f64>| match t {
        Some(t) => format!("{t:.6e} rad ({:.4}°)", deg(t)),
        None => "none".into(),
    };
    let _ = writeln!(
        s,
        "  touch angle (θ > 0)           {}",
        touch(ch.touch_angle)
    );
    let _ = writeln!(
        s,
        "  touch angle (θ < 0)           {}",
        touch(ch.touch_angle_negative)
    );
    let _ = writeln!(
        s,
        "  operating range               [{:.4}°, {:.4}°]",
        deg(p.theta_min),
        deg(p.theta_max)
    );
    let _ = writeln!(
        s,
        "  structural assumption         {}",
        yes(ch.structural_assumption_holds)
    );
    let _ = writeln!(
        s,
        "  γ′ range on the range         [{:.4}, {:.4}]  {}",
        ch.dgamma_range[0],
        ch.dgamma_range[1],
        yes(ch.dgamma_ok)
    );
    let _ = writeln!(
        s,
        "  {:<30}[{:.2}, {:.2}] V  ({} infeasible angles)",
        format!("static V_ap at V_B = {} V", p.v_bias),
        ch.vap_static_range[0],
        ch.vap_static_range[1],
        ch.infeasible_static_angles
    );
    {
        let st = dev.statics();
        match analyze::pull_in(&*st, ch.touch_angle) {
            Some(pi) => {
                let _ = writeln!(
                    s,
                    "  {:<30}{:.4}° at {:.2} V (model value: one electrode, no bias, static)",
                    "pull-in",
                    pi.angle_rad.to_degrees(),
                    pi.voltage_v
                );
            }
            None => {
                let _ = writeln!(s, "  {:<30}none before touch", "pull-in");
            }
        }
    }
    layout_lines(&mut s, dev);
    if d.kernel.branches.is_empty() {
        let _ = writeln!(
            s,
            "  series branches               none (γ is regular on the range)"
        );
    }
    for b in &d.kernel.branches {
        let list = |v: &[f64]| {
            v.iter()
                .map(|a| format!("{a:.1e}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let (lo, hi) = d.kernel.interval;
        let handover = if b.center - b.radius <= lo && b.center + b.radius >= hi {
            "covers the range (no switch-over)".to_string()
        } else {
            format!("agreement [{}]", list(&b.agreement))
        };
        let _ = writeln!(
            s,
            "  {:<30}radius {:.3e} rad of {:.3e} (convergence), {} terms, {handover}",
            format!("series branch at θ = {}", fmt_center(b.center)),
            b.radius,
            b.convergence_radius,
            b.coeffs.len(),
        );
        let verified = if b.verified_points >= 16 {
            format!(
                "verified at {} points: |series − closed form| ≤ [{}], the closed form's \
                 rounding ≤ [{}]",
                b.verified_points,
                list(&b.measured),
                list(&b.resolution)
            )
        } else {
            format!(
                "not verified (the closed form is ill-conditioned on the range: an accurate \
                 reference at {} points); taken on its tail bound, radius ≤ ½ of convergence",
                b.verified_points
            )
        };
        let _ = writeln!(s, "  {:<30}claims ≤ [{}]; {verified}", "", list(&b.bound),);
    }
    let _ = writeln!(s, "\ncontroller");
    let _ = writeln!(s, "  {:<30}{}", "law", d.law);
    if d.measured != [true; 3] || !d.controller_states.is_empty() {
        let names = ["θ", "ω", "V_ap"];
        let read: Vec<&str> = (0..3)
            .filter(|&i| d.measured[i])
            .map(|i| names[i])
            .collect();
        let _ = writeln!(s, "  {:<30}{}", "measures", read.join(", "));
    }
    if let Some((kind, wo)) = d.observer {
        let _ = writeln!(
            s,
            "  {:<30}{} (ω_o = {wo:.6e} rad/s = {:.1} Hz)",
            "observer",
            kind.as_str(),
            wo / (2.0 * std::f64::consts::PI)
        );
    }
    if !d.controller_states.is_empty() {
        let st: Vec<String> = d
            .controller_states
            .iter()
            .map(|c| format!("{} ({})", c.name, c.unit))
            .collect();
        let _ = writeln!(s, "  {:<30}{}", "internal states", st.join(", "));
    }
    let split = |l: &'static str| l.split_once(' ').unwrap_or((l, ""));
    let one_unit = g.labels.iter().all(|l| split(l).1 == split(g.labels[0]).1);
    let mut gains = (0..3)
        .map(|i| {
            let (name, unit) = split(g.labels[i]);
            match one_unit {
                true => format!("{name} = {:.6e}", g.c[i]),
                false => format!("{name} = {:.6e} {unit}", g.c[i]),
            }
        })
        .collect::<Vec<_>>()
        .join(", ");
    if one_unit {
        gains = format!("{gains}  {}", split(g.labels[0]).1);
    }
    let _ = writeln!(
        s,
        "  {:<30}{gains}",
        match g.source {
            GainSource::Synthesised => "gains (synthesised)",
            GainSource::Given => "gains (given)",
        },
    );
    if g.sigma.iter().all(|x| x.is_finite()) {
        let _ = writeln!(
            s,
            "  σ_z1, σ_z2                    {:.6}, {:.6}",
            g.sigma[0], g.sigma[1]
        );
    }
    let _ = writeln!(
        s,
        "  κ                             [{} rad, {} rad/s, {} V²]",
        p.kappa[0], p.kappa[1], p.kappa[2]
    );
    let _ = writeln!(
        s,
        "  {:<6} {:<4} {:>14} {:>14}  result",
        "cond", "gain", "value", "bound"
    );
    for c in d.conditions.iter() {
        let _ = writeln!(
            s,
            "  {:<6} {:<4} {:>14.6e} {:>14.6e}  {}",
            c.label,
            c.gain,
            c.value,
            c.bound,
            yes(c.holds)
        );
    }
    let _ = writeln!(
        s,
        "\nprograms (closed-form block; op counts, transcendental calls before → after fusion)"
    );
    let programs = [
        Some(("controller", &d.controller)),
        d.controller_state.as_ref().map(|p| ("ctrl state", p)),
        d.controller_step.as_ref().map(|p| ("per sample", p)),
        Some(("plant", &d.plant)),
        Some(("γ family", &d.family)),
    ];
    for (name, prog) in programs.into_iter().flatten() {
        let c = prog.fallback.op_counts();
        let calls = c
            .calls
            .iter()
            .map(|(k, v)| format!("{k}×{v}"))
            .collect::<Vec<_>>()
            .join(" ");
        let _ = writeln!(
            s,
            "  {:<11} {:>5} arithmetic, {:>5} transcendental ({}), {} series variant(s)",
            name,
            c.arithmetic(),
            c.transcendental_label(),
            calls,
            prog.variants.len()
        );
    }
    let failures = d.failures();
    let _ = writeln!(
        s,
        "\nresult: {}",
        if failures.is_empty() {
            "all checks pass".to_string()
        } else {
            format!("{} check(s) FAIL", failures.len())
        }
    );
    s
}

/// A branch centre as the report prints it: `0` exactly, otherwise in degrees.
fn fmt_center(c: f64) -> String {
    if c == 0.0 {
        "0".to_string()
    } else {
        format!("{:.4}°", c.to_degrees())
    }
}

/// Spec text as the terminal may show it: control characters (ESC of an ANSI sequence, CR,
/// bidi and line separators) escaped as `\u{..}`, so a description cannot drive the terminal.
fn terminal_safe(text: &str) -> String {
    text.chars()
        .map(|c| {
            let bidi = matches!(c, '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}');
            if c.is_control() || bidi || matches!(c, '\u{2028}' | '\u{2029}') {
                c.escape_unicode().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}
