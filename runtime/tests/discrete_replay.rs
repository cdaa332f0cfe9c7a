//! Replay of the `"discrete"` section of `solution.json` (issue 19 item 3,
//! `docs/SOLUTION_FORMAT.md`).
//!
//! Each test solves a small problem under every scheme, writes the files
//! with `output::write_all`, reads back ONLY the JSON's `"discrete"`
//! section and integrates its controls with a fixed-step RK4 written here
//! (substeps inside every mesh interval, the control evaluated from the
//! interval's Lagrange supports as the format documents), calling nothing
//! of the runtime but the problem's dynamics kernel. The replayed states
//! at the mesh nodes are compared with the written ones.
//!
//! What can be asserted, and why:
//! * The written controls are the interpolant's: evaluated from the
//!   section, they equal the `"trajectory"` samples to 1e-12.
//! * Double integrator and Bryson–Denham (`x' = v, v' = u`): the
//!   zero-order hold, Hermite–Simpson (Simpson's rule is exact for the
//!   cubic `v`, and `f` does not depend on `x`) and Radau of degree ≥ 2
//!   (LGR quadrature exact to degree `2K − 2 ≥ K`) are exact at the mesh
//!   nodes for the polynomials through their control values: that replay
//!   must match to 1e-8 (measured 1e-12 or better). With the clamp of
//!   Hermite–Simpson and Radau (the control the verifier integrates), the
//!   same holds on every interval where the clamp does not act; where it
//!   acts the replay misses by the clamped area (reported, e.g. `h/24` on
//!   the double integrator's two switching intervals). The trapezoidal
//!   rule is not exact for `x' = v` with `v` quadratic: the replay differs
//!   from the nodes by the rule's known error `−h² (u_{i+1} − u_i) / 12`
//!   per interval, which is asserted to 1e-8 instead (and `v` exactly).
//! * Brachistochrone (nonlinear, a static parameter in the dynamics): the
//!   zero-order hold is exact (constant `theta` makes the dynamics a
//!   chain of integrators); otherwise the node states are the scheme's
//!   Runge–Kutta solution of the replayed ODE, so the mismatch is the
//!   scheme's global discretisation error. The test asserts the RK4 replay
//!   itself is converged and that the mismatch falls with the mesh at the
//!   scheme's order (2 trapezoidal, 4 Hermite–Simpson, 5 Radau K = 3).
//!   Radau's clamp range includes the control at the interval's end, so
//!   a monotone control is not cut after the last LGR point.
//! * Several phases are written in order and replay each on its own.
//!
//! The solves are the interior point polished by the SQP at `tol` 1e-10:
//! the replay can only match the nodes to the NLP's feasibility.

use std::path::PathBuf;
use std::sync::Arc;

use serde_json::Value;
use tgx_runtime::ad::Scalar;
use tgx_runtime::kernel_ad::{AdFn, AdKernel};
use tgx_runtime::output::{write_all, RunInfo};
use tgx_runtime::strategy::DirectModel;
use tgx_runtime::tgraph::{Bound, Endpoint, Hints, LabelMap, Problem, Var};
use tgx_runtime::verify::{verify, SolutionTrajectory, Tolerances};
use tgx_runtime::{solve, Algorithm, Guess, Mesh, Scheme, Solution, SolveOptions, Status};

// ---------------------------------------------------------------------------
// Problems (T-graph problems without sets)
// ---------------------------------------------------------------------------

/// `v = [x, v, u, t]`, `f = [v, u]`.
struct DoubleIntegratorDyn;
impl AdFn for DoubleIntegratorDyn {
    fn nin(&self) -> usize {
        4
    }
    fn nparam(&self) -> usize {
        0
    }
    fn nout(&self) -> usize {
        2
    }
    fn eval<S: Scalar>(&self, v: &[S], _: &[f64], o: &mut [S]) {
        o[0] = v[1];
        o[1] = v[2];
    }
}

/// Label `l = x`.
struct First(usize);
impl AdFn for First {
    fn nin(&self) -> usize {
        self.0
    }
    fn nparam(&self) -> usize {
        0
    }
    fn nout(&self) -> usize {
        1
    }
    fn eval<S: Scalar>(&self, v: &[S], _: &[f64], o: &mut [S]) {
        o[0] = v[0];
    }
}

/// `u² / 2` on `v = [x, v, u, t]`.
struct Energy;
impl AdFn for Energy {
    fn nin(&self) -> usize {
        4
    }
    fn nparam(&self) -> usize {
        0
    }
    fn nout(&self) -> usize {
        1
    }
    fn eval<S: Scalar>(&self, v: &[S], _: &[f64], o: &mut [S]) {
        o[0] = v[2].sq() * 0.5;
    }
}

/// Endpoint of a two-state problem, `e = [t0, x0, v0, tf, xf, vf, Q…]`:
/// `J = tf` (no integral) or `J = Q` (one), rows fix both ends at
/// `params = [x0, v0, xf, vf]`.
struct TwoStateEnd {
    nint: usize,
}
impl AdFn for TwoStateEnd {
    fn nin(&self) -> usize {
        6 + self.nint
    }
    fn nparam(&self) -> usize {
        4
    }
    fn nout(&self) -> usize {
        5
    }
    fn eval<S: Scalar>(&self, e: &[S], p: &[f64], o: &mut [S]) {
        o[0] = if self.nint == 0 { e[3] } else { e[6] };
        o[1] = e[1] - p[0];
        o[2] = e[2] - p[1];
        o[3] = e[4] - p[2];
        o[4] = e[5] - p[3];
    }
}

fn bound<F: AdFn + 'static>(f: F, params: Vec<f64>) -> Bound {
    Bound {
        kernel: Arc::new(AdKernel(f)),
        params,
    }
}

fn var(name: &str, lo: f64, hi: f64) -> Var {
    Var {
        name: name.into(),
        lo,
        hi,
    }
}

fn rows(n: usize) -> (Vec<f64>, Vec<f64>, Vec<String>) {
    (
        vec![0.0; n],
        vec![0.0; n],
        (0..n).map(|k| format!("end {k}")).collect(),
    )
}

/// Minimum-time double integrator, rest to rest over distance 1, `|u| <= 1`:
/// `tf = 2`, bang-bang with the switch at `t = 1`.
fn double_integrator() -> Problem {
    let (lo, hi, names) = rows(4);
    Problem {
        name: "double_integrator".into(),
        states: vec![var("x", -10.0, 10.0), var("v", -10.0, 10.0)],
        controls: vec![var("u", -1.0, 1.0)],
        statics: vec![],
        t0: (0.0, 0.0),
        tf: (0.5, 10.0),
        dynamics: bound(DoubleIntegratorDyn, vec![]),
        path: vec![],
        label: LabelMap::Explicit(bound(First(4), vec![])),
        label_names: vec!["l".into()],
        sets: vec![],
        functionals: vec![],
        integrals: vec![],
        endpoint: Endpoint {
            f: bound(TwoStateEnd { nint: 0 }, vec![0.0, 0.0, 1.0, 0.0]),
            lo,
            hi,
            names,
        },
        hints: Hints::default(),
    }
}

/// Bryson–Denham, `x <= 1/9`, `tf = 1`, minimise `∫ u²/2` (optimum 4).
fn bryson_denham() -> Problem {
    let (lo, hi, names) = rows(4);
    Problem {
        name: "bryson_denham".into(),
        states: vec![var("x", -10.0, 1.0 / 9.0), var("v", -10.0, 10.0)],
        controls: vec![var("u", -100.0, 100.0)],
        statics: vec![],
        t0: (0.0, 0.0),
        tf: (1.0, 1.0),
        dynamics: bound(DoubleIntegratorDyn, vec![]),
        path: vec![],
        label: LabelMap::Explicit(bound(First(4), vec![])),
        label_names: vec!["l".into()],
        sets: vec![],
        functionals: vec![],
        integrals: vec![("energy".into(), bound(Energy, vec![]))],
        endpoint: Endpoint {
            f: bound(TwoStateEnd { nint: 1 }, vec![0.0, 1.0, 0.0, -1.0]),
            lo,
            hi,
            names,
        },
        hints: Hints::default(),
    }
}

/// `v = [x, y, s, theta, g, t]`: `f = [s sin θ, s cos θ, g cos θ]` — the
/// gravity `g` is a static, so the replay must place the statics.
struct BrachDyn;
impl AdFn for BrachDyn {
    fn nin(&self) -> usize {
        6
    }
    fn nparam(&self) -> usize {
        0
    }
    fn nout(&self) -> usize {
        3
    }
    fn eval<S: Scalar>(&self, v: &[S], _: &[f64], o: &mut [S]) {
        o[0] = v[2] * v[3].sin();
        o[1] = v[2] * v[3].cos();
        o[2] = v[4] * v[3].cos();
    }
}

/// `e = [t0, x0, y0, s0, tf, xf, yf, sf, g]`: `J = tf`, rows `x0, y0, s0 = 0`,
/// `xf = yf = 2`.
struct BrachEnd;
impl AdFn for BrachEnd {
    fn nin(&self) -> usize {
        9
    }
    fn nparam(&self) -> usize {
        0
    }
    fn nout(&self) -> usize {
        6
    }
    fn eval<S: Scalar>(&self, e: &[S], _: &[f64], o: &mut [S]) {
        o[0] = e[4];
        o[1] = e[1];
        o[2] = e[2];
        o[3] = e[3];
        o[4] = e[5] - 2.0;
        o[5] = e[6] - 2.0;
    }
}

/// The brachistochrone from rest at the origin to `(2, 2)`, `y` down,
/// `g = 9.8` as a fixed static: `tf = 0.82475914`.
fn brachistochrone() -> Problem {
    let (lo, hi, names) = rows(5);
    Problem {
        name: "brachistochrone".into(),
        states: vec![
            var("x", 0.0, 10.0),
            var("y", 0.0, 10.0),
            var("s", -20.0, 20.0),
        ],
        controls: vec![var("theta", 0.0, std::f64::consts::PI)],
        statics: vec![var("g", 9.8, 9.8)],
        t0: (0.0, 0.0),
        tf: (0.1, 10.0),
        dynamics: bound(BrachDyn, vec![]),
        path: vec![],
        label: LabelMap::Explicit(bound(First(6), vec![])),
        label_names: vec!["l".into()],
        sets: vec![],
        functionals: vec![],
        integrals: vec![],
        endpoint: Endpoint {
            f: bound(BrachEnd, vec![]),
            lo,
            hi,
            names,
        },
        hints: Hints::default(),
    }
}

// ---------------------------------------------------------------------------
// Solve and write
// ---------------------------------------------------------------------------

/// Solves `p` (no sets: the direct model is the plain optimal control
/// problem) and returns the solution and the written `solution.json`.
fn solve_and_write(
    p: &Problem,
    scheme: Scheme,
    n: usize,
    guess: Guess,
    times: (f64, f64),
    statics: Vec<f64>,
) -> (Solution, Value) {
    let model = DirectModel::new(p, 0.02).expect("a problem without sets is supported");
    let opts = SolveOptions {
        scheme,
        mesh: vec![Mesh::uniform(n)],
        guess,
        times_guess: Some(vec![times]),
        statics_guess: (!statics.is_empty()).then_some(statics),
        algorithm: Algorithm::InteriorPoint,
        ..SolveOptions::default()
    };
    // The interior point, then the SQP from its answer: the replay can
    // match the nodes only to the NLP's feasibility, and the interior
    // point's 1e-8 on scaled residuals is up to ~1e-7 in these states (it
    // stops at `acceptable` on Bryson–Denham's state-constrained arc);
    // the SQP's Newton steps end far tighter.
    let first = solve(&model, &opts).expect("the solve runs");
    let polish = SolveOptions {
        guess: Guess::Solution(Box::new(first.clone())),
        times_guess: None,
        statics_guess: None,
        tol: 1e-10,
        algorithm: Algorithm::Sqp,
        ..opts
    };
    let second = solve(&model, &polish).expect("the polish runs");
    let sol = if matches!(second.status, Status::Optimal | Status::Acceptable)
        && second.residuals.primal <= first.residuals.primal
    {
        second
    } else {
        first
    };
    eprintln!(
        "{} {scheme:?} N={n}: {:?}, J = {:.10}, primal residual {:.1e}",
        p.name, sol.status, sol.objective, sol.residuals.primal
    );
    assert!(
        matches!(sol.status, Status::Optimal | Status::Acceptable),
        "{} {scheme:?} N={n}: {:?}",
        p.name,
        sol.status
    );
    let report = verify(
        p,
        &SolutionTrajectory { solution: &sol },
        &Tolerances::default(),
    )
    .expect("the verification evaluates");
    let tag = format!("{scheme:?}").replace([' ', '{', '}', ':'], "");
    let dir: PathBuf = std::env::temp_dir().join(format!(
        "tgx-discrete-{}-{}-{tag}-{n}",
        p.name,
        std::process::id()
    ));
    let w = write_all(&dir, p, &sol, &report, &RunInfo::default()).expect("the files are written");
    let text = std::fs::read_to_string(&w.solution_json).expect("solution.json is readable");
    // `TGX_DISCRETE_KEEP=DIR` keeps the files for `bench/replay_solution.py`.
    if let Some(keep) = std::env::var_os("TGX_DISCRETE_KEEP") {
        let keep = PathBuf::from(keep);
        let _ = std::fs::create_dir_all(&keep);
        let _ = std::fs::write(keep.join(format!("{}-{tag}-{n}.json", p.name)), &text);
    }
    let _ = std::fs::remove_dir_all(&dir);
    let json: Value = serde_json::from_str(&text).expect("solution.json is JSON");
    (sol, json)
}

// ---------------------------------------------------------------------------
// The replay: reads only the "discrete" section
// ---------------------------------------------------------------------------

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a finite number"))
        .collect()
}

fn rows_of(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .expect("an array of rows")
        .iter()
        .map(f64s)
        .collect()
}

/// One phase of the discrete section.
struct Phase {
    t0: f64,
    tf: f64,
    control: String,
    clamp: bool,
    /// Per interval, the clamp's range (empty without a clamp).
    u_lo: Vec<Vec<f64>>,
    u_hi: Vec<Vec<f64>>,
    t: Vec<f64>,
    x: Vec<Vec<f64>>,
    tu: Vec<Vec<f64>>,
    u: Vec<Vec<f64>>,
}

struct Discrete {
    scheme: String,
    nx: usize,
    nu: usize,
    statics: Vec<f64>,
    t0: f64,
    tf: f64,
    phases: Vec<Phase>,
}

fn parse(doc: &Value) -> Discrete {
    let d = &doc["discrete"];
    assert_eq!(d["format"], "tgx-discrete-1");
    let phases = d["phases"]
        .as_array()
        .expect("phases")
        .iter()
        .map(|p| Phase {
            t0: p["t0"].as_f64().expect("t0"),
            tf: p["tf"].as_f64().expect("tf"),
            control: p["control"].as_str().expect("control").to_string(),
            clamp: p["clamp"].as_bool().expect("clamp"),
            u_lo: p.get("u_lo").map(rows_of).unwrap_or_default(),
            u_hi: p.get("u_hi").map(rows_of).unwrap_or_default(),
            t: f64s(&p["t"]),
            x: rows_of(&p["x"]),
            tu: rows_of(&p["tu"]),
            u: rows_of(&p["u"]),
        })
        .collect();
    Discrete {
        scheme: d["scheme"].as_str().expect("scheme").to_string(),
        nx: d["state_names"].as_array().expect("state_names").len(),
        nu: d["control_names"].as_array().expect("control_names").len(),
        statics: f64s(&d["statics"]),
        t0: d["t0"].as_f64().expect("t0"),
        tf: d["tf"].as_f64().expect("tf"),
        phases,
    }
}

/// The control of interval `iv` at `t`: the Lagrange polynomial through
/// the supports `tu` with values `u` (flattened support-major, `nu` each),
/// clamped to `[u_lo, u_hi]` when the phase says so and `clamp`.
fn control(ph: &Phase, iv: usize, nu: usize, t: f64, clamp: bool) -> Vec<f64> {
    let mut out = polynomial(&ph.tu[iv], &ph.u[iv], nu, t);
    if ph.clamp && clamp {
        for (c, o) in out.iter_mut().enumerate() {
            *o = o.clamp(ph.u_lo[iv][c], ph.u_hi[iv][c]);
        }
    }
    out
}

/// Whether the clamp changes the control on the interval by more than
/// 1e-9 in `∫ |polynomial − clamped| dt` (the polynomial leaves its support
/// values' range): such an interval's control is no longer the polynomial,
/// and the schemes' quadrature of the node values is no longer its exact
/// integral.
fn clamp_active(ph: &Phase, iv: usize, nu: usize) -> bool {
    let (a, b) = (ph.t[iv], ph.t[iv + 1]);
    let k = 400;
    let h = (b - a) / k as f64;
    let effect: f64 = (0..k)
        .map(|j| {
            let t = a + h * (j as f64 + 0.5);
            let p = polynomial(&ph.tu[iv], &ph.u[iv], nu, t);
            let c = control(ph, iv, nu, t, true);
            h * p
                .iter()
                .zip(&c)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
        })
        .sum();
    ph.clamp && effect > 1e-9
}

fn polynomial(tu: &[f64], u: &[f64], nu: usize, t: f64) -> Vec<f64> {
    let m = tu.len();
    assert_eq!(u.len(), m * nu, "u has m·nu values");
    let mut out = vec![0.0; nu];
    for l in 0..m {
        let mut w = 1.0;
        for j in 0..m {
            if j != l {
                w *= (t - tu[j]) / (tu[l] - tu[j]);
            }
        }
        for c in 0..nu {
            out[c] += w * u[l * nu + c];
        }
    }
    out
}

/// RK4 of `x' = f(x, u(t), p, t)` from the phase's first node, `substeps`
/// steps per mesh interval; returns the states at every mesh node. With
/// `local`, every interval starts again from its written first node (the
/// one-interval error, not accumulated). `clamp: false` ignores the
/// phase's clamp (the bare polynomial, a diagnostic: it is the control
/// whose quadrature the node values are).
fn replay(
    p: &Problem,
    d: &Discrete,
    ph: &Phase,
    substeps: usize,
    local: bool,
    clamp: bool,
) -> Vec<Vec<f64>> {
    let (nx, nu, np) = (d.nx, d.nu, d.statics.len());
    let mut v = vec![0.0; nx + nu + np + 1];
    let mut f = |x: &[f64], t: f64, iv: usize| -> Vec<f64> {
        v[..nx].copy_from_slice(x);
        v[nx..nx + nu].copy_from_slice(&control(ph, iv, nu, t, clamp));
        v[nx + nu..nx + nu + np].copy_from_slice(&d.statics);
        v[nx + nu + np] = t;
        let mut out = vec![0.0; nx];
        p.dynamics
            .kernel
            .eval(&v, &p.dynamics.params, &mut out)
            .expect("the dynamics evaluate");
        out
    };
    let mut x = ph.x[0].clone();
    let mut out = vec![x.clone()];
    for iv in 0..ph.t.len() - 1 {
        let (a, b) = (ph.t[iv], ph.t[iv + 1]);
        let h = (b - a) / substeps as f64;
        if local {
            x.copy_from_slice(&ph.x[iv]);
        }
        for s in 0..substeps {
            let t = a + h * s as f64;
            let k1 = f(&x, t, iv);
            let y: Vec<f64> = (0..nx).map(|i| x[i] + 0.5 * h * k1[i]).collect();
            let k2 = f(&y, t + 0.5 * h, iv);
            let y: Vec<f64> = (0..nx).map(|i| x[i] + 0.5 * h * k2[i]).collect();
            let k3 = f(&y, t + 0.5 * h, iv);
            let y: Vec<f64> = (0..nx).map(|i| x[i] + h * k3[i]).collect();
            let k4 = f(&y, t + h, iv);
            for i in 0..nx {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        out.push(x.clone());
    }
    out
}

/// Max over nodes and states of `|a − b|`.
fn max_diff(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs()))
        .fold(0.0, f64::max)
}

/// Checks of the section's shape that do not depend on the dynamics, and
/// that its controls are the ones the samples of `"trajectory"` show (the
/// solver's interpolant, which the verifier integrates).
fn check_shape(doc: &Value, d: &Discrete, scheme: Scheme, n: usize) {
    let (name, kind, m) = match scheme {
        Scheme::Trapezoidal => ("trapezoidal", "linear", 2),
        Scheme::HermiteSimpson => ("hermite_simpson", "quadratic", 3),
        Scheme::PiecewiseConstant => ("piecewise_constant", "zero_order_hold", 1),
        Scheme::Radau { degree } => ("radau", "lagrange", degree),
    };
    assert_eq!(d.scheme, name);
    assert_eq!(d.phases.len(), 1);
    let ph = &d.phases[0];
    assert_eq!(ph.control, kind);
    assert_eq!(ph.t.len(), n + 1);
    assert_eq!(ph.x.len(), n + 1);
    assert_eq!(ph.tu.len(), n);
    assert_eq!(ph.u.len(), n);
    assert!(
        ph.tu.iter().all(|s| s.len() == m),
        "{m} supports per interval"
    );
    assert!(ph.x.iter().all(|x| x.len() == d.nx));
    assert_eq!((ph.t[0], ph.t[n]), (ph.t0, ph.tf));
    assert_eq!((d.t0, d.tf), (ph.t0, ph.tf));
    assert_eq!(doc["tf"].as_f64(), Some(d.tf));
    for (k, s) in ph.tu.iter().enumerate() {
        assert!(s.iter().all(|&t| t >= ph.t[k] && t <= ph.t[k + 1]));
    }
    // Hermite–Simpson and Radau clamp, to a range per interval that holds
    // every support value.
    let clamps = matches!(scheme, Scheme::HermiteSimpson | Scheme::Radau { .. });
    assert_eq!(ph.clamp, clamps);
    if clamps {
        assert_eq!((ph.u_lo.len(), ph.u_hi.len()), (n, n));
        for k in 0..n {
            for c in 0..d.nu {
                let vals = (0..m).map(|j| ph.u[k][j * d.nu + c]);
                assert!(vals
                    .clone()
                    .all(|v| v >= ph.u_lo[k][c] && v <= ph.u_hi[k][c]));
            }
        }
    } else {
        assert!(ph.u_lo.is_empty() && ph.u_hi.is_empty());
    }
    // The written samples' controls from the discrete section.
    let tr = &doc["trajectory"];
    let ts = f64s(&tr["t"]);
    let names: Vec<&str> = doc["discrete"]["control_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let cols: Vec<Vec<f64>> = names.iter().map(|c| f64s(&tr["controls"][*c])).collect();
    let mut worst = 0.0f64;
    let mut iv = 0;
    for (k, &t) in ts.iter().enumerate() {
        while iv + 1 < n && ph.t[iv + 1] <= t {
            iv += 1;
        }
        let u = control(ph, iv, d.nu, t, true);
        for (c, col) in cols.iter().enumerate() {
            worst = worst.max((u[c] - col[k]).abs() / (1.0 + col[k].abs()));
        }
    }
    assert!(
        worst < 1e-12,
        "{name}: discrete controls differ from the samples by {worst:.2e}"
    );
}

const SCHEMES: [Scheme; 4] = [
    Scheme::PiecewiseConstant,
    Scheme::Trapezoidal,
    Scheme::HermiteSimpson,
    Scheme::Radau { degree: 3 },
];

/// For `x' = v, v' = u` with linear controls, the trapezoidal rule misses
/// `∫ v` by `−h² (u_b − u_a) / 12` on every interval: the replayed `x`
/// minus the written one, accumulated node by node.
fn trapezoidal_x_error(ph: &Phase) -> Vec<f64> {
    let mut e = vec![0.0];
    for (k, u) in ph.u.iter().enumerate() {
        let h = ph.t[k + 1] - ph.t[k];
        let last = e[k];
        e.push(last - h * h * (u[1] - u[0]) / 12.0);
    }
    e
}

/// Per node, the largest state difference.
fn node_diffs(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<f64> {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            x.iter()
                .zip(y)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max)
        })
        .collect()
}

/// The two linear problems: exact replays (and the trapezoidal rule's
/// known error), interval by interval; intervals where the clamp of a
/// Hermite–Simpson or Radau control is active are not polynomial and are
/// reported, not asserted exact.
fn linear_problem_replays(p: &Problem, guess: Guess, times: (f64, f64), n: usize) {
    for scheme in SCHEMES {
        let (_, doc) = solve_and_write(p, scheme, n, guess.clone(), times, vec![]);
        let d = parse(&doc);
        check_shape(&doc, &d, scheme, n);
        let ph = &d.phases[0];
        let active: Vec<bool> = (0..n).map(|i| clamp_active(ph, i, d.nu)).collect();
        let xr = replay(p, &d, ph, 4, false, true);
        let xr_fine = replay(p, &d, ph, 16, false, true);
        let local = node_diffs(&replay(p, &d, ph, 8, true, true), &ph.x);
        // The bare polynomials through the supports: exact on every interval.
        let bare = max_diff(&replay(p, &d, ph, 4, false, false), &ph.x);
        let mismatch = max_diff(&xr, &ph.x);
        let nclamped = active.iter().filter(|a| **a).count();
        let exact_local = (0..n)
            .filter(|&i| !active[i])
            .map(|i| local[i + 1])
            .fold(0.0, f64::max);
        let clamped_local = (0..n)
            .filter(|&i| active[i])
            .map(|i| local[i + 1])
            .fold(0.0, f64::max);
        if nclamped == 0 {
            // RK4 is exact for these polynomial trajectories (degree <= 4).
            assert!(max_diff(&xr, &xr_fine) < 1e-12);
        }
        if scheme == Scheme::Trapezoidal {
            let e = trapezoidal_x_error(ph);
            let xv: Vec<f64> = (0..xr.len()).map(|k| xr[k][0] - ph.x[k][0]).collect();
            let dev = xv
                .iter()
                .zip(&e)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let verr = (0..xr.len())
                .map(|k| (xr[k][1] - ph.x[k][1]).abs())
                .fold(0.0, f64::max);
            eprintln!(
                "{} {scheme:?} N={n}: replay vs nodes {mismatch:.2e} (the trapezoidal rule's \
                 error {:.2e}); after removing it {dev:.2e}, v {verr:.2e}",
                p.name,
                e.iter().map(|x| x.abs()).fold(0.0, f64::max)
            );
            assert!(
                dev < 1e-8,
                "{}: x beyond the trapezoidal error by {dev:.2e}",
                p.name
            );
            assert!(verr < 1e-8, "{}: v replay off by {verr:.2e}", p.name);
        } else {
            eprintln!(
                "{} {scheme:?} N={n}: replay vs nodes {mismatch:.2e}; per interval \
                 {exact_local:.2e} on {} polynomial intervals, {clamped_local:.2e} on {nclamped} \
                 with an active clamp; the unclamped polynomials {bare:.2e}",
                p.name,
                n - nclamped
            );
            assert!(
                bare < 1e-8,
                "{} {scheme:?}: the polynomial replay is off by {bare:.2e}",
                p.name
            );
            assert!(
                exact_local < 1e-8,
                "{} {scheme:?}: one-interval replay off by {exact_local:.2e}",
                p.name
            );
            if nclamped == 0 {
                assert!(
                    mismatch < 1e-8,
                    "{} {scheme:?}: replay off by {mismatch:.2e}",
                    p.name
                );
            }
        }
        if scheme == Scheme::PiecewiseConstant {
            // The hold never clamps and is exact everywhere.
            assert_eq!(nclamped, 0);
            assert!(mismatch < 1e-8);
        }
    }
}

#[test]
fn double_integrator_replays_exactly() {
    let guess = Guess::Function(Arc::new(|_, t: f64| (vec![t / 2.5, 0.5], vec![0.0])));
    linear_problem_replays(&double_integrator(), guess, (0.0, 2.5), 20);
}

#[test]
fn bryson_denham_replays_exactly() {
    let guess = Guess::Function(Arc::new(|_, t: f64| (vec![0.0, 1.0 - 2.0 * t], vec![-2.0])));
    linear_problem_replays(&bryson_denham(), guess, (0.0, 1.0), 24);
}

/// Nonlinear dynamics with a static: the mismatch is each scheme's global
/// discretisation error, and it falls at the scheme's order.
#[test]
fn brachistochrone_replay_error_is_the_discretisation_error() {
    let p = brachistochrone();
    let guess = Guess::Function(Arc::new(|_, t: f64| {
        let tau = t / 0.8;
        (
            vec![2.0 * tau, 2.0 * tau, 6.0 * tau],
            vec![std::f64::consts::FRAC_PI_4],
        )
    }));
    // (scheme, order of the state error at the mesh nodes, bound at 2N).
    // The zero-order hold is exact here: with `theta` constant on an
    // interval, `s` is linear and `x, y` quadratic in time, which the
    // trapezoidal rule of the hold integrates exactly.
    let cases = [
        (Scheme::PiecewiseConstant, None, 1e-8),
        (Scheme::Trapezoidal, Some(2.0), 1e-2),
        (Scheme::HermiteSimpson, Some(4.0), 1e-5),
        (Scheme::Radau { degree: 3 }, Some(5.0), 1e-6),
    ];
    let n = 8;
    for (scheme, order, bound) in cases {
        // Per mesh: the replay of the written control, and of the bare
        // polynomials (no clamp).
        let mut errs = Vec::new();
        let mut bare = Vec::new();
        for m in [n, 2 * n] {
            let (_, doc) = solve_and_write(&p, scheme, m, guess.clone(), (0.0, 0.8), vec![9.8]);
            let d = parse(&doc);
            check_shape(&doc, &d, scheme, m);
            assert_eq!(d.statics, vec![9.8]);
            let ph = &d.phases[0];
            // The clamp puts kinks inside intervals, where RK4 converges at
            // second order: more substeps.
            let xr = replay(&p, &d, ph, 64, false, true);
            let xr_fine = replay(&p, &d, ph, 256, false, true);
            let rk = max_diff(&xr, &xr_fine);
            let e = max_diff(&xr_fine, &ph.x);
            let xb = replay(&p, &d, ph, 16, false, false);
            let xb_fine = replay(&p, &d, ph, 64, false, false);
            let rk_bare = max_diff(&xb, &xb_fine);
            let eb = max_diff(&xb_fine, &ph.x);
            let clamped = (0..m).filter(|&i| clamp_active(ph, i, d.nu)).count();
            eprintln!(
                "brachistochrone {scheme:?} N={m}: replay vs nodes {e:.3e} (RK4 converged to \
                 {rk:.1e}, {clamped} intervals with an active clamp), unclamped polynomials \
                 {eb:.3e} (RK4 to {rk_bare:.1e}), tf = {:.9}",
                d.tf
            );
            assert!(
                rk_bare < 1e-10,
                "the RK4 replay is not converged: {rk_bare:.2e}"
            );
            // (Enough for the 1e-2 the clamped Radau replay misses by.)
            assert!(rk < 1e-5, "the RK4 replay is not converged: {rk:.2e}");
            errs.push(e);
            bare.push(eb);
        }
        // The bare polynomials: the scheme's discretisation error, falling
        // at the scheme's order.
        let observed = (bare[0] / bare[1]).log2();
        eprintln!("brachistochrone {scheme:?}: observed order {observed:.2}");
        assert!(
            bare[1] < bound,
            "{scheme:?}: {:.2e} >= {bound:.0e}",
            bare[1]
        );
        match order {
            Some(order) => assert!(
                observed > order - 0.7,
                "{scheme:?}: order {observed:.2}, expected about {order}"
            ),
            None => assert!(
                bare[0] < bound,
                "{scheme:?}: {:.2e} >= {bound:.0e}",
                bare[0]
            ),
        }
        // Nothing clamps here: HS's quadratic of a linear theta stays in
        // range, and a Radau interval's range includes the control at its
        // end (after the last LGR point). The clamped replay is the
        // polynomial's, up to the clamped replay's RK4 resolution (4e-8 at
        // 8 Radau intervals).
        for (e, b) in errs.iter().zip(&bare) {
            assert!((e - b).abs() < 1e-7, "{scheme:?}: {e:.2e} vs {b:.2e}");
        }
    }
}

/// Several phases (as the sequenced strategy writes them): one entry each,
/// in time order, each replayed from its own first node. The second phase
/// here is the first one shifted in time and state (its dynamics hold, the
/// link between the phases is not this test's concern).
#[test]
fn phases_are_written_in_order_and_replay_on_their_own() {
    let p = double_integrator();
    let guess = Guess::Function(Arc::new(|_, t: f64| (vec![t / 2.5, 0.5], vec![0.0])));
    let (sol, _) = solve_and_write(&p, Scheme::PiecewiseConstant, 10, guess, (0.0, 2.5), vec![]);
    let mut second = sol.phases[0].clone();
    let shift = second.tf - second.t0;
    second.t0 += shift;
    second.tf += shift;
    second.t.iter_mut().for_each(|t| *t += shift);
    second.x.iter_mut().for_each(|x| x[0] += 1.0);
    let mut two = sol.clone();
    two.phases.push(second);
    let report = verify(
        &p,
        &SolutionTrajectory { solution: &two },
        &Tolerances::default(),
    )
    .expect("the verification evaluates");
    let dir = std::env::temp_dir().join(format!("tgx-discrete-two-{}", std::process::id()));
    let w = write_all(&dir, &p, &two, &report, &RunInfo::default()).expect("written");
    let text = std::fs::read_to_string(&w.solution_json).expect("readable");
    let _ = std::fs::remove_dir_all(&dir);
    let doc: Value = serde_json::from_str(&text).expect("JSON");
    let d = parse(&doc);
    assert_eq!(d.phases.len(), 2);
    assert_eq!(d.phases[1].t0, d.phases[0].tf);
    assert_eq!((d.t0, d.tf), (d.phases[0].t0, d.phases[1].tf));
    assert_eq!(d.phases[1].x[0][0], d.phases[0].x[0][0] + 1.0);
    for ph in &d.phases {
        assert_eq!(ph.control, "zero_order_hold");
        assert_eq!(ph.t.len(), 11);
        let mismatch = max_diff(&replay(&p, &d, ph, 4, false, true), &ph.x);
        assert!(mismatch < 1e-8, "phase replay off by {mismatch:.2e}");
    }
}
