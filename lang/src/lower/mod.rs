//! Name resolution, semantic checks and lowering: AST → [`ir::Model`].
//!
//! One pass over the declarations (collecting names), then one pass over the
//! bodies that resolves names, checks them and builds the IR at the same
//! time. Every problem becomes a [`Diagnostic`]; the pass never stops at the
//! first one. The geometry checks that need data live in [`crate::check`].
//!
//! # Error codes (semantic)
//!
//! | code  | meaning |
//! |-------|---------|
//! | E0101 | unknown name (with "did you mean") — also data used but not declared |
//! | E0102 | duplicate declaration (or a second objective, time, label) |
//! | E0103 | wrong number of indices: indexing a scalar, too many/few indices |
//! | E0104 | shape mismatch: vector where a scalar is needed, lengths differ |
//! | E0105 | wrong number of arguments to a function or shape |
//! | E0106 | a state without dynamics, or with two equations |
//! | E0107 | a derivative of something that is not a state; a bad dynamics equation |
//! | E0108 | a functional (`T D W R S`, `integral`, `dist`) inside a pointwise expression |
//! | E0109 | data missing from the data file |
//! | E0110 | data of the wrong shape |
//! | E0111 | a literal index (or an index range) out of range (indices are 1-based) |
//! | E0112 | `lo > hi` in bounds, a time interval or a relation chain |
//! | E0113 | a non-differentiable construct inside dynamics |
//! | E0114 | overlapping cities (proven) |
//! | E0115 | a city that lies entirely inside a forbidden set (proven) |
//! | E0116 | a bad data value: a size that is not a non-negative integer, an undetermined size, an invalid shape parameter |
//! | E0117 | malformed data file (names the file, line and column) |
//! | E0118 | a construct that is not supported (yet) in this position |
//! | E0119 | a construct in the wrong place: a missing `time`/objective, a state without `(t0)`/`(tf)` in an endpoint expression, a relation where a set is needed |
//! | E0120 | a file cannot be read ([`crate::driver`]) |
//! | E0121, E0122 | polygons: not convex, degenerate ([`crate::check`]); clockwise ones are W0154 |
//! | E0124 | a functional of a forbidden set |
//! | E0125 | an unbounded city (a half-space not intersected with a bounded set) |
//! | E0126 | constant arithmetic that is not a number: division by the constant 0, overflow |
//! | W0150 | disjointness of cities cannot be proven (shape kind, moving sets) |
//! | W0151 | cities touch (meet on their boundaries only) |
//! | W0152 | the data file has an item the model does not declare |
//! | W0153 | cities overlap, allowed because only `W` counts their visits |

use crate::ast::{self, BinOp, Expr, ExprKind, RelOp, Stmt, StmtKind, UnOp};
use crate::data::{self, DataFile, DataValue, Dim, SizeEnv, SizeOrigin};
use crate::diag::Diagnostic;
use crate::ir::*;

mod arith;
mod bindings;
mod constraints;
mod data_items;
mod declarations;
mod dynamics;
mod expressions;
mod sets;
use crate::span::Span;
use std::collections::HashMap;
use tgx_sym::{ExprId, Graph, Node, Op};

/// Largest literal range that `for`/`sum` unroll.
pub const MAX_UNROLL: i64 = 10_000;
/// Nesting limit for `let` inlining.
const MAX_LET_DEPTH: usize = 64;

/// The result of lowering.
#[derive(Debug)]
pub struct Lowered {
    /// The IR, when there are no errors.
    pub model: Option<Model>,
    /// Diagnostics with spans into the model source.
    pub diags: Vec<Diagnostic>,
    /// Diagnostics with spans into the data file's text.
    pub data_diags: Vec<Diagnostic>,
    /// Sizes and data values when every item is known (data file or
    /// defaults).
    pub instance: Option<Instance>,
}

/// The data a model is checked against.
#[derive(Clone, Copy, Debug)]
pub struct DataInput<'a> {
    pub file: &'a DataFile,
    /// The file's text (for spans of data diagnostics).
    pub text: &'a str,
}

/// Lowers a parsed file, checking it against `data` when given (else against
/// the inline defaults, when the model has them).
pub fn lower(file: &ast::File, data: Option<DataInput<'_>>) -> Lowered {
    let mut lw = Lowerer::new(file, data);
    lw.run();
    let has_err = lw.diags.iter().any(|d| d.is_error());
    let instance = lw.instance.take();
    let model = if has_err { None } else { Some(lw.finish()) };
    let mut diags = std::mem::take(&mut lw.diags);
    if let Some(m) = &model {
        if let Some(inst) = &instance {
            diags.extend(crate::check::check_geometry(m, inst, &lw.set_spans));
        }
    }
    let model = if diags.iter().any(|d| d.is_error()) {
        None
    } else {
        model
    };
    Lowered {
        model,
        diags,
        data_diags: lw.data_diags,
        instance,
    }
}

// ---------------------------------------------------------------- symbols

#[derive(Clone, Debug)]
enum Sym {
    /// A state/control/static: first scalar index, extent (0 = scalar).
    Var {
        kind: ast::VarKind,
        first: usize,
        len: usize,
    },
    Data(DataId),
    Size(SizeId),
    Label,
    Time,
    T0,
    Tf,
    Set(SetId),
    Let(usize),
}

/// A value during lowering.
#[derive(Clone, Debug)]
enum Val {
    S(ExprId),
    V(Vec<ExprId>),
}

impl Val {
    fn comps(&self) -> Vec<ExprId> {
        match self {
            Val::S(e) => vec![*e],
            Val::V(v) => v.clone(),
        }
    }
}

/// What kind of expression is being lowered.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Ctx {
    /// A pointwise expression; `what` names it in messages; `smooth` forbids
    /// non-differentiable constructs (dynamics).
    Point { what: &'static str, smooth: bool },
    /// An endpoint expression (objective, `subject to`).
    End,
    /// A constant: literals and data only (bounds, windows, shape checks).
    Const { what: &'static str },
}

/// A name bound by `for`, `sum` or a family.
#[derive(Clone, Debug)]
enum Bound {
    Loop(LoopId),
    Value(i64),
    Arg(Val),
}

/// Slots of the kernel being built.
#[derive(Default, Debug)]
struct KB {
    params: Vec<ParamRef>,
    vars: Vec<EndVar>,
    /// Parameterless `let`s already lowered into this kernel, by definition
    /// and context: a chain `let b1 = b0 + b0; let b2 = b1 + b1; …` was
    /// lowered once per path, 2^depth times (59 levels ran for minutes).
    lets: HashMap<(usize, Ctx), Option<Val>>,
}

impl KB {
    fn param(&mut self, g: &mut Graph, p: ParamRef) -> ExprId {
        let k = match self.params.iter().position(|q| *q == p) {
            Some(k) => k,
            None => {
                self.params.push(p);
                self.params.len() - 1
            }
        };
        g.param(k as u32)
    }
    fn var(&mut self, g: &mut Graph, v: EndVar) -> ExprId {
        let k = match self.vars.iter().position(|q| *q == v) {
            Some(k) => k,
            None => {
                self.vars.push(v);
                self.vars.len() - 1
            }
        };
        g.var(k as u32)
    }
}

struct LetDef<'a> {
    params: Option<Vec<String>>,
    body: &'a Expr,
}

struct Lowerer<'a> {
    file: &'a ast::File,
    data_in: Option<DataInput<'a>>,
    g: Graph,
    diags: Vec<Diagnostic>,
    data_diags: Vec<Diagnostic>,
    syms: HashMap<String, (Sym, Span)>,
    scopes: Vec<(String, Bound)>,
    lets: Vec<LetDef<'a>>,
    let_depth: usize,
    layout: Layout,
    states: Vec<Variable>,
    controls: Vec<Variable>,
    statics: Vec<Variable>,
    sizes: Vec<Size>,
    data: Vec<DataDecl>,
    data_dims: Vec<Vec<Dim>>,
    loops: Vec<Loop>,
    /// Loops currently open (data-sized), outermost first.
    open_loops: Vec<LoopId>,
    label_name: String,
    label_dim: usize,
    label_decl: Option<&'a ast::LabelDecl>,
    connexion: Connexion,
    dynamics: Vec<Option<Kernel>>,
    path: Vec<PathConstraint>,
    sets: Vec<SetFamily>,
    set_spans: Vec<Span>,
    /// Per set declaration, in order: whether it declares a family.
    set_family_decl: Vec<bool>,
    functionals: Vec<Functional>,
    /// `functionals` by (set, member, loops), for deduplication.
    functional_index: HashMap<(SetId, IndexTerm, Vec<LoopId>), Vec<usize>>,
    integrals: Vec<Integral>,
    reductions: Vec<Reduction>,
    constraints: Vec<EndConstraint>,
    objective: Option<Objective>,
    time: Option<Time>,
    time_var: String,
    instance: Option<Instance>,
    size_env: SizeEnv,
}

fn err(
    code: &'static str,
    msg: impl Into<String>,
    span: Span,
    label: impl Into<String>,
) -> Diagnostic {
    Diagnostic::error(code, msg, span, label)
}

pub use crate::suggest::{did_you_mean, edit_distance};

/// States without dynamics reported one by one; the rest get one error.
const MAX_MISSING_DYNAMICS: usize = 20;

/// The vertex functionals (`T[C]`, …), in the conformance test too.
pub const FUNCTIONALS: &[&str] = &["T", "D", "W", "R", "S"];
/// The set shapes the language knows (`disk(c, r)`, …): the conformance
/// test (tests/conformance.rs) builds an instance of each.
pub const SHAPES: &[&str] = &["disk", "ball", "ellipse", "box", "polygon", "halfspace"];
const NORMS: &[&str] = &["norm", "norm1", "norm2", "norminf"];
const DISTS: &[&str] = &["dist", "dist1", "dist2", "distinf"];

impl<'a> Lowerer<'a> {
    fn new(file: &'a ast::File, data_in: Option<DataInput<'a>>) -> Self {
        Lowerer {
            file,
            data_in,
            g: Graph::new(),
            diags: Vec::new(),
            data_diags: Vec::new(),
            syms: HashMap::new(),
            scopes: Vec::new(),
            lets: Vec::new(),
            let_depth: 0,
            layout: Layout {
                nx: 0,
                nu: 0,
                np: 0,
                nl: 0,
            },
            states: Vec::new(),
            controls: Vec::new(),
            statics: Vec::new(),
            sizes: Vec::new(),
            data: Vec::new(),
            data_dims: Vec::new(),
            loops: Vec::new(),
            open_loops: Vec::new(),
            label_name: String::new(),
            label_dim: 0,
            label_decl: None,
            connexion: Connexion::None,
            dynamics: Vec::new(),
            path: Vec::new(),
            sets: Vec::new(),
            set_spans: Vec::new(),
            set_family_decl: file
                .items
                .iter()
                .filter_map(|item| match &item.kind {
                    ast::ItemKind::Set(sd) => Some(!sd.family.is_empty()),
                    _ => None,
                })
                .collect(),
            functionals: Vec::new(),
            functional_index: HashMap::new(),
            integrals: Vec::new(),
            reductions: Vec::new(),
            constraints: Vec::new(),
            objective: None,
            time: None,
            time_var: "t".into(),
            instance: None,
            size_env: SizeEnv::default(),
        }
    }

    fn emit(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn declare(&mut self, name: &ast::Ident, sym: Sym) -> bool {
        if let Some((_, prev)) = self.syms.get(&name.name) {
            let prev = *prev;
            self.emit(
                err(
                    "E0102",
                    format!("`{}` is declared twice", name.name),
                    name.span,
                    "declared again here",
                )
                .with_secondary(prev, "first declared here")
                .with_help("rename one of them"),
            );
            return false;
        }
        for reserved in ["t0", "tf"] {
            if name.name == reserved && !matches!(sym, Sym::T0 | Sym::Tf) {
                self.emit(err(
                    "E0102",
                    format!(
                        "`{reserved}` is reserved for the {} time",
                        if reserved == "t0" { "initial" } else { "final" }
                    ),
                    name.span,
                    "reserved name",
                ));
                return false;
            }
        }
        self.syms.insert(name.name.clone(), (sym, name.span));
        true
    }
}

// ---------------------------------------------------------------- helpers

fn sym_kind(s: &Sym) -> &'static str {
    match s {
        Sym::Var { kind, .. } => kind.as_str(),
        Sym::Data(_) => "data item",
        Sym::Size(_) => "size",
        Sym::Label => "label",
        Sym::Time => "time variable",
        Sym::T0 | Sym::Tf => "end time",
        Sym::Set(_) => "set",
        Sym::Let(_) => "definition",
    }
}

fn dims_text(d: &[Dim]) -> String {
    d.iter().map(|x| format!("[{x}]")).collect()
}

fn example_shape(d: &[Dim]) -> String {
    match d.split_first() {
        None => "<number>".into(),
        Some((_, rest)) => format!("[{}, ...]", example_shape(rest)),
    }
}

fn describe_value(v: &DataValue) -> String {
    if v.is_scalar() {
        fmt_num(v.values[0])
    } else {
        format!("an array of shape {}", v.shape_string())
    }
}

fn data_span(di: DataInput<'_>, loc: data::DataLoc) -> Span {
    let start = loc.byte.min(di.text.len());
    // cover the quoted key
    let end = di.text[start..]
        .char_indices()
        .skip(1)
        .find(|&(_, c)| c == '"')
        .map(|(k, _)| start + k + 1)
        .unwrap_or(start + 1)
        .min(di.text.len());
    Span::new(start, end)
}

/// A literal number (with an optional sign).
fn const_value(e: &Expr) -> Option<f64> {
    match &e.kind {
        ExprKind::Int(n) => Some(*n as f64),
        ExprKind::Real(x) => Some(*x),
        ExprKind::Unary { op: UnOp::Neg, arg } => const_value(arg).map(|v| -v),
        ExprKind::Unary { op: UnOp::Pos, arg } => const_value(arg),
        _ => None,
    }
}

/// Evaluates a param-only kernel against an instance (no loops open).
pub fn eval_const(g: &Graph, k: &Kernel, inst: &Instance) -> Option<f64> {
    let p = inst.params(&k.params, &[])?;
    crate::sub::eval(g, k.expr, &[], &p)
}

/// Replaces a family's own loop variable in a param by a member term.
fn substitute_loop(p: &ParamRef, index: Option<LoopId>, member: IndexTerm) -> ParamRef {
    match (p, index) {
        (ParamRef::Data { data, index: idx }, Some(l)) => ParamRef::Data {
            data: *data,
            index: idx
                .iter()
                .map(|t| {
                    if t.var == Some(l) {
                        IndexTerm {
                            var: member.var,
                            size: member.size.or(t.size),
                            offset: t.offset + member.offset,
                        }
                    } else {
                        *t
                    }
                })
                .collect(),
        },
        (ParamRef::LoopValue(x), Some(l)) if *x == l => match member {
            IndexTerm {
                var: Some(v),
                size: None,
                offset: 0,
            } => ParamRef::LoopValue(v),
            _ => p.clone(),
        },
        _ => p.clone(),
    }
}

fn contains_table(s: &SetShape) -> bool {
    match s {
        SetShape::PolygonTable { .. } => true,
        SetShape::Union(a, b) | SetShape::Intersect(a, b) | SetShape::Minus(a, b) => {
            contains_table(a) || contains_table(b)
        }
        _ => false,
    }
}
