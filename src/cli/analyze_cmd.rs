//! `mirror analyze`: static analyses (pull-in, static curve, Fig. 5 bias sweep).

use std::path::PathBuf;

use clap::Args;
use mirror::analyze::{self, Analysis, BiasSweep, StaticParams};

use super::device::{load, Loaded};
use super::{print_json, write_output, CliError, DeviceArgs};

/// Arguments of `mirror analyze`.
#[derive(Args, Debug)]
pub struct AnalyzeArgs {
    #[command(flatten)]
    device: DeviceArgs,
    /// First bias of the Fig. 5 sweep, in V.
    #[arg(long, value_name = "V", default_value_t = 0.0)]
    bias_from: f64,
    /// Last bias of the sweep, in V.
    #[arg(long, value_name = "V", default_value_t = 300.0)]
    bias_to: f64,
    /// Number of biases in the sweep.
    #[arg(long, value_name = "N", default_value_t = 31)]
    bias_steps: usize,
    /// Print the analysis as JSON.
    #[arg(long)]
    pub(super) json: bool,
    /// Write Fig. 5 (dynamic range of u vs bias) as SVG.
    #[arg(long, value_name = "FILE.svg")]
    plot: Option<PathBuf>,
    /// Write the static voltage–angle curves as SVG.
    #[arg(long, value_name = "FILE.svg")]
    static_plot: Option<PathBuf>,
    /// Write the bias sweep as CSV.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
}

/// The static analyses of a loaded device (compiled or interpreted γ family), with the
/// sweep's progress on stderr when `progress`.
pub fn analysis(dev: &Loaded, sweep: &BiasSweep, progress: bool) -> Analysis {
    let fam = dev.family();
    let st = dev.statics();
    let report = super::progress_printer("bias sweep", progress);
    analyze::analyze_with_progress(
        &*fam,
        &*st,
        &StaticParams::from(&dev.design.params),
        sweep,
        &report,
    )
}

/// Runs `mirror analyze`.
pub fn run(args: &AnalyzeArgs) -> Result<i32, CliError> {
    super::check_outputs(
        &[
            ("--plot", args.plot.as_deref()),
            ("--static-plot", args.static_plot.as_deref()),
            ("--csv", args.csv.as_deref()),
        ],
        &args.device.inputs(),
    )?;
    if !(args.bias_from.is_finite() && args.bias_to.is_finite()) {
        return Err(CliError::input(
            "error: --bias-from/--bias-to must be finite",
        ));
    }
    if args.bias_steps == 0 || args.bias_steps > 100_000 {
        return Err(CliError::input(
            "error: --bias-steps must be between 1 and 100000",
        ));
    }
    let dev = load(&args.device)?;
    let sweep = BiasSweep {
        from: args.bias_from,
        to: args.bias_to,
        steps: args.bias_steps,
    };
    let a = analysis(&dev, &sweep, super::show_progress(args.json));
    if let Some(p) = &args.plot {
        write_output(p, analyze::fig5_svg(&a).as_bytes(), &args.device.inputs())?;
    }
    if let Some(p) = &args.static_plot {
        write_output(
            p,
            analyze::static_curve_svg(&a).as_bytes(),
            &args.device.inputs(),
        )?;
    }
    if let Some(p) = &args.csv {
        let mut buf = Vec::new();
        analyze::write_csv(&a, &mut buf).expect("writing to a Vec cannot fail");
        write_output(p, &buf, &args.device.inputs())?;
    }
    if args.json {
        let mut v = a.to_json();
        v["backend"] = dev.backend_name().into();
        v["device"] = dev.design.spec.name.clone().into();
        print_json(&v);
    } else {
        print_text(&dev, &a);
    }
    Ok(0)
}

fn print_text(dev: &Loaded, a: &Analysis) {
    let o = |x: Option<f64>, unit: &str| x.map_or("none".to_string(), |v| format!("{v:.4} {unit}"));
    outln!(
        "device {} ({}, {} backend); γ as declared, static: ω = 0, V_ap = u + V_B",
        dev.design.spec.name,
        dev.label,
        dev.backend_name()
    );
    match a.pull_in {
        Some(p) => outln!(
            "  pull-in (one electrode, no bias)   {:.4}° at {:.2} V{}",
            p.angle_rad.to_degrees(),
            p.voltage_v,
            p.normalized_angle
                .map_or(String::new(), |n| format!("  ({n:.4} of the touch angle)"))
        ),
        None => outln!("  pull-in (one electrode, no bias)   none before touch"),
    }
    outln!(
        "  touch angle                        {}",
        o(a.touch_angle_rad.map(f64::to_degrees), "°")
    );
    outln!(
        "  k_eff/k at V_B = {} V             {:.6}",
        a.params.v_bias,
        a.k_eff_over_k
    );
    outln!(
        "  critical bias (k_eff = 0)          {}",
        o(a.critical_bias_v, "V")
    );
    if let Some(b) = a.biased_pull_in {
        outln!(
            "  biased pull-in (V_ap held)         {:.4}° at V_ap = {:.2} V",
            b.angle_rad.to_degrees(),
            b.vap_v
        );
    }
    if let Some(m) = a.min_dynamic_range() {
        outln!(
            "  smallest dynamic range of u        {:.3} V at V_B = {:.1} V",
            m.u_dynamic_range_v.unwrap_or(f64::NAN),
            m.bias_v
        );
    }
    outln!(
        "\n  {:>8} {:>10} {:>10} {:>12} {:>10}",
        "V_B (V)",
        "min u",
        "max u",
        "max−min",
        "infeasible"
    );
    if !a.params.bias_electrode {
        outln!(
            "\n  one-sided layout (no fixed electrode): no bias to sweep; V_ap alone holds θ, so \
             no θ ≤ 0 can be held and the static equilibria beyond the pull-in are open-loop unstable"
        );
        return;
    }
    let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.3}"));
    for s in &a.bias_sweep {
        outln!(
            "  {:>8.2} {:>10} {:>10} {:>12} {:>10}",
            s.bias_v,
            f(s.u_min_v),
            f(s.u_max_v),
            f(s.u_dynamic_range_v),
            s.infeasible_count
        );
    }
}
