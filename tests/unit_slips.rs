//! Unit slips on devices written from their physics: every single key written in another
//! unit (a length in µm or mm, ε in pF/m, k in µN·m/rad or mN·m/rad, Cp in nF or pF, R in
//! kΩ or MΩ), and every length in µm at once, on five devices (three built-ins, the
//! half-disk mirror and the two-strip mirror, whose γ carries ε inside). Each slip must be
//! refused at the slipped key, with the unit it was probably written in, or, where the
//! slipped device is still physically plausible, warned about at that key.

use mirror::codegen::{derive, parse_spec, DesignError};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The five devices.
const DEVICES: [&str; 5] = [
    "geometries/rectangular.toml",
    "geometries/parallel_plate.toml",
    "geometries/partial_electrode.toml",
    "tests/data/zoo/half_disk.toml",
    "tests/data/zoo/two_strips.toml",
];

/// What the design pipeline says about a spec: its first error, or its warnings.
enum Verdict {
    Refused(DesignError),
    Warned(Vec<DesignError>),
}

fn verdict(text: &str) -> Verdict {
    let spec = parse_spec(text).unwrap_or_else(|e| panic!("a slipped spec parses: {e:?}"));
    match derive(&spec) {
        Err(es) => Verdict::Refused(es[0].clone()),
        Ok(d) => match d.failure_errors().into_iter().next() {
            Some(e) => Verdict::Refused(e),
            None => Verdict::Warned(d.warnings()),
        },
    }
}

/// `text` with the value of `key` in `[table]` multiplied by `factor`.
fn slipped(text: &str, table: &str, key: &str, factor: f64) -> String {
    let mut current = String::new();
    let mut done = false;
    let mut out = String::new();
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            current = t.trim_matches(|c| c == '[' || c == ']').to_string();
        }
        let mut line = line.to_string();
        if !done && current == table {
            if let Some((k, rest)) = line.split_once('=') {
                let value = rest.split('#').next().unwrap_or("").trim();
                if k.trim() == key {
                    if let Ok(x) = value.parse::<f64>() {
                        line = format!("{key} = {:e}", x * factor);
                        done = true;
                    }
                }
            }
        }
        out.push_str(&line);
        out.push('\n');
    }
    assert!(done, "no numeric `{key}` in [{table}]");
    out
}

/// The slips of one device: (table, key, factor, the unit the message must name).
fn slips(text: &str) -> Vec<(&'static str, String, f64, &'static str)> {
    let spec = parse_spec(text).expect("the device parses");
    let mut v = Vec::new();
    for p in &spec.geometry {
        if p.name.starts_with("eps") {
            v.push(("geometry", p.name.clone(), 1e12, "pF/m"));
        } else {
            v.push(("geometry", p.name.clone(), 1e6, "µm"));
            v.push(("geometry", p.name.clone(), 1e3, "mm"));
        }
    }
    v.push(("mechanics", "k".into(), 1e6, "µN·m/rad"));
    v.push(("mechanics", "k".into(), 1e3, "mN·m/rad"));
    v.push(("electrical", "cp".into(), 1e9, "nF"));
    v.push(("electrical", "cp".into(), 1e12, "pF"));
    v.push(("electrical", "r".into(), 1e-3, "kΩ"));
    v.push(("electrical", "r".into(), 1e-6, "MΩ"));
    v
}

#[test]
fn every_single_key_slip_is_refused_or_warned_at_its_key() {
    let mut wrong = Vec::new();
    let mut counts = [0usize; 2];
    for dev in DEVICES {
        let text = std::fs::read_to_string(format!("{ROOT}/{dev}")).expect("device file");
        assert!(
            matches!(verdict(&text), Verdict::Warned(ref w) if w.is_empty()),
            "{dev} must pass without a warning"
        );
        for (table, key, factor, unit) in slips(&text) {
            let full = format!("{table}.{key}");
            let case = format!("{dev}: {full} × {factor:e}");
            match verdict(&slipped(&text, table, &key, factor)) {
                // k past 0.1 N·m/rad is refused on its own value, before any physics.
                Verdict::Refused(e) if e.key == full => {
                    counts[0] += 1;
                    if !(e.message.contains(unit) || full == "mechanics.k" && factor == 1e6) {
                        wrong.push(format!(
                            "{case}: refused without the unit {unit}: {}",
                            e.message
                        ));
                    }
                }
                Verdict::Refused(e) => {
                    wrong.push(format!("{case}: refused at `{}`: {}", e.key, e.message));
                }
                Verdict::Warned(ws) => match ws.iter().find(|w| w.key == full) {
                    Some(w) if w.message.contains(unit) => counts[1] += 1,
                    Some(w) => {
                        wrong.push(format!("{case}: warned without the unit: {}", w.message))
                    }
                    None => wrong.push(format!(
                        "{case}: passed; warnings: {:?}",
                        ws.iter().map(|w| &w.key).collect::<Vec<_>>()
                    )),
                },
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "{} slips misjudged:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
    // Most slips make the device impossible. The kΩ and MΩ slips of R (10), and a plate
    // width in mm on the partial-electrode and two-strip mirrors (2), leave it plausible
    // and are warnings (docs/devices.md lists them).
    assert_eq!(counts, [63, 12], "[refused, warned]");
}

#[test]
fn every_length_in_micrometres_is_refused_naming_the_lengths() {
    for dev in DEVICES {
        let text = std::fs::read_to_string(format!("{ROOT}/{dev}")).expect("device file");
        let spec = parse_spec(&text).expect("parses");
        let lengths: Vec<String> = spec
            .geometry
            .iter()
            .filter(|p| !p.name.starts_with("eps"))
            .map(|p| p.name.clone())
            .collect();
        let mut t = text.clone();
        for l in &lengths {
            t = slipped(&t, "geometry", l, 1e6);
        }
        let Verdict::Refused(e) = verdict(&t) else {
            panic!("{dev} with every length in µm passed");
        };
        assert_eq!(
            e.key,
            format!("geometry.{}", lengths[0]),
            "{dev}: {}",
            e.message
        );
        assert!(
            e.message.contains(&format!(
                "every length of [geometry] ({}) reads as µm",
                lengths.join(", ")
            )),
            "{dev}: {}",
            e.message
        );
    }
}
