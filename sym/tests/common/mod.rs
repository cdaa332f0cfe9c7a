#![allow(dead_code)]
//! Shared helpers for the integration tests.

use tgx_sym::{Dual, ExprId, Graph};

/// `|a - b| <= tol * (1 + |a| + |b|)`.
pub fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs() + b.abs())
}

/// Central difference of `f` at `x` along coordinate `k`, Richardson-
/// extrapolated, with an estimate of its own error: `(value, error)`.
pub fn central_diff(f: impl Fn(&[f64]) -> Option<f64>, x: &[f64], k: usize) -> Option<(f64, f64)> {
    let d = |h: f64| -> Option<f64> {
        let mut xp = x.to_vec();
        let mut xm = x.to_vec();
        xp[k] += h;
        xm[k] -= h;
        Some((f(&xp)? - f(&xm)?) / (xp[k] - xm[k]))
    };
    // Ridders-style: try several steps, keep the one whose two estimates
    // agree best (its disagreement is the error estimate).
    let mut best: Option<(f64, f64)> = None;
    for i in 2..8 {
        let h = 10f64.powi(-i) * (1.0 + x[k].abs());
        let (d1, d2) = (d(h)?, d(h / 2.0)?);
        let cand = ((4.0 * d2 - d1) / 3.0, (d1 - d2).abs());
        if best.is_none_or(|b| cand.1 < b.1) {
            best = Some(cand);
        }
    }
    best
}

/// `sym` agrees with a central difference `(value, error estimate)` to
/// `tol` relative, plus the difference's own estimated error.
pub fn close_fd(sym: f64, fd: (f64, f64), tol: f64) -> bool {
    (sym - fd.0).abs() <= tol * (1.0 + sym.abs() + fd.0.abs()) + fd.1
}

/// `∂f/∂x_k` by forward-mode dual numbers through the reference evaluator.
pub fn dual_diff(g: &Graph, f: ExprId, x: &[f64], p: &[f64], k: usize) -> Option<f64> {
    let xs: Vec<Dual> = x
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            if i == k {
                Dual::variable(v)
            } else {
                Dual::constant(v)
            }
        })
        .collect();
    let ps: Vec<Dual> = p.iter().map(|&v| Dual::constant(v)).collect();
    g.eval_scalar(f, &xs, &ps).ok().map(|d| d.eps)
}

/// `∂²f/∂x_j∂x_k` by nested dual numbers.
pub fn dual2_diff(g: &Graph, f: ExprId, x: &[f64], p: &[f64], j: usize, k: usize) -> Option<f64> {
    let one = |b: bool| if b { 1.0 } else { 0.0 };
    let xs: Vec<Dual<Dual>> = x
        .iter()
        .enumerate()
        .map(|(i, &v)| Dual::new(Dual::new(v, one(i == k)), Dual::new(one(i == j), 0.0)))
        .collect();
    let ps: Vec<Dual<Dual>> = p
        .iter()
        .map(|&v| Dual::constant(Dual::constant(v)))
        .collect();
    g.eval_scalar(f, &xs, &ps).ok().map(|d| d.eps.eps)
}

/// Largest |value| of any node reachable from `f` at `(x, p)` (infinite on
/// error): finite differences cannot see through `1e22 + small`.
pub fn max_intermediate(g: &Graph, f: ExprId, x: &[f64], p: &[f64]) -> f64 {
    let nodes = g.reachable(&[f]);
    match g.eval_many(&nodes, x, p) {
        Ok(vals) => vals.iter().fold(0.0f64, |m, v| m.max(v.abs())),
        Err(_) => f64::INFINITY,
    }
}
