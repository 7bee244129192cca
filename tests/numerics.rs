//! Numerics of the generated code and of the closed loop: no NaN or infinity anywhere on the
//! admissible domain (θ = 0 included) for every built-in device, and runs that go wrong stop
//! with a reason instead of hanging.

use mirror::builtin;
use mirror_runtime::{
    simulate, ControlOutput, Controller, NoObserver, Plant, Scan, SimOptions, StopReason,
};

struct Dev {
    name: &'static str,
    family: fn(f64) -> [f64; 4],
    controller: fn(f64, f64, f64, f64, f64, f64, f64) -> [f64; 5],
    range: [f64; 2],
    vap: [f64; 2],
}

/// A built-in device's compiled functions and range (`vap`: the V_ap span to sweep).
macro_rules! dev {
    ($m:ident, $vap:expr) => {
        Dev {
            name: stringify!($m),
            family: builtin::$m::gamma_family,
            controller: builtin::$m::controller,
            range: [builtin::$m::THETA_MIN, builtin::$m::THETA_MAX],
            vap: $vap,
        }
    };
}

fn devices() -> Vec<Dev> {
    vec![
        dev!(rectangular, [100.0, 345.0]),
        dev!(parallel_plate, [100.0, 345.0]),
        dev!(partial_electrode, [20.0, 420.0]),
        dev!(one_sided, [200.0, 330.0]),
    ]
}

#[test]
fn gamma_family_alpha2_and_u_are_finite_on_a_dense_admissible_grid() {
    for d in devices() {
        let [lo, hi] = d.range;
        let n = 4000;
        let mut thetas: Vec<f64> = (0..=n)
            .map(|i| lo + (hi - lo) * i as f64 / n as f64)
            .collect();
        thetas.extend([0.0, -0.0, 1e-300, -1e-300, 1e-12, -1e-12]);
        let mut checked = 0usize;
        for &t in &thetas {
            let g = (d.family)(t);
            assert!(
                g.iter().all(|v| v.is_finite()),
                "{}: γ family at θ = {t:e}: {g:?}",
                d.name
            );
            // γ(−θ) is evaluated by the law too.
            let gm = (d.family)(-t);
            assert!(
                gm.iter().all(|v| v.is_finite()),
                "{}: γ family at −θ = {:e}",
                d.name,
                -t
            );
            for om in [-30.0, 0.0, 30.0] {
                for k in 0..5 {
                    let v = d.vap[0] + (d.vap[1] - d.vap[0]) * k as f64 / 4.0;
                    for (dy, ddy) in [(0.0, 0.0), (8.0, -3e4), (-8.0, 3e4)] {
                        let o = (d.controller)(t, om, v, t, dy, ddy, 1e6);
                        assert!(
                            o.iter().all(|x| x.is_finite()),
                            "{}: controller non-finite at θ={t:e} ω={om} V={v}: {o:?}",
                            d.name
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 100_000, "{checked}");
    }
}

/// A controller that breaks after a while: u is NaN once θ passes `nan_after`, and its
/// error z3 sits at its barrier once θ passes `barrier_after` (as a barrier law's terms grow
/// without bound at |z3| = κ3).
struct Broken<C> {
    inner: C,
    nan_after: f64,
    barrier_after: f64,
    calls: std::cell::Cell<u64>,
}

impl<C: Controller> Controller for Broken<C> {
    fn control(&self, x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        self.calls.set(self.calls.get() + 1);
        let mut o = self.inner.control(x, yd);
        if x[0] > self.barrier_after {
            o.z[2] = self.inner.kappa()[2];
        }
        if x[0] > self.nan_after {
            o.u = f64::NAN;
        }
        o
    }
    fn kappa(&self) -> [f64; 3] {
        self.inner.kappa()
    }
}

/// The paper's 20 ms scan on the rectangular mirror under its law broken at θ = 0.01 rad (u
/// NaN), with z3 at its barrier from θ = `barrier_after`.
fn broken_scan(barrier_after: f64) -> mirror_runtime::SimResult {
    let dev = builtin::rectangular::Device;
    let ctrl = Broken {
        inner: dev,
        nan_after: 0.01,
        barrier_after,
        calls: Default::default(),
    };
    simulate(
        &dev,
        &ctrl,
        &Scan::new(2.5f64.to_radians(), 0.02),
        &SimOptions::new(0.02),
        &mut NoObserver,
    )
    .expect("runs")
}

#[test]
fn non_finite_control_stops_the_run_with_a_reason() {
    let r = broken_scan(f64::INFINITY);
    assert_ne!(r.stop_reason, StopReason::Completed);
    assert!(
        matches!(
            r.stop_reason,
            StopReason::NonFinite | StopReason::StepSizeUnderflow
        ),
        "{:?}",
        r.stop_reason
    );
    assert!(r.t_final < 0.02);
}

#[test]
fn a_stop_at_a_barrier_is_named_as_one() {
    let r = broken_scan(0.009);
    assert_eq!(
        r.stop_reason,
        StopReason::BarrierReached,
        "{:?}",
        r.stop_reason
    );
    assert_eq!(r.metrics.last_z_over_kappa[2], 1.0);
    assert!(r.t_final < 0.02);
}

/// A plant whose dynamics blow up: the run ends (budget or underflow), it does not hang.
struct Exploding;

impl Plant for Exploding {
    fn rhs(&self, x: &[f64; 3], _v_sp: f64) -> [f64; 3] {
        [x[1], 1e12 * x[0] + 1e9, 1e6 * x[2]]
    }
    fn bias(&self) -> f64 {
        200.0
    }
}

#[test]
fn diverging_runs_end_within_their_budget() {
    let dev = builtin::rectangular::Device;
    let mut opts = SimOptions::new(0.02);
    opts.max_steps = 20_000;
    let r = simulate(
        &Exploding,
        &dev,
        &Scan::new(2.5f64.to_radians(), 0.02),
        &opts,
        &mut NoObserver,
    )
    .expect("runs");
    assert_ne!(r.stop_reason, StopReason::Completed, "{r:?}");
    assert!(r.metrics.stats.accepted + r.metrics.stats.rejected <= 20_000 + 1);
    let mut opts = SimOptions::new(0.02);
    opts.theta_range = [
        builtin::rectangular::THETA_MIN,
        builtin::rectangular::THETA_MAX,
    ];
    let r = simulate(
        &Exploding,
        &dev,
        &Scan::new(2.5f64.to_radians(), 0.02),
        &opts,
        &mut NoObserver,
    )
    .expect("runs");
    assert_ne!(r.stop_reason, StopReason::Completed, "{r:?}");
}
