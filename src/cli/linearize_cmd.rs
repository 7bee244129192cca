//! `mirror linearize`: the plant, the law and the closed loop linearised at static operating
//! points over the range, with their poles.

use clap::Args;
use mirror::linearize::{linearize, operating_points, Linearization};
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
    /// Print the linearisations as JSON (A, B, the closed loop's matrix, the poles).
    #[arg(long)]
    pub(super) json: bool,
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
    if a.json {
        print_json(&json!({
            "device": dev.design.spec.name,
            "law": dev.design.law,
            "backend": dev.backend_name(),
            "points": lins.iter().map(Linearization::to_json).collect::<Vec<_>>(),
        }));
        return Ok(0);
    }
    outln!(
        "{} ({} law, {}): linearised at static points, reference held, ω = 0",
        dev.design.spec.name,
        dev.design.law,
        dev.backend_name()
    );
    outln!("  poles in 1/s; input V_sp, state [θ, ω, V_ap] and the law's internal states");
    for l in &lins {
        let unstable = l.closed_loop_poles.iter().filter(|z| z.re >= 0.0).count();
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
            if unstable > 0 {
                format!("  ({unstable} UNSTABLE)")
            } else {
                String::new()
            }
        );
    }
    Ok(0)
}
