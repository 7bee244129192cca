//! mirror: backstepping–barrier controllers for electrostatic torsional micro-mirrors.
pub mod analyze;
pub mod bench;
pub mod builtin;
pub mod limits;
pub mod paper;
pub mod robust;
pub mod tune;

pub use mirror_codegen as codegen;
pub use mirror_runtime as runtime;
pub use mirror_symbolic as symbolic;
