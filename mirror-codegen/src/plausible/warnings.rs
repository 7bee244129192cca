//! Warnings: what a design that works should still tell its designer (names the
//! expressions never use, a sample rate too slow for the law, keys the law in use does not
//! read, the physics past the critical bias or the touch angle).

use mirror_symbolic::Evaluator;

use super::{reachable, MAX_RATE_TIMES_PERIOD};
use crate::design::{Design, DesignError};

impl Design {
    /// Warnings (the design still works): geometry parameters and helpers that neither γ nor
    /// C0 uses, at the key that defines them, and a declared sample rate too slow for the law
    /// or its observer.
    pub fn warnings(&self) -> Vec<DesignError> {
        let spec = &self.spec;
        let mut roots = vec![spec.capacitance.gamma.text.as_str()];
        if let crate::spec::C0Spec::Expr(src) = &spec.capacitance.c0 {
            roots.push(src.text.as_str());
        }
        let used = reachable(spec, &roots);
        let mut v = Vec::new();
        for p in &spec.geometry {
            if !used.contains(p.name.as_str()) {
                v.push(DesignError {
                    key: format!("geometry.{}", p.name),
                    message: format!(
                        "geometry parameter `{}` is not used by γ, C0 or any helper they use",
                        p.name
                    ),
                    location: Some((p.loc.line, p.loc.column)),
                });
            }
        }
        if let Some(rate) = spec.controller.sample_rate_hz {
            let t = 1.0 / rate;
            let mut fast = vec![("the law's fastest rate", self.gains.loop_rate)];
            if let Some((_, wo)) = self.observer {
                fast.push(("the observer's ω_o", wo));
            }
            for (what, r) in fast {
                if r * t > MAX_RATE_TIMES_PERIOD {
                    v.push(DesignError {
                        key: "controller.sample_rate_hz".into(),
                        message: format!(
                            "{what} r = {r:.3e} 1/s is fast for sampling at {rate} Hz: r·T = {:.2} > \
                             {MAX_RATE_TIMES_PERIOD} (the sampled law holds u and steps its state by \
                             one RK4 step of T = {t:.3e} s); sample at ≥ {:.3e} Hz or lower the rate",
                            r * t,
                            r / MAX_RATE_TIMES_PERIOD
                        ),
                        location: spec
                            .location("controller.sample_rate_hz")
                            .map(|l| (l.line, l.column)),
                    });
                }
            }
        }
        v.extend(self.unread_key_warnings());
        v.extend(self.physics_warnings());
        v.extend(self.physics_group_warnings());
        for h in &spec.helpers {
            if !used.contains(h.name.as_str()) {
                v.push(DesignError {
                    key: h.value.key.clone(),
                    message: format!(
                        "helper `{}` is not used by γ, C0 or another used helper",
                        h.name
                    ),
                    location: Some((h.loc.line, h.loc.column)),
                });
            }
        }
        v
    }

    /// Warnings about the device's physics that a designer should know but that the laws
    /// handle: a bias past the critical bias (the flat position open-loop unstable, held by
    /// the loop alone) and a tracking bound κ1 that reaches past the touch angle.
    fn physics_warnings(&self) -> Vec<DesignError> {
        let p = &self.params;
        let mut v = Vec::new();
        let at = |key: &str| self.spec.location(key).map(|l| (l.line, l.column));
        // At rest with V_ap = V_B both electrodes pull alike; the net torque's slope at
        // θ = 0 is C0·V_B²·γ″(0), so the spring's k_eff = k − C0·V_B²·γ″(0).
        let g2 = Evaluator::new(&self.family).eval_vec(&[0.0])[2];
        if p.bias_electrode && g2 > 0.0 && g2.is_finite() {
            let critical = (p.k / (p.c0 * g2)).sqrt();
            if p.v_bias > critical {
                let key = self.spec.bias_key();
                v.push(DesignError {
                    key: key.clone(),
                    message: format!(
                        "V_B = {} V is past the critical bias {critical:.4e} V (k_eff = k − \
                         C0·V_B²·γ″(0) = {:.3e} N·m/rad < 0): the flat position is open-loop \
                         unstable and held by the loop alone",
                        p.v_bias,
                        p.k - p.c0 * p.v_bias * p.v_bias * g2
                    ),
                    location: at(&key),
                });
            }
        }
        if let Some(t) = self.checks.touch_angle {
            if p.theta_max + p.kappa[0] >= t {
                v.push(DesignError {
                    key: "controller.kappa".into(),
                    message: format!(
                        "θ_max + κ1 = {:.6e} rad reaches the touch angle {t:.6e} rad: the \
                         tracking bound |θ − y_d| < κ1 allows θ to reach the electrode at a \
                         reference near θ_max; a κ1 below {:.3e} rad keeps it clear",
                        p.theta_max + p.kappa[0],
                        t - p.theta_max
                    ),
                    location: at("controller.kappa"),
                });
            }
        }
        v
    }

    /// Warnings for keys the spec gives that this design's law does not read: another law's
    /// `[controller]` keys (naming the laws that read them) and an `[uncertainty]` table
    /// that only the adaptive law reads. `kappa` and `k` are required of every spec, so
    /// they are never reported.
    fn unread_key_warnings(&self) -> Vec<DesignError> {
        let spec = &self.spec;
        let laws = crate::law::laws();
        let this = laws.iter().find(|l| l.name() == spec.controller.law);
        let reads = |l: &dyn crate::law::ControlLaw, key: &str| l.keys().contains(&key);
        let mut v = Vec::new();
        let mut seen = std::collections::BTreeSet::new();
        for l in &laws {
            for &key in l.keys() {
                if matches!(key, "kappa" | "k") || this.is_some_and(|t| reads(t.as_ref(), key)) {
                    continue;
                }
                let path = format!("controller.{key}");
                let Some(loc) = spec.locations.get(&path) else {
                    continue;
                };
                if !seen.insert(key) {
                    continue;
                }
                let readers: Vec<String> = laws
                    .iter()
                    .filter(|o| reads(o.as_ref(), key))
                    .map(|o| format!("`{}`", o.name()))
                    .collect();
                v.push(DesignError {
                    key: path.clone(),
                    message: format!(
                        "`{path}` is read only by the {} law{}; the law in use, `{}`, ignores it",
                        readers.join(" and "),
                        if readers.len() > 1 { "s" } else { "" },
                        spec.controller.law
                    ),
                    location: Some((loc.line, loc.column)),
                });
            }
        }
        if spec.uncertainty.given && spec.controller.law != "adaptive_barrier" {
            let loc = spec
                .locations
                .iter()
                .find(|(k, _)| k.starts_with("uncertainty."))
                .map(|(_, l)| (l.line, l.column));
            v.push(DesignError {
                key: "uncertainty".into(),
                message: format!(
                    "[uncertainty] is read only by the `adaptive_barrier` law (its projection's \
                     box); the law in use, `{}`, ignores it, and `robust` and `tune` take their \
                     box from --k-tol, --c0-tol and the other --*-tol flags",
                    spec.controller.law
                ),
                location: loc,
            });
        }
        v.sort_by_key(|e| e.location);
        v
    }
}

impl DesignError {
    /// `path:line:col: warning: message (key `k`)`.
    pub fn render_warning(&self, path: &str) -> String {
        self.render_as(path, "warning")
    }
}
