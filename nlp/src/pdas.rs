//! Warm-started primal-dual active-set QP for the SQP's subproblems
//! (Hintermüller, Ito & Kunisch, "The primal-dual active set strategy as a
//! semismooth Newton method", SIAM J. Optim. 13(3), 2003).
//!
//! For `min ½ΔᵀPΔ + qᵀΔ  s.t.  lo ≤ c + JΔ ≤ hi,  lo_z ≤ z + Δ ≤ hi_z`,
//! every inequality row and every bounded variable is `Free`, `Lower` or
//! `Upper`. One iteration solves the equality-constrained QP of the current
//! set (active rows held at their bound, active variables fixed at theirs,
//! free rows with zero multiplier) with one sparse LDLᵀ of the reduced KKT
//! matrix ([`Kkt`]), then moves each row to `Upper` when
//! `λ + κ(a − hi) > 0`, to `Lower` when `λ + κ(a − lo) < 0` and to `Free`
//! otherwise (`a` its value, `λ` its multiplier). A set that does not change
//! is a KKT point of the QP; the factor's inertia shows the QP is strictly
//! convex on that face.
//!
//! A solve whose held rows cannot all hold (more held rows than the free
//! variables can satisfy: bang-bang controls with state bounds) goes back
//! to the last consistent set with half of its changes, most violated
//! first. A factor of the wrong inertia or an inaccurate solve is followed
//! (the rule may still move the right way) but never accepted as converged.
//!
//! Between SQP iterations the active set settles, so started from the last
//! QP's set one or two factorisations solve a subproblem that costs an
//! interior-point QP 20–60. It is not globally convergent, and degenerate
//! QPs defeat it: a set that does not settle within [`PDAS_MAX_ITER`] or
//! whose changes stop shrinking (cycling), or an over-determined set with
//! no consistent one to go back to, gives
//! `None`, and the caller solves the QP with clarabel instead (whose
//! multipliers then seed the next set).
//!
//! Measured on the validation set (trapezoidal; QPs solved here / handed
//! to clarabel): steering 6/0, brachistochrone 6/1, catalyst 21/12, glider
//! 22–27 of 71 (SQP iterations 172 → 36: the exact QP solutions end its
//! stalling), robot 7/18, Goddard 0/11 (singular arc: the first set is
//! already over-determined), Bryson–Denham 0/3 (state-constrained arc).

// Index loops over several parallel arrays read best in numerical code.
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;

use crate::kkt::{Fact, Kkt};
use crate::qp::{QpData, QpRows};
use crate::sparse::{a_mul_add, at_mul_add, sym_upper_mul_add};

/// Set changes per QP before the caller falls back to clarabel.
const PDAS_MAX_ITER: usize = 6;
/// `κ` of the update rule (scaled variables and rows). Large, so a free row
/// is held once it is violated and a held one released once its
/// multiplier has the wrong sign. Validation set (SQP iterations solved
/// without clarabel): κ = 0.01/1: brachistochrone 0 of 7, glider 7/11 of
/// 71; κ = 100: 6 of 7, 25 of 71; κ = 1e4 and 1e6: 6 of 7, 26 of 71
/// (and faster: 1.4 → 1.0 s on glider).
const KAPPA: f64 = 1e4;
/// Primal violation of a free row and wrong-signed multiplier of an active
/// one accepted as converged (scaled units): degenerate rows (zero
/// multiplier at the bound) may otherwise flip between the sets.
const PDAS_TOL: f64 = 1e-10;
/// Static regularisation of the constraint block, removed by iterative
/// refinement: a set whose held rows are inconsistent leaves a residual
/// and is rejected.
const DC: f64 = 1e-10;
/// Proximal term on the free variables (kept: it makes a face with zero
/// curvature, such as a control on a singular arc, strictly convex).
const DW: f64 = 1e-8;
/// Iterative refinement steps per solve.
const REFINE: usize = 6;
/// Largest relative residual of a KKT solve accepted.
const SOLVE_TOL: f64 = 1e-8;

/// Why a solve was handed on (counted in [`Pdas::fails`]).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Fail {
    /// The face is not strictly convex (or the factor is singular).
    Inertia,
    /// The KKT solve's residual stayed above [`SOLVE_TOL`].
    Inaccurate,
    /// The held rows cannot all hold (an over-determined set).
    Inconsistent,
    /// The set still changed after [`PDAS_MAX_ITER`] iterations, or its
    /// changes stopped shrinking.
    Unsettled,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Act {
    Free,
    Lower,
    Upper,
}

/// The rule of the module doc for multiplier `mult`, value `a`, bounds.
/// Within [`PDAS_TOL`] a row stays free: a degenerate row (at its bound
/// with a zero multiplier) held with others that already fix its value
/// would make the KKT matrix singular.
fn classify(mult: f64, a: f64, lo: f64, hi: f64) -> Act {
    if hi.is_finite() && mult + KAPPA * (a - hi) > PDAS_TOL {
        Act::Upper
    } else if lo.is_finite() && mult + KAPPA * (a - lo) < -PDAS_TOL {
        Act::Lower
    } else {
        Act::Free
    }
}

/// An interior-point solution holds weakly active rows (at the bound, with
/// a multiplier near zero) with multipliers of its gap's order, which
/// would make held sets singular: only rows whose multiplier is clearly
/// nonzero start held.
const SEED_MULT: f64 = 1e-6;

fn seed_state(mult: f64) -> Act {
    if mult > SEED_MULT {
        Act::Upper
    } else if mult < -SEED_MULT {
        Act::Lower
    } else {
        Act::Free
    }
}

/// KKT violation of one row or variable in set `s` (value `a`,
/// multiplier `mult`): infeasibility when free, a wrong sign when active.
fn violation(s: Act, mult: f64, a: f64, lo: f64, hi: f64) -> f64 {
    match s {
        Act::Free => (a - hi).max(lo - a).max(0.0),
        Act::Upper => (-mult).max(0.0),
        Act::Lower => mult.max(0.0),
    }
}

pub(crate) struct Pdas {
    n: usize,
    m: usize,
    kkt: Kkt,
    /// Equality rows and fixed variables (always held).
    eq: Vec<bool>,
    fix: Vec<bool>,
    /// Variables an equality row of one entry pins (boundary conditions):
    /// their bounds are never held, which would repeat that row.
    pinned: Vec<bool>,
    row: Vec<Act>,
    var: Vec<Act>,
    /// Whether `row`/`var` hold a set to start from.
    pub warm: bool,
    /// Solves handed on, by [`Fail`].
    pub fails: [usize; 4],
    /// The factor in `kkt` is that of the current set and matrix values.
    factored: bool,
    /// That factor has the inertia of a strictly convex face.
    convex: bool,
    fixed: Vec<bool>,
    active: Vec<bool>,
    dxd: Vec<f64>,
    dyd: Vec<f64>,
    dcr: Vec<f64>,
    rhs: Vec<f64>,
    sol: Vec<f64>,
    w: Vec<f64>,
    t: Vec<f64>,
    jd: Vec<f64>,
    pub dx: Vec<f64>,
    pub lam: Vec<f64>,
    pub mu: Vec<f64>,
}

/// `y += P x` for an upper-triangular symmetric CSC `P`.
fn sym_mul_add(p: &CscMatrix<f64>, x: &[f64], y: &mut [f64]) {
    sym_upper_mul_add(&p.colptr, &p.rowval, &p.nzval, x, y);
}

impl Pdas {
    /// `p`: the pattern of the QP's `P` (upper triangle) as it will be
    /// passed to [`Pdas::solve`].
    pub fn new(p: &CscMatrix<f64>, jac: &CscMatrix<f64>, rows: &QpRows) -> Result<Pdas, String> {
        let (n, m) = (rows.n, rows.m);
        let kkt = Kkt::new(p, jac)?;
        let mut eq = vec![false; m];
        for &i in &rows.eq {
            eq[i] = true;
        }
        let mut fix = vec![false; n];
        for &j in &rows.fixed {
            fix[j] = true;
        }
        let mut count = vec![0usize; m];
        let mut col_of = vec![0usize; m];
        for j in 0..jac.n {
            for k in jac.colptr[j]..jac.colptr[j + 1] {
                count[jac.rowval[k]] += 1;
                col_of[jac.rowval[k]] = j;
            }
        }
        let mut pinned = vec![false; n];
        for &i in &rows.eq {
            if count[i] == 1 {
                pinned[col_of[i]] = true;
            }
        }
        Ok(Pdas {
            n,
            m,
            kkt,
            eq,
            fix,
            pinned,
            row: vec![Act::Free; m],
            var: vec![Act::Free; n],
            warm: false,
            fails: [0; 4],
            factored: false,
            convex: false,
            fixed: vec![false; n],
            active: vec![false; m],
            dxd: vec![0.0; n],
            dyd: vec![0.0; m],
            dcr: vec![0.0; n + m],
            rhs: vec![0.0; n + m],
            sol: vec![0.0; n + m],
            w: vec![0.0; n],
            t: vec![0.0; n],
            jd: vec![0.0; m],
            dx: vec![0.0; n],
            lam: vec![0.0; m],
            mu: vec![0.0; n],
        })
    }

    /// The matrix values changed: the next solve refactors.
    pub fn invalidate(&mut self) {
        self.factored = false;
    }

    /// Seed the set from the multipliers of a QP solution.
    pub fn seed(&mut self, lam: &[f64], mu: &[f64]) {
        for i in 0..self.m {
            self.row[i] = if self.eq[i] {
                Act::Free
            } else {
                seed_state(lam[i])
            };
        }
        for j in 0..self.n {
            self.var[j] = if self.pinned[j] {
                Act::Free
            } else {
                seed_state(mu[j])
            };
        }
        self.warm = true;
        self.factored = false;
    }

    /// Solve the QP with `P = p`, linear term `q` and the rest of `d` from
    /// the current set. `Some(set iterations)` when it converged (results
    /// in `dx`, `lam`, `mu`); `None` leaves the set as it was.
    pub fn solve(&mut self, p: &CscMatrix<f64>, q: &[f64], d: &QpData) -> Option<usize> {
        let (n, m) = (self.n, self.m);
        let row0 = self.row.clone();
        let var0 = self.var.clone();
        // The last consistent set with its rule changes (most violated
        // first), and how many of them the current set applies.
        type Changes = Vec<(usize, Act, f64)>;
        let mut last_ok: Option<(Vec<Act>, Vec<Act>, Changes)> = None;
        let mut applied = 0usize;
        let mut last_changes = usize::MAX;
        for it in 0..PDAS_MAX_ITER {
            if !self.factored {
                for j in 0..n {
                    self.fixed[j] = self.fix[j] || self.var[j] != Act::Free;
                    self.dxd[j] = if self.fixed[j] { 0.0 } else { DW };
                }
                for i in 0..m {
                    self.active[i] = self.eq[i] || self.row[i] != Act::Free;
                    self.dyd[i] = if self.active[i] { DC } else { 1.0 };
                    self.dcr[n + i] = if self.active[i] { DC } else { 0.0 };
                }
                self.kkt.fill(
                    Some(&p.nzval),
                    d.jac,
                    &self.fixed,
                    &self.active,
                    &self.dxd,
                    &self.dyd,
                );
                let f = self.kkt.factor();
                if f == Fact::Singular {
                    return self.give_up(row0, var0, Fail::Inertia);
                }
                // A wrong inertia (or, below, an inaccurate solve or an
                // inconsistent set) may still point the rule the right way;
                // only a converged set must be free of all three.
                self.convex = f == Fact::Correct;
                self.factored = true;
            }
            // Right-hand side: the held variables' values moved across.
            for j in 0..n {
                self.w[j] = if !self.fixed[j] {
                    0.0
                } else if self.fix[j] {
                    d.var_lo[j] - d.z[j]
                } else if self.var[j] == Act::Upper {
                    d.var_hi[j] - d.z[j]
                } else {
                    d.var_lo[j] - d.z[j]
                };
            }
            self.t.iter_mut().for_each(|v| *v = 0.0);
            sym_mul_add(p, &self.w, &mut self.t);
            self.jd.iter_mut().for_each(|v| *v = 0.0);
            a_mul_add(d.jac, &self.w, &mut self.jd);
            for j in 0..n {
                self.rhs[j] = if self.fixed[j] {
                    self.w[j]
                } else {
                    -q[j] - self.t[j]
                };
            }
            for i in 0..m {
                self.rhs[n + i] = if self.active[i] {
                    self.held_value(i, d) - d.c[i] - self.jd[i]
                } else {
                    0.0
                };
            }
            let rel = self
                .kkt
                .solve(&self.rhs, &mut self.sol, &self.dcr, REFINE, REFINE);
            if !rel.is_finite() {
                return self.give_up(row0, var0, Fail::Inaccurate);
            }
            let accurate = rel <= SOLVE_TOL;
            for j in 0..n {
                self.dx[j] = if self.fixed[j] {
                    self.w[j]
                } else {
                    self.sol[j]
                };
            }
            for i in 0..m {
                self.lam[i] = if self.active[i] { self.sol[n + i] } else { 0.0 };
            }
            // Bound multipliers: μ = −(PΔ + q + Jᵀλ) on held variables.
            self.t.iter_mut().for_each(|v| *v = 0.0);
            sym_mul_add(p, &self.dx, &mut self.t);
            at_mul_add(d.jac, &self.lam, &mut self.t);
            for j in 0..n {
                self.mu[j] = if self.fixed[j] {
                    -(self.t[j] + q[j])
                } else {
                    0.0
                };
            }
            // Converged when the set is consistent and the rule keeps it (or
            // its violation is within the tolerance).
            self.jd.copy_from_slice(d.c);
            a_mul_add(d.jac, &self.dx, &mut self.jd);
            let mut consistent = true;
            for i in 0..m {
                if self.active[i] {
                    // Held rows must hold; over-determined sets leave
                    // `δ_c λ` here.
                    let target = self.held_value(i, d);
                    consistent &= (self.jd[i] - target).abs() <= PDAS_TOL * (1.0 + target.abs());
                }
            }
            if !consistent {
                // Back to the last consistent set with half of its changes
                // (the most violated first): the rule had held more rows
                // than the free variables can satisfy.
                let Some((row_ok, var_ok, changes)) = &last_ok else {
                    return self.give_up(row0, var0, Fail::Inconsistent);
                };
                if applied <= 1 {
                    return self.give_up(row0, var0, Fail::Inconsistent);
                }
                applied /= 2;
                self.row.copy_from_slice(row_ok);
                self.var.copy_from_slice(var_ok);
                for &(k, s, _) in &changes[..applied] {
                    self.set(k, s);
                }
                self.factored = false;
                continue;
            }
            let mut viol: f64 = 0.0;
            let mut changes: Vec<(usize, Act, f64)> = Vec::new();
            for i in 0..m {
                if !self.eq[i] {
                    let (a, l) = (self.jd[i], self.lam[i]);
                    let (lo, hi) = (d.con_lo[i], d.con_hi[i]);
                    let v = violation(self.row[i], l, a, lo, hi);
                    viol = viol.max(v);
                    let s = classify(l, a, lo, hi);
                    if s != self.row[i] {
                        changes.push((i, s, v));
                    }
                }
            }
            for j in 0..n {
                if !self.fix[j] && !self.pinned[j] {
                    let (a, u) = (d.z[j] + self.dx[j], self.mu[j]);
                    let (lo, hi) = (d.var_lo[j], d.var_hi[j]);
                    let v = violation(self.var[j], u, a, lo, hi);
                    viol = viol.max(v);
                    let s = classify(u, a, lo, hi);
                    if s != self.var[j] {
                        changes.push((m + j, s, v));
                    }
                }
            }
            if self.convex && accurate && (changes.is_empty() || viol <= PDAS_TOL) {
                return Some(it + 1);
            }
            if changes.is_empty() {
                let why = if self.convex {
                    Fail::Inaccurate
                } else {
                    Fail::Inertia
                };
                return self.give_up(row0, var0, why);
            }
            if it >= 2 && changes.len() >= last_changes {
                // Not shrinking: cycling between sets, as on state-
                // constrained arcs; later iterations rarely settle.
                return self.give_up(row0, var0, Fail::Unsettled);
            }
            last_changes = changes.len();
            changes.sort_by(|a, b| b.2.total_cmp(&a.2));
            applied = changes.len();
            let snapshot = (self.row.clone(), self.var.clone(), changes);
            for &(k, s, _) in &snapshot.2 {
                self.set(k, s);
            }
            last_ok = Some(snapshot);
            self.factored = false;
        }
        self.give_up(row0, var0, Fail::Unsettled)
    }

    /// The bound a held row `i` is held at (its value for equalities).
    fn held_value(&self, i: usize, d: &QpData) -> f64 {
        if self.eq[i] || self.row[i] == Act::Lower {
            d.con_lo[i]
        } else {
            d.con_hi[i]
        }
    }

    /// Put row `k < m` or variable `k − m` in set `s`.
    fn set(&mut self, k: usize, s: Act) {
        if k < self.m {
            self.row[k] = s;
        } else {
            self.var[k - self.m] = s;
        }
    }

    fn give_up(&mut self, row0: Vec<Act>, var0: Vec<Act>, why: Fail) -> Option<usize> {
        self.fails[why as usize] += 1;
        self.row = row0;
        self.var = var0;
        self.factored = false;
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qp::Qp;
    use clarabel::solver::SolverStatus;

    /// A small strictly convex QP with equality, two-sided and one-sided
    /// rows and bounds, from a deterministic pseudo-random generator.
    struct Case {
        p: CscMatrix<f64>,
        jac: CscMatrix<f64>,
        grad: Vec<f64>,
        c: Vec<f64>,
        z: Vec<f64>,
        clo: Vec<f64>,
        chi: Vec<f64>,
        vlo: Vec<f64>,
        vhi: Vec<f64>,
    }

    fn case(seed: u64, n: usize, m: usize) -> Case {
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut rnd = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
        };
        // P = tridiagonal, diagonally dominant (upper triangle).
        let (mut colptr, mut rowval, mut nzval) = (vec![0], vec![], vec![]);
        for j in 0..n {
            if j > 0 {
                rowval.push(j - 1);
                nzval.push(0.3 * rnd());
            }
            rowval.push(j);
            nzval.push(1.0 + 0.5 * rnd().abs());
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(n, n, colptr, rowval, nzval);
        // Each row touches three consecutive variables.
        let mut trip: Vec<(usize, usize, f64)> = Vec::new();
        for i in 0..m {
            for k in 0..3 {
                trip.push((i, (i + k) % n, rnd()));
            }
        }
        trip.sort_by_key(|&(i, j, _)| (j, i));
        let (mut colptr, mut rowval, mut nzval) = (vec![0usize; n + 1], vec![], vec![]);
        for &(i, j, v) in &trip {
            colptr[j + 1] += 1;
            rowval.push(i);
            nzval.push(v);
        }
        for j in 0..n {
            colptr[j + 1] += colptr[j];
        }
        let jac = CscMatrix::new(m, n, colptr, rowval, nzval);
        let inf = f64::INFINITY;
        let grad: Vec<f64> = (0..n).map(|_| 3.0 * rnd()).collect();
        let z: Vec<f64> = (0..n).map(|_| 0.2 * rnd()).collect();
        // Feasible by construction: `Δ₀` inside the box meets every row.
        let d0: Vec<f64> = (0..n)
            .map(|j| if j % 5 == 4 { 0.0 } else { 0.2 * rnd() })
            .collect();
        let mut c = vec![0.0; m];
        a_mul_add(&jac, &d0, &mut c);
        for (i, ci) in c.iter_mut().enumerate() {
            let target = if i % 4 == 1 { -0.05 } else { 0.0 };
            *ci = target - *ci;
        }
        let (mut clo, mut chi) = (vec![0.0; m], vec![0.0; m]);
        for i in 0..m {
            match i % 4 {
                0 => (clo[i], chi[i]) = (0.0, 0.0),
                1 => (clo[i], chi[i]) = (-0.3, 0.2),
                2 => (clo[i], chi[i]) = (-inf, 0.1),
                _ => (clo[i], chi[i]) = (-0.1, inf),
            }
        }
        let vlo: Vec<f64> = (0..n)
            .map(|j| if j % 5 == 4 { z[j] } else { -0.5 })
            .collect();
        let vhi: Vec<f64> = (0..n)
            .map(|j| if j % 5 == 4 { z[j] } else { 0.4 })
            .collect();
        Case {
            p,
            jac,
            grad,
            c,
            z,
            clo,
            chi,
            vlo,
            vhi,
        }
    }

    fn data(k: &Case) -> QpData<'_> {
        QpData {
            p: &k.p,
            jac: &k.jac,
            grad: &k.grad,
            c: &k.c,
            z: &k.z,
            con_lo: &k.clo,
            con_hi: &k.chi,
            var_lo: &k.vlo,
            var_hi: &k.vhi,
            obj: 1.0,
            rho: 0.0,
            al_rho: 0.0,
        }
    }

    fn objective(k: &Case, dx: &[f64]) -> f64 {
        let g: f64 = k.grad.iter().zip(dx).map(|(g, x)| g * x).sum();
        0.5 * crate::sparse::quad_upper(&k.p, dx) + g
    }

    /// The active-set solution satisfies the QP's KKT conditions (to the
    /// proximal term's `δ_w |Δ|`) and matches clarabel's objective; the
    /// step agrees with clarabel's to its interior-point accuracy.
    fn assert_same(pd: &Pdas, qp: &Qp, k: &Case, what: &str) {
        let (n, m) = (pd.n, pd.m);
        let mut r = k.grad.clone();
        sym_mul_add(&k.p, &pd.dx, &mut r);
        at_mul_add(&k.jac, &pd.lam, &mut r);
        let mut a = k.c.clone();
        a_mul_add(&k.jac, &pd.dx, &mut a);
        for j in 0..n {
            let x = k.z[j] + pd.dx[j];
            assert!((r[j] + pd.mu[j]).abs() < 1e-7, "{what}: stationarity {j}");
            assert!(
                x >= k.vlo[j] - 1e-9 && x <= k.vhi[j] + 1e-9,
                "{what}: bound {j}"
            );
            if k.vlo[j] < k.vhi[j] {
                let ok = (pd.mu[j] == 0.0)
                    || (pd.mu[j] > 0.0 && (x - k.vhi[j]).abs() < 1e-9)
                    || (pd.mu[j] < 0.0 && (x - k.vlo[j]).abs() < 1e-9);
                assert!(ok, "{what}: complementarity of bound {j}");
            }
            assert!((pd.dx[j] - qp.dx[j]).abs() < 1e-4, "{what}: dx[{j}]");
        }
        for i in 0..m {
            assert!(
                a[i] >= k.clo[i] - 1e-9 && a[i] <= k.chi[i] + 1e-9,
                "{what}: row {i}"
            );
            if k.clo[i] < k.chi[i] {
                let ok = (pd.lam[i] == 0.0)
                    || (pd.lam[i] > 0.0 && (a[i] - k.chi[i]).abs() < 1e-9)
                    || (pd.lam[i] < 0.0 && (a[i] - k.clo[i]).abs() < 1e-9);
                assert!(ok, "{what}: complementarity of row {i}");
            }
        }
        let (fp, fc) = (objective(k, &pd.dx), objective(k, &qp.dx));
        assert!(
            (fp - fc).abs() <= 1e-7 * (1.0 + fc.abs()),
            "{what}: objective {fp} vs {fc}"
        );
    }

    /// Seeded from clarabel's solution the active-set solver confirms it in
    /// one or two iterations; seeded from it on a perturbed QP (the SQP's use) it
    /// reaches clarabel's solution of that QP, step and multipliers.
    #[test]
    fn warm_started_sets_reach_clarabels_solution() {
        let (n, m) = (30, 12);
        let (mut confirmed, mut moved, mut changed_sets) = (0, 0, 0);
        for seed in 0..20 {
            let mut k = case(seed, n, m);
            let rows = QpRows::new(&k.clo, &k.chi, &k.vlo, &k.vhi);
            let (lam0, mu0, set0) = {
                let d = data(&k);
                let mut qp = Qp::new(&rows, &d, false, false).expect("setup");
                if !matches!(
                    qp.solve(&d, false).expect("clarabel").status,
                    SolverStatus::Solved
                ) {
                    continue; // an infeasible draw
                }
                let mut pd = Pdas::new(&k.p, &k.jac, &rows).expect("pdas setup");
                pd.seed(&qp.lam, &qp.mu);
                let it = pd.solve(&k.p, &k.grad, &d).expect("seeded solve");
                // One iteration, or two when a weakly active row (multiplier
                // below the seed threshold) has to be picked up.
                assert!(it <= 2, "seed {seed}: {it} iterations");
                assert_same(&pd, &qp, &k, &format!("seed {seed}"));
                confirmed += 1;
                (
                    qp.lam.clone(),
                    qp.mu.clone(),
                    (pd.row.clone(), pd.var.clone()),
                )
            };
            // The next QP: gradient and constraint values moved by ~10%.
            for (t, g) in k.grad.iter_mut().enumerate() {
                *g *= 1.0 + 0.1 * ((t * 7 % 5) as f64 - 2.0) / 2.0;
            }
            for (t, c) in k.c.iter_mut().enumerate() {
                *c += 0.02 * ((t * 3 % 5) as f64 - 2.0);
            }
            let d = data(&k);
            let mut qp = Qp::new(&rows, &d, false, false).expect("setup");
            if !matches!(
                qp.solve(&d, false).expect("clarabel").status,
                SolverStatus::Solved
            ) {
                continue;
            }
            let mut pd = Pdas::new(&k.p, &k.jac, &rows).expect("pdas setup");
            pd.seed(&lam0, &mu0);
            if pd.solve(&k.p, &k.grad, &d).is_some() {
                assert_same(&pd, &qp, &k, &format!("perturbed seed {seed}"));
                moved += 1;
                changed_sets += usize::from((pd.row.clone(), pd.var.clone()) != set0);
            }
        }
        assert!(confirmed >= 15, "{confirmed} of 20 draws feasible");
        assert!(
            moved >= confirmed / 2,
            "perturbed: {moved} of {confirmed} converged"
        );
        assert!(changed_sets >= 1, "no perturbation changed the set");
    }

    /// Through `Qp::solve`: a sequence of QPs whose Jacobian values,
    /// gradient and constraint values change, solved by the active-set
    /// solver where it converges and by clarabel where it hands on (whose
    /// matrices are then brought up to date), matches a fresh clarabel
    /// solve of each QP.
    #[test]
    fn qp_sequence_matches_fresh_clarabel() {
        let (mut active, mut handed) = (0, 0);
        for seed in 0..12 {
            let mut k = case(seed, 30, 12);
            let rows = QpRows::new(&k.clo, &k.chi, &k.vlo, &k.vhi);
            let mut qp = Qp::new(&rows, &data(&k), false, false).expect("setup");
            for step in 0..6 {
                if step > 0 {
                    // Jacobian values ±2 %, gradient and constraint values
                    // moved by up to 30 % and 0.05.
                    for (t, v) in k.jac.nzval.iter_mut().enumerate() {
                        *v *= 1.0 + 0.02 * (((t + step) * 7 % 5) as f64 - 2.0) / 2.0;
                    }
                    for (t, g) in k.grad.iter_mut().enumerate() {
                        *g *= 1.0 + 0.3 * (((t * 3 + step) % 5) as f64 - 2.0) / 2.0;
                    }
                    for (t, c) in k.c.iter_mut().enumerate() {
                        *c += 0.05 * (((t + 2 * step) % 5) as f64 - 2.0) / 2.0;
                    }
                }
                let d = data(&k);
                let mut fresh = Qp::new(&rows, &d, false, false).expect("setup");
                let want = fresh.solve(&d, false).expect("fresh clarabel");
                let (a0, h0) = (qp.active_solves, qp.fallbacks);
                let got = qp.solve(&d, false).expect("sequence");
                let solved = |s: SolverStatus| matches!(s, SolverStatus::Solved);
                assert_eq!(
                    solved(got.status),
                    solved(want.status),
                    "seed {seed} step {step}"
                );
                if !solved(want.status) {
                    continue;
                }
                active += qp.active_solves - a0;
                handed += qp.fallbacks - h0;
                let (f, g) = (objective(&k, &qp.dx), objective(&k, &fresh.dx));
                assert!(
                    (f - g).abs() <= 1e-7 * (1.0 + g.abs()),
                    "seed {seed} step {step}: objective {f} vs {g}"
                );
            }
        }
        assert!(active >= 10, "active-set solves: {active}");
        assert!(handed >= 1, "hand-offs to clarabel: {handed}");
    }
}
