//! The validation problems (`validation.rs`) solved with the interior-point
//! algorithm ([`Algorithm::InteriorPoint`]), asserting the same known optima.
//!
//! * Trapezoidal at the reference mesh must reproduce CasADi + IPOPT on the
//!   same transcription (`Reference::trapezoidal`) to 1e-5 relative.
//! * Hermite–Simpson / LGR at coarse meshes within 1e-3 of the converged value.
//! * The problem with an inconsistent first linearisation converges; the
//!   infeasible problem must not end `Optimal`/`Acceptable`.

use tgx_nlp::problems::{self, Case, Expect, Validation};
use tgx_nlp::{solve, Algorithm, Scheme, Solution, SolveOptions, Status};

fn case(name: &str) -> Case {
    match problems::by_name(name) {
        Some(Ok(c)) => c,
        Some(Err(e)) => panic!("{name} does not build: {e}"),
        None => panic!("{name} is not a validation problem"),
    }
}

fn ipm_options(case: &Case, scheme: Scheme, n: usize) -> SolveOptions {
    let mut opts = case.options(scheme, n);
    opts.algorithm = Algorithm::InteriorPoint;
    opts
}

fn run_opts(case: &Case, opts: &SolveOptions, n: usize) -> Solution {
    match solve(case.model.as_ref(), opts) {
        Ok(sol) => {
            eprintln!(
                "{:18} {:?} N={n} (ipm): {:?} after {} iterations ({} factorisations), J = {:.10}, primal {:.1e}, dual {:.1e}, {:.3}s",
                case.name,
                opts.scheme,
                sol.status,
                sol.iterations,
                sol.qp_iterations,
                sol.objective,
                sol.residuals.primal,
                sol.residuals.dual,
                sol.wall.as_secs_f64()
            );
            sol
        }
        Err(e) => panic!("{} {:?} N={n}: solve error: {e}", case.name, opts.scheme),
    }
}

fn run(case: &Case, scheme: Scheme, n: usize) -> Solution {
    run_opts(case, &ipm_options(case, scheme, n), n)
}

fn check(case: &Case, sol: &Solution, n: usize, literature_value: f64, tol: f64) {
    assert_eq!(case.reference.expect, Expect::Optimal);
    let want = case.reference.objective(literature_value);
    assert!(
        matches!(sol.status, Status::Optimal | Status::Acceptable),
        "{} N={n}: status {:?} (J = {}, want {want})",
        case.name,
        sol.status,
        sol.objective
    );
    let rel = (sol.objective - want).abs() / want.abs();
    assert!(
        rel <= tol,
        "{} N={n}: J = {:.10}, want {want:.10} (rel. error {rel:.2e} > {tol:.0e})",
        case.name,
        sol.objective
    );
}

fn assert_optimum(case: &Case, scheme: Scheme, n: usize, literature_value: f64, tol: f64) {
    let sol = run(case, scheme, n);
    check(case, &sol, n, literature_value, tol);
}

fn trapezoidal_reproduces_casadi(name: &str) {
    let c = case(name);
    let (n, v) = (c.reference.mesh, c.reference.trapezoidal);
    assert_optimum(&c, Scheme::Trapezoidal, n, v, 1e-5);
}

fn converges(name: &str, scheme: Scheme, n: usize) {
    let c = case(name);
    let v = c.reference.converged;
    assert_optimum(&c, scheme, n, v, 1e-3);
}

const HS: Scheme = Scheme::HermiteSimpson;
const LGR3: Scheme = Scheme::Radau { degree: 3 };

#[test]
fn ipm_trap_double_integrator() {
    trapezoidal_reproduces_casadi("double_integrator");
}
#[test]
fn ipm_trap_brachistochrone() {
    trapezoidal_reproduces_casadi("brachistochrone");
}
#[test]
fn ipm_trap_bryson_denham() {
    trapezoidal_reproduces_casadi("bryson_denham");
}
#[test]
fn ipm_trap_goddard_cops_400() {
    trapezoidal_reproduces_casadi("goddard");
}
#[test]
fn ipm_trap_robot_cops_200() {
    trapezoidal_reproduces_casadi("robot");
}
#[test]
fn ipm_trap_steering_cops_200() {
    trapezoidal_reproduces_casadi("steering");
}
/// From the COPS guess (IPOPT: 677 iterations to −1255.058601). Sensitive:
/// variants of the restoration phase land on another local optimum,
/// −1254.6135 (rel. 3.5e-4).
#[test]
fn ipm_trap_glider_cops_100_from_cops_guess() {
    trapezoidal_reproduces_casadi("glider");
}
#[test]
fn ipm_trap_catalyst_cops_100() {
    trapezoidal_reproduces_casadi("catalyst");
}

#[test]
fn ipm_hs_brachistochrone() {
    converges("brachistochrone", HS, 50);
}
#[test]
fn ipm_hs_bryson_denham() {
    converges("bryson_denham", HS, 50);
}
#[test]
fn ipm_hs_goddard() {
    converges("goddard", HS, 25);
}
#[test]
fn ipm_hs_robot() {
    converges("robot", HS, 50);
}
#[test]
fn ipm_hs_steering() {
    converges("steering", HS, 50);
}
#[test]
fn ipm_hs_glider_100_from_tf_100() {
    let c = problems::Glider {
        tf_guess: 100.0,
        ..Default::default()
    }
    .case()
    .expect("builds");
    let v = c.reference.converged;
    assert_optimum(&c, HS, 100, v, 1e-3);
}
#[test]
fn ipm_lgr3_goddard() {
    converges("goddard", LGR3, 25);
}
#[test]
fn ipm_lgr3_robot() {
    converges("robot", LGR3, 50);
}

#[test]
fn ipm_hs_double_integrator() {
    converges("double_integrator", HS, 50);
}
#[test]
fn ipm_lgr3_double_integrator() {
    converges("double_integrator", LGR3, 50);
}
#[test]
fn ipm_lgr3_brachistochrone() {
    converges("brachistochrone", LGR3, 50);
}
#[test]
fn ipm_lgr3_bryson_denham() {
    converges("bryson_denham", LGR3, 50);
}
#[test]
fn ipm_lgr3_steering() {
    converges("steering", LGR3, 50);
}
/// The SQP does not converge here (`validation.rs`, `hs_catalyst_100`,
/// FIXME(core)); the interior point does (115 iterations): J within 1e-3
/// of the converged value, and equal to IPOPT's HS value at N = 100
/// (−0.0480827, noted in `validation.rs`) to 1e-5.
#[test]
fn ipm_hs_catalyst_100() {
    let c = case("catalyst");
    let sol = run(&c, HS, 100);
    check(&c, &sol, 100, c.reference.converged, 1e-3);
    let ipopt_hs_100 = c.reference.objective(-0.0480827);
    let rel = (sol.objective - ipopt_hs_100).abs() / ipopt_hs_100.abs();
    assert!(rel <= 1e-5, "J = {}, rel {rel:.1e}", sol.objective);
}
#[test]
fn ipm_inconsistent_hs_converges() {
    converges("inconsistent", HS, 50);
}
#[test]
fn ipm_infeasible_hs_ends_locally_infeasible() {
    let c = case("infeasible");
    let sol = run(&c, HS, 30);
    assert_eq!(sol.status, Status::LocallyInfeasible);
}

#[test]
fn ipm_inconsistent_first_linearisation_converges() {
    trapezoidal_reproduces_casadi("inconsistent");
    let c = case("inconsistent");
    let sol = run(&c, Scheme::Trapezoidal, 100);
    assert!(
        (sol.statics[0] - 1.0).abs() < 1e-6,
        "p = {}",
        sol.statics[0]
    );
}

#[test]
fn ipm_infeasible_ends_locally_infeasible() {
    let c = case("infeasible");
    assert_eq!(c.reference.expect, Expect::LocallyInfeasible);
    let sol = run(&c, Scheme::Trapezoidal, 100);
    assert_eq!(
        sol.status,
        Status::LocallyInfeasible,
        "J = {}",
        sol.objective
    );
    assert!(
        sol.residuals.primal > 1e-3,
        "primal {}",
        sol.residuals.primal
    );
}

/// A time limit of zero ends after the first residual evaluation with an
/// honest status and the starting point's residuals.
#[test]
fn ipm_time_limit_is_honest() {
    let c = case("goddard");
    let mut opts = ipm_options(&c, Scheme::Trapezoidal, 50);
    opts.time_limit = Some(std::time::Duration::ZERO);
    let sol = run_opts(&c, &opts, 50);
    assert_eq!(sol.status, Status::TimeLimit);
    assert_eq!(sol.iterations, 0);
    assert!(sol.residuals.primal > 0.0 || sol.residuals.dual > 0.0);
}

/// `Algorithm::Auto` returns the interior point's answer when it converges
/// (the same iterate: same iterations and objective).
#[test]
fn auto_keeps_the_interior_points_converged_answer() {
    let c = case("double_integrator");
    let n = c.reference.mesh;
    let ipm = run(&c, Scheme::Trapezoidal, n);
    let mut opts = c.options(Scheme::Trapezoidal, n);
    opts.algorithm = Algorithm::Auto;
    let auto = run_opts(&c, &opts, n);
    assert_eq!(auto.status, ipm.status);
    assert_eq!(auto.iterations, ipm.iterations);
    assert_eq!(auto.objective, ipm.objective);
}

/// With an iteration limit the interior point cannot meet on Goddard
/// (it needs about 60 there, the SQP about 20), `Algorithm::Auto` falls
/// back to the SQP and reaches the optimum.
#[test]
fn auto_falls_back_to_the_sqp_when_the_interior_point_stops() {
    let c = case("goddard");
    let n = c.reference.mesh;
    let mut opts = ipm_options(&c, Scheme::Trapezoidal, n);
    opts.max_iter = 35;
    let ipm = run_opts(&c, &opts, n);
    assert_eq!(ipm.status, Status::IterationLimit);
    opts.algorithm = Algorithm::Auto;
    let auto = run_opts(&c, &opts, n);
    check(&c, &auto, n, c.reference.trapezoidal, 1e-5);
    assert!(
        auto.wall >= ipm.wall.mul_f64(0.5),
        "the wall time counts both solves"
    );
}

/// The infeasible problem stays infeasible under `Algorithm::Auto`: both
/// solvers fail and the status says so.
#[test]
fn auto_reports_the_infeasible_problem_honestly() {
    let c = case("infeasible");
    let mut opts = c.options(Scheme::Trapezoidal, 50);
    opts.algorithm = Algorithm::Auto;
    let sol = run_opts(&c, &opts, 50);
    assert!(
        !matches!(sol.status, Status::Optimal | Status::Acceptable),
        "status {:?}",
        sol.status
    );
}
