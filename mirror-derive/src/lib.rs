//! Proc-macro front end of mirror: a device spec in, a generated controller module out.
//!
//! The spec as Rust tokens, γ as a Rust expression; the macro expands to the same module
//! as the Builder and `mirror generate` (here the paper's rectangular mirror):
//!
//! ```
//! mirror_derive::device! {
//!     name = tilted,
//!     geometry { L = 230e-6, d = 12e-6, W = 500e-6, eps = 8.85e-12 },
//!     gamma = d / (L * sin(theta)) * ln(d / (d - L * sin(theta))),
//!     c0 = eps * W * L / d,
//!     mechanics { k = 3.9e-6, omega_n = 26500.0, zeta = 0.2 },
//!     electrical { r = 100.0, cp = 3.0e-7 },
//!     operation { v_bias = 200.0, theta_min_deg = -0.2, theta_max_deg = 2.7 },
//!     controller { kappa = [0.0035, 1.0, 25.0], k = [1.0, 1.0, 1.0], sigma = [0.5, 0.5] },
//! }
//!
//! use mirror_runtime::{Controller, Plant};
//! assert_eq!(tilted::V_B, 200.0);
//! assert_eq!(tilted::Device.kappa(), [0.0035, 1.0, 25.0]);
//! // γ(θ) → 1 as θ → 0 (a removable 0/0: the module evaluates its series there).
//! let [g, ..] = tilted::gamma_family(0.0);
//! assert!((g - 1.0).abs() < 1e-12, "γ(0) = {g}");
//! // At rest with V_ap = V_B the electrode torques cancel.
//! let [_, domega, _] = tilted::Device.rhs(&[0.0, 0.0, 200.0], 200.0);
//! assert!(domega.abs() < 1e-6, "{domega}");
//! ```
//!
//! `mirror_derive::device_file!("geometries/rectangular.toml")` reads the spec from a TOML
//! file instead, relative to `CARGO_MANIFEST_DIR` (the crate is rebuilt when the file
//! changes). Both forms take the Builder's emission options as trailing entries:
//! `no_std = true`, `f32 = true`.
//!
//! The macro is a thin shell: the inline tokens are checked (expressions at their own
//! tokens), turned into the TOML schema, and handed to `mirror_codegen`; every error is
//! reported at the token it concerns, combined with `syn::Error::combine`.

use proc_macro::TokenStream;
use proc_macro2::{Span, TokenStream as TokenStream2};
use syn::parse::{Parse, ParseStream};
use syn::punctuated::Punctuated;
use syn::{braced, Expr, Ident, Token};

use mirror_codegen::{derive_for, module_tokens, parse_spec, ModuleOptions};

/// Generates a device module from an inline spec (see the crate docs for the syntax).
#[proc_macro]
pub fn device(input: TokenStream) -> TokenStream {
    let spec = syn::parse_macro_input!(input as Spec);
    match expand_inline(spec) {
        Ok(t) => t.into(),
        Err(e) => e.to_compile_error().into(),
    }
}

/// Generates a device module from a TOML file, relative to `CARGO_MANIFEST_DIR`.
#[proc_macro]
pub fn device_file(input: TokenStream) -> TokenStream {
    let args = syn::parse_macro_input!(input as FileArgs);
    match expand_file(&args) {
        Ok(t) => t.into(),
        Err(e) => e.to_compile_error().into(),
    }
}

/// `key = value` or `section { entries }`.
enum Entry {
    Value {
        key: Ident,
        value: Box<Expr>,
    },
    Section {
        key: Ident,
        entries: Punctuated<Entry, Token![,]>,
    },
}

impl Parse for Entry {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let key: Ident = input.parse()?;
        if input.peek(syn::token::Brace) {
            let content;
            braced!(content in input);
            let entries = Punctuated::parse_terminated(&content)?;
            Ok(Entry::Section { key, entries })
        } else {
            input.parse::<Token![=]>()?;
            let value: Expr = input.parse()?;
            Ok(Entry::Value {
                key,
                value: Box::new(value),
            })
        }
    }
}

struct Spec {
    entries: Punctuated<Entry, Token![,]>,
}

impl Parse for Spec {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        Ok(Spec {
            entries: Punctuated::parse_terminated(input)?,
        })
    }
}

const SECTIONS: [&str; 6] = [
    "geometry",
    "helpers",
    "mechanics",
    "electrical",
    "operation",
    "controller",
];
const EXPR_KEYS: [&str; 2] = ["gamma", "c0"];

/// A TOML document under construction, remembering which token each line came from.
struct Toml {
    text: String,
    lines: Vec<(usize, String, Span)>,
}

impl Toml {
    fn line(&mut self, key_path: String, span: Span, text: String) {
        self.text.push_str(&text);
        self.text.push('\n');
        let n = self.text.matches('\n').count();
        self.lines.push((n, key_path, span));
    }

    fn span_for(&self, line: usize, key: &str) -> Span {
        self.lines
            .iter()
            .find(|(_, k, _)| !key.is_empty() && k == key)
            .or_else(|| self.lines.iter().find(|(l, _, _)| *l == line))
            .or_else(|| {
                let sec = key.split('.').next().unwrap_or("");
                self.lines.iter().find(|(_, k, _)| k == sec)
            })
            .map(|(_, _, s)| *s)
            .unwrap_or_else(Span::call_site)
    }
}

fn toml_string(s: &str) -> String {
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            '\n' => o.push(' '),
            // TOML basic strings take no raw control characters (a CR in a description).
            c if c.is_control() => o.push_str(&format!("\\u{:04X}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

/// A numeric literal (possibly negated) as TOML, or None.
fn number(e: &Expr) -> Option<String> {
    match e {
        Expr::Lit(l) => match &l.lit {
            syn::Lit::Float(f) if f.suffix().is_empty() => {
                f.base10_parse::<f64>().ok().map(|v| format!("{v:?}"))
            }
            syn::Lit::Int(i) if i.suffix().is_empty() => {
                i.base10_parse::<f64>().ok().map(|v| format!("{v:?}"))
            }
            _ => None,
        },
        Expr::Unary(u) if matches!(u.op, syn::UnOp::Neg(_)) => {
            number(&u.expr).map(|s| format!("-{s}"))
        }
        Expr::Paren(p) => number(&p.expr),
        _ => None,
    }
}

fn value_toml(e: &Expr, as_expr: bool) -> syn::Result<String> {
    if as_expr {
        return Ok(toml_string(&quote::quote!(#e).to_string()));
    }
    if let Some(n) = number(e) {
        return Ok(n);
    }
    match e {
        Expr::Array(a) => {
            let mut items = Vec::new();
            let mut errs = Vec::new();
            for x in &a.elems {
                match value_toml(x, false) {
                    Ok(v) => items.push(v),
                    Err(e) => errs.push(e),
                }
            }
            match combine(errs) {
                Some(e) => Err(e),
                None => Ok(format!("[{}]", items.join(", "))),
            }
        }
        Expr::Lit(syn::ExprLit {
            lit: syn::Lit::Bool(b),
            ..
        }) => Ok(b.value.to_string()),
        Expr::Lit(syn::ExprLit {
            lit: syn::Lit::Str(s),
            ..
        }) => Ok(toml_string(&s.value())),
        Expr::Path(p) if p.path.get_ident().is_some() => {
            Ok(toml_string(&p.path.segments[0].ident.to_string()))
        }
        Expr::Lit(l) => Err(syn::Error::new_spanned(
            l,
            "invalid number: write a plain decimal literal such as `3.9e-6` (no suffix)",
        )),
        other => Err(syn::Error::new_spanned(
            other,
            "expected a number, an array of numbers, a string or a boolean",
        )),
    }
}

fn combine(errs: Vec<syn::Error>) -> Option<syn::Error> {
    let mut it = errs.into_iter();
    let mut first = it.next()?;
    for e in it {
        first.combine(e);
    }
    Some(first)
}

/// Checks every expression at its own tokens, with the names the spec declares in scope.
fn check_expressions(spec: &Spec) -> Vec<syn::Error> {
    use mirror_symbolic::{parse_expr, Graph, Scope};
    let mut g = Graph::new();
    let mut scope = Scope::new();
    let th = g.var("theta");
    scope.insert("theta".into(), th);
    let mut exprs: Vec<&Expr> = Vec::new();
    for e in &spec.entries {
        match e {
            Entry::Section { key, entries } if key == "geometry" || key == "helpers" => {
                for x in entries {
                    if let Entry::Value { key: k, value } = x {
                        let id = g.var(&k.to_string());
                        scope.insert(k.to_string(), id);
                        if key == "helpers" {
                            exprs.push(value);
                        }
                    }
                }
            }
            Entry::Value { key, value }
                if EXPR_KEYS.contains(&key.to_string().as_str()) && number(value).is_none() =>
            {
                exprs.push(value)
            }
            _ => {}
        }
    }
    let mut errs = Vec::new();
    for e in exprs {
        if let Err(es) = parse_expr(&mut g, e, &scope) {
            errs.extend(es.iter().map(|x| x.to_syn_error()));
        }
    }
    errs
}

/// The spec as a TOML document, and the errors of the entries that could not be written
/// (with the key paths they leave out, so that the schema's "missing key" for them is not
/// reported on top).
fn to_toml(spec: &Spec) -> (Toml, Vec<syn::Error>, Vec<String>) {
    let mut t = Toml {
        text: String::new(),
        lines: Vec::new(),
    };
    let mut errs = Vec::new();
    let mut left_out = Vec::new();
    let mut device = Vec::new();
    let mut cap = Vec::new();
    let mut sections = Vec::new();
    let mut has_gamma = false;
    for e in &spec.entries {
        match e {
            Entry::Value { key, value } => {
                let k = key.to_string();
                match k.as_str() {
                    "name" | "description" => device.push((key, value)),
                    // Emission options, the same as the Builder's.
                    "no_std" | "f32" => {}
                    "gamma" | "c0" | "normalize" => {
                        has_gamma |= k == "gamma";
                        cap.push((key, value));
                    }
                    _ => errs.push(syn::Error::new(
                        key.span(),
                        format!("unknown key `{k}`: expected name, description, gamma, c0, normalize or a section ({})", SECTIONS.join(", ")),
                    )),
                }
            }
            Entry::Section { key, entries } => {
                if SECTIONS.contains(&key.to_string().as_str()) {
                    sections.push((key, entries));
                } else {
                    errs.push(syn::Error::new(
                        key.span(),
                        format!(
                            "unknown section `{key}`: expected one of {}",
                            SECTIONS.join(", ")
                        ),
                    ));
                }
            }
        }
    }
    if !has_gamma {
        errs.push(syn::Error::new(
            Span::call_site(),
            "missing `gamma = <expression in theta>`: the capacitance scaling γ(θ) is required",
        ));
    }
    t.line("device".into(), Span::call_site(), "[device]".into());
    for (k, v) in device {
        match value_toml(v, false) {
            Ok(s) => t.line(format!("device.{k}"), k.span(), format!("{k} = {s}")),
            Err(e) => {
                errs.push(e);
                left_out.push(format!("device.{k}"));
            }
        }
    }
    t.line(
        "capacitance".into(),
        Span::call_site(),
        "[capacitance]".into(),
    );
    for (k, v) in cap {
        let as_expr = EXPR_KEYS.contains(&k.to_string().as_str()) && number(v).is_none();
        match value_toml(v, as_expr) {
            Ok(s) => t.line(
                format!("capacitance.{k}"),
                syn::spanned::Spanned::span(v),
                format!("{k} = {s}"),
            ),
            Err(e) => {
                errs.push(e);
                left_out.push(format!("capacitance.{k}"));
            }
        }
    }
    for (sec, entries) in sections {
        t.line(sec.to_string(), sec.span(), format!("[{sec}]"));
        for x in entries {
            match x {
                Entry::Value { key, value } => match value_toml(value, *sec == "helpers") {
                    Ok(s) => t.line(
                        format!("{sec}.{key}"),
                        syn::spanned::Spanned::span(value),
                        format!("{key} = {s}"),
                    ),
                    Err(e) => {
                        errs.push(e);
                        left_out.push(format!("{sec}.{key}"));
                    }
                },
                Entry::Section { key, .. } => {
                    errs.push(syn::Error::new(key.span(), "sections do not nest"))
                }
            }
        }
    }
    if !has_gamma {
        left_out.push("capacitance.gamma".into());
    }
    (t, errs, left_out)
}

/// Derives and checks the design; every error (derivation or failed check) is placed at
/// `locate(key)` with the text `render(error)`.
fn design_module(
    spec: &mirror_codegen::DeviceSpec,
    opts: &ModuleOptions,
    locate: &dyn Fn(&str) -> Span,
    render: &dyn Fn(&mirror_codegen::DesignError) -> String,
) -> syn::Result<TokenStream2> {
    let to_syn = |es: &[mirror_codegen::DesignError]| {
        combine(
            es.iter()
                .map(|e| syn::Error::new(locate(&e.key), render(e)))
                .collect(),
        )
        .unwrap_or_else(|| syn::Error::new(Span::call_site(), "design failed"))
    };
    // Expression strings are parsed with proc-macro2's fallback spans so that errors map to
    // positions inside the string; those tokens never reach the output.
    proc_macro2::fallback::force();
    let derived = derive_for(spec, opts);
    proc_macro2::fallback::unforce();
    let design = derived.map_err(|es| to_syn(&es))?;
    let fails = design.failure_errors();
    if !fails.is_empty() {
        return Err(to_syn(&fails));
    }
    Ok(module_tokens(&design, opts))
}

/// Whether a schema error is about a key the macro already reported (and left out of the
/// TOML): its "missing key" would be a second report of the same mistake.
fn already_reported(key: &str, left_out: &[String]) -> bool {
    left_out
        .iter()
        .any(|k| k == key || k.strip_suffix("_deg") == Some(key))
}

fn expand_inline(spec: Spec) -> syn::Result<TokenStream2> {
    // Every error of the spec at once, as the TOML path reports them: the expressions at
    // their tokens, the entries that are not TOML values, and the schema's checks of the rest.
    let mut errs = check_expressions(&spec);
    let (toml, toml_errs, left_out) = to_toml(&spec);
    errs.extend(toml_errs);
    let parsed = match parse_spec(&toml.text) {
        Ok(p) => Some(p),
        Err(es) => {
            errs.extend(
                es.iter()
                    .filter(|e| !already_reported(&e.key, &left_out))
                    .map(|e| {
                        syn::Error::new(
                            toml.span_for(e.line, &e.key),
                            format!("{} (key `{}`)", e.message, e.key),
                        )
                    }),
            );
            None
        }
    };
    let options = inline_options(&spec);
    if let Err(e) = &options {
        errs.push(e.clone());
    }
    if let Some(e) = combine(errs) {
        return Err(e);
    }
    let (Some(parsed), Ok(options)) = (parsed, options) else {
        return Err(syn::Error::new(Span::call_site(), "invalid spec"));
    };
    // A design error names a key; `theta_max` may have been written as `theta_max_deg`.
    let locate = |key: &str| -> Span {
        if toml.lines.iter().any(|(_, k, _)| k == key) {
            toml.span_for(0, key)
        } else {
            toml.span_for(0, &format!("{key}_deg"))
        }
    };
    design_module(&parsed, &options, &locate, &|e| e.to_string())
}

/// `no_std = true` and `f32 = true` at the top level of the inline form.
fn inline_options(spec: &Spec) -> syn::Result<ModuleOptions> {
    let mut opts = ModuleOptions::default();
    for e in &spec.entries {
        if let Entry::Value { key, value } = e {
            if key == "no_std" || key == "f32" {
                set_option(&mut opts, key, value)?;
            }
        }
    }
    Ok(opts)
}

fn set_option(opts: &mut ModuleOptions, key: &Ident, value: &Expr) -> syn::Result<()> {
    let on = match value {
        Expr::Lit(syn::ExprLit {
            lit: syn::Lit::Bool(b),
            ..
        }) => b.value,
        other => {
            return Err(syn::Error::new_spanned(
                other,
                format!("`{key}` takes `true` or `false`"),
            ))
        }
    };
    if key == "no_std" {
        opts.no_std = on;
    } else if key == "f32" {
        opts.float = if on {
            mirror_symbolic::FloatTy::F32
        } else {
            mirror_symbolic::FloatTy::F64
        };
    } else {
        return Err(syn::Error::new(
            key.span(),
            format!("unknown option `{key}`: expected `no_std` or `f32`"),
        ));
    }
    Ok(())
}

/// `"path.toml"` followed by optional `, no_std = true, f32 = true`.
struct FileArgs {
    path: syn::LitStr,
    options: Vec<(Ident, Expr)>,
}

impl Parse for FileArgs {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let path: syn::LitStr = input.parse()?;
        let mut options = Vec::new();
        while input.parse::<Option<Token![,]>>()?.is_some() {
            if input.is_empty() {
                break;
            }
            let k: Ident = input.parse()?;
            input.parse::<Token![=]>()?;
            options.push((k, input.parse()?));
        }
        Ok(FileArgs { path, options })
    }
}

fn expand_file(args: &FileArgs) -> syn::Result<TokenStream2> {
    let lit = &args.path;
    let mut opts = ModuleOptions::default();
    for (k, v) in &args.options {
        set_option(&mut opts, k, v)?;
    }
    let rel = lit.value();
    let root = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into());
    let path = std::path::Path::new(&root).join(&rel);
    let text = mirror_codegen::read_spec_file(&path).map_err(|e| match e {
        mirror_codegen::SpecLoadError::Io { source, .. } => syn::Error::new(
            lit.span(),
            format!("{rel}: error: cannot read device spec: {source}"),
        ),
        mirror_codegen::SpecLoadError::Invalid { errors, .. } => combine(
            errors
                .iter()
                .map(|e| syn::Error::new(lit.span(), e.render(&rel)))
                .collect(),
        )
        .unwrap_or_else(|| syn::Error::new(lit.span(), "invalid spec")),
    })?;
    let spec = parse_spec(&text).map_err(|es| {
        combine(
            es.iter()
                .map(|e| syn::Error::new(lit.span(), e.render(&rel)))
                .collect(),
        )
        .unwrap_or_else(|| syn::Error::new(lit.span(), "invalid spec"))
    })?;
    // Errors point at the path literal and say where in the file, as the CLI does.
    let span = lit.span();
    let module = design_module(&spec, &opts, &|_| span, &|e| e.render(&rel))?;
    let abs = path.display().to_string();
    Ok(quote::quote! {
        // Makes the compiler rebuild this crate when the spec changes.
        const _: &str = include_str!(#abs);
        #module
    })
}

#[cfg(test)]
mod tests {
    //! The macro's TOML form reports the bad-input corpus exactly as the CLI does.

    use super::{expand_file, expand_inline, FileArgs, Spec};

    /// The inline spec of the ui cases, with `edit` applied (from, to).
    fn inline_errors(edits: &[(&str, &str)]) -> Vec<String> {
        let mut src = String::from(
            "name = bad,
             gamma = d / (L * sin(theta)) * ln(d / (d - L * sin(theta))),
             geometry { W = 500e-6, L = 230e-6, d = 12e-6, eps = 8.85e-12 },
             c0 = eps * W * L / d,
             mechanics { k = 3.9e-6, omega_n = 26500.0, zeta = 0.2 },
             electrical { r = 100.0, cp = 3.0e-7 },
             controller { kappa = [0.0035, 1.0, 25.0], k = [1.0, 1.0, 1.0], sigma = [0.5, 0.5] },
             operation { v_bias = 200.0, theta_min_deg = -0.2, theta_max_deg = 2.7 },",
        );
        for (from, to) in edits {
            assert!(src.contains(from), "{from}");
            src = src.replacen(from, to, 1);
        }
        let spec: Spec = syn::parse_str(&src).expect("tokens");
        match expand_inline(spec) {
            Ok(_) => Vec::new(),
            Err(e) => e.into_iter().map(|e| e.to_string()).collect(),
        }
    }

    #[test]
    fn the_inline_form_reports_every_error_once() {
        assert_eq!(inline_errors(&[]), Vec::<String>::new());
        // An expression, an entry that is no TOML value and a key the schema does not know:
        // three stages, all reported.
        let e = inline_errors(&[
            (
                "ln(d / (d - L * sin(theta)))",
                "lnn(d / (d - L * sin(theta)))",
            ),
            ("v_bias = 200.0", "v_bias = 200.0u8"),
            ("zeta = 0.2", "zeta = 0.2, zetaa = 0.1"),
        ]);
        assert_eq!(e.len(), 3, "{e:#?}");
        assert!(e[0].contains("unknown function `lnn`"), "{e:#?}");
        assert!(e[1].starts_with("invalid number"), "{e:#?}");
        assert!(e[2].contains("unknown key `zetaa`"), "{e:#?}");
        // Every bad item of an array, an unknown top-level key and an unknown section.
        let e = inline_errors(&[
            (
                "kappa = [0.0035, 1.0, 25.0]",
                "kappa = [0.0035f32, 1.0, 25.0u8]",
            ),
            (
                "name = bad,",
                "name = bad, normalise = true, mechanic { k = 1.0 },",
            ),
        ]);
        assert_eq!(e.len(), 4, "{e:#?}");
        assert!(
            e.iter().any(|m| m.contains("unknown key `normalise`")),
            "{e:#?}"
        );
        assert!(
            e.iter().any(|m| m.contains("unknown section `mechanic`")),
            "{e:#?}"
        );
        // A left-out entry is not reported again as missing.
        let e = inline_errors(&[
            (
                "gamma = d / (L * sin(theta)) * ln(d / (d - L * sin(theta))),",
                "",
            ),
            ("theta_min_deg = -0.2", "theta_min_deg = -0.2f64"),
        ]);
        assert_eq!(e.len(), 2, "{e:#?}");
        assert!(e.iter().all(|m| !m.contains("missing key")), "{e:#?}");
    }

    #[test]
    fn the_file_form_gives_the_cli_errors_for_the_whole_corpus() {
        let expected = include_str!("../../tests/bad-inputs/EXPECTED");
        let mut n = 0;
        for line in expected
            .lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        {
            let mut parts = line.splitn(3, " | ");
            let (name, loc, msg) = (
                parts.next().unwrap_or(""),
                parts.next().unwrap_or(""),
                parts.next().unwrap_or(""),
            );
            let rel = format!("../tests/bad-inputs/{name}.toml");
            let args: FileArgs = syn::parse_str(&format!("{rel:?}")).expect("path literal");
            let err = expand_file(&args).expect_err(name).to_string();
            let want = if loc == "-" {
                format!("{rel}: error: {msg}")
            } else {
                format!("{rel}:{loc}: error: {msg}")
            };
            assert!(
                err.starts_with(&want),
                "{name}:\n  {err}\nexpected to start with\n  {want}"
            );
            n += 1;
        }
        assert!(n >= 40);
    }
}
