//! The direct strategy (the paper's single-phase formulation).
//!
//! A [`Problem`] becomes one [`Model`] phase:
//!
//! * time-on-task `T[i]` is the integral of a smoothed indicator
//!   `σ(-φ_i(v)/ε) · w_i(t)`, where `φ_i` is the member's normalised set
//!   function and `w_i` a smoothed time window (1 without a window);
//! * an atomic return `R[i](r)` is the integral of `r(v) · σ(-φ_i/ε) · w_i(t)`;
//! * forbidden members become path constraints `φ_k(v) >= margin`;
//! * the problem's own integrals stay integrals, and its endpoint function is
//!   evaluated with `F_i = Q_i − shift_i` (the shift is how the driver
//!   corrects the smoothing's exact shortfall, see [`DirectModel::shift`]).
//!
//! `W` and `D` have no useful smooth counterpart here (a local solver gets no
//! gradient from "visited at least once"); problems using them are refused
//! with a message pointing at the sequenced strategy.
//!
//! Derivatives are composed from the kernels' own sparse derivatives with the
//! product rule on small dense per-point scratch arrays (`nv` is the size of
//! one phase point, never of the NLP).

use std::cell::RefCell;

use crate::model::{EvalError, Model, Pattern, PhaseBounds, PhaseDims, PhaseNames};
use crate::tgraph::{Bound, FunctionalKind, Problem, SetRole};

/// Overflow-safe logistic function and its first two derivatives.
fn sigmoid3(z: f64) -> (f64, f64, f64) {
    let s = if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    };
    let d1 = s * (1.0 - s);
    (s, d1, d1 * (1.0 - 2.0 * s))
}

/// What a continuous output row is made of.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Row {
    /// Output of a kernel block (dynamics, a path function, an integral).
    Plain,
    /// `φ(v; params)` of a forbidden member.
    Forbid,
    /// `a(v) · σ(-φ/ε) · w(t)` of a functional ([`SmoothRow`]).
    Smooth,
}

/// A kernel block of consecutive output rows with its scatter maps into the
/// combined Jacobian / Hessian value arrays.
struct Block {
    bound: Bound,
    first_row: usize,
    jac_map: Vec<usize>,
    hess_map: Vec<usize>,
}

/// A composite row's sparse structure: gradient columns of each factor.
struct SmoothRow {
    row: usize,
    phi: Bound,
    rate: Option<Bound>,
    window: Option<(f64, f64)>,
    phi_jac_cols: Vec<usize>,
    rate_jac_cols: Vec<usize>,
    /// Hessian patterns of `φ` and of the rate (empty without a rate),
    /// queried once here rather than at every evaluation.
    phi_hess: Pattern,
    rate_hess: Pattern,
    /// Dense column → index into Jacobian values for this row.
    jac_at: Vec<Option<usize>>,
}

/// A forbidden member's row `φ(v; params) >= margin`, with its scatter
/// map into the Jacobian values and its cached Hessian pattern.
struct ForbidRow {
    row: usize,
    phi: Bound,
    jac_map: Vec<usize>,
    hess: Pattern,
}

/// Work arrays of one evaluation, sized at construction so the solver's
/// per-node calls do not allocate: kernel values, dense gradients (`nv`)
/// and dense Hessians (`nv × nv`).
struct Scratch {
    vals: Vec<f64>,
    gphi: Vec<f64>,
    ga: Vec<f64>,
    gs: Vec<f64>,
    grad: Vec<f64>,
    hs: Vec<f64>,
    ha: Vec<f64>,
    h: Vec<f64>,
}

impl Scratch {
    fn new(nv: usize, nvals: usize) -> Scratch {
        Scratch {
            vals: vec![0.0; nvals],
            gphi: vec![0.0; nv],
            ga: vec![0.0; nv],
            gs: vec![0.0; nv],
            grad: vec![0.0; nv],
            hs: vec![0.0; nv * nv],
            ha: vec![0.0; nv * nv],
            h: vec![0.0; nv * nv],
        }
    }
}

/// Evaluates a kernel's Jacobian (or λ-weighted Hessian) into `buf`
/// (grown once to the largest pattern, never shrunk) and returns the filled
/// prefix.
fn fill(
    buf: &mut Vec<f64>,
    n: usize,
    f: impl FnOnce(&mut [f64]) -> Result<(), EvalError>,
) -> Result<&[f64], EvalError> {
    if buf.len() < n {
        buf.resize(n, 0.0);
    }
    f(&mut buf[..n])?;
    Ok(&buf[..n])
}

/// The single-phase model of the direct strategy.
pub struct DirectModel<'a> {
    problem: &'a Problem,
    /// Smoothing width in normalised set-function units.
    pub eps: f64,
    /// Width of the smoothed time windows, in time units.
    pub window_eps: f64,
    /// Per functional, subtracted from its smoothed integral before the
    /// endpoint sees it (raise it by a measured exact shortfall).
    pub shift: Vec<f64>,
    /// Forbidden sets are held at `φ >= margin`.
    pub margin: f64,
    nv: usize,
    npath: usize,
    nint_own: usize,
    blocks: Vec<Block>,
    forbid: Vec<ForbidRow>,
    smooth: Vec<SmoothRow>,
    jac: Pattern,
    hess: Pattern,
    /// Dense lower-triangle `(r, c)` → index into Hessian values.
    hess_at: Vec<Option<usize>>,
    path_lo: Vec<f64>,
    path_hi: Vec<f64>,
    path_names: Vec<String>,
    /// Endpoint column permutation: model column `j` is problem column `perm[j]`.
    perm: Vec<usize>,
    end_jac: Pattern,
    end_hess: Pattern,
    scratch: RefCell<Scratch>,
    rows: Vec<Row>,
}

/// Why a strategy cannot solve a problem (the whole message).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct Unsupported(pub String);

impl Unsupported {
    /// "the direct strategy cannot handle {what}; use the sequenced strategy".
    pub fn direct(what: impl std::fmt::Display) -> Unsupported {
        Unsupported(format!(
            "the direct strategy cannot handle {what}; use the sequenced strategy"
        ))
    }
    /// "the sequenced strategy cannot handle {what}".
    pub fn sequenced(what: impl std::fmt::Display) -> Unsupported {
        Unsupported(format!("the sequenced strategy cannot handle {what}"))
    }
}

fn lower(r: usize, c: usize) -> (usize, usize) {
    if r >= c {
        (r, c)
    } else {
        (c, r)
    }
}

impl<'a> DirectModel<'a> {
    /// Builds the direct model of `problem` with smoothing width `eps`.
    pub fn new(problem: &'a Problem, eps: f64) -> Result<Self, Unsupported> {
        let nx = problem.nx();
        let nv = problem.nv();
        let mut rows = Vec::new();
        let mut blocks = Vec::new();
        let mut jac = Pattern::new(0, nv);
        let mut hess = Pattern::new(nv, nv);
        let mut hess_at: Vec<Option<usize>> = vec![None; nv * nv];
        let mut hidx = |hess: &mut Pattern, r: usize, c: usize| -> usize {
            let (r, c) = lower(r, c);
            if let Some(i) = hess_at[r * nv + c] {
                return i;
            }
            let i = hess.nnz();
            hess.push(r, c);
            hess_at[r * nv + c] = Some(i);
            i
        };
        let add_block =
            |b: &Bound,
             rows: &mut Vec<Row>,
             jac: &mut Pattern,
             hess: &mut Pattern,
             blocks: &mut Vec<Block>,
             hidx: &mut dyn FnMut(&mut Pattern, usize, usize) -> usize| {
                let first_row = rows.len();
                let n = b.kernel.nout();
                rows.extend((0..n).map(|_| Row::Plain));
                jac.nrows = rows.len();
                let jp = b.kernel.jac_pattern();
                let mut jac_map = Vec::with_capacity(jp.nnz());
                for (&r, &c) in jp.rows.iter().zip(&jp.cols) {
                    jac_map.push(jac.nnz());
                    jac.push(first_row + r, c);
                }
                let hp = b.kernel.hess_pattern();
                let hess_map = hp
                    .rows
                    .iter()
                    .zip(&hp.cols)
                    .map(|(&r, &c)| hidx(hess, r, c))
                    .collect();
                blocks.push(Block {
                    bound: b.clone(),
                    first_row,
                    jac_map,
                    hess_map,
                });
            };

        // Dynamics, then the problem's path functions.
        add_block(
            &problem.dynamics,
            &mut rows,
            &mut jac,
            &mut hess,
            &mut blocks,
            &mut hidx,
        );
        let (mut path_lo, mut path_hi, mut path_names) = (Vec::new(), Vec::new(), Vec::new());
        for p in &problem.path {
            add_block(&p.g, &mut rows, &mut jac, &mut hess, &mut blocks, &mut hidx);
            path_lo.extend_from_slice(&p.lo);
            path_hi.extend_from_slice(&p.hi);
            for k in 0..p.lo.len() {
                path_names.push(p.names.get(k).cloned().unwrap_or_else(|| format!("g{k}")));
            }
        }
        // Forbidden members.
        let mut forbid = Vec::new();
        for fam in problem.sets.iter().filter(|f| f.role == SetRole::Forbidden) {
            let jp = fam.phi.jac_pattern();
            let hp = fam.phi.hess_pattern();
            for m in &fam.members {
                if m.window.is_some() {
                    return Err(Unsupported::direct(format!(
                        "the time window of forbidden set {}[{}]",
                        fam.name, m.index
                    )));
                }
                let row = rows.len();
                rows.push(Row::Forbid);
                jac.nrows = rows.len();
                let mut map = Vec::new();
                for &c in &jp.cols {
                    map.push(jac.nnz());
                    jac.push(row, c);
                }
                for (&r, &c) in hp.rows.iter().zip(&hp.cols) {
                    hidx(&mut hess, r, c);
                }
                forbid.push(ForbidRow {
                    row,
                    phi: Bound {
                        kernel: fam.phi.clone(),
                        params: m.params.clone(),
                    },
                    jac_map: map,
                    hess: hp.clone(),
                });
                path_lo.push(0.0);
                path_hi.push(f64::INFINITY);
                path_names.push(format!("outside {}[{}]", fam.name, m.index));
            }
        }
        let npath = rows.len() - nx;
        // The problem's integrals.
        for (_, q) in &problem.integrals {
            add_block(q, &mut rows, &mut jac, &mut hess, &mut blocks, &mut hidx);
        }
        let nint_own = problem.integrals.len();
        // Smoothed functionals.
        let mut smooth = Vec::new();
        for f in &problem.functionals {
            let fam = &problem.sets[f.family];
            let m = &fam.members[f.member];
            let rate = match &f.kind {
                FunctionalKind::TimeOnTask => None,
                FunctionalKind::Return(r) => Some(r.clone()),
                FunctionalKind::Walk | FunctionalKind::Degree => {
                    return Err(Unsupported::direct(format!("the functional {}", f.name)))
                }
            };
            let phi = Bound {
                kernel: fam.phi.clone(),
                params: m.params.clone(),
            };
            let row = rows.len();
            rows.push(Row::Smooth);
            jac.nrows = rows.len();
            let phi_jac_cols = fam.phi.jac_pattern().cols;
            let rate_jac_cols = rate
                .as_ref()
                .map(|r| r.kernel.jac_pattern().cols)
                .unwrap_or_default();
            let mut cols: Vec<usize> = phi_jac_cols.iter().chain(&rate_jac_cols).copied().collect();
            if m.window.is_some() {
                cols.push(nv - 1);
            }
            cols.sort_unstable();
            cols.dedup();
            let mut jac_at = vec![None; nv];
            for &c in &cols {
                jac_at[c] = Some(jac.nnz());
                jac.push(row, c);
            }
            for &a in &cols {
                for &b in &cols {
                    if a >= b {
                        hidx(&mut hess, a, b);
                    }
                }
            }
            let phi_hess = fam.phi.hess_pattern();
            let rate_hess = rate
                .as_ref()
                .map_or_else(|| Pattern::new(nv, nv), |r| r.kernel.hess_pattern());
            for hp in [&phi_hess, &rate_hess] {
                for (&r, &c) in hp.rows.iter().zip(&hp.cols) {
                    hidx(&mut hess, r, c);
                }
            }
            smooth.push(SmoothRow {
                row,
                phi,
                rate,
                window: m.window,
                phi_jac_cols,
                rate_jac_cols,
                phi_hess,
                rate_hess,
                jac_at,
            });
        }

        // Endpoint permutation: model e = [t0, x0, tf, xf, Q_own, Q_func, p],
        // problem e = [t0, x0, tf, xf, F, Q, p].
        let nf = problem.functionals.len();
        let head = 2 + 2 * nx;
        let ne = problem.ne();
        let mut perm: Vec<usize> = (0..ne).collect();
        for k in 0..nint_own {
            perm[head + k] = head + nf + k;
        }
        for k in 0..nf {
            perm[head + nint_own + k] = head + k;
        }
        let mut inv = vec![0; ne];
        for (j, &pj) in perm.iter().enumerate() {
            inv[pj] = j;
        }
        let ej = problem.endpoint.f.kernel.jac_pattern();
        let mut end_jac = Pattern::new(ej.nrows, ne);
        for (&r, &c) in ej.rows.iter().zip(&ej.cols) {
            end_jac.push(r, inv[c]);
        }
        let eh = problem.endpoint.f.kernel.hess_pattern();
        let mut end_hess = Pattern::new(ne, ne);
        for (&r, &c) in eh.rows.iter().zip(&eh.cols) {
            let (r, c) = lower(inv[r], inv[c]);
            end_hess.push(r, c);
        }

        // Largest value array any kernel of a row writes.
        let nvals = blocks
            .iter()
            .map(|b| b.jac_map.len().max(b.hess_map.len()))
            .chain(forbid.iter().map(|f| f.jac_map.len().max(f.hess.nnz())))
            .chain(smooth.iter().map(|s| {
                s.phi_jac_cols
                    .len()
                    .max(s.rate_jac_cols.len())
                    .max(s.phi_hess.nnz())
                    .max(s.rate_hess.nnz())
            }))
            .max()
            .unwrap_or(0);
        Ok(DirectModel {
            problem,
            eps,
            window_eps: 1e-2,
            shift: vec![0.0; nf],
            margin: 0.0,
            nv,
            npath,
            nint_own,
            blocks,
            forbid,
            smooth,
            jac,
            hess,
            hess_at,
            path_lo,
            path_hi,
            path_names,
            perm,
            end_jac,
            end_hess,
            scratch: RefCell::new(Scratch::new(nv, nvals)),
            rows,
        })
    }

    /// The smoothed window factor `w(t)` and its first two derivatives.
    fn window(&self, w: Option<(f64, f64)>, t: f64) -> (f64, f64, f64) {
        match w {
            None => (1.0, 0.0, 0.0),
            Some((ta, tb)) => {
                let e = self.window_eps;
                let (a, da, dda) = sigmoid3((t - ta) / e);
                let (b, db, ddb) = sigmoid3((tb - t) / e);
                let (da, dda) = (da / e, dda / (e * e));
                let (db, ddb) = (-db / e, ddb / (e * e));
                (a * b, da * b + a * db, dda * b + 2.0 * da * db + a * ddb)
            }
        }
    }

    /// Value of a smoothed row at `v`; with `want >= 1` also its dense
    /// gradient in `w.grad`, with `want >= 2` its dense full Hessian in
    /// `w.h` (both `nv` resp. `nv × nv`, row-major).
    fn smooth_row(
        &self,
        s: &SmoothRow,
        v: &[f64],
        want: u8,
        w: &mut Scratch,
    ) -> Result<f64, EvalError> {
        let nv = self.nv;
        let t = nv - 1;
        let mut o = [0.0];
        s.phi.kernel.eval(v, &s.phi.params, &mut o)?;
        let (sg, d1, d2) = sigmoid3(-o[0] / self.eps);
        let (win, dwin, ddwin) = self.window(s.window, v[t]);
        let mut a = 1.0;
        if let Some(r) = &s.rate {
            r.kernel.eval(v, &r.params, &mut o)?;
            a = o[0];
        }
        let value = a * sg * win;
        if want == 0 {
            return Ok(value);
        }
        let Scratch {
            vals,
            gphi,
            ga,
            gs,
            grad,
            hs,
            ha,
            h,
        } = w;
        // ∇φ and ∇a (dense).
        gphi.fill(0.0);
        ga.fill(0.0);
        let jv = fill(vals, s.phi_jac_cols.len(), |b| {
            s.phi.kernel.jac(v, &s.phi.params, b)
        })?;
        for (&c, &x) in s.phi_jac_cols.iter().zip(jv) {
            gphi[c] += x;
        }
        if let Some(r) = &s.rate {
            let jv = fill(vals, s.rate_jac_cols.len(), |b| {
                r.kernel.jac(v, &r.params, b)
            })?;
            for (&c, &x) in s.rate_jac_cols.iter().zip(jv) {
                ga[c] += x;
            }
        }
        // σ = σ(-φ/ε): ∇σ = -σ'/ε ∇φ, ∇²σ = σ''/ε² ∇φ∇φᵀ - σ'/ε ∇²φ.
        // The window factor depends on t only: ∇w = w' e_t, ∇²w = w'' e_t e_tᵀ.
        let ie = 1.0 / self.eps;
        for c in 0..nv {
            gs[c] = -d1 * ie * gphi[c];
            grad[c] = win * (sg * ga[c] + a * gs[c]);
        }
        grad[t] += a * sg * dwin;
        if want == 1 {
            return Ok(value);
        }
        for r in 0..nv {
            for c in 0..nv {
                hs[r * nv + c] = d2 * ie * ie * gphi[r] * gphi[c];
            }
        }
        let hv = fill(vals, s.phi_hess.nnz(), |b| {
            s.phi.kernel.hess(v, &s.phi.params, &[1.0], b)
        })?;
        for ((&r, &c), &x) in s.phi_hess.rows.iter().zip(&s.phi_hess.cols).zip(hv) {
            hs[r * nv + c] -= d1 * ie * x;
            if r != c {
                hs[c * nv + r] -= d1 * ie * x;
            }
        }
        ha.fill(0.0);
        if let Some(rk) = &s.rate {
            let hv = fill(vals, s.rate_hess.nnz(), |b| {
                rk.kernel.hess(v, &rk.params, &[1.0], b)
            })?;
            for ((&r, &c), &x) in s.rate_hess.rows.iter().zip(&s.rate_hess.cols).zip(hv) {
                ha[r * nv + c] += x;
                if r != c {
                    ha[c * nv + r] += x;
                }
            }
        }
        // Product rule for a · σ · w.
        for r in 0..nv {
            for c in 0..nv {
                let i = r * nv + c;
                h[i] = win * (sg * ha[i] + a * hs[i] + ga[r] * gs[c] + gs[r] * ga[c]);
            }
        }
        for k in 0..nv {
            let cross = dwin * (sg * ga[k] + a * gs[k]);
            h[k * nv + t] += cross;
            h[t * nv + k] += cross;
        }
        h[t * nv + t] += a * sg * ddwin;
        Ok(value)
    }

    fn problem_endpoint_input(&self, e: &[f64]) -> Vec<f64> {
        let nx = self.problem.nx();
        let head = 2 + 2 * nx;
        let mut out = vec![0.0; e.len()];
        for (j, &x) in e.iter().enumerate() {
            out[self.perm[j]] = x;
        }
        for (k, s) in self.shift.iter().enumerate() {
            out[head + k] -= s;
        }
        out
    }

    /// Row index of the smoothed integral of functional `k` among the
    /// phase's integrals.
    pub fn functional_integral(&self, k: usize) -> usize {
        self.nint_own + k
    }
}

impl Model for DirectModel<'_> {
    fn num_phases(&self) -> usize {
        1
    }
    fn num_static(&self) -> usize {
        self.problem.np()
    }
    fn static_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (
            self.problem.statics.iter().map(|s| s.lo).collect(),
            self.problem.statics.iter().map(|s| s.hi).collect(),
        )
    }
    fn static_names(&self) -> Vec<String> {
        self.problem
            .statics
            .iter()
            .map(|s| s.name.clone())
            .collect()
    }
    fn phase_dims(&self, _phase: usize) -> PhaseDims {
        PhaseDims {
            nx: self.problem.nx(),
            nu: self.problem.nu(),
            npath: self.npath,
            nint: self.nint_own + self.smooth.len(),
        }
    }
    fn phase_bounds(&self, _phase: usize) -> PhaseBounds {
        let p = self.problem;
        let inf = f64::INFINITY;
        let nx = p.nx();
        PhaseBounds {
            t0: p.t0,
            tf: p.tf,
            duration: (0.0, inf),
            x_lo: p.states.iter().map(|s| s.lo).collect(),
            x_hi: p.states.iter().map(|s| s.hi).collect(),
            x0_lo: vec![-inf; nx],
            x0_hi: vec![inf; nx],
            xf_lo: vec![-inf; nx],
            xf_hi: vec![inf; nx],
            u_lo: p.controls.iter().map(|s| s.lo).collect(),
            u_hi: p.controls.iter().map(|s| s.hi).collect(),
            path_lo: self
                .path_lo
                .iter()
                .enumerate()
                .map(|(i, &l)| {
                    if self.is_forbid_row(i) {
                        self.margin
                    } else {
                        l
                    }
                })
                .collect(),
            path_hi: self.path_hi.clone(),
        }
    }
    fn phase_names(&self, _phase: usize) -> PhaseNames {
        let p = self.problem;
        PhaseNames {
            states: p.states.iter().map(|s| s.name.clone()).collect(),
            controls: p.controls.iter().map(|s| s.name.clone()).collect(),
            path: self.path_names.clone(),
            integrals: p
                .integrals
                .iter()
                .map(|(n, _)| n.clone())
                .chain(p.functionals.iter().map(|f| format!("smoothed {}", f.name)))
                .collect(),
        }
    }

    fn continuous(&self, _phase: usize, v: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        for b in &self.blocks {
            let n = b.bound.kernel.nout();
            b.bound
                .kernel
                .eval(v, &b.bound.params, &mut out[b.first_row..b.first_row + n])?;
        }
        for f in &self.forbid {
            f.phi
                .kernel
                .eval(v, &f.phi.params, &mut out[f.row..f.row + 1])?;
        }
        let w = &mut *self.scratch.borrow_mut();
        for s in &self.smooth {
            out[s.row] = self.smooth_row(s, v, 0, w)?;
        }
        Ok(())
    }
    fn continuous_jac_pattern(&self, _phase: usize) -> Pattern {
        self.jac.clone()
    }
    fn continuous_jac(&self, _phase: usize, v: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        let w = &mut *self.scratch.borrow_mut();
        for b in &self.blocks {
            let jv = fill(&mut w.vals, b.jac_map.len(), |buf| {
                b.bound.kernel.jac(v, &b.bound.params, buf)
            })?;
            for (&i, &x) in b.jac_map.iter().zip(jv) {
                vals[i] = x;
            }
        }
        for f in &self.forbid {
            let jv = fill(&mut w.vals, f.jac_map.len(), |buf| {
                f.phi.kernel.jac(v, &f.phi.params, buf)
            })?;
            for (&i, &x) in f.jac_map.iter().zip(jv) {
                vals[i] = x;
            }
        }
        for s in &self.smooth {
            self.smooth_row(s, v, 1, w)?;
            for (c, at) in s.jac_at.iter().enumerate() {
                if let Some(i) = at {
                    vals[*i] = w.grad[c];
                }
            }
        }
        Ok(())
    }
    fn continuous_hess_pattern(&self, _phase: usize) -> Pattern {
        self.hess.clone()
    }
    fn continuous_hess(
        &self,
        _phase: usize,
        v: &[f64],
        lambda: &[f64],
        vals: &mut [f64],
    ) -> Result<(), EvalError> {
        vals.iter_mut().for_each(|x| *x = 0.0);
        let nv = self.nv;
        let w = &mut *self.scratch.borrow_mut();
        for b in &self.blocks {
            let n = b.bound.kernel.nout();
            let lam = &lambda[b.first_row..b.first_row + n];
            if lam.iter().all(|&l| l == 0.0) {
                continue;
            }
            let hv = fill(&mut w.vals, b.hess_map.len(), |buf| {
                b.bound.kernel.hess(v, &b.bound.params, lam, buf)
            })?;
            for (&i, &x) in b.hess_map.iter().zip(hv) {
                vals[i] += x;
            }
        }
        for f in &self.forbid {
            let lam = lambda[f.row];
            if lam == 0.0 {
                continue;
            }
            let hv = fill(&mut w.vals, f.hess.nnz(), |buf| {
                f.phi.kernel.hess(v, &f.phi.params, &[lam], buf)
            })?;
            for ((&r, &c), &x) in f.hess.rows.iter().zip(&f.hess.cols).zip(hv) {
                if let Some(i) = self.hess_at[r * nv + c] {
                    vals[i] += x;
                }
            }
        }
        for s in &self.smooth {
            let lam = lambda[s.row];
            if lam == 0.0 {
                continue;
            }
            self.smooth_row(s, v, 2, w)?;
            for r in 0..nv {
                for c in 0..=r {
                    if let Some(i) = self.hess_at[r * nv + c] {
                        vals[i] += lam * w.h[r * nv + c];
                    }
                }
            }
        }
        Ok(())
    }

    fn num_endpoint(&self) -> usize {
        self.problem.endpoint.lo.len()
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (
            self.problem.endpoint.lo.clone(),
            self.problem.endpoint.hi.clone(),
        )
    }
    fn endpoint_names(&self) -> Vec<String> {
        self.problem.endpoint.names.clone()
    }
    fn endpoint(&self, e: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        let pe = self.problem_endpoint_input(e);
        let f = &self.problem.endpoint.f;
        f.kernel.eval(&pe, &f.params, out)
    }
    fn endpoint_jac_pattern(&self) -> Pattern {
        self.end_jac.clone()
    }
    fn endpoint_jac(&self, e: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        let pe = self.problem_endpoint_input(e);
        let f = &self.problem.endpoint.f;
        f.kernel.jac(&pe, &f.params, vals)
    }
    fn endpoint_hess_pattern(&self) -> Pattern {
        self.end_hess.clone()
    }
    fn endpoint_hess(&self, e: &[f64], lambda: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        let pe = self.problem_endpoint_input(e);
        let f = &self.problem.endpoint.f;
        f.kernel.hess(&pe, &f.params, lambda, vals)
    }
}

impl DirectModel<'_> {
    fn is_forbid_row(&self, path_index: usize) -> bool {
        let nx = self.problem.nx();
        self.rows.get(nx + path_index) == Some(&Row::Forbid)
    }
}
