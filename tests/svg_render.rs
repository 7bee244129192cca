//! The figures the CLI writes (`paper`, `simulate --plot`, `analyze --plot --static-plot`,
//! `tune --plot`) are SVG that browsers, librsvg and ImageMagick's own renderer draw alike:
//! every line a `<polyline fill="none">` (ImageMagick fills an open polyline black
//! otherwise), opaque lines, no rotated text, no `dy` baseline shifts (ImageMagick ignores
//! them).
//!
//! When `rsvg-convert` (librsvg2-bin) or ImageMagick with its own SVG renderer (MSVG) are
//! installed, each figure is also rendered to PNG: of the SVG's size, mostly white but not
//! blank, and (with ImageMagick) as bright under both renderers. A missing tool skips its part
//! with a printed note, except under `MIRROR_REQUIRE_RENDERERS`, which `.ci/run` sets after
//! installing both (Debian's `librsvg2-bin` and `imagemagick`).

use std::path::{Path, PathBuf};
use std::process::Command;

fn mirror(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_mirror"))
        .args(args)
        .output()
        .expect("the mirror binary runs");
    assert!(
        o.status.code() == Some(0) || o.status.code() == Some(1),
        "mirror {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Every figure the CLI writes, into a fresh folder.
fn figures(dir: &Path) -> Vec<PathBuf> {
    let p = |name: &str| dir.join(name).to_str().expect("UTF-8 path").to_string();
    mirror(&["paper", "--out", &p("paper")]);
    mirror(&[
        "simulate",
        "--scenario",
        "setpoint",
        "--plot",
        &p("setpoint.svg"),
    ]);
    // An early stop: the figure carries its marker in every panel.
    mirror(&[
        "simulate",
        "--scenario",
        "setpoint",
        "--sample-rate-hz",
        "300000",
        "--plot",
        &p("stopped.svg"),
    ]);
    mirror(&["linearize", "--points", "3", "--bode-plot", &p("bode.svg")]);
    mirror(&[
        "analyze",
        "--plot",
        &p("fig5.svg"),
        "--static-plot",
        &p("static.svg"),
    ]);
    mirror(&[
        "tune",
        "--law",
        "flatness_feedback",
        "--bandwidths-hz",
        "5000",
        "--observer-multiples",
        "3",
        "--sample-rate-hz",
        "1e6,2e5",
        "--samples",
        "1",
        "--setpoints-deg",
        "0.5,0",
        "--move-ms",
        "1",
        "--hold-ms",
        "0.5",
        "--plot",
        &p("tune.svg"),
    ]);
    let mut all: Vec<PathBuf> = std::fs::read_dir(dir.join("paper"))
        .expect("paper folder")
        .chain(std::fs::read_dir(dir).expect("folder"))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "svg"))
        .collect();
    all.sort();
    assert_eq!(all.len(), 11, "{all:?}");
    all
}

fn attr(tag: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = tag[start..].find('"')? + start;
    Some(tag[start..end].to_string())
}

/// The SVG's declared size in px.
fn svg_size(svg: &str) -> (u32, u32) {
    let tag = &svg[..svg.find('>').expect("svg tag")];
    let n = |k| attr(tag, k).and_then(|v| v.parse().ok()).expect("size");
    (n("width"), n("height"))
}

fn assert_portable(path: &Path, svg: &str) {
    let name = path.display();
    let polylines = svg.matches("<polyline").count();
    assert!(polylines > 10, "{name}: {polylines} polylines");
    assert_eq!(
        svg.matches("<polyline fill=\"none\"").count(),
        polylines,
        "{name}: a polyline without fill=\"none\""
    );
    assert!(
        !svg.contains("<path"),
        "{name}: a path (not checked for fill)"
    );
    assert!(!svg.contains("rotate("), "{name}: rotated text");
    assert!(!svg.contains(" dy="), "{name}: a dy baseline shift");
    for tag in svg
        .split('<')
        .filter(|t| t.starts_with("polyline ") || t.starts_with("line "))
    {
        assert_eq!(
            attr(tag, "opacity").as_deref(),
            Some("1"),
            "{name}: translucent line <{tag}"
        );
    }
}

/// Width and height from a PNG's IHDR chunk.
fn png_size(png: &[u8]) -> (u32, u32) {
    assert!(
        png.len() > 24 && png.starts_with(b"\x89PNG\r\n\x1a\n"),
        "not a PNG"
    );
    let be = |i: usize| u32::from_be_bytes([png[i], png[i + 1], png[i + 2], png[i + 3]]);
    (be(16), be(20))
}

fn works(cmd: &str, args: &[&str], needle: &str) -> bool {
    Command::new(cmd)
        .args(args)
        .output()
        .is_ok_and(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).contains(needle))
}

/// ImageMagick's command with its own SVG renderer (`MSVG:`), if installed.
fn imagemagick() -> Option<&'static str> {
    ["magick", "convert"]
        .into_iter()
        .find(|c| works(c, &["-version"], "ImageMagick") && works(c, &["-list", "format"], "MSVG"))
}

/// The mean brightness (0 black … 1 white) of a PNG, by ImageMagick.
fn mean(im: &str, png: &Path) -> f64 {
    let o = Command::new(im)
        .arg(png)
        .args(["-format", "%[fx:mean]", "info:"])
        .output()
        .expect("ImageMagick runs");
    String::from_utf8_lossy(&o.stdout)
        .trim()
        .parse()
        .unwrap_or_else(|e| panic!("{}: mean: {e}", png.display()))
}

#[test]
fn figures_are_portable_svg_and_render_alike() {
    let dir = std::env::temp_dir().join(format!("mirror-svg-render-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let svgs = figures(&dir);
    for p in &svgs {
        assert_portable(p, &std::fs::read_to_string(p).expect("SVG"));
    }

    let rsvg = works("rsvg-convert", &["--version"], "rsvg-convert");
    let im = imagemagick();
    // CI installs both and sets MIRROR_REQUIRE_RENDERERS (see .ci/run): there a missing
    // renderer fails the test instead of skipping its part.
    let required = std::env::var_os("MIRROR_REQUIRE_RENDERERS").is_some();
    if !rsvg {
        assert!(
            !required,
            "MIRROR_REQUIRE_RENDERERS: rsvg-convert is not installed"
        );
        println!("note: rsvg-convert (librsvg2-bin) is not installed; its renderings are skipped");
    }
    if im.is_none() {
        assert!(
            !required,
            "MIRROR_REQUIRE_RENDERERS: ImageMagick with MSVG is not installed"
        );
        println!("note: ImageMagick with MSVG is not installed; its renderings are skipped");
    }
    for p in &svgs {
        let size = svg_size(&std::fs::read_to_string(p).expect("SVG"));
        let mut means = Vec::new();
        if rsvg {
            let png = p.with_extension("rsvg.png");
            let o = Command::new("rsvg-convert")
                .arg(p)
                .arg("-o")
                .arg(&png)
                .output()
                .expect("rsvg-convert runs");
            assert!(o.status.success(), "{}: {o:?}", p.display());
            assert_eq!(png_size(&std::fs::read(&png).expect("PNG")), size);
            if let Some(im) = im {
                means.push(("rsvg-convert", mean(im, &png)));
            }
        }
        if let Some(im) = im {
            let png = p.with_extension("im.png");
            let o = Command::new(im)
                .arg(format!("MSVG:{}", p.display()))
                .arg(&png)
                .output()
                .expect("ImageMagick runs");
            assert!(o.status.success(), "{}: {o:?}", p.display());
            assert_eq!(png_size(&std::fs::read(&png).expect("PNG")), size);
            means.push(("ImageMagick", mean(im, &png)));
        }
        for (tool, m) in &means {
            // Lines and text on white: not blank, not filled black.
            assert!(
                (0.85..0.995).contains(m),
                "{}: {tool} mean {m}",
                p.display()
            );
        }
        if let [(_, a), (_, b)] = means[..] {
            assert!((a - b).abs() < 0.02, "{}: means {a} vs {b}", p.display());
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
