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
    /// Print the performance page's blocks (docs/performance.md) (markdown, between `<!-- bench:begin NAME -->`
    /// and `<!-- bench:end NAME -->` markers).
    #[arg(long, conflicts_with = "json")]
    markdown: bool,
    /// Rewrite the bench blocks of this markdown file (docs/performance.md) in place; needs every
    /// measurement (no --no-paper-process, --no-monte-carlo or smaller --max-terms).
    #[arg(long, value_name = "FILE.md", conflicts_with = "json")]
    update_readme: Option<PathBuf>,
    /// Skip the whole-process timing of `mirror paper`.
    #[arg(long)]
    no_paper_process: bool,
    /// Skip the Monte Carlo throughput of `mirror robust`.
    #[arg(long)]
    no_monte_carlo: bool,
    /// Time the 20 ms scan of Fig. 6 only (compiled, interpreted) and print it.
    #[arg(long, conflicts_with_all = ["markdown", "update_readme", "emit_naive"])]
    scan_only: bool,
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
    if args.scan_only {
        return scan_only(args);
    }
    // Check the output and read the file to update before measuring anything.
    super::check_outputs(&[("--emit-naive", args.emit_naive.as_deref())], &[])?;
    let readme = match &args.update_readme {
        Some(path) => {
            if args.no_paper_process || args.no_monte_carlo || args.max_terms != 64 {
                return Err(CliError::input(
                    "error: --update-readme needs every measurement of the performance tables: drop --no-paper-process, --no-monte-carlo and --max-terms",
                ));
            }
            let text = read_markdown(path)?;
            let names = bench::BenchReport::placeholder().markdown_blocks("");
            let empty: Vec<(&str, String)> =
                names.iter().map(|(n, _)| (*n, String::new())).collect();
            bench::markdown::update_blocks(&text, &empty)
                .map_err(|e| CliError::input(format!("error: {}: {e}", path.display())))?;
            Some((path, text))
        }
        None => None,
    };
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
        mc_samples: if args.no_monte_carlo {
            0
        } else {
            bench::MC_SAMPLES
        },
        paper_process: if args.no_paper_process {
            None
        } else {
            Some(std::env::current_exe().map_err(|e| {
                CliError::failed(vec![format!(
                    "error: cannot find the mirror executable for the `paper` process timing ({e}); use --no-paper-process"
                )])
            })?)
        },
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
    let command = command_line();
    if let Some((path, text)) = readme {
        let blocks = report.markdown_blocks(&command);
        let new = bench::markdown::update_blocks(&text, &blocks)
            .map_err(|e| CliError::input(format!("error: {}: {e}", path.display())))?;
        super::write_output(path, new.as_bytes(), &[])?;
        eprintln!(
            "bench: rewrote {} blocks of {}",
            blocks.len(),
            path.display()
        );
    }
    if args.json {
        print_json(&report.to_json());
    } else if args.markdown {
        out!("{}", report.to_markdown(&command));
    } else if args.update_readme.is_none() {
        out!("{}", report.to_table());
    }
    Ok(0)
}

/// The file `--update-readme` rewrites: a regular UTF-8 file of at most
/// [`MAX_README_BYTES`](mirror::limits::MAX_README_BYTES).
fn read_markdown(path: &std::path::Path) -> Result<String, CliError> {
    use std::io::Read as _;
    let bad = |m: String| CliError::input(format!("error: cannot read {}: {m}", path.display()));
    let meta = std::fs::metadata(path).map_err(|e| bad(e.to_string()))?;
    if !meta.is_file() {
        return Err(bad("not a regular file".into()));
    }
    let limit = mirror::limits::MAX_README_BYTES;
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(limit + 1).read_to_end(&mut bytes))
        .map_err(|e| bad(e.to_string()))?;
    if bytes.len() as u64 > limit {
        return Err(bad(format!("larger than {} MiB", limit >> 20)));
    }
    String::from_utf8(bytes).map_err(|e| bad(format!("not UTF-8 ({e})")))
}

/// The command line as run, for the provenance line of the markdown blocks.
fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

/// `--scan-only`: the 20 ms scan alone.
fn scan_only(args: &BenchArgs) -> Result<i32, CliError> {
    let sb = bench::scan_only(args.run_repeats)
        .map_err(|e| CliError::failed(vec![format!("error: {e}")]))?;
    if args.json {
        print_json(&serde_json::json!({
            "machine": bench::machine(),
            "date_utc": bench::date_utc(),
            "run_repeats": args.run_repeats,
            "sim_scan20ms_ms": {
                "compiled": sb.compiled_ms,
                "interpreted": sb.interpreted_ms,
                "steps": sb.steps,
                "rejected_steps": sb.rejected_steps,
                "rhs_evaluations": sb.rhs_evaluations,
                "max_abs_error": sb.max_abs_error,
            },
        }));
    } else {
        outln!(
            "20 ms scan (Fig. 6): compiled {:.2} ms, interpreted {:.2} ms (medians of {}); {} steps, {} rhs evaluations",
            sb.compiled_ms,
            sb.interpreted_ms,
            args.run_repeats,
            sb.steps,
            sb.rhs_evaluations
        );
    }
    Ok(0)
}
