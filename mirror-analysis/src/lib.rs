//! The analyses of a mirror design, as a library: what the `mirror` CLI's `analyze`,
//! `linearize`, `paper`, `robust` and `tune` commands run, callable from a crate's own tests.
//!
//! Every analysis takes a [`Design`](mirror_codegen::Design) (a device spec derived by
//! `mirror-codegen`, interpreted, so no build step is needed) and returns a report with its
//! numbers and a JSON form; none of them prints. A robustness check of the paper's mirror
//! under its own law, 4 plants drawn within ±5 % of its k and C0, on the 5 ms scan: every
//! plant tracks, but the paper's law keeps its barriers only for the nominal plant.
//!
//! ```
//! use mirror_analysis::paper::Scenario;
//! use mirror_analysis::robust::{self, Settings};
//! use mirror_codegen::spec::{builtin_devices, parse_spec};
//!
//! let (_, text) = builtin_devices()[0];
//! let design = mirror_codegen::derive(&parse_spec(text).unwrap()).unwrap();
//! let scan = Scenario::scan("scan_5ms", 2.5f64.to_radians(), 5e-3, 1.0);
//! let mut settings = Settings::new(scan, 4);
//! settings.tol[0] = 0.05; // k
//! settings.tol[1] = 0.05; // C0
//! let report = robust::run(&design, &settings, &|_, _| {}).unwrap();
//! assert!(report.center.ok, "the nominal plant keeps every barrier");
//! assert_eq!(report.fraction_tracking_ok(), 1.0, "{}", report.to_json());
//! assert_eq!(report.fraction_ok(), 0.0, "{}", report.to_json());
//! ```
#![warn(clippy::too_many_lines)]
pub mod analyze;
pub mod limits;
pub mod linearize;
pub mod paper;
pub mod robust;
pub mod tune;
