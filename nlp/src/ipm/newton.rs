//! The Newton step of the interior point: the reduced KKT system of the
//! barrier problem (or of the restoration problem), its factorisation with
//! inertia correction (IPOPT §3.1), and the least-squares multiplier
//! estimate.

use crate::kkt::{Fact, Kkt};
use crate::solver::{norm_inf, unscale};
use crate::sparse::at_mul_add;

use super::barrier::{bar_grad, frac_bound};
use super::{
    Ipm, DC_STATIC, DW_0, DW_MAX, DW_MIN, DW_STATIC, KW_MINUS, KW_PLUS, KW_PLUS_BAR, MULT_INIT_MAX,
};
use crate::SolveError;

impl Ipm<'_> {
    /// Least-squares multipliers:
    /// `[[I, Jᵀ], [J, −δ]] [w; y] = [−(∇f − z_L + z_U); 0]`; `None` when the
    /// system is singular or the estimate exceeds [`MULT_INIT_MAX`].
    pub(super) fn ls_mult(&mut self) -> Option<Vec<f64>> {
        let (n, m) = (self.n, self.m);
        let Ipm {
            nlp,
            it,
            st,
            kkt,
            rhs,
            sol,
            nfact,
            ..
        } = self;
        let ones = vec![1.0; n];
        let dys: Vec<f64> = (0..m)
            .map(|i| if st.eq[i] { DC_STATIC } else { 1.0 })
            .collect();
        kkt.fill(None, &nlp.jac, &st.fixed, &st.active, &ones, &dys);
        *nfact += 1;
        if kkt.factor() != Fact::Correct {
            return None;
        }
        for j in 0..n {
            rhs[j] = if st.fixed[j] {
                0.0
            } else {
                -(nlp.grad[j] - it.zl[j] + it.zu[j])
            };
        }
        for i in 0..m {
            rhs[n + i] = 0.0;
        }
        let zero = vec![0.0; n + m];
        let rel = kkt.solve(rhs, sol, &zero, 2, 1);
        if !rel.is_finite() || rel > 1e-6 {
            return None;
        }
        let y: Vec<f64> = (0..m)
            .map(|i| if st.active[i] { sol[n + i] } else { 0.0 })
            .collect();
        if norm_inf(&y) > MULT_INIT_MAX {
            None
        } else {
            Some(y)
        }
    }

    /// The matrix diagonals and the right-hand side of the reduced KKT
    /// system at the current iterate, for the barrier parameter `mu_k`: the
    /// barrier problem, or in restoration the Gauss–Newton system of
    /// `ρ/2 ‖c̃‖²` damped by `ζ = min(√μ_R, 0.01)`.
    pub(super) fn newton_system(&mut self) -> Result<(), SolveError> {
        let (n, m) = (self.n, self.m);
        let (resto, rho_r, mu_k) = (self.resto, self.rho_r, self.mu_k);
        let zeta = if resto {
            self.mu_r.sqrt().min(1e-2)
        } else {
            0.0
        };
        let Ipm {
            nlp,
            it,
            st,
            d,
            zu,
            rhs,
            dcr,
            sig_x,
            dyv,
            sig_s,
            r_s,
            r,
            gphi,
            jtr,
            jty,
            rr,
            ycur,
            gbar_s,
            ..
        } = self;
        if !resto {
            unscale(&it.x, d, zu);
            nlp.hessian(zu, &it.y, 1.0, 0.0)?;
        }
        // Gradient of the barrier function (objective part) in x; in
        // restoration ∇(½‖r‖²) = Jᵀ r, carried by the constraint block of
        // the KKT system; ζ only damps the Gauss–Newton matrix
        // (Levenberg–Marquardt), so that a fixed point is a stationary
        // point of the violation itself.
        jtr.fill(0.0);
        if resto {
            gphi.fill(0.0);
            for i in 0..m {
                rr[i] = if st.active[i] { rho_r * r[i] } else { 0.0 };
            }
            at_mul_add(&nlp.jac, rr, jtr);
        } else {
            gphi.copy_from_slice(&nlp.grad);
        }
        for j in 0..n {
            if st.fixed[j] {
                gphi[j] = 0.0;
                continue;
            }
            gphi[j] += bar_grad(it.x[j], st.xl[j], st.xu[j], st.hl[j], st.hu[j], mu_k);
            let mut sg = 0.0;
            if st.hl[j] {
                sg += it.zl[j] / (it.x[j] - st.xl[j]);
            }
            if st.hu[j] {
                sg += it.zu[j] / (st.xu[j] - it.x[j]);
            }
            sig_x[j] = sg + zeta + DW_STATIC;
            dcr[j] = -DW_STATIC;
        }
        // y used in the right-hand side (0 in restoration: there `y` is the
        // linearised residual itself).
        if resto {
            ycur.fill(0.0);
        } else {
            ycur.copy_from_slice(&it.y);
        }
        let dbase = if resto { 1.0 / rho_r } else { 0.0 };
        gbar_s.fill(0.0);
        for i in 0..m {
            if st.eq[i] {
                dyv[i] = dbase + DC_STATIC;
                dcr[n + i] = DC_STATIC;
            } else if st.active[i] {
                let mut sg = 0.0;
                if st.sl[i] {
                    sg += it.vl[i] / (it.s[i] - st.cl[i]);
                }
                if st.su[i] {
                    sg += it.vu[i] / (st.cu[i] - it.s[i]);
                }
                sig_s[i] = sg;
                gbar_s[i] = bar_grad(it.s[i], st.cl[i], st.cu[i], st.sl[i], st.su[i], mu_k);
                r_s[i] = -ycur[i] + gbar_s[i];
                dyv[i] = dbase + 1.0 / sg + DC_STATIC;
                dcr[n + i] = DC_STATIC;
            } else {
                dyv[i] = 1.0;
                dcr[n + i] = 0.0;
            }
        }
        // Right-hand side.
        jty.fill(0.0);
        at_mul_add(&nlp.jac, ycur, jty);
        for j in 0..n {
            rhs[j] = if st.fixed[j] {
                0.0
            } else {
                -(gphi[j] + jty[j])
            };
            gphi[j] += jtr[j];
        }
        for i in 0..m {
            rhs[n + i] = if st.eq[i] {
                -r[i]
            } else if st.active[i] {
                -r[i] - r_s[i] / sig_s[i]
            } else {
                0.0
            };
        }
        Ok(())
    }

    /// Factor the KKT matrix and solve for the step, increasing the primal
    /// regularisation `δ_w` until the inertia is right (IPOPT §3.1: start
    /// at `δ_w⁰` or `κ_w⁻ δ_w^last`, grow by `κ̄_w⁺` the first time and by
    /// `κ_w⁺` after); false when `δ_w` exceeds its maximum.
    pub(super) fn factor_with_inertia_correction(&mut self) -> bool {
        let resto = self.resto;
        let Ipm {
            nlp,
            st,
            kkt,
            rhs,
            sol,
            dcr,
            sig_x,
            dyv,
            dw_last,
            ..
        } = self;
        let hv: Option<&[f64]> = (!resto).then_some(nlp.hess.nzval.as_slice());
        let try_fact = |kkt: &mut Kkt, dw: f64, sol: &mut [f64], nf: &mut usize| -> bool {
            kkt.fill(hv, &nlp.jac, &st.fixed, &st.active, sig_x, dyv);
            if dw > 0.0 {
                kkt.shift_primal(dw, &st.fixed);
            }
            *nf += 1;
            if kkt.factor() != Fact::Correct {
                return false;
            }
            let rel = kkt.solve(rhs, sol, dcr, 3, 1);
            rel.is_finite() && rel <= 1e-6
        };
        let mut nf = 0usize;
        let mut dw = 0.0;
        let mut ok = try_fact(kkt, 0.0, sol, &mut nf);
        if !ok {
            dw = if *dw_last == 0.0 {
                DW_0
            } else {
                DW_MIN.max(KW_MINUS * *dw_last)
            };
            loop {
                if try_fact(kkt, dw, sol, &mut nf) {
                    *dw_last = dw;
                    ok = true;
                    break;
                }
                dw *= if *dw_last == 0.0 {
                    KW_PLUS_BAR
                } else {
                    KW_PLUS
                };
                if dw > DW_MAX {
                    break;
                }
            }
        }
        self.nfact += nf;
        self.last_nf = nf;
        self.last_dw = if ok { dw } else { 0.0 };
        ok
    }

    /// The primal-dual step `(dx, ds, dy)` from the KKT solution.
    pub(super) fn take_step_from_solution(&mut self) {
        let (n, m) = (self.n, self.m);
        let Ipm {
            it,
            st,
            sol,
            dx,
            ds,
            dyy,
            r_s,
            sig_s,
            ..
        } = self;
        dx.copy_from_slice(&sol[..n]);
        for i in 0..m {
            // Main mode: the solution is the step `dy`; restoration: `y = 0`
            // there, so it is the linearised residual (not used as a step).
            dyy[i] = if st.active[i] { sol[n + i] } else { -it.y[i] };
            ds[i] = if st.ineq(i) {
                (sol[n + i] - r_s[i]) / sig_s[i]
            } else {
                0.0
            };
        }
    }

    /// The largest step in `(0, 1]` along `(dx, ds)` that keeps the
    /// fraction `τ` of every gap (fraction to the boundary).
    pub(super) fn fraction_to_boundary(&self) -> f64 {
        let (it, st, tau) = (&self.it, &self.st, self.tau);
        let (dx, ds) = (&self.dx, &self.ds);
        let mut amax: f64 = 1.0;
        for j in 0..self.n {
            amax = frac_bound(
                it.x[j], dx[j], st.xl[j], st.xu[j], st.hl[j], st.hu[j], tau, amax,
            );
        }
        for i in 0..self.m {
            if st.ineq(i) {
                amax = frac_bound(
                    it.s[i], ds[i], st.cl[i], st.cu[i], st.sl[i], st.su[i], tau, amax,
                );
            }
        }
        amax
    }
}
