//! `tgxc check --message-format json` prints `Outcome::to_json()`: a JSON
//! array of diagnostics with the fields docs/SYNTAX.md lists.

use tgx_lang::driver::check_bytes;

const FIELDS: &[&str] = &[
    "file",
    "severity",
    "code",
    "message",
    "line",
    "column",
    "end_line",
    "end_column",
    "byte_start",
    "byte_end",
    "label",
    "help",
    "notes",
    "secondary",
];

#[test]
fn json_is_an_array_of_diagnostics_with_the_documented_fields() {
    let src = "problem p\ntime t in [0, 1]\nstate x, y\ncontrol u\n\
               dynamics { x' = u }\nminimize tf - t0\n";
    let out = check_bytes("m.tgx", src.as_bytes(), None);
    let v = out.to_json();
    let arr = v.as_array().expect("an array");
    assert_eq!(arr.len(), 1, "{v}");
    let d = arr[0].as_object().expect("an object");
    let mut keys: Vec<&str> = d.keys().map(|k| k.as_str()).collect();
    keys.sort_unstable();
    let mut want = FIELDS.to_vec();
    want.sort_unstable();
    assert_eq!(keys, want);
    assert_eq!(d["code"], "E0106");
    assert_eq!(d["severity"], "error");
    assert_eq!(d["message"], "state `y` has no dynamics");
    assert_eq!(
        (d["line"].as_u64(), d["column"].as_u64()),
        (Some(3), Some(10))
    );
    assert_eq!(
        (d["byte_start"].as_u64(), d["byte_end"].as_u64()),
        (Some(36), Some(37))
    );
    assert_eq!(d["file"], "m.tgx");
}

#[test]
fn json_of_a_good_model_is_an_empty_array_and_the_summary_has_counts() {
    let src = "problem p\ntime t in [0, tf], tf free in [0, 10]\nstate x, y\n\
               control u in [-1, 1], v in [-1, 1]\nlabel l = (x, y)\n\
               dynamics { x' = u; y' = v }\ncity A = disk([1, 1], 0.5)\n\
               subject to { W[A] = 1; l(tf) = l(t0) }\nminimize tf - t0\n";
    let out = check_bytes("m.tgx", src.as_bytes(), None);
    assert_eq!(out.to_json(), serde_json::json!([]), "{}", out.render());
    let s = out.summary.expect("summary").to_json();
    assert_eq!(s["nx"], 2);
    assert_eq!(s["label_dim"], 2);
    assert_eq!(s["city_sets"], 1);
    assert_eq!(s["dynamics_jacobian_nnz"], 2);
}
