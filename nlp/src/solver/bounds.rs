//! Bounds in the NLP's scaled units, the violation measures over them and
//! the small vector helpers both solvers use.

use crate::nlp::Nlp;

/// Variable and row bounds in the NLP's scaled units.
pub(crate) struct Bounds {
    pub(crate) vlo: Vec<f64>,
    pub(crate) vhi: Vec<f64>,
    pub(crate) clo: Vec<f64>,
    pub(crate) chi: Vec<f64>,
}

impl Bounds {
    /// Variable and row bounds in the NLP's scaled units (`z / d`, `r ⊙ c`).
    pub(crate) fn scaled(nlp: &Nlp) -> Bounds {
        let lay = &nlp.lay;
        let d = &lay.dvar;
        let rows = |b: &[f64]| b.iter().zip(&nlp.rcon).map(|(b, r)| b * r).collect();
        Bounds {
            vlo: lay.var_lo.iter().zip(d).map(|(l, d)| l / d).collect(),
            vhi: lay.var_hi.iter().zip(d).map(|(h, d)| h / d).collect(),
            clo: rows(&lay.con_lo),
            chi: rows(&lay.con_hi),
        }
    }
}

/// The ℓ1 violation of `lo ≤ c ≤ hi`.
pub(crate) fn viol1(c: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
    c.iter()
        .zip(lo.iter().zip(hi))
        .map(|(&c, (&l, &h))| (l - c).max(c - h).max(0.0))
        .sum()
}

/// The ℓ∞ violation of `lo ≤ c ≤ hi`.
pub(crate) fn viol_inf(c: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
    c.iter()
        .zip(lo.iter().zip(hi))
        .map(|(&c, (&l, &h))| (l - c).max(c - h).max(0.0))
        .fold(0.0, f64::max)
}

pub(crate) fn norm_inf(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Scaled variables `zs` to model units: `out = zs ⊙ d`.
pub(crate) fn unscale(zs: &[f64], d: &[f64], out: &mut [f64]) {
    for ((o, z), d) in out.iter_mut().zip(zs).zip(d) {
        *o = z * d;
    }
}
