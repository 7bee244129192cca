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

use super::{total_dt, ControlLaw, LawDesign, LawInput, LawStep};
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
        let form = input.form;
        let p = input.params;
        let q = input.quantities;
        let bw = input
            .spec
            .controller
            .bandwidth_hz
            .unwrap_or(DEFAULT_BANDWIDTH_HZ);
        let wb = 2.0 * std::f64::consts::PI * bw;
        // (s + ω_b)³ = s³ + k2 s² + k1 s + k0.
        let k = [wb * wb * wb, 3.0 * wb * wb, 3.0 * wb];
        let [theta_s, om_s, _] = input.states;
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
            .zip(["k0", "k1", "k2"])
            .map(|((e, ki), name)| {
                let kn = q.node(g, name, ki);
                let nk = g.neg(kn);
                g.mul(nk, e)
            })
            .collect::<Vec<_>>();
        let mut terms = fb;
        terms.push(y[3]);
        let target = g.sum(&terms);
        let num = g.sub(target, a);
        let vsp = g.div(num, b);
        let vb = q.node(g, "V_B", p.v_bias);
        let u = g.sub(vsp, vb);
        // The v_ap that would give ÿ_d at the measured state, and the errors to monitor.
        let acc = g.sub(y[2], form.f[1]);
        let vd = g.div(acc, form.g[1]);
        let z3 = g.sub(form.x[2], vd);
        let mut v_terms = Vec::new();
        for (i, z) in [e1, e2, z3].into_iter().enumerate() {
            let zz = g.powi(z, 2);
            let ka = q.node(g, &format!("κ{}", i + 1), p.kappa[i]);
            let ka2 = g.powi(ka, 2);
            let inv = g.powi(ka2, -1);
            let half = g.constant(0.5);
            v_terms.push(g.product(&[half, inv, zz]));
        }
        let lyapunov = g.sum(&v_terms);
        let outputs = CONTROLLER_OUTPUTS
            .iter()
            .map(|s| s.to_string())
            .zip([u, e1, e2, z3, vd])
            .collect();
        let steps = vec![
            LawStep::formed("z1", "θ − y_d", "the flat output's error", e1),
            LawStep::formed("z2", "ω − ẏ_d", "its derivative's error", e2),
            LawStep::formed("e3", "ω̇ − ÿ_d", "θ̈ from the model", e3),
            LawStep::time_derivative("θ‴", "of θ̈ = ω̇", form.omega_dot, jerk),
            LawStep::formed("a(x)", "θ‴ at V_sp = 0", "θ‴ = a(x) + b(x)·V_sp", a),
            LawStep::formed("b(x)", "∂θ‴/∂V_sp", "θ‴ = a(x) + b(x)·V_sp", b),
            LawStep::formed(
                "V_sp",
                "(y_d‴ − k2·e3 − k1·z2 − k0·z1 − a(x))/b(x)",
                "imposed error dynamics (s + ω_b)³",
                vsp,
            ),
            LawStep::formed("u", "V_sp − V_B", "the amplifier's set-point", u),
            LawStep::formed("v_d", "(ÿ_d − f2)/g2", "the V_ap² that gives ÿ_d", vd),
            LawStep::formed("z3", "v_ap − v_d", "monitored", z3),
            LawStep::formed("V", "½·Σ_i (z_i/κ_i)²", "monitored error measure", lyapunov),
        ];
        // The drive gain b = ∂θ‴/∂V_sp = g2·g3 must keep one sign: the strict-feedback signs.
        let invertible = form.signs.iter().all(|s| s.holds);
        let conditions = Conditions(vec![Condition {
            label: "(drive)",
            gain: "b",
            rule: "∂θ‴/∂V_sp = g2·g3 finite and of one sign on the range (g2 = ∂ω̇/∂v_ap, g3 = ∂v̇_ap/∂V_sp)",
            value: if invertible { 1.0 } else { 0.0 },
            bound: 1.0,
            holds: invertible,
            inputs: Vec::new(),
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
                rules: ["k0 = ω_b³", "k1 = 3·ω_b²", "k2 = 3·ω_b"],
                inputs: vec![("bandwidth_hz", bw), ("ω_b = 2π·bandwidth_hz", wb)],
            },
            conditions,
            steps,
            states: Vec::new(),
        })
    }
}
