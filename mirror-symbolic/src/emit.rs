//! The Rust emitter: a [`Program`] printed as a Rust function or block expression.
//!
//! Output is deterministic (the same program always gives the same tokens), uses shortest
//! round-trip literals (so constants are exact), names `core::f64::consts` values by path,
//! and compiles warning-free under `-D warnings` (the fn carries a short `allow` list for
//! clippy's literal and style lints that machine-written arithmetic trips).

use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet};

use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote};

use crate::eval::{live_lets, read_regs, used_inputs};
use crate::program::{powi_plan, Block, Guard, Op, Operand, PowiFactor, Program, ESTRIN_FROM};

/// The floating-point type of the emitted code.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FloatTy {
    /// `f64` throughout.
    #[default]
    F64,
    /// `f32` throughout (constants are the `f64` values rounded to `f32`).
    F32,
}

/// Where the emitted code takes its transcendental functions from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum MathLib {
    /// Inherent `std` float methods: `x.sin()`, `x.powi(n)`.
    #[default]
    Std,
    /// Free functions of the `libm` crate (`no_std`): `libm::sin(x)`, powi as products.
    Libm,
}

/// How to emit a program.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EmitOptions {
    /// The float type of inputs, temporaries and outputs.
    pub float: FloatTy,
    /// The math library used for calls.
    pub math: MathLib,
    /// The path of the `libm` crate for [`MathLib::Libm`], e.g. `::mirror_runtime::libm`.
    pub libm_path: String,
    /// The Rust expression (e.g. `GAINS[0]`, a const in scope of the float type) each named
    /// constant ([`Program::constants`]) is written as; a name not listed is written as its
    /// value's literal.
    pub constants: BTreeMap<String, String>,
}

impl Default for EmitOptions {
    fn default() -> Self {
        EmitOptions {
            float: FloatTy::F64,
            math: MathLib::Std,
            libm_path: "libm".to_string(),
            constants: BTreeMap::new(),
        }
    }
}

/// Emits `program` as `#[doc] #[inline] pub fn name(inputs...) -> [f; N] { ... }`.
///
/// `doc` becomes the doc comment through [`doc_attrs`](crate::doc_attrs) (one `///` line per
/// line of `doc`); outside text in it must have gone through [`doc_text`](crate::doc_text) or
/// [`doc_code`](crate::doc_code).
///
/// # Panics
///
/// If `name` or an input name is not a valid Rust identifier, `opts.libm_path` is not a
/// valid path while `opts.math` is [`MathLib::Libm`], or an entry of `opts.constants` is not
/// an expression.
pub fn emit_fn(program: &Program, name: &str, doc: &str, opts: &EmitOptions) -> TokenStream {
    let cx = Cx::new(program, opts);
    let name = ident(name);
    let ty = cx.ty();
    let params = cx.inputs.iter().map(|i| quote!(#i: #ty));
    let n = proc_macro2::Literal::usize_unsuffixed(program.outputs.len());
    let body = cx.body();
    let docs = crate::doc::doc_attrs(doc);
    quote! {
        #docs
        #[inline]
        #[must_use]
        #[allow(
            clippy::approx_constant,
            clippy::eq_op,
            clippy::excessive_precision,
            clippy::unreadable_literal,
            clippy::neg_multiply,
            clippy::many_single_char_names,
            clippy::too_many_lines,
            clippy::too_many_arguments,
            clippy::suboptimal_flops
        )]
        pub fn #name(#(#params),*) -> [#ty; #n] {
            #body
        }
    }
}

/// Emits the body of [`emit_fn`] as a block expression evaluating to the output array.
///
/// The block refers to the inputs by their names in `program.inputs`, which must be in
/// scope with the float type of `opts` where the block is embedded.
///
/// # Panics
///
/// As [`emit_fn`].
pub fn emit_expr(program: &Program, opts: &EmitOptions) -> TokenStream {
    let body = Cx::new(program, opts).body();
    quote!({ #body })
}

/// Parses `tokens` as a file of items and pretty-prints it with `prettyplease`.
///
/// # Errors
///
/// If the tokens do not parse as a `syn::File` (for example a bare block expression).
pub fn format_items(tokens: &TokenStream) -> Result<String, syn::Error> {
    let file = syn::parse2::<syn::File>(tokens.clone())?;
    Ok(prettyplease::unparse(&file))
}

/// An identifier from a name, raw when the name is a keyword.
fn ident(name: &str) -> Ident {
    if syn::parse_str::<Ident>(name).is_ok() {
        Ident::new(name, Span::call_site())
    } else {
        Ident::new_raw(name, Span::call_site())
    }
}

/// The `core::{f64,f32}::consts` constants (names listed once), checked for exact equality
/// so that a literal equal to one prints as its path (clippy's `approx_constant` would flag
/// the digits).
macro_rules! core_consts {
    ($($name:ident),* $(,)?) => {
        const F64_CONSTS: &[(&str, f64)] = &[$((stringify!($name), core::f64::consts::$name)),*];
        const F32_CONSTS: &[(&str, f32)] = &[$((stringify!($name), core::f32::consts::$name)),*];
    };
}

core_consts!(
    PI,
    TAU,
    FRAC_PI_2,
    FRAC_PI_3,
    FRAC_PI_4,
    FRAC_PI_6,
    FRAC_PI_8,
    FRAC_1_PI,
    FRAC_2_PI,
    FRAC_2_SQRT_PI,
    SQRT_2,
    FRAC_1_SQRT_2,
    E,
    LOG2_E,
    LOG2_10,
    LOG10_E,
    LOG10_2,
    LN_2,
    LN_10,
);

/// A literal (or `core` constant path) for `c` in the given precision, exact round trip,
/// possibly with a leading unary minus.
pub fn literal(c: f64, float: FloatTy) -> TokenStream {
    // The value in the target precision, its shortest round-trip digits in that precision,
    // and the `core::{f64,f32}::consts` constant it equals exactly, if any.
    let (ty, suffix, v, sci, named) = match float {
        FloatTy::F64 => {
            let named = F64_CONSTS
                .iter()
                .find(|(_, k)| *k == c.abs())
                .map(|(n, _)| *n);
            (quote!(f64), "f64", c, format!("{:e}", c.abs()), named)
        }
        FloatTy::F32 => {
            let x = c as f32;
            let named = F32_CONSTS
                .iter()
                .find(|(_, k)| *k == x.abs())
                .map(|(n, _)| *n);
            (
                quote!(f32),
                "f32",
                x as f64,
                format!("{:e}", x.abs()),
                named,
            )
        }
    };
    if v.is_nan() {
        return quote!(#ty::NAN);
    }
    let body = if v.is_infinite() {
        quote!(#ty::INFINITY)
    } else if let Some(name) = named {
        let name = format_ident!("{}", name);
        quote!(::core::#ty::consts::#name)
    } else {
        let lit = syn::LitFloat::new(&format!("{}_{suffix}", decimal(&sci)), Span::call_site());
        quote!(#lit)
    };
    if v.is_sign_negative() {
        quote!(-#body)
    } else {
        body
    }
}

/// Shortest round-trip digits of a positive finite value, written plainly for moderate
/// exponents (`0.5`, `1234.0`, `0.00012`, from 1e-4 below 1e16) and in scientific form otherwise (`1.2e-5`,
/// `6.02e23`). `sci` is the `{:e}` rendering (`d.ddde±x`), which is shortest round-trip.
pub(crate) fn decimal(sci: &str) -> String {
    let (mant, exp) = sci.split_once('e').expect("{:e} has an exponent");
    let exp: i32 = exp.parse().expect("{:e} exponent is an integer");
    let digits: String = mant.chars().filter(|c| *c != '.').collect();
    let n = digits.len() as i32;
    if (-4..16).contains(&exp) {
        if exp < 0 {
            format!("0.{}{digits}", "0".repeat((-exp - 1) as usize))
        } else if exp + 1 >= n {
            format!("{digits}{}.0", "0".repeat((exp + 1 - n) as usize))
        } else {
            let (int, frac) = digits.split_at((exp + 1) as usize);
            format!("{int}.{frac}")
        }
    } else if n == 1 {
        format!("{digits}.0e{exp}")
    } else {
        format!("{}.{}e{exp}", &digits[..1], &digits[1..])
    }
}

/// The emission context of one program.
struct Cx<'p> {
    program: &'p Program,
    opts: &'p EmitOptions,
    inputs: Vec<Ident>,
    prefix: String,
    libm: Option<TokenStream>,
    /// The registers of the block being emitted that are `const` items.
    constant_regs: RefCell<BTreeSet<u32>>,
}

impl<'p> Cx<'p> {
    fn new(program: &'p Program, opts: &'p EmitOptions) -> Self {
        let inputs = program.inputs.iter().map(|n| ident(n)).collect();
        // Register names are `{prefix}{digits}...`; pick a prefix no input name extends that way.
        let mut prefix = "t".to_string();
        while program.inputs.iter().any(|n| {
            let n = n.strip_prefix("r#").unwrap_or(n);
            n.strip_prefix(prefix.as_str())
                .is_some_and(|rest| rest.starts_with(|c: char| c.is_ascii_digit()))
        }) {
            prefix.push('t');
        }
        let libm = (opts.math == MathLib::Libm).then(|| {
            let path: syn::Path = syn::parse_str(&opts.libm_path).unwrap_or_else(|e| {
                panic!(
                    "EmitOptions::libm_path {:?} is not a path: {e}",
                    opts.libm_path
                )
            });
            quote!(#path)
        });
        Cx {
            program,
            opts,
            inputs,
            prefix,
            libm,
            constant_regs: RefCell::new(BTreeSet::new()),
        }
    }

    fn ty(&self) -> TokenStream {
        match self.opts.float {
            FloatTy::F64 => quote!(f64),
            FloatTy::F32 => quote!(f32),
        }
    }

    /// A register's name: `t12`, or `T12` for a `const` item ([`Block::constant_lets`]).
    fn reg(&self, r: u32) -> Ident {
        if self.constant_regs.borrow().contains(&r) {
            format_ident!("{}{}", self.prefix.to_uppercase(), r)
        } else {
            format_ident!("{}{}", self.prefix, r)
        }
    }

    /// A named constant as the expression `opts.constants` gives, or its value's literal.
    fn named(&self, i: u32) -> TokenStream {
        let c = &self.program.constants[i as usize];
        match self.opts.constants.get(&c.name) {
            Some(e) => {
                let e: syn::Expr = syn::parse_str(e).unwrap_or_else(|err| {
                    panic!(
                        "EmitOptions::constants: {:?} for `{}` is not an expression: {err}",
                        e, c.name
                    )
                });
                quote!(#e)
            }
            None => self.constant(c.value),
        }
    }

    /// A literal (or constant path) for `c`, possibly with a leading unary minus.
    fn constant(&self, c: f64) -> TokenStream {
        literal(c, self.opts.float)
    }

    fn one(&self) -> TokenStream {
        self.constant(1.0)
    }

    /// Whether an operand prints with a leading unary minus.
    fn is_negative(&self, o: Operand) -> bool {
        match o {
            Operand::Const(c) => c.is_sign_negative() && !c.is_nan(),
            Operand::Named(i) => {
                let c = &self.program.constants[i as usize];
                !self.opts.constants.contains_key(&c.name)
                    && c.value.is_sign_negative()
                    && !c.value.is_nan()
            }
            _ => false,
        }
    }

    /// An operand as an expression usable on either side of a binary operator.
    fn operand(&self, o: Operand) -> TokenStream {
        match o {
            Operand::Reg(r) => {
                let r = self.reg(r);
                quote!(#r)
            }
            Operand::Input(i) => {
                let i = &self.inputs[i as usize];
                quote!(#i)
            }
            Operand::Const(c) => self.constant(c),
            Operand::Named(i) => self.named(i),
        }
    }

    /// An operand as a method receiver (parenthesised when it has a unary minus).
    fn receiver(&self, o: Operand) -> TokenStream {
        let t = self.operand(o);
        if self.is_negative(o) {
            quote!((#t))
        } else {
            t
        }
    }

    /// A call of a libm function `name` (with `f` appended for `f32`).
    fn libm_call(&self, name: &str, args: &[TokenStream]) -> TokenStream {
        let path = self.libm.as_ref().expect("libm path set for MathLib::Libm");
        let f = match self.opts.float {
            FloatTy::F64 => format_ident!("{}", name),
            FloatTy::F32 => format_ident!("{}f", name),
        };
        quote!(#path::#f(#(#args),*))
    }

    /// `|x − c| < r` for a guard.
    fn guard(&self, g: &Guard) -> TokenStream {
        let x = &self.inputs[g.input as usize];
        let r = self.constant(g.radius);
        let c = (g.center != 0.0).then(|| self.constant(g.center));
        match (&self.libm, c) {
            (None, None) => quote!(#x.abs() < #r),
            (None, Some(c)) => quote!((#x - #c).abs() < #r),
            (Some(_), None) => {
                let abs = self.libm_call("fabs", &[quote!(#x)]);
                quote!(#abs < #r)
            }
            (Some(_), Some(c)) => {
                let abs = self.libm_call("fabs", &[quote!(#x - #c)]);
                quote!(#abs < #r)
            }
        }
    }

    /// The statements computing register `dst` by `op`; `read` holds the registers the block
    /// reads (an unread half of a `sin_cos` binds `_`).
    #[expect(
        clippy::too_many_lines,
        reason = "over the 150-line rule; to be split along its seams"
    )]
    fn let_stmts(&self, dst: u32, op: &Op, read: &BTreeSet<u32>, out: &mut Vec<TokenStream>) {
        let d = self.reg(dst);
        let rhs = match op {
            Op::SinCos(a) => {
                let name = |r: u32| {
                    if read.contains(&r) {
                        let r = self.reg(r);
                        quote!(#r)
                    } else {
                        quote!(_)
                    }
                };
                let (s, c) = (name(dst), name(dst + 1));
                let call = match self.libm {
                    None => {
                        let a = self.receiver(*a);
                        quote!(#a.sin_cos())
                    }
                    Some(_) => {
                        let a = self.operand(*a);
                        self.libm_call("sincos", &[a])
                    }
                };
                out.push(quote!(let (#s, #c) = #call;));
                return;
            }
            Op::Add(a, b) => {
                let (a, b) = (self.operand(*a), self.operand(*b));
                quote!(#a + #b)
            }
            Op::Sub(a, b) => {
                let (a, b) = (self.operand(*a), self.operand(*b));
                quote!(#a - #b)
            }
            Op::Mul(a, b) => {
                let (a, b) = (self.operand(*a), self.operand(*b));
                quote!(#a * #b)
            }
            Op::Div(a, b) => {
                let (a, b) = (self.operand(*a), self.operand(*b));
                quote!(#a / #b)
            }
            Op::Neg(a) => match *a {
                // −c is exact: fold it rather than print `--c`.
                Operand::Const(c) => self.constant(-c),
                a => {
                    let t = self.operand(a);
                    if self.is_negative(a) {
                        quote!(-(#t))
                    } else {
                        quote!(-#t)
                    }
                }
            },
            Op::Powi(a, n) => match self.libm {
                None => {
                    let a = self.receiver(*a);
                    let e = proc_macro2::Literal::u32_unsuffixed(n.unsigned_abs());
                    if *n < 0 {
                        quote!(#a.powi(-#e))
                    } else {
                        quote!(#a.powi(#e))
                    }
                }
                Some(_) => self.powi_chain(dst, *a, *n, out),
            },
            Op::Powf(a, b) => match self.libm {
                None => {
                    let (a, b) = (self.receiver(*a), self.operand(*b));
                    quote!(#a.powf(#b))
                }
                Some(_) => {
                    let (a, b) = (self.operand(*a), self.operand(*b));
                    self.libm_call("pow", &[a, b])
                }
            },
            Op::Call(f, a) => match self.libm {
                None => {
                    let a = self.receiver(*a);
                    let m = format_ident!("{}", f.name());
                    quote!(#a.#m())
                }
                Some(_) => {
                    let a = self.operand(*a);
                    self.libm_call(f.libm_name(), &[a])
                }
            },
            Op::Poly(a, c) if c.len() >= ESTRIN_FROM => {
                // Long series: the coefficients one per line in a const array, then Estrin's
                // scheme level by level (`program::estrin`, the evaluator's definition: pairs
                // b[2i] + b[2i+1]·p with p = x, x², x⁴, …, an odd last value carried over),
                // so that a reviewer reads a table and a few short levels, and the levels'
                // multiply–adds are independent instead of one long Horner chain.
                let x = self.operand(*a);
                let ty = self.ty();
                let n = proc_macro2::Literal::usize_unsuffixed(c.len());
                let cs: Vec<TokenStream> = c.iter().map(|&k| self.constant(k)).collect();
                let idx = proc_macro2::Literal::usize_unsuffixed;
                // The first level reads C into `b`; the others pair up `b` in place (b[i] is
                // written after b[2i], b[2i+1] are read, and no later pair reads it again).
                let mut m = c.len();
                let first: Vec<TokenStream> = (0..m.div_ceil(2))
                    .map(|i| {
                        let (e, o) = (idx(2 * i), idx(2 * i + 1));
                        if 2 * i + 1 < m {
                            quote!(C[#e] + C[#o] * x)
                        } else {
                            quote!(C[#e])
                        }
                    })
                    .collect();
                m = m.div_ceil(2);
                let mut body = Vec::new();
                let mut level = 1;
                while m > 1 {
                    body.push(if level == 1 {
                        quote!(let p = x * x;)
                    } else {
                        quote!(let p = p * p;)
                    });
                    for i in 0..m / 2 {
                        let (d, e, o) = (idx(i), idx(2 * i), idx(2 * i + 1));
                        // b[0] += b[1]·p is b[0] + b[1]·p, the same IEEE operations.
                        body.push(if i == 0 {
                            quote!(b[0] += b[1] * p;)
                        } else {
                            quote!(b[#d] = b[#e] + b[#o] * p;)
                        });
                    }
                    if m % 2 == 1 {
                        let (d, last) = (idx(m / 2), idx(m - 1));
                        body.push(quote!(b[#d] = b[#last];));
                    }
                    m -= m / 2;
                    level += 1;
                }
                // `static`, not `const`: a debug build would copy a const array onto the stack
                // at every `C[i]` (kilobytes per series); a static is read in place, and `b`
                // is one array per series.
                let b_decl = if body.is_empty() {
                    quote!(let b = [#(#first),*];)
                } else {
                    quote!(let mut b = [#(#first),*];)
                };
                quote!({
                    static C: [#ty; #n] = [#(#cs),*];
                    let x = #x;
                    #b_decl
                    #(#body)*
                    b[0]
                })
            }
            Op::Poly(a, c) => {
                let x = self.operand(*a);
                let mut it = c.iter().rev();
                let mut acc = it
                    .next()
                    .map_or_else(|| self.constant(0.0), |&c| self.constant(c));
                let mut first = true;
                for &ck in it {
                    let ck = self.constant(ck);
                    acc = if first {
                        quote!(#ck + #x * #acc)
                    } else {
                        quote!(#ck + #x * (#acc))
                    };
                    first = false;
                }
                acc
            }
        };
        if self.constant_regs.borrow().contains(&dst) {
            let ty = self.ty();
            out.push(quote!(const #d: #ty = #rhs;));
        } else {
            out.push(quote!(let #d = #rhs;));
        }
    }

    /// `a^n` as the multiplication chain of compiler-rt's `__powidf2` (so it matches
    /// `powi`, [`powi_plan`]): temporaries `{reg}_p{k}`; returns the final expression.
    fn powi_chain(&self, dst: u32, a: Operand, n: i32, out: &mut Vec<TokenStream>) -> TokenStream {
        if n == 0 {
            return self.one();
        }
        let plan = powi_plan(n);
        let base = self.operand(a);
        let name = |k: usize| format_ident!("{}{}_p{}", self.prefix, dst, k);
        let factor = |f: PowiFactor| match f {
            PowiFactor::Base => base.clone(),
            PowiFactor::Temp(k) => {
                let t = name(k);
                quote!(#t)
            }
        };
        for (k, &(x, y)) in plan.temps.iter().enumerate() {
            let (t, x, y) = (name(k), factor(x), factor(y));
            out.push(quote!(let #t = #x * #y;));
        }
        let result = match plan.result {
            (x, None) => factor(x),
            (x, Some(y)) => {
                let (x, y) = (factor(x), factor(y));
                quote!(#x * #y)
            }
        };
        let one = self.one();
        match (plan.reciprocal, plan.result.1.is_some()) {
            (false, _) => result,
            (true, false) => quote!(#one / #result),
            (true, true) => quote!(#one / (#result)),
        }
    }

    /// The statements and output array of a block.
    fn block(&self, block: &Block) -> TokenStream {
        let live = live_lets(block);
        let read = read_regs(block);
        *self.constant_regs.borrow_mut() = block
            .lets
            .iter()
            .zip(block.constant_lets())
            .filter(|(_, c)| *c)
            .map(|(l, _)| l.dst)
            .collect();
        let mut stmts = Vec::new();
        for (l, &is_live) in block.lets.iter().zip(&live) {
            if is_live {
                self.let_stmts(l.dst, &l.op, &read, &mut stmts);
            }
        }
        let outs = block.outputs.iter().map(|&o| self.operand(o));
        quote! {
            #(#stmts)*
            [#(#outs),*]
        }
    }

    /// The statements of the function body (without braces).
    fn body(&self) -> TokenStream {
        let used = used_inputs(self.program);
        let silence = self
            .inputs
            .iter()
            .enumerate()
            .filter(|(k, _)| !used.contains(&(*k as u32)))
            .map(|(_, i)| quote!(let _ = #i;));
        let fallback = self.block(&self.program.fallback);
        if self.program.variants.is_empty() {
            return quote!(#(#silence)* #fallback);
        }
        let arms = self.program.variants.iter().map(|v| {
            let g = self.guard(&v.guard);
            let b = self.block(&v.block);
            quote!(if #g { #b })
        });
        quote! {
            #(#silence)*
            #(#arms)else* else { #fallback }
        }
    }
}
