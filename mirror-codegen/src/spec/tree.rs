//! The spanned TOML tree: keys and values with their byte spans, deserialised through serde,
//! and the line index and string decoding that map spans inside strings back to the file.

use super::*;
// ---------------------------------------------------------------------------------------------
// A spanned TOML tree
// ---------------------------------------------------------------------------------------------

/// A TOML key with its span (None only if toml gave none).
#[derive(Debug)]
pub(super) struct Key {
    pub(super) name: String,
    pub(super) span: Option<Range<usize>>,
}

/// A TOML value with its span. Implicit and dotted-key tables have no span in toml_edit.
#[derive(Debug)]
pub(super) struct Node {
    pub(super) span: Option<Range<usize>>,
    pub(super) value: Raw,
}

#[derive(Debug)]
pub(super) enum Raw {
    Str(String),
    Int(i64),
    Float(f64),
    Bool(bool),
    Datetime,
    Array(Vec<Node>),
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

// toml (through toml_edit) hands out spans through serde_spanned's private protocol: a
// struct named `NAME` with fields START, END, VALUE. We speak it ourselves so that values
// without a span (dotted-key tables) fall back to a plain value instead of failing.
use serde_spanned::__unstable as spanned_proto;

pub(super) const DATETIME_FIELD: &str = "$__toml_private_datetime";

pub(super) struct RawVisitor;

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
pub(super) enum MapKey {
    SpanStart,
    Datetime,
    Plain(Key),
}

pub(super) struct MapKeyVisitor;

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

pub(super) const SPANNED_FIELDS: &[&str] = &[
    spanned_proto::START_FIELD,
    spanned_proto::END_FIELD,
    spanned_proto::VALUE_FIELD,
];

/// Reads a map that is either the spanned protocol (start/end/value) or a plain table.
pub(super) fn visit_node_map<'de, A: serde::de::MapAccess<'de>>(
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

pub(super) struct NodeVisitor;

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
    pub(super) fn bare(value: Raw) -> Node {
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
