//! `mirror bench`: medians over repeated runs of the generated control law (compiled,
//! interpreted, and a CSE-free baseline), the γ family, the 20 ms scan of Fig. 6, code
//! generation of the built-in devices, and how code generation scales with the number of
//! terms of γ and with the derivative order.
//!
//! Per-call timings run over a precomputed table of varied admissible states (a fixed
//! pseudo-random sequence), one timed pass over the whole table per repetition, and report
//! the median over repetitions of (pass time / table length). The inputs are passed through
//! [`std::hint::black_box`] and every output is accumulated into a sink, so the optimiser can
//! neither hoist the evaluation out of the loop nor drop it. Successive states are
//! independent, so this is a throughput figure (the CPU may overlap neighbouring calls).

use mirror_codegen::{derive, parse_spec};
use mirror_symbolic::{Evaluator, OpCounts};
use serde_json::{json, Value};

use crate::builtin::rectangular;

/// The rectangular device with parameters and gains as literals in the bodies (build.rs).
#[allow(missing_docs, clippy::all)]
mod literal {
    include!(concat!(env!("OUT_DIR"), "/bench_literal.rs"));
}

mod generation;
pub mod markdown;
mod measure;
mod naive;
mod readme;
mod report;
mod runs;
mod scan;

pub use generation::{codegen, synthetic_gamma};
pub use measure::{date_utc, machine, state_table, utc_from_unix, ThetaRegion};
pub use naive::{naive_program, unfolded_ops};
pub use readme::SCRIPT_BLOCKS;
pub use runs::{paper_process, MC_SETPOINTS_DEG, MC_TOL};

use generation::{order_table, with_gamma};
use measure::{per_call_ns, sum4, sum5};
use naive::naive_baseline;
use scan::{integrator_rows, paper_all, scan20};

/// The unfolded (tree-expanded) op count above which the naive baseline is not lowered.
pub const NAIVE_OP_CAP: f64 = 2.0e6;

/// Monte Carlo samples of the throughput rows (each rate is one timed run of this many).
pub const MC_SAMPLES: usize = 16;

/// Timed `mirror paper` processes (after one warm-up run).
pub const PAPER_PROCESS_RUNS: usize = 10;

/// What to run and how often.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchOptions {
    /// Timed passes per per-call measurement (the median is reported); at least 1.
    pub repeats: usize,
    /// Number of states in the input table.
    pub table_len: usize,
    /// Repetitions of each simulation and of each code-generation measurement.
    pub run_repeats: usize,
    /// Term counts of the synthetic γ family for the scaling table.
    pub scaling_terms: Vec<usize>,
    /// Highest derivative order of the family-order table.
    pub max_order: u8,
    /// Print progress lines on stderr.
    pub progress: bool,
    /// Monte Carlo samples per throughput measurement; 0 skips the Monte Carlo rows.
    pub mc_samples: usize,
    /// The `mirror` executable whose `paper` process is timed; `None` skips that row.
    pub paper_process: Option<std::path::PathBuf>,
    /// Timed `paper` processes (after a warm-up run).
    pub paper_process_runs: usize,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            repeats: 101,
            table_len: 1024,
            run_repeats: 7,
            scaling_terms: vec![1, 2, 4, 8, 16, 32, 64],
            max_order: 5,
            progress: false,
            mc_samples: MC_SAMPLES,
            paper_process: None,
            paper_process_runs: PAPER_PROCESS_RUNS,
        }
    }
}

impl BenchOptions {
    /// Tiny repetition counts, for tests of the report's shape (not of speed).
    pub fn tiny() -> Self {
        BenchOptions {
            repeats: 1,
            table_len: 8,
            run_repeats: 1,
            scaling_terms: vec![1, 2],
            max_order: 1,
            progress: false,
            mc_samples: 0,
            paper_process: None,
            paper_process_runs: 1,
        }
    }
}

/// Op counts of a block, as reported.
#[derive(Clone, Debug, PartialEq)]
pub struct Ops {
    /// + − × ÷, negation and integer powers.
    pub arithmetic: usize,
    /// Transcendental calls and real powers.
    pub transcendental: usize,
    /// Calls by function name.
    pub calls: Vec<(String, usize)>,
    /// Transcendental calls removed by call fusion.
    pub fused: usize,
    /// Divisions (run time; those on constants alone are folded).
    pub divisions: usize,
}

impl Ops {
    /// The counts of `c`.
    pub fn of(c: &OpCounts) -> Self {
        Ops {
            arithmetic: c.arithmetic(),
            transcendental: c.transcendental(),
            calls: c.calls.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            fused: c.fused,
            divisions: c.div,
        }
    }

    /// Arithmetic plus transcendental.
    pub fn total(&self) -> usize {
        self.arithmetic + self.transcendental
    }

    fn json(&self) -> Value {
        let calls: serde_json::Map<String, Value> = self
            .calls
            .iter()
            .map(|(k, v)| (k.clone(), json!(v)))
            .collect();
        json!({
            "total": self.total(),
            "arithmetic": self.arithmetic,
            "transcendental": self.transcendental,
            "fused_calls": self.fused,
            "divisions": self.divisions,
            "calls": calls,
        })
    }

    fn short(&self) -> String {
        format!("{} + {} tr.", self.arithmetic, self.transcendental)
    }
}

/// Code generation of one device: phase medians (ms) and the controller's op counts.
#[derive(Clone, Debug, PartialEq)]
pub struct Codegen {
    /// Device name.
    pub device: String,
    /// parse + derive + emit, ms.
    pub total_ms: f64,
    /// TOML parse and schema checks, ms.
    pub parse_ms: f64,
    /// The whole derivation (`mirror_codegen::derive`), ms.
    pub derive_ms: f64,
    /// Inside derive, measured alone on the same γ: one kernel design (breakdowns and series
    /// branch, order 3); derive runs it twice (probe and final kernel), ms.
    pub kernel_design_ms: f64,
    /// Inside derive, measured alone: lowering of the γ-family program (order 3), ms.
    pub family_lower_ms: f64,
    /// Module tokens (quote), ms.
    pub tokens_ms: f64,
    /// Formatting (syn parse + prettyplease), ms.
    pub format_ms: f64,
    /// Bytes of the emitted module.
    pub module_bytes: usize,
    /// Op counts of the controller's closed-form block.
    pub controller_ops: Ops,
    /// Op counts of the controller's largest series block.
    pub controller_series_ops: Option<Ops>,
    /// Op counts of the γ family's closed-form block.
    pub family_ops: Ops,
}

impl Codegen {
    fn json(&self) -> Value {
        json!({
            "total_ms": self.total_ms,
            "parse_ms": self.parse_ms,
            "derive_ms": self.derive_ms,
            "kernel_design_ms": self.kernel_design_ms,
            "family_lower_ms": self.family_lower_ms,
            "emit_ms": self.tokens_ms + self.format_ms,
            "tokens_ms": self.tokens_ms,
            "format_ms": self.format_ms,
            "module_bytes": self.module_bytes,
            "ops": self.controller_ops.json(),
            "series_ops": self.controller_series_ops.as_ref().map(Ops::json),
            "family_ops": self.family_ops.json(),
        })
    }
}

/// One row of the derivative-order table (rectangular γ).
#[derive(Clone, Debug, PartialEq)]
pub struct OrderRow {
    /// Highest derivative in the family program.
    pub order: u8,
    /// Op counts of the closed-form block.
    pub closed_ops: Ops,
    /// Op counts of the series block.
    pub series_ops: Option<Ops>,
    /// Kernel design for this order (breakdowns, series branch), ms.
    pub kernel_design_ms: f64,
    /// Lowering of the family program, ms.
    pub lower_ms: f64,
}

/// The naive (CSE-free) baseline of the control law.
#[derive(Clone, Debug, PartialEq)]
pub struct Naive {
    /// Op count of the CSE'd closed-form block.
    pub cse_ops: Ops,
    /// Its run-time divisions lowered again without the reciprocal sharing.
    pub divisions_unshared: usize,
    /// Tree-expanded op count predicted from the CSE'd block (every register recomputed at
    /// every use).
    pub unfolded_ops_estimate: f64,
    /// Op counts of the lowered naive closed-form block, when it was lowered.
    pub naive_ops: Option<Ops>,
    /// Interpreted closed-form CSE'd block, ns per call (same inputs, no series variants).
    pub cse_interpreted_ns: f64,
    /// Interpreted naive block, ns per call.
    pub naive_interpreted_ns: Option<f64>,
    /// Largest relative difference of u between the naive and the CSE'd block on the table.
    pub max_rel_diff_u: Option<f64>,
    /// Why the naive block was not lowered, if it was not.
    pub note: String,
    /// The naive law as a Rust function `controller_naive` (for an external compiled timing).
    pub rust_source: Option<String>,
}

/// One 20 ms scan, compiled and interpreted.
#[derive(Clone, Debug, PartialEq)]
pub struct SimBench {
    /// Compiled device, median ms.
    pub compiled_ms: f64,
    /// Interpreted device, median ms.
    pub interpreted_ms: f64,
    /// Accepted DP45 steps.
    pub steps: u64,
    /// Rejected DP45 steps.
    pub rejected_steps: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
    /// Controller evaluations outside the right-hand side (monitors and samples).
    pub controller_evaluations: u64,
    /// Max tracking error |θ − y_d| of the run, rad.
    pub max_abs_error: f64,
    /// Compiled, tolerances 100× looser (rtol and atol), median ms.
    pub loose_compiled_ms: f64,
    /// Accepted steps at the looser tolerances.
    pub loose_steps: u64,
    /// Max tracking error at the looser tolerances, rad.
    pub loose_max_abs_error: f64,
}

/// One integrator on the 20 ms scan (compiled device), against a tight-tolerance reference.
#[derive(Clone, Debug, PartialEq)]
pub struct IntegratorRow {
    /// `dp45` or `rodas`.
    pub integrator: &'static str,
    /// RODAS's Jacobian: `exact` (the compiled module's `plant_jacobian` and
    /// `control_gradient`), `fd` (forward differences of the compiled right-hand side), `-`
    /// for DP45.
    pub jacobian: &'static str,
    /// Whether this is the closed loop's default (`SimOptions::new`).
    pub default: bool,
    /// Relative tolerance (atol scaled by the same factor from the defaults).
    pub rtol: f64,
    /// The step bound `h_max`, s (infinite: unbounded; the output grid is served by dense
    /// output).
    pub h_max: f64,
    /// Median wall time, ms.
    pub ms: f64,
    /// Accepted steps.
    pub steps: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Right-hand-side evaluations (including finite-difference Jacobian columns).
    pub rhs_evaluations: u64,
    /// Jacobian evaluations.
    pub jacobian_evaluations: u64,
    /// max |θ − θ_ref| over the 10 µs output grid, rad (θ_ref: DP45 at rtol 1e-12).
    pub max_abs_deviation: f64,
    /// max |θ − y_d| of the run (steps and grid), rad.
    pub max_abs_error: f64,
    /// The four paper scenarios run with the same integrator settings: the largest change of
    /// a peak (min and max of θ, ω, V_ap, u) from the default's, relative to that signal's
    /// largest magnitude.
    pub paper_peak_change: f64,
    /// The four paper scenarios' peaks over the 10 µs output grid alone (the same instants
    /// for every integrator) against those of DP45 at rtol 1e-12: the largest error, relative
    /// as in [`IntegratorRow::paper_peak_change`].
    pub paper_grid_peak_error: f64,
}

/// Throughput of the `robust` Monte Carlo ([`crate::robust::run`]).
#[derive(Clone, Debug, PartialEq)]
pub struct MonteCarlo {
    /// Samples per timed run.
    pub samples: usize,
    /// The available threads (`std::thread::available_parallelism`).
    pub threads: usize,
    /// Samples per second on one thread.
    pub one_thread_per_s: f64,
    /// Samples per second on every available thread.
    pub all_threads_per_s: f64,
}

/// Wall time of a whole process, hyperfine-style: median, min and max over timed runs after
/// a warm-up run.
#[derive(Clone, Debug, PartialEq)]
pub struct ProcessTiming {
    /// Timed runs.
    pub runs: usize,
    /// Median wall time, ms.
    pub median_ms: f64,
    /// Fastest run, ms.
    pub min_ms: f64,
    /// Slowest run, ms.
    pub max_ms: f64,
}

/// The whole report.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchReport {
    /// The CPU model (from /proc/cpuinfo) and logical CPU count.
    pub machine: String,
    /// When the run started, UTC (`YYYY-MM-DD HH:MM`).
    pub date_utc: String,
    /// The 1-minute load average when the run started (`/proc/loadavg`), where known.
    pub load_average: Option<f64>,
    /// Options used.
    pub options: BenchOptions,
    /// Compiled control law, ns per call (mixed table: closed form and series branch).
    pub u_compiled_ns: f64,
    /// Compiled control law with named consts over the same law with literals (alternating
    /// medians on the mixed table; 1 means naming them costs nothing).
    pub u_named_over_literal: f64,
    /// Compiled control law on closed-form states only, ns per call.
    pub u_compiled_closed_ns: f64,
    /// Compiled control law on series-branch states only, ns per call.
    pub u_compiled_series_ns: f64,
    /// Interpreted control law (evaluator), ns per call, mixed table.
    pub u_interpreted_ns: f64,
    /// Compiled plant right-hand side (7), ns per call, mixed table.
    pub plant_compiled_ns: f64,
    /// The CSE-free baseline.
    pub naive: Naive,
    /// Compiled γ family, |θ| ≥ series radius, ns per call.
    pub gamma_family_closed_ns: f64,
    /// Compiled γ family, |θ| < series radius, ns per call.
    pub gamma_family_series_ns: f64,
    /// Interpreted γ family over the operating range, ns per call.
    pub gamma_family_interpreted_ns: f64,
    /// The 20 ms scan of Fig. 6.
    pub sim_scan20ms: SimBench,
    /// The integrators on the 20 ms scan: DP45 and RODAS at several tolerances and `h_max`.
    pub integrators: Vec<IntegratorRow>,
    /// The four paper scenarios, compiled, median ms (simulation only, no files).
    pub paper_compiled_ms: f64,
    /// The four paper scenarios, interpreted, median ms.
    pub paper_interpreted_ms: f64,
    /// Code generation of each built-in device.
    pub codegen: Vec<Codegen>,
    /// Code generation of the synthetic n-term γ family.
    pub scaling: Vec<(usize, Codegen)>,
    /// Growth of the γ family with the derivative order.
    pub orders: Vec<OrderRow>,
    /// Monte Carlo throughput, unless skipped.
    pub monte_carlo: Option<MonteCarlo>,
    /// The whole `mirror paper` process, unless skipped.
    pub paper_process: Option<ProcessTiming>,
}

/// Runs every measurement of `mirror bench`.
pub fn run(opts: &BenchOptions) -> Result<BenchReport, String> {
    let say = |m: &str| {
        if opts.progress {
            eprintln!("bench: {m}");
        }
    };
    let date_utc = date_utc();
    let load_average = measure::load_average();
    let design = rectangular_design()?;
    let n = opts.table_len.max(1);
    let mixed = state_table(n, ThetaRegion::Mixed, 0x5eed);
    let closed = state_table(n, ThetaRegion::ClosedForm, 0x5eed + 1);
    let series = state_table(n, ThetaRegion::Series, 0x5eed + 2);
    let reps = opts.repeats;

    say("control law, compiled");
    let u_c = |s: &[f64; 7]| {
        sum5(rectangular::controller(
            s[0], s[1], s[2], s[3], s[4], s[5], s[6],
        ))
    };
    let u_compiled_ns = per_call_ns(&mixed, reps, u_c);
    // Named consts against literals: alternate passes so that both see the same machine.
    let u_lit = |s: &[f64; 7]| {
        sum5(literal::rectangular::controller(
            s[0], s[1], s[2], s[3], s[4], s[5], s[6],
        ))
    };
    let (mut named, mut lit) = (Vec::new(), Vec::new());
    for _ in 0..5 {
        named.push(per_call_ns(&mixed, reps, u_c));
        lit.push(per_call_ns(&mixed, reps, u_lit));
    }
    let u_named_over_literal = measure::median(named) / measure::median(lit);
    let u_compiled_closed_ns = per_call_ns(&closed, reps, u_c);
    let u_compiled_series_ns = per_call_ns(&series, reps, u_c);

    let plant_compiled_ns = per_call_ns(&mixed, reps, |s| {
        let o = rectangular::plant_rhs(s[0], s[1], s[2], s[5] * 1e-3);
        o[0] + o[1] + o[2]
    });

    say("control law, interpreted");
    let mut ev = Evaluator::new(&design.controller);
    let mut out = [0.0; 5];
    let u_interpreted_ns = per_call_ns(&mixed, reps, |s| {
        ev.eval(s, &mut out);
        sum5(out)
    });

    say("control law, naive (no CSE)");
    let naive = naive_baseline(&design, &closed, reps)?;

    say("γ family");
    let th_closed: Vec<f64> = closed.iter().map(|s| s[0]).collect();
    let th_series: Vec<f64> = series.iter().map(|s| s[0]).collect();
    let th_mixed: Vec<f64> = mixed.iter().map(|s| s[0]).collect();
    let gamma_family_closed_ns =
        per_call_ns(&th_closed, reps, |&t| sum4(rectangular::gamma_family(t)));
    let gamma_family_series_ns =
        per_call_ns(&th_series, reps, |&t| sum4(rectangular::gamma_family(t)));
    let mut fev = Evaluator::new(&design.family);
    let mut fout = [0.0; 4];
    let gamma_family_interpreted_ns = per_call_ns(&th_mixed, reps, |&t| {
        fev.eval(&[t], &mut fout);
        sum4(fout)
    });

    say("20 ms scan");
    let sim_scan20ms = scan20(opts.run_repeats, &design)?;
    say("integrators");
    let integrators = integrator_rows(opts.run_repeats)?;
    say("paper scenarios");
    let paper_compiled_ms = paper_all(&rectangular::Device, opts.run_repeats)?;
    let idev = mirror_codegen::InterpretedDevice::new(&design);
    let paper_interpreted_ms = paper_all(&idev, opts.run_repeats.min(3))?;

    let mut codegens = Vec::new();
    for name in crate::builtin::names() {
        say(&format!("codegen {name}"));
        let s = crate::builtin::source(name).ok_or("missing built-in")?;
        codegens.push(codegen(s, opts.run_repeats)?);
    }

    let mut scaling = Vec::new();
    for &n in &opts.scaling_terms {
        say(&format!("scaling n = {n}"));
        let src = with_gamma(&synthetic_gamma(n), &format!("synthetic_{n}"))?;
        let reps = opts.run_repeats.min(3);
        scaling.push((n, codegen(&src, reps)?));
    }

    say("derivative orders");
    let orders = order_table(&design, opts.max_order, opts.run_repeats.min(3))?;

    let monte_carlo = if opts.mc_samples > 0 {
        say(&format!(
            "robust Monte Carlo, {} samples, 1 thread and all threads",
            opts.mc_samples
        ));
        Some(runs::monte_carlo(&design, opts.mc_samples)?)
    } else {
        None
    };
    let paper_process = match &opts.paper_process {
        Some(exe) => {
            say("mirror paper process, warm-up run");
            Some(runs::paper_process(exe, opts.paper_process_runs, &say)?)
        }
        None => None,
    };

    Ok(BenchReport {
        machine: machine(),
        date_utc,
        load_average,
        options: opts.clone(),
        u_compiled_ns,
        u_named_over_literal,
        u_compiled_closed_ns,
        u_compiled_series_ns,
        u_interpreted_ns,
        plant_compiled_ns,
        naive,
        gamma_family_closed_ns,
        gamma_family_series_ns,
        gamma_family_interpreted_ns,
        sim_scan20ms,
        integrators,
        paper_compiled_ms,
        paper_interpreted_ms,
        codegen: codegens,
        scaling,
        orders,
        monte_carlo,
        paper_process,
    })
}

/// The built-in rectangular device's design.
fn rectangular_design() -> Result<mirror_codegen::Design, String> {
    let src = crate::builtin::source("rectangular").ok_or("no rectangular built-in")?;
    let spec = parse_spec(src).map_err(|e| format!("{} spec errors", e.len()))?;
    derive(&spec).map_err(|e| format!("{} design errors", e.len()))
}

/// The integrator rows alone ([`BenchReport::integrators`]), each simulation timed as the
/// median of `run_repeats`.
pub fn integrators_only(run_repeats: usize) -> Result<Vec<IntegratorRow>, String> {
    integrator_rows(run_repeats)
}

/// The 20 ms scan of Fig. 6 alone (compiled, interpreted, and at 100× looser tolerances),
/// medians of `run_repeats`: what `mirror bench --scan-only` prints, for scripts that time
/// another tool on the same loop in the same run (`scripts/bench_scipy.py`).
pub fn scan_only(run_repeats: usize) -> Result<SimBench, String> {
    scan20(run_repeats, &rectangular_design()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_has_every_key() {
        let r = run(&BenchOptions::tiny()).expect("bench runs");
        let j = r.to_json();
        for k in [
            "u_compiled_ns",
            "u_named_over_literal",
            "u_interpreted_ns",
            "u_naive_ns",
            "u_naive_ops",
            "u_cse_ops",
            "gamma_family_ns",
            "sim_scan20ms_ms",
            "codegen_ms",
            "scaling",
            "derivative_order",
            "date_utc",
            "monte_carlo",
            "paper_process_ms",
        ] {
            assert!(j.get(k).is_some(), "missing key {k}");
        }
        assert!(j["sim_scan20ms_ms"]["steps"].as_u64().unwrap_or(0) > 0);
        assert!(j["codegen_ms"]["rectangular"]["ops"]["arithmetic"].is_u64());
        assert_eq!(j["scaling"].as_array().map(Vec::len), Some(2));
        assert!(!r.to_table().is_empty());
        // The tiny run has other options (fewer terms and orders, no Monte Carlo or
        // process): its blocks have the placeholder's format where the options change
        // nothing.
        let want = BenchReport::placeholder().markdown_blocks("x");
        let have = r.markdown_blocks("x");
        for name in [
            "bench-calls",
            "bench-fusion",
            "bench-integrators",
            "bench-codegen",
        ] {
            let get = |v: &[(&str, String)]| {
                v.iter()
                    .find(|(n, _)| *n == name)
                    .map(|(_, c)| markdown::shape(c))
            };
            assert_eq!(get(&have), get(&want), "{name}");
        }
    }

    #[test]
    fn naive_program_agrees_with_the_cse_block() {
        let src = crate::builtin::source("rectangular").expect("built-in");
        let d = derive(&parse_spec(src).expect("spec")).expect("design");
        let p = naive_program(&d.controller, &d.controller.fallback).expect("naive");
        assert!(p.fallback.lets.len() >= d.controller.fallback.lets.len());
        let s = state_table(4, ThetaRegion::ClosedForm, 7);
        let mut a = Evaluator::new(&d.controller);
        let mut b = Evaluator::new(&p);
        for x in &s {
            let (ua, ub) = (a.eval_vec(x)[0], b.eval_vec(x)[0]);
            assert!((ua - ub).abs() <= 1e-6 * ua.abs().max(1.0), "{ua} vs {ub}");
        }
    }

    #[test]
    fn monte_carlo_rows_count_the_samples_of_robust() {
        let m = runs::monte_carlo(&rectangular_design().expect("design"), 1).expect("runs");
        assert_eq!(m.samples, 1);
        assert!(m.threads >= 1);
        for r in [m.one_thread_per_s, m.all_threads_per_s] {
            assert!(r.is_finite() && r > 0.0, "{r}");
        }
    }

    #[test]
    fn synthetic_gamma_has_n_terms() {
        assert_eq!(synthetic_gamma(3).matches("ln(").count(), 3);
    }
}
