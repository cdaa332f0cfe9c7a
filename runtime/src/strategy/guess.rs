//! Structural hints read numerically off a [`Problem`], and initial guesses
//! built from a visiting order (SOLVING.md §2: travel along the seeded order
//! at about 70% of the speed limit, slowing down to dwell inside each city).
//!
//! The hints are found by probing the kernels, so they work whatever backend
//! produced them (tape, generated code, hand-written): a label coordinate
//! whose Jacobian is a single `1` on a state is a position; a state whose
//! dynamics is a single `1` on another state is its velocity; an affine
//! endpoint equality on a start/end position gives the depot; an endpoint row
//! `F_k - c >= 0` gives a dwell lower bound. None of it is needed for
//! correctness (the verifier judges every answer), only for good starts.

use crate::model::EvalError;
use crate::tgraph::{FunctionalKind, Hints, LabelMap, Problem, SetRole};
use crate::GuessFn;
use std::sync::Arc;

use super::order::{anchors, best_order, Surrogate};

/// Jacobian of a bound kernel as dense rows at `v`.
fn dense_jac(b: &crate::tgraph::Bound, v: &[f64]) -> Result<Vec<Vec<f64>>, EvalError> {
    let p = b.kernel.jac_pattern();
    let mut vals = vec![0.0; p.nnz()];
    b.kernel.jac(v, &b.params, &mut vals)?;
    let mut d = vec![vec![0.0; b.kernel.nin()]; b.kernel.nout()];
    for ((&r, &c), &x) in p.rows.iter().zip(&p.cols).zip(&vals) {
        d[r][c] += x;
    }
    Ok(d)
}

/// The single column of `row` with a non-zero entry, if it is exactly 1.
fn unit(row: &[f64]) -> Option<usize> {
    let nz: Vec<usize> = (0..row.len()).filter(|&c| row[c] != 0.0).collect();
    (nz.len() == 1 && (row[nz[0]] - 1.0).abs() < 1e-12).then(|| nz[0])
}

fn probe_point(problem: &Problem) -> Vec<f64> {
    let mut v = vec![0.0; problem.nv()];
    let vars = problem
        .states
        .iter()
        .chain(&problem.controls)
        .chain(&problem.statics);
    for (k, s) in vars.enumerate() {
        v[k] = match (s.lo.is_finite(), s.hi.is_finite()) {
            (true, true) => 0.37 * s.lo + 0.63 * s.hi,
            (true, false) => s.lo + 0.37,
            (false, true) => s.hi - 0.37,
            (false, false) => 0.37 + 0.1 * k as f64,
        };
    }
    let nv = v.len();
    v[nv - 1] = if problem.tf.1.is_finite() {
        0.5 * (problem.t0.0 + problem.tf.1)
    } else {
        problem.t0.0 + 1.0
    };
    v
}

/// Reads [`Hints`] off the problem's kernels (see the module docs).
pub fn infer_hints(problem: &Problem) -> Result<Hints, EvalError> {
    let mut h = problem.hints.clone();
    let nx = problem.nx();
    let v = probe_point(problem);
    let coords: Vec<usize> = problem
        .sets
        .first()
        .map(|f| f.coords.clone())
        .unwrap_or_else(|| vec![0, 1]);
    if h.position.is_none() && coords.len() >= 2 {
        if let LabelMap::Explicit(b) = &problem.label {
            let j = dense_jac(b, &v)?;
            let pos: Vec<Option<usize>> = coords[..2]
                .iter()
                .map(|&c| j.get(c).and_then(|r| unit(r)).filter(|&s| s < nx))
                .collect();
            if let [Some(a), Some(b)] = pos[..] {
                h.position = Some([a, b]);
            }
        }
    }
    if let Some(pos) = h.position {
        let j = dense_jac(&problem.dynamics, &v)?;
        let d: Vec<Option<usize>> = pos.iter().map(|&p| unit(&j[p])).collect();
        if let [Some(a), Some(b)] = d[..] {
            if a < nx && b < nx && h.velocity.is_none() {
                h.velocity = Some([a, b]);
            } else if a >= nx && b >= nx && a < nx + problem.nu() && h.position_rate.is_none() {
                h.position_rate = Some([a - nx, b - nx]);
            }
        }
        // Start / end from affine endpoint equalities on x(t0), x(tf).
        let ep = &problem.endpoint;
        let ne = problem.ne();
        let e0 = vec![0.0; ne];
        let mut out0 = vec![0.0; ep.lo.len() + 1];
        ep.f.kernel.eval(&e0, &ep.f.params, &mut out0)?;
        let je = dense_jac(&ep.f, &e0)?;
        let mut start = [None, None];
        let mut end = [None, None];
        for r in 0..ep.lo.len() {
            if ep.lo[r] != ep.hi[r] || !ep.lo[r].is_finite() {
                continue;
            }
            let nz: Vec<usize> = (0..ne).filter(|&c| je[r + 1][c] != 0.0).collect();
            if nz.len() != 1 {
                continue;
            }
            let c = nz[0];
            let x = (ep.lo[r] - out0[r + 1]) / je[r + 1][c];
            for k in 0..2 {
                if c == 1 + pos[k] {
                    start[k] = Some(x);
                }
                if c == 2 + nx + pos[k] {
                    end[k] = Some(x);
                }
            }
        }
        if let (None, [Some(a), Some(b)]) = (h.start, start) {
            h.start = Some([a, b]);
        }
        if let (None, [Some(a), Some(b)]) = (h.end, end) {
            h.end = Some([a, b]);
        }
        // Dwell lower bounds: rows `c·F_k + b0 >= lo` with a single entry.
        if h.lower_bounds.len() != problem.functionals.len() {
            h.lower_bounds = vec![None; problem.functionals.len()];
            let head = 2 + 2 * nx;
            for r in 0..ep.lo.len() {
                let nz: Vec<usize> = (0..ne).filter(|&c| je[r + 1][c] != 0.0).collect();
                if nz.len() == 1 && nz[0] >= head && nz[0] < head + problem.functionals.len() {
                    let c = je[r + 1][nz[0]];
                    if c > 0.0 && ep.lo[r].is_finite() {
                        h.lower_bounds[nz[0] - head] = Some((ep.lo[r] - out0[r + 1]) / c);
                    }
                }
            }
        }
        if h.max_speed.is_none() {
            h.max_speed = max_speed(problem, &h, &v)?;
        }
    }
    Ok(h)
}

/// The largest speed along the axes and diagonals that every bound and path
/// constraint on the velocity (or position-rate) variables allows.
fn max_speed(problem: &Problem, h: &Hints, v0: &[f64]) -> Result<Option<f64>, EvalError> {
    let nx = problem.nx();
    let cols: [usize; 2] = match (h.velocity, h.position_rate) {
        (Some(v), _) => v,
        (None, Some(w)) => [nx + w[0], nx + w[1]],
        _ => return Ok(None),
    };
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
    let mut best = f64::INFINITY;
    let s2 = std::f64::consts::FRAC_1_SQRT_2;
    for d in [[1.0, 0.0], [0.0, 1.0], [s2, s2], [-s2, s2]] {
        let ok = |s: f64| -> Result<bool, EvalError> {
            let mut v = v0.to_vec();
            v[cols[0]] = s * d[0];
            v[cols[1]] = s * d[1];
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
            continue;
        }
        let mut hi = 1.0;
        while ok(hi)? && hi < 1e6 {
            hi *= 2.0;
        }
        if hi >= 1e6 {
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
        best = best.min(lo);
    }
    Ok(best.is_finite().then_some(best))
}

/// A seeded start: the visiting order (city members, in order) and the guess
/// trajectory along it.
pub struct Seed {
    /// `(family, member)` of each visited city member, in order.
    pub order: Vec<(usize, usize)>,
    /// Surrogate length of the open path.
    pub length: f64,
    /// Guessed final time (relative to `t0`).
    pub tf: f64,
    /// Per visited member, in order: guessed arrival and departure times
    /// (relative to `t0`).
    pub stops: Vec<(f64, f64)>,
    pub guess: GuessFn,
}

/// Builds an order and a guess for the problem, or `None` when the hints
/// do not say where the vehicle's position is.
pub fn seed(problem: &Problem, hints: &Hints, speed_fraction: f64) -> Option<Seed> {
    seed_with_order(problem, hints, speed_fraction, None)
}

/// [`seed`] along a given order of `(family, member)` city members (members
/// without geometry or not in the problem are skipped), or along the best
/// surrogate order when `order` is `None`.
pub fn seed_with_order(
    problem: &Problem,
    hints: &Hints,
    speed_fraction: f64,
    order: Option<&[(usize, usize)]>,
) -> Option<Seed> {
    let pos = hints.position?;
    let mut cities = Vec::new();
    let mut city_geo = Vec::new();
    let mut obstacles = Vec::new();
    for (fi, fam) in problem.sets.iter().enumerate() {
        for (mi, m) in fam.members.iter().enumerate() {
            match (fam.role, &m.geometry) {
                (SetRole::City, Some(g)) => {
                    cities.push((fi, mi));
                    city_geo.push(g.clone());
                }
                (SetRole::Forbidden, Some(g)) => obstacles.push(g.clone()),
                _ => {}
            }
        }
    }
    let start = hints
        .start
        .or_else(|| city_geo.first().map(super::order::center))?;
    let end = hints.end.unwrap_or(start);
    let mut pts = vec![start];
    pts.extend(anchors(&city_geo, &obstacles));
    pts.push(end);
    let n = cities.len();
    let sur = Surrogate::new(pts, &obstacles);
    let ids: Vec<usize> = (1..=n).collect();
    let order = match order {
        Some(o) => o
            .iter()
            .filter_map(|c| cities.iter().position(|x| x == c).map(|k| k + 1))
            .collect(),
        None => best_order(&sur.cost, 0, &ids, n + 1),
    };
    let length = super::order::path_cost(&sur.cost, 0, &order, n + 1);
    let speed = hints.max_speed.unwrap_or(1.0) * speed_fraction;
    // Dwell per city: the largest lower bound of a time-on-task functional
    // on that member, plus 10%.
    let dwell = |c: (usize, usize)| -> f64 {
        problem
            .functionals
            .iter()
            .zip(&hints.lower_bounds)
            .filter(|(f, _)| {
                matches!(f.kind, FunctionalKind::TimeOnTask) && (f.family, f.member) == c
            })
            .filter_map(|(_, b)| *b)
            .fold(0.0, f64::max)
            * 1.1
    };
    // Timeline of (t, position, velocity) knots.
    let mut knots: Vec<(f64, [f64; 2])> = vec![(0.0, start)];
    let mut t = 0.0;
    let mut prev = 0;
    let mut stops: Vec<usize> = order.clone();
    stops.push(n + 1);
    let mut times = Vec::with_capacity(order.len());
    for &s in &stops {
        for p in sur.path(prev, s).into_iter().skip(1) {
            let last = knots.last().map_or(start, |k| k.1);
            t += (p[0] - last[0]).hypot(p[1] - last[1]) / speed.max(1e-9);
            knots.push((t, p));
        }
        if s <= n {
            let arrive = t;
            t += dwell(cities[s - 1]);
            knots.push((t, sur.points[s]));
            times.push((arrive, t));
        }
        prev = s;
    }
    let t0 = problem.t0.0.max(problem.t0.0.min(problem.t0.1));
    let tf = t.max(1e-3);
    let knots = Arc::new(knots);
    let vel = hints.velocity;
    let rate = hints.position_rate;
    let mid: Vec<f64> = problem.states.iter().map(|s| mid_of(s.lo, s.hi)).collect();
    let umid: Vec<f64> = problem
        .controls
        .iter()
        .map(|s| mid_of(s.lo, s.hi))
        .collect();
    let guess: GuessFn = Arc::new(move |_phase, time: f64| {
        let tau = time - t0;
        let k = knots
            .partition_point(|kn| kn.0 <= tau)
            .clamp(1, knots.len().max(2) - 1);
        let (ta, pa) = knots[k - 1];
        let (tb, pb) = knots[k.min(knots.len() - 1)];
        let dt = (tb - ta).max(1e-12);
        let s = ((tau - ta) / dt).clamp(0.0, 1.0);
        let p = [pa[0] + s * (pb[0] - pa[0]), pa[1] + s * (pb[1] - pa[1])];
        let w = [(pb[0] - pa[0]) / dt, (pb[1] - pa[1]) / dt];
        let mut x = mid.clone();
        let mut u = umid.clone();
        x[pos[0]] = p[0];
        x[pos[1]] = p[1];
        if let Some(vv) = vel {
            x[vv[0]] = w[0];
            x[vv[1]] = w[1];
        }
        if let Some(r) = rate {
            u[r[0]] = w[0];
            u[r[1]] = w[1];
        }
        (x, u)
    });
    Some(Seed {
        order: order.iter().map(|&s| cities[s - 1]).collect(),
        length,
        tf,
        stops: times,
        guess,
    })
}

fn mid_of(lo: f64, hi: f64) -> f64 {
    match (lo.is_finite(), hi.is_finite()) {
        (true, true) => 0.5 * (lo + hi),
        (true, false) => lo.max(0.0),
        (false, true) => hi.min(0.0),
        (false, false) => 0.0,
    }
}
