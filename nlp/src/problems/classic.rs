//! Classic problems with closed-form optima.

use super::{single_phase_bounds, Expect, InitialGuess, Reference, Validation, E1, INF};
use crate::ad::{AdProblem, Scalar};
use crate::model::{EvalError, PhaseBounds, PhaseDims, PhaseNames};

fn names(states: &[&str], controls: &[&str], integrals: &[&str]) -> PhaseNames {
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect();
    PhaseNames {
        states: s(states),
        controls: s(controls),
        path: Vec::new(),
        integrals: s(integrals),
    }
}

/// Minimum-time double integrator, rest to rest over distance 1, `|u| <= 1`:
/// `x' = v, v' = u`, minimise `tf`; bang-bang, `tf = 2`.
#[derive(Clone, Copy, Debug, Default)]
pub struct DoubleIntegrator;

impl AdProblem for DoubleIntegrator {
    fn phase_dims(&self, _: usize) -> PhaseDims {
        PhaseDims {
            nx: 2,
            nu: 1,
            npath: 0,
            nint: 0,
        }
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        single_phase_bounds(
            (0.0, INF),
            &[-INF, -INF],
            &[INF, INF],
            &[Some(0.0), Some(0.0)],
            &[Some(1.0), Some(0.0)],
            &[-1.0],
            &[1.0],
        )
    }
    fn phase_names(&self, _: usize) -> PhaseNames {
        names(&["x", "v"], &["u"], &[])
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

impl Validation for DoubleIntegrator {
    const NAME: &'static str = "double_integrator";
    fn guess(&self) -> InitialGuess {
        InitialGuess::single(1.0, |tau| (vec![tau, 1.0], vec![0.0]))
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

/// Brachistochrone in the PSOPT form: `x' = v sin θ, y' = v cos θ,
/// v' = g cos θ` (`y` downwards), from rest at `(0, 0)` to `(2, 2)`,
/// minimise `tf`; exact cycloid time 0.82475914 for `g = 9.8`.
#[derive(Clone, Copy, Debug)]
pub struct Brachistochrone {
    pub g: f64,
    pub xf: f64,
    pub yf: f64,
}

impl Default for Brachistochrone {
    fn default() -> Self {
        Brachistochrone {
            g: 9.8,
            xf: 2.0,
            yf: 2.0,
        }
    }
}

impl AdProblem for Brachistochrone {
    fn phase_dims(&self, _: usize) -> PhaseDims {
        PhaseDims {
            nx: 3,
            nu: 1,
            npath: 0,
            nint: 0,
        }
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        single_phase_bounds(
            (0.0, 10.0),
            &[0.0, 0.0, -20.0],
            &[10.0, 10.0, 20.0],
            &[Some(0.0), Some(0.0), Some(0.0)],
            &[Some(self.xf), Some(self.yf), None],
            &[0.0],
            &[std::f64::consts::PI],
        )
    }
    fn phase_names(&self, _: usize) -> PhaseNames {
        names(&["x", "y", "v"], &["theta"], &[])
    }
    fn num_endpoint(&self) -> usize {
        0
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (Vec::new(), Vec::new())
    }
    fn continuous<S: Scalar>(&self, _: usize, v: &[S], out: &mut [S]) -> Result<(), EvalError> {
        let (speed, theta) = (v[2], v[3]);
        out[0] = speed * theta.sin();
        out[1] = speed * theta.cos();
        out[2] = theta.cos() * self.g;
        Ok(())
    }
    fn endpoint<S: Scalar>(&self, e: &[S], out: &mut [S]) -> Result<(), EvalError> {
        out[0] = e[E1 { nx: 3, nint: 0 }.tf()];
        Ok(())
    }
}

impl Validation for Brachistochrone {
    const NAME: &'static str = "brachistochrone";
    fn guess(&self) -> InitialGuess {
        let (xf, yf) = (self.xf, self.yf);
        let vf = (2.0 * self.g * yf).sqrt();
        InitialGuess::single(1.0, move |tau| {
            (
                vec![xf * tau, yf * tau, vf * tau],
                vec![std::f64::consts::FRAC_PI_4],
            )
        })
    }
    fn reference(&self) -> Reference {
        Reference {
            literature: 0.8247591,
            sign: 1.0,
            mesh: 100,
            trapezoidal: 0.824764068,
            converged: 0.82475914,
            expect: Expect::Optimal,
        }
    }
}

/// Bryson–Denham: `x' = v, v' = u`, `x(0) = 0, v(0) = 1, x(1) = 0,
/// v(1) = −1`, `x <= l`, minimise `∫ u²/2`; for `l = 1/9` the optimum is
/// `4 / (9 l) = 4`.
#[derive(Clone, Copy, Debug)]
pub struct BrysonDenham {
    pub l: f64,
}

impl Default for BrysonDenham {
    fn default() -> Self {
        BrysonDenham { l: 1.0 / 9.0 }
    }
}

impl AdProblem for BrysonDenham {
    fn phase_dims(&self, _: usize) -> PhaseDims {
        PhaseDims {
            nx: 2,
            nu: 1,
            npath: 0,
            nint: 1,
        }
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        single_phase_bounds(
            (1.0, 1.0),
            &[-INF, -INF],
            &[self.l, INF],
            &[Some(0.0), Some(1.0)],
            &[Some(0.0), Some(-1.0)],
            &[-INF],
            &[INF],
        )
    }
    fn phase_names(&self, _: usize) -> PhaseNames {
        names(&["x", "v"], &["u"], &["energy"])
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
        out[2] = v[2].sq() * 0.5;
        Ok(())
    }
    fn endpoint<S: Scalar>(&self, e: &[S], out: &mut [S]) -> Result<(), EvalError> {
        out[0] = e[E1 { nx: 2, nint: 1 }.q(0)];
        Ok(())
    }
}

impl Validation for BrysonDenham {
    const NAME: &'static str = "bryson_denham";
    fn guess(&self) -> InitialGuess {
        InitialGuess::single(1.0, |tau| (vec![0.0, 1.0 - 2.0 * tau], vec![-2.0]))
    }
    fn reference(&self) -> Reference {
        Reference {
            literature: 4.0 / (9.0 * self.l),
            sign: 1.0,
            mesh: 100,
            trapezoidal: 4.00352636,
            converged: 4.0,
            expect: Expect::Optimal,
        }
    }
}
