//! The front end at scale (issue 18): models with tens of thousands of
//! declarations check in time linear in their size. Each case times a model
//! and one a quarter of its size: a quadratic pass makes the ratio ~16,
//! a linear one ~4 (the bound, 10, leaves room for a noisy shared machine),
//! and the large model also has an absolute bound. The results are asserted
//! too (summary counts, the diagnostics).

use std::time::{Duration, Instant};
use tgx_lang::driver::{check_bytes, Outcome};

#[path = "../benches/gen.rs"]
mod gen;

fn timed(src: &str) -> (Outcome, Duration) {
    let t = Instant::now();
    let out = check_bytes("big.tgx", src.as_bytes(), None);
    // rendering is part of what `tgxc check` does
    let _ = out.render();
    (out, t.elapsed())
}

/// Checks `make(n / 4)` and `make(n)`; returns the outcome for `n`.
fn scales(what: &str, make: impl Fn(usize) -> String, n: usize, limit: Duration) -> Outcome {
    let (_, small) = timed(&make(n / 4));
    let (out, big) = timed(&make(n));
    eprintln!("{what}: n = {n}: {big:?}; n / 4: {small:?}");
    assert!(big < limit, "{what}: {big:?} for n = {n} (limit {limit:?})");
    assert!(
        big.as_secs_f64() < 10.0 * small.as_secs_f64() + 0.5,
        "{what}: {big:?} for n = {n} but {small:?} for n / 4: not linear"
    );
    out
}

#[test]
fn twenty_thousand_city_declarations() {
    let n = 20_000;
    let out = scales("cities", gen::many_cities, n, Duration::from_secs(20));
    assert!(!out.has_errors(), "{}", out.render());
    let s = out.summary.expect("summary");
    assert_eq!((s.city_sets, s.cities), (n, Some(n)));
    assert_eq!(s.functionals, n);
    assert_eq!((s.nx, s.nu), (2, 2));
}

#[test]
fn twenty_thousand_states_with_dynamics() {
    let n = 20_000;
    let out = scales("states", gen::many_states, n, Duration::from_secs(20));
    assert!(!out.has_errors(), "{}", out.render());
    let s = out.summary.expect("summary");
    assert_eq!((s.nx, s.nu, s.city_sets), (n, 2, 1));
    // x0' = u, x1' = v, x_k' = x_{k-1}: one nonzero per row
    assert_eq!(s.dyn_jac_nnz, n);
}

#[test]
fn a_hundred_thousand_states_without_dynamics() {
    let n = 100_000;
    let out = scales(
        "states without dynamics",
        gen::many_states_undefined,
        n,
        Duration::from_secs(20),
    );
    // 20 one by one, then one for the rest
    assert_eq!(out.diags.len(), 21, "{}", out.render());
    assert!(out.diags.iter().all(|d| d.code == "E0106"));
    assert_eq!(out.diags[0].message, "state `x2` has no dynamics");
    assert_eq!(
        out.diags[20].message,
        format!(
            "{} more states have no dynamics (`x22` to `x{}`)",
            n - 22,
            n - 1
        )
    );
    let text = out.render();
    assert!(text.ends_with(
        "  = help: give each state an equation `x' = ...` in a `dynamics` block, or declare them as `control`s\n"
    ), "{text}");
}

/// The summary's sparsity counts, computed per kernel on small copies, equal
/// those of `tgx-sym`'s whole-graph `jacobian` / `hessian_lagrangian` (what
/// the summary used before) on every example model and the generated ones.
#[test]
fn summary_sparsity_matches_whole_graph_derivatives() {
    use tgx_lang::ir::{Connexion, ExprId};
    use tgx_sym::Node;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut models: Vec<(String, String)> = Vec::new();
    for e in std::fs::read_dir(root.join("examples")).expect("examples/") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|x| x == "tgx") {
            let text = std::fs::read_to_string(&p).expect("model");
            models.push((p.display().to_string(), text));
        }
    }
    assert!(models.len() >= 10, "{}", models.len());
    models.push(("cities".into(), gen::many_cities(30)));
    models.push(("states".into(), gen::many_states(30)));
    for (name, text) in models {
        let out = check_bytes(&name, text.as_bytes(), None);
        let (Some(m), Some(s)) = (&out.model, &out.summary) else {
            panic!("{name}: {}", out.render());
        };
        let mut g = m.graph.clone();
        let nv = m.layout.nv() as u32;
        let hs: Option<Vec<ExprId>> = match &m.label.connexion {
            Connexion::Explicit(hs) => Some(hs.iter().map(|h| h.expr).collect()),
            _ => None,
        };
        let mut subst = |e: ExprId| match &hs {
            Some(hs) => g.substitute(&[e], |_, n| match n {
                Node::Var(s) if *s >= nv => hs.get((*s - nv) as usize).copied(),
                _ => None,
            })[0],
            None => e,
        };
        let f: Vec<ExprId> = m.dynamics.iter().map(|k| subst(k.expr)).collect();
        let mut c = f.clone();
        c.extend(m.path.iter().map(|p| subst(p.g.expr)));
        c.extend(m.integrals.iter().map(|i| subst(i.integrand.expr)));
        let wrt: Vec<u32> = (0..nv).collect();
        let dyn_nnz = g.jacobian(&f, &wrt).0.nnz();
        let cont_nnz = g.jacobian(&c, &wrt).0.nnz();
        let lam: Vec<ExprId> = (0..c.len())
            .map(|k| g.param(1_000_000 + k as u32))
            .collect();
        let hess = g
            .hessian_lagrangian(&c, &lam, &wrt)
            .map(|(p, _)| p.nnz())
            .unwrap_or(0);
        assert_eq!(
            (s.dyn_jac_nnz, s.cont_jac_nnz, s.hess_nnz),
            (dyn_nnz, cont_nnz, hess),
            "{name}"
        );
    }
}

/// `let b_k = b_{k-1} + b_{k-1}` for `k = 1..depth`, used once in the
/// dynamics: the value is a DAG of `depth` nodes, and each definition was
/// lowered once per path to it (2^depth times: 26 levels 7.7 s, 59 never
/// finished). Linear now (`KB::lets`).
fn let_chain(depth: usize) -> String {
    let mut s = String::from(
        "problem letexp\ntime t in [0, tf], tf free in [0.1, 10]\nstate x, v\ncontrol u in [-1, 1]\nlet b0 = u\n",
    );
    for k in 1..=depth {
        s.push_str(&format!("let b{k} = b{} + b{}\n", k - 1, k - 1));
    }
    s.push_str(&format!(
        "dynamics {{ x' = v; v' = b{depth} / {} }}\nsubject to {{ x(t0) = 0; v(t0) = 0; x(tf) = 1; v(tf) = 0 }}\nminimize tf\n",
        2f64.powi(depth as i32)
    ));
    s
}

#[test]
fn a_chain_of_doubling_definitions_checks_in_linear_time() {
    let out = scales("let chain", let_chain, 60, Duration::from_secs(5));
    assert!(!out.has_errors(), "{}", out.render());
}
