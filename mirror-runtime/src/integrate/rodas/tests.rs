//! Tests of the Rosenbrock tableaus and stepper: order conditions, convergence, stiff
//! problems, dense output.

use super::*;

const METHODS: [RodasMethod; 4] = [
    RodasMethod::Rodas4,
    RodasMethod::Rodas4P,
    RodasMethod::Rodas4P2,
    RodasMethod::Rodas5P,
];

type M8 = SMatrix<f64, MAX_STAGES, MAX_STAGES>;
type V8 = SVector<f64, MAX_STAGES>;

/// The untransformed method of a tableau (Hairer & Wanner II, (7.25) backwards): Γ =
/// (I/γ − C)⁻¹ with γ on its diagonal, α = A·Γ, the weights bᵀ = mᵀ·Γ of the solution
/// m = A's last row + e_s and of the embedded one m − e_s; padded stages are identity
/// rows of Γ and zero weights.
fn untransformed(tab: &Tableau) -> (M8, M8, V8, V8) {
    let s = tab.stages;
    let ginv = M8::from_fn(|i, j| {
        if i == j {
            1.0 / tab.gamma
        } else if j < i {
            -tab.c[i][j]
        } else {
            0.0
        }
    });
    let gamma = ginv
        .try_inverse()
        .expect("Γ⁻¹ is triangular with 1/γ on its diagonal");
    let a = M8::from_fn(|i, j| if i < s { tab.a[i][j] } else { 0.0 });
    let alpha = a * gamma;
    let m = V8::from_fn(|j, _| {
        if j < s - 1 {
            tab.a[s - 1][j]
        } else if j == s - 1 {
            1.0
        } else {
            0.0
        }
    });
    let mut m_hat = m;
    m_hat[s - 1] -= 1.0;
    let b = gamma.transpose() * m;
    let b_hat = gamma.transpose() * m_hat;
    (gamma, alpha, b, b_hat)
}

/// The order conditions of a Rosenbrock method with weights `b` up to order `p` that
/// are cheap to state: the tall trees (the linear problem y' = λy: bᵀ(α + Γ)^{k−1}·1 =
/// 1/k!), the bushy trees (quadrature of y' = φ(t): Σ b_i α_i^{k−1} = 1/k, k ≠ 2), and
/// at order 4 the two mixed trees of Hairer & Wanner II, Table 7.1; the residuals.
fn order_residuals(tab: &Tableau, gamma: &M8, alpha: &M8, b: &V8, p: u32) -> Vec<f64> {
    let g = tab.gamma;
    let one = V8::from_fn(|i, _| if i < tab.stages { 1.0 } else { 0.0 });
    let beta = alpha + gamma;
    let mut r = Vec::new();
    let mut v = one;
    let mut fact = 1.0;
    for k in 1..=p {
        fact *= k as f64;
        r.push(b.dot(&v) - 1.0 / fact);
        v = beta * v;
    }
    let nodes = alpha * one;
    for k in 3..=p {
        let w = nodes.map(|x| x.powi(k as i32 - 1));
        r.push(b.dot(&w) - 1.0 / k as f64);
    }
    if p >= 4 {
        // β' = strictly lower β·1.
        let strict = beta - M8::from_diagonal_element(g) * M8::from_diagonal(&one);
        let bp = strict * one;
        let t4b = b.component_mul(&nodes).dot(&(alpha * bp));
        r.push(t4b - (1.0 / 8.0 - g / 3.0));
        let t4c = b.dot(&(strict * nodes.component_mul(&nodes)));
        r.push(t4c - (1.0 / 12.0 - g / 3.0));
    }
    r
}

#[test]
fn every_tableau_is_consistent_and_has_its_order_and_embedded_order() {
    for m in METHODS {
        let tab = m.tableau();
        let s = tab.stages;
        let (gamma, alpha, b, b_hat) = untransformed(tab);
        // The check sees a digit off in the 7th place.
        let mut bad = *tab;
        bad.c[s - 1][2] *= 1.0 + 1e-6;
        let (g2, a2, b2, _) = untransformed(&bad);
        let r = order_residuals(&bad, &g2, &a2, &b2, m.order());
        assert!(r.iter().any(|x| x.abs() > 1e-9), "{m:?} perturbed: {r:?}");
        // The nodes are α's row sums and d the row sums of Γ.
        for i in 0..s {
            let ai: f64 = (0..s).map(|j| alpha[(i, j)]).sum();
            let gi: f64 = (0..s).map(|j| gamma[(i, j)]).sum();
            assert!(
                (ai - tab.nodes[i]).abs() < 1e-12,
                "{m:?}: α_{i} {ai} vs {}",
                tab.nodes[i]
            );
            assert!(
                (gi - tab.d[i]).abs() < 1e-12,
                "{m:?}: γ_{i} {gi} vs {}",
                tab.d[i]
            );
        }
        // The solution has the method's order, the embedded one one lower but not the full.
        let r = order_residuals(tab, &gamma, &alpha, &b, m.order());
        assert!(r.iter().all(|x| x.abs() < 1e-12), "{m:?}: {r:?}");
        let r = order_residuals(tab, &gamma, &alpha, &b_hat, m.order() - 1);
        assert!(r.iter().all(|x| x.abs() < 1e-12), "{m:?} embedded: {r:?}");
        let r = order_residuals(tab, &gamma, &alpha, &b_hat, m.order());
        assert!(
            r.iter().any(|x| x.abs() > 1e-6),
            "{m:?} embedded has full order: {r:?}"
        );
        // L-stable: R(∞) = 1 − bᵀ(α + Γ)⁻¹·1 = 0 (stiffly accurate).
        let one = V8::from_fn(|i, _| if i < s { 1.0 } else { 0.0 });
        let beta = alpha + gamma;
        let r_inf = 1.0 - b.dot(&(beta.try_inverse().unwrap() * one));
        assert!(r_inf.abs() < 1e-12, "{m:?}: R(∞) = {r_inf}");
        // The padded entries are zero.
        for i in s..MAX_STAGES {
            assert!(tab.a[i].iter().chain(&tab.c[i]).all(|x| *x == 0.0));
        }
    }
}

/// Fixed steps of `h` (h_min = h_max, tolerances that accept every step) from `(0, y0)`
/// to `t_end` with the exact Jacobian `jac`; the largest error against `exact` at the
/// step points and at the midpoints of the steps (dense output).
fn fixed_steps<const N: usize>(
    m: RodasMethod,
    f: impl Fn(f64, &[f64; N]) -> [f64; N],
    jac: impl Fn(f64, &[f64; N]) -> Jacobian<N>,
    exact: impl Fn(f64) -> [f64; N],
    t_end: f64,
    h: f64,
) -> (f64, f64)
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    let opts = Dp45Options::<N> {
        h_init: Some(h),
        h_min: h * (1.0 - 1e-9),
        h_max: h,
        ..Dp45Options::uniform(1e6, 1e6)
    };
    let mut s = Rodas::with_method(m, opts, 0.0, exact(0.0));
    let mut ff = |t: f64, y: &[f64; N]| f(t, y);
    let mut jj = |t: f64, y: &[f64; N], _h: f64| Some(jac(t, y));
    let (mut at_steps, mut at_mid): (f64, f64) = (0.0, 0.0);
    while s.t() < t_end {
        let info = s.step_with_jacobian(&mut ff, &mut jj, t_end).unwrap();
        let (want, mid) = (exact(info.t_new), 0.5 * (info.t_old + info.t_new));
        let (want_mid, got_mid) = (exact(mid), s.dense(mid));
        for i in 0..N {
            at_steps = at_steps.max((s.y()[i] - want[i]).abs());
            at_mid = at_mid.max((got_mid[i] - want_mid[i]).abs());
        }
    }
    (at_steps, at_mid)
}

/// y₁' = −2t·y₁², y₂' = cos t·y₂ + y₁ − 1/(1 + t²): y = [1/(1 + t²), e^(sin t)], a
/// nonlinear, non-autonomous, non-stiff system.
fn nonlinear(m: RodasMethod, h: f64) -> (f64, f64) {
    fixed_steps(
        m,
        |t, y: &[f64; 2]| {
            [
                -2.0 * t * y[0] * y[0],
                libm::cos(t) * y[1] + y[0] - 1.0 / (1.0 + t * t),
            ]
        },
        |t, y| Jacobian {
            dy: SMatrix::<f64, 2, 2>::new(-4.0 * t * y[0], 0.0, 1.0, libm::cos(t)),
            dt: SVector::<f64, 2>::new(
                -2.0 * y[0] * y[0],
                -libm::sin(t) * y[1] + 2.0 * t / ((1.0 + t * t) * (1.0 + t * t)),
            ),
        },
        |t| [1.0 / (1.0 + t * t), libm::exp(libm::sin(t))],
        2.0,
        h,
    )
}

#[test]
fn every_method_converges_with_its_order_on_a_nonlinear_non_autonomous_problem() {
    for m in METHODS {
        let e: Vec<(f64, f64)> = [0.1, 0.05, 0.025]
            .iter()
            .map(|h| nonlinear(m, *h))
            .collect();
        let p = m.order() as f64;
        // Dense output: cubic Hermite for RODAS4, its own of order 3 (Rodas4P, Rodas4P2)
        // and 4 (Rodas5P): local error of order one more, as the step's at the midpoint.
        let dense = if m == RodasMethod::Rodas5P { 5.0 } else { 4.0 };
        for w in e.windows(2) {
            let order = libm::log2(w[0].0 / w[1].0);
            assert!(
                order > p - 0.3 && order < p + 0.6,
                "{m:?}: order {order}, {e:?}"
            );
            let order = libm::log2(w[0].1 / w[1].1);
            let ok = order > dense - 0.3 && order < dense + 0.6;
            assert!(ok, "{m:?}: dense order {order}, {e:?}");
        }
    }
}

/// Prothero–Robinson: y' = λ(y − sin t) + cos t, y(0) = 0, solution sin t for every λ;
/// with λ = −10⁶ and steps h ≫ 1/|λ| a Rosenbrock method's error is set by how its
/// stages treat the stiff forced term, where RODAS4 loses order.
fn prothero_robinson(m: RodasMethod, h: f64) -> (f64, f64) {
    let lam = -1e6;
    fixed_steps(
        m,
        move |t, y: &[f64; 1]| [lam * (y[0] - libm::sin(t)) + libm::cos(t)],
        move |t, _| Jacobian {
            dy: SMatrix::<f64, 1, 1>::new(lam),
            dt: SVector::<f64, 1>::new(-lam * libm::cos(t) - libm::sin(t)),
        },
        |t| [libm::sin(t)],
        2.0,
        h,
    )
}

#[test]
fn the_steinebach_methods_avoid_rodas4s_order_reduction_on_prothero_robinson() {
    let hs = [0.1, 0.05, 0.025];
    let e: Vec<Vec<(f64, f64)>> = METHODS
        .iter()
        .map(|m| hs.iter().map(|h| prothero_robinson(*m, *h)).collect())
        .collect();
    let order = |v: &[(f64, f64)]| libm::log2(v[0].0 / v[2].0) / 2.0;
    // RODAS4 drops to order ~1 at the step points (2e-9 at h = 0.1).
    let rodas4 = &e[0];
    assert!(order(rodas4) < 1.5, "RODAS4: {rodas4:?}");
    for (m, v) in METHODS.iter().zip(&e).skip(1) {
        // Order ~3 here, and at every step ≥ 100× below RODAS4 at the step points and
        // ≥ 10× at the midpoints (their dense output against RODAS4's Hermite).
        assert!(order(v) > 2.7, "{m:?}: {v:?}");
        for (a, b) in v.iter().zip(rodas4) {
            assert!(
                a.0 < 1e-2 * b.0 && a.1 < 0.1 * b.1,
                "{m:?}: {v:?} vs {rodas4:?}"
            );
        }
    }
}

/// y' = A y with A = [[−1, 1], [0, −10⁶]]: y₂ = e^(−10⁶ t), y₁ = e^(−t) + (e^(−t) −
/// e^(−10⁶ t))/(10⁶ − 1) from y(0) = [1, 1]; stiff (ratio 10⁶): every method with the
/// exact Jacobian, adaptive, within 10·rtol, its step not bounded by stability (an
/// explicit method needs ~10⁶ steps) and no evaluation spent on the Jacobian.
#[test]
fn every_method_solves_a_stiff_linear_system_with_an_exact_jacobian() {
    let lam = 1e6;
    let f = |_t: f64, y: &[f64; 2]| [-y[0] + y[1], -lam * y[1]];
    let jac = Jacobian {
        dy: SMatrix::<f64, 2, 2>::new(-1.0, 1.0, 0.0, -lam),
        dt: SVector::<f64, 2>::zeros(),
    };
    let exact = |t: f64| {
        let (e1, e2) = (libm::exp(-t), libm::exp(-lam * t));
        [e1 + (e1 - e2) / (lam - 1.0), e2]
    };
    for m in METHODS {
        for rtol in [1e-6, 1e-9] {
            let opts = Dp45Options::<2>::uniform(rtol, rtol * 1e-3);
            let mut s = Rodas::with_method(m, opts, 0.0, [1.0, 1.0]);
            let mut worst: f64 = 0.0;
            let mut ff = f;
            while s.t() < 2.0 {
                s.step_with_jacobian(&mut ff, &mut |_, _, _| Some(jac), 2.0)
                    .unwrap();
                let want = exact(s.t());
                worst = worst.max((s.y()[0] - want[0]).abs());
                worst = worst.max((s.y()[1] - want[1]).abs());
            }
            let st = s.stats();
            assert!(
                worst < 10.0 * rtol,
                "{m:?} rtol {rtol}: worst {worst}, {st:?}"
            );
            // 1 + s per accepted step (its stages and f at its end), s − 1 per rejected.
            let n = m.stages() as u64;
            assert_eq!(st.jacobian_evals, st.accepted, "{st:?}");
            assert_eq!(st.rhs_evals, 1 + n * st.accepted + (n - 1) * st.rejected);
            assert!(st.accepted < 2000, "{m:?} rtol {rtol}: {st:?}");
        }
    }
}

/// Adaptive on the oscillator y'' = −y: the dense output, sampled at five points of
/// every step, within 1e-7 of cos t at rtol 1e-10.
#[test]
fn every_method_has_an_accurate_dense_output() {
    for m in METHODS {
        let mut stats = Vec::new();
        for hermite in [false, true] {
            let opts = Dp45Options::<2>::uniform(1e-10, 1e-12);
            let mut s = Rodas::with_method(m, opts, 0.0, [1.0, 0.0]).with_hermite_dense(hermite);
            assert_eq!(s.hermite_dense(), hermite || m == RodasMethod::Rodas4);
            let worst = crate::integrate::tests::worst_dense_error(&mut s);
            assert!(worst < 1e-7, "{m:?} hermite {hermite}: {worst}");
            assert_eq!(s.method(), m);
            stats.push(s.stats());
        }
        // The dense output does not change the steps.
        assert_eq!(stats[0], stats[1], "{m:?}");
    }
}
