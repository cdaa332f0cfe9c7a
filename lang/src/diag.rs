//! Diagnostics: small span-carrying data, turned into prose once, at the edge.
//!
//! Passes return `Vec<Diagnostic>`; the CLI calls [`render`] (rustc-style
//! text) or [`to_json`] (`--message-format json`). Neither depends on a
//! terminal: [`render`] never emits colour; [`render_styled`] does when asked.
//!
//! # Error codes
//!
//! Syntax (owned by `parse/`), `E00xx`:
//!
//! | code  | meaning |
//! |-------|---------|
//! | E0001 | the file is not valid UTF-8 (points at the first bad byte) |
//! | E0002 | a control character (NUL, ...) outside a comment |
//! | E0003 | nesting deeper than the limit ([`crate::parse::MAX_NESTING`]) |
//! | E0004 | syntax error: unexpected token, "expected …" |
//! | E0005 | an opening `(` `[` `{` is never closed |
//! | E0006 | a closing `)` `]` `}` that matches no opener, or the wrong one |
//! | E0007 | a number too large for f64 |
//! | E0008 | a strict inequality `<` / `>` (use `<=` / `>=`) |
//! | E0009 | an expression too deep/long to handle ([`crate::parse::MAX_DEPTH`], [`crate::parse::MAX_OP_RUN`]) |
//! | E0010 | an unterminated `/* */` comment |
//! | E0011 | a missing `;` between statements of a block |
//! | E0012 | an empty file, or one with no `problem NAME` |
//!
//! Semantic checks (owned by the resolve/check/lower passes) use codes from
//! `E0100` upward and document them next to the code that emits them.

use crate::span::{ceil_char_boundary, floor_char_boundary, LineIndex, Span};
use std::fmt::Write as _;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Severity {
    Error,
    Warning,
    Note,
}

impl Severity {
    pub fn as_str(self) -> &'static str {
        match self {
            Severity::Error => "error",
            Severity::Warning => "warning",
            Severity::Note => "note",
        }
    }
}

/// A span with a short message shown under it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Label {
    pub span: Span,
    pub message: String,
}

/// One diagnostic: what went wrong, where, and how to fix it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    pub severity: Severity,
    /// Stable code such as `"E0004"` (see the table in this module's docs).
    pub code: &'static str,
    pub message: String,
    /// The main location (`^^^` in the rendering).
    pub primary: Label,
    /// Related locations (`---` in the rendering).
    pub secondary: Vec<Label>,
    pub help: Option<String>,
    /// Extra `= note: ...` lines.
    pub notes: Vec<String>,
}

impl Diagnostic {
    pub fn new(
        severity: Severity,
        code: &'static str,
        message: impl Into<String>,
        span: Span,
        label: impl Into<String>,
    ) -> Diagnostic {
        Diagnostic {
            severity,
            code,
            message: message.into(),
            primary: Label {
                span,
                message: label.into(),
            },
            secondary: Vec::new(),
            help: None,
            notes: Vec::new(),
        }
    }

    pub fn error(
        code: &'static str,
        message: impl Into<String>,
        span: Span,
        label: impl Into<String>,
    ) -> Diagnostic {
        Diagnostic::new(Severity::Error, code, message, span, label)
    }

    pub fn warning(
        code: &'static str,
        message: impl Into<String>,
        span: Span,
        label: impl Into<String>,
    ) -> Diagnostic {
        Diagnostic::new(Severity::Warning, code, message, span, label)
    }

    pub fn with_help(mut self, help: impl Into<String>) -> Diagnostic {
        self.help = Some(help.into());
        self
    }

    pub fn with_secondary(mut self, span: Span, message: impl Into<String>) -> Diagnostic {
        self.secondary.push(Label {
            span,
            message: message.into(),
        });
        self
    }

    pub fn with_note(mut self, note: impl Into<String>) -> Diagnostic {
        self.notes.push(note.into());
        self
    }

    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }

    /// The primary span.
    pub fn span(&self) -> Span {
        self.primary.span
    }
}

/// Whether any diagnostic is an error.
pub fn has_errors(diags: &[Diagnostic]) -> bool {
    diags.iter().any(Diagnostic::is_error)
}

/// Colour or not, for [`render_styled`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    Plain,
    Color,
}

/// Render diagnostics like rustc, without colour:
///
/// ```text
/// error[E0011]: expected `;` after this statement
///  --> model.tgx:3:20
///   |
/// 3 | dynamics { x1' = x3 x2' = x4 }
///   |                    ^ expected `;`
///   |
///   = help: statements in a block are separated by `;`
/// ```
///
/// Diagnostics are separated by a blank line. Spans out of range or not on
/// char boundaries are clamped, never a panic.
pub fn render(diags: &[Diagnostic], file_name: &str, source: &str) -> String {
    render_styled(diags, file_name, source, Style::Plain)
}

/// [`render`] with optional ANSI colour (for a terminal).
pub fn render_styled(diags: &[Diagnostic], file_name: &str, source: &str, style: Style) -> String {
    let mut out = String::new();
    let ix = LineIndex::new(source);
    for (k, d) in diags.iter().enumerate() {
        if k > 0 {
            out.push('\n');
        }
        render_one(&mut out, d, file_name, source, &ix, style);
    }
    out
}

/// Source lines longer than this (in chars) are shown as a window.
const MAX_LINE: usize = 120;

struct Paint(Style);

impl Paint {
    fn wrap(&self, code: &str, s: &str) -> String {
        match self.0 {
            Style::Plain => s.to_string(),
            Style::Color => format!("\x1b[{code}m{s}\x1b[0m"),
        }
    }
}

fn clamp(span: Span, source: &str) -> Span {
    let start = floor_char_boundary(source, span.start.min(source.len()));
    let end = floor_char_boundary(source, span.end.min(source.len())).max(start);
    Span { start, end }
}

/// Byte range of the line containing `pos` (without the newline), looked
/// for at most `reach` bytes either side of `pos`; the flags tell whether
/// the line goes on beyond the range (a long line is shown as a window, so
/// it need not be scanned whole for every diagnostic).
fn line_bounds(source: &str, pos: usize, reach: usize) -> (usize, usize, bool, bool) {
    let lo = floor_char_boundary(source, pos.saturating_sub(reach));
    let hi = ceil_char_boundary(source, pos.saturating_add(reach));
    let (start, cut_pre) = match source[lo..pos].rfind('\n') {
        Some(i) => (lo + i + 1, false),
        None => (lo, lo > 0),
    };
    let (end, cut_post) = match source[pos..hi].find('\n') {
        Some(i) => (pos + i, false),
        None => (hi, hi < source.len()),
    };
    (start, end, cut_pre, cut_post)
}

/// Bytes either side of a label that a source line is scanned for: enough
/// for [`MAX_LINE`] chars of up to 4 bytes, and labels nearby.
const LINE_REACH: usize = 16 * MAX_LINE;

/// Display text for a source line: tabs become 4 spaces, control chars a
/// replacement char, a trailing `\r` dropped. Returns the text and, for each
/// char of the original line, its display column.
fn display_line(line: &str) -> (String, Vec<(usize, usize)>) {
    let line = line.strip_suffix('\r').unwrap_or(line);
    let mut text = String::new();
    let mut cols = Vec::new(); // (byte offset in line, display column)
    let mut col = 0;
    for (i, c) in line.char_indices() {
        cols.push((i, col));
        match c {
            '\t' => {
                text.push_str("    ");
                col += 4;
            }
            c if c.is_control() => {
                text.push('\u{FFFD}');
                col += 1;
            }
            c => {
                text.push(c);
                col += 1;
            }
        }
    }
    cols.push((line.len(), col));
    (text, cols)
}

fn col_of(cols: &[(usize, usize)], byte: usize) -> usize {
    match cols.binary_search_by_key(&byte, |&(b, _)| b) {
        Ok(i) => cols[i].1,
        Err(i) => cols[i.saturating_sub(1).min(cols.len() - 1)].1,
    }
}

fn render_one(
    out: &mut String,
    d: &Diagnostic,
    file_name: &str,
    source: &str,
    ix: &LineIndex<'_>,
    style: Style,
) {
    let p = Paint(style);
    let sev_color = match d.severity {
        Severity::Error => "1;31",
        Severity::Warning => "1;33",
        Severity::Note => "1;36",
    };
    let head = format!("{}[{}]", d.severity.as_str(), d.code);
    let _ = writeln!(
        out,
        "{}{}",
        p.wrap(sev_color, &head),
        p.wrap("1", &format!(": {}", d.message))
    );
    // Nothing to point into (a file that could not be read): the file's
    // name, no line.
    if source.is_empty() && matches!(d.code, "E0120" | "E0117") {
        let _ = writeln!(out, " {} {file_name}", p.wrap("1;34", "-->"));
        for n in &d.notes {
            let _ = writeln!(out, "  {} note: {n}", p.wrap("1;34", "="));
        }
        if let Some(h) = &d.help {
            let _ = writeln!(out, "  {} help: {h}", p.wrap("1;34", "="));
        }
        return;
    }
    let primary = clamp(d.primary.span, source);
    let (line, col) = ix.line_col(primary.start);
    // Labels: primary first, then secondary; grouped by line.
    let mut labels: Vec<(Span, &str, bool)> = vec![(primary, d.primary.message.as_str(), true)];
    for s in &d.secondary {
        labels.push((clamp(s.span, source), s.message.as_str(), false));
    }
    let mut lines: Vec<usize> = labels.iter().map(|(s, _, _)| ix.line(s.start)).collect();
    lines.sort_unstable();
    lines.dedup();
    let width = lines.last().copied().unwrap_or(line).to_string().len();
    let pad = " ".repeat(width);
    let bar = p.wrap("1;34", "|");
    let _ = writeln!(
        out,
        "{pad}{} {file_name}:{line}:{col}",
        p.wrap("1;34", "-->")
    );
    let _ = writeln!(out, "{pad} {bar}");
    let mut prev_line: Option<usize> = None;
    for &ln in &lines {
        if let Some(pl) = prev_line {
            if ln > pl + 1 {
                let _ = writeln!(out, "{}", p.wrap("1;34", "..."));
            }
        }
        prev_line = Some(ln);
        // Byte start of this line: take it from any label on the line.
        let Some(&(first_span, _, _)) = labels.iter().find(|(s, _, _)| ix.line(s.start) == ln)
        else {
            continue;
        };
        let (ls, le, cut_pre, cut_post) = line_bounds(source, first_span.start, LINE_REACH);
        let (text, cols) = display_line(&source[ls..le]);
        // Primary label first on each line, then secondaries in order.
        let mut on_line: Vec<&(Span, &str, bool)> = labels
            .iter()
            .filter(|(s, _, _)| ix.line(s.start) == ln)
            .collect();
        on_line.sort_by_key(|(s, _, prim)| (!*prim, s.start));
        // Very long lines are shown as a window around the first label.
        let total = text.chars().count();
        let anchor = on_line
            .first()
            .map(|(s, _, _)| col_of(&cols, s.start.saturating_sub(ls)))
            .unwrap_or(0);
        let (ws, we) = if total > MAX_LINE {
            let ws = anchor.saturating_sub(MAX_LINE / 3);
            (ws, (ws + MAX_LINE).min(total))
        } else {
            (0, total)
        };
        let pre = if ws > 0 || cut_pre { "..." } else { "" };
        let post = if we < total || cut_post { "..." } else { "" };
        let shown: String = text.chars().skip(ws).take(we - ws).collect();
        let _ = writeln!(
            out,
            "{} {bar} {}",
            p.wrap("1;34", &format!("{ln:>width$}")),
            format!("{pre}{shown}{post}").trim_end()
        );
        for (s, msg, prim) in on_line {
            let c0 = col_of(&cols, s.start.saturating_sub(ls)).clamp(ws, we);
            let send = s.end.min(le).max(s.start);
            let c1 = col_of(&cols, send.saturating_sub(ls)).clamp(ws, we);
            let n = c1.saturating_sub(c0).max(1);
            let c0 = c0 - ws + pre.len();
            let mark = if *prim { "^" } else { "-" };
            let underline = mark.repeat(n);
            let color = if *prim { sev_color } else { "1;34" };
            let tail = if msg.is_empty() {
                String::new()
            } else {
                format!(" {msg}")
            };
            let _ = writeln!(
                out,
                "{pad} {bar} {}{}",
                " ".repeat(c0),
                p.wrap(color, &format!("{underline}{tail}"))
            );
        }
    }
    if d.help.is_some() || !d.notes.is_empty() {
        let _ = writeln!(out, "{pad} {bar}");
    }
    for n in &d.notes {
        let _ = writeln!(out, "{pad} {} note: {n}", p.wrap("1;34", "="));
    }
    if let Some(h) = &d.help {
        let _ = writeln!(out, "{pad} {} help: {h}", p.wrap("1;34", "="));
    }
}

/// The diagnostics as a JSON array (for `--message-format json`). Each
/// element: `file`, `severity`, `code`, `message`, `line`, `column`,
/// `end_line`, `end_column` (1-based, columns in chars, end exclusive),
/// `byte_start`, `byte_end`, `label`, `help` (string or null), `notes`,
/// `secondary` (array of `{line, column, end_line, end_column, byte_start,
/// byte_end, label}`).
pub fn to_json(diags: &[Diagnostic], file_name: &str, source: &str) -> String {
    serde_json::Value::Array(to_json_values(diags, file_name, source)).to_string()
}

/// The elements of [`to_json`], one per diagnostic (the source's line
/// index is built once).
pub fn to_json_values(
    diags: &[Diagnostic],
    file_name: &str,
    source: &str,
) -> Vec<serde_json::Value> {
    let ix = LineIndex::new(source);
    diags
        .iter()
        .map(|d| json_value(d, file_name, source, &ix))
        .collect()
}

fn loc_json(
    span: Span,
    source: &str,
    ix: &LineIndex<'_>,
    label: &str,
) -> serde_json::Map<String, serde_json::Value> {
    use serde_json::Value;
    let s = clamp(span, source);
    let (line, column) = ix.line_col(s.start);
    let (end_line, end_column) = ix.line_col(s.end);
    let mut m = serde_json::Map::new();
    m.insert("line".into(), Value::from(line));
    m.insert("column".into(), Value::from(column));
    m.insert("end_line".into(), Value::from(end_line));
    m.insert("end_column".into(), Value::from(end_column));
    m.insert("byte_start".into(), Value::from(span.start));
    m.insert("byte_end".into(), Value::from(span.end));
    m.insert("label".into(), Value::from(label));
    m
}

/// One diagnostic as a JSON object (see [`to_json`]; for many, use
/// [`to_json_values`]).
pub fn to_json_value(d: &Diagnostic, file_name: &str, source: &str) -> serde_json::Value {
    json_value(d, file_name, source, &LineIndex::new(source))
}

fn json_value(
    d: &Diagnostic,
    file_name: &str,
    source: &str,
    ix: &LineIndex<'_>,
) -> serde_json::Value {
    use serde_json::Value;
    let mut m = serde_json::Map::new();
    m.insert("file".into(), Value::from(file_name));
    m.insert("severity".into(), Value::from(d.severity.as_str()));
    m.insert("code".into(), Value::from(d.code));
    m.insert("message".into(), Value::from(d.message.as_str()));
    m.extend(loc_json(d.primary.span, source, ix, &d.primary.message));
    m.insert(
        "help".into(),
        d.help.as_deref().map(Value::from).unwrap_or(Value::Null),
    );
    m.insert(
        "notes".into(),
        Value::Array(d.notes.iter().map(|n| Value::from(n.as_str())).collect()),
    );
    m.insert(
        "secondary".into(),
        Value::Array(
            d.secondary
                .iter()
                .map(|l| Value::Object(loc_json(l.span, source, ix, &l.message)))
                .collect(),
        ),
    );
    Value::Object(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_like_rustc() {
        let src = "problem p\ndynamics { x1' = x3 x2' = x4 }\n";
        let d = Diagnostic::error(
            "E0011",
            "expected `;`",
            Span::new(30, 31),
            "expected `;` here",
        )
        .with_help("end each statement with `;`")
        .with_secondary(Span::new(20, 29), "after this statement");
        let text = render(&[d], "m.tgx", src);
        assert_eq!(
            text,
            "error[E0011]: expected `;`\n \
             --> m.tgx:2:21\n  \
             |\n\
             2 | dynamics { x1' = x3 x2' = x4 }\n  \
             |                     ^ expected `;` here\n  \
             |           --------- after this statement\n  \
             |\n  \
             = help: end each statement with `;`\n"
        );
    }

    #[test]
    fn clamps_bad_spans() {
        let src = "a≤b";
        let d = Diagnostic::error("E0004", "m", Span::new(2, 100), "");
        let text = render(&[d], "f", src);
        assert!(text.contains("f:1:2"), "{text}");
        let j = to_json(
            &[Diagnostic::error("E0004", "m", Span::new(50, 60), "x")],
            "f",
            src,
        );
        let v: serde_json::Value = serde_json::from_str(&j).unwrap();
        assert_eq!(v[0]["line"], 1);
        assert_eq!(v[0]["column"], 4);
        assert_eq!(v[0]["byte_start"], 50);
    }

    #[test]
    fn json_fields() {
        let src = "x\nab cd\n";
        let d = Diagnostic::error("E0004", "bad", Span::new(5, 7), "here").with_help("fix");
        let v: serde_json::Value = serde_json::from_str(&to_json(&[d], "m.tgx", src)).unwrap();
        assert_eq!(v[0]["file"], "m.tgx");
        assert_eq!(v[0]["code"], "E0004");
        assert_eq!(v[0]["line"], 2);
        assert_eq!(v[0]["column"], 4);
        assert_eq!(v[0]["end_line"], 2);
        assert_eq!(v[0]["end_column"], 6);
        assert_eq!(v[0]["help"], "fix");
    }
}
