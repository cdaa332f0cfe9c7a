//! `tgx-codegen`: lowers the `tgx-lang` IR to Rust implementing
//! [`tgx_runtime::Model`], and evaluates the IR in-process (tape backend).
//!
//! Status: not yet built (issue 4). The crate exists so the workspace has its
//! final shape and the dependency invariants (codegen -> lang, runtime) are
//! enforced by Cargo from the start.
