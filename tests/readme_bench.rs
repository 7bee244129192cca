//! The performance page (`docs/performance.md`) is generated: every `<!-- bench:begin NAME -->` block
//! must be in the format of its generator (`mirror bench --markdown`, or a script's
//! template under `scripts/templates/`), numbers aside. Nothing is measured here: the
//! expected format is the rendering of a placeholder report.

use mirror::bench::markdown::{format_differences, read_blocks, update_blocks, with_markers};
use mirror::bench::{BenchReport, SCRIPT_BLOCKS};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Every generated block in generator order: mirror bench's, then the scripts'.
fn expected() -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = BenchReport::placeholder()
        .markdown_blocks("target/release/mirror bench --update-readme docs/performance.md")
        .into_iter()
        .map(|(n, c)| (n.to_string(), c))
        .collect();
    for (name, template) in SCRIPT_BLOCKS {
        let path = format!("{ROOT}/{template}");
        let t = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        v.push((name.to_string(), t.trim_end().to_string()));
    }
    v
}

fn differences(readme: &str) -> Vec<String> {
    match read_blocks(readme) {
        Ok(blocks) => format_differences(&blocks, &expected()),
        Err(e) => vec![e],
    }
}

fn readme() -> String {
    std::fs::read_to_string(format!("{ROOT}/docs/performance.md")).expect("docs/performance.md")
}

#[test]
fn readme_bench_blocks_have_the_generators_format() {
    let d = differences(&readme());
    assert!(
        d.is_empty(),
        "docs/performance.md's generated blocks differ from their generators' format (regenerate with \
         `target/release/mirror bench --update-readme docs/performance.md` and the scripts' \
         `--update-readme docs/performance.md`; do not edit them by hand):\n{}",
        d.join("\n")
    );
}

/// The performance page with block `name`'s content passed through `f`.
fn tamper(name: &str, f: impl Fn(&str) -> String) -> String {
    let text = readme();
    let blocks = read_blocks(&text).expect("blocks");
    let (_, content) = blocks
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no block {name}"));
    update_blocks(&text, &[(name, f(content))]).expect("update")
}

#[test]
fn the_check_rejects_hand_edits() {
    // Other numbers pass: the format check does not compare measurements.
    let renumbered = tamper("bench-calls", |c| c.replace('7', "9").replace('1', "12"));
    assert!(differences(&renumbered).is_empty());
    let cases = [
        (
            "an added row",
            tamper("bench-calls", |c| {
                format!("{c}\n| u by hand, measured once | 12 ns |")
            }),
        ),
        (
            "a renamed label",
            tamper("bench-runs", |c| {
                c.replacen("compiled", "compiled (fast)", 1)
            }),
        ),
        (
            "an extra column",
            tamper("bench-integrators", |c| {
                c.lines()
                    .map(|l| {
                        if l.starts_with('|') {
                            format!("{l} 1 |")
                        } else {
                            l.to_string()
                        }
                    })
                    .collect::<Vec<_>>()
                    .join("\n")
            }),
        ),
        (
            "a typed-in CasADi row",
            tamper("casadi", |c| {
                format!("{c}\n| CasADi by hand | 1 | 2 | 3 | 4 |")
            }),
        ),
        (
            "a changed verdict into prose",
            tamper("bench-targets", |c| c.replacen("**yes**", "yes", 1)),
        ),
        (
            "a dropped provenance line",
            tamper("bench-method", |c| {
                c.lines().skip(1).collect::<Vec<_>>().join("\n")
            }),
        ),
        (
            "a dropped block",
            readme()
                .lines()
                .filter(|l| {
                    !l.contains("bench:begin bench-fusion") && !l.contains("bench:end bench-fusion")
                })
                .collect::<Vec<_>>()
                .join("\n"),
        ),
        (
            "an unknown block",
            format!("{}\n{}", readme(), with_markers("by-hand", "| a | 1 |")),
        ),
        (
            "an unended block",
            format!("{}\n<!-- bench:begin extra -->\n", readme()),
        ),
    ];
    for (what, text) in cases {
        assert!(
            !differences(&text).is_empty(),
            "{what} passed the format check"
        );
    }
}

#[test]
fn the_placeholder_rendering_passes_and_its_blocks_are_distinct() {
    let md = BenchReport::placeholder().to_markdown("mirror bench --markdown");
    let blocks = read_blocks(&md).expect("the command's own output parses");
    let want: Vec<(String, String)> = expected().into_iter().take(blocks.len()).collect();
    assert!(format_differences(&blocks, &want).is_empty());
    assert_eq!(blocks.len(), 8);
}
