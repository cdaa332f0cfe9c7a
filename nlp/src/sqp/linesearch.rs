//! The line search of an SQP iteration (filter or l1 merit, with a
//! second-order correction), what follows a failed one, and the update of
//! the iterate, the trust region and the multipliers by an accepted step.

use clarabel::solver::SolverStatus;

use crate::qp::QpData;
use crate::solver::{residuals, unscale, viol1, Filter, Verdict};
use crate::sparse::a_mul_add;
use crate::{SolveError, Status};

use super::{shrunk, trial_merit, Merit, QpStep, Search, Sqp, ETA, TR_MAX, TR_SHRINK_RATIO};

impl Sqp<'_> {
    /// The trial `z + Δ` clamped into the bounds, evaluated: its merit and
    /// violation.
    pub(super) fn trial(
        &mut self,
        dx: &[f64],
        alpha: f64,
        nu: f64,
        obj: f64,
    ) -> Result<(f64, f64), SolveError> {
        for j in 0..self.n {
            self.zt[j] = (self.z[j] + alpha * dx[j]).clamp(self.bd.vlo[j], self.bd.vhi[j]);
        }
        unscale(&self.zt, &self.d, &mut self.ztu);
        trial_merit(&mut self.nlp, &self.ztu, &self.bd, nu, obj)
    }

    /// Backtracking along the QP step, judged by the filter (outside
    /// restoration, with [`LineSearch::Filter`]) or by the l1 merit's
    /// Armijo test (which accepts too, as an f-type step); a second-order
    /// correction after a rejected full step.
    pub(super) fn line_search(&mut self, step: &QpStep, merit: &Merit, obj: f64) -> Search {
        let (m, restoration, elastic) = (self.m, self.restoration, step.elastic);
        let Merit {
            gdx,
            nu,
            pred,
            phi0,
            ..
        } = *merit;
        let v0 = step.v0;
        self.jdx.iter_mut().for_each(|v| *v = 0.0);
        a_mul_add(&self.nlp.jac, &self.dx, &mut self.jdx);
        let mut alpha = 1.0;
        let mut accepted = false;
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
        let filtered = self.use_filter && !restoration;
        let f_cur = self.nlp.f;
        let mut f_type = false;
        let dx = std::mem::take(&mut self.dx);
        while alpha >= 1e-10 {
            match self.trial(&dx, alpha, nu, obj) {
                Ok((phi, th)) => {
                    // The merit's Armijo test accepts too (as an f-type
                    // step): near a solution the filter's margins are below
                    // round-off, and a step the l1 merit likes is safe.
                    let merit_ok = phi <= phi0 - ETA * alpha * pred + tol_phi;
                    let ok = if filtered {
                        let verdict = self.filter.accept(v0, f_cur, th, self.nlp.f, alpha, gdx);
                        f_type = verdict != Verdict::Decrease;
                        verdict != Verdict::Reject || merit_ok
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
                            self.c_soc[i] = self.nlp.c[i] - self.jdx[i];
                        }
                        let data = QpData {
                            p: &self.nlp.hess,
                            jac: &self.nlp.jac,
                            grad: &self.nlp.grad,
                            c: &self.c_soc,
                            z: &self.z,
                            con_lo: &self.bd.clo,
                            con_hi: &self.bd.chi,
                            var_lo: &self.tr_lo,
                            var_hi: &self.tr_hi,
                            obj,
                            rho: self.rho,
                            al_rho: 0.0,
                        };
                        let sq = if elastic {
                            self.eqp.as_mut()
                        } else {
                            Some(&mut self.qp)
                        };
                        let mut soc_dx = None;
                        if let Some(sq) = sq {
                            if let Ok(out) = sq.solve(&data, true) {
                                self.qp_total += out.iters;
                                self.last_qp += out.iters;
                                if matches!(
                                    out.status,
                                    SolverStatus::Solved | SolverStatus::AlmostSolved
                                ) {
                                    soc_dx = Some(sq.dx.clone());
                                }
                            }
                        }
                        if let Some(sdx) = soc_dx {
                            if let Ok((phi, th)) = self.trial(&sdx, 1.0, nu, obj) {
                                let merit_ok = phi <= phi0 - ETA * pred + tol_phi;
                                let ok = if filtered {
                                    let verdict =
                                        self.filter.accept(v0, f_cur, th, self.nlp.f, 1.0, gdx);
                                    f_type = verdict != Verdict::Decrease;
                                    verdict != Verdict::Reject || merit_ok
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
                Err(e) => last_err = Some(e),
            }
            alpha *= 0.5;
        }
        self.dx = dx;
        Search {
            accepted,
            alpha,
            phi_acc,
            tag,
            f_type,
            f_cur,
            last_err,
        }
    }

    /// After a failed line search: in restoration the solve ends; at a
    /// point with nothing left to gain it ends converged; at a feasible
    /// point retry with the convexified Hessian and more regularisation (a
    /// few times); otherwise enter restoration. `Some(status)` ends the
    /// solve.
    pub(super) fn step_rejected(
        &mut self,
        step: &QpStep,
        merit: &Merit,
        last_err: Option<SolveError>,
    ) -> Result<Option<Status>, SolveError> {
        let opts = self.opts;
        let Merit {
            pred, phi0, vinf, ..
        } = *merit;
        // Restore the current point's values.
        self.nlp.eval(&self.zu, true)?;
        if self.restoration {
            if let Some(e) = last_err {
                return Err(e);
            }
            return Ok(Some(if vinf > opts.tol {
                Status::LocallyInfeasible
            } else {
                Status::NumericalFailure
            }));
        }
        if pred <= 1e-14 * phi0.abs().max(1.0) && vinf <= opts.acceptable_tol {
            // Nothing left to gain: we are as converged as we can get.
            let r = residuals(
                &self.nlp,
                &self.z,
                &self.lam_qp,
                &self.mu_qp,
                &self.bd,
                &mut self.work,
            );
            self.lam.copy_from_slice(&self.lam_qp);
            self.mu.copy_from_slice(&self.mu_qp);
            return Ok(Some(if r.primal.max(r.dual).max(r.compl) <= opts.tol {
                Status::Optimal
            } else if r.primal.max(r.dual).max(r.compl) <= opts.acceptable_tol {
                Status::Acceptable
            } else {
                Status::NumericalFailure
            }));
        }
        if vinf <= opts.tol && self.stuck < 3 {
            // Feasible already: restoration (which also forgets the
            // multipliers) cannot help. Retry with the convexified
            // Hessian and more regularisation instead.
            self.stuck += 1;
            self.skip_exact = self.skip_exact.max(self.exact_backoff);
            self.reg = (self.reg * 100.0).max(1e-6);
            self.delta = shrunk(self.delta, 0.25 * step.step_inf);
            self.last_tag = 'f';
            return Ok(None);
        }
        self.enter_restoration(step.v0);
        Ok(None)
    }

    /// Take the accepted step: augment the filter after an h-type step,
    /// adapt the trust region to the agreement of the merit with the QP's
    /// prediction, leave restoration when the violation fell enough, step
    /// the multipliers.
    pub(super) fn accept_step(
        &mut self,
        step: &QpStep,
        merit: &Merit,
        search: &Search,
    ) -> Result<(), SolveError> {
        let (n, m) = (self.n, self.m);
        let opts = self.opts;
        let Merit { pred, phi0, .. } = *merit;
        let (v0, step_inf, tag) = (step.v0, step.step_inf, search.tag);
        self.stuck = 0;
        if self.use_filter && !self.restoration && !search.f_type {
            self.filter.augment(v0, search.f_cur);
        }
        self.z.copy_from_slice(&self.zt);
        self.zu.copy_from_slice(&self.ztu);
        self.nlp.eval(&self.zu, true)?;
        self.last_tag = tag;
        let a = if tag == 's' { 1.0 } else { search.alpha };
        // Agreement of the l1 merit with the QP's prediction: the filter
        // may accept a step the model predicted badly (a fall in `f` bought
        // with a rise in violation), and such steps must not widen the
        // region. A prediction at round-off level says nothing either way.
        let ratio = (phi0 - search.phi_acc) / (a * pred).max(1e-300);
        let vague = pred <= 1e-8 * phi0.abs().max(1.0);
        if !vague {
            if a < 1.0 {
                self.delta = shrunk(self.delta, a * step_inf);
            } else if ratio < TR_SHRINK_RATIO {
                self.delta = shrunk(self.delta, 0.5 * step_inf);
            } else if step_inf >= 0.99 * self.delta {
                self.delta = (2.0 * self.delta).min(TR_MAX);
            }
        }
        if self.restoration {
            self.resto_steps += 1;
            let v = viol1(&self.nlp.c, &self.bd.clo, &self.bd.chi);
            if v <= 0.9 * self.resto_start_viol || v <= opts.tol || self.resto_steps >= 50 {
                self.restoration = false;
                self.filter = Filter::new(self.filter_params, v).with_round_off(self.theta_tiny);
                self.lam.iter_mut().for_each(|v| *v = 0.0);
                self.mu.iter_mut().for_each(|v| *v = 0.0);
                self.penalty = 0.0;
            }
        } else {
            for i in 0..m {
                self.lam[i] += a * (self.lam_qp[i] - self.lam[i]);
            }
            for j in 0..n {
                self.mu[j] += a * (self.mu_qp[j] - self.mu[j]);
            }
        }
        Ok(())
    }
}
