//! `tgxc solve` end to end: exit codes, solution files, exact optimum.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn solve(model: &str, data: &str, out: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec!["--quiet"];
    args.extend_from_slice(extra);
    solve_loud(model, data, out, &args)
}

/// [`solve`] without `--quiet`: the summary and detail lines on stdout.
fn solve_loud(model: &str, data: &str, out: &Path, extra: &[&str]) -> (i32, String, String) {
    let dir = root().join("tests/models/solve");
    let o = Command::new(env!("CARGO_BIN_EXE_tgxc"))
        .arg("solve")
        .arg(dir.join(model))
        .arg("--data")
        .arg(dir.join(data))
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("run tgxc");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tgxc-solve-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn one_city_dwell_is_solved_verified_and_written() {
    let out = tmp("one");
    let (code, _, err) = solve("dwell.tgx", "one.json", &out, &[]);
    assert_eq!(code, 0, "stderr: {err}");
    let text = std::fs::read_to_string(out.join("solution.json")).unwrap();
    // Strict JSON has no NaN or infinity: parsing is the check.
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(v["objective"].is_f64() && v["t0"].is_f64());
    assert_eq!(v["status"], "optimal");
    assert_eq!(v["verified"], true);
    assert_eq!(v["strategy"], "sequenced");
    assert_eq!(v["order"], serde_json::json!([1]));
    let tf = v["tf"].as_f64().unwrap();
    // Exact optimum 4 (the dwell margin costs a little).
    assert!((tf - 4.0).abs() < 2e-3, "tf = {tf}");
    assert!(tf >= 4.0 - 1e-6, "tf = {tf} below the exact optimum");
    let t = v["trajectory"]["t"].as_array().unwrap();
    assert!(t.len() >= 1000);
    assert_eq!(
        v["trajectory"]["states"]["x1"].as_array().unwrap().len(),
        t.len()
    );
    assert_eq!(
        v["trajectory"]["controls"]["w2"].as_array().unwrap().len(),
        t.len()
    );
    let visits = v["visits"].as_array().unwrap();
    assert_eq!(visits.len(), 1);
    let dwell = visits[0]["exit"].as_f64().unwrap() - visits[0]["enter"].as_f64().unwrap();
    assert!(dwell >= 1.0 - 1e-6, "dwell {dwell}");
    let f = &v["functionals"][0];
    assert_eq!(f["holds"], true);
    assert!(f["value"].as_f64().unwrap() >= 1.0 - 1e-6);
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(
        csv.starts_with("t,x1,x2,w1,w2,"),
        "{}",
        &csv[..40.min(csv.len())]
    );
    assert_eq!(csv.lines().count(), t.len() + 1);
    let svg = std::fs::read_to_string(out.join("route.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("<polyline"));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn two_cities_with_both_strategies() {
    // The direct strategy is slow here: a short time limit must still end
    // with an honest status and the files written.
    for (strategy, limit) in [("sequenced", "60"), ("direct", "2")] {
        let out = tmp(strategy);
        let (code, _, err) = solve(
            "dwell.tgx",
            "two.json",
            &out,
            &[
                "--strategy",
                strategy,
                "--step",
                "0.05",
                "--time-limit",
                limit,
            ],
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap())
                .unwrap();
        // 0 when converged and verified, 5 when verified at a limit, 3
        // otherwise: the code and the file must agree.
        assert_eq!(
            matches!(code, 0 | 5),
            v["verified"] == true,
            "{strategy}: {err}"
        );
        let converged = v["status"] == "optimal" || v["status"] == "acceptable";
        assert_eq!(
            code == 0,
            converged && v["verified"] == true,
            "{strategy}: {err}"
        );
        assert_eq!(v["strategy"], strategy);
        if strategy == "sequenced" {
            assert_eq!(code, 0, "{strategy}: {err}");
            // With |w_i| <= 1 the vehicle moves diagonally at sqrt(2) and
            // may move during a dwell; the sequenced optimum is 7.5 (a
            // generous bracket guards against a wrong local answer).
            let tf = v["tf"].as_f64().unwrap();
            assert!(tf > 6.5 && tf < 8.0, "tf = {tf}");
            assert_eq!(v["order"], serde_json::json!([1, 2]));
        }
        let _ = std::fs::remove_dir_all(&out);
    }
}

/// A dwell longer than its city's window, and a window that opens 0.5 s
/// before the horizon's end for a 1 s dwell (once an "empty bounds" error
/// of the NLP): both said before solving, naming the data.
#[test]
fn a_dwell_its_window_cannot_hold_is_infeasible_before_solving() {
    for (data, says) in [
        (
            "window_too_short.json",
            "time window of C[1] is [1, 2.5], only 1.5 long",
        ),
        (
            "window_after_horizon.json",
            "the time window of C[1] is [49.5, 60] and the horizon is [0, 50]: 0.5 of the window lies inside it",
        ),
    ] {
        let out = tmp(data);
        let (code, _, err) = solve("dwell.tgx", data, &out, &[]);
        assert_eq!(code, 3, "{data}: {err}");
        assert!(
            err.contains("infeasible before solving") && err.contains(says),
            "{data}: {err}"
        );
        assert!(!out.join("solution.json").exists(), "{data}");
    }
}

#[test]
fn data_of_the_wrong_shape_is_an_error_naming_the_item() {
    let out = tmp("shape");
    let (code, _, err) = solve("dwell.tgx", "bad_shape.json", &out, &[]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("center"), "{err}");
    assert!(!out.join("solution.json").exists());
}

/// `tgxc solve` of a model in `tests/models/solve` with data from
/// `examples/data` or this directory, timed.
fn solve_timed(model: &Path, data: &Path, out: &Path) -> (i32, String, f64) {
    solve_with(model, data, out, &[])
}

/// [`solve_timed`] with further options.
fn solve_with(model: &Path, data: &Path, out: &Path, extra: &[&str]) -> (i32, String, f64) {
    let t = std::time::Instant::now();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tgxc"));
    cmd.arg("solve")
        .arg(model)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(extra);
    if !data.as_os_str().is_empty() {
        cmd.arg("--data").arg(data);
    }
    let o = cmd.output().expect("run tgxc");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        t.elapsed().as_secs_f64(),
    )
}

#[test]
fn presolve_names_a_depot_inside_a_forbidden_zone_at_once() {
    let out = tmp("depot-in-zone");
    let (code, err, secs) = solve_timed(
        &root().join("examples/fast_cemtspfn_2.tgx"),
        &root().join("tests/models/solve/fc2_depot_in_zone.json"),
        &out,
    );
    assert_eq!(code, 3, "{err}");
    assert!(
        err.contains("infeasible before solving: the start point (4.34, 2.61) lies inside the forbidden set F[2]"),
        "{err}"
    );
    assert!(secs < 10.0, "{secs} s");
    assert!(!out.join("solution.json").exists());
}

#[test]
fn presolve_adds_the_dwells_of_disjoint_cities() {
    // 11 disjoint cities with a dwell of 95 each: 1045 > the horizon 1000.
    let out = tmp("long-dwells");
    let (code, err, secs) = solve_timed(
        &root().join("examples/fast_cemtspfn_2.tgx"),
        &root().join("tests/models/solve/fc2_long_dwells.json"),
        &out,
    );
    assert_eq!(code, 3, "{err}");
    assert!(
        err.contains("the dwell times of 11 pairwise-disjoint cities (")
            && err.contains("add up to 1045, more than the time horizon's largest length 1000"),
        "{err}"
    );
    assert!(secs < 10.0, "{secs} s");
}

#[test]
fn an_unbounded_objective_is_reported_as_diverging_with_exit_6() {
    // No data file: the model needs none.
    let out = tmp("unbounded");
    let (code, err, _) = solve_timed(
        &root().join("tests/models/solve/unbounded.tgx"),
        Path::new(""),
        &out,
    );
    assert_eq!(code, 6, "{err}");
    assert!(err.contains("unbounded: the objective diverges"), "{err}");
    // The best iterate is still written, with its honest status.
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap()).unwrap();
    assert_ne!(v["status"], "optimal");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_given_order_is_solved_and_a_bad_name_is_a_usage_error() {
    let out = tmp("order");
    let (code, _, err) = solve("dwell.tgx", "two.json", &out, &["--order", "C[2], C[1]"]);
    assert_eq!(code, 0, "{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap()).unwrap();
    // The order as member indices.
    let order: Vec<i64> = s["order"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|v| v.as_i64())
        .collect();
    assert_eq!(order, [2, 1]);
    let out = tmp("order-bad");
    let (code, _, err) = solve("dwell.tgx", "two.json", &out, &["--order", "C[7]"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--order: no city member `C[7]`"), "{err}");
}

#[test]
fn a_clockwise_polygon_from_data_warns_and_is_visited() {
    let out = tmp("cw-polygon");
    let (code, _, err) = solve("polygons.tgx", "cw_polygons.json", &out, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("warning[W0154]: the vertices of the polygon of `P[2]` are clockwise; they are used in reverse order"), "{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap()).unwrap();
    // Both triangles touched at their apexes (4, 0) and (-4, 0), 0.5 s each.
    let tf = s["objective"].as_f64().unwrap();
    assert!((tf - 17.0).abs() < 2e-3, "tf = {tf}");
}

#[test]
fn solution_json_and_the_log_say_where_the_time_went() {
    let out = tmp("timings");
    let (code, stdout, err) =
        solve_loud("dwell.tgx", "two.json", &out, &["--log", "--improve", "0"]);
    assert_eq!(code, 0, "{err}");
    let line = stdout
        .lines()
        .find(|l| l.starts_with("time: "))
        .unwrap_or_else(|| panic!("no time line in {stdout}"));
    for w in ["orders ", "guess ", "nlp ", "verify ", "write ", "other "] {
        assert!(line.contains(w), "{w} missing: {line}");
    }
    let text = std::fs::read_to_string(out.join("solution.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["strategy"], "sequenced");
    let solver = &v["solver"];
    let t = solver["timings"].as_object().expect("solver.timings");
    let mut sum = 0.0;
    for (k, e) in t {
        let s = e["seconds"].as_f64().unwrap_or(-1.0);
        assert!(s >= 0.0, "{k}: {e}");
        assert!(e["count"].as_u64().is_some_and(|n| n >= 1), "{k}: {e}");
        sum += s;
    }
    for k in ["presolve", "orders", "guess", "nlp", "verify"] {
        assert!(t.contains_key(k), "no {k} in timings {:?}", t.keys());
    }
    assert!(!t.contains_key("write") && !t.contains_key("improve"));
    let stages = solver["stages"].as_array().unwrap().len() as u64;
    let solves = |k: &str| t.get(k).and_then(|e| e["count"].as_u64()).unwrap_or(0);
    assert_eq!(solves("nlp") + solves("repair"), stages);
    let wall = solver["wall_s"].as_f64().unwrap();
    assert!(sum <= wall + 1e-9, "timings sum {sum} > wall {wall}");
    let _ = std::fs::remove_dir_all(&out);
}

/// Without `--improve`, two visits get the default order moves: a budget
/// of NLP iterations, said in the log and timed in `solution.json`; with
/// `--order` they do not run.
#[test]
fn default_order_moves_run_within_an_iteration_budget() {
    // Not `--quiet`: the order-moves line is one of the detail lines.
    let loud = |out: &Path, extra: &[&str]| {
        let (code, stdout, err) = solve_loud("dwell.tgx", "two.json", out, extra);
        assert_eq!(code, 0, "{err}");
        stdout
    };
    let out = tmp("default-moves");
    let stdout = loud(&out, &[]);
    let line = stdout
        .lines()
        .find(|l| l.starts_with("order moves: ") && l.contains("re-solved"))
        .unwrap_or_else(|| panic!("no order-moves line in {stdout}"));
    assert!(
        line.contains("of a default budget of 200 NLP iterations"),
        "{line}"
    );
    assert!(line.contains("stopped: "), "{line}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap()).unwrap();
    assert!(v["solver"]["timings"]["improve"]["count"].as_u64() == Some(1));
    let out2 = tmp("default-moves-order");
    let stdout = loud(&out2, &["--order", "C[2],C[1]"]);
    assert!(!stdout.contains("order moves"), "{stdout}");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&out2);
}

#[test]
fn a_second_scheme_stopped_at_its_limit_does_not_replace_a_converged_answer() {
    // Minimum time x'' = -x + u from (2, 0) to rest: tf = pi. The default
    // (piecewise-constant, then a Hermite-Simpson re-solve) converged at
    // 3.14175; the re-solve stopped at its iteration limit at 3.14037,
    // below the optimum, and replaced it (exit 5).
    let v = solve_model_verified("harmonic_min_time.tgx");
    assert_eq!(v["status"], "optimal");
    let tf = v["objective"].as_f64().expect("objective");
    let pi = std::f64::consts::PI;
    assert!(tf >= pi - 1e-9, "{tf} below the optimum pi");
    assert!(tf < pi * (1.0 + 1e-4), "{tf} more than 1e-4 above pi");
}

#[test]
fn a_forbidden_ball_on_the_straight_route_in_3d_is_flown_around() {
    // From the origin to (0, 0, 10) around the ball of radius 2 at
    // (0, 0, 5): 2 sqrt(21) + 2 (pi - 2 acos(0.4)) = 10.8112 (tangents and
    // the arc). The guess flew straight through the ball's centre, a saddle
    // of the NLP, and the answer ended infeasible (exit 3); legs now go
    // around forbidden cells (runtime/src/strategy/space.rs `detour`).
    let v = solve_model_verified("ball_on_the_axis_3d.tgx");
    let tf = v["objective"].as_f64().expect("objective");
    let opt = 2.0 * 21f64.sqrt() + 2.0 * (std::f64::consts::PI - 2.0 * 0.4f64.acos());
    assert!(tf >= opt - 1e-6, "{tf} below the optimum {opt}");
    assert!(tf < opt * (1.0 + 1e-3), "{tf} more than 1e-3 above {opt}");
}

#[test]
fn the_direct_strategy_answers_with_its_best_verified_stage() {
    let out = tmp("split-dwell-direct");
    let (code, err, _) = solve_with(
        &root().join("tests/models/solve/split_dwell_line.tgx"),
        Path::new(""),
        &out,
        &["--strategy", "direct"],
    );
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    let j = v["objective"].as_f64().expect("objective");
    assert!(j >= 9.5 - 1e-6, "{j} below the optimum 9.5");
    assert!(j < 9.5 * 1.001, "{j} more than 0.1 % above 9.5");
}

#[test]
fn set_algebra_whose_first_cell_is_empty_solves_in_1d_and_3d() {
    // The guess skipped empty cells and numbered the rest; the dwell rows
    // counted all of them, so the visit was held in an empty cell.
    for (model, opt) in [
        ("minus_empty_first_cell_1d.tgx", 12.5),
        ("minus_empty_first_cell_3d.tgx", 19.2),
    ] {
        let v = solve_model_verified(model);
        let j = v["objective"].as_f64().expect("objective");
        assert!(j >= opt - 1e-6, "{model}: {j} below the optimum {opt}");
        assert!(
            j < opt * (1.0 + 1e-4),
            "{model}: {j} more than 1e-4 above {opt}"
        );
    }
}

#[test]
fn a_speed_bound_of_zero_fails_fast_and_says_so() {
    // `norm2(ux, uy) <= 0`: the probed speed bound was 1e-6 (the squared
    // form's slack), the guess took 4.7e6 s and 4009 intervals, and the
    // solve ran 200 s to an iteration limit; with a literal 0 the path
    // Jacobian divided by zero (exit 4).
    let out = tmp("standstill");
    let (code, err, secs) = solve_timed(
        &root().join("tests/models/solve/standstill.tgx"),
        Path::new(""),
        &out,
    );
    let _ = std::fs::remove_dir_all(&out);
    assert_eq!(code, 3, "{err}");
    assert!(
        err.contains("allow no motion along some direction (a speed bound of 0?)"),
        "{err}"
    );
    assert!(secs < 60.0, "{secs} s");
}

#[test]
fn neighbourhood_scores_pick_the_best_subset_and_meet_their_thresholds() {
    // Scores earned only when a city's return reaches its threshold
    // (`S[C](sigma, R[C](1), 2)`): the best subset within tf <= 15 is
    // {C1, C2} (14); {C1, C3} (13) fits with a dwell of 2 s counted in
    // full for C1, though the way to C2 passes through C1. Before the
    // thresholds were read off the objective (the step has no slope),
    // every such objective solved to 0.
    let v = solve_model_verified("thresholds_on_a_line.tgx");
    let j = v["objective"].as_f64().expect("objective");
    assert!((j - 14.0).abs() < 1e-9, "objective {j}, optimum 14");
    let names: Vec<&str> = v["order_families"]
        .as_array()
        .expect("order")
        .iter()
        .filter_map(|c| c.as_str())
        .collect();
    assert_eq!(names, ["C1", "C2"]);
    for f in v["functionals"].as_array().expect("functionals") {
        if ["R[C1]", "R[C2]"].contains(&f["name"].as_str().unwrap_or("")) {
            let r = f["value"].as_f64().expect("value");
            assert!(r >= 2.0, "{}: {r} below its threshold 2", f["name"]);
        }
    }
}

/// Solves `tests/models/solve/<model>` (no data), asserts exit 0 and
/// returns `solution.json`.
fn solve_model_verified(model: &str) -> serde_json::Value {
    let out = tmp(model);
    let (code, err, _) = solve_timed(
        &root().join("tests/models/solve").join(model),
        Path::new(""),
        &out,
    );
    assert_eq!(code, 0, "{model}: {err}");
    let v =
        serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    v
}

#[test]
fn a_visit_counts_only_where_the_controls_take_the_vehicle() {
    // A Dubins car turning back to a disk: judged on its collocated states
    // it "reached" the disk at 6.28484, below the optimum 6.2850938, while
    // its re-integrated controls passed 2.4e-4 beside it. The visit is now
    // judged on the replayed trajectory as well, so a verified answer is
    // one the controls achieve, and never better than the optimum.
    let opt = 6.285_093_8;
    for scheme in ["piecewise-constant", "trapezoidal"] {
        let out = tmp(&format!("dubins-{scheme}"));
        let (code, err, _) = solve_with(
            &root().join("tests/models/solve/dubins_to_disk.tgx"),
            Path::new(""),
            &out,
            &["--scheme", scheme],
        );
        assert_eq!(code, 0, "{scheme}: {err}");
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap())
                .unwrap();
        let _ = std::fs::remove_dir_all(&out);
        let j = v["objective"].as_f64().expect("objective");
        assert!(j >= opt - 1e-7, "{scheme}: {j} below the optimum {opt}");
        assert!(j < opt * (1.0 + 1e-4), "{scheme}: {j} more than 1e-4 above");
        let failed: Vec<_> = v["checks"]
            .as_array()
            .expect("checks")
            .iter()
            .filter(|c| c["holds"] != true)
            .collect();
        assert!(failed.is_empty(), "{scheme}: {failed:?}");
    }
}

#[test]
fn an_end_in_a_box_solves_written_in_place_or_declared() {
    // `l(tf) in box(..)` was one endpoint row on the box's set function (a
    // max of its faces): nonsmooth, the solve ended at its iteration limit
    // (exit 3) where a disk end solved. It is now the coordinates' bounds.
    // Declared as a city with no functional on it, the box was also made
    // a stop of the tour (an l∞ instance 23.0 against 12.0).
    let opt = 13f64.sqrt() + 10f64.sqrt();
    for model in ["end_in_box_inline.tgx", "end_in_box_declared.tgx"] {
        let v = solve_model_verified(model);
        let j = v["objective"].as_f64().expect("objective");
        assert!(j >= opt - 1e-7, "{model}: {j} below the optimum {opt}");
        assert!(
            j < opt * (1.0 + 1e-4),
            "{model}: {j} more than 1e-4 above {opt}"
        );
        // One stop: A (Fin is where the route ends, not a visit).
        let order = v["order"].as_array().expect("order");
        assert_eq!(order.len(), 1, "{model}: {order:?}");
    }
}

#[test]
fn a_camera_ahead_of_the_vehicle_touches_a_set_algebra_region() {
    // The label is the vehicle's position plus (1, 0); the region is a
    // disk minus a box, so its visit is held by one convex cell's rows.
    // Those rows read the position columns: without the label's offset
    // they put the vehicle, not the footprint, in the region. Optimum
    // 2 sqrt(5.2) (the model's header); the W visit's margin costs ~7e-5.
    let opt = 2.0 * 5.2f64.sqrt();
    let v = solve_model_verified("offset_camera_minus.tgx");
    let j = v["objective"].as_f64().expect("objective");
    assert!(j >= opt - 1e-7, "{j} below the optimum {opt}");
    assert!(j < opt * (1.0 + 2e-4), "{j} more than 2e-4 above {opt}");
}
