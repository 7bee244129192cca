//! Whole runs: the `robust` Monte Carlo's throughput and the `mirror paper` process.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

use mirror_codegen::Design;

use super::measure::median;
use super::{MonteCarlo, ProcessTiming};
use crate::paper::Scenario;
use crate::robust::{self, Settings};

/// Set-point targets of the Monte Carlo scenario, in degrees (from 0°): `mirror robust`'s
/// default on the rectangular device.
pub const MC_SETPOINTS_DEG: [f64; 2] = [2.5, 0.0];

/// Relative tolerance on k and on C0 of the Monte Carlo: `mirror robust`'s defaults.
pub const MC_TOL: f64 = 0.1;

/// The Monte Carlo's settings on `threads` threads: `mirror robust`'s defaults on the
/// rectangular device (set-points 0° → 2.5° → 0°, 5 ms moves, 2 ms holds, k and C0 ±10 %,
/// continuous control, seed 1).
fn mc_settings(samples: usize, threads: usize) -> Result<Settings, String> {
    let targets = MC_SETPOINTS_DEG.map(f64::to_radians);
    let scenario =
        Scenario::setpoints("setpoint", &targets, 5e-3, 2e-3).map_err(|e| e.to_string())?;
    let mut s = Settings::new(scenario, samples);
    s.tol[0] = MC_TOL;
    s.tol[1] = MC_TOL;
    s.threads = threads;
    Ok(s)
}

/// Samples per second of [`robust::run`] (the code of `mirror robust`) with `samples`
/// samples, at one thread and at every available thread (one timed run each, after an
/// untimed run of one sample).
pub(super) fn monte_carlo(design: &Design, samples: usize) -> Result<MonteCarlo, String> {
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    let quiet = |_: usize, _: usize| {};
    robust::run(design, &mc_settings(1, 1)?, &quiet)?;
    let mut per_s = [0.0; 2];
    for (slot, threads) in per_s.iter_mut().zip([1, all]) {
        let s = mc_settings(samples, threads)?;
        let t0 = Instant::now();
        let report = robust::run(design, &s, &quiet)?;
        let secs = t0.elapsed().as_secs_f64();
        if report.rows.len() != samples {
            return Err(format!(
                "Monte Carlo: {} rows, expected {samples}",
                report.rows.len()
            ));
        }
        *slot = samples as f64 / secs;
    }
    Ok(MonteCarlo {
        samples,
        threads: all,
        one_thread_per_s: per_s[0],
        all_threads_per_s: per_s[1],
    })
}

/// Wall time of whole `exe paper --out DIR` processes: one untimed warm-up run, then `runs`
/// timed ones (each must exit 0); DIR is a fresh folder under the temporary directory,
/// removed afterwards. `say` receives a progress line before each timed run.
pub fn paper_process(exe: &Path, runs: usize, say: &dyn Fn(&str)) -> Result<ProcessTiming, String> {
    let dir = std::env::temp_dir().join(format!("mirror-bench-paper-{}", std::process::id()));
    let result = (|| {
        let mut times = Vec::new();
        for i in 0..=runs.max(1) {
            if i > 0 {
                say(&format!("mirror paper process, run {i}/{}", runs.max(1)));
            }
            let t0 = Instant::now();
            let status = Command::new(exe)
                .arg("paper")
                .arg("--out")
                .arg(&dir)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .map_err(|e| format!("cannot run `{} paper`: {e}", exe.display()))?;
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            if !status.success() {
                return Err(format!("`{} paper` failed: {status}", exe.display()));
            }
            if i > 0 {
                times.push(ms);
            }
        }
        let min = times.iter().copied().fold(f64::INFINITY, f64::min);
        let max = times.iter().copied().fold(0.0, f64::max);
        Ok(ProcessTiming {
            runs: times.len(),
            median_ms: median(times),
            min_ms: min,
            max_ms: max,
        })
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}
