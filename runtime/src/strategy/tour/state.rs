//! The working state of a tour search: order, waypoints, their length;
//! moves and waypoint optimisation on it.

use super::*;

/// The working state of a search: order and waypoints.
#[derive(Clone)]
pub(super) struct State<'a> {
    pub(super) inst: &'a Instance,
    pub(super) seq: Vec<usize>,
    pub(super) wp: Vec<P>,
}

impl<'a> State<'a> {
    pub(super) fn new(inst: &'a Instance, seq: Vec<usize>) -> State<'a> {
        let wp = seq.iter().map(|&c| inst.anchors[c]).collect();
        State { inst, seq, wp }
    }

    pub(super) fn n(&self) -> isize {
        self.seq.len() as isize
    }

    /// Surrogate node of position `p` (-1 = start, n = end).
    pub(super) fn node(&self, p: isize) -> usize {
        if p < 0 {
            0
        } else if p >= self.n() {
            self.inst.len() + 1
        } else {
            self.seq[p as usize] + 1
        }
    }

    pub(super) fn pt(&self, p: isize) -> P {
        if p < 0 {
            self.inst.start
        } else if p >= self.n() {
            self.inst.end
        } else {
            self.wp[p as usize]
        }
    }

    /// Leg `k`: from position `k - 1` to position `k`.
    pub(super) fn leg(&self, k: isize) -> f64 {
        dist(self.pt(k - 1), self.pt(k)) + self.inst.excess(self.node(k - 1), self.node(k))
    }

    pub(super) fn length(&self) -> f64 {
        (0..=self.n()).map(|k| self.leg(k)).sum()
    }

    /// [`length`](State::length) with the legs' Chebyshev distances.
    pub(super) fn chebyshev_length(&self) -> f64 {
        (0..=self.n())
            .map(|k| {
                let (a, b) = (self.pt(k - 1), self.pt(k));
                (a[0] - b[0]).abs().max((a[1] - b[1]).abs())
                    + self.inst.excess(self.node(k - 1), self.node(k))
            })
            .sum()
    }

    /// Re-solves the waypoint at `p`; returns how far it moved.
    pub(super) fn solve_at(&mut self, p: usize) -> f64 {
        let (a, b) = (self.pt(p as isize - 1), self.pt(p as isize + 1));
        let q = self.inst.city_point(self.seq[p], a, b);
        let old = self.wp[p];
        if via(a, q, b) < via(a, old, b) {
            self.wp[p] = q;
            dist(q, old)
        } else {
            0.0
        }
    }

    /// [`solve_at`](State::solve_at), then, if the waypoint at `p` did not
    /// move and coincides with a neighbour's, [`solve_run`](State::solve_run)
    /// on its run of coincident waypoints. Returns how far the waypoints
    /// moved and the positions of the run's ends (`p`, `p` without one).
    pub(super) fn update(&mut self, p: usize) -> (f64, usize, usize) {
        let moved = self.solve_at(p);
        if moved > 0.0 {
            return (moved, p, p);
        }
        self.solve_run(p).unwrap_or((0.0, p, p))
    }

    /// Moves the maximal run `lo..=hi` (at least two) of consecutive visits
    /// around `p` whose waypoints coincide, all disks, together to the best
    /// common point of their intersection ([`common_point`]). Single
    /// updates cannot leave such a point: each member's waypoint is held by
    /// its neighbours at the same spot, which overestimates the order's
    /// length in heavy overlap. None when there is no such run or the run
    /// does not get shorter.
    pub(super) fn solve_run(&mut self, p: usize) -> Option<(f64, usize, usize)> {
        if !self.inst.obstacles.is_empty() {
            return None;
        }
        let w = self.wp[p];
        let tol = 1e-12 * (1.0 + w[0].abs().max(w[1].abs()));
        let same = |q: usize| dist(self.wp[q], w) <= tol;
        let mut lo = p;
        while lo > 0 && same(lo - 1) {
            lo -= 1;
        }
        let mut hi = p;
        while hi + 1 < self.wp.len() && same(hi + 1) {
            hi += 1;
        }
        if lo == hi {
            return None;
        }
        let disks: Option<Vec<(P, f64)>> = self.seq[lo..=hi]
            .iter()
            .map(|&c| circle(&self.inst.cities[c]))
            .collect();
        let (a, b) = (self.pt(lo as isize - 1), self.pt(hi as isize + 1));
        let q = common_point(&disks?, a, b)?;
        if via(a, q, b) < via(a, w, b) - tol {
            self.wp[lo..=hi].iter_mut().for_each(|x| *x = q);
            Some((dist(q, w), lo, hi))
        } else {
            None
        }
    }

    /// Coordinate updates spreading from `start` positions while waypoints
    /// move by more than `tol`.
    pub(super) fn reopt_local(&mut self, start: &[usize]) {
        let n = self.seq.len();
        if n == 0 {
            return;
        }
        let tol = 1e-10 * (1.0 + self.scale());
        let mut queued = vec![false; n];
        let mut queue: std::collections::VecDeque<usize> = std::collections::VecDeque::new();
        for &p in start {
            if p < n && !queued[p] {
                queued[p] = true;
                queue.push_back(p);
            }
        }
        let mut budget = 200 * n + 1000;
        while let Some(p) = queue.pop_front() {
            queued[p] = false;
            budget -= 1;
            if budget == 0 {
                break;
            }
            let (moved, lo, hi) = self.update(p);
            if moved > tol {
                for q in [lo.wrapping_sub(1), hi + 1] {
                    if q < n && !queued[q] {
                        queued[q] = true;
                        queue.push_back(q);
                    }
                }
            }
        }
    }

    pub(super) fn scale(&self) -> f64 {
        dist(self.inst.start, self.inst.end)
            + self.wp.first().map_or(0.0, |&w| dist(w, self.inst.start))
    }

    /// The order's optimal waypoints ([`exact_waypoints`]) when the
    /// instance allows and they are shorter, polished by [`reopt_full`]
    /// (the cone program is solved to ~1e-8).
    ///
    /// [`reopt_full`]: State::reopt_full
    pub(super) fn reopt_exact(&mut self) {
        if let Some(wp) = exact_waypoints(self.inst, &self.seq) {
            if tour_length(self.inst, &self.seq, &wp) < self.length() {
                self.wp = wp;
            }
        }
        self.reopt_full();
    }

    /// Full cyclic coordinate descent until the relative change of the
    /// length falls below `1e-9` (forward and backward sweeps).
    pub(super) fn reopt_full(&mut self) {
        let n = self.seq.len();
        let mut last = self.length();
        for sweep in 0..5000 {
            if sweep % 2 == 0 {
                for p in 0..n {
                    self.update(p);
                }
            } else {
                for p in (0..n).rev() {
                    self.update(p);
                }
            }
            let now = self.length();
            if last - now <= 1e-9 * now.max(1e-300) {
                break;
            }
            last = now;
        }
    }

    pub(super) fn eps(&self) -> f64 {
        1e-10 * (1.0 + self.length().abs())
    }

    /// One pass of 2-opt moves (first improvement, each evaluated with the
    /// four waypoints at the changed legs re-optimised). True if improved.
    pub(super) fn two_opt_pass(&mut self, deadline: Instant) -> bool {
        let n = self.seq.len();
        let mut improved = false;
        if n < 2 {
            return false;
        }
        let eps = self.eps();
        for i in 0..n {
            if Instant::now() > deadline {
                break;
            }
            for j in i + 1..n {
                let (ii, jj) = (i as isize, j as isize);
                let fixed = dist(self.pt(ii - 1), self.pt(jj))
                    + self.inst.excess(self.node(ii - 1), self.node(jj))
                    + dist(self.pt(ii), self.pt(jj + 1))
                    + self.inst.excess(self.node(ii), self.node(jj + 1))
                    - self.leg(ii)
                    - self.leg(jj + 1);
                // What re-optimising the four waypoints may gain: each one's
                // detour over its new neighbours (exact for one waypoint
                // alone; doubled as a heuristic for joint moves), capped by
                // the rigorous 4 × radius per waypoint.
                let slack = |a: P, w: P, b: P| via(a, w, b) - dist(a, b);
                let (wa, wb, wc, wd) = (self.pt(ii - 1), self.pt(ii), self.pt(jj), self.pt(jj + 1));
                let mut heur = slack(wb, wc, self.pt(jj - 1)) + slack(self.pt(ii + 1), wb, wd);
                if ii >= 1 {
                    heur += slack(self.pt(ii - 2), wa, wc);
                }
                if jj + 1 < n as isize {
                    heur += slack(wb, wd, self.pt(jj + 2));
                }
                let rigorous: f64 = [ii - 1, ii, jj, jj + 1]
                    .iter()
                    .filter(|&&p| p >= 0 && p < n as isize)
                    .map(|&p| 4.0 * self.inst.radius[self.seq[p as usize]])
                    .sum();
                let bound = (2.0 * heur).min(rigorous);
                if fixed - bound >= -eps {
                    continue;
                }
                if let Some(delta) = self.two_opt_delta(i, j) {
                    if delta.0 < -eps {
                        self.seq[i..=j].reverse();
                        self.wp[i..=j].reverse();
                        for (p, q) in delta.1 {
                            self.wp[p] = q;
                        }
                        let around: Vec<usize> =
                            [i.wrapping_sub(1), i, j, j + 1].into_iter().collect();
                        self.reopt_local(&around);
                        improved = true;
                    }
                }
            }
        }
        improved
    }

    /// Length change of reversing `i..=j` with the waypoints at positions
    /// `i-1, i, j, j+1` re-optimised (two sweeps), and those waypoints.
    #[allow(clippy::type_complexity)]
    pub(super) fn two_opt_delta(&self, i: usize, j: usize) -> Option<(f64, Vec<(usize, P)>)> {
        let n = self.seq.len() as isize;
        let (ii, jj) = (i as isize, j as isize);
        let map = |p: isize| -> isize {
            if p >= ii && p <= jj {
                ii + jj - p
            } else {
                p
            }
        };
        let mut over: Vec<(usize, P)> = Vec::with_capacity(4);
        let npt = |over: &Vec<(usize, P)>, p: isize| -> P {
            if p >= 0 && p < n {
                if let Some(&(_, q)) = over.iter().find(|o| o.0 as isize == p) {
                    return q;
                }
            }
            self.pt(map(p))
        };
        let nnode = |p: isize| self.node(map(p));
        let mut reo: Vec<isize> = [ii - 1, ii, jj, jj + 1]
            .into_iter()
            .filter(|&p| p >= 0 && p < n)
            .collect();
        reo.dedup();
        for _ in 0..2 {
            for &p in &reo {
                let (a, b) = (npt(&over, p - 1), npt(&over, p + 1));
                let cur = npt(&over, p);
                let c = nnode(p) - 1;
                let q = self.inst.city_point(c, a, b);
                if via(a, q, b) < via(a, cur, b) {
                    match over.iter_mut().find(|o| o.0 as isize == p) {
                        Some(o) => o.1 = q,
                        None => over.push((p as usize, q)),
                    }
                }
            }
        }
        let mut legs: Vec<isize> = [ii - 1, ii, ii + 1, jj, jj + 1, jj + 2]
            .into_iter()
            .filter(|&k| k >= 0 && k <= n)
            .collect();
        legs.sort_unstable();
        legs.dedup();
        let new: f64 = legs
            .iter()
            .map(|&k| {
                dist(npt(&over, k - 1), npt(&over, k)) + self.inst.excess(nnode(k - 1), nnode(k))
            })
            .sum();
        let old: f64 = legs.iter().map(|&k| self.leg(k)).sum();
        Some((new - old, over))
    }

    /// One pass of or-opt moves: segments of 1–3 visits moved (either
    /// direction) to their best gap; a single moved visit gets its waypoint
    /// re-optimised for the new gap. True if improved.
    pub(super) fn or_opt_pass(&mut self, deadline: Instant) -> bool {
        let mut improved = false;
        for len in 1..=3usize {
            let mut i = 0;
            while i + len <= self.seq.len() {
                if Instant::now() > deadline {
                    return improved;
                }
                if self.seq.len() > len && self.or_opt_at(i, len) {
                    improved = true;
                }
                i += 1;
            }
        }
        improved
    }

    pub(super) fn or_opt_at(&mut self, i: usize, len: usize) -> bool {
        let n = self.n();
        let eps = self.eps();
        let (ii, ll) = (i as isize, len as isize);
        let (pp, nn) = (ii - 1, ii + ll);
        let gain = self.leg(ii) + self.leg(nn)
            - dist(self.pt(pp), self.pt(nn))
            - self.inst.excess(self.node(pp), self.node(nn));
        let (s0, s1) = (ii, ii + ll - 1);
        let mut best: Option<(f64, isize, bool, P)> = None;
        for g in -1..n {
            if g >= pp && g <= s1 {
                continue;
            }
            let (u, v) = (g, g + 1);
            let (wu, wv) = (self.pt(u), self.pt(v));
            let (nu, nv) = (self.node(u), self.node(v));
            let base = dist(wu, wv) + self.inst.excess(nu, nv);
            if len == 1 {
                let c = self.seq[i];
                let lb = via(wu, self.inst.centers[c], wv) - 2.0 * self.inst.radius[c];
                let ex = self.inst.excess(nu, c + 1) + self.inst.excess(c + 1, nv);
                if lb + ex - base >= gain - eps {
                    continue;
                }
                let q = self.inst.city_point(c, wu, wv);
                let ins = via(wu, q, wv) + ex - base;
                let d = ins - gain;
                if d < -eps && best.as_ref().is_none_or(|b| d < b.0) {
                    best = Some((d, g, false, q));
                }
            } else {
                for rev in [false, true] {
                    let (first, last) = if rev { (s1, s0) } else { (s0, s1) };
                    let ins = dist(wu, self.pt(first))
                        + self.inst.excess(nu, self.node(first))
                        + dist(self.pt(last), wv)
                        + self.inst.excess(self.node(last), nv)
                        - base;
                    let d = ins - gain;
                    if d < -eps && best.as_ref().is_none_or(|b| d < b.0) {
                        best = Some((d, g, rev, [0.0; 2]));
                    }
                }
            }
        }
        let Some((_, g, rev, q)) = best else {
            return false;
        };
        let mut seg: Vec<(usize, P)> = (i..i + len).map(|k| (self.seq[k], self.wp[k])).collect();
        if len == 1 {
            seg[0].1 = q;
        }
        if rev {
            seg.reverse();
        }
        let mut rest: Vec<(usize, P)> = (0..self.seq.len())
            .filter(|k| *k < i || *k >= i + len)
            .map(|k| (self.seq[k], self.wp[k]))
            .collect();
        // Gap after position g of the old tour, in the rest's indexing.
        let at = if g < ii {
            (g + 1) as usize
        } else {
            (g + 1) as usize - len
        };
        rest.splice(at..at, seg);
        self.seq = rest.iter().map(|x| x.0).collect();
        self.wp = rest.iter().map(|x| x.1).collect();
        // The old neighbours P, N were rest positions i - 1, i.
        let shifted = |x: usize| if x < at { x } else { x + len };
        let mut around: Vec<usize> = (at.saturating_sub(1)..at + len + 1).collect();
        if i > 0 {
            around.push(shifted(i - 1));
        }
        around.push(shifted(i));
        self.reopt_local(&around);
        true
    }

    /// 2-opt and or-opt passes until neither improves (or the deadline).
    pub(super) fn local_search(&mut self, deadline: Instant) {
        for _ in 0..1000 {
            let a = self.two_opt_pass(deadline);
            let b = self.or_opt_pass(deadline);
            if !(a || b) || Instant::now() > deadline {
                break;
            }
        }
        self.reopt_full();
    }

    pub(super) fn tour(&self) -> Tour {
        Tour {
            order: self.seq.clone(),
            waypoints: self.wp.clone(),
            length: self.length(),
        }
    }

    /// Double bridge `A B C D → A C B D` (a segment reversal for short
    /// tours).
    pub(super) fn kick(&mut self, rng: &mut Rng) {
        let n = self.seq.len();
        if n < 3 {
            return;
        }
        if n < 8 {
            let i = rng.below(n - 1);
            let j = i + 1 + rng.below(n - 1 - i);
            self.seq[i..=j].reverse();
            self.wp[i..=j].reverse();
        } else {
            let mut c = [
                1 + rng.below(n - 1),
                1 + rng.below(n - 1),
                1 + rng.below(n - 1),
            ];
            c.sort_unstable();
            if c[0] == c[1] || c[1] == c[2] {
                let i = rng.below(n - 1);
                let j = i + 1 + rng.below(n - 1 - i);
                self.seq[i..=j].reverse();
                self.wp[i..=j].reverse();
            } else {
                let mut s = self.seq[..c[0]].to_vec();
                s.extend_from_slice(&self.seq[c[1]..c[2]]);
                s.extend_from_slice(&self.seq[c[0]..c[1]]);
                s.extend_from_slice(&self.seq[c[2]..]);
                let mut w = self.wp[..c[0]].to_vec();
                w.extend_from_slice(&self.wp[c[1]..c[2]]);
                w.extend_from_slice(&self.wp[c[0]..c[1]]);
                w.extend_from_slice(&self.wp[c[2]..]);
                self.seq = s;
                self.wp = w;
            }
        }
        self.reopt_full();
    }

    /// Cheapest insertion of `city`: `(added length, gap g, waypoint)`
    /// (inserted after position `g`).
    pub(super) fn best_insertion(&self, city: usize) -> (f64, isize, P) {
        let c = city + 1;
        // Lower bounds of every gap (the city's circumscribed ball), then
        // exact evaluations in increasing order of the bound while it can
        // still beat the best.
        let r2 = 2.0 * self.inst.radius[city];
        let centre = self.inst.centers[city];
        let gaps = self.n() + 1;
        let mut lbs: Vec<(f64, isize)> = Vec::with_capacity(gaps as usize);
        for g in -1..self.n() {
            let (wu, wv) = (self.pt(g), self.pt(g + 1));
            let (nu, nv) = (self.node(g), self.node(g + 1));
            let base = dist(wu, wv) + self.inst.excess(nu, nv);
            let ex = self.inst.excess(nu, c) + self.inst.excess(c, nv);
            lbs.push((via(wu, centre, wv) - r2 + ex - base, g));
        }
        let mut best = (f64::INFINITY, -1, self.inst.anchors[city]);
        let eval = |g: isize| {
            let (wu, wv) = (self.pt(g), self.pt(g + 1));
            let (nu, nv) = (self.node(g), self.node(g + 1));
            let base = dist(wu, wv) + self.inst.excess(nu, nv);
            let ex = self.inst.excess(nu, c) + self.inst.excess(c, nv);
            let q = self.inst.city_point(city, wu, wv);
            (via(wu, q, wv) + ex - base, g, q)
        };
        loop {
            // The smallest remaining bound (few evaluations: the bounds
            // are tight for small cities).
            let mut k = usize::MAX;
            let mut lo = best.0;
            for (i, &(lb, _)) in lbs.iter().enumerate() {
                if lb < lo {
                    lo = lb;
                    k = i;
                }
            }
            if k == usize::MAX {
                break;
            }
            let g = lbs[k].1;
            lbs[k].0 = f64::INFINITY;
            let d = eval(g);
            if d.0 < best.0 || (d.0 == best.0 && g < best.1) {
                best = d;
            }
        }
        best
    }

    pub(super) fn insert(&mut self, city: usize, g: isize, q: P) {
        let at = (g + 1) as usize;
        self.seq.insert(at, city);
        self.wp.insert(at, q);
        self.reopt_local(&[at.wrapping_sub(1), at, at + 1]);
    }

    pub(super) fn remove(&mut self, pos: usize) {
        self.seq.remove(pos);
        self.wp.remove(pos);
        self.reopt_local(&[pos.wrapping_sub(1), pos]);
    }
}
