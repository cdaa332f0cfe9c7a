//! Angle controls: a control that enters the model only through periodic
//! functions (`sin(th)`, `cos(th)`: a thrust or heading angle left
//! unbounded) leaves the transcribed NLP unchanged when one node's value
//! moves by a period. The interior point uses that freedom: on orbit
//! raising and Zermelo's river it returned node values such as −1.63,
//! −397.47, −7.91 (63 turns apart). The NLP does not see the difference,
//! but the scheme's control *between* the nodes (linear, the
//! Hermite–Simpson quadratic) sweeps through every turn, so the exact
//! verification, the mesh error estimate and every warm start built from
//! that interpolant see a different, wrong trajectory (Zermelo: relative
//! dynamics error 0.15 after 8 refinement passes, 4 000 intervals).
//!
//! [`periods`] finds such controls by evaluating every kernel that reads
//! the phase point at `u` and `u + P` (`P` = π, then 2π) at a few probe
//! points; [`unwrap`] moves each node's value by whole periods to the
//! branch nearest the previous node's, within the control's bounds. The
//! NLP point is unchanged in every function value (objective, defects,
//! paths), so it stays a KKT point; only the interpolant changes, to the
//! one the user meant.

use std::f64::consts::PI;

use crate::tgraph::{Bound, FunctionalKind, LabelMap, Problem};
use crate::Solution;

/// Relative agreement at which two kernel values count as equal.
const SAME: f64 = 1e-11;

/// Every kernel over the phase point `v`: dynamics, path constraints, the
/// explicit label map, integrands and return rates.
fn point_kernels(problem: &Problem) -> Vec<&Bound> {
    let mut out = vec![&problem.dynamics];
    out.extend(problem.path.iter().map(|p| &p.g));
    if let LabelMap::Explicit(b) = &problem.label {
        out.push(b);
    }
    out.extend(problem.integrals.iter().map(|(_, b)| b));
    out.extend(problem.functionals.iter().filter_map(|f| match &f.kind {
        FunctionalKind::Return(b) => Some(b),
        _ => None,
    }));
    out
}

/// Probe points: the guess module's interior point and two perturbations
/// of it (so that a kernel periodic at one point by accident is caught).
fn probes(problem: &Problem) -> Vec<Vec<f64>> {
    let base = super::guess::probe_point(problem);
    let nv = base.len();
    (0..3)
        .map(|s| {
            let mut v = base.clone();
            for (k, x) in v.iter_mut().enumerate().take(nv - 1) {
                *x += 0.173 * s as f64 * (1.0 + ((k * 7 + s * 3) % 5) as f64) / 5.0;
            }
            v
        })
        .collect()
}

/// Whether every kernel takes the same values at `v` and at `v` with
/// component `c` moved by `shift` (an evaluation error counts as no).
fn invariant(kernels: &[&Bound], v: &[f64], c: usize, shift: f64) -> bool {
    let mut w = v.to_vec();
    w[c] += shift;
    kernels.iter().all(|b| {
        let n = b.kernel.nout();
        let (mut a, mut z) = (vec![0.0; n], vec![0.0; n]);
        b.kernel.eval(v, &b.params, &mut a).is_ok()
            && b.kernel.eval(&w, &b.params, &mut z).is_ok()
            && a.iter()
                .zip(&z)
                .all(|(a, z)| a.is_finite() && (a - z).abs() <= SAME * (1.0 + a.abs()))
    })
}

/// Per control, the smallest period (π or 2π) under which every kernel is
/// invariant, or `None`. Algebraic label variables are never periodic
/// (the sets read them directly).
pub fn periods(problem: &Problem) -> Vec<Option<f64>> {
    let nx = problem.nx();
    let algebraic = match problem.label {
        LabelMap::Algebraic { first } => first,
        LabelMap::Explicit(_) => problem.nu(),
    };
    let kernels = point_kernels(problem);
    let points = probes(problem);
    (0..problem.nu())
        .map(|j| {
            if j >= algebraic {
                return None;
            }
            [PI, 2.0 * PI].into_iter().find(|&p| {
                points.iter().all(|v| {
                    invariant(&kernels, v, nx + j, p) && invariant(&kernels, v, nx + j, -p)
                })
            })
        })
        .collect()
}

/// Moves each node's value of every periodic control by whole periods to
/// the branch nearest the previous node's (through all phases in order),
/// staying within the control's bounds. Returns the number of values moved.
pub fn unwrap(problem: &Problem, periods: &[Option<f64>], sol: &mut Solution) -> usize {
    let mut moved = 0;
    for (j, p) in periods.iter().enumerate() {
        let Some(p) = *p else { continue };
        let (lo, hi) = (problem.controls[j].lo, problem.controls[j].hi);
        let mut prev: Option<f64> = None;
        for ph in &mut sol.phases {
            for u in &mut ph.u {
                let Some(x) = u.get_mut(j) else { continue };
                if !x.is_finite() {
                    continue;
                }
                if let Some(q) = prev {
                    let k0 = ((q - *x) / p).round();
                    let best = [k0 - 1.0, k0, k0 + 1.0]
                        .into_iter()
                        .map(|k| *x + k * p)
                        .filter(|y| *y >= lo && *y <= hi)
                        .min_by(|a, b| (a - q).abs().total_cmp(&(b - q).abs()));
                    if let Some(y) = best {
                        if y != *x {
                            *x = y;
                            moved += 1;
                        }
                    }
                }
                prev = Some(*x);
            }
        }
    }
    moved
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ad::Scalar;
    use crate::kernel_ad::AdFn;
    use crate::strategy::tests::{b, one_city};

    /// Zermelo's river with a speed control: `v = [x, y, th, w, t]`,
    /// `x' = cos(th) + y`, `y' = sin(th) + w`.
    struct River;
    impl AdFn for River {
        fn nin(&self) -> usize {
            5
        }
        fn nparam(&self) -> usize {
            0
        }
        fn nout(&self) -> usize {
            2
        }
        fn eval<S: Scalar>(&self, v: &[S], _: &[f64], o: &mut [S]) {
            o[0] = v[2].cos() + v[1];
            o[1] = v[2].sin() + v[3];
        }
    }
    /// `sin(2 th)`: period π.
    struct Double;
    impl AdFn for Double {
        fn nin(&self) -> usize {
            5
        }
        fn nparam(&self) -> usize {
            0
        }
        fn nout(&self) -> usize {
            2
        }
        fn eval<S: Scalar>(&self, v: &[S], _: &[f64], o: &mut [S]) {
            o[0] = (v[2] * 2.0).sin();
            o[1] = v[3];
        }
    }

    /// A one-phase solution whose controls are `u` (nothing else is read).
    fn with_controls(u: Vec<Vec<f64>>) -> crate::Solution {
        let phase = crate::PhaseSolution {
            scheme: crate::Scheme::Trapezoidal,
            t: (0..u.len()).map(|k| k as f64).collect(),
            x: vec![vec![0.0; 2]; u.len()],
            xdot: vec![vec![0.0; 2]; u.len()],
            u,
            integrals: vec![],
            t0: 0.0,
            tf: 1.0,
            interval_nodes: vec![],
            defect_multipliers: vec![],
        };
        crate::Solution {
            status: crate::Status::Optimal,
            objective: 0.0,
            phases: vec![phase],
            statics: vec![],
            iterations: 0,
            qp_iterations: 0,
            residuals: Default::default(),
            endpoint_multipliers: vec![],
            wall: Default::default(),
        }
    }

    fn river(f: Bound) -> Problem {
        let mut p = one_city();
        p.dynamics = f;
        p.controls[0].lo = f64::NEG_INFINITY;
        p.controls[0].hi = f64::INFINITY;
        p
    }

    #[test]
    fn an_angle_in_sin_and_cos_is_periodic_and_a_speed_is_not() {
        assert_eq!(
            periods(&river(b(River, vec![]))),
            vec![Some(2.0 * PI), None]
        );
        assert_eq!(periods(&river(b(Double, vec![]))), vec![Some(PI), None]);
        // The single integrator of `one_city`: neither control.
        assert_eq!(periods(&one_city()), vec![None, None]);
    }

    #[test]
    fn unwrapping_moves_whole_turns_to_the_previous_branch_within_bounds() {
        let mut p = river(b(River, vec![]));
        p.controls[0].hi = 7.0;
        let per = periods(&p);
        let turn = 2.0 * PI;
        // 0.4, 0.43 − 63 turns, 0.45 + 1 turn, then 6.9 − 1 turn (0.617,
        // already the branch nearest 0.45).
        let mut sol = with_controls(
            [0.4, 0.43 - 63.0 * turn, 0.45 + turn, 6.9 - turn]
                .iter()
                .map(|&th| vec![th, 0.5])
                .collect(),
        );
        let moved = unwrap(&p, &per, &mut sol);
        let got: Vec<f64> = sol.phases[0].u.iter().map(|u| u[0]).collect();
        assert_eq!(moved, 2, "{got:?}");
        for (g, want) in got.iter().zip([0.4, 0.43, 0.45, 6.9 - turn]) {
            assert!((g - want).abs() < 1e-9, "{got:?}");
        }
        // The speed control is never touched.
        assert!(sol.phases[0].u.iter().all(|u| u[1] == 0.5));
        // The upper bound 7 keeps a value from moving above it.
        let mut sol2 = with_controls(vec![vec![6.9, 0.0], vec![7.05 - turn, 0.0]]);
        unwrap(&p, &per, &mut sol2);
        assert!((sol2.phases[0].u[1][0] - (7.05 - turn)).abs() < 1e-12);
    }
}
