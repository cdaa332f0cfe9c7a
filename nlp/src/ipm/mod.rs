//! Primal-dual interior-point NLP solver in the form of IPOPT (Wächter &
//! Biegler, "On the implementation of an interior-point filter line-search
//! algorithm for large-scale nonlinear programming", Math. Prog. 2006).
//!
//! Over the same scaled [`Nlp`] as the SQP:
//!
//! * equality rows `c_E(z) = b` stay equalities; inequality rows get slacks,
//!   `c_I(z) − s = 0`, `lo ≤ s ≤ hi`; the bounds of variables and slacks carry
//!   a logarithmic barrier (with IPOPT's `κ_d` damping of single bounds);
//!   fixed variables are pinned (their rows of the KKT matrix are identity).
//! * One sparse symmetric-indefinite factorisation per step (faer's sparse
//!   LDLᵀ, AMD ordering and symbolic analysis once per solve) of the reduced
//!   KKT matrix `[[W + Σ_x + δ_w I, Jᵀ], [J, −D]]` with `D = δ_c` on equality
//!   rows and `Σ_s⁻¹ + δ_c` on inequality rows. The inertia is read off the
//!   pivots `D` of the factor (Sylvester); a wrong inertia increases `δ_w` as
//!   in IPOPT §3.1. `δ_c` is a small static regularisation removed again by
//!   iterative refinement against the unregularised matrix.
//! * Monotone (Fiacco–McCormick) barrier update with IPOPT's constants,
//!   fraction-to-the-boundary `τ = max(0.99, 1 − μ)`, filter line search on
//!   `(θ, φ_μ)` with second-order corrections, bound multipliers from the
//!   primal-dual formula with the `κ_Σ` safeguard.
//! * Feasibility restoration: the same barrier machinery on the
//!   least-squares problem `min ½‖c̃(z, s)‖² + ζ/2 ‖z − z_R‖²` (Gauss–Newton,
//!   which is the reduced KKT matrix with `D = 1` and no Hessian). A
//!   stationary point of it with a nonzero violation ends
//!   `LocallyInfeasible`.
//!
//! The solve is the outer loop of [`solve`] over the steps of an [`Ipm`]
//! state: the convergence test and barrier update (here), the Newton step
//! with inertia correction ([`newton`]), the filter line search with
//! second-order corrections ([`linesearch`]) and the restoration phase
//! ([`restoration`]); the barrier problem's pieces are in [`barrier`].

// Index loops over several parallel arrays read best in numerical code.
#![allow(clippy::needless_range_loop)]

mod barrier;
mod linesearch;
mod newton;
mod restoration;

use std::time::Instant;

use crate::kkt::Kkt;
use crate::nlp::Nlp;
use crate::solver::{
    build_solution, residuals, unscale, Bounds, Filter, FilterParams, Stopping, Work,
};
use crate::transcribe::{initial_point, layout};
use crate::{Residuals, Solution, SolveError, SolveOptions, Status};

use barrier::{bound_mult, norm1, opt_error, push_interior, resid, BoundSteps, Iterate, Sets};

/// A bound at or beyond this magnitude is infinite (IPOPT's 1e19).
const BIG: f64 = 1e19;
// Barrier and line-search constants of IPOPT (the filter's are
// `FilterParams::IPOPT`).
const MU_INIT: f64 = 0.1;
const KAPPA_EPS: f64 = 10.0;
const KAPPA_MU: f64 = 0.2;
const THETA_MU: f64 = 1.5;
const TAU_MIN: f64 = 0.99;
const KAPPA_SIGMA: f64 = 1e10;
const KAPPA_D: f64 = 1e-5;
const BOUND_PUSH: f64 = 1e-2;
const BOUND_FRAC: f64 = 1e-2;
const S_MAX: f64 = 100.0;
const GAMMA_ALPHA: f64 = 0.05;
const MAX_SOC: usize = 4;
const KAPPA_SOC: f64 = 0.99;
// Inertia correction (IPOPT §3.1).
const DW_MIN: f64 = 1e-20;
const DW_0: f64 = 1e-4;
const DW_MAX: f64 = 1e40;
const KW_MINUS: f64 = 1.0 / 3.0;
const KW_PLUS: f64 = 8.0;
const KW_PLUS_BAR: f64 = 100.0;
/// Static regularisation of the constraint block and of the primal
/// diagonal (removed again by iterative refinement): with no pivoting, a
/// variable that enters only linearly would otherwise give an exactly zero
/// pivot whenever the ordering eliminates it first.
const DC_STATIC: f64 = 1e-9;
const DW_STATIC: f64 = 1e-10;
/// Barrier parameter of restoration relative to the violation at entry,
/// `μ_R = min(μ, 0.01 ‖c̃‖∞)`: a larger one lets the barrier dominate the
/// (scaled) violation and restoration crawls (Goddard trapezoidal N = 400:
/// 286 iterations with `μ_R = μ`, 72 with this; measured 1e-3 … 1).
const MU_R_FACTOR: f64 = 1e-2;
/// Relative relaxation of the bounds (IPOPT's `bound_relax_factor`).
const BOUND_RELAX: f64 = 1e-8;
/// Largest least-squares multiplier estimate accepted (IPOPT's
/// `constr_mult_init_max`).
const MULT_INIT_MAX: f64 = 1e3;

/// The state of one interior-point solve: the scaled NLP and its
/// classification, the primal-dual iterate, the KKT factorisation, the
/// buffers of a step, the barrier parameter, the filter and the
/// restoration phase's state.
struct Ipm<'a> {
    opts: &'a SolveOptions,
    start: Instant,
    nlp: Nlp<'a>,
    n: usize,
    m: usize,
    /// Variable scaling (scaled `x` times `d` is the model's value).
    d: Vec<f64>,
    /// The NLP's scaled bounds (the final point is projected into them).
    bd: Bounds,
    /// The classification, with the relaxed variable bounds.
    st: Sets,
    tol: f64,
    it: Iterate,
    /// `it.x` in model units (where the NLP was last evaluated).
    zu: Vec<f64>,
    kkt: Kkt,
    nfact: usize,
    // ---- buffers of a step ------------------------------------------------
    rhs: Vec<f64>,
    sol: Vec<f64>,
    dcr: Vec<f64>,
    sig_x: Vec<f64>,
    dyv: Vec<f64>,
    sig_s: Vec<f64>,
    r_s: Vec<f64>,
    gl: Vec<f64>,
    /// `c̃` at the current iterate.
    r: Vec<f64>,
    /// `c̃` at the trial point.
    rt: Vec<f64>,
    /// Trial point: `x`, `s` and `x` in model units.
    xt: Vec<f64>,
    st_s: Vec<f64>,
    zt: Vec<f64>,
    dx: Vec<f64>,
    ds: Vec<f64>,
    dyy: Vec<f64>,
    work: Work,
    gphi: Vec<f64>,
    jtr: Vec<f64>,
    jty: Vec<f64>,
    rr: Vec<f64>,
    ycur: Vec<f64>,
    gbar_s: Vec<f64>,
    bsteps: BoundSteps,
    // ---- barrier parameter, this iteration's step parameters ---------------
    mu: f64,
    mu_min: f64,
    /// The barrier parameter of this iteration (`μ`, or `μ_R` in restoration).
    mu_k: f64,
    /// Fraction to the boundary of this iteration.
    tau: f64,
    force_mu_down: bool,
    filter: Filter,
    /// Last nonzero primal regularisation `δ_w` of the inertia correction.
    dw_last: f64,
    // ---- iteration log ------------------------------------------------------
    iter: usize,
    last_alpha: f64,
    last_dw: f64,
    last_nf: usize,
    last_tag: char,
    stopping: Stopping,
    /// (max residual, primal residual, iterate) of the best iterate outside
    /// restoration.
    best: Option<(f64, f64, Iterate)>,
    // ---- restoration ----------------------------------------------------------
    resto: bool,
    resto_theta0: f64,
    resto_its: usize,
    mu_r: f64,
    resto_stall: usize,
    /// Weight of the violation in restoration, `ρ/2 ‖c̃‖²` (1/‖c̃‖∞ at entry,
    /// so that the barrier does not dominate near feasibility).
    rho_r: f64,
    /// Consecutive line-search failures at a feasible point.
    feas_fail: usize,
}

pub(crate) fn solve(model: &dyn crate::Model, opts: &SolveOptions) -> Result<Solution, SolveError> {
    let mut ipm = Ipm::new(model, opts)?;
    let status = loop {
        if let Some(status) = ipm.convergence_test() {
            break status;
        }
        ipm.iter += 1;
        if !ipm.resto {
            ipm.update_barrier();
        }
        ipm.mu_k = if ipm.resto { ipm.mu_r } else { ipm.mu };
        ipm.tau = TAU_MIN.max(1.0 - ipm.mu_k);
        ipm.newton_system()?;
        if !ipm.factor_with_inertia_correction() {
            break Status::NumericalFailure;
        }
        ipm.take_step_from_solution();
        let search = ipm.line_search();
        let done = match search.accepted {
            None => ipm.step_rejected(search.theta, search.phi0)?,
            Some(step) => {
                ipm.accept_step(step, search.theta, search.phi0)?;
                if ipm.resto {
                    ipm.restoration_progress()
                } else {
                    None
                }
            }
        };
        if let Some(status) = done {
            break status;
        }
    };
    ipm.finish(model, status)
}

impl<'a> Ipm<'a> {
    /// Transcribe `model`, relax the variable bounds, push the starting
    /// point into the interior and estimate the multipliers.
    fn new(model: &'a dyn crate::Model, opts: &'a SolveOptions) -> Result<Ipm<'a>, SolveError> {
        let start = Instant::now();
        let lay = layout(model, opts)?;
        let z0 = initial_point(&lay, opts)?;
        let mut nlp = Nlp::new(model, lay, &z0)?;
        let zu0 = nlp.consistent_start(&z0)?;
        nlp.convexify = false;
        let n = nlp.lay.nvar;
        let m = nlp.lay.ncon;
        let d = nlp.lay.dvar.clone();
        let bd = Bounds::scaled(&nlp);
        let mut st = Sets::new(&bd, nlp.fixed());
        // IPOPT's `bound_relax_factor`: finite bounds of free variables are
        // relaxed by 1e-8 (relative); the final point is projected back into
        // them (and `Optimal` becomes `Acceptable` if that costs more than `tol`
        // in the constraints). Measured: Goddard trapezoidal N = 400 72 → 60
        // iterations, glider 317 → 289 and IPOPT's optimum. Relaxing the bounds
        // of inequality rows too gave glider 154 iterations to the other local
        // optimum −1254.6135 with a row violation of 1e-7.
        let relax = BOUND_RELAX;
        for j in 0..n {
            if st.hl[j] {
                st.xl[j] -= relax * st.xl[j].abs().max(1.0);
            }
            if st.hu[j] {
                st.xu[j] += relax * st.xu[j].abs().max(1.0);
            }
        }
        let tol = opts.tol;
        let mu0 = opts.mu_init.filter(|m| *m > 0.0).unwrap_or(MU_INIT);
        // ---- initial point -----------------------------------------------------
        let mut it = Iterate {
            x: zu0.iter().zip(&d).map(|(z, d)| z / d).collect(),
            s: vec![0.0; m],
            y: vec![0.0; m],
            zl: vec![0.0; n],
            zu: vec![0.0; n],
            vl: vec![0.0; m],
            vu: vec![0.0; m],
        };
        for j in 0..n {
            if st.fixed[j] {
                it.x[j] = st.xl[j];
            } else {
                it.x[j] = push_interior(it.x[j], st.xl[j], st.xu[j], st.hl[j], st.hu[j]);
            }
            if st.hl[j] {
                it.zl[j] = 1.0;
            }
            if st.hu[j] {
                it.zu[j] = 1.0;
            }
        }
        let mut zu = vec![0.0; n];
        unscale(&it.x, &d, &mut zu);
        nlp.eval(&zu, true)?;
        for i in 0..m {
            if st.ineq(i) {
                it.s[i] = push_interior(nlp.c[i], st.cl[i], st.cu[i], st.sl[i], st.su[i]);
            } else if !st.eq[i] {
                it.s[i] = nlp.c[i];
            }
            if st.sl[i] {
                it.vl[i] = 1.0;
            }
            if st.su[i] {
                it.vu[i] = 1.0;
            }
        }
        // Hessian pattern and the KKT structure.
        nlp.hessian(&zu, &it.y, 1.0, 0.0)?;
        let kkt = Kkt::new(&nlp.hess, &nlp.jac).map_err(SolveError::Invalid)?;
        if opts.verbose {
            eprintln!(
                "NLP: {n} variables, {m} constraints, Jacobian nnz {}, Hessian nnz {}; KKT nnz {}, factor nnz {} (interior point)",
                nlp.jac.nzval.len(),
                nlp.hess.nzval.len(),
                kkt.nnz(),
                kkt.nnz_l()
            );
        }
        let nn = n + m;
        let mut ipm = Ipm {
            opts,
            start,
            nlp,
            n,
            m,
            d,
            bd,
            st,
            tol,
            it,
            zu,
            kkt,
            nfact: 0,
            rhs: vec![0.0; nn],
            sol: vec![0.0; nn],
            dcr: vec![0.0; n + m],
            sig_x: vec![0.0; n],
            dyv: vec![0.0; m],
            sig_s: vec![0.0; m],
            r_s: vec![0.0; m],
            gl: vec![0.0; n],
            r: vec![0.0; m],
            rt: vec![0.0; m],
            xt: vec![0.0; n],
            st_s: vec![0.0; m],
            zt: vec![0.0; n],
            dx: vec![0.0; n],
            ds: vec![0.0; m],
            dyy: vec![0.0; m],
            work: Work { gl: vec![0.0; n] },
            gphi: vec![0.0; n],
            jtr: vec![0.0; n],
            jty: vec![0.0; n],
            rr: vec![0.0; m],
            ycur: vec![0.0; m],
            gbar_s: vec![0.0; m],
            bsteps: BoundSteps::new(n, m),
            mu: mu0,
            mu_min: (tol / 10.0).clamp(1e-12, 1e-9),
            mu_k: mu0,
            tau: TAU_MIN,
            force_mu_down: false,
            filter: Filter::new(FilterParams::IPOPT, 0.0),
            dw_last: 0.0,
            iter: 0,
            last_alpha: 0.0,
            last_dw: 0.0,
            last_nf: 0,
            last_tag: ' ',
            stopping: Stopping::default(),
            best: None,
            resto: false,
            resto_theta0: 0.0,
            resto_its: 0,
            mu_r: 0.0,
            resto_stall: 0,
            rho_r: 1.0,
            feas_fail: 0,
        };
        if let Some(y) = ipm.ls_mult() {
            ipm.it.y = y;
        }
        resid(&ipm.nlp.c, &ipm.it.s, &ipm.st, &mut ipm.r);
        ipm.filter = Filter::new(FilterParams::IPOPT, norm1(&ipm.r));
        Ok(ipm)
    }

    /// Residuals, progress report and the stopping rules at the current
    /// iterate: `Some(status)` ends the solve.
    fn convergence_test(&mut self) -> Option<Status> {
        let opts = self.opts;
        let (nlp, it, st) = (&self.nlp, &self.it, &self.st);
        resid(&nlp.c, &it.s, st, &mut self.r);
        let lam_b = bound_mult(it);
        let mut res: Residuals = residuals(nlp, &it.x, &it.y, &lam_b, &self.bd, &mut self.work);
        let e0 = opt_error(nlp, it, st, &self.r, &mut self.gl, 0.0, 1.0);
        // The crate's complementarity measure assumes exactly zero
        // multipliers on inactive sides; report the interior point's own.
        res.compl = e0.compl;
        self.report(&res);
        let resto = self.resto;
        let score = res.primal.max(res.dual).max(res.compl);
        if !resto && self.best.as_ref().is_none_or(|b| score < b.0) {
            self.best = Some((score, res.primal, self.it.clone()));
        }
        if !resto && e0.e <= self.tol {
            return Some(Status::Optimal);
        }
        let acceptable = !resto && e0.e <= opts.acceptable_tol;
        let feasible = !resto && res.primal <= opts.acceptable_tol;
        if self
            .stopping
            .stalled(feasible, self.nlp.f_raw, res.dual, opts)
        {
            return Some(Status::Acceptable);
        }
        self.stopping
            .check(acceptable, acceptable, self.iter, self.start, opts)
    }

    /// The progress callback and the verbose iteration line.
    fn report(&self, res: &Residuals) {
        let opts = self.opts;
        if let Some(p) = &opts.progress {
            (p.0)(&crate::Iterate {
                algorithm: "interior point",
                iteration: self.iter,
                objective: self.nlp.f_raw,
                primal: res.primal,
                dual: res.dual,
                elapsed: self.start.elapsed().as_secs_f64(),
            });
        }
        if opts.verbose {
            if self.iter.is_multiple_of(10) {
                eprintln!(
                    "iter    objective    inf_pr   inf_du   compl   lg(rg) alpha    qp   time[s] lg(mu)"
                );
            }
            eprintln!(
                "{:4}{} {:+.7e} {:.2e} {:.2e} {:.2e} {:5.1} {:.2e} {:4} {:8.3} {:5.1}",
                self.iter,
                self.last_tag,
                self.nlp.f_raw,
                res.primal,
                res.dual,
                res.compl,
                if self.last_dw > 0.0 {
                    self.last_dw.log10()
                } else {
                    -99.0
                },
                self.last_alpha,
                self.last_nf,
                self.start.elapsed().as_secs_f64(),
                if self.resto { self.mu_r } else { self.mu }.log10()
            );
        }
    }

    /// Monotone (Fiacco–McCormick) barrier update: decrease `μ` while the
    /// barrier problem's optimality error is below `κ_ε μ` (or after a
    /// negligible step), forgetting the filter each time.
    ///
    /// Not in the first iteration: in the bound-scaled variables every
    /// gap is at most 1, so with `z = 1` the barrier error test passes at
    /// the starting point where IPOPT's (unscaled) one does not; cutting
    /// μ there costs steering (trapezoidal, N = 200) 100 iterations
    /// instead of 11.
    fn update_barrier(&mut self) {
        let tol = self.tol;
        loop {
            let em = opt_error(
                &self.nlp,
                &self.it,
                &self.st,
                &self.r,
                &mut self.gl,
                self.mu,
                1.0,
            );
            let mu = self.mu;
            if mu > self.mu_min && self.iter > 1 && (em.e <= KAPPA_EPS * mu || self.force_mu_down) {
                self.force_mu_down = false;
                let mu = (tol / 10.0).max((KAPPA_MU * mu).min(mu.powf(THETA_MU)));
                self.mu = mu.max(self.mu_min);
                self.filter.clear();
            } else {
                break;
            }
        }
    }

    /// Project into the original bounds, pick the iterate to return and
    /// assemble the solution.
    fn finish(mut self, model: &dyn crate::Model, status: Status) -> Result<Solution, SolveError> {
        let opts = self.opts;
        let tol = self.tol;
        // Back into the original variable bounds (see `BOUND_RELAX`).
        self.project();
        unscale(&self.it.x, &self.d, &mut self.zu);
        self.nlp.eval(&self.zu, true)?;
        // Non-converged: return the best iterate.
        let mut final_res = self.final_residuals();
        let mut status = status;
        if status == Status::Optimal && final_res.primal > tol {
            status = if final_res.primal <= opts.acceptable_tol {
                Status::Acceptable
            } else {
                Status::NumericalFailure
            };
        }
        // "Locally infeasible" only when no feasible iterate was seen: a
        // restoration that stalls after the loop circled a feasible optimum
        // (rotatingDiamonds2: 120 iterations at the optimum, dual 2e-8 against
        // tol 1e-8, then a restoration that ends at a stationary point of the
        // violation) returns that optimum.
        let mut restore_best = false;
        if status == Status::LocallyInfeasible {
            if let Some((score, primal, _)) = &self.best {
                if *primal <= opts.acceptable_tol {
                    status = if *score <= opts.acceptable_tol {
                        Status::Acceptable
                    } else {
                        Status::NumericalFailure
                    };
                    restore_best = true;
                }
            }
        }
        if restore_best
            || !matches!(
                status,
                Status::Optimal | Status::Acceptable | Status::LocallyInfeasible
            )
        {
            if let Some((score, _, b)) = self.best.take() {
                if restore_best || score < final_res.primal.max(final_res.dual).max(final_res.compl)
                {
                    self.it = b;
                    self.project();
                    unscale(&self.it.x, &self.d, &mut self.zu);
                    self.nlp.eval(&self.zu, true)?;
                    final_res = self.final_residuals();
                }
            }
        }
        if opts.verbose {
            eprintln!(
                "status {:?}: objective {:+.10e}, {} iterations, {} factorisations, {:.3} s (interior point)",
                status,
                self.nlp.f_raw,
                self.iter,
                self.nfact,
                self.start.elapsed().as_secs_f64(),
            );
        }
        unscale(&self.it.x, &self.d, &mut self.zu);
        Ok(build_solution(
            model,
            &self.nlp,
            &self.zu,
            &self.it.y,
            status,
            self.iter,
            self.nfact,
            final_res,
            opts.scheme,
            self.start,
        ))
    }

    /// The iterate back into the original variable bounds.
    fn project(&mut self) {
        let bd = &self.bd;
        for j in 0..self.n {
            self.it.x[j] = self.it.x[j].clamp(bd.vlo[j].min(bd.vhi[j]), bd.vhi[j].max(bd.vlo[j]));
        }
    }

    /// The residuals reported with the solution.
    fn final_residuals(&mut self) -> Residuals {
        let (nlp, it, st) = (&self.nlp, &self.it, &self.st);
        let lam_b = bound_mult(it);
        let mut res = residuals(nlp, &it.x, &it.y, &lam_b, &self.bd, &mut self.work);
        resid(&nlp.c, &it.s, st, &mut self.r);
        res.compl = opt_error(nlp, it, st, &self.r, &mut self.gl, 0.0, 1.0).compl;
        res
    }
}
