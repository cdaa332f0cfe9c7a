//! Parse-error corpus: `tests/models/err/parse_*.tgx`, each with the exact
//! rendered diagnostics in the insta snapshot `parse_*.snap` next to it
//! (review changes with `cargo insta review`, or rewrite with
//! `INSTA_UPDATE=always`, the one blessing switch of every snapshot and
//! corpus test). `sem_*` files belong to the semantic tests.

mod common;

use common::corpus_snapshot;
use std::path::Path;
use tgx_lang::diag;
use tgx_lang::parse::parse_bytes;

#[test]
fn parse_error_corpus() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/models/err");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.extension().is_some_and(|x| x == "tgx")
                && p.file_name()
                    .unwrap()
                    .to_string_lossy()
                    .starts_with("parse_")
        })
        .collect();
    files.sort();
    assert!(files.len() >= 20, "parse error corpus is missing");
    let mut failures = Vec::new();
    for f in files {
        let bytes = std::fs::read(&f).unwrap();
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        let diags = match parse_bytes(&bytes) {
            Ok(_) => {
                failures.push(format!("{name}: parsed without error"));
                continue;
            }
            Err(d) => d,
        };
        assert!(!diags.is_empty());
        for d in &diags {
            assert!(
                d.span().start <= bytes.len() && d.span().end <= bytes.len(),
                "{name}"
            );
            assert!(d.code.starts_with("E00"), "{name}: {}", d.code);
        }
        let src = String::from_utf8_lossy(&bytes);
        let text = diag::render(&diags, &name, &src);
        assert!(!text.contains('\x1b'), "{name}: colour in plain rendering");
        corpus_snapshot(&f, &text);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn json_form_of_a_parse_error() {
    let src = "problem p\nstate x\ndynamics { x' = x y' = 1 }\n";
    let diags = parse_bytes(src.as_bytes()).unwrap_err();
    let json = diag::to_json(&diags, "m.tgx", src);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v[0]["file"], "m.tgx");
    assert_eq!(v[0]["code"], "E0011");
    assert_eq!(v[0]["severity"], "error");
    assert_eq!(v[0]["line"], 3);
    assert_eq!(v[0]["column"], 18);
    assert_eq!(v[0]["end_line"], 3);
    assert_eq!(v[0]["message"], "expected `;`, found `y`");
    assert_eq!(v[0]["help"], "statements in a block are separated by `;`");
    assert_eq!(v[0]["secondary"][0]["column"], 19);
}
