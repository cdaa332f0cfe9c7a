//! Visiting orders from a travel-cost surrogate that respects forbidden sets.
//!
//! docs/SOLVING.md §1: the continuous solve never changes the order it starts
//! from, so the order is searched here, outside the NLP:
//!
//! 1. one free *anchor* point inside each city (its centre, or the point of
//!    the city farthest from every forbidden set among a few samples when the
//!    centre is blocked);
//! 2. pairwise travel costs: the straight segment when it misses every
//!    forbidden set, otherwise the shortest 8-connected path on a grid whose
//!    blocked cells are inside a forbidden set;
//! 3. an open path `start → all cities → end` (a closed tour when start and
//!    end coincide) by nearest neighbour, improved by 2-opt and or-opt moves
//!    until no move improves it.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::{Arc, Mutex};

use crate::tgraph::Geometry;

use tgx_problem::plane::EllipseFrame;
pub use tgx_problem::plane::{bbox, center, contains, orientation, phi};

fn blocked(obstacles: &[Geometry], p: [f64; 2]) -> bool {
    obstacles.iter().any(|g| contains(g, p))
}

/// A free point inside each city: its centre when free, otherwise the
/// sample (on a polar grid inside the city) with the largest clearance from
/// the forbidden sets.
pub fn anchors(cities: &[Geometry], obstacles: &[Geometry]) -> Vec<[f64; 2]> {
    cities
        .iter()
        .map(|g| {
            let c = center(g);
            if !blocked(obstacles, c) {
                return c;
            }
            let (lo, hi) = bbox(g);
            let mut best = (f64::NEG_INFINITY, c);
            for i in 0..=12 {
                for j in 0..=12 {
                    let p = [
                        lo[0] + (hi[0] - lo[0]) * i as f64 / 12.0,
                        lo[1] + (hi[1] - lo[1]) * j as f64 / 12.0,
                    ];
                    if phi(g, p) > -0.1 {
                        continue;
                    }
                    let clearance = obstacles
                        .iter()
                        .map(|o| phi(o, p))
                        .fold(f64::INFINITY, f64::min);
                    if clearance > best.0 {
                        best = (clearance, p);
                    }
                }
            }
            best.1
        })
        .collect()
}

/// Whether the segment `a`–`b` misses every forbidden set (sampled every
/// 0.01 length units, at least 8 samples).
pub fn segment_free(obstacles: &[Geometry], a: [f64; 2], b: [f64; 2]) -> bool {
    !obstacles.iter().any(|g| segment_meets(g, a, b))
}

/// Whether the segment `a b` meets the closed set `phi(g, ·) <= 0`,
/// exactly: the closest point of the segment to the ellipse's centre in
/// the ellipse's unit-circle frame, or the half-plane clipping of the
/// segment against a box or a convex polygon (Cyrus–Beck). (It sampled
/// the segment every 0.01 before; that was 80% of the 80-city order
/// search.)
pub fn segment_meets(g: &Geometry, a: [f64; 2], b: [f64; 2]) -> bool {
    // Keeps `s in [lo, hi]` with `f(s) = fa + s (fb - fa) <= 0`.
    fn clip(lo: &mut f64, hi: &mut f64, fa: f64, fb: f64) {
        let df = fb - fa;
        if df.abs() < 1e-300 {
            if fa > 0.0 {
                *hi = f64::NEG_INFINITY;
            }
        } else {
            let s = -fa / df;
            if df > 0.0 {
                *hi = hi.min(s);
            } else {
                *lo = lo.max(s);
            }
        }
    }
    match g {
        Geometry::Ellipse {
            center,
            axes,
            angle,
        } => {
            // The ellipse lies in the square of half-side its major axis:
            // a segment whose box misses that square misses the ellipse
            // (exact, and most pairs of a cluttered scene end here: the
            // `sin_cos` below was 42 % of an 80-city, 30-zone surrogate).
            let r = axes[0].abs().max(axes[1].abs());
            if a[0].max(b[0]) < center[0] - r
                || a[0].min(b[0]) > center[0] + r
                || a[1].max(b[1]) < center[1] - r
                || a[1].min(b[1]) > center[1] + r
            {
                return false;
            }
            let frame = EllipseFrame::new(*center, *axes, *angle);
            let (qa, qb) = (frame.to_unit(a), frame.to_unit(b));
            let d = [qb[0] - qa[0], qb[1] - qa[1]];
            let dd = d[0] * d[0] + d[1] * d[1];
            let s = if dd > 0.0 {
                (-(qa[0] * d[0] + qa[1] * d[1]) / dd).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = [qa[0] + s * d[0], qa[1] + s * d[1]];
            q[0] * q[0] + q[1] * q[1] <= 1.0
        }
        Geometry::Box { lo, hi } => {
            let (mut s0, mut s1) = (0.0f64, 1.0f64);
            for k in 0..2 {
                clip(&mut s0, &mut s1, lo[k] - a[k], lo[k] - b[k]);
                clip(&mut s0, &mut s1, a[k] - hi[k], b[k] - hi[k]);
            }
            s0 <= s1
        }
        Geometry::Polygon { vertices } => {
            // phi is the largest of affine edge distances: clip by each.
            let n = vertices.len();
            if n < 3 {
                return false;
            }
            let sign = orientation(vertices);
            let (mut s0, mut s1) = (0.0f64, 1.0f64);
            for i in 0..n {
                let (p, q) = (vertices[i], vertices[(i + 1) % n]);
                let (ex, ey) = (q[0] - p[0], q[1] - p[1]);
                let dist = |x: [f64; 2]| -sign * (ex * (x[1] - p[1]) - ey * (x[0] - p[0]));
                clip(&mut s0, &mut s1, dist(a), dist(b));
            }
            s0 <= s1
        }
    }
}

/// A uniform grid over a rectangle, blocked where a forbidden set is.
pub struct Grid {
    lo: [f64; 2],
    h: f64,
    nx: usize,
    ny: usize,
    blocked: Vec<bool>,
}

#[derive(PartialEq)]
struct Item(f64, usize);
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

impl Grid {
    /// The grid polyline `a → b` along a [`Grid::dijkstra`] predecessor
    /// tree rooted at `a`'s cell (`b`'s cell reachable).
    pub(crate) fn trace(&self, pred: &[usize], a: [f64; 2], b: [f64; 2]) -> Vec<[f64; 2]> {
        let mut cells = vec![self.cell(b)];
        let mut c = cells[0];
        while pred[c] != usize::MAX {
            c = pred[c];
            cells.push(c);
        }
        cells.reverse();
        let mut raw = vec![a];
        raw.extend(cells.iter().skip(1).map(|&c| self.point(c)));
        raw.push(b);
        raw
    }

    /// A grid with about `cells` cells on its longer side covering `points`
    /// and the obstacles, with a margin.
    pub fn new(points: &[[f64; 2]], obstacles: &[Geometry], cells: usize) -> Grid {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let mut grow = |p: [f64; 2]| {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        };
        points.iter().for_each(|&p| grow(p));
        for o in obstacles {
            let (a, b) = bbox(o);
            grow(a);
            grow(b);
        }
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-9);
        let pad = 0.05 * span;
        let lo = [lo[0] - pad, lo[1] - pad];
        let h = (span + 2.0 * pad) / cells.max(2) as f64;
        let nx = ((hi[0] + pad - lo[0]) / h).ceil() as usize + 1;
        let ny = ((hi[1] + pad - lo[1]) / h).ceil() as usize + 1;
        let mut blocked_cells = vec![false; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                let p = [lo[0] + i as f64 * h, lo[1] + j as f64 * h];
                blocked_cells[j * nx + i] = blocked(obstacles, p);
            }
        }
        Grid {
            lo,
            h,
            nx,
            ny,
            blocked: blocked_cells,
        }
    }

    pub(crate) fn cell(&self, p: [f64; 2]) -> usize {
        let i = ((p[0] - self.lo[0]) / self.h)
            .round()
            .clamp(0.0, (self.nx - 1) as f64) as usize;
        let j = ((p[1] - self.lo[1]) / self.h)
            .round()
            .clamp(0.0, (self.ny - 1) as f64) as usize;
        j * self.nx + i
    }

    pub(crate) fn point(&self, c: usize) -> [f64; 2] {
        let (i, j) = (c % self.nx, c / self.nx);
        [
            self.lo[0] + i as f64 * self.h,
            self.lo[1] + j as f64 * self.h,
        ]
    }

    /// Dijkstra from `p`; returns distances and predecessors per cell.
    /// The source cell is usable even if blocked (anchors may sit there).
    pub(crate) fn dijkstra(&self, p: [f64; 2]) -> (Vec<f64>, Vec<usize>) {
        let n = self.nx * self.ny;
        let mut dist = vec![f64::INFINITY; n];
        let mut pred = vec![usize::MAX; n];
        let s = self.cell(p);
        dist[s] = 0.0;
        let mut heap = BinaryHeap::new();
        heap.push(Item(0.0, s));
        let d2 = std::f64::consts::SQRT_2 * self.h;
        while let Some(Item(d, c)) = heap.pop() {
            if d > dist[c] {
                continue;
            }
            let (i, j) = ((c % self.nx) as i64, (c / self.nx) as i64);
            for (di, dj) in [
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (1, -1),
                (-1, 1),
                (-1, -1),
            ] {
                let (a, b) = (i + di, j + dj);
                if a < 0 || b < 0 || a >= self.nx as i64 || b >= self.ny as i64 {
                    continue;
                }
                let nb = b as usize * self.nx + a as usize;
                if self.blocked[nb] {
                    continue;
                }
                let w = if di != 0 && dj != 0 { d2 } else { self.h };
                if d + w < dist[nb] {
                    dist[nb] = d + w;
                    pred[nb] = c;
                    heap.push(Item(d + w, nb));
                }
            }
        }
        (dist, pred)
    }
}

/// Travel-cost surrogate between points, with the polyline realising each
/// cost (for guesses).
pub struct Surrogate {
    pub points: Vec<[f64; 2]>,
    pub cost: Vec<Vec<f64>>,
    paths: Vec<Vec<Option<Vec<[f64; 2]>>>>,
}

/// The surrogates [`Surrogate::shared`] remembers (the most recent last).
type Memo = Vec<(Vec<[f64; 2]>, Vec<Geometry>, Arc<Surrogate>)>;
static SHARED: Mutex<Memo> = Mutex::new(Vec::new());

/// How many surrogates [`Surrogate::shared`] remembers.
const SHARED_KEEP: usize = 4;

impl Surrogate {
    /// [`Surrogate::new`], remembered for the same points and forbidden
    /// sets (compared exactly): the re-solves of neighbouring orders and
    /// their ranking see the same cities, and rebuilding the costs took
    /// 7.8 s of each 17 s re-solve of a 160-city order among 24 zones.
    pub fn shared(points: Vec<[f64; 2]>, obstacles: &[Geometry]) -> Arc<Surrogate> {
        let hit = |m: &Memo| {
            m.iter()
                .find(|(p, o, _)| *p == points && o.as_slice() == obstacles)
                .map(|e| e.2.clone())
        };
        if let Some(s) = SHARED.lock().ok().and_then(|m| hit(&m)) {
            return s;
        }
        let s = Arc::new(Surrogate::new(points.clone(), obstacles));
        if let Ok(mut m) = SHARED.lock() {
            if hit(&m).is_none() {
                m.push((points, obstacles.to_vec(), s.clone()));
                if m.len() > SHARED_KEEP {
                    m.remove(0);
                }
            }
        }
        s
    }

    /// Costs between all `points` avoiding `obstacles`.
    pub fn new(points: Vec<[f64; 2]>, obstacles: &[Geometry]) -> Surrogate {
        let n = points.len();
        let mut cost = vec![vec![0.0; n]; n];
        let mut paths = vec![vec![None; n]; n];
        let mut grid: Option<Grid> = None;
        for a in 0..n {
            let mut tree: Option<(Vec<f64>, Vec<usize>)> = None;
            for b in 0..n {
                if a == b {
                    continue;
                }
                let (pa, pb) = (points[a], points[b]);
                if segment_free(obstacles, pa, pb) {
                    cost[a][b] = (pb[0] - pa[0]).hypot(pb[1] - pa[1]);
                    continue;
                }
                let g = grid.get_or_insert_with(|| Grid::new(&points, obstacles, 200));
                let (dist, pred) = tree.get_or_insert_with(|| g.dijkstra(pa));
                let tc = g.cell(pb);
                let d = dist[tc];
                if !d.is_finite() {
                    cost[a][b] = 1e6 * (1.0 + (pb[0] - pa[0]).hypot(pb[1] - pa[1]));
                    continue;
                }
                // Polyline back from the target, shortcut by visibility.
                let raw = g.trace(pred, pa, pb);
                let poly = shortcut(obstacles, &raw);
                cost[a][b] = poly
                    .windows(2)
                    .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
                    .sum();
                paths[a][b] = Some(poly);
            }
        }
        // Symmetrise (grid paths may differ slightly by direction).
        #[allow(clippy::needless_range_loop)]
        for a in 0..n {
            for b in 0..a {
                let m = cost[a][b].min(cost[b][a]);
                cost[a][b] = m;
                cost[b][a] = m;
            }
        }
        Surrogate {
            points,
            cost,
            paths,
        }
    }

    /// The polyline from point `a` to point `b` realising (about) the cost.
    pub fn path(&self, a: usize, b: usize) -> Vec<[f64; 2]> {
        if let Some(p) = &self.paths[a][b] {
            return p.clone();
        }
        if let Some(p) = &self.paths[b][a] {
            let mut p = p.clone();
            p.reverse();
            return p;
        }
        vec![self.points[a], self.points[b]]
    }
}

/// Greedy visibility shortcut of a polyline, then string pulling: each
/// interior vertex moves toward the midpoint of its neighbours while both
/// of its segments stay free, which pulls the grid path taut.
pub(crate) fn shortcut(obstacles: &[Geometry], raw: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = vec![raw[0]];
    let mut i = 0;
    while i + 1 < raw.len() {
        let mut j = raw.len() - 1;
        while j > i + 1 && !segment_free(obstacles, raw[i], raw[j]) {
            j -= 1;
        }
        out.push(raw[j]);
        i = j;
    }
    // Densify so vertices can slide along the obstacle boundary.
    let mut dense = vec![out[0]];
    for w in out.windows(2) {
        let len = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        let n = (len / 0.05).ceil().clamp(1.0, 50.0) as usize;
        for k in 1..=n {
            let s = k as f64 / n as f64;
            dense.push([
                w[0][0] + s * (w[1][0] - w[0][0]),
                w[0][1] + s * (w[1][1] - w[0][1]),
            ]);
        }
    }
    for _ in 0..60 {
        for k in 1..dense.len().saturating_sub(1) {
            let (a, b) = (dense[k - 1], dense[k + 1]);
            let m = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
            let c = dense[k];
            for s in [1.0, 0.5, 0.25] {
                let q = [c[0] + s * (m[0] - c[0]), c[1] + s * (m[1] - c[1])];
                if segment_free(obstacles, a, q) && segment_free(obstacles, q, b) {
                    dense[k] = q;
                    break;
                }
            }
        }
    }
    dense
}

/// Cost of the open path `start → order… → end` (indices into the
/// surrogate's points).
pub fn path_cost(cost: &[Vec<f64>], start: usize, order: &[usize], end: usize) -> f64 {
    let mut s = 0.0;
    let mut prev = start;
    for &c in order {
        s += cost[prev][c];
        prev = c;
    }
    s + cost[prev][end]
}

/// An order of `cities` (indices into the surrogate) for the open path from
/// `start` to `end`: nearest neighbour, then 2-opt and or-opt to a local
/// optimum.
pub fn best_order(cost: &[Vec<f64>], start: usize, cities: &[usize], end: usize) -> Vec<usize> {
    let mut left: Vec<usize> = cities.to_vec();
    let mut order = Vec::with_capacity(left.len());
    let mut at = start;
    while !left.is_empty() {
        let (k, _) = left
            .iter()
            .enumerate()
            .min_by(|a, b| cost[at][*a.1].total_cmp(&cost[at][*b.1]))
            .unwrap_or((0, &0));
        at = left.swap_remove(k);
        order.push(at);
    }
    improve(cost, start, &mut order, end);
    order
}

/// 2-opt and or-opt (segments of 1–3) until no move improves the path.
pub fn improve(cost: &[Vec<f64>], start: usize, order: &mut Vec<usize>, end: usize) {
    let n = order.len();
    if n < 2 {
        return;
    }
    let node = |o: &[usize], k: isize| -> usize {
        if k < 0 {
            start
        } else if k as usize >= o.len() {
            end
        } else {
            o[k as usize]
        }
    };
    let mut improved = true;
    let mut rounds = 0;
    while improved && rounds < 1000 {
        improved = false;
        rounds += 1;
        // 2-opt: reverse order[i..=j].
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (node(order, i as isize - 1), order[i]);
                let (c, d) = (order[j], node(order, j as isize + 1));
                let delta = cost[a][c] + cost[b][d] - cost[a][b] - cost[c][d];
                if delta < -1e-10 {
                    order[i..=j].reverse();
                    improved = true;
                }
            }
        }
        // or-opt: move a segment of length 1..=3 elsewhere (either direction).
        for len in 1..=3.min(n - 1) {
            let mut i = 0;
            while i + len <= order.len() {
                // The change of the path cost by removing the segment and
                // reinserting it (either direction) between `p` and `q` of
                // the rest, in O(1) per position (the segment's inner legs
                // keep their cost: the surrogate is symmetric).
                let seg: Vec<usize> = order[i..i + len].to_vec();
                let (s0, s1) = (seg[0], seg[len - 1]);
                let (prev, next) = (node(order, i as isize - 1), node(order, (i + len) as isize));
                let removal = cost[prev][next] - cost[prev][s0] - cost[s1][next];
                let mut rest: Vec<usize> = order[..i].to_vec();
                rest.extend_from_slice(&order[i + len..]);
                let mut best: Option<(f64, usize, bool)> = None;
                for pos in 0..=rest.len() {
                    let p = if pos == 0 { start } else { rest[pos - 1] };
                    let q = if pos == rest.len() { end } else { rest[pos] };
                    for rev in [false, true] {
                        let (a, b) = if rev { (s1, s0) } else { (s0, s1) };
                        let d = removal + cost[p][a] + cost[b][q] - cost[p][q];
                        if d < -1e-10 && best.is_none_or(|b| d < b.0) {
                            best = Some((d, pos, rev));
                        }
                    }
                }
                if let Some((_, pos, rev)) = best {
                    let mut cand = rest[..pos].to_vec();
                    if rev {
                        cand.extend(seg.iter().rev());
                    } else {
                        cand.extend_from_slice(&seg);
                    }
                    cand.extend_from_slice(&rest[pos..]);
                    *order = cand;
                    improved = true;
                }
                i += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact segment test agrees with dense sampling of `phi` on
    /// segments that clearly miss or clearly cross an ellipse, a box and a
    /// polygon (cases within 1e-3 of tangency are skipped: sampling cannot
    /// decide those).
    #[test]
    fn segment_meets_agrees_with_dense_sampling() {
        let shapes = [
            Geometry::Ellipse {
                center: [0.3, -0.2],
                axes: [1.5, 0.4],
                angle: 0.7,
            },
            Geometry::Box {
                lo: [-1.0, -0.5],
                hi: [0.5, 1.2],
            },
            Geometry::Polygon {
                vertices: vec![[0.0, -1.0], [1.2, 0.1], [0.2, 1.1], [-0.9, 0.3]],
            },
        ];
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 3.0
        };
        let (mut hits, mut misses) = (0, 0);
        for g in &shapes {
            for _ in 0..400 {
                let (a, b) = ([rnd(), rnd()], [rnd(), rnd()]);
                let min = (0..=20_000)
                    .map(|k| {
                        let s = k as f64 / 20_000.0;
                        phi(g, [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])])
                    })
                    .fold(f64::INFINITY, f64::min);
                if min.abs() < 1e-3 {
                    continue;
                }
                assert_eq!(
                    segment_meets(g, a, b),
                    min < 0.0,
                    "{g:?} {a:?} {b:?} min phi {min}"
                );
                if min < 0.0 {
                    hits += 1;
                } else {
                    misses += 1;
                }
            }
        }
        assert!(hits > 100 && misses > 100, "{hits} hits, {misses} misses");
    }

    fn disk(c: [f64; 2], r: f64) -> Geometry {
        Geometry::Ellipse {
            center: c,
            axes: [r, r],
            angle: 0.0,
        }
    }

    #[test]
    fn shapes_contain_what_they_should() {
        let e = Geometry::Ellipse {
            center: [1.0, 1.0],
            axes: [2.0, 0.5],
            angle: std::f64::consts::FRAC_PI_2,
        };
        assert!(contains(&e, [1.0, 2.9]) && !contains(&e, [2.9, 1.0]));
        let b = Geometry::Box {
            lo: [0.0, 0.0],
            hi: [1.0, 2.0],
        };
        assert!(contains(&b, [0.9, 1.9]) && !contains(&b, [1.1, 1.0]));
        let p = Geometry::Polygon {
            vertices: vec![[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]],
        };
        assert!(contains(&p, [0.2, 0.2]) && !contains(&p, [0.6, 0.6]));
    }

    #[test]
    fn detours_around_an_obstacle_cost_more_than_the_straight_line() {
        let obs = [disk([1.0, 0.0], 0.5)];
        let s = Surrogate::new(vec![[0.0, 0.0], [2.0, 0.0]], &obs);
        let c = s.cost[0][1];
        // The shortest path around a disk of radius 0.5 between points at
        // distance 1 from its centre: 2·sqrt(1 - 0.25) + 0.5·(π - 2·acos(0.5)).
        let exact = 2.0 * 0.75f64.sqrt() + 0.5 * (std::f64::consts::PI - 2.0 * 0.5f64.acos());
        assert!(
            c > 2.0 && (c - exact).abs() / exact < 0.03,
            "{c} vs {exact}"
        );
        let path = s.path(0, 1);
        assert!(path.windows(2).all(|w| segment_free(&obs, w[0], w[1])));
    }

    #[test]
    fn tour_on_a_circle_is_the_circle() {
        // 12 points on a circle, shuffled; the best closed tour from the
        // first visits them in angular order.
        let n = 12;
        let mut pts: Vec<[f64; 2]> = (0..n)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                [a.cos(), a.sin()]
            })
            .collect();
        let perm = [0, 7, 3, 10, 1, 5, 11, 2, 8, 4, 9, 6];
        pts = perm.iter().map(|&k| pts[k]).collect();
        let s = Surrogate::new(pts, &[]);
        let cities: Vec<usize> = (1..n).collect();
        let order = best_order(&s.cost, 0, &cities, 0);
        let len = path_cost(&s.cost, 0, &order, 0);
        let perfect = n as f64 * 2.0 * (std::f64::consts::PI / n as f64).sin();
        assert!((len - perfect).abs() < 1e-9, "{len} vs {perfect}");
    }
}
