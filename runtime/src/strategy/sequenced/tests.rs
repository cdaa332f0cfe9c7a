//! Tests of the sequenced model and strategy.

use super::*;
use crate::strategy::tests::{b, one_city, Rate};

/// Central differences of every Jacobian and Hessian entry of a model
/// at a point, per phase and at the endpoint.
fn check_derivatives(m: &dyn Model) {
    let h = 1e-6;
    let close = |a: f64, fd: f64, tol: f64| (a - fd).abs() < tol * (1.0 + fd.abs());
    for k in 0..m.num_phases() {
        let d = m.phase_dims(k);
        let nv = d.nv(m.num_static());
        let nc = d.nc();
        let v: Vec<f64> = (0..nv)
            .map(|i| 0.3 + 0.37 * i as f64 - 0.1 * k as f64)
            .collect();
        let jp = m.continuous_jac_pattern(k);
        let jac = |x: &[f64]| {
            let mut jv = vec![0.0; jp.nnz()];
            m.continuous_jac(k, x, &mut jv).unwrap();
            jv
        };
        let jv = jac(&v);
        for (e, (&r, &c)) in jp.rows.iter().zip(&jp.cols).enumerate() {
            let (mut a, mut bb) = (v.clone(), v.clone());
            a[c] += h;
            bb[c] -= h;
            let (mut oa, mut ob) = (vec![0.0; nc], vec![0.0; nc]);
            m.continuous(k, &a, &mut oa).unwrap();
            m.continuous(k, &bb, &mut ob).unwrap();
            let fd = (oa[r] - ob[r]) / (2.0 * h);
            assert!(
                close(jv[e], fd, 1e-6),
                "phase {k} J[{r},{c}] {} vs {fd}",
                jv[e]
            );
        }
        let lam: Vec<f64> = (0..nc).map(|i| 0.5 - 0.3 * i as f64).collect();
        let grad = |x: &[f64]| {
            let jv = jac(x);
            let mut g = vec![0.0; nv];
            for (e, (&r, &c)) in jp.rows.iter().zip(&jp.cols).enumerate() {
                g[c] += lam[r] * jv[e];
            }
            g
        };
        let hp = m.continuous_hess_pattern(k);
        let mut hv = vec![0.0; hp.nnz()];
        m.continuous_hess(k, &v, &lam, &mut hv).unwrap();
        for (e, (&r, &c)) in hp.rows.iter().zip(&hp.cols).enumerate() {
            assert!(r >= c, "phase {k} Hessian entry above the diagonal");
            let (mut a, mut bb) = (v.clone(), v.clone());
            a[c] += h;
            bb[c] -= h;
            let fd = (grad(&a)[r] - grad(&bb)[r]) / (2.0 * h);
            assert!(
                close(hv[e], fd, 1e-5),
                "phase {k} H[{r},{c}] {} vs {fd}",
                hv[e]
            );
        }
    }
    // Endpoint.
    let ne = crate::model::endpoint_len(m);
    let no = 1 + m.num_endpoint();
    let e: Vec<f64> = (0..ne).map(|i| 0.2 + 0.11 * i as f64).collect();
    let jp = m.endpoint_jac_pattern();
    let jac = |x: &[f64]| {
        let mut jv = vec![0.0; jp.nnz()];
        m.endpoint_jac(x, &mut jv).unwrap();
        jv
    };
    let jv = jac(&e);
    let mut dense = vec![vec![0.0; ne]; no];
    for (k, (&r, &c)) in jp.rows.iter().zip(&jp.cols).enumerate() {
        dense[r][c] += jv[k];
    }
    for c in 0..ne {
        let (mut a, mut bb) = (e.clone(), e.clone());
        a[c] += h;
        bb[c] -= h;
        let (mut oa, mut ob) = (vec![0.0; no], vec![0.0; no]);
        m.endpoint(&a, &mut oa).unwrap();
        m.endpoint(&bb, &mut ob).unwrap();
        for r in 0..no {
            let fd = (oa[r] - ob[r]) / (2.0 * h);
            assert!(
                close(dense[r][c], fd, 1e-6),
                "endpoint J[{r},{c}] {} vs {fd}",
                dense[r][c]
            );
        }
    }
    let lam: Vec<f64> = (0..no).map(|i| 1.0 - 0.2 * i as f64).collect();
    let grad = |x: &[f64]| {
        let jv = jac(x);
        let mut g = vec![0.0; ne];
        for (k, (&r, &c)) in jp.rows.iter().zip(&jp.cols).enumerate() {
            g[c] += lam[r] * jv[k];
        }
        g
    };
    let hp = m.endpoint_hess_pattern();
    let mut hv = vec![0.0; hp.nnz()];
    m.endpoint_hess(&e, &lam, &mut hv).unwrap();
    let mut hd = vec![vec![0.0; ne]; ne];
    for (k, (&r, &c)) in hp.rows.iter().zip(&hp.cols).enumerate() {
        assert!(r >= c);
        hd[r][c] += hv[k];
    }
    for c in 0..ne {
        let (mut a, mut bb) = (e.clone(), e.clone());
        a[c] += h;
        bb[c] -= h;
        let (ga, gb) = (grad(&a), grad(&bb));
        for r in c..ne {
            let fd = (ga[r] - gb[r]) / (2.0 * h);
            assert!(
                close(hd[r][c], fd, 1e-5),
                "endpoint H[{r},{c}] {} vs {fd}",
                hd[r][c]
            );
        }
    }
}

/// The one-city problem with a quadratic endpoint term, so that the
/// endpoint Hessian's affine map is exercised.
struct QuadEnd;
impl crate::kernel_ad::AdFn for QuadEnd {
    fn nin(&self) -> usize {
        7
    }
    fn nparam(&self) -> usize {
        1
    }
    fn nout(&self) -> usize {
        6
    }
    fn eval<S: crate::ad::Scalar>(&self, e: &[S], p: &[f64], o: &mut [S]) {
        o[0] = e[3] - e[0] + e[6] * e[6] * 0.1 + e[6] * e[3] * 0.2;
        o[1] = e[1];
        o[2] = e[2];
        o[3] = e[4];
        o[4] = e[5];
        o[5] = e[6] - p[0];
    }
}

#[test]
fn sequenced_model_derivatives_match_finite_differences() {
    let mut p = one_city();
    p.endpoint.f = b(QuadEnd, vec![1.0]);
    let m = SequencedModel::new(&p, &[(0, 0)], Margins::default()).unwrap();
    assert_eq!(m.num_phases(), 3);
    assert_eq!(m.phase_kind(1), PhaseKind::Dwell(0));
    check_derivatives(&m);
    // A return functional integrates its rate over the dwell phase.
    let mut r = one_city();
    r.functionals[0].kind = FunctionalKind::Return(b(Rate, vec![]));
    let m = SequencedModel::new(&r, &[(0, 0)], Margins::default()).unwrap();
    assert_eq!(m.phase_dims(1).nint, 1);
    assert_eq!(m.phase_dims(0).nint, 0);
    check_derivatives(&m);
}

#[test]
fn a_bad_order_is_refused() {
    let p = one_city();
    let e = SequencedModel::new(&p, &[(0, 3)], Margins::default()).err();
    assert!(e.is_some_and(|e| e.0.contains("not a city member")));
}

#[test]
fn sequenced_strategy_solves_the_one_city_dwell_and_verifies() {
    let p = one_city();
    let opts = SequencedOptions {
        step: 0.1,
        ..SequencedOptions::default()
    };
    let r = solve_sequenced(&p, &opts).unwrap();
    let out = &r.outcome;
    let tf = out.solution.phases.last().unwrap().tf;
    assert_eq!(r.order, vec![(0, 0)]);
    assert!(
        out.report.verified,
        "stages {:?}, failures {:?}",
        out.stages,
        out.report.failures().collect::<Vec<_>>()
    );
    // Exact optimum 4; the margins cost a little.
    assert!((tf - 4.0).abs() < 2e-3, "tf = {tf}");
    assert!(tf >= 4.0 - 1e-6, "tf = {tf} below the exact optimum");
    assert!(out.report.functionals[0] >= 1.0 - 1e-6);
    assert_eq!(out.solution.phases.len(), 3);
}
