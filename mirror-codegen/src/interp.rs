//! A design run in the evaluator: the same programs that are emitted as Rust, interpreted,
//! behind the runtime's `Plant` and `Controller` traits. This is how a TOML file is
//! simulated without compiling anything.

use std::cell::RefCell;

use mirror_runtime::{ControlOutput, Controller, LoopController, Plant};
use mirror_symbolic::Evaluator;

use crate::design::{consistent_inputs, ControllerState, Design};

/// Evaluators for a design's plant, controller and γ family.
pub struct InterpretedDevice {
    plant: RefCell<Evaluator>,
    controller: RefCell<Evaluator>,
    family: RefCell<Evaluator>,
    lyapunov: RefCell<Evaluator>,
    kappa: [f64; 3],
    v_bias: f64,
    measured: [bool; 3],
    states: Vec<ControllerState>,
    state_derivative: Option<RefCell<Evaluator>>,
    monitor: Option<RefCell<Evaluator>>,
    inputs: RefCell<Vec<f64>>,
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
            measured: design.measured,
            states: design.controller_states.clone(),
            state_derivative: design
                .controller_state
                .as_ref()
                .map(|p| RefCell::new(Evaluator::new(p))),
            monitor: design
                .monitor
                .as_ref()
                .map(|p| RefCell::new(Evaluator::new(p))),
            inputs: RefCell::new(Vec::with_capacity(16)),
        }
    }

    /// The controller's inputs for internal state `xc`: measured states, reference, x_c.
    fn fill(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4]) -> std::cell::RefMut<'_, Vec<f64>> {
        let mut b = self.inputs.borrow_mut();
        b.clear();
        b.extend(
            x.iter()
                .zip(self.measured)
                .filter_map(|(v, m)| m.then_some(*v)),
        );
        b.extend_from_slice(yd);
        b.extend_from_slice(xc);
        b
    }

    /// [γ, γ′, γ″, γ‴] at θ.
    pub fn gamma_family(&self, theta: f64) -> [f64; 4] {
        let mut out = [0.0; 4];
        self.family.borrow_mut().eval(&[theta], &mut out);
        out
    }

    /// The barrier Lyapunov function V of (20) (with consistent estimates, for a law with
    /// internal states; [`InterpretedDevice::lyapunov_at`] takes them).
    pub fn lyapunov(&self, x: &[f64; 3], yd: &[f64; 4]) -> f64 {
        let mut b = Vec::new();
        consistent_inputs([true; 3], &self.states, x, yd, &mut b);
        let mut out = [0.0; 1];
        self.lyapunov.borrow_mut().eval(&b, &mut out);
        out[0]
    }

    /// V at plant state `x` and controller state `xc`.
    pub fn lyapunov_at(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4]) -> f64 {
        let mut b = x.to_vec();
        b.extend_from_slice(yd);
        b.extend_from_slice(xc);
        let mut out = [0.0; 1];
        self.lyapunov.borrow_mut().eval(&b, &mut out);
        out[0]
    }

    /// The controller's internal states.
    pub fn controller_states(&self) -> &[ControllerState] {
        &self.states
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

/// The law with every estimate consistent with the state (θ̂ = θ, ω̂ = ω, d̂ = 0, other
/// internal states at their initial values); the law itself for a static one.
impl Controller for InterpretedDevice {
    fn control(&self, x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        if self.states.is_empty() {
            return LoopController::control(self, &[], x, yd);
        }
        let mut b = Vec::new();
        consistent_inputs(self.measured, &self.states, x, yd, &mut b);
        let xc = b.split_off(b.len() - self.states.len());
        LoopController::control(self, &xc, x, yd)
    }

    fn kappa(&self) -> [f64; 3] {
        self.kappa
    }
}

impl LoopController for InterpretedDevice {
    fn states(&self) -> usize {
        self.states.len()
    }

    fn state_name(&self, i: usize) -> &str {
        &self.states[i].name
    }

    fn initial_state(&self, xc: &mut [f64]) {
        for (v, s) in xc.iter_mut().zip(&self.states) {
            *v = s.initial;
        }
    }

    fn state_scale(&self, i: usize) -> f64 {
        self.states[i].scale
    }

    fn control(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        let mut out = [0.0; 5];
        {
            let b = self.fill(xc, x, yd);
            self.controller.borrow_mut().eval(&b, &mut out);
        }
        if let Some(m) = &self.monitor {
            let mut b = x.to_vec();
            b.extend_from_slice(yd);
            b.extend_from_slice(xc);
            let mut mo = [0.0; 4];
            m.borrow_mut().eval(&b, &mut mo);
            out[1..].copy_from_slice(&mo);
        }
        ControlOutput {
            u: out[0],
            z: [out[1], out[2], out[3]],
            alpha2: out[4],
        }
    }

    fn state_derivative(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4], dxc: &mut [f64]) {
        if let Some(p) = &self.state_derivative {
            let b = self.fill(xc, x, yd);
            p.borrow_mut().eval(&b, dxc);
        }
    }

    fn kappa(&self) -> [f64; 3] {
        self.kappa
    }
}
