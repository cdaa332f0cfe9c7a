//! Data files and data shapes.
//!
//! A data file is a JSON object whose keys are declared data names (and,
//! optionally, size names such as `N`), and whose values are numbers or
//! nested rectangular arrays of numbers:
//!
//! ```json
//! { "N": 3, "center": [[0, 0], [4, 0], [0, 4]], "radius": [1, 1, 0.5] }
//! ```
//!
//! # Size inference rule
//!
//! A name used as an extent in a data shape (`data center[N][2]`) is a *size*.
//! Its value is, in order of precedence:
//!
//! 1. given explicitly: a non-negative integer under the size's own key in
//!    the data file (or, without a data file, an inline `size N = 3` default);
//! 2. otherwise inferred from the first data item, in declaration order, whose
//!    declared shape uses the size: the size is that item's extent along the
//!    dimension where the size appears.
//!
//! Every other item using the size must agree with that value; a mismatch is
//! reported on the item that disagrees with "expected shape [3][2], got
//! [4][2]" and where the size was fixed. A size that no item determines is an
//! error. An empty array `[]` has shape `[0]` and matches any declared shape
//! whose first extent is 0.
//!
//! Values are stored row-major (the last index varies fastest), zero-based.

use std::collections::BTreeMap;
use std::fmt;

/// A numeric array: a scalar has an empty shape.
#[derive(Clone, Debug, PartialEq)]
pub struct DataValue {
    pub shape: Vec<usize>,
    /// Row-major values, `values.len() == shape.iter().product()`.
    pub values: Vec<f64>,
}

impl DataValue {
    pub fn scalar(v: f64) -> Self {
        DataValue {
            shape: Vec::new(),
            values: vec![v],
        }
    }

    pub fn is_scalar(&self) -> bool {
        self.shape.is_empty()
    }

    /// The element at a zero-based multi-index (as many indices as the rank).
    pub fn get(&self, idx: &[usize]) -> Option<f64> {
        if idx.len() != self.shape.len() {
            return None;
        }
        let mut flat = 0usize;
        for (&i, &n) in idx.iter().zip(&self.shape) {
            if i >= n {
                return None;
            }
            flat = flat * n + i;
        }
        self.values.get(flat).copied()
    }

    /// The shape written like a declaration: `[3][2]`, or `scalar`.
    pub fn shape_string(&self) -> String {
        shape_string(&self.shape)
    }
}

/// `[3][2]` for `[3, 2]`, `scalar` for `[]`.
pub fn shape_string(shape: &[usize]) -> String {
    if shape.is_empty() {
        return "scalar".to_string();
    }
    shape.iter().map(|n| format!("[{n}]")).collect()
}

/// Where something sits in a data file (1-based line and column).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct DataLoc {
    pub line: usize,
    pub column: usize,
    /// Byte offset in the file.
    pub byte: usize,
}

/// One item of a data file.
#[derive(Clone, Debug, PartialEq)]
pub struct DataItem {
    pub value: DataValue,
    /// Location of the item's key in the file.
    pub loc: DataLoc,
}

/// A loaded data file.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct DataFile {
    /// The path as given by the user (for messages).
    pub path: String,
    pub items: BTreeMap<String, DataItem>,
}

/// Why a data file could not be loaded.
#[derive(Clone, Debug, PartialEq)]
pub struct DataError {
    pub path: String,
    pub loc: DataLoc,
    pub message: String,
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}",
            self.path, self.loc.line, self.loc.column, self.message
        )
    }
}

impl std::error::Error for DataError {}

/// Parses a data file's text. Malformed JSON, a non-object top level, or a
/// value that is not a number or a rectangular array of numbers is an error
/// that names the file, line and column.
pub fn parse_data(path: &str, text: &str) -> Result<DataFile, DataError> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| DataError {
        path: path.to_string(),
        loc: byte_of(text, e.line(), e.column()),
        message: format!("malformed JSON: {e}"),
    })?;
    let serde_json::Value::Object(map) = value else {
        return Err(DataError {
            path: path.to_string(),
            loc: DataLoc {
                line: 1,
                column: 1,
                byte: 0,
            },
            message: "a data file must be a JSON object whose keys are data names".into(),
        });
    };
    let mut items = BTreeMap::new();
    for (key, v) in &map {
        let loc = locate_key(text, key);
        let mut shape = Vec::new();
        let mut values = Vec::new();
        let mut at = Vec::new();
        flatten(v, key, 0, &mut shape, &mut values, &mut at).map_err(|message| DataError {
            path: path.to_string(),
            // At the offending entry where the text can be walked to it.
            loc: locate_entry(text, loc.byte, &at).map_or(loc, |b| loc_of(text, b)),
            message: format!("data item `{key}`: {message}"),
        })?;
        items.insert(
            key.clone(),
            DataItem {
                value: DataValue { shape, values },
                loc,
            },
        );
    }
    Ok(DataFile {
        path: path.to_string(),
        items,
    })
}

/// Depth-first flattening of a rectangular array. `shape` is fixed by the
/// first element seen at each depth; later elements must agree. On an
/// error `index` holds the 0-based position of the offending entry.
fn flatten(
    v: &serde_json::Value,
    at: &str,
    depth: usize,
    shape: &mut Vec<usize>,
    out: &mut Vec<f64>,
    index: &mut Vec<usize>,
) -> Result<(), String> {
    const MAX_DEPTH: usize = 32;
    if depth > MAX_DEPTH {
        return Err(format!("arrays nested deeper than {MAX_DEPTH} levels"));
    }
    match v {
        serde_json::Value::Number(n) => {
            if shape.len() > depth {
                return Err(format!(
                    "`{at}` is a number, but other entries at this depth are arrays (arrays must be rectangular)"
                ));
            }
            let x = n
                .as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("`{at}` = {n} is not a finite number"))?;
            out.push(x);
            Ok(())
        }
        serde_json::Value::Array(a) => {
            if depth == shape.len() {
                if depth > 0 && !out.is_empty() {
                    return Err(format!(
                        "`{at}` is an array, but other entries at this depth are numbers (arrays must be rectangular)"
                    ));
                }
                shape.push(a.len());
            } else if shape[depth] != a.len() {
                return Err(format!(
                    "`{at}` has {} entries, but earlier rows have {} (arrays must be rectangular)",
                    a.len(),
                    shape[depth]
                ));
            }
            for (k, e) in a.iter().enumerate() {
                // Messages use 1-based indices like the language does.
                index.push(k);
                flatten(e, &format!("{at}[{}]", k + 1), depth + 1, shape, out, index)?;
                index.pop();
            }
            // An empty array below the top fixes no deeper extents; a sibling
            // that is non-empty then disagrees through the extent check above.
            Ok(())
        }
        serde_json::Value::Bool(_) => Err(format!("`{at}` is a boolean; expected a number")),
        serde_json::Value::Null => Err(format!("`{at}` is null; expected a number")),
        serde_json::Value::String(_) => Err(format!("`{at}` is a string; expected a number")),
        serde_json::Value::Object(_) => Err(format!("`{at}` is an object; expected a number")),
    }
}

/// The byte where the entry at the 0-based `index` path of the value of
/// the key quoted at byte `key` starts, walking the (valid) JSON text.
fn locate_entry(text: &str, key: usize, index: &[usize]) -> Option<usize> {
    let b = text.as_bytes();
    let ws = |mut p: usize| {
        while p < b.len() && b[p].is_ascii_whitespace() {
            p += 1;
        }
        p
    };
    // Past a string starting at `p` (its opening quote).
    let string_end = |mut p: usize| {
        p += 1;
        while p < b.len() && b[p] != b'"' {
            p += if b[p] == b'\\' { 2 } else { 1 };
        }
        p + 1
    };
    let skip_value = |mut p: usize| -> usize {
        match b.get(p) {
            Some(b'"') => string_end(p),
            Some(b'[' | b'{') => {
                let mut depth = 0usize;
                while p < b.len() {
                    match b[p] {
                        b'"' => {
                            p = string_end(p);
                            continue;
                        }
                        b'[' | b'{' => depth += 1,
                        b']' | b'}' => {
                            depth -= 1;
                            if depth == 0 {
                                return p + 1;
                            }
                        }
                        _ => {}
                    }
                    p += 1;
                }
                p
            }
            _ => {
                while p < b.len()
                    && !matches!(b[p], b',' | b']' | b'}')
                    && !b[p].is_ascii_whitespace()
                {
                    p += 1;
                }
                p
            }
        }
    };
    let mut p = ws(string_end(key));
    if b.get(p) != Some(&b':') {
        return None;
    }
    p = ws(p + 1);
    for &i in index {
        if b.get(p) != Some(&b'[') {
            return None;
        }
        p = ws(p + 1);
        for _ in 0..i {
            p = ws(skip_value(p));
            if b.get(p) != Some(&b',') {
                return None;
            }
            p = ws(p + 1);
        }
    }
    (p < b.len()).then_some(p)
}

/// Best-effort location of `"key"` followed by `:` in the JSON text.
fn locate_key(text: &str, key: &str) -> DataLoc {
    let needle = format!("\"{key}\"");
    let mut from = 0;
    while let Some(off) = text[from..].find(&needle) {
        let start = from + off;
        let after = &text[start + needle.len()..];
        if after.trim_start().starts_with(':') {
            return loc_of(text, start);
        }
        from = start + needle.len();
    }
    DataLoc {
        line: 1,
        column: 1,
        byte: 0,
    }
}

/// The location of a 1-based line and (char) column; a column of 0 means
/// the line's start.
fn byte_of(text: &str, line: usize, column: usize) -> DataLoc {
    let mut start = 0usize;
    for _ in 1..line.max(1) {
        match text[start..].find('\n') {
            Some(p) => start += p + 1,
            None => break,
        }
    }
    let line_text = &text[start..];
    let byte = start
        + line_text
            .char_indices()
            .nth(column.saturating_sub(1))
            .map(|(b, _)| b)
            .unwrap_or(line_text.len());
    let mut loc = loc_of(text, byte);
    loc.byte = byte;
    loc
}

/// 1-based line and column (in characters) of a byte offset.
pub fn loc_of(text: &str, byte: usize) -> DataLoc {
    let byte = byte.min(text.len());
    let before = &text[..byte];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map(|p| p + 1).unwrap_or(0);
    let column = before[line_start..].chars().count() + 1;
    DataLoc { line, column, byte }
}

/// One extent of a declared data shape.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Dim {
    /// A literal extent: `[2]`.
    Fixed(usize),
    /// A size name: `[N]`.
    Size(String),
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Dim::Fixed(n) => write!(f, "{n}"),
            Dim::Size(s) => write!(f, "{s}"),
        }
    }
}

/// Values of sizes, with where each was fixed (for messages).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SizeEnv {
    pub values: BTreeMap<String, (usize, SizeOrigin)>,
}

/// Where a size's value came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SizeOrigin {
    /// Given explicitly (data file key or inline default).
    Explicit,
    /// Inferred from this data item's extent along dimension `dim` (0-based).
    Inferred { item: String, dim: usize },
}

impl SizeEnv {
    pub fn get(&self, name: &str) -> Option<usize> {
        self.values.get(name).map(|v| v.0)
    }
}

/// A disagreement between a declared shape and an actual one.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ShapeMismatch {
    /// The expected shape as far as it is known, like `[3][2]` or `[N][2]`.
    pub expected: String,
    pub got: String,
    /// Extra explanation, e.g. "N = 3 was inferred from `center`".
    pub note: Option<String>,
}

/// Checks an actual shape against a declared one, inferring sizes not yet in
/// `env` (rule 2 of the module docs). On a mismatch `env` is left unchanged.
pub fn match_shape(
    item: &str,
    declared: &[Dim],
    got: &[usize],
    env: &mut SizeEnv,
) -> Result<(), ShapeMismatch> {
    let expected_str = |env: &SizeEnv| -> String {
        if declared.is_empty() {
            return "scalar".into();
        }
        declared
            .iter()
            .map(|d| match d {
                Dim::Fixed(n) => format!("[{n}]"),
                Dim::Size(s) => match env.get(s) {
                    Some(n) => format!("[{n}]"),
                    None => format!("[{s}]"),
                },
            })
            .collect()
    };
    // `[]` matches any shape whose leading extent is 0.
    let empty_ok = got == [0] && !declared.is_empty();
    if got.len() != declared.len() && !empty_ok {
        return Err(ShapeMismatch {
            expected: expected_str(env),
            got: shape_string(got),
            note: Some(format!(
                "`{item}` is declared with {} {}, the data has {}",
                declared.len(),
                plural(declared.len(), "index", "indices"),
                got.len()
            )),
        });
    }
    let mut new: Vec<(String, usize, usize)> = Vec::new();
    for (k, d) in declared.iter().enumerate() {
        let n = if empty_ok && k > 0 {
            continue;
        } else {
            got[k]
        };
        match d {
            Dim::Fixed(m) if *m != n => {
                return Err(ShapeMismatch {
                    expected: expected_str(env),
                    got: shape_string(got),
                    note: None,
                });
            }
            Dim::Fixed(_) => {}
            Dim::Size(s) => {
                let known = env
                    .get(s)
                    .or_else(|| new.iter().find(|(t, _, _)| t == s).map(|x| x.1));
                match known {
                    Some(m) if m != n => {
                        let note = match env.values.get(s) {
                            Some((_, SizeOrigin::Explicit)) => {
                                format!("{s} = {m} is given explicitly")
                            }
                            Some((_, SizeOrigin::Inferred { item: from, dim })) => format!(
                                "{s} = {m} was inferred from the {} extent of `{from}`",
                                ordinal(dim + 1)
                            ),
                            None => format!("{s} is used twice in the shape of `{item}`"),
                        };
                        return Err(ShapeMismatch {
                            expected: expected_str(env),
                            got: shape_string(got),
                            note: Some(note),
                        });
                    }
                    Some(_) => {}
                    None => new.push((s.clone(), n, k)),
                }
            }
        }
    }
    for (s, n, k) in new {
        env.values.insert(
            s,
            (
                n,
                SizeOrigin::Inferred {
                    item: item.to_string(),
                    dim: k,
                },
            ),
        );
    }
    Ok(())
}

fn plural<'a>(n: usize, one: &'a str, many: &'a str) -> &'a str {
    if n == 1 {
        one
    } else {
        many
    }
}

/// `1st`, `2nd`, `3rd`, `4th`, …
pub fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (1, 11) | (2, 12) | (3, 13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_numbers_and_tables() {
        let f = parse_data(
            "d.json",
            r#"{ "N": 3, "center": [[0, 0], [4, 0.5], [0, 4]], "r": [1, 2, 3] }"#,
        )
        .unwrap();
        assert_eq!(f.items["N"].value, DataValue::scalar(3.0));
        let c = &f.items["center"].value;
        assert_eq!(c.shape, vec![3, 2]);
        assert_eq!(c.get(&[1, 1]), Some(0.5));
        assert_eq!(c.get(&[3, 0]), None);
        assert_eq!(c.shape_string(), "[3][2]");
    }

    #[test]
    fn malformed_json_names_line_and_column() {
        let e = parse_data("inst.json", "{\n  \"N\": 3,\n  \"r\": [1, 2,, 3]\n}").unwrap_err();
        assert_eq!(e.path, "inst.json");
        // serde_json points at the second comma
        assert_eq!((e.loc.line, e.loc.column, e.loc.byte), (3, 14, 25));
        assert!(e.message.starts_with("malformed JSON: expected value"));
    }

    #[test]
    fn ragged_arrays_are_rejected_with_the_row() {
        let e = parse_data("d.json", "{\n \"c\": [[1, 2], [3]]\n}").unwrap_err();
        // At the offending row, not the key.
        assert_eq!((e.loc.line, e.loc.column), (2, 16));
        assert_eq!(
            e.message,
            "data item `c`: `c[2]` has 1 entries, but earlier rows have 2 (arrays must be rectangular)"
        );
        let e = parse_data("d.json", "{\"c\": [1, [3]]}").unwrap_err();
        assert!(e.message.contains("`c[2]` is an array"), "{}", e.message);
        assert_eq!(e.loc.column, 11);
        // Through strings and nested rows.
        let e = parse_data(
            "d.json",
            "{\"s\": \"a,]\", \"c\": [[[1], [2]], [[3], [4, 5]]]}",
        )
        .unwrap_err();
        assert_eq!(e.loc.byte, 37, "{}", e.message);
        let e = parse_data("d.json", "{\"c\": [[1], 3]}").unwrap_err();
        assert!(e.message.contains("`c[2]` is a number"), "{}", e.message);
        let e = parse_data("d.json", "{\"c\": [true]}").unwrap_err();
        assert_eq!(
            e.message,
            "data item `c`: `c[1]` is a boolean; expected a number"
        );
    }

    #[test]
    fn top_level_must_be_an_object() {
        let e = parse_data("d.json", "[1, 2]").unwrap_err();
        assert!(e.message.contains("JSON object"));
        let e = parse_data("d.json", "").unwrap_err();
        assert_eq!(e.loc.line, 1);
    }

    #[test]
    fn overflowing_numbers_are_errors() {
        let e = parse_data("d.json", "{\"a\": 1e999}").unwrap_err();
        assert!(e.message.contains("out of range"), "{}", e.message);
    }

    #[test]
    fn sizes_are_inferred_then_checked() {
        let mut env = SizeEnv::default();
        let n = Dim::Size("N".into());
        match_shape("center", &[n.clone(), Dim::Fixed(2)], &[3, 2], &mut env).unwrap();
        assert_eq!(env.get("N"), Some(3));
        let e = match_shape("radius", std::slice::from_ref(&n), &[4], &mut env).unwrap_err();
        assert_eq!(e.expected, "[3]");
        assert_eq!(e.got, "[4]");
        assert_eq!(
            e.note.as_deref(),
            Some("N = 3 was inferred from the 1st extent of `center`")
        );
        let e = match_shape("center", &[n.clone(), Dim::Fixed(2)], &[3, 3], &mut env).unwrap_err();
        assert_eq!((e.expected.as_str(), e.got.as_str()), ("[3][2]", "[3][3]"));
        let e = match_shape("tau", std::slice::from_ref(&n), &[], &mut env).unwrap_err();
        assert_eq!(e.got, "scalar");
        assert_eq!(
            e.note.as_deref(),
            Some("`tau` is declared with 1 index, the data has 0")
        );
        // empty arrays match a zero leading extent
        let mut env = SizeEnv::default();
        match_shape(
            "obs",
            &[Dim::Size("M".into()), Dim::Fixed(2)],
            &[0],
            &mut env,
        )
        .unwrap();
        assert_eq!(env.get("M"), Some(0));
    }

    #[test]
    fn ordinals() {
        assert_eq!(ordinal(1), "1st");
        assert_eq!(ordinal(2), "2nd");
        assert_eq!(ordinal(12), "12th");
        assert_eq!(ordinal(23), "23rd");
    }
}
