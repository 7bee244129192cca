//! The report as JSON and as a text table.

use std::fmt::Write as _;

use serde_json::{json, Value};

use super::{BenchReport, Codegen, IntegratorRow, Ops};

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
            "date_utc": self.date_utc,
            "load_average": self.load_average,
            "method": "median over repetitions of (one pass over a table of varied states) / (table length); inputs through black_box, all outputs summed into a sink",
            "table_states": self.options.table_len,
            "repeats": self.options.repeats,
            "run_repeats": self.options.run_repeats,
            "u_compiled_ns": self.u_compiled_ns,
            "u_named_over_literal": self.u_named_over_literal,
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
            "u_divisions_unshared": nv.divisions_unshared,
            "u_naive_max_rel_diff": nv.max_rel_diff_u,
            "u_naive_note": nv.note,
            "gamma_family_ns": {
                "closed_form": self.gamma_family_closed_ns,
                "series": self.gamma_family_series_ns,
                "interpreted": self.gamma_family_interpreted_ns,
            },
            "integrators_scan20ms": self.integrators.iter().map(IntegratorRow::json).collect::<Vec<_>>(),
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
            "monte_carlo": self.monte_carlo.as_ref().map(|m| json!({
                "samples": m.samples,
                "threads": m.threads,
                "samples_per_s_1_thread": m.one_thread_per_s,
                "samples_per_s_all_threads": m.all_threads_per_s,
            })),
            "paper_process_ms": self.paper_process.as_ref().map(|p| json!({
                "runs": p.runs,
                "median": p.median_ms,
                "min": p.min_ms,
                "max": p.max_ms,
            })),
        })
    }

    /// The report as a readable table.
    #[expect(
        clippy::too_many_lines,
        reason = "over the 150-line rule; to be split along its seams"
    )]
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        let nv = &self.naive;
        let _ = writeln!(
            s,
            "mirror bench: rectangular device on {}, {} UTC ({} states, medians of up to {} passes)",
            self.machine, self.date_utc, self.options.table_len, self.options.repeats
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
            "compiled u, named consts / literals: {:.3}×",
            self.u_named_over_literal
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
            "integrators on the 20 ms scan (compiled right-hand side; J: RODAS's Jacobian, exact from the compiled module's derivative functions or fd; max |dθ| = max |θ − θ_ref| on the 10 µs grid, θ_ref: DP45 at rtol 1e-12; peaks Δ: the four paper scenarios' largest relative change of a reported peak of θ, ω, V_ap or u from the default's (*); peak err: their peaks on the output grid against DP45 at rtol 1e-12):"
        );
        let _ = writeln!(
            s,
            "  {:<7} {:<5} {:>7} {:>7} {:>8} {:>7} {:>5} {:>8} {:>6} {:>10} {:>10} {:>9} {:>11}",
            "method",
            "J",
            "rtol",
            "h_max",
            "ms",
            "steps",
            "rej.",
            "rhs",
            "Jac.",
            "max |dθ|",
            "max |e|",
            "peaks Δ",
            "peak err"
        );
        for r in &self.integrators {
            let h_max = if r.h_max.is_finite() {
                format!("{:.0e}", r.h_max)
            } else {
                "none".to_string()
            };
            let _ = writeln!(
                s,
                "  {:<7} {:<5} {:>7.0e} {:>7} {:>8.2} {:>7} {:>5} {:>8} {:>6} {:>10.2e} {:>10.2e} {:>9.1e} {:>11.1e}",
                format!("{}{}", r.integrator, if r.default { "*" } else { "" }),
                r.jacobian,
                r.rtol,
                h_max,
                r.ms,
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
        let _ = writeln!(
            s,
            "four paper scenarios (simulation only): compiled {:.2} ms, interpreted {:.2} ms",
            self.paper_compiled_ms, self.paper_interpreted_ms
        );
        if let Some(p) = &self.paper_process {
            let _ = writeln!(
                s,
                "mirror paper, whole process: median {:.1} ms (min {:.1}, max {:.1}) over {} runs after a warm-up",
                p.median_ms, p.min_ms, p.max_ms, p.runs
            );
        }
        if let Some(m) = &self.monte_carlo {
            let _ = writeln!(
                s,
                "robust Monte Carlo ({} samples): {:.2} samples/s on 1 thread, {:.2} on {} threads",
                m.samples, m.one_thread_per_s, m.all_threads_per_s, m.threads
            );
        }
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

impl IntegratorRow {
    /// The row as JSON (`mirror bench --json`'s `integrators_scan20ms`).
    fn json(&self) -> Value {
        let r = self;
        json!({
            "integrator": r.integrator,
            "jacobian": r.jacobian,
            "default": r.default,
            "rtol": r.rtol,
            "h_max_s": if r.h_max.is_finite() { json!(r.h_max) } else { json!(null) },
            "ms": r.ms,
            "steps": r.steps,
            "rejected_steps": r.rejected,
            "rhs_evaluations": r.rhs_evaluations,
            "jacobian_evaluations": r.jacobian_evaluations,
            "max_abs_deviation_rad": r.max_abs_deviation,
            "max_abs_error_rad": r.max_abs_error,
            "paper_peak_change_rel": r.paper_peak_change,
            "paper_grid_peak_error_rel": r.paper_grid_peak_error,
        })
    }
}
