//! The firmware form of the generated laws: `mirror_runtime::Sampled`, stepped once per
//! sample with the measurement and the reference (zero-order hold), no allocation, in f64
//! and f32, with the signals read by name.

use mirror_no_std::{f32dev, f64dev};
use mirror_runtime::integrate::rk4_step;
use mirror_runtime::{Plant, Reference, SampledStateless, Setpoint, StatefulController};

/// The paper's set-point time line 0 → 0.5° → 0 (quintic moves, holds), sampled at 1 MHz, the
/// plant integrated by RK4 between samples with u held: the law keeps |θ − y_d| < κ1.
#[test]
fn the_paper_law_tracks_a_set_point_as_firmware_would_run_it() {
    let dev = f64dev::rectangular::Device;
    let mut law = SampledStateless::new(dev, []);
    let reference = Setpoint::<16>::paper(0.0, 0.5f64.to_radians()).expect("set-point");
    // At rest at the flat position with V_ap = V_B: every z_i is 0.
    let mut x = [0.0, 0.0, dev.bias()];
    let dt = 1e-6;
    let steps = (reference.duration() / dt) as usize;
    let mut worst = 0.0f64;
    let mut peak = 0.0f64;
    for k in 0..steps {
        let t = k as f64 * dt;
        let yd = reference.eval(t);
        let u = law.step(&x, &yd, dt);
        assert!(u.is_finite(), "sample {k}: u = {u}");
        let v_sp = u + dev.bias();
        let mut f = |_t: f64, s: &[f64; 3]| dev.rhs(s, v_sp);
        x = rk4_step(&mut f, t, &x, dt);
        let z1 = law.signal("z1").expect("z1 is a signal");
        worst = worst.max(z1.abs());
        peak = peak.max(x[0]);
    }
    assert!(worst < f64dev::rectangular::KAPPA[0], "max |z1| = {worst}");
    // The time line goes to 0.5° and back to 0.
    assert!((peak - 0.5f64.to_radians()).abs() < 1e-4, "peak θ = {peak}");
    assert!(x[0].abs() < 1e-4, "final θ = {}", x[0]);
    assert_eq!(
        <f64dev::rectangular::Device as StatefulController<f64>>::OUTPUTS,
        &["u", "z1", "z2", "z3", "alpha2"]
    );
}

/// The f32 module through the same API: at rest with y_d ≡ 0 it commands nothing.
#[test]
fn the_f32_module_steps_too() {
    let dev = f32dev::rectangular::Device;
    let mut law = SampledStateless::<_, f32>::new(dev, []);
    let u = law.step(&[0.0, 0.0, dev.bias()], &[0.0; 4], 1e-5);
    assert!(u.abs() < 1e-2, "u = {u}");
    assert_eq!(law.signal("z3").map(f32::is_finite), Some(true));
}
