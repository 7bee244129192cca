//! `mirror simulate`: one closed-loop run on a scan or set-point reference.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use mirror::paper::{self, RunOptions, Scenario};
use mirror::runtime::{plot, SimError, SimResult, Start, StopReason};
use serde_json::{json, Value};

use super::device::{design_for_rate, load_from, load_source};
use super::reference::{positive, ReferenceArgs, ScenarioKind};
use super::{print_json, write_output, CliError, DeviceArgs, IntegratorKind};

/// The initial state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum StartKind {
    /// θ = 0, ω = 0, V_ap = V_B.
    Rest,
    /// θ = 0, ω = 0, V_ap = √α2(0), so that z3(0) = 0 (paper-corrections §11).
    Precharge,
}

/// Arguments of `mirror simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    #[command(flatten)]
    device: DeviceArgs,
    /// Reference trajectory.
    #[arg(long, value_enum, default_value = "scan")]
    scenario: ScenarioKind,
    #[command(flatten)]
    reference: ReferenceArgs,
    /// Simulated time, in ms (default: one scan period, or the whole set-point time line).
    #[arg(long, value_name = "D")]
    duration_ms: Option<f64>,
    /// Initial state.
    #[arg(long, value_enum, default_value = "precharge")]
    start: StartKind,
    /// Sampled-data control at this rate (zero-order hold); continuous when absent.
    #[arg(long, value_name = "F")]
    sample_rate_hz: Option<f64>,
    /// Integrator of the continuous closed loop (sampled runs integrate between samples
    /// with DP45).
    #[arg(long, value_enum, default_value_t = IntegratorKind::default())]
    integrator: IntegratorKind,
    /// Trace sample interval, in µs.
    #[arg(long, value_name = "US", default_value_t = 10.0)]
    output_us: f64,
    /// Print the run summary as JSON.
    #[arg(long)]
    pub(super) json: bool,
    /// Write the trace as CSV.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Write the response figure as SVG.
    #[arg(long, value_name = "FILE.svg")]
    plot: Option<PathBuf>,
}

fn range(r: &mirror::runtime::Range) -> [f64; 2] {
    [r.min, r.max]
}

/// The `simulate --json` document.
pub fn result_json(r: &SimResult, gains: [f64; 3], scenario: &Scenario, backend: &str) -> Value {
    let m = &r.metrics;
    json!({
        "scenario": scenario.description,
        "backend": backend,
        "max_abs_z": m.max_abs_z,
        "max_z_over_kappa": m.max_z_over_kappa,
        "kappa": r.kappa,
        "z0": r.z0,
        "z0_inside": r.z0_inside,
        "x0": r.x0,
        "alpha2_0": r.alpha2_0,
        "barrier_violated": m.barrier_violated,
        "first_violation_t": m.first_violation_t,
        "gains": gains,
        "max_tracking_error_rad": m.max_abs_error,
        "rms_tracking_error_rad": m.rms_error,
        "theta_range_rad": range(&m.theta),
        "omega_range_rad_s": range(&m.omega),
        "vap_range_v": range(&m.vap),
        "u_range_v": range(&m.u),
        "steps": m.stats.accepted,
        "rejected_steps": m.stats.rejected,
        "rhs_evaluations": m.stats.rhs_evals,
        "jacobian_evaluations": m.stats.jacobian_evals,
        "controller_evaluations": m.controller_evals,
        "samples": m.samples,
        "t_final": r.t_final,
        "stop_reason": r.stop_reason.as_str(),
    })
}

/// The error for `e`, with the culprit for an infeasible pre-charge: a reference whose
/// derivatives at t = 0 are not finite (a period or move time too short for f64) is bad
/// input; otherwise the bias cannot hold the reference's start.
fn sim_error(e: SimError, sc: &Scenario) -> CliError {
    use mirror::runtime::Reference;
    match e {
        SimError::InvalidOptions(_) => CliError::input(format!("error: {e}")),
        SimError::PrechargeInfeasible { alpha2 } => {
            let r = sc.reference.eval(0.0);
            let flag = match sc.reference {
                mirror::paper::ScenarioReference::Scan(_) => "--period-ms",
                mirror::paper::ScenarioReference::Setpoint(_) => "--move-ms",
            };
            if !alpha2.is_finite() || r.iter().any(|v| !v.is_finite() || v.abs() > 1e300) {
                CliError::input(format!(
                    "error: {e}: the reference ({}) at t = 0 has y_d, ẏ_d, ÿ_d, y_d‴ = \
                     [{:e}, {:e}, {:e}, {:e}], beyond f64 arithmetic; {flag} is far too short \
                     for any mirror",
                    sc.description, r[0], r[1], r[2], r[3]
                ))
            } else {
                CliError::failed(vec![
                    format!("error: {e}"),
                    format!(
                        "  the bias cannot hold the reference's start (y_d, ẏ_d, ÿ_d = [{:e}, \
                         {:e}, {:e}] at t = 0); try `--start rest`, or a longer {flag}",
                        r[0], r[1], r[2]
                    ),
                ])
            }
        }
    }
}

/// Runs `mirror simulate`.
pub fn run(args: &SimulateArgs) -> Result<i32, CliError> {
    super::check_outputs(
        &[
            ("--csv", args.csv.as_deref()),
            ("--plot", args.plot.as_deref()),
        ],
        &args.device.inputs(),
    )?;
    let mut opts = RunOptions::new([0.0, 0.0]);
    opts.integrator = args.integrator.get();
    opts.start = match args.start {
        StartKind::Rest => Start::Rest,
        StartKind::Precharge => Start::Precharge,
    };
    if let Some(f) = args.sample_rate_hz {
        opts.sample_rate_hz = Some(positive("--sample-rate-hz", f)?);
    }
    if let Some(d) = args.duration_ms {
        opts.duration = Some(positive("--duration-ms", d)? * 1e-3);
    }
    if !(args.output_us.is_finite() && args.output_us >= 0.0) {
        return Err(CliError::input("error: --output-us must be finite and ≥ 0"));
    }
    opts.output_interval = args.output_us * 1e-6;
    // The controller is designed for the rate it is sampled at (the drive's zero-order-hold
    // correction), the spec's unless --sample-rate-hz gives another; the run's limits are
    // checked before the design is derived.
    let mut src = load_source(&args.device)?;
    design_for_rate(&mut src, opts.sample_rate_hz);
    opts.theta_range = [src.spec.operation.theta_min, src.spec.operation.theta_max];
    if opts.sample_rate_hz.is_none() {
        // A declared firmware rate makes the run sampled unless --sample-rate-hz says otherwise.
        opts.sample_rate_hz = src.spec.controller.sample_rate_hz;
    }
    let sc = args
        .reference
        .scenario(args.scenario, opts.theta_range, &src.label)?;
    let from = if args.duration_ms.is_some() {
        "--duration-ms"
    } else {
        "the reference (--period-ms, or --setpoints-deg with --move-ms and --hold-ms)"
    };
    let rate_from = if args.sample_rate_hz.is_some() {
        "--sample-rate-hz"
    } else {
        "the spec's `controller.sample_rate_hz` ="
    };
    let limits = || {
        mirror::limits::check_run(
            opts.duration.unwrap_or(sc.duration),
            from,
            Some(opts.output_interval),
            opts.sample_rate_hz.map(|r| (r, rate_from)),
        )
        .map_err(|e| CliError::input(format!("error: {e}")))
    };
    // The options' limits before any work; a rate the spec declares is judged with the
    // design first (an implausible one is reported at its key), then the run's limits.
    let from_flag = args.sample_rate_hz.is_some();
    if from_flag {
        limits()?;
    }
    let dev = load_from(src)?;
    if !from_flag {
        limits()?;
    }

    if let Some(v) = paper::check_initial(&dev, &sc, opts.start, opts.theta_range)
        .map_err(|e| sim_error(e, &sc))?
    {
        for l in v.explain() {
            eprintln!("{l}");
        }
    }
    let (result, trace) = paper::run_scenario(&dev, &sc, &opts).map_err(|e| sim_error(e, &sc))?;
    if let Some(p) = &args.csv {
        write_output(p, trace.to_csv_string().as_bytes(), &args.device.inputs())?;
    }
    if let Some(p) = &args.plot {
        let title = paper::figure_title(&dev.figure_label(), &sc);
        let svg = plot::response_svg(
            &trace,
            &title,
            dev.design.params.kappa,
            paper::stop_marker(&result),
        )
        .map_err(|e| CliError::failed(vec![format!("error: plotting failed: {e}")]))?;
        write_output(p, svg.as_bytes(), &args.device.inputs())?;
    }
    let gains = dev.design.gains.c;
    let control = match (opts.sample_rate_hz, args.sample_rate_hz) {
        (None, _) => "continuous".to_string(),
        (Some(r), Some(_)) => format!("sampled at {r} Hz (--sample-rate-hz), zero-order hold"),
        (Some(r), None) => {
            format!("sampled at {r} Hz ([controller] sample_rate_hz), zero-order hold")
        }
    };
    if args.json {
        let mut v = result_json(&result, gains, &sc, dev.backend_name());
        v["broken_constraints"] = broken_constraints(&result, opts.theta_range).into();
        v["control"] = control.into();
        v["sample_rate_hz"] = opts.sample_rate_hz.into();
        print_json(&v);
    } else {
        print_text(
            &result,
            &sc,
            dev.backend_name(),
            opts.duration.unwrap_or(sc.duration),
        );
        outln!("  control              {control}");
    }
    if result.stop_reason != StopReason::Completed {
        eprintln!(
            "warning: the run stopped early at t = {:.6e} s: {}",
            result.t_final,
            stop_text(&result)
        );
    }
    if let Some(rate) = opts.sample_rate_hz {
        // The fastest rate of the controller: the law's gains, or its observer.
        let d = &dev.design;
        let (c_max, what) = match d.observer {
            Some((_, wo)) if wo > d.gains.loop_rate => (wo, "the observer's ω_o"),
            _ => (d.gains.loop_rate, "the law's fastest rate"),
        };
        if (result.stop_reason != StopReason::Completed || result.metrics.barrier_violated)
            && rate < 2.0 * c_max
        {
            eprintln!(
                "note: sampled-data control at {rate} Hz holds u for 1/F = {:.3e} s, long against the \
                 controller's time scale 1/r = {:.3e} s ({what}, r = {c_max:.3e} 1/s); try \
                 --sample-rate-hz ≥ {:.3e} (2·r) or continuous control (no --sample-rate-hz)",
                1.0 / rate,
                1.0 / c_max,
                2.0 * c_max
            );
        }
    }
    if result.metrics.barrier_violated && result.z0_inside {
        eprintln!(
            "warning: a barrier bound |z_i| < κ_i was violated at t = {:.6e} s",
            result.metrics.first_violation_t.unwrap_or(f64::NAN)
        );
    }
    let broken = broken_constraints(&result, opts.theta_range);
    if broken.is_empty() {
        Ok(0)
    } else {
        Err(CliError::failed(vec![format!(
            "error: the run failed its constraints: {}",
            broken.join("; ")
        )])
        .after_json(args.json))
    }
}

/// Why the run stopped, in words: for a stop at a barrier, which barrier and how close
/// (`barrier z3 reached: |z3|/κ3 = 0.9993`), else the stop reason's name.
pub fn stop_text(r: &SimResult) -> String {
    let last = r.metrics.last_z_over_kappa;
    match r.stop_reason {
        StopReason::BarrierReached => {
            let i = (0..3)
                .max_by(|&a, &b| last[a].total_cmp(&last[b]))
                .unwrap_or(0);
            format!(
                "barrier z{} reached: |z{}|/κ{} = {:.4} when the integrator could not go on",
                i + 1,
                i + 1,
                i + 1,
                last[i]
            )
        }
        other => other.as_str().to_string(),
    }
}

/// The constraints a run broke (empty when it completed with |z_i| < κ_i throughout and θ
/// inside the operating range).
pub fn broken_constraints(r: &SimResult, theta_range: [f64; 2]) -> Vec<String> {
    let m = &r.metrics;
    let mut v = Vec::new();
    if r.stop_reason != StopReason::Completed {
        v.push(format!(
            "stopped early at t = {:.6e} s ({})",
            r.t_final,
            stop_text(r)
        ));
    }
    if m.barrier_violated {
        let which: Vec<String> = (0..3)
            .filter(|&i| m.max_z_over_kappa[i] >= 1.0 || !m.max_z_over_kappa[i].is_finite())
            .map(|i| format!("|z{}|/κ{} = {:.3e}", i + 1, i + 1, m.max_z_over_kappa[i]))
            .collect();
        v.push(format!("barrier violated ({})", which.join(", ")));
    }
    if m.theta.min < theta_range[0] || m.theta.max > theta_range[1] {
        v.push(format!(
            "θ reached [{:.4}°, {:.4}°] outside the operating range [{:.4}°, {:.4}°]",
            m.theta.min.to_degrees(),
            m.theta.max.to_degrees(),
            theta_range[0].to_degrees(),
            theta_range[1].to_degrees()
        ));
    }
    v
}

fn print_text(r: &SimResult, sc: &Scenario, backend: &str, duration: f64) {
    let m = &r.metrics;
    outln!("{} ({backend})", sc.description);
    outln!("  stop reason          {}", r.stop_reason);
    if r.stop_reason != StopReason::Completed {
        outln!(
            "  STOPPED EARLY        at t = {:.4} ms of {:.4} ms: {} (the trace and plot end there)",
            r.t_final * 1e3,
            duration * 1e3,
            stop_text(r)
        );
    }
    outln!(
        "  z(0)                 [{:.4e}, {:.4e}, {:.4e}]  inside barrier: {}",
        r.z0[0],
        r.z0[1],
        r.z0[2],
        r.z0_inside
    );
    outln!(
        "  max |z_i|/κ_i        [{:.4e}, {:.4e}, {:.4e}]  barrier violated: {}",
        m.max_z_over_kappa[0],
        m.max_z_over_kappa[1],
        m.max_z_over_kappa[2],
        m.barrier_violated
    );
    outln!(
        "  tracking error       max {:.4e} rad, rms {:.4e} rad",
        m.max_abs_error,
        m.rms_error
    );
    outln!(
        "  θ range              [{:.6e}, {:.6e}] rad",
        m.theta.min,
        m.theta.max
    );
    outln!(
        "  ω range              [{:.4}, {:.4}] rad/s",
        m.omega.min,
        m.omega.max
    );
    outln!(
        "  V_ap range           [{:.3}, {:.3}] V",
        m.vap.min,
        m.vap.max
    );
    outln!("  u range              [{:.3}, {:.3}] V", m.u.min, m.u.max);
    outln!(
        "  work                 {} steps ({} rejected), {} RHS evaluations, {} Jacobians",
        m.stats.accepted,
        m.stats.rejected,
        m.stats.rhs_evals,
        m.stats.jacobian_evals
    );
}
