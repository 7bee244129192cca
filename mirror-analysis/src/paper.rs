//! The paper's simulations: the scans of Fig. 6 and the set-point moves of Fig. 7
//! (paper-corrections §14 time line), their run options, a runner that writes the traces and figures,
//! and the summary table.
//!
//! Everything here is generic over the device (`Plant + Controller`), so the same scenarios
//! run on a compiled built-in device or on an interpreted TOML design.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use mirror_codegen::write::{write_atomic, WriteError};
use mirror_runtime::plot;
use mirror_runtime::reference::{DEFAULT_HOLD, DEFAULT_MOVE};
use mirror_runtime::trace::Trace;
use mirror_runtime::{
    initial_loop, inside_barrier, simulate_loop, Dp45Options, Integrator, LoopController, Mode,
    Plant, Reference, SampledMethod, Scan, Setpoint, SetpointError, SimError, SimOptions,
    SimResult, Start,
};

/// Capacity (segments) of a scenario's set-point reference: up to 31 targets.
pub const SETPOINT_CAPACITY: usize = 64;

/// Scan amplitude of Fig. 6 (peak to peak), in rad (2.5°).
pub const PAPER_SCAN_AMPLITUDE: f64 = 2.5 * std::f64::consts::PI / 180.0;

/// Default observer sample interval of the paper runs and of `mirror simulate`, in s (10 µs).
pub const DEFAULT_OUTPUT_INTERVAL: f64 = 1e-5;

/// The reference of a scenario: a sine scan (31) or holds and degree-9 moves (32).
#[derive(Clone, Debug, PartialEq)]
pub enum ScenarioReference {
    /// The sine scan (31).
    Scan(Scan),
    /// Holds and degree-9 moves (32).
    Setpoint(Box<Setpoint<SETPOINT_CAPACITY>>),
}

impl Reference for ScenarioReference {
    fn eval(&self, t: f64) -> [f64; 4] {
        match self {
            ScenarioReference::Scan(s) => s.eval(t),
            ScenarioReference::Setpoint(s) => s.eval(t),
        }
    }
}

/// A named closed-loop scenario: a reference and how long to run it.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Short identifier, also the file stem of its outputs (e.g. `fig6_scan_20ms`).
    pub name: String,
    /// Human-readable description.
    pub description: String,
    /// The reference trajectory.
    pub reference: ScenarioReference,
    /// Simulated time, in s.
    pub duration: f64,
}

impl Scenario {
    /// A sine scan of peak-to-peak `amplitude` (rad) and `period` (s), run for `periods` periods.
    pub fn scan(name: impl Into<String>, amplitude: f64, period: f64, periods: f64) -> Self {
        Scenario {
            name: name.into(),
            description: format!(
                "scan A = {:.3}°, T = {} ms, {} period(s)",
                amplitude.to_degrees(),
                period * 1e3,
                periods
            ),
            reference: ScenarioReference::Scan(Scan::new(amplitude, period)),
            duration: period * periods,
        }
    }

    /// Set-points (paper-corrections §14): from 0 hold `hold`, then for each target a degree-9 move of
    /// `move_time` and a hold of `hold` (all in s, targets in rad).
    pub fn setpoints(
        name: impl Into<String>,
        targets: &[f64],
        move_time: f64,
        hold: f64,
    ) -> Result<Self, SetpointError> {
        Self::setpoints_from(name, 0.0, targets, move_time, hold)
    }

    /// Set-points as [`Scenario::setpoints`], from `start` (rad) instead of 0: for a device
    /// whose range excludes θ = 0 (one-sided).
    pub fn setpoints_from(
        name: impl Into<String>,
        start: f64,
        targets: &[f64],
        move_time: f64,
        hold: f64,
    ) -> Result<Self, SetpointError> {
        let moves = vec![move_time; targets.len()];
        let holds = vec![hold; targets.len() + 1];
        let sp = Setpoint::<SETPOINT_CAPACITY>::from_parts(start, targets, &moves, &holds)?;
        let list: Vec<String> = targets
            .iter()
            .map(|t| format!("{}°", round_deg(*t)))
            .collect();
        Ok(Scenario {
            name: name.into(),
            description: format!(
                "set-points {}° → {} ({} ms moves, {} ms holds)",
                round_deg(start),
                list.join(" → "),
                move_time * 1e3,
                hold * 1e3
            ),
            duration: sp.duration(),
            reference: ScenarioReference::Setpoint(Box::new(sp)),
        })
    }
}

fn round_deg(rad: f64) -> f64 {
    (rad.to_degrees() * 1e9).round() / 1e9
}

/// The four scenarios of Figs. 6 and 7: scans A = 2.5°, T = 20 ms and 5 ms (one period each),
/// and set-points 2.5° → 0 and 0.5° → 0 with 5 ms moves and 2 ms holds.
pub fn paper_scenarios() -> Vec<Scenario> {
    let deg = std::f64::consts::PI / 180.0;
    let sp = |name: &str, target: f64| {
        Scenario::setpoints(name, &[target * deg, 0.0], DEFAULT_MOVE, DEFAULT_HOLD)
            .expect("the paper's set-point time line fits")
    };
    vec![
        Scenario::scan("fig6_scan_20ms", PAPER_SCAN_AMPLITUDE, 20e-3, 1.0),
        Scenario::scan("fig6_scan_5ms", PAPER_SCAN_AMPLITUDE, 5e-3, 1.0),
        sp("fig7_setpoint_2p5deg", 2.5),
        sp("fig7_setpoint_0p5deg", 0.5),
    ]
}

/// How a scenario is run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunOptions {
    /// Initial state policy (the paper runs use [`Start::Precharge`], paper-corrections §11).
    pub start: Start,
    /// Sampled-data control at this rate (Hz), or continuous control when `None`.
    pub sample_rate_hz: Option<f64>,
    /// The device's operating range `[θ_min, θ_max]` (rad), used as the θ monitor.
    pub theta_range: [f64; 2],
    /// Observer sample interval, in s.
    pub output_interval: f64,
    /// Simulated time, overriding the scenario's duration when set, in s.
    pub duration: Option<f64>,
    /// Integrator of the continuous closed loop.
    pub integrator: Integrator,
}

impl RunOptions {
    /// Pre-charged, continuous control with the default integrator, 10 µs samples, the
    /// scenario's own duration.
    pub fn new(theta_range: [f64; 2]) -> Self {
        RunOptions {
            start: Start::Precharge,
            sample_rate_hz: None,
            theta_range,
            output_interval: DEFAULT_OUTPUT_INTERVAL,
            duration: None,
            integrator: Integrator::default(),
        }
    }

    /// The runtime's options for `scenario`.
    pub fn sim_options(&self, scenario: &Scenario) -> SimOptions {
        let mut o = SimOptions::new(self.duration.unwrap_or(scenario.duration));
        o.start = self.start;
        o.theta_range = self.theta_range;
        o.output_interval = self.output_interval;
        o.max_steps = crate::limits::MAX_STEPS;
        o.integrator = self.integrator;
        o.dp45 = Dp45Options {
            h_max: 1e-5,
            ..Dp45Options::default()
        };
        if let Some(rate_hz) = self.sample_rate_hz {
            o.mode = Mode::Sampled {
                rate_hz,
                method: SampledMethod::Dp45,
            };
        }
        o
    }
}

/// z(0) outside the barrier domain (27): which error, by how much, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct InitialViolation {
    /// The initial errors z(0).
    pub z0: [f64; 3],
    /// The barrier bounds κ.
    pub kappa: [f64; 3],
    /// Indices (0-based) of the errors with |z_i(0)| ≥ κ_i.
    pub outside: Vec<usize>,
    /// ÿ_d(0) of the reference, in rad/s².
    pub yd2_0: f64,
}

impl InitialViolation {
    /// A multi-line explanation with the remedies of paper-corrections §11.
    pub fn explain(&self) -> Vec<String> {
        let units = ["rad", "rad/s", "V²"];
        let mut v = Vec::new();
        for &i in &self.outside {
            v.push(format!(
                "warning: initial state outside the barrier domain: |z{}(0)| = {:.6e} {} ≥ κ{} = {} {}",
                i + 1,
                self.z0[i].abs(),
                units[i],
                i + 1,
                self.kappa[i],
                units[i]
            ));
        }
        if self.yd2_0 != 0.0 {
            v.push(format!(
                "  why: the reference starts with ÿ_d(0) = {:.6e} rad/s² ≠ 0 (paper-corrections §11: the sine scan (31) \
                 accelerates at t = 0), so from rest z3(0) = −(2J/(C0 γ′(0)))·ÿ_d(0) ≠ 0",
                self.yd2_0
            ));
        } else {
            v.push(
                "  why: the initial state does not match the reference's start (paper-corrections §11)".into(),
            );
        }
        v.push(
            "  remedies: `--start precharge` (V_ap(0) = √α2(0), so z3(0) = 0), a soft-start reference \
             (e.g. `--scenario setpoint`, zero derivatives at its ends), or a larger κ3 in the device spec"
                .into(),
        );
        v.push("  the simulation runs anyway; the barrier guarantee does not apply".into());
        v
    }
}

/// Checks z(0) against the barrier domain before simulating; `Ok(None)` when inside. The run
/// is monitored on `theta_range`, which decides where a pre-charge starts.
pub fn check_initial<D: Plant + LoopController>(
    device: &D,
    scenario: &Scenario,
    start: Start,
    theta_range: [f64; 2],
) -> Result<Option<InitialViolation>, SimError> {
    let mut xc = vec![0.0; device.states()];
    device.initial_state(&mut xc);
    let (_, out) = initial_loop(device, device, &xc, &scenario.reference, start, theta_range)?;
    let kappa = device.kappa();
    if inside_barrier(&out.z, &kappa) {
        return Ok(None);
    }
    let outside = (0..3).filter(|&i| out.z[i].abs() >= kappa[i]).collect();
    Ok(Some(InitialViolation {
        z0: out.z,
        kappa,
        outside,
        yd2_0: scenario.reference.eval(0.0)[2],
    }))
}

/// Runs `scenario` on `device` and records the trace.
pub fn run_scenario<D: Plant + LoopController>(
    device: &D,
    scenario: &Scenario,
    opts: &RunOptions,
) -> Result<(SimResult, Trace), SimError> {
    let mut trace = Trace::new();
    trace.state_names = (0..device.states())
        .map(|i| device.state_name(i).to_string())
        .collect();
    let result = simulate_loop(
        device,
        device,
        &scenario.reference,
        &opts.sim_options(scenario),
        &mut trace,
    )?;
    Ok((result, trace))
}

/// One row of the paper summary.
#[derive(Clone, Debug)]
pub struct PaperRun {
    /// The scenario.
    pub scenario: Scenario,
    /// Its result.
    pub result: SimResult,
    /// The device's θ range used as the monitor.
    pub theta_range: [f64; 2],
    /// The files written (CSV, SVG).
    pub files: Vec<PathBuf>,
}

impl PaperRun {
    /// θ stayed inside the operating range for the whole run.
    pub fn theta_in_range(&self) -> bool {
        let m = &self.result.metrics;
        m.theta.min >= self.theta_range[0] && m.theta.max <= self.theta_range[1]
    }

    /// All constraints held: |z_i| < κ_i throughout, θ in range, and the run completed.
    pub fn constraints_held(&self) -> bool {
        !self.result.metrics.barrier_violated
            && self.theta_in_range()
            && self.result.stop_reason == mirror_runtime::StopReason::Completed
    }

    /// Peak |u|, in V.
    pub fn peak_abs_u(&self) -> f64 {
        let u = &self.result.metrics.u;
        u.min.abs().max(u.max.abs())
    }
}

/// Why the paper runner failed. `Display` gives one `… error: …` line.
#[derive(Debug)]
pub enum PaperError {
    /// A simulation could not start.
    Sim(String, SimError),
    /// The output folder is not a folder or cannot be created (the path, why).
    OutDir(PathBuf, String),
    /// A figure could not be drawn (the file it was for, why).
    Plot(PathBuf, String),
    /// A file could not be written.
    Write(WriteError),
}

impl std::fmt::Display for PaperError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PaperError::Sim(name, e) => write!(f, "error: scenario {name}: {e}"),
            PaperError::OutDir(p, why) => write!(f, "{}: error: {why}", p.display()),
            PaperError::Plot(p, why) => write!(f, "{}: error: cannot draw: {why}", p.display()),
            PaperError::Write(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for PaperError {}

/// Runs every scenario of [`paper_scenarios`] with the pre-charged start and `integrator`,
/// and writes `<name>.csv` and `<name>.svg` for each into `out_dir` (created if missing),
/// through [`write_atomic`], never over one of `inputs`. Each figure's title is `label` (the
/// device) and the scenario.
pub fn run_paper<D: Plant + LoopController>(
    device: &D,
    label: &str,
    theta_range: [f64; 2],
    integrator: Integrator,
    out_dir: &Path,
    inputs: &[&Path],
) -> Result<Vec<PaperRun>, PaperError> {
    prepare_out_dir(out_dir)?;
    let mut opts = RunOptions::new(theta_range);
    opts.integrator = integrator;
    let mut runs = Vec::new();
    for scenario in paper_scenarios() {
        let (result, trace) = run_scenario(device, &scenario, &opts)
            .map_err(|e| PaperError::Sim(scenario.name.clone(), e))?;
        let csv = out_dir.join(format!("{}.csv", scenario.name));
        write_atomic(&csv, trace.to_csv_string().as_bytes(), inputs).map_err(PaperError::Write)?;
        let svg_path = out_dir.join(format!("{}.svg", scenario.name));
        let title = figure_title(label, &scenario);
        let svg = plot::response_svg(&trace, &title, device.kappa(), stop_marker(&result))
            .map_err(|e| PaperError::Plot(svg_path.clone(), e.to_string()))?;
        write_atomic(&svg_path, svg.as_bytes(), inputs).map_err(PaperError::Write)?;
        runs.push(PaperRun {
            scenario,
            result,
            theta_range,
            files: vec![csv, svg_path],
        });
    }
    Ok(runs)
}

/// The stop marker of a response figure: (t in s, reason) when the run stopped early.
pub fn stop_marker(result: &SimResult) -> Option<(f64, &'static str)> {
    (result.stop_reason != mirror_runtime::StopReason::Completed)
        .then(|| (result.t_final, result.stop_reason.as_str()))
}

/// The title of a response figure: the device (`label`) and the scenario.
pub fn figure_title(label: &str, scenario: &Scenario) -> String {
    format!("{label}: {}", scenario.description)
}

/// Makes sure `dir` is a folder, creating it (and its parents) if missing.
pub fn prepare_out_dir(dir: &Path) -> Result<(), PaperError> {
    let err = |why: String| PaperError::OutDir(dir.to_path_buf(), why);
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => Err(err(
            "is not a directory (the output folder for the figures and traces)".into(),
        )),
        Err(_) => std::fs::create_dir_all(dir)
            .map_err(|e| err(format!("cannot create the output folder: {e}"))),
    }
}

/// The summary table: scenario, constraints held, max |z_i|/κ_i, peak V_ap, peak |u|,
/// tracking errors and integrator work.
pub fn summary_table(runs: &[PaperRun]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<22} {:>5} {:>9} {:>9} {:>9} {:>10} {:>9} {:>11} {:>11} {:>7} {:>8}",
        "scenario",
        "held",
        "|z1|/κ1",
        "|z2|/κ2",
        "|z3|/κ3",
        "peak V_ap",
        "peak |u|",
        "max |e|",
        "rms e",
        "steps",
        "rhs"
    );
    let _ = writeln!(
        s,
        "{:<22} {:>5} {:>9} {:>9} {:>9} {:>10} {:>9} {:>11} {:>11} {:>7} {:>8}",
        "", "", "", "", "", "(V)", "(V)", "(rad)", "(rad)", "", ""
    );
    for r in runs {
        let m = &r.result.metrics;
        let _ = writeln!(
            s,
            "{:<22} {:>5} {:>9.3e} {:>9.3e} {:>9.3e} {:>10.2} {:>9.2} {:>11.3e} {:>11.3e} {:>7} {:>8}",
            r.scenario.name,
            if r.constraints_held() { "yes" } else { "NO" },
            m.max_z_over_kappa[0],
            m.max_z_over_kappa[1],
            m.max_z_over_kappa[2],
            m.vap.max,
            r.peak_abs_u(),
            m.max_abs_error,
            m.rms_error,
            m.stats.accepted,
            m.stats.rhs_evals
        );
    }
    s
}
