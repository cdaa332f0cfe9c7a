//! Malformed inputs: every error names the file and the line, with a clear
//! message; nothing panics.

use tgx_formats::*;

const CETSP_OK: &str =
    "//Column order: x, y, z, radius, node demand (for the Close-Enough VRP)\r\n\
//The depot's (x,y,z) is given at file's end\r\n\
//See pp. 1-2 of \"Results Discussion CETSP.pdf\" for a more thorough description\r\n\
\r\n\
101 95 0 2 1\r\n\
103 95 0 2 1\r\n\
105 97.5 0 2.5 1\r\n\
\r\n\
//Depot is 100, 100, 0\r\n\
//Max demand =     1\r\n";

fn cetsp_err(text: &str) -> String {
    read_cetsp_str("cetsp/2D/foo.txt", text)
        .unwrap_err()
        .to_string()
}

#[test]
fn cetsp_well_formed_excerpt() {
    let i = read_cetsp_str("cetsp/2D/foo.txt", CETSP_OK).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(i.name, "foo");
    assert_eq!(i.size, 3);
    assert_eq!(i.data["center"][2], serde_json::json!([105.0, 97.5]));
    assert_eq!(i.data["radius"][2], serde_json::json!(2.5));
    assert_eq!(i.data["depot"], serde_json::json!([100.0, 100.0]));
    assert!(i.notes.is_empty());
    // LF only, the `Depot:` form, tabs, no blank lines: the same instance
    let lf = CETSP_OK
        .replace("\r\n", "\n")
        .replace("Depot is", "Depot:")
        .replace(' ', "\t")
        .replace("\n\n", "\n");
    let j = read_cetsp_str("cetsp/2D/foo.txt", &lf).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(j.data, i.data);
    // a depot with two coordinates, a byte-order mark
    let k = read_cetsp_str("foo.txt", "\u{feff}1 2 0 1 1\n//depot: 3, 4\n")
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(k.data["depot"], serde_json::json!([3.0, 4.0]));
}

#[test]
fn cetsp_truncated_row() {
    let t = CETSP_OK.replace("103 95 0 2 1", "103 95 0");
    assert_eq!(
        cetsp_err(&t),
        "cetsp/2D/foo.txt:6: expected 5 numbers `x y z radius demand`, found 3"
    );
    let t = CETSP_OK.replace("103 95 0 2 1", "103 95 0 2 1 7");
    assert_eq!(
        cetsp_err(&t),
        "cetsp/2D/foo.txt:6: expected 5 numbers `x y z radius demand`, found 6"
    );
}

#[test]
fn cetsp_non_numbers_nan_and_infinity() {
    let t = CETSP_OK.replace("105 97.5 0 2.5 1", "105 9x7 0 2.5 1");
    assert_eq!(
        cetsp_err(&t),
        "cetsp/2D/foo.txt:7: `9x7` is not a number (column 2, `y`)"
    );
    let t = CETSP_OK.replace("105 97.5 0 2.5 1", "105 97.5 0 NaN 1");
    assert_eq!(
        cetsp_err(&t),
        "cetsp/2D/foo.txt:7: `NaN` is not a finite number (column 4, `radius`)"
    );
    let t = CETSP_OK.replace("101 95 0 2 1", "inf 95 0 2 1");
    assert_eq!(
        cetsp_err(&t),
        "cetsp/2D/foo.txt:5: `inf` is not a finite number (column 1, `x`)"
    );
    let t = CETSP_OK.replace("100, 100, 0", "100, abc, 0");
    assert_eq!(
        cetsp_err(&t),
        "cetsp/2D/foo.txt:9: `abc` is not a number (column 2, `depot y`)"
    );
}

#[test]
fn cetsp_negative_radius() {
    let t = CETSP_OK.replace("103 95 0 2 1", "103 95 0 -2 1");
    assert_eq!(
        cetsp_err(&t),
        "cetsp/2D/foo.txt:6: radius must not be negative, found -2"
    );
}

#[test]
fn cetsp_missing_or_duplicate_depot() {
    let t = CETSP_OK.replace("//Depot is 100, 100, 0\r\n", "");
    assert_eq!(
        cetsp_err(&t),
        "cetsp/2D/foo.txt: no depot line: expected `//Depot is X, Y, Z` or `//Depot: X, Y, Z`"
    );
    // a comment that mentions the depot is not a depot line
    let t = CETSP_OK.replace("//Depot is 100, 100, 0", "//0.0 0 depot in original form");
    assert!(cetsp_err(&t).contains("no depot line"));
    let t = format!("{CETSP_OK}//Depot: 1, 2, 0\r\n");
    assert_eq!(
        cetsp_err(&t),
        "cetsp/2D/foo.txt:11: a second depot line (the first is on line 9)"
    );
    let t = CETSP_OK.replace("100, 100, 0", "100");
    assert_eq!(
        cetsp_err(&t),
        "cetsp/2D/foo.txt:9: expected the depot as `X, Y, Z` (or `X, Y`), found 1 numbers"
    );
}

#[test]
fn cetsp_empty_and_comment_only_files() {
    assert_eq!(
        cetsp_err(""),
        "cetsp/2D/foo.txt: empty file: expected rows `x y z radius demand` and a depot line"
    );
    assert_eq!(
        cetsp_err("\r\n \r\n\t\n"),
        "cetsp/2D/foo.txt: empty file: expected rows `x y z radius demand` and a depot line"
    );
    assert_eq!(
        cetsp_err("//header\n//Depot is 1, 2, 0\n"),
        "cetsp/2D/foo.txt: no target rows `x y z radius demand`"
    );
}

#[test]
fn error_fields_are_public() {
    let e = read_cetsp_str("a/b.txt", "1 2 3\n").unwrap_err();
    assert_eq!(e.file, "a/b.txt");
    assert_eq!(e.line, Some(1));
    assert_eq!(
        e.message,
        "expected 5 numbers `x y z radius demand`, found 3"
    );
}

#[test]
fn unreadable_files() {
    let e = read_cetsp(std::path::Path::new("/nonexistent/x.txt")).unwrap_err();
    assert_eq!(e.file, "/nonexistent/x.txt");
    assert_eq!(e.line, None);
    assert!(e.message.starts_with("cannot read the file: "), "{e}");
    let e = list_instances(std::path::Path::new("/nonexistent")).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("/nonexistent: cannot read the directory"),
        "{e}"
    );
    let e = best_known_cetsp(std::path::Path::new("/nonexistent")).unwrap_err();
    assert_eq!(e.file, "/nonexistent/best-known-2D10.txt");
}

#[test]
fn non_utf8_file_names_the_line() {
    let dir = std::env::temp_dir().join(format!("tgx-formats-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
    let p = dir.join("bad.txt");
    std::fs::write(&p, b"0 1 2\n1 \xff 3\n").unwrap_or_else(|e| panic!("{e}"));
    let e = read_ktsp(&p).unwrap_err();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(e.line, Some(2));
    assert_eq!(e.message, "the file is not valid UTF-8 (byte 8)");
}

#[test]
fn best_known_cetsp_malformed() {
    let ok = best_known_cetsp_str("bk.txt", "a\t1.5\r\nb 2\n\n").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(ok.len(), 2);
    assert_eq!(ok["a"], 1.5);
    let e = best_known_cetsp_str("bk.txt", "a 1\nb\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "bk.txt:2: expected `name value`, found 1 fields"
    );
    let e = best_known_cetsp_str("bk.txt", "a 1\nb one\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "bk.txt:2: `one` is not a number (column 2, `value`)"
    );
    let e = best_known_cetsp_str("bk.txt", "a 1\na 2\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "bk.txt:2: a second entry for `a` (the first is on line 1)"
    );
    let e = best_known_cetsp_str("bk.txt", "").unwrap_err();
    assert_eq!(e.to_string(), "bk.txt: no entries `name value`");
}

const OP_OK: &str =
    "15\t1\r\n0.000\t-7.000\t0\r\n0.000\t7.000\t0\r\n-1.000\t-6.000\t6\r\n1.000\t-6.000\t6\r\n";

fn op_err(text: &str) -> String {
    read_op_str("op/chao64/x.txt", text)
        .unwrap_err()
        .to_string()
}

#[test]
fn op_well_formed_excerpt() {
    let i = read_op_str("op/chao64/chao_set_64_1_15.txt", OP_OK).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(i.name, "chao_set_64_1_15");
    assert_eq!(i.size, 2);
    assert_eq!(i.budget(), Some(15.0));
    assert_eq!(i.data["start"], serde_json::json!([0.0, -7.0]));
    assert_eq!(i.data["finish"], serde_json::json!([0.0, 7.0]));
    assert_eq!(i.data["sigma"], serde_json::json!([6.0, 6.0]));
    assert_eq!(
        i.data_json(),
        "{\n  \"center\": [\n    [-1, -6],\n    [1, -6]\n  ],\n  \"finish\": [0, 7],\n  \"r\": 0.01,\n  \"sigma\": [6, 6],\n  \"start\": [0, -7],\n  \"tmax\": 15,\n  \"wmax\": 1\n}\n"
    );
    // a start row with a score is kept out of the sum, with a note
    let t = OP_OK.replacen("0.000\t-7.000\t0", "0.000\t-7.000\t3", 1);
    let j = read_op_str("x.txt", &t).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        j.notes,
        ["the start row (line 2) has score 3; it is always visited and not counted"]
    );
}

#[test]
fn op_malformed() {
    assert_eq!(
        op_err(""),
        "op/chao64/x.txt: empty file: expected a header `Tmax P` and rows `x y score`"
    );
    assert_eq!(
        op_err("15\r\n"),
        "op/chao64/x.txt:1: expected 2 numbers `Tmax P`, found 1"
    );
    assert_eq!(
        op_err(&OP_OK.replace("15\t1", "15\t2")),
        "op/chao64/x.txt:1: P = 2: only single-path instances (P = 1) are supported"
    );
    assert_eq!(
        op_err(&OP_OK.replace("15\t1", "-15\t1")),
        "op/chao64/x.txt:1: the budget Tmax must not be negative, found -15"
    );
    assert_eq!(
        op_err(&OP_OK.replace("\n1.000\t-6.000\t6", "\n1.000\t-6.000")),
        "op/chao64/x.txt:5: expected 3 numbers `x y score`, found 2"
    );
    assert_eq!(
        op_err(&OP_OK.replace("\n1.000\t-6.000\t6", "\n1.000\tnan\t6")),
        "op/chao64/x.txt:5: `nan` is not a finite number (column 2, `y`)"
    );
    assert_eq!(
        op_err(&OP_OK.replace("\n1.000\t-6.000\t6", "\n1.000\t-6.000\t-6")),
        "op/chao64/x.txt:5: score must not be negative, found -6"
    );
    assert_eq!(
        op_err("15 1\n0 0 0\n"),
        "op/chao64/x.txt:1: expected a start row, an end row and scoring points `x y score` after the header, found 1 rows"
    );
    assert_eq!(
        op_err("15 1\n0 0 0\n\n1 1 0\n"),
        "op/chao64/x.txt:4: no scoring points after the start and end rows"
    );
}

#[test]
fn op_results_logs() {
    let a = "NAME:Chao diamond-shaped Set;METHOD:chao;BUDGET:15;REWARDS:96;\n\
             NAME:Chao diamond-shaped Set;METHOD:chao;BUDGET:20;REWARDS:290;\n\
             NAME:Chao squared-shaped Set;METHOD:chao;BUDGET:5;REWARDS:10;\n";
    let b = "NAME:Chao diamond-shaped Set;METHOD:x;BUDGET:20;REWARDS:294;\r\n\r\n\
             NAME:Chao diamond-shaped Set;METHOD:y;BUDGET:15;REWARDS:90;\r\n";
    let m = best_known_op_str(&[("a.log", a), ("b.log", b)], "chao64")
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        m.into_iter().collect::<Vec<_>>(),
        vec![(15, 96.0), (20, 294.0)]
    );
    let e = best_known_op_str(&[("a.log", "NAME:s;METHOD:m;BUDGET:2.5;REWARDS:1;\n")], "s")
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "a.log:1: `2.5` is not a non-negative integer budget (`BUDGET`)"
    );
    let e = best_known_op_str(&[("a.log", "NAME:s;METHOD:m;BUDGET:2;\n")], "s").unwrap_err();
    assert_eq!(e.to_string(), "a.log:1: missing field `REWARDS:`");
    let e =
        best_known_op_str(&[("a.log", "NAME:s;METHOD:m;BUDGET:2;REWARDS:x;\n")], "s").unwrap_err();
    assert_eq!(
        e.to_string(),
        "a.log:1: `x` is not a number (column 0, `REWARDS`)"
    );
    let e = best_known_op_str(&[("a.log", "NAME:s;garbage;\n")], "s").unwrap_err();
    assert_eq!(
        e.to_string(),
        "a.log:1: expected `KEY:value`, found `garbage`"
    );
    let e = best_known_op_str(&[("a.log", "")], "s").unwrap_err();
    assert_eq!(e.to_string(), "a.log: no results for the set `s`");
}

fn ktsp_err(text: &str) -> String {
    read_ktsp_str("ktsp/T.txt", text).unwrap_err().to_string()
}

#[test]
fn ktsp_well_formed_and_malformed() {
    let i = read_ktsp_str("ktsp/T_100.txt", "0 10.5 14.4\n1 18.0 15.9\n2 18.3 13.3\n")
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(i.name, "T_100");
    assert_eq!(i.size, 3);
    assert_eq!(i.data["points"][1], serde_json::json!([18.0, 15.9]));
    assert_eq!(i.data["r"], serde_json::json!(POINT_RADIUS));
    assert_eq!(
        ktsp_err(""),
        "ktsp/T.txt: empty file: expected rows `id x y`"
    );
    assert_eq!(
        ktsp_err("0 1 2\n"),
        "ktsp/T.txt: a tour needs at least 2 points, found 1"
    );
    assert_eq!(
        ktsp_err("0 1 2\n1 2\n"),
        "ktsp/T.txt:2: expected 3 numbers `id x y`, found 2"
    );
    assert_eq!(
        ktsp_err("0 1 2\n1 2 y\n"),
        "ktsp/T.txt:2: `y` is not a number (column 3, `y`)"
    );
    assert_eq!(
        ktsp_err("0 1 2\n1.5 2 3\n"),
        "ktsp/T.txt:2: the id must be a non-negative integer, found 1.5"
    );
    assert_eq!(
        ktsp_err("0 1 2\n\n0 2 3\n"),
        "ktsp/T.txt:3: a second point with id 0 (the first is on line 1)"
    );
    assert_eq!(
        ktsp_err("0 1 2\n1 2 NaN\n"),
        "ktsp/T.txt:2: `NaN` is not a finite number (column 3, `y`)"
    );
    let j = read_ktsp_str("T.txt", "1 0 0\n0 1 1\n").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(j.notes.len(), 1, "{:?}", j.notes);
}

#[test]
fn ktsp_time_bound_is_a_feasible_tour_time() {
    // two points 12 apart: stop-to-stop 12/3 + 3/1.5 = 6 s each way,
    // 12 s in all, 1.25 x 12 = 15
    let i = read_ktsp_str("T.txt", "0 0 0\n1 12 0\n").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(i.data["tfmax"], serde_json::json!(15.0));
    // 1.5 apart (short legs): 2 sqrt(1.5/1.5) = 2 s each way, 1.25 x 4 = 5
    let i = read_ktsp_str("T.txt", "0 0 0\n1 1.5 0\n").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(i.data["tfmax"], serde_json::json!(5.0));
}

#[test]
fn cetsp_wmax_is_twice_the_nearest_neighbour_tour() {
    // depot (0,0), targets (3,0), (3,4): tour 3 + 4 + 5 = 12 → 24
    let i = read_cetsp_str("x.txt", "3 0 0 1 1\n3 4 0 1 1\n//Depot is 0, 0, 0\n")
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(i.data["wmax"], serde_json::json!(24.0));
}
