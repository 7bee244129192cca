//! Stage 3, the control law: from the strict-feedback form and the spec's `[controller]`
//! settings, a [`ControlLaw`] produces named outputs (the control u and monitored signals),
//! a Lyapunov function to monitor, its gains and its gain conditions, each with the numbers
//! that went in. Laws are chosen by name (`[controller] law = "…"`).

use mirror_symbolic::{Graph, NodeId, SymbolId};

use crate::actuator::Quantities;
use crate::design::{Conditions, DesignError, Gains, Params};
use crate::spec::DeviceSpec;
use crate::strict_feedback::StrictFeedback;

mod adaptive_barrier;
mod barrier_backstepping;
mod flatness_feedback;

pub use adaptive_barrier::{
    estimates, internal_gains, parameter_box, AdaptiveBarrier, Estimate, DEFAULT_ADAPTATION,
    ESTIMATES,
};
pub use barrier_backstepping::BarrierBackstepping;
pub use flatness_feedback::{FlatnessFeedback, DEFAULT_BANDWIDTH_HZ};

/// What a law derives from.
pub struct LawInput<'a> {
    /// The spec (its `[controller]` table holds the law's settings).
    pub spec: &'a DeviceSpec,
    /// The numeric parameters (for the gains and their conditions).
    pub params: &'a Params,
    /// The plant's states θ, ω, V_ap.
    pub states: [SymbolId; 3],
    /// How the law enters its named quantities (gains, V_B, κ_i, …): as values (the
    /// design) or as symbols (the explanation), through [`Quantities::node`].
    pub quantities: Quantities,
    /// Its strict-feedback form.
    pub form: &'a StrictFeedback,
    /// The reference y_d and its first three derivatives, as symbols.
    pub reference: [SymbolId; 4],
}

/// What a law produces.
pub struct LawDesign {
    /// Named outputs in [`CONTROLLER_OUTPUTS`](crate::design::CONTROLLER_OUTPUTS) order:
    /// u (V), then the monitored errors z1, z2, z3 and the v_ap target α2 (V²).
    pub outputs: Vec<(String, NodeId)>,
    /// The Lyapunov function to monitor along runs.
    pub lyapunov: NodeId,
    /// The gains used.
    pub gains: Gains,
    /// The conditions they must satisfy.
    pub conditions: Conditions,
    /// The named steps of the derivation, in order, for [`crate::explain()`].
    pub steps: Vec<LawStep>,
    /// The controller's internal states (estimates, observer states), in order; empty for a
    /// static law such as the paper's. The outputs and the derivatives may read these
    /// symbols, the measured plant states and the reference, nothing else.
    pub states: Vec<LawState>,
}

/// One internal state x_c,i of a controller: an estimate or an observer state, with its
/// derivative ẋ_c,i (the update or observer law) as an expression.
#[derive(Clone, Debug)]
pub struct LawState {
    /// Its identifier, as generated code and trace columns name it (e.g. `omega_hat`).
    pub name: String,
    /// Its symbol on the graph, an input of the controller programs.
    pub symbol: SymbolId,
    /// ẋ_c,i as an expression of the measured states, the reference and the x_c symbols.
    pub derivative: NodeId,
    /// x_c,i(0).
    pub initial: f64,
    /// A typical magnitude (sets the integrator's absolute tolerance on it).
    pub scale: f64,
    /// Its unit, e.g. `rad/s`.
    pub unit: &'static str,
    /// What it is, in a few words (e.g. `estimate of ω`).
    pub doc: String,
}

/// One named step of a law's derivation, as [`crate::explain()`] prints it.
#[derive(Clone, Debug)]
pub struct LawStep {
    /// The quantity, e.g. `α1`.
    pub name: &'static str,
    /// How it is formed from earlier steps, in the paper's notation, e.g. `−c1·z1 + ẏ_d`
    /// (empty for a total time derivative, which is explained by its partial derivatives).
    pub formed: &'static str,
    /// Where it comes from, e.g. `(11)`.
    pub source: &'static str,
    /// Its expression.
    pub node: NodeId,
    /// For a total time derivative along the plant and the reference: what is
    /// differentiated.
    pub derivative_of: Option<NodeId>,
}

impl LawStep {
    /// A step formed as `formed` (citing `source`).
    pub fn formed(
        name: &'static str,
        formed: &'static str,
        source: &'static str,
        node: NodeId,
    ) -> Self {
        LawStep {
            name,
            formed,
            source,
            node,
            derivative_of: None,
        }
    }

    /// The total time derivative `node` of `of` (citing `source`).
    pub fn time_derivative(
        name: &'static str,
        source: &'static str,
        of: NodeId,
        node: NodeId,
    ) -> Self {
        LawStep {
            name,
            formed: "",
            source,
            node,
            derivative_of: Some(of),
        }
    }
}

/// A control law derived symbolically from the strict-feedback form.
pub trait ControlLaw {
    /// The name written in `[controller] law = "…"`.
    fn name(&self) -> &'static str;
    /// One line for `mirror laws`.
    fn summary(&self) -> &'static str;
    /// The `[controller]` keys the law reads.
    fn keys(&self) -> &'static [&'static str];
    /// Whether the law keeps |z_i| < κ_i (a barrier domain its checks probe inside).
    fn barrier_domain(&self) -> bool;
    /// The generated `controller` function's doc: what its five outputs are.
    fn controller_doc(&self) -> &'static str;
    /// The generated `lyapunov` function's doc.
    fn lyapunov_doc(&self) -> &'static str;
    /// The generated `GAINS` const's doc.
    fn gains_doc(&self) -> &'static str;
    /// Derives the law on `g`.
    fn derive(&self, g: &mut Graph, input: &LawInput<'_>) -> Result<LawDesign, Vec<DesignError>>;
}

/// Every law, the default (the paper's) first.
pub fn laws() -> Vec<Box<dyn ControlLaw>> {
    vec![
        Box::new(BarrierBackstepping),
        Box::new(FlatnessFeedback),
        Box::new(AdaptiveBarrier),
    ]
}

/// The law called `name`.
pub fn law(name: &str) -> Option<Box<dyn ControlLaw>> {
    laws().into_iter().find(|l| l.name() == name)
}

/// The total time derivative of `e` along the plant and the reference: θ̇ = ω, ω̇ and V̇_ap
/// from the plant (V̇_ap with the drive V_sp), ẏ_d⁽ⁱ⁾ = y_d⁽ⁱ⁺¹⁾.
pub(crate) fn total_dt(g: &mut Graph, input: &LawInput<'_>, e: NodeId) -> NodeId {
    let [theta_s, om_s, v_s] = input.states;
    let y_s = input.reference;
    let om = g.sym(om_s);
    let mut terms = Vec::new();
    let dth = g.derivative(e, theta_s);
    terms.push(g.mul(dth, om));
    let dom = g.derivative(e, om_s);
    terms.push(g.mul(dom, input.form.omega_dot));
    let dvv = g.derivative(e, v_s);
    terms.push(g.mul(dvv, input.form.vap_dot));
    for i in 0..3 {
        let dy = g.derivative(e, y_s[i]);
        let next = g.sym(y_s[i + 1]);
        terms.push(g.mul(dy, next));
    }
    let dy3 = g.derivative(e, y_s[3]);
    debug_assert!(
        g.exhausted() || g.as_const(dy3) == Some(0.0),
        "nothing depends on y_d⁗"
    );
    g.sum(&terms)
}
