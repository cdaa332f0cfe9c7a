//! Smooth rows for the sequenced strategy's "inside a city" and "outside a
//! forbidden set" constraints, built from a member's exact
//! [`Shape`](crate::shape::Shape) where its set function is not smooth: a
//! box or polygon (a max over edges), a `union` (a min), an `intersect` or
//! `minus` (a max). A dwell is held in one convex cell of the city
//! ([`crate::shape::cells`]) by one row per edge or quadric of the cell;
//! the family's own set function stays the exact judge in verification.

use std::sync::Arc;

use crate::model::{EvalError, Pattern};
use crate::shape::{Cell, Shape};
use crate::tgraph::{Bound, PointFn, Problem};

/// Rows `r(p) = pᵀ Q p + bᵀ p + c` over the position columns `cols` of the
/// phase point (`Q` symmetric, row-major `d × d`; all zero for a linear
/// row).
pub(crate) struct QuadricRows {
    nv: usize,
    cols: Vec<usize>,
    q: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    c: Vec<f64>,
}

impl QuadricRows {
    fn d(&self) -> usize {
        self.cols.len()
    }
    fn curved(&self) -> bool {
        self.q.iter().any(|q| q.iter().any(|&x| x != 0.0))
    }
    /// The rows of `p + o` written in `p`: `(p+o)ᵀQ(p+o) + bᵀ(p+o) + c`
    /// is `pᵀQp + (b + 2Qo)ᵀp + (oᵀQo + bᵀo + c)` (`Q` symmetric).
    fn shift(&mut self, o: &[f64]) {
        if o.iter().all(|&x| x == 0.0) {
            return;
        }
        let d = self.d();
        for r in 0..self.c.len() {
            let q = &self.q[r];
            let qo: Vec<f64> = (0..d)
                .map(|i| (0..d).map(|j| q[i * d + j] * o[j]).sum())
                .collect();
            let b = &mut self.b[r];
            let bo: f64 = b.iter().zip(o).map(|(x, y)| x * y).sum();
            let oqo: f64 = qo.iter().zip(o).map(|(x, y)| x * y).sum();
            for i in 0..d {
                b[i] += 2.0 * qo[i];
            }
            self.c[r] += oqo + bo;
        }
    }
    fn linear(&mut self, normal: &[f64], offset: f64) {
        let d = self.d();
        self.q.push(vec![0.0; d * d]);
        self.b.push(normal.to_vec());
        self.c.push(-offset);
    }
    /// `±(Σ_k (R (p − c))_k² / a_k² − 1)`.
    fn ellipse(&mut self, center: &[f64], axes: &[f64], angle: f64, sign: f64) {
        let d = self.d();
        // R: rotation by -angle in the plane, identity otherwise.
        let mut r = vec![0.0; d * d];
        for k in 0..d {
            r[k * d + k] = 1.0;
        }
        if d == 2 && angle != 0.0 {
            let (s, c) = angle.sin_cos();
            r = vec![c, s, -s, c];
        }
        let mut q = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..d {
                q[i * d + j] = sign
                    * (0..d)
                        .map(|k| r[k * d + i] * r[k * d + j] / (axes[k] * axes[k]))
                        .sum::<f64>();
            }
        }
        let qc: Vec<f64> = (0..d)
            .map(|i| (0..d).map(|j| q[i * d + j] * center[j]).sum())
            .collect();
        let cqc: f64 = (0..d).map(|i| center[i] * qc[i]).sum();
        self.q.push(q);
        self.b.push(qc.iter().map(|x| -2.0 * x).collect());
        self.c.push(cqc - sign);
    }
}

impl PointFn for QuadricRows {
    fn nin(&self) -> usize {
        self.nv
    }
    fn nparam(&self) -> usize {
        0
    }
    fn nout(&self) -> usize {
        self.c.len()
    }
    fn eval(&self, v: &[f64], _: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        let d = self.d();
        let p = |i: usize| v[self.cols[i]];
        for (r, o) in out.iter_mut().enumerate() {
            let (q, b) = (&self.q[r], &self.b[r]);
            // Linear part first, in the order of the old edge rows, so a
            // box's or polygon's rows are bit for bit what they were.
            let mut lin = 0.0;
            for (i, bi) in b.iter().enumerate() {
                lin += bi * p(i);
            }
            let mut quad = 0.0;
            for i in 0..d {
                for j in 0..d {
                    quad += q[i * d + j] * p(i) * p(j);
                }
            }
            *o = lin + quad + self.c[r];
        }
        Ok(())
    }
    fn jac_pattern(&self) -> Pattern {
        let mut p = Pattern::new(self.nout(), self.nv);
        for r in 0..self.nout() {
            for &c in &self.cols {
                p.push(r, c);
            }
        }
        p
    }
    fn jac(&self, v: &[f64], _: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        let d = self.d();
        for r in 0..self.nout() {
            for i in 0..d {
                let qp: f64 = (0..d).map(|j| self.q[r][i * d + j] * v[self.cols[j]]).sum();
                vals[r * d + i] = self.b[r][i] + 2.0 * qp;
            }
        }
        Ok(())
    }
    fn hess_pattern(&self) -> Pattern {
        lower_pattern(self.nv, if self.curved() { &self.cols } else { &[] })
    }
    fn hess(
        &self,
        _: &[f64],
        _: &[f64],
        lambda: &[f64],
        vals: &mut [f64],
    ) -> Result<(), EvalError> {
        if !self.curved() {
            return Ok(());
        }
        let d = self.d();
        let mut k = 0;
        for i in 0..d {
            for j in 0..=i {
                vals[k] = (0..self.nout())
                    .map(|r| lambda[r] * 2.0 * self.q[r][i * d + j])
                    .sum();
                k += 1;
            }
        }
        Ok(())
    }
}

/// The dense lower triangle over `cols` (in the order [`QuadricRows::hess`]
/// fills it).
fn lower_pattern(nv: usize, cols: &[usize]) -> Pattern {
    let mut p = Pattern::new(nv, nv);
    for i in 0..cols.len() {
        for j in 0..=i {
            let (a, b) = (cols[i], cols[j]);
            p.push(a.max(b), a.min(b));
        }
    }
    p
}

/// When family `f`'s set function is fixed in time and reads nothing but
/// the position columns `pos`: the constant offset `o` at which it reads
/// them ([`label_shift`]: the rows hold `v[pos] + o`). `None` otherwise
/// (a moving set, or a label beyond the position, keeps its own set
/// function).
pub(crate) fn static_shift(problem: &Problem, pos: &[usize], f: usize) -> Option<Vec<f64>> {
    let fam = &problem.sets[f];
    let d = pos.len();
    let plain = fam.coords.is_empty() || fam.coords == (0..d).collect::<Vec<_>>();
    if d == 0 || !plain {
        return None;
    }
    let jp = fam.phi.jac_pattern();
    if jp.cols.iter().any(|c| !pos.contains(c)) {
        return None;
    }
    label_shift(problem, pos, f)
}

/// The constant `o` with family `f`'s set function reading the point
/// `v[pos] + o`: zero when it reads the position itself, a label's offset
/// (`l = (x + 2, y)`) otherwise; `None` when neither (a label that turns
/// with a heading). Rows on the position without it put the vehicle, not
/// the label, in the city (8.33 against 4.38). Judged by the member's
/// shape and the family's set function agreeing on a grid around it.
fn label_shift(problem: &Problem, pos: &[usize], f: usize) -> Option<Vec<f64>> {
    let fam = &problem.sets[f];
    let d = pos.len();
    let Some(m) = fam.members.iter().find(|m| m.shape.is_some()) else {
        return Some(vec![0.0; d]);
    };
    let zero = vec![0.0; d];
    if reads_position(problem, pos, f, m, &zero) {
        return Some(zero);
    }
    let crate::tgraph::LabelMap::Explicit(h) = &problem.label else {
        return None;
    };
    let v = super::guess::probe_point(problem);
    let mut l = vec![0.0; h.kernel.nout()];
    h.kernel.eval(&v, &h.params, &mut l).ok()?;
    let coords: Vec<usize> = if fam.coords.is_empty() {
        (0..d).collect()
    } else {
        fam.coords.clone()
    };
    let o: Vec<f64> = (0..d)
        .map(|k| Some(l.get(*coords.get(k)?)? - v[pos[k]]))
        .collect::<Option<_>>()?;
    reads_position(problem, pos, f, m, &o).then_some(o)
}

/// Whether `phi(v) <= 0` of family `f` at member `m` is its shape's
/// membership of `v[pos] + shift`, on a grid over the shape's bounds
/// widened by half their size on each side (points on the boundary
/// skipped).
fn reads_position(
    problem: &Problem,
    pos: &[usize],
    f: usize,
    m: &crate::tgraph::Member,
    shift: &[f64],
) -> bool {
    let Some(shape) = m.shape.as_ref() else {
        return true;
    };
    let Some((lo, hi)) = shape.bounds() else {
        return true;
    };
    let d = pos.len();
    if lo.len() != d || d > 3 {
        return true;
    }
    const N: usize = 7;
    let mut v = super::guess::probe_point(problem);
    let mut o = [0.0];
    let total = N.pow(d as u32);
    for k in 0..total {
        let mut p = vec![0.0; d];
        let mut r = k;
        for i in 0..d {
            let s = (r % N) as f64 / (N - 1) as f64;
            r /= N;
            let w = hi[i] - lo[i];
            p[i] = lo[i] - 0.5 * w + 2.0 * w * s;
            v[pos[i]] = p[i] - shift[i];
        }
        let sp = shape.phi(&p);
        if !sp.is_finite() || sp.abs() < 1e-9 {
            continue;
        }
        if problem.sets[f].phi.eval(&v, &m.params, &mut o).is_err() || !o[0].is_finite() {
            return false;
        }
        if (o[0] <= 0.0) != (sp <= 0.0) {
            return false;
        }
    }
    true
}

fn rows_bound(r: QuadricRows) -> Option<Bound> {
    let finite =
        r.q.iter()
            .chain(&r.b)
            .flatten()
            .chain(&r.c)
            .all(|x| x.is_finite());
    (r.nout() > 0 && finite).then(|| Bound {
        kernel: Arc::new(r),
        params: Vec::new(),
    })
}

/// Rows `<= 0` exactly on a convex primitive (none for an ellipse when
/// `skip_ellipse`: its set function is already smooth).
fn push_inside(r: &mut QuadricRows, s: &Shape) -> Option<()> {
    match s {
        Shape::Ellipse {
            center,
            axes,
            angle,
        } => r.ellipse(center, axes, *angle, 1.0),
        Shape::Box { lo, hi } => {
            let d = r.d();
            if lo.len() != d {
                return None;
            }
            if d == 2 {
                // The plane's order: bottom, right, top, left (the edges of
                // the counter-clockwise outline).
                r.linear(&[0.0, -1.0], -lo[1]);
                r.linear(&[1.0, 0.0], hi[0]);
                r.linear(&[0.0, 1.0], hi[1]);
                r.linear(&[-1.0, 0.0], -lo[0]);
            } else {
                for k in 0..d {
                    let mut e = vec![0.0; d];
                    e[k] = 1.0;
                    r.linear(&e, hi[k]);
                    e[k] = -1.0;
                    r.linear(&e, -lo[k]);
                }
            }
        }
        Shape::Polygon { vertices } => {
            let edges = crate::shape::edges_outward(vertices);
            if edges.len() < 3 || r.d() != 2 {
                return None;
            }
            for (n, b) in edges {
                r.linear(&n, b);
            }
        }
        Shape::HalfSpace { normal, offset } => {
            let len = normal.iter().map(|a| a * a).sum::<f64>().sqrt();
            if len <= 1e-300 || normal.len() != r.d() {
                return None;
            }
            let n: Vec<f64> = normal.iter().map(|a| a / len).collect();
            r.linear(&n, offset / len);
        }
        _ => return None,
    }
    Some(())
}

/// The rows (each `<= 0` inside) holding a dwell in `cell` of a member, over
/// the position columns `cols`.
#[cfg(test)]
pub(crate) fn cell_rows(nv: usize, cols: &[usize], cell: &Cell) -> Option<Bound> {
    rows_bound(cell_quadrics(nv, cols, cell)?)
}

/// [`cell_rows`] before they become a kernel.
fn cell_quadrics(nv: usize, cols: &[usize], cell: &Cell) -> Option<QuadricRows> {
    let mut r = QuadricRows {
        nv,
        cols: cols.to_vec(),
        q: Vec::new(),
        b: Vec::new(),
        c: Vec::new(),
    };
    for s in &cell.inside {
        push_inside(&mut r, s)?;
    }
    for s in &cell.outside {
        match s {
            Shape::Ellipse {
                center,
                axes,
                angle,
            } => r.ellipse(center, axes, *angle, -1.0),
            _ => return None,
        }
    }
    Some(r)
}

/// Rows `<= 0` inside a city member, for its dwell: `None` keeps the
/// family's own set function (a smooth primitive, a moving set, no known
/// shape). A box or polygon gets one row per edge; a combination one
/// cell's rows (cell `cell` of [`crate::shape::cells`]).
pub(crate) fn city_rows(
    problem: &Problem,
    pos: &[usize],
    f: usize,
    m: usize,
    cell: usize,
) -> Option<Bound> {
    let shift = static_shift(problem, pos, f)?;
    let cols = pos;
    let shape = problem.sets[f].members[m].shape.as_ref()?;
    if shape.dim()? != cols.len() {
        return None;
    }
    let mut rows = if shape.is_primitive() {
        if matches!(shape, Shape::Ellipse { .. }) {
            return None;
        }
        let cell = Cell {
            inside: vec![shape.clone()],
            outside: Vec::new(),
        };
        cell_quadrics(problem.nv(), cols, &cell)?
    } else {
        let cells = crate::shape::cells(shape)?;
        cell_quadrics(
            problem.nv(),
            cols,
            cells.get(cell.min(cells.len().saturating_sub(1)))?,
        )?
    };
    rows.shift(&shift);
    rows_bound(rows)
}

/// The parts of a forbidden member's union (`A union B union …` of
/// primitives) as separate rows, each `>= 0` outside its part: a union's
/// set function is a min, nonsmooth where the parts overlap. `None` keeps
/// the family's set function (a primitive, an `intersect`, a `minus`).
pub(crate) fn forbid_parts(
    problem: &Problem,
    pos: &[usize],
    f: usize,
    m: usize,
) -> Option<Vec<Bound>> {
    if static_shift(problem, pos, f)?.iter().any(|&o| o != 0.0) {
        return None;
    }
    let cols = pos;
    let shape = problem.sets[f].members[m].shape.as_ref()?;
    if !matches!(shape, Shape::Union(..)) || shape.dim()? != cols.len() {
        return None;
    }
    let mut parts = Vec::new();
    let mut stack = vec![shape];
    while let Some(s) = stack.pop() {
        match s {
            Shape::Union(a, b) => {
                stack.push(b);
                stack.push(a);
            }
            p if p.is_primitive() => parts.push(p.clone()),
            _ => return None,
        }
    }
    parts
        .iter()
        .map(|p| {
            Some(Bound {
                kernel: Arc::new(PrimPhi::new(problem.nv(), cols, p)),
                params: Vec::new(),
            })
        })
        .collect()
}

/// The normalised set function of one primitive ([`Shape::phi`]) over the
/// position columns, with its (sub)gradient: for a forbidden part, where
/// only `phi >= margin` is asked.
struct PrimPhi {
    nv: usize,
    cols: Vec<usize>,
    shape: Shape,
    /// An ellipse's set function as one quadric row (built once: value,
    /// gradient and Hessian without work per call).
    quad: Option<QuadricRows>,
}

impl PrimPhi {
    fn new(nv: usize, cols: &[usize], shape: &Shape) -> PrimPhi {
        let quad = match shape {
            Shape::Ellipse {
                center,
                axes,
                angle,
            } => {
                let mut r = QuadricRows {
                    nv,
                    cols: cols.to_vec(),
                    q: Vec::new(),
                    b: Vec::new(),
                    c: Vec::new(),
                };
                r.ellipse(center, axes, *angle, 1.0);
                Some(r)
            }
            _ => None,
        };
        PrimPhi {
            nv,
            cols: cols.to_vec(),
            shape: shape.clone(),
            quad,
        }
    }

    fn point(&self, v: &[f64]) -> Vec<f64> {
        self.cols.iter().map(|&c| v[c]).collect()
    }
}

impl PointFn for PrimPhi {
    fn nin(&self) -> usize {
        self.nv
    }
    fn nparam(&self) -> usize {
        0
    }
    fn nout(&self) -> usize {
        1
    }
    fn eval(&self, v: &[f64], _: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        if let Some(q) = &self.quad {
            return q.eval(v, &[], out);
        }
        out[0] = self.shape.phi(&self.point(v));
        Ok(())
    }
    fn jac_pattern(&self) -> Pattern {
        let mut p = Pattern::new(1, self.nv);
        for &c in &self.cols {
            p.push(0, c);
        }
        p
    }
    fn jac(&self, v: &[f64], _: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        if let Some(q) = &self.quad {
            return q.jac(v, &[], vals);
        }
        let p = self.point(v);
        let g = prim_gradient(&self.shape, &p);
        vals[..g.len()].copy_from_slice(&g);
        Ok(())
    }
    fn hess_pattern(&self) -> Pattern {
        match &self.quad {
            Some(q) => q.hess_pattern(),
            None => Pattern::new(self.nv, self.nv),
        }
    }
    fn hess(
        &self,
        _: &[f64],
        _: &[f64],
        lambda: &[f64],
        vals: &mut [f64],
    ) -> Result<(), EvalError> {
        match &self.quad {
            Some(q) => q.hess(&[], &[], lambda, vals),
            None => Ok(()),
        }
    }
}

/// A (sub)gradient of a box's, polygon's or half-space's [`Shape::phi`]
/// at `p` (ellipses go through [`PrimPhi::quad`]).
fn prim_gradient(s: &Shape, p: &[f64]) -> Vec<f64> {
    let d = p.len();
    match s {
        Shape::Box { lo, hi } => {
            let mut g = vec![0.0; d];
            let (mut best, mut at) = (f64::NEG_INFINITY, 0);
            for k in 0..d.min(lo.len()) {
                let (m, h) = (0.5 * (lo[k] + hi[k]), 0.5 * (hi[k] - lo[k]));
                let q = (p[k] - m).abs() / h;
                if q > best {
                    best = q;
                    at = k;
                }
            }
            if let (Some(l), Some(h)) = (lo.get(at), hi.get(at)) {
                let (m, w) = (0.5 * (l + h), 0.5 * (h - l));
                g[at] = (p[at] - m).signum() / w;
            }
            g
        }
        Shape::Polygon { vertices } => {
            let mut g = vec![0.0; d];
            let best = crate::shape::edges_outward(vertices)
                .into_iter()
                .max_by(|a, b| {
                    let (va, vb) = (
                        a.0[0] * p[0] + a.0[1] * p[1] - a.1,
                        b.0[0] * p[0] + b.0[1] * p[1] - b.1,
                    );
                    va.total_cmp(&vb)
                });
            if let Some((n, _)) = best {
                g[0] = n[0];
                g[1] = n[1];
            }
            g
        }
        Shape::HalfSpace { normal, .. } => {
            let len = normal.iter().map(|a| a * a).sum::<f64>().sqrt().max(1e-300);
            normal.iter().map(|a| a / len).collect()
        }
        _ => vec![0.0; d],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows and derivatives against `Shape::phi` and central differences.
    #[test]
    fn quadric_rows_match_the_shape_and_finite_differences() {
        let e = Shape::Ellipse {
            center: vec![1.0, -2.0],
            axes: vec![2.0, 0.5],
            angle: 0.7,
        };
        let cell = Cell {
            inside: vec![
                e.clone(),
                Shape::HalfSpace {
                    normal: vec![1.0, 1.0],
                    offset: 0.3,
                },
            ],
            outside: Vec::new(),
        };
        let b = cell_rows(5, &[3, 1], &cell).unwrap();
        let k = &b.kernel;
        let v = [0.1, 0.4, -0.3, 1.7, 9.0];
        let mut out = vec![0.0; 2];
        k.eval(&v, &[], &mut out).unwrap();
        let p = [v[3], v[1]];
        assert!((out[0] - e.phi(&p)).abs() < 1e-12);
        assert!((out[1] - (p[0] + p[1] - 0.3) / 2f64.sqrt()).abs() < 1e-12);
        let jp = k.jac_pattern();
        let mut jv = vec![0.0; jp.nnz()];
        k.jac(&v, &[], &mut jv).unwrap();
        for (n, (&r, &c)) in jp.rows.iter().zip(&jp.cols).enumerate() {
            let (mut a, mut bb) = (v, v);
            a[c] += 1e-6;
            bb[c] -= 1e-6;
            let (mut oa, mut ob) = (vec![0.0; 2], vec![0.0; 2]);
            k.eval(&a, &[], &mut oa).unwrap();
            k.eval(&bb, &[], &mut ob).unwrap();
            assert!(
                ((oa[r] - ob[r]) / 2e-6 - jv[n]).abs() < 1e-6,
                "d row {r} / d v{c}"
            );
        }
        // Hessian of lambda · rows against differences of the gradient.
        let hp = k.hess_pattern();
        let mut hv = vec![0.0; hp.nnz()];
        let lam = [0.7, -2.0];
        k.hess(&v, &[], &lam, &mut hv).unwrap();
        for (n, (&r, &c)) in hp.rows.iter().zip(&hp.cols).enumerate() {
            let (mut a, mut bb) = (v, v);
            a[c] += 1e-6;
            bb[c] -= 1e-6;
            let (mut ja, mut jb) = (vec![0.0; jp.nnz()], vec![0.0; jp.nnz()]);
            k.jac(&a, &[], &mut ja).unwrap();
            k.jac(&bb, &[], &mut jb).unwrap();
            let d: f64 = (0..jp.nnz())
                .filter(|&q| jp.cols[q] == r)
                .map(|q| lam[jp.rows[q]] * (ja[q] - jb[q]) / 2e-6)
                .sum();
            assert!(
                (d - hv[n]).abs() < 1e-5,
                "hess ({r}, {c}): {d} vs {}",
                hv[n]
            );
        }
    }

    #[test]
    fn forbidden_part_of_an_ellipse_matches_its_shape() {
        let e = Shape::Ellipse {
            center: vec![1.0, -2.0],
            axes: vec![2.0, 0.5],
            angle: 0.7,
        };
        let k = PrimPhi::new(4, &[2, 0], &e);
        let v = [0.3, 9.0, 1.9, 0.0];
        let mut out = [0.0];
        k.eval(&v, &[], &mut out).unwrap();
        assert!((out[0] - e.phi(&[v[2], v[0]])).abs() < 1e-12);
        let mut g = vec![0.0; 2];
        k.jac(&v, &[], &mut g).unwrap();
        for (n, &c) in [2usize, 0].iter().enumerate() {
            let (mut a, mut b) = (v, v);
            a[c] += 1e-6;
            b[c] -= 1e-6;
            let fd = (e.phi(&[a[2], a[0]]) - e.phi(&[b[2], b[0]])) / 2e-6;
            assert!((fd - g[n]).abs() < 1e-6, "d/dv{c}: {fd} vs {}", g[n]);
        }
        assert_eq!(k.hess_pattern().nnz(), 3);
    }

    #[test]
    fn outside_rows_of_a_ball_are_negated() {
        let ball = Shape::Ellipse {
            center: vec![0.0; 3],
            axes: vec![2.0; 3],
            angle: 0.0,
        };
        let cell = Cell {
            inside: Vec::new(),
            outside: vec![ball.clone()],
        };
        let b = cell_rows(3, &[0, 1, 2], &cell).unwrap();
        let mut out = [0.0];
        b.kernel.eval(&[1.0, 1.0, 0.5], &[], &mut out).unwrap();
        assert!((out[0] + ball.phi(&[1.0, 1.0, 0.5])).abs() < 1e-12);
    }
}
