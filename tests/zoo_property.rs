//! A zoo of devices written from their physics, not from the paper: six families of
//! torsional mirrors with γ in closed form, their parameters drawn (seeded) in the ranges
//! real electrostatic micro-mirrors have. The property: when `check` passes a device, the
//! paper's law holds every constraint it claims (the run completes, θ stays in range and
//! every |z_i| < κ_i) on the nominal plant, on a set-point move and on a scan.
//!
//! The default test runs one device per family (the smoke set); `--ignored` runs 60
//! (`scripts/zoo.sh`). Every device's spec is written to the test's scratch folder, so a
//! failure can be rerun with `mirror check` and `mirror simulate`.
//!
//! Where the ranges come from: gaps of 2–30 µm and plates of 100 µm–2 mm are those of
//! surface- and bulk-micromachined torsional scanners; hinge stiffness follows from a
//! holding voltage of 60–250 V at θ_max, the range the drive electronics of such mirrors
//! give; resonances of 1–30 kHz, damping ratios of 0.02–0.5 (vacuum to squeeze-film in air);
//! the amplifier's R of 10 Ω–1 kΩ and Cp of 0.1–10 nF keep its time constant below the
//! mechanics'.

use std::fmt::Write as _;
use std::path::PathBuf;

use mirror::analysis::paper::Scenario;
use mirror::analysis::robust::{self, Rng, Settings};
use mirror_codegen::{derive, parse_spec};

/// Draws from the robustness study's seeded stream, one per device: each device is
/// reproducible on its own.
struct Draws(Rng);

impl Draws {
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.0.uniform()
    }

    /// Log-uniform in [lo, hi].
    fn log_range(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.0.uniform()).exp()
    }
}

/// The families of the zoo.
const FAMILIES: [&str; 6] = [
    "strip",
    "parallel_plate",
    "paper",
    "two_strips",
    "half_disk",
    "trapezoid",
];

/// One generated device: its spec text and its family.
struct Device {
    name: String,
    family: &'static str,
    text: String,
}

/// Device `index` of `family`: the geometry and γ of the family, the rest drawn.
fn device(family: &'static str, index: u64) -> Device {
    let mut r = Draws(Rng::new(
        0x200 + index * 7919 + FAMILIES.iter().position(|f| *f == family).unwrap() as u64,
    ));
    let um = 1e-6;
    let d = r.range(2.0, 30.0) * um;
    let l = r.range(100.0, 1000.0) * um;
    let w = r.range(100.0, 2000.0) * um;
    // (geometry lines, helpers, γ, C0, the largest lever arm, the mean lever arm)
    let (geometry, helpers, gamma, c0, reach, arm) = match family {
        "strip" => {
            let a = r.range(0.0, 0.5) * l;
            let b = a + r.range(0.3, 1.0) * (l - a);
            (
                format!("W = {w:e}\na = {a:e}\nb = {b:e}\nd = {d:e}\neps = 8.85e-12\n"),
                String::new(),
                "d / ((b - a) * sin(theta)) * ln((d - a * sin(theta)) / (d - b * sin(theta)))"
                    .to_string(),
                "eps * W * (b - a) / d".to_string(),
                b,
                0.5 * (a + b),
            )
        }
        "parallel_plate" => (
            format!("W = {w:e}\nL = {l:e}\nd = {d:e}\neps = 8.85e-12\n"),
            String::new(),
            "d / (L * sin(theta)) * ln(d / (d - L * sin(theta)))".to_string(),
            "eps * W * L / d".to_string(),
            l,
            0.5 * l,
        ),
        "paper" => {
            let gap = r.range(0.05, 0.3) * l;
            (
                format!("W = {w:e}\nL = {l:e}\nl = {gap:e}\nd = {d:e}\neps = 8.85e-12\n"),
                String::new(),
                "d / (L * sin(theta)) * ln((d - 0.5 * l * tan(theta)) / (d - L * sin(theta)))"
                    .to_string(),
                "eps * W * L / d".to_string(),
                l,
                0.5 * l,
            )
        }
        "two_strips" => {
            let a1 = r.range(0.0, 0.2) * l;
            let b1 = a1 + r.range(0.2, 0.4) * l;
            let a2 = b1 + r.range(0.05, 0.1) * l;
            let b2 = a2 + r.range(0.2, 1.0) * (l - a2);
            let d2 = d * r.range(1.1, 2.0);
            (
                format!(
                    "W = {w:e}\na1 = {a1:e}\nb1 = {b1:e}\nd1 = {d:e}\na2 = {a2:e}\nb2 = {b2:e}\nd2 = {d2:e}\neps = 8.85e-12\n"
                ),
                "s = \"sin(theta)\"\ncflat = \"eps * W * ((b1 - a1) / d1 + (b2 - a2) / d2)\"\n".to_string(),
                "eps * W / s * (ln((d1 - a1 * s) / (d1 - b1 * s)) + ln((d2 - a2 * s) / (d2 - b2 * s))) / cflat"
                    .to_string(),
                "cflat".to_string(),
                b1.max(b2 * d / d2),
                0.5 * (a2 + b2),
            )
        }
        "half_disk" => {
            let a = 0.5 * l;
            (
                format!("a = {a:e}\nd = {d:e}\neps = 8.85e-12\n"),
                "kk = \"a * sin(theta) / d\"\n".to_string(),
                "4 / pi * (1 / kk + pi / (2 * kk * kk) - sqrt(1 - kk * kk) * (pi - 2 * atan(sqrt((1 - kk) / (1 + kk)))) / (kk * kk))"
                    .to_string(),
                "eps * pi * a * a / (2 * d)".to_string(),
                a,
                0.42 * a,
            )
        }
        _ => {
            // A trapezoidal electrode from a to b, w0 wide at a and w1 at b:
            // C = ε[(p + q d/s)/s·ln((d − a s)/(d − b s)) − q (b − a)/s], p = w0 − q a.
            let a = r.range(0.0, 0.3) * l;
            let b = a + r.range(0.4, 1.0) * (l - a);
            let w1 = w * r.range(0.2, 0.8);
            (
                format!("w0 = {w:e}\nw1 = {w1:e}\na = {a:e}\nb = {b:e}\nd = {d:e}\neps = 8.85e-12\n"),
                "s = \"sin(theta)\"\nq = \"(w1 - w0) / (b - a)\"\np = \"w0 - q * a\"\ncflat = \"eps * 0.5 * (w0 + w1) * (b - a) / d\"\n"
                    .to_string(),
                "eps * ((p + q * d / s) / s * ln((d - a * s) / (d - b * s)) - q * (b - a) / s) / cflat"
                    .to_string(),
                "cflat".to_string(),
                b,
                0.5 * (a + b),
            )
        }
    };
    // The range: up to 40–70 % of the touch angle, a little below 0 for the bias electrode.
    let touch = (d / reach).asin();
    let theta_max = touch * r.range(0.4, 0.7);
    let theta_min = -theta_max * r.range(0.02, 0.1);
    // k from a holding voltage at θ_max (first-order torque C0·(mean arm/d)·V²/2).
    let eps = 8.85e-12;
    let c0_est = match family {
        "half_disk" => eps * std::f64::consts::PI * (0.5 * l).powi(2) / (2.0 * d),
        _ => eps * w * (0.5 * l) / d,
    };
    let v_hold = r.range(60.0, 250.0);
    let k = c0_est * (arm / d) * v_hold * v_hold / (2.0 * theta_max);
    let omega_n = std::f64::consts::TAU * r.log_range(1e3, 3e4);
    let zeta = r.log_range(0.02, 0.5);
    let rr = r.log_range(10.0, 1e3);
    let cp = r.log_range(1e-10, 1e-8);
    let v_bias = v_hold * r.range(0.4, 0.8);
    let kappa1 = 0.07 * theta_max;
    let name = format!("zoo_{family}_{index}");
    let mut text = String::new();
    let _ = write!(
        text,
        "[device]\nname = \"{name}\"\ndescription = \"zoo device {index} of family {family}\"\n\n\
         [geometry]\n{geometry}\n"
    );
    if !helpers.is_empty() {
        let _ = write!(text, "[helpers]\n{helpers}\n");
    }
    let _ = write!(
        text,
        "[capacitance]\ngamma = \"{gamma}\"\nc0 = \"{c0}\"\n\n\
         [mechanics]\nk = {k:e}\nomega_n = {omega_n:e}\nzeta = {zeta:e}\n\n\
         [electrical]\nr = {rr:e}\ncp = {cp:e}\n\n\
         [operation]\nv_bias = {v_bias:e}\ntheta_min = {theta_min:e}\ntheta_max = {theta_max:e}\n\n\
         [controller]\nkappa = [{kappa1:e}, 1.0, 25.0]\nk = [1.0, 1.0, 1.0]\nsigma = [0.5, 0.5]\n"
    );
    Device { name, family, text }
}

/// What happened to one device: refused by `check` (why), or the paper's law's verdict on
/// the two scenarios.
enum Outcome {
    Refused(String),
    Held,
    Broke(String),
}

fn judge(dev: &Device) -> Outcome {
    let spec =
        parse_spec(&dev.text).unwrap_or_else(|e| panic!("{}: {e:?}\n{}", dev.name, dev.text));
    let design = match derive(&spec) {
        Ok(d) => d,
        Err(es) => return Outcome::Refused(format!("{}: {}", es[0].key, es[0].message)),
    };
    if let Some(e) = design.failure_errors().first() {
        return Outcome::Refused(format!("{}: {}", e.key, e.message));
    }
    let p = &design.params;
    let amp = 0.9 * p.theta_max;
    let scenarios = [
        Scenario::setpoints_from("setpoint", 0.0, &[amp, 0.0], 1e-3, 0.5e-3).expect("set-points"),
        Scenario::scan("scan", amp, 5e-3, 1.0),
    ];
    for sc in scenarios {
        let mut s = Settings::new(sc.clone(), 1);
        s.corners = false;
        s.threads = 1;
        let r = robust::run(&design, &s, &|_, _| {}).expect("the study runs");
        let c = &r.center;
        if !c.ok {
            return Outcome::Broke(format!(
                "{}: {} ({}), max |z_i|/κ_i {:?}, violated {:?}",
                sc.name,
                c.stop_reason,
                c.error.clone().unwrap_or_default(),
                c.max_z_over_kappa,
                c.violated
            ));
        }
    }
    Outcome::Held
}

/// Judges `per_family` devices of each family; panics on a device that `check` passed and
/// the law broke, and when fewer than half the devices pass `check`.
fn zoo(per_family: u64) {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("zoo");
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let (mut held, mut refused, mut broke) = (0, Vec::new(), Vec::new());
    for family in FAMILIES {
        for i in 0..per_family {
            let dev = device(family, i);
            let path = dir.join(format!("{}.toml", dev.name));
            std::fs::write(&path, &dev.text).expect("write the spec");
            match judge(&dev) {
                Outcome::Held => held += 1,
                Outcome::Refused(why) => {
                    refused.push(format!("{} ({}): {why}", path.display(), dev.family))
                }
                Outcome::Broke(why) => broke.push(format!("{}: {why}", path.display())),
            }
        }
    }
    let total = FAMILIES.len() as u64 * per_family;
    println!(
        "{held} of {total} devices held every constraint; {} refused by check:",
        refused.len()
    );
    for r in &refused {
        println!("  {r}");
    }
    assert!(
        broke.is_empty(),
        "check passed, the law broke a constraint it claims:\n{}",
        broke.join("\n")
    );
    assert!(
        2 * held >= total as usize,
        "only {held} of {total} devices passed check:\n{}",
        refused.join("\n")
    );
}

#[test]
fn one_device_per_family_holds_what_the_paper_law_claims() {
    zoo(1);
}

#[test]
#[ignore = "60 devices, about a minute in release: scripts/zoo.sh"]
fn sixty_devices_hold_what_the_paper_law_claims() {
    zoo(10);
}
