//! The reciprocal-sharing pass over a lowered block: one division per shared divisor.

use std::collections::{BTreeMap, HashMap};

use super::builder::{key, Key};
use super::rewrite::Rewrite;
use crate::program::{Block, Op, Operand};

/// Rewrites the quotients of a block that share a run-time divisor (registers renumbered
/// in order):
///
/// - when two or more live lets divide by the same register or input `d`, `r = 1 / d` is
///   computed once, at the first of them, and each `x / d` becomes `x · r` (an existing
///   live `1 / d` is that reciprocal);
/// - a divisor that is a product `p · q` whose factors have reciprocals (computed already,
///   or computed here because the block divides by them too; p = q included: a square)
///   gets its reciprocal as `(1/p) · (1/q)`, a multiplication instead of a division,
///   whether it is shared or not;
/// - any other divisor used once keeps its quotient, unless it is a factor of such a
///   product divisor (its reciprocal then serves both);
/// - literal and named-constant divisors are left alone (the graph already scales by a
///   literal's reciprocal, and a quotient of constants is a constant let, folded once).
///
/// A division costs several multiplications' throughput (about 4–5 cycles each against
/// one on current x86 and Arm cores), and the backstepping laws divide many terms by the
/// same gap, barrier or `sin θ`, and by their squares. A rewritten quotient is within
/// 1.5 ulp of the exact one (2.5 ulp through a product of reciprocals) unless `1/d`
/// overflows or is subnormal, that is unless |d| lies outside about [2⁻¹⁰²², 2¹⁰²²] (f64)
/// or [2⁻¹²⁶, 2¹²⁶] (f32). The decision is per block: a value that two programs compute (u
/// in the controller and in its gradient, which divides by the same divisors more often)
/// may differ between them by that rounding. Lets left without a use are dropped.
pub fn share_reciprocals(block: &Block) -> Block {
    let live = crate::eval::live_lets(block);
    let divisor = |o: Operand| matches!(o, Operand::Reg(_) | Operand::Input(_));
    let mut uses: BTreeMap<Key, usize> = BTreeMap::new();
    for (l, &is_live) in block.lets.iter().zip(&live) {
        if let Op::Div(_, d) = l.op {
            if is_live && divisor(d) {
                *uses.entry(key(d)).or_default() += 1;
            }
        }
    }
    if uses.is_empty() {
        return block.clone();
    }
    let mut out = Rewrite::with_capacity(block.lets.len() + uses.len());
    // The new reciprocal of each shared divisor, by the divisor's (old) key.
    let mut recip: BTreeMap<Key, Operand> = BTreeMap::new();
    // The (old) product lets, for 1/(p·q) = (1/p)·(1/q).
    let products: HashMap<u32, (Operand, Operand)> = block
        .lets
        .iter()
        .filter_map(|l| match l.op {
            Op::Mul(p, q) => Some((l.dst, (p, q))),
            _ => None,
        })
        .collect();
    // The factors of product divisors: their reciprocals serve the product's too.
    let factors_of_divisors: std::collections::BTreeSet<Key> = uses
        .keys()
        .filter_map(|k| match k {
            Key::Reg(r) => products.get(r),
            _ => None,
        })
        .flat_map(|&(p, q)| [key(p), key(q)])
        .collect();
    for (l, &is_live) in block.lets.iter().zip(&live) {
        if let (Op::Div(a, d), true) = (&l.op, is_live) {
            let k = key(*d);
            let r = match recip.get(&k) {
                Some(&r) => Some(r),
                None => {
                    // A factor has a reciprocal when one is computed already, or when
                    // the block divides by it as well (then it is computed here, earlier).
                    let has = |f: Operand| {
                        recip.contains_key(&key(f)) || (divisor(f) && uses.contains_key(&key(f)))
                    };
                    let factors = match d {
                        Operand::Reg(rd) => {
                            products.get(rd).copied().filter(|&(p, q)| has(p) && has(q))
                        }
                        _ => None,
                    };
                    if let Some((p, q)) = factors {
                        let rp = reciprocal(&mut out, &mut recip, p);
                        let rq = reciprocal(&mut out, &mut recip, q);
                        let r = Operand::Reg(out.push(Op::Mul(rp, rq)));
                        recip.insert(k, r);
                        Some(r)
                    } else if divisor(*d)
                        && (uses.get(&k).is_some_and(|&n| n >= 2)
                            || factors_of_divisors.contains(&k))
                    {
                        Some(reciprocal(&mut out, &mut recip, *d))
                    } else {
                        None
                    }
                }
            };
            if let Some(r) = r {
                let v = if *a == Operand::Const(1.0) {
                    r
                } else {
                    Operand::Reg(out.push(Op::Mul(out.operand(*a), r)))
                };
                out.set(l.dst, v);
                continue;
            }
        }
        out.copy(l);
    }
    without_dead_lets(&out.finish(&block.outputs, block.fused_calls))
}

/// The reciprocal of the old block's `d` in `out`: the one computed already, else `1 / d`,
/// pushed now and recorded in `recip`.
fn reciprocal(out: &mut Rewrite, recip: &mut BTreeMap<Key, Operand>, d: Operand) -> Operand {
    if let Some(&r) = recip.get(&key(d)) {
        return r;
    }
    let r = Operand::Reg(out.push(Op::Div(Operand::Const(1.0), out.operand(d))));
    recip.insert(key(d), r);
    r
}

/// `block` without the lets no output depends on (a product whose only use was as a
/// divisor, once its reciprocal comes from its factors), registers renumbered in order.
fn without_dead_lets(block: &Block) -> Block {
    let live = crate::eval::live_lets(block);
    if live.iter().all(|&l| l) {
        return block.clone();
    }
    let mut out = Rewrite::with_capacity(block.lets.len());
    for (l, &is_live) in block.lets.iter().zip(&live) {
        if is_live {
            out.copy(l);
        }
    }
    out.finish(&block.outputs, block.fused_calls)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lower::LowerOptions;
    use crate::program::Program;

    /// Lowers `src` (over x and y) with and without the pass.
    fn lowered(src: &str) -> (Program, Program) {
        crate::lower::test_util::lowered_xy(
            src,
            &LowerOptions {
                reciprocals: false,
                ..Default::default()
            },
        )
    }

    fn divisions(p: &Program) -> usize {
        p.fallback
            .lets
            .iter()
            .filter(|l| matches!(l.op, Op::Div(..)))
            .count()
    }

    fn agree(a: &Program, b: &Program) {
        crate::lower::test_util::agree(a, b, 4.0 * f64::EPSILON);
    }

    #[test]
    fn quotients_by_one_divisor_share_its_reciprocal() {
        let (shared, plain) =
            lowered("(x + 1.0) / (x * y + 3.0) + sin(x) / (x * y + 3.0) + y / (x * y + 3.0)");
        assert_eq!((divisions(&plain), divisions(&shared)), (3, 1));
        assert!(shared
            .fallback
            .lets
            .iter()
            .any(|l| matches!(l.op, Op::Div(Operand::Const(c), _) if c == 1.0)));
        agree(&shared, &plain);
        // Registers stay numbered in definition order.
        let mut next = 0;
        for l in &shared.fallback.lets {
            assert_eq!(l.dst, next, "{:?}", shared.fallback.lets);
            next += l.op.results();
        }
    }

    #[test]
    fn a_squared_divisor_takes_the_square_of_its_reciprocal() {
        let (shared, plain) = lowered("x / y + sin(x) / y + cos(x) / (y * y) + x / (y * y * y)");
        assert_eq!((divisions(&plain), divisions(&shared)), (4, 1));
        // y² and y³ are no longer computed: only their reciprocals, from 1/y.
        let muls = |p: &Program| {
            p.fallback
                .lets
                .iter()
                .filter(|l| {
                    matches!(
                        l.op,
                        Op::Mul(Operand::Input(1), _) | Op::Mul(_, Operand::Input(1))
                    )
                })
                .count()
        };
        assert_eq!(muls(&shared), 0, "{:?}", shared.fallback.lets);
        agree(&shared, &plain);
        // The same with each quotient once, in either order: 1/y is computed for the first.
        for src in [
            "cos(x) / (y * y) + sin(x) / y",
            "sin(x) / y + cos(x) / (y * y)",
        ] {
            let (shared, plain) = lowered(src);
            assert_eq!((divisions(&plain), divisions(&shared)), (2, 1), "{src}");
            agree(&shared, &plain);
        }
    }

    #[test]
    fn an_input_divisor_is_shared_and_a_lone_one_is_not() {
        let (shared, plain) = lowered("x / y + sin(x) / y + 1.0 / y");
        assert_eq!((divisions(&plain), divisions(&shared)), (3, 1));
        agree(&shared, &plain);
        let (shared, plain) = lowered("x / y + sin(x) / (y * y + 1.0)");
        assert_eq!(divisions(&plain), 2);
        assert_eq!(shared.fallback, plain.fallback);
    }
}
