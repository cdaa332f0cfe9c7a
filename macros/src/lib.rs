//! `tgx-macros`: `tgraph!` / `tgraph_file!`, a thin dispatcher over
//! `tgx-codegen`.
//!
//! Status: not yet built (issue 4).
