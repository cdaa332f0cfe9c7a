//! The whole solve pipeline behind every front door: `tgxc solve`, the
//! binary of a crate written by `tgxc build`, and users of the `tgraph!`
//! macro all call [`solve`] with the same [`Options::default`].
//!
//! ```text
//! Job { problem, judge } ─► presolve (infeasibility provable from the data)
//!                        ─► strategy choice (sequenced with city geometry, else direct)
//!                        ─► strategy (order, guess, NLP stages, repairs, exact verification)
//!                        ─► order moves (--improve) ─► direct polish (--polish)
//!                        ─► judge against the model as written (reformulated jobs)
//!                        ─► Report { verdict, exit code, solution, verification }
//! ```
//!
//! A front end builds the [`Job`]: the problem to solve and, when that is a
//! reformulation of the model (the epigraph form of a nonsmooth running
//! cost, whose auxiliary controls come after the model's), the problem of
//! the model as written, against which the answer is judged. The CLI builds
//! both with the tape backend; generated code with `job(&data)`.
//!
//! Exit codes ([`Report::exit_code`], [`Error::exit_code`]) are the table
//! of `tgxc solve --help` and the README:
//!
//! | code | meaning |
//! |---|---|
//! | 0 | the NLP converged (optimal / acceptable) and the exact verification passed |
//! | 1 | model, data or file error (nothing solved) |
//! | 2 | usage error |
//! | 3 | finished without a verified answer (infeasible, failed checks; presolve infeasibility) |
//! | 4 | the solve stopped with an error (unsupported construct, evaluation error) |
//! | 5 | a verified answer from an iteration or time limit: feasible, not shown optimal |
//! | 6 | the objective diverges: the problem looks unbounded |

use std::time::{Duration, Instant};

use crate::model::EvalError;
use crate::output::{failure_summary, status_str, write_all, OutputError, RunInfo, Written};
use crate::strategy::guess::infer_hints;
use crate::strategy::moves::{improve_order, MoveLimits, MoveLog};
use crate::strategy::sequenced::{solve_sequenced, SequencedOptions};
use crate::strategy::{
    converged, polish_direct, solve_direct_seeded, DirectOptions, Outcome, Phase, StrategyError,
    Timings,
};
use crate::tgraph::Problem;
use crate::verify::{verify, SolutionTrajectory, Tolerances};
use crate::{Algorithm, LineSearch, Scheme, Solution};

mod front;
mod presolve;
pub use front::{
    binary_main, binary_run, finish, parse_binary_args, progress_lines, BinaryArgs, BINARY_USAGE,
    PROGRESS_EVERY,
};
pub use presolve::presolve;

/// Mesh step of every front door: about one collocation interval per this
/// many time units.
pub const DEFAULT_STEP: f64 = 0.25;

/// Default wall-clock limit of the sequenced strategy (order search,
/// stages and repairs; `--improve` has its own budget).
pub const DEFAULT_TIME_LIMIT_SEQUENCED: Duration = Duration::from_secs(300);

/// Default wall-clock limit of the direct strategy (every stage and mesh
/// pass).
pub const DEFAULT_TIME_LIMIT_DIRECT: Duration = Duration::from_secs(120);

/// Fraction of the speed limit of the direct strategy's seeded guess.
const DIRECT_SPEED_FRACTION: f64 = 0.7;

/// Objective magnitude beyond which an unconverged solve is reported as
/// diverging (an unbounded problem) rather than as a limit reached.
pub const DIVERGENCE: f64 = 1e8;

/// Whether and how long the sequenced strategy re-solves neighbouring
/// visiting orders after its first verified route
/// ([`crate::strategy::moves`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Improve {
    /// No order moves.
    Off,
    /// The default: first-improvement moves within
    /// [`crate::strategy::moves::AUTO_ITERATION_FACTOR`] times the first
    /// solve's NLP iterations, stopping after
    /// [`crate::strategy::moves::AUTO_STALE_MOVES`] re-solves in a row
    /// without improvement; not when the order is given, nor for fewer
    /// than 2 visits; whole re-solves of neighbours up to
    /// [`crate::strategy::moves::AUTO_MAX_VISITS`] visits; above, the
    /// seed's alternative first orders and, where the problem allows it
    /// ([`crate::strategy::window`]), neighbours that change at most
    /// [`crate::strategy::window::WINDOW_MAX`] consecutive visits,
    /// re-solved as a window of the route.
    #[default]
    Auto,
    /// A wall-clock budget (`--improve S`).
    Budget(Duration),
}

/// Which T-graph strategy solves the problem.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Strategy {
    /// Sequenced when the model has city geometry and a position, else direct.
    #[default]
    Auto,
    /// The paper's single-phase formulation with smoothed indicators.
    Direct,
    /// Visiting order, then one phase per travel leg and per dwell.
    Sequenced,
}

impl Strategy {
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Auto => "auto",
            Strategy::Direct => "direct",
            Strategy::Sequenced => "sequenced",
        }
    }
}

/// Options of [`solve`]; the defaults are those of every front door.
#[derive(Clone, Debug)]
pub struct Options {
    pub strategy: Strategy,
    /// Mesh step in time units (about one interval per step).
    pub step: f64,
    /// Collocation scheme; `None`: piecewise-constant controls, except for
    /// the direct strategy with set functionals (trapezoidal; see
    /// [`default_direct_scheme`]).
    pub scheme: Option<Scheme>,
    pub line_search: LineSearch,
    pub algorithm: Algorithm,
    /// Wall-clock limit of the strategy; `None`: the strategy's default
    /// ([`DEFAULT_TIME_LIMIT_SEQUENCED`], [`DEFAULT_TIME_LIMIT_DIRECT`]).
    /// At the limit the best answer so far is kept, with an honest verdict.
    pub time_limit: Option<Duration>,
    /// Re-solving neighbouring visiting orders after the first verified
    /// route (sequenced strategy, [`Improve`]).
    pub improve: Improve,
    /// Polish a verified sequenced answer with the direct strategy.
    pub polish: bool,
    /// Print the NLP iteration log (standard error).
    pub verbose: bool,
    /// Tolerances of the exact verification.
    pub verify: Tolerances,
    /// Mesh tolerance of the direct strategy on problems without set
    /// functionals: the largest relative ODE defect or integral quadrature
    /// error of a mesh interval
    /// ([`crate::strategy::DEFAULT_MESH_TOL`]).
    pub mesh_tol: f64,
    /// Called after every NLP iteration of every stage (progress lines).
    pub progress: Option<crate::Progress>,
    /// The visiting order of the sequenced strategy, `(family, member)`
    /// pairs; `None`: searched.
    pub order: Option<Vec<(usize, usize)>>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            strategy: Strategy::Auto,
            step: DEFAULT_STEP,
            scheme: None,
            line_search: LineSearch::Filter,
            algorithm: Algorithm::Auto,
            time_limit: None,
            improve: Improve::Auto,
            polish: false,
            verbose: false,
            verify: Tolerances::default(),
            mesh_tol: crate::strategy::DEFAULT_MESH_TOL,
            progress: None,
            order: None,
        }
    }
}

pub use tgx_problem::Job;

/// How a solve ended, for the summary and the exit code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Converged and verified (exit 0).
    Solved,
    /// Not verified (exit 3).
    NotVerified,
    /// Verified, but the NLP stopped at an iteration or time limit (exit 5).
    Limit,
    /// The objective diverges (exit 6).
    Unbounded,
}

impl Verdict {
    pub fn exit_code(self) -> u8 {
        match self {
            Verdict::Solved => 0,
            Verdict::NotVerified => 3,
            Verdict::Limit => 5,
            Verdict::Unbounded => 6,
        }
    }
}

/// Why [`solve`] produced no answer.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Infeasible before solving, with the reason naming the data.
    #[error("infeasible before solving: {0}")]
    Infeasible(String),
    #[error("the solve stopped: {0}")]
    Strategy(#[from] StrategyError),
    #[error("cannot verify the solution: {0}")]
    Verify(#[from] EvalError),
}

impl Error {
    /// 3 for a presolve infeasibility, 4 for a solve that stopped.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Infeasible(_) => 3,
            Error::Strategy(_) | Error::Verify(_) => 4,
        }
    }
}

/// The direct polish of a sequenced answer (`Options::polish`).
#[derive(Clone, Debug)]
pub struct Polish {
    /// Exact objective of the polished answer (`None`: the polish failed,
    /// with `error`).
    pub objective: Option<f64>,
    pub verified: bool,
    pub secs: f64,
    /// The polished answer replaced the sequenced one.
    pub kept: bool,
    pub error: Option<String>,
    /// Exact objective of the sequenced answer.
    pub sequenced_objective: f64,
}

/// The Hermite–Simpson re-solve of a verified piecewise-constant answer
/// (`Report::scheme_trial`).
#[derive(Clone, Debug)]
pub struct SchemeTrial {
    pub scheme: Scheme,
    /// Exact objective of the re-solve (`None`: it failed, with `error`).
    pub objective: Option<f64>,
    pub verified: bool,
    pub secs: f64,
    /// The re-solve replaced the piecewise-constant answer.
    pub kept: bool,
    pub error: Option<String>,
    /// Exact objective of the piecewise-constant answer.
    pub first_objective: f64,
}

/// The answer of a reformulated job judged against the model as written.
#[derive(Clone, Debug)]
pub struct Judged {
    /// The solution without the auxiliary controls.
    pub solution: Solution,
    pub report: crate::verify::Report,
}

/// What [`solve`] found.
#[derive(Clone, Debug)]
pub struct Report {
    /// The strategy that ran (never `Auto`).
    pub strategy: Strategy,
    /// The strategy's outcome on [`Job::problem`].
    pub outcome: Outcome,
    /// The visiting order solved, `(family, member)`.
    pub order: Vec<(usize, usize)>,
    /// With a reformulated job: the answer judged on the model as written.
    pub judged: Option<Judged>,
    /// Order moves (`Options::improve`).
    pub moves: Option<(MoveLog, MoveLimits)>,
    pub polish: Option<Polish>,
    /// The Hermite–Simpson re-solve of a default (piecewise-constant)
    /// direct answer ([`second_scheme`]).
    pub scheme_trial: Option<SchemeTrial>,
    pub wall: Duration,
    /// Where [`Report::wall`] went: presolve, the strategy's phases (of
    /// the first solve; `--improve` and `--polish` are one phase each),
    /// the judgement.
    pub timings: Timings,
    pub verdict: Verdict,
    /// Why the answer is not a converged, verified one (`None` when it is).
    pub message: Option<String>,
}

impl Report {
    /// The problem the reported answer is judged on.
    pub fn problem<'a>(&self, job: &'a Job) -> &'a Problem {
        match (&self.judged, &job.judge) {
            (Some(_), Some(p)) => p,
            _ => &job.problem,
        }
    }

    /// The reported solution (without auxiliary controls).
    pub fn solution(&self) -> &Solution {
        self.judged
            .as_ref()
            .map_or(&self.outcome.solution, |j| &j.solution)
    }

    /// The exact verification of the reported solution.
    pub fn verification(&self) -> &crate::verify::Report {
        self.judged
            .as_ref()
            .map_or(&self.outcome.report, |j| &j.report)
    }

    /// The exact objective in the model's sense (negated back for
    /// maximisation).
    pub fn objective(&self, job: &Job) -> f64 {
        let j = self.verification().objective;
        if job.maximize {
            -j
        } else {
            j
        }
    }

    pub fn exit_code(&self) -> u8 {
        self.verdict.exit_code()
    }

    /// NLP iterations over all stages.
    pub fn iterations(&self) -> usize {
        self.outcome.stages.iter().map(|s| s.iterations).sum()
    }

    /// The order as `name[index]` per visit.
    pub fn order_names(&self, job: &Job) -> Vec<String> {
        let p = self.problem(job);
        self.order
            .iter()
            .map(|&(f, m)| p.member_name(f, m))
            .collect()
    }

    /// The one-line summary: problem, verdict, strategy, NLP status,
    /// objective, times, iterations, wall.
    pub fn summary(&self, job: &Job) -> String {
        let sol = self.solution();
        let tf = sol.phases.last().map_or(f64::NAN, |p| p.tf);
        let t0 = sol.phases.first().map_or(f64::NAN, |p| p.t0);
        let verdict = match self.verdict {
            Verdict::Solved => "verified",
            Verdict::NotVerified => "NOT verified",
            Verdict::Limit => "verified but NOT converged",
            Verdict::Unbounded => "DIVERGING",
        };
        format!(
            "{}: {verdict} ({} strategy, NLP status {}), objective {:.9}, t0 = {t0}, tf = {tf:.9}, {} NLP iterations in {} stage(s), {:.2} s",
            self.problem(job).name,
            self.strategy.name(),
            status_str(sol.status),
            self.objective(job),
            self.iterations(),
            self.outcome.stages.len(),
            self.wall.as_secs_f64()
        )
    }

    /// The `--log` line of where the time went: [`Report::timings`] plus
    /// `write` (the time the files took), against the wall time with the
    /// files written; the unmeasured rest is `other`.
    pub fn time_line(&self, write: Duration) -> String {
        let mut t = self.timings;
        t.add(Phase::Write, write);
        t.line(self.wall + write)
    }

    /// Writes `solution.json`, `trajectory.csv` and `route.svg` into `dir`.
    pub fn write(&self, job: &Job, dir: &std::path::Path) -> Result<Written, OutputError> {
        let info = RunInfo {
            strategy: self.strategy.name(),
            order: &self.order,
            wall_s: self.wall.as_secs_f64(),
            iterations: self.iterations(),
            stages: &self.outcome.stages,
            message: self.message.clone(),
            maximize: job.maximize,
            timings: self.timings,
        };
        write_all(
            dir,
            self.problem(job),
            self.solution(),
            self.verification(),
            &info,
        )
    }
}

/// Whether an unconverged answer's objective or variables have run away.
fn diverging(sol: &Solution, objective: f64) -> bool {
    if converged(sol.status) {
        return false;
    }
    let big = |x: f64| !x.is_finite() || x.abs() > DIVERGENCE;
    big(objective)
        || big(sol.objective)
        || sol.phases.iter().any(|p| big(p.tf) || big(p.t0))
        || sol.statics.iter().any(|&v| big(v))
}

/// Solves a job: presolve, strategy, order moves, polish, judgement,
/// verdict. `Err` only when there is no answer at all (presolve
/// infeasibility, a strategy that stopped); every finished solve is a
/// [`Report`] with an honest verdict and the best iterate.
pub fn solve(job: &Job, opts: &Options) -> Result<Report, Error> {
    let problem = &job.problem;
    let start = Instant::now();
    let mut timings = Timings::default();
    let hints = infer_hints(problem).ok();
    if let Some(h) = &hints {
        if let Some(why) = presolve(problem, h) {
            return Err(Error::Infeasible(why));
        }
    }
    // A position in the plane, or cities of another dimension whose
    // coordinates are states (strategy::space).
    let has_geometry = match crate::strategy::space::dimension(problem) {
        Some(d) => matches!(crate::strategy::space::infer(problem, d), Ok(Some(_))),
        None => hints.as_ref().is_some_and(|h| h.position.is_some()),
    };
    timings.since(Phase::Presolve, start);
    let strategy = match opts.strategy {
        Strategy::Auto if has_geometry => Strategy::Sequenced,
        Strategy::Auto => Strategy::Direct,
        s => s,
    };
    let mut moves = None;
    let mut polish = None;
    let mut scheme_trial = None;
    let (outcome, order) = match strategy {
        Strategy::Sequenced | Strategy::Auto => {
            let mut o = SequencedOptions {
                step: opts.step,
                time_limit: Some(opts.time_limit.unwrap_or(DEFAULT_TIME_LIMIT_SEQUENCED)),
                verify: opts.verify.clone(),
                order: opts.order.clone(),
                ..SequencedOptions::default()
            };
            o.solve.verbose = opts.verbose;
            o.solve.progress = opts.progress.clone();
            if let Some(s) = opts.scheme {
                o.solve.scheme = s;
            }
            o.solve.line_search = opts.line_search;
            o.solve.algorithm = opts.algorithm;
            let mut r = solve_sequenced(problem, &o)?;
            timings.merge(&r.outcome.timings);
            let limits = match opts.improve {
                Improve::Budget(b) if !b.is_zero() => Some(MoveLimits::seconds(b)),
                // A fixed order is the user's: not searched around.
                Improve::Auto
                    if opts.order.is_none()
                        && r.order.len() >= 2
                        && (r.order.len() <= crate::strategy::moves::AUTO_MAX_VISITS
                            || !r.alternatives.is_empty()
                            || crate::strategy::window::eligible(problem).is_some()) =>
                {
                    let first: usize = r.outcome.stages.iter().map(|s| s.iterations).sum();
                    let limit = opts.time_limit.unwrap_or(DEFAULT_TIME_LIMIT_SEQUENCED);
                    Some(MoveLimits::auto(
                        first,
                        r.order.len(),
                        limit.saturating_sub(start.elapsed()),
                    ))
                }
                _ => None,
            };
            if let Some(limits) = limits {
                let t = Instant::now();
                let (better, log) = improve_order(problem, &o, r, &limits)?;
                timings.since(Phase::Improve, t);
                moves = Some((log, limits));
                r = better;
            }
            let mut out = r.outcome;
            if opts.polish && out.report.verified {
                let t = Instant::now();
                let (o, p) = polish_answer(problem, out, opts);
                timings.since(Phase::Polish, t);
                out = o;
                polish = Some(p);
            }
            (out, r.order)
        }
        Strategy::Direct => {
            let scheme = opts
                .scheme
                .unwrap_or_else(|| default_direct_scheme(problem));
            let o = direct_options(opts, scheme);
            let (mut out, order) =
                solve_direct_seeded(problem, &o, opts.step, DIRECT_SPEED_FRACTION)?;
            timings.merge(&out.timings);
            if opts.scheme.is_none() && scheme == Scheme::PiecewiseConstant && out.report.verified {
                let t = Instant::now();
                let (o2, trial) = second_scheme(problem, out, opts, start.elapsed());
                timings.since(Phase::Polish, t);
                out = o2;
                scheme_trial = Some(trial);
            }
            (out, order)
        }
    };
    let judged = match &job.judge {
        Some(orig) => {
            let t = Instant::now();
            let solution = strip_controls(&outcome.solution, orig.nu());
            let report = verify(
                orig,
                &SolutionTrajectory {
                    solution: &solution,
                },
                &opts.verify,
            );
            timings.since(Phase::Judge, t);
            Some(Judged {
                solution,
                report: report?,
            })
        }
        None => None,
    };
    let mut report = Report {
        strategy,
        outcome,
        order,
        judged,
        moves,
        polish,
        scheme_trial,
        wall: start.elapsed(),
        timings,
        verdict: Verdict::NotVerified,
        message: None,
    };
    let sense = if job.maximize { -1.0 } else { 1.0 };
    let (verdict, mut message) = judge_verdict(report.solution(), report.verification(), sense);
    if let (Some(m), Some(h)) = (message.as_mut(), &hints) {
        let notes = [
            window_miss_note(problem, h, &report.order),
            standstill_note(problem, h),
        ];
        for why in notes.into_iter().flatten() {
            m.push_str("; ");
            m.push_str(&why);
        }
    }
    report.verdict = verdict;
    report.message = message;
    Ok(report)
}

/// Why an order cannot be flown, when its schedule proves a window missed
/// ([`crate::strategy::timed::Schedule::window_miss`]).
fn window_miss_note(
    problem: &Problem,
    hints: &crate::tgraph::Hints,
    order: &[(usize, usize)],
) -> Option<String> {
    let s = crate::strategy::timed::Schedule::of(problem, hints)?;
    let ((f, m), miss) = s.window_miss(order)?;
    Some(format!(
        "the order cannot meet the window of {}: its dwell ends at least {miss:.3} s after the window closes, even flying straight at the speed limit {:.3} (the order search found no order that meets every window; the data may have none)",
        problem.sets[f].member_name(m),
        s.speed()
    ))
}

/// Why a vehicle may not get anywhere: its speed (the position's rates)
/// admits no motion along the axes and diagonals
/// ([`crate::strategy::guess::cannot_move`]).
fn standstill_note(problem: &Problem, hints: &crate::tgraph::Hints) -> Option<String> {
    let nx = problem.nx();
    let cols = crate::strategy::probe::speed_cols(problem, hints)?;
    let probe = crate::strategy::guess::probe_point(problem);
    if !crate::strategy::probe::cannot_move(problem, &cols, &probe) {
        return None;
    }
    let names: Vec<&str> = cols
        .iter()
        .map(|&c| match c < nx {
            true => problem.states[c].name.as_str(),
            false => problem.controls[c - nx].name.as_str(),
        })
        .collect();
    Some(format!(
        "the bounds and path constraints on ({}) allow no motion along some direction (a speed bound of 0?): the vehicle may not be able to leave its start",
        names.join(", ")
    ))
}

/// The verdict and the message of an answer; `sense` is -1 for a
/// maximised model (the message's objectives in the model's sense, as the
/// summary line prints them).
fn judge_verdict(
    sol: &Solution,
    rep: &crate::verify::Report,
    sense: f64,
) -> (Verdict, Option<String>) {
    let status = status_str(sol.status);
    if diverging(sol, rep.objective) {
        return (
            Verdict::Unbounded,
            Some(format!(
                "the objective diverges (exact objective {:e}, NLP objective {:e}, status {status}): the problem looks unbounded; bound the variables the objective drives",
                sense * rep.objective,
                sense * sol.objective
            )),
        );
    }
    match (rep.verified, converged(sol.status)) {
        (true, true) => (Verdict::Solved, None),
        (true, false) => (
            Verdict::Limit,
            Some(format!(
                "the solver stopped with status {status} before converging: the answer is feasible and verified, but not shown to be optimal"
            )),
        ),
        (false, c) => {
            let f = failure_summary(rep).unwrap_or_else(|| "not verified".into());
            let m = if c {
                f
            } else {
                format!("the solver stopped with status {status}; {f}")
            };
            (Verdict::NotVerified, Some(m))
        }
    }
}

/// Options of the direct strategy from the pipeline's.
/// The direct strategy's scheme when the user names none: piecewise-constant
/// controls for a problem without set functionals (a textbook optimal
/// control problem): the zero-order hold a vehicle executes, with no
/// interpolant between the nodes for the NLP to exploit. Trapezoidal
/// controls were the default until catalyst mixing (a singular arc) and
/// the hanging chain (an integral constraint) showed the interior point
/// using the trapezoidal rule's blind spot, a control alternating from node
/// to node, to reach objectives the controls do not achieve (exit 3 after
/// ten refinement passes); piecewise-constant verifies both at their
/// optima. The smoothed set functionals keep the trapezoidal rule.
pub fn default_direct_scheme(problem: &Problem) -> Scheme {
    if problem.functionals.is_empty() {
        Scheme::PiecewiseConstant
    } else {
        Scheme::Trapezoidal
    }
}

fn direct_options(opts: &Options, scheme: Scheme) -> DirectOptions {
    let mut o = DirectOptions::default();
    o.solve.verbose = opts.verbose;
    o.solve.progress = opts.progress.clone();
    o.solve.scheme = scheme;
    o.solve.line_search = opts.line_search;
    o.solve.algorithm = opts.algorithm;
    o.solve.time_limit = Some(opts.time_limit.unwrap_or(DEFAULT_TIME_LIMIT_DIRECT));
    o.verify = opts.verify.clone();
    o.mesh_tol = opts.mesh_tol;
    o
}

/// A verified default (piecewise-constant) direct answer re-solved with
/// Hermite–Simpson collocation from it, on its final mesh: a smooth
/// control (Bryson–Denham, the brachistochrone) is represented to fourth
/// order instead of first (Bryson–Denham 4.00347 → 4.0000000), while a
/// problem whose Hermite–Simpson transcription the interior point exploits
/// (catalyst mixing's singular arc, the hanging chain) fails the exact
/// check and keeps the piecewise-constant answer. Both objectives are
/// those the controls achieve (exact verification), so the comparison is
/// between two flyable controls. The re-solve gets the first answer's
/// time (at least 0.5 s) within the remaining time limit.
fn second_scheme(
    problem: &Problem,
    first: Outcome,
    opts: &Options,
    spent: Duration,
) -> (Outcome, SchemeTrial) {
    let scheme = Scheme::HermiteSimpson;
    let mut o = direct_options(opts, scheme);
    let limit = o.solve.time_limit.unwrap_or(Duration::MAX);
    let cap = first
        .stages
        .iter()
        .map(|s| s.wall)
        .sum::<Duration>()
        .max(Duration::from_millis(500));
    o.solve.time_limit = Some(cap.min(limit.saturating_sub(spent)));
    if let Some(ph) = first.solution.phases.first() {
        let span = ph.tf - ph.t0;
        let intervals: Vec<f64> = ph
            .interval_nodes
            .windows(2)
            .map(|w| (ph.t[w[1]] - ph.t[w[0]]) / span)
            .collect();
        if span > 0.0 && !intervals.is_empty() {
            o.solve.mesh = vec![crate::Mesh { intervals }];
        }
    }
    o.step = None;
    o.solve.guess = crate::Guess::Solution(Box::new(first.solution.clone()));
    o.solve.times_guess = None;
    o.solve.statics_guess = None;
    let t = Instant::now();
    let r = crate::strategy::solve_direct(problem, &o);
    let secs = t.elapsed().as_secs_f64();
    let first_objective = first.report.objective;
    match r {
        Ok(mut second) => {
            // A second answer stopped at a limit does not replace a
            // converged one (min-time harmonic oscillator: Hermite-Simpson
            // at its iteration limit, 3.14037 below the optimum pi, replaced
            // the converged 3.14175 and made the exit code 5).
            let kept = second.report.verified
                && (converged(second.solution.status) || !converged(first.solution.status))
                && second.report.objective
                    < first_objective - 1e-9 * first_objective.abs().max(1.0);
            let trial = SchemeTrial {
                scheme,
                objective: Some(second.report.objective),
                verified: second.report.verified,
                secs,
                kept,
                error: None,
                first_objective,
            };
            if kept {
                let mut timings = first.timings;
                timings.merge(&second.timings);
                second.timings = timings;
                let mut stages = first.stages;
                stages.append(&mut second.stages);
                second.stages = stages;
                (second, trial)
            } else {
                (first, trial)
            }
        }
        Err(e) => (
            first,
            SchemeTrial {
                scheme,
                objective: None,
                verified: false,
                secs,
                kept: false,
                error: Some(e.to_string()),
                first_objective,
            },
        ),
    }
}

/// The direct polish of a verified sequenced answer: kept when it verifies
/// with a smaller exact objective.
fn polish_answer(problem: &Problem, seq: Outcome, opts: &Options) -> (Outcome, Polish) {
    let o = direct_options(opts, Scheme::Trapezoidal);
    let t = Instant::now();
    let r = polish_direct(problem, &seq.solution, &o);
    let secs = t.elapsed().as_secs_f64();
    let sequenced_objective = seq.report.objective;
    match r {
        Ok(p) => {
            let kept = p.report.verified
                && p.report.objective
                    < seq.report.objective - 1e-9 * seq.report.objective.abs().max(1.0);
            let log = Polish {
                objective: Some(p.report.objective),
                verified: p.report.verified,
                secs,
                kept,
                error: None,
                sequenced_objective,
            };
            if kept {
                let mut stages = seq.stages;
                stages.extend(p.stages);
                (Outcome { stages, ..p }, log)
            } else {
                (seq, log)
            }
        }
        Err(e) => (
            seq,
            Polish {
                objective: None,
                verified: false,
                secs,
                kept: false,
                error: Some(e.to_string()),
                sequenced_objective,
            },
        ),
    }
}

/// `sol` with every control past the first `nu` dropped (the auxiliary
/// controls of a reformulation come after the model's).
fn strip_controls(sol: &Solution, nu: usize) -> Solution {
    let mut s = sol.clone();
    for p in &mut s.phases {
        for u in &mut p.u {
            u.truncate(nu);
        }
    }
    s
}

/// The lines a front end prints after the summary: the order moves, the
/// polish, the judgement of a reformulated job, the order.
pub fn detail_lines(job: &Job, r: &Report) -> Vec<String> {
    let mut out = Vec::new();
    if let Some((log, limits)) = &r.moves {
        for m in &log.improvements {
            out.push(format!(
                "order moves: objective {:.9} after {:.2} s",
                m.objective, m.at_s
            ));
        }
        out.push(format!(
            "order moves: {} neighbouring order(s) re-solved ({} as windows of the route) in {:.2} s ({} NLP iterations) of {}, {} verified, {} improvement(s); stopped: {}",
            log.tried,
            log.windows,
            log.secs,
            log.iterations,
            limits.describe(),
            log.verified,
            log.improvements.len(),
            log.stop.describe(limits)
        ));
    }
    if r.outcome.stages.iter().any(|s| s.mesh_error.is_some()) {
        for (k, s) in r.outcome.stages.iter().enumerate() {
            out.push(format!(
                "mesh pass {k}: {} intervals, largest discretisation error {}, objective {:.9} ({}), {:.3} s",
                s.intervals,
                s.mesh_error.map_or("-".to_string(), |e| format!("{e:.2e}")),
                s.exact_objective,
                if s.verified { "verified" } else { "not verified" },
                s.wall.as_secs_f64()
            ));
        }
    }
    if let Some(p) = &r.polish {
        out.push(match p.objective {
            None => format!(
                "direct polish: {}; sequenced answer kept",
                p.error.as_deref().unwrap_or("no answer")
            ),
            Some(obj) => format!(
                "direct polish: objective {obj:.9} ({}) vs sequenced {:.9}, {:.2} s: {}",
                if p.verified {
                    "verified"
                } else {
                    "NOT verified"
                },
                p.sequenced_objective,
                p.secs,
                if p.kept {
                    "kept"
                } else {
                    "sequenced answer kept"
                }
            ),
        });
    }
    if let Some(p) = &r.scheme_trial {
        let name = crate::discrete::scheme_str(p.scheme).replace('_', "-");
        // In the model's sense, as the summary line prints it.
        let sense = if job.maximize { -1.0 } else { 1.0 };
        out.push(match p.objective {
            None => format!(
                "{name} re-solve: {}; piecewise-constant answer kept",
                p.error.as_deref().unwrap_or("no answer")
            ),
            Some(obj) => {
                format!(
                "{name} re-solve: objective {:.9} ({}) vs piecewise-constant {:.9}, {:.2} s: {}",
                sense * obj,
                if p.verified { "verified" } else { "NOT verified" },
                sense * p.first_objective,
                p.secs,
                if p.kept { "kept" } else { "piecewise-constant answer kept" }
            )
            }
        });
    }
    if let Some(j) = &r.judged {
        out.push(format!(
            "reformulation: solved objective {:.9} ({}), objective of the model as written {:.9}",
            r.outcome.report.objective,
            if r.outcome.report.verified {
                "its problem verified"
            } else {
                "its problem NOT verified"
            },
            j.report.objective
        ));
    }
    // Informational: the Hamiltonian from the costate estimates (never
    // part of the verdict).
    out.push(crate::costate::summary_line(r.problem(job), r.solution()));
    let names = r.order_names(job);
    if !names.is_empty() {
        out.push(format!("order: {}", names.join(" -> ")));
    }
    out
}
