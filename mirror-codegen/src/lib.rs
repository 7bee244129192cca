//! Device specs, design derivation, checks, module emission and the build.rs Builder.
#![deny(missing_docs)]

pub mod spec;

pub use spec::{load_spec, parse_spec, DeviceSpec, ExprSource, SpecError, SpecLoadError};
