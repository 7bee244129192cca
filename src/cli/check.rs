//! `mirror check`: the design report.

use clap::Args;
use mirror::analyze::{self, StaticParams};
use mirror::codegen::design::{Condition, GainSource};
use mirror::codegen::Design;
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
    json: bool,
}

/// Runs `mirror check`.
pub fn run(args: &CheckArgs) -> Result<i32, CliError> {
    let dev = load_unchecked(args.device.file.as_deref(), args.device.device.as_deref())?;
    if args.json {
        print_json(&report_json(&dev));
    } else {
        out!("{}", report_text(&dev));
    }
    // The report shows what holds and what fails; failed checks then exit 2 (bad input),
    // one line each at the spec key they concern.
    let failures = dev.design.failure_errors();
    if failures.is_empty() {
        Ok(0)
    } else {
        Err(CliError::inputs(
            failures.iter().map(|e| e.render(&dev.label)).collect(),
        ))
    }
}

fn ops_json(p: &Program) -> Value {
    let c = p.fallback.op_counts();
    json!({
        "arithmetic": c.arithmetic(),
        "transcendental": c.transcendental(),
        "add": c.add, "sub": c.sub, "mul": c.mul, "div": c.div, "neg": c.neg,
        "powi": c.powi, "powf": c.powf,
        "calls": c.calls,
        "variants": p.variants.len(),
    })
}

fn cond_json(c: &Condition) -> Value {
    json!({ "value": c.value, "bound": c.bound, "holds": c.holds })
}

/// The one-electrode, unbiased, static pull-in (model value, ERRATA 12), as JSON.
fn pull_in_json(dev: &Loaded) -> Value {
    let fam = dev.family();
    let p = StaticParams::from(&dev.design.params);
    match analyze::pull_in(&*fam, &p, dev.design.checks.touch_angle) {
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

/// The `check --json` document.
pub fn report_json(dev: &Loaded) -> Value {
    let d: &Design = &dev.design;
    let ch = &d.checks;
    let g = &d.gains;
    let co = &d.conditions;
    let p = &d.params;
    let branch = d.branch_at_zero().map(|b| {
        json!({
            "center": b.center,
            "radius_rad": b.radius,
            "terms": b.coeffs.len(),
            "max_order": b.max_order,
            "truncation": b.truncation,
            "agreement": b.agreement,
        })
    });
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
        "conditions": {
            "eq18": co.eq18.holds, "eq19": co.eq19.holds,
            "eq25": co.eq25.holds, "eq26": co.eq26.holds,
        },
        "condition_details": {
            "eq18": cond_json(&co.eq18), "eq19": cond_json(&co.eq19),
            "eq25": cond_json(&co.eq25), "eq26": cond_json(&co.eq26),
        },
        "vap_static_range_v": ch.vap_static_range,
        "infeasible_static_angles": ch.infeasible_static_angles,
        "series_branch_at_zero": branch,
        "params": {
            "c0_f": p.c0, "k": p.k, "j": p.j, "b": p.b, "omega_n": p.omega_n, "zeta": p.zeta,
            "r": p.r, "cp": p.cp, "v_bias": p.v_bias,
            "theta_range_rad": [p.theta_min, p.theta_max],
            "kappa": p.kappa, "k_barrier": p.kk,
        },
        "op_counts": {
            "controller": ops_json(&d.controller),
            "plant": ops_json(&d.plant),
            "gamma_family": ops_json(&d.family),
        },
        "failures": d.failures(),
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
        let _ = writeln!(s, "  {}", d.spec.description);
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
            "   (γ(0) ≠ 1: ERRATA 1, formulas evaluated as declared)"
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
        let fam = dev.family();
        match analyze::pull_in(&*fam, &StaticParams::from(p), ch.touch_angle) {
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
    match d.branch_at_zero() {
        Some(b) => {
            let agree = b
                .agreement
                .iter()
                .map(|a| format!("{a:.1e}"))
                .collect::<Vec<_>>()
                .join(", ");
            let _ = writeln!(
                s,
                "  series branch at θ = 0        radius {:.3e} rad, {} terms, agreement [{}]",
                b.radius,
                b.coeffs.len(),
                agree
            );
        }
        None => {
            let _ = writeln!(
                s,
                "  series branch at θ = 0        none (γ is regular at 0)"
            );
        }
    }
    let _ = writeln!(s, "\ncontroller");
    let _ = writeln!(
        s,
        "  {:<30}c1 = {:.6e}, c2 = {:.6e}, c3 = {:.6e}  (1/s)",
        match g.source {
            GainSource::Synthesised => "gains (synthesised)",
            GainSource::Given => "gains (given)",
        },
        g.c[0],
        g.c[1],
        g.c[2]
    );
    let _ = writeln!(
        s,
        "  σ_z1, σ_z2                    {:.6}, {:.6}",
        g.sigma[0], g.sigma[1]
    );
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
    let co = &d.conditions;
    for (n, gain, c) in [
        ("(18)", "c1", &co.eq18),
        ("(19)", "c2", &co.eq19),
        ("(25)", "c2", &co.eq25),
        ("(26)", "c3", &co.eq26),
    ] {
        let _ = writeln!(
            s,
            "  {:<6} {:<4} {:>14.6e} {:>14.6e}  {}",
            n,
            gain,
            c.value,
            c.bound,
            yes(c.holds)
        );
    }
    let _ = writeln!(s, "\nprograms (closed-form block; op counts)");
    for (name, prog) in [
        ("controller", &d.controller),
        ("plant", &d.plant),
        ("γ family", &d.family),
    ] {
        let c = prog.fallback.op_counts();
        let calls = c
            .calls
            .iter()
            .map(|(k, v)| format!("{k}×{v}"))
            .collect::<Vec<_>>()
            .join(" ");
        let _ = writeln!(
            s,
            "  {:<11} {:>5} arithmetic, {:>3} transcendental ({}), {} series variant(s)",
            name,
            c.arithmetic(),
            c.transcendental(),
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
