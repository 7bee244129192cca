//! Emission of one Rust module per device: parameters as consts, the γ family with its
//! series branch, the plant, the controller, the Lyapunov function, and a `Device` type
//! implementing the runtime's `Plant` and `Controller` traits (`StatefulController`, on
//! nalgebra's statically sized vectors, for a law with internal states or a partial
//! measurement).

use std::collections::BTreeMap;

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
    /// Write the spec's parameters and gains into the bodies as literals instead of naming
    /// the module's consts (the same values; for measuring that naming them costs nothing).
    pub literal_consts: bool,
    /// Emit the closed loop's exact derivatives, `plant_jacobian` and `control_gradient`,
    /// and return them from `Plant::jacobian` and `Controller::gradient`
    /// (`StatefulController::gradient` for a law with internal states), so that RODAS needs
    /// no finite differences (default `true`).
    pub derivatives: bool,
}

impl Default for ModuleOptions {
    fn default() -> Self {
        ModuleOptions {
            float: FloatTy::F64,
            no_std: false,
            runtime_path: "::mirror_runtime".into(),
            literal_consts: false,
            derivatives: true,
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
        constants: if opts.literal_consts {
            BTreeMap::new()
        } else {
            const_names(design)
        },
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
    let lyap = emit_fn(
        &design.lyapunov,
        "lyapunov",
        &lyapunov_doc(design, law.lyapunov_doc()),
        &eo,
    );
    let state_fn = design.controller_state.as_ref().map(|p| {
        emit_fn(
            p,
            "controller_state",
            "Derivative ẋ_c of the controller's internal state (`STATE_NAMES` order) from the same inputs as `controller`.",
            &eo,
        )
    });
    let step_fn = design.controller_step.as_ref().map(|p| {
        emit_fn(
            p,
            "controller_sample",
            "One sample (`StatefulController::sample`): the five outputs of `controller`, then x_c after one classical RK4 step of `dt` with the measurement and the reference held, from the inputs of `controller` and `dt`; what depends only on the measurement is computed once.",
            &eo,
        )
    });
    let derivs = if opts.derivatives {
        derivative_items(design, &rt, &ty, &eo)
    } else {
        DerivativeItems::default()
    };
    let device_law = device_law_impl(design, &rt, &ty, opts.float, derivs.gradient);
    let sampling = design.spec.controller.sample_rate_hz.map(|r| {
        let (rl, tl) = (literal(r, f), literal(1.0 / r, f));
        quote! {
            /// The declared firmware sample rate, `[controller] sample_rate_hz`, in Hz.
            pub const SAMPLE_RATE_HZ: #ty = #rl;
            /// The sample period T = 1/`SAMPLE_RATE_HZ` to pass to `Sampled::step`, in s.
            pub const SAMPLE_PERIOD: #ty = #tl;
        }
    });
    let doc = module_doc(design);
    let (derivs_fns, derivs_jacobian) = (&derivs.fns, &derivs.jacobian);
    quote! {
        #doc
        #[allow(dead_code, clippy::excessive_precision, clippy::unreadable_literal, clippy::approx_constant)]
        pub mod #name {
            #consts

            #family
            #plant
            #controller
            #state_fn
            #step_fn
            #lyap
            #(#derivs_fns)*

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
                #derivs_jacobian
            }

            #device_law
            #sampling
        }
    }
}

/// The `lyapunov` function's doc: the law's, plus the order of its inputs when the
/// controller has internal states.
fn lyapunov_doc(design: &Design, law_doc: &str) -> String {
    if design.controller_states.is_empty() {
        law_doc.to_string()
    } else {
        format!("{law_doc} Inputs: the true plant state, the reference and the controller's internal state x_c.")
    }
}

/// The `Device`'s law: `Controller` for a static law that measures θ, ω and V_ap (the
/// paper's form), else `StatefulController<T, NC, NY, 5>` on nalgebra `SVector`s (x_c, y),
/// plus the consts `STATES`, `STATE_NAMES`, `INITIAL_STATE` (an `SVector`) and `MEASURED`,
/// and with an observer its consts ([`observer_consts`]).
fn device_law_impl(
    design: &Design,
    rt: &syn::Path,
    ty: &TokenStream,
    f: FloatTy,
    gradient: bool,
) -> TokenStream {
    let nc = design.controller_states.len();
    if full_state_static(design) {
        let gradient = gradient.then(|| {
            quote! {
                fn gradient(&self, x: &[#ty; 3], yd: &[#ty; 4]) -> Option<#rt::ControlGradient<#ty>> {
                    let g = control_gradient(x[0], x[1], x[2], yd[0], yd[1], yd[2], yd[3]);
                    Some(#rt::ControlGradient {
                        u: g[0],
                        du_dx: [g[1], g[2], g[3]],
                        du_dyd: [g[4], g[5], g[6], g[7]],
                    })
                }
            }
        });
        return quote! {
            impl #rt::Controller<#ty> for Device {
                fn control(&self, x: &[#ty; 3], yd: &[#ty; 4]) -> #rt::ControlOutput<#ty> {
                    let o = controller(x[0], x[1], x[2], yd[0], yd[1], yd[2], yd[3]);
                    #rt::ControlOutput { u: o[0], z: [o[1], o[2], o[3]], alpha2: o[4] }
                }
                fn kappa(&self) -> [#ty; 3] {
                    KAPPA
                }
                #gradient
            }
        };
    }
    let un = proc_macro2::Literal::usize_unsuffixed;
    let measured: Vec<proc_macro2::Literal> =
        (0..3).filter(|&i| design.measured[i]).map(un).collect();
    let measured_idx: Vec<usize> = (0..3).filter(|&i| design.measured[i]).collect();
    let ny = un(measured.len());
    let y_args = (0..measured.len()).map(|k| {
        let k = un(k);
        quote!(y[#k])
    });
    let xc_args: Vec<TokenStream> = (0..nc)
        .map(|k| {
            let k = un(k);
            quote!(xc[#k])
        })
        .collect();
    let nc_lit = un(nc);
    let args = quote!(#(#y_args,)* yd[0], yd[1], yd[2], yd[3] #(, #xc_args)*);
    let names = design.controller_states.iter().map(|s| s.name.as_str());
    let init: Vec<TokenStream> = design
        .controller_states
        .iter()
        .map(|s| literal(s.initial, f))
        .collect();
    let state_docs = design
        .controller_states
        .iter()
        .map(|s| format!("`{}`: {} ({})", s.name, s.doc, s.unit))
        .collect::<Vec<_>>()
        .join("; ");
    let names_doc = doc_attrs(&format!(
        "Names of the controller's internal states: {state_docs}."
    ));
    let measured_doc = doc_attrs(&format!(
        "The plant states the controller reads, as indices into [θ, ω, V_ap]: {}.",
        measured_idx
            .iter()
            .map(|&i| crate::spec::STATE_NAMES[i])
            .collect::<Vec<_>>()
            .join(", ")
    ));
    let no = un(5);
    // The stateful impl names nalgebra's types through the runtime's re-export, imported once
    // (every name imported is used: `SMatrix` only by the observer's consts).
    let sv = quote!(SVector);
    let sig = quote!(#rt::StatefulController<#ty, #nc_lit, #ny, #no>);
    let xc_ty = quote!(#sv<#ty, #nc_lit>);
    let y_ty = quote!(#sv<#ty, #ny>);
    let advance = (nc > 0).then(|| {
        quote! {
            fn advance(&self, xc: &mut #xc_ty, y: &#y_ty, yd: &[#ty; 4], dt: #ty) {
                let r = controller_sample(#args, dt);
                xc.copy_from_slice(&r[5..]);
            }

            fn sample(&self, xc: &mut #xc_ty, y: &#y_ty, yd: &[#ty; 4], dt: #ty) -> [#ty; 5] {
                let r = controller_sample(#args, dt);
                xc.copy_from_slice(&r[5..]);
                [r[0], r[1], r[2], r[3], r[4]]
            }
        }
    });
    // Without internal states neither x_c nor (for ẋ_c) y and yd are read.
    let (xc_arg, derivative) = if nc > 0 {
        (
            quote!(xc),
            quote! {
                fn state_derivative(&self, xc: &#xc_ty, y: &#y_ty, yd: &[#ty; 4]) -> #xc_ty {
                    #sv::from(controller_state(#args))
                }
            },
        )
    } else {
        (
            quote!(_xc),
            quote! {
                fn state_derivative(&self, _xc: &#xc_ty, _y: &#y_ty, _yd: &[#ty; 4]) -> #xc_ty {
                    #sv::zeros()
                }
            },
        )
    };
    let gradient_fn = gradient.then(|| {
        quote! {
            fn gradient(&self, #xc_arg: &#xc_ty, y: &#y_ty, yd: &[#ty; 4], out: &mut [#ty]) -> bool {
                let g = control_gradient(#args);
                let Some(out) = out.get_mut(..g.len()) else {
                    return false;
                };
                out.copy_from_slice(&g);
                true
            }
        }
    });
    let observer = design
        .observer
        .map(|(kind, wo)| observer_consts(design, kind, wo, ty, f));
    let imports = if design.observer.is_some() {
        quote!(use #rt::nalgebra::{ArrayStorage, SMatrix, SVector};)
    } else {
        quote!(use #rt::nalgebra::{ArrayStorage, SVector};)
    };
    quote! {
        #imports
        #observer
        /// Number of the controller's internal states.
        pub const STATES: usize = #nc_lit;
        #names_doc
        pub const STATE_NAMES: [&str; #nc_lit] = [#(#names),*];
        /// The controller's initial internal state x_c(0), to pass to `Sampled::new`.
        pub const INITIAL_STATE: #xc_ty = #sv::from_array_storage(ArrayStorage([[#(#init),*]]));
        #measured_doc
        pub const MEASURED: [usize; #ny] = [#(#measured),*];

        impl #sig for Device {
            const MEASURED: [usize; #ny] = MEASURED;
            const OUTPUTS: [&'static str; 5] = ["u", "z1", "z2", "z3", "alpha2"];

            fn outputs(&self, #xc_arg: &#xc_ty, y: &#y_ty, yd: &[#ty; 4]) -> [#ty; 5] {
                controller(#args)
            }

            #derivative

            #advance

            #gradient_fn
        }
    }
}

/// Whether the law has no internal states and measures θ, ω and V_ap: the `Controller` form.
fn full_state_static(design: &Design) -> bool {
    design.controller_states.is_empty() && design.measured == [true; 3]
}

/// The derivative functions of a module and the trait methods that return them.
#[derive(Default)]
struct DerivativeItems {
    /// `plant_jacobian` and `control_gradient`, each when the design has its program.
    fns: Vec<TokenStream>,
    /// `Plant::jacobian` of `Device` (empty: the trait's default, none).
    jacobian: TokenStream,
    /// Whether `control_gradient` is emitted (then `Device`'s law returns it).
    gradient: bool,
}

/// `plant_jacobian` from the design's plant Jacobian program, with the `Plant::jacobian`
/// that returns it, and `control_gradient` from the law's gradient program (u and the
/// partials of u and ẋ_c). A design without a program ([`crate::jacobian::Derivatives::note`])
/// goes without it, and its trait method keeps the default (none).
fn derivative_items(
    design: &Design,
    rt: &syn::Path,
    ty: &TokenStream,
    eo: &EmitOptions,
) -> DerivativeItems {
    let mut items = DerivativeItems::default();
    if let Some(p) = &design.derivatives.plant {
        items.fns.push(emit_fn(
            p,
            "plant_jacobian",
            "The plant's exact Jacobian ∂[θ̇, ω̇, V̇_ap]/∂(θ, ω, V_ap, V_sp), row-major (row i: ẋ_i; columns θ, ω, V_ap, V_sp), from the same symbolic derivation as `plant_rhs`, for a stiff integrator (`Plant::jacobian`).",
            eo,
        ));
        items.jacobian = quote! {
            fn jacobian(&self, x: &[#ty; 3], v_sp: #ty) -> Option<#rt::PlantJacobian<#ty>> {
                let j = plant_jacobian(x[0], x[1], x[2], v_sp);
                Some([
                    [j[0], j[1], j[2], j[3]],
                    [j[4], j[5], j[6], j[7]],
                    [j[8], j[9], j[10], j[11]],
                ])
            }
        };
    }
    if let Some(p) = &design.derivatives.law {
        let doc = if full_state_static(design) {
            "u of `controller` and its exact partial derivatives ∂u/∂(θ, ω, V_ap, y_d, ẏ_d, ÿ_d, y_d‴), from the same inputs, for the closed loop's Jacobian (`Controller::gradient`).".to_string()
        } else {
            format!(
                "u of `controller`, then its exact partial derivatives and those of each ẋ_c,i of `controller_state` (`STATE_NAMES` order), each a row of {} partials with respect to the inputs of `controller` in their order, for the closed loop's Jacobian (`StatefulController::gradient`).",
                p.inputs.len()
            )
        };
        items.fns.push(emit_fn(p, "control_gradient", &doc, eo));
        items.gradient = true;
    }
    items
}

/// The observer's consts: ω_o, the gains l_i as the kernels name them (`OBSERVER_GAINS`),
/// and the matrices of the correction L·(y − C·x̂): the gain matrix `OBSERVER_L` (built from
/// `OBSERVER_GAINS`) and the output matrix `OBSERVER_C` (θ̂ is the observer's output), with
/// `observer_correction`, the correction in that matrix form.
fn observer_consts(
    design: &Design,
    kind: crate::spec::ObserverKind,
    wo: f64,
    ty: &TokenStream,
    f: FloatTy,
) -> TokenStream {
    let un = proc_macro2::Literal::usize_unsuffixed;
    let n_obs = design.observer_gains.len();
    let n = un(n_obs);
    let ls: Vec<TokenStream> = design
        .observer_gains
        .iter()
        .map(|&l| literal(l, f))
        .collect();
    let wo = literal(wo, f);
    let gains_doc = doc_attrs(&format!(
        "Observer gains [l1, l2{}] of the `{}` observer: (s + ω_o)ⁿ, n = {}; the entries of `OBSERVER_L`.",
        if n_obs > 2 { ", l3" } else { "" },
        kind.as_str(),
        n_obs
    ));
    // The observer's states are the last `n_obs` of x_c (θ̂, ω̂ (, d̂)).
    let nc = design.controller_states.len();
    let first = nc.saturating_sub(n_obs);
    let (one, zero) = (literal(1.0, f), literal(0.0, f));
    let c_row: Vec<&TokenStream> = (0..n_obs)
        .map(|i| if i == 0 { &one } else { &zero })
        .collect();
    let (first_lit, nc_lit) = (un(first), un(nc));
    let ny = un(design.measured.iter().filter(|&&m| m).count());
    let correction_doc = doc_attrs(&format!(
        "The observer's correction L·(y − C·x̂) = `OBSERVER_L * (θ − OBSERVER_C * x̂)` for x̂ = `xc[{first}..{nc}]` (θ̂, ω̂{}) and the measured θ = `y[0]`: the innovation terms of `controller_state`'s last {n_obs} rows, which compute the same products in scalar form.",
        if n_obs > 2 { ", d̂" } else { "" },
    ));
    quote! {
        /// Observer bandwidth ω_o = 2π·`[observer] bandwidth_hz`, in rad/s.
        pub const OMEGA_O: #ty = #wo;
        #gains_doc
        pub const OBSERVER_GAINS: [#ty; #n] = [#(#ls),*];
        /// The observer's gain matrix L (column [l1, l2, …], from `OBSERVER_GAINS`): x̂̇ = f(x̂, y) + L·(y − C·x̂).
        pub const OBSERVER_L: SMatrix<#ty, #n, 1> =
            SMatrix::from_array_storage(ArrayStorage([OBSERVER_GAINS]));
        /// The observer's output matrix C: it compares θ̂ with the measured θ.
        pub const OBSERVER_C: SMatrix<#ty, 1, #n> =
            SMatrix::from_array_storage(ArrayStorage([#([#c_row]),*]));
        #correction_doc
        pub fn observer_correction(
            xc: &SVector<#ty, #nc_lit>,
            y: &SVector<#ty, #ny>,
        ) -> SVector<#ty, #n> {
            let x_hat = xc.fixed_rows::<#n>(#first_lit);
            // θ is measured (the observer reads it), so it is y[0].
            let innovation = SVector::<#ty, 1>::new(y[0]) - OBSERVER_C * x_hat;
            OBSERVER_L * innovation
        }
    }
}

/// The module const each named quantity of the design is written as in the emitted code:
/// the parameters by their consts, κ_i and k_i as `KAPPA[i − 1]` and `K_BARRIER[i − 1]`, and
/// the law's gains (named by the first word of their labels, e.g. `c1`, `k0`) as `GAINS[i]`.
/// So the bodies name the spec's quantities, and a changed σ or κ changes the consts block
/// (and what truly depends on the value), not the temporaries.
pub fn const_names(design: &Design) -> BTreeMap<String, String> {
    let mut m: BTreeMap<String, String> = [
        ("C0", "C0"),
        ("k", "K"),
        ("J", "J"),
        ("b", "B"),
        ("R", "R"),
        ("Cp", "CP"),
        ("V_B", "V_B"),
    ]
    .into_iter()
    .map(|(a, b)| (a.to_string(), b.to_string()))
    .collect();
    for i in 0..3 {
        m.insert(format!("κ{}", i + 1), format!("KAPPA[{i}]"));
        m.insert(format!("k{}", i + 1), format!("K_BARRIER[{i}]"));
    }
    for i in 0..design.observer_gains.len() {
        m.insert(format!("l{}", i + 1), format!("OBSERVER_GAINS[{i}]"));
    }
    // A law's gain names win over the barrier weights' (the flatness law's k1, k2).
    for (i, label) in design.gains.labels.iter().enumerate() {
        if let Some(name) = label.split_whitespace().next() {
            m.insert(name.to_string(), format!("GAINS[{i}]"));
        }
    }
    m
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
pub(crate) fn family_doc(design: &Design) -> String {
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
