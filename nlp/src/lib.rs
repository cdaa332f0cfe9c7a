//! `tgx-nlp`: direct collocation and the NLP solvers, for any
//! [`Model`] (the boundary in `tgx-problem`, re-exported as [`model`]).
//!
//! Knows nothing of T-graphs (cities, functionals, orders): `tgx-runtime`
//! turns a T-graph problem into a [`Model`] and solves it through
//! [`solve`]. Never depends on the compiler crates.
//!
//! # Stages
//!
//! ```text
//! impl Model ──► transcribe (mesh, scheme, variable layout, guess)
//!            ──► nlp   (sparse constraint Jacobian and Lagrangian Hessian in CSC,
//!                       patterns computed once, per-node Hessian blocks made PSD)
//!            ──► ipm   (primal-dual interior point, one sparse LDLᵀ per
//!                       iteration; the default, [`Algorithm::Auto`])
//!                or sqp   (clarabel QP subproblems updated in place behind a
//!                       warm-started active-set QP, filter or l1 merit line
//!                       search with second-order correction, elastic QP,
//!                       feasibility restoration; Auto's fallback)
//!            ──► Solution { status, objective, phases, … }
//! ```
//!
//! # Use
//!
//! ```ignore
//! let opts = SolveOptions {
//!     scheme: Scheme::HermiteSimpson,
//!     mesh: vec![Mesh::uniform(100)],
//!     ..SolveOptions::default()
//! };
//! let sol = tgx_runtime::solve(&my_model, &opts)?;   // Err only for model/size errors
//! assert_eq!(sol.status, Status::Optimal);
//! let (x, u) = sol.phases[0].interpolate(0.3);
//! ```
//!
//! # Transcription
//!
//! Each phase `k` lives on `t ∈ [t0_k, tf_k]`; nodes sit at fixed fractions
//! `τ ∈ [0, 1]` of the phase, `t = t0 + (tf − t0) τ`, so they move with free
//! times. Decision variables, in order: for every phase the node values
//! `x_j, u_j` (node-major), then `t0, tf`, then the integral values `Q`; then the
//! statics `p`. Integrals are NLP variables tied by quadrature equalities
//! `Q − (tf − t0) Σ_j w_j q(v_j) = 0`.
//!
//! * [`Scheme::Trapezoidal`]: nodes at mesh points, `x_{i+1} − x_i = h/2 (f_i + f_{i+1})`.
//! * [`Scheme::HermiteSimpson`]: *separated* form; the interval midpoint is a
//!   node of its own (state and control), with the Hermite interpolation and the
//!   Simpson defect as constraints. Path constraints hold at midpoints too.
//! * [`Scheme::Radau`]: Legendre–Gauss–Radau collocation of the given degree
//!   `K` on every mesh interval (`K` collocation points including the interval
//!   start, plus the non-collocated interval end shared with the next interval).
//!   The phase's final node is not collocated and carries no control; its
//!   control in the [`PhaseSolution`] is extrapolated.
//!
//! # Statuses and errors
//!
//! A solve that does not converge is still `Ok(Solution)` with an honest
//! [`Status`], the best iterate found and its [`Residuals`]. [`SolveError`] is
//! for inconsistent sizes and for a model function returning a domain error or
//! a non-finite value (the error names the function, phase, node and variable).

pub mod ad;
pub mod problems;
pub mod sparse;

pub mod colloc;
mod ipm;
mod kkt;
mod nlp;
mod pdas;
mod qp;
#[cfg(test)]
mod selftest;
mod solver;
mod sqp;
mod transcribe;

use std::sync::Arc;
use std::time::Duration;

pub use model::{endpoint_len, EvalError, Model, Pattern, PhaseBounds, PhaseDims, PhaseNames};
/// The model boundary, from `tgx-problem`.
pub use tgx_problem::model;

/// Collocation scheme, the same for every phase.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scheme {
    Trapezoidal,
    HermiteSimpson,
    /// Legendre–Gauss–Radau with `degree` collocation points per interval (1..=12).
    Radau {
        degree: usize,
    },
    /// Piecewise-constant (zero-order hold) controls: one control per mesh
    /// interval, the state defect `x_{i+1} − x_i = h/2 (f(x_i, u_i) +
    /// f(x_{i+1}, u_i))` and path constraints at both ends of every interval
    /// with that interval's control. Exact for dynamics linear in the states
    /// with constant input (integrators, the double integrator), and a bound
    /// `|u| ≤ umax` or a convex bound on states that are linear in time
    /// inside an interval holds between the nodes, not only at them — the
    /// scheme for bang-bang controls (docs/SOLVING.md §4). Interpolation: `u`
    /// constant on `[t_i, t_{i+1})`, `x` quadratic with `x'` linear between
    /// the two end evaluations.
    PiecewiseConstant,
}

/// A mesh for one phase: interval lengths as fractions of the phase.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Positive fractions summing to 1 (they are renormalised if not).
    pub intervals: Vec<f64>,
}

impl Mesh {
    /// `n` intervals of equal length.
    pub fn uniform(n: usize) -> Mesh {
        let n = n.max(1);
        Mesh {
            intervals: vec![1.0 / n as f64; n],
        }
    }
}

/// A trajectory guess as a function `(phase, t) -> (x, u)`.
pub type GuessFn = Arc<dyn Fn(usize, f64) -> (Vec<f64>, Vec<f64>) + Send + Sync>;

/// Initial guess of the trajectories.
#[derive(Clone, Default)]
pub enum Guess {
    /// Linear interpolation between the initial and final state guesses (fixed
    /// boundary values, else midpoints of finite bounds, else 0); controls at
    /// the midpoint of their bounds (or 0, clipped into finite bounds).
    #[default]
    Linear,
    /// `(phase, t) -> (x, u)` evaluated at every node.
    Function(GuessFn),
    /// A previous solution interpolated onto the new mesh (its times and
    /// statics are used unless [`SolveOptions::times_guess`] /
    /// [`SolveOptions::statics_guess`] are given).
    Solution(Box<Solution>),
}

impl std::fmt::Debug for Guess {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Guess::Linear => write!(f, "Linear"),
            Guess::Function(_) => write!(f, "Function(..)"),
            Guess::Solution(_) => write!(f, "Solution(..)"),
        }
    }
}

/// Scaling of one phase's variables (`value = scale * scaled value`).
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseScaling {
    pub x: Vec<f64>,
    pub u: Vec<f64>,
    /// Scale of `t0` and `tf`.
    pub t: f64,
}

/// Variable scaling.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Scaling {
    /// From bounds: a variable with finite bounds is scaled by `hi − lo`,
    /// others by 1. Defects are scaled like their state, other constraints and
    /// the objective by their gradient at the initial guess (IPOPT style,
    /// never scaled up).
    #[default]
    Auto,
    /// No scaling at all.
    None,
    /// Given variable scales (constraints and objective as in `Auto`).
    Manual {
        phases: Vec<PhaseScaling>,
        statics: Vec<f64>,
    },
}

/// Options of [`solve`]. Every field has a documented default.
#[derive(Clone, Debug)]
pub struct SolveOptions {
    /// Collocation scheme. Default `HermiteSimpson`.
    pub scheme: Scheme,
    /// One mesh per phase; an empty vector (the default) means
    /// `Mesh::uniform(50)` for every phase, one entry means "the same for all".
    pub mesh: Vec<Mesh>,
    /// Tolerance on the scaled primal, dual and complementarity residuals.
    /// Default 1e-8.
    pub tol: f64,
    /// Acceptable level: after `acceptable_iter` consecutive iterations below
    /// it (or at the iteration/time limit) the status is `Acceptable`. Default 1e-6.
    pub acceptable_tol: f64,
    /// Default 15.
    pub acceptable_iter: usize,
    /// Maximum SQP iterations. Default 500.
    pub max_iter: usize,
    /// Wall-clock limit. Default none.
    pub time_limit: Option<Duration>,
    /// Print an IPOPT-style iteration log to stderr. Default false.
    pub verbose: bool,
    /// Trajectory guess. Default [`Guess::Linear`].
    pub guess: Guess,
    /// `(t0, tf)` guesses per phase; default from bounds.
    pub times_guess: Option<Vec<(f64, f64)>>,
    /// Guess of the statics; default from bounds.
    pub statics_guess: Option<Vec<f64>>,
    /// Variable scaling. Default [`Scaling::Auto`].
    pub scaling: Scaling,
    /// Step acceptance. Default [`LineSearch::Filter`].
    pub line_search: LineSearch,
    /// NLP algorithm. Default [`Algorithm::Auto`] (the interior point, the
    /// SQP when it does not converge), as `tgxc solve` uses.
    pub algorithm: Algorithm,
    /// Called after every NLP iteration (both algorithms) with where the
    /// solve stands: front ends print progress from it. `None`: silent.
    pub progress: Option<Progress>,
    /// The interior point's first barrier parameter. Default `None`:
    /// IPOPT's 0.1. A start at (or near) a previous answer wants a small
    /// one (IPOPT's warm-start advice: 1e-4 … 1e-6), or the first barrier
    /// problems pull the iterate back into the interior, far from it.
    pub mu_init: Option<f64>,
}

/// Where an NLP solve stands, for [`SolveOptions::progress`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Iterate {
    /// `"interior point"` or `"SQP"`.
    pub algorithm: &'static str,
    pub iteration: usize,
    /// The NLP's objective at the iterate.
    pub objective: f64,
    /// Scaled constraint violation and dual residual.
    pub primal: f64,
    pub dual: f64,
    /// Seconds since this NLP solve started.
    pub elapsed: f64,
}

/// A progress callback ([`SolveOptions::progress`]).
#[derive(Clone)]
pub struct Progress(pub Arc<dyn Fn(&Iterate) + Send + Sync>);

impl std::fmt::Debug for Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Progress(..)")
    }
}

/// Which NLP algorithm [`solve`] runs on the transcription.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Algorithm {
    /// SQP with clarabel QP subproblems (`sqp.rs`).
    Sqp,
    /// Primal-dual interior point in the form of IPOPT (Wächter & Biegler
    /// 2006): one sparse LDLᵀ factorisation of the KKT matrix per step,
    /// filter line search, inertia correction (`ipm.rs`). `line_search` is
    /// ignored (always the filter); `iterations` counts interior-point
    /// iterations and `qp_iterations` KKT factorisations.
    InteriorPoint,
    /// The interior point first; when it stops without converging
    /// (`Optimal` / `Acceptable`), the SQP from the same start within what
    /// is left of the time limit, keeping whichever answer converged (or,
    /// neither, the one with the smaller primal residual). The strategies
    /// also fall back when the interior point's answer fails the exact
    /// verification. The default: the interior point is 2.4–20× faster
    /// than the SQP on the benchmark set (median 8.8×,
    /// `bench/results/runtime*.md`).
    #[default]
    Auto,
}

impl Algorithm {
    /// The first algorithm [`Algorithm::Auto`] runs, else `self`.
    pub fn first(self) -> Algorithm {
        match self {
            Algorithm::Auto => Algorithm::InteriorPoint,
            a => a,
        }
    }
}

/// How the SQP accepts a step along the QP direction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LineSearch {
    /// Filter line search (Fletcher–Leyffer, in the form of Wächter &
    /// Biegler's IPOPT): a trial point is accepted when it improves the
    /// objective or the constraint violation enough and is not dominated by
    /// an earlier point; a second-order correction is tried after a
    /// rejected full step.
    #[default]
    Filter,
    /// Backtracking on the l1 merit `f + ν‖c‖₁` with an increasing penalty.
    Merit,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            scheme: Scheme::HermiteSimpson,
            mesh: Vec::new(),
            tol: 1e-8,
            acceptable_tol: 1e-6,
            acceptable_iter: 15,
            max_iter: 500,
            time_limit: None,
            verbose: false,
            guess: Guess::Linear,
            times_guess: None,
            statics_guess: None,
            scaling: Scaling::Auto,
            line_search: LineSearch::default(),
            algorithm: Algorithm::default(),
            progress: None,
            mu_init: None,
        }
    }
}

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// All scaled residuals below `tol`.
    Optimal,
    /// Residuals below `acceptable_tol` (but not `tol`).
    Acceptable,
    /// Converged to a stationary point of the constraint violation that is not feasible.
    LocallyInfeasible,
    IterationLimit,
    TimeLimit,
    /// The QP solver or the line search failed for good.
    NumericalFailure,
}

/// Scaled KKT residuals (max norms).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Residuals {
    /// Constraint and bound violation.
    pub primal: f64,
    /// Gradient of the Lagrangian (IPOPT-style scaled by multiplier size).
    pub dual: f64,
    /// Complementarity of inequality multipliers and slacks.
    pub compl: f64,
}

/// Solution of one phase.
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseSolution {
    pub scheme: Scheme,
    /// Node times.
    pub t: Vec<f64>,
    /// States per node.
    pub x: Vec<Vec<f64>>,
    /// Controls per node (for Radau the final node's control is extrapolated).
    pub u: Vec<Vec<f64>>,
    /// Dynamics `f = x'` per node (for the final Radau node: from the interpolant).
    pub xdot: Vec<Vec<f64>>,
    /// Integral values `Q`.
    pub integrals: Vec<f64>,
    pub t0: f64,
    pub tf: f64,
    /// Node index at which each mesh interval starts, plus the last node.
    pub interval_nodes: Vec<usize>,
    /// Multipliers of the defect constraints, one vector per defect row group
    /// (an estimate of the costates up to quadrature weights).
    pub defect_multipliers: Vec<Vec<f64>>,
}

/// The result of [`solve`].
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    pub status: Status,
    /// Objective `J` (as the model defines it: minimised).
    pub objective: f64,
    pub phases: Vec<PhaseSolution>,
    pub statics: Vec<f64>,
    /// SQP iterations.
    pub iterations: usize,
    /// Total QP iterations: clarabel's interior-point iterations plus the
    /// active-set solver's set iterations (each one factorisation, except
    /// a second-order correction that reuses the factor).
    pub qp_iterations: usize,
    pub residuals: Residuals,
    /// Multipliers of the endpoint constraints `b`.
    pub endpoint_multipliers: Vec<f64>,
    pub wall: Duration,
}

/// ` in phase 1 at node 0`, ` at the endpoint` — where an error happened.
fn place(phase: Option<usize>, node: Option<usize>) -> String {
    match (phase, node) {
        (Some(k), Some(j)) => format!(" in phase {k} at node {j}"),
        (Some(k), None) => format!(" in phase {k}"),
        (None, Some(j)) => format!(" at node {j}"),
        (None, None) => " at the endpoint".into(),
    }
}

/// Errors that stop a solve (a non-converged solve is not an error).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// A model function returned a non-finite value.
    #[error("non-finite value {value} from `{function}`{}, {variable}", place(*phase, *node))]
    NonFinite {
        function: String,
        phase: Option<usize>,
        node: Option<usize>,
        /// The output component (and for derivatives the input), e.g. `f[x1] / d u0`.
        variable: String,
        value: f64,
    },
    /// A model function reported a domain error.
    #[error("model error{}: {error}", place(*phase, *node))]
    Eval {
        phase: Option<usize>,
        node: Option<usize>,
        error: EvalError,
    },
    /// Sizes, patterns or options that do not fit together.
    #[error("invalid problem: {0}")]
    Invalid(String),
}

/// Transcribe `model` and solve it by SQP or by the interior-point method
/// ([`SolveOptions::algorithm`]). See the crate documentation.
pub fn solve(model: &dyn Model, opts: &SolveOptions) -> Result<Solution, SolveError> {
    match opts.algorithm {
        Algorithm::Sqp => sqp::solve(model, opts),
        Algorithm::InteriorPoint => ipm::solve(model, opts),
        Algorithm::Auto => {
            let first = ipm::solve(model, opts);
            let converged = |s: &Solution| matches!(s.status, Status::Optimal | Status::Acceptable);
            if first.as_ref().is_ok_and(converged) {
                return first;
            }
            let Some(so) =
                fallback_options(opts, first.as_ref().map_or(Duration::ZERO, |s| s.wall))
            else {
                return first;
            };
            let second = sqp::solve(model, &so);
            match (first, second) {
                (Ok(a), Ok(b)) => {
                    let wall = a.wall + b.wall;
                    let keep_b = converged(&b) || b.residuals.primal < a.residuals.primal;
                    let mut s = if keep_b { b } else { a };
                    s.wall = wall;
                    Ok(s)
                }
                (Err(_), b) => b,
                (a, Err(_)) => a,
            }
        }
    }
}

/// Options of the SQP fallback of [`Algorithm::Auto`] after a first solve
/// that took `spent`: the same options with the remaining time limit, or
/// `None` when no time is left.
pub fn fallback_options(opts: &SolveOptions, spent: Duration) -> Option<SolveOptions> {
    let mut so = opts.clone();
    so.algorithm = Algorithm::Sqp;
    if let Some(l) = opts.time_limit {
        let left = l.checked_sub(spent)?;
        if left < Duration::from_millis(50) {
            return None;
        }
        so.time_limit = Some(left);
    }
    Some(so)
}

impl PhaseSolution {
    /// State and control at time `t` (clamped into `[t0, tf]`), interpolated
    /// consistently with the scheme: linear (trapezoidal), cubic Hermite states
    /// and quadratic controls (Hermite–Simpson), Lagrange polynomials on each
    /// interval (Radau).
    pub fn interpolate(&self, t: f64) -> (Vec<f64>, Vec<f64>) {
        colloc::interpolate(self, t)
    }
}
