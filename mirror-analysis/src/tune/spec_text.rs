//! The chosen design as TOML: the input spec's text with its `[controller]`, `[measurement]`
//! and `[observer]` tables replaced, every other line kept as written.

use mirror_codegen::spec::DeviceSpec;

use super::space::{Feedback, Knobs};

/// The tables `tune` writes (and removes from the input first).
const REPLACED: [&str; 3] = ["controller", "measurement", "observer"];

/// What goes into the written `[controller]`, `[measurement]` and `[observer]` tables.
#[derive(Clone, Debug, PartialEq)]
pub struct Tables {
    /// The law and its knobs.
    pub knobs: Knobs,
    /// κ1 (the spec's; κ2, κ3 from the knobs of the barrier law).
    pub kappa: [f64; 3],
    /// Barrier weights k (the spec's).
    pub k: [f64; 3],
    /// Full state or an observer.
    pub feedback: Feedback,
    /// The observer's bandwidth in Hz (with an observer).
    pub observer_bandwidth_hz: Option<f64>,
    /// `[controller] sample_rate_hz`, if declared.
    pub sample_rate_hz: Option<f64>,
    /// The sensors' noise σ on θ, ω and V_ap the design was verified with: `[measurement]`
    /// declares each one above 0, so that `mirror robust` adds it by default.
    pub noise: [f64; 3],
}

/// `[measurement]`'s noise keys, in the order of the plant states.
const NOISE_KEYS: [&str; 3] = ["noise_theta", "noise_omega", "noise_vap"];

/// A float as TOML that reads back to the same f64 (`{:?}` always has `.` or an exponent).
fn f(v: f64) -> String {
    format!("{v:?}")
}

fn arr(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| f(*x)).collect();
    format!("[{}]", parts.join(", "))
}

impl Tables {
    /// The tables as TOML text.
    pub fn to_toml(&self) -> String {
        let mut s = String::from(
            "[controller]\n# Written by `mirror tune`: the law, its knobs, the sample rate and the\n\
             # output feedback below are the tuned design; every other table is the input's.\n",
        );
        s.push_str(&format!("law = \"{}\"\n", self.knobs.law()));
        match &self.knobs {
            Knobs::Barrier { kappa23, sigma } => {
                s.push_str(&format!(
                    "kappa = {}\n",
                    arr(&[self.kappa[0], kappa23[0], kappa23[1]])
                ));
                s.push_str(&format!("k = {}\n", arr(&self.k)));
                s.push_str(&format!("sigma = {}\n", arr(sigma)));
            }
            Knobs::Flatness { bandwidth_hz } => {
                s.push_str(&format!("kappa = {}\n", arr(&self.kappa)));
                s.push_str(&format!("k = {}\n", arr(&self.k)));
                s.push_str(&format!("bandwidth_hz = {}\n", f(*bandwidth_hz)));
            }
        }
        if let Some(r) = self.sample_rate_hz {
            s.push_str(&format!("sample_rate_hz = {}\n", f(r)));
        }
        let observer = match self.feedback {
            Feedback::Observer { kind, .. } => Some(kind),
            Feedback::FullState => None,
        };
        if observer.is_some() || self.noise.iter().any(|n| *n > 0.0) {
            s.push_str("\n[measurement]\n");
            s.push_str(if observer.is_some() {
                "states = [\"theta\", \"vap\"]\n"
            } else {
                "states = [\"theta\", \"omega\", \"vap\"]\n"
            });
            for (key, n) in NOISE_KEYS.iter().zip(self.noise) {
                if n > 0.0 {
                    s.push_str(&format!("{key} = {}\n", f(n)));
                }
            }
        }
        if let Some(kind) = observer {
            s.push_str(&format!("\n[observer]\nkind = \"{}\"\n", kind.as_str()));
            if let Some(bw) = self.observer_bandwidth_hz {
                s.push_str(&format!("bandwidth_hz = {}\n", f(bw)));
            }
        }
        s
    }

    /// Whether `spec`'s controller, measurement and observer are these tables'.
    pub fn matches(&self, spec: &DeviceSpec) -> bool {
        let c = &spec.controller;
        let (kappa, sigma, bw) = match &self.knobs {
            Knobs::Barrier { kappa23, sigma } => {
                ([self.kappa[0], kappa23[0], kappa23[1]], Some(*sigma), None)
            }
            Knobs::Flatness { bandwidth_hz } => (self.kappa, None, Some(*bandwidth_hz)),
        };
        let observer_ok = match (self.feedback, &spec.observer) {
            (Feedback::FullState, None) => spec.measurement.states == [true; 3],
            (Feedback::Observer { kind, .. }, Some(o)) => {
                o.kind == kind
                    && o.bandwidth_hz == self.observer_bandwidth_hz
                    && spec.measurement.states == [true, false, true]
            }
            _ => false,
        };
        let noise: [Option<f64>; 3] =
            std::array::from_fn(|i| Some(self.noise[i]).filter(|n| *n > 0.0));
        c.law == self.knobs.law()
            && c.kappa == kappa
            && c.k == self.k
            && c.sigma == sigma
            && c.c.is_none()
            && c.bandwidth_hz == bw
            && c.sample_rate_hz == self.sample_rate_hz
            && observer_ok
            && spec.measurement.noise == noise
    }
}

/// The table a line opens (`[name]` → `name`, comments and spaces ignored), if it is a
/// header line.
fn header(line: &str) -> Option<String> {
    let t = line.trim_start();
    if !t.starts_with('[') {
        return None;
    }
    let t = t.split('#').next().unwrap_or("").trim();
    let inner = t.strip_prefix('[')?.strip_suffix(']')?;
    Some(inner.trim().trim_matches(['[', ']']).trim().to_string())
}

/// `source` with the `[controller]`, `[measurement]` and `[observer]` tables removed and
/// `tables` put where `[controller]` was (at the end if it had none). Comment and blank lines
/// just before the next table stay with that table.
pub fn replace_tables(source: &str, tables: &str) -> String {
    let lines: Vec<&str> = source.lines().collect();
    let mut keep = vec![true; lines.len()];
    let mut insert_at = None;
    let mut i = 0;
    while i < lines.len() {
        let Some(name) = header(lines[i]) else {
            i += 1;
            continue;
        };
        let mut end = i + 1;
        while end < lines.len() && header(lines[end]).is_none() {
            end += 1;
        }
        if REPLACED.contains(&name.as_str()) {
            // Leave the comments that introduce the next table.
            let mut cut = end;
            if end < lines.len() {
                while cut > i + 1 && {
                    let t = lines[cut - 1].trim();
                    t.is_empty() || t.starts_with('#')
                } {
                    cut -= 1;
                }
            }
            // ... and take the comments that introduce this one.
            let mut start = i;
            while start > 0 && keep[start - 1] && lines[start - 1].trim().starts_with('#') {
                start -= 1;
            }
            for k in keep.iter_mut().take(cut).skip(start) {
                *k = false;
            }
            if name == "controller" {
                insert_at = Some(start);
            }
        }
        i = end;
    }
    let mut out = String::new();
    let mut inserted = false;
    for (j, line) in lines.iter().enumerate() {
        if insert_at == Some(j) {
            out.push_str(tables);
            inserted = true;
        }
        // Runs of blank lines left by a removed table become one.
        if keep[j] && !(line.trim().is_empty() && (out.is_empty() || out.ends_with("\n\n"))) {
            out.push_str(line);
            out.push('\n');
        }
    }
    if !inserted {
        if !out.ends_with("\n\n") && !out.is_empty() {
            out.push('\n');
        }
        out.push_str(tables);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_are_replaced_and_the_rest_kept() {
        let src = "# top\n[device]\nname = \"x\"\n\n[controller]\nkappa = [1.0, 2.0, 3.0]\n\
                   c = [1.0, 2.0, 3.0]\n\n# the observer\n[observer]\nkind = \"high_gain\"\n\n\
                   # after\n[electrical]\nr = 1.0\n";
        let out = replace_tables(src, "[controller]\nlaw = \"x\"\n");
        assert_eq!(
            out,
            "# top\n[device]\nname = \"x\"\n\n[controller]\nlaw = \"x\"\n\n# after\n\
             [electrical]\nr = 1.0\n"
        );
        // Without a [controller] table, the tables go at the end.
        assert_eq!(replace_tables("a = 1\n", "[c]\n"), "a = 1\n\n[c]\n");
        assert_eq!(header("  [ observer ] # c"), Some("observer".into()));
        assert_eq!(header("kappa = [1]"), None);
    }
}
