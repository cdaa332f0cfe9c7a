//! Random small models and data through `tgxc check` → `tgxc solve`
//! (issue 18): whatever the model, nothing panics, every solve ends within
//! its time limit, every answer that is not verified says why, and no
//! verified answer carries a non-finite objective.
//!
//! A model is a vehicle (holonomic point or double integrator) in a label
//! space of dimension 1–3 with 1–3 cities — each a ball, box, ellipse,
//! polygon (plane only), implicit set, or a `union` / `intersect` /
//! `minus` of two of these — visited (`W`) or dwelt in (`T`), 0–2
//! forbidden balls or boxes, an optional time window, from and back to the
//! origin in minimum time.

use proptest::prelude::*;
use std::process::Command;
use std::time::{Duration, Instant};

#[derive(Clone, Debug)]
enum Form {
    Ball(Vec<f64>, f64),
    Box(Vec<f64>, Vec<f64>),
    Ellipse(Vec<f64>, Vec<f64>),
    Polygon(Vec<[f64; 2]>),
    Implicit(Vec<f64>, f64),
    Op(&'static str, Box<Form>, Box<Form>),
}

fn vector(v: &[f64]) -> String {
    let s: Vec<String> = v.iter().map(|x| format!("{x:.3}")).collect();
    format!("[{}]", s.join(", "))
}

impl Form {
    fn write(&self) -> String {
        match self {
            Form::Ball(c, r) => format!("ball({}, {r:.3})", vector(c)),
            Form::Box(lo, hi) => format!("box({}, {})", vector(lo), vector(hi)),
            Form::Ellipse(c, a) => format!("ellipse({}, {})", vector(c), vector(a)),
            Form::Polygon(v) => {
                let s: Vec<String> = v.iter().map(|p| vector(p)).collect();
                format!("polygon([{}])", s.join(", "))
            }
            Form::Implicit(c, r) => {
                let t: Vec<String> = c
                    .iter()
                    .enumerate()
                    .map(|(k, x)| format!("(l[{}] - {x:.3})^2", k + 1))
                    .collect();
                format!("{{ {} <= {:.3} }}", t.join(" + "), r * r)
            }
            Form::Op(op, a, b) => format!("({}) {op} ({})", a.write(), b.write()),
        }
    }
}

fn point(d: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-8.0..8.0f64, d)
}

fn primitive(d: usize) -> BoxedStrategy<Form> {
    let ball = (point(d), 0.3..2.5f64).prop_map(|(c, r)| Form::Ball(c, r));
    let bx = (point(d), prop::collection::vec(0.3..2.0f64, d)).prop_map(|(c, h)| {
        let lo = c.iter().zip(&h).map(|(x, h)| x - h).collect();
        let hi = c.iter().zip(&h).map(|(x, h)| x + h).collect();
        Form::Box(lo, hi)
    });
    let ell =
        (point(d), prop::collection::vec(0.3..2.5f64, d)).prop_map(|(c, a)| Form::Ellipse(c, a));
    let imp = (point(d), 0.3..2.0f64).prop_map(|(c, r)| Form::Implicit(c, r));
    if d == 2 {
        // a triangle, counter-clockwise
        let tri = (point(2), 0.5..2.0f64, 0.0..std::f64::consts::TAU).prop_map(|(c, r, a)| {
            let v = (0..3)
                .map(|k| {
                    let t = a + k as f64 * std::f64::consts::TAU / 3.0;
                    [c[0] + r * t.cos(), c[1] + r * t.sin()]
                })
                .collect();
            Form::Polygon(v)
        });
        prop_oneof![ball, bx, ell, imp, tri].boxed()
    } else {
        prop_oneof![ball, bx, ell, imp].boxed()
    }
}

fn city(d: usize) -> BoxedStrategy<Form> {
    prop_oneof![
        3 => primitive(d),
        1 => (prop::sample::select(vec!["union", "intersect", "minus"]), primitive(d), primitive(d))
            .prop_map(|(op, a, b)| Form::Op(op, Box::new(a), Box::new(b))),
    ]
    .boxed()
}

#[derive(Clone, Debug)]
struct Case {
    d: usize,
    double: bool,
    cities: Vec<(Form, bool)>,
    forbid: Vec<Form>,
    window: Option<(f64, f64)>,
}

fn case() -> impl Strategy<Value = Case> {
    (1usize..=3).prop_flat_map(|d| {
        let forbid = prop_oneof![
            (point(d), 0.3..1.5f64).prop_map(|(c, r)| Form::Ball(c, r)),
            (point(d), 0.3..1.5f64).prop_map(|(c, h)| Form::Box(
                c.iter().map(|x| x - h).collect(),
                c.iter().map(|x| x + h).collect()
            )),
        ];
        (
            Just(d),
            any::<bool>(),
            prop::collection::vec((city(d), any::<bool>()), 1..=3),
            prop::collection::vec(forbid, 0..=2),
            prop::option::of((0.0..20.0f64, 1.0..30.0f64).prop_map(|(a, w)| (a, a + w))),
        )
            .prop_map(|(d, double, cities, forbid, window)| Case {
                d,
                double,
                cities,
                forbid,
                window,
            })
    })
}

fn model(c: &Case) -> String {
    let d = c.d;
    let zero = vector(&vec![0.0; d]);
    let sq = |v: &str| {
        (1..=d)
            .map(|k| format!("{v}[{k}]^2"))
            .collect::<Vec<_>>()
            .join(" + ")
    };
    let mut m = String::from("problem random_model\ntime t in [0, tf], tf free in [0, 200]\n");
    if c.double {
        m += &format!(
            "state p[{d}], v[{d}]\ncontrol a[{d}]\nlabel l[{d}] = p\ndynamics {{ p' = v; v' = a }}\npath {{ {} <= 1; {} <= 4 }}\n",
            sq("a"),
            sq("v")
        );
    } else {
        m += &format!(
            "state p[{d}]\ncontrol w[{d}]\nlabel l[{d}] = p\ndynamics {{ p' = w }}\npath {{ {} <= 1 }}\n",
            sq("w")
        );
    }
    for (k, (f, _)) in c.cities.iter().enumerate() {
        let during = match (k, c.window) {
            (0, Some((a, b))) => format!(" during [{a:.3}, {b:.3}]"),
            _ => String::new(),
        };
        m += &format!("city C{k} = {}{during}\n", f.write());
    }
    for (k, f) in c.forbid.iter().enumerate() {
        m += &format!("forbid F{k} = {}\n", f.write());
    }
    m += "subject to {\n";
    for (k, (_, dwell)) in c.cities.iter().enumerate() {
        m += &if *dwell {
            format!("  T[C{k}] >= 0.5;\n")
        } else {
            format!("  W[C{k}] = 1;\n")
        };
    }
    m += &format!("  l(t0) = {zero};\n  l(tf) = {zero};\n");
    if c.double {
        m += &format!("  v(t0) = {zero};\n  v(tf) = {zero};\n");
    }
    m += "}\nminimize tf\n";
    m
}

const LIMIT: u64 = 10;

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_models_check_solve_and_explain(c in case()) {
        let dir = std::env::temp_dir().join(format!("tgxc-random-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("m.tgx");
        let text = model(&c);
        std::fs::write(&file, &text).unwrap();
        let check = Command::new(env!("CARGO_BIN_EXE_tgxc")).arg("check").arg(&file).output().unwrap();
        let cerr = String::from_utf8_lossy(&check.stderr).to_string();
        prop_assert!(!cerr.contains("panicked"), "check panicked on\n{text}\n{cerr}");
        if !check.status.success() {
            // A rejection names its error.
            prop_assert!(cerr.contains("error[E"), "check failed without an error code on\n{text}\n{cerr}");
            return Ok(());
        }
        let out = dir.join("out");
        let _ = std::fs::remove_dir_all(&out);
        let t = Instant::now();
        let run = Command::new(env!("CARGO_BIN_EXE_tgxc"))
            .arg("solve").arg(&file).arg("--out").arg(&out)
            .arg("--time-limit").arg(LIMIT.to_string())
            .output().unwrap();
        let wall = t.elapsed();
        let err = String::from_utf8_lossy(&run.stderr).to_string();
        let stdout = String::from_utf8_lossy(&run.stdout).to_string();
        prop_assert!(!err.contains("panicked"), "solve panicked on\n{text}\n{err}");
        // The limit plus the verification, judgement and writing after it.
        prop_assert!(wall < Duration::from_secs(3 * LIMIT + 30), "solve took {wall:?} on\n{text}");
        let code = run.status.code();
        prop_assert!(matches!(code, Some(0) | Some(3) | Some(4) | Some(5) | Some(6)), "exit {code:?} on\n{text}\n{err}");
        let all = format!("{stdout}\n{err}");
        if code != Some(0) {
            let says_why = all.contains("not verified:") || all.contains("infeasible") || all.contains("stopped")
                || all.contains("limit") || all.contains("diverg") || all.contains("cannot");
            prop_assert!(says_why, "exit {code:?} without a reason on\n{text}\n{all}");
        }
        if let Ok(s) = std::fs::read_to_string(out.join("solution.json")) {
            let sol: serde_json::Value = serde_json::from_str(&s).unwrap_or_default();
            if sol["verified"].as_bool() == Some(true) {
                prop_assert!(sol["objective"].as_f64().is_some_and(f64::is_finite), "verified without a finite objective on\n{text}");
            }
        }
    }
}
