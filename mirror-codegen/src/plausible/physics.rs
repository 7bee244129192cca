//! Plausibility from physics: the groups a MEMS engineer checks on a new device (C0, the
//! voltage that holds θ_max, the bias against it, the amplifier's time constant against the
//! mechanics, how much the range moves the capacitance), each with a window that real
//! torsional micro-mirrors fall in. When a group is outside its window, the unit slip that
//! explains it is searched for: one key (or every length of the geometry at once) scaled by
//! a power of 10³ (µm, mm, nF, µN·m, …) that brings every group back inside. The key is named
//! with the unit it was probably written in.

use mirror_symbolic::series::PointEval;
use mirror_symbolic::Graph;

use crate::design::{build_expressions, Design, DesignError};
use crate::spec::{C0Spec, DeviceSpec};

/// The values the groups are computed from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Physics {
    /// C0, F.
    pub c0: f64,
    /// |γ′(θ_max)|.
    pub dgamma: f64,
    /// Hinge stiffness k, N·m/rad.
    pub k: f64,
    /// Natural frequency ω_n, rad/s.
    pub omega_n: f64,
    /// Amplifier output resistance R, Ω.
    pub r: f64,
    /// Output plus parasitic capacitance Cp, F.
    pub cp: f64,
    /// Bias V_B, V.
    pub v_bias: f64,
    /// Whether a fixed electrode holds V_B.
    pub bias_electrode: bool,
    /// θ_max, rad.
    pub theta_max: f64,
}

/// One group: its value and the windows real devices fall in.
#[derive(Clone, Debug, PartialEq)]
pub struct Group {
    /// Short name (`C0`, `V_hold`, `V_B/V_hold`, `ω_n·τ_e`, `θ_max·γ′`).
    pub name: &'static str,
    /// Its value.
    pub value: f64,
    /// Outside this window the device is refused.
    pub error: [f64; 2],
    /// Outside this window (inside `error`) the device gets a warning.
    pub warn: [f64; 2],
    /// The group in words, with its value and unit.
    pub what: String,
    /// The unit of the windows (empty for a ratio).
    pub unit: &'static str,
    /// The key blamed when no unit slip explains the group.
    pub key: &'static str,
}

impl Group {
    fn inside(&self, w: [f64; 2]) -> bool {
        self.value.is_finite() && self.value >= w[0] && self.value <= w[1]
    }

    /// Inside the refusal window.
    pub fn plausible(&self) -> bool {
        self.inside(self.error)
    }

    /// Inside the warning window.
    pub fn typical(&self) -> bool {
        self.inside(self.warn)
    }

    fn window_text(&self, w: [f64; 2]) -> String {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        match (w[0] > 0.0, w[1].is_finite()) {
            (true, true) => format!("{:e} to {:e}{unit}", w[0], w[1]),
            (false, _) => format!("at most {:e}{unit}", w[1]),
            (true, false) => format!("at least {:e}{unit}", w[0]),
        }
    }
}

impl Physics {
    /// The voltage one electrode needs, without bias, to hold θ_max against the spring:
    /// √(2kθ/(C0 |γ′(θ)|)).
    pub fn v_hold(&self) -> f64 {
        (2.0 * self.k * self.theta_max / (self.c0 * self.dgamma)).sqrt()
    }

    /// The groups, in a fixed order.
    pub fn groups(&self) -> Vec<Group> {
        let v_hold = self.v_hold();
        let tau = self.r * (self.cp + self.c0);
        let mut g = vec![
            Group {
                name: "C0",
                value: self.c0,
                // A micro-mirror's electrode: 0.01 fF (a 10 µm plate at 100 µm) to 1 nF
                // (a centimetre plate at 1 µm).
                error: [1e-17, 1e-8],
                warn: [1e-16, 1e-9],
                what: format!("C0 = {:.3e} F", self.c0),
                key: "capacitance.c0",
                unit: "F",
            },
            Group {
                name: "V_hold",
                value: v_hold,
                // From a few volts (soft hinges, narrow gaps) to the kilovolts of thick-gap
                // scanners; beyond 1e5 V no amplifier exists.
                error: [1e-3, 1e5],
                warn: [0.1, 3e3],
                what: format!(
                    "holding θ_max = {:.4}° statically needs {v_hold:.3e} V on one electrode \
                     (√(2kθ/(C0 γ′(θ))) with γ′(θ_max) = {:.3e}, C0 = {:.4e} F, k = {} N·m/rad)",
                    self.theta_max.to_degrees(),
                    self.dgamma,
                    self.c0,
                    short(self.k)
                ),
                key: "mechanics.k",
                unit: "V",
            },
            Group {
                name: "ω_n·τ_e",
                value: self.omega_n * tau,
                // The amplifier must follow the mirror: τ_e = R(Cp + C0) at most a few
                // mechanical time constants.
                error: [0.0, 1e3],
                warn: [0.0, 30.0],
                what: format!(
                    "the amplifier's time constant R·(Cp + C0) = {tau:.3e} s is {:.3e} times \
                     the mechanical 1/ω_n = {:.3e} s",
                    self.omega_n * tau,
                    1.0 / self.omega_n
                ),
                key: "electrical.r",
                unit: "",
            },
            Group {
                name: "θ_max·γ′",
                value: self.theta_max * self.dgamma,
                // The range moves the capacitance by θ_max·γ′(θ_max), about θ_max over the
                // touch angle: below 1e-5 the gap or the plate is off by decades.
                error: [1e-5, f64::INFINITY],
                warn: [1e-3, f64::INFINITY],
                what: format!(
                    "over the range the capacitance moves by θ_max·γ′(θ_max) = {:.3e} of C0",
                    self.theta_max * self.dgamma
                ),
                key: "capacitance.gamma",
                unit: "",
            },
        ];
        g.push(Group {
            name: "R",
            value: self.r,
            // An amplifier's output resistance: below 1 Ω or above 10 MΩ is another unit.
            error: [0.0, f64::INFINITY],
            warn: [1.0, 1e7],
            what: format!("the amplifier's output resistance R = {} Ω", short(self.r)),
            key: "electrical.r",
            unit: "Ω",
        });
        if self.bias_electrode {
            g.push(Group {
                name: "V_B/V_hold",
                value: self.v_bias / v_hold,
                // Past the critical bias (about V_hold) the flat position is unstable; a
                // bias many times the holding voltage pulls the mirror in on its own.
                error: [0.0, 30.0],
                warn: [0.0, 10.0],
                what: format!(
                    "V_B = {} V is {:.3e} times the {v_hold:.3e} V that holds θ_max",
                    self.v_bias,
                    self.v_bias / v_hold
                ),
                key: "operation.v_bias",
                unit: "",
            });
        }
        g
    }
}

/// The kind of a key, for the units it is usually slipped in and its typical SI magnitude.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Length,
    Permittivity,
    Stiffness,
    Resistance,
    Capacitance,
    OutputCapacitance,
    Voltage,
}

impl Kind {
    /// A typical SI magnitude of a torsional micro-mirror's value of this kind.
    fn typical(self) -> f64 {
        match self {
            Kind::Length => 1e-4,
            Kind::Permittivity => 8.85e-12,
            Kind::Stiffness => 1e-6,
            Kind::Resistance => 1e2,
            Kind::Capacitance => 1e-13,
            // The amplifier's output and the wiring, not the electrode: 100 pF to 1 µF.
            Kind::OutputCapacitance => 1e-8,
            Kind::Voltage => 1e2,
        }
    }

    /// The factors a value of this kind is slipped by (the number written times the factor
    /// is the SI value), with the unit that explains each.
    fn slips(self) -> &'static [(f64, &'static str)] {
        match self {
            Kind::Length => &[(1e-6, "µm"), (1e-3, "mm"), (1e-9, "nm"), (1e-2, "cm")],
            Kind::Permittivity => &[(1e-12, "pF/m"), (1e-6, "µF/m"), (1e-9, "nF/m")],
            Kind::Stiffness => &[(1e-6, "µN·m/rad"), (1e-9, "nN·m/rad"), (1e-3, "mN·m/rad")],
            Kind::Resistance => &[(1e3, "kΩ"), (1e6, "MΩ"), (1e-3, "mΩ")],
            Kind::Capacitance | Kind::OutputCapacitance => {
                &[(1e-15, "fF"), (1e-12, "pF"), (1e-9, "nF"), (1e-6, "µF")]
            }
            Kind::Voltage => &[(1e3, "kV"), (1e-3, "mV")],
        }
    }
}

/// A unit slip that explains the device's physics: the keys scaled, their kind's unit, the
/// factor.
#[derive(Clone, Debug, PartialEq)]
pub struct Slip {
    /// The keys (`geometry.d`, or every length of the geometry), in file order.
    pub keys: Vec<String>,
    /// Their values as written.
    pub values: Vec<f64>,
    /// The factor from the written number to SI.
    pub factor: f64,
    /// The unit the numbers were probably written in.
    pub unit: &'static str,
    /// The groups with the slip undone.
    pub groups: Vec<Group>,
}

/// Geometry parameter names read as a permittivity rather than a length.
fn is_permittivity(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    (n.starts_with("eps") || n.starts_with("epsilon") || n == "e0") && !n.contains("_r")
}

/// What the physics of a spec look like, computed from its expressions without deriving a
/// design (so that an edited copy is cheap to judge, and a spec whose γ breaks down inside
/// the range can still be judged).
#[derive(Clone, Debug, PartialEq)]
pub struct Probe {
    /// The groups' inputs; `None` when C0 or γ′(θ_max) is not a finite positive number.
    pub physics: Option<Physics>,
    /// γ and γ′ finite at every probed angle of the range (the origin aside), C0 > 0.
    pub finite: bool,
    /// Probed angles of the range where no static V_ap holds θ.
    pub infeasible: usize,
}

/// Angles probed over the range.
const PROBE_POINTS: usize = 64;

impl Probe {
    /// Probes `spec`: C0, γ and γ′ over the range, the static V_ap² of the layout (one
    /// amplifier electrode, a fixed mirror image at V_B or none) and the groups' inputs.
    pub fn new(spec: &DeviceSpec) -> Self {
        let bad = Probe {
            physics: None,
            finite: false,
            infeasible: PROBE_POINTS + 1,
        };
        let mut g = Graph::new();
        let Ok((gamma, c0, _)) =
            build_expressions(spec, &mut g, crate::actuator::Quantities::Values)
        else {
            return bad;
        };
        if !(c0.is_finite() && c0 > 0.0) {
            return bad;
        }
        let p = crate::actuator::params(spec, c0);
        let theta = g.symbol("theta");
        let dgamma = g.derivative(gamma, theta);
        let mut pe = PointEval::new(&g, &[gamma, dgamma], theta);
        let range = p.theta_max - p.theta_min;
        // γ/γ(0) on request; γ is often 0/0 at 0, so γ(0) is read just beside it.
        let scale = if spec.capacitance.normalize {
            1.0 / pe.eval(1e-6 * range.max(1e-9))[0]
        } else {
            1.0
        };
        let v_fixed = if p.bias_electrode { p.v_bias } else { 0.0 };
        let mut finite = scale.is_finite();
        let mut infeasible = 0;
        for i in 0..=PROBE_POINTS {
            let th = p.theta_min + range * i as f64 / PROBE_POINTS as f64;
            if th.abs() < 1e-3 * range {
                continue;
            }
            let here = pe.eval(th);
            let mirrored = pe.eval(-th)[1] * scale;
            let (gm, dg) = (here[0] * scale, here[1] * scale);
            finite &= gm.is_finite() && dg.is_finite();
            // k θ = C0/2 (γ′(θ) V_ap² − γ′(−θ) V_f²).
            let v2 = (2.0 * p.k * th / c0 + mirrored * v_fixed * v_fixed) / dg;
            if !(v2.is_finite() && v2 >= 0.0) {
                infeasible += 1;
            }
        }
        let dg_max = (pe.eval(p.theta_max)[1] * scale).abs();
        let physics = (dg_max.is_finite() && dg_max > 0.0).then_some(Physics {
            c0,
            dgamma: dg_max,
            k: p.k,
            omega_n: p.omega_n,
            r: p.r,
            cp: p.cp,
            v_bias: p.v_bias,
            bias_electrode: p.bias_electrode,
            theta_max: p.theta_max,
        });
        Probe {
            physics,
            finite,
            infeasible,
        }
    }

    /// The groups, when the physics could be computed.
    pub fn groups(&self) -> Vec<Group> {
        self.physics.map(|p| p.groups()).unwrap_or_default()
    }

    /// Everything a working device has: finite γ, every angle held, every group plausible.
    pub fn sound(&self) -> bool {
        self.finite
            && self.infeasible == 0
            && self.physics.is_some()
            && self.groups().iter().all(Group::plausible)
    }
}

/// Every single-key unit slip of `spec` (and every length of the geometry slipped at once)
/// whose undoing gives a sound device ([`Probe::sound`]), the likeliest first: the fewest
/// groups left outside their warning windows, then the values moved furthest towards a
/// micro-mirror's typical magnitudes. A slip that moves its values away from them is never
/// one.
pub fn unit_slips(spec: &DeviceSpec) -> Vec<Slip> {
    let kind_of = |name: &str| {
        if is_permittivity(name) {
            Kind::Permittivity
        } else {
            Kind::Length
        }
    };
    // A geometry slip is judged by how it moves every value of its kind, so that one length
    // read as µm does not win over every length read as µm.
    let kind_count = |kind: Kind| {
        spec.geometry
            .iter()
            .filter(|p| kind_of(&p.name) == kind)
            .count()
            .max(1)
    };
    let mut out: Vec<(Slip, usize, f64)> = Vec::new();
    let mut try_slip =
        |keys: Vec<String>, values: Vec<f64>, kind: Kind, edit: &dyn Fn(&mut DeviceSpec, f64)| {
            for &(factor, unit) in kind.slips() {
                let t = kind.typical().log10();
                let dist = |v: f64| (v.abs().max(f64::MIN_POSITIVE).log10() - t).abs();
                let moved: f64 = values.iter().map(|&v| dist(v * factor) - dist(v)).sum();
                let cost = if keys[0].starts_with("geometry.") {
                    moved / kind_count(kind) as f64
                } else {
                    moved
                };
                if cost >= 0.0 {
                    continue;
                }
                let mut s = spec.clone();
                edit(&mut s, factor);
                let probe = Probe::new(&s);
                if !probe.sound() {
                    continue;
                }
                let groups = probe.groups();
                let atypical = groups.iter().filter(|g| !g.typical()).count();
                out.push((
                    Slip {
                        keys: keys.clone(),
                        values: values.clone(),
                        factor,
                        unit,
                        groups,
                    },
                    atypical,
                    cost,
                ));
            }
        };
    for (i, p) in spec.geometry.iter().enumerate() {
        try_slip(
            vec![format!("geometry.{}", p.name)],
            vec![p.value],
            kind_of(&p.name),
            &|s, f| s.geometry[i].value *= f,
        );
    }
    let lengths: Vec<usize> = (0..spec.geometry.len())
        .filter(|&i| kind_of(&spec.geometry[i].name) == Kind::Length)
        .collect();
    if lengths.len() > 1 {
        try_slip(
            lengths
                .iter()
                .map(|&i| format!("geometry.{}", spec.geometry[i].name))
                .collect(),
            lengths.iter().map(|&i| spec.geometry[i].value).collect(),
            Kind::Length,
            &|s, f| {
                for &i in &lengths {
                    s.geometry[i].value *= f;
                }
            },
        );
    }
    if let C0Spec::Value(c0) = spec.capacitance.c0 {
        try_slip(
            vec!["capacitance.c0".into()],
            vec![c0],
            Kind::Capacitance,
            &|s, f| s.capacitance.c0 = C0Spec::Value(c0 * f),
        );
    }
    if spec.locations.contains_key("mechanics.k") {
        try_slip(
            vec!["mechanics.k".into()],
            vec![spec.mechanics.k],
            Kind::Stiffness,
            &|s, f| {
                // J (or ω_n) as given stays; k scales and what is derived from it follows.
                let m = &mut s.mechanics;
                m.k *= f;
                match m.inertia_input {
                    crate::spec::InertiaInput::OmegaN => m.j = m.k / (m.omega_n * m.omega_n),
                    crate::spec::InertiaInput::J => m.omega_n = (m.k / m.j).sqrt(),
                }
            },
        );
    }
    try_slip(
        vec!["electrical.r".into()],
        vec![spec.electrical.r],
        Kind::Resistance,
        &|s, f| s.electrical.r *= f,
    );
    try_slip(
        vec!["electrical.cp".into()],
        vec![spec.electrical.cp],
        Kind::OutputCapacitance,
        &|s, f| s.electrical.cp *= f,
    );
    if spec.fixed_electrode().is_some() {
        try_slip(
            vec![spec.bias_key()],
            vec![spec.operation.v_bias],
            Kind::Voltage,
            &|s, f| s.operation.v_bias *= f,
        );
    }
    out.sort_by(|a, b| a.1.cmp(&b.1).then(a.2.total_cmp(&b.2)));
    out.into_iter().map(|(s, ..)| s).collect()
}

/// When `spec` (whose probe is `probe`) is not sound and a unit slip explains it, the error
/// at the slip's key: `what` (what went wrong, in words) followed by the slip.
pub fn slip_error(spec: &DeviceSpec, probe: &Probe, what: &str) -> Option<DesignError> {
    if probe.sound() {
        return None;
    }
    let slip = unit_slips(spec).into_iter().next()?;
    let key = slip.keys[0].clone();
    Some(DesignError {
        location: spec.location(&key).map(|l| (l.line, l.column)),
        message: format!("{what}: {}", slip.describe()),
        key,
    })
}

impl Design {
    /// The device's physics groups' inputs, from its spec ([`Probe`]).
    pub fn physics(&self) -> Option<Physics> {
        Probe::new(&self.spec).physics
    }

    /// The device refused on its physics: the first group outside its refusal window, at
    /// the key of the likeliest unit slip (named with its unit), or at the group's own key
    /// when no slip explains it; or, with every group plausible, angles no static V_ap
    /// holds that a unit slip explains.
    pub fn physics_error(&self) -> Option<DesignError> {
        let probe = Probe::new(&self.spec);
        let groups = probe.groups();
        let bad: Vec<&Group> = groups.iter().filter(|g| !g.plausible()).collect();
        let Some(first) = bad.first() else {
            if probe.infeasible == 0 {
                return None;
            }
            let what = format!(
                "{} of {} probed angles of the range cannot be held statically at V_B = {} V",
                probe.infeasible,
                PROBE_POINTS + 1,
                self.params.v_bias
            );
            return slip_error(&self.spec, &probe, &what);
        };
        let others: Vec<String> = bad[1..].iter().map(|g| g.what.clone()).collect();
        let also = if others.is_empty() {
            String::new()
        } else {
            format!("; also {}", others.join("; "))
        };
        let what = format!(
            "{}, outside what micro-mirrors have ({}){also}",
            first.what,
            first.window_text(first.error)
        );
        slip_error(&self.spec, &probe, &what).or_else(|| {
            Some(self.error_at(
                first.key,
                format!(
                    "{what}: check the units (SI) of `mechanics.k`, C0, `electrical` and the \
                     geometry parameters γ depends on"
                ),
            ))
        })
    }

    /// Warnings on the device's physics: each group outside its warning window (inside its
    /// refusal window), with the unit slip that would make every group typical, if any.
    pub fn physics_group_warnings(&self) -> Vec<DesignError> {
        let groups = Probe::new(&self.spec).groups();
        if groups.iter().any(|g| !g.plausible()) || groups.iter().all(Group::typical) {
            return Vec::new();
        }
        let slip = unit_slips(&self.spec)
            .into_iter()
            .find(|s| s.groups.iter().all(Group::typical));
        groups
            .iter()
            .filter(|g| !g.typical())
            .map(|g| {
                let hint = match &slip {
                    Some(s) => format!("; {}", s.describe()),
                    None => String::new(),
                };
                let key = slip.as_ref().map_or(g.key, |s| s.keys[0].as_str());
                self.error_at(
                    key,
                    format!(
                        "{} is unusual for a micro-mirror (typical: {}){hint}",
                        g.what,
                        g.window_text(g.warn)
                    ),
                )
            })
            .collect()
    }
}

/// A number in the shortest scientific form that keeps 10 significant digits (`3.9e-6`,
/// not `3.9000000000000002e-6`).
fn short(x: f64) -> String {
    let t = format!("{x:.9e}");
    match t.split_once('e') {
        Some((m, e)) => {
            let m = m.trim_end_matches('0').trim_end_matches('.');
            format!("{m}e{e}")
        }
        None => t,
    }
}

impl Slip {
    /// The slip in words: which keys, read in which unit, bring every group inside.
    pub fn describe(&self) -> String {
        let names: Vec<&str> = self
            .keys
            .iter()
            .map(|k| k.rsplit('.').next().unwrap_or(k))
            .collect();
        let fixed: Vec<String> = names
            .iter()
            .zip(&self.values)
            .map(|(n, v)| format!("{n} = {}", short(v * self.factor)))
            .collect();
        let subject = if self.keys.len() > 1 {
            format!(
                "every length of [geometry] ({}) reads as {}",
                names.join(", "),
                self.unit
            )
        } else {
            format!(
                "`{}` = {} reads as {}",
                self.keys[0],
                short(self.values[0]),
                self.unit
            )
        };
        format!(
            "{subject}: written as {} (SI), every physical group is plausible; values are SI",
            fixed.join(", ")
        )
    }
}
