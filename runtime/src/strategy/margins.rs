//! Margins of the sequenced strategy and their repair (docs/SOLVING.md,
//! "Forbidden zones and repairs"): how far inside its bounds each row the
//! exact verifier found violated between collocation nodes is held on the
//! next solve — forbidden members, visited cities, the problem's path
//! rows, functional constraints missed by a rounding amount.

use std::collections::BTreeMap;

use crate::tgraph::Problem;
use crate::verify::Report;
use crate::Solution;

/// Margins the driver tightens when the exact verifier finds violations
/// between collocation nodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Margins {
    /// Forbidden members are held at `φ >= forbid` (normalised units).
    pub forbid: f64,
    /// Extra margin of single forbidden members `(family, member)`, on top
    /// of `forbid`: the repair of a corner cut widens the member that was
    /// cut, not every member of the problem.
    pub forbid_member: BTreeMap<(usize, usize), f64>,
    /// Visited cities are held at `φ <= -city` during their dwell.
    pub city: f64,
    /// Extra margin of single city members `(family, member)`, on top of
    /// `city`: a dwell that leaves its city between nodes tightens that
    /// member only, by the depth of the excursion.
    pub city_member: BTreeMap<(usize, usize), f64>,
    /// Endpoint rows (the problem's functional constraints, by row) held
    /// this much inside their bounds: a constraint missed by a rounding
    /// amount (a dwell 2e-6 s short at a window's edge) is not a route
    /// leaving its city, and no spatial margin closes it.
    pub endpoint: BTreeMap<usize, f64>,
    /// Inequality rows of the problem's path functions are tightened by
    /// `path · (1 + |bound|)` at each finite bound.
    pub path: f64,
}

impl Margins {
    /// The margin forbidden member `(family, member)` is held at.
    pub fn forbid_of(&self, family: usize, member: usize) -> f64 {
        self.forbid
            + self
                .forbid_member
                .get(&(family, member))
                .copied()
                .unwrap_or(0.0)
    }

    /// The margin city member `(family, member)` is held at in its dwell.
    pub fn city_of(&self, family: usize, member: usize) -> f64 {
        self.city
            + self
                .city_member
                .get(&(family, member))
                .copied()
                .unwrap_or(0.0)
    }
}

impl Default for Margins {
    fn default() -> Self {
        Margins {
            forbid: 1e-4,
            forbid_member: BTreeMap::new(),
            city: 1e-4,
            city_member: BTreeMap::new(),
            endpoint: BTreeMap::new(),
            path: 1e-6,
        }
    }
}

/// Whether [`repair`] addresses every failed check of `report` with a
/// margin: forbidden members entered between nodes (at any depth: a deep
/// cut also refines the mesh) and a functional's constraint short by a
/// dwell that left its city between nodes. Nothing else.
pub(super) fn repairable(problem: &Problem, report: &Report) -> bool {
    use crate::verify::CheckKind;
    let mut any = false;
    for c in report.failures() {
        match c.kind {
            CheckKind::Outside { .. } => {}
            CheckKind::Endpoint { row } if problem.endpoint.names.get(row).is_some() => {}
            _ => return false,
        }
        any = true;
    }
    any
}

/// The largest total margin a city member is held at in its dwell: at
/// `φ <= -0.5` an ellipse's label stays within 0.71 of its semi-axes, so the
/// set the dwell rows leave is never empty.
const CITY_MARGIN_MAX: f64 = 0.5;

/// A functional constraint missed by at most this (relative to
/// `1 + |bound|`) is a rounding miss, repaired by an endpoint margin.
const ROUNDING_MISS: f64 = 1e-5;

/// Per dwell phase whose trajectory leaves its city between nodes: the
/// member and the largest value of its set function over the phase (`> 0`,
/// outside), sampled at 8 points per collocation interval. Phase `2j + 1`
/// of the solution is the dwell in `order[j]`.
pub(super) fn dwell_excursions(
    problem: &Problem,
    order: &[(usize, usize)],
    sol: &Solution,
) -> Vec<((usize, usize), f64)> {
    use crate::verify::{SolutionTrajectory, Trajectory};
    const SUB: usize = 8;
    let traj = SolutionTrajectory { solution: sol };
    let mut v = vec![0.0; problem.nv()];
    let mut out = Vec::new();
    for (j, &(f, m)) in order.iter().enumerate() {
        let Some(ph) = sol.phases.get(2 * j + 1) else {
            continue;
        };
        let (fam, mut o) = (&problem.sets[f], [0.0]);
        let mut worst = f64::NEG_INFINITY;
        for w in ph.t.windows(2) {
            // Interior points only: the nodes are held by the dwell rows
            // (and the phase's last node is the next phase's first).
            for i in 1..SUB {
                traj.point(w[0] + (w[1] - w[0]) * i as f64 / SUB as f64, &mut v);
                if fam.phi.eval(&v, &fam.members[m].params, &mut o).is_ok() && o[0].is_finite() {
                    worst = worst.max(o[0]);
                }
            }
        }
        if worst > 0.0 {
            out.push(((f, m), worst));
        }
    }
    out
}

/// Tightens the margins behind the failed checks of `report`; returns
/// whether the mesh should be refined as well (a dynamics failure, or a
/// failure no margin addresses). `excursions` (of [`dwell_excursions`])
/// size the repair of a dwell that falls short.
pub(super) fn repair(
    problem: &Problem,
    report: &Report,
    margins: &mut Margins,
    excursions: &[((usize, usize), f64)],
) -> bool {
    use crate::verify::CheckKind;
    let mut refine = false;
    let mut short_dwell = false;
    for c in report.failures() {
        let excess = super::excess(c);
        match c.kind {
            CheckKind::Outside { family, member } => {
                // The trajectory cuts the obstacle's corner between nodes by
                // about `margin + excess` (in φ units) at the same mesh, so a
                // margin a little above that clears it in one re-solve.
                // A deep cut (the route jumps across a thin part of the set
                // between two nodes) is not a corner: a margin cannot clear
                // it at this mesh, finer intervals can. Only the member cut
                // is widened (every member at once lengthened the route
                // around all of them: 26 zones, 63.2 against 59.5).
                let extra = margins.forbid_member.entry((family, member)).or_insert(0.0);
                if !super::shallow_cut(c) {
                    *extra += 0.25 * excess.min(1.0) + 1e-4;
                    refine = true;
                } else {
                    *extra += 1.25 * excess + 1e-4;
                }
            }
            CheckKind::Path { .. } => {
                let scale = 1.0 + c.lo.abs().min(c.hi.abs()).min(1e12);
                // Between-node excess shrinks with the mesh; tighten gently.
                margins.path = (margins.path * 2.0).max(margins.path + excess / scale);
                refine = true;
            }
            CheckKind::Endpoint { row } if problem.endpoint.names.get(row).is_some() => {
                // Missed by a rounding amount: held that much inside its
                // bound (ten times the miss, at least doubling).
                let miss = (c.lo - c.value).max(c.value - c.hi).max(0.0);
                let bound = if c.value < c.lo { c.lo } else { c.hi };
                if miss <= ROUNDING_MISS * (1.0 + bound.abs().min(1e12)) {
                    let m = margins.endpoint.entry(row).or_insert(0.0);
                    *m = (2.0 * *m).max(10.0 * miss).max(1e-8);
                    continue;
                }
                // A functional's constraint falls short: the label left a
                // city between nodes during a dwell (handled once below,
                // however many constraints fail).
                short_dwell = true;
            }
            CheckKind::Dynamics
            | CheckKind::Achieved
            | CheckKind::Replayed { .. }
            | CheckKind::Endpoint { .. }
            | CheckKind::StateBound { .. }
            | CheckKind::ControlBound { .. }
            | CheckKind::Evaluation => refine = true,
        }
    }
    // The controls, re-integrated, miss what the answer's states reach: the
    // members they drift out of are held deeper by that drift (the mesh is
    // refined too, which shrinks the drift itself). Not while the dynamics
    // themselves fail: then the drift is the mesh's to shrink, and a margin
    // sized on it (3e-2 on a first coarse solve) would be held for good.
    let fails = |k: &dyn Fn(&CheckKind) -> bool| report.failures().any(|c| k(&c.kind));
    if fails(&|k| matches!(k, CheckKind::Replayed { .. }))
        && !fails(&|k| matches!(k, CheckKind::Dynamics))
    {
        for &((f, m), shift) in &report.replay_shifts {
            let target = (1.25 * shift + 1e-4).min(CITY_MARGIN_MAX);
            if target > margins.city_of(f, m) {
                let extra = margins.city_member.entry((f, m)).or_insert(0.0);
                *extra = target - margins.city;
            }
        }
    }
    if short_dwell {
        if excursions.is_empty() {
            margins.city = (margins.city * 10.0).clamp(1e-3, CITY_MARGIN_MAX);
        }
        // The nodes sit at `φ = -held`, the route between them reaches
        // `depth`: held at a little more than the bulge `depth + held`, the
        // same mesh keeps it inside. Only the members that left are
        // tightened (a global margin, once multiplied per failing
        // constraint, reached φ <= -1: the centre of every city, n160_z24
        // 460 -> 710).
        for &((f, m), depth) in excursions {
            let target = (1.25 * (depth + margins.city_of(f, m)) + 1e-4).min(CITY_MARGIN_MAX);
            let extra = margins.city_member.entry((f, m)).or_insert(0.0);
            *extra = extra.max(target - margins.city);
        }
    }
    refine
}
