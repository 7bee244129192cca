//! The closed loop's exact derivatives, for the stiff integrator: the plant's Jacobian
//! program (θ, ω, V_ap, V_sp) ↦ ∂ẋ/∂(θ, ω, V_ap, V_sp), and the law's gradient program
//! (the controller's inputs) ↦ u, ∂u and ∂ẋ_c with respect to every input. Both are
//! derived on a scratch copy of the design's graph (the emitted programs are untouched)
//! and lowered like the others; the runtime combines them by the chain rule (the plant of a
//! robustness run is not the law's model, so they are not fused). When the graph's budget
//! runs out, or a program fails to lower, there is none and the integrators use finite
//! differences; [`Derivatives::note`] says why.

use mirror_symbolic::{lower, Graph, LowerOptions, NodeId, Program, SymbolId};

use crate::actuator::{Actuator, PLANT_INPUTS, PLANT_OUTPUTS};
use crate::law::LawState;

/// The derivative programs of a design and why one is missing.
#[derive(Clone, Debug, Default)]
pub struct Derivatives {
    /// (θ, ω, V_ap, V_sp) ↦ ∂ẋ_i/∂(θ, ω, V_ap, V_sp), row-major (12 outputs).
    pub plant: Option<Program>,
    /// The controller's inputs ↦ u, then ∂u/∂input for every input, then the same for each
    /// ẋ_c,i: (1 + n_states) rows of n_inputs, after u.
    pub law: Option<Program>,
    /// Why a program is missing (the graph's budget, a lowering error).
    pub note: Option<String>,
}

/// The name of the output ∂`of`/∂`by`.
fn partial(of: &str, by: &str) -> String {
    format!("d_{of}_d_{by}")
}

/// Differentiates every `of` by every input on `g`; `None` when the budget ran out.
fn partials(
    g: &mut Graph,
    of: &[(String, NodeId)],
    by: &[(String, SymbolId)],
) -> Option<Vec<(String, NodeId)>> {
    let mut out = Vec::with_capacity(of.len() * by.len());
    for (on, e) in of {
        for (bn, s) in by {
            let d = g.derivative(*e, *s);
            if g.exhausted() {
                return None;
            }
            out.push((partial(on, bn), d));
        }
    }
    Some(out)
}

/// Differentiates `of` by `by` and lowers `head` followed by the partials; `None` (and a note
/// naming `what`) when the budget runs out or the lowering fails.
fn program(
    g: &mut Graph,
    act: &Actuator,
    head: &[(String, NodeId)],
    of: &[(String, NodeId)],
    by: &[(String, SymbolId)],
    what: &str,
    notes: &mut Vec<String>,
) -> Option<Program> {
    let budget = || format!("{what} exceeds the graph's node budget");
    let Some(outs) = partials(g, of, by) else {
        notes.push(budget());
        return None;
    };
    let mut named = head.to_vec();
    named.extend(outs);
    match lower(g, by, &named, &act.branches, &LowerOptions::default()) {
        Ok(_) if g.exhausted() => {
            notes.push(budget());
            None
        }
        Ok(p) => Some(p),
        Err(e) => {
            notes.push(format!("{what}: {e}"));
            None
        }
    }
}

/// The plant's Jacobian program and the law's gradient program (`u`: the law's u; `states`:
/// its internal states; `ctrl_in`: the controller programs' inputs).
pub(crate) fn derive(
    graph: &Graph,
    act: &Actuator,
    ctrl_in: &[(String, SymbolId)],
    u: NodeId,
    states: &[LawState],
) -> Derivatives {
    let mut g = graph.clone();
    let mut notes = Vec::new();
    let plant_in: Vec<(String, SymbolId)> = PLANT_INPUTS
        .iter()
        .map(|n| n.to_string())
        .zip(act.states.into_iter().chain([act.input]))
        .collect();
    let plant_out: Vec<(String, NodeId)> = PLANT_OUTPUTS
        .iter()
        .map(|n| n.to_string())
        .zip(act.rhs)
        .collect();
    let plant = program(
        &mut g,
        act,
        &[],
        &plant_out,
        &plant_in,
        "the plant's Jacobian",
        &mut notes,
    );
    let head = [("u".to_string(), u)];
    let mut of = head.to_vec();
    of.extend(
        states
            .iter()
            .map(|s| (format!("d_{}", s.name), s.derivative)),
    );
    let law = program(
        &mut g,
        act,
        &head,
        &of,
        ctrl_in,
        "the law's gradient",
        &mut notes,
    );
    Derivatives {
        plant,
        law,
        note: (!notes.is_empty()).then(|| notes.join("; ")),
    }
}
