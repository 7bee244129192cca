//! A design run in the evaluator: the same programs that are emitted as Rust, interpreted,
//! behind the runtime's `Plant` and `Controller` traits. This is how a TOML file is
//! simulated without compiling anything.

use std::cell::RefCell;

use mirror_runtime::{
    ControlGradient, ControlOutput, Controller, LoopController, LoopGradient, Plant, PlantJacobian,
};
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
    plant_jacobian: Option<RefCell<Evaluator>>,
    law_gradient: Option<RefCell<Evaluator>>,
    inputs: RefCell<Vec<f64>>,
    outputs: RefCell<Vec<f64>>,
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
            plant_jacobian: design
                .derivatives
                .plant
                .as_ref()
                .map(|p| RefCell::new(Evaluator::new(p))),
            law_gradient: design
                .derivatives
                .law
                .as_ref()
                .map(|p| RefCell::new(Evaluator::new(p))),
            inputs: RefCell::new(Vec::with_capacity(16)),
            outputs: RefCell::new(Vec::with_capacity(64)),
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

    fn jacobian(&self, x: &[f64; 3], v_sp: f64) -> Option<PlantJacobian> {
        let p = self.plant_jacobian.as_ref()?;
        let mut out = [0.0; 12];
        p.borrow_mut().eval(&[x[0], x[1], x[2], v_sp], &mut out);
        let mut j = [[0.0; 4]; 3];
        for (i, row) in j.iter_mut().enumerate() {
            row.copy_from_slice(&out[4 * i..4 * i + 4]);
        }
        Some(j)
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

    /// The exact gradient of a law without internal states (`None` for one with them: the
    /// consistent estimates would need their own chain rule).
    fn gradient(&self, x: &[f64; 3], yd: &[f64; 4]) -> Option<ControlGradient> {
        if !self.states.is_empty() {
            return None;
        }
        let mut g = LoopGradient::default();
        LoopController::gradient(self, &[], x, yd, &mut g).then_some(ControlGradient {
            u: g.u,
            du_dx: g.du.dx,
            du_dyd: g.du.dyd,
        })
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

    fn gradient(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4], out: &mut LoopGradient) -> bool {
        let Some(p) = &self.law_gradient else {
            return false;
        };
        let b = self.fill(xc, x, yd);
        let n = b.len();
        let mut o = self.outputs.borrow_mut();
        o.resize(1 + (1 + xc.len()) * n, 0.0);
        p.borrow_mut().eval(&b, &mut o);
        out.u = o[0];
        // The inputs: the measured states in θ, ω, V_ap order, y_d…y_d‴, x_c.
        let nm = self.measured.iter().filter(|m| **m).count();
        for r in 0..=xc.len() {
            let row = &o[1 + r * n..1 + (r + 1) * n];
            let dst = if r == 0 {
                &mut out.du
            } else {
                &mut out.dxc[r - 1]
            };
            *dst = Default::default();
            for (k, i) in (0..3).filter(|&i| self.measured[i]).enumerate() {
                dst.dx[i] = row[k];
            }
            dst.dyd.copy_from_slice(&row[nm..nm + 4]);
            dst.dxc[..xc.len()].copy_from_slice(&row[nm + 4..]);
        }
        true
    }

    fn kappa(&self) -> [f64; 3] {
        self.kappa
    }
}
