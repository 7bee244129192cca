//! Device specs, design derivation, checks, module emission and the build.rs Builder.
