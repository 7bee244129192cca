//! Linearisation at static operating points: the plant's A and B, the law's gain, and the
//! closed loop's matrix, all from the exact derivative programs (`Plant::jacobian`,
//! `LoopController::gradient`), never finite differences; their poles by nalgebra's Schur
//! decomposition.
//!
//! At an operating point θ* the reference is held (y_d = θ*, its derivatives 0), ω = 0 and
//! V_ap is the static voltage V_ap* that holds θ*. The plant's input is V_sp (the amplifier
//! command), its state x = [θ, ω, V_ap]; a law with internal states x_c (an observer, the
//! adaptive estimates) is linearised at the x_c* where ẋ_c = 0, found by Newton's method from
//! its initial state.

use mirror_codegen::Design;
use mirror_runtime::{LoopController, LoopGradient, Plant, MAX_CONTROLLER_STATES};
use mirror_symbolic::Evaluator;
use nalgebra::{Complex, DMatrix};
use serde_json::{json, Value};

/// The linearised plant, law and closed loop at one operating point.
#[derive(Clone, Debug)]
pub struct Linearization {
    /// θ*, rad.
    pub theta: f64,
    /// The static V_ap* that holds θ*, V.
    pub vap: f64,
    /// The amplifier command there, V_sp* = u* + V_B, V.
    pub vsp: f64,
    /// The law's internal state x_c* (empty for a static law).
    pub xc: Vec<f64>,
    /// ∂ẋ/∂x of the plant (3 × 3).
    pub a: DMatrix<f64>,
    /// ∂ẋ/∂V_sp of the plant (3 × 1).
    pub b: DMatrix<f64>,
    /// The closed loop's ∂/∂[x, x_c] with the reference held ((3 + n_c) square).
    pub a_cl: DMatrix<f64>,
    /// ∂u/∂x (1 × 3): the law's gain on the true plant state (0 for what is not measured).
    pub k_x: DMatrix<f64>,
    /// ∂u/∂x_c (1 × n_c).
    pub k_c: DMatrix<f64>,
    /// ∂ẋ_c/∂x (n_c × 3).
    pub h_x: DMatrix<f64>,
    /// ∂ẋ_c/∂x_c (n_c × n_c).
    pub h_c: DMatrix<f64>,
    /// Eigenvalues of `a`, sorted by real part then imaginary part.
    pub open_loop_poles: Vec<Complex<f64>>,
    /// Eigenvalues of `a_cl`, sorted alike.
    pub closed_loop_poles: Vec<Complex<f64>>,
}

/// Eigenvalues of a square matrix, sorted by real part, then imaginary part. The matrix is
/// balanced first (Parlett–Reinsch: a diagonal similarity that evens row and column norms),
/// since the loop's states differ by orders of magnitude (θ in rad, V_ap in V) and its
/// gains reach 1e5 1/s, which makes the unbalanced eigenvalues lose digits.
pub fn poles(m: &DMatrix<f64>) -> Vec<Complex<f64>> {
    // nalgebra's Schur decomposition does not take an empty matrix (a law without states).
    if m.nrows() == 0 {
        return Vec::new();
    }
    let mut b = m.clone();
    let _ = nalgebra::linalg::balancing::balance_parlett_reinsch(&mut b);
    let mut p: Vec<Complex<f64>> = b.complex_eigenvalues().iter().copied().collect();
    p.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    p
}

/// The law's partials at `(xc, x, yd)`, or why there are none.
fn gradient<L: LoopController + ?Sized>(
    ctrl: &L,
    xc: &[f64],
    x: &[f64; 3],
    yd: &[f64; 4],
) -> Result<LoopGradient, String> {
    let mut g = LoopGradient::default();
    if !ctrl.gradient(xc, x, yd, &mut g) {
        return Err("the law has no exact gradient program".into());
    }
    Ok(g)
}

/// x_c* with ẋ_c(x_c*, x, yd) = 0, by Newton's method on the law's exact ∂ẋ_c/∂x_c from
/// its initial state (at most 50 steps; an error when it does not converge).
fn controller_equilibrium<L: LoopController + ?Sized>(
    ctrl: &L,
    x: &[f64; 3],
    yd: &[f64; 4],
) -> Result<Vec<f64>, String> {
    let n = ctrl.states();
    let mut xc = vec![0.0; n];
    ctrl.initial_state(&mut xc);
    if n == 0 {
        return Ok(xc);
    }
    let mut f = vec![0.0; n];
    for _ in 0..50 {
        ctrl.state_derivative(&xc, x, yd, &mut f);
        let scale: f64 = (0..n)
            .map(|i| ctrl.state_scale(i))
            .fold(0.0, f64::max)
            .max(1e-300);
        if f.iter().all(|v| v.abs() <= 1e-12 * scale) {
            return Ok(xc);
        }
        let g = gradient(ctrl, &xc, x, yd)?;
        let jac = DMatrix::from_fn(n, n, |i, j| g.dxc[i].dxc[j]);
        let Some(step) = jac.lu().solve(&DMatrix::from_fn(n, 1, |i, _| -f[i])) else {
            // A continuum of equilibria (adaptive estimates stand still where the errors
            // vanish, whatever their value): take this state when its rates are negligible,
            // below 1e-6 of each state's scale per second.
            if (0..n).all(|i| f[i].abs() <= 1e-6 * ctrl.state_scale(i)) {
                return Ok(xc);
            }
            return Err("the law's ∂ẋ_c/∂x_c is singular at the operating point".into());
        };
        for i in 0..n {
            xc[i] += step[i];
        }
        // Converged in the state: the residual may stay at the rounding of the rates'
        // terms (a high-gain observer's ω̂̇ sums torques of 1e7 rad/s² that cancel at rest),
        // far above 1e-12 of the states' scale, while Newton no longer moves the state.
        if (0..n).all(|i| step[i].abs() <= 1e-12 * ctrl.state_scale(i).max(xc[i].abs())) {
            return Ok(xc);
        }
    }
    Err("no equilibrium of the law's internal states within 50 Newton steps".into())
}

/// Linearises `plant` under `ctrl` at θ* = `theta` with V_ap* = `vap` (the static voltage
/// holding it), the reference held at θ*.
pub fn linearize<P: Plant + ?Sized, L: LoopController + ?Sized>(
    plant: &P,
    ctrl: &L,
    theta: f64,
    vap: f64,
) -> Result<Linearization, String> {
    let x = [theta, 0.0, vap];
    let yd = [theta, 0.0, 0.0, 0.0];
    let xc = controller_equilibrium(ctrl, &x, &yd)?;
    let g = gradient(ctrl, &xc, &x, &yd)?;
    let vsp = g.u + plant.bias();
    let pj = plant
        .jacobian(&x, vsp)
        .ok_or("the plant has no exact Jacobian program")?;
    let n = 3 + xc.len();
    debug_assert!(xc.len() <= MAX_CONTROLLER_STATES);
    let a = DMatrix::from_fn(3, 3, |i, j| pj[i][j]);
    let b = DMatrix::from_fn(3, 1, |i, _| pj[i][3]);
    // ẋ = f(x, u(x_c, x) + V_B), ẋ_c = h(x_c, x), the reference held.
    let a_cl = DMatrix::from_fn(n, n, |i, j| match (i < 3, j < 3) {
        (true, true) => pj[i][j] + pj[i][3] * g.du.dx[j],
        (true, false) => pj[i][3] * g.du.dxc[j - 3],
        (false, true) => g.dxc[i - 3].dx[j],
        (false, false) => g.dxc[i - 3].dxc[j - 3],
    });
    if let Some(k) = a_cl.iter().position(|v| !v.is_finite()) {
        // Column-major: entry k is row k % n of column k / n.
        let (i, j) = (k % n, k / n);
        let name = |i: usize| -> String {
            if i < 3 {
                ["θ", "ω", "V_ap"][i].to_string()
            } else {
                ctrl.state_name(i - 3).to_string()
            }
        };
        return Err(format!(
            "the closed loop's Jacobian is not finite at θ = {theta:e} rad: the derivative of \
             {}'s rate by {} is {}",
            name(i),
            name(j),
            a_cl[(i, j)]
        ));
    }
    let nc = n - 3;
    Ok(Linearization {
        k_x: DMatrix::from_fn(1, 3, |_, j| g.du.dx[j]),
        k_c: DMatrix::from_fn(1, nc, |_, j| g.du.dxc[j]),
        h_x: DMatrix::from_fn(nc, 3, |i, j| g.dxc[i].dx[j]),
        h_c: DMatrix::from_fn(nc, nc, |i, j| g.dxc[i].dxc[j]),
        theta,
        vap,
        vsp,
        xc,
        open_loop_poles: poles(&a),
        closed_loop_poles: poles(&a_cl),
        a,
        b,
        a_cl,
    })
}

/// `n` operating points (θ*, V_ap*) evenly over the design's range where the static V_ap
/// exists (angles the bias cannot hold are skipped), θ = 0 among them when it is in range.
pub fn operating_points(design: &Design, n: usize) -> Vec<(f64, f64)> {
    let p = &design.params;
    let mut st = Evaluator::new(&design.static_vap2);
    let mut thetas: Vec<f64> = (0..n.max(1))
        .map(|i| {
            if n <= 1 {
                0.5 * (p.theta_min + p.theta_max)
            } else {
                p.theta_min + (p.theta_max - p.theta_min) * i as f64 / (n - 1) as f64
            }
        })
        .collect();
    if p.theta_min <= 0.0 && p.theta_max >= 0.0 && !thetas.contains(&0.0) {
        thetas.push(0.0);
        thetas.sort_by(f64::total_cmp);
    }
    thetas
        .into_iter()
        .filter_map(|t| {
            let v2 = st.eval_vec(&[t])[0];
            (v2.is_finite() && v2 > 0.0).then(|| (t, v2.sqrt()))
        })
        .collect()
}

fn complex_json(c: &Complex<f64>) -> Value {
    json!([c.re, c.im])
}

impl Linearization {
    /// The linearisation as JSON: the point, A, B, the closed loop, and the poles as
    /// `[re, im]` pairs.
    pub fn to_json(&self) -> Value {
        let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
            (0..m.nrows())
                .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
                .collect()
        };
        json!({
            "theta_rad": self.theta,
            "vap_v": self.vap,
            "vsp_v": self.vsp,
            "controller_state": self.xc,
            "a": rows(&self.a),
            "b": rows(&self.b),
            "a_closed_loop": rows(&self.a_cl),
            "open_loop_poles": self.open_loop_poles.iter().map(complex_json).collect::<Vec<_>>(),
            "closed_loop_poles": self.closed_loop_poles.iter().map(complex_json).collect::<Vec<_>>(),
        })
    }
}

/// (sI − M)⁻¹·R for a complex s, or `None` when sI − M is singular there.
fn resolvent(m: &DMatrix<f64>, r: &DMatrix<f64>, s: Complex<f64>) -> Option<DMatrix<Complex<f64>>> {
    let n = m.nrows();
    let zero = Complex::new(0.0, 0.0);
    let lhs = DMatrix::from_fn(n, n, |i, j| {
        let diagonal = if i == j { s } else { zero };
        diagonal - Complex::new(m[(i, j)], 0.0)
    });
    let rhs = r.map(|v| Complex::new(v, 0.0));
    lhs.lu().solve(&rhs)
}

impl Linearization {
    /// The loop broken at the plant input, L(s) = −C(s)·P(s), with P(s) = (sI − A)⁻¹B the
    /// plant from V_sp to its state and C(s) = K_x + K_c(sI − H_c)⁻¹H_x the law from the
    /// state to u: the return difference 1 + L(s) vanishes at the closed loop's poles.
    pub fn loop_gain(&self, s: Complex<f64>) -> Complex<f64> {
        let Some(p) = resolvent(&self.a, &self.b, s) else {
            return Complex::new(f64::INFINITY, 0.0);
        };
        let kx = self.k_x.map(|v| Complex::new(v, 0.0));
        let mut c = kx;
        if self.h_c.nrows() > 0 {
            match resolvent(&self.h_c, &self.h_x, s) {
                Some(r) => c += self.k_c.map(|v| Complex::new(v, 0.0)) * r,
                None => return Complex::new(f64::INFINITY, 0.0),
            }
        }
        -(c * p)[(0, 0)]
    }
}

/// Stability margins of a loop gain L(jω) on a log-frequency grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Margins {
    /// Gain margin, as a factor (> 1: the loop gain may grow by it, < 1: fall to it), at
    /// the phase crossover where |L| is nearest 1; `None` when the phase never crosses −180°
    /// on the grid.
    pub gain_margin: Option<f64>,
    /// That phase crossover's frequency, rad/s.
    pub phase_crossover: Option<f64>,
    /// Phase margin, degrees: the smallest over the gain crossovers |L| = 1; `None` when |L|
    /// never crosses 1 on the grid.
    pub phase_margin_deg: Option<f64>,
    /// The gain crossover frequency of the phase margin, rad/s.
    pub gain_crossover: Option<f64>,
    /// Delay margin: the pure delay the loop takes at the gain crossover, PM/ω_c, s.
    pub delay_margin: Option<f64>,
    /// Peak sensitivity max |1/(1 + L)|.
    pub ms: f64,
    /// Peak complementary sensitivity max |L/(1 + L)|.
    pub mt: f64,
    /// The grid: (ω, L(jω)).
    pub response: Vec<(f64, Complex<f64>)>,
}

/// The margins of `lin`'s loop on `n` log-spaced frequencies from `w_lo` to `w_hi` (rad/s);
/// crossovers are located between grid points by bisection on L itself.
pub fn margins(lin: &Linearization, w_lo: f64, w_hi: f64, n: usize) -> Margins {
    let l = |w: f64| lin.loop_gain(Complex::new(0.0, w));
    let n = n.max(2);
    let grid: Vec<f64> = (0..n)
        .map(|i| w_lo * (w_hi / w_lo).powf(i as f64 / (n - 1) as f64))
        .collect();
    let response: Vec<(f64, Complex<f64>)> = grid.iter().map(|&w| (w, l(w))).collect();
    let (mut ms, mut mt) = (0.0f64, 0.0f64);
    for (_, v) in &response {
        let one = Complex::new(1.0, 0.0) + v;
        ms = ms.max(1.0 / one.norm());
        mt = mt.max((v / one).norm());
    }
    // Every crossing on the grid of a sign change of `f`, each refined by bisection.
    let crossings = |f: &dyn Fn(f64) -> f64| -> Vec<f64> {
        let mut out = Vec::new();
        for w in grid.windows(2) {
            let (a, b) = (f(w[0]), f(w[1]));
            if a.is_finite() && b.is_finite() && (a == 0.0 || a.signum() != b.signum()) {
                let (mut lo, mut hi, mut flo) = (w[0], w[1], a);
                for _ in 0..60 {
                    let mid = (lo * hi).sqrt();
                    let fm = f(mid);
                    if fm.signum() == flo.signum() {
                        lo = mid;
                        flo = fm;
                    } else {
                        hi = mid;
                    }
                }
                out.push((lo * hi).sqrt());
            }
        }
        out
    };
    // 180° + ∠L(jω), in (−180°, 180°].
    let pm_at = |w: f64| {
        let v = l(w);
        let ang = v.im.atan2(v.re).to_degrees();
        if ang > 0.0 {
            ang - 180.0
        } else {
            ang + 180.0
        }
    };
    // The phase margin is the smallest over every gain crossover |L| = 1.
    let wc = crossings(&|w| l(w).norm().ln())
        .into_iter()
        .min_by(|a, b| pm_at(*a).total_cmp(&pm_at(*b)));
    let pm = wc.map(pm_at);
    // Phase crossovers: L(jω) on the negative real axis (the imaginary part changes sign
    // while the real part is negative); the gain margin is the one nearest |L| = 1.
    let wp = crossings(&|w| {
        let v = l(w);
        if v.re < 0.0 {
            v.im
        } else {
            f64::NAN
        }
    })
    .into_iter()
    .min_by(|a, b| l(*a).norm().ln().abs().total_cmp(&l(*b).norm().ln().abs()));
    Margins {
        gain_margin: wp.map(|w| 1.0 / l(w).norm()),
        phase_crossover: wp,
        phase_margin_deg: pm,
        gain_crossover: wc,
        delay_margin: pm
            .zip(wc)
            .filter(|(p, _)| *p > 0.0)
            .map(|(p, w)| p.to_radians() / w),
        ms,
        mt,
        response,
    }
}

/// The sampled loop at period `period` (s), as mirror runs it: u computed from the sampled
/// state and held (zero-order hold), the law's internal states advanced by one classical RK4
/// step with the measurement held; `delay` applies each u one sample late (a computation
/// delay of one period). Returns the discrete closed-loop matrix on [x, x_c] (and the held
/// u when `delay`); the loop is stable when its spectral radius is below 1.
///
/// The plant is discretised exactly: Φ = e^{AT} and Γ = ∫₀ᵀ e^{As} ds·B from the exponential
/// of [[A, B], [0, 0]]·T. The RK4 step of the linearised ẋ_c = H_c x_c + H_x x with x held is
/// x_c ↦ P x_c + Q x, P = Σ_{k≤4} (H_c T)ᵏ/k!, Q = T·Σ_{k≤3} (H_c T)ᵏ/(k + 1)!·H_x.
pub fn sampled_loop(lin: &Linearization, period: f64, delay: bool) -> DMatrix<f64> {
    let t = period;
    let mut aug = DMatrix::zeros(4, 4);
    aug.view_mut((0, 0), (3, 3)).copy_from(&(&lin.a * t));
    aug.view_mut((0, 3), (3, 1)).copy_from(&(&lin.b * t));
    let e = aug.exp();
    let phi = e.view((0, 0), (3, 3)).into_owned();
    let gamma = e.view((0, 3), (3, 1)).into_owned();
    let nc = lin.h_c.nrows();
    let m = &lin.h_c * t;
    let id = DMatrix::<f64>::identity(nc, nc);
    let (mut p, mut q) = (id.clone(), id.clone());
    let mut term = id;
    let mut fact = 1.0;
    for k in 1..=4 {
        term = &term * &m;
        fact *= k as f64;
        p += &term / fact;
        if k <= 3 {
            q += &term / (fact * (k + 1) as f64);
        }
    }
    let q = (q * &lin.h_x) * t;
    let n = 3 + nc + usize::from(delay);
    let mut cl = DMatrix::zeros(n, n);
    // x_{k+1} = Φ x_k + Γ u, u = K_x x_k + K_c x_c,k (or the u held from the sample before).
    cl.view_mut((0, 0), (3, 3)).copy_from(&phi);
    if delay {
        cl.view_mut((0, n - 1), (3, 1)).copy_from(&gamma);
        cl.view_mut((n - 1, 0), (1, 3)).copy_from(&lin.k_x);
        cl.view_mut((n - 1, 3), (1, nc)).copy_from(&lin.k_c);
    } else {
        cl.view_mut((0, 0), (3, 3))
            .copy_from(&(&phi + &gamma * &lin.k_x));
        cl.view_mut((0, 3), (3, nc)).copy_from(&(&gamma * &lin.k_c));
    }
    cl.view_mut((3, 0), (nc, 3)).copy_from(&q);
    cl.view_mut((3, 3), (nc, nc)).copy_from(&p);
    cl
}

/// The largest |λ| of a square matrix (0 for an empty one).
pub fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    poles(m).iter().map(|c| c.norm()).fold(0.0, f64::max)
}

/// The lowest sample rate (Hz) at which the sampled loop ([`sampled_loop`]) is stable at
/// every operating point, for a design derived at each rate it tries: `derive_at(rate)`
/// returns the linearisations of the design made for that rate (the drive's hold
/// correction depends on it). Bisected on a log scale between `lo` and `hi` to 1 %; `None`
/// when the loop is unstable even at `hi`, `Some(lo)` when it is stable at `lo` already.
///
/// # Errors
///
/// The first error `derive_at` returns.
pub fn predicted_min_rate(
    derive_at: &dyn Fn(f64) -> Result<Vec<Linearization>, String>,
    lo: f64,
    hi: f64,
    delay: bool,
) -> Result<Option<f64>, String> {
    let stable = |rate: f64| -> Result<bool, String> {
        let lins = derive_at(rate)?;
        Ok(lins
            .iter()
            .all(|l| spectral_radius(&sampled_loop(l, 1.0 / rate, delay)) < 1.0))
    };
    if !stable(hi)? {
        return Ok(None);
    }
    if stable(lo)? {
        return Ok(Some(lo));
    }
    let (mut a, mut b) = (lo.ln(), hi.ln());
    while b - a > 0.01 {
        let m = 0.5 * (a + b);
        if stable(m.exp())? {
            b = m;
        } else {
            a = m;
        }
    }
    Ok(Some(b.exp()))
}

/// The loop's Bode diagram as an SVG: (a) |L(jω)| on a log scale with |L| = 1 dashed, (b) its
/// phase in degrees (unwrapped along ω) with −180° dashed, one curve per operating point,
/// against log10 ω. The loop is broken at the plant input, as in [`margins`].
pub fn bode_svg(title: &str, lins: &[Linearization], margins: &[Margins]) -> String {
    use mirror_runtime::plot::{figure_svg, Panel};
    let x_label = "log10(ω / (rad/s))";
    let mut mag = Panel::new("(a) loop gain |L(jω)| (log scale)", x_label, "|L|")
        .log_y()
        .with_hline(1.0, "|L| = 1");
    let mut phase =
        Panel::new("(b) loop phase", x_label, "phase (deg)").with_hline(-180.0, "−180°");
    for (l, m) in lins.iter().zip(margins) {
        let label = format!("θ* = {:.3}°", l.theta.to_degrees());
        let mut pts_mag = Vec::with_capacity(m.response.len());
        let mut pts_phase = Vec::with_capacity(m.response.len());
        let mut last: Option<f64> = None;
        for (w, v) in &m.response {
            let x = w.log10();
            pts_mag.push((x, v.norm()));
            let mut p = v.im.atan2(v.re).to_degrees();
            if let Some(q) = last {
                p += 360.0 * ((q - p) / 360.0).round();
            }
            last = Some(p);
            pts_phase.push((x, p));
        }
        mag = mag.with(label.clone(), pts_mag);
        phase = phase.with(label, pts_phase);
    }
    figure_svg(title, &[mag, phase], (2, 1), (900, 800)).unwrap_or_else(|e| {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"600\" height=\"60\"><text x=\"10\" y=\"30\">cannot draw the Bode diagram: {}</text></svg>",
            e.0.replace('&', "&amp;").replace('<', "&lt;")
        )
    })
}
