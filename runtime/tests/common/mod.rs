//! Helpers shared by the tour tests.

use std::path::PathBuf;

/// The benchmark data: `$TGX_BENCHMARKS` or the repository's `bench/data`.
pub fn benchmarks() -> PathBuf {
    match std::env::var_os("TGX_BENCHMARKS") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../bench/data"),
    }
}

/// A JSON `[x, y]` pair.
pub fn pair(v: &serde_json::Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}
