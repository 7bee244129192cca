//! Command-line parsing, dispatch and error reporting of the `mirror` binary.

/// `print!` that ends the process on a failed write (see [`stdout_fmt`]).
macro_rules! out {
    ($($t:tt)*) => {
        $crate::cli::stdout_fmt(format_args!($($t)*))
    };
}

/// `println!` that ends the process on a failed write (see [`stdout_fmt`]).
macro_rules! outln {
    () => {
        $crate::cli::stdout_fmt(format_args!("\n"))
    };
    ($($t:tt)*) => {
        $crate::cli::stdout_fmt(format_args!("{}\n", format_args!($($t)*)))
    };
}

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

use std::path::{Path, PathBuf};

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

/// mirror: checked backstepping–barrier controllers for electrostatic torsional micro-mirrors.
///
/// Without a subcommand it runs `paper` (the paper's simulations on the built-in device).
#[derive(Parser, Debug)]
#[command(name = "mirror", version, about, long_about = None)]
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

impl DeviceArgs {
    /// The files the run reads (the device spec, if one is given), which no output may
    /// overwrite.
    pub fn inputs(&self) -> Vec<&Path> {
        self.file.as_deref().into_iter().collect()
    }
}

/// Writes an output file through the one writer ([`mirror::codegen::write_atomic`]): a
/// refused target or a failed write is an error (exit 2) naming the file.
pub fn write_output(path: &Path, data: &[u8], inputs: &[&Path]) -> Result<(), CliError> {
    mirror::codegen::write_atomic(path, data, inputs).map_err(|e| CliError::input(e.to_string()))
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Derive the design and print the report; exits 1 if a check fails.
    Check(check::CheckArgs),
    /// Evaluate γ and its derivatives at angles.
    Eval(eval::EvalArgs),
    /// Simulate the closed loop on a scan or set-point reference.
    Simulate(Box<simulate::SimulateArgs>),
    /// Run the paper's simulations (Figs. 6 and 7) and write the figures.
    Paper(paper_cmd::PaperArgs),
    /// Static analyses: pull-in, static curve, dynamic range of u vs bias (Fig. 5).
    Analyze(analyze_cmd::AnalyzeArgs),
    /// Emit the specialised Rust module of a device.
    Generate(generate::GenerateArgs),
    /// Robustness: the nominal controller against perturbed plants, noise, sampling, limits.
    Robust(Box<robust_cmd::RobustArgs>),
    /// Performance medians: control law, γ family, scan, code generation and its scaling.
    Bench(bench_cmd::BenchArgs),
}

/// Parses the arguments, runs the command and returns the exit code.
pub fn run() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = e.exit_code();
            // Help and version go to stdout, which may fail like any other output.
            if let Err(io) = e.print() {
                if !e.use_stderr() {
                    stdout_failed(&io);
                }
            }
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

/// Writes to stdout. If that fails the process ends: quietly with exit code 141 (as SIGPIPE
/// would) when the reader has gone (`mirror check | head`), otherwise (a full disk, an I/O
/// error) with `error: cannot write to stdout: …` and exit code 2.
pub fn stdout_fmt(args: std::fmt::Arguments<'_>) {
    use std::io::Write as _;
    if let Err(e) = std::io::stdout().lock().write_fmt(args) {
        stdout_failed(&e);
    }
}

/// Ends the process after a failed write to stdout (see [`stdout_fmt`]).
pub fn stdout_failed(e: &std::io::Error) -> ! {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(141);
    }
    eprintln!("error: cannot write to stdout: {e}");
    std::process::exit(2);
}

/// Prints a JSON value, pretty, on stdout.
pub fn print_json(v: &serde_json::Value) {
    outln!(
        "{}",
        serde_json::to_string_pretty(v).expect("JSON values serialise")
    );
}
