//! Robustness of a nominal design (beyond the paper): the nominal controller against
//! perturbed plants, measurement noise, sampled-data control and an amplifier limit, with a
//! reproducible, parallel Monte Carlo.
//!
//! - **Plant perturbations.** A perturbed plant is derived from an edited copy of the nominal
//!   [`DeviceSpec`](mirror_codegen::spec::DeviceSpec) (k, C0, Cp, R, ζ, or the geometry
//!   value `d`, which also changes γ), and only its *plant* program is used; the controller is
//!   always the nominal design's.
//!   k is scaled at fixed J and b (so ω_n and ζ move with it); ζ is scaled through b.
//! - **Measurement noise.** [`NoisyController`] adds seeded Gaussian noise to θ, ω and V_ap
//!   before the nominal law computes u. The reported z_i are the true errors (noise-free
//!   state), so the constraints are checked on what the mirror actually does. Noise needs
//!   sampled-data control (a zero-order hold on u at a fixed rate): inside an adaptive
//!   integrator's right-hand side it would not be well defined.
//! - **Amplifier limit.** [`SaturatedPlant`] clamps V_sp = u + V_B to [−V_max, V_max].
//! - **Corners.** Every corner of the tolerance box runs before the draws (2^m runs for m
//!   toleranced parameters), so a box's claim holds where the draws rarely go.
//! - **Monte Carlo.** Every sample draws each factor uniformly in `scale·(1 ± tol)` from a
//!   xoshiro256** stream seeded by (seed, sample index) through splitmix64, so a sample is
//!   reproducible on its own and the result order does not depend on the thread schedule.

mod perturb;
mod random;
mod sample;
mod settings;
mod summary;
mod wrappers;

pub use perturb::{has_gap, perturbed_spec, Factors};
pub use random::{noise_seed, splitmix64, Rng};
pub use sample::{final_hold, Job, SampleRow, Study};
pub use settings::Settings;
pub use summary::Report;
pub use wrappers::{NoisyController, SaturatedPlant};

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use mirror_codegen::{Design, InterpretedDevice};

/// Names of the perturbable plant parameters, in the order of every `[f64; 6]` below.
pub const PARAMS: [&str; 6] = ["k", "c0", "cp", "r", "zeta", "d"];

/// Number of perturbable parameters.
pub const NPARAMS: usize = PARAMS.len();

/// Sampling rate used when noise is on and no rate is given, in Hz.
pub const DEFAULT_NOISE_RATE_HZ: f64 = 1e6;

/// Runs every corner of the box, every random draw and the center run on
/// `settings.threads` threads (results in order, independent of the schedule);
/// `progress(done, total)` is called after each job.
pub fn run(
    nominal: &Design,
    settings: &Settings,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Report, String> {
    settings.validate()?;
    if (settings.tol[5] > 0.0 || settings.scale[5] != 1.0) && !has_gap(&nominal.spec) {
        return Err(format!(
            "device `{}` has no geometry parameter `d`; --d-tol and --scale d=F need one",
            nominal.spec.name
        ));
    }
    let study = Study { nominal, settings };
    let corners = settings.corner_count();
    let n = settings.samples;
    // Jobs: the corners, then the draws, then the center run.
    let total = corners + n + 1;
    let job_of = |j: usize| {
        if j < corners {
            Job::Corner(j as u32)
        } else if j < corners + n {
            Job::Draw(j - corners)
        } else {
            Job::Center
        }
    };
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<SampleRow>>> = Mutex::new(vec![None; total]);
    let workers = settings.threads.min(total).max(1);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                let ctrl = InterpretedDevice::new(nominal);
                loop {
                    let job = next.fetch_add(1, Ordering::Relaxed);
                    if job >= total {
                        break;
                    }
                    let row = study.run_sample(&ctrl, job_of(job));
                    if let Ok(mut s) = slots.lock() {
                        s[job] = Some(row);
                    }
                    progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
                }
            });
        }
    });
    let mut rows: Vec<SampleRow> = slots
        .into_inner()
        .map_err(|_| "a worker thread panicked".to_string())?
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| "a worker thread did not finish its sample".to_string())?;
    let center = rows.pop().ok_or("no center run")?;
    let draws = rows.split_off(corners);
    Ok(Report {
        settings: settings.clone(),
        center,
        corners: rows,
        rows: draws,
    })
}
