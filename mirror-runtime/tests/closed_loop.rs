//! Closed-loop runs of the hand-written rectangular-mirror model (tests/common).

mod common;

use common::{Backstepping, Mirror, DEG};
use mirror_runtime::{
    simulate, BarrierPolicy, Controller, Mode, NoObserver, Plant, Reference, SampledMethod, Scan,
    Setpoint, SimOptions, SimResult, Start, StopReason,
};

fn setup() -> (Mirror, Backstepping) {
    let m = Mirror::paper();
    (m, Backstepping::paper(m))
}

fn report(name: &str, r: &SimResult) {
    let m = &r.metrics;
    eprintln!(
        "{name}: stop={} t={:.3e} z0={:?} steps={}/{} rejected, rhs={}, max|z|/κ={:?}, \
         max|e|={:.3e} rms={:.3e}, θ∈[{:.4},{:.4}]°, V_ap∈[{:.2},{:.2}], u∈[{:.2},{:.2}]",
        r.stop_reason,
        r.t_final,
        r.z0,
        m.stats.accepted,
        m.stats.rejected,
        m.stats.rhs_evals,
        m.max_z_over_kappa,
        m.max_abs_error,
        m.rms_error,
        m.theta.min / DEG,
        m.theta.max / DEG,
        m.vap.min,
        m.vap.max,
        m.u.min,
        m.u.max
    );
}

fn opts(t_end: f64, start: Start) -> SimOptions {
    SimOptions {
        start,
        theta_range: [-0.2 * DEG, 2.7 * DEG],
        output_interval: 1e-5,
        ..SimOptions::new(t_end)
    }
}

#[test]
fn model_gamma_matches_formula_and_gains_are_large() {
    let (m, c) = setup();
    for th in [1e-3, 0.01, 0.03, 0.047, -0.003] {
        let s: f64 = th;
        let exact =
            m.d / (m.len * s.sin()) * ((m.d - 0.5 * m.l * s.tan()) / (m.d - m.len * s.sin())).ln();
        assert!((m.gamma(th) - exact).abs() < 1e-12 * exact, "θ={th}");
    }
    // paper-corrections §1: γ(0) = 1 − l/(2L); γ′(0) ≈ 9.5.
    assert!((m.gamma(0.0) - (1.0 - m.l / (2.0 * m.len))).abs() < 1e-15);
    assert!((m.gamma1(0.0) - 9.51).abs() < 0.01, "{}", m.gamma1(0.0));
    // Torques balance at rest (paper-corrections §3).
    assert!(m
        .rhs(&[0.0, 0.0, m.vb], m.vb)
        .iter()
        .all(|v| v.abs() < 1e-6));
    eprintln!(
        "gains c = {:?}, |γ'|max = {}",
        c.c,
        m.gamma1_max(-0.2 * DEG, 2.7 * DEG)
    );
    assert!(c.c[0] > 3e5 && c.c[2] > 1e5);
}

#[test]
fn scan_with_precharge_stays_inside_barrier() {
    let (m, c) = setup();
    let r = Scan::new(2.5 * DEG, 20e-3);
    let res = simulate(&m, &c, &r, &opts(20e-3, Start::Precharge), &mut NoObserver).unwrap();
    report("scan/precharge", &res);
    assert!(res.z0_inside, "{:?}", res.z0);
    assert!(res.z0[2].abs() < 1e-6);
    assert_eq!(res.stop_reason, StopReason::Completed);
    assert!(!res.metrics.barrier_violated);
    assert!(res.metrics.max_z_over_kappa.iter().all(|v| *v < 1.0));
    assert!(
        res.metrics.max_abs_error < 1e-3 * c.kappa[0],
        "{}",
        res.metrics.max_abs_error
    );
    assert!(res.metrics.theta.min >= -0.2 * DEG && res.metrics.theta.max <= 2.7 * DEG);
    assert!(res.metrics.theta.max > 2.49 * DEG);
}

#[test]
fn scan_from_rest_starts_outside_barrier() {
    let (m, c) = setup();
    let r = Scan::new(2.5 * DEG, 20e-3);
    let res = simulate(&m, &c, &r, &opts(1e-3, Start::Rest), &mut NoObserver).unwrap();
    report("scan/rest", &res);
    // paper-corrections §11: z3(0) = −(2J/(C0 γ′(0))) ÿ_d(0), outside κ3 = 25 V².
    let expect = -(2.0 * m.j / (m.c0 * m.gamma1(0.0))) * r.eval(0.0)[2];
    assert!(
        (res.z0[2] - expect).abs() < 1e-9 * expect.abs(),
        "{} vs {expect}",
        res.z0[2]
    );
    assert!(res.z0[2].abs() > c.kappa[2]);
    assert!(!res.z0_inside);
    assert!(res.metrics.barrier_violated);
    assert_eq!(res.metrics.first_violation_t, Some(0.0));
}

#[test]
fn setpoint_there_and_back_completes() {
    let (m, c) = setup();
    let r: Setpoint = Setpoint::paper(0.0, 2.5 * DEG).unwrap();
    let res = simulate(
        &m,
        &c,
        &r,
        &opts(r.duration(), Start::Rest),
        &mut NoObserver,
    )
    .unwrap();
    report("setpoint 0→2.5°→0", &res);
    assert!(res.z0_inside);
    assert_eq!(res.stop_reason, StopReason::Completed);
    assert!(!res.metrics.barrier_violated);
    assert!(res.metrics.max_abs_error < 1e-3 * c.kappa[0]);
    assert!((res.x_final[0]).abs() < 1e-6);
}

#[test]
fn setpoint_down_from_tilt_completes() {
    let (m, c) = setup();
    let mut r: Setpoint = Setpoint::new(2.5 * DEG);
    r.hold(2e-3)
        .unwrap()
        .move_to(0.0, 5e-3)
        .unwrap()
        .hold(2e-3)
        .unwrap();
    // Start in the static equilibrium at 2.5°: V_ap² = α2 at (2.5°, 0) with a still reference.
    let a2 = c.control(&[2.5 * DEG, 0.0, m.vb], &r.eval(0.0)).alpha2;
    let x0 = [2.5 * DEG, 0.0, a2.sqrt()];
    assert!(
        m.rhs(&x0, x0[2]).iter().all(|v| v.abs() < 1e-3),
        "{:?}",
        m.rhs(&x0, x0[2])
    );
    let res = simulate(
        &m,
        &c,
        &r,
        &opts(r.duration(), Start::State(x0)),
        &mut NoObserver,
    )
    .unwrap();
    report("setpoint 2.5°→0", &res);
    assert!(res.z0_inside);
    assert_eq!(res.stop_reason, StopReason::Completed);
    assert!(!res.metrics.barrier_violated);
    assert!(res.metrics.max_abs_error < 1e-3 * c.kappa[0]);
    assert!(res.x_final[0].abs() < 1e-6 && (res.x_final[2] - m.vb).abs() < 1e-3);
}

#[test]
fn far_outside_the_domain_is_flagged_and_stops_early() {
    let (m, c) = setup();
    // y_d(0) = 2.5° while θ(0) = 0: z1(0) is 12 κ1. The loop demands a violent transient
    // that drives V_ap toward 0, where (21) is singular.
    let mut r: Setpoint = Setpoint::new(2.5 * DEG);
    r.hold(1e-3).unwrap();
    let res = simulate(&m, &c, &r, &opts(1e-3, Start::Precharge), &mut NoObserver).unwrap();
    report("tilted reference from θ=0", &res);
    assert!(!res.z0_inside && res.metrics.barrier_violated);
    assert_ne!(res.stop_reason, StopReason::Completed);
}

#[test]
fn barrier_stop_policy_and_theta_range() {
    let (m, c) = setup();
    let r = Scan::new(2.5 * DEG, 20e-3);
    let o = SimOptions {
        barrier: BarrierPolicy::Stop,
        ..opts(1e-3, Start::Rest)
    };
    let res = simulate(&m, &c, &r, &o, &mut NoObserver).unwrap();
    assert_eq!(res.stop_reason, StopReason::BarrierViolated);
    assert_eq!(res.stop_reason.as_str(), "barrier_violated");
    assert_eq!(res.t_final, 0.0);
    let o = SimOptions {
        theta_range: [-0.2 * DEG, 1.0 * DEG],
        ..opts(20e-3, Start::Precharge)
    };
    let res = simulate(&m, &c, &r, &o, &mut NoObserver).unwrap();
    assert_eq!(res.stop_reason, StopReason::ThetaOutOfRange);
    assert!(res.t_final > 1e-3 && res.t_final < 10e-3);
    assert!(res.x_final[0] > 1.0 * DEG);
    let o = SimOptions {
        max_steps: 100,
        ..opts(20e-3, Start::Precharge)
    };
    let res = simulate(&m, &c, &r, &o, &mut NoObserver).unwrap();
    assert_eq!(res.stop_reason, StopReason::StepBudgetExhausted);
}

#[test]
fn sampled_data_rk4_and_dp45_track() {
    let (m, c) = setup();
    let r = Scan::new(2.5 * DEG, 20e-3);
    for method in [SampledMethod::Rk4 { substeps: 2 }, SampledMethod::Dp45] {
        let o = SimOptions {
            mode: Mode::Sampled {
                rate_hz: 2e7,
                method,
            },
            ..opts(1e-3, Start::Precharge)
        };
        let res = simulate(&m, &c, &r, &o, &mut NoObserver).unwrap();
        report(&format!("scan/sampled 20 MHz {method:?}"), &res);
        assert_eq!(res.stop_reason, StopReason::Completed);
        assert!(!res.metrics.barrier_violated);
    }
}

/// Every integrator of the continuous loop (`Integrator::ALL`: DP45 and the Rosenbrock
/// methods, exact-Jacobian variants falling back to finite differences on this model) runs
/// the 20 ms scan to the same θ on the output grid.
#[test]
fn every_integrator_tracks_the_scan_alike() {
    use mirror_runtime::Integrator;
    let (m, c) = setup();
    let r = Scan::new(2.5 * DEG, 20e-3);
    let run = |i: Integrator| {
        let mut o = opts(20e-3, Start::Precharge);
        o.integrator = i;
        let mut th = Vec::new();
        let res = simulate(&m, &c, &r, &o, &mut |s: &mirror_runtime::Sample| {
            th.push(s.theta)
        })
        .unwrap();
        (res, th)
    };
    let (_, th_dp) = run(Integrator::Dp45);
    for i in Integrator::ALL {
        let (res, th) = run(i);
        report(i.as_str(), &res);
        assert_eq!(res.stop_reason, StopReason::Completed, "{}", i.as_str());
        let st = res.metrics.stats;
        match i.rosenbrock() {
            None => assert_eq!(st.jacobian_evals, 0),
            Some((method, _)) => {
                assert_eq!(st.jacobian_evals, st.accepted, "{}: {st:?}", i.as_str());
                // At least s evaluations per accepted step and s − 1 per rejected one.
                let s = method.stages() as u64;
                assert!(st.rhs_evals > s * st.accepted + (s - 1) * st.rejected);
            }
        }
        assert!(
            res.metrics.max_abs_error < 1e-9,
            "{}: {}",
            i.as_str(),
            res.metrics.max_abs_error
        );
        assert_eq!(th.len(), th_dp.len(), "{}", i.as_str());
        let worst = th
            .iter()
            .zip(&th_dp)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-9,
            "{}: θ differs from DP45's by {worst}",
            i.as_str()
        );
    }
}
