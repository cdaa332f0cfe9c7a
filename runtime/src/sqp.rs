//! The SQP loop: exact-Hessian QP subproblems made convex by an
//! augmented-Lagrangian term on the equality rows (falling back to per-node
//! PSD projection when clarabel rejects them; see `qp.rs`), an l1
//! merit line search with a second-order correction, an elastic QP when the
//! linearisation is inconsistent, a feasibility-restoration mode, and honest
//! termination.

// Index loops over several parallel arrays read best in numerical code.
#![allow(clippy::needless_range_loop)]

use std::time::Instant;

use clarabel::solver::SolverStatus;

use crate::nlp::Nlp;
use crate::qp::{Qp, QpData, QpRows};
use crate::sparse::{a_mul_add, at_mul_add, quad_upper};
use crate::transcribe::{initial_point, layout};
use crate::{
    colloc, LineSearch, PhaseSolution, Residuals, Scheme, Solution, SolveError, SolveOptions,
    Status,
};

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

/// The filter of [`LineSearch::Filter`]: pairs `(θ, f)` of constraint
/// violation and scaled objective that later trial points must improve on
/// (constants as in IPOPT: γθ = γf = 1e-5, switching δ = 1, sθ = 1.1,
/// sf = 2.3).
struct Filter {
    pairs: Vec<(f64, f64)>,
    theta_max: f64,
    theta_min: f64,
    /// Violation (l1, scaled) at the level of round-off: `tol / 100` per row.
    theta_tiny: f64,
}

const GAMMA_THETA: f64 = 1e-5;
const GAMMA_F: f64 = 1e-5;

impl Filter {
    fn new(theta0: f64, theta_tiny: f64) -> Filter {
        Filter {
            pairs: Vec::new(),
            theta_max: theta0.max(1.0),
            theta_min: 1e-4 * theta0.max(1.0),
            theta_tiny,
        }
    }

    /// Whether the trial `(th, ft)` is acceptable from `(theta, f)` along a
    /// step of length `alpha` with directional derivative `gdx` of the
    /// objective; the second value says whether it is an `f`-type step
    /// (which does not augment the filter).
    fn accept(&self, theta: f64, f: f64, th: f64, ft: f64, alpha: f64, gdx: f64) -> (bool, bool) {
        if !(th.is_finite() && ft.is_finite()) || th > self.theta_max {
            return (false, false);
        }
        if self.pairs.iter().any(|&(tf, ff)| th >= tf && ft >= ff) {
            return (false, false);
        }
        // Feasible to round-off: only the objective can improve, and its
        // changes near a minimum are at the level of summation noise.
        if theta <= self.theta_tiny && th <= self.theta_tiny {
            let noise = 1e-11 * f.abs().max(1.0);
            return (ft <= f + ETA * alpha * gdx.min(0.0) + noise, true);
        }
        let switching = gdx < 0.0 && (alpha * -gdx).powf(2.3) > theta.powf(1.1);
        if switching && theta <= self.theta_min {
            let tol = 1e-13 * f.abs().max(1.0);
            return (ft <= f + ETA * alpha * gdx + tol, true);
        }
        (
            th <= (1.0 - GAMMA_THETA) * theta || ft <= f - GAMMA_F * theta,
            false,
        )
    }

    fn augment(&mut self, theta: f64, f: f64) {
        let (t, g) = ((1.0 - GAMMA_THETA) * theta, f - GAMMA_F * theta);
        self.pairs.retain(|&(tf, ff)| !(tf >= t && ff >= g));
        self.pairs.push((t, g));
    }
}

pub(crate) struct Bounds {
    pub(crate) vlo: Vec<f64>,
    pub(crate) vhi: Vec<f64>,
    pub(crate) clo: Vec<f64>,
    pub(crate) chi: Vec<f64>,
}

impl Bounds {
    /// Variable and row bounds in the NLP's scaled units (`z / d`, `r ⊙ c`).
    pub(crate) fn scaled(nlp: &Nlp) -> Bounds {
        let lay = &nlp.lay;
        let d = &lay.dvar;
        let rows = |b: &[f64]| b.iter().zip(&nlp.rcon).map(|(b, r)| b * r).collect();
        Bounds {
            vlo: lay.var_lo.iter().zip(d).map(|(l, d)| l / d).collect(),
            vhi: lay.var_hi.iter().zip(d).map(|(h, d)| h / d).collect(),
            clo: rows(&lay.con_lo),
            chi: rows(&lay.con_hi),
        }
    }
}

fn viol1(c: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
    c.iter()
        .zip(lo.iter().zip(hi))
        .map(|(&c, (&l, &h))| (l - c).max(c - h).max(0.0))
        .sum()
}

fn viol_inf(c: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
    c.iter()
        .zip(lo.iter().zip(hi))
        .map(|(&c, (&l, &h))| (l - c).max(c - h).max(0.0))
        .fold(0.0, f64::max)
}

fn norm_inf(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Best iterate so far: score, point, multipliers.
type Best = (f64, Vec<f64>, Vec<f64>, Vec<f64>);

pub(crate) struct Work {
    pub(crate) gl: Vec<f64>,
}

pub(crate) fn residuals(
    nlp: &Nlp,
    z: &[f64],
    lam: &[f64],
    mu: &[f64],
    bd: &Bounds,
    w: &mut Work,
) -> Residuals {
    let primal = viol_inf(&nlp.c, &bd.clo, &bd.chi);
    w.gl.copy_from_slice(&nlp.grad);
    at_mul_add(&nlp.jac, lam, &mut w.gl);
    let fixed = nlp.fixed();
    let mut dual: f64 = 0.0;
    for j in 0..w.gl.len() {
        if fixed[j] {
            continue;
        }
        dual = dual.max((w.gl[j] + mu[j]).abs());
    }
    let smax: f64 = 100.0;
    let nl = lam.len() + mu.len();
    let s1 = (lam.iter().map(|v| v.abs()).sum::<f64>() + mu.iter().map(|v| v.abs()).sum::<f64>())
        / (nl.max(1) as f64);
    let sd = smax.max(s1) / smax;
    let mut compl: f64 = 0.0;
    for (i, &l) in lam.iter().enumerate() {
        if bd.clo[i] == bd.chi[i] {
            continue;
        }
        let c = nlp.c[i];
        if l > 0.0 {
            compl = compl.max(l * (bd.chi[i] - c).clamp(0.0, 1e20));
        } else if l < 0.0 {
            compl = compl.max(-l * (c - bd.clo[i]).clamp(0.0, 1e20));
        }
    }
    for (j, &m) in mu.iter().enumerate() {
        if fixed[j] {
            continue;
        }
        if m > 0.0 {
            compl = compl.max(m * (bd.vhi[j] - z[j]).clamp(0.0, 1e20));
        } else if m < 0.0 {
            compl = compl.max(-m * (z[j] - bd.vlo[j]).clamp(0.0, 1e20));
        }
    }
    Residuals {
        primal,
        dual: dual / sd,
        compl: compl / sd,
    }
}

/// The stopping rules both NLP solvers share: `Acceptable` after
/// `opts.acceptable_iter` consecutive iterates that `count`, then the
/// iteration and time limits ([`limit_status`], `Acceptable` there when
/// the current iterate is `acceptable`); and the stall rule
/// ([`Stopping::stalled`]).
pub(crate) struct Stopping {
    n_accept: usize,
    n_stall: usize,
    f_prev: f64,
}

impl Default for Stopping {
    fn default() -> Self {
        Stopping {
            n_accept: 0,
            n_stall: 0,
            f_prev: f64::NAN,
        }
    }
}

impl Stopping {
    /// IPOPT's `acceptable_obj_change_tol`: true after
    /// `opts.acceptable_iter` consecutive iterates that are `feasible` (to
    /// the acceptable tolerance) with an objective `f` that no longer moves
    /// (1e-10 relative), while the dual residual stalls at most 1e6× the
    /// acceptable tolerance (degenerate multipliers, e.g. duplicated rows
    /// of a control-only path constraint under piecewise-constant controls;
    /// or an interior point circling an optimum at μ_min).
    pub(crate) fn stalled(
        &mut self,
        feasible: bool,
        f: f64,
        dual: f64,
        opts: &SolveOptions,
    ) -> bool {
        if feasible && (f - self.f_prev).abs() <= 1e-10 * f.abs().max(1.0) {
            self.n_stall += 1;
        } else {
            self.n_stall = 0;
        }
        self.f_prev = f;
        self.n_stall >= opts.acceptable_iter.max(1) && dual <= 1e6 * opts.acceptable_tol.max(1e-12)
    }

    pub(crate) fn check(
        &mut self,
        count: bool,
        acceptable: bool,
        iter: usize,
        start: Instant,
        opts: &SolveOptions,
    ) -> Option<Status> {
        if count {
            self.n_accept += 1;
            if self.n_accept >= opts.acceptable_iter {
                return Some(Status::Acceptable);
            }
        } else {
            self.n_accept = 0;
        }
        limit_status(iter, acceptable, start, opts)
    }
}

pub(crate) fn limit_status(
    iter: usize,
    acceptable: bool,
    start: Instant,
    opts: &SolveOptions,
) -> Option<Status> {
    let limit = if iter >= opts.max_iter {
        Status::IterationLimit
    } else if opts.time_limit.is_some_and(|tl| start.elapsed() >= tl) {
        Status::TimeLimit
    } else {
        return None;
    };
    Some(if acceptable {
        Status::Acceptable
    } else {
        limit
    })
}

fn unscale(zs: &[f64], d: &[f64], out: &mut [f64]) {
    for ((o, z), d) in out.iter_mut().zip(zs).zip(d) {
        *o = z * d;
    }
}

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

pub(crate) fn solve(model: &dyn crate::Model, opts: &SolveOptions) -> Result<Solution, SolveError> {
    let start = Instant::now();
    let lay = layout(model, opts)?;
    let z0 = initial_point(&lay, opts)?;
    let mut nlp = Nlp::new(model, lay, &z0)?;
    let zu0 = nlp.consistent_start(&z0)?;
    let n = nlp.lay.nvar;
    let m = nlp.lay.ncon;
    let d = nlp.lay.dvar.clone();
    let bd = Bounds::scaled(&nlp);
    let mut z: Vec<f64> = zu0.iter().zip(&d).map(|(z, d)| z / d).collect();
    let mut zu = zu0;
    let mut zt = vec![0.0; n];
    let mut ztu = vec![0.0; n];
    nlp.eval(&zu, true)?;
    let mut lam = vec![0.0; m];
    let mut mu = vec![0.0; n];
    let mut reg = REG_MIN;
    // Exact-Hessian QP with the augmented-Lagrangian term (see `qp.rs`);
    // after a failure the convexified Hessian is used for `skip_exact`
    // iterations, doubling on consecutive failures.
    let al_rho0 = AL_RHO;
    let mut skip_exact = 0usize;
    let mut exact_backoff = 1usize;
    // Consecutive line-search failures at a feasible point.
    let mut stuck = 0usize;
    nlp.hessian(&zu, &lam, 1.0, reg)?;
    let mut delta = TR_INIT;
    let mut tr_lo = vec![0.0; n];
    let mut tr_hi = vec![0.0; n];
    trust_box(&z, &bd, delta, &mut tr_lo, &mut tr_hi);
    // Every free variable gets both bound rows (the trust region's).
    let rows = QpRows::new(&bd.clo, &bd.chi, &tr_lo, &tr_hi);
    let mut qp = {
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
        Qp::new(&rows, &data, false, al_rho0 > 0.0).map_err(SolveError::Invalid)?
    };
    if opts.verbose {
        let (ka, kl) = qp.kkt_nnz();
        eprintln!(
            "NLP: {n} variables, {m} constraints, Jacobian nnz {}, Hessian nnz {}; KKT nnz {ka}, factor nnz {kl}",
            nlp.jac.nzval.len(),
            nlp.hess.nzval.len()
        );
    }
    let mut eqp: Option<Qp> = None;
    let mut work = Work { gl: vec![0.0; n] };
    let mut dx = vec![0.0; n];
    let mut lam_qp = vec![0.0; m];
    let mut mu_qp = vec![0.0; n];
    let mut jdx = vec![0.0; m];
    let mut c_soc = vec![0.0; m];
    let mut c0 = vec![0.0; m];
    let mut penalty: f64 = 0.0;
    let mut rho: f64 = 100.0;
    let use_filter = opts.line_search == LineSearch::Filter;
    let theta_tiny = 0.01 * opts.tol * m.max(1) as f64;
    let mut filter = Filter::new(viol1(&nlp.c, &bd.clo, &bd.chi), theta_tiny);
    let mut iter = 0usize;
    let mut qp_total = 0usize;
    let mut last_alpha = 0.0;
    let mut last_qp = 0usize;
    let mut last_tag = ' ';
    let mut stopping = Stopping::default();
    let mut restoration = false;
    let mut resto_start_viol = 0.0;
    let mut resto_steps = 0usize;
    let mut best: Option<Best> = None;
    let status;
    loop {
        let res = residuals(&nlp, &z, &lam, &mu, &bd, &mut work);
        if let Some(p) = &opts.progress {
            (p.0)(&crate::Iterate {
                algorithm: "SQP",
                iteration: iter,
                objective: nlp.f_raw,
                primal: res.primal,
                dual: res.dual,
                elapsed: start.elapsed().as_secs_f64(),
            });
        }
        if opts.verbose {
            if iter.is_multiple_of(10) {
                eprintln!(
                    "iter    objective    inf_pr   inf_du   compl   lg(rg) alpha    qp   time[s]"
                );
            }
            eprintln!(
                "{:4}{} {:+.7e} {:.2e} {:.2e} {:.2e} {:5.1} {:.2e} {:4} {:8.3}",
                iter,
                last_tag,
                nlp.f_raw,
                res.primal,
                res.dual,
                res.compl,
                reg.log10(),
                last_alpha,
                last_qp,
                start.elapsed().as_secs_f64()
            );
        }
        let score = res.primal.max(res.dual).max(res.compl);
        if !restoration && best.as_ref().is_none_or(|b| score < b.0) {
            best = Some((score, zu.clone(), lam.clone(), mu.clone()));
        }
        if !restoration && res.primal <= opts.tol && res.dual <= opts.tol && res.compl <= opts.tol {
            status = Status::Optimal;
            break;
        }
        let acceptable = res.primal <= opts.acceptable_tol
            && res.dual <= opts.acceptable_tol
            && res.compl <= opts.acceptable_tol;
        let feasible = !restoration && res.primal <= opts.acceptable_tol;
        if stopping.stalled(feasible, nlp.f_raw, res.dual, opts) {
            status = Status::Acceptable;
            break;
        }
        if let Some(s) = stopping.check(acceptable && !restoration, acceptable, iter, start, opts) {
            status = s;
            break;
        }
        iter += 1;
        let obj = if restoration { 0.0 } else { 1.0 };
        // ---- QP step -------------------------------------------------------
        let mut elastic = restoration;
        let mut got = false;
        let mut qp_it = 0usize;
        let v0 = viol1(&nlp.c, &bd.clo, &bd.chi);
        let mut lin_viol = 0.0;
        let mut tried_exact = false;
        trust_box(&z, &bd, delta, &mut tr_lo, &mut tr_hi);
        let mut lifted = false;
        if !restoration {
            let mut exact = al_rho0 > 0.0 && skip_exact == 0;
            skip_exact = skip_exact.saturating_sub(1);
            tried_exact = exact;
            for _attempt in 0..6 {
                nlp.convexify = !exact;
                nlp.hessian(&zu, &lam, 1.0, reg)?;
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
                    al_rho: if exact { al_rho0 } else { 0.0 },
                };
                let out = qp.solve(&data, false).map_err(SolveError::Invalid)?;
                qp_it += out.iters;
                match out.status {
                    SolverStatus::Solved | SolverStatus::AlmostSolved
                        if exact && quad_upper(&nlp.hess, &qp.dx) < 0.0 =>
                    {
                        // Negative curvature along the step: convexify.
                        exact = false;
                    }
                    SolverStatus::Solved | SolverStatus::AlmostSolved => {
                        got = true;
                        break;
                    }
                    SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
                        if !lifted =>
                    {
                        // Inconsistent inside the trust region only? Try
                        // once without it before going elastic: a
                        // linearisation that cannot close the violation
                        // within `δ` is not an inconsistent one.
                        lifted = true;
                        // (Finite: clarabel needs finite bound rows.)
                        let wide = (TR_LIFT * delta.max(1.0)).min(TR_MAX);
                        trust_box(&z, &bd, wide, &mut tr_lo, &mut tr_hi);
                    }
                    SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                        elastic = true;
                        break;
                    }
                    _ if exact => {
                        exact = false;
                    }
                    _ => {
                        // Unbounded or numerical trouble: more regularisation.
                        reg = (reg * 100.0).max(1e-4);
                    }
                }
            }
            if got {
                dx.copy_from_slice(&qp.dx);
                lam_qp.copy_from_slice(&qp.lam);
                mu_qp.copy_from_slice(&qp.mu);
                reg = (reg / 10.0).max(REG_MIN);
            } else if !elastic {
                elastic = true;
            }
        }
        let exact_used = !nlp.convexify;
        if tried_exact {
            if exact_used {
                exact_backoff = 1;
            } else {
                skip_exact = exact_backoff;
                exact_backoff = (2 * exact_backoff).min(8);
            }
        }
        nlp.convexify = true;
        if elastic {
            if restoration {
                nlp.hessian(&zu, &lam, 0.0, reg.max(1e-6))?;
            } else {
                if exact_used {
                    nlp.hessian(&zu, &lam, 1.0, reg)?;
                }
                rho = rho.max(10.0 * penalty).max(10.0 * norm_inf(&lam));
            }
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
                obj,
                rho: if restoration { 1.0 } else { rho },
                al_rho: 0.0,
            };
            if eqp.is_none() {
                eqp = Some(Qp::new(&rows, &data, true, false).map_err(SolveError::Invalid)?);
            }
            let e = eqp
                .as_mut()
                .ok_or_else(|| SolveError::Invalid("elastic QP".into()))?;
            let out = e.solve(&data, false).map_err(SolveError::Invalid)?;
            qp_it += out.iters;
            if matches!(
                out.status,
                SolverStatus::Solved | SolverStatus::AlmostSolved
            ) {
                got = true;
                dx.copy_from_slice(&e.dx);
                lam_qp.copy_from_slice(&e.lam);
                mu_qp.copy_from_slice(&e.mu);
                lin_viol = e.slack_sum;
            }
        }
        qp_total += qp_it;
        last_qp = qp_it;
        drop_trust_multipliers(&mut mu_qp, &bd, &tr_lo, &tr_hi);
        // The step in the region's (relative) units.
        let step_inf = dx
            .iter()
            .zip(&z)
            .fold(0.0f64, |m, (d, z)| m.max(d.abs() / region_scale(*z)));
        if !got {
            if restoration {
                status = Status::NumericalFailure;
                break;
            }
            // Enter restoration.
            restoration = true;
            resto_start_viol = v0;
            resto_steps = 0;
            last_tag = 'r';
            last_alpha = 0.0;
            continue;
        }
        // Infeasible stationary point: no predicted progress on the violation.
        let pred_viol = v0 - lin_viol;
        let vinf = viol_inf(&nlp.c, &bd.clo, &bd.chi);
        if elastic && vinf > opts.tol && pred_viol <= 1e-9 * v0.max(1.0) {
            if restoration {
                status = Status::LocallyInfeasible;
                break;
            }
            if rho < 1e8 {
                rho *= 10.0;
                last_tag = 'e';
                continue;
            }
            restoration = true;
            resto_start_viol = v0;
            resto_steps = 0;
            last_tag = 'r';
            continue;
        }
        // ---- merit and penalty ---------------------------------------------
        let gdx = obj * dot(&nlp.grad, &dx);
        let dpd = quad_upper(&nlp.hess, &dx);
        let nu = if restoration {
            1.0
        } else {
            let lmax = 1.01 * norm_inf(&lam_qp);
            let mut nu = penalty.max(lmax);
            if pred_viol > 0.0 {
                nu = nu.max((gdx + 0.5 * dpd) / (0.5 * pred_viol));
            }
            penalty = nu;
            nu
        };
        let pred = (-(gdx + 0.5 * dpd) + nu * pred_viol).max(0.0);
        let phi0 = obj * nlp.f + nu * v0;
        c0.copy_from_slice(&nlp.c);
        jdx.iter_mut().for_each(|v| *v = 0.0);
        a_mul_add(&nlp.jac, &dx, &mut jdx);
        // ---- line search -----------------------------------------------------
        let mut alpha = 1.0;
        let mut accepted = false;
        // Merit at the accepted trial point (for the trust-region ratio).
        let mut phi_acc = phi0;
        let mut tag = if restoration {
            'r'
        } else if elastic {
            'e'
        } else {
            ' '
        };
        let mut last_err: Option<SolveError> = None;
        let tol_phi = 1e-13 * phi0.abs().max(1.0);
        // The filter judges ordinary steps; restoration keeps the merit of
        // the violation.
        let filtered = use_filter && !restoration;
        let f_cur = nlp.f;
        let mut f_type = false;
        while alpha >= 1e-10 {
            for j in 0..n {
                zt[j] = (z[j] + alpha * dx[j]).clamp(bd.vlo[j], bd.vhi[j]);
            }
            unscale(&zt, &d, &mut ztu);
            match trial_merit(&mut nlp, &ztu, &bd, nu, obj) {
                Ok((phi, th)) => {
                    // The merit's Armijo test accepts too (as an f-type
                    // step): near a solution the filter's margins are below
                    // round-off, and a step the l1 merit likes is safe.
                    let merit_ok = phi <= phi0 - ETA * alpha * pred + tol_phi;
                    let ok = if filtered {
                        let (ok, ft) = filter.accept(v0, f_cur, th, nlp.f, alpha, gdx);
                        f_type = ft || !ok;
                        ok || merit_ok
                    } else {
                        merit_ok
                    };
                    if ok {
                        accepted = true;
                        phi_acc = phi;
                        break;
                    }
                    if alpha == 1.0 && !restoration {
                        // Second-order correction.
                        for i in 0..m {
                            c_soc[i] = nlp.c[i] - jdx[i];
                        }
                        let data = QpData {
                            p: &nlp.hess,
                            jac: &nlp.jac,
                            grad: &nlp.grad,
                            c: &c_soc,
                            z: &z,
                            con_lo: &bd.clo,
                            con_hi: &bd.chi,
                            var_lo: &tr_lo,
                            var_hi: &tr_hi,
                            obj,
                            rho,
                            al_rho: 0.0,
                        };
                        let sq = if elastic { eqp.as_mut() } else { Some(&mut qp) };
                        if let Some(sq) = sq {
                            if let Ok(out) = sq.solve(&data, true) {
                                qp_total += out.iters;
                                last_qp += out.iters;
                                if matches!(
                                    out.status,
                                    SolverStatus::Solved | SolverStatus::AlmostSolved
                                ) {
                                    for j in 0..n {
                                        zt[j] = (z[j] + sq.dx[j]).clamp(bd.vlo[j], bd.vhi[j]);
                                    }
                                    unscale(&zt, &d, &mut ztu);
                                    if let Ok((phi, th)) = trial_merit(&mut nlp, &ztu, &bd, nu, obj)
                                    {
                                        let merit_ok = phi <= phi0 - ETA * pred + tol_phi;
                                        let ok = if filtered {
                                            let (ok, ft) =
                                                filter.accept(v0, f_cur, th, nlp.f, 1.0, gdx);
                                            f_type = ft || !ok;
                                            ok || merit_ok
                                        } else {
                                            merit_ok
                                        };
                                        if ok {
                                            accepted = true;
                                            phi_acc = phi;
                                            tag = 's';
                                            break;
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
                Err(e) => last_err = Some(e),
            }
            alpha *= 0.5;
        }
        last_alpha = if accepted { alpha } else { 0.0 };
        if !accepted {
            // Restore the current point's values.
            nlp.eval(&zu, true)?;
            if restoration {
                if let Some(e) = last_err {
                    return Err(e);
                }
                status = if vinf > opts.tol {
                    Status::LocallyInfeasible
                } else {
                    Status::NumericalFailure
                };
                break;
            }
            if pred <= 1e-14 * phi0.abs().max(1.0) && vinf <= opts.acceptable_tol {
                // Nothing left to gain: we are as converged as we can get.
                let r = residuals(&nlp, &z, &lam_qp, &mu_qp, &bd, &mut work);
                lam.copy_from_slice(&lam_qp);
                mu.copy_from_slice(&mu_qp);
                status = if r.primal.max(r.dual).max(r.compl) <= opts.tol {
                    Status::Optimal
                } else if r.primal.max(r.dual).max(r.compl) <= opts.acceptable_tol {
                    Status::Acceptable
                } else {
                    Status::NumericalFailure
                };
                break;
            }
            if vinf <= opts.tol && stuck < 3 {
                // Feasible already: restoration (which also forgets the
                // multipliers) cannot help. Retry with the convexified
                // Hessian and more regularisation instead.
                stuck += 1;
                skip_exact = skip_exact.max(exact_backoff);
                reg = (reg * 100.0).max(1e-6);
                delta = shrunk(delta, 0.25 * step_inf);
                last_tag = 'f';
                continue;
            }
            restoration = true;
            resto_start_viol = v0;
            resto_steps = 0;
            last_tag = 'r';
            continue;
        }
        stuck = 0;
        if filtered && !f_type {
            filter.augment(v0, f_cur);
        }
        // ---- accept ------------------------------------------------------------
        z.copy_from_slice(&zt);
        zu.copy_from_slice(&ztu);
        nlp.eval(&zu, true)?;
        last_tag = tag;
        let a = if tag == 's' { 1.0 } else { alpha };
        // Agreement of the l1 merit with the QP's prediction: the filter
        // may accept a step the model predicted badly (a fall in `f` bought
        // with a rise in violation), and such steps must not widen the
        // region. A prediction at round-off level says nothing either way.
        let ratio = (phi0 - phi_acc) / (a * pred).max(1e-300);
        let vague = pred <= 1e-8 * phi0.abs().max(1.0);
        if !vague {
            if a < 1.0 {
                delta = shrunk(delta, a * step_inf);
            } else if ratio < TR_SHRINK_RATIO {
                delta = shrunk(delta, 0.5 * step_inf);
            } else if step_inf >= 0.99 * delta {
                delta = (2.0 * delta).min(TR_MAX);
            }
        }
        if restoration {
            resto_steps += 1;
            let v = viol1(&nlp.c, &bd.clo, &bd.chi);
            if v <= 0.9 * resto_start_viol || v <= opts.tol || resto_steps >= 50 {
                restoration = false;
                filter = Filter::new(v, theta_tiny);
                lam.iter_mut().for_each(|v| *v = 0.0);
                mu.iter_mut().for_each(|v| *v = 0.0);
                penalty = 0.0;
            }
        } else {
            for i in 0..m {
                lam[i] += a * (lam_qp[i] - lam[i]);
            }
            for j in 0..n {
                mu[j] += a * (mu_qp[j] - mu[j]);
            }
        }
        let _ = c0.len();
    }
    // Non-converged: return the best iterate.
    let mut final_res = residuals(&nlp, &z, &lam, &mu, &bd, &mut work);
    if !matches!(
        status,
        Status::Optimal | Status::Acceptable | Status::LocallyInfeasible
    ) {
        if let Some((score, bz, bl, bm)) = best {
            if score < final_res.primal.max(final_res.dual).max(final_res.compl) {
                zu = bz;
                lam = bl;
                mu = bm;
                z = zu.iter().zip(&d).map(|(z, d)| z / d).collect();
                nlp.eval(&zu, true)?;
                final_res = residuals(&nlp, &z, &lam, &mu, &bd, &mut work);
            }
        }
    }
    if opts.verbose {
        eprintln!(
            "status {:?}: objective {:+.10e}, {} iterations, {} QP iterations, {:.3} s ({:.3} s in QPs; {} active-set solves in {:.3} s, {} handed to clarabel: inertia/inaccurate/inconsistent/unsettled {:?})",
            status,
            nlp.f_raw,
            iter,
            qp_total,
            start.elapsed().as_secs_f64(),
            qp.time + eqp.as_ref().map_or(0.0, |e| e.time),
            qp.active_solves,
            qp.active_time,
            qp.fallbacks,
            qp.active_set_fails()
        );
    }
    Ok(build_solution(
        model,
        &nlp,
        &zu,
        &lam,
        status,
        iter,
        qp_total,
        final_res,
        opts.scheme,
        start,
    ))
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn build_solution(
    model: &dyn crate::Model,
    nlp: &Nlp,
    zu: &[f64],
    lam: &[f64],
    status: Status,
    iterations: usize,
    qp_iterations: usize,
    residuals: Residuals,
    scheme: Scheme,
    start: Instant,
) -> Solution {
    let lay = &nlp.lay;
    let np = lay.np;
    let statics = zu[lay.p_off..lay.p_off + np].to_vec();
    // Unscaled multipliers: λ = λ̃ r / σ.
    let lu = |i: usize| lam[i] * nlp.rcon[i] / nlp.fscale;
    let mut phases = Vec::new();
    for (k, pl) in lay.phases.iter().enumerate() {
        let dm = pl.dims;
        let (nx, nu) = (dm.nx, dm.nu);
        let (t0, tf) = (zu[pl.t0], zu[pl.tf]);
        let nn = pl.nnodes();
        let t: Vec<f64> = pl.grid.tau.iter().map(|tau| t0 + (tf - t0) * tau).collect();
        let x: Vec<Vec<f64>> = (0..nn)
            .map(|j| zu[pl.x_off[j]..pl.x_off[j] + nx].to_vec())
            .collect();
        let mut u: Vec<Vec<f64>> = (0..nn)
            .map(|j| {
                if pl.u_off[j] != usize::MAX {
                    zu[pl.u_off[j]..pl.u_off[j] + nu].to_vec()
                } else {
                    vec![0.0; nu]
                }
            })
            .collect();
        let mut xdot: Vec<Vec<f64>> = (0..nn)
            .map(|j| {
                if pl.grid.eval[j] {
                    nlp.node_outputs(k, j)[..nx].to_vec()
                } else {
                    vec![0.0; nx]
                }
            })
            .collect();
        if matches!(scheme, Scheme::Radau { .. }) && nn >= 2 {
            let iv = &pl.grid.interval_nodes;
            let a = iv[iv.len() - 2];
            colloc::radau_extrapolate_u(&t, &mut u, a, nn - 1);
            let mut v = Vec::with_capacity(dm.nv(np));
            v.extend_from_slice(&x[nn - 1]);
            v.extend_from_slice(&u[nn - 1]);
            v.extend_from_slice(&statics);
            v.push(tf);
            let mut out = vec![0.0; dm.nc()];
            if model.continuous(k, &v, &mut out).is_ok() && out.iter().all(|v| v.is_finite()) {
                xdot[nn - 1] = out[..nx].to_vec();
            } else {
                xdot[nn - 1] = xdot[nn - 2].clone();
            }
        }
        let defect_multipliers = (0..pl.grid.defects.len())
            .map(|g| (0..nx).map(|r| lu(pl.defect_row0 + g * nx + r)).collect())
            .collect();
        phases.push(PhaseSolution {
            scheme,
            t,
            x,
            u,
            xdot,
            integrals: zu[pl.q_off..pl.q_off + dm.nint].to_vec(),
            t0,
            tf,
            interval_nodes: pl.grid.interval_nodes.clone(),
            defect_multipliers,
        });
    }
    Solution {
        status,
        objective: nlp.f_raw,
        phases,
        statics,
        iterations,
        qp_iterations,
        residuals,
        endpoint_multipliers: (0..lay.nb).map(|i| lu(lay.endpoint_row0 + i)).collect(),
        wall: start.elapsed(),
    }
}
