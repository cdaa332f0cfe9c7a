//! What the model's kernels say when probed: the step of a thresholded
//! reward in the objective, and the speed set of the vehicle (its bound,
//! whether it is a box, whether it admits motion at all). Used by
//! [`guess::infer_hints`](super::guess::infer_hints), the order moves'
//! ranking and the pipeline's messages.

use super::guess::probe_point;
use super::tour;
use crate::model::EvalError;
use crate::tgraph::{Hints, Problem};

/// Largest functional value [`threshold`] looks for a step below.
const THRESHOLD_RANGE: f64 = 1e9;

/// The step of the objective in the endpoint input `i` (a functional),
/// the others at 0: `(min, reward)` when `J` is flat with slope `slope`
/// (= 0) at 0, drops by `reward > 0` at `min` in `(0, THRESHOLD_RANGE]`
/// and is flat up to the range (bisection to the last bit; checked at
/// points on either side).
pub(super) fn threshold(
    problem: &Problem,
    i: usize,
    slope: f64,
) -> Result<Option<(f64, f64)>, EvalError> {
    if slope != 0.0 {
        return Ok(None);
    }
    let ep = &problem.endpoint;
    let mut e = vec![0.0; problem.ne()];
    let mut out = vec![0.0; ep.lo.len() + 1];
    let mut j = |x: f64| -> Result<f64, EvalError> {
        e[i] = x;
        ep.f.kernel.eval(&e, &ep.f.params, &mut out)?;
        Ok(out[0])
    };
    let (below, above) = (j(0.0)?, j(THRESHOLD_RANGE)?);
    let reward = below - above;
    if !reward.is_finite() || reward <= 1e-12 * (1.0 + below.abs()) {
        return Ok(None);
    }
    let (mut lo, mut hi) = (0.0_f64, THRESHOLD_RANGE);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if j(mid)? == above {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    // One clean step: the objective takes only its two values around it.
    for x in [
        0.5 * hi,
        0.9 * hi,
        lo,
        hi,
        1.1 * hi + 1e-9,
        2.0 * hi + 1.0,
        0.5 * (hi + THRESHOLD_RANGE),
    ] {
        let want = if x < hi { below } else { above };
        if x <= THRESHOLD_RANGE && j(x)? != want {
            return Ok(None);
        }
    }
    Ok(Some((hi, reward)))
}

/// The largest norm of the pair of phase-point columns `cols` (velocity
/// states, position-rate or acceleration controls) along the axes and
/// diagonals that every bound and path constraint on those columns alone
/// allows.
pub(super) fn max_norm(
    problem: &Problem,
    cols: &[usize],
    v0: &[f64],
) -> Result<Option<f64>, EvalError> {
    let best = speeds_along(problem, cols, v0)?
        .into_iter()
        .flatten()
        .fold(f64::INFINITY, f64::min);
    // No motion along some probed direction (a speed bound of 0: up to the
    // probes' 1e-12 slack on a squared norm, 1e-6; or motion only off the
    // probes): no bound to size a guess with.
    Ok((best.is_finite() && best > ZERO_SPEED).then_some(best))
}

/// Whether the speed set of `cols` (a pair) reaches about √2 times as far
/// along the diagonals as along the axes: a box, as with `l∞` bounds
/// `|v1|, |v2| <= vmax`, whose travel times go by the Chebyshev distance.
pub(super) fn box_speeds(problem: &Problem, cols: &[usize], v0: &[f64]) -> bool {
    match speeds_along(problem, cols, v0).as_deref() {
        Ok([Some(a), Some(b), Some(c), Some(d)]) => {
            let (axis, diag) = (a.min(*b), c.min(*d));
            axis > ZERO_SPEED && diag > 1.3 * axis
        }
        _ => false,
    }
}

/// The largest speed along each probe direction (the axes, then in the
/// plane both diagonals, otherwise the main one) that every bound and
/// path constraint on `cols` alone allows; `None` where the direction
/// admits no motion test at 0 or no bound below 1e6.
fn speeds_along(
    problem: &Problem,
    cols: &[usize],
    v0: &[f64],
) -> Result<Vec<Option<f64>>, EvalError> {
    let nx = problem.nx();
    let bounds: Vec<(f64, f64)> = cols
        .iter()
        .map(|&c| {
            let s = if c < nx {
                &problem.states[c]
            } else {
                &problem.controls[c - nx]
            };
            (s.lo, s.hi)
        })
        .collect();
    let mut speeds = Vec::new();
    // Probe directions: the axes and diagonals (in the plane both
    // diagonals, otherwise the main one).
    let n = cols.len();
    let mut dirs: Vec<Vec<f64>> = (0..n)
        .map(|k| (0..n).map(|j| if j == k { 1.0 } else { 0.0 }).collect())
        .collect();
    let s2 = std::f64::consts::FRAC_1_SQRT_2;
    if n == 2 {
        dirs.push(vec![s2, s2]);
        dirs.push(vec![-s2, s2]);
    } else if n > 2 {
        dirs.push(vec![1.0 / (n as f64).sqrt(); n]);
    }
    for d in dirs {
        let ok = |s: f64| -> Result<bool, EvalError> {
            let mut v = v0.to_vec();
            for (&c, &dk) in cols.iter().zip(&d) {
                v[c] = s * dk;
            }
            for (k, &(lo, hi)) in bounds.iter().enumerate() {
                let x = s * d[k];
                if x < lo - 1e-12 || x > hi + 1e-12 {
                    return Ok(false);
                }
            }
            for p in &problem.path {
                let jp = p.g.kernel.jac_pattern();
                let mut out = vec![0.0; p.lo.len()];
                p.g.kernel.eval(&v, &p.g.params, &mut out)?;
                for (r, &o) in out.iter().enumerate() {
                    let only_vel = jp
                        .rows
                        .iter()
                        .zip(&jp.cols)
                        .filter(|(&rr, _)| rr == r)
                        .all(|(_, c)| cols.contains(c));
                    if only_vel && (o > p.hi[r] + 1e-12 || o < p.lo[r] - 1e-12) {
                        return Ok(false);
                    }
                }
            }
            Ok(true)
        };
        if !ok(0.0)? {
            speeds.push(None);
            continue;
        }
        let mut hi = 1.0;
        while ok(hi)? && hi < 1e6 {
            hi *= 2.0;
        }
        if hi >= 1e6 {
            speeds.push(None);
            continue;
        }
        let mut lo = 0.0;
        for _ in 0..50 {
            let m = 0.5 * (lo + hi);
            if ok(m)? {
                lo = m;
            } else {
                hi = m;
            }
        }
        speeds.push(Some(lo));
    }
    Ok(speeds)
}

/// Speeds up to this are taken for a bound of 0 ([`max_norm`]).
const ZERO_SPEED: f64 = 1e-5;

/// Whether the probes of [`max_norm`] find no motion along some direction.
pub(crate) fn cannot_move(problem: &Problem, cols: &[usize], v0: &[f64]) -> bool {
    max_norm(problem, cols, v0).is_ok_and(|s| s.is_none())
}

/// The phase-point columns of the plane point's velocity: the velocity
/// states (double integrator) or the position-rate controls (single
/// integrator), when the hints name them.
pub(crate) fn speed_cols(problem: &Problem, hints: &Hints) -> Option<[usize; 2]> {
    let nx = problem.nx();
    match (hints.velocity, hints.position_rate) {
        (Some(v), _) => Some(v),
        (None, Some(w)) => Some([nx + w[0], nx + w[1]]),
        _ => None,
    }
}

/// The metric travel times go by: Chebyshev when the speed set is a box
/// ([`box_speeds`]: `l∞` bounds on the velocity or the position's rates),
/// else Euclidean.
pub(super) fn metric(problem: &Problem, hints: &Hints) -> tour::Metric {
    match speed_cols(problem, hints) {
        Some(c) if box_speeds(problem, &c, &probe_point(problem)) => tour::Metric::Chebyshev,
        _ => tour::Metric::Euclidean,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::strategy::tests::one_city;

    /// Box bounds on the position's rates are an `l∞` speed set: orders
    /// are ranked by Chebyshev length; without bounds, Euclidean.
    #[test]
    fn a_box_of_speeds_ranks_orders_by_the_chebyshev_length() {
        let p = one_city();
        let h = crate::strategy::guess::infer_hints(&p).expect("hints");
        assert_eq!(h.position_rate, Some([0, 1]));
        assert!(box_speeds(&p, &[2, 3], &probe_point(&p)));
        assert_eq!(metric(&p, &h), tour::Metric::Chebyshev);
        let mut q = one_city();
        for c in &mut q.controls {
            c.lo = f64::NEG_INFINITY;
            c.hi = f64::INFINITY;
        }
        assert_eq!(metric(&q, &h), tour::Metric::Euclidean);
    }
}
