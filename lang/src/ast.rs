// AST-READY
//! The owned syntax tree of a `.tgx` file.
//!
//! Produced by [`crate::parse`] (which turns pest pairs into these types and
//! nothing else); consumed by name resolution and lowering. Every node has a
//! byte [`Span`]. The tree is purely syntactic: names are strings, nothing is
//! resolved, builtins such as `T`, `D`, `W`, `R`, `S`, `disk`, `norm2` are
//! ordinary names/calls that later passes give meaning to.
//!
//! Depth guarantee: the parser rejects input whose expression (or set
//! expression, or statement) tree would be deeper than
//! [`crate::parse::MAX_DEPTH`], so every recursive walk over this tree is
//! bounded by that constant (plus a handful of levels for items/statements).
//!
//! Stability: this module is shared with the semantics passes; changes are
//! additive only.

use crate::span::Span;

/// A whole model file: `problem NAME` followed by items in any order.
#[derive(Clone, Debug, PartialEq)]
pub struct File {
    /// The name after `problem`.
    pub name: Ident,
    pub items: Vec<Item>,
    pub span: Span,
}

/// A name as written, with its span.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

/// One top-level declaration or block.
#[derive(Clone, Debug, PartialEq)]
pub struct Item {
    pub kind: ItemKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ItemKind {
    /// `time t in [t0, tf], tf free in [0, 100]`
    Time(TimeDecl),
    /// `state x1, x2 in [-1, 1], p[2]` / `control ...` / `static ...`
    Vars { kind: VarKind, vars: Vec<VarDecl> },
    /// `data center[N][2], vmax = 1`
    Data(Vec<DataDecl>),
    /// `label l[2] = (x1, x2)` / `label l[2] where g(l, x) = 0` / `label l[2]`
    Label(LabelDecl),
    /// `let f(a, b) = expr` / `let h = expr` (a named, inlined definition)
    Let(LetDecl),
    /// `dynamics { x1' = x3; ... }`
    Dynamics(Block),
    /// `path { -1 <= x3 <= 1; ... }` — pointwise constraints for all t
    Path(Block),
    /// `subject to { T[C[i]] >= tau[i] for i in 1..N; l(t0) = l(tf); ... }`
    /// — functional constraints and boundary conditions
    Constraints(Block),
    /// `city C[i in 1..N] = disk(...) on (l[1], l[2]) during [a, b]`
    /// / `forbid F[k in 1..M] = ellipse(...) on (x1, x2)`
    Set(SetDecl),
    /// `minimize expr` / `maximize expr`
    Objective(Objective),
}

/// `time t in [START, END]` plus `, NAME free` / `, NAME free in [lo, hi]`
/// clauses for free ends. `START`/`END` are expressions; an end written as a
/// bare name that has a `free` clause is a free (optimized) end. The names
/// `t0` and `tf` always denote the initial and final time in expressions.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeDecl {
    /// The independent variable, usually `t`.
    pub var: Ident,
    pub start: Expr,
    pub end: Expr,
    pub free: Vec<FreeEnd>,
    pub span: Span,
}

/// `tf free` or `tf free in [0, 100]`.
#[derive(Clone, Debug, PartialEq)]
pub struct FreeEnd {
    pub name: Ident,
    pub bounds: Option<Bounds>,
    pub span: Span,
}

/// `in [lo, hi]` (also `∈ [lo, hi]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Bounds {
    pub lo: Expr,
    pub hi: Expr,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VarKind {
    /// `state`: has dynamics `x' = f(...)`.
    State,
    /// `control`: a free function of time.
    Control,
    /// `static`: a free scalar (or array) decided by the optimizer, constant
    /// in time.
    Static,
}

/// One variable of a `state`/`control`/`static` list: `name[dims] in [lo, hi]`.
#[derive(Clone, Debug, PartialEq)]
pub struct VarDecl {
    pub name: Ident,
    /// Empty for a scalar; `p[2]` gives `[2]`.
    pub shape: Vec<Expr>,
    pub bounds: Option<Bounds>,
    pub span: Span,
}

/// One entry of a `data` list: `name[dims] = default`.
/// A name used as a dimension (`N` in `center[N][2]`) is a size, bound from
/// the data's array lengths.
#[derive(Clone, Debug, PartialEq)]
pub struct DataDecl {
    pub name: Ident,
    pub shape: Vec<Expr>,
    /// Inline default value (a number or nested `[...]` arrays).
    pub default: Option<Expr>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct LabelDecl {
    pub name: Ident,
    /// Empty if not written (`label l = (x1, x2)`): inferred.
    pub shape: Vec<Expr>,
    pub connexion: Connexion,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Connexion {
    /// `label l = h(x, t)`: the label is given explicitly.
    Explicit(Expr),
    /// `label l where { g(l, x, t) = 0; ... }`: the label is tied to the
    /// state by equations (each a `Rel` statement).
    Implicit(Vec<Stmt>),
    /// `label l[2]`: no connexion written (the label must then be a state
    /// or be constrained elsewhere; semantics decides).
    None,
}

/// `let name(params) = body` or `let name = body`.
#[derive(Clone, Debug, PartialEq)]
pub struct LetDecl {
    pub name: Ident,
    /// `None` for `let h = ...` (a named value), `Some(vec![])` for `let f() = ...`.
    pub params: Option<Vec<Ident>>,
    pub body: Expr,
    pub span: Span,
}

/// `{ stmt; stmt; ... }`
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    pub stmts: Vec<Stmt>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Stmt {
    pub kind: StmtKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum StmtKind {
    /// A relation or chain of relations: `x1' = x3`, `T[C[i]] >= tau[i]`,
    /// `-1 <= x3 <= 1` (`first` = `-1`, `rest` = `[(<=, x3), (<=, 1)]`).
    Rel { first: Expr, rest: Vec<RelTail> },
    /// Set membership: `l(t0) in C0`, `l(tf) in disk(depot, 0.1)`.
    Member { elem: Expr, set: SetExpr },
    /// A quantified group: `for i in 1..N { ... }`, and also the desugared
    /// trailing form `stmt for i in 1..N` (then `body` has one statement and
    /// the `For`'s span is the whole written statement).
    For {
        bindings: Vec<Binding>,
        body: Vec<Stmt>,
    },
}

/// `<= rhs` in a relation chain.
#[derive(Clone, Debug, PartialEq)]
pub struct RelTail {
    pub op: RelOp,
    pub op_span: Span,
    pub rhs: Expr,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RelOp {
    /// `=` (also `==`)
    Eq,
    /// `<=` (also `≤`)
    Le,
    /// `>=` (also `≥`)
    Ge,
}

/// `i in 1..N` (also `i ∈ 1..N`): an integer index running over `lo..=hi`.
#[derive(Clone, Debug, PartialEq)]
pub struct Binding {
    pub var: Ident,
    pub lo: Expr,
    pub hi: Expr,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SetRole {
    /// `city`: a vertex set L^i of the T-graph.
    City,
    /// `forbid`: a region the trajectory must stay out of.
    Forbid,
}

/// `city NAME[i in 1..N] = SET on PROJ during [ta, tb]`.
#[derive(Clone, Debug, PartialEq)]
pub struct SetDecl {
    pub role: SetRole,
    pub name: Ident,
    /// Empty for a single set (`city C0 = ...`), else the family's index
    /// bindings (`C[i in 1..N]`).
    pub family: Vec<Binding>,
    pub set: SetExpr,
    /// `on (l[1], l[2])` / `on (x1, x2)` / `on p`: the point that must (not)
    /// lie in the set; `None` means the whole label.
    pub on: Option<Expr>,
    /// `during [ta, tb]`: the time window (augmented set L^i x [ta, tb]).
    pub during: Option<Window>,
    pub span: Span,
}

/// `during [lo, hi]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Window {
    pub lo: Expr,
    pub hi: Expr,
    pub span: Span,
}

/// A set of points: a shape, a reference to a declared set, an implicit set
/// or a combination.
#[derive(Clone, Debug, PartialEq)]
pub struct SetExpr {
    pub kind: SetExprKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum SetExprKind {
    /// A shape constructor: `disk(c, r)`, `ball(c, r)`, `ellipse(c, axes, angle)`,
    /// `box(lo, hi)`, `polygon(vertices)`, `halfspace(a, b)`. Names are not
    /// checked by the parser.
    Shape { name: Ident, args: Vec<Expr> },
    /// A declared set: `C0`, `C[1]`, `C[N]`.
    Ref { name: Ident, indices: Vec<Expr> },
    /// `{ phi(l, t) <= 0; ... }`: the points where all relations hold.
    Implicit(Vec<Stmt>),
    /// `A union B` (`∪`), `A intersect B` (`∩`), `A minus B` (`\`, `∖`).
    Binary {
        op: SetOp,
        lhs: Box<SetExpr>,
        rhs: Box<SetExpr>,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SetOp {
    Union,
    Intersect,
    Minus,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Sense {
    Minimize,
    Maximize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Objective {
    pub sense: Sense,
    pub expr: Expr,
    pub span: Span,
}

/// An expression.
#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// An integer literal that fits `u64`: `2`, `11`.
    Int(u64),
    /// Any other numeric literal (finite): `0.5`, `1e-3`, `1e30`.
    Real(f64),
    /// A name: `x1`, `t`, `tf`, `center`, `T`.
    Name(String),
    /// Indexing: `a[i]`, `a[i, j]`; `a[i][j]` is `Index(Index(a, [i]), [j])`.
    /// Functionals `T[C[i]]` are written this way too.
    Index {
        base: Box<Expr>,
        indices: Vec<Expr>,
    },
    /// A call: `sin(x)`, `norm2(x3, x4)`, `x(tf)` (value at a time),
    /// `R[C[i]](rate)` (callee is an `Index`), `dist2(l)`.
    Call {
        callee: Box<Expr>,
        args: Vec<Expr>,
    },
    /// Time derivative `e'`.
    Deriv(Box<Expr>),
    Unary {
        op: UnOp,
        arg: Box<Expr>,
    },
    Binary {
        op: BinOp,
        lhs: Box<Expr>,
        rhs: Box<Expr>,
    },
    /// `|e|`: absolute value (Euclidean norm for a vector).
    Abs(Box<Expr>),
    /// `‖e‖`: Euclidean norm.
    Norm(Box<Expr>),
    /// `(a, b, ...)` with at least two elements (or `(a,)`).
    Tuple(Vec<Expr>),
    /// `[a, b, ...]` (possibly nested; possibly empty).
    Array(Vec<Expr>),
    /// `sum(i in 1..N, body)`; several bindings nest (`sum(i in .., j in .., e)`).
    Sum {
        bindings: Vec<Binding>,
        body: Box<Expr>,
    },
    /// `integral(e)` or `∫(e)`: ∫_{t0}^{tf} e dt.
    Integral(Box<Expr>),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum UnOp {
    Neg,
    Pos,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    /// `^` (also `**`), right associative.
    Pow,
}

impl RelOp {
    pub fn as_str(self) -> &'static str {
        match self {
            RelOp::Eq => "=",
            RelOp::Le => "<=",
            RelOp::Ge => ">=",
        }
    }
}

impl BinOp {
    pub fn as_str(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
        }
    }
}

impl UnOp {
    pub fn as_str(self) -> &'static str {
        match self {
            UnOp::Neg => "-",
            UnOp::Pos => "+",
        }
    }
}

impl SetOp {
    /// Every set operator, for tests that cover the grammar.
    pub const ALL: [SetOp; 3] = [SetOp::Union, SetOp::Intersect, SetOp::Minus];

    pub fn as_str(self) -> &'static str {
        match self {
            SetOp::Union => "union",
            SetOp::Intersect => "intersect",
            SetOp::Minus => "minus",
        }
    }
}

impl VarKind {
    pub fn as_str(self) -> &'static str {
        match self {
            VarKind::State => "state",
            VarKind::Control => "control",
            VarKind::Static => "static",
        }
    }
}

impl SetRole {
    pub fn as_str(self) -> &'static str {
        match self {
            SetRole::City => "city",
            SetRole::Forbid => "forbid",
        }
    }
}

impl Expr {
    /// The name if this expression is a bare name.
    pub fn as_name(&self) -> Option<&str> {
        match &self.kind {
            ExprKind::Name(n) => Some(n),
            _ => None,
        }
    }
}

// ---------------------------------------------------------------- printing

/// A compact, readable dump of the tree (used by snapshot tests and
/// `tgxc ast`): one line per item/statement with its span, expressions as
/// S-expressions, e.g. `(>= (idx T (idx C i)) (idx tau i))`.
pub fn dump(file: &File) -> String {
    let mut out = format!("problem {} @{:?}\n", file.name.name, file.span);
    for it in &file.items {
        dump_item(&mut out, it);
    }
    out
}

fn dump_item(out: &mut String, it: &Item) {
    use std::fmt::Write as _;
    let sp = it.span;
    match &it.kind {
        ItemKind::Time(t) => {
            let _ = write!(
                out,
                "time {} in [{}, {}]",
                t.var.name,
                sx(&t.start),
                sx(&t.end)
            );
            for f in &t.free {
                let _ = write!(out, ", {} free", f.name.name);
                if let Some(b) = &f.bounds {
                    let _ = write!(out, " {}", bounds(b));
                }
            }
            let _ = writeln!(out, " @{sp:?}");
        }
        ItemKind::Vars { kind, vars } => {
            let _ = write!(out, "{}", kind.as_str());
            for (k, v) in vars.iter().enumerate() {
                let _ = write!(
                    out,
                    "{} {}{}",
                    if k > 0 { "," } else { "" },
                    v.name.name,
                    shape(&v.shape)
                );
                if let Some(b) = &v.bounds {
                    let _ = write!(out, " {}", bounds(b));
                }
            }
            let _ = writeln!(out, " @{sp:?}");
        }
        ItemKind::Data(ds) => {
            let _ = write!(out, "data");
            for (k, d) in ds.iter().enumerate() {
                let _ = write!(
                    out,
                    "{} {}{}",
                    if k > 0 { "," } else { "" },
                    d.name.name,
                    shape(&d.shape)
                );
                if let Some(e) = &d.default {
                    let _ = write!(out, " = {}", sx(e));
                }
            }
            let _ = writeln!(out, " @{sp:?}");
        }
        ItemKind::Label(l) => {
            let _ = write!(out, "label {}{}", l.name.name, shape(&l.shape));
            match &l.connexion {
                Connexion::Explicit(e) => {
                    let _ = writeln!(out, " = {} @{sp:?}", sx(e));
                }
                Connexion::Implicit(stmts) => {
                    let _ = writeln!(out, " where @{sp:?}");
                    for s in stmts {
                        dump_stmt(out, s, 1);
                    }
                }
                Connexion::None => {
                    let _ = writeln!(out, " @{sp:?}");
                }
            }
        }
        ItemKind::Let(l) => {
            let params = match &l.params {
                None => String::new(),
                Some(ps) => format!(
                    "({})",
                    ps.iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            };
            let _ = writeln!(out, "let {}{params} = {} @{sp:?}", l.name.name, sx(&l.body));
        }
        ItemKind::Dynamics(b) | ItemKind::Path(b) | ItemKind::Constraints(b) => {
            let head = match &it.kind {
                ItemKind::Dynamics(_) => "dynamics",
                ItemKind::Path(_) => "path",
                _ => "subject to",
            };
            let _ = writeln!(out, "{head} @{sp:?}");
            for s in &b.stmts {
                dump_stmt(out, s, 1);
            }
        }
        ItemKind::Set(s) => {
            let fam = if s.family.is_empty() {
                String::new()
            } else {
                format!("[{}]", bindings(&s.family))
            };
            let _ = write!(
                out,
                "{} {}{fam} = {}",
                s.role.as_str(),
                s.name.name,
                set_sx(&s.set)
            );
            if let Some(on) = &s.on {
                let _ = write!(out, " on {}", sx(on));
            }
            if let Some(w) = &s.during {
                let _ = write!(out, " during [{}, {}]", sx(&w.lo), sx(&w.hi));
            }
            let _ = writeln!(out, " @{sp:?}");
        }
        ItemKind::Objective(o) => {
            let s = match o.sense {
                Sense::Minimize => "minimize",
                Sense::Maximize => "maximize",
            };
            let _ = writeln!(out, "{s} {} @{sp:?}", sx(&o.expr));
        }
    }
}

fn dump_stmt(out: &mut String, s: &Stmt, indent: usize) {
    use std::fmt::Write as _;
    let pad = "  ".repeat(indent);
    match &s.kind {
        StmtKind::For { bindings: b, body } => {
            let _ = writeln!(out, "{pad}for {} @{:?}", bindings(b), s.span);
            for st in body {
                dump_stmt(out, st, indent + 1);
            }
        }
        _ => {
            let _ = writeln!(out, "{pad}{} @{:?}", stmt_sx(s), s.span);
        }
    }
}

fn stmt_sx(s: &Stmt) -> String {
    match &s.kind {
        StmtKind::Rel { first, rest } => {
            let mut t = sx(first);
            for r in rest {
                t = format!("{t} {} {}", r.op.as_str(), sx(&r.rhs));
            }
            t
        }
        StmtKind::Member { elem, set } => format!("{} in {}", sx(elem), set_sx(set)),
        StmtKind::For { bindings: b, body } => format!(
            "for {} {{ {} }}",
            bindings(b),
            body.iter().map(stmt_sx).collect::<Vec<_>>().join("; ")
        ),
    }
}

fn bounds(b: &Bounds) -> String {
    format!("in [{}, {}]", sx(&b.lo), sx(&b.hi))
}

fn shape(s: &[Expr]) -> String {
    s.iter().map(|e| format!("[{}]", sx(e))).collect()
}

fn bindings(b: &[Binding]) -> String {
    b.iter()
        .map(|b| format!("{} in {}..{}", b.var.name, sx(&b.lo), sx(&b.hi)))
        .collect::<Vec<_>>()
        .join(", ")
}

fn list(es: &[Expr]) -> String {
    es.iter().map(sx).collect::<Vec<_>>().join(" ")
}

/// An expression as an S-expression.
pub fn sx(e: &Expr) -> String {
    match &e.kind {
        ExprKind::Int(v) => v.to_string(),
        ExprKind::Real(v) => format!("{v:?}"),
        ExprKind::Name(n) => n.clone(),
        ExprKind::Index { base, indices } => format!("(idx {} {})", sx(base), list(indices)),
        ExprKind::Call { callee, args } => {
            if args.is_empty() {
                format!("(call {})", sx(callee))
            } else {
                format!("(call {} {})", sx(callee), list(args))
            }
        }
        ExprKind::Deriv(x) => format!("(' {})", sx(x)),
        ExprKind::Unary { op, arg } => format!("({} {})", op.as_str(), sx(arg)),
        ExprKind::Binary { op, lhs, rhs } => {
            format!("({} {} {})", op.as_str(), sx(lhs), sx(rhs))
        }
        ExprKind::Abs(x) => format!("(abs {})", sx(x)),
        ExprKind::Norm(x) => format!("(norm {})", sx(x)),
        ExprKind::Tuple(xs) => format!("(tuple {})", list(xs)),
        ExprKind::Array(xs) => format!("[{}]", list(xs)),
        ExprKind::Sum { bindings: b, body } => format!("(sum [{}] {})", bindings(b), sx(body)),
        ExprKind::Integral(x) => format!("(integral {})", sx(x)),
    }
}

/// A set expression as an S-expression.
pub fn set_sx(s: &SetExpr) -> String {
    match &s.kind {
        SetExprKind::Shape { name, args } => format!("({} {})", name.name, list(args)),
        SetExprKind::Ref { name, indices } => {
            if indices.is_empty() {
                name.name.clone()
            } else {
                format!("(idx {} {})", name.name, list(indices))
            }
        }
        SetExprKind::Implicit(stmts) => format!(
            "{{ {} }}",
            stmts.iter().map(stmt_sx).collect::<Vec<_>>().join("; ")
        ),
        SetExprKind::Binary { op, lhs, rhs } => {
            format!("({} {} {})", op.as_str(), set_sx(lhs), set_sx(rhs))
        }
    }
}
