//! Problems of the COPS 3.0 collection (Dolan, Moré, Munson 2004), with the
//! constants, bounds and initial guesses of its JuMP port.

use std::f64::consts::PI;

use super::{single_phase_bounds, Expect, InitialGuess, Reference, Validation, E1, INF};
use crate::ad::{AdProblem, Scalar};
use crate::model::{EvalError, PhaseBounds, PhaseDims, PhaseNames};

fn names(states: &[&str], controls: &[&str]) -> PhaseNames {
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect();
    PhaseNames {
        states: s(states),
        controls: s(controls),
        path: Vec::new(),
        integrals: Vec::new(),
    }
}

fn dims(nx: usize, nu: usize) -> PhaseDims {
    PhaseDims {
        nx,
        nu,
        npath: 0,
        nint: 0,
    }
}

/// Goddard rocket (COPS `rocket`): maximise the final altitude `h(tf)` of a
/// rocket with drag `D = D_c v² exp(−h_c (h − h0)/h0)` and gravity
/// `g0 (h0/h)²`, thrust `0 <= T <= T_max`, free final time, final mass `m_f`.
/// COPS value 1.01283 at 400 intervals.
#[derive(Clone, Copy, Debug)]
pub struct Goddard {
    pub h0: f64,
    pub v0: f64,
    pub m0: f64,
    pub g0: f64,
    pub t_c: f64,
    pub h_c: f64,
    pub v_c: f64,
    pub m_c: f64,
}

impl Default for Goddard {
    fn default() -> Self {
        Goddard {
            h0: 1.0,
            v0: 0.0,
            m0: 1.0,
            g0: 1.0,
            t_c: 3.5,
            h_c: 500.0,
            v_c: 620.0,
            m_c: 0.6,
        }
    }
}

impl Goddard {
    /// Exhaust speed `c = 0.5 sqrt(g0 h0)`.
    pub fn c(&self) -> f64 {
        0.5 * (self.g0 * self.h0).sqrt()
    }
    pub fn m_f(&self) -> f64 {
        self.m_c * self.m0
    }
    pub fn d_c(&self) -> f64 {
        0.5 * self.v_c * self.m0 / self.g0
    }
    pub fn t_max(&self) -> f64 {
        self.t_c * self.m0 * self.g0
    }
}

impl AdProblem for Goddard {
    fn phase_dims(&self, _: usize) -> PhaseDims {
        dims(3, 1)
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        single_phase_bounds(
            (0.0, INF),
            &[self.h0, 0.0, self.m_f()],
            &[INF, INF, self.m0],
            &[Some(self.h0), Some(self.v0), Some(self.m0)],
            &[None, None, Some(self.m_f())],
            &[0.0],
            &[self.t_max()],
        )
    }
    fn phase_names(&self, _: usize) -> PhaseNames {
        names(&["h", "v", "m"], &["T"])
    }
    fn num_endpoint(&self) -> usize {
        0
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (Vec::new(), Vec::new())
    }
    fn continuous<S: Scalar>(&self, _: usize, v: &[S], out: &mut [S]) -> Result<(), EvalError> {
        let (h, vel, m, thrust) = (v[0], v[1], v[2], v[3]);
        let drag = vel.sq() * ((h - self.h0) * (-self.h_c / self.h0)).exp() * self.d_c();
        let grav = (S::cst(self.h0) / h).sq() * self.g0;
        out[0] = vel;
        out[1] = (thrust - drag - m * grav) / m;
        out[2] = thrust * (-1.0 / self.c());
        Ok(())
    }
    fn endpoint<S: Scalar>(&self, e: &[S], out: &mut [S]) -> Result<(), EvalError> {
        out[0] = -e[E1 { nx: 3, nint: 0 }.xf(0)];
        Ok(())
    }
}

impl Validation for Goddard {
    const NAME: &'static str = "goddard";
    /// COPS: `tf = 1` (step `1/nh`), `h = 1`, `v = τ(1 − τ)`, `m` linear from
    /// `m0` to `m_f`, `T = T_max / 2`.
    fn guess(&self) -> InitialGuess {
        let (m0, mf, tmax) = (self.m0, self.m_f(), self.t_max());
        InitialGuess::single(1.0, move |tau| {
            (
                vec![1.0, tau * (1.0 - tau), (mf - m0) * tau + m0],
                vec![tmax / 2.0],
            )
        })
    }
    fn reference(&self) -> Reference {
        Reference {
            literature: 1.01283,
            sign: -1.0,
            mesh: 400,
            trapezoidal: 1.012835221,
            converged: 1.01283,
            expect: Expect::Optimal,
        }
    }
}

/// Robot arm (COPS `robot`): minimum time to rotate a robot arm of length
/// `L = 5`, states `ρ, θ, φ` and their rates, controls bounded by 1,
/// inertias `I_θ = ((L−ρ)³ + ρ³) sin²φ / 3`, `I_φ = ((L−ρ)³ + ρ³) / 3`.
/// COPS value 9.14138 at 200 intervals.
#[derive(Clone, Copy, Debug)]
pub struct Robot {
    pub l: f64,
    pub max_u: f64,
    pub rho0: f64,
    pub phi0: f64,
    pub the_f: f64,
}

impl Default for Robot {
    fn default() -> Self {
        Robot {
            l: 5.0,
            max_u: 1.0,
            rho0: 4.5,
            phi0: PI / 4.0,
            the_f: 2.0 * PI / 3.0,
        }
    }
}

impl AdProblem for Robot {
    fn phase_dims(&self, _: usize) -> PhaseDims {
        dims(6, 3)
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        let u = self.max_u;
        single_phase_bounds(
            (0.0, INF),
            &[0.0, -PI, 0.0, -INF, -INF, -INF],
            &[self.l, PI, PI, INF, INF, INF],
            &[
                Some(self.rho0),
                Some(0.0),
                Some(self.phi0),
                Some(0.0),
                Some(0.0),
                Some(0.0),
            ],
            &[
                Some(self.rho0),
                Some(self.the_f),
                Some(self.phi0),
                Some(0.0),
                Some(0.0),
                Some(0.0),
            ],
            &[-u, -u, -u],
            &[u, u, u],
        )
    }
    fn phase_names(&self, _: usize) -> PhaseNames {
        names(
            &["rho", "the", "phi", "rho_dot", "the_dot", "phi_dot"],
            &["u_rho", "u_the", "u_phi"],
        )
    }
    fn num_endpoint(&self) -> usize {
        0
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (Vec::new(), Vec::new())
    }
    fn continuous<S: Scalar>(&self, _: usize, v: &[S], out: &mut [S]) -> Result<(), EvalError> {
        let (rho, phi) = (v[0], v[2]);
        let inertia = ((S::cst(self.l) - rho).powi(3) + rho.powi(3)) * (1.0 / 3.0);
        let i_the = inertia * phi.sin().sq();
        out[0] = v[3];
        out[1] = v[4];
        out[2] = v[5];
        out[3] = v[6] / self.l;
        out[4] = v[7] / i_the;
        out[5] = v[8] / inertia;
        Ok(())
    }
    fn endpoint<S: Scalar>(&self, e: &[S], out: &mut [S]) -> Result<(), EvalError> {
        out[0] = e[E1 { nx: 6, nint: 0 }.tf()];
        Ok(())
    }
}

impl Validation for Robot {
    const NAME: &'static str = "robot";
    /// COPS: `tf = 1`, `ρ = 4.5`, `θ = 2π/3 τ²`, `φ = π/4`, `θ' = 4π/3 τ`,
    /// other rates and controls 0.
    fn guess(&self) -> InitialGuess {
        let (rho0, phi0, the_f) = (self.rho0, self.phi0, self.the_f);
        InitialGuess::single(1.0, move |tau| {
            (
                vec![rho0, the_f * tau * tau, phi0, 0.0, 2.0 * the_f * tau, 0.0],
                vec![0.0, 0.0, 0.0],
            )
        })
    }
    fn reference(&self) -> Reference {
        Reference {
            literature: 9.14138,
            sign: 1.0,
            mesh: 200,
            trapezoidal: 9.141396951,
            converged: 9.1409,
            expect: Expect::Optimal,
        }
    }
}

/// Particle steering (COPS `steering`): minimum time for a particle with
/// thrust of constant magnitude `a = 100` and direction `u ∈ [−π/2, π/2]`
/// to reach height 5 with horizontal speed 45 and vertical speed 0.
/// COPS value 0.554577 at 200 intervals.
#[derive(Clone, Copy, Debug)]
pub struct Steering {
    pub a: f64,
}

impl Default for Steering {
    fn default() -> Self {
        Steering { a: 100.0 }
    }
}

impl AdProblem for Steering {
    fn phase_dims(&self, _: usize) -> PhaseDims {
        dims(4, 1)
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        single_phase_bounds(
            (0.0, INF),
            &[-INF; 4],
            &[INF; 4],
            &[Some(0.0); 4],
            &[None, Some(5.0), Some(45.0), Some(0.0)],
            &[-PI / 2.0],
            &[PI / 2.0],
        )
    }
    fn phase_names(&self, _: usize) -> PhaseNames {
        names(&["x1", "x2", "x3", "x4"], &["u"])
    }
    fn num_endpoint(&self) -> usize {
        0
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (Vec::new(), Vec::new())
    }
    fn continuous<S: Scalar>(&self, _: usize, v: &[S], out: &mut [S]) -> Result<(), EvalError> {
        let u = v[4];
        out[0] = v[2];
        out[1] = v[3];
        out[2] = u.cos() * self.a;
        out[3] = u.sin() * self.a;
        Ok(())
    }
    fn endpoint<S: Scalar>(&self, e: &[S], out: &mut [S]) -> Result<(), EvalError> {
        out[0] = e[E1 { nx: 4, nint: 0 }.tf()];
        Ok(())
    }
}

impl Validation for Steering {
    const NAME: &'static str = "steering";
    /// COPS: `tf = 1`, `x2 = 5τ`, `x3 = 45τ`, others and `u` zero.
    fn guess(&self) -> InitialGuess {
        InitialGuess::single(1.0, |tau| {
            (vec![0.0, 5.0 * tau, 45.0 * tau, 0.0], vec![0.0])
        })
    }
    fn reference(&self) -> Reference {
        Reference {
            literature: 0.554577,
            sign: 1.0,
            mesh: 200,
            trapezoidal: 0.5545770161,
            converged: 0.5545709,
            expect: Expect::Optimal,
        }
    }
}

/// Hang glider (COPS `glider`): maximise the range `x(tf)` of a hang glider
/// in a thermal updraft `u_a(x) = u_c (1 − r) e^{−r}`, `r = (x/r0 − 2.5)²`,
/// lift coefficient `0 <= c_L <= 1.4`, free final time.
/// COPS value 1255.05 at 100 intervals.
#[derive(Clone, Copy, Debug)]
pub struct Glider {
    pub x0: f64,
    pub y0: f64,
    pub yf: f64,
    pub vx0: f64,
    pub vxf: f64,
    pub vy0: f64,
    pub vyf: f64,
    pub u_c: f64,
    pub r0: f64,
    pub m: f64,
    pub g: f64,
    pub c0: f64,
    pub c1: f64,
    pub s: f64,
    pub rho: f64,
    pub cl_min: f64,
    pub cl_max: f64,
    /// Final-time guess: COPS uses 1; from 100 (near the optimum, ≈ 98.4)
    /// IPOPT converges with every scheme (`docs/VALIDATION.md`).
    pub tf_guess: f64,
}

impl Default for Glider {
    fn default() -> Self {
        Glider {
            x0: 0.0,
            y0: 1000.0,
            yf: 900.0,
            vx0: 13.23,
            vxf: 13.23,
            vy0: -1.288,
            vyf: -1.288,
            u_c: 2.5,
            r0: 100.0,
            m: 100.0,
            g: 9.81,
            c0: 0.034,
            c1: 0.069662,
            s: 14.0,
            rho: 1.13,
            cl_min: 0.0,
            cl_max: 1.4,
            tf_guess: 1.0,
        }
    }
}

impl AdProblem for Glider {
    fn phase_dims(&self, _: usize) -> PhaseDims {
        dims(4, 1)
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        single_phase_bounds(
            (0.0, INF),
            &[0.0, -INF, 0.0, -INF],
            &[INF; 4],
            &[Some(self.x0), Some(self.y0), Some(self.vx0), Some(self.vy0)],
            &[None, Some(self.yf), Some(self.vxf), Some(self.vyf)],
            &[self.cl_min],
            &[self.cl_max],
        )
    }
    fn phase_names(&self, _: usize) -> PhaseNames {
        names(&["x", "y", "vx", "vy"], &["cL"])
    }
    fn num_endpoint(&self) -> usize {
        0
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (Vec::new(), Vec::new())
    }
    fn continuous<S: Scalar>(&self, _: usize, v: &[S], out: &mut [S]) -> Result<(), EvalError> {
        let (x, vx, vy, cl) = (v[0], v[2], v[3], v[4]);
        let r = (x / self.r0 - 2.5).sq();
        let updraft = (S::cst(1.0) - r) * (-r).exp() * self.u_c;
        let w = vy - updraft;
        let speed2 = vx.sq() + w.sq();
        let speed = speed2.sqrt();
        let q = speed2 * (0.5 * self.rho * self.s);
        let drag = (cl.sq() * self.c1 + self.c0) * q;
        let lift = cl * q;
        out[0] = vx;
        out[1] = vy;
        out[2] = (-lift * w - drag * vx) / (speed * self.m);
        out[3] = (lift * vx - drag * w) / (speed * self.m) - self.g;
        Ok(())
    }
    fn endpoint<S: Scalar>(&self, e: &[S], out: &mut [S]) -> Result<(), EvalError> {
        out[0] = -e[E1 { nx: 4, nint: 0 }.xf(0)];
        Ok(())
    }
}

impl Validation for Glider {
    const NAME: &'static str = "glider";
    /// COPS (with `tf_guess = 1`): `tf = 1`, `x = x0 + vx0 tf τ`, `y` linear, `vx = vx0`,
    /// `vy = vy0`, `c_L = c_L,max / 2`. (docs/VALIDATION.md: IPOPT needs 620
    /// iterations from here; a robust SQP should survive it.)
    fn guess(&self) -> InitialGuess {
        let g = *self;
        InitialGuess::single(g.tf_guess, move |tau| {
            (
                vec![
                    g.x0 + g.vx0 * g.tf_guess * tau,
                    g.y0 + tau * (g.yf - g.y0),
                    g.vx0,
                    g.vy0,
                ],
                vec![g.cl_max / 2.0],
            )
        })
    }
    fn reference(&self) -> Reference {
        Reference {
            literature: 1255.05,
            sign: -1.0,
            mesh: 100,
            trapezoidal: 1255.058601,
            converged: 1247.98,
            expect: Expect::Optimal,
        }
    }
}

/// Catalyst mixing (COPS `catmix`): `x1' = u (10 x2 − x1)`,
/// `x2' = u (x1 − 10 x2) − (1 − u) x2`, `x(0) = (1, 0)`, `tf = 1`,
/// `0 <= u <= 1`, minimise `−1 + x1(1) + x2(1)`; singular arc.
/// COPS value −0.0480556 at 100 intervals (with its own collocation scheme).
#[derive(Clone, Copy, Debug, Default)]
pub struct Catalyst;

impl AdProblem for Catalyst {
    fn phase_dims(&self, _: usize) -> PhaseDims {
        dims(2, 1)
    }
    fn phase_bounds(&self, _: usize) -> PhaseBounds {
        single_phase_bounds(
            (1.0, 1.0),
            &[-INF, -INF],
            &[INF, INF],
            &[Some(1.0), Some(0.0)],
            &[None, None],
            &[0.0],
            &[1.0],
        )
    }
    fn phase_names(&self, _: usize) -> PhaseNames {
        names(&["x1", "x2"], &["u"])
    }
    fn num_endpoint(&self) -> usize {
        0
    }
    fn endpoint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (Vec::new(), Vec::new())
    }
    fn continuous<S: Scalar>(&self, _: usize, v: &[S], out: &mut [S]) -> Result<(), EvalError> {
        let (x1, x2, u) = (v[0], v[1], v[2]);
        out[0] = u * (x2 * 10.0 - x1);
        out[1] = u * (x1 - x2 * 10.0) - (S::cst(1.0) - u) * x2;
        Ok(())
    }
    fn endpoint<S: Scalar>(&self, e: &[S], out: &mut [S]) -> Result<(), EvalError> {
        let l = E1 { nx: 2, nint: 0 };
        out[0] = e[l.xf(0)] + e[l.xf(1)] - 1.0;
        Ok(())
    }
}

impl Validation for Catalyst {
    const NAME: &'static str = "catalyst";
    /// COPS: `x = (1, 0)`, `u = 0`.
    fn guess(&self) -> InitialGuess {
        InitialGuess::single(1.0, |_| (vec![1.0, 0.0], vec![0.0]))
    }
    fn reference(&self) -> Reference {
        Reference {
            literature: -0.0480556,
            sign: 1.0,
            mesh: 100,
            trapezoidal: -0.04806935919,
            converged: -0.0480560,
            expect: Expect::Optimal,
        }
    }
}
