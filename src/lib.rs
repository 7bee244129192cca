//! mirror: backstepping–barrier controllers for electrostatic torsional micro-mirrors.
pub use mirror_codegen as codegen;
pub use mirror_runtime as runtime;
pub use mirror_symbolic as symbolic;
