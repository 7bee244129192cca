//! Closed-loop simulation of a [`Plant`](crate::Plant) under a [`Controller`](crate::Controller)
//! tracking a [`Reference`](crate::Reference).
//!
//! Allocation-free: traces go to an [`Observer`] at fixed output times (dense output), and the
//! run returns a [`SimResult`] with metrics, the initial errors `z(0)` and a [`StopReason`].

use crate::integrate::{Dp45Options, RodasMethod, Stats};
pub use crate::law::MAX_CONTROLLER_STATES;

mod run;
pub use run::{initial_loop, initial_state, simulate, simulate_loop};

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
    /// Dormand–Prince 5(4), explicit ([`Dp45`](crate::Dp45)); its steps are bounded by the loop's stiff
    /// eigenvalues (gains c ≈ 1e5…5e5 1/s). The default, by measurement: RODAS is cheaper on
    /// the 20 ms scan at the same accuracy but less accurate on the paper scenarios' peaks
    /// (`mirror bench`, integrator rows; ARCHITECTURE.md, design decisions).
    #[default]
    Dp45,
    /// RODAS4, Rosenbrock, L-stable ([`Rodas`](crate::Rodas)), with the exact Jacobian of the closed loop
    /// ∂(plant ∘ law)/∂x when the plant ([`Plant::jacobian`](crate::Plant::jacobian)) and
    /// the law ([`LoopController::gradient`](crate::LoopController::gradient)) have their
    /// derivatives, else finite differences.
    Rodas,
    /// RODAS4 with a finite-difference Jacobian even when the exact one is available (for
    /// comparison).
    RodasFd,
    /// Rodas4P ([`RodasMethod::Rodas4P`]), the Jacobian as for [`Integrator::Rodas`].
    Rodas4P,
    /// Rodas4P with a finite-difference Jacobian.
    Rodas4PFd,
    /// Rodas4P2 ([`RodasMethod::Rodas4P2`]), the Jacobian as for [`Integrator::Rodas`].
    Rodas4P2,
    /// Rodas4P2 with a finite-difference Jacobian.
    Rodas4P2Fd,
    /// Rodas4P2 with the cubic Hermite dense output instead of its own (the same steps;
    /// on the 20 ms scan's 10 µs grid the more accurate of the two, `mirror bench`).
    Rodas4P2Hermite,
    /// Rodas5P ([`RodasMethod::Rodas5P`]), order 5, the Jacobian as for
    /// [`Integrator::Rodas`].
    Rodas5P,
    /// Rodas5P with a finite-difference Jacobian.
    Rodas5PFd,
}

impl Integrator {
    /// Every integrator, in declaration order.
    pub const ALL: [Integrator; 10] = [
        Integrator::Dp45,
        Integrator::Rodas,
        Integrator::RodasFd,
        Integrator::Rodas4P,
        Integrator::Rodas4PFd,
        Integrator::Rodas4P2,
        Integrator::Rodas4P2Fd,
        Integrator::Rodas4P2Hermite,
        Integrator::Rodas5P,
        Integrator::Rodas5PFd,
    ];

    /// Stable name (`dp45`, `rodas`, `rodas_fd`, `rodas4p`, …), as the CLI's `--integrator`
    /// takes it (the `_fd` variants aside).
    pub fn as_str(&self) -> &'static str {
        match self {
            Integrator::Dp45 => "dp45",
            Integrator::Rodas => "rodas",
            Integrator::RodasFd => "rodas_fd",
            Integrator::Rodas4P => "rodas4p",
            Integrator::Rodas4PFd => "rodas4p_fd",
            Integrator::Rodas4P2 => "rodas4p2",
            Integrator::Rodas4P2Fd => "rodas4p2_fd",
            Integrator::Rodas4P2Hermite => "rodas4p2_hermite",
            Integrator::Rodas5P => "rodas5p",
            Integrator::Rodas5PFd => "rodas5p_fd",
        }
    }

    /// The Rosenbrock method and whether the exact Jacobian is used when available; `None`
    /// for DP45.
    pub fn rosenbrock(&self) -> Option<(RodasMethod, bool)> {
        match self {
            Integrator::Dp45 => None,
            Integrator::Rodas => Some((RodasMethod::Rodas4, true)),
            Integrator::RodasFd => Some((RodasMethod::Rodas4, false)),
            Integrator::Rodas4P => Some((RodasMethod::Rodas4P, true)),
            Integrator::Rodas4PFd => Some((RodasMethod::Rodas4P, false)),
            Integrator::Rodas4P2 => Some((RodasMethod::Rodas4P2, true)),
            Integrator::Rodas4P2Fd => Some((RodasMethod::Rodas4P2, false)),
            Integrator::Rodas4P2Hermite => Some((RodasMethod::Rodas4P2, true)),
            Integrator::Rodas5P => Some((RodasMethod::Rodas5P, true)),
            Integrator::Rodas5PFd => Some((RodasMethod::Rodas5P, false)),
        }
    }

    /// Whether a Rosenbrock method's dense output is the cubic Hermite interpolant (RODAS4's
    /// always, [`Integrator::Rodas4P2Hermite`]) rather than the method's own.
    pub fn hermite_dense(&self) -> bool {
        matches!(
            self,
            Integrator::Rodas | Integrator::RodasFd | Integrator::Rodas4P2Hermite
        )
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
    /// The integrator of the continuous closed loop (sampled runs use [`SampledMethod`]
    /// whatever it says: u is held and the loop restarts at every sample).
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

/// The fraction of its barrier κ_i at which an error counts as having reached it when the
/// integrator stops ([`StopReason::BarrierReached`]).
pub const BARRIER_REACHED: f64 = 0.99;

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
    /// The integrator could not go on (a step below `h_min`, or a non-finite value) while
    /// an error was at its barrier, |z_i| ≥ [`BARRIER_REACHED`]·κ_i
    /// ([`Metrics::last_z_over_kappa`] says which): the barrier law's terms grow without
    /// bound there, so the stop is the barrier's, not the integrator's.
    BarrierReached,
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
            StopReason::BarrierReached => "barrier_reached",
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
    /// Called right after [`Observer::on_sample`] with the controller's internal state x_c
    /// at that time, when the controller has one.
    fn on_controller_state(&mut self, _t: f64, _xc: &[f64]) {}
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
    /// |z_i| / κ_i at the last checked time.
    pub last_z_over_kappa: [f64; 3],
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
    /// The peaks of the run: min and max of θ, ω, V_ap and u, in that order.
    pub fn peaks(&self) -> [f64; 8] {
        [
            self.theta.min,
            self.theta.max,
            self.omega.min,
            self.omega.max,
            self.vap.min,
            self.vap.max,
            self.u.min,
            self.u.max,
        ]
    }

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
            last_z_over_kappa: [0.0; 3],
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
    /// The number of the controller's internal states (0 for a static law).
    pub controller_states: usize,
    /// The controller's internal state at the end (the first `controller_states` entries).
    pub xc_final: [f64; MAX_CONTROLLER_STATES],
    /// Metrics of the run.
    pub metrics: Metrics,
}

/// Whether `|z_i| < κ_i` for all three errors.
pub fn inside_barrier(z: &[f64; 3], kappa: &[f64; 3]) -> bool {
    z.iter().zip(kappa).all(|(z, k)| z.abs() < *k)
}
