//! One candidate at one sample rate: its design, verified by the Monte Carlo of
//! [`crate::robust`], and how candidates rank.

use std::cmp::Ordering;

use serde_json::{json, Value};

use super::space::{Feedback, Knobs};
use crate::robust::Report;

/// A candidate design: the law's knobs, its gains and the output feedback.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// The law and its knobs.
    pub knobs: Knobs,
    /// Full state or an observer.
    pub feedback: Feedback,
    /// The law's gains as the design reports them (c1, c2, c3, or k0, k1, k2).
    pub gains: [f64; 3],
    /// The law's fastest rate, 1/s.
    pub loop_rate: f64,
    /// The observer's bandwidth, Hz (ω_o = 2π·bandwidth_hz), with an observer.
    pub observer_bandwidth_hz: Option<f64>,
}

impl Candidate {
    /// The fastest rate of the controller: the law's, or the observer's ω_o, 1/s.
    pub fn fastest_rate(&self) -> f64 {
        let wo = self
            .observer_bandwidth_hz
            .map_or(0.0, |b| std::f64::consts::TAU * b);
        self.loop_rate.max(wo)
    }

    /// The law and its output feedback, e.g. `flatness_feedback + extended_state`.
    pub fn group(&self) -> String {
        format!("{} + {}", self.knobs.law(), self.feedback.kind_name())
    }

    /// The candidate in words.
    pub fn describe(&self) -> String {
        let obs = match (self.feedback, self.observer_bandwidth_hz) {
            (Feedback::Observer { kind, multiple }, Some(bw)) => {
                format!(
                    ", {} observer {bw:.4e} Hz ({multiple}× the law)",
                    kind.as_str()
                )
            }
            _ => ", full state".into(),
        };
        format!(
            "{}: {}, gains [{:.3e}, {:.3e}, {:.3e}]{obs}",
            self.knobs.law(),
            self.knobs.describe(),
            self.gains[0],
            self.gains[1],
            self.gains[2]
        )
    }

    /// The candidate as JSON.
    pub fn to_json(&self) -> Value {
        let knobs = match &self.knobs {
            Knobs::Barrier { kappa23, sigma } => json!({
                "kappa2": kappa23[0], "kappa3": kappa23[1], "sigma": sigma,
            }),
            Knobs::Flatness { bandwidth_hz } => json!({ "bandwidth_hz": bandwidth_hz }),
        };
        let (observer, multiple) = match self.feedback {
            Feedback::FullState => (Value::Null, Value::Null),
            Feedback::Observer { kind, multiple } => (json!(kind.as_str()), json!(multiple)),
        };
        json!({
            "law": self.knobs.law(),
            "knobs": knobs,
            "gains": self.gains,
            "loop_rate_per_s": self.loop_rate,
            "observer": observer,
            "observer_multiple": multiple,
            "observer_bandwidth_hz": self.observer_bandwidth_hz,
            "fastest_rate_per_s": self.fastest_rate(),
        })
    }
}

/// What the Monte Carlo measured for one candidate at one rate.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// The sample rate, Hz.
    pub rate_hz: f64,
    /// The candidate.
    pub candidate: Candidate,
    /// Samples run (1 when the screening sample already failed to track).
    pub samples: usize,
    /// Whether only the screening sample ran.
    pub screened_out: bool,
    /// Fraction of samples that kept every constraint.
    pub fraction_ok: f64,
    /// Fraction of samples that tracked (completed, θ in range, |z1| < κ1).
    pub fraction_tracking_ok: f64,
    /// Worst max |z_i|/κ_i over the samples (NaN where no sample ran).
    pub worst_max_z_over_kappa: [f64; 3],
    /// Worst max |θ − y_d| over the samples, rad.
    pub worst_max_abs_error: f64,
    /// Worst steady-state error over the completed samples, rad.
    pub worst_steady_state_error: Option<f64>,
    /// Largest |u| = |V_sp − V_B| commanded in any sample, V.
    pub peak_u: f64,
    /// How many samples broke each constraint, most frequent first.
    pub violations: Vec<(&'static str, usize)>,
    /// Whether it meets the requirement (tracking fraction and |z1|/κ1 bound).
    pub meets: bool,
}

impl Evaluation {
    /// The measurement of `candidate` at `rate_hz` from a robust report; `v_bias` turns V_sp
    /// into u.
    pub fn from_report(
        rate_hz: f64,
        candidate: Candidate,
        report: &Report,
        v_bias: f64,
        requirement: &Requirement,
        screened_out: bool,
    ) -> Self {
        let worst = report.worst_max_z_over_kappa();
        let worst_abs = finite_max(report.all().map(|r| r.max_abs_error));
        let peak_u = finite_max(
            report
                .all()
                .flat_map(|r| r.vsp_range)
                .map(|v| (v - v_bias).abs()),
        );
        let mut violations: Vec<(&'static str, usize)> = report.violations().into_iter().collect();
        violations.sort_by_key(|v| std::cmp::Reverse(v.1));
        let tracking = report.fraction_tracking_ok();
        let meets = !screened_out
            && tracking >= requirement.tracking
            && worst[0] <= requirement.max_z1_over_kappa1;
        Evaluation {
            rate_hz,
            candidate,
            samples: report.judged(),
            screened_out,
            fraction_ok: report.fraction_ok(),
            fraction_tracking_ok: tracking,
            worst_max_z_over_kappa: worst,
            worst_max_abs_error: worst_abs,
            worst_steady_state_error: report.worst_steady_state_error(),
            peak_u,
            violations,
            meets,
        }
    }

    /// Why it does not meet `requirement`, in words (`None` when it does).
    pub fn shortfall(&self, requirement: &Requirement) -> Option<String> {
        if self.meets {
            return None;
        }
        let broke: Vec<String> = self
            .violations
            .iter()
            .filter(|(k, _)| !matches!(*k, "z2" | "z3"))
            .map(|(k, n)| format!("{k} in {n}"))
            .collect();
        if self.fraction_tracking_ok < requirement.tracking {
            let what = if self.screened_out {
                "the screening sample did not track"
            } else {
                "tracking ok"
            };
            Some(format!(
                "{what} {:.3} < {} ({})",
                self.fraction_tracking_ok,
                requirement.tracking,
                if broke.is_empty() {
                    "no constraint named".into()
                } else {
                    format!("broken: {}", broke.join(", "))
                }
            ))
        } else {
            Some(format!(
                "worst |z1|/κ1 = {:.3} > {}",
                self.worst_max_z_over_kappa[0], requirement.max_z1_over_kappa1
            ))
        }
    }

    /// The ranking: meets the requirement, then tracking fraction, fraction ok, worst
    /// |z1|/κ1 and peak u (better first).
    pub fn rank(&self, other: &Self) -> Ordering {
        let desc = |a: f64, b: f64| b.partial_cmp(&a).unwrap_or(Ordering::Equal);
        let asc = |a: f64, b: f64| {
            // NaN (nothing measured) ranks last.
            match (a.is_nan(), b.is_nan()) {
                (true, false) => Ordering::Greater,
                (false, true) => Ordering::Less,
                _ => a.partial_cmp(&b).unwrap_or(Ordering::Equal),
            }
        };
        other
            .meets
            .cmp(&self.meets)
            .then(desc(self.fraction_tracking_ok, other.fraction_tracking_ok))
            .then(desc(self.fraction_ok, other.fraction_ok))
            .then(asc(
                self.worst_max_z_over_kappa[0],
                other.worst_max_z_over_kappa[0],
            ))
            .then(asc(self.peak_u, other.peak_u))
    }

    /// The evaluation as JSON (NaN → null).
    pub fn to_json(&self) -> Value {
        let num = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
        json!({
            "sample_rate_hz": self.rate_hz,
            "candidate": self.candidate.to_json(),
            "samples": self.samples,
            "screened_out": self.screened_out,
            "fraction_ok": self.fraction_ok,
            "fraction_tracking_ok": self.fraction_tracking_ok,
            "worst_max_z_over_kappa": self.worst_max_z_over_kappa.map(num),
            "worst_max_abs_error_rad": num(self.worst_max_abs_error),
            "worst_steady_state_error_rad": self.worst_steady_state_error,
            "peak_u_v": num(self.peak_u),
            "violations": self.violations.iter().map(|(k, n)| json!({"constraint": k, "samples": n})).collect::<Vec<_>>(),
            "meets_requirement": self.meets,
        })
    }
}

/// The largest finite value (NaN when there is none).
fn finite_max(values: impl Iterator<Item = f64>) -> f64 {
    values
        .filter(|v| v.is_finite())
        .fold(f64::NAN, |a, v| if a.is_nan() || v > a { v } else { a })
}

/// What a design must achieve at a rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Requirement {
    /// The smallest fraction of samples that track (0 to 1).
    pub tracking: f64,
    /// The largest worst max |z1|/κ1 allowed.
    pub max_z1_over_kappa1: f64,
}

impl Default for Requirement {
    /// Every sample tracks, with |z1|/κ1 ≤ 0.5.
    fn default() -> Self {
        Requirement {
            tracking: 1.0,
            max_z1_over_kappa1: 0.5,
        }
    }
}
