//! The drive layout: `[[electrode]]` tables, or the shorthand `[capacitance]` + `v_bias`,
//! desugared into the same electrode list.

use super::*;

/// The keys of one `[[electrode]]` table.
pub(super) const ELECTRODE_KEYS: &[&str] = &[
    "name",
    "drive",
    "gamma",
    "mirror_of",
    "c0",
    "normalize",
    "voltage",
];

/// The drives an electrode can have.
const DRIVES: &[&str] = &["amplifier", "fixed"];

/// Most `[[electrode]]` tables.
const MAX_ELECTRODES: usize = 16;

/// The shorthand's layout: `positive` with γ through the amplifier, `negative` = γ(−θ) at
/// `v_bias`.
pub(super) fn shorthand(v_bias: f64) -> Vec<Electrode> {
    vec![
        Electrode {
            name: "positive".into(),
            shape: ElectrodeShape::Gamma,
            drive: Drive::Amplifier,
            key: "capacitance".into(),
        },
        Electrode {
            name: "negative".into(),
            shape: ElectrodeShape::MirrorOf("positive".into()),
            drive: Drive::Fixed(v_bias),
            key: "operation.v_bias".into(),
        },
    ]
}

/// One electrode table as read, before the layout is checked.
struct Read<'t> {
    electrode: Electrode,
    table: Tbl<'t>,
    /// Span of the `drive` value (or the table).
    drive_span: Range<usize>,
    /// `gamma` and `mirror_of` with their spans, when given.
    gamma: Option<&'t (Key, Node)>,
    mirror_of: Option<(String, Range<usize>)>,
}

impl Cx<'_> {
    /// A string-valued key of `t`, with the span of its value.
    fn string_key(&mut self, t: &Tbl<'_>, name: &str) -> Option<Option<(String, Range<usize>)>> {
        match t.get(name) {
            None => Some(None),
            Some((k, n)) => {
                self.note(&t.key_path(name), k, n);
                match &n.value {
                    Raw::Str(s) => Some(Some((s.clone(), node_span(k, n)))),
                    other => {
                        self.wrong_type(&t.key_path(name), node_span(k, n), "a string", other);
                        None
                    }
                }
            }
        }
    }

    /// Reads `[[electrode]]` (the node under the root key `electrode`): the amplifier
    /// electrode's capacitance model and the layout.
    pub(super) fn electrodes(
        &mut self,
        key: &Key,
        node: &Node,
    ) -> Option<(Capacitance, Vec<Electrode>)> {
        let whole = node_span(key, node);
        let items = match &node.value {
            Raw::Array(items) => items,
            other => {
                self.err(
                    "electrode",
                    whole,
                    format!(
                        "wrong type for `electrode`: expected an array of tables (`[[electrode]]`), found {}",
                        other.kind()
                    ),
                );
                return None;
            }
        };
        if items.is_empty() || items.len() > MAX_ELECTRODES {
            self.err(
                "electrode",
                whole,
                format!(
                    "the drive layout has {} electrodes; give 1 to {MAX_ELECTRODES} `[[electrode]]` tables",
                    items.len()
                ),
            );
            return None;
        }
        let mut read = Vec::new();
        let mut ok = true;
        for (i, item) in items.iter().enumerate() {
            let path = format!("electrode[{i}]");
            let span = item.span.clone().unwrap_or_else(|| whole.clone());
            let Raw::Table(entries) = &item.value else {
                self.err(
                    &path,
                    span,
                    format!(
                        "wrong type for `{path}`: expected a table, found {}",
                        item.value.kind()
                    ),
                );
                ok = false;
                continue;
            };
            let t = Tbl {
                path,
                span,
                entries,
            };
            match self.electrode(t) {
                Some(r) => read.push(r),
                None => ok = false,
            }
        }
        if !ok {
            return None;
        }
        self.layout(read, &whole)
    }

    /// One `[[electrode]]` table.
    fn electrode<'t>(&mut self, t: Tbl<'t>) -> Option<Read<'t>> {
        self.unknown_keys(&t, ELECTRODE_KEYS);
        let name = match self.string_key(&t, "name")? {
            Some((s, span)) if !is_identifier(&s) => {
                let why = if super::is_rust_keyword(&s) {
                    "is a Rust keyword, which the generated code cannot use as a name; \
                     pick another (e.g. `{s}_electrode`)"
                        .replace("{s}", &s)
                } else {
                    "is not an identifier ([A-Za-z_][A-Za-z0-9_]*, not a Rust keyword)".into()
                };
                self.err(
                    &t.key_path("name"),
                    span,
                    format!("electrode name `{s}` {why}"),
                );
                return None;
            }
            Some((s, _)) => s,
            None => {
                self.missing(&t, "name", "the electrode's name, e.g. `positive`");
                return None;
            }
        };
        let drive = self.string_key(&t, "drive")?;
        let (drive, drive_span) = match drive {
            None => {
                self.missing(&t, "drive", "`amplifier` or `fixed`");
                return None;
            }
            Some((d, span)) => match d.as_str() {
                "amplifier" => (Drive::Amplifier, span),
                "fixed" => (Drive::Fixed(self.fixed_voltage(&t)?), span),
                other => {
                    let hint = match did_you_mean(other, DRIVES) {
                        Some(m) => format!("did you mean `{m}`?"),
                        None => "known drives: `amplifier` (through R and Cp, the controlled one), `fixed` (held at `voltage`)".into(),
                    };
                    self.err(
                        &t.key_path("drive"),
                        span,
                        format!("unknown drive `{other}`; {hint}"),
                    );
                    return None;
                }
            },
        };
        if matches!(drive, Drive::Amplifier) {
            if let Some((k, n)) = t.get("voltage") {
                self.err(
                    &t.key_path("voltage"),
                    key_span(k, n),
                    format!(
                        "`{}` is for a fixed electrode; the amplifier electrode's voltage V_ap is the controlled state",
                        t.key_path("voltage")
                    ),
                );
                return None;
            }
        }
        let gamma = t.get("gamma");
        let mirror_of = self.string_key(&t, "mirror_of")?;
        match (gamma, &mirror_of) {
            (Some(_), Some((_, span))) => {
                self.err(
                    &t.key_path("mirror_of"),
                    span.clone(),
                    format!(
                        "give either `gamma` or `mirror_of` in [[electrode]] `{name}`, not both"
                    ),
                );
                return None;
            }
            (None, None) if matches!(drive, Drive::Fixed(_)) => {
                self.missing(
                    &t,
                    "mirror_of",
                    "the amplifier electrode whose γ this fixed electrode mirrors, γ(−θ): e.g. \
                     `mirror_of = \"positive\"` (a fixed electrode cannot have its own `gamma` yet)",
                );
                return None;
            }
            (None, None) => {
                self.err(
                    &t.key_path("gamma"),
                    t.span.clone(),
                    format!(
                        "missing the capacitance scaling of electrode `{name}`: give `gamma = \"…\"` or `mirror_of = \"<electrode>\"` for γ(−θ)"
                    ),
                );
                return None;
            }
            _ => {}
        }
        let shape = match &mirror_of {
            Some((m, _)) => ElectrodeShape::MirrorOf(m.clone()),
            None => ElectrodeShape::Gamma,
        };
        Some(Read {
            electrode: Electrode {
                name,
                shape,
                drive,
                key: t.path.clone(),
            },
            table: t,
            drive_span,
            gamma,
            mirror_of,
        })
    }

    /// `voltage` of a fixed electrode (required, ≥ 0; its location is noted for the bias's
    /// design-level errors, `DeviceSpec::bias_key`).
    fn fixed_voltage(&mut self, t: &Tbl<'_>) -> Option<f64> {
        self.number(
            t,
            "voltage",
            Bound::NonNegative,
            "a fixed electrode's voltage in V, e.g. the bias `voltage = 200.0`",
        )
    }

    /// The layout's rules: names unique, exactly one amplifier electrode, which gives γ and
    /// C0; `mirror_of` names another electrode with its own γ; at most one fixed electrode.
    fn layout(
        &mut self,
        read: Vec<Read<'_>>,
        whole: &Range<usize>,
    ) -> Option<(Capacitance, Vec<Electrode>)> {
        let names: Vec<&str> = read.iter().map(|r| r.electrode.name.as_str()).collect();
        for (i, r) in read.iter().enumerate() {
            if let Some(j) = names[..i].iter().position(|n| *n == names[i]) {
                let (k, n) = r.table.get("name")?;
                self.err(
                    &r.table.key_path("name"),
                    node_span(k, n),
                    format!(
                        "duplicate electrode name `{}` (already the name of electrode[{j}])",
                        names[i]
                    ),
                );
                return None;
            }
        }
        let amps: Vec<usize> = (0..read.len())
            .filter(|&i| matches!(read[i].electrode.drive, Drive::Amplifier))
            .collect();
        match amps.as_slice() {
            [] => {
                self.err(
                    "electrode",
                    whole.clone(),
                    "no electrode has `drive = \"amplifier\"`: exactly one electrode is driven through the amplifier (R, Cp), the controlled one".into(),
                );
                return None;
            }
            [_] => {}
            [_, second, ..] => {
                let r = &read[*second];
                self.err(
                    &r.table.key_path("drive"),
                    r.drive_span.clone(),
                    format!(
                        "a second amplifier electrode (`{}`): exactly one amplifier electrode is allowed until a control law supports more (every law has one drive input V_sp); make it `drive = \"fixed\"` with a `voltage`",
                        r.electrode.name
                    ),
                );
                return None;
            }
        }
        let fixed: Vec<usize> = (0..read.len())
            .filter(|&i| matches!(read[i].electrode.drive, Drive::Fixed(_)))
            .collect();
        if let [_, second, ..] = fixed.as_slice() {
            let r = &read[*second];
            self.err(
                &r.table.key_path("drive"),
                r.drive_span.clone(),
                format!(
                    "a second fixed electrode (`{}`): at most one fixed electrode (the bias V_B) is supported until the laws' offset u = V_sp − V_B is defined for more",
                    r.electrode.name
                ),
            );
            return None;
        }
        let amp = &read[amps[0]];
        if let Some((m, span)) = &amp.mirror_of {
            self.err(
                &amp.table.key_path("mirror_of"),
                span.clone(),
                format!(
                    "the amplifier electrode `{}` must give its own `gamma` (it defines θ > 0, the direction it tilts the mirror); give `mirror_of = \"{m}\"` to a fixed electrode instead",
                    amp.electrode.name
                ),
            );
            return None;
        }
        for &i in &fixed {
            let r = &read[i];
            if let Some((k, n)) = r.gamma {
                self.err(
                    &r.table.key_path("gamma"),
                    key_span(k, n),
                    format!(
                        "a fixed electrode with its own `gamma` is not supported yet (one γ kernel per device); give `mirror_of = \"{}\"` for γ(−θ)",
                        amp.electrode.name
                    ),
                );
                return None;
            }
            if let Some((k, n)) = r.table.get("c0").or_else(|| r.table.get("normalize")) {
                self.err(
                    &r.table.key_path(&k.name),
                    key_span(k, n),
                    format!(
                        "`{}` belongs to the electrode with its own `gamma`; a mirrored electrode has the same C0",
                        k.name
                    ),
                );
                return None;
            }
            if let Some((m, span)) = &r.mirror_of {
                if m == &r.electrode.name || !names.contains(&m.as_str()) {
                    let others: Vec<&str> = names
                        .iter()
                        .copied()
                        .filter(|n| *n != r.electrode.name)
                        .collect();
                    let hint = match did_you_mean(m, &others) {
                        Some(s) => format!("did you mean `{s}`?"),
                        None => format!(
                            "electrodes: {}",
                            others
                                .iter()
                                .map(|n| format!("`{n}`"))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    };
                    let what = if m == &r.electrode.name {
                        "itself"
                    } else {
                        "an unknown electrode"
                    };
                    self.err(
                        &r.table.key_path("mirror_of"),
                        span.clone(),
                        format!("`mirror_of = \"{m}\"` names {what}; {hint}"),
                    );
                    return None;
                }
            }
        }
        let capacitance = self.capacitance(&amp.table)?;
        let mut electrodes = vec![amp.electrode.clone()];
        electrodes.extend(fixed.iter().map(|&i| read[i].electrode.clone()));
        Some((capacitance, electrodes))
    }
}
