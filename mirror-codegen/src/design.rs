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
    lower, parse_str, ExprError, FnId, Graph, KernelDesign, LowerOptions, NodeId, Program, Scope,
    SeriesBranch, SymbolId,
};

pub use crate::diagnose::DomainProblem;
use crate::law::LawInput;
use crate::spec::{C0Spec, DeviceSpec, ExprSource};
use crate::strict_feedback::GainSign;

/// An error that makes a design impossible, located in the spec where possible.
#[derive(Clone, Debug)]
pub struct DesignError {
    /// The spec key it concerns (e.g. `capacitance.gamma`).
    pub key: String,
    /// What is wrong.
    pub message: String,
    /// 1-based line and column in the spec file, when known.
    pub location: Option<(usize, usize)>,
}

impl DesignError {
    pub(crate) fn at(key: &str, message: impl Into<String>) -> Self {
        DesignError {
            key: key.to_string(),
            message: message.into(),
            location: None,
        }
    }

    fn from_expr(src: &ExprSource, e: &ExprError) -> Self {
        let off = e.range.as_ref().map(|r| r.start).unwrap_or(0);
        let loc = src.locate(off);
        DesignError {
            key: src.key.clone(),
            message: e.full_message(),
            location: Some((loc.line, loc.column)),
        }
    }

    /// `path:line:col: error: message (key `k`)`.
    pub fn render(&self, path: &str) -> String {
        match self.location {
            Some((l, c)) => format!(
                "{path}:{l}:{c}: error: {} (key `{}`)",
                self.message, self.key
            ),
            None => format!("{path}: error: {} (key `{}`)", self.message, self.key),
        }
    }
}

impl std::fmt::Display for DesignError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} (key `{}`)", self.message, self.key)
    }
}

impl std::error::Error for DesignError {}

/// Numeric parameters of the design, SI.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    /// C0, F.
    pub c0: f64,
    /// Stiffness k, N·m/rad.
    pub k: f64,
    /// Inertia J, kg·m².
    pub j: f64,
    /// Damping b, N·m·s/rad.
    pub b: f64,
    /// ω_n, rad/s.
    pub omega_n: f64,
    /// ζ.
    pub zeta: f64,
    /// R, Ω.
    pub r: f64,
    /// Cp, F.
    pub cp: f64,
    /// V_B, V: the fixed electrode's voltage (0 when the layout has none).
    pub v_bias: f64,
    /// Whether the layout has a fixed (bias) electrode, C0·γ(−θ) at V_B.
    pub bias_electrode: bool,
    /// θ_min, rad.
    pub theta_min: f64,
    /// θ_max, rad.
    pub theta_max: f64,
    /// κ1..κ3 (rad, rad/s, V²).
    pub kappa: [f64; 3],
    /// k1..k3.
    pub kk: [f64; 3],
}

/// Where the gains came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GainSource {
    /// The smallest satisfying (18), (19), (25), (26) for the σ's.
    Synthesised,
    /// Given explicitly in the spec (and checked).
    Given,
}

/// The controller gains.
#[derive(Clone, Debug, PartialEq)]
pub struct Gains {
    /// The law's three gains (the paper's law: c1, c2, c3 in 1/s).
    pub c: [f64; 3],
    /// Their names and units, as reports print them.
    pub labels: [&'static str; 3],
    /// σ_z1, σ_z2 (NaN when not given or not used by the law).
    pub sigma: [f64; 2],
    /// Synthesised or given.
    pub source: GainSource,
    /// The fastest rate the gains give the closed loop, 1/s (sampling-rate advice).
    pub loop_rate: f64,
    /// How each gain was set, in words (e.g. `the smallest c1 satisfying (18)`).
    pub rules: [&'static str; 3],
    /// The numbers that went into the gains beyond their conditions' (e.g. the bandwidth).
    pub inputs: Vec<(&'static str, f64)>,
}

/// A law's gain conditions, each with the bound it imposes (the paper's law: (18), (19),
/// (25), (26)).
#[derive(Clone, Debug, PartialEq)]
pub struct Conditions(pub Vec<Condition>);

/// One gain condition: `value ≥ bound`.
#[derive(Clone, Debug, PartialEq)]
pub struct Condition {
    /// Its label, e.g. `(18)`.
    pub label: &'static str,
    /// The gain it constrains, e.g. `c1`.
    pub gain: &'static str,
    /// The rule in words, e.g. `c1 ≥ κ2²/(κ1²σ1²) + 1/2`.
    pub rule: &'static str,
    /// The gain's value.
    pub value: f64,
    /// The lower bound it must reach.
    pub bound: f64,
    /// Whether it holds.
    pub holds: bool,
    /// The numbers that went into the bound, by name (e.g. `κ1`, `σ1`).
    pub inputs: Vec<(&'static str, f64)>,
}

impl Conditions {
    /// The labels of the conditions that fail.
    pub fn failing(&self) -> Vec<&'static str> {
        self.0
            .iter()
            .filter(|c| !c.holds)
            .map(|c| c.label)
            .collect()
    }

    /// The condition labelled `label`, e.g. `(26)`.
    pub fn get(&self, label: &str) -> Option<&Condition> {
        self.0.iter().find(|c| c.label == label)
    }

    /// The conditions in the law's order.
    pub fn iter(&self) -> impl Iterator<Item = &Condition> {
        self.0.iter()
    }
}

/// The design checks.
#[derive(Clone, Debug, PartialEq)]
pub struct Checks {
    /// [γ, γ′, γ″, γ‴] at θ = 0.
    pub gamma_at_zero: [f64; 4],
    /// Whether γ(0) = 1 (to 1e-12).
    pub gamma0_is_one: bool,
    /// The smallest θ > 0 where the model breaks down (a gap or a log argument reaching 0).
    pub touch_angle: Option<f64>,
    /// The same on the negative side (|θ| of the largest θ < 0 where γ(−θ) breaks down).
    pub touch_angle_negative: Option<f64>,
    /// The structural assumption: θ_max and −θ_min are below the touch angles.
    pub structural_assumption_holds: bool,
    /// [min, max] of γ′ over [θ_min, θ_max].
    pub dgamma_range: [f64; 2],
    /// γ′ finite and of one strict sign on the range.
    pub dgamma_ok: bool,
    /// [min, max] of the static V_ap over the range at the bias.
    pub vap_static_range: [f64; 2],
    /// Angles of the range where no real static V_ap exists at the bias.
    pub infeasible_static_angles: usize,
    /// A state of the barrier domain where the control law is not finite, if any.
    pub law_non_finite: Option<crate::plausible::LawSample>,
    /// [value, θ]: the smallest of γ(θ) and γ(−θ) over θ ∈ [θ_min, θ_max] (both electrodes'
    /// capacitances C0·γ(±θ) must be positive), and the angle where γ takes it.
    pub gamma_min: [f64; 2],
    /// Why γ or γ′ is not a finite number somewhere on [θ_min, θ_max], and which of the two
    /// (`"γ"` or `"γ′"`); looked for only when γ′ is not finite everywhere.
    pub domain: Option<(&'static str, DomainProblem)>,
}

/// A complete, derived and checked design.
pub struct Design {
    /// The spec it came from.
    pub spec: DeviceSpec,
    /// The control law's name (`[controller] law`).
    pub law: &'static str,
    /// The signs of g2 = ∂ω̇/∂v_ap and g3 = ∂v̇_ap/∂V_sp over the range.
    pub gain_signs: [GainSign; 2],
    /// Numeric parameters.
    pub params: Params,
    /// Gains.
    pub gains: Gains,
    /// Gain conditions.
    pub conditions: Conditions,
    /// Checks.
    pub checks: Checks,
    /// The kernel γ's singularity analysis and series branches.
    pub kernel: KernelDesign,
    /// θ ↦ [γ, γ′, γ″, γ‴].
    pub family: Program,
    /// (θ, ω, V_ap, V_sp) ↦ (θ̇, ω̇, V̇_ap): the plant (7).
    pub plant: Program,
    /// (θ, ω, V_ap, y_d, ẏ_d, ÿ_d, y_d‴) ↦ (u, z1, z2, z3, α2): controller (11)–(21).
    pub controller: Program,
    /// Same inputs ↦ V of (20), the barrier Lyapunov function, for monitoring.
    pub lyapunov: Program,
    /// θ ↦ v_ap*(θ), the static v_ap = V_ap² holding θ at the bias (may be negative).
    pub static_vap2: Program,
    /// (θ, V_B) ↦ the statics ([`crate::statics::STATICS_OUTPUTS`]): static v_ap, the
    /// stiffness with V_ap held and at V_ap = V_B, the bias's softening, derived from the
    /// actuator stage with V_B as an input.
    pub statics: Program,
    /// The graph every program came from (for further derivations, e.g. statics).
    pub graph: Graph,
    /// γ as a kernel of the graph.
    pub gamma: FnId,
    /// max |g2| over [θ_min, θ_max] (the cross term of the ω and v_ap steps, in (26)).
    pub g2_abs_max: f64,
    /// Which plant states `[θ, ω, V_ap]` the controller reads.
    pub measured: [bool; 3],
    /// The controller's internal states x_c, in order (empty for a static law).
    pub controller_states: Vec<ControllerState>,
    /// The controller programs' inputs: the measured states, y_d…y_d‴, then x_c.
    pub controller_inputs: Vec<String>,
    /// Controller inputs ↦ ẋ_c (one output per internal state), when there are any.
    pub controller_state: Option<Program>,
    /// Controller inputs and `dt` ↦ the controller's outputs, then x_c after one classical
    /// RK4 step of `dt` with the measurement and the reference held
    /// (`StatefulController::sample`): one program per sample, so that what depends only on
    /// the measurement is computed once.
    pub controller_step: Option<Program>,
    /// The observer, when there is one: its kind and ω_o (rad/s).
    pub observer: Option<(crate::spec::ObserverKind, f64)>,
    /// The observer's gains l1, l2 (, l3) of (s + ω_o)ⁿ (empty without an observer).
    pub observer_gains: Vec<f64>,
    /// (θ, ω, V_ap, y_d…y_d‴, x_c) ↦ (z1, z2, z3, α2) with the true states, for monitoring,
    /// when the controller's own outputs use estimates (an observer).
    pub monitor: Option<Program>,
    /// The closed loop's exact derivatives (the plant's Jacobian, the law's gradient) for
    /// the stiff integrator, or why there are none.
    pub derivatives: crate::jacobian::Derivatives,
}

/// One internal state of a design's controller, as generated code and traces name it.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerState {
    /// Identifier, e.g. `omega_hat`.
    pub name: String,
    /// x_c(0).
    pub initial: f64,
    /// Typical magnitude (the integrator's absolute tolerance on it scales with it).
    pub scale: f64,
    /// Unit.
    pub unit: &'static str,
    /// What it is.
    pub doc: String,
}

/// Names of the controller program's inputs.
pub const CONTROLLER_INPUTS: [&str; 7] = ["theta", "omega", "vap", "yd", "yd1", "yd2", "yd3"];
/// Names of the controller program's outputs.
pub const CONTROLLER_OUTPUTS: [&str; 5] = ["u", "z1", "z2", "z3", "alpha2"];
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
        es.into_iter()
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
            .collect()
    })
}

fn derive_inner(spec: &DeviceSpec, eps: f64) -> Result<Design, Vec<DesignError>> {
    let mut g = Graph::new();
    let (gamma_body, c0, _scope) =
        build_expressions(spec, &mut g, crate::actuator::Quantities::Values)?;
    let gkey = spec.capacitance.gamma.key.clone();
    let lower_err = |e: mirror_symbolic::LowerError| vec![DesignError::at(&gkey, e.to_string())];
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
        out.conditions.0.push(a.condition.clone());
    }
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
    for s in &out.states {
        ctrl_in.push((s.name.clone(), s.symbol));
    }
    check_reads(&g, &act.state_names, act.states, measured, &out)?;
    let lower_opts = LowerOptions::default();
    ensure_budget(&g, &gkey, "the controller's time derivatives and u")?;
    let r = lower(&mut g, &ctrl_in, &out.outputs, &act.branches, &lower_opts);
    let controller = staged(&g, &gkey, "the controller", r, lower_err)?;
    let controller_state = if out.states.is_empty() {
        None
    } else {
        let ds: Vec<(String, NodeId)> = out
            .states
            .iter()
            .map(|s| (format!("d_{}", s.name), s.derivative))
            .collect();
        let r = lower(&mut g, &ctrl_in, &ds, &act.branches, &lower_opts);
        Some(staged(
            &g,
            &gkey,
            "the controller's state derivative",
            r,
            lower_err,
        )?)
    };
    let controller_step = if out.states.is_empty() {
        None
    } else {
        let dt = g.symbol("dt");
        let next = rk4_step(&mut g, &out.states, dt);
        let mut step_in = ctrl_in.clone();
        step_in.push(("dt".to_string(), dt));
        // The law's outputs first, then x_c one step on: one program per sample.
        let mut named = out.outputs.clone();
        named.extend(
            out.states
                .iter()
                .zip(next)
                .map(|(s, e)| (format!("next_{}", s.name), e)),
        );
        ensure_budget(&g, &gkey, "the controller's RK4 state update")?;
        let r = lower(&mut g, &step_in, &named, &act.branches, &lower_opts);
        Some(staged(
            &g,
            &gkey,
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
    let monitor = match &attached {
        Some(a) => {
            let r = lower(&mut g, &mon_in, &a.monitor, &act.branches, &lower_opts);
            Some(staged(&g, &gkey, "the monitored signals", r, lower_err)?)
        }
        None => None,
    };
    let r = lower(
        &mut g,
        &mon_in,
        &[("lyapunov".to_string(), out.lyapunov)],
        &act.branches,
        &lower_opts,
    );
    let lyapunov = staged(&g, &gkey, "the Lyapunov function", r, lower_err)?;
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

    /// The failed design checks and gain conditions, as messages (empty when all pass).
    pub fn failures(&self) -> Vec<String> {
        self.failure_errors()
            .into_iter()
            .map(|e| e.message)
            .collect()
    }

    /// The failed design checks and gain conditions, each naming the spec key it concerns
    /// and where that key is written.
    pub fn failure_errors(&self) -> Vec<DesignError> {
        let mut v = self.plausibility_errors();
        let mut push = |key: &str, message: String| {
            v.push(DesignError {
                key: key.to_string(),
                message,
                location: self.spec.location(key).map(|l| (l.line, l.column)),
            });
        };
        let ch = &self.checks;
        // One-sided: θ = 0 is held by V_ap = 0, where the drive gain g3 ∝ V_ap vanishes,
        // and no θ < 0 can be held at all (the only torque pulls towards θ > 0).
        let one_sided_at_flat = !self.params.bias_electrode && self.params.theta_min <= 0.0;
        if one_sided_at_flat {
            push(
                "operation.theta_min",
                format!(
                    "θ_min = {:.4}°: without a fixed (bias) electrode the flat position θ = 0 is held by V_ap = 0, where the drive gain g3 = ∂v̇_ap/∂V_sp vanishes (the laws divide by it), and no θ < 0 can be held; operate on θ_min > 0 (a bias electrode, `drive = \"fixed\"` with `mirror_of`, buys the range around θ = 0)",
                    self.params.theta_min.to_degrees()
                ),
            );
        }
        if !ch.structural_assumption_holds {
            let key = if self.params.theta_max >= -self.params.theta_min {
                "operation.theta_max"
            } else {
                "operation.theta_min"
            };
            push(
                key,
                format!(
                    "structural assumption fails: the operating range reaches {:.4}° but the model breaks down (touch) at {:.4}°",
                    self.params.theta_max.max(-self.params.theta_min).to_degrees(),
                    ch.touch_angle
                        .unwrap_or(f64::NAN)
                        .min(ch.touch_angle_negative.unwrap_or(f64::INFINITY))
                        .to_degrees()
                ),
            );
        }
        let gkey = &self.spec.capacitance.gamma.key;
        let gamma_positive = ch.gamma_min[0] > 0.0;
        if !gamma_positive {
            push(
                gkey,
                format!(
                    "γ = {:.6e} ≤ 0 at θ = {:.6e} rad ({:.4}°): γ must be positive wherever γ(θ) or γ(−θ) is used, θ ∈ [θ_min, θ_max] (the capacitances C0·γ(±θ) are positive)",
                    ch.gamma_min[0],
                    ch.gamma_min[1],
                    ch.gamma_min[1].to_degrees()
                ),
            );
        }
        if !ch.dgamma_ok {
            let why = match &ch.domain {
                Some((of, p)) => format!(", but {}", p.message(of)),
                None if ch.dgamma_range.iter().all(|x| x.is_finite()) => format!(
                    "; its range is [{:e}, {:e}]{}",
                    ch.dgamma_range[0],
                    ch.dgamma_range[1],
                    match self.gain_signs[0].first_failure {
                        Some(t) => format!(
                            " (g2 = ∂ω̇/∂v_ap, the gain of state ω, fails first at θ = {:.4}°)",
                            t.to_degrees()
                        ),
                        None => String::new(),
                    }
                ),
                None => "; it is not a finite number at some angles".to_string(),
            };
            push(
                gkey,
                format!("γ′ must be finite and nonzero of one sign on [θ_min, θ_max]{why}"),
            );
        }
        let gains_key = match self.gains.source {
            GainSource::Given => "controller.c",
            GainSource::Synthesised => "controller.sigma",
        };
        for c in self.conditions.iter().filter(|c| !c.holds) {
            push(
                if c.label == "(obs)" {
                    "observer.bandwidth_hz"
                } else {
                    gains_key
                },
                format!(
                    "gain condition {} fails: {:.6e} < required {:.6e}",
                    c.label, c.value, c.bound
                ),
            );
        }
        let vap_sign = &self.gain_signs[1];
        if !vap_sign.holds && !one_sided_at_flat {
            push(
                "electrical.cp",
                format!(
                    "the drive gain g3 = ∂v̇_ap/∂V_sp (state v_ap) must be finite and positive on \
                     [θ_min, θ_max]; it fails at θ = {:.4}° (range [{:e}, {:e}] at V_ap = {})",
                    vap_sign.first_failure.unwrap_or(f64::NAN).to_degrees(),
                    vap_sign.range[0],
                    vap_sign.range[1],
                    if self.params.bias_electrode {
                        "V_B"
                    } else {
                        "the static V_ap(θ)"
                    }
                ),
            );
        }
        // A γ that is not positive or not finite is the culprit, not the bias.
        if ch.infeasible_static_angles > 0
            && gamma_positive
            && ch.domain.is_none()
            && !one_sided_at_flat
        {
            push(
                &self.spec.bias_key(),
                format!(
                    "{} angles of the range cannot be held statically at V_B = {} V (no real V_ap)",
                    ch.infeasible_static_angles, self.params.v_bias
                ),
            );
        }
        v
    }
}
