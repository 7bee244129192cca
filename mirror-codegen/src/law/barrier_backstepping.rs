//! The paper's law (section 3): backstepping with barrier Lyapunov functions.
//!
//! z1 = θ − y_d, α1 = −c1 z1 + ẏ_d (11); z2 = ω − α1; α2 is the v_ap that makes
//! ω̇ = −c2 z2 + α̇1, i.e. α2 = (−c2 z2 + α̇1 − f2)/g2 (15, paper-corrections §6);
//! z3 = v_ap − α2; u is the drive that makes v̇_ap = α̇2 − c3 z3, i.e.
//! V_sp = (α̇2 − c3 z3 − f3)/g3 and u = V_sp − V_B (21). α̇1 and α̇2 are total time
//! derivatives along the plant and the reference (§7). The barrier bounds κ_i and weights
//! k_i enter only through the gain conditions (18), (19), (25), (26) (§8), and the
//! Lyapunov function (20) is monitored.

use mirror_symbolic::{Func, Graph, NodeId};

use super::{total_dt, ControlLaw, LawDesign, LawInput, LawStep};
use crate::design::{Condition, Conditions, DesignError, GainSource, Gains, CONTROLLER_OUTPUTS};
use crate::spec::DeviceSpec;

/// Backstepping with barrier Lyapunov functions, the paper's law and the default.
pub struct BarrierBackstepping;

impl ControlLaw for BarrierBackstepping {
    fn name(&self) -> &'static str {
        "barrier_backstepping"
    }

    fn summary(&self) -> &'static str {
        "backstepping with barrier Lyapunov functions (the paper's law, section 3): |z_i| < κ_i \
         guaranteed from a start inside the barriers"
    }

    fn keys(&self) -> &'static [&'static str] {
        &["kappa", "k", "sigma", "c"]
    }

    fn barrier_domain(&self) -> bool {
        true
    }

    fn controller_doc(&self) -> &'static str {
        "Backstepping–barrier controller: [u (21), z1 = θ − y_d, z2 = ω − α1 (11), z3 = V_ap² − α2 (15), α2] from the state and y_d…y_d‴; α̇1, α̇2 are total time derivatives along (8) (paper-corrections §5–7)."
    }

    fn lyapunov_doc(&self) -> &'static str {
        "Barrier Lyapunov function V of (20), for monitoring (infinite or NaN outside the domain (27))."
    }

    fn gains_doc(&self) -> &'static str {
        "Gains [c1, c2, c3] of (11), (15), (21), in 1/s, checked against (18), (19), (25), (26)."
    }

    fn derive(&self, g: &mut Graph, input: &LawInput<'_>) -> Result<LawDesign, Vec<DesignError>> {
        let form = input.form;
        let p = input.params;
        let q = input.quantities;
        let (gains, conditions) = gains_and_conditions(input.spec, p, form.g2_abs_max);
        let [c1, c2, c3] = gains.c;
        let [th, om, v2] = form.x;
        let y: Vec<NodeId> = input.reference.iter().map(|&s| g.sym(s)).collect();
        // −c·e, with the gain c entered as a value or a symbol.
        let feedback = |g: &mut Graph, name: &str, c: f64, e: NodeId| {
            let cn = q.node(g, name, c);
            let nc = g.neg(cn);
            g.mul(nc, e)
        };
        let z1 = g.sub(th, y[0]);
        let c1z1 = feedback(g, "c1", c1, z1);
        let alpha1 = g.add(c1z1, y[1]); // (11)
        let z2 = g.sub(om, alpha1);
        let dalpha1 = total_dt(g, input, alpha1);
        // α2: the v_ap that makes ω̇ = −c2 z2 + α̇1 (paper-corrections §6).
        let c2z2 = feedback(g, "c2", c2, z2);
        let target2 = g.add(c2z2, dalpha1);
        let diff2 = g.sub(target2, form.f[1]);
        let alpha2 = g.div(diff2, form.g[1]);
        let z3 = g.sub(v2, alpha2);
        let dalpha2 = total_dt(g, input, alpha2); // §7: symbolic, not (22)
                                                  // u: the V_sp that makes v̇_ap = α̇2 − c3 z3; u = V_sp − V_B.
        let (f3, g3) = form.drive_step(g);
        let c3z3 = feedback(g, "c3", c3, z3);
        let target3 = g.add(dalpha2, c3z3);
        let diff3 = g.sub(target3, f3);
        let vsp_star = g.div(diff3, g3);
        let vb = q.node(g, "V_B", p.v_bias);
        let u = g.sub(vsp_star, vb);
        // (20): V = Σ (k_i/2) ln(κ_i²/(κ_i² − z_i²)), for monitoring.
        let mut lyap_terms = Vec::new();
        for (i, z) in [z1, z2, z3].into_iter().enumerate() {
            let ka = q.node(g, &format!("κ{}", i + 1), p.kappa[i]);
            let kk2 = g.powi(ka, 2);
            let zz = g.powi(z, 2);
            let den = g.sub(kk2, zz);
            let ratio = g.div(kk2, den);
            let l = g.call(Func::Ln, ratio);
            let half = g.constant(0.5);
            let ki = q.node(g, &format!("k{}", i + 1), p.kk[i]);
            lyap_terms.push(g.product(&[half, ki, l]));
        }
        let lyapunov = g.sum(&lyap_terms);
        let outputs = CONTROLLER_OUTPUTS
            .iter()
            .map(|s| s.to_string())
            .zip([u, z1, z2, z3, alpha2])
            .collect();
        let steps = vec![
            LawStep::formed("z1", "θ − y_d", "(11)", z1),
            LawStep::formed("α1", "−c1·z1 + ẏ_d", "(11)", alpha1),
            LawStep::formed("z2", "ω − α1", "(11)", z2),
            LawStep::time_derivative("α̇1", "paper-corrections §7", alpha1, dalpha1),
            LawStep::formed(
                "α2",
                "(−c2·z2 + α̇1 − f2)/g2",
                "(15), paper-corrections §6",
                alpha2,
            ),
            LawStep::formed("z3", "v_ap − α2", "(15)", z3),
            LawStep::time_derivative("α̇2", "paper-corrections §7, not (22)", alpha2, dalpha2),
            LawStep::formed("u", "(α̇2 − c3·z3 − f3)/g3 − V_B", "(21)", u),
            LawStep::formed("V", "Σ_i (k_i/2)·ln(κ_i²/(κ_i² − z_i²))", "(20)", lyapunov),
        ];
        Ok(LawDesign {
            outputs,
            lyapunov,
            gains,
            conditions,
            steps,
            states: Vec::new(),
        })
    }
}

/// The smallest gains for the σ's (or the given ones), and the four conditions. (26) takes
/// the cross term of the ω and v_ap steps from the symbolic g2 = ∂ω̇/∂v_ap (C0γ′/(2J) for the
/// two-electrode drive): c3 ≥ ½·max|g2|·k2κ3²/(k3κ2²(1 − σ2²)).
pub(super) fn gains_and_conditions(
    spec: &DeviceSpec,
    p: &crate::design::Params,
    g2_abs_max: f64,
) -> (Gains, Conditions) {
    let [k1, k2, k3] = p.kk;
    let [ka1, ka2, ka3] = p.kappa;
    let sigma = spec.controller.sigma.unwrap_or([f64::NAN, f64::NAN]);
    let [s1, s2] = sigma;
    let b18 = |s1: f64| ka2 * ka2 / (ka1 * ka1 * s1 * s1) + 0.5;
    let b19 = |s1: f64| k1 * ka2 * ka2 / (k2 * ka1 * ka1 * (1.0 - s1 * s1));
    let b25 = |s2: f64| ka3 * ka3 / (ka2 * ka2 * s2 * s2) + 0.5;
    let b26 = |s2: f64| 0.5 * g2_abs_max * k2 * ka3 * ka3 / (k3 * ka2 * ka2 * (1.0 - s2 * s2));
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
    let cond = |label, gain, rule, value: f64, bound: f64, inputs| Condition {
        label,
        gain,
        rule,
        value,
        bound,
        holds: value >= bound * (1.0 - 1e-12),
        inputs,
    };
    let conditions = Conditions(vec![
        cond(
            "(18)",
            "c1",
            "c1 ≥ κ2²/(κ1²σ1²) + 1/2",
            c[0],
            b18(s1),
            vec![("κ1", ka1), ("κ2", ka2), ("σ1", s1)],
        ),
        cond(
            "(19)",
            "c2",
            "c2 ≥ k1κ2²/(k2κ1²(1 − σ1²))",
            c[1],
            b19(s1),
            vec![("k1", k1), ("k2", k2), ("κ1", ka1), ("κ2", ka2), ("σ1", s1)],
        ),
        cond(
            "(25)",
            "c2",
            "c2 ≥ κ3²/(κ2²σ2²) + 1/2",
            c[1],
            b25(s2),
            vec![("κ2", ka2), ("κ3", ka3), ("σ2", s2)],
        ),
        cond(
            "(26)",
            "c3",
            "c3 ≥ ½·max|g2|·k2κ3²/(k3κ2²(1 − σ2²)), g2 = ∂ω̇/∂v_ap",
            c[2],
            b26(s2),
            vec![
                ("max|g2|", g2_abs_max),
                ("k2", k2),
                ("k3", k3),
                ("κ2", ka2),
                ("κ3", ka3),
                ("σ2", s2),
            ],
        ),
    ]);
    (
        Gains {
            c,
            labels: ["c1 (1/s)", "c2 (1/s)", "c3 (1/s)"],
            sigma: [s1, s2],
            source,
            loop_rate: c.iter().copied().fold(0.0, f64::max),
            rules: match source {
                GainSource::Given => ["given ([controller] c)"; 3],
                GainSource::Synthesised => [
                    "the smallest c1 satisfying (18)",
                    "the smallest c2 satisfying (19) and (25)",
                    "the smallest c3 satisfying (26)",
                ],
            },
            inputs: Vec::new(),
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
