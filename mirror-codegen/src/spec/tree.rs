//! The spanned tree a spec is validated from: keys and values with their spans. A TOML file
//! becomes one through toml's public span API ([`parse_spec`]); the proc-macro builds one
//! from its tokens ([`spec_from_tree`]). Also the line index and string decoding that map
//! spans inside strings back to the file.

use super::*;
// ---------------------------------------------------------------------------------------------
// A spanned TOML tree
// ---------------------------------------------------------------------------------------------

/// A key with its span (toml gives every key one; the readers fall back on the value's).
#[derive(Debug)]
pub struct Key {
    /// The key as written (unquoted).
    pub name: String,
    /// Its byte range in the source, or the caller's own position for [`spec_from_tree`].
    pub span: Option<Range<usize>>,
}

/// A value with its span (an implicit or dotted-key table's is its key's).
#[derive(Debug)]
pub struct Node {
    /// Its byte range in the source, or the caller's own position for [`spec_from_tree`].
    pub span: Option<Range<usize>>,
    /// The value.
    pub value: Raw,
}

/// A TOML value.
#[derive(Debug)]
pub enum Raw {
    /// A string (expressions are strings too).
    Str(String),
    /// An integer.
    Int(i64),
    /// A float.
    Float(f64),
    /// A boolean.
    Bool(bool),
    /// A datetime (no key of the schema takes one).
    Datetime,
    /// An array.
    Array(Vec<Node>),
    /// A table, entries in the order written.
    Table(Vec<(Key, Node)>),
}

impl Raw {
    pub(super) fn kind(&self) -> &'static str {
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

/// A value that toml parsed but that does not fit the tree: an integer beyond i64, or a
/// float literal beyond the f64 range (toml leaves both to its consumer).
#[derive(Debug)]
pub(super) struct ValueError {
    pub(super) span: Range<usize>,
    pub(super) message: String,
}

/// The failure of [`parse_tree`].
#[derive(Debug)]
pub(super) enum TreeError {
    /// The text is not TOML.
    Toml(toml::de::Error),
    /// The text is TOML, but holds values the tree cannot represent.
    Values(Vec<ValueError>),
}

/// Parses `src` into the spanned tree through toml's public span API
/// (`toml::de::DeTable::parse`, every key and value a `Spanned`).
pub(super) fn parse_tree(src: &str) -> Result<Raw, TreeError> {
    let root = toml::de::DeTable::parse(src).map_err(TreeError::Toml)?;
    let mut errors = Vec::new();
    let raw = table(root.into_inner(), &mut errors);
    if errors.is_empty() {
        Ok(raw)
    } else {
        Err(TreeError::Values(errors))
    }
}

fn table(t: toml::de::DeTable<'_>, errors: &mut Vec<ValueError>) -> Raw {
    Raw::Table(
        t.into_iter()
            .map(|(k, v)| {
                let key = Key {
                    span: Some(k.span()),
                    name: k.into_inner().into_owned(),
                };
                (key, node(v, errors))
            })
            .collect(),
    )
}

fn node(v: toml::Spanned<toml::de::DeValue<'_>>, errors: &mut Vec<ValueError>) -> Node {
    use toml::de::DeValue;
    let span = v.span();
    let mut bad = |what: String| {
        errors.push(ValueError {
            span: span.clone(),
            message: what,
        });
        // A placeholder: the error fails the parse, so no reader sees it.
        Raw::Datetime
    };
    let value = match v.into_inner() {
        DeValue::String(s) => Raw::Str(s.into_owned()),
        DeValue::Integer(i) => match i64::from_str_radix(i.as_str(), i.radix()) {
            Ok(n) => Raw::Int(n),
            Err(_) => bad(format!(
                "integer `{i}` does not fit in 64 bits (write it as a float, e.g. `{}.0`)",
                i.as_str()
            )),
        },
        DeValue::Float(f) => match f.as_str().parse::<f64>() {
            // An infinite result from finite digits is an overflow, not `inf`.
            Ok(x) if !x.is_infinite() || f.as_str().contains("inf") => Raw::Float(x),
            Ok(_) | Err(_) => bad(format!("float `{f}` is beyond the f64 range")),
        },
        DeValue::Boolean(b) => Raw::Bool(b),
        DeValue::Datetime(_) => Raw::Datetime,
        DeValue::Array(a) => Raw::Array(a.into_iter().map(|x| node(x, errors)).collect()),
        DeValue::Table(t) => table(t, errors),
    };
    Node {
        span: Some(span),
        value,
    }
}

// ---------------------------------------------------------------------------------------------
// Positions
// ---------------------------------------------------------------------------------------------

pub(super) struct LineIndex {
    pub(super) starts: Vec<usize>,
}

impl LineIndex {
    pub(super) fn new(src: &str) -> Self {
        let mut starts = vec![0];
        starts.extend(src.match_indices('\n').map(|(i, _)| i + 1));
        LineIndex { starts }
    }

    pub(super) fn loc(&self, src: &str, offset: usize) -> SourceLoc {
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
pub(super) fn decode_string(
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
