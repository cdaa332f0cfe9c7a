//! Problems that test statuses rather than values.

use super::{single_phase_bounds, Expect, InitialGuess, Reference, Validation, E1, INF};
use crate::ad::{AdProblem, Scalar};
use crate::model::{EvalError, PhaseBounds, PhaseDims, PhaseNames};

fn di_names() -> PhaseNames {
    PhaseNames {
        states: vec!["x".into(), "v".into()],
        controls: vec!["u".into()],
        path: Vec::new(),
        integrals: Vec::new(),
    }
}

const DI: PhaseDims = PhaseDims {
    nx: 2,
    nu: 1,
    npath: 0,
    nint: 0,
};

/// Minimum-time double integrator whose travel distance is a static `p`
/// with `p ∈ [0.25, 1.2]` and `p² = 1` (so `p = 1`, `tf = 2`), guessed at
/// `p = 0.25`: the linearisation `2·0.25·Δp = 1 − 0.0625` asks for
/// `Δp = 1.875`, beyond the upper bound, so the **first QP is
/// inconsistent** and the elastic mode must recover.
#[derive(Clone, Copy, Debug, Default)]
pub struct Inconsistent;

impl AdProblem for Inconsistent {
    fn num_static(&self) -> usize {
        1
    }
    fn static_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![0.25], vec![1.2])
    }
    fn static_names(&self) -> Vec<String> {
        vec!["distance".into()]
    }
    fn phase_dims(&self, _: usize) -> PhaseDims {
        DI
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        single_phase_bounds(
            (0.0, INF),
            &[-INF, -INF],
            &[INF, INF],
            &[Some(0.0), Some(0.0)],
            &[None, Some(0.0)],
            &[-1.0],
            &[1.0],
        )
    }
    fn phase_names(&self, _: usize) -> PhaseNames {
        di_names()
    }
    fn num_endpoint(&self) -> usize {
        2
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![0.0, 1.0], vec![0.0, 1.0])
    }
    fn endpoint_names(&self) -> Vec<String> {
        vec!["x(tf) = p".into(), "p^2 = 1".into()]
    }
    fn continuous<S: Scalar>(&self, _: usize, v: &[S], out: &mut [S]) -> Result<(), EvalError> {
        out[0] = v[1];
        out[1] = v[2];
        Ok(())
    }
    fn endpoint<S: Scalar>(&self, e: &[S], out: &mut [S]) -> Result<(), EvalError> {
        let l = E1 { nx: 2, nint: 0 };
        let p = e[l.p(0)];
        out[0] = e[l.tf()];
        out[1] = e[l.xf(0)] - p;
        out[2] = p.sq();
        Ok(())
    }
}

impl Validation for Inconsistent {
    const NAME: &'static str = "inconsistent";
    fn guess(&self) -> InitialGuess {
        let mut g = InitialGuess::single(1.0, |tau| (vec![0.25 * tau, 0.25], vec![0.0]));
        g.statics = vec![0.25];
        g
    }
    fn reference(&self) -> Reference {
        Reference {
            literature: 2.0,
            sign: 1.0,
            mesh: 100,
            trapezoidal: 2.000200111,
            converged: 2.0,
            expect: Expect::Optimal,
        }
    }
}

/// Rest-to-rest double integrator over distance 1 with `|u| <= 1` in the
/// fixed time `tf = 1` (at least 2 is needed): no feasible point exists, a
/// solve must end `LocallyInfeasible`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Infeasible;

impl AdProblem for Infeasible {
    fn phase_dims(&self, _: usize) -> PhaseDims {
        DI
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        single_phase_bounds(
            (1.0, 1.0),
            &[-INF, -INF],
            &[INF, INF],
            &[Some(0.0), Some(0.0)],
            &[Some(1.0), Some(0.0)],
            &[-1.0],
            &[1.0],
        )
    }
    fn phase_names(&self, _: usize) -> PhaseNames {
        di_names()
    }
    fn num_endpoint(&self) -> usize {
        0
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (Vec::new(), Vec::new())
    }
    fn continuous<S: Scalar>(&self, _: usize, v: &[S], out: &mut [S]) -> Result<(), EvalError> {
        out[0] = v[1];
        out[1] = v[2];
        Ok(())
    }
    fn endpoint<S: Scalar>(&self, e: &[S], out: &mut [S]) -> Result<(), EvalError> {
        out[0] = e[E1 { nx: 2, nint: 0 }.tf()];
        Ok(())
    }
}

impl Validation for Infeasible {
    const NAME: &'static str = "infeasible";
    fn guess(&self) -> InitialGuess {
        InitialGuess::single(1.0, |tau| (vec![tau, 1.0], vec![0.0]))
    }
    fn reference(&self) -> Reference {
        Reference {
            literature: f64::NAN,
            sign: 1.0,
            mesh: 100,
            trapezoidal: f64::NAN,
            converged: f64::NAN,
            expect: Expect::LocallyInfeasible,
        }
    }
}
