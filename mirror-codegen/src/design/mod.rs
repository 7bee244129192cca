//! From a device spec to a checked design, in four stages with typed hand-offs:
//!
//! 1. [`actuator`](crate::actuator): electrodes and drive → the plant (7) with named states;
//! 2. [`strict_feedback`](crate::strict_feedback): the form (8), f_i and g_i extracted
//!    symbolically, affinity and the sign of g_i checked;
//! 3. [`law`](mod@crate::law): the control law chosen by name derives u, the monitored signals,
//!    its gains and its gain conditions from the form (every bound from the symbolic g_i);
//! 4. [`checks`](crate::checks): γ at rest, touch angles, γ′ range, statics.
//!
//! Nothing here is a hand-derived formula: the torque comes from differentiating the
//! electrode capacitances, the electrical equation from the circuit, the law by solving the
//! affine strict-feedback form for the backstepping targets, and every time derivative is a
//! total derivative along the plant and the reference.

use std::collections::BTreeMap;

use mirror_symbolic::{
    lower, parse_str, Graph, LowerOptions, NodeId, Program, Scope, SeriesBranch, SymbolId,
};

pub use crate::diagnose::DomainProblem;
use crate::law::LawInput;
use crate::spec::{C0Spec, DeviceSpec};

mod failures;
mod types;
pub use types::*;

pub use crate::actuator::{PLANT_INPUTS, PLANT_OUTPUTS};

/// The identifiers of an expression's text, in order (numbers such as `1e-5` are skipped):
/// the names it may refer to.
fn identifiers(text: &str) -> impl Iterator<Item = &str> {
    let b = text.as_bytes();
    let mut i = 0;
    std::iter::from_fn(move || {
        while i < b.len() {
            let start = i;
            let c = b[i];
            if c.is_ascii_alphabetic() || c == b'_' || c.is_ascii_digit() {
                while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_' || b[i] == b'.')
                {
                    if b[i] == b'.' && !c.is_ascii_digit() {
                        break;
                    }
                    i += 1;
                }
                if !c.is_ascii_digit() {
                    return text.get(start..i);
                }
            } else {
                i += 1;
            }
        }
        None
    })
}

/// The prefix of a geometry parameter's symbol when the geometry enters as symbols.
pub(crate) const GEOMETRY_PREFIX: &str = "geometry.";

/// Parses the spec's expressions into a graph: geometry values (or symbols
/// `geometry.NAME`, for the explanation; C0 is then NaN), helpers (any order, no cycles),
/// γ and C0.
pub(crate) fn build_expressions(
    spec: &DeviceSpec,
    g: &mut Graph,
    geometry: crate::actuator::Quantities,
) -> Result<(NodeId, f64, Scope), Vec<DesignError>> {
    let mut scope = Scope::new();
    for p in &spec.geometry {
        // The geometry is γ's: constants (folded into γ's series) or, for the explanation,
        // symbols.
        let c = match geometry {
            crate::actuator::Quantities::Values | crate::actuator::Quantities::ValuesExcept(_) => {
                g.constant(p.value)
            }
            crate::actuator::Quantities::Symbols => g.var(&format!("{GEOMETRY_PREFIX}{}", p.name)),
        };
        scope.insert(p.name.clone(), c);
    }
    let theta = g.var("theta");
    scope.insert("theta".into(), theta);
    // Helpers may refer to each other in any order: each is parsed once, after the helpers
    // its text names (file order among those ready). A helper whose dependency failed is
    // skipped (that failure is reported); what never becomes ready is a definition cycle.
    let helpers = &spec.helpers;
    let index: BTreeMap<&str, usize> = helpers
        .iter()
        .enumerate()
        .map(|(i, h)| (h.name.as_str(), i))
        .collect();
    let deps: Vec<Vec<usize>> = helpers
        .iter()
        .map(|h| {
            let mut d: Vec<usize> = identifiers(&h.value.text)
                .filter_map(|n| index.get(n).copied())
                .collect();
            d.sort_unstable();
            d.dedup();
            d
        })
        .collect();
    let mut dependents: Vec<Vec<usize>> = vec![Vec::new(); helpers.len()];
    for (i, d) in deps.iter().enumerate() {
        for &j in d {
            dependents[j].push(i);
        }
    }
    let mut waiting: Vec<usize> = deps.iter().map(Vec::len).collect();
    let mut ready: std::collections::BTreeSet<usize> =
        (0..helpers.len()).filter(|&i| waiting[i] == 0).collect();
    // None: not reached yet; Some(true): in scope; Some(false): failed or skipped.
    let mut done: Vec<Option<bool>> = vec![None; helpers.len()];
    let mut errors = Vec::new();
    while let Some(i) = ready.pop_first() {
        let h = &helpers[i];
        let ok = deps[i].iter().all(|&j| done[j] == Some(true))
            && match parse_str(g, &h.value.text, &scope) {
                Ok(id) => {
                    scope.insert(h.name.clone(), id);
                    true
                }
                Err(es) => {
                    errors.extend(es.iter().map(|e| DesignError::from_expr(&h.value, e)));
                    false
                }
            };
        done[i] = Some(ok);
        for &k in &dependents[i] {
            waiting[k] -= 1;
            if waiting[k] == 0 {
                ready.insert(k);
            }
        }
    }
    // Unreached helpers: a cycle, or a dependent of one. Peel off those no unreached helper
    // depends on (the dependents); the rest are reported as the cycle.
    let mut in_cycle: Vec<bool> = done.iter().map(Option::is_none).collect();
    loop {
        let peel: Vec<usize> = (0..helpers.len())
            .filter(|&i| in_cycle[i] && !dependents[i].iter().any(|&k| in_cycle[k]))
            .collect();
        if peel.is_empty() {
            break;
        }
        for i in peel {
            in_cycle[i] = false;
        }
    }
    for (h, _) in helpers.iter().zip(&in_cycle).filter(|(_, c)| **c) {
        errors.push(DesignError {
            key: h.value.key.clone(),
            message: format!("helper `{}` is part of a definition cycle", h.name),
            location: Some((h.loc.line, h.loc.column)),
        });
    }
    if !errors.is_empty() {
        errors.sort_by_key(|e| e.location);
        return Err(errors);
    }
    let gamma = parse_str(g, &spec.capacitance.gamma.text, &scope).map_err(|es| {
        es.iter()
            .map(|e| DesignError::from_expr(&spec.capacitance.gamma, e))
            .collect::<Vec<_>>()
    })?;
    let c0 = match &spec.capacitance.c0 {
        _ if geometry == crate::actuator::Quantities::Symbols => f64::NAN,
        C0Spec::Value(v) => *v,
        C0Spec::Expr(src) => {
            let id = parse_str(g, &src.text, &scope).map_err(|es| {
                es.iter()
                    .map(|e| DesignError::from_expr(src, e))
                    .collect::<Vec<_>>()
            })?;
            match g.as_const(id) {
                Some(v) if v.is_finite() && v > 0.0 => v,
                Some(v) => {
                    return Err(vec![DesignError::at(
                        &src.key,
                        format!("C0 evaluates to {v:e} F; it must be a positive capacitance"),
                    )])
                }
                None => {
                    return Err(vec![DesignError::at(
                        &src.key,
                        "C0 must not depend on theta",
                    )])
                }
            }
        }
    };
    let used = g.free_symbols(gamma);
    let th = g.find_symbol("theta").expect("theta interned");
    if !used.contains(&th) {
        return Err(vec![DesignError::at(
            &spec.capacitance.gamma.key,
            "γ does not depend on theta",
        )]);
    }
    Ok((gamma, c0, scope))
}

/// The error for a derivation that passed the graph's budget ([`Graph::node_budget`],
/// [`Graph::operand_budget`]): γ's derivatives grow faster than any usable design needs.
fn budget_error(g: &Graph, key: &str, what: &str) -> Vec<DesignError> {
    vec![DesignError::at(
        key,
        format!(
            "deriving {what} passes the symbolic budget of {} graph nodes or {} operands: γ's \
             derivatives grow too fast (simplify γ: fewer factors, less nesting)",
            g.node_budget(),
            g.operand_budget()
        ),
    )]
}

/// The budget error if a stage exhausted the graph, else the stage's own result.
pub(crate) fn staged<T, E>(
    g: &Graph,
    key: &str,
    what: &str,
    r: Result<T, E>,
    err: impl FnOnce(E) -> Vec<DesignError>,
) -> Result<T, Vec<DesignError>> {
    if g.exhausted() {
        Err(budget_error(g, key, what))
    } else {
        r.map_err(err)
    }
}

/// The budget error if the graph is exhausted.
pub(crate) fn ensure_budget(g: &Graph, key: &str, what: &str) -> Result<(), Vec<DesignError>> {
    staged(g, key, what, Ok(()), |()| Vec::new())
}

/// Derives and checks the design of a device.
pub fn derive(spec: &DeviceSpec) -> Result<Design, Vec<DesignError>> {
    derive_with(spec, f64::EPSILON / 2.0)
}

/// As [`derive()`], with series branches designed for unit roundoff `eps` (f32: 2⁻²⁴).
pub fn derive_with(spec: &DeviceSpec, eps: f64) -> Result<Design, Vec<DesignError>> {
    derive_inner(spec, eps).map_err(|es| {
        let es: Vec<DesignError> = es
            .into_iter()
            .map(|mut e| {
                // Stages name γ by its shorthand key; an `[[electrode]]` layout writes it as
                // the amplifier electrode's `gamma`.
                if e.key == "capacitance.gamma" {
                    e.key.clone_from(&spec.capacitance.gamma.key);
                }
                if e.location.is_none() {
                    e.location = spec.location(&e.key).map(|l| (l.line, l.column));
                }
                e
            })
            .collect();
        // γ breaking down inside the range, or C0 not a capacitance, is often a length
        // written in another unit: when a unit slip explains it, the slip is the culprit.
        let model_keys = [
            spec.capacitance.gamma.key.as_str(),
            "capacitance.c0",
            "operation.theta_max",
            "operation.theta_min",
        ];
        match es.first() {
            Some(first) if model_keys.contains(&first.key.as_str()) => {
                let probe = crate::plausible::Probe::new(spec);
                crate::plausible::slip_error(spec, &probe, &first.message).map_or(es, |e| vec![e])
            }
            _ => es,
        }
    })
}

#[expect(
    clippy::too_many_lines,
    reason = "over the 150-line rule; to be split along its seams"
)]
fn derive_inner(spec: &DeviceSpec, eps: f64) -> Result<Design, Vec<DesignError>> {
    let mut g = Graph::new();
    let (gamma_body, c0, _scope) =
        build_expressions(spec, &mut g, crate::actuator::Quantities::Values)?;
    let gkey = spec.capacitance.gamma.key.clone();
    let act = crate::actuator::build(&mut g, spec, gamma_body, c0, eps)?;
    let form = crate::strict_feedback::extract(&mut g, &act)?;
    let law = crate::law::law(spec.controller.law).ok_or_else(|| {
        vec![DesignError::at(
            "controller.law",
            format!("unknown control law `{}`", spec.controller.law),
        )]
    })?;
    let reference = ["yd", "yd1", "yd2", "yd3"].map(|n| g.symbol(n));
    let measured = spec.measurement.states;
    if !measured[1] && spec.observer.is_none() {
        return Err(vec![DesignError::at(
            "measurement.states",
            format!(
                "the `{}` law needs ω, which is not measured; add an observer: `[observer] \
                 kind = \"high_gain\"` (or `\"extended_state\"`)",
                law.name()
            ),
        )]);
    }
    let prepared = spec
        .observer
        .as_ref()
        .map(|o| crate::observer::prepare(&mut g, &form, o));
    let input = LawInput {
        spec,
        params: &act.params,
        states: act.states,
        quantities: crate::actuator::Quantities::Values,
        form: prepared.as_ref().map_or(&form, |(f, _)| f),
        reference,
    };
    let mut out = law.derive(&mut g, &input)?;
    if let Some(rate) = spec.controller.sample_rate_hz {
        crate::sampled::compensate(
            &mut g,
            act.rhs[2],
            act.input,
            act.params.v_bias,
            1.0 / rate,
            crate::actuator::Quantities::Values,
            &mut out,
        );
    }
    let attached = match (&spec.observer, &prepared) {
        (Some(o), Some((_, syms))) => Some(crate::observer::attach(
            &mut g,
            &form,
            act.states,
            syms,
            o,
            &act.params,
            &mut out,
        )?),
        _ => None,
    };
    if let Some(a) = &attached {
        // ω_o^n overflows f64 long before any sensor is that fast: a constant the module
        // would write as `INFINITY` is bad input, not a design.
        if let Some(l) = a.gains.iter().find(|l| !l.is_finite()) {
            return Err(vec![DesignError::at(
                "observer.bandwidth_hz",
                format!(
                    "the observer's gains are not finite at ω_o = {:e} rad/s (a gain l = {l:e}): \
                     the bandwidth is beyond f64 arithmetic",
                    a.omega_o
                ),
            )]);
        }
        out.conditions.0.push(a.condition.clone());
    }
    let ctrl_in = controller_inputs(&act, measured, reference, &out.states);
    check_reads(&g, &act.state_names, act.states, measured, &out)?;
    let Programs {
        controller,
        controller_state,
        controller_step,
        monitor,
        lyapunov,
    } = lower_programs(
        &mut g,
        &gkey,
        &act,
        &ctrl_in,
        &out,
        attached.as_ref().map(|a| a.monitor.as_slice()),
    )?;
    let u_node = out
        .outputs
        .iter()
        .find(|(n, _)| n == "u")
        .map(|(_, e)| *e)
        .expect("every law outputs u");
    let derivatives = crate::jacobian::derive(&g, &act, &ctrl_in, u_node, &out.states);
    let static_vap2 = crate::checks::static_vap2(&mut g, &act, &form)?;
    let mut checks = crate::checks::run(&mut g, &act, &static_vap2)?;
    // On a scratch copy: the statics add nothing to the graph the modules are emitted from.
    let statics = crate::statics::derive(&mut g.clone(), &act)?;
    let controller_states: Vec<ControllerState> = out
        .states
        .iter()
        .map(|s| ControllerState {
            name: s.name.clone(),
            initial: s.initial,
            scale: s.scale,
            unit: s.unit,
            doc: s.doc.clone(),
        })
        .collect();
    let mut ctl_eval = mirror_symbolic::Evaluator::new(&controller);
    let mut ctl_in = Vec::with_capacity(ctrl_in.len());
    checks.law_non_finite = crate::plausible::law_non_finite(
        |x7, out5| {
            let x = [x7[0], x7[1], x7[2]];
            let yd = [x7[3], x7[4], x7[5], x7[6]];
            consistent_inputs(measured, &controller_states, &x, &yd, &mut ctl_in);
            ctl_eval.eval(&ctl_in, out5);
        },
        &static_vap2,
        &act.params,
        out.gains.c,
        law.barrier_domain(),
    );
    Ok(Design {
        spec: spec.clone(),
        law: law.name(),
        gain_signs: form.signs.clone(),
        params: act.params,
        gains: out.gains,
        conditions: out.conditions,
        checks,
        kernel: act.kernel,
        family: act.family,
        plant: act.plant,
        controller,
        lyapunov,
        static_vap2,
        statics,
        graph: g,
        gamma: act.gamma,
        g2_abs_max: form.g2_abs_max,
        measured,
        controller_states,
        controller_inputs: ctrl_in.into_iter().map(|(n, _)| n).collect(),
        controller_state,
        controller_step,
        observer_gains: attached
            .as_ref()
            .map(|a| a.gains.clone())
            .unwrap_or_default(),
        observer: attached.map(|a| (spec.observer.expect("attached").kind, a.omega_o)),
        monitor,
        derivatives,
    })
}

/// The controller's inputs by name: the measured plant states, the reference and
/// derivatives, then the law's internal states.
fn controller_inputs(
    act: &crate::actuator::Actuator,
    measured: [bool; 3],
    reference: [SymbolId; 4],
    states: &[crate::law::LawState],
) -> Vec<(String, SymbolId)> {
    let mut ctrl_in: Vec<(String, SymbolId)> = act
        .state_names
        .iter()
        .map(|n| n.to_string())
        .zip(act.states)
        .zip(measured)
        .filter_map(|(s, m)| m.then_some(s))
        .collect();
    for (n, s) in ["yd", "yd1", "yd2", "yd3"].iter().zip(&reference) {
        ctrl_in.push((n.to_string(), *s));
    }
    for s in states {
        ctrl_in.push((s.name.clone(), s.symbol));
    }
    ctrl_in
}

/// The programs lowered from a law's design.
struct Programs {
    /// The law's outputs.
    controller: Program,
    /// ẋ_c, for a law with internal states.
    controller_state: Option<Program>,
    /// The outputs and one RK4 step of x_c, for a law with internal states.
    controller_step: Option<Program>,
    /// The monitored signals with the true states, with an observer.
    monitor: Option<Program>,
    /// The Lyapunov function.
    lyapunov: Program,
}

/// Lowers the controller (reading `ctrl_in`), its state programs, the true-state
/// `monitor` outputs and V of `out` into programs.
fn lower_programs(
    g: &mut Graph,
    gkey: &str,
    act: &crate::actuator::Actuator,
    ctrl_in: &[(String, SymbolId)],
    out: &crate::law::LawDesign,
    monitor: Option<&[(String, NodeId)]>,
) -> Result<Programs, Vec<DesignError>> {
    let lower_err = |e: mirror_symbolic::LowerError| vec![DesignError::at(gkey, e.to_string())];
    let lower_opts = LowerOptions::default();
    ensure_budget(g, gkey, "the controller's time derivatives and u")?;
    let r = lower(g, ctrl_in, &out.outputs, &act.branches, &lower_opts);
    let controller = staged(g, gkey, "the controller", r, lower_err)?;
    let controller_state = if out.states.is_empty() {
        None
    } else {
        let ds: Vec<(String, NodeId)> = out
            .states
            .iter()
            .map(|s| (format!("d_{}", s.name), s.derivative))
            .collect();
        let r = lower(g, ctrl_in, &ds, &act.branches, &lower_opts);
        Some(staged(
            g,
            gkey,
            "the controller's state derivative",
            r,
            lower_err,
        )?)
    };
    let controller_step = if out.states.is_empty() {
        None
    } else {
        let dt = g.symbol("dt");
        let next = rk4_step(g, &out.states, dt);
        let mut step_in = ctrl_in.to_vec();
        step_in.push(("dt".to_string(), dt));
        // The law's outputs first, then x_c one step on: one program per sample.
        let mut named = out.outputs.clone();
        named.extend(
            out.states
                .iter()
                .zip(next)
                .map(|(s, e)| (format!("next_{}", s.name), e)),
        );
        ensure_budget(g, gkey, "the controller's RK4 state update")?;
        let r = lower(g, &step_in, &named, &act.branches, &lower_opts);
        Some(staged(
            g,
            gkey,
            "the controller's RK4 state update",
            r,
            lower_err,
        )?)
    };
    // Monitoring programs read the true states (all three) and x_c.
    let mut mon_in: Vec<(String, SymbolId)> = act
        .state_names
        .iter()
        .map(|n| n.to_string())
        .zip(act.states)
        .collect();
    mon_in.extend(
        ctrl_in
            .iter()
            .filter(|(n, _)| !act.state_names.contains(&n.as_str()))
            .cloned(),
    );
    let monitor = match monitor {
        Some(m) => {
            let r = lower(g, &mon_in, m, &act.branches, &lower_opts);
            Some(staged(g, gkey, "the monitored signals", r, lower_err)?)
        }
        None => None,
    };
    let r = lower(
        g,
        &mon_in,
        &[("lyapunov".to_string(), out.lyapunov)],
        &act.branches,
        &lower_opts,
    );
    let lyapunov = staged(g, gkey, "the Lyapunov function", r, lower_err)?;
    Ok(Programs {
        controller,
        controller_state,
        controller_step,
        monitor,
        lyapunov,
    })
}

/// The controller programs' inputs at plant state `x` and reference `yd` with every
/// estimate consistent: θ̂ = θ, ω̂ = ω, d̂ = 0, any other internal state at its initial value.
pub fn consistent_inputs(
    measured: [bool; 3],
    states: &[ControllerState],
    x: &[f64; 3],
    yd: &[f64; 4],
    buf: &mut Vec<f64>,
) {
    buf.clear();
    buf.extend(x.iter().zip(measured).filter_map(|(v, m)| m.then_some(*v)));
    buf.extend_from_slice(yd);
    buf.extend(states.iter().map(|s| match s.name.as_str() {
        "theta_hat" => x[0],
        "omega_hat" => x[1],
        "d_hat" => 0.0,
        _ => s.initial,
    }));
}

/// x_c + dt/6·(k1 + 2k2 + 2k3 + k4), the classical RK4 step of the states' derivatives with
/// everything else held, as expressions of the states' symbols and `dt`.
fn rk4_step(g: &mut Graph, states: &[crate::law::LawState], dt: SymbolId) -> Vec<NodeId> {
    let dtn = g.sym(dt);
    let x: Vec<NodeId> = states.iter().map(|s| g.sym(s.symbol)).collect();
    let f: Vec<NodeId> = states.iter().map(|s| s.derivative).collect();
    let at = |g: &mut Graph, k: &[NodeId], h: f64| -> Vec<NodeId> {
        let hdt = g.scale(h, dtn);
        let mut map = BTreeMap::new();
        for (i, s) in states.iter().enumerate() {
            let step = g.mul(hdt, k[i]);
            map.insert(s.symbol, g.add(x[i], step));
        }
        f.iter().map(|e| g.substitute(*e, &map)).collect()
    };
    let k1 = f.clone();
    let k2 = at(g, &k1, 0.5);
    let k3 = at(g, &k2, 0.5);
    let k4 = at(g, &k3, 1.0);
    let sixth = g.scale(1.0 / 6.0, dtn);
    (0..states.len())
        .map(|i| {
            let two_k2 = g.scale(2.0, k2[i]);
            let two_k3 = g.scale(2.0, k3[i]);
            let sum = g.sum(&[k1[i], two_k2, two_k3, k4[i]]);
            let inc = g.mul(sixth, sum);
            g.add(x[i], inc)
        })
        .collect()
}

/// The law's outputs and state derivatives read only measured states, the reference and
/// the controller's own states.
fn check_reads(
    g: &Graph,
    names: &[&str],
    states: [SymbolId; 3],
    measured: [bool; 3],
    out: &crate::law::LawDesign,
) -> Result<(), Vec<DesignError>> {
    let exprs = out
        .outputs
        .iter()
        .map(|(n, e)| (n.as_str(), *e))
        .chain(out.states.iter().map(|s| (s.name.as_str(), s.derivative)));
    for (what, e) in exprs {
        let free = g.free_symbols(e);
        for i in (0..3).filter(|&i| !measured[i]) {
            if free.contains(&states[i]) {
                return Err(vec![DesignError::at(
                    "measurement.states",
                    format!(
                        "the controller's `{what}` reads {}, which is not measured",
                        names[i]
                    ),
                )]);
            }
        }
    }
    Ok(())
}

impl Design {
    /// The series branch of γ at θ = 0, if γ has one there.
    pub fn branch_at_zero(&self) -> Option<&SeriesBranch> {
        self.kernel.branches.iter().find(|b| b.center == 0.0)
    }
}
