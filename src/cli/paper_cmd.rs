//! `mirror paper`: the paper's simulations and figures: Figs. 6–7 (one CSV trace and one
//! SVG per scenario) and Fig. 5 (the bias sweep as CSV and SVG).

use std::path::PathBuf;

use clap::Args;
use mirror::paper;

use super::device::load;
use super::{write_output, CliError, DeviceArgs, IntegratorKind};

/// File name of Fig. 5's data (the bias sweep) in the output folder.
pub const FIG5_CSV: &str = "fig5_bias_sweep.csv";
/// File name of Fig. 5 (dynamic range of u against the bias) in the output folder.
pub const FIG5_SVG: &str = "fig5_dynamic_range.svg";

/// Arguments of `mirror paper`.
#[derive(Args, Debug)]
pub struct PaperArgs {
    #[command(flatten)]
    device: DeviceArgs,
    /// Output folder for the figures (SVG) and their data (CSV): Figs. 6–7 per scenario,
    /// Fig. 5 as fig5_dynamic_range.svg and fig5_bias_sweep.csv.
    #[arg(long, value_name = "DIR", default_value = "out")]
    out: PathBuf,
    /// Integrator of the continuous closed loop.
    #[arg(long, value_enum, default_value_t = IntegratorKind::default())]
    integrator: IntegratorKind,
}

impl Default for PaperArgs {
    fn default() -> Self {
        PaperArgs {
            device: DeviceArgs {
                file: None,
                device: None,
                law: None,
                observer: None,
                observer_bandwidth_hz: None,
            },
            out: PathBuf::from("out"),
            integrator: IntegratorKind::default(),
        }
    }
}

/// Runs `mirror paper`.
pub fn run(args: &PaperArgs) -> Result<i32, CliError> {
    let dev = load(&args.device)?;
    let [lo, hi] = dev.theta_range();
    if !(lo <= 0.0 && 0.0 <= hi) {
        // The paper's scenarios start at rest at the flat position.
        return Err(CliError::input(format!(
            "{}: error: the paper's scenarios start at θ = 0, outside the operating range \
             [{:.4}°, {:.4}°] of the device (a range without the flat position, as a one-sided \
             device has); run `mirror simulate --scenario setpoint --setpoints-deg …` inside the \
             range instead",
            dev.label,
            lo.to_degrees(),
            hi.to_degrees()
        )));
    }
    outln!(
        "device {} ({}, {} backend); pre-charged start, continuous control, {} integrator",
        dev.design.spec.name,
        dev.label,
        dev.backend_name(),
        args.integrator.get().as_str()
    );
    let inputs = args.device.inputs();
    let runs = paper::run_paper(
        &dev,
        &dev.figure_label(),
        dev.theta_range(),
        args.integrator.get(),
        &args.out,
        &inputs,
    )
    .map_err(|e| match e {
        paper::PaperError::Sim(..) => CliError::failed(vec![e.to_string()]),
        _ => CliError::input(e.to_string()),
    })?;
    let a = super::analyze_cmd::analysis(
        &dev,
        &mirror::analyze::BiasSweep::default(),
        super::show_progress(false),
    );
    let fig5_csv = args.out.join(FIG5_CSV);
    let mut csv = Vec::new();
    mirror::analyze::write_csv(&a, &mut csv).expect("writing to a Vec cannot fail");
    write_output(&fig5_csv, &csv, &inputs)?;
    let fig5 = args.out.join(FIG5_SVG);
    write_output(&fig5, mirror::analyze::fig5_svg(&a).as_bytes(), &inputs)?;
    outln!();
    out!("{}", paper::summary_table(&runs));
    outln!();
    if let Some(m) = a.min_dynamic_range() {
        outln!(
            "Fig. 5: smallest dynamic range of u {:.3} V at V_B = {:.1} V (bias sweep {}–{} V)",
            m.u_dynamic_range_v.unwrap_or(f64::NAN),
            m.bias_v,
            a.bias_sweep.first().map_or(f64::NAN, |s| s.bias_v),
            a.bias_sweep.last().map_or(f64::NAN, |s| s.bias_v)
        );
    }
    for r in &runs {
        for f in &r.files {
            outln!("wrote {}", f.display());
        }
    }
    outln!("wrote {}", fig5_csv.display());
    outln!("wrote {}", fig5.display());
    let failed: Vec<String> = runs
        .iter()
        .filter(|r| !r.constraints_held())
        .map(|r| {
            format!(
                "error: scenario {}: constraints not held (stop reason {})",
                r.scenario.name, r.result.stop_reason
            )
        })
        .collect();
    if failed.is_empty() {
        Ok(0)
    } else {
        Err(CliError::failed(failed))
    }
}
