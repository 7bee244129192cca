//! Domain-free symbolic core of mirror.
//!
//! Expressions are parsed with `syn`, hash-consed into a [`Graph`], simplified on
//! construction, differentiated, expanded in series at removable singularities and lowered
//! into one CSE'd straight-line [`Program`] that is either evaluated or printed as Rust.
//!
//! ```
//! use mirror_symbolic::{
//!     emit_fn, format_items, lower, parse_str, EmitOptions, Evaluator, Graph, LowerOptions, Scope,
//! };
//!
//! let mut g = Graph::new();
//! let theta = g.symbol("theta");
//! let scope = Scope::from([("theta".to_string(), g.sym(theta))]);
//! // An expression in Rust syntax, and its derivative, simplified as they are built.
//! let f = parse_str(&mut g, "sin(theta) * cos(theta)", &scope).expect("parses");
//! let df = g.derivative(f, theta);
//! let program = lower(
//!     &mut g,
//!     &[("theta".into(), theta)],
//!     &[("f".into(), f), ("df".into(), df)],
//!     &[],
//!     &LowerOptions::default(),
//! )
//! .expect("lowers");
//! // Interpreted ...
//! let out = Evaluator::new(&program).eval_vec(&[0.5]);
//! assert!((out[0] - 0.5f64.sin() * 0.5f64.cos()).abs() < 1e-15);
//! assert!((out[1] - 1.0f64.cos()).abs() < 1e-15); // d/dθ sin θ cos θ = cos 2θ
//! // ... or as Rust (one `sin_cos` call serves both outputs).
//! let rust = format_items(&emit_fn(&program, "f_df", "f and f′.", &EmitOptions::default()))
//!     .expect("formats");
//! assert!(rust.contains("pub fn f_df(theta: f64) -> [f64; 2]"), "{rust}");
//! assert!(rust.contains("sin_cos"), "{rust}");
//! ```
#![deny(missing_docs)]
#![warn(clippy::too_many_lines)]

pub mod diff;
pub mod doc;
pub mod emit;
pub mod emit_c;
pub mod eval;
pub mod family;
pub mod graph;
pub mod lower;
pub mod parse;
pub mod print;
pub mod program;
pub mod series;

pub use doc::{doc_attrs, doc_code, doc_text};
pub use emit::{emit_expr, emit_fn, format_items, literal, EmitOptions, FloatTy, MathLib};
pub use emit_c::{c_comment, c_literal, c_prototype, c_type, emit_c_fn, CEmitOptions};
pub use eval::Evaluator;
pub use family::{design_kernel, family_program, KernelDesign};
pub use graph::{FnId, Graph, Node, NodeId, SymbolId};
pub use lower::{
    fuse_calls, lower, share_reciprocals, KernelBranches, KernelPart, LowerError, LowerOptions,
};
pub use parse::{parse_expr, parse_str, ExprError, Scope};
pub use program::{
    Block, Func, Guard, Let, NamedConst, Op, OpCounts, Operand, Program, Variant, VerifyError,
};
pub use series::{
    breakdown_points, design_branch, taylor, BranchTarget, Breakdown, BreakdownKind, Series,
    SeriesBranch, SeriesError,
};
