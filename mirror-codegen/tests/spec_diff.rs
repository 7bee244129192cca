//! Generated code diffs like its spec: the spec's parameters and the gains are the module's
//! named consts and the bodies name them, so changing one σ or κ changes the consts that
//! hold the values (and nothing that only uses them by name).

use mirror_codegen::{builtin_devices, derive_for, emit_module, parse_spec, ModuleOptions};
use mirror_symbolic::FloatTy;

/// The built-in rectangular device's spec text.
fn rectangular() -> &'static str {
    builtin_devices()
        .iter()
        .find(|(n, _)| *n == "rectangular")
        .expect("built-in rectangular")
        .1
}

/// The module generated from `src`.
fn module(src: &str, opts: &ModuleOptions) -> String {
    let spec = parse_spec(src).expect("spec");
    let d = derive_for(&spec, opts).expect("design");
    emit_module(&d, opts).expect("emits")
}

/// The lines that differ between two modules, as (line number, old, new); the modules must
/// have the same number of lines (a change of structure is a failure in itself).
fn changed_lines(a: &str, b: &str) -> Vec<(usize, String, String)> {
    let (la, lb): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    assert_eq!(
        la.len(),
        lb.len(),
        "the change altered the module's structure ({} → {} lines)",
        la.len(),
        lb.len()
    );
    la.iter()
        .zip(&lb)
        .enumerate()
        .filter(|(_, (x, y))| x != y)
        .map(|(i, (x, y))| (i + 1, x.to_string(), y.to_string()))
        .collect()
}

/// The line range (1-based, inclusive) of the item `pub const NAME` in `code`.
fn const_item(code: &str, name: &str) -> (usize, usize) {
    let lines: Vec<&str> = code.lines().collect();
    let head = format!("pub const {name}:");
    let start = lines
        .iter()
        .position(|l| l.trim_start().starts_with(&head))
        .unwrap_or_else(|| panic!("no `{head}` in the module"));
    let end = (start..lines.len())
        .find(|&i| lines[i].trim_end().ends_with(';'))
        .expect("const item ends");
    (start + 1, end + 1)
}

/// Changes `from` to `to` in the rectangular spec and checks that the generated module
/// changes in at most `max_lines` lines, all inside the consts `names`.
fn assert_change_is_in_consts(
    from: &str,
    to: &str,
    names: &[&str],
    max_lines: usize,
    opts: &ModuleOptions,
) {
    let src = rectangular();
    assert!(src.contains(from), "`{from}` not in the rectangular spec");
    let before = module(src, opts);
    let after = module(&src.replace(from, to), opts);
    let changed = changed_lines(&before, &after);
    let show = changed
        .iter()
        .map(|(n, a, b)| format!("{n}:\n- {a}\n+ {b}"))
        .collect::<Vec<_>>()
        .join("\n");
    assert!(
        !changed.is_empty(),
        "`{from}` → `{to}` changed nothing in the module"
    );
    assert!(
        changed.len() <= max_lines,
        "`{from}` → `{to}` changed {} lines (at most {max_lines} expected):\n{show}",
        changed.len()
    );
    let ranges: Vec<(usize, usize)> = names.iter().map(|n| const_item(&after, n)).collect();
    for (n, a, b) in &changed {
        assert!(
            ranges.iter().any(|&(lo, hi)| (lo..=hi).contains(n)),
            "`{from}` → `{to}` changed line {n}, outside the consts {names:?}:\n- {a}\n+ {b}\n\
             all changes:\n{show}"
        );
    }
}

#[test]
fn a_sigma_change_changes_only_the_gain_consts() {
    // σ_z1 enters the gains alone: at most the three lines of GAINS' values change.
    for opts in [
        ModuleOptions::default(),
        ModuleOptions {
            float: FloatTy::F32,
            no_std: true,
            ..ModuleOptions::default()
        },
    ] {
        assert_change_is_in_consts(
            "sigma = [0.5, 0.5]",
            "sigma = [0.4, 0.5]",
            &["GAINS"],
            3,
            &opts,
        );
    }
}

#[test]
fn a_kappa_change_changes_only_kappa_and_the_gains() {
    // κ1 bounds z1 (the Lyapunov function names it as KAPPA[0]) and enters (18), so the
    // gains follow: KAPPA's line and at most GAINS' three value lines.
    assert_change_is_in_consts(
        "kappa = [0.0035, 1.0, 25.0]",
        "kappa = [0.003, 1.0, 25.0]",
        &["KAPPA", "GAINS"],
        4,
        &ModuleOptions::default(),
    );
}

#[test]
fn a_parameter_change_changes_its_const_and_what_depends_on_it() {
    // The bias V_B is a named const of the plant and the law: its own line changes, and
    // the gains that (26) ties to max|g2| (which V_B does not enter) do not.
    assert_change_is_in_consts(
        "v_bias = 200.0",
        "v_bias = 190.0",
        &["V_B"],
        1,
        &ModuleOptions::default(),
    );
}
