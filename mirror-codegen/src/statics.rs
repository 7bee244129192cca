//! The statics of a design as lowered programs, derived from the actuator stage: the plant
//! (1), (6), (7) is re-derived with the fixed electrode's voltage V_B as a program input
//! ([`Quantities::ValuesExcept`]), and the static quantities are its own expressions at
//! ω = 0. No torque balance is written by hand: the analyses of `mirror analyze` (pull-in,
//! the static curve, spring softening, the Fig. 5 sweep) evaluate these programs.
//!
//! The program maps (θ, V_B) to [`STATICS_OUTPUTS`]:
//! - `vap2`: the static v_ap = V_ap² holding θ, −f2/g2 at ω = 0 (may be negative: no real
//!   V_ap holds θ);
//! - `held_slope`: −J·∂ω̇/∂θ at ω = 0 with V_ap held at √vap2, the stiffness of the static
//!   equilibrium (≤ 0: it has lost stability, the pull-in);
//! - `bias_slope`: the same with V_ap = V_B (the amplifier electrode at the bias), whose value
//!   at θ = 0 is the effective stiffness k_eff (at V_B = 0, k);
//! - `bias_softening`: −½·∂(bias_slope)/∂V_B at V_B, divided by V_B (so that
//!   bias_slope(0, V_B) = k − bias_softening·V_B²; evaluated at V_B = 1).

use std::collections::BTreeMap;

use mirror_symbolic::{lower, Graph, LowerOptions, Program};

use crate::actuator::{plant_equations, Actuator, Quantities};
use crate::design::{staged, DesignError};

/// Names of the statics program's inputs.
pub const STATICS_INPUTS: [&str; 2] = ["theta", "vb"];
/// Names of the statics program's outputs.
pub const STATICS_OUTPUTS: [&str; 4] = ["vap2", "held_slope", "bias_slope", "bias_softening"];

/// The statics program of `act` (see the module docs), derived on `g` (a scratch copy of the
/// design's graph: nothing here reaches the emitted code).
pub(crate) fn derive(g: &mut Graph, act: &Actuator) -> Result<Program, Vec<DesignError>> {
    let key = "capacitance.gamma";
    let p = &act.params;
    let eq = plant_equations(g, act.gamma, p, Quantities::ValuesExcept("V_B"));
    let vb_s = g.symbol("V_B");
    let form = crate::strict_feedback::symbolic(g, eq.states, eq.rhs, eq.torque, eq.input)?;
    let [theta_s, om_s, v_s] = eq.states;
    let zero = g.constant(0.0);
    let mut at_rest = BTreeMap::new();
    at_rest.insert(om_s, zero);
    // The static v_ap from the form: ω̇ = f2 + g2·v_ap = 0 at ω = 0.
    let f2 = g.substitute(form.f[1], &at_rest);
    let g2 = g.substitute(form.g[1], &at_rest);
    let nf = g.neg(f2);
    let vap2 = g.div(nf, g2);
    // The restoring stiffness −J·∂ω̇/∂θ at ω = 0, V_ap held.
    let j = g.constant(p.j);
    let domega = g.substitute(eq.rhs[1], &at_rest);
    let dd = g.derivative(domega, theta_s);
    let jd = g.mul(j, dd);
    let slope = g.neg(jd);
    let half = g.constant(0.5);
    let mut held = BTreeMap::new();
    held.insert(v_s, g.powf(vap2, half));
    let held_slope = g.substitute(slope, &held);
    let vb = g.sym(vb_s);
    let mut at_bias = BTreeMap::new();
    at_bias.insert(v_s, vb);
    let bias_slope = g.substitute(slope, &at_bias);
    let dvb = g.derivative(bias_slope, vb_s);
    let m_half = g.constant(-0.5);
    let sv = g.mul(m_half, dvb);
    let softening = g.div(sv, vb);
    let outputs: Vec<(String, _)> = STATICS_OUTPUTS
        .iter()
        .map(|n| n.to_string())
        .zip([vap2, held_slope, bias_slope, softening])
        .collect();
    let inputs = [("theta".to_string(), theta_s), ("vb".to_string(), vb_s)];
    let r = lower(
        g,
        &inputs,
        &outputs,
        &act.branches,
        &LowerOptions::default(),
    );
    staged(g, key, "the statics", r, |e| {
        vec![DesignError::at(key, e.to_string())]
    })
}
