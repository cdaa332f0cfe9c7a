//! Tests of the output writers.
use super::*;
use crate::ad::Scalar;
use crate::kernel_ad::{AdFn, AdKernel};
use crate::model::Pattern;
use crate::strategy::tests::var;
use crate::tgraph::*;
use crate::verify::{verify, Tolerances};
use crate::{PhaseSolution, Residuals, Scheme};
use std::sync::Arc;
use std::time::Duration;

type F = dyn Fn(&[f64], &[f64], &mut [f64]) + Send + Sync;
/// A value-only kernel (nothing here asks for its derivatives).
struct K(usize, usize, usize, Box<F>);
impl PointFn for K {
    fn nin(&self) -> usize {
        self.0
    }
    fn nparam(&self) -> usize {
        self.1
    }
    fn nout(&self) -> usize {
        self.2
    }
    fn eval(&self, i: &[f64], p: &[f64], o: &mut [f64]) -> Result<(), EvalError> {
        (self.3)(i, p, o);
        Ok(())
    }
    fn jac_pattern(&self) -> Pattern {
        Pattern::new(self.2, self.0)
    }
    fn jac(&self, _: &[f64], _: &[f64], _: &mut [f64]) -> Result<(), EvalError> {
        Ok(())
    }
    fn hess_pattern(&self) -> Pattern {
        Pattern::new(self.0, self.0)
    }
    fn hess(&self, _: &[f64], _: &[f64], _: &[f64], _: &mut [f64]) -> Result<(), EvalError> {
        Ok(())
    }
}
fn kb(k: K, params: Vec<f64>) -> Bound {
    Bound {
        kernel: Arc::new(k),
        params,
    }
}

/// e = [t0, x1, x2, tf, x1, x2, T1, D1, T2, T3, Q] →
/// [tf - t0; x1(tf); x2(tf); 2 T1 - 1.8; T2 - tau2; 2 - D1].
struct End;
impl AdFn for End {
    fn nin(&self) -> usize {
        11
    }
    fn nparam(&self) -> usize {
        1
    }
    fn nout(&self) -> usize {
        6
    }
    fn eval<S: Scalar>(&self, e: &[S], p: &[f64], o: &mut [S]) {
        o[0] = e[3] - e[0];
        o[1] = e[4];
        o[2] = e[5];
        o[3] = e[6] * 2.0 - 1.8;
        o[4] = e[8] - p[0];
        o[5] = S::cst(2.0) - e[7];
    }
}

/// v = [x1, x2, w1, w2, t], x' = w; cities C[1] at (2, 0), C[2] at
/// (2, 2) (disks of radius 0.5), C[3] at (5, 5) without geometry; two
/// forbidden squares (a box and a polygon geometry).
pub(super) fn problem(tau2: f64) -> Problem {
    let disk = |v: &[f64], p: &[f64], o: &mut [f64]| {
        o[0] = ((v[0] - p[0]).powi(2) + (v[1] - p[1]).powi(2)) / (p[2] * p[2]) - 1.0
    };
    let square = |v: &[f64], p: &[f64], o: &mut [f64]| {
        o[0] = ((v[0] - p[0]).abs() / p[2]).max((v[1] - p[1]).abs() / p[2]) - 1.0
    };
    let city = |index: i64, c: [f64; 2], geometry: Option<Geometry>| Member {
        shape: None,
        index,
        params: vec![c[0], c[1], 0.5],
        window: None,
        geometry,
    };
    let fun = |name: &str, kind, member| Functional {
        name: name.into(),
        kind,
        family: 0,
        member,
    };
    Problem {
        name: "three_legs".into(),
        states: vec![var("x1", -10.0, 10.0), var("x2", -10.0, 10.0)],
        controls: vec![var("w1", -1.0, 1.0), var("w2", -1.0, 1.0)],
        statics: vec![],
        t0: (0.0, 0.0),
        tf: (0.0, 20.0),
        dynamics: kb(
            K(5, 0, 2, Box::new(|v, _, o| o.copy_from_slice(&v[2..4]))),
            vec![],
        ),
        path: vec![],
        label: LabelMap::Explicit(kb(
            K(5, 0, 2, Box::new(|v, _, o| o.copy_from_slice(&v[..2]))),
            vec![],
        )),
        label_names: vec!["l1".into(), "l2".into()],
        sets: vec![
            SetFamily {
                name: "C".into(),
                role: SetRole::City,
                phi: Arc::new(K(5, 3, 1, Box::new(disk))),
                members: vec![
                    city(
                        1,
                        [2.0, 0.0],
                        Some(Geometry::Ellipse {
                            center: [2.0, 0.0],
                            axes: [0.5, 0.5],
                            angle: 0.0,
                        }),
                    ),
                    city(
                        2,
                        [2.0, 2.0],
                        Some(Geometry::Ellipse {
                            center: [2.0, 2.0],
                            axes: [0.5, 0.5],
                            angle: 0.3,
                        }),
                    ),
                    city(3, [5.0, 5.0], None),
                ],
                coords: vec![0, 1],
                singleton: false,
            },
            SetFamily {
                name: "F".into(),
                role: SetRole::Forbidden,
                phi: Arc::new(K(5, 3, 1, Box::new(square))),
                members: vec![
                    Member {
                        shape: None,
                        index: 1,
                        params: vec![3.5, 1.0, 0.5],
                        window: None,
                        geometry: Some(Geometry::Box {
                            lo: [3.0, 0.5],
                            hi: [4.0, 1.5],
                        }),
                    },
                    Member {
                        shape: None,
                        index: 2,
                        params: vec![0.5, 3.0, 0.5],
                        window: None,
                        geometry: Some(Geometry::Polygon {
                            vertices: vec![[0.0, 2.5], [1.0, 2.5], [1.0, 3.5], [0.0, 3.5]],
                        }),
                    },
                ],
                coords: vec![0, 1],
                singleton: false,
            },
        ],
        functionals: vec![
            fun("T[C[1]]", FunctionalKind::TimeOnTask, 0),
            fun("D[C[1]]", FunctionalKind::Degree, 0),
            fun("T[C[2]]", FunctionalKind::TimeOnTask, 1),
            fun("T[C[3]]", FunctionalKind::TimeOnTask, 2),
        ],
        integrals: vec![(
            "speed".into(),
            kb(
                K(5, 0, 1, Box::new(|v, _, o| o[0] = v[2].hypot(v[3]))),
                vec![],
            ),
        )],
        endpoint: Endpoint {
            f: Bound {
                kernel: Arc::new(AdKernel(End)),
                params: vec![tau2],
            },
            lo: vec![0.0, 0.0, 0.0, 0.0, 0.0],
            hi: vec![0.0, 0.0, f64::INFINITY, f64::INFINITY, f64::INFINITY],
            names: vec![
                "x1(tf) = 0".into(),
                "x2(tf) = 0".into(),
                "T[C[1]] >= 0.9".into(),
                "T[C[2]] >= tau[2]".into(),
                "D[C[1]] <= 2".into(),
            ],
        },
        hints: Hints::default(),
    }
}

/// A trapezoidal phase moving at constant velocity `w` from `x0`.
fn leg(t0: f64, tf: f64, x0: [f64; 2], w: [f64; 2]) -> PhaseSolution {
    let n = 5;
    let t: Vec<f64> = (0..n)
        .map(|k| t0 + (tf - t0) * k as f64 / (n - 1) as f64)
        .collect();
    let x = t
        .iter()
        .map(|&s| vec![x0[0] + w[0] * (s - t0), x0[1] + w[1] * (s - t0)])
        .collect();
    PhaseSolution {
        scheme: Scheme::Trapezoidal,
        t: t.clone(),
        x,
        u: vec![w.to_vec(); n],
        xdot: vec![w.to_vec(); n],
        integrals: vec![],
        t0,
        tf,
        interval_nodes: (0..n).collect(),
        defect_multipliers: vec![],
    }
}

/// (0,0) → (2,0) → (2,2) → (0,0) at unit speed, in three phases.
pub(super) fn solution() -> Solution {
    let d = std::f64::consts::FRAC_1_SQRT_2;
    let tf = 4.0 + 2.0 * std::f64::consts::SQRT_2;
    Solution {
        status: Status::Optimal,
        objective: tf,
        phases: vec![
            leg(0.0, 2.0, [0.0, 0.0], [1.0, 0.0]),
            leg(2.0, 4.0, [2.0, 0.0], [0.0, 1.0]),
            leg(4.0, tf, [2.0, 2.0], [-d, -d]),
        ],
        statics: vec![],
        iterations: 17,
        qp_iterations: 123,
        residuals: Residuals::default(),
        endpoint_multipliers: vec![],
        wall: Duration::from_millis(20),
    }
}

pub(super) fn report(p: &Problem, s: &Solution) -> Report {
    verify(
        p,
        &SolutionTrajectory { solution: s },
        &Tolerances::default(),
    )
    .unwrap()
}

fn stages() -> Vec<Stage> {
    vec![Stage {
        width: 0.5,
        status: Status::Acceptable,
        iterations: 17,
        objective: 6.9,
        exact_objective: 6.83,
        verified: false,
        wall: Duration::from_millis(20),
        intervals: 40,
        mesh_error: None,
    }]
}

const TF: f64 = 4.0 + 2.0 * std::f64::consts::SQRT_2;

#[test]
fn solution_json_has_the_documented_fields() {
    let p = problem(0.9);
    let s = solution();
    let r = report(&p, &s);
    assert!(r.verified, "{:?}", r.failures().collect::<Vec<_>>());
    let st = stages();
    let mut timings = crate::strategy::Timings::default();
    timings.add(crate::strategy::Phase::Nlp, Duration::from_millis(20));
    let info = RunInfo {
        strategy: "direct",
        wall_s: 0.25,
        iterations: 17,
        stages: &st,
        timings,
        ..RunInfo::default()
    };
    let j = solution_json(&p, &s, &r, &info, 10).unwrap();
    assert_eq!(
        j["solver"]["timings"]["nlp"]["seconds"].as_f64(),
        Some(0.02)
    );
    assert_eq!(j["solver"]["timings"]["nlp"]["count"], 1);
    assert!(j["solver"]["timings"].get("verify").is_none());
    assert_eq!(j["status"], "optimal");
    assert_eq!(j["verified"], true);
    assert_eq!(j["message"], Value::Null);
    assert_eq!(j["sense"], "minimize");
    assert!((j["objective"].as_f64().unwrap() - TF).abs() < 1e-12);
    assert_eq!(j["t0"].as_f64(), Some(0.0));
    assert_eq!(j["tf"].as_f64(), Some(TF));
    assert_eq!(j["strategy"], "direct");
    // Derived from the visits: C[1] entered at 1.5, C[2] at 3.5.
    assert_eq!(j["order"], json!([1, 2]));
    assert!(j.get("order_families").is_none());
    // Trajectory: at least 1000 uniform samples, ends exact, monotone.
    let tr = &j["trajectory"];
    let t: Vec<f64> = tr["t"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(t.len(), MIN_SAMPLES);
    assert_eq!(t[0], 0.0);
    assert_eq!(*t.last().unwrap(), TF);
    assert!(t.windows(2).all(|w| w[1] > w[0]));
    let h = TF / (MIN_SAMPLES - 1) as f64;
    assert!(t.windows(2).all(|w| (w[1] - w[0] - h).abs() < 1e-12));
    for key in ["x1", "x2"] {
        assert_eq!(tr["states"][key].as_array().unwrap().len(), t.len());
    }
    // Values equal the interpolant (and the known route).
    let traj = SolutionTrajectory { solution: &s };
    let mut v = vec![0.0; 5];
    for k in [0, 137, 500, 731, 999] {
        traj.point(t[k], &mut v);
        assert_eq!(tr["states"]["x1"][k].as_f64(), Some(v[0]));
        assert_eq!(tr["states"]["x2"][k].as_f64(), Some(v[1]));
        assert_eq!(tr["controls"]["w1"][k].as_f64(), Some(v[2]));
        assert_eq!(tr["controls"]["w2"][k].as_f64(), Some(v[3]));
        assert_eq!(tr["labels"]["l1"][k].as_f64(), Some(v[0]));
        assert_eq!(tr["labels"]["l2"][k].as_f64(), Some(v[1]));
    }
    // t = 1 on the first leg: x = (1, 0), w = (1, 0).
    let k = t.iter().position(|&s| s > 1.0).unwrap();
    assert!((tr["states"]["x1"][k].as_f64().unwrap() - t[k]).abs() < 1e-12);
    assert_eq!(tr["controls"]["w1"][k].as_f64(), Some(1.0));
    // Functionals with the bounds read off the endpoint rows.
    let f = j["functionals"].as_array().unwrap();
    assert_eq!(f.len(), 4);
    assert_eq!(f[0]["name"], "T[C[1]]");
    assert_eq!(f[0]["kind"], "T");
    assert_eq!(f[0]["city"], 1);
    assert!((f[0]["value"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    assert!((f[0]["bound"].as_f64().unwrap() - 0.9).abs() < 1e-12);
    assert_eq!(f[0]["hi"], Value::Null);
    assert_eq!(f[0]["check"], "T[C[1]] >= 0.9");
    assert_eq!(f[1]["kind"], "D");
    assert_eq!(f[1]["value"].as_f64(), Some(2.0));
    assert_eq!(f[1]["lo"], Value::Null);
    assert_eq!(f[1]["hi"].as_f64(), Some(2.0));
    assert_eq!(f[1]["bound"].as_f64(), Some(2.0));
    assert!((f[2]["bound"].as_f64().unwrap() - 0.9).abs() < 1e-12);
    assert_eq!(f[3]["value"].as_f64(), Some(0.0));
    assert_eq!(f[3]["bound"], Value::Null);
    assert_eq!(f[3]["check"], Value::Null);
    assert!(f.iter().all(|x| x["holds"] == true));
    assert!((j["integrals"][0]["value"].as_f64().unwrap() - TF).abs() < 1e-9);
    // Visits.
    let vis = j["visits"].as_array().unwrap();
    assert_eq!(vis.len(), 2);
    assert_eq!(vis[0]["city"], 1);
    assert_eq!(vis[0]["family"], "C");
    assert!((vis[0]["enter"].as_f64().unwrap() - 1.5).abs() < 1e-9);
    assert!((vis[0]["exit"].as_f64().unwrap() - 2.5).abs() < 1e-9);
    assert_eq!(vis[1]["city"], 2);
    assert!((vis[1]["enter"].as_f64().unwrap() - 3.5).abs() < 1e-9);
    // Solver log and checks.
    assert_eq!(j["solver"]["iterations"], 17);
    assert_eq!(j["solver"]["wall_s"].as_f64(), Some(0.25));
    assert_eq!(j["solver"]["stages"][0]["status"], "acceptable");
    assert_eq!(j["solver"]["stages"][0]["wall_s"].as_f64(), Some(0.02));
    let checks = j["checks"].as_array().unwrap();
    assert_eq!(checks.len(), r.checks.len());
    let c = checks.iter().find(|c| c["name"] == "x1 >= lo").unwrap();
    assert_eq!(c["lo"].as_f64(), Some(-10.0));
    assert_eq!(c["hi"], Value::Null); // +inf
}

#[test]
fn failures_given_orders_and_maximisation_are_written() {
    let p = problem(1.5);
    let s = solution();
    let r = report(&p, &s);
    assert!(!r.verified);
    let order = [(0, 1), (0, 0)];
    let info = RunInfo {
        strategy: "sequenced",
        order: &order,
        maximize: true,
        ..RunInfo::default()
    };
    let j = solution_json(&p, &s, &r, &info, DEFAULT_SAMPLES).unwrap();
    assert_eq!(j["verified"], false);
    assert_eq!(j["order"], json!([2, 1]));
    assert!((j["objective"].as_f64().unwrap() + TF).abs() < 1e-12);
    assert_eq!(j["sense"], "maximize");
    let msg = j["message"].as_str().unwrap();
    assert_eq!(
        msg,
        "1 check(s) fail: T[C[2]] >= tau[2] = -0.5 not in [0, inf]"
    );
    let f = &j["functionals"][2];
    assert_eq!(f["holds"], false);
    assert!((f["bound"].as_f64().unwrap() - 1.5).abs() < 1e-12);
    assert_eq!(j["functionals"][0]["holds"], true);
    let failed: Vec<_> = j["checks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["holds"] == false)
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(failed, ["T[C[2]] >= tau[2]"]);
    assert_eq!(
        j["trajectory"]["t"].as_array().unwrap().len(),
        DEFAULT_SAMPLES
    );
    // The plot says so, naming the failing check.
    let svg = route_svg(&p, &s, &r, &info).unwrap();
    assert!(svg.contains("NOT verified (sequenced)"));
    assert!(svg.contains("1 verification check(s) fail:"));
    assert!(svg.contains("  T[C[2]] &gt;= tau[2]"));
    // An explicit message wins.
    let info = RunInfo {
        message: Some("time budget too small".into()),
        ..RunInfo::default()
    };
    let j = solution_json(&p, &s, &r, &info, 0).unwrap();
    assert_eq!(j["message"], "time budget too small");
}

#[test]
fn non_finite_numbers_become_null() {
    let p = problem(0.9);
    let s = solution();
    let mut r = report(&p, &s);
    r.objective = f64::NAN;
    r.checks[0].value = f64::INFINITY;
    r.functionals[3] = f64::NEG_INFINITY;
    r.verified = false;
    let mut st = stages();
    st[0].objective = f64::NAN;
    let info = RunInfo {
        stages: &st,
        wall_s: f64::INFINITY,
        ..RunInfo::default()
    };
    let j = solution_json(&p, &s, &r, &info, 0).unwrap();
    assert_eq!(j["objective"], Value::Null);
    assert_eq!(j["checks"][0]["value"], Value::Null);
    assert_eq!(j["functionals"][3]["value"], Value::Null);
    assert_eq!(j["solver"]["stages"][0]["objective"], Value::Null);
    assert_eq!(j["solver"]["wall_s"], Value::Null);
    assert_eq!(
        j["message"], "the exact objective is not finite",
        "all checks hold, so the reason is the objective"
    );
    let text = serde_json::to_string(&j).unwrap();
    let lower = text.to_lowercase();
    assert!(!lower.contains("nan") && !lower.contains("inf"), "{text}");
    // The text parses back as JSON.
    let back: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(back, j);
    // CSV fields: empty when not finite, exponent form for tiny numbers.
    let mut out = String::new();
    for x in [f64::NAN, 1.5, 1e-20, f64::NEG_INFINITY, -3e17, 0.0] {
        csv_num(&mut out, x);
        out.push(',');
    }
    assert_eq!(out, ",1.5,1e-20,,-3e17,0,");
    let f: Vec<String> = [0.1 + 0.2, -2.5e-7, 123456.0, 1.0 / 3.0, -0.0]
        .map(fmt_num)
        .into();
    assert_eq!(f, ["0.3", "-2.50000e-7", "123456", "0.333333", "0"]);
    assert_eq!(num(-0.0).to_string(), "0.0");
}

#[test]
fn csv_has_the_header_and_the_same_samples() {
    let mut p = problem(0.9);
    p.label_names[1] = "l,2".into();
    let s = solution();
    let smp = sample(&p, &s, 1200).unwrap();
    let csv = trajectory_csv(&p, &smp);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "t,x1,x2,w1,w2,l1,\"l,2\"");
    assert_eq!(lines.len(), 1 + 1200);
    let row: Vec<f64> = lines[1 + 600]
        .split(',')
        .map(|f| f.parse().unwrap())
        .collect();
    assert_eq!(row.len(), 7);
    assert_eq!(row[0], smp.t[600]);
    assert_eq!(row[1], smp.x[600][0]);
    assert_eq!(row[4], smp.u[600][1]);
    assert_eq!(row[6], smp.labels[600][1]);
    let last: Vec<f64> = lines[1200].split(',').map(|f| f.parse().unwrap()).collect();
    assert_eq!(last[0], TF);
    assert!(last[1].abs() < 1e-12 && last[2].abs() < 1e-12);
}

#[test]
fn derived_order_keeps_each_city_once_at_its_longest_visit() {
    use crate::verify::Visit;
    let visit = |member, enter, exit| Visit {
        family: 0,
        member,
        enter,
        exit,
    };
    let r = Report {
        objective: 0.0,
        functionals: vec![],
        integrals: vec![],
        // City 0 crossed briefly first, its dwell comes after city 1.
        visits: vec![visit(0, 0.5, 0.6), visit(1, 1.0, 2.0), visit(0, 3.0, 4.0)],
        checks: vec![],
        verified: true,
        replay_shifts: vec![],
    };
    assert_eq!(
        visiting_order(&r, &RunInfo::default()),
        vec![(0, 1), (0, 0)]
    );
    let given = [(0, 0), (0, 1)];
    let info = RunInfo {
        order: &given,
        ..RunInfo::default()
    };
    assert_eq!(visiting_order(&r, &info), given.to_vec());
}

#[test]
fn write_all_writes_three_files_atomically() {
    let p = problem(0.9);
    let s = solution();
    let r = report(&p, &s);
    let base = std::env::temp_dir().join(format!("tgx-output-{}", std::process::id()));
    let dir = base.join("nested").join("out");
    let _ = std::fs::remove_dir_all(&base);
    let w = write_all(&dir, &p, &s, &r, &RunInfo::default()).unwrap();
    assert_eq!(w.solution_json, dir.join("solution.json"));
    let text = std::fs::read_to_string(&w.solution_json).unwrap();
    let json: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(
        json["trajectory"]["t"].as_array().unwrap().len(),
        DEFAULT_SAMPLES
    );
    // The written text is the document, with the summary first and the
    // trajectory columns on one line each.
    let doc = solution_json(&p, &s, &r, &RunInfo::default(), DEFAULT_SAMPLES).unwrap();
    assert!(json == doc, "the written file differs from solution_json");
    assert!(text.starts_with("{\n  \"problem\": \"three_legs\",\n  \"status\": \"optimal\","));
    assert!(text.find("\"checks\"").unwrap() < text.find("\"trajectory\"").unwrap());
    assert!(text.lines().count() < 400, "{} lines", text.lines().count());
    let csv = std::fs::read_to_string(&w.trajectory_csv).unwrap();
    assert_eq!(csv.lines().count(), DEFAULT_SAMPLES + 1);
    let svg = std::fs::read_to_string(&w.route_svg).unwrap();
    assert!(svg.starts_with("<svg"));
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["route.svg", "solution.json", "trajectory.csv"]);
    // A directory that is a file: the error names the path.
    let file = base.join("plain");
    std::fs::write(&file, "x").unwrap();
    let err = write_all(&file, &p, &s, &r, &RunInfo::default()).unwrap_err();
    assert!(matches!(err, OutputError::Io { .. }));
    assert!(
        err.to_string().contains(&file.display().to_string()),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn solutions_that_do_not_fit_are_errors_not_panics() {
    let p = problem(0.9);
    let r = report(&p, &solution());
    let mut s = solution();
    s.phases.clear();
    let err = solution_json(&p, &s, &r, &RunInfo::default(), 0).unwrap_err();
    assert_eq!(
        err.to_string(),
        "solution does not fit the problem: the solution has no phases"
    );
    let mut s = solution();
    s.phases[1].u[3] = vec![1.0];
    let err = route_svg(&p, &s, &r, &RunInfo::default()).unwrap_err();
    assert_eq!(
        err.to_string(),
        "solution does not fit the problem: phase 1 node 3: control of length != 2"
    );
}

// End to end: the one-city dwell problem of the strategy tests, solved
// by the seeded direct strategy and written out.
#[test]
fn a_solved_one_city_dwell_is_written_verified() {
    let p = crate::strategy::tests::one_city();
    let mut opts = crate::strategy::DirectOptions::default();
    opts.solve.scheme = Scheme::Trapezoidal;
    let (out, order) = crate::strategy::solve_direct_seeded(&p, &opts, 0.05, 0.7).unwrap();
    let iterations = out.stages.iter().map(|s| s.iterations).sum();
    let info = RunInfo {
        strategy: "direct",
        order: &order,
        wall_s: out.stages.iter().map(|s| s.wall.as_secs_f64()).sum(),
        iterations,
        stages: &out.stages,
        ..RunInfo::default()
    };
    let dir = std::env::temp_dir().join(format!("tgx-output-e2e-{}", std::process::id()));
    let w = write_all(&dir, &p, &out.solution, &out.report, &info).unwrap();
    let j: Value =
        serde_json::from_str(&std::fs::read_to_string(&w.solution_json).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(j["verified"], true, "{}", j["message"]);
    assert!(matches!(
        j["status"].as_str(),
        Some("optimal" | "acceptable")
    ));
    let tf = j["tf"].as_f64().unwrap();
    assert!((tf - 4.0).abs() < 1e-3, "tf = {tf}");
    assert!((j["objective"].as_f64().unwrap() - tf).abs() < 1e-12);
    assert_eq!(j["order"], json!([1]));
    assert_eq!(
        j["solver"]["stages"].as_array().unwrap().len(),
        out.stages.len()
    );
    assert_eq!(j["solver"]["iterations"], iterations);
    let f = &j["functionals"][0];
    assert!(f["value"].as_f64().unwrap() >= 1.0 - 1e-6);
    assert!((f["bound"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    assert_eq!(f["holds"], true);
    // Start and end at the depot, dwelling in the city in between.
    let x1 = j["trajectory"]["states"]["x1"].as_array().unwrap();
    assert!(x1[0].as_f64().unwrap().abs() < 1e-6);
    assert!(x1[x1.len() - 1].as_f64().unwrap().abs() < 1e-6);
    let v = &j["visits"][0];
    let stay = v["exit"].as_f64().unwrap() - v["enter"].as_f64().unwrap();
    assert!(stay >= 1.0 - 1e-6, "{stay}");
}
