//! Adaptive Dormand–Prince 5(4): options, tableau, the FSAL stepper with dense output.

use super::{all_finite, comb, IntegrateError, Stats, Stepper};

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
/// Integrates from `(t0, y0)` to `t_end` with Dormand–Prince 5(4), calling
/// `on_step(t, &y)` after every accepted step; returns the final state and the counters.
pub fn dp45_integrate<const N: usize, F, O>(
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
{
    super::drive(Dp45::new(opts, t0, y0), f, t_end, on_step)
}
