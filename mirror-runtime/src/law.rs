//! Controllers with internal states, and the sampled-data form that firmware runs.
//!
//! A [`StatefulController`] has an internal state x_c of its own dimension (an estimate, an
//! observer state; none for the paper's law), reads only the plant states it declares, and
//! names its outputs (`"u"` first, then the monitored signals), so that callers address
//! signals by name rather than by position. Its continuous form is
//! `outputs(x_c, y, y_d)` and `ẋ_c = state_derivative(x_c, y, y_d)`.
//!
//! [`Sampled`] is the form a firmware loop calls once per sample: `step(y, y_d, dt)` returns
//! u (held over the sample, zero-order hold) and advances x_c by one RK4 step of `dt` with
//! y and y_d held. It is `no_std`, allocation-free and works in f32 and f64; its dimensions
//! are const generics, checked against the law's associated consts at compile time.
//!
//! Every stateless [`Controller`] (the generated `Device` of every law so far) is a
//! `StatefulController` with no internal state that measures θ, ω and V_ap.

use core::ops::{Add, Div, Mul, Sub};

use crate::traits::{ControlOutput, Controller};

/// The arithmetic a sampled controller's state update needs: f32 and f64.
pub trait Real:
    Copy
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
{
    /// 0.
    const ZERO: Self;
    /// 2.
    const TWO: Self;
    /// 6.
    const SIX: Self;
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const TWO: Self = 2.0;
    const SIX: Self = 6.0;
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const TWO: Self = 2.0;
    const SIX: Self = 6.0;
}

/// A control law with internal states, a declared measurement and named outputs.
pub trait StatefulController<T: Real = f64> {
    /// Dimension of the internal state x_c.
    const STATES: usize;
    /// The plant states it measures, as indices into `[θ, ω, V_ap]`.
    const MEASURED: &'static [usize];
    /// Names of its outputs: `"u"` (V) first, then the monitored signals.
    const OUTPUTS: &'static [&'static str];

    /// The outputs for internal state `xc`, measurement `y` (in `MEASURED` order) and
    /// reference `yd = [y_d, ẏ_d, ÿ_d, y_d‴]`, written into `out` (`OUTPUTS` order).
    fn outputs(&self, xc: &[T], y: &[T], yd: &[T; 4], out: &mut [T]);

    /// ẋ_c for the same arguments, written into `dxc` (nothing when `STATES` is 0).
    fn state_derivative(&self, xc: &[T], y: &[T], yd: &[T; 4], dxc: &mut [T]);

    /// Advances `xc` by one classical RK4 step of `dt` with `y` and `yd` held, the update
    /// [`Sampled::step`] makes once per sample. The default evaluates
    /// [`StatefulController::state_derivative`] four times; generated laws override it with
    /// one fused program in which everything that depends only on the held measurement
    /// (γ(θ) and its derivatives, the torque model) is computed once.
    fn advance(&self, xc: &mut [T], y: &[T], yd: &[T; 4], dt: T) {
        rk4_advance(xc, dt, |x, d| self.state_derivative(x, y, yd, d));
    }

    /// One sample: the outputs at `xc` into `out`, then `xc` advanced by
    /// [`StatefulController::advance`]. Generated laws override it with one program for
    /// both, so that γ(θ) of the measurement is evaluated once per sample.
    fn sample(&self, xc: &mut [T], y: &[T], yd: &[T; 4], dt: T, out: &mut [T]) {
        self.outputs(xc, y, yd, out);
        if Self::STATES > 0 {
            self.advance(xc, y, yd, dt);
        }
    }

    /// The index of output `name` in `OUTPUTS`.
    fn output_index(name: &str) -> Option<usize>
    where
        Self: Sized,
    {
        Self::OUTPUTS.iter().position(|n| *n == name)
    }
}

/// The outputs of every stateless law: u, the errors z1, z2, z3 and the v_ap target.
pub const STATELESS_OUTPUTS: [&str; 5] = ["u", "z1", "z2", "z3", "alpha2"];

impl<T: Real, C: Controller<T>> StatefulController<T> for C {
    const STATES: usize = 0;
    const MEASURED: &'static [usize] = &[0, 1, 2];
    const OUTPUTS: &'static [&'static str] = &STATELESS_OUTPUTS;

    fn outputs(&self, _xc: &[T], y: &[T], yd: &[T; 4], out: &mut [T]) {
        let o = self.control(&[y[0], y[1], y[2]], yd);
        out[0] = o.u;
        out[1..4].copy_from_slice(&o.z);
        out[4] = o.alpha2;
    }

    fn state_derivative(&self, _xc: &[T], _y: &[T], _yd: &[T; 4], _dxc: &mut [T]) {}
}

/// One classical RK4 step of `dt` of `x` under `f(x, dx)` (x at most
/// [`MAX_CONTROLLER_STATES`] long), in place.
pub fn rk4_advance<T: Real>(x: &mut [T], dt: T, mut f: impl FnMut(&[T], &mut [T])) {
    let n = x.len();
    assert!(
        n <= MAX_CONTROLLER_STATES,
        "at most MAX_CONTROLLER_STATES states"
    );
    let mut k = [[T::ZERO; MAX_CONTROLLER_STATES]; 4];
    let mut tmp = [T::ZERO; MAX_CONTROLLER_STATES];
    let half = dt / T::TWO;
    for s in 0..4 {
        let h = match s {
            0 => T::ZERO,
            3 => dt,
            _ => half,
        };
        for i in 0..n {
            tmp[i] = if s == 0 { x[i] } else { x[i] + h * k[s - 1][i] };
        }
        let (tmp, ks) = (&tmp[..n], &mut k[s][..n]);
        f(tmp, ks);
    }
    for i in 0..n {
        x[i] = x[i] + dt / T::SIX * (k[0][i] + T::TWO * k[1][i] + T::TWO * k[2][i] + k[3][i]);
    }
}

/// The most internal states a controller may have in [`simulate_loop`](crate::sim::simulate_loop)
/// (the closed loop's state is `[θ, ω, V_ap, x_c]`, at most 3 + this long).
pub const MAX_CONTROLLER_STATES: usize = 8;

/// A controller as the simulator runs it, with the dimension of its internal state known at
/// run time (an interpreted law, or a compiled [`StatefulController`] through [`Stateful`]).
///
/// The simulator knows the whole plant state and passes it; the controller reads what it
/// measures. `control` returns u and the signals the simulator monitors: the errors z_i
/// against the barrier bounds and α2.
pub trait LoopController {
    /// Dimension of x_c (at most [`MAX_CONTROLLER_STATES`]).
    fn states(&self) -> usize {
        0
    }
    /// The name of internal state `i` (as trace columns name it).
    fn state_name(&self, _i: usize) -> &str {
        ""
    }
    /// x_c(0), written into `xc` (`states()` long).
    fn initial_state(&self, _xc: &mut [f64]) {}
    /// A typical magnitude of internal state `i` (its absolute integration tolerance scales
    /// with it).
    fn state_scale(&self, _i: usize) -> f64 {
        1.0
    }
    /// u and the monitored signals at internal state `xc`, plant state `x` and reference
    /// `yd = [y_d, ẏ_d, ÿ_d, y_d‴]`.
    fn control(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput;
    /// ẋ_c for the same arguments, written into `dxc` (nothing when there is no state).
    fn state_derivative(&self, _xc: &[f64], _x: &[f64; 3], _yd: &[f64; 4], _dxc: &mut [f64]) {}
    /// The barrier bounds `[κ1, κ2, κ3]` the monitored z_i are checked against.
    fn kappa(&self) -> [f64; 3];
}

/// A stateless [`Controller`] as a [`LoopController`].
#[derive(Clone, Copy, Debug)]
pub struct Static<'a, C: ?Sized>(pub &'a C);

impl<C: Controller + ?Sized> LoopController for Static<'_, C> {
    fn control(&self, _xc: &[f64], x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        self.0.control(x, yd)
    }

    fn kappa(&self) -> [f64; 3] {
        self.0.kappa()
    }
}

/// A compiled [`StatefulController`] whose outputs are `u, z1, z2, z3, alpha2` (every
/// generated law), as a [`LoopController`], with its initial state and barrier bounds.
#[derive(Clone, Debug)]
pub struct Stateful<'a, C, const NC: usize> {
    /// The law.
    pub law: &'a C,
    /// x_c(0).
    pub initial: [f64; NC],
    /// Typical magnitudes of x_c.
    pub scale: [f64; NC],
    /// Names of x_c.
    pub names: [&'static str; NC],
    /// The barrier bounds.
    pub kappa: [f64; 3],
}

impl<C: StatefulController<f64>, const NC: usize> LoopController for Stateful<'_, C, NC> {
    fn states(&self) -> usize {
        NC
    }
    fn state_name(&self, i: usize) -> &str {
        self.names[i]
    }
    fn initial_state(&self, xc: &mut [f64]) {
        xc.copy_from_slice(&self.initial);
    }
    fn state_scale(&self, i: usize) -> f64 {
        self.scale[i]
    }
    fn control(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        let mut y = [0.0; 3];
        for (k, &i) in C::MEASURED.iter().enumerate() {
            y[k] = x[i];
        }
        let mut out = [0.0; 8];
        self.law.outputs(
            xc,
            &y[..C::MEASURED.len()],
            yd,
            &mut out[..C::OUTPUTS.len()],
        );
        ControlOutput {
            u: out[0],
            z: [out[1], out[2], out[3]],
            alpha2: out[4],
        }
    }
    fn state_derivative(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4], dxc: &mut [f64]) {
        let mut y = [0.0; 3];
        for (k, &i) in C::MEASURED.iter().enumerate() {
            y[k] = x[i];
        }
        self.law
            .state_derivative(xc, &y[..C::MEASURED.len()], yd, dxc);
    }
    fn kappa(&self) -> [f64; 3] {
        self.kappa
    }
}

/// A law in sampled-data form: `NC` internal states, `NY` measured states, `NO` outputs.
#[derive(Clone, Debug)]
pub struct Sampled<C, T, const NC: usize, const NY: usize, const NO: usize> {
    law: C,
    xc: [T; NC],
    out: [T; NO],
}

/// A stateless law (measuring θ, ω, V_ap; five outputs) in sampled-data form.
pub type SampledStateless<C, T = f64> = Sampled<C, T, 0, 3, 5>;

impl<C, T, const NC: usize, const NY: usize, const NO: usize> Sampled<C, T, NC, NY, NO>
where
    T: Real,
    C: StatefulController<T>,
{
    /// The law with internal state `xc0`; the dimensions must be the law's (checked at
    /// compile time).
    pub fn new(law: C, xc0: [T; NC]) -> Self {
        const {
            assert!(NC == C::STATES, "NC must be the law's STATES");
            assert!(
                NY == C::MEASURED.len(),
                "NY must be the number of measured states"
            );
            assert!(NO == C::OUTPUTS.len(), "NO must be the number of outputs");
        }
        Sampled {
            law,
            xc: xc0,
            out: [T::ZERO; NO],
        }
    }

    /// One sample: the outputs at the current state (u is returned and held for `dt`), then
    /// x_c advanced by one RK4 step of `dt` with `y` and `yd` held.
    pub fn step(&mut self, y: &[T; NY], yd: &[T; 4], dt: T) -> T {
        self.law.sample(&mut self.xc, y, yd, dt, &mut self.out);
        self.out[0]
    }

    /// The output called `name` at the last step (`None` for an unknown name).
    pub fn signal(&self, name: &str) -> Option<T> {
        C::output_index(name).map(|i| self.out[i])
    }

    /// The outputs at the last step, in the law's `OUTPUTS` order.
    pub fn outputs(&self) -> &[T; NO] {
        &self.out
    }

    /// The internal state.
    pub fn state(&self) -> &[T; NC] {
        &self.xc
    }

    /// The law.
    pub fn law(&self) -> &C {
        &self.law
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// u = kp·e + ki·∫e with e = y_d − θ: one internal state, measuring θ only.
    struct Pi {
        kp: f64,
        ki: f64,
    }

    impl StatefulController<f64> for Pi {
        const STATES: usize = 1;
        const MEASURED: &'static [usize] = &[0];
        const OUTPUTS: &'static [&'static str] = &["u", "error"];

        fn outputs(&self, xc: &[f64], y: &[f64], yd: &[f64; 4], out: &mut [f64]) {
            let e = yd[0] - y[0];
            out[0] = self.kp * e + self.ki * xc[0];
            out[1] = e;
        }

        fn state_derivative(&self, _xc: &[f64], y: &[f64], yd: &[f64; 4], dxc: &mut [f64]) {
            dxc[0] = yd[0] - y[0];
        }
    }

    #[test]
    fn the_internal_state_integrates_and_signals_are_found_by_name() {
        let mut c = Sampled::<Pi, f64, 1, 1, 2>::new(Pi { kp: 2.0, ki: 10.0 }, [0.0]);
        let yd = [1.0, 0.0, 0.0, 0.0];
        let dt = 1e-3;
        for k in 0..100 {
            let u = c.step(&[0.25], &yd, dt);
            // Before the step the integral holds k samples of the constant error 0.75.
            let want = 2.0 * 0.75 + 10.0 * 0.75 * dt * k as f64;
            assert!((u - want).abs() < 1e-12, "step {k}: u = {u}, want {want}");
        }
        assert!((c.state()[0] - 0.075).abs() < 1e-12);
        assert_eq!(c.signal("error"), Some(0.75));
        assert_eq!(c.signal("nope"), None);
        assert_eq!(Pi::output_index("u"), Some(0));
    }

    struct Fixed;

    impl Controller<f32> for Fixed {
        fn control(&self, x: &[f32; 3], yd: &[f32; 4]) -> ControlOutput<f32> {
            ControlOutput {
                u: yd[0] - x[0],
                z: [x[0], x[1], x[2]],
                alpha2: 4.0,
            }
        }

        fn kappa(&self) -> [f32; 3] {
            [1.0; 3]
        }
    }

    #[test]
    fn a_stateless_controller_is_a_stateful_one_in_f32() {
        let mut c = SampledStateless::<Fixed, f32>::new(Fixed, []);
        let u = c.step(&[0.5, 2.0, 3.0], &[1.5, 0.0, 0.0, 0.0], 1e-5);
        assert_eq!(u, 1.0);
        assert_eq!(c.signal("z2"), Some(2.0));
        assert_eq!(c.signal("alpha2"), Some(4.0));
        assert_eq!(<Fixed as StatefulController<f32>>::MEASURED, &[0, 1, 2]);
    }
}
