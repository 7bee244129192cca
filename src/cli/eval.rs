//! `mirror eval`: γ and its derivatives at given angles.

use clap::Args;
use serde_json::json;

use super::device::load;
use super::{print_json, CliError, DeviceArgs};

/// Arguments of `mirror eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    #[command(flatten)]
    device: DeviceArgs,
    /// Angles θ, in rad (several allowed: `--theta 0 0.01` or `--theta 0,0.01`; a list that
    /// starts with a negative angle needs `=`: `--theta=-0.001,0`).
    #[arg(long, value_name = "RAD", num_args = 1.., value_delimiter = ',', allow_negative_numbers = true, required = true)]
    theta: Vec<f64>,
    /// Print JSON.
    #[arg(long)]
    pub(super) json: bool,
}

/// Runs `mirror eval`.
pub fn run(args: &EvalArgs) -> Result<i32, CliError> {
    if let Some(t) = args.theta.iter().find(|t| !t.is_finite()) {
        return Err(CliError::input(format!(
            "error: --theta must be finite, got {t}"
        )));
    }
    let dev = load(&args.device)?;
    let rows: Vec<(f64, [f64; 4])> = args
        .theta
        .iter()
        .map(|&t| (t, dev.gamma_family(t)))
        .collect();
    // Past a touch angle the model does not exist; never print a NaN (or a JSON null).
    let ch = &dev.design.checks;
    let [lo, hi] = dev.theta_range();
    let range = format!(
        "the operating range is [θ_min, θ_max] = [{lo:.6e}, {hi:.6e}] rad ([{:.4}°, {:.4}°])",
        lo.to_degrees(),
        hi.to_degrees()
    );
    let deg = |x: f64| format!("{x:.6e} rad ({:.4}°)", x.to_degrees());
    let fail = |t: f64, why: String| {
        CliError::input(format!(
            "{}: error: --theta {t:e}: {why}; {range}",
            dev.label
        ))
    };
    for (t, g) in &rows {
        if t.abs() >= std::f64::consts::FRAC_PI_2 {
            return Err(fail(
                *t,
                "a tilt must lie strictly between −π/2 and π/2 rad (±90°)".into(),
            ));
        }
        let touch = match (ch.touch_angle, ch.touch_angle_negative) {
            (Some(a), _) if *t >= a => Some(a),
            (_, Some(a)) if *t <= -a => Some(-a),
            _ => None,
        };
        if let Some(a) = touch {
            return Err(fail(
                *t,
                format!(
                    "θ = {} is at or past the touch angle {}, where γ breaks down",
                    deg(*t),
                    deg(a)
                ),
            ));
        }
        if g.iter().any(|v| !v.is_finite()) {
            return Err(fail(
                *t,
                format!(
                    "γ, γ′, γ″, γ‴ are not all finite at θ = {}, outside the angles where γ is defined",
                    deg(*t)
                ),
            ));
        }
    }
    if args.json {
        let points: Vec<_> = rows
            .iter()
            .map(|(t, g)| {
                json!({"theta": t, "gamma": g[0], "dgamma": g[1], "d2gamma": g[2], "d3gamma": g[3]})
            })
            .collect();
        print_json(&json!({
            "device": dev.design.spec.name,
            "backend": dev.backend_name(),
            "points": points,
        }));
    } else {
        outln!(
            "device {} ({} backend)",
            dev.design.spec.name,
            dev.backend_name()
        );
        outln!(
            "{:>14} {:>24} {:>24} {:>24} {:>24}",
            "θ (rad)",
            "γ",
            "γ′",
            "γ″",
            "γ‴"
        );
        for (t, g) in &rows {
            outln!(
                "{:>14.6e} {:>24.16e} {:>24.16e} {:>24.16e} {:>24.16e}",
                t,
                g[0],
                g[1],
                g[2],
                g[3]
            );
        }
    }
    Ok(0)
}
