#!/usr/bin/env python3
"""High-precision reference values of the rectangular micro-mirror's scaling function.

    gamma(theta) = d / (L sin theta) * ln((d - 0.5 l tan theta) / (d - L sin theta))

with d = 12e-6, L = 230e-6, l = 40e-6. The parameters and every theta are the exact binary
values of the Python (IEEE f64) floats written here: sympy's ``Rational(float)`` and
mpmath's ``mpf(float)`` are exact conversions, so no decimal rounding enters.

gamma is 0/0 at theta = 0 (a removable singularity). For each theta this script computes
gamma, gamma', gamma'', gamma''' two independent ways and asserts that they agree to at
least 40 significant digits (relative to the scale of the derivative at theta = 0):

1. Symbolic: sympy differentiates the exact expression (rational parameters) three times;
   each derivative is evaluated with mpmath at 300 significant digits (the cancellation near
   theta = 0 costs up to ~60 digits at theta = 1e-12, far below that). At theta = 0 the
   values come from sympy's exact Taylor series (k! times the k-th coefficient).
2. Numerical: mpmath evaluates gamma itself at 300 digits and differentiates with
   ``mpmath.diff`` (finite differences at (n+1)-fold working precision). At theta = 0 it
   uses ``singular=True`` (never evaluates at 0; step 1e-60), and for gamma(0) ``mpmath.limit``, which is
   also checked against the closed form gamma(0) = 1 - l / (2 L).

The output, rect_reference.csv beside this script, has a header
``theta,gamma,d1gamma,d2gamma,d3gamma``; theta is ``repr(float)`` (round-trips) and each value
has 30 significant digits.

Rerun (needs ``pip install mpmath sympy``; takes well under a minute):

    python3 mirror-symbolic/tests/data/gen_rect_reference.py

It rewrites the CSV in place; the output is deterministic.
"""

import os

import mpmath as mp
import sympy as sp

DPS = 300
SIG = 30
D, BIG_L, SMALL_L = 12e-6, 230e-6, 40e-6
THETAS = [0.0, 1e-12, -1e-12, 1e-9, 1e-6, -1e-6, 1e-4, 1e-3, -0.0035, 0.01, 0.03, 0.0471]
ORDERS = 4  # gamma and three derivatives

mp.mp.dps = DPS


def symbolic():
    """Per theta, [gamma, gamma', gamma'', gamma'''] from exact sympy derivatives."""
    th = sp.Symbol("theta", real=True)
    d, L, l = sp.Rational(D), sp.Rational(BIG_L), sp.Rational(SMALL_L)
    g = d / (L * sp.sin(th)) * sp.log((d - l / 2 * sp.tan(th)) / (d - L * sp.sin(th)))
    exprs = [g]
    for _ in range(1, ORDERS):
        exprs.append(sp.diff(exprs[-1], th))
    funcs = [sp.lambdify(th, e, modules="mpmath") for e in exprs]
    series = sp.series(g, th, 0, ORDERS).removeO()
    at_zero = [sp.factorial(k) * series.coeff(th, k) for k in range(ORDERS)]
    rows = {}
    for t in THETAS:
        if t == 0.0:
            rows[t] = [mp.mpf(sp.Rational(v).p) / mp.mpf(sp.Rational(v).q) for v in at_zero]
        else:
            x = mp.mpf(t)
            rows[t] = [f(x) for f in funcs]
    return rows


def gamma_num(x):
    d, L, l = mp.mpf(D), mp.mpf(BIG_L), mp.mpf(SMALL_L)
    return d / (L * mp.sin(x)) * mp.log((d - l / 2 * mp.tan(x)) / (d - L * mp.sin(x)))


def numerical():
    """Per theta, [gamma, gamma', gamma'', gamma'''] by mpmath.diff on the numeric function."""
    rows = {}
    for t in THETAS:
        x = mp.mpf(t)
        if t == 0.0:
            g0 = mp.limit(gamma_num, x)
            closed = 1 - mp.mpf(SMALL_L) / (2 * mp.mpf(BIG_L))
            assert abs(g0 - closed) < mp.mpf(10) ** (-60), (g0, closed)
            # With the default step (2^-prec), the staggered points x + h/2 + k h are so close
            # to 0 that the 0/0 cancellation eats the extra working precision; a step of
            # 1e-60 keeps the points far enough away while the O(h) shift stays negligible.
            h = mp.mpf(10) ** -60
            rows[t] = [g0] + [
                mp.diff(gamma_num, x, n, singular=True, h=h) for n in range(1, ORDERS)
            ]
        else:
            rows[t] = [gamma_num(x)] + [mp.diff(gamma_num, x, n) for n in range(1, ORDERS)]
    return rows


def sci(v):
    """v with SIG significant digits, always in scientific notation (d.ddd…e±x)."""
    s = mp.nstr(v, SIG, strip_zeros=False, min_fixed=1, max_fixed=0)
    return s if "e" in s else s + "e+0"


def main():
    sym = symbolic()
    num = numerical()
    # The scale of each derivative order, for a tolerance that also covers values near 0.
    scale = [max(abs(sym[t][k]) for t in THETAS) for k in range(ORDERS)]
    tol = mp.mpf(10) ** (-40)
    worst = mp.mpf(0)
    for t in THETAS:
        for k in range(ORDERS):
            a, b = sym[t][k], num[t][k]
            err = abs(a - b) / scale[k]
            worst = max(worst, err)
            assert err < tol, f"theta={t!r} order {k}: symbolic {a} vs numerical {b}"
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "rect_reference.csv")
    with open(out, "w", newline="\n") as f:
        f.write("theta,gamma,d1gamma,d2gamma,d3gamma\n")
        for t in THETAS:
            vals = [sci(v) for v in sym[t]]
            f.write(",".join([repr(t)] + vals) + "\n")
    print(f"wrote {out}; worst scaled disagreement {mp.nstr(worst, 3)}")


if __name__ == "__main__":
    main()
