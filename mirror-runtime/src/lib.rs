//! Runtime for generated micro-mirror controllers.
//!
//! `no_std` and allocation-free by default: the traits that generated code implements,
//! reference trajectories, integrators and the closed-loop simulation core. The `std`
//! feature adds traces (CSV/JSON) and SVG plots.
//!
//! Generated device modules implement [`Plant`] and [`Controller`]; so can anything else. A
//! damped torsional plant driven through a first-order amplifier, held at 10 mrad by a
//! feed-forward controller, run in closed loop:
//!
//! ```
//! use mirror_runtime::{
//!     simulate, ControlOutput, Controller, NoObserver, Plant, Setpoint, SimOptions, Start,
//!     StopReason,
//! };
//!
//! /// θ̈ = −k θ − b θ̇ + a (V_ap − V_B), V̇_ap = (V_sp − V_ap) / τ.
//! struct Toy;
//! const K: f64 = 1e4; // ω_n = 100 rad/s
//! const B: f64 = 140.0; // ζ = 0.7
//! const A: f64 = 100.0;
//! const TAU: f64 = 1e-3;
//! const V_B: f64 = 10.0;
//!
//! impl Plant for Toy {
//!     fn rhs(&self, x: &[f64; 3], v_sp: f64) -> [f64; 3] {
//!         [x[1], -K * x[0] - B * x[1] + A * (x[2] - V_B), (v_sp - x[2]) / TAU]
//!     }
//!     fn bias(&self) -> f64 {
//!         V_B
//!     }
//! }
//!
//! impl Controller for Toy {
//!     fn control(&self, x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
//!         let u = K * yd[0] / A; // the static command for θ = y_d
//!         ControlOutput { u, z: [x[0] - yd[0], x[1] - yd[1], 0.0], alpha2: (V_B + u).powi(2) }
//!     }
//!     fn kappa(&self) -> [f64; 3] {
//!         [1.0, 1e3, 1e6]
//!     }
//! }
//!
//! let mut opts = SimOptions::new(0.2);
//! opts.start = Start::State([0.0, 0.0, V_B]);
//! let run = simulate(&Toy, &Toy, &Setpoint::<1>::new(0.01), &opts, &mut NoObserver).unwrap();
//! assert_eq!(run.stop_reason, StopReason::Completed);
//! assert!((run.x_final[0] - 0.01).abs() < 1e-6, "θ(0.2 s) = {}", run.x_final[0]);
//! ```
#![cfg_attr(not(any(feature = "std", test)), no_std)]
#![deny(missing_docs)]
#![warn(clippy::too_many_lines)]

/// Re-export of `libm`, the math that generated `no_std` code calls.
pub use libm;
/// Re-export of `nalgebra`, whose statically sized `SMatrix`/`SVector` the runtime and
/// generated code use for states, gains and the integrators' linear algebra.
pub use nalgebra;

pub mod integrate;
pub mod law;
pub mod reference;
pub mod sim;
pub mod traits;

#[cfg(feature = "std")]
pub mod plot;
#[cfg(feature = "std")]
pub mod trace;

pub use integrate::{
    Dp45, Dp45Options, IntegrateError, Jacobian, Rodas, RodasMethod, Stats, Stepper,
};
pub use law::{
    gradient_len, LoopController, LoopGradient, LoopRow, Real, Sampled, SampledStateless, Stateful,
    StatefulController, Static, MAX_CONTROLLER_STATES,
};
pub use reference::{blend9, Scan, Setpoint, SetpointError};
pub use sim::{
    initial_loop, initial_state, inside_barrier, simulate, simulate_loop, BarrierPolicy,
    Integrator, Metrics, Mode, NoObserver, Observer, Range, Sample, SampledMethod, SimError,
    SimOptions, SimResult, Start, StopReason,
};
pub use traits::{ControlGradient, ControlOutput, Controller, Plant, PlantJacobian, Reference};
