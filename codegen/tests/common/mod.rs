//! Shared test helpers: the model corpus, random data, derivative checks.
#![allow(dead_code)]

use std::path::PathBuf;
use tgx_lang::ir;
use tgx_runtime::tgraph::{Data, PointFn, Problem};

/// Catalog models (`examples/*.tgx`) and the front end's corpus
/// (`tests/models/ok/*.tgx`), plus this crate's own models.
pub fn corpus() -> Vec<(String, String)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut out = Vec::new();
    for dir in ["examples", "tests/models/ok", "codegen/tests/models"] {
        let Ok(rd) = std::fs::read_dir(root.join(dir)) else {
            continue;
        };
        let mut files: Vec<PathBuf> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "tgx"))
            .collect();
        files.sort();
        for f in files {
            if let Ok(src) = std::fs::read_to_string(&f) {
                out.push((
                    format!(
                        "{dir}/{}",
                        f.file_name().unwrap_or_default().to_string_lossy()
                    ),
                    src,
                ));
            }
        }
    }
    out
}

/// xorshift64*.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (v >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// Random data for every declared item without a default: every size 3,
/// values in [0.5, 1.5] (positive, so radii and axes are valid).
pub fn random_data(m: &ir::Model, n: usize, rng: &mut Rng) -> Data {
    let mut d = Data::default();
    for s in &m.sizes {
        d.insert(&s.name, Vec::new(), vec![n as f64]);
    }
    for decl in &m.data {
        if decl.default.is_some() {
            continue;
        }
        let shape: Vec<usize> = decl
            .shape
            .iter()
            .map(|e| match e {
                ir::Extent::Fixed(k) => *k,
                ir::Extent::Size(_) => n,
            })
            .collect();
        let len: usize = shape.iter().product();
        let vals = (0..len).map(|_| rng.range(0.5, 1.5)).collect();
        d.insert(&decl.name, shape, vals);
    }
    d
}

/// Every kernel instance of a problem, with a label for messages.
pub fn instances(p: &Problem) -> Vec<(String, tgx_runtime::tgraph::Kernel, Vec<f64>)> {
    let mut out = vec![(
        "dynamics".to_string(),
        p.dynamics.kernel.clone(),
        p.dynamics.params.clone(),
    )];
    for (k, g) in p.path.iter().enumerate() {
        out.push((format!("path#{k}"), g.g.kernel.clone(), g.g.params.clone()));
    }
    if let tgx_runtime::tgraph::LabelMap::Explicit(b) = &p.label {
        out.push(("label".into(), b.kernel.clone(), b.params.clone()));
    }
    for s in &p.sets {
        for mb in &s.members {
            out.push((
                format!("phi {}[{}]", s.name, mb.index),
                s.phi.clone(),
                mb.params.clone(),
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

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

/// Checks the Jacobian and Hessian of `f` against central differences at
/// `x`; returns false (nothing checked) when `x` is outside the domain.
pub fn check_derivatives(
    name: &str,
    f: &dyn PointFn,
    params: &[f64],
    x: &[f64],
    rng: &mut Rng,
) -> bool {
    let (n, m) = (f.nin(), f.nout());
    let mut y = vec![0.0; m];
    if f.eval(x, params, &mut y).is_err() {
        return false;
    }
    let jp = f.jac_pattern();
    let mut jv = vec![0.0; jp.nnz()];
    if f.jac(x, params, &mut jv).is_err() {
        return false;
    }
    let mut dense = vec![0.0; m * n];
    for (k, (&r, &c)) in jp.rows.iter().zip(&jp.cols).enumerate() {
        dense[r * n + c] = jv[k];
    }
    let h = 1e-6;
    let mut yp = vec![0.0; m];
    let mut ym = vec![0.0; m];
    for j in 0..n {
        let mut xp = x.to_vec();
        let mut xm = x.to_vec();
        xp[j] += h;
        xm[j] -= h;
        if f.eval(&xp, params, &mut yp).is_err() || f.eval(&xm, params, &mut ym).is_err() {
            return false;
        }
        for i in 0..m {
            let fd = (yp[i] - ym[i]) / (2.0 * h);
            assert!(
                close(dense[i * n + j], fd, 1e-5),
                "{name}: d out[{i}] / d in[{j}] = {} but central difference gives {fd}",
                dense[i * n + j]
            );
        }
    }
    // Hessian of Σ λ_i f_i against differences of the gradient.
    let lambda: Vec<f64> = (0..m).map(|_| rng.range(-1.0, 1.0)).collect();
    let hp = f.hess_pattern();
    let mut hv = vec![0.0; hp.nnz()];
    if f.hess(x, params, &lambda, &mut hv).is_err() {
        return false;
    }
    let mut hd = vec![0.0; n * n];
    for (k, (&r, &c)) in hp.rows.iter().zip(&hp.cols).enumerate() {
        assert!(
            r >= c,
            "{name}: Hessian entry ({r}, {c}) above the diagonal"
        );
        hd[r * n + c] = hv[k];
    }
    let grad = |x: &[f64]| -> Option<Vec<f64>> {
        let mut v = vec![0.0; jp.nnz()];
        f.jac(x, params, &mut v).ok()?;
        let mut g = vec![0.0; n];
        for (k, (&r, &c)) in jp.rows.iter().zip(&jp.cols).enumerate() {
            g[c] += lambda[r] * v[k];
        }
        Some(g)
    };
    for j in 0..n {
        let mut xp = x.to_vec();
        let mut xm = x.to_vec();
        xp[j] += h;
        xm[j] -= h;
        let (Some(gp), Some(gm)) = (grad(&xp), grad(&xm)) else {
            return false;
        };
        for i in j..n {
            let fd = (gp[i] - gm[i]) / (2.0 * h);
            assert!(
                close(hd[i * n + j], fd, 1e-4),
                "{name}: Hessian ({i}, {j}) = {} but central difference gives {fd}",
                hd[i * n + j]
            );
        }
    }
    true
}
