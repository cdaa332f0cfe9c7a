//! The KKT residuals both solvers report ([`Residuals`]): primal
//! violation, dual and complementarity residuals scaled as in IPOPT.

use crate::nlp::Nlp;
use crate::sparse::at_mul_add;
use crate::Residuals;

use super::bounds::{viol_inf, Bounds};

/// Buffers of [`residuals`].
pub(crate) struct Work {
    pub(crate) gl: Vec<f64>,
}

/// The residuals at `z` with row multipliers `lam` and bound multipliers
/// `mu` (positive on upper bounds).
pub(crate) fn residuals(
    nlp: &Nlp,
    z: &[f64],
    lam: &[f64],
    mu: &[f64],
    bd: &Bounds,
    w: &mut Work,
) -> Residuals {
    let primal = viol_inf(&nlp.c, &bd.clo, &bd.chi);
    w.gl.copy_from_slice(&nlp.grad);
    at_mul_add(&nlp.jac, lam, &mut w.gl);
    let fixed = nlp.fixed();
    let mut dual: f64 = 0.0;
    for (j, g) in w.gl.iter().enumerate() {
        if fixed[j] {
            continue;
        }
        dual = dual.max((g + mu[j]).abs());
    }
    let smax: f64 = 100.0;
    let nl = lam.len() + mu.len();
    let s1 = (lam.iter().map(|v| v.abs()).sum::<f64>() + mu.iter().map(|v| v.abs()).sum::<f64>())
        / (nl.max(1) as f64);
    let sd = smax.max(s1) / smax;
    let mut compl: f64 = 0.0;
    for (i, &l) in lam.iter().enumerate() {
        if bd.clo[i] == bd.chi[i] {
            continue;
        }
        let c = nlp.c[i];
        if l > 0.0 {
            compl = compl.max(l * (bd.chi[i] - c).clamp(0.0, 1e20));
        } else if l < 0.0 {
            compl = compl.max(-l * (c - bd.clo[i]).clamp(0.0, 1e20));
        }
    }
    for (j, &m) in mu.iter().enumerate() {
        if fixed[j] {
            continue;
        }
        if m > 0.0 {
            compl = compl.max(m * (bd.vhi[j] - z[j]).clamp(0.0, 1e20));
        } else if m < 0.0 {
            compl = compl.max(-m * (z[j] - bd.vlo[j]).clamp(0.0, 1e20));
        }
    }
    Residuals {
        primal,
        dual: dual / sd,
        compl: compl / sd,
    }
}
