//! A design run in the evaluator: the same programs that are emitted as Rust, interpreted,
//! behind the runtime's `Plant` and `Controller` traits. This is how a TOML file is
//! simulated without compiling anything.

use std::cell::RefCell;

use mirror_runtime::{ControlOutput, Controller, Plant};
use mirror_symbolic::Evaluator;

use crate::design::Design;

/// Evaluators for a design's plant, controller and γ family.
pub struct InterpretedDevice {
    plant: RefCell<Evaluator>,
    controller: RefCell<Evaluator>,
    family: RefCell<Evaluator>,
    lyapunov: RefCell<Evaluator>,
    kappa: [f64; 3],
    v_bias: f64,
}

impl InterpretedDevice {
    /// Prepares the evaluators of `design` (allocation happens here, not per call).
    pub fn new(design: &Design) -> Self {
        InterpretedDevice {
            plant: RefCell::new(Evaluator::new(&design.plant)),
            controller: RefCell::new(Evaluator::new(&design.controller)),
            family: RefCell::new(Evaluator::new(&design.family)),
            lyapunov: RefCell::new(Evaluator::new(&design.lyapunov)),
            kappa: design.params.kappa,
            v_bias: design.params.v_bias,
        }
    }

    /// [γ, γ′, γ″, γ‴] at θ.
    pub fn gamma_family(&self, theta: f64) -> [f64; 4] {
        let mut out = [0.0; 4];
        self.family.borrow_mut().eval(&[theta], &mut out);
        out
    }

    /// The barrier Lyapunov function V of (20).
    pub fn lyapunov(&self, x: &[f64; 3], yd: &[f64; 4]) -> f64 {
        let mut out = [0.0; 1];
        self.lyapunov
            .borrow_mut()
            .eval(&[x[0], x[1], x[2], yd[0], yd[1], yd[2], yd[3]], &mut out);
        out[0]
    }
}

impl Plant for InterpretedDevice {
    fn rhs(&self, x: &[f64; 3], v_sp: f64) -> [f64; 3] {
        let mut out = [0.0; 3];
        self.plant
            .borrow_mut()
            .eval(&[x[0], x[1], x[2], v_sp], &mut out);
        out
    }

    fn bias(&self) -> f64 {
        self.v_bias
    }
}

impl Controller for InterpretedDevice {
    fn control(&self, x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        let mut out = [0.0; 5];
        self.controller
            .borrow_mut()
            .eval(&[x[0], x[1], x[2], yd[0], yd[1], yd[2], yd[3]], &mut out);
        ControlOutput {
            u: out[0],
            z: [out[1], out[2], out[3]],
            alpha2: out[4],
        }
    }

    fn kappa(&self) -> [f64; 3] {
        self.kappa
    }
}
