//! Order moves re-solved in a window of the route
//! (`runtime/src/strategy/window.rs`, docs/SOLVING.md "Order moves in a
//! window"): the §6 problem (`examples/fast_cemtspfn_2.tgx`) on cities
//! along a line, solved in an order with two neighbours swapped; the window
//! re-solve of the swap (one visit of slack either side) must give a
//! verified route, shorter than the swapped one and within 0.1 % of a
//! whole re-solve of the corrected order, and the splice must join the
//! phases without a jump.

use tgx_runtime::strategy::sequenced::{solve_sequenced, SequencedOptions};
use tgx_runtime::strategy::window;

fn job(n: usize) -> tgx_runtime::pipeline::Job {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/fast_cemtspfn_2.tgx"),
    )
    .expect("model");
    // Cities zigzag along x (1.6 apart, y = ±0.6), dwells 0.3-1.0 s; one
    // zone well off the route.
    let center: Vec<[f64; 2]> = (0..n)
        .map(|i| [1.6 * (i + 1) as f64, if i % 2 == 0 { 0.6 } else { -0.6 }])
        .collect();
    let axes: Vec<[f64; 2]> = (0..n).map(|i| [0.4, 0.25 + 0.02 * i as f64]).collect();
    let angle: Vec<f64> = (0..n).map(|i| 0.3 * i as f64).collect();
    let tau: Vec<f64> = (0..n).map(|i| 0.3 + 0.1 * (i % 8) as f64).collect();
    let data = serde_json::json!({
        "center": center, "axes": axes, "angle": angle, "tau": tau,
        "obs_center": [[5.0, 6.0]], "obs_axes": [[0.5, 0.3]], "obs_angle": [0.0],
        "depot": [0.0, 0.0], "vmax": 1.0, "umax": 1.0,
    })
    .to_string();
    let out = tgx_lang::driver::check_bytes(
        "fast_cemtspfn_2.tgx",
        text.as_bytes(),
        Some(("line.json", &data)),
    );
    assert!(!out.has_errors(), "{}", out.render());
    let (m, inst) = (out.model.as_ref().unwrap(), out.instance.as_ref().unwrap());
    tgx_codegen::tape::job(m, inst).expect("job")
}

#[test]
fn a_swap_re_solved_in_a_window_is_verified_and_as_good_as_a_whole_re_solve() {
    let n = 8;
    let job = job(n);
    let problem = &job.problem;
    let bounds = window::eligible(problem).expect("the §6 problem is window-eligible");
    assert_eq!(bounds.len(), n);
    // The tour out along the line and back: 0, 2, 4, 6, 7, 5, 3, 1.
    let good: Vec<(usize, usize)> = [0, 2, 4, 6, 7, 5, 3, 1].iter().map(|&m| (0, m)).collect();
    let mut bad = good.clone();
    bad.swap(2, 3);
    let solve = |order: &[(usize, usize)]| {
        let o = SequencedOptions {
            order: Some(order.to_vec()),
            ..SequencedOptions::default()
        };
        let r = solve_sequenced(problem, &o).expect("solve");
        assert!(r.outcome.report.verified, "{order:?} not verified");
        r
    };
    let incumbent = solve(&bad);
    let whole = solve(&good);
    let (j_bad, j_good) = (
        incumbent.outcome.report.objective,
        whole.outcome.report.objective,
    );
    assert!(j_good < j_bad - 0.1, "{j_good} against {j_bad}");
    let span = window::span(&bad, &good).expect("they differ");
    assert_eq!(span, (2, 3));
    let padded = (span.0 - 1, span.1 + 1);
    assert_eq!(window::piece(&bad, &good), Some(padded));
    let o = SequencedOptions::default();
    let m = window::solve_window(problem, &bounds, &o, &incumbent, &good, padded, false)
        .expect("window solve")
        .expect("the incumbent has its order's phases");
    assert!(m.verified);
    let better = m.better.expect("a shorter, verified splice");
    assert_eq!(better.order, good);
    assert!(better.outcome.report.verified);
    let j = better.outcome.report.objective;
    assert!(j < j_bad, "{j} against {j_bad}");
    assert!(
        j <= j_good * (1.0 + 1e-3),
        "window {j} more than 0.1 % above the whole re-solve {j_good}"
    );
    // Phases follow each other in time and state.
    let ph = &better.outcome.solution.phases;
    assert_eq!(ph.len(), 2 * n + 1);
    for w in ph.windows(2) {
        assert!(
            (w[1].t0 - w[0].tf).abs() < 1e-9,
            "{} then {}",
            w[0].tf,
            w[1].t0
        );
        let (a, b) = (w[0].x.last().unwrap(), &w[1].x[0]);
        let gap = a
            .iter()
            .zip(b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        assert!(gap < 1e-6, "state jump {gap}");
    }
    // The same window again is the same key (not re-solved by a search).
    assert_eq!(
        window::key(&incumbent, &good, padded),
        window::key(&incumbent, &good, padded)
    );
}

#[test]
fn time_dependent_problems_are_not_window_eligible() {
    let text = "problem timed\n\
         data c0[N][2], r[N], ta[N], tb[N], depot[2]\n\
         time t in [0, tf], tf free in [0, 200]\n\
         state p[2]\n\
         control w[2]\n\
         label l[2] = p\n\
         dynamics { p' = w }\n\
         path { w[1]^2 + w[2]^2 <= 4 }\n\
         city C[i in 1..N] = disk(c0[i], r[i]) during [ta[i], tb[i]]\n\
         subject to {\n  T[C[i]] >= 0.5 for i in 1..N;\n  l(t0) = depot;\n}\n\
         minimize tf - t0\n";
    let data = r#"{"c0": [[1, 0], [2, 0]], "r": [0.3, 0.3], "ta": [0, 5], "tb": [50, 60], "depot": [0, 0]}"#;
    let out = tgx_lang::driver::check_bytes("timed.tgx", text.as_bytes(), Some(("t.json", data)));
    assert!(!out.has_errors(), "{}", out.render());
    let (m, inst) = (out.model.as_ref().unwrap(), out.instance.as_ref().unwrap());
    let job = tgx_codegen::tape::job(m, inst).expect("job");
    assert!(window::eligible(&job.problem).is_none());
}
