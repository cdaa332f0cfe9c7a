//! Catalog examples and a benchmark subset solved end to end by `tgxc
//! solve` and judged by the exact verifier (issues 5 and 6).
//!
//! Each test asserts the exit code 0 (verified) and the objective against
//! an exact optimum where one is known (the OP example by enumeration, the
//! Chao budget and rotatingDiamonds1 by their published best values), or
//! against the value this code reaches today as a regression bound where
//! none is published (fastCEMTSPFN, KTSP example). Catalog models that do
//! not verify yet are listed in the README ("Known gaps").

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tgxc-catalog-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Runs `tgxc solve` and returns the parsed solution.json after asserting
/// the exit code 0 (a verified solution).
fn solve_verified(model: &Path, data: &Path, out: &Path) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_tgxc"))
        .arg("solve")
        .arg(model)
        .arg("--data")
        .arg(data)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .output()
        .expect("run tgxc");
    let text = std::fs::read_to_string(out.join("solution.json")).unwrap_or_default();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}: stderr {}\nstdout {}",
        model.display(),
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout)
    );
    let v: serde_json::Value = serde_json::from_str(&text).expect("solution.json parses");
    assert_eq!(v["verified"], true);
    // Every functional's exact value holds its bound.
    for f in v["functionals"].as_array().expect("functionals") {
        assert_eq!(f["holds"], true, "{f}");
    }
    v
}

fn example(name: &str) -> serde_json::Value {
    example_with(name, name)
}

fn example_with(name: &str, data: &str) -> serde_json::Value {
    let out = tmp(name);
    solve_verified(
        &root().join(format!("examples/{name}.tgx")),
        &root().join(format!("examples/data/{data}.json")),
        &out,
    )
}

fn benchmark(model: &str, kind: &str, file: &str) -> serde_json::Value {
    let out = tmp(&file.replace('/', "_"));
    let data = out.join("data.json");
    let bench = std::env::var("TGX_BENCHMARKS")
        .map(PathBuf::from)
        .unwrap_or_else(|_| root().join("bench/data"));
    let o = Command::new(env!("CARGO_BIN_EXE_tgxc"))
        .arg("convert")
        .arg(bench.join(file))
        .args(["--kind", kind, "-o"])
        .arg(&data)
        .output()
        .expect("run tgxc convert");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    solve_verified(&root().join(model), &data, &out.join("run"))
}

fn objective(v: &serde_json::Value) -> f64 {
    v["objective"].as_f64().expect("objective")
}

/// The paper's §6 problem (ℓ2 bounds, 11 ellipses, 2 obstacles, one
/// overlapping a city): no published optimum; 32.882 is today's value
/// (CasADi + IPOPT on the same phased problem: see bench/results/phased.md).
#[test]
fn fast_cemtspfn_2_verifies() {
    let v = example("fast_cemtspfn_2");
    let tf = objective(&v);
    assert!(tf <= 33.2, "tf = {tf}");
    assert_eq!(v["order"].as_array().map(Vec::len), Some(11));
}

/// ℓ∞ bounds on the same kind of data.
#[test]
fn fast_cemtspfn_1_verifies() {
    let v = example("fast_cemtspfn_1");
    let tf = objective(&v);
    assert!(tf <= 29.9, "tf = {tf}");
}

/// The §6 problem among many overlapping zones (bench/gen_fcemtspfn.py):
/// 11 cities among 26 zones and 20 among 24. The reference pipeline
/// (bench/compare_phased.py: visibility graph, LKH-3, CasADi + IPOPT,
/// local search) reaches 34.0061 and 58.8299; before each phase held only
/// the zones near its route (strategy/zones.rs) tgxc ended at 34.9951 after
/// 33 s and at 66.9856 after 42 s (or not verified at all), the interior
/// point drifting to the `tf` bound 1000 on its first barrier problems.
fn family(file: &str) -> serde_json::Value {
    let out = tmp(file);
    solve_verified(
        &root().join("examples/fast_cemtspfn_2.tgx"),
        &root().join("bench/data/fcemtspfn_family").join(file),
        &out,
    )
}

#[test]
fn fast_cemtspfn_2_among_26_zones_verifies_near_the_reference() {
    let v = family("n11_z26_s2.json");
    let tf = objective(&v);
    assert!(tf <= 34.95, "tf = {tf}");
    // The interior point's answer only needs margins: no SQP second
    // opinion is spent on it.
    let fallback = &v["solver"]["timings"]["fallback"];
    assert!(fallback.is_null(), "SQP fallback ran: {fallback}");
}

#[test]
fn fast_cemtspfn_2_among_24_zones_verifies_near_the_reference() {
    let v = family("n20_z24_s4.json");
    let tf = objective(&v);
    assert!(tf <= 59.7, "tf = {tf}");
}

/// Orienteering example: 48.1 is the exact optimum (enumeration of all
/// subsets with an exact open-path DP; the next best subset scores 47.2).
#[test]
fn op_example_reaches_the_exact_optimum() {
    let v = example("op");
    let score = objective(&v);
    assert!((score - 48.1).abs() < 1e-6, "score {score}");
}

/// Orienteering with neighbourhoods: every score is earned (their sum is
/// 56.6, the most there is) with each city's return at least its `rmin`
/// in the exact replay. Before thresholds were read off the objective the
/// route passed through every city and scored 21.4.
#[test]
fn op_with_neighbourhoods_earns_every_score() {
    let v = example("op_nbd");
    assert!((objective(&v) - 56.6).abs() < 1e-9, "{}", objective(&v));
    for f in v["functionals"].as_array().expect("functionals") {
        let r = f["value"].as_f64().expect("value");
        assert!(r >= 0.2, "{}: {r} below rmin 0.2", f["name"]);
    }
}

/// Kinematic TSP example (double integrator, ‖v‖ ≤ 3, ‖a‖ ≤ 1.5).
#[test]
fn ktsp_example_verifies() {
    let v = example("ktsp");
    let tf = objective(&v);
    assert!(tf <= 12.7, "tf = {tf}");
}

/// CETSP in its smooth minimum-time form on the example data.
#[test]
fn cetsp_time_example_verifies() {
    let v = example("cetsp_time");
    let tf = objective(&v);
    assert!(tf <= 27.85, "tour length {tf}");
}

/// Issue 6 CI subset: rotatingDiamonds1 within 1% of its best known
/// 32.389 and verified.
#[test]
fn rotating_diamonds_1_within_one_percent() {
    let v = benchmark(
        "examples/cetsp_time.tgx",
        "cetsp",
        "cetsp/2D/rotatingDiamonds1.txt",
    );
    let len = objective(&v);
    let best = 32.389_019_832_526_2;
    assert!(len <= best * 1.01, "tour length {len} vs best known {best}");
    // Not below the best known by more than the verifier's tolerance.
    assert!(
        len >= best - 1e-3,
        "tour length {len} below the best known {best}"
    );
}

/// Issue 6 CI subset: a Chao 64 budget at its best known score (96 for
/// budget 15, every published method) without violating the budget.
#[test]
fn chao_64_budget_15_reaches_the_best_known_score() {
    let v = benchmark("examples/op.tgx", "op", "op/chao64/chao_set_64_1_15.txt");
    let score = objective(&v);
    assert!((score - 96.0).abs() < 1e-6, "score {score}");
    let tf = v["tf"].as_f64().unwrap() - v["t0"].as_f64().unwrap();
    assert!(tf <= 15.0 + 1e-6, "budget used {tf} > 15");
}

/// Issue 6 CI subset: a 32-point kinematic TSP instance (Tsiligirides 1,
/// ‖v‖ ≤ 3, ‖a‖ ≤ 1.5) verified. Checked here as well: the speed and
/// acceleration limits on the samples, and tf against the lower bound of
/// its own order (straight legs between the points' disks at top speed);
/// 27.589 is today's value.
#[test]
fn ktsp_tsiligirides_1_025_verifies() {
    let v = benchmark("examples/ktsp.tgx", "ktsp", "ktsp/Tsiligirides1_025.txt");
    let tf = objective(&v);
    let tr = &v["trajectory"];
    let col = |k: &str, n: &str| -> Vec<f64> {
        tr[k][n]
            .as_array()
            .unwrap_or_else(|| panic!("{k}.{n}"))
            .iter()
            .map(|x| x.as_f64().unwrap_or(f64::NAN))
            .collect()
    };
    let (vx, vy) = (col("states", "v[1]"), col("states", "v[2]"));
    let (ax, ay) = (col("controls", "a[1]"), col("controls", "a[2]"));
    let vmax = vx
        .iter()
        .zip(&vy)
        .map(|(a, b)| a.hypot(*b))
        .fold(0.0, f64::max);
    let amax = ax
        .iter()
        .zip(&ay)
        .map(|(a, b)| a.hypot(*b))
        .fold(0.0, f64::max);
    assert!(vmax <= 3.0 + 1e-5, "speed {vmax}");
    assert!(amax <= 1.5 + 1e-5, "acceleration {amax}");
    // Points of the instance in visiting order (1-based indices).
    let data: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(std::env::temp_dir().join(format!(
            "tgxc-catalog-{}-ktsp_Tsiligirides1_025.txt/data.json",
            std::process::id()
        )))
        .expect("data"),
    )
    .expect("json");
    let pts: Vec<[f64; 2]> = data["points"]
        .as_array()
        .expect("points")
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect();
    let r = data["r"].as_f64().unwrap_or(0.01);
    let order: Vec<usize> = v["order"]
        .as_array()
        .expect("order")
        .iter()
        .map(|i| i.as_u64().unwrap() as usize - 1)
        .collect();
    assert_eq!(order.len(), pts.len());
    let legs: f64 = (0..order.len())
        .map(|k| {
            let (a, b) = (pts[order[k]], pts[order[(k + 1) % order.len()]]);
            ((a[0] - b[0]).hypot(a[1] - b[1]) - 2.0 * r).max(0.0)
        })
        .sum();
    assert!(
        tf >= legs / 3.0 - 1e-6,
        "tf {tf} below its order's bound {}",
        legs / 3.0
    );
    assert!(tf <= 27.8, "tf = {tf}");
}

/// Fast TSP with dwell times in square (polygon) cities, ‖w‖∞ ≤ 1. Exact
/// lower bound over all orders: dwells are disjoint in time and between two
/// of them the vehicle crosses at least the l∞ gap of the two boxes, so tf
/// ≥ Σ tau + min over cyclic orders of Σ gaps = 4.11 + 15.5 = 19.61
/// (enumerated over the 120 orders in Python); 20.631 is today's value.
#[test]
fn fast_tsp_dwell_verifies() {
    let v = example("fast_tsp_dwell");
    let tf = objective(&v);
    assert!((19.61..=20.64).contains(&tf), "tf = {tf}");
    assert_eq!(v["order"].as_array().map(Vec::len), Some(6));
}

/// Moving disks with time windows, an annulus forbidden: every visit must
/// fall inside its window (the verifier checks T with the window).
#[test]
fn dynamic_tsp_verifies() {
    let v = example("dynamic_tsp");
    let tf = objective(&v);
    // The dwell times alone take 2.5; today's value is 24.481.
    assert!((2.5..=24.5).contains(&tf), "tf = {tf}");
    for visit in v["visits"].as_array().expect("visits") {
        let (a, b) = (
            visit["enter"].as_f64().unwrap(),
            visit["exit"].as_f64().unwrap(),
        );
        assert!(b - a >= 0.5 - 1e-6, "{visit}");
    }
}

/// Unicycle at constant speed 1 whose label is a camera footprint 0.5
/// ahead (an explicit connexion with a heading state).
#[test]
fn unicycle_camera_verifies() {
    let v = example("unicycle_camera");
    let tf = objective(&v);
    // Six dwells of 0.5; today's value is 30.886.
    assert!((3.0..=30.9).contains(&tf), "tf = {tf}");
    // Constant speed: the sampled states move at V = 1 along the route.
    let t = v["trajectory"]["t"].as_array().unwrap();
    let x = v["trajectory"]["states"]["x"].as_array().unwrap();
    let y = v["trajectory"]["states"]["y"].as_array().unwrap();
    let f = |a: &serde_json::Value| a.as_f64().unwrap();
    let mut length = 0.0;
    for k in 1..t.len() {
        length += (f(&x[k]) - f(&x[k - 1])).hypot(f(&y[k]) - f(&y[k - 1]));
    }
    let duration = f(&t[t.len() - 1]) - f(&t[0]);
    assert!(
        (length / duration - 1.0).abs() < 1e-2,
        "speed {}",
        length / duration
    );
}

/// Electric vehicle with an implicit connexion, a battery functional
/// (∫E ≥ 20) and the hybrid time/energy cost; 8.8408 is today's value.
#[test]
fn battery_verifies() {
    let v = example("battery");
    let j = objective(&v);
    assert!(j <= 8.85, "J = {j}");
    // J ≥ alpha·(dwells) + price·(smallest charge): 0.5·1.5 + 0.05·10.
    assert!(j >= 0.5 * 1.5 + 0.05 * 10.0, "J = {j}");
    let e = v["trajectory"]["states"]["E"].as_array().unwrap();
    assert!(e.iter().all(|x| x.as_f64().unwrap() >= -1e-9));
}

/// Order moves (`--improve`): within a 2 s budget on fast_tsp_dwell
/// (0.1 s per solve) neighbouring orders are re-solved, the answer stays
/// verified, and it is never worse than the first route (20.631).
#[test]
fn order_moves_keep_a_verified_route_no_worse_than_the_first() {
    let out = tmp("improve");
    let o = Command::new(env!("CARGO_BIN_EXE_tgxc"))
        .arg("solve")
        .arg(root().join("examples/fast_tsp_dwell.tgx"))
        .arg("--data")
        .arg(root().join("examples/data/fast_tsp_dwell.json"))
        .arg("--out")
        .arg(&out)
        .args(["--improve", "2"])
        .output()
        .expect("run tgxc");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{stdout}");
    let line = stdout
        .lines()
        .find(|l| l.contains("neighbouring order(s) re-solved"))
        .unwrap_or_else(|| panic!("no order-move summary in {stdout}"));
    let tried: usize = line
        .split_whitespace()
        .nth(2)
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    assert!(tried >= 1, "{line}");
    let v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("solution.json")).expect("solution.json"),
    )
    .expect("json");
    assert_eq!(v["verified"], true);
    let tf = objective(&v);
    assert!((19.61..=20.6309).contains(&tf), "tf = {tf}");
}
