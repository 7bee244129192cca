//! Adaptive backstepping with barrier Lyapunov functions: the paper's barriers kept for any
//! constant error of k, C0, b (and J) inside the `[uncertainty]` box.
//!
//! The mechanics is linear in its parameters. With a = J/C0, k' = k/C0, b' = b/C0 and the
//! electrostatic torque per unit C0, Φ = T_e/C0 = g(θ)·v_ap + q(θ) (taken from the actuator
//! stage's torque, so it is C0-free and exactly known),
//!
//! ```text
//! a·ω̇ = −k'·θ − b'·ω + Φ(θ, V_ap),        ω̇ = p_c·Φ − p_k·θ − p_b·ω  (p = C0/J, k/J, b/J).
//! ```
//!
//! Step 1 is the paper's: z1 = θ − y_d, α1 = −c1 z1 + ẏ_d (parameter-free, so is α̇1).
//! Step 2, weighted by the unknown a so that no unknown gain multiplies the virtual control:
//! z2 = ω − α1, w = α̇1 − c2 z2,
//!
//! ```text
//! α2 = [â·w + k̂'·θ + b̂'·ω − q − (k1/k2)(κ2² − z2²)·z1/(κ1² − z1²)] / g,
//! a·ż2 = g·z3 − a·c2·z2 − coupling − ã·w − k̃'·θ − b̃'·ω        (ϑ̃ = ϑ − ϑ̂).
//! ```
//!
//! Step 3: z3 = v_ap − α2(θ, ω, y_d…ÿ_d, ϑ̂). α̇2 is a total derivative in which only ω̇ is
//! unknown; it is estimated with a second, separate set p̂ (overparameterisation: p_c = 1/a
//! is estimated on its own), so ż3 = −∂α2/∂ω·p̃ᵀφ3 − c3 z3 − coupling, φ3 = (Φ, −θ, −ω), with
//!
//! ```text
//! V_sp = [α̂̇2 − c3·z3 − (k2/k3)(κ3² − z3²)·g·z2/(κ2² − z2²) − f3] / g3,   u = V_sp − V_B.
//! ```
//!
//! With s_i = z_i/(κ_i² − z_i²), the update laws (before projection) are
//! ϑ̂̇ = −Γϑ·k2·s2·(w, θ, ω) and p̂̇ = −Γp·k3·s3·∂α2/∂ω·φ3, and
//!
//! ```text
//! V = k1·BLF1 + k2·a·BLF2 + k3·BLF3 + ½ϑ̃ᵀΓϑ⁻¹ϑ̃ + ½p̃ᵀΓp⁻¹p̃,   BLF_i = ½ln(κ_i²/(κ_i² − z_i²)),
//! V̇ = −k1·c1·z1·s1 − k2·a·c2·z2·s2 − k3·c3·z3·s3 ≤ 0.
//! ```
//!
//! Each estimate is kept in its box [lo, hi] widened by a boundary layer δ by a Lipschitz
//! projection built from |·| (Pomet–Praly): the outward part of the update is scaled down
//! linearly across the layer, which only adds terms ≤ 0 to V̇. Since V stays ≤ V(0), no
//! z_i reaches κ_i, whatever the parameter error in the box.
//!
//! Robustified, not estimated: the circuit (R, Cp, and C0 in Cp + C0γ). On the built-ins
//! C0γ/Cp ≈ 3e-7, so a C0 error changes v̇_ap by that fraction; the check `(circ)` reports
//! the size per device. R and Cp set the drive gain g3 in front of V_sp; they are taken as
//! known (an estimated 1/g3 would need a fourth estimate set and is left out).
//!
//! Estimates are states relative to a scale (the nominal value; the upper bound for a
//! nominal 0). `adaptation = [ω_k, ω_b, ω_c]` (rad/s) sets each adaptation loop's natural
//! frequency at a typical regressor (see [`internal_gains`]): ω_c adapts â and p̂_c, ω_k
//! adapts k̂' and p̂_k, ω_b adapts b̂' and p̂_b.

use std::collections::BTreeMap;

use mirror_symbolic::{Func, Graph, NodeId, SymbolId};

use super::{total_dt, ControlLaw, LawDesign, LawInput, LawState, LawStep};
use crate::design::{Condition, Conditions, DesignError, Params, CONTROLLER_OUTPUTS};
use crate::spec::{DeviceSpec, ParamBound, UNCERTAIN_PARAMS};

/// Adaptive backstepping with barrier Lyapunov functions and projected parameter estimates.
pub struct AdaptiveBarrier;

/// Default `adaptation = [ω_k, ω_b, ω_c]`, rad/s.
pub const DEFAULT_ADAPTATION: [f64; 3] = [1.0e7, 1.0e7, 1.0e7];

/// The internal adaptation gains Γ_i (on the estimates relative to their scales) that give
/// each estimate's adaptation loop, linearised at z = 0 with its regressor at its typical
/// size, the natural frequency ω (`adaptation`, rad/s): Γ_i = ω²·(BLF weight's κ²/k)/R_i².
/// Typical regressors at θ_typ = max(|θ_min|, θ_max): step 2 (the a·ω̇ equation),
/// R = (k/C0)·θ_typ for â (w ≈ ω_n²θ) and k̂′, 2ζ·(k/C0)·θ_typ for b̂′ (ω ≈ ω_nθ), with
/// ω² = Γ·k2·R²/(a·κ2²); step 3 (the v_ap equation), R = D·ω_n²θ_typ·(1, 1, 2ζ) with
/// D = (J/C0)(c1 + c2)/max g the size of ∂α2/∂ω, with ω² = Γ·k3·R²/κ3².
pub fn internal_gains(p: &Params, c: [f64; 3], omega: [f64; 3], g2_abs_max: f64) -> [f64; 6] {
    let th = p.theta_max.max(-p.theta_min);
    let a0 = p.j / p.c0;
    let kc = p.k / p.c0;
    let wn2 = p.k / p.j;
    let zeta2 = (2.0 * p.zeta).max(1e-3);
    let gmax = a0 * g2_abs_max;
    let d = a0 * (c[0] + c[1]) / gmax;
    let r = [
        kc * th,
        kc * th,
        zeta2 * kc * th,
        d * wn2 * th,
        d * wn2 * th,
        zeta2 * d * wn2 * th,
    ];
    let mut out = [0.0; 6];
    for i in 0..6 {
        let w = omega[ESTIMATES[i].2];
        let (kap2, kw, m) = if i < 3 {
            (p.kappa[1] * p.kappa[1], p.kk[1], a0)
        } else {
            (p.kappa[2] * p.kappa[2], p.kk[2], 1.0)
        };
        out[i] = w * w * m * kap2 / (kw * r[i] * r[i]);
    }
    out
}

/// The boundary layer of the projection, as a fraction of each box's width (at least
/// [`MIN_LAYER`] of the scale, at most half the lower bound so that a positive parameter's
/// estimate stays positive).
pub const LAYER_FRACTION: f64 = 0.05;
/// The smallest boundary layer, relative to the estimate's scale.
pub const MIN_LAYER: f64 = 1e-3;
/// The largest relative error of v̇_ap's model that the robustified circuit accepts (the
/// `(circ)` check).
pub const CIRCUIT_TOLERANCE: f64 = 1e-3;

/// The six estimates: name, what it is, which adaptation frequency (0 = ω_k, 1 = ω_b, 2 = ω_c).
pub const ESTIMATES: [(&str, &str, usize); 6] = [
    ("a_hat", "J/C0", 2),
    ("kc_hat", "k/C0", 0),
    ("bc_hat", "b/C0", 1),
    ("pc_hat", "C0/J", 2),
    ("pk_hat", "k/J", 0),
    ("pb_hat", "b/J", 1),
];

/// The internal adaptation gains' names, in [`ESTIMATES`] order.
pub const GAIN_NAMES: [&str; 6] = ["Γ_a", "Γ_kc", "Γ_bc", "Γ_pc", "Γ_pk", "Γ_pb"];

/// How each estimate's update is formed, in [`ESTIMATES`] order (s_i = z_i/(κ_i² − z_i²),
/// Proj the projection onto the box).
const UPDATE_RULES: [(&str, &str); 6] = [
    ("â̇ (a_hat)", "Proj(−Γ_a·k2·s2·(α̇1 − c2·z2))"),
    ("k̂′̇ (kc_hat)", "Proj(−Γ_kc·k2·s2·θ)"),
    ("b̂′̇ (bc_hat)", "Proj(−Γ_bc·k2·s2·ω)"),
    ("p̂̇_c (pc_hat)", "Proj(−Γ_pc·k3·s3·∂α2/∂ω·Φ)"),
    ("p̂̇_k (pk_hat)", "Proj(Γ_pk·k3·s3·∂α2/∂ω·θ)"),
    ("p̂̇_b (pb_hat)", "Proj(Γ_pb·k3·s3·∂α2/∂ω·ω)"),
];

/// One estimated parameter: its nominal value, its scale (the state is value/scale), its
/// box [lo, hi] (absolute) and the projection's layer δ (relative to the scale).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// The nominal value (the estimate's start).
    pub nominal: f64,
    /// The scale: the state x̂ is the estimate divided by it.
    pub scale: f64,
    /// The box [lo, hi] in the parameter's unit.
    pub bounds: [f64; 2],
    /// The projection's boundary layer, relative to the scale.
    pub layer: f64,
}

impl Estimate {
    /// The box relative to the scale, [lo, hi]/scale.
    pub fn relative(&self) -> [f64; 2] {
        [self.bounds[0] / self.scale, self.bounds[1] / self.scale]
    }
}

/// Largest factor between an absolute uncertainty bound and the nominal value.
pub const MAX_BOX_FACTOR: f64 = 100.0;

/// The physical intervals of k, C0, b, J from the spec's `[uncertainty]` table, with the
/// key and message of the first bound that excludes its nominal value.
pub fn parameter_box(spec: &DeviceSpec, p: &Params) -> Result<[[f64; 2]; 4], DesignError> {
    let nominal = [p.k, p.c0, p.b, p.j];
    let mut out = [[0.0; 2]; 4];
    for i in 0..4 {
        let n = nominal[i];
        out[i] = match spec.uncertainty.bounds[i] {
            None => [n, n],
            Some(ParamBound::Relative(t)) => [n * (1.0 - t), n * (1.0 + t)],
            Some(ParamBound::Absolute([lo, hi])) => {
                if !(lo <= n && n <= hi) {
                    return Err(DesignError::at(
                        &format!("uncertainty.{}", UNCERTAIN_PARAMS[i]),
                        format!(
                            "the box [{lo:e}, {hi:e}] of `{}` does not contain its nominal value {n:e}",
                            UNCERTAIN_PARAMS[i]
                        ),
                    ));
                }
                if !(lo > 0.0 && lo * MAX_BOX_FACTOR >= n && hi <= n * MAX_BOX_FACTOR) {
                    return Err(DesignError::at(
                        &format!("uncertainty.{}", UNCERTAIN_PARAMS[i]),
                        format!(
                            "the box [{lo:e}, {hi:e}] of `{}` reaches beyond a factor \
                             {MAX_BOX_FACTOR} either side of its nominal value {n:e}: an \
                             uncertainty box is a tolerance (a relative bound < 1 reaches \
                             down to nominal/100 at 0.99), not a search range, and the \
                             adaptive law's estimates need a positive lower bound",
                            UNCERTAIN_PARAMS[i]
                        ),
                    ));
                }
                [lo, hi]
            }
        };
    }
    Ok(out)
}

/// The six estimates' nominal values, scales, boxes and layers ([`ESTIMATES`] order) for
/// the physical box `b` of k, C0, b, J.
pub fn estimates(p: &Params, b: &[[f64; 2]; 4]) -> [Estimate; 6] {
    let [k, c, d, j] = *b;
    let ratio = |n: [f64; 2], den: [f64; 2]| [n[0] / den[1], n[1] / den[0]];
    let nominal = [
        p.j / p.c0,
        p.k / p.c0,
        p.b / p.c0,
        p.c0 / p.j,
        p.k / p.j,
        p.b / p.j,
    ];
    let boxes = [
        ratio(j, c),
        ratio(k, c),
        ratio(d, c),
        ratio(c, j),
        ratio(k, j),
        ratio(d, j),
    ];
    let mut out = [Estimate {
        nominal: 0.0,
        scale: 1.0,
        bounds: [0.0; 2],
        layer: 0.0,
    }; 6];
    for i in 0..6 {
        let [lo, hi] = boxes[i];
        let scale = if nominal[i] > 0.0 {
            nominal[i]
        } else if hi > 0.0 {
            hi
        } else {
            1.0
        };
        let (rlo, rhi) = (lo / scale, hi / scale);
        let layer = (LAYER_FRACTION * (rhi - rlo)).max(MIN_LAYER);
        let layer = if rlo > 0.0 {
            layer.min(0.5 * rlo)
        } else {
            layer
        };
        out[i] = Estimate {
            nominal: nominal[i],
            scale,
            bounds: [lo, hi],
            layer,
        };
    }
    out
}

/// min(max(x, 0), 1) = (1 + |x| − |x − 1|)/2.
fn clamp01(g: &mut Graph, x: NodeId) -> NodeId {
    let ax = g.call(Func::Abs, x);
    let one = g.constant(1.0);
    let xm1 = g.sub(x, one);
    let axm1 = g.call(Func::Abs, xm1);
    let d = g.sub(ax, axm1);
    let s = g.add(one, d);
    g.scale(0.5, s)
}

/// The Lipschitz projection of the update `r` of the estimate `x` onto [lo − δ, hi + δ]:
/// r − max(r, 0)·clamp01((x − hi)/δ) − min(r, 0)·clamp01((lo − x)/δ).
fn project(g: &mut Graph, x: NodeId, r: NodeId, lo: f64, hi: f64, delta: f64) -> NodeId {
    let ar = g.call(Func::Abs, r);
    let sum = g.add(r, ar);
    let pos = g.scale(0.5, sum);
    let dif = g.sub(r, ar);
    let neg = g.scale(0.5, dif);
    let hin = g.constant(hi);
    let over = g.sub(x, hin);
    let over = g.scale(1.0 / delta, over);
    let up = clamp01(g, over);
    let lon = g.constant(lo);
    let under = g.sub(lon, x);
    let under = g.scale(1.0 / delta, under);
    let dn = clamp01(g, under);
    let cut_up = g.mul(pos, up);
    let cut_dn = g.mul(neg, dn);
    let cuts = g.add(cut_up, cut_dn);
    g.sub(r, cuts)
}

/// ½·ln(κ²/(κ² − z²)) and z/(κ² − z²).
fn barrier(g: &mut Graph, kappa: NodeId, z: NodeId) -> (NodeId, NodeId) {
    let kk = g.powi(kappa, 2);
    let zz = g.powi(z, 2);
    let den = g.sub(kk, zz);
    let ratio = g.div(kk, den);
    let l = g.call(Func::Ln, ratio);
    let half = g.scale(0.5, l);
    (half, g.div(z, den))
}

impl ControlLaw for AdaptiveBarrier {
    fn name(&self) -> &'static str {
        "adaptive_barrier"
    }

    fn summary(&self) -> &'static str {
        "adaptive backstepping with barrier Lyapunov functions: |z_i| < κ_i kept for any \
         constant k, C0, b, J inside [uncertainty], estimates (J/C0, k/C0, b/C0, C0/J, k/J, \
         b/J) projected onto their box"
    }

    fn keys(&self) -> &'static [&'static str] {
        &["kappa", "k", "sigma", "c", "adaptation"]
    }

    fn barrier_domain(&self) -> bool {
        true
    }

    fn controller_doc(&self) -> &'static str {
        "Adaptive backstepping–barrier controller: [u, z1 = θ − y_d, z2 = ω − α1, z3 = V_ap² − α2(ϑ̂), α2] from the state, y_d…y_d‴ and the six parameter estimates (relative to nominal); α̇2 is a total derivative with ω̇ from the estimates p̂ and ϑ̂̇ from the update laws."
    }

    fn lyapunov_doc(&self) -> &'static str {
        "Lyapunov function V = k1·BLF1 + k2·a·BLF2 + k3·BLF3 + ½Σ(x_i − x̂_i)²/Γ_i of the adaptive law, at the nominal parameters (exact when the plant is nominal)."
    }

    fn gains_doc(&self) -> &'static str {
        "Gains [c1, c2, c3] of the three backstepping steps, in 1/s (the paper's synthesis for σ, or given); the law needs only c_i > 0."
    }

    fn derive(&self, g: &mut Graph, input: &LawInput<'_>) -> Result<LawDesign, Vec<DesignError>> {
        let spec = input.spec;
        let form = input.form;
        let p = input.params;
        let q = input.quantities;
        refuse_extended_state(spec)?;
        let (mut gains, _) =
            super::barrier_backstepping::gains_and_conditions(spec, p, form.g2_abs_max);
        let [c1, c2, c3] = gains.c;
        let gam = spec.controller.adaptation.unwrap_or(DEFAULT_ADAPTATION);
        let pbox = parameter_box(spec, p).map_err(|e| vec![e])?;
        let est = estimates(p, &pbox);
        let om_s = input.states[1];
        let [th, om] = [input.states[0], om_s].map(|s| g.sym(s));
        let v2 = form.x[2];
        let y: Vec<NodeId> = input.reference.iter().map(|&s| g.sym(s)).collect();
        let node = |g: &mut Graph, name: &str, v: f64| q.node(g, name, v);
        let kap: Vec<NodeId> = (0..3)
            .map(|i| node(g, &format!("κ{}", i + 1), p.kappa[i]))
            .collect();
        let kw: Vec<NodeId> = (0..3)
            .map(|i| node(g, &format!("k{}", i + 1), p.kk[i]))
            .collect();
        // Φ = T_e/C0 = g·v_ap + q, with v_ap = V_ap².
        let c0 = node(g, "C0", p.c0);
        let (phi, gphi, qphi) = torque_split(g, input, c0)?;
        // The estimates, as states relative to their scale.
        let syms: Vec<SymbolId> = ESTIMATES.iter().map(|(n, _, _)| g.symbol(n)).collect();
        let hat: Vec<NodeId> = (0..6)
            .map(|i| {
                let x = g.sym(syms[i]);
                let s = node(g, &format!("{}_scale", ESTIMATES[i].0), est[i].scale);
                g.mul(s, x)
            })
            .collect();
        // Step 1.
        let z1 = g.sub(th, y[0]);
        let c1n = node(g, "c1", c1);
        let c1z1 = g.mul(c1n, z1);
        let alpha1 = g.sub(y[1], c1z1);
        let z2 = g.sub(om, alpha1);
        let dalpha1 = total_dt(g, input, alpha1);
        debug_assert!(!g.depends_on(alpha1, om_s), "α1 is parameter-free");
        let (b1, s1) = barrier(g, kap[0], z1);
        let (b2, s2) = barrier(g, kap[1], z2);
        // Step 2.
        let c2n = node(g, "c2", c2);
        let c2z2 = g.mul(c2n, z2);
        let w = g.sub(dalpha1, c2z2);
        let k2k = g.powi(kap[1], 2);
        let z2z = g.powi(z2, 2);
        let gap2 = g.sub(k2k, z2z);
        let k1n = kw[0];
        let k2inv = g.powi(kw[1], -1);
        let coup1 = g.product(&[k1n, k2inv, gap2, s1]);
        let aw = g.mul(hat[0], w);
        let kt = g.mul(hat[1], th);
        let bo = g.mul(hat[2], om);
        let num2 = g.sum(&[aw, kt, bo]);
        let num2 = g.sub(num2, qphi);
        let num2 = g.sub(num2, coup1);
        let alpha2 = g.div(num2, gphi);
        let z3 = g.sub(v2, alpha2);
        let (b3, s3) = barrier(g, kap[2], z3);
        // Update laws (before projection), relative to the scales, with the internal gains Γ
        // that make each adaptation loop's natural frequency the given one.
        let gint = internal_gains(p, gains.c, gam, form.g2_abs_max);
        let gnode: Vec<NodeId> = (0..6).map(|i| node(g, GAIN_NAMES[i], gint[i])).collect();
        let regress2 = [w, th, om];
        let mut raw = Vec::with_capacity(6);
        for i in 0..3 {
            let sc = node(g, &format!("{}_scale", ESTIMATES[i].0), est[i].scale);
            let m1 = g.constant(-1.0);
            raw.push(g.product(&[m1, gnode[i], sc, kw[1], s2, regress2[i]]));
        }
        let dth_a2 = g.derivative(alpha2, om_s);
        let mth = g.neg(th);
        let mom = g.neg(om);
        let phi3 = [phi, mth, mom];
        for i in 3..6 {
            let sc = node(g, &format!("{}_scale", ESTIMATES[i].0), est[i].scale);
            let m1 = g.constant(-1.0);
            raw.push(g.product(&[m1, gnode[i], sc, kw[2], s3, dth_a2, phi3[i - 3]]));
        }
        let xs: Vec<NodeId> = syms.iter().map(|&s| g.sym(s)).collect();
        let updates: Vec<NodeId> = (0..6)
            .map(|i| {
                let [lo, hi] = est[i].relative();
                project(g, xs[i], raw[i], lo, hi, est[i].layer)
            })
            .collect();
        // α̇2: the plant's θ̇ and the reference exactly, ω̇ from p̂, ϑ̂̇ from the update laws.
        let omdot_hat = {
            let a = g.mul(hat[3], phi);
            let b = g.mul(hat[4], mth);
            let c = g.mul(hat[5], mom);
            g.sum(&[a, b, c])
        };
        let dalpha2 = alpha2_dot(g, input, alpha2, omdot_hat, &syms, &updates);
        // Step 3: the drive.
        let (f3, g3) = form.drive_step(g);
        let c3n = node(g, "c3", c3);
        let c3z3 = g.mul(c3n, z3);
        let k3k = g.powi(kap[2], 2);
        let z3z = g.powi(z3, 2);
        let gap3 = g.sub(k3k, z3z);
        let k3inv = g.powi(kw[2], -1);
        let coup2 = g.product(&[kw[1], k3inv, gap3, gphi, s2]);
        let t3 = g.sub(dalpha2, c3z3);
        let t3 = g.sub(t3, coup2);
        let t3 = g.sub(t3, f3);
        let vsp = g.div(t3, g3);
        let vb = node(g, "V_B", p.v_bias);
        let u = g.sub(vsp, vb);
        // V at the nominal parameters.
        let a0 = node(g, "J/C0", p.j / p.c0);
        let lyapunov = lyapunov(g, &kw, a0, [b1, b2, b3], &est, &xs, &gnode);
        let outputs = CONTROLLER_OUTPUTS
            .iter()
            .map(|s| s.to_string())
            .zip([u, z1, z2, z3, alpha2])
            .collect();
        let states = estimate_states(&syms, &updates, &est);
        let steps = steps(
            &Named {
                phi,
                z1,
                alpha1,
                z2,
                dalpha1,
                alpha2,
                z3,
                omdot_hat,
                dalpha2,
                u,
                lyapunov,
            },
            &updates,
        );
        let vap_dot = (q == crate::actuator::Quantities::Values).then_some(form.vap_dot);
        let conditions = conditions(g, input, &est, gains.c, gam, vap_dot);
        report_gains(&mut gains, gam, gint);
        Ok(LawDesign {
            outputs,
            lyapunov,
            gains,
            conditions,
            steps,
            states,
        })
    }
}

fn conditions(
    g: &mut Graph,
    input: &LawInput<'_>,
    est: &[Estimate; 6],
    c: [f64; 3],
    gam: [f64; 3],
    vap_dot: Option<NodeId>,
) -> Conditions {
    let p = input.params;
    let mut out = Vec::new();
    let cmin = c.iter().copied().fold(f64::INFINITY, f64::min);
    out.push(Condition {
        label: "(A1)",
        gain: "c_i",
        rule: "min(c1, c2, c3) > 0 (V̇ = −k1c1z1s1 − k2·a·c2z2s2 − k3c3z3s3 ≤ 0)",
        value: cmin,
        bound: 0.0,
        holds: cmin > 0.0,
        inputs: vec![("c1", c[0]), ("c2", c[1]), ("c3", c[2])],
    });
    let gmin = gam.iter().copied().fold(f64::INFINITY, f64::min);
    out.push(Condition {
        label: "(A2)",
        gain: "ω_ad",
        rule: "min(ω_k, ω_b, ω_c) > 0 (adaptation frequencies; Γ positive definite)",
        value: gmin,
        bound: 0.0,
        holds: gmin > 0.0,
        inputs: vec![("ω_k", gam[0]), ("ω_b", gam[1]), ("ω_c", gam[2])],
    });
    // The projection keeps J/C0, k/C0, C0/J, k/J (positive parameters) positive; b may be 0.
    let lowest = [0, 1, 3, 4]
        .iter()
        .map(|&i| est[i].relative()[0] - est[i].layer)
        .fold(f64::INFINITY, f64::min);
    out.push(Condition {
        label: "(P1)",
        gain: "box",
        rule: "lo − δ > 0 for the estimates of J/C0, k/C0, C0/J, k/J (the projection keeps them positive; the law divides by no estimate)",
        value: lowest,
        bound: 0.0,
        holds: lowest > 0.0,
        inputs: est
            .iter()
            .zip(ESTIMATES)
            .map(|(e, (n, _, _))| (n, e.relative()[0] - e.layer))
            .collect(),
    });
    let inside = est
        .iter()
        .map(|e| {
            let x0 = e.nominal / e.scale;
            let [lo, hi] = e.relative();
            (x0 - lo).min(hi - x0)
        })
        .fold(f64::INFINITY, f64::min);
    out.push(Condition {
        label: "(P2)",
        gain: "x̂(0)",
        rule: "every initial estimate inside its box: min(x̂(0) − lo, hi − x̂(0)) ≥ 0",
        value: inside,
        bound: 0.0,
        holds: inside >= -1e-12,
        inputs: Vec::new(),
    });
    let signs = input.form.signs.iter().all(|s| s.holds);
    out.push(Condition {
        label: "(P3)",
        gain: "g, g3",
        rule: "g = ∂Φ/∂v_ap and g3 = ∂v̇_ap/∂V_sp of one sign on the range (the law divides only by these, never by an estimate)",
        value: if signs { 1.0 } else { 0.0 },
        bound: 1.0,
        holds: signs,
        inputs: Vec::new(),
    });
    let tol_c0 = match input.spec.uncertainty.bounds[1] {
        None => 0.0,
        Some(b) => {
            let [lo, hi] = b.factors(p.c0);
            (1.0 - lo).max(hi - 1.0)
        }
    };
    let ratio = vap_dot.map_or(f64::NAN, |vd| circuit_ratio(g, input, vd));
    let err = tol_c0 * ratio;
    out.push(Condition {
        label: "(circ)",
        gain: "robust",
        rule: "robustified circuit: C0-uncertainty × max C0γ/(Cp + C0γ) ≤ 1e-3 (v̇_ap's relative model error)",
        value: CIRCUIT_TOLERANCE - err,
        bound: 0.0,
        holds: err.is_nan() || err <= CIRCUIT_TOLERANCE,
        inputs: vec![
            ("C0 uncertainty", tol_c0),
            ("max C0γ/(Cp + C0γ)", ratio),
            ("relative error", err),
        ],
    });
    Conditions(out)
}

/// The robustified circuit's size: max over [θ_min, θ_max] of C0γ/(Cp + C0γ) =
/// 1 − Cp·R·∂V̇_ap/∂V_sp (C0γ from the drive gain ∂V̇_ap/∂V_sp = 1/(R·(Cp + C0γ))).
fn circuit_ratio(g: &mut Graph, input: &LawInput<'_>, vap_dot: NodeId) -> f64 {
    let p = input.params;
    let mut scratch = g.clone();
    let dv = scratch.derivative(vap_dot, input.form.input);
    let [theta_s, om_s, v_s] = input.states;
    let n = 64;
    let mut worst = 0.0f64;
    for i in 0..=n {
        let t = p.theta_min + (p.theta_max - p.theta_min) * (i as f64 + 0.5) / (n as f64 + 1.0);
        let mut env = BTreeMap::new();
        env.insert(theta_s, t);
        env.insert(om_s, 0.0);
        env.insert(v_s, p.v_bias);
        env.insert(input.form.input, p.v_bias);
        let d = scratch.eval(dv, &env);
        let r = 1.0 - p.cp * p.r * d;
        if r.is_finite() {
            worst = worst.max(r);
        }
    }
    worst
}

/// α̇2 along the plant with the estimates: the plant's θ̇ and the reference exactly, ω̇ from
/// p̂ (`omdot_hat`), and the estimates' derivatives from their update laws.
fn alpha2_dot(
    g: &mut Graph,
    input: &LawInput<'_>,
    alpha2: NodeId,
    omdot_hat: NodeId,
    syms: &[SymbolId],
    updates: &[NodeId],
) -> NodeId {
    let [theta_s, om_s, vap_s] = input.states;
    let om = g.sym(om_s);
    let mut terms = Vec::new();
    let d_th = g.derivative(alpha2, theta_s);
    terms.push(g.mul(d_th, om));
    let d_om = g.derivative(alpha2, om_s);
    terms.push(g.mul(d_om, omdot_hat));
    if g.depends_on(alpha2, vap_s) {
        let d_v = g.derivative(alpha2, vap_s);
        terms.push(g.mul(d_v, input.form.vap_dot));
    }
    for i in 0..3 {
        let d = g.derivative(alpha2, input.reference[i]);
        let next = g.sym(input.reference[i + 1]);
        terms.push(g.mul(d, next));
    }
    for (&s, &u) in syms.iter().zip(updates) {
        let d = g.derivative(alpha2, s);
        terms.push(g.mul(d, u));
    }
    g.sum(&terms)
}

/// V = k1·BLF1 + k2·a·BLF2 + k3·BLF3 + ½Σ(x_i − x̂_i)²/Γ_i at the nominal parameters (`a0`
/// = J/C0), with the estimates `xs` relative to their scales.
fn lyapunov(
    g: &mut Graph,
    kw: &[NodeId],
    a0: NodeId,
    blf: [NodeId; 3],
    est: &[Estimate],
    xs: &[NodeId],
    gnode: &[NodeId],
) -> NodeId {
    let mut vt = vec![
        g.mul(kw[0], blf[0]),
        g.product(&[kw[1], a0, blf[1]]),
        g.mul(kw[2], blf[2]),
    ];
    for i in 0..6 {
        let x0 = g.constant(est[i].nominal / est[i].scale);
        let e = g.sub(x0, xs[i]);
        let ee = g.powi(e, 2);
        let inv = g.powi(gnode[i], -1);
        let half = g.constant(0.5);
        vt.push(g.product(&[half, inv, ee]));
    }
    g.sum(&vt)
}

/// The six estimates as the law's states, relative to their scales, with their update laws.
fn estimate_states(syms: &[SymbolId], updates: &[NodeId], est: &[Estimate]) -> Vec<LawState> {
    (0..6)
        .map(|i| LawState {
            name: ESTIMATES[i].0.to_string(),
            symbol: syms[i],
            derivative: updates[i],
            initial: est[i].nominal / est[i].scale,
            scale: 1.0,
            unit: "1",
            doc: format!(
                "estimate of {} relative to {:e}, kept in [{:.6}, {:.6}] ± {:.2e}",
                ESTIMATES[i].1,
                est[i].scale,
                est[i].relative()[0],
                est[i].relative()[1],
                est[i].layer
            ),
        })
        .collect()
}

/// The gains' rules and the numbers that went in: the paper's c_i for σ, the adaptation
/// frequencies and the internal gains Γ.
fn report_gains(gains: &mut crate::design::Gains, gam: [f64; 3], gint: [f64; 6]) {
    gains.rules = match gains.source {
        crate::design::GainSource::Given => ["given ([controller] c)"; 3],
        crate::design::GainSource::Synthesised => [
            "the paper's c1 for σ (this law needs only c1 > 0)",
            "the paper's c2 for σ (this law needs only c2 > 0)",
            "the paper's c3 for σ (this law needs only c3 > 0)",
        ],
    };
    gains.inputs.extend([
        ("adaptation ω_k (rad/s)", gam[0]),
        ("adaptation ω_b (rad/s)", gam[1]),
        ("adaptation ω_c (rad/s)", gam[2]),
    ]);
    gains.inputs.extend(GAIN_NAMES.iter().copied().zip(gint));
}

/// The law's named nodes, for its steps in `explain`.
struct Named {
    phi: NodeId,
    z1: NodeId,
    alpha1: NodeId,
    z2: NodeId,
    dalpha1: NodeId,
    alpha2: NodeId,
    z3: NodeId,
    omdot_hat: NodeId,
    dalpha2: NodeId,
    u: NodeId,
    lyapunov: NodeId,
}

/// The law's derivation in named steps, then the update laws.
fn steps(n: &Named, updates: &[NodeId]) -> Vec<LawStep> {
    let mut steps = vec![
        LawStep::formed("Φ", "T_e/C0 = g·v_ap + q", "the torque per unit C0", n.phi),
        LawStep::formed("z1", "θ − y_d", "(11)", n.z1),
        LawStep::formed("α1", "−c1·z1 + ẏ_d", "(11)", n.alpha1),
        LawStep::formed("z2", "ω − α1", "(11)", n.z2),
        LawStep::time_derivative("α̇1", "parameter-free", n.alpha1, n.dalpha1),
        LawStep::formed(
            "α2",
            "(â·(α̇1 − c2·z2) + k̂′θ + b̂′ω − q − (k1/k2)(κ2² − z2²)z1/(κ1² − z1²))/g",
            "step 2, a·ω̇ = −k′θ − b′ω + Φ",
            n.alpha2,
        ),
        LawStep::formed("z3", "v_ap − α2", "step 3", n.z3),
        LawStep::formed("ω̂̇", "p̂_c·Φ − p̂_k·θ − p̂_b·ω", "the estimated ω̇", n.omdot_hat),
        LawStep::formed(
            "α̇2",
            "∂α2/∂θ·ω + ∂α2/∂ω·ω̂̇ + Σ∂α2/∂y_d⁽ⁱ⁾·y_d⁽ⁱ⁺¹⁾ + Σ∂α2/∂x̂_j·x̂̇_j",
            "total derivative with the estimates",
            n.dalpha2,
        ),
        LawStep::formed(
            "u",
            "(α̇2 − c3·z3 − (k2/k3)(κ3² − z3²)·g·z2/(κ2² − z2²) − f3)/g3 − V_B",
            "step 3",
            n.u,
        ),
        LawStep::formed(
            "V",
            "k1·BLF1 + k2·a·BLF2 + k3·BLF3 + ½Σ(x_i − x̂_i)²/Γ_i",
            "adaptive BLF",
            n.lyapunov,
        ),
    ];
    for (i, (name, rule)) in UPDATE_RULES.iter().enumerate() {
        steps.push(LawStep::formed(
            name,
            rule,
            "update law, projected onto [lo − δ, hi + δ]",
            updates[i],
        ));
    }
    steps
}

/// Φ = T_e/C0 split as g(θ)·v_ap + q(θ) with v_ap = V_ap² (`c0`: the C0 node): (Φ, g, q),
/// or the error that the torque is not affine in v_ap.
fn torque_split(
    g: &mut Graph,
    input: &LawInput<'_>,
    c0: NodeId,
) -> Result<(NodeId, NodeId, NodeId), Vec<DesignError>> {
    let [_, om_s, vap_s] = input.states;
    let phi = g.div(input.form.torque, c0);
    let vsym = g.symbol("v_ap");
    let vnode = g.sym(vsym);
    let mut sub_v = BTreeMap::new();
    sub_v.insert(vap_s, g.call(Func::Sqrt, vnode));
    let phi_v = g.substitute(phi, &sub_v);
    let gphi = g.derivative(phi_v, vsym);
    let zero = g.constant(0.0);
    let mut at0 = BTreeMap::new();
    at0.insert(vsym, zero);
    let qphi = g.substitute(phi_v, &at0);
    if g.depends_on(gphi, vsym) || g.depends_on(gphi, om_s) {
        return Err(vec![DesignError::at(
            &input.spec.capacitance.gamma.key,
            "the torque is not affine in v_ap = V_ap²: the adaptive law needs T_e = C0·(g(θ)·V_ap² + q(θ))",
        )]);
    }
    Ok((phi, gphi, qphi))
}

/// The extended-state observer's lumped d would duplicate the law's estimates: refused.
fn refuse_extended_state(spec: &crate::spec::DeviceSpec) -> Result<(), Vec<DesignError>> {
    if spec
        .observer
        .is_some_and(|o| o.kind == crate::spec::ObserverKind::ExtendedState)
    {
        return Err(vec![DesignError::at(
            "observer.kind",
            "the `adaptive_barrier` law estimates the mechanics itself; combine it with \
             `high_gain`, not `extended_state` (whose lumped d would duplicate the estimates)",
        )]);
    }
    Ok(())
}
