//! The reduced KKT matrix of a Newton or QP step,
//! `[[H + D_x, Jᵀ], [J, −D_y]]`, with one symbolic factorisation (faer's
//! sparse LDLᵀ, AMD ordering) per solve, inertia read off the pivots, and
//! iterative refinement against the matrix without its static
//! regularisation. Used by the interior point (`ipm.rs`) and by the SQP's
//! active-set QP (`qp.rs`).

// Index loops over several parallel arrays read best in numerical code.
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::{LdltParams, LdltRegularization};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, supernodal::SupernodalLdltRef, CholeskySymbolicParams, LdltRef,
    SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side, Spec};

use crate::sparse::{assemble, sym_upper_mul_add};

/// The reduced KKT matrix `[[W + Σ + δ_w I, Jᵀ], [J, −D]]` (upper triangle,
/// CSC) with its symbolic factorisation, computed once.
pub(crate) struct Kkt {
    n: usize,
    m: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    val: Vec<f64>,
    /// Slot of each Hessian / Jacobian entry and of each diagonal entry.
    hslot: Vec<usize>,
    /// Row and column of each Hessian entry (to skip fixed variables).
    hrow: Vec<usize>,
    hcol: Vec<usize>,
    jslot: Vec<usize>,
    dslot: Vec<usize>,
    symb: SymbolicCholesky<usize>,
    lval: Vec<f64>,
    mem: MemBuffer,
    work: Vec<f64>,
    res: Vec<f64>,
    corr: Vec<f64>,
    /// The unrefined solution (kept for the fallback) and a zero
    /// regularisation, so that a solve allocates nothing.
    x0: Vec<f64>,
    zero: Vec<f64>,
}

/// Outcome of a numeric factorisation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Fact {
    /// `n` positive and `m` negative pivots.
    Correct,
    Wrong,
    /// An exactly zero or non-finite pivot.
    Singular,
}

impl Kkt {
    pub(crate) fn new(hess: &CscMatrix<f64>, jac: &CscMatrix<f64>) -> Result<Kkt, String> {
        let n = hess.n;
        let m = jac.m;
        let nn = n + m;
        let mut rows: Vec<usize> = (0..nn).collect();
        let mut cols: Vec<usize> = (0..nn).collect();
        let mut hrow = Vec::with_capacity(hess.nzval.len());
        let mut hcol = Vec::with_capacity(hess.nzval.len());
        for j in 0..n {
            for p in hess.colptr[j]..hess.colptr[j + 1] {
                let i = hess.rowval[p];
                rows.push(i.min(j));
                cols.push(i.max(j));
                hrow.push(i);
                hcol.push(j);
            }
        }
        for j in 0..jac.n {
            for p in jac.colptr[j]..jac.colptr[j + 1] {
                rows.push(j);
                cols.push(n + jac.rowval[p]);
            }
        }
        let asm = assemble(nn, nn, &rows, &cols);
        let nh = hess.nzval.len();
        let dslot = asm.slot[..nn].to_vec();
        let hslot = asm.slot[nn..nn + nh].to_vec();
        let jslot = asm.slot[nn + nh..].to_vec();
        let mat = asm.mat;
        let symb = {
            let sym = SymbolicSparseColMatRef::new_checked(nn, nn, &mat.colptr, None, &mat.rowval);
            factorize_symbolic_cholesky(
                sym,
                Side::Upper,
                SymmetricOrdering::Amd,
                CholeskySymbolicParams::default(),
            )
            .map_err(|e| format!("symbolic KKT factorisation: {e:?}"))?
        };
        let params: Spec<LdltParams, f64> = Default::default();
        let req = StackReq::any_of(&[
            symb.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, params),
            symb.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let lval = vec![0.0; symb.len_val()];
        Ok(Kkt {
            n,
            m,
            colptr: mat.colptr,
            rowval: mat.rowval,
            val: mat.nzval,
            hslot,
            hrow,
            hcol,
            jslot,
            dslot,
            symb,
            lval,
            mem: MemBuffer::new(req),
            work: vec![0.0; nn],
            res: vec![0.0; nn],
            corr: vec![0.0; nn],
            x0: vec![0.0; nn],
            zero: vec![0.0; nn],
        })
    }

    /// Stored entries of the matrix (upper triangle).
    pub(crate) fn nnz(&self) -> usize {
        self.val.len()
    }

    pub(crate) fn nnz_l(&self) -> usize {
        self.lval.len()
    }

    /// Fill the values: `hw ⊙ hess` (skipped when `hess` is `None`), `jac`
    /// on active rows, `dx` added to the primal diagonal (fixed variables get
    /// an identity row), `−dy` on the constraint diagonal.
    pub(crate) fn fill(
        &mut self,
        hess: Option<&[f64]>,
        jac: &CscMatrix<f64>,
        fixed: &[bool],
        active: &[bool],
        dx: &[f64],
        dy: &[f64],
    ) {
        self.val.iter_mut().for_each(|v| *v = 0.0);
        if let Some(h) = hess {
            for (p, &v) in h.iter().enumerate() {
                if !fixed[self.hrow[p]] && !fixed[self.hcol[p]] {
                    self.val[self.hslot[p]] += v;
                }
            }
        }
        let mut p = 0;
        for j in 0..jac.n {
            for q in jac.colptr[j]..jac.colptr[j + 1] {
                if !fixed[j] && active[jac.rowval[q]] {
                    self.val[self.jslot[p]] += jac.nzval[q];
                }
                p += 1;
            }
        }
        for j in 0..self.n {
            if fixed[j] {
                self.val[self.dslot[j]] = 1.0;
            } else {
                self.val[self.dslot[j]] += dx[j];
            }
        }
        for i in 0..self.m {
            self.val[self.dslot[self.n + i]] -= dy[i];
        }
    }

    /// Add `d` to the primal diagonal of non-fixed variables (inertia
    /// correction on top of [`Kkt::fill`]).
    pub(crate) fn shift_primal(&mut self, d: f64, fixed: &[bool]) {
        for j in 0..self.n {
            if !fixed[j] {
                self.val[self.dslot[j]] += d;
            }
        }
    }

    pub(crate) fn factor(&mut self) -> Fact {
        let nn = self.n + self.m;
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(nn, nn, &self.colptr, None, &self.rowval),
            &self.val,
        );
        let reg = LdltRegularization::<f64>::default();
        let r = self.symb.factorize_numeric_ldlt(
            &mut self.lval,
            a,
            Side::Upper,
            reg,
            Par::Seq,
            MemStack::new(&mut self.mem),
            Default::default(),
        );
        if r.is_err() {
            return Fact::Singular;
        }
        let (mut pos, mut neg) = (0usize, 0usize);
        let mut bad = false;
        let mut count = |d: f64| {
            if !d.is_finite() || d == 0.0 {
                bad = true;
            } else if d > 0.0 {
                pos += 1;
            } else {
                neg += 1;
            }
        };
        match self.symb.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => {
                let cp = s.col_ptr();
                let ri = s.row_idx();
                for j in 0..nn {
                    let mut found = false;
                    for p in cp[j]..cp[j + 1] {
                        if ri[p] == j {
                            count(self.lval[p]);
                            found = true;
                            break;
                        }
                    }
                    if !found {
                        count(0.0);
                    }
                }
            }
            SymbolicCholeskyRaw::Supernodal(s) => {
                let lr = SupernodalLdltRef::new(s, &self.lval);
                for k in 0..s.n_supernodes() {
                    let sn = lr.supernode(k);
                    let v = sn.val();
                    for c in 0..v.ncols() {
                        count(v[(c, c)]);
                    }
                }
            }
        }
        if bad {
            Fact::Singular
        } else if pos == self.n && neg == self.m {
            Fact::Correct
        } else {
            Fact::Wrong
        }
    }

    pub(crate) fn solve_raw(&mut self, x: &mut [f64]) {
        let nn = self.n + self.m;
        let l = LdltRef::new(&self.symb, &self.lval);
        l.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(x, nn, 1),
            Par::Seq,
            MemStack::new(&mut self.mem),
        );
    }

    /// `out = K₀ x`, `K₀ = K + diag(dc_removed)`: the factorised matrix
    /// with its static regularisation removed.
    fn mul(&self, x: &[f64], dc_removed: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        let nn = self.n + self.m;
        sym_upper_mul_add(&self.colptr, &self.rowval, &self.val, x, out);
        for k in 0..nn {
            out[k] += dc_removed[k] * x[k];
        }
    }

    /// Solve `K₀ x = b` with up to `refine` steps of iterative refinement
    /// and return the relative residual `‖b − K₀x‖∞ / (1 + ‖b‖∞)`. When
    /// refinement does not get below 1e-8 (`K₀` nearly singular), the
    /// solution of the regularised `K` is kept instead (as IPOPT does with
    /// its `δ_c`), refined `fallback_refine` times against `K`, and its
    /// residual against `K` is returned.
    pub(crate) fn solve(
        &mut self,
        b: &[f64],
        x: &mut [f64],
        dc_removed: &[f64],
        refine: usize,
        fallback_refine: usize,
    ) -> f64 {
        x.copy_from_slice(b);
        self.solve_raw(x);
        if dc_removed.iter().all(|&v| v == 0.0) {
            return self.refine(b, x, dc_removed, refine);
        }
        self.x0.copy_from_slice(x);
        let rel = self.refine(b, x, dc_removed, refine);
        if rel <= 1e-8 {
            return rel;
        }
        x.copy_from_slice(&self.x0);
        let zero = std::mem::take(&mut self.zero);
        let rel = self.refine(b, x, &zero, fallback_refine);
        self.zero = zero;
        rel
    }

    fn refine(&mut self, b: &[f64], x: &mut [f64], dc_removed: &[f64], refine: usize) -> f64 {
        let bn = b.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let mut res = std::mem::take(&mut self.res);
        let mut corr = std::mem::take(&mut self.corr);
        let mut work = std::mem::take(&mut self.work);
        let mut rel = f64::INFINITY;
        for it in 0..=refine {
            self.mul(x, dc_removed, &mut work);
            let mut rn: f64 = 0.0;
            for k in 0..b.len() {
                res[k] = b[k] - work[k];
                rn = rn.max(res[k].abs());
            }
            let r = rn / (1.0 + bn);
            if !r.is_finite() {
                rel = f64::INFINITY;
                break;
            }
            if r >= rel && it > 0 {
                // Refinement stalls (or diverges): undo the last correction.
                for k in 0..b.len() {
                    x[k] -= corr[k];
                }
                break;
            }
            rel = r;
            if r <= 1e-14 || it == refine {
                break;
            }
            corr.copy_from_slice(&res);
            self.solve_raw(&mut corr);
            for k in 0..b.len() {
                x[k] += corr[k];
            }
        }
        self.res = res;
        self.corr = corr;
        self.work = work;
        rel
    }
}
