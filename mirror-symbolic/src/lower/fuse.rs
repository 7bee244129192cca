//! The call-fusion pass over a lowered block (sin/cos/tan, ln/log10).

use std::collections::{BTreeMap, HashMap};

use super::builder::{key, Key};
use super::rewrite::Rewrite;
use crate::program::{Block, Func, Op, Operand};

/// A group of live calls on one argument that the fusion pass computes together.
#[derive(Default)]
struct CallGroup {
    sin: Option<usize>,
    cos: Option<usize>,
    tan: Option<usize>,
    ln: Option<usize>,
    log10: Option<usize>,
}

impl CallGroup {
    /// sin and cos from one `sin_cos`: both live, or tan with either of them.
    fn trig(&self) -> bool {
        let sc = usize::from(self.sin.is_some()) + usize::from(self.cos.is_some());
        sc == 2 || (sc == 1 && self.tan.is_some())
    }

    /// log10 as ln·log10(e) when ln of the argument is live anyway.
    fn logs(&self) -> bool {
        self.ln.is_some() && self.log10.is_some()
    }

    /// The first let of the group's fused members (where the shared call goes).
    fn first_trig(&self) -> Option<usize> {
        [self.sin, self.cos, self.tan].into_iter().flatten().min()
    }

    fn first_log(&self) -> Option<usize> {
        [self.ln, self.log10].into_iter().flatten().min()
    }
}

/// The call-fusion pass over a lowered block (registers renumbered in order):
///
/// - sin x and cos x, both live, become one `SinCos(x)` ([`Op::SinCos`]: `f64::sin_cos`,
///   `libm::sincos`), placed at the first of them;
/// - tan x, when sin x or cos x is live, becomes `sin x / cos x` of that `SinCos` (two calls
///   become one; the quotient is within 1.5 ulp of tan x: no cancellation);
/// - log10 x, when ln x is live, becomes `ln x · log10(e)` (one rounding more than `log10`).
///
/// Equal calls are already one register (value numbering); logarithms of different arguments
/// are not merged: `ln a − ln b → ln(a/b)` rounds a/b, which is exact only in cases the
/// graph's constant folding already covers, so no such rewrite is made. Dead lets are kept
/// and never fused. The number of calls removed is recorded in [`Block::fused_calls`].
pub fn fuse_calls(block: &Block) -> Block {
    let live = crate::eval::live_lets(block);
    let mut groups: BTreeMap<Key, CallGroup> = BTreeMap::new();
    for (k, l) in block.lets.iter().enumerate() {
        let Op::Call(f, a) = &l.op else { continue };
        if !live[k] {
            continue;
        }
        let g = groups.entry(key(*a)).or_default();
        let slot = match f {
            Func::Sin => &mut g.sin,
            Func::Cos => &mut g.cos,
            Func::Tan => &mut g.tan,
            Func::Ln => &mut g.ln,
            Func::Log10 => &mut g.log10,
            _ => continue,
        };
        slot.get_or_insert(k);
    }
    // Let index → (group key, whether the trig or the log part of that group).
    let mut member: HashMap<usize, (Key, bool)> = HashMap::new();
    let mut fused_calls = block.fused_calls;
    for (k, g) in &groups {
        if g.trig() {
            for i in [g.sin, g.cos, g.tan].into_iter().flatten() {
                member.insert(i, (*k, true));
            }
            fused_calls += [g.sin, g.cos, g.tan].iter().flatten().count() - 1;
        }
        if g.logs() {
            for i in [g.ln, g.log10].into_iter().flatten() {
                member.insert(i, (*k, false));
            }
            fused_calls += 1;
        }
    }
    if member.is_empty() {
        return block.clone();
    }
    let mut out = Rewrite::with_capacity(block.lets.len());
    for (k, l) in block.lets.iter().enumerate() {
        let Some(&(gk, trig)) = member.get(&k) else {
            out.copy(l);
            continue;
        };
        let g = &groups[&gk];
        let first = if trig { g.first_trig() } else { g.first_log() };
        if first != Some(k) {
            continue; // computed with the first member of its group
        }
        let Op::Call(_, a) = &l.op else {
            unreachable!("group members are calls")
        };
        let a = out.operand(*a);
        let reg_of = |i: Option<usize>| i.map(|i| block.lets[i].dst);
        if trig {
            let sc = out.push(Op::SinCos(a));
            let (s, c) = (Operand::Reg(sc), Operand::Reg(sc + 1));
            for (r, v) in [(reg_of(g.sin), s), (reg_of(g.cos), c)] {
                if let Some(r) = r {
                    out.set(r, v);
                }
            }
            if let Some(t) = reg_of(g.tan) {
                let q = out.push(Op::Div(s, c));
                out.set(t, Operand::Reg(q));
            }
        } else {
            let ln = out.push(Op::Call(Func::Ln, a));
            out.set(reg_of(g.ln).expect("log group has ln"), Operand::Reg(ln));
            let e = Operand::Const(std::f64::consts::LOG10_E);
            let lg = out.push(Op::Mul(Operand::Reg(ln), e));
            out.set(
                reg_of(g.log10).expect("log group has log10"),
                Operand::Reg(lg),
            );
        }
    }
    out.finish(&block.outputs, fused_calls)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lower::LowerOptions;
    use crate::program::Program;

    /// Lowers `src` (over x and y) with and without the fusion pass.
    fn lowered(src: &str) -> (Program, Program) {
        crate::lower::test_util::lowered_xy(
            src,
            &LowerOptions {
                fuse: false,
                ..Default::default()
            },
        )
    }

    fn calls(p: &Program) -> Vec<(&'static str, usize)> {
        let c = p.fallback.op_counts();
        c.calls.into_iter().collect()
    }

    fn agree(a: &Program, b: &Program) {
        crate::lower::test_util::agree(a, b, 1e-14);
    }

    #[test]
    fn sin_cos_and_tan_of_one_argument_lower_to_one_sin_cos() {
        let (fused, plain) = lowered("sin(x + y) * y + cos(x + y) - tan(x + y) / y");
        assert_eq!(calls(&plain), [("cos", 1), ("sin", 1), ("tan", 1)]);
        assert_eq!(calls(&fused), [("sin_cos", 1)]);
        let c = fused.fallback.op_counts();
        assert_eq!((c.transcendental_unfused(), c.transcendental()), (3, 1));
        assert_eq!(c.transcendental_label(), "3 → 1");
        // The tan became the quotient of the two halves.
        let sc = fused
            .fallback
            .lets
            .iter()
            .find(|l| matches!(l.op, Op::SinCos(_)))
            .expect("one sin_cos")
            .dst;
        let (s, c) = (Operand::Reg(sc), Operand::Reg(sc + 1));
        assert!(fused.fallback.lets.iter().any(|l| l.op == Op::Div(s, c)));
        agree(&fused, &plain);
    }

    #[test]
    fn tan_with_only_sin_or_cos_live_still_fuses_but_alone_does_not() {
        let (fused, plain) = lowered("sin(x) + tan(x)");
        assert_eq!(calls(&fused), [("sin_cos", 1)]);
        agree(&fused, &plain);
        let (fused, _) = lowered("tan(x) + cos(y)");
        assert_eq!(calls(&fused), [("cos", 1), ("tan", 1)]);
        assert_eq!(fused.fallback.fused_calls, 0);
    }

    #[test]
    fn log10_shares_a_live_ln_and_different_arguments_stay_apart() {
        let (fused, plain) = lowered("ln(x * x + 1.5) * y + log10(x * x + 1.5)");
        assert_eq!(calls(&fused), [("ln", 1)]);
        assert_eq!(fused.fallback.fused_calls, 1);
        agree(&fused, &plain);
        // ln a − ln b stays two calls: a/b would round.
        let (fused, _) = lowered("ln(x * x + 1.5) - ln(y * y + 2.5)");
        assert_eq!(calls(&fused), [("ln", 2)]);
    }

    #[test]
    fn fused_registers_are_numbered_in_definition_order() {
        let (fused, _) = lowered("cos(x) * sin(y) + sin(x) * cos(y) + tan(x)");
        let mut next = 0;
        for l in &fused.fallback.lets {
            assert_eq!(l.dst, next, "{:?}", fused.fallback.lets);
            next += l.op.results();
        }
        assert_eq!(calls(&fused), [("sin_cos", 2)]);
    }
}
