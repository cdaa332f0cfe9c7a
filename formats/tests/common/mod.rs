//! Where the shared benchmark files and the repository's models are.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The shared benchmark directory: `$TGX_BENCHMARKS`, else
/// `<root>/bench/data` (a copy of the shared benchmark set) (see its README.md).
pub fn benchmarks() -> PathBuf {
    let dir = match std::env::var_os("TGX_BENCHMARKS") {
        Some(d) => PathBuf::from(d),
        None => root().join("bench/data"),
    };
    assert!(
        dir.join("README.md").is_file(),
        "benchmark files not found at {} (set TGX_BENCHMARKS to the directory holding cetsp/, op/, ktsp/)",
        dir.display()
    );
    dir
}
