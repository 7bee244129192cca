#!/usr/bin/env python3
"""The 20 ms scan of Fig. 6 in SciPy (LSODA) against mirror's compiled run, in one run.

The closed loop is the paper's law on the rectangular device, written out here in SymPy from
the same equations as mirror derives (`mirror explain`): gamma from (30) with Table 1,
C_ep = C0 gamma(theta), C_en = C0 gamma(-theta) (paper-corrections §3), the plant (1), (7) with the
amplifier circuit, z1, alpha1 (11), alpha2 (15) with paper-corrections §6, alpha2-dot as the total
time derivative along the plant and the reference (paper-corrections §7), u from (21), the gains
c from `mirror check --json`. gamma's closed form is 0/0 at theta = 0, so |theta| < RADIUS uses
its Taylor polynomial (SymPy series), as mirror uses a series branch. The right-hand side is
lambdified with CSE into plain Python (`math`) and integrated by `scipy.integrate.odeint`
(LSODA) from mirror's pre-charged start (theta = omega = 0, V_ap = sqrt(alpha2(0))) over the
scan's 10 us output grid.

In the same run, interleaved round by round, mirror's compiled 20 ms scan is timed by
`mirror bench --scan-only --json` (in-process medians), and its trajectory comes from
`mirror simulate --scenario scan --period-ms 20 --csv`; the script prints
max |theta_SciPy - theta_mirror| on the grid, the time ratio, the date and the CPU.

Not part of CI. Needs: pip install scipy numpy sympy; a release build of mirror.
Usage: python3 scripts/bench_scipy.py [--mirror target/release/mirror] [--rounds 3]
       [--rtol 1e-9] [--markdown] [--update-readme docs/performance.md] [--out FILE.json]
"""

import argparse
import csv
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy
import sympy as sp
from scipy.integrate import odeint

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_markdown  # noqa: E402

# Table 1 and section 4, exact (SymPy rationals).
D, L, LSEP, W, EPS = (sp.Rational(x) for x in ("12e-6", "230e-6", "40e-6", "500e-6", "8.85e-12"))
K, WN, ZETA, R, CP, VB = (sp.Rational(x) for x in ("3.9e-6", "26500", "0.2", "100", "3e-7", "200"))
J = K / WN**2
B = 2 * ZETA * WN * J
C0 = EPS * W * L / D
RADIUS = 0.005  # series branch for |theta| < RADIUS (closed form beyond)
ORDER = 18  # Taylor terms of gamma: (L/d * RADIUS)^18 ~ 1e-18
AMPLITUDE = 2.5 * math.pi / 180
PERIOD = 20e-3
TEMPLATE = "scripts/templates/scipy.md"


def run(cmd, **kw):
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if p.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{p.stderr[-3000:]}")
    return p.stdout


def gamma_closed(t):
    """Eq. (30): d/(L sin t) ln((d - l/2 tan t)/(d - L sin t))."""
    return D / (L * sp.sin(t)) * sp.log((D - LSEP / 2 * sp.tan(t)) / (D - L * sp.sin(t)))


def gamma_series(t):
    x = sp.Symbol("x")
    s = sp.series(gamma_closed(x), x, 0, ORDER).removeO()
    return s.subs(x, t)


def closed_loop(gamma, c1, c2, c3):
    """[theta', omega', V_ap'] of the closed loop, as a function of (state, reference)."""
    th, om, v, yd, yd1, yd2, yd3 = sp.symbols("theta omega vap yd yd1 yd2 yd3")
    tt = sp.Symbol("tt")
    g = gamma(tt)
    dg = sp.diff(g, tt)
    cep, dcep = g.subs(tt, th) * C0, dg.subs(tt, th) * C0
    # d/dtheta C0 gamma(-theta) = -C0 gamma'(-theta) (paper-corrections §3)
    dcen = -dg.subs(tt, -th) * C0
    domega = (-B * om - K * th + (dcep * v**2 + dcen * VB**2) / 2) / J
    f2 = (-B * om - K * th + dcen * VB**2 / 2) / J
    g2 = dcep / (2 * J)
    z1 = th - yd
    a1 = -c1 * z1 + yd1
    z2 = om - a1
    da1 = -c1 * (om - yd1) + yd2
    a2 = (-c2 * z2 + da1 - f2) / g2
    z3 = v**2 - a2
    da2 = (sp.diff(a2, th) * om + sp.diff(a2, om) * domega + sp.diff(a2, yd) * yd1
           + sp.diff(a2, yd1) * yd2 + sp.diff(a2, yd2) * yd3)
    # (21): 2 V V' = da2 - c3 z3, V' = ((V_sp - V)/R - C_ep' w V)/(Cp + C_ep); u = V_sp - V_B.
    vsp = (da2 - c3 * z3) * (CP + cep) * R / (2 * v) + v + R * dcep * om * v
    dvap = ((vsp - v) / R - dcep * om * v) / (CP + cep)
    args = [th, om, v, yd, yd1, yd2, yd3]
    rhs = sp.lambdify(args, [om, domega, dvap], modules="math", cse=True)
    alpha2 = sp.lambdify(args, a2, modules="math", cse=True)
    return rhs, alpha2


def reference(t):
    w = 2 * math.pi / PERIOD
    ph = w * t - 0.5 * math.pi
    s, c = math.sin(ph), math.cos(ph)
    h = 0.5 * AMPLITUDE
    return h * (1 + s), h * w * c, -h * w * w * s, -h * w * w * w * c


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mirror", default="target/release/mirror")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--rtol", type=float, default=1e-9)
    ap.add_argument("--run-repeats", type=int, default=7, help="mirror's in-process repeats per round")
    ap.add_argument("--markdown", action="store_true", help="print the performance page's block")
    ap.add_argument("--update-readme", metavar="docs/performance.md", help="rewrite the `scipy` block of docs/performance.md")
    ap.add_argument("--out", help="also write the results as JSON")
    args = ap.parse_args()
    mirror = os.path.abspath(args.mirror)
    load = bench_markdown.load_text()
    if args.update_readme:
        bench_markdown.check_block(args.update_readme, "scipy")

    chk = json.loads(run([mirror, "check", "--json"]))
    c1, c2, c3 = (sp.Float(chk["gains"][k], 17) for k in ("c1", "c2", "c3"))
    t0 = time.perf_counter()
    rhs_closed, a2_closed = closed_loop(gamma_closed, c1, c2, c3)
    rhs_series, a2_series = closed_loop(gamma_series, c1, c2, c3)
    build_s = time.perf_counter() - t0

    def rhs(t, x):
        f = rhs_series if abs(x[0]) < RADIUS else rhs_closed
        return f(x[0], x[1], x[2], *reference(t))

    # mirror's trajectory (compiled built-in, default DP45, pre-charged) and its grid.
    work = tempfile.mkdtemp(prefix="mirror_scipy_")
    path = os.path.join(work, "scan.csv")
    run([mirror, "simulate", "--scenario", "scan", "--period-ms", "20", "--csv", path, "--json"])
    with open(path) as f:
        rows = list(csv.DictReader(f))
    grid = np.array([float(r["t_s"]) for r in rows])
    th_mirror = np.array([float(r["theta_rad"]) for r in rows])
    vap0_mirror = float(rows[0]["vap_v"])
    x0 = [0.0, 0.0, math.sqrt(a2_series(0.0, 0.0, 200.0, *reference(0.0)))]
    # mirror's tolerances scaled to rtol: rtol 1e-8 with atol [1e-10 rad, 1e-6 rad/s, 1e-6 V].
    atol = [x * args.rtol / 1e-8 for x in (1e-10, 1e-6, 1e-6)]

    scipy_s, mirror_ms, mirror_interp_ms, info, sol, scan = [], [], [], None, None, None
    for r in range(args.rounds):
        print(f"round {r + 1}/{args.rounds}: mirror", file=sys.stderr)
        scan = json.loads(run([mirror, "bench", "--scan-only", "--json", "--run-repeats",
                               str(args.run_repeats)]))
        mirror_ms.append(scan["sim_scan20ms_ms"]["compiled"])
        mirror_interp_ms.append(scan["sim_scan20ms_ms"]["interpreted"])
        print(f"round {r + 1}/{args.rounds}: SciPy LSODA", file=sys.stderr)
        t0 = time.perf_counter()
        sol, info = odeint(rhs, x0, grid, rtol=args.rtol, atol=atol, tfirst=True,
                           full_output=True, mxstep=10**7)
        scipy_s.append(time.perf_counter() - t0)
        if info["message"] != "Integration successful.":
            sys.exit(f"odeint: {info['message']}")
    dev = float(np.max(np.abs(sol[:, 0] - th_mirror)))
    med_scipy_ms = statistics.median(scipy_s) * 1e3
    med_mirror_ms = statistics.median(mirror_ms)
    ratio = med_scipy_ms / med_mirror_ms
    res = {
        "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
        "cpu": f"{bench_markdown.cpu()}, {os.cpu_count()} logical CPUs{load}",
        "rtol": args.rtol,
        "atol": atol,
        "rounds": args.rounds,
        "scipy_ms": [x * 1e3 for x in scipy_s],
        "mirror_compiled_ms": mirror_ms,
        "mirror_interpreted_ms": mirror_interp_ms,
        "scipy_steps": int(info["nst"][-1]),
        "scipy_rhs_evaluations": int(info["nfe"][-1]),
        "scipy_jacobians": int(info["nje"][-1]),
        "mirror_steps": scan["sim_scan20ms_ms"]["steps"],
        "mirror_rhs_evaluations": scan["sim_scan20ms_ms"]["rhs_evaluations"],
        "ratio_scipy_over_mirror_compiled": ratio,
        "max_abs_theta_difference_rad": dev,
        "theta_max_rad": float(np.max(np.abs(th_mirror))),
        "vap0_scipy_minus_mirror_v": x0[2] - vap0_mirror,
        "sympy_build_s": build_s,
    }
    fill = {
        "command": " ".join(["python3", "scripts/bench_scipy.py"] + sys.argv[1:]),
        "date": res["date_utc"],
        "cpu": res["cpu"],
        "scipy": scipy.__version__,
        "numpy": np.__version__,
        "sympy": sp.__version__,
        "python": platform.python_version(),
        "radius": RADIUS,
        "rtol": f"{args.rtol:.0e}".replace("e-0", "e-").replace("e+0", "e"),
        "rounds": args.rounds,
        "repeats": args.run_repeats,
        "m_ms": f"{med_mirror_ms:.1f}",
        "m_steps": res["mirror_steps"],
        "m_rhs": res["mirror_rhs_evaluations"],
        "mi_ms": f"{statistics.median(mirror_interp_ms):.1f}",
        "s_ms": f"{med_scipy_ms:.0f}",
        "s_steps": res["scipy_steps"],
        "s_rhs": res["scipy_rhs_evaluations"],
        "s_jac": res["scipy_jacobians"],
        "ratio": f"{ratio:.2g}" if ratio < 100 else f"{ratio:.0f}",
        "verdict": bench_markdown.verdict(ratio >= 2000),
        "dev": f"{dev:.1e}",
        "thmax": f"{res['theta_max_rad']:.4f}",
    }
    block = bench_markdown.render(TEMPLATE, fill)
    print(json.dumps(res, indent=2), file=sys.stderr)
    if args.out:
        with open(args.out, "w") as f:
            f.write(json.dumps(res, indent=2) + "\n")
    if args.markdown:
        print(bench_markdown.with_markers("scipy", block))
    if args.update_readme:
        bench_markdown.update(args.update_readme, "scipy", block)
    return 0


if __name__ == "__main__":
    sys.exit(main())
