//! Generated code vs the tape evaluator on every generated catalog model:
//! same patterns, and values, Jacobians and Hessians equal to a few ulps
//! at random points (the emitter follows the same op table). The tape
//! itself is checked against central differences in tgx-codegen's tests.

use tgx_codegen_demo::catalog::{GENERATED, SKIPPED};
use tgx_runtime::tgraph::{Data, Kernel, LabelMap, Problem};

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn random_data(spec: &tgx_runtime::tgraph::spec::Spec, rng: &mut Rng) -> Data {
    use tgx_runtime::tgraph::spec::Extent;
    let mut d = Data::default();
    for s in &spec.sizes {
        d.insert(s, vec![], vec![3.0]);
    }
    for decl in &spec.data {
        if decl.default.is_some() {
            continue;
        }
        let shape: Vec<usize> = decl
            .shape
            .iter()
            .map(|e| match e {
                Extent::Fixed(k) => *k,
                Extent::Size(_) => 3,
            })
            .collect();
        let n = shape.iter().product();
        d.insert(
            &decl.name,
            shape,
            (0..n).map(|_| 0.5 + rng.next()).collect(),
        );
    }
    d
}

fn kernels(p: &Problem) -> Vec<(String, Kernel, Vec<f64>)> {
    let mut out = vec![(
        "dynamics".to_string(),
        p.dynamics.kernel.clone(),
        p.dynamics.params.clone(),
    )];
    for (k, g) in p.path.iter().enumerate() {
        out.push((format!("path#{k}"), g.g.kernel.clone(), g.g.params.clone()));
    }
    if let LabelMap::Explicit(b) = &p.label {
        out.push(("label".into(), b.kernel.clone(), b.params.clone()));
    }
    for s in &p.sets {
        for m in &s.members {
            out.push((
                format!("phi {}[{}]", s.name, m.index),
                s.phi.clone(),
                m.params.clone(),
            ));
        }
    }
    for f in &p.functionals {
        if let tgx_runtime::tgraph::FunctionalKind::Return(b) = &f.kind {
            out.push((
                format!("rate {}", f.name),
                b.kernel.clone(),
                b.params.clone(),
            ));
        }
    }
    for (n, b) in &p.integrals {
        out.push((n.clone(), b.kernel.clone(), b.params.clone()));
    }
    out.push((
        "endpoint".into(),
        p.endpoint.f.kernel.clone(),
        p.endpoint.f.params.clone(),
    ));
    out
}

fn ulps(a: f64, b: f64) -> u64 {
    if a == b {
        return 0;
    }
    let (x, y) = (a.to_bits() as i64, b.to_bits() as i64);
    if (x < 0) != (y < 0) {
        return u64::MAX;
    }
    (x - y).unsigned_abs()
}

fn same(name: &str, what: &str, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "{name} {what}: lengths");
    for (k, (&x, &y)) in a.iter().zip(b).enumerate() {
        assert!(
            ulps(x, y) <= 4 || (x - y).abs() < 1e-300,
            "{name} {what}[{k}]: generated {x} vs tape {y}"
        );
    }
}

#[test]
fn generated_code_matches_the_tape() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut rng = Rng(12345);
    let mut compared = 0usize;
    for (file, problem_fn) in GENERATED {
        let src = std::fs::read_to_string(root.join(file)).expect("model file");
        let m = tgx_codegen::scaffold::check_source(&src).expect("model checks");
        let tape_spec = tgx_codegen::tape::spec(&m).expect("tape spec");
        let data = random_data(&tape_spec, &mut rng);
        let pg = problem_fn(&data).expect("generated instantiate");
        let pt = tape_spec.instantiate(&data).expect("tape instantiate");
        assert_eq!(pg.endpoint.names, pt.endpoint.names, "{file}");
        assert_eq!(pg.endpoint.lo, pt.endpoint.lo, "{file}");
        assert_eq!(pg.sets.len(), pt.sets.len(), "{file}");
        for (a, b) in pg.sets.iter().zip(&pt.sets) {
            assert_eq!(a.members, b.members, "{file}: members of {}", a.name);
        }
        let (kg, kt) = (kernels(&pg), kernels(&pt));
        assert_eq!(kg.len(), kt.len(), "{file}: kernel count");
        for ((name, g, gp), (_, t, tp)) in kg.iter().zip(&kt) {
            let name = format!("{file} {name}");
            assert_eq!(gp, tp, "{name}: params");
            assert_eq!(g.jac_pattern(), t.jac_pattern(), "{name}: jacobian pattern");
            assert_eq!(
                g.hess_pattern(),
                t.hess_pattern(),
                "{name}: hessian pattern"
            );
            for _ in 0..4 {
                let x: Vec<f64> = (0..g.nin()).map(|_| 0.3 + 1.4 * rng.next()).collect();
                let lam: Vec<f64> = (0..g.nout()).map(|_| rng.next() - 0.5).collect();
                let (mut a, mut b) = (vec![0.0; g.nout()], vec![0.0; g.nout()]);
                let (ra, rb) = (g.eval(&x, gp, &mut a), t.eval(&x, tp, &mut b));
                assert_eq!(ra.is_ok(), rb.is_ok(), "{name}: eval ok-ness {ra:?} {rb:?}");
                if ra.is_err() {
                    continue;
                }
                same(&name, "value", &a, &b);
                let n = g.jac_pattern().nnz();
                let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
                g.jac(&x, gp, &mut a).expect("jac");
                t.jac(&x, tp, &mut b).expect("jac");
                same(&name, "jacobian", &a, &b);
                let n = g.hess_pattern().nnz();
                let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
                g.hess(&x, gp, &lam, &mut a).expect("hess");
                t.hess(&x, tp, &lam, &mut b).expect("hess");
                same(&name, "hessian", &a, &b);
                compared += 1;
            }
        }
    }
    eprintln!("compared {compared} kernel evaluations; skipped: {SKIPPED:?}");
    assert!(SKIPPED.is_empty(), "{SKIPPED:?}");
    for must in ["fast_cemtspfn_2.tgx", "fast_tsp_dwell.tgx", "op_nbd.tgx"] {
        assert!(GENERATED.iter().any(|(f, _)| f.ends_with(must)), "{must}");
    }
    assert!(compared > 50);
}

#[test]
fn macro_and_build_rs_agree() {
    let text = r#"{"center": [[0,0],[3,0]], "axes": [[1,1],[1,0.5]], "angle": [0, 0.3], "tau": [0.1, 0.2],
        "obs_center": [[1.5, 1]], "obs_axes": [[0.3, 0.3]], "obs_angle": [0], "depot": [0, -2], "vmax": 1, "umax": 1}"#;
    let p =
        tgx_codegen_demo::from_macro::fast_cemtspfn_2::problem_from_json(text).expect("data fits");
    assert_eq!(p.sets[0].members.len(), 2);
    assert_eq!(p.sets[1].members.len(), 1);
    assert_eq!(p.functionals.len(), 2);
    // phi of city 1 at its centre is -1 (normalised ellipse).
    let mut v = vec![0.0; p.nv()];
    let mut out = [0.0];
    p.sets[0]
        .phi
        .eval(&v, &p.sets[0].members[0].params, &mut out)
        .expect("phi");
    assert_eq!(out[0], -1.0);
    v[0] = 1.0; // on the boundary of the unit disk
    p.sets[0]
        .phi
        .eval(&v, &p.sets[0].members[0].params, &mut out)
        .expect("phi");
    assert!(out[0].abs() < 1e-15);
    // A wrong shape is an error naming the item, not a panic.
    let bad = text.replace(r#""tau": [0.1, 0.2]"#, r#""tau": [0.1]"#);
    let e = tgx_codegen_demo::from_macro::fast_cemtspfn_2::problem_from_json(&bad)
        .err()
        .expect("error");
    assert_eq!(e.item, "tau");
    let q =
        tgx_codegen_demo::inline::double_integrator::problem(&Data::default()).expect("defaults");
    assert_eq!(q.nx(), 2);
    assert_eq!(q.tf, (0.1, 10.0));
}

/// Evaluation speed, generated vs tape, for fast_cemtspfn_2 with 80 cities:
/// the Jacobian and Hessian of every pointwise kernel at one node (dynamics,
/// path, label, 80 city and 2 obstacle set functions) and of the endpoint.
/// Printed, not asserted beyond "both ran" (timings depend on the machine;
/// tests run at the test profile's opt-level).
#[test]
fn eval_speed_generated_vs_tape() {
    let n = 80;
    let mut rng = Rng(7);
    let mut d = Data::default();
    let mut grid = |k: usize| -> Vec<f64> { (0..k).map(|_| 0.5 + rng.next()).collect() };
    d.insert("center", vec![n, 2], grid(2 * n));
    d.insert("axes", vec![n, 2], grid(2 * n));
    d.insert("angle", vec![n], grid(n));
    d.insert("tau", vec![n], grid(n));
    d.insert("obs_center", vec![2, 2], grid(4));
    d.insert("obs_axes", vec![2, 2], grid(4));
    d.insert("obs_angle", vec![2], grid(2));
    d.insert("depot", vec![2], grid(2));
    d.insert("vmax", vec![], vec![1.0]);
    d.insert("umax", vec![], vec![1.0]);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let src = std::fs::read_to_string(root.join("examples/fast_cemtspfn_2.tgx")).expect("model");
    let m = tgx_codegen::scaffold::check_source(&src).expect("checks");
    let pg = tgx_codegen_demo::from_macro::fast_cemtspfn_2::problem(&d).expect("generated");
    let pt = tgx_codegen::tape::problem_from_data(&m, &d).expect("tape");
    assert_eq!(pg.functionals.len(), n);
    let time = |p: &Problem| -> std::time::Duration {
        let ks = kernels(p);
        // (input, Jacobian, Hessian, multipliers) per kernel.
        type Bufs = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);
        let mut bufs: Vec<Bufs> = ks
            .iter()
            .map(|(_, k, _)| {
                (
                    (0..k.nin()).map(|i| 0.3 + 0.01 * i as f64).collect(),
                    vec![0.5; k.nout()],
                    vec![0.0; k.jac_pattern().nnz()],
                    vec![0.0; k.hess_pattern().nnz()],
                )
            })
            .collect();
        let reps = 200;
        let t = std::time::Instant::now();
        for _ in 0..reps {
            for ((_, k, params), (x, lam, jv, hv)) in ks.iter().zip(bufs.iter_mut()) {
                k.jac(x, params, jv).expect("jac");
                k.hess(x, params, lam, hv).expect("hess");
            }
        }
        t.elapsed() / reps
    };
    let (tg, tt) = (time(&pg), time(&pt));
    eprintln!(
        "fast_cemtspfn_2, 80 cities: one Jacobian + Hessian of every kernel instance: generated {tg:?}, tape {tt:?} (ratio {:.2})",
        tt.as_secs_f64() / tg.as_secs_f64()
    );
    assert!(tg.as_nanos() > 0 && tt.as_nanos() > 0);
}
