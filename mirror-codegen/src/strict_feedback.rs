//! Stage 2, the strict-feedback form (8): with x = (θ, ω, v_ap = V_ap²),
//!
//! ```text
//! ẋ1 = f1 + g1·x2,   ẋ2 = f2(θ, ω) + g2(θ)·x3,   ẋ3 = f3(θ, ω, V_ap) + g3(θ, V_ap)·V_sp,
//! ```
//!
//! extracted from the actuator's plant by symbolic differentiation: g_i = ∂ẋ_i/∂x_{i+1} and
//! f_i = ẋ_i at x_{i+1} = 0. Affinity is checked (g_i must not depend on x_{i+1}), and so is
//! the sign of g_i over the operating range; a law divides by g2 and g3.

use std::collections::BTreeMap;

use mirror_symbolic::{lower, Evaluator, Graph, LowerOptions, NodeId, SymbolId};

use crate::actuator::{range_grid, Actuator};
use crate::design::DesignError;

/// The sign of one g_i over the operating range.
#[derive(Clone, Debug, PartialEq)]
pub struct GainSign {
    /// The state whose equation g_i multiplies into (`omega`: g2 multiplies v_ap into ω̇).
    pub state: &'static str,
    /// [min, max] of g_i over the range grid (at V_ap = V_B for g3).
    pub range: [f64; 2],
    /// g_i is finite and of one strict sign on the whole range.
    pub holds: bool,
    /// The first angle of the grid where it is zero, of the other sign, or not finite, rad.
    pub first_failure: Option<f64>,
}

/// The strict-feedback form of a plant.
pub struct StrictFeedback {
    /// x1 = θ, x2 = ω, x3 = v_ap as expressions of the measured states (θ, ω, V_ap).
    pub x: [NodeId; 3],
    /// Drift terms f1, f2, f3.
    pub f: [NodeId; 3],
    /// Input gains g1 = ∂θ̇/∂ω, g2 = ∂ω̇/∂v_ap, g3 = ∂v̇_ap/∂V_sp.
    pub g: [NodeId; 3],
    /// ω̇ as a function of (θ, ω, V_ap), for total time derivatives.
    pub omega_dot: NodeId,
    /// V̇_ap as a function of (θ, ω, V_ap, V_sp).
    pub vap_dot: NodeId,
    /// The sign of g2 over [θ_min, θ_max] and of g3 there at V_ap = V_B.
    pub signs: [GainSign; 2],
    /// max |g2| over [θ_min, θ_max] (the cross term of the ω and v_ap steps).
    pub g2_abs_max: f64,
}

/// Extracts the strict-feedback form of `act`'s plant on `g`.
pub(crate) fn extract(g: &mut Graph, act: &Actuator) -> Result<StrictFeedback, Vec<DesignError>> {
    let key = "capacitance.gamma";
    let [theta_s, om_s, v_s] = act.states;
    let [dtheta, domega, dv] = act.rhs;
    let v = g.sym(v_s);
    let om = g.sym(om_s);
    let half = g.constant(0.5);
    let zero = g.constant(0.0);
    // x1 = θ: θ̇ = ω exactly (g1 = 1, f1 = 0).
    let g1 = g.derivative(dtheta, om_s);
    let mut at_om0 = BTreeMap::new();
    at_om0.insert(om_s, zero);
    let f1 = g.substitute(dtheta, &at_om0);
    if g.as_const(g1).is_none() || g.depends_on(f1, om_s) {
        return Err(vec![DesignError::at(
            key,
            "θ̇ is not affine in ω with a constant gain: not a strict-feedback form",
        )]);
    }
    // x3 = v_ap = V_ap²: ω̇(θ, ω, v_ap) with V_ap = √v_ap (the V_ap > 0 branch).
    let vap2_s = g.symbol("v_ap");
    let vap2 = g.sym(vap2_s);
    let mut sub_v = BTreeMap::new();
    sub_v.insert(v_s, g.powf(vap2, half));
    let domega_v = g.substitute(domega, &sub_v);
    let g2 = g.derivative(domega_v, vap2_s); // ∂ω̇/∂v_ap = C0 γ′/(2J)
    let mut at0 = BTreeMap::new();
    at0.insert(vap2_s, zero);
    let f2 = g.substitute(domega_v, &at0);
    if g.depends_on(g2, vap2_s) || g.depends_on(g2, om_s) {
        return Err(vec![DesignError::at(
            key,
            "ω̇ is not affine in v_ap = V_ap² (∂ω̇/∂v_ap depends on v_ap or ω): the electrode \
             torque must be ½·C′(θ)·V_ap²",
        )]);
    }
    // v̇_ap = 2 V_ap V̇_ap, affine in V_sp.
    let two_v = g.scale(2.0, v);
    let dvap2 = g.mul(two_v, dv);
    let g3 = g.derivative(dvap2, act.input);
    let mut at0sp = BTreeMap::new();
    at0sp.insert(act.input, zero);
    let f3 = g.substitute(dvap2, &at0sp);
    if g.depends_on(g3, act.input) {
        return Err(vec![DesignError::at(
            key,
            "v̇_ap is not affine in the drive V_sp: not a strict-feedback form",
        )]);
    }
    let x = [g.sym(theta_s), om, g.powi(v, 2)];
    let (signs, g2_abs_max) = gain_signs(g, act, g2, g3)?;
    Ok(StrictFeedback {
        x,
        f: [f1, f2, f3],
        g: [g1, g2, g3],
        omega_dot: domega,
        vap_dot: dv,
        signs,
        g2_abs_max,
    })
}

/// The signs of g2(θ) and g3(θ, V_B) over the range grid, and max |g2|.
fn gain_signs(
    g: &mut Graph,
    act: &Actuator,
    g2: NodeId,
    g3: NodeId,
) -> Result<([GainSign; 2], f64), Vec<DesignError>> {
    let [theta_s, om_s, v_s] = act.states;
    let p = &act.params;
    let vb = g.constant(p.v_bias);
    let zero = g.constant(0.0);
    let mut at = BTreeMap::new();
    at.insert(v_s, vb);
    at.insert(om_s, zero);
    let g3_at = g.substitute(g3, &at);
    let prog = lower(
        g,
        &[("theta".into(), theta_s)],
        &[("g2".into(), g2), ("g3".into(), g3_at)],
        &act.branches,
        &LowerOptions::default(),
    )
    .map_err(|e| vec![DesignError::at("capacitance.gamma", e.to_string())])?;
    let mut ev = Evaluator::new(&prog);
    let mut sign = |state| GainSign {
        state,
        range: [f64::INFINITY, f64::NEG_INFINITY],
        holds: true,
        first_failure: None,
    };
    let mut s = [sign("omega"), sign("vap")];
    let mut g2_abs_max: f64 = 0.0;
    let mut reference = [0.0f64; 2];
    for t in range_grid(&act.family, p.theta_min, p.theta_max, 4096) {
        let vals = ev.eval_vec(&[t]);
        for (i, &x) in vals.iter().enumerate() {
            let si = &mut s[i];
            if x.is_finite() {
                si.range = [si.range[0].min(x), si.range[1].max(x)];
            }
            if reference[i] == 0.0 && x.is_finite() {
                reference[i] = x.signum();
            }
            let bad = !x.is_finite() || x == 0.0 || x.signum() != reference[i];
            if bad && si.holds {
                si.holds = false;
                si.first_failure = Some(t);
            }
        }
        if vals[0].is_finite() {
            g2_abs_max = g2_abs_max.max(vals[0].abs());
        }
    }
    Ok((s, g2_abs_max))
}
