//! The barrier problem's pieces: the classification of variables and rows
//! ([`Sets`]), the primal-dual [`Iterate`], the barrier terms and their
//! gradients, the residual `c̃` of the constraints, fraction to the
//! boundary, the optimality error `E_μ` and the bound-multiplier steps.

use crate::nlp::Nlp;
use crate::solver::{norm_inf, Bounds};
use crate::sparse::at_mul_add;

use super::{BIG, BOUND_FRAC, BOUND_PUSH, KAPPA_D, KAPPA_SIGMA, S_MAX};

/// IPOPT's κ_Σ safeguard: a bound multiplier `z` on a gap `g` is kept
/// within a factor κ_Σ of the primal-dual value `μ / g`.
pub(super) fn kappa_sigma(z: f64, mu: f64, g: f64) -> f64 {
    z.min(KAPPA_SIGMA * mu / g).max(mu / (KAPPA_SIGMA * g))
}

/// Variable and row classification (scaled bounds).
pub(super) struct Sets {
    pub(super) fixed: Vec<bool>,
    pub(super) xl: Vec<f64>,
    pub(super) xu: Vec<f64>,
    pub(super) hl: Vec<bool>,
    pub(super) hu: Vec<bool>,
    /// Equality rows.
    pub(super) eq: Vec<bool>,
    /// Inequality rows with a finite lower / upper bound.
    pub(super) sl: Vec<bool>,
    pub(super) su: Vec<bool>,
    /// Rows in the KKT matrix (all but inequality rows without finite bounds).
    pub(super) active: Vec<bool>,
    pub(super) cl: Vec<f64>,
    pub(super) cu: Vec<f64>,
}

impl Sets {
    pub(super) fn new(bd: &Bounds, fixed: &[bool]) -> Sets {
        let n = bd.vlo.len();
        let m = bd.clo.len();
        let fin = |v: f64| v.is_finite() && v.abs() < BIG;
        let hl: Vec<bool> = (0..n).map(|j| !fixed[j] && fin(bd.vlo[j])).collect();
        let hu: Vec<bool> = (0..n).map(|j| !fixed[j] && fin(bd.vhi[j])).collect();
        let eq: Vec<bool> = (0..m)
            .map(|i| bd.clo[i] == bd.chi[i] && fin(bd.clo[i]))
            .collect();
        let sl: Vec<bool> = (0..m).map(|i| !eq[i] && fin(bd.clo[i])).collect();
        let su: Vec<bool> = (0..m).map(|i| !eq[i] && fin(bd.chi[i])).collect();
        let active = (0..m).map(|i| eq[i] || sl[i] || su[i]).collect();
        Sets {
            fixed: fixed.to_vec(),
            xl: bd.vlo.clone(),
            xu: bd.vhi.clone(),
            hl,
            hu,
            eq,
            sl,
            su,
            active,
            cl: bd.clo.clone(),
            cu: bd.chi.clone(),
        }
    }
    pub(super) fn ineq(&self, i: usize) -> bool {
        !self.eq[i] && self.active[i]
    }
}

/// Primal-dual iterate.
#[derive(Clone)]
pub(super) struct Iterate {
    pub(super) x: Vec<f64>,
    pub(super) s: Vec<f64>,
    pub(super) y: Vec<f64>,
    pub(super) zl: Vec<f64>,
    pub(super) zu: Vec<f64>,
    pub(super) vl: Vec<f64>,
    pub(super) vu: Vec<f64>,
}

/// Barrier gradient of the bounds of `x` (and `s`), with IPOPT's `κ_d`
/// damping of single bounds.
pub(super) fn bar_grad(x: f64, lo: f64, hi: f64, hl: bool, hu: bool, mu: f64) -> f64 {
    let mut g = 0.0;
    if hl {
        g -= mu / (x - lo);
    }
    if hu {
        g += mu / (hi - x);
    }
    if hl && !hu {
        g += KAPPA_D * mu;
    }
    if hu && !hl {
        g -= KAPPA_D * mu;
    }
    g
}

pub(super) fn bar_value(x: f64, lo: f64, hi: f64, hl: bool, hu: bool, mu: f64) -> f64 {
    let mut v = 0.0;
    if hl {
        v -= mu * (x - lo).ln();
    }
    if hu {
        v -= mu * (hi - x).ln();
    }
    if hl && !hu {
        v += KAPPA_D * mu * (x - lo);
    }
    if hu && !hl {
        v += KAPPA_D * mu * (hi - x);
    }
    v
}

/// Residual `c̃` of the constraints of the barrier problem: `c_E − b`,
/// `c_I − s`, 0 for free rows.
pub(super) fn resid(c: &[f64], s: &[f64], st: &Sets, out: &mut [f64]) {
    for i in 0..c.len() {
        out[i] = if st.eq[i] {
            c[i] - st.cl[i]
        } else if st.active[i] {
            c[i] - s[i]
        } else {
            0.0
        };
    }
}

pub(super) fn norm1(v: &[f64]) -> f64 {
    v.iter().map(|x| x.abs()).sum()
}

/// Barrier function of the bounds of `x` and `s`.
pub(super) fn barrier(it_x: &[f64], it_s: &[f64], st: &Sets, mu: f64) -> f64 {
    let mut v = 0.0;
    for j in 0..it_x.len() {
        if st.hl[j] || st.hu[j] {
            v += bar_value(it_x[j], st.xl[j], st.xu[j], st.hl[j], st.hu[j], mu);
        }
    }
    for i in 0..it_s.len() {
        if st.ineq(i) {
            v += bar_value(it_s[i], st.cl[i], st.cu[i], st.sl[i], st.su[i], mu);
        }
    }
    v
}

/// Push `v` into the interior of `[lo, hi]` (IPOPT's bound_push/bound_frac).
pub(super) fn push_interior(v: f64, lo: f64, hi: f64, hl: bool, hu: bool) -> f64 {
    match (hl, hu) {
        (true, true) => {
            let pl = (BOUND_PUSH * lo.abs().max(1.0)).min(BOUND_FRAC * (hi - lo));
            let pu = (BOUND_PUSH * hi.abs().max(1.0)).min(BOUND_FRAC * (hi - lo));
            v.max(lo + pl).min(hi - pu)
        }
        (true, false) => v.max(lo + BOUND_PUSH * lo.abs().max(1.0)),
        (false, true) => v.min(hi - BOUND_PUSH * hi.abs().max(1.0)),
        (false, false) => v,
    }
}

/// Largest `α ∈ (0, 1]` with `v + α dv ≥ (1 − τ)(v − lo) + lo` (lower) and
/// the same for the upper bound.
#[allow(clippy::too_many_arguments)]
pub(super) fn frac_bound(
    v: f64,
    dv: f64,
    lo: f64,
    hi: f64,
    hl: bool,
    hu: bool,
    tau: f64,
    a: f64,
) -> f64 {
    let mut a = a;
    if hl && dv < 0.0 {
        a = a.min(-tau * (v - lo) / dv);
    }
    if hu && dv > 0.0 {
        a = a.min(tau * (hi - v) / dv);
    }
    a
}

pub(super) fn frac_pos(v: f64, dv: f64, tau: f64, a: f64) -> f64 {
    if dv < 0.0 {
        a.min(-tau * v / dv)
    } else {
        a
    }
}

/// The optimality error of the barrier problem at `mu` (IPOPT's scaled
/// `E_μ`) and its parts.
pub(super) struct Err3 {
    /// Scaled complementarity.
    pub(super) compl: f64,
    pub(super) e: f64,
}

pub(super) fn opt_error(
    nlp: &Nlp,
    it: &Iterate,
    st: &Sets,
    r: &[f64],
    gl: &mut [f64],
    mu: f64,
    obj: f64,
) -> Err3 {
    let n = it.x.len();
    let m = it.y.len();
    for j in 0..n {
        gl[j] = obj * nlp.grad[j];
    }
    at_mul_add(&nlp.jac, &it.y, gl);
    let mut dual: f64 = 0.0;
    let mut compl: f64 = 0.0;
    let mut zsum = 0.0;
    let mut nz = 0usize;
    for j in 0..n {
        if st.fixed[j] {
            continue;
        }
        dual = dual.max((gl[j] - it.zl[j] + it.zu[j]).abs());
        if st.hl[j] {
            compl = compl.max(((it.x[j] - st.xl[j]) * it.zl[j] - mu).abs());
            zsum += it.zl[j];
            nz += 1;
        }
        if st.hu[j] {
            compl = compl.max(((st.xu[j] - it.x[j]) * it.zu[j] - mu).abs());
            zsum += it.zu[j];
            nz += 1;
        }
    }
    for i in 0..m {
        if !st.ineq(i) {
            continue;
        }
        dual = dual.max((-it.y[i] - it.vl[i] + it.vu[i]).abs());
        if st.sl[i] {
            compl = compl.max(((it.s[i] - st.cl[i]) * it.vl[i] - mu).abs());
            zsum += it.vl[i];
            nz += 1;
        }
        if st.su[i] {
            compl = compl.max(((st.cu[i] - it.s[i]) * it.vu[i] - mu).abs());
            zsum += it.vu[i];
            nz += 1;
        }
    }
    let ysum = norm1(&it.y);
    let sd = S_MAX.max((ysum + zsum) / ((m + nz).max(1) as f64)) / S_MAX;
    let sc = S_MAX.max(zsum / (nz.max(1) as f64)) / S_MAX;
    let primal = norm_inf(r);
    let (dual, compl) = (dual / sd, compl / sc);
    Err3 {
        compl,
        e: dual.max(primal).max(compl),
    }
}

/// Primal-dual steps of the bound multipliers (buffers of one solve).
pub(super) struct BoundSteps {
    pub(super) zl: Vec<f64>,
    pub(super) zu: Vec<f64>,
    pub(super) vl: Vec<f64>,
    pub(super) vu: Vec<f64>,
}

impl BoundSteps {
    pub(super) fn new(n: usize, m: usize) -> BoundSteps {
        BoundSteps {
            zl: vec![0.0; n],
            zu: vec![0.0; n],
            vl: vec![0.0; m],
            vu: vec![0.0; m],
        }
    }

    /// The steps for the primal step `(dx, ds)`; returns their
    /// fraction-to-the-boundary step length. A multiplier `v` of a bound
    /// with gap `g` whose gap changes by `dg` steps by `μ/g − v − v·dg/g`.
    pub(super) fn compute(
        &mut self,
        it: &Iterate,
        st: &Sets,
        mu: f64,
        dx: &[f64],
        ds: &[f64],
        tau: f64,
    ) -> f64 {
        let step = |v: f64, g: f64, dg: f64| mu / g - v - v / g * dg;
        let mut az: f64 = 1.0;
        for j in 0..it.x.len() {
            if st.hl[j] {
                self.zl[j] = step(it.zl[j], it.x[j] - st.xl[j], dx[j]);
                az = frac_pos(it.zl[j], self.zl[j], tau, az);
            }
            if st.hu[j] {
                self.zu[j] = step(it.zu[j], st.xu[j] - it.x[j], -dx[j]);
                az = frac_pos(it.zu[j], self.zu[j], tau, az);
            }
        }
        for i in 0..it.s.len() {
            if st.sl[i] {
                self.vl[i] = step(it.vl[i], it.s[i] - st.cl[i], ds[i]);
                az = frac_pos(it.vl[i], self.vl[i], tau, az);
            }
            if st.su[i] {
                self.vu[i] = step(it.vu[i], st.cu[i] - it.s[i], -ds[i]);
                az = frac_pos(it.vu[i], self.vu[i], tau, az);
            }
        }
        az
    }
}

/// `mu = z_U − z_L` in the sign convention of the crate's residuals.
pub(super) fn bound_mult(it: &Iterate) -> Vec<f64> {
    it.zu.iter().zip(&it.zl).map(|(u, l)| u - l).collect()
}
