//! Wrappers around the nominal design: measurement noise and the amplifier limit.

use mirror_runtime::{ControlOutput, Controller, Plant};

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

impl<'a, C: Controller> NoisyController<'a, C> {
    /// Wraps `inner` with noise of standard deviations `sigma` = (θ rad, ω rad/s, V_ap V).
    pub fn new(inner: &'a C, sigma: [f64; 3], seed: u64) -> Self {
        NoisyController {
            inner,
            sigma,
            rng: std::cell::RefCell::new(Rng::new(seed)),
        }
    }
}

impl<C: Controller> Controller for NoisyController<'_, C> {
    fn control(&self, x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        let truth = self.inner.control(x, yd);
        if self.sigma.iter().all(|s| *s == 0.0) {
            return truth;
        }
        let mut rng = self.rng.borrow_mut();
        let mut xm = *x;
        for (xi, s) in xm.iter_mut().zip(self.sigma) {
            if s != 0.0 {
                *xi += s * rng.gauss();
            }
        }
        let measured = self.inner.control(&xm, yd);
        ControlOutput {
            u: measured.u,
            z: truth.z,
            alpha2: truth.alpha2,
        }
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
