//! `mirror robust`: the nominal controller against perturbed plants, measurement noise,
//! sampled-data control and an amplifier limit, as a seeded Monte Carlo.

use std::path::PathBuf;

use clap::Args;
use mirror::codegen::derive;
use mirror::robust::{self, Report, Settings, NPARAMS, PARAMS};

use super::device::load_source;
use super::reference::{ReferenceArgs, ScenarioKind};
use super::{print_json, write_output, CliError, DeviceArgs, IntegratorKind};

/// Arguments of `mirror robust`.
#[derive(Args, Debug)]
pub struct RobustArgs {
    #[command(flatten)]
    device: DeviceArgs,
    /// Reference trajectory.
    #[arg(long, value_enum, default_value = "setpoint")]
    scenario: ScenarioKind,
    #[command(flatten)]
    reference: ReferenceArgs,
    /// Number of Monte Carlo samples.
    #[arg(long, value_name = "N", default_value_t = 64)]
    samples: usize,
    /// Seed of the sample draws and of the noise.
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
    /// Relative tolerance on the stiffness k (at fixed J and b).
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
    /// Relative tolerance on Cp.
    #[arg(
        long,
        value_name = "TOL",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    cp_tol: f64,
    /// Relative tolerance on R.
    #[arg(
        long,
        value_name = "TOL",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    r_tol: f64,
    /// Relative tolerance on ζ (through b).
    #[arg(
        long,
        value_name = "TOL",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    zeta_tol: f64,
    /// Relative tolerance on the air gap d (a geometry value; changes γ and C0).
    #[arg(
        long,
        value_name = "TOL",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    d_tol: f64,
    /// Fixed plant factors, the center of the draws: NAME=F with NAME in k, c0, cp, r, zeta, d
    /// (e.g. `--scale r=10,cp=2`).
    #[arg(long, value_name = "NAME=F,...", value_delimiter = ',')]
    scale: Vec<String>,
    /// Measurement noise σ on θ, in rad [default: the spec's `[measurement] noise_theta`, else 0].
    #[arg(long, value_name = "RAD", allow_negative_numbers = true)]
    noise_theta: Option<f64>,
    /// Measurement noise σ on ω, in rad/s [default: the spec's `[measurement] noise_omega`, else 0].
    #[arg(long, value_name = "RAD_S", allow_negative_numbers = true)]
    noise_omega: Option<f64>,
    /// Measurement noise σ on V_ap, in V [default: the spec's `[measurement] noise_vap`, else 0].
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    noise_vap: Option<f64>,
    /// Sampled-data control at this rate (zero-order hold on u); continuous when absent,
    /// except with noise (then 1 MHz).
    #[arg(long, value_name = "F", allow_negative_numbers = true)]
    sample_rate_hz: Option<f64>,
    /// Amplifier limit |V_sp| = |u + V_B| ≤ V_max, in V.
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    vmax: Option<f64>,
    /// Worker threads (default: the available cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// Integrator of the continuous closed loop (sampled runs integrate between samples
    /// with DP45).
    #[arg(long, value_enum, default_value_t = IntegratorKind::default())]
    integrator: IntegratorKind,
    /// Skip the corners of the tolerance box (by default all 2^m of them run before the
    /// random draws, m the number of parameters with a tolerance).
    #[arg(long)]
    no_corners: bool,
    /// Exit 1 unless at least this fraction of the runs (corners and samples) is ok (0 to 1;
    /// 0 never fails).
    #[arg(long, value_name = "FRACTION", default_value_t = 1.0)]
    require_ok: f64,
    /// Print the summary and the per-sample rows as JSON.
    #[arg(long)]
    pub(super) json: bool,
    /// Write the per-sample rows as CSV.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
}

fn scales(list: &[String]) -> Result<[f64; NPARAMS], CliError> {
    let mut s = [1.0; NPARAMS];
    let mut given: [Option<&str>; NPARAMS] = [None; NPARAMS];
    for item in list {
        let bad = || {
            CliError::input(format!(
                "error: --scale expects NAME=F with NAME in {} and F > 0, got `{item}`",
                PARAMS.join(", ")
            ))
        };
        let (name, value) = item.split_once('=').ok_or_else(bad)?;
        let i = PARAMS
            .iter()
            .position(|p| *p == name.trim())
            .ok_or_else(bad)?;
        let v: f64 = value.trim().parse().map_err(|_| bad())?;
        if !(v.is_finite() && v > 0.0) {
            return Err(bad());
        }
        if let Some(first) = given[i] {
            return Err(CliError::input(format!(
                "error: --scale: duplicate key `{}` (`{first}` and `{item}`); give each factor once",
                PARAMS[i]
            )));
        }
        given[i] = Some(item);
        s[i] = v;
    }
    Ok(s)
}

/// The settings described by the arguments (validated).
fn settings(
    a: &RobustArgs,
    range: [f64; 2],
    label: &str,
    spec_noise: [Option<f64>; 3],
) -> Result<Settings, CliError> {
    let mut s = Settings::new(a.reference.scenario(a.scenario, range, label)?, a.samples);
    s.seed = a.seed;
    s.tol = [a.k_tol, a.c0_tol, a.cp_tol, a.r_tol, a.zeta_tol, a.d_tol];
    s.scale = scales(&a.scale)?;
    let flags = [a.noise_theta, a.noise_omega, a.noise_vap];
    s.noise = std::array::from_fn(|i| flags[i].or(spec_noise[i]).unwrap_or(0.0));
    s.sample_rate_hz = a.sample_rate_hz;
    s.vmax = a.vmax;
    s.integrator = a.integrator.get();
    s.corners = !a.no_corners;
    if let Some(t) = a.threads {
        s.threads = t;
    }
    s.validate()
        .map_err(|e| CliError::input(format!("error: {e}")))?;
    Ok(s)
}

/// Refuses a noise σ given by a flag that no sensor of `design` can have (see
/// [`mirror::codegen::plausible::noise_error`]), naming the flag; the spec's own
/// `[measurement]` values were judged with the design.
pub(super) fn noise_plausible(
    design: &mirror::codegen::Design,
    flags: [Option<f64>; 3],
    label: &str,
) -> Result<(), CliError> {
    use mirror::codegen::plausible::{noise_error, NOISE_KEYS};
    let bounds = design.noise_bounds();
    for (i, flag) in flags.into_iter().enumerate() {
        if let Some(e) = noise_error(flag, i, bounds) {
            let name = NOISE_KEYS[i].replace('_', "-");
            return Err(CliError::input(format!("{label}: error: --{name}: {e}")));
        }
    }
    Ok(())
}

/// Runs `mirror robust`.
pub fn run(a: &RobustArgs) -> Result<i32, CliError> {
    if !(a.require_ok.is_finite() && (0.0..=1.0).contains(&a.require_ok)) {
        return Err(CliError::input(format!(
            "error: --require-ok must be a fraction between 0 and 1, got {}",
            a.require_ok
        )));
    }
    super::check_outputs(&[("--csv", a.csv.as_deref())], &a.device.inputs())?;
    let mut src = load_source(&a.device)?;
    let range = [src.spec.operation.theta_min, src.spec.operation.theta_max];
    let mut s = settings(a, range, &src.label, src.spec.measurement.noise)?;
    if s.sample_rate_hz.is_none() {
        s.sample_rate_hz = src.spec.controller.sample_rate_hz;
        s.rate_from_spec = s.sample_rate_hz.is_some();
    }
    // The controller is designed for the rate it runs at (the zero-order-hold correction of
    // the drive), whether the spec, --sample-rate-hz or the noise default sets it.
    super::device::design_for_rate(&mut src, s.effective_rate_hz());
    let design = derive(&src.spec)
        .map_err(|es| CliError::diagnosed(es.iter().map(|e| e.diagnostic(&src.label)).collect()))?;
    // Like every other command, refuse a design whose checks fail: its controller is not
    // the paper's law with its guarantees, so its robustness means nothing.
    let failures = design.failure_errors();
    if !failures.is_empty() {
        return Err(CliError::diagnosed(
            failures.iter().map(|e| e.diagnostic(&src.label)).collect(),
        ));
    }
    noise_plausible(
        &design,
        [a.noise_theta, a.noise_omega, a.noise_vap],
        &src.label,
    )?;
    super::device::print_warnings(&src.label, &design);
    if (s.tol[5] > 0.0 || s.scale[5] != 1.0) && !robust::has_gap(&design.spec) {
        return Err(CliError::input(format!(
            "{}: error: the device has no geometry parameter `d`; --d-tol and --scale d=F need one",
            src.label
        )));
    }
    if s.noisy() && s.sample_rate_hz.is_none() {
        eprintln!(
            "note: measurement noise needs sampled-data control; the controller runs at {} Hz \
             with a zero-order hold on u (set --sample-rate-hz to change)",
            robust::DEFAULT_NOISE_RATE_HZ
        );
    }
    let progress = super::progress_printer("robust runs", super::show_progress(a.json));
    let report =
        robust::run(&design, &s, &progress).map_err(|e| CliError::input(format!("error: {e}")))?;
    if let Some(p) = &a.csv {
        write_output(p, report.to_csv().as_bytes(), &a.device.inputs())?;
    }
    if a.json {
        print_json(&report.to_json());
    } else {
        print_text(&report, &src.label);
    }
    if report.fraction_ok() < a.require_ok {
        return Err(CliError::failed(vec![format!(
            "error: {} of {} runs ok ({} corners, {} samples; fraction {:.4}), below \
             --require-ok {}",
            report.ok_count(),
            report.judged(),
            report.corners.len(),
            report.rows.len(),
            report.fraction_ok(),
            a.require_ok
        )])
        .after_json(a.json));
    }
    Ok(0)
}

fn pct(x: f64) -> String {
    format!("{}%", (x * 1e4).round() / 1e2)
}

fn print_text(r: &Report, label: &str) {
    let s = &r.settings;
    outln!(
        "{} on {label} (nominal controller, interpreted), {} corners and {} samples, seed {}",
        s.scenario.description,
        r.corners.len(),
        s.samples,
        s.seed
    );
    let mut pert = Vec::new();
    for (i, p) in PARAMS.iter().enumerate() {
        if s.tol[i] > 0.0 || s.scale[i] != 1.0 {
            let center = if s.scale[i] != 1.0 {
                format!("×{}", s.scale[i])
            } else {
                String::new()
            };
            pert.push(format!("{p} {center}±{}", pct(s.tol[i])));
        }
    }
    outln!(
        "  plant                {}",
        if pert.is_empty() {
            "nominal".to_string()
        } else {
            pert.join(", ")
        }
    );
    match s.effective_rate_hz() {
        Some(f) => outln!("  control              sampled at {f} Hz (zero-order hold on u)"),
        None => outln!("  control              continuous"),
    }
    if s.noisy() {
        outln!(
            "  noise σ              θ {:e} rad, ω {:e} rad/s, V_ap {:e} V",
            s.noise[0],
            s.noise[1],
            s.noise[2]
        );
    }
    if let Some(v) = s.vmax {
        outln!(
            "  amplifier            |V_sp| ≤ {v} V ({} samples saturated)",
            r.saturated_count()
        );
    }
    let c = &r.center;
    outln!(
        "  center run           {} ({}), max |z_i|/κ_i [{:.3e}, {:.3e}, {:.3e}]",
        if c.ok { "ok" } else { "BROKEN" },
        c.stop_reason,
        c.max_z_over_kappa[0],
        c.max_z_over_kappa[1],
        c.max_z_over_kappa[2]
    );
    if let Some(w) = r.worst_corner() {
        let mask = w.corner.unwrap_or(0);
        outln!(
            "  corners ok           {}/{}; worst {} ({}), max |z_i|/κ_i [{:.3e}, {:.3e}, {:.3e}]",
            r.corners.iter().filter(|c| c.ok).count(),
            r.corners.len(),
            s.corner_label(mask),
            w.stop_reason,
            w.max_z_over_kappa[0],
            w.max_z_over_kappa[1],
            w.max_z_over_kappa[2]
        );
    }
    outln!(
        "  fraction ok          {:.4} ({}/{}, corners and samples)",
        r.fraction_ok(),
        r.ok_count(),
        r.judged()
    );
    outln!(
        "  fraction tracking ok {:.4} (completed, θ in range, |z1| < κ1)",
        r.fraction_tracking_ok()
    );
    let w = r.worst_max_z_over_kappa();
    outln!(
        "  worst max |z_i|/κ_i  [{:.3e}, {:.3e}, {:.3e}]",
        w[0],
        w[1],
        w[2]
    );
    let holds = r.worst_hold_errors();
    if holds.is_empty() {
        match r.worst_steady_state_error() {
            Some(e) => outln!("  worst steady error   {e:.3e} rad (at the end)"),
            None => outln!("  worst steady error   – (no run completed)"),
        }
    } else {
        let list: Vec<String> = holds
            .iter()
            .map(|[y, e]| format!("{}° hold {e:.3e} rad", (y.to_degrees() * 1e4).round() / 1e4))
            .collect();
        outln!(
            "  worst steady errors  {} (mean |θ − y_d| per hold)",
            list.join("; ")
        );
    }
    let reasons: Vec<String> = r
        .stop_reasons()
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    outln!("  stop reasons         {}", reasons.join(", "));
    if let Some(e) = std::iter::once(&r.center)
        .chain(r.all())
        .find_map(|row| row.error.as_ref())
    {
        outln!("  first run error      {e}");
    }
    let viol = r.violations();
    if !viol.is_empty() {
        let v: Vec<String> = viol.iter().map(|(k, n)| format!("{k} {n}")).collect();
        outln!("  broken constraints   {}", v.join(", "));
    }
}
