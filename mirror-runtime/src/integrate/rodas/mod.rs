//! The adaptive Rosenbrock stepper for stiff systems (exact or finite-difference Jacobian):
//! RODAS4 and Steinebach's Rodas4P, Rodas4P2 and Rodas5P ([`RodasMethod`]), one stage loop
//! over their tableaus in rodas.f's transformed form, its stage linear algebra in nalgebra's
//! statically sized `SMatrix`/`SVector`.

use nalgebra::{Const, DimMin, SMatrix, SVector, LU};

use super::dp45::{Dp45Options, StepInfo};
use super::{all_finite, hermite, IntegrateError, Jacobian, Stats, Stepper};

mod tableau;

use tableau::{
    Tableau, MAX_STAGES, RODAS4P2_TABLEAU, RODAS4P_TABLEAU, RODAS4_TABLEAU, RODAS5P_TABLEAU,
};

/// The Rosenbrock methods of [`Rodas`]: all stiffly accurate and L-stable, with an embedded
/// estimate of one order lower.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RodasMethod {
    /// RODAS4 (Hairer & Wanner, rodas.f): 6 stages, order 4(3); cubic Hermite dense output.
    #[default]
    Rodas4,
    /// Rodas4P (Steinebach 1995): 6 stages, order 4(3), built against the order reduction
    /// of RODAS4 on stiff forced (Prothero–Robinson) problems; its own dense output.
    Rodas4P,
    /// Rodas4P2 (Steinebach 2020): Rodas4P with improved coefficients and dense output.
    Rodas4P2,
    /// Rodas5P (Steinebach 2023): 8 stages, order 5(4), no Prothero–Robinson order
    /// reduction, fourth-order dense output.
    Rodas5P,
}

impl RodasMethod {
    /// Its tableau.
    pub(super) const fn tableau(self) -> &'static Tableau {
        match self {
            RodasMethod::Rodas4 => &RODAS4_TABLEAU,
            RodasMethod::Rodas4P => &RODAS4P_TABLEAU,
            RodasMethod::Rodas4P2 => &RODAS4P2_TABLEAU,
            RodasMethod::Rodas5P => &RODAS5P_TABLEAU,
        }
    }

    /// Number of stages (right-hand-side evaluations per trial step, the first reused from
    /// the previous step's end).
    pub const fn stages(self) -> usize {
        self.tableau().stages
    }

    /// Order of the solution.
    pub const fn order(self) -> u32 {
        self.tableau().order
    }
}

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

/// Adaptive Rosenbrock stepper for stiff systems: RODAS4 by default ([`Rodas::new`]), or any
/// [`RodasMethod`] ([`Rodas::with_method`]); all L-stable and stiffly accurate, with an exact
/// Jacobian when the caller has one ([`Rodas::step_with_jacobian`]), else a
/// finite-difference one.
///
/// Each step solves s linear systems (s: the method's stages, 6 or 8) with `I/(γh) − J`,
/// one LU factorisation (nalgebra's, on a statically sized `SMatrix<f64, N, N>`) per trial
/// step, and evaluates the right-hand side s times. Without an exact Jacobian, `J = ∂f/∂y`
/// and `∂f/∂t` are forward differences at the step's start, recomputed once per accepted
/// step and reused by rejected trials: column j steps `y_j` by `δ_j = √ε·max(|y_j|,
/// atol_j/rtol)` (rounded so that `y_j + δ_j − y_j` is exact), the time by `√ε·max(|t|, h)`;
/// that is N + 1 RHS evaluations, counted in [`Stats::rhs_evals`] and once in
/// [`Stats::jacobian_evals`]. `f(t_new, y_new)` of an accepted step is the next step's first
/// stage. The dense output is the cubic Hermite interpolant for RODAS4 (third order, as
/// RODAS's own) and the method's own (stiffly accurate) interpolant for the others, or
/// Hermite for them too ([`Rodas::with_hermite_dense`]).
///
/// Step control uses the options of [`Dp45Options`] (tolerances, `h_init`, `h_min`,
/// `h_max`, `max_steps`, `safety`, `fac_min`, `fac_max`; `beta` is not used): the error
/// estimate is the embedded difference in the same weighted RMS norm, and the new step is
/// `h·clamp(safety·err^(−1/p), fac_min, fac_max)` (p: the method's order).
#[derive(Clone, Debug)]
pub struct Rodas<const N: usize> {
    opts: Dp45Options<N>,
    method: RodasMethod,
    hermite: bool,
    t: f64,
    y: [f64; N],
    f0: [f64; N],
    have_f0: bool,
    h: f64,
    rejected_last: bool,
    stats: Stats,
    // Dense output of the last accepted step: Hermite data at both ends, and the method's
    // interpolation coefficients q_r.
    t_old: f64,
    y_old: [f64; N],
    f_old: [f64; N],
    q: [[f64; N]; 3],
}

impl<const N: usize> Rodas<N>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    /// A RODAS4 stepper at `(t0, y0)` with the given options.
    pub fn new(opts: Dp45Options<N>, t0: f64, y0: [f64; N]) -> Self {
        Self::with_method(RodasMethod::Rodas4, opts, t0, y0)
    }

    /// A stepper of `method` at `(t0, y0)` with the given options.
    pub fn with_method(method: RodasMethod, opts: Dp45Options<N>, t0: f64, y0: [f64; N]) -> Self {
        Self {
            opts,
            method,
            hermite: method.tableau().dense_rows == 0,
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
            q: [[0.0; N]; 3],
        }
    }

    /// The method.
    pub fn method(&self) -> RodasMethod {
        self.method
    }

    /// The same stepper with the cubic Hermite dense output (`true`, RODAS4's) or the
    /// method's own (`false`; RODAS4 has none and keeps Hermite). Either serves the same
    /// steps: only [`Rodas::dense`] changes.
    pub fn with_hermite_dense(mut self, hermite: bool) -> Self {
        self.hermite = hermite || self.method.tableau().dense_rows == 0;
        self
    }

    /// Whether [`Rodas::dense`] is the cubic Hermite interpolant.
    pub fn hermite_dense(&self) -> bool {
        self.hermite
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

    /// One trial step of `hs` from the current point with the Jacobian `jac`: the new state,
    /// the embedded error estimate and the dense-output coefficients (s − 1 RHS
    /// evaluations), `None` when the stage matrix is singular or not finite.
    #[allow(clippy::type_complexity)]
    fn trial<F>(
        &self,
        f: &mut F,
        jac: &Jacobian<N>,
        hs: f64,
    ) -> Option<([f64; N], [f64; N], [[f64; N]; 3])>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
    {
        let tab = self.method.tableau();
        let st = tab.stages;
        let lu = stage_lu(&jac.dy, tab.gamma * hs)?;
        let t = self.t;
        let y = SVector::from(self.y);
        let mut k = [SVector::<f64, N>::zeros(); MAX_STAGES];
        for s in 0..st {
            // Stage argument and right-hand side.
            let mut rhs = if s == 0 {
                SVector::from(self.f0)
            } else {
                let mut ys = y;
                for (j, kj) in k.iter().enumerate().take(s) {
                    let a = tab.a[s][j];
                    if a != 0.0 {
                        ys.axpy(a, kj, 1.0);
                    }
                }
                SVector::from(f(t + tab.nodes[s] * hs, &ys.into()))
            };
            for (j, kj) in k.iter().enumerate().take(s) {
                rhs.axpy(tab.c[s][j] / hs, kj, 1.0);
            }
            if tab.d[s] != 0.0 {
                rhs.axpy(hs * tab.d[s], &jac.dt, 1.0);
            }
            // The factors are invertible (checked by `stage_lu`).
            lu.solve_mut(&mut rhs);
            k[s] = rhs;
        }
        // y_new = y + Σ a_sj k_j + k_s (the last stage's argument plus its k); the error
        // estimate is k_s.
        let last = st - 1;
        let mut y_new = y;
        for (j, kj) in k.iter().enumerate().take(last) {
            y_new.axpy(tab.a[last][j], kj, 1.0);
        }
        y_new += k[last];
        let mut q = [[0.0; N]; 3];
        for (r, qr) in q.iter_mut().enumerate().take(tab.dense_rows) {
            let mut v = SVector::<f64, N>::zeros();
            for (j, kj) in k.iter().enumerate().take(st) {
                v.axpy(tab.h[r][j], kj, 1.0);
            }
            *qr = v.into();
        }
        Some((y_new.into(), k[last].into(), q))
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
            self.stats.rhs_evals += self.method.stages() as u64 - 1;
            let (y_new, err_vec, q) =
                trial.unwrap_or(([f64::NAN; N], [f64::NAN; N], [[f64::NAN; N]; 3]));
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
            let expo = 1.0 / self.method.order() as f64;
            let fac = (self.opts.safety / libm::pow(err.max(1e-10), expo))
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
                self.q = q;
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

    /// Dense output of the last accepted step at time `t`: cubic Hermite on the step for
    /// RODAS4 (and with [`Rodas::with_hermite_dense`]), the method's own interpolant for the
    /// others.
    pub fn dense(&self, t: f64) -> [f64; N] {
        if self.t == self.t_old {
            return self.y;
        }
        if !self.hermite {
            let th = (t - self.t_old) / (self.t - self.t_old);
            let th1 = 1.0 - th;
            let mut out = [0.0; N];
            for (i, o) in out.iter_mut().enumerate() {
                // (1−θ)y₀ + θ(y₁ + (1−θ)(q₀ + θ(q₁ + θq₂))), q₂ = 0 with two rows.
                let inner = self.q[0][i] + th * (self.q[1][i] + th * self.q[2][i]);
                *o = th1 * self.y_old[i] + th * (self.y[i] + th1 * inner);
            }
            return out;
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

/// Integrates from `(t0, y0)` to `t_end` with RODAS4 ([`Rodas::new`]), calling `on_step(t, &y)`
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

#[cfg(test)]
mod tests;
