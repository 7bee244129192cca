//! Device specs, design derivation, checks, module emission and the build.rs Builder.
#![deny(missing_docs)]

pub mod design;
pub mod interp;
pub mod spec;

pub use spec::{
    builtin_devices, load_spec, parse_spec, DeviceSpec, ExprSource, SpecError, SpecLoadError,
};
pub use design::{derive, derive_with, Design, DesignError};
pub use interp::InterpretedDevice;
