//! Truncated Taylor series on the graph, removable singularities, and series branches.
//!
//! Closed forms such as `ln(1 + aθ)/θ` are 0/0 at a point where their limit is finite. This
//! module finds such points (zeros of denominators inside an interval), proves the limit
//! finite by computing the Taylor series there (series arithmetic that divides out the
//! common valuation of numerator and denominator), and chooses a radius within which the
//! truncated series replaces the closed form: large enough that the closed form is accurate
//! outside it, small enough that the truncation error stays at the working precision.

// Series recurrences index several coefficient arrays at related offsets; explicit index
// loops read like the textbook formulas.
#![allow(clippy::needless_range_loop)]

use std::collections::HashMap;

use crate::graph::{Graph, Node, NodeId, SymbolId};
use crate::program::Func;

mod branch;
mod growth;
mod locate;
mod verify;

pub use branch::{
    breakdown_points, design_branch, BranchTarget, Breakdown, BreakdownKind, PointEval,
    SeriesBranch,
};
pub use growth::Growth;

/// Why a series could not be formed at a point.
#[derive(Clone, Debug, PartialEq)]
pub enum SeriesError {
    /// A denominator vanishes to higher order than its numerator: a genuine pole.
    Pole,
    /// A function is not analytic there (e.g. `ln`, `sqrt` or `abs` at 0).
    NotAnalytic(&'static str),
    /// A symbol other than the expansion variable appears.
    FreeSymbol(String),
    /// The expression still contains unexpanded kernels.
    Unexpanded,
    /// No series branch at a removable point agrees with the closed form where they meet.
    NoBranch {
        /// The removable point.
        center: f64,
        /// What went wrong, in words.
        reason: String,
    },
}

impl std::fmt::Display for SeriesError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SeriesError::Pole => {
                f.write_str("a denominator vanishes faster than its numerator (a pole)")
            }
            SeriesError::NotAnalytic(w) => write!(f, "`{w}` is not analytic at this point"),
            SeriesError::FreeSymbol(s) => write!(f, "free symbol `{s}` in a series expansion"),
            SeriesError::Unexpanded => f.write_str("unexpanded kernel in a series expansion"),
            SeriesError::NoBranch { center, reason } => write!(
                f,
                "no accurate series branch at the removable point θ = {center:.6e}: {reason}"
            ),
        }
    }
}

/// Unit roundoff of the f64 arithmetic the coefficients are computed in.
const U: f64 = f64::EPSILON / 2.0;

/// A coefficient is indistinguishable from zero when it is within this many of its rounding
/// bounds of zero.
const ZERO_BOUNDS: f64 = 4.0;

/// A truncated power series `Σ c[k]·h^k`; coefficients at index ≥ `valid` are unknown.
///
/// Every coefficient carries a running bound on its accumulated rounding error (`e`), so that
/// a coefficient computed by cancellation (the high orders of `sin(θ + p)/(θ + p)` about
/// θ = 0 are differences of terms growing like `p⁻ᵏ`) is known to be noise and is never taken
/// for a genuine value or a genuine zero.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Coefficients (length = the working order).
    pub c: Vec<f64>,
    /// Absolute rounding-error bound of each coefficient (first order, running error analysis).
    pub e: Vec<f64>,
    /// How many leading coefficients are structurally known (truncation, not rounding).
    pub valid: usize,
}

/// `Σ_{i+j=k} a_i·b_j` for `k < n` with its rounding bound: (products, bounds).
fn convolve(a: &[f64], ea: &[f64], b: &[f64], eb: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut c = vec![0.0; n];
    let mut e = vec![0.0; n];
    let mut abs = vec![0.0; n];
    for i in 0..n {
        if a[i] == 0.0 && ea[i] == 0.0 {
            continue;
        }
        for j in 0..n - i {
            c[i + j] += a[i] * b[j];
            abs[i + j] += (a[i] * b[j]).abs();
            e[i + j] += a[i].abs() * eb[j] + ea[i] * b[j].abs() + ea[i] * eb[j];
        }
    }
    for k in 0..n {
        e[k] += (k + 2) as f64 * U * abs[k];
    }
    (c, e)
}

impl Series {
    fn constant(x: f64, n: usize) -> Self {
        let mut c = vec![0.0; n];
        c[0] = x;
        Series {
            c,
            e: vec![0.0; n],
            valid: n,
        }
    }

    fn n(&self) -> usize {
        self.c.len()
    }

    /// Whether coefficient `k` is indistinguishable from zero given its rounding bound.
    fn is_noise(&self, k: usize) -> bool {
        self.c[k] == 0.0 || self.c[k].abs() <= ZERO_BOUNDS * self.e[k]
    }

    /// Whether coefficient `k` is known to at least six significant digits.
    pub fn trusted(&self, k: usize) -> bool {
        k < self.valid && self.c[k] != 0.0 && self.e[k] <= 1e-6 * self.c[k].abs()
    }

    /// Index of the first coefficient that is not (numerically) zero.
    ///
    /// A coefficient is zero when it is within a few rounding bounds of zero, or when it is
    /// negligible (relative 1e-13) at the length `r = min(scale, ρ)`, where ρ is a root-test
    /// estimate of the radius of convergence. Only trusted coefficients enter ρ and the
    /// magnitude: noise in the high orders must not make a genuine c₀ look negligible.
    fn valuation(&self, scale: f64) -> usize {
        let rho = (1..self.valid.min(24))
            .filter(|&j| self.trusted(j))
            .map(|j| self.c[j].abs().powf(-1.0 / j as f64))
            .fold(f64::INFINITY, f64::min);
        let r = scale.min(rho);
        let mag = (0..self.valid)
            .filter(|&j| self.trusted(j))
            .map(|j| self.c[j].abs() * r.powi(j as i32))
            .fold(0.0, f64::max);
        (0..self.valid)
            .find(|&k| !self.is_noise(k) && self.c[k].abs() * r.powi(k as i32) > 1e-13 * mag)
            .unwrap_or(self.valid)
    }

    fn add(&self, o: &Series, sign: f64) -> Series {
        let c: Vec<f64> = self.c.iter().zip(&o.c).map(|(a, b)| a + sign * b).collect();
        let e = (0..c.len())
            .map(|k| self.e[k] + o.e[k] + U * c[k].abs())
            .collect();
        Series {
            c,
            e,
            valid: self.valid.min(o.valid),
        }
    }

    fn scale(&self, k: f64) -> Series {
        let c: Vec<f64> = self.c.iter().map(|a| a * k).collect();
        let e = (0..c.len())
            .map(|i| self.e[i] * k.abs() + U * c[i].abs())
            .collect();
        Series {
            c,
            e,
            valid: self.valid,
        }
    }

    fn mul(&self, o: &Series, scale: f64) -> Series {
        let n = self.n();
        let (c, e) = convolve(&self.c, &self.e, &o.c, &o.e, n);
        let valid = (self.valid + o.valuation(scale))
            .min(o.valid + self.valuation(scale))
            .min(n);
        Series { c, e, valid }
    }

    fn div(&self, o: &Series, scale: f64) -> Result<Series, SeriesError> {
        let n = self.n();
        let v = o.valuation(scale);
        if v >= o.valid {
            return Err(SeriesError::Pole);
        }
        if v > 0 {
            // The numerator must vanish to the same order: otherwise this is a pole.
            let va = self.valuation(scale);
            if va < v {
                return Err(SeriesError::Pole);
            }
        }
        let (a, ea) = (&self.c[v..], &self.e[v..]);
        let (b, eb) = (&o.c[v..], &o.e[v..]);
        let m = n - v;
        let mut q = vec![0.0; n];
        let mut eq = vec![0.0; n];
        let b0 = b[0].abs();
        for k in 0..m {
            let mut s = a[k];
            let mut es = ea[k];
            let mut abs = a[k].abs();
            for j in 1..=k {
                s -= b[j] * q[k - j];
                abs += (b[j] * q[k - j]).abs();
                es += b[j].abs() * eq[k - j] + eb[j] * q[k - j].abs();
            }
            q[k] = s / b[0];
            eq[k] = (es + (k + 2) as f64 * U * abs) / b0 + q[k].abs() * (eb[0] / b0 + U);
        }
        let valid = self.valid.min(o.valid).saturating_sub(v).min(m);
        Ok(Series { c: q, e: eq, valid })
    }

    /// The derivative series (one fewer valid coefficient).
    pub fn derivative(&self) -> Series {
        let n = self.n();
        let mut c = vec![0.0; n];
        let mut e = vec![0.0; n];
        for k in 0..n - 1 {
            c[k] = (k + 1) as f64 * self.c[k + 1];
            e[k] = (k + 1) as f64 * self.e[k + 1] + U * c[k].abs();
        }
        Series {
            c,
            e,
            valid: self.valid.saturating_sub(1),
        }
    }

    /// The antiderivative with constant term `c0` (bound `e0`).
    fn integral(&self, c0: f64, e0: f64) -> Series {
        let n = self.n();
        let mut c = vec![0.0; n];
        let mut e = vec![0.0; n];
        c[0] = c0;
        e[0] = e0;
        for k in 1..n {
            c[k] = self.c[k - 1] / k as f64;
            e[k] = self.e[k - 1] / k as f64 + U * c[k].abs();
        }
        Series {
            c,
            e,
            valid: (self.valid + 1).min(n),
        }
    }

    /// exp of a series.
    fn exp(&self) -> Series {
        let n = self.n();
        let mut x = vec![0.0; n];
        let mut ex = vec![0.0; n];
        x[0] = self.c[0].exp();
        ex[0] = x[0] * (self.e[0] + U);
        for k in 1..n {
            let (mut s, mut es, mut abs) = (0.0, 0.0, 0.0);
            for j in 1..=k {
                let jc = j as f64 * self.c[j];
                s += jc * x[k - j];
                abs += (jc * x[k - j]).abs();
                es += j as f64 * (self.c[j].abs() * ex[k - j] + self.e[j] * x[k - j].abs());
            }
            x[k] = s / k as f64;
            ex[k] = (es + (k + 3) as f64 * U * abs) / k as f64;
        }
        Series {
            c: x,
            e: ex,
            valid: self.valid,
        }
    }

    fn ln(&self) -> Result<Series, SeriesError> {
        let a0 = self.c[0];
        if a0 <= 0.0 || self.valid == 0 || self.is_noise(0) {
            return Err(SeriesError::NotAnalytic("ln"));
        }
        let n = self.n();
        let rel0 = self.e[0] / a0 + U;
        let mut l = vec![0.0; n];
        let mut el = vec![0.0; n];
        l[0] = a0.ln();
        el[0] = self.e[0] / a0 + U * l[0].abs();
        for k in 1..n {
            let (mut s, mut es, mut abs) = (0.0, 0.0, 0.0);
            for j in 1..k {
                let jl = j as f64 * l[j];
                s += jl * self.c[k - j];
                abs += (jl * self.c[k - j]).abs();
                es += j as f64 * (l[j].abs() * self.e[k - j] + el[j] * self.c[k - j].abs());
            }
            let kf = k as f64;
            l[k] = (self.c[k] - s / kf) / a0;
            let es = self.e[k] + es / kf + (k + 3) as f64 * U * (self.c[k].abs() + abs / kf);
            el[k] = es / a0 + l[k].abs() * rel0;
        }
        Ok(Series {
            c: l,
            e: el,
            valid: self.valid,
        })
    }

    /// (sin, cos) or, with `hyperbolic`, (sinh, cosh) of a series.
    fn sin_cos(&self, hyperbolic: bool) -> (Series, Series) {
        let n = self.n();
        let mut s = vec![0.0; n];
        let mut c = vec![0.0; n];
        let mut es = vec![0.0; n];
        let mut ec = vec![0.0; n];
        let a0 = self.c[0];
        if hyperbolic {
            s[0] = a0.sinh();
            c[0] = a0.cosh();
        } else {
            s[0] = a0.sin();
            c[0] = a0.cos();
        }
        es[0] = c[0].abs() * self.e[0] + U * s[0].abs();
        ec[0] = s[0].abs() * self.e[0] + U * c[0].abs();
        let sign = if hyperbolic { 1.0 } else { -1.0 };
        for k in 1..n {
            let (mut ss, mut cc) = (0.0, 0.0);
            let (mut ess, mut ecc) = (0.0, 0.0);
            let (mut as_, mut ac) = (0.0, 0.0);
            for j in 1..=k {
                let ja = j as f64 * self.c[j];
                let ej = j as f64 * self.e[j];
                ss += ja * c[k - j];
                cc += ja * s[k - j];
                as_ += (ja * c[k - j]).abs();
                ac += (ja * s[k - j]).abs();
                ess += ja.abs() * ec[k - j] + ej * c[k - j].abs();
                ecc += ja.abs() * es[k - j] + ej * s[k - j].abs();
            }
            let kf = k as f64;
            s[k] = ss / kf;
            c[k] = sign * cc / kf;
            es[k] = (ess + (k + 3) as f64 * U * as_) / kf;
            ec[k] = (ecc + (k + 3) as f64 * U * ac) / kf;
        }
        (
            Series {
                c: s,
                e: es,
                valid: self.valid,
            },
            Series {
                c,
                e: ec,
                valid: self.valid,
            },
        )
    }

    fn sqrt(&self) -> Result<Series, SeriesError> {
        let a0 = self.c[0];
        if a0 <= 0.0 || self.is_noise(0) {
            return Err(SeriesError::NotAnalytic("sqrt"));
        }
        let n = self.n();
        let mut r = vec![0.0; n];
        let mut er = vec![0.0; n];
        r[0] = a0.sqrt();
        er[0] = self.e[0] / (2.0 * r[0]) + U * r[0];
        let rel0 = er[0] / r[0] + U;
        for k in 1..n {
            let (mut s, mut es, mut abs) = (self.c[k], self.e[k], self.c[k].abs());
            for j in 1..k {
                s -= r[j] * r[k - j];
                abs += (r[j] * r[k - j]).abs();
                es += r[j].abs() * er[k - j] + er[j] * r[k - j].abs();
            }
            r[k] = s / (2.0 * r[0]);
            er[k] = (es + (k + 2) as f64 * U * abs) / (2.0 * r[0]) + r[k].abs() * rel0;
        }
        Ok(Series {
            c: r,
            e: er,
            valid: self.valid,
        })
    }

    /// Evaluates `Σ c[k] h^k` over the valid coefficients (Horner).
    pub fn eval(&self, h: f64) -> f64 {
        self.c[..self.valid]
            .iter()
            .rev()
            .fold(0.0, |acc, &k| acc * h + k)
    }
}

/// A truncated Laurent series `Σ s.c[k]·h^(k + shift)`: intermediate results may have poles
/// (1/θ, cot θ) that cancel in a sum, as in `1/θ − cos θ/sin θ` or an expanded logarithm
/// `a/θ·ln d − a/θ·ln(d − Lθ)`.
#[derive(Clone, Debug)]
struct Laurent {
    s: Series,
    shift: i32,
}

impl Laurent {
    fn analytic_part(s: Series) -> Self {
        Laurent { s, shift: 0 }
    }

    /// Leading (numerically) zero coefficients moved into the exponent.
    fn normalized(mut self, scale: f64) -> Self {
        let v = self.s.valuation(scale).min(self.s.valid);
        if v > 0 && v < self.s.valid {
            let n = self.s.c.len();
            self.s.c.drain(..v);
            self.s.c.resize(n, 0.0);
            self.s.e.drain(..v);
            self.s.e.resize(n, 0.0);
            self.s.valid -= v;
            self.shift += v as i32;
        }
        self
    }

    /// As an ordinary Taylor series, or `Pole` if a negative power survives.
    fn analytic(&self, scale: f64) -> Result<Series, SeriesError> {
        let l = self.clone().normalized(scale);
        if l.shift < 0 {
            return Err(SeriesError::Pole);
        }
        let k = l.shift as usize;
        let n = l.s.c.len();
        let mut c = vec![0.0; n];
        let mut e = vec![0.0; n];
        let m = n.saturating_sub(k);
        c[k..k + m].copy_from_slice(&l.s.c[..m]);
        e[k..k + m].copy_from_slice(&l.s.e[..m]);
        Ok(Series {
            c,
            e,
            valid: (l.s.valid + k).min(n),
        })
    }

    /// Coefficient of `h^p` and its rounding bound.
    fn coeff(&self, p: i32) -> (f64, f64) {
        let k = p - self.shift;
        if k < 0 {
            (0.0, 0.0)
        } else {
            let k = k as usize;
            (
                self.s.c.get(k).copied().unwrap_or(0.0),
                self.s.e.get(k).copied().unwrap_or(0.0),
            )
        }
    }

    /// Sum; a coefficient that cancels to rounding level is exactly zero (so that a pole that
    /// cancels does not survive as noise), and keeps its rounding bound.
    fn add(&self, o: &Laurent) -> Laurent {
        let n = self.s.c.len();
        let lo = self.shift.min(o.shift);
        let end = (self.shift + self.s.valid as i32).min(o.shift + o.s.valid as i32);
        let mut c = vec![0.0; n];
        let mut e = vec![0.0; n];
        for k in 0..n {
            let p = lo + k as i32;
            let ((a, ea), (b, eb)) = (self.coeff(p), o.coeff(p));
            let sum = a + b;
            e[k] = ea + eb + U * sum.abs();
            let noise = 64.0 * f64::EPSILON * (a.abs() + b.abs());
            c[k] = if sum.abs() <= noise.max(ZERO_BOUNDS * e[k]) {
                0.0
            } else {
                sum
            };
        }
        Laurent {
            s: Series {
                c,
                e,
                valid: (end - lo).clamp(0, n as i32) as usize,
            },
            shift: lo,
        }
    }

    fn mul(&self, o: &Laurent, scale: f64) -> Laurent {
        let (a, b) = (self.clone().normalized(scale), o.clone().normalized(scale));
        let mut p = a.s.mul(&b.s, scale);
        p.valid = a.s.valid.min(b.s.valid).min(p.c.len());
        Laurent {
            s: p,
            shift: a.shift + b.shift,
        }
    }

    fn div(&self, o: &Laurent, scale: f64) -> Result<Laurent, SeriesError> {
        let (a, b) = (self.clone().normalized(scale), o.clone().normalized(scale));
        if b.s.valid == 0 || b.s.is_noise(0) {
            return Err(SeriesError::Pole);
        }
        let q = a.s.div(&b.s, scale)?;
        Ok(Laurent {
            s: q,
            shift: a.shift - b.shift,
        })
    }

    fn powi(&self, k: i32, scale: f64) -> Result<Laurent, SeriesError> {
        let n = self.s.c.len();
        let mut result = Laurent::analytic_part(Series::constant(1.0, n));
        let mut base = self.clone();
        let mut e = k.unsigned_abs();
        while e > 0 {
            if e & 1 == 1 {
                result = result.mul(&base, scale);
            }
            e >>= 1;
            if e > 0 {
                base = base.mul(&base, scale);
            }
        }
        if k < 0 {
            Laurent::analytic_part(Series::constant(1.0, n)).div(&result, scale)
        } else {
            Ok(result)
        }
    }
}

/// The Taylor series of `root` in `var` about `x0`, with `n` working coefficients.
///
/// `scale` is a characteristic length of the variable, used only to decide when a leading
/// coefficient counts as zero (relative threshold 1e-13).
pub fn taylor(
    graph: &Graph,
    root: NodeId,
    var: SymbolId,
    x0: f64,
    n: usize,
    scale: f64,
) -> Result<Series, SeriesError> {
    let order = graph.topo_order(&[root]);
    let mut memo: HashMap<NodeId, Result<Laurent, SeriesError>> =
        HashMap::with_capacity(order.len());
    // Failures are stored, not raised: a reciprocal 1/θ alone is a pole, but a product
    // sin(θ)·θ⁻¹ that uses only its base is fine.
    let lget = |memo: &HashMap<NodeId, Result<Laurent, SeriesError>>,
                id: &NodeId|
     -> Result<Laurent, SeriesError> { memo[id].clone() };
    // Functions need analytic arguments (a pole inside sin or ln is not removable here).
    let get = |memo: &HashMap<NodeId, Result<Laurent, SeriesError>>,
               id: &NodeId|
     -> Result<Series, SeriesError> { memo[id].clone()?.analytic(scale) };
    for id in order {
        let s = (|| -> Result<Laurent, SeriesError> {
            Ok(Laurent::analytic_part(match graph.node(id) {
                Node::Const(b) => Series::constant(f64::from_bits(*b), n),
                Node::Sym(s) if *s == var => {
                    let mut c = Series::constant(x0, n);
                    if n > 1 {
                        c.c[1] = 1.0;
                    }
                    c
                }
                Node::Sym(s) => {
                    return Err(SeriesError::FreeSymbol(graph.symbol_name(*s).to_string()))
                }
                Node::Add(ts) => {
                    let mut acc = lget(&memo, &ts[0])?;
                    for t in &ts[1..] {
                        acc = acc.add(&lget(&memo, t)?);
                    }
                    return Ok(acc);
                }
                Node::Mul(fs) => {
                    // Numerator and denominator are formed separately and divided once.
                    let one = Laurent::analytic_part(Series::constant(1.0, n));
                    let (mut num, mut den) = (one.clone(), one);
                    for f in fs.iter() {
                        match graph.node(*f) {
                            Node::Pow(b, k) if *k < 0 => {
                                den = den.mul(&lget(&memo, b)?.powi(-k, scale)?, scale)
                            }
                            _ => num = num.mul(&lget(&memo, f)?, scale),
                        }
                    }
                    return num.div(&den, scale);
                }
                Node::Pow(b, k) => return lget(&memo, b)?.powi(*k, scale),
                Node::Powf(a, b) => {
                    let l = get(&memo, a)?.ln()?;
                    l.mul(&get(&memo, b)?, scale).exp()
                }
                Node::Call(f, a) => {
                    let a = &get(&memo, a)?;
                    match f {
                        Func::Sin => a.sin_cos(false).0,
                        Func::Cos => a.sin_cos(false).1,
                        Func::Tan => {
                            let (s, c) = a.sin_cos(false);
                            s.div(&c, scale)?
                        }
                        Func::Sinh => a.sin_cos(true).0,
                        Func::Cosh => a.sin_cos(true).1,
                        Func::Tanh => {
                            let (s, c) = a.sin_cos(true);
                            s.div(&c, scale)?
                        }
                        Func::Exp => a.exp(),
                        Func::ExpM1 => {
                            let mut e = a.exp();
                            e.c[0] = a.c[0].exp_m1();
                            e.e[0] = a.c[0].exp() * a.e[0] + U * e.c[0].abs();
                            e
                        }
                        Func::Ln => a.ln()?,
                        Func::Ln1p => a.add(&Series::constant(1.0, n), 1.0).ln()?,
                        Func::Log10 => a.ln()?.scale(1.0 / std::f64::consts::LN_10),
                        Func::Sqrt => a.sqrt()?,
                        Func::Abs => {
                            if a.c[0] == 0.0 {
                                return Err(SeriesError::NotAnalytic("abs"));
                            }
                            a.scale(a.c[0].signum())
                        }
                        Func::Asin | Func::Acos | Func::Atan => {
                            if a.c[0].abs() >= 1.0 && *f != Func::Atan {
                                return Err(SeriesError::NotAnalytic(f.name()));
                            }
                            let one = Series::constant(1.0, n);
                            let a2 = a.mul(a, scale);
                            let dinner = if *f == Func::Atan {
                                Series::constant(1.0, n).div(&one.add(&a2, 1.0), scale)?
                            } else {
                                Series::constant(1.0, n).div(&one.add(&a2, -1.0).sqrt()?, scale)?
                            };
                            let g = a.derivative().mul(&dinner, scale);
                            let v0 = f.apply(a.c[0]);
                            let e0 = dinner.c[0].abs() * a.e[0] + U * v0.abs();
                            let s = g.integral(v0, e0);
                            if *f == Func::Acos {
                                // acos' = −asin'; integral() used asin's derivative.
                                let mut neg = g.scale(-1.0).integral(a.c[0].acos(), e0);
                                neg.valid = s.valid;
                                neg
                            } else {
                                s
                            }
                        }
                    }
                }
                Node::Poly(x, c) => {
                    let x = &get(&memo, x)?;
                    let mut acc = Series::constant(0.0, n);
                    for k in c.iter().rev() {
                        acc = acc
                            .mul(x, scale)
                            .add(&Series::constant(f64::from_bits(*k), n), 1.0);
                    }
                    acc
                }
                Node::Apply(..) => return Err(SeriesError::Unexpanded),
            }))
        })();
        memo.insert(id, s);
    }
    memo.remove(&root)
        .unwrap_or(Err(SeriesError::Unexpanded))?
        .analytic(scale)
}
