// The exact `f64` semantics of the ops that have no single `f64` method.
//
// This file is compiled as `tgx_sym::helpers` (the tape and the `f64`
// `Scalar` impl call it) and is also exported verbatim as
// `tgx_sym::HELPERS_SOURCE`, so generated Rust code can paste the very same
// functions and agree with the tape bit for bit. Keep it free of `use`
// statements and crate paths: it must compile standalone.

/// Minimum that propagates NaN (`f64::min` drops it). On ties returns `a`.
#[inline]
pub fn tgx_min(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else if b < a {
        b
    } else if a == b {
        a
    } else {
        a + b
    }
}

/// Maximum that propagates NaN (`f64::max` drops it). On ties returns `a`.
#[inline]
pub fn tgx_max(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else if b > a {
        b
    } else if a == b {
        a
    } else {
        a + b
    }
}

/// Sign with `sign(±0) = 0` (unlike `f64::signum`, which gives ±1); NaN stays NaN.
#[inline]
pub fn tgx_sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else if x == 0.0 {
        0.0
    } else {
        x
    }
}

/// Logistic function `1 / (1 + exp(-x))`, overflow-safe for any `x`.
#[inline]
pub fn tgx_sigmoid(x: f64) -> f64 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

/// `ln(1 + exp(x))`, overflow-safe for any `x`.
#[inline]
pub fn tgx_softplus(x: f64) -> f64 {
    let m = if x > 0.0 { x } else { 0.0 };
    m + (-x.abs()).exp().ln_1p()
}
