//! Order moves re-solved in a window (docs/SOLVING.md "Order moves in a
//! window"): a neighbouring order that differs from the incumbent's only
//! in positions `i..=j` is solved as the piece of route between the
//! incumbent's state where it leaves visit `i - 1` and its state where it
//! reaches visit `j + 1`, in least time, visiting the window's members with
//! their dwells; a shorter piece is spliced into the incumbent (the phases
//! after it shifted in time) and the whole route verified exactly. A
//! window of a few visits is a small NLP: 40 cities, a full re-solve 2–5 s,
//! a window of 4 visits a tenth of a second.
//!
//! Only for problems where a piece of route can be moved in time: the
//! objective `tf - t0`, no integrals or statics, dynamics, path functions
//! and sets that do not depend on time, no time windows, every functional
//! a `T` or `W` of a city member with a lower bound of its own row, and
//! the other endpoint rows on `x(t0)` / `x(tf)` only.

use std::sync::Arc;

use super::guess::{dense_jac, infer_hints};
use super::sequenced::{solve_sequenced, Sequenced, SequencedOptions};
use super::StrategyError;
use crate::model::{EvalError, Pattern};
use crate::tgraph::{
    reads_time, Bound, Endpoint, FunctionalKind, Hints, PointFn, Problem, SetRole,
};
use crate::verify::{verify, SolutionTrajectory};

/// Most visits a move may change to be re-solved in a window.
pub const WINDOW_MAX: usize = 8;

/// Fewest verification grid cells of a window.
const WINDOW_GRID_MIN: usize = 400;

/// Unchanged visits a window holds on either side of the changed ones.
pub const WINDOW_PAD: usize = 1;

/// Per functional: its lower bound; `None` when the problem's pieces of
/// route cannot be re-solved alone (module docs).
pub fn eligible(problem: &Problem) -> Option<Vec<f64>> {
    if !problem.integrals.is_empty() || !problem.statics.is_empty() {
        return None;
    }
    let nx = problem.nx();
    let nf = problem.functionals.len();
    if nf == 0 {
        return None;
    }
    // Nothing may depend on time.
    if reads_time(&*problem.dynamics.kernel)
        || problem.path.iter().any(|p| reads_time(&*p.g.kernel))
        || problem.sets.iter().any(|f| reads_time(&*f.phi))
        || problem
            .sets
            .iter()
            .any(|f| f.members.iter().any(|m| m.window.is_some()))
    {
        return None;
    }
    let hints = infer_hints(problem).ok()?;
    let ep = &problem.endpoint;
    let ne = problem.ne();
    let je = dense_jac(&ep.f, &vec![0.0; ne]).ok()?;
    // The objective: tf - t0.
    let obj = &je[0];
    if obj[0] != -1.0 || obj[1 + nx] != 1.0 {
        return None;
    }
    if (0..ne).any(|c| c != 0 && c != 1 + nx && obj[c] != 0.0) {
        return None;
    }
    let head = 2 + 2 * nx;
    let mut own_row = vec![false; nf];
    for r in 0..ep.lo.len() {
        let nz: Vec<usize> = (0..ne).filter(|&c| je[r + 1][c] != 0.0).collect();
        let on_states = nz
            .iter()
            .all(|&c| (1..=nx).contains(&c) || (2 + nx..head).contains(&c));
        if on_states {
            continue;
        }
        match nz[..] {
            [c] if c >= head && c < head + nf && ep.hi[r] == f64::INFINITY => {
                own_row[c - head] = true;
            }
            _ => return None,
        }
    }
    let mut bounds = Vec::with_capacity(nf);
    for (k, f) in problem.functionals.iter().enumerate() {
        let kind_ok = matches!(f.kind, FunctionalKind::TimeOnTask | FunctionalKind::Walk);
        let city = problem.sets.get(f.family).map(|s| s.role) == Some(SetRole::City);
        match hints.lower_bounds.get(k).copied().flatten() {
            Some(lo) if kind_ok && city && own_row[k] => bounds.push(lo),
            _ => return None,
        }
    }
    Some(bounds)
}

/// The endpoint of a window: `J = tf - t0`; `x(t0) = a`, `x(tf) = b`
/// (params `[a, b]`); each window functional bounded below on its own row.
struct WindowEnd {
    nx: usize,
    nf: usize,
}

impl PointFn for WindowEnd {
    fn nin(&self) -> usize {
        2 + 2 * self.nx + self.nf
    }
    fn nparam(&self) -> usize {
        2 * self.nx
    }
    fn nout(&self) -> usize {
        1 + 2 * self.nx + self.nf
    }
    fn eval(&self, e: &[f64], p: &[f64], o: &mut [f64]) -> Result<(), EvalError> {
        let nx = self.nx;
        o[0] = e[1 + nx] - e[0];
        for i in 0..nx {
            o[1 + i] = e[1 + i] - p[i];
            o[1 + nx + i] = e[2 + nx + i] - p[nx + i];
        }
        for k in 0..self.nf {
            o[1 + 2 * nx + k] = e[2 + 2 * nx + k];
        }
        Ok(())
    }
    fn jac_pattern(&self) -> Pattern {
        let nx = self.nx;
        let mut p = Pattern::new(self.nout(), self.nin());
        p.push(0, 0);
        p.push(0, 1 + nx);
        for i in 0..nx {
            p.push(1 + i, 1 + i);
            p.push(1 + nx + i, 2 + nx + i);
        }
        for k in 0..self.nf {
            p.push(1 + 2 * nx + k, 2 + 2 * nx + k);
        }
        p
    }
    fn jac(&self, _: &[f64], _: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        vals.fill(1.0);
        vals[0] = -1.0;
        Ok(())
    }
    fn hess_pattern(&self) -> Pattern {
        Pattern::new(self.nin(), self.nin())
    }
    fn hess(&self, _: &[f64], _: &[f64], _: &[f64], _: &mut [f64]) -> Result<(), EvalError> {
        Ok(())
    }
}

/// The piece of `problem` between states `a` (at time `ta`) and `b`,
/// visiting `members` (with `bounds`, per functional of the problem).
fn window_problem(
    problem: &Problem,
    bounds: &[f64],
    members: &[(usize, usize)],
    (ta, a): (f64, &[f64]),
    b: &[f64],
) -> (Problem, Vec<(usize, usize)>) {
    let nx = problem.nx();
    let keep: Vec<usize> = (0..problem.functionals.len())
        .filter(|&k| {
            let f = &problem.functionals[k];
            members.contains(&(f.family, f.member))
        })
        .collect();
    let mut w = problem.clone();
    // Only the window's city members (the order search and the guess
    // build their leg costs over every city: 2.7 s of each window of a
    // 40-city route among 28 zones), renumbered.
    let mut renumber = std::collections::BTreeMap::new();
    for (fi, fam) in w.sets.iter_mut().enumerate() {
        if fam.role != SetRole::City {
            continue;
        }
        let all = std::mem::take(&mut fam.members);
        for (mi, m) in all.into_iter().enumerate() {
            if members.contains(&(fi, mi)) {
                renumber.insert((fi, mi), (fi, fam.members.len()));
                fam.members.push(m);
            }
        }
    }
    w.functionals = keep
        .iter()
        .map(|&k| {
            let mut f = problem.functionals[k].clone();
            (f.family, f.member) = renumber[&(f.family, f.member)];
            f
        })
        .collect();
    let nf = keep.len();
    let mut lo = vec![0.0; 2 * nx];
    let mut hi = vec![0.0; 2 * nx];
    let mut names: Vec<String> = (0..nx)
        .map(|i| format!("{}(t0) = window start", problem.states[i].name))
        .chain((0..nx).map(|i| format!("{}(tf) = window end", problem.states[i].name)))
        .collect();
    for &k in &keep {
        lo.push(bounds[k]);
        hi.push(f64::INFINITY);
        names.push(format!("{} >= {}", problem.functionals[k].name, bounds[k]));
    }
    w.endpoint = Endpoint {
        f: Bound {
            kernel: Arc::new(WindowEnd { nx, nf }),
            params: a.iter().chain(b).copied().collect(),
        },
        lo,
        hi,
        names,
    };
    let span = problem.tf.1 - problem.t0.0;
    w.t0 = (ta, ta);
    w.tf = (ta, ta + if span.is_finite() { span } else { 1e6 });
    // What the vehicle is stays; what the endpoint said is read again.
    let h = &problem.hints;
    w.hints = Hints {
        position: h.position,
        velocity: h.velocity,
        position_rate: h.position_rate,
        heading: h.heading,
        max_speed: h.max_speed,
        acceleration: h.acceleration,
        max_accel: h.max_accel,
        ..Hints::default()
    };
    let order = members.iter().map(|m| renumber[m]).collect();
    (w, order)
}

/// The positions of `order` a window re-solve takes in place of `base`'s:
/// those it changes (at most [`WINDOW_MAX`]) and [`WINDOW_PAD`] more either
/// side (the route's speed where a window starts and ends is the
/// incumbent's; a visit of slack lets it adapt).
pub fn piece(base: &[(usize, usize)], order: &[(usize, usize)]) -> Option<(usize, usize)> {
    let (i, j) = span(base, order)?;
    (j - i < WINDOW_MAX).then(|| {
        (
            i.saturating_sub(WINDOW_PAD),
            (j + WINDOW_PAD).min(order.len() - 1),
        )
    })
}

/// The first and last positions where `order` differs from `base` (same
/// length), if any.
pub fn span(base: &[(usize, usize)], order: &[(usize, usize)]) -> Option<(usize, usize)> {
    if base.len() != order.len() {
        return None;
    }
    let i = (0..base.len()).find(|&k| base[k] != order[k])?;
    let j = (0..base.len()).rev().find(|&k| base[k] != order[k])?;
    Some((i, j))
}

/// What identifies a window re-solve: its visits, in order, and the bits
/// of the states and times it runs between.
pub type Key = (Vec<(usize, usize)>, Vec<u64>);

/// The [`Key`] of re-solving `order[i..=j]` in `best`'s route.
pub fn key(best: &Sequenced, order: &[(usize, usize)], (i, j): (usize, usize)) -> Key {
    let phases = &best.outcome.solution.phases;
    let mut bits = Vec::new();
    if let (Some(a), Some(b)) = (phases.get(2 * i), phases.get(2 * j + 2)) {
        bits.push(a.t0.to_bits());
        bits.push(b.tf.to_bits());
        bits.extend(a.x.first().into_iter().flatten().map(|v| v.to_bits()));
        bits.extend(b.x.last().into_iter().flatten().map(|v| v.to_bits()));
    }
    (order.get(i..=j).unwrap_or_default().to_vec(), bits)
}

/// A window move's result: the spliced, verified answer (when better and
/// verified) and the NLP iterations spent.
pub struct WindowMove {
    pub better: Option<Sequenced>,
    /// Whether the window's own answer verified.
    pub verified: bool,
    pub iterations: usize,
}

/// Re-solves `order` (differing from `best.order` in `i..=j`) in a window
/// and splices it into `best` when shorter; `None` when `best` does not
/// have the phases of its order.
pub fn solve_window(
    problem: &Problem,
    bounds: &[f64],
    opts: &SequencedOptions,
    best: &Sequenced,
    order: &[(usize, usize)],
    (i, j): (usize, usize),
    log: bool,
) -> Result<Option<WindowMove>, StrategyError> {
    let sol = &best.outcome.solution;
    let k = best.order.len();
    if sol.phases.len() != 2 * k + 1 || order.len() != k || j >= k || i > j {
        return Ok(None);
    }
    let first = &sol.phases[2 * i];
    let last = &sol.phases[2 * j + 2];
    let (Some(a), Some(b)) = (first.x.first(), last.x.last()) else {
        return Ok(None);
    };
    let (ta, tb) = (first.t0, last.tf);
    let members = &order[i..=j];
    let t_start = std::time::Instant::now();
    let (w, renumbered) = window_problem(problem, bounds, members, (ta, a), b);
    let mut o = opts.clone();
    o.order = Some(renumbered);
    // The window's own check at the whole route's resolution in time (the
    // spliced route is verified on the full grid).
    let route = sol.phases.last().map_or(0.0, |p| p.tf) - sol.phases.first().map_or(0.0, |p| p.t0);
    if route > 0.0 {
        let share = ((tb - ta) / route).clamp(0.0, 1.0);
        o.verify.grid = ((opts.verify.grid as f64 * share).ceil() as usize).max(WINDOW_GRID_MIN);
    }
    let r = solve_sequenced(&w, &o)?;
    let iterations = r.outcome.stages.iter().map(|s| s.iterations).sum();
    let verified = r.outcome.report.verified;
    let done = |better| {
        Ok(Some(WindowMove {
            better,
            verified,
            iterations,
        }))
    };
    let ws = &r.outcome.solution;
    if log {
        eprintln!(
            "order move window {i}..={j}: {:?}, verified {}, {} phases, reaches visit {} at {:.6} instead of {:.6} ({} iterations); fails {:?}; {}",
            ws.status,
            r.outcome.report.verified,
            ws.phases.len(),
            j + 1,
            ws.phases.last().map_or(f64::NAN, |p| p.tf),
            tb,
            iterations,
            r.outcome.report.failures().map(|c| (&c.name, c.value)).take(3).collect::<Vec<_>>(),
            r.outcome.timings.line(t_start.elapsed())
        );
    }
    if !r.outcome.report.verified
        || !super::converged(ws.status)
        || ws.phases.len() != 2 * members.len() + 1
    {
        return done(None);
    }
    let new_tb = ws.phases.last().map_or(f64::INFINITY, |p| p.tf);
    let shift = new_tb - tb;
    if shift >= -super::moves::IMPROVEMENT * sol.objective.abs().max(1.0) {
        return done(None);
    }
    let mut spliced = sol.clone();
    let mut phases = sol.phases[..2 * i].to_vec();
    phases.extend(ws.phases.iter().cloned());
    for ph in &sol.phases[2 * j + 3..] {
        let mut ph = ph.clone();
        ph.t0 += shift;
        ph.tf += shift;
        for t in &mut ph.t {
            *t += shift;
        }
        phases.push(ph);
    }
    spliced.phases = phases;
    spliced.objective = sol.objective + shift;
    let report = verify(
        problem,
        &SolutionTrajectory { solution: &spliced },
        &opts.verify,
    )?;
    if !report.verified {
        return done(None);
    }
    let mut outcome = best.outcome.clone();
    outcome.stages.extend(r.outcome.stages);
    outcome.solution = spliced;
    outcome.report = report;
    done(Some(Sequenced {
        outcome,
        order: order.to_vec(),
        alternatives: Vec::new(),
    }))
}
