//! Work limits of the runs `mirror` starts. Each is checked before the work begins, and a
//! violation is bad input (exit 2) whose message names the flag and the limit. The symbolic
//! limits (expression size, graph budget, spec file size) live with the parser, the graph and
//! the spec reader.

/// Longest simulated time of one closed-loop run, s: 1 s is 50 periods of the paper's 20 ms
/// scan (≈ 600 000 integration steps).
pub const MAX_DURATION_S: f64 = 1.0;

/// Most trace samples of one run (duration / `--output-us`): 10⁶ samples are 72 MB.
pub const MAX_TRACE_SAMPLES: f64 = 1e6;

/// Integration step budget of one run (accepted steps); a run that needs more stops with
/// `step_budget_exhausted`. The paper's 20 ms scan takes 11 835, 1 s of it ≈ 600 000.
pub const MAX_STEPS: u64 = 2_000_000;

/// Most control periods of a sampled-data run (duration × `--sample-rate-hz`): each period is
/// at least one integration step, so more could never finish within [`MAX_STEPS`].
pub const MAX_CONTROL_PERIODS: f64 = MAX_STEPS as f64;

/// Most Monte Carlo samples of `mirror robust` (each is one closed-loop run, ≈ 0.1 s).
pub const MAX_MC_SAMPLES: usize = 10_000;

/// Most worker threads of `mirror robust`.
pub const MAX_THREADS: usize = 256;

/// Most set-points of a set-point reference (`--setpoints-deg`).
pub const MAX_SETPOINTS: usize = 1000;

/// Largest markdown file `mirror bench --update-readme` reads (a regular file), in bytes.
pub const MAX_README_BYTES: u64 = 16 << 20;

/// Most timed passes per per-call measurement of `mirror bench` (`--repeats`).
pub const MAX_BENCH_REPEATS: usize = 10_000;

/// Most repetitions of each simulation and code-generation measurement (`--run-repeats`).
pub const MAX_BENCH_RUN_REPEATS: usize = 100;

/// Largest term count of `mirror bench`'s synthetic γ (`--max-terms`): 512 strips are about
/// 6 000 expression nodes, within the parser's limit.
pub const MAX_BENCH_TERMS: usize = 512;

/// Checks one run: its duration (`duration_from` names where it comes from, e.g.
/// `--duration-ms`), its trace samples at `output_interval_s` (0: one per step, bounded by
/// [`MAX_STEPS`]) and its control periods at `rate_hz` (with where the rate comes from:
/// `--sample-rate-hz`, or the spec's `controller.sample_rate_hz`).
pub fn check_run(
    duration_s: f64,
    duration_from: &str,
    output_interval_s: Option<f64>,
    rate_hz: Option<(f64, &str)>,
) -> Result<(), String> {
    let ms = duration_s * 1e3;
    if !(duration_s.is_finite() && duration_s <= MAX_DURATION_S) {
        return Err(format!(
            "{duration_from}: a run of {ms:e} ms is longer than the limit of {} ms",
            MAX_DURATION_S * 1e3
        ));
    }
    if let Some(dt) = output_interval_s.filter(|dt| *dt > 0.0) {
        let n = duration_s / dt;
        if n > MAX_TRACE_SAMPLES {
            return Err(format!(
                "--output-us {:e} gives {n:.3e} trace samples over {ms} ms; the limit is {MAX_TRACE_SAMPLES:e} (use --output-us ≥ {:e})",
                dt * 1e6,
                duration_s / MAX_TRACE_SAMPLES * 1e6
            ));
        }
    }
    if let Some((f, rate_from)) = rate_hz {
        let n = duration_s * f;
        if n > MAX_CONTROL_PERIODS {
            return Err(format!(
                "{rate_from} {f:e} gives {n:.3e} control periods over {ms} ms; the limit is {MAX_CONTROL_PERIODS:e} (each period is at least one integration step)"
            ));
        }
    }
    Ok(())
}

/// Checks a count option: at most `max`.
pub fn check_count(flag: &str, n: usize, max: usize) -> Result<(), String> {
    if n > max {
        Err(format!("{flag} {n} is above the limit of {max}"))
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_limit_names_its_flag() {
        assert!(check_run(
            0.02,
            "--duration-ms",
            Some(1e-5),
            Some((1e6, "--sample-rate-hz"))
        )
        .is_ok());
        let e = check_run(1e6, "--duration-ms", None, None).unwrap_err();
        assert!(
            e.starts_with("--duration-ms") && e.contains("1000 ms"),
            "{e}"
        );
        let e = check_run(0.02, "x", Some(1e-306), None).unwrap_err();
        assert!(e.starts_with("--output-us") && e.contains("1e6"), "{e}");
        let e = check_run(0.02, "x", None, Some((1e300, "--sample-rate-hz"))).unwrap_err();
        assert!(
            e.starts_with("--sample-rate-hz") && e.contains("2e6"),
            "{e}"
        );
        assert!(check_run(f64::INFINITY, "x", None, None).is_err());
        assert!(check_count("--samples", 10_001, MAX_MC_SAMPLES).is_err());
        assert!(check_count("--samples", 10_000, MAX_MC_SAMPLES).is_ok());
    }
}
