//! `std` outputs: trace recorder, CSV, JSON summary and the SVG figure.
#![cfg(feature = "std")]

mod common;

use common::{Backstepping, Mirror, DEG};
use mirror_runtime::plot::{panels_svg, response_svg, Panel};
use mirror_runtime::trace::{summary_json, summary_value, Trace, CSV_HEADER};
use mirror_runtime::{simulate, Scan, SimOptions, Start};

fn run() -> (Trace, mirror_runtime::SimResult) {
    let m = Mirror::paper();
    let c = Backstepping::paper(m);
    let r = Scan::new(2.5 * DEG, 20e-3);
    let o = SimOptions {
        start: Start::Precharge,
        output_interval: 2e-5,
        ..SimOptions::new(2e-3)
    };
    let mut tr = Trace::new();
    let res = simulate(&m, &c, &r, &o, &mut tr).unwrap();
    (tr, res)
}

#[test]
fn trace_samples_on_the_grid() {
    let (tr, res) = run();
    assert_eq!(tr.len(), 101);
    assert_eq!(res.metrics.samples, 101);
    for (k, s) in tr.samples.iter().enumerate() {
        assert!((s.t - 2e-5 * k as f64).abs() < 1e-15);
        assert!((s.theta - s.yd).abs() < 1e-8);
    }
}

#[test]
fn csv_has_header_and_rows() {
    let (tr, _) = run();
    let csv = tr.to_csv_string();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("t_s,theta_rad,omega_rad_s,vap_v,yd_rad,u_v,z1_rad,z2_rad_s,z3_v2")
    );
    assert_eq!(
        CSV_HEADER,
        "t_s,theta_rad,omega_rad_s,vap_v,yd_rad,u_v,z1_rad,z2_rad_s,z3_v2"
    );
    let rows: Vec<_> = lines.collect();
    assert_eq!(rows.len(), tr.len());
    assert!(rows.iter().all(|r| r.split(',').count() == 9));
    let last: Vec<f64> = rows[100].split(',').map(|v| v.parse().unwrap()).collect();
    assert!((last[0] - 2e-3).abs() < 1e-15);
}

#[test]
fn json_summary_keys() {
    let (_, res) = run();
    let v = summary_value(&res);
    for key in [
        "stop_reason",
        "t_final",
        "x0",
        "x_final",
        "z0",
        "z0_inside",
        "alpha2_0",
        "kappa",
        "metrics",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["stop_reason"], "completed");
    assert_eq!(v["kappa"][2], 25.0);
    let m = &v["metrics"];
    for key in [
        "max_abs_error",
        "rms_error",
        "theta",
        "omega",
        "vap",
        "u",
        "max_abs_z",
        "max_z_over_kappa",
        "barrier_violated",
        "stats",
    ] {
        assert!(m.get(key).is_some(), "missing metrics.{key}");
    }
    assert!(m["stats"]["rhs_evals"].as_u64().unwrap() > 0);
    assert!(m["theta"]["max"].as_f64().unwrap() > 0.0);
    let text = summary_json(&res);
    let back: serde_json::Value = serde_json::from_str(&text).unwrap();
    // (serde_json's default float parsing is not round-trip exact, so compare structure.)
    assert_eq!(back["stop_reason"], "completed");
    let keys = |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    assert_eq!(keys(&back), keys(&v));
    assert_eq!(keys(&back["metrics"]), keys(&v["metrics"]));
}

#[test]
fn svg_figure_is_written() {
    let (tr, _) = run();
    let svg = response_svg(&tr, "test device: a scan", [0.0035, 1.0, 25.0], None).unwrap();
    assert!(svg.starts_with("<svg"));
    assert!(svg.contains("<polyline") || svg.contains("<path"));
    for t in [
        "test device: a scan",
        "(a) tilt angle",
        "(b) tracking error",
        "(c) angular velocity",
        "(d) actuation voltage",
        "(e) control signal",
        "(f) barrier errors (log scale)",
        "barrier |z_i| = kappa_i",
    ] {
        assert!(svg.contains(t), "missing {t}");
    }
    assert!(!svg.contains("stopped:"));
    assert!(svg.len() > 10_000, "{} bytes", svg.len());
    let stopped = response_svg(&tr, "", [0.0035, 1.0, 25.0], Some((1e-3, "non_finite"))).unwrap();
    assert_eq!(stopped.matches("stopped: non_finite").count(), 6);
}

/// Every line is a polyline without fill, no text is rotated or shifted by `dy`, and no line
/// is drawn translucent: what browsers, librsvg and ImageMagick render alike.
fn assert_portable(svg: &str) {
    let polylines = svg.matches("<polyline").count();
    assert!(polylines > 0);
    assert_eq!(svg.matches("<polyline fill=\"none\"").count(), polylines);
    assert!(!svg.contains("<path"), "paths are not checked for fill");
    assert!(!svg.contains("rotate("));
    assert!(!svg.contains(" dy="));
    for tag in svg
        .split('<')
        .filter(|t| t.starts_with("polyline") || t.starts_with("line"))
    {
        assert!(tag.contains("opacity=\"1\""), "translucent line: <{tag}");
    }
}

#[test]
fn figures_render_alike_everywhere() {
    let (tr, _) = run();
    assert_portable(&response_svg(&tr, "t", [0.0035, 1.0, 25.0], Some((1e-3, "x"))).unwrap());
    let p = Panel::new("p", "x", "y")
        .with("a", vec![(0.0, 1e-9), (1.0, 1e-3)])
        .with_dashed("b", vec![(0.0, 1e-6), (1.0, 2e-6)])
        .with_hline(1.0, "one")
        .with_vline(0.5, "half")
        .with_point(0.25, 1e-4, "dot")
        .log_y();
    assert_portable(&panels_svg(&[p], (1, 1), (600, 400)).unwrap());
}

#[test]
fn tick_labels_fit_their_ranges() {
    // A tracking error of 1e-12 rad gets scientific labels, not 0.000000000001; a
    // logarithmic axis gets powers of ten.
    let tiny = Panel::new("e", "t (ms)", "e (rad)").with("", vec![(0.0, -2e-12), (20.0, 3e-12)]);
    let svg = panels_svg(&[tiny], (1, 1), (600, 400)).unwrap();
    assert!(svg.contains("e-12"), "{svg}");
    assert!(!svg.contains("0.00000"));
    let log = Panel::new("z", "t", "|z|/k")
        .with("", vec![(0.0, 1e-9), (1.0, 1e-2)])
        .log_y();
    let svg = panels_svg(&[log], (1, 1), (600, 400)).unwrap();
    assert!(
        svg.contains(">\n1e-8\n<") || svg.contains(">\n1e-6\n<"),
        "{svg}"
    );
}

#[test]
fn generic_panels() {
    let p = Panel::new("static u(θ)", "theta (deg)", "u (V)")
        .with(
            "V_B = 200 V",
            (0..50).map(|i| (i as f64 * 0.05, (i * i) as f64)).collect(),
        )
        .with(
            "V_B = 100 V",
            (0..50).map(|i| (i as f64 * 0.05, i as f64)).collect(),
        );
    let svg = panels_svg(&[p], (1, 1), (600, 400)).unwrap();
    assert!(svg.contains("V_B = 200 V") && svg.contains("theta (deg)"));
    assert!(panels_svg(&[], (0, 0), (10, 10)).is_ok());
    let two = vec![Panel::new("a", "x", "y"), Panel::new("b", "x", "y")];
    assert!(panels_svg(&two, (1, 1), (600, 400)).is_err());
}
