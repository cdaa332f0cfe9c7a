//! Cost of one SQP iteration against the number of collocation nodes, for a
//! fixed model (Goddard rocket, trapezoidal, COPS guess).
//!
//! One iteration is measured as `(t(solve, max_iter = 4) − t(solve,
//! max_iter = 1)) / 3`, so transcription, pattern and QP-structure setup
//! cancel out. After the criterion groups, a least-squares line through the
//! medians is printed: its slope (µs per node) is the number to report, and
//! the ratio of the per-node cost at 10 000 and 100 nodes shows whether the
//! growth is linear. The number of clarabel (interior-point) iterations in
//! those 3 SQP iterations depends on the mesh, so the cost per QP iteration
//! (one KKT factorisation and its solves) is printed and fitted too: that is
//! the quantity whose linearity the sparse linear algebra decides.
//!
//! The same is measured for the interior-point solver (one KKT
//! factorisation per iteration, plus those of inertia corrections), group
//! `ipm_iteration_goddard_trap`.
//!
//! `cargo bench -p tgx-runtime --bench sqp_iteration` (both), or with a
//! filter `-- ipm` / `-- sqp` for one of them.

use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion};
use tgx_nlp::problems::{Goddard, Validation};
use tgx_nlp::{solve, Algorithm, Scheme};

const NODES: [usize; 5] = [100, 300, 1000, 3000, 10_000];
/// Sizes whose single measurement takes longer than this are measured once,
/// outside criterion.
const CRITERION_MAX_SECONDS: f64 = 0.2;

/// Wall time and QP iterations of a solve stopped after `max_iter`.
fn timed_solve(
    case: &tgx_nlp::problems::Case,
    alg: Algorithm,
    intervals: usize,
    max_iter: usize,
) -> (Duration, usize) {
    let mut opts = case.options(Scheme::Trapezoidal, intervals);
    opts.max_iter = max_iter;
    opts.algorithm = alg;
    let start = Instant::now();
    let res = solve(case.model.as_ref(), &opts);
    let t = start.elapsed();
    match res {
        Ok(sol) => (t, sol.qp_iterations),
        Err(e) => {
            eprintln!("solve failed at {intervals} intervals: {e}");
            (t, 0)
        }
    }
}

/// One SQP iteration's cost at `nodes` nodes (never negative) and the QP
/// iterations of those 3 SQP iterations.
fn one_iteration_qp(
    case: &tgx_nlp::problems::Case,
    alg: Algorithm,
    nodes: usize,
) -> (Duration, usize) {
    let (t1, q1) = timed_solve(case, alg, nodes - 1, 1);
    let (t4, q4) = timed_solve(case, alg, nodes - 1, 4);
    (t4.saturating_sub(t1) / 3, q4.saturating_sub(q1))
}

/// Least-squares line `y = slope x + icept`.
fn fit(pts: &[(f64, f64)]) -> (f64, f64) {
    let n = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let sxy: f64 = pts.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = pts.iter().map(|(x, _)| (x - mx).powi(2)).sum();
    let slope = sxy / sxx;
    (slope, my - slope * mx)
}

fn main() {
    let case = match Goddard::default().case() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("cannot build the Goddard model: {e}");
            return;
        }
    };
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let mut c = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2))
        .configure_from_args();
    for (alg, name, inner) in [
        (Algorithm::Sqp, "sqp", "QP iteration"),
        (Algorithm::InteriorPoint, "ipm", "KKT factorisation"),
    ] {
        let group = format!("{name}_iteration_goddard_trap");
        if filter.as_ref().is_some_and(|f| !group.contains(f.as_str())) {
            continue;
        }
        measure(&mut c, &case, alg, &group, inner);
    }
    c.final_summary();
}

/// Criterion group and least-squares slope of one iteration of `alg`.
fn measure(
    c: &mut Criterion,
    case: &tgx_nlp::problems::Case,
    alg: Algorithm,
    group: &str,
    inner: &str,
) {
    let label = if alg == Algorithm::Sqp {
        "SQP"
    } else {
        "interior-point"
    };
    // Probe each size once; criterion (>= 10 samples) only where one
    // measurement is cheap; a median of 3 (one run for slow sizes) for the
    // fit.
    let probes: Vec<(usize, f64, usize)> = NODES
        .iter()
        .map(|&n| {
            let (t, q) = one_iteration_qp(case, alg, n);
            (n, t.as_secs_f64(), q)
        })
        .collect();
    {
        let mut g = c.benchmark_group(group);
        for &(nodes, probe, _) in &probes {
            if probe > CRITERION_MAX_SECONDS {
                continue;
            }
            g.bench_with_input(BenchmarkId::from_parameter(nodes), &nodes, |b, &nodes| {
                b.iter_custom(|iters| {
                    (0..iters)
                        .map(|_| one_iteration_qp(case, alg, nodes).0)
                        .sum()
                });
            });
        }
        g.finish();
    }
    let mut pts = Vec::new();
    let mut qpts = Vec::new();
    println!("\none {label} iteration, Goddard trapezoidal (median of 3; 1 run where slow):");
    for &(nodes, probe, q) in &probes {
        let reps = if probe > CRITERION_MAX_SECONDS { 1 } else { 3 };
        let mut v: Vec<(f64, usize)> = std::iter::once((probe * 1e6, q))
            .chain((1..reps).map(|_| {
                let (t, q) = one_iteration_qp(case, alg, nodes);
                (t.as_secs_f64() * 1e6, q)
            }))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (us, q) = v[v.len() / 2];
        let per_qp = us * 3.0 / (q.max(1) as f64);
        println!(
            "  {nodes:>6} nodes: {us:>12.1} µs  ({:.2} µs/node), {q} {inner}s in 3 iterations, {per_qp:.1} µs per {inner} ({:.3} µs/node)",
            us / nodes as f64,
            per_qp / nodes as f64
        );
        pts.push((nodes as f64, us));
        qpts.push((nodes as f64, per_qp));
    }
    let (slope, icept) = fit(&pts);
    println!("least-squares fit per {label} iteration: {slope:.3} µs per node + {icept:.1} µs");
    let (qslope, qicept) = fit(&qpts);
    println!("least-squares fit per {inner}: {qslope:.4} µs per node + {qicept:.1} µs");
    for (name, p) in [(label, &pts), (inner, &qpts)] {
        if let (Some(first), Some(last)) = (p.first(), p.last()) {
            println!(
                "per-node cost per {name} at {} vs {} nodes: {:.2}x (1 = linear)",
                last.0,
                first.0,
                (last.1 / last.0) / (first.1 / first.0)
            );
        }
    }
}
