//! Orienteering subset selection on the Chao benchmark sets (pure
//! geometry: close-enough lengths with the benchmark's point radius).

use std::time::Instant;

use tgx_runtime::strategy::tour::{self, Instance, SearchOptions};
use tgx_runtime::tgraph::Geometry;

mod common;
use common::{benchmarks, pair};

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

fn run(set: &str, file: &str, opts: &SearchOptions) -> (f64, f64, f64, f64) {
    let (inst, scores, budget, best) = op(set, file);
    let t = Instant::now();
    let required = vec![false; inst.len()];
    let tr = tour::orienteering(&inst, &scores, &required, budget, opts);
    let secs = t.elapsed().as_secs_f64();
    let score: f64 = tr.order.iter().map(|&c| scores[c]).sum();
    let check = tour::tour_length(&inst, &tr.order, &tr.waypoints);
    assert!((check - tr.length).abs() < 1e-9);
    println!(
        "{file}: score {score} (best known {best}), length {:.4} <= {budget}, {} visits, {secs:.3} s",
        tr.length,
        tr.order.len()
    );
    (score, best, tr.length, budget)
}

fn kicks(k: usize) -> SearchOptions {
    SearchOptions {
        kicks: k,
        time_limit: std::time::Duration::from_secs(600),
        ..Default::default()
    }
}

#[test]
fn chao_budgets_reach_the_best_known_score_within_budget() {
    for (set, file) in [
        ("chao64", "chao_set_64_1_15"),
        ("chao66", "chao_set_66_1_020"),
    ] {
        let (score, best, len, budget) = run(set, file, &kicks(30));
        assert!(len <= budget, "{file}: {len} > {budget}");
        assert!(score >= best, "{file}: {score} < {best}");
    }
}

#[test]
#[ignore = "measurement: every Chao budget, printed"]
fn chao_budgets_probe() {
    let o = SearchOptions::default();
    let mut hit = 0;
    let mut all = 0;
    for b in [
        "15", "20", "25", "30", "35", "40", "45", "50", "55", "60", "65", "70", "75", "80",
    ] {
        let (s, best, len, budget) = run("chao64", &format!("chao_set_64_1_{b}"), &o);
        assert!(len <= budget + 1e-9);
        all += 1;
        hit += (s >= best - 1e-9) as usize;
    }
    for b in (5..=130).step_by(5) {
        let (s, best, len, budget) = run("chao66", &format!("chao_set_66_1_{b:03}"), &o);
        assert!(len <= budget + 1e-9);
        all += 1;
        hit += (s >= best - 1e-9) as usize;
    }
    println!("best known reached on {hit} of {all}");
}
