#!/usr/bin/env python3
"""The numbers of docs/tuning.md, from the release binary.

  1. `mirror tune` with its defaults on the built-in rectangular device (θ and V_ap
     measured, extended-state observer at 3, 5, 8 × the law's rate; ±10 % in k and C0;
     θ noise 1e-7 rad, V_ap noise 0.01 V; 16 samples of the 2.5° → 0 set-point; rates 1 MHz,
     500, 200, 100, 50 kHz): the frontier, written design `out/tuned_rectangular.toml`,
     figure `out/tune_frontier.svg`;
  2. `mirror robust` on the written design with the same settings (it must reproduce the
     chosen row), and at 1 MHz with the noise on the nominal plant on the four paper
     scenarios (16 samples each);
  3. the same search with ω measured (`none`) and with a high-gain observer;
  4. the same default `tune` run on the second built-in device, `parallel_plate`;
  5. the baseline with ω measured at higher bandwidths (|z1|/κ1 ≤ 1 required).

Run from the repository root after `cargo build --release`:

    python3 scripts/tune_frontier.py
"""

import json
import os
import subprocess
import sys

MIRROR = "target/release/mirror"
NOISE = ["--noise-theta", "1e-7", "--noise-vap", "0.01"]


def run(args, codes=(0, 1)):
    p = subprocess.run([MIRROR] + args, capture_output=True, text=True)
    if p.returncode not in codes:
        sys.exit(f"mirror {' '.join(args)}: exit {p.returncode}: {p.stderr}")
    try:
        return json.loads(p.stdout)
    except json.JSONDecodeError:
        sys.exit(f"mirror {' '.join(args)} printed no JSON (exit {p.returncode}): {p.stderr}")


def g(v, fmt=".2g"):
    return "–" if v is None else format(v, fmt)


def knobs(c):
    k = c["knobs"]
    if "bandwidth_hz" in k:
        s = f"bandwidth {k['bandwidth_hz']:g} Hz"
    else:
        s = f"κ2 {k['kappa2']:g}, κ3 {k['kappa3']:g}, σ {k['sigma'][0]:g}/{k['sigma'][1]:g}"
    s += "; gains (" + ", ".join(f"{x:.3g}" for x in c["gains"]) + ")"
    if c["observer"]:
        s += f"; {c['observer']} at {c['observer_multiple']:g}× ({c['observer_bandwidth_hz']:.4g} Hz)"
    return s


def screening(d):
    print("| rate | law + observer | screened | tracked in the screening sample | fastest rate × T of those screened |")
    print("|---|---|---|---|---|")
    for r in d["frontier"]:
        groups = sorted({e["candidate"]["law"] + " + " + (e["candidate"]["observer"] or "none")
                         for e in r["evaluations"]})
        for grp in groups:
            ev = [e for e in r["evaluations"]
                  if e["candidate"]["law"] + " + " + (e["candidate"]["observer"] or "none") == grp]
            rt = [e["candidate"]["fastest_rate_per_s"] / r["sample_rate_hz"] for e in ev]
            tracked = sum(1 for e in ev if e["fraction_tracking_ok"] == 1 or not e["screened_out"])
            print(f"| {r['sample_rate_hz'] / 1e3:g} kHz | {grp} | {len(ev)} | {tracked} "
                  f"| {min(rt):.2g} … {max(rt):.2g} |")


def frontier(d):
    print("| rate | law + observer | tracking ok | ok | worst \\|z1\\|/κ1 | worst \\|θ − y_d\\| (rad) | peak \\|u\\| (V) | best candidate |")
    print("|---|---|---|---|---|---|---|---|")
    for r in d["frontier"]:
        for e in r["best_per_law"]:
            c = e["candidate"]
            mark = " ✓" if e["meets_requirement"] else ""
            screened = " (screening sample)" if e["screened_out"] else ""
            print(f"| {r['sample_rate_hz'] / 1e3:g} kHz | {c['law']} + {c['observer'] or 'none'} "
                  f"| {e['fraction_tracking_ok']:.2f}{mark} | {e['fraction_ok']:.2f} "
                  f"| {g(e['worst_max_z_over_kappa'][0])} | {g(e['worst_max_abs_error_rad'])} "
                  f"| {g(e['peak_u_v'], '.1f')} | {knobs(c)}{screened} |")
    ch = d["chosen"]
    if ch:
        print(f"\nChosen: {ch['sample_rate_hz'] / 1e3:g} kHz, {ch['evaluation']['candidate']['law']}, "
              f"{knobs(ch['evaluation']['candidate'])}.")
    else:
        print(f"\nNo design: {d['why_none']}")


def main():
    os.makedirs("out", exist_ok=True)
    print("### 1. `mirror tune --out out/tuned_rectangular.toml --plot out/tune_frontier.svg`\n")
    d = run(["tune", "--out", "out/tuned_rectangular.toml", "--plot", "out/tune_frontier.svg",
             "--json"])
    frontier(d)
    print(f"\n({d['candidates']} candidates, each screened at every rate it fits; the best 4 "
          "per law verified with 16 samples.)\n")
    screening(d)

    print("\n### 2. `mirror robust` on the written design\n")
    e = d["chosen"]["evaluation"]
    r = run(["robust", "out/tuned_rectangular.toml", "--samples", "16", "--seed", "1",
             "--require-ok", "0", "--json"] + NOISE)
    print("| run | tracking ok | ok | worst max \\|z_i\\|/κ_i (z1, z2, z3) |")
    print("|---|---|---|---|")
    print(f"| tune's chosen row | {e['fraction_tracking_ok']:.2f} | {e['fraction_ok']:.2f} "
          f"| {', '.join(g(v) for v in e['worst_max_z_over_kappa'])} |")
    print(f"| robust, same settings (rate from the spec) | {r['fraction_tracking_ok']:.2f} "
          f"| {r['fraction_ok']:.2f} | {', '.join(g(v) for v in r['worst_max_z_over_kappa'])} |")
    scenarios = [("fig6_scan_20ms", ["--scenario", "scan", "--period-ms", "20"]),
                 ("fig6_scan_5ms", ["--scenario", "scan", "--period-ms", "5"]),
                 ("fig7_setpoint_2p5deg", ["--setpoints-deg", "2.5,0"]),
                 ("fig7_setpoint_0p5deg", ["--setpoints-deg", "0.5,0"])]
    for name, args in scenarios:
        s = run(["robust", "out/tuned_rectangular.toml", "--samples", "16", "--k-tol", "0",
                 "--c0-tol", "0", "--sample-rate-hz", "1e6", "--require-ok", "0", "--json"]
                + NOISE + args)
        print(f"| {name}, 1 MHz, nominal plant, noise | {s['fraction_tracking_ok']:.2f} "
              f"| {s['fraction_ok']:.2f} | {', '.join(g(v) for v in s['worst_max_z_over_kappa'])} |")

    print("\n### 3. `mirror tune --observer none,high_gain` (ω measured, or a high-gain observer)\n")
    frontier(run(["tune", "--observer", "none,high_gain", "--json"]))

    print("\n### 4. `mirror tune --device parallel_plate --out out/tuned_parallel_plate.toml`\n")
    p = run(["tune", "--device", "parallel_plate", "--out", "out/tuned_parallel_plate.toml",
             "--json"])
    frontier(p)

    print("\n### 5. `mirror tune --law flatness_feedback --observer none --bandwidths-hz 5000,10000,15000 --sample-rate-hz 2e5,1e5` (ω measured)\n")
    frontier(run(["tune", "--law", "flatness_feedback", "--observer", "none", "--bandwidths-hz",
                  "5000,10000,15000", "--sample-rate-hz", "2e5,1e5", "--max-z1", "1", "--json"]))


if __name__ == "__main__":
    main()
