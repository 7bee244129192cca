//! Plausibility checks: values the schema accepts that cannot be what was meant (usually a
//! unit slip), reported at the key that most likely holds the mistake, and warnings for
//! names the expressions never use.

use mirror_symbolic::{Evaluator, Program};

use crate::design::{Design, DesignError, GainSource, Params};
use crate::spec::{DeviceSpec, InertiaInput};

mod physics;
mod warnings;

pub use physics::{slip_error, unit_slips, Group, Physics, Probe, Slip};

/// A state of the barrier domain at which the control law is not finite.
#[derive(Clone, Debug, PartialEq)]
pub struct LawSample {
    /// The controller inputs (θ, ω, V_ap, y_d, ẏ_d, ÿ_d, y_d‴).
    pub inputs: [f64; 7],
    /// The first non-finite output (`u`, `z1`, …, `alpha2`).
    pub output: &'static str,
    /// Its value.
    pub value: f64,
    /// What u must be at this state when it is a static state (V_ap − V_B: the amplifier
    /// holds V_ap), if the failure is a wrong u rather than a non-finite output.
    pub expected: Option<f64>,
}

/// Largest rate × sampling period at which the sampled controller keeps its continuous-time
/// accuracy (ZOH on u, one RK4 step of x_c per sample with the measurement held). Measured on
/// the built-in rectangular mirror under the flatness law (r·T = 0.47) with an extended-state
/// observer, sampled at 200 kHz on the 0 → 0.5° → 0 set-points: ω_o·T = 0.47 tracks to
/// 3.3e-5 rad, 0.50 to 6.4e-5 rad, 0.79 to 2.3e-4 rad, and at 1.26 the set-point is lost. The
/// error grows with the measurement's hold over the sample, not with RK4's own accuracy
/// (RK4 is unstable only beyond |λT| = 2.785).
pub const MAX_RATE_TIMES_PERIOD: f64 = 0.6;

/// Largest one-electrode holding voltage that is plausible for an electrostatic micro-mirror, V.
const MAX_PLAUSIBLE_VOLTAGE: f64 = 1e5;

/// Plausible stiffness of a torsional micro-mirror's hinges, N·m/rad: from a soft polysilicon
/// beam (1e-12) to a millimetre scanner's bulk-silicon torsion bar (1e-3), with margin.
const PLAUSIBLE_K: [f64; 2] = [1e-15, 1e-1];

/// Plausible natural frequency, rad/s: from a slow thermal scanner (0.16 Hz) to a 160 MHz
/// resonator, beyond any torsional mirror.
const PLAUSIBLE_OMEGA_N: [f64; 2] = [1.0, 1e9];

/// Largest plausible damping ratio: a squeeze-film damped plate at atmospheric pressure
/// reaches ζ of a few tens.
const MAX_PLAUSIBLE_ZETA: f64 = 1e3;

/// Fastest plausible controller sample rate, Hz: no MCU or FPGA loop runs at 10 GHz.
pub const MAX_PLAUSIBLE_SAMPLE_RATE: f64 = 1e10;

/// Smallest margin between θ_max and the touch angle, relative to the touch angle: closer,
/// the gap has all but closed and γ′…γ‴ (∝ 1/(θ_t − θ)^k) leave any useful range.
const MIN_TOUCH_MARGIN: f64 = 1e-3;

/// Largest error of u at a static state, relative to the larger of V_ap, V_B and 1 V.
const STATIC_U_TOLERANCE: f64 = 1e-3;

/// Evaluates the control law (u, z, α2) over the operating range at the static states
/// (ω = 0, V_ap holding θ at the bias, y_d = θ), at the states with z_i = ±κ_i/2 around them,
/// (for a law with barriers, `barrier_domain`), and at rest (θ = 0, ω = 0, V_ap = V_B; with a bias electrode); returns the first state where an output is not
/// finite. Angles where no static V_ap exists are reported by the static check instead.
pub(crate) fn law_non_finite(
    mut controller: impl FnMut(&[f64; 7], &mut [f64; 5]),
    static_vap2: &Program,
    p: &Params,
    c: [f64; 3],
    barrier_domain: bool,
) -> Option<LawSample> {
    let mut st = Evaluator::new(static_vap2);
    let names = crate::design::CONTROLLER_OUTPUTS;
    let mut out = [0.0; 5];
    let mut probe = |x: [f64; 7], out: &mut [f64; 5]| -> Option<LawSample> {
        controller(&x, out);
        out.iter().position(|v| !v.is_finite()).map(|i| LawSample {
            inputs: x,
            output: names[i],
            value: out[i],
            expected: None,
        })
    };
    // At a static state (ω = 0, y_d = θ, V_ap holding θ) every z_i is 0 up to rounding and
    // the law must command V_sp = V_ap: u = V_ap − V_B. Gains or states so large that the
    // law's arithmetic amplifies rounding errors into volts fail here.
    let static_u = |x: [f64; 7], u: f64| -> Option<LawSample> {
        let want = x[2] - p.v_bias;
        let scale = x[2].abs().max(p.v_bias.abs()).max(1.0);
        ((u - want).abs() > STATIC_U_TOLERANCE * scale).then_some(LawSample {
            inputs: x,
            output: "u",
            value: u,
            expected: Some(want),
        })
    };
    // Rest is an operating state only with a bias electrode (one-sided, V_ap = 0 holds
    // θ = 0 and the drive gain vanishes there: the range check names that instead).
    if p.bias_electrode {
        let rest = [0.0, 0.0, p.v_bias, 0.0, 0.0, 0.0, 0.0];
        if let Some(s) = probe(rest, &mut out) {
            return Some(s);
        }
        if let Some(s) = static_u(rest, out[0]) {
            return Some(s);
        }
    }
    let n = 32;
    let half = p.kappa.map(|k| 0.5 * k);
    // A law that keeps the errors inside the barriers must be finite there; another law is
    // probed at the static states only.
    let offsets: &[f64] = if barrier_domain {
        &[0.0, -1.0, 1.0]
    } else {
        &[0.0]
    };
    for i in 0..=n {
        let th = p.theta_min + (p.theta_max - p.theta_min) * i as f64 / n as f64;
        let v2 = st.eval_vec(&[th])[0];
        if !(v2.is_finite() && v2 > 0.0) {
            continue;
        }
        for &s1 in offsets {
            // z1 = θ − y_d; α1 = −c1 z1 + ẏ_d with ẏ_d = 0; z2 = ω − α1.
            let z1 = s1 * half[0];
            let yd = th - z1;
            for &s2 in offsets {
                let om = -c[0] * z1 + s2 * half[1];
                // α2 does not depend on V_ap: read it at the static V_ap, then place z3.
                let x = [th, om, v2.sqrt(), yd, 0.0, 0.0, 0.0];
                if let Some(s) = probe(x, &mut out) {
                    return Some(s);
                }
                if s1 == 0.0 && s2 == 0.0 {
                    if let Some(s) = static_u(x, out[0]) {
                        return Some(s);
                    }
                }
                let alpha2 = out[4];
                for &s3 in offsets {
                    let vap2 = alpha2 + s3 * half[2];
                    if vap2 > 0.0 {
                        let x = [th, om, vap2.sqrt(), yd, 0.0, 0.0, 0.0];
                        if let Some(s) = probe(x, &mut out) {
                            return Some(s);
                        }
                    }
                }
            }
        }
    }
    None
}

/// The `[measurement]` keys of the sensors' noise σ on θ, ω and V_ap.
pub const NOISE_KEYS: [&str; 3] = ["noise_theta", "noise_omega", "noise_vap"];

/// Why a sensor's noise σ (`which`: 0 θ, 1 ω, 2 V_ap) cannot be meant, against the largest
/// plausible `bounds` ([`Design::noise_bounds`]); `None` when it is plausible or absent.
pub fn noise_error(sigma: Option<f64>, which: usize, bounds: [f64; 3]) -> Option<String> {
    let s = sigma?;
    let (what, unit, scale) = [
        ("θ", "rad", "the whole operating range θ_max − θ_min"),
        (
            "ω",
            "rad/s",
            "the range times ω_n, the fastest ω a swing across it reaches",
        ),
        (
            "V_ap",
            "V",
            "the largest voltage the amplifier holds on the range (or V_B)",
        ),
    ][which];
    (!(s.is_finite() && s >= 0.0 && s < bounds[which])).then(|| {
        format!(
            "a noise σ on {what} of {s:e} {unit} is not a sensor's: it must be finite, ≥ 0 and \
             below {scale}, {:.3e} {unit}",
            bounds[which]
        )
    })
}

/// Identifiers in an expression text (names, not numbers).
fn identifiers(text: &str) -> Vec<&str> {
    text.split(|ch: char| !(ch.is_ascii_alphanumeric() || ch == '_'))
        .filter(|w| w.chars().next().is_some_and(|c| !c.is_ascii_digit()))
        .collect()
}

/// The geometry parameters and helpers reachable from `roots` (expression texts), through
/// helpers.
pub(super) fn reachable<'a>(
    spec: &'a DeviceSpec,
    roots: &[&'a str],
) -> std::collections::BTreeSet<&'a str> {
    let mut seen = std::collections::BTreeSet::new();
    let mut stack: Vec<&str> = roots.iter().flat_map(|t| identifiers(t)).collect();
    while let Some(name) = stack.pop() {
        if !seen.insert(name) {
            continue;
        }
        if let Some(h) = spec.helpers.iter().find(|h| h.name == name) {
            stack.extend(identifiers(&h.value.text));
        }
    }
    seen
}

/// The geometry parameters γ depends on (directly or through helpers), in file order.
pub fn gamma_parameters(spec: &DeviceSpec) -> Vec<(&str, f64)> {
    let used = reachable(spec, &[spec.capacitance.gamma.text.as_str()]);
    spec.geometry
        .iter()
        .filter(|p| used.contains(p.name.as_str()))
        .map(|p| (p.name.as_str(), p.value))
        .collect()
}

impl Design {
    fn error_at(&self, key: &str, message: String) -> DesignError {
        DesignError {
            key: key.to_string(),
            message,
            location: self.spec.location(key).map(|l| (l.line, l.column)),
        }
    }

    /// The key `mechanics.<name>` the spec writes for a derived mechanical quantity.
    fn mechanics_key(&self, name: &str) -> String {
        let given = format!("mechanics.{name}");
        if self.spec.locations.contains_key(&given) {
            return given;
        }
        match name {
            "zeta" => "mechanics.b".into(),
            "omega_n" => "mechanics.j".into(),
            _ => given,
        }
    }

    /// The largest noise σ on θ, ω and V_ap a sensor of this device can have: the operating
    /// range, the range times ω_n, and the largest of V_B and the static V_ap on the range.
    pub fn noise_bounds(&self) -> [f64; 3] {
        let p = &self.params;
        let range = p.theta_max - p.theta_min;
        let mut st = Evaluator::new(&self.static_vap2);
        let n = 64;
        let vmax = (0..=n)
            .map(|i| st.eval_vec(&[p.theta_min + range * i as f64 / n as f64])[0])
            .filter(|v2| v2.is_finite() && *v2 > 0.0)
            .fold(p.v_bias.abs(), |m, v2| m.max(v2.sqrt()));
        [range, range * p.omega_n, vmax]
    }

    /// Values the schema accepts that no working device has, each judged on its own (not
    /// through what it does to the law), at its own key: a stiffness, natural frequency,
    /// damping or sample rate outside any micro-mirror's, a zero bias, a θ_max at the touch
    /// angle, a κ1 wider than the range, a bias beyond any amplifier. When any of these
    /// fails, the derived checks (the law's arithmetic, the gain conditions, the statics)
    /// fail because of it and would blame other keys, so only these are reported.
    pub fn value_errors(&self) -> Vec<DesignError> {
        let mut v = Vec::new();
        let p = &self.params;
        let window = |v: &mut Vec<DesignError>,
                      key: &str,
                      what: &str,
                      x: f64,
                      unit: &str,
                      w: [f64; 2],
                      why: &str| {
            let unit = if unit.is_empty() {
                String::new()
            } else {
                format!(" {unit}")
            };
            let side = if x < w[0] {
                format!(
                    "below the smallest plausible for a micro-mirror, {:e}{unit}",
                    w[0]
                )
            } else if x > w[1] {
                format!(
                    "above the largest plausible for a micro-mirror, {:e}{unit}",
                    w[1]
                )
            } else {
                return;
            };
            v.push(self.error_at(
                key,
                format!("{what} = {x:e}{unit} is {side} ({why}); values are SI"),
            ));
        };
        window(
            &mut v,
            "mechanics.k",
            "k",
            p.k,
            "N·m/rad",
            PLAUSIBLE_K,
            "the range spans soft polysilicon hinges to a millimetre scanner's torsion bar",
        );
        window(
            &mut v,
            &self.mechanics_key("omega_n"),
            "ω_n",
            p.omega_n,
            "rad/s",
            PLAUSIBLE_OMEGA_N,
            "the range spans a slow thermal scanner to a 160 MHz resonator",
        );
        window(
            &mut v,
            &self.mechanics_key("zeta"),
            "ζ",
            p.zeta,
            "",
            [0.0, MAX_PLAUSIBLE_ZETA],
            "squeeze-film damping in air stays at a few tens",
        );
        if let Some(rate) = self.spec.controller.sample_rate_hz {
            window(
                &mut v,
                "controller.sample_rate_hz",
                "`sample_rate_hz`",
                rate,
                "Hz",
                [0.0, MAX_PLAUSIBLE_SAMPLE_RATE],
                "no MCU or FPGA loop runs faster",
            );
        }
        let bounds = self.noise_bounds();
        for (i, name) in NOISE_KEYS.iter().enumerate() {
            if let Some(e) = noise_error(self.spec.measurement.noise[i], i, bounds) {
                v.push(self.error_at(&format!("measurement.{name}"), e));
            }
        }
        if let Some(hz) = self.spec.observer.as_ref().and_then(|o| o.bandwidth_hz) {
            window(
                &mut v,
                "observer.bandwidth_hz",
                "the observer's `bandwidth_hz`",
                hz,
                "Hz",
                [0.0, MAX_PLAUSIBLE_SAMPLE_RATE],
                "no sampled observer runs faster",
            );
        }
        if p.bias_electrode && p.v_bias == 0.0 {
            v.push(self.error_at(
                &self.spec.bias_key(),
                "V_B = 0: the fixed electrode pulls nothing, so the flat position θ = 0 is held \
                 by V_ap = 0, where the drive gain g3 = ∂v̇_ap/∂V_sp vanishes (the laws divide \
                 by it) and no θ < 0 can be held; give the bias electrode a voltage > 0"
                    .to_string(),
            ));
        }
        if let Some(t) = self.checks.touch_angle {
            let margin = t - p.theta_max;
            if margin >= 0.0 && margin < MIN_TOUCH_MARGIN * t {
                v.push(self.error_at(
                    "operation.theta_max",
                    format!(
                        "θ_max = {} rad is {margin:.3e} rad ({:.2e} of it) below the touch angle \
                         θ_t = {t:.9e} rad ({:.4}°): the gap has all but closed there and γ′…γ‴ \
                         grow like 1/(θ_t − θ)^k; keep θ_max at least {}% of θ_t below it",
                        p.theta_max,
                        margin / t,
                        t.to_degrees(),
                        MIN_TOUCH_MARGIN * 100.0
                    ),
                ));
            }
        }
        let range = p.theta_max - p.theta_min;
        if p.kappa[0] >= range {
            v.push(self.error_at(
                "controller.kappa",
                format!(
                    "κ1 = {} rad ({:.4}°) is at least the whole operating range [{:.4}°, {:.4}°] \
                     ({:.4}°): κ1 bounds the tracking error z1 = θ − y_d and is in rad \
                     (0.2° is 0.0035 rad)",
                    p.kappa[0],
                    p.kappa[0].to_degrees(),
                    p.theta_min.to_degrees(),
                    p.theta_max.to_degrees(),
                    range.to_degrees()
                ),
            ));
        }
        if p.v_bias > MAX_PLAUSIBLE_VOLTAGE {
            v.push(self.error_at(
                &self.spec.bias_key(),
                format!(
                    "V_B = {:e} V is beyond any micro-mirror amplifier (> {MAX_PLAUSIBLE_VOLTAGE:e} V); the law's arithmetic on V_B² loses all precision",
                    p.v_bias
                ),
            ));
        }
        v
    }

    /// Values that cannot be what was meant, judged through what they do (a unit slip,
    /// usually), at the key most likely at fault: a physical group outside what micro-mirrors
    /// have ([`Design::physics_error`]), a θ_min the bias cannot reach, and a control law that is
    /// not finite at admissible states (gains or states that overflow f64). Reported with
    /// the other failures, in file order.
    pub fn plausibility_errors(&self) -> Vec<DesignError> {
        let mut v = Vec::new();
        if let Some(e) = self.physics_error() {
            v.push(e);
        }
        if let Some(e) = self.theta_min_error() {
            v.push(e);
        }
        if let Some(s) = &self.checks.law_non_finite {
            v.push(self.law_error(s));
        }
        v
    }

    /// A θ_min in rad so far below 0 that even V_ap = 0 cannot hold it (the bias electrode
    /// alone pulls less than the spring), while the same number in degrees could be held:
    /// degrees written in a rad key.
    fn theta_min_error(&self) -> Option<DesignError> {
        let p = &self.params;
        if self.checks.infeasible_static_angles == 0 || p.theta_min >= 0.0 {
            return None;
        }
        let mut st = Evaluator::new(&self.static_vap2);
        let mut held = |th: f64| {
            let v2 = st.eval_vec(&[th])[0];
            v2.is_finite() && v2 >= 0.0
        };
        let n = 512;
        // Every positive angle must be held: otherwise it is not θ_min that is off.
        if (1..=n).any(|i| !held(p.theta_max * i as f64 / n as f64)) {
            return None;
        }
        // The most negative angle reachable from θ = 0 through held angles.
        let mut reach = 0.0;
        for i in 1..=n {
            let th = p.theta_min * i as f64 / n as f64;
            if !held(th) {
                break;
            }
            reach = th;
        }
        // A unit slip when the same number in degrees could be held: otherwise it is the
        // bias that is too low (the static check says so).
        let in_rad = self.spec.locations.contains_key("operation.theta_min");
        if reach <= p.theta_min || !in_rad || p.theta_min.to_radians() < reach {
            return None;
        }
        let hint = format!(
            "; `theta_min` is in rad: if {}° was meant, write `theta_min_deg = {}`",
            p.theta_min, p.theta_min
        );
        Some(self.error_at(
            "operation.theta_min",
            format!(
                "θ_min = {} rad ({:.4}°) is beyond the most negative angle the bias can hold \
                 statically from the flat position, {:.4}° at V_B = {} V (past it the bias \
                 electrode alone pulls less than the spring){hint}",
                p.theta_min,
                p.theta_min.to_degrees(),
                reach.to_degrees(),
                p.v_bias
            ),
        ))
    }

    /// The key most likely at fault for a non-finite control law: the parameter farthest
    /// beyond a plausible magnitude for a micro-mirror (gains, bias, ω_n, κ, R, Cp, C0).
    fn law_error(&self, s: &LawSample) -> DesignError {
        let p = &self.params;
        let g = &self.gains;
        let cmax = g.c.iter().copied().fold(0.0, f64::max);
        let gains_key = match g.source {
            GainSource::Given => "controller.c",
            GainSource::Synthesised => "controller.sigma",
        };
        let inertia_key = match self.spec.mechanics.inertia_input {
            InertiaInput::OmegaN => "mechanics.omega_n",
            InertiaInput::J => "mechanics.j",
        };
        let bias_key = self.spec.bias_key();
        // (key, what, value, unit, plausible largest value)
        let candidates = [
            (gains_key, "the largest gain max c_i", cmax, "1/s", 1e12),
            (bias_key.as_str(), "V_B", p.v_bias, "V", 1e5),
            (inertia_key, "ω_n", p.omega_n, "rad/s", 1e10),
            ("controller.kappa", "κ2", p.kappa[1], "rad/s", 1e6),
            ("controller.kappa", "κ3", p.kappa[2], "V²", 1e10),
            ("electrical.r", "1/R", 1.0 / p.r, "1/Ω", 1e6),
            ("electrical.cp", "Cp", p.cp, "F", 1.0),
            ("capacitance.c0", "1/C0", 1.0 / p.c0, "1/F", 1e20),
            ("mechanics.k", "k", p.k, "N·m/rad", 1e3),
        ];
        let (mut key, what, value, unit, max) = candidates
            .iter()
            .copied()
            .max_by(|a, b| (a.2 / a.4).log10().total_cmp(&(b.2 / b.4).log10()))
            .expect("candidates");
        // Synthesised gains are large because of what (18)–(26) are fed: extreme σ's, a tiny
        // J in (26) (c3 ∝ C0|γ′|max/(4J)), or κ ratios (c1 ∝ κ2²/κ1², c2 ∝ κ3²/κ2²).
        let mut gain_hint = String::new();
        if key == gains_key && g.source == GainSource::Synthesised {
            let sigma_extreme = g.sigma.iter().any(|s| *s < 1e-3 || *s > 1.0 - 1e-3);
            if sigma_extreme {
                gain_hint = format!(
                    " (c = [{:e}, {:e}, {:e}] from σ = [{:?}, {:?}]: σ near 0 or 1 makes (18)–(26) \
                     demand huge gains)",
                    g.c[0], g.c[1], g.c[2], g.sigma[0], g.sigma[1]
                );
            } else if g.c[2] >= g.c[0]
                && g.c[2] >= g.c[1]
                && !(PLAUSIBLE_OMEGA_N[0]..=PLAUSIBLE_OMEGA_N[1]).contains(&p.omega_n)
            {
                // Only an implausible ω_n makes J the culprit ([`Design::value_errors`]
                // reports it first); otherwise the κ's drive (18)–(26).
                key = inertia_key;
                gain_hint = format!(
                    " (c3 from (26) ∝ C0|γ′|max/(4J) with J = k/ω_n² = {:e} kg·m², ω_n = {:e} rad/s)",
                    p.j, p.omega_n
                );
            } else {
                key = "controller.kappa";
                gain_hint = format!(
                    " (c = [{:e}, {:e}, {:e}] from (18)–(26), which grow with the κ ratios \
                     κ2²/κ1² and κ3²/κ2², κ = [{}, {}, {}])",
                    g.c[0], g.c[1], g.c[2], p.kappa[0], p.kappa[1], p.kappa[2]
                );
            }
        }
        let [th, om, vap, yd, ..] = s.inputs;
        let what_fails = match s.expected {
            Some(want) => format!(
                "u = {:e} V at a static state where it must be V_ap − V_B = {want:e} V, so the \
                 law's arithmetic amplifies rounding errors into volts",
                s.value
            ),
            None => format!("{} = {} (not finite)", s.output, s.value),
        };
        let beyond = if value > max {
            format!("far beyond a plausible {max:e} {unit}")
        } else {
            "the largest relative to a plausible value".to_string()
        };
        self.error_at(
            key,
            format!(
                "the control law breaks down in f64 arithmetic: {what_fails} (θ = {th:.6e} rad, \
                 ω = {om:.6e} rad/s, V_ap = {vap:.6e} V, y_d = {yd:.6e} rad); {what} = {value:e} \
                 {unit} is {beyond}{gain_hint}"
            ),
        )
    }
}
