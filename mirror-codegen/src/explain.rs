//! The derivation of a design in named steps, as formulas in the paper's terms
//! (`mirror explain`).
//!
//! The formulas are the derivation's own: the stages run once more on a fresh graph with
//! the named quantities (geometry, C0, J, b, k, R, Cp, V_B, the gains, κ_i, k_i) entered as
//! symbols ([`Quantities::Symbols`]) instead of their values, so every expression printed
//! is the one the design lowers, with its parameters by name. Their values are listed once,
//! at the top. Formulas longer than [`CAP`] characters are not printed (their length is).

use std::fmt::Write;

use mirror_symbolic::{Graph, Node, NodeId, SymbolId};

use crate::actuator::{plant_equations, PlantEquations, Quantities};
use crate::design::{build_expressions, Design, DesignError};
use crate::law::{law, ControlLaw, LawDesign, LawInput};
use crate::spec::C0Spec;
use crate::strict_feedback::StrictFeedback;

/// The longest formula printed, in characters; longer ones are named with their length.
pub const CAP: usize = 1500;

/// Line width of the text.
const WIDTH: usize = 96;

/// The names the plant and the laws give their quantities; a geometry parameter of the same
/// name is shown with a `_geom` suffix.
const RESERVED: [&str; 20] = [
    "C0", "J", "b", "k", "R", "Cp", "V_B", "c1", "c2", "c3", "k0", "k1", "k2", "k3", "κ1", "κ2",
    "κ3", "a", "V", "u",
];

/// The display name of a graph symbol or kernel.
fn display(name: &str) -> Option<String> {
    let s = match name {
        "theta" => "θ",
        "omega" => "ω",
        "vap" => "V_ap",
        "vsp" => "V_sp",
        "v_ap" => "v_ap",
        "yd" => "y_d",
        "yd1" => "ẏ_d",
        "yd2" => "ÿ_d",
        "yd3" => "y_d‴",
        "gamma" => "γ",
        _ => {
            let g = name.strip_prefix(crate::design::GEOMETRY_PREFIX)?;
            return Some(geometry_name(g));
        }
    };
    Some(s.to_string())
}

/// How a geometry parameter is shown.
fn geometry_name(name: &str) -> String {
    if RESERVED.contains(&name) {
        format!("{name}_geom")
    } else {
        name.to_string()
    }
}

/// A number to 6 significant digits (enough to read, few enough that no platform's last
/// bits show).
fn num(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let r: f64 = format!("{x:.5e}").parse().unwrap_or(x);
    let a = r.abs();
    if a == 0.0 || (1e-3..1e6).contains(&a) {
        format!("{r}").replace('-', "−")
    } else {
        format!("{r:e}").replace('-', "−")
    }
}

/// `text` after `prefix`, wrapped at `WIDTH` before top-level `+`/`−` (or the shallowest
/// ones available), continuation lines indented by `indent`.
fn wrap(prefix: &str, text: &str, indent: usize) -> String {
    let chars: Vec<char> = text.chars().collect();
    // Break candidates: the space before a binary + or −, with its bracket depth.
    let mut cands: Vec<(usize, usize)> = Vec::new();
    let mut depth = 0usize;
    for i in 0..chars.len() {
        match chars[i] {
            '(' => depth += 1,
            ')' => depth = depth.saturating_sub(1),
            ' ' if i + 2 < chars.len()
                && (chars[i + 1] == '+' || chars[i + 1] == '−')
                && chars[i + 2] == ' ' =>
            {
                cands.push((i, depth));
            }
            _ => {}
        }
    }
    let mut out = String::from(prefix);
    let mut start = 0usize;
    let mut room = WIDTH.saturating_sub(prefix.chars().count()).max(20);
    loop {
        if chars.len() - start <= room {
            out.extend(&chars[start..]);
            break;
        }
        // Prefer breaks in the second half of the line (no short lines), at the shallowest
        // depth there.
        let mut window: Vec<&(usize, usize)> = cands
            .iter()
            .filter(|(p, _)| *p > start + room / 2 && *p - start <= room)
            .collect();
        if window.is_empty() {
            window = cands
                .iter()
                .filter(|(p, _)| *p > start && *p - start <= room)
                .collect();
        }
        let at = match window.iter().map(|(_, d)| *d).min() {
            Some(m) => window.iter().rev().find(|(_, d)| *d == m).map(|(p, _)| *p),
            None => cands.iter().find(|(p, _)| *p > start).map(|(p, _)| *p),
        };
        let Some(at) = at else {
            out.extend(&chars[start..]);
            break;
        };
        out.extend(&chars[start..at]);
        out.push('\n');
        out.push_str(&" ".repeat(indent));
        start = at + 1;
        room = WIDTH.saturating_sub(indent).max(20);
    }
    out
}

/// The text being written, with the symbolic graph it prints from.
struct Text {
    g: Graph,
    out: String,
}

impl Text {
    fn line(&mut self, s: &str) {
        self.out.push_str(s);
        self.out.push('\n');
    }

    fn math(&self, id: NodeId) -> String {
        self.g.to_math(id, &display)
    }

    /// `  lhs = formula`, wrapped, or its length when it passes the cap.
    fn formula(&mut self, lhs: &str, id: NodeId) {
        let m = self.math(id);
        self.formula_text(lhs, &m);
    }

    fn formula_text(&mut self, lhs: &str, m: &str) {
        let n = m.chars().count();
        if n > CAP {
            self.line(&format!("  {lhs}: {n} characters, not printed (cap {CAP})"));
        } else {
            let prefix = format!("  {lhs} = ");
            let indent = prefix.chars().count();
            let w = wrap(&prefix, m, indent);
            self.line(&w);
        }
    }
}

/// The derivation of `design` in named steps, as formulas: γ and its derivatives, the
/// electrode torques, the plant, the strict-feedback form, the law's steps (its time
/// derivatives as they are formed) and each gain with the condition that set it and the
/// numbers that went in. Deterministic.
///
/// # Errors
///
/// Only if the symbolic re-derivation fails, which a derived design rules out (the same
/// stages ran on it).
pub fn explain(design: &Design) -> Result<String, Vec<DesignError>> {
    let spec = &design.spec;
    let p = &design.params;
    let mut g = Graph::new();
    // The quantities' symbols first: products list factors in node order, so parameters
    // come before the states they multiply (b·ω, c1·z1).
    for q in RESERVED {
        g.var(q);
    }
    let (raw, _, _) = build_expressions(spec, &mut g, Quantities::Symbols)?;
    let theta_s = g.symbol("theta");
    // A normalised γ is the spec's divided by its flat value (paper-corrections §1).
    let g0 = spec.capacitance.normalize.then(|| {
        let body = design.graph.function(design.gamma).body;
        match design.graph.node(body) {
            Node::Mul(fs) => fs
                .iter()
                .find_map(|&f| design.graph.as_const(f))
                .map_or(f64::NAN, |c| 1.0 / c),
            _ => f64::NAN,
        }
    });
    let body = match g0 {
        Some(g0) => g.scale(1.0 / g0, raw),
        None => raw,
    };
    let gamma = g.define_function("gamma", theta_s, body);
    let eq = plant_equations(&mut g, gamma, p, Quantities::Symbols);
    let mut form =
        crate::strict_feedback::symbolic(&mut g, eq.states, eq.rhs, eq.torque, eq.input)?;
    form.signs = design.gain_signs.clone();
    form.g2_abs_max = design.g2_abs_max;
    let the_law = law(design.law).ok_or_else(|| {
        vec![DesignError::at(
            "controller.law",
            format!("unknown control law `{}`", design.law),
        )]
    })?;
    let reference = ["yd", "yd1", "yd2", "yd3"].map(|n| g.symbol(n));
    let input = LawInput {
        spec,
        params: p,
        states: eq.states,
        quantities: Quantities::Symbols,
        form: &form,
        reference,
    };
    let mut out = the_law.derive(&mut g, &input)?;
    if let Some(rate) = spec.controller.sample_rate_hz {
        crate::sampled::compensate(
            &mut g,
            eq.rhs[2],
            eq.input,
            p.v_bias,
            1.0 / rate,
            Quantities::Symbols,
            &mut out,
        );
    }
    let (f3, g3) = form.drive_step(&mut g);
    if g.exhausted() {
        return Err(vec![DesignError::at(
            &spec.capacitance.gamma.key,
            "the explanation's symbolic derivation passes the graph budget",
        )]);
    }

    let mut t = Text {
        g,
        out: String::new(),
    };
    t.line(&format!(
        "Device `{}`, law `{}`: {}",
        spec.name,
        the_law.name(),
        the_law.summary()
    ));
    t.line(&format!(
        "Formulas are the derivation's own expressions, with the parameters by name; formulas longer than {CAP} characters are not printed."
    ));

    parameters(&mut t, design, the_law.as_ref());
    gamma_section(&mut t, design, g0, body, theta_s);
    plant_sections(&mut t, design, &eq, &form, [f3, g3]);
    law_section(&mut t, the_law.name(), &eq, reference, &out);
    gains_section(&mut t, design);
    Ok(t.out)
}

/// The parameters, once: geometry, helpers, C0, the mechanics, the circuit, the range and
/// the law's constants.
fn parameters(t: &mut Text, design: &Design, the_law: &dyn ControlLaw) {
    let spec = &design.spec;
    let p = &design.params;
    t.line("");
    t.line("Parameters");
    let geometry: Vec<String> = spec
        .geometry
        .iter()
        .map(|q| format!("{} = {}", geometry_name(&q.name), num(q.value)))
        .collect();
    if !geometry.is_empty() {
        t.line(&wrap("  geometry: ", &geometry.join(", "), 12));
        let renamed: Vec<&str> = spec
            .geometry
            .iter()
            .map(|q| q.name.as_str())
            .filter(|n| RESERVED.contains(n))
            .collect();
        if !renamed.is_empty() {
            t.line(&format!(
                "  (geometry {} shown as {}: the plant's quantities have those names)",
                renamed.join(", "),
                renamed
                    .iter()
                    .map(|n| geometry_name(n))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
    }
    for h in &spec.helpers {
        t.line(&format!("  helper {} = {}", h.name, h.value.text));
    }
    let c0 = match &spec.capacitance.c0 {
        C0Spec::Value(_) => format!("  C0 = {} F", num(p.c0)),
        C0Spec::Expr(e) => format!("  C0 = {} = {} F", e.text, num(p.c0)),
    };
    t.line(&c0);
    t.line(&format!(
        "  k = {} N·m/rad, J = {} kg·m², b = {} N·m·s/rad (ω_n = {} rad/s, ζ = {})",
        num(p.k),
        num(p.j),
        num(p.b),
        num(p.omega_n),
        num(p.zeta)
    ));
    t.line(&format!(
        "  R = {} Ω, Cp = {} F, V_B = {} V",
        num(p.r),
        num(p.cp),
        num(p.v_bias)
    ));
    t.line(&format!(
        "  θ ∈ [θ_min, θ_max] = [{}, {}] rad ([{}°, {}°])",
        num(p.theta_min),
        num(p.theta_max),
        num(p.theta_min.to_degrees()),
        num(p.theta_max.to_degrees())
    ));
    let triple = |x: [f64; 3]| format!("({}, {}, {})", num(x[0]), num(x[1]), num(x[2]));
    let mut ctl = format!("  κ = (κ1, κ2, κ3) = {}", triple(p.kappa));
    if the_law.keys().contains(&"k") {
        let _ = write!(ctl, ", k = (k1, k2, k3) = {}", triple(p.kk));
    }
    if design.gains.sigma.iter().all(|s| s.is_finite()) {
        let _ = write!(
            ctl,
            ", σ = (σ1, σ2) = ({}, {})",
            num(design.gains.sigma[0]),
            num(design.gains.sigma[1])
        );
    }
    t.line(&ctl);
}

/// Section 1: γ as written, its normalisation, and its first three derivatives.
fn gamma_section(t: &mut Text, design: &Design, g0: Option<f64>, body: NodeId, theta_s: SymbolId) {
    let spec = &design.spec;
    // 1. γ.
    t.line("");
    if design.params.bias_electrode {
        t.line(
            "1. Capacitance scaling γ (capacitance.gamma, eq. (2)); C_ep = C0·γ(θ), C_en = C0·γ(−θ)",
        );
    } else {
        t.line(&format!(
            "1. Capacitance scaling γ ({}, eq. (2)); C_ep = C0·γ(θ), no second electrode",
            spec.capacitance.gamma.key
        ));
    }
    t.line(&format!(
        "  as written: γ(θ) = {}",
        spec.capacitance.gamma.text
    ));
    if let Some(g0) = g0 {
        t.line(&format!(
            "  normalised (normalize = true): divided by its flat value {} (paper-corrections §1)",
            num(g0)
        ));
    }
    let names = ["γ(θ)", "γ′(θ)", "γ″(θ)", "γ‴(θ)"];
    for (n, lhs) in names.iter().enumerate() {
        let d = t.g.derivative_n(body, theta_s, n);
        t.formula(lhs, d);
    }
}

/// Sections 2–4: the electrode torques, the plant and its strict-feedback form.
fn plant_sections(
    t: &mut Text,
    design: &Design,
    eq: &PlantEquations,
    form: &StrictFeedback,
    [f3, g3]: [NodeId; 2],
) {
    // 2. Torques.
    t.line("");
    if design.params.bias_electrode {
        t.line("2. Electrode torques (6): T_e = ½·(C_ep′(θ)·V_ap² + C_en′(θ)·V_B²), the second electrode's");
        t.line("   sign from the chain rule on C0·γ(−θ) (paper-corrections §3)");
    } else {
        t.line("2. Electrode torque (6), one-sided layout (no fixed electrode): T_e = ½·C_ep′(θ)·V_ap²");
    }
    t.formula("T_e", eq.torque);

    // 3. Plant.
    t.line("");
    t.line("3. The plant (1), (7): J·θ̈ = −b·ω − k·θ + T_e; amplifier circuit (Fig. 3):");
    t.line("   (V_sp − V_ap)/R = Cp·V̇_ap + d(C_ep·V_ap)/dt");
    t.formula("θ̇", eq.rhs[0]);
    t.formula("ω̇", eq.rhs[1]);
    t.formula("V̇_ap", eq.rhs[2]);

    // 4. Form.
    t.line("");
    t.line("4. Strict-feedback form (8), x = (θ, ω, v_ap = V_ap²): ẋ_i = f_i + g_i·x_{i+1}, ẋ3 = f3 + g3·V_sp");
    t.line("   g_i = ∂ẋ_i/∂x_{i+1}, f_i = ẋ_i at x_{i+1} = 0; v̇_ap = 2·V_ap·V̇_ap");
    t.formula("f1", form.f[0]);
    t.formula("g1", form.g[0]);
    t.formula("f2", form.f[1]);
    t.formula("g2", form.g[1]);
    t.formula("f3", f3);
    t.formula("g3", g3);
    let sign = |s: &crate::strict_feedback::GainSign| {
        format!(
            "[{}, {}]{}",
            num(s.range[0]),
            num(s.range[1]),
            if s.holds { "" } else { " (not of one sign)" }
        )
    };
    t.line(&format!(
        "  on the range: g2 ∈ {}, max|g2| = {}; g3 at V_ap = {} ∈ {}",
        sign(&design.gain_signs[0]),
        num(design.g2_abs_max),
        if design.params.bias_electrode {
            "V_B"
        } else {
            "the static V_ap(θ)"
        },
        sign(&design.gain_signs[1])
    ));
}

/// Section 5: the law's named steps, total time derivatives through their partials.
fn law_section(
    t: &mut Text,
    name: &str,
    eq: &PlantEquations,
    reference: [SymbolId; 4],
    out: &LawDesign,
) {
    // 5. The law.
    t.line("");
    t.line(&format!("5. The law `{}`", name));
    let partials = [
        (eq.states[0], "θ", "ω"),
        (eq.states[1], "ω", "ω̇"),
        (eq.states[2], "V_ap", "V̇_ap"),
        (reference[0], "y_d", "ẏ_d"),
        (reference[1], "ẏ_d", "ÿ_d"),
        (reference[2], "ÿ_d", "y_d‴"),
    ];
    for step in &out.steps {
        match step.derivative_of {
            None => {
                t.line(&format!(
                    "  {} = {}    {}",
                    step.name, step.formed, step.source
                ));
                let m = t.math(step.node);
                if m != step.formed {
                    t.formula_text(&pad(step.name), &m);
                }
            }
            Some(of) => {
                // The name of what is differentiated: the step's name without its dot.
                let base = undotted(step.name);
                let mut terms = Vec::new();
                let mut shown = Vec::new();
                for (s, var, rate) in partials {
                    let d = t.g.derivative(of, s);
                    if t.g.as_const(d) == Some(0.0) {
                        continue;
                    }
                    terms.push(format!("∂{base}/∂{var}·{rate}"));
                    shown.push((format!("∂{base}/∂{var}"), d));
                }
                let prefix = format!("  {} = ", step.name);
                let w = wrap(&prefix, &terms.join(" + "), pad(&prefix).len());
                t.line(&w);
                t.line(&format!(
                    "    (the total time derivative along the plant and the reference, {})",
                    step.source
                ));
                for (lhs, d) in shown {
                    t.formula(&format!("  {lhs}"), d);
                }
                t.formula(&pad(step.name), step.node);
            }
        }
    }
}

/// Section 6: each gain with its rule and the conditions that set it, the inputs, and the
/// conditions on no gain.
fn gains_section(t: &mut Text, design: &Design) {
    // 6. Gains.
    t.line("");
    t.line("6. Gains");
    let mut used = vec![false; design.conditions.0.len()];
    for (i, label) in design.gains.labels.iter().enumerate() {
        let (name, unit) = label.split_once(' ').unwrap_or((label, ""));
        t.line(&format!(
            "  {name} = {} {unit}: {}",
            num(design.gains.c[i]),
            design.gains.rules[i]
        ));
        for (k, c) in design.conditions.iter().enumerate() {
            if c.gain != name {
                continue;
            }
            used[k] = true;
            t.line(&condition_line(c, design.gains.c[i]));
        }
    }
    if !design.gains.inputs.is_empty() {
        let ins: Vec<String> = design
            .gains
            .inputs
            .iter()
            .map(|(n, v)| format!("{n} = {}", num(*v)))
            .collect();
        t.line(&format!("  from {}", ins.join(", ")));
    }
    for (k, c) in design.conditions.iter().enumerate() {
        if !used[k] {
            t.line(&format!(
                "  {} {}: {}",
                c.label,
                c.rule,
                if c.holds { "holds" } else { "FAILS" }
            ));
        }
    }
}

/// Spaces as wide as `name` (combining marks take no room).
fn pad(name: &str) -> String {
    let w = name
        .chars()
        .filter(|c| !('\u{300}'..='\u{36f}').contains(c))
        .count();
    " ".repeat(w)
}

/// `α̇1` → `α1`, `θ‴` → `θ″`: the name of what a time-derivative step differentiates.
fn undotted(name: &str) -> String {
    if name == "θ‴" {
        return "ω̇".into(); // θ‴ differentiates θ̈ = ω̇
    }
    name.chars().filter(|&c| c != '\u{307}').collect()
}

/// One condition on a gain: its rule, bound, inputs, and whether it holds or sets the gain.
fn condition_line(c: &crate::design::Condition, value: f64) -> String {
    let ins: Vec<String> = c
        .inputs
        .iter()
        .map(|(n, v)| format!("{n} = {}", num(*v)))
        .collect();
    let verdict = if !c.holds {
        "FAILS"
    } else if (value - c.bound).abs() <= 1e-12 * value.abs() {
        "holds with equality: sets it"
    } else {
        "holds"
    };
    let from = if ins.is_empty() {
        String::new()
    } else {
        format!(" from {}", ins.join(", "))
    };
    format!(
        "    {} {}: bound {}{from}; {verdict}",
        c.label,
        c.rule,
        num(c.bound)
    )
}
