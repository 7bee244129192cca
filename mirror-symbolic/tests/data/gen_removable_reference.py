#!/usr/bin/env python3
"""High-precision reference values of a scaling function with two removable points:

    gamma(theta) = d / (L sin theta) * ln((d - 0.5 l tan theta) / (d - L sin theta))
                   + 1e-3 * sin(theta + 0.01) / (theta + 0.01)

(the rectangular mirror plus a second 0/0 at theta = -0.01), d = 12e-6, L = 230e-6,
l = 40e-6. Every parameter and theta is the exact binary value of the Python float.

mpmath evaluates gamma at 300 significant digits and differentiates it with ``mpmath.diff``
(finite differences at raised working precision). At the two removable points the closed form
is never evaluated exactly there: ``singular=True`` keeps the stencil off the point. The
values are cross-checked against sympy's exact derivatives at the regular thetas (40 digits).

Output: removable_reference.csv beside this script, header
``theta,gamma,d1gamma,d2gamma,d3gamma``, 30 significant digits. Rerun with
``python3 mirror-symbolic/tests/data/gen_removable_reference.py`` (needs mpmath and sympy).
"""

import os

import mpmath as mp
import sympy as sp

mp.mp.dps = 300
SIG = 30
D, BIG_L, SMALL_L = 12e-6, 230e-6, 40e-6
P = -0.01
THETAS = [0.0, 1e-12, -1e-9, 1e-6, 0.004, 0.005, 0.006, 0.01, 0.0471, -0.0035,
          P, P + 1e-12, P - 1e-9, P + 1e-6, P - 1e-3, P + 1.5e-3, -0.0471]


def gamma(t):
    d, L, l = mp.mpf(D), mp.mpf(BIG_L), mp.mpf(SMALL_L)
    rect = d / (L * mp.sin(t)) * mp.log((d - l / 2 * mp.tan(t)) / (d - L * mp.sin(t)))
    x = t - mp.mpf(P)
    return rect + mp.mpf(1e-3) * mp.sin(x) / x


def numeric(t):
    t = mp.mpf(t)
    singular = t == 0 or t == mp.mpf(P)
    return [mp.diff(gamma, t, n, singular=singular, h=mp.mpf("1e-60")) if singular or n else gamma(t)
            for n in range(4)]


def symbolic(t):
    th = sp.Symbol("theta", real=True)
    d, L, l, p = sp.Rational(D), sp.Rational(BIG_L), sp.Rational(SMALL_L), sp.Rational(P)
    g = d / (L * sp.sin(th)) * sp.log((d - l / 2 * sp.tan(th)) / (d - L * sp.sin(th))) \
        + sp.Rational(1e-3) * sp.sin(th - p) / (th - p)
    out, e = [], g
    for _ in range(4):
        out.append(sp.lambdify(th, e, modules="mpmath")(mp.mpf(t)))
        e = sp.diff(e, th)
    return out


def main():
    rows = []
    for t in THETAS:
        vals = numeric(t)
        if t != 0.0 and t != P and abs(t) > 1e-8 and abs(t - P) > 1e-8:
            for a, b in zip(vals, symbolic(t)):
                assert abs(a - b) <= mp.mpf(10) ** -40 * max(abs(a), 1), (t, a, b)
        rows.append(",".join([repr(t)] + [mp.nstr(v, SIG, min_fixed=1, max_fixed=0) for v in vals]))
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "removable_reference.csv")
    with open(out, "w") as f:
        f.write("theta,gamma,d1gamma,d2gamma,d3gamma\n")
        f.write("\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
