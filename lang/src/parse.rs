//! Source bytes → [`ast::File`] or diagnostics.
//!
//! Three steps, each returning all it can:
//! 1. [`prescan`]: UTF-8, control characters, comments, bracket matching and
//!    nesting depth — cheap, linear, and it bounds the recursion depth of
//!    everything after it (pest's recursive descent, the Pratt folding, and
//!    every later walk over the AST).
//! 2. pest ([`TgxParser`], `grammar.pest`) → pairs; a pest error becomes one
//!    diagnostic with human rule names ([`rule_name`]).
//! 3. pairs → owned AST, one small function per grammar rule, expressions
//!    folded by pest's `PrattParser`. Literal checks (numbers too large,
//!    strict inequalities, expressions too deep) happen here.
//!
//! Never panics on any input (see `tests/parse_robust.rs`).

use crate::ast::*;
use crate::diag::Diagnostic;
use crate::span::Span;
use pest::error::{ErrorVariant, InputLocation};
use pest::iterators::Pair;
use pest::pratt_parser::{Assoc, Op, PrattParser};
use pest::Parser as _;
use std::cell::RefCell;

/// The pest parser generated from `grammar.pest`.
#[derive(pest_derive::Parser)]
#[grammar = "grammar.pest"]
pub struct TgxParser;

/// Maximum bracket nesting (`(`, `[`, `{`, `|…|`, `‖…‖` together).
pub const MAX_NESTING: usize = 256;

/// Maximum depth of an expression / set-expression tree (a chain
/// `a + b + c + ...` counts one level per operator). Every recursive AST
/// walk is bounded by this (plus a few levels for items and statements).
pub const MAX_DEPTH: usize = 1000;

/// Maximum run of prefix operators or `^` that nest without brackets
/// (`- - - x`, `a^b^c^...`): the Pratt parser recurses once for each.
pub const MAX_OP_RUN: usize = 256;

/// At most this many control-character diagnostics are reported.
const MAX_CHAR_DIAGS: usize = 8;

/// Parse a model from raw bytes (the CLI's entry point): invalid UTF-8 is
/// diagnosed with the byte offset of the first bad byte.
pub fn parse_bytes(src: &[u8]) -> Result<File, Vec<Diagnostic>> {
    match std::str::from_utf8(src) {
        Ok(s) => parse_str(s),
        Err(e) => {
            let at = e.valid_up_to();
            let len = e.error_len().unwrap_or(src.len() - at).max(1);
            let bytes: Vec<String> = src[at..(at + len).min(src.len())]
                .iter()
                .map(|b| format!("0x{b:02x}"))
                .collect();
            Err(vec![Diagnostic::error(
                "E0001",
                format!("the file is not valid UTF-8 (byte offset {at})"),
                Span::new(at, at + len),
                format!(
                    "invalid byte{} {}",
                    if len > 1 { "s" } else { "" },
                    bytes.join(" ")
                ),
            )
            .with_help("save the model as UTF-8 text")])
        }
    }
}

/// Parse a model from text.
pub fn parse_str(src: &str) -> Result<File, Vec<Diagnostic>> {
    let (pre, comments) = scan(src);
    if !pre.is_empty() {
        return Err(pre);
    }
    let pairs = match TgxParser::parse(Rule::file, src) {
        Ok(p) => p,
        Err(_) => return Err(vec![detailed_error(src)]),
    };
    let b = Builder::new(src, comments);
    let file = pairs
        .into_iter()
        .next()
        .ok_or(Abort)
        .and_then(|p| b.file(p));
    let diags = b.diags.into_inner();
    match file {
        Ok(f) if diags.is_empty() => Ok(f),
        _ if diags.is_empty() => Err(vec![Diagnostic::error(
            "E0004",
            "could not parse the model",
            Span::point(0),
            "",
        )]),
        _ => Err(diags),
    }
}

/// Re-parse a failing input with pest's detailed parse attempts on, which
/// give "expected `;`"-style token lists (2-3x slower, so only on error).
/// The setting is process-wide: the lock makes every detailed re-parse see
/// it on; other threads' parses meanwhile only run slower, with the same
/// result.
fn detailed_error(src: &str) -> Diagnostic {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let guard = LOCK.lock().unwrap_or_else(|p| p.into_inner());
    pest::set_error_detail(true);
    let res = TgxParser::parse(Rule::file, src);
    pest::set_error_detail(false);
    drop(guard);
    match res {
        Err(e) => pest_error(src, &e),
        Ok(_) => Diagnostic::error("E0004", "could not parse the model", Span::point(0), ""),
    }
}

// ---------------------------------------------------------------- prescan

fn closer_of(c: char) -> char {
    match c {
        '(' => ')',
        '[' => ']',
        _ => '}',
    }
}

/// Linear checks before parsing: control characters, unterminated block
/// comments, unbalanced or mismatched brackets and nesting depth, empty file.
pub fn prescan(src: &str) -> Vec<Diagnostic> {
    scan(src).0
}

/// [`prescan`] plus the byte ranges of all comments (for span trimming).
fn scan(src: &str) -> (Vec<Diagnostic>, Vec<(usize, usize)>) {
    let mut comments = Vec::new();
    let diags = scan_into(src, &mut comments);
    (diags, comments)
}

fn scan_into(src: &str, comments: &mut Vec<(usize, usize)>) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    let mut stack: Vec<(char, usize)> = Vec::new();
    let mut bars = 0usize; // open |…| / ‖…‖ (heuristic, see below)
                           // Whether the last significant char ends an operand (then a `|` closes).
    let mut operand_end = false;
    let mut chars = src.char_indices().peekable();
    let mut saw_code = false;
    let mut ctrl = 0usize;
    while let Some((i, c)) = chars.next() {
        match c {
            '/' if matches!(chars.peek(), Some((_, '/'))) => {
                let mut end = src.len();
                while let Some(&(j, c2)) = chars.peek() {
                    if c2 == '\n' {
                        end = j;
                        break;
                    }
                    chars.next();
                }
                comments.push((i, end));
                continue;
            }
            '/' if matches!(chars.peek(), Some((_, '*'))) => {
                chars.next();
                let mut closed = false;
                while let Some((_, c2)) = chars.next() {
                    if c2 == '*' && matches!(chars.peek(), Some((_, '/'))) {
                        if let Some((j, _)) = chars.next() {
                            comments.push((i, j + 1));
                        }
                        closed = true;
                        break;
                    }
                }
                if !closed {
                    diags.push(
                        Diagnostic::error(
                            "E0010",
                            "unterminated block comment",
                            Span::new(i, i + 2),
                            "this `/*` is never closed",
                        )
                        .with_help("close the comment with `*/`"),
                    );
                    return diags;
                }
                continue;
            }
            ' ' | '\t' | '\r' | '\n' | '\u{FEFF}' => continue,
            c if c.is_control() => {
                if ctrl < MAX_CHAR_DIAGS {
                    let name = if c == '\0' {
                        "NUL byte".to_string()
                    } else {
                        format!("control character U+{:04X}", c as u32)
                    };
                    diags.push(
                        Diagnostic::error(
                            "E0002",
                            format!("unexpected {name} in the source"),
                            Span::new(i, i + c.len_utf8()),
                            format!("{name} here"),
                        )
                        .with_help("remove it; a model is plain text"),
                    );
                }
                ctrl += 1;
                continue;
            }
            _ => {}
        }
        saw_code = true;
        match c {
            '(' | '[' | '{' => {
                stack.push((c, i));
                if stack.len() + bars > MAX_NESTING {
                    diags.push(too_deep(i));
                    return diags;
                }
                operand_end = false;
            }
            ')' | ']' | '}' => {
                match stack.pop() {
                    Some((open, _)) if closer_of(open) == c => {}
                    Some((open, at_open)) => {
                        diags.push(
                            Diagnostic::error(
                                "E0006",
                                format!("mismatched closing delimiter `{c}`"),
                                Span::new(i, i + 1),
                                format!("expected `{}` here", closer_of(open)),
                            )
                            .with_secondary(
                                Span::new(at_open, at_open + 1),
                                format!("this `{open}` is not closed"),
                            )
                            .with_help(format!(
                                "close the `{open}` with `{}` before this `{c}`",
                                closer_of(open)
                            )),
                        );
                        return diags;
                    }
                    None => {
                        diags.push(
                            Diagnostic::error(
                                "E0006",
                                format!("unexpected closing delimiter `{c}`"),
                                Span::new(i, i + 1),
                                "nothing was opened here",
                            )
                            .with_help(format!("remove this `{c}` or add the opening one")),
                        );
                        return diags;
                    }
                }
                if c == '}' {
                    bars = 0;
                }
                operand_end = true;
            }
            '|' | '‖' => {
                if operand_end {
                    bars = bars.saturating_sub(1);
                    operand_end = true;
                } else {
                    bars += 1;
                    if stack.len() + bars > MAX_NESTING {
                        diags.push(too_deep(i));
                        return diags;
                    }
                    operand_end = false;
                }
            }
            ';' => {
                bars = 0;
                operand_end = false;
            }
            c if c.is_alphanumeric() || c == '_' => {
                // A whole word: a keyword (`minimize |x|`) does not end an operand.
                let mut end = i + c.len_utf8();
                while let Some(&(j, c2)) = chars.peek() {
                    if c2.is_alphanumeric() || c2 == '_' {
                        chars.next();
                        end = j + c2.len_utf8();
                    } else {
                        break;
                    }
                }
                operand_end = !KEYWORDS.contains(&&src[i..end]);
            }
            '\'' | '′' => operand_end = true,
            _ => operand_end = false,
        }
    }
    if ctrl > MAX_CHAR_DIAGS {
        diags.push(Diagnostic::error(
            "E0002",
            format!(
                "{} more control characters not shown",
                ctrl - MAX_CHAR_DIAGS
            ),
            Span::point(src.len()),
            "",
        ));
    }
    if !diags.is_empty() {
        return diags;
    }
    if let Some(&(open, at)) = stack.last() {
        let mut d = Diagnostic::error(
            "E0005",
            format!("unclosed delimiter `{open}`"),
            Span::new(at, at + 1),
            format!("this `{open}` is never closed"),
        )
        .with_secondary(Span::point(src.trim_end().len()), "the file ends here");
        for &(o, a) in stack.iter().rev().skip(1) {
            d = d.with_secondary(
                Span::new(a, a + 1),
                format!("this `{o}` is not closed either"),
            );
        }
        let what = if open == '{' { "block" } else { "group" };
        diags.push(d.with_help(format!(
            "add a `{}` to close the {what} that starts here",
            closer_of(open)
        )));
        return diags;
    }
    if !saw_code {
        diags.push(
            Diagnostic::error(
                "E0012",
                "the file contains no model",
                Span::point(0),
                "expected `problem NAME` here",
            )
            .with_help("a model starts with `problem <name>`, see docs/SYNTAX.md"),
        );
    }
    diags
}

fn too_deep(at: usize) -> Diagnostic {
    Diagnostic::error(
        "E0003",
        format!("brackets are nested more than {MAX_NESTING} levels deep"),
        Span::new(at, at + 1),
        "nesting limit exceeded here",
    )
    .with_help("split the expression with `let` definitions")
}

// ---------------------------------------------------------------- pest errors

/// Human words for a grammar rule in "expected …" messages; `None` for rules
/// that would only add noise.
pub fn rule_name(rule: Rule) -> Option<&'static str> {
    use Rule::*;
    Some(match rule {
        problem_decl | kw_problem => "`problem`",
        time_decl | vars_decl | data_decl | label_decl | let_decl | dynamics_block | path_block
        | constraints_block | set_decl | objective | kw_time | kw_data | kw_label | kw_let
        | kw_dynamics | kw_path | kw_subject | var_kind | sense | set_role | kw_state
        | kw_control | kw_static | kw_city | kw_forbid | kw_minimize | kw_maximize => {
            "a declaration"
        }
        EOI => "end of file",
        ident => "a name",
        number => "a number",
        expr | sum_expr | integral_expr | paren | array | num_list | num_table | abs_expr
        | norm_expr | neg | pos => "an expression",
        add | sub | mul | div | pow | prime | call_args | index_args => "an operator",
        semi => "`;`",
        tcomma => "`,`",
        stmt | simple_stmt | for_block => "a statement",
        rel_tail | rel_op => "a relation (`=`, `<=`, `>=`)",
        member_tail => "`in`",
        trailing_for | kw_for => "`for`",
        block => "`{`",
        bounds => "`in [lo, hi]`",
        free_end => "`NAME free`",
        binding => "an index range like `i in 1..N`",
        shape | dims | family => "`[`",
        label_explicit => "`=`",
        label_implicit | kw_where => "`where`",
        let_params => "`(`",
        set_expr | set_atom | set_paren | implicit_set => "a set",
        set_union | set_inter | set_minus => "a set operator",
        on_clause | kw_on => "`on`",
        during_clause | kw_during => "`during`",
        kw_in => "`in`",
        kw_free => "`free`",
        kw_to => "`to`",
        kw_sum => "`sum`",
        _ => return None,
    })
}

/// The token found at `pos`, for "found …".
fn found_at(src: &str, pos: usize) -> (String, Span) {
    let rest = &src[pos.min(src.len())..];
    let Some(c) = rest.chars().next() else {
        return ("end of file".to_string(), Span::point(src.trim_end().len()));
    };
    let len = if c.is_alphanumeric() || c == '_' {
        rest.find(|ch: char| !(ch.is_alphanumeric() || ch == '_' || ch == '.'))
            .unwrap_or(rest.len())
    } else {
        let two = rest.get(..2).unwrap_or("");
        if ["<=", ">=", "==", "**", "..", "//", "/*"].contains(&two) {
            2
        } else {
            c.len_utf8()
        }
    };
    let len = len.max(c.len_utf8()).min(40);
    let end = crate::span::floor_char_boundary(src, pos + len).max(pos + c.len_utf8());
    let text = &src[pos..end];
    let what = if KEYWORDS.contains(&text) {
        format!("keyword `{text}`")
    } else {
        format!("`{text}`")
    };
    (what, Span::new(pos, end))
}

/// Reserved words.
pub const KEYWORDS: &[&str] = &[
    "problem",
    "time",
    "state",
    "control",
    "static",
    "data",
    "label",
    "let",
    "dynamics",
    "path",
    "subject",
    "to",
    "city",
    "forbid",
    "minimize",
    "maximize",
    "for",
    "in",
    "on",
    "during",
    "where",
    "free",
    "sum",
    "integral",
    "union",
    "intersect",
    "minus",
];

/// Words that start a top-level declaration.
const ITEM_KEYWORDS: &[&str] = &[
    "time", "state", "control", "static", "data", "label", "let", "dynamics", "path", "subject",
    "city", "forbid", "minimize", "maximize",
];

/// End of the previous token before `pos` (skipping whitespace only).
fn prev_token_end(src: &str, pos: usize) -> usize {
    let before = &src[..pos.min(src.len())];
    before.trim_end().len()
}

fn join_or(items: &[String]) -> String {
    match items.len() {
        0 => String::new(),
        1 => items[0].clone(),
        n => format!("{} or {}", items[..n - 1].join(", "), items[n - 1]),
    }
}

fn pest_error(src: &str, e: &pest::error::Error<Rule>) -> Diagnostic {
    let pos = match e.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    }
    .min(src.len());
    let pos = crate::span::floor_char_boundary(src, pos);
    let (found, found_span) = found_at(src, pos);
    let positives = match &e.variant {
        ErrorVariant::CustomError { message } => {
            return if message.contains("stack") {
                Diagnostic::error(
                    "E0003",
                    "the model is nested too deeply to parse",
                    found_span,
                    "parsing stopped here",
                )
                .with_help("split deeply nested expressions with `let` definitions")
            } else {
                Diagnostic::error(
                    "E0009",
                    format!("the model is too complex to parse ({message})"),
                    found_span,
                    "parsing stopped here",
                )
            };
        }
        ErrorVariant::ParsingError { positives, .. } => positives.clone(),
    };
    let mut expected: Vec<String> = Vec::new();
    fn push(expected: &mut Vec<String>, s: &str) {
        if !expected.iter().any(|e| e == s) {
            expected.push(s.to_string());
        }
    }
    // Punctuation the parser would have accepted here.
    let mut tokens: Vec<String> = Vec::new();
    if let Some(att) = e.parse_attempts() {
        for t in att.expected_tokens() {
            // (pest does not export the token type; its Display is the token.)
            let token = t.to_string();
            if !token.chars().any(|c| c.is_alphanumeric() || c == '_') && !tokens.contains(&token) {
                tokens.push(token);
            }
        }
    }
    let semi = positives.contains(&Rule::semi) || tokens.iter().any(|t| t == ";");
    for t in ["=", ";", ",", ")", "]", "}", ".."] {
        if tokens.iter().any(|x| x == t) {
            push(&mut expected, &format!("`{t}`"));
        }
    }
    let mut names: Vec<&str> = positives.iter().filter_map(|&r| rule_name(r)).collect();
    // Most useful first.
    let order = |s: &str| match s {
        "`;`" => 0,
        "a declaration" => 1,
        "a statement" => 2,
        "a relation (`=`, `<=`, `>=`)" => 3,
        "end of file" => 9,
        "an operator" => 8,
        _ => 5,
    };
    names.sort_by_key(|s| order(s));
    for n in names {
        if n == "a relation (`=`, `<=`, `>=`)" && expected.iter().any(|e| e == "`=`") {
            expected.retain(|e| e != "`=`");
        }
        push(&mut expected, n);
    }
    if expected.is_empty() {
        push(&mut expected, "something else");
    }
    let word = src[found_span.start..found_span.end].to_string();
    let at_top = positives
        .iter()
        .any(|r| matches!(r, Rule::var_kind | Rule::set_role | Rule::sense));
    if at_top {
        // Between declarations `;` is optional and the end of file is always
        // possible: neither helps the reader.
        expected.retain(|e| e != "`;`" && e != "end of file");
    }

    // Missing `;` between two statements of a block.
    if semi
        && found_span.start < src.len()
        && !matches!(word.as_str(), "}" | ";")
        && !positives.contains(&Rule::EOI)
    {
        let end = prev_token_end(src, pos);
        return Diagnostic::error(
            "E0011",
            format!("expected `;`, found {found}"),
            Span::point(end),
            "expected `;` here",
        )
        .with_secondary(found_span, "unexpected token")
        .with_help("statements in a block are separated by `;`");
    }

    if positives.contains(&Rule::problem_decl) || positives.contains(&Rule::kw_problem) {
        return Diagnostic::error(
            "E0012",
            format!("expected `problem NAME`, found {found}"),
            found_span,
            "expected `problem` here",
        )
        .with_help("a model starts with `problem <name>`, e.g. `problem tour`");
    }

    let mut d = Diagnostic::error(
        "E0004",
        format!("expected {}, found {found}", join_or(&expected)),
        found_span,
        format!("expected {}", join_or(&expected)),
    );
    // Help lines for the usual slips.
    let prev_char = src[..pos].chars().last();
    let juxtaposed = prev_char.is_some_and(|c| c.is_ascii_digit())
        && word.chars().next().is_some_and(|c| c.is_alphabetic());
    if juxtaposed {
        d = d.with_help("multiplication is written with `*`, e.g. `2*x`");
    } else if at_top && word.chars().all(|c| c.is_alphanumeric() || c == '_') && !word.is_empty() {
        let best = ITEM_KEYWORDS
            .iter()
            .map(|k| (crate::suggest::edit_distance(&word, k), *k))
            .min();
        if let Some((dist, k)) = best {
            if dist <= 2 && dist < word.len() {
                let k = if k == "subject" { "subject to" } else { k };
                d = d.with_help(format!("did you mean `{k}`?"));
            } else {
                d = d.with_help(
                    "a declaration starts with `time`, `state`, `control`, `static`, `data`, \
                     `label`, `let`, `dynamics`, `path`, `subject to`, `city`, `forbid`, \
                     `minimize` or `maximize`",
                );
            }
        }
    } else if KEYWORDS.contains(&word.as_str()) && positives.contains(&Rule::ident) {
        d = d.with_help(format!("`{word}` is a reserved word; choose another name"));
    } else if word == "<" || word == ">" {
        d = d.with_help("only `<=`, `>=` and `=` relations are allowed");
    } else if found_span.start >= src.trim_end().len() {
        d = d.with_help("the model ends too early");
    }
    d
}

// ---------------------------------------------------------------- pairs → AST

/// A diagnostic has been recorded; stop building this construct.
struct Abort;

type R<T> = Result<T, Abort>;

/// An expression with the depth of its tree.
struct D {
    e: Expr,
    d: usize,
}

struct Builder<'s> {
    src: &'s str,
    /// Sorted comment ranges, to trim trailing trivia off pest spans.
    comments: Vec<(usize, usize)>,
    diags: RefCell<Vec<Diagnostic>>,
    pratt: PrattParser<Rule>,
    set_pratt: PrattParser<Rule>,
}

/// Children that carry syntax (keywords and punctuation rules dropped).
fn kids<'i>(p: Pair<'i, Rule>) -> impl Iterator<Item = Pair<'i, Rule>> {
    p.into_inner().filter(|c| {
        !matches!(
            c.as_rule(),
            Rule::semi
                | Rule::kw_problem
                | Rule::kw_time
                | Rule::kw_data
                | Rule::kw_label
                | Rule::kw_let
                | Rule::kw_dynamics
                | Rule::kw_path
                | Rule::kw_subject
                | Rule::kw_to
                | Rule::kw_for
                | Rule::kw_in
                | Rule::kw_on
                | Rule::kw_during
                | Rule::kw_where
                | Rule::kw_free
                | Rule::kw_sum
                | Rule::kw_integral
        )
    })
}

impl<'s> Builder<'s> {
    fn new(src: &'s str, comments: Vec<(usize, usize)>) -> Builder<'s> {
        let pratt = PrattParser::new()
            .op(Op::infix(Rule::add, Assoc::Left) | Op::infix(Rule::sub, Assoc::Left))
            .op(Op::infix(Rule::mul, Assoc::Left) | Op::infix(Rule::div, Assoc::Left))
            .op(Op::prefix(Rule::neg) | Op::prefix(Rule::pos))
            .op(Op::infix(Rule::pow, Assoc::Right))
            .op(Op::postfix(Rule::prime)
                | Op::postfix(Rule::call_args)
                | Op::postfix(Rule::index_args));
        let set_pratt = PrattParser::new()
            .op(Op::infix(Rule::set_union, Assoc::Left) | Op::infix(Rule::set_minus, Assoc::Left))
            .op(Op::infix(Rule::set_inter, Assoc::Left));
        Builder {
            src,
            comments,
            diags: RefCell::new(Vec::new()),
            pratt,
            set_pratt,
        }
    }

    /// The span of a pair without the whitespace and comments pest leaves
    /// at its end (it skips trivia before optional trailing parts).
    fn sp(&self, p: &Pair<'_, Rule>) -> Span {
        let s = p.as_span();
        let start = s.start();
        let mut end = s.end();
        loop {
            let t = self.src[start..end].trim_end_matches([' ', '\t', '\r', '\n', '\u{FEFF}']);
            end = start + t.len();
            // A comment ending exactly at `end`?
            match self.comments.binary_search_by_key(&end, |&(_, e)| e) {
                Ok(k) if self.comments[k].0 >= start => end = self.comments[k].0,
                _ => break,
            }
        }
        Span::new(start, end)
    }

    fn err(&self, d: Diagnostic) {
        self.diags.borrow_mut().push(d);
    }

    fn ident(&self, p: Pair<'_, Rule>) -> Ident {
        Ident {
            name: p.as_str().to_string(),
            span: self.sp(&p),
        }
    }

    fn file(&self, p: Pair<'_, Rule>) -> R<File> {
        let span = self.sp(&p);
        let mut name = None;
        let mut items = Vec::new();
        let mut ok = true;
        for c in kids(p) {
            match c.as_rule() {
                Rule::problem_decl => {
                    name = kids(c).next().map(|i| self.ident(i));
                }
                Rule::EOI => {}
                _ => match self.item(c) {
                    Ok(it) => items.push(it),
                    Err(Abort) => ok = false,
                },
            }
        }
        let name = name.ok_or(Abort)?;
        if !ok {
            return Err(Abort);
        }
        Ok(File { name, items, span })
    }

    fn item(&self, p: Pair<'_, Rule>) -> R<Item> {
        let span = self.sp(&p);
        let kind = match p.as_rule() {
            Rule::time_decl => ItemKind::Time(self.time_decl(p)?),
            Rule::vars_decl => {
                let mut it = kids(p);
                let kind = match it.next().map(|k| k.as_str().to_string()).as_deref() {
                    Some("state") => VarKind::State,
                    Some("control") => VarKind::Control,
                    _ => VarKind::Static,
                };
                let vars = it.map(|v| self.var_item(v)).collect::<R<Vec<_>>>()?;
                ItemKind::Vars { kind, vars }
            }
            Rule::data_decl => {
                ItemKind::Data(kids(p).map(|d| self.data_item(d)).collect::<R<Vec<_>>>()?)
            }
            Rule::label_decl => ItemKind::Label(self.label_decl(p)?),
            Rule::let_decl => ItemKind::Let(self.let_decl(p)?),
            Rule::dynamics_block => ItemKind::Dynamics(self.block_of(p)?),
            Rule::path_block => ItemKind::Path(self.block_of(p)?),
            Rule::constraints_block => ItemKind::Constraints(self.block_of(p)?),
            Rule::set_decl => ItemKind::Set(self.set_decl(p)?),
            Rule::objective => {
                let mut it = kids(p);
                let sense = match it.next().map(|s| s.as_str().to_string()).as_deref() {
                    Some("maximize") => Sense::Maximize,
                    _ => Sense::Minimize,
                };
                let expr = self.expr(it.next().ok_or(Abort)?)?;
                ItemKind::Objective(Objective { sense, expr, span })
            }
            _ => return Err(Abort),
        };
        Ok(Item { kind, span })
    }

    fn time_decl(&self, p: Pair<'_, Rule>) -> R<TimeDecl> {
        let span = self.sp(&p);
        let mut it = kids(p);
        let var = self.ident(it.next().ok_or(Abort)?);
        let start = self.expr(it.next().ok_or(Abort)?)?;
        let end = self.expr(it.next().ok_or(Abort)?)?;
        let mut free = Vec::new();
        for f in it {
            let fspan = self.sp(&f);
            let mut fi = kids(f);
            let name = self.ident(fi.next().ok_or(Abort)?);
            let bounds = fi.next().map(|b| self.bounds(b)).transpose()?;
            free.push(FreeEnd {
                name,
                bounds,
                span: fspan,
            });
        }
        Ok(TimeDecl {
            var,
            start,
            end,
            free,
            span,
        })
    }

    fn bounds(&self, p: Pair<'_, Rule>) -> R<Bounds> {
        let span = self.sp(&p);
        let mut it = kids(p);
        let lo = self.expr(it.next().ok_or(Abort)?)?;
        let hi = self.expr(it.next().ok_or(Abort)?)?;
        Ok(Bounds { lo, hi, span })
    }

    fn shape(&self, p: Pair<'_, Rule>) -> R<Vec<Expr>> {
        let mut out = Vec::new();
        for dims in kids(p) {
            for e in kids(dims) {
                out.push(self.expr(e)?);
            }
        }
        Ok(out)
    }

    fn var_item(&self, p: Pair<'_, Rule>) -> R<VarDecl> {
        let span = self.sp(&p);
        let mut it = kids(p);
        let name = self.ident(it.next().ok_or(Abort)?);
        let shape = self.shape(it.next().ok_or(Abort)?)?;
        let bounds = it.next().map(|b| self.bounds(b)).transpose()?;
        Ok(VarDecl {
            name,
            shape,
            bounds,
            span,
        })
    }

    fn data_item(&self, p: Pair<'_, Rule>) -> R<DataDecl> {
        let span = self.sp(&p);
        let mut it = kids(p);
        let name = self.ident(it.next().ok_or(Abort)?);
        let shape = self.shape(it.next().ok_or(Abort)?)?;
        let default = it.next().map(|e| self.expr(e)).transpose()?;
        Ok(DataDecl {
            name,
            shape,
            default,
            span,
        })
    }

    fn label_decl(&self, p: Pair<'_, Rule>) -> R<LabelDecl> {
        let span = self.sp(&p);
        let mut it = kids(p);
        let name = self.ident(it.next().ok_or(Abort)?);
        let shape = self.shape(it.next().ok_or(Abort)?)?;
        let connexion = match it.next() {
            None => Connexion::None,
            Some(c) if c.as_rule() == Rule::label_explicit => {
                Connexion::Explicit(self.expr(kids(c).next().ok_or(Abort)?)?)
            }
            Some(c) => {
                let inner = kids(c).next().ok_or(Abort)?;
                if inner.as_rule() == Rule::block {
                    Connexion::Implicit(self.block_of_stmts(inner)?)
                } else {
                    Connexion::Implicit(vec![self.stmt_inner(inner)?])
                }
            }
        };
        Ok(LabelDecl {
            name,
            shape,
            connexion,
            span,
        })
    }

    fn let_decl(&self, p: Pair<'_, Rule>) -> R<LetDecl> {
        let span = self.sp(&p);
        let mut it = kids(p).peekable();
        let name = self.ident(it.next().ok_or(Abort)?);
        let params = if it.peek().map(|c| c.as_rule()) == Some(Rule::let_params) {
            let ps = it.next().ok_or(Abort)?;
            Some(kids(ps).map(|i| self.ident(i)).collect())
        } else {
            None
        };
        let body = self.expr(it.next().ok_or(Abort)?)?;
        Ok(LetDecl {
            name,
            params,
            body,
            span,
        })
    }

    /// `kw block` → Block.
    fn block_of(&self, p: Pair<'_, Rule>) -> R<Block> {
        let b = kids(p).next().ok_or(Abort)?;
        let span = self.sp(&b);
        Ok(Block {
            stmts: self.block_of_stmts(b)?,
            span,
        })
    }

    /// Statements of a `block` or `implicit_set` pair; keeps going after an
    /// error so that every bad statement is reported.
    fn block_of_stmts(&self, b: Pair<'_, Rule>) -> R<Vec<Stmt>> {
        let mut out = Vec::new();
        let mut ok = true;
        for s in kids(b) {
            match self.stmt(s) {
                Ok(s) => out.push(s),
                Err(Abort) => ok = false,
            }
        }
        if ok {
            Ok(out)
        } else {
            Err(Abort)
        }
    }

    fn bindings<'i>(&self, it: impl Iterator<Item = Pair<'i, Rule>>) -> R<Vec<Binding>> {
        it.map(|b| self.binding(b)).collect()
    }

    fn binding(&self, p: Pair<'_, Rule>) -> R<Binding> {
        let span = self.sp(&p);
        let mut it = kids(p);
        let var = self.ident(it.next().ok_or(Abort)?);
        let lo = self.expr(it.next().ok_or(Abort)?)?;
        let hi = self.expr(it.next().ok_or(Abort)?)?;
        Ok(Binding { var, lo, hi, span })
    }

    fn stmt(&self, p: Pair<'_, Rule>) -> R<Stmt> {
        self.stmt_inner(kids(p).next().ok_or(Abort)?)
    }

    /// A `for_block` or `simple_stmt` pair.
    fn stmt_inner(&self, inner: Pair<'_, Rule>) -> R<Stmt> {
        let span = self.sp(&inner);
        match inner.as_rule() {
            Rule::for_block => {
                let mut bindings = Vec::new();
                let mut body = Vec::new();
                for c in kids(inner) {
                    match c.as_rule() {
                        Rule::binding => bindings.push(self.binding(c)?),
                        _ => body = self.block_of_stmts(c)?,
                    }
                }
                Ok(Stmt {
                    kind: StmtKind::For { bindings, body },
                    span,
                })
            }
            _ => {
                let mut it = kids(inner);
                let first = self.expr(it.next().ok_or(Abort)?)?;
                let mut rest = Vec::new();
                let mut member = None;
                let mut quant = None;
                let mut fail = false;
                for c in it {
                    match c.as_rule() {
                        Rule::rel_tail => match self.rel_tail(c) {
                            Ok(t) => rest.push(t),
                            Err(Abort) => fail = true,
                        },
                        Rule::member_tail => {
                            member = Some(self.set_expr(kids(c).next().ok_or(Abort)?)?);
                        }
                        Rule::trailing_for => quant = Some(self.bindings(kids(c))?),
                        _ => {}
                    }
                }
                if fail {
                    return Err(Abort);
                }
                let core_end = rest
                    .last()
                    .map(|t| t.rhs.span.end)
                    .or(member.as_ref().map(|m| m.span.end))
                    .unwrap_or(first.span.end);
                let core_span = Span::new(span.start, core_end);
                let kind = match member {
                    Some(set) => StmtKind::Member { elem: first, set },
                    None => StmtKind::Rel { first, rest },
                };
                let st = Stmt {
                    kind,
                    span: core_span,
                };
                Ok(match quant {
                    Some(bindings) => Stmt {
                        kind: StmtKind::For {
                            bindings,
                            body: vec![st],
                        },
                        span,
                    },
                    None => st,
                })
            }
        }
    }

    fn rel_tail(&self, p: Pair<'_, Rule>) -> R<RelTail> {
        let mut it = kids(p);
        let op_pair = it.next().ok_or(Abort)?;
        let op_span = self.sp(&op_pair);
        let op = match op_pair.as_str() {
            "=" | "==" => RelOp::Eq,
            "<=" | "≤" => RelOp::Le,
            ">=" | "≥" => RelOp::Ge,
            s => {
                let fix = if s == "<" { "<=" } else { ">=" };
                self.err(
                    Diagnostic::error(
                        "E0008",
                        format!("strict inequality `{s}` is not supported"),
                        op_span,
                        format!("use `{fix}`"),
                    )
                    .with_help(format!(
                        "constraints are closed sets: write `{fix}` (a strict bound is not \
                         enforceable by the solver)"
                    )),
                );
                if s == "<" {
                    RelOp::Le
                } else {
                    RelOp::Ge
                }
            }
        };
        let rhs = self.expr(it.next().ok_or(Abort)?)?;
        Ok(RelTail { op, op_span, rhs })
    }

    fn set_decl(&self, p: Pair<'_, Rule>) -> R<SetDecl> {
        let span = self.sp(&p);
        let mut it = kids(p);
        let role = match it.next().map(|r| r.as_str().to_string()).as_deref() {
            Some("forbid") => SetRole::Forbid,
            _ => SetRole::City,
        };
        let name = self.ident(it.next().ok_or(Abort)?);
        let mut family = Vec::new();
        let mut set = None;
        let mut on: Option<Expr> = None;
        let mut during: Option<Window> = None;
        for c in it {
            let cspan = self.sp(&c);
            match c.as_rule() {
                Rule::family => family = self.bindings(kids(c))?,
                Rule::set_expr => set = Some(self.set_expr(c)?),
                Rule::on_clause => {
                    let e = self.expr(kids(c).next().ok_or(Abort)?)?;
                    if let Some(prev) = &on {
                        self.err(
                            Diagnostic::error("E0004", "`on` is given twice", cspan, "second `on`")
                                .with_secondary(prev.span, "first `on` projection"),
                        );
                    }
                    on = Some(e);
                }
                Rule::during_clause => {
                    let mut w = kids(c);
                    let lo = self.expr(w.next().ok_or(Abort)?)?;
                    let hi = self.expr(w.next().ok_or(Abort)?)?;
                    if let Some(prev) = &during {
                        self.err(
                            Diagnostic::error(
                                "E0004",
                                "`during` is given twice",
                                cspan,
                                "second `during`",
                            )
                            .with_secondary(prev.span, "first time window"),
                        );
                    }
                    during = Some(Window {
                        lo,
                        hi,
                        span: cspan,
                    });
                }
                _ => {}
            }
        }
        Ok(SetDecl {
            role,
            name,
            family,
            set: set.ok_or(Abort)?,
            on,
            during,
            span,
        })
    }

    // ------------------------------------------------------------ sets

    fn set_expr(&self, p: Pair<'_, Rule>) -> R<SetExpr> {
        self.set_expr_d(p).map(|(e, _)| e)
    }

    fn set_expr_d(&self, p: Pair<'_, Rule>) -> R<(SetExpr, usize)> {
        self.set_pratt
            .map_primary(|q| self.set_primary(q))
            .map_infix(|lhs, op, rhs| {
                let (lhs, dl) = lhs?;
                let (rhs, dr) = rhs?;
                let op = match op.as_rule() {
                    Rule::set_union => SetOp::Union,
                    Rule::set_inter => SetOp::Intersect,
                    _ => SetOp::Minus,
                };
                let span = lhs.span.to(rhs.span);
                let d = dl.max(dr) + 1;
                self.check_depth(d, span)?;
                Ok((
                    SetExpr {
                        kind: SetExprKind::Binary {
                            op,
                            lhs: Box::new(lhs),
                            rhs: Box::new(rhs),
                        },
                        span,
                    },
                    d,
                ))
            })
            .parse(p.into_inner())
    }

    fn set_primary(&self, p: Pair<'_, Rule>) -> R<(SetExpr, usize)> {
        let span = self.sp(&p);
        match p.as_rule() {
            Rule::set_paren => {
                let (inner, d) = self.set_expr_d(kids(p).next().ok_or(Abort)?)?;
                Ok((
                    SetExpr {
                        kind: inner.kind,
                        span,
                    },
                    d,
                ))
            }
            Rule::implicit_set => {
                let stmts = self.block_of_stmts(p)?;
                Ok((
                    SetExpr {
                        kind: SetExprKind::Implicit(stmts),
                        span,
                    },
                    1,
                ))
            }
            _ => {
                let mut it = kids(p);
                let name = self.ident(it.next().ok_or(Abort)?);
                let mut args = None;
                let mut indices = Vec::new();
                for c in it {
                    match c.as_rule() {
                        Rule::call_args => args = Some(self.exprs(kids(c))?),
                        _ => indices.extend(self.exprs(kids(c))?),
                    }
                }
                let kind = match args {
                    Some(args) => SetExprKind::Shape { name, args },
                    None => SetExprKind::Ref { name, indices },
                };
                Ok((SetExpr { kind, span }, 1))
            }
        }
    }

    // ------------------------------------------------------------ expressions

    fn check_depth(&self, d: usize, span: Span) -> R<()> {
        if d > MAX_DEPTH {
            self.err(
                Diagnostic::error(
                    "E0009",
                    format!("expression is nested more than {MAX_DEPTH} levels deep"),
                    span,
                    "this expression is too deep",
                )
                .with_help("split it with `let` definitions or use `sum(i in 1..N, ...)`"),
            );
            Err(Abort)
        } else {
            Ok(())
        }
    }

    fn exprs<'i>(&self, it: impl Iterator<Item = Pair<'i, Rule>>) -> R<Vec<Expr>> {
        it.map(|e| self.expr(e)).collect()
    }

    fn exprs_d<'i>(&self, it: impl Iterator<Item = Pair<'i, Rule>>) -> R<(Vec<Expr>, usize)> {
        let mut d = 0;
        let mut out = Vec::new();
        for e in it {
            let x = self.expr_d(e)?;
            d = d.max(x.d);
            out.push(x.e);
        }
        Ok((out, d))
    }

    fn expr(&self, p: Pair<'_, Rule>) -> R<Expr> {
        self.expr_d(p).map(|x| x.e)
    }

    /// Before folding: the Pratt parser recurses once per prefix operator
    /// and per right-associative `^`, so a long run of them is refused here.
    fn check_runs(&self, p: &Pair<'_, Rule>) -> R<()> {
        let mut run = 0usize;
        for c in p.clone().into_inner() {
            match c.as_rule() {
                Rule::neg | Rule::pos | Rule::pow => {
                    run += 1;
                    if run > MAX_OP_RUN {
                        self.err(
                            Diagnostic::error(
                                "E0009",
                                format!("more than {MAX_OP_RUN} operators nest here"),
                                self.sp(&c),
                                "too many nested operators",
                            )
                            .with_help("use brackets or `let` definitions to simplify it"),
                        );
                        return Err(Abort);
                    }
                }
                Rule::add | Rule::sub | Rule::mul | Rule::div => run = 0,
                _ => {}
            }
        }
        Ok(())
    }

    fn expr_d(&self, p: Pair<'_, Rule>) -> R<D> {
        self.check_runs(&p)?;
        self.pratt
            .map_primary(|q| self.primary(q))
            .map_prefix(|op, rhs| {
                let rhs = rhs?;
                let span = self.sp(&op).to(rhs.e.span);
                let op = if op.as_rule() == Rule::neg {
                    UnOp::Neg
                } else {
                    UnOp::Pos
                };
                self.mk(
                    ExprKind::Unary {
                        op,
                        arg: Box::new(rhs.e),
                    },
                    span,
                    rhs.d + 1,
                )
            })
            .map_postfix(|lhs, op| {
                let lhs = lhs?;
                let span = lhs.e.span.to(self.sp(&op));
                match op.as_rule() {
                    Rule::prime => self.mk(ExprKind::Deriv(Box::new(lhs.e)), span, lhs.d + 1),
                    Rule::call_args => {
                        let (args, d) = self.exprs_d(kids(op))?;
                        self.mk(
                            ExprKind::Call {
                                callee: Box::new(lhs.e),
                                args,
                            },
                            span,
                            lhs.d.max(d) + 1,
                        )
                    }
                    _ => {
                        let (indices, d) = self.exprs_d(kids(op))?;
                        self.mk(
                            ExprKind::Index {
                                base: Box::new(lhs.e),
                                indices,
                            },
                            span,
                            lhs.d.max(d) + 1,
                        )
                    }
                }
            })
            .map_infix(|lhs, op, rhs| {
                let lhs = lhs?;
                let rhs = rhs?;
                let span = lhs.e.span.to(rhs.e.span);
                let op = match op.as_rule() {
                    Rule::add => BinOp::Add,
                    Rule::sub => BinOp::Sub,
                    Rule::mul => BinOp::Mul,
                    Rule::div => BinOp::Div,
                    _ => BinOp::Pow,
                };
                self.mk(
                    ExprKind::Binary {
                        op,
                        lhs: Box::new(lhs.e),
                        rhs: Box::new(rhs.e),
                    },
                    span,
                    lhs.d.max(rhs.d) + 1,
                )
            })
            .parse(p.into_inner())
    }

    fn mk(&self, kind: ExprKind, span: Span, d: usize) -> R<D> {
        self.check_depth(d, span)?;
        Ok(D {
            e: Expr { kind, span },
            d,
        })
    }

    fn primary(&self, p: Pair<'_, Rule>) -> R<D> {
        let span = self.sp(&p);
        match p.as_rule() {
            Rule::number => Ok(D {
                e: Expr {
                    kind: self.number(p.as_str(), span),
                    span,
                },
                d: 1,
            }),
            Rule::ident => Ok(D {
                e: Expr {
                    kind: ExprKind::Name(p.as_str().to_string()),
                    span,
                },
                d: 1,
            }),
            Rule::sum_expr => {
                let mut bindings = Vec::new();
                let mut body = None;
                for c in kids(p) {
                    match c.as_rule() {
                        Rule::binding => bindings.push(self.binding(c)?),
                        _ => body = Some(self.expr_d(c)?),
                    }
                }
                let body = body.ok_or(Abort)?;
                self.mk(
                    ExprKind::Sum {
                        bindings,
                        body: Box::new(body.e),
                    },
                    span,
                    body.d + 1,
                )
            }
            Rule::integral_expr => {
                let body = self.expr_d(kids(p).next().ok_or(Abort)?)?;
                self.mk(ExprKind::Integral(Box::new(body.e)), span, body.d + 1)
            }
            Rule::paren => {
                let mut tuple_comma = false;
                let mut items = Vec::new();
                let mut d = 0;
                for c in kids(p) {
                    if c.as_rule() == Rule::tcomma {
                        tuple_comma = true;
                    } else {
                        let x = self.expr_d(c)?;
                        d = d.max(x.d);
                        items.push(x.e);
                    }
                }
                if items.len() == 1 && !tuple_comma {
                    let inner = items.pop().ok_or(Abort)?;
                    Ok(D {
                        e: Expr {
                            kind: inner.kind,
                            span,
                        },
                        d,
                    })
                } else {
                    self.mk(ExprKind::Tuple(items), span, d + 1)
                }
            }
            Rule::array => {
                let (items, d) = self.exprs_d(kids(p))?;
                self.mk(ExprKind::Array(items), span, d + 1)
            }
            Rule::num_table => {
                // Rows are the bracketed segments (no nesting inside a row).
                let text = p.as_str();
                let mut rows = Vec::new();
                let mut d = 0;
                let mut from = 1;
                while let Some(open) = text[from..].find('[').map(|k| from + k) {
                    let close = text[open..].find(']').map(|k| open + k).ok_or(Abort)?;
                    let items = self.num_list(&text[open..=close], span.start + open);
                    let rd = if items
                        .iter()
                        .any(|e| matches!(e.kind, ExprKind::Unary { .. }))
                    {
                        3
                    } else {
                        2
                    };
                    d = d.max(rd);
                    rows.push(Expr {
                        kind: ExprKind::Array(items),
                        span: Span::new(span.start + open, span.start + close + 1),
                    });
                    from = close + 1;
                }
                self.mk(ExprKind::Array(rows), span, d + 1)
            }
            Rule::num_list => {
                let items = self.num_list(p.as_str(), span.start);
                let d = if items
                    .iter()
                    .any(|e| matches!(e.kind, ExprKind::Unary { .. }))
                {
                    2
                } else {
                    1
                };
                self.mk(ExprKind::Array(items), span, d + 1)
            }
            Rule::abs_expr | Rule::norm_expr => {
                let is_abs = p.as_rule() == Rule::abs_expr;
                let x = self.expr_d(kids(p).next().ok_or(Abort)?)?;
                let kind = if is_abs {
                    ExprKind::Abs(Box::new(x.e))
                } else {
                    ExprKind::Norm(Box::new(x.e))
                };
                self.mk(kind, span, x.d + 1)
            }
            _ => Err(Abort),
        }
    }

    /// The elements of a `num_list` token (`[1, -2.5, +3]`), with the same
    /// tree and spans the general rules would give.
    fn num_list(&self, text: &str, base: usize) -> Vec<Expr> {
        let ws = |c: char| matches!(c, ' ' | '\t' | '\r' | '\n');
        let inner = &text[1..text.len() - 1];
        let mut out = Vec::new();
        let mut off = 1; // offset of `inner` in `text`
        for part in inner.split(',') {
            let lead = part.len() - part.trim_start_matches(ws).len();
            let item = part.trim_matches(ws);
            if !item.is_empty() {
                let start = base + off + lead;
                let end = start + item.len();
                let (sign, digits) = match item.as_bytes()[0] {
                    b'-' | b'+' => (Some(item.as_bytes()[0]), item[1..].trim_start_matches(ws)),
                    _ => (None, item),
                };
                let nspan = Span::new(end - digits.len(), end);
                let num = Expr {
                    kind: self.number(digits, nspan),
                    span: nspan,
                };
                out.push(match sign {
                    None => num,
                    Some(c) => Expr {
                        kind: ExprKind::Unary {
                            op: if c == b'-' { UnOp::Neg } else { UnOp::Pos },
                            arg: Box::new(num),
                        },
                        span: Span::new(start, end),
                    },
                });
            }
            off += part.len() + 1;
        }
        out
    }

    fn number(&self, text: &str, span: Span) -> ExprKind {
        let is_int = text.bytes().all(|b| b.is_ascii_digit());
        if is_int {
            if let Ok(v) = text.parse::<u64>() {
                return ExprKind::Int(v);
            }
        }
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => ExprKind::Real(v),
            _ => {
                self.err(
                    Diagnostic::error(
                        "E0007",
                        "number too large",
                        span,
                        "this does not fit in a 64-bit float",
                    )
                    .with_help("the largest finite number is about 1.8e308; rescale the model"),
                );
                ExprKind::Real(0.0)
            }
        }
    }
}
