//! Close-enough TSP search on the CETSP instances: per instance and time
//! cap, the close-enough length and the wall time of [`tour::search`].
//!
//! ```text
//! cargo run --release -p tgx-runtime --example tour_bench -- \
//!     [--dir DIR] [--best FILE] [--caps default,3,10] [--only a,b,...]
//! ```
//!
//! `DIR/<name>/data.json` holds `center` `[N][2]`, `radius` `[N]` and
//! `depot` `[2]`; `FILE` the best-known lengths (`name<TAB>length` lines).
//! A cap `default` runs [`SearchOptions::default`]; a number `T` runs with
//! unlimited kicks and a `T`-second cap.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use tgx_runtime::strategy::tour::{self, Instance, SearchOptions};

const NAMES: [&str; 26] = [
    "concentricCircles1",
    "rotatingDiamonds1",
    "bubbles1",
    "concentricCircles2",
    "rotatingDiamonds2",
    "bubbles2",
    "concentricCircles3",
    "bubbles3",
    "team1_100",
    "concentricCircles4",
    "rotatingDiamonds3",
    "concentricCircles5",
    "bubbles4",
    "chaoSingleDep",
    "team2_200",
    "bubbles5",
    "bubbles6",
    "team3_300",
    "rotatingDiamonds4",
    "bubbles7",
    "team4_400",
    "bubbles8",
    "team5_499",
    "team6_500",
    "bubbles9",
    "rotatingDiamonds5",
];

fn pair(v: &serde_json::Value) -> Option<[f64; 2]> {
    Some([v.get(0)?.as_f64()?, v.get(1)?.as_f64()?])
}

fn load(path: &std::path::Path) -> Option<Instance> {
    let text = std::fs::read_to_string(path).ok()?;
    let d: serde_json::Value = serde_json::from_str(&text).ok()?;
    let centers: Vec<[f64; 2]> = d["center"].as_array()?.iter().filter_map(pair).collect();
    let radius: Vec<f64> = d["radius"]
        .as_array()?
        .iter()
        .filter_map(|r| r.as_f64())
        .collect();
    let depot = pair(&d["depot"])?;
    Some(Instance::disks(depot, &centers, &radius))
}

fn main() {
    let mut dir = "/tmp/tgxc-bench/ce6/cetsp".to_string();
    let mut best_file = format!(
        "{}/../bench/data/cetsp/best-known-2D10.txt",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut caps = vec!["default".to_string(), "3".to_string()];
    let mut only: Option<Vec<String>> = None;
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut k = 0;
    while k < args.len() {
        let v = args.get(k + 1).cloned().unwrap_or_default();
        match args[k].as_str() {
            "--dir" => dir = v,
            "--best" => best_file = v,
            "--caps" => caps = v.split(',').map(str::to_string).collect(),
            "--only" => only = Some(v.split(',').map(str::to_string).collect()),
            other => {
                eprintln!("unknown argument {other}");
                std::process::exit(2);
            }
        }
        k += 2;
    }
    let best: HashMap<String, f64> = std::fs::read_to_string(&best_file)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            Some((it.next()?.to_string(), it.next()?.parse().ok()?))
        })
        .collect();
    println!("instance\tn\tbest\tcap\tlength\tgap%\tsecs\tinit_secs");
    for name in NAMES {
        if only.as_ref().is_some_and(|o| !o.iter().any(|x| x == name)) {
            continue;
        }
        let path = std::path::Path::new(&dir).join(name).join("data.json");
        let Some(inst) = load(&path) else {
            eprintln!("{name}: cannot read {}", path.display());
            continue;
        };
        let t = Instant::now();
        let init = tour::centre_order(&inst);
        let t_init = t.elapsed().as_secs_f64();
        let b = best.get(name).copied().unwrap_or(f64::NAN);
        for cap in &caps {
            let opts = if cap == "default" {
                SearchOptions::default()
            } else {
                SearchOptions {
                    kicks: usize::MAX / 2,
                    time_limit: Duration::from_secs_f64(cap.parse().unwrap_or(1.0)),
                    ..Default::default()
                }
            };
            let t = Instant::now();
            let tr = tour::search(&inst, &init, &opts);
            let secs = t.elapsed().as_secs_f64();
            // A valid tour: every city once, every waypoint in its disk,
            // the reported length the polyline's.
            let mut seen = tr.order.clone();
            seen.sort_unstable();
            let ok_order = seen == (0..inst.len()).collect::<Vec<_>>();
            let ok_points = tr
                .order
                .iter()
                .zip(&tr.waypoints)
                .all(|(&c, &w)| tgx_runtime::strategy::order::phi(&inst.cities[c], w) <= 1e-9);
            let mut pts = vec![inst.start];
            pts.extend(tr.waypoints.iter().copied());
            pts.push(inst.end);
            let ok_len = (tour::polyline_length(&pts) - tr.length).abs() <= 1e-9 * tr.length;
            if !(ok_order && ok_points && ok_len) {
                eprintln!(
                    "{name}: INVALID tour (order {ok_order}, points {ok_points}, length {ok_len})"
                );
            }
            println!(
                "{name}\t{}\t{b:.3}\t{cap}\t{:.3}\t{:+.2}\t{secs:.2}\t{t_init:.2}",
                inst.len(),
                tr.length,
                100.0 * (tr.length / b - 1.0)
            );
        }
    }
}
