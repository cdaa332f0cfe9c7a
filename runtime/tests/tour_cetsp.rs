//! Close-enough tours on real CETSP benchmark data (pure geometry, no NLP).

use std::time::Instant;

use tgx_runtime::strategy::tour::{self, Instance, SearchOptions};
use tgx_runtime::tgraph::Geometry;

mod common;
use common::{benchmarks, pair};

fn cetsp(name: &str) -> (Instance, f64) {
    let dir = benchmarks().join("cetsp");
    let inst = tgx_formats::read_cetsp(&dir.join("2D").join(format!("{name}.txt"))).unwrap();
    let best = tgx_formats::best_known_cetsp(&dir).unwrap()[name];
    let d = &inst.data;
    let centers: Vec<[f64; 2]> = d["center"].as_array().unwrap().iter().map(pair).collect();
    let radius: Vec<f64> = d["radius"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_f64().unwrap())
        .collect();
    let depot = pair(&d["depot"]);
    (Instance::disks(depot, &centers, &radius), best)
}

fn solve(name: &str, opts: &SearchOptions) -> (f64, f64, f64) {
    let (inst, best) = cetsp(name);
    let t = Instant::now();
    let init = tour::centre_order(&inst);
    let tr = tour::search(&inst, &init, opts);
    let secs = t.elapsed().as_secs_f64();
    let check = tour::tour_length(&inst, &tr.order, &tr.waypoints);
    assert!((check - tr.length).abs() < 1e-9);
    let mut seen = tr.order.clone();
    seen.sort_unstable();
    assert_eq!(seen, (0..inst.len()).collect::<Vec<_>>());
    for (&c, &w) in tr.order.iter().zip(&tr.waypoints) {
        assert!(tgx_runtime::strategy::order::phi(&inst.cities[c], w) <= 1e-9);
    }
    println!(
        "{name}: n = {}, length {:.5}, best known {best:.5}, gap {:+.3}%, {secs:.3} s",
        inst.len(),
        tr.length,
        100.0 * (tr.length / best - 1.0)
    );
    (tr.length, best, secs)
}

/// Deterministic options for tests: a kick count, no effective time cap
/// (debug builds are slow; the count decides).
fn kicks(k: usize) -> SearchOptions {
    SearchOptions {
        kicks: k,
        time_limit: std::time::Duration::from_secs(600),
        ..Default::default()
    }
}

#[test]
fn rotating_diamonds_1_is_within_one_percent() {
    let (len, best, _) = solve("rotatingDiamonds1", &kicks(20));
    assert!(len <= best * 1.01, "{len} vs {best}");
}

#[test]
fn small_2d_instances_are_close_to_best_known() {
    // Local search plus a few kicks; measured (release, 10 kicks):
    // see the report. Median gap at most 1%, worst at most 3%.
    let mut gaps: Vec<f64> = [
        "concentricCircles1",
        "concentricCircles2",
        "bubbles1",
        "rotatingDiamonds2",
    ]
    .iter()
    .map(|n| {
        let (len, best, _) = solve(n, &kicks(10));
        100.0 * (len / best - 1.0)
    })
    .collect();
    gaps.sort_by(f64::total_cmp);
    let median = 0.5 * (gaps[1] + gaps[2]);
    println!("gaps % {gaps:?}, median {median:.3}");
    // concentricCircles2 was 4.5% off with 10 kicks before the candidate
    // list search (session 5); now about 1%.
    assert!(median <= 1.0 && gaps[3] <= 3.0, "{gaps:?}");
}

#[test]
fn no_waypoint_perturbation_shortens_the_tour() {
    let (inst, _) = cetsp("concentricCircles1");
    let init = tour::centre_order(&inst);
    let tr = tour::search(&inst, &init, &kicks(0));
    let base = tr.length;
    let mut worst = f64::INFINITY;
    for k in 0..tr.order.len() {
        let Geometry::Ellipse { center, axes, .. } = &inst.cities[tr.order[k]] else {
            unreachable!()
        };
        let r = axes[0];
        // Points on rings around the waypoint, kept inside the disk.
        for ring in [1e-6, 1e-4, 1e-2, 0.3] {
            for j in 0..24 {
                let a = std::f64::consts::TAU * j as f64 / 24.0;
                let mut p = [
                    tr.waypoints[k][0] + ring * r * a.cos(),
                    tr.waypoints[k][1] + ring * r * a.sin(),
                ];
                let d = ((p[0] - center[0]).powi(2) + (p[1] - center[1]).powi(2)).sqrt();
                if d > r {
                    p = [
                        center[0] + (p[0] - center[0]) * r / d,
                        center[1] + (p[1] - center[1]) * r / d,
                    ];
                }
                let mut w = tr.waypoints.clone();
                w[k] = p;
                let l = tour::tour_length(&inst, &tr.order, &w);
                worst = worst.min(l - base);
            }
        }
    }
    assert!(
        worst >= -1e-9 * base,
        "a perturbation shortens the tour by {}",
        -worst
    );
}

fn disk(c: [f64; 2], r: f64) -> Geometry {
    Geometry::Ellipse {
        center: c,
        axes: [r, r],
        angle: 0.0,
    }
}

/// Distance from the centre `c` to the segment `a`–`b`.
fn seg_dist(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let q = d[0] * d[0] + d[1] * d[1];
    let t = if q > 0.0 {
        (((c[0] - a[0]) * d[0] + (c[1] - a[1]) * d[1]) / q).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((a[0] + t * d[0] - c[0]).powi(2) + (a[1] + t * d[1] - c[1]).powi(2)).sqrt()
}

#[test]
fn routes_go_around_forbidden_disks() {
    // A ring of 10 cities around a big forbidden disk, a second forbidden
    // disk overlapping one city, the depot outside.
    let cities: Vec<Geometry> = (0..10)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 10.0;
            disk([5.0 * a.cos(), 5.0 * a.sin()], 0.6)
        })
        .collect();
    let obstacles = vec![disk([0.0, 0.0], 3.0), disk([5.4, 0.0], 0.3)];
    let inst = Instance::with_obstacles([0.0, -8.0], [0.0, -8.0], cities, obstacles.clone(), None);
    let init = tour::centre_order(&inst);
    let tr = tour::search(&inst, &init, &kicks(5));
    for (&c, &w) in tr.order.iter().zip(&tr.waypoints) {
        assert!(tgx_runtime::strategy::order::phi(&inst.cities[c], w) <= 1e-9);
        for o in &obstacles {
            assert!(
                tgx_runtime::strategy::order::phi(o, w) > 0.0,
                "waypoint {w:?} in {o:?}"
            );
        }
    }
    let inset = tour::inset(&inst, &tr, 0.25);
    let route = tour::polyline(&inst, &inset);
    for w in route.windows(2) {
        for o in &obstacles {
            let Geometry::Ellipse { center, axes, .. } = o else {
                unreachable!()
            };
            let d = seg_dist(w[0], w[1], *center);
            assert!(d >= axes[0] - 1e-4, "leg {w:?} enters {o:?} ({d})");
        }
    }
    // Around the ring: about the circumference of radius ~4.4-5, far less
    // than crossing the obstacle back and forth would allow.
    let len = tour::polyline_length(&route);
    println!("ring with obstacles: order {:?}, length {len:.3}", tr.order);
    assert!(len < 2.0 * std::f64::consts::PI * 5.0 + 8.0, "{len}");
    assert!(len > 2.0 * std::f64::consts::PI * 3.0, "{len}");
}

/// `n` disks at pseudo-random places in a 100 × 100 square, radii 1–6.
fn random_instance(n: usize, seed: u64) -> Instance {
    let mut s = seed;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let cities = (0..n)
        .map(|_| disk([100.0 * next(), 100.0 * next()], 1.0 + 5.0 * next()))
        .collect();
    Instance::new([50.0, 50.0], [50.0, 50.0], cities)
}

#[test]
fn forty_and_eighty_cities_are_fast() {
    for n in [40, 80] {
        let inst = random_instance(n, 7 + n as u64);
        let t = Instant::now();
        let init = tour::centre_order(&inst);
        let t_init = t.elapsed().as_secs_f64();
        let centre_len = {
            let c: Vec<[f64; 2]> = init
                .iter()
                .map(|&k| tgx_runtime::strategy::order::center(&inst.cities[k]))
                .collect();
            tour::tour_length(&inst, &init, &c)
        };
        let ls = tour::search(&inst, &init, &kicks(0));
        let t_ls = t.elapsed().as_secs_f64();
        let full = tour::search(&inst, &init, &SearchOptions::default());
        let t_full = t.elapsed().as_secs_f64() - t_ls;
        println!(
            "{n} cities: centre order {centre_len:.3} ({t_init:.3} s), local search {:.3} ({:.3} s), \
             default search {:.3} ({t_full:.3} s)",
            ls.length,
            t_ls - t_init,
            full.length
        );
        assert!(ls.length < centre_len && full.length <= ls.length + 1e-9);
        if !cfg!(debug_assertions) {
            assert!(t_ls < 2.0 && t_full < 2.0, "{t_ls} {t_full}");
        }
    }
}

#[test]
#[ignore = "measurement: every 2D instance up to 200 targets, printed"]
fn measure_2d() {
    for n in [
        "concentricCircles2",
        "concentricCircles3",
        "rotatingDiamonds2",
        "bubbles2",
        "bubbles3",
        "concentricCircles4",
        "concentricCircles5",
        "rotatingDiamonds3",
        "bubbles4",
        "chaoSingleDep",
    ] {
        solve(n, &SearchOptions::default());
    }
    solve("concentricCircles2", &kicks(500));
}
