//! The text form of a [`Program`] and its verifier: what a reviewer reads in a pass test and
//! what every pass of the lowering must leave intact.
//!
//! The text is one line per let, registers `%n`, inputs `$name`, named constants `@name`,
//! literals in shortest round-trip form:
//!
//! ```text
//! program ($theta) -> (gamma)
//! variant |$theta - 0| < 0.01:
//!   %0 = poly $theta [1, 0.5]
//!   gamma = %0
//! fallback:
//!   %0, %1 = sin_cos $theta
//!   %2 = div %0 %1
//!   gamma = %2
//! ```

use std::fmt;

use super::{Block, Op, Operand, Program};

/// How a program breaks the IR's invariants: which block, which let, what.
#[derive(Clone, Debug, PartialEq)]
pub struct VerifyError {
    /// `fallback` or `variant i`.
    pub block: String,
    /// The index of the offending let (`None`: the block's outputs or the program itself).
    pub at: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for VerifyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.at {
            Some(i) => write!(f, "{}, let {i}: {}", self.block, self.message),
            None => write!(f, "{}: {}", self.block, self.message),
        }
    }
}

impl std::error::Error for VerifyError {}

impl Program {
    /// Checks the IR's invariants: in every block, registers are dense and defined in order
    /// (each let's `dst` is the next free register; a `sin_cos` takes two), every operand
    /// refers to a register defined before it, an input of the program or one of its named
    /// constants, a `powi` exponent is not 0 or 1, a polynomial has a coefficient, and the
    /// block has one output per program output; every guard names an input and has a finite
    /// positive radius. The lowering runs it after each pass in debug builds.
    pub fn verify(&self) -> Result<(), VerifyError> {
        let err = |block: &str, at: Option<usize>, message: String| VerifyError {
            block: block.to_string(),
            at,
            message,
        };
        for (i, v) in self.variants.iter().enumerate() {
            let name = format!("variant {i}");
            let g = v.guard;
            if g.input as usize >= self.inputs.len() {
                return Err(err(
                    &name,
                    None,
                    format!("guard reads input {} of {}", g.input, self.inputs.len()),
                ));
            }
            if !(g.radius.is_finite() && g.radius > 0.0 && g.center.is_finite()) {
                return Err(err(
                    &name,
                    None,
                    format!(
                        "guard |x − {}| < {} is not a neighbourhood",
                        g.center, g.radius
                    ),
                ));
            }
            self.verify_block(&v.block)
                .map_err(|(at, m)| err(&name, at, m))?;
        }
        self.verify_block(&self.fallback)
            .map_err(|(at, m)| err("fallback", at, m))
    }

    fn verify_block(&self, b: &Block) -> Result<(), (Option<usize>, String)> {
        let mut next = 0u32;
        let check = |o: Operand, defined: u32| -> Result<(), String> {
            match o {
                Operand::Reg(r) if r >= defined => Err(format!(
                    "reads %{r} before it is defined (next free %{defined})"
                )),
                Operand::Input(i) if i as usize >= self.inputs.len() => {
                    Err(format!("reads input {i} of {}", self.inputs.len()))
                }
                Operand::Named(n) if n as usize >= self.constants.len() => Err(format!(
                    "reads named constant {n} of {}",
                    self.constants.len()
                )),
                _ => Ok(()),
            }
        };
        for (i, l) in b.lets.iter().enumerate() {
            if l.dst != next {
                return Err((Some(i), format!("writes %{} where %{next} is next", l.dst)));
            }
            let mut operands = Vec::new();
            let _ = l.op.map_operands(|o| {
                operands.push(o);
                o
            });
            for o in operands {
                check(o, next).map_err(|m| (Some(i), m))?;
            }
            match &l.op {
                Op::Powi(_, n) if *n == 0 || *n == 1 => {
                    return Err((Some(i), format!("powi with exponent {n}")));
                }
                Op::Poly(_, c) if c.is_empty() => {
                    return Err((Some(i), "a polynomial without coefficients".into()));
                }
                _ => {}
            }
            next += l.op.results();
        }
        if b.outputs.len() != self.outputs.len() {
            return Err((
                None,
                format!(
                    "{} outputs for {} program outputs",
                    b.outputs.len(),
                    self.outputs.len()
                ),
            ));
        }
        for &o in &b.outputs {
            check(o, next).map_err(|m| (None, m))?;
        }
        Ok(())
    }

    fn operand_text(&self, o: Operand) -> String {
        match o {
            Operand::Reg(r) => format!("%{r}"),
            Operand::Input(i) => match self.inputs.get(i as usize) {
                Some(n) => format!("${n}"),
                None => format!("$<input {i}>"),
            },
            Operand::Const(c) => number(c),
            Operand::Named(n) => match self.constants.get(n as usize) {
                Some(c) => format!("@{}", c.name),
                None => format!("@<constant {n}>"),
            },
        }
    }

    fn write_block(&self, f: &mut fmt::Formatter<'_>, b: &Block) -> fmt::Result {
        let t = |o: &Operand| self.operand_text(*o);
        for l in &b.lets {
            let (name, args) = match &l.op {
                Op::Add(a, c) => ("add", vec![t(a), t(c)]),
                Op::Sub(a, c) => ("sub", vec![t(a), t(c)]),
                Op::Mul(a, c) => ("mul", vec![t(a), t(c)]),
                Op::Div(a, c) => ("div", vec![t(a), t(c)]),
                Op::Powf(a, c) => ("powf", vec![t(a), t(c)]),
                Op::Neg(a) => ("neg", vec![t(a)]),
                Op::Powi(a, n) => ("powi", vec![t(a), n.to_string()]),
                Op::Call(g, a) => (g.name(), vec![t(a)]),
                Op::Poly(a, c) => {
                    let cs: Vec<String> = c.iter().map(|x| number(*x)).collect();
                    ("poly", vec![t(a), format!("[{}]", cs.join(", "))])
                }
                Op::SinCos(a) => ("sin_cos", vec![t(a)]),
            };
            let dst = if l.op.results() == 2 {
                format!("%{}, %{}", l.dst, l.dst + 1)
            } else {
                format!("%{}", l.dst)
            };
            writeln!(f, "  {dst} = {name} {}", args.join(" "))?;
        }
        for (name, o) in self.outputs.iter().zip(&b.outputs) {
            writeln!(f, "  {name} = {}", t(o))?;
        }
        Ok(())
    }
}

/// A literal in shortest round-trip form, integers without a fraction.
fn number(x: f64) -> String {
    if x == x.trunc() && x.abs() < 1e15 {
        format!("{x:.0}")
    } else {
        format!("{x:?}")
    }
}

impl fmt::Display for Program {
    /// The text form (module docs): the signature, the named constants with their values,
    /// each variant under its guard, then the fallback.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ins: Vec<String> = self.inputs.iter().map(|n| format!("${n}")).collect();
        writeln!(
            f,
            "program ({}) -> ({})",
            ins.join(", "),
            self.outputs.join(", ")
        )?;
        for c in &self.constants {
            writeln!(f, "const @{} = {:?}", c.name, c.value)?;
        }
        for v in &self.variants {
            let g = v.guard;
            writeln!(
                f,
                "variant |{} - {}| < {}:",
                self.operand_text(Operand::Input(g.input)),
                number(g.center),
                number(g.radius)
            )?;
            self.write_block(f, &v.block)?;
        }
        writeln!(f, "fallback:")?;
        self.write_block(f, &self.fallback)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Guard, Let, NamedConst, Variant};
    use super::*;

    fn program(lets: Vec<Let>, out: Operand) -> Program {
        Program {
            inputs: vec!["x".into()],
            outputs: vec!["f".into()],
            variants: Vec::new(),
            fallback: Block {
                lets,
                outputs: vec![out],
                fused_calls: 0,
            },
            constants: vec![NamedConst {
                name: "c".into(),
                value: 2.0,
            }],
        }
    }

    fn let_(dst: u32, op: Op) -> Let {
        Let { dst, op }
    }

    #[test]
    fn a_well_formed_program_verifies_and_prints() {
        let p = program(
            vec![
                let_(0, Op::SinCos(Operand::Input(0))),
                let_(2, Op::Div(Operand::Reg(0), Operand::Reg(1))),
                let_(3, Op::Mul(Operand::Named(0), Operand::Reg(2))),
            ],
            Operand::Reg(3),
        );
        assert_eq!(p.verify(), Ok(()));
        assert_eq!(
            p.to_string(),
            "program ($x) -> (f)\nconst @c = 2.0\nfallback:\n  %0, %1 = sin_cos $x\n  \
             %2 = div %0 %1\n  %3 = mul @c %2\n  f = %3\n"
        );
    }

    #[test]
    fn each_broken_invariant_is_named() {
        let cases = [
            (
                program(vec![let_(1, Op::Neg(Operand::Input(0)))], Operand::Reg(1)),
                "writes %1 where %0 is next",
            ),
            (
                program(vec![let_(0, Op::Neg(Operand::Reg(0)))], Operand::Reg(0)),
                "reads %0 before it is defined",
            ),
            (
                program(vec![let_(0, Op::Neg(Operand::Input(3)))], Operand::Reg(0)),
                "reads input 3 of 1",
            ),
            (
                program(vec![let_(0, Op::Neg(Operand::Named(1)))], Operand::Reg(0)),
                "reads named constant 1 of 1",
            ),
            (
                program(
                    vec![let_(0, Op::Powi(Operand::Input(0), 1))],
                    Operand::Reg(0),
                ),
                "powi with exponent 1",
            ),
            (
                program(
                    vec![let_(0, Op::Poly(Operand::Input(0), vec![]))],
                    Operand::Reg(0),
                ),
                "a polynomial without coefficients",
            ),
            (
                program(vec![let_(0, Op::Neg(Operand::Input(0)))], Operand::Reg(1)),
                "reads %1 before it is defined",
            ),
        ];
        for (p, want) in cases {
            let e = p.verify().expect_err(want);
            assert!(e.to_string().contains(want), "{e} (wanted {want})");
        }
        let mut p = program(vec![], Operand::Input(0));
        p.variants.push(Variant {
            guard: Guard {
                input: 0,
                center: 0.0,
                radius: 0.0,
            },
            block: p.fallback.clone(),
        });
        let e = p.verify().expect_err("zero radius");
        assert!(e.to_string().starts_with("variant 0: guard"), "{e}");
    }
}
