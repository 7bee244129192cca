//! Simulation timings: the 20 ms scan, the integrator rows, every paper scenario.

use mirror_codegen::{Design, InterpretedDevice};
use mirror_runtime::{
    simulate, Controller, Integrator, NoObserver, Plant, RodasMethod, SimOptions, SimResult,
};

use super::measure::time_ms;
use super::{IntegratorRow, SimBench};
use crate::builtin::rectangular;
use crate::paper::{paper_scenarios, RunOptions, Scenario, PAPER_SCAN_AMPLITUDE};

/// θ and y_d on the output grid of a run of `dev` on `scenario` with options `so`.
fn theta_trace<D: Plant + Controller>(
    dev: &D,
    scenario: &Scenario,
    so: &SimOptions,
) -> Result<(SimResult, Vec<f64>), String> {
    let mut th = Vec::new();
    let mut obs = |s: &mirror_runtime::Sample| th.push(s.theta);
    let r = simulate(dev, dev, &scenario.reference, so, &mut obs).map_err(|e| e.to_string())?;
    Ok((r, th))
}

/// Min and max of θ, ω, V_ap and u ([`mirror_runtime::Metrics::peaks`]).
type Peaks = [f64; 8];

/// One integrator configuration of the rows: method, tolerance factor over the defaults,
/// `h_max` (s; infinite: unbounded).
#[derive(Clone, Copy)]
struct Config {
    integrator: Integrator,
    factor: f64,
    h_max: f64,
}

/// The configurations measured: DP45 at the default tolerances (the default), 100× looser
/// and 10× looser; RODAS with the finite-difference Jacobian at the two tolerances that
/// bracket DP45's default accuracy with the 10 µs `h_max`; RODAS with the exact Jacobian,
/// bounded by 10 µs and unbounded (the Hermite dense output serving the grid); Steinebach's
/// Rodas4P, Rodas4P2 and Rodas5P (exact Jacobian) at rtol 1e-6 bounded by 10 µs and
/// unbounded (their own dense output), the cheapest Rodas4P2 and Rodas5P settings found
/// within max |θ − y_d| ≤ 1e-11 (`h_max` 14 and 18 µs), and Rodas4P2 with the Hermite dense
/// output at 20 µs steps (the cheapest found with it).
const CONFIGS: [Config; 18] = {
    const fn c(integrator: Integrator, factor: f64, h_max: f64) -> Config {
        Config {
            integrator,
            factor,
            h_max,
        }
    }
    const INF: f64 = f64::INFINITY;
    [
        c(Integrator::Dp45, 1.0, 1e-5),
        c(Integrator::Dp45, 100.0, 1e-5),
        c(Integrator::Dp45, 10.0, 1e-5),
        c(Integrator::RodasFd, 100.0, 1e-5),
        c(Integrator::RodasFd, 30.0, 1e-5),
        c(Integrator::Rodas, 100.0, 1e-5),
        c(Integrator::Rodas, 100.0, INF),
        c(Integrator::Rodas, 10.0, INF),
        c(Integrator::Rodas, 3.0, INF),
        c(Integrator::Rodas4P, 100.0, 1e-5),
        c(Integrator::Rodas4P, 100.0, INF),
        c(Integrator::Rodas4P2, 100.0, 1e-5),
        c(Integrator::Rodas4P2, 100.0, INF),
        c(Integrator::Rodas4P2, 3.0, 1.4e-5),
        c(Integrator::Rodas4P2Hermite, 100.0, 2e-5),
        c(Integrator::Rodas5P, 100.0, 1e-5),
        c(Integrator::Rodas5P, 100.0, INF),
        c(Integrator::Rodas5P, 10.0, 1.8e-5),
    ]
};

/// Whether `c` is what a run gets by default: the default integrator, tolerances and `h_max`
/// of [`RunOptions::sim_options`].
fn is_default(c: &Config) -> bool {
    let d = RunOptions::new([0.0, 1.0]);
    let so = d.sim_options(&Scenario::scan("default", 0.01, 1.0, 1.0));
    c.integrator == d.integrator && c.factor == 1.0 && c.h_max == so.dp45.h_max
}

/// The integrators on the 20 ms scan, on the compiled device (its right-hand side and, for
/// RODAS's exact rows, its module's own `plant_jacobian` and `control_gradient`): each
/// configuration of [`CONFIGS`] timed, its work
/// counted, θ compared on the 10 µs grid with DP45 at rtol 1e-12 (atol 10⁻⁴× the defaults,
/// h_max 10 µs), max |θ − y_d| taken, and the four paper scenarios run with it and their
/// peaks compared with the default's (the largest change relative to each signal's largest
/// magnitude, as reported: step points and grid), and their peaks over the output grid
/// compared with the same peaks of DP45 at rtol 1e-12 (accuracy).
pub(super) fn integrator_rows(reps: usize) -> Result<Vec<IntegratorRow>, String> {
    let scenario = Scenario::scan("fig6_scan_20ms", PAPER_SCAN_AMPLITUDE, 20e-3, 1.0);
    let base = RunOptions::new([rectangular::THETA_MIN, rectangular::THETA_MAX]);
    let with = |c: Config, s: &Scenario| {
        let mut o = base;
        o.integrator = c.integrator;
        let mut so = o.sim_options(s);
        so.dp45.rtol *= c.factor;
        for a in so.dp45.atol.iter_mut() {
            *a *= c.factor;
        }
        so.dp45.h_max = c.h_max;
        so
    };
    let dev = rectangular::Device;
    let tight = Config {
        integrator: Integrator::Dp45,
        factor: 1e-4,
        h_max: 1e-5,
    };
    let (_, reference) = theta_trace(&dev, &scenario, &with(tight, &scenario))?;
    let paper = paper_scenarios();
    // Per scenario: the reported peaks (metrics: step points and grid) and the peaks over
    // the 10 µs output grid alone (the same instants for every integrator).
    let paper_peaks = |c: Config| -> Result<Vec<(Peaks, Peaks)>, String> {
        paper
            .iter()
            .map(|s| {
                let mut grid = [f64::INFINITY, f64::NEG_INFINITY].repeat(4);
                let mut obs = |x: &mirror_runtime::Sample| {
                    for (i, v) in [x.theta, x.omega, x.vap, x.u].into_iter().enumerate() {
                        grid[2 * i] = grid[2 * i].min(v);
                        grid[2 * i + 1] = grid[2 * i + 1].max(v);
                    }
                };
                let r = simulate(&dev, &dev, &s.reference, &with(c, s), &mut obs)
                    .map_err(|e| format!("{}: {e}", s.name))?;
                let mut g = [0.0; 8];
                g.copy_from_slice(&grid);
                Ok((r.metrics.peaks(), g))
            })
            .collect()
    };
    // The largest change of a peak from `p` to `q`, relative to each signal's largest
    // magnitude in `p`.
    let change = |p: &[f64; 8], q: &[f64; 8]| {
        let mut worst: f64 = 0.0;
        for i in 0..4 {
            let scale = p[2 * i].abs().max(p[2 * i + 1].abs());
            for j in [2 * i, 2 * i + 1] {
                worst = worst.max((p[j] - q[j]).abs() / scale);
            }
        }
        worst
    };
    let default_peaks = paper_peaks(CONFIGS[0])?;
    let tight_peaks = paper_peaks(tight)?;
    let mut rows = Vec::new();
    for c in CONFIGS {
        let so = with(c, &scenario);
        let (ms, r) = time_ms(reps, || {
            simulate(&dev, &dev, &scenario.reference, &so, &mut NoObserver)
        });
        r.map_err(|e| e.to_string())?;
        let (r, th) = theta_trace(&dev, &scenario, &so)?;
        // The grid is the same; a run may add one final sample at the stop time.
        if th.len().abs_diff(reference.len()) > 1 {
            return Err(format!(
                "{}: {} samples, reference {}",
                c.integrator.as_str(),
                th.len(),
                reference.len()
            ));
        }
        let dev_max = th
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let (mut peak_change, mut grid_peak_error): (f64, f64) = (0.0, 0.0);
        let runs = paper_peaks(c)?;
        for (((p, _), (_, tg)), (q, qg)) in default_peaks.iter().zip(&tight_peaks).zip(runs) {
            peak_change = peak_change.max(change(p, &q));
            grid_peak_error = grid_peak_error.max(change(tg, &qg));
        }
        let st = r.metrics.stats;
        rows.push(IntegratorRow {
            ms,
            steps: st.accepted,
            rejected: st.rejected,
            rhs_evaluations: st.rhs_evals,
            jacobian_evaluations: st.jacobian_evals,
            max_abs_deviation: dev_max,
            max_abs_error: r.metrics.max_abs_error,
            paper_peak_change: peak_change,
            paper_grid_peak_error: grid_peak_error,
            ..unmeasured_row(&c)
        });
    }
    Ok(rows)
}

/// The row of configuration `c` with its labels (method, Jacobian, default, rtol, h_max)
/// and every measurement 0.
fn unmeasured_row(c: &Config) -> IntegratorRow {
    IntegratorRow {
        integrator: match c.integrator.rosenbrock() {
            None => "dp45",
            Some((m, _)) => match m {
                RodasMethod::Rodas4 => "rodas",
                RodasMethod::Rodas4P => "rodas4p",
                RodasMethod::Rodas4P2 if c.integrator.hermite_dense() => "rodas4p2_hermite",
                RodasMethod::Rodas4P2 => "rodas4p2",
                RodasMethod::Rodas5P => "rodas5p",
            },
        },
        jacobian: match c.integrator.rosenbrock() {
            None => "-",
            Some((_, true)) => "exact",
            Some((_, false)) => "fd",
        },
        default: is_default(c),
        rtol: mirror_runtime::Dp45Options::default().rtol * c.factor,
        h_max: c.h_max,
        ms: 0.0,
        steps: 0,
        rejected: 0,
        rhs_evaluations: 0,
        jacobian_evaluations: 0,
        max_abs_deviation: 0.0,
        max_abs_error: 0.0,
        paper_peak_change: 0.0,
        paper_grid_peak_error: 0.0,
    }
}

/// The rows [`integrator_rows`] measures, labelled and unmeasured: the performance page's format.
pub(super) fn unmeasured_rows() -> Vec<IntegratorRow> {
    CONFIGS.iter().map(unmeasured_row).collect()
}

pub(super) fn scan20(reps: usize, design: &Design) -> Result<SimBench, String> {
    let scenario = Scenario::scan("fig6_scan_20ms", PAPER_SCAN_AMPLITUDE, 20e-3, 1.0);
    let opts = RunOptions::new([rectangular::THETA_MIN, rectangular::THETA_MAX]);
    let so = opts.sim_options(&scenario);
    let dev = rectangular::Device;
    let (c_ms, r) = time_ms(reps, || {
        simulate(&dev, &dev, &scenario.reference, &so, &mut NoObserver)
    });
    let r: SimResult = r.map_err(|e| e.to_string())?;
    let idev = InterpretedDevice::new(design);
    let (i_ms, ri) = time_ms(reps, || {
        simulate(&idev, &idev, &scenario.reference, &so, &mut NoObserver)
    });
    ri.map_err(|e| e.to_string())?;
    // The same run at 100× looser tolerances: does accuracy or stability set the step count?
    let mut loose = so;
    loose.dp45.rtol *= 100.0;
    for a in loose.dp45.atol.iter_mut() {
        *a *= 100.0;
    }
    let (l_ms, rl) = time_ms(reps, || {
        simulate(&dev, &dev, &scenario.reference, &loose, &mut NoObserver)
    });
    let rl: SimResult = rl.map_err(|e| e.to_string())?;
    Ok(SimBench {
        compiled_ms: c_ms,
        interpreted_ms: i_ms,
        steps: r.metrics.stats.accepted,
        rejected_steps: r.metrics.stats.rejected,
        rhs_evaluations: r.metrics.stats.rhs_evals,
        controller_evaluations: r.metrics.controller_evals,
        loose_compiled_ms: l_ms,
        loose_steps: rl.metrics.stats.accepted,
        loose_max_abs_error: rl.metrics.max_abs_error,
        max_abs_error: r.metrics.max_abs_error,
    })
}

pub(super) fn paper_all<D: mirror_runtime::Plant + mirror_runtime::Controller>(
    dev: &D,
    reps: usize,
) -> Result<f64, String> {
    let opts = RunOptions::new([rectangular::THETA_MIN, rectangular::THETA_MAX]);
    let scenarios = paper_scenarios();
    let (ms, r) = time_ms(reps, || -> Result<(), String> {
        for s in &scenarios {
            simulate(
                dev,
                dev,
                &s.reference,
                &opts.sim_options(s),
                &mut NoObserver,
            )
            .map_err(|e| format!("{}: {e}", s.name))?;
        }
        Ok(())
    });
    r?;
    Ok(ms)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rows that justify the default contain it, once, first (the reference of the
    /// peak-change column).
    #[test]
    fn the_integrator_rows_measure_the_default_once_first() {
        assert!(is_default(&CONFIGS[0]));
        assert_eq!(CONFIGS.iter().filter(|c| is_default(c)).count(), 1);
        // And every method, RODAS4 with both Jacobians.
        for i in [
            Integrator::Dp45,
            Integrator::Rodas,
            Integrator::RodasFd,
            Integrator::Rodas4P,
            Integrator::Rodas4P2,
            Integrator::Rodas5P,
        ] {
            assert!(CONFIGS.iter().any(|c| c.integrator == i), "{i:?}");
        }
    }
}
