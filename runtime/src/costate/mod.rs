//! Costate estimates and the Hamiltonian from the NLP's multipliers
//! (issue 19 item 4): the `"costates"` section of `solution.json` and the
//! `hamiltonian:` line after the solve summary.
//!
//! # Conventions
//!
//! Both NLP solvers stop at a point of `∇J + Σ ν_r ∇c_r = 0` (the
//! Lagrangian `J + νᵀc`, [`crate::Solution`]'s multipliers unscaled), with
//! the defect rows of `colloc` written as `Σ a·x_node − h Σ b·f(v_node) = 0`
//! (`h = tf − t0`). The optimal control problem is read in the same sense:
//! `J` minimised (a `maximize` model's costates are those of `−J`),
//! `H = L + λᵀf` with the running cost `L = Σ_i w_i q_i`, the weight `w_i`
//! of integrand `i` being `∂(J + νᵀb)/∂Q_i` at the solution (this equals
//! minus the multiplier of the quadrature row, by stationarity in the free
//! variable `Q_i`, so integral constraints count as running costs with
//! their multipliers), and `λ' = −∂H/∂x`.
//!
//! # The covector mappings
//!
//! Derived from the stationarity of the NLP Lagrangian in the node states
//! (the discrete adjoint equations are a consistent discretisation of
//! `λ' = −H_x` under these maps); `ν_i` is the multiplier vector of defect
//! group `i`:
//!
//! * **trapezoidal** and **piecewise constant** (the same state defect
//!   `x_{i+1} − x_i − h s_i/2 (f_i + f_{i+1})`): `λ = −ν_i` at the middle of
//!   interval `i`; node values by linear interpolation between interval
//!   middles, linear extrapolation at the phase ends (second order);
//! * **Hermite–Simpson** (separated form, Hermite row `H_i`, Simpson row
//!   `S_i`): `λ = −ν^S_i` at the interval midpoint; the Hermite multiplier
//!   is `ν^H_i ≈ (2 h s_i / 3) λ'`, which gives the interval's ends
//!   `λ(t_i⁺) = −ν^S_i − ¾ ν^H_i` and `λ(t_{i+1}⁻) = −ν^S_i + ¾ ν^H_i`;
//!   a mesh node shared by two intervals takes the mean of both sides;
//! * **Radau** (LGR of degree `K`, Garg et al. 2010): `λ = −ν_{ij} / w_j`
//!   at the collocation points (`w_j` the LGR weights on `[−1, 1]`), and at
//!   the phase's non-collocated end `λ(tf) = −Σ_j D_{jK} ν_{last, j}` (the
//!   stationarity in the final state is exactly the transversality
//!   condition there).
//!
//! Which nodes carry an estimate: the mesh nodes (trapezoidal, piecewise
//! constant: `n + 1`), every NLP node (Hermite–Simpson: mesh nodes and
//! interval midpoints; Radau: the collocation points and the final node).
//!
//! The Hamiltonian at those nodes uses the NLP's own dynamics values
//! (`PhaseSolution::xdot`; for a piecewise-constant control the later
//! interval's control at a mesh node, the last interval's at `tf`) and the
//! model's integrands. What it should be: constant when nothing depends on
//! `t` explicitly; with a free final time (not at a bound) that constant is
//! `−∂(J + νᵀb)/∂tf` (e.g. −1 for `minimize tf`, 0 when `J` does not
//! depend on `tf` itself).

// Index loops over several parallel arrays read best in numerical code.
#![allow(clippy::needless_range_loop)]

use serde_json::{json, Map, Value};

use crate::model::Model;
use crate::tgraph::Problem;
use crate::{colloc, PhaseSolution, Scheme, Solution};

#[cfg(test)]
mod tests;

/// Version tag written as `"format"`.
pub const FORMAT: &str = "tgx-costates-1";

/// Costate estimates of one phase.
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseCostates {
    /// Times of the estimates.
    pub t: Vec<f64>,
    /// The [`PhaseSolution`] node each estimate belongs to (its states,
    /// controls and dynamics values are the ones the Hamiltonian uses).
    pub nodes: Vec<usize>,
    /// `λ` per estimate (`nx` values each).
    pub lambda: Vec<Vec<f64>>,
}

/// What the Hamiltonian should be along the solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Expected {
    /// Constant and equal to this value: free final time (transversality
    /// `H(tf) = −∂(J + νᵀb)/∂tf`), nothing depending on `t` explicitly.
    Value(f64),
    /// Constant (nothing depends on `t` explicitly; fixed final time).
    Constant,
    /// Varies: the dynamics, a path constraint or a running cost depend on
    /// `t` explicitly.
    TimeVarying,
    /// Not derived (several phases).
    Unknown,
}

impl Expected {
    /// `"free_final_time"`, `"constant"`, `"time_varying"`, `"unknown"`.
    pub fn kind(self) -> &'static str {
        match self {
            Expected::Value(_) => "free_final_time",
            Expected::Constant => "constant",
            Expected::TimeVarying => "time_varying",
            Expected::Unknown => "unknown",
        }
    }

    fn describe(self) -> String {
        match self {
            Expected::Value(v) => format!("expected constant {v:.6} (free final time)"),
            Expected::Constant => "expected constant (autonomous, fixed final time)".into(),
            Expected::TimeVarying => "expected to vary (explicit time dependence)".into(),
            Expected::Unknown => {
                "expected constant within each phase if nothing depends on t explicitly".into()
            }
        }
    }
}

/// Summary of the Hamiltonian values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stats {
    /// Time-weighted mean (trapezoidal rule over the estimate times).
    pub mean: f64,
    /// `max |H − mean of its phase|` over all estimates.
    pub max_deviation: f64,
    /// The size of the Hamiltonian's terms, `max (|L| + Σ |λ_i f_i|)`.
    pub scale: f64,
    /// `max_deviation / scale` (`max_deviation` when the scale is 0).
    pub relative: f64,
}

/// Costates, the Hamiltonian and what it should be, for a whole solution.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    pub phases: Vec<PhaseCostates>,
    /// Per phase, `H` at the estimates; `Err` says why it is not available.
    pub hamiltonian: Result<Vec<Vec<f64>>, String>,
    /// Per phase, the running-cost weight `w_i` of each integrand.
    pub weights: Vec<Vec<f64>>,
    /// Per phase and estimate, `|L| + Σ |λ_i f_i|`.
    term_size: Vec<Vec<f64>>,
    pub expected: Expected,
}

impl Estimate {
    /// Per phase, the time-weighted mean of `H` (trapezoidal rule over the
    /// estimate times; the plain mean for a phase of zero duration) and the
    /// phase's duration.
    fn phase_means(&self) -> Option<Vec<(f64, f64)>> {
        let h = self.hamiltonian.as_ref().ok()?;
        let mut out = Vec::new();
        for (pc, hk) in self.phases.iter().zip(h) {
            if hk.is_empty() || hk.iter().any(|v| !v.is_finite()) {
                return None;
            }
            let (mut sum, mut dur) = (0.0, 0.0);
            for j in 0..hk.len() - 1 {
                let dt = pc.t[j + 1] - pc.t[j];
                sum += 0.5 * dt * (hk[j] + hk[j + 1]);
                dur += dt;
            }
            let mean = if dur > 0.0 {
                sum / dur
            } else {
                hk.iter().sum::<f64>() / hk.len() as f64
            };
            out.push((mean, dur));
        }
        Some(out)
    }

    /// The Hamiltonian's mean and deviation (`None` without Hamiltonian or
    /// without a finite value). The deviation is taken within each phase
    /// (from the phase's mean): phases joined by an active time constraint
    /// (a dwell held at its bound) have constants of their own.
    pub fn stats(&self) -> Option<Stats> {
        let h = self.hamiltonian.as_ref().ok()?;
        let means = self.phase_means()?;
        if means.is_empty() {
            return None;
        }
        let dur: f64 = means.iter().map(|m| m.1).sum();
        let mean = if dur > 0.0 {
            means.iter().map(|m| m.0 * m.1).sum::<f64>() / dur
        } else {
            means.iter().map(|m| m.0).sum::<f64>() / means.len() as f64
        };
        let max_deviation = h
            .iter()
            .zip(&means)
            .flat_map(|(hk, m)| hk.iter().map(move |v| (v - m.0).abs()))
            .fold(0.0, f64::max);
        let scale = self.term_size.iter().flatten().copied().fold(0.0, f64::max);
        let relative = if scale > 0.0 {
            max_deviation / scale
        } else {
            max_deviation
        };
        Some(Stats {
            mean,
            max_deviation,
            scale,
            relative,
        })
    }

    /// The line printed after the solve summary.
    pub fn line(&self) -> String {
        match (&self.hamiltonian, self.stats()) {
            (Ok(_), Some(s)) => format!(
                "hamiltonian: mean {:.6}, max deviation {:.2e} ({:.2e} relative to its terms), {}",
                s.mean,
                s.max_deviation,
                s.relative,
                self.expected.describe()
            ),
            (Err(why), _) => format!("hamiltonian: not available ({why})"),
            (Ok(_), None) => "hamiltonian: not available (non-finite values)".into(),
        }
    }
}

/// `y` at `t` on the line through `(ta, ya)` and `(tb, yb)` (their mean when
/// the two times coincide).
fn line_at(t: f64, ta: f64, ya: &[f64], tb: f64, yb: &[f64]) -> Vec<f64> {
    let d = tb - ta;
    ya.iter()
        .zip(yb)
        .map(|(&a, &b)| {
            if d.abs() < 1e-300 {
                0.5 * (a + b)
            } else {
                a + (b - a) * (t - ta) / d
            }
        })
        .collect()
}

fn neg(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| -x).collect()
}

/// Node values from one value per interval middle (trapezoidal and
/// piecewise constant): interpolation inside, extrapolation at the ends.
fn from_midpoints(tn: &[f64], mids: &[(f64, Vec<f64>)]) -> Vec<Vec<f64>> {
    let n = mids.len();
    tn.iter()
        .enumerate()
        .map(|(j, &t)| {
            if n == 1 {
                return mids[0].1.clone();
            }
            let (a, b) = if j == 0 {
                (0, 1)
            } else if j >= n {
                (n - 2, n - 1)
            } else {
                (j - 1, j)
            };
            line_at(t, mids[a].0, &mids[a].1, mids[b].0, &mids[b].1)
        })
        .collect()
}

/// The costate estimates of one phase from its defect multipliers (see the
/// module docs); `Err` names what does not fit.
pub fn phase_costates(ps: &PhaseSolution) -> Result<PhaseCostates, String> {
    let nn = ps.t.len();
    let iv = &ps.interval_nodes;
    let nx = ps.x.first().map_or(0, Vec::len);
    if nn < 2 || iv.len() < 2 || iv.iter().any(|&j| j >= nn) {
        return Err("the phase has no mesh interval".into());
    }
    let n = iv.len() - 1;
    let nu_groups = ps.defect_multipliers.len();
    let groups = match ps.scheme {
        Scheme::Trapezoidal | Scheme::PiecewiseConstant => n,
        Scheme::HermiteSimpson => 2 * n,
        Scheme::Radau { degree } => n * degree.max(1),
    };
    if nu_groups != groups || ps.defect_multipliers.iter().any(|g| g.len() != nx) {
        return Err(format!(
            "{nu_groups} defect multiplier groups for {groups} defect groups of {nx} states"
        ));
    }
    let nu = &ps.defect_multipliers;
    let (nodes, lambda): (Vec<usize>, Vec<Vec<f64>>) = match ps.scheme {
        Scheme::Trapezoidal | Scheme::PiecewiseConstant => {
            // Interval i spans nodes (iv[i], end_i): end_i = iv[i + 1] for
            // the trapezoidal scheme, iv[i] + 1 for piecewise constant.
            let zoh = ps.scheme == Scheme::PiecewiseConstant;
            let end = |i: usize| if zoh { iv[i] + 1 } else { iv[i + 1] };
            let mids: Vec<(f64, Vec<f64>)> = (0..n)
                .map(|i| (0.5 * (ps.t[iv[i]] + ps.t[end(i)]), neg(&nu[i])))
                .collect();
            // Mesh node j: the later interval's node (its control), the
            // last interval's closing node at the end.
            let nodes: Vec<usize> = (0..=n)
                .map(|j| if j < n { iv[j] } else { end(n - 1) })
                .collect();
            let tn: Vec<f64> = nodes.iter().map(|&j| ps.t[j]).collect();
            (nodes, from_midpoints(&tn, &mids))
        }
        Scheme::HermiteSimpson => {
            let mut lam = vec![vec![0.0; nx]; nn];
            let mut count = vec![0usize; nn];
            for i in 0..n {
                let (a, b) = (iv[i], iv[i + 1]);
                if b != a + 2 {
                    return Err(format!("interval {i} has no midpoint"));
                }
                let (h, s) = (&nu[2 * i], &nu[2 * i + 1]);
                for r in 0..nx {
                    lam[a][r] += -s[r] - 0.75 * h[r];
                    lam[a + 1][r] = -s[r];
                    lam[b][r] += -s[r] + 0.75 * h[r];
                }
                count[a] += 1;
                count[a + 1] = 1;
                count[b] += 1;
            }
            for (l, &c) in lam.iter_mut().zip(&count) {
                l.iter_mut().for_each(|v| *v /= c.max(1) as f64);
            }
            ((0..nn).collect(), lam)
        }
        Scheme::Radau { degree } => {
            let k = degree.max(1);
            let (r, w) = colloc::lgr(k);
            let mut sup = r.clone();
            sup.push(1.0);
            let d = colloc::diff_matrix(&sup, k);
            if nn != n * k + 1 {
                return Err(format!("{nn} nodes for {n} Radau intervals of degree {k}"));
            }
            let mut lam: Vec<Vec<f64>> = (0..n * k)
                .map(|g| nu[g].iter().map(|v| -v / w[g % k]).collect())
                .collect();
            let last = (n - 1) * k;
            lam.push(
                (0..nx)
                    .map(|c| -(0..k).map(|j| d[j][k] * nu[last + j][c]).sum::<f64>())
                    .collect(),
            );
            ((0..nn).collect(), lam)
        }
    };
    Ok(PhaseCostates {
        t: nodes.iter().map(|&j| ps.t[j]).collect(),
        nodes,
        lambda,
    })
}

/// The endpoint input `e` of a model (per phase `t0, x0, tf, xf, Q`, then
/// the statics) at a solution.
fn endpoint_input(sol: &Solution) -> Vec<f64> {
    let mut e = Vec::new();
    for ps in &sol.phases {
        e.push(ps.t0);
        e.extend_from_slice(ps.x.first().map_or(&[][..], |x| &x[..]));
        e.push(ps.tf);
        e.extend_from_slice(ps.x.last().map_or(&[][..], |x| &x[..]));
        e.extend_from_slice(&ps.integrals);
    }
    e.extend_from_slice(&sol.statics);
    e
}

/// `∂(J + νᵀb)/∂e_c` for every column from a sparse endpoint Jacobian.
fn endpoint_gradient(
    rows: &[usize],
    cols: &[usize],
    vals: &[f64],
    nu: &[f64],
    ne: usize,
) -> Vec<f64> {
    let mut g = vec![0.0; ne];
    for ((&r, &c), &v) in rows.iter().zip(cols).zip(vals) {
        let coef = if r == 0 {
            1.0
        } else {
            nu.get(r - 1).copied().unwrap_or(0.0)
        };
        if c < ne {
            g[c] += coef * v;
        }
    }
    g
}

/// Whether a free time lies strictly inside its bounds (its bound
/// multiplier is then zero).
fn free_inside(t: f64, (lo, hi): (f64, f64)) -> bool {
    let tol = 1e-7 * (1.0 + t.abs());
    lo < hi && t > lo + tol && t < hi - tol
}

/// The integrands `q(phase, v, out)`.
type QFn<'a> = dyn FnMut(usize, &[f64], &mut [f64]) -> Result<(), String> + 'a;

/// Per phase and estimate: a value (`H`, or the size of its terms).
type PerNode = Vec<Vec<f64>>;

/// The Hamiltonian at the estimates, `Σ w_i q_i(v) + λᵀ xdot`, and the
/// size of its terms.
fn hamiltonians(
    sol: &Solution,
    phases: &[PhaseCostates],
    weights: &[Vec<f64>],
    q: &mut QFn,
) -> Result<(PerNode, PerNode), String> {
    let mut hs = Vec::new();
    let mut sizes = Vec::new();
    for (k, (ps, pc)) in sol.phases.iter().zip(phases).enumerate() {
        let w = &weights[k];
        let mut qv = vec![0.0; w.len()];
        let mut hk = Vec::with_capacity(pc.nodes.len());
        let mut sk = Vec::with_capacity(pc.nodes.len());
        for (e, &j) in pc.nodes.iter().enumerate() {
            let f = ps.xdot.get(j).ok_or("no dynamics values")?;
            let mut run = 0.0;
            if !w.is_empty() {
                let mut v = ps.x[j].clone();
                v.extend_from_slice(&ps.u[j]);
                v.extend_from_slice(&sol.statics);
                v.push(ps.t[j]);
                q(k, &v, &mut qv)?;
                run = w.iter().zip(&qv).map(|(a, b)| a * b).sum();
            }
            let lam = &pc.lambda[e];
            let lf: f64 = lam.iter().zip(f).map(|(a, b)| a * b).sum();
            let size: f64 = run.abs() + lam.iter().zip(f).map(|(a, b)| (a * b).abs()).sum::<f64>();
            hk.push(run + lf);
            sk.push(size);
        }
        hs.push(hk);
        sizes.push(sk);
    }
    Ok((hs, sizes))
}

fn costates_of(sol: &Solution) -> Result<Vec<PhaseCostates>, String> {
    sol.phases
        .iter()
        .enumerate()
        .map(|(k, ps)| phase_costates(ps).map_err(|e| format!("phase {k}: {e}")))
        .collect()
}

/// Finishes an estimate from the running-cost weights (or why there are
/// none) and an integrand evaluator.
fn finish(
    sol: &Solution,
    phases: Vec<PhaseCostates>,
    weights: Result<Vec<Vec<f64>>, String>,
    q: &mut QFn,
    expected: Expected,
) -> Estimate {
    let (hamiltonian, term_size, weights) = match weights {
        Ok(w) => match hamiltonians(sol, &phases, &w, q) {
            Ok((h, s)) => (Ok(h), s, w),
            Err(e) => (Err(e), Vec::new(), w),
        },
        Err(e) => (Err(e), Vec::new(), Vec::new()),
    };
    Estimate {
        phases,
        hamiltonian,
        weights,
        term_size,
        expected,
    }
}

/// Costates and the Hamiltonian of `sol`, a solution of `model` (the model
/// the NLP was transcribed from).
pub fn estimate(model: &dyn Model, sol: &Solution) -> Result<Estimate, String> {
    let phases = costates_of(sol)?;
    let e = endpoint_input(sol);
    let ne = crate::model::endpoint_len(model);
    if e.len() != ne {
        return Err(format!(
            "endpoint input of {} values, expected {ne}",
            e.len()
        ));
    }
    let jp = model.endpoint_jac_pattern();
    let mut jv = vec![0.0; jp.nnz()];
    model
        .endpoint_jac(&e, &mut jv)
        .map_err(|err| err.to_string())?;
    let g = endpoint_gradient(&jp.rows, &jp.cols, &jv, &sol.endpoint_multipliers, ne);
    let np = model.num_static();
    let mut weights = Vec::new();
    let mut off = 0;
    let mut autonomous = true;
    for k in 0..model.num_phases() {
        let d = model.phase_dims(k);
        weights.push(g[off + 2 + 2 * d.nx..off + 2 + 2 * d.nx + d.nint].to_vec());
        let nv = d.nv(np);
        autonomous &= !model.continuous_jac_pattern(k).cols.contains(&(nv - 1));
        off += d.ne();
    }
    let expected = if model.num_phases() != 1 {
        Expected::Unknown
    } else if !autonomous {
        Expected::TimeVarying
    } else if free_inside(sol.phases[0].tf, model.phase_bounds(0).tf) {
        Expected::Value(-g[1 + model.phase_dims(0).nx] + 0.0)
    } else {
        Expected::Constant
    };
    let mut q = |k: usize, v: &[f64], out: &mut [f64]| -> Result<(), String> {
        let d = model.phase_dims(k);
        let mut c = vec![0.0; d.nc()];
        model.continuous(k, v, &mut c).map_err(|e| e.to_string())?;
        out.copy_from_slice(&c[d.nx + d.npath..]);
        Ok(())
    };
    Ok(finish(sol, phases, Ok(weights), &mut q, expected))
}

/// Costates and the Hamiltonian of `sol` read with the kernels of
/// `problem` (what `solution.json` and the summary use: the strategy's
/// model is gone by then). The Hamiltonian needs the running costs the
/// NLP saw: available for a single phase whose integrals are the
/// problem's own (no smoothed functionals), and for several phases
/// without integrals.
pub fn estimate_problem(problem: &Problem, sol: &Solution) -> Result<Estimate, String> {
    let phases = costates_of(sol)?;
    let nv = problem.nv();
    let t_col = |pat: crate::model::Pattern| pat.cols.contains(&(nv - 1));
    let autonomous = !t_col(problem.dynamics.kernel.jac_pattern())
        && !problem.path.iter().any(|p| t_col(p.g.kernel.jac_pattern()))
        && !problem
            .integrals
            .iter()
            .any(|(_, q)| t_col(q.kernel.jac_pattern()))
        && !problem
            .sets
            .iter()
            .any(|s| t_col(s.phi.jac_pattern()) || s.members.iter().any(|m| m.window.is_some()));
    let single = sol.phases.len() == 1;
    let mut expected = if !single {
        Expected::Unknown
    } else if autonomous {
        Expected::Constant
    } else {
        Expected::TimeVarying
    };
    let weights = if single {
        let ps = &sol.phases[0];
        let nb = problem.endpoint.lo.len();
        if !problem.functionals.is_empty() || ps.integrals.len() != problem.integrals.len() {
            Err("the running costs include smoothed functionals".to_string())
        } else if sol.endpoint_multipliers.len() != nb {
            Err(format!(
                "{} endpoint multipliers for {nb} endpoint rows",
                sol.endpoint_multipliers.len()
            ))
        } else {
            let e = endpoint_input(sol);
            let ne = problem.ne();
            let k = &problem.endpoint.f;
            let jp = k.kernel.jac_pattern();
            let mut jv = vec![0.0; jp.nnz()];
            if e.len() != ne {
                Err(format!(
                    "endpoint input of {} values, expected {ne}",
                    e.len()
                ))
            } else {
                match k.kernel.jac(&e, &k.params, &mut jv) {
                    Err(err) => Err(err.to_string()),
                    Ok(()) => {
                        let g = endpoint_gradient(
                            &jp.rows,
                            &jp.cols,
                            &jv,
                            &sol.endpoint_multipliers,
                            ne,
                        );
                        let nx = problem.nx();
                        if autonomous && free_inside(ps.tf, problem.tf) {
                            expected = Expected::Value(-g[1 + nx] + 0.0);
                        }
                        let q0 = 2 + 2 * nx;
                        Ok(vec![g[q0..q0 + problem.integrals.len()].to_vec()])
                    }
                }
            }
        }
    } else if sol.phases.iter().all(|p| p.integrals.is_empty()) {
        Ok(vec![Vec::new(); sol.phases.len()])
    } else {
        Err("the phases of this solution have running costs of their own".to_string())
    };
    let mut q = |_: usize, v: &[f64], out: &mut [f64]| -> Result<(), String> {
        for (i, (_, b)) in problem.integrals.iter().enumerate() {
            b.kernel
                .eval(v, &b.params, &mut out[i..i + 1])
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    };
    Ok(finish(sol, phases, weights, &mut q, expected))
}

/// A JSON number, `null` when not finite.
fn num(x: f64) -> Value {
    serde_json::Number::from_f64(x + 0.0).map_or(Value::Null, Value::Number)
}

fn nums(xs: impl IntoIterator<Item = f64>) -> Value {
    Value::Array(xs.into_iter().map(num).collect())
}

/// The `"costates"` section of `solution.json` (`docs/SOLUTION_FORMAT.md`);
/// `{"format", "error"}` when the multipliers cannot be read.
pub fn section(problem: &Problem, sol: &Solution) -> Value {
    let est = match estimate_problem(problem, sol) {
        Ok(e) => e,
        Err(e) => return json!({"format": FORMAT, "error": e}),
    };
    let names: Vec<&str> = problem.states.iter().map(|v| v.name.as_str()).collect();
    let phases: Vec<Value> = est
        .phases
        .iter()
        .enumerate()
        .map(|(k, pc)| {
            let mut lam = Map::new();
            for (i, n) in names.iter().enumerate() {
                lam.insert(
                    n.to_string(),
                    nums(
                        pc.lambda
                            .iter()
                            .map(|l| l.get(i).copied().unwrap_or(f64::NAN)),
                    ),
                );
            }
            let h = match &est.hamiltonian {
                Ok(h) => nums(h[k].iter().copied()),
                Err(_) => Value::Null,
            };
            let mean = est
                .phase_means()
                .and_then(|m| m.get(k).map(|m| num(m.0)))
                .unwrap_or(Value::Null);
            json!({"t": nums(pc.t.iter().copied()), "lambda": lam, "hamiltonian": h,
                   "hamiltonian_mean": mean})
        })
        .collect();
    let weights = match (est.weights.first(), sol.phases.len()) {
        (Some(w), 1) => Value::Object(
            problem
                .integrals
                .iter()
                .zip(w)
                .map(|((n, _), &v)| (n.clone(), num(v)))
                .collect(),
        ),
        _ => Value::Null,
    };
    let expected = match est.expected {
        Expected::Value(v) => num(v),
        _ => Value::Null,
    };
    let summary = match (&est.hamiltonian, est.stats()) {
        (Ok(_), Some(s)) => json!({
            "mean": num(s.mean),
            "max_deviation": num(s.max_deviation),
            "relative_deviation": num(s.relative),
            "scale": num(s.scale),
            "expected": expected,
            "expected_kind": est.expected.kind(),
        }),
        (Err(e), _) => json!({"error": e}),
        (Ok(_), None) => json!({"error": "non-finite values"}),
    };
    json!({
        "format": FORMAT,
        "scheme": sol.phases.first().map(|p| crate::discrete::scheme_str(p.scheme)),
        "state_names": names,
        "integral_weights": weights,
        "hamiltonian": summary,
        "phases": phases,
    })
}

/// The `hamiltonian:` line printed after the solve summary.
pub fn summary_line(problem: &Problem, sol: &Solution) -> String {
    match estimate_problem(problem, sol) {
        Ok(e) => e.line(),
        Err(e) => format!("hamiltonian: not available ({e})"),
    }
}
