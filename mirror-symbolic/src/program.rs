//! The straight-line program: the one IR that both back ends consume.
//!
//! A [`Program`] maps named `f64` inputs to named outputs. Its body is a [`Block`] of SSA
//! [`Let`]s in a deterministic order; each register is written once, by the `Let` whose `dst`
//! names it (a [`Op::SinCos`] writes two: `dst` and `dst + 1`), and registers are numbered
//! `0..n` in the order they are defined. A program may
//! carry [`Variant`]s: blocks that replace the fallback block when one input lies within a
//! radius of a centre (the series branches at removable singularities). The first variant
//! whose guard holds is taken; otherwise the fallback block runs.

use std::collections::BTreeMap;

mod text;

pub use text::VerifyError;

/// Unary functions of the expression language (and the accuracy-keeping forms lowering uses).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Func {
    /// sin x
    Sin,
    /// cos x
    Cos,
    /// tan x
    Tan,
    /// asin x
    Asin,
    /// acos x
    Acos,
    /// atan x
    Atan,
    /// sinh x
    Sinh,
    /// cosh x
    Cosh,
    /// tanh x
    Tanh,
    /// e^x
    Exp,
    /// e^x − 1, accurate near 0
    ExpM1,
    /// natural logarithm
    Ln,
    /// ln(1 + x), accurate near 0
    Ln1p,
    /// base-10 logarithm
    Log10,
    /// square root
    Sqrt,
    /// absolute value
    Abs,
}

impl Func {
    /// Every function, in a fixed order.
    pub const ALL: [Func; 16] = [
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Asin,
        Func::Acos,
        Func::Atan,
        Func::Sinh,
        Func::Cosh,
        Func::Tanh,
        Func::Exp,
        Func::ExpM1,
        Func::Ln,
        Func::Ln1p,
        Func::Log10,
        Func::Sqrt,
        Func::Abs,
    ];

    /// The name in the expression language and the Rust `f64` method name.
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Asin => "asin",
            Func::Acos => "acos",
            Func::Atan => "atan",
            Func::Sinh => "sinh",
            Func::Cosh => "cosh",
            Func::Tanh => "tanh",
            Func::Exp => "exp",
            Func::ExpM1 => "exp_m1",
            Func::Ln => "ln",
            Func::Ln1p => "ln_1p",
            Func::Log10 => "log10",
            Func::Sqrt => "sqrt",
            Func::Abs => "abs",
        }
    }

    /// The `libm` function name for `f64` (append `f` for `f32`).
    pub fn libm_name(self) -> &'static str {
        match self {
            Func::ExpM1 => "expm1",
            Func::Ln => "log",
            Func::Ln1p => "log1p",
            Func::Abs => "fabs",
            other => other.name(),
        }
    }

    /// Looks a function up by its language name.
    pub fn from_name(name: &str) -> Option<Func> {
        Func::ALL.iter().copied().find(|f| f.name() == name)
    }

    /// Applies the function at `f64`.
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Func::Sin => x.sin(),
            Func::Cos => x.cos(),
            Func::Tan => x.tan(),
            Func::Asin => x.asin(),
            Func::Acos => x.acos(),
            Func::Atan => x.atan(),
            Func::Sinh => x.sinh(),
            Func::Cosh => x.cosh(),
            Func::Tanh => x.tanh(),
            Func::Exp => x.exp(),
            Func::ExpM1 => x.exp_m1(),
            Func::Ln => x.ln(),
            Func::Ln1p => x.ln_1p(),
            Func::Log10 => x.log10(),
            Func::Sqrt => x.sqrt(),
            Func::Abs => x.abs(),
        }
    }

    /// Whether the op counts file this function under transcendental calls (all but `abs`).
    pub fn is_transcendental(self) -> bool {
        !matches!(self, Func::Abs)
    }
}

/// An instruction operand.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Operand {
    /// A register written by an earlier `Let` of the same block.
    Reg(u32),
    /// The program input with this index.
    Input(u32),
    /// A literal constant.
    Const(f64),
    /// The program's named constant with this index ([`Program::constants`]): the emitted
    /// code refers to it by name, the evaluator uses its value.
    Named(u32),
}

/// One operation.
#[derive(Clone, Debug, PartialEq)]
pub enum Op {
    /// a + b
    Add(Operand, Operand),
    /// a − b
    Sub(Operand, Operand),
    /// a × b
    Mul(Operand, Operand),
    /// a ÷ b
    Div(Operand, Operand),
    /// −a
    Neg(Operand),
    /// a^n for an integer n (n ∉ {0, 1}).
    Powi(Operand, i32),
    /// a^b for a real b.
    Powf(Operand, Operand),
    /// f(a)
    Call(Func, Operand),
    /// Σ coeffs\[k\]·a^k (coeffs.len() ≥ 1), by Horner's rule up to [`ESTRIN_FROM`] − 1
    /// coefficients and by Estrin's scheme ([`estrin`]) from there: a long Horner chain is
    /// one dependent multiply–add per coefficient, Estrin's levels are independent.
    Poly(Operand, Vec<f64>),
    /// (sin a, cos a) from one call: the let writes sin a to `dst` and cos a to `dst + 1`.
    SinCos(Operand),
}

/// A factor of a [`powi_plan`]: the base a, or one of the plan's earlier products.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PowiFactor {
    /// The base a.
    Base,
    /// The plan's `temps[k]`.
    Temp(usize),
}

/// a^n (n ≠ 0) as the multiplication chain of compiler-rt's `__powidf2`, which `powi`
/// computes: the emitters write it out where they have no `powi` (C, `libm`), so that every
/// back end multiplies alike.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PowiPlan {
    /// Temporaries in order, each the product of two factors.
    pub temps: Vec<(PowiFactor, PowiFactor)>,
    /// a^|n|: one factor, or the product of two.
    pub result: (PowiFactor, Option<PowiFactor>),
    /// Whether n < 0 (the result is then 1 / a^|n|).
    pub reciprocal: bool,
}

/// The [`PowiPlan`] of a^n.
///
/// # Panics
///
/// If `n` is 0 (a⁰ = 1 needs no plan).
pub fn powi_plan(n: i32) -> PowiPlan {
    assert!(n != 0, "powi_plan: a^0 is 1");
    let mut e = n.unsigned_abs();
    let mut temps = Vec::new();
    let mut base = PowiFactor::Base;
    let mut acc: Option<PowiFactor> = None;
    let result = loop {
        if e & 1 == 1 {
            let last = e >> 1 == 0;
            match acc {
                None if last => break (base, None),
                None => acc = Some(base),
                Some(r) if last => break (r, Some(base)),
                Some(r) => {
                    temps.push((r, base));
                    acc = Some(PowiFactor::Temp(temps.len() - 1));
                }
            }
        }
        e >>= 1;
        if e == 1 && acc.is_none() {
            break (base, Some(base));
        }
        temps.push((base, base));
        base = PowiFactor::Temp(temps.len() - 1);
    };
    PowiPlan {
        temps,
        result,
        reciprocal: n < 0,
    }
}

/// The coefficient count from which an [`Op::Poly`] is evaluated by Estrin's scheme.
pub const ESTRIN_FROM: usize = 5;

/// Σ c\[k\]·x^k by Estrin's scheme, level by level, the definition that the evaluator and
/// the emitted code both follow operation for operation: at each level, with `p` = x, x²,
/// x⁴, … (each the square of the last), the values pair up as `b[2i] + b[2i+1]·p`, an odd
/// last value carried over unchanged, until one is left. `scratch` holds at least
/// ⌈`c.len()`/2⌉ values; `c` is not empty. No allocation; ⌈log₂ n⌉ levels, n − 1 multiply–adds
/// and ⌈log₂ n⌉ − 1 squarings for n coefficients.
pub fn estrin(c: &[f64], x: f64, scratch: &mut [f64]) -> f64 {
    // The first level reads the coefficients themselves; the others work in place.
    let b = &mut scratch[..c.len().div_ceil(2)];
    for (bi, pair) in b.iter_mut().zip(c.chunks(2)) {
        *bi = match *pair {
            [e, o] => e + o * x,
            [e] => e,
            _ => unreachable!("chunks of two"),
        };
    }
    let mut n = b.len();
    let mut p = x;
    while n > 1 {
        p = p * p;
        for i in 0..n / 2 {
            b[i] = b[2 * i] + b[2 * i + 1] * p;
        }
        if n % 2 == 1 {
            b[n / 2] = b[n - 1];
        }
        n -= n / 2;
    }
    b[0]
}

/// Σ c\[k\]·x^k by Horner's rule (`c` not empty): `c[k] + x·acc` from the last coefficient.
pub fn horner(c: &[f64], x: f64) -> f64 {
    let (last, rest) = c.split_last().expect("a polynomial has coefficients");
    rest.iter().rev().fold(*last, |acc, &k| k + x * acc)
}

/// The levels of Estrin's scheme for `n` coefficients: ⌈log₂ n⌉.
pub fn estrin_levels(n: usize) -> usize {
    let mut levels = 0;
    let mut m = n;
    while m > 1 {
        m -= m / 2;
        levels += 1;
    }
    levels
}

impl Op {
    /// How many registers the op writes: 2 for [`Op::SinCos`], 1 otherwise.
    pub fn results(&self) -> u32 {
        match self {
            Op::SinCos(_) => 2,
            _ => 1,
        }
    }

    /// The same op with every operand replaced by `f(operand)` (passes that renumber).
    pub fn map_operands(&self, mut f: impl FnMut(Operand) -> Operand) -> Op {
        match self {
            Op::Add(a, b) => Op::Add(f(*a), f(*b)),
            Op::Sub(a, b) => Op::Sub(f(*a), f(*b)),
            Op::Mul(a, b) => Op::Mul(f(*a), f(*b)),
            Op::Div(a, b) => Op::Div(f(*a), f(*b)),
            Op::Powf(a, b) => Op::Powf(f(*a), f(*b)),
            Op::Neg(a) => Op::Neg(f(*a)),
            Op::Powi(a, n) => Op::Powi(f(*a), *n),
            Op::Call(g, a) => Op::Call(*g, f(*a)),
            Op::Poly(a, c) => Op::Poly(f(*a), c.clone()),
            Op::SinCos(a) => Op::SinCos(f(*a)),
        }
    }
}

/// `let r{dst} = op;` (`let (r{dst}, r{dst+1}) = op;` for [`Op::SinCos`])
#[derive(Clone, Debug, PartialEq)]
pub struct Let {
    /// The register written (the first of two for [`Op::SinCos`]).
    pub dst: u32,
    /// The operation computing it.
    pub op: Op,
}

/// A straight-line block: lets in order, then one operand per program output.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Block {
    /// SSA lets in evaluation order.
    pub lets: Vec<Let>,
    /// The value of each program output, in `Program::outputs` order.
    pub outputs: Vec<Operand>,
    /// Transcendental calls the lowering's fusion pass removed from this block (sin and cos
    /// of one argument as one `sin_cos`, tan as their quotient, shared logarithms); 0 for a
    /// block that was not fused. [`OpCounts::transcendental_unfused`] adds it back.
    pub fused_calls: usize,
}

/// A condition `|inputs[input] − center| < radius` selecting a variant block.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Guard {
    /// Index of the guarded input.
    pub input: u32,
    /// Centre of the neighbourhood (the singular point).
    pub center: f64,
    /// Radius of the neighbourhood.
    pub radius: f64,
}

/// A block taken instead of the fallback while its guard holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    /// When this block applies.
    pub guard: Guard,
    /// What it computes.
    pub block: Block,
}

/// A lowered set of named outputs over named inputs.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Program {
    /// Input names, valid Rust identifiers, in parameter order.
    pub inputs: Vec<String>,
    /// Output names, valid Rust identifiers, in result order.
    pub outputs: Vec<String>,
    /// Series (or other) variants, tried in order.
    pub variants: Vec<Variant>,
    /// The closed-form block, taken when no variant's guard holds.
    pub fallback: Block,
    /// The named constants the blocks refer to ([`Operand::Named`]), in order of first use.
    pub constants: Vec<NamedConst>,
}

/// A named constant of a program: a spec parameter or a gain, bound to its value.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedConst {
    /// The quantity's name in the derivation (e.g. `J`, `c1`, `κ1`).
    pub name: String,
    /// Its value.
    pub value: f64,
}

/// Operation counts of a block.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct OpCounts {
    /// Additions.
    pub add: usize,
    /// Subtractions.
    pub sub: usize,
    /// Multiplications.
    pub mul: usize,
    /// Divisions.
    pub div: usize,
    /// Negations.
    pub neg: usize,
    /// Integer powers.
    pub powi: usize,
    /// Real powers.
    pub powf: usize,
    /// Function calls by name (`sin_cos` for [`Op::SinCos`]).
    pub calls: BTreeMap<&'static str, usize>,
    /// Transcendental calls removed by the fusion pass ([`Block::fused_calls`]).
    pub fused: usize,
    /// Arithmetic on constants alone (named or literal, [`Block::constant_lets`]): folded at
    /// compile time, so counted here and in no other field.
    pub constant: usize,
}

impl OpCounts {
    /// + − × ÷, negation and integer powers: the arithmetic ops.
    pub fn arithmetic(&self) -> usize {
        self.add + self.sub + self.mul + self.div + self.neg + self.powi
    }

    /// Calls of transcendental functions (every call but `abs`), plus real powers.
    pub fn transcendental(&self) -> usize {
        self.powf
            + self
                .calls
                .iter()
                .filter(|(n, _)| **n != "abs")
                .map(|(_, c)| c)
                .sum::<usize>()
    }

    /// Transcendental calls before the fusion pass: [`OpCounts::transcendental`] plus the
    /// calls fusion removed.
    pub fn transcendental_unfused(&self) -> usize {
        self.transcendental() + self.fused
    }

    /// `"5 → 3"` when fusion removed calls, else the single count: what reports print.
    pub fn transcendental_label(&self) -> String {
        if self.fused == 0 {
            self.transcendental().to_string()
        } else {
            format!(
                "{} → {}",
                self.transcendental_unfused(),
                self.transcendental()
            )
        }
    }
}

impl Block {
    /// Which lets compute a constant: + − × ÷ or negation whose operands are literals, named
    /// constants or registers of such lets. The emitter writes them as `const` items, so
    /// they are evaluated at compile time (IEEE arithmetic, the same values as at run time).
    pub fn constant_lets(&self) -> Vec<bool> {
        let mut regs = std::collections::BTreeSet::new();
        let mut out = Vec::with_capacity(self.lets.len());
        for l in &self.lets {
            let c = |o: &Operand| match o {
                Operand::Const(_) | Operand::Named(_) => true,
                Operand::Reg(r) => regs.contains(r),
                Operand::Input(_) => false,
            };
            let k = match &l.op {
                Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) => c(a) && c(b),
                Op::Neg(a) => c(a),
                _ => false,
            };
            if k {
                regs.insert(l.dst);
            }
            out.push(k);
        }
        out
    }

    /// Counts the operations of this block; a `Poly` of n coefficients counts n−1 × and +,
    /// and by Estrin's scheme its ⌈log₂ n⌉ − 1 squarings as ×.
    /// Arithmetic on constants alone is counted apart ([`OpCounts::constant`]): it costs
    /// nothing at run time.
    pub fn op_counts(&self) -> OpCounts {
        let mut c = OpCounts {
            fused: self.fused_calls,
            ..OpCounts::default()
        };
        let constant = self.constant_lets();
        for (l, k) in self.lets.iter().zip(constant) {
            if k {
                c.constant += 1;
                continue;
            }
            match &l.op {
                Op::Add(..) => c.add += 1,
                Op::Sub(..) => c.sub += 1,
                Op::Mul(..) => c.mul += 1,
                Op::Div(..) => c.div += 1,
                Op::Neg(..) => c.neg += 1,
                Op::Powi(..) => c.powi += 1,
                Op::Powf(..) => c.powf += 1,
                Op::Call(f, _) => *c.calls.entry(f.name()).or_insert(0) += 1,
                Op::SinCos(_) => *c.calls.entry("sin_cos").or_insert(0) += 1,
                Op::Poly(_, k) => {
                    let n = k.len().saturating_sub(1);
                    c.mul += n;
                    c.add += n;
                    if k.len() >= ESTRIN_FROM {
                        c.mul += estrin_levels(k.len()) - 1;
                    }
                }
            }
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::{powi_plan, PowiFactor};

    /// The plan multiplied out equals `powi` (compiler-rt's `__powidf2` at a run-time
    /// exponent) bit for bit, for every n in ±1…±40 and a spread of bases.
    #[test]
    fn powi_plan_multiplies_as_powi_does() {
        for n in (-40..=40).filter(|&n| n != 0) {
            let plan = powi_plan(n);
            for x in [0.7f64, 1.3, -2.1, 1e-3, 3.7e2, 0.999_999, -1.000_001] {
                let mut temps: Vec<f64> = Vec::new();
                let f = |t: &[f64], p: PowiFactor| match p {
                    PowiFactor::Base => x,
                    PowiFactor::Temp(k) => t[k],
                };
                for &(a, b) in &plan.temps {
                    let v = f(&temps, a) * f(&temps, b);
                    temps.push(v);
                }
                let mut v = match plan.result {
                    (a, None) => f(&temps, a),
                    (a, Some(b)) => f(&temps, a) * f(&temps, b),
                };
                if plan.reciprocal {
                    v = 1.0 / v;
                }
                let want = x.powi(std::hint::black_box(n));
                assert_eq!(
                    v.to_bits(),
                    want.to_bits(),
                    "{x}^{n}: {v:e} vs powi {want:e}"
                );
            }
        }
    }
}
