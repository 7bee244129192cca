#!/usr/bin/env python3
"""High-precision reference values of the half-disk mirror's scaling function (half_disk.toml):

    gamma(theta) = (4/pi) * [1/k + pi/(2 k^2) - sqrt(1 - k^2) * (pi/2 + asin k) / k^2],
    k = a sin(theta) / d,  a = 250e-6, d = 12e-6,

a square-root branch point at the touch angle asin(d/a) = 4.80e-2 rad, the range
[-0.2 deg, 0.0419 rad]. Every parameter and theta is the exact binary value of the Python float.

mpmath evaluates gamma at 300 significant digits and differentiates it with ``mpmath.diff``
(``singular=True`` at the removable point theta = 0). Independent checks: gamma against the
capacitance integral (4/pi) int_0^1 sqrt(1 - t^2) / (1 - k t) dt by quadrature, and the
derivatives against sympy's exact derivatives of the other closed form (the atan one) at 60
digits.

Output: half_disk_reference.csv beside this script, header ``theta,gamma,d1gamma,d2gamma,
d3gamma``, 25 significant digits. Rerun with ``python3 tests/data/zoo/gen_half_disk_reference.py``
(needs mpmath and sympy).
"""

import math
import os

import mpmath as mp
import sympy as sp

A, D = 250e-6, 12e-6
LO, HI = -0.2 * math.pi / 180.0, 0.0419
SIG = 25


def thetas():
    n = 400
    ts = [LO + (HI - LO) * i / (n - 1) for i in range(n)]
    ts += [0.0, 1e-12, -1e-9, 1e-6, -1e-6, 1e-4, 1e-3, 0.01, 0.02, 0.03, 0.035, 0.04, 0.0419 - 1e-6]
    return sorted(set(ts))


def gamma(t):
    k = mp.mpf(A) * mp.sin(t) / mp.mpf(D)
    return 4 / mp.pi * (1 / k + mp.pi / (2 * k * k) - mp.sqrt(1 - k * k) * (mp.pi / 2 + mp.asin(k)) / (k * k))


def integral(t):
    k = mp.mpf(A) * mp.sin(mp.mpf(t)) / mp.mpf(D)
    return 4 / mp.pi * mp.quad(lambda x: mp.sqrt(1 - x * x) / (1 - k * x), [0, 1])


def numeric(t):
    t = mp.mpf(t)
    singular = t == 0
    return [mp.diff(gamma, t, n, singular=singular, h=mp.mpf("1e-60")) if singular or n else gamma(t)
            for n in range(4)]


def symbolic():
    th = sp.Symbol("theta", real=True)
    k = sp.Rational(A) * sp.sin(th) / sp.Rational(D)
    g = 4 / sp.pi * (1 / k + sp.pi / (2 * k**2)
                     - sp.sqrt(1 - k**2) * (sp.pi - 2 * sp.atan(sp.sqrt((1 - k) / (1 + k)))) / k**2)
    out, e = [], g
    for _ in range(4):
        out.append(sp.lambdify(th, e, modules="mpmath"))
        e = sp.diff(e, th)
    return out


def main():
    mp.mp.dps = 300
    sym = symbolic()
    rows = []
    for i, t in enumerate(thetas()):
        vals = numeric(t)
        if abs(t) > 1e-3:
            with mp.workdps(80):
                for a, f in zip(vals, sym):
                    b = f(mp.mpf(t))
                    assert abs(a - b) <= mp.mpf(10) ** -50 * max(abs(a), 1), (t, a, b)
        if i % 40 == 0 and t != 0.0:
            with mp.workdps(40):
                q = integral(t)
                assert abs(q - vals[0]) <= mp.mpf(10) ** -30, (t, q, vals[0])
        rows.append(",".join([repr(t)] + [mp.nstr(v, SIG, min_fixed=1, max_fixed=0) for v in vals]))
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "half_disk_reference.csv")
    with open(out, "w") as f:
        f.write("theta,gamma,d1gamma,d2gamma,d3gamma\n")
        f.write("\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
