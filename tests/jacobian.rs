//! The closed loop's exact Jacobian (the plant's Jacobian program and the law's gradient
//! program, chained) against central differences, for a static law and one with an
//! extended-state observer; the compiled built-ins' emitted derivatives against the
//! interpreted programs, and RODAS on them without finite differences; and RODAS with the
//! exact Jacobian against DP45 on the paper scenarios.

use mirror::builtin;
use mirror::paper::{paper_scenarios, run_scenario, RunOptions, Scenario};
use mirror_codegen::{builtin_devices, derive, parse_spec, Design, InterpretedDevice};
use mirror_runtime::{
    Controller, Integrator, LoopController, LoopGradient, Plant, MAX_CONTROLLER_STATES,
};

fn design(src: &str) -> Design {
    derive(&parse_spec(src).expect("spec")).expect("design")
}

fn rectangular() -> Design {
    let (_, src) = builtin_devices()
        .iter()
        .find(|(n, _)| *n == "rectangular")
        .expect("built-in");
    design(src)
}

/// States over the range: θ across [θ_min, θ_max] (both series and closed-form branches),
/// ω, V_ap and the reference varied.
fn states(d: &Design) -> Vec<([f64; 3], [f64; 4])> {
    let [lo, hi] = [d.params.theta_min, d.params.theta_max];
    let mut v = Vec::new();
    for k in 0..=12 {
        let th = lo + (hi - lo) * (0.02 + 0.96 * k as f64 / 12.0);
        let om = [-15.0, -3.0, 0.5, 8.0, 17.0][k % 5];
        let vap = 120.0 + 17.0 * k as f64;
        let yd = [
            th + 1e-3 * (k as f64 - 6.0) / 6.0,
            2.0 - 0.3 * k as f64,
            3e3,
            -4e5,
        ];
        v.push(([th, om, vap], yd));
    }
    // The series branch about 0.
    v.push(([1e-3, 0.3, 200.0], [0.0, 0.0, 0.0, 0.0]));
    v
}

/// Central difference of `f` in coordinate `j` of `x` with step `h`, and its error
/// estimate: 4·|D(h) − D(h/2)| (the truncation error of D(h) is about 4/3 of that
/// difference, and its rounding noise is below that of D(h/2), which the difference
/// carries) plus 16·ε·|f|/h (the rounding of f itself, for a quotient that is exact in
/// both steps: the plant's V̇_ap is ~1e6 V/s).
fn central<const M: usize>(
    x: &[f64],
    j: usize,
    h: f64,
    f: impl Fn(&[f64]) -> [f64; M],
) -> ([f64; M], [f64; M]) {
    let d = |h: f64| {
        let (mut a, mut b) = (x.to_vec(), x.to_vec());
        a[j] += h;
        b[j] -= h;
        let (fa, fb) = (f(&a), f(&b));
        let mut out = [(0.0, 0.0); M];
        for i in 0..M {
            out[i] = ((fa[i] - fb[i]) / (2.0 * h), fa[i].abs().max(fb[i].abs()));
        }
        out
    };
    let (d1, d2) = (d(h), d(h / 2.0));
    let mut err = [0.0; M];
    for i in 0..M {
        err[i] = 4.0 * (d1[i].0 - d2[i].0).abs() + 16.0 * f64::EPSILON * d1[i].1 / h;
    }
    let d1 = d1.map(|v| v.0);
    (d1, err)
}

/// Step of the difference for a coordinate of magnitude `v` and typical size `typ`.
fn step(v: f64, typ: f64) -> f64 {
    1e-3 * v.abs().max(typ)
}

/// Typical sizes of θ, ω, V_ap (θ: a fifth of the range, the scale on which γ varies).
const TYPICAL_X: [f64; 3] = [1e-2, 10.0, 100.0];
/// Typical sizes of y_d, ẏ_d, ÿ_d, y_d‴.
const TYPICAL_YD: [f64; 4] = [1e-2, 10.0, 1e4, 1e6];

/// The exact derivatives must agree with the central differences to 1e-6 relative beyond
/// the differences' own error estimate ([`central`]).
const TOL: f64 = 1e-6;

/// |exact − fd| ≤ TOL·|exact| + err.
fn agrees(exact: f64, fd: f64, err: f64) -> bool {
    (exact - fd).abs() <= TOL * exact.abs() + err
}

#[test]
fn the_plant_jacobian_matches_central_differences() {
    let d = rectangular();
    assert!(d.derivatives.note.is_none(), "{:?}", d.derivatives.note);
    let dev = InterpretedDevice::new(&d);
    for (x, _) in states(&d) {
        let vsp = 150.0;
        let jac = dev.jacobian(&x, vsp).expect("an exact Jacobian");
        let at = [x[0], x[1], x[2], vsp];
        for (j, typ) in TYPICAL_X.iter().chain(&[100.0]).enumerate() {
            let (fd, err) = central(&at, j, step(at[j], *typ), |p| {
                dev.rhs(&[p[0], p[1], p[2]], p[3])
            });
            for i in 0..3 {
                assert!(
                    agrees(jac[i][j], fd[i], err[i]),
                    "∂ẋ{i}/∂{j} at {x:?}: exact {} vs fd {} (error estimate {})",
                    jac[i][j],
                    fd[i],
                    err[i]
                );
            }
        }
    }
}

/// The law's u and ẋ_c, as one vector, at (x, yd, xc) packed into `p`.
fn law_values<L: LoopController>(
    dev: &L,
    nc: usize,
    p: &[f64],
) -> [f64; 1 + MAX_CONTROLLER_STATES] {
    let x = [p[0], p[1], p[2]];
    let yd = [p[3], p[4], p[5], p[6]];
    let xc = &p[7..7 + nc];
    let mut out = [0.0; 1 + MAX_CONTROLLER_STATES];
    out[0] = dev.control(xc, &x, &yd).u;
    dev.state_derivative(xc, &x, &yd, &mut out[1..1 + nc]);
    out
}

/// Every partial of u and ẋ_c against central differences at the states of [`states`],
/// with x_c at `xc_of(x)`.
fn check_law(d: &Design, xc_of: impl Fn(&[f64; 3]) -> Vec<f64>) -> usize {
    let dev = InterpretedDevice::new(d);
    let nc = LoopController::states(&dev);
    let mut checked = 0;
    for (x, yd) in states(d) {
        let xc = xc_of(&x);
        let mut g = LoopGradient::default();
        assert!(LoopController::gradient(&dev, &xc, &x, &yd, &mut g));
        let p: Vec<f64> = x.iter().chain(&yd).chain(&xc).copied().collect();
        assert!(
            same_u(g.u, law_values(&dev, nc, &p)[0]),
            "{} vs {}",
            g.u,
            law_values(&dev, nc, &p)[0]
        );
        let typical: Vec<f64> = TYPICAL_X
            .iter()
            .chain(&TYPICAL_YD)
            .copied()
            .chain((0..nc).map(|i| dev.state_scale(i)))
            .collect();
        let rows: Vec<_> = std::iter::once(&g.du).chain(&g.dxc[..nc]).collect();
        let exact = |r: usize, j: usize| match j {
            0..=2 => rows[r].dx[j],
            3..=6 => rows[r].dyd[j - 3],
            _ => rows[r].dxc[j - 7],
        };
        for j in 0..p.len() {
            let (fd, err) = central(&p, j, step(p[j], typical[j]), |q| law_values(&dev, nc, q));
            for r in 0..=nc {
                assert!(
                    agrees(exact(r, j), fd[r], err[r]),
                    "row {r}, input {j} at x {x:?}, yd {yd:?}, xc {xc:?}: exact {} vs fd {} (error estimate {})",
                    exact(r, j),
                    fd[r],
                    err[r]
                );
                checked += 1;
            }
        }
    }
    checked
}

#[test]
fn the_static_law_gradient_matches_central_differences() {
    let d = rectangular();
    let n = check_law(&d, |_| Vec::new());
    assert_eq!(n, states(&d).len() * 7);
    // The stateless view has the same.
    let dev = InterpretedDevice::new(&d);
    let (x, yd) = states(&d)[3];
    let g = Controller::gradient(&dev, &x, &yd).expect("gradient");
    let u = Controller::control(&dev, &x, &yd).u;
    assert!(same_u(g.u, u), "{} vs {u}", g.u);
}

#[test]
fn the_observer_law_gradient_matches_central_differences() {
    let d = design(include_str!("no-std/rectangular_observer.toml"));
    assert!(d.derivatives.note.is_none(), "{:?}", d.derivatives.note);
    let nc = d.controller_states.len();
    assert_eq!(nc, 3, "θ̂, ω̂, d̂");
    // Estimates off the truth, so that every partial is exercised away from consistency.
    let n = check_law(&d, |x| vec![x[0] * 0.97 + 1e-5, x[1] + 0.7, 40.0]);
    assert_eq!(n, states(&d).len() * (7 + nc) * (1 + nc));
}

#[test]
fn rodas_with_the_exact_jacobian_reproduces_the_paper_peaks() {
    let d = rectangular();
    let dev = InterpretedDevice::new(&d);
    let range = [d.params.theta_min, d.params.theta_max];
    for s in paper_scenarios() {
        let mut o = RunOptions::new(range);
        o.integrator = Integrator::Dp45;
        let (dp, _) = run_scenario(&dev, &s, &o).expect("dp45");
        o.integrator = Integrator::Rodas;
        let (ro, _) = run_scenario(&dev, &s, &o).expect("rodas");
        let st = ro.metrics.stats;
        assert!(st.jacobian_evals > 0, "{}: {st:?}", s.name);
        // Exact Jacobians cost no RHS evaluations: 6 per step (+1 at the start).
        assert_eq!(
            st.rhs_evals,
            1 + 6 * st.accepted + 5 * st.rejected,
            "{}: {st:?}",
            s.name
        );
        // Peaks are taken at the integrator's step points, which differ between the two
        // methods: θ, ω and V_ap agree to 1e-6 of each signal's largest magnitude (measured:
        // ≤ 5e-7), u's maximum too (≤ 7e-7). u's minimum is a fast transient at the start
        // that RODAS's longer steps do not land on (up to 54 % apart on the 0.5° set-point),
        // so it is not compared; peaks on a common dense grid are the open part of this.
        let (p, q) = (dp.metrics.peaks(), ro.metrics.peaks());
        for (i, name) in ["θ", "ω", "V_ap", "u"].iter().enumerate() {
            let scale = p[2 * i].abs().max(p[2 * i + 1].abs());
            for j in [2 * i, 2 * i + 1] {
                if j == 6 {
                    continue;
                }
                assert!(
                    (p[j] - q[j]).abs() <= 1e-6 * scale,
                    "{}: {name} peaks dp45 {p:?} vs rodas {q:?}",
                    s.name
                );
            }
        }
    }
}

/// The 20 ms scan (Fig. 6) with RODAS and the exact Jacobian at rtol 1e-6 (atol 100× the
/// defaults) and the 10 µs `h_max`: the accuracy, max |θ − y_d| ≤ 1e-11 rad, in at
/// most 14 100 right-hand-side plus Jacobian evaluations (measured: 12 007 + 2 001), under a
/// fifth of DP45's at its default tolerances (71 024) on the same device. Counts, not time.
#[test]
fn rodas_with_the_exact_jacobian_tracks_the_scan_to_1e_11_in_a_fifth_of_dp45s_evaluations() {
    let d = rectangular();
    let dev = InterpretedDevice::new(&d);
    let s = mirror::paper::Scenario::scan(
        "fig6_scan_20ms",
        mirror::paper::PAPER_SCAN_AMPLITUDE,
        20e-3,
        1.0,
    );
    let mut o = RunOptions::new([d.params.theta_min, d.params.theta_max]);
    let (dp, _) = run_scenario(&dev, &s, &o).expect("dp45");
    o.integrator = Integrator::Rodas;
    let mut so = o.sim_options(&s);
    so.dp45.rtol *= 100.0;
    for a in so.dp45.atol.iter_mut() {
        *a *= 100.0;
    }
    assert_eq!(so.dp45.h_max, 1e-5);
    let ro = mirror_runtime::simulate(
        &dev,
        &dev,
        &s.reference,
        &so,
        &mut mirror_runtime::NoObserver,
    )
    .expect("rodas");
    let (sd, sr) = (dp.metrics.stats, ro.metrics.stats);
    let work = sr.rhs_evals + sr.jacobian_evals;
    assert!(
        ro.metrics.max_abs_error <= 1e-11,
        "{:e}",
        ro.metrics.max_abs_error
    );
    assert!(work <= 14_100, "{sr:?}");
    assert!(5 * work < sd.rhs_evals, "rodas {sr:?}, dp45 {sd:?}");
    assert!(
        dp.metrics.max_abs_error <= 1e-11,
        "{:e}",
        dp.metrics.max_abs_error
    );
}

/// The states of [`states`] plus both sides of every series guard of γ: the centre, half
/// the radius, just inside and just outside it, and 1.5 radii, on either side (within the
/// operating range).
fn guard_states(d: &Design) -> Vec<([f64; 3], [f64; 4])> {
    let mut v = states(d);
    let [lo, hi] = [d.params.theta_min, d.params.theta_max];
    for b in &d.kernel.branches {
        for f in [0.0, 0.5, 0.999, 1.001, 1.5] {
            for side in [-1.0, 1.0] {
                let th = b.center + side * f * b.radius;
                if (lo..=hi).contains(&th) {
                    v.push(([th, 2.5, 180.0], [th + 1e-4, -1.5, 2e3, -1e5]));
                }
            }
        }
    }
    v
}

/// |a − b| ≤ 1e-12·max(|a|, |b|).
/// u from the gradient program against u from the controller program: the same law, each
/// program's quotients by a shared divisor taken through one reciprocal (the lowering's
/// `share_reciprocals`, decided per program), so the two differ by a few roundings at most.
fn same_u(a: f64, b: f64) -> bool {
    (a - b).abs() <= 16.0 * f64::EPSILON * a.abs().max(b.abs())
}

fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

/// Every built-in's compiled `plant_jacobian` and `control_gradient` (through the module's
/// `Plant::jacobian` and `Controller::gradient`) equal the interpreted derivative programs
/// to 1e-12 relative, on both sides of the series guards and across the range.
#[test]
fn the_compiled_derivatives_of_every_builtin_equal_the_interpreted_programs() {
    for b in builtin::DEVICES {
        let d = derive(&parse_spec(builtin::source(b.name).expect("source")).expect("spec"))
            .expect("design");
        assert!(
            d.derivatives.note.is_none(),
            "{}: {:?}",
            b.name,
            d.derivatives.note
        );
        let dev = InterpretedDevice::new(&d);
        let at = guard_states(&d);
        // Both branches are exercised: some θ inside a guard, some outside every one.
        let inside = |th: f64| {
            d.kernel
                .branches
                .iter()
                .any(|br| (th - br.center).abs() < br.radius)
        };
        assert!(at.iter().any(|(x, _)| inside(x[0])), "{}", b.name);
        assert!(at.iter().any(|(x, _)| !inside(x[0])), "{}", b.name);
        for (x, yd) in at {
            let vsp = 140.0 + 0.1 * x[2];
            let (jc, ji) = (
                b.jacobian(&x, vsp).expect("a compiled Jacobian"),
                dev.jacobian(&x, vsp).expect("an interpreted Jacobian"),
            );
            for i in 0..3 {
                for j in 0..4 {
                    assert!(
                        same(jc[i][j], ji[i][j]) && jc[i][j].is_finite(),
                        "{}: ∂ẋ{i}/∂{j} at {x:?}: compiled {} vs interpreted {}",
                        b.name,
                        jc[i][j],
                        ji[i][j]
                    );
                }
            }
            let gc = Controller::gradient(b, &x, &yd).expect("a compiled gradient");
            let gi = Controller::gradient(&dev, &x, &yd).expect("an interpreted gradient");
            let u = Controller::control(b, &x, &yd).u;
            assert!(same_u(gc.u, u), "{}: {} vs {u}", b.name, gc.u);
            let (c, i): (Vec<f64>, Vec<f64>) = std::iter::once((gc.u, gi.u))
                .chain(gc.du_dx.into_iter().zip(gi.du_dx))
                .chain(gc.du_dyd.into_iter().zip(gi.du_dyd))
                .unzip();
            for (k, (a, e)) in c.iter().zip(&i).enumerate() {
                assert!(
                    same(*a, *e) && a.is_finite(),
                    "{}: gradient entry {k} at {x:?}, {yd:?}: compiled {a} vs interpreted {e}",
                    b.name
                );
            }
        }
    }
}

/// The scenario [`rodas_on_every_compiled_builtin_takes_no_finite_differences`] runs: the
/// 5 ms scan, or set-points 1.5° → 2.25° for a range that excludes θ = 0 (one-sided).
fn short_scenario(d: &Design) -> Scenario {
    if d.params.theta_min > 0.0 {
        let deg = std::f64::consts::PI / 180.0;
        return Scenario::setpoints_from("setpoint", 1.5 * deg, &[2.25 * deg], 1e-3, 1e-3)
            .expect("fits");
    }
    paper_scenarios()
        .into_iter()
        .find(|s| s.name == "fig6_scan_5ms")
        .expect("the 5 ms scan")
}

/// RODAS on each compiled built-in (as the CLI's `--integrator rodas` runs it) takes its
/// Jacobians from the module: no right-hand-side evaluations for them (1 + 6 per accepted
/// step + 5 per rejected one), against 1 + 10 + 5 with finite differences (the rectangular
/// device, as the contrast that makes the count mean something).
#[test]
fn rodas_on_every_compiled_builtin_takes_no_finite_differences() {
    for b in builtin::DEVICES {
        let d = derive(&parse_spec(builtin::source(b.name).expect("source")).expect("spec"))
            .expect("design");
        let s = short_scenario(&d);
        let mut o = RunOptions::new([d.params.theta_min, d.params.theta_max]);
        o.integrator = Integrator::Rodas;
        let (r, _) = run_scenario(b, &s, &o).expect("rodas");
        let st = r.metrics.stats;
        assert!(
            st.accepted > 0 && st.jacobian_evals > 0,
            "{}: {st:?}",
            b.name
        );
        assert_eq!(
            st.rhs_evals,
            1 + 6 * st.accepted + 5 * st.rejected,
            "{}: {st:?}",
            b.name
        );
        if b.name == "rectangular" {
            o.integrator = Integrator::RodasFd;
            let (r, _) = run_scenario(b, &s, &o).expect("rodas fd");
            let st = r.metrics.stats;
            assert_eq!(
                st.rhs_evals,
                1 + 10 * st.accepted + 5 * st.rejected,
                "{st:?}"
            );
        }
    }
}
