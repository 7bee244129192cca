//! How fast Taylor coefficients grow, and the truncation error that growth implies.
//!
//! Near a singular point at distance ρ the coefficients of a Taylor series behave like
//! `c_k ≈ A·k^g·ρ^(−k)`: g = 0 for a simple pole, −1 for a logarithm, −3/2 for a square root.
//! A root test on one coefficient, `|c_k|^(−1/k) = ρ·(A·k^g)^(−1/k)`, is off by the factor
//! `k^(−g/k)` (15 % at k = 40 for a square root), and a truncation estimate from the last
//! terms misses the tail's `1/(1 − h/ρ)`. [`Growth`] fits `ln|c_k| = a + b·k + g·ln k` over the
//! trusted upper coefficients instead, raises `a` until every fitted coefficient lies under
//! the envelope, and bounds the remainder by summing the envelope.

use super::Series;

/// A coefficient enters the fit when its rounding bound is below this fraction of its value.
const FIT_TRUST: f64 = 0.1;

/// The fitted exponent of `k` is kept in this range (a double pole is 1, `(1 − x)^(5/2)` is
/// −3.5); outside it a fit is noise, and `b` is refitted with `g` at the bound.
const G_RANGE: (f64, f64) = (-4.0, 3.0);

/// The envelope's extrapolation beyond the known coefficients is taken this many times over:
/// the subleading terms of `c_k` (`1 + α₁/k + …`) bend the true growth away from the fitted
/// line by a few per cent over the next few dozen orders.
const EXTRAPOLATION_MARGIN: f64 = 2.0;

/// An upper envelope `|c_k| ≤ exp(a + b·k + g·ln k)` of a series' coefficients, with the
/// radius of convergence `ρ = exp(−b)` it implies.
#[derive(Clone, Debug, PartialEq)]
pub struct Growth {
    /// Log-magnitude offset (raised so that every fitted coefficient lies under the envelope).
    pub a: f64,
    /// Growth per order: `−ln ρ`.
    pub b: f64,
    /// Power of `k`.
    pub g: f64,
    /// Coefficients below this index are known (trusted or exactly zero); the envelope stands
    /// in for every other one.
    pub known: usize,
    /// How many coefficients the fit used.
    pub points: usize,
}

impl Growth {
    /// The radius of convergence the envelope implies.
    pub fn rho(&self) -> f64 {
        (-self.b).exp()
    }

    /// Fits the envelope of `s`'s coefficients, its growth at least that of a singular point
    /// at distance `cap` (a located singular point: the coefficients must grow at least that
    /// fast eventually, even where the computed ones do not show it yet).
    pub fn fit(s: &Series, cap: f64) -> Growth {
        let usable = |k: usize| k < s.valid && s.c[k] != 0.0 && s.e[k] <= FIT_TRUST * s.c[k].abs();
        // Known: every coefficient up to the first that is neither trusted nor an exact zero.
        let known = (0..s.valid)
            .find(|&k| !(usable(k) || (s.c[k] == 0.0 && s.e[k] == 0.0)))
            .unwrap_or(s.valid);
        let pts: Vec<(f64, f64)> = (1..known)
            .filter(|&k| usable(k))
            .map(|k| (k as f64, s.c[k].abs().ln()))
            .collect();
        let cap_b = if cap.is_finite() && cap > 0.0 {
            -cap.ln()
        } else {
            f64::NEG_INFINITY
        };
        if pts.len() < 3 {
            // Too few coefficients to fit. A polynomial (every coefficient known, the last
            // ones exact zeros) has no tail; otherwise the root test on the known ones, at
            // least the cap's growth; with nothing known, no bound at all.
            let (a, b) = if known == s.valid && pts.iter().all(|p| p.0 < known as f64 - 1.0) {
                (f64::NEG_INFINITY, f64::NEG_INFINITY)
            } else if pts.is_empty() {
                (f64::INFINITY, cap_b)
            } else {
                let b = pts.iter().map(|&(k, l)| l / k).fold(cap_b, f64::max);
                let a = pts.iter().map(|&(k, l)| l - b * k).fold(0.0, f64::max);
                (a, b)
            };
            return Growth {
                a,
                b,
                g: 0.0,
                known,
                points: pts.len(),
            };
        }
        // The upper half of the coefficients (at least 6) is the asymptotic regime.
        let kmax = pts.last().map_or(1.0, |p| p.0);
        let mut window: Vec<(f64, f64)> =
            pts.iter().copied().filter(|p| p.0 >= kmax / 2.0).collect();
        if window.len() < 6 {
            window = pts[pts.len().saturating_sub(6)..].to_vec();
        }
        let (mut b, mut g) = least_squares(&window, None);
        if !(G_RANGE.0..=G_RANGE.1).contains(&g) || !b.is_finite() {
            g = g.clamp(G_RANGE.0, G_RANGE.1);
            b = least_squares(&window, Some(g)).0;
        }
        if b < cap_b {
            b = cap_b;
        }
        let a = window
            .iter()
            .map(|&(k, l)| l - b * k - g * k.ln())
            .fold(f64::NEG_INFINITY, f64::max);
        Growth {
            a,
            b,
            g,
            known,
            points: window.len(),
        }
    }

    /// The envelope's bound on `|c_k|`, as a natural logarithm.
    fn ln_bound(&self, k: usize) -> f64 {
        self.a + self.b * k as f64 + self.g * (k.max(1) as f64).ln()
    }

    /// A bound on the remainder `|Σ_{k ≥ n} c_k·k!/(k − m)!·h^(k − m)|` of the `m`-th
    /// derivative's series truncated after the coefficients `c[..n]` of `s`, at `|h|`: the
    /// known coefficients' magnitudes (plus their rounding bounds), then the envelope, summed
    /// until its terms are negligible. Infinite at and beyond the radius of convergence.
    pub fn tail(&self, s: &Series, n: usize, m: usize, h: f64) -> f64 {
        let h = h.abs();
        if h == 0.0 {
            return 0.0;
        }
        let falling = |k: usize| -> f64 { (0..m).map(|j| (k - j) as f64).product() };
        let mut sum = 0.0;
        for k in n.max(m)..self.known {
            sum += (s.c[k].abs() + s.e[k]) * falling(k) * h.powi((k - m) as i32);
        }
        if self.a == f64::NEG_INFINITY {
            return sum;
        }
        let q = self.b + h.ln();
        if q >= 0.0 {
            return f64::INFINITY;
        }
        let ln_h = h.ln();
        let first = n.max(m).max(self.known);
        let mut k = first;
        loop {
            let ln_falling: f64 = (0..m).map(|j| ((k - j) as f64).ln()).sum();
            let t = EXTRAPOLATION_MARGIN
                * (self.ln_bound(k) + ln_falling + (k - m) as f64 * ln_h).exp();
            sum += t;
            // Past the peak of k^(g+m)·e^(qk), the rest is below a geometric series.
            let ratio = ((self.g + m as f64) / k as f64 + q).exp();
            if ratio < 1.0 && t <= 1e-20 * sum.max(f64::MIN_POSITIVE) {
                break;
            }
            if ratio < 1.0 && k > first + 200 {
                sum += t * ratio / (1.0 - ratio);
                break;
            }
            k += 1;
            if k > first + 1_000_000 {
                return f64::INFINITY;
            }
        }
        sum
    }
}

/// Least squares of `l = a + b·k + g·ln k` over `pts` (`g` fixed when given): (b, g).
fn least_squares(pts: &[(f64, f64)], g: Option<f64>) -> (f64, f64) {
    match g {
        Some(g) => {
            let n = pts.len() as f64;
            let ys: Vec<(f64, f64)> = pts.iter().map(|&(k, l)| (k, l - g * k.ln())).collect();
            let mk = ys.iter().map(|p| p.0).sum::<f64>() / n;
            let my = ys.iter().map(|p| p.1).sum::<f64>() / n;
            let sxy: f64 = ys.iter().map(|p| (p.0 - mk) * (p.1 - my)).sum();
            let sxx: f64 = ys.iter().map(|p| (p.0 - mk).powi(2)).sum();
            (if sxx > 0.0 { sxy / sxx } else { 0.0 }, g)
        }
        None => {
            // Normal equations of the 3-parameter fit, solved by Cramer's rule.
            let mut m = [[0.0f64; 3]; 3];
            let mut r = [0.0f64; 3];
            for &(k, l) in pts {
                let x = [1.0, k, k.ln()];
                for i in 0..3 {
                    for j in 0..3 {
                        m[i][j] += x[i] * x[j];
                    }
                    r[i] += x[i] * l;
                }
            }
            let det = |m: &[[f64; 3]; 3]| {
                m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                    - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                    + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
            };
            let d = det(&m);
            let col = |c: usize| {
                let mut t = m;
                for i in 0..3 {
                    t[i][c] = r[i];
                }
                det(&t) / d
            };
            (col(1), col(2))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(c: Vec<f64>) -> Series {
        let n = c.len();
        Series {
            c,
            e: vec![0.0; n],
            valid: n,
        }
    }

    /// √(1 − x/ρ): c_k ~ k^(−3/2)·ρ^(−k). The root test on c_40 says 1.15ρ; the fit says ρ.
    #[test]
    fn square_root_radius_within_two_percent() {
        let rho = 0.048;
        let mut c = vec![1.0];
        for k in 1..64 {
            // Binomial coefficients of (1 − x/ρ)^(1/2).
            let prev: f64 = c[k - 1];
            c.push(prev * ((k as f64 - 1.0) - 0.5) / k as f64 / rho);
        }
        let s = series(c.clone());
        let root = c[40].abs().powf(-1.0 / 40.0);
        assert!(root > 1.1 * rho, "root test {root}");
        let g = Growth::fit(&s, f64::INFINITY);
        assert!((g.rho() / rho - 1.0).abs() < 0.02, "fit {}", g.rho());
        assert!((g.g + 1.5).abs() < 0.1, "power {}", g.g);
        // The tail bound covers the true remainder at 87 % of the radius (true tail: the sum
        // of the binomial coefficients' magnitudes past 40 terms).
        let h = 0.87 * rho;
        let truth: f64 = (40..64).map(|k| c[k].abs() * h.powi(k as i32)).sum();
        let bound = g.tail(&s, 40, 0, h);
        assert!(bound >= truth, "bound {bound:e} < truth {truth:e}");
        assert!(g.tail(&s, 40, 0, 1.01 * rho).is_infinite());
    }

    /// A located singular point closer than the coefficients show steepens the envelope.
    #[test]
    fn cap_steepens_the_growth() {
        let s = series((0..40).map(|k| 0.5f64.powi(k)).collect());
        assert!((Growth::fit(&s, f64::INFINITY).rho() - 2.0).abs() < 1e-9);
        assert!((Growth::fit(&s, 1.0).rho() - 1.0).abs() < 1e-12);
    }

    /// A polynomial has no tail.
    #[test]
    fn polynomial_has_no_tail() {
        let s = series(vec![1.0, 2.0, 0.0, 0.0, 0.0, 0.0]);
        let g = Growth::fit(&s, f64::INFINITY);
        assert_eq!(g.tail(&s, 2, 0, 0.5), 0.0);
    }
}
