//! Controllers with internal states, and the sampled-data form that firmware runs.
//!
//! A [`StatefulController`] has an internal state x_c of its own dimension (an estimate, an
//! observer state; none for the paper's law), reads only the plant states it declares, and
//! names its outputs (`"u"` first, then the monitored signals), so that callers address
//! signals by name rather than by position. Its continuous form is
//! `outputs(x_c, y, y_d)` and `ẋ_c = state_derivative(x_c, y, y_d)`, with x_c and the
//! measurement y nalgebra's statically sized [`SVector`]s (`no_std`, on the stack).
//!
//! [`Sampled`] is the form a firmware loop calls once per sample: `step(y, y_d, dt)` returns
//! u (held over the sample, zero-order hold) and advances x_c by one RK4 step of `dt` with
//! y and y_d held. It is `no_std`, allocation-free and works in f32 and f64; its dimensions
//! are the const generics of the law's `StatefulController` impl.
//!
//! Every stateless [`Controller`] (the generated `Device` of every law so far) is a
//! `StatefulController<T, 0, 3, 5>`: no internal state, measuring θ, ω and V_ap.
//!
//! ```
//! use mirror_runtime::nalgebra::SVector;
//! use mirror_runtime::{Sampled, StatefulController};
//!
//! /// u = kp·(y_d − θ) + ki·∫(y_d − θ): one internal state, measuring θ only.
//! struct Pi;
//!
//! impl StatefulController<f32, 1, 1, 1> for Pi {
//!     const MEASURED: [usize; 1] = [0];
//!     const OUTPUTS: [&'static str; 1] = ["u"];
//!     fn outputs(&self, xc: &SVector<f32, 1>, y: &SVector<f32, 1>, yd: &[f32; 4]) -> [f32; 1] {
//!         [2.0 * (yd[0] - y[0]) + 10.0 * xc[0]]
//!     }
//!     fn state_derivative(
//!         &self,
//!         _xc: &SVector<f32, 1>,
//!         y: &SVector<f32, 1>,
//!         yd: &[f32; 4],
//!     ) -> SVector<f32, 1> {
//!         SVector::from([yd[0] - y[0]])
//!     }
//! }
//!
//! let mut law = Sampled::new(Pi, SVector::zeros());
//! let u = law.step(&SVector::from([0.25]), &[1.0, 0.0, 0.0, 0.0], 1e-3);
//! assert_eq!(u, 1.5);
//! assert!((law.state()[0] - 0.75e-3).abs() < 1e-9);
//! ```

use nalgebra::{RealField, SVector};

use crate::traits::{ControlOutput, Controller};

/// The partial derivatives of one scalar of a loop controller (u, or one component of ẋ_c).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LoopRow {
    /// With respect to the true plant state (θ, ω, V_ap); 0 for what is not measured.
    pub dx: [f64; 3],
    /// With respect to the reference (y_d, ẏ_d, ÿ_d, y_d‴).
    pub dyd: [f64; 4],
    /// With respect to the internal state x_c (the first `states()` entries).
    pub dxc: [f64; MAX_CONTROLLER_STATES],
}

/// The partial derivatives of a loop controller's u and ẋ_c: what the closed-loop
/// Jacobian needs from the law ([`LoopController::gradient`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LoopGradient {
    /// u itself (V), as [`LoopController::control`] gives it.
    pub u: f64,
    /// ∂u.
    pub du: LoopRow,
    /// ∂ẋ_c,i (the first `states()` rows).
    pub dxc: [LoopRow; MAX_CONTROLLER_STATES],
}

/// The arithmetic a sampled controller's state update needs: f32 and f64, as nalgebra's
/// [`RealField`] (so that states are [`SVector`]s and gains [`SMatrix`](nalgebra::SMatrix)es).
pub trait Real: RealField + Copy {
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

/// A control law with `NC` internal states, `NY` measured plant states and `NO` named
/// outputs, in the scalar type `T`.
///
/// The internal state x_c and the measurement y are nalgebra's statically sized
/// [`SVector`]s; the reference is `yd = [y_d, ẏ_d, ÿ_d, y_d‴]` and the outputs an array in
/// `OUTPUTS` order. The dimensions are the trait's const generics, so a law implements it
/// once (`StatefulController<f64, 3, 2, 5>`) and [`Sampled`] takes them from the impl.
pub trait StatefulController<T: Real, const NC: usize, const NY: usize, const NO: usize> {
    /// The plant states it measures, as indices into `[θ, ω, V_ap]` (y's order).
    const MEASURED: [usize; NY];
    /// Names of its outputs: `"u"` (V) first, then the monitored signals.
    const OUTPUTS: [&'static str; NO];

    /// The outputs (`OUTPUTS` order) for internal state `xc`, measurement `y` and reference
    /// `yd`.
    fn outputs(&self, xc: &SVector<T, NC>, y: &SVector<T, NY>, yd: &[T; 4]) -> [T; NO];

    /// ẋ_c for the same arguments (empty when `NC` is 0).
    fn state_derivative(
        &self,
        xc: &SVector<T, NC>,
        y: &SVector<T, NY>,
        yd: &[T; 4],
    ) -> SVector<T, NC>;

    /// The exact partial derivatives of u (the first output) and of ẋ_c at the same
    /// arguments, with respect to the law's inputs y, y_d…y_d‴ and x_c in that order
    /// (`NY + 4 + NC` columns), written into `out`: u, then the row of ∂u, then one row per
    /// ẋ_c,i, [`gradient_len`]`(NC, NY)` values. `false` (the default: none, or `out` too
    /// short) makes the integrators use finite differences; generated laws return their
    /// module's `control_gradient`.
    fn gradient(
        &self,
        _xc: &SVector<T, NC>,
        _y: &SVector<T, NY>,
        _yd: &[T; 4],
        _out: &mut [T],
    ) -> bool {
        false
    }

    /// Advances `xc` by one classical RK4 step of `dt` with `y` and `yd` held, the update
    /// [`Sampled::step`] makes once per sample. The default evaluates
    /// [`StatefulController::state_derivative`] four times ([`rk4_advance_vector`]);
    /// generated laws override it with one fused program in which everything that depends
    /// only on the held measurement (γ(θ) and its derivatives, the torque model) is
    /// computed once.
    fn advance(&self, xc: &mut SVector<T, NC>, y: &SVector<T, NY>, yd: &[T; 4], dt: T) {
        rk4_advance_vector(xc, dt, |x| self.state_derivative(x, y, yd));
    }

    /// One sample: the outputs at `xc`, then `xc` advanced by
    /// [`StatefulController::advance`]. Generated laws override it with one program for
    /// both, so that γ(θ) of the measurement is evaluated once per sample.
    fn sample(&self, xc: &mut SVector<T, NC>, y: &SVector<T, NY>, yd: &[T; 4], dt: T) -> [T; NO] {
        let out = self.outputs(xc, y, yd);
        if NC > 0 {
            self.advance(xc, y, yd, dt);
        }
        out
    }

    /// The index of output `name` in `OUTPUTS`.
    fn output_index(name: &str) -> Option<usize>
    where
        Self: Sized,
    {
        Self::OUTPUTS.iter().position(|n| *n == name)
    }
}

/// The length of [`StatefulController::gradient`]'s output for `nc` internal states and
/// `ny` measured states: u, then 1 + `nc` rows of `ny` + 4 + `nc` partials.
pub const fn gradient_len(nc: usize, ny: usize) -> usize {
    1 + (1 + nc) * (ny + 4 + nc)
}

/// The outputs of every stateless law: u, the errors z1, z2, z3 and the v_ap target.
pub const STATELESS_OUTPUTS: [&str; 5] = ["u", "z1", "z2", "z3", "alpha2"];

impl<T: Real, C: Controller<T>> StatefulController<T, 0, 3, 5> for C {
    const MEASURED: [usize; 3] = [0, 1, 2];
    const OUTPUTS: [&'static str; 5] = STATELESS_OUTPUTS;

    fn outputs(&self, _xc: &SVector<T, 0>, y: &SVector<T, 3>, yd: &[T; 4]) -> [T; 5] {
        let o = self.control(&[y[0], y[1], y[2]], yd);
        [o.u, o.z[0], o.z[1], o.z[2], o.alpha2]
    }

    fn state_derivative(
        &self,
        _xc: &SVector<T, 0>,
        _y: &SVector<T, 3>,
        _yd: &[T; 4],
    ) -> SVector<T, 0> {
        SVector::zeros()
    }

    /// [`Controller::gradient`]: u, ∂u/∂(θ, ω, V_ap), ∂u/∂(y_d…y_d‴).
    fn gradient(&self, _xc: &SVector<T, 0>, y: &SVector<T, 3>, yd: &[T; 4], out: &mut [T]) -> bool {
        let (Some(g), Some(out)) = (
            Controller::gradient(self, &[y[0], y[1], y[2]], yd),
            out.get_mut(..gradient_len(0, 3)),
        ) else {
            return false;
        };
        out[0] = g.u;
        out[1..4].copy_from_slice(&g.du_dx);
        out[4..].copy_from_slice(&g.du_dyd);
        true
    }
}

/// One classical RK4 step of `dt` of `x` under `f(x, dx)` (x at most
/// [`MAX_CONTROLLER_STATES`] long, its length known at run time), in place: the
/// simulator's form for a [`LoopController`]. [`rk4_advance_vector`] is the same step, with
/// the same arithmetic, on an [`SVector`].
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
        x[i] += dt / T::SIX * (k[0][i] + T::TWO * k[1][i] + T::TWO * k[2][i] + k[3][i]);
    }
}

/// One classical RK4 step of `dt` of `x` under `ẋ = f(x)`, in place: k1 = f(x),
/// k2 = f(x + k1·dt/2), k3 = f(x + k2·dt/2), k4 = f(x + k3·dt),
/// x ← x + (k1 + 2k2 + 2k3 + k4)·dt/6 (rounded as [`rk4_advance`] rounds it).
pub fn rk4_advance_vector<T: Real, const N: usize>(
    x: &mut SVector<T, N>,
    dt: T,
    mut f: impl FnMut(&SVector<T, N>) -> SVector<T, N>,
) {
    let half = dt / T::TWO;
    let k1 = f(x);
    let k2 = f(&(*x + k1 * half));
    let k3 = f(&(*x + k2 * half));
    let k4 = f(&(*x + k3 * dt));
    *x += (k1 + k2 * T::TWO + k3 * T::TWO + k4) * (dt / T::SIX);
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
    /// The exact partial derivatives of u and ẋ_c at the same arguments as
    /// [`LoopController::control`], written into `out`; `false` (the default: none) makes
    /// the integrators use finite differences.
    fn gradient(
        &self,
        _xc: &[f64],
        _x: &[f64; 3],
        _yd: &[f64; 4],
        _out: &mut LoopGradient,
    ) -> bool {
        false
    }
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

    fn gradient(&self, _xc: &[f64], x: &[f64; 3], yd: &[f64; 4], out: &mut LoopGradient) -> bool {
        match self.0.gradient(x, yd) {
            Some(g) => {
                out.u = g.u;
                out.du.dx = g.du_dx;
                out.du.dyd = g.du_dyd;
                true
            }
            None => false,
        }
    }
}

/// A compiled [`StatefulController`] whose outputs start `u, z1, z2, z3, alpha2` (every
/// generated law), as a [`LoopController`], with its initial state and barrier bounds; `NC`,
/// `NY`, `NO` are the law's dimensions (inferred from its impl).
#[derive(Clone, Debug)]
pub struct Stateful<'a, C, const NC: usize, const NY: usize, const NO: usize> {
    /// The law.
    pub law: &'a C,
    /// x_c(0).
    pub initial: SVector<f64, NC>,
    /// Typical magnitudes of x_c.
    pub scale: [f64; NC],
    /// Names of x_c.
    pub names: [&'static str; NC],
    /// The barrier bounds.
    pub kappa: [f64; 3],
}

impl<C, const NC: usize, const NY: usize, const NO: usize> Stateful<'_, C, NC, NY, NO>
where
    C: StatefulController<f64, NC, NY, NO>,
{
    /// The measurement `C::MEASURED` picks from the plant state `x`.
    fn measure(x: &[f64; 3]) -> SVector<f64, NY> {
        SVector::from_fn(|k, _| x[C::MEASURED[k]])
    }
}

impl<C, const NC: usize, const NY: usize, const NO: usize> LoopController
    for Stateful<'_, C, NC, NY, NO>
where
    C: StatefulController<f64, NC, NY, NO>,
{
    fn states(&self) -> usize {
        NC
    }
    fn state_name(&self, i: usize) -> &str {
        self.names[i]
    }
    fn initial_state(&self, xc: &mut [f64]) {
        xc.copy_from_slice(self.initial.as_slice());
    }
    fn state_scale(&self, i: usize) -> f64 {
        self.scale[i]
    }
    fn control(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        const { assert!(NO >= 5, "the outputs start u, z1, z2, z3, alpha2") };
        let xc = SVector::<f64, NC>::from_column_slice(xc);
        let out = self.law.outputs(&xc, &Self::measure(x), yd);
        ControlOutput {
            u: out[0],
            z: [out[1], out[2], out[3]],
            alpha2: out[4],
        }
    }
    fn state_derivative(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4], dxc: &mut [f64]) {
        let xc = SVector::<f64, NC>::from_column_slice(xc);
        let d = self.law.state_derivative(&xc, &Self::measure(x), yd);
        dxc.copy_from_slice(d.as_slice());
    }
    fn kappa(&self) -> [f64; 3] {
        self.kappa
    }
    /// The law's [`StatefulController::gradient`], its columns for y placed at the measured
    /// states' indices (0 for the others).
    fn gradient(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4], out: &mut LoopGradient) -> bool {
        const MAX: usize = gradient_len(MAX_CONTROLLER_STATES, 3);
        if NC > MAX_CONTROLLER_STATES || NY > 3 {
            return false;
        }
        let mut buf = [0.0; MAX];
        let (n, len) = (NY + 4 + NC, gradient_len(NC, NY));
        let xcv = SVector::<f64, NC>::from_column_slice(xc);
        if !self
            .law
            .gradient(&xcv, &Self::measure(x), yd, &mut buf[..len])
        {
            return false;
        }
        out.u = buf[0];
        for r in 0..=NC {
            let row = &buf[1 + r * n..1 + (r + 1) * n];
            let dst = if r == 0 {
                &mut out.du
            } else {
                &mut out.dxc[r - 1]
            };
            *dst = LoopRow::default();
            for (k, &i) in C::MEASURED.iter().enumerate() {
                dst.dx[i] = row[k];
            }
            dst.dyd.copy_from_slice(&row[NY..NY + 4]);
            dst.dxc[..NC].copy_from_slice(&row[NY + 4..]);
        }
        true
    }
}

/// A law in sampled-data form: `NC` internal states, `NY` measured states, `NO` outputs
/// (the dimensions of the law's [`StatefulController`] impl).
#[derive(Clone, Debug)]
pub struct Sampled<C, T, const NC: usize, const NY: usize, const NO: usize> {
    law: C,
    xc: SVector<T, NC>,
    out: [T; NO],
}

/// A stateless law (measuring θ, ω, V_ap; five outputs) in sampled-data form.
pub type SampledStateless<C, T = f64> = Sampled<C, T, 0, 3, 5>;

impl<C, T, const NC: usize, const NY: usize, const NO: usize> Sampled<C, T, NC, NY, NO>
where
    T: Real,
    C: StatefulController<T, NC, NY, NO>,
{
    /// The law with internal state `xc0` (e.g. the generated module's `INITIAL_STATE`;
    /// `SVector::zeros()` for a law without internal states).
    pub fn new(law: C, xc0: SVector<T, NC>) -> Self {
        Sampled {
            law,
            xc: xc0,
            out: [T::ZERO; NO],
        }
    }

    /// One sample: the outputs at the current state (u is returned and held for `dt`), then
    /// x_c advanced by one RK4 step of `dt` with the measurement `y` (in the law's
    /// `MEASURED` order) and the reference `yd` held.
    pub fn step(&mut self, y: &SVector<T, NY>, yd: &[T; 4], dt: T) -> T {
        const { assert!(NO >= 1, "the first output is u") };
        self.out = self.law.sample(&mut self.xc, y, yd, dt);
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

    /// The internal state x_c.
    pub fn state(&self) -> &SVector<T, NC> {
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

    impl StatefulController<f64, 1, 1, 2> for Pi {
        const MEASURED: [usize; 1] = [0];
        const OUTPUTS: [&'static str; 2] = ["u", "error"];

        fn outputs(&self, xc: &SVector<f64, 1>, y: &SVector<f64, 1>, yd: &[f64; 4]) -> [f64; 2] {
            let e = yd[0] - y[0];
            [self.kp * e + self.ki * xc[0], e]
        }

        fn state_derivative(
            &self,
            _xc: &SVector<f64, 1>,
            y: &SVector<f64, 1>,
            yd: &[f64; 4],
        ) -> SVector<f64, 1> {
            SVector::from([yd[0] - y[0]])
        }
    }

    #[test]
    fn the_internal_state_integrates_and_signals_are_found_by_name() {
        let mut c = Sampled::new(Pi { kp: 2.0, ki: 10.0 }, SVector::zeros());
        let yd = [1.0, 0.0, 0.0, 0.0];
        let dt = 1e-3;
        for k in 0..100 {
            let u = c.step(&SVector::from([0.25]), &yd, dt);
            // Before the step the integral holds k samples of the constant error 0.75.
            let want = 2.0 * 0.75 + 10.0 * 0.75 * dt * k as f64;
            assert!((u - want).abs() < 1e-12, "step {k}: u = {u}, want {want}");
        }
        assert!((c.state()[0] - 0.075).abs() < 1e-12);
        assert_eq!(c.signal("error"), Some(0.75));
        assert_eq!(c.signal("nope"), None);
        assert_eq!(Pi::output_index("u"), Some(0));
    }

    /// A damped oscillator driven by the measurement, with a state-dependent (nonlinear)
    /// derivative, so that every RK4 stage differs: x_c = (p, q), ṗ = q,
    /// q̇ = −a·p − b·q·|q| + c·y.
    struct Osc<T> {
        a: T,
        b: T,
        c: T,
    }

    impl<T: Real> Osc<T> {
        /// ẋ_c as the array-based law computed it.
        fn f(&self, x: [T; 2], y: T) -> [T; 2] {
            [
                x[1],
                -(self.a * x[0]) - self.b * x[1] * x[1].abs() + self.c * y,
            ]
        }
    }

    impl<T: Real> StatefulController<T, 2, 1, 2> for Osc<T> {
        const MEASURED: [usize; 1] = [0];
        const OUTPUTS: [&'static str; 2] = ["u", "p"];

        fn outputs(&self, xc: &SVector<T, 2>, y: &SVector<T, 1>, _yd: &[T; 4]) -> [T; 2] {
            [xc[1] - y[0], xc[0]]
        }

        fn state_derivative(
            &self,
            xc: &SVector<T, 2>,
            y: &SVector<T, 1>,
            _yd: &[T; 4],
        ) -> SVector<T, 2> {
            SVector::from(self.f([xc[0], xc[1]], y[0]))
        }
    }

    /// The array-based sampled step this module had before its states were `SVector`s:
    /// the outputs, then one classical RK4 step written out on `[T; 2]`.
    fn reference_step<T: Real>(law: &Osc<T>, x: &mut [T; 2], y: T, dt: T) -> [T; 2] {
        let out = [x[1] - y, x[0]];
        let half = dt / T::TWO;
        let add = |x: [T; 2], h: T, k: [T; 2]| [x[0] + h * k[0], x[1] + h * k[1]];
        let k1 = law.f(*x, y);
        let k2 = law.f(add(*x, half, k1), y);
        let k3 = law.f(add(*x, half, k2), y);
        let k4 = law.f(add(*x, dt, k3), y);
        for i in 0..2 {
            x[i] += dt / T::SIX * (k1[i] + T::TWO * k2[i] + T::TWO * k3[i] + k4[i]);
        }
        out
    }

    /// Runs `n` samples through `Sampled` and through [`reference_step`] from the same
    /// state; the outputs and states must be the same numbers, bit for bit.
    fn sampled_matches_the_array_step<T: Real + core::fmt::Debug>(law: Osc<T>, n: usize, dt: T) {
        let x0 = [T::TWO, T::ZERO];
        let mut r = x0;
        let mut ys = T::ZERO;
        let mut c = Sampled::new(law, SVector::from(x0));
        for k in 0..n {
            // A measurement that changes from sample to sample.
            ys += dt;
            let want = reference_step(c.law(), &mut r, ys, dt);
            let u = c.step(&SVector::from([ys]), &[T::ZERO; 4], dt);
            assert_eq!(u, want[0], "sample {k}: u");
            assert_eq!(c.outputs(), &want, "sample {k}: outputs");
            assert_eq!(c.state().as_slice(), &r[..], "sample {k}: x_c");
        }
        // It moved: p left its start.
        assert!(c.state()[0] != x0[0]);
    }

    #[test]
    fn the_sampled_step_on_svectors_is_the_array_step_in_f64_and_f32() {
        sampled_matches_the_array_step(
            Osc {
                a: 4.0e4f64,
                b: 0.3,
                c: 1.0e3,
            },
            200,
            1e-4,
        );
        sampled_matches_the_array_step(
            Osc {
                a: 4.0e4f32,
                b: 0.3,
                c: 1.0e3,
            },
            200,
            1e-4,
        );
    }

    /// The slice step the simulator uses and the `SVector` step give the same numbers.
    #[test]
    fn rk4_on_slices_and_on_svectors_agree_bit_for_bit() {
        let law = Osc {
            a: 3.0f64,
            b: 0.7,
            c: 2.0,
        };
        let (mut xs, mut xv) = ([0.3, -1.1], SVector::from([0.3, -1.1]));
        for _ in 0..50 {
            rk4_advance(&mut xs, 0.05, |x, d| {
                d.copy_from_slice(&law.f([x[0], x[1]], 0.4));
            });
            rk4_advance_vector(&mut xv, 0.05, |x| SVector::from(law.f([x[0], x[1]], 0.4)));
            assert_eq!(xv.as_slice(), &xs[..]);
        }
    }

    /// The adapter the simulator runs reads the measured states and returns the law's
    /// outputs and ẋ_c.
    #[test]
    fn the_loop_adapter_measures_what_the_law_declares() {
        struct Two;
        impl StatefulController<f64, 1, 2, 5> for Two {
            const MEASURED: [usize; 2] = [2, 0];
            const OUTPUTS: [&'static str; 5] = STATELESS_OUTPUTS;
            fn outputs(
                &self,
                xc: &SVector<f64, 1>,
                y: &SVector<f64, 2>,
                yd: &[f64; 4],
            ) -> [f64; 5] {
                [y[0], y[1], xc[0], yd[0], 7.0]
            }
            fn state_derivative(
                &self,
                xc: &SVector<f64, 1>,
                y: &SVector<f64, 2>,
                _yd: &[f64; 4],
            ) -> SVector<f64, 1> {
                SVector::from([y[0] - xc[0]])
            }
        }
        let a = Stateful {
            law: &Two,
            initial: SVector::from([0.5]),
            scale: [1.0],
            names: ["s"],
            kappa: [1.0; 3],
        };
        let mut x0 = [0.0];
        a.initial_state(&mut x0);
        assert_eq!(x0, [0.5]);
        let o = a.control(&[3.0], &[1.0, 2.0, 9.0], &[4.0, 0.0, 0.0, 0.0]);
        assert_eq!((o.u, o.z, o.alpha2), (9.0, [1.0, 3.0, 4.0], 7.0));
        let mut d = [0.0];
        LoopController::state_derivative(&a, &[3.0], &[1.0, 2.0, 9.0], &[0.0; 4], &mut d);
        assert_eq!(d, [6.0]);
        assert_eq!(a.states(), 1);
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
        let mut c = SampledStateless::<Fixed, f32>::new(Fixed, SVector::zeros());
        let u = c.step(&SVector::from([0.5, 2.0, 3.0]), &[1.5, 0.0, 0.0, 0.0], 1e-5);
        assert_eq!(u, 1.0);
        assert_eq!(c.signal("z2"), Some(2.0));
        assert_eq!(c.signal("alpha2"), Some(4.0));
        assert_eq!(
            <Fixed as StatefulController<f32, 0, 3, 5>>::MEASURED,
            [0, 1, 2]
        );
    }
}
