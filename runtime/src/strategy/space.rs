//! Orders and guesses for label spaces other than the plane (docs/SOLVING.md,
//! "Other dimensions"): a drone visiting balls and boxes in 3D, a point on
//! a line visiting intervals.
//!
//! The plane's tour search ([`super::tour`]) works on 2D geometry; here
//! every city member is a set of convex cells ([`crate::shape::cells`]) of
//! any dimension, each with a deep *anchor* point. The order is the
//! nearest-neighbour path through the anchors improved by 2-opt and
//! or-opt ([`super::order::best_order`]); a union city uses the cell its
//! neighbours reach most cheaply; each waypoint is the point of the cell
//! nearest the segment between its neighbours, pulled toward the anchor.
//! The guess flies the polyline rest to rest (accelerate, coast, brake
//! for a double integrator) and dwells at each waypoint. A leg through a
//! static forbidden cell gets a corner beside it ([`detour`]; a straight
//! guess through a ball's centre was a saddle the NLP did not leave); the
//! NLP's rows keep the route out and the exact verification judges it.

use std::sync::Arc;

use super::guess::{
    self, dense_jac, dwell_of, endpoint_fixes, max_norm, mid_of, probe_point, unit, Profile, Seed,
};
use crate::model::EvalError;
use crate::shape::{cells, Cell, Shape};
use crate::tgraph::{Hints, LabelMap, Problem, SetRole};
use crate::GuessFn;

/// What the guess needs to know about the vehicle in `d` dimensions.
#[derive(Clone, Debug, PartialEq)]
pub struct SpaceHints {
    /// The states equal to the label's coordinates.
    pub position: Vec<usize>,
    /// States that are the position's rates (double integrator).
    pub velocity: Option<Vec<usize>>,
    /// Controls that are the position's rates (single integrator).
    pub rate: Option<Vec<usize>>,
    /// Controls that are the velocity's rates.
    pub accel: Option<Vec<usize>>,
    pub max_speed: Option<f64>,
    pub max_accel: Option<f64>,
    pub start: Option<Vec<f64>>,
    pub end: Option<Vec<f64>>,
}

/// The label dimension of the problem's city members when it is not the
/// plane's (every city member with a shape of the same dimension `d ≠ 2`).
pub fn dimension(problem: &Problem) -> Option<usize> {
    let mut dim = None;
    for fam in problem.sets.iter().filter(|f| f.role == SetRole::City) {
        for m in &fam.members {
            // Without a shape (an implicit set): the coordinates it is on.
            let d = match &m.shape {
                Some(s) => s.dim()?,
                None if !fam.coords.is_empty() => fam.coords.len(),
                None => return None,
            };
            if dim.is_some_and(|x| x != d) {
                return None;
            }
            dim = Some(d);
        }
    }
    dim.filter(|&d| d != 2)
}

/// The position columns of the label coordinates `0..d` (an explicit label
/// whose coordinates are states), and their rates.
pub fn infer(problem: &Problem, d: usize) -> Result<Option<SpaceHints>, EvalError> {
    let nx = problem.nx();
    let nu = problem.nu();
    let v = probe_point(problem);
    let LabelMap::Explicit(label) = &problem.label else {
        return Ok(None);
    };
    let coords: Vec<usize> = problem
        .sets
        .first()
        .map(|f| f.coords.clone())
        .filter(|c| c.len() == d)
        .unwrap_or_else(|| (0..d).collect());
    let j = dense_jac(label, &v)?;
    let position: Option<Vec<usize>> = coords
        .iter()
        .map(|&c| j.get(c).and_then(|r| unit(r)).filter(|&s| s < nx))
        .collect();
    let Some(position) = position else {
        return Ok(None);
    };
    let jd = dense_jac(&problem.dynamics, &v)?;
    let rates = |cols: &[usize]| -> Option<Vec<usize>> {
        cols.iter()
            .map(|&c| jd.get(c).and_then(|r| unit(r)))
            .collect()
    };
    let (mut velocity, mut rate, mut accel) = (None, None, None);
    if let Some(r) = rates(&position) {
        if r.iter().all(|&c| c < nx) {
            if let Some(a) = rates(&r).filter(|a| a.iter().all(|&c| c >= nx && c < nx + nu)) {
                accel = Some(a.iter().map(|c| c - nx).collect::<Vec<_>>());
            }
            velocity = Some(r);
        } else if r.iter().all(|&c| c >= nx && c < nx + nu) {
            rate = Some(r.iter().map(|c| c - nx).collect::<Vec<_>>());
        }
    }
    let speed_cols: Option<Vec<usize>> = match (&velocity, &rate) {
        (Some(v), _) => Some(v.clone()),
        (None, Some(w)) => Some(w.iter().map(|c| nx + c).collect()),
        _ => None,
    };
    let max_speed = match &speed_cols {
        Some(c) => max_norm(problem, c, &v)?,
        None => None,
    };
    let max_accel = match &accel {
        Some(a) => max_norm(problem, &a.iter().map(|c| nx + c).collect::<Vec<_>>(), &v)?,
        None => None,
    };
    let (start, end, _, _) = endpoint_fixes(problem, &position)?;
    let all = |x: Vec<Option<f64>>| x.into_iter().collect::<Option<Vec<f64>>>();
    Ok(Some(SpaceHints {
        position,
        velocity,
        rate,
        accel,
        max_speed,
        max_accel,
        start: all(start),
        end: all(end),
    }))
}

/// Depth of `p` in a cell: the least of `-phi` over its primitives and
/// `phi` over the ellipsoids it lies outside (> 0 strictly inside).
fn depth(cell: &Cell, p: &[f64]) -> f64 {
    let a = cell.inside.iter().map(|s| -s.phi(p));
    let b = cell.outside.iter().map(|s| s.phi(p));
    a.chain(b).fold(f64::INFINITY, f64::min)
}

/// The `k`-th point of the Halton sequence in the box `lo..hi`.
fn halton(k: usize, lo: &[f64], hi: &[f64]) -> Vec<f64> {
    const PRIMES: [usize; 8] = [2, 3, 5, 7, 11, 13, 17, 19];
    lo.iter()
        .zip(hi)
        .enumerate()
        .map(|(j, (l, h))| {
            let base = PRIMES[j % PRIMES.len()];
            let (mut f, mut r, mut i) = (1.0, 0.0, k + 1);
            while i > 0 {
                f /= base as f64;
                r += f * (i % base) as f64;
                i /= base;
            }
            l + r * (h - l)
        })
        .collect()
}

/// A deep point of a cell: the best of the primitives' centres and 400
/// Halton points of its bounding box, by [`depth`]; `None` if none is
/// inside.
pub fn anchor(cell: &Cell) -> Option<Vec<f64>> {
    samples(cell).map(|mut s| s.swap_remove(0))
}

/// The deepest point of a cell (its [`anchor`]) followed by up to 48
/// other inside points spread over it (Halton order), or `None`.
fn samples(cell: &Cell) -> Option<Vec<Vec<f64>>> {
    let d = cell.inside.first().or(cell.outside.first())?.dim()?;
    let (mut lo, mut hi) = (vec![f64::NEG_INFINITY; d], vec![f64::INFINITY; d]);
    let mut cands = Vec::new();
    for s in &cell.inside {
        if let Some((l, h)) = s.bounds() {
            for k in 0..d {
                lo[k] = lo[k].max(l[k]);
                hi[k] = hi[k].min(h[k]);
            }
            cands.push(
                l.iter()
                    .zip(&h)
                    .map(|(a, b)| 0.5 * (a + b))
                    .collect::<Vec<f64>>(),
            );
        }
    }
    if lo.iter().chain(&hi).any(|x| !x.is_finite()) || lo.iter().zip(&hi).any(|(l, h)| l > h) {
        return None;
    }
    cands.extend((0..400).map(|k| halton(k, &lo, &hi)));
    let scored: Vec<(f64, Vec<f64>)> = cands.into_iter().map(|p| (depth(cell, &p), p)).collect();
    let best = scored
        .iter()
        .enumerate()
        .max_by(|a, b| a.1 .0.total_cmp(&b.1 .0))?
        .0;
    if scored[best].0 <= 0.0 {
        return None;
    }
    let mut out = vec![scored[best].1.clone()];
    out.extend(
        scored
            .iter()
            .enumerate()
            .filter(|&(k, (d, _))| k != best && *d > 0.0)
            .map(|(_, (_, p))| p.clone())
            .take(48),
    );
    Some(out)
}

/// The polyline of a guess leg from `a` to `b` around the forbidden cells
/// `forbid` (each with its deepest point): where the straight leg passes
/// through a cell, a corner is put outside it, beside the cell's deepest
/// point on the side the leg passes (a fixed perpendicular when the leg
/// goes through that point). A straight guess through the centre of a
/// forbidden ball is a saddle of the NLP: it ended infeasible, where
/// 0.05 off the axis verified.
fn detour(a: &[f64], b: &[f64], forbid: &[(Cell, Vec<f64>)]) -> Vec<Vec<f64>> {
    let mut poly = vec![a.to_vec(), b.to_vec()];
    for (cell, c) in forbid {
        // The first segment of the polyline through the cell.
        let Some(i) = (0..poly.len() - 1).find(|&i| {
            (0..=32).any(|k| {
                let t = k as f64 / 32.0;
                let p: Vec<f64> = poly[i]
                    .iter()
                    .zip(&poly[i + 1])
                    .map(|(x, y)| x + t * (y - x))
                    .collect();
                depth(cell, &p) > 0.0
            })
        }) else {
            continue;
        };
        let (p0, p1) = (poly[i].clone(), poly[i + 1].clone());
        let len = dist(&p0, &p1);
        if len <= 1e-12 {
            continue;
        }
        let dir: Vec<f64> = p0.iter().zip(&p1).map(|(x, y)| (y - x) / len).collect();
        let m = nearest_on(&p0, &p1, c);
        let mut off: Vec<f64> = m.iter().zip(c).map(|(x, y)| x - y).collect();
        let mut norm = off.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm < 1e-6 * (1.0 + len) {
            // Through the deepest point: the axis least along the leg,
            // made perpendicular to it.
            let k = (0..dir.len())
                .min_by(|&i, &j| dir[i].abs().total_cmp(&dir[j].abs()))
                .unwrap_or(0);
            off = (0..dir.len())
                .map(|i| if i == k { 1.0 } else { 0.0 } - dir[k] * dir[i])
                .collect();
            norm = off.iter().map(|x| x * x).sum::<f64>().sqrt();
        }
        if norm <= 1e-12 {
            continue;
        }
        let u: Vec<f64> = off.iter().map(|x| x / norm).collect();
        let at = |r: f64| -> Vec<f64> { c.iter().zip(&u).map(|(x, y)| x + r * y).collect() };
        // The cell's extent along `u` from its deepest point.
        let mut r = 1e-3 * (1.0 + len);
        let mut grown = 0;
        while depth(cell, &at(r)) > 0.0 && grown < 60 {
            r *= 2.0;
            grown += 1;
        }
        if depth(cell, &at(r)) > 0.0 {
            continue;
        }
        let (_, hi) = bisect_boundary(cell, 0.0, r, &at);
        poly.insert(i + 1, at(1.25 * hi + 1e-3 * (1.0 + len)));
    }
    poly
}

/// The crossing of the cell's boundary on the path `at(s)`, `s` in
/// `[lo, hi]` with `at(lo)` inside and `at(hi)` outside: the bracket after
/// 40 bisections.
fn bisect_boundary(
    cell: &Cell,
    mut lo: f64,
    mut hi: f64,
    at: &dyn Fn(f64) -> Vec<f64>,
) -> (f64, f64) {
    for _ in 0..40 {
        let m = 0.5 * (lo + hi);
        if depth(cell, &at(m)) > 0.0 {
            lo = m;
        } else {
            hi = m;
        }
    }
    (lo, hi)
}

/// The point at arc length `s` along `poly`, and the direction there.
fn along_poly(poly: &[Vec<f64>], s: f64) -> (Vec<f64>, Vec<f64>) {
    let mut left = s.max(0.0);
    let n = poly.len();
    for i in 0..n.saturating_sub(1) {
        let (p, q) = (&poly[i], &poly[i + 1]);
        let l = dist(p, q);
        if left <= l || i + 2 == n {
            let t = if l > 1e-12 { (left / l).min(1.0) } else { 0.0 };
            let at = p.iter().zip(q).map(|(x, y)| x + t * (y - x)).collect();
            let d = if l > 1e-12 {
                p.iter().zip(q).map(|(x, y)| (y - x) / l).collect()
            } else {
                vec![0.0; p.len()]
            };
            return (at, d);
        }
        left -= l;
    }
    let last = poly.last().cloned().unwrap_or_default();
    let d = vec![0.0; last.len()];
    (last, d)
}

fn polyline_len(poly: &[Vec<f64>]) -> f64 {
    poly.windows(2).map(|w| dist(&w[0], &w[1])).sum()
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// The point of segment `a`–`b` nearest `p`.
fn nearest_on(a: &[f64], b: &[f64], p: &[f64]) -> Vec<f64> {
    let ab: Vec<f64> = a.iter().zip(b).map(|(x, y)| y - x).collect();
    let l2: f64 = ab.iter().map(|x| x * x).sum();
    let t = if l2 <= 1e-300 {
        0.0
    } else {
        (p.iter()
            .zip(a)
            .zip(&ab)
            .map(|((p, a), d)| (p - a) * d)
            .sum::<f64>()
            / l2)
            .clamp(0.0, 1.0)
    };
    a.iter().zip(&ab).map(|(x, d)| x + t * d).collect()
}

/// From the anchor toward `q`: the farthest point still in the cell, then
/// pulled back `inset` of the way to the anchor.
fn toward(cell: &Cell, anchor: &[f64], q: &[f64], inset: f64) -> Vec<f64> {
    let at = |s: f64| -> Vec<f64> { anchor.iter().zip(q).map(|(a, b)| a + s * (b - a)).collect() };
    let s = if depth(cell, &at(1.0)) > 0.0 {
        1.0
    } else {
        bisect_boundary(cell, 0.0, 1.0, &at).0
    };
    at(s * (1.0 - inset))
}

/// A city member seen by the search: its cells, their anchors and inside
/// samples (the anchor first).
struct Site {
    member: (usize, usize),
    cells: Vec<Cell>,
    /// Each cell's index in [`cells`] of the member's shape (empty cells,
    /// which have no samples, are left out here).
    index: Vec<usize>,
    anchors: Vec<Vec<f64>>,
    samples: Vec<Vec<Vec<f64>>>,
}

impl Site {
    /// The best waypoint in cell `c` between `prev` and `next`: from each
    /// inside sample, the farthest point of the cell toward the segment;
    /// then pulled `inset` of the way back to that sample. Samples spread
    /// over the cell keep a symmetric start (a route along an axis of a
    /// shell) from pinning the waypoint to a saddle.
    fn waypoint(&self, c: usize, prev: &[f64], next: &[f64], inset: f64) -> (f64, Vec<f64>) {
        let mut best: Option<(f64, Vec<f64>, Vec<f64>)> = None;
        for s in &self.samples[c] {
            let w = toward(&self.cells[c], s, &nearest_on(prev, next, s), 0.0);
            let cost = dist(prev, &w) + dist(&w, next);
            if best.as_ref().is_none_or(|b| cost < b.0 - 1e-12) {
                best = Some((cost, w, s.clone()));
            }
        }
        match best {
            Some((cost, w, s)) => (
                cost,
                s.iter()
                    .zip(&w)
                    .map(|(a, b)| a + (1.0 - inset) * (b - a))
                    .collect(),
            ),
            None => (f64::INFINITY, self.anchors[c].clone()),
        }
    }
}

/// Builds an order and a guess in `d ≠ 2` dimensions, along `order` when
/// given (members not among the problem's cities are skipped).
pub fn seed(
    problem: &Problem,
    hints: &Hints,
    sh: &SpaceHints,
    speed_fraction: f64,
    order: Option<&[(usize, usize)]>,
) -> Option<Seed> {
    let clock = std::time::Instant::now();
    let mut timings = super::Timings::default();
    let d = sh.position.len();
    let mut sites = Vec::new();
    for (fi, fam) in problem.sets.iter().enumerate() {
        if fam.role != SetRole::City {
            continue;
        }
        for (mi, m) in fam.members.iter().enumerate() {
            if !super::measured(problem, fi, mi) {
                continue;
            }
            let stand_in;
            let shape: &Shape = match m.shape.as_ref() {
                Some(s) => s,
                None => {
                    // An implicit city: a stand-in for the search only.
                    let from = sh.start.clone().unwrap_or_else(|| vec![0.0; d]);
                    match super::implicit::stand_in(problem, fi, mi, &sh.position, &from) {
                        Some(s) => {
                            stand_in = s;
                            &stand_in
                        }
                        None => continue,
                    }
                }
            };
            let (mut cs, mut anchors, mut spread) = (Vec::new(), Vec::new(), Vec::new());
            let mut index = Vec::new();
            for (k, c) in cells(shape)?.into_iter().enumerate() {
                if let Some(smp) = samples(&c) {
                    anchors.push(smp[0].clone());
                    spread.push(smp);
                    cs.push(c);
                    index.push(k);
                }
            }
            if !cs.is_empty() {
                sites.push(Site {
                    member: (fi, mi),
                    index,
                    cells: cs,
                    anchors,
                    samples: spread,
                });
            }
        }
    }
    // Static forbidden cells of the label's dimension, each with its
    // deepest point (guess legs go around them).
    let mut forbid: Vec<(Cell, Vec<f64>)> = Vec::new();
    for fam in problem.sets.iter().filter(|f| f.role == SetRole::Forbidden) {
        for m in fam.members.iter().filter(|m| m.window.is_none()) {
            let Some(shape) = m.shape.as_ref().filter(|s| s.dim() == Some(d)) else {
                continue;
            };
            for c in cells(shape).unwrap_or_default() {
                if let Some(a) = anchor(&c) {
                    forbid.push((c, a));
                }
            }
        }
    }
    let n = sites.len();
    let start = sh
        .start
        .clone()
        .or_else(|| sites.first().map(|s| s.anchors[0].clone()))?;
    let end = sh.end.clone().unwrap_or_else(|| start.clone());
    if start.len() != d || end.len() != d {
        return None;
    }
    // The visiting sequence (indices into `sites`).
    let seq: Vec<usize> = match order {
        Some(o) => o
            .iter()
            .filter_map(|c| sites.iter().position(|s| s.member == *c))
            .collect(),
        None => {
            // Nodes: 0 = start, 1..=n the sites' first anchors, n + 1 = end.
            let mut pts = vec![start.clone()];
            pts.extend(sites.iter().map(|s| s.anchors[0].clone()));
            pts.push(end.clone());
            let cost: Vec<Vec<f64>> = pts
                .iter()
                .map(|a| pts.iter().map(|b| dist(a, b)).collect())
                .collect();
            let ids: Vec<usize> = (1..=n).collect();
            super::order::best_order(&cost, 0, &ids, n + 1)
                .into_iter()
                .map(|c| c - 1)
                .collect()
        }
    };
    let k = seq.len();
    // Cells and waypoints: Gauss–Seidel sweeps over the visits.
    let mut cell = vec![0usize; k];
    let mut way: Vec<Vec<f64>> = seq.iter().map(|&s| sites[s].anchors[0].clone()).collect();
    for _ in 0..4 {
        for j in 0..k {
            let site = &sites[seq[j]];
            let prev = if j == 0 {
                start.clone()
            } else {
                way[j - 1].clone()
            };
            let next = way.get(j + 1).cloned().unwrap_or_else(|| end.clone());
            let dwell = dwell_of(problem, hints, site.member) > 0.0;
            let inset = if dwell {
                guess::INSET
            } else {
                guess::INSET * guess::POINT_INSET
            };
            let (c, w) = (0..site.cells.len())
                .map(|c| (c, site.waypoint(c, &prev, &next, inset)))
                .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
                .map(|(c, (_, w))| (c, w))
                .unwrap_or((0, site.anchors[0].clone()));
            // The index among all of the member's cells (the dwell rows
            // count the empty ones too).
            cell[j] = site.index.get(c).copied().unwrap_or(c);
            way[j] = w;
        }
    }
    let clock = timings.since(super::Phase::Orders, clock);
    // The timeline: rest-to-rest legs between stops, a dwell at each
    // waypoint.
    let vmax = sh.max_speed.unwrap_or(1.0);
    let speed = vmax * speed_fraction;
    let profile = match (sh.accel.as_ref(), sh.max_accel) {
        (Some(_), Some(am)) if am > 0.0 => Some(Profile {
            vm: speed,
            am: am * speed_fraction,
        }),
        _ => None,
    };
    let mut stops_pts = vec![start.clone()];
    stops_pts.extend(way.iter().cloned());
    stops_pts.push(end.clone());
    // Per leg: (t_start, duration, polyline around the forbidden cells).
    let mut legs: Vec<(f64, f64, Vec<Vec<f64>>)> = Vec::with_capacity(k + 1);
    let mut stops = Vec::with_capacity(k);
    let mut t = 0.0;
    let mut length = 0.0;
    for l in 0..=k {
        let poly = detour(&stops_pts[l], &stops_pts[l + 1], &forbid);
        let len = polyline_len(&poly);
        length += len;
        let dur = match profile {
            Some(p) => p.duration(len),
            None => len / speed.max(1e-9),
        };
        legs.push((t, dur, poly));
        t += dur;
        if l < k {
            let arrive = t;
            t += dwell_of(problem, hints, sites[seq[l]].member);
            stops.push((arrive, t));
        }
    }
    let tf = t.max(1e-3);
    let t0 = problem.t0.0.max(problem.t0.0.min(problem.t0.1));
    let mid: Vec<f64> = problem.states.iter().map(|s| mid_of(s.lo, s.hi)).collect();
    let umid: Vec<f64> = problem
        .controls
        .iter()
        .map(|s| mid_of(s.lo, s.hi))
        .collect();
    let (pos, vel, rate, acc) = (
        sh.position.clone(),
        sh.velocity.clone(),
        sh.rate.clone(),
        sh.accel.clone(),
    );
    let legs = Arc::new(legs);
    let guess: GuessFn = Arc::new(move |_phase, time: f64| {
        let tau = time - t0;
        let mut x = mid.clone();
        let mut u = umid.clone();
        // The leg flown at `tau`, or the dwell after it.
        let li = legs.partition_point(|l| l.0 <= tau).saturating_sub(1);
        let (ts, dur, poly) = &legs[li.min(legs.len() - 1)];
        let len = polyline_len(poly);
        let s = (tau - ts).clamp(0.0, *dur);
        let (along, sp, ac) = match profile {
            Some(p) => p.at(len, *dur, s),
            None => {
                let v = if *dur > 0.0 { len / dur } else { 0.0 };
                (v * s, if tau - ts <= *dur { v } else { 0.0 }, 0.0)
            }
        };
        // Past the leg's end: dwelling at rest.
        let moving = tau - ts < *dur;
        let (at, dir) = along_poly(poly, along.min(len));
        for k in 0..pos.len() {
            x[pos[k]] = at[k];
            let w = if moving { sp * dir[k] } else { 0.0 };
            if let Some(v) = &vel {
                x[v[k]] = w;
            }
            if let Some(r) = &rate {
                u[r[k]] = w;
            }
            if let Some(c) = &acc {
                u[c[k]] = if moving { ac * dir[k] } else { 0.0 };
            }
        }
        (x, u)
    });
    Some(Seed {
        order: seq.iter().map(|&s| sites[s].member).collect(),
        length,
        tour_length: length,
        tf,
        stops,
        guess,
        waypoints: way
            .iter()
            .map(|w| [w[0], w.get(1).copied().unwrap_or(0.0)])
            .collect(),
        cells: cell,
        timings: {
            timings.since(super::Phase::Guess, clock);
            timings
        },
        alternatives: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ball(c: [f64; 3], r: f64) -> Shape {
        Shape::Ellipse {
            center: c.to_vec(),
            axes: vec![r; 3],
            angle: 0.0,
        }
    }

    #[test]
    fn anchors_are_deep_and_waypoints_stay_inside() {
        // A spherical shell: the anchor is between the spheres.
        let shell = cells(&Shape::Minus(
            Box::new(ball([0.0; 3], 2.0)),
            Box::new(ball([0.0; 3], 1.0)),
        ))
        .unwrap();
        let a = anchor(&shell[0]).unwrap();
        let r = dist(&a, &[0.0; 3]);
        assert!(r > 1.0 && r < 2.0, "anchor at radius {r}");
        assert!(depth(&shell[0], &a) > 0.05);
        // From the anchor toward a far point: stops at the outer sphere.
        let w = toward(&shell[0], &a, &[10.0, 0.0, 0.0], 0.0);
        assert!(shell[0].contains(&w));
        assert!(dist(&w, &[0.0; 3]) > 1.9, "{w:?}");
        // A box and ball intersection.
        let lens = cells(&Shape::Intersect(
            Box::new(ball([0.0; 3], 1.0)),
            Box::new(Shape::Box {
                lo: vec![0.5, -1.0, -1.0],
                hi: vec![2.0, 1.0, 1.0],
            }),
        ))
        .unwrap();
        let a = anchor(&lens[0]).unwrap();
        assert!(a[0] > 0.5 && dist(&a, &[0.0; 3]) < 1.0, "{a:?}");
        // Disjoint parts: no anchor.
        let none = Cell {
            inside: vec![ball([0.0; 3], 1.0), ball([5.0, 0.0, 0.0], 1.0)],
            outside: Vec::new(),
        };
        assert!(anchor(&none).is_none());
    }
}
