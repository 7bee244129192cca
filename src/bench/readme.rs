//! The report as the performance page (docs/performance.md): named markdown blocks
//! (`mirror bench --markdown`, `--update-readme`), and a placeholder report whose rendering
//! is the blocks' format for the performance-page check (`tests/readme_bench.rs`).

use std::fmt::Write as _;

use mirror_runtime::Integrator;

use super::markdown::{with_markers, PROVENANCE};
use super::{
    BenchOptions, BenchReport, Codegen, IntegratorRow, MonteCarlo, Naive, Ops, OrderRow,
    ProcessTiming, SimBench,
};
use crate::builtin::rectangular;

/// Blocks of the performance page written by the scripts, not by `mirror bench`: (block name, the
/// template the script fills, relative to the repository root).
pub const SCRIPT_BLOCKS: [(&str, &str); 2] = [
    ("casadi", "scripts/templates/casadi.md"),
    ("scipy", "scripts/templates/scipy.md"),
];

/// `x` with `digits` significant digits (at least none after the point), as the tables
/// print it.
fn sig(x: f64, digits: i32) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    let dec = (digits - 1 - mag).max(0) as usize;
    format!("{x:.dec$}")
}

fn verdict(ok: bool) -> &'static str {
    if ok {
        "**yes**"
    } else {
        "**no**"
    }
}

fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 {
        a / b
    } else {
        f64::NAN
    }
}

/// The integrator's name as the tables print it.
fn method(name: &str) -> String {
    match name {
        "dp45" => "DP45".into(),
        "rodas" => "RODAS4".into(),
        "rodas_fd" => "RODAS4 (FD Jacobian)".into(),
        "rodas4p" => "Rodas4P".into(),
        "rodas4p2" => "Rodas4P2".into(),
        "rodas4p2_hermite" => "Rodas4P2 (Hermite dense output)".into(),
        "rodas5p" => "Rodas5P".into(),
        other => other.to_uppercase(),
    }
}

impl BenchReport {
    /// Every block of the performance page (docs/performance.md) that `mirror bench` writes, in page
    /// order: (block name, content); `command` is the command line named in the provenance
    /// line.
    pub fn markdown_blocks(&self, command: &str) -> Vec<(&'static str, String)> {
        vec![
            ("bench-method", self.md_method(command)),
            ("bench-calls", self.md_calls()),
            ("bench-runs", self.md_runs()),
            ("bench-fusion", self.md_fusion()),
            ("bench-integrators", self.md_integrators()),
            ("bench-codegen", self.md_codegen()),
            ("bench-scaling", self.md_scaling()),
            ("bench-targets", self.md_targets()),
        ]
    }

    /// Every block with its markers, as `mirror bench --markdown` prints them.
    pub fn to_markdown(&self, command: &str) -> String {
        self.markdown_blocks(command)
            .iter()
            .map(|(n, c)| with_markers(n, c))
            .collect::<Vec<_>>()
            .join("\n")
    }

    fn md_method(&self, command: &str) -> String {
        let o = &self.options;
        let load = self.load_average.map_or(String::new(), |l| {
            format!(", load average {l:.2} at the start")
        });
        format!(
            "{PROVENANCE}{command}` on {} UTC; CPU: {}{load}.\n\n\
             Per-call numbers are medians over up to {} passes over a table of {} varied \
             admissible states (θ ∈ [θ_min, θ_max], ω ∈ ±20 rad/s, V_ap ∈ 110…340 V, references \
             near θ), inputs through `black_box`, all outputs consumed: throughput of \
             independent calls. Simulations and code generation are medians of up to {} runs.",
            self.date_utc, self.machine, o.repeats, o.table_len, o.run_repeats
        )
    }

    fn md_calls(&self) -> String {
        let nv = &self.naive;
        let mut s = String::from("| per call (rectangular device) | median |\n|---|---:|\n");
        let _ = writeln!(
            s,
            "| u compiled, mixed θ / closed form / series branch (\\|θ\\| < {}) | {} / {} / {} ns |",
            sig(rectangular::SERIES_RADIUS, 3),
            sig(self.u_compiled_ns, 2),
            sig(self.u_compiled_closed_ns, 2),
            sig(self.u_compiled_series_ns, 2)
        );
        let _ = writeln!(
            s,
            "| u interpreted (evaluator), mixed θ | {} ns ({}× compiled) |",
            sig(self.u_interpreted_ns, 2),
            sig(ratio(self.u_interpreted_ns, self.u_compiled_ns), 2)
        );
        let _ = writeln!(
            s,
            "| u compiled with the parameters and gains as named consts, over the same law with literals (build.rs also generates `bench_literal.rs`; alternating medians) | {:.3}× |",
            self.u_named_over_literal
        );
        let (naive_ops, naive_calls, naive_ns) = match (&nv.naive_ops, nv.naive_interpreted_ns) {
            (Some(o), Some(t)) => (
                o.total().to_string(),
                o.transcendental.to_string(),
                format!(
                    "{} ns ({}×)",
                    sig(t, 2),
                    sig(ratio(t, nv.cse_interpreted_ns), 2)
                ),
            ),
            _ => ("–".into(), "–".into(), "not lowered".into()),
        };
        let _ = writeln!(
            s,
            "| u interpreted, CSE'd closed form ({} ops) vs CSE-free ({naive_ops} ops, {naive_calls} libm calls) | {} ns vs {naive_ns} |",
            nv.cse_ops.total(),
            sig(nv.cse_interpreted_ns, 2),
        );
        let _ = writeln!(
            s,
            "| γ…γ‴ compiled, closed form / series branch; interpreted | {} / {} ns; {} ns |",
            sig(self.gamma_family_closed_ns, 2),
            sig(self.gamma_family_series_ns, 2),
            sig(self.gamma_family_interpreted_ns, 2)
        );
        let _ = write!(
            s,
            "| plant right-hand side (7), compiled | {} ns |",
            sig(self.plant_compiled_ns, 2)
        );
        s
    }

    fn md_runs(&self) -> String {
        let sb = &self.sim_scan20ms;
        let mut s = String::from("| whole runs (rectangular device) | median |\n|---|---:|\n");
        let _ = writeln!(
            s,
            "| 20 ms scan (Fig. 6), compiled / interpreted, {}: {} steps, {} rhs evaluations | {} ms / {} ms |",
            method(Integrator::default().as_str()),
            sb.steps,
            sb.rhs_evaluations,
            sig(sb.compiled_ms, 2),
            sig(sb.interpreted_ms, 2)
        );
        let _ = writeln!(
            s,
            "| the four paper scenarios (simulation only), compiled / interpreted | {} ms / {} ms |",
            sig(self.paper_compiled_ms, 2),
            sig(self.paper_interpreted_ms, 2)
        );
        let (runs, cell) = match &self.paper_process {
            Some(p) => (
                p.runs.to_string(),
                format!(
                    "{} ms ({}–{} ms)",
                    sig(p.median_ms, 2),
                    sig(p.min_ms, 2),
                    sig(p.max_ms, 2)
                ),
            ),
            None => ("–".into(), "not run".into()),
        };
        let _ = writeln!(
            s,
            "| `mirror paper --out DIR`, the whole process (Figs. 5–7, SVG and CSV files), {runs} runs after a warm-up: median (min–max) | {cell} |"
        );
        let (n, threads, cell) = match &self.monte_carlo {
            Some(m) => (
                m.samples.to_string(),
                m.threads.to_string(),
                format!(
                    "{} / {} samples/s",
                    sig(m.one_thread_per_s, 2),
                    sig(m.all_threads_per_s, 2)
                ),
            ),
            None => ("–".into(), "–".into(), "not run".into()),
        };
        let _ = writeln!(
            s,
            "| `mirror robust` Monte Carlo ({n} samples of its default set-points {}° → {}° → {}°, k and C0 ±{} %, interpreted), 1 thread / {threads} threads | {cell} |",
            0,
            super::MC_SETPOINTS_DEG[0],
            super::MC_SETPOINTS_DEG[1],
            super::MC_TOL * 100.0
        );
        let totals = self.codegen.iter().map(|c| c.total_ms);
        let lo = totals.clone().fold(f64::INFINITY, f64::min);
        let hi = totals.fold(0.0, f64::max);
        let _ = write!(
            s,
            "| code generation (parse → derive → emit) per built-in device | {}–{} ms |",
            sig(lo, 2),
            sig(hi, 2)
        );
        s
    }

    fn md_fusion(&self) -> String {
        let o = &self.naive.cse_ops;
        let calls: Vec<String> = o.calls.iter().map(|(k, v)| format!("{k} ×{v}")).collect();
        format!(
            "Transcendental calls per evaluation of u (closed form): {} → {} ({}); its op count after fusion: `{}`. Run-time divisions without and with the shared reciprocals: {} → {}.",
            o.transcendental + o.fused,
            o.transcendental,
            calls.join(", "),
            o.short(),
            self.naive.divisions_unshared,
            o.divisions
        )
    }

    fn md_integrators(&self) -> String {
        let mut s = String::from(
            "| method | J | rtol | h_max | ms | steps | rejected | rhs evaluations | Jacobians | max \\|θ − θ_ref\\| | max \\|θ − y_d\\| | paper peaks: change from default | paper peaks: error |\n\
             |---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        );
        for r in &self.integrators {
            let label = if r.default {
                format!("{} (default)", method(r.integrator))
            } else {
                method(r.integrator)
            };
            let h_max = if r.h_max.is_finite() {
                format!("{} µs", sig(r.h_max * 1e6, 2))
            } else {
                "none".to_string()
            };
            let _ = writeln!(
                s,
                "| {label} | {} | {:.0e} | {h_max} | {} | {} | {} | {} | {} | {:.1e} | {:.1e} | {:.1e} | {:.1e} |",
                r.jacobian,
                r.rtol,
                sig(r.ms, 2),
                r.steps,
                r.rejected,
                r.rhs_evaluations,
                r.jacobian_evaluations,
                r.max_abs_deviation,
                r.max_abs_error,
                r.paper_peak_change,
                r.paper_grid_peak_error
            );
        }
        let default = self.integrators.iter().find(|r| r.default);
        // At least as accurate as the default on the scan (θ on the grid) and on the paper
        // scenarios' peaks.
        let best = default.and_then(|d| {
            self.integrators
                .iter()
                .filter(|r| {
                    r.max_abs_deviation <= d.max_abs_deviation
                        && r.paper_grid_peak_error <= d.paper_grid_peak_error
                })
                .min_by(|a, b| a.ms.total_cmp(&b.ms))
                .map(|b| (d, b))
        });
        match best {
            Some((d, b)) => {
                let _ = write!(
                    s,
                    "\nThe fastest row at least as accurate as the default on the scan and on the paper peaks: {} at rtol {:.0e}, {} ms, {}× the default's time.",
                    method(b.integrator),
                    b.rtol,
                    sig(b.ms, 2),
                    sig(ratio(b.ms, d.ms), 2)
                );
            }
            None => {
                let _ = write!(s, "\nNo row at the default integrator and tolerance.");
            }
        }
        s
    }

    fn md_codegen(&self) -> String {
        match self.codegen.iter().find(|c| c.device == "rectangular") {
            Some(c) => format!(
                "For the rectangular device {} ms = parse {} + derive {} + tokens {} + formatting {} (inside derive, measured alone: kernel design {} ms, family lowering {} ms).",
                sig(c.total_ms, 2),
                sig(c.parse_ms, 2),
                sig(c.derive_ms, 2),
                sig(c.tokens_ms, 2),
                sig(c.format_ms, 2),
                sig(c.kernel_design_ms, 2),
                sig(c.family_lower_ms, 2)
            ),
            None => "No rectangular device in the code-generation rows.".into(),
        }
    }

    fn md_scaling(&self) -> String {
        let mut s = String::from("| n terms |");
        for (n, _) in &self.scaling {
            let _ = write!(s, " {n} |");
        }
        s.push_str("\n|---|");
        s.push_str(&"---:|".repeat(self.scaling.len()));
        s.push('\n');
        let row = |s: &mut String, label: &str, f: &dyn Fn(&Codegen) -> String| {
            let _ = write!(s, "| {label} |");
            for (_, c) in &self.scaling {
                let _ = write!(s, " {} |", f(c));
            }
            s.push('\n');
        };
        row(&mut s, "derive + emit, ms", &|c| {
            sig(c.derive_ms + c.tokens_ms + c.format_ms, 2)
        });
        row(&mut s, "u ops (arith + transc.)", &|c| {
            c.controller_ops.total().to_string()
        });
        row(&mut s, "γ…γ‴ ops", &|c| {
            c.family_ops.total().to_string()
        });
        let slope =
            |f: &dyn Fn(&Codegen) -> usize| match (self.scaling.first(), self.scaling.last()) {
                (Some((n0, a)), Some((n1, b))) if n1 > n0 => {
                    sig((f(b) as f64 - f(a) as f64) / (n1 - n0) as f64, 2)
                }
                _ => "–".into(),
            };
        let orders: Vec<String> = self
            .orders
            .iter()
            .map(|r| r.closed_ops.total().to_string())
            .collect();
        let series: Vec<usize> = self
            .orders
            .iter()
            .filter_map(|r| r.series_ops.as_ref().map(Ops::total))
            .collect();
        let kd = self.orders.iter().map(|r| r.kernel_design_ms);
        let _ = write!(
            s,
            "\nOps per added term (first to last column): {} in u, {} in the family. With the derivative order the rectangular family has {} ops (closed form, orders 0…{}; series block {}…{}) and its kernel design takes {}–{} ms.",
            slope(&|c| c.controller_ops.total()),
            slope(&|c| c.family_ops.total()),
            orders.join(", "),
            self.orders.last().map_or(0, |r| r.order),
            series.first().map_or("–".into(), usize::to_string),
            series.last().map_or("–".into(), usize::to_string),
            sig(kd.clone().fold(f64::INFINITY, f64::min), 2),
            sig(kd.fold(0.0, f64::max), 2)
        );
        s
    }

    fn md_targets(&self) -> String {
        let interp = ratio(self.u_interpreted_ns, self.u_compiled_ns);
        let nv = &self.naive;
        let (fewer, faster) = match (&nv.naive_ops, nv.naive_interpreted_ns) {
            (Some(o), Some(t)) => (
                sig(ratio(o.total() as f64, nv.cse_ops.total() as f64), 2),
                sig(ratio(t, nv.cse_interpreted_ns), 2),
            ),
            _ => ("–".into(), "–".into()),
        };
        let calls = nv.cse_ops.transcendental;
        let process = self
            .paper_process
            .as_ref()
            .map_or(f64::NAN, |p| p.median_ms);
        format!(
            "Interpreted u within 6× of compiled: {} ({}×). Transcendental calls per evaluation of the rectangular law 3: {} ({}). CSE vs CSE-free: {fewer}× fewer ops, {faster}× faster interpreted. Paper scenarios well under a second: {} ({} ms simulated, {} ms for the whole `mirror paper` process).",
            verdict(interp <= 6.0),
            sig(interp, 2),
            verdict(calls == 3),
            calls,
            verdict(self.paper_compiled_ms < 1e3 && process < 1e3),
            sig(self.paper_compiled_ms, 2),
            sig(process, 2)
        )
    }

    /// A report of the default options' shape with made-up numbers: its blocks are the
    /// format of the performance page's (`tests/readme_bench.rs`). Nothing is measured. Its rows follow
    /// the measuring code: the integrator rows are `scan::unmeasured_rows`, the configurations
    /// `scan::integrator_rows` measures, so a change there changes the performance page's format here
    /// too (and `mod.rs`'s test compares the two renderings).
    pub fn placeholder() -> BenchReport {
        let opts = BenchOptions {
            paper_process: Some("mirror".into()),
            ..BenchOptions::default()
        };
        let ops = |a: usize, t: usize| Ops {
            arithmetic: a,
            transcendental: t,
            calls: vec![("ln_1p".into(), 2), ("sin_cos".into(), 1)],
            fused: 2,
            divisions: 1,
        };
        let cg = |name: &str| Codegen {
            device: name.into(),
            total_ms: 1.0,
            parse_ms: 1.0,
            derive_ms: 1.0,
            kernel_design_ms: 1.0,
            family_lower_ms: 1.0,
            tokens_ms: 1.0,
            format_ms: 1.0,
            module_bytes: 1,
            controller_ops: ops(1, 3),
            controller_series_ops: Some(ops(1, 1)),
            family_ops: ops(1, 1),
        };
        let integrators = super::scan::unmeasured_rows()
            .into_iter()
            .map(|r| IntegratorRow {
                ms: 1.0,
                steps: 1,
                rejected: 1,
                rhs_evaluations: 1,
                jacobian_evaluations: 1,
                max_abs_deviation: 1.0,
                max_abs_error: 1.0,
                paper_peak_change: 1.0,
                paper_grid_peak_error: 1.0,
                ..r
            })
            .collect();
        BenchReport {
            machine: "CPU, 1 logical CPUs".into(),
            date_utc: super::utc_from_unix(0),
            load_average: Some(1.0),
            u_compiled_ns: 1.0,
            u_named_over_literal: 1.0,
            u_compiled_closed_ns: 1.0,
            u_compiled_series_ns: 1.0,
            u_interpreted_ns: 1.0,
            plant_compiled_ns: 1.0,
            naive: Naive {
                cse_ops: ops(1, 3),
                divisions_unshared: 1,
                unfolded_ops_estimate: 1.0,
                naive_ops: Some(ops(1, 1)),
                cse_interpreted_ns: 1.0,
                naive_interpreted_ns: Some(1.0),
                max_rel_diff_u: Some(0.0),
                note: String::new(),
                rust_source: None,
            },
            gamma_family_closed_ns: 1.0,
            gamma_family_series_ns: 1.0,
            gamma_family_interpreted_ns: 1.0,
            sim_scan20ms: SimBench {
                compiled_ms: 1.0,
                interpreted_ms: 1.0,
                steps: 1,
                rejected_steps: 1,
                rhs_evaluations: 1,
                controller_evaluations: 1,
                max_abs_error: 1.0,
                loose_compiled_ms: 1.0,
                loose_steps: 1,
                loose_max_abs_error: 1.0,
            },
            integrators,
            paper_compiled_ms: 1.0,
            paper_interpreted_ms: 1.0,
            codegen: crate::builtin::names().map(cg).collect(),
            scaling: opts.scaling_terms.iter().map(|&n| (n, cg("s"))).collect(),
            orders: (0..=opts.max_order)
                .map(|order| OrderRow {
                    order,
                    closed_ops: ops(1, 1),
                    series_ops: Some(ops(1, 1)),
                    kernel_design_ms: 1.0,
                    lower_ms: 1.0,
                })
                .collect(),
            monte_carlo: Some(MonteCarlo {
                samples: opts.mc_samples,
                threads: 1,
                one_thread_per_s: 1.0,
                all_threads_per_s: 1.0,
            }),
            paper_process: Some(ProcessTiming {
                runs: opts.paper_process_runs,
                median_ms: 1.0,
                min_ms: 1.0,
                max_ms: 1.0,
            }),
            options: opts,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits() {
        assert_eq!(sig(77.4, 2), "77");
        assert_eq!(sig(4.46, 2), "4.5");
        assert_eq!(sig(0.0146, 3), "0.0146");
        assert_eq!(sig(3617.0, 2), "3617");
    }
}
