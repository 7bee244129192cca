//! The frontier (per rate: the best candidate of each law and observer), the chosen design,
//! as JSON and as a figure.

use mirror_runtime::plot::{figure_svg, Panel};
use serde_json::{json, Value};

use super::evaluate::{Evaluation, Requirement};
use super::{Rejected, Source, TuneSettings};

/// One target rate: every evaluation there, best first.
#[derive(Clone, Debug)]
pub struct FrontierRow {
    /// The sample rate, Hz.
    pub rate_hz: f64,
    /// The evaluated candidates, best first ([`Evaluation::rank`]).
    pub evaluations: Vec<Evaluation>,
    /// Candidates whose design could not be built at this rate, with why.
    pub errors: Vec<Rejected>,
    /// Candidates not tried because their fastest rate is too fast for this rate.
    pub too_fast: usize,
}

impl FrontierRow {
    /// A row from its evaluations (sorted here).
    pub fn new(
        rate_hz: f64,
        mut evaluations: Vec<Evaluation>,
        errors: Vec<Rejected>,
        too_fast: usize,
    ) -> Self {
        evaluations.sort_by(|a, b| a.rank(b));
        FrontierRow {
            rate_hz,
            evaluations,
            errors,
            too_fast,
        }
    }

    /// The best evaluation, if any ran.
    pub fn best(&self) -> Option<&Evaluation> {
        self.evaluations.first()
    }

    /// The best evaluation of each law and observer kind, in order of first appearance.
    pub fn best_per_group(&self) -> Vec<&Evaluation> {
        let mut seen: Vec<String> = Vec::new();
        let mut out = Vec::new();
        for e in &self.evaluations {
            let g = e.candidate.group();
            if !seen.contains(&g) {
                seen.push(g);
                out.push(e);
            }
        }
        out.sort_by_key(|e| e.candidate.group());
        out
    }

    /// Why no candidate meets the requirement here (`None` when one does).
    pub fn why_not(&self, req: &Requirement) -> Option<String> {
        match self.best() {
            Some(b) => b.shortfall(req).map(|s| format!("best candidate: {s}")),
            None if !self.errors.is_empty() => Some(format!(
                "no candidate could be built: {}",
                self.errors[0].why
            )),
            None if self.too_fast == 0 => Some("no candidate to try at this rate".to_string()),
            None => Some(format!(
                "every candidate ({}) is too fast for this rate (fastest rate × period above --max-rate-period)",
                self.too_fast
            )),
        }
    }

    /// The row as JSON.
    pub fn to_json(&self, req: &Requirement) -> Value {
        json!({
            "sample_rate_hz": self.rate_hz,
            "evaluated": self.evaluations.len(),
            "too_fast": self.too_fast,
            "best": self.best().map(Evaluation::to_json),
            "best_per_law": self.best_per_group().iter().map(|e| e.to_json()).collect::<Vec<_>>(),
            "evaluations": self.evaluations.iter().map(Evaluation::to_json).collect::<Vec<_>>(),
            "meets_requirement": self.best().is_some_and(|b| b.meets),
            "why_not": self.why_not(req),
            "errors": self.errors.iter().map(|r| json!({"candidate": r.what, "error": r.why})).collect::<Vec<_>>(),
        })
    }
}

/// The result of a tuning run.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The settings.
    pub settings: TuneSettings,
    /// Candidates in the space (after knob sets the design refused).
    pub candidates: usize,
    /// Knob sets the design refused.
    pub rejected: Vec<Rejected>,
    /// One row per rate, highest rate first.
    pub rows: Vec<FrontierRow>,
    /// The best candidate at the lowest rate that meets the requirement, and its spec text.
    pub chosen: Option<(Evaluation, String)>,
}

impl Outcome {
    /// The outcome of the rows: the chosen design is built from `source`.
    pub fn new(
        source: &Source,
        settings: &TuneSettings,
        candidates: usize,
        rejected: Vec<Rejected>,
        rows: Vec<FrontierRow>,
    ) -> Self {
        let chosen = rows
            .iter()
            .rev()
            .filter_map(|r| r.best().filter(|b| b.meets))
            .next()
            .and_then(|b| {
                let c = &b.candidate;
                let t = source.tables(
                    &c.knobs,
                    c.feedback,
                    c.observer_bandwidth_hz,
                    Some(b.rate_hz),
                );
                source.design(&t).ok().map(|(text, _)| (b.clone(), text))
            });
        Outcome {
            settings: settings.clone(),
            candidates,
            rejected,
            rows,
            chosen,
        }
    }

    /// Why no rate has a design: the reason at the highest rate, where designs are easiest.
    pub fn why_none(&self) -> String {
        self.rows
            .first()
            .and_then(|r| {
                r.why_not(&self.settings.requirement)
                    .map(|w| format!("at {} Hz, {w}", r.rate_hz))
            })
            .unwrap_or_else(|| "no rate was tried".into())
    }

    /// The outcome as JSON (the chosen design with its TOML text).
    pub fn to_json(&self) -> Value {
        let s = &self.settings;
        let req = &s.requirement;
        json!({
            "settings": {
                "robust": s.robust.to_json(),
                "sample_rates_hz": s.rates_hz,
                "require_tracking": req.tracking,
                "max_z1_over_kappa1": req.max_z1_over_kappa1,
                "per_rate": s.per_rate,
                "max_rate_period": s.max_rate_period,
                "laws": s.space.laws,
                "observers": s.space.observers.iter().map(|o| o.map_or("none", |k| k.as_str())).collect::<Vec<_>>(),
                "observer_multiples": s.space.observer_multiples,
                "kappa2_factors": s.space.kappa2_factors,
                "kappa3_factors": s.space.kappa3_factors,
                "sigmas": s.space.sigmas,
                "bandwidths_hz": s.space.bandwidths_hz,
            },
            "candidates": self.candidates,
            "rejected": self.rejected.iter().map(|r| json!({"candidate": r.what, "error": r.why})).collect::<Vec<_>>(),
            "frontier": self.rows.iter().map(|r| r.to_json(req)).collect::<Vec<_>>(),
            "chosen": self.chosen.as_ref().map(|(e, text)| json!({
                "sample_rate_hz": e.rate_hz,
                "evaluation": e.to_json(),
                "toml": text,
            })),
            "why_none": if self.chosen.is_none() { Some(self.why_none()) } else { None },
        })
    }
}

/// The frontier figure: against the sample rate (kHz), per law and observer kind, (a) the
/// fraction of samples that track, (b) the worst |z1|/κ1 (log, the requirement dashed) and
/// (c) the peak |u|.
pub fn frontier_svg(o: &Outcome, title: &str) -> String {
    let mut groups: Vec<String> = Vec::new();
    for r in &o.rows {
        for e in r.best_per_group() {
            let g = e.candidate.group();
            if !groups.contains(&g) {
                groups.push(g);
            }
        }
    }
    let series = |f: &dyn Fn(&Evaluation) -> f64, g: &str| -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = o
            .rows
            .iter()
            .filter_map(|r| {
                r.best_per_group()
                    .into_iter()
                    .find(|e| e.candidate.group() == g)
                    .map(|e| (r.rate_hz / 1e3, f(e)))
            })
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let mut a = Panel::new(
        "(a) fraction of samples that track (|z1| < κ1, θ in range)",
        "sample rate (kHz)",
        "fraction",
    )
    .with_hline(o.settings.requirement.tracking, "required");
    let mut b = Panel::new("(b) worst max |z1|/κ1", "sample rate (kHz)", "|z1|/κ1")
        .log_y()
        .with_hline(o.settings.requirement.max_z1_over_kappa1, "required bound");
    let mut c = Panel::new("(c) peak |u|", "sample rate (kHz)", "|u| (V)");
    for g in &groups {
        a = a.with(g.clone(), series(&|e| e.fraction_tracking_ok, g));
        b = b.with(g.clone(), series(&|e| e.worst_max_z_over_kappa[0], g));
        c = c.with(g.clone(), series(&|e| e.peak_u, g));
    }
    if let Some((e, _)) = &o.chosen {
        a = a.with_point(e.rate_hz / 1e3, e.fraction_tracking_ok, "chosen");
        b = b.with_point(e.rate_hz / 1e3, e.worst_max_z_over_kappa[0], "chosen");
        c = c.with_point(e.rate_hz / 1e3, e.peak_u, "chosen");
    }
    figure_svg(title, &[a, b, c], (3, 1), (900, 1100)).unwrap_or_else(|e| {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"600\" height=\"60\"><text x=\"10\" y=\"30\">plot error: {}</text></svg>\n",
            e.0.replace('&', "&amp;").replace('<', "&lt;")
        )
    })
}
