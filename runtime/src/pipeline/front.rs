//! What every front door does after [`solve`](super::solve): write the
//! files, print the summary, return the exit code ([`finish`]); and the
//! whole `main` of a binary written by `tgxc build` ([`binary_main`]).

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

use std::sync::{Arc, Mutex};
use std::time::Instant;

use super::{detail_lines, solve, Error, Improve, Job, Options, Report, Strategy};
use crate::tgraph::DataError;
use crate::{Algorithm, Iterate, Progress, Scheme};

/// Seconds between progress lines of a long solve.
pub const PROGRESS_EVERY: Duration = Duration::from_secs(5);

/// A progress callback that hands `sink` one line at most every `every`
/// (and the first after `every`): wall time since the pipeline started,
/// which NLP solve this is (a strategy runs several: stages, repairs,
/// mesh passes, order moves), its algorithm, iteration, objective,
/// constraint violation and dual residual.
pub fn progress_lines(every: Duration, sink: impl Fn(String) + Send + Sync + 'static) -> Progress {
    let start = Instant::now();
    // (NLP solves seen, when the last line was written)
    let state = Mutex::new((0usize, start));
    Progress(Arc::new(move |it: &Iterate| {
        let Ok(mut st) = state.lock() else { return };
        if it.iteration == 0 {
            st.0 += 1;
        }
        if st.1.elapsed() < every {
            return;
        }
        st.1 = Instant::now();
        sink(format!(
            "[{:7.1} s] NLP solve {} ({}), iteration {}: objective {:.6e}, violation {:.1e}, dual {:.1e}",
            start.elapsed().as_secs_f64(),
            st.0.max(1),
            it.algorithm,
            it.iteration,
            it.objective,
            it.primal,
            it.dual
        ));
    }))
}

/// Writes the solution files of `result` into `out`, prints the summary
/// (standard output; unless `quiet`; with `log` also the line of where
/// the time went, [`Report::time_line`]) and the reason an answer is not
/// a converged, verified one (standard error); returns the exit code (the
/// table of [`super`]).
pub fn finish(job: &Job, result: Result<Report, Error>, out: &Path, quiet: bool, log: bool) -> u8 {
    let r = match result {
        Ok(r) => r,
        Err(e) => {
            eprint(format!("error: {e}"));
            return e.exit_code();
        }
    };
    let t = Instant::now();
    if let Err(e) = r.write(job, out) {
        eprint(format!("error: cannot write the solution: {e}"));
        return 1;
    }
    let write = t.elapsed();
    if !quiet {
        println!("{}", r.summary(job));
        for l in detail_lines(job, &r) {
            println!("{l}");
        }
        if log {
            println!("{}", r.time_line(write));
        }
        println!(
            "wrote {}/solution.json, trajectory.csv, route.svg",
            out.display()
        );
    }
    if let Some(m) = &r.message {
        let what = match r.verdict {
            super::Verdict::Solved => "note",
            super::Verdict::NotVerified => "not verified",
            super::Verdict::Limit => "not converged",
            super::Verdict::Unbounded => "unbounded",
        };
        eprint(format!("{what}: {m}"));
    }
    r.exit_code()
}

fn eprint(msg: impl std::fmt::Display) {
    let _ = writeln!(std::io::stderr(), "{msg}");
}

/// Usage of a generated solver binary.
pub const BINARY_USAGE: &str =
    "usage: DATA.json [-o DIR] [--step H] [--strategy auto|direct|sequenced] \
[--scheme trapezoidal|hermite-simpson|piecewise-constant|lgr] [--nlp auto|sqp|interior-point] \
[--time-limit S] [--improve S] [--polish] [--log] [-q]";

/// The options and paths of a generated solver binary's command line.
#[derive(Debug)]
pub struct BinaryArgs {
    pub data: String,
    pub out: String,
    pub opts: Options,
    pub quiet: bool,
}

fn positive(v: Option<String>) -> Option<f64> {
    v.and_then(|s| s.parse::<f64>().ok())
        .filter(|h| *h > 0.0 && h.is_finite())
}

/// Parses a generated solver binary's arguments (without the program
/// name); `Err` is the usage message.
pub fn parse_binary_args(args: impl IntoIterator<Item = String>) -> Result<BinaryArgs, String> {
    let mut data = None;
    let mut out = String::from("solution");
    let mut opts = Options::default();
    let mut quiet = false;
    let mut it = args.into_iter();
    let bad = |what: &str| format!("error: {what}\n{BINARY_USAGE}");
    while let Some(a) = it.next() {
        match a.as_str() {
            "-o" | "--out" => out = it.next().ok_or_else(|| bad("-o needs a directory"))?,
            "--step" => opts.step = positive(it.next()).ok_or_else(|| bad("--step needs H > 0"))?,
            "--time-limit" => {
                opts.time_limit = Some(Duration::from_secs_f64(
                    positive(it.next()).ok_or_else(|| bad("--time-limit needs S > 0"))?,
                ))
            }
            "--improve" => {
                opts.improve = match it.next().and_then(|s| s.parse::<f64>().ok()) {
                    Some(0.0) => Improve::Off,
                    Some(s) if s > 0.0 && s.is_finite() => {
                        Improve::Budget(Duration::from_secs_f64(s))
                    }
                    _ => return Err(bad("--improve needs S >= 0 (0: no order moves)")),
                }
            }
            "--strategy" => {
                opts.strategy = match it.next().as_deref() {
                    Some("auto") => Strategy::Auto,
                    Some("direct") => Strategy::Direct,
                    Some("sequenced") => Strategy::Sequenced,
                    _ => return Err(bad("--strategy needs auto, direct or sequenced")),
                }
            }
            "--scheme" => {
                opts.scheme = Some(match it.next().as_deref() {
                    Some("trapezoidal") => Scheme::Trapezoidal,
                    Some("hermite-simpson") => Scheme::HermiteSimpson,
                    Some("piecewise-constant" | "zoh") => Scheme::PiecewiseConstant,
                    Some("lgr" | "radau") => Scheme::Radau { degree: 3 },
                    _ => return Err(bad(
                        "--scheme needs trapezoidal, hermite-simpson, piecewise-constant or lgr",
                    )),
                })
            }
            "--nlp" => {
                opts.algorithm = match it.next().as_deref() {
                    Some("auto") => Algorithm::Auto,
                    Some("sqp") => Algorithm::Sqp,
                    Some("interior-point" | "ipm") => Algorithm::InteriorPoint,
                    _ => return Err(bad("--nlp needs auto, sqp or interior-point")),
                }
            }
            "--polish" => opts.polish = true,
            "--log" => opts.verbose = true,
            "-q" | "--quiet" => quiet = true,
            "-h" | "--help" => return Err(BINARY_USAGE.to_string()),
            s if s.starts_with('-') => return Err(bad(&format!("unknown option `{s}`"))),
            _ if data.is_none() => data = Some(a),
            _ => return Err(bad("one data file only")),
        }
    }
    let data = data.ok_or_else(|| bad("a data file is needed"))?;
    Ok(BinaryArgs {
        data,
        out,
        opts,
        quiet,
    })
}

/// The whole `main` of a solver binary written by `tgxc build`: reads the
/// data file named on the command line, builds the job with `job`, solves
/// it with [`solve`] and finishes as `tgxc solve` does ([`finish`]).
/// Exit codes: the table of [`super`] (2 for a usage error).
pub fn binary_main(job: fn(&str) -> Result<Job, DataError>) -> ExitCode {
    ExitCode::from(binary_run(std::env::args().skip(1), job))
}

/// [`binary_main`] over given arguments (without the program name);
/// returns the exit code.
pub fn binary_run(
    args: impl IntoIterator<Item = String>,
    job: impl Fn(&str) -> Result<Job, DataError>,
) -> u8 {
    let mut a = match parse_binary_args(args) {
        Ok(a) => a,
        Err(usage) => {
            eprint(usage);
            return 2;
        }
    };
    if !a.quiet && !a.opts.verbose {
        a.opts.progress = Some(progress_lines(PROGRESS_EVERY, eprint));
    }
    let text = match std::fs::read_to_string(&a.data) {
        Ok(t) => t,
        Err(e) => {
            eprint(format!("error: {}: {e}", a.data));
            return 1;
        }
    };
    let job = match job(&text) {
        Ok(j) => j,
        Err(e) => {
            eprint(format!("error: {}: {e}", a.data));
            return 1;
        }
    };
    let r = solve(&job, &a.opts);
    finish(&job, r, Path::new(&a.out), a.quiet, a.opts.verbose)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_lines_count_nlp_solves_and_throttle() {
        let lines = Arc::new(Mutex::new(Vec::new()));
        let sink = {
            let lines = lines.clone();
            move |l: String| lines.lock().expect("lock").push(l)
        };
        let it = |iteration, objective| Iterate {
            algorithm: "SQP",
            iteration,
            objective,
            primal: 1e-3,
            dual: 2e-4,
            elapsed: 0.0,
        };
        // Every call writes when the interval is zero.
        let p = progress_lines(Duration::ZERO, sink);
        for (k, obj) in [(0, 3.0), (1, 2.5), (0, 2.0)] {
            (p.0)(&it(k, obj));
        }
        let got = lines.lock().expect("lock").clone();
        assert_eq!(got.len(), 3);
        assert!(
            got[1].ends_with("NLP solve 1 (SQP), iteration 1: objective 2.500000e0, violation 1.0e-3, dual 2.0e-4"),
            "{}",
            got[1]
        );
        assert!(
            got[2].contains("NLP solve 2 (SQP), iteration 0"),
            "{}",
            got[2]
        );
        // A long interval writes nothing at first.
        let quiet = Arc::new(Mutex::new(0usize));
        let q = quiet.clone();
        let p = progress_lines(Duration::from_secs(3600), move |_| {
            *q.lock().expect("lock") += 1
        });
        (p.0)(&it(0, 1.0));
        assert_eq!(*quiet.lock().expect("lock"), 0);
    }

    #[test]
    fn a_sequenced_solve_says_where_its_time_went() {
        use crate::strategy::Phase;
        let job = Job::new(crate::strategy::tests::one_city());
        let opts = Options {
            step: 0.1,
            ..Options::default()
        };
        let t = Instant::now();
        let r = solve(&job, &opts).expect("solved");
        let outside = t.elapsed();
        assert!(r.verification().verified);
        let tm = r.timings;
        for p in [
            Phase::Presolve,
            Phase::Orders,
            Phase::Guess,
            Phase::Nlp,
            Phase::Verify,
        ] {
            assert!(tm.get(p).1 >= 1, "{p:?} never ran: {tm:?}");
        }
        // One NLP stage per entry of `stages` (no repair was needed).
        assert_eq!(
            tm.get(Phase::Nlp).1 + tm.get(Phase::Repair).1,
            r.outcome.stages.len()
        );
        assert_eq!(
            tm.get(Phase::Verify).1,
            r.outcome.stages.len() + tm.get(Phase::Fallback).1
        );
        assert!(tm.get(Phase::Nlp).0 + tm.get(Phase::Fallback).0 >= r.outcome.stages[0].wall);
        assert!(tm.total() <= r.wall, "{:?} > {:?}", tm.total(), r.wall);
        assert!(r.wall <= outside);
        let line = r.time_line(Duration::from_millis(1));
        assert!(line.starts_with("time: "), "{line}");
        for w in [
            "presolve ",
            "orders ",
            "guess ",
            "nlp ",
            "verify ",
            "write ",
            "other ",
        ] {
            assert!(line.contains(w), "{w} missing: {line}");
        }
        assert!(!line.contains("improve"), "{line}");
    }
}
