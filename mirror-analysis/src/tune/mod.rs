//! The design space (beyond the paper): for each target sample rate, the smallest gains of
//! each law that its own synthesis gives for a grid of knobs (the barrier law's κ2, κ3,
//! σ_z1, σ_z2; the baseline's bandwidth), with an observer at a multiple of the law's rate,
//! each verified by the Monte Carlo of [`crate::robust`] against the declared uncertainty and
//! noise, and the frontier: sample rate against tracking, error and peak u.
//!
//! - **Candidates.** Every knob set is written into the spec's text ([`spec_text`]), parsed
//!   and derived like a file the user wrote; a design whose checks fail is dropped with its
//!   reason. Its gains and fastest rate come from that design.
//! - **Per rate.** A candidate whose fastest rate (the law's, or the observer's ω_o) times the
//!   sample period exceeds `max_rate_period` is pruned.
//! - **Screening.** Every other candidate runs one sample of the Monte Carlo (sample 0 of the
//!   full run, with the centre run).
//! - **Verification.** The `per_rate` best screenings per law and observer kind (when every
//!   sample must track: only those whose sample tracked) run the full Monte Carlo of
//!   `robust.samples` samples with the rate declared in the spec, exactly what
//!   `mirror robust` runs on the written file.
//! - **Choice.** The best candidate at the lowest rate that meets the [`Requirement`].

mod evaluate;
mod report;
mod space;
pub mod spec_text;

pub use evaluate::{Candidate, Evaluation, Requirement};
pub use report::{frontier_svg, FrontierRow, Outcome};
pub use space::{Feedback, Knobs, Space, MAX_GRID, TUNABLE_LAWS};
pub use spec_text::{replace_tables, Tables};

use mirror_codegen::{derive, parse_spec, Design, DeviceSpec};

use crate::robust::{self, Settings};

/// The default target sample rates, Hz.
pub const DEFAULT_RATES_HZ: [f64; 5] = [1e6, 5e5, 2e5, 1e5, 5e4];

/// The most candidates one rate tries per law and observer kind.
pub const MAX_PER_RATE: usize = 10_000;

/// The most candidates (knob sets × output feedbacks) one run takes.
pub const MAX_CANDIDATES: usize = 10_000;

/// The most sample rates one run takes.
pub const MAX_RATES: usize = 32;

/// What a tuning run searches and how it verifies.
#[derive(Clone, Debug)]
pub struct TuneSettings {
    /// The Monte Carlo of each candidate (its sample rate is set per target rate).
    pub robust: Settings,
    /// The target sample rates, Hz.
    pub rates_hz: Vec<f64>,
    /// The grids.
    pub space: Space,
    /// What a design must achieve.
    pub requirement: Requirement,
    /// Candidates verified by the full Monte Carlo per rate, law and observer kind.
    pub per_rate: usize,
    /// A candidate whose fastest rate times the sample period exceeds this is not tried.
    pub max_rate_period: f64,
}

impl TuneSettings {
    /// Checks every setting; the message names the option.
    pub fn validate(&self) -> Result<(), String> {
        self.space.validate()?;
        if self.rates_hz.is_empty() {
            return Err("--sample-rate-hz needs at least one rate".into());
        }
        crate::limits::check_count(
            "--sample-rate-hz: the number of rates",
            self.rates_hz.len(),
            MAX_RATES,
        )?;
        for r in &self.rates_hz {
            let mut s = self.robust.clone();
            s.sample_rate_hz = Some(*r);
            s.validate()?;
        }
        self.robust.validate()?;
        let r = &self.requirement;
        if !(r.tracking.is_finite() && (0.0..=1.0).contains(&r.tracking)) {
            return Err(format!(
                "--require-tracking must be a fraction between 0 and 1, got {}",
                r.tracking
            ));
        }
        if !(r.max_z1_over_kappa1.is_finite() && r.max_z1_over_kappa1 > 0.0) {
            return Err(format!(
                "--max-z1 must be finite and > 0, got {}",
                r.max_z1_over_kappa1
            ));
        }
        if self.per_rate == 0 || self.per_rate > MAX_PER_RATE {
            return Err(format!(
                "--per-rate must be between 1 and {MAX_PER_RATE}, got {}",
                self.per_rate
            ));
        }
        if !(self.max_rate_period.is_finite() && self.max_rate_period > 0.0) {
            return Err(format!(
                "--max-rate-period must be finite and > 0, got {}",
                self.max_rate_period
            ));
        }
        Ok(())
    }
}

/// The input: the spec's text (what the written design is made from) and its parse.
#[derive(Clone, Debug)]
pub struct Source {
    /// The TOML text.
    pub text: String,
    /// Its parse.
    pub spec: DeviceSpec,
    /// The sensors' noise σ (θ, ω, V_ap) the designs are verified with, which the written
    /// `[measurement]` declares.
    pub noise: [f64; 3],
}

/// A knob set the design refused, with why.
#[derive(Clone, Debug, PartialEq)]
pub struct Rejected {
    /// The law and knobs in words.
    pub what: String,
    /// The first failed check or error.
    pub why: String,
}

impl Source {
    /// The tables of `knobs` with `feedback` at `rate_hz` (κ1, k from the spec).
    pub fn tables(
        &self,
        knobs: &Knobs,
        feedback: Feedback,
        observer_bandwidth_hz: Option<f64>,
        rate_hz: Option<f64>,
    ) -> Tables {
        Tables {
            knobs: knobs.clone(),
            kappa: self.spec.controller.kappa,
            k: self.spec.controller.k,
            feedback,
            observer_bandwidth_hz,
            sample_rate_hz: rate_hz,
            noise: self.noise,
        }
    }

    /// The spec text with `tables`, its parse and its design (checks passed).
    pub fn design(&self, tables: &Tables) -> Result<(String, Design), String> {
        let text = replace_tables(&self.text, &tables.to_toml());
        let spec = parse_spec(&text).map_err(|es| {
            format!(
                "the written spec does not parse: {}",
                es.first().map_or(String::new(), |e| e.to_string())
            )
        })?;
        if !tables.matches(&spec) {
            return Err("the written spec does not read back as the tuned tables (its [controller], [measurement] or [observer] layout is not one tune can rewrite)".into());
        }
        let design =
            derive(&spec).map_err(|es| es.first().map_or(String::new(), |e| e.message.clone()))?;
        if let Some(e) = design.failure_errors().first() {
            return Err(format!("{} (key `{}`)", e.message, e.key));
        }
        Ok((text, design))
    }
}

/// The observer bandwidth of `multiple` × `loop_rate` (1/s) in Hz, rounded up to 4
/// significant digits (so the written number stays at least that multiple).
pub fn observer_bandwidth_hz(multiple: f64, loop_rate: f64) -> f64 {
    let hz = multiple * loop_rate / std::f64::consts::TAU;
    let scale = 10f64.powi(hz.log10().floor() as i32 - 3);
    (hz / scale).ceil() * scale
}

/// Every candidate of the space: each knob set derived at full state for its gains, then
/// combined with each output feedback; knob sets the design refuses are returned apart.
pub fn candidates(source: &Source, space: &Space) -> (Vec<Candidate>, Vec<Rejected>) {
    let mut out: Vec<Candidate> = Vec::new();
    let mut rejected = Vec::new();
    for knobs in space.knobs(source.spec.controller.kappa) {
        let tables = source.tables(&knobs, Feedback::FullState, None, None);
        let design = match source.design(&tables) {
            Ok((_, d)) => d,
            Err(why) => {
                rejected.push(Rejected {
                    what: format!("{}: {}", knobs.law(), knobs.describe()),
                    why,
                });
                continue;
            }
        };
        let gains = design.gains.c;
        let loop_rate = design.gains.loop_rate;
        // Knob sets with the same gains are one candidate.
        if out.iter().any(|c| {
            c.knobs.law() == knobs.law()
                && c.gains
                    .iter()
                    .zip(gains)
                    .all(|(a, b)| (a - b).abs() <= 1e-12 * b.abs())
        }) {
            continue;
        }
        for feedback in space.feedbacks() {
            let observer_bandwidth_hz = match feedback {
                Feedback::FullState => None,
                Feedback::Observer { multiple, .. } => {
                    Some(observer_bandwidth_hz(multiple, loop_rate))
                }
            };
            out.push(Candidate {
                knobs: knobs.clone(),
                feedback,
                gains,
                loop_rate,
                observer_bandwidth_hz,
            });
        }
    }
    (out, rejected)
}

/// The candidates that fit `rate_hz`: those whose fastest rate times the period is at most
/// `max_rate_period`, fastest first; and how many are too fast.
pub fn feasible(all: &[Candidate], rate_hz: f64, max_rate_period: f64) -> (Vec<Candidate>, usize) {
    let (mut ok, fast): (Vec<Candidate>, Vec<Candidate>) = all
        .iter()
        .cloned()
        .partition(|c| c.fastest_rate() / rate_hz <= max_rate_period);
    ok.sort_by(|a, b| b.fastest_rate().total_cmp(&a.fastest_rate()));
    (ok, fast.len())
}

/// A candidate at a rate, ready to run: its design from the spec text and the Monte Carlo
/// settings with the rate declared.
fn prepare(
    source: &Source,
    candidate: &Candidate,
    rate_hz: f64,
    settings: &TuneSettings,
) -> Result<(Design, Settings), String> {
    let tables = source.tables(
        &candidate.knobs,
        candidate.feedback,
        candidate.observer_bandwidth_hz,
        Some(rate_hz),
    );
    let (_, design) = source.design(&tables)?;
    let mut s: Settings = settings.robust.clone();
    s.sample_rate_hz = Some(rate_hz);
    s.rate_from_spec = true;
    Ok((design, s))
}

/// Stage 1, the screening: one sample of the Monte Carlo (sample 0 of the full run, no
/// corners). With `--samples 1` and no tolerances it is the full run.
pub fn screen(
    source: &Source,
    candidate: &Candidate,
    rate_hz: f64,
    settings: &TuneSettings,
) -> Result<Evaluation, String> {
    let (design, mut s) = prepare(source, candidate, rate_hz, settings)?;
    let full = s.samples == 1 && s.corner_count() == 0;
    s.samples = 1;
    s.corners = false;
    let r = robust::run(&design, &s, &|_, _| {})?;
    let req = &settings.requirement;
    Ok(Evaluation::from_report(
        rate_hz,
        candidate.clone(),
        &r,
        design.params.v_bias,
        req,
        !full,
    ))
}

/// Stage 2, the verification: the full Monte Carlo with every corner of the box, exactly
/// what `mirror robust` runs on the written design.
pub fn verify(
    source: &Source,
    candidate: &Candidate,
    rate_hz: f64,
    settings: &TuneSettings,
) -> Result<Evaluation, String> {
    let (design, s) = prepare(source, candidate, rate_hz, settings)?;
    let r = robust::run(&design, &s, &|_, _| {})?;
    Ok(Evaluation::from_report(
        rate_hz,
        candidate.clone(),
        &r,
        design.params.v_bias,
        &settings.requirement,
        false,
    ))
}

/// Which screened candidates go on to the full Monte Carlo: per law and observer kind, the
/// `per_rate` best screenings (when every sample must track, only screenings that tracked).
fn to_verify(screened: &[Evaluation], settings: &TuneSettings) -> Vec<usize> {
    let mut order: Vec<usize> = (0..screened.len())
        .filter(|&i| screened[i].screened_out)
        .filter(|&i| settings.requirement.tracking < 1.0 || screened[i].fraction_tracking_ok >= 1.0)
        .collect();
    order.sort_by(|&a, &b| screened[a].rank(&screened[b]));
    let mut per_group: Vec<(String, usize)> = Vec::new();
    order
        .into_iter()
        .filter(|&i| {
            let g = screened[i].candidate.group();
            let n = match per_group.iter_mut().find(|(k, _)| *k == g) {
                Some((_, n)) => n,
                None => {
                    per_group.push((g, 0));
                    &mut per_group.last_mut().expect("just pushed").1
                }
            };
            *n += 1;
            *n <= settings.per_rate
        })
        .collect()
}

/// Runs the search, rates from the highest down: at each rate every candidate that fits it
/// is screened, the best `per_rate` per law and observer kind are verified; then the frontier
/// and the chosen design. `progress(done, total)` after each screening and verification
/// (the total counts a verification for every screening that could need one).
pub fn run(
    source: &Source,
    settings: &TuneSettings,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Outcome, String> {
    settings.validate()?;
    let (all, rejected) = candidates(source, &settings.space);
    if let (true, Some(first)) = (all.is_empty(), rejected.first()) {
        return Err(format!(
            "the design refused every knob set of the grids ({} of them); the first, {}: {}",
            rejected.len(),
            first.what,
            first.why
        ));
    }
    if all.len() > MAX_CANDIDATES {
        return Err(format!(
            "the grids give {} candidates, more than the limit of {MAX_CANDIDATES}; use fewer values",
            all.len()
        ));
    }
    let mut rates = settings.rates_hz.clone();
    rates.sort_by(|a, b| b.total_cmp(a));
    rates.dedup();
    let plan: Vec<(f64, Vec<Candidate>, usize)> = rates
        .iter()
        .map(|&r| {
            let (c, fast) = feasible(&all, r, settings.max_rate_period);
            (r, c, fast)
        })
        .collect();
    let verifications = |cands: &[Candidate]| -> usize {
        let mut groups: Vec<String> = cands.iter().map(Candidate::group).collect();
        groups.sort();
        groups.dedup();
        groups
            .iter()
            .map(|g| {
                let n = cands.iter().filter(|c| c.group() == *g).count();
                n.min(settings.per_rate)
            })
            .sum::<usize>()
            * usize::from(settings.robust.samples > 1)
    };
    let total: usize = plan
        .iter()
        .map(|(_, c, _)| c.len() + verifications(c))
        .sum();
    let mut done = 0;
    progress(0, total);
    let mut rows: Vec<FrontierRow> = Vec::new();
    for (rate, cands, too_fast) in plan {
        let mut errors = Vec::new();
        let mut evals = Vec::new();
        for c in &cands {
            match screen(source, c, rate, settings) {
                Ok(e) => evals.push(e),
                Err(e) => errors.push(Rejected {
                    what: c.describe(),
                    why: e,
                }),
            }
            done += 1;
            progress(done, total);
        }
        let picked = to_verify(&evals, settings);
        let planned = verifications(&cands);
        for &i in &picked {
            let c = evals[i].candidate.clone();
            match verify(source, &c, rate, settings) {
                Ok(e) => evals[i] = e,
                Err(e) => errors.push(Rejected {
                    what: c.describe(),
                    why: e,
                }),
            }
            done += 1;
            progress(done, total);
        }
        // Verifications not needed (screenings that did not track) count as done.
        done += planned.saturating_sub(picked.len());
        progress(done, total);
        rows.push(FrontierRow::new(rate, evals, errors, too_fast));
    }
    Ok(Outcome::new(source, settings, all.len(), rejected, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn observer_bandwidth_rounds_up_to_four_digits() {
        let wb = std::f64::consts::TAU * 5000.0;
        assert_eq!(observer_bandwidth_hz(3.0, wb), 15000.0);
        // 3 × 5.779e4 / 2π = 27593.1… → 27600, never below the multiple.
        let hz = observer_bandwidth_hz(3.0, 57790.0);
        assert_eq!(hz, 27600.0);
        assert!(std::f64::consts::TAU * hz >= 3.0 * 57790.0);
    }

    #[test]
    fn the_default_space_has_every_pair() {
        let s = Space::default();
        let k = s.knobs([0.0035, 1.0, 25.0]);
        assert_eq!(k.len(), 5 * 5 * 2 * 2 + 6);
        assert_eq!(s.feedbacks().len(), 3);
        assert!(s.validate().is_ok());
        let mut bad = s.clone();
        bad.sigmas = vec![1.0];
        assert!(bad.validate().unwrap_err().contains("--sigmas"));
    }
}
