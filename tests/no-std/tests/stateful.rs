//! The generated stateful law (`rectangular_observer.toml`: flatness law, extended-state
//! observer, θ and V_ap measured) against the same design run in the evaluator: outputs
//! and state derivatives agree at states spread over the operating range.

use mirror_codegen::{derive, parse_spec, InterpretedDevice};
use mirror_no_std::f64dev::rectangular_observer as m;
use mirror_runtime::nalgebra::SVector;
use mirror_runtime::{LoopController, StatefulController};

#[test]
fn compiled_outputs_and_state_derivatives_match_the_interpreted_design() {
    let src = include_str!("../rectangular_observer.toml");
    let design = derive(&parse_spec(src).expect("spec")).expect("design");
    assert_eq!(design.controller_states.len(), m::STATES);
    let dev = InterpretedDevice::new(&design);
    let mut worst = [0.0f64; 2];
    for i in 0..200 {
        let s = i as f64 / 199.0;
        let theta = -0.003 + 0.05 * s;
        let x = [theta, 3.0 * (7.0 * s).sin(), 200.0 + 120.0 * s];
        let yd = [theta * 0.9, 2.0 * (5.0 * s).cos(), 1e3 * s, -1e6 * s];
        let xc = [
            theta + 1e-5 * (11.0 * s).sin(),
            x[1] - 0.5,
            1e4 * (3.0 * s).cos(),
        ];
        let y = SVector::from([x[0], x[2]]);
        let out = m::Device.outputs(&SVector::from(xc), &y, &yd);
        let dxc = m::Device.state_derivative(&SVector::from(xc), &y, &yd);
        let want_u = LoopController::control(&dev, &xc, &x, &yd).u;
        let mut want_d = [0.0; 3];
        LoopController::state_derivative(&dev, &xc, &x, &yd, &mut want_d);
        worst[0] = worst[0].max((out[0] - want_u).abs() / want_u.abs().max(1.0));
        for k in 0..3 {
            worst[1] = worst[1].max((dxc[k] - want_d[k]).abs() / want_d[k].abs().max(1.0));
        }
    }
    assert!(
        worst[0] < 1e-12,
        "u: worst relative difference {:e}",
        worst[0]
    );
    assert!(
        worst[1] < 1e-12,
        "ẋ_c: worst relative difference {:e}",
        worst[1]
    );
}

/// The generated `advance` and `sample` (one fused program) are the classical RK4 step of the
/// generated `state_derivative`, in f64 and f32, to rounding, and `sample`'s outputs are
/// `outputs`'.
#[test]
fn fused_advance_is_the_rk4_step_of_the_state_derivative() {
    use mirror_no_std::f32dev::rectangular_observer as m32;
    use mirror_runtime::law::rk4_advance_vector;
    let dt = 5e-6;
    let mut worst = [0.0f64; 2];
    for i in 0..100 {
        let s = i as f64 / 99.0;
        let theta = -0.003 + 0.05 * s;
        let y = [theta, 200.0 + 120.0 * s];
        let yd = [theta * 0.9, 2.0 * (5.0 * s).cos(), 1e3 * s, -1e6 * s];
        let xc0 = [
            theta + 1e-5 * (11.0 * s).sin(),
            3.0 * s - 1.5,
            1e4 * (3.0 * s).cos(),
        ];
        let xc0 = SVector::from(xc0);
        let (mut fused, mut plain, mut sampled) = (xc0, xc0, xc0);
        let y = SVector::from(y);
        m::Device.advance(&mut fused, &y, &yd, dt);
        let out_s = m::Device.sample(&mut sampled, &y, &yd, dt);
        let out_o = m::Device.outputs(&xc0, &y, &yd);
        assert_eq!(sampled, fused);
        for k in 0..5 {
            assert!(
                (out_s[k] - out_o[k]).abs() <= 1e-13 * out_o[k].abs().max(1.0),
                "output {k}: {} against {}",
                out_s[k],
                out_o[k]
            );
        }
        rk4_advance_vector(&mut plain, dt, |x| m::Device.state_derivative(x, &y, &yd));
        for k in 0..3 {
            let scale = xc0[k].abs() + (plain[k] - xc0[k]).abs() + 1e-30;
            worst[0] = worst[0].max((fused[k] - plain[k]).abs() / scale);
        }
        let c = |v: f64| v as f32;
        let (y32, yd32) = (y.map(c), yd.map(c));
        let (mut f32s, mut p32) = (xc0.map(c), xc0.map(c));
        m32::Device.advance(&mut f32s, &y32, &yd32, dt as f32);
        rk4_advance_vector(&mut p32, dt as f32, |x| {
            m32::Device.state_derivative(x, &y32, &yd32)
        });
        for k in 0..3 {
            let scale = xc0[k].abs() + (p32[k] as f64 - xc0[k]).abs() + 1e-30;
            worst[1] = worst[1].max((f32s[k] - p32[k]).abs() as f64 / scale);
        }
    }
    assert!(
        worst[0] < 1e-13,
        "f64: worst relative difference {:e}",
        worst[0]
    );
    assert!(
        worst[1] < 1e-5,
        "f32: worst relative difference {:e}",
        worst[1]
    );
}

/// The module's gain matrix L is the design's gains (those of (s + ω_o)³), and C picks θ̂:
/// in f64 exactly, in f32 as the gains rounded to f32.
#[test]
fn the_gain_matrix_is_the_designs_gains() {
    use mirror_no_std::f32dev::rectangular_observer as m32;
    let src = include_str!("../rectangular_observer.toml");
    let design = derive(&parse_spec(src).expect("spec")).expect("design");
    let (_, wo) = design.observer.expect("an observer");
    assert_eq!(design.observer_gains, [3.0 * wo, 3.0 * wo * wo, wo.powi(3)]);
    assert_eq!(m::OMEGA_O, wo);
    assert_eq!(m::OBSERVER_L.shape(), (3, 1));
    assert_eq!(m::OBSERVER_L.as_slice(), &design.observer_gains[..]);
    assert_eq!(m::OBSERVER_L.as_slice(), &m::OBSERVER_GAINS[..]);
    let g32: Vec<f32> = design.observer_gains.iter().map(|&l| l as f32).collect();
    assert_eq!(m32::OBSERVER_L.as_slice(), &g32[..]);
    assert_eq!(m::OBSERVER_C.as_slice(), &[1.0, 0.0, 0.0]);
    assert_eq!(m32::OBSERVER_C.as_slice(), &[1.0f32, 0.0, 0.0]);
    // L·(y − C·x̂) with the consts is the column of gains times the innovation θ − θ̂.
    let xc = SVector::from([0.01, -2.0, 3e3]);
    let y = SVector::from([0.0125, 250.0]);
    let c = m::observer_correction(&xc, &y);
    for k in 0..3 {
        assert_eq!(c[k], design.observer_gains[k] * (0.0125 - 0.01));
    }
}

/// The generated ẋ_c is the observer's model plus L·(y − C·x̂): moving θ̂ away from the
/// measured θ (ω̂, d̂, y held) changes ẋ_c by `observer_correction`, in f64 and f32.
#[test]
fn the_state_derivative_carries_the_correction_l_times_the_innovation() {
    use mirror_no_std::f32dev::rectangular_observer as m32;
    let mut worst = [0.0f64; 2];
    for i in 0..50 {
        let s = i as f64 / 49.0;
        let theta = -0.003 + 0.05 * s;
        let y = SVector::from([theta, 200.0 + 120.0 * s]);
        let yd = [theta * 0.9, 2.0 * (5.0 * s).cos(), 1e3 * s, -1e6 * s];
        let e = 1e-6 * (1.0 + 3.0 * s);
        let at = SVector::from([theta, 3.0 * s - 1.5, 1e4 * (3.0 * s).cos()]);
        let mut off = at;
        off[0] = theta - e;
        let d0 = m::Device.state_derivative(&at, &y, &yd);
        let d1 = m::Device.state_derivative(&off, &y, &yd);
        let corr = m::observer_correction(&off, &y);
        assert_eq!(m::observer_correction(&at, &y), SVector::<f64, 3>::zeros());
        for k in 0..3 {
            let scale = d1[k].abs().max(d0[k].abs()).max(corr[k].abs());
            worst[0] = worst[0].max(((d1[k] - d0[k]) - corr[k]).abs() / scale);
        }
        let c = |v: f64| v as f32;
        let (y32, yd32, at32, off32) = (y.map(c), yd.map(c), at.map(c), off.map(c));
        let d0 = m32::Device.state_derivative(&at32, &y32, &yd32);
        let d1 = m32::Device.state_derivative(&off32, &y32, &yd32);
        let corr = m32::observer_correction(&off32, &y32);
        for k in 0..3 {
            let scale = d1[k].abs().max(d0[k].abs()).max(corr[k].abs());
            worst[1] = worst[1].max((((d1[k] - d0[k]) - corr[k]).abs() / scale) as f64);
        }
    }
    assert!(
        worst[0] < 1e-12,
        "f64: worst relative difference {:e}",
        worst[0]
    );
    assert!(
        worst[1] < 1e-4,
        "f32: worst relative difference {:e}",
        worst[1]
    );
}

/// The generated `control_gradient` (through `StatefulController::gradient` and the
/// simulator's `Stateful` adapter, its y columns placed at θ and V_ap) equals the
/// interpreted gradient program: u and every partial of u and ẋ_c, to 1e-12 relative, on
/// both sides of γ's series guard, with the estimates off the truth.
#[test]
fn compiled_gradient_matches_the_interpreted_program() {
    use mirror_runtime::{LoopGradient, Stateful};
    let src = include_str!("../rectangular_observer.toml");
    let design = derive(&parse_spec(src).expect("spec")).expect("design");
    let dev = InterpretedDevice::new(&design);
    let law = Stateful {
        law: &m::Device,
        initial: m::INITIAL_STATE,
        scale: [1.0; m::STATES],
        names: m::STATE_NAMES,
        kappa: m::KAPPA,
    };
    let r = m::SERIES_RADIUS;
    let thetas = [0.0, 0.5 * r, -0.999 * r, 1.001 * r, -1.5 * r, 0.02, 0.045];
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
    for (k, &theta) in thetas.iter().enumerate() {
        let s = k as f64 / 6.0;
        let x = [theta, 3.0 * (7.0 * s).sin(), 200.0 + 120.0 * s];
        let yd = [theta * 0.9, 2.0 * (5.0 * s).cos(), 1e3 * s, -1e6 * s];
        let xc = [theta + 1e-5, x[1] - 0.5, 1e4 * (3.0 * s).cos()];
        let (mut c, mut i) = (LoopGradient::default(), LoopGradient::default());
        assert!(LoopController::gradient(&law, &xc, &x, &yd, &mut c));
        assert!(LoopController::gradient(&dev, &xc, &x, &yd, &mut i));
        assert_eq!(c.du.dx[1], 0.0, "ω is not measured");
        let entries = |g: &LoopGradient| {
            let mut v = vec![g.u];
            for row in std::iter::once(&g.du).chain(&g.dxc[..m::STATES]) {
                v.extend(row.dx.iter().chain(&row.dyd).chain(&row.dxc[..m::STATES]));
            }
            v
        };
        let (ce, ie) = (entries(&c), entries(&i));
        assert!(ce.iter().any(|v| *v != 0.0));
        for (n, (a, b)) in ce.iter().zip(&ie).enumerate() {
            assert!(
                same(*a, *b) && a.is_finite(),
                "entry {n} at θ = {theta}: compiled {a} vs interpreted {b}"
            );
        }
        // A buffer too short is refused, not written past.
        let mut short = [0.0; 3];
        assert!(!m::Device.gradient(
            &SVector::from(xc),
            &SVector::from([x[0], x[2]]),
            &yd,
            &mut short
        ));
    }
}

/// RODAS on the compiled stateful law (`simulate_loop` through `Stateful`, plant and law
/// from the generated module) takes its Jacobians from the module: no right-hand-side
/// evaluations go to them (1 + 6 per accepted step + 5 per rejected one), where finite
/// differences of the loop [θ, ω, V_ap, θ̂, ω̂, d̂] would cost N + 1 = 7 more per step.
#[test]
fn rodas_on_the_compiled_stateful_law_takes_no_finite_differences() {
    use mirror_runtime::{simulate_loop, Integrator, NoObserver, Scan, SimOptions, Stateful};
    let src = include_str!("../rectangular_observer.toml");
    let design = derive(&parse_spec(src).expect("spec")).expect("design");
    let mut scale = [1.0; m::STATES];
    for (s, c) in scale.iter_mut().zip(&design.controller_states) {
        *s = c.scale;
    }
    let law = Stateful {
        law: &m::Device,
        initial: m::INITIAL_STATE,
        scale,
        names: m::STATE_NAMES,
        kappa: m::KAPPA,
    };
    let mut so = SimOptions::new(2e-3);
    so.integrator = Integrator::Rodas;
    so.theta_range = [m::THETA_MIN, m::THETA_MAX];
    let reference = Scan::new(1.0f64.to_radians(), 5e-3);
    let r = simulate_loop(&m::Device, &law, &reference, &so, &mut NoObserver).expect("rodas");
    let st = r.metrics.stats;
    assert_eq!(
        r.stop_reason,
        mirror_runtime::StopReason::Completed,
        "{st:?}"
    );
    assert!(st.accepted > 0 && st.jacobian_evals > 0, "{st:?}");
    assert_eq!(
        st.rhs_evals,
        1 + 6 * st.accepted + 5 * st.rejected,
        "{st:?}"
    );
}
