//! `tgx-runtime`: the solver that generated T-graph models link against.
//!
//! Never depends on the compiler crates (`tgx-lang`, `tgx-codegen`).
//! See [`model`] for the boundary every model implements.

pub mod model;

pub use model::{EvalError, Model, Pattern, PhaseBounds, PhaseDims, PhaseNames};
