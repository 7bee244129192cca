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
///
/// Steps 1 and 2 are formed when the form is extracted; step 3, the only one involving the
/// drive, is formed on demand by [`StrictFeedback::drive_step`] when a law reaches it. The
/// order in which nodes enter the graph is the evaluation order of the emitted code (sums
/// are sorted by node id), so each stage creates its nodes in derivation order, and the
/// sign checks work on a scratch copy of the graph.
#[derive(Clone)]
pub struct StrictFeedback {
    /// x1 = θ, x2 = ω, x3 = v_ap as expressions of the measured states (θ, ω, V_ap).
    pub x: [NodeId; 3],
    /// Drift terms f1 = 0 and f2(θ, ω) (f3: [`StrictFeedback::drive_step`]).
    pub f: [NodeId; 2],
    /// Input gains g1 = ∂θ̇/∂ω = 1 and g2(θ) = ∂ω̇/∂v_ap (g3: [`StrictFeedback::drive_step`]).
    pub g: [NodeId; 2],
    /// ω̇ as a function of (θ, ω, V_ap), for total time derivatives.
    pub omega_dot: NodeId,
    /// V̇_ap as a function of (θ, ω, V_ap, V_sp).
    pub vap_dot: NodeId,
    /// The electrostatic torque T_e(θ, V_ap) of the actuator stage (the adaptive law
    /// separates it from the uncertain mechanics).
    pub torque: NodeId,
    /// The drive input V_sp.
    pub input: SymbolId,
    /// The sign of g2 over [θ_min, θ_max] and of g3 there at V_ap = V_B.
    pub signs: [GainSign; 2],
    /// max |g2| over [θ_min, θ_max] (the cross term of the ω and v_ap steps).
    pub g2_abs_max: f64,
}

impl StrictFeedback {
    /// Step 3, v̇_ap = f3(θ, ω, V_ap) + g3(θ, V_ap)·V_sp with v̇_ap = 2·V_ap·V̇_ap: (f3, g3).
    /// Idempotent (the graph is hash-consed).
    pub fn drive_step(&self, g: &mut Graph) -> (NodeId, NodeId) {
        drive_step(g, self.x[2], self.vap_dot, self.input)
    }
}

fn drive_step(g: &mut Graph, v2: NodeId, vap_dot: NodeId, input: SymbolId) -> (NodeId, NodeId) {
    // V_ap itself: x3 = V_ap², so take the base of the square.
    let v = match g.node(v2) {
        mirror_symbolic::Node::Pow(b, 2) => *b,
        _ => unreachable!("x3 is V_ap²"),
    };
    let two_v = g.scale(2.0, v);
    let dvap2 = g.mul(two_v, vap_dot);
    let g3 = g.derivative(dvap2, input);
    let zero = g.constant(0.0);
    let mut at0sp = BTreeMap::new();
    at0sp.insert(input, zero);
    let f3 = g.substitute(dvap2, &at0sp);
    (f3, g3)
}

/// Extracts the strict-feedback form of `act`'s plant on `g`.
pub(crate) fn extract(g: &mut Graph, act: &Actuator) -> Result<StrictFeedback, Vec<DesignError>> {
    let key = "capacitance.gamma";
    let mut form = symbolic(g, act.states, act.rhs, act.torque, act.input)?;
    // Step 3 and the signs on a scratch copy: checking adds nothing to the design's graph.
    let mut scratch = g.clone();
    let (_, g3) = drive_step(&mut scratch, form.x[2], form.vap_dot, act.input);
    if scratch.depends_on(g3, act.input) {
        return Err(vec![DesignError::at(
            key,
            "v̇_ap is not affine in the drive V_sp: not a strict-feedback form",
        )]);
    }
    let (signs, g2_abs_max) = gain_signs(&mut scratch, act, [form.f[1], form.g[1]], g3)?;
    form.signs = signs;
    form.g2_abs_max = g2_abs_max;
    Ok(form)
}

/// The form's expressions of a plant with states `states` (θ, ω, V_ap), right-hand sides
/// `rhs` and input `input`, without the numeric sign checks (`signs` hold, `g2_abs_max` is
/// NaN): what [`extract`] starts from, and what the explanation prints.
pub(crate) fn symbolic(
    g: &mut Graph,
    states: [SymbolId; 3],
    rhs: [NodeId; 3],
    torque: NodeId,
    input: SymbolId,
) -> Result<StrictFeedback, Vec<DesignError>> {
    let key = "capacitance.gamma";
    let [theta_s, om_s, v_s] = states;
    let [dtheta, domega, dv] = rhs;
    let om = g.sym(om_s);
    // x1 = θ: θ̇ = ω exactly (g1 = 1, f1 = 0).
    if dtheta != om {
        return Err(vec![DesignError::at(
            key,
            "θ̇ is not ω: not a strict-feedback form",
        )]);
    }
    // x3 = v_ap = V_ap²: ω̇(θ, ω, v_ap) with V_ap = √v_ap (the V_ap > 0 branch).
    let half = g.constant(0.5);
    let vap2_s = g.symbol("v_ap");
    let vap2 = g.sym(vap2_s);
    let mut sub_v = BTreeMap::new();
    sub_v.insert(v_s, g.powf(vap2, half));
    let domega_v = g.substitute(domega, &sub_v);
    let g2 = g.derivative(domega_v, vap2_s); // ∂ω̇/∂v_ap = C0 γ′/(2J)
    let zero = g.constant(0.0);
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
    let one = g.constant(1.0);
    let v = g.sym(v_s);
    let x = [g.sym(theta_s), om, g.powi(v, 2)];
    let holds = |state| GainSign {
        state,
        range: [f64::NAN, f64::NAN],
        holds: true,
        first_failure: None,
    };
    Ok(StrictFeedback {
        x,
        f: [zero, f2],
        g: [one, g2],
        omega_dot: domega,
        vap_dot: dv,
        torque,
        input,
        signs: [holds("omega"), holds("vap")],
        g2_abs_max: f64::NAN,
    })
}

/// The signs of g2(θ) and g3(θ, V_B) (one-sided: g3 at the static V_ap(θ)) over the range
/// grid, and max |g2|.
fn gain_signs(
    g: &mut Graph,
    act: &Actuator,
    [f2, g2]: [NodeId; 2],
    g3: NodeId,
) -> Result<([GainSign; 2], f64), Vec<DesignError>> {
    let [theta_s, om_s, v_s] = act.states;
    let p = &act.params;
    let zero = g.constant(0.0);
    // g3 ∝ V_ap: at V_ap = V_B with a bias electrode; without one, V_B = 0 would make it
    // vanish everywhere, so at the static V_ap(θ) = √(−f2/g2) that holds θ (ω = 0).
    let vb = if p.bias_electrode {
        g.constant(p.v_bias)
    } else {
        let mut at_rest = BTreeMap::new();
        at_rest.insert(om_s, zero);
        let f2 = g.substitute(f2, &at_rest);
        let nf = g.neg(f2);
        let v2 = g.div(nf, g2);
        let half = g.constant(0.5);
        g.powf(v2, half)
    };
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
    let sign = |state| GainSign {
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
