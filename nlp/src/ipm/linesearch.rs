//! The filter line search of the interior point (Wächter & Biegler 2006,
//! §2.3–2.4) with second-order corrections, and the update of the iterate
//! by an accepted step. In restoration the trial points are judged by the
//! Armijo condition on the restoration objective instead of the filter.

use crate::solver::{dot, unscale, FilterParams, Verdict};

use super::barrier::{barrier, frac_bound, kappa_sigma, norm1, resid};
use super::{Ipm, GAMMA_ALPHA, KAPPA_SOC, MAX_SOC};

/// An accepted second-order correction: `dx`, `ds`, `dy` and its step length.
type SocStep = (Vec<f64>, Vec<f64>, Vec<f64>, f64);

/// The outcome of a line search from the current iterate, whose
/// violation `theta` and merit `phi0` the filter may be augmented with.
pub(super) struct Search {
    pub(super) theta: f64,
    pub(super) phi0: f64,
    pub(super) accepted: Option<Accepted>,
}

/// An accepted trial step.
pub(super) struct Accepted {
    alpha: f64,
    /// Accepted by sufficient decrease: augment the filter.
    h_type: bool,
    /// Iteration-log tag (`' '`, `'r'` restoration, `'s'` second-order
    /// correction, `'t'` negligible step).
    tag: char,
    soc: Option<SocStep>,
}

impl Ipm<'_> {
    /// The objective part of the merit at a trial point with residual
    /// `rr`: `f`, or `ρ/2 ‖c̃‖²` in restoration.
    fn fobj(&self, rr: &[f64]) -> f64 {
        if self.resto {
            let mut v = 0.0;
            for i in 0..self.m {
                v += 0.5 * self.rho_r * rr[i] * rr[i];
            }
            v
        } else {
            self.nlp.f
        }
    }

    /// Evaluate the trial point `(xt, st_s)`: its violation `θ = ‖c̃‖₁`
    /// and merit `φ` (barrier included), `None` on an evaluation error or
    /// a non-finite value. Leaves the trial's `c̃` in `rt`.
    fn trial(&mut self) -> Option<(f64, f64)> {
        unscale(&self.xt, &self.d, &mut self.zt);
        if self.nlp.eval(&self.zt, false).is_err() {
            return None;
        }
        resid(&self.nlp.c, &self.st_s, &self.st, &mut self.rt);
        let th = norm1(&self.rt);
        let ph = self.fobj(&self.rt) + barrier(&self.xt, &self.st_s, &self.st, self.mu_k);
        if th.is_finite() && ph.is_finite() {
            Some((th, ph))
        } else {
            None
        }
    }

    /// Backtracking from the fraction-to-the-boundary step along
    /// `(dx, ds)`, with second-order corrections after a rejected first
    /// trial; a negligible step is taken whole (and cuts `μ`).
    pub(super) fn line_search(&mut self) -> Search {
        let p = FilterParams::IPOPT;
        let (n, m) = (self.n, self.m);
        let (resto, rho_r, mu_k) = (self.resto, self.rho_r, self.mu_k);
        let amax = self.fraction_to_boundary();
        let theta = norm1(&self.r);
        let bar0 = barrier(&self.it.x, &self.it.s, &self.st, mu_k);
        let phi0 = self.fobj(&self.r) + bar0;
        let mut gphi_d = dot(&self.gphi, &self.dx);
        for i in 0..m {
            if self.st.ineq(i) {
                let gs = if resto { -rho_r * self.r[i] } else { 0.0 };
                gphi_d += (gs + self.gbar_s[i]) * self.ds[i];
            }
        }
        let (it, dx, ds) = (&self.it, &self.dx, &self.ds);
        let tiny = (0..n).all(|j| dx[j].abs() <= 1e-15 * (1.0 + it.x[j].abs()))
            && (0..m).all(|i| ds[i].abs() <= 1e-15 * (1.0 + it.s[i].abs()));
        let alpha_min = if resto {
            1e-12
        } else if gphi_d < 0.0 {
            GAMMA_ALPHA
                * p.gamma_theta
                    .min(p.gamma_phi * theta / -gphi_d)
                    .min(p.delta * theta.powf(p.s_theta) / (-gphi_d).powf(p.s_phi))
        } else {
            GAMMA_ALPHA * p.gamma_theta
        };
        let alpha_min = alpha_min.max(1e-14);
        let mut alpha = amax;
        let mut accepted = false;
        let mut h_type = false;
        let mut tag = if resto { 'r' } else { ' ' };
        let mut soc = None;
        if tiny && !resto {
            accepted = true;
            self.force_mu_down = true;
            for j in 0..n {
                self.xt[j] = self.it.x[j] + alpha * self.dx[j];
            }
            for i in 0..m {
                self.st_s[i] = self.it.s[i] + alpha * self.ds[i];
            }
            if self.trial().is_none() {
                accepted = false;
            }
            tag = 't';
        }
        let mut first = true;
        while !accepted && alpha >= alpha_min {
            for j in 0..n {
                self.xt[j] = self.it.x[j] + alpha * self.dx[j];
            }
            for i in 0..m {
                self.st_s[i] = if self.st.active[i] && !self.st.eq[i] {
                    self.it.s[i] + alpha * self.ds[i]
                } else {
                    self.it.s[i]
                };
            }
            if let Some((th, ph)) = self.trial() {
                if resto {
                    if ph
                        <= phi0 + p.eta_phi.max(1e-4) * alpha * gphi_d.min(0.0) + 1e-14 * phi0.abs()
                    {
                        accepted = true;
                    }
                } else {
                    match self.filter.accept(theta, phi0, th, ph, alpha, gphi_d) {
                        Verdict::Reject => {}
                        Verdict::Armijo => accepted = true,
                        Verdict::Decrease => {
                            accepted = true;
                            h_type = true;
                        }
                    }
                }
                // Second-order correction after a rejected first trial.
                if !accepted && first && !resto && th >= theta {
                    if let Some((step, verdict)) =
                        self.second_order_correction(alpha, th, theta, phi0, gphi_d)
                    {
                        accepted = true;
                        h_type = verdict == Verdict::Decrease;
                        tag = 's';
                        soc = Some(step);
                        break;
                    }
                }
            }
            first = false;
            if accepted {
                break;
            }
            alpha *= 0.5;
        }
        Search {
            theta,
            phi0,
            accepted: accepted.then_some(Accepted {
                alpha,
                h_type,
                tag,
                soc,
            }),
        }
    }

    /// Up to [`MAX_SOC`] second-order corrections after the rejected trial
    /// at step `alpha` with violation `th` (from `theta`, `phi0`): the
    /// step for the constraint residual `α c̃ + c̃(trial)`, accumulated while
    /// the violation falls by [`KAPPA_SOC`]; the accepted correction and
    /// the filter's verdict on it.
    fn second_order_correction(
        &mut self,
        alpha: f64,
        th: f64,
        theta: f64,
        phi0: f64,
        gphi_d: f64,
    ) -> Option<(SocStep, Verdict)> {
        let (n, m, tau) = (self.n, self.m, self.tau);
        let mut c_soc: Vec<f64> = (0..m).map(|i| alpha * self.r[i] + self.rt[i]).collect();
        let mut theta_old = th;
        for _p in 0..MAX_SOC {
            let st = &self.st;
            for i in 0..m {
                self.rhs[n + i] = if st.eq[i] {
                    -c_soc[i]
                } else if st.active[i] {
                    -c_soc[i] - self.r_s[i] / self.sig_s[i]
                } else {
                    0.0
                };
            }
            let rel = self.kkt.solve(&self.rhs, &mut self.sol, &self.dcr, 3, 1);
            if !rel.is_finite() || rel > 1e-6 {
                break;
            }
            let (it, st, sol) = (&self.it, &self.st, &self.sol);
            let sdx = sol[..n].to_vec();
            let sds: Vec<f64> = (0..m)
                .map(|i| {
                    if st.ineq(i) {
                        (sol[n + i] - self.r_s[i]) / self.sig_s[i]
                    } else {
                        0.0
                    }
                })
                .collect();
            let mut asoc: f64 = 1.0;
            for j in 0..n {
                asoc = frac_bound(
                    it.x[j], sdx[j], st.xl[j], st.xu[j], st.hl[j], st.hu[j], tau, asoc,
                );
            }
            for i in 0..m {
                if st.ineq(i) {
                    asoc = frac_bound(
                        it.s[i], sds[i], st.cl[i], st.cu[i], st.sl[i], st.su[i], tau, asoc,
                    );
                }
            }
            for j in 0..n {
                self.xt[j] = self.it.x[j] + asoc * sdx[j];
            }
            for i in 0..m {
                self.st_s[i] = self.it.s[i] + asoc * sds[i];
            }
            let (th2, ph2) = self.trial()?;
            let verdict = self.filter.accept(theta, phi0, th2, ph2, 1.0, gphi_d);
            if verdict != Verdict::Reject {
                let sdy: Vec<f64> = (0..m)
                    .map(|i| {
                        if self.st.active[i] {
                            self.sol[n + i]
                        } else {
                            -self.it.y[i]
                        }
                    })
                    .collect();
                return Some(((sdx, sds, sdy, asoc), verdict));
            }
            if th2 > KAPPA_SOC * theta_old {
                break;
            }
            theta_old = th2;
            for i in 0..m {
                c_soc[i] = asoc * c_soc[i] + self.rt[i];
            }
        }
        None
    }

    /// Take the accepted step (a second-order correction replaces the
    /// whole primal-dual step), with the bound-multiplier steps from it and
    /// the `κ_Σ` safeguard; augment the filter after an h-type step.
    pub(super) fn accept_step(
        &mut self,
        step: Accepted,
        theta: f64,
        phi0: f64,
    ) -> Result<(), crate::SolveError> {
        let (n, m, mu_k, tau, resto) = (self.n, self.m, self.mu_k, self.tau, self.resto);
        self.resto_stall = 0;
        self.feas_fail = 0;
        if step.h_type && !resto {
            self.filter.augment(theta, phi0);
        }
        let Ipm {
            nlp,
            it,
            st,
            d,
            zu,
            dx,
            ds,
            dyy,
            bsteps,
            ..
        } = self;
        let (sdx, sds, sdy, a): (&[f64], &[f64], &[f64], f64) = match &step.soc {
            Some((sx, ss, sy, a)) => (sx, ss, sy, *a),
            None => (&dx[..], &ds[..], &dyy[..], step.alpha),
        };
        let az = bsteps.compute(it, st, mu_k, sdx, sds, tau);
        let (dzl, dzu, dvl, dvu) = (&bsteps.zl, &bsteps.zu, &bsteps.vl, &bsteps.vu);
        for j in 0..n {
            it.x[j] += a * sdx[j];
        }
        for i in 0..m {
            if st.ineq(i) {
                it.s[i] += a * sds[i];
            }
        }
        if resto {
            // y is the linearised residual in restoration; the multipliers of
            // the original problem are re-estimated when it ends.
        } else {
            for i in 0..m {
                it.y[i] += a * sdy[i];
            }
        }
        for j in 0..n {
            if st.hl[j] {
                it.zl[j] += az * dzl[j];
                let g = it.x[j] - st.xl[j];
                it.zl[j] = kappa_sigma(it.zl[j], mu_k, g);
            }
            if st.hu[j] {
                it.zu[j] += az * dzu[j];
                let g = st.xu[j] - it.x[j];
                it.zu[j] = kappa_sigma(it.zu[j], mu_k, g);
            }
        }
        for i in 0..m {
            if st.sl[i] {
                it.vl[i] += az * dvl[i];
                let g = it.s[i] - st.cl[i];
                it.vl[i] = kappa_sigma(it.vl[i], mu_k, g);
            }
            if st.su[i] {
                it.vu[i] += az * dvu[i];
                let g = st.cu[i] - it.s[i];
                it.vu[i] = kappa_sigma(it.vu[i], mu_k, g);
            }
        }
        unscale(&it.x, d, zu);
        nlp.eval(zu, true)?;
        for i in 0..m {
            if !st.active[i] {
                it.s[i] = nlp.c[i];
            }
        }
        self.last_alpha = a;
        self.last_tag = step.tag;
        Ok(())
    }
}
