//! The generated stateful law (`rectangular_observer.toml`: flatness law, extended-state
//! observer, θ and V_ap measured) against the same design run in the evaluator: outputs
//! and state derivatives agree at states spread over the operating range.

use mirror_codegen::{derive, parse_spec, InterpretedDevice};
use mirror_no_std::f64dev::rectangular_observer as m;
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
        let y = [x[0], x[2]];
        let mut out = [0.0; 5];
        m::Device.outputs(&xc, &y, &yd, &mut out);
        let mut dxc = [0.0; 3];
        m::Device.state_derivative(&xc, &y, &yd, &mut dxc);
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
    use mirror_runtime::law::rk4_advance;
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
        let (mut fused, mut plain, mut sampled) = (xc0, xc0, xc0);
        m::Device.advance(&mut fused, &y, &yd, dt);
        let (mut out_s, mut out_o) = ([0.0; 5], [0.0; 5]);
        m::Device.sample(&mut sampled, &y, &yd, dt, &mut out_s);
        m::Device.outputs(&xc0, &y, &yd, &mut out_o);
        assert_eq!(sampled, fused);
        for k in 0..5 {
            assert!(
                (out_s[k] - out_o[k]).abs() <= 1e-13 * out_o[k].abs().max(1.0),
                "output {k}: {} against {}",
                out_s[k],
                out_o[k]
            );
        }
        rk4_advance(&mut plain, dt, |x, d| {
            m::Device.state_derivative(x, &y, &yd, d)
        });
        for k in 0..3 {
            let scale = xc0[k].abs() + (plain[k] - xc0[k]).abs() + 1e-30;
            worst[0] = worst[0].max((fused[k] - plain[k]).abs() / scale);
        }
        let c = |v: f64| v as f32;
        let (y32, yd32) = (y.map(c), yd.map(c));
        let (mut f32s, mut p32) = (xc0.map(c), xc0.map(c));
        m32::Device.advance(&mut f32s, &y32, &yd32, dt as f32);
        rk4_advance(&mut p32, dt as f32, |x, d| {
            m32::Device.state_derivative(x, &y32, &yd32, d)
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
