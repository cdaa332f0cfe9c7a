//! UI tests of the macros' error messages (what trybuild does, without its
//! extra dependencies and without a nested `cargo` build): every
//! `tests/ui/*.rs` is compiled by `rustc` against the `tgx-macros` proc-macro
//! library Cargo built for this test, and rustc's diagnostics (text and
//! span) must equal the insta snapshot `tests/ui/*.snap` (`cargo insta
//! review`, or `INSTA_UPDATE=always`, the one blessing switch of every
//! snapshot test).
//!
//! The expansion of a failing model is a `compile_error!` only, so the
//! cases need no other crate; the proc-macro library is self-contained.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The newest `tgx-macros` proc-macro library in this test's target
/// directory (`<target>/<profile>/deps/`, next to this test binary).
fn macro_library() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let deps = exe.parent()?;
    let prefix = format!("{}tgx_macros-", std::env::consts::DLL_PREFIX);
    let suffix = std::env::consts::DLL_SUFFIX;
    std::fs::read_dir(deps)
        .ok()?
        .filter_map(|e| e.ok())
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.starts_with(&prefix) && n.ends_with(suffix)
        })
        .max_by_key(|e| e.metadata().and_then(|m| m.modified()).ok())
        .map(|e| e.path())
}

fn compile(lib: &Path, case: &Path, out: &Path) -> (bool, String) {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let rel = case.strip_prefix(manifest).unwrap_or(case);
    let ui = manifest.join("tests/ui");
    let o = Command::new(std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into()))
        .current_dir(manifest)
        // The directory the file form resolves model paths against.
        .env("CARGO_MANIFEST_DIR", &ui)
        .args([
            "--edition",
            "2021",
            "--crate-type",
            "lib",
            "--color",
            "never",
        ])
        .args(["--crate-name", "ui_case", "--emit", "metadata", "-o"])
        .arg(out)
        .arg("--extern")
        .arg(format!("tgx_macros={}", lib.display()))
        .arg(rel)
        .output()
        .expect("rustc runs");
    let text = String::from_utf8_lossy(&o.stderr).replace(&*ui.to_string_lossy(), "$DIR");
    (o.status.success(), text)
}

#[test]
fn macro_error_messages() {
    let lib = macro_library().expect("the tgx-macros proc-macro library next to this test");
    let ui = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ui");
    let mut cases: Vec<PathBuf> = std::fs::read_dir(&ui)
        .expect("tests/ui")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "rs"))
        .collect();
    cases.sort();
    assert!(cases.len() >= 3, "{cases:?}");
    let out = std::env::temp_dir().join(format!("tgx-macros-ui-{}.rmeta", std::process::id()));
    for case in &cases {
        let (ok, stderr) = compile(&lib, case, &out);
        assert!(!ok, "{}: compiled, expected errors", case.display());
        let mut settings = insta::Settings::clone_current();
        settings.set_snapshot_path(&ui);
        settings.set_prepend_module_to_snapshot(false);
        settings.set_omit_expression(true);
        let stem = case
            .file_stem()
            .expect("case name")
            .to_string_lossy()
            .into_owned();
        settings.bind(|| insta::assert_snapshot!(stem, stderr));
    }
    let _ = std::fs::remove_file(&out);
}

#[test]
fn the_harness_compiles_a_file_without_errors() {
    // The control case: the harness itself compiles what is right (the
    // expansion needs tgx-runtime, so only the macro's parse is checked:
    // an empty `tgraph_file!` argument list is a syn error, the model text
    // is not).
    let lib = macro_library().expect("the tgx-macros proc-macro library");
    let dir = std::env::temp_dir().join(format!("tgx-macros-ui-ok-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let case = dir.join("ok.rs");
    std::fs::write(
        &case,
        "// nothing expands\nmacro_rules! unused { () => { tgx_macros::tgraph!(\"\"); } }\n",
    )
    .expect("case");
    let (ok, stderr) = compile(&lib, &case, &dir.join("ok.rmeta"));
    assert!(ok, "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
