//! The scanning step ([`prescan`]: UTF-8, control characters, comments,
//! brackets, nesting depth) and the diagnostics of a failed parse (pest's
//! errors with human rule names, "did you mean" for item keywords).

use super::{Rule, TgxParser, MAX_CHAR_DIAGS, MAX_NESTING};
use crate::diag::Diagnostic;
use crate::span::Span;
use pest::error::{ErrorVariant, InputLocation};
use pest::Parser as _;

/// Re-parse a failing input with pest's detailed parse attempts on, which
/// give "expected `;`"-style token lists (2-3x slower, so only on error).
/// The setting is process-wide: the lock makes every detailed re-parse see
/// it on; other threads' parses meanwhile only run slower, with the same
/// result.
pub(super) fn detailed_error(src: &str) -> Diagnostic {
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

pub(super) fn closer_of(c: char) -> char {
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
pub(super) fn scan(src: &str) -> (Vec<Diagnostic>, Vec<(usize, usize)>) {
    let mut comments = Vec::new();
    let diags = scan_into(src, &mut comments);
    (diags, comments)
}

pub(super) fn scan_into(src: &str, comments: &mut Vec<(usize, usize)>) -> Vec<Diagnostic> {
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

pub(super) fn too_deep(at: usize) -> Diagnostic {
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
pub(super) fn found_at(src: &str, pos: usize) -> (String, Span) {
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
pub(super) const ITEM_KEYWORDS: &[&str] = &[
    "time", "state", "control", "static", "data", "label", "let", "dynamics", "path", "subject",
    "city", "forbid", "minimize", "maximize",
];

/// End of the previous token before `pos` (skipping whitespace only).
pub(super) fn prev_token_end(src: &str, pos: usize) -> usize {
    let before = &src[..pos.min(src.len())];
    before.trim_end().len()
}

pub(super) fn join_or(items: &[String]) -> String {
    match items.len() {
        0 => String::new(),
        1 => items[0].clone(),
        n => format!("{} or {}", items[..n - 1].join(", "), items[n - 1]),
    }
}

pub(super) fn pest_error(src: &str, e: &pest::error::Error<Rule>) -> Diagnostic {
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
