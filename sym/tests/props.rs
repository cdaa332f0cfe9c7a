//! Property tests over random expression graphs on 3 Vars and 2 Params.
//!
//! The generator keeps every op inside its domain by construction
//! (`sqrt(e² + ½)`, `log(e² + ½)`, `a / (b² + ½)`, `tan(sin e)`, …); `exp`
//! is unguarded, so an occasional overflow is possible and is filtered
//! with `prop_assume!` where a test needs values.

mod common;

use common::{central_diff, close, close_fd, dual2_diff, dual_diff, max_intermediate};
use proptest::prelude::*;
use tgx_sym::{Batch, BatchError, BatchWorkspace, Dual, EvalError, ExprId, Graph, Tape, Workspace};

#[derive(Clone, Copy, Debug)]
enum U {
    Neg,
    Sqrt,
    Exp,
    Log,
    Sin,
    Cos,
    Tan,
    Atan,
    Tanh,
    Sigmoid,
    Softplus,
    Abs,
    Sign,
}

#[derive(Clone, Copy, Debug)]
enum B {
    Add,
    Sub,
    Mul,
    Div,
    Atan2,
    Min,
    Max,
}

#[derive(Clone, Debug)]
enum E {
    Var(u32),
    Param(u32),
    Const(f64),
    Un(U, Box<E>),
    Bin(B, Box<E>, Box<E>),
    Powi(Box<E>, i32),
    Pow(Box<E>, f64),
}

fn unary() -> impl Strategy<Value = U> {
    prop::sample::select(vec![
        U::Neg,
        U::Sqrt,
        U::Exp,
        U::Log,
        U::Sin,
        U::Cos,
        U::Tan,
        U::Atan,
        U::Tanh,
        U::Sigmoid,
        U::Softplus,
        U::Abs,
        U::Sign,
    ])
}

fn binary() -> impl Strategy<Value = B> {
    prop::sample::select(vec![
        B::Add,
        B::Sub,
        B::Mul,
        B::Div,
        B::Atan2,
        B::Min,
        B::Max,
    ])
}

fn expr() -> impl Strategy<Value = E> {
    let leaf = prop_oneof![
        (0u32..3).prop_map(E::Var),
        (0u32..2).prop_map(E::Param),
        prop::sample::select(vec![0.0, 1.0, -1.0, 2.0, 0.5, 3.7, -2.25]).prop_map(E::Const),
    ];
    leaf.prop_recursive(5, 48, 2, |inner| {
        prop_oneof![
            3 => (unary(), inner.clone()).prop_map(|(u, e)| E::Un(u, Box::new(e))),
            4 => (binary(), inner.clone(), inner.clone())
                .prop_map(|(b, x, y)| E::Bin(b, Box::new(x), Box::new(y))),
            1 => (inner.clone(), -3i32..=4).prop_map(|(e, n)| E::Powi(Box::new(e), n)),
            1 => (inner, prop::sample::select(vec![0.5, 1.5, -0.7, 2.3, -1.25]))
                .prop_map(|(e, c)| E::Pow(Box::new(e), c)),
        ]
    })
}

/// `e² + ½ > 0`.
fn positive(g: &mut Graph, e: ExprId) -> ExprId {
    let s = g.powi(e, 2);
    let h = g.constant(0.5);
    g.add(s, h)
}

/// Build `e`; with `smooth`, the non-smooth ops are replaced by smooth ones
/// (abs → sin, sign → cos, min → +, max → *).
fn build(g: &mut Graph, e: &E, smooth: bool) -> ExprId {
    match e {
        E::Var(s) => g.var(*s),
        E::Param(s) => g.param(*s),
        E::Const(c) => g.constant(*c),
        E::Un(u, a) => {
            let a = build(g, a, smooth);
            match u {
                U::Neg => g.neg(a),
                U::Sqrt => {
                    let p = positive(g, a);
                    g.sqrt(p)
                }
                U::Exp => g.exp(a),
                U::Log => {
                    let p = positive(g, a);
                    g.log(p)
                }
                U::Sin => g.sin(a),
                U::Cos => g.cos(a),
                U::Tan => {
                    let s = g.sin(a);
                    g.tan(s)
                }
                U::Atan => g.atan(a),
                U::Tanh => g.tanh(a),
                U::Sigmoid => g.sigmoid(a),
                U::Softplus => g.softplus(a),
                U::Abs if smooth => g.sin(a),
                U::Abs => g.abs(a),
                U::Sign if smooth => g.cos(a),
                U::Sign => g.sign(a),
            }
        }
        E::Bin(b, x, y) => {
            let x = build(g, x, smooth);
            let y = build(g, y, smooth);
            match b {
                B::Add => g.add(x, y),
                B::Sub => g.sub(x, y),
                B::Mul => g.mul(x, y),
                B::Div => {
                    let p = positive(g, y);
                    g.div(x, p)
                }
                B::Atan2 => {
                    let p = positive(g, y);
                    g.atan2(x, p)
                }
                B::Min if smooth => g.add(x, y),
                B::Min => g.min(x, y),
                B::Max if smooth => g.mul(x, y),
                B::Max => g.max(x, y),
            }
        }
        E::Powi(a, n) => {
            let a = build(g, a, smooth);
            if *n < 0 {
                let p = positive(g, a);
                g.powi(p, *n)
            } else {
                g.powi(a, *n)
            }
        }
        E::Pow(a, c) => {
            let a = build(g, a, smooth);
            let p = positive(g, a);
            let c = g.constant(*c);
            g.pow(p, c)
        }
    }
}

fn point() -> impl Strategy<Value = ([f64; 3], [f64; 2])> {
    (
        prop::array::uniform3(-2.0f64..2.0),
        prop::array::uniform2(-2.0f64..2.0),
    )
}

const WRT: [u32; 3] = [0, 1, 2];

proptest! {
    #![proptest_config(ProptestConfig { cases: 1024, ..ProptestConfig::default() })]

    /// (1) Simplification keeps values: the simplified and the raw graph
    /// agree exactly (`==`, so only the sign of a zero may differ) and fail
    /// together.
    #[test]
    fn simplification_keeps_values(e in expr(), (x, p) in point()) {
        let mut gs = Graph::new();
        let mut gr = Graph::new_unsimplified();
        let s = build(&mut gs, &e, false);
        let r = build(&mut gr, &e, false);
        match (gs.eval(s, &x, &p), gr.eval(r, &x, &p)) {
            (Ok(a), Ok(b)) => prop_assert!(a == b, "simplified {} vs raw {}: {}", a, b, gs.display(s)),
            (Err(_), Err(_)) => {}
            (a, b) => prop_assert!(false, "simplified {:?} vs raw {:?}", a, b),
        }
    }

    /// (2) Symbolic first derivatives agree with dual numbers and with
    /// central differences.
    #[test]
    fn gradient_matches_duals_and_central_differences(e in expr(), (x, p) in point()) {
        let mut g = Graph::new();
        let f = build(&mut g, &e, true);
        let f0 = g.eval(f, &x, &p);
        prop_assume!(f0.is_ok());
        let f0 = f0.unwrap();
        let grad = g.gradient_dense(f, &WRT);
        let deps = g.var_deps(f);
        let sparse = g.gradient(f, &WRT);
        for (k, &d) in grad.iter().enumerate() {
            // a derivative entry only for variables f depends on
            if sparse.iter().any(|&(j, _)| j == k) {
                prop_assert!(deps.contains(&(k as u32)));
            }
            let sym = g.eval(d, &x, &p);
            prop_assume!(sym.is_ok());
            let sym = sym.unwrap();
            let du = dual_diff(&g, f, &x, &p, k).unwrap();
            prop_assert!(close(sym, du, 1e-9), "d/dx{} of {}: symbolic {} vs dual {}", k, g.display(f), sym, du);
            // Differences cannot resolve wildly oscillating functions
            // (sin(x^6)…) nor see through absorption (1e22 + x): compare
            // only where f'/f, f''/f' and all intermediates are moderate.
            let curv = dual_diff(&g, d, &x, &p, k).unwrap_or(f64::INFINITY);
            let smooth_enough = curv.abs() <= 1e3 * (1.0 + sym.abs())
                && sym.abs() <= 1e3 * (1.0 + f0.abs())
                && max_intermediate(&g, f, &x, &p) <= 1e8;
            if let Some(fd) = central_diff(|z| g.eval(f, z, &p).ok(), &x, k).filter(|_| smooth_enough) {
                prop_assert!(close_fd(sym, fd, 1e-6 * (1.0 + f0.abs())),
                    "d/dx{} of {}: symbolic {} vs central {:?}", k, g.display(f), sym, fd);
            }
        }
    }

    /// (3) Hessian-of-the-Lagrangian entries agree with central differences
    /// of the symbolic gradient and with nested duals; the pattern is the
    /// lower triangle and missing entries are zero.
    #[test]
    fn hessian_matches_differences_of_gradient(
        e0 in expr(), e1 in expr(), (x, p) in point(), lam in prop::array::uniform2(-2.0f64..2.0)
    ) {
        let mut g = Graph::new();
        let f0 = build(&mut g, &e0, true);
        let f1 = build(&mut g, &e1, true);
        let (l0, l1) = (g.param(2), g.param(3));
        let params = [p[0], p[1], lam[0], lam[1]];
        let (pat, vals) = g.hessian_lagrangian(&[f0, f1], &[l0, l1], &WRT).unwrap();
        prop_assert!(pat.iter().all(|(r, c)| r >= c));
        let lf0 = g.mul(l0, f0);
        let lf1 = g.mul(l1, f1);
        let lag = g.add(lf0, lf1);
        prop_assume!(g.eval(lag, &x, &params).is_ok());
        let grad = g.gradient_dense(lag, &WRT);
        let t = Tape::compile(&g, &vals);
        let mut h = vec![0.0; vals.len()];
        let ok = t.eval(&mut Workspace::new(), &x, &params, &mut h);
        prop_assume!(ok.is_ok());
        for (j, &gj) in grad.iter().enumerate() {
            for k in 0..=j {
                let hv = pat.position(j, k).map_or(0.0, |i| h[i]);
                let exact = dual2_diff(&g, lag, &x, &params, j, k).unwrap();
                prop_assert!(close(hv, exact, 1e-8), "H[{}][{}] {} vs dual2 {}", j, k, hv, exact);
                let gj0 = g.eval(gj, &x, &params);
                prop_assume!(gj0.is_ok());
                let curv = dual2_diff(&g, gj, &x, &params, k, k).unwrap_or(f64::INFINITY);
                let g0 = gj0.clone().unwrap_or(f64::INFINITY);
                let smooth_enough = curv.abs() <= 1e3 * (1.0 + hv.abs())
                    && hv.abs() <= 1e3 * (1.0 + g0.abs())
                    && max_intermediate(&g, gj, &x, &params) <= 1e8;
                if let Some(fd) = central_diff(|z| g.eval(gj, z, &params).ok(), &x, k).filter(|_| smooth_enough) {
                    prop_assert!(close_fd(hv, fd, 1e-6 * (1.0 + gj0.unwrap().abs())),
                        "H[{}][{}] {} vs central {:?}", j, k, hv, fd);
                }
            }
        }
    }

    /// (4) Re-inserting any node returns its handle; rebuilding the same
    /// expression adds nothing.
    #[test]
    fn reinsertion_returns_the_existing_handle(e in expr()) {
        let mut g = Graph::new();
        let f = build(&mut g, &e, false);
        let n = g.len();
        prop_assert_eq!(build(&mut g, &e, false), f);
        for i in 0..n {
            let id = ExprId(i as u32);
            let node = *g.node(id);
            prop_assert_eq!(g.insert(node).unwrap(), id);
            prop_assert_eq!(g.lookup(&node), Some(id));
        }
        prop_assert_eq!(g.len(), n);
        // children before parents
        for (i, node) in g.nodes().iter().enumerate() {
            prop_assert!(node.args().all(|c| c.index() < i));
        }
    }

    /// (5) The tape equals the reference evaluator bit for bit (values and
    /// errors), with one workspace reused over several points, on f64 and
    /// on dual numbers.
    #[test]
    fn tape_equals_reference_evaluation(
        es in prop::collection::vec(expr(), 1..4),
        pts in prop::collection::vec(point(), 1..4),
    ) {
        let mut g = Graph::new();
        let mut outs: Vec<ExprId> = es.iter().map(|e| build(&mut g, e, false)).collect();
        let first = outs[0];
        outs.extend(g.gradient_dense(first, &WRT));
        let t = Tape::compile(&g, &outs);
        prop_assert!(t.len() <= g.len());
        let mut ws = Workspace::new();
        let mut out = vec![0.0; outs.len()];
        for (x, p) in &pts {
            let tape = t.eval(&mut ws, x, p, &mut out);
            let reference = g.eval_many(&outs, x, p);
            match (tape, reference) {
                (Ok(()), Ok(r)) => {
                    for (a, b) in out.iter().zip(&r) {
                        prop_assert_eq!(a.to_bits(), b.to_bits());
                    }
                }
                (Err(a), Err(b)) => prop_assert_eq!(a.to_string(), b.to_string()),
                (a, b) => prop_assert!(false, "tape {:?} vs reference {:?}", a, b),
            }
            // dual numbers through the same tape
            let xd: Vec<Dual> = x.iter().map(|&v| Dual::variable(v)).collect();
            let pd: Vec<Dual> = p.iter().map(|&v| Dual::constant(v)).collect();
            let mut wd = Workspace::new();
            let mut od = vec![Dual::constant(0.0); outs.len()];
            let td = t.eval(&mut wd, &xd, &pd, &mut od);
            let rd: Result<Vec<Dual>, EvalError> = g.eval_many(&outs, &xd, &pd);
            match (td, rd) {
                (Ok(()), Ok(r)) => {
                    for (a, b) in od.iter().zip(&r) {
                        prop_assert_eq!(a.re.to_bits(), b.re.to_bits());
                        prop_assert!(a.eps.to_bits() == b.eps.to_bits() || (a.eps.is_nan() && b.eps.is_nan()));
                    }
                }
                (Err(a), Err(b)) => prop_assert_eq!(a.to_string(), b.to_string()),
                (a, b) => prop_assert!(false, "dual tape {:?} vs reference {:?}", a, b),
            }
        }
    }

    /// Jacobian: pattern columns are exactly the variables each row depends
    /// on through nonzero partials, and values match duals.
    #[test]
    fn jacobian_matches_duals(es in prop::collection::vec(expr(), 1..4), (x, p) in point()) {
        let mut g = Graph::new();
        let outs: Vec<ExprId> = es.iter().map(|e| build(&mut g, e, true)).collect();
        prop_assume!(g.eval_many(&outs, &x, &p).is_ok());
        let (pat, vals) = g.jacobian(&outs, &WRT);
        for (i, &f) in outs.iter().enumerate() {
            let deps = g.var_deps(f);
            for k in 0..3 {
                let du = dual_diff(&g, f, &x, &p, k).unwrap();
                match pat.position(i, k) {
                    Some(pos) => {
                        prop_assert!(deps.contains(&(k as u32)));
                        let v = g.eval(vals[pos], &x, &p);
                        prop_assume!(v.is_ok());
                        prop_assert!(close(v.unwrap(), du, 1e-9));
                    }
                    None => prop_assert_eq!(du, 0.0),
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Batched evaluation equals point-by-point evaluation bit for bit,
    /// including the first failing point's error; shared and per-point
    /// params.
    #[test]
    fn batch_equals_scalar_evaluation(
        es in prop::collection::vec(expr(), 1..4),
        pts in prop::collection::vec(point(), 0..20),
        shared in any::<bool>(),
    ) {
        let mut g = Graph::new();
        let mut outs: Vec<ExprId> = es.iter().map(|e| build(&mut g, e, false)).collect();
        let first = outs[0];
        outs.extend(g.gradient_dense(first, &WRT));
        let t = Tape::compile(&g, &outs);
        let n = pts.len();
        let nout = outs.len();
        let vars: Vec<f64> = pts.iter().flat_map(|(x, _)| *x).collect();
        let params: Vec<f64> = if shared {
            pts.first().map_or(vec![0.0, 0.0], |(_, p)| p.to_vec())
        } else {
            pts.iter().flat_map(|(_, p)| *p).collect()
        };
        let batch = Batch { count: n, vars_stride: 3, params_stride: if shared { 0 } else { 2 } };
        let mut out = vec![0.0; n * nout];
        let res = t.eval_batch(&mut BatchWorkspace::new(), batch, &vars, &params, &mut out);
        let mut ws = Workspace::new();
        let mut o = vec![0.0; nout];
        for k in 0..n {
            let p = if shared { &params[..] } else { &params[2 * k..2 * k + 2] };
            match t.eval(&mut ws, &vars[3 * k..3 * k + 3], p, &mut o) {
                Ok(()) => {
                    for j in 0..nout {
                        prop_assert_eq!(out[k * nout + j].to_bits(), o[j].to_bits());
                    }
                }
                Err(e) => {
                    let be: BatchError = res.clone().unwrap_err();
                    prop_assert_eq!(be.point, k);
                    prop_assert_eq!(be.error.to_string(), e.to_string());
                    return Ok(());
                }
            }
        }
        prop_assert!(res.is_ok());
    }
}
