//! `tgx-runtime`: the solver that generated T-graph models link against.
//!
//! Three crates, one boundary each (ARCHITECTURE.md, "Crates"):
//!
//! * `tgx-problem`: what a problem is (the [`Model`] trait, [`tgraph`]'s
//!   kernel-level `Problem`, its `Spec` and `Data`, [`shape`]s, [`Job`]);
//!   generated model code depends on it alone;
//! * `tgx-nlp`: collocation and the NLP solvers for any [`Model`]
//!   ([`solve`], [`SolveOptions`], [`Solution`], the validation problems);
//! * this crate: the T-graph layer over both — strategies turning a
//!   `tgraph::Problem` into a [`Model`] ([`strategy`]: direct smoothing,
//!   sequenced phases, order and tour search, guesses, mesh refinement),
//!   the exact verifier ([`verify`]), the one solve pipeline every front
//!   door calls ([`pipeline`]), the exact discrete solution ([`discrete`]), costates and the Hamiltonian ([`costate`])
//!   and the output files ([`output`]).
//!
//! Both crates below are re-exported here under the paths they always had
//! (`tgx_runtime::tgraph`, `tgx_runtime::solve`, …), so a user depends on
//! this one crate. Never depends on the compiler crates (`tgx-lang`,
//! `tgx-codegen`).

pub mod costate;
pub mod discrete;
pub mod kernel_ad;
pub mod output;
pub mod pipeline;
pub mod strategy;
pub mod verify;

pub use tgx_nlp::*;
pub use tgx_problem::{plane, shape, tgraph, Job};
