//! Robustness of a nominal design (beyond the paper): the nominal controller against
//! perturbed plants, measurement noise, sampled-data control and an amplifier limit, with a
//! reproducible, parallel Monte Carlo.
//!
//! - **Plant perturbations.** A perturbed plant is derived from an edited copy of the nominal
//!   [`DeviceSpec`] (k, C0, Cp, R, ζ, or the geometry value `d`, which also changes γ), and
//!   only its *plant* program is used; the controller is always the nominal design's.
//!   k is scaled at fixed J and b (so ω_n and ζ move with it); ζ is scaled through b.
//! - **Measurement noise.** [`NoisyController`] adds seeded Gaussian noise to θ, ω and V_ap
//!   before the nominal law computes u. The reported z_i are the true errors (noise-free
//!   state), so the constraints are checked on what the mirror actually does. Noise needs
//!   sampled-data control (a zero-order hold on u at a fixed rate): inside an adaptive
//!   integrator's right-hand side it would not be well defined.
//! - **Amplifier limit.** [`SaturatedPlant`] clamps V_sp = u + V_B to [−V_max, V_max].
//! - **Monte Carlo.** Every sample draws each factor uniformly in `scale·(1 ± tol)` from a
//!   xoshiro256** stream seeded by (seed, sample index) through splitmix64, so a sample is
//!   reproducible on its own and the result order does not depend on the thread schedule.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use mirror_codegen::spec::{C0Spec, DeviceSpec, ExprSource};
use mirror_codegen::{derive, Design, InterpretedDevice};
use mirror_runtime::{
    simulate, ControlOutput, Controller, Integrator, Plant, Sample, SimError, StopReason,
};
use serde_json::{json, Value};

use crate::paper::{RunOptions, Scenario, ScenarioReference};

/// Names of the perturbable plant parameters, in the order of every `[f64; 6]` below.
pub const PARAMS: [&str; 6] = ["k", "c0", "cp", "r", "zeta", "d"];

/// Number of perturbable parameters.
pub const NPARAMS: usize = PARAMS.len();

/// Sampling rate used when noise is on and no rate is given, in Hz.
pub const DEFAULT_NOISE_RATE_HZ: f64 = 1e6;

// ---------------------------------------------------------------------------------------------
// Pseudo-random numbers
// ---------------------------------------------------------------------------------------------

/// One step of splitmix64 (used to seed and to mix stream identifiers).
pub fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The xoshiro256** generator (Blackman and Vigna), seeded through splitmix64.
#[derive(Clone, Debug)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator seeded from `seed` with splitmix64.
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let s = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Rng { s }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box–Muller; one value per call).
    pub fn gauss(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// Stream identifiers, so the parameter and noise streams of a sample are independent.
const STREAM_PARAMS: u64 = 0x5041_5241_4D53; // "PARAMS"
const STREAM_NOISE: u64 = 0x004E_4F49_5345; // "NOISE"

/// A 64-bit seed for `stream` of sample `index` under the run seed `seed`.
fn stream_seed(seed: u64, stream: u64, index: u64) -> u64 {
    let mut s = seed;
    let a = splitmix64(&mut s);
    let mut s = a ^ stream;
    let b = splitmix64(&mut s);
    let mut s = b ^ index;
    splitmix64(&mut s)
}

/// The noise seed of sample `index` (the center run uses `u64::MAX`).
pub fn noise_seed(seed: u64, index: u64) -> u64 {
    stream_seed(seed, STREAM_NOISE, index)
}

// ---------------------------------------------------------------------------------------------
// Perturbed plants
// ---------------------------------------------------------------------------------------------

/// Multiplicative factors on [`PARAMS`] (1 = nominal).
pub type Factors = [f64; NPARAMS];

/// A copy of `spec` with the plant parameters scaled by `f` (see [`PARAMS`]).
///
/// k is scaled at fixed J and b (ω_n = √(k/J) and ζ = b/(2Jω_n) follow); ζ is scaled through b;
/// C0 is scaled directly (a value, or the expression wrapped as `(expr) * f`); `d` scales the
/// geometry value `d`, which changes γ and, through a C0 expression, C0. Fails when `d` is to
/// be changed and the device has no geometry parameter `d`.
pub fn perturbed_spec(spec: &DeviceSpec, f: &Factors) -> Result<DeviceSpec, String> {
    let mut s = spec.clone();
    let [fk, fc0, fcp, fr, fzeta, fd] = *f;
    let m = &mut s.mechanics;
    m.k *= fk;
    m.b *= fzeta;
    m.omega_n = (m.k / m.j).sqrt();
    m.zeta = m.b / (2.0 * m.j * m.omega_n);
    s.electrical.cp *= fcp;
    s.electrical.r *= fr;
    if fd != 1.0 {
        let g = s
            .geometry
            .iter_mut()
            .find(|g| g.name == "d")
            .ok_or_else(|| {
                format!(
                    "device `{}` has no geometry parameter `d` to perturb",
                    spec.name
                )
            })?;
        g.value *= fd;
    }
    if fc0 != 1.0 {
        s.capacitance.c0 = match &s.capacitance.c0 {
            C0Spec::Value(v) => C0Spec::Value(v * fc0),
            C0Spec::Expr(src) => C0Spec::Expr(ExprSource::new(
                format!("({}) * {:?}", src.text, fc0),
                src.key.clone(),
                src.origin,
            )),
        };
    }
    Ok(s)
}

/// Whether a device spec has a geometry parameter `d` (needed for `d` perturbations).
pub fn has_gap(spec: &DeviceSpec) -> bool {
    spec.geometry_value("d").is_some()
}

// ---------------------------------------------------------------------------------------------
// Wrappers: noise and amplifier limit
// ---------------------------------------------------------------------------------------------

/// The nominal controller fed with noisy measurements of θ, ω and V_ap.
///
/// `u` is computed from `x + σ·N(0, 1)` (fresh draws at every call); `z` and `α2` are those of
/// the true state, so the simulator's monitors see the real errors. In sampled mode only the
/// call at each sampling instant sets the held u.
pub struct NoisyController<'a, C> {
    inner: &'a C,
    sigma: [f64; 3],
    rng: std::cell::RefCell<Rng>,
}

impl<'a, C: Controller> NoisyController<'a, C> {
    /// Wraps `inner` with noise of standard deviations `sigma` = (θ rad, ω rad/s, V_ap V).
    pub fn new(inner: &'a C, sigma: [f64; 3], seed: u64) -> Self {
        NoisyController {
            inner,
            sigma,
            rng: std::cell::RefCell::new(Rng::new(seed)),
        }
    }
}

impl<C: Controller> Controller for NoisyController<'_, C> {
    fn control(&self, x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        let truth = self.inner.control(x, yd);
        if self.sigma.iter().all(|s| *s == 0.0) {
            return truth;
        }
        let mut rng = self.rng.borrow_mut();
        let mut xm = *x;
        for (xi, s) in xm.iter_mut().zip(self.sigma) {
            if s != 0.0 {
                *xi += s * rng.gauss();
            }
        }
        let measured = self.inner.control(&xm, yd);
        ControlOutput {
            u: measured.u,
            z: truth.z,
            alpha2: truth.alpha2,
        }
    }

    fn kappa(&self) -> [f64; 3] {
        self.inner.kappa()
    }
}

/// A plant behind an amplifier whose output is limited to |V_sp| ≤ V_max.
pub struct SaturatedPlant<'a, P> {
    inner: &'a P,
    vmax: f64,
}

impl<'a, P: Plant> SaturatedPlant<'a, P> {
    /// Wraps `inner`; `vmax = ∞` disables the limit.
    pub fn new(inner: &'a P, vmax: f64) -> Self {
        SaturatedPlant { inner, vmax }
    }
}

impl<P: Plant> Plant for SaturatedPlant<'_, P> {
    fn rhs(&self, x: &[f64; 3], v_sp: f64) -> [f64; 3] {
        // NaN passes through (clamp keeps it), so a broken control still stops the run.
        self.inner.rhs(x, v_sp.clamp(-self.vmax, self.vmax))
    }

    fn bias(&self) -> f64 {
        self.inner.bias()
    }
}

// ---------------------------------------------------------------------------------------------
// Settings
// ---------------------------------------------------------------------------------------------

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
    /// Amplifier limit |V_sp| ≤ V_max, in V.
    pub vmax: Option<f64>,
    /// Worker threads (≥ 1).
    pub threads: usize,
    /// Integrator of the continuous closed loop.
    pub integrator: Integrator,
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
            vmax: None,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            integrator: Integrator::default(),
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
            self.effective_rate_hz(),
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

// ---------------------------------------------------------------------------------------------
// One sample
// ---------------------------------------------------------------------------------------------

/// The outcome of one perturbed run.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleRow {
    /// Sample index, or `None` for the center run (factors = scale, no tolerance).
    pub index: Option<usize>,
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
    /// Commanded V_sp = u + V_B range (before any amplifier limit), in V.
    pub vsp_range: [f64; 2],
    /// Whether the commanded V_sp exceeded the amplifier limit.
    pub saturated: bool,
    /// Which constraints broke: any of `z1`, `z2`, `z3`, `theta`, `run`.
    pub violated: Vec<&'static str>,
}

impl SampleRow {
    fn failed(index: Option<usize>, factors: Factors, seed: u64, reason: &str, e: String) -> Self {
        SampleRow {
            index,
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
            vsp_range: [f64::NAN; 2],
            saturated: false,
            violated: vec!["run"],
        }
    }

    /// The row as JSON (NaN → null).
    pub fn to_json(&self) -> Value {
        let factors: serde_json::Map<String, Value> = PARAMS
            .iter()
            .zip(self.factors)
            .map(|(n, f)| (n.to_string(), json!(f)))
            .collect();
        json!({
            "index": self.index,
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
            "vsp_range_v": self.vsp_range.map(num),
            "saturated": self.saturated,
            "violated": self.violated,
        })
    }
}

fn num(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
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

    /// Runs sample `index` (`None`: the center run) with the nominal controller `ctrl`.
    pub fn run_sample(&self, ctrl: &InterpretedDevice, index: Option<usize>) -> SampleRow {
        let s = self.settings;
        let (factors, nseed) = match index {
            Some(i) => (s.sample_factors(i as u64), noise_seed(s.seed, i as u64)),
            None => (s.scale, noise_seed(s.seed, u64::MAX)),
        };
        let plant_design = match self.plant_design(&factors) {
            Ok(d) => d,
            Err(e) => return SampleRow::failed(index, factors, nseed, "design_error", e),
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
        };
        let r = match simulate(&sat, &noisy, &s.scenario.reference, &opts, &mut obs) {
            Ok(r) => r,
            Err(e) => {
                let reason = match e {
                    SimError::PrechargeInfeasible { .. } => "precharge_infeasible",
                    SimError::InvalidOptions(_) => "invalid_options",
                };
                return SampleRow::failed(index, factors, nseed, reason, e.to_string());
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
        let vb = p.v_bias;
        let vsp_range = [m.u.min + vb, m.u.max + vb];
        SampleRow {
            index,
            factors,
            noise_seed: nseed,
            ok,
            tracking_ok,
            stop_reason: r.stop_reason.as_str().into(),
            error: None,
            t_final: r.t_final,
            max_z_over_kappa: m.max_z_over_kappa,
            first_violation_t: m.first_violation_t,
            theta_range: [m.theta.min, m.theta.max],
            max_abs_error: m.max_abs_error,
            steady_state_error: steady,
            saturated: vsp_range[0] < -vmax || vsp_range[1] > vmax,
            vsp_range,
            violated,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The study
// ---------------------------------------------------------------------------------------------

/// The rows and the summary of a study.
#[derive(Clone, Debug)]
pub struct Report {
    /// The settings that produced it.
    pub settings: Settings,
    /// The center run (factors = scale, no tolerance, same noise and limits).
    pub center: SampleRow,
    /// One row per sample, in index order.
    pub rows: Vec<SampleRow>,
}

impl Report {
    /// Samples that kept every constraint.
    pub fn ok_count(&self) -> usize {
        self.rows.iter().filter(|r| r.ok).count()
    }

    /// Fraction of samples that kept every constraint.
    pub fn fraction_ok(&self) -> f64 {
        self.ok_count() as f64 / self.rows.len().max(1) as f64
    }

    /// Fraction of samples that kept the physical constraints (see [`SampleRow::tracking_ok`]).
    pub fn fraction_tracking_ok(&self) -> f64 {
        self.rows.iter().filter(|r| r.tracking_ok).count() as f64 / self.rows.len().max(1) as f64
    }

    /// Per-error worst max |z_i|/κ_i over the samples that ran (NaN when none did).
    pub fn worst_max_z_over_kappa(&self) -> [f64; 3] {
        let mut w = [f64::NAN; 3];
        for r in &self.rows {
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
        self.rows
            .iter()
            .filter_map(|r| r.steady_state_error)
            .fold(None, |a: Option<f64>, v| Some(a.map_or(v, |a| a.max(v))))
    }

    /// Count of each stop reason.
    pub fn stop_reasons(&self) -> BTreeMap<String, usize> {
        let mut m = BTreeMap::new();
        for r in &self.rows {
            *m.entry(r.stop_reason.clone()).or_insert(0) += 1;
        }
        m
    }

    /// How many samples broke each constraint (`z1`, `z2`, `z3`, `theta`, `run`).
    pub fn violations(&self) -> BTreeMap<&'static str, usize> {
        let mut m = BTreeMap::new();
        for r in &self.rows {
            for v in &r.violated {
                *m.entry(*v).or_insert(0) += 1;
            }
        }
        m
    }

    /// Samples whose commanded V_sp exceeded the amplifier limit.
    pub fn saturated_count(&self) -> usize {
        self.rows.iter().filter(|r| r.saturated).count()
    }

    /// The summary (and rows) as JSON.
    pub fn to_json(&self) -> Value {
        json!({
            "samples": self.rows.len(),
            "ok": self.ok_count(),
            "fraction_ok": self.fraction_ok(),
            "fraction_tracking_ok": self.fraction_tracking_ok(),
            "worst_max_z_over_kappa": self.worst_max_z_over_kappa().map(num),
            "worst_steady_state_error_rad": self.worst_steady_state_error(),
            "stop_reasons": self.stop_reasons(),
            "violations": self.violations(),
            "saturated_samples": self.saturated_count(),
            "settings": self.settings.to_json(),
            "center": self.center.to_json(),
            "rows": self.rows.iter().map(SampleRow::to_json).collect::<Vec<_>>(),
        })
    }

    /// The per-sample rows as CSV (header line first; the center run is not included).
    pub fn to_csv(&self) -> String {
        let mut s = String::from("index,");
        for p in PARAMS {
            s.push_str(&format!("f_{p},"));
        }
        s.push_str(
            "noise_seed,ok,tracking_ok,stop_reason,t_final_s,z1_over_kappa1,z2_over_kappa2,\
             z3_over_kappa3,first_violation_t_s,theta_min_rad,theta_max_rad,max_abs_error_rad,\
             steady_state_error_rad,vsp_min_v,vsp_max_v,saturated,violated\n",
        );
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:e}"));
        for r in &self.rows {
            s.push_str(&format!("{},", r.index.unwrap_or(0)));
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

/// Runs the center run and every sample on `settings.threads` threads (results in index
/// order, independent of the schedule); `progress(done, total)` is called after each job.
pub fn run(
    nominal: &Design,
    settings: &Settings,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Report, String> {
    settings.validate()?;
    if (settings.tol[5] > 0.0 || settings.scale[5] != 1.0) && !has_gap(&nominal.spec) {
        return Err(format!(
            "device `{}` has no geometry parameter `d`; --d-tol and --scale d=F need one",
            nominal.spec.name
        ));
    }
    let study = Study { nominal, settings };
    let n = settings.samples;
    let total = n + 1; // job n is the center run
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<SampleRow>>> = Mutex::new(vec![None; total]);
    let workers = settings.threads.min(total).max(1);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                let ctrl = InterpretedDevice::new(nominal);
                loop {
                    let job = next.fetch_add(1, Ordering::Relaxed);
                    if job >= total {
                        break;
                    }
                    let index = (job < n).then_some(job);
                    let row = study.run_sample(&ctrl, index);
                    if let Ok(mut s) = slots.lock() {
                        s[job] = Some(row);
                    }
                    progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
                }
            });
        }
    });
    let mut rows: Vec<SampleRow> = slots
        .into_inner()
        .map_err(|_| "a worker thread panicked".to_string())?
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| "a worker thread did not finish its sample".to_string())?;
    let center = rows.pop().ok_or("no center run")?;
    Ok(Report {
        settings: settings.clone(),
        center,
        rows,
    })
}
