//! Write a problem once, generically in the scalar type, and get the exact
//! sparse derivatives [`Model`] asks for.
//!
//! A hand-written problem implements [`AdProblem`]: sizes, bounds, names and
//! two functions generic in a [`Scalar`] — the per-phase continuous function
//! `c = [f; g; q](v)` and the endpoint function `[J; b](e)` (layouts as in
//! [`crate::model`]). [`AdModel`] wraps it and implements [`Model`]:
//!
//! * **Jacobians** by forward mode with [`Dual`] numbers, one evaluation per
//!   input column (`nv` evaluations per node);
//! * **Hessians of the Lagrangian** by second-order forward mode with
//!   [`HyperDual`] numbers (`f(x + ε₁eᵢ + ε₂eⱼ)` carries `∂²f/∂xᵢ∂xⱼ` in its
//!   `ε₁ε₂` part), one evaluation per structural non-zero of the lower
//!   triangle, all outputs at once, weighted by `λ`;
//! * **sparsity patterns** detected once, when the model is built, by
//!   evaluating those derivatives at a few pseudo-random points drawn inside
//!   the bounds (three by default). An entry is structural if it is non-zero,
//!   or not finite, at any of them. The patterns are then fixed: a derivative
//!   that happens to vanish at all sample points but not elsewhere would be
//!   lost, which for the smooth closed-form models written by hand here does
//!   not happen (the probability is zero for analytic functions), but a model
//!   with branches (`if x > 0`) must make both branches structurally visible.
//!
//! This is exact (to rounding) and cheap for the small per-node functions of
//! optimal control; it is the reference the code generator's tapes are tested
//! against, and the way validation problems are written.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

use crate::model::{EvalError, Model, Pattern, PhaseBounds, PhaseDims, PhaseNames};

/// The number type a generic problem function is written in: `f64` for plain
/// values, [`Dual`] for first and [`HyperDual`] for second derivatives.
///
/// Arithmetic with `f64` is available on the right (`x * 2.0`, `x - 1.0`);
/// for a constant on the left write `S::cst(1.0) - x`.
pub trait Scalar:
    Copy
    + Debug
    + PartialEq
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// A constant.
    fn cst(x: f64) -> Self;
    /// The plain value (the real part of a dual number).
    fn value(self) -> f64;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn exp(self) -> Self;
    fn ln(self) -> Self;
    fn sqrt(self) -> Self;
    fn tanh(self) -> Self;
    fn atan(self) -> Self;
    /// Integer power.
    fn powi(self, n: i32) -> Self;
    /// Real power `x^a` (for `x > 0`).
    fn powf(self, a: f64) -> Self;
    /// `x²`.
    fn sq(self) -> Self {
        self * self
    }
    /// `1 / x`.
    fn recip(self) -> Self {
        Self::cst(1.0) / self
    }
}

impl Scalar for f64 {
    fn cst(x: f64) -> Self {
        x
    }
    fn value(self) -> f64 {
        self
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
    fn ln(self) -> Self {
        f64::ln(self)
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    fn atan(self) -> Self {
        f64::atan(self)
    }
    fn powi(self, n: i32) -> Self {
        f64::powi(self, n)
    }
    fn powf(self, a: f64) -> Self {
        f64::powf(self, a)
    }
}

/// A first-order dual number `re + eps·ε`, `ε² = 0`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dual {
    pub re: f64,
    pub eps: f64,
}

impl Dual {
    pub fn new(re: f64, eps: f64) -> Self {
        Dual { re, eps }
    }
    /// Apply a function with value `f0` and derivative `f1` at `self.re`.
    #[inline]
    fn chain(self, f0: f64, f1: f64) -> Self {
        Dual {
            re: f0,
            eps: f1 * self.eps,
        }
    }
}

/// A hyper-dual number `re + e1·ε₁ + e2·ε₂ + e12·ε₁ε₂`, `ε₁² = ε₂² = 0`:
/// seeding `ε₁` along `eᵢ` and `ε₂` along `eⱼ` gives `∂f/∂xᵢ`, `∂f/∂xⱼ` and
/// `∂²f/∂xᵢ∂xⱼ` exactly.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HyperDual {
    pub re: f64,
    pub e1: f64,
    pub e2: f64,
    pub e12: f64,
}

impl HyperDual {
    pub fn new(re: f64, e1: f64, e2: f64, e12: f64) -> Self {
        HyperDual { re, e1, e2, e12 }
    }
    /// Apply a function with value `f0`, first `f1` and second derivative
    /// `f2` at `self.re`.
    #[inline]
    fn chain(self, f0: f64, f1: f64, f2: f64) -> Self {
        HyperDual {
            re: f0,
            e1: f1 * self.e1,
            e2: f1 * self.e2,
            e12: f1 * self.e12 + f2 * self.e1 * self.e2,
        }
    }
}

// ---- Dual arithmetic -------------------------------------------------------

impl Add for Dual {
    type Output = Dual;
    #[inline]
    fn add(self, o: Dual) -> Dual {
        Dual::new(self.re + o.re, self.eps + o.eps)
    }
}
impl Sub for Dual {
    type Output = Dual;
    #[inline]
    fn sub(self, o: Dual) -> Dual {
        Dual::new(self.re - o.re, self.eps - o.eps)
    }
}
impl Mul for Dual {
    type Output = Dual;
    #[inline]
    fn mul(self, o: Dual) -> Dual {
        Dual::new(self.re * o.re, self.re * o.eps + self.eps * o.re)
    }
}
impl Div for Dual {
    type Output = Dual;
    #[inline]
    fn div(self, o: Dual) -> Dual {
        let inv = 1.0 / o.re;
        let q = self.re * inv;
        Dual::new(q, (self.eps - q * o.eps) * inv)
    }
}
impl Neg for Dual {
    type Output = Dual;
    #[inline]
    fn neg(self) -> Dual {
        Dual::new(-self.re, -self.eps)
    }
}

// ---- HyperDual arithmetic --------------------------------------------------

impl Add for HyperDual {
    type Output = HyperDual;
    #[inline]
    fn add(self, o: HyperDual) -> HyperDual {
        HyperDual::new(
            self.re + o.re,
            self.e1 + o.e1,
            self.e2 + o.e2,
            self.e12 + o.e12,
        )
    }
}
impl Sub for HyperDual {
    type Output = HyperDual;
    #[inline]
    fn sub(self, o: HyperDual) -> HyperDual {
        HyperDual::new(
            self.re - o.re,
            self.e1 - o.e1,
            self.e2 - o.e2,
            self.e12 - o.e12,
        )
    }
}
impl Mul for HyperDual {
    type Output = HyperDual;
    #[inline]
    fn mul(self, o: HyperDual) -> HyperDual {
        HyperDual::new(
            self.re * o.re,
            self.re * o.e1 + self.e1 * o.re,
            self.re * o.e2 + self.e2 * o.re,
            self.re * o.e12 + self.e1 * o.e2 + self.e2 * o.e1 + self.e12 * o.re,
        )
    }
}
impl Div for HyperDual {
    type Output = HyperDual;
    #[inline]
    fn div(self, o: HyperDual) -> HyperDual {
        let inv = 1.0 / o.re;
        // 1/o as a hyper-dual: f = 1/x, f' = -1/x², f'' = 2/x³.
        let r = o.chain(inv, -inv * inv, 2.0 * inv * inv * inv);
        self * r
    }
}
impl Neg for HyperDual {
    type Output = HyperDual;
    #[inline]
    fn neg(self) -> HyperDual {
        HyperDual::new(-self.re, -self.e1, -self.e2, -self.e12)
    }
}

macro_rules! scalar_f64_ops_and_assign {
    ($t:ident, $($field:ident),*) => {
        impl Add<f64> for $t {
            type Output = $t;
            #[inline]
            fn add(mut self, c: f64) -> $t {
                self.re += c;
                self
            }
        }
        impl Sub<f64> for $t {
            type Output = $t;
            #[inline]
            fn sub(mut self, c: f64) -> $t {
                self.re -= c;
                self
            }
        }
        impl Mul<f64> for $t {
            type Output = $t;
            #[inline]
            fn mul(self, c: f64) -> $t {
                $t { re: self.re * c, $($field: self.$field * c),* }
            }
        }
        impl Div<f64> for $t {
            type Output = $t;
            #[inline]
            fn div(self, c: f64) -> $t {
                let inv = 1.0 / c;
                $t { re: self.re * inv, $($field: self.$field * inv),* }
            }
        }
        impl AddAssign for $t {
            #[inline]
            fn add_assign(&mut self, o: $t) {
                *self = *self + o;
            }
        }
        impl SubAssign for $t {
            #[inline]
            fn sub_assign(&mut self, o: $t) {
                *self = *self - o;
            }
        }
        impl MulAssign for $t {
            #[inline]
            fn mul_assign(&mut self, o: $t) {
                *self = *self * o;
            }
        }
    };
}

scalar_f64_ops_and_assign!(Dual, eps);
scalar_f64_ops_and_assign!(HyperDual, e1, e2, e12);

impl Scalar for Dual {
    fn cst(x: f64) -> Self {
        Dual::new(x, 0.0)
    }
    fn value(self) -> f64 {
        self.re
    }
    fn sin(self) -> Self {
        self.chain(self.re.sin(), self.re.cos())
    }
    fn cos(self) -> Self {
        self.chain(self.re.cos(), -self.re.sin())
    }
    fn exp(self) -> Self {
        let e = self.re.exp();
        self.chain(e, e)
    }
    fn ln(self) -> Self {
        self.chain(self.re.ln(), 1.0 / self.re)
    }
    fn sqrt(self) -> Self {
        let s = self.re.sqrt();
        self.chain(s, 0.5 / s)
    }
    fn tanh(self) -> Self {
        let t = self.re.tanh();
        self.chain(t, 1.0 - t * t)
    }
    fn atan(self) -> Self {
        self.chain(self.re.atan(), 1.0 / (1.0 + self.re * self.re))
    }
    fn powi(self, n: i32) -> Self {
        if n == 0 {
            return Dual::cst(1.0);
        }
        self.chain(self.re.powi(n), f64::from(n) * self.re.powi(n - 1))
    }
    fn powf(self, a: f64) -> Self {
        self.chain(self.re.powf(a), a * self.re.powf(a - 1.0))
    }
}

impl Scalar for HyperDual {
    fn cst(x: f64) -> Self {
        HyperDual::new(x, 0.0, 0.0, 0.0)
    }
    fn value(self) -> f64 {
        self.re
    }
    fn sin(self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(s, c, -s)
    }
    fn cos(self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(c, -s, -c)
    }
    fn exp(self) -> Self {
        let e = self.re.exp();
        self.chain(e, e, e)
    }
    fn ln(self) -> Self {
        let inv = 1.0 / self.re;
        self.chain(self.re.ln(), inv, -inv * inv)
    }
    fn sqrt(self) -> Self {
        let s = self.re.sqrt();
        let d1 = 0.5 / s;
        self.chain(s, d1, -0.5 * d1 / self.re)
    }
    fn tanh(self) -> Self {
        let t = self.re.tanh();
        let d1 = 1.0 - t * t;
        self.chain(t, d1, -2.0 * t * d1)
    }
    fn atan(self) -> Self {
        let d = 1.0 / (1.0 + self.re * self.re);
        self.chain(self.re.atan(), d, -2.0 * self.re * d * d)
    }
    fn powi(self, n: i32) -> Self {
        match n {
            0 => HyperDual::cst(1.0),
            1 => self,
            _ => {
                let nf = f64::from(n);
                self.chain(
                    self.re.powi(n),
                    nf * self.re.powi(n - 1),
                    nf * (nf - 1.0) * self.re.powi(n - 2),
                )
            }
        }
    }
    fn powf(self, a: f64) -> Self {
        self.chain(
            self.re.powf(a),
            a * self.re.powf(a - 1.0),
            a * (a - 1.0) * self.re.powf(a - 2.0),
        )
    }
}

/// A problem written once, generically in the scalar type.
///
/// Layouts of `v`, `c`, `e` and the endpoint output are those of
/// [`crate::model`]. The generic functions must not branch on values in a way
/// that hides a dependence at the sample points (see the module docs).
pub trait AdProblem {
    fn num_phases(&self) -> usize {
        1
    }
    fn num_static(&self) -> usize {
        0
    }
    fn static_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (Vec::new(), Vec::new())
    }
    fn static_names(&self) -> Vec<String> {
        (0..self.num_static()).map(|i| format!("p{i}")).collect()
    }
    fn phase_dims(&self, phase: usize) -> PhaseDims;
    fn phase_bounds(&self, phase: usize) -> PhaseBounds;
    fn phase_names(&self, phase: usize) -> PhaseNames {
        let d = self.phase_dims(phase);
        PhaseNames {
            states: (0..d.nx).map(|i| format!("x{i}")).collect(),
            controls: (0..d.nu).map(|i| format!("u{i}")).collect(),
            path: (0..d.npath).map(|i| format!("g{i}")).collect(),
            integrals: (0..d.nint).map(|i| format!("q{i}")).collect(),
        }
    }
    fn num_endpoint(&self) -> usize;
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>);
    fn endpoint_names(&self) -> Vec<String> {
        (0..self.num_endpoint()).map(|i| format!("b{i}")).collect()
    }
    /// `c = [f; g; q](v)`, `v = [x, u, p, t]`.
    fn continuous<S: Scalar>(&self, phase: usize, v: &[S], out: &mut [S]) -> Result<(), EvalError>;
    /// `[J; b](e)`; `J` is minimised.
    fn endpoint<S: Scalar>(&self, e: &[S], out: &mut [S]) -> Result<(), EvalError>;
}

/// Derivative patterns of one function, detected once.
#[derive(Clone, Debug, Default)]
struct FnPatterns {
    nin: usize,
    nout: usize,
    jac: Pattern,
    /// For each input column, the Jacobian entries `(row, index into vals)`.
    jac_by_col: Vec<Vec<(usize, usize)>>,
    hess: Pattern,
}

/// An [`AdProblem`] with derivatives: implements [`Model`].
#[derive(Clone, Debug)]
pub struct AdModel<P> {
    problem: P,
    phases: Vec<FnPatterns>,
    endpoint: FnPatterns,
}

/// Number of pseudo-random sample points used to detect sparsity.
pub const SPARSITY_SAMPLES: usize = 3;

/// A small deterministic generator (SplitMix64) for the sample points.
struct SplitMix(u64);

impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A point strictly inside `[lo, hi]` (or near the finite end of a half
/// bounded interval, or in `[-1.5, 1.5]` for a free one), avoiding 0.
fn sample_in(lo: f64, hi: f64, r: &mut SplitMix) -> f64 {
    let s = r.next_f64();
    let x = match (lo.is_finite(), hi.is_finite()) {
        (true, true) if hi > lo => lo + (0.1 + 0.8 * s) * (hi - lo),
        (true, true) => lo,
        (true, false) => lo + 0.1 + s,
        (false, true) => hi - 0.1 - s,
        (false, false) => 0.2 + 1.3 * s,
    };
    if x == 0.0 {
        0.137
    } else {
        x
    }
}

/// Run `f` on a scratch slice of `n` default values, on the stack when small.
#[inline]
fn with_scratch<T: Copy + Default, R>(n: usize, f: impl FnOnce(&mut [T]) -> R) -> R {
    const SMALL: usize = 48;
    if n <= SMALL {
        let mut buf = [T::default(); SMALL];
        f(&mut buf[..n])
    } else {
        let mut buf = vec![T::default(); n];
        f(&mut buf)
    }
}

fn bound_or(v: &[f64], i: usize, default: f64) -> f64 {
    v.get(i).copied().unwrap_or(default)
}

/// Evaluate `func` in dual numbers with `eps` seeded at column `col`.
fn eval_dual_col<F>(func: &F, x: &[f64], col: usize, out: &mut [Dual]) -> Result<(), EvalError>
where
    F: Fn(&[Dual], &mut [Dual]) -> Result<(), EvalError>,
{
    with_scratch::<Dual, _>(x.len(), |xd| {
        for (k, (d, &xi)) in xd.iter_mut().zip(x).enumerate() {
            *d = Dual::new(xi, if k == col { 1.0 } else { 0.0 });
        }
        func(xd, out)
    })
}

/// Evaluate `func` in hyper-dual numbers seeded along `eᵢ` and `eⱼ`.
fn eval_hyper_pair<F>(
    func: &F,
    x: &[f64],
    i: usize,
    j: usize,
    out: &mut [HyperDual],
) -> Result<(), EvalError>
where
    F: Fn(&[HyperDual], &mut [HyperDual]) -> Result<(), EvalError>,
{
    with_scratch::<HyperDual, _>(x.len(), |xh| {
        for (k, (h, &xk)) in xh.iter_mut().zip(x).enumerate() {
            *h = HyperDual::new(
                xk,
                if k == i { 1.0 } else { 0.0 },
                if k == j { 1.0 } else { 0.0 },
                0.0,
            );
        }
        func(xh, out)
    })
}

fn structural(v: f64) -> bool {
    v != 0.0 || !v.is_finite()
}

/// Detect the Jacobian and lower Hessian patterns of a function `nin → nout`
/// from evaluations at the given points.
fn detect<FD, FH>(
    nin: usize,
    nout: usize,
    points: &[Vec<f64>],
    fd: FD,
    fh: FH,
) -> Result<FnPatterns, EvalError>
where
    FD: Fn(&[Dual], &mut [Dual]) -> Result<(), EvalError>,
    FH: Fn(&[HyperDual], &mut [HyperDual]) -> Result<(), EvalError>,
{
    let mut jac_nz = vec![false; nout * nin];
    let mut hess_nz = vec![false; nin * nin];
    let mut outd = vec![Dual::default(); nout];
    let mut outh = vec![HyperDual::default(); nout];
    for x in points {
        for col in 0..nin {
            eval_dual_col(&fd, x, col, &mut outd)?;
            for (row, o) in outd.iter().enumerate() {
                if structural(o.eps) {
                    jac_nz[col * nout + row] = true;
                }
            }
        }
        for j in 0..nin {
            for i in j..nin {
                if hess_nz[j * nin + i] {
                    continue;
                }
                eval_hyper_pair(&fh, x, i, j, &mut outh)?;
                if outh.iter().any(|o| structural(o.e12)) {
                    hess_nz[j * nin + i] = true;
                }
            }
        }
    }
    let mut jac = Pattern::new(nout, nin);
    let mut jac_by_col = vec![Vec::new(); nin];
    for (col, by_col) in jac_by_col.iter_mut().enumerate() {
        for row in 0..nout {
            if jac_nz[col * nout + row] {
                by_col.push((row, jac.nnz()));
                jac.push(row, col);
            }
        }
    }
    let mut hess = Pattern::new(nin, nin);
    for j in 0..nin {
        for i in j..nin {
            if hess_nz[j * nin + i] {
                hess.push(i, j);
            }
        }
    }
    Ok(FnPatterns {
        nin,
        nout,
        jac,
        jac_by_col,
        hess,
    })
}

impl<P: AdProblem> AdModel<P> {
    /// Wrap a problem, detecting its derivative patterns at
    /// [`SPARSITY_SAMPLES`] points inside its bounds.
    ///
    /// Fails if the problem cannot be evaluated at those points.
    pub fn new(problem: P) -> Result<Self, EvalError> {
        let np = problem.num_static();
        let (p_lo, p_hi) = problem.static_bounds();
        let mut rng = SplitMix(0x7467_7863_2d61_6400);
        let sample_p = |rng: &mut SplitMix| -> Vec<f64> {
            (0..np)
                .map(|i| {
                    sample_in(
                        bound_or(&p_lo, i, f64::NEG_INFINITY),
                        bound_or(&p_hi, i, f64::INFINITY),
                        rng,
                    )
                })
                .collect()
        };
        let mut phases = Vec::new();
        for k in 0..problem.num_phases() {
            let d = problem.phase_dims(k);
            let b = problem.phase_bounds(k);
            let mut points = Vec::new();
            for _ in 0..SPARSITY_SAMPLES {
                let mut v = Vec::with_capacity(d.nv(np));
                for i in 0..d.nx {
                    let lo = bound_or(&b.x_lo, i, f64::NEG_INFINITY);
                    let hi = bound_or(&b.x_hi, i, f64::INFINITY);
                    v.push(sample_in(lo, hi, &mut rng));
                }
                for i in 0..d.nu {
                    let lo = bound_or(&b.u_lo, i, f64::NEG_INFINITY);
                    let hi = bound_or(&b.u_hi, i, f64::INFINITY);
                    v.push(sample_in(lo, hi, &mut rng));
                }
                v.extend(sample_p(&mut rng));
                let t_lo = b.t0.0;
                let t_hi = b.tf.1;
                v.push(sample_in(t_lo, t_hi, &mut rng));
                points.push(v);
            }
            let pat = detect(
                d.nv(np),
                d.nc(),
                &points,
                |v: &[Dual], o: &mut [Dual]| problem.continuous(k, v, o),
                |v: &[HyperDual], o: &mut [HyperDual]| problem.continuous(k, v, o),
            )?;
            phases.push(pat);
        }
        // Endpoint sample points: boundary values drawn like the phase points.
        let mut points = Vec::new();
        for _ in 0..SPARSITY_SAMPLES {
            let mut e = Vec::new();
            for k in 0..problem.num_phases() {
                let d = problem.phase_dims(k);
                let b = problem.phase_bounds(k);
                let x_at = |lo: &[f64], hi: &[f64], i: usize, rng: &mut SplitMix| {
                    let l = bound_or(lo, i, f64::NEG_INFINITY).max(bound_or(
                        &b.x_lo,
                        i,
                        f64::NEG_INFINITY,
                    ));
                    let h = bound_or(hi, i, f64::INFINITY).min(bound_or(&b.x_hi, i, f64::INFINITY));
                    sample_in(l, h, rng)
                };
                e.push(sample_in(b.t0.0, b.t0.1, &mut rng));
                for i in 0..d.nx {
                    e.push(x_at(&b.x0_lo, &b.x0_hi, i, &mut rng));
                }
                e.push(sample_in(b.tf.0, b.tf.1, &mut rng));
                for i in 0..d.nx {
                    e.push(x_at(&b.xf_lo, &b.xf_hi, i, &mut rng));
                }
                for _ in 0..d.nint {
                    e.push(sample_in(f64::NEG_INFINITY, f64::INFINITY, &mut rng));
                }
            }
            e.extend(sample_p(&mut rng));
            points.push(e);
        }
        let ne: usize = (0..problem.num_phases())
            .map(|k| problem.phase_dims(k).ne())
            .sum::<usize>()
            + np;
        let endpoint = detect(
            ne,
            1 + problem.num_endpoint(),
            &points,
            |e: &[Dual], o: &mut [Dual]| problem.endpoint(e, o),
            |e: &[HyperDual], o: &mut [HyperDual]| problem.endpoint(e, o),
        )?;
        Ok(AdModel {
            problem,
            phases,
            endpoint,
        })
    }

    /// The wrapped problem.
    pub fn problem(&self) -> &P {
        &self.problem
    }
}

fn check_len(function: &str, what: &str, got: usize, want: usize) -> Result<(), EvalError> {
    if got == want {
        Ok(())
    } else {
        Err(EvalError {
            function: function.to_string(),
            message: format!("{what} has length {got}, expected {want}"),
        })
    }
}

fn jac_values<F>(
    pat: &FnPatterns,
    func: F,
    x: &[f64],
    vals: &mut [f64],
    name: &str,
) -> Result<(), EvalError>
where
    F: Fn(&[Dual], &mut [Dual]) -> Result<(), EvalError>,
{
    check_len(name, "input", x.len(), pat.nin)?;
    check_len(name, "Jacobian values", vals.len(), pat.jac.nnz())?;
    with_scratch::<Dual, _>(pat.nout, |out| {
        for (col, entries) in pat.jac_by_col.iter().enumerate() {
            if entries.is_empty() {
                continue;
            }
            eval_dual_col(&func, x, col, out)?;
            for &(row, idx) in entries {
                vals[idx] = out[row].eps;
            }
        }
        Ok(())
    })
}

fn hess_values<F>(
    pat: &FnPatterns,
    func: F,
    x: &[f64],
    lambda: &[f64],
    vals: &mut [f64],
    name: &str,
) -> Result<(), EvalError>
where
    F: Fn(&[HyperDual], &mut [HyperDual]) -> Result<(), EvalError>,
{
    check_len(name, "input", x.len(), pat.nin)?;
    check_len(name, "multipliers", lambda.len(), pat.nout)?;
    check_len(name, "Hessian values", vals.len(), pat.hess.nnz())?;
    with_scratch::<HyperDual, _>(pat.nout, |out| {
        for (idx, (&i, &j)) in pat.hess.rows.iter().zip(&pat.hess.cols).enumerate() {
            eval_hyper_pair(&func, x, i, j, out)?;
            vals[idx] = out.iter().zip(lambda).map(|(o, l)| o.e12 * l).sum();
        }
        Ok(())
    })
}

fn phase_err(phase: usize, n: usize) -> EvalError {
    EvalError {
        function: "continuous".to_string(),
        message: format!("phase {phase} out of range (model has {n} phases)"),
    }
}

impl<P: AdProblem> AdModel<P> {
    fn phase_pat(&self, phase: usize) -> Result<&FnPatterns, EvalError> {
        self.phases
            .get(phase)
            .ok_or_else(|| phase_err(phase, self.phases.len()))
    }
}

impl<P: AdProblem> Model for AdModel<P> {
    fn num_phases(&self) -> usize {
        self.problem.num_phases()
    }
    fn num_static(&self) -> usize {
        self.problem.num_static()
    }
    fn static_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.problem.static_bounds()
    }
    fn static_names(&self) -> Vec<String> {
        self.problem.static_names()
    }
    fn phase_dims(&self, phase: usize) -> PhaseDims {
        self.problem.phase_dims(phase)
    }
    fn phase_bounds(&self, phase: usize) -> PhaseBounds {
        self.problem.phase_bounds(phase)
    }
    fn phase_names(&self, phase: usize) -> PhaseNames {
        self.problem.phase_names(phase)
    }

    fn continuous(&self, phase: usize, v: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        let pat = self.phase_pat(phase)?;
        check_len("continuous", "input", v.len(), pat.nin)?;
        check_len("continuous", "output", out.len(), pat.nout)?;
        self.problem.continuous(phase, v, out)
    }
    fn continuous_jac_pattern(&self, phase: usize) -> Pattern {
        self.phases
            .get(phase)
            .map(|p| p.jac.clone())
            .unwrap_or_default()
    }
    fn continuous_jac(&self, phase: usize, v: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        let pat = self.phase_pat(phase)?;
        jac_values(
            pat,
            |v: &[Dual], o: &mut [Dual]| self.problem.continuous(phase, v, o),
            v,
            vals,
            "continuous",
        )
    }
    fn continuous_hess_pattern(&self, phase: usize) -> Pattern {
        self.phases
            .get(phase)
            .map(|p| p.hess.clone())
            .unwrap_or_default()
    }
    fn continuous_hess(
        &self,
        phase: usize,
        v: &[f64],
        lambda: &[f64],
        vals: &mut [f64],
    ) -> Result<(), EvalError> {
        let pat = self.phase_pat(phase)?;
        hess_values(
            pat,
            |v: &[HyperDual], o: &mut [HyperDual]| self.problem.continuous(phase, v, o),
            v,
            lambda,
            vals,
            "continuous",
        )
    }

    fn num_endpoint(&self) -> usize {
        self.problem.num_endpoint()
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.problem.endpoint_bounds()
    }
    fn endpoint_names(&self) -> Vec<String> {
        self.problem.endpoint_names()
    }
    fn endpoint(&self, e: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        check_len("endpoint", "input", e.len(), self.endpoint.nin)?;
        check_len("endpoint", "output", out.len(), self.endpoint.nout)?;
        self.problem.endpoint(e, out)
    }
    fn endpoint_jac_pattern(&self) -> Pattern {
        self.endpoint.jac.clone()
    }
    fn endpoint_jac(&self, e: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        jac_values(
            &self.endpoint,
            |e: &[Dual], o: &mut [Dual]| self.problem.endpoint(e, o),
            e,
            vals,
            "endpoint",
        )
    }
    fn endpoint_hess_pattern(&self) -> Pattern {
        self.endpoint.hess.clone()
    }
    fn endpoint_hess(&self, e: &[f64], lambda: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        hess_values(
            &self.endpoint,
            |e: &[HyperDual], o: &mut [HyperDual]| self.problem.endpoint(e, o),
            e,
            lambda,
            vals,
            "endpoint",
        )
    }
}

/// Largest absolute difference between a model's derivatives and central
/// differences at `v` (Jacobian) and of the Jacobian-vector product
/// `Σ λ_i ∇c_i` (Hessian), for phase `phase`. Returns `(jac_err, hess_err)`,
/// each relative to `max(1, |value|)`. Used by tests; cheap enough for any
/// point-sized function.
pub fn check_continuous_fd(
    model: &dyn Model,
    phase: usize,
    v: &[f64],
    lambda: &[f64],
    h: f64,
) -> Result<(f64, f64), EvalError> {
    let d = model.phase_dims(phase);
    let nc = d.nc();
    let nv = v.len();
    let jp = model.continuous_jac_pattern(phase);
    let hp = model.continuous_hess_pattern(phase);
    let dense_jac = |x: &[f64]| -> Result<Vec<f64>, EvalError> {
        let mut vals = vec![0.0; jp.nnz()];
        model.continuous_jac(phase, x, &mut vals)?;
        let mut m = vec![0.0; nc * nv];
        for ((&r, &c), &val) in jp.rows.iter().zip(&jp.cols).zip(&vals) {
            m[r * nv + c] = val;
        }
        Ok(m)
    };
    let jac = dense_jac(v)?;
    let mut jac_err: f64 = 0.0;
    let mut hvals = vec![0.0; hp.nnz()];
    model.continuous_hess(phase, v, lambda, &mut hvals)?;
    let mut hess = vec![0.0; nv * nv];
    for ((&r, &c), &val) in hp.rows.iter().zip(&hp.cols).zip(&hvals) {
        hess[r * nv + c] = val;
        hess[c * nv + r] = val;
    }
    let mut hess_err: f64 = 0.0;
    let mut xp = v.to_vec();
    let mut fp = vec![0.0; nc];
    let mut fm = vec![0.0; nc];
    for col in 0..nv {
        let x0 = xp[col];
        xp[col] = x0 + h;
        model.continuous(phase, &xp, &mut fp)?;
        let jp_ = dense_jac(&xp)?;
        xp[col] = x0 - h;
        model.continuous(phase, &xp, &mut fm)?;
        let jm_ = dense_jac(&xp)?;
        xp[col] = x0;
        for row in 0..nc {
            let fd = (fp[row] - fm[row]) / (2.0 * h);
            let an = jac[row * nv + col];
            jac_err = jac_err.max((fd - an).abs() / an.abs().max(1.0));
        }
        // Column `col` of the Hessian of Σ λ_i c_i from differences of
        // the gradient Σ λ_i ∇c_i.
        for r in 0..nv {
            let gp: f64 = (0..nc).map(|i| lambda[i] * jp_[i * nv + r]).sum();
            let gm: f64 = (0..nc).map(|i| lambda[i] * jm_[i * nv + r]).sum();
            let fd = (gp - gm) / (2.0 * h);
            let an = hess[r * nv + col];
            hess_err = hess_err.max((fd - an).abs() / an.abs().max(1.0));
        }
    }
    Ok((jac_err, hess_err))
}

/// As [`check_continuous_fd`], for the endpoint function.
pub fn check_endpoint_fd(
    model: &dyn Model,
    e: &[f64],
    lambda: &[f64],
    h: f64,
) -> Result<(f64, f64), EvalError> {
    let no = 1 + model.num_endpoint();
    let ne = e.len();
    let jp = model.endpoint_jac_pattern();
    let hp = model.endpoint_hess_pattern();
    let dense_jac = |x: &[f64]| -> Result<Vec<f64>, EvalError> {
        let mut vals = vec![0.0; jp.nnz()];
        model.endpoint_jac(x, &mut vals)?;
        let mut m = vec![0.0; no * ne];
        for ((&r, &c), &val) in jp.rows.iter().zip(&jp.cols).zip(&vals) {
            m[r * ne + c] = val;
        }
        Ok(m)
    };
    let jac = dense_jac(e)?;
    let mut hvals = vec![0.0; hp.nnz()];
    model.endpoint_hess(e, lambda, &mut hvals)?;
    let mut hess = vec![0.0; ne * ne];
    for ((&r, &c), &val) in hp.rows.iter().zip(&hp.cols).zip(&hvals) {
        hess[r * ne + c] = val;
        hess[c * ne + r] = val;
    }
    let (mut jac_err, mut hess_err) = (0.0f64, 0.0f64);
    let mut xp = e.to_vec();
    let mut fp = vec![0.0; no];
    let mut fm = vec![0.0; no];
    for col in 0..ne {
        let x0 = xp[col];
        xp[col] = x0 + h;
        model.endpoint(&xp, &mut fp)?;
        let jp_ = dense_jac(&xp)?;
        xp[col] = x0 - h;
        model.endpoint(&xp, &mut fm)?;
        let jm_ = dense_jac(&xp)?;
        xp[col] = x0;
        for row in 0..no {
            let fd = (fp[row] - fm[row]) / (2.0 * h);
            let an = jac[row * ne + col];
            jac_err = jac_err.max((fd - an).abs() / an.abs().max(1.0));
        }
        for r in 0..ne {
            let gp: f64 = (0..no).map(|i| lambda[i] * jp_[i * ne + r]).sum();
            let gm: f64 = (0..no).map(|i| lambda[i] * jm_[i * ne + r]).sum();
            let fd = (gp - gm) / (2.0 * h);
            let an = hess[r * ne + col];
            hess_err = hess_err.max((fd - an).abs() / an.abs().max(1.0));
        }
    }
    Ok((jac_err, hess_err))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hyperdual_second_derivative_of_a_product_of_functions() {
        // f(x, y) = sin(x) * exp(y) / (1 + x²) at (0.7, -0.3)
        let f = |x: HyperDual, y: HyperDual| x.sin() * y.exp() / (x.sq() + 1.0);
        let (x0, y0) = (0.7_f64, -0.3_f64);
        let r = f(
            HyperDual::new(x0, 1.0, 0.0, 0.0),
            HyperDual::new(y0, 0.0, 1.0, 0.0),
        );
        // ∂²f/∂x∂y = ∂f/∂x (since ∂/∂y exp(y) = exp(y))
        let g = |x: f64| x.sin() / (1.0 + x * x);
        let dg = (x0.cos() * (1.0 + x0 * x0) - x0.sin() * 2.0 * x0) / (1.0 + x0 * x0).powi(2);
        assert!((r.re - g(x0) * y0.exp()).abs() < 1e-15);
        assert!((r.e12 - dg * y0.exp()).abs() < 1e-14, "{}", r.e12);
        assert!((r.e2 - g(x0) * y0.exp()).abs() < 1e-15);
    }

    #[test]
    fn elementary_functions_match_central_differences() {
        type Case = (&'static str, fn(HyperDual) -> HyperDual, fn(f64) -> f64);
        let fs: Vec<Case> = vec![
            ("sin", |x| x.sin(), f64::sin),
            ("cos", |x| x.cos(), f64::cos),
            ("exp", |x| x.exp(), f64::exp),
            ("ln", |x| x.ln(), f64::ln),
            ("sqrt", |x| x.sqrt(), f64::sqrt),
            ("tanh", |x| x.tanh(), f64::tanh),
            ("atan", |x| x.atan(), f64::atan),
            ("powi3", |x| x.powi(3), |x| x.powi(3)),
            ("powf", |x| x.powf(-1.7), |x| x.powf(-1.7)),
            ("recip", |x| x.recip(), |x| 1.0 / x),
        ];
        for x0 in [0.3, 1.1, 2.5] {
            for (name, fh, f) in &fs {
                let r = fh(HyperDual::new(x0, 1.0, 1.0, 0.0));
                let h = 1e-4;
                let d1 = (f(x0 + h) - f(x0 - h)) / (2.0 * h);
                let d2 = (f(x0 + h) - 2.0 * f(x0) + f(x0 - h)) / (h * h);
                assert!((r.re - f(x0)).abs() < 1e-14, "{name} value");
                assert!((r.e1 - d1).abs() < 1e-6 * d1.abs().max(1.0), "{name} d1");
                assert!((r.e2 - d1).abs() < 1e-6 * d1.abs().max(1.0), "{name} d1");
                assert!(
                    (r.e12 - d2).abs() < 1e-5 * d2.abs().max(1.0),
                    "{name} d2 {} {}",
                    r.e12,
                    d2
                );
                let rd = {
                    // Dual through the same path as a generic function.
                    fn via<S: Scalar>(x: S, k: usize) -> S {
                        match k {
                            0 => x.sin(),
                            1 => x.cos(),
                            2 => x.exp(),
                            3 => x.ln(),
                            4 => x.sqrt(),
                            5 => x.tanh(),
                            6 => x.atan(),
                            7 => x.powi(3),
                            8 => x.powf(-1.7),
                            _ => x.recip(),
                        }
                    }
                    let k = fs.iter().position(|(n, _, _)| n == name).unwrap_or(0);
                    via(Dual::new(x0, 1.0), k)
                };
                assert!(
                    (rd.eps - d1).abs() < 1e-6 * d1.abs().max(1.0),
                    "{name} dual"
                );
            }
        }
    }
}
