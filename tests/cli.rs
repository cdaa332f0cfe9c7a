//! End-to-end tests of the `tgxc` binary: exit codes and output text.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tgxc(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tgxc"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run tgxc");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn check_good_model_prints_summary() {
    let (code, out, err) = tgxc(&[
        "check",
        "examples/fast_cemtspfn_1.tgx",
        "--data",
        "examples/data/fast_cemtspfn_1.json",
    ]);
    assert_eq!(code, 0, "stderr: {err}");
    assert!(out.starts_with("model fast_cemtspfn_1: ok\n"), "{out}");
    assert!(
        out.contains("nx = 4, nu = 2, np = 0, label dimension = 4"),
        "{out}"
    );
    assert!(out.contains("objective:   minimize tf - t0"), "{out}");
    assert!(out.contains("dynamics Jacobian 4 nonzeros"), "{out}");
    assert!(out.contains("with this data"), "{out}");
}

#[test]
fn check_every_example_exits_zero() {
    let ex = root().join("examples");
    let mut n = 0;
    for e in std::fs::read_dir(&ex).expect("examples dir") {
        let p = e.expect("entry").path();
        if p.extension().and_then(|x| x.to_str()) != Some("tgx") {
            continue;
        }
        let stem = p
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("")
            .to_string();
        let model = format!("examples/{stem}.tgx");
        let data = format!("examples/data/{stem}.json");
        let (code, _, err) = if Path::new(&root().join(&data)).exists() {
            tgxc(&["check", &model, "--data", &data])
        } else {
            tgxc(&["check", &model])
        };
        assert_eq!(code, 0, "{model}: {err}");
        n += 1;
    }
    assert!(n >= 10, "only {n} example models");
}

#[test]
fn check_bad_model_exits_one_with_rendered_diagnostic() {
    let (code, out, err) = tgxc(&["check", "tests/models/err/sem_unknown_name.tgx"]);
    assert_eq!(code, 1);
    assert_eq!(out, "");
    assert!(
        err.starts_with(
            "error[E0101]: unknown name `u11`\n --> tests/models/err/sem_unknown_name.tgx:5:28\n"
        ),
        "{err}"
    );
    assert!(err.contains("= help: did you mean `u1`?"), "{err}");
    assert!(
        err.ends_with(
            "could not check `tests/models/err/sem_unknown_name.tgx` due to 4 previous errors\n"
        ),
        "{err}"
    );
}

#[test]
fn check_json_message_format() {
    let (code, out, _) = tgxc(&[
        "check",
        "tests/models/err/sem_unknown_name.tgx",
        "--message-format",
        "json",
    ]);
    assert_eq!(code, 1);
    // docs/SYNTAX.md: an array with one object per diagnostic.
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("json");
    assert!(v.is_array(), "{v}");
    assert_eq!(v[0]["code"], "E0101");
    assert_eq!(v[0]["severity"], "error");
    assert_eq!(v[0]["line"], 5);
    assert_eq!(v[0]["column"], 28);
    assert_eq!(v[0]["help"], "did you mean `u1`?");

    let (code, out, _) = tgxc(&["check", "examples/dtsp.tgx", "--message-format", "json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("json");
    assert_eq!(v, serde_json::json!([]));
}

#[test]
fn unreadable_files_are_diagnostics() {
    let (code, _, err) = tgxc(&["check", "does/not/exist.tgx"]);
    assert_eq!(code, 1);
    assert!(
        err.starts_with("error[E0120]: cannot read `does/not/exist.tgx`"),
        "{err}"
    );
    // The data file is named as the place, not the model's line 1.
    let (code, _, err) = tgxc(&["check", "examples/dtsp.tgx", "--data", "no-such.json"]);
    assert_eq!(code, 1);
    assert_eq!(
        err,
        "error[E0120]: cannot read `no-such.json`: No such file or directory (os error 2)\n \
         --> no-such.json\n  \
         = help: check the path (it is read relative to the current directory)\n\
         error: could not check `examples/dtsp.tgx` due to 1 previous error\n"
    );
    let (code, _, err) = tgxc(&["check", "examples/dtsp.tgx", "--data", "examples"]);
    assert_eq!(code, 1);
    assert!(
        err.contains(" --> examples\n  = help: this is a directory: give the path of a file\n"),
        "{err}"
    );
}

#[test]
fn a_real_data_item_as_a_range_says_to_use_a_size() {
    let (code, _, err) = tgxc(&["check", "tests/models/err/sem_data_range.tgx"]);
    assert_eq!(code, 1);
    assert!(
        err.starts_with(
            "error[E0104]: an index must be an integer; `K` is a data item\n \
             --> tests/models/err/sem_data_range.tgx:6:29\n"
        ),
        "{err}"
    );
    assert!(
        err.contains("help: ranges and indices take sizes (the length of a data array, e.g. `N` in `data tau[N]`) or integer literals: declare an array whose length is the count, e.g. `data w[K]`, and write `1..K`"),
        "{err}"
    );
}

#[test]
fn malformed_data_names_file_line_and_column() {
    let (code, _, err) = tgxc(&[
        "check",
        "tests/models/err/sem_data_json.tgx",
        "--data",
        "tests/models/err/sem_data_json.json",
    ]);
    assert_eq!(code, 1);
    assert!(
        err.contains(" --> tests/models/err/sem_data_json.json:3:14\n"),
        "{err}"
    );
}

#[test]
fn parse_errors_exit_one() {
    let dir = root().join("tests/models/err");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).expect("err dir") {
        let p = e.expect("entry").path();
        let name = p
            .file_name()
            .and_then(|x| x.to_str())
            .unwrap_or("")
            .to_string();
        if !(name.ends_with(".tgx")) {
            continue;
        }
        let rel = format!("tests/models/err/{name}");
        let (code, _, err) = tgxc(&["check", &rel]);
        // sem_* files with a data file are checked with it in the corpus test;
        // without it they may pass (e.g. geometry needs data)
        if name.starts_with("parse_") {
            assert_eq!(code, 1, "{rel}");
            assert!(err.contains("error["), "{rel}: {err}");
            n += 1;
        } else {
            assert!(code == 0 || code == 1, "{rel}: exit {code}");
        }
    }
    assert!(n > 0);
}

#[test]
fn ir_and_ast_subcommands() {
    let (code, out, _) = tgxc(&["ir", "examples/dtsp.tgx"]);
    assert_eq!(code, 0);
    assert!(out.starts_with("model dtsp\n"), "{out}");
    assert!(
        out.contains(
            "city C[i in 1..N] = ball((center[i][1], center[i][2]), radius[i]) on (l[1], l[2])"
        ),
        "{out}"
    );
    let (code, out, _) = tgxc(&["ast", "examples/dtsp.tgx"]);
    assert_eq!(code, 0);
    assert!(out.starts_with("File {"), "{out}");
    let (code, _, _) = tgxc(&["ast", "tests/models/err/parse_empty.tgx"]);
    assert_eq!(code, 1);
}
