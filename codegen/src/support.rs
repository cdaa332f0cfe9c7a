//! Run-time support for constructs the runtime's `Spec` cannot describe
//! yet, shared verbatim by both backends: the tape backend compiles this
//! file as `tgx_codegen::support`, and the emitter copies its text into a
//! generated module as `mod tgx_support` (see [`SOURCE`]), so tape and
//! generated code instantiate these constructs with the same code.
//!
//! Today: a set function that is the maximum over a data-sized loop of one
//! kernel (a convex polygon whose vertices are a table `verts[i][k][..]`
//! for `k in 1..V`: `phi = max_k d_k`, `d_k` the signed distance to edge
//! `k`). `Spec::instantiate` cannot iterate the vertex loop inside a member,
//! so [`apply_max_over`] runs after it and replaces the family's kernel by a
//! [`MaxOver`] of the edge kernel and each member's parameters by the
//! concatenation of its `V` edge parameter blocks.

include!("support_src.rs");

/// The text of the shared code, for the emitter.
pub const SOURCE: &str = include_str!("support_src.rs");
