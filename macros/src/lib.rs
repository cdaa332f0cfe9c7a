//! `tgx-macros`: `tgraph!` / `tgraph_file!`, a thin dispatcher over
//! `tgx-codegen`. Both expand to the module [`tgx_codegen::emit::model`]
//! generates (`pub mod <model name> { … problem(&Data), job(&Data) … }`);
//! the code names `::tgx_runtime::…` only (generated code's
//! `::tgx_problem` paths rewritten by [`tgx_codegen::emit::via_crate`]). Solve with the one pipeline
//! every front door uses:
//! `tgx_runtime::pipeline::solve(&m::job(&data)?, &Options::default())`.
//!
//! * `tgraph!(r#"problem p ... "#)`: a model written inline, as a string
//!   literal (the language's `x'` is not a Rust token).
//! * `tgraph!(file = "model.tgx")` and `tgraph_file!("model.tgx")`: a model
//!   file, relative to the crate's `CARGO_MANIFEST_DIR`; the expansion
//!   includes `include_str!` of it, so Cargo rebuilds when it changes.
//!
//! Model errors become `compile_error!`s carrying the diagnostics' text, at
//! the span of the string literal holding the model (stable Rust cannot
//! point inside a literal); for an inline model the text names the Rust
//! file, line and column of the offending model text.

use proc_macro::TokenStream;
use proc_macro2::Span;
use quote::quote;
use syn::parse::{Parse, ParseStream};
use syn::LitStr;

enum Input {
    Inline(LitStr),
    File(LitStr),
}

impl Parse for Input {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        if input.peek(syn::Ident) {
            let key: syn::Ident = input.parse()?;
            if key != "file" {
                return Err(syn::Error::new(
                    key.span(),
                    "expected `file = \"model.tgx\"` or a string literal",
                ));
            }
            input.parse::<syn::Token![=]>()?;
            let lit: LitStr = input.parse()?;
            return Ok(Input::File(lit));
        }
        Ok(Input::Inline(input.parse()?))
    }
}

fn expand_source(
    src: &str,
    file_name: &str,
    span: Span,
    include: Option<&str>,
) -> proc_macro2::TokenStream {
    let m = match tgx_codegen::scaffold::check_source(src) {
        Ok(m) => m,
        Err(diags) => {
            let text = tgx_lang::diag::render(&diags, file_name, src);
            return quote::quote_spanned! { span => compile_error!(#text); };
        }
    };
    let body = match tgx_codegen::emit::model(&m) {
        Ok(ts) => tgx_codegen::emit::via_crate(ts, "tgx_runtime"),
        Err(e) => {
            let text = format!("{file_name}: {e}");
            return quote::quote_spanned! { span => compile_error!(#text); };
        }
    };
    match include {
        Some(path) => quote! {
            #body
            // Makes Cargo rebuild when the model file changes.
            const _: &str = include_str!(#path);
        },
        None => body,
    }
}

/// An inline model. Diagnostics name the Rust file and its lines: the model
/// is checked as if it started where its text starts in the file (blank
/// lines and spaces before it), which is exact for a raw string or a string
/// without escapes; otherwise lines are counted from the literal's start.
fn expand_inline(lit: &LitStr) -> proc_macro2::TokenStream {
    let value = lit.value();
    let token = lit.token().to_string();
    let open = token.find('"').map(|k| k + 1);
    // `"…"` or `r#…"…"#…`: the closing side is the hashes and one quote.
    let close = open.map(|k| k - usize::from(token.starts_with('r')));
    let content = open
        .zip(close)
        .and_then(|(k, c)| token.get(k..token.len().saturating_sub(c)));
    // Only ever called inside the proc macro, where this conversion holds.
    let span = lit.span().unwrap();
    let (line, column) = (span.start().line(), span.start().column());
    let file = span.file();
    let file = if file.is_empty() {
        "<tgraph!>".to_string()
    } else {
        file
    };
    match (open, content) {
        (Some(k), Some(c)) if c == value && line > 0 => {
            let mut padded = "\n".repeat(line - 1);
            padded.push_str(&" ".repeat(column.saturating_sub(1) + k));
            padded.push_str(&value);
            expand_source(&padded, &file, lit.span(), None)
        }
        _ => expand_source(&value, &file, lit.span(), None),
    }
}

fn expand_file(lit: &LitStr) -> proc_macro2::TokenStream {
    let rel = lit.value();
    let base = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into());
    let path = std::path::Path::new(&base).join(&rel);
    let shown = path.display().to_string();
    match std::fs::read_to_string(&path) {
        Ok(src) => expand_source(&src, &rel, lit.span(), Some(&shown)),
        Err(e) => {
            let text = format!("cannot read model file {shown}: {e}");
            quote::quote_spanned! { lit.span() => compile_error!(#text); }
        }
    }
}

/// A model inline (`tgraph!(r#"..."#)`) or from a file (`tgraph!(file = "m.tgx")`).
#[proc_macro]
pub fn tgraph(input: TokenStream) -> TokenStream {
    match syn::parse::<Input>(input) {
        Ok(Input::Inline(lit)) => expand_inline(&lit).into(),
        Ok(Input::File(lit)) => expand_file(&lit).into(),
        Err(e) => e.to_compile_error().into(),
    }
}

/// A model file, relative to `CARGO_MANIFEST_DIR`: `tgraph_file!("model.tgx")`.
#[proc_macro]
pub fn tgraph_file(input: TokenStream) -> TokenStream {
    match syn::parse::<LitStr>(input) {
        Ok(lit) => expand_file(&lit).into(),
        Err(e) => e.to_compile_error().into(),
    }
}
