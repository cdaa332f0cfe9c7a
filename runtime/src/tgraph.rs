//! Kernel-level description of a T-graph problem: what code generation (and
//! the tape backend) produce from a checked model plus its data, and what the
//! solve strategies consume.
//!
//! A T-graph problem is not yet an optimal control problem a local solver can
//! handle: its vertex functionals (`T`, `D`, `W`, `R`, `S`) are integrals of
//! indicators. A strategy (direct smoothing, sequenced phases) turns a
//! [`Problem`] into a [`crate::Model`]; the verifier re-evaluates the exact
//! functionals on the solution using the same kernels. Keeping the kernels
//! separate from the strategy is what lets one compiled model serve every
//! strategy and every instance.
//!
//! # Layout
//! Every pointwise kernel takes the runtime's phase point
//! `v = [x (nx), u (nu), p (np), t]` — exactly [`crate::Model`]'s layout —
//! plus a per-instance parameter vector (`params`, e.g. one city's centre and
//! axes). Labels never appear as inputs: with an explicit connexion
//! `l = h(x, t)` the emitter substitutes `h`; with an implicit connexion
//! `g(l, x, t) = 0` the labels are appended to the controls as algebraic
//! variables ([`LabelMap::Algebraic`]) and `g` is a path equality.
//!
//! Families (cities, obstacles) are *one* kernel evaluated with each member's
//! `params`: loops over members happen here at run time, so generated code
//! does not grow with the number of cities.

use std::sync::Arc;

use crate::model::{EvalError, Pattern};

/// A vector function `y = F(input; params)` with fixed sparse derivatives.
///
/// Jacobian values are written in pattern order; the Hessian is the lower
/// triangle of `∇² Σ λ_i F_i` w.r.t. `input` (never w.r.t. `params`).
pub trait PointFn: Send + Sync {
    /// Length of `input`.
    fn nin(&self) -> usize;
    /// Length of `params` (0 when the kernel takes none).
    fn nparam(&self) -> usize;
    /// Number of outputs.
    fn nout(&self) -> usize;
    fn eval(&self, input: &[f64], params: &[f64], out: &mut [f64]) -> Result<(), EvalError>;
    /// `nout × nin`.
    fn jac_pattern(&self) -> Pattern;
    fn jac(&self, input: &[f64], params: &[f64], vals: &mut [f64]) -> Result<(), EvalError>;
    /// Lower triangle, `nin × nin`.
    fn hess_pattern(&self) -> Pattern;
    fn hess(
        &self,
        input: &[f64],
        params: &[f64],
        lambda: &[f64],
        vals: &mut [f64],
    ) -> Result<(), EvalError>;
}

/// Shared handle to a kernel.
pub type Kernel = Arc<dyn PointFn>;

/// A kernel together with the parameter vector of one instance of it.
#[derive(Clone)]
pub struct Bound {
    pub kernel: Kernel,
    pub params: Vec<f64>,
}

/// How label values are obtained at a point.
#[derive(Clone)]
pub enum LabelMap {
    /// `l = h(v)`: `nl` outputs over the phase point.
    Explicit(Bound),
    /// The labels are the controls `u[first .. first + nl]`; the connexion
    /// residual is among the path constraints (as an equality).
    Algebraic { first: usize },
}

/// Whether a set is a city (vertex set) or a forbidden region.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SetRole {
    City,
    Forbidden,
}

/// Plain geometry of one member at time `t = 0`, for checks and plots.
/// `None` when the shape is implicit or composite.
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    Ellipse {
        center: [f64; 2],
        axes: [f64; 2],
        angle: f64,
    },
    Box {
        lo: [f64; 2],
        hi: [f64; 2],
    },
    Polygon {
        vertices: Vec<[f64; 2]>,
    },
}

/// One member of a set family.
#[derive(Clone, Debug, PartialEq)]
pub struct Member {
    /// The member's index in the source language (1-based for `1..N`).
    pub index: i64,
    /// Parameters for the family's `phi` kernel.
    pub params: Vec<f64>,
    /// Time window `[ta, tb]` during which the member counts (cities) or
    /// applies (forbidden sets); `None` = always.
    pub window: Option<(f64, f64)>,
    /// Geometry for plotting / exact checks, where known.
    pub geometry: Option<Geometry>,
}

/// A family of sets sharing one set function: inside iff `phi(v; params) <= 0`,
/// normalised (`phi = |l - c|²/r² - 1` for a disk, …) so that one smoothing
/// width works across sizes.
#[derive(Clone)]
pub struct SetFamily {
    pub name: String,
    pub role: SetRole,
    /// One output over the phase point.
    pub phi: Kernel,
    pub members: Vec<Member>,
    /// The label coordinates the set lives on (indices into the label), for
    /// plotting: usually `[0, 1]`.
    pub coords: Vec<usize>,
}

/// Kinds of vertex functional (paper §2–§4).
#[derive(Clone)]
pub enum FunctionalKind {
    /// `T[i] = ∫ I(l, L^i) dt`.
    TimeOnTask,
    /// `D[i] = ∫ |d/dt I| dt`, number of boundary crossings.
    Degree,
    /// `W[i] = 1` if `T[i] > 0` else 0.
    Walk,
    /// `R[i] = ∫ r(v) I(l, L^i) dt`, with the rate kernel (one output).
    Return(Bound),
}

/// One vertex functional instance: a kind applied to one member of a family.
#[derive(Clone)]
pub struct Functional {
    pub name: String,
    pub kind: FunctionalKind,
    /// Index into [`Problem::sets`].
    pub family: usize,
    /// Index into that family's `members`.
    pub member: usize,
}

/// A pointwise constraint family: `lo <= g(v) <= hi` at every time.
#[derive(Clone)]
pub struct PathFn {
    pub g: Bound,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub names: Vec<String>,
}

/// A named variable with bounds (infinite = unbounded).
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    pub name: String,
    pub lo: f64,
    pub hi: f64,
}

/// The endpoint function over
/// `e = [t0, x(t0) (nx), tf, x(tf) (nx), F (functionals), Q (integrals), p (np)]`,
/// returning `[J; b]`: `J` minimised (a maximising model negates it), `b`
/// held between `lo` and `hi`.
#[derive(Clone)]
pub struct Endpoint {
    pub f: Bound,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub names: Vec<String>,
}

/// A T-graph problem instance: kernels plus data.
#[derive(Clone)]
pub struct Problem {
    pub name: String,
    pub states: Vec<Var>,
    /// Controls (including algebraic label variables, see [`LabelMap`]).
    pub controls: Vec<Var>,
    pub statics: Vec<Var>,
    /// Bounds on `t0` and `tf` (equal ends when fixed).
    pub t0: (f64, f64),
    pub tf: (f64, f64),
    /// `x' = f(v)`, `nx` outputs.
    pub dynamics: Bound,
    pub path: Vec<PathFn>,
    pub label: LabelMap,
    pub label_names: Vec<String>,
    pub sets: Vec<SetFamily>,
    pub functionals: Vec<Functional>,
    /// Integrands whose integrals `Q` enter the endpoint (running costs,
    /// `J_dist`, integral constraints), one output each.
    pub integrals: Vec<(String, Bound)>,
    pub endpoint: Endpoint,
}

impl Problem {
    pub fn nx(&self) -> usize {
        self.states.len()
    }
    pub fn nu(&self) -> usize {
        self.controls.len()
    }
    pub fn np(&self) -> usize {
        self.statics.len()
    }
    /// Length of the phase point `v`.
    pub fn nv(&self) -> usize {
        self.nx() + self.nu() + self.np() + 1
    }
    /// Length of the endpoint input `e`.
    pub fn ne(&self) -> usize {
        2 + 2 * self.nx() + self.functionals.len() + self.integrals.len() + self.np()
    }
    /// Label values at a point.
    pub fn labels(&self, v: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        match &self.label {
            LabelMap::Explicit(b) => b.kernel.eval(v, &b.params, out),
            LabelMap::Algebraic { first } => {
                let u0 = self.nx() + first;
                let n = out.len();
                out.copy_from_slice(&v[u0..u0 + n]);
                Ok(())
            }
        }
    }
}
