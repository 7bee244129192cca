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

mod electrodes;
mod tables;
pub mod tree;
mod uncertainty;
mod validate;

pub use uncertainty::{ParamBound, Uncertainty, DEFAULT_RELATIVE_UNCERTAINTY, UNCERTAIN_PARAMS};
pub use validate::{CAPACITANCE_KEYS, DEVICE_KEYS, ROOT_KEYS};

use tree::*;
use validate::*;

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

/// What an electrode's capacitance scaling is.
#[derive(Debug, Clone, PartialEq)]
pub enum ElectrodeShape {
    /// Its own γ: the amplifier electrode's is [`DeviceSpec::capacitance`].
    Gamma,
    /// The mirror image γ(−θ) of the named electrode (same C0).
    MirrorOf(String),
}

/// How an electrode is driven.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// Through the amplifier (R, Cp): the controlled electrode, voltage V_ap.
    Amplifier,
    /// Held at a fixed voltage (V), e.g. the bias V_B.
    Fixed(f64),
}

/// One electrode of the drive layout (`[[electrode]]`, or the shorthand `[capacitance]` +
/// `v_bias`, which desugars into an amplifier electrode `positive` with γ and a fixed
/// electrode `negative`, the mirror of `positive`, at V_B).
#[derive(Debug, Clone, PartialEq)]
pub struct Electrode {
    /// Its name (`name = "…"`).
    pub name: String,
    /// Its capacitance scaling.
    pub shape: ElectrodeShape,
    /// Its drive.
    pub drive: Drive,
    /// The key path of the table that declared it (`electrode[1]`, or `capacitance` /
    /// `operation.v_bias` for the shorthand).
    pub key: String,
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
    /// Adaptation frequencies [ω_k, ω_b, ω_c] of `adaptive_barrier` (rad/s), if given.
    pub adaptation: Option<[f64; 3]>,
    /// The rate (Hz) the controller is sampled at in firmware, if declared: simulations and
    /// `robust` run it sampled by default, and `check` warns when a rate of the law or the
    /// observer is too fast for it.
    pub sample_rate_hz: Option<f64>,
}

/// The `[measurement]` table: which plant states the controller reads, and their noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Whether θ, ω and V_ap are measured (all three when the table is absent).
    pub states: [bool; 3],
    /// The sensors' noise σ on θ (rad), ω (rad/s) and V_ap (V) as declared (`noise_theta`,
    /// `noise_omega`, `noise_vap`; `None` when not given): what `mirror robust` adds and
    /// `mirror tune` designs for by default.
    pub noise: [Option<f64>; 3],
}

impl Default for Measurement {
    fn default() -> Self {
        Measurement {
            states: [true; 3],
            noise: [None; 3],
        }
    }
}

/// The plant states' names as `[measurement] states` takes them.
pub const STATE_NAMES: [&str; 3] = ["theta", "omega", "vap"];

/// An observer's structure (`[observer] kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObserverKind {
    /// High-gain observer of (θ, ω) driven by the torque model (Khalil).
    HighGain,
    /// Extended-state observer of (θ, ω) and a lumped torque disturbance d (Han, Gao); the
    /// law cancels the estimate d̂.
    ExtendedState,
}

impl ObserverKind {
    /// Every kind with its spec name.
    pub const ALL: [(&'static str, ObserverKind); 2] = [
        ("high_gain", ObserverKind::HighGain),
        ("extended_state", ObserverKind::ExtendedState),
    ];

    /// The spec name (`high_gain`, `extended_state`).
    pub fn as_str(self) -> &'static str {
        match self {
            ObserverKind::HighGain => "high_gain",
            ObserverKind::ExtendedState => "extended_state",
        }
    }
}

/// The `[observer]` table: an observer for the unmeasured ω, combined with the law by
/// certainty equivalence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observer {
    /// Its structure.
    pub kind: ObserverKind,
    /// Its bandwidth (Hz): every observer pole at −2π·bandwidth_hz; when absent, five times
    /// the law's fastest rate.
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
    /// The capacitance model of the amplifier electrode (γ, C0, normalisation).
    pub capacitance: Capacitance,
    /// The drive layout: exactly one amplifier electrode (first), then the fixed ones.
    pub electrodes: Vec<Electrode>,
    /// Mechanical parameters.
    pub mechanics: Mechanics,
    /// Electrical parameters.
    pub electrical: Electrical,
    /// Operating point and range.
    pub operation: Operation,
    /// Controller parameters.
    pub controller: Controller,
    /// What the controller measures.
    pub measurement: Measurement,
    /// The observer of the unmeasured states, if any.
    pub observer: Option<Observer>,
    /// The plant parameters' box for the adaptive law (the default box when absent).
    pub uncertainty: Uncertainty,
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

    /// The fixed electrode, if the layout has one (the bias electrode at V_B).
    pub fn fixed_electrode(&self) -> Option<&Electrode> {
        self.electrodes
            .iter()
            .find(|e| matches!(e.drive, Drive::Fixed(_)))
    }

    /// The key that sets the bias V_B: `operation.v_bias` in the shorthand, the fixed
    /// electrode's `voltage` in an `[[electrode]]` layout, the amplifier electrode's table
    /// when there is no fixed electrode (V_B = 0).
    pub fn bias_key(&self) -> String {
        match self.fixed_electrode() {
            Some(e) if e.key.starts_with("electrode") => format!("{}.voltage", e.key),
            Some(_) => "operation.v_bias".to_string(),
            None => self
                .electrodes
                .first()
                .map_or("operation.v_bias".to_string(), |e| {
                    format!("{}.drive", e.key)
                }),
        }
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
///
/// The sources are the crate's own copies (`mirror-codegen/geometries/`, so that the packaged
/// crate builds); the workspace's `geometries/*.toml` must match them byte for byte (a unit
/// test of the `mirror` crate, `builtin::tests`, checks it).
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
        ("one_sided", include_str!("../../geometries/one_sided.toml")),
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
    validate_tree(source, None)
}

/// Validates a spec given as a tree instead of TOML text (what the proc-macro builds from its
/// tokens), with the same schema and messages as [`parse_spec`]. `root` is a
/// [`tree::Raw::Table`] of the TOML document's tables. Its spans are the caller's own
/// positions (e.g. token numbers `i..i + 1`): each error carries the span of the key or
/// value it concerns in [`SpecError::span`], errors come ordered by span, and their line and
/// column refer to no text (always 1:1).
pub fn spec_from_tree(root: tree::Raw) -> Result<DeviceSpec, Vec<SpecError>> {
    validate_tree("", Some(root))
}

/// Validates `root`, or the tree parsed from `source` when `root` is None.
fn validate_tree(source: &str, root: Option<Raw>) -> Result<DeviceSpec, Vec<SpecError>> {
    let mut cx = Cx {
        src: source,
        lines: LineIndex::new(source),
        errors: Vec::new(),
        suggested: Vec::new(),
        locations: BTreeMap::new(),
    };
    let root: Raw = match root.map_or_else(|| parse_tree(source), Ok) {
        Ok(r) => r,
        Err(TreeError::Toml(e)) => {
            cx.toml_error(&e);
            return Err(cx.finish_err());
        }
        Err(TreeError::Values(es)) => {
            for e in es {
                cx.err("", e.span, format!("TOML syntax error: {}", e.message));
            }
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
