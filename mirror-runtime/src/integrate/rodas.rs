//! RODAS4, the adaptive Rosenbrock stepper for stiff systems (exact or finite-difference
//! Jacobian), its stage linear algebra in nalgebra's statically sized `SMatrix`/`SVector`.

use nalgebra::{Const, DimMin, SMatrix, SVector, LU};

use super::dp45::{Dp45Options, StepInfo};
use super::{all_finite, hermite, IntegrateError, Jacobian, Stats, Stepper};

// RODAS4 (Hairer & Wanner, Solving ODEs II, §IV.7, method 1 of the published code `rodas.f`):
// 6 stages, order 4 with an embedded order-3 estimate, L-stable and stiffly accurate.
const R_GAMMA: f64 = 0.25;
const R_C: [f64; 4] = [0.386, 0.21, 0.63, 1.0];
#[allow(clippy::excessive_precision)] // the digits as published in rodas.f
const R_D: [f64; 4] = [0.25, -0.1043, 0.1035, -0.3620000000000023e-01];
#[allow(clippy::excessive_precision)] // the digits as published in rodas.f
const R_A: [[f64; 5]; 5] = [
    [0.1544e+01, 0.0, 0.0, 0.0, 0.0],
    [0.9466785280815826, 0.2557011698983284, 0.0, 0.0, 0.0],
    [
        0.3314825187068521e+01,
        0.2896124015972201e+01,
        0.9986419139977817,
        0.0,
        0.0,
    ],
    [
        0.1221224509226641e+01,
        0.6019134481288629e+01,
        0.1253708332932087e+02,
        -0.6878860361058950,
        0.0,
    ],
    // Stage 6 evaluates at y + Σ a5j k_j + k5.
    [
        0.1221224509226641e+01,
        0.6019134481288629e+01,
        0.1253708332932087e+02,
        -0.6878860361058950,
        1.0,
    ],
];
#[allow(clippy::excessive_precision)] // the digits as published in rodas.f
const R_CC: [[f64; 5]; 5] = [
    [-0.56688e+01, 0.0, 0.0, 0.0, 0.0],
    [-0.2430093356833875e+01, -0.2063599157091915, 0.0, 0.0, 0.0],
    [
        -0.1073529058151375,
        -0.9594562251023355e+01,
        -0.2047028614809616e+02,
        0.0,
        0.0,
    ],
    [
        0.7496443313967647e+01,
        -0.1024680431464352e+02,
        -0.3399990352819905e+02,
        0.1170890893206160e+02,
        0.0,
    ],
    [
        0.8083246795921522e+01,
        -0.7981132988064893e+01,
        -0.3152159432874371e+02,
        0.1631930543123136e+02,
        -0.6058818238834054e+01,
    ],
];

/// The LU factors (partial pivoting, nalgebra's `SMatrix::lu`) of RODAS's stage matrix
/// `I/(γh) − J`; `None` when an entry is not finite or the matrix is singular.
pub(super) fn stage_lu<const N: usize>(
    jac: &SMatrix<f64, N, N>,
    gamma_h: f64,
) -> Option<LU<f64, Const<N>, Const<N>>>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    let e = SMatrix::<f64, N, N>::from_diagonal_element(1.0 / gamma_h) - jac;
    if !e.iter().all(|v| v.is_finite()) {
        return None;
    }
    let lu = e.lu();
    lu.is_invertible().then_some(lu)
}

/// Adaptive Rosenbrock stepper RODAS4 (order 4(3), L-stable, stiffly accurate) for stiff
/// systems, with an exact Jacobian when the caller has one ([`Rodas::step_with_jacobian`]),
/// else a finite-difference one.
///
/// Each step solves six linear systems with `I/(γh) − J` (γ = 1/4), one LU factorisation
/// (nalgebra's, on a statically sized `SMatrix<f64, N, N>`) per trial step, and evaluates the
/// right-hand side 6 times. Without an exact Jacobian, `J = ∂f/∂y` and `∂f/∂t` are forward
/// differences at the step's start, recomputed once per accepted step and reused by
/// rejected trials: column j steps `y_j` by `δ_j = √ε·max(|y_j|, atol_j/rtol)` (rounded so
/// that `y_j + δ_j − y_j` is exact), the time by `√ε·max(|t|, h)`; that is N + 1 RHS
/// evaluations, counted in [`Stats::rhs_evals`] and once in [`Stats::jacobian_evals`].
/// `f(t_new, y_new)` of an accepted step is the next step's first stage, and with it the
/// dense output is the cubic Hermite interpolant (third order, as RODAS's own).
///
/// Step control uses the options of [`Dp45Options`] (tolerances, `h_init`, `h_min`,
/// `h_max`, `max_steps`, `safety`, `fac_min`, `fac_max`; `beta` is not used): the error
/// estimate is the embedded difference in the same weighted RMS norm, and the new step is
/// `h·clamp(safety·err^(−1/4), fac_min, fac_max)`.
#[derive(Clone, Debug)]
pub struct Rodas<const N: usize> {
    opts: Dp45Options<N>,
    t: f64,
    y: [f64; N],
    f0: [f64; N],
    have_f0: bool,
    h: f64,
    rejected_last: bool,
    stats: Stats,
    // Dense output of the last accepted step: Hermite data at both ends.
    t_old: f64,
    y_old: [f64; N],
    f_old: [f64; N],
}

impl<const N: usize> Rodas<N>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    /// A stepper at `(t0, y0)` with the given options.
    pub fn new(opts: Dp45Options<N>, t0: f64, y0: [f64; N]) -> Self {
        Self {
            opts,
            t: t0,
            y: y0,
            f0: [0.0; N],
            have_f0: false,
            h: opts.h_init.filter(|h| *h > 0.0).unwrap_or(0.0),
            rejected_last: false,
            stats: Stats::default(),
            t_old: t0,
            y_old: y0,
            f_old: [0.0; N],
        }
    }

    /// Current time.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// Current state.
    pub fn y(&self) -> &[f64; N] {
        &self.y
    }

    /// Step size proposed for the next step (0 before the first step without `h_init`).
    pub fn h(&self) -> f64 {
        self.h
    }

    /// Work counters so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    fn scale(&self, i: usize, a: f64, b: f64) -> f64 {
        self.opts.atol[i] + self.opts.rtol * a.abs().max(b.abs())
    }

    /// `∂f/∂y` and `∂f/∂t` at the current point: `jac`'s when it has them, else forward
    /// differences.
    fn jacobian<F, J>(&mut self, f: &mut F, jac: &mut J, h: f64) -> Jacobian<N>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
        J: FnMut(f64, &[f64; N], f64) -> Option<Jacobian<N>>,
    {
        if let Some(exact) = jac(self.t, &self.y, h) {
            self.stats.jacobian_evals += 1;
            return exact;
        }
        let sqrt_eps = libm::sqrt(f64::EPSILON);
        let (t, y) = (self.t, self.y);
        let f0 = SVector::from(self.f0);
        let mut dy = SMatrix::<f64, N, N>::zeros();
        for j in 0..N {
            let typical = if self.opts.rtol > 0.0 {
                self.opts.atol[j] / self.opts.rtol
            } else {
                1.0
            };
            let mut yj = y;
            yj[j] = y[j] + sqrt_eps * y[j].abs().max(typical).max(f64::MIN_POSITIVE);
            let d = yj[j] - y[j];
            dy.set_column(j, &((SVector::from(f(t, &yj)) - f0) / d));
        }
        let tt = t + sqrt_eps * t.abs().max(h.abs()).max(f64::MIN_POSITIVE);
        let dt = tt - t;
        let ft = (SVector::from(f(tt, &y)) - f0) / dt;
        self.stats.rhs_evals += N as u64 + 1;
        self.stats.jacobian_evals += 1;
        Jacobian { dy, dt: ft }
    }

    /// One trial step of `hs` from the current point with the Jacobian `jac`: the new state
    /// and the embedded error estimate (5 RHS evaluations), `None` when the stage matrix is
    /// singular or not finite.
    fn trial<F>(&self, f: &mut F, jac: &Jacobian<N>, hs: f64) -> Option<([f64; N], [f64; N])>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
    {
        let lu = stage_lu(&jac.dy, R_GAMMA * hs)?;
        let t = self.t;
        let y = SVector::from(self.y);
        let mut k = [SVector::<f64, N>::zeros(); 6];
        for s in 0..6 {
            // Stage argument and right-hand side.
            let mut rhs = if s == 0 {
                SVector::from(self.f0)
            } else {
                let mut ys = y;
                for (j, kj) in k.iter().enumerate().take(s) {
                    let a = R_A[s - 1][j];
                    if a != 0.0 {
                        ys.axpy(a, kj, 1.0);
                    }
                }
                SVector::from(f(t + R_C[(s - 1).min(3)] * hs, &ys.into()))
            };
            for (j, kj) in k.iter().enumerate().take(s) {
                rhs.axpy(R_CC[s - 1][j] / hs, kj, 1.0);
            }
            if s < 4 {
                rhs.axpy(hs * R_D[s], &jac.dt, 1.0);
            }
            // The factors are invertible (checked by `stage_lu`).
            lu.solve_mut(&mut rhs);
            k[s] = rhs;
        }
        // y_new = y + Σ a5j k_j + k5 + k6; the error estimate is k6.
        let mut y_new = y;
        for (j, kj) in k.iter().enumerate().take(5) {
            y_new.axpy(R_A[4][j], kj, 1.0);
        }
        y_new += k[5];
        Some((y_new.into(), k[5].into()))
    }

    /// Takes one accepted step toward `t_end` (never past it), retrying rejected trials.
    ///
    /// Returns what the step covered; errors leave the stepper at the last accepted point.
    pub fn step<F>(&mut self, f: &mut F, t_end: f64) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
    {
        self.step_with_jacobian(f, &mut |_, _, _| None, t_end)
    }

    /// [`Rodas::step`] with `jac(t, &y, h)`, the exact Jacobian at the step's start when it
    /// returns one (counted in [`Stats::jacobian_evals`], no RHS evaluations), else forward
    /// differences.
    pub fn step_with_jacobian<F, J>(
        &mut self,
        f: &mut F,
        exact: &mut J,
        t_end: f64,
    ) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
        J: FnMut(f64, &[f64; N], f64) -> Option<Jacobian<N>>,
    {
        let dir = if t_end >= self.t { 1.0 } else { -1.0 };
        if !self.have_f0 {
            self.f0 = f(self.t, &self.y);
            self.stats.rhs_evals += 1;
            if !all_finite(&self.f0) || !all_finite(&self.y) {
                return Err(IntegrateError::NonFinite { t: self.t });
            }
            self.have_f0 = true;
        }
        if self.h <= 0.0 {
            // No explicit starting-step heuristic (it would see the stiff eigenvalues):
            // start at 1e-3 of the span and let the error test cut it.
            self.h = (1e-3 * (t_end - self.t).abs())
                .min(self.opts.h_max)
                .max(self.opts.h_min);
        }
        let mut jac_for: Option<Jacobian<N>> = None;
        let mut last_non_finite = false;
        loop {
            if self.stats.accepted + self.stats.rejected >= self.opts.max_steps {
                return Err(IntegrateError::StepBudgetExhausted { t: self.t });
            }
            let remaining = (t_end - self.t).abs();
            let mut h = self.h.min(self.opts.h_max);
            let mut last = false;
            if h >= remaining * (1.0 - 1e-12) {
                h = remaining;
                last = true;
            }
            let tiny = 16.0 * f64::EPSILON * self.t.abs().max(t_end.abs());
            if (h < self.opts.h_min && !last) || h <= tiny {
                return Err(if last_non_finite {
                    IntegrateError::NonFinite { t: self.t }
                } else {
                    IntegrateError::StepSizeUnderflow { t: self.t, h }
                });
            }
            let hs = h * dir;
            let jac = match jac_for {
                Some(j) => j,
                None => {
                    let j = self.jacobian(f, exact, hs);
                    jac_for = Some(j);
                    j
                }
            };
            let trial = self.trial(f, &jac, hs);
            self.stats.rhs_evals += 5;
            let (y_new, err_vec) = trial.unwrap_or(([f64::NAN; N], [f64::NAN; N]));
            let mut err = 0.0;
            for i in 0..N {
                let sk = self.scale(i, self.y[i], y_new[i]);
                err += (err_vec[i] / sk) * (err_vec[i] / sk);
            }
            let err = libm::sqrt(err / N as f64);
            let t_new = if last { t_end } else { self.t + hs };
            let f_new = if err.is_finite() && err <= 1.0 && all_finite(&y_new) {
                self.stats.rhs_evals += 1;
                f(t_new, &y_new)
            } else {
                [f64::NAN; N]
            };
            if !err.is_finite() || !all_finite(&y_new) || (err <= 1.0 && !all_finite(&f_new)) {
                self.stats.rejected += 1;
                self.h = h * self.opts.fac_min;
                self.rejected_last = true;
                last_non_finite = true;
                continue;
            }
            last_non_finite = false;
            let fac = (self.opts.safety / libm::pow(err.max(1e-10), 0.25))
                .clamp(self.opts.fac_min, self.opts.fac_max);
            let h_new = h * fac;
            if err <= 1.0 {
                self.stats.accepted += 1;
                self.t_old = self.t;
                self.y_old = self.y;
                self.f_old = self.f0;
                self.t = t_new;
                self.y = y_new;
                self.f0 = f_new;
                let h_next = if self.rejected_last {
                    h_new.min(h)
                } else {
                    h_new
                };
                self.rejected_last = false;
                self.h = if last { h_next.max(self.h) } else { h_next };
                self.h = self.h.min(self.opts.h_max);
                return Ok(StepInfo {
                    t_old: self.t_old,
                    t_new,
                    h: hs,
                });
            }
            self.stats.rejected += 1;
            self.h = h_new.min(h);
            self.rejected_last = true;
        }
    }

    /// Dense output of the last accepted step at time `t` (cubic Hermite on the step).
    pub fn dense(&self, t: f64) -> [f64; N] {
        if self.t == self.t_old {
            return self.y;
        }
        hermite(
            self.t_old,
            &self.y_old,
            &self.f_old,
            self.t,
            &self.y,
            &self.f0,
            t,
        )
    }
}

impl<const N: usize> Stepper<N> for Rodas<N>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    fn step<F>(&mut self, f: &mut F, t_end: f64) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
    {
        Rodas::step(self, f, t_end)
    }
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
        Rodas::step_with_jacobian(self, f, jac, t_end)
    }
    fn dense(&self, t: f64) -> [f64; N] {
        Rodas::dense(self, t)
    }
    fn t(&self) -> f64 {
        Rodas::t(self)
    }
    fn y(&self) -> &[f64; N] {
        Rodas::y(self)
    }
    fn stats(&self) -> Stats {
        Rodas::stats(self)
    }
}

/// Integrates from `(t0, y0)` to `t_end` with RODAS4 ([`Rodas`]), calling `on_step(t, &y)`
/// after every accepted step; returns the final state and the counters.
pub fn rodas_integrate<const N: usize, F, O>(
    f: F,
    t0: f64,
    y0: [f64; N],
    t_end: f64,
    opts: Dp45Options<N>,
    on_step: O,
) -> Result<([f64; N], Stats), (IntegrateError, Stats)>
where
    F: FnMut(f64, &[f64; N]) -> [f64; N],
    O: FnMut(f64, &[f64; N]),
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    super::drive(Rodas::new(opts, t0, y0), f, t_end, on_step)
}
