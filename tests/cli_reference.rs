//! `docs/cli.md`, the command-line reference, is every command's `--help` as the binary prints
//! it, so the two cannot drift: this test regenerates the page and compares it with the
//! committed one (`MIRROR_BLESS_DOCS=1 cargo test --test cli_reference` rewrites it after a
//! change to the options). It also holds every relative link of the README and of `docs/` to
//! a file that exists.

use std::path::Path;
use std::process::Command;

/// Every subcommand, in the order of `mirror --help`.
const COMMANDS: [&str; 12] = [
    "check",
    "eval",
    "simulate",
    "paper",
    "analyze",
    "linearize",
    "explain",
    "generate",
    "robust",
    "tune",
    "bench",
    "laws",
];

fn help(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_mirror"))
        .args(args)
        .env("COLUMNS", "100")
        .output()
        .expect("the mirror binary runs");
    assert!(o.status.success(), "mirror {args:?}: {o:?}");
    String::from_utf8(o.stdout).expect("UTF-8 help")
}

fn page() -> String {
    let mut s = String::from(
        "# Command-line reference\n\n\
         Every command's `--help`, as `mirror` prints it (generated: `MIRROR_BLESS_DOCS=1 cargo \
         test --test cli_reference` rewrites this page, and the test fails when it and the \
         binary disagree). The README's *Commands* table says what each is for; the exit \
         codes at the end of each are the same for all.\n\n",
    );
    s.push_str("## `mirror`\n\n```text\n");
    s.push_str(help(&["--help"]).trim_end());
    s.push_str("\n```\n");
    for c in COMMANDS {
        s.push_str(&format!("\n## `mirror {c}`\n\n```text\n"));
        s.push_str(help(&[c, "--help"]).trim_end());
        s.push_str("\n```\n");
    }
    s
}

#[test]
fn the_cli_reference_is_the_binarys_help() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/cli.md");
    let want = page();
    if std::env::var_os("MIRROR_BLESS_DOCS").is_some() {
        std::fs::write(&path, &want).expect("write docs/cli.md");
        return;
    }
    let have = std::fs::read_to_string(&path).expect("docs/cli.md is committed");
    if have != want {
        let line = have
            .lines()
            .zip(want.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(have.lines().count().min(want.lines().count()));
        panic!(
            "docs/cli.md differs from the binary's --help from line {} on \
             (MIRROR_BLESS_DOCS=1 cargo test --test cli_reference rewrites it):\n  page:   {:?}\n  binary: {:?}",
            line + 1,
            have.lines().nth(line),
            want.lines().nth(line)
        );
    }
    // The page's commands are exactly the ones the binary lists, in its order.
    let top = help(&["--help"]);
    let listed: Vec<&str> = top
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .collect();
    assert_eq!(listed, COMMANDS, "`mirror --help` lists other commands");
}

/// The relative links `[text](target)` of a Markdown text (no URLs, no in-page anchors).
fn relative_links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        let Some(end) = rest.find(')') else { break };
        let target = rest[..end].split('#').next().unwrap_or("").trim();
        // A path: a file name with an extension or a folder (`γ[k](0)` in math is not).
        let path_like = (target.contains('.') || target.ends_with('/')) && !target.contains(' ');
        if path_like && !target.contains("://") && !target.starts_with("mailto:") {
            out.push(target.to_string());
        }
        rest = &rest[end..];
    }
    out
}

#[test]
fn every_relative_link_of_the_docs_resolves() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut pages = vec![root.join("README.md"), root.join("ARCHITECTURE.md")];
    // docs/ and its folders (docs/decisions/), in a fixed order.
    let mut dirs = vec![root.join("docs")];
    while let Some(dir) = dirs.pop() {
        let mut entries: Vec<_> = std::fs::read_dir(&dir)
            .expect("a docs folder")
            .flatten()
            .map(|e| e.path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "md") {
                pages.push(p);
            }
        }
    }
    let mut broken = Vec::new();
    let mut n = 0;
    for p in &pages {
        let text = std::fs::read_to_string(p).expect("readable page");
        let dir = p.parent().expect("a folder");
        for l in relative_links(&text) {
            n += 1;
            if !dir.join(&l).exists() {
                broken.push(format!("{}: {l}", p.strip_prefix(root).unwrap().display()));
            }
        }
    }
    assert!(n > 0, "no links found");
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}
