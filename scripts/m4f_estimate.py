#!/usr/bin/env python3
"""Cycles per controller sample on a Cortex-M4F: an estimate from op counts, not a measurement.

Reads `mirror check --json` of a device (default: tests/no-std/rectangular_observer.toml, the
observer-based firmware case; `--device NAME` or a path for others) and prices the f32
program that firmware runs once per sample (`per sample` for a law with internal states:
the outputs and the fused RK4 step of x_c; `controller` for a static law) with these costs:

  * VDIV.F32: 14 cycles (ARM Cortex-M4 Technical Reference Manual, FPU instruction timing);
  * every other arithmetic op: 2 cycles (1 for VADD/VMUL/VSUB/VNEG, plus about one more
    for moving operands between registers and the stack; an assumption);
  * sincosf: 150 cycles, log1pf: 100 cycles (libm in software; assumptions, not measured).

Run from the repository root after `cargo build --release`:

    python3 scripts/m4f_estimate.py [DEVICE.toml | --device NAME]
"""

import json
import subprocess
import sys

MIRROR = "target/release/mirror"
DIV, OTHER = 14, 2
CALLS = {"sin_cos": 150, "ln_1p": 100, "sin": 100, "cos": 100, "tan": 150, "ln": 100,
         "exp": 100, "sqrt": 14}


def main():
    args = sys.argv[1:] or ["tests/no-std/rectangular_observer.toml"]
    p = subprocess.run([MIRROR, "check", "--json"] + args, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"mirror check {' '.join(args)} failed (exit {p.returncode}): {p.stderr}")
    ops = json.loads(p.stdout)["op_counts"]
    prog, name = (ops["controller_step"], "per sample") if ops.get("controller_step") else (
        ops["controller"], "controller")
    div = prog["div"]
    other = prog["arithmetic"] - div
    calls = sum(CALLS.get(k, 150) * v for k, v in prog["calls"].items())
    total = DIV * div + OTHER * other + calls
    print(f"{' '.join(args)}: `{name}` program: {prog['arithmetic']} arithmetic ({div} div), "
          f"calls {prog['calls']}")
    print(f"estimated cycles per sample: {DIV}·{div} + {OTHER}·{other} + {calls} (calls) = {total}")
    for mhz in (80, 168, 480):
        print(f"  at {mhz} MHz: {total / mhz:.1f} µs, at most {mhz * 1e3 / total:.0f} kHz")


if __name__ == "__main__":
    main()
