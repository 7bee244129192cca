//! From a device spec to a checked design: the symbolic plant (7), the strict-feedback
//! form (8), the backstepping–barrier controller of section 3, gains and design checks.
//!
//! Nothing here is a hand-derived formula. The torque comes from differentiating the two
//! electrode capacitances C0·γ(θ) and C0·γ(−θ); the electrical equation from the circuit
//! (amplifier current into Cp and the device); α2 and u by solving the plant, which is
//! affine in v_ap and in V_sp, for the value that imposes the backstepping target; α̇1 and
//! α̇2 as total time derivatives along the plant and the reference.

use std::collections::BTreeMap;

use mirror_symbolic::{
    design_kernel, family_program, lower, parse_str, BreakdownKind, ExprError, FnId, Graph,
    KernelDesign, LowerOptions, NodeId, Program, Scope, SeriesBranch, SymbolId,
};

use crate::spec::{C0Spec, DeviceSpec, ExprSource};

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
    fn at(key: &str, message: impl Into<String>) -> Self {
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
    /// V_B, V.
    pub v_bias: f64,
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
    /// c1, c2, c3 in 1/s.
    pub c: [f64; 3],
    /// σ_z1, σ_z2 (NaN when not given).
    pub sigma: [f64; 2],
    /// Synthesised or given.
    pub source: GainSource,
}

/// The gain conditions of section 3, each with the bound it imposes.
#[derive(Clone, Debug, PartialEq)]
pub struct Conditions {
    /// (18): c1 ≥ κ2²/(κ1²σ1²) + 1/2.
    pub eq18: Condition,
    /// (19): c2 ≥ k1κ2²/(k2κ1²(1 − σ1²)).
    pub eq19: Condition,
    /// (25): c2 ≥ κ3²/(κ2²σ2²) + 1/2.
    pub eq25: Condition,
    /// (26): c3 ≥ C0|γ′|max/(4J) · k2κ3²/(k3κ2²(1 − σ2²)).
    pub eq26: Condition,
}

/// One gain condition: `value ≥ bound`.
#[derive(Clone, Debug, PartialEq)]
pub struct Condition {
    /// The gain's value.
    pub value: f64,
    /// The lower bound it must reach.
    pub bound: f64,
    /// Whether it holds.
    pub holds: bool,
}

impl Conditions {
    /// The conditions that fail, by equation number.
    pub fn failing(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        for (n, c) in [
            ("(18)", &self.eq18),
            ("(19)", &self.eq19),
            ("(25)", &self.eq25),
            ("(26)", &self.eq26),
        ] {
            if !c.holds {
                v.push(n);
            }
        }
        v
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
    /// The graph every program came from (for further derivations, e.g. statics).
    pub graph: Graph,
    /// γ as a kernel of the graph.
    pub gamma: FnId,
}

/// Names of the controller program's inputs.
pub const CONTROLLER_INPUTS: [&str; 7] = ["theta", "omega", "vap", "yd", "yd1", "yd2", "yd3"];
/// Names of the controller program's outputs.
pub const CONTROLLER_OUTPUTS: [&str; 5] = ["u", "z1", "z2", "z3", "alpha2"];
/// Names of the plant program's inputs.
pub const PLANT_INPUTS: [&str; 4] = ["theta", "omega", "vap", "vsp"];
/// Names of the plant program's outputs.
pub const PLANT_OUTPUTS: [&str; 3] = ["dtheta", "domega", "dvap"];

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

/// Parses the spec's expressions into a graph: geometry values, helpers (any order, no
/// cycles), γ and C0.
fn build_expressions(
    spec: &DeviceSpec,
    g: &mut Graph,
) -> Result<(NodeId, f64, Scope), Vec<DesignError>> {
    let mut scope = Scope::new();
    for p in &spec.geometry {
        let c = g.constant(p.value);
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

/// Where and why γ's closed form (or a derivative) stops being a finite real number on the
/// range: the first operation, nearest the flat position, that turns finite operands into a
/// non-finite value, other than the zero denominators and zero log arguments that
/// [`mirror_symbolic::breakdown_points`] locates and classifies.
#[derive(Clone, Debug, PartialEq)]
pub struct DomainProblem {
    /// The angle, rad.
    pub theta: f64,
    /// What fails there, e.g. "square root of a negative number, sqrt(-1e-2)".
    pub what: String,
    /// Whether it is an overflow (a value beyond the f64 range) rather than an operation
    /// outside its domain.
    pub overflow: bool,
}

impl DomainProblem {
    /// One sentence: "γ is undefined at θ = … rad (…°): …" or "γ overflows at θ = …: …".
    pub fn message(&self, of: &str) -> String {
        format!(
            "{of} {} at θ = {:.6e} rad ({:.4}°): {}",
            if self.overflow {
                "overflows"
            } else {
                "is undefined"
            },
            self.theta,
            self.theta.to_degrees(),
            self.what
        )
    }
}

/// What goes wrong when a node with finite operands `args` gives the non-finite `v`; `None`
/// for a zero denominator or a zero log argument (located by the breakdown points instead).
fn domain_origin(node: &mirror_symbolic::Node, args: &[f64], v: f64) -> Option<(String, bool)> {
    use mirror_symbolic::{Func, Node};
    let a = args.first().copied().unwrap_or(f64::NAN);
    let overflow = |what: String| Some((what, true));
    let domain = |what: String| Some((what, false));
    match node {
        Node::Pow(_, n) if *n < 0 && a == 0.0 => None,
        Node::Powf(..) if a == 0.0 => None,
        Node::Powf(..) if a < 0.0 => domain(format!(
            "powf of a negative base, powf({a:.6e}, {:.6e}) (a real power needs a base ≥ 0)",
            args[1]
        )),
        Node::Call(Func::Ln | Func::Log10, _) if a == 0.0 => None,
        Node::Call(Func::Ln1p, _) if a == -1.0 => None,
        Node::Call(f @ (Func::Ln | Func::Log10), _) if a < 0.0 => domain(format!(
            "logarithm of a negative number, {}({a:.6e})",
            f.name()
        )),
        Node::Call(Func::Ln1p, _) if a < -1.0 => {
            domain(format!("ln_1p of a number below −1, ln_1p({a:.6e})"))
        }
        Node::Call(Func::Sqrt, _) if a < 0.0 => {
            domain(format!("square root of a negative number, sqrt({a:.6e})"))
        }
        Node::Call(f @ (Func::Asin | Func::Acos), _) => {
            domain(format!("{}({a:.6e}) is outside [−1, 1]", f.name()))
        }
        Node::Call(f @ (Func::Exp | Func::ExpM1 | Func::Sinh | Func::Cosh), _) => {
            overflow(format!(
                "{}({a:.6e}) is beyond the f64 range (its argument must stay below ≈ 709.78)",
                f.name()
            ))
        }
        Node::Pow(..) | Node::Powf(..) | Node::Mul(_) | Node::Add(_) | Node::Poly(..)
            if v.is_infinite() =>
        {
            overflow("a product, power or sum is beyond the f64 range (≈ 1.8e308)".into())
        }
        _ => domain("a value is not a finite real number".into()),
    }
}

/// The first [`DomainProblem`] of `roots` (functions of `var`, kernels expanded) on
/// `[lo, hi]`, scanning a grid outward from θ = 0. Only run when a check has failed.
fn domain_problem(
    g: &mut Graph,
    roots: &[NodeId],
    var: SymbolId,
    lo: f64,
    hi: f64,
) -> Option<DomainProblem> {
    use mirror_symbolic::Node;
    let roots: Vec<NodeId> = roots.iter().map(|&r| g.expand_kernels(r)).collect();
    if g.exhausted() {
        return None;
    }
    let order = g.topo_order(&roots);
    let slot: std::collections::HashMap<NodeId, usize> =
        order.iter().enumerate().map(|(i, &id)| (id, i)).collect();
    let kids: Vec<Vec<usize>> = order
        .iter()
        .map(|&id| g.children(id).iter().map(|c| slot[c]).collect())
        .collect();
    const GRID: usize = 1024;
    let mut xs: Vec<f64> = (0..=GRID)
        .map(|i| lo + (hi - lo) * i as f64 / GRID as f64)
        .collect();
    if lo < 0.0 && hi > 0.0 {
        xs.push(0.0);
    }
    xs.sort_by(|a, b| a.abs().total_cmp(&b.abs()).then(a.total_cmp(b)));
    let mut val = vec![0.0f64; order.len()];
    let mut args: Vec<f64> = Vec::new();
    for &x in &xs {
        for (i, &id) in order.iter().enumerate() {
            args.clear();
            args.extend(kids[i].iter().map(|&k| val[k]));
            let node = g.node(id);
            let v = match node {
                Node::Const(b) => f64::from_bits(*b),
                Node::Sym(s) if *s == var => x,
                Node::Sym(_) => f64::NAN,
                Node::Add(_) => args.iter().sum(),
                Node::Mul(_) => args.iter().product(),
                Node::Pow(_, n) => args[0].powi(*n),
                Node::Powf(..) => args[0].powf(args[1]),
                Node::Call(f, _) => f.apply(args[0]),
                Node::Apply(..) => f64::NAN,
                Node::Poly(_, c) => c
                    .iter()
                    .rev()
                    .fold(0.0, |acc, &k| acc * args[0] + f64::from_bits(k)),
            };
            val[i] = v;
            if !v.is_finite() && args.iter().all(|a| a.is_finite()) {
                // A zero denominator or log argument is not reported here (a removable 0/0
                // is fine); what depends on it has non-finite operands and is not either.
                if let Some((what, overflow)) = domain_origin(node, &args, v) {
                    return Some(DomainProblem {
                        theta: x,
                        what,
                        overflow,
                    });
                }
            }
        }
    }
    None
}

/// Words for a breakdown kind, after "where".
fn breakdown_words(kind: BreakdownKind) -> &'static str {
    match kind {
        BreakdownKind::ZeroDenominator => {
            "a denominator of γ reaches zero and γ has no finite limit"
        }
        BreakdownKind::LogArgumentZero => "the argument of a logarithm in γ reaches zero",
        BreakdownKind::SqrtArgumentZero => "the argument of a square root in γ reaches zero",
        BreakdownKind::NonFinite => "γ is not finite",
    }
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
fn staged<T, E>(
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
fn ensure_budget(g: &Graph, key: &str, what: &str) -> Result<(), Vec<DesignError>> {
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
    let (gamma_body, c0, _scope) = build_expressions(spec, &mut g)?;
    let theta_s = g.symbol("theta");
    let m = &spec.mechanics;
    let o = &spec.operation;
    let params = Params {
        c0,
        k: m.k,
        j: m.j,
        b: m.b,
        omega_n: m.omega_n,
        zeta: m.zeta,
        r: spec.electrical.r,
        cp: spec.electrical.cp,
        v_bias: o.v_bias,
        theta_min: o.theta_min,
        theta_max: o.theta_max,
        kappa: spec.controller.kappa,
        kk: spec.controller.k,
    };
    let gkey = spec.capacitance.gamma.key.clone();

    // γ as declared, or normalised by γ(0) on request (ERRATA 1).
    let span = o.theta_max.max(-o.theta_min);
    let (lo, hi) = (-span, span);
    let mut gamma = g.define_function("gamma", theta_s, gamma_body);
    let r = design_kernel(&mut g, gamma, lo, hi, 3, eps);
    let r = staged(&g, &gkey, "γ's breakdown points and series", r, |e| {
        vec![DesignError::at(
            &gkey,
            format!("γ cannot be expanded at a singular point: {e}"),
        )]
    });
    let domain_err = |g: &mut Graph, within: f64| -> Option<Vec<DesignError>> {
        let p = domain_problem(g, &[gamma_body], theta_s, lo, hi)?;
        (p.theta.abs() <= within).then(|| {
            vec![DesignError::at(
                &gkey,
                format!(
                    "{}, inside the range ±max(|θ_min|, θ_max) = ±{:.4}° where γ(θ) and γ(−θ) are needed",
                    p.message("γ"),
                    span.to_degrees()
                ),
            )]
        })
    };
    let mut kernel = match r {
        Ok(k) => k,
        // A series that fails is often an overflow or a domain error nearby (exp(800)).
        Err(e) => return Err(domain_err(&mut g, span).unwrap_or(e)),
    };
    if let Some(bad) = kernel.genuine_singularities().first().map(|b| (*b).clone()) {
        // An operation outside its domain at or before the breakdown is the better culprit
        // (sqrt of a negative number, not the 0/0 next to it).
        if let Some(e) = domain_err(&mut g, bad.x.abs()) {
            return Err(e);
        }
        // γ(θ) and γ(−θ) must both exist on the operating range: the model breaks down
        // (a gap or log argument reaches 0, typically the touch angle) inside it.
        // Near the edge of the range it is the range that is too wide (a touch angle);
        // well inside, it is γ that is undefined.
        let key = if bad.x.abs() < 0.5 * span {
            gkey.as_str()
        } else if o.theta_max >= -o.theta_min {
            "operation.theta_max"
        } else {
            "operation.theta_min"
        };
        return Err(vec![DesignError::at(
            key,
            format!(
                "the model breaks down at θ = {:.6e} rad ({:.4}°, where {}), inside the range ±max(|θ_min|, θ_max) = ±{:.4}° that γ(θ) and γ(−θ) need (structural assumption)",
                bad.x,
                bad.x.to_degrees(),
                breakdown_words(bad.kind),
                span.to_degrees()
            ),
        )]);
    }
    if spec.capacitance.normalize {
        let r = family_program(&mut g, &kernel, "theta", 0, &LowerOptions::default());
        let fam = staged(&g, &gkey, "γ", r, |e| {
            vec![DesignError::at(&gkey, e.to_string())]
        })?;
        let g0 = mirror_symbolic::Evaluator::new(&fam).eval_vec(&[0.0])[0];
        if !(g0.is_finite() && g0 > 0.0) {
            return Err(vec![DesignError::at(
                &gkey,
                format!("cannot normalise: γ(0) = {g0:e}"),
            )]);
        }
        // The normalised γ has the same singular points; its branches are redesigned.
        let scaled = g.scale(1.0 / g0, gamma_body);
        gamma = g.define_function("gamma", theta_s, scaled);
        let r = design_kernel(&mut g, gamma, lo, hi, 3, eps);
        kernel = staged(&g, &gkey, "the normalised γ's series", r, |e| {
            vec![DesignError::at(&gkey, e.to_string())]
        })?;
    }
    let lower_opts = LowerOptions::default();
    let branches = [kernel.lowering_branches()];
    let r = family_program(&mut g, &kernel, "theta", 3, &lower_opts);
    let family = staged(&g, &gkey, "γ′, γ″, γ‴", r, |e| {
        vec![DesignError::at(&gkey, e.to_string())]
    })?;

    // ----- the plant (7) -----
    let s = |g: &mut Graph, n: &str| g.symbol(n);
    let (om_s, v_s, vsp_s) = (s(&mut g, "omega"), s(&mut g, "vap"), s(&mut g, "vsp"));
    let y_s: Vec<SymbolId> = ["yd", "yd1", "yd2", "yd3"]
        .iter()
        .map(|n| g.symbol(n))
        .collect();
    let th = g.sym(theta_s);
    let om = g.sym(om_s);
    let v = g.sym(v_s);
    let vsp = g.sym(vsp_s);
    let c = |g: &mut Graph, x: f64| g.constant(x);
    let c0n = c(&mut g, c0);
    let mth = g.neg(th);
    let gp = g.apply(gamma, 0, th);
    let gn = g.apply(gamma, 0, mth);
    let cep = g.mul(c0n, gp); // C_ep(θ) = C0 γ(θ)
    let cen = g.mul(c0n, gn); // C_en(θ) = C0 γ(−θ)   (ERRATA 3)
    let dcep = g.derivative(cep, theta_s);
    let dcen = g.derivative(cen, theta_s);
    let vb = c(&mut g, params.v_bias);
    let half = c(&mut g, 0.5);
    // (6): T_e = ½ (C_ep′ V_ap² + C_en′ V_B²)
    let v2 = g.powi(v, 2);
    let vb2 = g.powi(vb, 2);
    let t1 = g.mul(dcep, v2);
    let t2 = g.mul(dcen, vb2);
    let tsum = g.add(t1, t2);
    let torque = g.mul(half, tsum);
    // (1): J θ̈ = −b ω − k θ + T_e
    let bo = g.scale(-params.b, om);
    let kt = g.scale(-params.k, th);
    let net = g.sum(&[bo, kt, torque]);
    let domega = g.scale(1.0 / params.j, net);
    // Circuit (Fig. 3): (V_sp − V)/R = Cp V̇ + d(C_ep V)/dt  ⇒  V̇ = ((V_sp − V)/R − Ċ_ep V)/(Cp + C_ep)
    let dcep_dt = g.mul(dcep, om);
    let drive = g.sub(vsp, v);
    let i_amp = g.scale(1.0 / params.r, drive);
    let cdot_v = g.mul(dcep_dt, v);
    let num = g.sub(i_amp, cdot_v);
    let cpn = c(&mut g, params.cp);
    let ctot = g.add(cpn, cep);
    let dv = g.div(num, ctot);
    let plant_out = [
        ("dtheta".to_string(), om),
        ("domega".to_string(), domega),
        ("dvap".to_string(), dv),
    ];
    let plant_in: Vec<(String, SymbolId)> = vec![
        ("theta".into(), theta_s),
        ("omega".into(), om_s),
        ("vap".into(), v_s),
        ("vsp".into(), vsp_s),
    ];
    let r = lower(&mut g, &plant_in, &plant_out, &branches, &lower_opts);
    let plant = staged(&g, &gkey, "the plant (7)", r, |e| {
        vec![DesignError::at(&gkey, e.to_string())]
    })?;

    // ----- strict-feedback form (8): v_ap = V_ap², ω̇ affine in v_ap, v̇_ap affine in V_sp -----
    let vap2_s = g.symbol("v_ap");
    let vap2 = g.sym(vap2_s);
    let mut sub_v = BTreeMap::new();
    sub_v.insert(v_s, g.powf(vap2, half));
    // ω̇(θ, ω, v_ap): substitute V_ap = √v_ap (the V_ap > 0 branch).
    let domega_v = g.substitute(domega, &sub_v);
    let domega_dv = g.derivative(domega_v, vap2_s); // ∂ω̇/∂v_ap = C0 γ′/(2J)
    let zero = c(&mut g, 0.0);
    let mut at0 = BTreeMap::new();
    at0.insert(vap2_s, zero);
    let domega_free = g.substitute(domega_v, &at0);

    // ----- backstepping (11), (15), (21) with ERRATA 5–7 -----
    // Gains first: they need |γ′|max on the range.
    let mut fam_eval = mirror_symbolic::Evaluator::new(&family);
    let grid = 4096;
    let mut dmin = f64::INFINITY;
    let mut dmax = f64::NEG_INFINITY;
    let mut absmax: f64 = 0.0;
    let mut dgamma_finite = true;
    let mut gamma_min = [f64::INFINITY, 0.0];
    for i in 0..=grid {
        let t = o.theta_min + (o.theta_max - o.theta_min) * i as f64 / grid as f64;
        for x in [t, -t] {
            let v = fam_eval.eval_vec(&[x])[0];
            // Non-finite values are diagnosed by the γ′ check (`domain`).
            if v.is_finite() && v < gamma_min[0] {
                gamma_min = [v, x];
            }
        }
        let d1 = fam_eval.eval_vec(&[t])[1];
        if !d1.is_finite() {
            dgamma_finite = false;
            continue;
        }
        dmin = dmin.min(d1);
        dmax = dmax.max(d1);
        absmax = absmax.max(d1.abs());
    }
    let (gains, conditions) = gains_and_conditions(spec, &params, c0, absmax);
    let [c1, c2, c3] = gains.c;

    let y: Vec<NodeId> = y_s.iter().map(|&s| g.sym(s)).collect();
    // Total time derivative along the plant and the reference: ẋ = (ω, ω̇(θ,ω,V_ap)), ẏ_i = y_{i+1}.
    let total_dt = |g: &mut Graph, e: NodeId| -> NodeId {
        let mut terms = Vec::new();
        let dth = g.derivative(e, theta_s);
        terms.push(g.mul(dth, om));
        let dom = g.derivative(e, om_s);
        terms.push(g.mul(dom, domega));
        let dvv = g.derivative(e, v_s);
        terms.push(g.mul(dvv, dv));
        for i in 0..3 {
            let dy = g.derivative(e, y_s[i]);
            terms.push(g.mul(dy, y[i + 1]));
        }
        let dy3 = g.derivative(e, y_s[3]);
        debug_assert!(
            g.exhausted() || g.as_const(dy3) == Some(0.0),
            "nothing depends on y_d⁗"
        );
        g.sum(&terms)
    };
    let z1 = g.sub(th, y[0]);
    let c1z1 = g.scale(-c1, z1);
    let alpha1 = g.add(c1z1, y[1]); // (11)
    let z2 = g.sub(om, alpha1);
    let dalpha1 = total_dt(&mut g, alpha1);
    // α2: the v_ap that makes ω̇ = −c2 z2 + α̇1 (ERRATA 6).
    let c2z2 = g.scale(-c2, z2);
    let target2 = g.add(c2z2, dalpha1);
    let diff2 = g.sub(target2, domega_free);
    let alpha2 = g.div(diff2, domega_dv);
    let z3 = g.sub(v2, alpha2);
    let dalpha2 = total_dt(&mut g, alpha2); // ERRATA 7: symbolic, not (22)
                                            // u: the V_sp that makes v̇_ap = α̇2 − c3 z3, where v̇_ap = 2 V_ap V̇_ap; u = V_sp − V_B.
    let two_v = g.scale(2.0, v);
    let dvap2 = g.mul(two_v, dv);
    let dvap2_dvsp = g.derivative(dvap2, vsp_s);
    let mut at0sp = BTreeMap::new();
    at0sp.insert(vsp_s, zero);
    let dvap2_free = g.substitute(dvap2, &at0sp);
    let c3z3 = g.scale(-c3, z3);
    let target3 = g.add(dalpha2, c3z3);
    let diff3 = g.sub(target3, dvap2_free);
    let vsp_star = g.div(diff3, dvap2_dvsp);
    let u = g.sub(vsp_star, vb);
    // (20): V = Σ (k_i/2) ln(κ_i²/(κ_i² − z_i²)), for monitoring.
    let mut lyap_terms = Vec::new();
    for (i, z) in [z1, z2, z3].into_iter().enumerate() {
        let k2 = params.kappa[i] * params.kappa[i];
        let kk2 = c(&mut g, k2);
        let zz = g.powi(z, 2);
        let den = g.sub(kk2, zz);
        let q = g.div(kk2, den);
        let l = g.call(mirror_symbolic::Func::Ln, q);
        lyap_terms.push(g.scale(params.kk[i] / 2.0, l));
    }
    let lyap = g.sum(&lyap_terms);
    let mut ctrl_in: Vec<(String, SymbolId)> = vec![
        ("theta".into(), theta_s),
        ("omega".into(), om_s),
        ("vap".into(), v_s),
    ];
    for (n, s) in ["yd", "yd1", "yd2", "yd3"].iter().zip(&y_s) {
        ctrl_in.push((n.to_string(), *s));
    }
    let ctrl_out: Vec<(String, NodeId)> = CONTROLLER_OUTPUTS
        .iter()
        .map(|s| s.to_string())
        .zip([u, z1, z2, z3, alpha2])
        .collect();
    ensure_budget(&g, &gkey, "the controller's α̇1, α̇2 and u")?;
    let r = lower(&mut g, &ctrl_in, &ctrl_out, &branches, &lower_opts);
    let controller = staged(&g, &gkey, "the controller", r, |e| {
        vec![DesignError::at(&gkey, e.to_string())]
    })?;
    let r = lower(
        &mut g,
        &ctrl_in,
        &[("lyapunov".to_string(), lyap)],
        &branches,
        &lower_opts,
    );
    let lyapunov = staged(&g, &gkey, "the Lyapunov function (20)", r, |e| {
        vec![DesignError::at(&gkey, e.to_string())]
    })?;

    // Static v_ap*(θ): ω = 0, ω̇ = 0 solved for v_ap (ERRATA 13).
    let mut at_rest = BTreeMap::new();
    at_rest.insert(om_s, zero);
    let free_rest = g.substitute(domega_free, &at_rest);
    let slope_rest = g.substitute(domega_dv, &at_rest);
    let nf = g.neg(free_rest);
    let vstar = g.div(nf, slope_rest);
    let r = lower(
        &mut g,
        &[("theta".into(), theta_s)],
        &[("vap2".into(), vstar)],
        &branches,
        &lower_opts,
    );
    let static_vap2 = staged(&g, &gkey, "the static curve", r, |e| {
        vec![DesignError::at(&gkey, e.to_string())]
    })?;

    // ----- checks -----
    let gz = fam_eval.eval_vec(&[0.0]);
    let gamma_at_zero = [gz[0], gz[1], gz[2], gz[3]];
    let def = g.function(gamma).clone();
    let far = std::f64::consts::FRAC_PI_2 * 0.999;
    let pos = mirror_symbolic::breakdown_points(&mut g, def.body, def.var, 0.0, far);
    let touch_angle = pos
        .iter()
        .filter(|b| !b.removable && b.x > 0.0)
        .map(|b| b.x)
        .next();
    let neg = mirror_symbolic::breakdown_points(&mut g, def.body, def.var, -far, 0.0);
    ensure_budget(&g, &gkey, "the touch angles")?;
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
    let structural_assumption_holds = span < t_pos;
    let mut st = mirror_symbolic::Evaluator::new(&static_vap2);
    let mut vmin = f64::INFINITY;
    let mut vmax = f64::NEG_INFINITY;
    let mut infeasible = 0;
    for i in 0..=grid {
        let t = o.theta_min + (o.theta_max - o.theta_min) * i as f64 / grid as f64;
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
        domain_problem(&mut g, &[def.body], def.var, o.theta_min, o.theta_max)
            .map(|p| ("γ", p))
            .or_else(|| {
                domain_problem(&mut g, &[d1], def.var, o.theta_min, o.theta_max).map(|p| ("γ′", p))
            })
    };
    let checks = Checks {
        gamma_at_zero,
        gamma0_is_one: (gamma_at_zero[0] - 1.0).abs() <= 1e-12,
        touch_angle,
        touch_angle_negative,
        structural_assumption_holds,
        dgamma_range: [dmin, dmax],
        dgamma_ok: dgamma_finite && (dmin > 0.0 || dmax < 0.0),
        vap_static_range: [vmin, vmax],
        infeasible_static_angles: infeasible,
        gamma_min,
        domain,
    };
    Ok(Design {
        spec: spec.clone(),
        params,
        gains,
        conditions,
        checks,
        kernel,
        family,
        plant,
        controller,
        lyapunov,
        static_vap2,
        graph: g,
        gamma,
    })
}

/// The smallest gains for the σ's (or the given ones), and the four conditions.
fn gains_and_conditions(
    spec: &DeviceSpec,
    p: &Params,
    c0: f64,
    dgamma_absmax: f64,
) -> (Gains, Conditions) {
    let [k1, k2, k3] = p.kk;
    let [ka1, ka2, ka3] = p.kappa;
    let sigma = spec.controller.sigma.unwrap_or([f64::NAN, f64::NAN]);
    let [s1, s2] = sigma;
    let b18 = |s1: f64| ka2 * ka2 / (ka1 * ka1 * s1 * s1) + 0.5;
    let b19 = |s1: f64| k1 * ka2 * ka2 / (k2 * ka1 * ka1 * (1.0 - s1 * s1));
    let b25 = |s2: f64| ka3 * ka3 / (ka2 * ka2 * s2 * s2) + 0.5;
    let b26 = |s2: f64| {
        c0 * dgamma_absmax / (4.0 * p.j) * k2 * ka3 * ka3 / (k3 * ka2 * ka2 * (1.0 - s2 * s2))
    };
    let (c, source) = match spec.controller.c {
        Some(c) => (c, GainSource::Given),
        None => (
            [b18(s1), b19(s1).max(b25(s2)), b26(s2)],
            GainSource::Synthesised,
        ),
    };
    // With explicit gains and no σ's, the conditions hold if some σ ∈ (0,1) makes them hold:
    // (18)/(19) and (25)/(26) each pull σ in opposite directions; pick the σ that best fits.
    let (s1, s2) = if sigma[0].is_nan() {
        (
            best_sigma(|s| c[0] - b18(s), |s| c[1] - b19(s)),
            best_sigma(|s| c[1] - b25(s), |s| c[2] - b26(s)),
        )
    } else {
        (s1, s2)
    };
    let cond = |value: f64, bound: f64| Condition {
        value,
        bound,
        holds: value >= bound * (1.0 - 1e-12),
    };
    let conditions = Conditions {
        eq18: cond(c[0], b18(s1)),
        eq19: cond(c[1], b19(s1)),
        eq25: cond(c[1], b25(s2)),
        eq26: cond(c[2], b26(s2)),
    };
    (
        Gains {
            c,
            sigma: [s1, s2],
            source,
        },
        conditions,
    )
}

/// The σ ∈ (0, 1) maximising min(f(σ), g(σ)) (f increases with σ, g decreases), by bisection.
fn best_sigma(f: impl Fn(f64) -> f64, g: impl Fn(f64) -> f64) -> f64 {
    let (mut a, mut b) = (1e-9, 1.0 - 1e-9);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if f(m) < g(m) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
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
        let mut v = Vec::new();
        let mut push = |key: &str, message: String| {
            v.push(DesignError {
                key: key.to_string(),
                message,
                location: self.spec.location(key).map(|l| (l.line, l.column)),
            });
        };
        let ch = &self.checks;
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
                    "; its range is [{:e}, {:e}]",
                    ch.dgamma_range[0], ch.dgamma_range[1]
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
        for n in self.conditions.failing() {
            let c = match n {
                "(18)" => &self.conditions.eq18,
                "(19)" => &self.conditions.eq19,
                "(25)" => &self.conditions.eq25,
                _ => &self.conditions.eq26,
            };
            push(
                gains_key,
                format!(
                    "gain condition {n} fails: {:.6e} < required {:.6e}",
                    c.value, c.bound
                ),
            );
        }
        // A γ that is not positive or not finite is the culprit, not the bias.
        if ch.infeasible_static_angles > 0 && gamma_positive && ch.domain.is_none() {
            push(
                "operation.v_bias",
                format!(
                    "{} angles of the range cannot be held statically at V_B = {} V (no real V_ap)",
                    ch.infeasible_static_angles, self.params.v_bias
                ),
            );
        }
        v
    }
}
