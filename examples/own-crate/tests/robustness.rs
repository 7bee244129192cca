//! A robustness check in the crate's own `cargo test`: the device spec that `build.rs`
//! compiles, derived again here (interpreted, no build step), against perturbed plants.

use mirror_analysis::paper::Scenario;
use mirror_analysis::robust::{self, Settings};

#[test]
fn my_mirror_tracks_at_five_percent_k_and_c0() {
    let text = include_str!("../devices/my_mirror.toml");
    let spec = mirror_codegen::parse_spec(text).expect("the spec parses");
    let design = mirror_codegen::derive(&spec).expect("the design derives");
    // One period of a 2.5° scan at 5 ms, four plants drawn within ±5 % of k and C0.
    let scan = Scenario::scan("scan_5ms", 2.5f64.to_radians(), 5e-3, 1.0);
    let mut settings = Settings::new(scan, 4);
    settings.tol[0] = 0.05; // k
    settings.tol[1] = 0.05; // C0
    let report = robust::run(&design, &settings, &|_, _| {}).expect("the study runs");
    // The nominal plant keeps every barrier; every perturbed plant tracks the scan.
    assert!(report.center.ok, "{}", report.to_json());
    assert_eq!(report.fraction_tracking_ok(), 1.0, "{}", report.to_json());
}
