//! The `src/main.rs` that `tgxc build` writes for `fast_tsp_dwell`, built
//! here over the catalog's generated module (see `build.rs`), so the
//! workspace build compiles and tests it without a nested `cargo`.
include!(concat!(env!("OUT_DIR"), "/solve_dwell.rs"));
