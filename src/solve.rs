//! `tgxc solve MODEL [--data DATA] --out DIR`: check the model, build its
//! job with the tape backend, and hand it to the one solve pipeline
//! ([`tgx_runtime::pipeline`]) that generated binaries and macro users
//! call too; this file is argument mapping and printing.
//!
//! Exit codes: the table of [`tgx_runtime::pipeline`] (0 converged and
//! verified, 1 model or data error, 2 usage, 3 not verified, 4 the solve
//! stopped, 5 verified at a limit, 6 diverging).

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

use clap::ValueEnum;
use tgx_lang::driver;
use tgx_runtime::pipeline::{self, Job};
use tgx_runtime::{Algorithm, LineSearch, Scheme};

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

impl Strategy {
    fn get(self) -> pipeline::Strategy {
        match self {
            Strategy::Direct => pipeline::Strategy::Direct,
            Strategy::Sequenced => pipeline::Strategy::Sequenced,
            Strategy::Auto => pipeline::Strategy::Auto,
        }
    }
}

impl LineSearchArg {
    pub fn get(self) -> LineSearch {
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
    pub fn get(self) -> Algorithm {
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
    /// Legendre–Gauss–Radau collocation of degree 3 per interval (states
    /// and controls polynomials through the Radau points).
    #[value(alias = "radau")]
    Lgr,
}

impl SchemeArg {
    pub fn scheme(self) -> Scheme {
        match self {
            SchemeArg::Trapezoidal => Scheme::Trapezoidal,
            SchemeArg::HermiteSimpson => Scheme::HermiteSimpson,
            SchemeArg::PiecewiseConstant => Scheme::PiecewiseConstant,
            SchemeArg::Lgr => Scheme::Radau { degree: 3 },
        }
    }
}

/// Options of `tgxc solve`.
pub struct Args<'a> {
    pub file: &'a str,
    /// The data file; a model without data needs none.
    pub data: Option<&'a str>,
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
    /// Mesh tolerance (largest relative ODE defect or quadrature error per interval) of the
    /// direct strategy on models without set functionals.
    pub mesh_tol: Option<f64>,
    /// Seconds for re-solving neighbouring visiting orders after the first
    /// verified route (sequenced strategy).
    pub improve: Option<f64>,
    /// A visiting order by member names (`C[3],C[1]`).
    pub order: Option<&'a str>,
    /// Polish a verified sequenced answer with the direct strategy.
    pub polish: bool,
    /// Print the NLP iteration log.
    pub log: bool,
    pub quiet: bool,
}

impl Args<'_> {
    /// The pipeline's options: its defaults, changed where a flag says.
    fn options(&self) -> pipeline::Options {
        let d = pipeline::Options::default();
        pipeline::Options {
            strategy: self.strategy.get(),
            step: self.step.unwrap_or(d.step),
            scheme: self.scheme.map(SchemeArg::scheme),
            line_search: self.line_search.get(),
            algorithm: self.nlp.get(),
            time_limit: self.time_limit.map(Duration::from_secs_f64),
            improve: match self.improve {
                None => pipeline::Improve::Auto,
                Some(s) if s <= 0.0 => pipeline::Improve::Off,
                Some(s) => pipeline::Improve::Budget(Duration::from_secs_f64(s)),
            },
            polish: self.polish,
            verbose: self.log,
            mesh_tol: self.mesh_tol.unwrap_or(d.mesh_tol),
            ..d
        }
    }
}

fn eprint(msg: impl std::fmt::Display) {
    let _ = writeln!(std::io::stderr(), "{msg}");
}

pub fn run(a: &Args) -> ExitCode {
    let checked = match a.data {
        Some(d) => driver::check_files(a.file, Some(d)),
        // No data file: an empty data set (a model that needs data gets
        // diagnostics naming what is missing).
        None => match std::fs::read(a.file) {
            Ok(bytes) => driver::check_bytes(a.file, &bytes, Some(("<no data file>", "{}"))),
            Err(_) => driver::check_files(a.file, None),
        },
    };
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
    if !a.quiet {
        let epi = tgx_lang::epigraph::apply(model);
        for n in &epi.notes {
            eprint(format!("note: {n}"));
        }
        if epi.applied() {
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
    }
    let job: Job = match tgx_codegen::tape::job(model, inst) {
        Ok(j) => j,
        Err(e) => {
            eprint(format!("error: cannot build the problem: {e}"));
            return ExitCode::from(1);
        }
    };
    let mut opts = a.options();
    if let Some(names) = a.order {
        match order_of(&job.problem, names) {
            Ok(o) => opts.order = Some(o),
            Err(e) => {
                eprint(format!("error: --order: {e}"));
                return ExitCode::from(2);
            }
        }
    }
    let progress = (!a.quiet && !a.log).then(|| {
        let pb = indicatif::ProgressBar::new_spinner();
        pb.set_message(format!(
            "solving {} ({} strategy)",
            job.problem.name,
            opts.strategy.name()
        ));
        pb.enable_steady_tick(Duration::from_millis(120));
        pb
    });
    // A progress line every few seconds: the spinner's message on a
    // terminal, a line on standard error otherwise (logs, CI).
    if let Some(pb) = &progress {
        let pb = pb.clone();
        let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
        opts.progress = Some(pipeline::progress_lines(
            pipeline::PROGRESS_EVERY,
            move |line| {
                if terminal {
                    pb.set_message(line);
                } else {
                    eprint(line);
                }
            },
        ));
    }
    let result = pipeline::solve(&job, &opts);
    if let Some(pb) = &progress {
        pb.finish_and_clear();
    }
    ExitCode::from(pipeline::finish(
        &job,
        result,
        Path::new(a.out),
        a.quiet,
        a.log,
    ))
}

/// City members `(family, member)` named in `names` (`C[3],C[1],A`).
fn order_of(
    problem: &tgx_runtime::tgraph::Problem,
    names: &str,
) -> Result<Vec<(usize, usize)>, String> {
    let cities: Vec<(String, (usize, usize))> = problem
        .sets
        .iter()
        .enumerate()
        .filter(|(_, f)| f.role == tgx_runtime::tgraph::SetRole::City)
        .flat_map(|(fi, f)| (0..f.members.len()).map(move |mi| (f.member_name(mi), (fi, mi))))
        .collect();
    names
        .split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(|n| {
            let want: String = n.chars().filter(|c| !c.is_whitespace()).collect();
            cities
                .iter()
                .find(|(name, _)| *name == want)
                .map(|(_, m)| *m)
                .ok_or_else(|| {
                    let some: Vec<&str> = cities.iter().take(4).map(|(n, _)| n.as_str()).collect();
                    format!(
                        "no city member `{n}` (cities are named like {})",
                        some.join(", ")
                    )
                })
        })
        .collect()
}
