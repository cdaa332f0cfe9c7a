//! The SQP loop: exact-Hessian QP subproblems made convex by an
//! augmented-Lagrangian term on the equality rows (falling back to per-node
//! PSD projection when clarabel rejects them; see `qp.rs`), an l1
//! merit line search with a second-order correction, an elastic QP when the
//! linearisation is inconsistent, a feasibility-restoration mode, and honest
//! termination.
//!
//! The solve is the outer loop of [`solve`] over the steps of an [`Sqp`]
//! state: the convergence test (here), the QP step and the merit
//! ([`step`]), the line search, the handling of a failed one and the update
//! by an accepted step ([`linesearch`]).

// Index loops over several parallel arrays read best in numerical code.
#![allow(clippy::needless_range_loop)]

mod linesearch;
mod step;

use std::time::Instant;

use crate::nlp::Nlp;
use crate::qp::{Qp, QpData, QpRows};
use crate::solver::{
    build_solution, residuals, viol1, viol_inf, Bounds, Filter, FilterParams, Stopping, Work,
};
use crate::transcribe::{initial_point, layout};
use crate::{LineSearch, Residuals, Solution, SolveError, SolveOptions, Status};

/// Armijo constant of the l1 merit's line search.
const ETA: f64 = 1e-4;
const REG_MIN: f64 = 1e-9;
/// The QP step lives in a relative ℓ∞ trust region
/// `|Δ_j| ≤ δ·max(1, |z_j|)` ([`trust_box`]; scaled variables, so `δ = 1`
/// is at least the width of a variable's scaling range). Without it the
/// first QP of a problem whose curvature vanishes along some directions is
/// bounded only by far variable bounds: on Goddard (trapezoidal, 1000
/// nodes) clarabel's objective crept from −8.14e4 to −8.18e4 over 130
/// iterations of one QP. `δ` starts at [`TR_INIT`], doubles after a full
/// step that reached it, and shrinks to the accepted step after a
/// backtracking line search, so it never limits the fast local steps.
const TR_INIT: f64 = 1.0;
/// The region only has to keep the QP bounded; below this (relative)
/// radius it would stall a solve whose line search backtracks at
/// round-off level (robot: collapsed to 1e-8 after a converged iterate).
const TR_MIN: f64 = 1e-3;
/// Merit reduction over predicted reduction below which the region
/// shrinks; a full step that reached the region and did better lets it
/// double (the line search globalises; the region only keeps the QP
/// bounded, so it grows readily).
const TR_SHRINK_RATIO: f64 = 0.25;
const TR_MAX: f64 = 1e8;
/// Radius factor of the retry when a QP is inconsistent inside the region.
const TR_LIFT: f64 = 1e4;
/// Weight of the augmented-Lagrangian term on the equality rows of the
/// exact-Hessian QP (scaled variables and rows, so O(1)). Measured on the
/// validation set: 1 and 10 give the same iteration counts, 1 fewer QP
/// iterations on Goddard.
const AL_RHO: f64 = 1.0;

/// Best iterate so far: score, point, multipliers.
type Best = (f64, Vec<f64>, Vec<f64>, Vec<f64>);

/// Evaluate values at a trial point; a domain error or non-finite value
/// rejects the trial instead of failing the solve.
fn trial_merit(
    nlp: &mut Nlp,
    zu: &[f64],
    bd: &Bounds,
    nu: f64,
    obj: f64,
) -> Result<(f64, f64), SolveError> {
    nlp.eval(zu, false)?;
    let v = viol1(&nlp.c, &bd.clo, &bd.chi);
    Ok((obj * nlp.f + nu * v, v))
}

/// QP bounds on `z + Δ`: the variable bounds intersected with the trust
/// region `|Δ_j| ≤ delta·max(1, |z_j|)` (fixed variables stay fixed). The
/// region is relative for large variables: a free final time has no bounds
/// to scale it, and glider's (scaled 1, optimum near 100) crept by
/// `delta` per iteration under an absolute region.
fn trust_box(z: &[f64], bd: &Bounds, delta: f64, lo: &mut [f64], hi: &mut [f64]) {
    for j in 0..z.len() {
        let (l, h) = (bd.vlo[j], bd.vhi[j]);
        if l == h {
            lo[j] = l;
            hi[j] = h;
        } else {
            let w = delta * region_scale(z[j]);
            lo[j] = l.max(z[j] - w);
            hi[j] = h.min(z[j] + w).max(lo[j]);
        }
    }
}

/// The trust region's unit for variable value `z`.
fn region_scale(z: f64) -> f64 {
    z.abs().max(1.0)
}

/// `δ` shrunk toward `to`, never below [`TR_MIN`] nor above `delta`.
fn shrunk(delta: f64, to: f64) -> f64 {
    to.min(delta).max(TR_MIN)
}

/// Drops the QP multipliers of bounds that only the trust region imposed:
/// they belong to the step limit, not to the NLP.
fn drop_trust_multipliers(mu: &mut [f64], bd: &Bounds, lo: &[f64], hi: &[f64]) {
    for j in 0..mu.len() {
        if (mu[j] > 0.0 && hi[j] < bd.vhi[j]) || (mu[j] < 0.0 && lo[j] > bd.vlo[j]) {
            mu[j] = 0.0;
        }
    }
}

/// The state of one SQP solve: the scaled NLP, the iterate and its
/// multipliers, the QP subproblems (ordinary and elastic), the trust
/// region, the penalty, the filter and the restoration mode.
struct Sqp<'a> {
    opts: &'a SolveOptions,
    start: Instant,
    nlp: Nlp<'a>,
    n: usize,
    m: usize,
    d: Vec<f64>,
    bd: Bounds,
    /// The iterate (scaled) and in model units.
    z: Vec<f64>,
    zu: Vec<f64>,
    /// The trial point (scaled) and in model units.
    zt: Vec<f64>,
    ztu: Vec<f64>,
    lam: Vec<f64>,
    mu: Vec<f64>,
    reg: f64,
    /// Exact-Hessian QP with the augmented-Lagrangian term (see `qp.rs`);
    /// after a failure the convexified Hessian is used for `skip_exact`
    /// iterations, doubling on consecutive failures.
    skip_exact: usize,
    exact_backoff: usize,
    /// Consecutive line-search failures at a feasible point.
    stuck: usize,
    /// Trust-region radius and the QP's variable bounds from it.
    delta: f64,
    tr_lo: Vec<f64>,
    tr_hi: Vec<f64>,
    rows: QpRows,
    qp: Qp,
    /// The elastic QP, built when first needed.
    eqp: Option<Qp>,
    work: Work,
    dx: Vec<f64>,
    lam_qp: Vec<f64>,
    mu_qp: Vec<f64>,
    jdx: Vec<f64>,
    c_soc: Vec<f64>,
    /// Penalty of the l1 merit and weight of the elastic QP's slacks.
    penalty: f64,
    rho: f64,
    use_filter: bool,
    theta_tiny: f64,
    filter_params: FilterParams,
    filter: Filter,
    iter: usize,
    qp_total: usize,
    last_alpha: f64,
    last_qp: usize,
    last_tag: char,
    stopping: Stopping,
    restoration: bool,
    resto_start_viol: f64,
    resto_steps: usize,
    best: Option<Best>,
}

/// The QP step of an iteration.
struct QpStep {
    /// A step was found.
    got: bool,
    /// It is the elastic QP's.
    elastic: bool,
    /// ℓ1 violation at the iterate and of the QP's linearisation.
    v0: f64,
    lin_viol: f64,
    /// The step's length in the trust region's (relative) units.
    step_inf: f64,
}

/// The merit of an iteration's line search.
struct Merit {
    /// Directional derivative of the (weighted) objective.
    gdx: f64,
    nu: f64,
    /// Predicted reduction of the l1 merit.
    pred: f64,
    /// The l1 merit at the iterate.
    phi0: f64,
    /// ℓ∞ violation at the iterate.
    vinf: f64,
}

/// The outcome of a line search.
struct Search {
    accepted: bool,
    alpha: f64,
    /// Merit at the accepted trial point (for the trust-region ratio).
    phi_acc: f64,
    tag: char,
    /// The accepted step does not augment the filter.
    f_type: bool,
    /// The scaled objective at the iterate (for the filter).
    f_cur: f64,
    /// The last evaluation error of a trial point.
    last_err: Option<SolveError>,
}

pub(crate) fn solve(model: &dyn crate::Model, opts: &SolveOptions) -> Result<Solution, SolveError> {
    let mut sqp = Sqp::new(model, opts)?;
    let status = loop {
        if let Some(status) = sqp.convergence_test() {
            break status;
        }
        sqp.iter += 1;
        let obj = if sqp.restoration { 0.0 } else { 1.0 };
        let step = sqp.qp_step(obj)?;
        if !step.got {
            if sqp.restoration {
                break Status::NumericalFailure;
            }
            sqp.enter_restoration(step.v0);
            sqp.last_alpha = 0.0;
            continue;
        }
        // Infeasible stationary point: no predicted progress on the violation.
        let pred_viol = step.v0 - step.lin_viol;
        let vinf = viol_inf(&sqp.nlp.c, &sqp.bd.clo, &sqp.bd.chi);
        if step.elastic && vinf > opts.tol && pred_viol <= 1e-9 * step.v0.max(1.0) {
            if sqp.restoration {
                break Status::LocallyInfeasible;
            }
            if sqp.rho < 1e8 {
                sqp.rho *= 10.0;
                sqp.last_tag = 'e';
                continue;
            }
            sqp.enter_restoration(step.v0);
            continue;
        }
        let merit = sqp.merit(&step, obj, vinf);
        let search = sqp.line_search(&step, &merit, obj);
        sqp.last_alpha = if search.accepted { search.alpha } else { 0.0 };
        if !search.accepted {
            if let Some(status) = sqp.step_rejected(&step, &merit, search.last_err)? {
                break status;
            }
            continue;
        }
        sqp.accept_step(&step, &merit, &search)?;
    };
    sqp.finish(model, status)
}

impl<'a> Sqp<'a> {
    fn new(model: &'a dyn crate::Model, opts: &'a SolveOptions) -> Result<Sqp<'a>, SolveError> {
        let start = Instant::now();
        let lay = layout(model, opts)?;
        let z0 = initial_point(&lay, opts)?;
        let mut nlp = Nlp::new(model, lay, &z0)?;
        let zu0 = nlp.consistent_start(&z0)?;
        let n = nlp.lay.nvar;
        let m = nlp.lay.ncon;
        let d = nlp.lay.dvar.clone();
        let bd = Bounds::scaled(&nlp);
        let z: Vec<f64> = zu0.iter().zip(&d).map(|(z, d)| z / d).collect();
        let zu = zu0;
        nlp.eval(&zu, true)?;
        let lam = vec![0.0; m];
        let reg = REG_MIN;
        nlp.hessian(&zu, &lam, 1.0, reg)?;
        let delta = TR_INIT;
        let mut tr_lo = vec![0.0; n];
        let mut tr_hi = vec![0.0; n];
        trust_box(&z, &bd, delta, &mut tr_lo, &mut tr_hi);
        // Every free variable gets both bound rows (the trust region's).
        let rows = QpRows::new(&bd.clo, &bd.chi, &tr_lo, &tr_hi);
        let qp = {
            let data = QpData {
                p: &nlp.hess,
                jac: &nlp.jac,
                grad: &nlp.grad,
                c: &nlp.c,
                z: &z,
                con_lo: &bd.clo,
                con_hi: &bd.chi,
                var_lo: &tr_lo,
                var_hi: &tr_hi,
                obj: 1.0,
                rho: 0.0,
                al_rho: 0.0,
            };
            Qp::new(&rows, &data, false, AL_RHO > 0.0).map_err(SolveError::Invalid)?
        };
        if opts.verbose {
            let (ka, kl) = qp.kkt_nnz();
            eprintln!(
                "NLP: {n} variables, {m} constraints, Jacobian nnz {}, Hessian nnz {}; KKT nnz {ka}, factor nnz {kl}",
                nlp.jac.nzval.len(),
                nlp.hess.nzval.len()
            );
        }
        let theta_tiny = 0.01 * opts.tol * m.max(1) as f64;
        let filter_params = FilterParams::SQP;
        let filter =
            Filter::new(filter_params, viol1(&nlp.c, &bd.clo, &bd.chi)).with_round_off(theta_tiny);
        Ok(Sqp {
            opts,
            start,
            nlp,
            n,
            m,
            d,
            bd,
            z,
            zu,
            zt: vec![0.0; n],
            ztu: vec![0.0; n],
            lam,
            mu: vec![0.0; n],
            reg,
            skip_exact: 0,
            exact_backoff: 1,
            stuck: 0,
            delta,
            tr_lo,
            tr_hi,
            rows,
            qp,
            eqp: None,
            work: Work { gl: vec![0.0; n] },
            dx: vec![0.0; n],
            lam_qp: vec![0.0; m],
            mu_qp: vec![0.0; n],
            jdx: vec![0.0; m],
            c_soc: vec![0.0; m],
            penalty: 0.0,
            rho: 100.0,
            use_filter: opts.line_search == LineSearch::Filter,
            theta_tiny,
            filter_params,
            filter,
            iter: 0,
            qp_total: 0,
            last_alpha: 0.0,
            last_qp: 0,
            last_tag: ' ',
            stopping: Stopping::default(),
            restoration: false,
            resto_start_viol: 0.0,
            resto_steps: 0,
            best: None,
        })
    }

    /// Residuals, progress report and the stopping rules at the current
    /// iterate: `Some(status)` ends the solve.
    fn convergence_test(&mut self) -> Option<Status> {
        let opts = self.opts;
        let res = residuals(
            &self.nlp,
            &self.z,
            &self.lam,
            &self.mu,
            &self.bd,
            &mut self.work,
        );
        self.report(&res);
        let restoration = self.restoration;
        let score = res.primal.max(res.dual).max(res.compl);
        if !restoration && self.best.as_ref().is_none_or(|b| score < b.0) {
            self.best = Some((score, self.zu.clone(), self.lam.clone(), self.mu.clone()));
        }
        if !restoration && res.primal <= opts.tol && res.dual <= opts.tol && res.compl <= opts.tol {
            return Some(Status::Optimal);
        }
        let acceptable = res.primal <= opts.acceptable_tol
            && res.dual <= opts.acceptable_tol
            && res.compl <= opts.acceptable_tol;
        let feasible = !restoration && res.primal <= opts.acceptable_tol;
        if self
            .stopping
            .stalled(feasible, self.nlp.f_raw, res.dual, opts)
        {
            return Some(Status::Acceptable);
        }
        self.stopping.check(
            acceptable && !restoration,
            acceptable,
            self.iter,
            self.start,
            opts,
        )
    }

    /// The progress callback and the verbose iteration line.
    fn report(&self, res: &Residuals) {
        let opts = self.opts;
        if let Some(p) = &opts.progress {
            (p.0)(&crate::Iterate {
                algorithm: "SQP",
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
                    "iter    objective    inf_pr   inf_du   compl   lg(rg) alpha    qp   time[s]"
                );
            }
            eprintln!(
                "{:4}{} {:+.7e} {:.2e} {:.2e} {:.2e} {:5.1} {:.2e} {:4} {:8.3}",
                self.iter,
                self.last_tag,
                self.nlp.f_raw,
                res.primal,
                res.dual,
                res.compl,
                self.reg.log10(),
                self.last_alpha,
                self.last_qp,
                self.start.elapsed().as_secs_f64()
            );
        }
    }

    /// Enter the feasibility-restoration mode from violation `v0`.
    fn enter_restoration(&mut self, v0: f64) {
        self.restoration = true;
        self.resto_start_viol = v0;
        self.resto_steps = 0;
        self.last_tag = 'r';
    }

    /// Non-converged: return the best iterate; assemble the solution.
    fn finish(mut self, model: &dyn crate::Model, status: Status) -> Result<Solution, SolveError> {
        let opts = self.opts;
        let mut final_res = residuals(
            &self.nlp,
            &self.z,
            &self.lam,
            &self.mu,
            &self.bd,
            &mut self.work,
        );
        if !matches!(
            status,
            Status::Optimal | Status::Acceptable | Status::LocallyInfeasible
        ) {
            if let Some((score, bz, bl, bm)) = self.best.take() {
                if score < final_res.primal.max(final_res.dual).max(final_res.compl) {
                    self.zu = bz;
                    self.lam = bl;
                    self.mu = bm;
                    self.z = self.zu.iter().zip(&self.d).map(|(z, d)| z / d).collect();
                    self.nlp.eval(&self.zu, true)?;
                    final_res = residuals(
                        &self.nlp,
                        &self.z,
                        &self.lam,
                        &self.mu,
                        &self.bd,
                        &mut self.work,
                    );
                }
            }
        }
        if opts.verbose {
            let (qp, eqp) = (&self.qp, &self.eqp);
            eprintln!(
                "status {:?}: objective {:+.10e}, {} iterations, {} QP iterations, {:.3} s ({:.3} s in QPs; {} active-set solves in {:.3} s, {} handed to clarabel: inertia/inaccurate/inconsistent/unsettled {:?})",
                status,
                self.nlp.f_raw,
                self.iter,
                self.qp_total,
                self.start.elapsed().as_secs_f64(),
                qp.time + eqp.as_ref().map_or(0.0, |e| e.time),
                qp.active_solves,
                qp.active_time,
                qp.fallbacks,
                qp.active_set_fails()
            );
        }
        Ok(build_solution(
            model,
            &self.nlp,
            &self.zu,
            &self.lam,
            status,
            self.iter,
            self.qp_total,
            final_res,
            opts.scheme,
            self.start,
        ))
    }
}
