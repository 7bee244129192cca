//! The device as C99: a header and a source file with the same programs as the Rust module
//! ([`crate::emit_module`]), for firmware written in C.
//!
//! Identifiers carry the device's name, so two devices link into one image: functions
//! `<name>_gamma_family`, `<name>_plant_rhs`, `<name>_controller`, …, constants
//! `<NAME>_C0`, `<NAME>_GAINS`, …. Every function takes its inputs as scalars and writes its
//! outputs through `out[restrict N]`; nothing is allocated and no global is written. The
//! controller's internal state, if the law has one, is the caller's: `controller_sample`
//! returns the outputs of `controller` followed by x_c after one sample, as in Rust.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use mirror_symbolic::{
    c_comment, c_literal, c_prototype, c_type, emit_c_fn, CEmitOptions, FloatTy,
};

use crate::design::Design;
use crate::module::{const_names, family_doc};

/// A device as C: the header's and the source's text, and the header's file name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CModule {
    /// `<name>.h`.
    pub header_name: String,
    /// The header: include guard, the constants (`extern const`) and the prototypes.
    pub header: String,
    /// The source: the constants' definitions and the functions.
    pub source: String,
}

/// One function of the module: its name (after the device prefix), the program, its doc.
struct CFn<'a> {
    name: &'static str,
    program: &'a mirror_symbolic::Program,
    doc: String,
}

/// The functions the Rust module has, in its order.
fn functions(design: &Design, derivatives: bool) -> Vec<CFn<'_>> {
    let law = crate::law::law(design.law).expect("a design's law is registered");
    let mut v = vec![
        CFn {
            name: "gamma_family",
            program: &design.family,
            doc: family_doc(design),
        },
        CFn {
            name: "plant_rhs",
            program: &design.plant,
            doc: "Plant (7): [θ̇, ω̇, V̇_ap] from (θ, ω, V_ap) and the amplifier command V_sp.".into(),
        },
        CFn {
            name: "controller",
            program: &design.controller,
            doc: law.controller_doc().into(),
        },
        CFn {
            name: "lyapunov",
            program: &design.lyapunov,
            doc: law.lyapunov_doc().into(),
        },
    ];
    if let Some(p) = &design.controller_state {
        v.push(CFn {
            name: "controller_state",
            program: p,
            doc: "Derivative of the controller's internal state x_c from the same inputs as \
                  `controller`."
                .into(),
        });
    }
    if let Some(p) = &design.controller_step {
        v.push(CFn {
            name: "controller_sample",
            program: p,
            doc: "One sample: the five outputs of `controller`, then x_c after one classical \
                  RK4 step of `dt` with the measurement and the reference held."
                .into(),
        });
    }
    if derivatives {
        if let Some(p) = &design.derivatives.plant {
            v.push(CFn {
                name: "plant_jacobian",
                program: p,
                doc: "The plant's exact Jacobian ∂[θ̇, ω̇, V̇_ap]/∂(θ, ω, V_ap, V_sp), row-major."
                    .into(),
            });
        }
        if let Some(p) = &design.derivatives.law {
            v.push(CFn {
                name: "control_gradient",
                program: p,
                doc: "u of `controller` and its exact partial derivatives (and those of x_c's \
                      derivative, for a law with internal states) with respect to its inputs."
                    .into(),
            });
        }
    }
    v
}

/// The functions of the C module, in its order: each name (after the device prefix) and
/// the program it prints.
pub fn c_functions(
    design: &Design,
    derivatives: bool,
) -> Vec<(&'static str, &mirror_symbolic::Program)> {
    functions(design, derivatives)
        .into_iter()
        .map(|f| (f.name, f.program))
        .collect()
}

/// The constants of the module: (name after the prefix, values, doc); one value is a scalar.
fn constants(design: &Design) -> Vec<(&'static str, Vec<f64>, &'static str)> {
    let p = &design.params;
    let mut v = vec![
        (
            "C0",
            vec![p.c0],
            "Capacitance scale C0 of C_a = C0·γ(θ), in F.",
        ),
        ("K", vec![p.k], "Torsional stiffness k, in N·m/rad."),
        ("J", vec![p.j], "Moment of inertia J, in kg·m²."),
        ("B", vec![p.b], "Viscous damping b, in N·m·s/rad."),
        (
            "OMEGA_N",
            vec![p.omega_n],
            "Natural frequency ω_n, in rad/s.",
        ),
        ("ZETA", vec![p.zeta], "Damping ratio ζ."),
        ("R", vec![p.r], "Amplifier output resistance R, in Ω."),
        ("CP", vec![p.cp], "Parallel capacitance Cp, in F."),
        (
            "V_B",
            vec![p.v_bias],
            "Bias voltage V_B, in V (V_sp = u + V_B).",
        ),
        (
            "THETA_MIN",
            vec![p.theta_min],
            "Lower end θ_min of the range, in rad.",
        ),
        (
            "THETA_MAX",
            vec![p.theta_max],
            "Upper end θ_max of the range, in rad.",
        ),
        (
            "KAPPA",
            p.kappa.to_vec(),
            "Barrier bounds [κ1 (rad), κ2 (rad/s), κ3 (V²)].",
        ),
        ("K_BARRIER", p.kk.to_vec(), "Barrier weights [k1, k2, k3]."),
        ("GAINS", design.gains.c.to_vec(), "The law's gains."),
    ];
    if !design.observer_gains.is_empty() {
        v.push((
            "OBSERVER_GAINS",
            design.observer_gains.clone(),
            "The observer's gains l_i.",
        ));
    }
    v
}

/// The device as C99 in `float` (f64: `double`) precision; `derivatives` adds the exact
/// Jacobian functions, as [`crate::ModuleOptions::derivatives`] does for Rust.
pub fn emit_c_module(design: &Design, float: FloatTy, derivatives: bool) -> CModule {
    let name = &design.spec.name;
    let upper = name.to_ascii_uppercase();
    let ty = c_type(float);
    let named: BTreeMap<String, String> = const_names(design)
        .into_iter()
        .map(|(k, v)| (k, format!("{upper}_{v}")))
        .collect();
    let opts = CEmitOptions {
        float,
        constants: named,
    };
    let fns = functions(design, derivatives);
    let consts = constants(design);
    let description = design.spec.description.trim();
    let stop = if description.ends_with(['.', '!', '?']) {
        ""
    } else {
        "."
    };
    let banner = format!(
        "Device {name}: {description}{stop} Generated by mirror from its spec ({ty} \
         precision); do not edit. Compile as ISO C99 or later (-std=c99), so that a·b + c is \
         not contracted into a fused multiply-add and the values are the Rust module's."
    );
    let guard = format!("MIRROR_{upper}_H");
    let mut h = c_comment(&banner, "");
    let _ = writeln!(h, "#ifndef {guard}\n#define {guard}\n");
    for (n, vals, doc) in &consts {
        h.push_str(&c_comment(doc, ""));
        if vals.len() == 1 {
            let _ = writeln!(h, "extern const {ty} {upper}_{n};");
        } else {
            let _ = writeln!(h, "extern const {ty} {upper}_{n}[{}];", vals.len());
        }
    }
    h.push('\n');
    for f in &fns {
        h.push_str(&c_comment(&f.doc, ""));
        let _ = writeln!(
            h,
            "{};",
            c_prototype(f.program, &format!("{name}_{}", f.name), float)
        );
    }
    let _ = writeln!(h, "\n#endif /* {guard} */");

    let header_name = format!("{name}.h");
    let mut s = c_comment(&banner, "");
    let _ = writeln!(s, "#include \"{header_name}\"\n\n#include <math.h>\n");
    for (n, vals, _) in &consts {
        let lits: Vec<String> = vals.iter().map(|&x| c_literal(x, float)).collect();
        if vals.len() == 1 {
            let _ = writeln!(s, "const {ty} {upper}_{n} = {};", lits[0]);
        } else {
            let _ = writeln!(
                s,
                "const {ty} {upper}_{n}[{}] = {{ {} }};",
                vals.len(),
                lits.join(", ")
            );
        }
    }
    for f in &fns {
        s.push('\n');
        s.push_str(&emit_c_fn(
            f.program,
            &format!("{name}_{}", f.name),
            &f.doc,
            &opts,
        ));
    }
    CModule {
        header_name,
        header: h,
        source: s,
    }
}
