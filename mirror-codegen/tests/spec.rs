//! Tests of the device spec parser: built-ins, normalisation, expression locations and a
//! table of malformed specs.

use mirror_codegen::spec::*;

/// A valid spec with one key per line, so that cases can replace whole lines.
const BASE: &str = r#"[device]
name = "t"
[geometry]
d = 12e-6
L = 230e-6
[capacitance]
gamma = "d / (L * sin(theta)) * ln(d / (d - L * sin(theta)))"
c0 = 1e-12
[mechanics]
k = 3.9e-6
omega_n = 26500.0
zeta = 0.2
[electrical]
r = 100.0
cp = 3e-7
[operation]
v_bias = 200.0
theta_min_deg = -0.2
theta_max_deg = 2.7
[controller]
kappa = [0.0035, 1.0, 25.0]
k = [1.0, 1.0, 1.0]
sigma = [0.5, 0.5]
"#;

/// BASE with 1-based line `line` replaced by `text` (which may hold several lines).
fn with_line(line: usize, text: &str) -> String {
    BASE.lines()
        .enumerate()
        .map(|(i, l)| if i + 1 == line { text } else { l })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

fn parse_ok(src: &str) -> DeviceSpec {
    match parse_spec(src) {
        Ok(s) => s,
        Err(errors) => {
            let all: Vec<String> = errors.iter().map(|e| e.render("test.toml")).collect();
            panic!("expected a valid spec, got:\n{}", all.join("\n"));
        }
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

#[test]
fn base_is_valid() {
    let s = parse_ok(BASE);
    assert_eq!(s.name, "t");
    assert_eq!(s.capacitance.c0, C0Spec::Value(1e-12));
    assert!(!s.capacitance.normalize);
}

#[test]
fn builtins_parse_in_fixed_order() {
    let names: Vec<&str> = builtin_devices().iter().map(|(n, _)| *n).collect();
    assert_eq!(
        names,
        [
            "rectangular",
            "parallel_plate",
            "partial_electrode",
            "one_sided"
        ]
    );
    for (name, src) in builtin_devices() {
        let spec = parse_ok(src);
        assert_eq!(spec.name, *name, "device.name must match the built-in name");
        assert!(!spec.description.is_empty());
    }
}

#[test]
fn rectangular_matches_table_1() {
    let s = parse_ok(builtin_devices()[0].1);
    let names: Vec<&str> = s.geometry.iter().map(|g| g.name.as_str()).collect();
    assert_eq!(
        names,
        ["W", "L", "l", "d", "eps"],
        "geometry keeps file order"
    );
    assert_eq!(s.geometry_value("W"), Some(500e-6));
    assert_eq!(s.geometry_value("L"), Some(230e-6));
    assert_eq!(s.geometry_value("l"), Some(40e-6));
    assert_eq!(s.geometry_value("d"), Some(12e-6));
    assert_eq!(s.geometry_value("eps"), Some(8.85e-12));
    assert_eq!(
        s.capacitance.gamma.text,
        "d / (L * sin(theta)) * ln((d - 0.5 * l * tan(theta)) / (d - L * sin(theta)))"
    );
    match &s.capacitance.c0 {
        C0Spec::Expr(e) => assert_eq!(e.text, "eps * W * L / d"),
        other => panic!("c0 should be an expression, got {other:?}"),
    }
    let m = s.mechanics;
    assert_eq!(m.k, 3.9e-6);
    assert_eq!(m.omega_n, 26500.0);
    assert_eq!(m.zeta, 0.2);
    assert!(close(m.j, 3.9e-6 / (26500.0 * 26500.0)));
    assert!(close(m.b, 2.0 * 0.2 * 26500.0 * m.j));
    assert_eq!(m.inertia_input, InertiaInput::OmegaN);
    assert_eq!(m.damping_input, DampingInput::Zeta);
    assert_eq!(s.electrical.r, 100.0);
    assert_eq!(s.electrical.cp, 3.0e-7);
    assert_eq!(s.operation.v_bias, 200.0);
    assert!(close(
        s.operation.theta_min,
        -0.2 * std::f64::consts::PI / 180.0
    ));
    assert!(close(
        s.operation.theta_max,
        2.7 * std::f64::consts::PI / 180.0
    ));
    assert_eq!(s.controller.kappa, [0.0035, 1.0, 25.0]);
    assert_eq!(s.controller.k, [1.0, 1.0, 1.0]);
    assert_eq!(s.controller.sigma, Some([0.5, 0.5]));
    assert_eq!(s.controller.c, None);
}

#[test]
fn j_and_b_give_omega_n_and_zeta() {
    let src = with_line(11, "j = 5.0e-15").replace("zeta = 0.2", "b = 6.0e-11");
    let m = parse_ok(&src).mechanics;
    assert_eq!(m.j, 5.0e-15);
    assert_eq!(m.b, 6.0e-11);
    assert!(close(m.omega_n, (3.9e-6f64 / 5.0e-15).sqrt()));
    assert!(close(m.zeta, 6.0e-11 / (2.0 * 5.0e-15 * m.omega_n)));
    assert_eq!(m.inertia_input, InertiaInput::J);
    assert_eq!(m.damping_input, DampingInput::B);
}

#[test]
fn radians_and_zero_damping_and_explicit_c() {
    let src = with_line(18, "theta_min = 0.0")
        .replace("theta_max_deg = 2.7", "theta_max = 0.04")
        .replace("zeta = 0.2", "zeta = 0")
        .replace("sigma = [0.5, 0.5]", "c = [1e5, 2e5, 3e5]");
    let s = parse_ok(&src);
    assert_eq!(s.operation.theta_min, 0.0);
    assert_eq!(s.operation.theta_max, 0.04);
    assert_eq!(s.mechanics.b, 0.0);
    assert_eq!(s.controller.c, Some([1e5, 2e5, 3e5]));
    assert_eq!(s.controller.sigma, None);
}

#[test]
fn dotted_and_inline_tables_parse() {
    let body = BASE
        .replace(
            "[mechanics]\nk = 3.9e-6\nomega_n = 26500.0\nzeta = 0.2\n",
            "",
        )
        .replace("[electrical]\nr = 100.0\ncp = 3e-7\n", "");
    let src = format!(
        "mechanics = {{ k = 3.9e-6, omega_n = 26500.0, zeta = 0.2 }}\n\
         electrical.r = 100.0\nelectrical.cp = 3e-7\n{body}"
    );
    let s = parse_ok(&src);
    assert_eq!(s.mechanics.k, 3.9e-6);
    assert_eq!(s.electrical.r, 100.0);
}

#[test]
fn helpers_keep_file_order() {
    let src = format!("{BASE}[helpers]\nz = \"y * 2\"\ny = \"sin(theta)\"\n");
    let s = parse_ok(&src);
    let names: Vec<&str> = s.helpers.iter().map(|h| h.name.as_str()).collect();
    assert_eq!(names, ["z", "y"]);
    assert_eq!(s.helper("y").map(|e| e.text.as_str()), Some("sin(theta)"));
    assert_eq!(s.helpers[0].loc.line, 25);
}

/// Every char of every expression of every built-in maps to the same char in the file.
#[test]
fn expression_offsets_map_into_the_file() {
    for (_, src) in builtin_devices() {
        let s = parse_ok(src);
        let mut exprs = vec![&s.capacitance.gamma];
        if let C0Spec::Expr(e) = &s.capacitance.c0 {
            exprs.push(e);
        }
        exprs.extend(s.helpers.iter().map(|h| &h.value));
        for e in exprs {
            assert!(e.is_exact());
            for (i, c) in e.text.char_indices() {
                let loc = e.locate(i);
                assert_eq!(src[loc.offset..].chars().next(), Some(c), "{}", e.key);
                let line = src.lines().nth(loc.line - 1).unwrap_or("");
                let col_off: usize = line.chars().take(loc.column - 1).map(char::len_utf8).sum();
                assert_eq!(line[col_off..].chars().next(), Some(c), "{}", e.key);
            }
        }
    }
}

#[test]
fn escaped_literal_and_multiline_strings_are_located() {
    // Basic string with an escape: "d\u0020/ L" decodes to "d / L".
    let src = with_line(7, r#"gamma = "d\u0020/ L""#);
    let g = parse_ok(&src).capacitance.gamma;
    assert_eq!(g.text, "d / L");
    assert_eq!((g.origin.line, g.origin.column), (7, 10));
    let slash = g.locate(2);
    assert_eq!((slash.line, slash.column), (7, 17));
    let esc = g.locate(1);
    assert_eq!(&src[esc.offset..esc.offset + 2], "\\u");
    let l = g.locate(4);
    assert_eq!(&src[l.offset..l.offset + 1], "L");

    // Literal string: exact, no escapes.
    let src = with_line(7, r"gamma = 'd \ L'");
    let g = parse_ok(&src).capacitance.gamma;
    assert_eq!(g.text, r"d \ L");
    assert_eq!((g.locate(4).line, g.locate(4).column), (7, 14));

    // Multi-line basic string with a line-ending backslash.
    let src = with_line(7, "gamma = \"\"\"\nd /\n   (L * \\\n     theta)\"\"\"");
    let g = parse_ok(&src).capacitance.gamma;
    assert_eq!(g.text, "d /\n   (L * theta)");
    assert_eq!((g.origin.line, g.origin.column), (8, 1));
    let lparen = g.locate(g.text.find('(').unwrap_or(0));
    assert_eq!((lparen.line, lparen.column), (9, 4));
    let th = g.locate(g.text.find("theta").unwrap_or(0));
    assert_eq!((th.line, th.column), (10, 6));
    assert_eq!(g.file_span(0..1), g.origin.offset..g.origin.offset + 1);
}

#[test]
fn render_format() {
    let src = with_line(11, "omegan = 26500.0");
    let errors = parse_spec(&src).unwrap_err();
    let e = errors
        .iter()
        .find(|e| e.key == "mechanics.omegan")
        .expect("unknown key reported");
    assert_eq!(
        e.render("dev.toml"),
        "dev.toml:11:1: error: unknown key `omegan` in [mechanics]; did you mean `omega_n`? (key `mechanics.omegan`)"
    );
    assert_eq!(e.span.start, src.find("omegan").unwrap_or(0));
    // The suggestion stands in for "missing `omega_n`": one error, not two.
    assert_eq!(errors.len(), 1, "{errors:?}");
    let typo_table = with_line(9, "[mechanic]");
    assert_eq!(parse_spec(&typo_table).map_err(|e| e.len()).err(), Some(1));
}

#[test]
fn errors_are_collected_and_ordered() {
    let src = with_line(10, "k = -1.0")
        .replace("r = 100.0", "r = \"100\"")
        .replace("sigma = [0.5, 0.5]", "sigma = [0.5, 2.0]");
    let errors = parse_spec(&src).unwrap_err();
    let keys: Vec<&str> = errors.iter().map(|e| e.key.as_str()).collect();
    assert_eq!(keys, ["mechanics.k", "electrical.r", "controller.sigma[1]"]);
    let lines: Vec<usize> = errors.iter().map(|e| e.line).collect();
    assert_eq!(lines, [10, 14, 23]);
}

#[test]
fn load_spec_reports_io_and_spec_errors() {
    let missing = std::path::Path::new("/nonexistent/dir/device.toml");
    match load_spec(missing) {
        Err(SpecLoadError::Io { path, .. }) => assert_eq!(path, missing),
        other => panic!("expected an I/O error, got {other:?}"),
    }
    let dir = std::env::temp_dir().join(format!("mirror-spec-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("bad.toml");
    std::fs::write(&file, with_line(14, "r = 0")).expect("write temp file");
    let err = load_spec(&file).unwrap_err();
    let text = err.to_string();
    assert!(
        text.starts_with(&format!("{}:14:5: error:", file.display())),
        "{text}"
    );
    assert!(text.contains("`electrical.r` must be > 0"), "{text}");
    let good = dir.join("good.toml");
    std::fs::write(&good, BASE).expect("write temp file");
    assert_eq!(load_spec(&good).map(|s| s.name).ok().as_deref(), Some("t"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// (description, source, expected key path, expected line, expected message substring)
type Case = (&'static str, String, &'static str, usize, &'static str);

fn malformed_cases() -> Vec<Case> {
    vec![
        (
            "syntax error",
            with_line(11, "omega_n = = 3"),
            "",
            11,
            "TOML syntax error",
        ),
        (
            "unterminated string",
            with_line(7, "gamma = \"d / L"),
            "",
            7,
            "TOML syntax error",
        ),
        (
            "unknown key",
            with_line(11, "omegan = 26500.0"),
            "mechanics.omegan",
            11,
            "did you mean `omega_n`?",
        ),
        (
            "unknown key, no close match",
            with_line(15, "capacitor = 3e-7"),
            "electrical.capacitor",
            15,
            "known keys: `r`, `cp`",
        ),
        (
            "unknown table",
            with_line(9, "[mechanic]"),
            "mechanic",
            9,
            "did you mean `mechanics`?",
        ),
        (
            "duplicate key",
            with_line(12, "zeta = 0.2\nzeta = 0.3"),
            "mechanics.zeta",
            13,
            "duplicate key",
        ),
        (
            "missing key",
            with_line(10, ""),
            "mechanics.k",
            9,
            "missing key `k`",
        ),
        (
            "missing table",
            BASE.replace("[electrical]\nr = 100.0\ncp = 3e-7\n", "\n\n\n"),
            "electrical",
            1,
            "missing table [electrical]",
        ),
        (
            "wrong type",
            with_line(14, "r = \"100\""),
            "electrical.r",
            14,
            "expected a number, found a string",
        ),
        (
            "wrong type: table",
            format!(
                "electrical = 3\n{}",
                BASE.replace("[electrical]\nr = 100.0\ncp = 3e-7\n", "")
            ),
            "electrical",
            1,
            "expected a table",
        ),
        (
            "wrong type: bool",
            with_line(8, "c0 = 1e-12\nnormalize = \"yes\""),
            "capacitance.normalize",
            9,
            "expected a boolean",
        ),
        (
            "wrong type: datetime",
            with_line(17, "v_bias = 1979-05-27"),
            "operation.v_bias",
            17,
            "found a datetime",
        ),
        (
            "gamma not a string",
            with_line(7, "gamma = 3.0"),
            "capacitance.gamma",
            7,
            "expected an expression string",
        ),
        (
            "empty gamma",
            with_line(7, "gamma = \"  \""),
            "capacitance.gamma",
            7,
            "empty expression",
        ),
        (
            "non-finite",
            with_line(14, "r = nan"),
            "electrical.r",
            14,
            "finite",
        ),
        (
            "integer beyond i64",
            with_line(10, "k = 99999999999999999999"),
            "",
            10,
            "TOML syntax error: integer `99999999999999999999` does not fit in 64 bits",
        ),
        (
            "float literal beyond f64",
            with_line(10, "k = 1e999"),
            "",
            10,
            "TOML syntax error: float `1e999` is beyond the f64 range",
        ),
        (
            "infinite",
            with_line(10, "k = inf"),
            "mechanics.k",
            10,
            "finite",
        ),
        (
            "non-positive k",
            with_line(10, "k = -1.0"),
            "mechanics.k",
            10,
            "must be > 0",
        ),
        (
            "zero J",
            with_line(11, "j = 0"),
            "mechanics.j",
            11,
            "must be > 0",
        ),
        (
            "negative zeta",
            with_line(12, "zeta = -0.1"),
            "mechanics.zeta",
            12,
            "must be >= 0",
        ),
        (
            "negative cp",
            with_line(15, "cp = -1e-9"),
            "electrical.cp",
            15,
            "must be >= 0",
        ),
        (
            "negative bias",
            with_line(17, "v_bias = -5"),
            "operation.v_bias",
            17,
            "must be >= 0",
        ),
        (
            "c0 not positive",
            with_line(8, "c0 = 0"),
            "capacitance.c0",
            8,
            "must be > 0",
        ),
        (
            "absurd magnitude",
            with_line(14, "r = 1e40"),
            "electrical.r",
            14,
            "absurd magnitude",
        ),
        (
            "both alternatives",
            with_line(12, "zeta = 0.2\nb = 1e-10"),
            "mechanics.b",
            13,
            "not both",
        ),
        (
            "neither alternative",
            with_line(11, ""),
            "mechanics.omega_n",
            9,
            "exactly one of `omega_n` or `j`",
        ),
        (
            "both angle forms",
            with_line(19, "theta_max_deg = 2.7\ntheta_max = 0.04"),
            "operation.theta_max_deg",
            19,
            "not both",
        ),
        (
            "no angle",
            with_line(18, ""),
            "operation.theta_min",
            16,
            "exactly one of `theta_min` or `theta_min_deg`",
        ),
        (
            "theta_min >= theta_max",
            with_line(18, "theta_min_deg = 3.0"),
            "operation.theta_max_deg",
            19,
            "must be less than",
        ),
        (
            "theta_min > 0",
            with_line(18, "theta_min_deg = 0.5"),
            "operation.theta_min_deg",
            18,
            "flat position",
        ),
        (
            "theta_max <= 0",
            with_line(19, "theta_max_deg = 0.0")
                .replace("theta_min_deg = -0.2", "theta_min_deg = -2.0"),
            "operation.theta_max_deg",
            19,
            "flat position",
        ),
        (
            "degrees under a rad key",
            with_line(19, "theta_max = 2.7"),
            "operation.theta_max",
            19,
            "write `theta_max_deg = 2.7`",
        ),
        (
            "sigma out of (0,1)",
            with_line(23, "sigma = [0.5, 1.0]"),
            "controller.sigma[1]",
            23,
            "strictly between 0 and 1",
        ),
        (
            "kappa length",
            with_line(21, "kappa = [0.0035, 1.0]"),
            "controller.kappa",
            21,
            "exactly 3 elements",
        ),
        (
            "kappa element type",
            with_line(21, "kappa = [0.0035, \"1\", 25.0]"),
            "controller.kappa[1]",
            21,
            "expected a number",
        ),
        (
            "k not an array",
            with_line(22, "k = 1.0"),
            "controller.k",
            22,
            "expected an array of 3 numbers",
        ),
        (
            "c not positive",
            with_line(23, "sigma = [0.5, 0.5]\nc = [1.0, 0.0, 2.0]"),
            "controller.c[1]",
            24,
            "must be > 0",
        ),
        (
            "no gains",
            with_line(23, ""),
            "controller.sigma",
            20,
            "missing gains",
        ),
        (
            "name is a keyword",
            with_line(2, "name = \"type\""),
            "device.name",
            2,
            "Rust keyword",
        ),
        (
            "name not an identifier",
            with_line(2, "name = \"my-mirror\""),
            "device.name",
            2,
            "not a Rust identifier",
        ),
        (
            "name not ASCII",
            with_line(2, "name = \"miroir_é\""),
            "device.name",
            2,
            "not ASCII",
        ),
        (
            "name not snake_case",
            with_line(2, "name = \"MyMirror\""),
            "device.name",
            2,
            "try `mymirror`",
        ),
        (
            "missing name",
            with_line(2, "description = \"x\""),
            "device.name",
            1,
            "missing key `name`",
        ),
        (
            "reserved geometry name",
            with_line(4, "d = 12e-6\ntheta = 1.0"),
            "geometry.theta",
            5,
            "reserved",
        ),
        (
            "function as geometry name",
            with_line(4, "d = 12e-6\nsqrt = 1.0"),
            "geometry.sqrt",
            5,
            "function `sqrt`",
        ),
        (
            "keyword as geometry name",
            with_line(4, "d = 12e-6\nfn = 1.0"),
            "geometry.fn",
            5,
            "Rust keyword",
        ),
        (
            "geometry as expression",
            with_line(4, "d = \"2 * L\""),
            "geometry.d",
            4,
            "put expressions in [helpers]",
        ),
        (
            "helper as number",
            format!("{BASE}[helpers]\nh = 2.0\n"),
            "helpers.h",
            25,
            "put numbers in [geometry]",
        ),
        (
            "helper shadows geometry",
            format!("{BASE}[helpers]\nd = \"2 * L\"\n"),
            "helpers.d",
            25,
            "already defined in [geometry] at line 4",
        ),
    ]
}

#[test]
fn malformed_specs_give_specific_errors() {
    let cases = malformed_cases();
    assert!(cases.len() >= 15);
    let mut failures = Vec::new();
    for (what, src, key, line, needle) in &cases {
        let errors = match parse_spec(src) {
            Ok(_) => {
                failures.push(format!("{what}: parsed without error"));
                continue;
            }
            Err(e) => e,
        };
        assert!(!errors.is_empty(), "{what}: empty error list");
        let rendered: Vec<String> = errors.iter().map(|e| e.render("case.toml")).collect();
        let hit = errors
            .iter()
            .any(|e| e.key == *key && e.line == *line && e.message.contains(needle));
        if !hit {
            failures.push(format!(
                "{what}: wanted key `{key}` line {line} containing {needle:?}; got:\n  {}",
                rendered.join("\n  ")
            ));
        }
        let mut sorted = errors.clone();
        sorted.sort_by_key(|e| e.span.start);
        assert_eq!(sorted, errors, "{what}: errors must be ordered by position");
        for e in &errors {
            assert!(
                e.line >= 1 && e.column >= 1,
                "{what}: positions are 1-based"
            );
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

/// Garbage of many shapes never panics and always yields at least one error.
#[test]
fn arbitrary_input_never_panics() {
    let inputs = [
        "",
        "\u{0}",
        "[",
        "= 3",
        "a = [1, [2, {x = 3}]]",
        "[device]\nname = 3",
        "[[device]]\nname = \"x\"",
        "device = [1, 2]",
        "[capacitance]\ngamma = \"\"\"\n\"\"\"",
        "[operation]\ntheta_min_deg = 1e308\ntheta_max_deg = -1e308",
        "[mechanics]\nk = 1e-300\nj = 1e-300\nb = 1e300",
        "[geometry]\n\"a b\" = 1\n\"\" = 2\n\"é\" = 3",
        "[controller]\nkappa = []\nk = [[1]]\nsigma = {a = 1}\nc = \"1\"",
    ];
    for src in inputs {
        let errors = parse_spec(src).expect_err("garbage must not parse");
        assert!(!errors.is_empty());
        for e in &errors {
            let _ = e.render("g.toml");
        }
    }
    let truncated = builtin_devices()[0].1;
    for cut in (0..truncated.len()).step_by(7) {
        if truncated.is_char_boundary(cut) {
            let _ = parse_spec(&truncated[..cut]);
        }
    }
}

/// The paper's layout written as `[[electrode]]` tables instead of the shorthand.
fn layout(fixed: &str) -> String {
    BASE.replace(
        "[capacitance]\ngamma = \"d / (L * sin(theta)) * ln(d / (d - L * sin(theta)))\"\nc0 = 1e-12\n",
        &format!(
            "[[electrode]]\nname = \"positive\"\ndrive = \"amplifier\"\n\
             gamma = \"d / (L * sin(theta)) * ln(d / (d - L * sin(theta)))\"\nc0 = 1e-12\n{fixed}"
        ),
    )
    .replace("v_bias = 200.0\n", "")
}

#[test]
fn shorthand_desugars_into_the_paper_layout() {
    let s = parse_ok(BASE);
    assert_eq!(s.electrodes.len(), 2);
    assert_eq!(s.electrodes[0].name, "positive");
    assert_eq!(s.electrodes[0].drive, Drive::Amplifier);
    assert_eq!(s.electrodes[0].shape, ElectrodeShape::Gamma);
    assert_eq!(s.electrodes[1].drive, Drive::Fixed(200.0));
    assert_eq!(
        s.electrodes[1].shape,
        ElectrodeShape::MirrorOf("positive".into())
    );
    assert_eq!(s.bias_key(), "operation.v_bias");
    // Written out, the same layout: the same electrodes, bias and capacitance model.
    let l = parse_ok(&layout(
        "[[electrode]]\nname = \"negative\"\ndrive = \"fixed\"\nvoltage = 200.0\nmirror_of = \"positive\"\n",
    ));
    assert_eq!(
        l.electrodes
            .iter()
            .map(|e| (&e.name, e.drive, &e.shape))
            .collect::<Vec<_>>(),
        s.electrodes
            .iter()
            .map(|e| (&e.name, e.drive, &e.shape))
            .collect::<Vec<_>>()
    );
    assert_eq!(l.operation, s.operation);
    assert_eq!(l.capacitance.gamma.text, s.capacitance.gamma.text);
    assert_eq!(l.capacitance.gamma.key, "electrode[0].gamma");
    assert_eq!(l.bias_key(), "electrode[1].voltage");
    // One-sided: no fixed electrode, V_B = 0, and the range may start above 0.
    let o = parse_ok(&layout("").replace("theta_min_deg = -0.2", "theta_min_deg = 0.5"));
    assert_eq!(o.electrodes.len(), 1);
    assert_eq!(o.operation.v_bias, 0.0);
    assert!(o.fixed_electrode().is_none());
}

#[test]
fn layout_errors_are_located_with_suggestions() {
    let fixed = "[[electrode]]\nname = \"negative\"\ndrive = \"fixed\"\nvoltage = 200.0\nmirror_of = \"positive\"\n";
    let cases: [(String, &str, &str); 5] = [
        (
            layout(&fixed.replace("positive\"\n", "positiv\"\n")),
            "electrode[1].mirror_of",
            "names an unknown electrode; did you mean `positive`?",
        ),
        (
            layout(&fixed.replace(
                "drive = \"fixed\"\nvoltage = 200.0",
                "drive = \"amplifier\"",
            )),
            "electrode[1].drive",
            "exactly one amplifier electrode is allowed until a control law supports more",
        ),
        (
            layout(&fixed.replace("voltage = 200.0\n", "")),
            "electrode[1].voltage",
            "missing key `voltage`",
        ),
        (
            layout(fixed).replace(
                "[mechanics]",
                "[capacitance]\ngamma = \"theta\"\nc0 = 1e-12\n[mechanics]",
            ),
            "capacitance",
            "give either [capacitance]",
        ),
        (
            layout(&fixed.replace("drive = \"fixed\"", "drive = \"fixd\"")),
            "electrode[1].drive",
            "unknown drive `fixd`; did you mean `fixed`?",
        ),
    ];
    for (src, key, msg) in cases {
        let errors = parse_spec(&src).expect_err("invalid");
        let e = &errors[0];
        assert_eq!(e.key, key, "{errors:?}");
        assert!(e.message.contains(msg), "{}", e.message);
        // Located at the offending key's line.
        let line = src.lines().nth(e.line - 1).expect("line");
        let leaf = key.rsplit('.').next().unwrap_or(key);
        assert!(
            line.contains(leaf) || line.contains("[["),
            "{key}: line {} `{line}`",
            e.line
        );
    }
}

#[test]
fn spec_from_tree_reports_errors_at_the_callers_spans() {
    use mirror_codegen::spec::tree::{Key, Node, Raw};
    let key = |name: &str, at: usize| Key {
        name: name.into(),
        span: Some(at..at + 1),
    };
    let node = |value: Raw, at: usize| Node {
        span: Some(at..at + 1),
        value,
    };
    let device = Raw::Table(vec![
        (key("name", 11), node(Raw::Int(5), 12)),
        (key("descripton", 13), node(Raw::Str("x".into()), 14)),
    ]);
    let errors = spec_from_tree(Raw::Table(vec![(key("device", 10), node(device, 10))]))
        .expect_err("an incomplete spec");
    let at = |k: &str| {
        errors
            .iter()
            .find(|e| e.key == k)
            .unwrap_or_else(|| panic!("no error at {k}: {errors:#?}"))
    };
    assert_eq!(at("device.name").span, 12..13);
    assert!(at("device.name").message.contains("string"), "{errors:#?}");
    assert_eq!(at("device.descripton").span, 13..14);
    assert!(
        at("device.descripton")
            .message
            .contains("did you mean `description`?"),
        "{errors:#?}"
    );
    // The missing tables are blamed on the root; errors come in span order; no text, no line.
    assert!(errors.iter().any(|e| e.key == "capacitance"), "{errors:#?}");
    assert!(errors
        .windows(2)
        .all(|w| w[0].span.start <= w[1].span.start));
    assert!(errors.iter().all(|e| (e.line, e.column) == (1, 1)));
}
