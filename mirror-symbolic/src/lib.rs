//! Domain-free symbolic core of mirror.
//!
//! Expressions are parsed with `syn`, hash-consed into a [`Graph`], simplified on
//! construction, differentiated, expanded in series at removable singularities and lowered
//! into one CSE'd straight-line [`Program`] that is either evaluated or printed as Rust.
#![deny(missing_docs)]

pub mod program;

pub use program::{Block, Func, Guard, Let, Op, OpCounts, Operand, Program, Variant};
