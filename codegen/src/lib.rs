//! `tgx-codegen`: from a checked T-graph model (the `tgx-lang` IR) to the
//! kernels of a [`tgx_problem::tgraph::Problem`], two ways:
//!
//! * [`tape`]: evaluated in-process by `tgx-sym` tapes (no compile step);
//! * [`emit`]: Rust source implementing [`tgx_problem::tgraph::PointFn`]
//!   for every kernel, plus a `problem(&Data)` function that reads the data
//!   at run time (code size follows the model, never the data).
//!
//! Both go through [`plan::build`], which derives every kernel
//! symbolically (labels substituted, Jacobians and Lagrangian Hessians with
//! sparsity) and describes instantiation as a
//! [`tgx_problem::tgraph::spec::Spec`]; the runtime's
//! [`Spec::instantiate`](tgx_problem::tgraph::spec::Spec::instantiate)
//! builds the problem for a data set, for both backends alike.
//!
//! Entry points for users: [`compile`] (from `build.rs`, like prost-build),
//! [`build_crate`] (`tgxc build model.tgx -o DIR`), and the `tgx-macros`
//! crate (`tgraph!`, `tgraph_file!`) over [`emit`].

pub mod emit;
pub mod names;
pub mod plan;
pub mod scaffold;
pub mod support;
pub mod tape;

pub use plan::Options;
pub use scaffold::{
    build_crate, build_crate_with, cli_build, compile, compile_to, load_model, CrateOptions,
    RuntimeDep,
};

/// What can go wrong in code generation.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The model has errors (rendered diagnostics).
    #[error("{0}")]
    Model(String),
    /// A construct the backends do not support yet.
    #[error("not supported by code generation yet: {0}")]
    Unsupported(String),
    /// The data does not fit the model.
    #[error("{0}")]
    Data(tgx_problem::tgraph::DataError),
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    /// `build_crate` into a non-empty directory without `overwrite`.
    #[error("{0} exists and is not empty (pass --force to overwrite)")]
    NotEmpty(String),
    /// A bug in code generation.
    #[error("internal error in code generation: {0}")]
    Internal(String),
}
