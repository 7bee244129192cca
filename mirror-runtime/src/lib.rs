//! Runtime for generated micro-mirror controllers.
//!
//! `no_std` and allocation-free by default: the traits that generated code implements,
//! reference trajectories, integrators and the closed-loop simulation core. The `std`
//! feature adds traces (CSV/JSON) and SVG plots.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

pub mod traits;

pub use traits::{ControlOutput, Controller, Plant, Reference};
