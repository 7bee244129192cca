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
mod explain;
mod generate;
mod linearize_cmd;
mod paper_cmd;
mod reference;
mod robust_cmd;
mod simulate;
mod tune_cmd;

use std::io::{IsTerminal, Write as _};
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
    /// The command already printed its JSON document (which then holds the errors), so no
    /// separate `{"errors": …}` document follows under `--json`.
    pub json_printed: bool,
    /// The same errors, structured, when they came from the spec, the design or its checks
    /// (the `--json` error document is built from them; from `lines` otherwise).
    pub diagnostics: Vec<mirror::codegen::Diagnostic>,
}

impl CliError {
    /// A bad-input error (exit code 2) with one line.
    pub fn input(line: impl Into<String>) -> Self {
        Self::inputs(vec![line.into()])
    }

    /// A bad-input error (exit code 2) from located diagnostics, one line each.
    pub fn diagnosed(diagnostics: Vec<mirror::codegen::Diagnostic>) -> Self {
        CliError {
            code: 2,
            lines: diagnostics.iter().map(ToString::to_string).collect(),
            json_printed: false,
            diagnostics,
        }
    }

    /// A bad-input error (exit code 2) with one line per problem.
    pub fn inputs(lines: Vec<String>) -> Self {
        CliError {
            code: 2,
            lines,
            json_printed: false,
            diagnostics: Vec::new(),
        }
    }

    /// A failure (exit code 1) with one line per problem.
    pub fn failed(lines: Vec<String>) -> Self {
        CliError {
            code: 1,
            lines,
            json_printed: false,
            diagnostics: Vec::new(),
        }
    }

    /// Marks the error as reported inside a JSON document already printed on stdout.
    pub fn after_json(mut self, printed: bool) -> Self {
        self.json_printed = printed;
        self
    }
}

/// The exit codes of every command, one row per code (shown by every `--help`, copied into
/// the README's table; `tests/cli.rs` checks both and exercises each row).
pub const EXIT_CODES: &str = "\
Exit codes (every command):
  0    success: the design's checks pass; simulate and paper runs held every constraint; robust reached --require-ok; tune found a design meeting --require-tracking and --max-z1
  1    a run failed its constraints: simulate or paper with a barrier bound broken (z_i reaching κ_i), θ outside [θ_min, θ_max] or an early stop (barrier_reached, non_finite, theta_out_of_range, ...); robust with fraction ok below --require-ok; tune with no design meeting its requirement at any rate; an infeasible pre-charge
  2    bad input: a spec that cannot be read or is invalid, a design whose checks fail (check prints its report first), a bad option or command line, an output file that cannot be written (refused before the run when its path is a directory, the input or in a missing folder)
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

/// The `--integrator` of simulate, robust and paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum IntegratorKind {
    /// Dormand–Prince 5(4), explicit.
    #[default]
    Dp45,
    /// RODAS4, Rosenbrock (L-stable): the exact closed-loop Jacobian from the design's
    /// derivative programs, interpreted for a device file, compiled into a built-in's module.
    Rodas,
    /// Rodas4P (Steinebach), Rosenbrock order 4 without RODAS4's order reduction on stiff
    /// forced problems; the Jacobian as for `rodas`.
    #[value(name = "rodas4p")]
    Rodas4P,
    /// Rodas4P2 (Steinebach), Rodas4P improved; the Jacobian as for `rodas`.
    #[value(name = "rodas4p2")]
    Rodas4P2,
    /// Rodas5P (Steinebach), Rosenbrock order 5, 8 stages; the Jacobian as for `rodas`.
    #[value(name = "rodas5p")]
    Rodas5P,
}

impl IntegratorKind {
    /// The runtime's integrator.
    pub fn get(self) -> mirror::runtime::Integrator {
        match self {
            IntegratorKind::Dp45 => mirror::runtime::Integrator::Dp45,
            IntegratorKind::Rodas => mirror::runtime::Integrator::Rodas,
            IntegratorKind::Rodas4P => mirror::runtime::Integrator::Rodas4P,
            IntegratorKind::Rodas4P2 => mirror::runtime::Integrator::Rodas4P2,
            IntegratorKind::Rodas5P => mirror::runtime::Integrator::Rodas5P,
        }
    }
}

/// Which device to use: a TOML file, or a built-in device.
#[derive(Args, Debug, Clone)]
pub struct DeviceArgs {
    /// Device spec (TOML); without it the built-in device is used.
    #[arg(value_name = "DEVICE.toml")]
    pub file: Option<PathBuf>,
    /// Built-in device name (rectangular, parallel_plate, partial_electrode, one_sided).
    #[arg(long, value_name = "NAME", conflicts_with = "file")]
    pub device: Option<String>,
    /// Control law, overriding the spec's `[controller] law` (`mirror laws` lists them).
    #[arg(long, value_name = "LAW")]
    pub law: Option<String>,
    /// Output feedback: read θ and V_ap only and estimate ω with this observer
    /// (`high_gain` or `extended_state`), overriding the spec's `[observer]`.
    #[arg(long, value_name = "KIND")]
    pub observer: Option<String>,
    /// The observer's bandwidth in Hz (with --observer; default: 5 × the law's fastest rate).
    #[arg(long, value_name = "HZ", requires = "observer")]
    pub observer_bandwidth_hz: Option<f64>,
}

impl DeviceArgs {
    /// The files the run reads (the device spec, if one is given), which no output may
    /// overwrite.
    pub fn inputs(&self) -> Vec<&Path> {
        self.file.as_deref().into_iter().collect()
    }
}

/// Refuses (exit 2) two outputs of one run that name the same file (`--csv f --plot f`),
/// which would otherwise overwrite each other; `(flag, path)` pairs, absent outputs skipped,
/// and devices and FIFOs (written through) allowed twice.
pub fn check_outputs(outputs: &[(&str, Option<&Path>)], inputs: &[&Path]) -> Result<(), CliError> {
    for p in outputs.iter().filter_map(|(_, p)| *p) {
        refuse_early(p, inputs)?;
    }
    // The same file: equal once the folder is resolved (the file itself may not exist yet).
    let resolved = |p: &Path| {
        let dir = p
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        std::fs::canonicalize(dir)
            .map(|d| d.join(p.file_name().unwrap_or_default()))
            .unwrap_or_else(|_| p.to_path_buf())
    };
    // A device or FIFO (`/dev/null` twice) is written through, not replaced: no clash.
    let replaced = |p: &Path| std::fs::metadata(p).map_or(true, |m| m.is_file());
    let given: Vec<(&str, &Path, PathBuf)> = outputs
        .iter()
        .filter_map(|(f, p)| p.filter(|p| replaced(p)).map(|p| (*f, p, resolved(p))))
        .collect();
    for (i, (fa, pa, ra)) in given.iter().enumerate() {
        if let Some((fb, _, _)) = given[..i].iter().find(|(_, _, rb)| rb == ra) {
            return Err(CliError::input(format!(
                "{}: error: {fb} and {fa} name the same file; give each output its own",
                pa.display()
            )));
        }
    }
    Ok(())
}

/// Writes an output file through the one writer ([`mirror::codegen::write_atomic`]): a
/// refused target or a failed write is an error (exit 2) naming the file.
pub fn write_output(path: &Path, data: &[u8], inputs: &[&Path]) -> Result<(), CliError> {
    mirror::codegen::write_atomic(path, data, inputs).map_err(|e| CliError::input(e.to_string()))
}

/// Whether a command prints progress on stderr: only when stderr is a terminal and the
/// output is not JSON (`--json` output is for programs; its stderr carries only messages).
pub fn show_progress(json: bool) -> bool {
    !json && std::io::stderr().is_terminal()
}

/// A progress callback `(done, total)` that rewrites one stderr line `what: done/total`
/// (ended at the last step) when `on`, and does nothing otherwise.
pub fn progress_printer(what: &str, on: bool) -> impl Fn(usize, usize) + Sync + '_ {
    let start = std::time::Instant::now();
    let warned = std::sync::atomic::AtomicBool::new(false);
    move |done, total| {
        let elapsed = start.elapsed().as_secs_f64();
        // The estimate from the units done so far (they are alike: Monte Carlo samples,
        // candidates), once there is a second's worth of them.
        let eta = (done > 0 && elapsed >= 1.0)
            .then(|| elapsed / done as f64 * total.saturating_sub(done) as f64);
        if let Some(eta) = eta.filter(|t| *t > LONG_RUN_S) {
            if !warned.swap(true, std::sync::atomic::Ordering::Relaxed) {
                let mut e = std::io::stderr().lock();
                let _ = writeln!(
                    e,
                    "{}note: {what}: about {} to go ({done} of {total} done in {}); fewer \
                     samples or candidates shorten it",
                    if on { "\n" } else { "" },
                    human_duration(eta),
                    human_duration(elapsed)
                );
            }
        }
        if on {
            let mut e = std::io::stderr().lock();
            let eta = eta.map_or(String::new(), |t| {
                format!(", {} to go   ", human_duration(t))
            });
            let _ = write!(e, "\r{what}: {done}/{total}{eta}");
            if done == total {
                let _ = writeln!(e);
            }
        }
    }
}

/// A run estimated to take longer than this (s) says so, once, even without a terminal.
const LONG_RUN_S: f64 = 600.0;

/// `d` seconds as `42 s`, `12 min` or `3.5 h`.
fn human_duration(d: f64) -> String {
    if d < 120.0 {
        format!("{d:.0} s")
    } else if d < 7200.0 {
        format!("{:.0} min", d / 60.0)
    } else {
        format!("{:.1} h", d / 3600.0)
    }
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
    /// Run the paper's simulations and write Figs. 5–7 (SVG) and their data (CSV).
    #[command(after_help = EXIT_CODES)]
    Paper(paper_cmd::PaperArgs),
    /// Static analyses: pull-in, static curve, dynamic range of u vs bias (Fig. 5).
    #[command(after_help = EXIT_CODES)]
    Analyze(analyze_cmd::AnalyzeArgs),
    /// Linearise the plant, the law and the closed loop at static points over the range;
    /// their poles.
    #[command(after_help = EXIT_CODES)]
    Linearize(linearize_cmd::LinearizeArgs),
    /// The derivation in named steps, as formulas in the paper's terms: γ, torques, plant,
    /// strict-feedback form, the law's steps, the gains with their conditions.
    #[command(after_help = EXIT_CODES)]
    Explain(explain::ExplainArgs),
    /// Emit the specialised Rust module of a device.
    #[command(after_help = EXIT_CODES)]
    Generate(generate::GenerateArgs),
    /// Robustness: the nominal controller against perturbed plants, noise, sampling, limits.
    #[command(after_help = EXIT_CODES)]
    Robust(Box<robust_cmd::RobustArgs>),
    /// Design space: for each sample rate, the smallest gains of each law that track under the
    /// declared uncertainty and noise (Monte Carlo), the frontier, and the chosen design as TOML.
    #[command(after_help = EXIT_CODES)]
    Tune(Box<tune_cmd::TuneArgs>),
    /// Performance medians: control law, γ family, scan, code generation and its scaling.
    #[command(after_help = EXIT_CODES)]
    Bench(bench_cmd::BenchArgs),
    /// The control laws, one line each, with the `[controller]` keys they read.
    #[command(after_help = EXIT_CODES)]
    Laws,
}

/// Whether `arg` is a negative number or a comma-separated list of numbers starting with
/// one (`-1e-3`, `-0.1,0`), which clap alone would take for short flags.
fn is_negative_number_list(arg: &str) -> bool {
    let mut chars = arg.chars();
    chars.next() == Some('-')
        && chars.next().is_some_and(|c| c.is_ascii_digit() || c == '.')
        && arg.split(',').all(|p| p.trim().parse::<f64>().is_ok())
}

/// Lets every numeric option take negative values and lists: `--opt -1e-3` and
/// `--opt -0.1,0` become `--opt=…`; a negative value after another value of a multi-valued
/// option (`--theta 0 -1e-3,-2e-3`) is split at its commas and each number written without an
/// exponent (`-0.001`), a form clap recognises as a negative number.
fn negative_numbers(args: Vec<std::ffi::OsString>) -> Vec<std::ffi::OsString> {
    let mut out: Vec<std::ffi::OsString> = Vec::with_capacity(args.len());
    for arg in args {
        let Some(s) = arg.to_str().filter(|s| is_negative_number_list(s)) else {
            out.push(arg);
            continue;
        };
        let prev = out.last().and_then(|p| p.to_str()).unwrap_or("");
        if prev.starts_with("--") && prev.len() > 2 && !prev.contains('=') {
            let merged = format!("{prev}={s}");
            *out.last_mut().expect("a previous argument") = merged.into();
        } else {
            for piece in s.split(',') {
                let v: f64 = piece.trim().parse().expect("checked above");
                out.push(format!("{v}").into());
            }
        }
    }
    out
}

/// Parses the arguments, runs the command and returns the exit code.
pub fn run() -> i32 {
    let args = negative_numbers(std::env::args_os().collect());
    // `--json` as a word of the command line (before a `--`): a parse error is a JSON
    // document on stdout too, as every other error is.
    let wants_json = args
        .iter()
        .skip(1)
        .take_while(|a| *a != "--")
        .any(|a| a == "--json");
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let code = e.exit_code();
            if wants_json && e.use_stderr() {
                // The message: the lines before the blank line that precedes the usage.
                let text = e.render().to_string();
                let first: Vec<&str> = text
                    .lines()
                    .take_while(|l| !l.trim().is_empty())
                    .map(str::trim)
                    .collect();
                let first = first.join(" ");
                let line = if first.starts_with("error: ") {
                    first
                } else {
                    format!("error: {first}")
                };
                print_json(&serde_json::json!({ "errors": error_records(&[line]) }));
            }
            // Help and version go to stdout, which may fail like any other output.
            if let Err(io) = e.print() {
                if !e.use_stderr() {
                    stdout_failed(&io);
                }
            }
            return code;
        }
    };
    let json = cli.command.as_ref().is_some_and(Command::json);
    let result = match cli.command {
        None => paper_cmd::run(&paper_cmd::PaperArgs::default()),
        Some(Command::Check(a)) => check::run(&a),
        Some(Command::Eval(a)) => eval::run(&a),
        Some(Command::Simulate(a)) => simulate::run(&a),
        Some(Command::Paper(a)) => paper_cmd::run(&a),
        Some(Command::Analyze(a)) => analyze_cmd::run(&a),
        Some(Command::Linearize(a)) => linearize_cmd::run(&a),
        Some(Command::Generate(a)) => generate::run(&a),
        Some(Command::Explain(a)) => explain::run(&a),
        Some(Command::Robust(a)) => robust_cmd::run(&a),
        Some(Command::Tune(a)) => tune_cmd::run(&a),
        Some(Command::Bench(a)) => bench_cmd::run(&a),
        Some(Command::Laws) => {
            laws();
            Ok(0)
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            if json && !e.json_printed {
                let records = if e.diagnostics.is_empty() {
                    error_records(&e.lines)
                } else {
                    e.diagnostics.iter().map(diagnostic_record).collect()
                };
                print_json(&serde_json::json!({ "errors": records }));
            }
            for l in &e.lines {
                eprintln!("{l}");
            }
            e.code
        }
    }
}

/// `mirror laws`: every control law, one line each, with the `[controller]` keys it reads.
fn laws() {
    for law in mirror::codegen::laws() {
        outln!("{:<22}{}", law.name(), law.summary());
        outln!("{:<22}keys: {}", "", law.keys().join(", "));
    }
}

impl Command {
    /// Whether the command was asked for JSON output.
    fn json(&self) -> bool {
        match self {
            Command::Check(a) => a.json,
            Command::Eval(a) => a.json,
            Command::Simulate(a) => a.json,
            Command::Analyze(a) => a.json,
            Command::Linearize(a) => a.json,
            Command::Robust(a) => a.json,
            Command::Tune(a) => a.json,
            Command::Bench(a) => a.json,
            Command::Paper(_) | Command::Generate(_) | Command::Explain(_) | Command::Laws => false,
        }
    }
}

/// A diagnostic as a JSON error record.
pub fn diagnostic_record(d: &mirror::codegen::Diagnostic) -> serde_json::Value {
    error_record(
        d.file.as_deref(),
        d.location,
        d.key.as_deref().filter(|k| !k.is_empty()),
        &d.message,
    )
}

/// One error as JSON: `{file, line, column, key, message}` (null where unknown).
pub fn error_record(
    file: Option<&str>,
    location: Option<(usize, usize)>,
    key: Option<&str>,
    message: &str,
) -> serde_json::Value {
    serde_json::json!({
        "file": file,
        "line": location.map(|l| l.0),
        "column": location.map(|l| l.1),
        "key": key,
        "message": message,
    })
}

/// The error lines (`[file[:line:col]: ]error: message[ (key `k`)]`) as JSON records; other
/// lines (explanations) are appended to the previous record's `notes`.
pub fn error_records(lines: &[String]) -> Vec<serde_json::Value> {
    let mut out: Vec<serde_json::Value> = Vec::new();
    for l in lines {
        let (prefix, rest) = if let Some(rest) = l.strip_prefix("error: ") {
            ("", rest)
        } else if let Some((p, rest)) = l.split_once(": error: ") {
            (p, rest)
        } else {
            if let Some(last) = out.last_mut() {
                let notes = last["notes"].as_array().cloned().unwrap_or_default();
                let mut notes = notes;
                notes.push(l.trim().into());
                last["notes"] = notes.into();
            }
            continue;
        };
        // `file:line:col` or `file`.
        let mut parts = prefix.rsplitn(3, ':');
        let (c, li, f) = (parts.next(), parts.next(), parts.next());
        let (file, location) = match (
            f,
            li.and_then(|x| x.parse().ok()),
            c.and_then(|x| x.parse().ok()),
        ) {
            (Some(f), Some(li), Some(c)) => (Some(f), Some((li, c))),
            _ => ((!prefix.is_empty()).then_some(prefix), None),
        };
        let (message, key) = match rest
            .strip_suffix("`)")
            .and_then(|r| r.rsplit_once(" (key `"))
        {
            Some((m, k)) => (m, Some(k)),
            None => (rest, None),
        };
        out.push(error_record(file, location, key, message));
    }
    out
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

/// Refuses, before a long run, an output that the write would refuse at its end: a folder,
/// a path in a folder that does not exist, or the input spec itself (the writer checks
/// again when it writes).
pub(crate) fn refuse_early(
    path: &std::path::Path,
    inputs: &[&std::path::Path],
) -> Result<(), CliError> {
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    if !parent.is_dir() {
        return Err(CliError::input(format!(
            "{}: error: cannot write: the folder {} does not exist",
            path.display(),
            parent.display()
        )));
    }
    let Ok(meta) = std::fs::metadata(path) else {
        return Ok(());
    };
    if meta.is_dir() {
        return Err(CliError::input(format!(
            "{}: error: is a directory, not a file",
            path.display()
        )));
    }
    for input in inputs {
        if same_file(path, input) {
            return Err(CliError::input(format!(
                "{}: error: is the input {}; refusing to overwrite it (choose another output file)",
                path.display(),
                input.display()
            )));
        }
    }
    Ok(())
}

/// Whether two paths name one file (device and inode on Unix, so hard links count).
fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        match (std::fs::metadata(a), std::fs::metadata(b)) {
            (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let c = |p: &std::path::Path| std::fs::canonicalize(p).ok();
        c(a).is_some() && c(a) == c(b)
    }
}
