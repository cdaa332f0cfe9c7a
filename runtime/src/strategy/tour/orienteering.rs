//! Orienteering: which cities to visit within a length budget, and in
//! which order (score first, then length), on the tour search's instance.

use super::*;

/// An orienteering tour: a subset of the cities and an order, maximising
/// the total `scores` of the visited cities with [`Tour::length`] at most
/// `budget`; `required` cities are always visited (a tour longer than the
/// budget is returned when the required ones alone do not fit). A visit
/// to city `c` also uses `service[c]` of the budget (a dwell at the speed
/// bound; missing entries are 0).
///
/// * Starts: greedy insertion by `score^α` per added length for a few `α`,
///   and greedy fills with each of the best cities by score per detour
///   forced in first (every city when the tours are short).
/// * Improvement ([`op_improve`]) to a local optimum of: greedy fill (the
///   tour re-shortened by 2-opt / or-opt when nothing fits), exchanges of a
///   visited city for an unvisited one (higher score, or the same score and
///   a shorter tour), and insertions of an unvisited city followed by
///   ejections of the visited cities with the least score per saved length
///   until the tour fits again (kept when the score rises).
/// * Iterated local search over `opts.kicks` rounds: remove a few scattered
///   visits or a run of consecutive ones (sometimes after a double-bridge
///   kick), re-shorten, refill with a perturbed ratio, improve; accept
///   better tours and, now and then, ones almost as good; return to the
///   best after a stale stretch. The best by (score, -length) is returned.
///
/// Deterministic for a given instance and seed unless `opts.time_limit`
/// cuts the search short.
pub fn orienteering(
    inst: &Instance,
    scores: &[f64],
    required: &[bool],
    service: &[f64],
    budget: f64,
    opts: &SearchOptions,
) -> Tour {
    let t0 = Instant::now();
    let deadline = t0 + opts.time_limit;
    let n = inst.len();
    let op = Op {
        score: (0..n)
            .map(|c| {
                let s = scores.get(c).copied().unwrap_or(0.0);
                if s.is_finite() {
                    s.max(0.0)
                } else {
                    0.0
                }
            })
            .collect(),
        req: (0..n)
            .map(|c| required.get(c).copied().unwrap_or(false))
            .collect(),
        service: (0..n)
            .map(|c| {
                service
                    .get(c)
                    .copied()
                    .filter(|s| s.is_finite())
                    .unwrap_or(0.0)
                    .max(0.0)
            })
            .collect(),
        budget,
    };
    let must: Vec<usize> = (0..n).filter(|&c| op.req[c]).collect();
    let base = if must.is_empty() {
        State::new(inst, Vec::new())
    } else {
        let t = search(
            inst,
            &must,
            &SearchOptions {
                kicks: opts.kicks.min(20),
                time_limit: opts.time_limit / 4,
                seed: opts.seed,
            },
        );
        State {
            inst,
            seq: t.order,
            wp: t.waypoints,
        }
    };
    // Starts: greedy fills with a few score exponents, and fills from each
    // of the 16 cities with the best score per detour forced in first (all
    // of them when the tours are short).
    let mut starts: Vec<State> = Vec::new();
    for alpha in [1.0, 0.5, 2.0] {
        let mut s = base.clone();
        op_fill(&mut s, &op, alpha, None, deadline);
        starts.push(s);
    }
    let mut firsts: Vec<(f64, usize)> = (0..n)
        .filter(|&c| !op.req[c] && op.score[c] > 0.0)
        .filter_map(|c| {
            let (add, _, _) = base.best_insertion(c);
            let add = add + op.service[c];
            (op.used(&base) + add <= budget).then(|| (op.score[c] / add.max(1e-9), c))
        })
        .collect();
    firsts.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let small = starts.iter().map(|s| s.seq.len()).max().unwrap_or(0) <= 12;
    let k = if small { firsts.len() } else { 16 };
    for &(_, c) in firsts.iter().take(k) {
        if Instant::now() > deadline {
            break;
        }
        let mut s = base.clone();
        let (_, g, q) = s.best_insertion(c);
        s.insert(c, g, q);
        op_fill(&mut s, &op, 1.0, None, deadline);
        starts.push(s);
    }
    // Chains: the best few distinct starts, improved, each searched for a
    // share of half the rounds and time; the best chain gets the rest.
    starts.sort_by(|a, b| {
        if op.better(a, b) {
            std::cmp::Ordering::Less
        } else if op.better(b, a) {
            std::cmp::Ordering::Greater
        } else {
            std::cmp::Ordering::Equal
        }
    });
    let mut seen: Vec<Vec<usize>> = Vec::new();
    let mut chains: Vec<State> = Vec::new();
    for s in starts {
        let mut key = s.seq.clone();
        key.sort_unstable();
        if !seen.contains(&key) {
            seen.push(key);
            chains.push(s);
        }
        if chains.len() == CHAINS {
            break;
        }
    }
    if chains.is_empty() {
        chains.push(base);
    }
    let mut rng = Rng(opts.seed);
    let k = chains.len();
    let first = opts.kicks / 2 / k;
    let now = Instant::now();
    let half = deadline.saturating_duration_since(now) / 2;
    let mut best: Option<State> = None;
    for (i, mut c) in chains.into_iter().enumerate() {
        let until = (now + half * (i as u32 + 1) / k as u32).min(deadline);
        op_improve(&mut c, &op, until);
        let b = op_ils(c, &op, first, &mut rng, until);
        if best.as_ref().is_none_or(|x| op.better(&b, x)) {
            best = Some(b);
        }
    }
    // (There is always a chain: `base` when there were no starts.)
    let Some(best) = best else {
        return State::new(inst, Vec::new()).tour();
    };
    let mut best = op_ils(best, &op, opts.kicks - first * k, &mut rng, deadline);
    best.reopt_full();
    best.tour()
}

/// Number of distinct starts the orienteering search runs chains from.
const CHAINS: usize = 8;

/// Unvisited cities tried by [`op_eject`] (the best by score per
/// insertion length).
const EJECT_TRIES: usize = 10;

/// The iterated local search of [`orienteering`] from `cur` for `rounds`
/// rounds (or until `deadline`): the best tour found.
fn op_ils<'a>(
    cur: State<'a>,
    op: &Op,
    rounds: usize,
    rng: &mut Rng,
    deadline: Instant,
) -> State<'a> {
    let n = cur.inst.len();
    let mut cur = cur;
    let mut best = cur.clone();
    let mut stale = 0;
    for it in 0..rounds {
        if Instant::now() > deadline {
            break;
        }
        let optional = cur.seq.iter().filter(|&&c| !op.req[c]).count();
        if optional == 0 && it > 0 && op.used(&cur) <= op.budget {
            // Nothing to drop: only the fill could change the tour, and it
            // has run.
            let unvisited = (0..n).any(|c| op.score[c] > 0.0 && !cur.seq.contains(&c));
            if !unvisited {
                break;
            }
        }
        let mut cand = cur.clone();
        let removed = op_perturb(&mut cand, op, rng);
        cand.local_search(deadline);
        let alpha = [1.0, 0.5, 1.5, 2.0][rng.below(4)];
        // The dropped cities wait: the refill looks elsewhere first.
        op_fill_with(
            &mut cand,
            op,
            alpha,
            Some(&mut *rng),
            false,
            &removed,
            deadline,
        );
        op_improve(&mut cand, op, deadline);
        stale += 1;
        if op.used(&cand) <= op.budget {
            let (sc, su) = (op.total(&cand), op.total(&cur));
            if op.better(&cand, &cur) || (sc >= su * 0.97 && rng.below(6) == 0) {
                cur = cand;
                if op.better(&cur, &best) {
                    best = cur.clone();
                    stale = 0;
                }
            }
        }
        if stale >= 25 {
            cur = best.clone();
            stale = 0;
        }
    }
    best
}

/// Scores (finite, non-negative), required flags and the length budget of
/// an orienteering search.
struct Op {
    score: Vec<f64>,
    req: Vec<bool>,
    /// Budget used by a visit besides its legs (its dwell).
    service: Vec<f64>,
    budget: f64,
}

impl Op {
    fn total(&self, s: &State) -> f64 {
        s.seq.iter().map(|&c| self.score[c]).sum()
    }

    /// Budget used by `s`: its length and its visits' service.
    fn used(&self, s: &State) -> f64 {
        s.length() + s.seq.iter().map(|&c| self.service[c]).sum::<f64>()
    }

    /// `a` before `b` by (score, -length).
    fn better(&self, a: &State, b: &State) -> bool {
        let (sa, sb) = (self.total(a), self.total(b));
        let tol = 1e-9 * (1.0 + sa.abs().max(sb.abs()));
        sa > sb + tol || ((sa - sb).abs() <= tol && a.length() < b.length() - 1e-9)
    }

    fn unvisited(&self, s: &State) -> Vec<usize> {
        let mut inside = vec![false; s.inst.len()];
        for &c in &s.seq {
            inside[c] = true;
        }
        (0..s.inst.len())
            .filter(|&c| !inside[c] && self.score[c] > 0.0)
            .collect()
    }
}

/// Length saved by removing the visit at `p` with the neighbouring
/// waypoints kept (a lower bound of what re-optimising them saves).
fn removal_saving(s: &State, p: usize) -> f64 {
    let pp = p as isize;
    s.leg(pp) + s.leg(pp + 1)
        - dist(s.pt(pp - 1), s.pt(pp + 1))
        - s.inst.excess(s.node(pp - 1), s.node(pp + 1))
}

/// Greedy insertion by `score^alpha` per added length while the budget
/// allows; the ratios are multiplied by a random factor in `[1, 1.5)` when
/// `noise` is given. When nothing fits the tour is re-shortened (2-opt /
/// or-opt) and the fill tried again, unless `quick`.
fn op_fill_with(
    s: &mut State,
    op: &Op,
    alpha: f64,
    mut noise: Option<&mut Rng>,
    quick: bool,
    skip: &[usize],
    deadline: Instant,
) {
    loop {
        if Instant::now() > deadline {
            return;
        }
        let len = op.used(s);
        let mut best: Option<(f64, usize, isize, P)> = None;
        for c in op.unvisited(s) {
            if skip.contains(&c) {
                continue;
            }
            let (add, g, q) = s.best_insertion(c);
            let add = add + op.service[c];
            if len + add > op.budget {
                continue;
            }
            let mut ratio = op.score[c].powf(alpha) / add.max(1e-9);
            if let Some(r) = noise.as_deref_mut() {
                ratio *= 1.0 + 0.5 * (r.next() >> 11) as f64 / (1u64 << 53) as f64;
            }
            if best.as_ref().is_none_or(|b| ratio > b.0) {
                best = Some((ratio, c, g, q));
            }
        }
        let Some((_, c, g, q)) = best else {
            if quick {
                return;
            }
            let before = s.length();
            s.local_search(deadline);
            if s.length() < before - s.eps() {
                continue;
            }
            return;
        };
        s.insert(c, g, q);
        // The cheapest-gap insertion with its neighbours re-optimised can
        // still leave the tour over the budget by rounding; undo then.
        if op.used(s) > op.budget {
            if let Some(p) = s.seq.iter().position(|&x| x == c) {
                s.remove(p);
            }
            return;
        }
    }
}

/// [`op_fill_with`], re-shortening when nothing fits.
fn op_fill(s: &mut State, op: &Op, alpha: f64, noise: Option<&mut Rng>, deadline: Instant) {
    op_fill_with(s, op, alpha, noise, false, &[], deadline);
}

/// The best exchange of one visited optional city for one unvisited city
/// within the budget: a higher total score, or the same score and a tour
/// shorter by more than `1e-7` of its length. Applied if found.
fn op_exchange(s: &mut State, op: &Op, deadline: Instant) -> bool {
    let unvisited = op.unvisited(s);
    let len0 = s.length();
    let served = op.used(s) - len0;
    let shorter = 1e-7 * (1.0 + len0);
    // (score gain, new length, removed position, city, gap, waypoint)
    let mut best: Option<(f64, f64, usize, usize, isize, P)> = None;
    // Cheapest insertions into `s` once; with the saving of a removal they
    // bound the exchanges, of which only the promising ones are evaluated
    // (the re-optimised neighbours move by at most a few radii).
    let ins: Vec<f64> = unvisited.iter().map(|&u| s.best_insertion(u).0).collect();
    let tol = 8.0 * s.inst.radius.iter().cloned().fold(0.0, f64::max) + 1e-9;
    for p in 0..s.seq.len() {
        if Instant::now() > deadline {
            break;
        }
        let c = s.seq[p];
        if op.req[c] {
            continue;
        }
        let pp = p as isize;
        let (a, b) = (s.pt(pp - 1), s.pt(pp + 1));
        let (na, nb) = (s.node(pp - 1), s.node(pp + 1));
        let merged = dist(a, b) + s.inst.excess(na, nb);
        let after = len0 - removal_saving(s, p);
        let mut r: Option<State> = None;
        for (k, &u) in unvisited.iter().enumerate() {
            let gain = op.score[u] - op.score[c];
            if gain < -1e-9 || best.as_ref().is_some_and(|b| gain < b.0 - 1e-9) {
                continue;
            }
            let into_gap = via(a, s.inst.centers[u], b) - 2.0 * s.inst.radius[u]
                + s.inst.excess(na, u + 1)
                + s.inst.excess(u + 1, nb)
                - merged;
            let served = served + op.service[u] - op.service[c];
            let est = after + ins[k].min(into_gap) - tol;
            if est + served > op.budget || (gain <= 1e-9 && est >= len0 - shorter) {
                continue;
            }
            let r = r.get_or_insert_with(|| {
                let mut r = s.clone();
                r.remove(p);
                r
            });
            let (add, g, q) = r.best_insertion(u);
            let new = r.length() + add;
            if new + served > op.budget {
                continue;
            }
            let improves = gain > 1e-9 || new < len0 - shorter;
            if !improves {
                continue;
            }
            let ahead = best
                .as_ref()
                .is_none_or(|b| gain > b.0 + 1e-9 || ((gain - b.0).abs() <= 1e-9 && new < b.1));
            if ahead {
                best = Some((gain, new, p, u, g, q));
            }
        }
    }
    let Some((_, _, p, u, g, q)) = best else {
        return false;
    };
    let keep = s.clone();
    s.remove(p);
    s.insert(u, g, q);
    if op.used(s) > op.budget || !op.better(s, &keep) {
        *s = keep;
        return false;
    }
    true
}

/// Insertion of an unvisited city at its cheapest gap, then ejections of
/// the optional visits with the least score per saved length until the
/// tour fits, and a greedy refill: the best such tour replaces `s` when it
/// is better by (score, -length).
fn op_eject(s: &mut State, op: &Op, deadline: Instant) -> bool {
    let mut best: Option<State> = None;
    let s_score = op.total(s);
    // The unvisited cities with the best score per insertion length.
    let mut cand: Vec<(f64, usize)> = op
        .unvisited(s)
        .into_iter()
        .map(|u| {
            (
                op.score[u] / (s.best_insertion(u).0 + op.service[u]).max(1e-12),
                u,
            )
        })
        .collect();
    cand.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    cand.truncate(EJECT_TRIES);
    for (_, u) in cand {
        if Instant::now() > deadline {
            break;
        }
        let mut t = s.clone();
        let (_, g, q) = t.best_insertion(u);
        t.insert(u, g, q);
        let mut lost = 0.0;
        let mut ok = true;
        while op.used(&t) > op.budget {
            let pick = (0..t.seq.len())
                .filter(|&p| t.seq[p] != u && !op.req[t.seq[p]])
                .map(|p| {
                    let saved = removal_saving(&t, p) + op.service[t.seq[p]];
                    (op.score[t.seq[p]] / saved.max(1e-12), p)
                })
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let Some((_, p)) = pick else {
                ok = false;
                break;
            };
            lost += op.score[t.seq[p]];
            if lost > op.score[u] + 1e-9 {
                ok = false;
                break;
            }
            t.remove(p);
        }
        if !ok {
            continue;
        }
        // A quick refill first; the re-shortening (2-opt / or-opt) only
        // for the candidates that keep the score.
        op_fill_with(&mut t, op, 1.0, None, true, &[], deadline);
        if op.total(&t) < s_score - 1e-9 {
            continue;
        }
        op_fill(&mut t, op, 1.0, None, deadline);
        if op.used(&t) > op.budget || op.total(&t) < s_score - 1e-9 {
            continue;
        }
        let ahead = match &best {
            None => op.better(&t, s),
            Some(b) => op.better(&t, b),
        };
        if ahead {
            best = Some(t);
        }
    }
    match best {
        Some(b) => {
            *s = b;
            true
        }
        None => false,
    }
}

/// [`op_fill`], [`op_exchange`] and [`op_eject`] until none improves.
fn op_improve(s: &mut State, op: &Op, deadline: Instant) {
    for _ in 0..4 * s.inst.len() + 8 {
        if Instant::now() > deadline {
            return;
        }
        op_fill(s, op, 1.0, None, deadline);
        if op_exchange(s, op, deadline) {
            continue;
        }
        if !op_eject(s, op, deadline) {
            return;
        }
    }
}

/// Drops a few scattered optional visits or a run of consecutive ones,
/// sometimes after a double-bridge kick.
fn op_perturb(s: &mut State, op: &Op, rng: &mut Rng) -> Vec<usize> {
    if rng.below(4) == 0 {
        s.kick(rng);
    }
    let m = s.seq.len();
    let mut removed = Vec::new();
    if m == 0 {
        return removed;
    }
    if rng.below(2) == 0 {
        let drop = 1 + rng.below((m / 5).max(3));
        for _ in 0..drop {
            let opt: Vec<usize> = (0..s.seq.len()).filter(|&p| !op.req[s.seq[p]]).collect();
            if opt.is_empty() {
                break;
            }
            let p = opt[rng.below(opt.len())];
            removed.push(s.seq[p]);
            s.remove(p);
        }
    } else {
        let k = 1 + rng.below((m * 3 / 5).max(2));
        let mut p = rng.below(m);
        for _ in 0..k {
            if p >= s.seq.len() {
                break;
            }
            if op.req[s.seq[p]] {
                p += 1;
            } else {
                removed.push(s.seq[p]);
                s.remove(p);
            }
        }
    }
    removed
}
