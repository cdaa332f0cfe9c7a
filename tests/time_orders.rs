//! Time-dependent tours (paper §4.4, issue 21): with cities that move or
//! open only in a time window, the order `tgxc solve` picks by default must
//! be as good as the best of all orders, each solved and verified (small
//! instances, every order enumerated).

use tgx_runtime::pipeline::{self, Options};

/// A holonomic point (`|w| <= 2`) dwelling 0.5 s in each disk city
/// `disk(c0 + v t, r) during [ta, tb]`, from the depot; `closed` returns to
/// it.
fn model(closed: bool) -> String {
    let back = if closed { "  l(tf) = depot;\n" } else { "" };
    format!(
        "problem timed\n\
         data c0[N][2], v[N][2], r[N], ta[N], tb[N], depot[2]\n\
         time t in [0, tf], tf free in [0, 200]\n\
         state p[2]\n\
         control w[2]\n\
         label l[2] = p\n\
         dynamics {{ p' = w }}\n\
         path {{ w[1]^2 + w[2]^2 <= 4 }}\n\
         city C[i in 1..N] = disk(c0[i] + v[i] * t, r[i]) during [ta[i], tb[i]]\n\
         subject to {{\n  T[C[i]] >= 0.5 for i in 1..N;\n  l(t0) = depot;\n{back}}}\n\
         minimize tf - t0\n"
    )
}

fn job(closed: bool, data: &str) -> pipeline::Job {
    let text = model(closed);
    let out =
        tgx_lang::driver::check_bytes("timed.tgx", text.as_bytes(), Some(("timed.json", data)));
    assert!(!out.has_errors(), "{}", out.render());
    let (m, inst) = (out.model.as_ref().unwrap(), out.instance.as_ref().unwrap());
    tgx_codegen::tape::job(m, inst).expect("job")
}

fn permutations(n: usize) -> Vec<Vec<usize>> {
    if n == 0 {
        return vec![Vec::new()];
    }
    let mut out = Vec::new();
    for p in permutations(n - 1) {
        for k in 0..=p.len() {
            let mut q = p.clone();
            q.insert(k, n - 1);
            out.push(q);
        }
    }
    out
}

/// The default answer against the best verified answer over all orders.
fn default_is_best(name: &str, closed: bool, data: &str, n: usize) {
    let job = job(closed, data);
    let def = pipeline::solve(&job, &Options::default()).expect("default solve");
    assert!(def.outcome.report.verified, "{name}: default not verified");
    let mut best = (f64::INFINITY, Vec::new());
    for p in permutations(n) {
        let order: Vec<(usize, usize)> = p.iter().map(|&m| (0, m)).collect();
        // Orders that break a window end unverified; a short limit keeps
        // them from running long.
        let opts = Options {
            order: Some(order.clone()),
            time_limit: Some(std::time::Duration::from_secs(1)),
            ..Options::default()
        };
        let t = std::time::Instant::now();
        let res = pipeline::solve(&job, &opts);
        eprintln!(
            "  order {p:?}: {:?} in {:.2} s",
            res.as_ref()
                .map(|r| (r.outcome.report.verified, r.outcome.solution.objective)),
            t.elapsed().as_secs_f64()
        );
        if let Ok(r) = res {
            let j = r.outcome.solution.objective;
            if r.outcome.report.verified && j < best.0 {
                best = (j, order);
            }
        }
    }
    let j = def.outcome.solution.objective;
    eprintln!(
        "{name}: default {j:.6} (order {:?}), best of {} orders {:.6} ({:?})",
        def.order,
        permutations(n).len(),
        best.0,
        best.1
    );
    assert!(
        j <= best.0 * (1.0 + 1e-4) + 1e-6,
        "{name}: default {j} worse than the best order's {}",
        best.0
    );
}

#[test]
fn windows_on_a_line() {
    // The far city on the right closes early: go there first, although
    // the left one is nearer.
    default_is_best(
        "windows on a line",
        true,
        r#"{"N": 3, "c0": [[-4, 0], [12, 0], [4, 0]], "v": [[0, 0], [0, 0], [0, 0]],
            "r": [0.5, 0.5, 0.5], "ta": [0, 0, 0], "tb": [200, 7, 200], "depot": [0, 0]}"#,
        3,
    );
}

#[test]
fn moving_cities_with_windows_open_end() {
    default_is_best(
        "moving, windows, open end",
        false,
        r#"{"N": 4, "c0": [[6, 0], [-5, 3], [0, 8], [3, -6]],
            "v": [[0.2, 0.1], [0.3, 0], [0, -0.3], [-0.2, 0.2]],
            "r": [0.6, 0.6, 0.6, 0.6], "ta": [8, 0, 0, 0], "tb": [200, 200, 9, 200], "depot": [0, 0]}"#,
        4,
    );
}
