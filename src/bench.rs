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

use std::collections::HashMap;
use std::fmt::Write as _;
use std::hint::black_box;
use std::time::Instant;

use mirror_codegen::{derive, module_tokens, parse_spec, Design, ModuleOptions};
use mirror_runtime::{simulate, Integrator, NoObserver, SimOptions, SimResult};
use mirror_symbolic::{
    design_kernel, family_program, format_items, lower, parse_str, Block, Evaluator, Func, Graph,
    LowerOptions, Op, OpCounts, Operand, Program, Scope, Variant,
};
use serde_json::{json, Value};

use crate::builtin::rectangular;
use crate::paper::{paper_scenarios, RunOptions, Scenario, PAPER_SCAN_AMPLITUDE};

/// The unfolded (tree-expanded) op count above which the naive baseline is not lowered.
pub const NAIVE_OP_CAP: f64 = 2.0e6;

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
}

impl Ops {
    /// The counts of `c`.
    pub fn of(c: &OpCounts) -> Self {
        Ops {
            arithmetic: c.arithmetic(),
            transcendental: c.transcendental(),
            calls: c.calls.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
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
    /// Relative tolerance (atol scaled by the same factor from the defaults).
    pub rtol: f64,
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
}

/// The whole report.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchReport {
    /// The CPU model (from /proc/cpuinfo) and logical CPU count.
    pub machine: String,
    /// Options used.
    pub options: BenchOptions,
    /// Compiled control law, ns per call (mixed table: closed form and series branch).
    pub u_compiled_ns: f64,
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
    /// The integrators on the 20 ms scan, at the default and a 100× looser tolerance.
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
}

/// A pseudo-random number generator (xorshift64*), deterministic across runs.
struct Rng(u64);

impl Rng {
    fn next_f64(&mut self) -> f64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        (x.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// Which part of the operating range the table's θ come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ThetaRegion {
    /// Uniform over [THETA_MIN, THETA_MAX].
    Mixed,
    /// |θ| ≥ the series radius (closed-form block).
    ClosedForm,
    /// |θ| < the series radius (series block).
    Series,
}

/// `n` controller inputs `[θ, ω, V_ap, y_d, ẏ_d, ÿ_d, y_d⃛]`: θ in the operating range,
/// ω in ±20 rad/s, V_ap in 110…340 V, y_d within ±κ1/2 of θ, ẏ_d within ±κ2/2 of ω and
/// scan-like higher derivatives.
pub fn state_table(n: usize, region: ThetaRegion, seed: u64) -> Vec<[f64; 7]> {
    let mut r = Rng(seed | 1);
    let (lo, hi) = (rectangular::THETA_MIN, rectangular::THETA_MAX);
    let rad = rectangular::SERIES_RADIUS;
    let kappa = rectangular::KAPPA;
    let mut v = Vec::with_capacity(n);
    while v.len() < n {
        let theta = match region {
            ThetaRegion::Mixed => r.uniform(lo, hi),
            ThetaRegion::ClosedForm => r.uniform(rad.max(lo), hi),
            ThetaRegion::Series => r.uniform(lo.max(-rad), hi.min(rad)),
        };
        let omega = r.uniform(-20.0, 20.0);
        let vap = r.uniform(110.0, 340.0);
        let yd = theta + r.uniform(-0.5, 0.5) * kappa[0];
        let yd1 = omega + r.uniform(-0.5, 0.5) * kappa[1];
        let yd2 = r.uniform(-3e4, 3e4);
        let yd3 = r.uniform(-4e7, 4e7);
        v.push([theta, omega, vap, yd, yd1, yd2, yd3]);
    }
    v
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Median over `repeats` passes of ns per item; `f` evaluates one item and returns a value
/// that is accumulated into a sink. Slow passes reduce the repetition count to keep the
/// measurement near half a second (at least 5 passes, or `repeats` if smaller).
fn per_call_ns<T, F: FnMut(&T) -> f64>(items: &[T], repeats: usize, mut f: F) -> f64 {
    if items.is_empty() {
        return f64::NAN;
    }
    let pass = |f: &mut F| {
        let t0 = Instant::now();
        let mut sink = 0.0;
        for it in black_box(items) {
            sink += f(black_box(it));
        }
        black_box(sink);
        t0.elapsed().as_secs_f64() * 1e9 / items.len() as f64
    };
    let first = pass(&mut f); // warm-up
    let budget = 0.5e9 / (first * items.len() as f64).max(1.0);
    let reps = repeats
        .max(1)
        .min((budget as usize).max(5.min(repeats.max(1))));
    median((0..reps).map(|_| pass(&mut f)).collect())
}

/// Median wall time (ms) of `reps` runs of `f`.
fn time_ms<R>(reps: usize, mut f: impl FnMut() -> R) -> (f64, R) {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..reps.max(1) {
        let t0 = Instant::now();
        let r = black_box(f());
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        last = Some(r);
    }
    let r = last.expect("at least one run");
    (median(times), r)
}

fn sum5(o: [f64; 5]) -> f64 {
    o[0] + o[1] + o[2] + o[3] + o[4]
}

fn sum4(o: [f64; 4]) -> f64 {
    o[0] + o[1] + o[2] + o[3]
}

/// The CPU model and logical CPU count.
pub fn machine() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let n = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{model}, {n} logical CPUs")
}

/// The rectangular TOML with `capacitance.gamma` replaced by `gamma` and the name by `name`.
fn with_gamma(gamma: &str, name: &str) -> Result<String, String> {
    let src = crate::builtin::source("rectangular").ok_or("no rectangular built-in")?;
    let mut out = String::new();
    let mut replaced = 0;
    for line in src.lines() {
        if line.starts_with("gamma = ") {
            let _ = writeln!(out, "gamma = \"{gamma}\"");
            replaced += 1;
        } else if line.starts_with("name = ") {
            let _ = writeln!(out, "name = \"{name}\"");
        } else {
            let _ = writeln!(out, "{line}");
        }
    }
    if replaced != 1 {
        return Err("rectangular.toml: expected one `gamma = ` line".into());
    }
    Ok(out)
}

/// The synthetic n-term γ: a sum of n parallel-plate strips of lengths L·i/n,
/// γ_n(θ) = (1/n) Σ_i −ln(1 − b_i sin θ)/(b_i sin θ), b_i = (L/d)·i/n; every term has a
/// removable 0/0 at θ = 0 and γ_n(0) = 1.
pub fn synthetic_gamma(n: usize) -> String {
    let b = 230e-6 / 12e-6;
    let terms: Vec<String> = (1..=n)
        .map(|i| {
            let bi = b * i as f64 / n as f64;
            format!("-ln(1.0 - {bi:?} * sin(theta)) / ({bi:?} * sin(theta))")
        })
        .collect();
    format!("({}) / {:?}", terms.join(" + "), n as f64)
}

/// Times parse, derive (and, alone, its kernel design and family lowering) and emission
/// of the device in `source`; medians over `reps`.
pub fn codegen(source: &str, reps: usize) -> Result<Codegen, String> {
    let spec_err = |e: Vec<mirror_codegen::SpecError>| {
        e.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join("; ")
    };
    let design_err = |e: Vec<mirror_codegen::DesignError>| {
        e.iter()
            .map(|x| format!("{}: {}", x.key, x.message))
            .collect::<Vec<_>>()
            .join("; ")
    };
    let mut parse = Vec::new();
    let mut der = Vec::new();
    let mut tok = Vec::new();
    let mut fmt = Vec::new();
    let mut kd = Vec::new();
    let mut fl = Vec::new();
    let mut total = Vec::new();
    let opts = ModuleOptions::default();
    let mut last: Option<(Design, usize)> = None;
    for _ in 0..reps.max(1) {
        let t0 = Instant::now();
        let spec = parse_spec(source).map_err(spec_err)?;
        let t1 = Instant::now();
        let design = derive(&spec).map_err(design_err)?;
        let t2 = Instant::now();
        let tokens = module_tokens(&design, &opts);
        let t3 = Instant::now();
        let text = format_items(&tokens).map_err(|e| e.to_string())?;
        let t4 = Instant::now();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        parse.push(ms(t0, t1));
        der.push(ms(t1, t2));
        tok.push(ms(t2, t3));
        fmt.push(ms(t3, t4));
        total.push(ms(t0, t4));
        // The kernel phases of derive, alone, on a fresh graph with the same γ.
        let (k, l) = kernel_phases(&design, 3)?;
        kd.push(k);
        fl.push(l);
        last = Some((design, text.len()));
    }
    let (design, bytes) = last.ok_or("no run")?;
    let series = largest_variant(&design.controller);
    Ok(Codegen {
        device: design.spec.name.clone(),
        total_ms: median(total),
        parse_ms: median(parse),
        derive_ms: median(der),
        kernel_design_ms: median(kd),
        family_lower_ms: median(fl),
        tokens_ms: median(tok),
        format_ms: median(fmt),
        module_bytes: bytes,
        controller_ops: Ops::of(&design.controller.fallback.op_counts()),
        controller_series_ops: series.map(|b| Ops::of(&b.op_counts())),
        family_ops: Ops::of(&design.family.fallback.op_counts()),
    })
}

fn largest_variant(p: &Program) -> Option<&Block> {
    p.variants
        .iter()
        .map(|v: &Variant| &v.block)
        .max_by_key(|b| b.lets.len())
}

/// Parses the design's γ into a fresh graph (geometry constants in scope).
fn fresh_gamma(design: &Design) -> Result<(Graph, mirror_symbolic::FnId, f64), String> {
    let mut g = Graph::new();
    let mut scope = Scope::new();
    for p in &design.spec.geometry {
        let c = g.constant(p.value);
        scope.insert(p.name.clone(), c);
    }
    let theta = g.var("theta");
    scope.insert("theta".into(), theta);
    // Helpers may refer to each other in any order: resolve by repeated passes.
    let mut pending: Vec<_> = design.spec.helpers.iter().collect();
    while !pending.is_empty() {
        let before = pending.len();
        let mut still = Vec::new();
        for h in pending {
            match parse_str(&mut g, &h.value.text, &scope) {
                Ok(id) => {
                    scope.insert(h.name.clone(), id);
                }
                Err(_) => still.push(h),
            }
        }
        if still.len() == before {
            return Err(format!("helper `{}` does not resolve", still[0].name));
        }
        pending = still;
    }
    let body = parse_str(&mut g, &design.spec.capacitance.gamma.text, &scope).map_err(|e| {
        e.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join("; ")
    })?;
    let ts = g.symbol("theta");
    let f = g.define_function("gamma", ts, body);
    let o = &design.spec.operation;
    Ok((g, f, o.theta_max.max(-o.theta_min)))
}

/// (kernel design ms, family lowering ms) for derivative order `order`, on a fresh graph.
fn kernel_phases(design: &Design, order: u8) -> Result<(f64, f64), String> {
    let (mut g, f, span) = fresh_gamma(design)?;
    let t0 = Instant::now();
    let k = design_kernel(&mut g, f, -span, span, order as usize, f64::EPSILON / 2.0)
        .map_err(|e| e.to_string())?;
    let t1 = Instant::now();
    family_program(&mut g, &k, "theta", order, &LowerOptions::default())
        .map_err(|e| e.to_string())?;
    let t2 = Instant::now();
    Ok(((t1 - t0).as_secs_f64() * 1e3, (t2 - t1).as_secs_f64() * 1e3))
}

/// The family-order table: family programs of order 0..=max on the rectangular γ.
fn order_table(design: &Design, max: u8, reps: usize) -> Result<Vec<OrderRow>, String> {
    let mut rows = Vec::new();
    for order in 0..=max {
        let mut kd = Vec::new();
        let mut lw = Vec::new();
        let mut prog = None;
        for _ in 0..reps.max(1) {
            let (mut g, f, span) = fresh_gamma(design)?;
            let t0 = Instant::now();
            let k = design_kernel(&mut g, f, -span, span, order as usize, f64::EPSILON / 2.0)
                .map_err(|e| e.to_string())?;
            let t1 = Instant::now();
            let p = family_program(&mut g, &k, "theta", order, &LowerOptions::default())
                .map_err(|e| e.to_string())?;
            let t2 = Instant::now();
            kd.push((t1 - t0).as_secs_f64() * 1e3);
            lw.push((t2 - t1).as_secs_f64() * 1e3);
            prog = Some(p);
        }
        let p = prog.ok_or("no run")?;
        rows.push(OrderRow {
            order,
            closed_ops: Ops::of(&p.fallback.op_counts()),
            series_ops: largest_variant(&p).map(|b| Ops::of(&b.op_counts())),
            kernel_design_ms: median(kd),
            lower_ms: median(lw),
        });
    }
    Ok(rows)
}

fn operands(op: &Op) -> Vec<Operand> {
    match op {
        Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) | Op::Powf(a, b) => {
            vec![*a, *b]
        }
        Op::Neg(a) | Op::Powi(a, _) | Op::Call(_, a) | Op::Poly(a, _) | Op::SinCos(a) => {
            vec![*a]
        }
    }
}

/// The op count of `block` with every register recomputed at each use (the tree it computes).
pub fn unfolded_ops(block: &Block) -> f64 {
    let mut cost: HashMap<u32, f64> = HashMap::new();
    let reg_cost = |cost: &HashMap<u32, f64>, o: &Operand| match o {
        Operand::Reg(r) => cost.get(r).copied().unwrap_or(0.0),
        _ => 0.0,
    };
    for l in &block.lets {
        let own = match &l.op {
            Op::Poly(_, k) => 2.0 * k.len().saturating_sub(1) as f64,
            _ => 1.0,
        };
        let c = own
            + operands(&l.op)
                .iter()
                .map(|o| reg_cost(&cost, o))
                .sum::<f64>();
        for k in 0..l.op.results() {
            cost.insert(l.dst + k, c);
        }
    }
    block.outputs.iter().map(|o| reg_cost(&cost, o)).sum()
}

/// Lowers `block` of `program` again without CSE: the block is turned back into a graph
/// (registers become nodes) and lowered with `LowerOptions { cse: false, .. }`, which
/// recomputes every shared node at each use. The fusion is undone too: a `sin_cos` becomes
/// sin and cos, and the quotient of its halves tan again. Returns a program with that block
/// only.
pub fn naive_program(program: &Program, block: &Block) -> Result<Program, String> {
    let mut g = Graph::new();
    let syms: Vec<_> = program.inputs.iter().map(|n| g.symbol(n)).collect();
    let ins: Vec<_> = syms.iter().map(|&s| g.sym(s)).collect();
    let mut regs: HashMap<u32, mirror_symbolic::NodeId> = HashMap::new();
    let node = |g: &mut Graph,
                regs: &HashMap<u32, mirror_symbolic::NodeId>,
                o: &Operand|
     -> Result<mirror_symbolic::NodeId, String> {
        match *o {
            Operand::Reg(r) => regs
                .get(&r)
                .copied()
                .ok_or(format!("register {r} undefined")),
            Operand::Input(i) => ins
                .get(i as usize)
                .copied()
                .ok_or(format!("input {i} undefined")),
            Operand::Const(c) => Ok(g.constant(c)),
        }
    };
    // The sin register of each `sin_cos`, with its argument.
    let mut sincos: HashMap<u32, mirror_symbolic::NodeId> = HashMap::new();
    for l in &block.lets {
        let n = match &l.op {
            Op::Div(Operand::Reg(s), Operand::Reg(c)) if *c == s + 1 && sincos.contains_key(s) => {
                g.call(Func::Tan, sincos[s])
            }
            Op::Add(a, b) => {
                let (a, b) = (node(&mut g, &regs, a)?, node(&mut g, &regs, b)?);
                g.add(a, b)
            }
            Op::Sub(a, b) => {
                let (a, b) = (node(&mut g, &regs, a)?, node(&mut g, &regs, b)?);
                g.sub(a, b)
            }
            Op::Mul(a, b) => {
                let (a, b) = (node(&mut g, &regs, a)?, node(&mut g, &regs, b)?);
                g.mul(a, b)
            }
            Op::Div(a, b) => {
                let (a, b) = (node(&mut g, &regs, a)?, node(&mut g, &regs, b)?);
                g.div(a, b)
            }
            Op::Powf(a, b) => {
                let (a, b) = (node(&mut g, &regs, a)?, node(&mut g, &regs, b)?);
                g.powf(a, b)
            }
            Op::Neg(a) => {
                let a = node(&mut g, &regs, a)?;
                g.neg(a)
            }
            Op::Powi(a, n) => {
                let a = node(&mut g, &regs, a)?;
                g.powi(a, *n)
            }
            Op::Call(f, a) => {
                let a = node(&mut g, &regs, a)?;
                g.call(*f, a)
            }
            Op::Poly(a, k) => {
                let a = node(&mut g, &regs, a)?;
                g.poly(a, k)
            }
            Op::SinCos(a) => {
                let a = node(&mut g, &regs, a)?;
                let cos = g.call(Func::Cos, a);
                regs.insert(l.dst + 1, cos);
                sincos.insert(l.dst, a);
                g.call(Func::Sin, a)
            }
        };
        regs.insert(l.dst, n);
    }
    let mut outs = Vec::new();
    for (name, o) in program.outputs.iter().zip(&block.outputs) {
        outs.push((name.clone(), node(&mut g, &regs, o)?));
    }
    let inputs: Vec<(String, _)> = program.inputs.iter().cloned().zip(syms).collect();
    let opts = LowerOptions {
        cse: false,
        accuracy_rewrites: true,
        fuse: false,
    };
    lower(&mut g, &inputs, &outs, &[], &opts).map_err(|e| e.to_string())
}

fn naive_baseline(design: &Design, table: &[[f64; 7]], repeats: usize) -> Result<Naive, String> {
    let prog = &design.controller;
    let closed = Program {
        inputs: prog.inputs.clone(),
        outputs: prog.outputs.clone(),
        variants: Vec::new(),
        fallback: prog.fallback.clone(),
    };
    let mut ev = Evaluator::new(&closed);
    let mut out = [0.0; 5];
    let cse_ns = per_call_ns(table, repeats, |s| {
        ev.eval(s, &mut out);
        sum5(out)
    });
    let est = unfolded_ops(&prog.fallback);
    let cse_ops = Ops::of(&prog.fallback.op_counts());
    if est > NAIVE_OP_CAP {
        return Ok(Naive {
            cse_ops,
            unfolded_ops_estimate: est,
            naive_ops: None,
            cse_interpreted_ns: cse_ns,
            naive_interpreted_ns: None,
            max_rel_diff_u: None,
            note: format!("tree expansion has {est:.3e} ops > cap {NAIVE_OP_CAP:e}; not lowered"),
            rust_source: None,
        });
    }
    let naive = naive_program(prog, &prog.fallback)?;
    let mut nev = Evaluator::new(&naive);
    let mut nout = [0.0; 5];
    let naive_ns = per_call_ns(table, repeats, |s| {
        nev.eval(s, &mut nout);
        sum5(nout)
    });
    let mut worst: f64 = 0.0;
    for s in table {
        ev.eval(s, &mut out);
        nev.eval(s, &mut nout);
        let d = (out[0] - nout[0]).abs() / out[0].abs().max(1e-300);
        worst = worst.max(d);
    }
    let tokens = mirror_symbolic::emit_fn(
        &naive,
        "controller_naive",
        "The control law without CSE (closed-form block).",
        &mirror_symbolic::EmitOptions::default(),
    );
    let rust_source = format_items(&tokens).ok();
    Ok(Naive {
        cse_ops,
        unfolded_ops_estimate: est,
        naive_ops: Some(Ops::of(&naive.fallback.op_counts())),
        cse_interpreted_ns: cse_ns,
        naive_interpreted_ns: Some(naive_ns),
        max_rel_diff_u: Some(worst),
        note: "closed-form block re-lowered with LowerOptions { cse: false } (every register \
               inlined at each use), both run in the evaluator on closed-form states"
            .into(),
        rust_source,
    })
}

/// θ on the output grid of a run of the compiled device on `scenario` with options `so`.
fn theta_trace(scenario: &Scenario, so: &SimOptions) -> Result<(SimResult, Vec<f64>), String> {
    let dev = rectangular::Device;
    let mut th = Vec::new();
    let mut obs = |s: &mirror_runtime::Sample| th.push(s.theta);
    let r = simulate(&dev, &dev, &scenario.reference, so, &mut obs).map_err(|e| e.to_string())?;
    Ok((r, th))
}

/// DP45 and RODAS on the 20 ms scan at the default tolerances and 100× looser, each timed
/// and compared with DP45 at rtol 1e-12 (atol 10⁻⁴× the defaults) on the 10 µs grid.
fn integrator_rows(reps: usize) -> Result<Vec<IntegratorRow>, String> {
    let scenario = Scenario::scan("fig6_scan_20ms", PAPER_SCAN_AMPLITUDE, 20e-3, 1.0);
    let base = RunOptions::new([rectangular::THETA_MIN, rectangular::THETA_MAX]);
    let with = |integrator: Integrator, factor: f64| {
        let mut o = base;
        o.integrator = integrator;
        let mut so = o.sim_options(&scenario);
        so.dp45.rtol *= factor;
        for a in so.dp45.atol.iter_mut() {
            *a *= factor;
        }
        so
    };
    let (_, reference) = theta_trace(&scenario, &with(Integrator::Dp45, 1e-4))?;
    let dev = rectangular::Device;
    let mut rows = Vec::new();
    for integrator in [Integrator::Dp45, Integrator::Rodas] {
        for factor in [1.0, 100.0] {
            let so = with(integrator, factor);
            let (ms, r) = time_ms(reps, || {
                simulate(&dev, &dev, &scenario.reference, &so, &mut NoObserver)
            });
            r.map_err(|e| e.to_string())?;
            let (r, th) = theta_trace(&scenario, &so)?;
            // The grid is the same; a run may add one final sample at the stop time.
            if th.len().abs_diff(reference.len()) > 1 {
                return Err(format!(
                    "{}: {} samples, reference {}",
                    integrator.as_str(),
                    th.len(),
                    reference.len()
                ));
            }
            let dev_max = th
                .iter()
                .zip(&reference)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let st = r.metrics.stats;
            rows.push(IntegratorRow {
                integrator: integrator.as_str(),
                rtol: so.dp45.rtol,
                ms,
                steps: st.accepted,
                rejected: st.rejected,
                rhs_evaluations: st.rhs_evals,
                jacobian_evaluations: st.jacobian_evals,
                max_abs_deviation: dev_max,
            });
        }
    }
    Ok(rows)
}

fn scan20(reps: usize, design: &Design) -> Result<SimBench, String> {
    let scenario = Scenario::scan("fig6_scan_20ms", PAPER_SCAN_AMPLITUDE, 20e-3, 1.0);
    let opts = RunOptions::new([rectangular::THETA_MIN, rectangular::THETA_MAX]);
    let so = opts.sim_options(&scenario);
    let dev = rectangular::Device;
    let (c_ms, r) = time_ms(reps, || {
        simulate(&dev, &dev, &scenario.reference, &so, &mut NoObserver)
    });
    let r: SimResult = r.map_err(|e| e.to_string())?;
    let idev = mirror_codegen::InterpretedDevice::new(design);
    let (i_ms, ri) = time_ms(reps, || {
        simulate(&idev, &idev, &scenario.reference, &so, &mut NoObserver)
    });
    ri.map_err(|e| e.to_string())?;
    // The same run at 100× looser tolerances: does accuracy or stability set the step count?
    let mut loose = so;
    loose.dp45.rtol *= 100.0;
    for a in loose.dp45.atol.iter_mut() {
        *a *= 100.0;
    }
    let (l_ms, rl) = time_ms(reps, || {
        simulate(&dev, &dev, &scenario.reference, &loose, &mut NoObserver)
    });
    let rl: SimResult = rl.map_err(|e| e.to_string())?;
    Ok(SimBench {
        compiled_ms: c_ms,
        interpreted_ms: i_ms,
        steps: r.metrics.stats.accepted,
        rejected_steps: r.metrics.stats.rejected,
        rhs_evaluations: r.metrics.stats.rhs_evals,
        controller_evaluations: r.metrics.controller_evals,
        loose_compiled_ms: l_ms,
        loose_steps: rl.metrics.stats.accepted,
        loose_max_abs_error: rl.metrics.max_abs_error,
        max_abs_error: r.metrics.max_abs_error,
    })
}

fn paper_all<D: mirror_runtime::Plant + mirror_runtime::Controller>(
    dev: &D,
    reps: usize,
) -> Result<f64, String> {
    let opts = RunOptions::new([rectangular::THETA_MIN, rectangular::THETA_MAX]);
    let scenarios = paper_scenarios();
    let (ms, r) = time_ms(reps, || -> Result<(), String> {
        for s in &scenarios {
            simulate(
                dev,
                dev,
                &s.reference,
                &opts.sim_options(s),
                &mut NoObserver,
            )
            .map_err(|e| format!("{}: {e}", s.name))?;
        }
        Ok(())
    });
    r?;
    Ok(ms)
}

/// Runs every measurement of `mirror bench`.
pub fn run(opts: &BenchOptions) -> Result<BenchReport, String> {
    let say = |m: &str| {
        if opts.progress {
            eprintln!("bench: {m}");
        }
    };
    let src = crate::builtin::source("rectangular").ok_or("no rectangular built-in")?;
    let spec = parse_spec(src).map_err(|e| format!("{} spec errors", e.len()))?;
    let design = derive(&spec).map_err(|e| format!("{} design errors", e.len()))?;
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

    Ok(BenchReport {
        machine: machine(),
        options: opts.clone(),
        u_compiled_ns,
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
    })
}

impl BenchReport {
    /// The report as JSON (every key of `mirror bench --json`).
    pub fn to_json(&self) -> Value {
        let codegen: serde_json::Map<String, Value> = self
            .codegen
            .iter()
            .map(|c| (c.device.clone(), c.json()))
            .collect();
        let scaling: Vec<Value> = self
            .scaling
            .iter()
            .map(|(n, c)| {
                let mut v = c.json();
                if let Value::Object(m) = &mut v {
                    m.insert("n".into(), json!(n));
                    m.insert(
                        "codegen_ms".into(),
                        json!(c.derive_ms + c.tokens_ms + c.format_ms),
                    );
                    m.insert("controller_ops".into(), json!(c.controller_ops.total()));
                    m.insert("family_op_count".into(), json!(c.family_ops.total()));
                }
                v
            })
            .collect();
        let orders: Vec<Value> = self
            .orders
            .iter()
            .map(|r| {
                json!({
                    "order": r.order,
                    "family_ops": r.closed_ops.json(),
                    "series_ops": r.series_ops.as_ref().map(Ops::json),
                    "kernel_design_ms": r.kernel_design_ms,
                    "lower_ms": r.lower_ms,
                })
            })
            .collect();
        let nv = &self.naive;
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { f64::NAN };
        json!({
            "device": "rectangular",
            "machine": self.machine,
            "method": "median over repetitions of (one pass over a table of varied states) / (table length); inputs through black_box, all outputs summed into a sink",
            "table_states": self.options.table_len,
            "repeats": self.options.repeats,
            "run_repeats": self.options.run_repeats,
            "u_compiled_ns": self.u_compiled_ns,
            "u_compiled_closed_ns": self.u_compiled_closed_ns,
            "u_compiled_series_ns": self.u_compiled_series_ns,
            "u_interpreted_ns": self.u_interpreted_ns,
            "u_interpreted_over_compiled": ratio(self.u_interpreted_ns, self.u_compiled_ns),
            "plant_compiled_ns": self.plant_compiled_ns,
            "u_naive_ns": nv.naive_interpreted_ns,
            "u_cse_interpreted_closed_ns": nv.cse_interpreted_ns,
            "u_naive_over_cse": nv.naive_interpreted_ns.map(|n| ratio(n, nv.cse_interpreted_ns)),
            "u_naive_ops": nv.naive_ops.as_ref().map(Ops::total),
            "u_naive_ops_detail": nv.naive_ops.as_ref().map(Ops::json),
            "u_naive_unfolded_ops_estimate": nv.unfolded_ops_estimate,
            "u_cse_ops": nv.cse_ops.total(),
            "u_cse_ops_detail": nv.cse_ops.json(),
            "u_naive_max_rel_diff": nv.max_rel_diff_u,
            "u_naive_note": nv.note,
            "gamma_family_ns": {
                "closed_form": self.gamma_family_closed_ns,
                "series": self.gamma_family_series_ns,
                "interpreted": self.gamma_family_interpreted_ns,
            },
            "integrators_scan20ms": self.integrators.iter().map(|r| json!({
                "integrator": r.integrator,
                "rtol": r.rtol,
                "ms": r.ms,
                "steps": r.steps,
                "rejected_steps": r.rejected,
                "rhs_evaluations": r.rhs_evaluations,
                "jacobian_evaluations": r.jacobian_evaluations,
                "max_abs_deviation_rad": r.max_abs_deviation,
            })).collect::<Vec<_>>(),
            "sim_scan20ms_ms": {
                "compiled": self.sim_scan20ms.compiled_ms,
                "interpreted": self.sim_scan20ms.interpreted_ms,
                "steps": self.sim_scan20ms.steps,
                "rejected_steps": self.sim_scan20ms.rejected_steps,
                "max_abs_error": self.sim_scan20ms.max_abs_error,
                "loose_tolerances_x100": {
                    "compiled": self.sim_scan20ms.loose_compiled_ms,
                    "steps": self.sim_scan20ms.loose_steps,
                    "max_abs_error": self.sim_scan20ms.loose_max_abs_error,
                },
                "rhs_evaluations": self.sim_scan20ms.rhs_evaluations,
                "controller_evaluations": self.sim_scan20ms.controller_evaluations,
                "compiled_ns_per_rhs": self.sim_scan20ms.compiled_ms * 1e6 / self.sim_scan20ms.rhs_evaluations.max(1) as f64,
            },
            "paper_scenarios_ms": {
                "compiled": self.paper_compiled_ms,
                "interpreted": self.paper_interpreted_ms,
            },
            "codegen_ms": codegen,
            "scaling": scaling,
            "derivative_order": orders,
        })
    }

    /// The report as a readable table.
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        let nv = &self.naive;
        let _ = writeln!(
            s,
            "mirror bench: rectangular device on {} ({} states, medians of up to {} passes)",
            self.machine, self.options.table_len, self.options.repeats
        );
        let _ = writeln!(s);
        let _ = writeln!(s, "{:<44} {:>12}", "per call", "ns");
        let row = |s: &mut String, k: &str, v: f64| {
            let _ = writeln!(s, "{k:<44} {v:>12.1}");
        };
        row(&mut s, "u compiled (mixed θ)", self.u_compiled_ns);
        row(
            &mut s,
            "u compiled (closed form)",
            self.u_compiled_closed_ns,
        );
        row(
            &mut s,
            "u compiled (series branch)",
            self.u_compiled_series_ns,
        );
        row(&mut s, "u interpreted (mixed θ)", self.u_interpreted_ns);
        row(
            &mut s,
            "plant rhs (7) compiled (mixed θ)",
            self.plant_compiled_ns,
        );
        row(
            &mut s,
            "u interpreted, CSE'd closed form",
            nv.cse_interpreted_ns,
        );
        if let Some(n) = nv.naive_interpreted_ns {
            row(&mut s, "u interpreted, naive closed form (no CSE)", n);
        }
        row(
            &mut s,
            "γ…γ‴ compiled (closed form)",
            self.gamma_family_closed_ns,
        );
        row(
            &mut s,
            "γ…γ‴ compiled (series branch)",
            self.gamma_family_series_ns,
        );
        row(
            &mut s,
            "γ…γ‴ interpreted (mixed θ)",
            self.gamma_family_interpreted_ns,
        );
        let _ = writeln!(
            s,
            "interpreted/compiled u: {:.2}×",
            self.u_interpreted_ns / self.u_compiled_ns
        );
        let _ = writeln!(
            s,
            "u ops: CSE'd {} ({}); naive {}; unfolded estimate {:.3e}{}",
            nv.cse_ops.total(),
            nv.cse_ops.short(),
            nv.naive_ops
                .as_ref()
                .map_or("not lowered".into(), |o| format!(
                    "{} ({})",
                    o.total(),
                    o.short()
                )),
            nv.unfolded_ops_estimate,
            nv.naive_interpreted_ns.map_or(String::new(), |n| format!(
                "; naive/CSE time {:.1}×",
                n / nv.cse_interpreted_ns
            ))
        );
        let _ = writeln!(s, "  ({})", nv.note);
        let _ = writeln!(s);
        let sb = &self.sim_scan20ms;
        let _ = writeln!(
            s,
            "20 ms scan (Fig. 6): compiled {:.2} ms, interpreted {:.2} ms; {} steps, {} rhs evaluations ({:.0} ns each, compiled), {} extra controller evaluations",
            sb.compiled_ms, sb.interpreted_ms, sb.steps, sb.rhs_evaluations,
            sb.compiled_ms * 1e6 / sb.rhs_evaluations.max(1) as f64, sb.controller_evaluations
        );
        let _ = writeln!(
            s,
            "  at 100× looser tolerances: compiled {:.2} ms, {} steps, max |e| {:.2e} rad (vs {:.2e})",
            sb.loose_compiled_ms, sb.loose_steps, sb.loose_max_abs_error, sb.max_abs_error
        );
        let _ = writeln!(
            s,
            "integrators on the 20 ms scan (compiled; max |θ − θ_ref| on the 10 µs grid, θ_ref: DP45 at rtol 1e-12):"
        );
        let _ = writeln!(
            s,
            "  {:<6} {:>7} {:>9} {:>7} {:>6} {:>8} {:>9} {:>11}",
            "method", "rtol", "ms", "steps", "rej.", "rhs", "Jacobians", "max |dθ|"
        );
        for r in &self.integrators {
            let _ = writeln!(
                s,
                "  {:<6} {:>7.0e} {:>9.2} {:>7} {:>6} {:>8} {:>9} {:>11.2e}",
                r.integrator,
                r.rtol,
                r.ms,
                r.steps,
                r.rejected,
                r.rhs_evaluations,
                r.jacobian_evaluations,
                r.max_abs_deviation
            );
        }
        let _ = writeln!(
            s,
            "four paper scenarios (simulation only): compiled {:.2} ms, interpreted {:.2} ms",
            self.paper_compiled_ms, self.paper_interpreted_ms
        );
        let _ = writeln!(s);
        let head = |s: &mut String, first: &str| {
            let _ = writeln!(
                s,
                "{first:<18} {:>9} {:>7} {:>8} {:>9} {:>8} {:>8} {:>8} {:>16} {:>16}",
                "total ms",
                "parse",
                "derive",
                "kernel×1",
                "fam.low",
                "tokens",
                "format",
                "u ops",
                "family ops"
            );
        };
        let line = |s: &mut String, first: &str, c: &Codegen| {
            let _ = writeln!(
                s,
                "{first:<18} {:>9.2} {:>7.2} {:>8.2} {:>9.2} {:>8.2} {:>8.2} {:>8.2} {:>16} {:>16}",
                c.total_ms,
                c.parse_ms,
                c.derive_ms,
                c.kernel_design_ms,
                c.family_lower_ms,
                c.tokens_ms,
                c.format_ms,
                c.controller_ops.short(),
                c.family_ops.short()
            );
        };
        head(&mut s, "codegen");
        for c in &self.codegen {
            line(&mut s, &c.device, c);
        }
        let _ = writeln!(s);
        head(&mut s, "scaling (n terms)");
        for (n, c) in &self.scaling {
            line(&mut s, &format!("n = {n}"), c);
        }
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "{:<18} {:>16} {:>16} {:>12} {:>10}",
            "γ family order", "closed ops", "series ops", "kernel ms", "lower ms"
        );
        for r in &self.orders {
            let _ = writeln!(
                s,
                "{:<18} {:>16} {:>16} {:>12.2} {:>10.2}",
                r.order,
                r.closed_ops.short(),
                r.series_ops.as_ref().map_or("-".into(), Ops::short),
                r.kernel_design_ms,
                r.lower_ms
            );
        }
        s
    }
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
            "u_interpreted_ns",
            "u_naive_ns",
            "u_naive_ops",
            "u_cse_ops",
            "gamma_family_ns",
            "sim_scan20ms_ms",
            "codegen_ms",
            "scaling",
            "derivative_order",
        ] {
            assert!(j.get(k).is_some(), "missing key {k}");
        }
        assert!(j["sim_scan20ms_ms"]["steps"].as_u64().unwrap_or(0) > 0);
        assert!(j["codegen_ms"]["rectangular"]["ops"]["arithmetic"].is_u64());
        assert_eq!(j["scaling"].as_array().map(Vec::len), Some(2));
        assert!(!r.to_table().is_empty());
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
    fn synthetic_gamma_has_n_terms() {
        assert_eq!(synthetic_gamma(3).matches("ln(").count(), 3);
    }
}
