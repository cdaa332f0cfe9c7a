//! The number types the evaluators run on: [`Scalar`], implemented for `f64`
//! and for the forward-mode [`Dual`] number (nestable: `Dual<Dual<f64>>`
//! gives second derivatives).

use crate::helpers;
use std::fmt::Debug;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// A number type every [`Op`](crate::Op) can be evaluated on.
///
/// `f64` is the reference; each method of the `f64` impl is exactly the
/// function a Rust emitter maps the op to ([`Op::rust_form`](crate::Op::rust_form)).
/// Domain checks and branches (min, max, abs, sign) look at [`Scalar::value`].
pub trait Scalar:
    Copy
    + Debug
    + PartialEq
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A constant (zero derivative part).
    fn from_f64(c: f64) -> Self;
    /// The real (primal) value.
    fn value(&self) -> f64;
    /// True when every component (value and all derivative parts) is zero.
    fn is_zero(&self) -> bool;
    fn sqrt(self) -> Self;
    fn exp(self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn tan(self) -> Self;
    fn atan(self) -> Self;
    /// `self.atan2(x)` is the angle of the point `(x, self)`.
    fn atan2(self, x: Self) -> Self;
    fn tanh(self) -> Self;
    fn abs(self) -> Self;
    /// `sign(0) = 0`.
    fn sign(self) -> Self;
    /// Real power `self^e`.
    fn powf(self, e: Self) -> Self;
    /// Integer power.
    fn powi(self, n: i32) -> Self;
    fn sigmoid(self) -> Self;
    fn softplus(self) -> Self;
    /// NaN-propagating minimum; on ties returns `self`.
    fn min(self, b: Self) -> Self {
        let (x, y) = (self.value(), b.value());
        if x < y {
            self
        } else if y < x {
            b
        } else if x == y {
            self
        } else {
            self + b
        }
    }
    /// NaN-propagating maximum; on ties returns `self`.
    fn max(self, b: Self) -> Self {
        let (x, y) = (self.value(), b.value());
        if x > y {
            self
        } else if y > x {
            b
        } else if x == y {
            self
        } else {
            self + b
        }
    }
}

impl Scalar for f64 {
    #[inline(always)]
    fn from_f64(c: f64) -> Self {
        c
    }
    #[inline(always)]
    fn value(&self) -> f64 {
        *self
    }
    #[inline(always)]
    fn is_zero(&self) -> bool {
        *self == 0.0
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        f64::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        f64::ln(self)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        f64::sin(self)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        f64::cos(self)
    }
    #[inline(always)]
    fn tan(self) -> Self {
        f64::tan(self)
    }
    #[inline(always)]
    fn atan(self) -> Self {
        f64::atan(self)
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        f64::atan2(self, x)
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn sign(self) -> Self {
        helpers::tgx_sign(self)
    }
    #[inline(always)]
    fn powf(self, e: Self) -> Self {
        f64::powf(self, e)
    }
    #[inline(always)]
    fn powi(self, n: i32) -> Self {
        f64::powi(self, n)
    }
    #[inline(always)]
    fn sigmoid(self) -> Self {
        helpers::tgx_sigmoid(self)
    }
    #[inline(always)]
    fn softplus(self) -> Self {
        helpers::tgx_softplus(self)
    }
    #[inline(always)]
    fn min(self, b: Self) -> Self {
        helpers::tgx_min(self, b)
    }
    #[inline(always)]
    fn max(self, b: Self) -> Self {
        helpers::tgx_max(self, b)
    }
}

/// Forward-mode dual number `re + eps·ε` with `ε² = 0`.
///
/// `Dual::<f64>` carries one directional derivative; `Dual<Dual<f64>>`
/// carries a second-order one (seed both levels to get `∂²f/∂xᵢ∂xⱼ`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<T = f64> {
    /// Primal part.
    pub re: T,
    /// Derivative part.
    pub eps: T,
}

impl<T: Scalar> Dual<T> {
    /// `re + eps·ε`.
    pub fn new(re: T, eps: T) -> Self {
        Dual { re, eps }
    }
    /// An independent variable (derivative part 1).
    pub fn variable(re: T) -> Self {
        Dual {
            re,
            eps: T::from_f64(1.0),
        }
    }
    /// A constant (derivative part 0).
    pub fn constant(re: T) -> Self {
        Dual {
            re,
            eps: T::from_f64(0.0),
        }
    }
    /// `f(re) + f'(re)·eps·ε`.
    #[inline]
    fn chain(self, f: T, df: T) -> Self {
        // A constant stays a constant even where f' is infinite (no 0·inf).
        let eps = if self.eps.is_zero() {
            self.eps
        } else {
            df * self.eps
        };
        Dual { re: f, eps }
    }
}

/// `da·pa + db·pb`, skipping a term whose derivative part is zero (so a
/// constant operand never produces `0·inf = NaN`).
#[inline]
fn lin<T: Scalar>(da: T, pa: T, db: T, pb: T) -> T {
    match (da.is_zero(), db.is_zero()) {
        (true, true) => da,
        (false, true) => da * pa,
        (true, false) => db * pb,
        (false, false) => da * pa + db * pb,
    }
}

impl<T: Scalar> Add for Dual<T> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Dual::new(self.re + o.re, self.eps + o.eps)
    }
}
impl<T: Scalar> Sub for Dual<T> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Dual::new(self.re - o.re, self.eps - o.eps)
    }
}
impl<T: Scalar> Mul for Dual<T> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Dual::new(self.re * o.re, lin(self.eps, o.re, o.eps, self.re))
    }
}
impl<T: Scalar> Div for Dual<T> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let q = self.re / o.re;
        let one = T::from_f64(1.0);
        Dual::new(q, lin(self.eps, one / o.re, o.eps, -(q / o.re)))
    }
}
impl<T: Scalar> Neg for Dual<T> {
    type Output = Self;
    fn neg(self) -> Self {
        Dual::new(-self.re, -self.eps)
    }
}

impl<T: Scalar> Scalar for Dual<T> {
    fn from_f64(c: f64) -> Self {
        Dual::constant(T::from_f64(c))
    }
    fn value(&self) -> f64 {
        self.re.value()
    }
    fn is_zero(&self) -> bool {
        self.re.is_zero() && self.eps.is_zero()
    }
    fn sqrt(self) -> Self {
        let s = self.re.sqrt();
        self.chain(s, T::from_f64(0.5) / s)
    }
    fn exp(self) -> Self {
        let e = self.re.exp();
        self.chain(e, e)
    }
    fn ln(self) -> Self {
        self.chain(self.re.ln(), T::from_f64(1.0) / self.re)
    }
    fn sin(self) -> Self {
        self.chain(self.re.sin(), self.re.cos())
    }
    fn cos(self) -> Self {
        self.chain(self.re.cos(), -self.re.sin())
    }
    fn tan(self) -> Self {
        let t = self.re.tan();
        self.chain(t, T::from_f64(1.0) + t * t)
    }
    fn atan(self) -> Self {
        self.chain(
            self.re.atan(),
            T::from_f64(1.0) / (T::from_f64(1.0) + self.re * self.re),
        )
    }
    fn atan2(self, x: Self) -> Self {
        let r2 = x.re * x.re + self.re * self.re;
        Dual::new(
            self.re.atan2(x.re),
            lin(self.eps, x.re / r2, x.eps, -(self.re / r2)),
        )
    }
    fn tanh(self) -> Self {
        let t = self.re.tanh();
        self.chain(t, T::from_f64(1.0) - t * t)
    }
    fn abs(self) -> Self {
        self.chain(self.re.abs(), self.re.sign())
    }
    fn sign(self) -> Self {
        Dual::constant(self.re.sign())
    }
    fn powf(self, e: Self) -> Self {
        let v = self.re.powf(e.re);
        let mut d = T::from_f64(0.0);
        if !self.eps.is_zero() {
            d = d + e.re * self.re.powf(e.re - T::from_f64(1.0)) * self.eps;
        }
        if !e.eps.is_zero() {
            d = d + v * self.re.ln() * e.eps;
        }
        Dual::new(v, d)
    }
    fn powi(self, n: i32) -> Self {
        let d = if n == 0 {
            T::from_f64(0.0)
        } else {
            T::from_f64(f64::from(n)) * self.re.powi(n - 1)
        };
        self.chain(self.re.powi(n), d)
    }
    fn sigmoid(self) -> Self {
        let s = self.re.sigmoid();
        self.chain(s, s * (T::from_f64(1.0) - s))
    }
    fn softplus(self) -> Self {
        self.chain(self.re.softplus(), self.re.sigmoid())
    }
}
