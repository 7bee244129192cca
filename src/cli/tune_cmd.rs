//! `mirror tune`: the design space. For each target sample rate, the smallest gains of each
//! law's synthesis over a grid of knobs, with an observer, verified by Monte Carlo; prints the
//! frontier and writes the chosen design as a spec `check` accepts.

use std::path::PathBuf;

use clap::Args;
use mirror::codegen::spec::{read_spec_file, ObserverKind};
use mirror::robust::Settings;
use mirror::tune::{self, Outcome, Requirement, Space, TuneSettings, TUNABLE_LAWS};

use super::device::load_source;
use super::reference::{ReferenceArgs, ScenarioKind};
use super::{check_outputs, print_json, write_output, CliError, DeviceArgs};

/// Arguments of `mirror tune`.
#[derive(Args, Debug)]
pub struct TuneArgs {
    /// Device spec (TOML); without it the built-in device is used.
    #[arg(value_name = "DEVICE.toml")]
    file: Option<PathBuf>,
    /// Built-in device name (rectangular, parallel_plate, partial_electrode).
    #[arg(long, value_name = "NAME", conflicts_with = "file")]
    device: Option<String>,
    /// Target sample rates, Hz.
    #[arg(long, value_name = "HZ,...", value_delimiter = ',', default_values_t = tune::DEFAULT_RATES_HZ)]
    sample_rate_hz: Vec<f64>,
    /// Laws to search (barrier_backstepping, flatness_feedback).
    #[arg(long, value_name = "LAW,...", value_delimiter = ',', default_values_t = TUNABLE_LAWS.map(String::from))]
    law: Vec<String>,
    /// Output feedback: observer kinds (high_gain, extended_state) or none (ω measured).
    #[arg(long, value_name = "KIND,...", value_delimiter = ',', default_values_t = vec!["extended_state".to_string()])]
    observer: Vec<String>,
    /// Observer bandwidths as multiples of the law's fastest rate (`check` asks for ≥ 3).
    #[arg(long, value_name = "M,...", value_delimiter = ',', default_values_t = Space::default().observer_multiples)]
    observer_multiples: Vec<f64>,
    /// barrier_backstepping: factors on the spec's κ2.
    #[arg(long, value_name = "F,...", value_delimiter = ',', default_values_t = Space::default().kappa2_factors)]
    kappa2_factors: Vec<f64>,
    /// barrier_backstepping: factors on the spec's κ3.
    #[arg(long, value_name = "F,...", value_delimiter = ',', default_values_t = Space::default().kappa3_factors)]
    kappa3_factors: Vec<f64>,
    /// barrier_backstepping: values of σ_z1 and σ_z2 (every pair), each in (0, 1).
    #[arg(long, value_name = "S,...", value_delimiter = ',', default_values_t = Space::default().sigmas)]
    sigmas: Vec<f64>,
    /// flatness_feedback: bandwidths, Hz.
    #[arg(long, value_name = "HZ,...", value_delimiter = ',', default_values_t = Space::default().bandwidths_hz)]
    bandwidths_hz: Vec<f64>,
    /// Candidates verified by the full Monte Carlo per rate, law and observer kind (the best of
    /// the screenings; every candidate that fits the rate is screened with one sample).
    #[arg(long, value_name = "N", default_value_t = 4)]
    per_rate: usize,
    /// Skip candidates whose fastest rate (law or observer ω_o) × the period exceeds this.
    #[arg(
        long,
        value_name = "X",
        default_value_t = 1.0,
        allow_negative_numbers = true
    )]
    max_rate_period: f64,
    /// Reference trajectory of the verification.
    #[arg(long, value_enum, default_value = "setpoint")]
    scenario: ScenarioKind,
    #[command(flatten)]
    reference: ReferenceArgs,
    /// Monte Carlo samples per candidate.
    #[arg(long, value_name = "N", default_value_t = 16)]
    samples: usize,
    /// Seed of the sample draws and of the noise.
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
    /// Relative tolerance on the stiffness k.
    #[arg(
        long,
        value_name = "TOL",
        default_value_t = 0.1,
        allow_negative_numbers = true
    )]
    k_tol: f64,
    /// Relative tolerance on C0.
    #[arg(
        long,
        value_name = "TOL",
        default_value_t = 0.1,
        allow_negative_numbers = true
    )]
    c0_tol: f64,
    /// Measurement noise σ on θ, in rad [default: the spec's `[measurement] noise_theta`, else
    /// 1e-7].
    #[arg(long, value_name = "RAD", allow_negative_numbers = true)]
    noise_theta: Option<f64>,
    /// Measurement noise σ on V_ap, in V [default: the spec's `[measurement] noise_vap`, else
    /// 0.01].
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    noise_vap: Option<f64>,
    /// Worker threads of each Monte Carlo (default: the available cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// A design must track in at least this fraction of the samples (0 to 1).
    #[arg(
        long,
        value_name = "FRACTION",
        default_value_t = 1.0,
        allow_negative_numbers = true
    )]
    require_tracking: f64,
    /// ... with the worst max |z1|/κ1 at most this.
    #[arg(
        long,
        value_name = "X",
        default_value_t = 0.5,
        allow_negative_numbers = true
    )]
    max_z1: f64,
    /// Print the frontier and the chosen design as JSON.
    #[arg(long)]
    pub(super) json: bool,
    /// Write the frontier figure (SVG).
    #[arg(long, value_name = "FILE.svg")]
    plot: Option<PathBuf>,
    /// Write the chosen design (the input spec with [controller], [measurement] and
    /// [observer] replaced) as TOML.
    #[arg(long, value_name = "FILE.toml")]
    out: Option<PathBuf>,
}

fn observers(list: &[String]) -> Result<Vec<Option<ObserverKind>>, CliError> {
    list.iter()
        .map(|n| {
            let n = n.trim();
            if n == "none" {
                return Ok(None);
            }
            ObserverKind::ALL
                .iter()
                .find(|(name, _)| *name == n)
                .map(|(_, k)| Some(*k))
                .ok_or_else(|| {
                    CliError::input(format!(
                        "error: unknown observer kind `{n}` for --observer (kinds: high_gain, extended_state, none)"
                    ))
                })
        })
        .collect()
}

fn laws(list: &[String]) -> Result<Vec<&'static str>, CliError> {
    list.iter()
        .map(|n| {
            let n = n.trim();
            TUNABLE_LAWS.iter().copied().find(|l| *l == n).ok_or_else(|| {
                CliError::input(format!(
                    "error: --law `{n}`: tune searches the knobs of {} (`mirror laws` lists the laws)",
                    TUNABLE_LAWS.join(", ")
                ))
            })
        })
        .collect()
}

/// The sensors' noise σ (θ in rad, ω, V_ap in V) tune designs for when neither a flag nor the
/// spec's `[measurement]` gives it: the firmware targets of the output-feedback work. ω's is
/// always 0 (tune compares full state and observers under the same sensors, θ and V_ap).
const DEFAULT_NOISE: [f64; 3] = [1e-7, 0.0, 0.01];

/// The settings described by the arguments (validated).
fn settings(
    a: &TuneArgs,
    range: [f64; 2],
    label: &str,
    spec_noise: [Option<f64>; 3],
) -> Result<TuneSettings, CliError> {
    let mut robust = Settings::new(a.reference.scenario(a.scenario, range, label)?, a.samples);
    robust.seed = a.seed;
    robust.tol[0] = a.k_tol;
    robust.tol[1] = a.c0_tol;
    robust.noise = [
        a.noise_theta.or(spec_noise[0]).unwrap_or(DEFAULT_NOISE[0]),
        0.0,
        a.noise_vap.or(spec_noise[2]).unwrap_or(DEFAULT_NOISE[2]),
    ];
    if let Some(t) = a.threads {
        robust.threads = t;
    }
    let space = Space {
        laws: laws(&a.law)?,
        kappa2_factors: a.kappa2_factors.clone(),
        kappa3_factors: a.kappa3_factors.clone(),
        sigmas: a.sigmas.clone(),
        bandwidths_hz: a.bandwidths_hz.clone(),
        observers: observers(&a.observer)?,
        observer_multiples: a.observer_multiples.clone(),
    };
    let s = TuneSettings {
        robust,
        rates_hz: a.sample_rate_hz.clone(),
        space,
        requirement: Requirement {
            tracking: a.require_tracking,
            max_z1_over_kappa1: a.max_z1,
        },
        per_rate: a.per_rate,
        max_rate_period: a.max_rate_period,
    };
    s.validate()
        .map_err(|e| CliError::input(format!("error: {e}")))?;
    Ok(s)
}

/// Runs `mirror tune`.
pub fn run(a: &TuneArgs) -> Result<i32, CliError> {
    let dev = DeviceArgs {
        file: a.file.clone(),
        device: a.device.clone(),
        law: None,
        observer: None,
        observer_bandwidth_hz: None,
    };
    let inputs = dev.inputs();
    check_outputs(
        &[("--plot", a.plot.as_deref()), ("--out", a.out.as_deref())],
        &inputs,
    )?;
    let src = load_source(&dev)?;
    let text = match (&a.file, src.builtin) {
        (Some(p), _) => read_spec_file(p).map_err(|e| {
            CliError::input(format!(
                "{}: error: cannot read device spec: {e}",
                p.display()
            ))
        })?,
        (None, Some(name)) => mirror::builtin::source(name)
            .ok_or_else(|| CliError::input(format!("error: no source for built-in `{name}`")))?
            .to_string(),
        (None, None) => return Err(CliError::input("error: no device")),
    };
    // Like every other command, refuse a spec whose own design fails its checks: the search
    // keeps its plant, range and κ1, so a broken device is bad input, not a search result.
    let base = mirror::codegen::derive(&src.spec)
        .map_err(|es| CliError::diagnosed(es.iter().map(|e| e.diagnostic(&src.label)).collect()))?;
    let failures = base.failure_errors();
    if !failures.is_empty() {
        return Err(CliError::diagnosed(
            failures.iter().map(|e| e.diagnostic(&src.label)).collect(),
        ));
    }
    super::device::print_warnings(&src.label, &base);
    let range = [src.spec.operation.theta_min, src.spec.operation.theta_max];
    let s = settings(a, range, &src.label, src.spec.measurement.noise)?;
    super::robust_cmd::noise_plausible(&base, [a.noise_theta, None, a.noise_vap], &src.label)?;
    let source = tune::Source {
        text,
        spec: src.spec,
        noise: s.robust.noise,
    };
    let progress = super::progress_printer("tune candidates", super::show_progress(a.json));
    let outcome =
        tune::run(&source, &s, &progress).map_err(|e| CliError::input(format!("error: {e}")))?;
    if let Some(p) = &a.plot {
        let title = format!(
            "mirror tune: {} ({})",
            source.spec.name, s.robust.scenario.description
        );
        write_output(p, tune::frontier_svg(&outcome, &title).as_bytes(), &inputs)?;
    }
    if let (Some(p), Some((_, text))) = (&a.out, &outcome.chosen) {
        write_output(p, text.as_bytes(), &inputs)?;
    }
    if a.json {
        print_json(&outcome.to_json());
    } else {
        print_text(&outcome, &src.label, a);
    }
    if outcome.chosen.is_none() {
        return Err(CliError::failed(vec![format!(
            "error: no candidate meets tracking ok ≥ {} with |z1|/κ1 ≤ {} at any rate; {}",
            s.requirement.tracking,
            s.requirement.max_z1_over_kappa1,
            outcome.why_none()
        )])
        .after_json(a.json));
    }
    Ok(0)
}

/// `mirror robust` arguments that reproduce a row on the written design (whose
/// `[measurement]` carries the noise, so robust adds it by default).
fn robust_command(a: &TuneArgs, out: &std::path::Path) -> String {
    let mut c = format!(
        "mirror robust {} --samples {} --seed {} --k-tol {} --c0-tol {}",
        out.display(),
        a.samples,
        a.seed,
        a.k_tol,
        a.c0_tol,
    );
    if a.scenario == ScenarioKind::Scan {
        c.push_str(&format!(
            " --scenario scan --period-ms {}",
            a.reference.period_ms
        ));
        if let Some(amp) = a.reference.amplitude_deg {
            c.push_str(&format!(" --amplitude-deg {amp}"));
        }
    } else if let Some(sp) = &a.reference.setpoints_deg {
        let l: Vec<String> = sp.iter().map(|v| v.to_string()).collect();
        c.push_str(&format!(" --setpoints-deg={}", l.join(",")));
    }
    c
}

fn print_text(o: &Outcome, label: &str, a: &TuneArgs) {
    let s = &o.settings;
    let r = &s.robust;
    outln!(
        "{} on {label}, {} samples per candidate, seed {}",
        r.scenario.description,
        r.samples,
        r.seed
    );
    outln!(
        "  uncertainty          k ±{}%, C0 ±{}%; noise σ θ {:e} rad, V_ap {:e} V",
        r.tol[0] * 100.0,
        r.tol[1] * 100.0,
        r.noise[0],
        r.noise[2]
    );
    outln!(
        "  requirement          tracking ok ≥ {}, worst |z1|/κ1 ≤ {}",
        s.requirement.tracking,
        s.requirement.max_z1_over_kappa1
    );
    outln!(
        "  candidates           {} ({} knob sets refused by the design)",
        o.candidates,
        o.rejected.len()
    );
    outln!();
    outln!(
        "{:>10}  {:<36} {:>8} {:>6} {:>10} {:>10} {:>9}  candidate",
        "rate Hz",
        "law + observer",
        "track ok",
        "ok",
        "|z1|/κ1",
        "|θ−y_d|",
        "peak |u|"
    );
    for row in &o.rows {
        let best = row.best();
        let groups = row.best_per_group();
        if groups.is_empty() {
            outln!(
                "{:>10}  {}",
                row.rate_hz,
                row.why_not(&s.requirement).unwrap_or_default()
            );
        }
        for e in groups {
            let mark = if best.is_some_and(|b| std::ptr::eq(b, e)) && e.meets {
                "*"
            } else if e.meets {
                "+"
            } else {
                " "
            };
            outln!(
                "{:>10}{mark} {:<36} {:>8.3} {:>6.3} {:>10.3e} {:>10.3e} {:>9.1}  {}{}",
                row.rate_hz,
                e.candidate.group(),
                e.fraction_tracking_ok,
                e.fraction_ok,
                e.worst_max_z_over_kappa[0],
                e.worst_max_abs_error,
                e.peak_u,
                e.candidate.describe(),
                if e.screened_out {
                    " (screening sample only)"
                } else {
                    ""
                }
            );
        }
    }
    outln!("  (* the best at a rate meeting the requirement, + also meets it)");
    match &o.chosen {
        Some((e, _)) => {
            outln!();
            outln!("chosen: {} Hz, {}", e.rate_hz, e.candidate.describe());
            if let Some(p) = &a.out {
                outln!(
                    "wrote {}; reproduce with: {}",
                    p.display(),
                    robust_command(a, p)
                );
            }
        }
        None => {
            outln!();
            outln!("no design meets the requirement: {}", o.why_none());
        }
    }
}
