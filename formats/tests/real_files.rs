//! Every shared benchmark file parses; counts and specific values of a few.

mod common;

use common::benchmarks;
use serde_json::json;
use std::path::Path;
use tgx_formats::*;

fn all(dir: &Path, read: fn(&Path) -> Result<Instance, FormatError>) -> Vec<Instance> {
    list_instances(dir)
        .unwrap_or_else(|e| panic!("{e}"))
        .iter()
        .map(|p| read(p).unwrap_or_else(|e| panic!("{e}")))
        .collect()
}

/// Equal as JSON with numbers compared by value (`101` == `101.0`).
fn same_numbers(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value::*;
    match (a, b) {
        (Number(x), Number(y)) => x.as_f64() == y.as_f64(),
        (Array(x), Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_numbers(p, q))
        }
        (Object(x), Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| same_numbers(v, w)))
        }
        _ => a == b,
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + b.abs())
}

#[test]
fn every_cetsp_file_parses() {
    let b = benchmarks();
    let d2 = all(&b.join("cetsp/2D"), read_cetsp);
    let rnd = all(&b.join("cetsp/RND"), read_cetsp);
    assert_eq!(d2.len(), 20);
    assert_eq!(rnd.len(), 21);
    let best = best_known_cetsp(&b.join("cetsp")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(best.len(), 43);
    for i in d2.iter().chain(&rnd) {
        assert_eq!(i.kind, Kind::Cetsp);
        assert!(i.size > 0, "{}", i.name);
        let d = &i.data;
        assert_eq!(
            d["center"].as_array().map(Vec::len),
            Some(i.size),
            "{}",
            i.name
        );
        assert_eq!(
            d["radius"].as_array().map(Vec::len),
            Some(i.size),
            "{}",
            i.name
        );
        // every instance has a best-known value under its file stem
        assert!(
            best.contains_key(&i.name),
            "{} has no best-known value",
            i.name
        );
        // wmax caps the tour length: it must exceed the best known length
        let wmax = d["wmax"].as_f64().unwrap_or(0.0);
        assert!(wmax > best[&i.name], "{}: wmax {wmax}", i.name);
        eprintln!(
            "{:20} N={:4} wmax={wmax:6} best={:.3}",
            i.name, i.size, best[&i.name]
        );
    }
    // 2D instances are planar: no note about z; RND ones have z != 0.
    assert!(d2.iter().all(|i| i.notes.is_empty()), "{:?}", d2[0].notes);
    assert!(rnd
        .iter()
        .all(|i| i.notes.iter().any(|n| n.starts_with("z ignored"))));
    let sizes: Vec<(String, usize)> = d2.iter().map(|i| (i.name.clone(), i.size)).collect();
    assert_eq!(sizes[0], ("bubbles1".to_string(), 36));
    assert_eq!(sizes[15], ("rotatingDiamonds1".to_string(), 20));
    let team: Vec<&Instance> = rnd
        .iter()
        .filter(|i| i.name.starts_with("team") && !i.name.ends_with("rdmRad"))
        .collect();
    assert_eq!(
        team.iter().map(|i| i.size).collect::<Vec<_>>(),
        vec![100, 200, 300, 400, 499, 500]
    );
}

#[test]
fn rotating_diamonds_1_values() {
    let b = benchmarks();
    let i = read_cetsp(&b.join("cetsp/2D/rotatingDiamonds1.txt")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(i.name, "rotatingDiamonds1");
    assert_eq!(i.size, 20);
    assert_eq!(i.data["center"][0], json!([101.0, 95.0]));
    assert_eq!(i.data["center"][19], json!([99.0, 95.0]));
    assert_eq!(i.data["radius"][0], json!(2.0));
    assert_eq!(i.data["depot"], json!([100.0, 100.0]));
    // twice the nearest-neighbour tour from the depot, rounded up
    let wmax = i.data["wmax"].as_f64().unwrap_or(0.0);
    assert!((64.0..=200.0).contains(&wmax), "{wmax}");
    let best = best_known_cetsp(&b.join("cetsp")).unwrap_or_else(|e| panic!("{e}"));
    assert!(close(best["rotatingDiamonds1"], 32.389_019_832_526_2));
    assert!(close(best["team1_100"], 307.336_816_927_23));
    assert!(close(best["dsj1000rdmRad"], 653.1284947959));
    assert!(close(best["test_2"], 31.0));
    let mut keys: Vec<&String> = i
        .data
        .as_object()
        .map(|m| m.keys().collect())
        .unwrap_or_default();
    keys.sort();
    assert_eq!(keys, ["center", "depot", "radius", "wmax"]);
}

#[test]
fn rnd_files_depot_forms_and_quirks() {
    let b = benchmarks();
    let t = read_cetsp(&b.join("cetsp/RND/team1_100.txt")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(t.size, 100);
    // `//Depot: 50, 10, 0`; z = 18.292 of the first row is dropped
    assert_eq!(t.data["depot"], json!([50.0, 10.0]));
    assert_eq!(t.data["center"][0], json!([78.214, 79.218]));
    assert_eq!(t.data["radius"][0], json!(9.0));
    assert_eq!(t.data["center"][99], json!([62.352, 63.144]));
    assert_eq!(
        t.notes,
        ["z ignored (planar instance, as in the 2D best-known values): 100 of 100 targets have z != 0"]
    );
    // a comment "//0.0 0 depot in original form" follows the depot line
    let d = read_cetsp(&b.join("cetsp/RND/d493rdmRad.txt")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(d.data["depot"], json!([0.0, 0.0]));
    assert_eq!(d.size, 492);
    let dsj = read_cetsp(&b.join("cetsp/RND/dsj1000rdmRad.txt")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(dsj.data["depot"], json!([47.1287, 11.9659]));
    assert_eq!(dsj.size, 999);
    // radius-0 targets
    let p = read_cetsp(&b.join("cetsp/RND/pcb442rdmRad.txt")).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        p.notes
            .iter()
            .any(|n| n == "28 targets have radius 0 (points)"),
        "{:?}",
        p.notes
    );
}

#[test]
fn every_op_file_parses_and_has_a_best_known_score() {
    let b = benchmarks();
    for (set, count, npts, start, finish) in [
        ("chao64", 14, 62, [0.0, -7.0], [0.0, 7.0]),
        ("chao66", 26, 64, [-0.5, 0.0], [0.5, 0.0]),
    ] {
        let v = all(&b.join("op").join(set), read_op);
        assert_eq!(v.len(), count, "{set}");
        let best = best_known_op(&b.join("op/results"), set).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(best.len(), count, "{set}: {best:?}");
        for i in &v {
            assert_eq!(i.kind, Kind::Op);
            assert_eq!(op_set_of(&i.name), Some(set));
            assert_eq!(i.size, npts, "{}", i.name);
            assert_eq!(i.data["start"], json!(start));
            assert_eq!(i.data["finish"], json!(finish));
            assert_eq!(i.data["r"], json!(POINT_RADIUS));
            assert_eq!(i.data["wmax"], json!(1.0));
            assert!(i.notes.is_empty(), "{:?}", i.notes);
            // the budget in the file name, the header and the logs agree
            let tmax = i.budget().unwrap_or(-1.0);
            let from_name: f64 = i
                .name
                .rsplit('_')
                .next()
                .and_then(|s| s.parse().ok())
                .unwrap_or(0.0);
            assert_eq!(tmax, from_name, "{}", i.name);
            assert!(
                best.contains_key(&(tmax as u32)),
                "{}: no best known",
                i.name
            );
            // the best known score cannot exceed the total score
            let total: f64 = i.data["sigma"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|x| x.as_f64())
                .sum();
            assert!(best[&(tmax as u32)] <= total, "{}", i.name);
        }
    }
}

#[test]
fn op_values_of_named_instances() {
    let b = benchmarks();
    let i = read_op(&b.join("op/chao64/chao_set_64_1_15.txt")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(i.name, "chao_set_64_1_15");
    assert_eq!(i.budget(), Some(15.0));
    assert_eq!(i.data["center"][0], json!([-1.0, -6.0]));
    assert_eq!(i.data["sigma"][0], json!(6.0));
    let j = read_op(&b.join("op/chao66/chao_set_66_1_005.txt")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(j.data["center"][0], json!([-7.0, -7.0]));
    assert_eq!(j.data["sigma"][0], json!(35.0));
    let mut keys: Vec<&String> = i
        .data
        .as_object()
        .map(|m| m.keys().collect())
        .unwrap_or_default();
    keys.sort();
    assert_eq!(
        keys,
        ["center", "finish", "r", "sigma", "start", "tmax", "wmax"]
    );
    // max over chao, schildeCGW, schildeGLS
    let b64 = best_known_op(&b.join("op/results"), "chao64").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(b64[&15], 96.0);
    assert_eq!(b64[&60], 1062.0); // schildeGLS beats chao's 1044
    assert_eq!(b64[&80], 1272.0); // chao and CGW beat GLS's 1260
    let b66 = best_known_op(&b.join("op/results"), "chao66").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(b66[&5], 10.0);
    assert_eq!(b66[&15], 120.0);
    assert_eq!(b66[&130], 1680.0);
    // the Tsiligirides sets are in the logs too, under their literal NAME
    let ts1 = best_known_op(&b.join("op/results"), "Tsiligirides Set 1")
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(ts1.len(), 18);
    assert_eq!(ts1[&5], 10.0);
    let e = best_known_op(&b.join("op/results"), "chao65").unwrap_err();
    assert!(e.message.contains("no results for the set `chao65`"), "{e}");
}

#[test]
fn every_ktsp_file_parses() {
    let b = benchmarks();
    let v = all(&b.join("ktsp"), read_ktsp);
    assert_eq!(v.len(), 15);
    for i in &v {
        assert_eq!(i.kind, Kind::Ktsp);
        let want = match &i.name[..13] {
            "Tsiligirides1" => 32,
            "Tsiligirides2" => 21,
            _ => 33,
        };
        assert_eq!(i.size, want, "{}", i.name);
        assert_eq!(i.data["points"].as_array().map(Vec::len), Some(want));
        assert_eq!(i.data["vmax"], json!(3.0));
        assert_eq!(i.data["amax"], json!(1.5));
        assert!(i.notes.is_empty(), "{:?}", i.notes);
        // a lower bound on any closed tour's time: the farthest pair there and back at vmax
        let pts: Vec<[f64; 2]> = i.data["points"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|p| [p[0].as_f64().unwrap_or(0.0), p[1].as_f64().unwrap_or(0.0)])
            .collect();
        let diam = pts
            .iter()
            .flat_map(|a| pts.iter().map(move |b| (a[0] - b[0]).hypot(a[1] - b[1])))
            .fold(0.0, f64::max);
        let tfmax = i.data["tfmax"].as_f64().unwrap_or(0.0);
        eprintln!(
            "{:20} K={:3} tfmax={tfmax:5} diameter={diam:.2}",
            i.name, i.size
        );
        assert!(tfmax > 2.0 * diam / 3.0, "{}: tfmax {tfmax}", i.name);
    }
    // the scale suffix scales coordinates: _400 = 16 x _025
    let a = read_ktsp(&b.join("ktsp/Tsiligirides2_025.txt")).unwrap_or_else(|e| panic!("{e}"));
    let c = read_ktsp(&b.join("ktsp/Tsiligirides2_400.txt")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(a.data["points"][1], json!([1.425, 2.85]));
    assert_eq!(a.data["points"][20], json!([1.25, 1.4]));
    let (x1, x2) = (
        a.data["points"][1][0].as_f64().unwrap_or(0.0),
        c.data["points"][1][0].as_f64().unwrap_or(0.0),
    );
    assert!(close(x2, 16.0 * x1), "{x1} {x2}");
    assert!(c.data["tfmax"].as_f64() > a.data["tfmax"].as_f64());
}

#[test]
fn data_json_round_trips() {
    let b = benchmarks();
    for i in [
        read_cetsp(&b.join("cetsp/RND/team2_200.txt")),
        read_op(&b.join("op/chao66/chao_set_66_1_130.txt")),
        read_ktsp(&b.join("ktsp/Tsiligirides3_100.txt")),
    ] {
        let i = i.unwrap_or_else(|e| panic!("{e}"));
        let text = i.data_json();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
        assert!(same_numbers(&v, &i.data), "{}", i.name);
        assert!(text.ends_with("}\n"));
    }
}
