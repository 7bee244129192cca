//! What a robustness study runs: tolerances, scales, noise, sampling, limits, seed.

use mirror_runtime::Integrator;
use serde_json::{json, Value};

use super::perturb::Factors;
use super::random::{stream_seed, Rng, STREAM_PARAMS};
use super::{DEFAULT_NOISE_RATE_HZ, NPARAMS, PARAMS};
use crate::paper::{RunOptions, Scenario};

/// What a robustness study runs.
#[derive(Clone, Debug)]
pub struct Settings {
    /// The reference and its duration.
    pub scenario: Scenario,
    /// Number of Monte Carlo samples (≥ 1).
    pub samples: usize,
    /// Run seed.
    pub seed: u64,
    /// Relative tolerances on [`PARAMS`], each in [0, 1): factor = scale·(1 + tol·U(−1, 1)).
    pub tol: [f64; NPARAMS],
    /// Fixed factors on [`PARAMS`] (the center of the draws), each > 0.
    pub scale: [f64; NPARAMS],
    /// Measurement noise σ's: θ (rad), ω (rad/s), V_ap (V).
    pub noise: [f64; 3],
    /// Sampled-data control at this rate (Hz); `None` is continuous control, unless noise is on
    /// (then [`DEFAULT_NOISE_RATE_HZ`]).
    pub sample_rate_hz: Option<f64>,
    /// Whether `sample_rate_hz` came from the spec's `[controller] sample_rate_hz`.
    pub rate_from_spec: bool,
    /// Amplifier limit |V_sp| ≤ V_max, in V.
    pub vmax: Option<f64>,
    /// Worker threads (≥ 1).
    pub threads: usize,
    /// Integrator of the continuous closed loop.
    pub integrator: Integrator,
    /// Whether every corner of the tolerance box runs before the random draws.
    pub corners: bool,
}

impl Settings {
    /// `samples` samples of `scenario`, seed 1, no perturbation, no noise, continuous control,
    /// no amplifier limit, one thread per available core.
    pub fn new(scenario: Scenario, samples: usize) -> Self {
        Settings {
            scenario,
            samples,
            seed: 1,
            tol: [0.0; NPARAMS],
            scale: [1.0; NPARAMS],
            noise: [0.0; 3],
            sample_rate_hz: None,
            rate_from_spec: false,
            vmax: None,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            integrator: Integrator::default(),
            corners: true,
        }
    }

    /// Checks every setting; the message names the offending option.
    pub fn validate(&self) -> Result<(), String> {
        if self.samples == 0 {
            return Err("--samples must be ≥ 1".into());
        }
        for (i, name) in PARAMS.iter().enumerate() {
            let t = self.tol[i];
            if !(t.is_finite() && (0.0..1.0).contains(&t)) {
                return Err(format!(
                    "--{}-tol must be in [0, 1) (a relative tolerance), got {t}",
                    name.replace('_', "-")
                ));
            }
            let s = self.scale[i];
            if !(s.is_finite() && s > 0.0) {
                return Err(format!(
                    "--scale {name}=F needs a finite factor > 0, got {s}"
                ));
            }
        }
        let noise_names = ["--noise-theta", "--noise-omega", "--noise-vap"];
        for (s, n) in self.noise.iter().zip(noise_names) {
            if !(s.is_finite() && *s >= 0.0) {
                return Err(format!("{n} must be finite and ≥ 0, got {s}"));
            }
        }
        if let Some(f) = self.sample_rate_hz {
            if !(f.is_finite() && f > 0.0) {
                return Err(format!("--sample-rate-hz must be finite and > 0, got {f}"));
            }
        }
        if let Some(v) = self.vmax {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("--vmax must be finite and > 0, got {v}"));
            }
        }
        if self.threads == 0 {
            return Err("--threads must be ≥ 1".into());
        }
        use crate::limits::{check_count, check_run, MAX_MC_SAMPLES, MAX_THREADS};
        check_count("--samples", self.samples, MAX_MC_SAMPLES)?;
        check_count("--threads", self.threads, MAX_THREADS)?;
        check_run(
            self.scenario.duration,
            "the reference (--period-ms, or --setpoints-deg with --move-ms and --hold-ms)",
            None,
            self.effective_rate_hz().map(|r| {
                let from = if self.rate_from_spec {
                    "the spec's `controller.sample_rate_hz` ="
                } else if self.sample_rate_hz.is_some() {
                    "--sample-rate-hz"
                } else {
                    "the noise default rate"
                };
                (r, from)
            }),
        )
    }

    /// Whether any measurement noise is on.
    pub fn noisy(&self) -> bool {
        self.noise.iter().any(|s| *s > 0.0)
    }

    /// The sampling rate actually used: the given one, the noise default, or none.
    pub fn effective_rate_hz(&self) -> Option<f64> {
        self.sample_rate_hz
            .or(self.noisy().then_some(DEFAULT_NOISE_RATE_HZ))
    }

    /// The factors of sample `index`: each parameter uniform in `scale·(1 ± tol)`. All six
    /// draws are always made, so a tolerance of one parameter never shifts another's draws.
    pub fn sample_factors(&self, index: u64) -> Factors {
        let mut rng = Rng::new(stream_seed(self.seed, STREAM_PARAMS, index));
        let mut f = [1.0; NPARAMS];
        for (i, fi) in f.iter_mut().enumerate() {
            let u = rng.uniform();
            *fi = self.scale[i] * (1.0 + self.tol[i] * (2.0 * u - 1.0));
        }
        f
    }

    /// The parameters with a tolerance, in [`PARAMS`] order: the axes of the box.
    pub fn box_axes(&self) -> Vec<usize> {
        (0..NPARAMS).filter(|&i| self.tol[i] > 0.0).collect()
    }

    /// How many corners run: 2^m for m toleranced parameters (none without tolerances or
    /// with corners off).
    pub fn corner_count(&self) -> usize {
        let m = self.box_axes().len();
        if self.corners && m > 0 {
            1 << m
        } else {
            0
        }
    }

    /// The factors of corner `mask`: bit j of `mask` set puts the j-th axis
    /// ([`Settings::box_axes`]) at `scale·(1 + tol)`, clear at `scale·(1 − tol)`; the other
    /// parameters at their scale.
    pub fn corner_factors(&self, mask: u32) -> Factors {
        let mut f = self.scale;
        for (j, &i) in self.box_axes().iter().enumerate() {
            let sign = if mask >> j & 1 == 1 { 1.0 } else { -1.0 };
            f[i] = self.scale[i] * (1.0 + sign * self.tol[i]);
        }
        f
    }

    /// Corner `mask` in words: `k−, c0+`.
    pub fn corner_label(&self, mask: u32) -> String {
        self.box_axes()
            .iter()
            .enumerate()
            .map(|(j, &i)| {
                let sign = if mask >> j & 1 == 1 { '+' } else { '−' };
                format!("{}{sign}", PARAMS[i])
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The run options (pre-charged start, the device's θ range, 10 µs samples, sampled mode
    /// when a rate is set or noise is on).
    pub fn run_options(&self, theta_range: [f64; 2]) -> RunOptions {
        let mut o = RunOptions::new(theta_range);
        o.sample_rate_hz = self.effective_rate_hz();
        o.integrator = self.integrator;
        o
    }

    /// The settings as JSON.
    pub fn to_json(&self) -> Value {
        let tol: serde_json::Map<String, Value> = PARAMS
            .iter()
            .zip(self.tol)
            .map(|(n, t)| (n.to_string(), json!(t)))
            .collect();
        let scale: serde_json::Map<String, Value> = PARAMS
            .iter()
            .zip(self.scale)
            .map(|(n, t)| (n.to_string(), json!(t)))
            .collect();
        let rate = self.effective_rate_hz();
        json!({
            "scenario": self.scenario.description,
            "duration_s": self.scenario.duration,
            "samples": self.samples,
            "corners": self.corner_count(),
            "seed": self.seed,
            "tolerances": tol,
            "scale": scale,
            "noise": {
                "theta_rad": self.noise[0],
                "omega_rad_s": self.noise[1],
                "vap_v": self.noise[2],
            },
            "mode": if rate.is_some() { "sampled" } else { "continuous" },
            "sample_rate_hz": rate,
            "sample_rate_source": match (self.sample_rate_hz, rate) {
                (Some(_), _) if self.rate_from_spec => "the spec's [controller] sample_rate_hz",
                (Some(_), _) => "given",
                (None, Some(_)) => "default for measurement noise",
                (None, None) => "none (continuous control)",
            },
            "vmax_v": self.vmax,
            "start": "precharge",
            "controller": "nominal design (interpreted)",
            "plant": "re-derived from the perturbed spec (interpreted)",
        })
    }
}
