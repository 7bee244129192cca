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
//! tokens), turned into the spec's tree (`mirror_codegen::spec::tree`, each key and value
//! spanned by its token) and validated by the one schema (`mirror_codegen::spec::spec_from_tree`);
//! every error is reported at the token it concerns, combined with `syn::Error::combine`.
#![warn(clippy::too_many_lines)]

use proc_macro::TokenStream;
use proc_macro2::{Span, TokenStream as TokenStream2};
use syn::parse::{Parse, ParseStream};
use syn::punctuated::Punctuated;
use syn::{braced, Expr, Ident, Token};

use mirror_codegen::spec::tree::{Key, Node, Raw};
use mirror_codegen::spec::{spec_from_tree, CAPACITANCE_KEYS, DEVICE_KEYS};
use mirror_codegen::{derive_for, module_tokens, parse_spec, ModuleOptions};
use std::collections::BTreeMap;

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

const EXPR_KEYS: [&str; 2] = ["gamma", "c0"];

/// The sections the inline form takes as `section { ... }`: the schema's tables but
/// `[device]` and `[capacitance]`, whose keys are written at the top level.
fn sections() -> impl Iterator<Item = &'static str> {
    mirror_codegen::spec::ROOT_KEYS
        .iter()
        .copied()
        .filter(|t| *t != "device" && *t != "capacitance")
}

/// The spec tree under construction. Every key and value gets the span `i..i + 1`, `i` its
/// index in `spans`, the macro token it came from: the schema's errors carry those spans
/// back, so each one is reported at its token.
#[derive(Default)]
struct Tree {
    spans: Vec<Span>,
    /// The value token of each key path that was written (where design errors go).
    values: BTreeMap<String, Span>,
    /// Errors of entries that are no spec values.
    errs: Vec<syn::Error>,
    /// The key paths those entries leave out.
    left_out: Vec<String>,
}

impl Tree {
    fn at(&mut self, span: Span) -> Option<std::ops::Range<usize>> {
        self.spans.push(span);
        Some(self.spans.len() - 1..self.spans.len())
    }

    fn key(&mut self, k: &Ident) -> Key {
        Key {
            name: k.to_string(),
            span: self.at(k.span()),
        }
    }

    fn node(&mut self, span: Span, value: Raw) -> Node {
        Node {
            span: self.at(span),
            value,
        }
    }

    /// The entry `k = v` at `path`, or None (an error recorded) if `v` is no spec value.
    fn entry(&mut self, path: String, k: &Ident, v: &Expr, as_expr: bool) -> Option<(Key, Node)> {
        // The key's span first: errors come in span order, as in a file.
        let key = self.key(k);
        match value_node(self, v, as_expr) {
            Ok(n) => {
                self.values.insert(path, syn::spanned::Spanned::span(v));
                Some((key, n))
            }
            Err(e) => {
                self.errs.push(e);
                self.left_out.push(path);
                None
            }
        }
    }

    /// The table `name` of the root, blamed on `span`.
    fn table(&mut self, name: &str, span: Span, entries: Vec<(Key, Node)>) -> (Key, Node) {
        let key = Key {
            name: name.to_string(),
            span: self.at(span),
        };
        (key, self.node(span, Raw::Table(entries)))
    }

    /// The token of an error's span.
    fn span_of(&self, range: &std::ops::Range<usize>) -> Span {
        self.spans
            .get(range.start)
            .copied()
            .unwrap_or_else(Span::call_site)
    }

    /// The token of a key path: its value as written, also for `theta_max` written as
    /// `theta_max_deg`, else its section.
    fn locate(&self, key: &str) -> Span {
        let section = key.split('.').next().unwrap_or("");
        self.values
            .get(key)
            .or_else(|| self.values.get(&format!("{key}_deg")))
            .or_else(|| self.values.get(section))
            .copied()
            .unwrap_or_else(Span::call_site)
    }
}

/// A numeric literal (possibly negated), or None.
fn number(e: &Expr) -> Option<f64> {
    match e {
        Expr::Lit(l) => match &l.lit {
            syn::Lit::Float(f) if f.suffix().is_empty() => f.base10_parse::<f64>().ok(),
            syn::Lit::Int(i) if i.suffix().is_empty() => i.base10_parse::<f64>().ok(),
            _ => None,
        },
        Expr::Unary(u) if matches!(u.op, syn::UnOp::Neg(_)) => number(&u.expr).map(|v| -v),
        Expr::Paren(p) => number(&p.expr),
        _ => None,
    }
}

/// An entry's value as a tree node: an expression (as its Rust text), a number, an array of
/// them, a string, an identifier (as a string) or a boolean.
fn value_node(t: &mut Tree, e: &Expr, as_expr: bool) -> syn::Result<Node> {
    let span = syn::spanned::Spanned::span(e);
    if as_expr {
        return Ok(t.node(span, Raw::Str(quote::quote!(#e).to_string())));
    }
    if let Some(v) = number(e) {
        return Ok(t.node(span, Raw::Float(v)));
    }
    let value = match e {
        Expr::Array(a) => {
            let mut items = Vec::new();
            let mut errs = Vec::new();
            for x in &a.elems {
                match value_node(t, x, false) {
                    Ok(v) => items.push(v),
                    Err(e) => errs.push(e),
                }
            }
            if let Some(e) = combine(errs) {
                return Err(e);
            }
            Raw::Array(items)
        }
        Expr::Lit(syn::ExprLit {
            lit: syn::Lit::Bool(b),
            ..
        }) => Raw::Bool(b.value),
        Expr::Lit(syn::ExprLit {
            lit: syn::Lit::Str(s),
            ..
        }) => Raw::Str(s.value()),
        Expr::Path(p) if p.path.get_ident().is_some() => {
            Raw::Str(p.path.segments[0].ident.to_string())
        }
        Expr::Lit(l) => {
            return Err(syn::Error::new_spanned(
                l,
                "invalid number: write a plain decimal literal such as `3.9e-6` (no suffix)",
            ))
        }
        other => {
            return Err(syn::Error::new_spanned(
                other,
                "expected a number, an array of numbers, a string or a boolean",
            ))
        }
    };
    Ok(t.node(span, value))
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

/// The spec as the schema's tree; `t.errs` gets the errors of the entries that could not be
/// put in it, and `t.left_out` the key paths they leave out (so that the schema's "missing
/// key" for them is not reported on top).
fn to_tree(spec: &Spec, t: &mut Tree) -> Raw {
    let (mut device, mut cap, mut sections_in) = (Vec::new(), Vec::new(), Vec::new());
    for e in &spec.entries {
        match e {
            Entry::Value { key, value } => {
                let k = key.to_string();
                if DEVICE_KEYS.contains(&k.as_str()) {
                    device.push((key, value));
                } else if CAPACITANCE_KEYS.contains(&k.as_str()) {
                    cap.push((key, value));
                } else if k != "no_std" && k != "f32" {
                    // (no_std and f32 are the Builder's emission options, read below.)
                    let known = DEVICE_KEYS.iter().chain(CAPACITANCE_KEYS);
                    t.errs.push(syn::Error::new(
                        key.span(),
                        format!(
                            "unknown key `{k}`: expected {} or a section ({})",
                            known.copied().collect::<Vec<_>>().join(", "),
                            sections().collect::<Vec<_>>().join(", ")
                        ),
                    ));
                }
            }
            Entry::Section { key, entries } => {
                if sections().any(|s| key == s) {
                    sections_in.push((key, entries));
                } else {
                    t.errs.push(syn::Error::new(
                        key.span(),
                        format!(
                            "unknown section `{key}`: expected one of {}",
                            sections().collect::<Vec<_>>().join(", ")
                        ),
                    ));
                }
            }
        }
    }
    if !cap.iter().any(|(k, _)| *k == "gamma") {
        t.errs.push(syn::Error::new(
            Span::call_site(),
            "missing `gamma = <expression in theta>`: the capacitance scaling γ(θ) is required",
        ));
        t.left_out.push("capacitance.gamma".to_string());
    }
    let mut root = Vec::new();
    let d = device
        .into_iter()
        .filter_map(|(k, v)| t.entry(format!("device.{k}"), k, v, false))
        .collect();
    root.push(t.table("device", Span::call_site(), d));
    let c = cap
        .into_iter()
        .filter_map(|(k, v)| {
            let as_expr = EXPR_KEYS.contains(&k.to_string().as_str()) && number(v).is_none();
            t.entry(format!("capacitance.{k}"), k, v, as_expr)
        })
        .collect();
    root.push(t.table("capacitance", Span::call_site(), c));
    for (sec, entries) in sections_in {
        t.values.insert(sec.to_string(), sec.span());
        let mut items = Vec::new();
        for x in entries {
            match x {
                Entry::Value { key, value } => {
                    let path = format!("{sec}.{key}");
                    items.extend(t.entry(path, key, value, *sec == "helpers"));
                }
                Entry::Section { key, .. } => t
                    .errs
                    .push(syn::Error::new(key.span(), "sections do not nest")),
            }
        }
        root.push(t.table(&sec.to_string(), sec.span(), items));
    }
    Raw::Table(root)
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
    // their tokens, the entries that are no spec values, and the schema's checks of the rest.
    let mut errs = check_expressions(&spec);
    let mut tree = Tree::default();
    let root = to_tree(&spec, &mut tree);
    errs.append(&mut tree.errs);
    let parsed = match spec_from_tree(root) {
        Ok(p) => Some(p),
        Err(es) => {
            errs.extend(
                es.iter()
                    .filter(|e| !already_reported(&e.key, &tree.left_out))
                    .map(|e| {
                        syn::Error::new(
                            tree.span_of(&e.span),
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
    // A design error names a key: it is reported at that key's value.
    design_module(&parsed, &options, &|key| tree.locate(key), &|e| {
        e.to_string()
    })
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
            // `name | line:col | key | message`; the key is the CLI's `--json` field.
            let mut parts = line.splitn(4, " | ");
            let (name, loc, key, msg) = (
                parts.next().unwrap_or(""),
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
            if key != "-" {
                let named = format!("(key `{key}`)");
                assert!(err.contains(&named), "{name}: {err} does not name {named}");
            }
            n += 1;
        }
        assert!(n >= 40);
    }
}
