//! From Rust expression syntax (`syn::Expr`) to graph nodes.
//!
//! The grammar: numeric literals, names from a scope (parameters, helpers, the variable),
//! `pi`, `+ - * /`, unary minus, parentheses, and the functions `sin cos tan asin acos atan
//! sinh cosh tanh exp ln log10 sqrt abs` (plus `exp_m1`, `ln_1p`) and `powi(x, n)`,
//! `powf(x, y)`, in call form `sin(x)` and method form `x.sin()`. Everything else is an
//! [`ExprError`] that names the construct and carries its span; nothing panics.

use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;

use proc_macro2::Span;
use syn::spanned::Spanned;
use syn::{BinOp, Expr, Lit, UnOp};

use crate::graph::{Graph, NodeId};
use crate::program::Func;

/// Nesting deeper than this is rejected (protects every recursive pass downstream).
pub const MAX_DEPTH: usize = 200;
/// Sources longer than this (in bytes) are rejected.
pub const MAX_SOURCE_LEN: usize = 1 << 20;
/// An expression may have at most this many distinct graph nodes, counted after helpers are
/// substituted (a helper used twice counts once). The built-in γ's have 20–30; the
/// `mirror bench` synthetic γ of 256 strips has about 3 300.
pub const MAX_NODES: usize = 10_000;
/// An expression's graph may be at most this deep after helpers are substituted (brackets
/// nest at most [`MAX_DEPTH`] deep in one source, and `a − (b − …)` takes two graph levels
/// per bracket). Keeps the recursive lowering's stack bounded.
pub const MAX_GRAPH_DEPTH: usize = 2 * MAX_DEPTH;
/// Runs of `+ −` or `* /` longer than this are combined at once (see the parser).
const PAIRWISE_RUN: usize = 32;

/// An error in an expression, located at the offending construct.
#[derive(Clone, Debug)]
pub struct ExprError {
    /// What is wrong, naming the construct.
    pub message: String,
    /// What to write instead, where there is an obvious fix.
    pub hint: Option<String>,
    /// The span of the construct (a compiler span in a proc-macro, a fallback span otherwise).
    pub span: Span,
    /// The byte range within the source text, when the expression was parsed from a string.
    pub range: Option<Range<usize>>,
}

impl ExprError {
    fn new(span: Span, message: impl Into<String>) -> Self {
        ExprError {
            message: message.into(),
            hint: None,
            span,
            range: None,
        }
    }

    fn hint(mut self, h: impl Into<String>) -> Self {
        self.hint = Some(h.into());
        self
    }

    /// The message with its hint, on one line.
    pub fn full_message(&self) -> String {
        match &self.hint {
            Some(h) => format!("{} (hint: {h})", self.message),
            None => self.message.clone(),
        }
    }

    /// As a `syn::Error` at the construct's span (for proc-macro diagnostics).
    pub fn to_syn_error(&self) -> syn::Error {
        syn::Error::new(self.span, self.full_message())
    }

    /// Renders as `origin:line:col: message` for an expression whose text is `source`,
    /// given the 1-based line and column of the text's first byte within its file.
    pub fn render_in(&self, origin: &str, source: &str, line0: usize, col0: usize) -> String {
        let (line, col) = match &self.range {
            Some(r) => {
                let before = &source[..r.start.min(source.len())];
                let nl = before.matches('\n').count();
                let last = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
                let c = before[last..].chars().count();
                if nl == 0 {
                    (line0, col0 + c)
                } else {
                    (line0 + nl, 1 + c)
                }
            }
            None => (line0, col0),
        };
        format!("{origin}:{line}:{col}: {}", self.full_message())
    }
}

impl fmt::Display for ExprError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.range {
            Some(r) => write!(f, "at {}..{}: {}", r.start, r.end, self.full_message()),
            None => f.write_str(&self.full_message()),
        }
    }
}

impl std::error::Error for ExprError {}

/// Names visible to an expression: each maps to a node (a symbol, a constant or a helper).
pub type Scope = BTreeMap<String, NodeId>;

/// Parses `src` (Rust expression syntax) into the graph.
///
/// Errors carry byte ranges into `src`. Several independent errors are reported together.
pub fn parse_str(graph: &mut Graph, src: &str, scope: &Scope) -> Result<NodeId, Vec<ExprError>> {
    if let Some(e) = precheck(src) {
        return Err(vec![e]);
    }
    let expr: Expr = match syn::parse_str(src) {
        Ok(e) => e,
        Err(e) => {
            let mut err = ExprError::new(e.span(), format!("syntax error: {e}"));
            err.range = span_range(src, e.span());
            if err
                .range
                .as_ref()
                .is_some_and(|r| r.start >= src.trim_end().len())
            {
                err.message = format!("syntax error: {e} (the expression ends too early)");
            }
            return Err(vec![err]);
        }
    };
    parse_expr(graph, &expr, scope).map_err(|errs| {
        errs.into_iter()
            .map(|mut e| {
                e.range = span_range(src, e.span);
                e
            })
            .collect()
    })
}

/// Lowers an already parsed expression (e.g. proc-macro input) into the graph.
pub fn parse_expr(graph: &mut Graph, expr: &Expr, scope: &Scope) -> Result<NodeId, Vec<ExprError>> {
    let mut p = Parser {
        graph,
        scope,
        errors: Vec::new(),
    };
    let r = p.expr(expr, 0);
    if p.graph.exhausted() {
        // Results built past the graph's budget are NaN placeholders: report the size only.
        return Err(vec![ExprError::new(
            start_span(expr),
            format!(
                "expression is too large: it needs more than the graph's budget of {} nodes",
                p.graph.node_budget()
            ),
        )]);
    }
    match (r, p.errors.is_empty()) {
        (Some(id), true) => check_size(p.graph, id, expr).map(|()| id),
        _ => {
            let mut errs = p.errors;
            if errs.is_empty() {
                errs.push(ExprError::new(expr.span(), "invalid expression"));
            }
            Err(errs)
        }
    }
}

/// The limits on an expression's graph, helpers substituted: [`MAX_NODES`] and
/// [`MAX_GRAPH_DEPTH`].
fn check_size(graph: &Graph, id: NodeId, expr: &Expr) -> Result<(), Vec<ExprError>> {
    let (size, depth) = graph.size_and_depth(id);
    let span = start_span(expr);
    if size > MAX_NODES {
        return Err(vec![ExprError::new(
            span,
            format!(
                "expression has {size} distinct nodes after substituting helpers; the limit is {MAX_NODES}"
            ),
        )
        .hint("simplify it, or fit fewer terms")]);
    }
    if depth > MAX_GRAPH_DEPTH {
        return Err(vec![ExprError::new(
            span,
            format!(
                "expression is {depth} levels deep after substituting helpers; the limit is {MAX_GRAPH_DEPTH}"
            ),
        )
        .hint("helpers that nest each other are substituted: flatten the nesting")]);
    }
    Ok(())
}

/// The span of an expression's first token, found without recursion (`Expr::span` walks the
/// whole tree, which overflows the stack for a left-nested chain of 10⁴ terms).
fn start_span(mut e: &Expr) -> Span {
    loop {
        e = match e {
            Expr::Binary(b) => &b.left,
            Expr::MethodCall(m) => &m.receiver,
            Expr::Call(c) => &c.func,
            Expr::Paren(p) => return p.paren_token.span.open(),
            Expr::Unary(u) => return u.op.span(),
            Expr::Lit(l) => return l.lit.span(),
            Expr::Path(p) => return p.span(),
            _ => return Span::call_site(),
        };
    }
}

/// Cheap checks before handing text to syn: emptiness, size, brackets, nesting depth.
fn precheck(src: &str) -> Option<ExprError> {
    let at = |r: Range<usize>, msg: String| {
        let mut e = ExprError::new(Span::call_site(), msg);
        e.range = Some(r);
        e
    };
    if src.trim().is_empty() {
        return Some(at(0..src.len(), "empty expression".into()).hint("write e.g. `1 - theta`"));
    }
    if src.len() > MAX_SOURCE_LEN {
        return Some(at(
            0..0,
            format!(
                "expression is {} bytes long; the limit is {MAX_SOURCE_LEN}",
                src.len()
            ),
        ));
    }
    let mut stack: Vec<(char, usize)> = Vec::new();
    for (i, c) in src.char_indices() {
        match c {
            '(' | '[' | '{' => {
                stack.push((c, i));
                if stack.len() > MAX_DEPTH {
                    return Some(
                        at(
                            i..i + 1,
                            format!("expression nested deeper than {MAX_DEPTH} levels"),
                        )
                        .hint("name intermediate results as helpers"),
                    );
                }
            }
            ')' | ']' | '}' => {
                let open = match c {
                    ')' => '(',
                    ']' => '[',
                    _ => '{',
                };
                match stack.pop() {
                    Some((o, _)) if o == open => {}
                    Some((o, j)) => {
                        return Some(at(
                            j..i + 1,
                            format!("mismatched brackets: `{o}` closed by `{c}`"),
                        ))
                    }
                    None => return Some(at(i..i + 1, format!("unmatched `{c}`"))),
                }
            }
            '"' => {
                return Some(at(
                    i..i + 1,
                    "string literals are not allowed in expressions".into(),
                ))
            }
            _ => {}
        }
    }
    if let Some((o, j)) = stack.pop() {
        return Some(at(j..j + 1, format!("unclosed `{o}`")));
    }
    None
}

/// Maps a fallback span back to a byte range of `src` (needs proc-macro2's span-locations).
fn span_range(src: &str, span: Span) -> Option<Range<usize>> {
    let (s, e) = (span.start(), span.end());
    if s.line == 0 {
        return None;
    }
    let off = |line: usize, col: usize| -> Option<usize> {
        let mut cur = 0usize;
        for (i, l) in src.split('\n').enumerate() {
            if i + 1 == line {
                let b = l.char_indices().nth(col).map(|(b, _)| b).unwrap_or(l.len());
                return Some(cur + b);
            }
            cur += l.len() + 1;
        }
        None
    };
    let a = off(s.line, s.column)?;
    let b = off(e.line, e.column).unwrap_or(a).max(a);
    Some(a..b)
}

struct Parser<'g, 's> {
    graph: &'g mut Graph,
    scope: &'s Scope,
    errors: Vec<ExprError>,
}

fn construct_name(e: &Expr) -> &'static str {
    match e {
        Expr::Array(_) => "array literals",
        Expr::Assign(_) => "assignments",
        Expr::Async(_) => "async blocks",
        Expr::Await(_) => "`.await`",
        Expr::Block(_) => "blocks",
        Expr::Break(_) => "`break`",
        Expr::Cast(_) => "casts (`as`)",
        Expr::Closure(_) => "closures",
        Expr::Const(_) => "const blocks",
        Expr::Continue(_) => "`continue`",
        Expr::Field(_) => "field access",
        Expr::ForLoop(_) => "`for` loops",
        Expr::If(_) => "`if` expressions",
        Expr::Index(_) => "indexing",
        Expr::Infer(_) => "`_`",
        Expr::Let(_) => "`let`",
        Expr::Loop(_) => "`loop`",
        Expr::Macro(_) => "macro invocations",
        Expr::Match(_) => "`match`",
        Expr::Range(_) => "ranges",
        Expr::RawAddr(_) => "raw addresses",
        Expr::Reference(_) => "references",
        Expr::Repeat(_) => "array repeats",
        Expr::Return(_) => "`return`",
        Expr::Struct(_) => "struct literals",
        Expr::Try(_) => "the `?` operator",
        Expr::TryBlock(_) => "try blocks",
        Expr::Tuple(_) => "tuples",
        Expr::Unsafe(_) => "unsafe blocks",
        Expr::While(_) => "`while` loops",
        Expr::Yield(_) => "`yield`",
        _ => "this construct",
    }
}

fn binop_name(op: &BinOp) -> &'static str {
    match op {
        BinOp::Rem(_) => "%",
        BinOp::And(_) => "&&",
        BinOp::Or(_) => "||",
        BinOp::BitAnd(_) => "&",
        BinOp::BitOr(_) => "|",
        BinOp::Shl(_) => "<<",
        BinOp::Shr(_) => ">>",
        BinOp::Eq(_) => "==",
        BinOp::Lt(_) => "<",
        BinOp::Le(_) => "<=",
        BinOp::Ne(_) => "!=",
        BinOp::Ge(_) => ">=",
        BinOp::Gt(_) => ">",
        _ => "compound assignment",
    }
}

/// Edit distance, for "did you mean" hints.
fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}

fn suggest<'a>(name: &str, candidates: impl Iterator<Item = &'a str>) -> Option<String> {
    candidates
        .map(|c| (distance(name, c), c))
        .filter(|(d, c)| *d <= 2.max(c.len() / 3) && *d < name.chars().count().max(2))
        .min()
        .map(|(_, c)| c.to_string())
}

const FUNC_NAMES: &[&str] = &[
    "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "exp_m1", "ln",
    "ln_1p", "log10", "sqrt", "abs", "powi", "powf",
];

impl Parser<'_, '_> {
    fn err(&mut self, e: ExprError) -> Option<NodeId> {
        self.errors.push(e);
        None
    }

    fn check_finite(&mut self, id: NodeId, span: Span) -> Option<NodeId> {
        match self.graph.as_const(id) {
            Some(v) if !v.is_finite() => self.err(ExprError::new(
                span,
                format!("constant subexpression evaluates to {v}"),
            )),
            _ => Some(id),
        }
    }

    fn expr(&mut self, e: &Expr, depth: usize) -> Option<NodeId> {
        if depth > MAX_DEPTH {
            return self.err(
                ExprError::new(
                    e.span(),
                    format!("expression nested deeper than {MAX_DEPTH} levels"),
                )
                .hint("name intermediate results as helpers"),
            );
        }
        match e {
            Expr::Lit(l) => self.literal(&l.lit),
            Expr::Paren(p) => self.expr(&p.expr, depth + 1),
            Expr::Group(g) => self.expr(&g.expr, depth + 1),
            Expr::Path(p) => self.path(p),
            Expr::Unary(u) => match u.op {
                UnOp::Neg(_) => {
                    let a = self.expr(&u.expr, depth + 1)?;
                    Some(self.graph.neg(a))
                }
                UnOp::Not(_) => self.err(ExprError::new(u.op.span(), "`!` is not supported")),
                _ => self.err(ExprError::new(
                    u.op.span(),
                    "dereference `*` is not supported",
                )),
            },
            Expr::Binary(_) => self.binary_chain(e, depth),
            Expr::Call(c) => {
                let name = match &*c.func {
                    Expr::Path(p) if p.qself.is_none() && p.path.segments.len() == 1 => {
                        p.path.segments[0].ident.to_string()
                    }
                    other => {
                        return self.err(ExprError::new(
                            other.span(),
                            "only the functions of the expression language can be called",
                        ))
                    }
                };
                let args: Vec<&Expr> = c.args.iter().collect();
                self.function(&name, c.func.span(), e.span(), &args, depth)
            }
            Expr::MethodCall(m) => {
                if let Some(t) = &m.turbofish {
                    return self.err(ExprError::new(
                        t.span(),
                        "turbofish `::<>` is not supported",
                    ));
                }
                let name = m.method.to_string();
                let mut args: Vec<&Expr> = vec![&m.receiver];
                args.extend(m.args.iter());
                self.function(&name, m.method.span(), e.span(), &args, depth)
            }
            other => {
                let what = construct_name(other);
                let mut err = ExprError::new(
                    other.span(),
                    format!("{what} are not supported in expressions"),
                );
                if matches!(other, Expr::Closure(_) | Expr::Block(_)) {
                    err = err.hint("name intermediate results as helpers instead");
                }
                self.err(err)
            }
        }
    }

    /// Left-associative chains (`a + b + c + …`) are walked iteratively, so a sum of 10⁴
    /// terms does not recurse 10⁴ deep. The first [`PAIRWISE_RUN`] operands of a run of `+ −`
    /// (or of `* /`) are combined one at a time, as written; the rest of a longer run are
    /// collected and combined once at its end, so that a run of n operands costs n log n, not
    /// n² (each partial sum would be a new interned node).
    fn binary_chain(&mut self, e: &Expr, depth: usize) -> Option<NodeId> {
        let mut rights: Vec<(&BinOp, &Expr)> = Vec::new();
        let mut cur = e;
        while let Expr::Binary(b) = cur {
            rights.push((&b.op, &b.right));
            cur = &b.left;
        }
        let mut acc = self.expr(cur, depth + 1);
        let mut acc_span = cur.span();
        // The current run: its kind (`Some(true)` for `+ −`, `Some(false)` for `* /`), how
        // many operands it has and the collected operands past the first PAIRWISE_RUN.
        let mut run: Option<bool> = None;
        let mut run_len = 1usize;
        let mut tail: Vec<NodeId> = Vec::new();
        for (op, right) in rights.into_iter().rev() {
            let kind = match op {
                BinOp::Add(_) | BinOp::Sub(_) => Some(true),
                BinOp::Mul(_) | BinOp::Div(_) => Some(false),
                _ => None,
            };
            if kind != run || kind.is_none() {
                acc = self.flush_run(acc, &mut tail, run, acc_span);
                run = kind;
                run_len = 1;
            }
            run_len += 1;
            let r = self.expr(right, depth + 1);
            let (a, b) = match (acc, r) {
                (Some(a), Some(b)) => (a, b),
                _ => {
                    acc = None;
                    continue;
                }
            };
            let operand = match op {
                BinOp::Add(_) | BinOp::Mul(_) => b,
                BinOp::Sub(_) => self.graph.neg(b),
                BinOp::Div(_) => {
                    if self.graph.as_const(b) == Some(0.0) {
                        acc = self.err(ExprError::new(right.span(), "division by zero"));
                        continue;
                    }
                    self.graph.powi(b, -1)
                }
                BinOp::BitXor(_) => {
                    acc = self.err(
                        ExprError::new(op.span(), "`^` is bitwise XOR in Rust, not a power").hint(
                            "write powi(x, 2) or x.powi(2), or powf(x, y) for a real exponent",
                        ),
                    );
                    continue;
                }
                other => {
                    acc = self.err(ExprError::new(
                        other.span(),
                        format!("operator `{}` is not supported", binop_name(other)),
                    ));
                    continue;
                }
            };
            acc_span = acc_span.join(right.span()).unwrap_or(acc_span);
            if run_len > PAIRWISE_RUN {
                tail.push(operand);
                acc = Some(a);
                continue;
            }
            let v = if kind == Some(true) {
                self.graph.sum(&[a, operand])
            } else {
                self.graph.product(&[a, operand])
            };
            acc = self.check_finite(v, acc_span);
        }
        self.flush_run(acc, &mut tail, run, acc_span)
    }

    /// Combines `acc` with the collected operands of a long run (see [`Self::binary_chain`]).
    fn flush_run(
        &mut self,
        acc: Option<NodeId>,
        tail: &mut Vec<NodeId>,
        run: Option<bool>,
        span: Span,
    ) -> Option<NodeId> {
        if tail.is_empty() {
            return acc;
        }
        let rest = std::mem::take(tail);
        let a = acc?;
        let mut all = Vec::with_capacity(rest.len() + 1);
        all.push(a);
        all.extend(rest);
        let v = if run == Some(true) {
            self.graph.sum(&all)
        } else {
            self.graph.product(&all)
        };
        self.check_finite(v, span)
    }

    fn literal(&mut self, lit: &Lit) -> Option<NodeId> {
        let (digits, suffix, span) = match lit {
            Lit::Int(i) => (
                i.base10_digits().to_string(),
                i.suffix().to_string(),
                i.span(),
            ),
            Lit::Float(f) => (
                f.base10_digits().to_string(),
                f.suffix().to_string(),
                f.span(),
            ),
            Lit::Str(s) => {
                return self.err(ExprError::new(
                    s.span(),
                    "string literals are not allowed in expressions",
                ))
            }
            Lit::Bool(b) => {
                return self.err(ExprError::new(
                    b.span(),
                    "booleans are not allowed in expressions",
                ))
            }
            other => {
                return self.err(ExprError::new(
                    other.span(),
                    "only numeric literals are allowed",
                ))
            }
        };
        if !suffix.is_empty() {
            let numeric = [
                "f32", "f64", "i8", "i16", "i32", "i64", "i128", "isize", "u8", "u16", "u32",
                "u64", "u128", "usize",
            ];
            return if numeric.contains(&suffix.as_str()) {
                self.err(
                    ExprError::new(
                        span,
                        format!("type suffix `{suffix}` on a literal is not supported"),
                    )
                    .hint(format!("write `{digits}`")),
                )
            } else {
                self.err(
                    ExprError::new(
                        span,
                        format!("number `{digits}` is directly followed by `{suffix}`"),
                    )
                    .hint(format!("write `{digits} * {suffix}` for a product")),
                )
            };
        }
        match digits.parse::<f64>() {
            Ok(v) if v.is_finite() => Some(self.graph.constant(v)),
            _ => self.err(ExprError::new(
                span,
                format!("literal `{digits}` is not a finite f64"),
            )),
        }
    }

    fn path(&mut self, p: &syn::ExprPath) -> Option<NodeId> {
        if p.qself.is_some() || p.path.segments.len() != 1 || p.path.leading_colon.is_some() {
            let last = p
                .path
                .segments
                .last()
                .map(|s| s.ident.to_string())
                .unwrap_or_default();
            let mut e = ExprError::new(p.span(), "paths (`a::b`) are not supported");
            if last == "PI" {
                e = e.hint("write `pi`");
            }
            return self.err(e);
        }
        let seg = &p.path.segments[0];
        if !seg.arguments.is_none() {
            return self.err(ExprError::new(
                seg.arguments.span(),
                "generic arguments are not supported",
            ));
        }
        let name = seg.ident.to_string();
        if let Some(&id) = self.scope.get(&name) {
            return Some(id);
        }
        if name == "pi" {
            return Some(self.graph.constant(std::f64::consts::PI));
        }
        let mut e = ExprError::new(seg.ident.span(), format!("unknown name `{name}`"));
        if name == "PI" {
            e = e.hint("write `pi`");
        } else if name == "θ" {
            e = e.hint("write `theta`");
        } else if FUNC_NAMES.contains(&name.as_str()) {
            e = e.hint(format!("`{name}` is a function: write `{name}(x)`"));
        } else if let Some(s) = suggest(&name, self.scope.keys().map(|s| s.as_str()).chain(["pi"]))
        {
            e = e.hint(format!("did you mean `{s}`?"));
        } else {
            let known: Vec<&str> = self.scope.keys().map(|s| s.as_str()).collect();
            e = e.hint(format!("known names: {}, pi", known.join(", ")));
        }
        self.err(e)
    }

    fn function(
        &mut self,
        name: &str,
        name_span: Span,
        whole: Span,
        args: &[&Expr],
        depth: usize,
    ) -> Option<NodeId> {
        let arity = match name {
            "powi" | "powf" => 2,
            _ if Func::from_name(name).is_some() => 1,
            _ => {
                let mut e = ExprError::new(name_span, format!("unknown function `{name}`"));
                let h = match name {
                    "log" => {
                        Some("write `ln(x)` for the natural logarithm or `log10(x)`".to_string())
                    }
                    "pow" => Some(
                        "write `powi(x, n)` for an integer or `powf(x, y)` for a real exponent"
                            .into(),
                    ),
                    "sqr" | "square" => Some("write `powi(x, 2)`".into()),
                    _ => suggest(name, FUNC_NAMES.iter().copied())
                        .map(|s| format!("did you mean `{s}`?")),
                };
                if let Some(h) = h {
                    e = e.hint(h);
                }
                return self.err(e);
            }
        };
        if args.len() != arity {
            return self.err(ExprError::new(
                whole,
                format!(
                    "`{name}` takes {arity} argument{}, found {}",
                    if arity == 1 { "" } else { "s" },
                    args.len()
                ),
            ));
        }
        if name == "powi" {
            let x = self.expr(args[0], depth + 1);
            let n = self.integer_literal(args[1])?;
            let v = self.graph.powi(x?, n);
            return self.check_finite(v, whole);
        }
        let vals: Vec<Option<NodeId>> = args.iter().map(|a| self.expr(a, depth + 1)).collect();
        let vals: Option<Vec<NodeId>> = vals.into_iter().collect();
        let vals = vals?;
        let v = if name == "powf" {
            self.graph.powf(vals[0], vals[1])
        } else {
            let f = Func::from_name(name)?;
            self.graph.call(f, vals[0])
        };
        self.check_finite(v, whole)
    }

    fn integer_literal(&mut self, e: &Expr) -> Option<i32> {
        let (neg, inner) = match e {
            Expr::Unary(u) if matches!(u.op, UnOp::Neg(_)) => (true, &*u.expr),
            other => (false, other),
        };
        let inner = match inner {
            Expr::Paren(p) => &*p.expr,
            x => x,
        };
        if let Expr::Lit(syn::ExprLit {
            lit: Lit::Int(i), ..
        }) = inner
        {
            if i.suffix().is_empty() {
                // Any i32: the graph merges powers into exponents of that range (`(x^625)^2`
                // is `x^1250`), and printed graphs must parse back.
                if let Ok(v) = i.base10_parse::<i32>() {
                    return Some(if neg { -v } else { v });
                }
                self.errors
                    .push(ExprError::new(i.span(), "powi exponent must fit in an i32"));
                return None;
            }
        }
        self.errors.push(
            ExprError::new(e.span(), "powi needs an integer literal exponent")
                .hint("use powf(x, y) for a real or computed exponent"),
        );
        None
    }
}
