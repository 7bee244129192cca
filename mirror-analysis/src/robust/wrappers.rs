//! Wrappers around the nominal design: measurement noise and the amplifier limit.

use mirror_runtime::{ControlOutput, LoopController, Plant};

use super::random::Rng;

/// The nominal controller fed with noisy measurements of θ, ω and V_ap.
///
/// `u` is computed from `x + σ·N(0, 1)` (fresh draws at every call); `z` and `α2` are those of
/// the true state, so the simulator's monitors see the real errors. In sampled mode only the
/// call at each sampling instant sets the held u.
pub struct NoisyController<'a, C> {
    inner: &'a C,
    sigma: [f64; 3],
    rng: std::cell::RefCell<Rng>,
}

impl<'a, C: LoopController> NoisyController<'a, C> {
    /// Wraps `inner` with noise of standard deviations `sigma` = (θ rad, ω rad/s, V_ap V).
    pub fn new(inner: &'a C, sigma: [f64; 3], seed: u64) -> Self {
        NoisyController {
            inner,
            sigma,
            rng: std::cell::RefCell::new(Rng::new(seed)),
        }
    }
}

impl<C: LoopController> NoisyController<'_, C> {
    /// `x` plus fresh noise draws.
    fn measure(&self, x: &[f64; 3]) -> [f64; 3] {
        let mut rng = self.rng.borrow_mut();
        let mut xm = *x;
        for (xi, s) in xm.iter_mut().zip(self.sigma) {
            if s != 0.0 {
                *xi += s * rng.gauss();
            }
        }
        xm
    }
}

/// The controller's internal states (an observer, estimates) are driven by the noisy
/// measurement too, with fresh draws at every call.
impl<C: LoopController> LoopController for NoisyController<'_, C> {
    fn states(&self) -> usize {
        self.inner.states()
    }

    fn state_name(&self, i: usize) -> &str {
        self.inner.state_name(i)
    }

    fn initial_state(&self, xc: &mut [f64]) {
        self.inner.initial_state(xc)
    }

    fn state_scale(&self, i: usize) -> f64 {
        self.inner.state_scale(i)
    }

    fn control(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        let truth = self.inner.control(xc, x, yd);
        if self.sigma.iter().all(|s| *s == 0.0) {
            return truth;
        }
        let measured = self.inner.control(xc, &self.measure(x), yd);
        ControlOutput {
            u: measured.u,
            z: truth.z,
            alpha2: truth.alpha2,
        }
    }

    fn state_derivative(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4], dxc: &mut [f64]) {
        if self.sigma.iter().all(|s| *s == 0.0) {
            return self.inner.state_derivative(xc, x, yd, dxc);
        }
        self.inner.state_derivative(xc, &self.measure(x), yd, dxc)
    }

    fn kappa(&self) -> [f64; 3] {
        self.inner.kappa()
    }
}

/// A plant behind an amplifier whose output is limited to |V_sp| ≤ V_max.
pub struct SaturatedPlant<'a, P> {
    inner: &'a P,
    vmax: f64,
}

impl<'a, P: Plant> SaturatedPlant<'a, P> {
    /// Wraps `inner`; `vmax = ∞` disables the limit.
    pub fn new(inner: &'a P, vmax: f64) -> Self {
        SaturatedPlant { inner, vmax }
    }
}

impl<P: Plant> Plant for SaturatedPlant<'_, P> {
    fn rhs(&self, x: &[f64; 3], v_sp: f64) -> [f64; 3] {
        // NaN passes through (clamp keeps it), so a broken control still stops the run.
        self.inner.rhs(x, v_sp.clamp(-self.vmax, self.vmax))
    }

    fn bias(&self) -> f64 {
        self.inner.bias()
    }
}
