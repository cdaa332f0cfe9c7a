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
//! | W0150 | disjointness of cities cannot be proven (shape kind, moving sets) |
//! | W0151 | cities touch (meet on their boundaries only) |
//! | W0152 | the data file has an item the model does not declare |
//! | W0153 | cities overlap, allowed because only `W` counts their visits |

use crate::ast::{self, BinOp, Expr, ExprKind, RelOp, Stmt, StmtKind, UnOp};
use crate::data::{self, DataFile, DataValue, Dim, SizeEnv, SizeOrigin};
use crate::diag::Diagnostic;
use crate::ir::*;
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
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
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

/// Levenshtein distance (for "did you mean").
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let c = if a[i - 1] == b[j - 1] { 0 } else { 1 };
            cur[j] = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + c);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The closest candidate within a distance of a third of the name's length
/// (at least 1, at most 3).
pub fn did_you_mean<'c>(
    name: &str,
    candidates: impl IntoIterator<Item = &'c str>,
) -> Option<&'c str> {
    let limit = (name.chars().count() / 3).clamp(1, 3);
    candidates
        .into_iter()
        .filter(|c| *c != name)
        .map(|c| (edit_distance(name, c), c))
        .filter(|(d, _)| *d <= limit)
        .min()
        .map(|(_, c)| c)
}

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

    // ------------------------------------------------------------ pass 1

    fn run(&mut self) {
        let file = self.file;
        // time first (its names are used everywhere)
        let mut time_seen: Option<Span> = None;
        for item in &file.items {
            if let ast::ItemKind::Time(td) = &item.kind {
                if let Some(prev) = time_seen {
                    self.emit(
                        err(
                            "E0102",
                            "a second `time` declaration",
                            item.span,
                            "second one",
                        )
                        .with_secondary(prev, "first one here"),
                    );
                    continue;
                }
                time_seen = Some(item.span);
                self.time_var = td.var.name.clone();
                let v = td.var.clone();
                self.declare(&v, Sym::Time);
            }
        }
        self.syms.insert("t0".into(), (Sym::T0, Span::default()));
        self.syms.insert("tf".into(), (Sym::Tf, Span::default()));
        // sizes and data
        for item in &file.items {
            if let ast::ItemKind::Data(decls) = &item.kind {
                for d in decls {
                    self.declare_data(d);
                }
            }
        }
        // variables
        for item in &file.items {
            if let ast::ItemKind::Vars { kind, vars } = &item.kind {
                for v in vars {
                    self.declare_var(*kind, v);
                }
            }
        }
        self.layout.nx = self.states.len();
        self.layout.nu = self.controls.len();
        self.layout.np = self.statics.len();
        // definitions
        for item in &file.items {
            if let ast::ItemKind::Let(ld) = &item.kind {
                let k = self.lets.len();
                self.lets.push(LetDef {
                    params: ld
                        .params
                        .as_ref()
                        .map(|ps| ps.iter().map(|p| p.name.clone()).collect()),
                    body: &ld.body,
                });
                self.declare(&ld.name, Sym::Let(k));
            }
        }
        // label
        for item in &file.items {
            if let ast::ItemKind::Label(ld) = &item.kind {
                if self.label_decl.is_some() {
                    self.emit(err(
                        "E0102",
                        "a second `label` declaration",
                        item.span,
                        "second label",
                    ));
                    continue;
                }
                if self.declare(&ld.name, Sym::Label) {
                    self.label_decl = Some(ld);
                    self.label_name = ld.name.name.clone();
                    self.label_dim = self.label_dim_of(ld);
                }
            }
        }
        self.layout.nl = self.label_dim;
        // sets (names only)
        for item in &file.items {
            {
                if let ast::ItemKind::Set(sd) = &item.kind {
                    let id = self.sets.len();
                    // placeholder, filled in pass 2
                    self.sets.push(SetFamily {
                        name: sd.name.name.clone(),
                        role: match sd.role {
                            ast::SetRole::City => Role::City,
                            ast::SetRole::Forbid => Role::Forbid,
                        },
                        index: None,
                        coords: Vec::new(),
                        shape: SetShape::Implicit(Vec::new()),
                        phi: self.g.constant(0.0),
                        phi_max_over: None,
                        window: None,
                        params: Vec::new(),
                        moving: false,
                        span: sd.span,
                    });
                    self.set_spans.push(sd.name.span);
                    self.declare(&sd.name, Sym::Set(id));
                }
            }
        }
        self.load_data();
        // time
        for item in &file.items {
            if let ast::ItemKind::Time(td) = &item.kind {
                if self.time.is_none() {
                    self.lower_time(td);
                }
            }
        }
        if self.time.is_none() {
            self.emit(
                err(
                    "E0119",
                    "the model has no `time` declaration",
                    file.name.span,
                    "in this model",
                )
                .with_help("add e.g. `time t in [0, tf], tf free`"),
            );
        }
        self.lower_var_bounds();
        // label connexion
        if let Some(ld) = self.label_decl {
            self.lower_label(ld);
        }
        // dynamics
        self.dynamics = vec![None; self.states.len()];
        let mut dyn_spans: Vec<Option<Span>> = vec![None; self.states.len()];
        for item in &file.items {
            if let ast::ItemKind::Dynamics(b) = &item.kind {
                for s in &b.stmts {
                    self.lower_dyn_stmt(s, &mut dyn_spans);
                }
            }
        }
        let missing: Vec<usize> = (0..self.states.len())
            .filter(|&k| self.dynamics[k].is_none())
            .collect();
        for (n, &k) in missing.iter().enumerate() {
            let v = &self.states[k];
            if n == MAX_MISSING_DYNAMICS && missing.len() > MAX_MISSING_DYNAMICS + 1 {
                // one diagnostic for the rest, not 200 000
                let rest = missing.len() - n;
                let last = &self.states[missing[missing.len() - 1]];
                let d = err(
                    "E0106",
                    format!(
                        "{rest} more states have no dynamics (`{}` to `{}`)",
                        v.name, last.name
                    ),
                    v.span,
                    "the first of them",
                )
                .with_help(
                    "give each state an equation `x' = ...` in a `dynamics` block, or declare them as `control`s",
                );
                self.emit(d);
                break;
            }
            let d = err(
                "E0106",
                format!("state `{}` has no dynamics", v.name),
                v.span,
                "declared here",
            )
            .with_help(format!(
                "add `{}' = ...` to a `dynamics` block, or declare it as a `control`",
                v.name
            ));
            self.emit(d);
        }
        // sets
        let mut set_id = 0;
        for item in &file.items {
            if let ast::ItemKind::Set(sd) = &item.kind {
                self.lower_set(set_id, sd);
                set_id += 1;
            }
        }
        // path
        for item in &file.items {
            if let ast::ItemKind::Path(b) = &item.kind {
                for s in &b.stmts {
                    self.lower_path_stmt(s);
                }
            }
        }
        // constraints
        for item in &file.items {
            if let ast::ItemKind::Constraints(b) = &item.kind {
                for s in &b.stmts {
                    self.lower_end_stmt(s);
                }
            }
        }
        // objective
        for item in &file.items {
            if let ast::ItemKind::Objective(o) = &item.kind {
                if let Some(prev) = &self.objective {
                    let prev = prev.span;
                    self.emit(
                        err("E0102", "a second objective", o.span, "second objective")
                            .with_secondary(prev, "first objective here")
                            .with_help("combine them into one expression, e.g. `minimize a + b`"),
                    );
                    continue;
                }
                let mut kb = KB::default();
                let v = self.lower_expr(&o.expr, Ctx::End, &mut kb);
                let e = self.scalar(v, &o.expr, "the objective");
                self.objective = Some(Objective {
                    sense: match o.sense {
                        ast::Sense::Minimize => Sense::Minimize,
                        ast::Sense::Maximize => Sense::Maximize,
                    },
                    expr: EndKernel {
                        expr: e,
                        vars: kb.vars,
                        params: kb.params,
                    },
                    span: o.span,
                });
            }
        }
        if self.objective.is_none() {
            self.emit(
                err(
                    "E0119",
                    "the model has no objective",
                    file.name.span,
                    "in this model",
                )
                .with_help("add `minimize tf - t0` or another `minimize`/`maximize` line"),
            );
        }
        self.check_instance_bounds();
    }

    fn finish(&mut self) -> Model {
        let time = self.time.take().unwrap_or(Time {
            var: self.time_var.clone(),
            t0: TimeEnd::Free { lo: None, hi: None },
            tf: TimeEnd::Free { lo: None, hi: None },
        });
        let c0 = self.g.constant(0.0);
        Model {
            name: self.file.name.name.clone(),
            graph: std::mem::take(&mut self.g),
            layout: self.layout,
            time,
            states: std::mem::take(&mut self.states),
            controls: std::mem::take(&mut self.controls),
            statics: std::mem::take(&mut self.statics),
            sizes: std::mem::take(&mut self.sizes),
            data: std::mem::take(&mut self.data),
            loops: std::mem::take(&mut self.loops),
            label: Label {
                name: self.label_name.clone(),
                dim: self.label_dim,
                connexion: std::mem::replace(&mut self.connexion, Connexion::None),
            },
            dynamics: std::mem::take(&mut self.dynamics)
                .into_iter()
                .map(|k| {
                    k.unwrap_or(Kernel {
                        expr: c0,
                        params: Vec::new(),
                    })
                })
                .collect(),
            path: std::mem::take(&mut self.path),
            sets: std::mem::take(&mut self.sets),
            functionals: std::mem::take(&mut self.functionals),
            integrals: std::mem::take(&mut self.integrals),
            reductions: std::mem::take(&mut self.reductions),
            constraints: std::mem::take(&mut self.constraints),
            objective: self.objective.take().unwrap_or(Objective {
                sense: Sense::Minimize,
                expr: EndKernel {
                    expr: c0,
                    vars: Vec::new(),
                    params: Vec::new(),
                },
                span: Span::default(),
            }),
        }
    }

    // ------------------------------------------------------------ declarations

    fn literal_usize(&mut self, e: &Expr, what: &str) -> Option<usize> {
        match &e.kind {
            ExprKind::Int(n) if *n <= 1_000_000 => Some(*n as usize),
            _ => {
                self.emit(err(
                    "E0104",
                    format!("the extent of {what} must be an integer literal"),
                    e.span,
                    "not an integer literal",
                )
                .with_help("vectors of variables have a fixed length; data-sized families belong in `data`"));
                None
            }
        }
    }

    fn declare_data(&mut self, d: &ast::DataDecl) {
        let mut dims = Vec::new();
        let mut shape = Vec::new();
        for e in &d.shape {
            match &e.kind {
                ExprKind::Int(n) => {
                    dims.push(Dim::Fixed(*n as usize));
                    shape.push(Extent::Fixed(*n as usize));
                }
                ExprKind::Name(s) => {
                    let id = match self.syms.get(s) {
                        Some((Sym::Size(k), _)) => *k,
                        Some(_) => {
                            self.emit(err(
                                "E0104",
                                format!("`{s}` cannot be used as an extent"),
                                e.span,
                                "not a size",
                            ));
                            continue;
                        }
                        None => {
                            let k = self.sizes.len();
                            self.sizes.push(Size {
                                name: s.clone(),
                                span: e.span,
                            });
                            self.syms.insert(s.clone(), (Sym::Size(k), e.span));
                            k
                        }
                    };
                    dims.push(Dim::Size(s.clone()));
                    shape.push(Extent::Size(id));
                }
                _ => {
                    self.emit(err(
                        "E0104",
                        "an extent must be an integer or a size name",
                        e.span,
                        "expected e.g. `2` or `N`",
                    ));
                }
            }
        }
        let default = d.default.as_ref().and_then(|e| self.data_literal(e));
        // A scalar data item named like an already-used size is the size itself.
        if let Some((Sym::Size(_), _)) = self.syms.get(&d.name.name) {
            if d.shape.is_empty() {
                if let Some(v) = default {
                    self.set_explicit_size(&d.name.name, &v, d.span);
                }
                return;
            }
        }
        let id = self.data.len();
        if self.declare(&d.name, Sym::Data(id)) {
            self.data.push(DataDecl {
                name: d.name.name.clone(),
                shape,
                default,
                span: d.span,
            });
            self.data_dims.push(dims);
        }
    }

    fn set_explicit_size(&mut self, name: &str, v: &DataValue, span: Span) {
        let ok =
            v.is_scalar() && v.values[0] >= 0.0 && v.values[0].fract() == 0.0 && v.values[0] < 1e9;
        if !ok {
            self.emit(err(
                "E0116",
                format!("size `{name}` must be a non-negative integer"),
                span,
                format!("got {}", describe_value(v)),
            ));
            return;
        }
        self.size_env.values.insert(
            name.to_string(),
            (v.values[0] as usize, SizeOrigin::Explicit),
        );
    }

    /// A number or nested array literal as a value.
    fn data_literal(&mut self, e: &Expr) -> Option<DataValue> {
        fn walk(
            e: &Expr,
            depth: usize,
            shape: &mut Vec<usize>,
            out: &mut Vec<f64>,
        ) -> Result<(), (Span, String)> {
            match &e.kind {
                ExprKind::Int(n) => {
                    if shape.len() > depth {
                        return Err((e.span, "arrays must be rectangular".into()));
                    }
                    out.push(*n as f64);
                    Ok(())
                }
                ExprKind::Real(x) => {
                    if shape.len() > depth {
                        return Err((e.span, "arrays must be rectangular".into()));
                    }
                    out.push(*x);
                    Ok(())
                }
                ExprKind::Unary { op, arg } => {
                    let before = out.len();
                    walk(arg, depth, shape, out)?;
                    if out.len() != before + 1 {
                        return Err((e.span, "a sign applies to a number".into()));
                    }
                    if *op == UnOp::Neg {
                        if let Some(v) = out.last_mut() {
                            *v = -*v;
                        }
                    }
                    Ok(())
                }
                ExprKind::Array(items) | ExprKind::Tuple(items) => {
                    if depth == shape.len() {
                        if depth > 0 && !out.is_empty() {
                            return Err((e.span, "arrays must be rectangular".into()));
                        }
                        shape.push(items.len());
                    } else if shape[depth] != items.len() {
                        return Err((
                            e.span,
                            format!(
                                "this row has {} entries, earlier rows have {}",
                                items.len(),
                                shape[depth]
                            ),
                        ));
                    }
                    for it in items {
                        walk(it, depth + 1, shape, out)?;
                    }
                    Ok(())
                }
                _ => Err((
                    e.span,
                    "a default must be a number or an array of numbers".into(),
                )),
            }
        }
        let mut shape = Vec::new();
        let mut values = Vec::new();
        match walk(e, 0, &mut shape, &mut values) {
            Ok(()) => Some(DataValue { shape, values }),
            Err((span, msg)) => {
                self.emit(err(
                    "E0116",
                    format!("invalid default: {msg}"),
                    span,
                    "here",
                ));
                None
            }
        }
    }

    fn declare_var(&mut self, kind: ast::VarKind, v: &ast::VarDecl) {
        let len = match v.shape.as_slice() {
            [] => 0,
            [e] => self.literal_usize(e, "a variable").unwrap_or(1),
            [_, second, ..] => {
                self.emit(err(
                    "E0103",
                    "variables are scalars or vectors (at most one index)",
                    second.span,
                    "extra index",
                ));
                1
            }
        };
        let list = match kind {
            ast::VarKind::State => &mut self.states,
            ast::VarKind::Control => &mut self.controls,
            ast::VarKind::Static => &mut self.statics,
        };
        let first = list.len();
        if len == 0 {
            list.push(Variable {
                name: v.name.name.clone(),
                lo: None,
                hi: None,
                span: v.span,
            });
        } else {
            for k in 0..len {
                list.push(Variable {
                    name: format!("{}[{}]", v.name.name, k + 1),
                    lo: None,
                    hi: None,
                    span: v.span,
                });
            }
        }
        self.declare(&v.name, Sym::Var { kind, first, len });
    }

    fn label_dim_of(&mut self, ld: &ast::LabelDecl) -> usize {
        let declared = match ld.shape.as_slice() {
            [] => None,
            [e] => self.literal_usize(e, "the label"),
            [_, second, ..] => {
                self.emit(err(
                    "E0103",
                    "the label is a vector (one index)",
                    second.span,
                    "extra index",
                ));
                None
            }
        };
        let from_expr = match (&ld.connexion, declared) {
            (ast::Connexion::Explicit(e), None) => {
                // dry run (labels cannot appear in their own definition)
                let n_diags = self.diags.len();
                let mut kb = KB::default();
                let ctx = Ctx::Point {
                    what: "the label connexion",
                    smooth: false,
                };
                let n = self.lower_expr(e, ctx, &mut kb).comps().len();
                self.diags.truncate(n_diags);
                Some(n)
            }
            _ => None,
        };
        match (declared, from_expr) {
            (Some(d), _) => d,
            (None, Some(n)) => n,
            (None, None) => {
                self.emit(err(
                    "E0104",
                    format!("the dimension of label `{}` is unknown", ld.name.name),
                    ld.name.span,
                    "write e.g. `label l[2] where { ... }`",
                ));
                0
            }
        }
    }

    // ------------------------------------------------------------ data

    fn load_data(&mut self) {
        let data_in = self.data_in;
        let mut values: Vec<Option<DataValue>> = vec![None; self.data.len()];
        let mut complete = true;
        if let Some(di) = data_in {
            // explicit sizes
            for s in self.sizes.clone() {
                if let Some(item) = di.file.items.get(&s.name) {
                    let v = item.value.clone();
                    if v.is_scalar()
                        && v.values[0] >= 0.0
                        && v.values[0].fract() == 0.0
                        && v.values[0] < 1e9
                    {
                        self.size_env
                            .values
                            .insert(s.name.clone(), (v.values[0] as usize, SizeOrigin::Explicit));
                    } else {
                        let span = data_span(di, item.loc);
                        self.data_diags.push(err(
                            "E0116",
                            format!("size `{}` must be a non-negative integer", s.name),
                            span,
                            format!("got {}", describe_value(&v)),
                        ));
                    }
                }
            }
            for (key, item) in &di.file.items {
                let known = self.data.iter().any(|d| &d.name == key)
                    || self.sizes.iter().any(|s| &s.name == key);
                if !known {
                    let names: Vec<&str> = self.data.iter().map(|d| d.name.as_str()).collect();
                    let mut d = Diagnostic::warning(
                        "W0152",
                        format!("`{key}` in {} is not declared by the model", di.file.path),
                        data_span(di, item.loc),
                        "not declared",
                    );
                    if let Some(s) = did_you_mean(key, names) {
                        d = d.with_help(format!("did you mean `{s}`?"));
                    }
                    self.data_diags.push(d);
                }
            }
        }
        #[allow(clippy::needless_range_loop)] // `self` is borrowed mutably in the body
        for k in 0..self.data.len() {
            let name = self.data[k].name.clone();
            let span = self.data[k].span;
            let from_file = data_in.and_then(|di| di.file.items.get(&name).map(|it| (di, it)));
            let value = match from_file {
                Some((_, it)) => Some(it.value.clone()),
                None => self.data[k].default.clone(),
            };
            let Some(value) = value else {
                complete = false;
                if let Some(di) = data_in {
                    let keys: Vec<&str> = di.file.items.keys().map(|s| s.as_str()).collect();
                    let mut d = err(
                        "E0109",
                        format!("data `{name}` is missing from {}", di.file.path),
                        span,
                        "declared here",
                    );
                    d = match did_you_mean(&name, keys) {
                        Some(s) => d.with_help(format!("the file has `{s}`; did you mean that?")),
                        None => d.with_help(format!(
                            "add \"{name}\": {} to the data file, or give a default with `= ...`",
                            example_shape(&self.data_dims[k])
                        )),
                    };
                    self.emit(d);
                }
                continue;
            };
            let dims = self.data_dims[k].clone();
            if let Err(m) = data::match_shape(&name, &dims, &value.shape, &mut self.size_env) {
                complete = false;
                let where_ = match from_file {
                    Some((di, it)) => {
                        format!("in {}:{}:{}", di.file.path, it.loc.line, it.loc.column)
                    }
                    None => "in the inline default".into(),
                };
                let mut d = err(
                    "E0110",
                    format!(
                        "data `{name}` has the wrong shape: expected {}, got {}",
                        m.expected, m.got
                    ),
                    span,
                    format!("declared as {name}{}", dims_text(&dims)),
                )
                .with_note(format!("the value is {where_}"));
                if let Some(n) = m.note {
                    d = d.with_note(n);
                }
                self.emit(d);
                continue;
            }
            values[k] = Some(value);
        }
        // sizes not determined
        let mut sizes = Vec::new();
        for s in self.sizes.clone() {
            match self.size_env.get(&s.name) {
                Some(n) => sizes.push(n),
                None => {
                    complete = false;
                    if data_in.is_some() {
                        self.emit(
                            err(
                                "E0116",
                                format!("size `{}` is not determined by the data", s.name),
                                s.span,
                                "used here",
                            )
                            .with_help(format!("add \"{}\": <number> to the data file", s.name)),
                        );
                    }
                    sizes.push(0);
                }
            }
        }
        if complete {
            self.instance = Some(Instance {
                sizes,
                data: values
                    .into_iter()
                    .map(|v| v.unwrap_or(DataValue::scalar(0.0)))
                    .collect(),
            });
        }
    }

    // ------------------------------------------------------------ time, bounds

    fn const_kernel(&mut self, e: &Expr, what: &'static str) -> Option<Kernel> {
        let mut kb = KB::default();
        let v = self.lower_expr(e, Ctx::Const { what }, &mut kb);
        let x = self.scalar(v, e, what);
        Some(Kernel {
            expr: x,
            params: kb.params,
        })
    }

    fn lower_time(&mut self, td: &ast::TimeDecl) {
        let mut free_used = vec![false; td.free.len()];
        let mut end = |this: &mut Self, e: &Expr, which: &str| -> TimeEnd {
            if let Some(n) = e.as_name() {
                if let Some(k) = td.free.iter().position(|f| f.name.name == n) {
                    free_used[k] = true;
                    let f = &td.free[k];
                    let (lo, hi) = match &f.bounds {
                        Some(b) => (
                            this.const_kernel(&b.lo, "a time bound"),
                            this.const_kernel(&b.hi, "a time bound"),
                        ),
                        None => (None, None),
                    };
                    return TimeEnd::Free { lo, hi };
                }
                if n == which {
                    // `tf` without `free`: a free end, unbounded
                    return TimeEnd::Free { lo: None, hi: None };
                }
            }
            match this.const_kernel(e, "a fixed time") {
                Some(k) => TimeEnd::Fixed(k),
                None => TimeEnd::Free { lo: None, hi: None },
            }
        };
        let t0 = end(self, &td.start, "t0");
        let tf = end(self, &td.end, "tf");
        for (k, used) in free_used.iter().enumerate() {
            if !used {
                let f = &td.free[k];
                self.emit(
                    err(
                        "E0101",
                        format!("`{}` is not an end of the time interval", f.name.name),
                        f.name.span,
                        "not `t0` or `tf` here",
                    )
                    .with_help("write e.g. `time t in [0, tf], tf free`"),
                );
            }
        }
        if let (TimeEnd::Fixed(a), TimeEnd::Fixed(b)) = (&t0, &tf) {
            if let (Some(x), Some(y)) = (self.g.as_const(a.expr), self.g.as_const(b.expr)) {
                if x > y {
                    self.emit(err(
                        "E0112",
                        format!("the time interval [{x}, {y}] is empty"),
                        td.span,
                        "start is after end",
                    ));
                }
            }
        }
        for f in &td.free {
            if let Some(b) = &f.bounds {
                self.check_lo_hi(&b.lo, &b.hi, b.span, "bounds");
            }
        }
        self.time = Some(Time {
            var: td.var.name.clone(),
            t0,
            tf,
        });
    }

    fn check_lo_hi(&mut self, lo: &Expr, hi: &Expr, span: Span, what: &str) {
        let (Some(a), Some(b)) = (const_value(lo), const_value(hi)) else {
            return;
        };
        if a > b {
            self.emit(
                err(
                    "E0112",
                    format!("empty {what}: {} > {}", fmt_num(a), fmt_num(b)),
                    span,
                    "lower bound exceeds upper bound",
                )
                .with_help("swap the bounds"),
            );
        }
    }

    fn lower_var_bounds(&mut self) {
        let file = self.file;
        for item in &file.items {
            let ast::ItemKind::Vars { kind, vars } = &item.kind else {
                continue;
            };
            for v in vars {
                let Some(b) = &v.bounds else { continue };
                self.check_lo_hi(&b.lo, &b.hi, b.span, "bounds");
                let lo = self.const_kernel(&b.lo, "a variable bound");
                let hi = self.const_kernel(&b.hi, "a variable bound");
                let Some((Sym::Var { first, len, .. }, _)) = self.syms.get(&v.name.name).cloned()
                else {
                    continue;
                };
                let list = match kind {
                    ast::VarKind::State => &mut self.states,
                    ast::VarKind::Control => &mut self.controls,
                    ast::VarKind::Static => &mut self.statics,
                };
                for k in first..first + len.max(1) {
                    if let Some(var) = list.get_mut(k) {
                        var.lo = lo.clone();
                        var.hi = hi.clone();
                    }
                }
            }
        }
    }

    /// `lo > hi` for bounds that depend on data.
    fn check_instance_bounds(&mut self) {
        let Some(inst) = self.instance.clone() else {
            return;
        };
        let mut bad = Vec::new();
        for v in self
            .states
            .iter()
            .chain(&self.controls)
            .chain(&self.statics)
        {
            if let (Some(lo), Some(hi)) = (&v.lo, &v.hi) {
                let a = eval_const(&self.g, lo, &inst);
                let b = eval_const(&self.g, hi, &inst);
                if let (Some(a), Some(b)) = (a, b) {
                    if a > b && (!lo.params.is_empty() || !hi.params.is_empty()) {
                        bad.push((v.span, v.name.clone(), a, b));
                    }
                }
            }
        }
        for (span, name, a, b) in bad {
            self.emit(err(
                "E0112",
                format!(
                    "empty bounds for `{name}` with this data: {} > {}",
                    fmt_num(a),
                    fmt_num(b)
                ),
                span,
                "lower bound exceeds upper bound",
            ));
        }
    }

    // ------------------------------------------------------------ label, dynamics

    fn lower_label(&mut self, ld: &'a ast::LabelDecl) {
        match &ld.connexion {
            ast::Connexion::Explicit(e) => {
                let mut kb = KB::default();
                let ctx = Ctx::Point {
                    what: "the label connexion",
                    smooth: false,
                };
                let v = self.lower_expr(e, ctx, &mut kb);
                let comps = v.comps();
                if comps.len() != self.label_dim {
                    self.emit(err(
                        "E0104",
                        format!(
                            "label `{}` is declared with {} components but defined with {}",
                            ld.name.name,
                            self.label_dim,
                            comps.len()
                        ),
                        e.span,
                        format!(
                            "{} component{}",
                            comps.len(),
                            if comps.len() == 1 { "" } else { "s" }
                        ),
                    ));
                }
                let lslots: Vec<u32> = (0..self.label_dim).map(|k| self.layout.label(k)).collect();
                let deps = crate::sub::var_deps(&self.g, &comps);
                if deps.iter().any(|d| lslots.contains(d)) {
                    self.emit(err(
                        "E0107",
                        format!("label `{}` is defined in terms of itself", ld.name.name),
                        e.span,
                        "uses the label",
                    ).with_help("an implicit connexion is written `label l[n] where { g(l, x, t) = 0 }`"));
                }
                let ks = comps
                    .into_iter()
                    .map(|c| Kernel {
                        expr: c,
                        params: kb.params.clone(),
                    })
                    .collect();
                self.connexion = Connexion::Explicit(ks);
            }
            ast::Connexion::Implicit(stmts) => {
                let mut res = Vec::new();
                for s in stmts {
                    let StmtKind::Rel { first, rest } = &s.kind else {
                        self.emit(err(
                            "E0119",
                            "a connexion is a list of equations `g(l, x, t) = 0`",
                            s.span,
                            "not an equation",
                        ));
                        continue;
                    };
                    if rest.len() != 1 || rest[0].op != RelOp::Eq {
                        self.emit(err(
                            "E0119",
                            "a connexion is a list of equations `g(l, x, t) = 0`",
                            s.span,
                            "not an equation",
                        ));
                        continue;
                    }
                    let mut kb = KB::default();
                    let ctx = Ctx::Point {
                        what: "the label connexion",
                        smooth: false,
                    };
                    let a = self.lower_expr(first, ctx, &mut kb);
                    let b = self.lower_expr(&rest[0].rhs, ctx, &mut kb);
                    if let Some(d) = self.binop(BinOp::Sub, a, b, s.span) {
                        for c in d.comps() {
                            res.push(Kernel {
                                expr: c,
                                params: kb.params.clone(),
                            });
                        }
                    }
                }
                if res.len() != self.label_dim {
                    self.emit(err(
                        "E0104",
                        format!(
                            "label `{}` has {} components but its connexion has {} equations",
                            ld.name.name,
                            self.label_dim,
                            res.len()
                        ),
                        ld.span,
                        "here",
                    ));
                }
                self.connexion = Connexion::Implicit(res);
            }
            ast::Connexion::None => {
                self.emit(err(
                    "E0119",
                    format!("label `{}` has no connexion", ld.name.name),
                    ld.span,
                    "declared here",
                ).with_help(format!(
                    "tie it to the state: `label {}[..] = (x1, x2)` or `label {} where {{ ... = 0 }}`",
                    ld.name.name, ld.name.name
                )));
            }
        }
    }

    fn lower_dyn_stmt(&mut self, s: &Stmt, spans: &mut Vec<Option<Span>>) {
        match &s.kind {
            StmtKind::For { bindings, body } => {
                self.with_bindings(bindings, true, |this| {
                    for st in body {
                        this.lower_dyn_stmt(st, spans);
                    }
                });
            }
            StmtKind::Member { .. } => {
                self.emit(err(
                    "E0107",
                    "a dynamics equation is written `x' = f(x, u, t)`",
                    s.span,
                    "not an equation",
                ));
            }
            StmtKind::Rel { first, rest } => {
                if rest.len() != 1 || rest[0].op != RelOp::Eq {
                    self.emit(err(
                        "E0107",
                        "a dynamics equation is written `x' = f(x, u, t)`",
                        s.span,
                        "not an equation",
                    ));
                    return;
                }
                let ExprKind::Deriv(inner) = &first.kind else {
                    self.emit(err(
                        "E0107",
                        "the left side of a dynamics equation must be a derivative `x'`",
                        first.span,
                        "not a derivative",
                    ));
                    return;
                };
                let Some(targets) = self.state_targets(inner) else {
                    return;
                };
                let ctx = Ctx::Point {
                    what: "dynamics",
                    smooth: true,
                };
                let mut kb = KB::default();
                let v = self.lower_expr(&rest[0].rhs, ctx, &mut kb);
                let comps = v.comps();
                if comps.len() != targets.len() {
                    // count the equation as given, so no "no dynamics" follows
                    let zero = self.g.constant(0.0);
                    for &k in &targets {
                        if spans[k].is_none() {
                            spans[k] = Some(s.span);
                            self.dynamics[k] = Some(Kernel {
                                expr: zero,
                                params: Vec::new(),
                            });
                        }
                    }
                    self.emit(err(
                        "E0104",
                        format!(
                            "shape mismatch: the left side has {} component{}, the right side {}",
                            targets.len(),
                            if targets.len() == 1 { "" } else { "s" },
                            comps.len()
                        ),
                        rest[0].rhs.span,
                        format!(
                            "{} component{}",
                            comps.len(),
                            if comps.len() == 1 { "" } else { "s" }
                        ),
                    ));
                    return;
                }
                for (k, c) in targets.into_iter().zip(comps) {
                    if let Some(prev) = spans[k] {
                        self.emit(
                            err(
                                "E0106",
                                format!(
                                    "state `{}` has two dynamics equations",
                                    self.states[k].name
                                ),
                                s.span,
                                "second equation",
                            )
                            .with_secondary(prev, "first equation"),
                        );
                        continue;
                    }
                    spans[k] = Some(s.span);
                    self.dynamics[k] = Some(Kernel {
                        expr: c,
                        params: kb.params.clone(),
                    });
                }
            }
        }
    }

    /// The state indices named by the operand of `'` in a dynamics equation.
    fn state_targets(&mut self, e: &Expr) -> Option<Vec<usize>> {
        let (name, idx) = match &e.kind {
            ExprKind::Name(n) => (n.clone(), None),
            ExprKind::Index { base, indices } if base.as_name().is_some() && indices.len() == 1 => {
                (
                    base.as_name().unwrap_or_default().to_string(),
                    Some(&indices[0]),
                )
            }
            _ => {
                self.emit(err(
                    "E0107",
                    "only a state can be differentiated here",
                    e.span,
                    "not a state",
                ));
                return None;
            }
        };
        match self.syms.get(&name).cloned() {
            Some((
                Sym::Var {
                    kind: ast::VarKind::State,
                    first,
                    len,
                },
                _,
            )) => match idx {
                None => Some(if len == 0 {
                    vec![first]
                } else {
                    (first..first + len).collect()
                }),
                Some(ie) => {
                    let k = self.literal_component(ie, &name, len)?;
                    Some(vec![first + k])
                }
            },
            Some((sym, _)) => {
                let what = sym_kind(&sym);
                self.emit(
                    err(
                        "E0107",
                        format!("`{name}` is a {what}, not a state; only states have dynamics"),
                        e.span,
                        format!("a {what}"),
                    )
                    .with_help(format!("declare `{name}` with `state` to give it dynamics")),
                );
                None
            }
            None => {
                self.unknown_name(&name, e.span);
                None
            }
        }
    }

    /// A literal 1-based component index of a vector of length `len`.
    fn literal_component(&mut self, ie: &Expr, name: &str, len: usize) -> Option<usize> {
        if len == 0 {
            self.emit(err(
                "E0103",
                format!("`{name}` is a scalar and cannot be indexed"),
                ie.span,
                "index of a scalar",
            ));
            return None;
        }
        let v = match self.index_value(ie) {
            Some(IndexTerm {
                var: None,
                size: None,
                offset,
            }) => offset,
            _ => {
                self.emit(err(
                    "E0118",
                    format!("the index of vector `{name}` must be a literal or a literal-range loop variable"),
                    ie.span,
                    "not a constant index",
                ));
                return None;
            }
        };
        if v < 1 || v as usize > len {
            self.emit(
                err(
                    "E0111",
                    format!("index {v} is out of range for `{name}`, which has {len} components"),
                    ie.span,
                    format!("valid indices are 1..{len}"),
                )
                .with_help("indices are 1-based: the first component is `[1]`"),
            );
            return None;
        }
        Some(v as usize - 1)
    }

    // ------------------------------------------------------------ bindings

    /// Runs `f` with the bindings in scope. Literal ranges are unrolled
    /// (`f` runs once per value); data-sized ranges open a loop.
    fn with_bindings(
        &mut self,
        bindings: &[ast::Binding],
        allow_loops: bool,
        mut f: impl FnMut(&mut Self),
    ) {
        self.with_bindings_dyn(bindings, allow_loops, &mut f)
    }

    fn with_bindings_dyn(
        &mut self,
        bindings: &[ast::Binding],
        allow_loops: bool,
        f: &mut dyn FnMut(&mut Self),
    ) {
        let Some((b, rest)) = bindings.split_first() else {
            f(self);
            return;
        };
        let lo = self.size_expr(&b.lo);
        let hi = self.size_expr(&b.hi);
        let (Some(lo), Some(hi)) = (lo, hi) else {
            return;
        };
        if lo.size.is_none() && hi.size.is_none() {
            if hi.offset - lo.offset >= MAX_UNROLL {
                self.emit(err(
                    "E0118",
                    format!("a literal range longer than {MAX_UNROLL}"),
                    b.span,
                    "too long",
                ));
                return;
            }
            for v in lo.offset..=hi.offset {
                self.scopes.push((b.var.name.clone(), Bound::Value(v)));
                self.with_bindings_dyn(rest, allow_loops, f);
                self.scopes.pop();
            }
            return;
        }
        if !allow_loops {
            self.emit(
                err(
                    "E0118",
                    "a data-sized range is not supported here",
                    b.span,
                    "range depends on data",
                )
                .with_help("use a literal range, e.g. `1..4`"),
            );
            return;
        }
        let id = self.new_loop(b, lo, hi);
        self.scopes.push((b.var.name.clone(), Bound::Loop(id)));
        self.open_loops.push(id);
        self.with_bindings_dyn(rest, allow_loops, f);
        self.open_loops.pop();
        self.scopes.pop();
    }

    fn new_loop(&mut self, b: &ast::Binding, lo: SizeExpr, hi: SizeExpr) -> LoopId {
        let id = self.loops.len();
        self.loops.push(Loop {
            name: b.var.name.clone(),
            lo,
            hi,
            span: b.span,
        });
        id
    }

    /// `1`, `N`, `N - 1`, `N + 1` as a size expression.
    fn size_expr(&mut self, e: &Expr) -> Option<SizeExpr> {
        match self.index_value(e) {
            Some(IndexTerm {
                var: None,
                size,
                offset,
            }) => Some(SizeExpr { size, offset }),
            Some(_) => {
                self.emit(err(
                    "E0118",
                    "a range bound cannot depend on a loop variable",
                    e.span,
                    "here",
                ));
                None
            }
            None => None,
        }
    }

    /// An integer index expression: literals, loop variables, sizes, `+`, `-`.
    fn index_value(&mut self, e: &Expr) -> Option<IndexTerm> {
        match &e.kind {
            ExprKind::Int(n) => Some(IndexTerm::constant(*n as i64)),
            ExprKind::Name(n) => {
                if let Some(b) = self.lookup_scope(n) {
                    return match b {
                        Bound::Loop(l) => Some(IndexTerm {
                            var: Some(l),
                            size: None,
                            offset: 0,
                        }),
                        Bound::Value(v) => Some(IndexTerm::constant(v)),
                        Bound::Arg(_) => {
                            self.emit(err(
                                "E0118",
                                "a function argument cannot be used as an index",
                                e.span,
                                "here",
                            ));
                            None
                        }
                    };
                }
                match self.syms.get(n) {
                    Some((Sym::Size(k), _)) => Some(IndexTerm {
                        var: None,
                        size: Some(*k),
                        offset: 0,
                    }),
                    Some((sym, _)) => {
                        let what = sym_kind(sym);
                        self.emit(err(
                            "E0104",
                            format!("an index must be an integer; `{n}` is a {what}"),
                            e.span,
                            "not an integer",
                        ));
                        None
                    }
                    None => {
                        self.unknown_name(n, e.span);
                        None
                    }
                }
            }
            ExprKind::Binary {
                op: op @ (BinOp::Add | BinOp::Sub),
                lhs,
                rhs,
            } => {
                let a = self.index_value(lhs)?;
                let b = self.index_value(rhs)?;
                match op {
                    BinOp::Add if a.var.is_none() || b.var.is_none() => {
                        if a.size.is_some() && b.size.is_some() {
                            self.emit(err(
                                "E0118",
                                "an index may use at most one size",
                                e.span,
                                "here",
                            ));
                            return None;
                        }
                        Some(IndexTerm {
                            var: a.var.or(b.var),
                            size: a.size.or(b.size),
                            offset: a.offset + b.offset,
                        })
                    }
                    BinOp::Sub if b.var.is_none() && b.size.is_none() => Some(IndexTerm {
                        offset: a.offset - b.offset,
                        ..a
                    }),
                    _ => {
                        self.emit(err(
                            "E0118",
                            "an index must be `i`, `i + k`, `i - k`, a size or a literal",
                            e.span,
                            "too complex",
                        ));
                        None
                    }
                }
            }
            ExprKind::Unary { op: UnOp::Neg, arg } => {
                let a = self.index_value(arg)?;
                if a.var.is_some() || a.size.is_some() {
                    self.emit(err(
                        "E0118",
                        "an index must be `i`, `i + k`, `i - k`, a size or a literal",
                        e.span,
                        "too complex",
                    ));
                    return None;
                }
                Some(IndexTerm::constant(-a.offset))
            }
            _ => {
                self.emit(err(
                    "E0104",
                    "an index must be an integer expression",
                    e.span,
                    "not an integer",
                ));
                None
            }
        }
    }

    fn lookup_scope(&self, n: &str) -> Option<Bound> {
        self.scopes
            .iter()
            .rev()
            .find(|(s, _)| s == n)
            .map(|(_, b)| b.clone())
    }

    fn unknown_name(&mut self, name: &str, span: Span) {
        let mut cands: Vec<String> = self.syms.keys().cloned().collect();
        cands.extend(self.scopes.iter().map(|(s, _)| s.clone()));
        cands.extend(
            FUNCTIONALS
                .iter()
                .chain(SHAPES)
                .chain(NORMS)
                .chain(DISTS)
                .map(|s| s.to_string()),
        );
        cands.extend(tgx_sym::ALL_OPS.iter().map(|o| o.name().to_string()));
        cands.sort();
        cands.dedup();
        let mut d = err(
            "E0101",
            format!("unknown name `{name}`"),
            span,
            "not declared",
        );
        if let Some(s) = did_you_mean(name, cands.iter().map(|s| s.as_str())) {
            d = d.with_help(format!("did you mean `{s}`?"));
        } else if name.chars().next().is_some_and(|c| c.is_alphabetic()) {
            d = d.with_help(format!("declare it, e.g. `data {name}` or `state {name}`"));
        }
        self.emit(d);
    }

    // ------------------------------------------------------------ sets

    fn lower_set(&mut self, id: SetId, sd: &ast::SetDecl) {
        if sd.family.len() > 1 {
            self.emit(err(
                "E0118",
                "a set family has one index",
                sd.family[1].span,
                "second index",
            ));
        }
        let mut index = None;
        let mut pushed = false;
        if let Some(b) = sd.family.first() {
            let (lo, hi) = (self.size_expr(&b.lo), self.size_expr(&b.hi));
            let (Some(lo), Some(hi)) = (lo, hi) else {
                return;
            };
            let l = self.new_loop(b, lo, hi);
            index = Some(l);
            self.scopes.push((b.var.name.clone(), Bound::Loop(l)));
            self.open_loops.push(l);
            pushed = true;
        }
        let mut kb = KB::default();
        let ctx = Ctx::Point {
            what: "a set",
            smooth: false,
        };
        let coords = match &sd.on {
            Some(e) => self.lower_expr(e, ctx, &mut kb).comps(),
            None => {
                if self.label_dim == 0 {
                    self.emit(
                        err(
                            "E0119",
                            format!(
                                "set `{}` has no `on` clause and the model has no label",
                                sd.name.name
                            ),
                            sd.name.span,
                            "which coordinates?",
                        )
                        .with_help("add `on (x1, x2)` or declare a `label`"),
                    );
                    Vec::new()
                } else {
                    (0..self.label_dim)
                        .map(|k| {
                            let s = self.layout.label(k);
                            self.g.var(s)
                        })
                        .collect()
                }
            }
        };
        let shape = self.lower_set_expr(&sd.set, coords.len(), &mut kb);
        let phi = match &shape {
            Some(s) => self.phi_of(s, &coords, &mut kb),
            None => self.g.constant(0.0),
        };
        let phi_max_over = match &shape {
            Some(SetShape::PolygonTable { vertex, .. }) => Some(*vertex),
            Some(s) if contains_table(s) => {
                self.emit(err("E0118", "a polygon with a data-sized vertex table cannot be combined with other sets yet", sd.set.span, "here"));
                None
            }
            _ => None,
        };
        let window = sd.during.as_ref().map(|w| {
            self.check_lo_hi(&w.lo, &w.hi, w.span, "time window");
            let cw = Ctx::Point {
                what: "a time window",
                smooth: false,
            };
            let a = self.lower_expr(&w.lo, cw, &mut kb);
            let a = self.scalar(a, &w.lo, "a time window");
            let b = self.lower_expr(&w.hi, cw, &mut kb);
            let b = self.scalar(b, &w.hi, "a time window");
            (a, b)
        });
        if pushed {
            self.open_loops.pop();
            self.scopes.pop();
        }
        let tslot = self.layout.time();
        let moving = match &shape {
            Some(s) => shape_exprs(s)
                .iter()
                .any(|e| crate::sub::var_deps(&self.g, &[*e]).contains(&tslot)),
            None => false,
        };
        if let (Some(sh), Role::City) = (&shape, self.sets[id].role) {
            if !bounded(sh) {
                self.emit(
                    err(
                        "E0125",
                        format!("the city `{}` is unbounded", sd.name.name),
                        sd.set.span,
                        "a half-space is not bounded",
                    )
                    .with_note("a visit needs a bounded city: the order search and the guess go to a point inside it")
                    .with_help("intersect the half-space with a bounded set, e.g. `halfspace(a, b) intersect box(lo, hi)`"),
                );
            }
        }
        let s = &mut self.sets[id];
        s.index = index;
        s.coords = coords;
        s.shape = shape.unwrap_or(SetShape::Implicit(Vec::new()));
        s.phi = phi;
        s.phi_max_over = phi_max_over;
        s.window = window;
        s.params = kb.params;
        s.moving = moving;
    }

    fn lower_set_expr(&mut self, se: &ast::SetExpr, dim: usize, kb: &mut KB) -> Option<SetShape> {
        let ctx = Ctx::Point {
            what: "a set",
            smooth: false,
        };
        match &se.kind {
            ast::SetExprKind::Binary { op, lhs, rhs } => {
                let a = self.lower_set_expr(lhs, dim, kb);
                let b = self.lower_set_expr(rhs, dim, kb);
                let (a, b) = (Box::new(a?), Box::new(b?));
                Some(match op {
                    ast::SetOp::Union => SetShape::Union(a, b),
                    ast::SetOp::Intersect => SetShape::Intersect(a, b),
                    ast::SetOp::Minus => SetShape::Minus(a, b),
                })
            }
            ast::SetExprKind::Implicit(stmts) => {
                let mut gs = Vec::new();
                for s in stmts {
                    let StmtKind::Rel { first, rest } = &s.kind else {
                        self.emit(err(
                            "E0119",
                            "an implicit set is a list of inequalities `phi <= 0`",
                            s.span,
                            "not an inequality",
                        ));
                        continue;
                    };
                    let mut prev = self.lower_expr(first, ctx, kb);
                    for t in rest {
                        let next = self.lower_expr(&t.rhs, ctx, kb);
                        let d = match t.op {
                            RelOp::Le => self.binop(BinOp::Sub, prev.clone(), next.clone(), s.span),
                            RelOp::Ge => self.binop(BinOp::Sub, next.clone(), prev.clone(), s.span),
                            RelOp::Eq => {
                                self.emit(
                                    err(
                                        "E0119",
                                        "an implicit set is defined by inequalities, not equations",
                                        t.op_span,
                                        "`=` here",
                                    )
                                    .with_help("write `phi <= 0`"),
                                );
                                None
                            }
                        };
                        if let Some(d) = d {
                            gs.extend(d.comps());
                        }
                        prev = next;
                    }
                }
                Some(SetShape::Implicit(gs))
            }
            ast::SetExprKind::Ref { name, indices } => match self.syms.get(&name.name).cloned() {
                Some((Sym::Set(sid), _)) => {
                    let member = self.member_term(sid, indices, name.span)?;
                    Some(SetShape::Ref { set: sid, member })
                }
                Some((sym, _)) => {
                    self.emit(err(
                        "E0119",
                        format!("`{}` is a {}, not a set", name.name, sym_kind(&sym)),
                        name.span,
                        "not a set",
                    ));
                    None
                }
                None => {
                    if SHAPES.contains(&name.name.as_str()) {
                        self.emit(err(
                            "E0105",
                            format!("`{}` needs arguments", name.name),
                            se.span,
                            "no arguments",
                        ));
                    } else {
                        self.unknown_name(&name.name, name.span);
                    }
                    None
                }
            },
            ast::SetExprKind::Shape { name, args } => {
                let n = name.name.as_str();
                let arity: &[usize] = match n {
                    "disk" | "ball" => &[2],
                    "ellipse" => &[2, 3],
                    "box" => &[2],
                    "polygon" => &[1],
                    "halfspace" => &[2],
                    _ => {
                        match self.syms.get(n) {
                            Some((Sym::Set(_), _)) => {
                                self.emit(err(
                                    "E0103",
                                    format!("set `{n}` is indexed with `[ ]`, not called"),
                                    se.span,
                                    "written as a call",
                                ));
                            }
                            _ => {
                                let mut d = err(
                                    "E0101",
                                    format!("unknown shape `{n}`"),
                                    name.span,
                                    "not a shape",
                                );
                                if let Some(s) = did_you_mean(n, SHAPES.iter().copied()) {
                                    d = d.with_help(format!("did you mean `{s}`?"));
                                } else {
                                    d = d.with_help(format!("shapes are {}", SHAPES.join(", ")));
                                }
                                self.emit(d);
                            }
                        }
                        return None;
                    }
                };
                if !arity.contains(&args.len()) {
                    let want = arity
                        .iter()
                        .map(|a| a.to_string())
                        .collect::<Vec<_>>()
                        .join(" or ");
                    self.emit(err(
                        "E0105",
                        format!("`{n}` takes {want} arguments, got {}", args.len()),
                        se.span,
                        format!(
                            "{} argument{}",
                            args.len(),
                            if args.len() == 1 { "" } else { "s" }
                        ),
                    ));
                    return None;
                }
                if n == "polygon" {
                    if let Some(t) = self.polygon_table(&args[0], dim) {
                        return t;
                    }
                }
                let vals: Vec<Val> = args.iter().map(|a| self.lower_expr(a, ctx, kb)).collect();
                let vec_of = |this: &mut Self, k: usize, what: &str| -> Option<Vec<ExprId>> {
                    let c = vals[k].comps();
                    if c.len() != dim {
                        this.emit(err(
                            "E0104",
                            format!("the {what} of `{n}` has {} component{}, the set's coordinates have {dim}", c.len(), if c.len() == 1 { "" } else { "s" }),
                            args[k].span,
                            format!("expected {dim}"),
                        ));
                        return None;
                    }
                    Some(c)
                };
                let scalar_of = |this: &mut Self, k: usize, what: &str| -> Option<ExprId> {
                    match &vals[k] {
                        Val::S(e) => Some(*e),
                        Val::V(v) => {
                            this.emit(err(
                                "E0104",
                                format!(
                                    "the {what} of `{n}` must be a scalar, got a vector of {}",
                                    v.len()
                                ),
                                args[k].span,
                                "a vector",
                            ));
                            None
                        }
                    }
                };
                match n {
                    "disk" | "ball" => {
                        let c = vec_of(self, 0, "center");
                        let r = scalar_of(self, 1, "radius");
                        Some(SetShape::Ball {
                            center: c?,
                            radius: r?,
                        })
                    }
                    "ellipse" => {
                        let c = vec_of(self, 0, "center");
                        let a = vec_of(self, 1, "axes");
                        let ang = if args.len() == 3 {
                            if dim != 2 {
                                self.emit(err(
                                    "E0105",
                                    "a rotation angle is only supported in 2-D",
                                    args[2].span,
                                    "angle",
                                ));
                                return None;
                            }
                            Some(scalar_of(self, 2, "angle")?)
                        } else {
                            None
                        };
                        Some(SetShape::Ellipse {
                            center: c?,
                            axes: a?,
                            angle: ang,
                        })
                    }
                    "box" => {
                        let lo = vec_of(self, 0, "lower corner");
                        let hi = vec_of(self, 1, "upper corner");
                        Some(SetShape::Box { lo: lo?, hi: hi? })
                    }
                    "halfspace" => {
                        let a = vec_of(self, 0, "normal");
                        let b = scalar_of(self, 1, "offset");
                        Some(SetShape::HalfSpace {
                            normal: a?,
                            offset: b?,
                        })
                    }
                    _ => {
                        // polygon: a flat list of 2-D vertices
                        if dim != 2 {
                            self.emit(err("E0104", "polygons are 2-D", se.span, "here"));
                            return None;
                        }
                        let c = vals[0].comps();
                        if c.len() < 6 || !c.len().is_multiple_of(2) {
                            self.emit(err(
                                "E0104",
                                "a polygon needs at least 3 vertices `[(x1, y1), (x2, y2), (x3, y3)]`",
                                args[0].span,
                                format!("{} numbers", c.len()),
                            ));
                            return None;
                        }
                        let mut vertices: Vec<[ExprId; 2]> =
                            c.chunks(2).map(|p| [p[0], p[1]]).collect();
                        // literal vertices: orientation, convexity and
                        // degeneracy now; a clockwise list is reversed
                        let known: Option<Vec<[f64; 2]>> = vertices
                            .iter()
                            .map(|[x, y]| Some([self.g.as_const(*x)?, self.g.as_const(*y)?]))
                            .collect();
                        if let Some(v) = known {
                            if let Some(d) = crate::check::polygon_diagnostic(
                                &v,
                                args[0].span,
                                "this polygon",
                                true,
                            ) {
                                if d.code == "W0154" {
                                    vertices.reverse();
                                }
                                self.emit(d);
                            }
                        }
                        Some(SetShape::Polygon { vertices })
                    }
                }
            }
        }
    }

    /// `polygon(verts[i])` with `verts[N][V][2]`: a data-sized vertex table.
    /// `None` when the argument is not such a table (then it is lowered as
    /// an ordinary vertex list).
    fn polygon_table(&mut self, arg: &Expr, dim: usize) -> Option<Option<SetShape>> {
        let (name, indices): (&str, Vec<&Expr>) = match &arg.kind {
            ExprKind::Name(n) => (n.as_str(), Vec::new()),
            ExprKind::Index { base, indices } => (base.as_name()?, indices.iter().collect()),
            _ => return None,
        };
        if self.lookup_scope(name).is_some() {
            return None;
        }
        let Some((Sym::Data(id), _)) = self.syms.get(name).cloned() else {
            return None;
        };
        let shape = self.data[id].shape.clone();
        if shape.len() != indices.len() + 2 {
            return None;
        }
        let (Extent::Size(vs), Extent::Fixed(2)) =
            (&shape[indices.len()], &shape[indices.len() + 1])
        else {
            return None;
        };
        if dim != 2 {
            self.emit(err("E0104", "polygons are 2-D", arg.span, "here"));
            return Some(None);
        }
        let mut prefix = Vec::new();
        for (k, ie) in indices.iter().enumerate() {
            let t = self.index_value(ie)?;
            self.check_data_index(id, k, &t, ie.span);
            prefix.push(IndexTerm {
                offset: t.offset - 1,
                ..t
            });
        }
        let vertex = self.loops.len();
        self.loops.push(Loop {
            name: "vertex".into(),
            lo: SizeExpr {
                size: None,
                offset: 1,
            },
            hi: SizeExpr {
                size: Some(*vs),
                offset: 0,
            },
            span: arg.span,
        });
        Some(Some(SetShape::PolygonTable {
            data: id,
            prefix,
            vertex,
        }))
    }

    /// Whether two set-member expressions (`C[i]`) denote the same member.
    fn same_member(&mut self, a: &Expr, b: &Expr) -> bool {
        let parts = |e: &Expr| -> Option<(String, Vec<Expr>)> {
            match &e.kind {
                ExprKind::Name(n) => Some((n.clone(), Vec::new())),
                ExprKind::Index { base, indices } => {
                    Some((base.as_name()?.to_string(), indices.clone()))
                }
                _ => None,
            }
        };
        let (Some((na, ia)), Some((nb, ib))) = (parts(a), parts(b)) else {
            return false;
        };
        if na != nb || ia.len() != ib.len() {
            return false;
        }
        ia.iter().zip(&ib).all(|(x, y)| {
            let (tx, ty) = (self.index_value(x), self.index_value(y));
            tx.is_some() && tx == ty
        })
    }

    /// The member index of `C[i]` (or `C` for a single set).
    fn member_term(&mut self, sid: SetId, indices: &[Expr], span: Span) -> Option<IndexTerm> {
        let family = self.sets[sid].index.is_some() || self.is_family_decl(sid);
        match (family, indices) {
            (false, []) => Some(IndexTerm::constant(0)),
            (false, [first, ..]) => {
                self.emit(err(
                    "E0103",
                    format!(
                        "set `{}` is a single set and cannot be indexed",
                        self.sets[sid].name
                    ),
                    first.span,
                    "index of a single set",
                ));
                None
            }
            (true, []) => {
                self.emit(err(
                    "E0103",
                    format!("set family `{}` needs an index", self.sets[sid].name),
                    span,
                    "which member?",
                ));
                None
            }
            (true, [ie]) => {
                let t = self.index_value(ie)?;
                self.check_member_range(sid, &t, ie.span);
                Some(t)
            }
            (true, [_, second, ..]) => {
                self.emit(err(
                    "E0103",
                    format!("set family `{}` has one index", self.sets[sid].name),
                    second.span,
                    "extra index",
                ));
                None
            }
        }
    }

    fn is_family_decl(&self, sid: SetId) -> bool {
        self.set_family_decl.get(sid).copied().unwrap_or(false)
    }

    fn family_range(&self, sid: SetId) -> Option<(SizeExpr, SizeExpr)> {
        if let Some(l) = self.sets[sid].index {
            return Some((self.loops[l].lo, self.loops[l].hi));
        }
        None
    }

    /// A literal member index out of the family's range.
    fn check_member_range(&mut self, sid: SetId, t: &IndexTerm, span: Span) {
        let Some((lo, hi)) = self.family_range(sid) else {
            return;
        };
        if let Some(l) = t.var {
            // a loop over members: its range must lie inside the family's
            let lp = self.loops[l].clone();
            let shift = |s: SizeExpr| SizeExpr {
                size: s.size.or(t.size),
                offset: s.offset + t.offset,
            };
            let (a, b) = (shift(lp.lo), shift(lp.hi));
            let val = |s: SizeExpr, sizes: &Option<Vec<usize>>| -> Option<i64> {
                match s.size {
                    None => Some(s.offset),
                    Some(k) => sizes.as_ref().map(|v| v[k] as i64 + s.offset),
                }
            };
            let sizes = self.instance.as_ref().map(|i| i.sizes.clone());
            let same_size = a.size == lo.size && b.size == hi.size;
            let bad = if same_size {
                a.offset < lo.offset || b.offset > hi.offset
            } else {
                match (
                    val(a, &sizes),
                    val(b, &sizes),
                    val(lo, &sizes),
                    val(hi, &sizes),
                ) {
                    (Some(a), Some(b), Some(x), Some(y)) => a <= b && (a < x || b > y),
                    _ => false,
                }
            };
            if bad {
                let name = self.sets[sid].name.clone();
                let show = |s: SizeExpr, this: &Self| match s.size {
                    Some(k) if s.offset == 0 => this.sizes[k].name.clone(),
                    Some(k) if s.offset > 0 => format!("{}+{}", this.sizes[k].name, s.offset),
                    Some(k) => format!("{}{}", this.sizes[k].name, s.offset),
                    None => s.offset.to_string(),
                };
                let msg = format!(
                    "the member index runs over {}..{}, but `{name}` has members {}..{}",
                    show(a, self),
                    show(b, self),
                    show(lo, self),
                    show(hi, self)
                );
                self.emit(err("E0111", msg, span, "out of range").with_help("members are numbered as in the family's declaration, e.g. `C[i in 1..N]` has members 1..N"));
            }
            return;
        }
        let sizes = self.instance.as_ref().map(|i| i.sizes.clone());
        let val = |s: Option<SizeId>, off: i64| -> Option<i64> {
            match s {
                None => Some(off),
                Some(k) => sizes.as_ref().map(|v| v[k] as i64 + off),
            }
        };
        let (Some(v), Some(a), Some(b)) = (
            val(t.size, t.offset),
            val(lo.size, lo.offset),
            val(hi.size, hi.offset),
        ) else {
            return;
        };
        if v < a || v > b {
            self.emit(err(
                "E0111",
                format!(
                    "member {v} is out of range for `{}`, whose members are {a}..{b}",
                    self.sets[sid].name
                ),
                span,
                "out of range",
            ));
        }
    }

    /// The normalised set function over the point layout.
    fn phi_of(&mut self, s: &SetShape, coords: &[ExprId], kb: &mut KB) -> ExprId {
        let g = &mut self.g;
        match s {
            SetShape::Ball { center, radius } => {
                let d: Vec<ExprId> = coords
                    .iter()
                    .zip(center)
                    .map(|(&p, &c)| g.sub(p, c))
                    .collect();
                let ss = g.sum_squares(&d);
                let r2 = g.powi(*radius, 2);
                let q = g.div(ss, r2);
                let one = g.constant(1.0);
                g.sub(q, one)
            }
            SetShape::Ellipse {
                center,
                axes,
                angle,
            } => {
                let mut d: Vec<ExprId> = coords
                    .iter()
                    .zip(center)
                    .map(|(&p, &c)| g.sub(p, c))
                    .collect();
                if let (Some(a), 2) = (angle, d.len()) {
                    // rotate into the ellipse's frame: R(-angle) d
                    let (c, s) = (g.cos(*a), g.sin(*a));
                    let x = {
                        let t1 = g.mul(c, d[0]);
                        let t2 = g.mul(s, d[1]);
                        g.add(t1, t2)
                    };
                    let y = {
                        let t1 = g.mul(c, d[1]);
                        let t2 = g.mul(s, d[0]);
                        g.sub(t1, t2)
                    };
                    d = vec![x, y];
                }
                let terms: Vec<ExprId> = d
                    .iter()
                    .zip(axes)
                    .map(|(&di, &ai)| {
                        let q = g.div(di, ai);
                        g.powi(q, 2)
                    })
                    .collect();
                let s = g.sum(&terms);
                let one = g.constant(1.0);
                g.sub(s, one)
            }
            SetShape::Box { lo, hi } => {
                let half = g.constant(0.5);
                let mut acc: Option<ExprId> = None;
                for k in 0..coords.len().min(lo.len()) {
                    let m = {
                        let s = g.add(lo[k], hi[k]);
                        g.mul(half, s)
                    };
                    let h = {
                        let s = g.sub(hi[k], lo[k]);
                        g.mul(half, s)
                    };
                    let dev = g.sub(coords[k], m);
                    let a = g.abs(dev);
                    let q = g.div(a, h);
                    acc = Some(match acc {
                        None => q,
                        Some(p) => g.max(p, q),
                    });
                }
                let one = g.constant(1.0);
                match acc {
                    Some(a) => g.sub(a, one),
                    None => g.constant(-1.0),
                }
            }
            SetShape::Polygon { vertices } => {
                // max over edges of the signed distance, each times the
                // orientation sign(area): a clockwise list from data (W0154)
                // is the same set (a constant 1 for counter-clockwise
                // literals, folded away)
                let n = vertices.len();
                let orient = {
                    let terms: Vec<ExprId> = (0..n)
                        .map(|k| {
                            let ([x1, y1], [x2, y2]) = (vertices[k], vertices[(k + 1) % n]);
                            let a = g.mul(x1, y2);
                            let b = g.mul(x2, y1);
                            g.sub(a, b)
                        })
                        .collect();
                    let area = g.sum(&terms);
                    g.apply(tgx_sym::Op::Sign, &[area])
                        .unwrap_or_else(|_| g.constant(1.0))
                };
                let mut acc: Option<ExprId> = None;
                for k in 0..n {
                    let [x1, y1] = vertices[k];
                    let [x2, y2] = vertices[(k + 1) % n];
                    let ex = g.sub(x2, x1);
                    let ey = g.sub(y2, y1);
                    let px = g.sub(coords[0], x1);
                    let py = g.sub(coords[1], y1);
                    // outward normal of a CCW edge: (ey, -ex)
                    let c = {
                        let a = g.mul(ey, px);
                        let b = g.mul(ex, py);
                        g.sub(a, b)
                    };
                    let len = g.norm2(&[ex, ey]);
                    let q = g.div(c, len);
                    let q = g.mul(orient, q);
                    acc = Some(match acc {
                        None => q,
                        Some(p) => g.max(p, q),
                    });
                }
                acc.unwrap_or_else(|| g.constant(-1.0))
            }
            SetShape::PolygonTable {
                data,
                prefix,
                vertex,
            } => {
                // signed distance to edge `vertex` -> `vertex + 1` (cyclic)
                let at = |k: i64, c: i64, wrapped: bool| -> ParamRef {
                    let mut index = prefix.clone();
                    index.push(IndexTerm {
                        var: Some(*vertex),
                        size: None,
                        offset: k - 1,
                    });
                    index.push(IndexTerm::constant(c));
                    if wrapped {
                        ParamRef::DataWrapped {
                            data: *data,
                            index,
                            wrap_dim: prefix.len(),
                        }
                    } else {
                        ParamRef::Data { data: *data, index }
                    }
                };
                let x1 = kb.param(g, at(0, 0, false));
                let y1 = kb.param(g, at(0, 1, false));
                let x2 = kb.param(g, at(1, 0, true));
                let y2 = kb.param(g, at(1, 1, true));
                let ex = g.sub(x2, x1);
                let ey = g.sub(y2, y1);
                let px = g.sub(coords[0], x1);
                let py = g.sub(coords[1], y1);
                let a = g.mul(ey, px);
                let b = g.mul(ex, py);
                let c = g.sub(a, b);
                let len = g.norm2(&[ex, ey]);
                g.div(c, len)
            }
            SetShape::HalfSpace { normal, offset } => {
                let terms: Vec<ExprId> = normal
                    .iter()
                    .zip(coords)
                    .map(|(&a, &p)| g.mul(a, p))
                    .collect();
                let s = g.sum(&terms);
                let d = g.sub(s, *offset);
                let n = g.norm2(normal);
                g.div(d, n)
            }
            SetShape::Implicit(gs) => {
                let mut acc: Option<ExprId> = None;
                for &x in gs {
                    acc = Some(match acc {
                        None => x,
                        Some(p) => g.max(p, x),
                    });
                }
                acc.unwrap_or_else(|| g.constant(-1.0))
            }
            SetShape::Union(a, b) => {
                let (pa, pb) = (self.phi_of(a, coords, kb), self.phi_of(b, coords, kb));
                self.g.min(pa, pb)
            }
            SetShape::Intersect(a, b) => {
                let (pa, pb) = (self.phi_of(a, coords, kb), self.phi_of(b, coords, kb));
                self.g.max(pa, pb)
            }
            SetShape::Minus(a, b) => {
                let (pa, pb) = (self.phi_of(a, coords, kb), self.phi_of(b, coords, kb));
                let nb = self.g.neg(pb);
                self.g.max(pa, nb)
            }
            SetShape::Ref { set, member } => {
                // re-express the referenced set's phi with this kernel's params
                let src = &self.sets[*set];
                let (phi, params, index) = (src.phi, src.params.clone(), src.index);
                let src_coords = src.coords.clone();
                if src_coords.len() != coords.len() {
                    return self.g.constant(0.0);
                }
                let mut map_params = Vec::new();
                for p in &params {
                    let q = substitute_loop(p, index, *member);
                    map_params.push(kb.param(&mut self.g, q));
                }
                rebuild(&mut self.g, phi, |_, n| match n {
                    Node::Param(k) => map_params.get(*k as usize).copied(),
                    _ => None,
                })
            }
        }
    }

    // ------------------------------------------------------------ path

    fn lower_path_stmt(&mut self, s: &Stmt) {
        match &s.kind {
            StmtKind::For { bindings, body } => {
                self.with_bindings(bindings, true, |this| {
                    for st in body {
                        this.lower_path_stmt(st);
                    }
                });
            }
            StmtKind::Member { .. } => {
                self.emit(
                    err(
                        "E0118",
                        "set membership is not supported in `path` yet",
                        s.span,
                        "membership",
                    )
                    .with_help("write the set as inequalities, e.g. `x1^2 + x2^2 <= 1`"),
                );
            }
            StmtKind::Rel { first, rest } => {
                let ctx = Ctx::Point {
                    what: "a path constraint",
                    smooth: false,
                };
                let mut kb = KB::default();
                let mut vals = vec![self.lower_expr(first, ctx, &mut kb)];
                for t in rest {
                    vals.push(self.lower_expr(&t.rhs, ctx, &mut kb));
                }
                let loops = self.open_loops.clone();
                for (g, lo, hi) in self.relations(first, rest, vals, s.span) {
                    self.path.push(PathConstraint {
                        loops: loops.clone(),
                        g: Kernel {
                            expr: g,
                            params: kb.params.clone(),
                        },
                        lo,
                        hi,
                        span: s.span,
                    });
                }
            }
        }
    }

    /// Turns a relation chain into `(g, lo, hi)` triples: a chain
    /// `c1 <= e <= c2` with constant ends gives one two-sided constraint,
    /// anything else one constraint per pair (vector relations
    /// componentwise, a scalar broadcast against a vector).
    fn relations(
        &mut self,
        first: &Expr,
        rest: &[ast::RelTail],
        vals: Vec<Val>,
        span: Span,
    ) -> Vec<(ExprId, f64, f64)> {
        let mut out = Vec::new();
        if rest.len() == 2 && rest[0].op == rest[1].op && rest[0].op != RelOp::Eq {
            if let (Val::S(a), Val::S(c)) = (&vals[0], &vals[2]) {
                if let (Some(x), Some(z)) = (self.g.as_const(*a), self.g.as_const(*c)) {
                    let (lo, hi) = if rest[0].op == RelOp::Le {
                        (x, z)
                    } else {
                        (z, x)
                    };
                    if lo > hi {
                        self.emit(
                            err(
                                "E0112",
                                format!("empty range: {} > {}", fmt_num(lo), fmt_num(hi)),
                                span,
                                "lower bound exceeds upper bound",
                            )
                            .with_help("swap the bounds"),
                        );
                    }
                    for e in vals[1].comps() {
                        out.push((e, lo, hi));
                    }
                    return out;
                }
            }
        }
        let _ = first;
        for (k, t) in rest.iter().enumerate() {
            let Some(d) = self.binop(BinOp::Sub, vals[k].clone(), vals[k + 1].clone(), span) else {
                continue;
            };
            for e in d.comps() {
                let (lo, hi) = match t.op {
                    RelOp::Eq => (0.0, 0.0),
                    RelOp::Le => (f64::NEG_INFINITY, 0.0),
                    RelOp::Ge => (0.0, f64::INFINITY),
                };
                // a constant on one side moves into the bounds
                out.push((e, lo, hi));
            }
        }
        out
    }

    // ------------------------------------------------------------ endpoint

    fn lower_end_stmt(&mut self, s: &Stmt) {
        match &s.kind {
            StmtKind::For { bindings, body } => {
                self.with_bindings(bindings, true, |this| {
                    for st in body {
                        this.lower_end_stmt(st);
                    }
                });
            }
            StmtKind::Member { elem, set } => self.lower_membership(elem, set, s.span),
            StmtKind::Rel { first, rest } => {
                let mut kb = KB::default();
                let mut vals = vec![self.lower_expr(first, Ctx::End, &mut kb)];
                for t in rest {
                    vals.push(self.lower_expr(&t.rhs, Ctx::End, &mut kb));
                }
                let loops = self.open_loops.clone();
                let kind = if kb.vars.iter().any(|v| {
                    matches!(
                        v,
                        EndVar::Functional(_) | EndVar::Integral(_) | EndVar::Sum(_)
                    )
                }) {
                    ConstraintKind::Functional
                } else {
                    ConstraintKind::Boundary
                };
                for (g, lo, hi) in self.relations(first, rest, vals, s.span) {
                    self.constraints.push(EndConstraint {
                        kind,
                        loops: loops.clone(),
                        g: EndKernel {
                            expr: g,
                            vars: kb.vars.clone(),
                            params: kb.params.clone(),
                        },
                        lo,
                        hi,
                        span: s.span,
                    });
                }
            }
        }
    }

    fn lower_membership(&mut self, elem: &Expr, set: &ast::SetExpr, span: Span) {
        // elem must be `v(t0)` / `v(tf)` for a pointwise v
        let (inner, at) = match &elem.kind {
            ExprKind::Call { callee, args } if args.len() == 1 => match args[0].as_name() {
                Some("t0") => (callee.as_ref(), End::Start),
                Some("tf") => (callee.as_ref(), End::Final),
                _ => {
                    self.emit(err(
                        "E0119",
                        "a boundary condition is about a value at `t0` or `tf`",
                        elem.span,
                        "write e.g. `l(t0) in C[0]`",
                    ));
                    return;
                }
            },
            _ => {
                self.emit(err(
                    "E0119",
                    "a boundary condition is about a value at `t0` or `tf`",
                    elem.span,
                    "write e.g. `l(t0) in C[0]`",
                ));
                return;
            }
        };
        let mut pk = KB::default();
        let ctx = Ctx::Point {
            what: "a boundary condition",
            smooth: false,
        };
        let coords = self.lower_expr(inner, ctx, &mut pk).comps();
        let (sid, member) = match &set.kind {
            ast::SetExprKind::Ref { name, indices } => match self.syms.get(&name.name).cloned() {
                Some((Sym::Set(sid), _)) => {
                    let Some(m) = self.member_term(sid, indices, name.span) else {
                        return;
                    };
                    (sid, m)
                }
                Some((sym, _)) => {
                    self.emit(err(
                        "E0119",
                        format!("`{}` is a {}, not a set", name.name, sym_kind(&sym)),
                        name.span,
                        "not a set",
                    ));
                    return;
                }
                None => {
                    self.unknown_name(&name.name, name.span);
                    return;
                }
            },
            _ => {
                // an anonymous region on these coordinates
                let mut kb = KB::default();
                let Some(shape) = self.lower_set_expr(set, coords.len(), &mut kb) else {
                    return;
                };
                let phi = self.phi_of(&shape, &coords, &mut kb);
                let sid = self.sets.len();
                self.sets.push(SetFamily {
                    name: format!("region#{sid}"),
                    role: Role::Region,
                    index: None,
                    coords: coords.clone(),
                    shape,
                    phi,
                    phi_max_over: None,
                    window: None,
                    params: kb.params,
                    moving: false,
                    span: set.span,
                });
                self.set_spans.push(set.span);
                (sid, IndexTerm::constant(0))
            }
        };
        if self.sets[sid].coords != coords {
            self.emit(
                err(
                    "E0104",
                    format!(
                        "`{}` is a set on other coordinates than this value",
                        self.sets[sid].name
                    ),
                    elem.span,
                    "these coordinates",
                )
                .with_secondary(self.sets[sid].span, "the set's coordinates are given here"),
            );
            return;
        }
        let mut kb = KB::default();
        let v = kb.var(
            &mut self.g,
            EndVar::SetPhi {
                set: sid,
                member,
                at,
            },
        );
        self.constraints.push(EndConstraint {
            kind: ConstraintKind::Membership,
            loops: self.open_loops.clone(),
            g: EndKernel {
                expr: v,
                vars: kb.vars,
                params: kb.params,
            },
            lo: f64::NEG_INFINITY,
            hi: 0.0,
            span,
        });
    }

    // ------------------------------------------------------------ expressions

    fn scalar(&mut self, v: Val, e: &Expr, what: &str) -> ExprId {
        match v {
            Val::S(x) => x,
            Val::V(xs) => {
                self.emit(
                    err(
                        "E0104",
                        format!(
                            "{what} must be a scalar, but this is a vector of {} components",
                            xs.len()
                        ),
                        e.span,
                        "a vector",
                    )
                    .with_help("pick a component with `[k]`, or use `norm(...)`"),
                );
                self.g.constant(0.0)
            }
        }
    }

    fn zero(&mut self) -> Val {
        Val::S(self.g.constant(0.0))
    }

    fn binop(&mut self, op: BinOp, a: Val, b: Val, span: Span) -> Option<Val> {
        let f = |g: &mut Graph, x: ExprId, y: ExprId| match op {
            BinOp::Add => g.add(x, y),
            BinOp::Sub => g.sub(x, y),
            BinOp::Mul => g.mul(x, y),
            BinOp::Div => g.div(x, y),
            BinOp::Pow => g.pow(x, y),
        };
        match (a, b) {
            (Val::S(x), Val::S(y)) => Some(Val::S(f(&mut self.g, x, y))),
            (Val::V(xs), Val::V(ys)) => {
                if xs.len() != ys.len() {
                    self.emit(err(
                        "E0104",
                        format!(
                            "shape mismatch: vectors of {} and {} components",
                            xs.len(),
                            ys.len()
                        ),
                        span,
                        "here",
                    ));
                    return None;
                }
                if matches!(op, BinOp::Mul | BinOp::Div | BinOp::Pow) {
                    self.emit(
                        err(
                            "E0104",
                            format!("`{}` between two vectors is not defined", op.as_str()),
                            span,
                            "vector op vector",
                        )
                        .with_help("write the components, or use `norm(...)`"),
                    );
                    return None;
                }
                Some(Val::V(
                    xs.iter()
                        .zip(&ys)
                        .map(|(&x, &y)| f(&mut self.g, x, y))
                        .collect(),
                ))
            }
            (Val::S(x), Val::V(ys)) => {
                if matches!(op, BinOp::Div | BinOp::Pow) {
                    self.emit(err(
                        "E0104",
                        format!("a scalar `{}` a vector is not defined", op.as_str()),
                        span,
                        "scalar op vector",
                    ));
                    return None;
                }
                Some(Val::V(ys.iter().map(|&y| f(&mut self.g, x, y)).collect()))
            }
            (Val::V(xs), Val::S(y)) => {
                if op == BinOp::Pow {
                    self.emit(
                        err(
                            "E0104",
                            "a vector cannot be raised to a power",
                            span,
                            "vector ^ scalar",
                        )
                        .with_help("use `norm(v)^2` or write the components"),
                    );
                    return None;
                }
                Some(Val::V(xs.iter().map(|&x| f(&mut self.g, x, y)).collect()))
            }
        }
    }

    fn lower_expr(&mut self, e: &Expr, ctx: Ctx, kb: &mut KB) -> Val {
        match self.try_expr(e, ctx, kb) {
            Some(v) => v,
            None => self.zero(),
        }
    }

    fn try_expr(&mut self, e: &Expr, ctx: Ctx, kb: &mut KB) -> Option<Val> {
        match &e.kind {
            ExprKind::Int(n) => Some(Val::S(self.g.constant(*n as f64))),
            ExprKind::Real(x) => Some(Val::S(self.g.constant(*x))),
            ExprKind::Name(n) => self.lower_name(n, e, ctx, kb),
            ExprKind::Unary { op, arg } => {
                let v = self.try_expr(arg, ctx, kb)?;
                Some(match (op, v) {
                    (UnOp::Pos, v) => v,
                    (UnOp::Neg, Val::S(x)) => Val::S(self.g.neg(x)),
                    (UnOp::Neg, Val::V(xs)) => Val::V(xs.iter().map(|&x| self.g.neg(x)).collect()),
                })
            }
            ExprKind::Binary { op, lhs, rhs } => {
                let a = self.try_expr(lhs, ctx, kb);
                let b = self.try_expr(rhs, ctx, kb);
                self.binop(*op, a?, b?, e.span)
            }
            ExprKind::Tuple(xs) | ExprKind::Array(xs) => {
                let mut out = Vec::new();
                let mut ok = true;
                for x in xs {
                    match self.try_expr(x, ctx, kb) {
                        Some(v) => out.extend(v.comps()),
                        None => ok = false,
                    }
                }
                ok.then_some(Val::V(out))
            }
            ExprKind::Abs(x) => {
                if let Ctx::Point { smooth: true, .. } = ctx {
                    self.non_smooth(e.span, "abs", Op::Abs.smooth_substitute());
                }
                match self.try_expr(x, ctx, kb)? {
                    Val::S(a) => Some(Val::S(self.g.abs(a))),
                    Val::V(v) => Some(Val::S(self.g.norm2(&v))),
                }
            }
            ExprKind::Norm(x) => {
                if let Ctx::Point { smooth: true, .. } = ctx {
                    self.non_smooth(e.span, "norm", Some("sqrt(x^2 + y^2 + eps^2)"));
                }
                let v = self.try_expr(x, ctx, kb)?.comps();
                Some(Val::S(self.g.norm2(&v)))
            }
            ExprKind::Deriv(x) => self.lower_deriv(x, e, ctx, kb),
            ExprKind::Integral(body) => {
                if !self.functional_allowed(ctx, "integral", e.span) {
                    return None;
                }
                let mut pk = KB::default();
                let pctx = Ctx::Point {
                    what: "an integrand",
                    smooth: false,
                };
                let v = self.try_expr(body, pctx, &mut pk)?;
                let x = self.scalar(v, body, "an integrand");
                let id = self.integrals.len();
                self.integrals.push(Integral {
                    kind: IntegralKind::Plain,
                    integrand: Kernel {
                        expr: x,
                        params: pk.params,
                    },
                    loops: self.open_loops.clone(),
                    span: e.span,
                });
                Some(Val::S(kb.var(&mut self.g, EndVar::Integral(id))))
            }
            ExprKind::Sum { bindings, body } => self.lower_sum(bindings, body, e, ctx, kb),
            ExprKind::Index { base, indices } => self.lower_index(base, indices, e, ctx, kb),
            ExprKind::Call { callee, args } => self.lower_call(callee, args, e, ctx, kb),
        }
    }

    fn functional_allowed(&mut self, ctx: Ctx, what: &str, span: Span) -> bool {
        match ctx {
            Ctx::End => true,
            Ctx::Point { what: w, .. } | Ctx::Const { what: w } => {
                self.emit(err(
                    "E0108",
                    format!("the functional `{what}` cannot be used in {w}"),
                    span,
                    "a functional of the whole trajectory",
                ).with_help(format!(
                    "{w} is evaluated pointwise at each time; functionals belong in `subject to` or the objective"
                )));
                false
            }
        }
    }

    fn non_smooth(&mut self, span: Span, what: &str, sub: Option<&str>) {
        let mut d = err(
            "E0113",
            format!("`{what}` is not differentiable; dynamics must be smooth"),
            span,
            format!("`{what}` inside dynamics"),
        );
        if let Some(s) = sub {
            d = d.with_help(format!(
                "use a smooth form such as `{s}` with a small `eps`"
            ));
        }
        self.emit(d);
    }

    fn lower_name(&mut self, n: &str, e: &Expr, ctx: Ctx, kb: &mut KB) -> Option<Val> {
        if let Some(b) = self.lookup_scope(n) {
            return Some(match b {
                Bound::Value(v) => Val::S(self.g.constant(v as f64)),
                Bound::Loop(l) => Val::S(kb.param(&mut self.g, ParamRef::LoopValue(l))),
                Bound::Arg(v) => v,
            });
        }
        let Some((sym, _)) = self.syms.get(n).cloned() else {
            // `l1` for `l[1]` when `l` is a vector
            if let Some(v) = self.component_alias(n, e, ctx, kb) {
                return Some(v);
            }
            if FUNCTIONALS.contains(&n) {
                self.emit(err(
                    "E0103",
                    format!("the functional `{n}` needs a set: `{n}[C[i]]`"),
                    e.span,
                    "no set",
                ));
                return None;
            }
            self.unknown_name(n, e.span);
            return None;
        };
        match sym {
            Sym::Var { kind, first, len } => {
                let slots: Vec<usize> = if len == 0 {
                    vec![first]
                } else {
                    (first..first + len).collect()
                };
                let vals: Option<Vec<ExprId>> = slots
                    .iter()
                    .map(|&k| self.var_value(kind, k, n, e, ctx, kb))
                    .collect();
                let vals = vals?;
                Some(if len == 0 {
                    Val::S(vals[0])
                } else {
                    Val::V(vals)
                })
            }
            Sym::Label => match ctx {
                Ctx::Point { .. } => Some(Val::V(
                    (0..self.label_dim)
                        .map(|k| {
                            let s = self.layout.label(k);
                            self.g.var(s)
                        })
                        .collect(),
                )),
                _ => {
                    self.not_here(n, "the label", e.span, ctx);
                    None
                }
            },
            Sym::Time => match ctx {
                Ctx::Point { .. } => Some(Val::S(self.g.var(self.layout.time()))),
                _ => {
                    self.not_here(n, "the time variable", e.span, ctx);
                    None
                }
            },
            Sym::T0 | Sym::Tf => match ctx {
                Ctx::End => Some(Val::S(kb.var(
                    &mut self.g,
                    if matches!(sym, Sym::T0) {
                        EndVar::T0
                    } else {
                        EndVar::Tf
                    },
                ))),
                _ => {
                    // a fixed end is a constant
                    let fixed = self.time.as_ref().and_then(|t| match (&sym, &t.t0, &t.tf) {
                        (Sym::T0, TimeEnd::Fixed(k), _) | (Sym::Tf, _, TimeEnd::Fixed(k)) => {
                            Some(k.clone())
                        }
                        _ => None,
                    });
                    match fixed {
                        Some(k) if k.params.is_empty() => Some(Val::S(k.expr)),
                        _ => {
                            self.not_here(n, "a free end time", e.span, ctx);
                            None
                        }
                    }
                }
            },
            Sym::Data(id) => self.data_value(id, &[], e, kb),
            Sym::Size(k) => Some(Val::S(kb.param(&mut self.g, ParamRef::Size(k)))),
            Sym::Set(_) => {
                self.emit(
                    err(
                        "E0119",
                        format!("`{n}` is a set, not a number"),
                        e.span,
                        "a set",
                    )
                    .with_help(format!(
                        "use a functional such as `T[{n}[i]]`, or a membership `l(tf) in {n}[..]`"
                    )),
                );
                None
            }
            Sym::Let(k) => self.expand_let(k, &[], &[], e, ctx, kb),
        }
    }

    fn not_here(&mut self, n: &str, what: &str, span: Span, ctx: Ctx) {
        let d = match ctx {
            Ctx::End => err(
                "E0119",
                format!("{what} `{n}` has no single value in an endpoint expression"),
                span,
                "a function of time",
            )
            .with_help(format!(
                "write `{n}(t0)` or `{n}(tf)`, or wrap it in `integral(...)`"
            )),
            Ctx::Const { what: w } => err(
                "E0119",
                format!("{what} `{n}` cannot be used in {w}"),
                span,
                "not a constant",
            )
            .with_help(format!("{w} must be made of numbers and data")),
            Ctx::Point { what: w, .. } => err(
                "E0119",
                format!("{what} `{n}` cannot be used in {w}"),
                span,
                "here",
            ),
        };
        self.emit(d);
    }

    fn var_value(
        &mut self,
        kind: ast::VarKind,
        k: usize,
        n: &str,
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<ExprId> {
        match (kind, ctx) {
            (ast::VarKind::Static, Ctx::End) => Some(kb.var(&mut self.g, EndVar::Static(k))),
            (_, Ctx::Point { .. }) => {
                let slot = match kind {
                    ast::VarKind::State => self.layout.state(k),
                    ast::VarKind::Control => self.layout.control(k),
                    ast::VarKind::Static => self.layout.static_var(k),
                };
                Some(self.g.var(slot))
            }
            (ast::VarKind::State, Ctx::End) | (ast::VarKind::Control, Ctx::End) => {
                self.not_here(
                    n,
                    if kind == ast::VarKind::State {
                        "state"
                    } else {
                        "control"
                    },
                    e.span,
                    ctx,
                );
                None
            }
            (_, Ctx::Const { .. }) => {
                self.not_here(n, kind.as_str(), e.span, ctx);
                None
            }
        }
    }

    fn component_alias(&mut self, n: &str, e: &Expr, ctx: Ctx, kb: &mut KB) -> Option<Val> {
        let split = n.find(|c: char| c.is_ascii_digit())?;
        let (base, digits) = n.split_at(split);
        if base.is_empty() || !digits.chars().all(|c| c.is_ascii_digit()) || digits.starts_with('0')
        {
            return None;
        }
        let k: usize = digits.parse().ok()?;
        let len = match self.syms.get(base) {
            Some((Sym::Var { len, .. }, _)) if *len > 0 => *len,
            Some((Sym::Label, _)) => self.label_dim,
            _ => return None,
        };
        if k > len {
            return None;
        }
        let v = self.lower_name(base, e, ctx, kb)?;
        v.comps().get(k - 1).map(|x| Val::S(*x))
    }

    fn expand_let(
        &mut self,
        k: usize,
        args: &[Val],
        arg_exprs: &[Expr],
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        let (params, body) = (self.lets[k].params.clone(), self.lets[k].body);
        let want = params.as_ref().map(|p| p.len()).unwrap_or(0);
        if want != args.len() {
            self.emit(err(
                "E0105",
                format!(
                    "this definition takes {want} argument{}, got {}",
                    if want == 1 { "" } else { "s" },
                    args.len()
                ),
                e.span,
                "wrong number of arguments",
            ));
            return None;
        }
        if self.let_depth >= MAX_LET_DEPTH {
            self.emit(err(
                "E0118",
                "definitions nest too deeply (recursive `let`?)",
                e.span,
                "here",
            ));
            return None;
        }
        // arguments are bound by name; outer loop variables stay visible
        let saved = self.scopes.len();
        // an argument that is an index (loop variable or integer) stays one
        let binds: Vec<Bound> = args
            .iter()
            .enumerate()
            .map(|(i, a)| match arg_exprs.get(i).map(|x| &x.kind) {
                Some(ExprKind::Int(n)) => Bound::Value(*n as i64),
                Some(ExprKind::Name(n)) => match self.lookup_scope(n) {
                    Some(b @ (Bound::Loop(_) | Bound::Value(_))) => b,
                    _ => Bound::Arg(a.clone()),
                },
                _ => Bound::Arg(a.clone()),
            })
            .collect();
        for (p, b) in params.unwrap_or_default().iter().zip(binds) {
            self.scopes.push((p.clone(), b));
        }
        self.let_depth += 1;
        let v = self.try_expr(body, ctx, kb);
        self.let_depth -= 1;
        self.scopes.truncate(saved);
        v
    }

    /// `data[idx...]`: params, a vector of params over trailing fixed extents.
    fn data_value(&mut self, id: DataId, indices: &[&Expr], e: &Expr, kb: &mut KB) -> Option<Val> {
        let decl_shape = self.data[id].shape.clone();
        let name = self.data[id].name.clone();
        if indices.len() > decl_shape.len() {
            let extra = indices[decl_shape.len()];
            self.emit(err(
                "E0103",
                if decl_shape.is_empty() {
                    format!("`{name}` is a scalar and cannot be indexed")
                } else {
                    format!(
                        "`{name}` has {} {}, got {}",
                        decl_shape.len(),
                        if decl_shape.len() == 1 {
                            "index"
                        } else {
                            "indices"
                        },
                        indices.len()
                    )
                },
                extra.span,
                "extra index",
            ));
            return None;
        }
        let mut terms = Vec::new();
        for (k, ie) in indices.iter().enumerate() {
            let t = self.index_value(ie)?;
            self.check_data_index(id, k, &t, ie.span);
            terms.push(IndexTerm {
                offset: t.offset - 1,
                ..t
            });
        }
        // trailing extents must be fixed
        let rest = &decl_shape[indices.len()..];
        let mut counts = Vec::new();
        for ext in rest {
            match ext {
                Extent::Fixed(n) => counts.push(*n),
                Extent::Size(s) => {
                    let sname = self.sizes[*s].name.clone();
                    self.emit(
                        err(
                            "E0103",
                            format!(
                                "`{name}` needs an index along its {sname}-sized dimension here",
                            ),
                            e.span,
                            format!("`{name}` is {name}{}", dims_text(&self.data_dims[id])),
                        )
                        .with_help(format!(
                            "index it, e.g. `{name}[i]` inside `for i in 1..{sname}`"
                        )),
                    );
                    return None;
                }
            }
        }
        let total: usize = counts.iter().product();
        if total > 4096 {
            self.emit(err(
                "E0118",
                format!("`{name}` is too large to use as a vector"),
                e.span,
                "here",
            ));
            return None;
        }
        if counts.is_empty() {
            return Some(Val::S(kb.param(
                &mut self.g,
                ParamRef::Data {
                    data: id,
                    index: terms,
                },
            )));
        }
        let mut out = Vec::new();
        for flat in 0..total {
            let mut idx = terms.clone();
            let mut rem = flat;
            let mut pos = vec![0usize; counts.len()];
            for (k, &c) in counts.iter().enumerate().rev() {
                pos[k] = rem % c;
                rem /= c;
            }
            for p in pos {
                idx.push(IndexTerm::constant(p as i64));
            }
            out.push(kb.param(
                &mut self.g,
                ParamRef::Data {
                    data: id,
                    index: idx,
                },
            ));
        }
        Some(Val::V(out))
    }

    /// Literal indices out of range, and loop ranges that leave the extent.
    fn check_data_index(&mut self, id: DataId, k: usize, t: &IndexTerm, span: Span) {
        let ext = &self.data[id].shape[k];
        let name = self.data[id].name.clone();
        let sizes = self.instance.as_ref().map(|i| i.sizes.clone()).or_else(|| {
            let v: Option<Vec<usize>> = self
                .sizes
                .iter()
                .map(|s| self.size_env.get(&s.name))
                .collect();
            v
        });
        let n = match ext {
            Extent::Fixed(n) => Some(*n as i64),
            Extent::Size(s) => sizes.as_ref().map(|v| v[*s] as i64),
        };
        let Some(n) = n else { return };
        let sv = |s: Option<SizeId>| -> Option<i64> {
            match s {
                None => Some(0),
                Some(k) => sizes.as_ref().map(|v| v[k] as i64),
            }
        };
        let (lo, hi) = match t.var {
            None => match sv(t.size) {
                Some(b) => (b + t.offset, b + t.offset),
                None => return,
            },
            Some(l) => {
                let lp = self.loops[l].clone();
                let (Some(a), Some(b)) = (sv(lp.lo.size), sv(lp.hi.size)) else {
                    return;
                };
                let (Some(c), Some(_)) = (sv(t.size), Some(())) else {
                    return;
                };
                (
                    a + lp.lo.offset + c + t.offset,
                    b + lp.hi.offset + c + t.offset,
                )
            }
        };
        if lo > hi {
            return; // empty loop
        }
        if lo < 1 || hi > n {
            let what = if t.var.is_some() {
                format!("the index runs over {lo}..{hi}")
            } else {
                format!("index {lo}")
            };
            self.emit(
                err(
                    "E0111",
                    format!(
                        "{what}, out of range for `{name}`, whose {} dimension has indices 1..{n}",
                        data::ordinal(k + 1)
                    ),
                    span,
                    "out of range",
                )
                .with_help("indices are 1-based: the first entry is `[1]`, the last `[n]`"),
            );
        }
    }

    fn lower_deriv(&mut self, x: &Expr, e: &Expr, ctx: Ctx, kb: &mut KB) -> Option<Val> {
        match ctx {
            Ctx::Point {
                what: "dynamics", ..
            }
            | Ctx::End
            | Ctx::Const { .. } => {
                self.emit(err(
                    "E0107",
                    "a derivative `'` is only allowed on the left of a dynamics equation or in integrands",
                    e.span,
                    "derivative here",
                ));
                None
            }
            Ctx::Point { .. } => {
                let v = self.try_expr(x, ctx, kb)?;
                let comps = v.comps();
                let mut out = Vec::new();
                for c in comps {
                    out.push(self.time_derivative(c, x.span)?);
                }
                Some(if out.len() == 1 && matches!(v, Val::S(_)) {
                    Val::S(out[0])
                } else {
                    Val::V(out)
                })
            }
        }
    }

    /// `d/dt e(x, t, l)` along the dynamics (labels through an explicit
    /// connexion). Controls have no derivative.
    fn time_derivative(&mut self, e: ExprId, span: Span) -> Option<ExprId> {
        let deps = crate::sub::var_deps(&self.g, &[e]);
        let l = self.layout;
        let mut terms = Vec::new();
        for s in deps {
            let su = s as usize;
            let d = self.g.diff(e, s);
            let rate = if su < l.nx {
                match &self.dynamics.get(su).cloned().flatten() {
                    Some(k) if k.params.is_empty() => k.expr,
                    Some(_) | None => {
                        self.emit(err(
                            "E0118",
                            "this derivative needs dynamics that do not use data (not supported yet)",
                            span,
                            "here",
                        ));
                        return None;
                    }
                }
            } else if su == l.nv() - 1 {
                self.g.constant(1.0)
            } else if su >= l.nv() && su < l.n_slots() {
                let k = su - l.nv();
                let h = match &self.connexion {
                    Connexion::Explicit(hs) => hs.get(k).map(|k| k.expr),
                    _ => None,
                };
                let Some(h) = h else {
                    self.emit(err(
                        "E0118",
                        "the derivative of a label needs an explicit connexion `label l = h(x, t)`",
                        span,
                        "here",
                    ));
                    return None;
                };
                self.time_derivative(h, span)?
            } else {
                self.emit(err(
                    "E0107",
                    "a derivative of an expression that depends on a control or static variable",
                    span,
                    "not differentiable in time",
                ).with_help("only states, labels and time have time derivatives"));
                return None;
            };
            terms.push(self.g.mul(d, rate));
        }
        Some(if terms.is_empty() {
            self.g.constant(0.0)
        } else {
            self.g.sum(&terms)
        })
    }

    fn lower_sum(
        &mut self,
        bindings: &[ast::Binding],
        body: &Expr,
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        let Some((b, rest)) = bindings.split_first() else {
            return self.try_expr(body, ctx, kb);
        };
        let lo = self.size_expr(&b.lo)?;
        let hi = self.size_expr(&b.hi)?;
        if lo.size.is_none() && hi.size.is_none() {
            if hi.offset - lo.offset >= MAX_UNROLL {
                self.emit(err(
                    "E0118",
                    format!("a literal range longer than {MAX_UNROLL}"),
                    b.span,
                    "too long",
                ));
                return None;
            }
            let mut acc: Option<Val> = None;
            for v in lo.offset..=hi.offset {
                self.scopes.push((b.var.name.clone(), Bound::Value(v)));
                let term = if rest.is_empty() {
                    self.try_expr(body, ctx, kb)
                } else {
                    self.lower_sum(rest, body, e, ctx, kb)
                };
                self.scopes.pop();
                let term = term?;
                acc = Some(match acc {
                    None => term,
                    Some(a) => self.binop(BinOp::Add, a, term, e.span)?,
                });
            }
            return Some(acc.unwrap_or(Val::S(self.g.constant(0.0))));
        }
        if ctx != Ctx::End {
            let w = match ctx {
                Ctx::Point { what, .. } | Ctx::Const { what } => what,
                Ctx::End => "",
            };
            self.emit(
                err(
                    "E0118",
                    format!("a sum over a data-sized range is not supported in {w} yet"),
                    e.span,
                    "data-sized sum",
                )
                .with_help("sums over data are supported in the objective and `subject to`"),
            );
            return None;
        }
        let id = self.new_loop(b, lo, hi);
        let enclosing = self.open_loops.clone();
        self.scopes.push((b.var.name.clone(), Bound::Loop(id)));
        self.open_loops.push(id);
        let mut inner = KB::default();
        let v = if rest.is_empty() {
            self.try_expr(body, ctx, &mut inner)
        } else {
            self.lower_sum(rest, body, e, ctx, &mut inner)
        };
        self.open_loops.pop();
        self.scopes.pop();
        let x = self.scalar(v?, body, "the body of a sum");
        let rid = self.reductions.len();
        self.reductions.push(Reduction {
            over: id,
            body: EndKernel {
                expr: x,
                vars: inner.vars,
                params: inner.params,
            },
            loops: enclosing,
            span: e.span,
        });
        Some(Val::S(kb.var(&mut self.g, EndVar::Sum(rid))))
    }

    fn lower_index(
        &mut self,
        base: &Expr,
        indices: &[Expr],
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        // flatten a[i][j] into a[i, j]
        let mut idx: Vec<&Expr> = indices.iter().collect();
        let mut b = base;
        while let ExprKind::Index {
            base: bb,
            indices: ii,
        } = &b.kind
        {
            let mut v: Vec<&Expr> = ii.iter().collect();
            v.extend(idx);
            idx = v;
            b = bb;
        }
        let Some(name) = b.as_name() else {
            let v = self.try_expr(b, ctx, kb)?;
            return self.index_vector(v, &idx, "this expression", e);
        };
        if self.lookup_scope(name).is_none()
            && !self.syms.contains_key(name)
            && FUNCTIONALS.contains(&name)
        {
            return self.lower_functional(name, &idx, &[], e, ctx, kb);
        }
        if let Some((Sym::Data(id), _)) = self.syms.get(name).cloned() {
            if self.lookup_scope(name).is_none() {
                return self.data_value(id, &idx, e, kb);
            }
        }
        if let Some((Sym::Set(_), _)) = self.syms.get(name) {
            self.emit(
                err(
                    "E0119",
                    format!("`{name}[..]` is a set, not a number"),
                    e.span,
                    "a set",
                )
                .with_help(format!("use a functional such as `T[{name}[..]]`")),
            );
            return None;
        }
        let v = self.try_expr(b, ctx, kb)?;
        self.index_vector(v, &idx, name, e)
    }

    fn index_vector(&mut self, v: Val, idx: &[&Expr], name: &str, e: &Expr) -> Option<Val> {
        let comps = match v {
            Val::S(_) => {
                self.emit(err(
                    "E0103",
                    format!("`{name}` is a scalar and cannot be indexed"),
                    e.span,
                    "index of a scalar",
                ));
                return None;
            }
            Val::V(c) => c,
        };
        if idx.len() != 1 {
            self.emit(err(
                "E0103",
                format!("`{name}` is a vector: one index, got {}", idx.len()),
                e.span,
                "wrong number of indices",
            ));
            return None;
        }
        let k = self.literal_component(idx[0], name, comps.len())?;
        Some(Val::S(comps[k]))
    }

    /// `T[C[i]]`, `R[C[i]](rate)`, `S[C[i]](score[, rate, threshold])`.
    fn lower_functional(
        &mut self,
        f: &str,
        idx: &[&Expr],
        args: &[Expr],
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        if !self.functional_allowed(ctx, f, e.span) {
            return None;
        }
        let [target] = idx else {
            self.emit(err(
                "E0103",
                format!("`{f}` takes one set: `{f}[C[i]]`"),
                e.span,
                "wrong number of indices",
            ));
            return None;
        };
        let (sname, sidx): (&str, Vec<Expr>) = match &target.kind {
            ExprKind::Index { base, indices } if base.as_name().is_some() => {
                (base.as_name().unwrap_or_default(), indices.clone())
            }
            ExprKind::Name(n) => (n.as_str(), Vec::new()),
            _ => {
                self.emit(err(
                    "E0119",
                    format!("`{f}[..]` takes a city: `{f}[C[i]]`"),
                    target.span,
                    "not a city",
                ));
                return None;
            }
        };
        let sid = match self.syms.get(sname).cloned() {
            Some((Sym::Set(s), _)) => s,
            Some((sym, _)) => {
                self.emit(err(
                    "E0119",
                    format!("`{sname}` is a {}, not a set", sym_kind(&sym)),
                    target.span,
                    "not a set",
                ));
                return None;
            }
            None => {
                self.unknown_name(sname, target.span);
                return None;
            }
        };
        if self.sets[sid].role == Role::Forbid {
            // the solver has no functional of a forbidden set (it is kept
            // out of entirely: `T[F[k]]` would be 0 at every feasible point)
            let s = &self.sets[sid];
            let decl = self.set_spans.get(sid).copied().unwrap_or(s.span);
            let written = match sidx.len() {
                0 => s.name.clone(),
                _ => format!("{}[..]", s.name),
            };
            self.emit(
                err(
                    "E0124",
                    format!("`{f}[{written}]`: functionals are not supported on a forbidden set"),
                    target.span,
                    "declared with `forbid`",
                )
                .with_secondary(decl, "declared here")
                .with_note("a `forbid` set is never entered, so it has no time on task, degree, visit, return or score")
                .with_help(format!(
                    "to measure visits, declare it as a city: `city {} = ...`; to keep out of it, drop `{f}[..]`",
                    s.name
                )),
            );
            return None;
        }
        let member = self.member_term(sid, &sidx, target.span)?;
        let want: &[usize] = match f {
            "R" => &[1],
            "S" => &[1, 3],
            _ => &[0],
        };
        if !want.contains(&args.len()) {
            let w = want
                .iter()
                .map(|a| a.to_string())
                .collect::<Vec<_>>()
                .join(" or ");
            self.emit(
                err(
                    "E0105",
                    format!(
                        "`{f}[..]` takes {w} argument{}, got {}",
                        if want == [1] { "" } else { "s" },
                        args.len()
                    ),
                    e.span,
                    "wrong number of arguments",
                )
                .with_help(match f {
                    "R" => "the return functional takes a rate: `R[C[i]](rate)`",
                    "S" => "the score takes `S[C[i]](sigma[i])` or `S[C[i]](sigma[i], rate, r[i])`",
                    _ => "write it without arguments, e.g. `T[C[i]]`",
                }),
            );
            return None;
        }
        let point = |this: &mut Self, a: &Expr, what: &'static str| -> Option<Kernel> {
            let mut pk = KB::default();
            let v = this.try_expr(
                a,
                Ctx::Point {
                    what,
                    smooth: false,
                },
                &mut pk,
            )?;
            let x = this.scalar(v, a, what);
            Some(Kernel {
                expr: x,
                params: pk.params,
            })
        };
        let constant = |this: &mut Self, a: &Expr, what: &'static str| -> Option<Kernel> {
            let mut pk = KB::default();
            let v = this.try_expr(a, Ctx::Const { what }, &mut pk)?;
            let x = this.scalar(v, a, what);
            Some(Kernel {
                expr: x,
                params: pk.params,
            })
        };
        let kind = match f {
            "T" => FunctionalKind::TimeOnTask,
            "D" => FunctionalKind::Degree,
            "W" => FunctionalKind::Walk,
            "R" => FunctionalKind::Return {
                rate: point(self, &args[0], "a return rate")?,
            },
            _ => {
                let score = constant(self, &args[0], "a score")?;
                if args.len() == 3 {
                    // the second argument is `R[C[i]](rate)` (of the same city) or a rate
                    let rate_expr = match &args[1].kind {
                        ExprKind::Call {
                            callee,
                            args: rargs,
                        } if rargs.len() == 1 => match &callee.kind {
                            ExprKind::Index { base, indices }
                                if base.as_name() == Some("R") && !self.syms.contains_key("R") =>
                            {
                                let same =
                                    indices.len() == 1 && self.same_member(&indices[0], target);
                                if !same {
                                    self.emit(err("E0119", "the return in `S[..](score, R[..](rate), threshold)` must be of the same city", args[1].span, "another city"));
                                    return None;
                                }
                                &rargs[0]
                            }
                            _ => &args[1],
                        },
                        _ => &args[1],
                    };
                    let rate = point(self, rate_expr, "a return rate")?;
                    let th = constant(self, &args[2], "a return threshold")?;
                    FunctionalKind::Score {
                        score,
                        rate: Some(rate),
                        threshold: Some(th),
                    }
                } else {
                    FunctionalKind::Score {
                        score,
                        rate: None,
                        threshold: None,
                    }
                }
            }
        };
        let loops = self.open_loops.clone();
        let key = (sid, member, loops.clone());
        let existing = self.functional_index.get(&key).and_then(|ks| {
            ks.iter()
                .copied()
                .find(|&k| self.functionals[k].kind == kind)
        });
        let id = match existing {
            Some(k) => k,
            None => {
                self.functional_index
                    .entry(key)
                    .or_default()
                    .push(self.functionals.len());
                self.functionals.push(Functional {
                    kind,
                    set: sid,
                    member,
                    loops,
                    span: e.span,
                });
                self.functionals.len() - 1
            }
        };
        Some(Val::S(kb.var(&mut self.g, EndVar::Functional(id))))
    }

    fn lower_call(
        &mut self,
        callee: &Expr,
        args: &[Expr],
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        // R[C[i]](rate), S[C[i]](...)
        if let ExprKind::Index { base, indices } = &callee.kind {
            if let Some(f) = base.as_name() {
                if FUNCTIONALS.contains(&f)
                    && !self.syms.contains_key(f)
                    && self.lookup_scope(f).is_none()
                {
                    let idx: Vec<&Expr> = indices.iter().collect();
                    return self.lower_functional(f, &idx, args, e, ctx, kb);
                }
            }
        }
        // p[3](tf): a component at an end
        if let (ExprKind::Index { base, indices }, [arg]) = (&callee.kind, args) {
            if let (Some(n), Some(at)) = (base.as_name(), arg.as_name()) {
                if matches!(self.syms.get(n), Some((Sym::Var { .. } | Sym::Label, _))) {
                    let v = self.value_at(n, at, arg, e, ctx, kb)?;
                    let idx: Vec<&Expr> = indices.iter().collect();
                    return self.index_vector(v, &idx, n, e);
                }
            }
        }
        let Some(name) = callee.as_name() else {
            self.emit(err(
                "E0119",
                "only functions and definitions can be called",
                callee.span,
                "not a function",
            ));
            return None;
        };
        // v(t0), v(tf), v(t)
        if args.len() == 1 {
            if let Some(at) = args[0].as_name() {
                let known = self.syms.get(name).cloned();
                if let Some((Sym::Var { .. } | Sym::Label, _)) = known {
                    return self.value_at(name, at, &args[0], e, ctx, kb);
                }
            }
        }
        if let Some((Sym::Let(k), _)) = self.syms.get(name).cloned() {
            let mut vals = Vec::new();
            for a in args {
                vals.push(self.try_expr(a, ctx, kb)?);
            }
            return self.expand_let(k, &vals, args, e, ctx, kb);
        }
        if let Some((sym, _)) = self.syms.get(name).cloned() {
            self.emit(err(
                "E0119",
                format!("`{name}` is a {} and cannot be called", sym_kind(&sym)),
                callee.span,
                "not a function",
            ));
            return None;
        }
        if DISTS.contains(&name) {
            return self.lower_dist(name, args, e, ctx, kb);
        }
        let smooth = matches!(ctx, Ctx::Point { smooth: true, .. });
        if NORMS.contains(&name) {
            if smooth {
                self.non_smooth(e.span, name, Some("sqrt(x^2 + y^2 + eps^2)"));
            }
            let mut comps = Vec::new();
            for a in args {
                comps.extend(self.try_expr(a, ctx, kb)?.comps());
            }
            if comps.is_empty() {
                self.emit(err(
                    "E0105",
                    format!("`{name}` needs at least one argument"),
                    e.span,
                    "no arguments",
                ));
                return None;
            }
            let g = &mut self.g;
            return Some(Val::S(match name {
                "norm1" => {
                    let a: Vec<ExprId> = comps.iter().map(|&c| g.abs(c)).collect();
                    g.sum(&a)
                }
                "norminf" => {
                    let mut acc = g.abs(comps[0]);
                    for &c in &comps[1..] {
                        let a = g.abs(c);
                        acc = g.max(acc, a);
                    }
                    acc
                }
                _ => g.norm2(&comps),
            }));
        }
        let Some(op) = Op::function_by_name(name) else {
            if SHAPES.contains(&name) {
                self.emit(
                    err(
                        "E0119",
                        format!("`{name}(...)` is a set, not a number"),
                        e.span,
                        "a set",
                    )
                    .with_help("sets are used in `city`, `forbid` and `in` conditions"),
                );
                return None;
            }
            if FUNCTIONALS.contains(&name) {
                self.emit(err(
                    "E0103",
                    format!("the functional `{name}` is indexed by a set: `{name}[C[i]]`"),
                    e.span,
                    "written as a call",
                ));
                return None;
            }
            self.unknown_name(name, callee.span);
            return None;
        };
        if smooth && !op.is_smooth() {
            self.non_smooth(e.span, name, op.smooth_substitute());
        }
        let variadic = matches!(op, Op::Min | Op::Max) && args.len() >= 2;
        if args.len() != op.arity() && !variadic {
            self.emit(err(
                "E0105",
                format!(
                    "`{name}` takes {} argument{}, got {}",
                    op.arity(),
                    if op.arity() == 1 { "" } else { "s" },
                    args.len()
                ),
                e.span,
                "wrong number of arguments",
            ));
            return None;
        }
        let mut xs = Vec::new();
        for a in args {
            let v = self.try_expr(a, ctx, kb)?;
            xs.push(self.scalar(v, a, &format!("the argument of `{name}`")));
        }
        let mut acc = xs[0];
        if op.arity() == 1 {
            return self.g.apply(op, &[acc]).ok().map(Val::S);
        }
        for &x in &xs[1..] {
            acc = self.g.apply(op, &[acc, x]).ok()?;
        }
        Some(Val::S(acc))
    }

    fn value_at(
        &mut self,
        name: &str,
        at: &str,
        arg: &Expr,
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        let end = match at {
            "t0" => Some(End::Start),
            "tf" => Some(End::Final),
            a if a == self.time_var => None,
            _ => {
                self.emit(err(
                    "E0119",
                    format!("`{name}(..)` is a value at `t0` or `tf`"),
                    arg.span,
                    "not `t0`/`tf`",
                ));
                return None;
            }
        };
        let Some(end) = end else {
            // v(t) is v
            return self.lower_name(name, e, ctx, kb);
        };
        if ctx != Ctx::End {
            let w = match ctx {
                Ctx::Point { what, .. } | Ctx::Const { what } => what,
                Ctx::End => "",
            };
            self.emit(
                err(
                    "E0108",
                    format!("`{name}({at})` is an endpoint value and cannot be used in {w}"),
                    e.span,
                    "endpoint value",
                )
                .with_help("endpoint values belong in `subject to` and the objective"),
            );
            return None;
        }
        match self.syms.get(name).cloned() {
            Some((
                Sym::Var {
                    kind: ast::VarKind::State,
                    first,
                    len,
                },
                _,
            )) => {
                let ids: Vec<ExprId> = (first..first + len.max(1))
                    .map(|k| kb.var(&mut self.g, EndVar::State { at: end, index: k }))
                    .collect();
                Some(if len == 0 {
                    Val::S(ids[0])
                } else {
                    Val::V(ids)
                })
            }
            Some((Sym::Label, _)) => {
                let ids: Vec<ExprId> = (0..self.label_dim)
                    .map(|k| kb.var(&mut self.g, EndVar::Label { at: end, index: k }))
                    .collect();
                Some(Val::V(ids))
            }
            Some((
                Sym::Var {
                    kind: ast::VarKind::Static,
                    ..
                },
                _,
            )) => self.lower_name(name, e, ctx, kb),
            _ => {
                self.emit(err(
                    "E0118",
                    format!("`{name}({at})`: only states and the label have endpoint values"),
                    e.span,
                    "here",
                ));
                None
            }
        }
    }

    /// `dist(v)` = `∫ ‖v'‖₂ dt` (`dist1`, `distinf` for the other norms).
    fn lower_dist(
        &mut self,
        name: &str,
        args: &[Expr],
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        if !self.functional_allowed(ctx, name, e.span) {
            return None;
        }
        if args.len() != 1 {
            self.emit(err(
                "E0105",
                format!(
                    "`{name}` takes 1 argument (the curve, e.g. the label), got {}",
                    args.len()
                ),
                e.span,
                "wrong number of arguments",
            ));
            return None;
        }
        let mut pk = KB::default();
        let pctx = Ctx::Point {
            what: "a distance",
            smooth: false,
        };
        let v = self.try_expr(&args[0], pctx, &mut pk)?;
        let mut rates = Vec::new();
        for c in v.comps() {
            rates.push(self.time_derivative(c, args[0].span)?);
        }
        let norm = match name {
            "dist1" => 1.0,
            "distinf" => f64::INFINITY,
            _ => 2.0,
        };
        let g = &mut self.g;
        let integrand = if norm == 1.0 {
            let a: Vec<ExprId> = rates.iter().map(|&r| g.abs(r)).collect();
            g.sum(&a)
        } else if norm == 2.0 {
            g.norm2(&rates)
        } else {
            let mut acc = g.abs(rates[0]);
            for &r in &rates[1..] {
                let a = g.abs(r);
                acc = g.max(acc, a);
            }
            acc
        };
        let id = self.integrals.len();
        self.integrals.push(Integral {
            kind: IntegralKind::Distance { norm },
            integrand: Kernel {
                expr: integrand,
                params: pk.params,
            },
            loops: self.open_loops.clone(),
            span: e.span,
        });
        Some(Val::S(kb.var(&mut self.g, EndVar::Integral(id))))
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

/// Rebuilds the expression `root` with leaves replaced by `leaf(id, node)`
/// where it returns `Some`. Iterative over the reachable nodes.
pub fn rebuild(
    g: &mut Graph,
    root: ExprId,
    leaf: impl Fn(ExprId, &Node) -> Option<ExprId>,
) -> ExprId {
    let order = crate::sub::reachable(g, &[root]);
    let mut map: HashMap<ExprId, ExprId, crate::sub::FxBuild> =
        HashMap::with_capacity_and_hasher(order.len(), Default::default());
    for id in order {
        let node = *g.node(id);
        let new = match node {
            Node::Const(_) | Node::Var(_) | Node::Param(_) => leaf(id, &node).unwrap_or(id),
            Node::Unary(op, a) => {
                let a2 = map.get(&a).copied().unwrap_or(a);
                g.apply(op, &[a2]).unwrap_or(id)
            }
            Node::Binary(op, a, b) => {
                let a2 = map.get(&a).copied().unwrap_or(a);
                let b2 = map.get(&b).copied().unwrap_or(b);
                g.apply(op, &[a2, b2]).unwrap_or(id)
            }
        };
        map.insert(id, new);
    }
    map.get(&root).copied().unwrap_or(root)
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

/// Every expression a shape holds.
pub fn shape_exprs(s: &SetShape) -> Vec<ExprId> {
    match s {
        SetShape::Ball { center, radius } => center.iter().copied().chain([*radius]).collect(),
        SetShape::Ellipse {
            center,
            axes,
            angle,
        } => center.iter().chain(axes).copied().chain(*angle).collect(),
        SetShape::Box { lo, hi } => lo.iter().chain(hi).copied().collect(),
        SetShape::Polygon { vertices } => vertices.iter().flat_map(|v| v.iter().copied()).collect(),
        SetShape::HalfSpace { normal, offset } => normal.iter().copied().chain([*offset]).collect(),
        SetShape::Implicit(gs) => gs.clone(),
        SetShape::Union(a, b) | SetShape::Intersect(a, b) | SetShape::Minus(a, b) => {
            let mut v = shape_exprs(a);
            v.extend(shape_exprs(b));
            v
        }
        SetShape::Ref { .. } | SetShape::PolygonTable { .. } => Vec::new(),
    }
}

/// Whether a shape is bounded (implicit sets and references are taken to
/// be: their own checks judge them).
fn bounded(s: &SetShape) -> bool {
    match s {
        SetShape::HalfSpace { .. } => false,
        SetShape::Union(a, b) => bounded(a) && bounded(b),
        SetShape::Intersect(a, b) => bounded(a) || bounded(b),
        SetShape::Minus(a, _) => bounded(a),
        _ => true,
    }
}
