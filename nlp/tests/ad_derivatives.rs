//! The AD adapter's derivatives against central differences, for every
//! validation problem, at points inside the bounds; and its patterns.

use proptest::prelude::*;
use tgx_nlp::ad::{check_continuous_fd, check_endpoint_fd, AdModel};
use tgx_nlp::problems::{self, Case, DoubleIntegrator};
use tgx_nlp::{endpoint_len, Model};

/// A point strictly inside `[lo, hi]` chosen by `s ∈ [0, 1)` (or near the
/// finite end of a half-bounded interval, or around 1 for a free one).
fn inside(lo: f64, hi: f64, s: f64) -> f64 {
    match (lo.is_finite(), hi.is_finite()) {
        (true, true) if hi > lo => lo + (0.15 + 0.7 * s) * (hi - lo),
        (true, true) => lo,
        (true, false) => lo + 0.2 + s,
        (false, true) => hi - 0.2 - s,
        (false, false) => 0.3 + 1.4 * s,
    }
}

fn phase_point(case: &Case, phase: usize, s: &[f64]) -> Vec<f64> {
    let m = &case.model;
    let d = m.phase_dims(phase);
    let b = m.phase_bounds(phase);
    let (plo, phi) = m.static_bounds();
    let mut v = Vec::new();
    let mut k = 0;
    let mut next = || {
        k += 1;
        s[(k - 1) % s.len()]
    };
    for i in 0..d.nx {
        v.push(inside(b.x_lo[i], b.x_hi[i], next()));
    }
    for i in 0..d.nu {
        v.push(inside(b.u_lo[i], b.u_hi[i], next()));
    }
    for i in 0..m.num_static() {
        v.push(inside(plo[i], phi[i], next()));
    }
    v.push(inside(b.t0.0, b.tf.1, next()));
    v
}

fn endpoint_point(case: &Case, s: &[f64]) -> Vec<f64> {
    let ne = endpoint_len(case.model.as_ref());
    (0..ne).map(|i| 0.4 + 1.3 * s[i % s.len()]).collect()
}

fn check_case(case: &Case, s: &[f64]) {
    let m = case.model.as_ref();
    for k in 0..m.num_phases() {
        let v = phase_point(case, k, s);
        let nc = m.phase_dims(k).nc();
        let lambda: Vec<f64> = (0..nc)
            .map(|i| 1.0 - 0.37 * i as f64 + s[i % s.len()])
            .collect();
        let (je, he) = check_continuous_fd(m, k, &v, &lambda, 1e-6)
            .unwrap_or_else(|e| panic!("{}: {e}", case.name));
        assert!(
            je < 1e-6,
            "{} continuous Jacobian error {je:e} at {v:?}",
            case.name
        );
        assert!(
            he < 1e-5,
            "{} continuous Hessian error {he:e} at {v:?}",
            case.name
        );
    }
    let e = endpoint_point(case, s);
    let lambda: Vec<f64> = (0..=m.num_endpoint())
        .map(|i| 0.8 + 0.5 * i as f64)
        .collect();
    let (je, he) = check_endpoint_fd(m, &e, &lambda, 1e-6)
        .unwrap_or_else(|err| panic!("{}: {err}", case.name));
    assert!(je < 1e-6, "{} endpoint Jacobian error {je:e}", case.name);
    assert!(he < 1e-5, "{} endpoint Hessian error {he:e}", case.name);
}

#[test]
fn all_problems_build_and_match_central_differences() {
    let cases = problems::all().expect("validation problems build");
    assert_eq!(cases.len(), problems::NAMES.len());
    for case in &cases {
        check_case(case, &[0.13, 0.71, 0.42, 0.95, 0.27, 0.58, 0.04]);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    #[test]
    fn derivatives_match_central_differences_at_random_points(
        s in proptest::collection::vec(0.0f64..1.0, 11),
        which in 0usize..problems::NAMES.len(),
    ) {
        let case = problems::by_name(problems::NAMES[which]).expect("listed").expect("builds");
        check_case(&case, &s);
    }
}

#[test]
fn patterns_are_lower_triangular_and_free_of_duplicates() {
    for case in problems::all().expect("build") {
        let m = case.model.as_ref();
        let np = m.num_static();
        let mut pats = vec![(m.endpoint_jac_pattern(), m.endpoint_hess_pattern())];
        for k in 0..m.num_phases() {
            let d = m.phase_dims(k);
            let (j, h) = (m.continuous_jac_pattern(k), m.continuous_hess_pattern(k));
            assert_eq!((j.nrows, j.ncols), (d.nc(), d.nv(np)), "{}", case.name);
            assert_eq!((h.nrows, h.ncols), (d.nv(np), d.nv(np)), "{}", case.name);
            pats.push((j, h));
        }
        for (j, h) in pats {
            let mut seen = std::collections::HashSet::new();
            for (&r, &c) in j.rows.iter().zip(&j.cols) {
                assert!(
                    seen.insert((r, c)),
                    "{}: duplicate Jacobian entry",
                    case.name
                );
            }
            seen.clear();
            for (&r, &c) in h.rows.iter().zip(&h.cols) {
                assert!(r >= c, "{}: Hessian entry above the diagonal", case.name);
                assert!(
                    seen.insert((r, c)),
                    "{}: duplicate Hessian entry",
                    case.name
                );
            }
        }
    }
}

#[test]
fn double_integrator_patterns_are_exactly_structural() {
    let m = AdModel::new(DoubleIntegrator).expect("builds");
    // v = [x, v, u, t]; f = [v, u]: ∂f0/∂v and ∂f1/∂u only, linear.
    let j = m.continuous_jac_pattern(0);
    assert_eq!(j.rows, vec![0, 1]);
    assert_eq!(j.cols, vec![1, 2]);
    assert_eq!(m.continuous_hess_pattern(0).nnz(), 0);
    // e = [t0, x0, v0, tf, xf, vf]; J = tf.
    let je = m.endpoint_jac_pattern();
    assert_eq!((je.rows.clone(), je.cols.clone()), (vec![0], vec![3]));
    assert_eq!(m.endpoint_hess_pattern().nnz(), 0);
}

#[test]
fn goddard_hessian_pattern_is_the_nonlinear_block() {
    let case = problems::by_name("goddard")
        .expect("listed")
        .expect("builds");
    let h = case.model.continuous_hess_pattern(0);
    // v = [h, v, m, T, t]: h–h, v–h, v–v, m–h, m–v, m–m, T–m (T/m); nothing with t.
    let mut got: Vec<(usize, usize)> = h.rows.iter().copied().zip(h.cols.iter().copied()).collect();
    got.sort();
    assert_eq!(
        got,
        vec![(0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2), (3, 2)]
    );
}

#[test]
fn wrong_lengths_are_errors_not_panics() {
    let m = AdModel::new(DoubleIntegrator).expect("builds");
    let mut out = vec![0.0; 2];
    let err = m
        .continuous(0, &[0.0; 3], &mut out)
        .expect_err("short input");
    assert_eq!(err.function, "continuous");
    assert_eq!(err.message, "input has length 3, expected 4");
    let err = m
        .continuous_jac(5, &[0.0; 4], &mut out)
        .expect_err("bad phase");
    assert_eq!(err.message, "phase 5 out of range (model has 1 phases)");
}
