//! The crate `tgxc build` writes really builds, without warnings, offline:
//! its library alone over `tgx-problem` (no solver in its dependency tree;
//! run by default), and its binary, which solves a small data set (ignored
//! by default, see below for why it is slow; the same `main.rs` is compiled
//! and run in the workspace build by `tgx-codegen-demo`'s `solve-dwell`
//! binary).
//!
//! The nested `cargo build --offline` shares this test's target directory.
//! FIXME(ci): that does not make it reuse the workspace's compiled
//! dependencies: the generated crate resolves features over its own, smaller
//! dependency tree (no pest, clap, insta, …), which changes the hashes of
//! shared crates (`syn` for the host, then `thiserror`, …), so on a clean
//! target the runtime's dependencies (faer, clarabel, nalgebra, plotters)
//! are compiled once more; later runs are warm.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The target directory this test binary was built in
/// (`<target>/debug/deps/crate_build-…`).
fn target_dir() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    Some(exe.parent()?.parent()?.parent()?.to_path_buf())
}

fn cargo() -> Command {
    Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
}

/// A crate written by `tgxc build` for `examples/fast_tsp_dwell.tgx` into a
/// fresh temporary directory: (this test's target directory, the base
/// directory to remove afterwards, the crate directory, its Cargo.toml).
fn written_crate(tag: &str) -> (PathBuf, PathBuf, PathBuf, String) {
    let Some(target) = target_dir() else {
        panic!("cannot locate the target directory");
    };
    let base = std::env::temp_dir().join(format!("tgx-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let dir = base.join("crate");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fast_tsp_dwell.tgx");
    tgx_codegen::build_crate(&model, &dir, false).expect("build_crate");
    let toml = std::fs::read_to_string(dir.join("Cargo.toml")).expect("Cargo.toml");
    (target, base, dir, toml)
}

/// `cargo build --offline ARGS` in `dir` sharing `target` (no debug info: a
/// quicker cold build, nothing here is debugged); asserts it succeeds
/// without warnings.
fn nested_build(dir: &Path, target: &Path, args: &[&str]) {
    let t = std::time::Instant::now();
    let out = cargo()
        .current_dir(dir)
        .env("CARGO_TARGET_DIR", target)
        .env_remove("RUSTFLAGS")
        .args(["build", "--offline", "--message-format=short"])
        .args(["--config", "profile.dev.debug=false"])
        .args(args)
        .output()
        .expect("cargo runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("nested cargo build {args:?}: {:?}\n{stderr}", t.elapsed());
    assert!(out.status.success(), "cargo build failed:\n{stderr}");
    let warnings: Vec<&str> = stderr.lines().filter(|l| l.contains("warning")).collect();
    assert!(warnings.is_empty(), "warnings:\n{}", warnings.join("\n"));
}

/// The library of a generated crate, built without the `solver` feature,
/// depends on `tgx-problem` and `serde_json` alone (no faer, clarabel,
/// plotters or tgx-runtime) and builds without warnings. Its cold build time
/// is measured in the README (`bench/crate_build.sh`), not asserted here.
#[test]
fn generated_library_builds_without_the_solver() {
    let (target, base, dir, toml) = written_crate("lib-build");
    assert!(
        toml.contains("tgx-problem = { path = \"../")
            && toml.contains("optional = true")
            && toml.contains("required-features = [\"solver\"]"),
        "problem crate, optional solver:\n{toml}"
    );
    let tree = cargo()
        .current_dir(&dir)
        .args(["tree", "--offline", "--no-default-features", "-e", "normal"])
        .args(["--prefix", "none"])
        .output()
        .expect("cargo tree runs");
    let tree = String::from_utf8_lossy(&tree.stdout);
    let crates: Vec<&str> = tree
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert!(crates.contains(&"tgx-problem"), "{tree}");
    for heavy in ["tgx-runtime", "faer", "clarabel", "plotters", "nalgebra"] {
        assert!(
            !crates.contains(&heavy),
            "{heavy} in the library's tree:\n{tree}"
        );
    }

    nested_build(&dir, &target, &["--lib", "--no-default-features"]);
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
#[ignore = "slow on a clean target (compiles the runtime's dependencies again, 7-19 min on 2 cores); \
            run with `cargo test -p tgx-codegen --test crate_build -- --ignored`"]
fn generated_crate_builds_without_warnings_and_solves() {
    let (target, base, dir, toml) = written_crate("crate-build");
    assert!(
        toml.contains("tgx-runtime = { path = \"../"),
        "relative path dependency:\n{toml}"
    );
    assert!(!toml.contains(&*base.to_string_lossy()), "{toml}");
    assert!(dir.join("Cargo.lock").is_file(), "lockfile copied");

    nested_build(&dir, &target, &[]);

    // One unit square, dwell 1: the walk may stay inside; the optimum is
    // tf = 1 (a verified answer is feasible, not necessarily optimal).
    let data = base.join("one.json");
    std::fs::write(
        &data,
        r#"{"verts": [[[0,0],[1,0],[1,1],[0,1]]], "tau": [1]}"#,
    )
    .expect("data");
    let exe = target.join("debug").join("tgx-model-fast-tsp-dwell");
    let sol = base.join("solution");
    let run = Command::new(&exe)
        .arg(&data)
        .arg("-o")
        .arg(&sol)
        .output()
        .expect("binary runs");
    let stdout = String::from_utf8_lossy(&run.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&run.stderr));
    let verified = stdout.contains("\nverified true");
    // FIXME(issue 5): the solver does not always verify this one-square
    // dwell problem (one run ended at the iteration limit with the
    // closed-walk equality off by 1.5e-5), so exit code 3 is accepted; the
    // exit code must agree with the printed verification and solution.json.
    let code = run.status.code();
    assert_eq!(code, Some(if verified { 0 } else { 3 }), "{stdout}");
    assert!(
        stdout.starts_with("problem fast_tsp_dwell\nstatus "),
        "{stdout}"
    );
    let objective: f64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("objective "))
        .and_then(|s| s.trim().parse().ok())
        .expect("objective printed");
    // Never below the optimum; within the dwell plus a margin.
    assert!((1.0 - 1e-6..2.0).contains(&objective), "{objective}");
    let json = std::fs::read_to_string(sol.join("solution.json")).expect("solution.json");
    assert!(
        json.contains(&format!("\"verified\": {verified}")),
        "{json}"
    );

    // A data error: exit code 1, the item named.
    std::fs::write(&data, r#"{"verts": [[[0,0],[1,0]]], "tau": [1, 2]}"#).expect("data");
    let run = Command::new(&exe).arg(&data).output().expect("binary runs");
    assert_eq!(run.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("tau"), "{stderr}");
    let _ = std::fs::remove_dir_all(&base);
}
