//! The tape backend on every catalog model: problems build, derivatives
//! match central differences, values match hand computations.

mod common;

use common::*;
use tgx_codegen::scaffold::check_source;
use tgx_codegen::tape;

#[test]
fn every_catalog_model_builds_and_differentiates() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut built = Vec::new();
    let mut failed = Vec::new();
    for (name, src) in corpus() {
        let m = match check_source(&src) {
            Ok(m) => m,
            Err(d) => {
                failed.push(format!("{name}: does not check ({} errors)", d.len()));
                continue;
            }
        };
        let spec = match tape::spec(&m) {
            Ok(s) => s,
            Err(e) => {
                failed.push(format!("{name}: {e}"));
                continue;
            }
        };
        let data = random_data(&m, 3, &mut rng);
        let p = match spec.instantiate(&data) {
            Ok(p) => p,
            Err(e) => {
                failed.push(format!("{name}: instantiate: {e}"));
                continue;
            }
        };
        let mut checked = 0;
        for (kname, k, params) in instances(&p) {
            for _ in 0..3 {
                let x: Vec<f64> = (0..k.nin()).map(|_| rng.range(0.3, 1.7)).collect();
                if check_derivatives(&format!("{name} {kname}"), &*k, &params, &x, &mut rng) {
                    checked += 1;
                }
            }
        }
        assert!(checked > 0, "{name}: no kernel could be evaluated");
        built.push(name);
    }
    eprintln!("built: {built:?}");
    assert!(failed.is_empty(), "not supported: {failed:#?}");
    assert!(built.iter().any(|n| n.ends_with("fast_cemtspfn_2.tgx")));
    assert!(built.iter().any(|n| n.ends_with("brachistochrone.tgx")));
    for must in [
        "fast_cemtspfn_1.tgx",
        "cetsp.tgx",
        "dtsp.tgx",
        "itsp.tgx",
        "keywords.tgx",
        "fast_tsp_dwell.tgx",
        "op_nbd.tgx",
    ] {
        assert!(
            built.iter().any(|n| n.ends_with(must)),
            "{must} not built: {failed:#?}"
        );
    }
}

fn catalog(name: &str) -> tgx_lang::ir::Model {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples")
        .join(name);
    let src = std::fs::read_to_string(&path).expect("model file");
    check_source(&src).unwrap_or_else(|d| panic!("{name}: {d:?}"))
}

#[test]
fn polygon_with_a_vertex_table_is_the_max_over_its_edges() {
    use tgx_runtime::tgraph::{Data, Geometry};
    let m = catalog("fast_tsp_dwell.tgx");
    // Two cities: the unit square and a triangle (counter-clockwise).
    let mut d = Data::default();
    d.insert(
        "verts",
        vec![2, 4, 2],
        vec![
            0., 0., 1., 0., 1., 1., 0., 1., 3., 0., 5., 0., 4., 2., 4., 2.,
        ],
    );
    d.insert("tau", vec![2], vec![0.5, 0.25]);
    let p = tape::problem_from_data(&m, &d).expect("instantiates");
    let s = &p.sets[0];
    assert_eq!(s.members.len(), 2);
    assert_eq!(s.phi.nparam(), s.members[0].params.len());
    assert_eq!(
        s.members[0].geometry,
        Some(Geometry::Polygon {
            vertices: vec![[0., 0.], [1., 0.], [1., 1.], [0., 1.]]
        })
    );
    let phi = |k: usize, x: f64, y: f64| -> f64 {
        let mut v = vec![0.0; p.nv()];
        v[0] = x;
        v[1] = y;
        let mut out = [0.0];
        s.phi.eval(&v, &s.members[k].params, &mut out).expect("phi");
        out[0]
    };
    // Signed distance to the nearest edge line: -0.5 at the centre, 1 one
    // unit right of the right edge, 0 on the boundary.
    assert!((phi(0, 0.5, 0.5) + 0.5).abs() < 1e-15);
    assert!((phi(0, 2.0, 0.5) - 1.0).abs() < 1e-15);
    assert!(phi(0, 1.0, 0.3).abs() < 1e-15);
    assert!((phi(0, 0.5, -0.25) - 0.25).abs() < 1e-15);
    // The triangle (its last vertex repeated: a zero-length edge is a
    // division by zero, reported as an error, not a panic).
    let mut v = vec![0.0; p.nv()];
    v[0] = 4.0;
    v[1] = 0.5;
    let mut out = [0.0];
    let e = s.phi.eval(&v, &s.members[1].params, &mut out);
    assert!(e.is_err(), "{e:?}");
    // A vertex table of the wrong shape is a data error naming it.
    let mut bad = d.clone();
    bad.insert("verts", vec![2, 4, 3], vec![0.0; 24]);
    let e = tape::problem_from_data(&m, &bad).err().expect("error");
    assert!(e.to_string().contains("verts"), "{e}");
}

#[test]
fn thresholded_score_counts_only_when_the_return_reaches_the_threshold() {
    use tgx_runtime::tgraph::{Data, FunctionalKind};
    let m = catalog("op_nbd.tgx");
    let mut d = Data::default();
    d.insert("center", vec![2, 2], vec![0., 0., 3., 0.]);
    d.insert("radius", vec![2], vec![1.0, 2.0]);
    d.insert("sigma", vec![2], vec![5.0, 7.0]);
    d.insert("rmin", vec![2], vec![0.3, 0.6]);
    d.insert("wcost", vec![1, 2], vec![1.0, 1.0]);
    d.insert("cmax", vec![1], vec![4.0]);
    d.insert("depot", vec![2], vec![0.0, 0.0]);
    d.insert("tmax", vec![], vec![10.0]);
    let p = tape::problem_from_data(&m, &d).expect("instantiates");
    assert_eq!(p.functionals.len(), 2);
    assert!(p
        .functionals
        .iter()
        .all(|f| matches!(f.kind, FunctionalKind::Return(_))));
    // The rate of city 2 at its centre is 1, on its boundary 0.
    let FunctionalKind::Return(rate) = &p.functionals[1].kind else {
        unreachable!()
    };
    let mut v = vec![0.0; p.nv()];
    v[0] = 3.0;
    let mut out = [0.0];
    rate.kernel.eval(&v, &rate.params, &mut out).expect("rate");
    assert_eq!(out[0], 1.0);
    v[0] = 5.0;
    rate.kernel.eval(&v, &rate.params, &mut out).expect("rate");
    assert!(out[0].abs() < 1e-15);
    // Objective (minimised): -(5·[R1 >= 0.3] + 7·[R2 >= 0.6]).
    let nx = p.nx();
    let ne = p.ne();
    let nrows = 1 + p.endpoint.names.len();
    let objective = |r1: f64, r2: f64| -> f64 {
        let mut e = vec![0.0; ne];
        e[1 + nx] = 1.0; // tf
        e[2 + 2 * nx] = r1;
        e[3 + 2 * nx] = r2;
        let mut out = vec![0.0; nrows];
        p.endpoint
            .f
            .kernel
            .eval(&e, &p.endpoint.f.params, &mut out)
            .expect("endpoint");
        out[0]
    };
    assert_eq!(objective(0.0, 0.0), 0.0);
    assert_eq!(objective(0.3, 0.0), -5.0);
    assert_eq!(objective(0.29, 0.6), -7.0);
    assert_eq!(objective(1.0, 1.0), -12.0);
}
