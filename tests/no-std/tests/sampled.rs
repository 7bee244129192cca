//! The firmware form of the generated laws: `mirror_runtime::Sampled`, stepped once per
//! sample with the measurement and the reference (zero-order hold), no allocation, in f64
//! and f32, with the signals read by name.

use mirror_no_std::{f32dev, f64dev};
use mirror_runtime::integrate::rk4_step;
use mirror_runtime::nalgebra::SVector;
use mirror_runtime::{Plant, Reference, SampledStateless, Setpoint, StatefulController};

/// The paper's set-point time line 0 → 0.5° → 0 (degree-9 moves, holds), sampled at 1 MHz, the
/// plant integrated by RK4 between samples with u held: the law keeps |θ − y_d| < κ1.
#[test]
fn the_paper_law_tracks_a_set_point_as_firmware_would_run_it() {
    let dev = f64dev::rectangular::Device;
    let mut law = SampledStateless::new(dev, SVector::zeros());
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
        let u = law.step(&SVector::from(x), &yd, dt);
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
        <f64dev::rectangular::Device as StatefulController<f64, 0, 3, 5>>::OUTPUTS,
        ["u", "z1", "z2", "z3", "alpha2"]
    );
}

/// The f32 module through the same API: at rest with y_d ≡ 0 it commands nothing.
#[test]
fn the_f32_module_steps_too() {
    let dev = f32dev::rectangular::Device;
    let mut law = SampledStateless::<_, f32>::new(dev, SVector::zeros());
    let u = law.step(&SVector::from([0.0, 0.0, dev.bias()]), &[0.0; 4], 1e-5);
    assert!(u.abs() < 1e-2, "u = {u}");
    assert_eq!(law.signal("z3").map(f32::is_finite), Some(true));
}

/// Runs the observer-based law of `rectangular_observer.toml` as firmware: one `step()` per
/// sample at `rate_hz`, reading θ and V_ap only; the plant is integrated by RK4 between
/// samples with u held. Returns (max |θ − y_d|, max |ω̂ − ω|, peak |ω|, final θ).
fn observer_firmware_run<T, D>(dev: D, init: SVector<T, 3>, rate_hz: f64) -> (f64, f64, f64, f64)
where
    T: mirror_runtime::Real + Into<f64> + From<f32>,
    D: StatefulController<T, 3, 2, 5> + Copy,
    f64dev::rectangular_observer::Device: Plant<f64>,
{
    use mirror_runtime::Sampled;
    let plant = f64dev::rectangular_observer::Device;
    let mut law = Sampled::new(dev, init);
    let reference = Setpoint::<16>::paper(0.0, 0.5f64.to_radians()).expect("set-point");
    let mut x = [0.0, 0.0, plant.bias()];
    let dt = 1.0 / rate_hz;
    let steps = (reference.duration() / dt) as usize;
    let (mut worst, mut worst_obs, mut peak_omega) = (0.0f64, 0.0f64, 0.0f64);
    let cast = |v: f64| T::from(v as f32);
    for k in 0..steps {
        let t = k as f64 * dt;
        let yd = reference.eval(t);
        let ydt = [cast(yd[0]), cast(yd[1]), cast(yd[2]), cast(yd[3])];
        let y = SVector::from([cast(x[0]), cast(x[2])]);
        let u: f64 = law.step(&y, &ydt, cast(dt)).into();
        assert!(u.is_finite(), "sample {k}: u = {u}");
        let v_sp = u + plant.bias();
        let mut f = |_t: f64, s: &[f64; 3]| plant.rhs(s, v_sp);
        x = rk4_step(&mut f, t, &x, dt);
        worst = worst.max((x[0] - yd[0]).abs());
        let omega_hat: f64 = law.state()[1].into();
        worst_obs = worst_obs.max((omega_hat - x[1]).abs());
        peak_omega = peak_omega.max(x[1].abs());
    }
    (worst, worst_obs, peak_omega, x[0])
}

/// Output feedback at a firmware rate: the flatness law with an extended-state observer,
/// reading θ and V_ap only (no ω sensor), stepped at 200 kHz in f64 and f32, tracks the
/// 0 → 0.5° → 0 set-point time line and its ω̂ follows ω.
#[test]
fn the_observer_based_law_runs_at_200_khz_reading_theta_and_vap_only() {
    use f64dev::rectangular_observer as m64;
    assert_eq!(m64::MEASURED, [0, 2]);
    assert_eq!(m64::STATE_NAMES, ["theta_hat", "omega_hat", "d_hat"]);
    assert_eq!(m64::SAMPLE_RATE_HZ, 2e5);
    let rate = m64::SAMPLE_RATE_HZ;
    let (e64, o64, w64, end64) = observer_firmware_run(m64::Device, m64::INITIAL_STATE, rate);
    use f32dev::rectangular_observer as m32;
    let (e32, o32, w32, end32) = observer_firmware_run(m32::Device, m32::INITIAL_STATE, rate);
    // Measured: max |θ − y_d| = 6.35e-5 rad (κ1/55), |ω̂ − ω| ≤ 0.33 rad/s of a 4.3 rad/s peak.
    for (e, o, w, end) in [(e64, o64, w64, end64), (e32, o32, w32, end32)] {
        assert!(e < 1e-4, "max |θ − y_d| = {e:e}");
        assert!(
            o < 0.1 * w,
            "max |ω̂ − ω| = {o:e} against a peak |ω| of {w:e}"
        );
        assert!(end.abs() < 1e-8, "final θ = {end:e}");
    }
    assert!(
        (e32 - e64).abs() < 1e-3 * e64,
        "f32 {e32:e} against f64 {e64:e}"
    );
}
