//! The intermediate representation: a checked model, generic over its data.
//!
//! Produced by [`crate::lower::lower`]; consumed by the code generator and the
//! tape backend. All expressions live in one hash-consed [`tgx_sym::Graph`]
//! ([`Model::graph`]); the IR refers to them by [`ExprId`].
//!
//! # Kernels, slots and params
//!
//! A **pointwise** expression (dynamics, path constraints, labels, set
//! functions, integrands, rates) is a [`Kernel`]: one `ExprId` whose `Var`
//! slots follow the fixed point layout of [`Layout`]
//!
//! ```text
//! Var slot:  [ x (nx) | u (nu) | p (np) | t | l (nl) ]
//! ```
//!
//! — the runtime's phase point `v = [x, u, p, t]` with the label appended —
//! and whose `Param(k)` slots are filled, for one instance of the kernel, by
//! `kernel.params[k]` ([`ParamRef`]): a data entry such as `center[i][1]`, a
//! loop variable's value, or a size.
//!
//! An **endpoint** expression (objective, functional constraints, boundary
//! conditions) is an [`EndKernel`]: its `Var(k)` slot holds the value of
//! `vars[k]` ([`EndVar`]: `t0`, `tf`, `x(t0)`, a functional instance, an
//! integral, a sum over a family…), its `Param` slots are as above.
//!
//! # Loops, not unrolled families
//!
//! Data-sized families (cities, obstacles, `for i in 1..N`, `sum(i in 1..N,
//! …)`) are kept as loops: each has a [`Loop`] (a named variable running over
//! `lo..=hi`, bounds being [`SizeExpr`]s such as `1` or `N` or `N - 1`), and
//! the things inside refer to the loop's current value through
//! [`IndexTerm`]s. Nested constructs see the values of all enclosing loops.
//! Loops over literal ranges are unrolled by the front end (they are code,
//! not data).
//!
//! Index conventions: a loop variable takes the *source* values (`1..N`
//! runs over 1, …, N). An [`IndexTerm`] inside a [`ParamRef::Data`] evaluates
//! to a **zero-based** position in the data array (the front end folds the
//! language's 1-based indexing into the offset); a [`IndexTerm`] naming a set
//! member ([`Functional::member`], [`EndVar::SetPhi`]) evaluates to the
//! member's source index value, i.e. a value of the family's loop.
//!
//! # Sets
//!
//! Every city and forbidden set has a function `phi(coords, t; params)`,
//! inside iff `phi <= 0`, normalised so that values are comparable across
//! sizes: `|p - c|² / r² - 1` for a disk, `Σ ((R(p - c))_k / a_k)² - 1` for an
//! ellipse, `max_k |p_k - m_k| / h_k - 1` for a box, `(a·p - b)/|a|` for a
//! half-space; `min` / `max` / `max(φ1, -φ2)` for union / intersection /
//! difference. [`SetFamily::phi`] is already expressed over the point layout
//! (the `on` coordinates substituted), [`SetFamily::shape`] keeps the
//! geometry for checks and plots.

use crate::span::Span;
use std::fmt::Write as _;
pub use tgx_sym::{ExprId, Graph};

/// Index of a data declaration in [`Model::data`].
pub type DataId = usize;
/// Index of a size in [`Model::sizes`].
pub type SizeId = usize;
/// Index of a loop in [`Model::loops`].
pub type LoopId = usize;
/// Index of a set family in [`Model::sets`].
pub type SetId = usize;
/// Index of a functional in [`Model::functionals`].
pub type FunctionalId = usize;
/// Index of an integral in [`Model::integrals`].
pub type IntegralId = usize;
/// Index of a reduction in [`Model::reductions`].
pub type ReductionId = usize;

/// The checked model.
#[derive(Clone, Debug)]
pub struct Model {
    pub name: String,
    /// All expressions.
    pub graph: Graph,
    pub layout: Layout,
    pub time: Time,
    pub states: Vec<Variable>,
    pub controls: Vec<Variable>,
    pub statics: Vec<Variable>,
    pub sizes: Vec<Size>,
    pub data: Vec<DataDecl>,
    pub loops: Vec<Loop>,
    pub label: Label,
    /// `f`, one per state in state order: `x' = f(x, u, p, t, l)` (labels
    /// appear only when the model writes them; with an explicit connexion the
    /// codegen substitutes `l = h`).
    pub dynamics: Vec<Kernel>,
    pub path: Vec<PathConstraint>,
    pub sets: Vec<SetFamily>,
    pub functionals: Vec<Functional>,
    pub integrals: Vec<Integral>,
    pub reductions: Vec<Reduction>,
    /// Functional constraints and boundary conditions.
    pub constraints: Vec<EndConstraint>,
    pub objective: Objective,
}

/// Positions of the pointwise Var slots.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    pub nx: usize,
    pub nu: usize,
    pub np: usize,
    pub nl: usize,
}

impl Layout {
    pub fn state(&self, k: usize) -> u32 {
        k as u32
    }
    pub fn control(&self, k: usize) -> u32 {
        (self.nx + k) as u32
    }
    pub fn static_var(&self, k: usize) -> u32 {
        (self.nx + self.nu + k) as u32
    }
    pub fn time(&self) -> u32 {
        (self.nx + self.nu + self.np) as u32
    }
    pub fn label(&self, k: usize) -> u32 {
        (self.nx + self.nu + self.np + 1 + k) as u32
    }
    /// `nx + nu + np + 1`: the runtime's `nv`.
    pub fn nv(&self) -> usize {
        self.nx + self.nu + self.np + 1
    }
    /// `nv + nl`: every pointwise slot.
    pub fn n_slots(&self) -> usize {
        self.nv() + self.nl
    }
    /// Human-readable name of a pointwise slot, given the model's names.
    pub fn slot_name(&self, m: &Model, slot: u32) -> String {
        let s = slot as usize;
        if s < self.nx {
            m.states[s].name.clone()
        } else if s < self.nx + self.nu {
            m.controls[s - self.nx].name.clone()
        } else if s < self.nx + self.nu + self.np {
            m.statics[s - self.nx - self.nu].name.clone()
        } else if s == self.nv() - 1 {
            m.time.var.clone()
        } else if s < self.n_slots() {
            format!("{}[{}]", m.label.name, s - self.nv() + 1)
        } else {
            format!("v{s}")
        }
    }
}

/// The time interval `[t0, tf]`.
#[derive(Clone, Debug)]
pub struct Time {
    /// The independent variable's name (usually `t`).
    pub var: String,
    pub t0: TimeEnd,
    pub tf: TimeEnd,
}

/// One end of the time interval.
#[derive(Clone, Debug)]
pub enum TimeEnd {
    /// A fixed value (a param-only kernel: literals and data).
    Fixed(Kernel),
    /// Chosen by the optimizer, within bounds (param-only kernels; `None` =
    /// unbounded on that side).
    Free {
        lo: Option<Kernel>,
        hi: Option<Kernel>,
    },
}

/// A scalar state, control or static variable (vector declarations are
/// expanded: `state p[2]` gives `p[1]`, `p[2]`).
#[derive(Clone, Debug)]
pub struct Variable {
    pub name: String,
    /// Param-only kernels; `None` = unbounded.
    pub lo: Option<Kernel>,
    pub hi: Option<Kernel>,
    pub span: Span,
}

/// A size: the extent of data arrays (`N` in `center[N][2]`).
#[derive(Clone, Debug)]
pub struct Size {
    pub name: String,
    pub span: Span,
}

/// One extent of a data shape.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Extent {
    Fixed(usize),
    Size(SizeId),
}

/// A data declaration.
#[derive(Clone, Debug)]
pub struct DataDecl {
    pub name: String,
    pub shape: Vec<Extent>,
    /// The inline default, if the model has one.
    pub default: Option<crate::data::DataValue>,
    pub span: Span,
}

/// `lo..=hi` over source index values, each bound `size + offset`.
#[derive(Clone, Debug)]
pub struct Loop {
    /// The variable's name as written (`i`).
    pub name: String,
    pub lo: SizeExpr,
    pub hi: SizeExpr,
    pub span: Span,
}

/// `offset` or `size + offset`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SizeExpr {
    pub size: Option<SizeId>,
    pub offset: i64,
}

/// `loop value + size + offset` (each part optional): an index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct IndexTerm {
    pub var: Option<LoopId>,
    pub size: Option<SizeId>,
    pub offset: i64,
}

impl IndexTerm {
    pub fn constant(offset: i64) -> IndexTerm {
        IndexTerm {
            var: None,
            size: None,
            offset,
        }
    }
}

/// What fills a `Param` slot of a kernel for one instance.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum ParamRef {
    /// A data entry; indices are zero-based positions.
    Data { data: DataId, index: Vec<IndexTerm> },
    /// Like `Data`, but the index along dimension `wrap_dim` is taken modulo
    /// that dimension's extent (the next vertex of a closed polygon).
    DataWrapped {
        data: DataId,
        index: Vec<IndexTerm>,
        wrap_dim: usize,
    },
    /// The current value of a loop variable (as a number).
    LoopValue(LoopId),
    /// The value of a size.
    Size(SizeId),
}

/// A pointwise expression over the [`Layout`] slots.
#[derive(Clone, Debug, PartialEq)]
pub struct Kernel {
    pub expr: ExprId,
    pub params: Vec<ParamRef>,
}

/// What fills a `Var` slot of an endpoint kernel.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum EndVar {
    T0,
    Tf,
    Static(usize),
    /// A state at an end.
    State {
        at: End,
        index: usize,
    },
    /// A label component at an end.
    Label {
        at: End,
        index: usize,
    },
    /// The value of a functional instance (in the enclosing loops).
    Functional(FunctionalId),
    Integral(IntegralId),
    /// The value of a sum.
    Sum(ReductionId),
    /// `phi` of a set member at an end (for `l(t0) in C[0]`).
    SetPhi {
        set: SetId,
        member: IndexTerm,
        at: End,
    },
}

/// `t0` or `tf`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum End {
    Start,
    Final,
}

/// An endpoint expression.
#[derive(Clone, Debug, PartialEq)]
pub struct EndKernel {
    pub expr: ExprId,
    pub vars: Vec<EndVar>,
    pub params: Vec<ParamRef>,
}

/// `lo <= g <= hi` for all t, for every instance of `loops`.
#[derive(Clone, Debug)]
pub struct PathConstraint {
    pub loops: Vec<LoopId>,
    pub g: Kernel,
    /// `-inf` / `+inf` when one-sided; equal for an equality.
    pub lo: f64,
    pub hi: f64,
    pub span: Span,
}

/// City or forbidden set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    City,
    Forbid,
    /// An anonymous set written in a membership condition
    /// (`l(tf) in disk(depot, 0.1)`).
    Region,
}

/// A set, or a family of sets over a loop.
#[derive(Clone, Debug)]
pub struct SetFamily {
    pub name: String,
    pub role: Role,
    /// The member loop (`i in 1..N`); `None` for a single set.
    pub index: Option<LoopId>,
    /// The `on` coordinates over the point layout (default: the label).
    pub coords: Vec<ExprId>,
    pub shape: SetShape,
    /// Inside iff `phi <= 0`; over the point layout (coordinates substituted)
    /// and `params`.
    pub phi: ExprId,
    /// When `Some(k)`, the set function is `max over loop k of phi` (a
    /// polygon with a data-sized vertex table); `phi`'s params may use `k`.
    pub phi_max_over: Option<LoopId>,
    /// Time window `[ta, tb]` (param-only expressions).
    pub window: Option<(ExprId, ExprId)>,
    /// Fills the Param slots of `phi`, `shape`'s expressions and `window`.
    pub params: Vec<ParamRef>,
    /// Whether the shape's parameters depend on `t`.
    pub moving: bool,
    pub span: Span,
}

/// The geometry of a set; expressions are over `t` (Var slot
/// [`Layout::time`]) and the family's params.
#[derive(Clone, Debug)]
pub enum SetShape {
    Ball {
        center: Vec<ExprId>,
        radius: ExprId,
    },
    Ellipse {
        center: Vec<ExprId>,
        axes: Vec<ExprId>,
        /// Rotation (radians), 2-D only; `None` = axis-aligned.
        angle: Option<ExprId>,
    },
    Box {
        lo: Vec<ExprId>,
        hi: Vec<ExprId>,
    },
    /// Convex polygon, vertices counter-clockwise.
    Polygon {
        vertices: Vec<[ExprId; 2]>,
    },
    /// Convex polygon whose vertices are a data-sized table:
    /// `data[prefix..][k][1..2]` for `k` over `vertex` (a loop `1..V`).
    /// The family's `phi` is then the signed distance to edge `k` and
    /// [`SetFamily::phi_max_over`] is `Some(vertex)`.
    PolygonTable {
        data: DataId,
        prefix: Vec<IndexTerm>,
        vertex: LoopId,
    },
    HalfSpace {
        normal: Vec<ExprId>,
        offset: ExprId,
    },
    /// `{ g_k <= 0 for all k }` (each `g` over the point layout).
    Implicit(Vec<ExprId>),
    Union(Box<SetShape>, Box<SetShape>),
    Intersect(Box<SetShape>, Box<SetShape>),
    Minus(Box<SetShape>, Box<SetShape>),
    /// A member of a declared set family.
    Ref {
        set: SetId,
        member: IndexTerm,
    },
}

impl SetShape {
    /// Every expression the shape holds (none for a reference or a table
    /// polygon, whose expressions live elsewhere).
    pub fn exprs(&self) -> Vec<ExprId> {
        match self {
            SetShape::Ball { center, radius } => center.iter().copied().chain([*radius]).collect(),
            SetShape::Ellipse {
                center,
                axes,
                angle,
            } => center.iter().chain(axes).copied().chain(*angle).collect(),
            SetShape::Box { lo, hi } => lo.iter().chain(hi).copied().collect(),
            SetShape::Polygon { vertices } => {
                vertices.iter().flat_map(|v| v.iter().copied()).collect()
            }
            SetShape::HalfSpace { normal, offset } => {
                normal.iter().copied().chain([*offset]).collect()
            }
            SetShape::Implicit(gs) => gs.clone(),
            SetShape::Union(a, b) | SetShape::Intersect(a, b) | SetShape::Minus(a, b) => {
                let mut v = a.exprs();
                v.extend(b.exprs());
                v
            }
            SetShape::Ref { .. } | SetShape::PolygonTable { .. } => Vec::new(),
        }
    }
}

/// Kind of a vertex functional.
#[derive(Clone, Debug, PartialEq)]
pub enum FunctionalKind {
    /// `T`: time spent inside.
    TimeOnTask,
    /// `D`: number of boundary crossings.
    Degree,
    /// `W`: 1 if visited (T > 0), else 0.
    Walk,
    /// `R(rate)`: `∫ rate · I dt`.
    Return { rate: Kernel },
    /// `S(score)`: `score · W`, or with `(score, rate, threshold)`:
    /// `score` if `R(rate) >= threshold` else 0. `score` and `threshold` are
    /// param-only kernels.
    Score {
        score: Kernel,
        rate: Option<Kernel>,
        threshold: Option<Kernel>,
    },
}

impl FunctionalKind {
    pub fn letter(&self) -> &'static str {
        match self {
            FunctionalKind::TimeOnTask => "T",
            FunctionalKind::Degree => "D",
            FunctionalKind::Walk => "W",
            FunctionalKind::Return { .. } => "R",
            FunctionalKind::Score { .. } => "S",
        }
    }
}

/// A vertex functional of a set member, instantiated over `loops`.
#[derive(Clone, Debug)]
pub struct Functional {
    pub kind: FunctionalKind,
    pub set: SetId,
    /// Which member: a value of the family's loop (source index).
    pub member: IndexTerm,
    /// Enclosing loops whose values `member` and the kernels may use.
    pub loops: Vec<LoopId>,
    pub span: Span,
}

/// Kind of an integral.
#[derive(Clone, Debug, PartialEq)]
pub enum IntegralKind {
    /// `∫ integrand dt`.
    Plain,
    /// `J_dist = ∫ ‖l'‖_norm dt`; `integrand` is `‖dl/dt‖` computed from the
    /// explicit connexion (norm 1, 2 or `f64::INFINITY`).
    Distance { norm: f64 },
}

/// `∫_{t0}^{tf} integrand dt`, instantiated over `loops`.
#[derive(Clone, Debug)]
pub struct Integral {
    pub kind: IntegralKind,
    pub integrand: Kernel,
    pub loops: Vec<LoopId>,
    pub span: Span,
}

/// `Σ_{loop} body`, inside the enclosing loops.
#[derive(Clone, Debug)]
pub struct Reduction {
    pub over: LoopId,
    pub body: EndKernel,
    /// Enclosing loops (outermost first), not including `over`.
    pub loops: Vec<LoopId>,
    pub span: Span,
}

/// Where an endpoint constraint came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConstraintKind {
    /// Involves functionals or integrals.
    Functional,
    /// Only end times, end states and labels, statics.
    Boundary,
    /// `l(t0) in C[0]`.
    Membership,
}

/// `lo <= g <= hi` for every instance of `loops`.
#[derive(Clone, Debug)]
pub struct EndConstraint {
    pub kind: ConstraintKind,
    pub loops: Vec<LoopId>,
    pub g: EndKernel,
    pub lo: f64,
    pub hi: f64,
    pub span: Span,
}

/// `minimize` or `maximize`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sense {
    Minimize,
    Maximize,
}

#[derive(Clone, Debug)]
pub struct Objective {
    pub sense: Sense,
    pub expr: EndKernel,
    pub span: Span,
}

/// The label and its connexion.
#[derive(Clone, Debug)]
pub struct Label {
    /// `l` (empty when the model has no label).
    pub name: String,
    pub dim: usize,
    pub connexion: Connexion,
}

#[derive(Clone, Debug)]
pub enum Connexion {
    /// `l = h(x, u, p, t)`: one kernel per component (no label slots).
    Explicit(Vec<Kernel>),
    /// Residuals `g(l, x, t) = 0`.
    Implicit(Vec<Kernel>),
    /// No label.
    None,
}

// ------------------------------------------------------------------ values

/// Sizes and data values of one instance, for evaluating param-only kernels.
#[derive(Clone, Debug, Default)]
pub struct Instance {
    /// `sizes[k]` is the value of [`Model::sizes`]`[k]`.
    pub sizes: Vec<usize>,
    /// `data[k]` is the value of [`Model::data`]`[k]`.
    pub data: Vec<crate::data::DataValue>,
}

impl Instance {
    /// Value of a size expression.
    pub fn size_expr(&self, s: SizeExpr) -> i64 {
        s.size.map(|k| self.sizes[k] as i64).unwrap_or(0) + s.offset
    }

    /// Value of an index term given the loop values.
    pub fn index(&self, t: &IndexTerm, loop_values: &[i64]) -> i64 {
        t.var.and_then(|l| loop_values.get(l).copied()).unwrap_or(0)
            + t.size
                .and_then(|k| self.sizes.get(k))
                .map(|&v| v as i64)
                .unwrap_or(0)
            + t.offset
    }

    /// Values of the params of a kernel, given the current loop values
    /// (`loop_values[loop_id]`). `None` when an index is out of range.
    pub fn params(&self, params: &[ParamRef], loop_values: &[i64]) -> Option<Vec<f64>> {
        params
            .iter()
            .map(|p| match p {
                ParamRef::Data { data, index } => {
                    let idx: Option<Vec<usize>> = index
                        .iter()
                        .map(|t| usize::try_from(self.index(t, loop_values)).ok())
                        .collect();
                    self.data.get(*data)?.get(&idx?)
                }
                ParamRef::DataWrapped {
                    data,
                    index,
                    wrap_dim,
                } => {
                    let d = self.data.get(*data)?;
                    let n = *d.shape.get(*wrap_dim)? as i64;
                    let idx: Option<Vec<usize>> = index
                        .iter()
                        .enumerate()
                        .map(|(k, t)| {
                            let v = self.index(t, loop_values);
                            let v = if k == *wrap_dim && n > 0 {
                                v.rem_euclid(n)
                            } else {
                                v
                            };
                            usize::try_from(v).ok()
                        })
                        .collect();
                    d.get(&idx?)
                }
                ParamRef::LoopValue(l) => loop_values.get(*l).map(|&v| v as f64),
                ParamRef::Size(s) => self.sizes.get(*s).map(|&v| v as f64),
            })
            .collect()
    }
}

// ----------------------------------------------------------------- printing

struct SlotNames<'a> {
    m: &'a Model,
    /// Endpoint var bindings, when printing an endpoint kernel.
    end: Option<&'a [EndVar]>,
    params: &'a [ParamRef],
}

impl tgx_sym::Names for SlotNames<'_> {
    fn var(&self, slot: u32) -> String {
        match self.end {
            Some(vars) => match vars.get(slot as usize) {
                Some(v) => self.m.end_var_name(v),
                None => format!("v{slot}"),
            },
            None => self.m.layout.slot_name(self.m, slot),
        }
    }
    fn param(&self, slot: u32) -> String {
        match self.params.get(slot as usize) {
            Some(p) => self.m.param_name(p),
            None => format!("p{slot}"),
        }
    }
}

impl Model {
    fn term_name(&self, t: &IndexTerm, zero_based: bool) -> String {
        let off = if zero_based { t.offset + 1 } else { t.offset };
        let mut parts: Vec<String> = Vec::new();
        if let Some(l) = t.var {
            parts.push(self.loops[l].name.clone());
        }
        if let Some(k) = t.size {
            parts.push(self.sizes[k].name.clone());
        }
        if parts.is_empty() {
            return off.to_string();
        }
        let mut s = parts.join("+");
        match off {
            0 => {}
            o if o > 0 => {
                let _ = write!(s, "+{o}");
            }
            o => {
                let _ = write!(s, "{o}");
            }
        }
        s
    }

    /// A param as written in the language (1-based): `center[i][1]`.
    pub fn param_name(&self, p: &ParamRef) -> String {
        match p {
            ParamRef::Data { data, index } => {
                let mut s = self.data[*data].name.clone();
                for t in index {
                    let _ = write!(s, "[{}]", self.term_name(t, true));
                }
                s
            }
            ParamRef::DataWrapped {
                data,
                index,
                wrap_dim,
            } => {
                let mut s = self.data[*data].name.clone();
                for (k, t) in index.iter().enumerate() {
                    let w = if k == *wrap_dim { " (cyclic)" } else { "" };
                    let _ = write!(s, "[{}{w}]", self.term_name(t, true));
                }
                s
            }
            ParamRef::LoopValue(l) => self.loops[*l].name.clone(),
            ParamRef::Size(k) => self.sizes[*k].name.clone(),
        }
    }

    fn member_name(&self, set: SetId, member: &IndexTerm) -> String {
        let s = &self.sets[set];
        if s.index.is_some() {
            format!("{}[{}]", s.name, self.term_name(member, false))
        } else {
            s.name.clone()
        }
    }

    /// An endpoint var as written: `x1(tf)`, `T[C[i]]`, `sum#0`.
    pub fn end_var_name(&self, v: &EndVar) -> String {
        let at = |e: &End| match e {
            End::Start => "t0",
            End::Final => "tf",
        };
        match v {
            EndVar::T0 => "t0".into(),
            EndVar::Tf => "tf".into(),
            EndVar::Static(k) => self.statics[*k].name.clone(),
            EndVar::State { at: e, index } => format!("{}({})", self.states[*index].name, at(e)),
            EndVar::Label { at: e, index } => {
                format!("{}[{}]({})", self.label.name, index + 1, at(e))
            }
            EndVar::Functional(k) => {
                let f = &self.functionals[*k];
                format!(
                    "{}[{}]#{k}",
                    f.kind.letter(),
                    self.member_name(f.set, &f.member)
                )
            }
            EndVar::Integral(k) => format!("integral#{k}"),
            EndVar::Sum(k) => format!("sum#{k}"),
            EndVar::SetPhi { set, member, at: e } => {
                format!("phi_{}({})", self.member_name(*set, member), at(e))
            }
        }
    }

    /// A pointwise kernel as text.
    pub fn show(&self, k: &Kernel) -> String {
        self.show_expr(k.expr, &k.params)
    }

    /// A pointwise expression with the given params as text.
    pub fn show_expr(&self, e: ExprId, params: &[ParamRef]) -> String {
        let names = SlotNames {
            m: self,
            end: None,
            params,
        };
        self.graph.display(e).with_names(&names).to_string()
    }

    /// An endpoint kernel as text.
    pub fn show_end(&self, k: &EndKernel) -> String {
        let names = SlotNames {
            m: self,
            end: Some(&k.vars),
            params: &k.params,
        };
        self.graph.display(k.expr).with_names(&names).to_string()
    }

    fn size_expr_name(&self, s: &SizeExpr) -> String {
        match s.size {
            Some(k) => {
                let n = &self.sizes[k].name;
                match s.offset {
                    0 => n.clone(),
                    o if o > 0 => format!("{n}+{o}"),
                    o => format!("{n}{o}"),
                }
            }
            None => s.offset.to_string(),
        }
    }

    fn loops_name(&self, loops: &[LoopId]) -> String {
        if loops.is_empty() {
            return String::new();
        }
        let parts: Vec<String> = loops
            .iter()
            .map(|&l| {
                let lp = &self.loops[l];
                format!(
                    "{} in {}..{}",
                    lp.name,
                    self.size_expr_name(&lp.lo),
                    self.size_expr_name(&lp.hi)
                )
            })
            .collect();
        format!(" for {}", parts.join(", "))
    }

    fn shape_text(&self, s: &SetShape, params: &[ParamRef]) -> String {
        let e = |x: &ExprId| self.show_expr(*x, params);
        let v = |xs: &[ExprId]| -> String {
            let parts: Vec<String> = xs.iter().map(e).collect();
            format!("({})", parts.join(", "))
        };
        match s {
            SetShape::Ball { center, radius } => format!("ball({}, {})", v(center), e(radius)),
            SetShape::Ellipse {
                center,
                axes,
                angle,
            } => match angle {
                Some(a) => format!("ellipse({}, {}, {})", v(center), v(axes), e(a)),
                None => format!("ellipse({}, {})", v(center), v(axes)),
            },
            SetShape::Box { lo, hi } => format!("box({}, {})", v(lo), v(hi)),
            SetShape::Polygon { vertices } => {
                let parts: Vec<String> = vertices
                    .iter()
                    .map(|[a, b]| format!("({}, {})", e(a), e(b)))
                    .collect();
                format!("polygon({})", parts.join(", "))
            }
            SetShape::HalfSpace { normal, offset } => {
                format!("halfspace({}, {})", v(normal), e(offset))
            }
            SetShape::Implicit(gs) => {
                let parts: Vec<String> = gs.iter().map(|g| format!("{} <= 0", e(g))).collect();
                format!("{{ {} }}", parts.join("; "))
            }
            SetShape::Union(a, b) => format!(
                "({} union {})",
                self.shape_text(a, params),
                self.shape_text(b, params)
            ),
            SetShape::Intersect(a, b) => format!(
                "({} intersect {})",
                self.shape_text(a, params),
                self.shape_text(b, params)
            ),
            SetShape::Minus(a, b) => format!(
                "({} minus {})",
                self.shape_text(a, params),
                self.shape_text(b, params)
            ),
            SetShape::Ref { set, member } => self.member_name(*set, member),
            SetShape::PolygonTable {
                data,
                prefix,
                vertex,
            } => {
                let mut s = format!("polygon({}", self.data[*data].name);
                for t in prefix {
                    let _ = write!(s, "[{}]", self.term_name(t, true));
                }
                let _ = write!(s, "[{}])", self.loops[*vertex].name);
                s
            }
        }
    }

    fn bound_text(&self, k: &Option<Kernel>) -> String {
        match k {
            Some(k) => self.show(k),
            None => "inf".into(),
        }
    }

    fn var_line(&self, out: &mut String, kind: &str, v: &Variable) {
        let _ = write!(out, "  {kind} {}", v.name);
        if v.lo.is_some() || v.hi.is_some() {
            let lo = match &v.lo {
                Some(k) => self.show(k),
                None => "-inf".into(),
            };
            let _ = write!(out, " in [{lo}, {}]", self.bound_text(&v.hi));
        }
        out.push('\n');
    }

    /// A stable, human-readable rendering of the whole IR (used in snapshots
    /// and by `tgxc ir`).
    pub fn pretty(&self) -> String {
        let mut o = String::new();
        let l = &self.layout;
        let _ = writeln!(o, "model {}", self.name);
        let _ = writeln!(
            o,
            "layout: nx={} nu={} np={} nl={} (slots: x 0..{}, u {}..{}, p {}..{}, t {}, l {}..{})",
            l.nx,
            l.nu,
            l.np,
            l.nl,
            l.nx,
            l.nx,
            l.nx + l.nu,
            l.nx + l.nu,
            l.nx + l.nu + l.np,
            l.time(),
            l.nv(),
            l.n_slots()
        );
        let end = |e: &TimeEnd| match e {
            TimeEnd::Fixed(k) => self.show(k),
            TimeEnd::Free { lo, hi } => {
                let lo = match lo {
                    Some(k) => self.show(k),
                    None => "-inf".into(),
                };
                format!("free in [{lo}, {}]", self.bound_text(hi))
            }
        };
        let _ = writeln!(
            o,
            "time {}: t0 = {}, tf = {}",
            self.time.var,
            end(&self.time.t0),
            end(&self.time.tf)
        );
        for s in &self.sizes {
            let _ = writeln!(o, "  size {}", s.name);
        }
        for d in &self.data {
            let shape: String = d
                .shape
                .iter()
                .map(|e| match e {
                    Extent::Fixed(n) => format!("[{n}]"),
                    Extent::Size(k) => format!("[{}]", self.sizes[*k].name),
                })
                .collect();
            let def = if d.default.is_some() {
                " (default)"
            } else {
                ""
            };
            let _ = writeln!(o, "  data {}{shape}{def}", d.name);
        }
        for v in &self.states {
            self.var_line(&mut o, "state", v);
        }
        for v in &self.controls {
            self.var_line(&mut o, "control", v);
        }
        for v in &self.statics {
            self.var_line(&mut o, "static", v);
        }
        match &self.label.connexion {
            Connexion::Explicit(h) => {
                let parts: Vec<String> = h.iter().map(|k| self.show(k)).collect();
                let _ = writeln!(
                    o,
                    "label {}[{}] = ({})",
                    self.label.name,
                    self.label.dim,
                    parts.join(", ")
                );
            }
            Connexion::Implicit(g) => {
                let parts: Vec<String> =
                    g.iter().map(|k| format!("{} = 0", self.show(k))).collect();
                let _ = writeln!(
                    o,
                    "label {}[{}] where {{ {} }}",
                    self.label.name,
                    self.label.dim,
                    parts.join("; ")
                );
            }
            Connexion::None => {}
        }
        o.push_str("dynamics\n");
        for (k, f) in self.dynamics.iter().enumerate() {
            let _ = writeln!(o, "  {}' = {}", self.states[k].name, self.show(f));
        }
        if !self.path.is_empty() {
            o.push_str("path\n");
            for p in &self.path {
                let _ = writeln!(
                    o,
                    "  {} <= {} <= {}{}",
                    fmt_num(p.lo),
                    self.show(&p.g),
                    fmt_num(p.hi),
                    self.loops_name(&p.loops)
                );
            }
        }
        for s in &self.sets {
            let role = match s.role {
                Role::City => "city",
                Role::Forbid => "forbid",
                Role::Region => "region",
            };
            let idx = match s.index {
                Some(li) => {
                    let lp = &self.loops[li];
                    format!(
                        "[{} in {}..{}]",
                        lp.name,
                        self.size_expr_name(&lp.lo),
                        self.size_expr_name(&lp.hi)
                    )
                }
                None => String::new(),
            };
            let coords: Vec<String> = s.coords.iter().map(|c| self.show_expr(*c, &[])).collect();
            let _ = writeln!(
                o,
                "{role} {}{idx} = {} on ({}){}",
                s.name,
                self.shape_text(&s.shape, &s.params),
                coords.join(", "),
                if s.moving { " moving" } else { "" }
            );
            if let Some((a, b)) = &s.window {
                let _ = writeln!(
                    o,
                    "  during [{}, {}]",
                    self.show_expr(*a, &s.params),
                    self.show_expr(*b, &s.params)
                );
            }
            match s.phi_max_over {
                Some(k) => {
                    let _ = writeln!(
                        o,
                        "  phi = max{} of {}",
                        self.loops_name(&[k]),
                        self.show_expr(s.phi, &s.params)
                    );
                }
                None => {
                    let _ = writeln!(o, "  phi = {}", self.show_expr(s.phi, &s.params));
                }
            }
        }
        for (k, f) in self.functionals.iter().enumerate() {
            let extra = match &f.kind {
                FunctionalKind::Return { rate } => format!(" rate = {}", self.show(rate)),
                FunctionalKind::Score {
                    score,
                    rate,
                    threshold,
                } => {
                    let mut s = format!(" score = {}", self.show(score));
                    if let (Some(r), Some(th)) = (rate, threshold) {
                        let _ = write!(
                            s,
                            ", rate = {}, threshold = {}",
                            self.show(r),
                            self.show(th)
                        );
                    }
                    s
                }
                _ => String::new(),
            };
            let _ = writeln!(
                o,
                "functional #{k}: {}[{}]{extra}{}",
                f.kind.letter(),
                self.member_name(f.set, &f.member),
                self.loops_name(&f.loops)
            );
        }
        for (k, i) in self.integrals.iter().enumerate() {
            let kind = match i.kind {
                IntegralKind::Plain => String::new(),
                IntegralKind::Distance { norm } => format!(" (distance, norm {})", fmt_num(norm)),
            };
            let _ = writeln!(
                o,
                "integral #{k}: {}{kind}{}",
                self.show(&i.integrand),
                self.loops_name(&i.loops)
            );
        }
        for (k, r) in self.reductions.iter().enumerate() {
            let lp = &self.loops[r.over];
            let _ = writeln!(
                o,
                "sum #{k} over {} in {}..{}: {}{}",
                lp.name,
                self.size_expr_name(&lp.lo),
                self.size_expr_name(&lp.hi),
                self.show_end(&r.body),
                self.loops_name(&r.loops)
            );
        }
        if !self.constraints.is_empty() {
            o.push_str("subject to\n");
            for c in &self.constraints {
                let kind = match c.kind {
                    ConstraintKind::Functional => "functional",
                    ConstraintKind::Boundary => "boundary",
                    ConstraintKind::Membership => "member",
                };
                let _ = writeln!(
                    o,
                    "  [{kind}] {} <= {} <= {}{}",
                    fmt_num(c.lo),
                    self.show_end(&c.g),
                    fmt_num(c.hi),
                    self.loops_name(&c.loops)
                );
            }
        }
        let sense = match self.objective.sense {
            Sense::Minimize => "minimize",
            Sense::Maximize => "maximize",
        };
        let _ = writeln!(o, "{sense} {}", self.show_end(&self.objective.expr));
        o
    }
}

/// `-inf`, `inf`, or the shortest round-trip form of a number.
pub fn fmt_num(v: f64) -> String {
    if v == f64::INFINITY {
        "inf".into()
    } else if v == f64::NEG_INFINITY {
        "-inf".into()
    } else {
        tgx_sym::fmt_const(v)
    }
}
