//! `tgxc solve MODEL --data DATA --out DIR`: check, build the problem with
//! the tape backend, solve with a strategy, verify exactly, write the
//! solution files.
//!
//! Exit codes: 0 for a verified solution, 3 for a finished solve without
//! one (the reason is printed), 1 for model or data errors.

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::ValueEnum;
use tgx_lang::driver;
use tgx_runtime::output::{status_str, write_all, RunInfo};
use tgx_runtime::strategy::moves::{improve_order, MoveLog};
use tgx_runtime::strategy::sequenced::{solve_sequenced, SequencedOptions};
use tgx_runtime::strategy::{polish_direct, solve_direct_seeded, DirectOptions, Outcome};
use tgx_runtime::tgraph::{FunctionalKind, Hints, Problem};
use tgx_runtime::verify::{verify, SolutionTrajectory, Tolerances};
use tgx_runtime::{Algorithm, LineSearch, Scheme, Solution, Status};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Strategy {
    /// The paper's single-phase formulation with smoothed indicators.
    Direct,
    /// Visiting order, then one phase per travel leg and per dwell.
    Sequenced,
    /// Sequenced when the model has city geometry and a position, else direct.
    Auto,
}

/// Step acceptance of `tgxc solve --line-search`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LineSearchArg {
    /// Filter line search (IPOPT's acceptance rules).
    Filter,
    /// Backtracking on the l1 merit function.
    Merit,
}

impl LineSearchArg {
    fn get(self) -> LineSearch {
        match self {
            LineSearchArg::Filter => LineSearch::Filter,
            LineSearchArg::Merit => LineSearch::Merit,
        }
    }
}

/// NLP algorithm of `tgxc solve --nlp`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum NlpArg {
    /// The interior point first, the SQP from the same start when its
    /// answer does not converge or fails the exact verification.
    Auto,
    /// SQP with clarabel QP subproblems.
    Sqp,
    /// Primal-dual interior point (IPOPT's algorithm), one sparse LDLᵀ
    /// factorisation per iteration.
    #[value(alias = "ipm")]
    InteriorPoint,
}

impl NlpArg {
    fn get(self) -> Algorithm {
        match self {
            NlpArg::Auto => Algorithm::Auto,
            NlpArg::Sqp => Algorithm::Sqp,
            NlpArg::InteriorPoint => Algorithm::InteriorPoint,
        }
    }
}

/// Collocation scheme of `tgxc solve --scheme`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SchemeArg {
    Trapezoidal,
    HermiteSimpson,
    /// Zero-order-hold controls (one per mesh interval): bang-bang controls
    /// keep their bounds between the nodes.
    #[value(alias = "zoh")]
    PiecewiseConstant,
}

impl SchemeArg {
    fn scheme(self) -> Scheme {
        match self {
            SchemeArg::Trapezoidal => Scheme::Trapezoidal,
            SchemeArg::HermiteSimpson => Scheme::HermiteSimpson,
            SchemeArg::PiecewiseConstant => Scheme::PiecewiseConstant,
        }
    }
}

/// Options of `tgxc solve`.
pub struct Args<'a> {
    pub file: &'a str,
    pub data: &'a str,
    pub out: &'a str,
    pub strategy: Strategy,
    /// Mesh step in time units (about one interval per step).
    pub step: Option<f64>,
    /// Collocation scheme; default piecewise-constant for the sequenced
    /// strategy, trapezoidal for the direct one.
    pub scheme: Option<SchemeArg>,
    pub line_search: LineSearchArg,
    pub nlp: NlpArg,
    pub time_limit: Option<f64>,
    /// Seconds for re-solving neighbouring visiting orders after the first
    /// verified route (sequenced strategy).
    pub improve: Option<f64>,
    /// Polish a verified sequenced answer with the direct strategy.
    pub polish: bool,
    /// Print the SQP iteration log.
    pub log: bool,
    pub quiet: bool,
}

/// Options of the direct strategy from the command line.
fn direct_options(a: &Args, scheme: Scheme, time_limit: Option<Duration>) -> DirectOptions {
    let mut o = DirectOptions::default();
    o.solve.verbose = a.log;
    o.solve.scheme = scheme;
    o.solve.line_search = a.line_search.get();
    o.solve.algorithm = a.nlp.get();
    o.solve.time_limit = time_limit;
    o
}

/// The direct polish of a verified sequenced answer (`--polish`): kept
/// when it verifies with a smaller exact objective.
fn polish(problem: &Problem, seq: Outcome, a: &Args, time_limit: Option<Duration>) -> Outcome {
    let o = direct_options(a, Scheme::Trapezoidal, time_limit);
    let t = Instant::now();
    let r = polish_direct(problem, &seq.solution, &o);
    let secs = t.elapsed().as_secs_f64();
    match r {
        Ok(p) => {
            let better = p.report.verified
                && p.report.objective
                    < seq.report.objective - 1e-9 * seq.report.objective.abs().max(1.0);
            if !a.quiet {
                println!(
                    "direct polish: objective {:.9} ({}) vs sequenced {:.9}, {:.2} s: {}",
                    p.report.objective,
                    if p.report.verified {
                        "verified"
                    } else {
                        "NOT verified"
                    },
                    seq.report.objective,
                    secs,
                    if better {
                        "kept"
                    } else {
                        "sequenced answer kept"
                    }
                );
            }
            if better {
                let mut stages = seq.stages;
                stages.extend(p.stages);
                Outcome { stages, ..p }
            } else {
                seq
            }
        }
        Err(e) => {
            if !a.quiet {
                println!("direct polish: {e}; sequenced answer kept");
            }
            seq
        }
    }
}

/// One line per accepted order move, then a summary.
fn report_moves(log: &MoveLog, secs: f64) {
    for m in &log.improvements {
        println!(
            "order moves: objective {:.9} after {:.2} s",
            m.objective, m.at_s
        );
    }
    println!(
        "order moves: {} neighbouring order(s) re-solved in a {secs} s budget, {} verified, {} improvement(s){}",
        log.tried,
        log.verified,
        log.improvements.len(),
        if log.exhausted {
            "; no untried neighbour left"
        } else {
            ""
        }
    );
}

fn eprint(msg: impl std::fmt::Display) {
    let _ = writeln!(std::io::stderr(), "{msg}");
}

/// Problems that can be declared infeasible before solving, with the reason.
fn presolve_diagnosis(p: &Problem, hints: &Hints) -> Option<String> {
    for (f, lb) in p.functionals.iter().zip(&hints.lower_bounds) {
        let (Some(lb), FunctionalKind::TimeOnTask) = (lb, &f.kind) else {
            continue;
        };
        let m = &p.sets[f.family].members[f.member];
        if let Some((a, b)) = m.window {
            if *lb > b - a {
                return Some(format!(
                    "{} must be at least {lb} but the time window of {}[{}] is [{a}, {b}], only {} long",
                    f.name,
                    p.sets[f.family].name,
                    m.index,
                    b - a
                ));
            }
        }
        let horizon = p.tf.1 - p.t0.0;
        if *lb > horizon {
            return Some(format!(
                "{} must be at least {lb} but the time horizon is only {horizon}",
                f.name
            ));
        }
    }
    None
}

pub fn run(a: &Args) -> ExitCode {
    let checked = driver::check_files(a.file, Some(a.data));
    let text = checked.render();
    if !text.is_empty() {
        let _ = write!(std::io::stderr(), "{text}");
    }
    let (Some(model), Some(inst)) = (&checked.model, &checked.instance) else {
        eprint(format!(
            "error: cannot solve `{}`: the model or its data has errors (see above)",
            a.file
        ));
        return ExitCode::from(1);
    };
    if checked.has_errors() {
        eprint("error: cannot solve: the model or its data has errors (see above)");
        return ExitCode::from(1);
    }
    // The tape backend gives nonsmooth running costs an epigraph form
    // (`tgx_lang::epigraph`); the answer is then judged against the model
    // as written (`judge`), so the reported objective and checks are the
    // model's own, without the auxiliary controls.
    let epi = tgx_lang::epigraph::apply(model);
    if !a.quiet {
        for n in &epi.notes {
            eprint(format!("note: {n}"));
        }
    }
    let problem = match epi_problem(model, inst) {
        Ok(p) => p,
        Err(e) => {
            eprint(format!("error: cannot build the problem: {e}"));
            return ExitCode::from(1);
        }
    };
    let judge = if epi.applied() {
        match judge_problem(model, inst) {
            Ok(p) => Some(p),
            Err(e) => {
                eprint(format!("error: cannot build the problem: {e}"));
                return ExitCode::from(1);
            }
        }
    } else {
        None
    };
    if epi.applied() && !a.quiet {
        let parts: Vec<String> = epi
            .controls
            .iter()
            .map(|c| format!("{} >= {}", c.name, c.term))
            .collect();
        eprint(format!(
            "note: epigraph form of the running cost: auxiliary control(s) {}",
            parts.join(", ")
        ));
    }
    let hints = tgx_runtime::strategy::guess::infer_hints(&problem).ok();
    if let Some(why) = hints.as_ref().and_then(|h| presolve_diagnosis(&problem, h)) {
        eprint(format!("infeasible before solving: {why}"));
        return ExitCode::from(3);
    }
    let has_geometry = hints.as_ref().is_some_and(|h| h.position.is_some());
    let strategy = match a.strategy {
        Strategy::Auto if has_geometry => Strategy::Sequenced,
        Strategy::Auto => Strategy::Direct,
        s => s,
    };
    let step = a.step.unwrap_or(0.25);
    let time_limit = a.time_limit.map(Duration::from_secs_f64);
    let progress = (!a.quiet && !a.log).then(|| {
        let pb = indicatif::ProgressBar::new_spinner();
        pb.set_message(format!(
            "solving {} ({} strategy)",
            problem.name,
            strategy_name(strategy)
        ));
        pb.enable_steady_tick(Duration::from_millis(120));
        pb
    });
    let start = Instant::now();
    let result: Result<(Outcome, Vec<(usize, usize)>), String> = match strategy {
        Strategy::Sequenced | Strategy::Auto => {
            let mut o = SequencedOptions {
                step,
                time_limit,
                ..SequencedOptions::default()
            };
            o.solve.verbose = a.log;
            if let Some(sch) = a.scheme {
                o.solve.scheme = sch.scheme();
            }
            o.solve.line_search = a.line_search.get();
            o.solve.algorithm = a.nlp.get();
            let first = solve_sequenced(&problem, &o).map_err(|e| e.to_string());
            match (first, a.improve) {
                (Ok(r), Some(secs)) if secs > 0.0 => {
                    let budget = Duration::from_secs_f64(secs);
                    improve_order(&problem, &o, r, budget)
                        .map(|(r, log)| {
                            if !a.quiet {
                                report_moves(&log, secs);
                            }
                            (r.outcome, r.order)
                        })
                        .map_err(|e| e.to_string())
                }
                (r, _) => r.map(|r| (r.outcome, r.order)),
            }
            .map(|(out, order)| {
                if a.polish && out.report.verified {
                    (polish(&problem, out, a, time_limit), order)
                } else {
                    (out, order)
                }
            })
        }
        Strategy::Direct => {
            let scheme = a.scheme.map_or(Scheme::Trapezoidal, SchemeArg::scheme);
            let o = direct_options(a, scheme, time_limit);
            solve_direct_seeded(&problem, &o, step, 0.7).map_err(|e| e.to_string())
        }
    };
    let wall = start.elapsed();
    if let Some(pb) = &progress {
        pb.finish_and_clear();
    }
    let (outcome, order) = match result {
        Ok(r) => r,
        Err(e) => {
            eprint(format!("error: the solve stopped: {e}"));
            return ExitCode::from(3);
        }
    };
    // With an epigraph form: the solution without the auxiliary controls,
    // verified against the model as written.
    let judged = match &judge {
        Some(orig) => {
            let stripped = strip_controls(&outcome.solution, orig.nu());
            match verify(
                orig,
                &SolutionTrajectory {
                    solution: &stripped,
                },
                &Tolerances::default(),
            ) {
                Ok(r) => Some((orig, stripped, r)),
                Err(e) => {
                    eprint(format!("error: cannot verify the solution: {e}"));
                    return ExitCode::from(3);
                }
            }
        }
        None => None,
    };
    let (problem, sol, report) = match &judged {
        Some((p, s, r)) => (*p, s, r),
        None => (&problem, &outcome.solution, &outcome.report),
    };
    if judged.is_some() && !a.quiet {
        println!(
            "epigraph: solved objective {:.9} ({}), objective of the model as written {:.9}",
            outcome.report.objective,
            if outcome.report.verified {
                "its problem verified"
            } else {
                "its problem NOT verified"
            },
            report.objective
        );
    }
    let summary = tgx_runtime::output::failure_summary(report);
    let message = match summary {
        None => None,
        Some(f) if !matches!(sol.status, Status::Optimal | Status::Acceptable) => Some(format!(
            "the solver stopped with status {}; {f}",
            status_str(sol.status)
        )),
        Some(f) => Some(f),
    };
    let info = RunInfo {
        strategy: strategy_name(strategy),
        order: &order,
        wall_s: wall.as_secs_f64(),
        iterations: outcome.stages.iter().map(|s| s.iterations).sum(),
        stages: &outcome.stages,
        message: message.clone(),
        maximize: model.objective.sense == tgx_lang::ir::Sense::Maximize,
    };
    if let Err(e) = write_all(Path::new(a.out), problem, sol, report, &info) {
        eprint(format!("error: cannot write the solution: {e}"));
        return ExitCode::from(1);
    }
    let tf = sol.phases.last().map_or(f64::NAN, |p| p.tf);
    let t0 = sol.phases.first().map_or(f64::NAN, |p| p.t0);
    if !a.quiet {
        println!(
            "{}: {} ({} strategy), objective {:.9}, t0 = {t0}, tf = {tf:.9}, {} NLP iterations in {} stage(s), {:.2} s",
            problem.name,
            if report.verified { "verified" } else { "NOT verified" },
            strategy_name(strategy),
            if info.maximize { -report.objective } else { report.objective },
            info.iterations,
            outcome.stages.len(),
            wall.as_secs_f64()
        );
        let names: Vec<String> = order
            .iter()
            .map(|&(f, m)| {
                format!(
                    "{}[{}]",
                    problem.sets[f].name, problem.sets[f].members[m].index
                )
            })
            .collect();
        if !names.is_empty() {
            println!("order: {}", names.join(" -> "));
        }
        println!("wrote {}/solution.json, trajectory.csv, route.svg", a.out);
    }
    match message {
        None => ExitCode::SUCCESS,
        Some(m) => {
            eprint(format!("not verified: {m}"));
            ExitCode::from(3)
        }
    }
}

/// Weight `ρ` of the regulariser `ρ·∫ s²` on the epigraph controls of
/// `tgxc solve` ([`tgx_lang::epigraph::Options::regularize`]). With a
/// fixed horizon (`time t in [0, 1]`) and `∫‖w‖`, every re-timing of a
/// route costs the same, and the SQP wanders along those directions (dtsp
/// and itsp stop at the iteration limit without it); `ρ·∫ s²` picks the
/// constant-speed timing. When nothing else in the model depends on the
/// timing, the route is unchanged (the regularised cost `L + ρ·L²/T` of a
/// route of length `L` still increases with `L`); otherwise it moves by
/// `O(ρ)`. Either way the reported objective is the model's own: the
/// solution is judged against the model as written. Measured on the
/// catalog examples: 1e-3 and 1e-2 give the same routes; 1e-4 and below
/// do not converge on itsp.
const EPIGRAPH_RHO: f64 = 1e-3;

/// The problem `tgxc solve` solves: nonsmooth running costs in epigraph
/// form, regularised (see [`EPIGRAPH_RHO`]).
fn epi_problem(
    model: &tgx_lang::ir::Model,
    inst: &tgx_lang::ir::Instance,
) -> Result<Problem, tgx_codegen::Error> {
    let opts = tgx_codegen::Options {
        epigraph: Some(tgx_lang::epigraph::Options {
            regularize: EPIGRAPH_RHO,
            ..tgx_lang::epigraph::Options::default()
        }),
        ..tgx_codegen::Options::default()
    };
    tgx_codegen::tape::spec_with(model, opts)?
        .instantiate(&tgx_codegen::tape::data_of(model, inst))
        .map_err(tgx_codegen::Error::Data)
}

/// The problem of the model as written (no epigraph form), with exact
/// distance integrands (smoothing width 1e-12, below double precision for
/// any speed above 1e-8): used only to judge a solution, never solved.
fn judge_problem(
    model: &tgx_lang::ir::Model,
    inst: &tgx_lang::ir::Instance,
) -> Result<Problem, tgx_codegen::Error> {
    let opts = tgx_codegen::Options {
        dist_eps: 1e-12,
        epigraph: None,
    };
    tgx_codegen::tape::spec_with(model, opts)?
        .instantiate(&tgx_codegen::tape::data_of(model, inst))
        .map_err(tgx_codegen::Error::Data)
}

/// `sol` with every control past the first `nu` dropped (the auxiliary
/// controls of an epigraph form come after the model's).
fn strip_controls(sol: &Solution, nu: usize) -> Solution {
    let mut s = sol.clone();
    for p in &mut s.phases {
        for u in &mut p.u {
            u.truncate(nu);
        }
    }
    s
}

fn strategy_name(s: Strategy) -> &'static str {
    match s {
        Strategy::Direct => "direct",
        Strategy::Sequenced => "sequenced",
        Strategy::Auto => "auto",
    }
}
