//! `mirror bench`: performance medians of the built-in rectangular device.

use std::path::PathBuf;

use clap::Args;
use mirror::bench::{self, BenchOptions};

use super::{print_json, CliError};

/// Arguments of `mirror bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Print JSON.
    #[arg(long)]
    pub(super) json: bool,
    /// Timed passes over the state table per per-call measurement (median reported).
    #[arg(long, value_name = "N", default_value_t = 101)]
    repeats: usize,
    /// Repetitions of each simulation and code-generation measurement.
    #[arg(long, value_name = "N", default_value_t = 7)]
    run_repeats: usize,
    /// Largest term count of the synthetic γ scaling table (powers of two up to it).
    #[arg(long, value_name = "N", default_value_t = 64)]
    max_terms: usize,
    /// Also write the CSE-free control law as a Rust function to this file.
    #[arg(long, value_name = "FILE.rs")]
    emit_naive: Option<PathBuf>,
}

/// Runs `mirror bench`.
pub fn run(args: &BenchArgs) -> Result<i32, CliError> {
    if args.repeats == 0 || args.run_repeats == 0 {
        return Err(CliError::input(
            "error: --repeats and --run-repeats must be at least 1",
        ));
    }
    use mirror::limits::{check_count, MAX_BENCH_REPEATS, MAX_BENCH_RUN_REPEATS, MAX_BENCH_TERMS};
    check_count("--repeats", args.repeats, MAX_BENCH_REPEATS)
        .and_then(|()| check_count("--run-repeats", args.run_repeats, MAX_BENCH_RUN_REPEATS))
        .and_then(|()| check_count("--max-terms", args.max_terms, MAX_BENCH_TERMS))
        .map_err(|e| CliError::input(format!("error: {e}")))?;
    let mut terms = Vec::new();
    let mut n = 1;
    while n <= args.max_terms {
        terms.push(n);
        n *= 2;
    }
    let opts = BenchOptions {
        repeats: args.repeats,
        run_repeats: args.run_repeats,
        scaling_terms: terms,
        progress: super::show_progress(args.json),
        ..BenchOptions::default()
    };
    let report = bench::run(&opts).map_err(|e| CliError::failed(vec![format!("error: {e}")]))?;
    if let Some(path) = &args.emit_naive {
        let src = report.naive.rust_source.as_deref().ok_or_else(|| {
            CliError::failed(vec![format!(
                "error: no naive law to write ({})",
                report.naive.note
            )])
        })?;
        super::write_output(path, src.as_bytes(), &[])?;
    }
    if args.json {
        print_json(&report.to_json());
    } else {
        out!("{}", report.to_table());
    }
    Ok(0)
}
