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
use pest::iterators::Pair;
use pest::pratt_parser::{Assoc, Op, PrattParser};
use pest::Parser as _;
use std::cell::RefCell;

mod errors;
use errors::*;
pub use errors::{prescan, rule_name};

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
