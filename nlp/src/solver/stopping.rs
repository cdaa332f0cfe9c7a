//! The stopping rules both NLP solvers share.

use std::time::Instant;

use crate::{SolveOptions, Status};

/// The stopping rules both NLP solvers share: `Acceptable` after
/// `opts.acceptable_iter` consecutive iterates that `count`, then the
/// iteration and time limits ([`limit_status`], `Acceptable` there when
/// the current iterate is `acceptable`); and the stall rule
/// ([`Stopping::stalled`]).
pub(crate) struct Stopping {
    n_accept: usize,
    n_stall: usize,
    f_prev: f64,
}

impl Default for Stopping {
    fn default() -> Self {
        Stopping {
            n_accept: 0,
            n_stall: 0,
            f_prev: f64::NAN,
        }
    }
}

impl Stopping {
    /// IPOPT's `acceptable_obj_change_tol`: true after
    /// `opts.acceptable_iter` consecutive iterates that are `feasible` (to
    /// the acceptable tolerance) with an objective `f` that no longer moves
    /// (1e-10 relative), while the dual residual stalls at most 1e6× the
    /// acceptable tolerance (degenerate multipliers, e.g. duplicated rows
    /// of a control-only path constraint under piecewise-constant controls;
    /// or an interior point circling an optimum at μ_min).
    pub(crate) fn stalled(
        &mut self,
        feasible: bool,
        f: f64,
        dual: f64,
        opts: &SolveOptions,
    ) -> bool {
        if feasible && (f - self.f_prev).abs() <= 1e-10 * f.abs().max(1.0) {
            self.n_stall += 1;
        } else {
            self.n_stall = 0;
        }
        self.f_prev = f;
        self.n_stall >= opts.acceptable_iter.max(1) && dual <= 1e6 * opts.acceptable_tol.max(1e-12)
    }

    pub(crate) fn check(
        &mut self,
        count: bool,
        acceptable: bool,
        iter: usize,
        start: Instant,
        opts: &SolveOptions,
    ) -> Option<Status> {
        if count {
            self.n_accept += 1;
            if self.n_accept >= opts.acceptable_iter {
                return Some(Status::Acceptable);
            }
        } else {
            self.n_accept = 0;
        }
        limit_status(iter, acceptable, start, opts)
    }
}

pub(crate) fn limit_status(
    iter: usize,
    acceptable: bool,
    start: Instant,
    opts: &SolveOptions,
) -> Option<Status> {
    let limit = if iter >= opts.max_iter {
        Status::IterationLimit
    } else if opts.time_limit.is_some_and(|tl| start.elapsed() >= tl) {
        Status::TimeLimit
    } else {
        return None;
    };
    Some(if acceptable {
        Status::Acceptable
    } else {
        limit
    })
}
