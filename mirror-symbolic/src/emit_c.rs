//! The C99 emitter: a [`Program`] printed as a C function, the same operations in the same
//! order as the Rust emitter ([`crate::emit_fn`]) writes them.
//!
//! The function takes its inputs as scalars and writes its outputs through a `restrict`
//! array parameter; registers are `const` locals, series coefficients `static const`
//! arrays, so nothing is written but the output and nothing allocates. f32 code uses `float`
//! throughout, `f`-suffixed literals and the `f` functions of `<math.h>` (no promotion to
//! double). `sin_cos` is written as `sin` and `cos` (C99 has no `sincos`), which is what
//! Rust's `f64::sin_cos` computes. Compile with ISO C (`-std=c99`), which forbids contracting
//! a·b + c into a fused multiply–add, so the values are the Rust module's.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use crate::emit::{decimal, FloatTy};
use crate::eval::{live_lets, read_regs, used_inputs};
use crate::program::{powi_plan, Block, Guard, Op, Operand, PowiFactor, Program, ESTRIN_FROM};

/// How to emit a program as C.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct CEmitOptions {
    /// `double` or `float` throughout.
    pub float: FloatTy,
    /// The C expression (e.g. `RECT_GAINS[0]`, a const in scope) each named constant
    /// ([`Program::constants`]) is written as; a name not listed is written as its value.
    pub constants: BTreeMap<String, String>,
}

/// The C type of the float.
pub fn c_type(float: FloatTy) -> &'static str {
    match float {
        FloatTy::F64 => "double",
        FloatTy::F32 => "float",
    }
}

/// A C literal for `c` in the given precision: shortest round-trip digits (so the value is
/// exact), `f`-suffixed for `float`, `NAN`/`INFINITY` from `<math.h>` cast to the type.
pub fn c_literal(c: f64, float: FloatTy) -> String {
    let (v, suffix) = match float {
        FloatTy::F64 => (c, ""),
        FloatTy::F32 => (f64::from(c as f32), "f"),
    };
    let ty = c_type(float);
    let body = if v.is_nan() {
        return format!("(({ty})NAN)");
    } else if v.is_infinite() {
        format!("(({ty})INFINITY)")
    } else {
        let sci = match float {
            FloatTy::F64 => format!("{:e}", v.abs()),
            FloatTy::F32 => format!("{:e}", (v as f32).abs()),
        };
        format!("{}{suffix}", decimal(&sci))
    };
    if v.is_sign_negative() {
        format!("-{body}")
    } else {
        body
    }
}

/// Text for a C block comment at `indent`, wrapped at 96 columns: `/* text */` when it fits
/// on one line. `*/` cannot end it early and `??` cannot start a trigraph.
pub fn c_comment(text: &str, indent: &str) -> String {
    let text = text.replace("*/", "* /").replace("??", "? ?");
    let width = 96usize.saturating_sub(indent.chars().count() + 3).max(40);
    let mut lines = Vec::new();
    for para in text.lines() {
        let mut line = String::new();
        for word in para.split_whitespace() {
            if !line.is_empty() && line.chars().count() + 1 + word.chars().count() > width {
                lines.push(std::mem::take(&mut line));
            }
            if !line.is_empty() {
                line.push(' ');
            }
            line.push_str(word);
        }
        lines.push(line);
    }
    if lines.len() == 1 && lines[0].chars().count() + 6 <= width + 3 {
        return format!("{indent}/* {} */\n", lines[0]);
    }
    let mut s = format!("{indent}/*\n");
    for line in &lines {
        if line.is_empty() {
            let _ = writeln!(s, "{indent} *");
        } else {
            let _ = writeln!(s, "{indent} * {line}");
        }
    }
    let _ = writeln!(s, "{indent} */");
    s
}

/// The prototype of `program` as a C function `name`: its inputs as scalars, then
/// `out[restrict N]` (without the trailing `;` or body).
pub fn c_prototype(program: &Program, name: &str, float: FloatTy) -> String {
    let ty = c_type(float);
    let mut params: Vec<String> = program
        .inputs
        .iter()
        .map(|i| format!("{ty} {}", c_ident(i)))
        .collect();
    params.push(format!("{ty} out[restrict {}]", program.outputs.len()));
    let one_line = format!("void {name}({})", params.join(", "));
    if one_line.len() <= 96 {
        one_line
    } else {
        format!("void {name}(\n    {}\n)", params.join(",\n    "))
    }
}

/// An input name as a C identifier (a Rust raw identifier loses its `r#`).
fn c_ident(name: &str) -> String {
    name.strip_prefix("r#").unwrap_or(name).to_string()
}

/// Emits `program` as the C function `name` with `doc` as its comment.
pub fn emit_c_fn(program: &Program, name: &str, doc: &str, opts: &CEmitOptions) -> String {
    let cx = Cx::new(program, opts);
    let mut s = c_comment(doc, "");
    s.push_str(&c_prototype(program, name, opts.float));
    s.push_str("\n{\n");
    cx.body(&mut s);
    s.push_str("}\n");
    s
}

/// The emission context of one program.
struct Cx<'p> {
    program: &'p Program,
    opts: &'p CEmitOptions,
    inputs: Vec<String>,
    prefix: String,
}

impl<'p> Cx<'p> {
    fn new(program: &'p Program, opts: &'p CEmitOptions) -> Self {
        let inputs: Vec<String> = program.inputs.iter().map(|n| c_ident(n)).collect();
        // Register names are `{prefix}{digits}`; pick a prefix no input extends that way.
        let mut prefix = "t".to_string();
        while inputs.iter().any(|n| {
            n.strip_prefix(prefix.as_str())
                .is_some_and(|rest| rest.starts_with(|c: char| c.is_ascii_digit()))
        }) {
            prefix.push('t');
        }
        Cx {
            program,
            opts,
            inputs,
            prefix,
        }
    }

    fn ty(&self) -> &'static str {
        c_type(self.opts.float)
    }

    fn lit(&self, c: f64) -> String {
        c_literal(c, self.opts.float)
    }

    fn reg(&self, r: u32) -> String {
        format!("{}{r}", self.prefix)
    }

    /// A math function of `<math.h>` for the float type.
    fn func(&self, name: &str) -> String {
        match self.opts.float {
            FloatTy::F64 => name.to_string(),
            FloatTy::F32 => format!("{name}f"),
        }
    }

    /// An operand as an expression safe on either side of a binary operator (a negative
    /// constant in parentheses).
    fn operand(&self, o: Operand) -> String {
        let text = match o {
            Operand::Reg(r) => return self.reg(r),
            Operand::Input(i) => return self.inputs[i as usize].clone(),
            Operand::Const(c) => self.lit(c),
            Operand::Named(i) => {
                let c = &self.program.constants[i as usize];
                match self.opts.constants.get(&c.name) {
                    Some(e) => return e.clone(),
                    None => self.lit(c.value),
                }
            }
        };
        if text.starts_with('-') {
            format!("({text})")
        } else {
            text
        }
    }

    /// `fabs(x − c) < r` for a guard.
    fn guard(&self, g: &Guard) -> String {
        let x = &self.inputs[g.input as usize];
        let r = self.lit(g.radius);
        let abs = self.func("fabs");
        if g.center == 0.0 {
            format!("{abs}({x}) < {r}")
        } else {
            let c = self.operand(Operand::Const(g.center));
            format!("{abs}({x} - {c}) < {r}")
        }
    }

    /// The declaration(s) computing register `dst` by `op`, at `indent`.
    fn let_stmts(&self, dst: u32, op: &Op, read: &BTreeSet<u32>, indent: &str, s: &mut String) {
        let ty = self.ty();
        let d = self.reg(dst);
        let rhs = match op {
            Op::SinCos(a) => {
                let a = self.operand(*a);
                for (r, f) in [(dst, "sin"), (dst + 1, "cos")] {
                    if read.contains(&r) {
                        let _ = writeln!(
                            s,
                            "{indent}const {ty} {} = {}({a});",
                            self.reg(r),
                            self.func(f)
                        );
                    }
                }
                return;
            }
            Op::Add(a, b) => format!("{} + {}", self.operand(*a), self.operand(*b)),
            Op::Sub(a, b) => format!("{} - {}", self.operand(*a), self.operand(*b)),
            Op::Mul(a, b) => format!("{} * {}", self.operand(*a), self.operand(*b)),
            Op::Div(a, b) => format!("{} / {}", self.operand(*a), self.operand(*b)),
            Op::Neg(a) => match *a {
                Operand::Const(c) => self.lit(-c),
                a => format!("-{}", self.operand(a)),
            },
            Op::Powi(a, n) => self.powi_chain(dst, *a, *n, indent, s),
            Op::Powf(a, b) => format!(
                "{}({}, {})",
                self.func("pow"),
                self.operand(*a),
                self.operand(*b)
            ),
            Op::Call(f, a) => format!("{}({})", self.func(f.libm_name()), self.operand(*a)),
            Op::Poly(a, c) if c.len() >= ESTRIN_FROM => {
                self.estrin(&d, *a, c, indent, s);
                return;
            }
            Op::Poly(a, c) => {
                // Horner's rule, innermost first, as the Rust emitter nests it.
                let x = self.operand(*a);
                let mut it = c.iter().rev();
                let mut acc = it
                    .next()
                    .map_or_else(|| self.lit(0.0), |&k| self.operand(Operand::Const(k)));
                for &k in it {
                    acc = format!("{} + {x} * ({acc})", self.operand(Operand::Const(k)));
                }
                acc
            }
        };
        let _ = writeln!(s, "{indent}const {ty} {d} = {rhs};");
    }

    /// Σ c_k x^k by Estrin's scheme level by level (`program::estrin`), into `d`.
    fn estrin(&self, d: &str, a: Operand, c: &[f64], indent: &str, s: &mut String) {
        let ty = self.ty();
        let x = self.operand(a);
        let coeffs: Vec<String> = c.iter().map(|&k| self.lit(k)).collect();
        let _ = writeln!(s, "{indent}{ty} {d};");
        let _ = writeln!(s, "{indent}{{");
        let i2 = format!("{indent}    ");
        let _ = writeln!(s, "{i2}static const {ty} C[{}] = {{", c.len());
        for line in coeffs.chunks(4) {
            let _ = writeln!(s, "{i2}    {},", line.join(", "));
        }
        let _ = writeln!(s, "{i2}}};");
        let _ = writeln!(s, "{i2}const {ty} x = {x};");
        let mut m = c.len();
        let first: Vec<String> = (0..m.div_ceil(2))
            .map(|i| {
                if 2 * i + 1 < m {
                    format!("C[{}] + C[{}] * x", 2 * i, 2 * i + 1)
                } else {
                    format!("C[{}]", 2 * i)
                }
            })
            .collect();
        m = m.div_ceil(2);
        let _ = writeln!(s, "{i2}{ty} b[{m}] = {{");
        for f in &first {
            let _ = writeln!(s, "{i2}    {f},");
        }
        let _ = writeln!(s, "{i2}}};");
        let mut level = 1;
        while m > 1 {
            if level == 1 {
                let _ = writeln!(s, "{i2}{ty} p = x * x;");
            } else {
                let _ = writeln!(s, "{i2}p = p * p;");
            }
            for i in 0..m / 2 {
                if i == 0 {
                    let _ = writeln!(s, "{i2}b[0] += b[1] * p;");
                } else {
                    let _ = writeln!(s, "{i2}b[{i}] = b[{}] + b[{}] * p;", 2 * i, 2 * i + 1);
                }
            }
            if m % 2 == 1 {
                let _ = writeln!(s, "{i2}b[{}] = b[{}];", m / 2, m - 1);
            }
            m -= m / 2;
            level += 1;
        }
        let _ = writeln!(s, "{i2}{d} = b[0];");
        let _ = writeln!(s, "{indent}}}");
    }

    /// `a^n` as the multiplication chain of compiler-rt's `__powidf2` ([`powi_plan`], as the
    /// Rust emitter writes it): temporaries `{reg}_p{k}`; returns the final expression.
    fn powi_chain(&self, dst: u32, a: Operand, n: i32, indent: &str, s: &mut String) -> String {
        let one = self.lit(1.0);
        if n == 0 {
            return one;
        }
        let ty = self.ty();
        let plan = powi_plan(n);
        let base = self.operand(a);
        let factor = |f: PowiFactor| match f {
            PowiFactor::Base => base.clone(),
            PowiFactor::Temp(k) => format!("{}{dst}_p{k}", self.prefix),
        };
        for (k, &(x, y)) in plan.temps.iter().enumerate() {
            let _ = writeln!(
                s,
                "{indent}const {ty} {}{dst}_p{k} = {} * {};",
                self.prefix,
                factor(x),
                factor(y)
            );
        }
        let result = match plan.result {
            (x, None) => factor(x),
            (x, Some(y)) => format!("{} * {}", factor(x), factor(y)),
        };
        match (plan.reciprocal, plan.result.1.is_some()) {
            (false, _) => result,
            (true, false) => format!("{one} / {result}"),
            (true, true) => format!("{one} / ({result})"),
        }
    }

    /// The statements of a block, then its outputs written to `out`.
    fn block(&self, block: &Block, indent: &str, s: &mut String) {
        let live = live_lets(block);
        let read = read_regs(block);
        for (l, &is_live) in block.lets.iter().zip(&live) {
            if is_live {
                self.let_stmts(l.dst, &l.op, &read, indent, s);
            }
        }
        for (i, &o) in block.outputs.iter().enumerate() {
            let _ = writeln!(s, "{indent}out[{i}] = {};", self.operand(o));
        }
    }

    /// The function body: unused inputs voided, the series variants, the fallback.
    fn body(&self, s: &mut String) {
        let used = used_inputs(self.program);
        for (k, i) in self.inputs.iter().enumerate() {
            if !used.contains(&(k as u32)) {
                let _ = writeln!(s, "    (void){i};");
            }
        }
        for v in &self.program.variants {
            let _ = writeln!(s, "    if ({}) {{", self.guard(&v.guard));
            self.block(&v.block, "        ", s);
            let _ = writeln!(s, "        return;");
            let _ = writeln!(s, "    }}");
        }
        self.block(&self.program.fallback, "    ", s);
    }
}
