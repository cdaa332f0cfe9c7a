//! Validation problems with known optima, written once as [`AdProblem`]s.
//!
//! Formulations, constants and initial guesses of the COPS 3.0 problems
//! (Dolan, Moré, Munson 2004) follow their JuMP port (MadNLP/COPSBenchmark.jl);
//! reference values are those of `docs/VALIDATION.md`. Every problem
//! is a plain struct implementing [`AdProblem`]; [`all`] lists them as
//! [`Case`]s: a ready [`AdModel`], its recommended guess and its reference.
//!
//! Objectives are always minimised: a problem that maximises (Goddard's
//! `h(tf)`, the glider's range) minimises the negative, and
//! [`Reference::sign`] converts (`model objective = sign × literature value`).

mod classic;
mod cops;
mod status;

pub use classic::{Brachistochrone, BrysonDenham, DoubleIntegrator};
pub use cops::{Catalyst, Glider, Goddard, Robot, Steering};
pub use status::{Inconsistent, Infeasible};

use std::sync::Arc;

use crate::ad::AdModel;
use crate::model::{EvalError, Model, PhaseBounds};
use crate::{Guess, Mesh, Scheme, SolveOptions};

/// What a solve of a validation problem must end with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Expect {
    /// Converges to the reference value.
    Optimal,
    /// No feasible point exists: must end `LocallyInfeasible`.
    LocallyInfeasible,
}

/// Known values of a problem (see `docs/VALIDATION.md`).
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    /// The literature value, in the literature's sense (e.g. max `h(tf)` = 1.01283).
    pub literature: f64,
    /// `+1` if the model minimises the literature quantity, `−1` if the
    /// literature maximises it (the model then minimises its negative).
    pub sign: f64,
    /// Number of mesh intervals of the literature (COPS) value, if it is a
    /// discretised one; otherwise the mesh the trapezoidal value below is for.
    pub mesh: usize,
    /// Trapezoidal value at `mesh` intervals, literature sense, from the same
    /// transcription in CasADi 3.8.2 + IPOPT 3.14 (tol 1e-8,
    /// `bench/casadi_ocp.py`).
    pub trapezoidal: f64,
    /// The converged (fine mesh / Hermite–Simpson) value, literature sense.
    pub converged: f64,
    pub expect: Expect,
}

impl Reference {
    /// The model objective corresponding to a literature-sense value.
    pub fn objective(&self, literature_value: f64) -> f64 {
        self.sign * literature_value
    }
}

/// `(phase, τ) -> (x, u)`.
pub type TrajectoryFn = Arc<dyn Fn(usize, f64) -> (Vec<f64>, Vec<f64>) + Send + Sync>;

/// A recommended initial guess: phase times, statics, and trajectories as a
/// function of the normalised phase time `τ ∈ [0, 1]`.
#[derive(Clone)]
pub struct InitialGuess {
    /// `(t0, tf)` per phase.
    pub times: Vec<(f64, f64)>,
    pub statics: Vec<f64>,
    /// `(phase, τ) -> (x, u)`.
    pub trajectory: TrajectoryFn,
}

impl std::fmt::Debug for InitialGuess {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InitialGuess")
            .field("times", &self.times)
            .field("statics", &self.statics)
            .finish_non_exhaustive()
    }
}

impl InitialGuess {
    /// Single-phase guess on `[0, tf]` without statics.
    pub fn single(
        tf: f64,
        f: impl Fn(f64) -> (Vec<f64>, Vec<f64>) + Send + Sync + 'static,
    ) -> Self {
        InitialGuess {
            times: vec![(0.0, tf)],
            statics: Vec::new(),
            trajectory: Arc::new(move |_, tau| f(tau)),
        }
    }

    /// Set `opts.guess`, `opts.times_guess` and `opts.statics_guess` from
    /// this guess (trajectories mapped from `τ` to the guessed times).
    pub fn apply(&self, opts: &mut SolveOptions) {
        let times = self.times.clone();
        let traj = Arc::clone(&self.trajectory);
        opts.guess = Guess::Function(Arc::new(move |phase, t| {
            let (t0, tf) = times.get(phase).copied().unwrap_or((0.0, 1.0));
            let len = tf - t0;
            let tau = if len.abs() > 0.0 { (t - t0) / len } else { 0.0 };
            traj(phase, tau.clamp(0.0, 1.0))
        }));
        opts.times_guess = Some(self.times.clone());
        opts.statics_guess = if self.statics.is_empty() {
            None
        } else {
            Some(self.statics.clone())
        };
    }
}

/// A validation problem, ready to solve.
pub struct Case {
    /// Short identifier (`goddard`, `robot`, …).
    pub name: &'static str,
    pub model: Box<dyn Model + Send + Sync>,
    pub guess: InitialGuess,
    pub reference: Reference,
}

impl std::fmt::Debug for Case {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Case")
            .field("name", &self.name)
            .field("guess", &self.guess)
            .field("reference", &self.reference)
            .finish_non_exhaustive()
    }
}

impl Case {
    /// Options for this case: the given scheme on a uniform mesh of `n`
    /// intervals, the recommended guess, everything else default.
    pub fn options(&self, scheme: Scheme, n: usize) -> SolveOptions {
        let mut opts = SolveOptions {
            scheme,
            mesh: vec![Mesh::uniform(n)],
            ..SolveOptions::default()
        };
        self.guess.apply(&mut opts);
        opts
    }
}

/// Something that is a validation problem: an [`AdProblem`](crate::ad::AdProblem)
/// with a name, a guess and a reference.
pub trait Validation: crate::ad::AdProblem + Send + Sync + Sized + 'static {
    const NAME: &'static str;
    fn guess(&self) -> InitialGuess;
    fn reference(&self) -> Reference;

    /// Wrap into a [`Case`] (detects the derivative patterns).
    fn case(self) -> Result<Case, EvalError> {
        let guess = self.guess();
        let reference = self.reference();
        Ok(Case {
            name: Self::NAME,
            model: Box::new(AdModel::new(self)?),
            guess,
            reference,
        })
    }
}

/// Names of all validation problems, in the order of `docs/VALIDATION.md`.
pub const NAMES: [&str; 10] = [
    DoubleIntegrator::NAME,
    Brachistochrone::NAME,
    BrysonDenham::NAME,
    Goddard::NAME,
    Robot::NAME,
    Steering::NAME,
    Glider::NAME,
    Catalyst::NAME,
    Inconsistent::NAME,
    Infeasible::NAME,
];

/// The validation problem called `name` (see [`NAMES`]).
pub fn by_name(name: &str) -> Option<Result<Case, EvalError>> {
    Some(match name {
        DoubleIntegrator::NAME => DoubleIntegrator.case(),
        Brachistochrone::NAME => Brachistochrone::default().case(),
        BrysonDenham::NAME => BrysonDenham::default().case(),
        Goddard::NAME => Goddard::default().case(),
        Robot::NAME => Robot::default().case(),
        Steering::NAME => Steering::default().case(),
        Glider::NAME => Glider::default().case(),
        Catalyst::NAME => Catalyst.case(),
        Inconsistent::NAME => Inconsistent.case(),
        Infeasible::NAME => Infeasible.case(),
        _ => return None,
    })
}

/// All validation problems, in the order of [`NAMES`].
pub fn all() -> Result<Vec<Case>, EvalError> {
    NAMES
        .iter()
        .filter_map(|n| by_name(n))
        .collect::<Result<Vec<_>, _>>()
}

// ---- helpers for writing bounds ------------------------------------------

const INF: f64 = f64::INFINITY;

/// Bounds of a single phase starting at `t0 = 0` with final time in
/// `tf`, states in `[x_lo, x_hi]`, controls in `[u_lo, u_hi]`, fixed or free
/// ends (`None` = free, otherwise fixed at the value), no path constraints.
#[allow(clippy::too_many_arguments)]
fn single_phase_bounds(
    tf: (f64, f64),
    x_lo: &[f64],
    x_hi: &[f64],
    x0: &[Option<f64>],
    xf: &[Option<f64>],
    u_lo: &[f64],
    u_hi: &[f64],
) -> PhaseBounds {
    let fix = |v: &[Option<f64>], lo: bool| -> Vec<f64> {
        v.iter()
            .map(|o| match o {
                Some(x) => *x,
                None if lo => -INF,
                None => INF,
            })
            .collect()
    };
    PhaseBounds {
        t0: (0.0, 0.0),
        tf,
        duration: (0.0, INF),
        x_lo: x_lo.to_vec(),
        x_hi: x_hi.to_vec(),
        x0_lo: fix(x0, true),
        x0_hi: fix(x0, false),
        xf_lo: fix(xf, true),
        xf_hi: fix(xf, false),
        u_lo: u_lo.to_vec(),
        u_hi: u_hi.to_vec(),
        path_lo: Vec::new(),
        path_hi: Vec::new(),
    }
}

/// Endpoint input layout of a single phase with `nx` states and `nint`
/// integrals: indices of `t0`, `x0[i]`, `tf`, `xf[i]`, `Q[i]`, `p[i]`.
#[derive(Clone, Copy, Debug)]
struct E1 {
    nx: usize,
    nint: usize,
}

impl E1 {
    #[allow(dead_code)]
    fn t0(&self) -> usize {
        0
    }
    #[allow(dead_code)]
    fn x0(&self, i: usize) -> usize {
        1 + i
    }
    fn tf(&self) -> usize {
        1 + self.nx
    }
    fn xf(&self, i: usize) -> usize {
        2 + self.nx + i
    }
    fn q(&self, i: usize) -> usize {
        2 + 2 * self.nx + i
    }
    fn p(&self, i: usize) -> usize {
        2 + 2 * self.nx + self.nint + i
    }
}
