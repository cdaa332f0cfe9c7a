//! `tgx-lang`: the T-graph language front end.
//!
//! Pipeline: `&[u8]` → [`parse::parse_bytes`] → [`ast::File`] (or
//! [`diag::Diagnostic`]s) → semantic passes → IR. Diagnostics are rendered
//! once, at the edge, by [`diag::render`] / [`diag::to_json`].

pub mod ast;
pub mod diag;
pub mod parse;
pub mod span;

pub use diag::Diagnostic;
pub use span::Span;

// Semantics (resolve/check/lower, IR, data, geometry, summary).
pub mod check;
pub mod data;
pub mod driver;
pub mod epigraph;
pub mod geom;
pub mod ir;
pub mod lower;
pub mod sub;
pub mod suggest;
pub mod summary;
