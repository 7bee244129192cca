//! The rows and the summary of a study, as JSON and as text.

use std::collections::BTreeMap;

use serde_json::{json, Value};

use super::sample::{num, SampleRow};
use super::settings::Settings;
use super::PARAMS;

/// The rows and the summary of a study.
#[derive(Clone, Debug)]
pub struct Report {
    /// The settings that produced it.
    pub settings: Settings,
    /// The center run (factors = scale, no tolerance, same noise and limits).
    pub center: SampleRow,
    /// One row per corner of the box, in mask order (empty without tolerances).
    pub corners: Vec<SampleRow>,
    /// One row per random draw, in index order.
    pub rows: Vec<SampleRow>,
}

impl Report {
    /// Every judged run: the corners, then the draws.
    pub fn all(&self) -> impl Iterator<Item = &SampleRow> {
        self.corners.iter().chain(&self.rows)
    }

    /// How many runs are judged: corners and draws.
    pub fn judged(&self) -> usize {
        self.corners.len() + self.rows.len()
    }

    /// The worst corner: the one that broke a constraint, else the one with the largest
    /// max |z_i|/κ_i.
    pub fn worst_corner(&self) -> Option<&SampleRow> {
        let score = |r: &SampleRow| {
            let z = r.max_z_over_kappa.iter().copied().fold(0.0, f64::max);
            (u8::from(!r.ok), if z.is_nan() { f64::INFINITY } else { z })
        };
        self.corners.iter().max_by(|a, b| {
            let (sa, sb) = (score(a), score(b));
            sa.0.cmp(&sb.0).then(sa.1.total_cmp(&sb.1))
        })
    }

    /// Runs (corners and draws) that kept every constraint.
    pub fn ok_count(&self) -> usize {
        self.all().filter(|r| r.ok).count()
    }

    /// Fraction of runs (corners and draws) that kept every constraint.
    pub fn fraction_ok(&self) -> f64 {
        self.ok_count() as f64 / self.judged().max(1) as f64
    }

    /// Fraction of runs (corners and draws) that kept the physical constraints (see
    /// [`SampleRow::tracking_ok`]).
    pub fn fraction_tracking_ok(&self) -> f64 {
        self.all().filter(|r| r.tracking_ok).count() as f64 / self.judged().max(1) as f64
    }

    /// Per-error worst max |z_i|/κ_i over the samples that ran (NaN when none did).
    pub fn worst_max_z_over_kappa(&self) -> [f64; 3] {
        let mut w = [f64::NAN; 3];
        for r in self.all() {
            for (wi, v) in w.iter_mut().zip(r.max_z_over_kappa) {
                if v.is_finite() && (wi.is_nan() || v > *wi) {
                    *wi = v;
                }
            }
        }
        w
    }

    /// Worst steady-state error over the samples that completed, in rad.
    pub fn worst_steady_state_error(&self) -> Option<f64> {
        self.all()
            .filter_map(|r| r.steady_state_error)
            .fold(None, |a: Option<f64>, v| Some(a.map_or(v, |a| a.max(v))))
    }

    /// The worst mean |θ − y_d| of each held angle over the runs that completed, by angle
    /// in the order the reference first holds it: `[angle, worst]` in rad. A reference that
    /// returns to an angle pools its holds there.
    pub fn worst_hold_errors(&self) -> Vec<[f64; 2]> {
        let mut out: Vec<[f64; 2]> = Vec::new();
        for r in self.all() {
            for &[y, e] in &r.hold_errors {
                match out.iter_mut().find(|w| w[0] == y) {
                    Some(w) => w[1] = w[1].max(e),
                    None => out.push([y, e]),
                }
            }
        }
        out
    }

    /// Count of each stop reason.
    pub fn stop_reasons(&self) -> BTreeMap<String, usize> {
        let mut m = BTreeMap::new();
        for r in self.all() {
            *m.entry(r.stop_reason.clone()).or_insert(0) += 1;
        }
        m
    }

    /// How many samples broke each constraint (`z1`, `z2`, `z3`, `theta`, `run`).
    pub fn violations(&self) -> BTreeMap<&'static str, usize> {
        let mut m = BTreeMap::new();
        for r in self.all() {
            for v in &r.violated {
                *m.entry(*v).or_insert(0) += 1;
            }
        }
        m
    }

    /// Samples whose commanded V_sp exceeded the amplifier limit.
    pub fn saturated_count(&self) -> usize {
        self.all().filter(|r| r.saturated).count()
    }

    /// The summary (and rows) as JSON.
    pub fn to_json(&self) -> Value {
        let st = &self.settings;
        json!({
            "samples": self.rows.len(),
            "corners": self.corners.len(),
            "corners_ok": self.corners.iter().filter(|r| r.ok).count(),
            "worst_corner": self.worst_corner().map(|r| r.to_json(st)),
            "ok": self.ok_count(),
            "fraction_ok": self.fraction_ok(),
            "fraction_tracking_ok": self.fraction_tracking_ok(),
            "worst_max_z_over_kappa": self.worst_max_z_over_kappa().map(num),
            "worst_steady_state_error_rad": self.worst_steady_state_error(),
            "worst_hold_errors": self.worst_hold_errors().iter().map(|[y, e]| json!({
                "angle_deg": y.to_degrees(),
                "worst_mean_abs_error_rad": e,
            })).collect::<Vec<_>>(),
            "stop_reasons": self.stop_reasons(),
            "violations": self.violations(),
            "saturated_samples": self.saturated_count(),
            "settings": self.settings.to_json(),
            "center": self.center.to_json(st),
            "corner_rows": self.corners.iter().map(|r| r.to_json(st)).collect::<Vec<_>>(),
            "rows": self.rows.iter().map(|r| r.to_json(st)).collect::<Vec<_>>(),
        })
    }

    /// The per-run rows as CSV, corners first (header line first; the center run is not
    /// included). `index` is the draw's index, `corner` the corner's label.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("index,corner,");
        for p in PARAMS {
            s.push_str(&format!("f_{p},"));
        }
        s.push_str(
            "noise_seed,ok,tracking_ok,stop_reason,t_final_s,z1_over_kappa1,z2_over_kappa2,\
             z3_over_kappa3,first_violation_t_s,theta_min_rad,theta_max_rad,max_abs_error_rad,\
             steady_state_error_rad,vsp_min_v,vsp_max_v,saturated,violated\n",
        );
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:e}"));
        for r in self.all() {
            s.push_str(&format!(
                "{},{},",
                r.index.map_or(String::new(), |i| i.to_string()),
                r.corner.map_or(String::new(), |m| self
                    .settings
                    .corner_label(m)
                    .replace(", ", " "))
            ));
            for f in r.factors {
                s.push_str(&format!("{f:.17e},"));
            }
            s.push_str(&format!(
                "{},{},{},{},{:e},{:e},{:e},{:e},{},{:e},{:e},{:e},{},{:e},{:e},{},{}\n",
                r.noise_seed,
                r.ok,
                r.tracking_ok,
                r.stop_reason,
                r.t_final,
                r.max_z_over_kappa[0],
                r.max_z_over_kappa[1],
                r.max_z_over_kappa[2],
                opt(r.first_violation_t),
                r.theta_range[0],
                r.theta_range[1],
                r.max_abs_error,
                opt(r.steady_state_error),
                r.vsp_range[0],
                r.vsp_range[1],
                r.saturated,
                r.violated.join(" ")
            ));
        }
        s
    }
}
