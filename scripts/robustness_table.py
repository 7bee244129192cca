#!/usr/bin/env python3
"""The robustness table of docs/robustness.md, from the release binary.

Every row is one `mirror robust` run on the built-in rectangular device under the paper's
law, on robust's default scenario (set-points 0° → 2.5° → 0°, 5 ms moves, 2 ms holds),
seed 1, continuous control unless stated. A row with tolerances runs the corners of the box
first (4 for k and C0), then its random samples; a row with fixed factors (`--scale`) runs
one sample. Prints the Markdown table. Run from the repository root after
`cargo build --release`:

    python3 scripts/robustness_table.py
"""

import json
import subprocess
import sys

MIRROR = "target/release/mirror"
NOMINAL = ["--k-tol", "0", "--c0-tol", "0"]


def tol(p):
    return ["--samples", "32", "--k-tol", str(p), "--c0-tol", str(p)]


def fixed(scale):
    return ["--samples", "1"] + NOMINAL + ["--scale", scale]


ROWS = [("none", ["--samples", "1"] + NOMINAL)]
ROWS += [(f"k, C0 ±{p * 100:g} %", tol(p)) for p in [1e-4, 2e-4, 1e-3, 1e-2, 0.05, 0.1, 0.3, 0.5]]
ROWS += [(f"k ×{f}", fixed(f"k={f}")) for f in [0.5, 1.5, 3]]
ROWS += [(f"C0 ×{f}", fixed(f"c0={f}")) for f in [0.5, 1.5, 0.3]]
ROWS += [("k ×1.5, C0 ×0.5", fixed("k=1.5,c0=0.5")), ("k ×1.8, C0 ×0.45", fixed("k=1.8,c0=0.45"))]
ROWS += [(f"d ×{f}", fixed(f"d={f}")) for f in [0.95, 1.05]]
ROWS += [(f"R ×{f}", fixed(f"r={f}")) for f in [10, 0.1]]
ROWS += [(f"Cp ×{f}", fixed(f"cp={f}")) for f in [2, 0.5]]
ROWS += [(f"ζ ×{f}", fixed(f"zeta={f}")) for f in [0.5, 2]]
ROWS += [(f"sampled {f / 1e3:g} kHz", ["--samples", "1"] + NOMINAL + ["--sample-rate-hz", str(f)])
         for f in [3e5, 4e5, 5e5, 1e6, 3e6, 1e7]]
ROWS += [("1 MHz, k, C0 ±10 %", tol(0.1) + ["--sample-rate-hz", "1e6"])]
NOISE = ["--samples", "16"] + NOMINAL
ROWS += [(f"noise θ σ = {s:g} rad (1 MHz)", NOISE + ["--noise-theta", str(s)])
         for s in [1.5e-8, 1e-7, 1e-6, 1e-5]]
ROWS += [("noise θ σ = 1e-6 rad at 10 MHz", NOISE + ["--noise-theta", "1e-6", "--sample-rate-hz", "1e7"])]
ROWS += [(f"noise ω σ = {s:g} rad/s (1 MHz)", NOISE + ["--noise-omega", str(s)]) for s in [0.01, 0.1, 1]]
ROWS += [(f"noise V_ap σ = {s:g} V (1 MHz)", NOISE + ["--noise-vap", str(s)]) for s in [0.01, 0.1, 1]]
ROWS += [(f"V_max {v} V", ["--samples", "1"] + NOMINAL + ["--vmax", str(v)]) for v in [400, 350, 340, 300, 250]]
ROWS += [("V_max 350 V, k, C0 ±10 %", tol(0.1) + ["--vmax", "350"])]


def run(args):
    p = subprocess.run([MIRROR, "robust", "--seed", "1", "--require-ok", "0", "--json"] + args,
                       capture_output=True, text=True)
    try:
        return json.loads(p.stdout)
    except json.JSONDecodeError:
        sys.exit(f"mirror robust {' '.join(args)} printed no JSON (exit {p.returncode}): {p.stderr}")


def main():
    print("| perturbation | runs (corners + samples) | ok | tracking ok | worst max \\|z_i\\|/κ_i (z1, z2, z3) | broken (runs) | stop reasons |")
    print("|---|---|---|---|---|---|---|")
    for label, args in ROWS:
        r = run(args)
        runs = f"{r['corners']} + {r['samples']}"
        z = ", ".join("–" if v is None else f"{v:.2g}" for v in r["worst_max_z_over_kappa"])
        broken = ", ".join(f"{k} {n}" for k, n in r["violations"].items()) or "–"
        reasons = ", ".join(f"{k} {n}" for k, n in r["stop_reasons"].items())
        print(f"| {label} | {runs} | {r['fraction_ok']:.2f} | {r['fraction_tracking_ok']:.2f} "
              f"| {z} | {broken} | {reasons} |")


if __name__ == "__main__":
    main()
