//! Solve strategies: from a T-graph [`Problem`] to solved, exactly verified
//! trajectories.
//!
//! * [`direct`] — the paper's single-phase formulation with smoothed
//!   indicators, driven by [`solve_direct`]: a continuation of the smoothing
//!   width, each stage warm-started from the previous one, then correction
//!   re-solves that shift each functional by its measured exact shortfall
//!   (docs/SOLVING.md §3) until the exact verifier accepts the answer.
//! * [`sequenced`] — a visiting order from the obstacle-aware surrogate, then
//!   one multi-phase problem with a dwell phase per visit, driven by
//!   [`sequenced::solve_sequenced`].

pub mod direct;
pub mod guess;
mod implicit;
pub mod margins;
pub mod moves;
pub mod order;
pub mod periodic;
pub(crate) mod probe;
pub mod refine;
mod rows;
pub mod sequenced;
pub mod space;
pub mod timed;
pub mod timings;
pub mod tour;
pub mod window;
mod zones;

use std::time::Duration;

use crate::model::EvalError;
use crate::tgraph::{FunctionalKind, Problem};
use crate::verify::{verify, Report, SolutionTrajectory, Tolerances};
use crate::{solve, Algorithm, Guess, Scheme, Solution, SolveError, SolveOptions, Status};
pub use direct::{DirectModel, Unsupported};
pub use timings::{Phase, Timings};

/// Default [`DirectOptions::mesh_tol`]: the relative ODE defect per mesh
/// interval (GPOPS-II's default accuracy is 1e-6 as well).
pub const DEFAULT_MESH_TOL: f64 = 1e-6;

/// Options of [`solve_direct`].
#[derive(Clone, Debug)]
pub struct DirectOptions {
    /// Smoothing widths, in normalised set-function units, in order.
    pub widths: Vec<f64>,
    /// Maximum number of shortfall-correction re-solves after the last width.
    pub corrections: usize,
    /// Options of every stage (mesh, scheme, tolerances); `guess`,
    /// `times_guess` and `statics_guess` are used by the first stage only.
    pub solve: SolveOptions,
    pub verify: Tolerances,
    /// Longest mesh interval in time units for a problem without set
    /// functionals: after the first solve (which fixes the horizon), a
    /// coarser mesh is re-solved on a uniform mesh this fine.
    pub step: Option<f64>,
    /// Mesh refinement passes for a problem without set functionals
    /// ([`refine`]): while the answer does not verify, the intervals whose
    /// ODE defect, quadrature error or between-node bound violation fails
    /// are split and the
    /// problem is re-solved from the last answer.
    pub mesh_passes: usize,
    /// Mesh tolerance for a problem without set functionals: refinement
    /// passes continue until every interval's relative ODE defect and
    /// quadrature error are at
    /// most this (and the answer verifies), or `mesh_passes` run out.
    pub mesh_tol: f64,
}

impl Default for DirectOptions {
    fn default() -> Self {
        DirectOptions {
            widths: vec![0.5, 0.1, 0.02],
            corrections: 3,
            solve: SolveOptions::default(),
            verify: Tolerances::default(),
            step: None,
            mesh_passes: 8,
            mesh_tol: DEFAULT_MESH_TOL,
        }
    }
}

/// One stage of a strategy, for logs and benchmarks.
#[derive(Clone, Debug, PartialEq)]
pub struct Stage {
    pub width: f64,
    pub status: Status,
    pub iterations: usize,
    /// Objective of the smoothed problem.
    pub objective: f64,
    /// Exact objective of the verified trajectory.
    pub exact_objective: f64,
    pub verified: bool,
    pub wall: Duration,
    /// Mesh intervals over all phases.
    pub intervals: usize,
    /// Largest discretisation error (relative ODE defect or quadrature
    /// error) of a mesh interval, where the stage estimated it ([`refine::interval_errors`]).
    pub mesh_error: Option<f64>,
}

/// Whether some functional is on city member `(family, member)`: a city
/// nothing is measured on is not visited (a finish box declared as a city
/// for `l(tf) in Fin` was routed through mid-tour: 23.0 against 12.0).
pub(crate) fn measured(problem: &Problem, family: usize, member: usize) -> bool {
    problem
        .functionals
        .iter()
        .any(|f| f.family == family && f.member == member)
}

/// Whether an NLP status is a converged answer (optimal or acceptable).
pub(crate) fn converged(s: Status) -> bool {
    matches!(s, Status::Optimal | Status::Acceptable)
}

/// The result of a strategy: the last solution, its exact verification and
/// the stages that led to it.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub solution: Solution,
    pub report: Report,
    pub stages: Vec<Stage>,
    /// Where the strategy's time went ([`Timings`]).
    pub timings: Timings,
}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StrategyError {
    #[error(transparent)]
    Unsupported(#[from] Unsupported),
    #[error(transparent)]
    Solve(#[from] SolveError),
    #[error("while verifying: {0}")]
    Verify(#[from] EvalError),
}

/// How [`solve_stage`] judges an answer: the verification's tolerances,
/// the smoothing width (0 for unsmoothed models), and which failed
/// verifications the calling strategy repairs itself (a converged answer
/// failing only those gets no SQP second opinion).
pub(crate) struct Judge<'a> {
    pub tol: &'a Tolerances,
    pub width: f64,
    pub repairable: &'a dyn Fn(&Report) -> bool,
}

impl<'a> Judge<'a> {
    /// An unsmoothed model whose strategy repairs corner cuts by margins.
    pub fn plain(tol: &'a Tolerances) -> Self {
        Judge {
            tol,
            width: 0.0,
            repairable: &only_shallow_cuts,
        }
    }
}

/// One stage of a strategy: solve `model`, verify the solution exactly
/// against `problem`, and summarise both (`width` is the smoothing width,
/// 0 for unsmoothed models). The first solve's time goes to `timings` as
/// `phase`, an SQP second opinion's as [`Phase::Fallback`], the
/// verifications' as [`Phase::Verify`].
pub(crate) fn solve_stage(
    problem: &Problem,
    model: &dyn crate::Model,
    so: &SolveOptions,
    judge: &Judge,
    timings: &mut Timings,
    phase: Phase,
) -> Result<(Solution, Report, Stage), StrategyError> {
    let (tol, width) = (judge.tol, judge.width);
    if so.algorithm != Algorithm::Auto {
        return judged_solve(problem, model, so, tol, width, timings, phase);
    }
    // Interior point first; the SQP from the same start when its answer
    // did not converge or fails the exact verification.
    let first_opts = SolveOptions {
        algorithm: Algorithm::InteriorPoint,
        ..so.clone()
    };
    let first = judged_solve(problem, model, &first_opts, tol, width, timings, phase);
    let good = |r: &(Solution, Report, Stage)| r.2.verified && converged(r.0.status);
    if first.as_ref().is_ok_and(good) {
        return first;
    }
    let converged = |s: &Solution| converged(s.status);
    if first
        .as_ref()
        .is_ok_and(|r| converged(&r.0) && (judge.repairable)(&r.1))
    {
        // A converged route whose failures the strategy's own repair
        // addresses (a forbidden set's corner cut between nodes: a margin
        // in one re-solve): an SQP second opinion of the same NLP would
        // cut the same corner.
        return first;
    }
    let spent = first.as_ref().map_or(Duration::ZERO, |r| r.0.wall);
    let Some(mut sqp_opts) = crate::fallback_options(so, spent) else {
        return first;
    };
    if first.as_ref().is_ok_and(|r| converged(&r.0)) {
        // Converged but not verified: the repairs may still fix the
        // interior point's answer (a margin, a finer mesh), so the SQP's
        // second opinion gets the interior point's time (at least 2 s),
        // not the whole budget (4× cost CETSP team3_300 27 s for an SQP
        // that got nowhere).
        let cap = spent.max(Duration::from_secs(2));
        sqp_opts.time_limit = Some(sqp_opts.time_limit.map_or(cap, |l| l.min(cap)));
    }
    if so.verbose {
        eprintln!(
            "interior point did not give a verified converged answer; SQP from the same start"
        );
    }
    let second = judged_solve(
        problem,
        model,
        &sqp_opts,
        tol,
        width,
        timings,
        Phase::Fallback,
    );
    match (first, second) {
        (Ok(a), Ok(b)) => {
            // Verified beats unverified, then converged beats not; between
            // equals, the smaller objective (exact when verified, the NLP's
            // when both converged) or else the smaller primal residual.
            let rank = |r: &(Solution, Report, Stage)| (r.2.verified, converged(&r.0));
            let better_b = match rank(&b).cmp(&rank(&a)) {
                std::cmp::Ordering::Greater => true,
                std::cmp::Ordering::Less => false,
                std::cmp::Ordering::Equal if b.2.verified => b.1.objective < a.1.objective,
                std::cmp::Ordering::Equal if converged(&b.0) => b.0.objective < a.0.objective,
                std::cmp::Ordering::Equal => b.0.residuals.primal < a.0.residuals.primal,
            };
            let wall = a.0.wall + b.0.wall;
            let iterations = a.0.iterations + b.0.iterations;
            let mut keep = if better_b { b } else { a };
            keep.0.wall = wall;
            keep.2.wall = wall;
            keep.2.iterations = iterations;
            Ok(keep)
        }
        (Err(_), b) => b,
        (a, Err(_)) => a,
    }
}

/// How far a failed check's value lies outside its bounds (0 when not
/// finite).
pub(crate) fn excess(c: &crate::verify::Check) -> f64 {
    let e = if c.value > c.hi {
        c.value - c.hi
    } else {
        c.lo - c.value
    };
    if e.is_finite() {
        e
    } else {
        0.0
    }
}

/// Set-function depth up to which a forbidden-set failure is a corner cut
/// between nodes that a margin clears; deeper cuts need a finer mesh.
pub(crate) const SHALLOW_CUT: f64 = 0.1;

/// Whether a failed check is a forbidden set entered between nodes by at
/// most [`SHALLOW_CUT`].
pub(crate) fn shallow_cut(c: &crate::verify::Check) -> bool {
    matches!(c.kind, crate::verify::CheckKind::Outside { .. }) && excess(c) <= SHALLOW_CUT
}

/// Whether every failed check of `report` is a [`shallow_cut`] (what a
/// margin fixes in one re-solve).
fn only_shallow_cuts(report: &Report) -> bool {
    let mut any = false;
    for c in report.failures() {
        if !shallow_cut(c) {
            return false;
        }
        any = true;
    }
    any
}

/// [`solve_stage`] with one algorithm: solve (timed as `phase`), then
/// verify (timed as [`Phase::Verify`]).
fn judged_solve(
    problem: &Problem,
    model: &dyn crate::Model,
    so: &SolveOptions,
    tol: &Tolerances,
    width: f64,
    timings: &mut Timings,
    phase: Phase,
) -> Result<(Solution, Report, Stage), StrategyError> {
    let t = std::time::Instant::now();
    let sol = solve(model, so);
    let t = timings.since(phase, t);
    let mut sol = sol?;
    // Angle controls: node values a whole number of turns apart are the
    // same NLP point but not the same interpolant (`periodic`).
    periodic::unwrap(problem, &periodic::periods(problem), &mut sol);
    // A trajectory the verifier cannot evaluate (a domain error or a
    // non-finite value somewhere between the nodes) is an unverified
    // answer with the reason, not a lost solve.
    let report = verify(problem, &SolutionTrajectory { solution: &sol }, tol);
    timings.since(Phase::Verify, t);
    let report = report.unwrap_or_else(|e| Report {
        objective: f64::NAN,
        functionals: vec![f64::NAN; problem.functionals.len()],
        integrals: vec![f64::NAN; problem.integrals.len()],
        visits: Vec::new(),
        checks: vec![crate::verify::Check {
            kind: crate::verify::CheckKind::Evaluation,
            name: format!("the trajectory can be evaluated ({e})"),
            value: f64::NAN,
            lo: 0.0,
            hi: 0.0,
            holds: false,
        }],
        verified: false,
        replay_shifts: Vec::new(),
    });
    let stage = Stage {
        width,
        status: sol.status,
        iterations: sol.iterations,
        objective: sol.objective,
        exact_objective: report.objective,
        verified: report.verified,
        wall: sol.wall,
        intervals: sol
            .phases
            .iter()
            .map(|p| p.interval_nodes.len().saturating_sub(1))
            .sum(),
        mesh_error: None,
    };
    Ok((sol, report, stage))
}

/// Solves `problem` with the direct strategy.
///
/// Returns the last stage's solution; `report.verified` says whether it
/// passed the exact verification. A stage that fails to converge stops the
/// continuation and is reported with its honest status.
pub fn solve_direct(problem: &Problem, opts: &DirectOptions) -> Result<Outcome, StrategyError> {
    if problem.functionals.is_empty() {
        // Nothing is smoothed: one solve per mesh, refined until verified.
        return solve_direct_refined(problem, opts);
    }
    let start = std::time::Instant::now();
    let mut timings = Timings::default();
    let mut stages = Vec::new();
    let mut shift = vec![0.0; problem.functionals.len()];
    let mut history: Vec<Option<(f64, f64)>> = vec![None; shift.len()];
    let mut prev: Option<Solution> = None;
    let mut last: Option<(Solution, Report)> = None;
    // The best converged, verified stage (by the exact objective).
    let mut best: Option<(Solution, Report)> = None;
    let widths = opts.widths.iter().copied();
    let corrections = std::iter::repeat_n(*opts.widths.last().unwrap_or(&0.02), opts.corrections);
    for (k, width) in widths.chain(corrections).enumerate() {
        let correcting = k >= opts.widths.len();
        let mut model = DirectModel::new(problem, width)?;
        model.shift = shift.clone();
        let mut so = opts.solve.clone();
        // `time_limit` bounds the whole continuation, not each stage.
        if let Some(limit) = opts.solve.time_limit {
            let left = limit.saturating_sub(start.elapsed());
            if left.is_zero() && last.is_some() {
                break;
            }
            so.time_limit = Some(left);
        }
        if let Some(p) = prev.take() {
            so.guess = Guess::Solution(Box::new(p));
            so.times_guess = None;
            so.statics_guess = None;
        }
        let phase = if correcting {
            Phase::Repair
        } else {
            Phase::Nlp
        };
        let judge = Judge {
            width,
            ..Judge::plain(&opts.verify)
        };
        let (sol, report, stage) = solve_stage(problem, &model, &so, &judge, &mut timings, phase)?;
        stages.push(stage);
        let converged = converged(sol.status);
        let done = correcting && report.verified;
        // Next correction: find the shift `s` at which the smoothing's
        // overcount `d(s) = Q - exact` equals `s` (plus a small margin), by
        // a secant step on `g(s) = d(s) + margin - s` once two correction
        // stages are known, else by the fixed-point step `s = d + margin`.
        for (i, f) in problem.functionals.iter().enumerate() {
            if matches!(
                f.kind,
                FunctionalKind::TimeOnTask | FunctionalKind::Return(_)
            ) {
                let q = sol.phases[0].integrals[model.functional_integral(i)];
                let exact = report.functionals[i];
                let margin = 1e-7 * (1.0 + exact.abs());
                let g = q - exact + margin - shift[i];
                let next = match history[i] {
                    Some((s0, g0)) if (g - g0).abs() > 1e-15 => {
                        shift[i] - g * (shift[i] - s0) / (g - g0)
                    }
                    _ => shift[i] + g,
                };
                history[i] = correcting.then_some((shift[i], g));
                shift[i] = next;
            }
        }
        prev = Some(sol.clone());
        if converged
            && report.verified
            && best
                .as_ref()
                .is_none_or(|(_, b): &(Solution, Report)| report.objective < b.objective)
        {
            best = Some((sol.clone(), report.clone()));
        }
        last = Some((sol, report));
        if !converged || done {
            break;
        }
        if correcting && opts.corrections == 0 {
            break;
        }
    }
    let (solution, report) = last.ok_or_else(|| {
        StrategyError::Unsupported(Unsupported(
            "the direct strategy needs at least one smoothing width".into(),
        ))
    })?;
    // Every stage's answer is judged exactly: a converged, verified stage
    // that beats the last one is the answer (a correction stage ending at
    // its iteration limit replaced a verified 9.5008 by 9.5118, exit 5; an
    // unverified last stage replaced a verified 21.416, exit 3).
    let last_ok = report.verified && converged(solution.status);
    let (solution, report) = match best {
        Some((bs, br))
            if !last_ok
                || br.objective < report.objective - 1e-9 * (1.0 + report.objective.abs()) =>
        {
            (bs, br)
        }
        _ => (solution, report),
    };
    Ok(Outcome {
        solution,
        report,
        stages,
        timings,
    })
}

/// [`solve_direct`] of a problem without set functionals (the smoothing
/// width changes nothing): one solve, a re-solve on the mesh of
/// `opts.step`, then mesh refinement passes ([`refine`]) while the answer
/// does not verify, each warm-started from the last answer.
fn solve_direct_refined(problem: &Problem, opts: &DirectOptions) -> Result<Outcome, StrategyError> {
    use crate::verify::CheckKind;
    let start = std::time::Instant::now();
    let model = DirectModel::new(problem, *opts.widths.last().unwrap_or(&0.02))?;
    let mut so = opts.solve.clone();
    let mut stages = Vec::new();
    let mut timings = Timings::default();
    let mut last: Option<(Solution, Report)> = None;
    // A cold Hermite–Simpson or LGR solve starts from a trapezoidal answer
    // on the same mesh: cold, their separate midpoint (collocation)
    // controls can settle in a spurious optimum (Hermite–Simpson
    // brachistochrone: 0.8511 with a relative ODE defect of 1.5e-2, against
    // 0.82478 from the trapezoidal start).
    if matches!(so.scheme, Scheme::HermiteSimpson | Scheme::Radau { .. })
        && !matches!(so.guess, Guess::Solution(_))
    {
        let warm = SolveOptions {
            scheme: Scheme::Trapezoidal,
            ..so.clone()
        };
        let (sol, _, stage) = solve_stage(
            problem,
            &model,
            &warm,
            &Judge::plain(&opts.verify),
            &mut timings,
            Phase::Nlp,
        )?;
        stages.push(stage);
        if matches!(sol.status, Status::Optimal | Status::Acceptable) {
            so.guess = Guess::Solution(Box::new(sol));
            so.times_guess = None;
            so.statics_guess = None;
        }
    }
    // The first solve and its re-solve on the mesh of `opts.step` are
    // NLP stages, refinement passes repairs.
    let mut phase = Phase::Nlp;
    for pass in 0..=opts.mesh_passes + 1 {
        if let Some(limit) = opts.solve.time_limit {
            let left = limit.saturating_sub(start.elapsed());
            if left.is_zero() && last.is_some() {
                break;
            }
            so.time_limit = Some(left);
        }
        let (sol, report, stage) = solve_stage(
            problem,
            &model,
            &so,
            &Judge::plain(&opts.verify),
            &mut timings,
            phase,
        )?;
        phase = Phase::Repair;
        stages.push(stage);
        let converged = converged(sol.status);
        let next = match sol.phases.first() {
            Some(ph) if converged && sol.phases.len() == 1 => {
                let n = ph.interval_nodes.len().saturating_sub(1);
                let span = ph.tf - ph.t0;
                let n_step = opts
                    .step
                    .filter(|h| *h > 0.0 && span > 0.0)
                    .map_or(0, |h| (span / h).ceil().min(4000.0) as usize);
                let errors = refine::interval_errors(problem, ph, &sol.statics)?;
                let worst = errors
                    .iter()
                    .map(refine::IntervalError::discretisation)
                    .fold(0.0, f64::max);
                if let Some(st) = stages.last_mut() {
                    st.mesh_error = Some(worst);
                }
                if pass == 0 && n_step > n {
                    phase = Phase::Nlp;
                    Some(crate::Mesh::uniform(n_step))
                } else if pass > opts.mesh_passes || (report.verified && worst <= opts.mesh_tol) {
                    None
                } else if report.verified {
                    // Verified: refine to the mesh tolerance.
                    let rule = refine::RefineRule {
                        defect: opts.mesh_tol,
                        violation: 0.5 * opts.verify.constraint,
                        max_intervals: 4000,
                    };
                    refine::refined(ph, &errors, &rule)
                } else {
                    let fails = |k: fn(&CheckKind) -> bool| report.failures().any(|c| k(&c.kind));
                    let bounds = fails(|k| {
                        matches!(
                            k,
                            CheckKind::StateBound { .. }
                                | CheckKind::ControlBound { .. }
                                | CheckKind::Path { .. }
                        )
                    });
                    let dynamics = fails(|k| {
                        matches!(
                            k,
                            CheckKind::Dynamics | CheckKind::Achieved | CheckKind::Replayed { .. }
                        )
                    });
                    // An integral the controls miss by `m` times the
                    // objective's tolerance is a sum over the whole mesh:
                    // intervals down to `1/m` of the split threshold are
                    // split too (Rayleigh, trapezoidal: 10 passes of the
                    // worst quarter ended 3.1e-6 apart at 1603 intervals),
                    // as finely as fits. A final state missed is the
                    // switching intervals' error: split as before (Goddard,
                    // LGR, split everywhere, grew to 2438 intervals without
                    // verifying).
                    let m = report
                        .failures()
                        .filter(|c| c.kind == CheckKind::Achieved && !problem.integrals.is_empty())
                        .map(|c| c.value / c.hi.max(1e-300))
                        .fold(1.0, f64::max)
                        .min(64.0);
                    let mut defect = if dynamics || !bounds {
                        (0.1 * opts.verify.dynamics)
                            .min(0.25 * worst / m)
                            .max(1e-14)
                    } else {
                        f64::INFINITY
                    };
                    loop {
                        let rule = refine::RefineRule {
                            defect,
                            violation: 0.5 * opts.verify.constraint,
                            max_intervals: 4000,
                        };
                        let mesh = refine::refined(ph, &errors, &rule);
                        if mesh.is_some() || defect >= 0.25 * worst || defect.is_nan() {
                            break mesh;
                        }
                        defect *= 4.0;
                    }
                }
            }
            _ => None,
        };
        if opts.solve.verbose {
            eprintln!(
                "direct mesh pass {pass}: {} intervals, objective {:.9}, {}",
                sol.phases
                    .first()
                    .map_or(0, |p| p.interval_nodes.len().saturating_sub(1)),
                report.objective,
                if report.verified {
                    "verified"
                } else {
                    "not verified"
                }
            );
        }
        let prev = sol.clone();
        last = Some((sol, report));
        let Some(mesh) = next else { break };
        so.mesh = vec![mesh];
        // A converged answer on a finer mesh is close to the next one: the
        // interior point starts near its end of the barrier path instead
        // of walking it again from μ = 0.1.
        so.mu_init = converged.then_some(1e-6);
        so.guess = Guess::Solution(Box::new(prev));
        so.times_guess = None;
        so.statics_guess = None;
    }
    let (solution, report) = last.ok_or_else(|| {
        StrategyError::Unsupported(Unsupported("the direct strategy solved nothing".into()))
    })?;
    Ok(Outcome {
        solution,
        report,
        stages,
        timings,
    })
}

/// The direct strategy with no user guess: hints are read off the kernels,
/// a visiting order is searched on the obstacle-aware surrogate, and the
/// first stage starts from a trajectory along that order at
/// `speed_fraction` of the speed limit, on a uniform mesh of about one
/// interval per `step` time units (unless `opts.solve.mesh` is set).
/// Returns the outcome and the seeded order (`(family, member)` pairs).
pub fn solve_direct_seeded(
    problem: &Problem,
    opts: &DirectOptions,
    step: f64,
    speed_fraction: f64,
) -> Result<(Outcome, Vec<(usize, usize)>), StrategyError> {
    let hints = guess::infer_hints(problem)?;
    let mut opts = opts.clone();
    let mut order = Vec::new();
    let mut timings = Timings::default();
    if let Some(seed) = guess::seed(problem, &hints, speed_fraction) {
        timings = seed.timings;
        let t0 = problem.t0.0;
        opts.solve.guess = Guess::Function(seed.guess.clone());
        opts.solve.times_guess = Some(vec![(t0, t0 + seed.tf)]);
        if opts.solve.mesh.is_empty() {
            let n = (seed.tf / step.max(1e-9)).ceil().clamp(20.0, 4000.0) as usize;
            opts.solve.mesh = vec![crate::Mesh::uniform(n)];
        }
        order = seed.order;
    } else if opts.step.is_none() {
        opts.step = Some(step);
    }
    let mut out = solve_direct(problem, &opts)?;
    timings.merge(&out.timings);
    out.timings = timings;
    Ok((out, order))
}

/// Direct polish of a (sequenced) answer: the single-phase smoothed model
/// of the direct strategy started from `from`'s trajectory (all its phases
/// read as one time line), at the last smoothing width of `opts` only (the
/// start is already feasible for the exact functionals), on a uniform mesh
/// with as many intervals as `from` had nodes. Unlike the phased problem it
/// does not fix which visit happens in which phase, so it may split a
/// dwell across passes or shorten a visit the exact `T` does not need.
/// Returns the direct outcome; the caller keeps whichever answer is better.
pub fn polish_direct(
    problem: &Problem,
    from: &Solution,
    opts: &DirectOptions,
) -> Result<Outcome, StrategyError> {
    let phases = from.phases.clone();
    let (Some(first), Some(last)) = (phases.first(), phases.last()) else {
        return Err(Unsupported("the direct polish needs a solution with phases".into()).into());
    };
    let (t0, tf) = (first.t0, last.tf);
    let nodes: usize = phases.iter().map(|p| p.t.len()).sum();
    let (nx, nu) = (problem.nx(), problem.nu());
    let g: crate::GuessFn = std::sync::Arc::new(move |_, t: f64| {
        let k = phases
            .iter()
            .position(|p| t <= p.tf)
            .unwrap_or(phases.len() - 1);
        let (mut x, mut u) = phases[k].interpolate(t);
        x.resize(nx, 0.0);
        u.resize(nu, 0.0);
        (x, u)
    });
    let mut o = opts.clone();
    o.solve.guess = Guess::Function(g);
    o.solve.times_guess = Some(vec![(t0, tf)]);
    o.solve.statics_guess = Some(from.statics.clone());
    o.solve.mesh = vec![crate::Mesh::uniform(nodes.clamp(20, 4000))];
    if let Some(&w) = opts.widths.last() {
        o.widths = vec![w];
    }
    solve_direct(problem, &o)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::ad::Scalar;
    use crate::kernel_ad::{AdFn, AdKernel};
    use crate::tgraph::*;
    use crate::Mesh;
    use std::sync::Arc;

    struct Dyn;
    impl AdFn for Dyn {
        fn nin(&self) -> usize {
            5
        }
        fn nparam(&self) -> usize {
            0
        }
        fn nout(&self) -> usize {
            2
        }
        fn eval<S: Scalar>(&self, v: &[S], _: &[f64], o: &mut [S]) {
            o[0] = v[2];
            o[1] = v[3];
        }
    }
    struct Pos;
    impl AdFn for Pos {
        fn nin(&self) -> usize {
            5
        }
        fn nparam(&self) -> usize {
            0
        }
        fn nout(&self) -> usize {
            2
        }
        fn eval<S: Scalar>(&self, v: &[S], _: &[f64], o: &mut [S]) {
            o[0] = v[0];
            o[1] = v[1];
        }
    }
    struct Disk;
    impl AdFn for Disk {
        fn nin(&self) -> usize {
            5
        }
        fn nparam(&self) -> usize {
            3
        }
        fn nout(&self) -> usize {
            1
        }
        fn eval<S: Scalar>(&self, v: &[S], p: &[f64], o: &mut [S]) {
            o[0] = ((v[0] - p[0]).sq() + (v[1] - p[1]).sq()) / (p[2] * p[2]) - 1.0;
        }
    }
    /// e = [t0, x1, x2, tf, x1, x2, T] → [tf - t0; x(t0); x(tf); T - tau].
    struct End;
    impl AdFn for End {
        fn nin(&self) -> usize {
            7
        }
        fn nparam(&self) -> usize {
            1
        }
        fn nout(&self) -> usize {
            6
        }
        fn eval<S: Scalar>(&self, e: &[S], p: &[f64], o: &mut [S]) {
            o[0] = e[3] - e[0];
            o[1] = e[1];
            o[2] = e[2];
            o[3] = e[4];
            o[4] = e[5];
            o[5] = e[6] - p[0];
        }
    }

    pub(crate) fn b<F: AdFn + 'static>(f: F, params: Vec<f64>) -> Bound {
        Bound {
            kernel: Arc::new(AdKernel(f)),
            params,
        }
    }
    pub(crate) fn var(name: &str, lo: f64, hi: f64) -> Var {
        Var {
            name: name.into(),
            lo,
            hi,
        }
    }

    /// Fast TSP with one dwell: single integrator `x' = w`, `|w_i| <= 1`,
    /// start and end at the origin, `T[C] >= 1` in the disk of radius 0.5
    /// centred at (2, 0). The optimum is `tf = 1.5 + 1 + 1.5 = 4`.
    pub(crate) fn one_city() -> Problem {
        Problem {
            name: "one_city".into(),
            states: vec![var("x1", -10.0, 10.0), var("x2", -10.0, 10.0)],
            controls: vec![var("w1", -1.0, 1.0), var("w2", -1.0, 1.0)],
            statics: vec![],
            t0: (0.0, 0.0),
            tf: (0.0, 20.0),
            dynamics: b(Dyn, vec![]),
            path: vec![],
            label: LabelMap::Explicit(b(Pos, vec![])),
            label_names: vec!["l1".into(), "l2".into()],
            sets: vec![SetFamily {
                name: "C".into(),
                role: SetRole::City,
                phi: Arc::new(AdKernel(Disk)),
                members: vec![Member {
                    shape: None,
                    index: 1,
                    params: vec![2.0, 0.0, 0.5],
                    window: None,
                    geometry: Some(Geometry::Ellipse {
                        center: [2.0, 0.0],
                        axes: [0.5, 0.5],
                        angle: 0.0,
                    }),
                }],
                coords: vec![0, 1],
                singleton: false,
            }],
            functionals: vec![Functional {
                name: "T[C[1]]".into(),
                kind: FunctionalKind::TimeOnTask,
                family: 0,
                member: 0,
            }],
            integrals: vec![],
            endpoint: Endpoint {
                f: b(End, vec![1.0]),
                lo: vec![0.0, 0.0, 0.0, 0.0, 0.0],
                hi: vec![0.0, 0.0, 0.0, 0.0, f64::INFINITY],
                names: vec![
                    "x1(t0) = 0".into(),
                    "x2(t0) = 0".into(),
                    "x1(tf) = 0".into(),
                    "x2(tf) = 0".into(),
                    "T[C[1]] >= 1".into(),
                ],
            },
            hints: Hints::default(),
        }
    }

    /// A return rate `r = x1·x2 + t`.
    pub(crate) struct Rate;
    impl AdFn for Rate {
        fn nin(&self) -> usize {
            5
        }
        fn nparam(&self) -> usize {
            0
        }
        fn nout(&self) -> usize {
            1
        }
        fn eval<S: Scalar>(&self, v: &[S], _: &[f64], o: &mut [S]) {
            o[0] = v[0] * v[1] + v[4];
        }
    }

    #[test]
    fn direct_model_derivatives_match_finite_differences() {
        // Plain time-on-task, and a windowed return functional (exercises
        // the rate and window factors of the product rule).
        let mut windowed = one_city();
        windowed.sets[0].members[0].window = Some((0.5, 2.0));
        windowed.functionals[0].kind = FunctionalKind::Return(b(Rate, vec![]));
        for p in [one_city(), windowed] {
            check_direct_derivatives(&p);
        }
    }

    fn check_direct_derivatives(p: &Problem) {
        let mut m = DirectModel::new(p, 0.1).unwrap();
        m.window_eps = 0.3;
        let v = [1.7, 0.2, 0.3, -0.4, 1.1];
        let nc = 3;
        let jp = crate::Model::continuous_jac_pattern(&m, 0);
        let mut jv = vec![0.0; jp.nnz()];
        crate::Model::continuous_jac(&m, 0, &v, &mut jv).unwrap();
        let h = 1e-6;
        for (k, (&r, &c)) in jp.rows.iter().zip(&jp.cols).enumerate() {
            let (mut a, mut bb) = (v, v);
            a[c] += h;
            bb[c] -= h;
            let (mut oa, mut ob) = (vec![0.0; nc], vec![0.0; nc]);
            crate::Model::continuous(&m, 0, &a, &mut oa).unwrap();
            crate::Model::continuous(&m, 0, &bb, &mut ob).unwrap();
            let fd = (oa[r] - ob[r]) / (2.0 * h);
            assert!(
                (fd - jv[k]).abs() < 1e-6 * (1.0 + fd.abs()),
                "J[{r},{c}] {} vs {fd}",
                jv[k]
            );
        }
        // Hessian of λ·c against differences of λ·J.
        let lam = [0.3, -0.7, 1.3];
        let hp = crate::Model::continuous_hess_pattern(&m, 0);
        let mut hv = vec![0.0; hp.nnz()];
        crate::Model::continuous_hess(&m, 0, &v, &lam, &mut hv).unwrap();
        let lj = |x: &[f64]| {
            let mut jv = vec![0.0; jp.nnz()];
            crate::Model::continuous_jac(&m, 0, x, &mut jv).unwrap();
            let mut g = [0.0; 5];
            for (k, (&r, &c)) in jp.rows.iter().zip(&jp.cols).enumerate() {
                g[c] += lam[r] * jv[k];
            }
            g
        };
        for (k, (&r, &c)) in hp.rows.iter().zip(&hp.cols).enumerate() {
            let (mut a, mut bb) = (v, v);
            a[c] += h;
            bb[c] -= h;
            let fd = (lj(&a)[r] - lj(&bb)[r]) / (2.0 * h);
            assert!(
                (fd - hv[k]).abs() < 1e-5 * (1.0 + fd.abs()),
                "H[{r},{c}] {} vs {fd}",
                hv[k]
            );
        }
    }

    #[test]
    fn direct_strategy_solves_a_one_city_dwell_and_verifies_exactly() {
        let p = one_city();
        let mut opts = DirectOptions::default();
        opts.solve.mesh = vec![Mesh::uniform(80)];
        opts.solve.scheme = crate::Scheme::Trapezoidal;
        opts.solve.times_guess = Some(vec![(0.0, 5.0)]);
        opts.solve.guess = Guess::Function(Arc::new(|_, t: f64| {
            let s = 1.0 - (1.0 - 2.0 * t / 5.0).abs();
            let w = if t < 2.5 { 0.8 } else { -0.8 };
            (vec![2.0 * s, 0.0], vec![w, 0.0])
        }));
        let out = solve_direct(&p, &opts).unwrap();
        let tf = out.solution.phases[0].tf;
        let names: Vec<_> = out.report.failures().collect();
        assert!(
            out.report.verified,
            "stages {:?}, failures {names:?}",
            out.stages
        );
        assert!(
            (tf - 4.0).abs() < 1e-3,
            "tf = {tf}, stages {:?}",
            out.stages
        );
        assert!(out.report.functionals[0] >= 1.0 - 1e-6);
        eprintln!("one-city direct: tf = {tf}, stages = {}", out.stages.len());
    }

    #[test]
    fn hints_are_read_off_the_kernels() {
        let h = guess::infer_hints(&one_city()).unwrap();
        assert_eq!(h.position, Some([0, 1]));
        assert_eq!(h.velocity, None);
        assert_eq!(h.position_rate, Some([0, 1]));
        assert_eq!(h.start, Some([0.0, 0.0]));
        assert_eq!(h.end, Some([0.0, 0.0]));
        assert_eq!(h.lower_bounds, vec![Some(1.0)]);
        let s = h.max_speed.unwrap();
        assert!((s - 1.0).abs() < 1e-9, "{s}");
    }

    #[test]
    fn seeded_direct_strategy_needs_no_user_guess() {
        let p = one_city();
        let mut opts = DirectOptions::default();
        opts.solve.scheme = crate::Scheme::Trapezoidal;
        let (out, order) = solve_direct_seeded(&p, &opts, 0.05, 0.7).unwrap();
        assert_eq!(order, vec![(0, 0)]);
        let tf = out.solution.phases[0].tf;
        assert!(
            out.report.verified,
            "{:?}",
            out.report.failures().collect::<Vec<_>>()
        );
        assert!((tf - 4.0).abs() < 1e-3, "tf = {tf}");
    }
}
