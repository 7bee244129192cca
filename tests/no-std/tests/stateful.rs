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
