//! Stack high-water mark of one controller evaluation, measured by stack painting.
//!
//! In a thread with a known large stack, `measure` takes the address of a local as the
//! top, paints the `PAINT` bytes below it (all but the `SKIP` bytes nearest the top, where
//! the painter's own frame lives) with a pattern, runs one evaluation, and scans up from
//! the bottom for the first byte that is no longer the pattern: the distance from there to
//! the top is the deepest stack the evaluation touched (its frames plus the call from
//! `measure`; results below `SKIP` read as `SKIP`). Writing below the stack pointer is
//! outside Rust's memory model, hence `unsafe`; on the host targets the thread's stack
//! mapping is ours and nothing else uses that memory during the measurement.
//!
//! The numbers depend on the profile: `cargo test --release -p mirror-no-std --test stack
//! -- --nocapture` gives the optimised figures quoted in the README; the assertion only
//! catches gross growth (debug builds keep every temporary in its own slot).

use std::hint::black_box;

use mirror_no_std::{control_f32, control_f64, BUILTINS};

const PAINT: usize = 512 * 1024;
const SKIP: usize = 256;
const PATTERN: u8 = 0xA5;

#[inline(never)]
fn paint(top: usize) {
    for a in top - PAINT..top - SKIP {
        // SAFETY: inside this thread's stack (PAINT + margin < its size), below every
        // live frame (this one is within SKIP of `top`).
        unsafe { std::ptr::write_volatile(a as *mut u8, PATTERN) }
    }
}

#[inline(never)]
fn high_water(top: usize) -> usize {
    let mut a = top - PAINT;
    // SAFETY: as in `paint`; only reads.
    while a < top - SKIP && unsafe { std::ptr::read_volatile(a as *const u8) } == PATTERN {
        a += 1;
    }
    top - a
}

#[inline(never)]
fn measure(f: &dyn Fn()) -> usize {
    let marker = 0u8;
    let top = black_box(&marker) as *const u8 as usize;
    paint(top);
    f();
    high_water(top)
}

#[test]
fn one_control_evaluation_fits_in_a_small_stack() {
    let report = std::thread::Builder::new()
        .stack_size(PAINT + 4 * 1024 * 1024)
        .spawn(|| {
            let base = measure(&|| {
                black_box(());
            });
            let mut rows = vec![("empty call".to_string(), base)];
            for dev in BUILTINS {
                let p = dev.params_f64();
                // Outside and inside the series radius (the two code paths).
                for th in [0.5 * p.theta_max, 0.5 * p.series_radius] {
                    let x = [th, 0.0, p.v_b];
                    let yd = [th, 0.0, 0.0, 0.0];
                    let s64 = measure(&|| {
                        black_box(control_f64(black_box(dev), black_box(x), black_box(yd)));
                    });
                    let (x32, yd32) = (x.map(|v| v as f32), yd.map(|v| v as f32));
                    let s32 = measure(&|| {
                        black_box(control_f32(black_box(dev), black_box(x32), black_box(yd32)));
                    });
                    rows.push((format!("{} θ = {th:.3e} f64", dev.name()), s64));
                    rows.push((format!("{} θ = {th:.3e} f32", dev.name()), s32));
                }
            }
            // One sample of the observer-based law (outputs and the fused RK4 step of θ̂,
            // ω̂, d̂), the firmware's whole per-sample computation.
            {
                use mirror_no_std::{f32dev, f64dev};
                use mirror_runtime::nalgebra::SVector;
                use mirror_runtime::StatefulController;
                let (y, yd) = (SVector::from([0.02, 260.0]), [0.02, 0.1, 0.0, 0.0]);
                let s64 = measure(&|| {
                    let mut xc = black_box(f64dev::rectangular_observer::INITIAL_STATE);
                    let out = f64dev::rectangular_observer::Device.sample(
                        &mut xc,
                        black_box(&y),
                        black_box(&yd),
                        5e-6,
                    );
                    black_box((xc, out));
                });
                let (y32, yd32) = (y.map(|v| v as f32), yd.map(|v| v as f32));
                let s32 = measure(&|| {
                    let mut xc = black_box(f32dev::rectangular_observer::INITIAL_STATE);
                    let out = f32dev::rectangular_observer::Device.sample(
                        &mut xc,
                        black_box(&y32),
                        black_box(&yd32),
                        5e-6,
                    );
                    black_box((xc, out));
                });
                rows.push(("rectangular_observer sample f64".to_string(), s64));
                rows.push(("rectangular_observer sample f32".to_string(), s32));
            }
            rows
        })
        .unwrap()
        .join()
        .unwrap();
    let profile = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    for (what, bytes) in &report {
        eprintln!("stack high-water ({profile}): {what}: {bytes} B");
    }
    for (what, bytes) in &report {
        assert!(*bytes < 64 * 1024, "{what}: {bytes} B of stack");
    }
}
