//! Mesh refinement of a one-phase answer: per mesh interval, the relative
//! ODE defect of the scheme's own trajectory (an RK4 integration of its
//! control interpolant from the interval's start state against its end
//! state, as in Betts' and GPOPS-II's error estimates) and the largest
//! violation of a state, control or path bound between the nodes, and the
//! error of the scheme's quadrature of each integral `Q` (running costs,
//! integral constraints) against the exact integral of the same
//! trajectory; the intervals that fail are split.
//!
//! Used by the direct strategy on models without set functionals (textbook
//! optimal control problems), where the smoothing continuation has nothing
//! to do and a finer mesh where the answer needs it is what verifies it.

use crate::model::EvalError;
use crate::tgraph::Problem;
use crate::{Mesh, PhaseSolution};

/// Per interval: the relative ODE defect, the largest scaled bound
/// violation between the nodes (0 when every bound holds) and the largest
/// quadrature error of an integral.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntervalError {
    pub defect: f64,
    pub violation: f64,
    /// Over the problem's integrals: `n · |scheme's quadrature − exact
    /// integral|` on this interval, relative to `1 + |Q|` (`n` intervals:
    /// when every interval is within a tolerance, so is the whole
    /// integral, which the verifier compares with the NLP's).
    pub quadrature: f64,
}

impl IntervalError {
    /// The error refinement drives down: the ODE defect or the quadrature
    /// error, whichever is larger.
    pub fn discretisation(&self) -> f64 {
        self.defect.max(self.quadrature)
    }
}

/// RK4 substeps per interval for the defect.
const SUBSTEPS: usize = 8;
/// Interior points per interval at which bounds are checked.
const PROBES: usize = 7;

fn excess(v: f64, lo: f64, hi: f64) -> f64 {
    let scale = |b: f64| 1.0 + if b.is_finite() { b.abs() } else { 0.0 };
    let below = if lo.is_finite() {
        (lo - v) / scale(lo)
    } else {
        0.0
    };
    let above = if hi.is_finite() {
        (v - hi) / scale(hi)
    } else {
        0.0
    };
    below.max(above).max(0.0)
}

/// The errors of every mesh interval of phase `ph` of a one-phase problem.
pub fn interval_errors(
    problem: &Problem,
    ph: &PhaseSolution,
    statics: &[f64],
) -> Result<Vec<IntervalError>, EvalError> {
    let (nx, nu, np) = (problem.nx(), problem.nu(), problem.np());
    let nv = nx + nu + np + 1;
    let mut v = vec![0.0; nv];
    let point = |t: f64, x: Option<&[f64]>, v: &mut [f64]| {
        let (xi, ui) = ph.interpolate(t);
        v[..nx].copy_from_slice(x.unwrap_or(&xi));
        v[nx..nx + nu].copy_from_slice(&ui);
        v[nx + nu..nx + nu + np].copy_from_slice(statics);
        v[nv - 1] = t;
    };
    let mut xscale = vec![1.0f64; nx];
    for x in &ph.x {
        for (s, xi) in xscale.iter_mut().zip(x) {
            *s = s.max(1.0 + xi.abs());
        }
    }
    let times: Vec<f64> = ph.interval_nodes.iter().map(|&k| ph.t[k]).collect();
    let weights = crate::colloc::interval_weights(ph.scheme);
    let n_int = times.len().saturating_sub(1);
    let mut q_one = [0.0];
    let mut out = Vec::with_capacity(n_int);
    let mut f = vec![0.0; nx];
    let mut ks = vec![vec![0.0; nx]; 4];
    // The RK4 stage state, reused across stages and intervals.
    let mut xs = vec![0.0; nx];
    let mut path_out: Vec<Vec<f64>> = problem.path.iter().map(|p| vec![0.0; p.lo.len()]).collect();
    for w in times.windows(2) {
        let (a, b) = (w[0], w[1]);
        let h = b - a;
        if h <= 0.0 {
            out.push(IntervalError {
                defect: 0.0,
                violation: 0.0,
                quadrature: 0.0,
            });
            continue;
        }
        // Defect: RK4 of the interval's controls from its start state.
        let (mut x, _) = ph.interpolate(a);
        let hs = h / SUBSTEPS as f64;
        let nudge = 1e-9 * hs;
        for s in 0..SUBSTEPS {
            let ta = a + s as f64 * hs;
            let stages = [
                (ta + nudge, 0.0),
                (ta + 0.5 * hs, 0.5),
                (ta + 0.5 * hs, 0.5),
                (ta + hs - nudge, 1.0),
            ];
            for (j, &(ts, c)) in stages.iter().enumerate() {
                for i in 0..nx {
                    xs[i] = x[i] + if j == 0 { 0.0 } else { c * hs * ks[j - 1][i] };
                }
                point(ts, Some(&xs), &mut v);
                v[nv - 1] = ta + c * hs;
                problem
                    .dynamics
                    .kernel
                    .eval(&v, &problem.dynamics.params, &mut f)?;
                ks[j].copy_from_slice(&f);
            }
            for i in 0..nx {
                x[i] += hs / 6.0 * (ks[0][i] + 2.0 * ks[1][i] + 2.0 * ks[2][i] + ks[3][i]);
            }
        }
        let (xb, _) = ph.interpolate(b);
        let defect = (0..nx)
            .map(|i| (x[i] - xb[i]).abs() / xscale[i])
            .fold(0.0, f64::max);
        // Bounds between the nodes.
        let mut violation = 0.0f64;
        for k in 1..=PROBES {
            let t = a + h * k as f64 / (PROBES + 1) as f64;
            point(t, None, &mut v);
            for (i, s) in problem.states.iter().enumerate() {
                violation = violation.max(excess(v[i], s.lo, s.hi));
            }
            for (i, s) in problem.controls.iter().enumerate() {
                violation = violation.max(excess(v[nx + i], s.lo, s.hi));
            }
            for (p, o) in problem.path.iter().zip(path_out.iter_mut()) {
                p.g.kernel.eval(&v, &p.g.params, o)?;
                for (r, &g) in o.iter().enumerate() {
                    violation = violation.max(excess(g, p.lo[r], p.hi[r]));
                }
            }
        }
        // Quadrature: the scheme's weights on its own node values against
        // Gauss–Legendre of the interpolated trajectory.
        let n0 = ph.interval_nodes[out.len()];
        let mut quadrature = 0.0f64;
        for ((_, q), &total) in problem.integrals.iter().zip(&ph.integrals) {
            let mut scheme_q = 0.0;
            for (l, w) in weights.iter().enumerate() {
                let j = n0 + l;
                let (Some(x), Some(u), Some(&t)) = (ph.x.get(j), ph.u.get(j), ph.t.get(j)) else {
                    continue;
                };
                v[..nx].copy_from_slice(x);
                v[nx..nx + nu].copy_from_slice(u);
                v[nx + nu..nx + nu + np].copy_from_slice(statics);
                v[nv - 1] = t;
                q.kernel.eval(&v, &q.params, &mut q_one)?;
                scheme_q += h * w * q_one[0];
            }
            let mut err = None;
            let exact = crate::verify::quad(
                |t| {
                    point(t, None, &mut v);
                    match q.kernel.eval(&v, &q.params, &mut q_one) {
                        Ok(()) => q_one[0],
                        Err(e) => {
                            err.get_or_insert(e);
                            0.0
                        }
                    }
                },
                a,
                b,
                1,
            );
            if let Some(e) = err {
                return Err(e);
            }
            quadrature =
                quadrature.max(n_int as f64 * (scheme_q - exact).abs() / (1.0 + total.abs()));
        }
        out.push(IntervalError {
            defect,
            violation,
            quadrature,
        });
    }
    Ok(out)
}

/// Limits of [`refined`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefineRule {
    /// Split intervals whose relative ODE defect exceeds this.
    pub defect: f64,
    /// Split intervals whose scaled bound violation exceeds this.
    pub violation: f64,
    /// Never more intervals than this.
    pub max_intervals: usize,
}

/// The mesh with every failing interval split (into 2–4 parts, by how far
/// it fails: the trapezoidal defect falls like `h³`, a between-node bound
/// excess like `h²`); `None` when no interval fails or the mesh would
/// exceed the interval limit.
pub fn refined(ph: &PhaseSolution, errors: &[IntervalError], rule: &RefineRule) -> Option<Mesh> {
    let (t0, tf) = (ph.t0, ph.tf);
    let span = tf - t0;
    if span.is_nan() || span <= 0.0 {
        return None;
    }
    let times: Vec<f64> = ph.interval_nodes.iter().map(|&k| ph.t[k]).collect();
    let mut intervals = Vec::new();
    let mut split = false;
    for (w, e) in times.windows(2).zip(errors) {
        let frac = (w[1] - w[0]) / span;
        let by_defect = if e.discretisation() > rule.defect {
            (e.discretisation() / rule.defect).cbrt().ceil() as usize
        } else {
            1
        };
        let by_bound = if e.violation > rule.violation {
            (e.violation / rule.violation).sqrt().ceil() as usize
        } else {
            1
        };
        let parts = by_defect.max(by_bound).clamp(1, 4);
        split |= parts > 1;
        intervals.extend(std::iter::repeat_n(frac / parts as f64, parts));
    }
    if !split || intervals.len() > rule.max_intervals {
        return None;
    }
    Some(Mesh { intervals })
}
