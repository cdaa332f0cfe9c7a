//! The close-enough tour search's working state ([`Fast`]): order,
//! waypoints, positions, candidate lists and the queue of cities to look
//! at; local search and the iterated kicks of [`search`].

use super::*;

/// For each city the `k` other cities nearest by the gap between their
/// circumscribed balls plus the obstacle excess (ties by centre distance).
fn neighbours(inst: &Instance, k: usize) -> Vec<Vec<usize>> {
    let n = inst.len();
    let k = k.min(n.saturating_sub(1));
    (0..n)
        .map(|a| {
            let mut v: Vec<(f64, f64, usize)> = (0..n)
                .filter(|&b| b != a)
                .map(|b| {
                    let d = dist(inst.centers[a], inst.centers[b]);
                    let gap =
                        (d - inst.radius[a] - inst.radius[b]).max(0.0) + inst.excess(a + 1, b + 1);
                    (gap, d, b)
                })
                .collect();
            let cmp = |x: &(f64, f64, usize), y: &(f64, f64, usize)| {
                x.0.total_cmp(&y.0)
                    .then(x.1.total_cmp(&y.1))
                    .then(x.2.cmp(&y.2))
            };
            if k > 0 && k < v.len() {
                v.select_nth_unstable_by(k - 1, cmp);
                v.truncate(k);
            }
            v.sort_by(cmp);
            v.into_iter().map(|x| x.2).collect()
        })
        .collect()
}

/// The working state of [`search`]: the order, the waypoints, the position
/// of every city, candidate lists and the queue of cities to look at.
#[derive(Clone)]
pub(super) struct Fast<'a> {
    pub(super) s: State<'a>,
    pub(super) pos: Vec<usize>,
    /// The centre-based candidate lists ([`neighbours`]).
    base: Vec<Vec<usize>>,
    /// The candidate lists in use.
    nbr: Vec<Vec<usize>>,
    queue: std::collections::VecDeque<usize>,
    inq: Vec<bool>,
    /// Least improvement of an accepted move.
    eps: f64,
    /// Waypoint movement that spreads the re-optimisation.
    tol: f64,
    rq: std::collections::VecDeque<usize>,
    rqueued: Vec<bool>,
}

impl<'a> Fast<'a> {
    pub(super) fn new(s: State<'a>) -> Fast<'a> {
        let inst = s.inst;
        let n = inst.len();
        let mut pos = vec![0; n];
        for (k, &c) in s.seq.iter().enumerate() {
            pos[c] = k;
        }
        let len = s.length();
        let eps = 1e-10 * (1.0 + len.abs());
        let mut f = Fast {
            pos,
            base: neighbours(inst, NEIGHBOURS),
            nbr: Vec::new(),
            queue: std::collections::VecDeque::new(),
            inq: vec![false; n],
            eps,
            tol: 1e-6 * (1.0 + len.abs() / (n.max(1) as f64)),
            rq: std::collections::VecDeque::new(),
            rqueued: vec![false; n],
            s,
        };
        f.nbr = f.base.clone();
        f
    }

    fn n(&self) -> usize {
        self.s.seq.len()
    }

    /// Candidate lists: the centre-based ones ([`neighbours`]) merged with
    /// the [`NEIGHBOURS`] cities whose current waypoints are nearest.
    fn rebuild_neighbours(&mut self) {
        let n = self.n();
        let k = NEIGHBOURS.min(n.saturating_sub(1));
        if k == 0 {
            return;
        }
        let turning: Vec<usize> = self.turning().iter().map(|&p| self.s.seq[p]).collect();
        for (a, base) in self.base.iter().enumerate() {
            let wa = self.s.wp[self.pos[a]];
            let mut v: Vec<(f64, usize)> = (0..n)
                .filter(|&b| b != a)
                .map(|b| (dist(wa, self.s.wp[self.pos[b]]), b))
                .collect();
            let cmp = |x: &(f64, usize), y: &(f64, usize)| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1));
            if k < v.len() {
                v.select_nth_unstable_by(k - 1, cmp);
                v.truncate(k);
            }
            v.sort_by(cmp);
            let mut list = base.clone();
            for (_, b) in v {
                if !list.contains(&b) {
                    list.push(b);
                }
            }
            if !turning.is_empty() {
                let mut t: Vec<(f64, usize)> = turning
                    .iter()
                    .filter(|&&b| b != a)
                    .map(|&b| (dist(wa, self.s.wp[self.pos[b]]), b))
                    .collect();
                let kk = TURN_NEIGHBOURS.min(t.len());
                if kk > 0 && kk < t.len() {
                    t.select_nth_unstable_by(kk - 1, cmp);
                    t.truncate(kk);
                }
                t.sort_by(cmp);
                for (_, b) in t {
                    if !list.contains(&b) {
                        list.push(b);
                    }
                }
            }
            self.nbr[a] = list;
        }
    }

    /// The positions whose waypoints turn the tour (taking one out alone
    /// would shorten it); the others ride on a leg.
    pub(super) fn turning(&self) -> Vec<usize> {
        let tol = 1e-9 * (1.0 + self.s.length());
        (0..self.n())
            .filter(|&p| {
                let (x, y) = (self.s.pt(p as isize - 1), self.s.pt(p as isize + 1));
                via(x, self.s.wp[p], y) - dist(x, y) > tol
            })
            .collect()
    }

    fn push(&mut self, c: usize) {
        if !self.inq[c] {
            self.inq[c] = true;
            self.queue.push_back(c);
        }
    }

    pub(super) fn push_all(&mut self) {
        for k in 0..self.n() {
            let c = self.s.seq[k];
            self.push(c);
        }
    }

    /// Pushes the city at position `p` (if a city).
    fn push_at(&mut self, p: isize) {
        if p >= 0 && (p as usize) < self.n() {
            let c = self.s.seq[p as usize];
            self.push(c);
        }
    }

    fn refresh_pos(&mut self, lo: usize, hi: usize) {
        for k in lo..=hi.min(self.n().saturating_sub(1)) {
            self.pos[self.s.seq[k]] = k;
        }
    }

    /// Coordinate updates spreading from the positions `start` while the
    /// waypoints move by more than `tol`; the cities whose waypoints moved
    /// are queued.
    fn reopt(&mut self, start: &[isize]) {
        let n = self.n();
        for &p in start {
            if p >= 0 && (p as usize) < n && !self.rqueued[p as usize] {
                self.rqueued[p as usize] = true;
                self.rq.push_back(p as usize);
            }
        }
        let mut budget = REOPT_BUDGET;
        while let Some(p) = self.rq.pop_front() {
            self.rqueued[p] = false;
            if budget == 0 {
                continue;
            }
            budget -= 1;
            let (moved, lo, hi) = self.s.update(p);
            if moved > self.tol {
                for k in lo..=hi {
                    let c = self.s.seq[k];
                    self.push(c);
                }
                for q in [lo.wrapping_sub(1), hi + 1] {
                    if q < n && !self.rqueued[q] {
                        self.rqueued[q] = true;
                        self.rq.push_back(q);
                    }
                }
            }
        }
    }

    /// Reverses positions `x + 1 ..= y` (new legs `x → y`, `x+1 → y+1`).
    fn apply_two_opt(&mut self, x: isize, y: isize, over: &[(usize, P)]) {
        let (i, j) = ((x + 1) as usize, y as usize);
        self.s.seq[i..=j].reverse();
        self.s.wp[i..=j].reverse();
        self.refresh_pos(i, j);
        for &(p, q) in over {
            self.s.wp[p] = q;
        }
        for p in [x, x + 1, y, y + 1] {
            self.push_at(p);
        }
        self.reopt(&[x, x + 1, y, y + 1]);
    }

    /// The 2-opt move reversing `x + 1 ..= y` if it shortens the tour.
    fn try_two_opt(&mut self, x: isize, y: isize) -> bool {
        let n = self.n() as isize;
        if x < -1 || y >= n || y - x < 2 {
            return false;
        }
        let s = &self.s;
        let (ii, jj) = (x + 1, y);
        let fixed = dist(s.pt(x), s.pt(y))
            + s.inst.excess(s.node(x), s.node(y))
            + dist(s.pt(ii), s.pt(y + 1))
            + s.inst.excess(s.node(ii), s.node(y + 1))
            - s.leg(ii)
            - s.leg(y + 1);
        if fixed < -self.eps {
            self.apply_two_opt(x, y, &[]);
            return true;
        }
        // What re-optimising the four waypoints may gain: each one's
        // detour over its new neighbours (over the straight leg, or the
        // route through the centre less the diameter), exact for one
        // waypoint alone, doubled as a heuristic for joint moves.
        let (i, j) = (ii as usize, jj as usize);
        let slack = |a: P, p: isize, b: P| {
            let w = s.pt(p);
            let c = s.seq[p as usize];
            let lb = dist(a, b).max(via(a, s.inst.centers[c], b) - 2.0 * s.inst.radius[c]);
            via(a, w, b) - lb
        };
        let mut heur = slack(s.pt(x), jj, s.pt(jj - 1)) + slack(s.pt(ii + 1), ii, s.pt(y + 1));
        if x >= 0 {
            heur += slack(s.pt(x - 1), x, s.pt(jj));
        }
        if y + 1 < n {
            heur += slack(s.pt(ii), y + 1, s.pt(y + 2));
        }
        if fixed - 2.0 * heur >= -self.eps {
            return false;
        }
        let (d, over, k) = self.two_opt_eval(i, j);
        if d < -self.eps {
            self.apply_two_opt(x, y, &over[..k]);
            return true;
        }
        false
    }

    /// Length change of reversing `i..=j` with the waypoints at positions
    /// `i-1, i, j, j+1` re-optimised ([`TWO_OPT_SWEEPS`] sweeps), and those
    /// waypoints.
    fn two_opt_eval(&self, i: usize, j: usize) -> (f64, [(usize, P); 4], usize) {
        let s = &self.s;
        let n = s.seq.len() as isize;
        let (ii, jj) = (i as isize, j as isize);
        let map = |p: isize| -> isize {
            if p >= ii && p <= jj {
                ii + jj - p
            } else {
                p
            }
        };
        let mut over = [(usize::MAX, [0.0; 2]); 4];
        let mut k = 0usize;
        let npt = |over: &[(usize, P); 4], p: isize| -> P {
            if p >= 0 && p < n {
                if let Some(&(_, q)) = over.iter().find(|o| o.0 == p as usize) {
                    return q;
                }
            }
            s.pt(map(p))
        };
        let nnode = |p: isize| s.node(map(p));
        let reo = [ii - 1, ii, jj, jj + 1];
        for _ in 0..TWO_OPT_SWEEPS {
            for (r, &p) in reo.iter().enumerate() {
                if p < 0 || p >= n || (r == 2 && jj == ii) {
                    continue;
                }
                let (a, b) = (npt(&over, p - 1), npt(&over, p + 1));
                let cur = npt(&over, p);
                let c = nnode(p) - 1;
                let q = s.inst.city_point(c, a, b);
                if via(a, q, b) < via(a, cur, b) {
                    match over[..k].iter_mut().find(|o| o.0 == p as usize) {
                        Some(o) => o.1 = q,
                        None => {
                            over[k] = (p as usize, q);
                            k += 1;
                        }
                    }
                }
            }
        }
        let mut legs = [ii - 1, ii, ii + 1, jj, jj + 1, jj + 2];
        legs.sort_unstable();
        let mut delta = 0.0;
        let mut last = isize::MIN;
        for &l in &legs {
            if l < 0 || l > n || l == last {
                continue;
            }
            last = l;
            delta += dist(npt(&over, l - 1), npt(&over, l)) + s.inst.excess(nnode(l - 1), nnode(l))
                - s.leg(l);
        }
        (delta, over, k)
    }

    /// The best or-opt move of the segment `i .. i + len` into a gap next
    /// to a neighbour of one of its ends (or at the ends of the walk), if it
    /// shortens the tour.
    fn try_or_opt(&mut self, i: usize, len: usize) -> bool {
        let n = self.n() as isize;
        if i + len > self.n() || self.n() <= len {
            return false;
        }
        let s = &self.s;
        let eps = self.eps;
        let (ii, ll) = (i as isize, len as isize);
        let (pp, nn) = (ii - 1, ii + ll);
        let gain = s.leg(ii) + s.leg(nn)
            - dist(s.pt(pp), s.pt(nn))
            - s.inst.excess(s.node(pp), s.node(nn));
        if len == 1 && gain <= eps {
            // Inserting one visit never shortens a leg.
            return false;
        }
        let (s0, s1) = (ii, ii + ll - 1);
        let (first, last) = (s.seq[i], s.seq[i + len - 1]);
        let mut best: Option<(f64, isize, bool, P)> = None;
        let ends: &[usize] = if len == 1 { &[first] } else { &[first, last] };
        let mut gaps: Vec<isize> = vec![-1, n - 1];
        for &e in ends {
            for &d in &self.nbr[e] {
                let q = self.pos[d] as isize;
                gaps.push(q - 1);
                gaps.push(q);
            }
        }
        for g in gaps {
            if g >= pp && g <= s1 {
                continue;
            }
            let (u, v) = (g, g + 1);
            let (wu, wv) = (s.pt(u), s.pt(v));
            let (nu, nv) = (s.node(u), s.node(v));
            let base = dist(wu, wv) + s.inst.excess(nu, nv);
            if len == 1 {
                let c = first;
                let lb = via(wu, s.inst.centers[c], wv) - 2.0 * s.inst.radius[c];
                let ex = s.inst.excess(nu, c + 1) + s.inst.excess(c + 1, nv);
                if lb + ex - base >= gain - eps {
                    continue;
                }
                if best.as_ref().is_some_and(|b| lb + ex - base - gain >= b.0) {
                    continue;
                }
                let q = s.inst.city_point(c, wu, wv);
                let d = via(wu, q, wv) + ex - base - gain;
                if d < -eps && best.as_ref().is_none_or(|b| d < b.0) {
                    best = Some((d, g, false, q));
                }
            } else {
                for rev in [false, true] {
                    let (a, b) = if rev { (s1, s0) } else { (s0, s1) };
                    let d = dist(wu, s.pt(a))
                        + s.inst.excess(nu, s.node(a))
                        + dist(s.pt(b), wv)
                        + s.inst.excess(s.node(b), nv)
                        - base
                        - gain;
                    if d < -eps && best.as_ref().is_none_or(|b| d < b.0) {
                        best = Some((d, g, rev, [0.0; 2]));
                    }
                }
            }
        }
        let Some((_, g, rev, q)) = best else {
            return false;
        };
        let pred = (i > 0).then(|| self.s.seq[i - 1]);
        let succ = (i + len < self.n()).then(|| self.s.seq[i + len]);
        let (lo, hi, at) = if g < ii {
            // Elements g+1 .. i+len-1 rotate right by len.
            let lo = (g + 1) as usize;
            let hi = i + len - 1;
            self.s.seq[lo..=hi].rotate_right(len);
            self.s.wp[lo..=hi].rotate_right(len);
            (lo, hi, lo)
        } else {
            let hi = g as usize;
            self.s.seq[i..=hi].rotate_left(len);
            self.s.wp[i..=hi].rotate_left(len);
            (i, hi, hi + 1 - len)
        };
        if rev {
            self.s.seq[at..at + len].reverse();
            self.s.wp[at..at + len].reverse();
        }
        if len == 1 {
            self.s.wp[at] = q;
        }
        self.refresh_pos(lo, hi);
        let a = at as isize;
        let mut around: Vec<isize> = (a - 1..=a + ll).collect();
        for c in [pred, succ].into_iter().flatten() {
            around.push(self.pos[c] as isize);
        }
        for &p in &around {
            self.push_at(p);
        }
        self.reopt(&around);
        true
    }

    /// Looks for an improving move around city `a`; applies the first.
    fn improve_city(&mut self, a: usize) -> bool {
        let n = self.n();
        if n < 2 {
            return false;
        }
        let p = self.pos[a] as isize;
        let ni = n as isize;
        for k in 0..self.nbr[a].len() {
            let b = self.nbr[a][k];
            let q = self.pos[b] as isize;
            let (lo, hi) = if p < q { (p, q) } else { (q, p) };
            if hi - lo < 2 {
                continue;
            }
            if self.try_two_opt(lo, hi) || self.try_two_opt(lo - 1, hi - 1) {
                return true;
            }
        }
        if self.try_two_opt(-1, p) || self.try_two_opt(p - 1, ni - 1) {
            return true;
        }
        for len in 1..=3usize {
            let ll = len as isize;
            let starts: &[isize] = if len == 1 { &[p] } else { &[p, p + 1 - ll] };
            for &st in starts {
                if st >= 0 && st + ll <= ni && self.try_or_opt(st as usize, len) {
                    return true;
                }
            }
        }
        false
    }

    /// Moves from the queued cities until none improves (or the deadline).
    pub(super) fn local_search(&mut self, deadline: Instant) {
        let mut count = 0usize;
        while let Some(a) = self.queue.pop_front() {
            self.inq[a] = false;
            count += 1;
            if count.is_multiple_of(32) && Instant::now() > deadline {
                while let Some(c) = self.queue.pop_front() {
                    self.inq[c] = false;
                }
                return;
            }
            self.improve_city(a);
        }
    }

    /// A double bridge `A B C D → A C B D` with short `B`, `C` at a random
    /// place (a segment reversal for short tours); the cities at the new
    /// legs are queued.
    pub(super) fn kick(&mut self, rng: &mut Rng) {
        let n = self.n();
        if n < 3 {
            return;
        }
        if n < 8 {
            let i = rng.below(n - 1);
            let j = i + 1 + rng.below(n - 1 - i);
            self.apply_two_opt(i as isize - 1, j as isize, &[]);
            return;
        }
        // Half the kicks cut right after turning points (segments of 1 to
        // `TURN_KICK` turns), half at random positions.
        let turning = if rng.below(2) == 0 {
            self.turning()
        } else {
            Vec::new()
        };
        let cuts = (turning.len() >= 4)
            .then(|| {
                let t = turning.len();
                let a = rng.below(t);
                let b = (a + 1 + rng.below(TURN_KICK)).min(t - 1);
                let c = (b + 1 + rng.below(TURN_KICK)).min(t - 1);
                [turning[a] + 1, turning[b] + 1, turning[c] + 1]
            })
            .filter(|c| c[0] < c[1] && c[1] < c[2]);
        let (c0, l1, l2, c2) = match cuts {
            Some([x, y, z]) => (x, y - x, z - y, z),
            None => {
                let lmax = (n / 3).clamp(1, KICK_SEGMENT);
                let l1 = 1 + rng.below(lmax);
                let l2 = 1 + rng.below(lmax);
                let c0 = rng.below(n - l1 - l2 + 1);
                (c0, l1, l2, c0 + l1 + l2)
            }
        };
        self.s.seq[c0..c2].rotate_left(l1);
        self.s.wp[c0..c2].rotate_left(l1);
        self.refresh_pos(c0, c2 - 1);
        let (a, m, b) = (c0 as isize, (c0 + l2) as isize, c2 as isize);
        let around = [a - 1, a, m - 1, m, b - 1, b];
        for &p in &around {
            self.push_at(p);
        }
        self.reopt(&around);
    }

    /// `rounds` kicks, each followed by the local search from the queued
    /// cities; accepted as described at [`search`], the best tour kept.
    pub(super) fn ils(&mut self, rounds: usize, seed: u64, deadline: Instant) {
        if self.n() < 3 {
            return;
        }
        let mut rng = Rng(seed);
        let every = REBUILD_EVERY;
        self.rebuild_neighbours();
        let mut cur_len = self.s.length();
        let mut seq = self.s.seq.clone();
        let mut wp = self.s.wp.clone();
        let mut best_len = cur_len;
        let mut best_seq = seq.clone();
        let mut best_wp = wp.clone();
        let mut since = 0usize;
        let worse = if self.n() >= LARGE_SEARCH {
            WORSE_ACCEPT
        } else {
            0.0
        };
        for it in 0..rounds {
            if Instant::now() > deadline {
                break;
            }
            if it % every == every - 1 {
                self.rebuild_neighbours();
            }
            self.kick(&mut rng);
            self.local_search(deadline);
            let l = self.s.length();
            if l < best_len - self.eps {
                best_len = l;
                best_seq.copy_from_slice(&self.s.seq);
                best_wp.copy_from_slice(&self.s.wp);
                since = 0;
            } else {
                since += 1;
            }
            if since >= STALE_KICKS {
                since = 0;
                cur_len = best_len;
                seq.copy_from_slice(&best_seq);
                wp.copy_from_slice(&best_wp);
                self.s.seq.copy_from_slice(&seq);
                self.s.wp.copy_from_slice(&wp);
                let n = self.n();
                self.refresh_pos(0, n - 1);
            } else if l < cur_len - self.eps
                || (worse > 0.0 && l < cur_len * (1.0 + worse * rng.below(1000) as f64 / 1000.0))
            {
                cur_len = l;
                seq.copy_from_slice(&self.s.seq);
                wp.copy_from_slice(&self.s.wp);
            } else {
                self.s.seq.copy_from_slice(&seq);
                self.s.wp.copy_from_slice(&wp);
                let n = self.n();
                self.refresh_pos(0, n - 1);
            }
        }
        if best_len < self.s.length() {
            self.s.seq.copy_from_slice(&best_seq);
            self.s.wp.copy_from_slice(&best_wp);
            let n = self.n();
            self.refresh_pos(0, n - 1);
        }
    }
}
