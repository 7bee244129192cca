//! The conventional baseline: flatness-based tracking with linear feedback on the errors.
//!
//! θ is a flat output of the strict-feedback form: θ̈ = f2 + g2·v_ap comes from the torque
//! (γ′), and θ‴ = a(x) + b(x)·V_sp from differentiating it once more along the plant (the
//! circuit equation, γ). The law imposes linear error dynamics on the flat output,
//!
//! ```text
//! θ‴ = y_d‴ − k2·(θ̈ − ÿ_d) − k1·(ω − ẏ_d) − k0·(θ − y_d),    V_sp = (θ‴ − a(x)) / b(x),
//! ```
//!
//! with the three error poles at −ω_b, ω_b = 2π·`bandwidth_hz` ((s + ω_b)³: k2 = 3ω_b,
//! k1 = 3ω_b², k0 = ω_b³), and u = V_sp − V_B. At zero error V_sp is the flatness
//! feedforward: V_ap² from the θ̈ equation, V_sp from the circuit equation. Nothing bounds
//! the errors: the monitored z_i are θ − y_d, ω − ẏ_d and V_ap² − v_d (v_d = the V_ap² that
//! gives ÿ_d at the measured state), and V = ½Σ(z_i/κ_i)².

use std::collections::BTreeMap;

use mirror_symbolic::{Graph, NodeId};

use super::{total_dt, ControlLaw, LawDesign, LawInput};
use crate::design::{Condition, Conditions, DesignError, GainSource, Gains, CONTROLLER_OUTPUTS};

/// Flatness-based tracking with linear error feedback, the conventional baseline.
pub struct FlatnessFeedback;

/// Default closed-loop bandwidth when `bandwidth_hz` is absent, Hz.
pub const DEFAULT_BANDWIDTH_HZ: f64 = 5000.0;

impl ControlLaw for FlatnessFeedback {
    fn name(&self) -> &'static str {
        "flatness_feedback"
    }

    fn summary(&self) -> &'static str {
        "flatness-based tracking: θ‴ from the model (γ), linear feedback on θ − y_d, ω − ẏ_d, \
         θ̈ − ÿ_d with three poles at −2π·bandwidth_hz; no constraint guarantee (the \
         conventional baseline)"
    }

    fn keys(&self) -> &'static [&'static str] {
        &["kappa", "bandwidth_hz"]
    }

    fn barrier_domain(&self) -> bool {
        false
    }

    fn controller_doc(&self) -> &'static str {
        "Flatness-based tracking controller: [u, z1 = θ − y_d, z2 = ω − ẏ_d, z3 = V_ap² − v_d, v_d] from the state and y_d…y_d‴, where θ‴ is imposed as y_d‴ − k2(θ̈ − ÿ_d) − k1 z2 − k0 z1 and v_d is the V_ap² that gives ÿ_d at the measured state."
    }

    fn lyapunov_doc(&self) -> &'static str {
        "Monitored error measure V = ½Σ(z_i/κ_i)² (the law has no barrier)."
    }

    fn gains_doc(&self) -> &'static str {
        "Gains [k0 (1/s³), k1 (1/s²), k2 (1/s)] of the flat output's error dynamics, poles at −2π·bandwidth_hz."
    }

    fn derive(&self, g: &mut Graph, input: &LawInput<'_>) -> Result<LawDesign, Vec<DesignError>> {
        let act = input.actuator;
        let form = input.form;
        let p = &act.params;
        let bw = input
            .spec
            .controller
            .bandwidth_hz
            .unwrap_or(DEFAULT_BANDWIDTH_HZ);
        let wb = 2.0 * std::f64::consts::PI * bw;
        // (s + ω_b)³ = s³ + k2 s² + k1 s + k0.
        let k = [wb * wb * wb, 3.0 * wb * wb, 3.0 * wb];
        let [theta_s, om_s, _] = act.states;
        let y: Vec<NodeId> = input.reference.iter().map(|&s| g.sym(s)).collect();
        let th = g.sym(theta_s);
        let om = g.sym(om_s);
        // Tracking errors of the flat output and its first two derivatives (θ̈ from the model).
        let e1 = g.sub(th, y[0]);
        let e2 = g.sub(om, y[1]);
        let e3 = g.sub(form.omega_dot, y[2]);
        // θ‴ = a(x) + b(x)·V_sp along the plant.
        let jerk = total_dt(g, input, form.omega_dot);
        let zero = g.constant(0.0);
        let mut at0 = BTreeMap::new();
        at0.insert(form.input, zero);
        let a = g.substitute(jerk, &at0);
        let b = g.derivative(jerk, form.input);
        // θ‴ := y_d‴ − k2 e3 − k1 e2 − k0 e1.
        let fb = [e1, e2, e3]
            .into_iter()
            .zip(k)
            .map(|(e, ki)| g.scale(-ki, e))
            .collect::<Vec<_>>();
        let mut terms = fb;
        terms.push(y[3]);
        let target = g.sum(&terms);
        let num = g.sub(target, a);
        let vsp = g.div(num, b);
        let vb = g.constant(p.v_bias);
        let u = g.sub(vsp, vb);
        // The v_ap that would give ÿ_d at the measured state, and the errors to monitor.
        let acc = g.sub(y[2], form.f[1]);
        let vd = g.div(acc, form.g[1]);
        let z3 = g.sub(form.x[2], vd);
        let mut v_terms = Vec::new();
        for (i, z) in [e1, e2, z3].into_iter().enumerate() {
            let zz = g.powi(z, 2);
            v_terms.push(g.scale(0.5 / (p.kappa[i] * p.kappa[i]), zz));
        }
        let lyapunov = g.sum(&v_terms);
        let outputs = CONTROLLER_OUTPUTS
            .iter()
            .map(|s| s.to_string())
            .zip([u, e1, e2, z3, vd])
            .collect();
        // The drive gain b = ∂θ‴/∂V_sp = g2·g3 must keep one sign: the strict-feedback signs.
        let invertible = form.signs.iter().all(|s| s.holds);
        let conditions = Conditions(vec![Condition {
            label: "(drive)",
            gain: "b",
            rule: "∂θ‴/∂V_sp = g2·g3 finite and of one sign on the range (g2 = ∂ω̇/∂v_ap, g3 = ∂v̇_ap/∂V_sp)",
            value: if invertible { 1.0 } else { 0.0 },
            bound: 1.0,
            holds: invertible,
        }]);
        Ok(LawDesign {
            outputs,
            lyapunov,
            gains: Gains {
                c: k,
                labels: ["k0 (1/s³)", "k1 (1/s²)", "k2 (1/s)"],
                sigma: [f64::NAN, f64::NAN],
                source: GainSource::Synthesised,
                loop_rate: wb,
            },
            conditions,
        })
    }
}
