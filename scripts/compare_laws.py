#!/usr/bin/env python3
"""Compares the control laws on the built-in rectangular device (docs/laws.md).

For each law (`mirror laws`) it runs, with the release binary:
  * the four paper scenarios (`mirror simulate --law L --json ...`): max |θ − y_d|, peak V_ap,
    peak |u| and integrator steps;
  * `mirror robust --law L --setpoints-deg 2.5 --samples 32 --k-tol 0.1 --c0-tol 0.1`
    (0 → 2.5° and hold; the 4 corners of the box run first): the fraction of runs that keep
    every constraint (ok), that track (θ in range, |z1| < κ1), the worst |z1|/κ1 and the
    worst mean error over the 2.5° hold;
  * the lowest of 1 MHz, 500, 200, 100, 50, 20, 10 kHz at which sampled-data control
    (zero-order hold, the nominal plant) still tracks (`mirror robust --samples 1
    --k-tol 0 --c0-tol 0 --sample-rate-hz F`).
  * the same perturbations for every law, every corner and 64 samples, seed 1, continuous
    control, on the
    set-point 0 → 2.5° → 0 (5 ms moves, 2 ms holds) and the 20 ms scan: ±10 % uniform in k
    and C0, and ±30 % in k, C0 and b (`--zeta-tol`, ζ is scaled through b): the fraction of
    runs that keep all three barriers and the range (ok), the worst max |z_i|/κ_i and the
    worst mean error over the 2.5° hold (not the final 0° one);
and prints Markdown tables. Run from the repository root after `cargo build --release`:

    python3 scripts/compare_laws.py
"""

import json
import subprocess
import sys

MIRROR = "target/release/mirror"
SCENARIOS = [
    ("scan 2.5°, 20 ms", ["--scenario", "scan", "--period-ms", "20"]),
    ("scan 2.5°, 5 ms", ["--scenario", "scan", "--period-ms", "5"]),
    ("set-point 2.5° → 0", ["--scenario", "setpoint", "--setpoints-deg", "2.5,0"]),
    ("set-point 0.5° → 0", ["--scenario", "setpoint", "--setpoints-deg", "0.5,0"]),
]
RATES = [1e6, 5e5, 2e5, 1e5, 5e4, 2e4, 1e4]
PERTURBED_SCENARIOS = [
    ("set-point 0 → 2.5° → 0", ["--scenario", "setpoint"]),
    ("scan 2.5°, 20 ms", ["--scenario", "scan", "--period-ms", "20"]),
]
PERTURBATIONS = [
    ("±10 % k, C0", ["--k-tol", "0.1", "--c0-tol", "0.1"]),
    ("±30 % k, C0, b", ["--k-tol", "0.3", "--c0-tol", "0.3", "--zeta-tol", "0.3"]),
]


def run(args):
    p = subprocess.run([MIRROR] + args, capture_output=True, text=True)
    try:
        return json.loads(p.stdout)
    except json.JSONDecodeError:
        sys.exit(f"mirror {' '.join(args)} printed no JSON (exit {p.returncode}): {p.stderr}")


def hold_error(report, deg):
    """The worst mean |θ − y_d| over the holds at `deg` degrees (None when there is none)."""
    for h in report.get("worst_hold_errors", []):
        if abs(h["angle_deg"] - deg) < 1e-9:
            return h["worst_mean_abs_error_rad"]
    return None


def laws():
    out = subprocess.run([MIRROR, "laws"], capture_output=True, text=True, check=True).stdout
    return [l.split()[0] for l in out.splitlines() if l and not l.startswith(" ")]


def main():
    rows = []
    for law in laws():
        row = {"law": law}
        for name, flags in SCENARIOS:
            v = run(["simulate", "--law", law, "--json"] + flags)
            u = max(abs(x) for x in v["u_range_v"])
            row[name] = (v["max_tracking_error_rad"], v["vap_range_v"][1], u, v["steps"],
                         v["stop_reason"] == "completed" and not v["barrier_violated"])
        r = run(["robust", "--law", law, "--setpoints-deg", "2.5", "--samples", "32", "--k-tol",
                 "0.1", "--c0-tol", "0.1", "--require-ok", "0", "--json"])
        row["robust"] = (r["fraction_ok"], r["fraction_tracking_ok"],
                         hold_error(r, 2.5), r["worst_max_z_over_kappa"][0])
        lowest = None
        for f in RATES:
            s = run(["robust", "--law", law, "--samples", "1", "--k-tol", "0", "--c0-tol", "0",
                     "--sample-rate-hz", str(f), "--require-ok", "0", "--json"])
            if s["fraction_tracking_ok"] == 1:
                lowest = f
            else:
                break
        row["lowest_rate"] = lowest
        row["perturbed"] = []
        for pname, pflags in PERTURBATIONS:
            for sname, sflags in PERTURBED_SCENARIOS:
                r = run(["robust", "--law", law, "--samples", "64", "--seed", "1", "--require-ok",
                         "0", "--json"] + sflags + pflags)
                row["perturbed"].append((pname, sname, r["fraction_ok"], r["worst_max_z_over_kappa"],
                                         hold_error(r, 2.5)))
        rows.append(row)
    print("| law | scenario | max \\|θ − y_d\\| (rad) | peak V_ap (V) | peak \\|u\\| (V) | steps | constraints held |")
    print("|---|---|---|---|---|---|---|")
    for row in rows:
        for name, _ in SCENARIOS:
            e, v, u, n, ok = row[name]
            print(f"| {row['law']} | {name} | {e:.1e} | {v:.1f} | {u:.1f} | {n} | {'yes' if ok else 'no'} |")
    print()
    print("| law | ±10 % k, C0 (4 corners and 32 samples, 0 → 2.5°): ok / tracking ok | worst \\|z1\\|/κ1 | worst steady-state error at 2.5° (rad) | lowest sampling rate that tracks (set-point 2.5° → 0) |")
    print("|---|---|---|---|---|")
    for row in rows:
        ok, tok, sse, z1 = row["robust"]
        rate = "none of the rates" if row["lowest_rate"] is None else f"{row['lowest_rate'] / 1e3:g} kHz"
        sse = "–" if sse is None else f"{sse:.1e}"
        print(f"| {row['law']} | {ok:.2f} / {tok:.2f} | {z1:.2g} | {sse} | {rate} |")
    print()
    print("| law | perturbation (every corner and 64 samples, seed 1) | scenario | fraction ok (z1, z2, z3 barriers and range) | worst max \\|z_i\\|/κ_i | worst steady-state error at 2.5° (rad) |")
    print("|---|---|---|---|---|---|")
    for row in rows:
        for pname, sname, ok, z, sse in row["perturbed"]:
            zs = ", ".join(f"{x:.2g}" for x in z)
            sse = "–" if sse is None or sname.startswith("scan") else f"{sse:.1e}"
            print(f"| {row['law']} | {pname} | {sname} | {ok:.2f} | [{zs}] | {sse} |")


if __name__ == "__main__":
    main()
