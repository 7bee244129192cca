//! ODE integrators: adaptive Dormand–Prince 5(4) with dense output, the adaptive
//! Rosenbrock methods for stiff systems ([`Rodas`]: RODAS4, Rodas4P, Rodas4P2, Rodas5P, see
//! [`RodasMethod`]), and fixed-step RK4.
//!
//! All work on `[f64; N]` states with a right-hand side `FnMut(t, &y) -> dy/dt`, never
//! allocate, and count accepted steps, rejected steps, RHS and Jacobian evaluations in
//! [`Stats`]. RODAS's Jacobians and stage systems are nalgebra's statically sized
//! `SMatrix<f64, N, N>` / `SVector<f64, N>` (LU with partial pivoting, `no_std`); its
//! generic code carries nalgebra's bound `Const<N>: DimMin<Const<N>, Output = Const<N>>`,
//! which every concrete `N` satisfies.

mod dp45;
mod rk4;
mod rodas;

use nalgebra::{SMatrix, SVector};

pub use dp45::{dp45_integrate, Dp45, Dp45Options, StepInfo};
pub use rk4::{rk4_integrate, rk4_step, rk4_step_with};
pub use rodas::{rodas_integrate, Rodas, RodasMethod};

/// Work counters of an integration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "std", derive(serde::Serialize))]
pub struct Stats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps (error too large or non-finite trial).
    pub rejected: u64,
    /// Right-hand-side evaluations (including those of finite-difference Jacobians).
    pub rhs_evals: u64,
    /// Jacobian evaluations (0 for the explicit methods).
    pub jacobian_evals: u64,
}

/// Why an integration stopped early.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IntegrateError {
    /// The step size fell below `h_min` (or below the resolution of `t`) at time `t`.
    StepSizeUnderflow {
        /// Time at which it happened, in the integrator's unit.
        t: f64,
        /// The step size that was too small.
        h: f64,
    },
    /// The step budget `max_steps` was used up at time `t`.
    StepBudgetExhausted {
        /// Time reached.
        t: f64,
    },
    /// The state or its derivative became NaN or infinite near time `t`.
    NonFinite {
        /// Time at which it happened.
        t: f64,
    },
}

impl core::fmt::Display for IntegrateError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            IntegrateError::StepSizeUnderflow { t, h } => {
                write!(f, "step size underflow (h = {h:e}) at t = {t:e}")
            }
            IntegrateError::StepBudgetExhausted { t } => {
                write!(f, "step budget exhausted at t = {t:e}")
            }
            IntegrateError::NonFinite { t } => write!(f, "non-finite state near t = {t:e}"),
        }
    }
}

fn all_finite<const N: usize>(y: &[f64; N]) -> bool {
    y.iter().all(|v| v.is_finite())
}

fn comb<const N: usize>(y: &[f64; N], h: f64, terms: &[(f64, &[f64; N])]) -> [f64; N] {
    let mut out = *y;
    for (i, o) in out.iter_mut().enumerate() {
        let mut s = 0.0;
        for (a, k) in terms {
            s += a * k[i];
        }
        *o += h * s;
    }
    out
}

/// The Jacobian of a right-hand side `f(t, y)` at one point, as RODAS uses it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jacobian<const N: usize> {
    /// `∂f/∂y`: row i, column j is `∂f_i/∂y_j`.
    pub dy: SMatrix<f64, N, N>,
    /// `∂f/∂t`.
    pub dt: SVector<f64, N>,
}

/// An adaptive one-step integrator driven step by step with dense output: [`Dp45`] and
/// [`Rodas`] behind one interface, so that a simulation loop can take either.
pub trait Stepper<const N: usize> {
    /// Takes one accepted step toward `t_end` (never past it), retrying rejected trials.
    fn step<F>(&mut self, f: &mut F, t_end: f64) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N];
    /// [`Stepper::step`] with an exact Jacobian: `jac(t, &y, h)` returns [`Jacobian`] at
    /// `(t, y)` (h: the trial step) or `None` for finite differences. Explicit methods
    /// ignore it (the default).
    fn step_with_jacobian<F, J>(
        &mut self,
        f: &mut F,
        jac: &mut J,
        t_end: f64,
    ) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
        J: FnMut(f64, &[f64; N], f64) -> Option<Jacobian<N>>,
    {
        let _ = jac;
        self.step(f, t_end)
    }
    /// Dense output of the last accepted step at `t` (meant for `t_old ≤ t ≤ t_new`).
    fn dense(&self, t: f64) -> [f64; N];
    /// Current time.
    fn t(&self) -> f64;
    /// Current state.
    fn y(&self) -> &[f64; N];
    /// Work counters so far.
    fn stats(&self) -> Stats;
}

/// Drives `stepper` to `t_end`, calling `on_step(t, &y)` after every accepted step; returns
/// the final state and the counters (with the counters so far on failure). The loop of
/// [`dp45_integrate`] and [`rodas_integrate`].
pub fn drive<const N: usize, S, F, O>(
    mut stepper: S,
    mut f: F,
    t_end: f64,
    mut on_step: O,
) -> Result<([f64; N], Stats), (IntegrateError, Stats)>
where
    S: Stepper<N>,
    F: FnMut(f64, &[f64; N]) -> [f64; N],
    O: FnMut(f64, &[f64; N]),
{
    while stepper.t() != t_end {
        match stepper.step(&mut f, t_end) {
            Ok(_) => on_step(stepper.t(), stepper.y()),
            Err(e) => return Err((e, stepper.stats())),
        }
    }
    Ok((*stepper.y(), stepper.stats()))
}

/// Cubic Hermite interpolation on `[t0, t1]` from values and derivatives at both ends.
pub fn hermite<const N: usize>(
    t0: f64,
    y0: &[f64; N],
    f0: &[f64; N],
    t1: f64,
    y1: &[f64; N],
    f1: &[f64; N],
    t: f64,
) -> [f64; N] {
    let h = t1 - t0;
    let s = (t - t0) / h;
    let (s2, s3) = (s * s, s * s * s);
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::rodas::stage_lu;
    use super::*;

    fn osc(_t: f64, y: &[f64; 2]) -> [f64; 2] {
        [y[1], -y[0]]
    }

    #[test]
    fn rk4_is_fourth_order() {
        let exact = libm::cos(2.0);
        let mut errs = [0.0; 3];
        for (k, n) in [20u64, 40, 80].iter().enumerate() {
            let (y, st) = rk4_integrate(osc, 0.0, [1.0, 0.0], 2.0, *n, |_, _| {}).unwrap();
            assert_eq!(st.rhs_evals, 4 * n);
            errs[k] = (y[0] - exact).abs();
        }
        for w in errs.windows(2) {
            let order = libm::log2(w[0] / w[1]);
            assert!((order - 4.0).abs() < 0.15, "order {order}");
        }
    }

    #[test]
    fn dp45_decay_and_oscillator() {
        for rtol in [1e-6, 1e-9] {
            let opts = Dp45Options::<1>::uniform(rtol, rtol * 1e-3);
            let (y, st) = dp45_integrate(|_, y| [-y[0]], 0.0, [1.0], 5.0, opts, |_, _| {}).unwrap();
            let e = (y[0] - libm::exp(-5.0)).abs();
            assert!(e < 20.0 * rtol, "rtol {rtol}: err {e}");
            assert!(st.accepted > 5 && st.rhs_evals >= 6 * st.accepted);
        }
        let opts = Dp45Options::<2>::uniform(1e-9, 1e-12);
        let t_end = 10.0 * core::f64::consts::PI;
        let (y, st) = dp45_integrate(osc, 0.0, [1.0, 0.0], t_end, opts, |_, _| {}).unwrap();
        assert!((y[0] - 1.0).abs() < 1e-7 && y[1].abs() < 1e-7, "{y:?}");
        assert!(st.accepted < 2000);
    }

    /// The worst error of `s`'s dense output against cos t on the oscillator over [0, 6],
    /// sampled at five points of every accepted step (also the RODAS tableaus' test).
    pub(super) fn worst_dense_error(s: &mut impl Stepper<2>) -> f64 {
        let mut f = osc;
        let mut worst: f64 = 0.0;
        while s.t() < 6.0 {
            let info = s.step(&mut f, 6.0).unwrap();
            for k in 0..=4 {
                let t = info.t_old + (info.t_new - info.t_old) * k as f64 / 4.0;
                worst = worst.max((s.dense(t)[0] - libm::cos(t)).abs());
            }
        }
        worst
    }

    #[test]
    fn dp45_dense_output() {
        let opts = Dp45Options::<2>::uniform(1e-10, 1e-12);
        let worst = worst_dense_error(&mut Dp45::new(opts, 0.0, [1.0, 0.0]));
        assert!(worst < 1e-8, "{worst}");
    }

    #[test]
    fn dp45_reports_non_finite_and_budget() {
        // y' = y² blows up at t = 1.
        let opts = Dp45Options::<1>::uniform(1e-8, 1e-10);
        let r = dp45_integrate(|_, y| [y[0] * y[0]], 0.0, [1.0], 2.0, opts, |_, _| {});
        assert!(r.is_err());
        let opts = Dp45Options::<1> {
            max_steps: 3,
            ..Dp45Options::uniform(1e-12, 1e-14)
        };
        let r = dp45_integrate(|_, y| [-y[0]], 0.0, [1.0], 5.0, opts, |_, _| {});
        assert!(matches!(
            r,
            Err((IntegrateError::StepBudgetExhausted { .. }, _))
        ));
    }

    /// y' = −λ(y − cos t) − sin t, y(0) = 1: the solution is cos t for every λ, so the
    /// non-autonomous term ∂f/∂t matters and λ = 10⁶ is stiff.
    fn stiff_cos(lambda: f64) -> impl FnMut(f64, &[f64; 1]) -> [f64; 1] {
        move |t, y| [-lambda * (y[0] - libm::cos(t)) - libm::sin(t)]
    }

    #[test]
    fn rodas_is_accurate_on_a_non_autonomous_stiff_problem_with_few_steps() {
        for rtol in [1e-5, 1e-8] {
            let opts = Dp45Options::<1>::uniform(rtol, rtol * 1e-2);
            let (y, st) =
                rodas_integrate(stiff_cos(1e6), 0.0, [1.0], 3.0, opts, |_, _| {}).unwrap();
            let e = (y[0] - libm::cos(3.0)).abs();
            assert!(e < 10.0 * rtol, "rtol {rtol}: err {e}");
            assert!(st.accepted < 2000, "{st:?}");
            assert_eq!(st.jacobian_evals, st.accepted, "{st:?}");
            assert_eq!(
                st.rhs_evals,
                1 + 8 * st.accepted + 5 * st.rejected,
                "{st:?}"
            );
        }
        // DP45 needs a step per ~3/λ here; RODAS is not bound by stability.
        let opts = Dp45Options::<1>::uniform(1e-6, 1e-8);
        let (_, dp) = dp45_integrate(stiff_cos(1e6), 0.0, [1.0], 0.01, opts, |_, _| {}).unwrap();
        let (_, ro) = rodas_integrate(stiff_cos(1e6), 0.0, [1.0], 0.01, opts, |_, _| {}).unwrap();
        assert!(dp.accepted > 20 * ro.accepted, "dp45 {dp:?}, rodas {ro:?}");
    }

    #[test]
    fn rodas_converges_with_order_about_four() {
        // Non-stiff oscillator with fixed steps (h_min = h_max): error ratio per halving.
        let mut errs = [0.0; 3];
        for (k, h) in [0.1, 0.05, 0.025].iter().enumerate() {
            let opts = Dp45Options::<2> {
                h_init: Some(*h),
                h_min: *h,
                h_max: *h,
                ..Dp45Options::uniform(1.0, 1.0)
            };
            let (y, _) = rodas_integrate(osc, 0.0, [1.0, 0.0], 2.0, opts, |_, _| {}).unwrap();
            errs[k] = (y[0] - libm::cos(2.0)).abs();
        }
        for w in errs.windows(2) {
            let order = libm::log2(w[0] / w[1]);
            assert!(order > 3.7 && order < 4.6, "order {order}, {errs:?}");
        }
    }

    #[test]
    fn rodas_dense_output_and_non_finite() {
        let opts = Dp45Options::<2>::uniform(1e-10, 1e-12);
        let worst = worst_dense_error(&mut Rodas::new(opts, 0.0, [1.0, 0.0]));
        assert!(worst < 1e-7, "{worst}");
        let opts = Dp45Options::<1>::uniform(1e-8, 1e-10);
        let r = rodas_integrate(|_, y| [y[0] * y[0]], 0.0, [1.0], 2.0, opts, |_, _| {});
        assert!(r.is_err(), "{r:?}");
    }

    #[test]
    fn stage_lu_solves_a_known_system_with_pivoting_and_refuses_singular_ones() {
        // I/(γh) − J with 1/(γh) = 1 is A = I − J; A needs a row swap (A[0][0] = 0).
        let a = [[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]];
        let j = SMatrix::<f64, 3, 3>::identity() - SMatrix::<f64, 3, 3>::from_fn(|r, c| a[r][c]);
        let lu = stage_lu(&j, 1.0).expect("invertible");
        // A·[1, 2, 3] = [7, 3, 6].
        let x = lu.solve(&SVector::<f64, 3>::new(7.0, 3.0, 6.0)).unwrap();
        for (xi, want) in x.iter().zip([1.0, 2.0, 3.0]) {
            assert!((xi - want).abs() < 1e-14, "{x:?}");
        }
        // Singular: I − J = [[1, 2], [2, 4]].
        let j = SMatrix::<f64, 2, 2>::new(0.0, -2.0, -2.0, -3.0);
        assert!(stage_lu(&j, 1.0).is_none());
        // Not finite.
        let j = SMatrix::<f64, 2, 2>::new(f64::NAN, 0.0, 0.0, 0.0);
        assert!(stage_lu(&j, 1.0).is_none());
    }

    #[test]
    fn hermite_is_exact_for_cubics() {
        let p = |t: f64| [t * t * t - t];
        let d = |t: f64| [3.0 * t * t - 1.0];
        let y = hermite(0.0, &p(0.0), &d(0.0), 2.0, &p(2.0), &d(2.0), 0.7);
        assert!((y[0] - p(0.7)[0]).abs() < 1e-14);
    }
}
