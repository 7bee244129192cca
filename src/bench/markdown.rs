//! Generated blocks of a markdown file: `<!-- bench:begin NAME -->` … `<!-- bench:end NAME -->`,
//! read, rewritten in place, and reduced to their format (numbers masked) for the performance page's
//! format check.
//!
//! A block is the lines between its two marker lines (each marker alone on its line; a line
//! that starts like a marker but is not one is an error, so a typo is not skipped). The
//! same markers are written by `mirror bench --markdown` and by the scripts
//! `scripts/bench_casadi.py` and `scripts/bench_scipy.py` (`--markdown`), and rewritten by
//! their `--update-readme PATH`.

/// The begin marker of block `name`.
pub fn begin_marker(name: &str) -> String {
    format!("<!-- bench:begin {name} -->")
}

/// The end marker of block `name`.
pub fn end_marker(name: &str) -> String {
    format!("<!-- bench:end {name} -->")
}

/// One block with its markers, as `--markdown` prints it.
pub fn with_markers(name: &str, content: &str) -> String {
    format!(
        "{}\n{}\n{}\n",
        begin_marker(name),
        content.trim_end_matches('\n'),
        end_marker(name)
    )
}

fn marker_name<'a>(line: &'a str, kind: &str) -> Option<&'a str> {
    line.trim()
        .strip_prefix("<!-- bench:")?
        .strip_prefix(kind)?
        .strip_prefix(' ')?
        .strip_suffix(" -->")
        .map(str::trim)
}

/// A block as found in a file: name, content, and the line range of the content.
struct Found {
    name: String,
    content: String,
    /// First content line (the line after the begin marker), 0-based.
    start: usize,
    /// The end marker's line, 0-based.
    end: usize,
}

fn find(text: &str) -> Result<Vec<Found>, String> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out: Vec<Found> = Vec::new();
    let mut open: Option<(String, usize)> = None;
    for (i, line) in lines.iter().enumerate() {
        if let Some(name) = marker_name(line, "begin") {
            if let Some((o, at)) = &open {
                return Err(format!(
                    "line {}: block `{name}` begins inside block `{o}` (begun on line {})",
                    i + 1,
                    at + 1
                ));
            }
            if name.is_empty() {
                return Err(format!(
                    "line {}: a bench:begin marker without a name",
                    i + 1
                ));
            }
            if out.iter().any(|f| f.name == name) {
                return Err(format!("line {}: block `{name}` appears twice", i + 1));
            }
            open = Some((name.to_string(), i));
        } else if let Some(name) = marker_name(line, "end") {
            match open.take() {
                Some((o, at)) if o == name => out.push(Found {
                    name: o,
                    content: lines[at + 1..i].join("\n"),
                    start: at + 1,
                    end: i,
                }),
                Some((o, _)) => {
                    return Err(format!(
                        "line {}: bench:end `{name}` closes block `{o}`",
                        i + 1
                    ))
                }
                None => {
                    return Err(format!(
                        "line {}: bench:end `{name}` without its begin marker",
                        i + 1
                    ))
                }
            }
        } else if line.trim_start().starts_with("<!-- bench:") {
            return Err(format!(
                "line {}: a bench marker must be alone on its line: `{}`",
                i + 1,
                line.trim()
            ));
        }
    }
    if let Some((o, at)) = open {
        return Err(format!(
            "line {}: block `{o}` is never ended (<!-- bench:end {o} -->)",
            at + 1
        ));
    }
    Ok(out)
}

/// The generated blocks of `text`, in file order: (name, content without the markers).
/// Unbalanced, nested, duplicated or misplaced markers are errors (with a line number).
pub fn read_blocks(text: &str) -> Result<Vec<(String, String)>, String> {
    Ok(find(text)?
        .into_iter()
        .map(|f| (f.name, f.content))
        .collect())
}

/// `text` with the content of every block named in `blocks` replaced; blocks of `text` not
/// in `blocks` are kept. Every name of `blocks` must have its block in `text`.
pub fn update_blocks(text: &str, blocks: &[(&str, String)]) -> Result<String, String> {
    let found = find(text)?;
    for (name, _) in blocks {
        if !found.iter().any(|f| f.name == *name) {
            return Err(format!(
                "no block `{name}` (add `{}` and `{}` where it goes)",
                begin_marker(name),
                end_marker(name)
            ));
        }
    }
    let lines: Vec<&str> = text.lines().collect();
    let mut out = String::with_capacity(text.len());
    let mut next = 0;
    for f in &found {
        let Some((_, content)) = blocks.iter().find(|(n, _)| *n == f.name) else {
            continue;
        };
        for l in &lines[next..f.start] {
            out.push_str(l);
            out.push('\n');
        }
        let c = content.trim_end_matches('\n');
        if !c.is_empty() {
            out.push_str(c);
            out.push('\n');
        }
        next = f.end;
    }
    for l in &lines[next..] {
        out.push_str(l);
        out.push('\n');
    }
    if !text.ends_with('\n') && out.ends_with('\n') {
        out.pop();
    }
    Ok(out)
}

/// The prefix of a provenance line, the first line of every block that carries one.
pub const PROVENANCE: &str = "Generated by `";

/// The format of a block: every number (digits with an optional sign, decimals and
/// exponent), every `{placeholder}` of a script's template and every verdict (`**yes**`,
/// `**no**`) becomes `#`; a provenance line (`Generated by `CMD` on DATE UTC; CPU: …`)
/// keeps only its fixed words. Two blocks have the same format when their shapes are equal:
/// the same lines, table headers, row labels and column counts, whatever was measured.
pub fn shape(content: &str) -> String {
    content
        .lines()
        .map(|l| {
            let l = l.trim_end();
            if l.starts_with(PROVENANCE) {
                provenance_shape(l)
            } else {
                mask(l)
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn provenance_shape(line: &str) -> String {
    let ok = line.contains("` on ") && line.contains(" UTC; CPU: ") && line.ends_with('.');
    if ok {
        "Generated by `…` on … UTC; CPU: ….".to_string()
    } else {
        format!("(malformed provenance line) {line}")
    }
}

fn mask(line: &str) -> String {
    let line = line.replace("**yes**", "#").replace("**no**", "#");
    let c: Vec<char> = line.chars().collect();
    let mut out = String::with_capacity(line.len());
    let mut i = 0;
    let digit = |k: usize| c.get(k).is_some_and(char::is_ascii_digit);
    while i < c.len() {
        if c[i] == '{' {
            if let Some(j) = c[i..].iter().position(|&x| x == '}') {
                let inner = &c[i + 1..i + j];
                if !inner.is_empty()
                    && inner
                        .iter()
                        .all(|x| x.is_ascii_alphanumeric() || matches!(x, '_' | ':' | '.'))
                {
                    out.push('#');
                    i += j + 1;
                    continue;
                }
            }
        }
        let sign = matches!(c[i], '-' | '−' | '+')
            && (digit(i + 1) || (c.get(i + 1) == Some(&'.') && digit(i + 2)))
            && (i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '#'));
        let starts = digit(i) || (c[i] == '.' && digit(i + 1)) || sign;
        if !starts {
            out.push(c[i]);
            i += 1;
            continue;
        }
        if sign {
            i += 1;
        }
        while i < c.len() && (c[i].is_ascii_digit() || (c[i] == '.' && digit(i + 1))) {
            i += 1;
        }
        // Exponent: e, E, optional sign, digits.
        if i < c.len() && matches!(c[i], 'e' | 'E') {
            let s = usize::from(matches!(c.get(i + 1), Some('-' | '+' | '−')));
            if digit(i + 1 + s) {
                i += 1 + s;
                while digit(i) {
                    i += 1;
                }
            }
        }
        out.push('#');
    }
    out
}

/// Differences between the format of `actual` (blocks found in a file) and `expected`
/// (name, content in the command's format): missing, extra or reordered blocks, and the
/// first differing line of each block, one message each; empty when the formats agree.
pub fn format_differences(
    actual: &[(String, String)],
    expected: &[(String, String)],
) -> Vec<String> {
    let mut out = Vec::new();
    let names = |v: &[(String, String)]| v.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    let (an, en) = (names(actual), names(expected));
    for n in &en {
        if !an.contains(n) {
            out.push(format!("block `{n}` is missing"));
        }
    }
    for n in &an {
        if !en.contains(n) {
            out.push(format!("block `{n}` is not produced by any generator"));
        }
    }
    let common_a: Vec<&String> = an.iter().filter(|n| en.contains(n)).collect();
    let common_e: Vec<&String> = en.iter().filter(|n| an.contains(n)).collect();
    if common_a != common_e {
        out.push(format!(
            "blocks in the order {common_a:?}, expected {common_e:?}"
        ));
    }
    for (name, want) in expected {
        let Some((_, have)) = actual.iter().find(|(n, _)| n == name) else {
            continue;
        };
        let (h, w) = (shape(have), shape(want));
        if h == w {
            continue;
        }
        let (hl, wl): (Vec<&str>, Vec<&str>) = (h.lines().collect(), w.lines().collect());
        let k = hl
            .iter()
            .zip(&wl)
            .position(|(a, b)| a != b)
            .unwrap_or(hl.len().min(wl.len()));
        out.push(format!(
            "block `{name}`, line {}: has `{}`, the generator writes `{}` ({} lines, expected {})",
            k + 1,
            hl.get(k).unwrap_or(&"(end of block)"),
            wl.get(k).unwrap_or(&"(end of block)"),
            hl.len(),
            wl.len()
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_masked_and_words_kept() {
        assert_eq!(
            mask("| DP45 (default) | 1e-8 | 15.5 | −3 | 2.1e-12 | 77 / 82 ns |"),
            "| DP# (default) | # | # | # | # | # / # ns |"
        );
        assert_eq!(mask("x-1 {a_b} **yes** 4.5×"), "x-# # # #×");
    }

    #[test]
    fn update_replaces_only_named_blocks() {
        let text = "a\n<!-- bench:begin x -->\nold\n<!-- bench:end x -->\nb\n<!-- bench:begin y -->\nkeep\n<!-- bench:end y -->\n";
        let new = update_blocks(text, &[("x", "new\nlines".into())]).expect("updates");
        assert_eq!(
            new,
            "a\n<!-- bench:begin x -->\nnew\nlines\n<!-- bench:end x -->\nb\n<!-- bench:begin y -->\nkeep\n<!-- bench:end y -->\n"
        );
        assert!(update_blocks(text, &[("z", String::new())]).is_err());
    }

    #[test]
    fn bad_markers_are_errors() {
        for bad in [
            "<!-- bench:begin x -->\n",
            "<!-- bench:end x -->\n",
            "<!-- bench:begin x -->\n<!-- bench:begin y -->\n<!-- bench:end y -->\n<!-- bench:end x -->\n",
            "<!-- bench:begin x -->\n<!-- bench:end y -->\n",
            "<!-- bench:begin x -->\n<!-- bench:end x -->\n<!-- bench:begin x -->\n<!-- bench:end x -->\n",
            "<!-- bench:begin x --> text\n",
        ] {
            assert!(read_blocks(bad).is_err(), "{bad}");
        }
    }
}
