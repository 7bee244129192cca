//! Reference trajectories from the command line, shared by `simulate` and `robust`.

use clap::{Args, ValueEnum};
use mirror::paper::Scenario;

use super::CliError;

/// The reference kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ScenarioKind {
    /// Sine scan (31) from 0 to A and back each period.
    Scan,
    /// Holds and quintic moves (32) through the set-points (ERRATA 14).
    Setpoint,
}

/// The reference's parameters (used by the kind that needs them).
#[derive(Args, Debug, Clone)]
pub struct ReferenceArgs {
    /// Scan peak-to-peak amplitude A, in degrees.
    #[arg(
        long,
        value_name = "A",
        default_value_t = 2.5,
        allow_negative_numbers = true
    )]
    pub amplitude_deg: f64,
    /// Scan period T, in ms.
    #[arg(long, value_name = "T", default_value_t = 20.0)]
    pub period_ms: f64,
    /// Set-points in degrees, visited in turn starting from 0 (a list that starts with a
    /// negative angle needs `=`: `--setpoints-deg=-0.1,0`).
    #[arg(
        long,
        value_name = "DEG,...",
        value_delimiter = ',',
        default_value = "2.5,0",
        allow_negative_numbers = true
    )]
    pub setpoints_deg: Vec<f64>,
    /// Duration of each set-point move, in ms.
    #[arg(long, value_name = "MS", default_value_t = 5.0)]
    pub move_ms: f64,
    /// Duration of each hold (before, between and after the moves), in ms.
    #[arg(long, value_name = "MS", default_value_t = 2.0)]
    pub hold_ms: f64,
}

/// A finite, positive option value, or a one-line error naming the option.
pub fn positive(name: &str, v: f64) -> Result<f64, CliError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(CliError::input(format!(
            "error: {name} must be finite and > 0, got {v}"
        )))
    }
}

impl ReferenceArgs {
    /// The scenario described by the arguments.
    pub fn scenario(&self, kind: ScenarioKind) -> Result<Scenario, CliError> {
        let args = self;
        let rad = std::f64::consts::PI / 180.0;
        match kind {
            ScenarioKind::Scan => {
                if !args.amplitude_deg.is_finite() {
                    return Err(CliError::input("error: --amplitude-deg must be finite"));
                }
                let period = positive("--period-ms", args.period_ms)? * 1e-3;
                Ok(Scenario::scan(
                    format!("scan_{}ms", args.period_ms),
                    args.amplitude_deg * rad,
                    period,
                    1.0,
                ))
            }
            ScenarioKind::Setpoint => {
                if args.setpoints_deg.is_empty()
                    || args.setpoints_deg.iter().any(|v| !v.is_finite())
                {
                    return Err(CliError::input(
                        "error: --setpoints-deg needs finite angles, e.g. 2.5,0",
                    ));
                }
                mirror::limits::check_count(
                    "--setpoints-deg: the number of set-points",
                    args.setpoints_deg.len(),
                    mirror::limits::MAX_SETPOINTS,
                )
                .map_err(|e| CliError::input(format!("error: {e}")))?;
                let move_time = positive("--move-ms", args.move_ms)? * 1e-3;
                if !(args.hold_ms.is_finite() && args.hold_ms >= 0.0) {
                    return Err(CliError::input(format!(
                        "error: --hold-ms must be finite and ≥ 0, got {}",
                        args.hold_ms
                    )));
                }
                let targets: Vec<f64> = args.setpoints_deg.iter().map(|d| d * rad).collect();
                Scenario::setpoints("setpoint", &targets, move_time, args.hold_ms * 1e-3)
                    .map_err(|e| CliError::input(format!("error: set-point reference: {e}")))
            }
        }
    }
}
