//! Iteration counts of both NLP solvers on a few quick validation solves,
//! pinned: a refactoring of `ipm`, `sqp` or the pieces they share must not
//! change them (issue 17: "the validation set's iteration counts stay as
//! they are"). The whole sweep is `examples/nlp_fingerprint.rs`; its
//! output at the time these were recorded is in
//! `nlp/tests/fingerprints/sweep.txt` (the solves of the whole test
//! suite: `test_solves.txt`). A deliberate change of an algorithm
//! updates the table here.

use tgx_nlp::problems;
use tgx_nlp::{solve, Algorithm, LineSearch, Scheme, Status};

const TRAP: Scheme = Scheme::Trapezoidal;
const HS: Scheme = Scheme::HermiteSimpson;
const IPM: (Algorithm, LineSearch) = (Algorithm::InteriorPoint, LineSearch::Filter);
const SQP: (Algorithm, LineSearch) = (Algorithm::Sqp, LineSearch::Filter);
const SQP_MERIT: (Algorithm, LineSearch) = (Algorithm::Sqp, LineSearch::Merit);

/// (problem, scheme, intervals, algorithm, status, iterations, objective).
type Row = (
    &'static str,
    Scheme,
    usize,
    (Algorithm, LineSearch),
    Status,
    usize,
    f64,
);

#[rustfmt::skip]
const ROWS: [Row; 15] = [
    ("double_integrator", TRAP, 100, IPM, Status::Optimal, 32, 2.000200110003),
    ("double_integrator", TRAP, 100, SQP, Status::Optimal, 6, 2.000200030005),
    ("steering", TRAP, 200, IPM, Status::Optimal, 11, 0.5545770161031),
    ("steering", TRAP, 200, SQP, Status::Optimal, 6, 0.5545770161029),
    ("bryson_denham", HS, 50, IPM, Status::Optimal, 18, 4.000001042754),
    ("bryson_denham", HS, 50, SQP, Status::Optimal, 4, 4.000001374382),
    ("bryson_denham", HS, 50, SQP_MERIT, Status::Optimal, 4, 4.000001374286),
    ("goddard", HS, 25, IPM, Status::Optimal, 24, -1.012841522231),
    ("goddard", HS, 25, SQP, Status::Acceptable, 25, -1.012841697619),
    ("goddard", HS, 25, SQP_MERIT, Status::Acceptable, 25, -1.012841697643),
    ("inconsistent", HS, 50, IPM, Status::Optimal, 13, 2.000000080000),
    ("inconsistent", HS, 50, SQP, Status::Optimal, 7, 2.0),
    ("infeasible", HS, 50, IPM, Status::LocallyInfeasible, 15, 1.0),
    ("infeasible", HS, 50, SQP, Status::LocallyInfeasible, 7, 1.0),
    ("infeasible", HS, 50, SQP_MERIT, Status::LocallyInfeasible, 7, 1.0),
];

#[test]
fn iteration_counts_of_quick_validation_solves_are_unchanged() {
    let mut wrong = Vec::new();
    for (name, scheme, n, (algorithm, line_search), status, iters, objective) in ROWS {
        let case = match problems::by_name(name) {
            Some(Ok(c)) => c,
            other => panic!("{name}: {other:?}"),
        };
        let mut opts = case.options(scheme, n);
        opts.algorithm = algorithm;
        opts.line_search = line_search;
        let sol = match solve(case.model.as_ref(), &opts) {
            Ok(s) => s,
            Err(e) => panic!("{name} {scheme:?} N={n} {algorithm:?}: {e}"),
        };
        // The recorded objectives have 13 significant digits.
        let rel = (sol.objective - objective).abs() / objective.abs();
        if sol.status != status || sol.iterations != iters || rel > 1e-11 {
            wrong.push(format!(
                "{name} {scheme:?} N={n} {algorithm:?}/{line_search:?}: {:?} after {} iterations, J = {:.12e} (recorded {status:?} after {iters}, J = {objective:.12e})",
                sol.status, sol.iterations, sol.objective
            ));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}
