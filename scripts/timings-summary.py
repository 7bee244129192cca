#!/usr/bin/env python3
"""Summarises a `cargo build --timings` report (cargo-timing.html, as scripts/cold-timings.sh
keeps them): units compiled, their summed compile time, the slowest crates, and every crate
compiled more than once (another version, other features, or host and target builds).

    python3 scripts/timings-summary.py target/cold-reports/test-compile.html
"""
import collections
import json
import re
import sys


def main(path):
    html = open(path, encoding="utf-8").read()
    m = re.search(r"const UNIT_DATA = (\[.*?\]);\n", html, re.S)
    if not m:
        sys.exit(f"{path}: no UNIT_DATA (not a cargo --timings report?)")
    units = json.loads(m.group(1))
    # Library and proc-macro builds only: not build-script runs, not test executables.
    libs = [u for u in units if u["mode"] == "todo" and u["target"] == ""]
    total = sum(u["duration"] for u in units)
    print(f"{len(units)} units, {total:.0f} s of compile time summed over units")
    by_crate = collections.defaultdict(list)
    for u in units:
        by_crate[u["name"]].append(u)
    slow = sorted(by_crate.items(), key=lambda kv: -sum(u["duration"] for u in kv[1]))
    print("slowest crates (all their units):")
    for name, us in slow[:10]:
        print(f"  {name:20} {sum(u['duration'] for u in us):6.1f} s in {len(us)} units")
    builds = collections.defaultdict(list)
    for u in libs:
        builds[u["name"]].append(u)
    again = {n: us for n, us in builds.items() if len(us) > 1}
    print(f"library crates compiled more than once: {len(again)}")
    for name, us in sorted(again.items()):
        what = "; ".join(f"{u['version']} {','.join(u['features']) or '-'}" for u in us)
        print(f"  {name:20} x{len(us)} ({sum(u['duration'] for u in us):.1f} s): {what}")


if __name__ == "__main__":
    for p in sys.argv[1:]:
        main(p)
