//! Device specs, design derivation, checks, module emission and the build.rs Builder.
//!
//! A spec (TOML, here the built-in rectangular mirror of the paper) is parsed, the plant
//! and controller are derived from its γ(θ) and checked, and the result is either run
//! interpreted or emitted as a Rust module (what [`Builder`] writes from a build script):
//!
//! ```
//! use mirror_codegen::{builtin_devices, derive, emit_module, parse_spec};
//! use mirror_codegen::{InterpretedDevice, ModuleOptions};
//! use mirror_runtime::Plant;
//!
//! let (name, toml) = builtin_devices()[0];
//! assert_eq!(name, "rectangular");
//! let design = derive(&parse_spec(toml).expect("a valid spec")).expect("derives");
//! assert!(design.failures().is_empty(), "{:?}", design.failures());
//!
//! // At rest with V_ap = V_B on both electrodes the torques cancel: nothing moves.
//! let device = InterpretedDevice::new(&design);
//! let vb = device.bias();
//! let [dtheta, domega, dvap] = device.rhs(&[0.0, 0.0, vb], vb);
//! assert_eq!(dtheta, 0.0);
//! assert!(domega.abs() < 1e-6 && dvap.abs() < 1e-6, "{domega} {dvap}");
//!
//! let rust = emit_module(&design, &ModuleOptions::default()).expect("emits");
//! assert!(rust.contains("pub mod rectangular") && rust.contains("pub struct Device"));
//!
//! // Errors are located and suggest a fix.
//! let typo = toml.replacen("omega_n", "omegan", 1);
//! let errors = parse_spec(&typo).unwrap_err();
//! assert_eq!(errors[0].key, "mechanics.omegan");
//! assert!(errors[0].message.contains("did you mean `omega_n`?"));
//! ```
#![deny(missing_docs)]
#![warn(clippy::too_many_lines)]

pub mod actuator;
pub mod builder;
pub mod c_module;
pub mod checks;
pub mod design;
pub mod diagnose;
pub mod diagnostic;
pub mod explain;
pub mod interp;
pub mod jacobian;
pub mod law;
pub mod module;
pub mod observer;
pub mod plausible;
pub(crate) mod sampled;
pub mod spec;
pub mod statics;
pub mod strict_feedback;
pub mod write;

pub use builder::{write_if_changed, BuildError, Builder, Lang};
pub use c_module::{c_functions, emit_c_module, CModule};
pub use design::{derive, derive_with, Design, DesignError};
pub use diagnostic::Diagnostic;
pub use explain::explain;
pub use interp::InterpretedDevice;
pub use law::{law, laws, ControlLaw};
pub use module::{derive_for, emit_module, module_tokens, ModuleOptions};
pub use spec::{
    builtin_devices, load_spec, parse_spec, read_spec_file, DeviceSpec, Drive, Electrode,
    ElectrodeShape, ExprSource, SpecError, SpecLoadError, MAX_SPEC_BYTES,
};
pub use write::{write_atomic, WriteError};
