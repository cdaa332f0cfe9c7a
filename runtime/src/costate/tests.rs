//! Costates against closed forms, the Hamiltonian against its known
//! constant, per scheme.

use super::*;
use crate::ad::{AdModel, AdProblem, Scalar};
use crate::model::{EvalError, PhaseBounds, PhaseDims};
use crate::problems;
use crate::{solve, Algorithm, Mesh, SolveOptions, Status};

const INF: f64 = f64::INFINITY;

const SCHEMES: [Scheme; 5] = [
    Scheme::Trapezoidal,
    Scheme::HermiteSimpson,
    Scheme::PiecewiseConstant,
    Scheme::Radau { degree: 3 },
    Scheme::Radau { degree: 1 },
];

fn bounds(nx: usize, x0: &[f64], xf: &[Option<f64>], tf: (f64, f64)) -> PhaseBounds {
    PhaseBounds {
        t0: (0.0, 0.0),
        tf,
        duration: (0.0, INF),
        x_lo: vec![-INF; nx],
        x_hi: vec![INF; nx],
        x0_lo: x0.to_vec(),
        x0_hi: x0.to_vec(),
        xf_lo: xf.iter().map(|v| v.unwrap_or(-INF)).collect(),
        xf_hi: xf.iter().map(|v| v.unwrap_or(INF)).collect(),
        u_lo: vec![-INF],
        u_hi: vec![INF],
        path_lo: Vec::new(),
        path_hi: Vec::new(),
    }
}

/// Rest to rest: `x' = v, v' = u`, `(0, 0) → (1, 0)` on `[0, 1]`, minimise
/// `∫ u²/2`. `u = 6 − 12t`, `λ_x = −12`, `λ_v = 12t − 6`, `H = −18`.
struct RestToRest;

impl AdProblem for RestToRest {
    fn phase_dims(&self, _: usize) -> PhaseDims {
        PhaseDims {
            nx: 2,
            nu: 1,
            npath: 0,
            nint: 1,
        }
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        bounds(2, &[0.0, 0.0], &[Some(1.0), Some(0.0)], (1.0, 1.0))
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
        out[0] = e[6];
        Ok(())
    }
}

/// `x' = u`, `x(0) = 1`, `x(T)` free, minimise `∫ (x² + u²)/2` on
/// `[0, T]`: `λ = sinh(T − t) / cosh T`, `H = 1 / (2 cosh² T)`. The
/// running cost is written as `2 · Q` with the integrand `(x² + u²)/4`, so
/// the weight `∂J/∂Q = 2` matters.
struct Riccati {
    t: f64,
}

impl AdProblem for Riccati {
    fn phase_dims(&self, _: usize) -> PhaseDims {
        PhaseDims {
            nx: 1,
            nu: 1,
            npath: 0,
            nint: 1,
        }
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        bounds(1, &[1.0], &[None], (self.t, self.t))
    }
    fn num_endpoint(&self) -> usize {
        0
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (Vec::new(), Vec::new())
    }
    fn continuous<S: Scalar>(&self, _: usize, v: &[S], out: &mut [S]) -> Result<(), EvalError> {
        out[0] = v[1];
        out[1] = (v[0].sq() + v[1].sq()) * 0.25;
        Ok(())
    }
    fn endpoint<S: Scalar>(&self, e: &[S], out: &mut [S]) -> Result<(), EvalError> {
        out[0] = e[4] * 2.0;
        Ok(())
    }
}

fn solved(model: &dyn Model, scheme: Scheme, n: usize, opts: SolveOptions) -> Solution {
    let opts = SolveOptions {
        scheme,
        mesh: vec![Mesh::uniform(n)],
        algorithm: Algorithm::InteriorPoint,
        tol: 1e-10,
        ..opts
    };
    let sol = solve(model, &opts).unwrap();
    assert!(
        matches!(sol.status, Status::Optimal | Status::Acceptable),
        "{scheme:?}: {:?}",
        sol.status
    );
    sol
}

/// Max over estimates and states of `|λ − exact(t)|`.
fn costate_error(est: &Estimate, exact: &dyn Fn(f64) -> Vec<f64>) -> f64 {
    let pc = &est.phases[0];
    let mut err: f64 = 0.0;
    for (t, l) in pc.t.iter().zip(&pc.lambda) {
        for (a, b) in l.iter().zip(exact(*t)) {
            err = err.max((a - b).abs());
        }
    }
    err
}

/// One scheme's figures on a mesh of `n` intervals.
#[derive(Clone, Copy, Debug)]
struct Figures {
    /// Max over estimates and states of `|λ − exact|`.
    costate: f64,
    /// `|mean H − exact|`.
    mean: f64,
    /// `max |H − mean|`.
    deviation: f64,
}

fn measure(
    model: &dyn Model,
    scheme: Scheme,
    n: usize,
    lam: &dyn Fn(f64) -> Vec<f64>,
    h: f64,
) -> Figures {
    let sol = solved(model, scheme, n, SolveOptions::default());
    let est = estimate(model, &sol).unwrap();
    // The estimates satisfy the NLP's own control stationarity `u = −λ_v`
    // (both problems have `H_u = u + λ_last`): a check of the mapping
    // independent of the discretisation error. Not where the NLP's control
    // sees another costate: the trapezoidal end nodes (their control is
    // stationary with the end interval's middle value), the
    // piecewise-constant controls (one per interval, stationary with the
    // interval middle's) and Radau's final node (no control).
    let pc = &est.phases[0];
    for (e, &j) in pc.nodes.iter().enumerate() {
        let (u, l) = (sol.phases[0].u[j][0], *pc.lambda[e].last().unwrap());
        let end = scheme == Scheme::Trapezoidal && (e == 0 || e + 1 == pc.nodes.len());
        let radau_end = matches!(scheme, Scheme::Radau { .. }) && e + 1 == pc.nodes.len();
        if !end && !radau_end && scheme != Scheme::PiecewiseConstant {
            assert!(
                (u + l).abs() < 1e-6 * (1.0 + l.abs()),
                "{scheme:?} t = {}: u {u}, λ {l}",
                pc.t[e]
            );
        }
    }
    let s = est.stats().unwrap();
    let f = Figures {
        costate: costate_error(&est, lam),
        mean: (s.mean - h).abs(),
        deviation: s.max_deviation,
    };
    eprintln!(
        "{scheme:?} n = {n}: costate error {:.2e}, H mean error {:.2e}, H deviation {:.2e}",
        f.costate, f.mean, f.deviation
    );
    f
}

/// Per scheme: the order of the costate error in `h` and bounds at
/// `n = 40` on the costate error, the mean's error and the deviation.
fn check(
    model: &dyn Model,
    lam: &dyn Fn(f64) -> Vec<f64>,
    h: f64,
    tol: &dyn Fn(Scheme) -> [f64; 3],
) {
    for &scheme in &SCHEMES {
        let order = match scheme {
            Scheme::Radau { degree: 1 } => 1.0,
            Scheme::Radau { .. } => 3.0,
            _ => 2.0,
        };
        let coarse = measure(model, scheme, 20, lam, h);
        let fine = measure(model, scheme, 40, lam, h);
        let [tc, tm, td] = tol(scheme);
        assert!(
            fine.costate < tc && fine.mean < tm && fine.deviation < td,
            "{scheme:?}: {fine:?}"
        );
        // Exact (to rounding) or converging at the scheme's order.
        if coarse.costate > 1e-9 {
            let seen = (coarse.costate / fine.costate).log2();
            assert!(
                seen > order - 0.3,
                "{scheme:?}: order {seen:.2}, {coarse:?} -> {fine:?}"
            );
        }
    }
}

/// Measured at n = 40 (n = 20 in parentheses), costate error:
/// trapezoidal 2.9e-2 (1.2e-1, the NLP's own λ_x = −12.46 at n = 20),
/// Hermite–Simpson and Radau 3 exact to rounding, zoh 7.5e-3 (3.0e-2),
/// Radau 1 1.6e-1 (3.1e-1).
#[test]
fn rest_to_rest_costates_match_the_closed_form() {
    let model = AdModel::new(RestToRest).unwrap();
    let lam = |t: f64| vec![-12.0, 12.0 * t - 6.0];
    check(&model, &lam, -18.0, &|s| match s {
        Scheme::Trapezoidal => [4e-2, 8e-2, 2e-2],
        Scheme::PiecewiseConstant => [1e-2, 2e-2, 1e-9],
        Scheme::Radau { degree: 1 } => [0.2, 3e-2, 1.0],
        _ => [1e-9, 1e-9, 1e-9],
    });
}

/// Measured at n = 40: trapezoidal 1.3e-4, Hermite–Simpson 3.9e-5, zoh
/// 1.8e-4, Radau 3 2.6e-7, Radau 1 1.8e-2 (the free end `λ(T) = 0` held).
#[test]
fn riccati_costates_match_the_closed_form() {
    let t_end = 1.0;
    let model = AdModel::new(Riccati { t: t_end }).unwrap();
    let lam = move |t: f64| vec![(t_end - t).sinh() / t_end.cosh()];
    let h = 0.5 / t_end.cosh().powi(2);
    check(&model, &lam, h, &|s| match s {
        Scheme::Trapezoidal | Scheme::PiecewiseConstant => [3e-4, 1e-4, 3e-4],
        Scheme::HermiteSimpson => [1e-4, 1e-5, 1e-4],
        Scheme::Radau { degree: 1 } => [3e-2, 1e-2, 1e-2],
        _ => [1e-6, 1e-7, 1e-6],
    });
}

/// Free final time: `H = −1` for `minimize tf` (double integrator,
/// brachistochrone), and the estimate says so.
#[test]
fn minimum_time_hamiltonian_is_minus_one() {
    for name in ["double_integrator", "brachistochrone"] {
        let case = match problems::by_name(name) {
            Some(Ok(c)) => c,
            _ => panic!("{name}"),
        };
        for &scheme in &SCHEMES {
            let sol = solved(case.model.as_ref(), scheme, 20, case.options(scheme, 20));
            let est = estimate(case.model.as_ref(), &sol).unwrap();
            let s = est.stats().unwrap();
            eprintln!(
                "{name} {scheme:?}: expected {:?}, H mean {:.6}, deviation {:.2e} ({:.2e} relative)",
                est.expected, s.mean, s.max_deviation, s.relative
            );
            match est.expected {
                Expected::Value(v) => assert!((v + 1.0).abs() < 1e-9, "{v}"),
                e => panic!("{name} {scheme:?}: expected {e:?}"),
            }
            // Measured (n = 20): brachistochrone deviation 1.7e-3 trap,
            // 2.6e-4 HS, 1.3e-3 zoh, 2.3e-6 Radau 3, 3.1e-2 Radau 1; the
            // bang-bang double integrator 4.8e-2 trap, 1.6e-2 HS, 1e-8 zoh
            // (exact), 8e-3 Radau 3, 5e-2 Radau 1 (at the switch).
            let (tm, td) = match (name, scheme) {
                (_, Scheme::Radau { degree: 1 }) => (2e-3, 6e-2),
                ("double_integrator", Scheme::PiecewiseConstant) => (1e-7, 1e-7),
                ("double_integrator", _) => (4e-3, 6e-2),
                (_, Scheme::Radau { .. }) => (1e-5, 1e-5),
                (_, Scheme::HermiteSimpson) => (1e-4, 5e-4),
                _ => (1e-3, 3e-3),
            };
            assert!(
                (s.mean + 1.0).abs() < tm && s.max_deviation < td,
                "{name} {scheme:?}: mean {}, deviation {}",
                s.mean,
                s.max_deviation
            );
        }
    }
}
