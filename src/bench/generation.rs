//! Code generation timings: the phases per device, the synthetic n-term γ, the order table.

use std::fmt::Write as _;
use std::time::Instant;

use mirror_codegen::{derive, module_tokens, parse_spec, Design, ModuleOptions};
use mirror_symbolic::{
    design_kernel, family_program, format_items, parse_str, Block, Graph, LowerOptions, Program,
    Scope, Variant,
};

use super::measure::median;
use super::{Codegen, Ops, OrderRow};

/// The rectangular TOML with `capacitance.gamma` replaced by `gamma` and the name by `name`.
pub(super) fn with_gamma(gamma: &str, name: &str) -> Result<String, String> {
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
pub(super) fn order_table(design: &Design, max: u8, reps: usize) -> Result<Vec<OrderRow>, String> {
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
