//! Order moves re-solved (issue 5): after the sequenced strategy has a
//! verified route, neighbouring visiting orders — every 2-opt reversal and
//! every single-visit move (or-opt) of the order, and for orienteering
//! every removal of an optional visit and insertion of an unvisited
//! optional member — after the seed's alternative first orders
//! ([`guess::Seed::alternatives`]), are ranked by their
//! close-enough length ([`guess::order_lengths`]) and re-solved, shortest
//! first, each through [`solve_sequenced`] (its own seeded guess, repairs
//! and exact verification). A verified route with a smaller exact objective
//! replaces the incumbent and the neighbourhood is rebuilt around it. The
//! loop stops when the budget is spent, when [`MoveLimits::stale`]
//! re-solves in a row found nothing better, or when every neighbour has
//! been tried (a local optimum for these moves). The budget is seconds
//! (`--improve S`) or, by default, NLP iterations ([`MoveLimits::auto`]):
//! counted in iterations, the default answer does not depend on the
//! machine's load.
//!
//! The geometric length is only the ranking: the dynamics decide (a turn
//! the double integrator must brake for can make a longer order faster), so
//! the candidates are judged by solving them.

use std::collections::HashSet;
use std::time::{Duration, Instant};

use super::guess;
use super::sequenced::{solve_sequenced, Sequenced, SequencedOptions};
use super::window;
use super::StrategyError;
use crate::tgraph::Problem;

/// One accepted improvement: when it was found and its exact objective.
#[derive(Clone, Debug, PartialEq)]
pub struct Improvement {
    /// Seconds since [`improve_order`] started.
    pub at_s: f64,
    /// Exact objective (the problem's minimised form) of the new incumbent.
    pub objective: f64,
}

/// What [`improve_order`] did.
#[derive(Clone, Debug, Default)]
pub struct MoveLog {
    /// Neighbouring orders solved.
    pub tried: usize,
    /// Of those, how many verified.
    pub verified: usize,
    /// Seconds the search took.
    pub secs: f64,
    /// Accepted improvements, in order.
    pub improvements: Vec<Improvement>,
    /// Whether every neighbour of the final order was tried.
    pub exhausted: bool,
    /// NLP iterations the re-solves took (a window's scaled by its share
    /// of the route's phases).
    pub iterations: usize,
    /// Of the orders solved, how many as a window of the incumbent's route.
    pub windows: usize,
    /// Why the search stopped.
    pub stop: MoveStop,
}

/// Why [`improve_order`] stopped.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MoveStop {
    /// Every neighbour of the final order was tried.
    #[default]
    Exhausted,
    /// [`MoveLimits::stale`] re-solves in a row found nothing better.
    Stale,
    /// [`WINDOW_STALE_MOVES`] window re-solves in a row found nothing
    /// better.
    StaleWindows,
    /// The budget ran out.
    Budget,
    /// The iteration budget ([`MoveLimits::iterations`]) ran out.
    Iterations,
    /// The first answer is not verified (nothing to improve on) or has
    /// fewer than two visits.
    NoIncumbent,
}

impl MoveStop {
    /// Words for the log line.
    pub fn describe(self, limits: &MoveLimits) -> String {
        match self {
            MoveStop::Exhausted => "no untried neighbour left".into(),
            MoveStop::Stale => format!("{} re-solves in a row without improvement", limits.stale),
            MoveStop::StaleWindows => {
                format!("{WINDOW_STALE_MOVES} window re-solves in a row without improvement")
            }
            MoveStop::Budget => "the budget ran out".into(),
            MoveStop::Iterations => format!(
                "the budget of {} NLP iterations ran out",
                limits.iterations.unwrap_or(0)
            ),
            MoveStop::NoIncumbent => "no verified route to improve".into(),
        }
    }
}

/// Consecutive re-solves without improvement after which an explicit
/// `--improve S` search stops (its neighbours are ranked shortest first on
/// the surrogate, so the later ones rarely win).
pub const STALE_MOVES: usize = 40;

/// Consecutive window re-solves without improvement after which a search
/// stops.
pub const WINDOW_STALE_MOVES: usize = 24;

/// The relative decrease of the objective that counts as an improvement.
pub const IMPROVEMENT: f64 = 1e-7;

/// Consecutive re-solves without improvement after which the default
/// search stops.
pub const AUTO_STALE_MOVES: usize = 8;

/// The default search may spend this many times the first solve's NLP
/// iterations (at least [`AUTO_MIN_ITERATIONS`]).
pub const AUTO_ITERATION_FACTOR: usize = 2;

/// The least iteration budget of the default search.
pub const AUTO_MIN_ITERATIONS: usize = 200;

/// The default search re-solves neighbouring orders of at most this many
/// visits (above, only the seed's alternative first orders): each re-solve
/// is a cold solve of the whole order (3-30 s at 80 cities among 12-30
/// zones), so the iteration budget buys one or two at that size. (The
/// ranking is no longer the limit: [`guess::order_lengths`] is O(N) per
/// neighbour.)
pub const AUTO_MAX_VISITS: usize = 24;

/// The wall-clock cap of the default search (a safety net: the iteration
/// budget or the stale count ends it first on every measured instance).
pub const AUTO_TIME_CAP: Duration = Duration::from_secs(60);

/// When [`improve_order`] stops.
#[derive(Clone, Debug, PartialEq)]
pub struct MoveLimits {
    /// Wall-clock budget.
    pub budget: Duration,
    /// NLP iterations the re-solves may take in all; `None`: unlimited.
    pub iterations: Option<usize>,
    /// Re-solves in a row without improvement before stopping.
    pub stale: usize,
    /// Whether neighbouring orders are searched (else only the seed's
    /// other first orders are re-solved).
    pub neighbours: bool,
    /// Whether only neighbours a window re-solve can take are searched
    /// ([`window`](super::window); above [`AUTO_MAX_VISITS`] by default).
    pub local: bool,
}

impl MoveLimits {
    /// An explicit budget in seconds (`--improve S`).
    pub fn seconds(budget: Duration) -> Self {
        MoveLimits {
            budget,
            iterations: None,
            stale: STALE_MOVES,
            neighbours: true,
            local: false,
        }
    }

    /// The default search after a first solve of `first_iterations` NLP
    /// iterations of an order of `visits` visits, within `left` of the
    /// strategy's time limit: neighbours only up to [`AUTO_MAX_VISITS`].
    pub fn auto(first_iterations: usize, visits: usize, left: Duration) -> Self {
        let local = visits > AUTO_MAX_VISITS;
        MoveLimits {
            budget: AUTO_TIME_CAP.min(left),
            iterations: Some((AUTO_ITERATION_FACTOR * first_iterations).max(AUTO_MIN_ITERATIONS)),
            stale: AUTO_STALE_MOVES,
            neighbours: true,
            local,
        }
    }

    /// Words for the log line: the budget.
    pub fn describe(&self) -> String {
        match self.iterations {
            Some(n) => format!(
                "a default budget of {n} NLP iterations ({} s at most)",
                self.budget.as_secs_f64()
            ),
            None => format!("a {} s budget", self.budget.as_secs_f64()),
        }
    }
}

/// Every 2-opt reversal `order[i..=j]` and every move of one visit to
/// another position, without duplicates and without `order` itself.
pub fn neighbours<T: Clone + Eq + std::hash::Hash>(order: &[T]) -> Vec<Vec<T>> {
    neighbours_within(order, order.len())
}

/// [`neighbours`] that change at most `w` consecutive positions (the
/// reversals of at most `w` visits, the moves by fewer than `w` places).
pub fn neighbours_within<T: Clone + Eq + std::hash::Hash>(order: &[T], w: usize) -> Vec<Vec<T>> {
    let n = order.len();
    let mut seen: HashSet<Vec<T>> = HashSet::new();
    seen.insert(order.to_vec());
    let mut out = Vec::new();
    let mut push = |o: Vec<T>| {
        if seen.insert(o.clone()) {
            out.push(o);
        }
    };
    for i in 0..n {
        for j in i + 1..n.min(i + w) {
            let mut o = order.to_vec();
            o[i..=j].reverse();
            push(o);
        }
    }
    for i in 0..n {
        for j in 0..n {
            if i == j || i.abs_diff(j) >= w {
                continue;
            }
            let mut o = order.to_vec();
            let c = o.remove(i);
            o.insert(j, c);
            push(o);
        }
    }
    out
}

/// Orienteering moves on top of [`neighbours`]: every order with one
/// optional visit removed, and every order with one unvisited optional
/// member inserted at each position.
pub fn subset_neighbours<T: Clone + Eq + std::hash::Hash>(
    order: &[T],
    optional: &[T],
) -> Vec<Vec<T>> {
    let mut out = Vec::new();
    for (i, c) in order.iter().enumerate() {
        if optional.contains(c) {
            let mut o = order.to_vec();
            o.remove(i);
            out.push(o);
        }
    }
    for c in optional.iter().filter(|c| !order.contains(c)) {
        for pos in 0..=order.len() {
            let mut o = order.to_vec();
            o.insert(pos, c.clone());
            out.push(o);
        }
    }
    out
}

/// Whether `r` improves on `best` by more than rounding (1e-9 accepted
/// re-solves of the same route 1e-8 apart, each resetting the stale
/// count); logs the improvement, and prints it with `what` (the move's
/// description) when that is given.
fn accept(
    log: &mut MoveLog,
    best: &Sequenced,
    r: &Sequenced,
    start: Instant,
    what: Option<&str>,
) -> bool {
    let (new, old) = (r.outcome.report.objective, best.outcome.report.objective);
    if new >= old - IMPROVEMENT * old.abs().max(1.0) {
        return false;
    }
    let at_s = start.elapsed().as_secs_f64();
    log.improvements.push(Improvement {
        at_s,
        objective: new,
    });
    if let Some(what) = what {
        eprintln!(
            "order move {}{what}: objective {old:.9} -> {new:.9} ({at_s:.2} s)",
            log.tried
        );
    }
    true
}

/// Improves a verified `first` answer of [`solve_sequenced`] by re-solving
/// neighbouring orders within `limits`. Returns the best verified answer
/// (`first` itself when nothing better verified, or when `first` is not
/// verified: there is no incumbent to improve on) and the log.
pub fn improve_order(
    problem: &Problem,
    opts: &SequencedOptions,
    first: Sequenced,
    limits: &MoveLimits,
) -> Result<(Sequenced, MoveLog), StrategyError> {
    let budget = limits.budget;
    let start = Instant::now();
    let mut log = MoveLog::default();
    if !first.outcome.report.verified || first.order.len() < 2 {
        log.exhausted = true;
        log.stop = MoveStop::NoIncumbent;
        return Ok((first, log));
    }
    let mut stale = 0usize;
    // Whether a re-solve was already allowed past the budget (below).
    let mut overrun = false;
    let hints = guess::infer_hints(problem)?;
    let optional = guess::optional_members(problem, &hints);
    // Pieces of route re-solved alone (module `window`): neighbours that
    // change at most WINDOW_MAX consecutive visits.
    // Only where a full re-solve is out of the budget's reach: a window
    // fixes the states at its ends, and on 20 cities among 24 zones took a
    // move that full re-solves improve on (58.8030 against 58.7959).
    let windows = if limits.local {
        window::eligible(problem)
    } else {
        None
    };
    // Window re-solves without improvement in a row (they are cheap: their
    // own, larger, stale count).
    let mut stale_windows = 0usize;
    let mut solved_windows: HashSet<window::Key> = HashSet::new();
    let mut best = first;
    let mut tried: HashSet<Vec<(usize, usize)>> = HashSet::new();
    tried.insert(best.order.clone());
    // The seed's other first orders go before any neighbour.
    let mut queue: Vec<Vec<(usize, usize)>> = std::mem::take(&mut best.alternatives);
    queue.reverse();
    'outer: loop {
        // Each order with whether its ranking length beats the incumbent's
        // (such a re-solve may overrun the budget, below).
        type Ranked = Vec<(Vec<(usize, usize)>, bool)>;
        let (ranked, from_queue): (Ranked, bool) = if let Some(o) = queue.pop() {
            (vec![(o, true)], true)
        } else if limits.neighbours && (!limits.local || windows.is_some()) {
            let near = if limits.local {
                neighbours_within(&best.order, window::WINDOW_MAX)
            } else {
                neighbours(&best.order)
            };
            let subsets = if limits.local {
                Vec::new()
            } else {
                subset_neighbours(&best.order, &optional)
            };
            let mut cand: Vec<Vec<(usize, usize)>> = near
                .into_iter()
                .chain(subsets)
                .filter(|o| !tried.contains(o) && !o.is_empty())
                .collect();
            cand.push(best.order.clone());
            let Some(mut len) = guess::order_lengths(problem, &hints, &best.order, &cand) else {
                log.exhausted = true;
                log.stop = MoveStop::Exhausted;
                break;
            };
            cand.pop();
            let own = len.pop().unwrap_or(f64::INFINITY);
            let mut ranked: Vec<(f64, Vec<(usize, usize)>)> =
                len.into_iter().zip(cand.drain(..)).collect();
            ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
            let shorter = |l: f64| l < own - 1e-9 * own.abs().max(1.0);
            (
                ranked.into_iter().map(|r| (r.1, shorter(r.0))).collect(),
                false,
            )
        } else {
            log.exhausted = true;
            log.stop = MoveStop::Exhausted;
            break;
        };
        for (order, promising) in ranked {
            if tried.contains(&order) {
                continue;
            }
            let left = budget.saturating_sub(start.elapsed());
            if left < Duration::from_millis(50) {
                log.stop = MoveStop::Budget;
                break 'outer;
            }
            if stale >= limits.stale {
                log.stop = MoveStop::Stale;
                break 'outer;
            }
            if stale_windows >= WINDOW_STALE_MOVES {
                log.stop = MoveStop::StaleWindows;
                break 'outer;
            }
            if limits.iterations.is_some_and(|n| log.iterations >= n) {
                log.stop = MoveStop::Iterations;
                break 'outer;
            }
            // Each re-solve's options: the order's own time, quiet.
            let re_solve = || {
                let mut o = opts.clone();
                o.time_limit = Some(o.time_limit.map_or(left, |l| l.min(left)));
                o.solve.verbose = false;
                o
            };
            let piece = windows
                .as_ref()
                .and_then(|b| Some((b, window::piece(&best.order, &order)?)));
            if let Some((bounds, piece)) = piece {
                tried.insert(order.clone());
                // The same visits between the same two states were solved
                // before (a move elsewhere kept this piece of route).
                let key = window::key(&best, &order, piece);
                if !solved_windows.insert(key) {
                    continue;
                }
                let mut o = re_solve();
                if o.solve.algorithm == crate::Algorithm::Auto {
                    o.solve.algorithm = crate::Algorithm::InteriorPoint;
                }
                log.tried += 1;
                log.windows += 1;
                stale_windows += 1;
                let Ok(Some(m)) = window::solve_window(
                    problem,
                    bounds,
                    &o,
                    &best,
                    &order,
                    piece,
                    opts.solve.verbose,
                ) else {
                    continue;
                };
                // Work in whole-route terms: a window of m visits of K costs
                // its iterations times (2m + 1) / (2K + 1).
                let k = best.order.len();
                let m_visits = piece.1 - piece.0 + 1;
                log.iterations += (m.iterations * (2 * m_visits + 1)).div_ceil(2 * k + 1);
                log.verified += usize::from(m.verified);
                let Some(r) = m.better else { continue };
                let what = format!(" (window {}..={})", piece.0, piece.1);
                if accept(
                    &mut log,
                    &best,
                    &r,
                    start,
                    opts.solve.verbose.then_some(&what),
                ) {
                    best = r;
                    stale = 0;
                    stale_windows = 0;
                    continue 'outer;
                }
                continue;
            }
            // A local search re-solves whole orders only for the seed's
            // other first orders.
            if limits.local && !from_queue {
                continue;
            }
            stale += 1;
            tried.insert(order.clone());
            let mut o = re_solve();
            o.order = Some(order);
            // One re-solve may not spend more than the iterations left (op's
            // re-solves ran 1 080 iterations, 8.5 s, on a budget of 200
            // before this cap), except that once per search one ranked
            // shorter than the incumbent may take up to the whole budget:
            // the best-ranked neighbour of an 11-city l∞ instance, 1.7 %
            // shorter, got the 90 iterations left after the first re-solve
            // and stopped unverified. (Overrunning for every promising
            // neighbour cost a 20-city instance 8 s on a repair stage that
            // ran to its cap.)
            if let Some(n) = limits.iterations {
                let left = n.saturating_sub(log.iterations).max(1);
                let cap = if promising && !overrun && left < n {
                    overrun = true;
                    n
                } else {
                    left
                };
                o.solve.max_iter = o.solve.max_iter.min(cap);
                // Nor fall back on the SQP: a neighbour the interior point
                // cannot solve is skipped (an order that breaks a window
                // kept the SQP busy 8 s on a 20-city instance).
                if o.solve.algorithm == crate::Algorithm::Auto {
                    o.solve.algorithm = crate::Algorithm::InteriorPoint;
                }
            }
            log.tried += 1;
            let Ok(mut r) = solve_sequenced(problem, &o) else {
                continue;
            };
            log.iterations += r.outcome.stages.iter().map(|s| s.iterations).sum::<usize>();
            if !r.outcome.report.verified {
                continue;
            }
            log.verified += 1;
            let (new, old) = (r.outcome.report.objective, best.outcome.report.objective);
            // A better route cut short by the budget's iteration cap is
            // finished under the solve's own limits, and kept only if that
            // converges and verifies (a 20-city l∞ instance ended on a
            // verified, better, unconverged move: exit 5 by default).
            let capped = o.solve.max_iter < opts.solve.max_iter
                && !super::converged(r.outcome.solution.status);
            if capped && new < old - IMPROVEMENT * old.abs().max(1.0) {
                let mut full = o.clone();
                full.solve.max_iter = opts.solve.max_iter;
                full.solve.algorithm = opts.solve.algorithm;
                let left = budget
                    .saturating_sub(start.elapsed())
                    .max(Duration::from_secs(1));
                full.time_limit = Some(opts.time_limit.map_or(left, |l| l.min(left)));
                let Ok(f) = solve_sequenced(problem, &full) else {
                    continue;
                };
                log.iterations += f.outcome.stages.iter().map(|s| s.iterations).sum::<usize>();
                if !f.outcome.report.verified || !super::converged(f.outcome.solution.status) {
                    continue;
                }
                r = f;
            }
            if accept(&mut log, &best, &r, start, opts.solve.verbose.then_some("")) {
                best = r;
                stale = 0;
                stale_windows = 0;
                continue 'outer;
            }
        }
        if from_queue {
            continue;
        }
        log.exhausted = true;
        log.stop = MoveStop::Exhausted;
        break;
    }
    log.secs = start.elapsed().as_secs_f64();
    Ok((best, log))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subset_neighbours_remove_and_insert_optional_members() {
        let n = subset_neighbours(&[1, 2, 3], &[2, 5]);
        // Remove 2 (the only optional visit), insert 5 at 4 positions.
        assert_eq!(n.len(), 1 + 4);
        assert!(n.contains(&vec![1, 3]));
        assert!(n.contains(&vec![5, 1, 2, 3]));
        assert!(n.contains(&vec![1, 2, 3, 5]));
        assert!(!n.iter().any(|o| o.len() == 2 && !o.contains(&1)));
    }

    #[test]
    fn neighbours_are_the_2opt_and_single_move_orders() {
        let n = neighbours(&[1, 2, 3, 4]);
        // 6 reversals; of the 12 single moves, the 6 between adjacent
        // positions are the 3 adjacent swaps already listed as reversals,
        // the other 6 are new: 12 orders.
        assert!(n.contains(&vec![2, 1, 3, 4]));
        assert!(n.contains(&vec![4, 3, 2, 1]));
        assert!(n.contains(&vec![2, 3, 4, 1]));
        assert!(n.contains(&vec![4, 1, 2, 3]));
        assert!(!n.contains(&vec![1, 2, 3, 4]));
        let unique: HashSet<_> = n.iter().cloned().collect();
        assert_eq!(unique.len(), n.len());
        // Every neighbour is a permutation of the order.
        for o in &n {
            let mut s = o.clone();
            s.sort();
            assert_eq!(s, vec![1, 2, 3, 4]);
        }
        assert_eq!(n.len(), 12);
    }
}
