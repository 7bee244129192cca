//! Test-only hand-written model of the paper's rectangular mirror: plant (7) and the
//! backstepping controller (11), (15), (21) with paper-corrections §3, §5–7, using tiny forward-mode duals.
#![allow(dead_code)]

use mirror_runtime::{ControlOutput, Controller, Plant};
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Minimal scalar interface for f64 and nested duals.
pub trait Num:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    fn cst(c: f64) -> Self;
    fn re(&self) -> f64;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn ln(self) -> Self;
}

impl Num for f64 {
    fn cst(c: f64) -> Self {
        c
    }
    fn re(&self) -> f64 {
        *self
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn ln(self) -> Self {
        f64::ln(self)
    }
}

/// Forward-mode dual number `v + d·ε`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<T> {
    pub v: T,
    pub d: T,
}

impl<T: Num> Dual<T> {
    pub fn new(v: T, d: T) -> Self {
        Self { v, d }
    }
}

impl<T: Num> Add for Dual<T> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Dual::new(self.v + o.v, self.d + o.d)
    }
}
impl<T: Num> Sub for Dual<T> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Dual::new(self.v - o.v, self.d - o.d)
    }
}
impl<T: Num> Mul for Dual<T> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Dual::new(self.v * o.v, self.d * o.v + self.v * o.d)
    }
}
impl<T: Num> Div for Dual<T> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        Dual::new(self.v / o.v, (self.d * o.v - self.v * o.d) / (o.v * o.v))
    }
}
impl<T: Num> Neg for Dual<T> {
    type Output = Self;
    fn neg(self) -> Self {
        Dual::new(-self.v, -self.d)
    }
}
impl<T: Num> Num for Dual<T> {
    fn cst(c: f64) -> Self {
        Dual::new(T::cst(c), T::cst(0.0))
    }
    fn re(&self) -> f64 {
        self.v.re()
    }
    fn sin(self) -> Self {
        Dual::new(self.v.sin(), self.d * self.v.cos())
    }
    fn cos(self) -> Self {
        Dual::new(self.v.cos(), -(self.d * self.v.sin()))
    }
    fn ln(self) -> Self {
        Dual::new(self.v.ln(), self.d / self.v)
    }
}

/// `F(u) = −ln(1 − u)/u`, regular at u = 0 (series for |u| < 0.3).
fn f_log<T: Num>(u: T) -> T {
    if u.re().abs() < 0.3 {
        let n = 48;
        let mut acc = T::cst(1.0 / n as f64);
        for k in (1..n).rev() {
            acc = acc * u + T::cst(1.0 / k as f64);
        }
        acc
    } else {
        -(T::cst(1.0) - u).ln() / u
    }
}

pub const DEG: f64 = std::f64::consts::PI / 180.0;

/// Table 1 plus the bias of section 4.
#[derive(Clone, Copy, Debug)]
pub struct Mirror {
    pub k: f64,
    pub wn: f64,
    pub zeta: f64,
    pub j: f64,
    pub b: f64,
    pub r: f64,
    pub cp: f64,
    pub c0: f64,
    pub rho: f64,
    pub vb: f64,
    pub w: f64,
    pub len: f64,
    pub l: f64,
    pub d: f64,
}

impl Mirror {
    pub fn paper() -> Self {
        let (k, wn, zeta) = (3.9e-6, 26500.0, 0.2);
        let j = k / (wn * wn);
        let (eps, w, len, l, d) = (8.85e-12, 500e-6, 230e-6, 40e-6, 12e-6);
        let c0 = eps * w * len / d;
        let cp = 3e-7;
        Self {
            k,
            wn,
            zeta,
            j,
            b: 2.0 * zeta * wn * j,
            r: 100.0,
            cp,
            c0,
            rho: cp / c0,
            vb: 200.0,
            w,
            len,
            l,
            d,
        }
    }

    /// γ(θ) of (30), written as F(b sinθ) − (a/b)·F(a tanθ)/cosθ with a = l/(2d), b = L/d,
    /// which equals (30) and has no 0/0 at θ = 0.
    pub fn gamma<T: Num>(&self, th: T) -> T {
        let a = self.l / (2.0 * self.d);
        let b = self.len / self.d;
        let (s, c) = (th.sin(), th.cos());
        f_log(T::cst(b) * s) - T::cst(a / b) * f_log(T::cst(a) * s / c) / c
    }

    /// γ′(θ).
    pub fn gamma1<T: Num>(&self, th: T) -> T {
        self.gamma(Dual::new(th, T::cst(1.0))).d
    }

    /// ω̇ of (7b).
    pub fn accel(&self, th: f64, om: f64, vap: f64) -> f64 {
        let gp = self.gamma1(th);
        let gm = -self.gamma1(-th);
        (-self.b * om - self.k * th + 0.5 * self.c0 * (gp * vap * vap + gm * self.vb * self.vb))
            / self.j
    }

    /// max |γ′| on a fine grid of [lo, hi].
    pub fn gamma1_max(&self, lo: f64, hi: f64) -> f64 {
        (0..=4000)
            .map(|i| self.gamma1(lo + (hi - lo) * i as f64 / 4000.0).abs())
            .fold(0.0, f64::max)
    }
}

impl Plant for Mirror {
    fn rhs(&self, x: &[f64; 3], v_sp: f64) -> [f64; 3] {
        let [th, om, vap] = *x;
        let gp = self.gamma1(th);
        let vdot = (v_sp - (1.0 + self.r * self.c0 * om * gp) * vap)
            / (self.r * self.c0 * (self.rho + self.gamma(th)));
        [om, self.accel(th, om, vap), vdot]
    }
    fn bias(&self) -> f64 {
        self.vb
    }
}

/// The backstepping controller with its gains.
#[derive(Clone, Copy, Debug)]
pub struct Backstepping {
    pub m: Mirror,
    pub c: [f64; 3],
    pub kappa: [f64; 3],
}

impl Backstepping {
    /// The smallest gains of (18), (19), (25), (26) for κ = (0.0035, 1, 25), k_i = 1,
    /// σ1 = σ2 = 0.5, |γ′|max over [−0.2°, 2.7°].
    pub fn paper(m: Mirror) -> Self {
        let kappa = [0.0035, 1.0, 25.0];
        let (k1, k2, k3): (f64, f64, f64) = (1.0, 1.0, 1.0);
        let (s1, s2): (f64, f64) = (0.5, 0.5);
        let [q1, q2, q3] = kappa;
        let c1 = q2 * q2 / (q1 * q1 * s1 * s1) + 0.5;
        let c2 = (k1 * q2 * q2 / (k2 * q1 * q1 * (1.0 - s1 * s1)))
            .max(q3 * q3 / (q2 * q2 * s2 * s2) + 0.5);
        let gmax = m.gamma1_max(-0.2 * DEG, 2.7 * DEG);
        let c3 = m.c0 * gmax / (4.0 * m.j) * k2 * q3 * q3 / (k3 * q2 * q2 * (1.0 - s2 * s2));
        Self {
            m,
            c: [c1, c2, c3],
            kappa,
        }
    }
}

impl Controller for Backstepping {
    fn control(&self, x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        let m = &self.m;
        let [c1, c2, c3] = self.c;
        let [th, om, vap] = *x;
        let cst = <Dual<f64> as Num>::cst;
        // Time derivatives along (8) and the reference: θ̇ = ω, ω̇ from (8b).
        let omdot = m.accel(th, om, vap);
        let thd = Dual::new(th, om);
        let omd = Dual::new(om, omdot);
        let y0 = Dual::new(yd[0], yd[1]);
        let y1 = Dual::new(yd[1], yd[2]);
        let y2 = Dual::new(yd[2], yd[3]);
        let z1 = thd - y0;
        let a1 = -(cst(c1) * z1) + y1;
        let z2 = omd - a1;
        let a1dot = -(cst(c1) * (omd - y1)) + y2;
        let gp = m.gamma1(thd);
        let gm = -m.gamma1(-thd);
        let vb2 = cst(m.vb * m.vb);
        let a2 = -(gm * vb2) / gp
            + cst(2.0 * m.j / m.c0) / gp
                * (-(cst(c2) * z2)
                    + cst(2.0 * m.zeta * m.wn) * omd
                    + cst(m.wn * m.wn) * thd
                    + a1dot);
        let z3 = vap * vap - a2.v;
        let beta = 2.0 / (m.r * m.c0 * (m.rho + m.gamma(th)));
        let u = ((a2.d - c3 * z3) / beta - vap * m.vb + (1.0 + m.r * m.c0 * om * gp.v) * vap * vap)
            / vap;
        ControlOutput {
            u,
            z: [z1.v, z2.v, z3],
            alpha2: a2.v,
        }
    }
    fn kappa(&self) -> [f64; 3] {
        self.kappa
    }
}
