//! Simulation timings: the 20 ms scan, the integrator rows, every paper scenario.

use mirror_codegen::Design;
use mirror_runtime::{simulate, Integrator, NoObserver, SimOptions, SimResult};

use super::measure::time_ms;
use super::{IntegratorRow, SimBench};
use crate::builtin::rectangular;
use crate::paper::{paper_scenarios, RunOptions, Scenario, PAPER_SCAN_AMPLITUDE};

/// θ on the output grid of a run of the compiled device on `scenario` with options `so`.
fn theta_trace(scenario: &Scenario, so: &SimOptions) -> Result<(SimResult, Vec<f64>), String> {
    let dev = rectangular::Device;
    let mut th = Vec::new();
    let mut obs = |s: &mirror_runtime::Sample| th.push(s.theta);
    let r = simulate(&dev, &dev, &scenario.reference, so, &mut obs).map_err(|e| e.to_string())?;
    Ok((r, th))
}

/// DP45 and RODAS on the 20 ms scan at the default tolerances and 100× looser, each timed
/// and compared with DP45 at rtol 1e-12 (atol 10⁻⁴× the defaults) on the 10 µs grid.
pub(super) fn integrator_rows(reps: usize) -> Result<Vec<IntegratorRow>, String> {
    let scenario = Scenario::scan("fig6_scan_20ms", PAPER_SCAN_AMPLITUDE, 20e-3, 1.0);
    let base = RunOptions::new([rectangular::THETA_MIN, rectangular::THETA_MAX]);
    let with = |integrator: Integrator, factor: f64| {
        let mut o = base;
        o.integrator = integrator;
        let mut so = o.sim_options(&scenario);
        so.dp45.rtol *= factor;
        for a in so.dp45.atol.iter_mut() {
            *a *= factor;
        }
        so
    };
    let (_, reference) = theta_trace(&scenario, &with(Integrator::Dp45, 1e-4))?;
    let dev = rectangular::Device;
    let mut rows = Vec::new();
    for integrator in [Integrator::Dp45, Integrator::Rodas] {
        for factor in [1.0, 100.0] {
            let so = with(integrator, factor);
            let (ms, r) = time_ms(reps, || {
                simulate(&dev, &dev, &scenario.reference, &so, &mut NoObserver)
            });
            r.map_err(|e| e.to_string())?;
            let (r, th) = theta_trace(&scenario, &so)?;
            // The grid is the same; a run may add one final sample at the stop time.
            if th.len().abs_diff(reference.len()) > 1 {
                return Err(format!(
                    "{}: {} samples, reference {}",
                    integrator.as_str(),
                    th.len(),
                    reference.len()
                ));
            }
            let dev_max = th
                .iter()
                .zip(&reference)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let st = r.metrics.stats;
            rows.push(IntegratorRow {
                integrator: integrator.as_str(),
                rtol: so.dp45.rtol,
                ms,
                steps: st.accepted,
                rejected: st.rejected,
                rhs_evaluations: st.rhs_evals,
                jacobian_evaluations: st.jacobian_evals,
                max_abs_deviation: dev_max,
            });
        }
    }
    Ok(rows)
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
    let idev = mirror_codegen::InterpretedDevice::new(design);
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
