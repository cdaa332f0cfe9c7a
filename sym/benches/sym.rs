//! Benchmarks: tape evaluation of a moderately sized model kernel, and
//! building first and second derivatives of a ~1000-node graph.

use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion};
use tgx_sym::{Batch, BatchWorkspace, ExprId, Graph, Tape, Workspace};

/// A car-like model (state x, y, θ, v; control a, ω) with smooth drag and a
/// smooth penalty for each of `ncities` disks given as Params
/// (cx, cy, r per city): 4 dynamics outputs + 1 penalty output.
fn model(g: &mut Graph, ncities: u32) -> Vec<ExprId> {
    let (x, y, th, v, a, om) = (g.var(0), g.var(1), g.var(2), g.var(3), g.var(4), g.var(5));
    let c = g.cos(th);
    let s = g.sin(th);
    let dx = g.mul(v, c);
    let dy = g.mul(v, s);
    let dth = g.mul(v, om);
    let drag_c = g.constant(0.05);
    let sv = g.smooth_abs(v, 1e-3);
    let drag = g.mul(v, sv);
    let drag = g.mul(drag_c, drag);
    let dv = g.sub(a, drag);
    let mut terms = Vec::new();
    for k in 0..ncities {
        let (cx, cy, r) = (g.param(3 * k), g.param(3 * k + 1), g.param(3 * k + 2));
        let ex = g.sub(x, cx);
        let ey = g.sub(y, cy);
        let d2 = g.sum_squares(&[ex, ey]);
        let r2 = g.powi(r, 2);
        let gap = g.sub(r2, d2);
        let e = g.constant(10.0);
        let z = g.mul(e, gap);
        terms.push(g.sigmoid(z));
    }
    let pen = g.sum(&terms);
    vec![dx, dy, dth, dv, pen]
}

/// A deterministic pseudo-random graph of about `n` nodes over 10 Vars.
fn random_graph(n: usize) -> (Graph, Vec<ExprId>) {
    let mut g = Graph::new();
    let mut pool: Vec<ExprId> = (0..10).map(|i| g.var(i)).collect();
    let mut seed: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = |m: usize| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed % m as u64) as usize
    };
    while g.len() < n {
        let a = pool[pool.len() - 1 - next(pool.len().min(30))];
        let b = pool[next(pool.len())];
        let e = match next(8) {
            0 => g.add(a, b),
            1 => g.mul(a, b),
            2 => g.sub(a, b),
            3 => g.sin(a),
            4 => {
                let t = g.tanh(b);
                g.mul(a, t)
            }
            5 => g.sigmoid(a),
            6 => {
                let s = g.powi(b, 2);
                let one = g.constant(1.0);
                let d = g.add(s, one);
                g.div(a, d)
            }
            _ => g.cos(b),
        };
        pool.push(e);
    }
    let outs = pool[pool.len() - 8..].to_vec();
    (g, outs)
}

fn bench(c: &mut Criterion) {
    let wrt: Vec<u32> = (0..6).collect();
    let mut g = Graph::new();
    let f = model(&mut g, 20);
    let (jp, jv) = g.jacobian(&f, &wrt);
    let lams: Vec<ExprId> = (0..f.len() as u32).map(|i| g.param(100 + i)).collect();
    let (hp, hv) = g.hessian_lagrangian(&f, &lams, &wrt).unwrap();
    let mut outs = f.clone();
    outs.extend(&jv);
    outs.extend(&hv);
    let tape = Tape::compile(&g, &outs);
    eprintln!(
        "model kernel: graph {} nodes, tape {} instrs, {} registers, {} outputs (jac nnz {}, hess nnz {})",
        g.len(),
        tape.len(),
        tape.num_registers(),
        outs.len(),
        jp.nnz(),
        hp.nnz()
    );
    let vars = [0.3, -0.2, 0.7, 1.1, 0.1, -0.4];
    let mut params = vec![0.0; 105];
    for k in 0..20 {
        params[3 * k] = (k as f64 * 0.37).sin() * 3.0;
        params[3 * k + 1] = (k as f64 * 0.91).cos() * 3.0;
        params[3 * k + 2] = 0.2 + 0.01 * k as f64;
    }
    for p in &mut params[100..] {
        *p = 0.5;
    }
    let mut ws = Workspace::new();
    let mut out = vec![0.0; outs.len()];
    c.bench_function("tape_eval_model_fun_jac_hess", |b| {
        b.iter(|| {
            tape.eval(&mut ws, black_box(&vars), black_box(&params), &mut out)
                .unwrap();
            black_box(&out);
        })
    });
    // 64 points (collocation nodes) at once, params shared
    let npts = 64;
    let bvars: Vec<f64> = (0..npts)
        .flat_map(|k| vars.iter().map(move |v| v + 0.01 * k as f64))
        .collect();
    let batch = Batch {
        count: npts,
        vars_stride: 6,
        params_stride: 0,
    };
    let mut bws = BatchWorkspace::new();
    let mut bout = vec![0.0; npts * outs.len()];
    c.bench_function("tape_eval_batch64_model_fun_jac_hess", |b| {
        b.iter(|| {
            tape.eval_batch(
                &mut bws,
                batch,
                black_box(&bvars),
                black_box(&params),
                &mut bout,
            )
            .unwrap();
            black_box(&bout);
        })
    });
    c.bench_function("tape_eval_64_points_one_by_one", |b| {
        b.iter(|| {
            for k in 0..npts {
                tape.eval(
                    &mut ws,
                    black_box(&bvars[6 * k..6 * k + 6]),
                    black_box(&params),
                    &mut out,
                )
                .unwrap();
            }
            black_box(&out);
        })
    });
    c.bench_function("tape_compile_model_fun_jac_hess", |b| {
        b.iter(|| black_box(Tape::compile(&g, &outs)))
    });

    let (base, outs) = random_graph(1000);
    let wrt: Vec<u32> = (0..10).collect();
    {
        let mut g = base.clone();
        let (jp, _) = g.jacobian(&outs, &wrt);
        let n1 = g.len();
        let lams: Vec<ExprId> = (0..outs.len() as u32).map(|i| g.param(i)).collect();
        let (hp, _) = g.hessian_lagrangian(&outs, &lams, &wrt).unwrap();
        eprintln!(
            "random graph: {} nodes, +jacobian {} nodes (nnz {}), +hessian {} nodes (nnz {})",
            base.len(),
            n1,
            jp.nnz(),
            g.len(),
            hp.nnz()
        );
    }
    c.bench_function("jacobian_1000_nodes", |b| {
        b.iter_batched(
            || base.clone(),
            |mut g| black_box(g.jacobian(&outs, &wrt)),
            BatchSize::SmallInput,
        )
    });
    c.bench_function("hessian_lagrangian_1000_nodes", |b| {
        b.iter_batched(
            || base.clone(),
            |mut g| {
                let lams: Vec<ExprId> = (0..outs.len() as u32).map(|i| g.param(i)).collect();
                black_box(g.hessian_lagrangian(&outs, &lams, &wrt).unwrap())
            },
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
