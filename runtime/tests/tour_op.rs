//! Orienteering subset selection on the Chao benchmark sets (pure
//! geometry: close-enough lengths with the benchmark's point radius).
//!
//! The budget given to the search is the one `guess::seed_with_order`
//! gives it: the travel budget times `0.999` (the safety margin for the
//! verified solve).

use std::time::{Duration, Instant};

use tgx_runtime::strategy::tour::{self, Instance, SearchOptions};
use tgx_runtime::tgraph::Geometry;

mod common;
use common::{benchmarks, pair};

/// The margin `guess::seed_with_order` leaves under an orienteering budget.
const MARGIN: f64 = 0.999;

/// Every Chao budget: (set, file).
fn all_budgets() -> Vec<(&'static str, String)> {
    let mut v: Vec<(&'static str, String)> =
        [15, 20, 25, 30, 35, 40, 45, 50, 55, 60, 65, 70, 75, 80]
            .iter()
            .map(|b| ("chao64", format!("chao_set_64_1_{b}")))
            .collect();
    v.extend(
        (5..=130)
            .step_by(5)
            .map(|b| ("chao66", format!("chao_set_66_1_{b:03}"))),
    );
    v
}

/// (instance, scores, budget, best known score)
fn op(set: &str, file: &str) -> (Instance, Vec<f64>, f64, f64) {
    let dir = benchmarks().join("op");
    let inst = tgx_formats::read_op(&dir.join(set).join(format!("{file}.txt"))).unwrap();
    let budget = inst.budget().unwrap();
    let best = tgx_formats::best_known_op(&dir.join("results"), set).unwrap()[&(budget as u32)];
    let d = &inst.data;
    let r = d["r"].as_f64().unwrap();
    let cities = d["center"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| Geometry::Ellipse {
            center: pair(c),
            axes: [r, r],
            angle: 0.0,
        })
        .collect();
    let scores = d["sigma"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_f64().unwrap())
        .collect();
    (
        Instance::new(pair(&d["start"]), pair(&d["finish"]), cities),
        scores,
        budget,
        best,
    )
}

struct Run {
    score: f64,
    best: f64,
    length: f64,
    /// The budget given to the search (travel budget × [`MARGIN`]).
    budget: f64,
    secs: f64,
}

fn run(set: &str, file: &str, opts: &SearchOptions) -> Run {
    let (inst, scores, budget, best) = op(set, file);
    let budget = budget * MARGIN;
    let t = Instant::now();
    let required = vec![false; inst.len()];
    let tr = tour::orienteering(&inst, &scores, &required, &[], budget, opts);
    let secs = t.elapsed().as_secs_f64();
    let score: f64 = tr.order.iter().map(|&c| scores[c]).sum();
    let check = tour::tour_length(&inst, &tr.order, &tr.waypoints);
    assert!((check - tr.length).abs() < 1e-9);
    println!(
        "{file}: score {score} (best known {best}), length {:.4} <= {budget:.4}, {} visits, {secs:.3} s",
        tr.length,
        tr.order.len()
    );
    if std::env::var_os("TGX_OP_SHOW").is_some() {
        let pts: Vec<String> = tr
            .order
            .iter()
            .map(|&c| {
                let p = tour::optimize_waypoints(&inst, &[c]).waypoints[0];
                format!("({:.0},{:.0}:{})", p[0], p[1], scores[c])
            })
            .collect();
        println!("  {}", pts.join(" "));
    }
    Run {
        score,
        best,
        length: tr.length,
        budget,
        secs,
    }
}

/// Deterministic options for tests: a kick count, no effective time cap.
fn kicks(k: usize) -> SearchOptions {
    SearchOptions {
        kicks: k,
        time_limit: Duration::from_secs(600),
        ..Default::default()
    }
}

#[test]
fn chao_budgets_reach_the_best_known_score_within_budget() {
    // The last three missed their best known score (558 < 570, 280 < 290,
    // 710 < 730 in an earlier version of the search).
    for (set, file, k) in [
        ("chao64", "chao_set_64_1_15", 30),
        ("chao66", "chao_set_66_1_020", 30),
        ("chao64", "chao_set_64_1_35", 16),
        ("chao66", "chao_set_66_1_025", 16),
        ("chao66", "chao_set_66_1_050", 16),
    ] {
        let r = run(set, file, &kicks(k));
        assert!(r.length <= r.budget, "{file}: {} > {}", r.length, r.budget);
        assert!(r.score >= r.best, "{file}: {} < {}", r.score, r.best);
    }
}

#[test]
fn every_chao_budget_is_kept_by_the_starts_and_their_improvement() {
    // No iterated rounds: the starts and their local optima only. Every
    // tour within its budget; the count at the best known score is
    // today's (18 of 40, deterministic).
    let mut hit = 0;
    for (set, file) in all_budgets() {
        let r = run(set, &file, &kicks(0));
        assert!(r.length <= r.budget, "{file}: {} > {}", r.length, r.budget);
        hit += (r.score >= r.best - 1e-9) as usize;
    }
    assert!(hit >= 18, "{hit}");
}

#[test]
#[ignore = "measurement: every Chao budget with the default options, printed"]
fn chao_budgets_probe() {
    let mut o = SearchOptions::default();
    if let Some(k) = std::env::var("TGX_OP_KICKS")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        o.kicks = k;
    }
    if let Some(s) = std::env::var("TGX_OP_SECS")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        o.time_limit = Duration::from_secs_f64(s);
    }
    let mut hit = 0;
    let mut rows = Vec::new();
    let mut walls = Vec::new();
    if let Some(s) = std::env::var("TGX_OP_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        o.seed = s;
    }
    let only = std::env::var("TGX_OP_ONLY").unwrap_or_default();
    for (set, file) in all_budgets() {
        if !file.contains(only.as_str()) {
            continue;
        }
        let r = run(set, &file, &o);
        assert!(r.length <= r.budget);
        let at = r.score >= r.best - 1e-9;
        hit += at as usize;
        walls.push(r.secs);
        rows.push(format!(
            "| {file} | {:.0} | {:.0} | {:.3} / {:.3} | {} | {:.2} |",
            r.best,
            r.score,
            r.length,
            r.budget,
            if at { "yes" } else { "**no**" },
            r.secs
        ));
    }
    walls.sort_by(f64::total_cmp);
    println!("| instance | best known | ours | length / budget×0.999 | at best | s |");
    println!("|---|---|---|---|---|---|");
    for r in rows {
        println!("{r}");
    }
    println!(
        "best known reached on {hit} of {}; wall median {:.2} s, max {:.2} s",
        walls.len(),
        walls[walls.len() / 2],
        walls[walls.len() - 1]
    );
}
