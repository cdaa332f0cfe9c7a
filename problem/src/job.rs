//! What a front end hands the solve pipeline (`tgx_runtime::pipeline::solve`):
//! the problem, the model as written when the problem is a reformulation,
//! and the objective's sense. Generated model code builds it
//! (`<model>::job(&data)`), so it lives here, without the solver.

use crate::tgraph::Problem;

/// What a front end hands the pipeline.
pub struct Job {
    /// The problem solved.
    pub problem: Problem,
    /// The model as written when [`Job::problem`] is a reformulation with
    /// auxiliary controls appended after the model's: the answer is judged
    /// against it (its objective, functionals and checks are the ones
    /// reported), without the auxiliary controls.
    pub judge: Option<Problem>,
    /// The model maximises: its objective is `-J`.
    pub maximize: bool,
}

impl Job {
    /// A job solving `problem` as written (minimised `J`).
    pub fn new(problem: Problem) -> Job {
        Job {
            problem,
            judge: None,
            maximize: false,
        }
    }
}
