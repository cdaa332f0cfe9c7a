//! The QP step of an SQP iteration (the ordinary QP with the exact or the
//! convexified Hessian inside the trust region, the elastic QP) and the
//! l1 merit the line search measures it with.

use clarabel::solver::SolverStatus;

use crate::qp::{Qp, QpData};
use crate::solver::{dot, norm_inf, viol1};
use crate::sparse::quad_upper;
use crate::SolveError;

use super::{
    drop_trust_multipliers, region_scale, trust_box, Merit, QpStep, Sqp, AL_RHO, REG_MIN, TR_LIFT,
    TR_MAX,
};

impl Sqp<'_> {
    /// The QP step: the exact-Hessian QP with the augmented-Lagrangian
    /// term, falling back to the convexified Hessian (negative curvature
    /// along the step, clarabel's failure), lifting the trust region once
    /// when the QP is inconsistent inside it, and the elastic QP when the
    /// linearisation is inconsistent (always in restoration, with weight
    /// `obj = 0` on the objective).
    pub(super) fn qp_step(&mut self, obj: f64) -> Result<QpStep, SolveError> {
        let restoration = self.restoration;
        let mut qp_it = 0usize;
        let v0 = viol1(&self.nlp.c, &self.bd.clo, &self.bd.chi);
        let mut lin_viol = 0.0;
        trust_box(
            &self.z,
            &self.bd,
            self.delta,
            &mut self.tr_lo,
            &mut self.tr_hi,
        );
        let (mut got, elastic, tried_exact) = if restoration {
            (false, true, false)
        } else {
            self.ordinary_qp(&mut qp_it)?
        };
        let exact_used = !self.nlp.convexify;
        if tried_exact {
            if exact_used {
                self.exact_backoff = 1;
            } else {
                self.skip_exact = self.exact_backoff;
                self.exact_backoff = (2 * self.exact_backoff).min(8);
            }
        }
        self.nlp.convexify = true;
        if elastic {
            if let Some(v) = self.elastic_qp(obj, exact_used, &mut qp_it)? {
                got = true;
                lin_viol = v;
            }
        }
        self.qp_total += qp_it;
        self.last_qp = qp_it;
        drop_trust_multipliers(&mut self.mu_qp, &self.bd, &self.tr_lo, &self.tr_hi);
        // The step in the region's (relative) units.
        let step_inf = self
            .dx
            .iter()
            .zip(&self.z)
            .fold(0.0f64, |m, (d, z)| m.max(d.abs() / region_scale(*z)));
        Ok(QpStep {
            got,
            elastic,
            v0,
            lin_viol,
            step_inf,
        })
    }

    /// The ordinary QP (outside restoration): up to six attempts, the
    /// exact Hessian first unless it failed recently; `(got, elastic,
    /// tried_exact)`: a step was found (it is in `dx`, `lam_qp`, `mu_qp`),
    /// the elastic QP is needed, the exact Hessian was tried.
    pub(super) fn ordinary_qp(
        &mut self,
        qp_it: &mut usize,
    ) -> Result<(bool, bool, bool), SolveError> {
        let Sqp {
            nlp,
            bd,
            z,
            zu,
            lam,
            reg,
            skip_exact,
            delta,
            tr_lo,
            tr_hi,
            qp,
            dx,
            lam_qp,
            mu_qp,
            ..
        } = self;
        let mut elastic = false;
        let mut got = false;
        let mut lifted = false;
        let mut exact = AL_RHO > 0.0 && *skip_exact == 0;
        *skip_exact = skip_exact.saturating_sub(1);
        let tried_exact = exact;
        for _attempt in 0..6 {
            nlp.convexify = !exact;
            nlp.hessian(zu, lam, 1.0, *reg)?;
            let data = QpData {
                p: &nlp.hess,
                jac: &nlp.jac,
                grad: &nlp.grad,
                c: &nlp.c,
                z,
                con_lo: &bd.clo,
                con_hi: &bd.chi,
                var_lo: tr_lo,
                var_hi: tr_hi,
                obj: 1.0,
                rho: 0.0,
                al_rho: if exact { AL_RHO } else { 0.0 },
            };
            let out = qp.solve(&data, false).map_err(SolveError::Invalid)?;
            *qp_it += out.iters;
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
                    trust_box(z, bd, wide, tr_lo, tr_hi);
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
                    *reg = (*reg * 100.0).max(1e-4);
                }
            }
        }
        if got {
            dx.copy_from_slice(&qp.dx);
            lam_qp.copy_from_slice(&qp.lam);
            mu_qp.copy_from_slice(&qp.mu);
            *reg = (*reg / 10.0).max(REG_MIN);
        } else if !elastic {
            elastic = true;
        }
        Ok((got, elastic, tried_exact))
    }

    /// The elastic QP (slacks on the rows weighted by `ρ`; in restoration
    /// the violation alone, `obj = 0`, with the Gauss–Newton Hessian): the
    /// linearisation's violation `Σ slacks` when it was solved (the step is
    /// in `dx`, `lam_qp`, `mu_qp`).
    pub(super) fn elastic_qp(
        &mut self,
        obj: f64,
        exact_used: bool,
        qp_it: &mut usize,
    ) -> Result<Option<f64>, SolveError> {
        let restoration = self.restoration;
        let Sqp {
            nlp,
            bd,
            z,
            zu,
            lam,
            reg,
            tr_lo,
            tr_hi,
            rows,
            eqp,
            dx,
            lam_qp,
            mu_qp,
            penalty,
            rho,
            ..
        } = self;
        if restoration {
            nlp.hessian(zu, lam, 0.0, reg.max(1e-6))?;
        } else {
            if exact_used {
                nlp.hessian(zu, lam, 1.0, *reg)?;
            }
            *rho = rho.max(10.0 * *penalty).max(10.0 * norm_inf(lam));
        }
        let data = QpData {
            p: &nlp.hess,
            jac: &nlp.jac,
            grad: &nlp.grad,
            c: &nlp.c,
            z,
            con_lo: &bd.clo,
            con_hi: &bd.chi,
            var_lo: tr_lo,
            var_hi: tr_hi,
            obj,
            rho: if restoration { 1.0 } else { *rho },
            al_rho: 0.0,
        };
        if eqp.is_none() {
            *eqp = Some(Qp::new(rows, &data, true, false).map_err(SolveError::Invalid)?);
        }
        let e = eqp
            .as_mut()
            .ok_or_else(|| SolveError::Invalid("elastic QP".into()))?;
        let out = e.solve(&data, false).map_err(SolveError::Invalid)?;
        *qp_it += out.iters;
        if matches!(
            out.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ) {
            dx.copy_from_slice(&e.dx);
            lam_qp.copy_from_slice(&e.lam);
            mu_qp.copy_from_slice(&e.mu);
            Ok(Some(e.slack_sum))
        } else {
            Ok(None)
        }
    }

    /// The l1 merit of the line search, with the penalty raised so that the
    /// QP step is a descent direction (a weight 1 on the violation in
    /// restoration).
    pub(super) fn merit(&mut self, step: &QpStep, obj: f64, vinf: f64) -> Merit {
        let nlp = &self.nlp;
        let pred_viol = step.v0 - step.lin_viol;
        let gdx = obj * dot(&nlp.grad, &self.dx);
        let dpd = quad_upper(&nlp.hess, &self.dx);
        let nu = if self.restoration {
            1.0
        } else {
            let lmax = 1.01 * norm_inf(&self.lam_qp);
            let mut nu = self.penalty.max(lmax);
            if pred_viol > 0.0 {
                nu = nu.max((gdx + 0.5 * dpd) / (0.5 * pred_viol));
            }
            self.penalty = nu;
            nu
        };
        let pred = (-(gdx + 0.5 * dpd) + nu * pred_viol).max(0.0);
        let phi0 = obj * self.nlp.f + nu * step.v0;
        Merit {
            gdx,
            nu,
            pred,
            phi0,
            vinf,
        }
    }
}
