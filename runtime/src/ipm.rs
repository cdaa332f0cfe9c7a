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

// Index loops over several parallel arrays read best in numerical code.
#![allow(clippy::needless_range_loop)]

use std::time::Instant;

use crate::kkt::{Fact, Kkt};
use crate::nlp::Nlp;
use crate::sparse::{a_mul_add, at_mul_add};
use crate::sqp::{build_solution, residuals, Bounds, Stopping, Work};
use crate::transcribe::{initial_point, layout};
use crate::{Residuals, Solution, SolveError, SolveOptions, Status};

/// IPOPT's κ_Σ safeguard: a bound multiplier `z` on a gap `g` is kept
/// within a factor κ_Σ of the primal-dual value `μ / g`.
fn kappa_sigma(z: f64, mu: f64, g: f64) -> f64 {
    z.min(KAPPA_SIGMA * mu / g).max(mu / (KAPPA_SIGMA * g))
}

/// A bound at or beyond this magnitude is infinite (IPOPT's 1e19).
const BIG: f64 = 1e19;
// Barrier and line-search constants of IPOPT.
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
const GAMMA_THETA: f64 = 1e-5;
const GAMMA_PHI: f64 = 1e-8;
const GAMMA_ALPHA: f64 = 0.05;
const DELTA_SWITCH: f64 = 1.0;
const S_THETA: f64 = 1.1;
const S_PHI: f64 = 2.3;
const ETA_PHI: f64 = 1e-8;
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

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The filter of (θ, φ) pairs (already shifted by the margins).
struct Filter {
    pairs: Vec<(f64, f64)>,
}

impl Filter {
    fn acceptable(&self, th: f64, ph: f64) -> bool {
        !self.pairs.iter().any(|&(t, p)| th >= t && ph >= p)
    }
    fn augment(&mut self, th: f64, ph: f64) {
        let (t, p) = ((1.0 - GAMMA_THETA) * th, ph - GAMMA_PHI * th);
        self.pairs.retain(|&(a, b)| !(a >= t && b >= p));
        self.pairs.push((t, p));
    }
}

/// Variable and row classification (scaled bounds).
struct Sets {
    fixed: Vec<bool>,
    xl: Vec<f64>,
    xu: Vec<f64>,
    hl: Vec<bool>,
    hu: Vec<bool>,
    /// Equality rows.
    eq: Vec<bool>,
    /// Inequality rows with a finite lower / upper bound.
    sl: Vec<bool>,
    su: Vec<bool>,
    /// Rows in the KKT matrix (all but inequality rows without finite bounds).
    active: Vec<bool>,
    cl: Vec<f64>,
    cu: Vec<f64>,
}

impl Sets {
    fn new(bd: &Bounds, fixed: &[bool]) -> Sets {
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
    fn ineq(&self, i: usize) -> bool {
        !self.eq[i] && self.active[i]
    }
}

/// An accepted second-order correction: `dx`, `ds`, `dy` and its step length.
type SocStep = (Vec<f64>, Vec<f64>, Vec<f64>, f64);

/// Primal-dual iterate.
#[derive(Clone)]
struct Iterate {
    x: Vec<f64>,
    s: Vec<f64>,
    y: Vec<f64>,
    zl: Vec<f64>,
    zu: Vec<f64>,
    vl: Vec<f64>,
    vu: Vec<f64>,
}

/// Barrier gradient of the bounds of `x` (and `s`), with IPOPT's `κ_d`
/// damping of single bounds.
fn bar_grad(x: f64, lo: f64, hi: f64, hl: bool, hu: bool, mu: f64) -> f64 {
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

fn bar_value(x: f64, lo: f64, hi: f64, hl: bool, hu: bool, mu: f64) -> f64 {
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
fn resid(c: &[f64], s: &[f64], st: &Sets, out: &mut [f64]) {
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

fn norm1(v: &[f64]) -> f64 {
    v.iter().map(|x| x.abs()).sum()
}

fn norm_inf(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// Barrier function of the bounds of `x` and `s`.
fn barrier(it_x: &[f64], it_s: &[f64], st: &Sets, mu: f64) -> f64 {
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
fn push_interior(v: f64, lo: f64, hi: f64, hl: bool, hu: bool) -> f64 {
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
fn frac_bound(v: f64, dv: f64, lo: f64, hi: f64, hl: bool, hu: bool, tau: f64, a: f64) -> f64 {
    let mut a = a;
    if hl && dv < 0.0 {
        a = a.min(-tau * (v - lo) / dv);
    }
    if hu && dv > 0.0 {
        a = a.min(tau * (hi - v) / dv);
    }
    a
}

fn frac_pos(v: f64, dv: f64, tau: f64, a: f64) -> f64 {
    if dv < 0.0 {
        a.min(-tau * v / dv)
    } else {
        a
    }
}

/// The optimality error of the barrier problem at `mu` (IPOPT's scaled
/// `E_μ`) and its parts.
struct Err3 {
    /// Scaled complementarity.
    compl: f64,
    e: f64,
}

fn opt_error(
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

fn unscale(x: &[f64], d: &[f64], out: &mut [f64]) {
    for ((o, z), d) in out.iter_mut().zip(x).zip(d) {
        *o = z * d;
    }
}

/// Primal-dual steps of the bound multipliers (buffers of one solve).
struct BoundSteps {
    zl: Vec<f64>,
    zu: Vec<f64>,
    vl: Vec<f64>,
    vu: Vec<f64>,
}

impl BoundSteps {
    fn new(n: usize, m: usize) -> BoundSteps {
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
    fn compute(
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
fn bound_mult(it: &Iterate) -> Vec<f64> {
    it.zu.iter().zip(&it.zl).map(|(u, l)| u - l).collect()
}

pub(crate) fn solve(model: &dyn crate::Model, opts: &SolveOptions) -> Result<Solution, SolveError> {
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
    {
        for j in 0..n {
            if st.hl[j] {
                st.xl[j] -= relax * st.xl[j].abs().max(1.0);
            }
            if st.hu[j] {
                st.xu[j] += relax * st.xu[j].abs().max(1.0);
            }
        }
    }
    let tol = opts.tol;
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
    let mut kkt = Kkt::new(&nlp.hess, &nlp.jac).map_err(SolveError::Invalid)?;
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
    let mut rhs = vec![0.0; nn];
    let mut sol = vec![0.0; nn];
    let mut dcr = vec![0.0; n + m];
    let mut sig_x = vec![0.0; n];
    let mut dyv = vec![0.0; m];
    let mut sig_s = vec![0.0; m];
    let mut r_s = vec![0.0; m];
    let mut gl = vec![0.0; n];
    let mut r = vec![0.0; m];
    let mut rt = vec![0.0; m];
    let mut jdx = vec![0.0; m];
    let mut xt = vec![0.0; n];
    let mut st_s = vec![0.0; m];
    let mut zt = vec![0.0; n];
    let mut dx = vec![0.0; n];
    let mut ds = vec![0.0; m];
    let mut dyy = vec![0.0; m];
    let mut work = Work { gl: vec![0.0; n] };
    // Per-iteration buffers of the step computation.
    let (mut gphi, mut jtr, mut jty) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut rr, mut ycur, mut gbar_s) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    let mut nfact = 0usize;

    // Least-squares multipliers: [[I, Jᵀ], [J, −δ]] [w; y] = [−(∇f − z_L + z_U); 0].
    let ls_mult = |nlp: &Nlp,
                   it: &Iterate,
                   kkt: &mut Kkt,
                   rhs: &mut Vec<f64>,
                   sol: &mut Vec<f64>,
                   nfact: &mut usize|
     -> Option<Vec<f64>> {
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
    };
    if let Some(y) = ls_mult(&nlp, &it, &mut kkt, &mut rhs, &mut sol, &mut nfact) {
        it.y = y;
    }

    let mut mu = MU_INIT;
    let mu_min = (tol / 10.0).clamp(1e-12, 1e-9);
    resid(&nlp.c, &it.s, &st, &mut r);
    let theta0 = norm1(&r);
    let theta_max = 1e4 * theta0.max(1.0);
    let theta_min = 1e-4 * theta0.max(1.0);
    let mut filter = Filter { pairs: Vec::new() };
    let mut bsteps = BoundSteps::new(n, m);
    let mut dw_last = 0.0f64;
    let mut iter = 0usize;
    let mut last_alpha = 0.0;
    let mut last_dw: f64 = 0.0;
    let mut last_nf = 0usize;
    let mut last_tag = ' ';
    let mut stopping = Stopping::default();
    // (max residual, primal residual, iterate) of the best iterate outside
    // restoration.
    let mut best: Option<(f64, f64, Iterate)> = None;
    let mut force_mu_down = false;
    // Restoration state.
    let mut resto = false;
    let mut resto_theta0 = 0.0;
    let mut resto_its = 0usize;
    let mut mu_r = 0.0;
    let mut resto_stall = 0usize;
    // Weight of the violation in restoration, `ρ/2 ‖c̃‖²` (1/‖c̃‖∞ at entry,
    // so that the barrier does not dominate near feasibility).
    let mut rho_r = 1.0;
    // Consecutive line-search failures at a feasible point.
    let mut feas_fail = 0usize;
    let status;
    loop {
        resid(&nlp.c, &it.s, &st, &mut r);
        let lam_b = bound_mult(&it);
        let mut res: Residuals = residuals(&nlp, &it.x, &it.y, &lam_b, &bd, &mut work);
        let e0 = opt_error(&nlp, &it, &st, &r, &mut gl, 0.0, 1.0);
        // The crate's complementarity measure assumes exactly zero
        // multipliers on inactive sides; report the interior point's own.
        res.compl = e0.compl;
        if let Some(p) = &opts.progress {
            (p.0)(&crate::Iterate {
                algorithm: "interior point",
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
                    "iter    objective    inf_pr   inf_du   compl   lg(rg) alpha    qp   time[s] lg(mu)"
                );
            }
            eprintln!(
                "{:4}{} {:+.7e} {:.2e} {:.2e} {:.2e} {:5.1} {:.2e} {:4} {:8.3} {:5.1}",
                iter,
                last_tag,
                nlp.f_raw,
                res.primal,
                res.dual,
                res.compl,
                if last_dw > 0.0 {
                    last_dw.log10()
                } else {
                    -99.0
                },
                last_alpha,
                last_nf,
                start.elapsed().as_secs_f64(),
                if resto { mu_r } else { mu }.log10()
            );
        }
        let score = res.primal.max(res.dual).max(res.compl);
        if !resto && best.as_ref().is_none_or(|b| score < b.0) {
            best = Some((score, res.primal, it.clone()));
        }
        if !resto && e0.e <= tol {
            status = Status::Optimal;
            break;
        }
        let acceptable = !resto && e0.e <= opts.acceptable_tol;
        let feasible = !resto && res.primal <= opts.acceptable_tol;
        if stopping.stalled(feasible, nlp.f_raw, res.dual, opts) {
            status = Status::Acceptable;
            break;
        }
        if let Some(s) = stopping.check(acceptable, acceptable, iter, start, opts) {
            status = s;
            break;
        }
        iter += 1;
        // ---- barrier parameter ---------------------------------------------
        // Not in the first iteration: in the bound-scaled variables every
        // gap is at most 1, so with `z = 1` the barrier error test passes at
        // the starting point where IPOPT's (unscaled) one does not; cutting
        // μ there costs steering (trapezoidal, N = 200) 100 iterations
        // instead of 11.
        if !resto {
            loop {
                let em = opt_error(&nlp, &it, &st, &r, &mut gl, mu, 1.0);
                if mu > mu_min && iter > 1 && (em.e <= KAPPA_EPS * mu || force_mu_down) {
                    force_mu_down = false;
                    mu = (tol / 10.0).max((KAPPA_MU * mu).min(mu.powf(THETA_MU)));
                    mu = mu.max(mu_min);
                    filter.pairs.clear();
                } else {
                    break;
                }
            }
        }
        let mu_k = if resto { mu_r } else { mu };
        let tau = TAU_MIN.max(1.0 - mu_k);
        let zeta = if resto { mu_r.sqrt().min(1e-2) } else { 0.0 };
        // ---- Newton system ----------------------------------------------------
        if !resto {
            unscale(&it.x, &d, &mut zu);
            nlp.hessian(&zu, &it.y, 1.0, 0.0)?;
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
            at_mul_add(&nlp.jac, &rr, &mut jtr);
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
        at_mul_add(&nlp.jac, &ycur, &mut jty);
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
        // ---- factorisation with inertia correction ---------------------------
        let hv: Option<&[f64]> = (!resto).then_some(nlp.hess.nzval.as_slice());
        let try_fact = |kkt: &mut Kkt, dw: f64, sol: &mut [f64], nf: &mut usize| -> bool {
            kkt.fill(hv, &nlp.jac, &st.fixed, &st.active, &sig_x, &dyv);
            if dw > 0.0 {
                kkt.shift_primal(dw, &st.fixed);
            }
            *nf += 1;
            if kkt.factor() != Fact::Correct {
                return false;
            }
            let rel = kkt.solve(&rhs, sol, &dcr, 3, 1);
            rel.is_finite() && rel <= 1e-6
        };
        let mut nf = 0usize;
        let mut dw = 0.0;
        let mut ok = try_fact(&mut kkt, 0.0, &mut sol, &mut nf);
        if !ok {
            dw = if dw_last == 0.0 {
                DW_0
            } else {
                DW_MIN.max(KW_MINUS * dw_last)
            };
            loop {
                if try_fact(&mut kkt, dw, &mut sol, &mut nf) {
                    dw_last = dw;
                    ok = true;
                    break;
                }
                dw *= if dw_last == 0.0 { KW_PLUS_BAR } else { KW_PLUS };
                if dw > DW_MAX {
                    break;
                }
            }
        }
        nfact += nf;
        last_nf = nf;
        last_dw = if ok { dw } else { 0.0 };
        if !ok {
            status = Status::NumericalFailure;
            break;
        }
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
        // ---- fraction to the boundary -----------------------------------------
        let mut amax: f64 = 1.0;
        for j in 0..n {
            amax = frac_bound(
                it.x[j], dx[j], st.xl[j], st.xu[j], st.hl[j], st.hu[j], tau, amax,
            );
        }
        for i in 0..m {
            if st.ineq(i) {
                amax = frac_bound(
                    it.s[i], ds[i], st.cl[i], st.cu[i], st.sl[i], st.su[i], tau, amax,
                );
            }
        }
        // ---- line search ----------------------------------------------------------
        let theta = norm1(&r);
        let bar0 = barrier(&it.x, &it.s, &st, mu_k);
        let fobj = |nlp: &Nlp, x: &[f64], rr: &[f64]| -> f64 {
            if resto {
                let mut v = 0.0;
                let _ = x;
                for i in 0..m {
                    v += 0.5 * rho_r * rr[i] * rr[i];
                }
                v
            } else {
                nlp.f
            }
        };
        let phi0 = fobj(&nlp, &it.x, &r) + bar0;
        let mut gphi_d = dot(&gphi, &dx);
        for i in 0..m {
            if st.ineq(i) {
                let gs = if resto { -rho_r * r[i] } else { 0.0 };
                gphi_d += (gs + gbar_s[i]) * ds[i];
            }
        }
        let tiny = (0..n).all(|j| dx[j].abs() <= 1e-15 * (1.0 + it.x[j].abs()))
            && (0..m).all(|i| ds[i].abs() <= 1e-15 * (1.0 + it.s[i].abs()));
        let alpha_min = if resto {
            1e-12
        } else if gphi_d < 0.0 {
            GAMMA_ALPHA
                * GAMMA_THETA
                    .min(GAMMA_PHI * theta / -gphi_d)
                    .min(DELTA_SWITCH * theta.powf(S_THETA) / (-gphi_d).powf(S_PHI))
        } else {
            GAMMA_ALPHA * GAMMA_THETA
        };
        let alpha_min = alpha_min.max(1e-14);
        jdx.iter_mut().for_each(|v| *v = 0.0);
        a_mul_add(&nlp.jac, &dx, &mut jdx);
        let mut alpha = amax;
        let mut accepted = false;
        let mut h_type = false;
        let mut tag = if resto { 'r' } else { ' ' };
        let mut soc_dx: Option<SocStep> = None;
        let trial = |nlp: &mut Nlp,
                     xs: &[f64],
                     ss: &[f64],
                     zt: &mut [f64],
                     rt: &mut [f64]|
         -> Option<(f64, f64)> {
            unscale(xs, &d, zt);
            if nlp.eval(zt, false).is_err() {
                return None;
            }
            resid(&nlp.c, ss, &st, rt);
            let th = norm1(rt);
            let ph = fobj(nlp, xs, rt) + barrier(xs, ss, &st, mu_k);
            if th.is_finite() && ph.is_finite() {
                Some((th, ph))
            } else {
                None
            }
        };
        if tiny && !resto {
            accepted = true;
            force_mu_down = true;
            for j in 0..n {
                xt[j] = it.x[j] + alpha * dx[j];
            }
            for i in 0..m {
                st_s[i] = it.s[i] + alpha * ds[i];
            }
            if trial(&mut nlp, &xt, &st_s, &mut zt, &mut rt).is_none() {
                accepted = false;
            }
            tag = 't';
        }
        let mut first = true;
        while !accepted && alpha >= alpha_min {
            for j in 0..n {
                xt[j] = it.x[j] + alpha * dx[j];
            }
            for i in 0..m {
                st_s[i] = if st.active[i] && !st.eq[i] {
                    it.s[i] + alpha * ds[i]
                } else {
                    it.s[i]
                };
            }
            let tr = trial(&mut nlp, &xt, &st_s, &mut zt, &mut rt);
            if let Some((th, ph)) = tr {
                if resto {
                    if ph <= phi0 + ETA_PHI.max(1e-4) * alpha * gphi_d.min(0.0) + 1e-14 * phi0.abs()
                    {
                        accepted = true;
                    }
                } else if th <= theta_max && filter.acceptable(th, ph) {
                    let switching = gphi_d < 0.0
                        && alpha * (-gphi_d).powf(S_PHI) > DELTA_SWITCH * theta.powf(S_THETA);
                    if switching && theta <= theta_min {
                        if ph <= phi0 + ETA_PHI * alpha * gphi_d + 1e-14 * phi0.abs().max(1.0) {
                            accepted = true;
                        }
                    } else if th <= (1.0 - GAMMA_THETA) * theta || ph <= phi0 - GAMMA_PHI * theta {
                        accepted = true;
                        h_type = true;
                    }
                }
                // Second-order correction after a rejected first trial.
                if !accepted && first && !resto && th >= theta {
                    let mut c_soc: Vec<f64> = (0..m).map(|i| alpha * r[i] + rt[i]).collect();
                    let mut theta_old = th;
                    for _p in 0..MAX_SOC {
                        for i in 0..m {
                            rhs[n + i] = if st.eq[i] {
                                -c_soc[i]
                            } else if st.active[i] {
                                -c_soc[i] - r_s[i] / sig_s[i]
                            } else {
                                0.0
                            };
                        }
                        let rel = kkt.solve(&rhs, &mut sol, &dcr, 3, 1);
                        if !rel.is_finite() || rel > 1e-6 {
                            break;
                        }
                        let sdx = sol[..n].to_vec();
                        let sds: Vec<f64> = (0..m)
                            .map(|i| {
                                if st.ineq(i) {
                                    (sol[n + i] - r_s[i]) / sig_s[i]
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
                                    it.s[i], sds[i], st.cl[i], st.cu[i], st.sl[i], st.su[i], tau,
                                    asoc,
                                );
                            }
                        }
                        for j in 0..n {
                            xt[j] = it.x[j] + asoc * sdx[j];
                        }
                        for i in 0..m {
                            st_s[i] = it.s[i] + asoc * sds[i];
                        }
                        let Some((th2, ph2)) = trial(&mut nlp, &xt, &st_s, &mut zt, &mut rt) else {
                            break;
                        };
                        let mut ok2 = false;
                        let mut h2 = false;
                        if th2 <= theta_max && filter.acceptable(th2, ph2) {
                            let switching = gphi_d < 0.0
                                && (-gphi_d).powf(S_PHI) > DELTA_SWITCH * theta.powf(S_THETA);
                            if switching && theta <= theta_min {
                                ok2 = ph2 <= phi0 + ETA_PHI * gphi_d + 1e-14 * phi0.abs().max(1.0);
                            } else if th2 <= (1.0 - GAMMA_THETA) * theta
                                || ph2 <= phi0 - GAMMA_PHI * theta
                            {
                                ok2 = true;
                                h2 = true;
                            }
                        }
                        if ok2 {
                            accepted = true;
                            h_type = h2;
                            tag = 's';
                            let sdy: Vec<f64> = (0..m)
                                .map(|i| if st.active[i] { sol[n + i] } else { -it.y[i] })
                                .collect();
                            soc_dx = Some((sdx, sds, sdy, asoc));
                            break;
                        }
                        if th2 > KAPPA_SOC * theta_old {
                            break;
                        }
                        theta_old = th2;
                        for i in 0..m {
                            c_soc[i] = asoc * c_soc[i] + rt[i];
                        }
                    }
                    if accepted {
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
        if !accepted {
            // Restore the current point's values.
            unscale(&it.x, &d, &mut zu);
            nlp.eval(&zu, true)?;
            if resto {
                resto_stall += 1;
                if resto_stall >= 3 {
                    let th_inf = norm_inf(&r);
                    status = if th_inf > tol {
                        Status::LocallyInfeasible
                    } else {
                        Status::NumericalFailure
                    };
                    break;
                }
                mu_r = (mu_r * 0.1).max(mu_min);
                last_tag = 'r';
                last_alpha = 0.0;
                continue;
            }
            // At a feasible point restoration cannot help: the multipliers
            // are poor (the step is no descent direction of φ). Re-estimate
            // them, forget the filter and retry (a few times).
            if norm_inf(&r) <= opts.tol && feas_fail < 3 {
                feas_fail += 1;
                if let Some(y) = ls_mult(&nlp, &it, &mut kkt, &mut rhs, &mut sol, &mut nfact) {
                    it.y = y;
                }
                filter.pairs.clear();
                last_tag = 'f';
                last_alpha = 0.0;
                continue;
            }
            // Enter restoration.
            filter.augment(theta, phi0);
            resto = true;
            resto_theta0 = theta;
            resto_its = 0;
            resto_stall = 0;
            mu_r = mu_min.max(mu.min(MU_R_FACTOR * norm_inf(&r)));
            rho_r = 1.0 / norm_inf(&r).max(1e-8);
            last_tag = 'R';
            last_alpha = 0.0;
            continue;
        }
        resto_stall = 0;
        feas_fail = 0;
        if h_type && !resto {
            filter.augment(theta, phi0);
        }
        // ---- accept --------------------------------------------------------------
        // The accepted step (a second-order correction replaces the whole
        // primal-dual step), and the bound-multiplier steps from it.
        let soc = soc_dx.take();
        let (sdx, sds, sdy, a): (&[f64], &[f64], &[f64], f64) = match &soc {
            Some((sx, ss, sy, a)) => (sx, ss, sy, *a),
            None => (&dx, &ds, &dyy, alpha),
        };
        let az = bsteps.compute(&it, &st, mu_k, sdx, sds, tau);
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
        unscale(&it.x, &d, &mut zu);
        nlp.eval(&zu, true)?;
        for i in 0..m {
            if !st.active[i] {
                it.s[i] = nlp.c[i];
            }
        }
        last_alpha = a;
        last_tag = tag;
        if resto {
            resto_its += 1;
            resid(&nlp.c, &it.s, &st, &mut r);
            let th = norm1(&r);
            let ph = nlp.f + barrier(&it.x, &it.s, &st, mu);
            // Back to the main algorithm when the filter takes the point,
            // or when the point is feasible to the acceptable tolerance:
            // the filter's entries from before restoration can dominate
            // every nearly feasible point once the restoration has raised
            // the objective (CETSP team3_300: 300 restoration iterations at
            // θ∞ ≈ 1e-7 that the filter never let back); then the filter is
            // forgotten.
            let feasible = resto_its >= 3
                && norm_inf(&r) <= opts.acceptable_tol.min(1e-2 * resto_theta0.max(opts.tol));
            if th <= 0.9 * resto_theta0 && (filter.acceptable(th, ph) || feasible) {
                if !filter.acceptable(th, ph) {
                    filter.pairs.clear();
                }
                resto = false;
                it.y = ls_mult(&nlp, &it, &mut kkt, &mut rhs, &mut sol, &mut nfact)
                    .unwrap_or_else(|| vec![0.0; m]);
                last_tag = 'R';
                continue;
            }
            // Stationary point of the violation that is not feasible.
            let mut rr: Vec<f64> = r.iter().map(|v| rho_r * v).collect();
            for i in 0..m {
                if !st.active[i] {
                    rr[i] = 0.0;
                }
            }
            let mut g = vec![0.0; n];
            at_mul_add(&nlp.jac, &rr, &mut g);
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
            let th_inf = norm_inf(&r);
            if th_inf > opts.acceptable_tol
                && mu_r <= 10.0 * mu_min
                && stat <= 1e-6 * th_inf.max(1.0)
            {
                status = Status::LocallyInfeasible;
                break;
            }
            // The restoration barrier problem is solved well enough: reduce μ_R.
            if stat.max(cerr) <= KAPPA_EPS * mu_r && mu_r > mu_min {
                mu_r = mu_min.max((KAPPA_MU * mu_r).min(mu_r.powf(THETA_MU)));
            }
            if resto_its >= 500 {
                status = Status::NumericalFailure;
                break;
            }
        }
    }
    // Back into the original variable bounds (see `BOUND_RELAX`).
    let project = |it: &mut Iterate| {
        for j in 0..n {
            it.x[j] = it.x[j].clamp(bd.vlo[j].min(bd.vhi[j]), bd.vhi[j].max(bd.vlo[j]));
        }
    };
    project(&mut it);
    unscale(&it.x, &d, &mut zu);
    nlp.eval(&zu, true)?;
    // Non-converged: return the best iterate.
    let final_residuals =
        |nlp: &Nlp, it: &Iterate, work: &mut Work, r: &mut [f64], gl: &mut [f64]| {
            let lam_b = bound_mult(it);
            let mut res = residuals(nlp, &it.x, &it.y, &lam_b, &bd, work);
            resid(&nlp.c, &it.s, &st, r);
            res.compl = opt_error(nlp, it, &st, r, gl, 0.0, 1.0).compl;
            res
        };
    let mut final_res = final_residuals(&nlp, &it, &mut work, &mut r, &mut gl);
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
        if let Some((score, primal, _)) = &best {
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
        if let Some((score, _, b)) = best {
            if restore_best || score < final_res.primal.max(final_res.dual).max(final_res.compl) {
                it = b;
                project(&mut it);
                unscale(&it.x, &d, &mut zu);
                nlp.eval(&zu, true)?;
                final_res = final_residuals(&nlp, &it, &mut work, &mut r, &mut gl);
            }
        }
    }
    if opts.verbose {
        eprintln!(
            "status {:?}: objective {:+.10e}, {} iterations, {} factorisations, {:.3} s (interior point)",
            status,
            nlp.f_raw,
            iter,
            nfact,
            start.elapsed().as_secs_f64(),
        );
    }
    unscale(&it.x, &d, &mut zu);
    Ok(build_solution(
        model,
        &nlp,
        &zu,
        &it.y,
        status,
        iter,
        nfact,
        final_res,
        opts.scheme,
        start,
    ))
}
