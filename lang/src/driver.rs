//! The whole front end behind one call: read, parse, lower, check,
//! summarise. Used by `tgxc check`, the tests and the benchmark.

use crate::data::{self, DataFile};
use crate::diag::{self, Diagnostic};
use crate::ir::{Instance, Model};
use crate::lower::{self, DataInput};
use crate::span::Span;
use crate::summary::{self, Summary};

/// A source text with its name (for rendering).
#[derive(Clone, Debug)]
pub struct Source {
    pub name: String,
    pub text: String,
}

/// What checking a model produced.
#[derive(Debug)]
pub struct Outcome {
    pub model_source: Source,
    /// Diagnostics with spans into the model source.
    pub diags: Vec<Diagnostic>,
    /// The data file and diagnostics with spans into it.
    pub data_source: Option<Source>,
    pub data_diags: Vec<Diagnostic>,
    pub model: Option<Model>,
    pub instance: Option<Instance>,
    pub summary: Option<Summary>,
}

impl Outcome {
    pub fn has_errors(&self) -> bool {
        diag::has_errors(&self.diags) || diag::has_errors(&self.data_diags)
    }

    /// All diagnostics rendered like rustc (model first, then data file).
    pub fn render(&self) -> String {
        let mut out = diag::render(
            &self.diags,
            &self.model_source.name,
            &self.model_source.text,
        );
        if let Some(ds) = &self.data_source {
            if !self.data_diags.is_empty() {
                if !out.is_empty() {
                    out.push('\n');
                }
                out.push_str(&diag::render(&self.data_diags, &ds.name, &ds.text));
            }
        }
        out
    }

    /// What `tgxc check --message-format json` prints (docs/SYNTAX.md): one
    /// JSON array of every diagnostic, model first, then data file (see
    /// [`diag::to_json`]); empty for a good model. The summary of a good
    /// model is [`Summary::to_json`].
    pub fn to_json(&self) -> serde_json::Value {
        self.diagnostics_json()
    }

    /// All diagnostics as one JSON array (see [`diag::to_json`]).
    pub fn diagnostics_json(&self) -> serde_json::Value {
        let mut v = diag::to_json_values(
            &self.diags,
            &self.model_source.name,
            &self.model_source.text,
        );
        if let Some(ds) = &self.data_source {
            v.extend(diag::to_json_values(&self.data_diags, &ds.name, &ds.text));
        }
        serde_json::Value::Array(v)
    }
}

/// Code of "cannot read the file".
pub const E_IO: &str = "E0120";

/// An I/O failure as a diagnostic (no source to point into).
pub fn io_diagnostic(path: &str, e: &std::io::Error) -> Diagnostic {
    let help = if std::path::Path::new(path).is_dir() {
        "this is a directory: give the path of a file".to_string()
    } else {
        match e.kind() {
            std::io::ErrorKind::NotFound => {
                "check the path (it is read relative to the current directory)".to_string()
            }
            std::io::ErrorKind::PermissionDenied => "check the file's permissions".to_string(),
            _ => "check that the path names a readable file".to_string(),
        }
    };
    Diagnostic::error(
        E_IO,
        format!("cannot read `{path}`: {e}"),
        Span::point(0),
        "",
    )
    .with_help(help)
}

/// Checks model bytes, optionally against a data file's text.
pub fn check_bytes(model_name: &str, bytes: &[u8], data: Option<(&str, &str)>) -> Outcome {
    let text = String::from_utf8_lossy(bytes).into_owned();
    let mut out = Outcome {
        model_source: Source {
            name: model_name.to_string(),
            text,
        },
        diags: Vec::new(),
        data_source: data.map(|(n, t)| Source {
            name: n.to_string(),
            text: t.to_string(),
        }),
        data_diags: Vec::new(),
        model: None,
        instance: None,
        summary: None,
    };
    let file = match crate::parse::parse_bytes(bytes) {
        Ok(f) => f,
        Err(d) => {
            out.diags = d;
            return out;
        }
    };
    let mut data_file: Option<DataFile> = None;
    if let Some((name, text)) = data {
        match data::parse_data(name, text) {
            Ok(f) => data_file = Some(f),
            Err(e) => {
                let end = (e.loc.byte + 1).min(text.len()).max(e.loc.byte);
                let help = if e.message.contains("rectangular") {
                    "every row at one depth needs the same number of entries: a table of N points is [[x1, y1], [x2, y2], …]"
                } else {
                    "a data file is a JSON object: {\"N\": 3, \"center\": [[0, 0], [1, 2], [3, 1]]}"
                };
                out.data_diags.push(
                    Diagnostic::error(
                        "E0117",
                        format!("cannot load the data file: {}", e.message),
                        Span::new(e.loc.byte, end),
                        "here",
                    )
                    .with_help(help),
                );
                return out;
            }
        }
    }
    let input = match (&data_file, data) {
        (Some(f), Some((_, text))) => Some(DataInput { file: f, text }),
        _ => None,
    };
    let lowered = lower::lower(&file, input);
    out.diags = lowered.diags;
    out.data_diags = lowered.data_diags;
    out.instance = lowered.instance;
    if let Some(m) = &lowered.model {
        out.summary = Some(summary::summarize(m, out.instance.as_ref()));
    }
    out.model = lowered.model;
    out
}

/// Reads and checks a model file (and data file). Unreadable files become
/// diagnostics.
pub fn check_files(model_path: &str, data_path: Option<&str>) -> Outcome {
    let empty = |name: &str, d: Diagnostic| Outcome {
        model_source: Source {
            name: name.to_string(),
            text: String::new(),
        },
        diags: vec![d],
        data_source: None,
        data_diags: Vec::new(),
        model: None,
        instance: None,
        summary: None,
    };
    let bytes = match std::fs::read(model_path) {
        Ok(b) => b,
        Err(e) => return empty(model_path, io_diagnostic(model_path, &e)),
    };
    let data_text = match data_path {
        Some(p) => match std::fs::read(p) {
            Ok(b) => match String::from_utf8(b) {
                Ok(s) => Some((p, s)),
                Err(_) => {
                    let d = Diagnostic::error(
                        "E0117",
                        format!("the data file `{p}` is not valid UTF-8"),
                        Span::point(0),
                        "",
                    )
                    .with_help("save the data file as UTF-8 JSON");
                    return empty(p, d);
                }
            },
            Err(e) => return empty(p, io_diagnostic(p, &e)),
        },
        None => None,
    };
    check_bytes(
        model_path,
        &bytes,
        data_text.as_ref().map(|(p, s)| (*p, s.as_str())),
    )
}
