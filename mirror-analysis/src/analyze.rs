//! Static analyses of a device: the one-electrode pull-in, the biased static voltage–angle
//! curve, spring softening by the bias, and the paper's Fig. 5 (dynamic range of the static
//! control against the bias).
//!
//! No torque balance is written here: every static quantity is evaluated from the design's
//! statics program (`Design::statics`, `mirror_codegen::statics`), which the actuator stage
//! derives with the fixed electrode's voltage V_B as an input: the static v_ap = −f2/g2 at
//! ω = 0, the stiffness −J·∂ω̇/∂θ with V_ap held, and with V_ap = V_B. For the paper's layout
//! that is the balance kθ = (C0/2)(γ′(θ)V_ap² − γ′(−θ)V_B²) (paper-corrections §3, §4, §13);
//! for a one-sided layout (no fixed electrode) the V_B terms are absent.
//! - γ is used as declared by the device (not normalised to γ(0) = 1, paper-corrections §1);
//! - the pull-in is the classic one: one electrode, no bias, static (the statics at V_B = 0);
//!   the values are the model's, not the paper's measured ~1°/~280 V (paper-corrections §12).
//!
//! The γ family θ ↦ [γ, γ′, γ″, γ‴] (compiled or interpreted) is used only for γ itself:
//! the touch angles and γ at rest.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use mirror_codegen::design::{Design, Params};
use mirror_runtime::plot::{panels_svg, Panel};
use mirror_symbolic::Evaluator;
use serde_json::{json, Value};

/// The γ family θ ↦ [γ, γ′, γ″, γ‴], shareable between threads.
pub type Family<'a> = &'a (dyn Fn(f64) -> [f64; 4] + Sync);

/// The statics (θ, V_B) ↦ [v_ap*, held stiffness, stiffness at V_ap = V_B, softening per
/// V_B²] (`mirror_codegen::statics::STATICS_OUTPUTS`), shareable between threads.
pub type Statics<'a> = &'a (dyn Fn(f64, f64) -> [f64; 4] + Sync);

/// Points of the static curve over the operating range (in the JSON output).
pub const STATIC_CURVE_POINTS: usize = 201;
/// Points of the operating-range grid each bias of the sweep is evaluated on.
pub const SWEEP_GRID_POINTS: usize = 1001;
/// Points of the one-electrode curve over (0, θ_limit) kept for the plot.
pub const ONE_ELECTRODE_POINTS: usize = 400;
/// Step of the scan for the first non-finite γ family value, rad.
const LIMIT_SCAN_STEP: f64 = 1e-4;
/// Grid of the bracketing scans inside (0, 0.99·θ_limit).
const BRACKET_SCAN_POINTS: usize = 4000;

/// The parameters the static analyses need (SI units, angles in rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StaticParams {
    /// Torsional stiffness k, N·m/rad.
    pub k: f64,
    /// Capacitance scale C0, F.
    pub c0: f64,
    /// Bias V_B on the negative electrode, V.
    pub v_bias: f64,
    /// Lower end of the operating range, rad.
    pub theta_min: f64,
    /// Upper end of the operating range, rad.
    pub theta_max: f64,
    /// Whether the layout has a fixed (bias) electrode (one-sided: no).
    pub bias_electrode: bool,
}

impl From<&Params> for StaticParams {
    fn from(p: &Params) -> Self {
        StaticParams {
            k: p.k,
            c0: p.c0,
            v_bias: p.v_bias,
            theta_min: p.theta_min,
            theta_max: p.theta_max,
            bias_electrode: p.bias_electrode,
        }
    }
}

/// The biases of the Fig. 5 sweep: `steps` values evenly spaced over [from, to], V.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BiasSweep {
    /// First bias, V.
    pub from: f64,
    /// Last bias, V.
    pub to: f64,
    /// Number of biases (1: only `from`).
    pub steps: usize,
}

impl Default for BiasSweep {
    fn default() -> Self {
        BiasSweep {
            from: 0.0,
            to: 300.0,
            steps: 31,
        }
    }
}

impl BiasSweep {
    /// The biases of the sweep, in order.
    pub fn biases(&self) -> Vec<f64> {
        linspace(self.from, self.to, self.steps)
    }
}

/// The one-electrode, unbiased, static pull-in point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PullIn {
    /// Pull-in angle, where γ′(θ) = θγ″(θ), rad.
    pub angle_rad: f64,
    /// Pull-in voltage √(2kθ/(C0γ′(θ))) at that angle, V.
    pub voltage_v: f64,
    /// Angle over the touch angle (Degani's normalised form), when the touch angle is known.
    pub normalized_angle: Option<f64>,
}

/// The static V_ap(θ) holding each θ of the operating range at a bias.
#[derive(Clone, Debug, PartialEq)]
pub struct StaticCurve {
    /// Bias, V.
    pub bias_v: f64,
    /// Angles, rad (evenly spaced over [θ_min, θ_max]).
    pub theta_rad: Vec<f64>,
    /// V_ap at each angle, V; `None` where no real V_ap holds the angle.
    pub vap_v: Vec<Option<f64>>,
}

impl StaticCurve {
    /// The angles that cannot be held at this bias (no real V_ap), rad.
    pub fn infeasible_angles(&self) -> Vec<f64> {
        self.theta_rad
            .iter()
            .zip(&self.vap_v)
            .filter(|(_, v)| v.is_none())
            .map(|(t, _)| *t)
            .collect()
    }
}

/// One bias of the Fig. 5 sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepPoint {
    /// Bias, V.
    pub bias_v: f64,
    /// min u over the feasible angles of the grid, V (`None`: no feasible angle).
    pub u_min_v: Option<f64>,
    /// max u over the feasible angles of the grid, V.
    pub u_max_v: Option<f64>,
    /// max u − min u, V.
    pub u_dynamic_range_v: Option<f64>,
    /// Grid angles with no real static V_ap at this bias.
    pub infeasible_count: usize,
}

/// The biased pull-in: where the static equilibrium at the bias (V_ap held) loses stability.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BiasedPullIn {
    /// Angle, rad.
    pub angle_rad: f64,
    /// Static V_ap there, V.
    pub vap_v: f64,
}

/// All static analyses of one device.
#[derive(Clone, Debug, PartialEq)]
pub struct Analysis {
    /// The parameters used.
    pub params: StaticParams,
    /// [γ, γ′, γ″, γ‴] at θ = 0.
    pub gamma_at_zero: [f64; 4],
    /// First θ > 0 where the family stops being finite (touch), rad; `None` if none below π/2.
    pub touch_angle_rad: Option<f64>,
    /// The same for the mirror image: first θ > 0 where the family at −θ stops being finite.
    pub touch_angle_negative_rad: Option<f64>,
    /// One-electrode, unbiased pull-in (`None` if γ′ = θγ″ has no root before touch).
    pub pull_in: Option<PullIn>,
    /// One-electrode, unbiased static curve (θ, V) over (0, 0.99·θ_limit), for the plot.
    pub one_electrode_curve: Vec<(f64, f64)>,
    /// The static curve at the device's bias.
    pub static_curve: StaticCurve,
    /// Where the biased static equilibrium (V_ap held) loses stability, at the device's bias.
    pub biased_pull_in: Option<BiasedPullIn>,
    /// k_eff/k = 1 − C0·V_B²·γ″(0)/k at the device's bias.
    pub k_eff_over_k: f64,
    /// Bias where k_eff = 0, V (`None` if γ″(0) ≤ 0: no softening).
    pub critical_bias_v: Option<f64>,
    /// Interval around 0 where, with V_ap = V_B held, the net torque's slope stays positive, rad
    /// (`None` if k_eff ≤ 0 at the bias).
    pub open_loop_stable_range_rad: Option<[f64; 2]>,
    /// Fig. 5, one entry per bias (empty for a layout without a fixed electrode).
    pub bias_sweep: Vec<SweepPoint>,
}

fn linspace(from: f64, to: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![from],
        _ => (0..n)
            .map(|i| {
                if i == n - 1 {
                    to
                } else {
                    from + (to - from) * i as f64 / (n - 1) as f64
                }
            })
            .collect(),
    }
}

fn finite4(v: &[f64; 4]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Bisection on a bracket with `pred(lo)` true and `pred(hi)` false; returns the last point
/// where `pred` holds (to machine precision).
fn bisect(mut lo: f64, mut hi: f64, pred: impl Fn(f64) -> bool) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if pred(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// The first θ > 0 where `family(sign·θ)` is not finite, scanning (0, π/2) then bisecting.
fn first_nonfinite(family: Family, sign: f64) -> Option<f64> {
    let ok = |t: f64| finite4(&family(sign * t));
    let n = (std::f64::consts::FRAC_PI_2 / LIMIT_SCAN_STEP) as usize;
    let mut prev = 0.0;
    for i in 1..n {
        let t = i as f64 * LIMIT_SCAN_STEP;
        if !ok(t) {
            return Some(bisect(prev, t, ok));
        }
        prev = t;
    }
    None
}

/// The first root in (a, b) of `f`, where f(a⁺) > 0: scans `points` grid cells for the first
/// point where f > 0 fails, then bisects. `None` if f > 0 on the whole grid or fails at once.
fn first_loss(a: f64, b: f64, points: usize, f: impl Fn(f64) -> bool) -> Option<f64> {
    let mut prev = None;
    for i in 1..=points {
        let t = a + (b - a) * i as f64 / points as f64;
        if f(t) {
            prev = Some(t);
        } else {
            return prev.map(|p| bisect(p, t, &f));
        }
    }
    None
}

/// Runs `f` over `items` in order, on scoped threads over chunks of at least `min_chunk`.
fn par_map<T: Sync, R: Send>(items: &[T], min_chunk: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunk = items.len().div_ceil(threads.max(1)).max(min_chunk).max(1);
    if threads <= 1 || items.len() <= chunk {
        return items.iter().map(&f).collect();
    }
    let f = &f;
    std::thread::scope(|s| {
        let handles: Vec<_> = items
            .chunks(chunk)
            .map(|c| s.spawn(move || c.iter().map(f).collect::<Vec<R>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    })
}

/// V_ap from V_ap², `None` if not real.
fn real_sqrt(v2: f64) -> Option<f64> {
    (v2.is_finite() && v2 >= 0.0).then(|| v2.sqrt())
}

/// The one-electrode, unbiased static pull-in (touch angle `limit`, if known): where the
/// stiffness of the static equilibrium at V_B = 0 first vanishes.
pub fn pull_in(statics: Statics, limit: Option<f64>) -> Option<PullIn> {
    let end = 0.99 * limit.unwrap_or(std::f64::consts::FRAC_PI_2);
    let stable = |t: f64| statics(t, 0.0)[1] > 0.0;
    let angle = first_loss(0.0, end, BRACKET_SCAN_POINTS, stable)?;
    let voltage = real_sqrt(statics(angle, 0.0)[0])?;
    Some(PullIn {
        angle_rad: angle,
        voltage_v: voltage,
        normalized_angle: limit.map(|l| angle / l),
    })
}

/// The static curve at bias `vb` on `points` angles over [θ_min, θ_max].
pub fn static_curve(statics: Statics, p: &StaticParams, vb: f64, points: usize) -> StaticCurve {
    let theta = linspace(p.theta_min, p.theta_max, points);
    let vap = par_map(&theta, 256, |&t| real_sqrt(statics(t, vb)[0]));
    StaticCurve {
        bias_v: vb,
        theta_rad: theta,
        vap_v: vap,
    }
}

/// The Fig. 5 sweep: for each bias, u(θ) = V_ap(θ) − V_B on [`SWEEP_GRID_POINTS`] angles of
/// the operating range, min/max over the feasible ones (plus u = −V_B at a feasibility
/// boundary crossed between grid angles, where V_ap = 0). Parallel when the work is large;
/// `progress(done, total)` is called after each bias (in completion order).
pub fn bias_sweep(
    statics: Statics,
    p: &StaticParams,
    sweep: &BiasSweep,
    progress: Progress,
) -> Vec<SweepPoint> {
    let grid = linspace(p.theta_min, p.theta_max, SWEEP_GRID_POINTS);
    let biases = sweep.biases();
    let done = AtomicUsize::new(0);
    let n = biases.len();
    let min_chunk = (1usize << 14) / grid.len().max(1);
    par_map(&biases, min_chunk.max(1), |&vb| {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        let mut infeasible = 0;
        let mut prev: Option<f64> = None;
        for &t in &grid {
            let v2 = statics(t, vb)[0];
            // Between grid angles where V_ap² changes sign, V_ap = 0 (u = −V_B) holds the
            // boundary angle of the feasible set: include it, so the range does not depend on
            // how close a grid angle happens to come to that boundary.
            if let Some(q) = prev {
                if v2.is_finite() && (q < 0.0) != (v2 < 0.0) {
                    lo = lo.min(-vb);
                    hi = hi.max(-vb);
                }
            }
            prev = v2.is_finite().then_some(v2);
            match real_sqrt(v2) {
                Some(v) => {
                    let u = v - vb;
                    lo = lo.min(u);
                    hi = hi.max(u);
                }
                None => infeasible += 1,
            }
        }
        progress(done.fetch_add(1, Ordering::Relaxed) + 1, n);
        let any = lo <= hi;
        SweepPoint {
            bias_v: vb,
            u_min_v: any.then_some(lo),
            u_max_v: any.then_some(hi),
            u_dynamic_range_v: any.then_some(hi - lo),
            infeasible_count: infeasible,
        }
    })
}

/// A progress callback `(done, total)`, shareable between threads.
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// A [`Progress`] that reports nothing.
pub fn no_progress(_done: usize, _total: usize) {}

/// All static analyses of a device given its γ family (compiled or interpreted, for the
/// touch angles and γ at rest) and its statics program; silent.
pub fn analyze(family: Family, statics: Statics, p: &StaticParams, sweep: &BiasSweep) -> Analysis {
    analyze_with_progress(family, statics, p, sweep, &no_progress)
}

/// [`analyze`], calling `progress(done, total)` after each bias of the sweep.
pub fn analyze_with_progress(
    family: Family,
    statics: Statics,
    p: &StaticParams,
    sweep: &BiasSweep,
    progress: Progress,
) -> Analysis {
    let g0 = family(0.0);
    let touch = first_nonfinite(family, 1.0);
    let touch_neg = first_nonfinite(family, -1.0);
    let pull = pull_in(statics, touch);

    let end = 0.99 * touch.unwrap_or(p.theta_max.abs().max(f64::MIN_POSITIVE));
    let one_electrode_curve = (1..=ONE_ELECTRODE_POINTS)
        .map(|i| {
            let t = end * i as f64 / ONE_ELECTRODE_POINTS as f64;
            let v = real_sqrt(statics(t, 0.0)[0]).unwrap_or(f64::NAN);
            (t, v)
        })
        .collect();

    let vb = p.v_bias;
    let curve = static_curve(statics, p, vb, STATIC_CURVE_POINTS);

    // Spring softening: the stiffness at θ = 0 with V_ap = V_B, k_eff = k − s·V_B², against
    // k (the stiffness at V_B = 0); a bias electrode softens the spring until k_eff = 0.
    let k_rest = statics(0.0, 0.0)[2];
    let k_eff_over_k = statics(0.0, vb)[2] / k_rest;
    let softening = statics(0.0, 1.0)[3];
    let critical_bias_v =
        (p.bias_electrode && softening > 0.0).then(|| (k_rest / softening).sqrt());
    let slope = |t: f64| statics(t, vb)[2];
    let both = touch
        .unwrap_or(std::f64::consts::FRAC_PI_2)
        .min(touch_neg.unwrap_or(std::f64::consts::FRAC_PI_2));
    let open_loop_stable_range_rad = (k_eff_over_k > 0.0).then(|| {
        let side = |sign: f64| {
            first_loss(0.0, both, BRACKET_SCAN_POINTS, |t| slope(sign * t) > 0.0).unwrap_or(both)
        };
        [-side(-1.0), side(1.0)]
    });

    // Biased pull-in: with V_ap held at its static value, the slope
    // k − (C0/2)(γ″(θ)V_ap² + γ″(−θ)V_B²) of the net restoring torque reaches 0.
    let biased_pull_in = if k_eff_over_k > 0.0 {
        let end = 0.99 * touch.unwrap_or(std::f64::consts::FRAC_PI_2);
        let held = |t: f64| statics(t, vb)[1] > 0.0;
        first_loss(0.0, end, BRACKET_SCAN_POINTS, held).and_then(|t| {
            real_sqrt(statics(t, vb)[0]).map(|v| BiasedPullIn {
                angle_rad: t,
                vap_v: v,
            })
        })
    } else {
        None
    };

    Analysis {
        params: *p,
        gamma_at_zero: g0,
        touch_angle_rad: touch,
        touch_angle_negative_rad: touch_neg,
        pull_in: pull,
        one_electrode_curve,
        static_curve: curve,
        biased_pull_in,
        k_eff_over_k,
        critical_bias_v,
        open_loop_stable_range_rad,
        // Without a fixed electrode there is no bias to sweep (V_B changes nothing).
        bias_sweep: if p.bias_electrode {
            bias_sweep(statics, p, sweep, progress)
        } else {
            Vec::new()
        },
    }
}

/// A thread-safe γ family over an interpreted design: a pool of evaluators, one per thread
/// in use.
pub struct InterpretedFamily {
    template: Evaluator,
    pool: Mutex<Vec<Evaluator>>,
}

impl InterpretedFamily {
    /// Prepares the evaluator of `design.family`.
    pub fn new(design: &Design) -> Self {
        InterpretedFamily {
            template: Evaluator::new(&design.family),
            pool: Mutex::new(Vec::new()),
        }
    }

    /// [γ, γ′, γ″, γ‴] at θ.
    pub fn eval(&self, theta: f64) -> [f64; 4] {
        let popped = self.pool.lock().ok().and_then(|mut p| p.pop());
        let mut ev = popped.unwrap_or_else(|| self.template.clone());
        let mut out = [0.0; 4];
        ev.eval(&[theta], &mut out);
        if let Ok(mut p) = self.pool.lock() {
            p.push(ev);
        }
        out
    }
}

/// A thread-safe statics program over an interpreted design ([`Statics`]): a pool of
/// evaluators of `design.statics`, one per thread in use.
pub struct InterpretedStatics {
    template: Evaluator,
    pool: Mutex<Vec<Evaluator>>,
}

impl InterpretedStatics {
    /// Prepares the evaluator of `design.statics`.
    pub fn new(design: &Design) -> Self {
        InterpretedStatics {
            template: Evaluator::new(&design.statics),
            pool: Mutex::new(Vec::new()),
        }
    }

    /// The statics at θ and bias V_B.
    pub fn eval(&self, theta: f64, vb: f64) -> [f64; 4] {
        let popped = self.pool.lock().ok().and_then(|mut p| p.pop());
        let mut ev = popped.unwrap_or_else(|| self.template.clone());
        let mut out = [0.0; 4];
        ev.eval(&[theta, vb], &mut out);
        if let Ok(mut p) = self.pool.lock() {
            p.push(ev);
        }
        out
    }
}

/// [`analyze`] for a derived design, on its interpreted γ family, statics and parameters.
pub fn analyze_design(design: &Design, sweep: &BiasSweep) -> Analysis {
    let fam = InterpretedFamily::new(design);
    let st = InterpretedStatics::new(design);
    let f = |t: f64| fam.eval(t);
    let s = |t: f64, vb: f64| st.eval(t, vb);
    analyze(&f, &s, &StaticParams::from(&design.params), sweep)
}

fn num(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

fn opt(x: Option<f64>) -> Value {
    x.map_or(Value::Null, num)
}

impl Analysis {
    /// The analysis as JSON (non-finite and missing values as `null`).
    pub fn to_json(&self) -> Value {
        let p = &self.params;
        let pull = self.pull_in.map_or(Value::Null, |pi| {
            json!({
                "angle_rad": num(pi.angle_rad),
                "angle_deg": num(pi.angle_rad.to_degrees()),
                "voltage_v": num(pi.voltage_v),
                "normalized_angle": opt(pi.normalized_angle),
            })
        });
        let biased = self.biased_pull_in.map_or(
            Value::Null,
            |b| json!({"angle_rad": num(b.angle_rad), "vap_v": num(b.vap_v)}),
        );
        let sw = &self.bias_sweep;
        let conventions = if p.bias_electrode {
            "gamma as declared (not normalised); positive electrode torque \
                (C0/2) gamma'(theta) V_ap^2, negative electrode -(C0/2) gamma'(-theta) V_B^2; \
                pull-in: one electrode, no bias, static"
        } else {
            "gamma as declared (not normalised); one-sided layout: electrode torque \
                (C0/2) gamma'(theta) V_ap^2, no fixed electrode (V_B = 0, no bias sweep); \
                pull-in: one electrode, no bias, static"
        };
        json!({
            "conventions": conventions,
            "params": {
                "k": num(p.k), "c0": num(p.c0), "v_bias": num(p.v_bias),
                "theta_min_rad": num(p.theta_min), "theta_max_rad": num(p.theta_max),
            },
            "gamma_at_zero": self.gamma_at_zero.iter().map(|&x| num(x)).collect::<Vec<_>>(),
            "touch_angle_rad": opt(self.touch_angle_rad),
            "touch_angle_negative_rad": opt(self.touch_angle_negative_rad),
            "pull_in": pull,
            "static_curve": {
                "bias_v": num(self.static_curve.bias_v),
                "theta_rad": self.static_curve.theta_rad.iter().map(|&x| num(x)).collect::<Vec<_>>(),
                "vap_v": self.static_curve.vap_v.iter().map(|&x| opt(x)).collect::<Vec<_>>(),
                "infeasible_angles_rad": self.static_curve.infeasible_angles().into_iter().map(num).collect::<Vec<_>>(),
            },
            "biased_pull_in": biased,
            "k_eff_over_k": num(self.k_eff_over_k),
            "critical_bias_v": opt(self.critical_bias_v),
            "open_loop_stable_range_rad": self.open_loop_stable_range_rad
                .map_or(Value::Null, |[lo, hi]| json!([num(lo), num(hi)])),
            "bias_sweep": {
                "bias_v": sw.iter().map(|s| num(s.bias_v)).collect::<Vec<_>>(),
                "u_min_v": sw.iter().map(|s| opt(s.u_min_v)).collect::<Vec<_>>(),
                "u_max_v": sw.iter().map(|s| opt(s.u_max_v)).collect::<Vec<_>>(),
                "u_dynamic_range_v": sw.iter().map(|s| opt(s.u_dynamic_range_v)).collect::<Vec<_>>(),
                "infeasible_count": sw.iter().map(|s| s.infeasible_count).collect::<Vec<_>>(),
            },
        })
    }

    /// The sweep point with the smallest dynamic range among biases where every angle is
    /// feasible (the minimum of Fig. 5).
    pub fn min_dynamic_range(&self) -> Option<SweepPoint> {
        self.bias_sweep
            .iter()
            .filter(|s| s.infeasible_count == 0 && s.u_dynamic_range_v.is_some())
            .min_by(|a, b| {
                let (x, y) = (a.u_dynamic_range_v, b.u_dynamic_range_v);
                x.unwrap_or(f64::NAN).total_cmp(&y.unwrap_or(f64::NAN))
            })
            .copied()
    }
}

/// Writes the bias sweep as CSV (`bias_v,u_min_v,u_max_v,u_dynamic_range_v,infeasible_count`;
/// missing values empty).
pub fn write_csv(a: &Analysis, mut w: impl std::io::Write) -> std::io::Result<()> {
    writeln!(
        w,
        "bias_v,u_min_v,u_max_v,u_dynamic_range_v,infeasible_count"
    )?;
    let f = |x: Option<f64>| x.map_or(String::new(), |x| format!("{x}"));
    for s in &a.bias_sweep {
        writeln!(
            w,
            "{},{},{},{},{}",
            s.bias_v,
            f(s.u_min_v),
            f(s.u_max_v),
            f(s.u_dynamic_range_v),
            s.infeasible_count
        )?;
    }
    Ok(())
}

fn error_svg(msg: &str) -> String {
    let esc = msg
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;");
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"600\" height=\"60\">\
         <text x=\"10\" y=\"30\">{esc}</text></svg>"
    )
}

/// The static voltage–angle curves: the one-electrode V(θ) over (0, θ_limit) with the pull-in
/// point marked, and the biased V_ap(θ) over the operating range at the device's bias
/// (angles in degrees).
pub fn static_curve_svg(a: &Analysis) -> String {
    let one: Vec<(f64, f64)> = a
        .one_electrode_curve
        .iter()
        .map(|&(t, v)| (t.to_degrees(), v))
        .collect();
    let biased: Vec<(f64, f64)> = a
        .static_curve
        .theta_rad
        .iter()
        .zip(&a.static_curve.vap_v)
        .map(|(&t, v)| (t.to_degrees(), v.unwrap_or(f64::NAN)))
        .collect();
    let mut panel = Panel::new("Static voltage-angle curves", "theta (deg)", "voltage (V)")
        .with("one electrode, V_B = 0", one);
    if let Some(pi) = a.pull_in {
        let (t, v) = (pi.angle_rad.to_degrees(), pi.voltage_v);
        panel = panel.with(
            format!("pull-in {t:.3} deg, {v:.1} V"),
            vec![(t, 0.0), (t, v), (0.0, v)],
        );
    }
    panel = panel.with(
        format!("V_ap at V_B = {:.0} V", a.static_curve.bias_v),
        biased,
    );
    let infeasible = a.static_curve.infeasible_angles().len();
    if infeasible > 0 {
        panel.title = format!("{} ({infeasible} angles infeasible at V_B)", panel.title);
    }
    panels_svg(&[panel], (1, 1), (900, 600)).unwrap_or_else(|e| error_svg(&e.to_string()))
}

/// Fig. 5: the dynamic range max u − min u of the static control against the bias, over the
/// sweep's biases (the x axis is the sweep); biases where some angle of the range is
/// infeasible are drawn as a separate series. The design bias V_B is marked by a dashed line
/// (when inside the sweep) and the minimum over the all-feasible biases by a labelled dot.
pub fn fig5_svg(a: &Analysis) -> String {
    let pts = |all_feasible: bool| -> Vec<(f64, f64)> {
        a.bias_sweep
            .iter()
            .filter(|s| (s.infeasible_count == 0) == all_feasible)
            .filter_map(|s| s.u_dynamic_range_v.map(|r| (s.bias_v, r)))
            .collect()
    };
    let mut panel = Panel::new(
        "Dynamic range of the control signal vs. bias (Fig. 5)",
        "bias V_B (V)",
        "max u - min u (V)",
    )
    .with("all angles feasible", pts(true));
    let partial = pts(false);
    if !partial.is_empty() {
        panel = panel.with("some angles infeasible", partial);
    }
    // An invisible point at 0 V so the y axis starts at zero.
    if let Some(s) = a.bias_sweep.first() {
        panel = panel.with("", vec![(s.bias_v, 0.0)]);
    }
    let vb = a.params.v_bias;
    let (lo, hi) = a
        .bias_sweep
        .iter()
        .map(|s| s.bias_v)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), b| {
            (l.min(b), h.max(b))
        });
    if lo <= vb && vb <= hi {
        panel = panel.with_vline(vb, format!("design V_B = {vb} V"));
    }
    if let Some(m) = a.min_dynamic_range() {
        if let Some(r) = m.u_dynamic_range_v {
            panel = panel.with_point(
                m.bias_v,
                r,
                format!("minimum {r:.1} V at V_B = {} V", m.bias_v),
            );
        }
    }
    panels_svg(&[panel], (1, 1), (900, 600)).unwrap_or_else(|e| error_svg(&e.to_string()))
}
