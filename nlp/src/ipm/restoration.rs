//! Feasibility restoration of the interior point: entered when the line
//! search fails away from feasibility; the same barrier machinery on the
//! least-squares problem `min ρ/2 ‖c̃(z, s)‖² + ζ/2 ‖z − z_R‖²`
//! (Gauss–Newton). It returns to the main algorithm when the filter takes
//! the point (or the point is feasible to the acceptable tolerance), and
//! ends `LocallyInfeasible` at a stationary point of the violation that is
//! not feasible.

use crate::solver::{norm_inf, unscale};
use crate::sparse::at_mul_add;
use crate::{SolveError, Status};

use super::barrier::{barrier, norm1, resid};
use super::{Ipm, KAPPA_EPS, KAPPA_MU, MU_R_FACTOR, THETA_MU};

impl Ipm<'_> {
    /// After a failed line search from `(theta, phi0)`: in restoration,
    /// reduce `μ_R` (three failures in a row end the solve); at a feasible
    /// point, re-estimate the multipliers and forget the filter (a few
    /// times); otherwise enter restoration. `Some(status)` ends the solve.
    pub(super) fn step_rejected(
        &mut self,
        theta: f64,
        phi0: f64,
    ) -> Result<Option<Status>, SolveError> {
        // Restore the current point's values.
        unscale(&self.it.x, &self.d, &mut self.zu);
        self.nlp.eval(&self.zu, true)?;
        if self.resto {
            self.resto_stall += 1;
            if self.resto_stall >= 3 {
                let th_inf = norm_inf(&self.r);
                return Ok(Some(if th_inf > self.tol {
                    Status::LocallyInfeasible
                } else {
                    Status::NumericalFailure
                }));
            }
            self.mu_r = (self.mu_r * 0.1).max(self.mu_min);
            self.last_tag = 'r';
            self.last_alpha = 0.0;
            return Ok(None);
        }
        // At a feasible point restoration cannot help: the multipliers
        // are poor (the step is no descent direction of φ). Re-estimate
        // them, forget the filter and retry (a few times).
        if norm_inf(&self.r) <= self.opts.tol && self.feas_fail < 3 {
            self.feas_fail += 1;
            if let Some(y) = self.ls_mult() {
                self.it.y = y;
            }
            self.filter.clear();
            self.last_tag = 'f';
            self.last_alpha = 0.0;
            return Ok(None);
        }
        self.enter_restoration(theta, phi0);
        Ok(None)
    }

    /// Enter restoration from `(theta, phi0)` (which the filter takes):
    /// `μ_R = max(μ_min, min(μ, MU_R_FACTOR ‖c̃‖∞))`, `ρ = 1/‖c̃‖∞`.
    fn enter_restoration(&mut self, theta: f64, phi0: f64) {
        self.filter.augment(theta, phi0);
        self.resto = true;
        self.resto_theta0 = theta;
        self.resto_its = 0;
        self.resto_stall = 0;
        let r_inf = norm_inf(&self.r);
        self.mu_r = self.mu_min.max(self.mu.min(MU_R_FACTOR * r_inf));
        self.rho_r = 1.0 / r_inf.max(1e-8);
        self.last_tag = 'R';
        self.last_alpha = 0.0;
    }

    /// After an accepted restoration step: return to the main algorithm
    /// when the violation fell by 10 % and the filter takes the point (or
    /// it is feasible), end `LocallyInfeasible` at a stationary point of
    /// the violation, reduce `μ_R` when the restoration barrier problem is
    /// solved well enough. `Some(status)` ends the solve.
    pub(super) fn restoration_progress(&mut self) -> Option<Status> {
        let (n, m) = (self.n, self.m);
        let opts = self.opts;
        self.resto_its += 1;
        resid(&self.nlp.c, &self.it.s, &self.st, &mut self.r);
        let th = norm1(&self.r);
        let ph = self.nlp.f + barrier(&self.it.x, &self.it.s, &self.st, self.mu);
        // Back to the main algorithm when the filter takes the point,
        // or when the point is feasible to the acceptable tolerance:
        // the filter's entries from before restoration can dominate
        // every nearly feasible point once the restoration has raised
        // the objective (CETSP team3_300: 300 restoration iterations at
        // θ∞ ≈ 1e-7 that the filter never let back); then the filter is
        // forgotten.
        let feasible = self.resto_its >= 3
            && norm_inf(&self.r)
                <= opts
                    .acceptable_tol
                    .min(1e-2 * self.resto_theta0.max(opts.tol));
        if th <= 0.9 * self.resto_theta0 && (self.filter.acceptable(th, ph) || feasible) {
            if !self.filter.acceptable(th, ph) {
                self.filter.clear();
            }
            self.resto = false;
            self.it.y = self.ls_mult().unwrap_or_else(|| vec![0.0; m]);
            self.last_tag = 'R';
            return None;
        }
        // Stationary point of the violation that is not feasible.
        let (it, st, r) = (&self.it, &self.st, &self.r);
        let mut rr: Vec<f64> = r.iter().map(|v| self.rho_r * v).collect();
        for i in 0..m {
            if !st.active[i] {
                rr[i] = 0.0;
            }
        }
        let mut g = vec![0.0; n];
        at_mul_add(&self.nlp.jac, &rr, &mut g);
        let mut stat: f64 = 0.0;
        for j in 0..n {
            if !st.fixed[j] {
                stat = stat.max((g[j] - it.zl[j] + it.zu[j]).abs());
            }
        }
        for i in 0..m {
            if st.ineq(i) {
                stat = stat.max((-rr[i] - it.vl[i] + it.vu[i]).abs());
            }
        }
        let mu_r = self.mu_r;
        let mut cerr: f64 = 0.0;
        for j in 0..n {
            if st.hl[j] {
                cerr = cerr.max(((it.x[j] - st.xl[j]) * it.zl[j] - mu_r).abs());
            }
            if st.hu[j] {
                cerr = cerr.max(((st.xu[j] - it.x[j]) * it.zu[j] - mu_r).abs());
            }
        }
        for i in 0..m {
            if st.sl[i] {
                cerr = cerr.max(((it.s[i] - st.cl[i]) * it.vl[i] - mu_r).abs());
            }
            if st.su[i] {
                cerr = cerr.max(((st.cu[i] - it.s[i]) * it.vu[i] - mu_r).abs());
            }
        }
        let th_inf = norm_inf(r);
        let mu_min = self.mu_min;
        if th_inf > opts.acceptable_tol && mu_r <= 10.0 * mu_min && stat <= 1e-6 * th_inf.max(1.0) {
            return Some(Status::LocallyInfeasible);
        }
        // The restoration barrier problem is solved well enough: reduce μ_R.
        if stat.max(cerr) <= KAPPA_EPS * mu_r && mu_r > mu_min {
            self.mu_r = mu_min.max((KAPPA_MU * mu_r).min(mu_r.powf(THETA_MU)));
        }
        if self.resto_its >= 500 {
            return Some(Status::NumericalFailure);
        }
        None
    }
}
