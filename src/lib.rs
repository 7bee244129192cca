//! mirror: backstepping–barrier controllers for electrostatic torsional micro-mirrors.
//!
//! The library behind the `mirror` CLI: the built-in devices compiled in ([`builtin`]) and
//! the benchmarks ([`mod@bench`]). The analyses the commands print (statics, linearisation,
//! the paper's figures, robustness, tuning) live in the `mirror-analysis` crate, re-exported
//! here under their old paths; a crate of your own depends on `mirror-analysis` for them. The paper's
//! mirror, moved from rest to 0.5° in 1 ms by its generated controller:
//!
//! ```
//! use mirror::runtime::{simulate, NoObserver, SimOptions, Setpoint, StopReason};
//!
//! let rect = mirror::builtin::get("rectangular").expect("a built-in");
//! let target = 0.5f64.to_radians();
//! let mut reference = Setpoint::<4>::new(0.0);
//! reference.move_to(target, 1e-3).unwrap().hold(1e-3).unwrap();
//! let run = simulate(&rect, &rect, &reference, &SimOptions::new(2e-3), &mut NoObserver).unwrap();
//! assert_eq!(run.stop_reason, StopReason::Completed);
//! assert!((run.x_final[0] - target).abs() < 1e-5, "θ(2 ms) = {}", run.x_final[0]);
//! ```
#![warn(clippy::too_many_lines)]
pub mod bench;
pub mod builtin;

pub use mirror_analysis::{analyze, limits, linearize, paper, robust, tune};

pub use mirror_analysis as analysis;

pub use mirror_codegen as codegen;
pub use mirror_runtime as runtime;
pub use mirror_symbolic as symbolic;
