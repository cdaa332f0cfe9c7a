//! Readers for the public benchmark formats of `../shared/benchmarks/`,
//! converting each instance into the data JSON of its example model
//! (`examples/cetsp.tgx`, `examples/op.tgx`, `examples/ktsp.tgx`).
//!
//! # API
//!
//! * [`read_cetsp`], [`read_op`], [`read_ktsp`] read a file; the `*_str`
//!   variants ([`read_cetsp_str`], …) take a display name and the text.
//!   Each returns an [`Instance`]: `name` (the file stem), `kind`, `data`
//!   (a JSON object with exactly the data names the example model declares),
//!   `best_known` (always `None` from the readers: fill it from the maps
//!   below), `size` (number of targets / scoring points / points) and
//!   `notes` (quirks of this file worth telling the user, e.g. ignored `z`).
//!   [`Instance::data_json`] is the data file's text (one row per line).
//! * [`best_known_cetsp`] reads `best-known-2D10.txt` into name → length.
//! * [`best_known_op`] reads every `*.log` of `op/results` and returns, for
//!   one set (`chao64`, `chao66`, or a literal `NAME:` value), budget →
//!   the maximum score over the published methods.
//!   [`op_set_of`] maps an instance name (`chao_set_64_1_15`) to its set,
//!   [`Instance::budget`] gives an OP instance's budget.
//! * [`read`] dispatches on a [`Kind`]; [`Kind::of_path`] tells the kind
//!   from a benchmark path; [`Kind::model_path`] names the example model.
//! * [`list_instances`] lists a directory's `*.txt` files, sorted.
//! * Every failure is a [`FormatError`] naming the file and the 1-based
//!   line: `cetsp/2D/foo.txt:17: expected 5 numbers `x y z radius demand`,
//!   found 3`. Nothing here panics on malformed input.
//!
//! # Data written
//!
//! * CETSP → `center[N][2]`, `radius[N]`, `depot[2]`, `wmax`. The model's
//!   time is fixed to `[0, 1]`, so `wmax` caps the tour length: it is twice
//!   the nearest-neighbour tour through the centres (from and back to the
//!   depot), rounded up — a bound no optimal tour reaches.
//! * OP → `center[N][2]`, `sigma[N]` (the points after the start and end
//!   rows), `start[2]`, `finish[2]`, `tmax`, `r` (= [`POINT_RADIUS`]: the
//!   points become disks of that radius), `wmax` (= 1: travel time equals
//!   travel length, as in Chao's instances).
//! * KTSP → `points[K][2]`, `r` (= [`POINT_RADIUS`]), `vmax` (3), `amax`
//!   (1.5), `tfmax`: an upper bound on the tour time (1.25 × the time of the
//!   nearest-neighbour tour flown stopping at every point, bang-bang
//!   between stops), rounded up, for `tf free in [0, tfmax]`.
//!
//! # Format quirks found in the real files
//!
//! * CETSP: all files have CRLF line ends. Comment lines start with `//`
//!   and also occur after the data (demand statistics, "multiply by 100 to
//!   get back original form", "//0.0 0 depot in original form" — a comment
//!   that mentions the depot but is not the depot line). The depot line is
//!   `//Depot is X, Y, Z` in `2D/` and `//Depot: X, Y, Z` in `RND/`
//!   (comma-separated). A blank line separates the header from the rows.
//!   The `RND/` files have non-zero `z` (up to ~150); the 2D best-known
//!   values treat them as planar (z unused), so `z` is dropped and noted.
//!   Radii may be 0 (`pcb442rdmRad`: 28 targets, `rat195rdmRad`: 2).
//!   Sizes exclude the depot, so `d493rdmRad` has 492 targets and
//!   `dsj1000rdmRad` 999 (the name counts the depot).
//!   Neighbouring disks overlap in every file (the tgx front end's E0114
//!   rejects overlapping cities today; see the crate's tests).
//! * `best-known-2D10.txt`: name and value separated by a tab or by a
//!   space, two odd entries `test 20`, `test_2 31`; no header.
//! * OP: tab-separated, CRLF; the header is `Tmax P` with `P = 1`; the start
//!   and end rows have score 0 and count in the set's size (chao64: 62
//!   scoring points, chao66: 64). Results logs: `KEY:value;` fields, one
//!   record per line, a trailing `;`, LF line ends; the set names are
//!   `Chao diamond-shaped Set` (64 points) and `Chao squared-shaped Set`
//!   (66 points); the logs also hold the Tsiligirides sets.
//! * KTSP: `id x y`, space-separated, LF, ids `0..K-1` in order.

use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Radius of the disks that stand for point cities (OP, KTSP).
pub const POINT_RADIUS: f64 = 0.01;
/// The KTSP vehicle's speed bound.
pub const KTSP_VMAX: f64 = 3.0;
/// The KTSP vehicle's acceleration bound.
pub const KTSP_AMAX: f64 = 1.5;

/// Which benchmark family (and example model) an instance belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    /// Close-enough TSP (`cetsp/2D`, `cetsp/RND`) → `examples/cetsp.tgx`.
    Cetsp,
    /// Orienteering (`op/chao64`, `op/chao66`) → `examples/op.tgx`.
    Op,
    /// Kinematic TSP (`ktsp/`) → `examples/ktsp.tgx`.
    Ktsp,
}

impl Kind {
    /// `cetsp`, `op` or `ktsp`.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Cetsp => "cetsp",
            Kind::Op => "op",
            Kind::Ktsp => "ktsp",
        }
    }

    /// The kind of a benchmark file from its path: the nearest directory
    /// named `cetsp`/`2D`/`RND`, `op`/`chao64`/`chao66` or `ktsp`, else the
    /// file name (`chao_set_*`, `Tsiligirides*`).
    pub fn of_path(path: &Path) -> Option<Kind> {
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        if stem.starts_with("chao_set_") {
            return Some(Kind::Op);
        }
        if stem.starts_with("Tsiligirides") {
            return Some(Kind::Ktsp);
        }
        let dirs = path
            .parent()
            .map(|p| p.components().rev())
            .into_iter()
            .flatten();
        for c in dirs {
            match c.as_os_str().to_str() {
                Some("cetsp" | "2D" | "RND") => return Some(Kind::Cetsp),
                Some("op" | "chao64" | "chao66") => return Some(Kind::Op),
                Some("ktsp") => return Some(Kind::Ktsp),
                _ => {}
            }
        }
        None
    }

    /// The example model that takes this kind's data, relative to the
    /// repository root.
    pub fn model_path(self) -> &'static str {
        match self {
            Kind::Cetsp => "examples/cetsp.tgx",
            Kind::Op => "examples/op.tgx",
            Kind::Ktsp => "examples/ktsp.tgx",
        }
    }
}

/// One converted benchmark instance.
#[derive(Clone, Debug, PartialEq)]
pub struct Instance {
    /// The file stem (`rotatingDiamonds1`, `chao_set_64_1_15`).
    pub name: String,
    pub kind: Kind,
    /// The data JSON object of the example model.
    pub data: Value,
    /// The best published value, when the caller filled it in.
    pub best_known: Option<f64>,
    /// Number of targets (CETSP), scoring points (OP) or points (KTSP).
    pub size: usize,
    /// Things about this file the user may want to know.
    pub notes: Vec<String>,
}

impl Instance {
    /// The data file's text: a JSON object, one key per line in sorted
    /// order, tables one row per line, integral values without a decimal
    /// point.
    pub fn data_json(&self) -> String {
        let mut s = String::new();
        match &self.data {
            Value::Object(m) => {
                s.push_str("{\n");
                // sorted keys, whatever serde_json's map order is
                let mut items: Vec<(&String, &Value)> = m.iter().collect();
                items.sort_by(|a, b| a.0.cmp(b.0));
                let n = items.len();
                for (k, (key, v)) in items.into_iter().enumerate() {
                    let _ = write!(s, "  {}: ", Value::String(key.clone()));
                    write_value(&mut s, v, 2);
                    s.push_str(if k + 1 < n { ",\n" } else { "\n" });
                }
                s.push_str("}\n");
            }
            v => {
                write_value(&mut s, v, 0);
                s.push('\n');
            }
        }
        s
    }

    /// The travel budget of an OP instance (`tmax`), else `None`.
    pub fn budget(&self) -> Option<f64> {
        match self.kind {
            Kind::Op => self.data.get("tmax").and_then(Value::as_f64),
            _ => None,
        }
    }
}

fn fmt_num(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e15 {
        format!("{}", x as i64)
    } else {
        format!("{x}")
    }
}

fn write_value(s: &mut String, v: &Value, indent: usize) {
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) => s.push_str(&fmt_num(x)),
            None => s.push_str(&n.to_string()),
        },
        Value::Array(items) if items.iter().any(Value::is_array) => {
            s.push_str("[\n");
            let pad = " ".repeat(indent + 2);
            for (k, it) in items.iter().enumerate() {
                s.push_str(&pad);
                write_value(s, it, indent + 2);
                s.push_str(if k + 1 < items.len() { ",\n" } else { "\n" });
            }
            s.push_str(&" ".repeat(indent));
            s.push(']');
        }
        Value::Array(items) => {
            s.push('[');
            for (k, it) in items.iter().enumerate() {
                if k > 0 {
                    s.push_str(", ");
                }
                write_value(s, it, indent);
            }
            s.push(']');
        }
        other => s.push_str(&other.to_string()),
    }
}

/// A malformed or unreadable file: which file, which line (1-based; `None`
/// when the problem is the file as a whole), and what is wrong.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{file}{}: {message}", line_suffix(.line))]
pub struct FormatError {
    pub file: String,
    pub line: Option<usize>,
    pub message: String,
}

fn line_suffix(line: &Option<usize>) -> String {
    match line {
        Some(l) => format!(":{l}"),
        None => String::new(),
    }
}

/// Error constructor bound to one file.
struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn at(&self, line: usize, message: impl Into<String>) -> FormatError {
        FormatError {
            file: self.file.to_string(),
            line: Some(line),
            message: message.into(),
        }
    }

    fn whole(&self, message: impl Into<String>) -> FormatError {
        FormatError {
            file: self.file.to_string(),
            line: None,
            message: message.into(),
        }
    }

    /// A finite number in column `col` (1-based) named `what`.
    fn number(&self, line: usize, tok: &str, col: usize, what: &str) -> Result<f64, FormatError> {
        match tok.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            Ok(_) => Err(self.at(
                line,
                format!("`{tok}` is not a finite number (column {col}, `{what}`)"),
            )),
            Err(_) => Err(self.at(
                line,
                format!("`{tok}` is not a number (column {col}, `{what}`)"),
            )),
        }
    }

    /// Numbers of a whitespace-separated row with exactly `names.len()`
    /// columns.
    fn row(&self, line: usize, text: &str, names: &[&str]) -> Result<Vec<f64>, FormatError> {
        let toks: Vec<&str> = text.split_whitespace().collect();
        if toks.len() != names.len() {
            return Err(self.at(
                line,
                format!(
                    "expected {} numbers `{}`, found {}",
                    names.len(),
                    names.join(" "),
                    toks.len()
                ),
            ));
        }
        toks.iter()
            .zip(names)
            .enumerate()
            .map(|(k, (t, n))| self.number(line, t, k + 1, n))
            .collect()
    }
}

/// The lines of a text with 1-based numbers: a byte-order mark is skipped,
/// `\r\n`, `\n` and (in a file without `\n`) `\r` end lines.
fn numbered_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let sep = if !text.contains('\n') && text.contains('\r') {
        '\r'
    } else {
        '\n'
    };
    text.split(sep)
        .enumerate()
        .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)))
}

fn read_text(path: &Path) -> Result<(String, String), FormatError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| FormatError {
        file: name.clone(),
        line: None,
        message: format!("cannot read the file: {e}"),
    })?;
    match String::from_utf8(bytes) {
        Ok(t) => Ok((name, t)),
        Err(e) => {
            let at = e.utf8_error().valid_up_to();
            let bytes = e.into_bytes();
            let line = 1 + bytes[..at].iter().filter(|&&b| b == b'\n').count();
            Err(FormatError {
                file: name,
                line: Some(line),
                message: format!("the file is not valid UTF-8 (byte {at})"),
            })
        }
    }
}

fn stem(name: &str) -> String {
    Path::new(name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| name.to_string())
}

fn num(x: f64) -> Value {
    serde_json::Number::from_f64(x)
        .map(Value::Number)
        .unwrap_or(Value::Null)
}

fn pair(p: [f64; 2]) -> Value {
    Value::Array(vec![num(p[0]), num(p[1])])
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Leg lengths of the nearest-neighbour tour from `start` through every
/// point and back to `start`.
fn nn_legs(start: [f64; 2], pts: &[[f64; 2]]) -> Vec<f64> {
    let mut left: Vec<[f64; 2]> = pts.to_vec();
    let mut at = start;
    let mut legs = Vec::with_capacity(pts.len() + 1);
    while !left.is_empty() {
        let mut best = 0;
        let mut bd = f64::INFINITY;
        for (k, p) in left.iter().enumerate() {
            let d = dist(at, *p);
            if d < bd {
                bd = d;
                best = k;
            }
        }
        legs.push(bd);
        at = left.swap_remove(best);
    }
    legs.push(dist(at, start));
    legs
}

/// Reads a file of the given kind ([`read_cetsp`], [`read_op`] or
/// [`read_ktsp`]).
pub fn read(kind: Kind, path: &Path) -> Result<Instance, FormatError> {
    match kind {
        Kind::Cetsp => read_cetsp(path),
        Kind::Op => read_op(path),
        Kind::Ktsp => read_ktsp(path),
    }
}

// ------------------------------------------------------------------ CETSP

/// Reads a CETSP file (`cetsp/2D/*.txt`, `cetsp/RND/*.txt`).
pub fn read_cetsp(path: &Path) -> Result<Instance, FormatError> {
    let (name, text) = read_text(path)?;
    read_cetsp_str(&name, &text)
}

/// Reads a CETSP instance from its text; `name` is used in errors and its
/// file stem becomes the instance name.
pub fn read_cetsp_str(name: &str, text: &str) -> Result<Instance, FormatError> {
    const COLS: [&str; 5] = ["x", "y", "z", "radius", "demand"];
    let cx = Ctx { file: name };
    let mut centers: Vec<[f64; 2]> = Vec::new();
    let mut radii: Vec<f64> = Vec::new();
    let mut nonzero_z = 0usize;
    let mut depot: Option<([f64; 3], usize)> = None;
    let mut any = false;
    for (ln, raw) in numbered_lines(text) {
        let s = raw.trim();
        if s.is_empty() {
            continue;
        }
        any = true;
        if let Some(c) = s.strip_prefix("//") {
            if let Some(rest) = depot_rest(c.trim()) {
                if let Some((_, first)) = depot {
                    return Err(cx.at(
                        ln,
                        format!("a second depot line (the first is on line {first})"),
                    ));
                }
                depot = Some((parse_depot(&cx, ln, rest)?, ln));
            }
            continue;
        }
        let v = cx.row(ln, s, &COLS)?;
        if v[3] < 0.0 {
            return Err(cx.at(
                ln,
                format!("radius must not be negative, found {}", fmt_num(v[3])),
            ));
        }
        if v[2] != 0.0 {
            nonzero_z += 1;
        }
        centers.push([v[0], v[1]]);
        radii.push(v[3]);
    }
    if !any {
        return Err(cx.whole("empty file: expected rows `x y z radius demand` and a depot line"));
    }
    if centers.is_empty() {
        return Err(cx.whole("no target rows `x y z radius demand`"));
    }
    let Some((d, _)) = depot else {
        return Err(cx.whole("no depot line: expected `//Depot is X, Y, Z` or `//Depot: X, Y, Z`"));
    };
    let depot = [d[0], d[1]];
    let mut notes = Vec::new();
    if nonzero_z > 0 || d[2] != 0.0 {
        notes.push(format!(
            "z ignored (planar instance, as in the 2D best-known values): {nonzero_z} of {} targets have z != 0",
            centers.len()
        ));
    }
    let zero_r = radii.iter().filter(|&&r| r == 0.0).count();
    if zero_r > 0 {
        notes.push(format!("{zero_r} targets have radius 0 (points)"));
    }
    let nn: f64 = nn_legs(depot, &centers).iter().sum();
    let wmax = (2.0 * nn).ceil().max(1.0);
    let mut m = Map::new();
    m.insert(
        "center".into(),
        Value::Array(centers.iter().map(|&p| pair(p)).collect()),
    );
    m.insert(
        "radius".into(),
        Value::Array(radii.iter().map(|&r| num(r)).collect()),
    );
    m.insert("depot".into(), pair(depot));
    m.insert("wmax".into(), num(wmax));
    Ok(Instance {
        name: stem(name),
        kind: Kind::Cetsp,
        data: Value::Object(m),
        best_known: None,
        size: centers.len(),
        notes,
    })
}

/// The coordinates part of a depot comment (`Depot is …`, `Depot: …`).
fn depot_rest(c: &str) -> Option<&str> {
    let lower = c.to_ascii_lowercase();
    for p in ["depot is", "depot:"] {
        if lower.starts_with(p) {
            return c.get(p.len()..);
        }
    }
    None
}

fn parse_depot(cx: &Ctx<'_>, ln: usize, rest: &str) -> Result<[f64; 3], FormatError> {
    let toks: Vec<&str> = rest
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .collect();
    if toks.len() != 2 && toks.len() != 3 {
        return Err(cx.at(
            ln,
            format!(
                "expected the depot as `X, Y, Z` (or `X, Y`), found {} numbers",
                toks.len()
            ),
        ));
    }
    let mut p = [0.0; 3];
    for (k, t) in toks.iter().enumerate() {
        p[k] = cx.number(ln, t, k + 1, ["depot x", "depot y", "depot z"][k])?;
    }
    Ok(p)
}

/// Reads `best-known-2D10.txt` from the CETSP directory `dir`: instance
/// name → best known tour length.
pub fn best_known_cetsp(dir: &Path) -> Result<BTreeMap<String, f64>, FormatError> {
    let (name, text) = read_text(&dir.join("best-known-2D10.txt"))?;
    best_known_cetsp_str(&name, &text)
}

/// [`best_known_cetsp`] from the file's text.
pub fn best_known_cetsp_str(name: &str, text: &str) -> Result<BTreeMap<String, f64>, FormatError> {
    let cx = Ctx { file: name };
    let mut out = BTreeMap::new();
    let mut first_line: BTreeMap<String, usize> = BTreeMap::new();
    for (ln, raw) in numbered_lines(text) {
        let s = raw.trim();
        if s.is_empty() || s.starts_with("//") || s.starts_with('#') {
            continue;
        }
        let toks: Vec<&str> = s.split_whitespace().collect();
        if toks.len() != 2 {
            return Err(cx.at(
                ln,
                format!("expected `name value`, found {} fields", toks.len()),
            ));
        }
        let v = cx.number(ln, toks[1], 2, "value")?;
        if let Some(f) = first_line.get(toks[0]) {
            return Err(cx.at(
                ln,
                format!(
                    "a second entry for `{}` (the first is on line {f})",
                    toks[0]
                ),
            ));
        }
        first_line.insert(toks[0].to_string(), ln);
        out.insert(toks[0].to_string(), v);
    }
    if out.is_empty() {
        return Err(cx.whole("no entries `name value`"));
    }
    Ok(out)
}

// --------------------------------------------------------------------- OP

/// Reads a Chao orienteering file (`op/chao64/*.txt`, `op/chao66/*.txt`).
pub fn read_op(path: &Path) -> Result<Instance, FormatError> {
    let (name, text) = read_text(path)?;
    read_op_str(&name, &text)
}

/// Reads an orienteering instance from its text.
pub fn read_op_str(name: &str, text: &str) -> Result<Instance, FormatError> {
    let cx = Ctx { file: name };
    let mut header: Option<(f64, usize)> = None;
    let mut rows: Vec<([f64; 2], f64, usize)> = Vec::new();
    for (ln, raw) in numbered_lines(text) {
        let s = raw.trim();
        if s.is_empty() {
            continue;
        }
        if header.is_none() {
            let v = cx.row(ln, s, &["Tmax", "P"])?;
            if v[0] < 0.0 {
                return Err(cx.at(
                    ln,
                    format!(
                        "the budget Tmax must not be negative, found {}",
                        fmt_num(v[0])
                    ),
                ));
            }
            if v[1] != 1.0 {
                return Err(cx.at(
                    ln,
                    format!(
                        "P = {}: only single-path instances (P = 1) are supported",
                        fmt_num(v[1])
                    ),
                ));
            }
            header = Some((v[0], ln));
            continue;
        }
        let v = cx.row(ln, s, &["x", "y", "score"])?;
        if v[2] < 0.0 {
            return Err(cx.at(
                ln,
                format!("score must not be negative, found {}", fmt_num(v[2])),
            ));
        }
        rows.push(([v[0], v[1]], v[2], ln));
    }
    let Some((tmax, hl)) = header else {
        return Err(cx.whole("empty file: expected a header `Tmax P` and rows `x y score`"));
    };
    if rows.len() < 2 {
        return Err(cx.at(
            hl,
            format!(
                "expected a start row, an end row and scoring points `x y score` after the header, found {} rows",
                rows.len()
            ),
        ));
    }
    if rows.len() < 3 {
        return Err(cx.at(rows[1].2, "no scoring points after the start and end rows"));
    }
    let mut notes = Vec::new();
    for (what, r) in [("start", &rows[0]), ("end", &rows[1])] {
        if r.1 != 0.0 {
            notes.push(format!(
                "the {what} row (line {}) has score {}; it is always visited and not counted",
                r.2,
                fmt_num(r.1)
            ));
        }
    }
    let pts = &rows[2..];
    let mut m = Map::new();
    m.insert(
        "center".into(),
        Value::Array(pts.iter().map(|r| pair(r.0)).collect()),
    );
    m.insert(
        "sigma".into(),
        Value::Array(pts.iter().map(|r| num(r.1)).collect()),
    );
    m.insert("start".into(), pair(rows[0].0));
    m.insert("finish".into(), pair(rows[1].0));
    m.insert("tmax".into(), num(tmax));
    m.insert("r".into(), num(POINT_RADIUS));
    m.insert("wmax".into(), num(1.0));
    Ok(Instance {
        name: stem(name),
        kind: Kind::Op,
        data: Value::Object(m),
        best_known: None,
        size: pts.len(),
        notes,
    })
}

/// The results-log `NAME` of a set: `chao64` → `Chao diamond-shaped Set`,
/// `chao66` → `Chao squared-shaped Set`; anything else is taken literally.
pub fn op_set_log_name(set: &str) -> &str {
    match set {
        "chao64" => "Chao diamond-shaped Set",
        "chao66" => "Chao squared-shaped Set",
        s => s,
    }
}

/// The set of an OP instance name: `chao_set_64_1_15` → `chao64`.
pub fn op_set_of(instance: &str) -> Option<&'static str> {
    if instance.starts_with("chao_set_64_") {
        Some("chao64")
    } else if instance.starts_with("chao_set_66_") {
        Some("chao66")
    } else {
        None
    }
}

/// The best known score per budget of one set (see [`op_set_log_name`]):
/// the maximum over every method in every `*.log` file of `results_dir`.
pub fn best_known_op(results_dir: &Path, set: &str) -> Result<BTreeMap<u32, f64>, FormatError> {
    let rd = std::fs::read_dir(results_dir).map_err(|e| FormatError {
        file: results_dir.display().to_string(),
        line: None,
        message: format!("cannot read the directory: {e}"),
    })?;
    let mut logs: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "log"))
        .collect();
    logs.sort();
    let mut texts = Vec::new();
    for p in &logs {
        texts.push(read_text(p)?);
    }
    let refs: Vec<(&str, &str)> = texts
        .iter()
        .map(|(n, t)| (n.as_str(), t.as_str()))
        .collect();
    best_known_op_str(&refs, set).map_err(|e| {
        if logs.is_empty() {
            FormatError {
                file: results_dir.display().to_string(),
                line: None,
                message: "no `*.log` files".into(),
            }
        } else {
            e
        }
    })
}

/// [`best_known_op`] from `(name, text)` pairs of results logs.
pub fn best_known_op_str(
    logs: &[(&str, &str)],
    set: &str,
) -> Result<BTreeMap<u32, f64>, FormatError> {
    let want = op_set_log_name(set);
    let mut out: BTreeMap<u32, f64> = BTreeMap::new();
    for (name, text) in logs {
        let cx = Ctx { file: name };
        for (ln, raw) in numbered_lines(text) {
            let s = raw.trim();
            if s.is_empty() {
                continue;
            }
            let mut fields: BTreeMap<&str, &str> = BTreeMap::new();
            for f in s.split(';').map(str::trim).filter(|f| !f.is_empty()) {
                let Some((k, v)) = f.split_once(':') else {
                    return Err(cx.at(ln, format!("expected `KEY:value`, found `{f}`")));
                };
                fields.insert(k.trim(), v.trim());
            }
            for k in ["NAME", "METHOD", "BUDGET", "REWARDS"] {
                if !fields.contains_key(k) {
                    return Err(cx.at(ln, format!("missing field `{k}:`")));
                }
            }
            if fields["NAME"] != want {
                continue;
            }
            let b = fields["BUDGET"];
            let budget: u32 = b.parse().map_err(|_| {
                cx.at(
                    ln,
                    format!("`{b}` is not a non-negative integer budget (`BUDGET`)"),
                )
            })?;
            let r = fields["REWARDS"];
            let reward = cx.number(ln, r, 0, "REWARDS")?;
            let e = out.entry(budget).or_insert(reward);
            *e = e.max(reward);
        }
    }
    if out.is_empty() {
        let files: Vec<&str> = logs.iter().map(|(n, _)| *n).collect();
        return Err(FormatError {
            file: files.join(", "),
            line: None,
            message: format!("no results for the set `{want}`"),
        });
    }
    Ok(out)
}

// ------------------------------------------------------------------- KTSP

/// Reads a kinematic-TSP point set (`ktsp/Tsiligirides*_*.txt`).
pub fn read_ktsp(path: &Path) -> Result<Instance, FormatError> {
    let (name, text) = read_text(path)?;
    read_ktsp_str(&name, &text)
}

/// Reads a kinematic-TSP instance from its text.
pub fn read_ktsp_str(name: &str, text: &str) -> Result<Instance, FormatError> {
    let cx = Ctx { file: name };
    let mut pts: Vec<[f64; 2]> = Vec::new();
    let mut ids: BTreeMap<i64, usize> = BTreeMap::new();
    let mut in_order = true;
    for (ln, raw) in numbered_lines(text) {
        let s = raw.trim();
        if s.is_empty() {
            continue;
        }
        let v = cx.row(ln, s, &["id", "x", "y"])?;
        if v[0].fract() != 0.0 || v[0] < 0.0 || v[0] > 1e15 {
            return Err(cx.at(
                ln,
                format!(
                    "the id must be a non-negative integer, found {}",
                    fmt_num(v[0])
                ),
            ));
        }
        let id = v[0] as i64;
        if let Some(first) = ids.get(&id) {
            return Err(cx.at(
                ln,
                format!("a second point with id {id} (the first is on line {first})"),
            ));
        }
        if id != pts.len() as i64 {
            in_order = false;
        }
        ids.insert(id, ln);
        pts.push([v[1], v[2]]);
    }
    if pts.is_empty() {
        return Err(cx.whole("empty file: expected rows `id x y`"));
    }
    if pts.len() < 2 {
        return Err(cx.whole("a tour needs at least 2 points, found 1"));
    }
    let mut notes = Vec::new();
    if !in_order {
        notes.push(
            "the ids are not 0, 1, 2, ... in file order; points are kept in file order".into(),
        );
    }
    // A feasible tour: the nearest-neighbour order flown stopping at every
    // point, bang-bang between stops.
    let (vmax, amax) = (KTSP_VMAX, KTSP_AMAX);
    let stop_to_stop = |d: f64| {
        if d >= vmax * vmax / amax {
            d / vmax + vmax / amax
        } else {
            2.0 * (d / amax).sqrt()
        }
    };
    let t: f64 = nn_legs(pts[0], &pts[1..])
        .iter()
        .map(|&d| stop_to_stop(d))
        .sum();
    let tfmax = (1.25 * t).ceil().max(1.0);
    let mut m = Map::new();
    m.insert(
        "points".into(),
        Value::Array(pts.iter().map(|&p| pair(p)).collect()),
    );
    m.insert("r".into(), num(POINT_RADIUS));
    m.insert("vmax".into(), num(vmax));
    m.insert("amax".into(), num(amax));
    m.insert("tfmax".into(), num(tfmax));
    Ok(Instance {
        name: stem(name),
        kind: Kind::Ktsp,
        data: Value::Object(m),
        best_known: None,
        size: pts.len(),
        notes,
    })
}

// ------------------------------------------------------------------ files

/// The `*.txt` files of a directory, sorted by name.
pub fn list_instances(dir: &Path) -> Result<Vec<PathBuf>, FormatError> {
    let rd = std::fs::read_dir(dir).map_err(|e| FormatError {
        file: dir.display().to_string(),
        line: None,
        message: format!("cannot read the directory: {e}"),
    })?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "txt"))
        .collect();
    v.sort();
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kind_of_path() {
        let k = |p: &str| Kind::of_path(Path::new(p));
        assert_eq!(
            k("../shared/benchmarks/cetsp/2D/bubbles1.txt"),
            Some(Kind::Cetsp)
        );
        assert_eq!(k("RND/team1_100.txt"), Some(Kind::Cetsp));
        assert_eq!(k("/x/op/chao64/chao_set_64_1_15.txt"), Some(Kind::Op));
        assert_eq!(k("chao_set_66_1_005.txt"), Some(Kind::Op));
        assert_eq!(k("/b/ktsp/Tsiligirides1_025.txt"), Some(Kind::Ktsp));
        assert_eq!(k("/b/ktsp/other.txt"), Some(Kind::Ktsp));
        assert_eq!(k("/b/misc/other.txt"), None);
        assert_eq!(k(""), None);
    }

    #[test]
    fn nn_tour_of_a_square() {
        let legs = nn_legs([0.0, 0.0], &[[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
        assert_eq!(legs, vec![1.0, 1.0, 1.0, 1.0]);
    }

    #[test]
    fn numbers_print_without_needless_decimals() {
        assert_eq!(fmt_num(101.0), "101");
        assert_eq!(fmt_num(-7.0), "-7");
        assert_eq!(fmt_num(90.8348486101), "90.8348486101");
        assert_eq!(fmt_num(0.01), "0.01");
    }

    #[test]
    fn lone_cr_line_ends() {
        let v: Vec<(usize, &str)> = numbered_lines("a\rb\r").collect();
        assert_eq!(v, vec![(1, "a"), (2, "b"), (3, "")]);
        let v: Vec<(usize, &str)> = numbered_lines("\u{feff}a\r\nb\n").collect();
        assert_eq!(v, vec![(1, "a"), (2, "b"), (3, "")]);
    }
}
