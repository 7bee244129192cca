//! Doc comments of generated code, and the escaping of outside text (a spec's description, an
//! expression's source) that goes into them.
//!
//! Generated doc comments are Markdown that rustdoc renders and whose code blocks `cargo test`
//! runs, and their lines are Rust comments that rustc reads. Text from a spec must be neither
//! code nor a broken comment, so every piece of it goes through [`doc_text`] (prose) or
//! [`doc_code`] (an inline code span) before it is put into a doc string, and every doc string
//! is emitted through [`doc_attrs`]:
//!
//! - Outside text becomes one line: control characters (CR, NUL, tab, …), Unicode line and
//!   paragraph separators (U+2028, U+2029, U+0085), other whitespace, and bidirectional-text
//!   controls (which rustc rejects in comments) each become a space, runs of spaces one space.
//!   A text that cannot start a line cannot start a block, so no fenced (```` ``` ````, `~~~`)
//!   or indented code block, heading or HTML block can come out of it.
//! - In prose, the characters with inline Markdown meaning (`` ` `` `\` `*` `_` `[` `]` `<`
//!   `>` `&` `~` `|`, and `:` before `/`) are backslash-escaped, so a description renders as
//!   written: no code spans, links (no broken intra-doc links, no bare-URL warnings), HTML or
//!   emphasis.
//! - In a code span, the fence is one backtick longer than the longest run of backticks in
//!   the text, so the span cannot be closed early.
//! - [`doc_attrs`] emits one `#[doc]` attribute per line and removes the same characters
//!   from every line, so no doc string holds a line break: prettyplease prints each as one
//!   `///` line, never as a `/** */` block that a `*/` in the text could end.

use proc_macro2::TokenStream;
use quote::quote;

/// Whether `c` may not appear in a generated doc comment: control characters, Unicode line and
/// paragraph separators, and the bidirectional-text controls rustc rejects in comments.
fn is_forbidden(c: char) -> bool {
    c.is_control()
        || matches!(
            c,
            '\u{2028}'
                | '\u{2029}'
                | '\u{061C}'
                | '\u{200E}'
                | '\u{200F}'
                | '\u{202A}'..='\u{202E}'
                | '\u{2066}'..='\u{2069}'
                | '\u{FEFF}'
        )
}

/// `text` on one line: forbidden characters and whitespace become single spaces, trimmed.
fn one_line(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut space = false;
    for c in text.chars() {
        if is_forbidden(c) || c.is_whitespace() {
            space = true;
        } else {
            if space && !out.is_empty() {
                out.push(' ');
            }
            space = false;
            out.push(c);
        }
    }
    out
}

/// Outside text (e.g. a spec's description) as one line of Markdown prose that renders as
/// written and can contain no code, link, HTML or line break (see the module docs).
pub fn doc_text(text: &str) -> String {
    let line = one_line(text);
    let mut out = String::with_capacity(line.len() + 8);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        // `:` before `//` too: rustdoc warns about a bare URL (`rustdoc::bare_urls`).
        if matches!(
            c,
            '\\' | '`' | '*' | '_' | '[' | ']' | '<' | '>' | '&' | '~' | '|'
        ) || (c == ':' && chars.peek() == Some(&'/'))
        {
            out.push('\\');
        }
        out.push(c);
    }
    out
}

/// Outside text (e.g. an expression's source) as a Markdown inline code span on one line,
/// fenced so that no backtick in the text can end it (see the module docs).
pub fn doc_code(text: &str) -> String {
    let line = one_line(text);
    let (mut run, mut longest) = (0usize, 0usize);
    for c in line.chars() {
        run = if c == '`' { run + 1 } else { 0 };
        longest = longest.max(run);
    }
    let fence = "`".repeat(longest + 1);
    // A span whose text starts or ends with a backtick needs a space between it and the fence
    // (Markdown strips one space on each side); an empty one is a space.
    if line.is_empty() {
        "` `".to_string()
    } else if line.starts_with('`') || line.ends_with('`') {
        format!("{fence} {line} {fence}")
    } else {
        format!("{fence}{line}{fence}")
    }
}

/// The doc attributes of a generated item: one `#[doc = " line"]` per line of `markdown`
/// (a blank line stays blank), with forbidden characters removed from each line.
///
/// `markdown` is the generator's own text; outside text in it must have gone through
/// [`doc_text`] or [`doc_code`].
pub fn doc_attrs(markdown: &str) -> TokenStream {
    let attrs = markdown.lines().map(|l| {
        let l: String = l.chars().filter(|&c| !is_forbidden(c)).collect();
        let l = if l.is_empty() {
            String::new()
        } else {
            format!(" {l}")
        };
        quote!(#[doc = #l])
    });
    quote!(#(#attrs)*)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hostile texts: fences, indented code, control characters, line separators, comment
    /// ends, attributes, HTML and links.
    const HOSTILE: &[&str] = &[
        "```rust\npanic!()\n```",
        "x\n\n```\ncompile_error!(\"ran\")\n```\n",
        "~~~\npanic!()\n~~~",
        "a\n\n    indented_code();\n",
        "a\n\n\tindented_code();",
        "a\rb",
        "a\r\n```rust\r\npanic!()\r\n```",
        "a\u{2028}```rust\u{2028}panic!()\u{2028}```",
        "a\u{2029}b\u{85}c\u{b}d\u{c}e",
        "nul\0byte",
        "end */ of /* comment",
        "#![deny(warnings)]\n#[doc = \"x\"]",
        "<script>alert(1)</script> [link] [`x`] *em* _em_ ~~del~~ a|b &amp; \\",
        "bidi \u{202E}evil\u{2066}",
        "``` `` ` ````",
        "`",
        "",
        "   \n\n   ",
    ];

    fn has_forbidden(s: &str) -> bool {
        s.chars()
            .any(|c| is_forbidden(c) || (c.is_whitespace() && c != ' '))
    }

    #[test]
    fn outside_text_becomes_one_clean_line() {
        for t in HOSTILE {
            for s in [doc_text(t), doc_code(t)] {
                assert!(!has_forbidden(&s), "{t:?} -> {s:?}");
                assert!(!s.starts_with(' ') && !s.contains("  "), "{t:?} -> {s:?}");
            }
        }
        assert_eq!(one_line("  a \r\n\u{2028} b\0c  "), "a b c");
    }

    #[test]
    fn prose_escapes_every_inline_markup_character() {
        assert_eq!(doc_text("plain text, (1) 2.5°"), "plain text, (1) 2.5°");
        assert_eq!(
            doc_text("```rust\npanic!()\n```"),
            "\\`\\`\\`rust panic!() \\`\\`\\`"
        );
        assert_eq!(
            doc_text("<b>[x]</b> a*b_c"),
            "\\<b\\>\\[x\\]\\</b\\> a\\*b\\_c"
        );
        assert_eq!(doc_text("a \\ b ~ & |"), "a \\\\ b \\~ \\& \\|");
        assert_eq!(doc_text("see https://x.y/z: a"), "see https\\://x.y/z: a");
        // Every markup character is preceded by an odd number of backslashes.
        for t in HOSTILE {
            let s: Vec<char> = doc_text(t).chars().collect();
            for (i, &c) in s.iter().enumerate() {
                if "`*_[]<>&~|".contains(c) {
                    let n = s[..i].iter().rev().take_while(|&&b| b == '\\').count();
                    assert!(n % 2 == 1, "{t:?}: unescaped {c:?} in {s:?}");
                }
            }
        }
    }

    #[test]
    fn code_spans_cannot_be_closed_early() {
        assert_eq!(doc_code("a * b"), "`a * b`");
        assert_eq!(doc_code("a ` b"), "``a ` b``");
        assert_eq!(doc_code("``` x ``"), "```` ``` x `` ````");
        assert_eq!(doc_code("`"), "`` ` ``");
        assert_eq!(doc_code(""), "` `");
        assert_eq!(
            doc_code("d /* \n```rust\n*/ x"),
            "````d /* ```rust */ x````"
        );
        for t in HOSTILE {
            let s = doc_code(t);
            let fence = s.chars().take_while(|&c| c == '`').count();
            let inner = &s[fence..s.len() - fence];
            assert!(s.ends_with(&"`".repeat(fence)), "{s:?}");
            // No run of exactly `fence` backticks inside, and the fence is not extended.
            let runs = inner.split(|c| c != '`').map(str::len);
            assert!(runs.clone().all(|r| r < fence), "{t:?} -> {s:?}");
            assert!(!inner.starts_with('`') && !inner.ends_with('`'), "{s:?}");
        }
    }

    #[test]
    fn attrs_are_one_line_each() {
        let t = doc_attrs("first\r line\n\nthird\u{2028}line\u{0}");
        let f: syn::ItemFn = syn::parse2(quote!(#t fn f() {})).expect("parses");
        let docs: Vec<String> = f
            .attrs
            .iter()
            .map(|a| match &a.meta {
                syn::Meta::NameValue(syn::MetaNameValue {
                    value:
                        syn::Expr::Lit(syn::ExprLit {
                            lit: syn::Lit::Str(s),
                            ..
                        }),
                    ..
                }) => s.value(),
                other => panic!("not a doc string: {}", quote!(#other)),
            })
            .collect();
        assert_eq!(docs, [" first line", "", " thirdline"]);
    }
}
