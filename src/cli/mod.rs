//! Command-line parsing, dispatch and error reporting of the `mirror` binary.

mod analyze_cmd;
mod bench_cmd;
mod check;
mod device;
mod eval;
mod generate;
mod paper_cmd;
mod reference;
mod robust_cmd;
mod simulate;

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// An error for the user: one line per problem on stderr, and the process exit code.
#[derive(Debug)]
pub struct CliError {
    /// 2 for bad input (parse/spec/design errors, failed design checks, bad options), 1 for
    /// failed runs.
    pub code: i32,
    /// The lines to print on stderr.
    pub lines: Vec<String>,
}

impl CliError {
    /// A bad-input error (exit code 2) with one line.
    pub fn input(line: impl Into<String>) -> Self {
        CliError {
            code: 2,
            lines: vec![line.into()],
        }
    }

    /// A bad-input error (exit code 2) with one line per problem.
    pub fn inputs(lines: Vec<String>) -> Self {
        CliError { code: 2, lines }
    }

    /// A failure (exit code 1) with one line per problem.
    pub fn failed(lines: Vec<String>) -> Self {
        CliError { code: 1, lines }
    }
}

/// The exit codes of every command, one row per code (shown by every `--help`, copied into
/// the README's table; `tests/cli.rs` checks both and exercises each row).
pub const EXIT_CODES: &str = "\
Exit codes (every command):
  0    success: the design's checks pass; simulate and paper runs held every constraint; robust reached --require-ok
  1    a run failed its constraints: simulate or paper with a barrier bound broken (z_i reaching κ_i), θ outside [θ_min, θ_max] or an early stop (non_finite, theta_out_of_range, ...); robust with fraction ok below --require-ok; an infeasible pre-charge; an output file that cannot be written
  2    bad input: a spec that cannot be read or is invalid, a design whose checks fail (check prints its report first), a bad option or command line
  141  stdout was closed early (e.g. `mirror check | head`)";

/// mirror: checked backstepping–barrier controllers for electrostatic torsional micro-mirrors.
///
/// Without a subcommand it runs `paper` (the paper's simulations on the built-in device).
#[derive(Parser, Debug)]
#[command(name = "mirror", version, about, long_about = None, after_help = EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

/// Which device to use: a TOML file, or a built-in device.
#[derive(Args, Debug, Clone)]
pub struct DeviceArgs {
    /// Device spec (TOML); without it the built-in device is used.
    #[arg(value_name = "DEVICE.toml")]
    pub file: Option<PathBuf>,
    /// Built-in device name (rectangular, parallel_plate, partial_electrode).
    #[arg(long, value_name = "NAME", conflicts_with = "file")]
    pub device: Option<String>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Derive the design and print the report; exits 2 if a check fails.
    #[command(after_help = EXIT_CODES)]
    Check(check::CheckArgs),
    /// Evaluate γ and its derivatives at angles.
    #[command(after_help = EXIT_CODES)]
    Eval(eval::EvalArgs),
    /// Simulate the closed loop on a scan or set-point reference.
    #[command(after_help = EXIT_CODES)]
    Simulate(Box<simulate::SimulateArgs>),
    /// Run the paper's simulations (Figs. 6 and 7) and write the figures.
    #[command(after_help = EXIT_CODES)]
    Paper(paper_cmd::PaperArgs),
    /// Static analyses: pull-in, static curve, dynamic range of u vs bias (Fig. 5).
    #[command(after_help = EXIT_CODES)]
    Analyze(analyze_cmd::AnalyzeArgs),
    /// Emit the specialised Rust module of a device.
    #[command(after_help = EXIT_CODES)]
    Generate(generate::GenerateArgs),
    /// Robustness: the nominal controller against perturbed plants, noise, sampling, limits.
    #[command(after_help = EXIT_CODES)]
    Robust(Box<robust_cmd::RobustArgs>),
    /// Performance medians: control law, γ family, scan, code generation and its scaling.
    #[command(after_help = EXIT_CODES)]
    Bench(bench_cmd::BenchArgs),
}

/// Parses the arguments, runs the command and returns the exit code.
pub fn run() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = e.exit_code();
            let _ = e.print();
            return code;
        }
    };
    let result = match cli.command {
        None => paper_cmd::run(&paper_cmd::PaperArgs::default()),
        Some(Command::Check(a)) => check::run(&a),
        Some(Command::Eval(a)) => eval::run(&a),
        Some(Command::Simulate(a)) => simulate::run(&a),
        Some(Command::Paper(a)) => paper_cmd::run(&a),
        Some(Command::Analyze(a)) => analyze_cmd::run(&a),
        Some(Command::Generate(a)) => generate::run(&a),
        Some(Command::Robust(a)) => robust_cmd::run(&a),
        Some(Command::Bench(a)) => bench_cmd::run(&a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            for l in &e.lines {
                eprintln!("{l}");
            }
            e.code
        }
    }
}

/// Prints a JSON value, pretty, on stdout.
pub fn print_json(v: &serde_json::Value) {
    println!(
        "{}",
        serde_json::to_string_pretty(v).expect("JSON values serialise")
    );
}
