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
use tgx_runtime::strategy::sequenced::{solve_sequenced, SequencedOptions};
use tgx_runtime::strategy::{solve_direct_seeded, DirectOptions, Outcome};
use tgx_runtime::tgraph::{FunctionalKind, Hints, Problem};
use tgx_runtime::{LineSearch, Scheme, Status};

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
    pub time_limit: Option<f64>,
    /// Print the SQP iteration log.
    pub log: bool,
    pub quiet: bool,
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
    let problem = match tgx_codegen::tape::problem(model, inst) {
        Ok(p) => p,
        Err(e) => {
            eprint(format!("error: cannot build the problem: {e}"));
            return ExitCode::from(1);
        }
    };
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
            solve_sequenced(&problem, &o)
                .map(|r| (r.outcome, r.order))
                .map_err(|e| e.to_string())
        }
        Strategy::Direct => {
            let mut o = DirectOptions::default();
            o.solve.verbose = a.log;
            o.solve.scheme = a.scheme.map_or(Scheme::Trapezoidal, SchemeArg::scheme);
            o.solve.line_search = a.line_search.get();
            o.solve.time_limit = time_limit;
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
    let sol = &outcome.solution;
    let report = &outcome.report;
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
    if let Err(e) = write_all(Path::new(a.out), &problem, sol, report, &info) {
        eprint(format!("error: cannot write the solution: {e}"));
        return ExitCode::from(1);
    }
    let tf = sol.phases.last().map_or(f64::NAN, |p| p.tf);
    let t0 = sol.phases.first().map_or(f64::NAN, |p| p.t0);
    if !a.quiet {
        println!(
            "{}: {} ({} strategy), objective {:.9}, t0 = {t0}, tf = {tf:.9}, {} SQP iterations in {} stage(s), {:.2} s",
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

fn strategy_name(s: Strategy) -> &'static str {
    match s {
        Strategy::Direct => "direct",
        Strategy::Sequenced => "sequenced",
        Strategy::Auto => "auto",
    }
}
