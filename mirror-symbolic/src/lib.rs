//! Domain-free symbolic core of mirror.
//!
//! Expressions are parsed with `syn`, hash-consed into a [`Graph`], simplified on
//! construction, differentiated, expanded in series at removable singularities and lowered
//! into one CSE'd straight-line [`Program`] that is either evaluated or printed as Rust.
#![deny(missing_docs)]

pub mod diff;
pub mod doc;
pub mod emit;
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
pub use eval::Evaluator;
pub use family::{design_kernel, family_program, KernelDesign};
pub use graph::{FnId, Graph, Node, NodeId, SymbolId};
pub use lower::{fuse_calls, lower, KernelBranches, KernelPart, LowerError, LowerOptions};
pub use parse::{parse_expr, parse_str, ExprError, Scope};
pub use program::{Block, Func, Guard, Let, NamedConst, Op, OpCounts, Operand, Program, Variant};
pub use series::{
    breakdown_points, design_branch, taylor, BranchTarget, Breakdown, BreakdownKind, Series,
    SeriesBranch, SeriesError,
};
