//! Cost of one SQP iteration against the number of collocation nodes, for a
//! fixed model (Goddard rocket, trapezoidal, COPS guess).
//!
//! One iteration is measured as `(t(solve, max_iter = 4) − t(solve,
//! max_iter = 1)) / 3`, so transcription, pattern and QP-structure setup
//! cancel out. After the criterion groups, a least-squares line through the
//! medians is printed: its slope (µs per node) is the number to report, and
//! the ratio of the per-node cost at 10 000 and 100 nodes shows whether the
//! growth is linear.
//!
//! `cargo bench -p tgx-runtime --bench sqp_iteration`

use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion};
use tgx_runtime::problems::{Goddard, Validation};
use tgx_runtime::{solve, Scheme};

const NODES: [usize; 5] = [100, 300, 1000, 3000, 10_000];
/// Sizes whose single measurement takes longer than this are measured once,
/// outside criterion.
const CRITERION_MAX_SECONDS: f64 = 0.5;

fn timed_solve(case: &tgx_runtime::problems::Case, intervals: usize, max_iter: usize) -> Duration {
    let mut opts = case.options(Scheme::Trapezoidal, intervals);
    opts.max_iter = max_iter;
    let start = Instant::now();
    let res = solve(case.model.as_ref(), &opts);
    let t = start.elapsed();
    if let Err(e) = res {
        eprintln!("solve failed at {intervals} intervals: {e}");
    }
    t
}

/// One SQP iteration's cost at `nodes` nodes (never negative).
fn one_iteration(case: &tgx_runtime::problems::Case, nodes: usize) -> Duration {
    let t1 = timed_solve(case, nodes - 1, 1);
    let t4 = timed_solve(case, nodes - 1, 4);
    t4.saturating_sub(t1) / 3
}

fn main() {
    let case = match Goddard::default().case() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("cannot build the Goddard model: {e}");
            return;
        }
    };
    // Probe each size once; criterion (>= 10 samples) only where one
    // measurement is cheap, a direct median (or a single run for the
    // largest, slow sizes) everywhere.
    let probes: Vec<(usize, f64)> = NODES
        .iter()
        .map(|&n| (n, one_iteration(&case, n).as_secs_f64()))
        .collect();
    let mut c = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .configure_from_args();
    {
        let mut g = c.benchmark_group("sqp_iteration_goddard_trap");
        for &(nodes, probe) in &probes {
            if probe > CRITERION_MAX_SECONDS {
                continue;
            }
            g.bench_with_input(BenchmarkId::from_parameter(nodes), &nodes, |b, &nodes| {
                b.iter_custom(|iters| (0..iters).map(|_| one_iteration(&case, nodes)).sum());
            });
        }
        g.finish();
    }
    c.final_summary();

    let mut pts = Vec::new();
    for &(nodes, probe) in &probes {
        let reps = if probe > CRITERION_MAX_SECONDS { 1 } else { 5 };
        let mut v: Vec<f64> = std::iter::once(probe * 1e6)
            .chain((1..reps).map(|_| one_iteration(&case, nodes).as_secs_f64() * 1e6))
            .collect();
        v.sort_by(f64::total_cmp);
        pts.push((nodes as f64, v[v.len() / 2]));
    }
    let n = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let sxy: f64 = pts.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = pts.iter().map(|(x, _)| (x - mx).powi(2)).sum();
    let slope = sxy / sxx;
    let icept = my - slope * mx;
    println!("\none SQP iteration, Goddard trapezoidal (median of 5; 1 run where slow):");
    for (x, y) in &pts {
        println!("  {:>6} nodes: {:>10.1} µs  ({:.2} µs/node)", x, y, y / x);
    }
    println!("least-squares fit: {slope:.3} µs per node + {icept:.1} µs");
    if let (Some(first), Some(last)) = (pts.first(), pts.last()) {
        println!(
            "per-node cost at {} vs {} nodes: {:.2}× (1 = linear)",
            last.0,
            first.0,
            (last.1 / last.0) / (first.1 / first.0)
        );
    }
}
