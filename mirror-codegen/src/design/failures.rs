//! The failures of a design, as errors at the spec keys a user must change: the value
//! errors first and alone, else the effect-found unit slips, then the design checks and gain
//! conditions in file order.

use super::{Design, DesignError, GainSource};

impl Design {
    /// The failed design checks and gain conditions, as messages (empty when all pass).
    pub fn failures(&self) -> Vec<String> {
        self.failure_errors()
            .into_iter()
            .map(|e| e.message)
            .collect()
    }

    /// The failed design checks and gain conditions, each naming the spec key it concerns
    /// and where that key is written. When a value is implausible on its own
    /// ([`Design::value_errors`]), only those are returned, in file order: every other
    /// failure follows from them and would name the wrong key. Otherwise the unit slips
    /// found through their effect ([`Design::plausibility_errors`]) come first, since they
    /// explain the rest, and the rest follow in file order (unlocated ones last).
    pub fn failure_errors(&self) -> Vec<DesignError> {
        let by_position =
            |v: &mut Vec<DesignError>| v.sort_by_key(|e| e.location.unwrap_or((usize::MAX, 0)));
        let mut v = self.value_errors();
        if !v.is_empty() {
            by_position(&mut v);
            return v;
        }
        let mut v = self.plausibility_errors();
        by_position(&mut v);
        let mut rest = self.check_errors();
        by_position(&mut rest);
        v.extend(rest);
        v
    }

    /// The failures of the design checks and gain conditions proper.
    fn check_errors(&self) -> Vec<DesignError> {
        let mut v = Vec::new();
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
