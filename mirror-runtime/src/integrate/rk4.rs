//! Fixed-step classical Runge–Kutta 4.

use super::{all_finite, comb, IntegrateError, Stats};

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
