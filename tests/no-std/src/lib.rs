//! CI check that generated device code is `no_std` and allocation-free in both precisions.
//!
//! `build.rs` generates every built-in device (`geometries/*.toml`) with
//! `mirror_codegen::Builder` and `.no_std(true)`, once in f64 ([`f64dev`]) and once in f32
//! ([`f32dev`], series branches re-derived for f32). This crate is `#![no_std]` without
//! `extern crate alloc`, so compiling it proves that neither the generated code nor the
//! parts of `mirror-runtime` it uses (traits, fixed-step RK4) need `std` or an allocator.
//!
//! Both files also hold `hostile_text` (`hostile.toml`), whose description and γ comment
//! carry code blocks that fail when run, control characters and line separators: this crate
//! compiling, and having no doc tests, shows that spec text never becomes code.
#![no_std]
#![deny(missing_docs)]
#![forbid(unsafe_code)]

use mirror_runtime::integrate::rk4_integrate;
use mirror_runtime::{ControlOutput, Controller, Plant};

/// The built-in devices generated in f64 (`devices_f64.rs`).
pub mod f64dev {
    include!(concat!(env!("OUT_DIR"), "/devices_f64.rs"));
}

/// The built-in devices generated in f32 (`devices_f32.rs`).
pub mod f32dev {
    include!(concat!(env!("OUT_DIR"), "/devices_f32.rs"));
}

/// A built-in device, to pick its f64 or f32 module at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Builtin {
    /// `geometries/rectangular.toml` (the paper's device).
    Rectangular,
    /// `geometries/parallel_plate.toml`.
    ParallelPlate,
    /// `geometries/partial_electrode.toml`.
    PartialElectrode,
    /// `geometries/one_sided.toml` (no bias electrode).
    OneSided,
}

/// Every built-in device.
pub const BUILTINS: [Builtin; 4] = [
    Builtin::Rectangular,
    Builtin::ParallelPlate,
    Builtin::PartialElectrode,
    Builtin::OneSided,
];

/// Runs `$e` with `$d` bound to the device's module in `$prec` (`f64dev` or `f32dev`).
macro_rules! on {
    ($b:expr, $prec:ident, $d:ident => $e:expr) => {
        match $b {
            Builtin::Rectangular => {
                use $prec::rectangular as $d;
                $e
            }
            Builtin::ParallelPlate => {
                use $prec::parallel_plate as $d;
                $e
            }
            Builtin::PartialElectrode => {
                use $prec::partial_electrode as $d;
                $e
            }
            Builtin::OneSided => {
                use $prec::one_sided as $d;
                $e
            }
        }
    };
}

/// The constants of a generated module that the checks need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params<T> {
    /// Lower end of the operating range, rad.
    pub theta_min: T,
    /// Upper end of the operating range, rad.
    pub theta_max: T,
    /// Bias voltage V_B, V.
    pub v_b: T,
    /// Gains [c1, c2, c3], 1/s.
    pub gains: [T; 3],
    /// Barrier bounds [κ1, κ2, κ3].
    pub kappa: [T; 3],
    /// Radius of γ's series branch at θ = 0 (0 without one), rad.
    pub series_radius: T,
}

impl Builtin {
    /// The device name (the generated module's name).
    pub fn name(self) -> &'static str {
        match self {
            Builtin::Rectangular => "rectangular",
            Builtin::ParallelPlate => "parallel_plate",
            Builtin::PartialElectrode => "partial_electrode",
            Builtin::OneSided => "one_sided",
        }
    }

    /// The f64 module's constants.
    pub fn params_f64(self) -> Params<f64> {
        on!(self, f64dev, d => Params {
            theta_min: d::THETA_MIN,
            theta_max: d::THETA_MAX,
            v_b: d::V_B,
            gains: d::GAINS,
            kappa: d::KAPPA,
            series_radius: d::SERIES_RADIUS,
        })
    }

    /// The f32 module's constants.
    pub fn params_f32(self) -> Params<f32> {
        on!(self, f32dev, d => Params {
            theta_min: d::THETA_MIN,
            theta_max: d::THETA_MAX,
            v_b: d::V_B,
            gains: d::GAINS,
            kappa: d::KAPPA,
            series_radius: d::SERIES_RADIUS,
        })
    }

    /// γ, γ′, γ″, γ‴ at `theta` in f64.
    pub fn gamma_f64(self, theta: f64) -> [f64; 4] {
        on!(self, f64dev, d => d::gamma_family(theta))
    }

    /// γ, γ′, γ″, γ‴ at `theta` in f32.
    pub fn gamma_f32(self, theta: f32) -> [f32; 4] {
        on!(self, f32dev, d => d::gamma_family(theta))
    }

    /// The f64 controller (u, z, α2) through the runtime's `Controller` trait.
    pub fn control_f64(self, x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput<f64> {
        on!(self, f64dev, d => d::Device.control(x, yd))
    }

    /// The f32 controller (u, z, α2) through the runtime's `Controller` trait.
    pub fn control_f32(self, x: &[f32; 3], yd: &[f32; 4]) -> ControlOutput<f32> {
        on!(self, f32dev, d => d::Device.control(x, yd))
    }

    /// The barrier Lyapunov function V of (20) in f64.
    pub fn lyapunov_f64(self, x: &[f64; 3], yd: &[f64; 4]) -> f64 {
        on!(self, f64dev, d => d::lyapunov(x[0], x[1], x[2], yd[0], yd[1], yd[2], yd[3])[0])
    }

    /// The f64 plant right-hand side for the amplifier command `v_sp`.
    pub fn plant_f64(self, x: &[f64; 3], v_sp: f64) -> [f64; 3] {
        on!(self, f64dev, d => d::Device.rhs(x, v_sp))
    }

    /// A state with z1 = `z1`, z2 = 0 and z3 = 0 for the reference `yd` (f64 controller):
    /// θ = y_d + z1, ω = α1, V_ap = √α2. `None` if α2 ≤ 0 there.
    pub fn state_on_manifold(self, z1: f64, yd: &[f64; 4]) -> Option<[f64; 3]> {
        let theta = yd[0] + z1;
        // z2 = ω − α1, so α1 = −z2 at ω = 0; α2 does not depend on V_ap.
        let alpha1 = -self.control_f64(&[theta, 0.0, 0.0], yd).z[1];
        let a2 = self.control_f64(&[theta, alpha1, 0.0], yd).alpha2;
        (a2 > 0.0 && a2.is_finite()).then(|| [theta, alpha1, libm_sqrt(a2)])
    }

    /// Closed loop: the f64 plant under the f64 controller, the reference held at `yd`,
    /// `steps` fixed RK4 steps of `h` s from `x0` (the runtime's no_std integrator).
    /// `None` if the state became non-finite.
    pub fn hold_f64(self, x0: [f64; 3], yd: [f64; 4], h: f64, steps: u64) -> Option<[f64; 3]> {
        on!(self, f64dev, d => hold(&d::Device, |x| d::Device.control(x, &yd).u, x0, h, steps))
    }

    /// As [`Builtin::hold_f64`], with the f32 controller (the state and reference rounded to
    /// f32 at every RHS evaluation, u widened back) driving the f64 plant.
    pub fn hold_f32(self, x0: [f64; 3], yd: [f64; 4], h: f64, steps: u64) -> Option<[f64; 3]> {
        let yd32 = yd.map(|v| v as f32);
        on!(self, f32dev, d => {
            let ctl = |x: &[f64; 3]| f64::from(d::Device.control(&x.map(|v| v as f32), &yd32).u);
            on!(self, f64dev, p => hold(&p::Device, ctl, x0, h, steps))
        })
    }
}

/// u of the f64 controller of `dev` at the state `x = [θ, ω, V_ap]` and reference `yd`.
pub fn control_f64(dev: Builtin, x: [f64; 3], yd: [f64; 4]) -> f64 {
    dev.control_f64(&x, &yd).u
}

/// u of the f32 controller of `dev` at the state `x = [θ, ω, V_ap]` and reference `yd`.
pub fn control_f32(dev: Builtin, x: [f32; 3], yd: [f32; 4]) -> f32 {
    dev.control_f32(&x, &yd).u
}

/// √x through the runtime's libm (`f64::sqrt` is not in `core`).
fn libm_sqrt(x: f64) -> f64 {
    mirror_runtime::libm::sqrt(x)
}

/// `steps` RK4 steps of `h` of `plant` under the control `u(x)` (V_sp = u + V_B).
fn hold<P: Plant<f64>>(
    plant: &P,
    mut u: impl FnMut(&[f64; 3]) -> f64,
    x0: [f64; 3],
    h: f64,
    steps: u64,
) -> Option<[f64; 3]> {
    let v_b = plant.bias();
    let rhs = |_t: f64, x: &[f64; 3]| plant.rhs(x, u(x) + v_b);
    rk4_integrate(rhs, 0.0, x0, h * steps as f64, steps, |_, _| {})
        .ok()
        .map(|(x, _)| x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_position_at_the_bias_needs_no_control() {
        for dev in BUILTINS {
            if dev.params_f64().theta_min > 0.0 {
                // One-sided: θ = 0 is outside the range (held by V_ap = 0, no drive gain).
                continue;
            }
            let v_b = dev.params_f64().v_b;
            assert!(control_f64(dev, [0.0, 0.0, v_b], [0.0; 4]).abs() < 1e-9);
            let v_b = dev.params_f32().v_b;
            assert!(control_f32(dev, [0.0, 0.0, v_b], [0.0; 4]).abs() < 1e-3);
        }
    }

    /// A few RK4 steps of the closed loop from a state with a tracking error: the barrier
    /// Lyapunov function decreases and the errors stay inside the barrier, with the f64 and
    /// with the f32 controller.
    #[test]
    fn rk4_closed_loop_decreases_the_lyapunov_function() {
        for dev in BUILTINS {
            let p = dev.params_f64();
            let yd = [0.5 * p.theta_max, 0.0, 0.0, 0.0];
            let x0 = dev.state_on_manifold(0.2 * p.kappa[0], &yd).unwrap();
            let v0 = dev.lyapunov_f64(&x0, &yd);
            let (h, steps) = (1e-8, 200);
            for (prec, x) in [
                ("f64", dev.hold_f64(x0, yd, h, steps)),
                ("f32", dev.hold_f32(x0, yd, h, steps)),
            ] {
                let x = x.unwrap();
                let z = dev.control_f64(&x, &yd).z;
                assert!(
                    mirror_runtime::inside_barrier(&z, &p.kappa),
                    "{} {prec}: z = {z:?}",
                    dev.name()
                );
                let v = dev.lyapunov_f64(&x, &yd);
                assert!(v < v0, "{} {prec}: V {v0} -> {v}", dev.name());
                assert!((x[0] - yd[0]).abs() < (x0[0] - yd[0]).abs());
            }
        }
    }
}
