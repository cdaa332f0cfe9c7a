//! The exact discrete solution: the `"discrete"` section of `solution.json`
//! (issue 19 item 3, format in `docs/SOLUTION_FORMAT.md`).
//!
//! The uniform samples of `"trajectory"` cannot be replayed: a
//! piecewise-constant control switches at mesh nodes that fall between
//! samples. This section writes what the transcription actually solved
//! for, so that a program that knows nothing of tgxc can integrate the
//! controls and reproduce the route:
//!
//! * per phase: `t0`, `tf`, the mesh node times `t` (`n + 1` for `n`
//!   intervals) and the states `x` at those nodes;
//! * per interval `i` (on `[t[i], t[i+1]]`): the control polynomial as its
//!   Lagrange supports — the times `tu[i]` (`m` of them) and the control
//!   vectors at those times, flattened support-major in `u[i]`
//!   (`m · nu` values: `u` at `tu[i][0]`, then at `tu[i][1]`, …). The
//!   control on the interval is the unique polynomial of degree `m − 1`
//!   through them; `m` is 1 for zero-order hold, 2 for the trapezoidal
//!   scheme (linear), 3 for Hermite–Simpson (quadratic through start, mid,
//!   end) and `K` for Radau of degree `K` (the interval's `K` LGR
//!   collocation points, the polynomial evaluated up to the interval end);
//!   when the phase's `clamp` is true (Hermite–Simpson and Radau), each
//!   control component is clamped to `[u_lo[i], u_hi[i]]`, written per
//!   interval (today the range of the interval's support values, so that
//!   the polynomial between nodes never leaves what the NLP bounded at the
//!   nodes: `colloc::interpolate`'s `clip_to_nodes`; the file carries the
//!   range itself so that readers do not depend on that rule);
//! * the statics and the names giving the order of the phase point
//!   `v = [x, u, p, t]` the dynamics take.
//!
//! The definition is the one of [`PhaseSolution::interpolate`] (and so of
//! the verifier's RK4 replay in [`crate::verify`]): the control a replay
//! evaluates from this section equals the interpolant's to rounding.
//! `tests/discrete_replay.rs` checks that against the written samples and
//! replays every scheme with its own integrator.

use serde_json::{json, Value};

use crate::tgraph::Problem;
use crate::{PhaseSolution, Scheme, Solution};

/// Version tag written as `"format"`.
pub const FORMAT: &str = "tgx-discrete-1";

/// How the control varies over one mesh interval.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControlKind {
    /// One constant control per interval (piecewise-constant scheme).
    ZeroOrderHold,
    /// Linear between the interval's end values (trapezoidal).
    Linear,
    /// Quadratic through start, midpoint and end values (Hermite–Simpson).
    Quadratic,
    /// Lagrange polynomial through the interval's collocation points
    /// (Radau: `K` points, degree `K − 1`).
    Lagrange,
}

impl ControlKind {
    /// The name written as `"control"`.
    pub fn as_str(self) -> &'static str {
        match self {
            ControlKind::ZeroOrderHold => "zero_order_hold",
            ControlKind::Linear => "linear",
            ControlKind::Quadratic => "quadratic",
            ControlKind::Lagrange => "lagrange",
        }
    }

    /// The control representation of `scheme`.
    pub fn of(scheme: Scheme) -> ControlKind {
        match scheme {
            Scheme::PiecewiseConstant => ControlKind::ZeroOrderHold,
            Scheme::Trapezoidal => ControlKind::Linear,
            Scheme::HermiteSimpson => ControlKind::Quadratic,
            Scheme::Radau { .. } => ControlKind::Lagrange,
        }
    }
}

/// The name of a scheme written as `"scheme"`.
pub fn scheme_str(scheme: Scheme) -> &'static str {
    match scheme {
        Scheme::Trapezoidal => "trapezoidal",
        Scheme::HermiteSimpson => "hermite_simpson",
        Scheme::PiecewiseConstant => "piecewise_constant",
        Scheme::Radau { .. } => "radau",
    }
}

/// The control on one mesh interval as Lagrange supports.
#[derive(Clone, Debug, PartialEq)]
pub struct ControlPiece {
    /// Support times (one for a zero-order hold, or for an interval of zero
    /// length, where the interpolant holds the interval's first control).
    pub t: Vec<f64>,
    /// Control vectors at the support times.
    pub u: Vec<Vec<f64>>,
    /// `(lo, hi)`: each component of the polynomial is clamped to
    /// `[lo[c], hi[c]]` (`None`: no clamp).
    pub range: Option<(Vec<f64>, Vec<f64>)>,
}

impl ControlPiece {
    /// The control at `t` (any `t`; meant for the interval's span): the
    /// Lagrange polynomial through the supports, constant for one support,
    /// clamped to [`ControlPiece::range`] when given.
    pub fn eval(&self, t: f64) -> Vec<f64> {
        let nu = self.u.first().map_or(0, Vec::len);
        let mut out = vec![0.0; nu];
        if self.t.len() <= 1 {
            if let Some(u) = self.u.first() {
                out.copy_from_slice(u);
            }
            return out;
        }
        for (l, ul) in self.u.iter().enumerate() {
            let mut b = 1.0;
            for (m, &sm) in self.t.iter().enumerate() {
                if m != l {
                    b *= (t - sm) / (self.t[l] - sm);
                }
            }
            for (o, v) in out.iter_mut().zip(ul) {
                *o += b * v;
            }
        }
        if let Some((lo, hi)) = &self.range {
            for ((o, &l), &h) in out.iter_mut().zip(lo).zip(hi) {
                if l <= h {
                    *o = o.clamp(l, h);
                }
            }
        }
        out
    }
}

/// Per component, the range of the values `u` (`colloc::clip_to_nodes`).
fn value_range(u: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let nu = u.first().map_or(0, Vec::len);
    let mut lo = vec![f64::INFINITY; nu];
    let mut hi = vec![f64::NEG_INFINITY; nu];
    for v in u {
        for (c, &x) in v.iter().enumerate().take(nu) {
            lo[c] = lo[c].min(x);
            hi[c] = hi[c].max(x);
        }
    }
    (lo, hi)
}

/// The exact discrete solution of one phase.
#[derive(Clone, Debug, PartialEq)]
pub struct DiscretePhase {
    pub scheme: Scheme,
    pub t0: f64,
    pub tf: f64,
    /// Mesh node times (`n + 1` for `n` intervals).
    pub t: Vec<f64>,
    /// States at the mesh nodes.
    pub x: Vec<Vec<f64>>,
    /// The control on each interval `[t[i], t[i+1]]`.
    pub controls: Vec<ControlPiece>,
}

impl DiscretePhase {
    /// Reads the mesh and the control representation off a phase
    /// solution; `Err` names what does not fit (never panics).
    pub fn new(ps: &PhaseSolution) -> Result<DiscretePhase, String> {
        let nn = ps.t.len();
        if nn == 0 || ps.x.len() != nn || ps.u.len() != nn {
            return Err(format!(
                "{nn} node times, {} states, {} controls",
                ps.x.len(),
                ps.u.len()
            ));
        }
        let iv = &ps.interval_nodes;
        if iv.iter().any(|&j| j >= nn) || iv.windows(2).any(|w| w[1] <= w[0]) {
            return Err("interval nodes out of range or not increasing".into());
        }
        if iv.len() < 2 {
            // The interpolant is the first node's values everywhere.
            return Ok(DiscretePhase {
                scheme: ps.scheme,
                t0: ps.t0,
                tf: ps.tf,
                t: vec![ps.t[0]],
                x: vec![ps.x[0].clone()],
                controls: Vec::new(),
            });
        }
        let n = iv.len() - 1;
        let mut controls = Vec::with_capacity(n);
        for k in 0..n {
            let (a, b) = (iv[k], iv[k + 1]);
            // The nodes whose controls span interval k (see
            // `colloc::interpolate`, which this mirrors).
            let support: Vec<usize> = match ps.scheme {
                Scheme::PiecewiseConstant => vec![a],
                Scheme::Trapezoidal => vec![a, b],
                Scheme::HermiteSimpson if b >= a + 2 => vec![a, a + 1, b],
                Scheme::HermiteSimpson => return Err(format!("interval {k} has no midpoint")),
                Scheme::Radau { .. } => (a..b).collect(),
            };
            // The interpolant's end of the interval: for piecewise-constant
            // controls the node closing the interval is `a + 1`.
            let end = match ps.scheme {
                Scheme::PiecewiseConstant => a + 1,
                _ => b,
            };
            let end = end.min(nn - 1);
            let piece = if (ps.t[end] - ps.t[a]).abs() < 1e-300 {
                ControlPiece {
                    t: vec![ps.t[a]],
                    u: vec![ps.u[a].clone()],
                    range: None,
                }
            } else {
                let u: Vec<Vec<f64>> = support.iter().map(|&j| ps.u[j].clone()).collect();
                // Radau's range includes the control at the interval's end
                // (after the last LGR point), as `colloc::interpolate`'s.
                let range = (clamps(ps.scheme) && u.len() > 1).then(|| match ps.scheme {
                    Scheme::Radau { .. } => {
                        let mut with_end = u.clone();
                        with_end.push(ps.u[b].clone());
                        value_range(&with_end)
                    }
                    _ => value_range(&u),
                });
                ControlPiece {
                    t: support.iter().map(|&j| ps.t[j]).collect(),
                    u,
                    range,
                }
            };
            controls.push(piece);
        }
        Ok(DiscretePhase {
            scheme: ps.scheme,
            t0: ps.t0,
            tf: ps.tf,
            t: iv.iter().map(|&j| ps.t[j]).collect(),
            x: iv.iter().map(|&j| ps.x[j].clone()).collect(),
            controls,
        })
    }

    /// The control at `t` (clamped into the mesh): interval `i` with
    /// `t[i] <= t < t[i+1]`, the last interval at `tf` (right-continuous,
    /// like the interpolant).
    pub fn control(&self, t: f64) -> Vec<f64> {
        let Some(last) = self.controls.len().checked_sub(1) else {
            return Vec::new();
        };
        let mut k = 0;
        while k < last && self.t[k + 1] <= t {
            k += 1;
        }
        let (lo, hi) = (self.t[0], self.t[self.t.len() - 1]);
        self.controls[k].eval(t.clamp(lo.min(hi), lo.max(hi)))
    }

    /// The phase's entry of the `"phases"` array.
    pub fn to_json(&self) -> Value {
        let kind = ControlKind::of(self.scheme);
        let degree = match self.scheme {
            Scheme::PiecewiseConstant => 0,
            Scheme::Trapezoidal => 1,
            Scheme::HermiteSimpson => 2,
            Scheme::Radau { degree } => degree.max(1) - 1,
        };
        let clamp = clamps(self.scheme);
        let mut doc = json!({
            "t0": num(self.t0),
            "tf": num(self.tf),
            "scheme": scheme_str(self.scheme),
            "control": kind.as_str(),
            "control_degree": degree,
            "clamp": clamp,
            "t": nums(&self.t),
            "x": Value::Array(self.x.iter().map(|x| nums(x)).collect()),
            "tu": Value::Array(self.controls.iter().map(|c| nums(&c.t)).collect()),
            "u": Value::Array(
                self.controls
                    .iter()
                    .map(|c| nums(&c.u.concat()))
                    .collect()
            ),
        });
        if clamp {
            // Pieces without a clamp (one support) hold their value: its
            // range is the value itself.
            let bound = |hi: bool| {
                Value::Array(
                    self.controls
                        .iter()
                        .map(|c| match &c.range {
                            Some((l, h)) => nums(if hi { h } else { l }),
                            None => nums(c.u.first().map_or(&[][..], |u| &u[..])),
                        })
                        .collect(),
                )
            };
            doc["u_lo"] = bound(false);
            doc["u_hi"] = bound(true);
        }
        doc
    }
}

/// Whether the scheme's control interpolant is clamped to the range of
/// each interval's node values (`colloc::interpolate`).
fn clamps(scheme: Scheme) -> bool {
    matches!(scheme, Scheme::HermiteSimpson | Scheme::Radau { .. })
}

/// A JSON number, `null` when not finite (as everywhere in `solution.json`).
fn num(x: f64) -> Value {
    serde_json::Number::from_f64(x + 0.0).map_or(Value::Null, Value::Number)
}

fn nums(xs: &[f64]) -> Value {
    Value::Array(xs.iter().map(|&x| num(x)).collect())
}

/// The `"discrete"` section of `solution.json` for `solution`, a solution
/// of `problem` (names and the phase point layout come from the problem).
pub fn section(problem: &Problem, solution: &Solution) -> Result<Value, String> {
    let phases = solution
        .phases
        .iter()
        .enumerate()
        .map(|(k, ps)| {
            DiscretePhase::new(ps)
                .map(|d| d.to_json())
                .map_err(|e| format!("phase {k}: {e}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let scheme = solution.phases.first().map(|p| p.scheme);
    let degree = match scheme {
        Some(Scheme::Radau { degree }) => json!(degree),
        _ => Value::Null,
    };
    let names = |v: &[crate::tgraph::Var]| -> Value {
        Value::Array(v.iter().map(|s| json!(s.name)).collect())
    };
    Ok(json!({
        "format": FORMAT,
        "scheme": scheme.map(scheme_str),
        "radau_degree": degree,
        "state_names": names(&problem.states),
        "control_names": names(&problem.controls),
        "static_names": names(&problem.statics),
        "statics": nums(&solution.statics),
        "t0": num(solution.phases.first().map_or(f64::NAN, |p| p.t0)),
        "tf": num(solution.phases.last().map_or(f64::NAN, |p| p.tf)),
        "phases": phases,
    }))
}

/// [`section`], or when the solution's mesh cannot be read (which the
/// solver never produces) `{"format", "error"}` naming the problem, so
/// that the rest of `solution.json` is still written.
pub fn section_or_error(problem: &Problem, solution: &Solution) -> Value {
    section(problem, solution).unwrap_or_else(|e| json!({"format": FORMAT, "error": e}))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problems;
    use crate::{solve, Algorithm, Mesh, SolveOptions, Status};

    /// The discrete controls equal the interpolant's, for every scheme, on
    /// a solved Bryson–Denham (smooth) and a solved double integrator
    /// (bang-bang), at many times including the nodes.
    #[test]
    fn discrete_controls_equal_the_interpolant() {
        for name in ["bryson_denham", "double_integrator"] {
            let case = match problems::by_name(name) {
                Some(Ok(c)) => c,
                _ => panic!("{name} is not a validation problem"),
            };
            for scheme in [
                Scheme::Trapezoidal,
                Scheme::HermiteSimpson,
                Scheme::PiecewiseConstant,
                Scheme::Radau { degree: 3 },
                Scheme::Radau { degree: 1 },
            ] {
                let opts = SolveOptions {
                    algorithm: Algorithm::InteriorPoint,
                    mesh: vec![Mesh::uniform(12)],
                    ..case.options(scheme, 12)
                };
                let sol = solve(case.model.as_ref(), &opts).unwrap();
                assert!(
                    matches!(sol.status, Status::Optimal | Status::Acceptable),
                    "{name} {scheme:?}: {:?}",
                    sol.status
                );
                let ps = &sol.phases[0];
                let d = DiscretePhase::new(ps).unwrap();
                assert_eq!(d.t.len(), 13);
                assert_eq!(d.controls.len(), 12);
                assert_eq!(d.t[0], ps.t0);
                assert_eq!(*d.t.last().unwrap(), ps.tf);
                let mut times: Vec<f64> = (0..=997)
                    .map(|k| ps.t0 + (ps.tf - ps.t0) * k as f64 / 997.0)
                    .collect();
                times.extend(ps.t.iter().copied());
                for &t in &times {
                    let want = ps.interpolate(t).1;
                    let got = d.control(t);
                    for (g, w) in got.iter().zip(&want) {
                        assert!(
                            (g - w).abs() <= 1e-12 * (1.0 + w.abs()),
                            "{name} {scheme:?} t = {t}: {g} vs {w}"
                        );
                    }
                }
                // The states at the mesh nodes are the solution's.
                // (To the defect residual: the trapezoidal interpolant reaches
                // the closing node through the end derivatives.)
                for (k, x) in d.x.iter().enumerate() {
                    let xi = ps.interpolate(d.t[k]).0;
                    for (a, b) in x.iter().zip(&xi) {
                        assert!(
                            (a - b).abs() < 1e-8,
                            "{name} {scheme:?} node {k}: {a} vs {b}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn malformed_phases_are_errors_not_panics() {
        let sol = Solution {
            status: Status::Optimal,
            objective: 0.0,
            phases: vec![PhaseSolution {
                scheme: Scheme::Trapezoidal,
                t: vec![0.0, 1.0],
                x: vec![vec![0.0], vec![1.0]],
                u: vec![vec![0.0], vec![1.0]],
                xdot: vec![],
                integrals: vec![],
                t0: 0.0,
                tf: 1.0,
                interval_nodes: vec![1, 0],
                defect_multipliers: vec![],
            }],
            statics: vec![],
            iterations: 0,
            qp_iterations: 0,
            residuals: Default::default(),
            endpoint_multipliers: vec![],
            wall: Default::default(),
        };
        let problem = crate::strategy::tests::one_city();
        assert_eq!(
            section_or_error(&problem, &sol),
            json!({"format": FORMAT, "error": "phase 0: interval nodes out of range or not increasing"})
        );
        let ps = PhaseSolution {
            scheme: Scheme::HermiteSimpson,
            t: vec![0.0, 1.0],
            x: vec![vec![0.0], vec![1.0]],
            u: vec![vec![0.0], vec![1.0]],
            xdot: vec![],
            integrals: vec![],
            t0: 0.0,
            tf: 1.0,
            interval_nodes: vec![0, 1],
            defect_multipliers: vec![],
        };
        assert_eq!(
            DiscretePhase::new(&ps).unwrap_err(),
            "interval 0 has no midpoint"
        );
        let bad = PhaseSolution {
            interval_nodes: vec![0, 5],
            ..ps.clone()
        };
        assert_eq!(
            DiscretePhase::new(&bad).unwrap_err(),
            "interval nodes out of range or not increasing"
        );
        let short = PhaseSolution {
            u: vec![vec![0.0]],
            ..ps
        };
        assert_eq!(
            DiscretePhase::new(&short).unwrap_err(),
            "2 node times, 2 states, 1 controls"
        );
    }
}
