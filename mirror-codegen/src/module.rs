//! Emission of one Rust module per device: parameters as consts, the γ family with its
//! series branch, the plant, the controller, the Lyapunov function, and a `Device` type
//! implementing the runtime's `Plant` and `Controller` traits.

use proc_macro2::{Ident, Span, TokenStream};
use quote::quote;

use mirror_symbolic::{
    doc_attrs, doc_code, doc_text, emit_fn, format_items, literal, EmitOptions, FloatTy, MathLib,
};

use crate::design::{derive_with, Design, DesignError};
use crate::spec::DeviceSpec;

/// Options of the emitted module.
#[derive(Clone, Debug, PartialEq)]
pub struct ModuleOptions {
    /// f64 (default) or f32. f32 modules are derived with series branches for f32.
    pub float: FloatTy,
    /// Use `libm` (through the runtime's re-export) instead of `std` float methods.
    pub no_std: bool,
    /// Path of the runtime crate in the generated code.
    pub runtime_path: String,
}

impl Default for ModuleOptions {
    fn default() -> Self {
        ModuleOptions {
            float: FloatTy::F64,
            no_std: false,
            runtime_path: "::mirror_runtime".into(),
        }
    }
}

impl ModuleOptions {
    /// The unit roundoff the series branches are designed for.
    pub fn eps(&self) -> f64 {
        match self.float {
            FloatTy::F64 => f64::EPSILON / 2.0,
            FloatTy::F32 => f32::EPSILON as f64 / 2.0,
        }
    }
}

/// Derives the design for these options: f32 designs get series branches designed for f32
/// (more terms, truncation below 2⁻²⁴, see `mirror_symbolic::design_branch`), not the f64
/// ones cast.
pub fn derive_for(spec: &DeviceSpec, opts: &ModuleOptions) -> Result<Design, Vec<DesignError>> {
    derive_with(spec, opts.eps())
}

/// The module as tokens.
pub fn module_tokens(design: &Design, opts: &ModuleOptions) -> TokenStream {
    let f = opts.float;
    let ty = float_ty(f);
    let rt: syn::Path =
        syn::parse_str(&opts.runtime_path).unwrap_or_else(|_| syn::parse_quote!(::mirror_runtime));
    let eo = EmitOptions {
        float: f,
        math: if opts.no_std {
            MathLib::Libm
        } else {
            MathLib::Std
        },
        // From the parsed path, so that an invalid `runtime_path` falls back consistently.
        libm_path: format!("{}::libm", quote!(#rt)).replace(' ', ""),
    };
    let name = Ident::new(&design.spec.name, Span::call_site());
    let consts = consts_block(design, opts);
    let family = emit_fn(&design.family, "gamma_family", &family_doc(design), &eo);
    let plant = emit_fn(
        &design.plant,
        "plant_rhs",
        "Plant (7): [θ̇, ω̇, V̇_ap] from (θ, ω, V_ap) and the amplifier command V_sp, with torque (6) from C_ep = C0γ(θ) and C_en = C0γ(−θ) (paper-corrections §3) and the amplifier circuit (R, Cp) of Fig. 3.",
        &eo,
    );
    let law = crate::law::law(design.law).expect("a design's law is registered");
    let controller = emit_fn(&design.controller, "controller", law.controller_doc(), &eo);
    let lyap = emit_fn(&design.lyapunov, "lyapunov", law.lyapunov_doc(), &eo);
    let doc = module_doc(design);
    quote! {
        #doc
        #[allow(dead_code, clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
        pub mod #name {
            #consts

            #family
            #plant
            #controller
            #lyap

            /// The device: plant (7) and controller (21) behind the runtime traits.
            #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
            pub struct Device;

            impl #rt::Plant<#ty> for Device {
                fn rhs(&self, x: &[#ty; 3], v_sp: #ty) -> [#ty; 3] {
                    plant_rhs(x[0], x[1], x[2], v_sp)
                }
                fn bias(&self) -> #ty {
                    V_B
                }
            }

            impl #rt::Controller<#ty> for Device {
                fn control(&self, x: &[#ty; 3], yd: &[#ty; 4]) -> #rt::ControlOutput<#ty> {
                    let o = controller(x[0], x[1], x[2], yd[0], yd[1], yd[2], yd[3]);
                    #rt::ControlOutput { u: o[0], z: [o[1], o[2], o[3]], alpha2: o[4] }
                }
                fn kappa(&self) -> [#ty; 3] {
                    KAPPA
                }
            }
        }
    }
}

/// The float type's tokens.
fn float_ty(f: FloatTy) -> TokenStream {
    match f {
        FloatTy::F64 => quote!(f64),
        FloatTy::F32 => quote!(f32),
    }
}

/// The module's consts: the parameters, the barrier bounds and weights, the gains and the
/// series radius, each with its doc comment.
fn consts_block(design: &Design, opts: &ModuleOptions) -> TokenStream {
    let p = &design.params;
    let f = opts.float;
    let ty = float_ty(f);
    let lit = |x: f64| literal(x, f);
    let arr = |xs: &[f64]| {
        let v: Vec<TokenStream> = xs.iter().map(|&x| literal(x, f)).collect();
        quote!([#(#v),*])
    };
    let consts = [
        (
            "C0",
            p.c0,
            "Capacitance scale C0 of C_a = C0·γ(θ), eq. (2), in F.",
        ),
        ("K", p.k, "Torsional stiffness k of (1), in N·m/rad."),
        ("J", p.j, "Moment of inertia J of (1), in kg·m²."),
        ("B", p.b, "Viscous damping b of (1), in N·m·s/rad."),
        (
            "OMEGA_N",
            p.omega_n,
            "Natural frequency ω_n = √(k/J), in rad/s.",
        ),
        ("ZETA", p.zeta, "Damping ratio ζ = b/(2Jω_n)."),
        ("R", p.r, "Amplifier output resistance R of (4), in Ω."),
        ("CP", p.cp, "Parallel capacitance Cp of (4), in F."),
        (
            "V_B",
            p.v_bias,
            if p.bias_electrode {
                "Bias voltage V_B on the negative electrode, in V (V_sp = u + V_B)."
            } else {
                "Bias voltage V_B, in V (V_sp = u + V_B): 0, the layout is one-sided (no fixed electrode)."
            },
        ),
        (
            "THETA_MIN",
            p.theta_min,
            "Lower end θ_min of the operating range (9), in rad.",
        ),
        (
            "THETA_MAX",
            p.theta_max,
            "Upper end θ_max of the operating range (9), in rad.",
        ),
    ];
    let const_items = consts.iter().map(|(n, v, doc)| {
        let id = Ident::new(n, Span::call_site());
        let v = lit(*v);
        let doc = doc_attrs(doc);
        quote!(#doc pub const #id: #ty = #v;)
    });
    let kappa = arr(&p.kappa);
    let kk = arr(&p.kk);
    let gains = arr(&design.gains.c);
    let radius = design.branch_at_zero().map(|b| b.radius).unwrap_or(0.0);
    let radius_lit = lit(radius);
    let radius_doc = radius_doc(design, opts);
    let law = crate::law::law(design.law).expect("a design's law is registered");
    let gains_doc = doc_attrs(law.gains_doc());
    quote! {
        #(#const_items)*
        /// Barrier bounds [κ1 (rad), κ2 (rad/s), κ3 (V², paper-corrections §9)] of (10), (13), (20).
        pub const KAPPA: [#ty; 3] = #kappa;
        /// Barrier weights [k1, k2, k3] of (10), (13), (20).
        pub const K_BARRIER: [#ty; 3] = #kk;
        #gains_doc
        pub const GAINS: [#ty; 3] = #gains;
        #radius_doc
        pub const SERIES_RADIUS: #ty = #radius_lit;
    }
}

/// The doc comment of `SERIES_RADIUS`: the branch's term count and what it was designed for.
fn radius_doc(design: &Design, opts: &ModuleOptions) -> TokenStream {
    doc_attrs(&match design.branch_at_zero() {
        Some(b) if opts.float == FloatTy::F32 => format!(
            "Radius of γ's Taylor branch at θ = 0 (paper-corrections §2: the closed form is 0/0 there): {} terms, designed for f32 (unit roundoff {:e}; truncation below {:e}, so that the closed form's f32 cancellation at the switch-over is small).",
            b.coeffs.len(),
            opts.eps(),
            b.truncation_target
        ),
        Some(b) => format!(
            "Radius of γ's Taylor branch at θ = 0 (paper-corrections §2: the closed form is 0/0 there): {} terms, designed for unit roundoff {:e}.",
            b.coeffs.len(),
            b.eps
        ),
        None => "γ has no removable singularity at θ = 0, so no series branch (0).".to_string(),
    })
}

/// The doc comment of `gamma_family`: the spec's γ and, if any, its series branch.
fn family_doc(design: &Design) -> String {
    // Spec text reaches doc comments only through `doc_text` / `doc_code`.
    let gamma_src = doc_code(&design.spec.capacitance.gamma.text);
    match design.branch_at_zero() {
        Some(b) => format!(
            "γ(θ), γ′(θ), γ″(θ), γ‴(θ) of {gamma_src}, eq. (2); a Taylor polynomial for |θ| < {:e} rad (removable 0/0 at θ = 0), the closed form elsewhere.",
            b.radius
        ),
        None => format!("γ(θ), γ′(θ), γ″(θ), γ‴(θ) of {gamma_src}, eq. (2)."),
    }
}

/// The module's doc comment: the device name and the spec's description.
fn module_doc(design: &Design) -> TokenStream {
    let description = doc_text(&design.spec.description);
    let description = description.trim_end();
    doc_attrs(&format!(
        "Device {}: {}{} Generated by mirror from its spec; do not edit.",
        doc_code(&design.spec.name),
        if description.is_empty() {
            "(no description)"
        } else {
            description
        },
        // The description is one sentence (or more); end it before the next one.
        if description.ends_with(['.', '!', '?']) {
            ""
        } else {
            "."
        }
    ))
}

/// The module as formatted source (prettyplease), deterministic.
pub fn emit_module(design: &Design, opts: &ModuleOptions) -> Result<String, DesignError> {
    let t = module_tokens(design, opts);
    format_items(&t).map_err(|e| DesignError {
        key: "device.name".into(),
        message: format!("generated code does not parse (a bug): {e}"),
        location: None,
    })
}
