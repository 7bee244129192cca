#!/usr/bin/env python3
"""Compares full-state feedback with output feedback (docs/observers.md).

For each law (`mirror laws`) and each observer (none: θ, ω and V_ap measured; `--observer
high_gain` or `--observer extended_state`: θ and V_ap measured, ω estimated), on the built-in
rectangular device, with the release binary:
  * `mirror robust --setpoints-deg 2.5 --samples 32 --k-tol 0.1 --c0-tol 0.1` (0 → 2.5° and
    hold, continuous control): the fraction of runs that keep every constraint (ok), that
    track (θ in range, |z1| < κ1), the worst max |z_i|/κ_i and the worst steady-state error
    at 2.5°;
  * the same with θ noise σ = 1e-7 rad at 1 MHz sampling (16 samples, nominal plant);
  * the lowest of 1 MHz, 500, 200, 100, 50, 20 kHz at which sampled-data control (zero-order
    hold, the nominal plant, set-point 2.5° → 0) still tracks (`--samples 1 --sample-rate-hz F`).
and prints a Markdown table. Run from the repository root after `cargo build --release`:

    python3 scripts/compare_observers.py
"""

import json
import subprocess
import sys

MIRROR = "target/release/mirror"
OBSERVERS = [("full state", []), ("high_gain", ["--observer", "high_gain"]),
             ("extended_state", ["--observer", "extended_state"])]
RATES = [1e6, 5e5, 2e5, 1e5, 5e4, 2e4]


def run(args):
    p = subprocess.run([MIRROR] + args, capture_output=True, text=True)
    try:
        return json.loads(p.stdout)
    except json.JSONDecodeError:
        sys.exit(f"mirror {' '.join(args)} printed no JSON (exit {p.returncode}): {p.stderr}")


def laws():
    out = subprocess.run([MIRROR, "laws"], capture_output=True, text=True, check=True).stdout
    return [l.split()[0] for l in out.splitlines() if l and not l.startswith(" ")]


def main():
    print("| law | ω from | ±10 % k, C0 (4 corners and 32 samples): ok / tracking ok | worst max \\|z_i\\|/κ_i (z1, z2, z3) | worst steady-state error at 2.5° (rad) | θ noise 1e-7 rad at 1 MHz: ok / tracking ok | lowest sampling rate that tracks |")
    print("|---|---|---|---|---|---|---|")
    for law in laws():
        for name, flags in OBSERVERS:
            base = ["robust", "--law", law] + flags + ["--require-ok", "0", "--json"]
            r = run(base + ["--setpoints-deg", "2.5", "--samples", "32", "--k-tol", "0.1",
                            "--c0-tol", "0.1"])
            sensor = "sensor" if name == "full state" else name + " observer"
            if "errors" in r:
                # A combination the design refuses (e.g. adaptive_barrier with the
                # extended-state observer): the reason instead of numbers.
                why = r["errors"][0]["message"].replace("|", "\\|")
                print(f"| {law} | {sensor} | refused: {why} | | | | |")
                continue
            n = run(base + ["--samples", "16", "--k-tol", "0", "--c0-tol", "0",
                            "--noise-theta", "1e-7", "--sample-rate-hz", "1e6"])
            lowest = None
            for f in RATES:
                s = run(base + ["--samples", "1", "--k-tol", "0", "--c0-tol", "0",
                                "--sample-rate-hz", str(f)])
                if s["fraction_tracking_ok"] == 1:
                    lowest = f
                else:
                    break
            z = ", ".join(f"{v:.2g}" for v in r["worst_max_z_over_kappa"])
            rate = "none of the rates" if lowest is None else f"{lowest / 1e3:g} kHz"
            print(f"| {law} | {sensor} | {r['fraction_ok']:.2f} / {r['fraction_tracking_ok']:.2f} "
                  f"| {z} | {r['worst_steady_state_error_rad']:.1e} "
                  f"| {n['fraction_ok']:.2f} / {n['fraction_tracking_ok']:.2f} | {rate} |")


if __name__ == "__main__":
    main()
