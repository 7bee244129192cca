//! The documentation ships with the repository: no file refers to notes outside it, and every
//! "paper-corrections §n" citation names a section of `docs/paper-corrections.md`.

use std::path::{Path, PathBuf};

/// The repository's text files (without `target/` and `.git/`).
fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("readable folder").flatten() {
        let p = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        if p.is_dir() {
            if name != "target" && !name.starts_with('.') {
                files(&p, out);
            }
        } else if std::fs::read_to_string(&p).is_ok() {
            out.push(p);
        }
    }
}

#[test]
fn documentation_is_self_contained_and_citations_resolve() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let page = std::fs::read_to_string(root.join("docs/paper-corrections.md")).expect("page");
    let sections: Vec<u32> = page
        .lines()
        .filter_map(|l| l.strip_prefix("## §"))
        .filter_map(|l| l.split_whitespace().next()?.parse().ok())
        .collect();
    assert_eq!(
        sections,
        (1..=14).collect::<Vec<_>>(),
        "sections §1–§14 in order"
    );
    // Spelled in pieces so that this file does not match itself.
    let outside = ["../", "shared"].concat();
    let old = ["ERR", "ATA"].concat();
    let mut all = Vec::new();
    files(root, &mut all);
    let mut problems = Vec::new();
    let mut citations = 0;
    for p in &all {
        let text = std::fs::read_to_string(p).unwrap();
        let shown = p.strip_prefix(root).unwrap().display();
        if text.contains(&outside) || text.contains(&old) {
            problems.push(format!("{shown}: refers to `{outside}` or `{old}`"));
        }
        for (i, _) in text.match_indices("paper-corrections §") {
            citations += 1;
            // `§3`, `§5–7`, `§3, §5–7`: check every number after each §.
            let rest = &text[i + "paper-corrections ".len()..];
            let cited: String = rest
                .chars()
                .take_while(|c| c.is_ascii_digit() || matches!(c, '§' | '–' | ',' | ' '))
                .collect();
            for n in cited
                .split(|c: char| !c.is_ascii_digit())
                .filter(|s| !s.is_empty())
            {
                let n: u32 = n.parse().unwrap();
                if !sections.contains(&n) {
                    problems.push(format!(
                        "{shown}: cites paper-corrections §{n}, which does not exist"
                    ));
                }
            }
        }
    }
    assert!(citations > 40, "{citations} citations found");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
