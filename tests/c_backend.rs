//! The C back end (`mirror generate --lang c`, `mirror_codegen::emit_c_module`): every
//! built-in device under every law it derives with, in double and float, compiled with gcc
//! at `-std=c99 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wdouble-promotion` and run on
//! random states over the range. Every output of every function is compared with mirror's
//! evaluator on the same inputs, and the paper's law's γ family, plant and controller with
//! the compiled Rust built-ins: double bit-identical; float finite wherever the evaluator
//! is, γ…γ‴ within the built-ins' f32 bounds, with no double math function in its object.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use mirror::codegen::spec::{builtin_devices, parse_spec};
use mirror::codegen::{c_functions, derive_for, emit_c_module, laws, Design, ModuleOptions};
use mirror::robust::Rng;
use mirror::symbolic::{c_literal, Evaluator, FloatTy, Program};

/// Random states per function.
const STATES: usize = 2000;

/// The f32 bounds of the built-ins' γ…γ‴ (`tests/no-std/tests/f32_accuracy.rs`), relative,
/// in units of 2⁻²⁴.
const F32_ULPS: [f64; 4] = [16.0, 128.0, 1024.0, 8192.0];

/// The f32 bound of a static law's u (`tests/no-std/tests/f32_accuracy.rs`): |u₃₂ − u| ≤
/// `LAW_C`·u₃₂·(|u| + S).
const LAW_C: f64 = 16.0;

const FLAGS: [&str; 8] = [
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Wpedantic",
    "-Werror",
    "-Wconversion",
    "-Wdouble-promotion",
    "-O2",
];

/// A uniform draw in [lo, hi) from the robustness study's seeded stream.
fn range(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.uniform()
}

/// One input vector for `program` of `design`: θ over the range, V_ap near its static
/// value, the reference near θ, the controller's states near their initial values.
fn inputs(design: &Design, program: &Program, rng: &mut Rng) -> Vec<f64> {
    let p = &design.params;
    let theta = range(rng, p.theta_min, p.theta_max);
    let mut st = Evaluator::new(&design.static_vap2);
    let v2 = st.eval_vec(&[theta])[0];
    let vap = if v2.is_finite() && v2 > 0.0 {
        v2.sqrt()
    } else {
        p.v_bias.max(1.0)
    };
    let states: BTreeMap<&str, f64> = design
        .controller_states
        .iter()
        .map(|s| (s.name.as_str(), s.initial))
        .collect();
    program
        .inputs
        .iter()
        .map(|name| match name.as_str() {
            "theta" => theta,
            "omega" => range(rng, -20.0, 20.0),
            "vap" => vap + range(rng, -5.0, 5.0),
            "vsp" => range(rng, 0.0, 400.0),
            "yd" => theta + range(rng, -0.5, 0.5) * p.kappa[0],
            "yd1" => range(rng, -7.0, 7.0),
            "yd2" => range(rng, -2e3, 2e3),
            "yd3" => range(rng, -7e5, 7e5),
            "dt" => 1e-5,
            other => {
                let x0 = states.get(other).copied().unwrap_or(0.0);
                let spread = if x0 == 0.0 { 1e-6 } else { 0.01 * x0.abs() };
                x0 + range(rng, -spread, spread)
            }
        })
        .collect()
}

/// The functions of the C module with their programs, in its order.
fn functions(design: &Design) -> Vec<(&'static str, &Program)> {
    c_functions(design, true)
}

/// Whether `compiler --version` runs.
fn have(compiler: &str) -> bool {
    Command::new(compiler)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Runs the C compiler `compiler` with `args` in `dir`, asserting that it succeeds.
fn cc(compiler: &str, args: &[&str], dir: &Path) {
    let o = Command::new(compiler)
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap_or_else(|e| panic!("{compiler} does not run: {e}"));
    assert!(
        o.status.success(),
        "{compiler} {args:?} in {} failed:\n{}",
        dir.display(),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Compiles the module and a harness that prints every output of every function on
/// `cases` (per function: its input vectors) as `%a`; returns the outputs.
fn run_c(design: &Design, float: FloatTy, cases: &[Vec<Vec<f64>>], dir: &Path) -> Vec<Vec<f64>> {
    let c = emit_c_module(design, float, true);
    let name = &design.spec.name;
    std::fs::write(dir.join(&c.header_name), &c.header).expect("write the header");
    std::fs::write(dir.join(format!("{name}.c")), &c.source).expect("write the source");
    let ty = if float == FloatTy::F64 {
        "double"
    } else {
        "float"
    };
    let mut h = format!("#include <stdio.h>\n#include \"{}\"\n\n", c.header_name);
    let fns = functions(design);
    for ((f, p), inputs) in fns.iter().zip(cases) {
        let _ = writeln!(
            h,
            "static const {ty} in_{f}[{}][{}] = {{",
            inputs.len(),
            p.inputs.len().max(1)
        );
        for row in inputs {
            let vals: Vec<String> = row.iter().map(|&x| c_literal(x, float)).collect();
            let _ = writeln!(h, "    {{ {} }},", vals.join(", "));
        }
        h.push_str("};\n");
    }
    h.push_str("\nint main(void)\n{\n    int i;\n");
    for ((f, p), inputs) in fns.iter().zip(cases) {
        let n = p.outputs.len();
        let args: Vec<String> = (0..p.inputs.len())
            .map(|k| format!("in_{f}[i][{k}]"))
            .collect();
        let _ = writeln!(
            h,
            "    for (i = 0; i < {}; i++) {{\n        {ty} out[{n}];\n        int k;\n        \
             {name}_{f}({}{}out);\n        for (k = 0; k < {n}; k++) printf(\"%a \", (double)out[k]);\n        \
             printf(\"\\n\");\n    }}",
            inputs.len(),
            args.join(", "),
            if args.is_empty() { "" } else { ", " }
        );
    }
    h.push_str("    return 0;\n}\n");
    std::fs::write(dir.join("harness.c"), h).expect("write the harness");
    let mut args: Vec<&str> = FLAGS.to_vec();
    let src = format!("{name}.c");
    args.extend(["-c", &src, "-o", "module.o"]);
    cc("gcc", &args, dir);
    // clang too, where it is installed: the same flags, the module alone.
    if have("clang") {
        let mut args: Vec<&str> = FLAGS.to_vec();
        args.extend(["-c", &src, "-o", "module_clang.o"]);
        cc("clang", &args, dir);
    }
    let mut args: Vec<&str> = FLAGS.to_vec();
    args.extend(["harness.c", "module.o", "-lm", "-o", "harness"]);
    cc("gcc", &args, dir);
    if float == FloatTy::F32 {
        let nm = Command::new("nm")
            .args(["-u", "module.o"])
            .current_dir(dir)
            .output();
        if let Ok(o) = nm {
            let syms = String::from_utf8_lossy(&o.stdout);
            for s in syms.split_whitespace().filter(|s| *s != "U") {
                assert!(
                    s.ends_with('f'),
                    "{name} (float) calls the double function {s}"
                );
            }
        }
    }
    let o = Command::new(dir.join("harness"))
        .output()
        .expect("the harness runs");
    assert!(o.status.success());
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| l.split_whitespace().map(parse_hex).collect())
        .collect()
}

/// The compiled Rust built-in's outputs of function `f` (the paper's law) at `x`, where the
/// built-in's traits expose them: the γ family, the plant and the controller.
fn compiled(dev: &str, f: &str, x: &[f64]) -> Option<Vec<f64>> {
    use mirror_runtime::{Controller, Plant};
    let b = mirror::builtin::get(dev)?;
    match f {
        "gamma_family" => Some((b.gamma_family)(x[0]).to_vec()),
        "plant_rhs" => Some(b.rhs(&[x[0], x[1], x[2]], x[3]).to_vec()),
        "controller" => {
            let o = b.control(&[x[0], x[1], x[2]], &[x[3], x[4], x[5], x[6]]);
            Some(vec![o.u, o.z[0], o.z[1], o.z[2], o.alpha2])
        }
        _ => None,
    }
}

/// Every built-in under every law that derives and passes its checks, in `float`.
fn designs(float: FloatTy) -> Vec<(&'static str, &'static str, Design)> {
    let mut v = Vec::new();
    for (dev, text) in builtin_devices() {
        for law in laws() {
            let mut spec = parse_spec(text).expect("built-in parses");
            spec.controller.law = law.name();
            let opts = ModuleOptions {
                float,
                ..ModuleOptions::default()
            };
            if let Ok(design) = derive_for(&spec, &opts) {
                if design.failure_errors().is_empty() {
                    v.push((*dev, law.name(), design));
                }
            }
        }
    }
    v
}

/// A `%a` hex float (`0x1.8p+1`, `-0x0p+0`, `inf`, `nan`).
fn parse_hex(s: &str) -> f64 {
    let (neg, t) = s.strip_prefix('-').map_or((false, s), |t| (true, t));
    let v = match t {
        "inf" => f64::INFINITY,
        "nan" => f64::NAN,
        _ => {
            let t = t.strip_prefix("0x").expect("hex float");
            let (m, e) = t.split_once('p').expect("exponent");
            let (int, frac) = m.split_once('.').unwrap_or((m, ""));
            let mut v = u64::from_str_radix(int, 16).expect("hex digits") as f64;
            let mut scale = 1.0 / 16.0;
            for c in frac.chars() {
                v += f64::from(c.to_digit(16).expect("hex digit")) * scale;
                scale /= 16.0;
            }
            v * 2f64.powi(e.parse::<i32>().expect("exponent"))
        }
    };
    if neg {
        -v
    } else {
        v
    }
}

/// Every built-in under every law it derives with, for `float`: the worst disagreement with
/// the evaluator in ulps of the output (per function), over `states` random states.
fn compare(float: FloatTy, states: usize) -> Vec<String> {
    let root = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("c_backend_{float:?}"));
    let mut report = Vec::new();
    for (dev, law, design) in designs(float) {
        let dir = root.join(format!("{dev}_{law}"));
        std::fs::create_dir_all(&dir).expect("scratch folder");
        let mut rng = Rng::new(0x5eed);
        let fns = functions(&design);
        let cases: Vec<Vec<Vec<f64>>> = fns
            .iter()
            .map(|(_, p)| (0..states).map(|_| inputs(&design, p, &mut rng)).collect())
            .collect();
        let got = run_c(&design, float, &cases, &dir);
        let mut line = 0;
        for ((f, p), inputs) in fns.iter().zip(&cases) {
            let mut ev = Evaluator::new(p);
            let mut worst = 0.0f64;
            let mut lost = 0usize;
            // γ…γ‴ per order, relative to the f64 value, in units of 2⁻²⁴ (float only).
            let mut family = [0.0f64; 4];
            // The paper's law's u against u₃₂·(|u| + S) (float only), S the law's
            // absolute condition number Σ|x_i ∂u/∂x_i| from its gradient program: the
            // bound the built-ins' f32 modules are held to (stated for that law).
            let mut law_c = 0.0f64;
            let gradient = (*f == "controller"
                && float == FloatTy::F32
                && law == "barrier_backstepping"
                && design.controller_states.is_empty()
                && design.measured == [true; 3])
                .then_some(design.derivatives.law.as_ref())
                .flatten();
            let mut grad_ev = gradient.map(Evaluator::new);
            for x in inputs {
                let x: Vec<f64> = match float {
                    FloatTy::F64 => x.clone(),
                    FloatTy::F32 => x.iter().map(|&v| f64::from(v as f32)).collect(),
                };
                let want = ev.eval_vec(&x);
                let c = &got[line];
                // The paper's law in double: the compiled Rust built-in too, bit for bit.
                if float == FloatTy::F64 && law == "barrier_backstepping" {
                    let rust = compiled(dev, f, &x);
                    if let Some(r) = rust {
                        for (k, (a, b)) in c.iter().zip(&r).enumerate() {
                            assert!(
                                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                                "{dev} {f}[{k}] at {x:?}: C {a:e}, Rust module {b:e}"
                            );
                        }
                    }
                }
                line += 1;
                assert_eq!(c.len(), want.len(), "{dev}/{} {f}", law);
                if let Some(ev) = grad_ev.as_mut() {
                    let g = ev.eval_vec(&x);
                    let cond: f64 = x.iter().zip(&g[1..]).map(|(xi, gi)| (xi * gi).abs()).sum();
                    let u32_ = 2f64.powi(-24);
                    let c_u = (c[0] - want[0]).abs() / (u32_ * (want[0].abs() + cond));
                    law_c = law_c.max(if c_u.is_nan() { f64::INFINITY } else { c_u });
                }
                if *f == "gamma_family" && float == FloatTy::F32 {
                    for m in 0..4 {
                        let rel = ((c[m] - want[m]) / want[m]).abs() / 2f64.powi(-24);
                        family[m] = family[m].max(if rel.is_nan() { f64::INFINITY } else { rel });
                    }
                }
                for (a, b) in c.iter().zip(&want) {
                    if a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()) {
                        continue;
                    }
                    if b.is_finite() && !a.is_finite() {
                        lost += 1;
                    }
                    let ulp = match float {
                        FloatTy::F64 => f64::EPSILON * b.abs().max(f64::MIN_POSITIVE),
                        FloatTy::F32 => f64::from(f32::EPSILON) * b.abs().max(1e-30),
                    };
                    worst = worst.max((a - b).abs() / ulp);
                }
            }
            if *f == "gamma_family" && float == FloatTy::F32 {
                for m in 0..4 {
                    assert!(
                        family[m] <= F32_ULPS[m],
                        "{dev}/{}: float γ^({m}) off by {:.0} × 2⁻²⁴ (bound {})",
                        law,
                        family[m],
                        F32_ULPS[m]
                    );
                }
            }
            assert!(
                law_c <= LAW_C,
                "{dev}/{}: float u off by {law_c:.2} × u₃₂·(|u| + S) (bound {LAW_C})",
                law
            );
            report.push((format!("{dev}/{}/{f}", law), worst, lost));
        }
    }
    assert!(report.len() >= 16, "too few functions compared: {report:?}");
    report
        .into_iter()
        .map(|(k, w, lost)| {
            if lost > 0 {
                format!("{k}: {w:.3e} ulp, {lost} outputs not finite where the evaluator's are")
            } else {
                format!("{k}: {w:.3e} ulp")
            }
        })
        .collect()
}

#[test]
fn double_c_is_bit_identical_to_the_evaluator() {
    let report = compare(FloatTy::F64, STATES);
    let off: Vec<&String> = report
        .iter()
        .filter(|l| !l.contains(": 0.000e0 ulp"))
        .collect();
    assert!(off.is_empty(), "not bit-identical:\n{}", report.join("\n"));
}

/// Float: clean under `-Wdouble-promotion -Werror`, no double math symbol in the object
/// (`run_c` checks both), finite wherever the double evaluator is, γ…γ‴ within the
/// built-ins' f32 bounds of the double value, and the paper's law's u within its f32 bound. The distance from the
/// double evaluator (printed with `--nocapture`) is f32 arithmetic on the same operations,
/// large in relative terms where an output is a difference of large terms (ω̇ of the plant).
#[test]
fn float_c_builds_without_double_and_stays_finite() {
    let report = compare(FloatTy::F32, STATES);
    println!("{}", report.join("\n"));
    let lost: Vec<&String> = report.iter().filter(|l| l.contains("not finite")).collect();
    assert!(
        lost.is_empty(),
        "{}",
        lost.iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>()
            .join("\n")
    );
}

/// `examples/c-firmware/main.c` (its Makefile's program) builds against the generated module
/// at the same flags and moves the simulated mirror to its target.
#[test]
fn the_c_firmware_example_builds_and_tracks() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("c_firmware_example");
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let (_, text) = builtin_devices()[0];
    let design = derive_for(
        &parse_spec(text).expect("parses"),
        &ModuleOptions::default(),
    )
    .expect("the built-in derives");
    let c = emit_c_module(&design, FloatTy::F64, true);
    std::fs::write(dir.join(&c.header_name), &c.header).expect("header");
    std::fs::write(dir.join("rectangular.c"), &c.source).expect("source");
    let main = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/c-firmware/main.c");
    let mut args: Vec<&str> = FLAGS.to_vec();
    args.extend(["-I.", main, "rectangular.c", "-lm", "-o", "firmware"]);
    cc("gcc", &args, &dir);
    let o = Command::new(dir.join("firmware")).output().expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
}

/// The generated C of the paper's device, as a reviewer reads it in a diff: the header
/// whole, and the source's controller.
#[test]
fn the_rectangular_c_module_snapshot() {
    let (_, text) = builtin_devices()[0];
    let design = derive_for(
        &parse_spec(text).expect("parses"),
        &ModuleOptions::default(),
    )
    .expect("the built-in derives");
    let c = emit_c_module(&design, FloatTy::F64, true);
    insta::assert_snapshot!("rectangular_c_header", c.header);
    let start = c
        .source
        .find("void rectangular_controller(")
        .expect("the controller");
    let start = c.source[..start].rfind("/*").expect("its comment");
    let end = start + c.source[start..].find("\n}\n").expect("its end") + 3;
    insta::assert_snapshot!("rectangular_c_controller", &c.source[start..end]);
}

/// The Builder writes the same C (`.lang(Lang::C)`): a header and a source per device.
#[test]
fn the_builder_writes_the_c_module() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("c_builder");
    let root = env!("CARGO_MANIFEST_DIR");
    let out = mirror::codegen::Builder::new()
        .device(format!("{root}/geometries/rectangular.toml"))
        .device(format!("{root}/geometries/parallel_plate.toml"))
        .lang(mirror::codegen::Lang::C)
        .cargo_directives(false)
        .out_dir(&dir)
        .compile()
        .expect("the Builder writes C");
    assert_eq!(out, dir);
    for (name, text) in builtin_devices().iter().take(2) {
        let design = derive_for(
            &parse_spec(text).expect("parses"),
            &ModuleOptions::default(),
        )
        .expect("derives");
        let c = emit_c_module(&design, FloatTy::F64, true);
        let read = |f: String| {
            std::fs::read_to_string(dir.join(&f)).unwrap_or_else(|e| panic!("{f}: {e}"))
        };
        assert_eq!(read(format!("{name}.h")), c.header);
        assert_eq!(read(format!("{name}.c")), c.source);
    }
}

/// The float C for a Cortex-M4F: every built-in under every law cross-compiles with
/// `arm-none-eabi-gcc -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard` at the same
/// `-Werror` flags, and the object calls no double-precision helper (`__aeabi_d*`) and no
/// double math function: everything runs on the single-precision FPU. Skipped (with a note)
/// when the cross compiler is missing, unless `MIRROR_REQUIRE_ARM_GCC` is set (`.ci/run`
/// sets it under CI after installing Debian's `gcc-arm-none-eabi`).
#[test]
fn float_c_builds_for_a_cortex_m4f_without_double() {
    if !have("arm-none-eabi-gcc") {
        assert!(
            std::env::var_os("MIRROR_REQUIRE_ARM_GCC").is_none(),
            "MIRROR_REQUIRE_ARM_GCC is set but arm-none-eabi-gcc is missing"
        );
        eprintln!("note: arm-none-eabi-gcc not found; the Cortex-M4F build of the C is skipped");
        return;
    }
    let root = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("c_cortex_m4f");
    let mut built = 0;
    for (dev, law, design) in designs(FloatTy::F32) {
        let dir = root.join(format!("{dev}_{law}"));
        std::fs::create_dir_all(&dir).expect("scratch folder");
        let c = emit_c_module(&design, FloatTy::F32, true);
        std::fs::write(dir.join(&c.header_name), &c.header).expect("header");
        std::fs::write(dir.join("module.c"), &c.source).expect("source");
        let mut args: Vec<&str> = FLAGS.to_vec();
        args.extend([
            "-mcpu=cortex-m4",
            "-mfpu=fpv4-sp-d16",
            "-mfloat-abi=hard",
            "-c",
            "module.c",
            "-o",
            "module.o",
        ]);
        cc("arm-none-eabi-gcc", &args, &dir);
        let nm = Command::new("arm-none-eabi-nm")
            .args(["-u", "module.o"])
            .current_dir(&dir)
            .output()
            .expect("arm-none-eabi-nm runs");
        let syms = String::from_utf8_lossy(&nm.stdout);
        for s in syms.split_whitespace().filter(|s| *s != "U") {
            assert!(
                !s.starts_with("__aeabi_d") && s.ends_with('f'),
                "{dev}/{} (float, Cortex-M4F) calls {s}: double precision on a single-precision FPU",
                law
            );
        }
        built += 1;
    }
    assert!(built >= 8, "only {built} modules built");
}

/// The double C on 10⁴ random states per function, every built-in and law: bit-identical
/// to the evaluator (`scripts/c_backend_full.sh`; the default run uses 2 000).
#[test]
#[ignore = "10⁴ states per function: scripts/c_backend_full.sh"]
fn double_c_is_bit_identical_on_ten_thousand_states() {
    let report = compare(FloatTy::F64, 10_000);
    let off: Vec<&String> = report
        .iter()
        .filter(|l| !l.contains(": 0.000e0 ulp"))
        .collect();
    assert!(off.is_empty(), "not bit-identical:\n{}", report.join("\n"));
}
