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
pub use crate::shape::Shape;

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

/// Whether a kernel over the phase point `v = [x, u, p, t]` reads the time
/// (its last input), by its Jacobian's sparsity: a moving set, a
/// time-dependent dynamics or path function.
pub fn reads_time(k: &dyn PointFn) -> bool {
    let n = k.nin();
    n > 0 && k.jac_pattern().cols.contains(&(n - 1))
}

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
    /// Geometry for plotting / exact checks, where known: the plane
    /// primitive among [`Member::shape`]s.
    pub geometry: Option<Geometry>,
    /// The member's exact shape at `t = 0` in the label space (any
    /// dimension, set algebra included), where the front end knows it.
    pub shape: Option<Shape>,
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
    /// A single set (`city A = …`), not a family over a loop: named `A`,
    /// not `A[0]`.
    pub singleton: bool,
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
/// returning `[J; b]` (`1 + nb` outputs): `J` minimised (a maximising model
/// negates it), `b` held between `lo` and `hi`. `lo`, `hi` and `names` have
/// one entry per constraint row `b` (`nb`), none for `J`.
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
    /// What the front end could read off the model for building guesses and
    /// orders (all optional; strategies degrade gracefully without them).
    pub hints: Hints,
}

/// Structural facts about a problem that strategies use to build visiting
/// orders and initial guesses. Filled by the front end where it can prove
/// them (e.g. `l(t0) = depot` with constant data gives `start`); never
/// needed for correctness, since every answer is verified exactly.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Hints {
    /// Fixed start / end of the walk in the cities' plane coordinates.
    pub start: Option<[f64; 2]>,
    pub end: Option<[f64; 2]>,
    /// The states that equal the plane coordinates (`l = (x1, x2, …)`).
    pub position: Option<[usize; 2]>,
    /// The states that are the time derivatives of `position`, if any
    /// (double integrator), with the controls that drive them.
    pub velocity: Option<[usize; 2]>,
    /// The controls that are the time derivatives of `position` (single
    /// integrator `l' = w`), if any.
    pub position_rate: Option<[usize; 2]>,
    /// A heading state `θ` with `position' = V (cos θ, sin θ)` and the
    /// constant speed `V` (unicycle / Dubins vehicles), if any.
    pub heading: Option<(usize, f64)>,
    /// Upper bound on the speed of the plane point, if known.
    pub max_speed: Option<f64>,
    /// The controls that are the time derivatives of `velocity` (double
    /// integrator `position'' = a`), if any.
    pub acceleration: Option<[usize; 2]>,
    /// Upper bound on the norm of `acceleration`, if known.
    pub max_accel: Option<f64>,
    /// Per functional, the lower bound of a simple constraint
    /// `functional >= bound` (e.g. a dwell time `tau[i]`).
    pub lower_bounds: Vec<Option<f64>>,
    /// Per functional, its reward in the objective: `-dJ/dF` (J minimised)
    /// when non-zero, e.g. the score `sigma[i]` of `W[C[i]]` in a maximised
    /// orienteering objective.
    pub scores: Vec<Option<f64>>,
    /// Per functional, a reward earned at a threshold: `(min, reward)`
    /// when the objective (minimised) drops by `reward > 0` where the
    /// functional reaches `min` and is flat on either side, e.g. the
    /// neighbourhood score `S(sigma, R, rmin)` (reward `sigma`).
    pub thresholds: Vec<Option<(f64, f64)>>,
    /// Upper bound on `tf - t0` from an endpoint row (a travel budget).
    pub time_budget: Option<f64>,
}

impl SetFamily {
    /// `name[index]` of member `m`, or the name alone for a singleton.
    pub fn member_name(&self, m: usize) -> String {
        match self.members.get(m) {
            Some(_) if self.singleton => self.name.clone(),
            Some(mm) => format!("{}[{}]", self.name, mm.index),
            None => format!("{}[?{m}]", self.name),
        }
    }
}

impl Problem {
    /// `name[index]` of a set family member (the name alone for a
    /// singleton set).
    pub fn member_name(&self, family: usize, member: usize) -> String {
        self.sets.get(family).map_or_else(
            || format!("set {family}.{member}"),
            |f| f.member_name(member),
        )
    }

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

// ---------------------------------------------------------------------------
// Additions by the codegen helper (issue 4): a composite kernel, run-time data
// and a data-independent problem specification that both the tape backend and
// generated code instantiate with the same code.
// ---------------------------------------------------------------------------

/// One term of a [`Composite`]: a kernel applied to selected entries of the
/// composite's input, adding its outputs to selected rows.
#[derive(Clone)]
pub struct Piece {
    pub f: Bound,
    /// `inputs[k]` is the composite input feeding the piece's input `k`.
    pub inputs: Vec<usize>,
    /// `rows[k]` is the composite output that the piece's output `k` adds to.
    pub rows: Vec<usize>,
}

/// `y_r = Σ_{pieces, k: rows[k] = r} f_k(input[inputs]; params)`: a kernel
/// assembled at run time from small kernels, so that an endpoint function
/// over `N` functionals is `N` instances of one kernel rather than a kernel
/// whose size grows with `N`. Patterns are the (sorted, row-major) unions of
/// the pieces' mapped patterns.
#[derive(Clone)]
pub struct Composite {
    nin: usize,
    nout: usize,
    pieces: Vec<Piece>,
    jac_pattern: Pattern,
    /// For each piece, the composite Jacobian position of each of its entries.
    jac_map: Vec<Vec<usize>>,
    hess_pattern: Pattern,
    /// For each piece, `(position, weight)` of each of its Hessian entries.
    hess_map: Vec<Vec<(usize, f64)>>,
}

impl Composite {
    /// Checks the pieces' sizes against `nin` / `nout` and builds the patterns.
    pub fn new(nin: usize, nout: usize, pieces: Vec<Piece>) -> Result<Composite, String> {
        use std::collections::BTreeMap;
        let mut jac: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        let mut hess: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        for (k, p) in pieces.iter().enumerate() {
            let f = &p.f.kernel;
            if p.inputs.len() != f.nin() || p.rows.len() != f.nout() {
                return Err(format!(
                    "piece {k}: kernel has {} inputs and {} outputs, mapped to {} and {}",
                    f.nin(),
                    f.nout(),
                    p.inputs.len(),
                    p.rows.len()
                ));
            }
            if p.f.params.len() != f.nparam() {
                return Err(format!(
                    "piece {k}: kernel takes {} params, {} given",
                    f.nparam(),
                    p.f.params.len()
                ));
            }
            if let Some(&i) = p.inputs.iter().find(|&&i| i >= nin) {
                return Err(format!("piece {k}: input {i} out of range (nin = {nin})"));
            }
            if let Some(&r) = p.rows.iter().find(|&&r| r >= nout) {
                return Err(format!("piece {k}: row {r} out of range (nout = {nout})"));
            }
            let jp = f.jac_pattern();
            for (&r, &c) in jp.rows.iter().zip(&jp.cols) {
                jac.insert((p.rows[r], p.inputs[c]), 0);
            }
            let hp = f.hess_pattern();
            for (&r, &c) in hp.rows.iter().zip(&hp.cols) {
                let (a, b) = (p.inputs[r], p.inputs[c]);
                hess.insert((a.max(b), a.min(b)), 0);
            }
        }
        let mut jac_pattern = Pattern::new(nout, nin);
        for (n, (key, pos)) in jac.iter_mut().enumerate() {
            *pos = n;
            jac_pattern.push(key.0, key.1);
        }
        let mut hess_pattern = Pattern::new(nin, nin);
        for (n, (key, pos)) in hess.iter_mut().enumerate() {
            *pos = n;
            hess_pattern.push(key.0, key.1);
        }
        let mut jac_map = Vec::with_capacity(pieces.len());
        let mut hess_map = Vec::with_capacity(pieces.len());
        for p in &pieces {
            let f = &p.f.kernel;
            let jp = f.jac_pattern();
            jac_map.push(
                jp.rows
                    .iter()
                    .zip(&jp.cols)
                    .map(|(&r, &c)| jac[&(p.rows[r], p.inputs[c])])
                    .collect(),
            );
            let hp = f.hess_pattern();
            hess_map.push(
                hp.rows
                    .iter()
                    .zip(&hp.cols)
                    .map(|(&r, &c)| {
                        let (a, b) = (p.inputs[r], p.inputs[c]);
                        // An off-diagonal local entry landing on the diagonal
                        // (one input used twice) counts for both triangles.
                        let w = if r != c && a == b { 2.0 } else { 1.0 };
                        (hess[&(a.max(b), a.min(b))], w)
                    })
                    .collect(),
            );
        }
        Ok(Composite {
            nin,
            nout,
            pieces,
            jac_pattern,
            jac_map,
            hess_pattern,
            hess_map,
        })
    }

    /// The pieces, in order.
    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    fn check(&self, input: &[f64], name: &str) -> Result<(), EvalError> {
        if input.len() != self.nin {
            return Err(EvalError {
                function: name.into(),
                message: format!("input has length {}, expected {}", input.len(), self.nin),
            });
        }
        Ok(())
    }
}

fn len_error(function: &str, what: &str, got: usize, expected: usize) -> EvalError {
    EvalError {
        function: function.into(),
        message: format!("{what} has length {got}, expected {expected}"),
    }
}

impl PointFn for Composite {
    fn nin(&self) -> usize {
        self.nin
    }
    fn nparam(&self) -> usize {
        0
    }
    fn nout(&self) -> usize {
        self.nout
    }
    fn eval(&self, input: &[f64], _params: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        self.check(input, "composite")?;
        if out.len() != self.nout {
            return Err(len_error("composite", "output", out.len(), self.nout));
        }
        out.iter_mut().for_each(|o| *o = 0.0);
        let mut x = Vec::new();
        let mut y = Vec::new();
        for p in &self.pieces {
            x.clear();
            x.extend(p.inputs.iter().map(|&i| input[i]));
            y.clear();
            y.resize(p.rows.len(), 0.0);
            p.f.kernel.eval(&x, &p.f.params, &mut y)?;
            for (&r, &v) in p.rows.iter().zip(&y) {
                out[r] += v;
            }
        }
        Ok(())
    }
    fn jac_pattern(&self) -> Pattern {
        self.jac_pattern.clone()
    }
    fn jac(&self, input: &[f64], _params: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        self.check(input, "composite jacobian")?;
        if vals.len() != self.jac_pattern.nnz() {
            return Err(len_error(
                "composite jacobian",
                "values",
                vals.len(),
                self.jac_pattern.nnz(),
            ));
        }
        vals.iter_mut().for_each(|o| *o = 0.0);
        let mut x = Vec::new();
        let mut y = Vec::new();
        for (p, map) in self.pieces.iter().zip(&self.jac_map) {
            x.clear();
            x.extend(p.inputs.iter().map(|&i| input[i]));
            y.clear();
            y.resize(map.len(), 0.0);
            p.f.kernel.jac(&x, &p.f.params, &mut y)?;
            for (&pos, &v) in map.iter().zip(&y) {
                vals[pos] += v;
            }
        }
        Ok(())
    }
    fn hess_pattern(&self) -> Pattern {
        self.hess_pattern.clone()
    }
    fn hess(
        &self,
        input: &[f64],
        _params: &[f64],
        lambda: &[f64],
        vals: &mut [f64],
    ) -> Result<(), EvalError> {
        self.check(input, "composite hessian")?;
        if lambda.len() != self.nout {
            return Err(len_error(
                "composite hessian",
                "lambda",
                lambda.len(),
                self.nout,
            ));
        }
        if vals.len() != self.hess_pattern.nnz() {
            return Err(len_error(
                "composite hessian",
                "values",
                vals.len(),
                self.hess_pattern.nnz(),
            ));
        }
        vals.iter_mut().for_each(|o| *o = 0.0);
        let mut x = Vec::new();
        let mut l = Vec::new();
        let mut y = Vec::new();
        for (p, map) in self.pieces.iter().zip(&self.hess_map) {
            if map.is_empty() {
                continue;
            }
            x.clear();
            x.extend(p.inputs.iter().map(|&i| input[i]));
            l.clear();
            l.extend(p.rows.iter().map(|&r| lambda[r]));
            y.clear();
            y.resize(map.len(), 0.0);
            p.f.kernel.hess(&x, &p.f.params, &l, &mut y)?;
            for (&(pos, w), &v) in map.iter().zip(&y) {
                vals[pos] += w * v;
            }
        }
        Ok(())
    }
}

/// Named numeric arrays: the data of one instance, as generated code and
/// the tape backend read it (row-major values, zero-based; a scalar has an
/// empty shape).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Data {
    pub items: std::collections::BTreeMap<String, (Vec<usize>, Vec<f64>)>,
}

/// A data set that does not fit the model: names the item.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DataError {
    pub item: String,
    pub message: String,
}

impl std::fmt::Display for DataError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.item.is_empty() {
            f.write_str(&self.message)
        } else {
            write!(f, "data item `{}`: {}", self.item, self.message)
        }
    }
}

impl std::error::Error for DataError {}

impl Data {
    /// Inserts an item (the number of values must be the product of the shape).
    pub fn insert(&mut self, name: &str, shape: Vec<usize>, values: Vec<f64>) {
        self.items.insert(name.to_string(), (shape, values));
    }

    /// Reads a JSON object of numbers and rectangular arrays of numbers.
    pub fn from_json_str(text: &str) -> Result<Data, DataError> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| DataError {
            item: String::new(),
            message: format!("malformed JSON: {e}"),
        })?;
        Data::from_json(&v)
    }

    /// Reads a JSON object of numbers and rectangular arrays of numbers.
    pub fn from_json(v: &serde_json::Value) -> Result<Data, DataError> {
        let serde_json::Value::Object(map) = v else {
            return Err(DataError {
                item: String::new(),
                message: "a data file must be a JSON object whose keys are data names".into(),
            });
        };
        let mut d = Data::default();
        for (k, v) in map {
            let mut shape = Vec::new();
            let mut vals = Vec::new();
            flatten_json(v, 0, &mut shape, &mut vals).map_err(|message| DataError {
                item: k.clone(),
                message,
            })?;
            d.items.insert(k.clone(), (shape, vals));
        }
        Ok(d)
    }
}

fn flatten_json(
    v: &serde_json::Value,
    depth: usize,
    shape: &mut Vec<usize>,
    out: &mut Vec<f64>,
) -> Result<(), String> {
    if depth > 32 {
        return Err("arrays nested deeper than 32 levels".into());
    }
    match v {
        serde_json::Value::Number(n) => {
            if shape.len() > depth {
                return Err("arrays must be rectangular".into());
            }
            let x = n
                .as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("{n} is not a finite number"))?;
            out.push(x);
            Ok(())
        }
        serde_json::Value::Array(a) => {
            if depth == shape.len() {
                if depth > 0 && !out.is_empty() {
                    return Err("arrays must be rectangular".into());
                }
                shape.push(a.len());
            } else if shape[depth] != a.len() {
                return Err("arrays must be rectangular".into());
            }
            for e in a {
                flatten_json(e, depth + 1, shape, out)?;
            }
            Ok(())
        }
        _ => Err("expected a number or an array of numbers".into()),
    }
}

/// A data-independent description of a T-graph problem: kernels plus the
/// tables saying how data fills their parameters and how families are
/// iterated. [`spec::Spec::instantiate`] turns it and a [`Data`] set into a
/// [`Problem`]. Generated code builds a `Spec` from constant tables (so its
/// size does not depend on the data); the tape backend builds the same
/// `Spec` from tapes.
pub mod spec {
    use super::*;

    /// `size + offset`.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub struct SizeExpr {
        pub size: Option<usize>,
        pub offset: i64,
    }

    /// `loop value + size + offset`.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub struct Index {
        pub var: Option<usize>,
        pub size: Option<usize>,
        pub offset: i64,
    }

    /// What fills one kernel parameter.
    #[derive(Clone, Debug, PartialEq, Eq)]
    pub enum Src {
        /// A data entry; indices evaluate to zero-based positions.
        Data { data: usize, index: Vec<Index> },
        /// Like `Data`, with the index along `wrap_dim` taken modulo that
        /// extent (the next vertex of a closed polygon).
        DataWrapped {
            data: usize,
            index: Vec<Index>,
            wrap_dim: usize,
        },
        /// The current value of a loop.
        Loop(usize),
        /// The value of a size.
        Size(usize),
    }

    /// A kernel with the sources of its parameters.
    #[derive(Clone)]
    pub struct KRef {
        pub kernel: Kernel,
        pub params: Vec<Src>,
    }

    #[derive(Clone, Debug, PartialEq, Eq)]
    pub enum Extent {
        Fixed(usize),
        Size(usize),
    }

    #[derive(Clone, Debug, PartialEq)]
    pub struct DataDecl {
        pub name: String,
        pub shape: Vec<Extent>,
        /// Inline default: shape and row-major values.
        pub default: Option<(Vec<usize>, Vec<f64>)>,
    }

    #[derive(Clone, Debug, PartialEq, Eq)]
    pub struct LoopSpec {
        pub name: String,
        pub lo: SizeExpr,
        pub hi: SizeExpr,
    }

    /// A variable; bounds are kernels with no input (`nin == 0`).
    #[derive(Clone)]
    pub struct VarSpec {
        pub name: String,
        pub lo: Option<KRef>,
        pub hi: Option<KRef>,
    }

    #[derive(Clone)]
    pub enum TimeSpec {
        Fixed(KRef),
        Free { lo: Option<KRef>, hi: Option<KRef> },
    }

    #[derive(Clone)]
    pub struct PathSpec {
        pub g: KRef,
        pub loops: Vec<usize>,
        pub lo: Vec<f64>,
        pub hi: Vec<f64>,
        pub names: Vec<String>,
    }

    #[derive(Clone)]
    pub enum LabelSpec {
        Explicit(KRef),
        Algebraic { first: usize },
    }

    /// Geometry at `t = 0`; every kernel is over the phase point and is
    /// evaluated at `v = 0`. Evaluated into a [`crate::shape::Shape`].
    #[derive(Clone)]
    pub enum GeomSpec {
        /// Disk / ball (equal axes) or ellipse / ellipsoid; `angle` in the
        /// plane only.
        Ellipse {
            center: Vec<KRef>,
            axes: Vec<KRef>,
            angle: Option<KRef>,
        },
        Box {
            lo: Vec<KRef>,
            hi: Vec<KRef>,
        },
        Polygon {
            vertices: Vec<[KRef; 2]>,
        },
        HalfSpace {
            normal: Vec<KRef>,
            offset: KRef,
        },
        Union(std::boxed::Box<GeomSpec>, std::boxed::Box<GeomSpec>),
        Intersect(std::boxed::Box<GeomSpec>, std::boxed::Box<GeomSpec>),
        Minus(std::boxed::Box<GeomSpec>, std::boxed::Box<GeomSpec>),
    }

    impl GeomSpec {
        fn eval(&self, env: &Env, v: &[i64], what: &str) -> Result<Shape, DataError> {
            let vals = |ks: &[KRef]| -> Result<Vec<f64>, DataError> {
                ks.iter().map(|k| env.value(k, v, what)).collect()
            };
            let pair = |a: &GeomSpec, b: &GeomSpec| -> Result<_, DataError> {
                Ok((
                    std::boxed::Box::new(a.eval(env, v, what)?),
                    std::boxed::Box::new(b.eval(env, v, what)?),
                ))
            };
            Ok(match self {
                GeomSpec::Ellipse {
                    center,
                    axes,
                    angle,
                } => Shape::Ellipse {
                    center: vals(center)?,
                    axes: vals(axes)?,
                    angle: match angle {
                        Some(a) => env.value(a, v, what)?,
                        None => 0.0,
                    },
                },
                GeomSpec::Box { lo, hi } => Shape::Box {
                    lo: vals(lo)?,
                    hi: vals(hi)?,
                },
                GeomSpec::Polygon { vertices } => Shape::Polygon {
                    vertices: vertices
                        .iter()
                        .map(|[x, y]| Ok([env.value(x, v, what)?, env.value(y, v, what)?]))
                        .collect::<Result<_, DataError>>()?,
                },
                GeomSpec::HalfSpace { normal, offset } => Shape::HalfSpace {
                    normal: vals(normal)?,
                    offset: env.value(offset, v, what)?,
                },
                GeomSpec::Union(a, b) => {
                    let (a, b) = pair(a, b)?;
                    Shape::Union(a, b)
                }
                GeomSpec::Intersect(a, b) => {
                    let (a, b) = pair(a, b)?;
                    Shape::Intersect(a, b)
                }
                GeomSpec::Minus(a, b) => {
                    let (a, b) = pair(a, b)?;
                    Shape::Minus(a, b)
                }
            })
        }
    }

    #[derive(Clone)]
    pub struct SetSpec {
        pub name: String,
        pub role: SetRole,
        /// Over the phase point; params may use the member loop `index`.
        pub phi: KRef,
        pub index: Option<usize>,
        pub window: Option<(KRef, KRef)>,
        pub geometry: Option<GeomSpec>,
        pub coords: Vec<usize>,
    }

    #[derive(Clone)]
    pub enum FunKind {
        TimeOnTask,
        Degree,
        Walk,
        Return(KRef),
    }

    #[derive(Clone)]
    pub struct FunSpec {
        /// e.g. `T`.
        pub letter: String,
        pub kind: FunKind,
        /// Index into [`Spec::sets`].
        pub set: usize,
        /// The member's source index value (a value of the set's loop).
        pub member: Index,
        pub loops: Vec<usize>,
    }

    #[derive(Clone)]
    pub struct IntSpec {
        pub name: String,
        pub q: KRef,
        pub loops: Vec<usize>,
    }

    /// One input of an endpoint piece.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum EndIn {
        T0,
        Tf,
        /// `x[index](t0)` (`final == false`) or `x[index](tf)`.
        State {
            final_: bool,
            index: usize,
        },
        Static(usize),
        /// A functional instance (by [`Spec::functionals`] index, in the
        /// piece's current loops).
        Functional(usize),
        Integral(usize),
    }

    /// Rows of the endpoint: the objective (group 0, no loops, `lo`/`hi`
    /// ignored) and constraint groups, one row per loop instance.
    #[derive(Clone, Debug, PartialEq)]
    pub struct RowGroup {
        pub name: String,
        pub loops: Vec<usize>,
        pub lo: f64,
        pub hi: f64,
    }

    /// A one-output kernel over selected endpoint inputs, added to the row of
    /// its group for the current values of the group's loops; `loops` starts
    /// with the group's loops (extra loops are sums).
    #[derive(Clone)]
    pub struct PieceSpec {
        pub f: KRef,
        pub inputs: Vec<EndIn>,
        pub group: usize,
        pub loops: Vec<usize>,
    }

    #[derive(Clone)]
    pub struct Spec {
        pub name: String,
        pub sizes: Vec<String>,
        pub data: Vec<DataDecl>,
        pub loops: Vec<LoopSpec>,
        pub states: Vec<VarSpec>,
        pub controls: Vec<VarSpec>,
        pub statics: Vec<VarSpec>,
        pub t0: TimeSpec,
        pub tf: TimeSpec,
        pub dynamics: KRef,
        pub path: Vec<PathSpec>,
        pub label: LabelSpec,
        pub label_names: Vec<String>,
        pub sets: Vec<SetSpec>,
        pub functionals: Vec<FunSpec>,
        pub integrals: Vec<IntSpec>,
        pub groups: Vec<RowGroup>,
        pub pieces: Vec<PieceSpec>,
    }

    fn derr(item: &str, message: impl Into<String>) -> DataError {
        DataError {
            item: item.to_string(),
            message: message.into(),
        }
    }

    fn shape_str(s: &[usize]) -> String {
        if s.is_empty() {
            "scalar".into()
        } else {
            s.iter().map(|n| format!("[{n}]")).collect()
        }
    }

    /// Data checked against the declarations.
    pub struct Env<'a> {
        pub sizes: Vec<usize>,
        pub values: Vec<(&'a [usize], &'a [f64])>,
        pub names: Vec<&'a str>,
    }

    impl Env<'_> {
        fn size_expr(&self, s: &SizeExpr) -> i64 {
            s.size.map_or(0, |k| self.sizes[k] as i64) + s.offset
        }
        fn index(&self, t: &Index, lv: &[i64]) -> i64 {
            t.var.map_or(0, |l| lv[l]) + t.size.map_or(0, |k| self.sizes[k] as i64) + t.offset
        }
        fn param(&self, s: &Src, lv: &[i64]) -> Result<f64, DataError> {
            match s {
                Src::Loop(l) => Ok(lv[*l] as f64),
                Src::Size(k) => Ok(self.sizes[*k] as f64),
                Src::Data { data, index } => self.entry(*data, index, None, lv),
                Src::DataWrapped {
                    data,
                    index,
                    wrap_dim,
                } => self.entry(*data, index, Some(*wrap_dim), lv),
            }
        }
        fn entry(
            &self,
            data: usize,
            index: &[Index],
            wrap: Option<usize>,
            lv: &[i64],
        ) -> Result<f64, DataError> {
            {
                {
                    let (shape, vals) = self.values[data];
                    let name = self.names[data];
                    if index.len() != shape.len() {
                        return Err(derr(name, "wrong number of indices"));
                    }
                    let mut flat = 0usize;
                    for (d, (t, &n)) in index.iter().zip(shape).enumerate() {
                        let mut i = self.index(t, lv);
                        if wrap == Some(d) && n > 0 {
                            i = i.rem_euclid(n as i64);
                        }
                        if i < 0 || i as usize >= n {
                            return Err(derr(
                                name,
                                format!(
                                    "index {} is out of range for shape {}",
                                    i + 1,
                                    shape_str(shape)
                                ),
                            ));
                        }
                        flat = flat * n + i as usize;
                    }
                    vals.get(flat)
                        .copied()
                        .ok_or_else(|| derr(name, "too few values"))
                }
            }
        }
        /// The parameter values of a kernel reference at loop values `lv`.
        pub fn params(&self, k: &KRef, lv: &[i64]) -> Result<Vec<f64>, DataError> {
            k.params.iter().map(|s| self.param(s, lv)).collect()
        }
        fn bound(&self, k: &KRef, lv: &[i64]) -> Result<Bound, DataError> {
            Ok(Bound {
                kernel: k.kernel.clone(),
                params: self.params(k, lv)?,
            })
        }
        /// Value of a kernel with input 0.
        fn value(&self, k: &KRef, lv: &[i64], what: &str) -> Result<f64, DataError> {
            let p = self.params(k, lv)?;
            let x = vec![0.0; k.kernel.nin()];
            let mut out = [0.0];
            if k.kernel.nout() != 1 {
                return Err(derr("", format!("{what}: expected a scalar kernel")));
            }
            k.kernel
                .eval(&x, &p, &mut out)
                .map_err(|e| derr("", format!("{what}: {e}")))?;
            Ok(out[0])
        }
    }

    fn instances(
        env: &Env,
        specs: &[LoopSpec],
        loops: &[usize],
        lv: &mut [i64],
        out: &mut Vec<Vec<i64>>,
    ) {
        match loops.split_first() {
            None => out.push(lv.to_vec()),
            Some((&l, rest)) => {
                let (lo, hi) = (env.size_expr(&specs[l].lo), env.size_expr(&specs[l].hi));
                let mut i = lo;
                while i <= hi {
                    lv[l] = i;
                    instances(env, specs, rest, lv, out);
                    i += 1;
                }
            }
        }
    }

    impl Spec {
        /// Checks `data` against the declarations (sizes inferred as in the
        /// language: an explicit integer under the size's name, else the
        /// extent of the first declared item using it) and returns the sizes.
        pub fn check_data<'a>(&'a self, data: &'a Data) -> Result<Env<'a>, DataError> {
            let mut sizes: Vec<Option<usize>> = vec![None; self.sizes.len()];
            for (k, s) in self.sizes.iter().enumerate() {
                if let Some((shape, v)) = data.items.get(s) {
                    let n = v.first().copied().unwrap_or(-1.0);
                    if !shape.is_empty() || n < 0.0 || n.fract() != 0.0 || n > 1e9 {
                        return Err(derr(s, "a size must be a non-negative integer"));
                    }
                    sizes[k] = Some(n as usize);
                }
            }
            let mut values = Vec::with_capacity(self.data.len());
            let mut names = Vec::with_capacity(self.data.len());
            for d in &self.data {
                let (shape, vals) = match (data.items.get(&d.name), &d.default) {
                    (Some((s, v)), _) => (s.as_slice(), v.as_slice()),
                    (None, Some((s, v))) => (s.as_slice(), v.as_slice()),
                    (None, None) => return Err(derr(&d.name, "missing from the data")),
                };
                if vals.len() != shape.iter().product::<usize>() {
                    return Err(derr(&d.name, "number of values does not match the shape"));
                }
                let empty_ok = shape == [0] && !d.shape.is_empty();
                if shape.len() != d.shape.len() && !empty_ok {
                    return Err(derr(
                        &d.name,
                        format!(
                            "declared with {} indices, the data has shape {}",
                            d.shape.len(),
                            shape_str(shape)
                        ),
                    ));
                }
                for (k, e) in d.shape.iter().enumerate() {
                    let n = if empty_ok && k > 0 {
                        continue;
                    } else {
                        shape[k]
                    };
                    match e {
                        Extent::Fixed(m) if *m != n => {
                            return Err(derr(
                                &d.name,
                                format!("extent {} is {n}, expected {m}", k + 1),
                            ))
                        }
                        Extent::Fixed(_) => {}
                        Extent::Size(s) => match sizes[*s] {
                            Some(m) if m != n => {
                                return Err(derr(
                                    &d.name,
                                    format!(
                                        "extent {} is {n}, but {} = {m}",
                                        k + 1,
                                        self.sizes[*s]
                                    ),
                                ))
                            }
                            Some(_) => {}
                            None => sizes[*s] = Some(n),
                        },
                    }
                }
                values.push((shape, vals));
                names.push(d.name.as_str());
            }
            let sizes = sizes
                .into_iter()
                .zip(&self.sizes)
                .map(|(s, name)| s.ok_or_else(|| derr(name, "size is not determined by the data")))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(Env {
                sizes,
                values,
                names,
            })
        }

        /// Builds the problem instance for `data`.
        pub fn instantiate(&self, data: &Data) -> Result<Problem, DataError> {
            let env = self.check_data(data)?;
            let mut lv = vec![0i64; self.loops.len()];
            let var = |v: &VarSpec, lv: &[i64]| -> Result<Var, DataError> {
                Ok(Var {
                    name: v.name.clone(),
                    lo: match &v.lo {
                        Some(k) => env.value(k, lv, &v.name)?,
                        None => f64::NEG_INFINITY,
                    },
                    hi: match &v.hi {
                        Some(k) => env.value(k, lv, &v.name)?,
                        None => f64::INFINITY,
                    },
                })
            };
            let states = self
                .states
                .iter()
                .map(|v| var(v, &lv))
                .collect::<Result<Vec<_>, _>>()?;
            let controls = self
                .controls
                .iter()
                .map(|v| var(v, &lv))
                .collect::<Result<Vec<_>, _>>()?;
            let statics = self
                .statics
                .iter()
                .map(|v| var(v, &lv))
                .collect::<Result<Vec<_>, _>>()?;
            let time = |t: &TimeSpec, what: &str| -> Result<(f64, f64), DataError> {
                match t {
                    TimeSpec::Fixed(k) => {
                        let v = env.value(k, &lv, what)?;
                        Ok((v, v))
                    }
                    TimeSpec::Free { lo, hi } => Ok((
                        match lo {
                            Some(k) => env.value(k, &lv, what)?,
                            None => f64::NEG_INFINITY,
                        },
                        match hi {
                            Some(k) => env.value(k, &lv, what)?,
                            None => f64::INFINITY,
                        },
                    )),
                }
            };
            let t0 = time(&self.t0, "t0")?;
            let tf = time(&self.tf, "tf")?;
            let dynamics = env.bound(&self.dynamics, &lv)?;
            let mut path = Vec::new();
            for p in &self.path {
                let mut inst = Vec::new();
                instances(&env, &self.loops, &p.loops, &mut lv, &mut inst);
                for v in inst {
                    let suffix = self.loop_suffix(&p.loops, &v);
                    path.push(PathFn {
                        g: env.bound(&p.g, &v)?,
                        lo: p.lo.clone(),
                        hi: p.hi.clone(),
                        names: p.names.iter().map(|n| format!("{n}{suffix}")).collect(),
                    });
                }
            }
            let label = match &self.label {
                LabelSpec::Explicit(k) => LabelMap::Explicit(env.bound(k, &lv)?),
                LabelSpec::Algebraic { first } => LabelMap::Algebraic { first: *first },
            };
            // Sets and their members.
            let mut sets = Vec::new();
            let mut member_pos: Vec<std::collections::HashMap<i64, usize>> = Vec::new();
            for s in &self.sets {
                let loops: Vec<usize> = s.index.into_iter().collect();
                let mut inst = Vec::new();
                instances(&env, &self.loops, &loops, &mut lv, &mut inst);
                let mut members = Vec::new();
                let mut pos = std::collections::HashMap::new();
                for v in inst {
                    let index = s.index.map_or(0, |l| v[l]);
                    let window = match &s.window {
                        Some((a, b)) => {
                            Some((env.value(a, &v, &s.name)?, env.value(b, &v, &s.name)?))
                        }
                        None => None,
                    };
                    let shape = match &s.geometry {
                        Some(g) => Some(g.eval(&env, &v, &s.name)?),
                        None => None,
                    };
                    let geometry = shape.as_ref().and_then(Shape::plane);
                    pos.insert(index, members.len());
                    members.push(Member {
                        index,
                        params: env.params(&s.phi, &v)?,
                        window,
                        geometry,
                        shape,
                    });
                }
                member_pos.push(pos);
                sets.push(SetFamily {
                    name: s.name.clone(),
                    role: s.role,
                    phi: s.phi.kernel.clone(),
                    members,
                    coords: s.coords.clone(),
                    singleton: s.index.is_none(),
                });
            }
            // Functional instances, keyed by (spec index, loop values).
            let mut functionals = Vec::new();
            let mut fun_pos: std::collections::HashMap<(usize, Vec<i64>), usize> =
                std::collections::HashMap::new();
            for (k, f) in self.functionals.iter().enumerate() {
                let mut inst = Vec::new();
                instances(&env, &self.loops, &f.loops, &mut lv, &mut inst);
                for v in inst {
                    let m = env.index(&f.member, &v);
                    let set = &self.sets[f.set];
                    let Some(&member) = member_pos[f.set].get(&m) else {
                        return Err(derr(
                            "",
                            format!(
                                "{}[{}[{m}]]: {} has no member {m}",
                                f.letter, set.name, set.name
                            ),
                        ));
                    };
                    let kind = match &f.kind {
                        FunKind::TimeOnTask => FunctionalKind::TimeOnTask,
                        FunKind::Degree => FunctionalKind::Degree,
                        FunKind::Walk => FunctionalKind::Walk,
                        FunKind::Return(r) => FunctionalKind::Return(env.bound(r, &v)?),
                    };
                    let key: Vec<i64> = f.loops.iter().map(|&l| v[l]).collect();
                    fun_pos.insert((k, key), functionals.len());
                    let target = if set.index.is_none() {
                        set.name.clone()
                    } else {
                        format!("{}[{m}]", set.name)
                    };
                    functionals.push(Functional {
                        name: format!("{}[{target}]", f.letter),
                        kind,
                        family: f.set,
                        member,
                    });
                }
            }
            let mut integrals = Vec::new();
            let mut int_pos: std::collections::HashMap<(usize, Vec<i64>), usize> =
                std::collections::HashMap::new();
            for (k, q) in self.integrals.iter().enumerate() {
                let mut inst = Vec::new();
                instances(&env, &self.loops, &q.loops, &mut lv, &mut inst);
                for v in inst {
                    let key: Vec<i64> = q.loops.iter().map(|&l| v[l]).collect();
                    int_pos.insert((k, key), integrals.len());
                    integrals.push((
                        format!("{}{}", q.name, self.loop_suffix(&q.loops, &v)),
                        env.bound(&q.q, &v)?,
                    ));
                }
            }
            // Endpoint rows.
            let nx = states.len();
            let nfun = functionals.len();
            let nint = integrals.len();
            let ne = 2 + 2 * nx + nfun + nint + statics.len();
            let mut row_of: std::collections::HashMap<(usize, Vec<i64>), usize> =
                std::collections::HashMap::new();
            let (mut lo, mut hi, mut names) = (Vec::new(), Vec::new(), Vec::new());
            for (g, grp) in self.groups.iter().enumerate() {
                let mut inst = Vec::new();
                instances(&env, &self.loops, &grp.loops, &mut lv, &mut inst);
                for v in inst {
                    let key: Vec<i64> = grp.loops.iter().map(|&l| v[l]).collect();
                    row_of.insert((g, key), names.len());
                    if g == 0 {
                        lo.push(f64::NEG_INFINITY);
                        hi.push(f64::INFINITY);
                    } else {
                        lo.push(grp.lo);
                        hi.push(grp.hi);
                    }
                    names.push(format!("{}{}", grp.name, self.loop_suffix(&grp.loops, &v)));
                }
            }
            let mut pieces = Vec::new();
            for p in &self.pieces {
                let mut inst = Vec::new();
                instances(&env, &self.loops, &p.loops, &mut lv, &mut inst);
                let grp = &self.groups[p.group];
                for v in inst {
                    let key: Vec<i64> = grp.loops.iter().map(|&l| v[l]).collect();
                    let Some(&row) = row_of.get(&(p.group, key)) else {
                        continue;
                    };
                    let mut inputs = Vec::with_capacity(p.inputs.len());
                    for i in &p.inputs {
                        inputs.push(match *i {
                            EndIn::T0 => 0,
                            EndIn::State {
                                final_: false,
                                index,
                            } => 1 + index,
                            EndIn::Tf => 1 + nx,
                            EndIn::State {
                                final_: true,
                                index,
                            } => 2 + nx + index,
                            EndIn::Functional(k) => {
                                let key: Vec<i64> =
                                    self.functionals[k].loops.iter().map(|&l| v[l]).collect();
                                match fun_pos.get(&(k, key)) {
                                    Some(&pos) => 2 + 2 * nx + pos,
                                    None => {
                                        return Err(derr(
                                            "",
                                            format!(
                                                "{}: functional instance out of range",
                                                grp.name
                                            ),
                                        ))
                                    }
                                }
                            }
                            EndIn::Integral(k) => {
                                let key: Vec<i64> =
                                    self.integrals[k].loops.iter().map(|&l| v[l]).collect();
                                match int_pos.get(&(k, key)) {
                                    Some(&pos) => 2 + 2 * nx + nfun + pos,
                                    None => {
                                        return Err(derr(
                                            "",
                                            format!("{}: integral instance out of range", grp.name),
                                        ))
                                    }
                                }
                            }
                            EndIn::Static(k) => 2 + 2 * nx + nfun + nint + k,
                        });
                    }
                    pieces.push(Piece {
                        f: env.bound(&p.f, &v)?,
                        inputs,
                        rows: vec![row],
                    });
                }
            }
            let nrows = names.len();
            let comp = Composite::new(ne, nrows, pieces).map_err(|m| derr("", m))?;
            // `Endpoint::lo/hi/names` describe the constraint rows `b` only;
            // row 0 of the kernel is the objective `J`.
            if !names.is_empty() {
                lo.remove(0);
                hi.remove(0);
                names.remove(0);
            }
            Ok(Problem {
                name: self.name.clone(),
                states,
                controls,
                statics,
                t0,
                tf,
                dynamics,
                path,
                label,
                label_names: self.label_names.clone(),
                sets,
                functionals,
                integrals,
                endpoint: Endpoint {
                    f: Bound {
                        kernel: Arc::new(comp),
                        params: Vec::new(),
                    },
                    lo,
                    hi,
                    names,
                },
                hints: Hints::default(),
            })
        }

        fn loop_suffix(&self, loops: &[usize], lv: &[i64]) -> String {
            if loops.is_empty() {
                return String::new();
            }
            let parts: Vec<String> = loops
                .iter()
                .map(|&l| format!("{}={}", self.loops[l].name, lv[l]))
                .collect();
            format!(" ({})", parts.join(", "))
        }
    }
}
