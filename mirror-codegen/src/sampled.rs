//! Sampled-data redesign of the drive: the law's u corrected for the zero-order hold on the
//! amplifier circuit, for a spec that declares `[controller] sample_rate_hz`.
//!
//! Every law is derived in continuous time and sets V̇_ap through V_sp = u + V_B. Under a
//! zero-order hold V_sp is held for a period T while V_ap relaxes towards it with the
//! circuit's time constant τ = 1/b, b = ∂V̇_ap/∂V_sp (1/(R·(Cp + C0·γ(θ))), taken from the
//! plant's own V̇_ap). Over one period the held drive then moves V_ap by
//! (V_sp − w)·(1 − e^(−a)) with a = b·T and w the V_sp at which V̇_ap = 0, not by the
//! (V_sp − w)·a that the continuous law intends: a gain error of 1 − (1 − e^(−a))/a, about
//! a/2 (1.7 % at 1 MHz, 15 % at 100 kHz on the built-ins), which biases every move. The
//! exact ZOH discretisation of the first-order circuit (w and b frozen over the period)
//! removes it:
//!
//! ```text
//! ρ(a) = a / (1 − e^(−a)),   u_s = u + (ρ − 1)·V̇_ap(x, u + V_B) / b
//! ```
//!
//! so that V_ap at the next sample is what the continuous law's rate would give over the
//! period. With the drive affine in V_sp (the strict-feedback stage checks it), the
//! correction is exact up to the variation of w and b within a period. Measured on the
//! built-in device, `flatness_feedback` at 1 kHz, ω measured, sampled at 1 MHz: the worst
//! |z1|/κ1 falls from 0.49 to 0.015 (`tests/sampled_design.rs`).

use std::collections::BTreeMap;

use mirror_symbolic::{Func, Graph, NodeId, SymbolId};

use crate::actuator::Quantities;
use crate::law::{LawDesign, LawStep};

/// Replaces the law's output `u` by its zero-order-hold correction for the period
/// `period` (s); `rhs_vap` is the plant's V̇_ap, affine in the drive symbol `input`
/// (V_sp), and `v_bias` is V_B. Adds the step to the law's steps, for `explain`.
pub(crate) fn compensate(
    g: &mut Graph,
    rhs_vap: NodeId,
    input: SymbolId,
    v_bias: f64,
    period: f64,
    q: Quantities,
    law: &mut LawDesign,
) {
    let Some(slot) = law.outputs.iter().position(|(n, _)| n == "u") else {
        return;
    };
    let u = law.outputs[slot].1;
    let vb = q.node(g, "V_B", v_bias);
    let vsp = g.add(u, vb);
    let mut at = BTreeMap::new();
    at.insert(input, vsp);
    // The rate of V_ap the continuous law asks for, and the drive gain b = 1/τ.
    let rate = g.substitute(rhs_vap, &at);
    let b = g.derivative(rhs_vap, input);
    let t_s = q.node(g, "T_s", period);
    let a = g.mul(b, t_s);
    let na = g.neg(a);
    let decay = g.call(Func::Exp, na);
    let one = g.constant(1.0);
    let gain = g.sub(one, decay);
    let rho = g.div(a, gain);
    let rho_1 = g.sub(rho, one);
    let lag = g.div(rate, b);
    let corr = g.mul(rho_1, lag);
    let u_s = g.add(u, corr);
    law.outputs[slot].1 = u_s;
    law.steps.push(LawStep::formed(
        "u_s",
        "u + (ρ − 1)·V̇_ap(x, u + V_B)/b, ρ = b·T_s/(1 − e^(−b·T_s)), b = ∂V̇_ap/∂V_sp",
        "the drive under the zero-order hold at T_s = 1/sample_rate_hz",
        u_s,
    ));
}
