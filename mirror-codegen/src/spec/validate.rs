//! The validator's core: the error collector, tables, bounds, and the generic readers of
//! numbers, arrays and expressions that the table readers (`tables.rs`) use.

use super::*;
// ---------------------------------------------------------------------------------------------
// Validation
// ---------------------------------------------------------------------------------------------

pub(super) struct Cx<'a> {
    pub(super) src: &'a str,
    pub(super) lines: LineIndex,
    pub(super) errors: Vec<SpecError>,
    /// Key paths an unknown key was suggested as ("did you mean"); their absence is not
    /// reported again.
    pub(super) suggested: Vec<String>,
    /// Where each key that was read is written (for later, design-level errors).
    pub(super) locations: BTreeMap<String, SourceLoc>,
}

/// A table being validated: its key path, the span to blame for missing keys, its entries.
pub(super) struct Tbl<'t> {
    pub(super) path: String,
    pub(super) span: Range<usize>,
    pub(super) entries: &'t [(Key, Node)],
}

impl<'t> Tbl<'t> {
    pub(super) fn get(&self, name: &str) -> Option<&'t (Key, Node)> {
        self.entries.iter().find(|(k, _)| k.name == name)
    }
    pub(super) fn key_path(&self, name: &str) -> String {
        if self.path.is_empty() {
            name.to_owned()
        } else {
            format!("{}.{}", self.path, name)
        }
    }
    pub(super) fn display(&self) -> String {
        if self.path.is_empty() {
            "the document root".to_owned()
        } else {
            format!("[{}]", self.path)
        }
    }
}

#[derive(Clone, Copy)]
pub(super) enum Bound {
    /// > 0
    Positive,
    /// ≥ 0
    NonNegative,
    /// in (0, 1)
    Open01,
    /// any finite value
    Any,
}

/// The tables of a spec, in the order the schema reads them.
pub const ROOT_KEYS: &[&str] = &[
    "device",
    "geometry",
    "helpers",
    "capacitance",
    "mechanics",
    "electrical",
    "operation",
    "controller",
    "electrode",
    "measurement",
    "observer",
    "uncertainty",
];
/// The keys of `[device]`.
pub const DEVICE_KEYS: &[&str] = &["name", "description"];
/// The keys of `[capacitance]`.
pub const CAPACITANCE_KEYS: &[&str] = &["gamma", "c0", "normalize"];
pub(super) const MECHANICS_KEYS: &[&str] = &["k", "omega_n", "j", "zeta", "b"];
pub(super) const ELECTRICAL_KEYS: &[&str] = &["r", "cp"];
pub(super) const OPERATION_KEYS: &[&str] = &[
    "v_bias",
    "theta_min",
    "theta_max",
    "theta_min_deg",
    "theta_max_deg",
];
pub(super) const MEASUREMENT_KEYS: &[&str] = &["states", "noise_theta", "noise_omega", "noise_vap"];
pub(super) const OBSERVER_KEYS: &[&str] = &["kind", "bandwidth_hz"];
pub(super) const CONTROLLER_KEYS: &[&str] = &[
    "law",
    "kappa",
    "k",
    "sigma",
    "c",
    "bandwidth_hz",
    "adaptation",
    "sample_rate_hz",
];

pub(super) fn node_span(k: &Key, n: &Node) -> Range<usize> {
    n.span.clone().or_else(|| k.span.clone()).unwrap_or(0..0)
}

pub(super) fn key_span(k: &Key, n: &Node) -> Range<usize> {
    k.span.clone().or_else(|| n.span.clone()).unwrap_or(0..0)
}

impl<'a> Cx<'a> {
    pub(super) fn err(&mut self, key: &str, span: Range<usize>, message: String) {
        let loc = self.lines.loc(self.src, span.start);
        self.errors.push(SpecError {
            key: key.to_owned(),
            message,
            line: loc.line,
            column: loc.column,
            span,
        });
    }

    pub(super) fn finish_err(mut self) -> Vec<SpecError> {
        self.errors.sort_by_key(|e| (e.span.start, e.span.end));
        self.errors
    }

    pub(super) fn toml_error(&mut self, e: &toml::de::Error) {
        let mut span = e.span().unwrap_or(0..0);
        let msg = e
            .message()
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect::<Vec<_>>()
            .join("; ");
        if msg == "duplicate key" {
            // toml points at the second one without naming it: name it and its table.
            let key = duplicate_key_at(self.src, &span).unwrap_or_default();
            let named = match key.rsplit_once('.') {
                Some((table, k)) => format!("duplicate key `{k}` in table `{table}`"),
                None if !key.is_empty() => format!("duplicate key `{key}`"),
                None => msg,
            };
            self.err(
                &key,
                span,
                format!("{named} (each key may appear only once)"),
            );
            return;
        }
        let bytes = self.src.as_bytes();
        let message = if msg.starts_with("carriage return") {
            // toml points just past a lone CR; point at the CR itself.
            if bytes.get(span.start) != Some(&b'\r')
                && span.start > 0
                && bytes.get(span.start - 1) == Some(&b'\r')
            {
                span = span.start - 1..span.start;
            }
            "TOML syntax error: carriage return (\\r) not followed by a newline; TOML lines \
             end in \\n or \\r\\n"
                .to_string()
        } else if msg.is_empty() {
            let c = self
                .src
                .get(span.start..)
                .and_then(|at| at.chars().next())
                .map_or("the end of the file".to_string(), |c| format!("{c:?}"));
            format!("TOML syntax error: unexpected {c}")
        } else {
            format!("TOML syntax error: {msg}")
        };
        self.err("", span, message);
    }

    pub(super) fn unknown_keys(&mut self, t: &Tbl<'_>, known: &[&str]) {
        for (k, n) in t.entries {
            if known.contains(&k.name.as_str()) {
                continue;
            }
            let hint = match did_you_mean(&k.name, known) {
                Some(s) => {
                    self.suggested.push(t.key_path(s));
                    format!("did you mean `{s}`?")
                }
                None => format!(
                    "known keys: {}",
                    known
                        .iter()
                        .map(|s| format!("`{s}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            };
            let what = if t.path.is_empty() { "table" } else { "key" };
            self.err(
                &t.key_path(&k.name),
                key_span(k, n),
                format!("unknown {what} `{}` in {}; {hint}", k.name, t.display()),
            );
        }
    }

    /// A sub-table of `t`; reports a missing required table or a wrong type.
    pub(super) fn table<'t>(&mut self, t: &Tbl<'t>, name: &str, required: bool) -> Option<Tbl<'t>> {
        let path = t.key_path(name);
        match t.get(name) {
            None => {
                if required && !self.suggested.contains(&path) {
                    self.err(
                        &path,
                        t.span.clone(),
                        format!("missing table [{path}]; add a `[{path}]` section"),
                    );
                }
                None
            }
            Some((
                k,
                Node {
                    value: Raw::Table(entries),
                    span,
                },
            )) => Some(Tbl {
                span: k.span.clone().or_else(|| span.clone()).unwrap_or(0..0),
                path,
                entries,
            }),
            Some((k, n)) => {
                self.err(
                    &path,
                    node_span(k, n),
                    format!(
                        "wrong type for `{path}`: expected a table, found {}",
                        n.value.kind()
                    ),
                );
                None
            }
        }
    }

    pub(super) fn missing(&mut self, t: &Tbl<'_>, name: &str, what: &str) {
        let path = t.key_path(name);
        if self.suggested.contains(&path) {
            return;
        }
        self.err(
            &path,
            t.span.clone(),
            format!("missing key `{name}` ({what}) in {}", t.display()),
        );
    }

    pub(super) fn wrong_type(
        &mut self,
        path: &str,
        span: Range<usize>,
        expected: &str,
        found: &Raw,
    ) {
        self.err(
            path,
            span,
            format!(
                "wrong type for `{path}`: expected {expected}, found {}",
                found.kind()
            ),
        );
    }

    /// Checks a number for finiteness, magnitude and `bound`.
    pub(super) fn check_number(
        &mut self,
        path: &str,
        span: Range<usize>,
        v: f64,
        bound: Bound,
    ) -> bool {
        if !v.is_finite() {
            self.err(
                path,
                span,
                format!("`{path}` must be a finite number, found {v}"),
            );
            return false;
        }
        if v.abs() > MAX_MAGNITUDE || (v != 0.0 && v.abs() < 1.0 / MAX_MAGNITUDE) {
            self.err(
                path,
                span,
                format!(
                    "`{path}` = {v:e} has an absurd magnitude (accepted: 1e-30 <= |value| <= 1e30, or 0); values are in SI units"
                ),
            );
            return false;
        }
        let (ok, want) = match bound {
            Bound::Positive => (v > 0.0, "must be > 0"),
            Bound::NonNegative => (v >= 0.0, "must be >= 0"),
            Bound::Open01 => (v > 0.0 && v < 1.0, "must lie strictly between 0 and 1"),
            Bound::Any => (true, ""),
        };
        if !ok {
            self.err(path, span, format!("`{path}` {want}, found {}", num(v)));
        }
        ok
    }

    /// Remembers where key `path` is written.
    pub(super) fn note(&mut self, path: &str, k: &Key, n: &Node) {
        let loc = self.lines.loc(self.src, key_span(k, n).start);
        self.locations.insert(path.to_string(), loc);
    }

    pub(super) fn as_number(&mut self, path: &str, k: &Key, n: &Node, bound: Bound) -> Option<f64> {
        self.note(path, k, n);
        let span = node_span(k, n);
        let v = match &n.value {
            Raw::Float(v) => *v,
            Raw::Int(i) => *i as f64,
            other => {
                let hint = if matches!(other, Raw::Str(_)) {
                    " (write the number without quotes)"
                } else {
                    ""
                };
                self.wrong_type(path, span.clone(), "a number", other);
                if !hint.is_empty() {
                    if let Some(e) = self.errors.last_mut() {
                        e.message.push_str(hint);
                    }
                }
                return None;
            }
        };
        self.check_number(path, span, v, bound).then_some(v)
    }

    pub(super) fn number(
        &mut self,
        t: &Tbl<'_>,
        name: &str,
        bound: Bound,
        what: &str,
    ) -> Option<f64> {
        match t.get(name) {
            None => {
                self.missing(t, name, what);
                None
            }
            Some((k, n)) => self.as_number(&t.key_path(name), k, n, bound),
        }
    }

    /// Exactly one of `a`, `b` must be present; returns which (false = a, true = b) and value.
    pub(super) fn one_of(
        &mut self,
        t: &Tbl<'_>,
        a: &str,
        b: &str,
        bound_a: Bound,
        bound_b: Bound,
        what: &str,
    ) -> Option<(bool, f64)> {
        match (t.get(a), t.get(b)) {
            (Some(_), Some((kb, nb))) => {
                self.err(
                    &t.key_path(b),
                    key_span(kb, nb),
                    format!("give either `{a}` or `{b}` in {}, not both", t.display()),
                );
                None
            }
            (None, None) => {
                if self.suggested.contains(&t.key_path(a))
                    || self.suggested.contains(&t.key_path(b))
                {
                    return None;
                }
                self.err(
                    &t.key_path(a),
                    t.span.clone(),
                    format!(
                        "missing {what} in {}: give exactly one of `{a}` or `{b}`",
                        t.display()
                    ),
                );
                None
            }
            (Some((k, n)), None) => self
                .as_number(&t.key_path(a), k, n, bound_a)
                .map(|v| (false, v)),
            (None, Some((k, n))) => self
                .as_number(&t.key_path(b), k, n, bound_b)
                .map(|v| (true, v)),
        }
    }

    pub(super) fn array<const N: usize>(
        &mut self,
        t: &Tbl<'_>,
        name: &str,
        bound: Bound,
        required: Option<&str>,
    ) -> Option<Option<[f64; N]>> {
        let path = t.key_path(name);
        let (k, n) = match t.get(name) {
            None => {
                if let Some(what) = required {
                    self.missing(t, name, what);
                    return None;
                }
                return Some(None);
            }
            Some(e) => e,
        };
        self.note(&path, k, n);
        let items = match &n.value {
            Raw::Array(items) => items,
            other => {
                self.wrong_type(
                    &path,
                    node_span(k, n),
                    &format!("an array of {N} numbers"),
                    other,
                );
                return None;
            }
        };
        if items.len() != N {
            self.err(
                &path,
                node_span(k, n),
                format!(
                    "`{path}` must have exactly {N} elements, found {}",
                    items.len()
                ),
            );
            return None;
        }
        let mut out = [0.0; N];
        let mut ok = true;
        for (i, item) in items.iter().enumerate() {
            let ipath = format!("{path}[{i}]");
            let ikey = Key {
                name: ipath.clone(),
                span: item.span.clone().or_else(|| n.span.clone()),
            };
            match self.as_number(&ipath, &ikey, item, bound) {
                Some(v) => out[i] = v,
                None => ok = false,
            }
        }
        ok.then_some(Some(out))
    }

    pub(super) fn expr(&mut self, path: &str, k: &Key, n: &Node) -> Option<ExprSource> {
        self.note(path, k, n);
        let text = match &n.value {
            Raw::Str(s) => s,
            other => {
                self.wrong_type(path, node_span(k, n), "an expression string", other);
                return None;
            }
        };
        let span = node_span(k, n);
        if text.trim().is_empty() {
            self.err(path, span, format!("`{path}` is an empty expression"));
            return None;
        }
        Some(self.expr_source(path, text, span))
    }

    pub(super) fn expr_source(&self, path: &str, text: &str, span: Range<usize>) -> ExprSource {
        match decode_string(self.src, span.start, &self.lines) {
            Some((decoded, mut segments, content_start)) if decoded == text => {
                if segments.is_empty() {
                    segments.push(Segment {
                        text_start: 0,
                        loc: self.lines.loc(self.src, content_start),
                    });
                }
                let origin = self.lines.loc(self.src, content_start);
                ExprSource {
                    text: text.to_owned(),
                    origin,
                    key: path.to_owned(),
                    segments,
                    exact: true,
                }
            }
            other => {
                let start = other.map(|o| o.2).unwrap_or(span.start);
                let origin = self.lines.loc(self.src, start);
                let mut e = ExprSource::new(text, path, origin);
                e.exact = false;
                e
            }
        }
    }
}

/// A number for a message: plain for moderate magnitudes, scientific otherwise.
pub(super) fn num(v: f64) -> String {
    if v == 0.0 || (1e-3..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Why `s` cannot be a device (module) name, if it cannot.
pub(super) fn bad_module_name(s: &str) -> Option<String> {
    if s.is_empty() {
        return Some("is empty; use a snake_case identifier such as `my_mirror`".into());
    }
    if !s.is_ascii() {
        return Some("is not ASCII; use a snake_case identifier such as `my_mirror`".into());
    }
    if is_rust_keyword(s) {
        return Some("is a Rust keyword; it cannot name a module".into());
    }
    if !is_identifier(s) {
        return Some(
            "is not a Rust identifier: use letters, digits and `_`, not starting with a digit"
                .into(),
        );
    }
    if s.chars().any(|c| c.is_ascii_uppercase()) {
        return Some(format!(
            "must be snake_case (it names a module); try `{}`",
            s.to_ascii_lowercase()
        ));
    }
    None
}

/// The key path of the duplicate key at `span` of `src`: the key as written, inside the last
/// `[table]` header before it (a header's own key if it is the header that repeats).
pub(super) fn duplicate_key_at(src: &str, span: &Range<usize>) -> Option<String> {
    let clean = |k: &str| -> String {
        k.split('.')
            .map(|p| p.trim().trim_matches(|c| c == '"' || c == '\''))
            .collect::<Vec<_>>()
            .join(".")
    };
    let key = clean(src.get(span.clone())?);
    if key.is_empty() {
        return None;
    }
    let before = src.get(..span.start)?;
    let line = &before[before.rfind('\n').map_or(0, |i| i + 1)..];
    if line.trim_start().starts_with('[') {
        // A table defined twice: the key is the header's own.
        return Some(key);
    }
    let header = before.lines().rev().find_map(|l| {
        let l = l.trim_start();
        let inner = l.strip_prefix("[[").or_else(|| l.strip_prefix('['))?;
        let end = inner.find(']')?;
        Some(clean(&inner[..end]))
    });
    Some(match header {
        Some(h) if !h.is_empty() => format!("{h}.{key}"),
        _ => key,
    })
}

/// The closest known key to `name`, if close enough to be a likely typo.
pub(super) fn did_you_mean<'k>(name: &str, known: &[&'k str]) -> Option<&'k str> {
    let lower = name.to_ascii_lowercase();
    known
        .iter()
        .map(|k| (levenshtein(&lower, k), *k))
        .filter(|(d, k)| *d <= 2.max(k.len() / 3) && *d < k.len().max(lower.len()))
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}

pub(super) fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}
