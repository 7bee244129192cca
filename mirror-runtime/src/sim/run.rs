//! The closed-loop driver: the monitors and the output grid ([`Run`]), the continuous loop
//! on the state `[θ, ω, V_ap, x_c]`, and the sampled loop with a zero-order hold.

use super::*;
use crate::integrate::{hermite, rk4_step_with, Dp45, IntegrateError, Jacobian, Rodas, Stepper};
use crate::law::{LoopController, LoopGradient, Static};
use crate::traits::{ControlOutput, Controller, Plant, Reference};
use nalgebra::{Const, DimMin, SMatrix, SVector};

/// The initial state chosen by `start` and the controller output there, for a run monitored
/// on `theta_range` (a pre-charge starts at θ = 0 inside it, else at y_d(0)).
pub fn initial_state<P, C, R>(
    plant: &P,
    ctrl: &C,
    reference: &R,
    start: Start,
    theta_range: [f64; 2],
) -> Result<([f64; 3], ControlOutput), SimError>
where
    P: Plant,
    C: Controller,
    R: Reference + ?Sized,
{
    initial_loop(plant, &Static(ctrl), &[], reference, start, theta_range)
}

/// [`initial_state`] for a controller with internal state `xc`.
pub fn initial_loop<P, L, R>(
    plant: &P,
    ctrl: &L,
    xc: &[f64],
    reference: &R,
    start: Start,
    theta_range: [f64; 2],
) -> Result<([f64; 3], ControlOutput), SimError>
where
    P: Plant,
    L: LoopController + ?Sized,
    R: Reference + ?Sized,
{
    let yd0 = reference.eval(0.0);
    let rest = [0.0, 0.0, plant.bias()];
    let x0 = match start {
        Start::Rest => rest,
        Start::State(x) => x,
        Start::Precharge => {
            let flat = theta_range[0] <= 0.0 && 0.0 <= theta_range[1];
            let th0 = if flat { 0.0 } else { yd0[0] };
            let a2 = ctrl.control(xc, &[th0, 0.0, plant.bias()], &yd0).alpha2;
            if !(a2 > 0.0 && a2.is_finite()) {
                return Err(SimError::PrechargeInfeasible { alpha2: a2 });
            }
            [th0, 0.0, libm::sqrt(a2)]
        }
    };
    Ok((x0, ctrl.control(xc, &x0, &yd0)))
}

/// The plant part and the controller part of a loop state: `y[..3]` and `y[3..]`, or the
/// held `xc` when the loop state is the plant's alone (sampled runs).
fn split<'a, const N: usize>(y: &'a [f64; N], held: &'a [f64]) -> ([f64; 3], &'a [f64]) {
    let x = [y[0], y[1], y[2]];
    (x, if N > 3 { &y[3..] } else { held })
}

/// Running state of the monitors and the output grid.
struct Run<'a, L: ?Sized, R: ?Sized, O> {
    ctrl: &'a L,
    reference: &'a R,
    obs: &'a mut O,
    opts: &'a SimOptions,
    kappa: [f64; 3],
    nc: usize,
    m: Metrics,
    next_k: u64,
    last_sample_t: f64,
    rms_acc: f64,
    rms_prev: Option<(f64, f64)>,
}

impl<L: LoopController + ?Sized, R: Reference + ?Sized, O: Observer> Run<'_, L, R, O> {
    fn eval(&mut self, t: f64, x: &[f64; 3], xc: &[f64]) -> (f64, ControlOutput) {
        let yd = self.reference.eval(t);
        self.m.controller_evals += 1;
        (yd[0], self.ctrl.control(xc, x, &yd))
    }

    fn record(&mut self, t: f64, x: &[f64; 3], yd: f64, u: f64, z: &[f64; 3]) {
        let e = (x[0] - yd).abs();
        self.m.max_abs_error = self.m.max_abs_error.max(e);
        self.m.theta.add(x[0]);
        self.m.omega.add(x[1]);
        self.m.vap.add(x[2]);
        self.m.u.add(u);
        for (i, zi) in z.iter().enumerate() {
            self.m.max_abs_z[i] = self.m.max_abs_z[i].max(zi.abs());
            self.m.max_z_over_kappa[i] = self.m.max_z_over_kappa[i].max(zi.abs() / self.kappa[i]);
            self.m.last_z_over_kappa[i] = zi.abs() / self.kappa[i];
        }
        if !inside_barrier(z, &self.kappa) && !self.m.barrier_violated {
            self.m.barrier_violated = true;
            self.m.first_violation_t = Some(t);
        }
    }

    fn rms_point(&mut self, t: f64, e: f64) {
        if let Some((tp, ep)) = self.rms_prev {
            self.rms_acc += 0.5 * (t - tp) * (e * e + ep * ep);
        }
        self.rms_prev = Some((t, e));
    }

    /// Checks an accepted point; returns a stop reason if the run must end.
    fn monitor(
        &mut self,
        t: f64,
        x: &[f64; 3],
        xc: &[f64],
        u_held: Option<f64>,
    ) -> Option<StopReason> {
        let (yd, out) = self.eval(t, x, xc);
        let u = u_held.unwrap_or(out.u);
        if !(x.iter().chain(xc).all(|v| v.is_finite())
            && u.is_finite()
            && out.z.iter().all(|v| v.is_finite()))
        {
            return Some(StopReason::NonFinite);
        }
        self.record(t, x, yd, u, &out.z);
        if self.opts.output_interval <= 0.0 {
            self.rms_point(t, x[0] - yd);
        }
        let [lo, hi] = self.opts.theta_range;
        if x[0] < lo || x[0] > hi {
            return Some(StopReason::ThetaOutOfRange);
        }
        if self.opts.barrier == BarrierPolicy::Stop && !inside_barrier(&out.z, &self.kappa) {
            return Some(StopReason::BarrierViolated);
        }
        None
    }

    fn emit(&mut self, t: f64, x: &[f64; 3], xc: &[f64], u_held: Option<f64>) {
        let (yd, out) = self.eval(t, x, xc);
        let u = u_held.unwrap_or(out.u);
        let s = Sample {
            t,
            theta: x[0],
            omega: x[1],
            vap: x[2],
            yd,
            u,
            z1: out.z[0],
            z2: out.z[1],
            z3: out.z[2],
        };
        if x.iter().chain(xc).all(|v| v.is_finite()) && u.is_finite() {
            self.record(t, x, yd, u, &out.z);
        }
        self.rms_point(t, x[0] - yd);
        self.m.samples += 1;
        self.last_sample_t = t;
        self.obs.on_sample(&s);
        if self.nc > 0 {
            self.obs.on_controller_state(t, xc);
        }
    }

    /// Emits every grid sample in `(t_old, t_new]`, interpolating the loop state with
    /// `interp`; `held` is x_c when the loop state is the plant's alone.
    fn emit_grid<const N: usize>(
        &mut self,
        t_new: f64,
        y_new: &[f64; N],
        held: &[f64],
        u_held: Option<f64>,
        interp: impl Fn(f64) -> [f64; N],
    ) {
        let dt = self.opts.output_interval;
        if dt <= 0.0 {
            return;
        }
        loop {
            let tk = self.next_k as f64 * dt;
            if tk > t_new * (1.0 + 1e-13) || tk > self.opts.t_end * (1.0 + 1e-13) {
                break;
            }
            let close = (tk - t_new).abs() <= 1e-12 * dt.max(t_new.abs());
            let y = if close { *y_new } else { interp(tk) };
            let (x, xc) = split(&y, held);
            self.emit(if close { t_new } else { tk }, &x, xc, u_held);
            self.next_k += 1;
        }
    }

    /// Final sample at the stop time when it is not on the grid.
    fn finish(&mut self, t: f64, x: &[f64; 3], xc: &[f64], u_held: Option<f64>) {
        if self.opts.output_interval > 0.0 && (self.m.samples == 0 || t > self.last_sample_t) {
            self.emit(t, x, xc, u_held);
        }
    }
}

/// The continuous closed loop with stepper `s` until `t_end` or a stop; leaves the counters
/// in `run.m.stats`, returns the final time, loop state and stop reason.
fn continuous<const N: usize, L, R, O, S, F, J>(
    run: &mut Run<'_, L, R, O>,
    mut s: S,
    mut f: F,
    mut jac: J,
    mut stop: Option<StopReason>,
) -> (f64, [f64; N], Option<StopReason>)
where
    L: LoopController + ?Sized,
    R: Reference + ?Sized,
    O: Observer,
    S: Stepper<N>,
    F: FnMut(f64, &[f64; N]) -> [f64; N],
    J: FnMut(f64, &[f64; N], f64) -> Option<Jacobian<N>>,
{
    let t_end = run.opts.t_end;
    while stop.is_none() && s.t() < t_end {
        match s.step_with_jacobian(&mut f, &mut jac, t_end) {
            Ok(info) => {
                let y = *s.y();
                run.emit_grid(info.t_new, &y, &[], None, |t| s.dense(t));
                let (x, xc) = split(&y, &[]);
                stop = run.monitor(info.t_new, &x, xc, None);
            }
            Err(e) => stop = Some(stop_of(e, &run.m)),
        }
    }
    run.m.stats = s.stats();
    (s.t(), *s.y(), stop)
}

/// The exact Jacobian of the closed loop `[θ, ω, V_ap, x_c]` at `(t, y)` by the chain rule
/// from the plant's ∂ẋ/∂(x, V_sp) and the law's partials (`None` when either has none, or
/// a value is not finite). ∂f/∂t goes through the reference: Σ ∂/∂y_d⁽ᵏ⁾ · y_d⁽ᵏ⁺¹⁾, with
/// y_d⁗ a forward difference of y_d‴ over √ε·max(|t|, |h|).
fn loop_jacobian<const N: usize, P, L, R>(
    plant: &P,
    ctrl: &L,
    reference: &R,
    t: f64,
    y: &[f64; N],
    h: f64,
) -> Option<Jacobian<N>>
where
    P: Plant,
    L: LoopController + ?Sized,
    R: Reference + ?Sized,
{
    let nc = N - 3;
    let yd = reference.eval(t);
    let (x, xc) = split(y, &[]);
    let mut g = LoopGradient::default();
    if !ctrl.gradient(xc, &x, &yd, &mut g) {
        return None;
    }
    let pj = plant.jacobian(&x, g.u + plant.bias())?;
    let delta = libm::sqrt(f64::EPSILON) * t.abs().max(h.abs()).max(f64::MIN_POSITIVE);
    let dt = (t + delta) - t;
    let rate = [
        yd[1],
        yd[2],
        yd[3],
        (reference.eval(t + dt)[3] - yd[3]) / dt,
    ];
    let along = |dyd: &[f64; 4]| (0..4).map(|k| dyd[k] * rate[k]).sum::<f64>();
    let mut dy = SMatrix::<f64, N, N>::zeros();
    let mut ft = SVector::<f64, N>::zeros();
    for (i, pi) in pj.iter().enumerate() {
        let b = pi[3];
        for j in 0..3 {
            dy[(i, j)] = pi[j] + b * g.du.dx[j];
        }
        for j in 0..nc {
            dy[(i, 3 + j)] = b * g.du.dxc[j];
        }
        ft[i] = b * along(&g.du.dyd);
    }
    for (r, row) in g.dxc.iter().take(nc).enumerate() {
        for j in 0..3 {
            dy[(3 + r, j)] = row.dx[j];
        }
        for j in 0..nc {
            dy[(3 + r, 3 + j)] = row.dxc[j];
        }
        ft[3 + r] = along(&row.dyd);
    }
    let finite = dy.iter().chain(ft.iter()).all(|v| v.is_finite());
    finite.then_some(Jacobian { dy, dt: ft })
}

/// Why the integrator's error `e` ends the run with metrics `m` so far: at a barrier
/// ([`StopReason::BarrierReached`]) when an error was within [`BARRIER_REACHED`] of its
/// κ at the last checked time.
fn stop_of(e: IntegrateError, m: &Metrics) -> StopReason {
    let at_barrier = m.last_z_over_kappa.iter().any(|r| *r >= BARRIER_REACHED);
    match e {
        IntegrateError::StepSizeUnderflow { .. } | IntegrateError::NonFinite { .. }
            if at_barrier =>
        {
            StopReason::BarrierReached
        }
        IntegrateError::StepSizeUnderflow { .. } => StopReason::StepSizeUnderflow,
        IntegrateError::StepBudgetExhausted { .. } => StopReason::StepBudgetExhausted,
        IntegrateError::NonFinite { .. } => StopReason::NonFinite,
    }
}

fn validate(opts: &SimOptions) -> Result<(), SimError> {
    if !(opts.t_end.is_finite() && opts.t_end > 0.0) {
        return Err(SimError::InvalidOptions("t_end must be finite and > 0"));
    }
    if !opts.output_interval.is_finite() || opts.output_interval < 0.0 {
        return Err(SimError::InvalidOptions(
            "output_interval must be finite and ≥ 0",
        ));
    }
    if let Mode::Sampled { rate_hz, method } = opts.mode {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(SimError::InvalidOptions("rate_hz must be finite and > 0"));
        }
        if matches!(method, SampledMethod::Rk4 { substeps: 0 }) {
            return Err(SimError::InvalidOptions("RK4 substeps must be ≥ 1"));
        }
    }
    Ok(())
}

/// Runs the closed loop of a stateless controller from t = 0 to `opts.t_end` (or until a
/// monitor stops it), sending trace samples to `observer`.
pub fn simulate<P, C, R, O>(
    plant: &P,
    ctrl: &C,
    reference: &R,
    opts: &SimOptions,
    observer: &mut O,
) -> Result<SimResult, SimError>
where
    P: Plant,
    C: Controller,
    R: Reference + ?Sized,
    O: Observer,
{
    validate(opts)?;
    core::<3, _, _, _, _>(plant, &Static(ctrl), reference, opts, observer)
}

/// [`simulate`] for a controller with internal states: the continuous loop integrates
/// `[θ, ω, V_ap, x_c]` together; the sampled loop advances x_c by one RK4 step per sample
/// with the measurement and the reference held, as [`Sampled::step`](crate::Sampled::step)
/// does in firmware.
pub fn simulate_loop<P, L, R, O>(
    plant: &P,
    ctrl: &L,
    reference: &R,
    opts: &SimOptions,
    observer: &mut O,
) -> Result<SimResult, SimError>
where
    P: Plant,
    L: LoopController + ?Sized,
    R: Reference + ?Sized,
    O: Observer,
{
    validate(opts)?;
    match ctrl.states() {
        0 => core::<3, _, _, _, _>(plant, ctrl, reference, opts, observer),
        1 => core::<4, _, _, _, _>(plant, ctrl, reference, opts, observer),
        2 => core::<5, _, _, _, _>(plant, ctrl, reference, opts, observer),
        3 => core::<6, _, _, _, _>(plant, ctrl, reference, opts, observer),
        4 => core::<7, _, _, _, _>(plant, ctrl, reference, opts, observer),
        5 => core::<8, _, _, _, _>(plant, ctrl, reference, opts, observer),
        6 => core::<9, _, _, _, _>(plant, ctrl, reference, opts, observer),
        7 => core::<10, _, _, _, _>(plant, ctrl, reference, opts, observer),
        8 => core::<11, _, _, _, _>(plant, ctrl, reference, opts, observer),
        _ => Err(SimError::InvalidOptions(
            "the controller has more internal states than MAX_CONTROLLER_STATES",
        )),
    }
}

/// The plant's step-control options widened to the loop state: x_c,i gets the absolute
/// tolerance rtol·scale_i.
fn widen<const N: usize, L: LoopController + ?Sized>(
    o: &Dp45Options<3>,
    ctrl: &L,
) -> Dp45Options<N> {
    let mut atol = [0.0; N];
    for (i, a) in atol.iter_mut().enumerate() {
        *a = if i < 3 {
            o.atol[i]
        } else {
            o.rtol * ctrl.state_scale(i - 3).abs().max(f64::MIN_POSITIVE)
        };
    }
    Dp45Options {
        rtol: o.rtol,
        atol,
        h_init: o.h_init,
        h_min: o.h_min,
        h_max: o.h_max,
        max_steps: o.max_steps,
        safety: o.safety,
        fac_min: o.fac_min,
        fac_max: o.fac_max,
        beta: o.beta,
    }
}

/// One RK4 step of `dt` of the controller's state with the measurement `x` and the
/// reference `yd` held (what [`Sampled::step`](crate::Sampled::step) does in firmware).
fn advance_controller<L: LoopController + ?Sized>(
    ctrl: &L,
    xc: &mut [f64],
    x: &[f64; 3],
    yd: &[f64; 4],
    dt: f64,
) {
    crate::law::rk4_advance(xc, dt, |s, d| ctrl.state_derivative(s, x, yd, d));
}

#[expect(
    clippy::too_many_lines,
    reason = "over the 150-line rule; to be split along its seams"
)]
fn core<const N: usize, P, L, R, O>(
    plant: &P,
    ctrl: &L,
    reference: &R,
    opts: &SimOptions,
    observer: &mut O,
) -> Result<SimResult, SimError>
where
    P: Plant,
    L: LoopController + ?Sized,
    R: Reference + ?Sized,
    O: Observer,
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    let nc = N - 3;
    let mut xc0 = [0.0; MAX_CONTROLLER_STATES];
    ctrl.initial_state(&mut xc0[..nc]);
    let (x0, out0) = initial_loop(
        plant,
        ctrl,
        &xc0[..nc],
        reference,
        opts.start,
        opts.theta_range,
    )?;
    let kappa = ctrl.kappa();
    let mut run = Run {
        ctrl,
        reference,
        obs: observer,
        opts,
        kappa,
        nc,
        m: Metrics::new(),
        next_k: 0,
        last_sample_t: f64::NEG_INFINITY,
        rms_acc: 0.0,
        rms_prev: None,
    };
    let vb = plant.bias();
    let mut dp_opts = opts.dp45;
    dp_opts.max_steps = opts.max_steps;

    let mut stop = run.monitor(0.0, &x0, &xc0[..nc], None);
    run.emit_grid(0.0, &x0, &xc0[..nc], None, |_| x0);
    let mut xc_final = xc0;
    let (t_final, x_final, u_last) = match opts.mode {
        Mode::Continuous => {
            let mut y0 = [0.0; N];
            y0[..3].copy_from_slice(&x0);
            y0[3..].copy_from_slice(&xc0[..nc]);
            let f = |t: f64, y: &[f64; N]| {
                let yd = reference.eval(t);
                let (x, xc) = split(y, &[]);
                let u = ctrl.control(xc, &x, &yd).u;
                let dx = plant.rhs(&x, u + vb);
                let mut dy = [0.0; N];
                dy[..3].copy_from_slice(&dx);
                ctrl.state_derivative(xc, &x, &yd, &mut dy[3..]);
                dy
            };
            let wide = widen::<N, L>(&dp_opts, ctrl);
            let exact =
                |t: f64, y: &[f64; N], h: f64| loop_jacobian(plant, ctrl, reference, t, y, h);
            let fd = |_: f64, _: &[f64; N], _: f64| None;
            let (t, y, s) = match opts.integrator.rosenbrock() {
                None => continuous(&mut run, Dp45::new(wide, 0.0, y0), f, fd, stop),
                Some((m, exact_jacobian)) => {
                    let hermite = opts.integrator.hermite_dense();
                    let s = Rodas::with_method(m, wide, 0.0, y0).with_hermite_dense(hermite);
                    if exact_jacobian {
                        continuous(&mut run, s, f, exact, stop)
                    } else {
                        continuous(&mut run, s, f, fd, stop)
                    }
                }
            };
            stop = s;
            xc_final[..nc].copy_from_slice(&y[3..]);
            (t, [y[0], y[1], y[2]], None)
        }
        Mode::Sampled { rate_hz, method } => {
            let period = 1.0 / rate_hz;
            let mut t = 0.0;
            let mut x = x0;
            let mut xc = xc0;
            let mut stats = Stats::default();
            let mut dp = Dp45::new(dp_opts, 0.0, x0);
            let mut j: u64 = 0;
            let mut u_last = None;
            while stop.is_none() && t < opts.t_end {
                let (_, out) = run.eval(t, &x, &xc[..nc]);
                let u = out.u;
                u_last = Some(u);
                if !u.is_finite() {
                    stop = Some(StopReason::NonFinite);
                    break;
                }
                let t_next = ((j + 1) as f64 * period).min(opts.t_end);
                // The controller's next state, from the sample at t (firmware's step()).
                let mut xc_next = xc;
                if nc > 0 {
                    let yd = reference.eval(t);
                    advance_controller(ctrl, &mut xc_next[..nc], &x, &yd, t_next - t);
                }
                let held = &xc[..nc];
                let mut f = |_t: f64, x: &[f64; 3]| plant.rhs(x, u + vb);
                match method {
                    SampledMethod::Rk4 { substeps } => {
                        let n = substeps as u64;
                        let h = (t_next - t) / n as f64;
                        let mut k1 = f(t, &x);
                        stats.rhs_evals += 1;
                        for i in 0..n {
                            if stats.accepted >= opts.max_steps {
                                stop = Some(StopReason::StepBudgetExhausted);
                                break;
                            }
                            let t1 = if i + 1 == n { t_next } else { t + h };
                            let x1 = rk4_step_with(&mut f, t, &x, &k1, t1 - t);
                            let k1n = f(t1, &x1);
                            stats.accepted += 1;
                            stats.rhs_evals += 4;
                            let (t0c, x0c, k0c) = (t, x, k1);
                            run.emit_grid(t1, &x1, held, Some(u), |s| {
                                hermite(t0c, &x0c, &k0c, t1, &x1, &k1n, s)
                            });
                            t = t1;
                            x = x1;
                            k1 = k1n;
                            stop = run.monitor(t, &x, held, Some(u));
                            if stop.is_some() {
                                break;
                            }
                        }
                    }
                    SampledMethod::Dp45 => {
                        dp.reset(t, x);
                        while stop.is_none() && dp.t() < t_next {
                            match dp.step(&mut f, t_next) {
                                Ok(info) => {
                                    let xn = *dp.y();
                                    run.emit_grid(info.t_new, &xn, held, Some(u), |s| dp.dense(s));
                                    stop = run.monitor(info.t_new, &xn, held, Some(u));
                                }
                                Err(e) => stop = Some(stop_of(e, &run.m)),
                            }
                        }
                        t = dp.t();
                        x = *dp.y();
                    }
                }
                if stop.is_none() {
                    xc = xc_next;
                }
                j += 1;
            }
            if method == SampledMethod::Dp45 {
                stats = dp.stats();
            }
            run.m.stats = stats;
            xc_final = xc;
            (t, x, u_last)
        }
    };
    run.finish(t_final, &x_final, &xc_final[..nc], u_last);
    let span = run.rms_prev.map_or(0.0, |(t, _)| t);
    run.m.rms_error = if span > 0.0 {
        libm::sqrt(run.rms_acc / span)
    } else {
        0.0
    };
    Ok(SimResult {
        stop_reason: stop.unwrap_or(StopReason::Completed),
        t_final,
        x0,
        x_final,
        z0: out0.z,
        z0_inside: inside_barrier(&out0.z, &kappa),
        alpha2_0: out0.alpha2,
        kappa,
        controller_states: nc,
        xc_final,
        metrics: run.m,
    })
}
