//! Corpus tests for the semantic checks.
//!
//! * `tests/models/err/sem_*.tgx` (with `sem_*.json` as the data file when
//!   present): the rendered diagnostics must equal the insta snapshot
//!   `sem_*.snap` next to the model (`cargo insta review`, or
//!   `INSTA_UPDATE=always`, the one blessing switch of every snapshot test).
//! * every example model `examples/*.tgx` passes the check, with its data
//!   file `examples/data/<name>.json` when there is one, and without data
//!   when it has inline defaults (or uses no data at all).

mod common;

use common::corpus_snapshot;
use std::path::{Path, PathBuf};
use tgx_lang::driver;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn sorted_files(dir: &Path, prefix: &str, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    let n = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
                    n.starts_with(prefix) && n.ends_with(ext)
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn run(model: &Path, data: Option<&Path>) -> driver::Outcome {
    let bytes = std::fs::read(model).expect("model file");
    let name = model
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("model")
        .to_string();
    let data_text = data.map(|d| std::fs::read_to_string(d).expect("data file"));
    let data_name = data.map(|d| {
        d.file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("data.json")
            .to_string()
    });
    driver::check_bytes(
        &name,
        &bytes,
        match (&data_name, &data_text) {
            (Some(n), Some(t)) => Some((n.as_str(), t.as_str())),
            _ => None,
        },
    )
}

#[test]
fn semantic_error_corpus() {
    let dir = root().join("tests/models/err");
    let files = sorted_files(&dir, "sem_", ".tgx");
    assert!(files.len() >= 10, "corpus too small: {files:?}");
    for f in files {
        let data = f.with_extension("json");
        let out = run(&f, data.exists().then_some(data.as_path()));
        let got = out.render();
        assert!(!got.is_empty(), "{}: no diagnostics", f.display());
        corpus_snapshot(&f, &got);
    }
}

#[test]
fn every_sem_file_has_an_error_or_warning_code() {
    let dir = root().join("tests/models/err");
    for f in sorted_files(&dir, "sem_", ".tgx") {
        let data = f.with_extension("json");
        let out = run(&f, data.exists().then_some(data.as_path()));
        let codes: Vec<&str> = out
            .diags
            .iter()
            .chain(&out.data_diags)
            .map(|d| d.code)
            .collect();
        assert!(
            codes
                .iter()
                .all(|c| c.starts_with("E01") || c.starts_with("W01")),
            "{}: {codes:?}",
            f.display()
        );
    }
}

#[test]
fn examples_pass_check() {
    let ex = root().join("examples");
    let models = sorted_files(&ex, "", ".tgx");
    let mut failures = Vec::new();
    let mut checked_with_data = 0;
    for m in &models {
        let stem = m.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        let data = ex.join("data").join(format!("{stem}.json"));
        if data.exists() {
            let out = run(m, Some(&data));
            if out.has_errors() || out.summary.is_none() {
                failures.push(format!(
                    "{} with {}:\n{}",
                    m.display(),
                    data.display(),
                    out.render()
                ));
            }
            checked_with_data += 1;
        }
        // without data: fine when every data item has a default
        let out = run(m, None);
        if out.has_errors() {
            failures.push(format!("{} without data:\n{}", m.display(), out.render()));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // The catalog: every example ships a data set, and each was checked
    // against it (a model without `examples/data/<name>.json` fails here).
    assert!(models.len() >= 13, "{} examples", models.len());
    let missing: Vec<String> = models
        .iter()
        .filter(|m| {
            let stem = m.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            !ex.join("data").join(format!("{stem}.json")).exists()
        })
        .map(|m| m.display().to_string())
        .collect();
    assert!(missing.is_empty(), "examples without data: {missing:?}");
    assert_eq!(checked_with_data, models.len());
}
