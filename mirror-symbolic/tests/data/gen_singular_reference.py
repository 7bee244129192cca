#!/usr/bin/env python3
"""High-precision reference values for the singularity-type property test (singular.rs).

Each function has a removable 0/0 at theta = 0 and one genuine singular point at theta = s
(s = 0.05) just past the range [lo, hi] = [-0.3 hi, p s], p in {0.6, 0.8, 0.9, 0.95}:

    pole      sin(theta) / (theta (1 - theta/s))           simple pole
    log       -ln(1 - theta/s) / theta                     logarithmic branch point
    sqrt      (1 - sqrt(1 - theta/s)) / theta              square-root branch point
    asin      asin(theta/s) / theta                        asin's square-root branch point
    halfdisk  (4/pi)[1/k + pi/(2k^2) - sqrt(1-k^2)(pi - 2 atan sqrt((1-k)/(1+k)))/k^2],
              k = sin(theta)/sin(s)                        the half-disk mirror's gamma

A Taylor series about 0 converges only for |theta| < s, so a series branch designed there must
know its radius. Every parameter and theta is the exact binary value of the Python float.
mpmath evaluates each function at 300 significant digits and differentiates it with
``mpmath.diff`` (``singular=True`` at theta = 0); the values are cross-checked against sympy's
exact derivatives at 60 digits away from 0.

Output: singular_reference.csv beside this script, header ``kind,p,theta,f,d1f,d2f,d3f``,
25 significant digits, 103 angles per (kind, p). Rerun with
``python3 mirror-symbolic/tests/data/gen_singular_reference.py`` (needs mpmath and sympy).
"""

import os

import mpmath as mp
import sympy as sp

S = 0.05
PLACEMENTS = [0.6, 0.8, 0.9, 0.95]
SIG = 25


def kinds(m, s):
    """The functions over module m (mpmath or sympy), as callables of theta."""
    one = m.Integer(1) if m is sp else mp.mpf(1)
    return {
        "pole": lambda t: m.sin(t) / (t * (1 - t / s)),
        "log": lambda t: -m.log(1 - t / s) / t,
        "sqrt": lambda t: (1 - m.sqrt(1 - t / s)) / t,
        "asin": lambda t: m.asin(t / s) / t,
        "halfdisk": lambda t: (lambda k: 4 / m.pi * (one / k + m.pi / (2 * k * k) - m.sqrt(1 - k * k)
                                                    * (m.pi - 2 * m.atan(m.sqrt((1 - k) / (1 + k))))
                                                    / (k * k)))(m.sin(t) / m.sin(s)),
    }


def thetas(p):
    hi = p * S
    lo = -0.3 * hi
    n = 100
    ts = [lo + (hi - lo) * i / (n - 1) for i in range(n)]
    ts += [0.0, 1e-9, -1e-6]
    return sorted(set(ts))


def main():
    mp.mp.dps = 300
    fm = kinds(mp, mp.mpf(S))
    th = sp.Symbol("theta", real=True)
    rows = []
    for kind, f in fm.items():
        e = kinds(sp, sp.Rational(S))[kind](th)
        sym = []
        for _ in range(4):
            sym.append(sp.lambdify(th, e, modules="mpmath"))
            e = sp.diff(e, th)
        for p in PLACEMENTS:
            for t in thetas(p):
                x = mp.mpf(t)
                singular = t == 0
                vals = [mp.diff(f, x, n, singular=singular, h=mp.mpf("1e-60")) if singular or n else f(x)
                        for n in range(4)]
                if abs(t) > 1e-3:
                    with mp.workdps(80):
                        for a, g in zip(vals, sym):
                            b = g(mp.mpf(t))
                            assert abs(a - b) <= mp.mpf(10) ** -50 * max(abs(a), 1), (kind, t, a, b)
                rows.append(",".join([kind, repr(p), repr(t)]
                                     + [mp.nstr(v, SIG, min_fixed=1, max_fixed=0) for v in vals]))
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "singular_reference.csv")
    with open(out, "w") as fh:
        fh.write("kind,p,theta,f,d1f,d2f,d3f\n")
        fh.write("\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
