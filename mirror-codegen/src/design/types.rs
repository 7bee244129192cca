//! The design's types: errors, parameters, gains and their conditions, checks, and the
//! [`Design`] that every later stage (emission, simulation, reports) reads.

use mirror_symbolic::{ExprError, FnId, Graph, KernelDesign, Program};

use crate::diagnose::DomainProblem;
use crate::spec::{DeviceSpec, ExprSource};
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

    pub(crate) fn from_expr(src: &ExprSource, e: &ExprError) -> Self {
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
        self.render_as(path, "error")
    }

    /// `path:line:col: {severity}: message (key `k`)` (`error` or `warning`).
    pub(crate) fn render_as(&self, path: &str, severity: &str) -> String {
        match self.location {
            Some((l, c)) => format!(
                "{path}:{l}:{c}: {severity}: {} (key `{}`)",
                self.message, self.key
            ),
            None => format!("{path}: {severity}: {} (key `{}`)", self.message, self.key),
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
