//! `tgx-problem`: what a T-graph problem *is*, without the solver.
//!
//! Generated model code (`tgxc build`, `tgx_codegen::compile`, the
//! `tgraph!` macro), the compiler's tape backend and the solver
//! (`tgx-runtime`) all meet here:
//!
//! * [`model`]: the [`Model`] trait, the boundary every optimal control
//!   problem implements for the collocation engine (per-phase continuous
//!   function, one endpoint function, fixed sparse derivative patterns);
//! * [`tgraph`]: the kernel-level T-graph [`tgraph::Problem`], its data-free
//!   [`tgraph::spec::Spec`] and the [`tgraph::Data`] that instantiates it;
//! * [`shape`] and [`plane`]: the exact shapes of set members in any
//!   dimension, their convex cells, plane geometry;
//! * [`Job`]: what a front end hands `tgx_runtime::pipeline::solve`.
//!
//! Its only dependency is `serde_json` (data files), so a generated model
//! library builds in seconds; the solver is `tgx-runtime`, which re-exports
//! these modules under the same paths (`tgx_runtime::tgraph`, …).

pub mod model;
pub mod plane;
pub mod shape;
pub mod tgraph;

mod job;

pub use job::Job;
pub use model::{endpoint_len, EvalError, Model, Pattern, PhaseBounds, PhaseDims, PhaseNames};
