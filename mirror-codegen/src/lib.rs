//! Device specs, design derivation, checks, module emission and the build.rs Builder.
#![deny(missing_docs)]

pub mod actuator;
pub mod builder;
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
pub mod spec;
pub mod statics;
pub mod strict_feedback;
pub mod write;

pub use builder::{write_if_changed, BuildError, Builder};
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
