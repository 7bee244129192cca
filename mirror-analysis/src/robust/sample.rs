//! One sample: the perturbed run of the nominal controller and its outcome.

use mirror_codegen::{derive, Design, InterpretedDevice};
use mirror_runtime::{simulate_loop, Sample, SimError, StopReason};
use serde_json::{json, Value};

use super::perturb::{perturbed_spec, Factors};
use super::random::noise_seed;
use super::settings::Settings;
use super::wrappers::{NoisyController, SaturatedPlant};
use super::PARAMS;
use crate::paper::{Scenario, ScenarioReference};

/// The outcome of one perturbed run.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleRow {
    /// Sample index, or `None` for the center run (factors = scale, no tolerance) and for a
    /// corner.
    pub index: Option<usize>,
    /// The corner of the box ([`Settings::corner_factors`]), for a corner run.
    pub corner: Option<u32>,
    /// The plant factors on [`PARAMS`].
    pub factors: Factors,
    /// The seed of the measurement-noise stream.
    pub noise_seed: u64,
    /// All constraints held: run completed, |z_i| < κ_i throughout, θ in [θ_min, θ_max].
    pub ok: bool,
    /// The physical constraints held: run completed, θ in [θ_min, θ_max] and |z1| < κ1
    /// (the tracking bound), whatever z2 and z3 did.
    pub tracking_ok: bool,
    /// Stop reason (`completed`, ...), or `design_error` / `precharge_infeasible` /
    /// `invalid_options` when the run could not start.
    pub stop_reason: String,
    /// Why the run could not start, if it did not.
    pub error: Option<String>,
    /// Time reached, in s.
    pub t_final: f64,
    /// max |z_i|/κ_i over the run (NaN when it did not run).
    pub max_z_over_kappa: [f64; 3],
    /// First time a barrier bound was violated, in s.
    pub first_violation_t: Option<f64>,
    /// θ range over the run, in rad.
    pub theta_range: [f64; 2],
    /// max |θ − y_d|, in rad.
    pub max_abs_error: f64,
    /// Mean |θ − y_d| over the final hold of a set-point reference, or |θ − y_d| at the end of
    /// a scan, in rad; `None` when the run ended early.
    pub steady_state_error: Option<f64>,
    /// Per hold of a set-point reference, in time order: the held angle (rad) and the mean
    /// |θ − y_d| over the hold (rad); empty for a scan or a run that ended early.
    pub hold_errors: Vec<[f64; 2]>,
    /// Commanded V_sp = u + V_B range (before any amplifier limit), in V.
    pub vsp_range: [f64; 2],
    /// Whether the commanded V_sp exceeded the amplifier limit.
    pub saturated: bool,
    /// Which constraints broke: any of `z1`, `z2`, `z3`, `theta`, `run`.
    pub violated: Vec<&'static str>,
}

impl SampleRow {
    fn failed(job: Job, factors: Factors, seed: u64, reason: &str, e: String) -> Self {
        SampleRow {
            index: job.index(),
            corner: job.corner(),
            factors,
            noise_seed: seed,
            ok: false,
            tracking_ok: false,
            stop_reason: reason.into(),
            error: Some(e),
            t_final: 0.0,
            max_z_over_kappa: [f64::NAN; 3],
            first_violation_t: None,
            theta_range: [f64::NAN; 2],
            max_abs_error: f64::NAN,
            steady_state_error: None,
            hold_errors: Vec::new(),
            vsp_range: [f64::NAN; 2],
            saturated: false,
            violated: vec!["run"],
        }
    }

    /// The row as JSON (NaN → null); `settings` names the corner.
    pub fn to_json(&self, settings: &Settings) -> Value {
        let factors: serde_json::Map<String, Value> = PARAMS
            .iter()
            .zip(self.factors)
            .map(|(n, f)| (n.to_string(), json!(f)))
            .collect();
        json!({
            "index": self.index,
            "corner": self.corner.map(|m| settings.corner_label(m)),
            "factors": factors,
            "noise_seed": self.noise_seed,
            "ok": self.ok,
            "tracking_ok": self.tracking_ok,
            "stop_reason": self.stop_reason,
            "error": self.error,
            "t_final": self.t_final,
            "max_z_over_kappa": self.max_z_over_kappa.map(num),
            "first_violation_t": self.first_violation_t,
            "theta_range_rad": self.theta_range.map(num),
            "max_abs_error_rad": num(self.max_abs_error),
            "steady_state_error_rad": self.steady_state_error,
            "hold_errors": self.hold_errors.iter().map(|[y, e]| json!({
                "angle_deg": y.to_degrees(),
                "mean_abs_error_rad": e,
            })).collect::<Vec<_>>(),
            "vsp_range_v": self.vsp_range.map(num),
            "saturated": self.saturated,
            "violated": self.violated,
        })
    }
}

pub(super) fn num(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

/// The holds of a set-point reference, in time order: `[t0, t1, angle]` (none for a scan).
pub fn holds(scenario: &Scenario) -> Vec<[f64; 3]> {
    match &scenario.reference {
        ScenarioReference::Setpoint(sp) => sp
            .segments()
            .iter()
            .filter(|s| s.y_start == s.y_end && s.t_end > s.t_start)
            .map(|s| [s.t_start, s.t_end, s.y_end])
            .collect(),
        ScenarioReference::Scan(_) => Vec::new(),
    }
}

/// The window `[t0, t1]` of the final hold of a set-point reference, if it ends with one.
pub fn final_hold(scenario: &Scenario) -> Option<[f64; 2]> {
    match &scenario.reference {
        ScenarioReference::Setpoint(sp) => sp
            .segments()
            .last()
            .filter(|s| s.y_start == s.y_end && s.t_end > s.t_start)
            .map(|s| [s.t_start, s.t_end]),
        ScenarioReference::Scan(_) => None,
    }
}

/// One run of a study.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Job {
    /// A corner of the box, by its mask ([`Settings::corner_factors`]).
    Corner(u32),
    /// A random draw, by its index ([`Settings::sample_factors`]).
    Draw(usize),
    /// The center (factors = scale).
    Center,
}

impl Job {
    /// The draw's index.
    pub fn index(self) -> Option<usize> {
        match self {
            Job::Draw(i) => Some(i),
            _ => None,
        }
    }

    /// The corner's mask.
    pub fn corner(self) -> Option<u32> {
        match self {
            Job::Corner(m) => Some(m),
            _ => None,
        }
    }
}

/// The nominal design and what every worker needs: the controller is built per thread.
pub struct Study<'a> {
    /// The nominal design (its controller is used for every sample).
    pub nominal: &'a Design,
    /// The settings.
    pub settings: &'a Settings,
}

impl Study<'_> {
    /// Derives the plant for `factors` (the nominal design itself when all factors are 1).
    pub fn plant_design(&self, factors: &Factors) -> Result<Option<Design>, String> {
        if factors.iter().all(|f| *f == 1.0) {
            return Ok(None);
        }
        let spec = perturbed_spec(&self.nominal.spec, factors)?;
        derive(&spec).map(Some).map_err(|es| {
            es.iter()
                .map(|e| e.to_string())
                .collect::<Vec<_>>()
                .join("; ")
        })
    }

    /// Runs `job` with the nominal controller `ctrl`.
    pub fn run_sample(&self, ctrl: &InterpretedDevice, job: Job) -> SampleRow {
        let s = self.settings;
        let (factors, nseed) = match job {
            Job::Draw(i) => (s.sample_factors(i as u64), noise_seed(s.seed, i as u64)),
            // Corners draw their noise from streams of their own, past every draw's.
            Job::Corner(m) => (
                s.corner_factors(m),
                noise_seed(s.seed, u64::MAX - 1 - u64::from(m)),
            ),
            Job::Center => (s.scale, noise_seed(s.seed, u64::MAX)),
        };
        let plant_design = match self.plant_design(&factors) {
            Ok(d) => d,
            Err(e) => return SampleRow::failed(job, factors, nseed, "design_error", e),
        };
        let plant_dev;
        let plant: &InterpretedDevice = match &plant_design {
            Some(d) => {
                plant_dev = InterpretedDevice::new(d);
                &plant_dev
            }
            None => ctrl,
        };
        let p = &self.nominal.params;
        let theta_range = [p.theta_min, p.theta_max];
        let opts = s.run_options(theta_range).sim_options(&s.scenario);
        let vmax = s.vmax.unwrap_or(f64::INFINITY);
        let sat = SaturatedPlant::new(plant, vmax);
        let noisy = NoisyController::new(ctrl, s.noise, nseed);
        let hold = final_hold(&s.scenario);
        let windows = holds(&s.scenario);
        let mut per_hold = vec![(0.0, 0u64); windows.len()];
        let (mut sum, mut n, mut last) = (0.0, 0u64, f64::NAN);
        let mut obs = |x: &Sample| {
            let e = (x.theta - x.yd).abs();
            last = e;
            if let Some([t0, _]) = hold {
                if x.t >= t0 - 1e-12 {
                    sum += e;
                    n += 1;
                }
            }
            if let Some(i) = windows
                .iter()
                .position(|w| x.t >= w[0] - 1e-12 && x.t <= w[1] + 1e-12)
            {
                per_hold[i].0 += e;
                per_hold[i].1 += 1;
            }
        };
        let r = match simulate_loop(&sat, &noisy, &s.scenario.reference, &opts, &mut obs) {
            Ok(r) => r,
            Err(e) => {
                let reason = match e {
                    SimError::PrechargeInfeasible { .. } => "precharge_infeasible",
                    SimError::InvalidOptions(_) => "invalid_options",
                };
                return SampleRow::failed(job, factors, nseed, reason, e.to_string());
            }
        };
        let m = &r.metrics;
        let completed = r.stop_reason == StopReason::Completed;
        let theta_ok = m.theta.min >= theta_range[0] && m.theta.max <= theta_range[1];
        let mut violated = Vec::new();
        for (i, name) in ["z1", "z2", "z3"].iter().enumerate() {
            if m.max_z_over_kappa[i] >= 1.0 || m.max_z_over_kappa[i].is_nan() {
                violated.push(*name);
            }
        }
        if !theta_ok || r.stop_reason == StopReason::ThetaOutOfRange {
            violated.push("theta");
        }
        if !completed && r.stop_reason != StopReason::ThetaOutOfRange {
            violated.push("run");
        }
        let ok = completed && !m.barrier_violated && theta_ok;
        let tracking_ok = completed && theta_ok && m.max_z_over_kappa[0] < 1.0;
        let steady = if !completed {
            None
        } else if hold.is_some() && n > 0 {
            Some(sum / n as f64)
        } else {
            last.is_finite().then_some(last)
        };
        let hold_errors = if completed {
            windows
                .iter()
                .zip(&per_hold)
                .filter(|(_, (_, k))| *k > 0)
                .map(|(w, (sum, k))| [w[2], sum / *k as f64])
                .collect()
        } else {
            Vec::new()
        };
        let vb = p.v_bias;
        let vsp_range = [m.u.min + vb, m.u.max + vb];
        // A run that stopped before its first checked time still started somewhere: its θ
        // range and errors include the initial state, never an empty range (±inf, printed
        // as null) or a max |z|/κ of 0.
        let z0: [f64; 3] = std::array::from_fn(|i| (r.z0[i] / r.kappa[i]).abs());
        let max_z_over_kappa: [f64; 3] = std::array::from_fn(|i| m.max_z_over_kappa[i].max(z0[i]));
        let theta_range = [m.theta.min.min(r.x0[0]), m.theta.max.max(r.x0[0])];
        SampleRow {
            index: job.index(),
            corner: job.corner(),
            factors,
            noise_seed: nseed,
            ok,
            tracking_ok,
            stop_reason: r.stop_reason.as_str().into(),
            error: None,
            t_final: r.t_final,
            max_z_over_kappa,
            first_violation_t: m.first_violation_t,
            theta_range,
            max_abs_error: m.max_abs_error,
            steady_state_error: steady,
            hold_errors,
            saturated: vsp_range[0] < -vmax || vsp_range[1] > vmax,
            vsp_range,
            violated,
        }
    }
}
