//! Small hand-derived models exercising the transcription and SQP end to end.

use crate::model::{EvalError, Model, Pattern, PhaseBounds, PhaseDims};
use crate::{solve, Algorithm, Mesh, Scheme, SolveError, SolveOptions, Status};

const INF: f64 = f64::INFINITY;

/// Minimum-time double integrator, rest to rest over distance 1, |u| ≤ 1: tf = 2.
struct MinTime {
    /// Make the dynamics return NaN (to test error reporting).
    nan: bool,
}

impl Model for MinTime {
    fn num_phases(&self) -> usize {
        1
    }
    fn num_static(&self) -> usize {
        0
    }
    fn static_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![], vec![])
    }
    fn phase_dims(&self, _: usize) -> PhaseDims {
        PhaseDims {
            nx: 2,
            nu: 1,
            npath: 0,
            nint: 0,
        }
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        PhaseBounds {
            t0: (0.0, 0.0),
            tf: (0.1, 10.0),
            duration: (0.0, INF),
            x_lo: vec![-INF, -INF],
            x_hi: vec![INF, INF],
            x0_lo: vec![0.0, 0.0],
            x0_hi: vec![0.0, 0.0],
            xf_lo: vec![1.0, 0.0],
            xf_hi: vec![1.0, 0.0],
            u_lo: vec![-1.0],
            u_hi: vec![1.0],
            path_lo: vec![],
            path_hi: vec![],
        }
    }
    fn continuous(&self, _: usize, v: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        out[0] = v[1];
        out[1] = if self.nan && v[3] > 0.5 {
            f64::NAN
        } else {
            v[2]
        };
        Ok(())
    }
    fn continuous_jac_pattern(&self, _: usize) -> Pattern {
        let mut p = Pattern::new(2, 4);
        p.push(0, 1);
        p.push(1, 2);
        p
    }
    fn continuous_jac(&self, _: usize, _: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        vals[0] = 1.0;
        vals[1] = 1.0;
        Ok(())
    }
    fn continuous_hess_pattern(&self, _: usize) -> Pattern {
        Pattern::new(4, 4)
    }
    fn continuous_hess(
        &self,
        _: usize,
        _: &[f64],
        _: &[f64],
        _: &mut [f64],
    ) -> Result<(), EvalError> {
        Ok(())
    }
    fn num_endpoint(&self) -> usize {
        0
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![], vec![])
    }
    fn endpoint(&self, e: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        out[0] = e[3];
        Ok(())
    }
    fn endpoint_jac_pattern(&self) -> Pattern {
        let mut p = Pattern::new(1, 6);
        p.push(0, 3);
        p
    }
    fn endpoint_jac(&self, _: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        vals[0] = 1.0;
        Ok(())
    }
    fn endpoint_hess_pattern(&self) -> Pattern {
        Pattern::new(6, 6)
    }
    fn endpoint_hess(&self, _: &[f64], _: &[f64], _: &mut [f64]) -> Result<(), EvalError> {
        Ok(())
    }
}

/// LQ: min ∫₀¹ (x² + u²)/2 dt, x' = u, x(0) = 1, x(1) free: J = tanh(1)/2.
/// With `terminal`, additionally x(1) = 0 through an endpoint constraint and
/// t1 free with a cost 0.1·tf, exercising endpoint rows and free times.
struct Lq {
    terminal: bool,
}

impl Model for Lq {
    fn num_phases(&self) -> usize {
        1
    }
    fn num_static(&self) -> usize {
        0
    }
    fn static_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![], vec![])
    }
    fn phase_dims(&self, _: usize) -> PhaseDims {
        PhaseDims {
            nx: 1,
            nu: 1,
            npath: 0,
            nint: 1,
        }
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        let tf = if self.terminal {
            (0.2, 5.0)
        } else {
            (1.0, 1.0)
        };
        PhaseBounds {
            t0: (0.0, 0.0),
            tf,
            duration: (0.0, INF),
            x_lo: vec![-INF],
            x_hi: vec![INF],
            x0_lo: vec![1.0],
            x0_hi: vec![1.0],
            xf_lo: vec![-INF],
            xf_hi: vec![INF],
            u_lo: vec![-INF],
            u_hi: vec![INF],
            path_lo: vec![],
            path_hi: vec![],
        }
    }
    fn continuous(&self, _: usize, v: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        out[0] = v[1];
        out[1] = 0.5 * (v[0] * v[0] + v[1] * v[1]);
        Ok(())
    }
    fn continuous_jac_pattern(&self, _: usize) -> Pattern {
        let mut p = Pattern::new(2, 3);
        p.push(0, 1);
        p.push(1, 0);
        p.push(1, 1);
        p
    }
    fn continuous_jac(&self, _: usize, v: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        vals[0] = 1.0;
        vals[1] = v[0];
        vals[2] = v[1];
        Ok(())
    }
    fn continuous_hess_pattern(&self, _: usize) -> Pattern {
        let mut p = Pattern::new(3, 3);
        p.push(0, 0);
        p.push(1, 1);
        p
    }
    fn continuous_hess(
        &self,
        _: usize,
        _: &[f64],
        lam: &[f64],
        vals: &mut [f64],
    ) -> Result<(), EvalError> {
        vals[0] = lam[1];
        vals[1] = lam[1];
        Ok(())
    }
    fn num_endpoint(&self) -> usize {
        usize::from(self.terminal)
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        if self.terminal {
            (vec![0.0], vec![0.0])
        } else {
            (vec![], vec![])
        }
    }
    fn endpoint(&self, e: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        // e = [t0, x0, tf, xf, Q]
        if self.terminal {
            out[0] = e[4] + 0.1 * e[2];
            out[1] = e[3];
        } else {
            out[0] = e[4];
        }
        Ok(())
    }
    fn endpoint_jac_pattern(&self) -> Pattern {
        let mut p = Pattern::new(1 + self.num_endpoint(), 5);
        p.push(0, 4);
        if self.terminal {
            p.push(0, 2);
            p.push(1, 3);
        }
        p
    }
    fn endpoint_jac(&self, _: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        vals[0] = 1.0;
        if self.terminal {
            vals[1] = 0.1;
            vals[2] = 1.0;
        }
        Ok(())
    }
    fn endpoint_hess_pattern(&self) -> Pattern {
        Pattern::new(5, 5)
    }
    fn endpoint_hess(&self, _: &[f64], _: &[f64], _: &mut [f64]) -> Result<(), EvalError> {
        Ok(())
    }
}

fn opts(scheme: Scheme, n: usize) -> SolveOptions {
    SolveOptions {
        scheme,
        mesh: vec![Mesh::uniform(n)],
        times_guess: Some(vec![(0.0, 1.0)]),
        algorithm: Algorithm::Sqp,
        ..SolveOptions::default()
    }
}

#[test]
fn min_time_double_integrator_reaches_tf_2() {
    for scheme in [
        Scheme::Trapezoidal,
        Scheme::HermiteSimpson,
        Scheme::Radau { degree: 3 },
        Scheme::PiecewiseConstant,
    ] {
        let sol = solve(&MinTime { nan: false }, &opts(scheme, 20)).expect("solve");
        assert!(
            matches!(sol.status, Status::Optimal | Status::Acceptable),
            "{scheme:?}: {:?} after {} iterations",
            sol.status,
            sol.iterations
        );
        assert!(
            (sol.objective - 2.0).abs() < 1e-2,
            "{scheme:?}: tf = {}",
            sol.objective
        );
        let ph = &sol.phases[0];
        let last = ph.x.len() - 1;
        assert!((ph.x[last][0] - 1.0).abs() < 1e-7);
        assert!(ph.x[last][1].abs() < 1e-7);
    }
}

/// Zero-order hold is exact for the double integrator: with an even number
/// of intervals the bang-bang optimum `u = +1, −1` is representable, so
/// `tf = 2` to solver precision, `|u| <= 1` holds everywhere between the
/// nodes (the interpolant is constant per interval), and the interpolated
/// states are the exact integral of the interpolated controls.
#[test]
fn piecewise_constant_double_integrator_is_exact_between_nodes() {
    let sol = solve(
        &MinTime { nan: false },
        &opts(Scheme::PiecewiseConstant, 16),
    )
    .expect("solve");
    assert_eq!(sol.status, Status::Optimal, "{:?}", sol.status);
    assert!((sol.objective - 2.0).abs() < 1e-7, "tf = {}", sol.objective);
    let ph = &sol.phases[0];
    // One control per interval: 16 intervals, nodes (x_i, u_i), (x_{i+1}, u_i).
    assert_eq!(ph.t.len(), 32);
    let (t0, tf) = (ph.t0, ph.tf);
    let (mut pos, mut vel) = (0.0f64, 0.0f64);
    let n = 4000;
    let dt = (tf - t0) / n as f64;
    let mut worst = 0.0f64;
    let mut umax = 0.0f64;
    for k in 0..n {
        let tm = t0 + (k as f64 + 0.5) * dt;
        let (_, u) = ph.interpolate(tm);
        umax = umax.max(u[0].abs());
        // Exact step for a constant control over dt.
        pos += vel * dt + 0.5 * u[0] * dt * dt;
        vel += u[0] * dt;
        let (x, _) = ph.interpolate(t0 + (k + 1) as f64 * dt);
        worst = worst.max((x[0] - pos).abs()).max((x[1] - vel).abs());
    }
    assert!(umax <= 1.0 + 1e-9, "|u| reaches {umax} between nodes");
    assert!(
        worst < 1e-6,
        "integrated controls differ from states by {worst}"
    );
}

#[test]
fn lq_matches_riccati_value() {
    let exact = 0.5 * 1.0f64.tanh();
    for (scheme, n, tol) in [
        (Scheme::Trapezoidal, 50, 1e-3),
        (Scheme::HermiteSimpson, 20, 1e-6),
        (Scheme::Radau { degree: 4 }, 5, 1e-8),
        (Scheme::PiecewiseConstant, 100, 1e-3),
    ] {
        let sol = solve(&Lq { terminal: false }, &opts(scheme, n)).expect("solve");
        assert_eq!(sol.status, Status::Optimal, "{scheme:?}");
        assert!(
            (sol.objective - exact).abs() < tol,
            "{scheme:?}: J = {} vs {exact}",
            sol.objective
        );
        // x(t) = cosh(1 - t)/cosh(1) for the free end.
        let (x, _) = sol.phases[0].interpolate(0.5);
        let xe = (0.5f64).cosh() / 1.0f64.cosh();
        assert!(
            (x[0] - xe).abs() < 50.0 * tol,
            "{scheme:?}: x(0.5) = {}",
            x[0]
        );
    }
}

#[test]
fn lq_with_terminal_constraint_and_free_time() {
    // min ∫(x²+u²)/2 + 0.1 T, x(0)=1, x(T)=0: J(T) = coth(T)/2 + 0.1 T,
    // stationary where 1/(2 sinh²T) = 0.1, i.e. sinh T = sqrt(5).
    let t_opt = 5.0f64.sqrt().asinh();
    let j_opt = 0.5 / t_opt.tanh() + 0.1 * t_opt;
    let sol = solve(
        &Lq { terminal: true },
        &opts(Scheme::Radau { degree: 4 }, 8),
    )
    .expect("solve");
    assert_eq!(sol.status, Status::Optimal);
    assert!(
        (sol.objective - j_opt).abs() < 1e-7,
        "J = {} vs {j_opt}",
        sol.objective
    );
    assert!(
        (sol.phases[0].tf - t_opt).abs() < 1e-5,
        "T = {}",
        sol.phases[0].tf
    );
    assert_eq!(sol.endpoint_multipliers.len(), 1);
}

#[test]
fn non_finite_dynamics_is_an_error_naming_the_place() {
    let err = solve(&MinTime { nan: true }, &opts(Scheme::Trapezoidal, 4)).unwrap_err();
    match err {
        SolveError::NonFinite {
            function,
            phase,
            node,
            variable,
            ..
        } => {
            assert_eq!(function, "dynamics");
            assert_eq!(phase, Some(0));
            assert_eq!(node, Some(3)); // t = 0.75 > 0.5 at the guess tf = 1
            assert_eq!(variable, "dx1/dt");
        }
        other => panic!("unexpected error {other:?}"),
    }
}

#[test]
fn inconsistent_sizes_are_reported() {
    let mut o = opts(Scheme::Trapezoidal, 4);
    o.times_guess = Some(vec![]);
    let err = solve(&MinTime { nan: false }, &o).unwrap_err();
    assert!(matches!(err, SolveError::Invalid(_)), "{err:?}");
}
