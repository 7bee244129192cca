//! mirror: backstepping–barrier controllers for electrostatic torsional micro-mirrors.
//!
//! The library behind the `mirror` CLI: the built-in devices compiled in ([`builtin`]), and
//! the analyses, paper figures, robustness runs and benchmarks the commands print. The paper's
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
pub mod analyze;
pub mod bench;
pub mod builtin;
pub mod limits;
pub mod linearize;
pub mod paper;
pub mod robust;
pub mod tune;

pub use mirror_codegen as codegen;
pub use mirror_runtime as runtime;
pub use mirror_symbolic as symbolic;
