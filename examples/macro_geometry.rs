//! A new geometry declared inline with the proc-macro: the classic parallel-plate torsional
//! mirror with a shorter gap, its controller run in closed loop on a 2° set-point.
//!
//! Run with `cargo run --example macro_geometry`.

use mirror_runtime::{simulate, NoObserver, Setpoint, SimOptions};

mirror_derive::device! {
    name = short_gap,
    description = "parallel-plate torsional mirror, 10 µm gap",
    geometry { W = 500e-6, L = 230e-6, d = 10e-6, eps = 8.85e-12 },
    helpers { s = sin(theta) },
    gamma = d / (L * s) * ln(d / (d - L * s)),
    c0 = eps * W * L / d,
    mechanics { k = 3.9e-6, omega_n = 26500.0, zeta = 0.2 },
    electrical { r = 100.0, cp = 3.0e-7 },
    operation { v_bias = 150.0, theta_min_deg = -0.2, theta_max_deg = 2.2 },
    controller { kappa = [0.0035, 1.0, 25.0], k = [1.0, 1.0, 1.0], sigma = [0.5, 0.5] },
}

fn main() {
    let dev = short_gap::Device;
    println!(
        "gains c = {:?}, series radius {:e} rad",
        short_gap::GAINS,
        short_gap::SERIES_RADIUS
    );
    println!("gamma family at 0: {:?}", short_gap::gamma_family(0.0));
    let target = 2.0f64.to_radians();
    let reference = Setpoint::<16>::paper(0.0, target).expect("set-point");
    let mut opts = SimOptions::new(reference.duration());
    opts.theta_range = [short_gap::THETA_MIN, short_gap::THETA_MAX];
    let r = simulate(&dev, &dev, &reference, &opts, &mut NoObserver).expect("simulation");
    println!(
        "stop: {}, max |z|/kappa = {:?}, max tracking error {:e} rad",
        r.stop_reason.as_str(),
        r.metrics.max_z_over_kappa,
        r.metrics.max_abs_error
    );
}
