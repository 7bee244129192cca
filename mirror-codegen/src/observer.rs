//! Output feedback: an observer of the unmeasured ω (and, for the extended-state kind, of a
//! lumped torque disturbance d), derived from the plant's own ω̇ and combined with any law
//! by certainty equivalence.
//!
//! With e = θ − θ̂ (θ measured) and the model ω̇ = F(θ, ω, V_ap) of the actuator stage:
//!
//! ```text
//! high gain (Khalil):        θ̂̇ = ω̂ + l1·e,   ω̂̇ = F(θ, ω̂, V_ap) + l2·e
//!                            (s + ω_o)²: l1 = 2ω_o, l2 = ω_o²
//! extended state (Han, Gao): θ̂̇ = ω̂ + l1·e,   ω̂̇ = F(θ, ω̂, V_ap) + d̂ + l2·e,   d̂̇ = l3·e
//!                            (s + ω_o)³: l1 = 3ω_o, l2 = 3ω_o², l3 = ω_o³
//! ```
//!
//! In matrix form x̂̇ = f(x̂, y) + L·(y − C·x̂) with L = [l1, l2 (, l3)]ᵀ and C = [1, 0 (, 0)]:
//! the generated module has L and C as nalgebra `SMatrix` consts (`OBSERVER_L`,
//! `OBSERVER_C`) and the correction as `observer_correction`, while its kernels compute the
//! same terms l_i·e in scalar, CSE'd form.
//!
//! ω_o = 2π·`[observer] bandwidth_hz`, by default five times the law's fastest rate. For the
//! extended-state kind the law is derived on ω̇ = F + d (d constant), so that it cancels
//! the estimated disturbance; the law's outputs then take ω → ω̂ and d → d̂. The monitored
//! signals (z_i, α2 and V) keep the true ω, with the controller's estimates, because the
//! simulator that evaluates them knows the plant.

use std::collections::BTreeMap;

use mirror_symbolic::{Graph, NodeId, SymbolId};

use crate::design::{Condition, DesignError, Params};
use crate::law::{LawDesign, LawState};
use crate::spec::{Observer, ObserverKind};
use crate::strict_feedback::StrictFeedback;

/// How much faster than the law's fastest rate the default observer is.
pub const DEFAULT_SEPARATION: f64 = 5.0;
/// The smallest separation the time-scale check accepts (a heuristic, not a proof: the
/// high-gain observer's separation principle holds for ω_o large enough, with no computable
/// bound here).
pub const MIN_SEPARATION: f64 = 3.0;

/// The observer's symbols: θ̂, ω̂ and, for the extended-state kind, the disturbance d (in the
/// law's form) and its estimate d̂.
pub(crate) struct ObserverSymbols {
    kind: ObserverKind,
    theta_hat: SymbolId,
    omega_hat: SymbolId,
    d: Option<(SymbolId, SymbolId)>,
}

/// The strict-feedback form the law is derived on: the plant's, plus the lumped disturbance
/// d in ω̇ for the extended-state kind.
pub(crate) fn prepare(
    g: &mut Graph,
    form: &StrictFeedback,
    observer: &Observer,
) -> (StrictFeedback, ObserverSymbols) {
    let theta_hat = g.symbol("theta_hat");
    let omega_hat = g.symbol("omega_hat");
    let mut f = form.clone();
    let d = match observer.kind {
        ObserverKind::HighGain => None,
        ObserverKind::ExtendedState => {
            let d = g.symbol("d");
            let dn = g.sym(d);
            f.omega_dot = g.add(form.omega_dot, dn);
            f.f[1] = g.add(form.f[1], dn);
            Some((d, g.symbol("d_hat")))
        }
    };
    (
        f,
        ObserverSymbols {
            kind: observer.kind,
            theta_hat,
            omega_hat,
            d,
        },
    )
}

/// What [`attach`] adds to a design.
pub(crate) struct Attached {
    /// The monitored outputs (`z1`, `z2`, `z3`, `alpha2`) with the true ω.
    pub monitor: Vec<(String, NodeId)>,
    /// The time-scale separation check.
    pub condition: Condition,
    /// ω_o, rad/s.
    pub omega_o: f64,
    /// The observer gains l1, l2 (, l3): the column of the gain matrix L.
    pub gains: Vec<f64>,
}

/// Adds the observer's states to `law`, replaces ω (and d) in the law's outputs by the
/// estimates, and keeps the true-state outputs for monitoring.
pub(crate) fn attach(
    g: &mut Graph,
    plant_form: &StrictFeedback,
    states: [SymbolId; 3],
    syms: &ObserverSymbols,
    observer: &Observer,
    params: &Params,
    law: &mut LawDesign,
) -> Result<Attached, Vec<DesignError>> {
    let [theta_s, om_s, _] = states;
    let loop_rate = law.gains.loop_rate;
    let omega_o = match observer.bandwidth_hz {
        Some(hz) => 2.0 * std::f64::consts::PI * hz,
        None => DEFAULT_SEPARATION * loop_rate,
    };
    if !(omega_o.is_finite() && omega_o > 0.0) {
        return Err(vec![DesignError::at(
            "observer.bandwidth_hz",
            format!("the observer bandwidth ω_o = {omega_o:e} rad/s must be finite and positive"),
        )]);
    }
    // Monitored signals: the true ω, the controller's disturbance estimate.
    let mut to_monitor = BTreeMap::new();
    let mut to_estimate = BTreeMap::new();
    let om_hat = g.sym(syms.omega_hat);
    to_estimate.insert(om_s, om_hat);
    if let Some((d, d_hat)) = syms.d {
        let dh = g.sym(d_hat);
        to_monitor.insert(d, dh);
        to_estimate.insert(d, dh);
    }
    let monitor = law
        .outputs
        .iter()
        .skip(1)
        .map(|(n, e)| (n.clone(), g.substitute(*e, &to_monitor)))
        .collect();
    for (_, e) in law.outputs.iter_mut() {
        *e = g.substitute(*e, &to_estimate);
    }
    law.lyapunov = g.substitute(law.lyapunov, &to_monitor);
    for s in law.states.iter_mut() {
        s.derivative = g.substitute(s.derivative, &to_estimate);
    }
    // The observer, driven by the plant's ω̇ at (θ, ω̂, V_ap).
    let th = g.sym(theta_s);
    let th_hat = g.sym(syms.theta_hat);
    let e = g.sub(th, th_hat);
    let model = g.substitute(plant_form.omega_dot, &to_estimate);
    let (l, names): (Vec<f64>, &[&str]) = match syms.kind {
        ObserverKind::HighGain => (vec![2.0 * omega_o, omega_o * omega_o], &["l1", "l2"]),
        ObserverKind::ExtendedState => (
            vec![3.0 * omega_o, 3.0 * omega_o * omega_o, omega_o.powi(3)],
            &["l1", "l2", "l3"],
        ),
    };
    let le: Vec<NodeId> = l
        .iter()
        .zip(names.iter())
        .map(|(&li, name)| {
            // Named, so that generated code reads `OBSERVER_GAINS[i]` and a bandwidth change
            // diffs as the consts it changes.
            let c = crate::actuator::Quantities::Values.node(g, name, li);
            g.mul(c, e)
        })
        .collect();
    let th_dot = g.add(om_hat, le[0]);
    let mut om_terms = vec![model, le[1]];
    if let Some((_, d_hat)) = syms.d {
        om_terms.push(g.sym(d_hat));
    }
    let om_dot = g.sum(&om_terms);
    let theta_scale = params.theta_max.max(-params.theta_min);
    law.states.push(LawState {
        name: "theta_hat".into(),
        symbol: syms.theta_hat,
        derivative: th_dot,
        initial: 0.0,
        scale: theta_scale,
        unit: "rad",
        doc: "observer estimate of θ".into(),
    });
    law.states.push(LawState {
        name: "omega_hat".into(),
        symbol: syms.omega_hat,
        derivative: om_dot,
        initial: 0.0,
        scale: params.omega_n * theta_scale,
        unit: "rad/s",
        doc: "observer estimate of ω".into(),
    });
    if let Some((_, d_hat)) = syms.d {
        law.states.push(LawState {
            name: "d_hat".into(),
            symbol: d_hat,
            derivative: le[2],
            initial: 0.0,
            scale: params.omega_n * params.omega_n * theta_scale,
            unit: "rad/s²",
            doc: "extended-state estimate of the lumped disturbance in ω̇".into(),
        });
    }
    let mut inputs: Vec<(&'static str, f64)> = vec![("ω_o", omega_o)];
    inputs.extend(names.iter().copied().zip(l.iter().copied()));
    inputs.push(("fastest law rate", loop_rate));
    law.gains
        .inputs
        .push(("observer ω_o = 2π·bandwidth_hz (rad/s)", omega_o));
    let bound = MIN_SEPARATION * loop_rate;
    Ok(Attached {
        monitor,
        condition: Condition {
            label: "(obs)",
            gain: "ω_o",
            rule: "ω_o ≥ 3 × the law's fastest rate (time-scale separation, a heuristic)",
            value: omega_o,
            bound,
            holds: omega_o >= bound,
            inputs,
        },
        omega_o,
        gains: l,
    })
}
