//! ODE integrators: adaptive Dormand–Prince 5(4) with dense output, the adaptive
//! Rosenbrock method RODAS4 for stiff systems ([`Rodas`]), and fixed-step RK4.
//!
//! All work on `[f64; N]` states with a right-hand side `FnMut(t, &y) -> dy/dt`, never
//! allocate, and count accepted steps, rejected steps, RHS and Jacobian evaluations in
//! [`Stats`].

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

/// Options of the adaptive Dormand–Prince 5(4) integrator.
///
/// The error test is `sqrt(mean((e_i / (atol_i + rtol·max(|y_i|, |y_new,i|)))²)) ≤ 1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dp45Options<const N: usize> {
    /// Relative tolerance (all components).
    pub rtol: f64,
    /// Absolute tolerance per component, in that component's unit.
    pub atol: [f64; N],
    /// Initial step; `None` (or ≤ 0) uses the Hairer–Nørsett–Wanner starting-step heuristic.
    pub h_init: Option<f64>,
    /// Smallest allowed step; a smaller required step is a [`IntegrateError::StepSizeUnderflow`].
    pub h_min: f64,
    /// Largest allowed step.
    pub h_max: f64,
    /// Maximum number of steps (accepted + rejected).
    pub max_steps: u64,
    /// Safety factor of the step-size update.
    pub safety: f64,
    /// Smallest step-size ratio per update.
    pub fac_min: f64,
    /// Largest step-size ratio per update.
    pub fac_max: f64,
    /// PI-control exponent β on the previous error (0 gives the standard controller).
    pub beta: f64,
}

impl<const N: usize> Dp45Options<N> {
    /// Options with the same absolute tolerance for every component and default step control.
    pub fn uniform(rtol: f64, atol: f64) -> Self {
        Self {
            rtol,
            atol: [atol; N],
            h_init: None,
            h_min: 1e-15,
            h_max: f64::INFINITY,
            max_steps: 10_000_000,
            safety: 0.9,
            fac_min: 0.2,
            fac_max: 10.0,
            beta: 0.04,
        }
    }
}

/// Defaults for the mirror state `[θ, ω, V_ap]`: rtol 1e-8, atol `[1e-10 rad, 1e-6 rad/s, 1e-6 V]`.
impl Default for Dp45Options<3> {
    fn default() -> Self {
        Self {
            atol: [1e-10, 1e-6, 1e-6],
            ..Self::uniform(1e-8, 1e-10)
        }
    }
}

// Dormand–Prince 5(4) tableau.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error coefficients b5 − b4.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output (Hairer's contd5).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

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

/// What one accepted Dormand–Prince step covered.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInfo {
    /// Start time of the step.
    pub t_old: f64,
    /// End time of the step (the stepper's new time).
    pub t_new: f64,
    /// Size of the step.
    pub h: f64,
}

/// Adaptive Dormand–Prince 5(4) stepper (FSAL, PI step-size control, dense output).
///
/// Call [`Dp45::step`] repeatedly; after each accepted step, [`Dp45::dense`] interpolates the
/// solution anywhere in `[t_old, t_new]` with the standard 4th-order continuous extension.
#[derive(Clone, Debug)]
pub struct Dp45<const N: usize> {
    opts: Dp45Options<N>,
    t: f64,
    y: [f64; N],
    k1: [f64; N],
    have_k1: bool,
    h: f64,
    err_old: f64,
    rejected_last: bool,
    stats: Stats,
    // Dense output of the last accepted step.
    t_old: f64,
    h_old: f64,
    rc: [[f64; N]; 5],
}

impl<const N: usize> Dp45<N> {
    /// A stepper at `(t0, y0)` with the given options.
    pub fn new(opts: Dp45Options<N>, t0: f64, y0: [f64; N]) -> Self {
        Self {
            opts,
            t: t0,
            y: y0,
            k1: [0.0; N],
            have_k1: false,
            h: opts.h_init.filter(|h| *h > 0.0).unwrap_or(0.0),
            err_old: 1e-4,
            rejected_last: false,
            stats: Stats::default(),
            t_old: t0,
            h_old: 0.0,
            rc: [y0; 5],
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

    /// The options in use.
    pub fn options(&self) -> &Dp45Options<N> {
        &self.opts
    }

    /// Restarts at `(t, y)` (e.g. after a discontinuity of the RHS), keeping options, counters
    /// and the current step-size proposal.
    pub fn reset(&mut self, t: f64, y: [f64; N]) {
        self.t = t;
        self.y = y;
        self.have_k1 = false;
        self.rejected_last = false;
        self.err_old = 1e-4;
    }

    fn scale(&self, i: usize, a: f64, b: f64) -> f64 {
        self.opts.atol[i] + self.opts.rtol * a.abs().max(b.abs())
    }

    fn initial_step<F: FnMut(f64, &[f64; N]) -> [f64; N]>(&mut self, f: &mut F, dir: f64) -> f64 {
        // Hairer, Nørsett & Wanner, Solving ODEs I, II.4 (order 5).
        let (t0, y0, f0) = (self.t, self.y, self.k1);
        let (mut dnf, mut dny) = (0.0, 0.0);
        for i in 0..N {
            let sk = self.scale(i, y0[i], y0[i]);
            dnf += (f0[i] / sk) * (f0[i] / sk);
            dny += (y0[i] / sk) * (y0[i] / sk);
        }
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
            1e-6
        } else {
            libm::sqrt(dny / dnf) * 0.01
        };
        h = h.min(self.opts.h_max);
        let y1 = comb(&y0, h * dir, &[(1.0, &f0)]);
        let f1 = f(t0 + h * dir, &y1);
        self.stats.rhs_evals += 1;
        let mut der2 = 0.0;
        for i in 0..N {
            let sk = self.scale(i, y0[i], y0[i]);
            let q = (f1[i] - f0[i]) / sk;
            der2 += q * q;
        }
        let der2 = libm::sqrt(der2) / h;
        let der12 = der2.max(libm::sqrt(dnf));
        let h1 = if der12 <= 1e-15 || !der12.is_finite() {
            (h * 1e-3).max(1e-6)
        } else {
            libm::pow(0.01 / der12, 0.2)
        };
        (100.0 * h)
            .min(h1)
            .min(self.opts.h_max)
            .max(self.opts.h_min)
    }

    /// Takes one accepted step toward `t_end` (never past it), retrying rejected trials.
    ///
    /// Returns what the step covered; errors leave the stepper at the last accepted point.
    pub fn step<F>(&mut self, f: &mut F, t_end: f64) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
    {
        let dir = if t_end >= self.t { 1.0 } else { -1.0 };
        if !self.have_k1 {
            self.k1 = f(self.t, &self.y);
            self.stats.rhs_evals += 1;
            if !all_finite(&self.k1) || !all_finite(&self.y) {
                return Err(IntegrateError::NonFinite { t: self.t });
            }
            self.have_k1 = true;
        }
        if self.h <= 0.0 {
            self.h = self.initial_step(f, dir);
        }
        let expo1 = 0.2 - self.opts.beta * 0.75;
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
            let (t, y, k1) = (self.t, self.y, self.k1);
            let k2 = f(t + C2 * hs, &comb(&y, hs, &[(A21, &k1)]));
            let k3 = f(t + C3 * hs, &comb(&y, hs, &[(A31, &k1), (A32, &k2)]));
            let k4 = f(
                t + C4 * hs,
                &comb(&y, hs, &[(A41, &k1), (A42, &k2), (A43, &k3)]),
            );
            let k5 = f(
                t + C5 * hs,
                &comb(&y, hs, &[(A51, &k1), (A52, &k2), (A53, &k3), (A54, &k4)]),
            );
            let y6 = comb(
                &y,
                hs,
                &[(A61, &k1), (A62, &k2), (A63, &k3), (A64, &k4), (A65, &k5)],
            );
            let k6 = f(t + hs, &y6);
            let t_new = if last { t_end } else { t + hs };
            let y_new = comb(
                &y,
                hs,
                &[(A71, &k1), (A73, &k3), (A74, &k4), (A75, &k5), (A76, &k6)],
            );
            let k7 = f(t_new, &y_new);
            self.stats.rhs_evals += 6;
            let mut err = 0.0;
            for i in 0..N {
                let e = hs
                    * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
                let sk = self.scale(i, y[i], y_new[i]);
                err += (e / sk) * (e / sk);
            }
            let err = libm::sqrt(err / N as f64);
            if !err.is_finite() || !all_finite(&y_new) || !all_finite(&k7) {
                // Treat as a huge error: shrink hard and retry.
                self.stats.rejected += 1;
                self.h = h * self.opts.fac_min;
                self.rejected_last = true;
                last_non_finite = true;
                continue;
            }
            last_non_finite = false;
            let fac11 = libm::pow(err, expo1);
            let fac = (fac11 / libm::pow(self.err_old, self.opts.beta)) / self.opts.safety;
            let fac = fac.clamp(1.0 / self.opts.fac_max, 1.0 / self.opts.fac_min);
            let h_new = h / fac;
            if err <= 1.0 {
                self.err_old = err.max(1e-4);
                self.stats.accepted += 1;
                // Dense-output coefficients.
                let mut rc = [[0.0; N]; 5];
                for i in 0..N {
                    let ydiff = y_new[i] - y[i];
                    let bspl = hs * k1[i] - ydiff;
                    rc[0][i] = y[i];
                    rc[1][i] = ydiff;
                    rc[2][i] = bspl;
                    rc[3][i] = ydiff - hs * k7[i] - bspl;
                    rc[4][i] = hs
                        * (D1 * k1[i]
                            + D3 * k3[i]
                            + D4 * k4[i]
                            + D5 * k5[i]
                            + D6 * k6[i]
                            + D7 * k7[i]);
                }
                self.rc = rc;
                self.t_old = t;
                self.h_old = hs;
                self.t = t_new;
                self.y = y_new;
                self.k1 = k7;
                let h_next = if self.rejected_last {
                    h_new.min(h)
                } else {
                    h_new
                };
                self.rejected_last = false;
                // Keep the proposal when the step was cut short to land on t_end.
                self.h = if last { h_next.max(self.h) } else { h_next };
                self.h = self.h.min(self.opts.h_max);
                return Ok(StepInfo {
                    t_old: t,
                    t_new,
                    h: hs,
                });
            } else {
                self.stats.rejected += 1;
                self.h = h / (fac11 / self.opts.safety).min(1.0 / self.opts.fac_min);
                self.rejected_last = true;
            }
        }
    }

    /// Dense output of the last accepted step at time `t` (meant for `t_old ≤ t ≤ t_new`).
    pub fn dense(&self, t: f64) -> [f64; N] {
        if self.h_old == 0.0 {
            return self.y;
        }
        let s = (t - self.t_old) / self.h_old;
        let s1 = 1.0 - s;
        let mut out = [0.0; N];
        for (i, o) in out.iter_mut().enumerate() {
            let r = |k: usize| self.rc[k][i];
            *o = r(0) + s * (r(1) + s1 * (r(2) + s * (r(3) + s1 * r(4))));
        }
        out
    }
}

/// An adaptive one-step integrator driven step by step with dense output: [`Dp45`] and
/// [`Rodas`] behind one interface, so that a simulation loop can take either.
pub trait Stepper<const N: usize> {
    /// Takes one accepted step toward `t_end` (never past it), retrying rejected trials.
    fn step<F>(&mut self, f: &mut F, t_end: f64) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N];
    /// Dense output of the last accepted step at `t` (meant for `t_old ≤ t ≤ t_new`).
    fn dense(&self, t: f64) -> [f64; N];
    /// Current time.
    fn t(&self) -> f64;
    /// Current state.
    fn y(&self) -> &[f64; N];
    /// Work counters so far.
    fn stats(&self) -> Stats;
}

impl<const N: usize> Stepper<N> for Dp45<N> {
    fn step<F>(&mut self, f: &mut F, t_end: f64) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
    {
        Dp45::step(self, f, t_end)
    }
    fn dense(&self, t: f64) -> [f64; N] {
        Dp45::dense(self, t)
    }
    fn t(&self) -> f64 {
        Dp45::t(self)
    }
    fn y(&self) -> &[f64; N] {
        Dp45::y(self)
    }
    fn stats(&self) -> Stats {
        Dp45::stats(self)
    }
}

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

// Index loops read as the textbook elimination.
#[allow(clippy::needless_range_loop)]
/// LU factorisation with partial pivoting of an `N × N` matrix, in place; `None` if singular.
fn lu<const N: usize>(mut a: [[f64; N]; N]) -> Option<([[f64; N]; N], [usize; N])> {
    let mut piv = [0usize; N];
    for (k, p) in piv.iter_mut().enumerate() {
        *p = k;
    }
    for k in 0..N {
        let mut m = k;
        for i in k + 1..N {
            if a[i][k].abs() > a[m][k].abs() {
                m = i;
            }
        }
        if !(a[m][k].abs() > 0.0 && a[m][k].is_finite()) {
            return None;
        }
        a.swap(k, m);
        piv.swap(k, m);
        for i in k + 1..N {
            let l = a[i][k] / a[k][k];
            a[i][k] = l;
            for j in k + 1..N {
                a[i][j] -= l * a[k][j];
            }
        }
    }
    Some((a, piv))
}

/// Solves `A x = b` with the factors of [`lu`].
#[allow(clippy::needless_range_loop)]
fn lu_solve<const N: usize>(f: &([[f64; N]; N], [usize; N]), b: &[f64; N]) -> [f64; N] {
    let (a, piv) = f;
    let mut x = [0.0; N];
    for i in 0..N {
        let mut s = b[piv[i]];
        for j in 0..i {
            s -= a[i][j] * x[j];
        }
        x[i] = s;
    }
    for i in (0..N).rev() {
        let mut s = x[i];
        for j in i + 1..N {
            s -= a[i][j] * x[j];
        }
        x[i] = s / a[i][i];
    }
    x
}

/// Adaptive Rosenbrock stepper RODAS4 (order 4(3), L-stable, stiffly accurate) for stiff
/// systems, with a finite-difference Jacobian.
///
/// Each step solves six linear systems with `I/(γh) − J` (γ = 1/4), one LU factorisation per
/// trial step, and evaluates the right-hand side 6 times. `J = ∂f/∂y` and `∂f/∂t` are
/// forward differences at the step's start, recomputed once per accepted step and reused by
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

impl<const N: usize> Rodas<N> {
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

    /// Forward-difference `∂f/∂y` (rows i, columns j) and `∂f/∂t` at the current point.
    #[allow(clippy::needless_range_loop)]
    fn jacobian<F>(&mut self, f: &mut F, h: f64) -> ([[f64; N]; N], [f64; N])
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
    {
        let sqrt_eps = libm::sqrt(f64::EPSILON);
        let (t, y, f0) = (self.t, self.y, self.f0);
        let mut jac = [[0.0; N]; N];
        for j in 0..N {
            let typical = if self.opts.rtol > 0.0 {
                self.opts.atol[j] / self.opts.rtol
            } else {
                1.0
            };
            let mut yj = y;
            yj[j] = y[j] + sqrt_eps * y[j].abs().max(typical).max(f64::MIN_POSITIVE);
            let d = yj[j] - y[j];
            let fj = f(t, &yj);
            for i in 0..N {
                jac[i][j] = (fj[i] - f0[i]) / d;
            }
        }
        let tt = t + sqrt_eps * t.abs().max(h.abs()).max(f64::MIN_POSITIVE);
        let dt = tt - t;
        let ft = f(tt, &y);
        let mut fx = [0.0; N];
        for i in 0..N {
            fx[i] = (ft[i] - f0[i]) / dt;
        }
        self.stats.rhs_evals += N as u64 + 1;
        self.stats.jacobian_evals += 1;
        (jac, fx)
    }

    /// Takes one accepted step toward `t_end` (never past it), retrying rejected trials.
    ///
    /// Returns what the step covered; errors leave the stepper at the last accepted point.
    #[allow(clippy::needless_range_loop)]
    pub fn step<F>(&mut self, f: &mut F, t_end: f64) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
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
        let mut jac_for: Option<([[f64; N]; N], [f64; N])> = None;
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
            let (jac, fx) = match jac_for {
                Some(j) => j,
                None => {
                    let j = self.jacobian(f, hs);
                    jac_for = Some(j);
                    j
                }
            };
            let mut e = [[0.0; N]; N];
            for i in 0..N {
                for j in 0..N {
                    e[i][j] = -jac[i][j];
                }
                e[i][i] += 1.0 / (R_GAMMA * hs);
            }
            let trial = lu(e).map(|fac| {
                let (t, y) = (self.t, self.y);
                let mut k = [[0.0; N]; 6];
                for s in 0..6 {
                    // Stage argument and right-hand side.
                    let fs = if s == 0 {
                        self.f0
                    } else {
                        let mut ys = y;
                        for (j, kj) in k.iter().enumerate().take(s) {
                            let a = R_A[s - 1][j];
                            if a != 0.0 {
                                for i in 0..N {
                                    ys[i] += a * kj[i];
                                }
                            }
                        }
                        f(t + R_C[(s - 1).min(3)] * hs, &ys)
                    };
                    let mut rhs = fs;
                    if s > 0 {
                        for (j, kj) in k.iter().enumerate().take(s) {
                            let c = R_CC[s - 1][j] / hs;
                            for i in 0..N {
                                rhs[i] += c * kj[i];
                            }
                        }
                    }
                    if s < 4 {
                        for i in 0..N {
                            rhs[i] += hs * R_D[s] * fx[i];
                        }
                    }
                    k[s] = lu_solve(&fac, &rhs);
                }
                // y_new = y + Σ a5j k_j + k5 + k6; the error estimate is k6.
                let mut y_new = y;
                for (j, kj) in k.iter().enumerate().take(5) {
                    for i in 0..N {
                        y_new[i] += R_A[4][j] * kj[i];
                    }
                }
                for i in 0..N {
                    y_new[i] += k[5][i];
                }
                (y_new, k[5])
            });
            self.stats.rhs_evals += 5;
            let (y_new, err_vec) = match trial {
                Some(v) => v,
                None => ([f64::NAN; N], [f64::NAN; N]),
            };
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

impl<const N: usize> Stepper<N> for Rodas<N> {
    fn step<F>(&mut self, f: &mut F, t_end: f64) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
    {
        Rodas::step(self, f, t_end)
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
    mut f: F,
    t0: f64,
    y0: [f64; N],
    t_end: f64,
    opts: Dp45Options<N>,
    mut on_step: O,
) -> Result<([f64; N], Stats), (IntegrateError, Stats)>
where
    F: FnMut(f64, &[f64; N]) -> [f64; N],
    O: FnMut(f64, &[f64; N]),
{
    let mut s = Rodas::new(opts, t0, y0);
    while s.t() != t_end {
        match s.step(&mut f, t_end) {
            Ok(_) => on_step(s.t(), s.y()),
            Err(e) => return Err((e, s.stats())),
        }
    }
    Ok((*s.y(), s.stats()))
}

/// Integrates from `(t0, y0)` to `t_end` with Dormand–Prince 5(4), calling
/// `on_step(t, &y)` after every accepted step; returns the final state and the counters.
pub fn dp45_integrate<const N: usize, F, O>(
    mut f: F,
    t0: f64,
    y0: [f64; N],
    t_end: f64,
    opts: Dp45Options<N>,
    mut on_step: O,
) -> Result<([f64; N], Stats), (IntegrateError, Stats)>
where
    F: FnMut(f64, &[f64; N]) -> [f64; N],
    O: FnMut(f64, &[f64; N]),
{
    let mut s = Dp45::new(opts, t0, y0);
    while s.t() != t_end {
        match s.step(&mut f, t_end) {
            Ok(_) => on_step(s.t(), s.y()),
            Err(e) => return Err((e, s.stats())),
        }
    }
    Ok((*s.y(), s.stats()))
}

/// One classical Runge–Kutta 4 step of size `h` from `(t, y)`; `k1 = f(t, y)` is passed in.
pub fn rk4_step_with<const N: usize, F>(
    f: &mut F,
    t: f64,
    y: &[f64; N],
    k1: &[f64; N],
    h: f64,
) -> [f64; N]
where
    F: FnMut(f64, &[f64; N]) -> [f64; N],
{
    let k2 = f(t + 0.5 * h, &comb(y, h, &[(0.5, k1)]));
    let k3 = f(t + 0.5 * h, &comb(y, h, &[(0.5, &k2)]));
    let k4 = f(t + h, &comb(y, h, &[(1.0, &k3)]));
    comb(
        y,
        h,
        &[
            (1.0 / 6.0, k1),
            (1.0 / 3.0, &k2),
            (1.0 / 3.0, &k3),
            (1.0 / 6.0, &k4),
        ],
    )
}

/// One classical Runge–Kutta 4 step of size `h` from `(t, y)` (4 RHS evaluations).
pub fn rk4_step<const N: usize, F>(f: &mut F, t: f64, y: &[f64; N], h: f64) -> [f64; N]
where
    F: FnMut(f64, &[f64; N]) -> [f64; N],
{
    let k1 = f(t, y);
    rk4_step_with(f, t, y, &k1, h)
}

/// Integrates from `(t0, y0)` to `t_end` with RK4 in `n` equal steps, calling
/// `on_step(t, &y)` after each; stops with [`IntegrateError::NonFinite`] on NaN/inf.
pub fn rk4_integrate<const N: usize, F, O>(
    mut f: F,
    t0: f64,
    y0: [f64; N],
    t_end: f64,
    n: u64,
    mut on_step: O,
) -> Result<([f64; N], Stats), (IntegrateError, Stats)>
where
    F: FnMut(f64, &[f64; N]) -> [f64; N],
    O: FnMut(f64, &[f64; N]),
{
    let n = n.max(1);
    let h = (t_end - t0) / n as f64;
    let mut y = y0;
    let mut stats = Stats::default();
    for i in 0..n {
        let t = t0 + h * i as f64;
        y = rk4_step(&mut f, t, &y, h);
        stats.accepted += 1;
        stats.rhs_evals += 4;
        let t_new = if i + 1 == n { t_end } else { t + h };
        if !all_finite(&y) {
            return Err((IntegrateError::NonFinite { t: t_new }, stats));
        }
        on_step(t_new, &y);
    }
    Ok((y, stats))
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

    #[test]
    fn dp45_dense_output() {
        let opts = Dp45Options::<2>::uniform(1e-10, 1e-12);
        let mut s = Dp45::new(opts, 0.0, [1.0, 0.0]);
        let mut f = osc;
        let mut worst: f64 = 0.0;
        while s.t() < 6.0 {
            let info = s.step(&mut f, 6.0).unwrap();
            for k in 0..=4 {
                let t = info.t_old + (info.t_new - info.t_old) * k as f64 / 4.0;
                let y = s.dense(t);
                worst = worst.max((y[0] - libm::cos(t)).abs());
            }
        }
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
        let mut s = Rodas::new(opts, 0.0, [1.0, 0.0]);
        let mut f = osc;
        let mut worst: f64 = 0.0;
        while s.t() < 6.0 {
            let info = s.step(&mut f, 6.0).unwrap();
            for k in 0..=4 {
                let t = info.t_old + (info.t_new - info.t_old) * k as f64 / 4.0;
                worst = worst.max((s.dense(t)[0] - libm::cos(t)).abs());
            }
        }
        assert!(worst < 1e-7, "{worst}");
        let opts = Dp45Options::<1>::uniform(1e-8, 1e-10);
        let r = rodas_integrate(|_, y| [y[0] * y[0]], 0.0, [1.0], 2.0, opts, |_, _| {});
        assert!(r.is_err(), "{r:?}");
    }

    #[test]
    fn lu_solves_with_pivoting_and_refuses_singular() {
        let a = [[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]];
        let f = lu(a).unwrap();
        let x = lu_solve(&f, &[5.0, 3.0, 6.0]);
        for i in 0..3 {
            let r: f64 = (0..3).map(|j| a[i][j] * x[j]).sum();
            assert!((r - [5.0, 3.0, 6.0][i]).abs() < 1e-14, "{x:?}");
        }
        assert!(lu([[1.0, 2.0], [2.0, 4.0]]).is_none());
    }

    #[test]
    fn hermite_is_exact_for_cubics() {
        let p = |t: f64| [t * t * t - t];
        let d = |t: f64| [3.0 * t * t - 1.0];
        let y = hermite(0.0, &p(0.0), &d(0.0), 2.0, &p(2.0), &d(2.0), 0.7);
        assert!((y[0] - p(0.7)[0]).abs() < 1e-14);
    }
}
