//! Stage 1, the actuator: the electrodes and the drive give the plant (1), (5)–(7) with
//! named states `[θ, ω, V_ap]` and input `V_sp`.
//!
//! The torque is the θ-derivative of the two electrode capacitances C0·γ(θ) (driven through
//! the amplifier) and C0·γ(−θ) (held at V_B), so the second electrode's sign comes out of
//! the chain rule (paper-corrections §3). The electrical equation is the amplifier circuit:
//! the current through R charges Cp and the device, `(V_sp − V)/R = Cp·V̇ + d(C_ep·V)/dt`.

use mirror_symbolic::{
    design_kernel, family_program, lower, Evaluator, FnId, Graph, KernelBranches, KernelDesign,
    LowerOptions, NodeId, Program, SeriesError, SymbolId,
};

use crate::design::{staged, DesignError, Params};
use crate::diagnose::{breakdown_words, domain_problem};
use crate::spec::DeviceSpec;

/// The plant of one device, symbolic and lowered.
pub struct Actuator {
    /// Numeric parameters.
    pub params: Params,
    /// γ as a kernel of the graph (normalised on request).
    pub gamma: FnId,
    /// γ's singularity analysis and series branches over [−span, span].
    pub kernel: KernelDesign,
    /// The branches in the form the lowering takes.
    pub branches: Vec<KernelBranches>,
    /// θ ↦ [γ, γ′, γ″, γ‴].
    pub family: Program,
    /// max(|θ_min|, θ_max): γ(θ) and γ(−θ) are both needed on [−span, span].
    pub span: f64,
    /// The state symbols θ, ω, V_ap.
    pub states: [SymbolId; 3],
    /// The state names as the programs call them.
    pub state_names: [&'static str; 3],
    /// The drive input V_sp (the amplifier's set-point, u + V_B).
    pub input: SymbolId,
    /// θ̇, ω̇, V̇_ap as expressions of the states and the input.
    pub rhs: [NodeId; 3],
    /// The electrostatic torque T_e of (6), an expression of θ and V_ap.
    pub torque: NodeId,
    /// (θ, ω, V_ap, V_sp) ↦ (θ̇, ω̇, V̇_ap).
    pub plant: Program,
}

/// Names of the plant program's inputs.
pub const PLANT_INPUTS: [&str; 4] = ["theta", "omega", "vap", "vsp"];
/// Names of the plant program's outputs.
pub const PLANT_OUTPUTS: [&str; 3] = ["dtheta", "domega", "dvap"];

/// The design parameters of a spec (C0 already evaluated).
pub(crate) fn params(spec: &DeviceSpec, c0: f64) -> Params {
    let m = &spec.mechanics;
    let o = &spec.operation;
    Params {
        c0,
        k: m.k,
        j: m.j,
        b: m.b,
        omega_n: m.omega_n,
        zeta: m.zeta,
        r: spec.electrical.r,
        cp: spec.electrical.cp,
        v_bias: o.v_bias,
        bias_electrode: spec.fixed_electrode().is_some(),
        theta_min: o.theta_min,
        theta_max: o.theta_max,
        kappa: spec.controller.kappa,
        kk: spec.controller.k,
    }
}

/// γ's kernel over [−span, span], normalised by γ(0) on request (paper-corrections §1), and
/// its γ family. Fails where γ is undefined inside the range or a branch cannot be designed.
fn gamma_kernel(
    g: &mut Graph,
    spec: &DeviceSpec,
    gamma_body: NodeId,
    span: f64,
    eps: f64,
) -> Result<(FnId, KernelDesign, Program), Vec<DesignError>> {
    let gkey = spec.capacitance.gamma.key.as_str();
    let o = &spec.operation;
    let theta_s = g.symbol("theta");
    let series_error = |e: SeriesError| {
        let hint = match e {
            SeriesError::NoBranch { .. } => {
                " (hint: each additive term of γ gets its own branches, so removable points \
                 in separate terms may be close; within one term they must lie further apart)"
            }
            _ => "",
        };
        vec![DesignError::at(
            gkey,
            format!("γ cannot be expanded at a singular point: {e}{hint}"),
        )]
    };
    let mut gamma = g.define_function("gamma", theta_s, gamma_body);
    let r = design_kernel(g, gamma, -span, span, 3, eps);
    let r = staged(g, gkey, "γ's breakdown points and series", r, series_error);
    let domain_err = |g: &mut Graph, within: f64| -> Option<Vec<DesignError>> {
        let p = domain_problem(g, &[gamma_body], theta_s, -span, span)?;
        (p.theta.abs() <= within).then(|| {
            vec![DesignError::at(
                gkey,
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
        Err(e) => return Err(domain_err(g, span).unwrap_or(e)),
    };
    if let Some(bad) = kernel.genuine_singularities().first().map(|b| (*b).clone()) {
        // An operation outside its domain at or before the breakdown is the better culprit
        // (sqrt of a negative number, not the 0/0 next to it).
        if let Some(e) = domain_err(g, bad.x.abs()) {
            return Err(e);
        }
        // γ(θ) and γ(−θ) must both exist on the operating range: the model breaks down
        // (a gap or log argument reaches 0, typically the touch angle) inside it.
        // Near the edge of the range it is the range that is too wide (a touch angle);
        // well inside, it is γ that is undefined.
        let key = if bad.x.abs() < 0.5 * span {
            gkey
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
    let lower_err = |e: mirror_symbolic::LowerError| vec![DesignError::at(gkey, e.to_string())];
    if spec.capacitance.normalize {
        let r = family_program(g, &kernel, "theta", 0, &LowerOptions::default());
        let fam = staged(g, gkey, "γ", r, lower_err)?;
        let g0 = Evaluator::new(&fam).eval_vec(&[0.0])[0];
        if !(g0.is_finite() && g0 > 0.0) {
            return Err(vec![DesignError::at(
                gkey,
                format!("cannot normalise: γ(0) = {g0:e}"),
            )]);
        }
        // The normalised γ has the same singular points; its branches are redesigned.
        let scaled = g.scale(1.0 / g0, gamma_body);
        gamma = g.define_function("gamma", theta_s, scaled);
        let r = design_kernel(g, gamma, -span, span, 3, eps);
        kernel = staged(g, gkey, "the normalised γ's series", r, series_error)?;
    }
    let r = family_program(g, &kernel, "theta", 3, &LowerOptions::default());
    let family = staged(g, gkey, "γ′, γ″, γ‴", r, lower_err)?;
    // γ and γ′ must be finite numbers wherever γ(θ) or γ(−θ) is used: where they are not,
    // the operation that fails (sqrt or powf of a negative, an overflow) is the culprit.
    let mut ev = Evaluator::new(&family);
    let not_finite = range_grid(&family, -span, span, 1024)
        .into_iter()
        .any(|t| ev.eval_vec(&[t])[..2].iter().any(|v| !v.is_finite()));
    if not_finite {
        let d1 = g.derivative(gamma_body, theta_s);
        let found = domain_problem(g, &[gamma_body], theta_s, -span, span)
            .map(|p| p.message("γ"))
            .or_else(|| domain_problem(g, &[d1], theta_s, -span, span).map(|p| p.message("γ′")));
        if let Some(m) = found {
            return Err(vec![DesignError::at(
                gkey,
                format!(
                    "{m}, inside the range ±max(|θ_min|, θ_max) = ±{:.4}° where γ(θ) and γ(−θ) are needed",
                    span.to_degrees()
                ),
            )]);
        }
    }
    check_switch_overs(&family, eps, span).map_err(|m| vec![DesignError::at(gkey, m)])?;
    Ok((gamma, kernel, family))
}

/// Builds the actuator of `spec` on `g`, whose γ body is `gamma_body`, with series branches
/// designed for unit roundoff `eps`.
pub(crate) fn build(
    g: &mut Graph,
    spec: &DeviceSpec,
    gamma_body: NodeId,
    c0: f64,
    eps: f64,
) -> Result<Actuator, Vec<DesignError>> {
    let params = params(spec, c0);
    let gkey = spec.capacitance.gamma.key.as_str();
    let span = params.theta_max.max(-params.theta_min);
    let (gamma, kernel, family) = gamma_kernel(g, spec, gamma_body, span, eps)?;
    let branches = vec![kernel.lowering_branches()];

    let eq = plant_equations(g, gamma, &params, Quantities::Values);
    let [theta_s, om_s, v_s] = eq.states;
    let vsp_s = eq.input;
    let rhs = eq.rhs;
    let plant_out: Vec<(String, NodeId)> = PLANT_OUTPUTS
        .iter()
        .map(|n| n.to_string())
        .zip(rhs)
        .collect();
    let plant_in: Vec<(String, SymbolId)> = PLANT_INPUTS
        .iter()
        .map(|n| n.to_string())
        .zip([theta_s, om_s, v_s, vsp_s])
        .collect();
    let r = lower(
        g,
        &plant_in,
        &plant_out,
        &branches,
        &LowerOptions::default(),
    );
    let plant = staged(g, gkey, "the plant (7)", r, |e| {
        vec![DesignError::at(gkey, e.to_string())]
    })?;
    Ok(Actuator {
        params,
        gamma,
        kernel,
        branches,
        family,
        span,
        states: [theta_s, om_s, v_s],
        state_names: ["theta", "omega", "vap"],
        input: vsp_s,
        rhs,
        torque: eq.torque,
        plant,
    })
}

/// How the named quantities of a derivation (C0, J, b, k, R, Cp, V_B, the gains, …) enter
/// the graph: as their values (the design, what is lowered and emitted) or as symbols named
/// after them (the explanation, [`crate::explain()`], which prints formulas in the paper's
/// terms). Both go through the same stage code, so the explanation is the derivation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantities {
    /// Named constants bound to their values ([`Graph::named_constant`]): the design. The
    /// simplifier folds nothing into them, so the emitted code names them (the module's
    /// consts) and a changed parameter changes its const, not the temporaries using it.
    Values,
    /// Symbols named after the quantities: the explanation.
    Symbols,
    /// Constants, except the one named, which is a symbol (a program input, e.g. `V_B` for
    /// the statics over a bias sweep).
    ValuesExcept(&'static str),
}

impl Quantities {
    /// The quantity `name` of value `value`: the named constant `name` bound to `value`, or
    /// the free symbol `name`.
    pub fn node(self, g: &mut Graph, name: &str, value: f64) -> NodeId {
        match self {
            Quantities::Values => g.named_constant(name, value),
            Quantities::Symbols => g.var(name),
            Quantities::ValuesExcept(n) if n == name => g.var(name),
            Quantities::ValuesExcept(_) => g.constant(value),
        }
    }
}

/// The plant's equations on a graph: states, input, right-hand sides, and the torque.
pub(crate) struct PlantEquations {
    /// θ, ω, V_ap.
    pub states: [SymbolId; 3],
    /// V_sp.
    pub input: SymbolId,
    /// θ̇, ω̇, V̇_ap.
    pub rhs: [NodeId; 3],
    /// T_e of (6).
    pub torque: NodeId,
}

/// The plant (1), (5)–(7) of the kernel `gamma`, with the named quantities of `p` entered
/// as `q` says. The nodes are created in the same order either way (constants aside), so
/// the design's graph, and the emitted code's evaluation order, do not depend on `q`.
pub(crate) fn plant_equations(
    g: &mut Graph,
    gamma: FnId,
    p: &Params,
    q: Quantities,
) -> PlantEquations {
    let theta_s = g.symbol("theta");
    let (om_s, v_s, vsp_s) = (g.symbol("omega"), g.symbol("vap"), g.symbol("vsp"));
    let th = g.sym(theta_s);
    let om = g.sym(om_s);
    let v = g.sym(v_s);
    let vsp = g.sym(vsp_s);
    let c0n = q.node(g, "C0", p.c0);
    // The drive layout: the amplifier electrode C_ep(θ) = C0 γ(θ) at V_ap, and the fixed
    // one, if any, C_en(θ) = C0 γ(−θ) at V_B (paper-corrections §3). The nodes are created
    // in the same order as the paper's two-electrode layout always was.
    let mth = p.bias_electrode.then(|| g.neg(th));
    let gp = g.apply(gamma, 0, th);
    let gn = mth.map(|m| g.apply(gamma, 0, m));
    let cep = g.mul(c0n, gp);
    let cen = gn.map(|n| g.mul(c0n, n));
    let dcep = g.derivative(cep, theta_s);
    let dcen = cen.map(|c| g.derivative(c, theta_s));
    let vb = dcen.map(|_| q.node(g, "V_B", p.v_bias));
    let half = g.constant(0.5);
    // (6): T_e = ½ Σ C_i′ V_i² = ½ (C_ep′ V_ap² + C_en′ V_B²)
    let v2 = g.powi(v, 2);
    let vb2 = vb.map(|vb| g.powi(vb, 2));
    let t1 = g.mul(dcep, v2);
    let tsum = match (dcen, vb2) {
        (Some(dcen), Some(vb2)) => {
            let t2 = g.mul(dcen, vb2);
            g.add(t1, t2)
        }
        _ => t1,
    };
    let torque = g.mul(half, tsum);
    // (1): J θ̈ = −b ω − k θ + T_e
    let b = q.node(g, "b", p.b);
    let nb = g.neg(b);
    let bo = g.mul(nb, om);
    let k = q.node(g, "k", p.k);
    let nk = g.neg(k);
    let kt = g.mul(nk, th);
    let net = g.sum(&[bo, kt, torque]);
    let j = q.node(g, "J", p.j);
    let domega = g.div(net, j);
    // Circuit (Fig. 3): (V_sp − V)/R = Cp V̇ + d(C_ep V)/dt  ⇒  V̇ = ((V_sp − V)/R − Ċ_ep V)/(Cp + C_ep)
    let dcep_dt = g.mul(dcep, om);
    let drive = g.sub(vsp, v);
    let r = q.node(g, "R", p.r);
    let i_amp = g.div(drive, r);
    let cdot_v = g.mul(dcep_dt, v);
    let num = g.sub(i_amp, cdot_v);
    let cpn = q.node(g, "Cp", p.cp);
    let ctot = g.add(cpn, cep);
    let dv = g.div(num, ctot);
    PlantEquations {
        states: [theta_s, om_s, v_s],
        input: vsp_s,
        rhs: [om, domega, dv],
        torque,
    }
}

/// A uniform grid of `n + 1` points on `[lo, hi]`, plus every series-branch centre and both
/// sides of every switch-over inside it, so that no check on the grid skips a branch.
pub(crate) fn range_grid(program: &Program, lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let mut ts: Vec<f64> = (0..=n)
        .map(|i| lo + (hi - lo) * i as f64 / n as f64)
        .collect();
    for v in &program.variants {
        let (c, r) = (v.guard.center, v.guard.radius);
        for t in [
            c,
            c - r * (1.0 + 1e-9),
            c - r * (1.0 - 1e-9),
            c + r * (1.0 - 1e-9),
            c + r * (1.0 + 1e-9),
        ] {
            if t >= lo && t <= hi {
                ts.push(t);
            }
        }
    }
    ts.sort_by(f64::total_cmp);
    ts.dedup();
    ts
}

/// The design's own consistency check of the γ family as lowered: at every switch-over
/// between a series branch and the closed form, the program's values just inside and just
/// outside the guard agree (relative to the larger magnitude, per derivative order) to
/// √eps, wherever the switch-over lies in [−span, span] (γ(θ) and γ(−θ) on the range).
/// A disagreement is an error, never a silent jump.
fn check_switch_overs(family: &Program, eps: f64, span: f64) -> Result<(), String> {
    let mut ev = Evaluator::new(family);
    let tol = eps.sqrt();
    for v in &family.variants {
        let (c, r) = (v.guard.center, v.guard.radius);
        let at_centre = ev.eval_vec(&[c]);
        for side in [-1.0f64, 1.0] {
            if (c + side * r).abs() > span {
                continue; // the closed form is never used there
            }
            let inside = ev.eval_vec(&[c + side * r * (1.0 - 1e-9)]);
            let outside = ev.eval_vec(&[c + side * r * (1.0 + 1e-9)]);
            for m in 0..inside.len() {
                let mag = inside[m]
                    .abs()
                    .max(outside[m].abs())
                    .max(at_centre[m].abs());
                let diff = (inside[m] - outside[m]).abs();
                let agrees = diff.partial_cmp(&(tol * mag)).is_some_and(|o| o.is_le());
                if !agrees || !at_centre[m].is_finite() {
                    return Err(format!(
                        "the series branch of γ at θ = {c:.6e} and the closed form disagree at \
                         the switch-over θ = {:.6e}: γ^({m}) = {:e} inside, {:e} outside \
                         (relative {:.1e}, at most {tol:.1e} accepted; γ^({m})({c:.6e}) = {:e})",
                        c + side * r,
                        inside[m],
                        outside[m],
                        diff / mag,
                        at_centre[m]
                    ));
                }
            }
        }
    }
    Ok(())
}
