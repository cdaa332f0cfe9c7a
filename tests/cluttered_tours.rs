//! The §6 problem (`examples/fast_cemtspfn_2.tgx`) on cluttered instances
//! this test generates itself, never seen by the solver's tuning: elliptic
//! cities with dwells in [0.1, 2] s among many elliptic zones, half of them
//! overlapping another zone, some touching cities. Each must end converged
//! and verified (exit 0) with a `tf` below what a route that stops at every
//! city centre, on paths 1.5 times the straight lines, would take: before
//! phases held only the zones near their route (runtime/src/strategy/
//! zones.rs) such instances ended unverified or with `tf` at hundreds of
//! seconds (bench/results/fcemtspfn_family.md).

use std::path::PathBuf;
use std::process::Command;

/// A small deterministic generator (64-bit LCG, high bits).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

struct Instance {
    centers: Vec<[f64; 2]>,
    tau: Vec<f64>,
    depot: [f64; 2],
    json: serde_json::Value,
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The cities' shape and dwell.
#[derive(Clone, Copy)]
enum Cities {
    /// Semi-axes 0.25–0.6, aspect 0.5–1, dwell 0.1–2 s.
    Mixed,
    /// Long and narrow (semi-axes 0.35–0.5, aspect 0.4–0.6), dwell
    /// 1.6–2 s: the vehicle sweeps along the city during its dwell and
    /// between nodes bulges out of it.
    Narrow,
}

/// `n` cities and `m` zones in a 10 × 10 square.
fn generate(seed: u64, n: usize, m: usize, kind: Cities) -> Instance {
    let mut r = Lcg(seed);
    let depot = [r.range(1.0, 9.0), r.range(1.0, 9.0)];
    let mut centers: Vec<[f64; 2]> = Vec::new();
    while centers.len() < n {
        let c = [r.range(0.5, 9.5), r.range(0.5, 9.5)];
        if dist(c, depot) > 1.2 && centers.iter().all(|&o| dist(o, c) > 1.2) {
            centers.push(c);
        }
    }
    let (size, aspect, dwell) = match kind {
        Cities::Mixed => ((0.25, 0.6), (0.5, 1.0), (0.1, 2.0)),
        Cities::Narrow => ((0.35, 0.5), (0.4, 0.6), (1.6, 2.0)),
    };
    let axes: Vec<[f64; 2]> = (0..n)
        .map(|_| {
            let a = r.range(size.0, size.1);
            [a, r.range(aspect.0, aspect.1) * a]
        })
        .collect();
    let angle: Vec<f64> = (0..n).map(|_| r.range(0.0, std::f64::consts::PI)).collect();
    let tau: Vec<f64> = (0..n).map(|_| r.range(dwell.0, dwell.1)).collect();
    let (mut oc, mut oa): (Vec<[f64; 2]>, Vec<[f64; 2]>) = (Vec::new(), Vec::new());
    let mut tries = 0;
    while oc.len() < m && tries < 100_000 {
        tries += 1;
        let a = r.range(0.3, 0.9);
        let ax = [a, r.range(0.4, 1.0) * a];
        // Every other zone next to an earlier one, so that they overlap.
        let c = match oc.last() {
            Some(&p) if oc.len() % 2 == 1 => {
                let th = r.range(0.0, std::f64::consts::TAU);
                [p[0] + 0.8 * a * th.cos(), p[1] + 0.8 * a * th.sin()]
            }
            _ => [r.range(0.0, 10.0), r.range(0.0, 10.0)],
        };
        // The depot and every city centre stay free (a zone may touch a
        // city, not cover its centre).
        if dist(c, depot) > a + 0.5 && centers.iter().all(|&q| dist(q, c) > a + 0.05) {
            oc.push(c);
            oa.push(ax);
        }
    }
    let oang: Vec<f64> = (0..oc.len())
        .map(|_| r.range(0.0, std::f64::consts::PI))
        .collect();
    let json = serde_json::json!({
        "center": centers, "axes": axes, "angle": angle, "tau": tau,
        "obs_center": oc, "obs_axes": oa, "obs_angle": oang,
        "depot": depot, "vmax": 1.0, "umax": 1.0,
    });
    Instance {
        centers,
        tau,
        depot,
        json,
    }
}

/// Rest-to-rest time over a straight distance `d` with speed and
/// acceleration limits 1.
fn stop_to_stop(d: f64) -> f64 {
    if d >= 1.0 {
        d + 1.0
    } else {
        2.0 * d.sqrt()
    }
}

fn solve(name: &str, inst: &Instance) -> serde_json::Value {
    let dir = std::env::temp_dir().join(format!("tgxc-cluttered-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let data = dir.join("data.json");
    std::fs::write(&data, inst.json.to_string()).expect("write data");
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let o = Command::new(env!("CARGO_BIN_EXE_tgxc"))
        .arg("solve")
        .arg(root.join("examples/fast_cemtspfn_2.tgx"))
        .arg("--data")
        .arg(&data)
        .arg("--out")
        .arg(dir.join("out"))
        .arg("--quiet")
        .output()
        .expect("run tgxc");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{name}: stdout {} stderr {}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(dir.join("out/solution.json")).expect("solution.json");
    serde_json::from_str(&text).expect("solution.json parses")
}

fn check(seed: u64, n: usize, m: usize, kind: Cities) {
    let inst = generate(seed, n, m, kind);
    let zones = inst.json["obs_center"].as_array().map_or(0, Vec::len);
    assert!(zones >= m / 2, "the generator placed only {zones} zones");
    let tag = match kind {
        Cities::Mixed => "",
        Cities::Narrow => "_narrow",
    };
    let name = format!("s{seed}_n{n}_z{zones}{tag}");
    let v = solve(&name, &inst);
    assert_eq!(v["verified"], true, "{name}");
    assert_eq!(v["status"], "optimal", "{name}");
    let tf = v["objective"].as_f64().expect("objective");
    let order: Vec<usize> = v["order"]
        .as_array()
        .expect("order")
        .iter()
        .map(|c| c.as_u64().expect("city index") as usize - 1)
        .collect();
    assert_eq!(order.len(), n, "{name}: every city visited once");
    let mut stops = vec![inst.depot];
    stops.extend(order.iter().map(|&c| inst.centers[c]));
    stops.push(inst.depot);
    let bound: f64 = inst.tau.iter().sum::<f64>()
        + stops
            .windows(2)
            .map(|w| stop_to_stop(1.5 * dist(w[0], w[1])))
            .sum::<f64>();
    assert!(
        tf < bound,
        "{name}: tf {tf} above the stop-at-every-centre bound {bound}"
    );
    eprintln!("{name}: tf {tf:.4}, bound {bound:.4}");
    // No travel phase has intervals longer than twice the default step
    // (0.25 s): a phase stretched over a mesh sized from the guess had
    // 0.67 s intervals, and its route cut through two overlapping zones
    // between nodes where no margin could hold it (runtime/src/strategy/
    // sequenced/mod.rs, `SequencedModel::cap_durations`).
    let phases = v["discrete"]["phases"].as_array().expect("discrete phases");
    for (k, ph) in phases.iter().enumerate().step_by(2) {
        let t: Vec<f64> = ph["t"]
            .as_array()
            .expect("t")
            .iter()
            .map(|x| x.as_f64().expect("time"))
            .collect();
        let h = t.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
        assert!(
            h <= 2.0 * 0.25 + 1e-9,
            "{name}: travel phase {k} has a {h} s interval"
        );
    }
    let dwell: f64 = inst.tau.iter().sum();
    assert!(tf > dwell, "{name}: tf {tf} below the total dwell {dwell}");
}

#[test]
fn ten_cities_among_twenty_zones() {
    check(11, 10, 20, Cities::Mixed);
}

#[test]
fn eight_cities_among_sixteen_zones() {
    check(23, 8, 16, Cities::Mixed);
}

#[test]
fn twelve_cities_among_twenty_four_zones() {
    check(37, 12, 24, Cities::Mixed);
}

/// Long dwells in long, narrow cities: the dwell rows hold the nodes
/// inside, the route between them leaves the city, and `T[C[i]]` falls
/// short. The repair tightens only the members that left, by the depth of
/// the excursion (runtime/src/strategy/margins.rs `dwell_excursions`);
/// a global margin multiplied per failing dwell once pushed every dwell to
/// its city's centre (n160_z24: 460 -> 710, unverified).
#[test]
fn fourteen_narrow_cities_with_long_dwells() {
    check(41, 14, 10, Cities::Narrow);
}
