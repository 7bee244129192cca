//! Runtime for generated micro-mirror controllers.
//!
//! `no_std` and allocation-free by default: the traits that generated code implements,
//! reference trajectories, integrators and the closed-loop simulation core. The `std`
//! feature adds traces (CSV/JSON) and SVG plots.
#![cfg_attr(not(any(feature = "std", test)), no_std)]
#![deny(missing_docs)]

/// Re-export of `libm`, the math that generated `no_std` code calls.
pub use libm;

pub mod integrate;
pub mod law;
pub mod reference;
pub mod sim;
pub mod traits;

#[cfg(feature = "std")]
pub mod plot;
#[cfg(feature = "std")]
pub mod trace;

pub use integrate::{Dp45, Dp45Options, IntegrateError, Jacobian, Rodas, Stats, Stepper};
pub use law::{
    LoopController, LoopGradient, LoopRow, Real, Sampled, SampledStateless, Stateful,
    StatefulController, Static, MAX_CONTROLLER_STATES,
};
pub use reference::{quintic, Scan, Setpoint, SetpointError};
pub use sim::{
    initial_loop, initial_state, inside_barrier, simulate, simulate_loop, BarrierPolicy,
    Integrator, Metrics, Mode, NoObserver, Observer, Range, Sample, SampledMethod, SimError,
    SimOptions, SimResult, Start, StopReason,
};
pub use traits::{ControlGradient, ControlOutput, Controller, Plant, PlantJacobian, Reference};
