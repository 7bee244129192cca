//! The scheduled code of one block: instructions grouped into runs of one kind, and the
//! loop that runs them.

use std::collections::BTreeMap;

use super::to_u32;
use crate::program::{estrin, horner, Func, ESTRIN_FROM};

/// One resolved instruction: every operand and destination is a register-file slot.
#[derive(Clone, Copy, Debug)]
pub(super) enum Ins {
    Add(u32, u32, u32),
    Sub(u32, u32, u32),
    Mul(u32, u32, u32),
    Div(u32, u32, u32),
    Neg(u32, u32),
    Powi(u32, u32, i32),
    Powf(u32, u32, u32),
    Call(u32, Func, u32),
    /// `dst, x, first coefficient index, coefficient count`.
    Poly(u32, u32, u32, u32),
    /// `sin dst, cos dst, x`.
    SinCos(u32, u32, u32),
}

/// What a [`Run`] executes: the four arithmetic operations and negation each have a
/// loop of their own; everything else (powers, calls, series, `sin_cos`) is `Other`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    Add,
    Sub,
    Mul,
    Div,
    Neg,
    Other,
}

impl Kind {
    fn of(ins: &Ins) -> Kind {
        match ins {
            Ins::Add(..) => Kind::Add,
            Ins::Sub(..) => Kind::Sub,
            Ins::Mul(..) => Kind::Mul,
            Ins::Div(..) => Kind::Div,
            Ins::Neg(..) => Kind::Neg,
            _ => Kind::Other,
        }
    }
}

/// A run of instructions of one [`Kind`], each after those computing its operands:
/// `start..end` of that kind's array.
#[derive(Clone, Copy, Debug)]
pub(super) struct Run {
    kind: Kind,
    start: u32,
    end: u32,
}

/// A block after resolution and scheduling ([`schedule`]): its instructions grouped into
/// runs of one kind, each kind's operands in a flat array of its own, so that the loop
/// dispatches once per run rather than once per instruction.
#[derive(Clone, Debug, Default)]
pub(super) struct Code {
    pub(super) runs: Vec<Run>,
    /// `[dst, a, b]` of the binary runs (add, sub, mul, div), run after run.
    bin: Vec<[u32; 3]>,
    /// `[dst, a]` of the negations.
    neg: Vec<[u32; 2]>,
    /// Everything else, by the general match.
    other: Vec<Ins>,
    pub(super) outputs: Vec<u32>,
}

impl Code {
    /// Runs the block's runs on the register file `s` (`coeffs`: the `Poly` coefficients,
    /// `scratch`: Estrin's working space).
    /// Not inlined: one copy of the loop, laid out once, whatever calls it.
    #[inline(never)]
    pub(super) fn run(&self, s: &mut [f64], coeffs: &[f64], scratch: &mut [f64]) {
        for run in &self.runs {
            let (a, b) = (run.start as usize, run.end as usize);
            match run.kind {
                Kind::Add => {
                    for &[d, x, y] in &self.bin[a..b] {
                        s[d as usize] = s[x as usize] + s[y as usize];
                    }
                }
                Kind::Sub => {
                    for &[d, x, y] in &self.bin[a..b] {
                        s[d as usize] = s[x as usize] - s[y as usize];
                    }
                }
                Kind::Mul => {
                    for &[d, x, y] in &self.bin[a..b] {
                        s[d as usize] = s[x as usize] * s[y as usize];
                    }
                }
                Kind::Div => {
                    for &[d, x, y] in &self.bin[a..b] {
                        s[d as usize] = s[x as usize] / s[y as usize];
                    }
                }
                Kind::Neg => {
                    for &[d, x] in &self.neg[a..b] {
                        s[d as usize] = -s[x as usize];
                    }
                }
                Kind::Other => {
                    for ins in &self.other[a..b] {
                        other(s, coeffs, scratch, ins);
                    }
                }
            }
        }
    }

    /// The number of instructions executed per call.
    #[cfg(test)]
    pub(super) fn len(&self) -> usize {
        self.bin.len() + self.neg.len() + self.other.len()
    }
}

/// The slots an instruction reads.
fn reads(ins: &Ins) -> impl Iterator<Item = u32> {
    let (a, b) = match *ins {
        Ins::Add(_, a, b) | Ins::Sub(_, a, b) | Ins::Mul(_, a, b) | Ins::Div(_, a, b) => {
            (a, Some(b))
        }
        Ins::Powf(_, a, b) => (a, Some(b)),
        Ins::Neg(_, a) | Ins::Powi(_, a, _) | Ins::Call(_, _, a) | Ins::Poly(_, a, _, _) => {
            (a, None)
        }
        Ins::SinCos(_, _, a) => (a, None),
    };
    std::iter::once(a).chain(b)
}

/// The slots an instruction writes.
fn writes(ins: &Ins) -> impl Iterator<Item = u32> {
    let (a, b) = match *ins {
        Ins::Add(d, ..)
        | Ins::Sub(d, ..)
        | Ins::Mul(d, ..)
        | Ins::Div(d, ..)
        | Ins::Neg(d, _)
        | Ins::Powi(d, ..)
        | Ins::Powf(d, ..)
        | Ins::Call(d, ..)
        | Ins::Poly(d, ..) => (d, None),
        Ins::SinCos(s, c, _) => (s, Some(c)),
    };
    std::iter::once(a).chain(b)
}

/// Groups a block's instructions (in program order, each slot written once) into runs of
/// one kind by list scheduling. The kinds take turns in a fixed cycle (add, sub, mul, div,
/// neg, other): the next kind in the cycle with an instruction whose operands are all
/// computed is emitted as one run, with those instructions in program order, then the
/// instructions of that kind that they make ready, and so on (a chain of multiplications is
/// one run). Every instruction comes after the instructions that compute its operands, in
/// its run or an earlier one, so it computes exactly the IEEE operation it did in program
/// order: the values are bit-identical. (Taking turns gave the fastest loop of the
/// heuristics tried on the rectangular law: fewer runs than emitting the kind with the most
/// ready instructions first, once chains are allowed.)
pub(super) fn schedule(ins: &[Ins], outputs: Vec<u32>) -> Code {
    let mut producer: BTreeMap<u32, usize> = BTreeMap::new();
    for (i, x) in ins.iter().enumerate() {
        for w in writes(x) {
            producer.insert(w, i);
        }
    }
    let mut waiting = vec![0usize; ins.len()];
    let mut users: Vec<Vec<usize>> = vec![Vec::new(); ins.len()];
    for (i, x) in ins.iter().enumerate() {
        let mut deps: Vec<usize> = reads(x).filter_map(|r| producer.get(&r).copied()).collect();
        deps.sort_unstable();
        deps.dedup();
        waiting[i] = deps.len();
        for d in deps {
            users[d].push(i);
        }
    }
    // Ready instructions by kind, in program order.
    let mut ready: BTreeMap<Kind, std::collections::BTreeSet<usize>> = BTreeMap::new();
    for (i, &w) in waiting.iter().enumerate() {
        if w == 0 {
            ready.entry(Kind::of(&ins[i])).or_default().insert(i);
        }
    }
    let mut code = Code {
        outputs,
        ..Code::default()
    };
    // The kinds in a fixed cycle; `next` is where the search for a ready kind starts.
    let cycle = [
        Kind::Add,
        Kind::Sub,
        Kind::Mul,
        Kind::Div,
        Kind::Neg,
        Kind::Other,
    ];
    let mut next = 0;
    loop {
        let best = (0..cycle.len())
            .map(|k| (next + k) % cycle.len())
            .find(|&c| ready.get(&cycle[c]).is_some_and(|v| !v.is_empty()));
        let Some(c) = best else { break };
        next = (c + 1) % cycle.len();
        let kind = cycle[c];
        let start = match kind {
            Kind::Neg => code.neg.len(),
            Kind::Other => code.other.len(),
            _ => code.bin.len(),
        };
        loop {
            let batch = std::mem::take(ready.get_mut(&kind).expect("kind is ready"));
            if batch.is_empty() {
                break;
            }
            for &i in &batch {
                match ins[i] {
                    Ins::Add(d, a, b)
                    | Ins::Sub(d, a, b)
                    | Ins::Mul(d, a, b)
                    | Ins::Div(d, a, b) => code.bin.push([d, a, b]),
                    Ins::Neg(d, a) => code.neg.push([d, a]),
                    other => code.other.push(other),
                }
            }
            for &i in &batch {
                for &u in &users[i] {
                    waiting[u] -= 1;
                    if waiting[u] == 0 {
                        ready.entry(Kind::of(&ins[u])).or_default().insert(u);
                    }
                }
            }
        }
        let end = match kind {
            Kind::Neg => code.neg.len(),
            Kind::Other => code.other.len(),
            _ => code.bin.len(),
        };
        code.runs.push(Run {
            kind,
            start: to_u32(start),
            end: to_u32(end),
        });
    }
    debug_assert_eq!(
        code.bin.len() + code.neg.len() + code.other.len(),
        ins.len(),
        "every instruction scheduled once"
    );
    code
}

/// Runs one instruction of an `Other` run (powers, calls, series, `sin_cos`).
#[inline]
fn other(s: &mut [f64], coeffs: &[f64], scratch: &mut [f64], ins: &Ins) {
    match *ins {
        Ins::Add(..) | Ins::Sub(..) | Ins::Mul(..) | Ins::Div(..) | Ins::Neg(..) => {
            unreachable!("schedule puts arithmetic in runs of its own kind")
        }
        Ins::Powi(d, a, n) => s[d as usize] = s[a as usize].powi(n),
        Ins::Powf(d, a, b) => s[d as usize] = s[a as usize].powf(s[b as usize]),
        Ins::Call(d, f, a) => s[d as usize] = f.apply(s[a as usize]),
        Ins::SinCos(ds, dc, a) => {
            let (sin, cos) = s[a as usize].sin_cos();
            s[ds as usize] = sin;
            s[dc as usize] = cos;
        }
        Ins::Poly(d, a, start, len) => {
            let x = s[a as usize];
            let c = &coeffs[start as usize..(start + len) as usize];
            s[d as usize] = if c.len() >= ESTRIN_FROM {
                estrin(c, x, scratch)
            } else {
                horner(c, x)
            };
        }
    }
}
