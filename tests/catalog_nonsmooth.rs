//! The catalog models with nonsmooth running costs (`∫‖w‖`, `dist2`,
//! `dist1`) solved end to end by `tgxc solve` through their epigraph form
//! (`tgx_lang::epigraph`) and judged by the exact verifier against the
//! model as written.
//!
//! Reference values are computed independently of the solver:
//! * the length of the verified route re-measured on the written
//!   trajectory samples (a polyline through 1001 samples of the label);
//! * the shortest tour for the visiting order the solver chose, computed
//!   here: close-enough tours through disks by block coordinate descent on
//!   one waypoint per disk (each waypoint minimised exactly over its
//!   disk), ℓ1 tours through boxes by an exact dynamic programme per
//!   coordinate (the optimum of `Σ |x_{k+1} − x_k|` over intervals lies at
//!   interval ends);
//! * the global optimum over all visiting orders, by the same computations
//!   over every order (offline, 8 cities: 20 160 orders with the depot,
//!   2 520 without; pruned by `center tour − 2 Σ r`): 27.839725566 for
//!   `cetsp` (depot (5, 5)), 25.217665997 for the closed tour of `dtsp`
//!   (its optimal tour crosses every disk once, so `D = 2` holds in the
//!   limit), 30.72 for the ℓ1 tour of `itsp`; all three in the order
//!   1, 3, 6, 7, 5, 8, 2, 4.

use std::path::PathBuf;
use std::process::Command;

type P = [f64; 2];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tgxc-nonsmooth-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    json: serde_json::Value,
}

fn solve(name: &str) -> Run {
    solve_with(name, &[])
}

/// [`solve`] with extra `tgxc solve` arguments.
fn solve_with(name: &str, extra: &[&str]) -> Run {
    let out = tmp(name);
    let o = Command::new(env!("CARGO_BIN_EXE_tgxc"))
        .arg("solve")
        .arg(root().join(format!("examples/{name}.tgx")))
        .arg("--data")
        .arg(root().join(format!("examples/data/{name}.json")))
        .arg("--out")
        .arg(&out)
        .args(extra)
        .output()
        .expect("run tgxc");
    let text = std::fs::read_to_string(out.join("solution.json")).unwrap_or_default();
    Run {
        code: o.status.code(),
        stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        json: serde_json::from_str(&text).unwrap_or(serde_json::Value::Null),
    }
}

fn verified(r: &Run) -> &serde_json::Value {
    assert_eq!(r.code, Some(0), "stderr {}\nstdout {}", r.stderr, r.stdout);
    let v = &r.json;
    assert_eq!(v["verified"], true);
    for f in v["functionals"].as_array().expect("functionals") {
        assert_eq!(f["holds"], true, "{f}");
    }
    // The auxiliary controls stay out of the user-facing files.
    let controls = v["trajectory"]["controls"].as_object().expect("controls");
    let names: Vec<&String> = controls.keys().collect();
    assert_eq!(names, ["w[1]", "w[2]"], "{names:?}");
    assert!(
        r.stderr.contains("note: epigraph form of the running cost"),
        "{}",
        r.stderr
    );
    v
}

fn objective(v: &serde_json::Value) -> f64 {
    v["objective"].as_f64().expect("objective")
}

fn column(v: &serde_json::Value, group: &str, name: &str) -> Vec<f64> {
    v["trajectory"][group][name]
        .as_array()
        .unwrap_or_else(|| panic!("{group}.{name}"))
        .iter()
        .map(|x| x.as_f64().unwrap_or(f64::NAN))
        .collect()
}

/// Length of the polyline through the label samples in the given norm.
fn sampled_length(v: &serde_json::Value, norm1: bool) -> f64 {
    let (x, y) = (column(v, "labels", "l[1]"), column(v, "labels", "l[2]"));
    assert!(x.len() >= 1000);
    (1..x.len())
        .map(|k| {
            let (dx, dy) = (x[k] - x[k - 1], y[k] - y[k - 1]);
            if norm1 {
                dx.abs() + dy.abs()
            } else {
                dx.hypot(dy)
            }
        })
        .sum()
}

/// Visiting order, 0-based.
fn order(v: &serde_json::Value) -> Vec<usize> {
    v["order"]
        .as_array()
        .expect("order")
        .iter()
        .map(|c| c.as_u64().expect("city") as usize - 1)
        .collect()
}

fn data(name: &str) -> serde_json::Value {
    let t =
        std::fs::read_to_string(root().join(format!("examples/data/{name}.json"))).expect("data");
    serde_json::from_str(&t).expect("data parses")
}

fn points(d: &serde_json::Value, key: &str) -> Vec<P> {
    d[key]
        .as_array()
        .expect(key)
        .iter()
        .map(|p| {
            [
                p[0].as_f64().expect("number"),
                p[1].as_f64().expect("number"),
            ]
        })
        .collect()
}

fn numbers(d: &serde_json::Value, key: &str) -> Vec<f64> {
    d[key]
        .as_array()
        .expect(key)
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn dist(a: P, b: P) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The point of the disk `(c, r)` minimising `|p − a| + |p − b|`.
fn best_in_disk(a: P, b: P, c: P, r: f64) -> P {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let l2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if l2 > 0.0 {
        (((c[0] - a[0]) * ab[0] + (c[1] - a[1]) * ab[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + t * ab[0], a[1] + t * ab[1]];
    if dist(q, c) <= r {
        return q;
    }
    // On the circle: a coarse scan, then golden sections.
    let at = |th: f64| [c[0] + r * th.cos(), c[1] + r * th.sin()];
    let f = |th: f64| dist(at(th), a) + dist(at(th), b);
    let n = 96;
    let h = std::f64::consts::TAU / n as f64;
    let k = (0..n)
        .min_by(|&i, &j| f(i as f64 * h).total_cmp(&f(j as f64 * h)))
        .unwrap_or(0);
    let (mut lo, mut hi) = ((k as f64 - 1.0) * h, (k as f64 + 1.0) * h);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..100 {
        let (x1, x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if f(x1) < f(x2) {
            hi = x2;
        } else {
            lo = x1;
        }
    }
    at(0.5 * (lo + hi))
}

/// Shortest closed tour through the disks in `ord` (from and back to
/// `depot` when given): block coordinate descent on the waypoints.
fn close_enough_tour(depot: Option<P>, c: &[P], r: &[f64], ord: &[usize]) -> f64 {
    let n = ord.len();
    let mut p: Vec<P> = ord.iter().map(|&i| c[i]).collect();
    let length = |p: &[P]| -> f64 {
        let mut s: f64 = (0..n - 1).map(|k| dist(p[k], p[k + 1])).sum();
        match depot {
            Some(d) => s += dist(d, p[0]) + dist(p[n - 1], d),
            None => s += dist(p[n - 1], p[0]),
        }
        s
    };
    let mut last = f64::INFINITY;
    for _ in 0..5000 {
        for k in 0..n {
            let a = if k == 0 {
                depot.unwrap_or(p[n - 1])
            } else {
                p[k - 1]
            };
            let b = if k == n - 1 {
                depot.unwrap_or(p[0])
            } else {
                p[k + 1]
            };
            p[k] = best_in_disk(a, b, c[ord[k]], r[ord[k]]);
        }
        let v = length(&p);
        if (last - v).abs() < 1e-13 {
            return v;
        }
        last = v;
    }
    last
}

/// `min Σ_k |x_{k+1} − x_k|` (cyclic) over `x_k ∈ [lo_k, hi_k]`: exact,
/// by dynamic programming over the interval ends.
fn cyclic_l1(lo: &[f64], hi: &[f64]) -> f64 {
    let n = lo.len();
    let mut cand: Vec<f64> = lo.iter().chain(hi).copied().collect();
    cand.sort_by(f64::total_cmp);
    cand.dedup();
    let inside = |k: usize, x: f64| x >= lo[k] && x <= hi[k];
    let mut best = f64::INFINITY;
    for &x0 in cand.iter().filter(|&&x| inside(0, x)) {
        let mut dp: Vec<f64> = cand
            .iter()
            .map(|&x| {
                if inside(1, x) {
                    (x - x0).abs()
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        for k in 2..n {
            dp = cand
                .iter()
                .map(|&x| {
                    if !inside(k, x) {
                        return f64::INFINITY;
                    }
                    cand.iter()
                        .zip(&dp)
                        .map(|(&y, &v)| v + (x - y).abs())
                        .fold(f64::INFINITY, f64::min)
                })
                .collect();
        }
        let v = cand
            .iter()
            .zip(&dp)
            .map(|(&y, &v)| v + (x0 - y).abs())
            .fold(f64::INFINITY, f64::min);
        best = best.min(v);
    }
    best
}

#[test]
fn reference_computations_reproduce_the_offline_optima() {
    let best = ORDER_OPT;
    let d = data("cetsp");
    let (c, r) = (points(&d, "center"), numbers(&d, "radius"));
    let with_depot = close_enough_tour(Some([5.0, 5.0]), &c, &r, &best);
    assert!((with_depot - 27.839_725_566).abs() < 1e-8, "{with_depot}");
    let closed = close_enough_tour(None, &c, &r, &best);
    assert!((closed - 25.217_665_997).abs() < 1e-8, "{closed}");
    let d = data("itsp");
    let (lo, hi) = (points(&d, "lo"), points(&d, "hi"));
    let l1: f64 = (0..2)
        .map(|k| {
            let a: Vec<f64> = best.iter().map(|&i| lo[i][k]).collect();
            let b: Vec<f64> = best.iter().map(|&i| hi[i][k]).collect();
            cyclic_l1(&a, &b)
        })
        .sum();
    assert!((l1 - 30.72).abs() < 1e-9, "{l1}");
}

const ORDER_OPT: [usize; 8] = [0, 2, 5, 6, 4, 7, 1, 3];

/// Asserts `value` within `rel_hi` above `reference` and not below it by
/// more than `rel_lo` (the verifier's dynamics tolerance lets a route's
/// measured length undercut the exact bound very slightly).
fn near_above(what: &str, value: f64, reference: f64, rel_lo: f64, rel_hi: f64) {
    assert!(
        value >= reference * (1.0 - rel_lo) && value <= reference * (1.0 + rel_hi),
        "{what}: {value} vs {reference} (allowed -{rel_lo} / +{rel_hi} relative)"
    );
}

fn iterations(v: &serde_json::Value) -> u64 {
    v["solver"]["iterations"].as_u64().expect("iterations")
}

/// `∫‖w‖` from the depot through 8 disks (paper's I-TSP, close-enough TSP).
#[test]
fn cetsp_is_solved_through_its_epigraph_form() {
    let r = solve("cetsp");
    let v = verified(&r);
    let obj = objective(v);
    let d = data("cetsp");
    let (c, rad) = (points(&d, "center"), numbers(&d, "radius"));
    let depot = Some([5.0, 5.0]);
    // The shortest tour for the solver's order, and over all orders.
    let mine = close_enough_tour(depot, &c, &rad, &order(v));
    near_above("cetsp vs its order's optimum", obj, mine, 1e-6, 1e-4);
    near_above(
        "cetsp vs the global optimum",
        obj,
        27.839_725_566,
        1e-6,
        1e-4,
    );
    // The written route has the reported length.
    let poly = sampled_length(v, false);
    near_above("cetsp objective vs sampled route", obj, poly, 1e-9, 3e-3);
    assert!(iterations(v) < 200, "{} iterations", iterations(v));
}

/// D-TSP: a closed walk crossing into and out of every disk once, `dist2`.
#[test]
fn dtsp_is_solved_through_its_epigraph_form() {
    // The SQP: the interior point diverges on this epigraph form (its
    // objective runs to -1e10 after iteration 100; `--nlp auto` falls
    // back to the SQP, which is what this iteration bound measures).
    let r = solve_with("dtsp", &["--nlp", "sqp"]);
    let v = verified(&r);
    let obj = objective(v);
    let d = data("dtsp");
    let (c, rad) = (points(&d, "center"), numbers(&d, "radius"));
    for f in v["functionals"].as_array().expect("functionals") {
        assert_eq!(f["value"].as_f64(), Some(2.0), "{f}");
    }
    let mine = close_enough_tour(None, &c, &rad, &order(v));
    near_above("dtsp vs its order's optimum", obj, mine, 1e-6, 1e-4);
    near_above(
        "dtsp vs the global optimum",
        obj,
        25.217_665_997,
        1e-6,
        1e-4,
    );
    let poly = sampled_length(v, false);
    near_above("dtsp objective vs sampled route", obj, poly, 1e-9, 3e-3);
    assert!(iterations(v) < 200, "{} iterations", iterations(v));
}

/// I-TSP with box cities and the ℓ1 length `dist1`.
#[test]
fn itsp_is_solved_through_its_epigraph_form() {
    // The SQP: the interior point diverges on this epigraph form (its
    // objective runs to -1e10 after iteration 100; `--nlp auto` falls
    // back to the SQP, which is what this iteration bound measures).
    let r = solve_with("itsp", &["--nlp", "sqp"]);
    let v = verified(&r);
    let obj = objective(v);
    let d = data("itsp");
    let (lo, hi) = (points(&d, "lo"), points(&d, "hi"));
    let ord = order(v);
    let mine: f64 = (0..2)
        .map(|k| {
            let a: Vec<f64> = ord.iter().map(|&i| lo[i][k]).collect();
            let b: Vec<f64> = ord.iter().map(|&i| hi[i][k]).collect();
            cyclic_l1(&a, &b)
        })
        .sum();
    near_above("itsp vs its order's optimum", obj, mine, 1e-6, 2e-4);
    near_above("itsp vs the global optimum", obj, 30.72, 1e-6, 2e-4);
    let poly = sampled_length(v, true);
    near_above("itsp objective vs sampled route", obj, poly, 1e-9, 3e-3);
    assert!(iterations(v) < 200, "{} iterations", iterations(v));
}
