//! Reference trajectories from the command line, shared by `simulate` and `robust`.

use clap::{Args, ValueEnum};
use mirror::paper::Scenario;

use super::CliError;

/// The reference kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ScenarioKind {
    /// Sine scan (31) from 0 to A and back each period.
    Scan,
    /// Holds and degree-9 moves (32) through the set-points (paper-corrections §14).
    Setpoint,
}

/// The reference's parameters (used by the kind that needs them).
#[derive(Args, Debug, Clone)]
pub struct ReferenceArgs {
    /// Scan peak-to-peak amplitude A, in degrees [default: the paper's 2.5° if the device's
    /// θ_max exceeds it, else 90 % of θ_max].
    #[arg(long, value_name = "A", allow_negative_numbers = true)]
    pub amplitude_deg: Option<f64>,
    /// Scan period T, in ms.
    #[arg(long, value_name = "T", default_value_t = 20.0)]
    pub period_ms: f64,
    /// Set-points in degrees, visited in turn starting from 0 (from the first of them when
    /// the range excludes 0, as a one-sided device's does) [default: A,0 with A the default
    /// scan amplitude; without 0 in the range: M,A,M with M its middle] (a list that starts
    /// with a negative angle needs `=`: `--setpoints-deg=-0.1,0`).
    #[arg(
        long,
        value_name = "DEG,...",
        value_delimiter = ',',
        allow_negative_numbers = true
    )]
    pub setpoints_deg: Option<Vec<f64>>,
    /// Duration of each set-point move, in ms.
    #[arg(long, value_name = "MS", default_value_t = 5.0)]
    pub move_ms: f64,
    /// Duration of each hold (before, between and after the moves), in ms.
    #[arg(long, value_name = "MS", default_value_t = 2.0)]
    pub hold_ms: f64,
}

/// A finite, positive option value, or a one-line error naming the option.
pub fn positive(name: &str, v: f64) -> Result<f64, CliError> {
    if !(v.is_finite() && v > 0.0) {
        return Err(CliError::input(format!(
            "error: {name} must be finite and > 0, got {v}"
        )));
    }
    // The spec's rule for every number, on the small side (each option has its own upper
    // limit): below 1e-30 a magnitude is a unit slip, and its reciprocal (a rate, the
    // reference's derivatives) overflows the law's arithmetic.
    if v < 1e-30 {
        return Err(CliError::input(format!(
            "error: {name} {v:e} has an absurd magnitude (accepted: ≥ 1e-30)"
        )));
    }
    Ok(v)
}

/// The paper's scan amplitude and set-point, in degrees.
pub const PAPER_AMPLITUDE_DEG: f64 = 2.5;

/// The default scan amplitude and set-point for a device whose range ends at `theta_max`
/// (rad), in degrees: the paper's 2.5° if θ_max exceeds it, else 90 % of θ_max.
pub fn default_amplitude_deg(theta_max: f64) -> f64 {
    let max_deg = theta_max.to_degrees();
    if PAPER_AMPLITUDE_DEG < max_deg {
        PAPER_AMPLITUDE_DEG
    } else {
        0.9 * max_deg
    }
}

impl ReferenceArgs {
    /// The scenario described by the arguments, for a device with operating range `range`
    /// (rad, shown in messages as `label`): the reference must stay inside the range.
    pub fn scenario(
        &self,
        kind: ScenarioKind,
        range: [f64; 2],
        label: &str,
    ) -> Result<Scenario, CliError> {
        let args = self;
        let rad = std::f64::consts::PI / 180.0;
        let default_deg = default_amplitude_deg(range[1]);
        let inside = |flag: &str, deg: f64| -> Result<(), CliError> {
            let t = deg * rad;
            if t < range[0] || t > range[1] {
                Err(CliError::input(format!(
                    "error: {flag} {deg}° is outside the operating range [{:.4}°, {:.4}°] of {label}",
                    range[0].to_degrees(),
                    range[1].to_degrees()
                )))
            } else {
                Ok(())
            }
        };
        match kind {
            ScenarioKind::Scan => {
                let amplitude = args.amplitude_deg.unwrap_or(default_deg);
                if !amplitude.is_finite() {
                    return Err(CliError::input("error: --amplitude-deg must be finite"));
                }
                // The scan runs from 0 to A and back.
                if range[0] > 0.0 {
                    return Err(CliError::input(format!(
                        "error: the scan runs from θ = 0, outside the operating range [{:.4}°, {:.4}°] of {label} (a range without the flat position, as a one-sided device has: use `--scenario setpoint` with `--setpoints-deg`)",
                        range[0].to_degrees(),
                        range[1].to_degrees()
                    )));
                }
                inside("--amplitude-deg", amplitude)?;
                let period = positive("--period-ms", args.period_ms)? * 1e-3;
                Ok(Scenario::scan(
                    format!("scan_{}ms", args.period_ms),
                    amplitude * rad,
                    period,
                    1.0,
                ))
            }
            ScenarioKind::Setpoint => {
                // A range without θ = 0 (one-sided): from the middle of the range, and the
                // list's first angle is the start.
                let flat = range[0] <= 0.0;
                let mid_deg = 0.5 * (range[0] + range[1]).to_degrees();
                let setpoints = args.setpoints_deg.clone().unwrap_or_else(|| {
                    if flat {
                        vec![default_deg, 0.0]
                    } else {
                        vec![mid_deg, default_deg, mid_deg]
                    }
                });
                if setpoints.is_empty() || setpoints.iter().any(|v| !v.is_finite()) {
                    return Err(CliError::input(
                        "error: --setpoints-deg needs finite angles, e.g. 2.5,0",
                    ));
                }
                mirror::limits::check_count(
                    "--setpoints-deg: the number of set-points",
                    setpoints.len(),
                    mirror::limits::MAX_SETPOINTS,
                )
                .map_err(|e| CliError::input(format!("error: {e}")))?;
                // The degree-9 moves between set-points do not overshoot them.
                for &d in &setpoints {
                    inside("--setpoints-deg", d)?;
                }
                let move_time = positive("--move-ms", args.move_ms)? * 1e-3;
                if !(args.hold_ms.is_finite() && args.hold_ms >= 0.0) {
                    return Err(CliError::input(format!(
                        "error: --hold-ms must be finite and ≥ 0, got {}",
                        args.hold_ms
                    )));
                }
                let mut targets: Vec<f64> = setpoints.iter().map(|d| d * rad).collect();
                let start = if flat || targets.len() < 2 {
                    if flat {
                        0.0
                    } else {
                        targets[0]
                    }
                } else {
                    targets.remove(0)
                };
                Scenario::setpoints_from(
                    "setpoint",
                    start,
                    &targets,
                    move_time,
                    args.hold_ms * 1e-3,
                )
                .map_err(|e| CliError::input(format!("error: set-point reference: {e}")))
            }
        }
    }
}
