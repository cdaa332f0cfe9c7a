//! Structural hints read numerically off a [`Problem`], and initial guesses
//! built from a visiting order (docs/SOLVING.md §2: travel along the seeded order
//! at about 70% of the speed limit, slowing down to dwell inside each city).
//!
//! The hints are found by probing the kernels, so they work whatever backend
//! produced them (tape, generated code, hand-written): a label coordinate
//! whose Jacobian is a single `1` on a state is a position; a state whose
//! dynamics is a single `1` on another state is its velocity; an affine
//! endpoint equality on a start/end position gives the depot; an endpoint row
//! `F_k - c >= 0` gives a dwell lower bound; `-dJ/dF_k` gives a functional's
//! reward (`scores`); a row `tf - t0 <= c` (or a finite `tf` bound) gives a
//! travel budget. None of it is needed for correctness (the verifier judges
//! every answer), only for good starts.
//!
//! The order is searched on the close-enough length ([`super::tour`]): one
//! waypoint per city placed where a shortest tour touches it, 2-opt / or-opt
//! with waypoint re-optimisation and kicks; when some city members are
//! optional (a positive reward, no positive lower bound) and there is a
//! budget, a subset is chosen first (orienteering). The guess travels
//! through the waypoints, each pulled [`INSET`] toward the city's interior
//! for the dwell.

use crate::model::EvalError;
use crate::tgraph::{FunctionalKind, Geometry, Hints, LabelMap, Problem, SetRole};
use crate::GuessFn;
use std::sync::Arc;

use super::order::{anchors, best_order, Surrogate};
pub(super) use super::probe::max_norm;
use super::probe::{metric, speed_cols, threshold};
use super::tour::{self, Instance, SearchOptions};

/// Jacobian of a bound kernel as dense rows at `v`.
pub(super) fn dense_jac(b: &crate::tgraph::Bound, v: &[f64]) -> Result<Vec<Vec<f64>>, EvalError> {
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
pub(super) fn unit(row: &[f64]) -> Option<usize> {
    let nz: Vec<usize> = (0..row.len()).filter(|&c| row[c] != 0.0).collect();
    (nz.len() == 1 && (row[nz[0]] - 1.0).abs() < 1e-12).then(|| nz[0])
}

pub(crate) fn probe_point(problem: &Problem) -> Vec<f64> {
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
            } else {
                // A label offset from the vehicle (a camera footprint
                // `l = (x + h cos θ, …)`): the state with coefficient
                // exactly 1 is the vehicle's position, close enough for
                // orders and guesses.
                let pos: Vec<Option<usize>> = coords[..2]
                    .iter()
                    .map(|&c| {
                        let r = j.get(c)?;
                        let ones: Vec<usize> = (0..nx.min(r.len()))
                            .filter(|&s| (r[s] - 1.0).abs() < 1e-12)
                            .collect();
                        (ones.len() == 1).then(|| ones[0])
                    })
                    .collect();
                if let [Some(a), Some(b)] = pos[..] {
                    if a != b {
                        h.position = Some([a, b]);
                    }
                }
            }
        }
        if let LabelMap::Algebraic { first } = problem.label {
            // Implicit connexion `l_c - x_s = 0`: a path equality row whose
            // Jacobian is +1 on the label variable and -1 on one state
            // (either sign convention).
            let mut pos = [None, None];
            for pf in &problem.path {
                let j = dense_jac(&pf.g, &v)?;
                for (r, row) in j.iter().enumerate() {
                    if pf.lo.get(r) != pf.hi.get(r) || pf.lo.get(r) != Some(&0.0) {
                        continue;
                    }
                    let nz: Vec<usize> = (0..row.len()).filter(|&c| row[c] != 0.0).collect();
                    if nz.len() != 2 || (row[nz[0]] + row[nz[1]]).abs() > 1e-12 {
                        continue;
                    }
                    if row[nz[0]].abs() != 1.0 {
                        continue;
                    }
                    for (k, &c) in coords[..2].iter().enumerate() {
                        let lab = nx + first + c;
                        if nz.contains(&lab) {
                            let other = if nz[0] == lab { nz[1] } else { nz[0] };
                            if other < nx {
                                pos[k] = Some(other);
                            }
                        }
                    }
                }
            }
            if let [Some(a), Some(b)] = pos {
                h.position = Some([a, b]);
            }
        }
    }
    let nf = problem.functionals.len();
    if h.thresholds.len() != nf {
        let je = dense_jac(&problem.endpoint.f, &vec![0.0; problem.ne()])?;
        let head = 2 + 2 * nx;
        h.thresholds = (0..nf)
            .map(|k| threshold(problem, head + k, je[0][head + k]))
            .collect::<Result<_, _>>()?;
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
        if h.heading.is_none() && h.velocity.is_none() && h.position_rate.is_none() {
            h.heading = heading(problem, pos, &v)?;
            if let (None, Some((_, speed))) = (h.max_speed, h.heading) {
                h.max_speed = Some(speed);
            }
        }
        // Start / end from affine endpoint equalities on x(t0), x(tf).
        let ep = &problem.endpoint;
        let ne = problem.ne();
        let (start, end, out0, je) = endpoint_fixes(problem, &pos)?;
        if let (None, &[Some(a), Some(b)]) = (h.start, &start[..]) {
            h.start = Some([a, b]);
        }
        if let (None, &[Some(a), Some(b)]) = (h.end, &end[..]) {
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
        // Rewards: `-dJ/dF_k` (J is minimised; a maximised score enters
        // negated).
        let nf = problem.functionals.len();
        let head = 2 + 2 * nx;
        if h.scores.len() != nf {
            h.scores = (0..nf)
                .map(|k| {
                    let d = -je[0][head + k];
                    (d != 0.0 && d.is_finite()).then_some(d)
                })
                .collect();
        }
        // A travel budget: a row `c (tf - t0) + b0` bounded on the side
        // that caps `tf - t0`, or a finite upper bound on `tf`.
        if h.time_budget.is_none() {
            let mut budget = f64::INFINITY;
            for r in 0..ep.lo.len() {
                let nz: Vec<usize> = (0..ne).filter(|&c| je[r + 1][c] != 0.0).collect();
                if nz != [0, 1 + nx] {
                    continue;
                }
                let c = je[r + 1][1 + nx];
                if (je[r + 1][0] + c).abs() > 1e-12 * c.abs() {
                    continue;
                }
                let b0 = out0[r + 1];
                if c > 0.0 && ep.hi[r].is_finite() {
                    budget = budget.min((ep.hi[r] - b0) / c);
                } else if c < 0.0 && ep.lo[r].is_finite() {
                    budget = budget.min((ep.lo[r] - b0) / c);
                }
            }
            if problem.tf.1.is_finite() && problem.t0.0.is_finite() {
                budget = budget.min(problem.tf.1 - problem.t0.0);
            }
            h.time_budget = (budget.is_finite() && budget >= 0.0).then_some(budget);
        }
        if h.max_speed.is_none() {
            if let Some(cols) = speed_cols(problem, &h) {
                h.max_speed = max_norm(problem, &cols, &v)?;
            }
        }
        if let (None, Some(vel)) = (h.max_accel, h.velocity) {
            // Double integrator: the velocity states' rates are controls.
            let j = dense_jac(&problem.dynamics, &v)?;
            let d: Vec<Option<usize>> = vel.iter().map(|&s| unit(&j[s])).collect();
            if let [Some(a), Some(b)] = d[..] {
                if a >= nx && b >= nx && a != b && a < nx + problem.nu() && b < nx + problem.nu() {
                    h.acceleration = Some([a - nx, b - nx]);
                    h.max_accel = max_norm(problem, &[a, b], &v)?;
                }
            }
        }
    }
    Ok(h)
}

/// Start and end of the position columns `pos` where an affine endpoint
/// equality fixes `x(t0)` / `x(tf)` alone, with the endpoint function's
/// value and Jacobian at `e = 0`.
#[allow(clippy::type_complexity)]
pub(super) fn endpoint_fixes(
    problem: &Problem,
    pos: &[usize],
) -> Result<(Vec<Option<f64>>, Vec<Option<f64>>, Vec<f64>, Vec<Vec<f64>>), EvalError> {
    let nx = problem.nx();
    let ep = &problem.endpoint;
    let ne = problem.ne();
    let e0 = vec![0.0; ne];
    let mut out0 = vec![0.0; ep.lo.len() + 1];
    ep.f.kernel.eval(&e0, &ep.f.params, &mut out0)?;
    let je = dense_jac(&ep.f, &e0)?;
    let mut start = vec![None; pos.len()];
    let mut end = vec![None; pos.len()];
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
        for (k, &p) in pos.iter().enumerate() {
            if c == 1 + p {
                start[k] = Some(x);
            }
            if c == 2 + nx + p {
                end[k] = Some(x);
            }
        }
    }
    Ok((start, end, out0, je))
}

/// A state `θ` with `(x', y') = V (cos θ, sin θ)` for the position states,
/// `V > 0` the same at every probe (other states at the probe point).
fn heading(
    problem: &Problem,
    pos: [usize; 2],
    v0: &[f64],
) -> Result<Option<(usize, f64)>, EvalError> {
    let nx = problem.nx();
    let mut out = vec![0.0; problem.dynamics.kernel.nout()];
    'states: for s in (0..nx).filter(|s| !pos.contains(s)) {
        let mut speed = None;
        for th in [0.3, 1.9, -2.4, 4.0] {
            let mut v = v0.to_vec();
            v[s] = th;
            if problem
                .dynamics
                .kernel
                .eval(&v, &problem.dynamics.params, &mut out)
                .is_err()
            {
                continue 'states;
            }
            let (fx, fy) = (out[pos[0]], out[pos[1]]);
            let sp = fx.hypot(fy);
            let ok = sp > 1e-9
                && (fx - sp * f64::cos(th)).abs() <= 1e-9 * sp
                && (fy - sp * f64::sin(th)).abs() <= 1e-9 * sp
                && speed.is_none_or(|v: f64| (v - sp).abs() <= 1e-9 * sp);
            if !ok {
                continue 'states;
            }
            speed = Some(sp);
        }
        if let Some(sp) = speed {
            return Ok(Some((s, sp)));
        }
    }
    Ok(None)
}

/// A seeded start: the visiting order (city members, in order) and the guess
/// trajectory along it.
pub struct Seed {
    /// `(family, member)` of each visited city member, in order.
    pub order: Vec<(usize, usize)>,
    /// Length of the guess's route (through the inset waypoints, around
    /// forbidden sets).
    pub length: f64,
    /// Close-enough length of the order (through the waypoints on the
    /// cities' boundaries; obstacle detours estimated).
    pub tour_length: f64,
    /// Guessed final time (relative to `t0`).
    pub tf: f64,
    /// Per visited member, in order: guessed arrival and departure times
    /// (relative to `t0`).
    pub stops: Vec<(f64, f64)>,
    pub guess: GuessFn,
    /// Per visited member, in order: the close-enough waypoint (the point
    /// of the city a shortest tour in this order touches; the guess dwells
    /// at it pulled [`INSET`] of the way toward the city's interior, less
    /// when that route would not fit a travel budget).
    pub waypoints: Vec<[f64; 2]>,
    /// Per visited member, in order: the cell of its shape the visit uses
    /// ([`crate::shape::cells`]; 0 for a convex primitive).
    pub cells: Vec<usize>,
    /// Time of the leg costs, the order search and the guess.
    pub timings: super::Timings,
    /// Other first orders the search found on another cost (the plain
    /// close-enough order when the dwell cores chose `order`), for the
    /// order moves to re-solve before any neighbour.
    pub alternatives: Vec<Vec<(usize, usize)>>,
}

/// Fraction of the way from a close-enough waypoint toward the city's
/// anchor at which the guess dwells (the dwell phase needs the label
/// strictly inside, with a margin).
pub const INSET: f64 = 0.25;

/// [`INSET`] is scaled by this for a visit without a dwell time.
pub const POINT_INSET: f64 = 0.04;

/// Per city member (in `cities` order): its score (sum of the rewards of
/// its `W` functionals and of its thresholded ones, [`Hints::thresholds`])
/// and whether some functional on it has a positive lower bound (a visit
/// is required).
fn member_scores(
    problem: &Problem,
    hints: &Hints,
    cities: &[(usize, usize)],
) -> (Vec<f64>, Vec<bool>) {
    let mut score = vec![0.0; cities.len()];
    let mut required = vec![false; cities.len()];
    for (k, f) in problem.functionals.iter().enumerate() {
        let Some(c) = cities.iter().position(|&c| c == (f.family, f.member)) else {
            continue;
        };
        if let Some(Some(lb)) = hints.lower_bounds.get(k) {
            if *lb > 0.0 {
                required[c] = true;
            }
        }
        if matches!(f.kind, FunctionalKind::Walk) {
            if let Some(Some(s)) = hints.scores.get(k) {
                score[c] += s;
            }
        }
        if let Some(Some((_, reward))) = hints.thresholds.get(k) {
            score[c] += reward;
        }
    }
    (score, required)
}

/// The city members a route may skip: a reward in the objective (a score
/// on a `W`) and no positive lower bound on any functional of theirs
/// (orienteering). Empty when there is no travel budget.
pub fn optional_members(problem: &Problem, hints: &Hints) -> Vec<(usize, usize)> {
    let Some(pl) = Plane::of(problem, hints) else {
        return Vec::new();
    };
    if hints.time_budget.is_none() {
        return Vec::new();
    }
    let (score, required) = member_scores(problem, hints, &pl.cities);
    pl.cities
        .iter()
        .enumerate()
        .filter(|&(k, _)| !required[k] && score[k] > 0.0)
        .map(|(_, &c)| c)
        .collect()
}

/// Builds an order and a guess for the problem, or `None` when the hints
/// do not say where the vehicle's position is.
pub fn seed(problem: &Problem, hints: &Hints, speed_fraction: f64) -> Option<Seed> {
    seed_with_order(problem, hints, speed_fraction, None)
}

/// The plane picture of a problem the order search works on.
struct Plane {
    /// `(family, member)` of every city member with geometry.
    cities: Vec<(usize, usize)>,
    /// The geometry of each city the tour sees: its own, or for a shape
    /// made of several convex cells (set algebra) the chosen cell's
    /// polygon.
    city_geo: Vec<Geometry>,
    /// Per city, the convex cells a visit may use (one for a primitive)
    /// and the one chosen.
    choices: Vec<Vec<Geometry>>,
    chosen: Vec<usize>,
    obstacles: Vec<Geometry>,
    start: [f64; 2],
    end: [f64; 2],
    /// Surrogate points: start, the anchors, end.
    points: Vec<[f64; 2]>,
}

/// The convex plane pieces of a member: its geometry, or the polygons of
/// its shape's cells (set algebra); empty when neither is known.
pub(super) fn plane_cells(m: &crate::tgraph::Member) -> Vec<Geometry> {
    if let Some(g) = &m.geometry {
        return vec![g.clone()];
    }
    let Some(shape) = m.shape.as_ref().filter(|s| s.dim() == Some(2)) else {
        return Vec::new();
    };
    crate::shape::cells(shape)
        .unwrap_or_default()
        .iter()
        .filter_map(|c| c.polygon())
        .map(|vertices| Geometry::Polygon { vertices })
        .collect()
}

fn area_of(g: &Geometry) -> f64 {
    let (lo, hi) = super::order::bbox(g);
    (hi[0] - lo[0]) * (hi[1] - lo[1])
}

impl Plane {
    fn of(problem: &Problem, hints: &Hints) -> Option<Plane> {
        let mut cities = Vec::new();
        let mut city_geo = Vec::new();
        let mut choices = Vec::new();
        let mut chosen = Vec::new();
        let mut obstacles = Vec::new();
        for (fi, fam) in problem.sets.iter().enumerate() {
            for (mi, m) in fam.members.iter().enumerate() {
                let mut parts = plane_cells(m);
                if let (SetRole::City, true, None, Some(pos)) =
                    (fam.role, parts.is_empty(), &m.shape, hints.position)
                {
                    // An implicit city: a stand-in polygon from its set
                    // function (the dwell keeps the set function itself).
                    let from = hints.start.unwrap_or([0.0, 0.0]);
                    if let Some(g) = super::implicit::stand_in(problem, fi, mi, &pos, &from)
                        .and_then(|s| s.plane())
                    {
                        parts.push(g);
                    }
                }
                match fam.role {
                    SetRole::City if !parts.is_empty() && super::measured(problem, fi, mi) => {
                        // The largest cell first; the visits' neighbours
                        // pick the cell once the order is known.
                        let best = (0..parts.len())
                            .max_by(|&a, &b| area_of(&parts[a]).total_cmp(&area_of(&parts[b])))
                            .unwrap_or(0);
                        cities.push((fi, mi));
                        city_geo.push(parts[best].clone());
                        chosen.push(best);
                        choices.push(parts);
                    }
                    SetRole::Forbidden => obstacles.extend(parts),
                    SetRole::City => {}
                }
            }
        }
        let start = hints
            .start
            .or_else(|| city_geo.first().map(super::order::center))?;
        let end = hints.end.unwrap_or(start);
        let mut points = vec![start];
        points.extend(anchors(&city_geo, &obstacles));
        points.push(end);
        Some(Plane {
            cities,
            city_geo,
            choices,
            chosen,
            obstacles,
            start,
            end,
            points,
        })
    }
}

/// For cities of several cells: picks each visit's cell as the one the
/// walk between its neighbours' waypoints reaches most cheaply and
/// re-optimises the waypoints on the same order, until no pick changes
/// (at most 4 rounds).
fn settle_cells(
    mut inst: Instance,
    mut tr: tour::Tour,
    choices: &[Vec<Geometry>],
    chosen: &mut [usize],
) -> (Instance, tour::Tour) {
    if choices.iter().all(|c| c.len() <= 1) {
        return (inst, tr);
    }
    let d = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    for _ in 0..4 {
        let mut changed = false;
        for (k, &c) in tr.order.iter().enumerate() {
            if choices[c].len() <= 1 {
                continue;
            }
            let prev = if k == 0 {
                inst.start
            } else {
                tr.waypoints[k - 1]
            };
            let next = tr.waypoints.get(k + 1).copied().unwrap_or(inst.end);
            let cost = |g: &Geometry| {
                let q = tour::best_point(g, prev, next);
                d(prev, q) + d(q, next)
            };
            let best = (0..choices[c].len())
                .min_by(|&a, &b| cost(&choices[c][a]).total_cmp(&cost(&choices[c][b])))
                .unwrap_or(0);
            if best != chosen[c] && cost(&choices[c][best]) < cost(&choices[c][chosen[c]]) - 1e-12 {
                chosen[c] = best;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        let geo = choices
            .iter()
            .zip(chosen.iter())
            .map(|(g, &k)| g[k].clone())
            .collect();
        inst = Instance::with_obstacles(inst.start, inst.end, geo, inst.obstacles.clone(), None);
        tr = tour::optimize_waypoints(&inst, &tr.order);
    }
    (inst, tr)
}

/// The least scale of a dwell core ([`dwell_cores`]).
const CORE_MIN: f64 = 0.05;

/// Per city, the part of it a route should pass through so that crossing
/// it straight at `speed` takes the city's dwell time: a city of
/// (geometric-mean) radius `r` crossed on a chord of length `L = speed ×
/// dwell` has that chord within `sqrt(r² - (L/2)²)` of its centre, so the
/// city shrinks by that factor about its free anchor (to 5 % of its size
/// when `L >= 2r`: the vehicle must slow down inside it and should cross
/// its middle). The close-enough length on these cores is the order
/// search's cost for dwell cities (docs/SOLVING.md "Orders that see the
/// dwell"): on the boundary of a city the vehicle would have to stop, and
/// the close-enough order through the boundaries is not the order of the
/// shortest route (fastCEMTSPFN-2 family: 0.3-1.9 % longer routes than the
/// centre order's). `None` when no city has a dwell.
fn dwell_cores(
    problem: &Problem,
    hints: &Hints,
    cities: &[(usize, usize)],
    inst: &Instance,
) -> Option<Vec<Geometry>> {
    let speed = hints.max_speed.unwrap_or(1.0);
    let dwell: Vec<f64> = cities
        .iter()
        .map(|&c| dwell_of(problem, hints, c))
        .collect();
    if dwell.iter().all(|&d| d <= 0.0) {
        return None;
    }
    Some(
        inst.cities
            .iter()
            .zip(&inst.anchors)
            .zip(&dwell)
            .map(|((g, &p), &d)| {
                if d <= 0.0 {
                    return g.clone();
                }
                let r = mean_radius(g);
                let half = 0.5 * speed * d / r.max(1e-12);
                let s = (1.0 - half * half).max(0.0).sqrt().max(CORE_MIN);
                let at = |q: [f64; 2]| [p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1])];
                match g {
                    Geometry::Ellipse {
                        center,
                        axes,
                        angle,
                    } => Geometry::Ellipse {
                        center: at(*center),
                        axes: [s * axes[0], s * axes[1]],
                        angle: *angle,
                    },
                    Geometry::Box { lo, hi } => Geometry::Box {
                        lo: at(*lo),
                        hi: at(*hi),
                    },
                    Geometry::Polygon { vertices } => Geometry::Polygon {
                        vertices: vertices.iter().map(|&q| at(q)).collect(),
                    },
                }
            })
            .collect(),
    )
}

/// The instance the order is searched on: the cities' dwell cores
/// ([`dwell_cores`]) with the same forbidden sets and surrogate, or `None`
/// when no city has a dwell (the instance itself is the search's).
fn core_instance(
    problem: &Problem,
    hints: &Hints,
    cities: &[(usize, usize)],
    inst: &Instance,
    sur: &Surrogate,
) -> Option<Instance> {
    let core = dwell_cores(problem, hints, cities, inst)?;
    Some(Instance::with_obstacles(
        inst.start,
        inst.end,
        core,
        inst.obstacles.clone(),
        Some(sur),
    ))
}

/// Close-enough length (obstacle detours estimated) of each order of
/// `(family, member)` city members near the order `base`, in the order
/// search's terms (dwell cities by their cores, [`dwell_cores`]): the cost
/// by which order moves are ranked before they are re-solved. Each order
/// starts from `base`'s optimal waypoints and re-places only the visits
/// whose neighbours changed ([`tour::neighbour_lengths`]), so a whole
/// neighbourhood is ranked in O(N) per order.
pub fn order_lengths(
    problem: &Problem,
    hints: &Hints,
    base: &[(usize, usize)],
    orders: &[Vec<(usize, usize)>],
) -> Option<Vec<f64>> {
    let pl = Plane::of(problem, hints)?;
    let sur = Surrogate::shared(pl.points, &pl.obstacles);
    let inst = Instance::with_obstacles(pl.start, pl.end, pl.city_geo, pl.obstacles, Some(&*sur));
    let inst = core_instance(problem, hints, &pl.cities, &inst, &sur).unwrap_or(inst);
    let seq = |o: &[(usize, usize)]| -> Vec<usize> {
        o.iter()
            .filter_map(|c| pl.cities.iter().position(|x| x == c))
            .collect()
    };
    let base = tour::optimize_waypoints(&inst, &seq(base));
    let orders: Vec<Vec<usize>> = orders.iter().map(|o| seq(o)).collect();
    Some(tour::neighbour_lengths(
        &inst,
        &base,
        &orders,
        metric(problem, hints),
    ))
}

/// [`seed`] along a given order of `(family, member)` city members (members
/// without geometry or not in the problem are skipped; waypoints are still
/// optimised for it), or, when `order` is `None`, along the order (and for
/// orienteering the subset) searched on the close-enough length.
pub fn seed_with_order(
    problem: &Problem,
    hints: &Hints,
    speed_fraction: f64,
    order: Option<&[(usize, usize)]>,
) -> Option<Seed> {
    use super::Phase;
    let pos = hints.position?;
    let mut timings = super::Timings::default();
    let clock = std::time::Instant::now();
    let Plane {
        cities,
        city_geo,
        choices,
        mut chosen,
        obstacles,
        start,
        end,
        points,
    } = Plane::of(problem, hints)?;
    let n = cities.len();
    let sur = Surrogate::shared(points, &obstacles);
    let inst = Instance::with_obstacles(start, end, city_geo, obstacles, Some(&*sur));
    let clock = timings.since(Phase::Surrogate, clock);
    let (score, required) = member_scores(problem, hints, &cities);
    let max_speed = hints.max_speed.unwrap_or(1.0);
    // Orienteering: optional members with a reward and a travel budget.
    let op_budget = match (hints.time_budget, hints.max_speed) {
        (Some(tb), Some(vm)) if (0..n).any(|k| !required[k] && score[k] > 0.0) => Some((tb, vm)),
        _ => None,
    };
    // Orienteering: let the kick count decide rather than the clock (200
    // kicks take at most 1.4 s on the Chao sets unloaded; a 1 s cap missed
    // a budget on a loaded machine).
    let opts = if op_budget.is_some() {
        SearchOptions {
            time_limit: std::time::Duration::from_secs(3),
            ..SearchOptions::default()
        }
    } else {
        SearchOptions::default()
    };
    // Big instances need longer searches (bubbles4, 184 disks: 912.9 after
    // 1 s, 847.8 after 8 s, 815.6 after 20 s; team3_300, mean of 4 seeds:
    // 2.87% above the best known after 4 s, 2.74% after 8 s; team4_400
    // 2.39%, 1.72%): 1 s plus 20 ms per city.
    let opts = SearchOptions {
        time_limit: opts.time_limit + std::time::Duration::from_millis(20 * n as u64),
        ..opts
    };
    let mut alternatives = Vec::new();
    let tr = match order {
        Some(o) => {
            let seq: Vec<usize> = o
                .iter()
                .filter_map(|c| cities.iter().position(|x| x == c))
                .collect();
            tour::optimize_waypoints(&inst, &seq)
        }
        None => {
            match op_budget {
                Some((tb, vm)) => {
                    // Room for the dwell time of the required members and a
                    // little slack for the dwell margins.
                    let dwell: f64 = (0..n)
                        .filter(|&k| required[k])
                        .map(|k| dwell_of(problem, hints, cities[k]))
                        .sum();
                    let budget = ((tb - dwell) * vm * 0.999).max(0.0);
                    // Optional members spend their dwell only when visited,
                    // less a radius of it spent on the way through.
                    let service: Vec<f64> = (0..n)
                        .map(|k| match required[k] {
                            true => 0.0,
                            false => (dwell_of(problem, hints, cities[k]) * vm
                                - mean_radius(&inst.cities[k]))
                            .max(0.0),
                        })
                        .collect();
                    tour::orienteering(&inst, &score, &required, &service, budget, &opts)
                }
                None => {
                    let ids: Vec<usize> = (1..=n).collect();
                    let init: Vec<usize> = best_order(&sur.cost, 0, &ids, n + 1)
                        .into_iter()
                        .map(|c| c - 1)
                        .collect();
                    match core_instance(problem, hints, &cities, &inst, &sur) {
                        Some(core) => {
                            // Both orders: neither cost ranks every
                            // instance right (a second generated family: the core
                            // order 3.5 % shorter on one, 4.4 % longer on
                            // another), the order moves solve the other.
                            let order = tour::search(&core, &init, &opts).order;
                            let plain = tour::search(&inst, &init, &opts).order;
                            if plain != order {
                                alternatives.push(plain.iter().map(|&c| cities[c]).collect());
                            }
                            tour::optimize_waypoints(&inst, &order)
                        }
                        None => tour::search(&inst, &init, &opts),
                    }
                }
            }
        }
    };
    // Time-dependent cities (windows, moving sets): the order whose
    // schedule ends first, when it beats the plane order's.
    let tr = match (order, op_budget, super::timed::Schedule::of(problem, hints)) {
        (None, None, Some(sch)) if sch.len() == n => {
            let spatial: Vec<usize> = tr
                .order
                .iter()
                .filter_map(|&c| sch.index_of(cities[c]))
                .collect();
            let best = sch.best(std::slice::from_ref(&spatial));
            let seq: Vec<usize> = best
                .iter()
                .filter_map(|m| cities.iter().position(|c| c == m))
                .collect();
            let idx: Vec<usize> = best.iter().filter_map(|&m| sch.index_of(m)).collect();
            if seq.len() == n && sch.cost(&idx) < sch.cost(&spatial) - 1e-9 {
                tour::optimize_waypoints(&inst, &seq)
            } else {
                tr
            }
        }
        _ => tr,
    };
    let (inst, tr) = settle_cells(inst, tr, &choices, &mut chosen);
    let clock = timings.since(Phase::Orders, clock);
    let mut frac = INSET;
    let (inset, legs, length) = loop {
        // Bare visits (no dwell time) only need to be strictly inside:
        // a deep inset would lengthen a tour of many small cities by tens
        // of percent (bubbles2: 584 against the close-enough 429).
        let deep = tour::inset(&inst, &tr, frac);
        // Capped at a hundredth of the mean leg: on heavily overlapping
        // cities (CETSP team6_500, radius 27, legs of 0.5) a shift
        // proportional to the radius zig-zags the guess (313.9 against an
        // exact 272.2 through the waypoints themselves).
        let mean_leg = tr.length / (tr.order.len().max(1) as f64);
        let shallow = tour::inset_within(&inst, &tr, frac * POINT_INSET, 0.01 * mean_leg);
        let inset: Vec<[f64; 2]> = tr
            .order
            .iter()
            .enumerate()
            .map(|(k, &c)| {
                if dwell_of(problem, hints, cities[c]) > 0.0 {
                    deep[k]
                } else {
                    shallow[k]
                }
            })
            .collect();
        let legs = tour::route(&inst, &inset);
        let length = legs.iter().map(|l| tour::polyline_length(l)).sum::<f64>();
        // Under a budget, pull the dwell points in less when the inset
        // route would not fit.
        let over = op_budget.is_some_and(|(tb, vm)| length > tb * vm * 0.999);
        if !over || frac < 1e-3 {
            break (inset, legs, length);
        }
        frac *= 0.5;
    };
    // A constant-speed vehicle (unicycle) travels at its speed.
    let mut speed = match hints.heading {
        Some((_, v)) => v,
        None => max_speed * speed_fraction,
    };
    if let Some((tb, vm)) = op_budget {
        // Fit the guess into the budget when the fraction would not.
        let travel = tb
            - tr.order
                .iter()
                .map(|&k| dwell_of(problem, hints, cities[k]))
                .sum::<f64>();
        if travel > 0.0 && length / speed.max(1e-12) > 0.98 * travel {
            speed = (length / (0.98 * travel)).min(vm);
        }
    }
    // Knots of the guess route with a flag: must the vehicle stop there?
    // At every visit (the end of a leg) and at every corner sharper than
    // 20°; the polyline between two stops is one run.
    let mut pts: Vec<([f64; 2], bool)> = vec![(start, true)];
    for leg in &legs {
        for &p in leg.iter().skip(1) {
            pts.push((p, false));
        }
        if let Some(l) = pts.last_mut() {
            l.1 = true;
        }
    }
    for k in 1..pts.len().saturating_sub(1) {
        let (a, b, c) = (pts[k - 1].0, pts[k].0, pts[k + 1].0);
        let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]);
        let (nu, nv) = (u[0].hypot(u[1]), v[0].hypot(v[1]));
        if nu > 1e-12
            && nv > 1e-12
            && (u[0] * v[0] + u[1] * v[1]) / (nu * nv) < 20f64.to_radians().cos()
        {
            pts[k].1 = true;
        }
    }
    let mut runs: Vec<f64> = Vec::new();
    let mut run = 0.0;
    for k in 1..pts.len() {
        run += (pts[k].0[0] - pts[k - 1].0[0]).hypot(pts[k].0[1] - pts[k - 1].0[1]);
        if pts[k].1 {
            if run > 1e-12 {
                runs.push(run);
            }
            run = 0.0;
        }
    }
    // A double integrator whose acceleration limit is short of the guess
    // speed over a typical run (braking takes longer than a run, as in the
    // kinematic TSP) cannot fly the route at constant speed: the guess then
    // stops at every stop knot, flying each run with the time-optimal
    // accelerate-coast-brake profile at the same fraction of both limits,
    // so it is dynamically consistent (not a velocity that jumps at every
    // visit).
    let profile = match (hints.velocity, hints.acceleration, hints.max_accel) {
        (Some(_), Some(_), Some(amax)) if op_budget.is_none() && amax > 0.0 => {
            let am = amax * speed_fraction;
            runs.sort_by(f64::total_cmp);
            let median = runs.get(runs.len() / 2).copied().unwrap_or(0.0);
            (median > 0.0 && speed * speed / am > median).then_some(Profile { vm: speed, am })
        }
        _ => None,
    };
    // Timeline of (t, position) knots: each run at `speed` (or along the
    // profile), a dwell at the inset waypoint for the required duration
    // after each leg (none for a bare visit: the sequenced strategy makes
    // those zero-length point visits). `segs[k]` describes knot segment k
    // (knots k → k + 1) for the profile: its run's start time, length and
    // duration, and the distance along the run at the segment's start.
    let mut knots: Vec<(f64, [f64; 2])> = vec![(0.0, start)];
    let mut segs: Vec<Option<(f64, f64, f64, f64)>> = Vec::new();
    let mut t = 0.0;
    let mut times = Vec::with_capacity(tr.order.len());
    let mut k = 1;
    let mut leg_end = 0;
    for (li, leg) in legs.iter().enumerate() {
        leg_end += leg.len().saturating_sub(1);
        // Runs of this leg: knots k..=leg_end of `pts`.
        while k <= leg_end {
            let mut j = k;
            while !pts[j].1 && j < leg_end {
                j += 1;
            }
            let seg_len =
                |i: usize| (pts[i].0[0] - pts[i - 1].0[0]).hypot(pts[i].0[1] - pts[i - 1].0[1]);
            let len: f64 = (k..=j).map(seg_len).sum();
            let t_run = t;
            let dur = match profile {
                Some(pr) => pr.duration(len),
                None => len / speed.max(1e-9),
            };
            let mut dist = 0.0;
            for (i, &(p, _)) in pts.iter().enumerate().take(j + 1).skip(k) {
                let d0 = dist;
                dist += seg_len(i);
                let ti = match profile {
                    Some(pr) => t_run + pr.time_at(len, dist),
                    None => t_run + dist / speed.max(1e-9),
                };
                segs.push(Some((t_run, len, dur, d0)));
                knots.push((ti, p));
            }
            t = t_run + dur;
            if let Some(last) = knots.last_mut() {
                last.0 = t;
            }
            k = j + 1;
        }
        if let Some(&c) = tr.order.get(li) {
            let arrive = t;
            let p = inset[li];
            t += dwell_of(problem, hints, cities[c]);
            segs.push(None);
            knots.push((t, p));
            times.push((arrive, t));
        }
    }
    let t0 = problem.t0.0.max(problem.t0.0.min(problem.t0.1));
    let tf = t.max(1e-3);
    // Heading per knot segment (unwrapped; a dwell keeps the last one).
    let heading = hints.heading.map(|(s, _)| {
        let mut th = Vec::with_capacity(knots.len());
        let mut last: Option<f64> = None;
        for k in 1..knots.len() {
            let (a, b) = (knots[k - 1].1, knots[k].1);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let t = if dx.hypot(dy) > 1e-9 {
                let mut t = dy.atan2(dx);
                if let Some(l) = last {
                    let tau = std::f64::consts::TAU;
                    t += tau * ((l - t) / tau).round();
                }
                t
            } else {
                last.unwrap_or(0.0)
            };
            last = Some(t);
            th.push(t);
        }
        (s, th)
    });
    let knots = Arc::new(knots);
    let segs = Arc::new(segs);
    let vel = hints.velocity;
    let acc = hints.acceleration;
    let rate = hints.position_rate;
    let mid: Vec<f64> = problem.states.iter().map(|s| mid_of(s.lo, s.hi)).collect();
    let umid: Vec<f64> = problem
        .controls
        .iter()
        .map(|s| mid_of(s.lo, s.hi))
        .collect();
    // Algebraic labels (implicit connexion) start on the position they
    // equal.
    let algebraic = match problem.label {
        LabelMap::Algebraic { first } if first + 2 <= problem.nu() => Some(first),
        _ => None,
    };
    let guess: GuessFn = Arc::new(move |_phase, time: f64| {
        let tau = time - t0;
        let k = knots
            .partition_point(|kn| kn.0 <= tau)
            .clamp(1, knots.len().max(2) - 1);
        let (ta, pa) = knots[k - 1];
        let (tb, pb) = knots[k.min(knots.len() - 1)];
        let dt = (tb - ta).max(1e-12);
        let s = ((tau - ta) / dt).clamp(0.0, 1.0);
        let mut x = mid.clone();
        let mut u = umid.clone();
        let run = segs.get(k - 1).copied().flatten();
        let (p, w) = match (profile, acc, run) {
            (Some(pr), Some(ac), Some((t_run, len, dur, d0))) => {
                let sl = (pb[0] - pa[0]).hypot(pb[1] - pa[1]);
                let dir = if sl > 1e-12 {
                    [(pb[0] - pa[0]) / sl, (pb[1] - pa[1]) / sl]
                } else {
                    [0.0, 0.0]
                };
                let (d, sp, ac_along) = pr.at(len, dur, (tau - t_run).clamp(0.0, dur));
                let d = (d - d0).clamp(0.0, sl);
                u[ac[0]] = ac_along * dir[0];
                u[ac[1]] = ac_along * dir[1];
                (
                    [pa[0] + d * dir[0], pa[1] + d * dir[1]],
                    [sp * dir[0], sp * dir[1]],
                )
            }
            _ => (
                [pa[0] + s * (pb[0] - pa[0]), pa[1] + s * (pb[1] - pa[1])],
                [(pb[0] - pa[0]) / dt, (pb[1] - pa[1]) / dt],
            ),
        };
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
        if let Some(a) = algebraic {
            u[a] = p[0];
            u[a + 1] = p[1];
        }
        if let Some((s, th)) = &heading {
            if let Some(&t) = th.get(k - 1) {
                x[*s] = t;
            }
        }
        (x, u)
    });
    Some(Seed {
        order: tr.order.iter().map(|&s| cities[s]).collect(),
        tour_length: tr.length,
        length,
        tf,
        stops: times,
        guess,
        cells: tr.order.iter().map(|&c| chosen[c]).collect(),
        waypoints: tr.waypoints,
        timings: {
            timings.since(Phase::Guess, clock);
            timings
        },
        alternatives,
    })
}

/// Rest-to-rest travel along a straight segment at acceleration `am` and
/// speed at most `vm` (accelerate, coast, brake: the time-optimal profile).
#[derive(Clone, Copy, Debug)]
pub(super) struct Profile {
    pub(super) vm: f64,
    pub(super) am: f64,
}

impl Profile {
    /// Acceleration time and peak speed over a segment of length `len`.
    fn ramp(&self, len: f64) -> (f64, f64) {
        if len * self.am >= self.vm * self.vm {
            (self.vm / self.am, self.vm)
        } else {
            let t1 = (len / self.am).sqrt();
            (t1, self.am * t1)
        }
    }

    /// Time at which the rest-to-rest traversal of `len` has covered `d`.
    pub(super) fn time_at(&self, len: f64, d: f64) -> f64 {
        if len <= 0.0 {
            return 0.0;
        }
        let d = d.clamp(0.0, len);
        let (t1, vp) = self.ramp(len);
        let d1 = 0.5 * self.am * t1 * t1;
        let total = self.duration(len);
        if d <= d1 {
            (2.0 * d / self.am).sqrt()
        } else if d <= len - d1 {
            t1 + (d - d1) / vp
        } else {
            total - (2.0 * (len - d) / self.am).sqrt()
        }
    }

    pub(super) fn duration(&self, len: f64) -> f64 {
        if len <= 0.0 {
            return 0.0;
        }
        let (t1, vp) = self.ramp(len);
        2.0 * t1 + (len - vp * t1) / vp
    }

    /// Distance covered, speed and acceleration along the segment at time
    /// `tau` of a traversal lasting `dt` (the profile stretched to `dt`
    /// when `dt` exceeds the minimum).
    pub(super) fn at(&self, len: f64, dt: f64, tau: f64) -> (f64, f64, f64) {
        if len <= 0.0 || dt <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        // A slower traversal uses the same shape with a lower acceleration:
        // a(t) scaled by (T_min / dt)^2 covers `len` in `dt`.
        let tmin = self.duration(len);
        let k = (tmin / dt).min(1.0);
        let (t1, vp) = self.ramp(len);
        let (t1, vp, am) = (t1 / k, vp * k, self.am * k * k);
        if tau < t1 {
            (0.5 * am * tau * tau, am * tau, am)
        } else if tau < dt - t1 {
            (0.5 * am * t1 * t1 + vp * (tau - t1), vp, 0.0)
        } else {
            let r = dt - tau;
            (len - 0.5 * am * r * r, am * r, -am)
        }
    }
}

/// Dwell of a member in the guess: the largest lower bound of a
/// time-on-task functional on it, plus 10%.
pub(super) fn dwell_of(problem: &Problem, hints: &Hints, c: (usize, usize)) -> f64 {
    let mut dwell = 0.0_f64;
    for (k, f) in problem.functionals.iter().enumerate() {
        if (f.family, f.member) != c {
            continue;
        }
        // The functional's least value wanted: a lower bound, or the
        // threshold of its reward (met when the member is visited).
        let lb = hints.lower_bounds.get(k).copied().flatten();
        let th = hints.thresholds.get(k).copied().flatten().map(|t| t.0);
        let Some(want) = lb.into_iter().chain(th).reduce(f64::max) else {
            continue;
        };
        let need = match &f.kind {
            FunctionalKind::TimeOnTask => want,
            FunctionalKind::Return(rate) => {
                rate_inside(problem, hints, c, rate).map_or(0.0, |r| want / r)
            }
            FunctionalKind::Walk | FunctionalKind::Degree => 0.0,
        };
        if need.is_finite() {
            dwell = dwell.max(need);
        }
    }
    dwell * 1.1
}

/// The radius of the disk with the area of `g`.
fn mean_radius(g: &Geometry) -> f64 {
    match g {
        Geometry::Ellipse { axes, .. } => (axes[0] * axes[1]).sqrt(),
        Geometry::Box { lo, hi } => {
            ((hi[0] - lo[0]) * (hi[1] - lo[1]) / std::f64::consts::PI).sqrt()
        }
        Geometry::Polygon { vertices } => {
            (tgx_problem::shape::area(vertices).abs() / std::f64::consts::PI).sqrt()
        }
    }
}

/// The rate of a return functional `R[c](rate)` at the centre of member
/// `c` (the other variables at the probe point), when positive.
fn rate_inside(
    problem: &Problem,
    hints: &Hints,
    c: (usize, usize),
    rate: &crate::tgraph::Bound,
) -> Option<f64> {
    let mut v = probe_point(problem);
    let g = problem.sets.get(c.0)?.members.get(c.1)?.geometry.as_ref()?;
    if let Some(pos) = hints.position {
        let ctr = crate::plane::center(g);
        v[pos[0]] = ctr[0];
        v[pos[1]] = ctr[1];
    }
    let mut out = [0.0];
    rate.kernel.eval(&v, &rate.params, &mut out).ok()?;
    (out[0] > 0.0 && out[0].is_finite()).then_some(out[0])
}

pub(super) fn mid_of(lo: f64, hi: f64) -> f64 {
    match (lo.is_finite(), hi.is_finite()) {
        (true, true) => 0.5 * (lo + hi),
        (true, false) => lo.max(0.0),
        (false, true) => hi.min(0.0),
        (false, false) => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ad::Scalar;
    use crate::kernel_ad::AdFn;
    use crate::strategy::tests::{b, one_city};
    use crate::tgraph::{Endpoint, Functional, Geometry, Member};

    /// e = [t0, x1, x2, tf, x1, x2, W1, W2, W3] →
    /// [-(3 W1 + 5 W2 + 2 W3); tf - t0; x(t0); x(tf)].
    struct OpEnd;
    impl AdFn for OpEnd {
        fn nin(&self) -> usize {
            9
        }
        fn nparam(&self) -> usize {
            0
        }
        fn nout(&self) -> usize {
            6
        }
        fn eval<S: Scalar>(&self, e: &[S], _: &[f64], o: &mut [S]) {
            o[0] = -(e[6] * 3.0 + e[7] * 5.0 + e[8] * 2.0);
            o[1] = e[3] - e[0];
            o[2] = e[1];
            o[3] = e[2];
            o[4] = e[4];
            o[5] = e[5];
        }
    }

    /// Orienteering with three disks around the origin and a time budget
    /// of 6 at unit speed: A (score 3, tour alone 3), B (score 5, alone 4),
    /// C (score 2, alone 7); {A, B} (≈ 5.6) is the best subset.
    fn op3() -> Problem {
        let mut p = one_city();
        let disk = |c: [f64; 2]| Member {
            shape: None,
            index: 1,
            params: vec![c[0], c[1], 0.5],
            window: None,
            geometry: Some(Geometry::Ellipse {
                center: c,
                axes: [0.5, 0.5],
                angle: 0.0,
            }),
        };
        p.sets[0].members = vec![disk([2.0, 0.0]), disk([0.0, 2.5]), disk([-4.0, 0.0])];
        p.functionals = (0..3)
            .map(|m| Functional {
                name: format!("W[C[{}]]", m + 1),
                kind: FunctionalKind::Walk,
                family: 0,
                member: m,
            })
            .collect();
        p.tf = (0.0, f64::INFINITY);
        p.endpoint = Endpoint {
            f: b(OpEnd, vec![]),
            lo: vec![f64::NEG_INFINITY, 0.0, 0.0, 0.0, 0.0],
            hi: vec![6.0, 0.0, 0.0, 0.0, 0.0],
            names: (0..5).map(|k| format!("row{k}")).collect(),
        };
        p
    }

    /// `-(3 [F1 >= 0.7] + 5 [F2 >= 1234.5]) + F3 - (tf - t0)`, rows as in
    /// [`OpEnd`]: two clean steps, a slope and a step with a slope.
    struct StepEnd;
    impl AdFn for StepEnd {
        fn nin(&self) -> usize {
            9
        }
        fn nparam(&self) -> usize {
            0
        }
        fn nout(&self) -> usize {
            6
        }
        fn eval<S: Scalar>(&self, e: &[S], _: &[f64], o: &mut [S]) {
            let step = |x: S, th: f64| S::cst(if x.value() >= th { 1.0 } else { 0.0 });
            o[0] = -(step(e[6], 0.7) * 3.0 + step(e[7], 1234.5) * 5.0) + e[8];
            o[1] = e[3] - e[0];
            o[2] = e[1];
            o[3] = e[2];
            o[4] = e[4];
            o[5] = e[5];
        }
    }

    /// The thresholds and rewards of clean steps are read off the endpoint
    /// to the last bit; a functional with a slope has none.
    #[test]
    fn thresholds_are_read_off_the_objective() {
        let mut p = op3();
        p.endpoint.f = b(StepEnd, vec![]);
        let h = infer_hints(&p).expect("hints");
        assert_eq!(h.thresholds.len(), 3);
        let (th, reward) = h.thresholds[0].expect("a step on F1");
        assert_eq!((th, reward), (0.7, 3.0));
        let (th, reward) = h.thresholds[1].expect("a step on F2");
        assert_eq!((th, reward), (1234.5, 5.0));
        assert_eq!(h.thresholds[2], None, "F3 has a slope");
        // Scored members are optional under the budget.
        assert_eq!(optional_members(&p, &h).len(), 2);
    }

    /// The rest-to-rest profile covers its segment, starts and ends at
    /// rest, keeps both limits, and `time_at` inverts the distance; a
    /// slower traversal (stretched) still covers the segment.
    #[test]
    fn rest_to_rest_profile_is_consistent() {
        let pr = Profile { vm: 2.1, am: 1.05 };
        for len in [0.3, 4.2, 25.0] {
            let dt = pr.duration(len);
            // Short segments never reach vm: triangle profile 2 sqrt(L/a).
            if len * pr.am < pr.vm * pr.vm {
                assert!((dt - 2.0 * (len / pr.am).sqrt()).abs() < 1e-12);
            } else {
                assert!((dt - (len / pr.vm + pr.vm / pr.am)).abs() < 1e-12);
            }
            for stretch in [1.0, 1.7] {
                let t_all = dt * stretch;
                let (d0, v0, _) = pr.at(len, t_all, 0.0);
                let (d1, v1, _) = pr.at(len, t_all, t_all);
                assert!(d0.abs() < 1e-12 && v0.abs() < 1e-12);
                assert!(
                    (d1 - len).abs() < 1e-9 && v1.abs() < 1e-9,
                    "{len} {stretch}: {d1} {v1}"
                );
                let mut last = 0.0;
                for k in 0..=200 {
                    let t = t_all * k as f64 / 200.0;
                    let (d, v, a) = pr.at(len, t_all, t);
                    assert!(d >= last - 1e-12 && v <= pr.vm + 1e-12 && a.abs() <= pr.am + 1e-12);
                    last = d;
                }
            }
            for f in [0.0, 0.1, 0.5, 0.93, 1.0] {
                let d = f * len;
                let t = pr.time_at(len, d);
                assert!(
                    (pr.at(len, dt, t).0 - d).abs() < 1e-9 * len.max(1.0),
                    "{len} {f}"
                );
            }
        }
    }

    #[test]
    fn orienteering_hints_and_subset_are_inferred() {
        let p = op3();
        let h = infer_hints(&p).unwrap();
        assert_eq!(h.scores, vec![Some(3.0), Some(5.0), Some(2.0)]);
        assert_eq!(h.time_budget, Some(6.0));
        assert_eq!(h.lower_bounds, vec![None, None, None]);
        assert!((h.max_speed.unwrap() - 1.0).abs() < 1e-9);
        let s = seed(&p, &h, 0.7).unwrap();
        let mut visited: Vec<usize> = s.order.iter().map(|c| c.1).collect();
        visited.sort_unstable();
        assert_eq!(visited, vec![0, 1]);
        // The guess fits the budget (sped up beyond 0.7 of the limit).
        assert!(s.tf <= 6.0 && s.length <= 6.0, "{} {}", s.tf, s.length);
        assert_eq!(s.waypoints.len(), 2);
        // Dwell points are strictly inside their disks.
        for (k, &(_, m)) in s.order.iter().enumerate() {
            let g = p.sets[0].members[m].geometry.as_ref().unwrap();
            let w = s.waypoints[k];
            assert!(super::super::order::phi(g, w) <= 1e-9);
            // A bare visit is a point: zero dwell, strictly inside.
            let (a, d) = s.stops[k];
            assert_eq!(a, d);
            let (x, _) = (s.guess)(0, d);
            assert!(super::super::order::phi(g, [x[0], x[1]]) < -1e-3, "{x:?}");
        }
    }

    #[test]
    fn a_required_member_is_kept_in_the_orienteering_subset() {
        // Make C required by a lower bound on its W: W3 >= 1.
        let mut p = op3();
        let mut h = infer_hints(&p).unwrap();
        h.lower_bounds = vec![None, None, Some(1.0)];
        p.hints = h.clone();
        let s = seed(&p, &h, 0.7).unwrap();
        let visited: Vec<usize> = s.order.iter().map(|c| c.1).collect();
        // C alone costs 7 > 6: required anyway; nothing else fits.
        assert!(visited.contains(&2), "{visited:?}");
    }
}
