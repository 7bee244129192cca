#!/usr/bin/env python3
"""Peer comparison of mirror's compiled control law u with CasADi's generated C.

Builds the rectangular mirror's backstepping-barrier law (paper (11), (15) with paper-corrections §6,
(21), alpha2-dot as the total time derivative along the plant (7b) and the reference,
paper-corrections §7) symbolically in CasADi, generates C with casadi.CodeGenerator, compiles it with
gcc -O3 and times it with a C harness over a table of varied states. In the same session
it compiles mirror's generated controller (from `mirror generate`) and the CSE-free law
(`mirror bench --emit-naive`) into a Rust harness with rustc -C opt-level=3 over the same
table: both sides in one run, on the same states, their timings interleaved round by round.
Counts instructions per call with valgrind --tool=callgrind (deterministic) and the
transcendental calls per evaluation (CasADi: the libm calls in its straight-line C; mirror:
`mirror check --json`'s op counts). Prints the results as JSON on stderr, and docs/performance.md's
`casadi` block (scripts/templates/casadi.md filled) with --markdown, or rewrites that block
in place with --update-readme docs/performance.md.

Not part of CI. Needs: pip install casadi; gcc; rustc; valgrind (for the instruction
columns); a release build of mirror.
Usage: python3 scripts/bench_casadi.py [--mirror target/release/mirror] [--out FILE.json]
       [--markdown] [--update-readme docs/performance.md]
"""

import argparse
import json
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time

import casadi as ca

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_markdown  # noqa: E402

# Table 1 and section 4.
D, L, LSEP, W, EPS = 12e-6, 230e-6, 40e-6, 500e-6, 8.85e-12
K, WN, ZETA, R, CP, VB = 3.9e-6, 26500.0, 0.2, 100.0, 3e-7, 200.0
J = K / WN**2
B = 2 * ZETA * WN * J
C0 = EPS * W * L / D
N_STATES = 1024
PASSES = 201
ROUNDS = 3
TEMPLATE = "scripts/templates/casadi.md"
LIBM = re.compile(r"\b(sin|cos|tan|asin|acos|atan|atan2|sinh|cosh|tanh|exp|expm1|log|log1p|log10|"
                  r"sqrt|cbrt|pow|erf|fabs)\s*\(")

C_HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "law.h"

static double now_ns(void) {
  struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec * 1e9 + t.tv_nsec;
}
static int cmp(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y);
}
static casadi_real w[4096];
static casadi_int iw[64];
/* One evaluation: 7 inputs, 5 outputs (u, z1, z2, z3, alpha2). */
__attribute__((noinline)) double eval_casadi(const double *s, double *o) {
  const casadi_real *arg[7] = {s, s + 1, s + 2, s + 3, s + 4, s + 5, s + 6};
  casadi_real *res[5] = {o, o + 1, o + 2, o + 3, o + 4};
  law(arg, res, iw, w, 0);
  return o[0] + o[1] + o[2] + o[3] + o[4];
}
int main(int argc, char **argv) {
  if (argc < 4) return 2;
  const char *mode = argv[1];
  FILE *f = fopen(argv[2], "r"); if (!f) return 2;
  int n = atoi(argv[3]);
  double *tab = malloc(sizeof(double) * 7 * n);
  for (int i = 0; i < 7 * n; i++) if (fscanf(f, "%lf", &tab[i]) != 1) return 3;
  fclose(f);
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  law_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  if (sz_w > 4096 || sz_iw > 64) return 4;
  double o[5];
  volatile double sink = 0;
  if (!strcmp(mode, "check")) {
    for (int i = 0; i < n; i++) { eval_casadi(tab + 7 * i, o); printf("%.17g\n", o[0]); }
    return 0;
  }
  if (!strcmp(mode, "count")) {
    for (int i = 0; i < n; i++) sink += eval_casadi(tab + 7 * i, o);
    return 0;
  }
  int passes = atoi(argv[4]);
  double *ns = malloc(sizeof(double) * passes);
  for (int p = -1; p < passes; p++) {
    double t0 = now_ns(), acc = 0;
    for (int i = 0; i < n; i++) acc += eval_casadi(tab + 7 * i, o);
    sink += acc;
    if (p >= 0) ns[p] = (now_ns() - t0) / n;
  }
  qsort(ns, passes, sizeof(double), cmp);
  printf("%.3f\n", ns[passes / 2]);
  return 0;
}
"""

RUST_HARNESS = r"""
#![allow(clippy::all, dead_code)]
include!("module.rs");
include!("naive.rs");
use std::hint::black_box;
use std::time::Instant;

#[inline(never)]
#[no_mangle]
pub fn eval_mirror(s: &[f64; 7]) -> f64 {
    let o = rectangular::controller(s[0], s[1], s[2], s[3], s[4], s[5], s[6]);
    o[0] + o[1] + o[2] + o[3] + o[4]
}
#[inline(never)]
#[no_mangle]
pub fn eval_naive(s: &[f64; 7]) -> f64 {
    let o = controller_naive(s[0], s[1], s[2], s[3], s[4], s[5], s[6]);
    o[0] + o[1] + o[2] + o[3] + o[4]
}
fn time(tab: &[[f64; 7]], passes: usize, f: impl Fn(&[f64; 7]) -> f64) -> f64 {
    let mut ns = Vec::new();
    for p in 0..=passes {
        let t0 = Instant::now();
        let mut acc = 0.0;
        for s in black_box(tab) { acc += f(black_box(s)); }
        black_box(acc);
        if p > 0 { ns.push(t0.elapsed().as_secs_f64() * 1e9 / tab.len() as f64); }
    }
    ns.sort_by(f64::total_cmp);
    ns[ns.len() / 2]
}
fn count(tab: &[[f64; 7]], f: impl Fn(&[f64; 7]) -> f64) {
    let mut sink = 0.0;
    for s in tab { sink += f(black_box(s)); }
    black_box(sink);
}
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let text = std::fs::read_to_string(&a[2]).unwrap();
    let v: Vec<f64> = text.split_whitespace().map(|x| x.parse().unwrap()).collect();
    let tab: Vec<[f64; 7]> = v.chunks(7).map(|c| [c[0], c[1], c[2], c[3], c[4], c[5], c[6]]).collect();
    let naive = a[3] == "naive";
    match a[1].as_str() {
        "check" => {
            for s in &tab {
                let o = if naive {
                    controller_naive(s[0], s[1], s[2], s[3], s[4], s[5], s[6])
                } else {
                    rectangular::controller(s[0], s[1], s[2], s[3], s[4], s[5], s[6])
                };
                println!("{:e}", o[0]);
            }
        }
        "count" if naive => count(&tab, eval_naive),
        "count" => count(&tab, eval_mirror),
        _ => {
            let passes: usize = a[4].parse().unwrap();
            let t = if naive { time(&tab, passes, eval_naive) } else { time(&tab, passes, eval_mirror) };
            println!("{t:.3}");
        }
    }
}
"""


def run(cmd, **kw):
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if p.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{p.stderr[-3000:]}")
    return p.stdout


def gamma(t):
    """Eq. (30): d/(L sin t) ln((d - l/2 tan t)/(d - L sin t))."""
    return D / (L * ca.sin(t)) * ca.log((D - 0.5 * LSEP * ca.tan(t)) / (D - L * ca.sin(t)))


def build_law(c1, c2, c3):
    th, om, v, yd, yd1, yd2, yd3 = (ca.SX.sym(n) for n in
                                     ("theta", "omega", "vap", "yd", "yd1", "yd2", "yd3"))
    cep = C0 * gamma(th)
    cen = C0 * gamma(-th)  # paper-corrections §3
    dcep = ca.jacobian(cep, th)
    dcen = ca.jacobian(cen, th)
    # (1), (6), (7b): J w' = -b w - k th + 1/2 (C_ep' V^2 + C_en' V_B^2)
    domega = (-B * om - K * th + 0.5 * (dcep * v**2 + dcen * VB**2)) / J
    # Strict-feedback form (8b): w' = f + g v_ap, v_ap = V^2.
    f = (-B * om - K * th + 0.5 * dcen * VB**2) / J
    g = 0.5 * dcep / J
    z1 = th - yd
    a1 = -c1 * z1 + yd1  # (11)
    z2 = om - a1
    da1 = -c1 * (om - yd1) + yd2  # paper-corrections §7
    a2 = (-c2 * z2 + da1 - f) / g  # (15) with paper-corrections §6
    z3 = v**2 - a2
    # paper-corrections §7: total time derivative along (7b) and the reference.
    x = ca.vertcat(th, om, yd, yd1, yd2)
    xdot = ca.vertcat(om, domega, yd1, yd2, yd3)
    da2 = ca.mtimes(ca.jacobian(a2, x), xdot)
    # (21): 2 V V' = da2 - c3 z3 with V' = ((V_sp - V)/R - C_ep' w V)/(Cp + C_ep); u = V_sp - V_B.
    vsp = (da2 - c3 * z3) * (CP + cep) * R / (2 * v) + v + R * dcep * om * v
    u = vsp - VB
    ins = [th, om, v, yd, yd1, yd2, yd3]
    outs = [u, z1, z2, z3, a2]
    return ins, outs


def states(n, lo, hi, seed):
    rnd = random.Random(seed)
    out = []
    while len(out) < n:
        th = rnd.uniform(lo, hi)
        if abs(th) < 1e-3:  # CasADi's closed form is 0/0 at 0 and cancels badly near it
            continue
        om = rnd.uniform(-20, 20)
        out.append([th, om, rnd.uniform(110, 340), th + rnd.uniform(-0.5, 0.5) * 0.0035,
                    om + rnd.uniform(-0.5, 0.5), rnd.uniform(-3e4, 3e4), rnd.uniform(-4e7, 4e7)])
    return out


def version(text):
    """The first dotted version number in `text` (`gcc (Debian 12.2.0-14) 12.2.0` → 12.2.0)."""
    m = re.findall(r"\b\d+\.\d+(?:\.\d+)?\b", text)
    return m[-1] if m else text


def callgrind(cmd, fn, cwd):
    if not shutil.which("valgrind"):
        return None
    out = os.path.join(cwd, "cg.out")
    subprocess.run(["valgrind", "--tool=callgrind", f"--toggle-collect={fn}",
                    f"--callgrind-out-file={out}"] + cmd, check=True, capture_output=True, cwd=cwd)
    with open(out) as f:
        for line in f:
            if line.startswith("totals:") or line.startswith("summary:"):
                return int(line.split()[1])
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mirror", default="target/release/mirror")
    ap.add_argument("--out", default=None)
    ap.add_argument("--passes", type=int, default=PASSES)
    ap.add_argument("--rounds", type=int, default=ROUNDS)
    ap.add_argument("--markdown", action="store_true", help="print the performance page's block")
    ap.add_argument("--update-readme", metavar="docs/performance.md", help="rewrite the `casadi` block of docs/performance.md")
    args = ap.parse_args()
    mirror = os.path.abspath(args.mirror)
    load = bench_markdown.load_text()
    if args.update_readme:
        bench_markdown.check_block(args.update_readme, "casadi")

    chk = json.loads(run([mirror, "check", "--json"]))
    c1, c2, c3 = chk["gains"]["c1"], chk["gains"]["c2"], chk["gains"]["c3"]
    mirror_calls = chk["op_counts"]["controller"]["transcendental"]
    module = run([mirror, "generate"])
    rad = float(re.search(r"SERIES_RADIUS: f64 = ([0-9.e-]+)_f64", module).group(1))
    tmin = float(re.search(r"THETA_MIN: f64 = ([0-9.e-]+)_f64", module).group(1))
    tmax = float(re.search(r"THETA_MAX: f64 = ([0-9.e-]+)_f64", module).group(1))
    # Keep the free functions only (the Device impl needs the runtime crate).
    cut = module.index("    /// The device: plant")
    module = module[:cut] + "}\n"

    ins, outs = build_law(c1, c2, c3)
    res = {"gains": [c1, c2, c3]}
    work = tempfile.mkdtemp(prefix="mirror_casadi_")
    variants = {}
    for name, opts in (("plain", {}), ("cse", {"cse": True})):
        try:
            fn = ca.Function("law", ins, outs, opts)
        except Exception as e:  # older CasADi without the cse option
            print(f"casadi {name}: {e}", file=sys.stderr)
            continue
        d = os.path.join(work, name)
        os.makedirs(d)
        cg = ca.CodeGenerator("law.c", {"with_header": True})
        cg.add(fn)
        cg.generate(d + os.sep)
        with open(os.path.join(d, "harness.c"), "w") as f:
            f.write(C_HARNESS)
        with open(os.path.join(d, "law.c")) as f:
            body = f.read()
        # Calls in the function bodies (not in the prototypes of the header part).
        body = body[body.find("static void casadi_f0") if "static void casadi_f0" in body else 0:]
        calls = len(LIBM.findall(body))
        run(["gcc", "-O3", "-c", "law.c", "-o", "law.o"], cwd=d)
        run(["gcc", "-O3", "harness.c", "law.o", "-o", "harness", "-lm"], cwd=d)
        variants[name] = {"dir": d, "n_instructions": fn.n_instructions(), "n_nodes": fn.n_nodes(),
                          "calls": calls}

    rd = os.path.join(work, "rust")
    os.makedirs(rd)
    with open(os.path.join(rd, "module.rs"), "w") as f:
        f.write(module)
    run([mirror, "bench", "--repeats", "3", "--run-repeats", "1", "--max-terms", "1",
         "--no-paper-process", "--no-monte-carlo", "--emit-naive", os.path.join(rd, "naive.rs")])
    with open(os.path.join(rd, "h.rs"), "w") as f:
        f.write(RUST_HARNESS)
    run(["rustc", "--edition", "2021", "-C", "opt-level=3", "-C", "codegen-units=1", "h.rs",
         "-o", "harness"], cwd=rd)

    tables = {"closed_form": states(N_STATES, rad, tmax, 1), "mixed": states(N_STATES, tmin, tmax, 2)}
    for tname, tab in tables.items():
        path = os.path.join(work, f"{tname}.txt")
        with open(path, "w") as f:
            for s in tab:
                f.write(" ".join(repr(x) for x in s) + "\n")
        r = {}
        # Accuracy of CasADi's closed form against mirror's u on the same states.
        mu = [float(x) for x in run([os.path.join(rd, "harness"), "check", path, "cse"]).split()]
        for name, v in variants.items():
            cu = [float(x) for x in run([os.path.join(v["dir"], "harness"), "check", path,
                                         str(N_STATES)]).split()]
            r[f"casadi_{name}_max_rel_diff_u"] = max(abs(a - b) / max(abs(a), 1e-300)
                                                     for a, b in zip(mu, cu))
        # Interleave the timings so machine noise hits all of them alike.
        times = {}
        for k in range(args.rounds):
            print(f"{tname}: round {k + 1}/{args.rounds}", file=sys.stderr)
            for name, v in variants.items():
                t = float(run([os.path.join(v["dir"], "harness"), "time", path, str(N_STATES),
                               str(args.passes)]))
                times.setdefault(f"casadi_{name}_ns", []).append(t)
            for which in ("mirror", "naive"):
                t = float(run([os.path.join(rd, "harness"), "time", path, which,
                               str(args.passes)]))
                times.setdefault(f"rust_{which}_ns", []).append(t)
        for k, ts in times.items():
            r[k] = sorted(ts)[len(ts) // 2]
        # Instructions per call (callgrind, deterministic; includes libm and the call).
        for name, v in variants.items():
            ir = callgrind([os.path.join(v["dir"], "harness"), "count", path, str(N_STATES)],
                           "eval_casadi", v["dir"])
            r[f"casadi_{name}_instructions_per_call"] = ir / N_STATES if ir else None
        for which, fn in (("mirror", "eval_mirror"), ("naive", "eval_naive")):
            ir = callgrind([os.path.join(rd, "harness"), "count", path, which], fn, rd)
            r[f"rust_{which}_instructions_per_call"] = ir / N_STATES if ir else None
        res[tname] = r

    res["casadi"] = {k: {"n_instructions": v["n_instructions"], "n_nodes": v["n_nodes"],
                         "transcendental_calls": v["calls"]}
                     for k, v in variants.items()}
    res["mirror_transcendental_calls"] = mirror_calls
    res["casadi_version"] = ca.__version__
    res["gcc"] = run(["gcc", "--version"]).splitlines()[0]
    res["rustc"] = run(["rustc", "--version"]).strip()
    res["date_utc"] = time.strftime("%Y-%m-%d %H:%M", time.gmtime())
    res["cpu"] = f"{bench_markdown.cpu()}, {os.cpu_count()} logical CPUs{load}"
    best = min((k for k in variants), key=lambda k: res["closed_form"][f"casadi_{k}_ns"])
    cf, mx = res["closed_form"], res["mixed"]
    res["summary"] = {
        "best_casadi_variant": best,
        "closed_form_mirror_over_casadi_time": cf["rust_mirror_ns"] / cf[f"casadi_{best}_ns"],
        "mixed_mirror_over_casadi_time": mx["rust_mirror_ns"] / mx[f"casadi_{best}_ns"],
    }
    if cf.get("rust_mirror_instructions_per_call") and cf.get(f"casadi_{best}_instructions_per_call"):
        res["summary"]["closed_form_mirror_over_casadi_instructions"] = (
            cf["rust_mirror_instructions_per_call"] / cf[f"casadi_{best}_instructions_per_call"])
    text = json.dumps(res, indent=2)
    print(text, file=sys.stderr)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")

    def ns(t, k):
        return f"{res[t][k]:.1f}" if res[t].get(k) is not None else "–"

    def ir(t, k):
        v = res[t].get(k)
        return f"{v:.0f}" if v is not None else "–"

    fill = {
        "command": " ".join(["python3", "scripts/bench_casadi.py"] + sys.argv[1:]),
        "date": res["date_utc"],
        "cpu": res["cpu"],
        "casadi": ca.__version__,
        "gcc": version(res["gcc"]),
        "rustc": version(res["rustc"]),
        "n": N_STATES,
        "rounds": args.rounds,
        "passes": args.passes,
        "t_ratio": f"{res['summary']['closed_form_mirror_over_casadi_time']:.2f}",
        "i_ratio": f"{res['summary'].get('closed_form_mirror_over_casadi_instructions', float('nan')):.2f}",
        "mx_ratio": f"{res['summary']['mixed_mirror_over_casadi_time']:.2f}",
        "v06": bench_markdown.verdict(res["summary"]["closed_form_mirror_over_casadi_time"] <= 0.6),
        "v05": bench_markdown.verdict(res["summary"]["closed_form_mirror_over_casadi_time"] <= 0.5),
        "m_calls": mirror_calls,
        "v_calls": bench_markdown.verdict(mirror_calls == 3),
        "c_calls": variants[best]["calls"],
        "cf_diff": f"{cf[f'casadi_{best}_max_rel_diff_u']:.1e}",
        "mx_diff": f"{mx[f'casadi_{best}_max_rel_diff_u']:.1e}",
    }
    for key, who in (("m", "rust_mirror"), ("n", "rust_naive"), ("cc", "casadi_cse"),
                     ("cp", "casadi_plain")):
        for t, short in (("closed_form", "cf"), ("mixed", "mx")):
            fill[f"{key}_{short}"] = ns(t, f"{who}_ns")
            fill[f"{key}_{short}_ir"] = ir(t, f"{who}_instructions_per_call")
    block = bench_markdown.render(TEMPLATE, fill)
    if args.markdown:
        print(bench_markdown.with_markers("casadi", block))
    if args.update_readme:
        bench_markdown.update(args.update_readme, "casadi", block)
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
