//! The sequenced strategy: a visiting order, then one multi-phase optimal
//! control problem with a dwell phase per visit (ARCHITECTURE.md, docs/SOLVING.md
//! §2).
//!
//! For an order `c_1, …, c_K` of city members the model has `2K + 1` phases
//! `travel_0, dwell_1, travel_1, …, dwell_K, travel_K` sharing the problem's
//! states, controls and statics:
//!
//! * every phase carries the dynamics, the problem's path functions and one
//!   row `φ_k(v) >= margin` per forbidden member it holds (the members near
//!   its route: `strategy/zones.rs`, docs/SOLVING.md "Forbidden zones and
//!   repairs");
//! * dwell phase `j` adds `φ_{c_j}(v) <= -margin` (the label stays inside the
//!   city for the whole phase) and, for a member with a time window, phase
//!   time bounds inside the window;
//! * the problem's integrands are integrated in every phase and summed; the
//!   rate of a return functional `R[c_j]` is integrated over dwell phase `j`;
//! * the problem's endpoint function sees `t0`, `x(t0)` of the first phase,
//!   `tf`, `x(tf)` of the last, and for each vertex functional of a visited
//!   member a smooth stand-in that bounds the exact value from below:
//!   `T = ` the dwell phase's duration, `R = ` the dwell phase's return
//!   integral, `W = 1`, `D = 2`; unvisited members get 0;
//! * consecutive phases are linked by `t0_{k+1} = tf_k`, `x0_{k+1} = xf_k`.
//!
//! Nothing is smoothed: every function is a kernel of the problem, so the
//! NLP is as smooth as the model. The exact verifier judges the result;
//! when it finds a violation between collocation nodes the driver tightens
//! the corresponding margin (`strategy/margins.rs`) or refines the mesh and re-solves, warm-started
//! when the answer went the right way round every zone.

use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use super::direct::Unsupported;
pub use super::margins::Margins;
use super::margins::{dwell_excursions, repair, repairable};
use super::{guess, rows, solve_stage, space, zones, Judge, Outcome, Phase, StrategyError};
use crate::model::{EvalError, Model, Pattern, PhaseBounds, PhaseDims, PhaseNames};
use crate::tgraph::{Bound, FunctionalKind, Problem, SetRole};
use crate::verify::{Report, Tolerances};
use crate::{Guess, Mesh, Scheme, Solution, SolveOptions};

fn lower(r: usize, c: usize) -> (usize, usize) {
    if r >= c {
        (r, c)
    } else {
        (c, r)
    }
}

/// One kernel in a [`Stack`], with its scatter maps.
struct Block {
    bound: Bound,
    first_row: usize,
    jac_map: Vec<usize>,
    hess_map: Vec<usize>,
}

/// Kernels over the same phase point stacked row-wise, with the union
/// sparsity of their Jacobians and Lagrangian Hessians.
struct Stack {
    blocks: Vec<Block>,
    jac: Pattern,
    hess: Pattern,
    scratch: RefCell<Vec<f64>>,
}

impl Stack {
    fn new(nv: usize, bounds: Vec<Bound>) -> Stack {
        let mut jac = Pattern::new(0, nv);
        let mut hess = Pattern::new(nv, nv);
        let mut at: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        let mut blocks = Vec::with_capacity(bounds.len());
        let mut largest = 0;
        for bound in bounds {
            let first_row = jac.nrows;
            jac.nrows += bound.kernel.nout();
            let jp = bound.kernel.jac_pattern();
            let mut jac_map = Vec::with_capacity(jp.nnz());
            for (&r, &c) in jp.rows.iter().zip(&jp.cols) {
                jac_map.push(jac.nnz());
                jac.push(first_row + r, c);
            }
            let hp = bound.kernel.hess_pattern();
            let hess_map = hp
                .rows
                .iter()
                .zip(&hp.cols)
                .map(|(&r, &c)| {
                    let key = lower(r, c);
                    *at.entry(key).or_insert_with(|| {
                        hess.push(key.0, key.1);
                        hess.nnz() - 1
                    })
                })
                .collect();
            largest = largest.max(jp.nnz()).max(hp.nnz());
            blocks.push(Block {
                bound,
                first_row,
                jac_map,
                hess_map,
            });
        }
        Stack {
            blocks,
            jac,
            hess,
            scratch: RefCell::new(vec![0.0; largest]),
        }
    }

    fn eval(&self, v: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        for b in &self.blocks {
            let n = b.bound.kernel.nout();
            b.bound
                .kernel
                .eval(v, &b.bound.params, &mut out[b.first_row..b.first_row + n])?;
        }
        Ok(())
    }

    fn jac(&self, v: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        let buf = &mut *self.scratch.borrow_mut();
        for b in &self.blocks {
            let n = b.jac_map.len();
            b.bound.kernel.jac(v, &b.bound.params, &mut buf[..n])?;
            for (&i, &x) in b.jac_map.iter().zip(&buf[..n]) {
                vals[i] = x;
            }
        }
        Ok(())
    }

    fn hess(&self, v: &[f64], lambda: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        vals.iter_mut().for_each(|x| *x = 0.0);
        let buf = &mut *self.scratch.borrow_mut();
        for b in &self.blocks {
            let n = b.hess_map.len();
            if n == 0 {
                continue;
            }
            let m = b.bound.kernel.nout();
            let lam = &lambda[b.first_row..b.first_row + m];
            if lam.iter().all(|&l| l == 0.0) {
                continue;
            }
            b.bound
                .kernel
                .hess(v, &b.bound.params, lam, &mut buf[..n])?;
            for (&i, &x) in b.hess_map.iter().zip(&buf[..n]) {
                vals[i] += x;
            }
        }
        Ok(())
    }
}

/// What a phase is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PhaseKind {
    Travel,
    /// Dwell in the `j`-th visited member of the order.
    Dwell(usize),
}

struct PhaseInfo {
    kind: PhaseKind,
    stack: Stack,
    /// Path rows (problem's path functions, forbidden members, the city).
    npath: usize,
    path_lo: Vec<f64>,
    path_hi: Vec<f64>,
    path_names: Vec<String>,
    /// Which path rows are inequalities a margin applies to, and how.
    row_kind: Vec<RowKind>,
    nint: usize,
    int_names: Vec<String>,
    /// Time window the phase must lie in (dwell phases of windowed members).
    window: Option<(f64, f64)>,
    /// A dwell phase of a member that only `W` or `D` functionals judge:
    /// touching the city is enough, so the phase has zero duration (a
    /// point visit). Letting it last would add a degenerate direction —
    /// and, for an objective like `∫‖w‖`, a nonsmooth one at `w = 0`.
    point: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RowKind {
    /// A row of the problem's own path functions.
    Path,
    /// `φ >= margin` of forbidden member `(family, member)`.
    Forbid(usize, usize),
    /// `φ <= -margin` of the visited city member `(family, member)`.
    City(usize, usize),
}

/// Relative margin of a threshold row over the threshold (the exact check
/// replays the functional; the reward is all or nothing).
const THRESHOLD_MARGIN: f64 = 1e-6;

/// The multi-phase model of the sequenced strategy for one visiting order.
pub struct SequencedModel<'a> {
    problem: &'a Problem,
    /// `(family, member)` visited, in order.
    pub order: Vec<(usize, usize)>,
    pub margins: Margins,
    phases: Vec<PhaseInfo>,
    /// Offset of each phase's block in the endpoint input, then of `p`.
    e_off: Vec<usize>,
    /// Problem endpoint input `pe[i] = off[i] + Σ a · e[j]` for `(j, a)` in
    /// `map[i]`.
    map: Vec<Vec<(usize, f64)>>,
    off: Vec<f64>,
    end_jac: Pattern,
    /// Per problem-Jacobian entry, `(value index, coefficient)`.
    end_jac_map: Vec<Vec<(usize, f64)>>,
    /// Linkage entries: `(value index, constant value)`.
    end_jac_const: Vec<(usize, f64)>,
    end_hess: Pattern,
    end_hess_map: Vec<Vec<(usize, f64)>>,
    nb: usize,
    nlink: usize,
    /// Rows `pe[i] >= lo` after the linkage, `(i, lo)`: the threshold of a
    /// visited member's reward ([`Hints::thresholds`](crate::tgraph::Hints)).
    thresholds: Vec<(usize, f64)>,
    scratch: RefCell<(Vec<f64>, Vec<f64>)>,
    /// Controls of point visits pinned at [`pin_values`] (when every
    /// kernel is differentiable there).
    pin: Option<Vec<f64>>,
    /// Latest time any phase may end, below the problem's own `tf` bound
    /// ([`SequencedModel::cap_time`]).
    time_cap: Option<f64>,
    /// Longest duration of each phase ([`SequencedModel::cap_durations`]).
    duration_cap: Option<Vec<f64>>,
}

/// The control values a point visit is pinned at: 0 clamped into the
/// bounds.
fn pin_values(problem: &Problem) -> Vec<f64> {
    problem
        .controls
        .iter()
        .map(|s| 0.0f64.clamp(s.lo, s.hi))
        .collect()
}

/// Whether the dynamics and integrands have finite Jacobians with the controls at `u` (at a generic state): `∫‖w‖` at
/// `w = 0` has none.
fn differentiable_at(problem: &Problem, u: &[f64]) -> bool {
    let nx = problem.nx();
    let mut v: Vec<f64> = (0..problem.nv()).map(|k| 0.37 + 0.1 * k as f64).collect();
    v[nx..nx + u.len()].copy_from_slice(u);
    // Path functions are not probed: a norm bound `|a| <= amax` has a
    // finite (sub)gradient at 0 in the tape and is only evaluated, never
    // integrated, at the pinned point.
    let bounds = std::iter::once(&problem.dynamics).chain(problem.integrals.iter().map(|(_, b)| b));
    for b in bounds {
        let mut jv = vec![0.0; b.kernel.jac_pattern().nnz()];
        if b.kernel.jac(&v, &b.params, &mut jv).is_err() || jv.iter().any(|x| !x.is_finite()) {
            return false;
        }
    }
    true
}

impl<'a> SequencedModel<'a> {
    /// Builds the model of `problem` for the visiting `order` of city
    /// members `(family, member)`, each dwell in the first cell of its
    /// member's shape.
    pub fn new(
        problem: &'a Problem,
        order: &[(usize, usize)],
        margins: Margins,
    ) -> Result<Self, Unsupported> {
        Self::with_cells(problem, order, &[], margins)
    }

    /// [`SequencedModel::new`] with the cell of each visit's member
    /// ([`crate::shape::cells`]) its dwell is held in (`cells[j]` for visit
    /// `j`; cell 0 where `cells` is short). Members that are one convex
    /// primitive have one cell.
    pub fn with_cells(
        problem: &'a Problem,
        order: &[(usize, usize)],
        cells: &[usize],
        margins: Margins,
    ) -> Result<Self, Unsupported> {
        Self::with_zones(problem, order, cells, margins, None)
    }

    /// [`SequencedModel::with_cells`] holding, in phase `k`, only the
    /// forbidden members `(family, member)` in `zones[k]` (every member in
    /// a phase `zones` does not reach, or with `None`): far members cannot
    /// be reached within a phase, and their rows would only cost time.
    /// The exact verifier still judges every member.
    pub fn with_zones(
        problem: &'a Problem,
        order: &[(usize, usize)],
        cells: &[usize],
        margins: Margins,
        zones: Option<&[BTreeSet<(usize, usize)>]>,
    ) -> Result<Self, Unsupported> {
        let nx = problem.nx();
        let nv = problem.nv();
        let np = problem.np();
        for &(f, m) in order {
            let ok = problem
                .sets
                .get(f)
                .is_some_and(|fam| fam.role == SetRole::City && m < fam.members.len());
            if !ok {
                return Err(Unsupported::sequenced(format!(
                    "visit ({f}, {m}): not a city member of the problem"
                )));
            }
        }
        let visit_of = |f: usize, m: usize| order.iter().position(|&c| c == (f, m));
        let hints = guess::infer_hints(problem).ok();
        let position: Vec<usize> = match space::dimension(problem) {
            Some(d) => space::infer(problem, d)
                .ok()
                .flatten()
                .map_or_else(Vec::new, |h| h.position),
            None => hints
                .as_ref()
                .and_then(|h| h.position)
                .map_or_else(Vec::new, |p| p.to_vec()),
        };
        for f in &problem.functionals {
            if problem.sets[f.family].role != SetRole::City {
                return Err(Unsupported::sequenced(format!(
                    "the functional {} on a forbidden set",
                    f.name
                )));
            }
        }
        // Return functionals per visit: their rate kernels.
        let mut rates: Vec<Vec<(usize, Bound)>> = vec![Vec::new(); order.len()];
        for (fi, f) in problem.functionals.iter().enumerate() {
            if let (FunctionalKind::Return(r), Some(j)) = (&f.kind, visit_of(f.family, f.member)) {
                rates[j].push((fi, r.clone()));
            }
        }

        // Common rows of every phase.
        let mut common: Vec<Bound> = vec![problem.dynamics.clone()];
        let (mut lo, mut hi, mut names, mut kinds) = (vec![], vec![], vec![], vec![]);
        for p in &problem.path {
            common.push(p.g.clone());
            for k in 0..p.lo.len() {
                lo.push(p.lo[k]);
                hi.push(p.hi[k]);
                names.push(p.names.get(k).cloned().unwrap_or_else(|| format!("g{k}")));
                kinds.push(RowKind::Path);
            }
        }
        // Forbidden rows: (row, name, member), one row each.
        let mut forbid: Vec<(Bound, String, (usize, usize))> = Vec::new();
        for (fi, fam) in problem.sets.iter().enumerate() {
            if fam.role != SetRole::Forbidden {
                continue;
            }
            for (mi, m) in fam.members.iter().enumerate() {
                // A windowed forbidden set is held at all times: conservative.
                let parts = rows::forbid_parts(problem, &position, fi, mi).unwrap_or_else(|| {
                    vec![Bound {
                        kernel: fam.phi.clone(),
                        params: m.params.clone(),
                    }]
                });
                let np = parts.len();
                for (k, part) in parts.into_iter().enumerate() {
                    let name = if np == 1 {
                        format!("outside {}", fam.member_name(mi))
                    } else {
                        format!("outside {} (part {})", fam.member_name(mi), k + 1)
                    };
                    forbid.push((part, name, (fi, mi)));
                }
            }
        }
        let integrals: Vec<Bound> = problem.integrals.iter().map(|(_, b)| b.clone()).collect();
        let int_names: Vec<String> = problem.integrals.iter().map(|(n, _)| n.clone()).collect();
        let nq = integrals.len();

        let mut phases = Vec::with_capacity(2 * order.len() + 1);
        let mut push_phase = |kind: PhaseKind| {
            let k = phases.len();
            let mut bounds = common.clone();
            let (mut plo, mut phi, mut pnames, mut pkinds) =
                (lo.clone(), hi.clone(), names.clone(), kinds.clone());
            let kept = zones.and_then(|z| z.get(k));
            for (row, name, member) in &forbid {
                if kept.is_some_and(|z| !z.contains(member)) {
                    continue;
                }
                bounds.push(row.clone());
                plo.push(0.0);
                phi.push(f64::INFINITY);
                pnames.push(name.clone());
                pkinds.push(RowKind::Forbid(member.0, member.1));
            }
            let mut inames = int_names.clone();
            let mut window = None;
            let mut point = false;
            if let PhaseKind::Dwell(j) = kind {
                let (f, m) = order[j];
                point = !problem.functionals.iter().any(|fu| {
                    (fu.family, fu.member) == (f, m)
                        && matches!(
                            fu.kind,
                            FunctionalKind::TimeOnTask | FunctionalKind::Return(_)
                        )
                });
                let fam = &problem.sets[f];
                let mem = &fam.members[m];
                let cell = cells.get(j).copied().unwrap_or(0);
                if let Some(rows) = rows::city_rows(problem, &position, f, m, cell) {
                    for e in 0..rows.kernel.nout() {
                        plo.push(f64::NEG_INFINITY);
                        phi.push(0.0);
                        pnames.push(format!("inside {} (edge {})", fam.member_name(m), e + 1));
                        pkinds.push(RowKind::City(f, m));
                    }
                    bounds.push(rows);
                } else {
                    bounds.push(Bound {
                        kernel: fam.phi.clone(),
                        params: mem.params.clone(),
                    });
                    plo.push(f64::NEG_INFINITY);
                    phi.push(0.0);
                    pnames.push(format!("inside {}", fam.member_name(m)));
                    pkinds.push(RowKind::City(f, m));
                }
                window = mem.window;
            }
            let npath = plo.len();
            bounds.extend(integrals.iter().cloned());
            if let PhaseKind::Dwell(j) = kind {
                for (fi, r) in &rates[j] {
                    bounds.push(r.clone());
                    inames.push(format!("rate of {}", problem.functionals[*fi].name));
                }
            }
            let nint = inames.len();
            phases.push(PhaseInfo {
                kind,
                stack: Stack::new(nv, bounds),
                npath,
                path_lo: plo,
                path_hi: phi,
                path_names: pnames,
                row_kind: pkinds,
                nint,
                int_names: inames,
                window,
                point,
            });
        };
        push_phase(PhaseKind::Travel);
        for j in 0..order.len() {
            push_phase(PhaseKind::Dwell(j));
            push_phase(PhaseKind::Travel);
        }
        let nph = phases.len();

        // Endpoint input offsets.
        let mut e_off = Vec::with_capacity(nph + 1);
        let mut o = 0;
        for ph in &phases {
            e_off.push(o);
            o += 2 + 2 * nx + ph.nint;
        }
        e_off.push(o);
        let ne = o + np;

        // The affine map to the problem's endpoint input.
        let pne = problem.ne();
        let nf = problem.functionals.len();
        let mut map: Vec<Vec<(usize, f64)>> = vec![Vec::new(); pne];
        let mut off = vec![0.0; pne];
        let (first, last) = (e_off[0], e_off[nph - 1]);
        map[0].push((first, 1.0));
        map[1 + nx].push((last + 1 + nx, 1.0));
        for s in 0..nx {
            map[1 + s].push((first + 1 + s, 1.0));
            map[2 + nx + s].push((last + 2 + nx + s, 1.0));
        }
        let head = 2 + 2 * nx;
        for (fi, f) in problem.functionals.iter().enumerate() {
            let Some(j) = visit_of(f.family, f.member) else {
                continue;
            };
            let k = 2 * j + 1;
            let ok = e_off[k];
            match &f.kind {
                FunctionalKind::TimeOnTask => {
                    map[head + fi].push((ok + 1 + nx, 1.0));
                    map[head + fi].push((ok, -1.0));
                }
                FunctionalKind::Walk => off[head + fi] = 1.0,
                FunctionalKind::Degree => off[head + fi] = 2.0,
                FunctionalKind::Return(_) => {
                    let r = rates[j].iter().position(|(g, _)| *g == fi).unwrap_or(0);
                    map[head + fi].push((ok + head + nq + r, 1.0));
                }
            }
        }
        for q in 0..nq {
            for &ok in &e_off[..nph] {
                map[head + nf + q].push((ok + head + q, 1.0));
            }
        }
        for s in 0..np {
            map[head + nf + nq + s].push((e_off[nph] + s, 1.0));
        }

        // Endpoint Jacobian: problem rows through the map, then linkage.
        let ek = &problem.endpoint.f.kernel;
        let nb = problem.endpoint.lo.len();
        let nlink = (nph - 1) * (1 + nx);
        // A visited member's thresholded reward is earned: its functional
        // at least the threshold, with a margin for the exact replay.
        let thresholds: Vec<(usize, f64)> = hints
            .as_ref()
            .map(|h| h.thresholds.as_slice())
            .unwrap_or_default()
            .iter()
            .enumerate()
            .filter_map(|(fi, t)| {
                let (min, _) = (*t)?;
                let f = problem.functionals.get(fi)?;
                visit_of(f.family, f.member)?;
                Some((head + fi, min + THRESHOLD_MARGIN * (1.0 + min.abs())))
            })
            .collect();
        let mut end_jac = Pattern::new(1 + nb + nlink + thresholds.len(), ne);
        let mut jat: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        let ejp = ek.jac_pattern();
        let mut end_jac_map = Vec::with_capacity(ejp.nnz());
        for (&r, &i) in ejp.rows.iter().zip(&ejp.cols) {
            let entries = map[i]
                .iter()
                .map(|&(j, a)| {
                    let idx = *jat.entry((r, j)).or_insert_with(|| {
                        end_jac.push(r, j);
                        end_jac.nnz() - 1
                    });
                    (idx, a)
                })
                .collect();
            end_jac_map.push(entries);
        }
        let mut end_jac_const = Vec::new();
        let mut row = 1 + nb;
        for k in 0..nph - 1 {
            let (a, b) = (e_off[k], e_off[k + 1]);
            // t0_{k+1} - tf_k, then x0_{k+1} - xf_k.
            end_jac.push(row, b);
            end_jac_const.push((end_jac.nnz() - 1, 1.0));
            end_jac.push(row, a + 1 + nx);
            end_jac_const.push((end_jac.nnz() - 1, -1.0));
            row += 1;
            for s in 0..nx {
                end_jac.push(row, b + 1 + s);
                end_jac_const.push((end_jac.nnz() - 1, 1.0));
                end_jac.push(row, a + 2 + nx + s);
                end_jac_const.push((end_jac.nnz() - 1, -1.0));
                row += 1;
            }
        }
        for &(i, _) in &thresholds {
            for &(j, a) in &map[i] {
                end_jac.push(row, j);
                end_jac_const.push((end_jac.nnz() - 1, a));
            }
            row += 1;
        }

        // Endpoint Hessian: Aᵀ H A on the lower triangle.
        let ehp = ek.hess_pattern();
        let mut end_hess = Pattern::new(ne, ne);
        let mut hat: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        let mut end_hess_map = Vec::with_capacity(ehp.nnz());
        for (&i1, &i2) in ehp.rows.iter().zip(&ehp.cols) {
            let mut entries = Vec::new();
            for &(ja, a) in &map[i1] {
                for &(jb, b) in &map[i2] {
                    let coeff = if i1 == i2 {
                        if ja < jb {
                            continue;
                        }
                        a * b
                    } else if ja == jb {
                        2.0 * a * b
                    } else {
                        a * b
                    };
                    let key = lower(ja, jb);
                    let idx = *hat.entry(key).or_insert_with(|| {
                        end_hess.push(key.0, key.1);
                        end_hess.nnz() - 1
                    });
                    entries.push((idx, coeff));
                }
            }
            end_hess_map.push(entries);
        }
        let nbuf = ejp.nnz().max(ehp.nnz());
        Ok(SequencedModel {
            problem,
            order: order.to_vec(),
            margins,
            phases,
            e_off,
            map,
            off,
            end_jac,
            end_jac_map,
            end_jac_const,
            end_hess,
            end_hess_map,
            nb,
            nlink,
            thresholds,
            scratch: RefCell::new((vec![0.0; pne], vec![0.0; nbuf])),
            pin: Some(pin_values(problem)).filter(|u| differentiable_at(problem, u)),
            time_cap: None,
            duration_cap: None,
        })
    }

    /// Caps the duration of each phase `k` at `caps[k]`: with intervals
    /// sized from the guess, a phase the iterate stretches gets intervals
    /// long enough to cut through forbidden zones between nodes, where no
    /// margin holds it. The driver re-meshes a phase that ends on its cap.
    pub fn cap_durations(mut self, caps: Vec<f64>) -> Self {
        self.duration_cap = Some(caps);
        self
    }

    /// Caps every phase's end time at `cap` (when below the problem's
    /// bound): a trust region on time. The interior point's first barrier
    /// problems (μ = 0.1 over thousands of speed and zone rows) are
    /// cheapest with a slow, long route and drove a minimum-time tour's
    /// `tf` from 86 to the bound 1000 before coming back, if at all. The
    /// driver lifts the cap when an answer ends on it.
    pub fn cap_time(mut self, cap: f64) -> Self {
        self.time_cap = Some(cap);
        self
    }

    /// What phase `k` is.
    pub fn phase_kind(&self, k: usize) -> PhaseKind {
        self.phases[k].kind
    }

    fn problem_input(&self, e: &[f64], pe: &mut [f64]) {
        for (i, p) in pe.iter_mut().enumerate() {
            *p = self.off[i] + self.map[i].iter().map(|&(j, a)| a * e[j]).sum::<f64>();
        }
    }
}

impl Model for SequencedModel<'_> {
    fn num_phases(&self) -> usize {
        self.phases.len()
    }
    fn num_static(&self) -> usize {
        self.problem.np()
    }
    fn static_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let s = &self.problem.statics;
        (
            s.iter().map(|v| v.lo).collect(),
            s.iter().map(|v| v.hi).collect(),
        )
    }
    fn static_names(&self) -> Vec<String> {
        self.problem
            .statics
            .iter()
            .map(|v| v.name.clone())
            .collect()
    }
    fn phase_dims(&self, k: usize) -> PhaseDims {
        PhaseDims {
            nx: self.problem.nx(),
            nu: self.problem.nu(),
            npath: self.phases[k].npath,
            nint: self.phases[k].nint,
        }
    }
    fn phase_bounds(&self, k: usize) -> PhaseBounds {
        let p = self.problem;
        let ph = &self.phases[k];
        let inf = f64::INFINITY;
        let nx = p.nx();
        let span = (p.t0.0, p.tf.1);
        let last = self.phases.len() - 1;
        let mut t0 = if k == 0 { p.t0 } else { span };
        let mut tf = if k == last { p.tf } else { span };
        if let Some(c) = self.time_cap {
            t0.1 = t0.1.min(c.max(t0.0));
            tf.1 = tf.1.min(c.max(tf.0));
        }
        if let Some((a, b)) = ph.window {
            t0.0 = t0.0.max(a);
            tf.1 = tf.1.min(b);
        }
        let m = &self.margins;
        let tighten = |x: f64, s: f64| x + s * (1.0 + x.abs());
        let (mut lo, mut hi) = (ph.path_lo.clone(), ph.path_hi.clone());
        for (r, kind) in ph.row_kind.iter().enumerate() {
            match kind {
                RowKind::Forbid(f, mi) => lo[r] = m.forbid_of(*f, *mi),
                RowKind::City(f, mi) => hi[r] = -m.city_of(*f, *mi),
                RowKind::Path if lo[r] < hi[r] => {
                    if lo[r].is_finite() {
                        lo[r] = tighten(lo[r], m.path);
                    }
                    if hi[r].is_finite() {
                        hi[r] = tighten(hi[r], -m.path);
                    }
                }
                RowKind::Path => {}
            }
        }
        // A point visit's controls act for zero time: pinned, they are not
        // a degenerate, curvature-free direction of the NLP.
        let (u_lo, u_hi) = match (&self.pin, ph.point) {
            (Some(u), true) => (u.clone(), u.clone()),
            _ => (
                p.controls.iter().map(|s| s.lo).collect(),
                p.controls.iter().map(|s| s.hi).collect(),
            ),
        };
        PhaseBounds {
            t0,
            tf,
            duration: (
                0.0,
                if ph.point {
                    0.0
                } else {
                    self.duration_cap
                        .as_ref()
                        .and_then(|c| c.get(k).copied())
                        .unwrap_or(inf)
                },
            ),
            x_lo: p.states.iter().map(|s| s.lo).collect(),
            x_hi: p.states.iter().map(|s| s.hi).collect(),
            x0_lo: vec![-inf; nx],
            x0_hi: vec![inf; nx],
            xf_lo: vec![-inf; nx],
            xf_hi: vec![inf; nx],
            u_lo,
            u_hi,
            path_lo: lo,
            path_hi: hi,
        }
    }
    fn phase_names(&self, k: usize) -> PhaseNames {
        let p = self.problem;
        PhaseNames {
            states: p.states.iter().map(|s| s.name.clone()).collect(),
            controls: p.controls.iter().map(|s| s.name.clone()).collect(),
            path: self.phases[k].path_names.clone(),
            integrals: self.phases[k].int_names.clone(),
        }
    }
    fn continuous(&self, k: usize, v: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        self.phases[k].stack.eval(v, out)
    }
    fn continuous_jac_pattern(&self, k: usize) -> Pattern {
        self.phases[k].stack.jac.clone()
    }
    fn continuous_jac(&self, k: usize, v: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        self.phases[k].stack.jac(v, vals)
    }
    fn continuous_hess_pattern(&self, k: usize) -> Pattern {
        self.phases[k].stack.hess.clone()
    }
    fn continuous_hess(
        &self,
        k: usize,
        v: &[f64],
        lambda: &[f64],
        vals: &mut [f64],
    ) -> Result<(), EvalError> {
        self.phases[k].stack.hess(v, lambda, vals)
    }

    fn num_endpoint(&self) -> usize {
        self.nb + self.nlink + self.thresholds.len()
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut lo = self.problem.endpoint.lo.clone();
        let mut hi = self.problem.endpoint.hi.clone();
        for (&row, &m) in &self.margins.endpoint {
            if row < lo.len() && lo[row] < hi[row] {
                if lo[row].is_finite() {
                    lo[row] += m;
                }
                if hi[row].is_finite() {
                    hi[row] -= m;
                }
            }
        }
        lo.resize(self.nb + self.nlink, 0.0);
        hi.resize(self.nb + self.nlink, 0.0);
        for &(_, min) in &self.thresholds {
            lo.push(min);
            hi.push(f64::INFINITY);
        }
        (lo, hi)
    }
    fn endpoint_names(&self) -> Vec<String> {
        let mut n = self.problem.endpoint.names.clone();
        let nx = self.problem.nx();
        for k in 0..self.phases.len() - 1 {
            n.push(format!("link t ({k}->{})", k + 1));
            for s in &self.problem.states[..nx] {
                n.push(format!("link {} ({k}->{})", s.name, k + 1));
            }
        }
        let head = 2 + 2 * nx;
        for &(i, _) in &self.thresholds {
            let name = self
                .problem
                .functionals
                .get(i - head)
                .map_or("?", |f| f.name.as_str());
            n.push(format!("threshold of {name}"));
        }
        n
    }
    fn endpoint(&self, e: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        let (pe, _) = &mut *self.scratch.borrow_mut();
        self.problem_input(e, pe);
        let f = &self.problem.endpoint.f;
        f.kernel.eval(pe, &f.params, &mut out[..1 + self.nb])?;
        let nx = self.problem.nx();
        let mut row = 1 + self.nb;
        for k in 0..self.phases.len() - 1 {
            let (a, b) = (self.e_off[k], self.e_off[k + 1]);
            out[row] = e[b] - e[a + 1 + nx];
            row += 1;
            for s in 0..nx {
                out[row] = e[b + 1 + s] - e[a + 2 + nx + s];
                row += 1;
            }
        }
        for &(i, _) in &self.thresholds {
            out[row] = pe[i];
            row += 1;
        }
        Ok(())
    }
    fn endpoint_jac_pattern(&self) -> Pattern {
        self.end_jac.clone()
    }
    fn endpoint_jac(&self, e: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        let (pe, buf) = &mut *self.scratch.borrow_mut();
        self.problem_input(e, pe);
        let f = &self.problem.endpoint.f;
        let n = self.end_jac_map.len();
        f.kernel.jac(pe, &f.params, &mut buf[..n])?;
        vals.iter_mut().for_each(|x| *x = 0.0);
        for (entries, &x) in self.end_jac_map.iter().zip(&buf[..n]) {
            for &(idx, a) in entries {
                vals[idx] += a * x;
            }
        }
        for &(idx, c) in &self.end_jac_const {
            vals[idx] = c;
        }
        Ok(())
    }
    fn endpoint_hess_pattern(&self) -> Pattern {
        self.end_hess.clone()
    }
    fn endpoint_hess(&self, e: &[f64], lambda: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        let (pe, buf) = &mut *self.scratch.borrow_mut();
        self.problem_input(e, pe);
        let f = &self.problem.endpoint.f;
        let n = self.end_hess_map.len();
        f.kernel
            .hess(pe, &f.params, &lambda[..1 + self.nb], &mut buf[..n])?;
        vals.iter_mut().for_each(|x| *x = 0.0);
        for (entries, &x) in self.end_hess_map.iter().zip(&buf[..n]) {
            for &(idx, a) in entries {
                vals[idx] += a * x;
            }
        }
        Ok(())
    }
}

/// Options of [`solve_sequenced`].
#[derive(Clone, Debug)]
pub struct SequencedOptions {
    /// Options of every solve (scheme, tolerances, log; default
    /// piecewise-constant controls and [`Algorithm::Auto`](crate::Algorithm::Auto)).
    /// `mesh`, `guess` and `times_guess` are built by the strategy.
    pub solve: SolveOptions,
    pub verify: Tolerances,
    /// Mesh step: about one collocation interval per `step` time units.
    pub step: f64,
    /// Fewest intervals per travel and per dwell phase.
    pub min_intervals: (usize, usize),
    /// The guess travels at this fraction of the speed limit (a single
    /// integrator, `l' = w`, at least 0.95 of it: `SINGLE_INTEGRATOR_SPEED`).
    pub speed_fraction: f64,
    /// A visiting order to use instead of the surrogate's.
    pub order: Option<Vec<(usize, usize)>>,
    pub margins: Margins,
    /// Re-solves allowed after a failed verification (tightened margins,
    /// refined mesh).
    pub repairs: usize,
    /// Wall-clock budget of the whole strategy.
    pub time_limit: Option<Duration>,
}

impl Default for SequencedOptions {
    fn default() -> Self {
        SequencedOptions {
            solve: SolveOptions {
                scheme: Scheme::PiecewiseConstant,
                algorithm: crate::Algorithm::Auto,
                ..SolveOptions::default()
            },
            verify: Tolerances::default(),
            step: crate::pipeline::DEFAULT_STEP,
            min_intervals: (4, 2),
            speed_fraction: 0.7,
            order: None,
            margins: Margins::default(),
            repairs: 4,
            time_limit: None,
        }
    }
}

/// How many times its mesh's duration a travel phase among forbidden
/// zones may last ([`SequencedModel::cap_durations`]).
const LEG_CAP: f64 = 2.0;

/// The result of [`solve_sequenced`]: the outcome and the order solved.
pub struct Sequenced {
    pub outcome: Outcome,
    pub order: Vec<(usize, usize)>,
    /// The seed's other first orders ([`guess::Seed::alternatives`]).
    pub alternatives: Vec<Vec<(usize, usize)>>,
}

/// Per phase, plane positions where the route may go: the guess sampled
/// over the phase's guessed times and, on a re-solve, the previous
/// solution's nodes.
fn phase_paths(
    guess: &crate::GuessFn,
    times: &[(f64, f64)],
    prev: Option<&Solution>,
    pos: [usize; 2],
) -> Vec<Vec<[f64; 2]>> {
    const SAMPLES: usize = 24;
    times
        .iter()
        .enumerate()
        .map(|(k, &(a, b))| {
            let mut path: Vec<[f64; 2]> = (0..=SAMPLES)
                .map(|i| {
                    let t = a + (b - a) * i as f64 / SAMPLES as f64;
                    let (x, _) = guess(k, t);
                    [x[pos[0]], x[pos[1]]]
                })
                .collect();
            if let Some(ph) = prev.and_then(|p| p.phases.get(k)) {
                path.extend(ph.x.iter().map(|x| [x[pos[0]], x[pos[1]]]));
            }
            path
        })
        .collect()
}

/// First barrier parameter of an interior-point re-solve started from the
/// previous answer (1e-4 and 1e-6 measured alike on the §6 family; 1e-6
/// took fewer iterations).
const WARM_MU: f64 = 1e-6;

/// Least fraction of its speed limit at which a single integrator's guess
/// travels in the sequenced strategy.
const SINGLE_INTEGRATOR_SPEED: f64 = 0.95;

/// Solves `problem` with the sequenced strategy: an order from the
/// obstacle-aware surrogate (or `opts.order`), a guess along it, the
/// multi-phase dwell problem, exact verification, and repairs of
/// between-node violations by tightened margins and a refined mesh.
pub fn solve_sequenced(
    problem: &Problem,
    opts: &SequencedOptions,
) -> Result<Sequenced, StrategyError> {
    let start = Instant::now();
    let hints = guess::infer_hints(problem)?;
    // A single integrator (`l' = w`, the speed a control) needs no margin
    // for accelerating: its guess starts near the limit, where a
    // minimum-time tour's optimum is. From 0.7 of it the interior point
    // spent 480 iterations on CETSP rotatingDiamonds5 speeding the tour up.
    let single = hints.position_rate.is_some() && hints.velocity.is_none();
    let fraction = if single {
        opts.speed_fraction.max(SINGLE_INTEGRATOR_SPEED)
    } else {
        opts.speed_fraction
    };
    let seed = match space::dimension(problem) {
        Some(d) => match space::infer(problem, d)? {
            Some(sh) => space::seed(problem, &hints, &sh, fraction, opts.order.as_deref()),
            None => None,
        },
        None => guess::seed_with_order(problem, &hints, fraction, opts.order.as_deref()),
    }
    .ok_or_else(|| {
        Unsupported(
            "the sequenced strategy needs the vehicle's position among the states \
                 and city geometry to build a visiting order; use the direct strategy"
                .into(),
        )
    })?;
    let order = seed.order.clone();
    let alternatives = seed.alternatives.clone();
    let mut timings = seed.timings;
    // An order that provably misses a window (docs/SOLVING.md "Orders in
    // time"): the interior point still gives its best iterate, but neither
    // repairs nor the SQP fallback can make it feasible (a 20-city
    // instance spent 66 s in the fallback).
    let hopeless = super::timed::Schedule::of(problem, &hints)
        .and_then(|s| s.window_miss(&order))
        .is_some();
    let repairs = if hopeless { 0 } else { opts.repairs };
    if opts.solve.verbose {
        eprintln!(
            "sequenced: {} visits, close-enough length {:.6}, guess route length {:.6} (through the inset waypoints), guess tf {:.6}, order found in {:.2} s",
            order.len(),
            seed.tour_length,
            seed.length,
            seed.tf,
            start.elapsed().as_secs_f64()
        );
    }
    let t0 = problem.t0.0;
    // Phase times from the seed's stops.
    let mut times = Vec::with_capacity(2 * order.len() + 1);
    let mut t = 0.0;
    for &(a, d) in &seed.stops {
        times.push((t0 + t, t0 + a));
        times.push((t0 + a, t0 + d));
        t = d;
    }
    times.push((t0 + t, t0 + seed.tf.max(t)));
    let mut margins = opts.margins.clone();
    let mut refine = 1.0;
    let mut mesh: Vec<Mesh> = Vec::new();
    let mut mesh_refine = refine;
    let mut stages = Vec::new();
    let mut prev: Option<Solution> = None;
    let mut last: Option<(Solution, Report)> = None;
    // Forbidden members entered by an answer: held in every phase.
    let mut sticky: BTreeSet<(usize, usize)> = BTreeSet::new();
    let plane_pos = match space::dimension(problem) {
        None => hints.position,
        Some(_) => None,
    };
    // The forbidden members a phase may leave out (static plane zones).
    let selectable = plane_pos.and_then(|pos| zones::Zones::of(problem, pos).map(|z| (pos, z)));
    // Whether the last answer is a good start for the next solve.
    let mut warm_ok = false;
    // The cap and the warm interior-point re-solves are measured on tours
    // among forbidden zones (the §6 family); other problems keep the
    // earlier path (the cap moved CETSP concentricCircles1 from 53.17 to
    // 55.04; on the last phase only it left catalog dynamic_tsp at its
    // iteration limit). Twice the guess's duration: a guess at a fraction
    // of the speed limit is slower than the optimum, so the cap only binds
    // a wandering iterate (lifted below when an answer ends on it).
    let zoned = problem
        .sets
        .iter()
        .any(|f| f.role == SetRole::Forbidden && !f.members.is_empty());
    let mut time_cap = zoned.then(|| t0 + 2.0 * seed.tf.max(1e-3));
    for attempt in 0..=repairs {
        let held = selectable.as_ref().map(|(pos, z)| {
            z.held(
                &phase_paths(&seed.guess, &times, prev.as_ref(), *pos),
                &sticky,
            )
        });
        if opts.solve.verbose {
            if let Some(h) = &held {
                let rows: usize = h.iter().map(|z| z.len()).sum();
                eprintln!(
                    "sequenced: {rows} forbidden members held over {} phases ({} sticky)",
                    h.len(),
                    sticky.len()
                );
            }
        }
        let model = SequencedModel::with_zones(
            problem,
            &order,
            &seed.cells,
            margins.clone(),
            held.as_deref(),
        )?;
        let model = match time_cap {
            Some(c) => model.cap_time(c),
            None => model,
        };
        let mut so = opts.solve.clone();
        if hopeless && so.algorithm == crate::Algorithm::Auto {
            so.algorithm = crate::Algorithm::InteriorPoint;
        }
        // Piecewise-constant controls hold u_i at both ends of interval i,
        // so an algebraic label (a control tied to the states by a path
        // equality) would have to equal two different states: trapezoidal.
        if so.scheme == Scheme::PiecewiseConstant
            && matches!(problem.label, crate::tgraph::LabelMap::Algebraic { .. })
        {
            if attempt == 0 && so.verbose {
                eprintln!(
                    "sequenced: the label is algebraic (implicit connexion); \
                     trapezoidal collocation instead of piecewise-constant controls"
                );
            }
            so.scheme = Scheme::Trapezoidal;
        }
        let durations: Vec<f64> = match &prev {
            Some(p) => p.phases.iter().map(|ph| ph.tf - ph.t0).collect(),
            None => times.iter().map(|(a, b)| b - a).collect(),
        };
        // A repair that only tightens margins keeps the mesh, so the
        // previous solution is an exact warm start of the same NLP.
        if mesh.is_empty() || refine != mesh_refine {
            mesh = durations
                .iter()
                .enumerate()
                .map(|(k, d)| {
                    let min = if k % 2 == 0 {
                        opts.min_intervals.0
                    } else {
                        opts.min_intervals.1
                    };
                    let n = (refine * d / opts.step.max(1e-9)).ceil();
                    Mesh::uniform((n as usize).clamp(min, 2000))
                })
                .collect();
            mesh_refine = refine;
        }
        so.mesh = mesh.clone();
        // The SQP keeps the exact warm start. The interior point starts
        // from the previous answer, with a small first barrier parameter
        // (from 0.1 its slacks, on the bounds, threw the first step far
        // off: fastCEMTSPFN 40 cities ran into restoration), only when that
        // answer took the right way round every zone (`warm_ok`: it only
        // cut corners of zones it held, or left a city early); an answer
        // through a zone it did not hold is in the wrong homotopy class,
        // and warm-starting kept it there (24 zones: 65.18 against 59.56
        // from the seeded guess), so that re-solve starts from the guess.
        let ipm = so.algorithm.first() == crate::Algorithm::InteriorPoint;
        match prev.take().filter(|_| !ipm || (zoned && warm_ok)) {
            Some(p) => {
                so.guess = Guess::Solution(Box::new(p));
                so.times_guess = None;
                if ipm {
                    so.mu_init = Some(WARM_MU);
                }
            }
            None => {
                so.guess = Guess::Function(seed.guess.clone());
                so.times_guess = Some(times.clone());
            }
        }
        if let Some(limit) = opts.time_limit {
            let left = limit.saturating_sub(start.elapsed());
            so.time_limit = Some(so.time_limit.map_or(left, |l| l.min(left)));
        }
        let phase = if attempt == 0 {
            Phase::Nlp
        } else {
            Phase::Repair
        };
        let judge = Judge {
            tol: &opts.verify,
            width: 0.0,
            repairable: &|r: &Report| repairable(problem, r),
        };
        // Travel phases among zones may last at most LEG_CAP times their
        // mesh's duration (intervals at most LEG_CAP × step long).
        let caps: Option<Vec<f64>> = zoned.then(|| {
            mesh.iter()
                .enumerate()
                .map(|(k, m)| {
                    if k % 2 == 0 {
                        LEG_CAP * m.intervals.len() as f64 * opts.step / refine
                    } else {
                        f64::INFINITY
                    }
                })
                .collect()
        });
        let model = match caps.clone() {
            Some(c) => model.cap_durations(c),
            None => model,
        };
        let (sol, report, stage) = solve_stage(problem, &model, &so, &judge, &mut timings, phase)?;
        stages.push(stage);
        if so.verbose {
            eprintln!(
                "sequenced attempt {attempt}: {:?}, objective {:.9}, verified {}, margins {:?}",
                sol.status, report.objective, report.verified, margins
            );
            for c in report.failures() {
                eprintln!(
                    "  fails: {} = {:.6e} not in [{:e}, {:e}]",
                    c.name, c.value, c.lo, c.hi
                );
            }
        }
        let converged = super::converged(sol.status);
        let verified = report.verified;
        // An answer that ends on the time cap may be held by it: lift it.
        let on_cap = time_cap.is_some_and(|c| {
            sol.phases
                .last()
                .is_some_and(|ph| ph.tf >= c - 1e-6 * (1.0 + c.abs()))
        });
        // Travel phases that end on their duration cap: twice the
        // intervals (and so twice the cap) and solve again.
        let at_cap: Vec<usize> = caps
            .as_ref()
            .map(|c| {
                sol.phases
                    .iter()
                    .enumerate()
                    .filter(|(k, ph)| {
                        c.get(*k).is_some_and(|&m| {
                            m.is_finite() && ph.tf - ph.t0 >= m * (1.0 - 1e-6) - 1e-9
                        })
                    })
                    .map(|(k, _)| k)
                    .collect()
            })
            .unwrap_or_default();
        prev = Some(sol.clone());
        last = Some((sol, report));
        if !at_cap.is_empty() && attempt < opts.repairs && !verified {
            if opts.solve.verbose {
                eprintln!("sequenced: travel phases {at_cap:?} end on their duration cap; re-meshed with twice the intervals");
            }
            for &k in &at_cap {
                let n = mesh[k].intervals.len();
                mesh[k] = Mesh::uniform((2 * n).min(2000));
            }
            continue;
        }
        if on_cap && attempt < opts.repairs {
            if opts.solve.verbose {
                eprintln!("sequenced: the answer ends on the time cap; re-solving without it");
            }
            time_cap = None;
            continue;
        }
        if verified || !converged || attempt == opts.repairs {
            break;
        }
        if opts
            .time_limit
            .is_some_and(|l| start.elapsed() >= l.mul_f64(0.9))
        {
            break;
        }
        if let Some((_, report)) = &last {
            warm_ok = true;
            for c in report.failures() {
                if let crate::verify::CheckKind::Outside { family, member } = c.kind {
                    let was_held = held
                        .as_ref()
                        .is_none_or(|h| h.iter().any(|z| z.contains(&(family, member))));
                    warm_ok &= was_held && super::shallow_cut(c);
                    sticky.insert((family, member));
                }
            }
            let excursions = last
                .as_ref()
                .map(|(sol, _)| dwell_excursions(problem, &order, sol))
                .unwrap_or_default();
            if opts.solve.verbose && !excursions.is_empty() {
                eprintln!("sequenced: dwells leaving their city between nodes (member, max phi): {excursions:?}");
            }
            if repair(problem, report, &mut margins, &excursions) {
                refine *= 1.5;
            }
        }
    }
    let (solution, report) = last.ok_or_else(|| {
        Unsupported("the sequenced strategy made no solve (no attempts allowed)".into())
    })?;
    Ok(Sequenced {
        outcome: Outcome {
            solution,
            report,
            stages,
            timings,
        },
        order,
        alternatives,
    })
}

#[cfg(test)]
mod tests;
