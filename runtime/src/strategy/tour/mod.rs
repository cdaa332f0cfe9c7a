//! Close-enough tours: one waypoint per city, placed to minimise the travel
//! length, and orders (or, for orienteering, subsets and orders) searched on
//! that length rather than on centre-to-centre costs.
//!
//! * For a fixed order the waypoints `p_i ∈ C_i` minimising
//!   `|s - p_1| + Σ |p_i - p_{i+1}| + |p_n - e|` form a convex problem; it is
//!   solved by cyclic coordinate updates
//!   `p_i = argmin_{p ∈ C_i} |p_{i-1} - p| + |p - p_{i+1}|` ([`best_point`]:
//!   the chord of the segment through the city when the segment meets it,
//!   else a 1-D minimisation over the boundary) to a relative change of
//!   `1e-9`. Those updates stall where consecutive waypoints coincide in
//!   an overlap, so the final waypoints of a search come from the exact
//!   second-order cone program (clarabel) when the instance has no
//!   forbidden sets and no polygon cities ([`exact_waypoints`]).
//! * Forbidden sets: waypoints are kept outside them (pulled toward the
//!   city's free anchor), and a leg between cities `u`, `v` costs its
//!   straight length plus the detour excess of the obstacle-aware surrogate
//!   between the anchors of `u` and `v` ([`order::Surrogate`]); the final
//!   route goes around obstacles on grid paths pulled taut ([`polyline`]).
//! * Orders: 2-opt and or-opt moves from candidate lists (don't-look
//!   bits), evaluated with the waypoints frozen or the affected ones
//!   re-optimised, then an iterated local search (local double-bridge
//!   kicks, deterministic) under an iteration and time cap ([`search`]).
//! * Orienteering ([`orienteering`]): greedy insertion by score per added
//!   length under the length budget, then local search on the subset
//!   (remove / insert / swap, 2-opt, or-opt) with deterministic kicks.

use std::time::{Duration, Instant};

use super::order::{self, contains, segment_free, Grid, Surrogate};
use crate::tgraph::Geometry;

type P = [f64; 2];

mod fast;
mod orienteering;
mod state;

use fast::Fast;
pub use orienteering::orienteering;
use state::State;

fn dist(a: P, b: P) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    (dx * dx + dy * dy).sqrt()
}

fn via(a: P, p: P, b: P) -> f64 {
    dist(a, p) + dist(p, b)
}

fn lerp(a: P, b: P, t: f64) -> P {
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}

/// Minimiser of a unimodal `f` on `[lo, hi]` from `fd(θ) = (f, f', f'')`:
/// Newton steps safeguarded by bisection on the sign of `f'`.
fn boundary_newton(mut lo: f64, mut hi: f64, fd: impl Fn(f64) -> (f64, f64, f64)) -> f64 {
    let (_, dlo, _) = fd(lo);
    let (_, dhi, _) = fd(hi);
    if dlo >= 0.0 {
        return lo;
    }
    if dhi <= 0.0 {
        return hi;
    }
    let mut x = 0.5 * (lo + hi);
    for _ in 0..100 {
        let (_, d1, d2) = fd(x);
        if d1 > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        if hi - lo < 1e-14 * (1.0 + x.abs()) || d1 == 0.0 {
            break;
        }
        let step = if d2 > 0.0 { -d1 / d2 } else { f64::NAN };
        let nx = x + step;
        let next = if nx.is_finite() && nx > lo && nx < hi {
            nx
        } else {
            0.5 * (lo + hi)
        };
        if (next - x).abs() < 1e-15 * (1.0 + x.abs()) {
            x = next;
            break;
        }
        x = next;
    }
    x
}

/// `argmin_{|u| = 1} |u - a| + |u - b|` for `a`, `b` outside the unit
/// disk with the segment between them missing it: safeguarded Newton steps
/// in the boundary angle on the arc between the directions of `a` and `b`
/// (trigonometry-free: rotations by normalisation), or `None` when those
/// directions are (nearly) opposite.
fn disk_boundary(a: P, b: P) -> Option<P> {
    let unit = |p: P| -> Option<P> {
        let l = (p[0] * p[0] + p[1] * p[1]).sqrt();
        (l > 1e-300).then(|| [p[0] / l, p[1] / l])
    };
    let cross = |p: P, q: P| p[0] * q[1] - p[1] * q[0];
    let (ea, eb) = (unit(a)?, unit(b)?);
    if ea[0] * eb[0] + ea[1] * eb[1] < -1.0 + 1e-6 {
        return None;
    }
    // Counter-clockwise from lo to hi (an arc shorter than a half turn).
    let (mut lo, mut hi) = if cross(ea, eb) >= 0.0 {
        (ea, eb)
    } else {
        (eb, ea)
    };
    // Derivatives of f(θ) = Σ |u(θ) - q| along the counter-clockwise
    // angle: u' = t = (-u₁, u₀), u'' = -u.
    let fd = |u: P| -> (f64, f64) {
        let t = [-u[1], u[0]];
        let (mut d1, mut d2) = (0.0, 0.0);
        for q in [a, b] {
            let w = [u[0] - q[0], u[1] - q[1]];
            let g = (w[0] * w[0] + w[1] * w[1]).sqrt().max(1e-300);
            let g1 = (t[0] * w[0] + t[1] * w[1]) / g;
            d1 += g1;
            d2 += (1.0 - (u[0] * w[0] + u[1] * w[1])) / g - g1 * g1 / g;
        }
        (d1, d2)
    };
    if fd(lo).0 >= 0.0 {
        return Some(lo);
    }
    if fd(hi).0 <= 0.0 {
        return Some(hi);
    }
    let mid = |lo: P, hi: P| unit([lo[0] + hi[0], lo[1] + hi[1]]).unwrap_or(lo);
    let mut u = mid(lo, hi);
    for _ in 0..100 {
        let (d1, d2) = fd(u);
        if d1 > 0.0 {
            hi = u;
        } else {
            lo = u;
        }
        if d1 == 0.0 || cross(lo, hi) < 1e-15 {
            break;
        }
        let step = if d2 > 0.0 { -d1 / d2 } else { f64::NAN };
        let t = [-u[1], u[0]];
        let next = if step.is_finite() {
            unit([u[0] + step * t[0], u[1] + step * t[1]])
                .filter(|&v| cross(lo, v) > 0.0 && cross(v, hi) > 0.0)
        } else {
            None
        };
        let next = next.unwrap_or_else(|| mid(lo, hi));
        let moved = (next[0] - u[0]).abs() + (next[1] - u[1]).abs();
        u = next;
        if moved < 1e-15 {
            break;
        }
    }
    Some(u)
}

/// Centre and radius of a circular city.
fn circle(g: &Geometry) -> Option<(P, f64)> {
    match g {
        Geometry::Ellipse { center, axes, .. }
            if axes[0] > 0.0 && (axes[0] - axes[1]).abs() <= 1e-12 * axes[0] =>
        {
            Some((*center, axes[0]))
        }
        _ => None,
    }
}

/// The point of the intersection of `disks` minimising `|a − q| + |q − b|`
/// (None if the intersection is empty). The problem is convex: its
/// minimiser is on the segment `ab` if that meets the intersection, else
/// on the boundary, either inside one circle's arc (then it is that disk's
/// own minimiser, [`best_point`]) or at a corner where two circles cross;
/// the best feasible candidate of these is the minimiser. Corners are
/// nudged into the lens of their two disks.
fn common_point(disks: &[(P, f64)], a: P, b: P) -> Option<P> {
    let inside = |q: P| disks.iter().all(|&(c, r)| dist(q, c) <= r * (1.0 + 1e-12));
    // The part of the segment inside every disk: t in [t0, t1].
    let d = [b[0] - a[0], b[1] - a[1]];
    let dd = d[0] * d[0] + d[1] * d[1];
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for &(c, r) in disks {
        let f = [a[0] - c[0], a[1] - c[1]];
        if dd <= 1e-300 {
            if f[0] * f[0] + f[1] * f[1] > r * r {
                t1 = -1.0;
            }
            continue;
        }
        // |f + t d|² ≤ r².
        let hb = (f[0] * d[0] + f[1] * d[1]) / dd;
        let disc = hb * hb - (f[0] * f[0] + f[1] * f[1] - r * r) / dd;
        if disc < 0.0 {
            t1 = -1.0;
            break;
        }
        let s = disc.sqrt();
        t0 = t0.max(-hb - s);
        t1 = t1.min(-hb + s);
    }
    if t0 <= t1 {
        let q = lerp(a, b, 0.5 * (t0 + t1));
        if inside(q) {
            return Some(q);
        }
    }
    let mut best: Option<(f64, P)> = None;
    let mut offer = |q: P| {
        if inside(q) {
            let v = via(a, q, b);
            if best.is_none_or(|(bv, _)| v < bv) {
                best = Some((v, q));
            }
        }
    };
    for &(c, r) in disks {
        let g = Geometry::Ellipse {
            center: c,
            axes: [r, r],
            angle: 0.0,
        };
        offer(best_point(&g, a, b));
    }
    for (i, &(c1, r1)) in disks.iter().enumerate() {
        for &(c2, r2) in &disks[i + 1..] {
            let e = dist(c1, c2);
            if e <= 1e-300 || e > r1 + r2 || e < (r1 - r2).abs() {
                continue;
            }
            // Distance from c1 along c1→c2 to the chord, and half chord.
            let x = (e * e + r1 * r1 - r2 * r2) / (2.0 * e);
            let h = (r1 * r1 - x * x).max(0.0).sqrt();
            let u = [(c2[0] - c1[0]) / e, (c2[1] - c1[1]) / e];
            let m = [c1[0] + x * u[0], c1[1] + x * u[1]];
            let nudge = 1e-10 * r1.min(r2);
            let hn = (h - nudge).max(0.0);
            for sg in [-1.0, 1.0] {
                offer([m[0] - sg * hn * u[1], m[1] + sg * hn * u[0]]);
            }
        }
    }
    best.map(|(_, q)| q)
}

/// Convex polygon vertices of a box or polygon, counter-clockwise.
fn ccw_vertices(g: &Geometry) -> Vec<P> {
    let mut v = match g {
        Geometry::Box { lo, hi } => vec![*lo, [hi[0], lo[1]], *hi, [lo[0], hi[1]]],
        Geometry::Polygon { vertices } => vertices.clone(),
        Geometry::Ellipse { .. } => Vec::new(),
    };
    if order::orientation(&v) < 0.0 {
        v.reverse();
    }
    v
}

/// `argmin_{p ∈ C} |a - p| + |p - b|` over a convex city `C`.
///
/// When the segment `a`–`b` meets the city every point of the chord is
/// optimal; the one returned is the chord point nearest the city's centre
/// (the deepest, which leaves room for an inset). Otherwise the optimum is
/// on the boundary: golden-section search over the boundary angle of an
/// ellipse (bracketed by the directions of `a` and `b`), or the reflection
/// rule edge by edge for boxes and polygons.
pub fn best_point(g: &Geometry, a: P, b: P) -> P {
    match g {
        Geometry::Ellipse {
            center,
            axes,
            angle,
        } => {
            let (ax, ay) = (axes[0].abs(), axes[1].abs());
            if ax.max(ay) <= 1e-300 {
                return *center;
            }
            let (ax, ay) = (ax.max(1e-12 * ax.max(ay)), ay.max(1e-12 * ax.max(ay)));
            let frame = tgx_problem::plane::EllipseFrame::new(*center, [ax, ay], *angle);
            let to_u = |p: P| frame.to_unit(p);
            let from_u = |u: P| frame.from_unit(u);
            let (ua, ub) = (to_u(a), to_u(b));
            // |ua + t (ub - ua)|² = 1.
            let d = [ub[0] - ua[0], ub[1] - ua[1]];
            let qa = d[0] * d[0] + d[1] * d[1];
            let qb = ua[0] * d[0] + ua[1] * d[1];
            let qc = ua[0] * ua[0] + ua[1] * ua[1] - 1.0;
            if qa <= 1e-300 {
                if qc <= 0.0 {
                    return a;
                }
            } else {
                let disc = qb * qb - qa * qc;
                if disc >= 0.0 {
                    let r = disc.sqrt();
                    let (t0, t1) = ((-qb - r) / qa, (-qb + r) / qa);
                    let (lo, hi) = (t0.max(0.0), t1.min(1.0));
                    if lo <= hi {
                        let t = (-qb / qa).clamp(lo, hi);
                        return from_u([ua[0] + t * d[0], ua[1] + t * d[1]]);
                    }
                }
            }
            if ax == ay {
                if let Some(u) = disk_boundary(ua, ub) {
                    return from_u(u);
                }
            }
            let tha = ua[1].atan2(ua[0]);
            let thb = ub[1].atan2(ub[0]);
            let mut span = thb - tha;
            while span > std::f64::consts::PI {
                span -= 2.0 * std::f64::consts::PI;
            }
            while span < -std::f64::consts::PI {
                span += 2.0 * std::f64::consts::PI;
            }
            let (lo, hi) = if ax == ay {
                // A disk: the optimum lies on the arc facing both ends.
                let pad = 1e-9;
                if span >= 0.0 {
                    (tha - pad, tha + span + pad)
                } else {
                    (tha + span - pad, tha + pad)
                }
            } else {
                // An elongated ellipse: the parameter angle can lie off
                // that arc; bracket the best of 48 samples.
                let m = 48;
                let h = 2.0 * std::f64::consts::PI / m as f64;
                let (k, _) = (0..m)
                    .map(|k| {
                        let th = k as f64 * h;
                        (k, via(a, from_u([th.cos(), th.sin()]), b))
                    })
                    .fold(
                        (0, f64::INFINITY),
                        |acc, x| if x.1 < acc.1 { x } else { acc },
                    );
                (k as f64 * h - h, k as f64 * h + h)
            };
            let th = boundary_newton(lo, hi, |th| {
                let (sn, cs) = th.sin_cos();
                let p = from_u([cs, sn]);
                // p'(θ) and p''(θ) = -(p - centre)
                let (tx, ty) = (-sn * ax, cs * ay);
                let t = frame.rotate([tx, ty]);
                let pc = [p[0] - center[0], p[1] - center[1]];
                let tt = t[0] * t[0] + t[1] * t[1];
                let mut f = 0.0;
                let mut d1 = 0.0;
                let mut d2 = 0.0;
                for q in [a, b] {
                    let w = [p[0] - q[0], p[1] - q[1]];
                    let g = (w[0] * w[0] + w[1] * w[1]).sqrt().max(1e-300);
                    let g1 = (t[0] * w[0] + t[1] * w[1]) / g;
                    f += g;
                    d1 += g1;
                    d2 += (tt - (pc[0] * w[0] + pc[1] * w[1])) / g - g1 * g1 / g;
                }
                (f, d1, d2)
            });
            from_u([th.cos(), th.sin()])
        }
        Geometry::Box { .. } | Geometry::Polygon { .. } => {
            let v = ccw_vertices(g);
            let n = v.len();
            if n == 0 {
                return order::center(g);
            }
            if n < 3 {
                // A point or a segment: the reflection rule on its edge(s).
                return edge_best(v[0], v[n - 1], a, b);
            }
            // Cyrus–Beck clipping of a + t (b - a) against the inward
            // half-planes.
            let d = [b[0] - a[0], b[1] - a[1]];
            let (mut lo, mut hi) = (0.0f64, 1.0f64);
            for i in 0..n {
                let (e0, e1) = (v[i], v[(i + 1) % n]);
                // inward normal of a ccw edge
                let nrm = [-(e1[1] - e0[1]), e1[0] - e0[0]];
                let num = nrm[0] * (a[0] - e0[0]) + nrm[1] * (a[1] - e0[1]);
                let den = nrm[0] * d[0] + nrm[1] * d[1];
                if den.abs() <= 1e-300 {
                    if num < 0.0 {
                        lo = 1.0;
                        hi = 0.0;
                    }
                } else {
                    let t = -num / den;
                    if den > 0.0 {
                        lo = lo.max(t);
                    } else {
                        hi = hi.min(t);
                    }
                }
            }
            if lo <= hi {
                // Chord point nearest the centroid.
                let c = order::center(g);
                let qa = d[0] * d[0] + d[1] * d[1];
                let t = if qa > 1e-300 {
                    (((c[0] - a[0]) * d[0] + (c[1] - a[1]) * d[1]) / qa).clamp(lo, hi)
                } else {
                    0.0
                };
                return lerp(a, b, t);
            }
            let mut best = (f64::INFINITY, v[0]);
            for i in 0..n {
                let p = edge_best(v[i], v[(i + 1) % n], a, b);
                let f = via(a, p, b);
                if f < best.0 {
                    best = (f, p);
                }
            }
            best.1
        }
    }
}

/// `argmin |a - p| + |p - b|` for `p` on the segment `e0`–`e1` (convex
/// along the edge line: the unconstrained minimiser by reflection, then
/// clamped).
fn edge_best(e0: P, e1: P, a: P, b: P) -> P {
    let d = [e1[0] - e0[0], e1[1] - e0[1]];
    let len = d[0].hypot(d[1]);
    if len <= 1e-300 {
        return e0;
    }
    let u = [d[0] / len, d[1] / len];
    let nrm = [-u[1], u[0]];
    let sa = nrm[0] * (a[0] - e0[0]) + nrm[1] * (a[1] - e0[1]);
    let sb = nrm[0] * (b[0] - e0[0]) + nrm[1] * (b[1] - e0[1]);
    let along = |p: P| u[0] * (p[0] - e0[0]) + u[1] * (p[1] - e0[1]);
    let (pa, pb) = (along(a), along(b));
    let s = if (sa.abs() + sb.abs()) <= 1e-300 {
        0.5 * (pa + pb)
    } else {
        let (sa, sb) = (sa.abs(), sb.abs());
        // Opposite sides or reflected: the crossing of the line a–b' with
        // the edge line.
        pa + (pb - pa) * sa / (sa + sb)
    };
    let s = s.clamp(0.0, len);
    [e0[0] + s * u[0], e0[1] + s * u[1]]
}

/// A radius of a ball around `center(g)` containing the city.
fn circumradius(g: &Geometry) -> f64 {
    match g {
        Geometry::Ellipse { axes, .. } => axes[0].abs().max(axes[1].abs()),
        _ => {
            let c = order::center(g);
            ccw_vertices(g)
                .iter()
                .map(|&v| dist(v, c))
                .fold(0.0, f64::max)
        }
    }
}

/// The cities, the ends of the walk and the forbidden sets of one tour
/// problem, with what the searches precompute.
pub struct Instance {
    pub start: P,
    pub end: P,
    pub cities: Vec<Geometry>,
    pub obstacles: Vec<Geometry>,
    /// A free point inside each city ([`order::anchors`]).
    pub anchors: Vec<P>,
    /// `excess[u][v]`: extra length of the obstacle-aware surrogate path
    /// over the straight one between nodes `u`, `v` (0 = start,
    /// `1..=n` cities, `n + 1` = end); empty without obstacles.
    excess: Vec<Vec<f64>>,
    centers: Vec<P>,
    radius: Vec<f64>,
}

impl Instance {
    /// An instance without forbidden sets.
    pub fn new(start: P, end: P, cities: Vec<Geometry>) -> Instance {
        Instance::with_obstacles(start, end, cities, Vec::new(), None)
    }

    /// A closed close-enough tour from `depot` through disks (CETSP).
    pub fn disks(depot: P, centers: &[P], radius: &[f64]) -> Instance {
        let cities = centers
            .iter()
            .zip(radius)
            .map(|(&c, &r)| Geometry::Ellipse {
                center: c,
                axes: [r, r],
                angle: 0.0,
            })
            .collect();
        Instance::new(depot, depot, cities)
    }

    /// An instance with forbidden sets. `surrogate`, when given, must be
    /// built on the points `[start, anchors…, end]` (as
    /// [`super::guess::seed_with_order`] does); otherwise it is built here.
    pub fn with_obstacles(
        start: P,
        end: P,
        cities: Vec<Geometry>,
        obstacles: Vec<Geometry>,
        surrogate: Option<&Surrogate>,
    ) -> Instance {
        let anchors = order::anchors(&cities, &obstacles);
        let n = cities.len();
        let excess = if obstacles.is_empty() {
            Vec::new()
        } else {
            let own;
            let sur = match surrogate {
                Some(s) if s.points.len() == n + 2 => s,
                _ => {
                    let mut pts = vec![start];
                    pts.extend(anchors.iter().copied());
                    pts.push(end);
                    own = Surrogate::new(pts, &obstacles);
                    &own
                }
            };
            (0..n + 2)
                .map(|u| {
                    (0..n + 2)
                        .map(|v| (sur.cost[u][v] - dist(sur.points[u], sur.points[v])).max(0.0))
                        .collect()
                })
                .collect()
        };
        let centers = cities.iter().map(order::center).collect();
        let radius = cities.iter().map(circumradius).collect();
        Instance {
            start,
            end,
            cities,
            obstacles,
            anchors,
            excess,
            centers,
            radius,
        }
    }

    /// Number of cities.
    pub fn len(&self) -> usize {
        self.cities.len()
    }

    /// Whether there are no cities.
    pub fn is_empty(&self) -> bool {
        self.cities.is_empty()
    }

    fn excess(&self, u: usize, v: usize) -> f64 {
        if self.excess.is_empty() {
            0.0
        } else {
            self.excess[u][v]
        }
    }

    fn free(&self, p: P) -> bool {
        !self.obstacles.iter().any(|o| contains(o, p))
    }

    /// [`best_point`] kept outside the forbidden sets: a blocked optimum is
    /// pulled toward the city's free anchor.
    fn city_point(&self, city: usize, a: P, b: P) -> P {
        let p = best_point(&self.cities[city], a, b);
        if self.obstacles.is_empty() || self.free(p) {
            return p;
        }
        let q = self.anchors[city];
        if !self.free(q) {
            return q;
        }
        // Largest t with lerp(q, p, t) free (bisection).
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..40 {
            let m = 0.5 * (lo + hi);
            if self.free(lerp(q, p, m)) {
                lo = m;
            } else {
                hi = m;
            }
        }
        lerp(q, p, lo)
    }
}

/// A tour: the visited cities in order and one waypoint per visit.
#[derive(Clone, Debug, PartialEq)]
pub struct Tour {
    /// Indices into [`Instance::cities`], in visiting order.
    pub order: Vec<usize>,
    /// The waypoint of each visit (same length as `order`).
    pub waypoints: Vec<P>,
    /// `start → waypoints → end` length, obstacle detours estimated by the
    /// surrogate's excess (exactly the straight length without obstacles).
    pub length: f64,
}

/// Caps of the searches. Deterministic for a given instance unless the
/// time limit cuts a search short.
#[derive(Clone, Debug)]
pub struct SearchOptions {
    /// Kicks of the iterated local search (0 = local search only).
    pub kicks: usize,
    /// Wall-clock cap on the whole search.
    pub time_limit: Duration,
    /// Seed of the kicks' pseudo-random numbers.
    pub seed: u64,
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions {
            kicks: 200,
            time_limit: Duration::from_millis(1000),
            seed: 0x7167_7863,
        }
    }
}

/// splitmix64.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// The waypoints minimising the length of `start → order → end` exactly,
/// as a second-order cone program solved by clarabel:
/// `min Σ t_k  s.t.  ‖p_k − p_{k−1}‖ ≤ t_k`, each `p_i` in its city
/// (ellipses as `‖M(p − c)‖ ≤ 1`, boxes as bounds). `None` when the
/// instance has forbidden sets (their detour excess is not conic) or a
/// polygon city, or when clarabel does not solve it.
///
/// Cyclic coordinate updates (one waypoint at a time) stall on this
/// nonsmooth convex problem where consecutive waypoints coincide in an
/// overlap: on CETSP team2_200 they stopped at 348.6 on an order whose
/// optimum is 275.2.
fn exact_waypoints(inst: &Instance, order: &[usize]) -> Option<Vec<P>> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{
        DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    };
    let n = order.len();
    if n == 0 || !inst.obstacles.is_empty() {
        return None;
    }
    // Columns: p_i (2 each), then t_k for the n + 1 legs.
    let (np, nt) = (2 * n, n + 1);
    // Triplets (row, column, value) of A, with s = b − A x in the cones.
    let mut a_t: Vec<(usize, usize, f64)> = Vec::new();
    let mut b = Vec::new();
    let mut cones = Vec::new();
    let mut row = 0usize;
    // Legs: s = [t_k; p_k − p_{k−1}] in the second-order cone.
    for k in 0..=n {
        a_t.push((row, np + k, -1.0));
        b.push(0.0);
        for d in 0..2 {
            let mut bk = 0.0;
            if k < n {
                a_t.push((row + 1 + d, 2 * k + d, -1.0));
            } else {
                bk += inst.end[d];
            }
            if k > 0 {
                a_t.push((row + 1 + d, 2 * (k - 1) + d, 1.0));
            } else {
                bk -= inst.start[d];
            }
            // s = b − A x: the constant part of `p_k − p_{k−1}`.
            b.push(bk);
        }
        cones.push(SupportedConeT::SecondOrderConeT(3));
        row += 3;
    }
    // Ellipses: s = [1; M(p − c)] in the second-order cone.
    let mut boxes = Vec::new();
    for (i, &c) in order.iter().enumerate() {
        match &inst.cities[c] {
            Geometry::Ellipse {
                center,
                axes,
                angle,
            } => {
                if axes[0] <= 0.0 || axes[1] <= 0.0 {
                    return None;
                }
                let (sn, cs) = angle.sin_cos();
                // M = diag(1/a) Rᵀ.
                let m = [[cs / axes[0], sn / axes[0]], [-sn / axes[1], cs / axes[1]]];
                b.push(1.0);
                for (d, md) in m.iter().enumerate() {
                    a_t.push((row + 1 + d, 2 * i, -md[0]));
                    a_t.push((row + 1 + d, 2 * i + 1, -md[1]));
                    b.push(-(md[0] * center[0] + md[1] * center[1]));
                }
                cones.push(SupportedConeT::SecondOrderConeT(3));
                row += 3;
            }
            Geometry::Box { lo, hi } => boxes.push((i, *lo, *hi)),
            Geometry::Polygon { .. } => return None,
        }
    }
    // Boxes: lo ≤ p ≤ hi.
    let nb = 4 * boxes.len();
    for (i, lo, hi) in boxes {
        for d in 0..2 {
            a_t.push((row, 2 * i + d, 1.0));
            b.push(hi[d]);
            a_t.push((row + 1, 2 * i + d, -1.0));
            b.push(-lo[d]);
            row += 2;
        }
    }
    if nb > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(nb));
    }
    let trow: Vec<usize> = a_t.iter().map(|t| t.0).collect();
    let tcol: Vec<usize> = a_t.iter().map(|t| t.1).collect();
    let asm = crate::sparse::assemble(row, np + nt, &trow, &tcol);
    let mut a: CscMatrix<f64> = asm.mat;
    a.nzval.iter_mut().for_each(|v| *v = 0.0);
    for (&(_, _, v), &sl) in a_t.iter().zip(&asm.slot) {
        a.nzval[sl] += v;
    }
    let p = CscMatrix::new(np + nt, np + nt, vec![0; np + nt + 1], vec![], vec![]);
    let mut q = vec![0.0; np + nt];
    q[np..].iter_mut().for_each(|v| *v = 1.0);
    let settings = DefaultSettingsBuilder::<f64>::default()
        .verbose(false)
        .build()
        .ok()?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
    solver.solve();
    if !matches!(
        solver.solution.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return None;
    }
    let x = &solver.solution.x;
    // Interior-point solutions sit up to ~1e-8 outside a boundary: pull
    // each waypoint into its city.
    let wp = order
        .iter()
        .enumerate()
        .map(|(i, &c)| {
            let pt = [x[2 * i], x[2 * i + 1]];
            into_city(&inst.cities[c], pt)
        })
        .collect();
    Some(wp)
}

/// `p` pulled into `g` (ellipse: radially toward the centre in its frame;
/// box: clamped); polygons unchanged.
fn into_city(g: &Geometry, p: P) -> P {
    match g {
        Geometry::Ellipse { center, .. } => {
            // `phi + 1` is the squared radius in the ellipse's own frame.
            let r = (order::phi(g, p) + 1.0).max(0.0).sqrt();
            if r <= 1.0 - 1e-12 {
                p
            } else {
                let k = (1.0 - 1e-12) / r;
                lerp(*center, p, k)
            }
        }
        Geometry::Box { lo, hi } => [p[0].clamp(lo[0], hi[0]), p[1].clamp(lo[1], hi[1])],
        Geometry::Polygon { .. } => p,
    }
}

/// The waypoints minimising the length of `start → order → end`: the cone
/// program of [`exact_waypoints`] where it applies, polished (or, with
/// forbidden sets or polygons, found) by cyclic coordinate updates to a
/// relative change of `1e-9` from the cities' anchors.
pub fn optimize_waypoints(inst: &Instance, order: &[usize]) -> Tour {
    let order: Vec<usize> = order.iter().copied().filter(|&c| c < inst.len()).collect();
    let mut s = State::new(inst, order);
    s.reopt_exact();
    s.tour()
}

/// Length of `start → waypoints → end` with the instance's detour excess
/// (the [`Tour::length`] of any order and waypoints).
pub fn tour_length(inst: &Instance, order: &[usize], waypoints: &[P]) -> f64 {
    let s = State {
        inst,
        seq: order.to_vec(),
        wp: waypoints.to_vec(),
    };
    s.length()
}

/// The lengths of orders near `base` (2-opt and or-opt neighbours of its
/// order, as city indices), each from `base`'s waypoints with only the
/// visits whose neighbours changed re-placed ([`State::solve_at`], twice
/// around the tour in order): the O(N) ranking of a neighbourhood that
/// [`optimize_waypoints`] per order made O(N²) (144 s for the 38 000
/// neighbours of a 160-city order among 24 zones). An upper bound on each
/// order's optimal length; equal to it where the re-placed visits were the
/// only ones to move.
///
/// With [`Metric::Chebyshev`] the placed waypoints are joined by their
/// Chebyshev distance instead (travel time at unit `l∞` speed bounds).
pub fn neighbour_lengths(
    inst: &Instance,
    base: &Tour,
    orders: &[Vec<usize>],
    metric: Metric,
) -> Vec<f64> {
    let mut at = vec![None; inst.len()];
    for (k, &c) in base.order.iter().enumerate() {
        at[c] = Some(k);
    }
    // The base's neighbours of each city as surrogate nodes (0 = start,
    // c + 1 = city c, n + 1 = end).
    let n = base.order.len();
    let node = |seq: &[usize], k: isize| -> usize {
        if k < 0 {
            0
        } else if k as usize >= seq.len() {
            inst.len() + 1
        } else {
            seq[k as usize] + 1
        }
    };
    let around: Vec<(usize, usize)> = (0..n as isize)
        .map(|k| (node(&base.order, k - 1), node(&base.order, k + 1)))
        .collect();
    orders
        .iter()
        .map(|o| {
            let seq: Vec<usize> = o.iter().copied().filter(|&c| c < inst.len()).collect();
            let wp = seq
                .iter()
                .map(|&c| at[c].map_or(inst.anchors[c], |k| base.waypoints[k]))
                .collect();
            let mut s = State { inst, seq, wp };
            let changed: Vec<usize> = (0..s.seq.len())
                .filter(|&k| {
                    let c = s.seq[k];
                    let (a, b) = (node(&s.seq, k as isize - 1), node(&s.seq, k as isize + 1));
                    at[c].is_none_or(|j| {
                        let (p, q) = around[j];
                        !((a, b) == (p, q) || (a, b) == (q, p))
                    })
                })
                .collect();
            for _ in 0..2 {
                for &k in &changed {
                    s.solve_at(k);
                }
            }
            match metric {
                Metric::Euclidean => s.length(),
                Metric::Chebyshev => s.chebyshev_length(),
            }
        })
        .collect()
}

/// How [`neighbour_lengths`] joins waypoints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Metric {
    /// Straight lines (and the obstacle detours' excess).
    Euclidean,
    /// `max(|dx|, |dy|)` (and the obstacle detours' excess): the travel
    /// time of a vehicle with `l∞` speed bounds.
    Chebyshev,
}

/// The order search on the close-enough length, from `init` (e.g. the
/// centre-based [`order::best_order`]; its indices are cities, `0..n`):
/// 2-opt / or-opt with waypoint re-optimisation to a local optimum, then an
/// iterated local search of `opts.kicks` rounds (`KICKS_PER_ROUND` cheap
/// kicks per round and per `CITIES_PER_KICK` cities), returning the best
/// tour met.
///
/// * Moves are drawn from candidate lists (the `NEIGHBOURS` cities
///   nearest by the gap between their circumscribed balls, merged with the
///   `NEIGHBOURS` nearest by current waypoint and the `TURN_NEIGHBOURS`
///   nearest cities whose waypoints turn the tour, rebuilt every
///   `REBUILD_EVERY` kicks) and processed from a queue of cities whose
///   surroundings changed (don't-look bits).
/// * A 2-opt move is evaluated with the waypoints frozen; when the frozen
///   change is not an improvement but re-optimising the four waypoints at
///   the changed legs could make it one (a bound), it is evaluated with
///   them re-optimised. An or-opt move (segments of 1–3 visits, either
///   direction, into a gap next to a neighbour of one of its ends) gets a
///   single moved visit's waypoint re-optimised for the new gap.
/// * After a move only the waypoints near the change are re-optimised,
///   spreading while they move (at most `REOPT_BUDGET` updates); every
///   accepted move shortens the exact length. A run of consecutive
///   waypoints at one point (an overlap of disks) moves as one
///   ([`State::solve_run`]). The final tour gets the order's exact
///   waypoints and the full cyclic coordinate descent.
/// * Kicks: a double bridge `A B C D → A C B D` with short segments `B`,
///   `C` at a random place or (half the kicks) cut right after turning
///   points with 1 to `TURN_KICK` turns each, followed by the local search
///   from the cities at the new legs only; kept when the tour gets shorter or longer by
///   less than a random fraction of `WORSE_ACCEPT`, else undone; back to
///   the best tour after `STALE_KICKS` kicks without a new best.
/// * `ILS_CHAINS` such searches (seeds `opts.seed + k`) run on their own
///   threads from the same local optimum; the shortest tour is returned.
///   Deterministic unless the time limit cuts a chain short.
pub fn search(inst: &Instance, init: &[usize], opts: &SearchOptions) -> Tour {
    let t0 = Instant::now();
    let deadline = t0 + opts.time_limit;
    let mut seq: Vec<usize> = init.iter().copied().filter(|&c| c < inst.len()).collect();
    let mut seen = vec![false; inst.len()];
    seq.retain(|&c| !std::mem::replace(&mut seen[c], true));
    for (c, s) in seen.iter().enumerate() {
        if !s {
            seq.push(c);
        }
    }
    let mut cur = State::new(inst, seq);
    cur.reopt_full();
    let mut f = Fast::new(cur);
    f.push_all();
    f.local_search(deadline);
    let rounds = opts
        .kicks
        .saturating_mul(KICKS_PER_ROUND)
        .saturating_mul((inst.len() / CITIES_PER_KICK).max(1));
    let chains = std::thread::available_parallelism()
        .map_or(1, |w| w.get())
        .min(ILS_CHAINS);
    let mut s = if chains < 2 || inst.len() < LARGE_SEARCH {
        f.ils(rounds, opts.seed, deadline);
        f.s
    } else {
        // Independent chains from the same local optimum on their own
        // threads, the shortest kept (ties to the first).
        std::thread::scope(|sc| {
            let others: Vec<_> = (1..chains)
                .map(|w| {
                    let mut g = f.clone();
                    sc.spawn(move || {
                        g.ils(rounds, opts.seed.wrapping_add(w as u64), deadline);
                        g.s
                    })
                })
                .collect();
            f.ils(rounds, opts.seed, deadline);
            let mut best = f.s;
            for h in others {
                if let Ok(st) = h.join() {
                    if st.length() < best.length() - best.eps() {
                        best = st;
                    }
                }
            }
            best
        })
    };
    s.reopt_exact();
    s.tour()
}

/// Parallel chains of the iterated local search of [`search`] (at most
/// one per available core). Mean gap over 4 seeds, 4 s cap, with the
/// turning-point kicks: one chain team2 1.66%, team3 3.21%, team4 2.49%,
/// team5 1.02%; two chains 0.58%, 2.87%, 2.39%, 0.68%.
const ILS_CHAINS: usize = 2;

/// Fewest cities for which [`search`] runs parallel chains and accepts
/// worse kicks ([`WORSE_ACCEPT`]; measured on 100–500 cities). Smaller
/// searches keep strict descent: their local search is near-exhaustive,
/// and a closed tour's two directions tie in length, so exploring only
/// changed which direction came first — on the time-windowed catalog
/// model dynamic_tsp the other direction is 4% slower (25.58 vs 24.48).
const LARGE_SEARCH: usize = 20;

/// Longest segment, in turning points, of a turning-point kick of
/// [`search`]. A random segment of up to `KICK_SEGMENT` positions mostly
/// reorders visits riding on one leg when most of them do (heavy
/// overlap), which the local search undoes. Mean gap over 4 seeds, 4 s
/// cap, against random kicks only: team2 2.27% → 1.66%, team3 4.54% →
/// 3.21%, team4 2.18% → 2.49%, team5 2.02% → 1.02% (all kicks at turning
/// points: 2.27%, 3.12%, 3.19%, 1.63%).
const TURN_KICK: usize = 3;

/// Candidate-list length of [`search`].
const NEIGHBOURS: usize = 10;

/// Kicks of [`search`] per round (`SearchOptions::kicks`) and per
/// [`CITIES_PER_KICK`] cities.
const KICKS_PER_ROUND: usize = 1;

/// See [`KICKS_PER_ROUND`].
const CITIES_PER_KICK: usize = 10;

/// Coordinate sweeps over the four waypoints of a 2-opt evaluation.
const TWO_OPT_SWEEPS: usize = 2;

/// Coordinate updates of one local waypoint re-optimisation in
/// [`search`] (the rest is left to the next moves and the final sweeps).
const REOPT_BUDGET: usize = 50;

/// Candidates of [`search`] among the cities whose waypoints turn the
/// tour, nearest by waypoint. In dense clusters (CETSP team3_300: 300
/// disks of radius 7, ~45 turning points) every centre- or
/// waypoint-nearest candidate lies in the city's own cluster, so 2-opt
/// never considered reconnecting to the next cluster.
const TURN_NEIGHBOURS: usize = 10;

/// The iterated local search also accepts a kick that lengthens the
/// current tour by less than a uniformly drawn fraction of this, and
/// returns to the best tour after [`STALE_KICKS`] kicks without a new
/// best. With [`TURN_NEIGHBOURS`], mean gap over 4 seeds at a 6 s cap
/// against strict descent without them: team2 2.51% → 1.77%, team3
/// 5.40% → 3.88%, team4 3.29% → 1.95%, team5 2.07% → 0.96%, team6 0.97%
/// → 0.17% (team1 0% both). A fraction of 0.1% or 1% did worse.
const WORSE_ACCEPT: f64 = 0.003;

/// See [`WORSE_ACCEPT`].
const STALE_KICKS: usize = 1000;

/// Kicks of [`search`] between rebuilds of the waypoint-based candidate
/// lists.
const REBUILD_EVERY: usize = 500;

/// Longest segment a kick of [`search`] moves.
const KICK_SEGMENT: usize = 30;

/// Waypoints pulled the fraction `inset` (clamped to `[0, 1]`) of the way
/// toward each city's anchor, so a dwell can start strictly inside; the
/// pull is shortened where the way crosses a forbidden set.
pub fn inset(inst: &Instance, tour: &Tour, inset: f64) -> Vec<P> {
    inset_within(inst, tour, inset, f64::INFINITY)
}

/// [`inset`] with each waypoint moved by at most `max_shift`.
pub fn inset_within(inst: &Instance, tour: &Tour, inset: f64, max_shift: f64) -> Vec<P> {
    let f = inset.clamp(0.0, 1.0);
    tour.order
        .iter()
        .zip(&tour.waypoints)
        .map(|(&c, &w)| {
            let a = inst.anchors[c];
            let span = dist(w, a);
            let mut t = if f * span > max_shift {
                max_shift / span
            } else {
                f
            };
            while t > 1e-6
                && !(inst.free(lerp(w, a, t)) && segment_free(&inst.obstacles, w, lerp(w, a, t)))
            {
                t *= 0.5;
            }
            if t <= 1e-6 {
                w
            } else {
                lerp(w, a, t)
            }
        })
        .collect()
}

/// The route `start → points… → end` as a polyline, each blocked leg
/// replaced by a grid path around the forbidden sets pulled taut.
pub fn polyline(inst: &Instance, points: &[P]) -> Vec<P> {
    let mut out = vec![inst.start];
    for leg in route(inst, points) {
        out.extend(leg.into_iter().skip(1));
    }
    out
}

/// The legs of the route `start → points… → end` (`points.len() + 1`
/// polylines, each from one point to the next): straight when free,
/// otherwise a grid path around the forbidden sets pulled taut (straight
/// again when no grid path exists).
pub fn route(inst: &Instance, points: &[P]) -> Vec<Vec<P>> {
    let mut all = vec![inst.start];
    all.extend_from_slice(points);
    all.push(inst.end);
    let mut grid: Option<Grid> = None;
    let mut legs = Vec::with_capacity(all.len() - 1);
    for w in all.windows(2) {
        let (a, b) = (w[0], w[1]);
        if inst.obstacles.is_empty() || segment_free(&inst.obstacles, a, b) {
            legs.push(vec![a, b]);
            continue;
        }
        let g = grid.get_or_insert_with(|| Grid::new(&all, &inst.obstacles, 200));
        let (d, pred) = g.dijkstra(a);
        let tc = g.cell(b);
        if !d[tc].is_finite() {
            legs.push(vec![a, b]);
            continue;
        }
        let raw = g.trace(&pred, a, b);
        legs.push(order::shortcut(&inst.obstacles, &raw));
    }
    legs
}

/// Length of a polyline.
pub fn polyline_length(p: &[P]) -> f64 {
    p.windows(2).map(|w| dist(w[0], w[1])).sum()
}

/// The centre-based order of all cities ([`order::best_order`] on the
/// surrogate between `start`, the anchors and `end`), as city indices.
pub fn centre_order(inst: &Instance) -> Vec<usize> {
    let n = inst.len();
    let mut pts = vec![inst.start];
    pts.extend(inst.anchors.iter().copied());
    pts.push(inst.end);
    let sur = Surrogate::new(pts, &inst.obstacles);
    let ids: Vec<usize> = (1..=n).collect();
    order::best_order(&sur.cost, 0, &ids, n + 1)
        .into_iter()
        .map(|c| c - 1)
        .collect()
}

#[cfg(test)]
mod tests;
