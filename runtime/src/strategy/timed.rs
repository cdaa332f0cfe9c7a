//! Visiting orders for time-dependent cities (paper §4.4: cities that move,
//! cities open only in a time window): the order the sequenced strategy
//! solves first is chosen on a schedule, not on the plane's lengths
//! (docs/SOLVING.md, "Orders in time").
//!
//! The schedule of an order: the vehicle leaves the start at `t0` and
//! travels at a constant speed (its speed limit; 0.8 of it for a double
//! integrator, which must accelerate) straight to each city in turn,
//! intercepting a moving city where it will be (a fixed-point iteration on
//! the arrival time), waits for a window to open, dwells its time on task
//! and moves on; then to the end point when the walk has one. Its cost is
//! the final time plus a penalty per unit of window overrun. Up to
//! [`ENUMERATE`] cities every order is tried; beyond, or-opt, swap and
//! 2-opt moves descend from the plane order and from the order of window
//! openings.
//!
//! A moving city's position at time `t` is the minimiser of its set
//! function at `t`, tracked from the previous sample on a time grid.

use super::guess::dwell_of;
use super::implicit::{descend, phi_at};
use crate::tgraph::Hints;
use crate::tgraph::{Problem, SetRole};

/// The radii of disks around `c` inside and holding the set `phi <= 0`,
/// from 32 rays bisected to the boundary (1 % taken off and added; exact
/// for disks up to that margin); `None` when `c` is outside or the set
/// reaches 1e4.
fn ray_radii(phi: impl Fn(&[f64]) -> Option<f64>, c: [f64; 2]) -> Option<(f64, f64)> {
    if phi(&c)? > 0.0 {
        return None;
    }
    let (mut least, mut worst) = (f64::INFINITY, 0.0_f64);
    for k in 0..32 {
        let th = std::f64::consts::TAU * k as f64 / 32.0;
        let d = [th.cos(), th.sin()];
        let at = |s: f64| phi(&[c[0] + s * d[0], c[1] + s * d[1]]);
        let (mut lo, mut hi) = (0.0, 0.1);
        while at(hi)? <= 0.0 {
            (lo, hi) = (hi, 2.0 * hi);
            if hi > 1e4 {
                return None;
            }
        }
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if at(mid)? <= 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        worst = worst.max(hi);
        least = least.min(lo);
    }
    Some((0.99 * least, 1.01 * worst + 1e-9))
}

/// Orders of up to this many time-dependent cities are enumerated.
pub const ENUMERATE: usize = 8;

/// Penalty per second a dwell ends after its window closes.
const OVERRUN: f64 = 1e3;

/// One city of the schedule.
struct Stop {
    member: (usize, usize),
    /// Centre samples `c(t0 + k dt)`.
    track: Vec<[f64; 2]>,
    radius: f64,
    /// The radius of a disk around the centre that holds the city
    /// (an ellipse's larger semi-axis); `None` when unknown.
    outer: Option<f64>,
    window: Option<(f64, f64)>,
    dwell: f64,
}

/// The schedule model of a problem.
pub struct Schedule {
    stops: Vec<Stop>,
    t0: f64,
    dt: f64,
    start: [f64; 2],
    end: Option<[f64; 2]>,
    speed: f64,
    /// Whether `speed` bounds the label's speed (a single integrator with
    /// a known limit), so that [`Schedule::window_miss`] is a proof.
    exact_speed: bool,
}

impl Stop {
    fn at(&self, t: f64, t0: f64, dt: f64) -> [f64; 2] {
        let x = ((t - t0) / dt).max(0.0);
        let k = (x.floor() as usize).min(self.track.len() - 1);
        let k1 = (k + 1).min(self.track.len() - 1);
        let s = (x - k as f64).clamp(0.0, 1.0);
        let (a, b) = (self.track[k], self.track[k1]);
        [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl Schedule {
    /// The schedule model, or `None` when no city depends on time (no
    /// window, nothing moves) or the vehicle's position is unknown.
    pub fn of(problem: &Problem, hints: &Hints) -> Option<Schedule> {
        let pos = hints.position?;
        let start = hints.start?;
        let nv = problem.nv();
        let t0 = problem.t0.0;
        // The horizon the tracks cover: the largest final time, capped.
        let horizon = if problem.tf.1.is_finite() {
            (problem.tf.1 - t0).clamp(1.0, 1e4)
        } else {
            1e3
        };
        let samples = 200;
        let dt = horizon / samples as f64;
        let mut any_time = false;
        let mut stops = Vec::new();
        for (fi, fam) in problem.sets.iter().enumerate() {
            if fam.role != SetRole::City {
                continue;
            }
            let moving = crate::tgraph::reads_time(&*fam.phi);
            for (mi, m) in fam.members.iter().enumerate() {
                if !super::measured(problem, fi, mi) {
                    continue;
                }
                any_time |= moving || m.window.is_some();
                let c0 = match &m.geometry {
                    Some(g) => super::order::center(g),
                    None => start,
                };
                let radius = match &m.geometry {
                    Some(crate::tgraph::Geometry::Ellipse { axes, .. }) => {
                        axes[0].abs().min(axes[1].abs())
                    }
                    _ => 0.0,
                };
                let outer = match &m.geometry {
                    Some(crate::tgraph::Geometry::Ellipse { axes, .. }) => {
                        Some(axes[0].abs().max(axes[1].abs()))
                    }
                    Some(crate::tgraph::Geometry::Box { lo, hi }) => {
                        Some(0.5 * (hi[0] - lo[0]).hypot(hi[1] - lo[1]))
                    }
                    _ => None,
                };
                let mut track = vec![c0];
                let mut base = super::guess::probe_point(problem);
                if moving {
                    // From sample 0: `c0` is only where the descent starts
                    // (the start point when the set has no static shape).
                    track.clear();
                    let mut c = c0.to_vec();
                    for k in 0..=samples {
                        let t = t0 + k as f64 * dt;
                        base[nv - 1] = t;
                        let phi = |p: &[f64]| phi_at(problem, fi, mi, &pos, &base, p);
                        if let Some((p, v)) = descend(&phi, &c, f64::NEG_INFINITY, 6) {
                            if v <= 0.0 {
                                c = p;
                            }
                        }
                        track.push([c[0], c[1]]);
                    }
                    // A set written with `t` that does not move (zero
                    // velocities) is static.
                    if track.iter().all(|p| dist(*p, track[0]) <= 1e-9) {
                        track.truncate(1);
                    }
                }
                // A set without a static shape (written with `t`) that does
                // not move: its radii from rays at `t0`.
                let rays = if m.geometry.is_none() && track.len() == 1 {
                    base[nv - 1] = t0;
                    ray_radii(
                        |p: &[f64]| phi_at(problem, fi, mi, &pos, &base, p),
                        track[0],
                    )
                } else {
                    None
                };
                let outer = outer.or(rays.map(|r| r.1));
                let radius = rays.map_or(radius, |r| r.0);
                stops.push(Stop {
                    member: (fi, mi),
                    track,
                    radius,
                    outer,
                    window: m.window,
                    dwell: dwell_of(problem, hints, (fi, mi)),
                });
            }
        }
        if !any_time || stops.is_empty() {
            return None;
        }
        let vmax = hints.max_speed.unwrap_or(1.0);
        let speed = if hints.velocity.is_some() {
            0.8 * vmax
        } else {
            vmax
        };
        Some(Schedule {
            stops,
            t0,
            dt,
            start,
            end: hints.end,
            speed: speed.max(1e-9),
            exact_speed: hints.position_rate.is_some()
                && hints.velocity.is_none()
                && hints.max_speed.is_some(),
        })
    }

    /// Number of cities.
    pub fn len(&self) -> usize {
        self.stops.len()
    }

    /// Whether there are no cities.
    pub fn is_empty(&self) -> bool {
        self.stops.is_empty()
    }

    /// The final time of the schedule of `order` (indices into the
    /// schedule's cities) plus the window-overrun penalty.
    pub fn cost(&self, order: &[usize]) -> f64 {
        let (mut p, mut t) = (self.start, self.t0);
        let mut penalty = 0.0;
        for (k, &i) in order.iter().enumerate() {
            let s = &self.stops[i];
            // Intercept: t_a = t + (|c(t_a) − p| − r) / v.
            let mut ta = t;
            for _ in 0..20 {
                let c = s.at(ta, self.t0, self.dt);
                let next = t + (dist(c, p) - s.radius).max(0.0) / self.speed;
                if (next - ta).abs() < 1e-9 {
                    ta = next;
                    break;
                }
                ta = next;
            }
            if let Some((a, b)) = s.window {
                ta = ta.max(a);
                penalty += (ta + s.dwell - b).max(0.0);
            }
            let td = ta + s.dwell;
            // Entered on the city's edge facing where the vehicle came
            // from; during the dwell it moves inside toward the edge facing
            // what comes next, as far as the dwell lets it at the speed
            // (without this, 40 windowed cities were ranked as if every
            // dwell stood still).
            let c = s.at(td, self.t0, self.dt);
            let edge = |q: [f64; 2]| {
                let d = dist(c, q);
                if d > 1e-12 {
                    let f = s.radius.min(d) / d;
                    [c[0] + f * (q[0] - c[0]), c[1] + f * (q[1] - c[1])]
                } else {
                    c
                }
            };
            let entry = edge(p);
            let next = match order.get(k + 1) {
                Some(&j) => Some(self.stops[j].at(td, self.t0, self.dt)),
                None => self.end,
            };
            // Moving cities keep the entry point: with the move during
            // the dwell, 40 moving cities were ranked into an order the
            // interior point did not solve (166.3 unverified against 133.7).
            p = match next.filter(|_| s.track.len() == 1) {
                Some(q) => {
                    let exit = edge(q);
                    let l = dist(entry, exit);
                    let f = if l > 1e-12 {
                        (s.dwell * self.speed / l).min(1.0)
                    } else {
                        1.0
                    };
                    [
                        entry[0] + f * (exit[0] - entry[0]),
                        entry[1] + f * (exit[1] - entry[1]),
                    ]
                }
                None => entry,
            };
            t = td;
        }
        if let Some(e) = self.end {
            t += dist(p, e) / self.speed;
        }
        t + OVERRUN * penalty
    }

    /// The best order found: every order up to [`ENUMERATE`] cities, else
    /// local search from each of `starts` (and the order of window
    /// openings). As `(family, member)` pairs.
    pub fn best(&self, starts: &[Vec<usize>]) -> Vec<(usize, usize)> {
        let n = self.len();
        let best = if n <= ENUMERATE {
            let mut perm: Vec<usize> = (0..n).collect();
            let mut best = (self.cost(&perm), perm.clone());
            // Heap's algorithm.
            let mut c = vec![0usize; n];
            let mut i = 0;
            while i < n {
                if c[i] < i {
                    if i % 2 == 0 {
                        perm.swap(0, i);
                    } else {
                        perm.swap(c[i], i);
                    }
                    let v = self.cost(&perm);
                    if v < best.0 - 1e-12 {
                        best = (v, perm.clone());
                    }
                    c[i] += 1;
                    i = 0;
                } else {
                    c[i] = 0;
                    i += 1;
                }
            }
            best.1
        } else {
            let mut by_window: Vec<usize> = (0..n).collect();
            by_window.sort_by(|&a, &b| {
                let wa = self.stops[a].window.map_or(f64::INFINITY, |w| w.1);
                let wb = self.stops[b].window.map_or(f64::INFINITY, |w| w.1);
                wa.total_cmp(&wb)
            });
            let mut cands: Vec<Vec<usize>> =
                starts.iter().filter(|s| s.len() == n).cloned().collect();
            cands.push(by_window);
            cands
                .into_iter()
                .map(|o| self.descend(o))
                .min_by(|a, b| self.cost(a).total_cmp(&self.cost(b)))
                .unwrap_or_default()
        };
        best.iter().map(|&i| self.stops[i].member).collect()
    }

    /// Or-opt (segments of 1–3), swap and 2-opt moves until none improves.
    fn descend(&self, mut o: Vec<usize>) -> Vec<usize> {
        let n = o.len();
        let mut cur = self.cost(&o);
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(2);
        let mut improved = true;
        while improved && std::time::Instant::now() < deadline {
            improved = false;
            for len in 1..=3.min(n) {
                for i in 0..=n - len {
                    for j in 0..=n - len {
                        if j == i {
                            continue;
                        }
                        let mut q = o.clone();
                        let seg: Vec<usize> = q.drain(i..i + len).collect();
                        let at = j.min(q.len());
                        q.splice(at..at, seg);
                        let v = self.cost(&q);
                        if v < cur - 1e-9 {
                            (o, cur, improved) = (q, v, true);
                        }
                    }
                }
            }
            for i in 0..n {
                for j in i + 1..n {
                    let mut q = o.clone();
                    q.swap(i, j);
                    let v = self.cost(&q);
                    if v < cur - 1e-9 {
                        (o, cur, improved) = (q, v, true);
                    }
                    let mut r = o.clone();
                    r[i..=j].reverse();
                    let v = self.cost(&r);
                    if v < cur - 1e-9 {
                        (o, cur, improved) = (r, v, true);
                    }
                }
            }
        }
        o
    }

    /// A proof that `order` cannot meet its windows: for a vehicle whose
    /// label moves at most at the schedule's speed (a single integrator
    /// with a known limit) among cities that do not move, the leg between
    /// two dwells takes at least the distance between disks holding the
    /// cities over that speed, and a dwell starts no earlier than its
    /// window opens. Returns the city whose dwell ends furthest after its
    /// window closes, and by how much, when some must; `None` when none
    /// must or the bound does not apply.
    pub fn window_miss(&self, order: &[(usize, usize)]) -> Option<((usize, usize), f64)> {
        if !self.exact_speed {
            return None;
        }
        let (mut p, mut pr, mut t) = (self.start, 0.0, self.t0);
        let mut worst: Option<((usize, usize), f64)> = None;
        for &m in order {
            let s = &self.stops[self.index_of(m)?];
            let outer = s.outer?;
            if s.track.len() > 1 {
                return None;
            }
            let c = s.track[0];
            let arrive = t + (dist(p, c) - pr - outer).max(0.0) / self.speed;
            let begin = s.window.map_or(arrive, |(a, _)| arrive.max(a));
            let end = begin + s.dwell;
            if let Some((_, b)) = s.window {
                let miss = end - b;
                if miss > 1e-6 * (1.0 + b.abs()) && worst.is_none_or(|w| miss > w.1) {
                    worst = Some((m, miss));
                }
            }
            (t, p, pr) = (end, c, outer);
        }
        worst
    }

    /// The speed the schedule flies at.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// The schedule's index of a `(family, member)` city.
    pub fn index_of(&self, member: (usize, usize)) -> Option<usize> {
        self.stops.iter().position(|s| s.member == member)
    }
}
