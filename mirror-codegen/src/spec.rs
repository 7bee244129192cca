//! Device specifications: the TOML schema (see `docs/device-schema.md`), its parser and
//! validator.
//!
//! [`parse_spec`] turns a TOML document into a [`DeviceSpec`] of plain values in SI units, or
//! into every [`SpecError`] it could find, ordered by position. Each error names its key path
//! (`mechanics.omega_n`) and its 1-based line and column. Expression strings become
//! [`ExprSource`]s, which map byte offsets inside the expression back to the TOML file.
//!
//! Invariants: nothing here iterates a `HashMap`; geometry and helpers keep file order; no
//! user input can make this module panic.

use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------------
// Public types
// ---------------------------------------------------------------------------------------------

/// A position in a TOML source file: byte offset plus 1-based line and column (in chars).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct SourceLoc {
    /// Byte offset from the start of the file.
    pub offset: usize,
    /// 1-based line number.
    pub line: usize,
    /// 1-based column, counted in Unicode scalar values.
    pub column: usize,
}

/// One stretch of an expression's text that is a verbatim copy of the file from `loc` on.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Segment {
    text_start: usize,
    loc: SourceLoc,
}

/// An expression string taken from the spec, with enough information to map an offset in
/// `text` back to the TOML file.
///
/// For literal strings and basic strings without escapes the mapping is exact: `origin` is the
/// file position of the first content character and offsets map one to one. Escapes, line
/// continuations and newlines in multi-line strings are mapped segment by segment; an escape
/// maps to its backslash. If the decoding ever disagrees with `toml`'s, the mapping falls back
/// to `origin` plus the offset, and [`ExprSource::is_exact`] returns `false`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExprSource {
    /// The expression text, as decoded by TOML.
    pub text: String,
    /// The file position of the first content character of the string.
    pub origin: SourceLoc,
    /// The key path the string came from, e.g. `capacitance.gamma`.
    pub key: String,
    segments: Vec<Segment>,
    exact: bool,
}

impl ExprSource {
    /// An expression whose text is a verbatim copy of the source starting at `origin`.
    pub fn new(text: impl Into<String>, key: impl Into<String>, origin: SourceLoc) -> Self {
        ExprSource {
            text: text.into(),
            origin,
            key: key.into(),
            segments: vec![Segment {
                text_start: 0,
                loc: origin,
            }],
            exact: true,
        }
    }

    /// Whether [`ExprSource::locate`] is exact (false only after a decoding fallback).
    pub fn is_exact(&self) -> bool {
        self.exact
    }

    /// The file position of byte `text_offset` of [`ExprSource::text`] (clamped to the text).
    pub fn locate(&self, text_offset: usize) -> SourceLoc {
        let mut off = text_offset.min(self.text.len());
        while off > 0 && !self.text.is_char_boundary(off) {
            off -= 1;
        }
        let idx = self
            .segments
            .partition_point(|s| s.text_start <= off)
            .saturating_sub(1);
        let seg = match self.segments.get(idx) {
            Some(s) => s,
            None => return self.origin,
        };
        let start = seg.text_start.min(off);
        let delta = &self.text[start..off];
        let newlines = if self.exact {
            0
        } else {
            delta.matches('\n').count()
        };
        if newlines > 0 {
            // Fallback mode only: count lines inside the delta.
            let after = delta.rsplit('\n').next().unwrap_or("");
            return SourceLoc {
                offset: seg.loc.offset + delta.len(),
                line: seg.loc.line + newlines,
                column: after.chars().count() + 1,
            };
        }
        SourceLoc {
            offset: seg.loc.offset + delta.len(),
            line: seg.loc.line,
            column: seg.loc.column + delta.chars().count(),
        }
    }

    /// The file byte range of the text byte range `range`.
    pub fn file_span(&self, range: Range<usize>) -> Range<usize> {
        let start = self.locate(range.start).offset;
        let end = self.locate(range.end).offset.max(start);
        start..end
    }
}

/// A named item with the file position of its key.
#[derive(Debug, Clone, PartialEq)]
pub struct Named<T> {
    /// The name (the TOML key).
    pub name: String,
    /// The value.
    pub value: T,
    /// Where the key is written.
    pub loc: SourceLoc,
}

/// The flat-position capacitance C0, given as a number or as an expression over the geometry.
#[derive(Debug, Clone, PartialEq)]
pub enum C0Spec {
    /// C0 in farads.
    Value(f64),
    /// An expression over the geometry parameters and helpers, evaluating to farads.
    Expr(ExprSource),
}

/// The `[capacitance]` table: C(θ) = C0 γ(θ).
#[derive(Debug, Clone, PartialEq)]
pub struct Capacitance {
    /// The dimensionless scaling γ(θ), an expression in `theta` and the parameters.
    pub gamma: ExprSource,
    /// The flat-position capacitance C0 (F).
    pub c0: C0Spec,
    /// Whether to use γ(θ)/γ(0) and C0·γ(0) instead of γ and C0 (paper-corrections §1); default false.
    pub normalize: bool,
}

/// Which inertia parameter the file gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InertiaInput {
    /// `omega_n` was given; `j` was computed as k/ω_n².
    OmegaN,
    /// `j` was given; `omega_n` was computed as √(k/J).
    J,
}

/// Which damping parameter the file gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DampingInput {
    /// `zeta` was given; `b` was computed as 2ζω_n J.
    Zeta,
    /// `b` was given; `zeta` was computed as b/(2Jω_n).
    B,
}

/// The `[mechanics]` table, normalised: all five values are filled in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mechanics {
    /// Torsional stiffness k (N·m/rad), > 0.
    pub k: f64,
    /// Moment of inertia J (kg·m²), > 0.
    pub j: f64,
    /// Viscous damping b (N·m·s/rad), ≥ 0.
    pub b: f64,
    /// Natural frequency ω_n = √(k/J) (rad/s).
    pub omega_n: f64,
    /// Damping ratio ζ = b/(2Jω_n) (dimensionless).
    pub zeta: f64,
    /// Which of `omega_n`/`j` the file gave.
    pub inertia_input: InertiaInput,
    /// Which of `zeta`/`b` the file gave.
    pub damping_input: DampingInput,
}

/// The `[electrical]` table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Electrical {
    /// Amplifier output resistance R (Ω), > 0.
    pub r: f64,
    /// Parallel (amplifier output plus parasitic) capacitance Cp (F), ≥ 0.
    pub cp: f64,
}

/// The `[operation]` table, angles in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Operation {
    /// Bias voltage V_B (V), ≥ 0.
    pub v_bias: f64,
    /// Lower end of the operating range θ_min (rad), ≤ 0.
    pub theta_min: f64,
    /// Upper end of the operating range θ_max (rad), > 0.
    pub theta_max: f64,
}

/// The `[controller]` table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controller {
    /// Barrier bounds κ1 (rad), κ2 (rad/s), κ3 (V², paper-corrections §9), each > 0.
    pub kappa: [f64; 3],
    /// Barrier weights k1, k2, k3 (dimensionless), each > 0.
    pub k: [f64; 3],
    /// σ_z1, σ_z2 in (0, 1) for gain synthesis, if given.
    pub sigma: Option<[f64; 2]>,
    /// Explicit gains c1, c2, c3 (1/s), each > 0, if given.
    pub c: Option<[f64; 3]>,
    /// The control law by name (`barrier_backstepping`, the paper's, when absent).
    pub law: &'static str,
    /// Closed-loop bandwidth of `flatness_feedback` (Hz), if given.
    pub bandwidth_hz: Option<f64>,
}

/// A parsed and validated device specification, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceSpec {
    /// The device name, a snake_case Rust identifier usable as a module name.
    pub name: String,
    /// A free-text description (empty if absent).
    pub description: String,
    /// Geometric parameters in file order.
    pub geometry: Vec<Named<f64>>,
    /// Named intermediate expressions in file order.
    pub helpers: Vec<Named<ExprSource>>,
    /// The capacitance model.
    pub capacitance: Capacitance,
    /// Mechanical parameters.
    pub mechanics: Mechanics,
    /// Electrical parameters.
    pub electrical: Electrical,
    /// Operating point and range.
    pub operation: Operation,
    /// Controller parameters.
    pub controller: Controller,
    /// Where each key is written in the source (key path → line, column), for errors found
    /// after parsing (design checks). Empty for specs built in code.
    pub locations: BTreeMap<String, SourceLoc>,
}

impl DeviceSpec {
    /// Where key `path` (or its `_deg` variant, or its table) is written, if known.
    pub fn location(&self, path: &str) -> Option<SourceLoc> {
        self.locations
            .get(path)
            .or_else(|| self.locations.get(&format!("{path}_deg")))
            .or_else(|| {
                let table = path.split('.').next().unwrap_or(path);
                self.locations
                    .iter()
                    .find(|(k, _)| k.split('.').next() == Some(table))
                    .map(|(_, l)| l)
            })
            .copied()
    }

    /// The value of geometry parameter `name`, if defined.
    pub fn geometry_value(&self, name: &str) -> Option<f64> {
        self.geometry
            .iter()
            .find(|g| g.name == name)
            .map(|g| g.value)
    }

    /// The helper expression `name`, if defined.
    pub fn helper(&self, name: &str) -> Option<&ExprSource> {
        self.helpers
            .iter()
            .find(|h| h.name == name)
            .map(|h| &h.value)
    }
}

/// One problem found in a spec, with its key path and position.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpecError {
    /// The key path, e.g. `mechanics.omega_n` or `controller.kappa[2]`; empty if unknown.
    pub key: String,
    /// What is wrong, and where possible what to write instead.
    pub message: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column (in chars).
    pub column: usize,
    /// Byte range in the source.
    pub span: Range<usize>,
}

impl SpecError {
    /// Renders as `path:line:col: error: message (key `a.b`)`.
    pub fn render(&self, path: &str) -> String {
        format!("{path}:{self}")
    }
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: error: {}", self.line, self.column, self.message)?;
        if !self.key.is_empty() {
            write!(f, " (key `{}`)", self.key)?;
        }
        Ok(())
    }
}

impl std::error::Error for SpecError {}

/// Errors from [`load_spec`]: the file could not be read, or it is not a valid spec.
#[derive(Debug, thiserror::Error)]
pub enum SpecLoadError {
    /// The file could not be read.
    #[error("{}: error: cannot read device spec: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file was read but has errors.
    #[error("{}", render_all(path, errors))]
    Invalid {
        /// The file.
        path: PathBuf,
        /// All errors, ordered by position.
        errors: Vec<SpecError>,
    },
}

fn render_all(path: &Path, errors: &[SpecError]) -> String {
    let p = path.display().to_string();
    errors
        .iter()
        .map(|e| e.render(&p))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Names a geometry parameter or helper may not take: `theta`, `pi` and the expression
/// language's functions.
pub const RESERVED_NAMES: &[&str] = &[
    "theta", "pi", "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp",
    "ln", "log10", "sqrt", "abs", "powi", "powf",
];

/// Most entries of `[geometry]`, and of `[helpers]` (a real device has a handful).
pub const MAX_NAMES: usize = 1000;

/// Largest magnitude accepted for any number; anything beyond is flagged as absurd.
pub const MAX_MAGNITUDE: f64 = 1e30;

/// The built-in devices as (name, TOML source), `rectangular` first.
pub fn builtin_devices() -> &'static [(&'static str, &'static str)] {
    const BUILTINS: &[(&str, &str)] = &[
        (
            "rectangular",
            include_str!("../../geometries/rectangular.toml"),
        ),
        (
            "parallel_plate",
            include_str!("../../geometries/parallel_plate.toml"),
        ),
        (
            "partial_electrode",
            include_str!("../../geometries/partial_electrode.toml"),
        ),
    ];
    BUILTINS
}

/// Largest device spec file read, in bytes: 1 MiB (the built-ins are about 2 kB).
pub const MAX_SPEC_BYTES: u64 = 1 << 20;

/// What a path that is not a regular file is, for messages.
fn file_kind(ft: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return "a FIFO";
        }
        if ft.is_char_device() {
            return "a character device";
        }
        if ft.is_block_device() {
            return "a block device";
        }
        if ft.is_socket() {
            return "a socket";
        }
    }
    if ft.is_dir() {
        "a directory"
    } else {
        "not a regular file"
    }
}

/// Reads the spec file at `path` as text, with bounded work: only a regular file (a FIFO, a
/// device such as `/dev/zero` or a directory is refused from its metadata, before it is
/// opened), of at most [`MAX_SPEC_BYTES`] (checked before reading, and at most one byte more
/// is read), in UTF-8 (an invalid byte is an error at its line and column).
pub fn read_spec_file(path: &Path) -> Result<String, SpecLoadError> {
    use std::io::Read as _;
    let io = |source: std::io::Error| SpecLoadError::Io {
        path: path.to_path_buf(),
        source,
    };
    let refuse = |msg: String| io(std::io::Error::new(std::io::ErrorKind::InvalidInput, msg));
    let too_large = |n: u64| {
        refuse(format!(
            "the file is {n} bytes; the limit is {MAX_SPEC_BYTES} bytes (1 MiB)"
        ))
    };
    let kind = |md: &std::fs::Metadata| -> Result<(), SpecLoadError> {
        if md.is_file() {
            Ok(())
        } else {
            let what = file_kind(&md.file_type());
            Err(refuse(format!(
                "{what}, not a regular file (a device spec must be a regular TOML file)"
            )))
        }
    };
    let md = std::fs::metadata(path).map_err(io)?;
    kind(&md)?;
    if md.len() > MAX_SPEC_BYTES {
        return Err(too_large(md.len()));
    }
    let file = std::fs::File::open(path).map_err(io)?;
    // The path may have been replaced between the two calls.
    kind(&file.metadata().map_err(io)?)?;
    let mut bytes = Vec::new();
    file.take(MAX_SPEC_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > MAX_SPEC_BYTES {
        return Err(too_large(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let before = std::str::from_utf8(&bytes[..at]).unwrap_or_default();
        let line = before.matches('\n').count() + 1;
        let column = before[before.rfind('\n').map_or(0, |i| i + 1)..]
            .chars()
            .count()
            + 1;
        SpecLoadError::Invalid {
            path: path.to_path_buf(),
            errors: vec![SpecError {
                key: String::new(),
                message: format!(
                    "invalid UTF-8: byte 0x{:02x} is not text (a device spec is UTF-8 TOML)",
                    bytes.get(at).copied().unwrap_or(0)
                ),
                line,
                column,
                span: at..at + 1,
            }],
        }
    })
}

/// Reads ([`read_spec_file`]) and parses the spec at `path`.
pub fn load_spec(path: &Path) -> Result<DeviceSpec, SpecLoadError> {
    let source = read_spec_file(path)?;
    parse_spec(&source).map_err(|errors| SpecLoadError::Invalid {
        path: path.to_path_buf(),
        errors,
    })
}

/// Parses and validates a device spec; on failure returns every error found, by position.
pub fn parse_spec(source: &str) -> Result<DeviceSpec, Vec<SpecError>> {
    let mut cx = Cx {
        src: source,
        lines: LineIndex::new(source),
        errors: Vec::new(),
        suggested: Vec::new(),
        locations: BTreeMap::new(),
    };
    let root: Raw = match toml::from_str(source) {
        Ok(r) => r,
        Err(e) => {
            cx.toml_error(&e);
            return Err(cx.finish_err());
        }
    };
    let spec = cx.device(root).map(|mut s| {
        s.locations = std::mem::take(&mut cx.locations);
        s
    });
    match spec {
        Some(spec) if cx.errors.is_empty() => Ok(spec),
        _ => {
            if cx.errors.is_empty() {
                cx.err(
                    "",
                    0..0,
                    "internal error: spec rejected without a message".into(),
                );
            }
            Err(cx.finish_err())
        }
    }
}

/// Whether `s` is a Rust keyword (strict, reserved, or edition-dependent).
pub fn is_rust_keyword(s: &str) -> bool {
    const KEYWORDS: &[&str] = &[
        "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn",
        "for", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref",
        "return", "self", "Self", "static", "struct", "super", "trait", "true", "type", "unsafe",
        "use", "where", "while", "async", "await", "dyn", "abstract", "become", "box", "do",
        "final", "macro", "override", "priv", "typeof", "unsized", "virtual", "yield", "try",
        "gen", "_",
    ];
    KEYWORDS.contains(&s)
}

/// Whether `s` is an ASCII identifier (`[A-Za-z_][A-Za-z0-9_]*`) and not a Rust keyword.
pub fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    match chars.next() {
        Some(c) if c.is_ascii_alphabetic() || c == '_' => {}
        _ => return false,
    }
    chars.all(|c| c.is_ascii_alphanumeric() || c == '_') && !is_rust_keyword(s)
}

// ---------------------------------------------------------------------------------------------
// A spanned TOML tree
// ---------------------------------------------------------------------------------------------

/// A TOML key with its span (None only if toml gave none).
#[derive(Debug)]
struct Key {
    name: String,
    span: Option<Range<usize>>,
}

/// A TOML value with its span. Implicit and dotted-key tables have no span in toml_edit.
#[derive(Debug)]
struct Node {
    span: Option<Range<usize>>,
    value: Raw,
}

#[derive(Debug)]
enum Raw {
    Str(String),
    Int(i64),
    Float(f64),
    Bool(bool),
    Datetime,
    Array(Vec<Node>),
    Table(Vec<(Key, Node)>),
}

impl Raw {
    fn kind(&self) -> &'static str {
        match self {
            Raw::Str(_) => "a string",
            Raw::Int(_) => "an integer",
            Raw::Float(_) => "a float",
            Raw::Bool(_) => "a boolean",
            Raw::Datetime => "a datetime",
            Raw::Array(_) => "an array",
            Raw::Table(_) => "a table",
        }
    }
}

// toml (through toml_edit) hands out spans through serde_spanned's private protocol: a
// struct named `NAME` with fields START, END, VALUE. We speak it ourselves so that values
// without a span (dotted-key tables) fall back to a plain value instead of failing.
use serde_spanned::__unstable as spanned_proto;

const DATETIME_FIELD: &str = "$__toml_private_datetime";

struct RawVisitor;

impl<'de> serde::de::Visitor<'de> for RawVisitor {
    type Value = Raw;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any TOML value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Raw, E> {
        Ok(Raw::Bool(v))
    }
    fn visit_i64<E>(self, v: i64) -> Result<Raw, E> {
        Ok(Raw::Int(v))
    }
    fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Raw, E> {
        i64::try_from(v)
            .map(Raw::Int)
            .map_err(|_| E::custom("integer out of range"))
    }
    fn visit_f64<E>(self, v: f64) -> Result<Raw, E> {
        Ok(Raw::Float(v))
    }
    fn visit_str<E>(self, v: &str) -> Result<Raw, E> {
        Ok(Raw::Str(v.to_owned()))
    }
    fn visit_string<E>(self, v: String) -> Result<Raw, E> {
        Ok(Raw::Str(v))
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Raw, A::Error> {
        let mut items = Vec::new();
        while let Some(n) = seq.next_element::<Node>()? {
            items.push(n);
        }
        Ok(Raw::Array(items))
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<Raw, A::Error> {
        visit_node_map(map).map(|(_, raw)| raw)
    }
}

impl<'de> serde::Deserialize<'de> for Raw {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Raw, D::Error> {
        d.deserialize_any(RawVisitor)
    }
}

/// A map key: a table key (spanned or not), or one of the private protocol field names.
enum MapKey {
    SpanStart,
    Datetime,
    Plain(Key),
}

struct MapKeyVisitor;

impl<'de> serde::de::Visitor<'de> for MapKeyVisitor {
    type Value = MapKey;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a key")
    }
    fn visit_str<E>(self, v: &str) -> Result<MapKey, E> {
        Ok(if v == spanned_proto::START_FIELD {
            MapKey::SpanStart
        } else if v == DATETIME_FIELD {
            MapKey::Datetime
        } else {
            MapKey::Plain(Key {
                name: v.to_owned(),
                span: None,
            })
        })
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<MapKey, A::Error> {
        // A spanned key: start, end, value.
        let (mut start, mut end, mut name) = (None, None, None);
        while let Some(k) = map.next_key::<String>()? {
            if k == spanned_proto::START_FIELD {
                start = Some(map.next_value::<usize>()?);
            } else if k == spanned_proto::END_FIELD {
                end = Some(map.next_value::<usize>()?);
            } else {
                name = Some(map.next_value::<String>()?);
            }
        }
        let name = name.ok_or_else(|| serde::de::Error::custom("key without a name"))?;
        let span = match (start, end) {
            (Some(s), Some(e)) => Some(s..e),
            _ => None,
        };
        Ok(MapKey::Plain(Key { name, span }))
    }
}

impl<'de> serde::Deserialize<'de> for MapKey {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<MapKey, D::Error> {
        d.deserialize_struct(spanned_proto::NAME, SPANNED_FIELDS, MapKeyVisitor)
    }
}

const SPANNED_FIELDS: &[&str] = &[
    spanned_proto::START_FIELD,
    spanned_proto::END_FIELD,
    spanned_proto::VALUE_FIELD,
];

/// Reads a map that is either the spanned protocol (start/end/value) or a plain table.
fn visit_node_map<'de, A: serde::de::MapAccess<'de>>(
    mut map: A,
) -> Result<(Option<Range<usize>>, Raw), A::Error> {
    let mut entries = Vec::new();
    let first = map.next_key::<MapKey>()?;
    match first {
        None => return Ok((None, Raw::Table(entries))),
        Some(MapKey::SpanStart) => {
            let start = map.next_value::<usize>()?;
            let mut end = start;
            let mut value = None;
            while let Some(k) = map.next_key::<String>()? {
                if k == spanned_proto::END_FIELD {
                    end = map.next_value::<usize>()?;
                } else {
                    value = Some(map.next_value::<Raw>()?);
                }
            }
            let value = value.ok_or_else(|| serde::de::Error::custom("span without a value"))?;
            return Ok((Some(start..end), value));
        }
        Some(MapKey::Datetime) => {
            let _text = map.next_value::<String>()?;
            return Ok((None, Raw::Datetime));
        }
        Some(MapKey::Plain(k)) => {
            let v = map.next_value::<Node>()?;
            entries.push((k, v));
        }
    }
    while let Some(k) = map.next_key::<MapKey>()? {
        let k = match k {
            MapKey::Plain(k) => k,
            MapKey::SpanStart => Key {
                name: spanned_proto::START_FIELD.to_owned(),
                span: None,
            },
            MapKey::Datetime => Key {
                name: DATETIME_FIELD.to_owned(),
                span: None,
            },
        };
        let v = map.next_value::<Node>()?;
        entries.push((k, v));
    }
    Ok((None, Raw::Table(entries)))
}

struct NodeVisitor;

impl<'de> serde::de::Visitor<'de> for NodeVisitor {
    type Value = Node;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any TOML value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Node, E> {
        Ok(Node::bare(Raw::Bool(v)))
    }
    fn visit_i64<E>(self, v: i64) -> Result<Node, E> {
        Ok(Node::bare(Raw::Int(v)))
    }
    fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Node, E> {
        RawVisitor.visit_u64(v).map(Node::bare)
    }
    fn visit_f64<E>(self, v: f64) -> Result<Node, E> {
        Ok(Node::bare(Raw::Float(v)))
    }
    fn visit_str<E>(self, v: &str) -> Result<Node, E> {
        Ok(Node::bare(Raw::Str(v.to_owned())))
    }
    fn visit_string<E>(self, v: String) -> Result<Node, E> {
        Ok(Node::bare(Raw::Str(v)))
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> Result<Node, A::Error> {
        RawVisitor.visit_seq(seq).map(Node::bare)
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<Node, A::Error> {
        let (span, value) = visit_node_map(map)?;
        Ok(Node { span, value })
    }
}

impl Node {
    fn bare(value: Raw) -> Node {
        Node { span: None, value }
    }
}

impl<'de> serde::Deserialize<'de> for Node {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Node, D::Error> {
        d.deserialize_struct(spanned_proto::NAME, SPANNED_FIELDS, NodeVisitor)
    }
}

// ---------------------------------------------------------------------------------------------
// Positions
// ---------------------------------------------------------------------------------------------

struct LineIndex {
    starts: Vec<usize>,
}

impl LineIndex {
    fn new(src: &str) -> Self {
        let mut starts = vec![0];
        starts.extend(src.match_indices('\n').map(|(i, _)| i + 1));
        LineIndex { starts }
    }

    fn loc(&self, src: &str, offset: usize) -> SourceLoc {
        let mut offset = offset.min(src.len());
        while offset > 0 && !src.is_char_boundary(offset) {
            offset -= 1;
        }
        let line = self.starts.partition_point(|&s| s <= offset).max(1);
        let start = self.starts.get(line - 1).copied().unwrap_or(0).min(offset);
        SourceLoc {
            offset,
            line,
            column: src[start..offset].chars().count() + 1,
        }
    }
}

/// Decodes the TOML string literal starting at byte `start` of `src` (at its opening quote),
/// returning the text and a segment map. None if `src` does not hold a string literal there.
fn decode_string(
    src: &str,
    start: usize,
    lines: &LineIndex,
) -> Option<(String, Vec<Segment>, usize)> {
    let rest = src.get(start..)?;
    let (quote, multi) = if rest.starts_with("\"\"\"") {
        ('"', true)
    } else if rest.starts_with("'''") {
        ('\'', true)
    } else if rest.starts_with('"') {
        ('"', false)
    } else if rest.starts_with('\'') {
        ('\'', false)
    } else {
        return None;
    };
    let basic = quote == '"';
    let bytes = src.as_bytes();
    let mut pos = start + if multi { 3 } else { 1 };
    if multi {
        if src[pos..].starts_with("\r\n") {
            pos += 2;
        } else if src[pos..].starts_with('\n') {
            pos += 1;
        }
    }
    let content_start = pos;
    let mut text = String::new();
    let mut segs: Vec<Segment> = Vec::new();
    // File offset the next verbatim char must have to continue the current segment.
    let mut contiguous: Option<usize> = None;
    let push_verbatim = |text: &mut String,
                         segs: &mut Vec<Segment>,
                         contiguous: &mut Option<usize>,
                         at: usize,
                         s: &str| {
        if *contiguous != Some(at) {
            segs.push(Segment {
                text_start: text.len(),
                loc: lines.loc(src, at),
            });
        }
        text.push_str(s);
        *contiguous = Some(at + s.len());
    };
    loop {
        let c = src[pos..].chars().next()?;
        if c == quote {
            if !multi {
                return Some((text, segs, content_start));
            }
            let run = bytes[pos..]
                .iter()
                .take_while(|&&b| b == quote as u8)
                .count();
            if run >= 3 {
                let extra = (run - 3).min(2);
                if extra > 0 {
                    let s = &src[pos..pos + extra];
                    push_verbatim(&mut text, &mut segs, &mut contiguous, pos, s);
                }
                return Some((text, segs, content_start));
            }
            let s = &src[pos..pos + run];
            push_verbatim(&mut text, &mut segs, &mut contiguous, pos, s);
            pos += run;
            continue;
        }
        if basic && c == '\\' {
            let next = src[pos + 1..].chars().next()?;
            if multi && (next == ' ' || next == '\t' || next == '\n' || next == '\r') {
                // Line-ending backslash: skip whitespace and newlines.
                let mut p = pos + 1;
                while let Some(b) = bytes.get(p) {
                    if matches!(b, b' ' | b'\t' | b'\n' | b'\r') {
                        p += 1;
                    } else {
                        break;
                    }
                }
                pos = p;
                contiguous = None;
                continue;
            }
            let (ch, len) = match next {
                'b' => ('\u{8}', 2),
                'f' => ('\u{c}', 2),
                'n' => ('\n', 2),
                'r' => ('\r', 2),
                't' => ('\t', 2),
                '\\' => ('\\', 2),
                '"' => ('"', 2),
                'u' | 'U' => {
                    let n = if next == 'u' { 4 } else { 8 };
                    let hex = src.get(pos + 2..pos + 2 + n)?;
                    let v = u32::from_str_radix(hex, 16).ok()?;
                    (char::from_u32(v)?, 2 + n)
                }
                _ => return None,
            };
            segs.push(Segment {
                text_start: text.len(),
                loc: lines.loc(src, pos),
            });
            text.push(ch);
            contiguous = None;
            pos += len;
            continue;
        }
        if multi && c == '\r' && src[pos..].starts_with("\r\n") {
            push_verbatim(&mut text, &mut segs, &mut contiguous, pos, "\n");
            pos += 2;
            contiguous = None;
            continue;
        }
        if c == '\n' {
            if !multi {
                return None;
            }
            push_verbatim(&mut text, &mut segs, &mut contiguous, pos, "\n");
            pos += 1;
            contiguous = None;
            continue;
        }
        let s = &src[pos..pos + c.len_utf8()];
        push_verbatim(&mut text, &mut segs, &mut contiguous, pos, s);
        pos += c.len_utf8();
    }
}

// ---------------------------------------------------------------------------------------------
// Validation
// ---------------------------------------------------------------------------------------------

struct Cx<'a> {
    src: &'a str,
    lines: LineIndex,
    errors: Vec<SpecError>,
    /// Key paths an unknown key was suggested as ("did you mean"); their absence is not
    /// reported again.
    suggested: Vec<String>,
    /// Where each key that was read is written (for later, design-level errors).
    locations: BTreeMap<String, SourceLoc>,
}

/// A table being validated: its key path, the span to blame for missing keys, its entries.
struct Tbl<'t> {
    path: String,
    span: Range<usize>,
    entries: &'t [(Key, Node)],
}

impl<'t> Tbl<'t> {
    fn get(&self, name: &str) -> Option<&'t (Key, Node)> {
        self.entries.iter().find(|(k, _)| k.name == name)
    }
    fn key_path(&self, name: &str) -> String {
        if self.path.is_empty() {
            name.to_owned()
        } else {
            format!("{}.{}", self.path, name)
        }
    }
    fn display(&self) -> String {
        if self.path.is_empty() {
            "the document root".to_owned()
        } else {
            format!("[{}]", self.path)
        }
    }
}

#[derive(Clone, Copy)]
enum Bound {
    /// > 0
    Positive,
    /// ≥ 0
    NonNegative,
    /// in (0, 1)
    Open01,
    /// any finite value
    Any,
}

const ROOT_KEYS: &[&str] = &[
    "device",
    "geometry",
    "helpers",
    "capacitance",
    "mechanics",
    "electrical",
    "operation",
    "controller",
];
const DEVICE_KEYS: &[&str] = &["name", "description"];
const CAPACITANCE_KEYS: &[&str] = &["gamma", "c0", "normalize"];
const MECHANICS_KEYS: &[&str] = &["k", "omega_n", "j", "zeta", "b"];
const ELECTRICAL_KEYS: &[&str] = &["r", "cp"];
const OPERATION_KEYS: &[&str] = &[
    "v_bias",
    "theta_min",
    "theta_max",
    "theta_min_deg",
    "theta_max_deg",
];
const CONTROLLER_KEYS: &[&str] = &["law", "kappa", "k", "sigma", "c", "bandwidth_hz"];

fn node_span(k: &Key, n: &Node) -> Range<usize> {
    n.span.clone().or_else(|| k.span.clone()).unwrap_or(0..0)
}

fn key_span(k: &Key, n: &Node) -> Range<usize> {
    k.span.clone().or_else(|| n.span.clone()).unwrap_or(0..0)
}

impl<'a> Cx<'a> {
    fn err(&mut self, key: &str, span: Range<usize>, message: String) {
        let loc = self.lines.loc(self.src, span.start);
        self.errors.push(SpecError {
            key: key.to_owned(),
            message,
            line: loc.line,
            column: loc.column,
            span,
        });
    }

    fn finish_err(mut self) -> Vec<SpecError> {
        self.errors.sort_by_key(|e| (e.span.start, e.span.end));
        self.errors
    }

    fn toml_error(&mut self, e: &toml::de::Error) {
        let span = e.span().unwrap_or(0..0);
        let msg = e
            .message()
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect::<Vec<_>>()
            .join("; ");
        let key = duplicate_key_path(&msg).unwrap_or_default();
        let message = if msg.starts_with("duplicate key") {
            format!("{msg} (each key may appear only once)")
        } else if msg.is_empty() {
            // The TOML parser gives no words for some inputs (e.g. a lone carriage return).
            let at = self.src.get(span.start..).unwrap_or_default();
            if at.starts_with('\r') && !at.starts_with("\r\n") {
                "TOML syntax error: carriage return (\\r) not followed by a newline; TOML lines \
                 end in \\n or \\r\\n"
                    .to_string()
            } else {
                let c = at
                    .chars()
                    .next()
                    .map_or("the end of the file".to_string(), |c| format!("{c:?}"));
                format!("TOML syntax error: unexpected {c}")
            }
        } else {
            format!("TOML syntax error: {msg}")
        };
        self.err(&key, span, message);
    }

    fn unknown_keys(&mut self, t: &Tbl<'_>, known: &[&str]) {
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
    fn table<'t>(&mut self, t: &Tbl<'t>, name: &str, required: bool) -> Option<Tbl<'t>> {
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

    fn missing(&mut self, t: &Tbl<'_>, name: &str, what: &str) {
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

    fn wrong_type(&mut self, path: &str, span: Range<usize>, expected: &str, found: &Raw) {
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
    fn check_number(&mut self, path: &str, span: Range<usize>, v: f64, bound: Bound) -> bool {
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
    fn note(&mut self, path: &str, k: &Key, n: &Node) {
        let loc = self.lines.loc(self.src, key_span(k, n).start);
        self.locations.insert(path.to_string(), loc);
    }

    fn as_number(&mut self, path: &str, k: &Key, n: &Node, bound: Bound) -> Option<f64> {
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

    fn number(&mut self, t: &Tbl<'_>, name: &str, bound: Bound, what: &str) -> Option<f64> {
        match t.get(name) {
            None => {
                self.missing(t, name, what);
                None
            }
            Some((k, n)) => self.as_number(&t.key_path(name), k, n, bound),
        }
    }

    /// Exactly one of `a`, `b` must be present; returns which (false = a, true = b) and value.
    fn one_of(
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

    fn array<const N: usize>(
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

    fn expr(&mut self, path: &str, k: &Key, n: &Node) -> Option<ExprSource> {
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

    fn expr_source(&self, path: &str, text: &str, span: Range<usize>) -> ExprSource {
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

    fn device(&mut self, root: Raw) -> Option<DeviceSpec> {
        let entries = match &root {
            Raw::Table(e) => e,
            other => {
                self.err(
                    "",
                    0..0,
                    format!("expected a TOML table, found {}", other.kind()),
                );
                return None;
            }
        };
        let rt = Tbl {
            path: String::new(),
            span: 0..0,
            entries,
        };
        self.unknown_keys(&rt, ROOT_KEYS);

        let device = self.table(&rt, "device", true);
        let (name, description) = match &device {
            Some(t) => self.device_table(t),
            None => (None, Some(String::new())),
        };
        let geometry = match self.table(&rt, "geometry", false) {
            Some(t) => self.geometry(&t),
            None => Some(Vec::new()),
        };
        let helpers = match self.table(&rt, "helpers", false) {
            Some(t) => self.helpers(&t, geometry.as_deref().unwrap_or(&[])),
            None => Some(Vec::new()),
        };
        let capacitance = self
            .table(&rt, "capacitance", true)
            .and_then(|t| self.capacitance(&t));
        let mechanics = self
            .table(&rt, "mechanics", true)
            .and_then(|t| self.mechanics(&t));
        let electrical = self
            .table(&rt, "electrical", true)
            .and_then(|t| self.electrical(&t));
        let operation = self
            .table(&rt, "operation", true)
            .and_then(|t| self.operation(&t));
        let controller = self
            .table(&rt, "controller", true)
            .and_then(|t| self.controller(&t));
        Some(DeviceSpec {
            name: name?,
            description: description?,
            geometry: geometry?,
            helpers: helpers?,
            capacitance: capacitance?,
            mechanics: mechanics?,
            electrical: electrical?,
            operation: operation?,
            controller: controller?,
            locations: BTreeMap::new(),
        })
    }

    fn device_table(&mut self, t: &Tbl<'_>) -> (Option<String>, Option<String>) {
        self.unknown_keys(t, DEVICE_KEYS);
        let name = match t.get("name") {
            None => {
                self.missing(t, "name", "a snake_case identifier such as `my_mirror`");
                None
            }
            Some((k, n)) => match &n.value {
                Raw::Str(s) => {
                    let path = t.key_path("name");
                    if let Some(why) = bad_module_name(s) {
                        self.err(&path, node_span(k, n), format!("device name `{s}` {why}"));
                        None
                    } else {
                        Some(s.clone())
                    }
                }
                other => {
                    self.wrong_type(&t.key_path("name"), node_span(k, n), "a string", other);
                    None
                }
            },
        };
        let description = match t.get("description") {
            None => Some(String::new()),
            Some((
                _,
                Node {
                    value: Raw::Str(s), ..
                },
            )) => Some(s.clone()),
            Some((k, n)) => {
                self.wrong_type(
                    &t.key_path("description"),
                    node_span(k, n),
                    "a string",
                    &n.value,
                );
                None
            }
        };
        (name, description)
    }

    fn check_param_name(&mut self, t: &Tbl<'_>, k: &Key, n: &Node) -> bool {
        let path = t.key_path(&k.name);
        let span = key_span(k, n);
        if RESERVED_NAMES.contains(&k.name.as_str()) {
            let what = match k.name.as_str() {
                "theta" => "the tilt angle variable".to_owned(),
                "pi" => "the constant π".to_owned(),
                f => format!("the function `{f}` of the expression language"),
            };
            self.err(
                &path,
                span,
                format!("`{}` is reserved ({what}); choose another name", k.name),
            );
            false
        } else if !is_identifier(&k.name) {
            let why = if is_rust_keyword(&k.name) {
                "is a Rust keyword"
            } else {
                "is not an ASCII identifier ([A-Za-z_][A-Za-z0-9_]*)"
            };
            self.err(
                &path,
                span,
                format!("parameter name `{}` {why}; choose another name", k.name),
            );
            false
        } else {
            true
        }
    }

    /// Whether table `t` has at most [`MAX_NAMES`] entries (else an error at its header).
    fn within_name_limit(&mut self, t: &Tbl<'_>) -> bool {
        if t.entries.len() <= MAX_NAMES {
            return true;
        }
        self.err(
            &t.path,
            t.span.clone(),
            format!(
                "[{}] has {} entries; the limit is {MAX_NAMES}",
                t.path,
                t.entries.len()
            ),
        );
        false
    }

    fn geometry(&mut self, t: &Tbl<'_>) -> Option<Vec<Named<f64>>> {
        if !self.within_name_limit(t) {
            return None;
        }
        let mut out = Vec::new();
        let mut ok = true;
        for (k, n) in t.entries {
            if !self.check_param_name(t, k, n) {
                ok = false;
                continue;
            }
            let path = t.key_path(&k.name);
            if let Raw::Str(_) = n.value {
                self.err(
                    &path,
                    node_span(k, n),
                    format!(
                        "wrong type for `{path}`: geometry parameters are numbers (SI units); put expressions in [helpers]"
                    ),
                );
                ok = false;
                continue;
            }
            match self.as_number(&path, k, n, Bound::Any) {
                Some(v) => out.push(Named {
                    name: k.name.clone(),
                    value: v,
                    loc: self.lines.loc(self.src, key_span(k, n).start),
                }),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    fn helpers(&mut self, t: &Tbl<'_>, geometry: &[Named<f64>]) -> Option<Vec<Named<ExprSource>>> {
        if !self.within_name_limit(t) {
            return None;
        }
        let mut out = Vec::new();
        let mut ok = true;
        for (k, n) in t.entries {
            if !self.check_param_name(t, k, n) {
                ok = false;
                continue;
            }
            let path = t.key_path(&k.name);
            if let Some(g) = geometry.iter().find(|g| g.name == k.name) {
                self.err(
                    &path,
                    key_span(k, n),
                    format!(
                        "duplicate name `{}`: already defined in [geometry] at line {}",
                        k.name, g.loc.line
                    ),
                );
                ok = false;
                continue;
            }
            if matches!(n.value, Raw::Int(_) | Raw::Float(_)) {
                self.err(
                    &path,
                    node_span(k, n),
                    format!(
                        "wrong type for `{path}`: helpers are expression strings; put numbers in [geometry]"
                    ),
                );
                ok = false;
                continue;
            }
            match self.expr(&path, k, n) {
                Some(e) => out.push(Named {
                    name: k.name.clone(),
                    value: e,
                    loc: self.lines.loc(self.src, key_span(k, n).start),
                }),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    fn capacitance(&mut self, t: &Tbl<'_>) -> Option<Capacitance> {
        self.unknown_keys(t, CAPACITANCE_KEYS);
        let gamma = match t.get("gamma") {
            None => {
                self.missing(t, "gamma", "the scaling γ(θ) as an expression string");
                None
            }
            Some((k, n)) => self.expr(&t.key_path("gamma"), k, n),
        };
        let c0 = match t.get("c0") {
            None => {
                self.missing(t, "c0", "C0 in F, a number or an expression string");
                None
            }
            Some((k, n)) => match &n.value {
                Raw::Str(_) => self.expr(&t.key_path("c0"), k, n).map(C0Spec::Expr),
                Raw::Int(_) | Raw::Float(_) => self
                    .as_number(&t.key_path("c0"), k, n, Bound::Positive)
                    .map(C0Spec::Value),
                other => {
                    self.wrong_type(
                        &t.key_path("c0"),
                        node_span(k, n),
                        "a number (F) or an expression string",
                        other,
                    );
                    None
                }
            },
        };
        let normalize = match t.get("normalize") {
            None => Some(false),
            Some((
                _,
                Node {
                    value: Raw::Bool(b),
                    ..
                },
            )) => Some(*b),
            Some((k, n)) => {
                self.wrong_type(
                    &t.key_path("normalize"),
                    node_span(k, n),
                    "a boolean",
                    &n.value,
                );
                None
            }
        };
        Some(Capacitance {
            gamma: gamma?,
            c0: c0?,
            normalize: normalize?,
        })
    }

    fn mechanics(&mut self, t: &Tbl<'_>) -> Option<Mechanics> {
        self.unknown_keys(t, MECHANICS_KEYS);
        let k = self.number(t, "k", Bound::Positive, "stiffness in N·m/rad");
        let inertia = self.one_of(
            t,
            "omega_n",
            "j",
            Bound::Positive,
            Bound::Positive,
            "the inertia",
        );
        let damping = self.one_of(
            t,
            "zeta",
            "b",
            Bound::NonNegative,
            Bound::NonNegative,
            "the damping",
        );
        let (k, (given_j, iv), (given_b, dv)) = (k?, inertia?, damping?);
        let (j, omega_n) = if given_j {
            (iv, (k / iv).sqrt())
        } else {
            (k / (iv * iv), iv)
        };
        let (b, zeta) = if given_b {
            (dv, dv / (2.0 * j * omega_n))
        } else {
            (2.0 * dv * omega_n * j, dv)
        };
        let derived = [("j", j), ("omega_n", omega_n), ("b", b), ("zeta", zeta)];
        let mut ok = true;
        for (name, v) in derived {
            if !v.is_finite() || v.abs() > MAX_MAGNITUDE {
                self.err(
                    &t.key_path(name),
                    t.span.clone(),
                    format!("derived `{}` = {v:e} is out of range", t.key_path(name)),
                );
                ok = false;
            }
        }
        ok.then_some(Mechanics {
            k,
            j,
            b,
            omega_n,
            zeta,
            inertia_input: if given_j {
                InertiaInput::J
            } else {
                InertiaInput::OmegaN
            },
            damping_input: if given_b {
                DampingInput::B
            } else {
                DampingInput::Zeta
            },
        })
    }

    fn electrical(&mut self, t: &Tbl<'_>) -> Option<Electrical> {
        self.unknown_keys(t, ELECTRICAL_KEYS);
        let r = self.number(t, "r", Bound::Positive, "amplifier output resistance in Ω");
        let cp = self.number(t, "cp", Bound::NonNegative, "parallel capacitance in F");
        Some(Electrical { r: r?, cp: cp? })
    }

    /// An angle given in rad under `name` or in degrees under `name_deg`, exactly one.
    fn angle(&mut self, t: &Tbl<'_>, name: &str) -> Option<(f64, String, Range<usize>)> {
        let deg = format!("{name}_deg");
        let what = format!("the angle {name}");
        let (is_deg, v) = self.one_of(t, name, &deg, Bound::Any, Bound::Any, &what)?;
        let used = if is_deg { deg.as_str() } else { name };
        let (k, n) = t.get(used)?;
        let span = node_span(k, n);
        let path = t.key_path(used);
        let rad = if is_deg { v.to_radians() } else { v };
        if rad.abs() >= std::f64::consts::FRAC_PI_2 {
            let hint = if is_deg {
                String::new()
            } else {
                format!("; if {v} is in degrees, write `{deg} = {v}`")
            };
            self.err(
                &path,
                span,
                format!(
                    "`{path}` = {v} is outside (-90°, 90°) (angles are in rad unless the key ends in `_deg`){hint}"
                ),
            );
            return None;
        }
        Some((rad, path, span))
    }

    fn operation(&mut self, t: &Tbl<'_>) -> Option<Operation> {
        self.unknown_keys(t, OPERATION_KEYS);
        let v_bias = self.number(t, "v_bias", Bound::NonNegative, "bias voltage in V");
        let lo = self.angle(t, "theta_min");
        let hi = self.angle(t, "theta_max");
        let (v_bias, (lo, lo_path, lo_span), (hi, hi_path, hi_span)) = (v_bias?, lo?, hi?);
        let mut ok = true;
        if lo >= hi {
            self.err(
                &hi_path,
                hi_span.clone(),
                format!("`{lo_path}` must be less than `{hi_path}` (θ_min = {lo} rad, θ_max = {hi} rad)"),
            );
            ok = false;
        } else {
            if lo > 0.0 {
                self.err(
                    &lo_path,
                    lo_span,
                    format!(
                        "`{lo_path}` must be <= 0: the flat position θ = 0 must lie inside [θ_min, θ_max]"
                    ),
                );
                ok = false;
            }
            if hi <= 0.0 {
                self.err(
                    &hi_path,
                    hi_span,
                    format!(
                        "`{hi_path}` must be > 0: the flat position θ = 0 must lie inside [θ_min, θ_max] and the positive electrode must tilt the mirror"
                    ),
                );
                ok = false;
            }
        }
        ok.then_some(Operation {
            v_bias,
            theta_min: lo,
            theta_max: hi,
        })
    }

    fn controller(&mut self, t: &Tbl<'_>) -> Option<Controller> {
        self.unknown_keys(t, CONTROLLER_KEYS);
        let kappa = self.array::<3>(
            t,
            "kappa",
            Bound::Positive,
            Some("[κ1 rad, κ2 rad/s, κ3 V²]"),
        );
        let k = self.array::<3>(t, "k", Bound::Positive, Some("[k1, k2, k3]"));
        let sigma = self.array::<2>(t, "sigma", Bound::Open01, None);
        let c = self.array::<3>(t, "c", Bound::Positive, None);
        let law = self.law_name(t);
        let bandwidth_hz = match t.get("bandwidth_hz") {
            None => Some(None),
            Some((k, n)) => self
                .as_number(&t.key_path("bandwidth_hz"), k, n, Bound::Positive)
                .map(Some),
        };
        let backstepping = law == Some("barrier_backstepping");
        if backstepping && t.get("sigma").is_none() && t.get("c").is_none() {
            self.err(
                &t.key_path("sigma"),
                t.span.clone(),
                format!(
                    "missing gains in {}: give `sigma = [σ1, σ2]` for gain synthesis, explicit `c = [c1, c2, c3]`, or both",
                    t.display()
                ),
            );
            return None;
        }
        Some(Controller {
            kappa: kappa??,
            k: k??,
            sigma: sigma?,
            c: c?,
            law: law?,
            bandwidth_hz: bandwidth_hz?,
        })
    }

    /// `[controller] law`, one of the registered laws (the paper's when absent).
    fn law_name(&mut self, t: &Tbl<'_>) -> Option<&'static str> {
        let names: Vec<&'static str> = crate::law::laws().iter().map(|l| l.name()).collect();
        match t.get("law") {
            None => Some(names[0]),
            Some((
                _,
                Node {
                    value: Raw::Str(s),
                    span,
                    ..
                },
            )) => {
                if let Some(n) = names.iter().find(|n| **n == s.as_str()) {
                    return Some(n);
                }
                let hint = match did_you_mean(s, &names) {
                    Some(m) => format!("did you mean `{m}`?"),
                    None => format!(
                        "known laws: {} (`mirror laws` lists them)",
                        names
                            .iter()
                            .map(|n| format!("`{n}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                };
                self.err(
                    &t.key_path("law"),
                    span.clone().unwrap_or(0..0),
                    format!("unknown control law `{s}`; {hint}"),
                );
                None
            }
            Some((k, n)) => {
                self.wrong_type(&t.key_path("law"), node_span(k, n), "a string", &n.value);
                None
            }
        }
    }
}

/// A number for a message: plain for moderate magnitudes, scientific otherwise.
fn num(v: f64) -> String {
    if v == 0.0 || (1e-3..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Why `s` cannot be a device (module) name, if it cannot.
fn bad_module_name(s: &str) -> Option<String> {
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

/// The key path in a toml "duplicate key" message, if it is one.
fn duplicate_key_path(msg: &str) -> Option<String> {
    let rest = msg.strip_prefix("duplicate key `")?;
    let (key, rest) = rest.split_once('`')?;
    match rest
        .strip_prefix(" in table `")
        .and_then(|r| r.split_once('`'))
    {
        Some((table, _)) => Some(format!("{table}.{key}")),
        None => Some(key.to_owned()),
    }
}

/// The closest known key to `name`, if close enough to be a likely typo.
fn did_you_mean<'k>(name: &str, known: &[&'k str]) -> Option<&'k str> {
    let lower = name.to_ascii_lowercase();
    known
        .iter()
        .map(|k| (levenshtein(&lower, k), *k))
        .filter(|(d, k)| *d <= 2.max(k.len() / 3) && *d < k.len().max(lower.len()))
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}

fn levenshtein(a: &str, b: &str) -> usize {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levenshtein_basics() {
        assert_eq!(levenshtein("omega", "omega_n"), 2);
        assert_eq!(did_you_mean("omegan", MECHANICS_KEYS), Some("omega_n"));
        assert_eq!(did_you_mean("zzzzzz", MECHANICS_KEYS), None);
    }

    #[test]
    fn decode_escapes_and_multiline() {
        let src = "g = \"a\\tb\"\nh = \"\"\"\nx +\\\n   y\"\"\"\n";
        let li = LineIndex::new(src);
        let (t, segs, cs) = decode_string(src, 4, &li).unwrap();
        assert_eq!(t, "a\tb");
        assert_eq!(cs, 5);
        assert_eq!(segs.len(), 3);
        let start = src.find("\"\"\"").unwrap();
        let (t, _, _) = decode_string(src, start, &li).unwrap();
        assert_eq!(t, "x +y");
    }
}
