//! QP subproblems through clarabel, built once and updated in place.
//!
//! In scaled variables the SQP subproblem is
//! `min ½ΔᵀPΔ + gᵀΔ  s.t.  lo ≤ c + JΔ ≤ hi,  lo_z ≤ z + Δ ≤ hi_z`,
//! written for clarabel as `AΔ + s = b` with rows
//! `[equalities; fixed variables]` in the zero cone and
//! `[upper rows; lower rows; upper bounds; lower bounds]` in the nonnegative
//! cone (only finite bounds get a row). The *elastic* variant adds slacks to
//! every general constraint row, penalised by `ρ` in the objective, so it is
//! always feasible.

// Index loops over several parallel arrays read best in numerical code.
#![allow(clippy::needless_range_loop)]

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::pdas::Pdas;
use crate::sparse::assemble;

/// Classification of constraint rows and variables into QP rows.
pub(crate) struct QpRows {
    pub n: usize,
    pub m: usize,
    pub eq: Vec<usize>,
    pub fixed: Vec<usize>,
    hi: Vec<usize>,
    lo: Vec<usize>,
    ub: Vec<usize>,
    lb: Vec<usize>,
}

impl QpRows {
    pub fn new(con_lo: &[f64], con_hi: &[f64], var_lo: &[f64], var_hi: &[f64]) -> QpRows {
        let mut r = QpRows {
            n: var_lo.len(),
            m: con_lo.len(),
            eq: vec![],
            fixed: vec![],
            hi: vec![],
            lo: vec![],
            ub: vec![],
            lb: vec![],
        };
        for (i, (&l, &h)) in con_lo.iter().zip(con_hi).enumerate() {
            if l == h {
                r.eq.push(i);
            } else {
                if h.is_finite() {
                    r.hi.push(i);
                }
                if l.is_finite() {
                    r.lo.push(i);
                }
            }
        }
        for (j, (&l, &h)) in var_lo.iter().zip(var_hi).enumerate() {
            if l == h {
                r.fixed.push(j);
            } else {
                if h.is_finite() {
                    r.ub.push(j);
                }
                if l.is_finite() {
                    r.lb.push(j);
                }
            }
        }
        r
    }

    fn nzero(&self) -> usize {
        self.eq.len() + self.fixed.len()
    }
}

/// Where a QP matrix entry comes from.
#[derive(Clone, Copy)]
enum Src {
    Jac(usize, f64),
    Const(f64),
}

/// The augmented-Lagrangian term `ρ/2 ‖A_E Δ − b_E‖²` over the equality
/// rows (linearised equalities and fixed variables) added to the QP
/// objective. On the feasible set of the QP it changes nothing (same step,
/// same multipliers), but it adds curvature along the constraint normals,
/// so an exact Lagrangian Hessian that is only positive definite on the
/// null space of the equalities becomes a convex `P` clarabel accepts.
struct Augment {
    /// Slot in the augmented pattern of every entry of the NLP Hessian.
    pslot: Vec<usize>,
    /// `(jac position a, jac position b, slot)`: `P[slot] += ρ J_a J_b`.
    pairs: Vec<(usize, usize, usize)>,
    /// Per equality row (in `rows.eq` order): `(column, jac position)`.
    eqrows: Vec<Vec<(usize, usize)>>,
    /// Slot of the diagonal entry of each fixed variable.
    fixslot: Vec<usize>,

    /// Upper-triangular pattern of `P + ρ (A_Eᵀ A_E)` (values scratch).
    mat: CscMatrix<f64>,
}

/// Longest equality row (nonzeros) included in the augmentation.
const AUGMENT_MAX_ROW: usize = 64;

impl Augment {
    fn new(rows: &QpRows, p: &CscMatrix<f64>, jac: &CscMatrix<f64>, ntot: usize) -> Augment {
        let mut eq_index = vec![usize::MAX; rows.m];
        for (k, &i) in rows.eq.iter().enumerate() {
            eq_index[i] = k;
        }
        let mut eqrows: Vec<Vec<(usize, usize)>> = vec![Vec::new(); rows.eq.len()];
        for j in 0..jac.n {
            for q in jac.colptr[j]..jac.colptr[j + 1] {
                let k = eq_index[jac.rowval[q]];
                if k != usize::MAX {
                    eqrows[k].push((j, q));
                }
            }
        }
        let mut trow = Vec::new();
        let mut tcol = Vec::new();
        for j in 0..p.n {
            for k in p.colptr[j]..p.colptr[j + 1] {
                trow.push(p.rowval[k]);
                tcol.push(j);
            }
        }
        let np = trow.len();
        // Rows with many entries (quadrature rows of integrals, endpoint
        // rows over all nodes) would make `A_Eᵀ A_E` dense: leave them out.
        for row in eqrows.iter_mut() {
            if row.len() > AUGMENT_MAX_ROW {
                row.clear();
            }
        }
        let mut pair_pos = Vec::new();
        for row in &eqrows {
            for (a, &(ja, pa)) in row.iter().enumerate() {
                for &(jb, pb) in &row[a..] {
                    // Columns are sorted within a row, so ja <= jb.
                    trow.push(ja);
                    tcol.push(jb);
                    pair_pos.push((pa, pb));
                }
            }
        }
        let npair = pair_pos.len();
        for &j in &rows.fixed {
            trow.push(j);
            tcol.push(j);
        }
        let asm = assemble(ntot, ntot, &trow, &tcol);
        let pslot = asm.slot[..np].to_vec();
        let pairs = pair_pos
            .iter()
            .zip(&asm.slot[np..np + npair])
            .map(|(&(a, b), &s)| (a, b, s))
            .collect();
        let fixslot = asm.slot[np + npair..].to_vec();
        Augment {
            pslot,
            pairs,
            eqrows,
            fixslot,
            mat: asm.mat,
        }
    }
}

/// Result of one QP solve (in scaled NLP terms).
pub(crate) struct QpOut {
    pub status: SolverStatus,
    pub iters: usize,
}

pub(crate) struct Qp {
    solver: DefaultSolver<f64>,
    rows: QpRows,
    crow: Vec<[(usize, f64); 2]>,
    vrow: Vec<[(usize, f64); 2]>,
    src: Vec<Src>,
    anz: Vec<f64>,
    q: Vec<f64>,
    /// `obj * grad` (and the elastic penalties) before the augmentation shift.
    q_base: Vec<f64>,
    al: Option<Augment>,
    /// Augmentation weight used by the last full solve.
    al_rho: f64,
    b: Vec<f64>,
    /// Primal step (length `n`).
    pub dx: Vec<f64>,
    /// Multipliers of the general constraints (length `m`).
    pub lam: Vec<f64>,
    /// Multipliers of the variable bounds (length `n`).
    pub mu: Vec<f64>,
    /// Sum of the elastic slacks (0 for the plain QP).
    pub slack_sum: f64,
    /// Total QP solve time (both solvers) in seconds.
    pub time: f64,
    /// The warm-started active-set solver (plain QP only), tried first.
    pdas: Option<Pdas>,
    /// clarabel's matrices are older than the last data (the active-set
    /// solver took the last full solves).
    stale: bool,
    /// Solves taken by the active-set solver, and those it handed on to clarabel.
    pub active_solves: usize,
    pub fallbacks: usize,
    /// Time in the active-set solver (part of `time`), seconds.
    pub active_time: f64,
}

pub(crate) struct QpData<'a> {
    pub p: &'a CscMatrix<f64>,
    pub jac: &'a CscMatrix<f64>,
    pub grad: &'a [f64],
    pub c: &'a [f64],
    pub z: &'a [f64],
    pub con_lo: &'a [f64],
    pub con_hi: &'a [f64],
    pub var_lo: &'a [f64],
    pub var_hi: &'a [f64],
    /// Objective weight on the gradient (0 in restoration).
    pub obj: f64,
    /// Elastic penalty.
    pub rho: f64,
    /// Augmented-Lagrangian weight on the equality rows (0: plain `P`;
    /// only used by a QP built with `augment`).
    pub al_rho: f64,
}

/// clarabel iterations of one QP. An iterate that reaches it primal and
/// dual feasible ([`QP_INEXACT_RES`]) is used as an inexact step (the
/// line search judges it). Degenerate QPs (Goddard's singular arc) stall
/// at a relative gap ~1e-7 with step lengths of 0.01–0.5 for hundreds of
/// iterations, more the finer the mesh: Goddard trapezoidal N = 3000 took
/// 21.1 s (11 SQP iterations) with a cap of 200, 14.5 s (13) with 60;
/// N = 1000 3.7 s → 3.0 s (11 both); the validation set's iteration
/// counts are unchanged; a cap of 25 broke N = 3000 (86 SQP iterations).
const QP_MAX_ITER: u32 = 60;

/// Largest primal and dual residual (clarabel's) of a QP iterate at
/// [`QP_MAX_ITER`] accepted as an inexact step.
const QP_INEXACT_RES: f64 = 1e-6;

/// clarabel settings: defaults (static regularisation 1e-8 with iterative
/// refinement) without presolve. A cheaper variant (regularisation 1e-10,
/// no refinement: 2.6× less time per IPM iteration on Goddard QPs) was
/// measured and dropped: the SQP path is sensitive to the less accurate
/// steps (Goddard 14 → 43 SQP iterations, catalyst stopped converging).
fn settings() -> DefaultSettings<f64> {
    let mut s = DefaultSettingsBuilder::<f64>::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(QP_MAX_ITER)
        .build()
        .unwrap_or_default();
    s.presolve_enable = false;
    s.verbose = false;
    s.direct_solve_method = "qdldl".into();
    s
}

impl Qp {
    /// With `augment` (ignored for the elastic QP) the `P` pattern also
    /// holds `A_Eᵀ A_E`, so [`QpData::al_rho`] can be positive.
    pub fn new(rows: &QpRows, d: &QpData, elastic: bool, augment: bool) -> Result<Qp, String> {
        let n = rows.n;
        let m = rows.m;
        // QP rows of each general constraint and each variable (up to two, signed).
        let mut crow: Vec<[(usize, f64); 2]> = vec![[(usize::MAX, 0.0); 2]; m];
        let mut vrow: Vec<[(usize, f64); 2]> = vec![[(usize::MAX, 0.0); 2]; n];
        let mut r = 0;
        for &i in &rows.eq {
            crow[i][0] = (r, 1.0);
            r += 1;
        }
        for &j in &rows.fixed {
            vrow[j][0] = (r, 1.0);
            r += 1;
        }
        for &i in &rows.hi {
            crow[i][0] = (r, 1.0);
            r += 1;
        }
        for &i in &rows.lo {
            let s = usize::from(crow[i][0].0 != usize::MAX);
            crow[i][s] = (r, -1.0);
            r += 1;
        }
        for &j in &rows.ub {
            vrow[j][0] = (r, 1.0);
            r += 1;
        }
        for &j in &rows.lb {
            let s = usize::from(vrow[j][0].0 != usize::MAX);
            vrow[j][s] = (r, -1.0);
            r += 1;
        }
        let nbase = r;
        let nslack = if elastic {
            2 * rows.eq.len() + rows.hi.len() + rows.lo.len()
        } else {
            0
        };
        let mrows = nbase + nslack;
        let ntot = n + nslack;
        let mut trow = Vec::new();
        let mut tcol = Vec::new();
        let mut tsrc = Vec::new();
        let jac = d.jac;
        for j in 0..n {
            for p in jac.colptr[j]..jac.colptr[j + 1] {
                for &(qr, s) in &crow[jac.rowval[p]] {
                    if qr != usize::MAX {
                        trow.push(qr);
                        tcol.push(j);
                        tsrc.push(Src::Jac(p, s));
                    }
                }
            }
            for &(qr, s) in &vrow[j] {
                if qr != usize::MAX {
                    trow.push(qr);
                    tcol.push(j);
                    tsrc.push(Src::Const(s));
                }
            }
        }
        if elastic {
            // Slack columns: one entry in their constraint row, one in their
            // own `-s ≤ 0` row.
            let mut col = n;
            let mut srow = nbase;
            let mut targets: Vec<(usize, f64)> = Vec::with_capacity(nslack);
            for k in 0..rows.eq.len() {
                targets.push((k, 1.0));
                targets.push((k, -1.0));
            }
            let h0 = rows.nzero();
            for k in 0..rows.hi.len() + rows.lo.len() {
                targets.push((h0 + k, -1.0));
            }
            for (qr, sign) in targets {
                trow.push(qr);
                tcol.push(col);
                tsrc.push(Src::Const(sign));
                trow.push(srow);
                tcol.push(col);
                tsrc.push(Src::Const(-1.0));
                col += 1;
                srow += 1;
            }
        }
        let asm = assemble(mrows, ntot, &trow, &tcol);
        let mut src = vec![Src::Const(0.0); asm.mat.nzval.len()];
        for (k, &s) in asm.slot.iter().enumerate() {
            src[s] = tsrc[k];
        }
        let mut amat = asm.mat;
        for (v, s) in amat.nzval.iter_mut().zip(&src) {
            *v = match *s {
                Src::Jac(p, sg) => sg * jac.nzval[p],
                Src::Const(sg) => sg,
            };
        }
        // P padded with empty columns for the slacks, or the augmented pattern.
        let (pmat, al) = if augment && !elastic {
            let mut al = Augment::new(rows, d.p, jac, ntot);
            al.mat.nzval.iter_mut().for_each(|v| *v = 0.0);
            for (k, &s) in al.pslot.iter().enumerate() {
                al.mat.nzval[s] += d.p.nzval[k];
            }
            (al.mat.clone(), Some(al))
        } else {
            let mut pcolptr = d.p.colptr.clone();
            let last = *pcolptr.last().unwrap_or(&0);
            pcolptr.extend(std::iter::repeat_n(last, nslack));
            (
                CscMatrix::new(ntot, ntot, pcolptr, d.p.rowval.clone(), d.p.nzval.clone()),
                None,
            )
        };
        let mut cones = Vec::new();
        if rows.nzero() > 0 {
            cones.push(SupportedConeT::ZeroConeT(rows.nzero()));
        }
        if mrows > rows.nzero() {
            cones.push(SupportedConeT::NonnegativeConeT(mrows - rows.nzero()));
        }
        let pdas = if elastic {
            None
        } else {
            Some(Pdas::new(&pmat, jac, rows)?)
        };
        let mut qp = Qp {
            pdas,
            stale: false,
            active_solves: 0,
            fallbacks: 0,
            active_time: 0.0,
            solver: {
                let q0 = vec![0.0; ntot];
                let b0 = vec![0.0; mrows];
                DefaultSolver::new(&pmat, &q0, &amat, &b0, &cones, settings())
                    .map_err(|e| format!("clarabel setup: {e}"))?
            },
            rows: rows_clone(rows),
            crow,
            vrow,
            src,
            anz: amat.nzval.clone(),
            q_base: vec![0.0; ntot],
            al,
            al_rho: 0.0,
            q: vec![0.0; ntot],
            b: vec![0.0; mrows],
            dx: vec![0.0; n],
            lam: vec![0.0; m],
            mu: vec![0.0; n],
            slack_sum: 0.0,
            time: 0.0,
        };
        qp.fill_b(d);
        Ok(qp)
    }

    fn fill_b(&mut self, d: &QpData) {
        let rows = &self.rows;
        let b = &mut self.b;
        let mut r = 0;
        for &i in &rows.eq {
            b[r] = d.con_lo[i] - d.c[i];
            r += 1;
        }
        for &j in &rows.fixed {
            b[r] = d.var_lo[j] - d.z[j];
            r += 1;
        }
        for &i in &rows.hi {
            b[r] = d.con_hi[i] - d.c[i];
            r += 1;
        }
        for &i in &rows.lo {
            b[r] = d.c[i] - d.con_lo[i];
            r += 1;
        }
        for &j in &rows.ub {
            b[r] = d.var_hi[j] - d.z[j];
            r += 1;
        }
        for &j in &rows.lb {
            b[r] = d.z[j] - d.var_lo[j];
            r += 1;
        }
        for v in b[r..].iter_mut() {
            *v = 0.0;
        }
    }

    /// Active-set solves handed on to clarabel, by reason: wrong inertia,
    /// inaccurate, inconsistent set, unsettled.
    pub fn active_set_fails(&self) -> [usize; 4] {
        self.pdas.as_ref().map_or([0; 4], |p| p.fails)
    }

    /// `(nnz of the KKT matrix, nnz of its factor)`.
    pub fn kkt_nnz(&self) -> (usize, usize) {
        (
            self.solver.info.linsolver.nnzA,
            self.solver.info.linsolver.nnzL,
        )
    }

    /// Solve with new data. With `only_b`, the matrices and `q` are kept
    /// from the previous solve (second-order correction).
    pub fn solve(&mut self, d: &QpData, only_b: bool) -> Result<QpOut, String> {
        let n = self.rows.n;
        if !only_b {
            for (v, s) in self.anz.iter_mut().zip(&self.src) {
                *v = match *s {
                    Src::Jac(p, sg) => sg * d.jac.nzval[p],
                    Src::Const(sg) => sg,
                };
            }
            for (qi, g) in self.q_base[..n].iter_mut().zip(d.grad) {
                *qi = d.obj * g;
            }
            for qi in self.q_base[n..].iter_mut() {
                *qi = d.rho;
            }
            self.al_rho = if self.al.is_some() { d.al_rho } else { 0.0 };
            if let Some(al) = &mut self.al {
                let rho = self.al_rho;
                let nz = &mut al.mat.nzval;
                nz.iter_mut().for_each(|v| *v = 0.0);
                for (k, &s) in al.pslot.iter().enumerate() {
                    nz[s] += d.p.nzval[k];
                }
                if rho > 0.0 {
                    let jv = &d.jac.nzval;
                    for &(a, b, s) in &al.pairs {
                        nz[s] += rho * jv[a] * jv[b];
                    }
                    for &s in &al.fixslot {
                        nz[s] += rho;
                    }
                }
            }
            self.stale = true;
            if let Some(pd) = &mut self.pdas {
                pd.invalidate();
            }
        }
        self.fill_b(d);
        // q = q_base − ρ A_Eᵀ b_E (the augmentation's linear term).
        self.q.copy_from_slice(&self.q_base);
        if let (Some(al), true) = (&self.al, self.al_rho > 0.0) {
            let rho = self.al_rho;
            for (k, row) in al.eqrows.iter().enumerate() {
                let bk = rho * self.b[k];
                for &(j, p) in row {
                    self.q[j] -= bk * d.jac.nzval[p];
                }
            }
            let ne = self.rows.eq.len();
            for (t, &j) in self.rows.fixed.iter().enumerate() {
                self.q[j] -= rho * self.b[ne + t];
            }
        }
        let pmat = match &self.al {
            Some(al) => &al.mat,
            None => d.p,
        };
        if let Some(pd) = self.pdas.as_mut().filter(|pd| pd.warm) {
            let t0 = Instant::now();
            let got = pd.solve(pmat, &self.q, d);
            let dt = t0.elapsed().as_secs_f64();
            self.time += dt;
            self.active_time += dt;
            if let Some(iters) = got {
                self.dx.copy_from_slice(&pd.dx);
                self.lam.copy_from_slice(&pd.lam);
                self.mu.copy_from_slice(&pd.mu);
                self.slack_sum = 0.0;
                self.active_solves += 1;
                return Ok(QpOut {
                    status: SolverStatus::Solved,
                    iters,
                });
            }
            self.fallbacks += 1;
        }
        if self.stale {
            self.solver
                .update_P(&pmat.nzval)
                .map_err(|e| format!("clarabel update_P: {e}"))?;
            self.solver
                .update_A(&self.anz)
                .map_err(|e| format!("clarabel update_A: {e}"))?;
            self.stale = false;
        }
        self.solver
            .update_q(&self.q)
            .map_err(|e| format!("clarabel update_q: {e}"))?;
        self.solver
            .update_b(&self.b)
            .map_err(|e| format!("clarabel update_b: {e}"))?;
        self.solver.solve();
        let iters = self.solver.solution.iterations as usize;
        let sol = &self.solver.solution;
        self.dx.copy_from_slice(&sol.x[..n]);
        self.slack_sum = sol.x[n..].iter().map(|v| v.max(0.0)).sum();
        for (i, cr) in self.crow.iter().enumerate() {
            let mut l = 0.0;
            for &(r, s) in cr {
                if r != usize::MAX {
                    l += s * sol.z[r];
                }
            }
            self.lam[i] = l;
        }
        for (j, vr) in self.vrow.iter().enumerate() {
            let mut l = 0.0;
            for &(r, s) in vr {
                if r != usize::MAX {
                    l += s * sol.z[r];
                }
            }
            self.mu[j] = l;
        }
        self.time += sol.solve_time;
        let status = match sol.status {
            SolverStatus::MaxIterations
                if sol.r_prim <= QP_INEXACT_RES && sol.r_dual <= QP_INEXACT_RES =>
            {
                SolverStatus::AlmostSolved
            }
            s => s,
        };
        if let Some(pd) = &mut self.pdas {
            if matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
                pd.seed(&self.lam, &self.mu);
            }
        }
        Ok(QpOut { status, iters })
    }
}

fn rows_clone(r: &QpRows) -> QpRows {
    QpRows {
        n: r.n,
        m: r.m,
        eq: r.eq.clone(),
        fixed: r.fixed.clone(),
        hi: r.hi.clone(),
        lo: r.lo.clone(),
        ub: r.ub.clone(),
        lb: r.lb.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `min ½(Δ₁² − Δ₂²) + ½Δ₁  s.t.  Δ₂ = 1`: `P` is indefinite but
    /// positive definite on the null space of the equality; with the
    /// augmentation the convex QP has the same solution and multiplier.
    #[test]
    fn augmentation_convexifies_on_the_null_space() {
        let p = CscMatrix::new(2, 2, vec![0, 1, 2], vec![0, 1], vec![1.0, -1.0]);
        let jac = CscMatrix::new(1, 2, vec![0, 0, 1], vec![0], vec![1.0]);
        let inf = f64::INFINITY;
        let rows = QpRows::new(&[1.0], &[1.0], &[-inf, -inf], &[inf, inf]);
        let d = QpData {
            p: &p,
            jac: &jac,
            grad: &[0.5, 0.0],
            c: &[0.0],
            z: &[0.0, 0.0],
            con_lo: &[1.0],
            con_hi: &[1.0],
            var_lo: &[-inf, -inf],
            var_hi: &[inf, inf],
            obj: 1.0,
            rho: 0.0,
            al_rho: 1.0,
        };
        let mut qp = Qp::new(&rows, &d, false, true).expect("setup");
        let out = qp.solve(&d, false).expect("solve");
        assert!(
            matches!(out.status, SolverStatus::Solved),
            "{:?}",
            out.status
        );
        assert!((qp.dx[0] + 0.5).abs() < 1e-7, "dx = {:?}", qp.dx);
        assert!((qp.dx[1] - 1.0).abs() < 1e-7, "dx = {:?}", qp.dx);
        // Stationarity of the *unaugmented* QP: P Δ + g + Jᵀλ = 0.
        assert!((-qp.dx[1] + qp.lam[0]).abs() < 1e-6, "lam = {:?}", qp.lam);
    }
}
