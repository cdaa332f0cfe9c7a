//! Unit tests of the op table, simplification, printing, errors, sparsity
//! and the tape, each against known values.

mod common;

use common::{central_diff, close, close_fd, dual_diff};
use tgx_sym::{
    DomainKind, EvalError, ExprId, Graph, GraphError, Leaf, Names, Node, Op, Tape, Workspace,
    ALL_OPS, HELPERS_SOURCE,
};

/// Points (x0, x1) inside each op's domain and away from kinks.
fn points(op: Op) -> Vec<[f64; 2]> {
    match op {
        Op::Pow => vec![[1.7, 0.6], [0.4, -1.3], [2.5, 3.0]],
        Op::Log | Op::Sqrt => vec![[0.7, 0.0], [3.2, 0.0]],
        Op::Div => vec![[0.7, 1.3], [-2.0, -0.4]],
        Op::Tan => vec![[0.3, 0.0], [-1.2, 0.0]],
        Op::Min | Op::Max => vec![[0.7, 1.3], [1.3, 0.7], [-2.0, 5.0]],
        Op::Abs | Op::Sign => vec![[-0.7, 0.0], [1.1, 0.0]],
        Op::Powi(_) => vec![[0.7, 0.0], [-1.6, 0.0]],
        _ => vec![[0.7, 1.3], [-1.1, 0.4], [2.0, -3.0]],
    }
}

fn check_op_partials(op: Op) {
    let mut g = Graph::new();
    let (x, y) = (g.var(0), g.var(1));
    let args: Vec<ExprId> = if op.arity() == 1 { vec![x] } else { vec![x, y] };
    let f = g.apply(op, &args).unwrap();
    for pt in points(op) {
        for k in 0..op.arity() {
            let d = g.diff(f, k as u32);
            let sym = g.eval(d, &pt, &[]).unwrap();
            let fd = central_diff(|z| g.eval(f, z, &[]).ok(), &pt, k).unwrap();
            let du = dual_diff(&g, f, &pt, &[], k).unwrap();
            assert!(
                close_fd(sym, fd, 1e-9),
                "{op} d/dx{k} at {pt:?}: symbolic {sym} vs central {fd:?}"
            );
            assert!(
                fd.1 < 1e-5 * (1.0 + sym.abs()),
                "{op}: the difference itself is accurate: {fd:?}"
            );
            assert!(
                close(sym, du, 1e-12),
                "{op} d/dx{k} at {pt:?}: symbolic {sym} vs dual {du}"
            );
        }
    }
}

#[test]
fn every_op_partial_matches_finite_differences_and_duals() {
    for op in ALL_OPS {
        check_op_partials(op);
    }
    for n in [-3, -1, 0, 1, 3, 5] {
        check_op_partials(Op::Powi(n));
    }
}

#[test]
fn sign_has_no_derivative_entry() {
    let mut g = Graph::new();
    let x = g.var(0);
    let s = g.sign(x);
    assert!(g.gradient(s, &[0]).is_empty());
    let zero = g.constant(0.0);
    assert_eq!(g.diff(s, 0), zero);
}

#[test]
fn sigmoid_and_softplus_are_overflow_safe() {
    let mut g = Graph::new();
    let x = g.var(0);
    let s = g.sigmoid(x);
    let sp = g.softplus(x);
    let ds = g.diff(s, 0);
    let dsp = g.diff(sp, 0);
    let t = Tape::compile(&g, &[s, sp, ds, dsp]);
    let mut ws = Workspace::new();
    let mut out = [0.0; 4];
    t.eval(&mut ws, &[1000.0], &[], &mut out).unwrap();
    assert_eq!(out, [1.0, 1000.0, 0.0, 1.0]);
    t.eval(&mut ws, &[-1000.0], &[], &mut out).unwrap();
    assert_eq!(out, [0.0, 0.0, 0.0, 0.0]);
    t.eval(&mut ws, &[-30.0], &[], &mut out).unwrap();
    let e = (-30.0f64).exp();
    assert!(close(out[0], e / (1.0 + e), 1e-15) && (out[1] - e).abs() < 1e-25);
    t.eval(&mut ws, &[0.0], &[], &mut out).unwrap();
    assert_eq!(out[0], 0.5);
    assert!((out[1] - 2f64.ln()).abs() < 1e-16 && out[2] == 0.25 && out[3] == 0.5);
    // Dual numbers at the extremes stay finite too.
    let d = g
        .eval_scalar(sp, &[tgx_sym::Dual::variable(-1000.0)], &[])
        .unwrap();
    assert_eq!((d.re, d.eps), (0.0, 0.0));
}

#[test]
fn domain_errors_name_the_op_and_value() {
    let mut g = Graph::new();
    let (x, y) = (g.var(0), g.var(1));
    let cases: Vec<(ExprId, [f64; 2], &str)> = vec![
        (
            g.sqrt(x),
            [-1.0, 0.0],
            "square root of a negative number: `sqrt` applied to -1 (node %2)",
        ),
        (
            g.log(x),
            [0.0, 0.0],
            "logarithm of a non-positive number: `log` applied to 0 (node %3)",
        ),
        (
            g.div(x, y),
            [1.0, 0.0],
            "division by zero: `div` applied to (1, 0) (node %4)",
        ),
        (
            g.pow(x, y),
            [-2.0, 0.5],
            "negative base raised to a non-integer power: `pow` applied to (-2, 0.5) (node %5)",
        ),
        (
            g.pow(x, y),
            [0.0, -1.0],
            "zero raised to a negative power: `pow` applied to (0, -1) (node %5)",
        ),
        (
            g.powi(x, -2),
            [0.0, 0.0],
            "zero raised to a negative power: `powi(-2)` applied to 0 (node %6)",
        ),
    ];
    for (f, pt, msg) in cases {
        let err = g.eval(f, &pt, &[]).unwrap_err();
        assert_eq!(err.to_string(), msg);
        let t = Tape::compile(&g, &[f]);
        let mut out = [0.0];
        let terr = t
            .eval(&mut Workspace::new(), &pt, &[], &mut out)
            .unwrap_err();
        assert_eq!(terr, err);
    }
    let e = g.sqrt(x);
    assert!(matches!(
        g.eval(e, &[-1.0], &[]),
        Err(EvalError::Domain {
            op: Op::Sqrt,
            kind: DomainKind::SqrtOfNegative,
            ..
        })
    ));
    // pow with a negative base and an integer exponent is fine.
    let p = g.pow(x, y);
    assert_eq!(g.eval(p, &[-2.0, 3.0], &[]).unwrap(), -8.0);
    // sqrt(-0) is -0, not an error.
    assert_eq!(g.eval(e, &[-0.0], &[]).unwrap(), 0.0);
}

#[test]
fn non_finite_results_are_errors() {
    let mut g = Graph::new();
    let x = g.var(0);
    let e = g.exp(x);
    let one = g.constant(1.0);
    let f = g.add(e, one);
    let err = g.eval(f, &[1000.0], &[]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "non-finite value inf from `exp` applied to 1000 (node %1)"
    );
    let t = Tape::compile(&g, &[f]);
    let mut ws = Workspace::new();
    let mut out = [0.0];
    assert_eq!(t.eval(&mut ws, &[1000.0], &[], &mut out).unwrap_err(), err);
    // The same workspace still works afterwards.
    t.eval(&mut ws, &[0.0], &[], &mut out).unwrap();
    assert_eq!(out[0], 2.0);
    let nan_in = g.eval(f, &[f64::NAN], &[]).unwrap_err();
    assert_eq!(nan_in.to_string(), "input vars[0] is not finite: NaN");
    let tape_err = t.eval(&mut ws, &[f64::NAN], &[], &mut out).unwrap_err();
    assert_eq!(tape_err.to_string(), nan_in.to_string());
    // inf - inf
    let d = g.sub(e, e);
    let err = g.eval(d, &[1000.0], &[]).unwrap_err();
    assert!(
        matches!(
            err,
            EvalError::NonFinite {
                op: Some(Op::Exp),
                ..
            }
        ),
        "{err}"
    );
    // min swallows a non-finite operand: the output is finite, no error.
    let big = g.constant(5.0);
    let m = g.min(e, big);
    assert_eq!(g.eval(m, &[1000.0], &[]).unwrap(), 5.0);
}

#[test]
fn input_and_output_length_errors() {
    let mut g = Graph::new();
    let x = g.var(3);
    let p = g.param(1);
    let f = g.mul(x, p);
    assert_eq!(
        g.eval(f, &[0.0; 2], &[0.0; 2]).unwrap_err().to_string(),
        "input vars[3] is used but only 2 values were given"
    );
    let t = Tape::compile(&g, &[f]);
    assert_eq!((t.vars_len(), t.params_len()), (4, 2));
    let mut ws = Workspace::new();
    let mut out = [0.0];
    assert_eq!(
        t.eval(&mut ws, &[0.0; 4], &[0.0; 1], &mut out).unwrap_err(),
        EvalError::MissingInput {
            leaf: Leaf::Param(1),
            len: 1
        }
    );
    assert_eq!(
        t.eval(&mut ws, &[0.0; 4], &[0.0; 2], &mut [0.0; 2])
            .unwrap_err()
            .to_string(),
        "output buffer has length 2, but the tape has 1 outputs"
    );
}

#[test]
fn hash_consing_and_constant_canonicalisation() {
    let mut g = Graph::new();
    let x = g.var(0);
    let y = g.var(1);
    assert_eq!(g.var(0), x);
    assert_eq!(g.constant(-0.0), g.constant(0.0));
    assert_eq!(g.constant(f64::NAN), g.constant(-f64::NAN));
    let a = g.add(x, y);
    assert_eq!(g.add(y, x), a, "commutative operands are ordered");
    let s = g.sin(a);
    let n = g.len();
    assert_eq!(g.insert(*g.node(s)).unwrap(), s);
    assert_eq!(g.lookup(&Node::Unary(Op::Sin, a)), Some(s));
    assert_eq!(g.len(), n);
    let mut raw = Graph::new_unsimplified();
    let (x, y) = (raw.var(0), raw.var(1));
    assert_ne!(raw.add(x, y), raw.add(y, x));
    assert_eq!(raw.add(x, y), raw.add(x, y));
}

#[test]
fn insert_checks_arity_and_handles() {
    let mut g = Graph::new();
    let x = g.var(0);
    assert_eq!(
        g.insert(Node::Unary(Op::Add, x)).unwrap_err(),
        GraphError::Arity {
            op: Op::Add,
            expected: 2,
            got: 1
        }
    );
    assert_eq!(
        g.insert(Node::Unary(Op::Sin, ExprId(7)))
            .unwrap_err()
            .to_string(),
        "handle %7 is not a node of this graph"
    );
    assert_eq!(
        g.apply(Op::Sin, &[x, x]).unwrap_err().to_string(),
        "`sin` takes 1 operand(s), got 2"
    );
    assert_eq!(Op::function_by_name("ln"), Some(Op::Log));
    assert_eq!(Op::function_by_name("frobnicate"), None);
}

#[test]
fn simplification_rules() {
    let mut g = Graph::new();
    let x = g.var(0);
    let zero = g.constant(0.0);
    let one = g.constant(1.0);
    let m1 = g.constant(-1.0);
    assert_eq!(g.add(x, zero), x);
    assert_eq!(g.add(zero, x), x);
    assert_eq!(g.sub(x, zero), x);
    assert_eq!(g.mul(one, x), x);
    assert_eq!(g.div(x, one), x);
    let nx = g.neg(x);
    assert_eq!(g.mul(x, m1), nx);
    assert_eq!(g.sub(zero, x), nx);
    assert_eq!(g.neg(nx), x);
    assert_eq!(g.min(x, x), x);
    // x * 0 is kept: it is NaN for x = inf.
    let x0 = g.mul(x, zero);
    assert!(matches!(g.node(x0), Node::Binary(Op::Mul, ..)));
    let e = g.exp(x);
    let z = g.mul(e, zero);
    assert!(g.eval(z, &[1000.0], &[]).is_err());
    // folding
    let two = g.constant(2.0);
    let three = g.constant(3.0);
    let six = g.constant(6.0);
    assert_eq!(g.mul(two, three), six);
    let s = g.sqrt(m1);
    assert!(
        matches!(g.node(s), Node::Unary(Op::Sqrt, _)),
        "sqrt(-1) is not folded"
    );
    let big = g.constant(1000.0);
    let ov = g.exp(big);
    assert!(
        matches!(g.node(ov), Node::Unary(Op::Exp, _)),
        "overflow is not folded"
    );
    // pow with an integer constant becomes powi; pow(x, 1) is x.
    let p = g.pow(x, two);
    assert_eq!(*g.node(p), Node::Unary(Op::Powi(2), x));
    assert_eq!(g.pow(x, one), x);
    let half = g.constant(0.5);
    let ph = g.pow(x, half);
    assert!(matches!(g.node(ph), Node::Binary(Op::Pow, ..)));
    // pow -> powi keeps values to within rounding, also for negative bases
    let mut raw = Graph::new_unsimplified();
    let (rx, r2) = (raw.var(0), raw.constant(3.0));
    let rp = raw.pow(rx, r2);
    let three_p = g.pow(x, three);
    for v in [-1.7, 0.3, 2.9] {
        let a = g.eval(three_p, &[v], &[]).unwrap();
        let b = raw.eval(rp, &[v], &[]).unwrap();
        assert!(close(a, b, 1e-15), "{a} vs {b}");
    }
    // negations move outwards and cancel
    let y = g.var(1);
    let ny = g.neg(y);
    let prod = g.mul(nx, ny);
    assert_eq!(prod, g.mul(x, y));
    let sum = g.add(x, ny);
    assert_eq!(sum, g.sub(x, y));
}

#[test]
fn printing_uses_minimal_parentheses() {
    let mut g = Graph::new();
    let (x0, x1, x2) = (g.var(0), g.var(1), g.var(2));
    let p0 = g.param(0);
    let s = |g: &Graph, e| g.display(e).to_string();
    let a = g.add(x0, x1);
    let e = g.mul(a, x2);
    assert_eq!(
        s(&g, e),
        "x2*(x0 + x1)",
        "operands of * are ordered by handle"
    );
    let e = g.div(a, x2);
    assert_eq!(s(&g, e), "(x0 + x1)/x2");
    let d = g.sub(x1, x2);
    let e = g.sub(x0, d);
    assert_eq!(s(&g, e), "x0 - (x1 - x2)");
    let d = g.sub(x0, x1);
    let e = g.sub(d, x2);
    assert_eq!(s(&g, e), "x0 - x1 - x2");
    let sq = g.powi(x0, 2);
    let e = g.neg(sq);
    assert_eq!(s(&g, e), "-x0^2");
    let nx = g.neg(x0);
    let e = g.powi(nx, 2);
    assert_eq!(s(&g, e), "(-x0)^2");
    let e = g.powi(x0, -2);
    assert_eq!(s(&g, e), "x0^(-2)");
    let inner = g.pow(x1, x2);
    let e = g.pow(x0, inner);
    assert_eq!(s(&g, e), "x0^x1^x2");
    let inner = g.pow(x0, x1);
    let e = g.pow(inner, x2);
    assert_eq!(s(&g, e), "(x0^x1)^x2");
    let m = g.mul(x1, x2);
    let e = g.div(x0, m);
    assert_eq!(s(&g, e), "x0/(x1*x2)");
    let m = g.mul(x0, x1);
    let e = g.div(m, x2);
    assert_eq!(s(&g, e), "x0*x1/x2");
    let e = g.atan2(x1, p0);
    assert_eq!(s(&g, e), "atan2(x1, p0)");
    let c = g.constant(-2.5);
    let e = g.mul(c, x0);
    assert_eq!(s(&g, e), "-2.5*x0");
    let c = g.constant(0.1);
    let big = g.constant(1e20);
    let cb = g.mul(big, x1);
    let e = g.add(c, cb);
    assert_eq!(s(&g, e), "1e20*x1 + 0.1");
    let sm = g.smooth_abs(x0, 1e-3);
    assert_eq!(s(&g, sm), "sqrt(x0^2 + 1e-6)");
    let sig = g.sigmoid(a);
    assert_eq!(s(&g, sig), "sigmoid(x0 + x1)");
    struct N;
    impl Names for N {
        fn var(&self, slot: u32) -> String {
            ["px", "py", "v"][slot as usize].to_string()
        }
        fn param(&self, slot: u32) -> String {
            format!("c[{slot}].x")
        }
    }
    let d = g.sub(x0, p0);
    let n = g.norm2(&[d, x1]);
    assert_eq!(
        g.display(n).with_names(&N).to_string(),
        "sqrt((px - c[0].x)^2 + py^2)"
    );
    let Node::Unary(Op::Sqrt, inner) = *g.node(n) else {
        panic!("norm2 is a sqrt")
    };
    assert_eq!(g.display_node(n), format!("sqrt({inner})"));
}

#[test]
fn printing_is_budgeted_and_iterative() {
    let mut g = Graph::new();
    let x = g.var(0);
    let mut e = x;
    for _ in 0..100_000 {
        let s = g.sin(e);
        e = g.add(s, x);
    }
    let text = g.display(e).with_budget(50).to_string();
    assert_eq!(text.chars().count(), 51);
    assert!(text.starts_with("x0 + sin(x0 + sin(") && text.ends_with('…'));
}

#[test]
fn deep_graphs_evaluate_and_differentiate_without_recursion() {
    let mut g = Graph::new();
    let x = g.var(0);
    let c = g.constant(0.5);
    let mut e = x;
    for _ in 0..100_000 {
        let s = g.sin(e);
        e = g.mul(s, c);
    }
    let v = g.eval(e, &[1.0], &[]).unwrap();
    assert!(v > 0.0 && v < 1e-300 || v == 0.0);
    let d = g.diff(e, 0);
    let t = Tape::compile(&g, &[e, d]);
    let mut out = [0.0; 2];
    t.eval(&mut Workspace::new(), &[1.0], &[], &mut out)
        .unwrap();
    assert_eq!(out[0], v);
    assert!(out[1] >= 0.0 && out[1] < 1e-300);
    // The forward tape reuses registers; the derivative needs the whole
    // forward trajectory (reverse accumulation), so that tape cannot.
    let fwd = Tape::compile(&g, &[e]);
    assert!(
        fwd.num_registers() < 10,
        "registers are reused: {}",
        fwd.num_registers()
    );
    assert!(t.num_registers() > 100_000);
}

#[test]
fn jacobian_pattern_is_exact() {
    let mut g = Graph::new();
    let (x0, x1, x2, p0) = (g.var(0), g.var(1), g.var(2), g.param(0));
    let m = g.mul(x0, x1);
    let s = g.sin(x2);
    let f0 = g.add(m, s);
    let a = g.mul(p0, x1);
    let sg = g.sign(x0);
    let f1 = g.add(a, sg);
    let f2 = g.exp(p0);
    let (pat, vals) = g.jacobian(&[f0, f1, f2], &[0, 1, 2]);
    let entries: Vec<(usize, usize)> = pat.iter().collect();
    assert_eq!(entries, vec![(0, 0), (0, 1), (0, 2), (1, 1)]);
    assert_eq!(
        (pat.nrows(), pat.ncols(), pat.row_ptr()),
        (3, 3, vec![0, 3, 4, 4])
    );
    assert_eq!(pat.position(1, 1), Some(3));
    assert_eq!(pat.position(1, 0), None);
    let t = Tape::compile(&g, &vals);
    let mut out = [0.0; 4];
    t.eval(&mut Workspace::new(), &[2.0, 3.0, 0.5], &[7.0], &mut out)
        .unwrap();
    assert_eq!(out, [3.0, 2.0, 0.5f64.cos(), 7.0]);
    // columns follow the order of `wrt`; vars not in `wrt` are constants
    let (pat, vals) = g.jacobian(&[f0], &[2, 0]);
    assert_eq!(pat.iter().collect::<Vec<_>>(), vec![(0, 0), (0, 1)]);
    assert_eq!(vals[1], x1);
    assert_eq!(g.var_deps(f0), vec![0, 1, 2]);
    assert_eq!(g.var_deps(f2), Vec::<u32>::new());
    assert_eq!(g.param_deps(f1), vec![0]);
}

#[test]
fn hessian_of_lagrangian_pattern_and_values() {
    let mut g = Graph::new();
    let (x0, x1, x2) = (g.var(0), g.var(1), g.var(2));
    let (l0, l1) = (g.param(0), g.param(1));
    let f0 = g.mul(x0, x1);
    let sq = g.powi(x2, 2);
    let f1 = g.add(sq, x0);
    let (pat, vals) = g
        .hessian_lagrangian(&[f0, f1], &[l0, l1], &[0, 1, 2])
        .unwrap();
    assert_eq!(pat.iter().collect::<Vec<_>>(), vec![(1, 0), (2, 2)]);
    assert!(pat.iter().all(|(r, c)| r >= c));
    let t = Tape::compile(&g, &vals);
    let mut out = [0.0; 2];
    t.eval(
        &mut Workspace::new(),
        &[1.0, 2.0, 3.0],
        &[5.0, -0.5],
        &mut out,
    )
    .unwrap();
    assert_eq!(out, [5.0, -1.0]);
    // a zero multiplier constant drops its output; a multiplier that
    // depends on a differentiated variable is refused
    let z = g.constant(0.0);
    let (pat, _) = g
        .hessian_lagrangian(&[f0, f1], &[z, l1], &[0, 1, 2])
        .unwrap();
    assert_eq!(pat.iter().collect::<Vec<_>>(), vec![(2, 2)]);
    assert_eq!(
        g.hessian_lagrangian(&[f0], &[x2], &[0, 1, 2])
            .unwrap_err()
            .to_string(),
        "multiplier 0 depends on vars[2], which is differentiated"
    );
    assert_eq!(
        g.hessian_lagrangian(&[f0, f1], &[l0], &[0]).unwrap_err(),
        GraphError::MultiplierCount {
            outputs: 2,
            multipliers: 1
        }
    );
    // Var-slot multipliers outside `wrt` are fine.
    let lv = g.var(9);
    let (pat, vals) = g.hessian_lagrangian(&[f0], &[lv], &[0, 1]).unwrap();
    assert_eq!(pat.iter().collect::<Vec<_>>(), vec![(1, 0)]);
    assert_eq!(vals, vec![lv]);
}

#[test]
fn tape_prunes_dead_nodes_and_reuses_workspaces() {
    let mut g = Graph::new();
    let (x, y) = (g.var(0), g.var(1));
    let dead = g.exp(y);
    let _dead2 = g.sin(dead);
    let s = g.sin(x);
    let c = g.cos(x);
    let f = g.mul(s, c);
    let t = Tape::compile(&g, &[f, x]);
    assert_eq!(t.len(), 3);
    assert_eq!(t.vars_len(), 1);
    assert_eq!(
        t.to_string(),
        "r0 = vars[0]\nr1 = sin(r0)  ; %4\nr2 = cos(r0)  ; %5\nr2 = mul(r1, r2)  ; %6\nout = [r2, r0]"
    );
    let mut ws = Workspace::new();
    let mut out = [0.0; 2];
    t.eval(&mut ws, &[0.3], &[], &mut out).unwrap();
    assert_eq!(out, [0.3f64.sin() * 0.3f64.cos(), 0.3]);
    // A workspace used with another tape re-initialises itself.
    let two = g.constant(2.0);
    let h = g.mul(two, y);
    let t2 = Tape::compile(&g, &[h]);
    let mut o2 = [0.0];
    t2.eval(&mut ws, &[0.0, 4.0], &[], &mut o2).unwrap();
    assert_eq!(o2, [8.0]);
    t.eval(&mut ws, &[0.3], &[], &mut out).unwrap();
    assert_eq!(out[1], 0.3);
}

#[test]
fn helpers_source_is_the_compiled_helpers() {
    assert!(HELPERS_SOURCE.contains("pub fn tgx_sigmoid(x: f64) -> f64"));
    for op in ALL_OPS {
        if let tgx_sym::RustForm::Helper(name) = op.rust_form() {
            assert!(
                HELPERS_SOURCE.contains(&format!("pub fn {name}(")),
                "{name}"
            );
        }
    }
    assert_eq!(tgx_sym::helpers::tgx_sign(-0.0), 0.0);
    assert!(tgx_sym::helpers::tgx_min(f64::NAN, 1.0).is_nan());
    assert!(tgx_sym::helpers::tgx_max(1.0, f64::NAN).is_nan());
}

#[test]
fn smoothness_metadata() {
    let rough: Vec<Op> = ALL_OPS.into_iter().filter(|o| !o.is_smooth()).collect();
    assert_eq!(rough, vec![Op::Min, Op::Max, Op::Abs, Op::Sign]);
    assert_eq!(Op::Abs.smooth_substitute(), Some("sqrt(x^2 + eps^2)"));
    assert!(ALL_OPS
        .iter()
        .all(|o| o.is_smooth() == o.smooth_substitute().is_none()));
    let mut h = Graph::new();
    let (x, y) = (h.var(0), h.var(1));
    let ab = h.abs(x);
    let s = h.sin(ab);
    let m = h.max(s, y);
    let f = h.add(m, x);
    assert_eq!(h.non_smooth_ops(&[f]), vec![(ab, Op::Abs), (m, Op::Max)]);
    assert!(h.non_smooth_ops(&[x, y]).is_empty());
    // the smooth substitutes approach the originals
    let mut g = Graph::new();
    let (a, b) = (g.var(0), g.var(1));
    let sm = g.smooth_min(a, b, 1e-3);
    let sx = g.smooth_max(a, b, 1e-3);
    let ss = g.smooth_sign(a, 1e-3);
    let sa = g.smooth_abs(a, 1e-3);
    for (p, q) in [(0.3, 0.9), (2.0, -1.0)] {
        let v = [p, q];
        assert!((g.eval(sm, &v, &[]).unwrap() - p.min(q)).abs() < 1e-9);
        assert!((g.eval(sx, &v, &[]).unwrap() - p.max(q)).abs() < 1e-9);
        assert!((g.eval(ss, &v, &[]).unwrap() - p.signum()).abs() < 1e-9);
        assert!((g.eval(sa, &v, &[]).unwrap() - p.abs()).abs() < 1e-5);
    }
}

#[test]
fn substitute_binds_leaves_and_folds() {
    let mut g = Graph::new();
    let (x, p) = (g.var(0), g.param(0));
    let d = g.sub(x, p);
    let f = g.powi(d, 2);
    // bind the Param to 3, rename vars[0] to vars[5]
    let out = g.substitute(&[f], |g, n| match *n {
        Node::Param(0) => Some(g.constant(3.0)),
        Node::Var(0) => Some(g.var(5)),
        _ => None,
    });
    assert_eq!(g.display(out[0]).to_string(), "(x5 - 3)^2");
    assert_eq!(
        g.eval(out[0], &[0.0, 0.0, 0.0, 0.0, 0.0, 5.0], &[])
            .unwrap(),
        4.0
    );
    // binding everything to constants folds to a constant
    let c = g.substitute(&[f], |g, n| match *n {
        Node::Param(_) => Some(g.constant(1.0)),
        Node::Var(_) => Some(g.constant(4.0)),
        _ => None,
    });
    assert_eq!(g.as_const(c[0]), Some(9.0));
    // nothing replaced: the same handles
    assert_eq!(g.substitute(&[f, d], |_, _| None), vec![f, d]);
    // copy into a fresh graph
    let mut h = Graph::new();
    let copied = h.copy_from(&g, &[f]);
    assert_eq!(h.display(copied[0]).to_string(), "(x0 - p0)^2");
    assert_eq!(h.len(), 4);
}

#[test]
fn domain_checks_metadata_mirrors_eval_checked() {
    // every op with a domain error kind lists it, and ops without checks
    // never fail
    let samples = [-2.0, -0.5, 0.0, 0.5, 3.0];
    for op in ALL_OPS.into_iter().chain([Op::Powi(-2)]) {
        let kinds: Vec<DomainKind> = op.domain_checks().iter().map(|c| c.1).collect();
        for a in samples {
            for b in samples {
                if let Err(k) = op.eval_checked(a, b) {
                    assert!(kinds.contains(&k), "{op}: {k:?} not listed");
                }
            }
        }
    }
    assert_eq!(
        Op::Div.domain_checks(),
        &[("b == 0.0", DomainKind::DivisionByZero)]
    );
    assert!(Op::Powi(2).domain_checks().is_empty());
    assert_eq!(Op::Powi(-1).domain_checks().len(), 1);
}

#[test]
fn missing_inputs_agree_between_evaluators() {
    let mut g = Graph::new();
    let (p3, x2, x1) = (g.param(3), g.var(2), g.var(1));
    let a = g.mul(p3, x2);
    let f = g.add(a, x1);
    let t = Tape::compile(&g, &[f]);
    let mut out = [0.0];
    for (nv, np) in [(0, 0), (2, 0), (3, 1), (1, 4)] {
        let (v, p) = (vec![1.0; nv], vec![1.0; np]);
        let r = g.eval(f, &v, &p).unwrap_err();
        let te = t.eval(&mut Workspace::new(), &v, &p, &mut out).unwrap_err();
        assert_eq!(r, te, "vars {nv} params {np}");
    }
    assert_eq!(
        g.eval(f, &[1.0], &[]).unwrap_err(),
        EvalError::MissingInput {
            leaf: Leaf::Var(1),
            len: 1
        }
    );
}

#[test]
fn batch_evaluation_values_and_errors() {
    use tgx_sym::{Batch, BatchWorkspace};
    let mut g = Graph::new();
    let (x, y, c) = (g.var(0), g.var(1), g.param(0));
    let d = g.sub(x, c);
    let s = g.sqrt(d);
    let f = g.mul(s, y);
    let t = Tape::compile(&g, &[f, s]);
    // 12 points, shared param c = 1; x = 1 + k, y = k
    let vars: Vec<f64> = (0..12).flat_map(|k| [1.0 + k as f64, k as f64]).collect();
    let mut out = vec![0.0; 24];
    let b = Batch {
        count: 12,
        vars_stride: 2,
        params_stride: 0,
    };
    let mut ws = BatchWorkspace::new();
    t.eval_batch(&mut ws, b, &vars, &[1.0], &mut out).unwrap();
    for k in 0..12 {
        let kf = k as f64;
        assert_eq!(out[2 * k], kf.sqrt() * kf);
        assert_eq!(out[2 * k + 1], kf.sqrt());
    }
    // point 9 out of the domain: x = 0.5 < c
    let mut bad = vars.clone();
    bad[18] = 0.5;
    let err = t
        .eval_batch(&mut ws, b, &bad, &[1.0], &mut out)
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "at point 9: square root of a negative number: `sqrt` applied to -0.5 (node %4)"
    );
    assert_eq!(
        out[16],
        8f64.sqrt() * 8.0,
        "points before the failure are written"
    );
    // a non-finite input at point 3
    let mut nan = vars.clone();
    nan[7] = f64::INFINITY;
    let err = t
        .eval_batch(&mut ws, b, &nan, &[1.0], &mut out)
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "at point 3: input vars[1] is not finite: inf"
    );
    // too short: point 10 lacks vars[1]
    let err = t
        .eval_batch(&mut ws, b, &vars[..21], &[1.0], &mut out)
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "at point 10: input vars[1] is used but only 1 values were given"
    );
    let err = t
        .eval_batch(&mut ws, b, &vars, &[1.0], &mut out[..3])
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "at point 0: output buffer has length 3, but the tape has 24 outputs"
    );
    // empty batch
    let e = Batch {
        count: 0,
        vars_stride: 2,
        params_stride: 0,
    };
    t.eval_batch(&mut ws, e, &[], &[], &mut []).unwrap();
}

/// The derivatives of a small car model print as a person would write them.
#[test]
fn car_model_derivatives_print_cleanly() {
    let mut g = Graph::new();
    // x, y, θ, v, u
    let (th, v, u) = (g.var(2), g.var(3), g.var(4));
    let c = g.cos(th);
    let s = g.sin(th);
    let dx = g.mul(v, c);
    let dy = g.mul(v, s);
    let k = g.constant(0.1);
    let v2 = g.powi(v, 2);
    let drag = g.mul(k, v2);
    let dv = g.sub(u, drag);
    let f = [dx, dy, u, dv];
    let (pat, jac) = g.jacobian(&f, &[0, 1, 2, 3, 4]);
    let shown: Vec<String> = pat
        .iter()
        .zip(&jac)
        .map(|((r, c), &e)| format!("J[{r},{c}] = {}", g.display(e)))
        .collect();
    assert_eq!(
        shown,
        [
            "J[0,2] = -(x3*sin(x2))",
            "J[0,3] = cos(x2)",
            "J[1,2] = x3*cos(x2)",
            "J[1,3] = sin(x2)",
            "J[2,4] = 1",
            "J[3,3] = -0.1*(2*x3)",
            "J[3,4] = 1",
        ]
    );
    let lam: Vec<ExprId> = (0..4).map(|i| g.param(i)).collect();
    let (hp, hess) = g.hessian_lagrangian(&f, &lam, &[0, 1, 2, 3, 4]).unwrap();
    let shown: Vec<String> = hp
        .iter()
        .zip(&hess)
        .map(|((r, c), &e)| format!("H[{r},{c}] = {}", g.display(e)))
        .collect();
    // L = p0 v cos θ + p1 v sin θ + p2 u + p3 (u - 0.1 v²)
    assert_eq!(
        shown,
        [
            "H[2,2] = -(cos(x2)*(x3*p0)) - sin(x2)*(x3*p1)",
            "H[3,2] = cos(x2)*p1 - sin(x2)*p0",
            "H[3,3] = -(2*(0.1*p3))",
        ]
    );
}

#[test]
fn degenerate_inputs_do_not_panic() {
    let mut g = Graph::new();
    let x = g.var(0);
    let c = g.constant(2.5);
    let (pat, vals) = g.jacobian(&[x, c], &[0, 7]);
    assert_eq!(pat.iter().collect::<Vec<_>>(), vec![(0, 0)]);
    assert_eq!(vals, vec![g.constant(1.0)]);
    let (pat, vals) = g.jacobian(&[], &[0]);
    assert_eq!((pat.nnz(), pat.nrows(), vals.len()), (0, 0, 0));
    let (pat, _) = g.hessian_lagrangian(&[], &[], &[0, 1]).unwrap();
    assert_eq!((pat.nnz(), pat.nrows()), (0, 2));
    let (pat, _) = g.hessian_lagrangian(&[x], &[c], &[]).unwrap();
    assert_eq!(pat.nnz(), 0);
    assert!(g.gradient(x, &[]).is_empty());
    let t = Tape::compile(&g, &[]);
    assert!(t.is_empty());
    t.eval(&mut Workspace::<f64>::new(), &[], &[], &mut [])
        .unwrap();
    let t = Tape::compile(&g, &[c, c, x]);
    let mut out = [0.0; 3];
    t.eval(&mut Workspace::new(), &[4.0], &[], &mut out)
        .unwrap();
    assert_eq!(out, [2.5, 2.5, 4.0]);
    let inf = g.constant(f64::INFINITY);
    let t = Tape::compile(&g, &[inf]);
    let mut o = [0.0];
    assert_eq!(
        t.eval(&mut Workspace::new(), &[], &[], &mut o)
            .unwrap_err()
            .to_string(),
        "non-finite constant inf (node %3)"
    );
    assert_eq!(
        g.eval(inf, &[], &[]).unwrap_err().to_string(),
        "non-finite constant inf (node %3)"
    );
}
