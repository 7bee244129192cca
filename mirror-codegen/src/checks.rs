//! Stage 4, the design checks: γ and its derivatives at rest, the touch angles and the
//! structural assumption, the γ′ range, and the statics at the bias from the derived
//! strict-feedback form (ω = 0, ω̇ = 0 solved for v_ap: v_ap* = −f2(θ, 0)/g2(θ)).

use std::collections::BTreeMap;

use mirror_symbolic::{breakdown_points, lower, Evaluator, Graph, LowerOptions, Program};

use crate::actuator::{range_grid, Actuator};
use crate::design::{ensure_budget, Checks, DesignError};
use crate::diagnose::domain_problem;
use crate::strict_feedback::StrictFeedback;

/// Grid of the range checks (plus branch centres and switch-overs).
pub(crate) const GRID: usize = 4096;

/// θ ↦ v_ap*(θ), the static v_ap = V_ap² holding θ at the bias (may be negative), from the
/// strict-feedback form at rest (paper-corrections §13).
pub(crate) fn static_vap2(
    g: &mut Graph,
    act: &Actuator,
    form: &StrictFeedback,
) -> Result<Program, Vec<DesignError>> {
    let [theta_s, om_s, _] = act.states;
    let zero = g.constant(0.0);
    let mut at_rest = BTreeMap::new();
    at_rest.insert(om_s, zero);
    let free_rest = g.substitute(form.f[1], &at_rest);
    let slope_rest = g.substitute(form.g[1], &at_rest);
    let nf = g.neg(free_rest);
    let vstar = g.div(nf, slope_rest);
    lower(
        g,
        &[("theta".into(), theta_s)],
        &[("vap2".into(), vstar)],
        &act.branches,
        &LowerOptions::default(),
    )
    .map_err(|e| vec![DesignError::at("capacitance.gamma", e.to_string())])
}

/// Runs the checks of `act` (static V_ap from `static_vap2`); the law's own check,
/// `law_non_finite`, is filled in once the controller is lowered.
pub(crate) fn run(
    g: &mut Graph,
    act: &Actuator,
    static_vap2: &Program,
) -> Result<Checks, Vec<DesignError>> {
    let p = &act.params;
    let mut fam = Evaluator::new(&act.family);
    let (mut dmin, mut dmax) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut dgamma_finite = true;
    let mut gamma_min = [f64::INFINITY, 0.0];
    for t in range_grid(&act.family, p.theta_min, p.theta_max, GRID) {
        for x in [t, -t] {
            let v = fam.eval_vec(&[x])[0];
            // Non-finite values are diagnosed by the γ′ check (`domain`).
            if v.is_finite() && v < gamma_min[0] {
                gamma_min = [v, x];
            }
        }
        let d1 = fam.eval_vec(&[t])[1];
        if !d1.is_finite() {
            dgamma_finite = false;
            continue;
        }
        dmin = dmin.min(d1);
        dmax = dmax.max(d1);
    }
    let gz = fam.eval_vec(&[0.0]);
    let gamma_at_zero = [gz[0], gz[1], gz[2], gz[3]];
    let def = g.function(act.gamma).clone();
    let far = std::f64::consts::FRAC_PI_2 * 0.999;
    let pos = breakdown_points(g, def.body, def.var, 0.0, far);
    let touch_angle = pos
        .iter()
        .filter(|b| !b.removable && b.x > 0.0)
        .map(|b| b.x)
        .next();
    let neg = breakdown_points(g, def.body, def.var, -far, 0.0);
    ensure_budget(g, "capacitance.gamma", "the touch angles")?;
    let touch_angle_negative = neg
        .iter()
        .rev()
        .filter(|b| !b.removable && b.x < 0.0)
        .map(|b| -b.x)
        .next();
    // γ(θ) needs θ_max < touch and −θ_min < touch_negative; γ(−θ) mirrors that.
    let t_pos = touch_angle
        .unwrap_or(f64::INFINITY)
        .min(touch_angle_negative.unwrap_or(f64::INFINITY));
    let mut st = Evaluator::new(static_vap2);
    let (mut vmin, mut vmax) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut infeasible = 0;
    for i in 0..=GRID {
        let t = p.theta_min + (p.theta_max - p.theta_min) * i as f64 / GRID as f64;
        let v2 = st.eval_vec(&[t])[0];
        if v2.is_finite() && v2 >= 0.0 {
            let vv = v2.sqrt();
            vmin = vmin.min(vv);
            vmax = vmax.max(vv);
        } else {
            infeasible += 1;
        }
    }
    let domain = if dgamma_finite {
        None
    } else {
        let d1 = g.derivative(def.body, def.var);
        domain_problem(g, &[def.body], def.var, p.theta_min, p.theta_max)
            .map(|p| ("γ", p))
            .or_else(|| {
                domain_problem(g, &[d1], def.var, p.theta_min, p.theta_max).map(|p| ("γ′", p))
            })
    };
    Ok(Checks {
        gamma_at_zero,
        gamma0_is_one: (gamma_at_zero[0] - 1.0).abs() <= 1e-12,
        touch_angle,
        touch_angle_negative,
        structural_assumption_holds: act.span < t_pos,
        dgamma_range: [dmin, dmax],
        dgamma_ok: dgamma_finite && (dmin > 0.0 || dmax < 0.0),
        vap_static_range: [vmin, vmax],
        infeasible_static_angles: infeasible,
        law_non_finite: None,
        gamma_min,
        domain,
    })
}
