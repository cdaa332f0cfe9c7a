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

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Twenty disks, half of them open only in a window built around a
/// reference schedule (the nearest-neighbour order flown at 0.6 of the
/// speed limit), as Solomon's VRPTW generator does: the instance has a
/// feasible order, and the default answer must verify and beat that
/// schedule's final time. Dwells that start at a window's opening came
/// out of the interior point 2e-6 s short and the repair, which only knew
/// spatial margins, never closed them (runtime/src/strategy/sequenced/mod.rs,
/// `Margins::endpoint`).
#[test]
fn twenty_cities_with_windows_around_a_feasible_schedule() {
    let n = 20;
    let mut state: u64 = 2026;
    let mut rnd = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let side = 6.0 * (n as f64).sqrt();
    let (mut c0, mut r): (Vec<[f64; 2]>, Vec<f64>) = (Vec::new(), Vec::new());
    while c0.len() < n {
        let c = [rnd() * side, rnd() * side];
        let rad = 0.4 + 0.4 * rnd();
        if c0.iter().zip(&r).all(|(&d, &e)| dist(d, c) > rad + e + 1.0) {
            c0.push(c);
            r.push(rad);
        }
    }
    let depot = [side / 2.0, side / 2.0];
    let speed = 0.6 * 2.0;
    let (mut p, mut t) = (depot, 0.0);
    let mut left: Vec<usize> = (0..n).collect();
    let mut arrive = vec![0.0; n];
    while !left.is_empty() {
        let k = (0..left.len())
            .min_by(|&a, &b| dist(p, c0[left[a]]).total_cmp(&dist(p, c0[left[b]])))
            .unwrap_or(0);
        let i = left.remove(k);
        t += (dist(p, c0[i]) - r[i]).max(0.0) / speed;
        arrive[i] = t;
        t += 0.5;
        p = c0[i];
    }
    let reference = t;
    let (mut ta, mut tb) = (Vec::new(), Vec::new());
    let mut windows = 0;
    for &a in &arrive {
        if rnd() < 0.5 {
            ta.push((a - 2.0 - 6.0 * rnd()).max(0.0));
            tb.push(a + 0.5 + 4.0 + 8.0 * rnd());
            windows += 1;
        } else {
            ta.push(0.0);
            tb.push(200.0);
        }
    }
    assert!(windows >= 5, "only {windows} windows");
    let data = serde_json::json!({
        "c0": c0, "v": vec![[0.0, 0.0]; n], "r": r, "ta": ta, "tb": tb, "depot": depot,
    })
    .to_string();
    let job = job(false, &data);
    let def = pipeline::solve(&job, &Options::default()).expect("default solve");
    let rep = &def.outcome.report;
    let fails: Vec<String> = rep.failures().map(|c| c.name.clone()).collect();
    assert!(rep.verified, "not verified: {fails:?}");
    assert!(
        rep.objective <= reference,
        "tf {} above the reference schedule's {reference}",
        rep.objective
    );
    assert!(
        rep.objective >= 0.5 * n as f64,
        "tf {} below the dwells",
        rep.objective
    );
    eprintln!(
        "20 windowed cities: tf {:.4}, reference schedule {reference:.4}",
        rep.objective
    );
}

/// Two cities at opposite ends of a line whose windows close before the
/// vehicle can dwell in both, in either order: the answer is not verified,
/// says which window cannot be met and why, and costs one interior-point
/// solve (no repairs, no SQP fallback: the schedule's bound proves the
/// order infeasible).
#[test]
fn an_order_that_cannot_meet_a_window_says_so() {
    let data = r#"{"c0": [[10, 0], [-10, 0]], "v": [[0, 0], [0, 0]], "r": [0.5, 0.5],
        "ta": [0, 0], "tb": [6, 6], "depot": [0, 0]}"#;
    let job = job(false, data);
    let r = pipeline::solve(&job, &Options::default()).expect("solve");
    assert!(!r.outcome.report.verified);
    let m = r.message.clone().unwrap_or_default();
    assert!(m.contains("the order cannot meet the window of C["), "{m}");
    assert!(
        m.contains("even flying straight at the speed limit 2.000"),
        "{m}"
    );
    assert_eq!(r.outcome.stages.len(), 1, "{m}");
}
