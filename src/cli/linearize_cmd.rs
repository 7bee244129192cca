//! `mirror linearize`: the plant, the law and the closed loop linearised at static operating
//! points over the range, with their poles.

use clap::Args;
use mirror::linearize::{linearize, operating_points, Linearization, Margins};
use nalgebra::Complex;
use serde_json::json;

use super::device::load;
use super::{print_json, CliError, DeviceArgs};

/// Arguments of `mirror linearize`.
#[derive(Args, Debug)]
pub struct LinearizeArgs {
    #[command(flatten)]
    device: DeviceArgs,
    /// Number of operating points, evenly over [θ_min, θ_max] (θ = 0 added when in range).
    #[arg(long, value_name = "N", default_value_t = 7)]
    points: usize,
    /// Print the linearisations as JSON (A, B, the closed loop's matrix, the poles, the
    /// margins).
    #[arg(long)]
    pub(super) json: bool,
    /// Write the loop's frequency response at every point as CSV (`theta_rad,omega_rad_s,
    /// magnitude,phase_deg` of L(jω), the loop broken at the plant input).
    #[arg(long, value_name = "FILE.csv")]
    bode: Option<std::path::PathBuf>,
    /// Write the loop's Bode diagram (|L(jω)| and its phase, one curve per point) as SVG.
    #[arg(long, value_name = "FILE.svg")]
    bode_plot: Option<std::path::PathBuf>,
    /// Also predict the lowest sample rate at which the sampled loop is stable at every
    /// point: zero-order hold on u, the law's states advanced by one RK4 step a sample, the
    /// design made for each rate tried (bisected between 1 kHz and 100 MHz).
    #[arg(long)]
    predict_rate: bool,
    /// With --predict-rate: apply each u one sample late (a computation delay of a period).
    #[arg(long, requires = "predict_rate")]
    computation_delay: bool,
}

/// The lowest stable sample rate of the device's sampled loop, from designs made for each
/// rate tried ([`mirror::linearize::predicted_min_rate`]).
fn predict_rate(a: &LinearizeArgs) -> Result<Option<f64>, CliError> {
    let src = super::device::load_source(&a.device)?;
    let label = src.label.clone();
    let derive_at = |rate: f64| -> Result<Vec<Linearization>, String> {
        let mut spec = src.spec.clone();
        spec.controller.sample_rate_hz = Some(rate);
        let design = mirror::codegen::derive(&spec).map_err(|es| {
            es.first()
                .map_or_else(|| "the design fails".to_string(), |e| e.message.clone())
        })?;
        let dev = mirror::codegen::InterpretedDevice::new(&design);
        operating_points(&design, a.points)
            .iter()
            .map(|&(t, v)| linearize(&dev, &dev, t, v))
            .collect()
    };
    mirror::linearize::predicted_min_rate(&derive_at, 1e3, 1e8, a.computation_delay)
        .map_err(|e| CliError::input(format!("{label}: error: {e}")))
}

/// The frequency grid of the margins: 1 to 1e9 rad/s, 40 points a decade.
const GRID: (f64, f64, usize) = (1.0, 1e9, 361);

fn opt(x: Option<f64>, f: impl Fn(f64) -> String) -> String {
    x.map_or("none".to_string(), f)
}

/// The most operating points one run takes.
const MAX_POINTS: usize = 1000;

fn pole(c: &Complex<f64>) -> String {
    if c.im == 0.0 {
        format!("{:.4e}", c.re)
    } else {
        format!("{:.4e}{:+.4e}i", c.re, c.im)
    }
}

/// The poles with a complex pair written once (`re ± im i`).
fn pole_list(p: &[Complex<f64>]) -> String {
    let mut out = Vec::new();
    for c in p {
        if c.im < 0.0 && p.iter().any(|d| d.re == c.re && d.im == -c.im) {
            continue;
        }
        if c.im > 0.0 {
            out.push(format!("{:.4e} ± {:.4e}i", c.re, c.im));
        } else {
            out.push(pole(c));
        }
    }
    out.join(", ")
}

/// Runs `mirror linearize`.
pub fn run(a: &LinearizeArgs) -> Result<i32, CliError> {
    mirror::limits::check_count("--points", a.points, MAX_POINTS)
        .map_err(|e| CliError::input(format!("error: {e}")))?;
    if a.points == 0 {
        return Err(CliError::input("error: --points must be at least 1"));
    }
    super::check_outputs(
        &[
            ("--bode", a.bode.as_deref()),
            ("--bode-plot", a.bode_plot.as_deref()),
        ],
        &a.device.inputs(),
    )?;
    let dev = load(&a.device)?;
    let points = operating_points(&dev.design, a.points);
    if points.is_empty() {
        return Err(CliError::input(format!(
            "{}: error: no angle of the range has a static V_ap at V_B = {} V",
            dev.label, dev.design.params.v_bias
        )));
    }
    let lins: Vec<Linearization> = points
        .iter()
        .map(|&(t, v)| linearize(&dev, &dev, t, v))
        .collect::<Result<_, _>>()
        .map_err(|e| CliError::input(format!("{}: error: {e}", dev.label)))?;
    let predicted = if a.predict_rate {
        Some(predict_rate(a)?)
    } else {
        None
    };
    let margins: Vec<Margins> = lins
        .iter()
        .map(|l| mirror::linearize::margins(l, GRID.0, GRID.1, GRID.2))
        .collect();
    write_bode(a, &dev, &lins, &margins)?;
    if a.json {
        let points: Vec<_> = lins
            .iter()
            .zip(&margins)
            .map(|(l, m)| {
                let mut v = l.to_json();
                v["margins"] = json!({
                    "gain_margin": m.gain_margin,
                    "phase_crossover_rad_s": m.phase_crossover,
                    "phase_margin_deg": m.phase_margin_deg,
                    "gain_crossover_rad_s": m.gain_crossover,
                    "delay_margin_s": m.delay_margin,
                    "peak_sensitivity": m.ms,
                    "peak_complementary_sensitivity": m.mt,
                });
                v
            })
            .collect();
        let mut doc = json!({
            "device": dev.design.spec.name,
            "law": dev.design.law,
            "backend": dev.backend_name(),
            "points": points,
        });
        if let Some(p) = predicted {
            doc["predicted_min_sample_rate_hz"] = json!(p);
            doc["computation_delay"] = json!(a.computation_delay);
        }
        print_json(&doc);
        return Ok(0);
    }
    outln!(
        "{} ({} law, {}): linearised at static points, reference held, ω = 0",
        dev.design.spec.name,
        dev.design.law,
        dev.backend_name()
    );
    outln!("  poles in 1/s; input V_sp, state [θ, ω, V_ap] and the law's internal states");
    for (l, m) in lins.iter().zip(&margins) {
        // Poles within 1e-9 of the largest on the imaginary axis are marginal (an adaptive
        // estimate's integrator), not unstable.
        let big = l
            .closed_loop_poles
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max);
        let marginal = |z: &&Complex<f64>| z.re.abs() <= 1e-9 * big;
        let unstable = l
            .closed_loop_poles
            .iter()
            .filter(|z| z.re > 0.0 && !marginal(z))
            .count();
        let zero = l.closed_loop_poles.iter().filter(marginal).count();
        outln!(
            "  θ* = {:+.4}°  V_ap* = {:.3} V  V_sp* = {:.3} V",
            l.theta.to_degrees(),
            l.vap,
            l.vsp
        );
        outln!("    open loop     {}", pole_list(&l.open_loop_poles));
        outln!(
            "    closed loop   {}{}",
            pole_list(&l.closed_loop_poles),
            match (unstable, zero) {
                (0, 0) => String::new(),
                (0, z) => format!("  ({z} marginal, on the imaginary axis)"),
                (u, 0) => format!("  ({u} UNSTABLE)"),
                (u, z) => format!("  ({u} UNSTABLE, {z} marginal)"),
            }
        );
        outln!(
            "    loop at u     phase margin {} at {}, gain margin {}, delay margin {}, Ms {:.3}, Mt {:.3}",
            opt(m.phase_margin_deg, |p| format!("{p:.1}°")),
            opt(m.gain_crossover, |w| format!("{w:.3e} rad/s")),
            opt(m.gain_margin, |g| format!(
                "×{g:.3e} ({}) at {:.3e} rad/s",
                if g < 1.0 { "the loop gain may fall that far" } else { "the loop gain may grow that far" },
                m.phase_crossover.unwrap_or(f64::NAN)
            )),
            opt(m.delay_margin, |d| format!("{d:.3e} s")),
            m.ms,
            m.mt
        );
    }
    if let Some(p) = predicted {
        let how = if a.computation_delay {
            "zero-order hold, one sample of computation delay"
        } else {
            "zero-order hold"
        };
        match p {
            Some(r) => outln!(
                "  sampled loop    stable at every point from {r:.3e} Hz ({how}, the law's states by one RK4 step a sample)"
            ),
            None => outln!("  sampled loop    unstable at some point up to 1e8 Hz ({how})"),
        }
    }
    Ok(0)
}

/// Writes `--bode` (the loop's frequency response as CSV) and `--bode-plot` (its Bode
/// diagram as SVG), when asked.
fn write_bode(
    a: &LinearizeArgs,
    dev: &super::device::Loaded,
    lins: &[Linearization],
    margins: &[Margins],
) -> Result<(), CliError> {
    if let Some(p) = &a.bode {
        let mut csv = String::from("theta_rad,omega_rad_s,magnitude,phase_deg\n");
        for (l, m) in lins.iter().zip(margins) {
            for (w, v) in &m.response {
                csv.push_str(&format!(
                    "{},{w},{},{}\n",
                    l.theta,
                    v.norm(),
                    v.im.atan2(v.re).to_degrees()
                ));
            }
        }
        super::write_output(p, csv.as_bytes(), &a.device.inputs())?;
    }
    if let Some(p) = &a.bode_plot {
        let title = format!(
            "{} ({} law): loop broken at the plant input",
            dev.design.spec.name, dev.design.law
        );
        let svg = mirror::linearize::bode_svg(&title, lins, margins);
        super::write_output(p, svg.as_bytes(), &a.device.inputs())?;
    }
    Ok(())
}
