//! Closed-loop simulation of a [`Plant`] under a [`Controller`] tracking a [`Reference`].
//!
//! Allocation-free: traces go to an [`Observer`] at fixed output times (dense output), and the
//! run returns a [`SimResult`] with metrics, the initial errors `z(0)` and a [`StopReason`].

use crate::integrate::{
    hermite, rk4_step_with, Dp45, Dp45Options, IntegrateError, Rodas, Stats, Stepper,
};
use crate::traits::{ControlOutput, Controller, Plant, Reference};

/// How the initial state is chosen (paper-corrections §11).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    /// Rest: θ = 0, ω = 0, V_ap = V_B.
    Rest,
    /// Pre-charged: θ = 0 (or θ = y_d(0) when the monitored range [`SimOptions::theta_range`]
    /// excludes 0, as a one-sided device's does), ω = 0, V_ap = √α2(0), with α2(0) from the
    /// controller at that state and y_d(0), so that z3(0) = 0. α2(0) ≤ 0 is
    /// [`SimError::PrechargeInfeasible`].
    Precharge,
    /// An explicit state `[θ, ω, V_ap]`.
    State([f64; 3]),
}

/// How the controller is connected to the plant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    /// u = controller(x, y_d(t)) inside the right-hand side, integrated with
    /// [`SimOptions::integrator`].
    Continuous,
    /// Controller sampled at `rate_hz` with a zero-order hold on u.
    Sampled {
        /// Sampling rate F, in Hz.
        rate_hz: f64,
        /// Integrator between samples.
        method: SampledMethod,
    },
}

/// Integrator used between controller samples in [`Mode::Sampled`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SampledMethod {
    /// Fixed-step RK4 with this many steps per sampling period (≥ 1).
    Rk4 {
        /// RK4 steps per sampling period.
        substeps: u32,
    },
    /// Adaptive Dormand–Prince 5(4), restarted at every sample.
    Dp45,
}

/// The adaptive integrator of the continuous closed loop ([`Mode::Continuous`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Integrator {
    /// Dormand–Prince 5(4), explicit ([`Dp45`]); its steps are bounded by the loop's stiff
    /// eigenvalues (gains c ≈ 1e5…5e5 1/s).
    #[default]
    Dp45,
    /// RODAS4, Rosenbrock, L-stable ([`Rodas`]), with a finite-difference Jacobian of the
    /// closed loop ∂(plant ∘ law)/∂x.
    Rodas,
}

impl Integrator {
    /// Stable name (`dp45`, `rodas`), as the CLI's `--integrator` takes it.
    pub fn as_str(&self) -> &'static str {
        match self {
            Integrator::Dp45 => "dp45",
            Integrator::Rodas => "rodas",
        }
    }
}

/// What to do when a barrier bound |z_i| < κ_i is violated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BarrierPolicy {
    /// Record it in the metrics and keep simulating (the default).
    Flag,
    /// Stop the run with [`StopReason::BarrierViolated`].
    Stop,
}

/// Options of a closed-loop run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    /// End time (the simulated-time budget), in s.
    pub t_end: f64,
    /// Initial-state policy.
    pub start: Start,
    /// Continuous or sampled-data control.
    pub mode: Mode,
    /// Step-control options (tolerances, step sizes) of the adaptive integrators, DP45 and
    /// RODAS alike; its `max_steps` is overridden by [`SimOptions::max_steps`].
    pub dp45: Dp45Options<3>,
    /// The integrator of the continuous closed loop (sampled runs use [`SampledMethod`]).
    pub integrator: Integrator,
    /// Step budget for the whole run (accepted + rejected steps).
    pub max_steps: u64,
    /// Observer sample interval, in s; 0 disables samples (metrics then use accepted steps).
    pub output_interval: f64,
    /// Allowed tilt range `[θ_min, θ_max]`, in rad; leaving it stops the run.
    pub theta_range: [f64; 2],
    /// Reaction to a barrier violation.
    pub barrier: BarrierPolicy,
}

impl SimOptions {
    /// Defaults for a run to `t_end`: pre-charged start, continuous [`Integrator::Dp45`] with
    /// [`Dp45Options::default`] and `h_max` = 10 µs, 1 µs samples, 10⁷ steps, no θ limit,
    /// flag-and-continue on barrier violations.
    pub fn new(t_end: f64) -> Self {
        Self {
            t_end,
            start: Start::Precharge,
            mode: Mode::Continuous,
            dp45: Dp45Options {
                h_max: 1e-5,
                ..Dp45Options::default()
            },
            integrator: Integrator::Dp45,
            max_steps: 10_000_000,
            output_interval: 1e-6,
            theta_range: [f64::NEG_INFINITY, f64::INFINITY],
            barrier: BarrierPolicy::Flag,
        }
    }
}

/// Why a run ended; [`StopReason::as_str`] gives a stable snake_case name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "std", derive(serde::Serialize))]
#[cfg_attr(feature = "std", serde(rename_all = "snake_case"))]
pub enum StopReason {
    /// Reached `t_end`.
    Completed,
    /// A barrier bound was violated and [`BarrierPolicy::Stop`] was chosen.
    BarrierViolated,
    /// θ left `theta_range`.
    ThetaOutOfRange,
    /// NaN or infinity in the state, the control or the RHS.
    NonFinite,
    /// The integrator needed a step below `h_min`.
    StepSizeUnderflow,
    /// The step budget was used up.
    StepBudgetExhausted,
}

impl StopReason {
    /// Stable snake_case name (`completed`, `barrier_violated`, ...).
    pub fn as_str(&self) -> &'static str {
        match self {
            StopReason::Completed => "completed",
            StopReason::BarrierViolated => "barrier_violated",
            StopReason::ThetaOutOfRange => "theta_out_of_range",
            StopReason::NonFinite => "non_finite",
            StopReason::StepSizeUnderflow => "step_size_underflow",
            StopReason::StepBudgetExhausted => "step_budget_exhausted",
        }
    }
}

impl core::fmt::Display for StopReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Errors detected before integrating.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SimError {
    /// [`Start::Precharge`] needs α2(0) > 0.
    PrechargeInfeasible {
        /// The α2(0) the controller returned at the rest state, in V².
        alpha2: f64,
    },
    /// An option is out of range (the text says which).
    InvalidOptions(&'static str),
}

impl core::fmt::Display for SimError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SimError::PrechargeInfeasible { alpha2 } => {
                write!(
                    f,
                    "cannot pre-charge: α2(0) = {alpha2:e} V² is not positive"
                )
            }
            SimError::InvalidOptions(s) => write!(f, "invalid simulation options: {s}"),
        }
    }
}

/// One trace sample, at an output time.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "std", derive(serde::Serialize))]
pub struct Sample {
    /// Time, in s.
    pub t: f64,
    /// Tilt θ, in rad.
    pub theta: f64,
    /// Angular velocity ω, in rad/s.
    pub omega: f64,
    /// Actuation voltage V_ap, in V.
    pub vap: f64,
    /// Reference y_d, in rad.
    pub yd: f64,
    /// Control u (the held value in sampled mode), in V.
    pub u: f64,
    /// Tracking error z1, in rad.
    pub z1: f64,
    /// Velocity error z2, in rad/s.
    pub z2: f64,
    /// Voltage error z3, in V².
    pub z3: f64,
}

/// Receives trace samples during a run.
pub trait Observer {
    /// Called at every output time, in increasing time order.
    fn on_sample(&mut self, sample: &Sample);
}

/// An observer that ignores all samples.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;

impl Observer for NoObserver {
    fn on_sample(&mut self, _sample: &Sample) {}
}

/// Any `FnMut(&Sample)` closure is an observer.
impl<F: FnMut(&Sample)> Observer for F {
    fn on_sample(&mut self, sample: &Sample) {
        self(sample)
    }
}

/// A closed interval `[min, max]`; empty (`min = +∞, max = −∞`) until something is recorded.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "std", derive(serde::Serialize))]
pub struct Range {
    /// Smallest value seen.
    pub min: f64,
    /// Largest value seen.
    pub max: f64,
}

impl Range {
    /// The empty range.
    pub const EMPTY: Range = Range {
        min: f64::INFINITY,
        max: f64::NEG_INFINITY,
    };

    /// Widens the range to include `v`.
    pub fn add(&mut self, v: f64) {
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }
}

/// Metrics of a run, taken at accepted steps and output samples.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "std", derive(serde::Serialize))]
pub struct Metrics {
    /// max |θ − y_d|, in rad.
    pub max_abs_error: f64,
    /// RMS of θ − y_d over time (trapezoidal on the output grid, or on accepted steps when
    /// samples are off), in rad.
    pub rms_error: f64,
    /// Range of θ, in rad.
    pub theta: Range,
    /// Range of ω, in rad/s.
    pub omega: Range,
    /// Range of V_ap, in V.
    pub vap: Range,
    /// Range of u, in V.
    pub u: Range,
    /// max |z_i| over the run.
    pub max_abs_z: [f64; 3],
    /// max |z_i| / κ_i over the run (< 1 means inside the barrier domain).
    pub max_z_over_kappa: [f64; 3],
    /// Whether |z_i| ≥ κ_i happened at any checked time (including t = 0).
    pub barrier_violated: bool,
    /// First time a barrier bound was violated, in s.
    pub first_violation_t: Option<f64>,
    /// Integrator work (accepted, rejected steps and RHS evaluations).
    pub stats: Stats,
    /// Controller evaluations outside the RHS (monitoring, samples, held controls).
    pub controller_evals: u64,
    /// Samples delivered to the observer.
    pub samples: u64,
}

impl Metrics {
    fn new() -> Self {
        Self {
            max_abs_error: 0.0,
            rms_error: 0.0,
            theta: Range::EMPTY,
            omega: Range::EMPTY,
            vap: Range::EMPTY,
            u: Range::EMPTY,
            max_abs_z: [0.0; 3],
            max_z_over_kappa: [0.0; 3],
            barrier_violated: false,
            first_violation_t: None,
            stats: Stats::default(),
            controller_evals: 0,
            samples: 0,
        }
    }
}

/// Outcome of [`simulate`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "std", derive(serde::Serialize))]
pub struct SimResult {
    /// Why the run ended.
    pub stop_reason: StopReason,
    /// Time reached, in s.
    pub t_final: f64,
    /// Initial state `[θ, ω, V_ap]`.
    pub x0: [f64; 3],
    /// Final state.
    pub x_final: [f64; 3],
    /// Initial errors z(0) = (z1, z2, z3) at t = 0.
    pub z0: [f64; 3],
    /// Whether |z_i(0)| < κ_i for all i (the barrier domain (27)).
    pub z0_inside: bool,
    /// α2 at the initial state, in V².
    pub alpha2_0: f64,
    /// The controller's barrier bounds κ.
    pub kappa: [f64; 3],
    /// Metrics of the run.
    pub metrics: Metrics,
}

/// Whether `|z_i| < κ_i` for all three errors.
pub fn inside_barrier(z: &[f64; 3], kappa: &[f64; 3]) -> bool {
    z.iter().zip(kappa).all(|(z, k)| z.abs() < *k)
}

/// The initial state chosen by `start` and the controller output there, for a run monitored
/// on `theta_range` (a pre-charge starts at θ = 0 inside it, else at y_d(0)).
pub fn initial_state<P, C, R>(
    plant: &P,
    ctrl: &C,
    reference: &R,
    start: Start,
    theta_range: [f64; 2],
) -> Result<([f64; 3], ControlOutput), SimError>
where
    P: Plant,
    C: Controller,
    R: Reference + ?Sized,
{
    let yd0 = reference.eval(0.0);
    let rest = [0.0, 0.0, plant.bias()];
    let x0 = match start {
        Start::Rest => rest,
        Start::State(x) => x,
        Start::Precharge => {
            let flat = theta_range[0] <= 0.0 && 0.0 <= theta_range[1];
            let th0 = if flat { 0.0 } else { yd0[0] };
            let a2 = ctrl.control(&[th0, 0.0, plant.bias()], &yd0).alpha2;
            if !(a2 > 0.0 && a2.is_finite()) {
                return Err(SimError::PrechargeInfeasible { alpha2: a2 });
            }
            [th0, 0.0, libm::sqrt(a2)]
        }
    };
    Ok((x0, ctrl.control(&x0, &yd0)))
}

/// Running state of the monitors and the output grid.
struct Run<'a, C: Controller, R: Reference + ?Sized, O: Observer> {
    ctrl: &'a C,
    reference: &'a R,
    obs: &'a mut O,
    opts: &'a SimOptions,
    kappa: [f64; 3],
    m: Metrics,
    next_k: u64,
    last_sample_t: f64,
    rms_acc: f64,
    rms_prev: Option<(f64, f64)>,
}

impl<C: Controller, R: Reference + ?Sized, O: Observer> Run<'_, C, R, O> {
    fn eval(&mut self, t: f64, x: &[f64; 3]) -> (f64, ControlOutput) {
        let yd = self.reference.eval(t);
        self.m.controller_evals += 1;
        (yd[0], self.ctrl.control(x, &yd))
    }

    fn record(&mut self, t: f64, x: &[f64; 3], yd: f64, u: f64, z: &[f64; 3]) {
        let e = (x[0] - yd).abs();
        self.m.max_abs_error = self.m.max_abs_error.max(e);
        self.m.theta.add(x[0]);
        self.m.omega.add(x[1]);
        self.m.vap.add(x[2]);
        self.m.u.add(u);
        for (i, zi) in z.iter().enumerate() {
            self.m.max_abs_z[i] = self.m.max_abs_z[i].max(zi.abs());
            self.m.max_z_over_kappa[i] = self.m.max_z_over_kappa[i].max(zi.abs() / self.kappa[i]);
        }
        if !inside_barrier(z, &self.kappa) && !self.m.barrier_violated {
            self.m.barrier_violated = true;
            self.m.first_violation_t = Some(t);
        }
    }

    fn rms_point(&mut self, t: f64, e: f64) {
        if let Some((tp, ep)) = self.rms_prev {
            self.rms_acc += 0.5 * (t - tp) * (e * e + ep * ep);
        }
        self.rms_prev = Some((t, e));
    }

    /// Checks an accepted point; returns a stop reason if the run must end.
    fn monitor(&mut self, t: f64, x: &[f64; 3], u_held: Option<f64>) -> Option<StopReason> {
        let (yd, out) = self.eval(t, x);
        let u = u_held.unwrap_or(out.u);
        if !(x.iter().all(|v| v.is_finite())
            && u.is_finite()
            && out.z.iter().all(|v| v.is_finite()))
        {
            return Some(StopReason::NonFinite);
        }
        self.record(t, x, yd, u, &out.z);
        if self.opts.output_interval <= 0.0 {
            self.rms_point(t, x[0] - yd);
        }
        let [lo, hi] = self.opts.theta_range;
        if x[0] < lo || x[0] > hi {
            return Some(StopReason::ThetaOutOfRange);
        }
        if self.opts.barrier == BarrierPolicy::Stop && !inside_barrier(&out.z, &self.kappa) {
            return Some(StopReason::BarrierViolated);
        }
        None
    }

    fn emit(&mut self, t: f64, x: &[f64; 3], u_held: Option<f64>) {
        let (yd, out) = self.eval(t, x);
        let u = u_held.unwrap_or(out.u);
        let s = Sample {
            t,
            theta: x[0],
            omega: x[1],
            vap: x[2],
            yd,
            u,
            z1: out.z[0],
            z2: out.z[1],
            z3: out.z[2],
        };
        if x.iter().all(|v| v.is_finite()) && u.is_finite() {
            self.record(t, x, yd, u, &out.z);
        }
        self.rms_point(t, x[0] - yd);
        self.m.samples += 1;
        self.last_sample_t = t;
        self.obs.on_sample(&s);
    }

    /// Emits every grid sample in `(t_old, t_new]`, interpolating with `interp`.
    fn emit_grid(
        &mut self,
        t_new: f64,
        x_new: &[f64; 3],
        u_held: Option<f64>,
        interp: impl Fn(f64) -> [f64; 3],
    ) {
        let dt = self.opts.output_interval;
        if dt <= 0.0 {
            return;
        }
        loop {
            let tk = self.next_k as f64 * dt;
            if tk > t_new * (1.0 + 1e-13) || tk > self.opts.t_end * (1.0 + 1e-13) {
                break;
            }
            let close = (tk - t_new).abs() <= 1e-12 * dt.max(t_new.abs());
            let x = if close { *x_new } else { interp(tk) };
            self.emit(if close { t_new } else { tk }, &x, u_held);
            self.next_k += 1;
        }
    }

    /// Final sample at the stop time when it is not on the grid.
    fn finish(&mut self, t: f64, x: &[f64; 3], u_held: Option<f64>) {
        if self.opts.output_interval > 0.0 && (self.m.samples == 0 || t > self.last_sample_t) {
            self.emit(t, x, u_held);
        }
    }
}

/// The continuous closed loop with stepper `s` until `t_end` or a stop; leaves the counters
/// in `run.m.stats`, returns the final time, state and stop reason.
fn continuous<C, R, O, S, F>(
    run: &mut Run<'_, C, R, O>,
    mut s: S,
    mut f: F,
    mut stop: Option<StopReason>,
) -> (f64, [f64; 3], Option<StopReason>)
where
    C: Controller,
    R: Reference + ?Sized,
    O: Observer,
    S: Stepper<3>,
    F: FnMut(f64, &[f64; 3]) -> [f64; 3],
{
    let t_end = run.opts.t_end;
    while stop.is_none() && s.t() < t_end {
        match s.step(&mut f, t_end) {
            Ok(info) => {
                let x = *s.y();
                run.emit_grid(info.t_new, &x, None, |t| s.dense(t));
                stop = run.monitor(info.t_new, &x, None);
            }
            Err(e) => stop = Some(stop_of(e)),
        }
    }
    run.m.stats = s.stats();
    (s.t(), *s.y(), stop)
}

fn stop_of(e: IntegrateError) -> StopReason {
    match e {
        IntegrateError::StepSizeUnderflow { .. } => StopReason::StepSizeUnderflow,
        IntegrateError::StepBudgetExhausted { .. } => StopReason::StepBudgetExhausted,
        IntegrateError::NonFinite { .. } => StopReason::NonFinite,
    }
}

/// Runs the closed loop from t = 0 to `opts.t_end` (or until a monitor stops it), sending
/// trace samples to `observer`.
pub fn simulate<P, C, R, O>(
    plant: &P,
    ctrl: &C,
    reference: &R,
    opts: &SimOptions,
    observer: &mut O,
) -> Result<SimResult, SimError>
where
    P: Plant,
    C: Controller,
    R: Reference + ?Sized,
    O: Observer,
{
    if !(opts.t_end.is_finite() && opts.t_end > 0.0) {
        return Err(SimError::InvalidOptions("t_end must be finite and > 0"));
    }
    if !opts.output_interval.is_finite() || opts.output_interval < 0.0 {
        return Err(SimError::InvalidOptions(
            "output_interval must be finite and ≥ 0",
        ));
    }
    if let Mode::Sampled { rate_hz, method } = opts.mode {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(SimError::InvalidOptions("rate_hz must be finite and > 0"));
        }
        if matches!(method, SampledMethod::Rk4 { substeps: 0 }) {
            return Err(SimError::InvalidOptions("RK4 substeps must be ≥ 1"));
        }
    }
    let (x0, out0) = initial_state(plant, ctrl, reference, opts.start, opts.theta_range)?;
    let kappa = ctrl.kappa();
    let mut run = Run {
        ctrl,
        reference,
        obs: observer,
        opts,
        kappa,
        m: Metrics::new(),
        next_k: 0,
        last_sample_t: f64::NEG_INFINITY,
        rms_acc: 0.0,
        rms_prev: None,
    };
    let vb = plant.bias();
    let mut dp_opts = opts.dp45;
    dp_opts.max_steps = opts.max_steps;

    let mut stop = run.monitor(0.0, &x0, None);
    run.emit_grid(0.0, &x0, None, |_| x0);
    let (t_final, x_final, u_last) = match opts.mode {
        Mode::Continuous => {
            let f = |t: f64, x: &[f64; 3]| {
                let yd = reference.eval(t);
                plant.rhs(x, ctrl.control(x, &yd).u + vb)
            };
            let (t, x, s) = match opts.integrator {
                Integrator::Dp45 => continuous(&mut run, Dp45::new(dp_opts, 0.0, x0), f, stop),
                Integrator::Rodas => continuous(&mut run, Rodas::new(dp_opts, 0.0, x0), f, stop),
            };
            stop = s;
            (t, x, None)
        }
        Mode::Sampled { rate_hz, method } => {
            let period = 1.0 / rate_hz;
            let mut t = 0.0;
            let mut x = x0;
            let mut stats = Stats::default();
            let mut dp = Dp45::new(dp_opts, 0.0, x0);
            let mut j: u64 = 0;
            let mut u_last = None;
            while stop.is_none() && t < opts.t_end {
                let (_, out) = run.eval(t, &x);
                let u = out.u;
                u_last = Some(u);
                if !u.is_finite() {
                    stop = Some(StopReason::NonFinite);
                    break;
                }
                let t_next = ((j + 1) as f64 * period).min(opts.t_end);
                let mut f = |_t: f64, x: &[f64; 3]| plant.rhs(x, u + vb);
                match method {
                    SampledMethod::Rk4 { substeps } => {
                        let n = substeps as u64;
                        let h = (t_next - t) / n as f64;
                        let mut k1 = f(t, &x);
                        stats.rhs_evals += 1;
                        for i in 0..n {
                            if stats.accepted >= opts.max_steps {
                                stop = Some(StopReason::StepBudgetExhausted);
                                break;
                            }
                            let t1 = if i + 1 == n { t_next } else { t + h };
                            let x1 = rk4_step_with(&mut f, t, &x, &k1, t1 - t);
                            let k1n = f(t1, &x1);
                            stats.accepted += 1;
                            stats.rhs_evals += 4;
                            let (t0c, x0c, k0c) = (t, x, k1);
                            run.emit_grid(t1, &x1, Some(u), |s| {
                                hermite(t0c, &x0c, &k0c, t1, &x1, &k1n, s)
                            });
                            t = t1;
                            x = x1;
                            k1 = k1n;
                            stop = run.monitor(t, &x, Some(u));
                            if stop.is_some() {
                                break;
                            }
                        }
                    }
                    SampledMethod::Dp45 => {
                        dp.reset(t, x);
                        while stop.is_none() && dp.t() < t_next {
                            match dp.step(&mut f, t_next) {
                                Ok(info) => {
                                    let xn = *dp.y();
                                    run.emit_grid(info.t_new, &xn, Some(u), |s| dp.dense(s));
                                    stop = run.monitor(info.t_new, &xn, Some(u));
                                }
                                Err(e) => stop = Some(stop_of(e)),
                            }
                        }
                        t = dp.t();
                        x = *dp.y();
                    }
                }
                j += 1;
            }
            if method == SampledMethod::Dp45 {
                stats = dp.stats();
            }
            run.m.stats = stats;
            (t, x, u_last)
        }
    };
    run.finish(t_final, &x_final, u_last);
    let span = run.rms_prev.map_or(0.0, |(t, _)| t);
    run.m.rms_error = if span > 0.0 {
        libm::sqrt(run.rms_acc / span)
    } else {
        0.0
    };
    Ok(SimResult {
        stop_reason: stop.unwrap_or(StopReason::Completed),
        t_final,
        x0,
        x_final,
        z0: out0.z,
        z0_inside: inside_barrier(&out0.z, &kappa),
        alpha2_0: out0.alpha2,
        kappa,
        metrics: run.m,
    })
}
