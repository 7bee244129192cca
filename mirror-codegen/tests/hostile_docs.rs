//! Spec text never becomes code (issue 13, class 2): for a corpus of hostile descriptions and
//! comments inside γ, every generated module parses, and the Markdown of every doc comment in
//! it holds no code block (so rustdoc finds no doc test), no control character and no line
//! separator. `tests/no-std` compiles `hostile.toml` and runs its (absent) doc tests, and
//! `tests/macro_options.rs` takes it through the macros.

use mirror_codegen::{
    builtin_devices, derive_for, emit_module, parse_spec, Builder, ModuleOptions,
};
use mirror_symbolic::FloatTy;

/// Hostile texts: code fences (```, ~~~, with and without a language), indented code (4
/// spaces, a tab), raw control characters, Unicode line breaks, comment delimiters,
/// attributes, HTML, links and URLs.
const HOSTILE: &[&str] = &[
    "```rust\ncompile_error!(\"ran\");\n```",
    "text\n\n```\npanic!();\n```\n",
    "~~~\npanic!();\n~~~",
    "  ```rust\n  panic!();\n  ```",
    "text\n\n    indented_code();\n",
    "text\n\n\tindented_code();",
    "text\n\n        deeply_indented();\n\nafter",
    "bare\rCR\r\n```rust\r\npanic!();\r\n```",
    "U+2028\u{2028}```rust\u{2028}panic!();\u{2028}```",
    "U+2029\u{2029}    code();\u{2029}U+0085\u{85}    code();",
    "NUL\0byte, bell\u{7}, escape\u{1b}[31m, vertical\u{b}tab, form\u{c}feed, del\u{7f}",
    "bidi \u{202E}override\u{202C} \u{2066}isolate\u{2069} \u{200F}mark",
    "end */ of /* comment /** doc */",
    "#![deny(warnings)]\n#[doc = \"x\"]\n#![no_std]",
    "<script>alert(1)</script> <!-- comment [link] [`x`] [x](y) *em* _em_ ~~del~~ a|b &amp; \\",
    "https://example.com/bare www.example.com <https://example.com/auto>",
    "``` `` ` ```` `",
    "`",
    "\n\n\n",
    "",
];

/// A rectangular device with this description.
fn with_description(src: &str, text: &str) -> String {
    let line = "description = \"Rectangular electrostatic torsional micro-mirror (paper section 4, Table 1)\"";
    assert!(src.contains(line));
    src.replace(line, &format!("description = {}", toml_string(text)))
}

/// A rectangular device whose γ holds `/* text */`.
fn with_gamma_comment(src: &str, text: &str) -> String {
    let start = "gamma = \"d / (L * sin(theta))";
    assert!(src.contains(start));
    let commented = format!("gamma = \"d /* {} */ / (L * sin(theta))", toml_escape(text));
    src.replace(start, &commented)
}

/// `s` as a TOML basic string, every control character escaped.
fn toml_string(s: &str) -> String {
    format!("\"{}\"", toml_escape(s))
}

/// `s` escaped for a TOML basic string.
fn toml_escape(s: &str) -> String {
    let mut o = String::new();
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if c.is_control() => o.push_str(&format!("\\u{:04X}", c as u32)),
            c => o.push(c),
        }
    }
    o
}

/// The doc strings of every item, attribute by attribute, from the parsed file.
fn docs(file: &syn::File) -> Vec<Vec<String>> {
    fn doc_of(attrs: &[syn::Attribute]) -> Vec<String> {
        attrs
            .iter()
            .filter(|a| a.path().is_ident("doc"))
            .map(|a| match &a.meta {
                syn::Meta::NameValue(syn::MetaNameValue {
                    value:
                        syn::Expr::Lit(syn::ExprLit {
                            lit: syn::Lit::Str(s),
                            ..
                        }),
                    ..
                }) => s.value(),
                _ => panic!("a #[doc] that is not a string"),
            })
            .collect()
    }
    fn walk(items: &[syn::Item], out: &mut Vec<Vec<String>>) {
        for item in items {
            let attrs: &[syn::Attribute] = match item {
                syn::Item::Mod(m) => {
                    if let Some((_, inner)) = &m.content {
                        walk(inner, out);
                    }
                    &m.attrs
                }
                syn::Item::Fn(f) => &f.attrs,
                syn::Item::Const(c) => &c.attrs,
                syn::Item::Struct(s) => &s.attrs,
                syn::Item::Impl(i) => &i.attrs,
                syn::Item::Static(s) => &s.attrs,
                _ => &[],
            };
            out.push(doc_of(attrs));
        }
    }
    let mut out = vec![doc_of(&file.attrs)];
    walk(&file.items, &mut out);
    out
}

/// Why this doc comment could hold a code block, a line break or a forbidden character.
fn doc_problem(lines: &[String]) -> Option<String> {
    for l in lines {
        if l.contains('\n') {
            return Some(format!("a line break inside one #[doc]: {l:?}"));
        }
        if let Some(c) = l.chars().find(|&c| {
            c.is_control()
                || matches!(c, '\u{2028}' | '\u{2029}' | '\u{202A}'..='\u{202E}' | '\u{2066}'..='\u{2069}')
        }) {
            return Some(format!("character {c:?} in {l:?}"));
        }
        // rustdoc strips the common leading space, so the Markdown line is `l[1..]`.
        let md = l.strip_prefix(' ').unwrap_or(l);
        let trimmed = md.trim_start_matches(' ');
        let indent = md.len() - trimmed.len();
        if indent >= 4 || trimmed.starts_with('\t') {
            return Some(format!("an indented (code) line: {l:?}"));
        }
        if trimmed.starts_with("```") || trimmed.starts_with("~~~") {
            return Some(format!("a code fence: {l:?}"));
        }
    }
    None
}

/// Every problem in a generated file, one message each.
fn problems(code: &str) -> Vec<String> {
    let file = match syn::parse_file(code) {
        Ok(f) => f,
        Err(e) => return vec![format!("does not parse: {e}")],
    };
    let mut out: Vec<String> = docs(&file).iter().filter_map(|d| doc_problem(d)).collect();
    // Nothing outside doc strings carries the text: no attribute other than the generator's.
    for bad in ["#![", "compile_error", "panic!", "indented_code", "<script"] {
        let outside: String = code
            .lines()
            .filter(|l| !l.trim_start().starts_with("///"))
            .collect();
        if outside.contains(bad) {
            out.push(format!("`{bad}` outside doc comments"));
        }
    }
    out
}

fn all_options() -> Vec<ModuleOptions> {
    let mut v = Vec::new();
    for float in [FloatTy::F64, FloatTy::F32] {
        for no_std in [false, true] {
            v.push(ModuleOptions {
                float,
                no_std,
                ..ModuleOptions::default()
            });
        }
    }
    v
}

#[test]
fn the_checker_finds_code_blocks_in_unescaped_text() {
    // The check is not vacuous: the texts themselves, as doc lines, fail it.
    let failing = HOSTILE
        .iter()
        .filter(|t| {
            let lines: Vec<String> = t.split('\n').map(|l| format!(" {l}")).collect();
            doc_problem(&lines).is_some()
        })
        .count();
    assert!(
        failing >= 13,
        "only {failing} hostile texts are caught unescaped"
    );
}

#[test]
fn hostile_descriptions_never_become_code() {
    let rect = builtin_devices()[0].1;
    let mut bad = Vec::new();
    for opts in all_options() {
        let mut d = derive_for(&parse_spec(rect).expect("spec"), &opts).expect("design");
        for t in HOSTILE {
            // The description does not enter the design, so the spec is re-parsed (the TOML
            // decoding is part of the path) and only the emission repeated.
            let spec = parse_spec(&with_description(rect, t)).expect("hostile spec parses");
            assert_eq!(&spec.description, t, "TOML decodes the text unchanged");
            d.spec.description = spec.description;
            let code = emit_module(&d, &opts).expect("emits");
            for p in problems(&code) {
                bad.push(format!("{opts:?}, description {t:?}: {p}"));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn hostile_comments_in_gamma_never_become_code() {
    let rect = builtin_devices()[0].1;
    let opts = ModuleOptions::default();
    let (mut bad, mut derived) = (Vec::new(), 0);
    for t in HOSTILE.iter().filter(|t| !t.contains("*/")) {
        let src = with_gamma_comment(rect, t);
        let spec = parse_spec(&src).expect("hostile spec parses");
        assert!(
            spec.capacitance.gamma.text.contains(t),
            "{}",
            spec.capacitance.gamma.text
        );
        let d = match derive_for(&spec, &opts) {
            Ok(d) => d,
            // The expression parser may reject some comments; that is not code either.
            Err(_) => continue,
        };
        derived += 1;
        let code = emit_module(&d, &opts).expect("emits");
        for p in problems(&code) {
            bad.push(format!("γ comment {t:?}: {p}"));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    assert!(derived >= 15, "only {derived} commented γ were accepted");
}

#[test]
fn the_hostile_device_through_the_builder() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hostile_docs");
    let _ = std::fs::remove_dir_all(&dir);
    let hostile = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/no-std/hostile.toml");
    let path = Builder::new()
        .device(hostile)
        .out_dir(&dir)
        .cargo_directives(false)
        .compile()
        .expect("the hostile device is a valid device");
    let code = std::fs::read_to_string(path).expect("written");
    assert_eq!(problems(&code), Vec::<String>::new());
    // The text is still there, as prose.
    assert!(code.contains("became a doc test"));
    assert!(code.contains("pub mod hostile_text"));
}
