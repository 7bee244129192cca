//! The built-in devices, generated at build time by `mirror_codegen::Builder` from
//! `geometries/*.toml` (see `build.rs`) and compiled into the crate, with their registry:
//! [`DEVICES`] is generated from `mirror_codegen::builtin_devices()`, the one list of
//! built-ins that the CLI, the tests and `build.rs` all use.

use mirror_runtime::{
    ControlGradient, ControlOutput, Controller, LoopController, LoopGradient, Plant, PlantJacobian,
    Static,
};

include!(concat!(env!("OUT_DIR"), "/builtin_devices.rs"));

/// A compiled device: its plant and controller in one object.
pub trait CompiledDevice: Plant + Controller + Sync {}

impl<T: Plant + Controller + Sync> CompiledDevice for T {}

/// One built-in device: its name, its compiled plant and controller, and its γ family.
#[derive(Clone, Copy)]
pub struct Builtin {
    /// The device's name (`device.name`, also its module's name).
    pub name: &'static str,
    /// The compiled plant and controller (the module's `Device`).
    pub device: &'static dyn CompiledDevice,
    /// γ, γ′, γ″, γ‴ through the compiled code.
    pub gamma_family: fn(f64) -> [f64; 4],
}

impl Plant for Builtin {
    fn rhs(&self, x: &[f64; 3], v_sp: f64) -> [f64; 3] {
        self.device.rhs(x, v_sp)
    }

    fn bias(&self) -> f64 {
        self.device.bias()
    }

    fn jacobian(&self, x: &[f64; 3], v_sp: f64) -> Option<PlantJacobian> {
        self.device.jacobian(x, v_sp)
    }
}

impl Controller for Builtin {
    fn control(&self, x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        self.device.control(x, yd)
    }

    fn kappa(&self) -> [f64; 3] {
        self.device.kappa()
    }

    fn gradient(&self, x: &[f64; 3], yd: &[f64; 4]) -> Option<ControlGradient> {
        self.device.gradient(x, yd)
    }
}

impl LoopController for Builtin {
    fn control(&self, _xc: &[f64], x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        self.device.control(x, yd)
    }

    fn kappa(&self) -> [f64; 3] {
        self.device.kappa()
    }

    fn gradient(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4], out: &mut LoopGradient) -> bool {
        LoopController::gradient(&Static(self.device), xc, x, yd, out)
    }
}

include!(concat!(env!("OUT_DIR"), "/builtin_registry.rs"));

/// Names of the built-in devices, the paper's rectangular mirror first.
pub fn names() -> impl Iterator<Item = &'static str> {
    DEVICES.iter().map(|b| b.name)
}

/// The built-in device `name`.
pub fn get(name: &str) -> Option<Builtin> {
    DEVICES.iter().copied().find(|b| b.name == name)
}

/// The TOML source of a built-in device.
pub fn source(name: &str) -> Option<&'static str> {
    mirror_codegen::builtin_devices()
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, s)| *s)
}

/// γ, γ′, γ″, γ‴ of a built-in device, through its compiled code.
pub fn gamma_family(name: &str) -> Option<fn(f64) -> [f64; 4]> {
    get(name).map(|b| b.gamma_family)
}

#[cfg(test)]
mod tests {
    /// `mirror_codegen::builtin_devices()` carries copies of `geometries/*.toml` (a packaged
    /// crate cannot reach outside itself): the two must be the same files, and every file in
    /// `geometries/` must be a built-in.
    #[test]
    fn builtin_sources_are_the_geometries_files() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("geometries");
        let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
            .expect("geometries/")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".toml"))
            .collect();
        on_disk.sort();
        let mut names: Vec<String> = mirror_codegen::builtin_devices()
            .iter()
            .map(|(n, _)| format!("{n}.toml"))
            .collect();
        names.sort();
        assert_eq!(
            on_disk, names,
            "geometries/ and builtin_devices() list different devices"
        );
        for (name, src) in mirror_codegen::builtin_devices() {
            let file = std::fs::read_to_string(dir.join(format!("{name}.toml"))).expect("read");
            assert!(
                file == *src,
                "geometries/{name}.toml differs from mirror-codegen/geometries/{name}.toml; \
                 copy one over the other"
            );
        }
    }
}
