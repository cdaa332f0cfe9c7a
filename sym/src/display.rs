//! Infix printing with minimal parentheses that still show the tree exactly
//! (`a - (b - c)`, `(a + b) + c` prints `a + b + c`). Iterative, so a
//! 100 000-deep expression prints without recursion; output is cut at a
//! character budget with `…` because a DAG can be exponentially larger as a
//! tree.

use crate::graph::{ExprId, Graph, Node};
use crate::op::{Notation, Op};
use std::fmt::{self, Write};

/// Names for leaf slots in printed expressions.
pub trait Names {
    /// Name of Var slot `slot`.
    fn var(&self, slot: u32) -> String;
    /// Name of Param slot `slot`.
    fn param(&self, slot: u32) -> String;
}

/// The default names `x0, x1, …` for Vars and `p0, p1, …` for Params.
#[derive(Clone, Copy, Debug, Default)]
pub struct DefaultNames;

impl Names for DefaultNames {
    fn var(&self, slot: u32) -> String {
        format!("x{slot}")
    }
    fn param(&self, slot: u32) -> String {
        format!("p{slot}")
    }
}

/// Default output budget of [`Graph::display`], in characters.
pub const DEFAULT_BUDGET: usize = 4096;

/// A printable expression: `format!("{}", g.display(id))`.
pub struct DisplayExpr<'a> {
    g: &'a Graph,
    id: ExprId,
    names: &'a dyn Names,
    budget: usize,
}

impl<'a> DisplayExpr<'a> {
    /// Use these leaf names.
    pub fn with_names(mut self, names: &'a dyn Names) -> Self {
        self.names = names;
        self
    }
    /// Cut the output after `chars` characters (then print `…`).
    pub fn with_budget(mut self, chars: usize) -> Self {
        self.budget = chars;
        self
    }
}

impl Graph {
    /// Infix form of `id` (budget [`DEFAULT_BUDGET`], names `x0`, `p0`).
    pub fn display(&self, id: ExprId) -> DisplayExpr<'_> {
        DisplayExpr {
            g: self,
            id,
            names: &DefaultNames,
            budget: DEFAULT_BUDGET,
        }
    }

    /// One node in terms of its children's handles, e.g. `sin(%3)`, `%1 + %2`.
    pub fn display_node(&self, id: ExprId) -> String {
        match *self.node(id) {
            Node::Const(c) => fmt_const(c.get()),
            Node::Var(s) => DefaultNames.var(s),
            Node::Param(s) => DefaultNames.param(s),
            Node::Unary(Op::Powi(n), a) => format!("{a}^{n}"),
            Node::Unary(op, a) => match op.notation() {
                Notation::Prefix(s) => format!("{s}{a}"),
                _ => format!("{}({a})", op.name()),
            },
            Node::Binary(op, a, b) => match op.notation() {
                Notation::Infix(s, _) => format!("{a} {s} {b}"),
                Notation::Power => format!("{a}^{b}"),
                _ => format!("{}({a}, {b})", op.name()),
            },
        }
    }
}

/// Shortest round-trip form; integers without a fractional part.
pub fn fmt_const(v: f64) -> String {
    if v.is_nan() {
        "NaN".to_string()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.to_string()
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v:?}")
    }
}

fn precedence(g: &Graph, id: ExprId) -> u8 {
    match *g.node(id) {
        Node::Const(c) => {
            if c.get() < 0.0 {
                Notation::NEG
            } else {
                Notation::ATOM
            }
        }
        Node::Var(_) | Node::Param(_) => Notation::ATOM,
        Node::Unary(op, _) | Node::Binary(op, _, _) => match op.notation() {
            Notation::Infix(_, p) => p,
            Notation::Power => Notation::POW,
            Notation::Prefix(_) => Notation::NEG,
            Notation::Call(_) => Notation::ATOM,
        },
    }
}

enum Task {
    Expr(ExprId, u8),
    Text(&'static str),
    Owned(String),
}

struct Budgeted<'f, 'g> {
    f: &'f mut fmt::Formatter<'g>,
    left: usize,
    cut: bool,
}

impl Budgeted<'_, '_> {
    fn put(&mut self, s: &str) -> fmt::Result {
        if self.cut {
            return Ok(());
        }
        let n = s.chars().count();
        if n > self.left {
            let head: String = s.chars().take(self.left).collect();
            self.f.write_str(&head)?;
            self.f.write_char('…')?;
            self.cut = true;
            return Ok(());
        }
        self.left -= n;
        self.f.write_str(s)
    }
}

impl fmt::Display for DisplayExpr<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let g = self.g;
        let mut out = Budgeted {
            f,
            left: self.budget,
            cut: false,
        };
        let mut stack = vec![Task::Expr(self.id, 0)];
        while let Some(t) = stack.pop() {
            if out.cut {
                break;
            }
            let (id, req) = match t {
                Task::Text(s) => {
                    out.put(s)?;
                    continue;
                }
                Task::Owned(s) => {
                    out.put(&s)?;
                    continue;
                }
                Task::Expr(id, req) => (id, req),
            };
            if precedence(g, id) < req {
                out.put("(")?;
                stack.push(Task::Text(")"));
            }
            match *g.node(id) {
                Node::Const(c) => out.put(&fmt_const(c.get()))?,
                Node::Var(s) => out.put(&self.names.var(s))?,
                Node::Param(s) => out.put(&self.names.param(s))?,
                Node::Unary(Op::Powi(n), a) => {
                    if n < 0 {
                        stack.push(Task::Owned(format!("^({n})")));
                    } else {
                        stack.push(Task::Owned(format!("^{n}")));
                    }
                    stack.push(Task::Expr(a, Notation::POW + 1));
                }
                Node::Unary(op, a) => match op.notation() {
                    Notation::Prefix(s) => {
                        out.put(s)?;
                        stack.push(Task::Expr(a, Notation::POW));
                    }
                    _ => {
                        out.put(op.name())?;
                        out.put("(")?;
                        stack.push(Task::Text(")"));
                        stack.push(Task::Expr(a, 0));
                    }
                },
                Node::Binary(op, a, b) => match op.notation() {
                    Notation::Infix(s, p) => {
                        // `a*(-b)`, `a - (-2)`: a leading minus on the right
                        // is always parenthesised.
                        let neg_right = match *g.node(b) {
                            Node::Unary(Op::Neg, _) => true,
                            Node::Const(c) => c.get() < 0.0,
                            _ => false,
                        };
                        let req = if neg_right { Notation::POW } else { p + 1 };
                        stack.push(Task::Expr(b, req));
                        stack.push(Task::Text(match s {
                            "+" => " + ",
                            "-" => " - ",
                            _ => s,
                        }));
                        stack.push(Task::Expr(a, p));
                    }
                    Notation::Power => {
                        stack.push(Task::Expr(b, Notation::POW));
                        stack.push(Task::Text("^"));
                        stack.push(Task::Expr(a, Notation::POW + 1));
                    }
                    _ => {
                        out.put(op.name())?;
                        out.put("(")?;
                        stack.push(Task::Text(")"));
                        stack.push(Task::Expr(b, 0));
                        stack.push(Task::Text(", "));
                        stack.push(Task::Expr(a, 0));
                    }
                },
            }
        }
        Ok(())
    }
}
