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

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::sparse::assemble;

/// Classification of constraint rows and variables into QP rows.
pub(crate) struct QpRows {
    pub n: usize,
    pub m: usize,
    eq: Vec<usize>,
    fixed: Vec<usize>,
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
    b: Vec<f64>,
    nslack: usize,
    /// Primal step (length `n`).
    pub dx: Vec<f64>,
    /// Multipliers of the general constraints (length `m`).
    pub lam: Vec<f64>,
    /// Multipliers of the variable bounds (length `n`).
    pub mu: Vec<f64>,
    /// Sum of the elastic slacks (0 for the plain QP).
    pub slack_sum: f64,
    /// Total clarabel solve time in seconds.
    pub time: f64,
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
}

fn settings() -> DefaultSettings<f64> {
    let mut s = DefaultSettingsBuilder::<f64>::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(200)
        .build()
        .unwrap_or_default();
    s.presolve_enable = false;
    if std::env::var("TGX_QP_NOREFINE").is_ok() {
        s.iterative_refinement_enable = false;
    }
    if std::env::var("TGX_QP_NOEQUIL").is_ok() {
        s.equilibrate_enable = false;
    }
    s.verbose = false;
    s.direct_solve_method = std::env::var("TGX_QP_LDL").unwrap_or_else(|_| "qdldl".into());
    s
}

impl Qp {
    pub fn new(rows: &QpRows, d: &QpData, elastic: bool) -> Result<Qp, String> {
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
        // P padded with empty columns for the slacks.
        let mut pcolptr = d.p.colptr.clone();
        let last = *pcolptr.last().unwrap_or(&0);
        pcolptr.extend(std::iter::repeat_n(last, nslack));
        let pmat = CscMatrix::new(ntot, ntot, pcolptr, d.p.rowval.clone(), d.p.nzval.clone());
        let mut cones = Vec::new();
        if rows.nzero() > 0 {
            cones.push(SupportedConeT::ZeroConeT(rows.nzero()));
        }
        if mrows > rows.nzero() {
            cones.push(SupportedConeT::NonnegativeConeT(mrows - rows.nzero()));
        }
        let mut qp = Qp {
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
            q: vec![0.0; ntot],
            b: vec![0.0; mrows],
            nslack,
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
            for (qi, g) in self.q[..n].iter_mut().zip(d.grad) {
                *qi = d.obj * g;
            }
            for qi in self.q[n..].iter_mut() {
                *qi = d.rho;
            }
            self.solver
                .update_P(&d.p.nzval)
                .map_err(|e| format!("clarabel update_P: {e}"))?;
            self.solver
                .update_A(&self.anz)
                .map_err(|e| format!("clarabel update_A: {e}"))?;
            self.solver
                .update_q(&self.q)
                .map_err(|e| format!("clarabel update_q: {e}"))?;
        }
        self.fill_b(d);
        self.solver
            .update_b(&self.b)
            .map_err(|e| format!("clarabel update_b: {e}"))?;
        self.solver.solve();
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
        let _ = self.nslack;
        self.time += sol.solve_time;
        Ok(QpOut {
            status: sol.status,
            iters: sol.iterations as usize,
        })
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
