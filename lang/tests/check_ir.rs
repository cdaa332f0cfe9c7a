//! Insta snapshots of the IR of every catalog model, and checks of the IR's
//! contents (params bound per member, loops kept, not unrolled).

use std::path::{Path, PathBuf};
use tgx_lang::driver;
use tgx_lang::ir::*;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn model(stem: &str) -> (Model, Option<Instance>) {
    let ex = root().join("examples");
    let src = std::fs::read(ex.join(format!("{stem}.tgx"))).expect("model");
    let data = std::fs::read_to_string(ex.join("data").join(format!("{stem}.json"))).ok();
    let out = driver::check_bytes(
        &format!("{stem}.tgx"),
        &src,
        data.as_deref().map(|d| ("data.json", d)),
    );
    assert!(!out.has_errors(), "{}", out.render());
    (out.model.expect("model"), out.instance)
}

#[test]
fn ir_snapshots() {
    let mut stems: Vec<String> = std::fs::read_dir(root().join("examples"))
        .expect("examples")
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let p = e.path();
            (p.extension().and_then(|x| x.to_str()) == Some("tgx"))
                .then(|| p.file_stem().and_then(|s| s.to_str()).map(String::from))
                .flatten()
        })
        .collect();
    stems.sort();
    assert!(!stems.is_empty());
    for s in stems {
        let (m, _) = model(&s);
        insta::assert_snapshot!(format!("ir_{s}"), m.pretty());
    }
}

#[test]
fn city_family_is_one_kernel_with_member_bindings() {
    let (m, inst) = model("dtsp");
    let inst = inst.expect("instance");
    let c = m.sets.iter().find(|s| s.name == "C").expect("C");
    let li = c.index.expect("family loop");
    assert_eq!(
        m.loops[li].lo,
        SizeExpr {
            size: None,
            offset: 1
        }
    );
    assert!(m.loops[li].hi.size.is_some());
    // phi is one expression; params name center[i][1], center[i][2], radius[i]
    let names: Vec<String> = c.params.iter().map(|p| m.param_name(p)).collect();
    assert_eq!(names, ["center[i][1]", "center[i][2]", "radius[i]"]);
    // evaluate phi for member 2 at its own centre: -1 (normalised)
    let mut loops = vec![0i64; m.loops.len()];
    loops[li] = 2;
    let p = inst.params(&c.params, &loops).expect("params");
    let mut v = vec![0.0; m.layout.n_slots()];
    v[m.layout.label(0) as usize] = p[0];
    v[m.layout.label(1) as usize] = p[1];
    let phi = m.graph.eval(c.phi, &v, &p).expect("eval");
    assert!((phi + 1.0).abs() < 1e-15, "{phi}");
    // on the boundary: 0
    v[m.layout.label(0) as usize] = p[0] + p[2];
    let phi = m.graph.eval(c.phi, &v, &p).expect("eval");
    assert!(phi.abs() < 1e-12, "{phi}");
}

#[test]
fn functional_constraints_stay_loops() {
    let (m, _) = model("fast_cemtspfn_1");
    let fc: Vec<&EndConstraint> = m
        .constraints
        .iter()
        .filter(|c| c.kind == ConstraintKind::Functional)
        .collect();
    assert_eq!(fc.len(), 1, "T[C[i]] >= tau[i] is one kernel over a loop");
    assert_eq!(fc[0].loops.len(), 1);
    assert_eq!(fc[0].lo, 0.0);
    assert_eq!(fc[0].hi, f64::INFINITY);
    assert_eq!(m.show_end(&fc[0].g), "T[C[i]]#0 - tau[i]");
    let b = m
        .constraints
        .iter()
        .filter(|c| c.kind == ConstraintKind::Boundary)
        .count();
    assert_eq!(b, 8, "l(t0) = 0 and l(tf) = 0, componentwise");
}

#[test]
fn distance_integrand_comes_from_the_connexion() {
    let (m, _) = model("dtsp");
    assert_eq!(m.integrals.len(), 1);
    assert_eq!(m.integrals[0].kind, IntegralKind::Distance { norm: 2.0 });
    assert_eq!(m.show(&m.integrals[0].integrand), "sqrt(w[1]^2 + w[2]^2)");
}

#[test]
fn polygon_tables_are_loops() {
    let (m, inst) = model("fast_tsp_dwell");
    let inst = inst.expect("instance");
    let c = &m.sets[0];
    let k = c.phi_max_over.expect("max over vertices");
    assert_eq!(m.loops[k].name, "vertex");
    // the centroid of city 1 is inside: max over edges of the signed distance < 0
    let i = c.index.expect("family");
    let mut loops = vec![0i64; m.loops.len()];
    loops[i] = 1;
    let nv = inst.size_expr(m.loops[k].hi);
    let mut cx = 0.0;
    let mut cy = 0.0;
    for v in 1..=nv {
        loops[k] = v;
        let p = inst.params(&c.params, &loops).expect("params");
        cx += p[0] / nv as f64;
        cy += p[1] / nv as f64;
    }
    let mut worst = f64::NEG_INFINITY;
    for v in 1..=nv {
        loops[k] = v;
        let p = inst.params(&c.params, &loops).expect("params");
        let mut x = vec![0.0; m.layout.n_slots()];
        x[m.layout.label(0) as usize] = cx;
        x[m.layout.label(1) as usize] = cy;
        worst = worst.max(m.graph.eval(c.phi, &x, &p).expect("eval"));
    }
    assert!(worst < 0.0, "{worst}");
}
