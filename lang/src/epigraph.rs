//! Epigraph reformulation of nonsmooth running costs (IR → IR).
//!
//! `minimize ∫‖w‖` (or `dist2(l)`, `dist1(l)`, `distinf(l)`) has an
//! integrand that is not differentiable where its argument vanishes, and a
//! collocation SQP does not settle on it. When the objective is minimised
//! and increases with such an integral, every nonsmooth term of the
//! integrand is replaced by a value `s` bounded below by the term through
//! smooth path rows, with a new control in `s`:
//!
//! | term (smooth `e`, `A = Σ e_j²`)   | rows (all `>= 0`)          |
//! |-----------------------------------|----------------------------|
//! | `‖e‖₂ = sqrt(A)`                  | one norm row (see [`Form`]) |
//! | `|e|`                             | `s − e`, `s + e`           |
//! | `max(|e_1|, y_2, …)` (e.g. `distinf`) | `s ∓ e_1`, `s − y_2`, … |
//!
//! In the default [`Form::Shifted`], `s = N + σ` with the new control `σ`
//! and the smooth over-estimate `N = sqrt(Σ sq + δ²)` of the term, so a
//! guess that knows nothing of `σ` (`σ = 0`) is strictly feasible and the
//! integrand keeps curvature in `e`; the norm row is
//! `(δ² + 2Nσ + σ²) / (2N + σ) >= 0` (that is `(s² − A) / (s + N)`) with
//! `σ >= −δ`. [`Form::Quadratic`] (`s² − A >= 0`, `s >= 0`) and
//! [`Form::Normalized`] are the plain forms with `s = σ`.
//!
//! Every row set describes exactly `s >= term` (for a norm with `s >= 0`,
//! which the bound ensures). Since the objective increases with `∫ c·s`
//! (`c > 0`), at a minimiser `s = term` almost everywhere: the
//! reformulation is exact, and all its functions are smooth.
//!
//! Terms are found in the integrand's additive structure: sums,
//! differences, negation and multiplication / division by numeric
//! constants; a nonsmooth term with a positive total coefficient is
//! replaced, equal terms share one control. Anything else is left as it is
//! and named in [`Epigraph::notes`]: a nonsmooth term with a negative
//! coefficient or inside another function, a norm inside a `max`, an
//! integral under `maximize` or entering the objective with a coefficient
//! that is not a positive number, an integral that also appears in a
//! constraint or a sum, an integral inside a loop.
//!
//! New controls are appended after the model's controls (every pointwise
//! slot after them shifts), named `epi_<v>` after the control vector they
//! bound (`epi_w` for `‖w‖`, `epi_w[1]` for `|w[1]|`) or `epi<k>`, made
//! unique. Their path rows are appended after the model's.
//! [`Options::regularize`] optionally adds `ρ·s²` to the integrand (off by
//! default).
//!
//! The integral keeps its [`IntegralKind`](crate::ir::IntegralKind): its
//! value is the original one at the optimum. A verifier re-evaluating the
//! new integral reports `∫ c·s >= ∫ c·term` (equal up to the solver's
//! tolerance, plus `ρ∫s²` when regularised); to report the original value
//! exactly, judge the solution against the original model with the
//! auxiliary controls dropped ([`Epigraph::original_controls`] says where
//! they start), as `tgxc solve` does.

use crate::ir::{
    EndVar, ExprId, Graph, IntegralId, Kernel, Model, PathConstraint, Sense, Variable,
};
use std::collections::HashMap;
use tgx_sym::{Node, Op};

/// How the row of a norm term is written.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Form {
    /// `s² − A >= 0`: polynomial, but at `s = 0` its gradient has no `s`
    /// component, so a start with `s = 0` and `e != 0` linearises to a row
    /// that only shrinks `e`.
    Quadratic,
    /// `(s² − A) / (s + sqrt(A + δ²)) >= 0`: the same set for `s >= 0`,
    /// close to `s − ‖e‖` (slope ≈ 1 in `s`) wherever `‖e‖ >> δ`, including
    /// at `s = 0`; smooth for `δ > 0`.
    Normalized { delta: f64 },
    /// The term is bounded by `N + σ` with the control `σ` and the smooth
    /// over-estimate `N = sqrt(Σ sq + δ²)` of the term (`Σ sq = A` for a
    /// norm, `Σ e_k²` over the leaves of an `abs` / `max`): the rows of
    /// `s = N + σ` as above, the norm row written as
    /// `(δ² + 2Nσ + σ²) / (2N + σ)`; `σ >= -δ` for a norm. At `σ = 0`
    /// (what a guess that knows nothing of `σ` sets) every row holds
    /// strictly, and the integrand's smooth part `N` gives the QP
    /// curvature in `e`; exact like the others (`σ = term − N` at the
    /// optimum).
    Shifted { delta: f64 },
}

/// Options of [`apply_with`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    pub form: Form,
    /// Weight `ρ` of a regulariser `ρ·∫ Σ s_k²` added to the objective
    /// integrand (0: none). With `time t in [0, 1]` and `∫‖w‖`, any
    /// re-timing of a route has the same cost; a small `ρ` prefers the
    /// constant-speed one. It changes the optimum by `O(ρ)`.
    pub regularize: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            form: Form::Shifted { delta: 1.0 },
            regularize: 0.0,
        }
    }
}

/// One auxiliary control and what it bounds.
#[derive(Clone, Debug, PartialEq)]
pub struct AuxControl {
    /// Index in the new model's [`Model::controls`].
    pub control: usize,
    pub name: String,
    /// The integral whose integrand it enters.
    pub integral: IntegralId,
    /// Its coefficient in that integrand.
    pub coefficient: f64,
    /// The replaced term, as text (over the original model's slots).
    pub term: String,
    /// What stands for the term in the new integrand and rows: the
    /// control, or `N + control` ([`Form::Shifted`]), as text.
    pub value: String,
    /// Indices of its rows in the new model's [`Model::path`].
    pub rows: Vec<usize>,
}

/// The result of [`apply`].
#[derive(Clone, Debug)]
pub struct Epigraph {
    /// The reformulated model (a copy of the input when nothing applied).
    pub model: Model,
    /// The auxiliary controls, in control order (empty: nothing applied).
    pub controls: Vec<AuxControl>,
    /// Controls of the input model (the auxiliary ones follow them).
    pub original_controls: usize,
    /// What was left as it is, and why (one line each).
    pub notes: Vec<String>,
}

impl Epigraph {
    /// Whether the model was changed.
    pub fn applied(&self) -> bool {
        !self.controls.is_empty()
    }
}

/// [`apply_with`] with the default options.
pub fn apply(m: &Model) -> Epigraph {
    apply_with(m, Options::default())
}

/// A row of an auxiliary control `s`: `s − y >= 0` or the norm row of `A`.
#[derive(Clone, Copy, Debug)]
enum Row {
    Linear(ExprId),
    Norm(ExprId),
}

/// A nonsmooth term found in an integrand.
struct Term {
    integral: IntegralId,
    expr: ExprId,
    coefficient: f64,
    rows: Vec<Row>,
    /// `Σ sq >= term²` (for the shifted form).
    squares: Vec<ExprId>,
}

/// Reformulates `m` (see the module docs).
pub fn apply_with(m: &Model, opts: Options) -> Epigraph {
    let mut out = m.clone();
    let mut notes = Vec::new();
    let nu0 = m.controls.len();
    let candidates = objective_integrals(&mut out, &mut notes);
    let g = &mut out.graph;
    let mut terms: Vec<Term> = Vec::new();
    // Per candidate integral: the smooth rest `Σ c·e`.
    let mut rests: Vec<(IntegralId, Vec<(ExprId, f64)>)> = Vec::new();
    for k in candidates {
        let e = m.integrals[k].integrand.expr;
        let mut found: Vec<(ExprId, f64)> = Vec::new();
        let mut rest: Vec<(ExprId, f64)> = Vec::new();
        split(g, e, 1.0, &mut found, &mut rest);
        // Merge equal terms (hash-consed: equal ids are equal expressions).
        let mut merged: Vec<(ExprId, f64)> = Vec::new();
        for (t, c) in found {
            match merged.iter_mut().find(|(u, _)| *u == t) {
                Some(x) => x.1 += c,
                None => merged.push((t, c)),
            }
        }
        let before = terms.len();
        for (t, c) in merged {
            let rows = if c > 0.0 { classify(g, t) } else { None };
            match rows {
                Some((rows, squares)) => terms.push(Term {
                    integral: k,
                    expr: t,
                    coefficient: c,
                    rows,
                    squares,
                }),
                None => {
                    notes.push(format!(
                        "integral #{k}: the nonsmooth term `{}` (coefficient {}) is kept as it is{}",
                        m.show_expr(t, &m.integrals[k].integrand.params),
                        crate::ir::fmt_num(c),
                        if c > 0.0 {
                            ""
                        } else {
                            ": a negative coefficient has no epigraph"
                        }
                    ));
                    rest.push((t, c));
                }
            }
        }
        if terms.len() > before {
            rests.push((k, rest));
        }
    }
    if terms.is_empty() {
        return Epigraph {
            model: out,
            controls: Vec::new(),
            original_controls: nu0,
            notes,
        };
    }

    // Shift every pointwise slot after the controls by the new controls.
    let naux = terms.len() as u32;
    let lay = m.layout;
    let first_shifted = (lay.nx + lay.nu) as u32;
    let mut shift = Shift {
        from: first_shifted,
        by: naux,
        memo: HashMap::new(),
    };
    shift_model(&mut out, &mut shift);
    out.layout.nu += terms.len();
    let g = &mut out.graph;

    // Names.
    let mut taken: Vec<String> = m
        .states
        .iter()
        .chain(&m.controls)
        .chain(&m.statics)
        .map(|v| v.name.clone())
        .chain(std::iter::once(m.time.var.clone()))
        .chain(std::iter::once(m.label.name.clone()))
        .collect();
    let mut aux = Vec::new();
    let mut s_of_term: Vec<ExprId> = Vec::new();
    let mut n_of_term: Vec<Option<ExprId>> = Vec::new();
    let mut sigma_of_term: Vec<ExprId> = Vec::new();
    for (j, t) in terms.iter().enumerate() {
        let base = aux_name(m, g, t.expr, j);
        let mut name = base.clone();
        let mut n = 2;
        while taken.contains(&name) {
            name = format!("{base}_{n}");
            n += 1;
        }
        taken.push(name.clone());
        // A norm row also holds for `s <= -‖e‖`: a bound keeps `s >= 0`
        // (shifted form: `s = N + σ >= 0` for `σ >= -δ` since `N >= δ`).
        let has_norm = t.rows.iter().any(|r| matches!(r, Row::Norm(_)));
        let lo = match opts.form {
            _ if !has_norm => None,
            Form::Shifted { delta } => Some(-delta),
            _ => Some(0.0),
        };
        let lo = lo.map(|v| Kernel {
            expr: g.constant(v),
            params: Vec::new(),
        });
        out.controls.push(Variable {
            name: name.clone(),
            lo,
            hi: None,
            span: m.integrals[t.integral].span,
        });
        let sigma = g.var(lay.control(nu0 + j));
        // The value standing for the term: `σ`, or `N + σ` with
        // `N = sqrt(Σ sq + δ²)`.
        let (value, n_shift) = match opts.form {
            Form::Shifted { delta } => {
                let sq: Vec<ExprId> = t.squares.iter().map(|&q| shift.expr(g, q)).collect();
                let sum = g.sum(&sq);
                let d2 = g.constant(delta * delta);
                let a = g.add(sum, d2);
                let n = g.sqrt(a);
                (g.add(n, sigma), Some(n))
            }
            _ => (sigma, None),
        };
        s_of_term.push(value);
        n_of_term.push(n_shift);
        sigma_of_term.push(sigma);
        aux.push(AuxControl {
            control: nu0 + j,
            name,
            integral: t.integral,
            coefficient: t.coefficient,
            term: m.show_expr(t.expr, &m.integrals[t.integral].integrand.params),
            value: String::new(),
            rows: Vec::new(),
        });
    }
    for (j, a) in aux.iter_mut().enumerate() {
        a.value = out.show_expr(s_of_term[j], &m.integrals[a.integral].integrand.params);
    }
    let g = &mut out.graph;

    // Rows.
    for (j, t) in terms.iter().enumerate() {
        let s = s_of_term[j];
        let params = m.integrals[t.integral].integrand.params.clone();
        for r in &t.rows {
            let expr = match *r {
                Row::Linear(y) => {
                    let y = shift.expr(g, y);
                    g.sub(s, y)
                }
                Row::Norm(a) => match (opts.form, n_of_term[j]) {
                    // `s = N + σ`, `N² = A + δ²`: `s² − A = δ² + 2Nσ + σ²`,
                    // over `s + N = 2N + σ > 0`.
                    (Form::Shifted { delta }, Some(n)) => {
                        let sigma = sigma_of_term[j];
                        let d2 = g.constant(delta * delta);
                        let two = g.constant(2.0);
                        let tn = g.mul(two, n);
                        let a1 = g.mul(tn, sigma);
                        let s2 = g.powi(sigma, 2);
                        let num0 = g.add(d2, a1);
                        let num = g.add(num0, s2);
                        let den = g.add(tn, sigma);
                        g.div(num, den)
                    }
                    _ => {
                        let a = shift.expr(g, a);
                        norm_row(g, s, a, opts.form)
                    }
                },
            };
            aux[j].rows.push(out.path.len());
            out.path.push(PathConstraint {
                loops: Vec::new(),
                g: Kernel {
                    expr,
                    params: params.clone(),
                },
                lo: 0.0,
                hi: f64::INFINITY,
                span: m.integrals[t.integral].span,
            });
        }
    }

    // New integrands: the smooth rest plus Σ c·s (plus the regulariser).
    for (k, rest) in rests {
        let mut parts: Vec<ExprId> = Vec::new();
        for (e, c) in rest {
            let e = shift.expr(g, e);
            parts.push(scaled(g, e, c));
        }
        for (j, t) in terms.iter().enumerate() {
            if t.integral != k {
                continue;
            }
            parts.push(scaled(g, s_of_term[j], t.coefficient));
            if opts.regularize > 0.0 {
                let sq = g.powi(s_of_term[j], 2);
                parts.push(scaled(g, sq, opts.regularize));
            }
        }
        let e = g.sum(&parts);
        out.integrals[k].integrand.expr = e;
    }
    Epigraph {
        model: out,
        controls: aux,
        original_controls: nu0,
        notes,
    }
}

/// `c·e`, without the factor when `c = 1`.
fn scaled(g: &mut Graph, e: ExprId, c: f64) -> ExprId {
    if c == 1.0 {
        e
    } else {
        let k = g.constant(c);
        g.mul(k, e)
    }
}

/// The row of `s >= sqrt(a)` in the chosen form.
fn norm_row(g: &mut Graph, s: ExprId, a: ExprId, form: Form) -> ExprId {
    let s2 = g.powi(s, 2);
    let num = g.sub(s2, a);
    match form {
        Form::Quadratic => num,
        Form::Normalized { delta } | Form::Shifted { delta } => {
            let d2 = g.constant(delta * delta);
            let ad = g.add(a, d2);
            let r = g.sqrt(ad);
            let den = g.add(s, r);
            g.div(num, den)
        }
    }
}

/// The integrals the objective increases with (positive constant
/// coefficient, minimised form), used nowhere else, outside loops.
fn objective_integrals(m: &mut Model, notes: &mut Vec<String>) -> Vec<IntegralId> {
    let mut out = Vec::new();
    let obj = m.objective.expr.clone();
    let sign = match m.objective.sense {
        Sense::Minimize => 1.0,
        Sense::Maximize => -1.0,
    };
    for (slot, v) in obj.vars.iter().enumerate() {
        let EndVar::Integral(k) = *v else { continue };
        if out.contains(&k) || k >= m.integrals.len() {
            continue;
        }
        let e = m.integrals[k].integrand.expr;
        if !has_nonsmooth(&m.graph, e) {
            continue;
        }
        let d = m.graph.diff(obj.expr, slot as u32);
        let coef = m.graph.as_const(d);
        let why = if !m.integrals[k].loops.is_empty() {
            Some("it is inside a loop".to_string())
        } else if m.constraints.iter().any(|c| c.g.vars.contains(v))
            || m.reductions.iter().any(|r| r.body.vars.contains(v))
        {
            Some("it also appears in a constraint or a sum".to_string())
        } else {
            match coef {
                Some(c) if sign * c > 0.0 => None,
                Some(_) if sign < 0.0 => Some("the objective is maximised".to_string()),
                Some(c) => Some(format!(
                    "the objective decreases with it (coefficient {})",
                    crate::ir::fmt_num(c)
                )),
                None => Some(
                    "its coefficient in the objective is not a constant (its sign is unknown)"
                        .to_string(),
                ),
            }
        };
        match why {
            None => out.push(k),
            Some(w) => notes.push(format!(
                "integral #{k} (`{}`) keeps its nonsmooth integrand: {w}",
                m.show(&m.integrals[k].integrand)
            )),
        }
    }
    out
}

/// Whether `e` has a nonsmooth op or a norm `sqrt(Σ e_j²)`.
fn has_nonsmooth(g: &Graph, e: ExprId) -> bool {
    crate::sub::reachable(g, &[e])
        .into_iter()
        .any(|id| match *g.node(id) {
            Node::Unary(Op::Sqrt, a) => is_sum_of_squares(g, a),
            Node::Unary(op, _) | Node::Binary(op, _, _) => !op.is_smooth(),
            _ => false,
        })
}

/// Splits `c·e` into nonsmooth terms and a rest along sums, differences,
/// negation and constant factors.
fn split(
    g: &Graph,
    e: ExprId,
    c: f64,
    terms: &mut Vec<(ExprId, f64)>,
    rest: &mut Vec<(ExprId, f64)>,
) {
    if !has_nonsmooth(g, e) {
        rest.push((e, c));
        return;
    }
    match *g.node(e) {
        Node::Binary(Op::Add, a, b) => {
            split(g, a, c, terms, rest);
            split(g, b, c, terms, rest);
        }
        Node::Binary(Op::Sub, a, b) => {
            split(g, a, c, terms, rest);
            split(g, b, -c, terms, rest);
        }
        Node::Unary(Op::Neg, a) => split(g, a, -c, terms, rest),
        Node::Binary(Op::Mul, a, b) if g.as_const(a).is_some() => {
            split(g, b, c * g.as_const(a).unwrap_or(1.0), terms, rest)
        }
        Node::Binary(Op::Mul, a, b) if g.as_const(b).is_some() => {
            split(g, a, c * g.as_const(b).unwrap_or(1.0), terms, rest)
        }
        Node::Binary(Op::Div, a, b) if g.as_const(b).is_some_and(|k| k != 0.0) => {
            split(g, a, c / g.as_const(b).unwrap_or(1.0), terms, rest)
        }
        _ => terms.push((e, c)),
    }
}

/// `a = Σ k_j·e_j²` with numeric `k_j > 0` and smooth `e_j`.
fn is_sum_of_squares(g: &Graph, a: ExprId) -> bool {
    match *g.node(a) {
        Node::Binary(Op::Add, x, y) => is_sum_of_squares(g, x) && is_sum_of_squares(g, y),
        Node::Binary(Op::Mul, k, x) if g.as_const(k).is_some_and(|k| k > 0.0) => {
            is_sum_of_squares(g, x)
        }
        Node::Binary(Op::Mul, x, k) if g.as_const(k).is_some_and(|k| k > 0.0) => {
            is_sum_of_squares(g, x)
        }
        Node::Unary(Op::Powi(2), x) => !has_nonsmooth(g, x),
        Node::Binary(Op::Mul, x, y) if x == y => !has_nonsmooth(g, x),
        _ => false,
    }
}

/// The rows of a term and the squares whose sum bounds it (`Σ sq >=
/// term²`), or `None` when it has no epigraph form here (a norm is only
/// taken alone, not as a leaf of a `max`).
fn classify(g: &mut Graph, t: ExprId) -> Option<(Vec<Row>, Vec<ExprId>)> {
    let mut leaves = Vec::new();
    flatten_max(g, t, &mut leaves);
    let mut rows = Vec::new();
    let mut squares = Vec::new();
    let single = leaves.len() == 1;
    for l in leaves {
        match *g.node(l) {
            Node::Unary(Op::Abs, x) if !has_nonsmooth(g, x) => {
                rows.push(Row::Linear(x));
                let nx = g.neg(x);
                rows.push(Row::Linear(nx));
                squares.push(g.powi(x, 2));
            }
            Node::Unary(Op::Sqrt, a) if single && is_sum_of_squares(g, a) => {
                rows.push(Row::Norm(a));
                squares.push(a);
            }
            _ if !has_nonsmooth(g, l) => {
                rows.push(Row::Linear(l));
                squares.push(g.powi(l, 2));
            }
            _ => return None,
        }
    }
    Some((rows, squares))
}

fn flatten_max(g: &Graph, e: ExprId, out: &mut Vec<ExprId>) {
    match *g.node(e) {
        Node::Binary(Op::Max, a, b) => {
            flatten_max(g, a, out);
            flatten_max(g, b, out);
        }
        _ => out.push(e),
    }
}

/// `epi_w` when the term uses exactly the components of one control
/// vector `w[..]`, `epi_w[1]` for one component, else `epi<j+1>`.
fn aux_name(m: &Model, g: &Graph, t: ExprId, j: usize) -> String {
    let lay = m.layout;
    let deps = crate::sub::var_deps(g, &[t]);
    let names: Option<Vec<&str>> = deps
        .iter()
        .map(|&s| {
            let s = s as usize;
            (s >= lay.nx && s < lay.nx + lay.nu).then(|| m.controls[s - lay.nx].name.as_str())
        })
        .collect();
    let fallback = format!("epi{}", j + 1);
    let Some(names) = names.filter(|n| !n.is_empty()) else {
        return fallback;
    };
    let base = |n: &str| n.split('[').next().unwrap_or(n).to_string();
    let b = base(names[0]);
    if names.iter().any(|n| base(n) != b) {
        return fallback;
    }
    let members = m.controls.iter().filter(|v| base(&v.name) == b).count();
    if names.len() == members {
        format!("epi_{b}")
    } else if names.len() == 1 {
        format!("epi_{}", names[0])
    } else {
        fallback
    }
}

/// Renumbers pointwise `Var` slots `>= from` by `+by`.
struct Shift {
    from: u32,
    by: u32,
    memo: HashMap<ExprId, ExprId>,
}

impl Shift {
    fn expr(&mut self, g: &mut Graph, e: ExprId) -> ExprId {
        if let Some(&r) = self.memo.get(&e) {
            return r;
        }
        let (from, by) = (self.from, self.by);
        let r = g.substitute(&[e], |g, n| match *n {
            Node::Var(s) if s >= from => Some(g.var(s + by)),
            _ => None,
        })[0];
        self.memo.insert(e, r);
        r
    }

    fn kernel(&mut self, g: &mut Graph, k: &mut Kernel) {
        k.expr = self.expr(g, k.expr);
    }

    fn opt(&mut self, g: &mut Graph, k: &mut Option<Kernel>) {
        if let Some(k) = k {
            self.kernel(g, k);
        }
    }
}

/// Applies `shift` to every pointwise expression of `m` (endpoint kernels
/// are over endpoint vars and stay).
fn shift_model(m: &mut Model, shift: &mut Shift) {
    use crate::ir::{Connexion, FunctionalKind, SetShape, TimeEnd};
    let g = &mut m.graph;
    for t in [&mut m.time.t0, &mut m.time.tf] {
        match t {
            TimeEnd::Fixed(k) => shift.kernel(g, k),
            TimeEnd::Free { lo, hi } => {
                shift.opt(g, lo);
                shift.opt(g, hi);
            }
        }
    }
    for v in m
        .states
        .iter_mut()
        .chain(&mut m.controls)
        .chain(&mut m.statics)
    {
        shift.opt(g, &mut v.lo);
        shift.opt(g, &mut v.hi);
    }
    match &mut m.label.connexion {
        Connexion::Explicit(ks) | Connexion::Implicit(ks) => {
            for k in ks {
                shift.kernel(g, k);
            }
        }
        Connexion::None => {}
    }
    for k in &mut m.dynamics {
        shift.kernel(g, k);
    }
    for p in &mut m.path {
        shift.kernel(g, &mut p.g);
    }
    fn shape(g: &mut Graph, shift: &mut Shift, s: &mut SetShape) {
        let mut all = |g: &mut Graph, xs: &mut [ExprId]| {
            for x in xs {
                *x = shift.expr(g, *x);
            }
        };
        match s {
            SetShape::Ball { center, radius } => {
                all(g, center);
                all(g, std::slice::from_mut(radius));
            }
            SetShape::Ellipse {
                center,
                axes,
                angle,
            } => {
                all(g, center);
                all(g, axes);
                if let Some(a) = angle {
                    all(g, std::slice::from_mut(a));
                }
            }
            SetShape::Box { lo, hi } => {
                all(g, lo);
                all(g, hi);
            }
            SetShape::Polygon { vertices } => {
                for v in vertices {
                    all(g, v);
                }
            }
            SetShape::HalfSpace { normal, offset } => {
                all(g, normal);
                all(g, std::slice::from_mut(offset));
            }
            SetShape::Implicit(gs) => all(g, gs),
            SetShape::Union(a, b) | SetShape::Intersect(a, b) | SetShape::Minus(a, b) => {
                shape(g, shift, a);
                shape(g, shift, b);
            }
            SetShape::PolygonTable { .. } | SetShape::Ref { .. } => {}
        }
    }
    for s in &mut m.sets {
        for c in &mut s.coords {
            *c = shift.expr(g, *c);
        }
        shape(g, shift, &mut s.shape);
        s.phi = shift.expr(g, s.phi);
        if let Some((a, b)) = &mut s.window {
            *a = shift.expr(g, *a);
            *b = shift.expr(g, *b);
        }
    }
    for f in &mut m.functionals {
        match &mut f.kind {
            FunctionalKind::Return { rate } => shift.kernel(g, rate),
            FunctionalKind::Score {
                score,
                rate,
                threshold,
            } => {
                shift.kernel(g, score);
                shift.opt(g, rate);
                shift.opt(g, threshold);
            }
            _ => {}
        }
    }
    for q in &mut m.integrals {
        shift.kernel(g, &mut q.integrand);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::driver;

    fn check(src: &str, data: Option<&str>) -> Model {
        let out = driver::check_bytes("m.tgx", src.as_bytes(), data.map(|d| ("d.json", d)));
        assert!(!out.has_errors(), "{}", out.render());
        out.model.expect("model")
    }

    fn example(stem: &str) -> Model {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let src =
            std::fs::read_to_string(root.join(format!("examples/{stem}.tgx"))).expect("example");
        check(&src, None)
    }

    fn names(m: &Model) -> Vec<String> {
        m.controls.iter().map(|v| v.name.clone()).collect()
    }

    fn rows(m: &Model, e: &Epigraph) -> Vec<String> {
        e.controls
            .iter()
            .flat_map(|a| a.rows.iter().map(|&r| m.show(&m.path[r].g)))
            .collect()
    }

    fn quadratic() -> Options {
        Options {
            form: Form::Quadratic,
            regularize: 0.0,
        }
    }

    /// Deterministic pseudo-random numbers in [-1, 1).
    fn rng(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    const SMALL: &str = r#"
problem small
data c[2], r
time t in [0, 1]
state p[2]
control w[2]
label l[2] = p
dynamics { p' = w }
city C = disk(c, r)
subject to { W[C] = 1; l(t0) = c; l(tf) = c; }
"#;

    fn small(objective: &str) -> Model {
        check(&format!("{SMALL}{objective}\n"), None)
    }

    #[test]
    fn cetsp_norm_gets_one_control_and_one_row() {
        let m = example("cetsp");
        let e = apply_with(&m, quadratic());
        assert!(e.applied());
        assert!(e.notes.is_empty(), "{:?}", e.notes);
        let n = &e.model;
        assert_eq!(names(n), ["w[1]", "w[2]", "epi_w"]);
        assert_eq!(n.layout.nu, 3);
        assert_eq!(e.original_controls, 2);
        assert_eq!(e.controls.len(), 1);
        let a = &e.controls[0];
        assert_eq!((a.control, a.integral, a.coefficient), (2, 0, 1.0));
        assert_eq!(a.term, "sqrt(w[1]^2 + w[2]^2)");
        assert_eq!(
            n.controls[2].lo.as_ref().map(|k| n.show(k)).as_deref(),
            Some("0")
        );
        assert!(n.controls[2].hi.is_none());
        assert_eq!(n.path.len(), m.path.len() + 1);
        assert_eq!(rows(n, &e), ["epi_w^2 - (w[1]^2 + w[2]^2)"]);
        assert_eq!((n.path[1].lo, n.path[1].hi), (0.0, f64::INFINITY));
        assert_eq!(n.show(&n.integrals[0].integrand), "epi_w");
        // The model's own speed bound is untouched (controls keep their slots).
        assert_eq!(n.show(&n.path[0].g), m.show(&m.path[0].g));
        assert_eq!(n.show_end(&n.objective.expr), "integral#0");
    }

    #[test]
    fn normalized_norm_row() {
        let m = example("dtsp");
        let e = apply_with(
            &m,
            Options {
                form: Form::Normalized { delta: 1.0 },
                regularize: 0.0,
            },
        );
        let n = &e.model;
        assert_eq!(names(n), ["w[1]", "w[2]", "epi_w"]);
        assert_eq!(
            rows(n, &e),
            ["(epi_w^2 - (w[1]^2 + w[2]^2))/(epi_w + sqrt(w[1]^2 + w[2]^2 + 1))"]
        );
        // A distance integral stays one: its value is the length at the optimum.
        assert_eq!(
            n.integrals[0].kind,
            crate::ir::IntegralKind::Distance { norm: 2.0 }
        );
        assert_eq!(n.show(&n.integrals[0].integrand), "epi_w");
    }

    #[test]
    fn dist1_gets_a_control_per_component_with_linear_rows() {
        let m = example("itsp");
        let e = apply_with(&m, quadratic());
        let n = &e.model;
        assert_eq!(names(n), ["w[1]", "w[2]", "epi_w[1]", "epi_w[2]"]);
        assert_eq!(
            rows(n, &e),
            [
                "epi_w[1] - w[1]",
                "w[1] + epi_w[1]",
                "epi_w[2] - w[2]",
                "w[2] + epi_w[2]"
            ]
        );
        // Rows imply s >= 0: no bound.
        assert!(n.controls[2].lo.is_none() && n.controls[3].lo.is_none());
        assert_eq!(n.show(&n.integrals[0].integrand), "epi_w[2] + epi_w[1]");
    }

    #[test]
    fn distinf_gets_one_control_with_two_rows_per_component() {
        let m = small("minimize distinf(l)");
        let e = apply_with(&m, quadratic());
        let n = &e.model;
        assert_eq!(names(n), ["w[1]", "w[2]", "epi_w"]);
        assert_eq!(
            rows(n, &e),
            [
                "epi_w - w[1]",
                "w[1] + epi_w",
                "epi_w - w[2]",
                "w[2] + epi_w"
            ]
        );
        assert_eq!(n.show(&n.integrals[0].integrand), "epi_w");
    }

    #[test]
    fn constant_multiples_sums_and_a_smooth_rest() {
        let m = small("minimize 2 * ∫(3*abs(w[1]) + ‖w‖/2 + w[1]^2 - abs(w[1])) + tf");
        let e = apply_with(&m, quadratic());
        let n = &e.model;
        assert!(e.notes.is_empty(), "{:?}", e.notes);
        assert_eq!(names(n), ["w[1]", "w[2]", "epi_w[1]", "epi_w"]);
        // 3|w1| - |w1| merge into one term with coefficient 2.
        let c: Vec<(String, f64)> = e
            .controls
            .iter()
            .map(|a| (a.term.clone(), a.coefficient))
            .collect();
        assert_eq!(
            c,
            [
                ("abs(w[1])".to_string(), 2.0),
                ("sqrt(w[1]^2 + w[2]^2)".to_string(), 0.5)
            ]
        );
        assert_eq!(
            n.show(&n.integrals[0].integrand),
            "0.5*epi_w + (w[1]^2 + 2*epi_w[1])"
        );
    }

    #[test]
    fn regulariser_is_added_to_the_integrand() {
        let m = example("cetsp");
        let e = apply_with(
            &m,
            Options {
                form: Form::Quadratic,
                regularize: 1e-3,
            },
        );
        assert_eq!(
            e.model.show(&e.model.integrals[0].integrand),
            "epi_w + 0.001*epi_w^2"
        );
    }

    #[test]
    fn what_is_left_alone() {
        let cases = [
            (
                "maximize ∫(‖w‖)",
                "integral #0 (`sqrt(w[1]^2 + w[2]^2)`) keeps its nonsmooth integrand: the objective is maximised",
            ),
            (
                "minimize tf - ∫(‖w‖)",
                "integral #0 (`sqrt(w[1]^2 + w[2]^2)`) keeps its nonsmooth integrand: the objective decreases with it (coefficient -1)",
            ),
            (
                "minimize ∫(‖w‖)^2",
                "integral #0 (`sqrt(w[1]^2 + w[2]^2)`) keeps its nonsmooth integrand: its coefficient in the objective is not a constant (its sign is unknown)",
            ),
            (
                "minimize ∫(sin(‖w‖))",
                "integral #0: the nonsmooth term `sin(sqrt(w[1]^2 + w[2]^2))` (coefficient 1) is kept as it is",
            ),
            (
                "minimize ∫(w[1]^2 - abs(w[2]))",
                "integral #0: the nonsmooth term `abs(w[2])` (coefficient -1) is kept as it is: a negative coefficient has no epigraph",
            ),
        ];
        for (obj, note) in cases {
            let m = small(obj);
            let e = apply(&m);
            assert!(!e.applied(), "{obj}");
            assert_eq!(e.notes, [note], "{obj}");
            assert_eq!(e.model.pretty(), m.pretty(), "{obj}");
        }
        // Smooth costs: nothing to do, nothing to say.
        let m = small("minimize ∫(w[1]^2 + w[2]^2)");
        let e = apply(&m);
        assert!(!e.applied() && e.notes.is_empty());
        // Maximising the negated length is minimising it.
        let e = apply(&small("maximize -∫(‖w‖)"));
        assert!(e.applied());
    }

    #[test]
    fn an_integral_also_constrained_is_left_alone() {
        let src = SMALL.replace(
            "subject to { W[C] = 1;",
            "subject to { W[C] = 1; ∫(‖w‖) <= 10;",
        );
        let m = check(&format!("{src}minimize ∫(‖w‖)\n"), None);
        let e = apply(&m);
        // The constraint has its own integral; the objective's is reformulated.
        assert_eq!(m.integrals.len(), 2);
        assert!(e.applied());
        assert_eq!(e.controls.len(), 1);
        assert_eq!(e.controls[0].integral, 1);
        assert_eq!(
            e.model.show(&e.model.integrals[0].integrand),
            "sqrt(w[1]^2 + w[2]^2)"
        );
    }

    /// Every pointwise expression of the reformulated model evaluates as the
    /// original's once the new controls are inserted into the point.
    #[test]
    fn slots_after_the_controls_are_shifted() {
        let src = r#"
problem shifted
data c0[N][2], v[N][2], r[N]
time t in [0, tf], tf free in [0, 10]
state p[2], z
control w[2]
static k in [0, 2]
label l[2] = (p[1] + k, p[2] * t)
dynamics { p' = w; z' = k * t + l[1] }
path { w[1] + t * k <= 3; l[1] - l[2] >= -5 }
city C[i in 1..N] = disk(c0[i] + v[i] * t, r[i])
subject to { T[C[i]] >= 0.1 for i in 1..N; l(t0) = 0; }
minimize tf + ∫(‖w‖ + t * k + abs(l[1] - z))
"#;
        let m = check(src, None);
        let e = apply_with(&m, quadratic());
        assert!(e.applied());
        assert_eq!(e.controls.len(), 2);
        let n = &e.model;
        let lay = m.layout;
        let mut seed = 7u64;
        let mut pairs: Vec<(ExprId, ExprId)> = Vec::new();
        for (a, b) in m.dynamics.iter().zip(&n.dynamics) {
            pairs.push((a.expr, b.expr));
        }
        for (a, b) in m.path.iter().zip(&n.path) {
            pairs.push((a.g.expr, b.g.expr));
        }
        for (a, b) in m.sets.iter().zip(&n.sets) {
            pairs.push((a.phi, b.phi));
            pairs.extend(a.coords.iter().copied().zip(b.coords.iter().copied()));
        }
        if let (crate::ir::Connexion::Explicit(a), crate::ir::Connexion::Explicit(b)) =
            (&m.label.connexion, &n.label.connexion)
        {
            pairs.extend(a.iter().map(|k| k.expr).zip(b.iter().map(|k| k.expr)));
        }
        assert!(pairs.len() >= 8);
        for _ in 0..20 {
            let v: Vec<f64> = (0..lay.n_slots()).map(|_| 3.0 * rng(&mut seed)).collect();
            let mut v2 = v.clone();
            for j in 0..2 {
                v2.insert(lay.nx + lay.nu + j, 10.0 + rng(&mut seed));
            }
            let params: Vec<f64> = (0..16).map(|_| rng(&mut seed)).collect();
            for &(a, b) in &pairs {
                let x = m.graph.eval(a, &v, &params).ok();
                let y = n.graph.eval(b, &v2, &params).ok();
                assert_eq!(x, y, "{} vs {}", m.show_expr(a, &[]), n.show_expr(b, &[]));
            }
            // The new integrand is the old one with each term replaced by
            // its control; with the controls set to the terms they agree.
            let q0 = m.integrals[0].integrand.expr;
            let q1 = n.integrals[0].integrand.expr;
            let mut v3 = v.clone();
            for a in &e.controls {
                let term = if a.term.starts_with("sqrt") {
                    (v[lay.control(0) as usize].powi(2) + v[lay.control(1) as usize].powi(2)).sqrt()
                } else {
                    let l1 = v[lay.label(0) as usize];
                    (l1 - v[lay.state(2) as usize]).abs()
                };
                v3.insert(lay.nx + lay.nu + (a.control - lay.nu), term);
            }
            let x = m.graph.eval(q0, &v, &params).expect("old integrand");
            let y = n.graph.eval(q1, &v3, &params).expect("new integrand");
            assert!((x - y).abs() < 1e-12 * (1.0 + x.abs()), "{x} vs {y}");
        }
        let terms: Vec<&str> = e.controls.iter().map(|a| a.term.as_str()).collect();
        assert_eq!(terms, ["sqrt(w[1]^2 + w[2]^2)", "abs(l[1] - z)"]);
        assert_eq!(names(n), ["w[1]", "w[2]", "epi_w", "epi2"]);
    }

    #[test]
    fn shifted_form_starts_feasible_at_zero() {
        let m = example("cetsp");
        let e = apply(&m);
        let n = &e.model;
        assert_eq!(names(n), ["w[1]", "w[2]", "epi_w"]);
        assert_eq!(
            n.controls[2].lo.as_ref().map(|k| n.show(k)).as_deref(),
            Some("-1")
        );
        let a = &e.controls[0];
        assert_eq!(a.value, "epi_w + sqrt(w[1]^2 + w[2]^2 + 1)");
        assert_eq!(n.show(&n.integrals[0].integrand), a.value);
        assert_eq!(
            rows(n, &e),
            ["(epi_w^2 + (epi_w*(2*sqrt(w[1]^2 + w[2]^2 + 1)) + 1))/(epi_w + 2*sqrt(w[1]^2 + w[2]^2 + 1))"]
        );
        let e = apply(&example("itsp"));
        let n = &e.model;
        assert_eq!(e.controls[0].value, "epi_w[1] + sqrt(w[1]^2 + 1)");
        // abs: no bound, linear rows in the control.
        assert!(n.controls[2].lo.is_none());
        assert_eq!(
            rows(n, &e),
            [
                "epi_w[1] + sqrt(w[1]^2 + 1) - w[1]",
                "w[1] + (epi_w[1] + sqrt(w[1]^2 + 1))",
                "epi_w[2] + sqrt(w[2]^2 + 1) - w[2]",
                "w[2] + (epi_w[2] + sqrt(w[2]^2 + 1))"
            ]
        );
        // distinf: one N over both components.
        let e = apply(&small("minimize distinf(l)"));
        assert_eq!(e.controls[0].value, "epi_w + sqrt(w[1]^2 + w[2]^2 + 1)");
        // At σ = 0 every row holds strictly.
        for stem in ["cetsp", "itsp", "dtsp"] {
            let e = apply(&example(stem));
            let n = &e.model;
            let mut seed = 3u64;
            for _ in 0..50 {
                let mut v: Vec<f64> = (0..n.layout.n_slots())
                    .map(|_| 40.0 * rng(&mut seed))
                    .collect();
                for a in &e.controls {
                    v[n.layout.control(a.control) as usize] = 0.0;
                }
                for a in &e.controls {
                    for &r in &a.rows {
                        let x = n.graph.eval(n.path[r].g.expr, &v, &[]).expect("row");
                        assert!(x > 0.0, "{stem}: {} = {x}", n.show(&n.path[r].g));
                    }
                }
            }
        }
    }

    /// The rows describe exactly `s >= term` for `s >= 0`, vanish on
    /// `s = term`, and their symbolic derivatives match finite differences.
    #[test]
    fn rows_are_exact_and_their_derivatives_match_finite_differences() {
        for form in [
            Form::Quadratic,
            Form::Normalized { delta: 1.0 },
            Form::Normalized { delta: 0.1 },
            Form::Shifted { delta: 1.0 },
            Form::Shifted { delta: 0.1 },
        ] {
            let m = small("minimize ∫(‖w‖)");
            let mut e = apply_with(
                &m,
                Options {
                    form,
                    regularize: 0.0,
                },
            );
            let n = &mut e.model;
            let r = n.path[e.controls[0].rows[0]].g.expr;
            let lay = n.layout;
            let (w1, w2, s) = (lay.control(0), lay.control(1), lay.control(2));
            let d: Vec<ExprId> = [w1, w2, s].iter().map(|&k| n.graph.diff(r, k)).collect();
            let mut seed = 11u64;
            // What stands for the term at a point: `σ` or `N + σ`.
            let shifted = match form {
                Form::Shifted { delta } => Some(delta),
                _ => None,
            };
            let n_of = |v: &[f64]| match shifted {
                Some(dl) => (v[w1 as usize].powi(2) + v[w2 as usize].powi(2) + dl * dl).sqrt(),
                None => 0.0,
            };
            let lo = shifted.map_or(0.0, |dl| -dl);
            for _ in 0..200 {
                let mut v: Vec<f64> = (0..lay.n_slots()).map(|_| 5.0 * rng(&mut seed)).collect();
                v[s as usize] = v[s as usize].max(lo + 1e-3);
                let norm = v[w1 as usize].hypot(v[w2 as usize]);
                let val = n.graph.eval(r, &v, &[]).expect("row");
                let gap = n_of(&v) + v[s as usize] - norm;
                if gap.abs() > 1e-9 {
                    assert_eq!(val > 0.0, gap > 0.0, "{form:?} at {v:?}");
                }
                for (k, &slot) in [w1, w2, s].iter().enumerate() {
                    let h = 1e-6;
                    let mut a = v.clone();
                    let mut b = v.clone();
                    a[slot as usize] += h;
                    b[slot as usize] -= h;
                    let fd = (n.graph.eval(r, &a, &[]).expect("row")
                        - n.graph.eval(r, &b, &[]).expect("row"))
                        / (2.0 * h);
                    let an = n.graph.eval(d[k], &v, &[]).expect("derivative");
                    assert!(
                        (fd - an).abs() < 1e-5 * (1.0 + an.abs()),
                        "{form:?} d/d{k}: {an} vs {fd}"
                    );
                }
                // On the boundary the row vanishes.
                let mut on = v.clone();
                on[s as usize] = norm - n_of(&v);
                let z = n.graph.eval(r, &on, &[]).expect("row");
                assert!(z.abs() < 1e-9 * (1.0 + norm * norm), "{form:?}: {z}");
            }
        }
    }
}
